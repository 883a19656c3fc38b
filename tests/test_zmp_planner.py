"""ZMP planning (LQR on the COM-ZMP model): checked against scipy's Riccati solver, the
Hamilton-Jacobi-Bellman equation, independent ODE integration and the support polygon."""

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from locoqp.planning import ZmpPlan, ZmpPlanner, ZmpPlanningError, zmp_reference_from_footsteps

G = 9.81
A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), np.zeros((2, 2))]])
B = np.vstack([np.zeros((2, 2)), np.eye(2)])
C = np.hstack([np.eye(2), np.zeros((2, 2))])


def lqr_terms(h, Q, R):
    """Cost terms in x_bar, u: x'Q1x + 2x'Nu + u'R1u - 2x'C'Q ybar - 2u'D'Q ybar + ybar'Q ybar."""
    D = -h * np.eye(2)
    return D, C.T @ Q @ C, C.T @ Q @ D, D.T @ Q @ D + R


def hjb_residuals(h, Q, R, S, s1, s0, dS, ds1, ds0, ybar):
    """Residuals of the HJB equation's quadratic, linear and constant coefficients (and their scale)."""
    D, Q1, N, R1 = lqr_terms(h, Q, R)
    NSB = N + S @ B
    R1i = np.linalg.inv(R1)
    w = B.T @ s1 / 2 - D.T @ Q @ ybar
    rS = dS + Q1 + S @ A + A.T @ S - NSB @ R1i @ NSB.T
    rs1 = ds1 - 2 * C.T @ Q @ ybar + A.T @ s1 - 2 * NSB @ R1i @ w
    rs0 = ds0 + ybar @ Q @ ybar - w @ R1i @ w
    scale = 1.0 + np.abs(S).max() + np.abs(s1).max() + abs(s0) + np.abs(ybar).max()
    return np.abs(rS).max(), np.abs(rs1).max(), abs(rs0), scale


def walk_reference(n_steps=10, step_length=0.25, width=0.2, ss=0.9, ds=0.5):
    landings = []
    for k in range(n_steps):
        y = width / 2 if k % 2 == 0 else -width / 2
        landings.append([step_length * (k + 1) if k < n_steps - 1 else step_length * (n_steps - 1), y])
    return zmp_reference_from_footsteps(
        np.array(landings), [0.0, width / 2], [0.0, -width / 2], first_swing="left",
        single_support_s=ss, double_support_s=ds, initial_hold_s=1.0, final_hold_s=1.0)


@pytest.fixture(scope="module")
def walk():
    ref = walk_reference()
    x0 = np.array([0.0, 0.0, 0.0, 0.0])
    return ref, x0


def fd(f, t, d=1e-3):
    """Fourth-order central difference of f at t."""
    return (-f(t + 2 * d) + 8 * f(t + d) - 8 * f(t - d) + f(t - 2 * d)) / (12 * d)


@pytest.mark.parametrize("z,Q,R", [
    (1.0, np.eye(2), np.zeros((2, 2))),
    (0.85, np.array([[2.0, 0.3], [0.3, 0.5]]), np.zeros((2, 2))),
    (0.7, np.eye(2), 0.01 * np.eye(2)),
])
def test_S_equals_scipy_continuous_are_for_constant_height(z, Q, R):
    planner = ZmpPlanner(com_height=z, Q=Q, R=R)
    D, Q1, N, R1 = lqr_terms(z / G, Q, R)
    S_ref = sla.solve_continuous_are(A, B, Q1, R1, s=N)
    plan = planner.plan([0.0, 1.0, 2.0], [[0, 0], [0.1, 0.05], [0.1, 0.05]], [0, 0, 0, 0])
    S_t = plan.S(np.linspace(0, 3, 7))
    assert np.allclose(planner.S, S_ref, rtol=0, atol=1e-12 * np.abs(S_ref).max())
    assert np.allclose(S_t, S_ref[None], rtol=0, atol=1e-12 * np.abs(S_ref).max())
    assert np.allclose(plan.terminal_cost, S_ref, atol=1e-12)


