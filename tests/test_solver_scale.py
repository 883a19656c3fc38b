"""The solver is right at any scale and bounded in time (issue 13), judged by an independent scale-free
KKT check (tests/solver_checks.py: row-normalised residuals, multipliers fitted by NNLS, feasibility by
an LP) and by DAQP / quadprog as oracles."""

from __future__ import annotations

import numpy as np
import pytest

from pathlib import Path

from locoqp import BlockDiagonalHessian, QpPath, QpSettings, QpSolver, QpStatus
from locoqp.bench import kkt as harness_kkt
from locoqp.solver.qp_sequence import QpSequence
from locoqp.solver.synthetic import random_qp
from solver_checks import judge, lp_feasible, random_set_counts
from test_solver_oracles import solve_daqp, solve_quadprog

NO_TIME_LIMIT = QpSettings(time_limit_s=float("inf"))


def assert_right(qp, res):
    """Optimal, the independent judge agrees, and no oracle (DAQP, quadprog) whose point the judge
    accepts finds a lower objective."""
    assert res.status == QpStatus.Optimal, res.message
    v = judge(*qp, res.z)
    assert v.ok(1e-8), v
    zd, flag = solve_daqp(*qp)
    points = [zd] if flag == 1 else []
    try:
        points.append(solve_quadprog(*qp))
    except ValueError:  # quadprog: "constraints are inconsistent" (its own tolerance)
        pass
    for z in points:
        w = judge(*qp, z)
        if w.ok(1e-8):
            assert v.objective <= w.objective + 1e-9 * (1 + abs(w.objective))


def _scaled_rows(M, r, rng, scale):
    """M and r with a random half of the rows multiplied by `scale`."""
    s = np.where(rng.random(len(r)) < 0.5, scale, 1.0)
    return M * s[:, None], r * s


@pytest.mark.parametrize("scale", [1e9, 1e-9])
@pytest.mark.parametrize("rows", ["equalities", "inequalities"])
def test_rows_scaled_by_1e9_give_the_unscaled_answer(rows, scale):
    """Issue 13: A, b (or P, f) scaled by 1e9 returned Optimal with the unscaled rows violated."""
    rng = np.random.default_rng(1 if rows == "equalities" else 2)
    for _ in range(5):
        W, g, A, b, P, f, lb, ub = random_qp(12, 4, 20, rng)
        if rows == "equalities":
            A, b = _scaled_rows(A, b, rng, scale)
        else:
            P, f = _scaled_rows(P, f, rng, scale)
        qp = (W, g, A, b, P, f, lb, ub)
        assert_right(qp, QpSolver().solve(*qp))


def test_an_absent_row_with_large_entries_loosens_no_other_row():
    """Issue 13: W = I, g = -(10, 1), P = [[1, 0], [0, 1e15]], f = [1, inf] returned z0 = 10."""
    qp = (np.eye(2), np.array([-10.0, -1.0]), None, None, np.array([[1.0, 0.0], [0.0, 1e15]]),
          np.array([1.0, np.inf]), None, None)
    res = QpSolver().solve(*qp)
    assert res.status == QpStatus.Optimal
    np.testing.assert_allclose(res.z, [1.0, 1.0], atol=1e-12)


def _soft_variable_qp(g_s):
    """v (W 1, g -1: the QP's scale is 1); x (W 1e-6) and a soft s >= 0 (W 2e-8) with x + s = 1. With s at
    its bound the row's multiplier is -1e-10: negligible for the QP, not for x and s, whose terms are
    ~1e-6 and ~1e-8 (the feature of the recorded Talos tick below: variable 51, W_jj = 2e-8, at lb = 0)."""
    inf = np.inf
    return (np.diag([1.0, 1e-6, 2e-8]), np.array([-1.0, -1e-6 + 1e-10, g_s]), np.array([[0.0, 1.0, 1.0]]),
            np.array([1.0]), None, None, np.array([-inf, -inf, 0.0]), np.full(3, inf))


def _harness_rule(qp, z):
    """(primal, dual) of the benchmark's per-row, per-variable KKT rule (locoqp.bench.kkt)."""
    W, g, A, b, P, f, lb, ub = qp
    n = len(g)
    P = np.zeros((0, n)) if P is None else P
    f = np.zeros(0) if f is None else f
    return harness_kkt.kkt_residuals(harness_kkt.Qp(np.asarray(W), g, A, b, P, f, lb, ub), z)


