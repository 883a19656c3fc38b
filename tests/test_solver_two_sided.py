"""Two-sided inequality rows lo <= C z <= hi (QpSolver.solve_two_sided): the same QP as the one-sided rows
P = [C 0; -C 0], f = (hi, -lo), each row stored once; checked against that form and against the KKT conditions
written with one signed multiplier per row."""

import numpy as np
import pytest

from locoqp.solver import QpInputError, QpSolver, QpStatus


def random_two_sided_qp(seed, n=14, n_eq=3, n_rows=10, n_c=9):
    """A strictly convex QP whose rows use the first n_c variables only, some sides absent, some rows equal-sided."""
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    W = M @ M.T + 0.5 * np.eye(n)
    g = 3.0 * rng.standard_normal(n)
    A = rng.standard_normal((n_eq, n))
    z0 = rng.standard_normal(n)  # a feasible point
    b = A @ z0
    C = rng.standard_normal((n_rows, n_c))
    c0 = C @ z0[:n_c]
    lo = c0 - rng.uniform(0.0, 0.5, n_rows)
    hi = c0 + rng.uniform(0.0, 0.5, n_rows)
    lo[rng.random(n_rows) < 0.2] = -np.inf
    hi[rng.random(n_rows) < 0.2] = np.inf
    lo[0] = hi[0] = c0[0]  # an equality written as a two-sided row
    lb, ub = z0 - 2.0, z0 + 2.0
    return W, g, A, b, C, lo, hi, lb, ub


def one_sided(C, lo, hi, n):
    P = np.zeros((2 * C.shape[0], n))
    P[: C.shape[0], : C.shape[1]] = C
    P[C.shape[0] :, : C.shape[1]] = -C
    return P, np.concatenate([hi, -lo])


@pytest.mark.parametrize("seed", range(12))
def test_two_sided_rows_give_the_one_sided_answer_and_signed_multipliers(seed):
    W, g, A, b, C, lo, hi, lb, ub = random_two_sided_qp(seed)
    n = len(g)
    P, f = one_sided(C, lo, hi, n)
    r1 = QpSolver().solve(W, g, A, b, P, f, lb, ub)
    r2 = QpSolver().solve_two_sided(W, g, A, b, C=C, lo=lo, hi=hi, lb=lb, ub=ub)
    assert r1.status == QpStatus.Optimal and r2.status == QpStatus.Optimal
    z, y = np.asarray(r2.z), np.asarray(r2.y_ineq)
    np.testing.assert_allclose(z, r1.z, rtol=0, atol=1e-9)
    m = C.shape[0]
    assert y.shape == (m,)
    y1 = np.asarray(r1.y_ineq)
    np.testing.assert_allclose(y, y1[:m] - y1[m:], rtol=0, atol=1e-8 * (1 + np.abs(y1).max()))
    # KKT of the two-sided form, with C padded by zero columns: stationarity, feasibility, signs
    Cz = C @ z[: C.shape[1]]
    stat = W @ z + g + A.T @ np.asarray(r2.y_eq) + P[:m].T @ y + np.asarray(r2.y_bound)
    assert np.abs(stat).max() <= 1e-8 * (1 + np.abs(g).max())
    assert np.all(Cz >= lo - 1e-9) and np.all(Cz <= hi + 1e-9)
    assert np.all(np.abs(Cz[y > 0] - hi[y > 0]) <= 1e-9) and np.all(np.abs(Cz[y < 0] - lo[y < 0]) <= 1e-9)
    assert set(np.asarray(r2.active_set.ineq)) == set(np.flatnonzero(y != 0)) | set(np.asarray(r2.active_set.ineq))
    assert np.all(np.isin(np.flatnonzero(y != 0), np.asarray(r2.active_set.ineq)))


