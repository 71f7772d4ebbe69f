"""The robot cell as one scenario: which arm, its hand, how it stands, the belt, the camera, the
physics and the task, as plain data.

A ``RobotCell`` is frozen and JSON-round-trippable (``to_dict`` / ``from_dict``, ``to_json`` /
``from_json``); ``simulate``, ``check_buildable`` and ``plan_build`` take one (default: the
registered default arm, ``sim.arms``), and ``BuildCell`` builds it in a ``SimWorld``. What a
run does with the cell (seed, faults, how many bricks, where to write) is the run's; the
bricks themselves are the design's. Importing this module imports no simulator.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace

import numpy as np

from workbench.planning.arm_model import ArmModel
from workbench.planning.cycle import CycleSettings
from workbench.planning.gripper import GripperModel
from workbench.planning.layout import Layout, Mount, plan_layout

from .arms import DEFAULT_ARM, arm_cycle, arm_mount, arm_parts
from .belt import ConveyorSpec
from .camera_model import SAMPLE_OFFSET_PX, CameraSpec
from .physics import PhysicsSettings
from .task_settings import TaskSettings

__all__ = ["RobotCell"]

_INF = math.inf
# allowed ranges of the numeric fields: (low, high, low included, high included)
_RANGES = {
    "gripper": {"tip_below_tcp_m": (0, 0.1, True, True), "pad_margin_m": (0, 0.01, True, True),
                "clearance_m": (0, 0.05, True, True), "max_opening_m": (0, 0.5, False, True),
                "force_n": (0, 1000, False, True), "lateral_friction": (0, 5, True, True),
                "spinning_friction": (0, 5, True, True), "finger_speed_m_s": (0, 5, False, True),
                "contact_stiffness_n_m": (0, 1e9, False, True), "contact_damping": (0, 1e6, True, True),
                "mass_kg": (0, 100, True, True), "min_force_n": (0, 1000, True, True),
                "max_force_n": (0, 1000, False, True)},
    "mount": {"pedestal_height_m": (0, 2, True, True), "pedestal_half_xy_m": (0, 1, False, True),
              "azimuth_step_deg": (0, 360, False, True)},
    "belt": {"top_z_m": (0, 2, False, True), "width_m": (0, 1, False, True), "speed_m_s": (0, 5, False, True),
             "max_lateral_offset_m": (0, 0.5, True, True), "max_yaw_deg": (0, 90, True, True),
             "overrun_m": (0, 1, True, True)},
    "camera": {"height_m": (0, 5, False, True), "width_px": (1, 8192, True, True), "height_px": (1, 8192, True, True),
               "fy_px": (0, 1e5, False, True), "near_m": (0, 5, False, True), "far_m": (0, 50, False, True),
               "depth_noise_m": (0, 0.1, True, True)},
    "physics": {"time_step_s": (0, 0.1, False, True), "solver_iterations": (1, 10000, True, True),
                "gravity_m_s2": (0, 100, True, True), "arm_position_gain": (0, 10, False, True),
                "arm_velocity_gain": (0, 10, True, True)},
    "task": {"grasp_timeout_s": (0, _INF, False, False), "release_timeout_s": (0, _INF, False, False),
             "settle_hold_s": (0, _INF, True, False), "release_clearance_m": (0, 0.05, True, True), "settle_timeout_s": (0, _INF, False, False),
             "max_attempts": (1, 100, True, True), "perception_retries": (0, 100, True, True),
             "slip_tolerance_m": (0, 1, False, True), "slip_tolerance_deg": (0, 180, False, True),
             "placed_tolerance_m": (0, 1, False, True), "placed_tilt_deg": (0, 90, False, True),
             "disturbance_tolerance_m": (0, 1, False, True), "collapse_tolerance_m": (0, 1, False, True),
             "freeze_below_layers": (0, 10000, True, True), "camera_clearance_m": (0, 5, True, True),
             "roi_half_size_m": (0, 5, False, True), "approach_clearance_m": (0, 0.1, True, True)},
}
_CHOICES = {("task", "pose_source"): ("perception", "truth"), ("camera", "renderer"): ("auto", *SAMPLE_OFFSET_PX)}


def _default_arm() -> ArmModel:
    return arm_parts(DEFAULT_ARM)[0]


def _default_gripper() -> GripperModel:
    return arm_parts(DEFAULT_ARM)[1]


@dataclass(frozen=True)
class RobotCell:
    """Everything about the cell a build runs in.

    arm: the arm's model (``planning.arm_model.ArmModel``: its registered name, which also
    picks the simulated arm, joint limits, home posture, reach envelope, wrist model); gripper:
    its hand (``planning.gripper.GripperModel``: pads, body boxes, force and contact); mount:
    the pedestal and the placement rule, or a fixed base pose (``planning.layout.Mount``);
    belt: the conveyor in the robot's base frame (``sim.belt.ConveyorSpec``; the layout places
    it in the world); camera: the depth camera above the pick station (``CameraSpec``; the cell
    aims it, so its target_m is not part of the cell); physics: the solver
    (``PhysicsSettings``); task: the task loop's settings and the cycle's
    (``TaskSettings``, ``task.cycle``: ``CycleSettings``).

    Invalid values raise ValueError naming the field (``cell.section.field``) and its allowed
    range.
    """

    arm: ArmModel = field(default_factory=_default_arm)
    gripper: GripperModel = field(default_factory=_default_gripper)
    mount: Mount = field(default_factory=Mount)
    belt: ConveyorSpec = field(default_factory=ConveyorSpec)
    camera: CameraSpec = field(default_factory=CameraSpec)
    physics: PhysicsSettings = field(default_factory=PhysicsSettings)
    task: TaskSettings = field(default_factory=TaskSettings)

    def __post_init__(self):
        problems = [f"cell.arm: {p}" for p in self.arm.problems()]
        problems += [f"cell.gripper: {p}" for p in self.gripper.problems()]
        for section, ranges in _RANGES.items():
            spec = getattr(self, section)
            optional = {f.name for f in fields(spec) if "None" in str(f.type)}
            for name, (lo, hi, lo_in, hi_in) in ranges.items():
                value = getattr(spec, name)
                if not (value is None and name in optional):
                    problems += _range_problem(f"cell.{section}.{name}", value, lo, hi, lo_in, hi_in)
        for (section, name), allowed in _CHOICES.items():
            value = getattr(getattr(self, section), name)
            if value not in allowed:
                problems.append(f"cell.{section}.{name} must be one of {list(allowed)}, got {value!r}")
        problems += self._shape_problems()
        if problems:
            raise ValueError("; ".join(problems))

    def _shape_problems(self) -> list[str]:
        out = []
        mount, belt, camera = self.mount, self.belt, self.camera
        distances = np.asarray(mount.distances_m, dtype=float)
        if distances.ndim != 1 or len(distances) == 0 or not np.all(np.isfinite(distances)) or np.any(distances <= 0):
            out.append(f"cell.mount.distances_m must be a non-empty list of distances > 0 m, got {mount.distances_m!r}")
        if np.shape(mount.ready_xy_m) != (2,) or not np.all(np.isfinite(mount.ready_xy_m)):
            out.append(f"cell.mount.ready_xy_m must be two finite numbers (x, y in the robot's frame), got "
                       f"{mount.ready_xy_m!r}")
        if (mount.base_xy_m is None) != (mount.base_yaw_rad is None):
            out.append("cell.mount.base_xy_m and cell.mount.base_yaw_rad fix the base together: give both or neither")
        elif mount.fixed and (np.shape(mount.base_xy_m) != (2,) or not np.all(np.isfinite(mount.base_xy_m))
                              or not np.isfinite(mount.base_yaw_rad)):
            out.append(f"cell.mount.base_xy_m must be two finite numbers and base_yaw_rad finite, got "
                       f"{mount.base_xy_m!r}, {mount.base_yaw_rad!r}")
        for name in ("start_xy_m", "stop_xy_m"):
            value = getattr(belt, name)
            if np.shape(value) != (2,) or not np.all(np.isfinite(value)):
                out.append(f"cell.belt.{name} must be two finite numbers (x, y in the robot's frame), got {value!r}")
        if not out and belt.length_m <= 0:
            out.append("cell.belt.start_xy_m and cell.belt.stop_xy_m must be distinct points")
        if np.shape(camera.offset_xy_m) != (2,) or not np.all(np.isfinite(camera.offset_xy_m)):
            out.append(f"cell.camera.offset_xy_m must be two finite numbers, got {camera.offset_xy_m!r}")
        if camera.far_m <= camera.near_m:
            out.append(f"cell.camera.far_m must exceed cell.camera.near_m ({camera.near_m}), got {camera.far_m}")
        if self.gripper.max_opening_m < 2 * self.gripper.clearance_m:
            out.append("cell.gripper.max_opening_m must leave room for the clearance on both sides")
        return out

    # -- what the cell implies ---------------------------------------------------------------
    @property
    def cycle(self) -> CycleSettings:
        return self.task.cycle

    def layout(self, positions_m) -> Layout:
        """Where the arm, the belt and the pick station go for a column whose brick centres are
        positions_m (N, 3): the mount's placement rule (or fixed pose) against the arm's reach."""
        return plan_layout(positions_m, self.arm.reach, self.mount, self.belt.start_xy_m, self.belt.stop_xy_m,
                           self.belt.top_z_m, tcp_above_centre_m=self.cycle.tcp_above_centre_m,
                           approach_m=self.cycle.place_approach_m)

    def fixed_at(self, layout: Layout) -> "RobotCell":
        """This cell with the arm's base fixed where ``layout`` put it."""
        return replace(self, mount=replace(self.mount, base_xy_m=tuple(layout.robot_base_xy_m),
                                           base_yaw_rad=float(layout.robot_yaw_rad)))

    @classmethod
    def for_arm(cls, name: str, **sections) -> "RobotCell":
        """The cell with the arm called name (``sim.arms``), its own hand, the mount it stands
        on and its cycle (the task's defaults otherwise); other sections as given (keyword: a
        section's value) or their defaults."""
        arm, gripper = arm_parts(name)
        sections.setdefault("mount", arm_mount(name))
        sections.setdefault("task", TaskSettings(cycle=arm_cycle(name)))
        return cls(arm=arm, gripper=gripper, **sections)

    # -- JSON ------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-ready, every section (the camera without its target, which the cell sets)."""
        out = {"arm": self.arm.to_dict()}
        for f in fields(self)[1:]:
            out[f.name] = _plain(asdict(getattr(self, f.name)))
        del out["camera"]["target_m"]
        return out

    @classmethod
    def from_dict(cls, data) -> "RobotCell":
        """The cell ``to_dict`` wrote, or part of one: missing sections and fields are those of
        the default cell of the named arm (``arm.name``, default the registered default arm).
        Unknown sections or fields, wrong types and values out of range raise ValueError naming
        them."""
        if not isinstance(data, dict):
            raise ValueError(f"a robot cell must be a JSON object (mapping), got {type(data).__name__}")
        unknown = sorted(set(data) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"unknown section(s) {unknown} of the robot cell; known: {[f.name for f in fields(cls)]}")
        arm_data = data.get("arm", {})
        if not isinstance(arm_data, dict):
            raise ValueError("cell.arm must be a mapping")
        base = cls.for_arm(str(arm_data.get("name", DEFAULT_ARM)))
        sections = {"arm": _arm_from_dict(base.arm, arm_data)}
        for f in fields(cls)[1:]:
            if f.name in data:
                sections[f.name] = _section_from_dict(f"cell.{f.name}", getattr(base, f.name), data[f.name],
                                                      exclude=("target_m",) if f.name == "camera" else ())
        return replace(base, **sections)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_json(cls, text: str) -> "RobotCell":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"the robot cell is not valid JSON: {error}") from error
        return cls.from_dict(data)


