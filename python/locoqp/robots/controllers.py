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

`balance_controller` and `walking_controller` build the controllers; the scenarios use these. The references they
hold the robot to (the ZMP LQR planner, the standing and walking postures) are in `locoqp.robots.references`.
"""

from __future__ import annotations

from locoqp.control.balance import BalanceController
from locoqp.control.walking import WalkingController

from .references import com_W, standing_posture


def balance_controller(robot, **overrides):
    """`BalanceController` of the robot (``overrides`` win) in its `standing_posture`, balancing about that posture's
    COM (x, y) in W: the point the posture reference holds the COM over. That is the robot standing at its nominal
    stance, as the scenarios start it; ``zmp_target=None`` balances about the centre of the measured support polygon
    instead (BalanceController's default), which a robot whose nominal COM is off that centre (iCub's, 5.8 cm behind
    it, over its heels) can only reach against its posture task."""
    q, h = standing_posture(robot)
    com = com_W(robot, q)
    return BalanceController(robot, **{"zmp_target": com[:2], "q_reference": q, "com_height": h, **overrides})


def walking_controller(robot, plan=None, **overrides):
    """`WalkingController` of the robot (``overrides`` win). The plan's ZMP LQR should come from
    `locoqp.robots.references.zmp_planner`
    (``WalkingPlan.build(..., zmp_planner=zmp_planner(robot, h))``; ``WalkingPlan.from_goal`` does so)."""
    return WalkingController(robot, plan, **overrides)
