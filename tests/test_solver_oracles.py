"""Independent oracles and checks for the solver tests (quadprog, daqp, proxsuite, KKT in numpy).

Imported by the other test_solver*.py files; its own test checks that the oracles agree."""

from __future__ import annotations

import numpy as np


def dense(W) -> np.ndarray:
    return W if isinstance(W, np.ndarray) else W.to_dense()


def solve_quadprog(W, g, A=None, b=None, P=None, f=None, lb=None, ub=None):
    """z of the QP by quadprog (Goldfarb-Idnani, dense); bounds and finite rows as constraints."""
    import quadprog

    W = dense(W)
    n = W.shape[0]
    cols, rhs = [], []
    meq = 0
    if A is not None and len(A):
        cols.append(np.asarray(A).T)
        rhs.append(np.asarray(b))
        meq = len(b)
    if P is not None and len(P):
        keep = np.isfinite(f)
        cols.append(-np.asarray(P)[keep].T)
        rhs.append(-np.asarray(f)[keep])
    if lb is not None:
        k = np.isfinite(lb)
        cols.append(np.eye(n)[:, k])
        rhs.append(np.asarray(lb)[k])
    if ub is not None:
        k = np.isfinite(ub)
        cols.append(-np.eye(n)[:, k])
        rhs.append(-np.asarray(ub)[k])
    C = np.hstack(cols) if cols else np.zeros((n, 0))
    bb = np.concatenate(rhs) if rhs else np.zeros(0)
    if C.shape[1] == 0:
        return np.linalg.solve(W, -np.asarray(g))
    return quadprog.solve_qp(W, -np.asarray(g), C, bb, meq)[0]


def solve_daqp(W, g, A=None, b=None, P=None, f=None, lb=None, ub=None):
    """(z, exitflag) by DAQP: bounds as simple bounds, equalities with sense 5."""
    import daqp

    W = dense(W)
    n = W.shape[0]
    lb = np.full(n, -1e30) if lb is None else np.where(np.isfinite(lb), lb, -1e30)
    ub = np.full(n, 1e30) if ub is None else np.where(np.isfinite(ub), ub, 1e30)
    rows, lo, up, sense = [], [], [], []
    if A is not None and len(A):
        rows.append(A)
        lo.append(b)
        up.append(b)
        sense.append(np.full(len(b), 5, dtype=np.int32))
    if P is not None and len(P):
        rows.append(P)
        lo.append(np.full(len(f), -1e30))
        up.append(np.where(np.isfinite(f), f, 1e30))
        sense.append(np.zeros(len(f), dtype=np.int32))
    Ar = np.vstack(rows) if rows else np.zeros((0, n))
    bu = np.concatenate([ub] + up)
    bl = np.concatenate([lb] + lo)
    se = np.concatenate([np.zeros(n, dtype=np.int32)] + sense)
    x, fval, flag, info = daqp.solve(np.ascontiguousarray(W), np.asarray(g, float), np.ascontiguousarray(Ar), bu, bl, se)
    return np.asarray(x), flag


def solve_proxsuite(W, g, A=None, b=None, P=None, f=None, lb=None, ub=None, eps=1e-11):
    """z by ProxQP (dense, Python API), bounds as box constraints."""
    import proxsuite

    W = dense(W)
    n = W.shape[0]
    neq = 0 if A is None else len(A)
    nin = 0 if P is None else len(P)
    qp = proxsuite.proxqp.dense.QP(n, neq, nin, True)
    qp.settings.eps_abs = eps
    qp.settings.eps_rel = 0.0
    qp.settings.verbose = False
    big = 1e20
    lb = np.full(n, -big) if lb is None else np.clip(lb, -big, big)
    ub = np.full(n, big) if ub is None else np.clip(ub, -big, big)
    qp.init(
        W, np.asarray(g, float),
        A if neq else None, b if neq else None,
        P if nin else None, np.full(nin, -big) if nin else None, np.clip(f, -big, big) if nin else None,
        lb, ub,
    )
    qp.solve()
    return np.asarray(qp.results.x)


