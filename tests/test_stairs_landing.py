"""Stepping down a 20 cm riser (issue 17): the toe-first landing, the longer double support after a step down, the
ZMP toward the stance toes while a foot steps down, the swing that does not lift a foot high above the upper tread
first, and the COM-drop timing chosen with the posture table built once. Footstep and swing geometry only, plus
one Talos and one Atlas plan build (`bench/bench_stairs.py --layouts` walks them in MuJoCo)."""

from __future__ import annotations

import numpy as np
import pytest

import locoqp.solver  # noqa: F401  (before locoqp.control)
from locoqp.planning import walking_plan as WP
from locoqp.planning.footsteps import StepLimits
from locoqp.planning.swing import SwingTrajectory
from locoqp.planning.toe_off import plan_toe_landings, plan_toe_offs
from locoqp.planning.zmp_reference import zmp_reference_from_footstep_plan
from locoqp.robots import Robot
from locoqp.scenarios import walking as W
from locoqp.simulation.terrain import Box, Terrain
from locoqp.vocabulary import FootPose, Side

RISE_M = 0.2


def _platform() -> Terrain:
    """The edge of a 20 cm platform 0.3 m ahead of the start, the robot on it."""
    return Terrain([Box((0.3 - 0.9, 0.0, 0.5 * RISE_M), (1.8, 1.5, RISE_M))])


def _footsteps(robot, terrain):
    limits = StepLimits.from_robot(robot, max_step_up_m=RISE_M + 1e-6, max_step_down_m=RISE_M + 1e-6)
    return W.plan_footsteps(robot, "goal", goal=(0.7, 0.0, 0.0), height_fn=terrain.height, limits=limits)[0]


def _toe_point(pose) -> np.ndarray:
    """The toe line's centre of a sole pose, W (m)."""
    return pose.position + pose.rotation @ np.array([0.13, 0.0, 0.0])


@pytest.fixture(scope="module")
def atlas():
    return Robot.load("atlas")


@pytest.fixture(scope="module")
def atlas_down(atlas):
    return _footsteps(atlas, _platform())


def _down_steps(fp):
    return [s for s in fp.steps if s.position[2] < s.start.position[2] - 0.5 * RISE_M]


def test_the_foot_stepping_down_lands_on_its_toes_and_lowers_its_heel_about_them(atlas_down):
    fp = atlas_down
    L = fp.limits
    assert L.toe_landing_pitch_rad == pytest.approx(0.5)  # atlas.toml
    lead, trail = _down_steps(fp)
    landings = plan_toe_landings(fp)
    assert sorted(landings) == [lead.index]  # the trailing foot lands beside it on the same level
    x = landings[lead.index]
    assert x.landing and x.side is lead.side and x.t_begin_s == lead.t_touchdown_s
    toe_x = max(p for p, _ in L.foot_polygon)
    assert x.toe_x_m == pytest.approx(toe_x) == pytest.approx(0.13)
    start, flat = x.begin_pose(), lead.pose()
    # touch-down: pitched toes down by the landing pitch, on the foothold's toe line, the heel up
    assert start.pitch == pytest.approx(L.toe_landing_pitch_rad, abs=1e-9)
    np.testing.assert_allclose(_toe_point(start), _toe_point(flat), atol=1e-12)
    assert start.position[2] == pytest.approx(flat.position[2] + toe_x * np.sin(L.toe_landing_pitch_rad), abs=1e-9)
    # then the heel comes down about the toe line, which does not move, to the flat foothold
    for t in np.linspace(x.t_begin_s, x.t_end_s, 7):
        s = x.sample(t)
        np.testing.assert_allclose(s.position + s.rotation @ [toe_x, 0, 0], _toe_point(flat), atol=1e-12)
    end = x.sample(x.t_end_s)
    np.testing.assert_allclose(end.position, flat.position, atol=1e-12)
    np.testing.assert_allclose(end.rotation, flat.rotation, atol=1e-12)
    # the swing ends where the landing starts, at rest
    sw = SwingTrajectory(fp.steps[lead.index].start, start, lead.t_liftoff_s, lead.t_touchdown_s)
    np.testing.assert_allclose(sw.sample(lead.t_touchdown_s).position, start.position, atol=1e-12)
    # the trailing foot's toe-off begins when the heel is down: one foot on its toes at a time
    toe_off = plan_toe_offs(fp, landings)[trail.index]
    assert toe_off.t_begin_s >= x.t_end_s - 1e-12


