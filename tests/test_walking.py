"""Closed-loop walking in MuJoCo: the WalkingController on each built-in robot, short walks.

Oracles: the simulator's true state (sole poses from MuJoCo's state through the robot model) against
the footstep plan; falls detected by the scenario runner (base height, non-foot contact).
"""

from __future__ import annotations

import numpy as np
import pytest

from locoqp.robots import Robot, builtin_robots
from locoqp.simulation import Plant
from locoqp.simulation.terrain import Box, Terrain

import locoqp.solver  # noqa: F401  (before locoqp.control: see locoqp.control.walking)
from locoqp.control.walking import WalkingController
from locoqp.control.whole_body import ControllerError
from locoqp.scenarios import walking as W

# every built-in robot (Romeo too: its sole centre, walking COM height and longest step are derived from its low
# torque limits, robots/README.md)
ROBOTS = list(builtin_robots())
# the 10 cm stair tests: the robots whose step limits were tuned on stairs (Romeo's and iCub's derived step height,
# 0.12 leg lengths, is 8 and 5.7 cm)
STAIR_ROBOTS = ["atlas", "talos"]
LANDING_TOLERANCE_M = 0.03
GOAL_TOLERANCE_M = 0.05
TORQUE_EXCESS_TOLERANCE_NM = 1e-5  # WholeBodyControllerParams.torque_limit_tolerance_Nm


def _assert_qp_torques_within_limits(run):
    """Every tick's QP torque within the torque limits before the clamp (the commanded torque is clamped)."""
    excess = run.outcome.log.arrays()["torque_excess_Nm"]
    assert excess.max() <= TORQUE_EXCESS_TOLERANCE_NM, f"QP torque beyond the limits by {excess.max():.3g} N m"


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return Robot.load(request.param)


def _walk(robot, footsteps, terrain=None):
    height_fn = terrain.height if terrain is not None else None
    plan = W.build_plan(robot, footsteps, height_fn=height_fn)
    plant = Plant(robot, terrain=terrain, visual_meshes=False)
    fl, fr = footsteps.final_left, footsteps.final_right
    m = 0.5 * (fl.position + fr.position)
    return W.run_walk(robot, plan, plant, goal=(m[0], m[1], 0.5 * (fl.yaw + fr.yaw)), scenario="test")


def _assert_walked_to_the_goal_level(robot, run, z_goal_m):
    """No fall, every planned step, the goal reached, both soles on the goal's level (W, m) at the end."""
    s = run.summary
    assert not run.outcome.fell, f"{robot.name} fell at t = {run.outcome.fall_time_s}"
    assert s["steps_completed"] == s["steps_planned"]
    assert s["goal_error_m"] < GOAL_TOLERANCE_M
    _assert_qp_torques_within_limits(run)
    for side in ("left", "right"):
        p, _ = run.controller.true_sole(side)
        assert p[2] == pytest.approx(z_goal_m, abs=0.01), f"{side} sole not at z = {z_goal_m} m: z = {p[2]:.3f} m"


def test_walks_three_steps_on_flat_ground_without_falling_and_lands_where_planned(robot):
    fp, _ = W.plan_footsteps(robot, "straight", steps=3, speed_mps=0.25)
    run = _walk(robot, fp)
    s = run.summary
    assert not run.outcome.fell, f"{robot.name} fell at t = {run.outcome.fall_time_s}"
    assert s["steps_completed"] == s["steps_planned"] == 3
    assert s["landing_error_max_m"] < LANDING_TOLERANCE_M
    assert s["goal_error_m"] < GOAL_TOLERANCE_M
    # it walked: the feet moved forward by the planned distance (about 2 step lengths)
    (pl, _), (pr, _) = run.controller.true_sole("left"), run.controller.true_sole("right")
    assert 0.5 * (pl[0] + pr[0]) > 0.3
    # every tick solved by the QP (no safe fallback) and within the torque limits before the clamp
    paths = run.outcome.log.arrays()["path"]
    assert np.sum(paths == 3) == 0, f"{np.sum(paths == 3)} safe-fallback ticks"
    _assert_qp_torques_within_limits(run)


STAIR_UP_ROBOTS = [pytest.param(name, 0.1) for name in STAIR_ROBOTS]  # Atlas: with a toe-off of the trailing foot


@pytest.mark.parametrize("robot_name", STAIR_ROBOTS)
@pytest.mark.parametrize("riser_x", [0.28, 0.30, 0.32])
def test_a_step_up_lands_just_past_the_riser_edge_margin(robot_name, riser_x):
    # the climbing foot's heel (the footprint inflated by the edge margin) lands within 1 cm past the riser,
    # not farther: a longer step up costs the stance knee on the upper tread torque (Atlas saturates)
    from locoqp.planning.footsteps import StepLimits

    robot = Robot.load(robot_name)
    L = StepLimits.from_robot(robot)
    heel = min(x for x, _ in L.foot_polygon) - L.foothold_edge_margin_m
    terrain = Terrain.stairs(start_x=riser_x, n_steps=1, rise_m=0.1, run_m=0.3, landing_m=1.0, descend=False)
    fp, _ = W.plan_footsteps(robot, "goal", goal=(0.75, 0.0, 0.0), height_fn=terrain.height)
    ups = []
    for st in fp.steps:
        stance = fp.foot_pose_at(st.side.other, st.t_liftoff_s)
        if st.position[2] > stance.position[2] + 0.05:
            ups.append(st.position[0] + heel)
    assert len(ups) == 1
    assert riser_x - 1e-9 <= ups[0] < riser_x + 0.01


@pytest.mark.parametrize("robot_name, rise_m", STAIR_UP_ROBOTS)
def test_climbs_one_stair_and_stands_on_it(robot_name, rise_m):
    robot = Robot.load(robot_name)
    terrain = Terrain.stairs(start_x=0.3, n_steps=1, rise_m=rise_m, run_m=0.3, landing_m=1.0, descend=False)
    fp, _ = W.plan_footsteps(robot, "goal", goal=(0.7, 0.0, 0.0), height_fn=terrain.height)
    assert max(s.position[2] for s in fp.steps) == pytest.approx(rise_m)
    _assert_walked_to_the_goal_level(robot, _walk(robot, fp, terrain), rise_m)


@pytest.mark.parametrize("robot_name", STAIR_ROBOTS)
def test_walks_down_one_10cm_stair_and_stands_below_it(robot_name):
    robot = Robot.load(robot_name)
    # a 10 cm platform under the start, its edge 0.3 m ahead; the goal on the ground beyond it
    terrain = Terrain([Box((-0.6, 0.0, 0.05), (1.8, 1.5, 0.1))])
    fp, _ = W.plan_footsteps(robot, "goal", goal=(0.7, 0.0, 0.0), height_fn=terrain.height)
    assert fp.initial_left.position[2] == pytest.approx(0.1, abs=0.005)
    assert fp.initial_right.position[2] == pytest.approx(0.1, abs=0.005)
    assert min(s.position[2] for s in fp.steps) == pytest.approx(0.0)
    _assert_walked_to_the_goal_level(robot, _walk(robot, fp, terrain), 0.0)


def test_step_without_plan_is_refused():
    robot = Robot.load(ROBOTS[0])
    ctrl = WalkingController(robot)
    with pytest.raises(ControllerError, match="no plan"):
        ctrl.step(0.0, robot.q_nominal, np.zeros(robot.nv))


def test_speed_beyond_the_step_limits_is_refused_with_the_limit():
    robot = Robot.load(ROBOTS[0])
    with pytest.raises(W.WalkingScenarioError, match="beyond"):
        W.straight_limits(robot, 5.0)
