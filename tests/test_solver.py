"""locoqp's QP solver against independent solvers (quadprog, DAQP, ProxQP) and its KKT conditions."""

from __future__ import annotations

import numpy as np
import pytest

from locoqp import BlockDiagonalHessian, QpPath, QpSettings, QpSolver, QpStatus
from locoqp.solver import QpMethod
from locoqp._solver_testing import heap_allocations_in_sequence
from locoqp.solver.synthetic import controller_like_sequence, random_qp
from test_solver_oracles import kkt_residuals, solve_daqp, solve_proxsuite, solve_quadprog

TOL = 1e-9


def assert_optimal_with_small_kkt(qp, res):
    """Optimal, and the KKT residuals recomputed here from the returned point are <= 1e-9 (scaled)."""
    assert res.status == QpStatus.Optimal, res.message
    rp, rd, rc = kkt_residuals(*qp, res)
    assert rp <= TOL and rd <= TOL and rc <= TOL, (rp, rd, rc)
    assert res.primal_residual <= TOL and res.dual_residual <= TOL
    # the solver's own residuals match the recomputed ones (its primal residual is an upper bound: rows
    # cleared by a lower bound of their norm are measured with that bound)
    assert rp <= res.primal_residual * (1 + 1e-12) + 1e-16
    # (per variable: rounding in each variable's own scale, hence the wider absolute margin, still 1e-2 of TOL)
    assert res.dual_residual == pytest.approx(rd, abs=1e-11)


def relative_gap(z, z_ref):
    return np.abs(z - z_ref).max() / (1.0 + np.abs(z_ref).max())


