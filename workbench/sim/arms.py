"""The arms built in, by name: for each, the module of its planning model and the module of its
simulated arm. Adding an arm is a line here, its ``planning.<arm>`` module (``ARM``: an
``ArmModel``, ``HAND``: its ``GripperModel``) and its ``sim.<arm>`` module (``SIMULATED``: a
``sim.arm.SimulatedArm`` subclass). Importing this module imports no simulator.
"""

from __future__ import annotations

from importlib import import_module

__all__ = ["ARMS", "DEFAULT_ARM", "arm_parts", "simulated_arm"]

#: name -> (planning module, simulation module)
ARMS = {"panda": ("workbench.planning.panda", "workbench.sim.panda")}
DEFAULT_ARM = "panda"


def _modules(name: str) -> tuple[str, str]:
    if name not in ARMS:
        raise ValueError(f"arm must be one of {sorted(ARMS)}, got {name!r}")
    return ARMS[name]


def arm_parts(name: str = DEFAULT_ARM):
    """(``ArmModel``, ``GripperModel``) of the arm called name and its own hand."""
    module = import_module(_modules(name)[0])
    return module.ARM, module.HAND


def simulated_arm(name: str):
    """The ``sim.arm.SimulatedArm`` subclass that simulates the arm called name (imports PyBullet)."""
    return import_module(_modules(name)[1]).SIMULATED
