"""The Schur complement's Cholesky factor S = L L' (S = R W_FF^-1 R' of the working rows): its updates
within one solve (a row appended, a row deleted, a variable freed or fixed) against the factor computed
from scratch, and the active-set loop using them instead of refactoring."""

from __future__ import annotations

import numpy as np
import pytest

from locoqp import QpPath, QpSolver, QpStatus
from locoqp._solver_testing import schur_factor_ops
from locoqp.solver.synthetic import controller_like_sequence

TOL = 1e-10


def random_spd(rng, m):
    M = rng.standard_normal((m, m + 3))
    return M @ M.T / m + 0.1 * np.eye(m)


def factor_error(L, S):
    """Largest entry of L - chol(S) (numpy's factor, computed from scratch) relative to chol(S)'s largest."""
    L_ref = np.linalg.cholesky(S)
    return np.abs(L - L_ref).max() / np.abs(L_ref).max()


def random_update_sequence(rng, N=40, m0=12, count=60):
    """S0 and a random sequence of the four updates the active-set loop makes, with the matrix after each
    one: append a row (bordering), delete row k (shift, Givens rotations on the trailing block), update /
    downdate by v v' (a bound frees / fixes a variable). Rows come from an N x N positive definite B."""
    B = random_spd(rng, N)
    work = [int(r) for r in rng.choice(N, size=m0, replace=False)]  # the working rows, in factor order
    out = [r for r in range(N) if r not in work]
    S = B[np.ix_(work, work)].copy()
    S0, ops, expected = S.copy(), [], []
    while len(ops) < count:
        kind = rng.choice(["append", "remove", "update", "downdate"], p=[0.35, 0.35, 0.15, 0.15])
        if kind == "append" and out:
            r = out.pop(int(rng.integers(len(out))))
            # the new row's coupling as S has it: B's, plus the rank-one terms added since (none for a
            # new row: its entries in those terms are 0)
            c, s = B[work, r].copy(), float(B[r, r])
            ops.append(("append", c, s))
            S = np.block([[S, c[:, None]], [c[None, :], np.array([[s]])]])
            work.append(r)
        elif kind == "remove" and len(work) > 2:
            k = int(rng.integers(len(work)))
            ops.append(("remove", k))
            S = np.delete(np.delete(S, k, 0), k, 1)
            out.append(work.pop(k))
        elif kind == "update":
            v = rng.standard_normal(len(work)) * 0.5
            ops.append(("update", v))
            S = S + np.outer(v, v)
        elif kind == "downdate":
            u = rng.standard_normal(len(work))
            v = 0.7 * np.linalg.cholesky(S) @ (u / np.linalg.norm(u))  # S - v v' stays positive definite
            ops.append(("downdate", v))
            S = S - np.outer(v, v)
        else:
            continue
        expected.append(S.copy())
    return S0, ops, expected


@pytest.mark.parametrize("seed", range(8))
def test_updated_factor_equals_the_factor_from_scratch(seed):
    rng = np.random.default_rng(seed)
    S0, ops, expected = random_update_sequence(rng)
    assert {op[0] for op in ops} == {"append", "remove", "update", "downdate"}
    results = schur_factor_ops(S0, ops)
    assert len(results) == len(ops)
    for t, ((L, ok), S_t) in enumerate(zip(results, expected)):
        assert ok, (t, ops[t][0])
        assert L.shape == S_t.shape, (t, ops[t][0])
        assert np.all(np.triu(L, 1) == 0.0) and np.all(np.diag(L) > 0.0)
        err = factor_error(L, S_t)
        assert err <= TOL, (t, ops[t][0], err)


@pytest.mark.parametrize("k", [0, 3, 7])
def test_deleting_each_row_position_matches_the_factor_of_the_smaller_matrix(k):
    """First, middle and last row deleted from one factor (the trailing block's rotations start at k)."""
    rng = np.random.default_rng(10 + k)
    S = random_spd(rng, 8)
    ((L, ok),) = schur_factor_ops(S, [("remove", k)])
    assert ok and factor_error(L, np.delete(np.delete(S, k, 0), k, 1)) <= TOL


def test_a_downdate_that_would_lose_definiteness_is_refused_and_leaves_the_factor():
    rng = np.random.default_rng(3)
    S = random_spd(rng, 10)
    u = rng.standard_normal(10)
    v = 1.01 * np.linalg.cholesky(S) @ (u / np.linalg.norm(u))  # S - v v' is indefinite
    (L, ok), (L2, ok2) = schur_factor_ops(S, [("downdate", v), ("downdate", 0.5 * v)])
    assert not ok and factor_error(L, S) <= TOL
    assert ok2 and factor_error(L2, S - 0.25 * np.outer(v, v)) <= TOL


def test_bad_ops_are_refused_with_a_message():
    S = np.eye(3)
    with pytest.raises(ValueError, match="remove: expected 0 <= k < m"):
        schur_factor_ops(S, [("remove", 3)])
    with pytest.raises(ValueError, match="factor's size"):
        schur_factor_ops(S, [("update", np.ones(2))])
    with pytest.raises(ValueError, match="unknown op"):
        schur_factor_ops(S, [("swap", np.ones(3))])


def test_active_set_iterations_update_the_factor_instead_of_refactoring():
    """On a controller-shaped sequence, ticks that leave the warm-start path (constraints added and dropped
    by the Goldfarb-Idnani loop) keep the one factorization of the starting working set, except where the
    QP's size changes (a contact switch: the bulk correction refactors once more) or a cleanup refactors."""
    seq = controller_like_sequence(400, seed=2, switch_every=100)
    solver = QpSolver()
    updated = refactored = 0
    prev_shape = None
    for t, q in enumerate(seq):
        res = solver.solve(*q.as_tuple())
        assert res.status == QpStatus.Optimal, (t, res.message)
        shape = (len(q.g), 0 if q.A is None else q.A.shape[0])
        if res.path == QpPath.ActiveSet and res.iterations > 0 and shape == prev_shape:
            if res.factorizations == 1:
                updated += 1
            else:
                refactored += 1
        prev_shape = shape
    assert updated >= 20, (updated, refactored)
    assert refactored <= 0.1 * updated, (updated, refactored)
