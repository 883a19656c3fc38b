"""References the controllers hold a robot to, from its config and model: the ZMP LQR planner (its Q from
gains.weights.com), the standing posture and the walking posture (the nominal pose with the COM lowered to the
walking height by the IK).

The controllers (`locoqp.control`) and the walking plans (`locoqp.planning.walking_plan`) build their ZMP LQR here;
`locoqp.robots.controllers` builds the controllers themselves.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from locoqp.planning.posture_ik import IkTargets, PostureIk
from locoqp.planning.zmp import ZmpPlanner

KNEE_SEED_BEND_RAD = 0.3


def zmp_planner(robot, com_height_m: float):
    """The ZMP LQR planner of the robot: Q = gains.weights.com x I (1/m^2), R = 0, at ``com_height_m``."""
    return ZmpPlanner(com_height=float(com_height_m), Q=float(robot.gains.weights["com"]) * np.eye(2))


def standing_posture(robot) -> tuple:
    """(q (nq,), COM height m) the robot balances in: its walking posture when that lowers the nominal pose (legs
    straighter than a step allows: a straight knee cannot lower the hips to absorb a push; G1's URDF pose fell to a
    0.15 m/s push from the front, its walking posture recovers it), else the nominal pose (Talos, Atlas, Romeo)."""
    if float(robot.com_nominal_W[2] - robot.walking_com_height_m) <= 1e-4:
        return robot.q_nominal.copy(), float(robot.com_height_m)
    return robot.walking_posture.copy(), float(robot.walking_com_height_m)


def com_W(robot, q) -> np.ndarray:
    return np.array(pin.centerOfMass(robot.model, robot.model.createData(), q))


def lowered_posture(robot) -> np.ndarray:
    """See `Robot.walking_posture`."""
    if float(robot.com_nominal_W[2] - robot.walking_com_height_m) <= 1e-4:
        return robot.q_nominal.copy()
    return posture_at_com_height(robot, robot.walking_com_height_m)


def posture_at_com_height(robot, com_height_m: float) -> np.ndarray:
    """The nominal pose with the COM moved to ``com_height_m`` above the soles (feet at their nominal poses, pelvis
    level), by the IK. Lowering starts from a seed whose knees are bent by KNEE_SEED_BEND_RAD toward the middle of
    their range (a straight knee is a singular point where the IK cannot lower the hips)."""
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
