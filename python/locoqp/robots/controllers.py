"""The Robot -> controller boundary: where each [gains] key acts, and the controllers built with them.

Every value is the config's or derived from the robot (`locoqp.robots.derived.resolve_gains`: Talos' config, their one
source, scaled by COM height and mass); the controllers read ``robot.gains`` themselves (an explicit keyword argument
wins):

    posture_kp / posture_kd     WholeBodyController joint_kp / joint_kd
    pelvis_kp / pelvis_kd       WholeBodyController base_kp / base_kd
    fallback_kp / fallback_kd   WholeBodyController fallback_kp / fallback_kd (the gravity-PD fallback)
    swing_kp / swing_kd         WalkingController swing_kp / swing_kd
    weights.posture             WholeBodyController joint_weight
    weights.pelvis              WholeBodyController base_orientation_weight
    weights.pelvis_height       WholeBodyController base_height_weight
    weights.pelvis_xy           WholeBodyController base_xy_weight
    weights.force               WholeBodyController force_weight: eps on |beta|^2
    weights.swing               WalkingController leg_weight: the leg joints' rows while walking
    weights.com                 the ZMP LQR's Q = com * I (`zmp_planner`: BalanceController, the walking plans and
                                their re-plans): the COM-ZMP cost of the QP is y_bar' Q y_bar + 2 x_bar' S (A x_bar +
                                B u), and S scales with Q (R = 0)

`balance_controller` and `walking_controller` build the controllers; the scenarios use these.
"""

from __future__ import annotations

import numpy as np

KNEE_SEED_BEND_RAD = 0.3


def zmp_planner(robot, com_height_m: float):
    """The ZMP LQR planner of the robot: Q = gains.weights.com x I (1/m^2), R = 0, at ``com_height_m``."""
    from locoqp.planning import ZmpPlanner

    return ZmpPlanner(com_height=float(com_height_m), Q=float(robot.gains.weights["com"]) * np.eye(2))


def balance_controller(robot, **overrides):
    """`BalanceController` of the robot (``overrides`` win) in its `standing_posture`, balancing about that posture's
    COM (x, y) in W: the point the posture reference holds the COM over. That is the robot standing at its nominal
    stance, as the scenarios start it; ``zmp_target=None`` balances about the centre of the measured support polygon
    instead (BalanceController's default), which a robot whose nominal COM is off that centre (iCub's, 5.8 cm behind
    it, over its heels) can only reach against its posture task."""
    from locoqp.control import BalanceController

    q, h = standing_posture(robot)
    com = _com_W(robot, q)
    return BalanceController(robot, **{"zmp_target": com[:2], "q_reference": q, "com_height": h, **overrides})


def standing_posture(robot) -> tuple:
    """(q (nq,), COM height m) the robot balances in: its walking posture when that lowers the nominal pose (legs
    straighter than a step allows: a straight knee cannot lower the hips to absorb a push; G1's URDF pose fell to a
    0.15 m/s push from the front, its walking posture recovers it), else the nominal pose (Talos, Atlas, Romeo)."""
    if float(robot.com_nominal_W[2] - robot.walking_com_height_m) <= 1e-4:
        return robot.q_nominal.copy(), float(robot.com_height_m)
    return robot.walking_posture.copy(), float(robot.walking_com_height_m)


def _com_W(robot, q) -> np.ndarray:
    import pinocchio as pin

    return np.array(pin.centerOfMass(robot.model, robot.model.createData(), q))


def walking_controller(robot, plan=None, **overrides):
    """`WalkingController` of the robot (``overrides`` win). The plan's ZMP LQR should come from `zmp_planner`
    (``WalkingPlan.build(..., zmp_planner=zmp_planner(robot, h))``; ``WalkingPlan.from_goal`` does so)."""
    from locoqp.control.walking import WalkingController

    return WalkingController(robot, plan, **overrides)


def lowered_posture(robot) -> np.ndarray:
    """See `Robot.walking_posture`."""
    if float(robot.com_nominal_W[2] - robot.walking_com_height_m) <= 1e-4:
        return robot.q_nominal.copy()
    return posture_at_com_height(robot, robot.walking_com_height_m)


def posture_at_com_height(robot, com_height_m: float) -> np.ndarray:
    """The nominal pose with the COM moved to ``com_height_m`` above the soles (feet at their nominal poses, pelvis
    level), by the IK. Lowering starts from a seed whose knees are bent by KNEE_SEED_BEND_RAD toward the middle of
    their range (a straight knee is a singular point where the IK cannot lower the hips)."""
    from locoqp.planning.posture_ik import IkTargets, PostureIk

    q0 = robot.q_nominal
    drop = float(robot.com_nominal_W[2] - com_height_m)
    if abs(drop) <= 1e-6:
        return q0.copy()
    m = robot.model
    seed = q0.copy()
    for side, knee in robot.structure.knee_joint.items():
        if drop <= 1e-4:
            break
        jm = m.joints[m.getJointId(knee)]
        lo, hi = m.lowerPositionLimit[jm.idx_q], m.upperPositionLimit[jm.idx_q]
        mid = 0.5 * (lo + hi) if np.isfinite(lo) and np.isfinite(hi) else q0[jm.idx_q] + 1.0
        step = KNEE_SEED_BEND_RAD if mid >= q0[jm.idx_q] else -KNEE_SEED_BEND_RAD
        seed[jm.idx_q] = np.clip(q0[jm.idx_q] + step, lo, hi)
    ik = PostureIk.from_robot(robot, q_reference=q0)
    soles = ik.sole_poses(q0)
    com = robot.com_nominal_W.copy()
    com[2] -= drop
    targets = IkTargets({s: (soles[s].translation, soles[s].rotation) for s in soles}, com, base_yaw=0.0)
    return ik.solve(targets, q_init=seed).q
