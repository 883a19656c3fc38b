"""Support-state logic: a foot is a QP contact only when the (effective) plan and the measurement agree."""

import pytest

from locoqp.planning.footsteps import FootstepPlanner, Side, StepLimits, initial_feet
from locoqp.planning.support import FootMode, SupportTracker, active_contacts, late_touchdown_target


@pytest.fixture
def plan():
    L = StepLimits.talos(single_support_s=0.8, double_support_s=0.2, initial_double_support_s=1.0)
    left, right = initial_feet([0, 0.085, 0], 0.0, [0, -0.085, 0], 0.0)
    return FootstepPlanner(L).plan_to_goal(left, right, (1.0, 0.0, 0.0))


def both(l, r):
    return {"left": l, "right": r}


def test_stateless_rule_is_plan_and_measurement():
    assert active_contacts(both(True, True), both(True, False)) == (Side.LEFT,)
    assert active_contacts(both(False, True), both(True, True)) == (Side.RIGHT,)
    assert active_contacts(both(True, True), both(True, True)) == (Side.LEFT, Side.RIGHT)


def test_normal_walk_contacts_follow_the_plan(plan):
    tr = SupportTracker(plan)
    s0 = plan.steps[0]
    sw = s0.side
    st = tr.update(0.5, both(True, True))
    assert st.active == (Side.LEFT, Side.RIGHT)
    meas = {sw.value: False, sw.other.value: True}
    st = tr.update(s0.t_liftoff_s + 0.3, meas)
    assert st.modes[sw] == FootMode.SWING and st.active == (sw.other,)
    st = tr.update(s0.t_touchdown_s + 0.01, both(True, True))
    assert st.modes[sw] == FootMode.STANCE and set(st.active) == {Side.LEFT, Side.RIGHT}


def test_contact_early_in_the_swing_is_lift_off_not_touch_down(plan):
    tr = SupportTracker(plan)
    s0 = plan.steps[0]
    st = tr.update(s0.t_liftoff_s + 0.05, both(True, True))  # foot still unloading
    assert st.modes[s0.side] == FootMode.LIFTING and s0.side not in st.active


def test_early_touchdown_enters_the_qp_and_is_latched(plan):
    tr = SupportTracker(plan)
    s0 = plan.steps[0]
    sw = s0.side
    tr.update(s0.t_liftoff_s + 0.2, {sw.value: False, sw.other.value: True})
    t_early = s0.t_liftoff_s + 0.7 * s0.swing_duration_s
    st = tr.update(t_early, both(True, True))
    assert st.modes[sw] == FootMode.EARLY_TOUCHDOWN and sw in st.active
    assert f"early_touchdown:{sw.value}" in st.events
    st = tr.update(t_early + 0.05, both(True, True))  # still before the planned touch-down
    assert st.modes[sw] == FootMode.EARLY_TOUCHDOWN and sw in st.active and not st.events
    st = tr.update(t_early + 0.06, {sw.value: False, sw.other.value: True})  # flicker: out of the QP this tick
    assert sw not in st.active and st.modes[sw] == FootMode.EARLY_TOUCHDOWN
    st = tr.update(s0.t_touchdown_s + 0.01, both(True, True))
    assert st.modes[sw] == FootMode.STANCE and sw in st.active


def test_late_touchdown_keeps_the_foot_out_until_contact(plan):
    tr = SupportTracker(plan)
    s0 = plan.steps[0]
    sw = s0.side
    tr.update(s0.t_liftoff_s + 0.4, {sw.value: False, sw.other.value: True})
    t_late = s0.t_touchdown_s + 0.02
    st = tr.update(t_late, {sw.value: False, sw.other.value: True})
    assert st.modes[sw] == FootMode.LATE_TOUCHDOWN and st.active == (sw.other,)
    assert f"late_touchdown:{sw.value}" in st.events and tr.late_since(sw) == pytest.approx(t_late)
    st = tr.update(t_late + 0.05, {sw.value: False, sw.other.value: True})
    assert st.modes[sw] == FootMode.LATE_TOUCHDOWN and sw not in st.active and not st.events
    # the target keeps descending from the planned touch-down pose, bounded
    p, v, a = late_touchdown_target(s0.position, t_late + 0.1, t_late, descend_speed_mps=0.1, max_extra_depth_m=0.05)
    assert p[2] == pytest.approx(s0.position[2] - 0.01) and v[2] == pytest.approx(-0.1)
    p, v, a = late_touchdown_target(s0.position, t_late + 5.0, t_late, descend_speed_mps=0.1, max_extra_depth_m=0.05)
    assert p[2] == pytest.approx(s0.position[2] - 0.05) and v[2] == 0.0
    st = tr.update(t_late + 0.08, both(True, True))
    assert st.modes[sw] == FootMode.STANCE and sw in st.active and f"touchdown_after_late:{sw.value}" in st.events


