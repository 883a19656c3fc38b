"""Footstep planner: limits, goals (straight, curve, turn, side), terrain, refusals."""

import math

import numpy as np
import pytest

from locoqp.planning.footsteps import (
    FootstepPlanner,
    FootstepPlanningError,
    Side,
    StepLimits,
    initial_feet,
)

LIMITS = StepLimits.talos()


def start_feet(width=0.17):
    return initial_feet([0.0, width / 2, 0.0], 0.0, [0.0, -width / 2, 0.0], 0.0)


def stance_frame_step(stance, swing):
    """(forward, lateral on the swing foot's side, yaw change, height change), computed independently."""
    c, s = math.cos(stance.yaw), math.sin(stance.yaw)
    R = np.array([[c, s], [-s, c]])
    d = R @ (swing.position[:2] - stance.position[:2])
    lateral = d[1] if swing.side is Side.LEFT else -d[1]
    dyaw = math.atan2(math.sin(swing.yaw - stance.yaw), math.cos(swing.yaw - stance.yaw))
    return d[0], lateral, dyaw, swing.position[2] - stance.position[2]


def assert_within_limits(plan, L):
    feet = {Side.LEFT: plan.initial_left, Side.RIGHT: plan.initial_right}
    for st in plan.steps:
        fwd, lat, dyaw, dz = stance_frame_step(feet[st.side.other], st)
        assert -L.max_step_back_m - 1e-9 <= fwd <= L.max_step_length_m + 1e-9, (st.index, fwd)
        assert L.min_step_width_m - 1e-9 <= lat <= L.max_step_width_m + 1e-9, (st.index, lat)
        assert abs(dyaw) <= L.max_step_yaw_rad + 1e-9, (st.index, dyaw)
        assert -L.max_step_down_m - 1e-9 <= dz <= L.max_step_up_m + 1e-9, (st.index, dz)
        feet[st.side] = st


def body_pose(left, right):
    m = 0.5 * (left.position + right.position)
    yaw = 0.5 * (left.yaw + right.yaw)
    return m[0], m[1], yaw


@pytest.mark.parametrize(
    "goal",
    [(2.0, 0.0, 0.0), (2.0, 1.0, 0.6), (1.5, -1.5, -1.57), (0.0, 0.0, 1.5), (0.0, 0.0, -2.5), (0.0, 0.5, 0.0), (0.0, -0.4, 0.0), (-0.3, 0.0, 0.0), (-2.0, 0.5, 0.0)],
    ids=["straight", "curve_left", "curve_right_turn", "turn_in_place_left", "turn_in_place_right", "side_left", "side_right", "back", "far_behind"],
)
def test_goal_plans_respect_step_limits_and_reach_goal(goal):
    left, right = start_feet()
    plan = FootstepPlanner(LIMITS).plan_to_goal(left, right, goal)
    assert len(plan.steps) >= 2
    assert_within_limits(plan, LIMITS)
    x, y, yaw = body_pose(plan.final_left, plan.final_right)
    assert x == pytest.approx(goal[0], abs=1e-6) and y == pytest.approx(goal[1], abs=1e-6)
    assert math.cos(yaw - goal[2]) == pytest.approx(1.0, abs=1e-9)
    # feet end side by side at the nominal width
    d = plan.final_left.position - plan.final_right.position
    assert np.linalg.norm(d[:2]) == pytest.approx(LIMITS.nominal_step_width_m, abs=1e-6)
    # sides never repeat within a plan of alternating or paired steps: no foot steps while it is the stance
    for a, b in zip(plan.steps, plan.steps[1:]):
        assert b.t_liftoff_s >= a.t_touchdown_s + LIMITS.double_support_s - 1e-9


def test_side_steps_open_with_the_leading_foot():
    left, right = start_feet()
    plan = FootstepPlanner(LIMITS).plan_to_goal(left, right, (0.0, 0.5, 0.0))
    assert plan.steps[0].side is Side.LEFT
    plan = FootstepPlanner(LIMITS).plan_to_goal(left, right, (0.0, -0.5, 0.0))
    assert plan.steps[0].side is Side.RIGHT


def test_step_timing_follows_single_and_double_support_durations():
    L = StepLimits.talos(single_support_s=0.7, double_support_s=0.3, initial_double_support_s=0.5)
    left, right = start_feet()
    plan = FootstepPlanner(L).plan_to_goal(left, right, (1.0, 0.0, 0.0), t_start_s=2.0)
    for k, st in enumerate(plan.steps):
        assert st.t_liftoff_s == pytest.approx(2.0 + 0.5 + k * 1.0)
        assert st.t_touchdown_s - st.t_liftoff_s == pytest.approx(0.7)
    assert plan.t_end_s == pytest.approx(plan.steps[-1].t_touchdown_s + L.final_double_support_s)
    phases = plan.phases()
    assert phases[0].t_begin_s == 2.0 and phases[-1].t_end_s == plan.t_end_s
    for a, b in zip(phases, phases[1:]):
        assert a.t_end_s == pytest.approx(b.t_begin_s)


def test_velocity_command_within_limits_and_refused_beyond():
    left, right = start_feet()
    P = FootstepPlanner(LIMITS)
    for cmd in [(0.2, 0.0, 0.0), (0.15, 0.0, 0.2), (0.0, 0.08, 0.0), (0.0, 0.0, 0.15)]:
        plan = P.plan_velocity(left, right, *cmd, n_steps=8)
        assert_within_limits(plan, LIMITS)
    with pytest.raises(FootstepPlanningError, match="max_step_length_m") as e:
        P.plan_velocity(left, right, 1.0, 0.0, 0.0, n_steps=4)
    assert "velocity command" in str(e.value) and e.value.limit == "max_step_length_m"


