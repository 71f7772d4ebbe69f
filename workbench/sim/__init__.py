"""PyBullet simulation of the robotic build: world, belt, depth camera, Panda, task loop,
records (docs/architecture.md says which module owns what). The only package that imports pybullet; importing ``workbench.sim`` itself does not
(the names below load their modules on first use), and no client is connected until a
``SimWorld`` is made.
"""

from importlib import import_module

_EXPORTS = {
    "simulate": "run",
    "SimulationResult": "run",
    "PreflightReport": "run",
    "SimWorld": "world",
    "PhysicsSettings": "world",
    "BrickMaterial": "world",
    "TaskSettings": "task",
    "Target": "task",
    "BuildTask": "task",
    "Faults": "faults",
    "BuildCell": "cell",
    "FailureReason": "records",
    "CameraSpec": "camera",
    "DepthCamera": "camera",
    "ConveyorSpec": "conveyor",
    "PandaArm": "robot",
    "BrickRecord": "records",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
