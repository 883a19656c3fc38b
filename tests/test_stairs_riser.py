"""One test of "this step goes up or down a riser" (issue 17): ``riser_rise_m``, level treads at least
``toe_off_min_rise_m`` apart, shared by the step-down timing, the ZMP toward the stance toes, the toe-first landings
and the trailing-climb rule; a drop of rough ground between tilted footholds triggers none of them (the toe-off
pivots off it still: it holds Atlas on 5 cm rough ground). And the pair that the foothold search split across a riser (Atlas, 20 cm up, riser 0.32 m / goal 0.65 m).
Planning only (explicit footholds, one Atlas plan): cheap."""

from __future__ import annotations

import numpy as np
import pytest

from locoqp.planning.footsteps import FootstepPlanner, StepLimits, riser_rise_m
from locoqp.planning.toe_off import plan_toe_landings, plan_toe_offs
from locoqp.planning.zmp_reference import zmp_reference_from_footstep_plan
from locoqp.vocabulary import FootPose, Side

# Atlas-sized limits with its stair options (atlas.toml), the step-height cap lifted as bench_stairs does
LIMITS = StepLimits.atlas(max_step_up_m=0.25, max_step_down_m=0.25, toe_off_pitch_rad=0.6, toe_off_duration_s=0.35,
                          toe_landing_pitch_rad=0.5, step_down_double_support_s=0.8, step_down_zmp_shift_m=0.05,
                          climb_zmp_back_m=0.03, double_support_s=0.4)
W2 = 0.5 * LIMITS.nominal_step_width_m


def _walk_down(drop_m: float, pitch_rad: float, roll_rad: float = 0.0):
    """Two steps from level ground onto footholds ``drop_m`` lower (< 0: higher), 0.3 m ahead, tilted by (pitch, roll)
    (explicit footholds, no terrain): the right foot first, then the left beside it."""
    left = FootPose(Side.LEFT, np.array([0.0, W2, 0.0]), 0.0)
    right = FootPose(Side.RIGHT, np.array([0.0, -W2, 0.0]), 0.0)
    steps = [FootPose(Side.RIGHT, np.array([0.3, -W2, -drop_m]), 0.0, pitch_rad, roll_rad),
             FootPose(Side.LEFT, np.array([0.3, W2, -drop_m]), 0.0, pitch_rad, roll_rad)]
    return FootstepPlanner(LIMITS).plan_steps(left, right, steps, use_terrain=False)


def _stair_rules(fp) -> dict:
    """What each stair rule planned for a footstep plan: the toe-first landings, the toe-offs, the steps followed by
    the longer double support, the steps whose single support has the ZMP off the stance foot's centre."""
    ref = zmp_reference_from_footstep_plan(fp)
    gaps = [b.t_liftoff_s - a.t_touchdown_s for a, b in zip(fp.steps, fp.steps[1:])]
    shifted = []
    for s in fp.steps:
        stance = fp.foot_pose_at(s.side.other, 0.5 * (s.t_liftoff_s + s.t_touchdown_s))
        centre = stance.polygon_world(np.asarray(LIMITS.foot_polygon))[:, :2].mean(axis=0)
        if not np.allclose(ref.at(0.5 * (s.t_liftoff_s + s.t_touchdown_s)), centre, atol=1e-9):
            shifted.append(s.index)
    return {"landings": sorted(plan_toe_landings(fp)), "toe_offs": sorted(plan_toe_offs(fp)),
            "long_ds": [i for i, g in enumerate(gaps) if g > LIMITS.double_support_s + 1e-9], "zmp_shift": shifted}


def test_the_riser_predicate_needs_level_treads_at_least_the_least_rise_apart():
    a = FootPose(Side.LEFT, np.zeros(3), 0.0)
    up = FootPose(Side.RIGHT, np.array([0.3, 0.0, 0.2]), 0.0)
    assert riser_rise_m(a, up, LIMITS) == pytest.approx(0.2) and riser_rise_m(up, a, LIMITS) == pytest.approx(-0.2)
    low = FootPose(Side.RIGHT, np.array([0.3, 0.0, 0.5 * LIMITS.toe_off_min_rise_m]), 0.0)
    assert riser_rise_m(a, low, LIMITS) == 0.0  # below the least rise: level walking
    for pitch, roll in ((0.05, 0.0), (0.0, -0.05)):
        tilted = FootPose(Side.RIGHT, np.array([0.3, 0.0, 0.2]), 0.0, pitch, roll)
        assert riser_rise_m(a, tilted, LIMITS) == 0.0 and riser_rise_m(tilted, a, LIMITS) == 0.0


