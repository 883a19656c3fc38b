"""Fast straight walking: the timing of a commanded speed stays within the robot's limits, and a short walk at
0.7 m/s (the issue-17 target; `bench/bench_speed.py` searches the real maximum over 20 steps) does not fall."""

from __future__ import annotations

import math

import numpy as np
import pytest

import locoqp.solver  # noqa: F401  (before locoqp.control)
from locoqp.robots import Robot
from locoqp.robots.structure import pendulum_time_s
from locoqp.scenarios import walking as W
from locoqp.simulation import Plant

FAST_MPS = 0.7


@pytest.mark.parametrize("name", ["talos", "atlas"])
def test_fast_speed_timing_walks_the_speed_within_the_step_and_support_limits(name):
    robot = Robot.load(name)
    L = W.straight_limits(robot, FAST_MPS)
    step_m = FAST_MPS * L.step_duration_s
    assert step_m == pytest.approx(0.95 * robot.walking.max_step_length, rel=1e-9)
    assert L.single_support_s >= pendulum_time_s(robot.walking_com_height_m) - 1e-12
    # the configured single / double support ratio is kept
    w = robot.walking
    assert L.double_support_s / L.single_support_s == pytest.approx(w.double_support_s / w.single_support_s, rel=1e-9)


def test_step_length_beyond_the_limit_is_refused_with_the_field():
    robot = Robot.load("talos")
    with pytest.raises(W.WalkingScenarioError, match="step_length_m"):
        W.straight_limits(robot, FAST_MPS, step_length_m=1.01 * robot.walking.max_step_length)
    with pytest.raises(W.WalkingScenarioError, match="single support"):
        W.straight_limits(robot, 3.0, step_length_m=robot.walking.max_step_length)


def test_talos_walks_six_steps_at_0_7_mps_without_a_fall():
    robot = Robot.load("talos")
    fp, goal = W.plan_footsteps(robot, "straight", steps=6, speed_mps=FAST_MPS)
    run = W.run_walk(robot, W.build_plan(robot, fp), Plant(robot, visual_meshes=False), goal=goal, scenario="fast")
    s = run.summary
    assert not run.outcome.fell
    assert s["steps_completed"] == s["steps_planned"] == 6
    # the steady steps (2..3) advance at the commanded speed: true sole x at settle over the touch-down times
    a, b = run.controller.records[2], run.controller.records[3]
    v = (b.landed[0] - a.landed[0]) / (b.t_touchdown_s - a.t_touchdown_s)
    assert math.isfinite(v) and v == pytest.approx(FAST_MPS, rel=0.1)
    assert s["goal_error_m"] < 0.02
    assert np.all(np.isfinite(run.outcome.log.arrays()["tau"]))
