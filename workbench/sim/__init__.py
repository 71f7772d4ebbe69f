"""PyBullet simulation of the robotic build: the robot cell (``RobotCell``), world, belt, depth
camera, arm, task loop, records (docs/architecture.md says which module owns what). The only
package that imports pybullet; importing ``workbench.sim`` itself does not (the names below
load their modules on first use), nor do the cell's specs (``robot_cell``, ``arms``, ``belt``,
``camera_model``, ``physics``, ``task_settings``), and no client is connected until a
``SimWorld`` is made.
"""

from importlib import import_module

_EXPORTS = {
    "simulate": "run",
    "SimulationResult": "run",
    "PreflightReport": "preflight_report",
    "RobotCell": "robot_cell",
    "SimWorld": "world",
    "PhysicsSettings": "physics",
    "BrickMaterial": "physics",
    "TaskSettings": "task_settings",
    "Target": "task_settings",
    "BuildTask": "task",
    "Faults": "faults",
    "BuildCell": "cell",
    "FailureReason": "records",
    "CameraSpec": "camera_model",
    "DepthCamera": "camera",
    "ConveyorSpec": "belt",
    "SimulatedArm": "arm",
    "BrickRecord": "records",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