@pytest.mark.parametrize("n", [2, 5, 10, 30, 60, 120, 200])
def test_random_qps_match_quadprog_with_kkt_below_1e9(n):
    rng = np.random.default_rng(n)
    solver = QpSolver()
    for trial in range(6 if n <= 60 else 2):
        n_eq = int(rng.integers(0, max(1, n // 3)))
        n_ineq = int(rng.integers(0, 2 * n))
        qp = random_qp(n, n_eq, n_ineq, rng, bounds=trial % 3 != 2)
        solver.reset()
        res = solver.solve(*qp)
        assert_optimal_with_small_kkt(qp, res)
        assert relative_gap(res.z, solve_quadprog(*qp)) < 1e-7


@pytest.mark.parametrize("n", [8, 40])
def test_random_qps_match_daqp_and_proxsuite(n):
    rng = np.random.default_rng(100 + n)
    solver = QpSolver()
    for _ in range(4):
        qp = random_qp(n, n // 4, n, rng)
        res = solver.solve(*qp)
        assert_optimal_with_small_kkt(qp, res)
        zd, flag = solve_daqp(*qp)
        assert flag == 1
        assert relative_gap(res.z, zd) < 1e-7
        assert relative_gap(res.z, solve_proxsuite(*qp)) < 1e-6


def test_multiplier_signs_and_active_set_are_consistent():
    rng = np.random.default_rng(3)
    W, g, A, b, P, f, lb, ub = qp = random_qp(25, 5, 40, rng)
    res = QpSolver().solve(*qp)
    assert_optimal_with_small_kkt(qp, res)
    active = set(res.active_set.ineq.tolist())
    assert np.all(np.asarray(res.y_ineq)[[i for i in range(40) if i not in active]] == 0)
    assert np.all(np.asarray(res.y_bound)[res.active_set.lower] <= 0)
    assert np.all(np.asarray(res.y_bound)[res.active_set.upper] >= 0)
    np.testing.assert_allclose(np.asarray(res.z)[res.active_set.lower], lb[res.active_set.lower])
    np.testing.assert_allclose(np.asarray(res.z)[res.active_set.upper], ub[res.active_set.upper])


# ---- degenerate problems -----------------------------------------------------------------------------
def _base_qp(n=6, seed=0):
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    W = M @ M.T + n * np.eye(n)
    g = rng.standard_normal(n) * 5
    return rng, W, g


def test_duplicate_and_dependent_rows_are_handled():
    rng, W, g = _base_qp()
    n = 6
    A0 = rng.standard_normal((2, n))
    b0 = A0 @ np.full(n, 0.1)
    A = np.vstack([A0, A0[0] + 2 * A0[1], A0[0]])  # dependent and duplicate equalities, consistent
    b = np.concatenate([b0, [b0[0] + 2 * b0[1], b0[0]]])
    P0 = rng.standard_normal((3, n))
    f0 = P0 @ np.full(n, 0.1) - 0.05  # not satisfied at 0.1: becomes active
    P = np.vstack([P0, P0, 2 * P0[:1], np.zeros((1, n))])  # duplicates, a scaled copy, a zero row
    f = np.concatenate([f0, f0, 2 * f0[:1], [0.0]])
    lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
    lb[0], ub[1] = -0.2, 0.15
    qp = (W, g, A, b, P, f, lb, ub)
    res = QpSolver().solve(*qp)
    assert_optimal_with_small_kkt(qp, res)
    z_ref = solve_quadprog(W, g, A0, b0, P0, f0, lb, ub)
    assert relative_gap(res.z, z_ref) < 1e-8


def test_zero_rows_infinite_bounds_and_fixed_variables():
    rng, W, g = _base_qp(5, 1)
    A = np.vstack([rng.standard_normal((1, 5)), np.zeros((1, 5))])
    b = np.array([0.3, 0.0])
    P = np.vstack([rng.standard_normal((2, 5)), np.zeros((1, 5))])
    f = np.array([np.inf, 0.1, 1.0])  # an absent row, a real one, a zero row that always holds
    lb = np.array([-np.inf, -np.inf, 0.25, -1.0, -np.inf])
    ub = np.array([np.inf, 0.0, 0.25, np.inf, np.inf])  # z2 fixed (lb = ub)
    qp = (W, g, A, b, P, f, lb, ub)
    res = QpSolver().solve(*qp)
    assert_optimal_with_small_kkt(qp, res)
    assert res.z[2] == 0.25
    z_ref = solve_quadprog(W, g, A[:1], b[:1], P[1:2], f[1:2], lb, ub)
    assert relative_gap(res.z, z_ref) < 1e-8


def test_inequality_duplicating_a_bound():
    rng, W, g = _base_qp(4, 2)
    g = np.array([10.0, -3.0, 1.0, 0.5])  # pushes z0 negative
    P = np.array([[-1.0, 0, 0, 0], [-2.0, 0, 0, 0]])  # z0 >= 0.5 twice, and as a bound
    f = np.array([-0.5, -1.0])
    lb = np.array([0.5, -np.inf, -np.inf, -np.inf])
    qp = (W, g, None, None, P, f, lb, None)
    res = QpSolver().solve(*qp)
    assert_optimal_with_small_kkt(qp, res)
    assert res.z[0] == pytest.approx(0.5, abs=1e-12)


# ---- infeasible problems ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["diagonal", "low_rank", "dense"])
def test_feasible_qps_whose_bulk_bound_fixes_would_make_equalities_dependent(kind):
    """Sparse equality rows, a structured W and many bounds active at the optimum: the first solve's
    bulk correction must not fix bounds that leave the equalities dependent on the free columns
    (it reported "infeasible" on most such QPs); every QP is solved, matching quadprog."""
    rng = np.random.default_rng(11)
    n, neq = 16, 7
    for trial in range(25):
        W = BlockDiagonalHessian()
        if kind == "diagonal":
            W.add_diagonal_block(n)
            W.set_diagonal(0, 0.5 + rng.random(n))
        elif kind == "low_rank":
            W.add_low_rank_plus_diagonal_block(n, 2)
            Q = rng.standard_normal((2, 2))
            W.set_low_rank(0, 0.5 + rng.random(n), rng.standard_normal((2, n)), Q @ Q.T)
        else:
            W.add_dense_block(n)
            M = rng.standard_normal((n, n))
            W.set_dense(0, M @ M.T + np.eye(n))
        A = rng.standard_normal((neq, n)) * (rng.random((neq, n)) < 0.5)
        lb, ub = -rng.random(n) - 0.1, rng.random(n) + 0.1
        b = A @ (lb + (ub - lb) * rng.random(n))
        g = 3 * rng.standard_normal(n)
        qp = (W.to_dense(), g, A, b, np.zeros((0, n)), np.zeros(0), lb, ub)
        res = QpSolver().solve(W, g, A, b, None, None, lb, ub)
        assert_optimal_with_small_kkt(qp, res)
        assert relative_gap(np.array(res.z), solve_quadprog(*qp)) < 1e-7, trial


@pytest.mark.parametrize(
    "case",
    ["lb_above_ub", "inconsistent_equalities", "opposite_rows", "equality_outside_bounds", "zero_row_negative_f",
     "rows_against_bounds"],
)
def test_infeasible_problems_are_reported_infeasible(case):
    n = 4
    W, g = np.eye(n), np.ones(n)
    A = b = P = f = lb = ub = None
    if case == "lb_above_ub":
        lb, ub = np.zeros(n), np.zeros(n)
        lb[1] = 1.0
    elif case == "inconsistent_equalities":
        A = np.array([[1.0, 1, 0, 0], [2.0, 2, 0, 0]])
        b = np.array([1.0, 3.0])
    elif case == "opposite_rows":
        P = np.array([[1.0, 1, 1, 0], [-1.0, -1, -1, 0]])
        f = np.array([-1.0, -1.0])  # sum <= -1 and sum >= 1
    elif case == "equality_outside_bounds":
        A = np.array([[1.0, 1, 1, 1]])
        b = np.array([10.0])
        lb, ub = -np.ones(n), np.ones(n)
    elif case == "zero_row_negative_f":
        P = np.zeros((1, n))
        f = np.array([-1e-3])
    elif case == "rows_against_bounds":
        P = np.array([[1.0, 1, 0, 0]])
        f = np.array([-3.0])
        lb = -np.ones(n)
    solver = QpSolver(QpSettings(use_fallback=False))
    res = solver.solve(W, g, A, b, P, f, lb, ub)
    assert res.status == QpStatus.Infeasible, (res.status, res.message)
    # the warm start survives an infeasible tick: the next feasible problem still solves
    res2 = solver.solve(W, g)
    assert res2.status == QpStatus.Optimal


# ---- Hessian structure -------------------------------------------------------------------------------
def test_structured_and_dense_hessian_give_the_same_answer():
    seq = controller_like_sequence(3, seed=4)
    q = seq[0]
    res_s = QpSolver().solve(*q.as_tuple())
    Wd = q.W.to_dense()
    res_d = QpSolver().solve(Wd, q.g, q.A, q.b, q.P, q.f, q.lb, q.ub)
    assert res_s.status == QpStatus.Optimal and res_d.status == QpStatus.Optimal
    assert relative_gap(res_s.z, res_d.z) < 1e-8
    # the dense W is detected as block diagonal: a dense 34 x 34 block and one diagonal block (beta, eta)
    H = BlockDiagonalHessian.from_dense(Wd)
    K = BlockDiagonalHessian.BlockKind
    assert [H.kind(i) for i in range(H.num_blocks)] == [K.Dense, K.Diagonal]
    assert [H.block_size(i) for i in range(H.num_blocks)] == [34, 56]


def test_one_dense_block_w_gives_the_structured_answer_along_a_warm_started_sequence():
    """W given as one plain dense block (as a user passes their own QP): the solver splits it into its
    uncoupled parts and updates the dense part's factor when bounds fix or free its variables; along a
    warm-started sequence with contact switches every answer matches the structured W's."""
    seq = controller_like_sequence(60, seed=11, switch_every=20)
    structured, dense = QpSolver(), QpSolver()
    for q in seq:
        W = q.W.to_dense()
        H = BlockDiagonalHessian()
        H.add_dense_block(q.n)
        H.set_dense(0, W)
        rs = structured.solve(*q.as_tuple())
        zs = rs.z.copy()
        rd = dense.solve(H, q.g, q.A, q.b, q.P, q.f, q.lb, q.ub)
        assert rs.status == QpStatus.Optimal and rd.status == QpStatus.Optimal
        assert relative_gap(rd.z, zs) < 1e-8


def test_dense_block_factor_updates_match_quadprog_when_many_bounds_change():
    """A dense W made of two coupled blocks and uncoupled variables in between, given as one dense block;
    box bounds tight enough that the active-set iterations fix and free many of its variables."""
    rng = np.random.default_rng(8)
    n = 30
    W = np.zeros((n, n))
    for lo, hi in ((0, 12), (18, 30)):
        M = rng.standard_normal((hi - lo, hi - lo))
        W[lo:hi, lo:hi] = M @ M.T + 0.5 * np.eye(hi - lo)
    W[12:18, 12:18] = np.diag(rng.uniform(0.5, 2.0, 6))
    H = BlockDiagonalHessian()
    H.add_dense_block(n)
    H.set_dense(0, W)
    solver = QpSolver()
    coupled = np.r_[0:12, 18:30]
    at_bound_in_coupled_blocks = 0
    for k in range(20):
        g = rng.standard_normal(n) * 5.0
        P = rng.standard_normal((10, n))
        f = np.abs(rng.standard_normal(10))
        lb, ub = -0.3 * np.ones(n), 0.3 * np.ones(n)
        res = solver.solve(H, g, None, None, P, f, lb, ub)
        assert res.status == QpStatus.Optimal
        # updated, not refactored: a wrong update shows as refactorizations (the KKT check catches it)
        assert res.factorizations <= 2, (k, res.factorizations)
        z_ref = solve_quadprog(W, g, None, None, P, f, lb, ub)
        assert relative_gap(res.z, z_ref) < 1e-7, k
        at_bound_in_coupled_blocks += np.isin(np.r_[res.active_set.lower, res.active_set.upper], coupled).sum()
    assert at_bound_in_coupled_blocks > 20  # the factor updates of the dense parts did run


def test_block_structure_detection_of_dense_matrices():
    K = BlockDiagonalHessian.BlockKind
    rng = np.random.default_rng(0)
    M1 = rng.standard_normal((3, 3))
    M2 = rng.standard_normal((2, 2))
    W = np.zeros((9, 9))
    W[:3, :3] = M1 @ M1.T + np.eye(3)
    W[3, 3] = 2.0
    W[4:6, 4:6] = M2 @ M2.T + np.eye(2)
    W[6:, 6:] = np.diag([1.0, 2.0, 3.0])
    H = BlockDiagonalHessian.from_dense(W)
    assert [(H.kind(i), H.block_size(i)) for i in range(H.num_blocks)] == [(K.Dense, 3), (K.Diagonal, 1), (K.Dense, 2), (K.Diagonal, 3)]
    np.testing.assert_array_equal(H.to_dense(), W)
    W[8, 0] = W[0, 8] = 0.1  # couples everything: one dense block
    H = BlockDiagonalHessian.from_dense(W)
    assert H.num_blocks == 1 and H.kind(0) == K.Dense


def test_low_rank_block_with_singular_q_matches_dense():
    rng = np.random.default_rng(7)
    n1, n2 = 12, 5
    H = BlockDiagonalHessian()
    H.add_low_rank_plus_diagonal_block(n1, 3)
    H.add_dense_block(n2)
    U = rng.standard_normal((3, n1))
    Qh = rng.standard_normal((3, 2))
    Q = Qh @ Qh.T  # rank 2, PSD
    H.set_low_rank(0, 0.1 + rng.random(n1), U, Q)
    M = rng.standard_normal((n2, n2))
    H.set_dense(1, M @ M.T + np.eye(n2))
    n = n1 + n2
    g = rng.standard_normal(n)
    P = rng.standard_normal((10, n))
    f = rng.random(10) * 0.1
    lb = np.full(n, -0.3)
    qp_s = (H, g, None, None, P, f, lb, None)
    qp_d = (H.to_dense(), g, None, None, P, f, lb, None)
    res = QpSolver().solve(*qp_s)
    assert_optimal_with_small_kkt(qp_d, res)
    assert relative_gap(res.z, solve_quadprog(*qp_d)) < 1e-8


def test_indefinite_q_is_rejected():
    H = BlockDiagonalHessian()
    H.add_low_rank_plus_diagonal_block(3, 2)
    H.set_low_rank(0, np.ones(3), np.eye(2, 3), np.array([[1.0, 0.0], [0.0, -1.0]]))
    with pytest.raises(ValueError, match="W block 0.*not positive semidefinite"):
        QpSolver().solve(H, np.zeros(3))


# ---- controller-shaped problems ----------------------------------------------------------------------
def test_controller_shaped_qp_with_1e8_beta_weight_matches_quadprog():
    seq = controller_like_sequence(2, seed=1, eps_beta=1e-8)
    q = seq[0]
    res = QpSolver().solve(*q.as_tuple())
    qp_d = (q.W.to_dense(), q.g, q.A, q.b, q.P, q.f, q.lb, q.ub)
    assert_optimal_with_small_kkt(qp_d, res)
    assert len(res.active_set.ineq) > 0 and len(res.active_set.lower) > 0  # torque limits and beta >= 0 active
    z_ref = solve_quadprog(*qp_d)
    # quadprog's own accuracy on W^-1 ~ 1e8 is limited; compare the objective and the accelerations
    obj = lambda z: 0.5 * z @ qp_d[0] @ z + q.g @ z  # noqa: E731
    assert obj(res.z) <= obj(z_ref) + 1e-9 * (1 + abs(obj(z_ref)))
    assert np.abs(res.z[:34] - z_ref[:34]).max() < 1e-6


def test_warm_start_path_is_taken_on_most_steps_of_a_slowly_varying_sequence():
    seq = controller_like_sequence(400, seed=2, switch_every=100)
    solver = QpSolver()
    paths, worst = [], 0.0
    for t, q in enumerate(seq):
        res = solver.solve(*q.as_tuple())
        assert res.status == QpStatus.Optimal, (t, res.message)
        assert res.primal_residual <= TOL and res.dual_residual <= TOL
        paths.append(res.path)
        if res.path == QpPath.WarmStart:
            assert res.iterations == 0 and res.factorizations == 1
        if t % 50 == 7:  # spot checks against an independent solver
            qp_d = (q.W.to_dense(), q.g, q.A, q.b, q.P, q.f, q.lb, q.ub)
            rp, rd, rc = kkt_residuals(*qp_d, res)
            worst = max(worst, rp, rd, rc)
            assert np.abs(res.z[:34] - solve_quadprog(*qp_d)[:34]).max() < 1e-6
    assert worst <= TOL
    frac = np.mean([p == QpPath.WarmStart for p in paths])
    assert frac >= 0.85, frac
    # every contact switch (size change) is absorbed by active-set iterations, never the fallback
    assert QpPath.Fallback not in paths


def test_bulk_correction_at_contact_switches_reaches_the_same_optimum_in_fewer_iterations():
    """At a contact switch (the size changes, the bound guess is void) the starting set is corrected in
    bulk before the active-set iterations: same optimal points as without it, fewer iterations over
    the switches of several sequences (not at every switch: the bulk step can overshoot)."""
    it_bulk = it_plain = 0
    for seed in range(6):
        seq = controller_like_sequence(200, seed=seed, switch_every=40)
        with_bulk, without = QpSolver(), QpSolver(QpSettings(bulk_changes=0))
        for t, q in enumerate(seq):
            ra = with_bulk.solve(*q.as_tuple())
            za, ia = np.array(ra.z), ra.iterations
            assert ra.status == QpStatus.Optimal and ra.primal_residual <= TOL and ra.dual_residual <= TOL, t
            rb = without.solve(*q.as_tuple())
            assert rb.status == QpStatus.Optimal, t
            assert np.abs(za[:34] - np.array(rb.z)[:34]).max() < 1e-6, t
            if t > 0 and q.n != seq[t - 1].n:
                it_bulk += ia
                it_plain += rb.iterations
    assert it_bulk < it_plain, (it_bulk, it_plain)
    assert QpSettings().bulk_changes == 4
    with pytest.raises(ValueError, match="bulk_changes"):
        QpSolver(QpSettings(bulk_changes=-1)).solve(*seq[0].as_tuple())


def test_feasible_warm_start_with_two_negative_multipliers_and_a_blocking_row():
    """min 1/2 |z - c|^2, z <= 1, z_0 + z_1 >= 1.2. At c = (2, 2) both upper rows are active; at
    c = (0.5, 0.3) the guessed point (1, 1) is feasible with multipliers -0.5 and -0.7 (the primal
    phase's case): both rows leave, the sum row blocks the way and enters; the optimum is (0.7, 0.5)
    with the sum row's multiplier 0.2, after three working-set changes."""
    W, A = np.eye(2), np.zeros((0, 2))
    P, f = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]]), np.array([1.0, 1.0, -1.2])
    for settings in (QpSettings(primal_iterations=50), QpSettings()):
        solver = QpSolver(settings)
        r = solver.solve(W, -np.array([2.0, 2.0]), A, np.zeros(0), P, f)
        assert r.status == QpStatus.Optimal and sorted(r.active_set.ineq) == [0, 1]
        r = solver.solve(W, -np.array([0.5, 0.3]), A, np.zeros(0), P, f)
        assert r.status == QpStatus.Optimal and list(r.active_set.ineq) == [2]
        assert r.iterations == 3
        np.testing.assert_allclose(r.z, [0.7, 0.5], atol=1e-14)
        np.testing.assert_allclose(r.y_ineq, [0.0, 0.0, 0.2], atol=1e-14)


def test_metric_pricing_and_primal_phase_reach_the_same_optimum_in_fewer_iterations():
    """On fast-varying controller-shaped sequences (the friction weights are soft: Hessian 1e-8), the
    Hessian-metric pricing (default) and the optional primal phase return the points of the plain dual
    method (Euclidean pricing) with fewer iterations in total, and the primal phase fewer still
    (over four sequences: not on every one)."""
    configs = {"plain": QpSettings(metric_pricing=False), "default": QpSettings(),
               "primal": QpSettings(primal_iterations=50)}
    total = dict.fromkeys(configs, 0)
    for seed in range(4):
        seq = controller_like_sequence(300, seed=seed, switch_every=100, variation=10.0)
        solvers = {k: QpSolver(v) for k, v in configs.items()}
        for t, q in enumerate(seq):
            ref = None
            for k, solver in solvers.items():
                r = solver.solve(*q.as_tuple())
                assert r.status == QpStatus.Optimal and r.primal_residual <= TOL and r.dual_residual <= TOL, (k, t)
                z = np.array(r.z)
                if ref is None:
                    ref = z
                assert np.abs(z[:34] - ref[:34]).max() < 1e-6, (k, t)
                if t % 60 == 11:
                    qp_d = (q.W.to_dense(), q.g, q.A, q.b, q.P, q.f, q.lb, q.ub)
                    assert max(kkt_residuals(*qp_d, r)) <= TOL
                total[k] += r.iterations
    assert total["primal"] < total["default"] < total["plain"], total
    assert QpSettings().primal_iterations == 0 and QpSettings().metric_pricing
    with pytest.raises(ValueError, match="primal_iterations"):
        QpSolver(QpSettings(primal_iterations=-1)).solve(*seq[0].as_tuple())


def test_reset_forgets_the_warm_start():
    seq = controller_like_sequence(3, seed=3)
    solver = QpSolver()
    solver.solve(*seq[0].as_tuple())
    assert solver.solve(*seq[1].as_tuple()).path == QpPath.WarmStart
    solver.reset()
    res = solver.solve(*seq[2].as_tuple())
    assert res.path == QpPath.ActiveSet and res.iterations > 0


def test_warm_start_off_setting_starts_cold_every_time():
    seq = controller_like_sequence(3, seed=3)
    solver = QpSolver(QpSettings(warm_start=False))
    for q in seq:
        res = solver.solve(*q.as_tuple())
        assert res.status == QpStatus.Optimal and res.path == QpPath.ActiveSet


# ---- several constraints active together; the paper's loop -------------------------------------------
def _corner_qp():
    """Unconstrained minimum far outside a polytope corner: several rows become active together."""
    n = 6
    W = np.eye(n) + 0.3 * np.ones((n, n))
    g = -10 * np.arange(1, n + 1, dtype=float)
    P = np.vstack([np.eye(n), np.ones((1, n)), np.eye(n)[:3] + np.eye(n)[3:]])
    f = np.concatenate([np.ones(n), [3.0], [1.5, 1.5, 1.5]])
    return W, g, None, None, P, f, None, None


def test_default_method_solves_a_qp_where_several_inequalities_become_active_together():
    qp = _corner_qp()
    res = QpSolver().solve(*qp)
    assert_optimal_with_small_kkt(qp, res)
    assert len(res.active_set.ineq) >= 3
    assert relative_gap(res.z, solve_quadprog(*qp)) < 1e-9


def test_paper_loop_option_exists_and_fails_where_the_default_succeeds():
    """The paper's loop (add all violated rows, drop all negative multipliers) stalls on the corner QP:
    ten violated rows on six variables, most of them dependent. Its answer is KKT-checked and not
    reported optimal; the default method solves the same QP."""
    qp = _corner_qp()
    res = QpSolver(QpSettings(method=QpMethod.PaperLoop, use_fallback=False, max_iterations=50)).solve(*qp)
    assert res.status != QpStatus.Optimal
    assert max(kkt_residuals(*qp, res)[:2]) > TOL
    res = QpSolver(QpSettings(method=QpMethod.PaperLoop)).solve(*qp)  # with the fallback: still solved
    assert_optimal_with_small_kkt(qp, res)
    assert res.path == QpPath.Fallback
    assert QpSettings().method == QpMethod.ActiveSet


def test_iteration_limit_hands_over_to_proxqp_fallback():
    rng = np.random.default_rng(11)
    qp = random_qp(30, 5, 60, rng)
    res = QpSolver(QpSettings(max_iterations=2)).solve(*qp)
    assert res.path == QpPath.Fallback
    assert_optimal_with_small_kkt(qp, res)
    assert relative_gap(res.z, solve_quadprog(*qp)) < 1e-7
    res = QpSolver(QpSettings(max_iterations=2, use_fallback=False)).solve(*qp)
    assert res.status == QpStatus.IterationLimit and res.path == QpPath.ActiveSet


def flickering_contact_sequence(seed, blocks=((2, 1), (1, 1), (1, 1), (1, 1), (1, 3), (3, 1), (1, 1))):
    """Controller-shaped QPs whose contact set flickers: runs of ticks from a double-support phase and
    from the single-support phase after it (two QP sizes), interleaved as (double, single) run lengths,
    each phase's ticks in their own order (each phase varies slowly)."""
    seq = controller_like_sequence(200, seed=seed, switch_every=100)
    double, single = iter(seq.qps[40:100]), iter(seq.qps[100:160])
    out = [next(double) for _ in range(5)]
    for a, b in blocks * 3:
        out += [next(double) for _ in range(a)] + [next(single) for _ in range(b)]
    return out


def test_warm_start_recall_restarts_a_flickering_contact_set_from_its_own_last_active_set():
    """Two QP sizes alternating (a contact on, off, on): with the recall (default) each return to a size
    starts from that size's last active set; the same optimum as without it, in fewer iterations."""
    it_recall = it_plain = returns = 0
    for seed in range(4):
        qps = flickering_contact_sequence(seed)
        recall, plain = QpSolver(), QpSolver(QpSettings(warm_start_recall=0))
        for t, q in enumerate(qps):
            ra = recall.solve(*q.as_tuple())
            za, ia = np.array(ra.z), ra.iterations
            assert ra.status == QpStatus.Optimal and ra.primal_residual <= TOL and ra.dual_residual <= TOL, t
            rb = plain.solve(*q.as_tuple())
            assert rb.status == QpStatus.Optimal, t
            assert relative_gap(za, np.array(rb.z)) < 1e-6, t
            if t > 0 and q.n != qps[t - 1].n:
                returns += 1
                it_recall += ia
                it_plain += rb.iterations
    assert returns >= 40
    assert it_recall < 0.5 * it_plain, (it_recall, it_plain)
    # swapping the remembered and the current guess allocates nothing (-1: no counter without glibc)
    assert heap_allocations_in_sequence([q.as_tuple() for q in qps]) in (0, -1)
    assert QpSettings().warm_start_recall == 8
    with pytest.raises(ValueError, match="warm_start_recall"):
        QpSolver(QpSettings(warm_start_recall=-1)).solve(*qps[0].as_tuple())


def test_warm_start_recall_forgets_a_size_not_seen_within_its_window():
    """A size that returns after more solves than warm_start_recall starts from the previous solve's set,
    as without the recall: the same iterations, tick by tick, as a solver with the recall off."""
    qps = flickering_contact_sequence(1, blocks=((1, 3), (3, 1)))
    short, plain = QpSolver(QpSettings(warm_start_recall=2)), QpSolver(QpSettings(warm_start_recall=0))
    same = differ = 0
    for t, q in enumerate(qps):
        ra, rb = short.solve(*q.as_tuple()), plain.solve(*q.as_tuple())
        assert ra.status == QpStatus.Optimal and rb.status == QpStatus.Optimal, t
        if t > 0 and q.n != qps[t - 1].n:
            # the size last seen 3 + 1 solves ago (past the window of 2) or 1 + 1 ago (within it)
            gap = 1
            while t - 1 - gap >= 0 and qps[t - 1 - gap].n != q.n:
                gap += 1
            if gap > 2:
                assert ra.iterations == rb.iterations, t
                same += 1
            elif rb.iterations > 0:
                differ += ra.iterations < rb.iterations
    assert same >= 5 and differ >= 3, (same, differ)
