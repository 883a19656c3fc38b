"""Footholds on rough ground (`locoqp.planning.footholds`): the resting plane of a rigid sole against an
independent oracle (the same linear programme solved by scipy's linprog), and the planner's footholds on a
height field resting on their corners (none sinks in, three or more touch), with smaller gaps than the
unshifted spot; the wider, turning search leaves fewer feet on three corners, and never turns a foot on level
treads."""

import numpy as np
import pytest
from scipy.optimize import linprog

import locoqp.planning.footholds as footholds
from locoqp.planning import FootstepPlanner, StepLimits
from locoqp.planning.footholds import corners_world, resting_support, resting_support_at
from locoqp.simulation.terrain import Terrain
from locoqp.vocabulary import FootPose, Side

SOLE = np.array([[0.17, 0.065], [0.17, -0.065], [-0.09, -0.065], [-0.09, 0.065]])  # Atlas-sized


def lp_oracle(P, h):
    """min a + b u0 + c v0 (u0 = v0 = 0) s.t. a + b u_i + c v_i >= h_i, by linprog."""
    M = np.column_stack([np.ones(len(P)), P])
    res = linprog(c=[1.0, 0.0, 0.0], A_ub=-M, b_ub=-h, bounds=[(None, None)] * 3, method="highs")
    assert res.status == 0
    return res.x


@pytest.mark.parametrize("seed", range(20))
def test_resting_plane_solves_the_resting_linear_programme(seed):
    rng = np.random.default_rng(seed)
    h = rng.uniform(-0.02, 0.02, 4)
    rest = resting_support(SOLE, h)
    coef = lp_oracle(SOLE, h)
    assert rest.z_m == pytest.approx(coef[0], abs=1e-9)
    assert (rest.slope_u, rest.slope_v) == pytest.approx((coef[1], coef[2]), abs=1e-7)
    above = rest.z_m + SOLE @ [rest.slope_u, rest.slope_v] - h
    assert above.min() > -1e-9  # no corner sinks in
    assert rest.carrying.sum() >= 3  # the plane rests on three corners (four when the patch is planar)
    assert rest.gap_m == pytest.approx(above.max(), abs=1e-9)


def test_twisted_patch_rests_on_its_high_diagonal_with_the_twist_as_gap():
    h = np.array([0.004, 0.0, 0.004, 0.0])  # corners 0 and 2 (a diagonal) 4 mm higher: twist 8 mm
    rest = resting_support(SOLE, h)
    assert rest.carrying[0] and rest.carrying[2] and rest.carrying.sum() == 3
    assert rest.gap_m == pytest.approx(0.008, abs=1e-9)
    flat = resting_support(SOLE, np.full(4, 0.01))
    assert flat.carrying.all() and flat.gap_m == pytest.approx(0.0, abs=1e-12) and flat.z_m == pytest.approx(0.01)


@pytest.mark.parametrize("seed", [0, 3, 4, 5])
def test_planned_footholds_rest_on_their_corners(seed):
    terrain = Terrain.rough(seed=seed, amplitude_m=0.05)
    limits = StepLimits.atlas()
    planner = FootstepPlanner(limits, terrain.height)
    left = FootPose(Side.LEFT, np.array([0.0, 0.13, 0.0]), 0.0)
    right = FootPose(Side.RIGHT, np.array([0.0, -0.13, 0.0]), 0.0)
    fp = planner.plan_velocity(left, right, 0.25, 0.0, 0.0, 12)
    gaps = []
    for s in fp.steps:
        # a step up too: FootstepPlanner._pull_back_step_up moves it back onto a resting plane (seed 3: a
        # least-squares plane there before, 1 mm off)
        rest = resting_support_at(planner, s.position[0], s.position[1], s.yaw)
        xy = corners_world(planner._poly, s.position[0], s.position[1], s.yaw)
        ground = terrain.height(xy[:, 0], xy[:, 1])
        # the planned sole plane through the corners: the pose's height, pitch and roll are the resting plane's
        assert s.position[2] == pytest.approx(rest.z_m, abs=1e-9)
        assert (s.pitch, s.roll) == pytest.approx((rest.pitch_rad, rest.roll_rad), abs=1e-9)
        plane = s.position[2] + planner._poly @ [rest.slope_u, rest.slope_v]
        assert (plane - ground).min() > -1e-9  # no corner planned into the ground
        assert np.sum(plane - ground < 1e-6) >= 3
        gaps.append(rest.gap_m)
    # most footholds rest on (nearly) all four corners (the least-squares footholds before: median 2.2 mm)
    assert np.median(gaps) <= 2e-3


def _walk(terrain, steps=12, speed=0.25):
    planner = FootstepPlanner(StepLimits.atlas(), terrain.height)
    fp = planner.plan_velocity(FootPose(Side.LEFT, np.array([0.0, 0.13, 0.0]), 0.0),
                               FootPose(Side.RIGHT, np.array([0.0, -0.13, 0.0]), 0.0), speed, 0.0, 0.0, steps)
    return planner, fp


def _hanging(planner, fp):
    """Footholds whose sole hangs a corner more than the tolerance (and a little) above the terrain."""
    return sum(resting_support_at(planner, s.position[0], s.position[1], s.yaw).gap_m > 1.05 * footholds.REST_GAP_TOLERANCE_M
               for s in fp.steps)


def test_wider_turning_search_leaves_fewer_feet_on_three_corners(monkeypatch):
    """Seeds whose Atlas walks fell (3 cm): the default search (10 cm, yaw changes up to 0.1 rad) against the
    earlier one (6 cm, the planned yaw only), the negative control."""
    now = sum(_hanging(*_walk(Terrain.rough(seed=k, amplitude_m=0.03))) for k in (24, 31, 48))
    turned = sum(_walk(Terrain.rough(seed=k, amplitude_m=0.03))[1].steps[i].yaw != 0.0 for k in (24, 31, 48) for i in range(12))
    monkeypatch.setattr(footholds, "REST_SEARCH_M", 0.06)
    monkeypatch.setattr(footholds, "REST_YAWS_RAD", (0.0,))
    before = sum(_hanging(*_walk(Terrain.rough(seed=k, amplitude_m=0.03))) for k in (24, 31, 48))
    assert turned >= 1
    assert now <= before - 3, (now, before)


def test_level_treads_keep_the_planned_yaw_and_footholds(monkeypatch):
    """On stairs every candidate rests on all four corners: the turning search never applies, the footholds are
    those of the planned-yaw search."""
    stairs = Terrain.stairs(start_x=0.5, n_steps=2, rise_m=0.1, run_m=0.4, landing_m=0.6)  # the stairs preset's

    from locoqp.robots import Robot
    from locoqp.scenarios.walking import plan_footsteps

    robot = Robot.load("atlas")

    def plan():
        return plan_footsteps(robot, "goal", goal=(3.0, 0.0, 0.0), height_fn=stairs.height)[0]

    fp = plan()
    assert all(s.yaw == 0.0 for s in fp.steps) and max(s.position[2] for s in fp.steps) > 0.15
    monkeypatch.setattr(footholds, "REST_YAWS_RAD", (0.0,))
    monkeypatch.setattr(footholds, "REST_SEARCH_M", 0.06)
    ref = plan()
    assert [tuple(s.position) for s in fp.steps] == [tuple(s.position) for s in ref.steps]
