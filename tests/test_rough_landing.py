"""The landing gate of the walking tick (walking_controller.hpp, landing_min_points): with the normal force of each
contact point, a landing foot enters the QP once three of its points carry it (or landing_max_wait_s after its
planned touch-down), not on the first corner that touches; without the gate (0) at its first contact."""

import numpy as np
import pytest

from locoqp.control import WalkingController
from locoqp.simulation.contacts import MAX_FOOT_POINTS
from locoqp.vocabulary import Side

from test_walking_tick import talos_plan  # noqa: F401  (a fixture: a short Talos walk)

SIDES = ("left", "right")


def _landing(robot, wp, corners_until_s, corners: int, dip=None, **kwargs):
    """Tick a walk along its own posture table; step 1's foot touches down from 70 % of its swing on `corners`
    points (100 N each) until corners_until_s after its planned touch-down, then on all of them. Returns the step
    and, per tick, (t - planned touch-down, landing foot in the QP, its mode, its QP point mask)."""
    ctrl = WalkingController(robot, wp, **kwargs)
    step = wp.footsteps.steps[1]
    j = SIDES.index(step.side.value)
    n = len(robot.feet[step.side.value].contact_points_F)
    T = step.swing_duration_s
    out = []
    for t in np.arange(step.t_liftoff_s - 0.1, step.t_touchdown_s + 0.3, 0.002):
        s = wp.sample(t)
        meas = {side.value: side in s.contacts for side in Side}
        fn = np.zeros((2, MAX_FOOT_POINTS))
        for k, name in enumerate(SIDES):
            if meas[name]:
                fn[k, :len(robot.feet[name].contact_points_F)] = 300.0
        if step.t_liftoff_s + 0.7 * T <= t:  # the landing foot touches
            meas[step.side.value] = True
            fn[j] = 0.0
            fn[j, :(corners if t < step.t_touchdown_s + corners_until_s else n)] = 100.0
            if dip is not None and dip[0] <= t - step.t_touchdown_s < dip[1]:
                meas[step.side.value] = False
                fn[j] = 0.0
                fn[j, 0] = 20.0
        ctrl.step(t, s.q_des, s.v_des, meas, fn_points_N=fn)
        r = ctrl.report
        out.append((t - step.t_touchdown_s, bool(r.active_mask >> j & 1), str(r.modes[j]), r.point_masks[j]))
    return step, n, out


def _first_in_qp(out, after_s=-1.0):
    return next(dt for dt, active, _, _ in out if active and dt > after_s)


def test_landing_foot_on_one_corner_waits_for_three(talos_plan):  # noqa: F811
    robot, wp = talos_plan
    step, n, out = _landing(robot, wp, corners_until_s=0.05, corners=1)
    T = step.swing_duration_s
    # touching from -0.3 T on one corner: out of the QP (swing, then a late touch-down coming down) until all carry
    assert _first_in_qp(out, after_s=-0.3 * T) == pytest.approx(0.05, abs=0.003)
    modes = {m for dt, active, m, _ in out if -0.3 * T < dt < 0.05}
    assert modes == {"swing", "late_touchdown"}, modes
    # two corners: still waiting; three: in at once (the early touch-down of the plain tracker)
    step, n, out = _landing(robot, wp, corners_until_s=0.05, corners=2)
    assert _first_in_qp(out, after_s=-0.3 * T) == pytest.approx(0.05, abs=0.003)
    step, n, out = _landing(robot, wp, corners_until_s=0.05, corners=3)
    assert _first_in_qp(out, after_s=-0.3 * T) == pytest.approx(-0.3 * T, abs=0.003)


def test_landing_foot_that_never_settles_enters_after_the_wait(talos_plan):  # noqa: F811
    robot, wp = talos_plan
    step, n, out = _landing(robot, wp, corners_until_s=1.0, corners=1, landing_max_wait_s=0.08)
    assert _first_in_qp(out, after_s=-0.3 * step.swing_duration_s) == pytest.approx(0.08, abs=0.003)


def test_without_the_gate_one_corner_is_a_touch_down(talos_plan):  # noqa: F811  (the negative control)
    robot, wp = talos_plan
    step, n, out = _landing(robot, wp, corners_until_s=0.05, corners=1, landing_min_points=0)
    assert _first_in_qp(out, after_s=-0.3 * step.swing_duration_s) == pytest.approx(-0.3 * step.swing_duration_s,
                                                                                  abs=0.003)


@pytest.mark.parametrize("mask", [True, False])
def test_mask_carrying_points_decides_a_foots_qp_points(talos_plan, mask):  # noqa: F811
    """The landing foot let in after the wait on one corner: with the mask only that corner gets force in the QP,
    without it all its points."""
    robot, wp = talos_plan
    step, n, out = _landing(robot, wp, corners_until_s=1.0, corners=1, mask_carrying_points=mask)
    masks = {pm for dt, active, _, pm in out if active and 0.12 < dt < 0.25}
    assert masks == ({1} if mask else {(1 << n) - 1}), masks


@pytest.mark.parametrize("hold", [True, False])
def test_landed_foot_stays_a_contact_while_a_corner_carries(talos_plan, hold):  # noqa: F811
    """Its net force below the threshold for 50 ms with one corner carrying: a stance contact all along with
    hold_contact_on_points; without it (the negative control) a lost contact, out of the QP."""
    robot, wp = talos_plan
    step, n, out = _landing(robot, wp, corners_until_s=0.0, corners=n_all(robot), dip=(0.1, 0.15),
                            hold_contact_on_points=hold)
    inside = [(active, m) for dt, active, m, _ in out if 0.101 < dt < 0.149]
    assert inside and all(active == hold for active, _ in inside), inside
    assert {m for _, m in inside} == ({"stance"} if hold else {"lost_contact"})


def n_all(robot):
    return len(robot.feet["left"].contact_points_F)


def test_the_rough_walk_senses_contact_points_and_the_flat_walk_does_not():
    """On a height field in MuJoCo the walking scenario passes each point's force (the gate and the hold apply),
    with the QP given every point of a foot; on flat ground (and stairs) the walk is as before."""
    from locoqp.scenarios.presets import SCENARIOS
    from locoqp.scenarios.scenario import Scenario, ScenarioOptions

    got = {}
    for name in ("rough", "walk"):
        ctrl = Scenario(SCENARIOS[name], ScenarioOptions(robot="talos", steps=2)).prepare().controller
        got[name] = (ctrl.use_contact_points, ctrl.ctrl._params.mask_carrying_points)
    assert got == {"rough": (True, False), "walk": (False, True)}