def test_unreachable_goal_behind_a_wall_is_refused_naming_goal_and_limit():
    def wall(x, y):
        return np.where(np.asarray(x) > 0.5, 0.4, 0.0)

    left, right = start_feet()
    with pytest.raises(FootstepPlanningError) as e:
        FootstepPlanner(LIMITS, wall).plan_to_goal(left, right, (1.5, 0.0, 0.0))
    assert e.value.limit == "max_step_up_m"
    assert "goal (x=1.500" in str(e.value) and "max_step_up_m=0.15" in str(e.value)


def test_goal_too_far_for_max_steps_is_refused():
    left, right = start_feet()
    with pytest.raises(FootstepPlanningError, match="max_steps") as e:
        FootstepPlanner(StepLimits.talos(max_steps=10)).plan_to_goal(left, right, (5.0, 0.0, 0.0))
    assert e.value.limit == "max_steps" and "goal (x=5.000" in str(e.value)


def test_explicit_steps_are_checked_and_bad_step_named():
    left, right = start_feet()
    P = FootstepPlanner(LIMITS)
    plan = P.plan_steps(left, right, [("left", 0.2, 0.085, 0.0), ("right", 0.4, -0.085, 0.0), ("left", 0.4, 0.085, 0.0)])
    assert [s.side for s in plan.steps] == [Side.LEFT, Side.RIGHT, Side.LEFT]
    with pytest.raises(FootstepPlanningError, match=r"explicit step 1: step length 0\.500 m > max_step_length_m") as e:
        P.plan_steps(left, right, [("left", 0.2, 0.085, 0.0), ("right", 0.7, -0.085, 0.0)])
    assert e.value.limit == "max_step_length_m"
    with pytest.raises(FootstepPlanningError, match="min_step_width_m"):
        P.plan_steps(left, right, [("left", 0.1, -0.05, 0.0)])


def stairs(x, y, tread=0.3, riser=0.1, first_edge=0.4, n=4):
    return riser * np.clip(np.floor((np.asarray(x, dtype=float) - first_edge) / tread) + 1, 0, n)


def test_stair_footholds_are_flat_on_treads_with_the_tread_height():
    left, right = start_feet()
    L = LIMITS
    plan = FootstepPlanner(L, stairs).plan_to_goal(left, right, (2.2, 0.0, 0.0))
    assert_within_limits(plan, L)
    assert plan.final_left.position[2] == pytest.approx(0.4)
    poly = np.array(L.foot_polygon)
    m = L.foothold_edge_margin_m
    inflated = poly + m * np.sign(poly)
    for st in plan.steps:
        corners = st.polygon_world(inflated)
        z = stairs(corners[:, 0], corners[:, 1])
        assert np.ptp(z) == 0.0, f"step {st.index} straddles a stair edge"
        assert st.position[2] == pytest.approx(z[0]) and st.pitch == pytest.approx(0.0, abs=1e-9)


def test_slope_sets_foot_pitch_and_height():
    def slope(x, y):
        return 0.2 * np.asarray(x, dtype=float)

    left, right = start_feet()
    plan = FootstepPlanner(LIMITS, slope).plan_to_goal(left, right, (1.0, 0.0, 0.0))
    for st in plan.steps:
        assert st.pitch == pytest.approx(-math.atan(0.2), abs=1e-9)
        assert st.position[2] == pytest.approx(0.2 * st.position[0], abs=1e-9)
        # the tilted sole lies on the slope: its corners are at the terrain height
        corners = st.polygon_world(np.array(LIMITS.foot_polygon))
        assert np.allclose(corners[:, 2], slope(corners[:, 0], corners[:, 1]), atol=1e-9)


def test_unflat_patch_shifts_the_foothold_or_refuses_explicit_step():
    # a 5 cm bump ridge at x in [0.2, 0.26]: an explicit step onto it is refused, a planned one is moved
    def ridge(x, y):
        x = np.asarray(x, dtype=float)
        return np.where((x > 0.2) & (x < 0.26), 0.05, 0.0)

    left, right = start_feet()
    P = FootstepPlanner(LIMITS, ridge)
    with pytest.raises(FootstepPlanningError, match="flatness_tolerance_m"):
        P.plan_steps(left, right, [("left", 0.23, 0.085, 0.0)])
    plan = P.plan_to_goal(left, right, (1.0, 0.0, 0.0))
    for st in plan.steps:
        c = st.polygon_world(np.array(LIMITS.foot_polygon))
        assert np.ptp(ridge(c[:, 0], c[:, 1])) == 0.0


def test_limits_from_robot_config():
    robots = pytest.importorskip("locoqp.robots")
    for name in ("talos", "atlas"):
        robot = robots.Robot.load(name)
        L = StepLimits.from_robot(robot)
        assert L.max_step_length_m == robot.walking.max_step_length
        assert L.nominal_step_width_m == robot.walking.nominal_step_width
        poly = np.array(L.foot_polygon)
        assert np.allclose(poly.mean(axis=0), 0.0)
        assert len(poly) == len(robot.feet["left"].contact_points_F)