def test_a_soft_variable_warm_started_at_its_bound_is_judged_by_its_own_scale():
    """The previous tick left s at its bound (g_s = 1e-6); now its multiplier has the wrong sign, by 1e-10.
    Judged against the QP's scale the bound looked optimal (Optimal, while the benchmark's per-variable
    dual rule fails by 1e-4); judged per variable it leaves the working set, as from a cold start."""
    solver = QpSolver()
    first = solver.solve(*_soft_variable_qp(1e-6))
    assert first.status == QpStatus.Optimal and list(first.active_set.lower) == [2]
    qp = _soft_variable_qp(0.0)
    res = solver.solve(*qp)
    assert res.status == QpStatus.Optimal, res.message
    assert max(_harness_rule(qp, res.z)) <= 1e-9
    cold = QpSolver().solve(*qp)
    np.testing.assert_allclose(res.z, cold.z, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(res.z, solve_quadprog(*qp), rtol=1e-6, atol=1e-12)
    assert res.z[2] == pytest.approx(1e-10 / (1e-6 + 2e-8), rel=1e-6)


def test_recorded_talos_tick_976_passes_the_per_variable_dual_rule():
    """Ticks 975 and 976 of the benchmark's 3000 recorded Talos QPs (tests/data; the harness reported tick
    976 Optimal while it missed the per-variable dual rule by 1.7e-5): warm-started from 975, tick 976 is
    Optimal and passes the benchmark's rule."""
    seq = QpSequence.load(Path(__file__).parent / "data" / "solver_ticks_975_976.npz")
    solver = QpSolver()
    assert solver.solve(*seq[0].as_tuple()).status == QpStatus.Optimal
    res = solver.solve(*seq[1].as_tuple())
    assert res.status == QpStatus.Optimal, res.message
    primal, dual = harness_kkt.kkt_residuals(harness_kkt.Qp.from_recorded(seq[1]), res.z)
    assert primal <= 1e-9 and dual <= 1e-9, (primal, dual)


@pytest.mark.parametrize("seed", range(5))
def test_g_scaled_by_1e14_is_never_a_false_infeasible_nor_a_wrong_optimal(seed):
    """Issue 13: g scaled by 1e14 gave a false Infeasible. Multipliers ~1e14 against z ~ 1: some of
    these still end at the iteration cap (the Goldfarb-Idnani steps cycle in rounding; open), but the
    answer is never a wrong Optimal and never Infeasible."""
    rng = np.random.default_rng([3, seed])
    W, g, A, b, P, f, lb, ub = random_qp(10, 2, 15, rng)
    qp = (W, g * 1e14, A, b, P, f, lb, ub)
    assert lp_feasible(*qp)
    res = QpSolver().solve(*qp)
    assert res.status != QpStatus.Infeasible
    if res.status == QpStatus.Optimal:
        assert_right(qp, res)
    else:
        assert res.status in (QpStatus.IterationLimit, QpStatus.NumericalFailure) and res.path == QpPath.Fallback


@pytest.mark.parametrize("e", [3e-6, 1e-6, 1e-7])
def test_nearly_parallel_rows_are_not_declared_infeasible(e):
    """Issue 13: the rows -z0 <= 0 and z0 + e z1 <= -e (feasible: z0 = 0, z1 <= -1) were Infeasible."""
    qp = (np.eye(2), np.zeros(2), None, None, np.array([[-1.0, 0.0], [1.0, e]]), np.array([0.0, -e]), None, None)
    assert lp_feasible(*qp)
    res = QpSolver().solve(*qp)
    assert res.status == QpStatus.Optimal, res.message
    assert judge(*qp, res.z).ok(1e-6)
    # (the multipliers are ~1/e: the point is as accurate as the problem allows)
    np.testing.assert_allclose(res.z, solve_quadprog(*qp), atol=1e-3)


def test_infeasible_problems_come_with_a_checked_certificate():
    """A truly infeasible problem is Infeasible (the Farkas ray holds), at any row scale."""
    for s in (1.0, 1e9, 1e-9):
        P = np.array([[1.0, 1.0], [-1.0, -1.0]]) * np.array([[s], [1.0]])
        qp = (np.eye(2), np.zeros(2), None, None, P, np.array([-1.0 * s, -1.0]), None, None)
        assert not lp_feasible(*qp)
        assert QpSolver().solve(*qp).status == QpStatus.Infeasible


def test_a_zero_by_zero_hessian_is_a_clear_error():
    """Issue 13: a 0 x 0 W crashed the process (maxCoeff of an empty matrix)."""
    with pytest.raises(ValueError, match="W has no variables"):
        QpSolver().solve(np.zeros((0, 0)), np.zeros(0))
    assert BlockDiagonalHessian.from_dense(np.zeros((0, 0))).size == 0


def test_overflowing_products_end_at_once_with_a_clear_result():
    """Issue 13: W = 1e308 I, g = 1e308 took 96 s and 15 M iterations, then returned NaN."""
    n = 4
    qp = (np.eye(n) * 1e308, np.full(n, 1e308), np.ones((1, n)), np.array([1e308]), np.eye(n), np.full(n, 1e308),
          None, None)
    res = QpSolver(QpSettings(time_limit_s=float("inf"))).solve(*qp)
    assert res.iterations <= 1000
    if res.status == QpStatus.Optimal:
        assert judge(*qp, res.z).ok(1e-8)
    else:
        assert res.status == QpStatus.NumericalFailure and "overflow" in res.message


def test_hessian_definiteness_is_judged_relative_to_its_size():
    """Issue 13: diag(1, 1e-300) was accepted and z = -1e300 returned as Optimal."""
    with pytest.raises(ValueError, match=r"W .*not positive definite relative to its size"):
        QpSolver().solve(np.diag([1.0, 1e-300]), np.ones(2))
    with pytest.raises(ValueError, match=r"W .*not positive definite relative to its size"):
        QpSolver().solve(np.array([[1.0, 1.0, 0], [1.0, 1.0 + 1e-17, 0], [0, 0, 1]]) * 1e5, np.ones(3))
    # a well-conditioned tiny W is fine: the test is relative, not absolute
    res = QpSolver().solve(np.diag([1e-200, 2e-200]), np.array([1e-200, 1e-200]))
    assert res.status == QpStatus.Optimal
    np.testing.assert_allclose(res.z, [-1.0, -0.5], rtol=1e-12)


def test_time_budget_ends_the_solve_and_reports_the_point_reached():
    rng = np.random.default_rng(4)
    qp = random_qp(60, 10, 120, rng)
    res = QpSolver(QpSettings(time_limit_s=1e-9, warm_start=False)).solve(*qp)
    assert res.status == QpStatus.TimeLimit
    assert res.z.shape == (60,) and np.all(np.isfinite(res.z))
    assert res.primal_residual > 0  # the residuals of the point reached are reported
    full = QpSolver(NO_TIME_LIMIT).solve(*qp)
    assert_right(qp, full)


def test_fallback_ends_within_its_iteration_cap_and_is_checked():
    """With the active-set method cut short, ProxQP runs warm-started, at most fallback_max_iterations."""
    rng = np.random.default_rng(5)
    qp = random_qp(40, 8, 80, rng)
    res = QpSolver(QpSettings(max_iterations=1, warm_start=False, fallback_max_iterations=5)).solve(*qp)
    assert res.path == QpPath.Fallback
    assert res.iterations <= 1 + 5 + 50  # the active-set start, ProxQP, the polish
    if res.status == QpStatus.Optimal:
        assert judge(*qp, res.z).ok(1e-6)


def test_random_feasible_qps_of_varied_scale_and_conditioning():
    """1000 random feasible QPs (fixed seed; W diagonal or dense with condition up to 1e8, rows scaled by
    up to 1e+-6, dependent and duplicate rows, absent rows with large entries): no crash, no wrong
    Optimal, no false Infeasible, and every QP that DAQP or quadprog solves is solved."""
    counts, examples = random_set_counts(1000, seed=13)
    bad = {k: v for k, v in counts.items() if k not in ("ok", "unsolved", "unsolved_by_all")}
    assert not bad, (dict(counts), examples)
    # About 25 of them leave the active-set method (ill-conditioned factor updates) for the fallback; all
    # end Optimal there but up to three that DAQP and quadprog fail too (which ones depends on rounding).
    assert counts["unsolved"] == 0, (dict(counts), examples)
    assert counts["ok"] >= 997


@pytest.mark.parametrize(
    "bad",
    [
        dict(W=np.diag([1.0, 1e-300, 1.0])),
        dict(W=-np.eye(3)),
        dict(g=np.array([0.0, np.nan, 0.0])),
        dict(P=np.ones((2, 4))),
        dict(f=np.array([np.nan, 1.0])),
        dict(lb=np.array([np.inf, 0.0, 0.0])),
        dict(W=np.zeros((0, 0)), g=np.zeros(0)),
    ],
)
def test_bad_input_is_a_typed_error_and_leaves_the_warm_start_intact(bad):
    from locoqp.errors import LocoqpInputError
    from locoqp.solver import QpInputError

    good = dict(W=np.diag([2.0, 1.0, 3.0]), g=np.array([-4.0, 1.0, -1.0]), A=np.ones((1, 3)), b=np.array([1.0]),
                P=np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), f=np.array([0.5, 0.25]), lb=np.full(3, -1.0),
                ub=np.full(3, 1.0))
    reference = QpSolver(NO_TIME_LIMIT)
    reference.solve(**good)
    expected = reference.solve(**good)  # the second solve, from the first one's warm start
    solver = QpSolver(NO_TIME_LIMIT)
    assert solver.solve(**good).status == QpStatus.Optimal
    with pytest.raises(QpInputError) as info:
        solver.solve(**{**good, **bad})
    assert isinstance(info.value, LocoqpInputError)
    assert next(iter(bad)) in str(info.value)  # the message names the argument
    again = solver.solve(**good)
    assert again.path == QpPath.WarmStart == expected.path and again.iterations == 0
    np.testing.assert_array_equal(again.z, expected.z)  # bitwise: the same guess, the same computation


