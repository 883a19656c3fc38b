"""The recovery step's limits derived from the robot (locoqp.control.walking.recovery_step_width_m and
recovery_planner_params), checked against the kinematics written out again here by joint name."""

import math

import numpy as np
import pinocchio as pin
import pytest

from locoqp.control.walking import RECOVERY_ABDUCTION_FRACTION, recovery_planner_params, recovery_step_width_m
from locoqp.robots import Robot

# the hip roll (abduction) joints, by name, of the two robots
HIP_ROLL = {"talos": ("leg_left_2_joint", "leg_right_2_joint"), "atlas": ("l_leg_hpx", "r_leg_hpx")}


@pytest.mark.parametrize("name", sorted(HIP_ROLL))
def test_recovery_step_width_is_the_hips_abduction_reach(name):
    robot = Robot.load(name)
    m, d, q = robot.model, robot.model.createData(), robot.q_nominal
    pin.forwardKinematics(m, d, q)
    soles = robot.contact_points_world(q)
    y = {s: float(np.mean(np.asarray(soles[s])[:, 1])) for s in ("left", "right")}
    z = {s: float(np.mean(np.asarray(soles[s])[:, 2])) for s in ("left", "right")}
    expected = abs(y["left"] - y["right"])
    for side, joint in zip(("left", "right"), HIP_ROLL[name]):
        j = m.getJointId(joint)
        iq = m.joints[j].idx_q
        limit = min(abs(m.lowerPositionLimit[iq]), abs(m.upperPositionLimit[iq]))
        expected += (d.oMi[j].translation[2] - z[side]) * math.sin(RECOVERY_ABDUCTION_FRACTION * limit)
    assert recovery_step_width_m(robot) == pytest.approx(expected, abs=1e-9)
    # wider than the walking gait's limit, and the stepper is given it (with the reach that goes with it)
    rp = recovery_planner_params(robot, 0.9)
    assert rp.stepper.max_step_width_m == pytest.approx(max(expected, robot.walking.max_step_width))
    assert rp.stepper.max_step_width_m > robot.walking.max_step_width
    assert rp.stepper.max_step_reach_m == pytest.approx(math.hypot(rp.stepper.max_step_length_m, expected))


def test_the_walk_re_planned_from_a_stance_wider_than_the_gait_first_closes_it():
    """After an abduction-wide recovery step (Talos: feet 0.6 m apart sideways, the gait allows 0.35 m) the plan to
    the goal brings the foot farther from the goal back beside the other first; without that closing step
    (close_wide_stance=False, the negative control) the planner finds no plan."""
    from locoqp.planning import StepLimits
    from locoqp.planning.footsteps import FootstepPlanner, FootstepPlanningError
    from locoqp.vocabulary import FootPose, Side

    limits = StepLimits.from_robot(Robot.load("talos"))
    left = FootPose(Side.LEFT, np.array([0.3, 0.1, 0.0]), 0.0)
    right = FootPose(Side.RIGHT, np.array([0.3, -0.5, 0.0]), 0.0)
    planner = FootstepPlanner(limits)
    with pytest.raises(FootstepPlanningError, match="max_step_width_m"):
        planner.plan_to_goal(left, right, (1.5, 0.0, 0.0), close_wide_stance=False)
    plan = planner.plan_to_goal(left, right, (1.5, 0.0, 0.0))
    first = plan.steps[0]
    assert first.side is Side.RIGHT  # the foot farther from the goal
    np.testing.assert_allclose(first.position[:2], [0.3, 0.1 - limits.nominal_step_width_m], atol=1e-12)
    end = {s.side: s.position for s in plan.steps}
    assert abs(end[Side.LEFT][1] - end[Side.RIGHT][1]) <= limits.max_step_width_m + 1e-9
