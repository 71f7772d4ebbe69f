"""The paper's cell: a Universal Robots UR5 (CB series) with an OnRobot RG2 gripper, as the
planners see them; the one place their numbers live (``sim.ur5`` builds the simulated arm and
its hand from the same ``UR5_RG2``).

The UR5, from Universal Robots' published figures: the DH parameters of its controller; every
joint +-360 deg and 180 deg/s; 5 kg payload. The arm itself limits torques, not accelerations:
5 rad/s^2 on every joint is the value Universal Robots' own ROS 2 MoveIt configuration
(``ur_moveit_config``, ``joint_limits.yaml``) gives its time parameterisation, and ours. No jerk
limit is published; none is used.

The RG2, from OnRobot's datasheet: stroke 0 to 110 mm, gripping force 3 to 40 N, gripping
speed 38 to 127 mm/s, 0.78 kg, 213 mm from the flange to the fingertips. Its fingers swing on a
parallel linkage; here they slide (the pads stay level and square, as the linkage keeps them,
without the few millimetres the fingertips rise as they open). The pads' size (20 mm along the
brick, 10 mm thick, 30 mm tall) and the housing's boxes are our reading of the datasheet's
drawing, not published figures.
"""

from __future__ import annotations

import numpy as np

from .arm_model import ArmModel, ReachEnvelope
from .cycle import CycleSettings
from .gripper import GripperModel
from .layout import Mount
from .limits import JointLimits

__all__ = ["ROOT2DH", "FLANGE2TCP", "UR5_DH_D_M", "UR5_DH_A_M", "UR5_LIMITS", "UR5_HOME_RAD", "UR5_ARM", "RG2_HAND", "RG2_TCP_FROM_FLANGE_M",
           "RG2_MASS_KG", "UR5_PAYLOAD_KG", "UR5_MOUNT", "UR5_CYCLE", "ARM", "HAND", "MOUNT", "CYCLE"]

#: Denavit-Hartenberg parameters of the UR5 (CB series), as Universal Robots publish them.
UR5_DH_D_M = (0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823)
UR5_DH_A_M = (0.0, -0.425, -0.39225, 0.0, 0.0, 0.0)
UR5_PAYLOAD_KG = 5.0

UR5_LIMITS = JointLimits(
    q_min_rad=[-2 * np.pi] * 6,
    q_max_rad=[2 * np.pi] * 6,
    v_max_rad_s=[np.pi] * 6,
    a_max_rad_s2=[5.0] * 6,
)

#: Over the table: the upper arm up, the forearm level, the wrist pointing the tool down (the
#: tool centre point 0.49 m ahead of the base and 0.23 m above it). Every IK solution is taken on
#: this posture's branch (shoulder, elbow up, wrist), as a UR program keeps its configuration.
UR5_HOME_RAD = (0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0)

#: The RG2's tool centre point: 0.20 m out of the flange, between the pads, 10 mm above the
#: fingertips (213 mm from the flange, less the 3 mm of the pads' rounding).
RG2_TCP_FROM_FLANGE_M = 0.200
RG2_MASS_KG = 0.78

#: The controller's base frame (the DH base, in which a UR program's poses are written) in the
#: URDF's root frame (``base_link``): turned by pi about z (ur_description's
#: ``base_link-base_fixed_joint``). Its own inverse.
ROOT2DH = np.diag([-1.0, -1.0, 1.0, 1.0])
#: The tool centre point in the flange frame (DH frame 6, ``tool0``): straight out of it.
FLANGE2TCP = np.eye(4)
FLANGE2TCP[2, 3] = RG2_TCP_FROM_FLANGE_M

# Heights relative to the base (the URDF's base_link). Measured with the closed-form IK on the
# home branch for tool yaws -1.2, 0 and 1.2 rad relative to the arm (tests/planning/test_ur5.py
# re-checks points inside it), then shrunk by 0.02 m; inside 0.30 m the forearm would fold over
# the base.
UR5_TOP_DOWN_REACH = ReachEnvelope(
    z_m=(-0.35, -0.25, -0.15, -0.05, 0.05, 0.15, 0.25, 0.35, 0.45),
    r_min_m=(0.30,) * 9,
    r_max_m=(0.695, 0.705, 0.705, 0.695, 0.67, 0.635, 0.58, 0.505, 0.40),
)