def test_the_double_support_after_each_step_down_is_the_robots_longer_one(atlas_down):
    fp = atlas_down
    L = fp.limits
    assert L.step_down_double_support_s == pytest.approx(0.8) and L.double_support_s < 0.8  # atlas.toml
    down = _down_steps(fp)
    assert len(down) == 2  # both feet step down, one after the other
    gaps = [b.t_liftoff_s - a.t_touchdown_s for a, b in zip(fp.steps, fp.steps[1:])]
    expected = [L.step_down_double_support_s if a in down else L.double_support_s for a in fp.steps[:-1]]
    np.testing.assert_allclose(gaps, expected, atol=1e-9)


def test_the_zmp_lies_toward_the_stance_toes_while_a_foot_steps_down(atlas_down):
    fp = atlas_down
    shift = fp.limits.step_down_zmp_shift_m
    assert shift == pytest.approx(0.05)  # atlas.toml
    ref = zmp_reference_from_footstep_plan(fp)
    for s in fp.steps:
        t = 0.5 * (s.t_liftoff_s + s.t_touchdown_s)
        stance = fp.foot_pose_at(s.side.other, t)
        ahead = shift if s in _down_steps(fp) else 0.0
        np.testing.assert_allclose(ref.at(t), stance.position[:2] + ahead * stance.rotation[:2, 0], atol=1e-9)


def test_a_swing_down_is_not_lifted_high_above_the_upper_tread_first():
    # level or up: the apex swing_height above the higher foothold; down: the drop counted up to swing_height (a
    # rough-ground drop is swung as a step up; a riser deeper than the swing height is not lifted above the upper
    # tread first), raised where the terrain needs it (every sole point clears the platform edge)
    a = FootPose(Side.LEFT, np.array([0.1, 0.1, RISE_M]), 0.0)
    b = FootPose(Side.LEFT, np.array([0.48, 0.1, 0.0]), 0.0)
    assert RISE_M > 0.07
    assert SwingTrajectory(a, b, 0.0, 0.8, swing_height_m=0.07).apex_height_m == pytest.approx(0.07 + 0.5 * 0.07)
    assert SwingTrajectory(b, a, 0.0, 0.8, swing_height_m=0.07).apex_height_m == pytest.approx(0.07 + 0.5 * RISE_M)
    shallow = FootPose(Side.LEFT, np.array([0.48, 0.1, RISE_M - 0.01]), 0.0)
    down, up = SwingTrajectory(a, shallow, 0.0, 0.8, swing_height_m=0.07), SwingTrajectory(shallow, a, 0.0, 0.8, swing_height_m=0.07)
    assert down.apex_height_m == pytest.approx(up.apex_height_m) == pytest.approx(0.07 + 0.5 * 0.01)
    sw = SwingTrajectory(a, b, 0.0, 0.8, height_fn=_platform().height, swing_height_m=0.07, clearance_m=0.03)
    assert sw.apex_height_m == pytest.approx(max(0.07 + 0.5 * 0.07, sw.required_apex_m))
    assert sw.min_clearance_m > 0.0


def test_the_com_drop_is_chosen_on_a_sparse_pass_and_the_table_built_once(atlas, monkeypatch):
    # the earliest COM_DROP_CENTRES candidate whose single-support static torques are within the limits: Talos'
    # knees carry the earliest, Atlas' (landing on its toes, later drop) a later one; each candidate is screened
    # on every 5th single-support posture, and the full posture table is built once
    full, screened = [], []
    build = WP.WalkingPlan._build.__func__

    def spy(cls, *args, screen_stride=None):
        try:
            out = build(cls, *args, screen_stride=screen_stride)
        except WP.PostureIkError:  # this drop is out of reach
            out = None
            if not screen_stride:
                raise
        (screened.append((args[8], out)) if screen_stride else full.append(args[8]))
        if out is None:
            raise WP.PostureIkError("out of reach")
        return out

    monkeypatch.setattr(WP.WalkingPlan, "_build", classmethod(spy))
    for robot in (Robot.load("talos"), atlas):
        full.clear(), screened.clear()
        terrain = _platform()
        plan = W.build_plan(robot, _footsteps(robot, terrain), height_fn=terrain.height)
        assert full == [plan.com_drop_centre]
        assert [c for c, _ in screened] == list(WP.COM_DROP_CENTRES[:len(screened)])
        assert screened[-1] == (plan.com_drop_centre, pytest.approx(screened[-1][1])) and screened[-1][1] <= 1.0
        assert all(o is None or o > 1.0 for _, o in screened[:-1])
        # the sparse pass against the table: its IK is warm-started 0.05 s back, not 0.01 s (Atlas: 1.00 against 0.93)
        assert plan.torque_overload == pytest.approx(screened[-1][1], abs=0.1)
        if robot.name == "talos":
            assert plan.com_drop_centre == WP.COM_DROP_CENTRES[0]
        else:
            assert plan.com_drop_centre > 1.0  # after the touch-down: the heel lowers as the COM does
