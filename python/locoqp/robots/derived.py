"""Defaults derived from the robot's own model: step limits, timing, the walking COM height, IK weights.

Each [walking] key the config does not give is a fraction of one of the robot's sizes (from
`locoqp.robots.structure`): L the leg length (hip to sole, straight), l_f and w_f the foot's length and width,
w_0 the nominal stance width, h the walking COM height, T_c = sqrt(h / g) the inverted pendulum's time constant.
The fractions are those of Talos (L = 0.81 m, l_f = 0.21 m, w_0 = 0.17 m, T_c = 0.30 s), whose limits were
tuned first, so a robot of other size gets limits of the same proportions:

    max_step_length   0.37 L           max_step_back        0.5 max_step_length
    nominal width     w_0              min / max width      w_0 - 0.3 w_f  /  w_0 + 0.22 L
    max_step_height   0.12 L           swing_height         0.06 L,   swing_clearance 0.6 swing_height
    edge margin       0.19 l_f         flatness tolerance   0.025 l_f
    single support    2.67 T_c         double support       0.67 T_c,  initial / final 3.33 T_c
    max_step_yaw      0.35 rad (a joint-range figure, not a length)

Walking COM height (:func:`walking_com_height`): the trailing leg must reach a foot half a longest step behind
the hip with its knee still bent: the hip may stand at most h_hip,max = sqrt((0.95 L)^2 - (s_max / 2)^2) above
the sole. The walking COM height is the nominal one lowered by what the nominal hip height exceeds that
(a straight-legged nominal pose walks with bent knees; Talos' and Atlas' bent stances are not changed). `Robot`
then raises it when the knees cannot hold the weight on one sole there (`locoqp.robots.statics`).
"""

from __future__ import annotations

import math

from .config import WalkingLimits
from .structure import KinematicStructure, pendulum_time_s

REACH_FRACTION = 0.95  # of the leg length, for the trailing leg at a longest step
ROLE_IK_WEIGHTS = {"leg": 1.0, "trunk": 10.0, "limb": 3.0, "head": 10.0, "distal": 10.0}


def walking_com_height(nominal_com_height_m: float, s: KinematicStructure, max_step_length_m: float) -> float:
    """The default walking COM height above the support plane (m), see the module doc."""
    hip_max = math.sqrt(max((REACH_FRACTION * s.leg_length_m) ** 2 - (0.5 * max_step_length_m) ** 2, 0.0))
    return float(nominal_com_height_m - max(0.0, s.hip_height_m - hip_max))


def resolve_walking(w: WalkingLimits, s: KinematicStructure, nominal_com_height_m: float) -> WalkingLimits:
    """Every None field of ``w`` filled from the robot's sizes (see the module doc)."""
    L, lf, wf, w0 = s.leg_length_m, s.foot_length_m, s.foot_width_m, s.stance_width_m
    v = {k: getattr(w, k) for k in WalkingLimits.__dataclass_fields__}

    def put(key, value):
        if v[key] is None:
            v[key] = float(value)

    put("max_step_length", 0.37 * L)
    put("max_step_back", 0.5 * v["max_step_length"])
    put("nominal_step_width", w0)
    put("min_step_width", min(v["nominal_step_width"], max(0.0, w0 - 0.3 * wf)))
    put("max_step_width", max(v["nominal_step_width"], w0 + 0.22 * L))
    put("max_step_yaw", 0.35)
    put("max_step_height", 0.12 * L)
    put("swing_height", 0.06 * L)
    put("swing_clearance", 0.6 * v["swing_height"])
    put("foothold_edge_margin", 0.19 * lf)
    put("flatness_tolerance", 0.025 * lf)
    put("com_height_m", walking_com_height(nominal_com_height_m, s, v["max_step_length"]))
    tc = pendulum_time_s(v["com_height_m"])
    put("single_support_s", 2.67 * tc)
    put("double_support_s", 0.67 * tc)
    put("initial_double_support_s", 3.33 * tc)
    put("final_double_support_s", 3.33 * tc)
    return WalkingLimits(**v)


def ik_joint_weights(s: KinematicStructure) -> dict:
    """IK posture weight per joint from its chain role (`structure.KinematicStructure.joint_roles`): the legs
    1, arms 3, trunk, head and distal joints 10 (see `locoqp.planning.posture_ik` for why the back is stiff)."""
    return {n: ROLE_IK_WEIGHTS[r] for n, r in s.joint_roles.items()}