def _range_problem(name, value, lo, hi, lo_in, hi_in) -> list[str]:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) and \
        np.isfinite(value) and (value >= lo if lo_in else value > lo) and (value <= hi if hi_in else value < hi)
    if ok:
        return []
    interval = f"{'[' if lo_in else '('}{lo}, {hi}{']' if hi_in else ')'}"
    return [f"{name} must be in {interval}, got {value!r}"]


def _plain(value):
    """Tuples to lists, recursively (what JSON makes of them)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def _tuples(value):
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _arm_from_dict(base: ArmModel, data: dict) -> ArmModel:
    try:
        return ArmModel.from_dict({**base.to_dict(), **data})
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"cell.arm: {error}") from error


def _section_from_dict(name: str, base, data, exclude=()):
    """``base`` (a frozen dataclass) with the fields data gives, each of the type of base's."""
    if not isinstance(data, dict):
        raise ValueError(f"{name} must be a mapping, got {type(data).__name__}")
    known = [f.name for f in fields(base) if f.name not in exclude]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(f"unknown field(s) {', '.join(f'{name}.{k}' for k in unknown)}; known: {known}")
    kinds = {f.name: str(f.type) for f in fields(base)}
    values = {}
    for key, value in data.items():
        template = getattr(base, key)
        where = f"{name}.{key}"
        if is_dataclass(template):
            values[key] = _section_from_dict(where, template, value)
            continue
        values[key] = _typed(where, template, value, integer=kinds[key].startswith("int"))
    try:
        return replace(base, **values)
    except ValueError as error:  # a section that checks itself (CycleSettings)
        raise ValueError(f"{name}: {error}") from error


def _typed(where: str, template, value, integer: bool):
    """value as the type of the default template (None allowed where it may be None; integer:
    the field is declared an integer)."""
    if value is None:
        return None
    if isinstance(template, bool) or (template is None and isinstance(value, bool)):
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        return value
    if isinstance(template, str):
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a string, got {value!r}")
        return value
    if isinstance(template, tuple) or (template is None and isinstance(value, list)):
        if not isinstance(value, list):
            raise ValueError(f"{where} must be a list, got {value!r}")
        return _tuples(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be a number, got {value!r}")
    if integer or isinstance(template, int):
        if not float(value).is_integer():
            raise ValueError(f"{where} must be an integer, got {value!r}")
        return int(value)
    return float(value)
