"""Per-tick fast paths of walking agree with the straightforward computations they replace."""

import numpy as np
import pytest

from locoqp.planning.footsteps import Side
from locoqp.planning.posture_ik import PostureIk
from locoqp.planning.walking_plan import WalkingPlan
from locoqp.robots import Robot
from locoqp.scenarios.walking import FootContactSensor
from locoqp.simulation import Plant

from test_posture_ik import qp_solver
from test_walking_plan import atlas_climb_plan  # noqa: F401  (a fixture: Atlas climbing a riser, with a toe-off)


@pytest.fixture(scope="module")
def talos_plan():
    robot = Robot.load("talos")
    ik = PostureIk.from_robot(robot, qp_solver=qp_solver())
    return robot, WalkingPlan.from_goal(robot, (0.6, 0.1, 0.3), ik=ik)


def test_plan_step_and_stance_lookups_equal_the_footstep_plans_scan(talos_plan):
    _, wp = talos_plan
    fp = wp.footsteps
    edges = [t for s in fp.steps for t in (s.t_liftoff_s, s.t_touchdown_s)]
    ts = np.concatenate([np.linspace(wp.t_start_s - 0.1, wp.t_end_s + 0.1, 997), edges, np.nextafter(edges, -np.inf)])
    for t in ts:
        assert wp.step_in_flight(t) is fp.step_in_flight(t)
        for side in (Side.LEFT, Side.RIGHT):
            pose, R = wp.foot_pose_and_rotation(side, t)
            ref = fp.foot_pose_at(side, t)
            assert np.array_equal(pose.position, ref.position) and pose.yaw == ref.yaw
            assert np.array_equal(R, ref.rotation)


def test_lazy_sample_fields_equal_their_sources(talos_plan):
    _, wp = talos_plan
    step = wp.footsteps.steps[1]
    for t in (wp.t_start_s, 0.5 * (step.t_liftoff_s + step.t_touchdown_s), step.t_touchdown_s + 0.05, wp.t_end_s):
        s = wp.sample(t)
        in_flight = wp.footsteps.step_in_flight(t)
        assert s.contacts == tuple(x for x in (Side.LEFT, Side.RIGHT) if in_flight is None or in_flight.side is not x)
        if in_flight is None:
            assert s.swing is None and s.swing_side is None
        else:
            assert s.swing_side is in_flight.side
            assert np.array_equal(s.swing.position, wp.swings[in_flight.index].sample(t).position)
        zs = wp.zmp_plan.cpp.sample(s.zmp_plan_time_s)
        z, zd, zdd = wp.com_height_reference(t)
        assert np.array_equal(s.com, [zs.x_d[0], zs.x_d[1], z]) and np.array_equal(s.comdd, [zs.u_d[0], zs.u_d[1], zdd])
        assert np.array_equal(s.zmp, [zs.y_d[0], zs.y_d[1], wp.support_height(t)])
        q, v, a = wp.posture(t)
        assert np.array_equal(s.q_des, q) and np.array_equal(s.v_des, v) and np.array_equal(s.a_des, a)


def test_foot_contact_sensor_equals_the_plants_foot_normal_forces():
    robot = Robot.load("talos")
    plant = Plant(robot, visual_meshes=False)
    plant.reset(robot.q_nominal, preload=True)
    sensor = FootContactSensor(plant, 30.0)
    rng = np.random.default_rng(0)
    kp, kd = robot.pd_gains()
    qn = robot.q_nominal[robot.actuated_q_indices]
    seen = set()
    for k in range(600):  # a PD stance shaken by random torques: contacts come and go
        q, v = plant.state()
        tau = kp * (qn - q[robot.actuated_q_indices]) - kd * v[robot.actuated_v_indices] + rng.normal(0, 60, robot.nu)
        plant.step(tau)
        fc = plant.foot_contacts()
        ref = [fc["left"].normal_force_N, fc["right"].normal_force_N]
        got = sensor.normal_forces_N()
        assert got == pytest.approx(ref, rel=1e-12, abs=1e-9)
        seen.add(plant.data.ncon)
    assert max(seen) >= 4  # several contact points were exercised