# The last joint turns the hand against the base joint: at home (q6 = 0) the tool's yaw is
# -pi/2 relative to the arm.
UR5_ARM = ArmModel("ur5", UR5_LIMITS, UR5_HOME_RAD, UR5_TOP_DOWN_REACH, wrist_offset_rad=-np.pi / 2,
                   payload_kg=UR5_PAYLOAD_KG)

RG2_HAND = GripperModel(
    pad_size_m=(0.020, 0.010, 0.030),
    tip_below_tcp_m=0.010,
    pad_margin_m=0.001,
    clearance_m=0.006,
    max_opening_m=0.110,
    # the finger arms (at full opening) from the pads' top, the housing up to the flange, the
    # UR5's wrist above it; heights above the TCP
    body_boxes_m=((0.013, 0.067, 0.020, 0.090), (0.019, 0.042, 0.090, 0.200), (0.046, 0.046, 0.200, 0.300)),
    force_n=40.0,
    lateral_friction=1.0,
    spinning_friction=0.05,
    finger_speed_m_s=0.127 / 2,
    contact_stiffness_n_m=3e5,
    contact_damping=300.0,
    flat_pads=True,
    mass_kg=RG2_MASS_KG,
    min_force_n=3.0,
    max_force_n=40.0,
    name="OnRobot RG2",
)

#: On a 0.30 m pedestal: from the default 0.15 m the UR5's upper arm, swinging to the belt, met
#: the top courses of the wider presets (measured: `orthogonal` stopped at brick 72 of 153, its
#: upper arm on brick 71; 152 of 153 placed from 0.30 m). Its top 0.18 m square, the UR5's
#: 149 mm base with 15 mm to spare: placing a brick of the first course, the tool 0.02 m above
#: the ground, the wrist (``wrist_1_link``) comes down to the pedestal's top, and within 0.32 m
#: of the base it reached the corner of the default 0.24 m square (measured: `orthogonal` brick 8
#: at 0.317 m, the wrist 2.8 mm into it, the arm pushed 26 mm off and the brick slipped;
#: `concave-decagon` brick 5 at 0.291 m, 25.6 mm into it, the brick set down 75 mm off;
#: `polynomial` brick 9 at 0.295 m, 3.1 mm off). From the 0.18 m square every placement of the
#: six presets at 17 layers keeps the arm 13 mm or more from it (the pre-flight checks it).
UR5_MOUNT = Mount(pedestal_height_m=0.30, pedestal_half_xy_m=0.09)

#: The lift corner rounded wider than the cycle's default: at 5 rad/s^2 the UR5 spends longer
#: slowing into it, so more of the turn is worth cutting (planned, 17-layer `parallel`: the
#: carry 1.23x its bound at 0.12 m, 1.20x at 0.16 m, 1.19x at 0.20 m). That corner is 0.25 m or
#: more above the belt, nothing near it; the brick rises 5 cm straight first. Along the carry
#: line, high above the belt and the column's rim, the rounding reaches 0.30 m past the lift
#: point (planned, 17-layer `triangle`: the carry 1.71 -> 1.64 s, 1.29x -> 1.26x its bound;
#: further, 0.40 m, the path loses so much of its lift that the bound falls faster than the
#: time). The corner above the brick on the belt is rounded within 7 cm: the open hand comes
#: down the last 3 cm straight, its fingertips 1.15 cm above the brick's top when it does, and
#: while they are within 1 cm above it or lower the tool is at most 0.9 mm and 0.44 deg off the
#: grasp (the RG2 open 6 mm clear of each face; planned, the brick at -20 to 20 deg on the
#: belt); the pick 1.49 -> 1.44 s, 1.13x -> 1.09x its bound. The corner above the target keeps
#: 5 cm: rounded within 7 cm the carried brick, coming down on the curve, touched its placed
#: neighbour (measured: `square` 5, `concave-decagon` 12 protective stops).
UR5_CYCLE = CycleSettings(lift_blend_radius_m=0.20, lift_blend_out_m=0.30, align_blend_radius_m=0.07)

# what the arm registry (``sim.arms``) reads of an arm's planning module
ARM, HAND, MOUNT, CYCLE = UR5_ARM, RG2_HAND, UR5_MOUNT, UR5_CYCLE