def test_the_independent_judge_rejects_wrong_points():
    """Negative control of the judge: a point moved off the optimum, or the optimum of a problem with
    one row dropped, fails it; the scaled copy of a row changes nothing."""
    rng = np.random.default_rng(6)
    W, g, A, b, P, f, lb, ub = random_qp(10, 2, 20, rng)
    qp = (W, g, A, b, P, f, lb, ub)
    z = QpSolver().solve(*qp).z
    assert judge(*qp, z).ok(1e-8)
    assert not judge(*qp, z + 1e-4 * rng.standard_normal(10)).ok(1e-6)
    res = QpSolver().solve(W, g, A, b, P[1:], f[1:], lb, ub)  # row 0 dropped: active or not
    moved = np.abs(res.z - z).max() > 1e-6
    assert judge(*qp, res.z).ok(1e-6) != moved
    Ps, fs = P.copy(), f.copy()
    Ps[0] *= 1e9
    fs[0] *= 1e9
    assert judge(W, g, A, b, Ps, fs, lb, ub, z).ok(1e-8)


@pytest.mark.parametrize("size", [8, 11, 38])
def test_diagonal_block_definiteness_finds_the_small_entry_at_every_position(size):
    """The smallest diagonal entry (searched four lanes at a time in blocks of 8 or more) is found
    wherever it sits: in each lane, in the last partial group of four, first or last."""
    for pos in range(size):
        d = np.linspace(1.0, 2.0, size)
        d[pos] = 1e-300
        H = BlockDiagonalHessian()
        H.add_diagonal_block(size)
        H.set_diagonal(0, d)
        with pytest.raises(ValueError, match=rf"W block 0 .*entry {pos} is 1e-300"):
            QpSolver().solve(H, np.ones(size))
    d = np.linspace(1.0, 2.0, size)
    H = BlockDiagonalHessian()
    H.add_diagonal_block(size)
    H.set_diagonal(0, d)
    res = QpSolver().solve(H, np.ones(size))
    assert res.status == QpStatus.Optimal
    np.testing.assert_allclose(res.z, -1.0 / d, rtol=1e-12)