# ------------------------------------------------------------------------------------------------------------
# The C++ walking tick (locoqp._control.WalkingPlanTable / WalkingControllerCore) against the Python plan and
# support rules it replaces (locoqp.planning.walking_plan, locoqp.planning.support), which stay as the oracles.
SIDE_OF = (Side.LEFT, Side.RIGHT)


def _times(wp):
    edges = [t for s in wp.footsteps.steps for t in (s.t_liftoff_s, s.t_touchdown_s)]
    edges += [t for x in wp.toe_offs.values() for t in (x.t_begin_s, x.t_end_s)]
    return np.concatenate([np.linspace(wp.t_start_s - 0.05, wp.t_end_s + 0.05, 613), edges, np.nextafter(edges, -np.inf)])


@pytest.mark.parametrize("which", ["talos_plan", "atlas_climb_plan"])
def test_cpp_plan_table_samples_equal_the_python_plan(which, request):
    """Posture (Hermite + pin.integrate), step in flight, planned poses, toe-off side, swing targets, COM and
    support heights of the C++ table equal WalkingPlan's Python sampling (1e-12: the same arithmetic)."""
    from locoqp.control import WalkingController

    robot, wp = request.getfixturevalue(which)
    table = wp.tick_table()
    ctrl = WalkingController(robot, wp)
    core = ctrl.core
    for t in _times(wp):
        s = wp.sample(t)
        i = table.step_in_flight(t)
        assert (None if i < 0 else wp.footsteps.steps[i]) is s.step
        assert table.toe_off_side(t) == (-1 if s.toe_off_side is None else SIDE_OF.index(s.toe_off_side))
        for j, side in enumerate(SIDE_OF):
            p, R = table.foot_pose(j, t)
            pose, R_ref = wp.foot_pose_and_rotation(side, t)
            assert np.array_equal(p, pose.position) and np.array_equal(R, R_ref)
        if i >= 0:
            ref = wp.swings[wp.footsteps.steps[i].index].sample(t)
            got = table.swing_target(i, t)
            for a, b in zip(got, (ref.position, ref.rotation, ref.velocity, ref.angular_velocity, ref.acceleration,
                                  ref.angular_acceleration)):
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        assert table.com_height(t) == pytest.approx(wp.com_height_reference(t)[0], abs=1e-12)
        assert table.support_height(t) == pytest.approx(wp.support_height(t), abs=1e-12)
        com, zmp, mask = core.references(t)
        np.testing.assert_allclose(com, s.com, atol=1e-12)
        np.testing.assert_allclose(zmp, s.zmp, atol=1e-12)
    # the posture the C++ tick hands the QP: open-loop ticks at the plan's own states
    for t in np.linspace(wp.t_start_s + 0.0005, wp.t_end_s - 0.0005, 41):
        q, v, a = wp.posture(t)
        ctrl.step(t, q, v)
        np.testing.assert_allclose(core.q_des, q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(core.v_des, v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(core.a_des, a, rtol=0, atol=1e-12)


def _measured_contact(wp, t):
    """The plan's contacts, disturbed step by step (step k by k % 4): as planned; an early touch-down (contact from
    70 % of the swing); a late one (no contact for 40 ms after the planned touch-down); a flicker at 20 % of the
    swing (lifting) and a lost contact 100 ms after the touch-down."""
    c = {side.value: side in wp.sample(t).contacts for side in SIDE_OF}
    for s in wp.footsteps.steps:
        T, side, kind = s.swing_duration_s, s.side.value, s.index % 4
        if kind == 1 and s.t_liftoff_s + 0.7 * T <= t < s.t_touchdown_s:
            c[side] = True
        elif kind == 2 and s.t_touchdown_s <= t < s.t_touchdown_s + 0.04:
            c[side] = False
        elif kind == 3 and (s.t_liftoff_s + 0.2 * T <= t < s.t_liftoff_s + 0.2 * T + 0.01
                            or s.t_touchdown_s + 0.1 <= t < s.t_touchdown_s + 0.12):
            c[side] = not c[side]
    return c


def test_cpp_support_tracker_follows_the_python_rules(talos_plan):
    """Foot modes, feet in the QP and support events of the C++ tick equal locoqp.planning.support.SupportTracker's
    on a disturbed measured contact (early and late touch-downs, a flicker while lifting, a lost contact)."""
    from locoqp.control import WalkingController
    from locoqp.planning.support import SupportTracker

    robot, wp = talos_plan
    ctrl = WalkingController(robot, wp)
    tracker = SupportTracker(wp.footsteps)
    seen = set()
    for t in np.arange(wp.t_start_s, wp.t_end_s + 0.1, 0.002):
        s = wp.sample(t)
        meas = _measured_contact(wp, t)
        n_events = len(ctrl.events)
        ctrl.step(t, s.q_des, s.v_des, meas)
        st = tracker.update(t, meas)
        got = ctrl.support_state
        assert got.modes == st.modes, t
        assert got.active == st.active, t
        assert [e for _, e in ctrl.events[n_events:] if ":" in e] == st.events, t
        seen.update(m.value for m in st.modes.values())
    assert seen >= {"stance", "swing", "lifting", "early_touchdown", "late_touchdown", "lost_contact"}, seen


def test_the_tick_report_carries_the_qp_torque_excess_before_the_clamp(talos_plan):
    """A solver tolerance loose enough (primal 0.1) that an 'optimal' answer may cross a torque row it did not
    need: one joint's limits tightened to 80 % of its torque, the QP's torque exceeds them; the tick report gives the
    excess before the clamp (the oracle: the QP's torque H_a q_ddot + C_a - J_a' lambda from its solution), the tick
    falls back, and the commanded torque stays within the limits."""
    from locoqp import _control
    from locoqp.control import WalkingController

    robot, wp = talos_plan
    ctrl = WalkingController(robot, wp, qp_settings={"primal_tolerance": 1.0})  # per-row relative: loose enough to leave a torque row violated
    t = wp.t_start_s + 0.3
    q, v, _ = wp.posture(t)
    ctrl.step(t, q, v)
    assert ctrl.report.torque_excess_Nm == 0.0 and ctrl.last_info.status == "Optimal"
    tau = ctrl.wbc.tau.copy()
    j = int(np.argmax(np.abs(tau)))
    core = ctrl.wbc.core
    p = core.params
    lo, hi = np.array(p.tau_min), np.array(p.tau_max)
    hi[j], lo[j] = 0.8 * abs(tau[j]), -0.8 * abs(tau[j])
    p.tau_min, p.tau_max = lo, hi
    core.set_params(p)
    ctrl.step(t, q, v)
    assert ctrl.last_info.qp_status == "Optimal"  # the solver's own verdict, within its loose tolerance
    z = core.qp_solution()
    dyn = _control.RobotDynamics(ctrl.wbc.model)
    dyn.update(q, v)
    nv, na = robot.nv, robot.nv - 6
    G = dyn.contact_jacobian.T @ np.kron(np.eye(dyn.contact_jacobian.shape[0] // 3), core.friction_basis)
    tau_qp = dyn.mass_matrix[6:] @ z[:nv] + dyn.nonlinear_effects[6:] - G[6:] @ z[nv:nv + G.shape[1]]
    excess = max(np.max(tau_qp - hi), np.max(lo - tau_qp))
    assert excess > 1.0
    assert ctrl.report.torque_excess_Nm == pytest.approx(excess, rel=1e-6)
    assert ctrl.last_info.status != "Optimal"  # beyond torque_limit_tolerance_Nm: the safe fallback
    assert len(hi) == na and np.all(ctrl.wbc.tau <= hi) and np.all(ctrl.wbc.tau >= lo)


def test_torque_limit_violations_count_the_qp_excess_before_the_clamp():
    """The commanded torque is always clamped into the limits; the metric counts the ticks whose QP torque
    exceeded them before the clamp by more than the acceptance tolerance (1e-5 N m)."""
    from locoqp.reports.log import RunLog
    from locoqp.reports.metrics import compute_metrics

    log = RunLog(robot="r", scenario="s", tau_lower=-np.ones(2), tau_upper=np.ones(2))
    for k, excess in enumerate((0.0, 5e-6, 2e-5, 3.0)):
        log.append(t_s=0.001 * k, p_W_com=np.zeros(3), p_W_com_ref=np.zeros(3), p_W_zmp=np.zeros(2),
                   p_W_zmp_ref=np.zeros(2), contact_plan=np.ones(2, bool), contact_measured=np.ones(2, bool),
                   f_W_feet=np.zeros((2, 3)), tau=np.array([1.0, -1.0]), torque_excess_Nm=excess,
                   solve_time_s=1e-5, control_time_s=2e-5, iterations=0, path=0, base_height_m=1.0)
    m = compute_metrics(log, seed=0, fell=False, wall_time_s=1.0)
    assert m.torque_limit_violations == 2  # the commanded torques are all at the limits, two QP answers were not


def test_no_shipped_module_imports_the_test_hooks():
    """The test hooks live in locoqp._control_testing, which none of the shipped modules load."""
    import subprocess
    import sys

    code = ("import sys, locoqp, locoqp.control, locoqp.planning, locoqp.scenarios, locoqp.cli, locoqp.solver;"
            "from locoqp import _control;"
            "assert 'locoqp._control_testing' not in sys.modules, 'imported';"
            "assert not hasattr(_control.WholeBodyControllerCore, '_inject_solver_failure');"
            "assert not hasattr(_control.WholeBodyControllerCore, '_run_ticks')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]


def test_the_qp_torque_rows_equal_the_dense_formula_across_contact_switches(talos_plan):
    """The torque rows [H_a, -G_a, 0; -H_a, G_a, 0] (G = J' V on the active points, zero columns for the others) are
    written on H's structural non-zeros only, and an inactive point's columns only on the tick the point set changes:
    through double support, each single support and double support again they equal the dense formula from
    RobotDynamics (H, J) and the friction basis."""
    from locoqp import _control
    from locoqp.control import WalkingController

    robot, wp = talos_plan
    ctrl = WalkingController(robot, wp)
    core = ctrl.wbc.core
    dyn = _control.RobotDynamics(ctrl.wbc.model)
    steps = wp.footsteps.steps
    swing = lambda s: 0.5 * (s.t_liftoff_s + s.t_touchdown_s)  # noqa: E731
    ts = [wp.t_start_s + 0.05, swing(steps[0]), swing(steps[1]), wp.t_end_s - 0.01, swing(steps[0])]
    K = [len(robot.feet[s].contact_points_F) for s in ("left", "right")]
    seen = set()
    for t in ts:
        q, v, _ = wp.posture(t)
        ctrl.step(t, q, v)
        report = ctrl.report
        active = np.concatenate([[bool(report.active_mask >> b & 1) and bool(report.point_masks[b] >> j & 1)
                                  for j in range(K[b])] for b in range(2)])
        seen.add(tuple(active))
        dyn.update(q, v)
        H, J = dyn.mass_matrix, dyn.contact_jacobian
        G = J.T @ np.kron(np.diag(active.astype(float)), core.friction_basis)
        n_eta = 3 * len(active)
        top = np.hstack([H[6:], -G[6:], np.zeros((robot.nv - 6, n_eta))])
        expected = np.vstack([top, -top])
        P, _ = core.qp_inequalities()
        np.testing.assert_allclose(P, expected, rtol=0, atol=1e-12)
        assert np.all(P[expected == 0] == 0)
    assert len(seen) == 3  # both feet, the left alone, the right alone


def test_a_tick_returns_a_fresh_writable_float64_torque(talos_plan):
    """The binding's torque (numpy.empty filled in C++, not nanobind's export): (nu,) float64, C-contiguous, writable,
    the core's tau, and a new array each tick: the caller may keep or overwrite it."""
    from locoqp.control import WalkingController

    robot, wp = talos_plan
    ctrl = WalkingController(robot, wp)
    t = wp.t_start_s + 0.3
    q, v, _ = wp.posture(t)
    tau = ctrl.step(t, q, v, {"left": True, "right": True})
    assert tau.shape == (robot.nv - 6,) and tau.dtype == np.float64 and tau.flags.c_contiguous and tau.flags.writeable
    assert np.array_equal(tau, ctrl.core.tau)
    kept = tau.copy()
    tau[:] = 1e6
    q2, v2, _ = wp.posture(t + 0.001)
    tau2 = ctrl.step(t + 0.001, q2, v2, {"left": True, "right": True})
    assert not np.shares_memory(tau, tau2) and np.all(tau == 1e6) and np.array_equal(tau2, ctrl.core.tau)
    assert not np.array_equal(tau2, kept)  # a new tick's torque, written into a new array