@pytest.mark.parametrize("Q,R", [(np.eye(2), np.zeros((2, 2))), (np.array([[2.0, 0.3], [0.3, 0.5]]), 0.002 * np.eye(2))])
def test_hjb_residual_vanishes_along_closed_form_plan(walk, Q, R):
    ref, x0 = walk
    z = 0.9
    plan = ZmpPlanner(com_height=z, Q=Q, R=R).plan(ref.times, ref.knots, x0)
    y_f = ref.knots[-1]
    rng = np.random.default_rng(0)
    ts = rng.uniform(ref.start_time + 0.01, ref.end_time - 0.01, 60)
    knots = ref.times
    ts = ts[np.min(np.abs(ts[:, None] - knots[None]), axis=1) > 5e-3]  # stencil inside one segment
    worst = 0.0
    for t in ts:
        e = plan.evaluate(t)
        dS = fd(plan.S, t)
        ds1 = fd(plan.s1, t)
        ds0 = fd(plan.s0, t)
        rS, rs1, rs0, scale = hjb_residuals(z / G, Q, R, e["S"], e["s1"], e["s0"], dS, ds1, ds0, e["y_d"] - y_f)
        worst = max(worst, max(rS, rs1, rs0) / scale)
    assert worst < 1e-8
    # With the terminal conditions (s1(t_f) = 0, s0(t_f) = 0, approached from inside the horizon) and
    # continuity across the knots, the ODE residual pins (S, s1, s0) down uniquely.
    e = plan.evaluate(ref.end_time - 1e-10)
    assert np.abs(e["s1"]).max() < 1e-8 and abs(e["s0"]) < 1e-8
    for tk in ref.times[1:-1]:
        a, b = plan.evaluate(tk - 1e-10), plan.evaluate(tk + 1e-10)
        for key in ("S", "s1", "s0", "x_d"):
            assert np.abs(np.asarray(a[key]) - b[key]).max() < 1e-8, (key, tk)


def test_policy_is_the_minimizer_of_the_hjb(walk):
    ref, x0 = walk
    Q, R, z = np.array([[1.5, 0.2], [0.2, 1.0]]), 0.001 * np.eye(2), 1.05
    plan = ZmpPlanner(com_height=z, Q=Q, R=R).plan(ref.times, ref.knots, x0)
    D, Q1, N, R1 = lqr_terms(z / G, Q, R)
    for t in np.linspace(ref.start_time, ref.end_time, 23):
        e = plan.evaluate(t)
        ybar = e["y_d"] - ref.knots[-1]
        K = np.linalg.solve(R1, N.T + B.T @ e["S"])
        k_ff = np.linalg.solve(R1, B.T @ e["s1"] / 2 - D.T @ Q @ ybar)
        assert np.allclose(e["K"], K, atol=1e-12)
        assert np.allclose(e["k_ff"], k_ff, atol=1e-10)
        xbar = e["x_d"] - plan.x_bar_origin
        assert np.allclose(e["u_d"], -K @ xbar - k_ff, atol=1e-10)


def closed_loop_rollout(plan, x0, t_end, rtol=1e-11):
    origin = plan.x_bar_origin

    def f(t, x):
        e = plan.evaluate(t)
        u = -e["K"] @ (x - origin) - e["k_ff"]
        return A @ x + B @ u

    return solve_ivp(f, (plan.start_time, t_end), x0, method="DOP853", rtol=rtol, atol=1e-13, dense_output=True)


def test_nominal_com_is_the_closed_loop_rollout_of_the_policy(walk):
    ref, x0 = walk
    plan = ZmpPlanner(com_height=0.9).plan(ref.times, ref.knots, x0)
    sol = closed_loop_rollout(plan, x0, ref.end_time)
    ts = np.linspace(ref.start_time, ref.end_time, 200)
    assert np.abs(sol.sol(ts).T - plan.state(ts)).max() < 1e-7


def test_comd_and_comdd_are_derivatives_of_com(walk):
    ref, x0 = walk
    plan = ZmpPlanner(com_height=0.9).plan(ref.times, ref.knots, x0)
    ts = np.linspace(ref.start_time + 0.01, ref.end_time + 0.5, 97)
    assert np.abs(fd(plan.com, ts, 1e-4) - plan.comd(ts)).max() < 1e-9
    assert np.abs(fd(plan.comd, ts, 1e-4) - plan.comdd(ts)).max() < 1e-8