def test_lost_contact_of_a_confirmed_stance_foot_leaves_the_qp(plan):
    tr = SupportTracker(plan)
    st = tr.update(0.2, both(True, False))
    assert st.modes[Side.RIGHT] == FootMode.LOST_CONTACT and st.active == (Side.LEFT,)
    assert "lost_contact:right" in st.events


# ---- contact points of a foot (C++ ContactPointFilter, support_tracker.hpp) ---------------------------------

def test_point_filter_enters_above_on_and_leaves_after_hold_ticks_below_off():
    import numpy as np

    from locoqp._control import ContactPointFilter

    f = ContactPointFilter(4, on_N=10.0, off_N=3.0, hold_ticks=3)
    assert f.update(np.array([50.0, 50.0, 5.0, 0.0])) == 0b0011  # 5 N is not yet "on"
    assert f.rolling  # a loaded foot on part of its points
    assert f.update(np.array([50.0, 50.0, 11.0, 11.0])) == 0b1111 and not f.rolling
    # point 3 unloads: kept for two ticks below off_N, dropped on the third
    for k in range(2):
        assert f.update(np.array([50.0, 50.0, 20.0, 1.0])) == 0b1111
    assert f.update(np.array([50.0, 50.0, 20.0, 1.0])) == 0b0111
    # between the thresholds a point keeps its state (hysteresis), and a bounce back resets the count
    assert f.update(np.array([50.0, 50.0, 5.0, 5.0])) == 0b0111
    f.update(np.array([50.0, 50.0, 1.0, 0.0]))
    f.update(np.array([50.0, 50.0, 20.0, 0.0]))
    assert f.update(np.array([50.0, 50.0, 1.0, 0.0])) == 0b0111
    f.reset()
    assert f.mask == 0


def test_point_filter_rejects_bad_settings_by_name():
    import numpy as np

    from locoqp._control import ContactPointFilter

    with pytest.raises(ValueError, match="on_N"):
        ContactPointFilter(4, on_N=2.0, off_N=3.0)
    with pytest.raises(ValueError, match="hold_ticks"):
        ContactPointFilter(4, hold_ticks=0)
    with pytest.raises(ValueError, match="num_points"):
        ContactPointFilter(0)
    with pytest.raises(ValueError, match="fn_N"):
        ContactPointFilter(4).update(np.zeros(3))


def test_walking_tick_gives_force_only_to_the_points_that_carry_a_foot():
    """The walking tick with measured point forces: a stance foot measured on two of its points gets QP force on
    those two only (report.point_masks, the QP's contact forces); without point forces (the negative control)
    all four carry."""
    import numpy as np

    from locoqp.control import WalkingController
    from locoqp.planning.posture_ik import PostureIk
    from locoqp.planning.walking_plan import WalkingPlan
    from locoqp.robots import Robot

    from test_posture_ik import qp_solver

    robot = Robot.load("talos")
    plan = WalkingPlan.from_goal(robot, (0.3, 0.0, 0.0), ik=PostureIk.from_robot(robot, qp_solver=qp_solver()))
    ctrl = WalkingController(robot, plan)
    q, v = plan.q_table[0].copy(), np.zeros(robot.nv)
    t = plan.t_start_s + 0.1  # double support
    fn = np.zeros((2, 16))
    fn[0, :4] = [200.0, 200.0, 0.0, 0.0]  # left foot on points 0 and 1 only (rolled onto that edge)
    fn[1, :4] = 100.0
    both = {"left": True, "right": True}
    for _ in range(3):  # a point leaves after the filter's hold ticks
        ctrl.step(t, q, v, both, fn)
    assert ctrl.report.point_masks == (0b0011, 0b1111)
    assert ctrl.report.rolling_mask == 0b01
    lam = np.asarray(ctrl.wbc.contact_forces)
    assert np.allclose(lam[2:4], 0.0) and lam[:2, 2].sum() > 50.0 and lam[4:8, 2].sum() > 50.0  # (Np, 3) in W
    ctrl.reset()
    ctrl.step(t, q, v, both)  # blind to the points: all carry
    ctrl.step(t, q, v, both)
    lam = np.asarray(ctrl.wbc.contact_forces)
    assert ctrl.report.point_masks == (0b1111, 0b1111) and lam[2:4, 2].max() > 1.0
