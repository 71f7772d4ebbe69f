"""The physics of a simulated build, without a simulator: the solver's settings and the
bricks' contact properties (``sim.world`` applies them)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PhysicsSettings", "BrickMaterial"]


@dataclass(frozen=True)
class PhysicsSettings:
    """Solver settings; the defaults are the ones measured in docs/simulation.md to keep a
    17-layer column from sinking or sliding by more than 1 mm."""

    time_step_s: float = 1.0 / 240.0
    solver_iterations: int = 50
    gravity_m_s2: float = 9.81
    # a brick at rest for 2 s sleeps (drops out of the solver) until a moving body touches it:
    # the resting layers were most of the cost of a step (docs/simulation.md)
    sleeping: bool = True
    # joint motor gains of the arm's position servo
    arm_position_gain: float = 0.6
    arm_velocity_gain: float = 1.0


@dataclass(frozen=True)
class BrickMaterial:
    """Dimensions and contact properties of the bricks (length, width, height in metres)."""

    dims_m: tuple = (0.10, 0.05, 0.025)
    mass_kg: float = 0.25
    lateral_friction: float = 0.8
    spinning_friction: float = 0.001
    rolling_friction: float = 0.0
    restitution: float = 0.0
    # collision boxes this much shorter and narrower than the brick (docs/simulation.md): the
    # polygon presets put neighbouring corners at exactly zero clearance, and a brick set down
    # 0.1 mm into a neighbour's corner was pushed out in steps, creeping millimetres (a design
    # with corner_gap_m leaves the joint in the design itself; this is the bricks' tolerance)
    joint_clearance_m: float = 0.0005

    def __post_init__(self):
        width = float(min(self.dims_m[:2]))
        if not 0.0 <= self.joint_clearance_m < width / 2:
            raise ValueError(f"joint_clearance_m must be in [0, {width / 2}) m, got {self.joint_clearance_m}")