def test_perturbed_rollout_converges_to_nominal_and_ends_at_final_zmp_at_rest():
    ref = walk_reference()
    ref = type(ref)(np.append(ref.times, ref.end_time + 1.5), np.vstack([ref.knots, ref.knots[-1]]))  # 2.5 s final rest
    x0 = np.zeros(4)
    plan = ZmpPlanner(com_height=0.9).plan(ref.times, ref.knots, x0)
    x_pert = x0 + np.array([0.1, -0.05, 0.1, 0.1])
    sol = closed_loop_rollout(plan, x_pert, ref.end_time + 3.0)  # past t_f: balance about the final ZMP
    err0 = np.abs(x_pert - plan.state(ref.start_time)).max()
    err_3s = np.abs(sol.sol(ref.start_time + 3.0) - plan.state(ref.start_time + 3.0)).max()
    assert err_3s < 1e-2 * err0
    for t in (ref.end_time, ref.end_time + 3.0):
        x = sol.sol(t)
        assert np.abs(x[:2] - ref.knots[-1]).max() < 1e-4, t
        assert np.abs(x[2:]).max() < 1e-4, t


def test_nominal_zmp_tracks_reference_and_stays_in_support_polygon_stepping_in_place():
    width, foot_len, foot_w = 0.2, 0.2, 0.1
    L, R = np.array([0.0, width / 2]), np.array([0.0, -width / 2])
    landings = [L, R, L, R, L, R]
    ref = zmp_reference_from_footsteps(landings, L, R, first_swing="left", single_support_s=0.8,
                                       double_support_s=0.4, initial_hold_s=1.0, final_hold_s=1.5)
    plan = ZmpPlanner(com_height=0.9).plan(ref.times, ref.knots, None)
    ts = np.linspace(ref.start_time, ref.end_time, 3001)
    zmp, zmp_d = plan.zmp(ts), plan.zmp_ref(ts)
    assert np.abs(zmp - zmp_d).max() < 0.01  # follows the reference (within a centimetre)
    margin = np.inf
    for ph in ref.phases:
        sel = (ts >= ph.t_begin_s) & (ts <= ph.t_end_s)
        p = zmp[sel]
        if ph.kind == "single":
            c = ref.knots[np.searchsorted(ref.times, ph.t_begin_s)]
            m = min((foot_len / 2 - np.abs(p[:, 0] - c[0])).min(), (foot_w / 2 - np.abs(p[:, 1] - c[1])).min())
        else:  # double support: the rectangle spanning both feet
            m = min((foot_len / 2 - np.abs(p[:, 0])).min(), (width / 2 + foot_w / 2 - np.abs(p[:, 1])).min())
        margin = min(margin, m)
    assert margin > 0.02  # strictly inside, with 2 cm to spare


def test_time_varying_height_with_constant_z_reproduces_constant_height_plan(walk):
    ref, x0 = walk
    z = 0.95
    x0 = x0 + np.array([0.02, -0.01, 0.05, 0.0])
    planner = ZmpPlanner(com_height=z, Q=np.array([[1.0, 0.1], [0.1, 2.0]]), R=0.001 * np.eye(2))
    cf = planner.plan(ref.times, ref.knots, x0)
    th = np.linspace(ref.start_time - 0.5, ref.end_time + 0.5, 7)
    nu = planner.plan_with_height(ref.times, ref.knots, x0, th, np.full(th.size, z))
    assert cf.kind == "closed_form" and nu.kind == "numeric"
    ts = np.linspace(ref.start_time, ref.end_time + 1.0, 777)
    a, b = cf.evaluate(ts), nu.evaluate(ts)
    for key in ("S", "s1", "s0", "K", "k_ff", "x_d", "u_d", "y_d", "com_height"):
        scale = max(1.0, np.abs(a[key]).max())
        assert np.abs(a[key] - b[key]).max() < 1e-7 * scale, key