def kkt_residuals(W, g, A, b, P, f, lb, ub, res):
    """Scaled KKT residuals of a locoqp result, recomputed in numpy from the returned multipliers, with
    the definitions of qp_solver.hpp (each row by its own norm, each variable by its own dual scale; the
    solver's default dual tolerance 1e-9 assumed). Also checks the multiplier signs.
    Returns (primal, dual, compl)."""
    W = dense(W)
    n = W.shape[0]
    z = np.asarray(res.z)
    A = np.zeros((0, n)) if A is None else np.asarray(A)
    b = np.zeros(0) if b is None else np.asarray(b)
    P = np.zeros((0, n)) if P is None else np.asarray(P)
    f = np.zeros(0) if f is None else np.asarray(f)
    lb = np.full(n, -np.inf) if lb is None else np.asarray(lb)
    ub = np.full(n, np.inf) if ub is None else np.asarray(ub)
    y_eq, y_in, y_b = np.asarray(res.y_eq), np.asarray(res.y_ineq), np.asarray(res.y_bound)
    assert np.all(y_in >= 0), "y_ineq must be >= 0"
    Az, Pz = A @ z, P @ z
    zs = 1 + np.abs(z).max()
    present = np.isfinite(f)
    na = np.where(np.linalg.norm(A, axis=1) > 0, np.linalg.norm(A, axis=1), 1.0) if len(A) else np.zeros(0)
    npn = np.where(np.linalg.norm(P, axis=1) > 0, np.linalg.norm(P, axis=1), 1.0) if len(P) else np.zeros(0)
    viol = [np.abs(Az - b) / na, np.maximum(Pz - f, 0)[present] / npn[present], np.maximum(lb - z, 0),
            np.maximum(z - ub, 0)]
    rp = max([v.max() for v in viol if v.size] + [0.0]) / zs
    Wz, Ay, Py = W @ z, A.T @ y_eq, P.T @ y_in
    # dual: each variable's stationarity residual against its own scale, the largest term of its equation
    # (constraint terms summed in absolute value); the solver reports r_j / cheap_j where that is within
    # the tolerance (cheap_j: the terms as computed, a lower bound of the scale, so an upper bound)
    r = np.abs(Wz + g + Ay + Py + y_b)
    cheap = np.max([np.abs(Wz), np.abs(g), np.abs(Ay), np.abs(Py), np.abs(y_b)], axis=0)
    full = np.max([cheap, np.linalg.norm(W, axis=1) * zs, np.abs(A.T) @ np.abs(y_eq) + np.abs(P.T) @ np.abs(y_in)], axis=0)
    tiny = np.finfo(float).tiny
    rel = r / np.maximum(cheap, tiny)
    rd = float(np.where(rel <= 1e-9, rel, r / np.maximum(full, tiny)).max(initial=0.0))
    sd = 1 + max(np.abs(Wz).max(), np.abs(g).max(), np.abs(Ay).max() if Ay.size else 0, np.abs(Py).max() if Py.size else 0,
                 np.abs(y_b).max())
    # complementarity: each constraint with a multiplier is tight or its multiplier is negligible
    up, lo = y_b > 0, y_b < 0
    terms = [np.minimum(np.abs(z[up] - ub[up]) / zs, np.abs(y_b[up]) / sd),
             np.minimum(np.abs(z[lo] - lb[lo]) / zs, np.abs(y_b[lo]) / sd)]
    act = (y_in > 0) & present
    terms.append(np.minimum(np.abs(Pz[act] - f[act]) / (zs * npn[act]), y_in[act] * npn[act] / sd))
    rc = max([t.max() for t in terms if t.size] + [0.0])
    return rp, rd, rc


def test_oracles_agree_with_each_other():
    """quadprog, DAQP and ProxQP give the same point on a random QP (else the other tests mean little)."""
    from locoqp.solver.synthetic import random_qp

    rng = np.random.default_rng(5)
    qp = random_qp(20, 4, 15, rng)
    zq = solve_quadprog(*qp)
    zd, flag = solve_daqp(*qp)
    zp = solve_proxsuite(*qp)
    assert flag == 1
    np.testing.assert_allclose(zd, zq, atol=1e-8)
    np.testing.assert_allclose(zp, zq, atol=1e-6)