def test_a_stair_drop_triggers_every_stair_rule():
    rules = _stair_rules(_walk_down(0.2, 0.0))
    # the leading foot lands on its toes (the trailing one lands beside it, on its tread); the trailing foot leaves
    # the upper tread on its toes; both steps down are followed by the longer double support and have the ZMP
    # toward the stance toes
    assert rules == {"landings": [0], "toe_offs": [1], "long_ds": [0], "zmp_shift": [0, 1]}


@pytest.mark.parametrize("pitch, roll", [(0.06, 0.0), (0.0, 0.05)])
def test_a_rough_ground_drop_between_tilted_footholds_triggers_no_stair_rule(pitch, roll):
    # 3 cm lower (above toe_off_min_rise_m), tilted as rough ground's resting planes are: no riser. The trailing
    # foot's toe-off is no riser rule: it pivots off any tread toe_off_min_rise_m above or below the stance foot's
    assert 0.03 > LIMITS.toe_off_min_rise_m
    rules = _stair_rules(_walk_down(0.03, pitch, roll))
    assert rules == {"landings": [], "toe_offs": [1], "long_ds": [], "zmp_shift": []}


def test_a_pair_split_across_a_riser_is_replanned_so_the_feet_climb_from_side_by_side():
    # Atlas, 20 cm up, riser 0.32 m ahead, goal 0.65 m (a short goal: one omnidirectional phase, steps in pairs).
    # The pair at 0.33 m had its opening foot shifted back onto the lower tread and its closing foot forward onto
    # the upper one: a 0.49 m swing up the riser from 0.12 m behind the stance foot (bench_stairs: the stance foot
    # yawed 0.1 rad and the walk fell). Now both feet of each pair end on one tread and each climbing foot starts
    # its swing beside the stance foot.
    from locoqp.robots import Robot
    from locoqp.scenarios import walking as W
    from locoqp.simulation.terrain import Terrain

    atlas = Robot.load("atlas")
    terrain = Terrain.stairs(start_x=0.32, n_steps=1, rise_m=0.2, run_m=0.3, landing_m=1.0, descend=False)
    limits = StepLimits.from_robot(atlas, max_step_up_m=0.2 + 1e-6, max_step_down_m=0.2 + 1e-6)
    fp, _ = W.plan_footsteps(atlas, "goal", goal=(0.65, 0.0, 0.0), height_fn=terrain.height, limits=limits)
    for a, b in zip(fp.steps[0::2], fp.steps[1::2]):  # the pairs
        assert riser_rise_m(a, b, limits) == 0.0
    lead, trail = [s for s in fp.steps if riser_rise_m(s.start, s, limits) > 0.0]

    def ahead_m(pose, s):  # pose ahead of the stance foot of step s, along its x axis
        stance = fp.foot_pose_at(s.side.other, s.t_liftoff_s)
        return (pose.position - stance.position) @ stance.rotation[:, 0]

    assert abs(ahead_m(lead.start, lead)) < 0.01  # the leading foot climbs from beside the stance foot
    assert abs(ahead_m(trail, trail)) < 0.01  # and the trailing one lands beside it
    final = 0.5 * (fp.final_left.position + fp.final_right.position)
    assert final[0] == pytest.approx(0.65, abs=1e-6) and final[2] == pytest.approx(0.2, abs=1e-6)


def _zmp_behind_stance_centre_m(fp) -> list:
    """Per step: how far the ZMP reference lies behind the stance foot's centre at mid swing (m, along its x axis)."""
    ref = zmp_reference_from_footstep_plan(fp)
    out = []
    for s in fp.steps:
        t = 0.5 * (s.t_liftoff_s + s.t_touchdown_s)
        stance = fp.foot_pose_at(s.side.other, t)
        centre = stance.polygon_world(np.asarray(LIMITS.foot_polygon))[:, :2].mean(axis=0)
        out.append(float((centre - ref.at(t)) @ stance.rotation[:2, 0]))
    return out


def test_the_zmp_lies_toward_the_upper_stance_heel_while_the_trailing_foot_climbs():
    # climbing a 20 cm riser: the leading foot's swing has the ZMP at the (lower) stance foot's centre, the trailing
    # foot's climb climb_zmp_back_m toward the heel of the stance foot on the upper tread; a climb between tilted
    # footholds of rough ground is no riser
    assert LIMITS.climb_zmp_back_m == pytest.approx(0.03)
    np.testing.assert_allclose(_zmp_behind_stance_centre_m(_walk_down(-0.2, 0.0)), [0.0, 0.03], atol=1e-9)
    np.testing.assert_allclose(_zmp_behind_stance_centre_m(_walk_down(-0.03, 0.06)), [0.0, 0.0], atol=1e-9)