def test_time_varying_height_matches_independent_riccati_integration():
    times = np.array([0.0, 1.0, 1.6, 2.4, 3.0, 4.0])
    knots = np.array([[0, 0], [0, 0], [0.15, 0.1], [0.15, 0.1], [0.3, -0.1], [0.3, 0.0]])
    Q, R = np.eye(2), np.zeros((2, 2))
    z0, amp, om = 0.9, 0.05, 2.0
    th = np.linspace(-0.1, 4.1, 61)
    zf = lambda t: z0 + amp * np.sin(om * t)
    zddf = lambda t: -amp * om**2 * np.sin(om * t)
    planner = ZmpPlanner(com_height=z0, Q=Q, R=R, max_step=0.01)
    plan = planner.plan_with_height(times, knots, [0, 0, 0, 0], th, zf(th), amp * om * np.cos(om * th), zddf(th))
    y_f = knots[-1]

    def rhs(t, v):
        S, s1 = v[:16].reshape(4, 4), v[16:20]
        h = zf(t) / (zddf(t) + G)
        D, Q1, N, R1 = lqr_terms(h, Q, R)
        ybar = np.array([np.interp(t, times, knots[:, 0]), np.interp(t, times, knots[:, 1])]) - y_f
        NSB = N + S @ B
        R1i = np.linalg.inv(R1)
        w = B.T @ s1 / 2 - D.T @ Q @ ybar
        dS = -(Q1 + S @ A + A.T @ S - NSB @ R1i @ NSB.T)
        ds1 = -(-2 * C.T @ Q @ ybar + A.T @ s1 - 2 * NSB @ R1i @ w)
        ds0 = -(ybar @ Q @ ybar - w @ R1i @ w)
        return np.concatenate([dS.ravel(), ds1, [ds0]])

    hf = zf(4.0) / (zddf(4.0) + G)
    D, Q1, N, R1 = lqr_terms(hf, Q, R)
    Sf = sla.solve_continuous_are(A, B, Q1, R1, s=N)
    sol = solve_ivp(rhs, (4.0, 0.0), np.concatenate([Sf.ravel(), np.zeros(5)]), method="DOP853",
                    rtol=1e-12, atol=1e-14, dense_output=True, max_step=0.05)
    ts = np.linspace(0.0, 4.0, 101)
    e = plan.evaluate(ts)
    ref = sol.sol(ts).T
    assert np.abs(e["S"].reshape(-1, 16) - ref[:, :16]).max() < 1e-7 * np.abs(Sf).max()
    assert np.abs(e["s1"] - ref[:, 16:20]).max() < 1e-7 * max(1.0, np.abs(ref[:, 16:20]).max())
    assert np.abs(e["s0"] - ref[:, 20]).max() < 1e-7
    assert np.allclose(e["com_height"], zf(ts), atol=1e-6)
    # S really varies with the height (the test is not the constant case in disguise).
    assert np.ptp(e["S"][:, 0, 0]) > 1e-2 * np.abs(Sf).max()
    # The nominal COM is the closed-loop rollout of the time-varying policy.
    roll = closed_loop_rollout(plan, np.zeros(4), 4.0, rtol=1e-10)
    assert np.abs(roll.sol(ts).T - e["x_d"]).max() < 1e-6


def test_quintic_height_is_interpolated_exactly():
    c = np.array([0.9, 0.02, -0.03, 0.01, -0.002, 0.0001])
    z = lambda t, d=0: np.polyval(np.polyder(c[::-1], d), t) if d else np.polyval(c[::-1], t)
    th = np.array([0.0, 0.7, 1.5, 3.0])
    planner = ZmpPlanner(com_height=0.9)
    plan = planner.plan_with_height([0.0, 3.0], [[0, 0], [0, 0]], None, th, z(th), z(th, 1), z(th, 2))
    ts = np.linspace(0, 3, 41)
    e = plan.evaluate(ts)
    assert np.abs(e["com_height"] - z(ts)).max() < 1e-12
    assert np.abs(e["com_height_ddot"] - z(ts, 2)).max() < 1e-10


def test_balance_is_infinite_horizon_lqr_about_target():
    planner = ZmpPlanner(com_height=0.9)
    k = np.array([0.05, -0.02])
    plan = planner.balance(k, x0=[0.1, 0.0, 0.0, 0.2])
    assert plan.kind == "balance" and plan.duration == np.inf
    assert np.allclose(plan.x_bar_origin, [0.05, -0.02, 0, 0])
    ts = np.array([0.0, 0.5, 10.0])
    assert np.allclose(plan.S(ts), planner.S[None])
    assert np.all(plan.s1(ts) == 0) and np.all(plan.s0(ts) == 0)
    sol = closed_loop_rollout(plan, np.array([0.1, 0.0, 0.0, 0.2]), 8.0)
    assert np.abs(sol.sol(ts[:2]).T - plan.state(ts[:2])).max() < 1e-8
    assert np.abs(sol.y[:, -1] - plan.x_bar_origin).max() < 1e-4
    rest = planner.balance(k)
    assert np.allclose(rest.state(3.0), [0.05, -0.02, 0, 0]) and np.allclose(rest.comdd(3.0), 0)


