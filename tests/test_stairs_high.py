"""20 cm stairs (issue 17): when the COM changes height across a riser, the toe-off of the foot that leaves a
tread at another height than the stance foot's, and a Talos walk up and down one 20 cm riser
(`bench/bench_stairs.py --layouts` measures both robots over 9 layouts)."""

from __future__ import annotations

import numpy as np
import pytest

import locoqp.solver  # noqa: F401  (before locoqp.control)
from locoqp.planning.footsteps import StepLimits
from locoqp.robots import Robot
from locoqp.scenarios import SCENARIOS
from locoqp.scenarios import walking as W
from locoqp.simulation import Plant
from locoqp.simulation.terrain import Box, Terrain

RISE_M = 0.2


def _terrain(down: bool) -> Terrain:
    """One 20 cm riser 0.3 m ahead: a step up onto a tread, or the edge of a platform the robot starts on."""
    if down:
        return Terrain([Box((0.3 - 0.9, 0.0, 0.5 * RISE_M), (1.8, 1.5, RISE_M))])
    return Terrain.stairs(start_x=0.3, n_steps=1, rise_m=RISE_M, run_m=0.3, landing_m=1.0, descend=False)


def _footsteps(robot, terrain):
    limits = StepLimits.from_robot(robot, max_step_up_m=RISE_M + 1e-6, max_step_down_m=RISE_M + 1e-6)
    fp, _ = W.plan_footsteps(robot, "goal", goal=(0.7, 0.0, 0.0), height_fn=terrain.height, limits=limits)
    return fp


def _cross(fp, down: bool):
    """The step that first puts a foot on the other level (the leading foot) and the trailing foot's step."""
    moved = [s for s in fp.steps if abs(s.position[2] - s.start.position[2]) > 0.5 * RISE_M]
    return moved[0], moved[1]


@pytest.fixture(scope="module")
def talos():
    return Robot.load("talos")


@pytest.fixture(scope="module", params=[False, True], ids=["up", "down"])
def talos_stair_plan(request, talos):
    terrain = _terrain(request.param)
    fp = _footsteps(talos, terrain)
    return request.param, terrain, W.build_plan(talos, fp, height_fn=terrain.height)


def test_com_height_change_is_timed_for_the_leg_that_needs_the_reach(talos_stair_plan):
    # up: about half raised at the trailing foot's lift-off (its leg still reaches the lower tread on its toes);
    # down: lowered during the leading foot's swing, all but done at its touch-down (its leg reaches the lower
    # tread with a bent knee)
    down, _, plan = talos_stair_plan
    lead, trail = _cross(plan.footsteps, down)
    z0 = plan.com_height_reference(plan.t_start_s)[0]
    z1 = plan.com_height_reference(plan.t_end_s)[0]
    assert z1 - z0 == pytest.approx(-RISE_M if down else RISE_M, abs=1e-3)  # the start stance: 0.1 mm off

    def done(t):
        return (plan.com_height_reference(t)[0] - z0) / (z1 - z0)

    if down:
        assert done(lead.t_liftoff_s) < 0.01 and done(lead.t_touchdown_s) > 0.9
    else:
        assert 0.4 < done(trail.t_liftoff_s) < 0.6


def test_the_foot_leaving_a_tread_at_another_height_pivots_on_its_toes(talos_stair_plan):
    # climbing, the trailing foot on the lower tread; descending, the trailing foot on the platform
    down, _, plan = talos_stair_plan
    _, trail = _cross(plan.footsteps, down)
    assert sorted(plan.toe_offs) == [trail.index]
    toe = plan.toe_offs[trail.index]
    assert toe.t_end_s == trail.t_liftoff_s and toe.pitch_rad == plan.footsteps.limits.toe_off_pitch_rad


def test_talos_walks_one_20cm_riser_and_stands_on_the_goal_level(talos, talos_stair_plan):
    down, terrain, plan = talos_stair_plan
    fp = plan.footsteps
    m = 0.5 * (fp.final_left.position + fp.final_right.position)
    run = W.run_walk(talos, plan, Plant(talos, terrain=terrain, visual_meshes=False), goal=(m[0], m[1], 0.0),
                     scenario="stair-20cm")
    s = run.summary
    assert not run.outcome.fell, f"fell at t = {run.outcome.fall_time_s}"
    assert s["steps_completed"] == s["steps_planned"]
    assert s["goal_error_m"] < 0.05
    for side in ("left", "right"):
        z = run.controller.true_sole(side)[0][2]
        assert z == pytest.approx(0.0 if down else RISE_M, abs=0.01)
    assert np.all(np.isfinite(run.outcome.log.arrays()["tau"]))


@pytest.mark.parametrize("riser_x, goal_x", [(0.28, 0.65), (0.32, 0.75)])
def test_a_trailing_foot_climbing_a_riser_lands_at_most_3_4_of_a_step_ahead_of_the_stance_foot(talos, riser_x, goal_x):
    terrain = Terrain.stairs(start_x=riser_x, n_steps=1, rise_m=RISE_M, run_m=0.3, landing_m=1.0, descend=False)
    limits = StepLimits.from_robot(talos, max_step_up_m=RISE_M + 1e-6, max_step_down_m=RISE_M + 1e-6)
    fp, _ = W.plan_footsteps(talos, "goal", goal=(goal_x, 0.0, 0.0), height_fn=terrain.height, limits=limits)
    lead, trail = _cross(fp, down=False)
    stance = fp.foot_pose_at(trail.side.other, trail.t_liftoff_s)
    assert stance.position[2] == pytest.approx(trail.position[2]) == pytest.approx(RISE_M, abs=1e-6)
    ahead = (trail.position - stance.position) @ stance.rotation[:, 0]
    assert ahead <= 0.75 * limits.max_step_length_m + 1e-9
    final = 0.5 * (fp.final_left.position + fp.final_right.position)
    assert final[0] == pytest.approx(goal_x, abs=1e-6)  # still at the goal (the planner adds steps)


def test_a_climb_between_tilted_rough_footholds_is_not_held_to_the_riser_rule():
    # the 3/4-step rule is for a riser between level treads; on rough ground (Atlas' rough preset, 5 cm, seed 176)
    # step 5 climbs 2.1 cm (above toe_off_min_rise_m) onto a foothold tilted 0.013 rad, 0.35 m ahead of the stance
    # foot (beyond 3/4 of a step), which the planner keeps. (Seed 13's plan no longer has such a climb, so the test
    # passed whatever the rule read: the climb is asserted below.)
    atlas = Robot.load("atlas")
    spec = SCENARIOS["rough"]
    terrain = Terrain.rough(176, amplitude_m=0.05)
    fp, _ = W.plan_footsteps(atlas, spec.route, steps=spec.steps, speed_mps=spec.speed_mps, goal=spec.goal,
                             height_fn=terrain.height)
    assert len(fp.steps) == spec.steps
    L = fp.limits

    def tilted_climb_beyond_3_4_of_a_step(s):
        stance = fp.foot_pose_at(s.side.other, s.t_liftoff_s)
        ahead = (s.position - stance.position) @ stance.rotation[:, 0]
        return (s.position[2] - s.start.position[2] >= L.toe_off_min_rise_m and max(abs(s.pitch), abs(s.roll)) > 1e-3
                and abs(s.position[2] - stance.position[2]) <= 0.01 and ahead > 0.75 * L.max_step_length_m)

    assert any(tilted_climb_beyond_3_4_of_a_step(s) for s in fp.steps)