def test_two_sided_warm_start_follows_a_moving_limit():
    """Tick after tick the active side flips (the upper limit, then the lower one): every answer matches the
    one-sided form's, solved by its own warm-started solver."""
    W, g, A, b, C, lo, hi, lb, ub = random_two_sided_qp(3)
    n = len(g)
    s1, s2 = QpSolver(), QpSolver()
    sides = set()
    for k in range(30):
        gk = g + 4.0 * np.sin(0.3 * k) * np.ones(n)
        P, f = one_sided(C, lo, hi, n)
        r1 = s1.solve(W, gk, A, b, P, f, lb, ub)
        r2 = s2.solve_two_sided(W, gk, A, b, C=C, lo=lo, hi=hi, lb=lb, ub=ub)
        assert r1.status == r2.status == QpStatus.Optimal
        np.testing.assert_allclose(r2.z, r1.z, rtol=0, atol=1e-9)
        sides |= set(np.sign(np.asarray(r2.y_ineq)[np.asarray(r2.y_ineq) != 0]).tolist())
    assert sides == {-1.0, 1.0}  # both sides were active at some tick


def test_two_sided_rows_with_lo_above_hi_are_infeasible():
    W, g, A, b, C, lo, hi, lb, ub = random_two_sided_qp(1)
    lo2, hi2 = lo.copy(), hi.copy()
    lo2[1], hi2[1] = 1.0, 0.5
    r = QpSolver().solve_two_sided(W, g, A, b, C=C, lo=lo2, hi=hi2, lb=lb, ub=ub)
    assert r.status == QpStatus.Infeasible and "lo > hi" in r.message


@pytest.mark.parametrize(
    "change, name",
    [
        (lambda a: a.update(C=np.zeros((3, 20))), "C has 20 columns"),
        (lambda a: a.update(lo=np.zeros(2)), "lo has 2 entries"),
        (lambda a: a.update(hi=np.zeros(4)), "hi has 4 entries"),
        (lambda a: a["lo"].__setitem__(1, np.nan), "lo[1] is NaN"),
        (lambda a: a["lo"].__setitem__(2, np.inf), "lo[2] is +inf"),
        (lambda a: a["hi"].__setitem__(0, -np.inf), "hi[0] is -inf"),
        (lambda a: a["C"].__setitem__((1, 1), np.inf), "C[1, 1] is not finite"),
    ],
)
def test_two_sided_bad_input_names_the_argument_and_keeps_the_warm_start(change, name):
    rng = np.random.default_rng(0)
    n = 5
    W, g = np.eye(n), rng.standard_normal(n)
    good = dict(C=rng.standard_normal((3, 4)), lo=-np.ones(3), hi=np.ones(3))
    s = QpSolver()
    r0 = s.solve_two_sided(W, g, **good)
    z0, active0 = np.asarray(r0.z).copy(), np.asarray(r0.active_set.ineq).copy()
    bad = {k: v.copy() for k, v in good.items()}
    change(bad)
    with pytest.raises(QpInputError, match=name.replace("[", r"\[").replace("]", r"\]").replace("+", r"\+")):
        s.solve_two_sided(W, g, **bad)
    r = s.solve_two_sided(W, g, **good)  # the warm start survived the rejected call
    assert r.path.name == "WarmStart" and np.array_equal(r.active_set.ineq, active0)
    np.testing.assert_allclose(r.z, z0, rtol=0, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_two_sided_rows_through_the_forced_fallback_give_the_one_sided_answer(seed):
    """The fallback (ProxQP, then its polish) gets the mirrored rows [C 0; -C 0] too: forced on every solve, it makes
    the one-sided form's iterations and gives its answer."""
    from locoqp.solver import QpSettings

    W, g, A, b, C, lo, hi, lb, ub = random_two_sided_qp(seed)
    P, f = one_sided(C, lo, hi, len(g))
    forced = QpSettings(force_fallback=True)
    r1 = QpSolver(forced).solve(W, g, A, b, P, f, lb, ub)
    r2 = QpSolver(forced).solve_two_sided(W, g, A, b, C=C, lo=lo, hi=hi, lb=lb, ub=ub)
    assert r1.status == r2.status == QpStatus.Optimal and r2.path.name == "Fallback"
    assert r2.iterations == r1.iterations  # the same ProxQP runs (and polish) on the same rows
    np.testing.assert_allclose(r2.z, r1.z, rtol=0, atol=1e-9)
    y1 = np.asarray(r1.y_ineq)
    np.testing.assert_allclose(r2.y_ineq, y1[: len(lo)] - y1[len(lo) :], rtol=0, atol=1e-8 * (1 + np.abs(y1).max()))