def test_plan_continues_as_balance_about_final_zmp_after_horizon(walk):
    ref, x0 = walk
    plan = ZmpPlanner(com_height=0.9).plan(ref.times, ref.knots, x0)
    tf = ref.end_time
    a, b = plan.evaluate(tf - 1e-9), plan.evaluate(tf + 1e-9)
    for key in ("S", "s1", "x_d", "u_d", "y_d"):
        assert np.allclose(a[key], b[key], atol=1e-7), key
    assert np.allclose(plan.zmp_ref(tf + 5.0), ref.knots[-1])


def test_scalar_and_array_times_give_matching_shapes(walk):
    ref, x0 = walk
    plan = ZmpPlanner().plan(ref.times, ref.knots, x0)
    assert isinstance(plan, ZmpPlan)
    assert plan.S(1.0).shape == (4, 4) and plan.S([1.0, 2.0]).shape == (2, 4, 4)
    assert plan.K(1.0).shape == (2, 4) and plan.K(np.array([1.0])).shape == (1, 2, 4)
    assert plan.s1(1.0).shape == (4,) and isinstance(plan.s0(1.0), float) and plan.s0([1.0, 2.0]).shape == (2,)
    assert plan.com(1.0).shape == (2,) and plan.comd([1.0, 2.0, 3.0]).shape == (3, 2)
    assert plan.comdd(1.0).shape == (2,) and plan.zmp_ref(np.arange(3.0)).shape == (3, 2)
    assert plan.duration == pytest.approx(ref.end_time - ref.start_time)
    s = plan.sample(2.5)
    assert np.allclose(s.S, plan.S(2.5)) and np.allclose(s.x_d, plan.state(2.5)) and s.t_s == 2.5


def test_bad_input_is_rejected_naming_the_argument():
    good_t, good_y, x0 = [0.0, 1.0, 2.0], [[0, 0], [0.1, 0], [0.1, 0]], [0, 0, 0, 0]
    cases = [
        (dict(com_height=0.0), "com_height"),
        (dict(com_height=-1.0), "com_height"),
        (dict(com_height=np.nan), "com_height"),
        (dict(Q=np.diag([1.0, -1.0])), "Q"),
        (dict(Q=np.array([[1.0, 0.5], [0.0, 1.0]])), "Q"),
        (dict(Q=np.eye(3)), "Q"),
        (dict(R=-np.eye(2)), "R"),
        (dict(R=np.full((2, 2), np.inf)), "R"),
    ]
    for kwargs, name in cases:
        with pytest.raises(ValueError, match=name):
            ZmpPlanner(**kwargs)
    planner = ZmpPlanner()
    plan_cases = [
        (([0.0, 1.0, 1.0], good_y, x0), "times"),
        (([0.0, 2.0, 1.0], good_y, x0), "times"),
        (([0.0], [[0, 0]], x0), "times"),
        (([0.0, 1.0, np.nan], good_y, x0), "times"),
        ((good_t, [[0, 0], [0, 0]], x0), "zmp_knots"),
        ((good_t, [[0, 0, 0]] * 3, x0), "zmp_knots"),
        ((good_t, [[0, 0], [np.nan, 0], [0, 0]], x0), "zmp_knots"),
        ((good_t, good_y, [0, 0, 0]), "x0"),
        ((good_t, good_y, [0, 0, np.inf, 0]), "x0"),
    ]
    for args, name in plan_cases:
        with pytest.raises(ValueError, match=name):
            planner.plan(*args)
    with pytest.raises(ValueError, match="height"):
        planner.plan_with_height(good_t, good_y, x0, [0.0, 2.0], [0.9, -0.1])
    with pytest.raises(ValueError, match="height_times"):
        planner.plan_with_height(good_t, good_y, x0, [0.5, 2.0], [0.9, 0.9])  # does not cover the horizon
    with pytest.raises(ValueError, match="height_ddot"):
        planner.plan_with_height(good_t, good_y, x0, [0.0, 2.0], [3.0, 3.0], [0, 0], [-10.0, -10.0])
    with pytest.raises(ValueError, match="zmp_target"):
        planner.balance([0.0, 0.0, 0.0])
    plan = planner.plan(good_t, good_y, x0)
    with pytest.raises(ValueError, match="t"):
        plan.S(-0.1)
    with pytest.raises(ValueError, match="t"):
        plan.com(np.nan)
    with pytest.raises(ZmpPlanningError):
        planner.plan(good_t, good_y, "abc")
