"""The arms built in, by name: for each, the module of its planning model and the module of its
simulated arm. Adding an arm is a line here, its ``planning.<arm>`` module (``ARM``: an
``ArmModel``, ``HAND``: its ``GripperModel``, optionally ``MOUNT``: the ``Mount`` it stands on and
``CYCLE``: its ``CycleSettings``) and its ``sim.<arm>`` module (``SIMULATED``: a
``sim.arm.SimulatedArm`` subclass). Importing this module imports no simulator.
"""

from __future__ import annotations

from importlib import import_module

__all__ = ["ARMS", "ARM_WORDS", "DEFAULT_ARM", "arm_cycle", "arm_mount", "arm_parts", "simulated_arm"]

#: name -> (planning module, simulation module)
ARMS = {"panda": ("workbench.planning.panda", "workbench.sim.panda"),
        "ur5": ("workbench.planning.ur5", "workbench.sim.ur5")}
DEFAULT_ARM = "panda"
#: name -> what the arm is, with its hand, in words (the command line's and the designer's choice)
ARM_WORDS = {"panda": "Franka Panda and its hand", "ur5": "UR5 and RG2, the paper's"}


def _modules(name: str) -> tuple[str, str]:
    if name not in ARMS:
        raise ValueError(f"arm must be one of {sorted(ARMS)}, got {name!r}")
    return ARMS[name]


def arm_parts(name: str = DEFAULT_ARM):
    """(``ArmModel``, ``GripperModel``) of the arm called name and its own hand."""
    module = import_module(_modules(name)[0])
    return module.ARM, module.HAND


def arm_mount(name: str = DEFAULT_ARM):
    """The ``planning.layout.Mount`` the arm called name stands on by default (its planning
    module's ``MOUNT``; the layout's default where it has none)."""
    from workbench.planning.layout import Mount

    return getattr(import_module(_modules(name)[0]), "MOUNT", Mount())


def arm_cycle(name: str = DEFAULT_ARM):
    """The ``planning.cycle.CycleSettings`` the arm called name runs by default (its planning
    module's ``CYCLE``; the cycle's defaults where it has none)."""
    from workbench.planning.cycle import CycleSettings

    return getattr(import_module(_modules(name)[0]), "CYCLE", CycleSettings())


def simulated_arm(name: str):
    """The ``sim.arm.SimulatedArm`` subclass that simulates the arm called name (imports PyBullet)."""
    return import_module(_modules(name)[1]).SIMULATED
