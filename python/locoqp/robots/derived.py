"""Defaults derived from the robot's own model: step limits, timing, the walking COM height, gains, QP weights,
IK weights.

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
    max_foot_pitch    0.41 a_p                max_foot_roll        0.38 a_r   (at least 1 mrad)

with a_p, a_r the ankle pitch and roll joints' least margin from their nominal angles to their limits
(`KinematicStructure.ankle_margin_rad`; Talos 0.861 and 0.522 rad): a foothold's slope tilts the foot by its pitch
and roll, which the ankle must turn through from its stance.

Walking COM height (:func:`walking_com_height`): the trailing leg must reach a foot half a longest step behind
the hip with its knee still bent: the hip may stand at most h_hip,max = sqrt((0.95 L)^2 - (s_max / 2)^2) above
the sole. The walking COM height is the nominal one lowered by what the nominal hip height exceeds that
(a straight-legged nominal pose walks with bent knees; Talos' and Atlas' bent stances are not changed). `Robot`
then raises it when the knees cannot hold the weight on one sole there (`locoqp.robots.statics`); a longest step
left to be derived is then cut to what the legs reach from the raised hip (Pinocchio's kinematics of the posture at
that height) within cos(0.175) = 98.5 % of L, a knee still bent by 0.35 rad (:func:`reachable_step_length`;
Romeo: hip at 0.977 L, steps cut from 0.25 to 0.17 m: at 0.25 m its trailing leg straightened, the heel lifted and
its ZMP tracking at 0.25 m/s was 0.074 m RMS with 328 contact switches in 10 steps).

Gains and QP weights (:func:`resolve_gains`): Talos' tuned values (its config, talos.toml, sets every one:
:func:`reference_gains`) carried over to a robot of walking COM height h and mass m by dynamic
similarity: with lambda = h / h_ref and mu = m / m_ref (Talos: h_ref = 0.877 m, m_ref = 90.272 kg), lengths scale
by lambda, times by sqrt(lambda) (T_c = sqrt(h / g), the pendulum's time constant, which also sets the step
timing above), accelerations not at all (~ g). A gain keeps the task's settling time a fixed fraction of T_c (so its
damping ratio is Talos'), and every QP cost term keeps its share of the cost, each error measured in the robot's
own scales:

    task gains (posture, pelvis, swing, fallback; 1/s^2, 1/s)   kp = kp_ref / lambda,  kd = kd_ref / sqrt(lambda)
    no-slip rate alpha of the contact rows (1/s; walking        alpha = alpha_ref / sqrt(lambda)
      contact_velocity_gain, standing balance_contact_velocity_gain)
    joint PD hold (N m/rad, N m s/rad), torque ~ m g h           pd_kp = pd_kp_ref mu lambda,
                                                                 pd_kd = pd_kd_ref mu lambda^1.5
    com (Q on the ZMP error, m, ~ lambda)                        Q = Q_ref / lambda^2
    posture, pelvis, swing (angular accelerations ~ 1/lambda)    w = w_ref lambda^2
    pelvis_height, pelvis_xy (linear accelerations ~ g)          w = w_ref
    slack (w_eta on the contact rows' slack, m/s^2 ~ g)          w = w_ref;  its bound slack_bound (m/s^2) too
    force (eps on |beta|^2, forces ~ min(m g, tau_k / h))       eps = eps_ref / min(mu, kappa)^2

with kappa = (tau_k / h) / (tau_k,ref / h_ref): tau_k / h is the vertical force the knee's torque limit tau_k holds
at the lever h. For a robot similar to Talos (tau_k ~ m g h) kappa = mu, the similarity law eps / mu^2. The force
term is the only one that chooses how the weight is shared between the feet and their points (the acceleration
tasks leave that free), and an uneven share is what loads a knee: a robot whose knees are weak for its weight and
height (kappa < mu) needs it held as firmly as Talos does in units of what its knees bear; one whose knees are
strong keeps the weight's unit (G1, kappa 1.7 mu: with eps / kappa^2 its 10-step walk tracked the ZMP with
0.037 m RMS, with eps / mu^2 0.034 m). Atlas (147.7 kg, knee -300 / 220 N m: tau_k / (m g h) = 0.145, Talos 0.386) with
eps_ref / mu^2 = 3.7e-9 ran its left knee at its limit for 972 of 3000 ticks after a 30 N s push from the left and
recovered only pushes up to ~22 N s from that side (Talos' 1e-8: 47.5 N s); with F_k (2.7e-8): 47.5 N s.

A joint's PD multiplier (``pd_scale``), when the config has no [gains.pd_scale] table, is its torque limit over
the knee's (at most 1): a weaker joint is softer in proportion, so that a deflection saturates it no sooner than
it saturates the knee. With a table, the joints it does not name keep factor 1.
"""

from __future__ import annotations

import functools
import math
import pathlib
from dataclasses import replace

from .config import WEIGHT_NAMES, Gains, RobotConfigError, WalkingLimits, parse_config
from .structure import KinematicStructure, pendulum_time_s

REACH_FRACTION = 0.95  # of the leg length, for the trailing leg at a longest step
# the same when the knees' torque raised the walking height: a leg of two equal segments stretched to cos(b / 2) of
# its length has its knee bent by b; the trailing knee keeps b >= 0.35 rad (20 deg) at a longest step
RAISED_MIN_KNEE_BEND_RAD = 0.35
RAISED_REACH_FRACTION = math.cos(0.5 * RAISED_MIN_KNEE_BEND_RAD)
MIN_FOOT_TILT_RAD = 1e-3  # a robot without an ankle joint of a kind still takes the (numerically) level ground
ROLE_IK_WEIGHTS = {"leg": 1.0, "trunk": 10.0, "limb": 3.0, "head": 10.0, "distal": 10.0}


