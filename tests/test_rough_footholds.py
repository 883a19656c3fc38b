"""Footholds on rough ground (`locoqp.planning.footholds`): the resting plane of a rigid sole against an
independent oracle (the same linear programme solved by scipy's linprog), and the planner's footholds on a
height field resting on their corners (none sinks in, three or more touch), with smaller gaps than the
unshifted spot."""

import numpy as np
import pytest
from scipy.optimize import linprog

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


@pytest.mark.parametrize("seed", [0, 4, 5])
def test_planned_footholds_rest_on_their_corners(seed):
    terrain = Terrain.rough(seed=seed, amplitude_m=0.05)
    limits = StepLimits.atlas()
    planner = FootstepPlanner(limits, terrain.height)
    left = FootPose(Side.LEFT, np.array([0.0, 0.13, 0.0]), 0.0)
    right = FootPose(Side.RIGHT, np.array([0.0, -0.13, 0.0]), 0.0)
    fp = planner.plan_velocity(left, right, 0.25, 0.0, 0.0, 12)
    gaps = []
    for s in fp.steps:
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
