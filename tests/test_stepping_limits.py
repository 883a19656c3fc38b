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