def walking_com_height(nominal_com_height_m: float, s: KinematicStructure, max_step_length_m: float) -> float:
    """The default walking COM height above the support plane (m), see the module doc."""
    hip_max = math.sqrt(max((REACH_FRACTION * s.leg_length_m) ** 2 - (0.5 * max_step_length_m) ** 2, 0.0))
    return float(nominal_com_height_m - max(0.0, s.hip_height_m - hip_max))


def reachable_step_length(s: KinematicStructure, hip_height_m: float, fraction: float = RAISED_REACH_FRACTION) -> float:
    """The longest step (m) whose trailing and leading feet, half a step behind and ahead of a hip at
    ``hip_height_m``, lie within ``fraction`` of the leg's reach: 2 sqrt((fraction L)^2 - h_hip^2) (0 if none)."""
    return 2.0 * math.sqrt(max((fraction * s.leg_length_m) ** 2 - hip_height_m**2, 0.0))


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
    put("max_foot_pitch", max(MIN_FOOT_TILT_RAD, 0.41 * s.ankle_margin_rad["pitch"]))
    put("max_foot_roll", max(MIN_FOOT_TILT_RAD, 0.38 * s.ankle_margin_rad["roll"]))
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


# The reference robot of the gains and weights: Talos, whose config (talos.toml, the one source of the values) sets
# every gain and weight; its walking COM height and mass:
REFERENCE_CONFIG = pathlib.Path(__file__).resolve().parent / "data" / "talos" / "talos.toml"
REFERENCE_COM_HEIGHT_M = 0.877
REFERENCE_MASS_KG = 90.272
REFERENCE_KNEE_TORQUE_NM = 300.0  # Talos' knee torque limit (leg_*_4_joint)
GAIN_NAMES = ("posture_kp", "posture_kd", "pelvis_kp", "pelvis_kd", "swing_kp", "swing_kd", "fallback_kp",
              "fallback_kd", "pd_kp", "pd_kd", "contact_velocity_gain", "balance_contact_velocity_gain", "slack_bound")


@functools.lru_cache(maxsize=1)
def reference_gains() -> tuple[dict, dict]:
    """(gains by name, QP weights by name) of the reference config (Talos'), each one given there."""
    g = parse_config(REFERENCE_CONFIG).gains
    gains = {k: getattr(g, k) for k in GAIN_NAMES}
    missing = [k for k, v in gains.items() if v is None] + [f"weights.{k}" for k in WEIGHT_NAMES if k not in g.weights]
    if missing:
        raise RobotConfigError(f"{REFERENCE_CONFIG}: the reference config must set every gain; missing: gains."
                               + ", gains.".join(missing))
    return gains, dict(g.weights)


def gain_scale_factors(com_height_m: float, mass_kg: float, knee_torque_limit_Nm: float) -> dict:
    """Each gain's and weight's factor over Talos' value (see the module doc), by key of `Gains` and weight name."""
    lam = float(com_height_m) / REFERENCE_COM_HEIGHT_M
    mu = float(mass_kg) / REFERENCE_MASS_KG
    kappa = (float(knee_torque_limit_Nm) / float(com_height_m)) / (REFERENCE_KNEE_TORQUE_NM / REFERENCE_COM_HEIGHT_M)
    f = {}
    for k in GAIN_NAMES:
        f[k] = 1.0 / lam if k.endswith("_kp") else 1.0 / math.sqrt(lam)
    f["pd_kp"], f["pd_kd"], f["slack_bound"] = mu * lam, mu * lam**1.5, 1.0
    w = {"com": lam**-2, "posture": lam**2, "pelvis": lam**2, "swing": lam**2, "pelvis_height": 1.0,
         "pelvis_xy": 1.0, "slack": 1.0, "force": min(mu, kappa) ** -2}
    return {**f, **{f"weights.{k}": v for k, v in w.items()}}


def resolve_gains(g: Gains, com_height_m: float, mass_kg: float, torque_limit_Nm: dict,
                  knee_torque_limit_Nm: float) -> tuple[Gains, dict]:
    """(gains with every None / missing entry derived, source by key: "config" or "derived"); see the module doc.
    ``torque_limit_Nm``: joint name -> the smaller magnitude of its two limits, for the derived ``pd_scale``."""
    factor = gain_scale_factors(com_height_m, mass_kg, knee_torque_limit_Nm)
    ref_gains, ref_weights = reference_gains()
    source = {}
    vals = {}
    for k, ref in ref_gains.items():
        given = getattr(g, k)
        vals[k] = float(ref * factor[k]) if given is None else float(given)
        source[k] = "derived" if given is None else "config"
    weights = {}
    for k in WEIGHT_NAMES:
        given = g.weights.get(k)
        weights[k] = float(ref_weights[k] * factor[f"weights.{k}"]) if given is None else float(given)
        source[f"weights.{k}"] = "derived" if given is None else "config"
    if g.pd_scale:  # a [gains.pd_scale] table: the joints it does not name keep factor 1
        pd_scale = {n: float(g.pd_scale.get(n, 1.0)) for n in torque_limit_Nm}
    else:
        pd_scale = {n: min(1.0, float(t) / float(knee_torque_limit_Nm)) for n, t in torque_limit_Nm.items()}
    source["pd_scale"] = "config" if g.pd_scale else "derived"
    return replace(g, **vals, weights=weights, pd_scale=pd_scale), source
