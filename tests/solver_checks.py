"""An independent, scale-free judge of a QP answer, and a generator of varied random feasible QPs.

Nothing here uses locoqp's own residuals or multipliers:

- feasibility of the constraints is decided by an LP (scipy's HiGHS) on row-normalised rows;
- a point is judged by row-normalised primal residuals: the violation of each row divided by the row's
  Euclidean norm (a distance in z), relative to 1 + |z|_inf;
- the multipliers are fitted separately by non-negative least squares (scipy's NNLS) on the rows that
  are active at z (normalised distance <= 1e-6 (1 + |z|_inf)); the stationarity residual of that fit,
  relative to 1 + max(|W z|_inf, |g|_inf), is the dual residual.

The QP is  minimize 1/2 z'Wz + g'z  s.t.  A z = b,  P z <= f (+inf: absent),  lb <= z <= ub.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog, nnls

ACTIVE_TOL = 1e-6


def _parts(W, g, A, b, P, f, lb, ub):
    W = W if isinstance(W, np.ndarray) else W.to_dense()
    n = W.shape[0]
    A = np.zeros((0, n)) if A is None else np.asarray(A, float).reshape(-1, n)
    b = np.zeros(0) if b is None else np.asarray(b, float)
    P = np.zeros((0, n)) if P is None else np.asarray(P, float).reshape(-1, n)
    f = np.zeros(0) if f is None else np.asarray(f, float)
    lb = np.full(n, -np.inf) if lb is None else np.asarray(lb, float)
    ub = np.full(n, np.inf) if ub is None else np.asarray(ub, float)
    return W, np.asarray(g, float), A, b, P, f, lb, ub


def _normalised(M, r):
    """Rows of M and entries of r divided by the rows' Euclidean norms (zero rows kept as they are)."""
    s = np.linalg.norm(M, axis=1) if M.size else np.zeros(len(r))
    s = np.where(s > 0, s, 1.0)
    return M / s[:, None], r / s


def lp_feasible(W, g, A, b, P, f, lb, ub) -> bool:
    """True if the constraints have a common point (HiGHS on row-normalised rows)."""
    W, g, A, b, P, f, lb, ub = _parts(W, g, A, b, P, f, lb, ub)
    n = W.shape[0]
    keep = np.isfinite(f)
    An, bn = _normalised(A, b)
    Pn, fn = _normalised(P[keep], f[keep])
    if np.any(lb > ub):
        return False
    r = linprog(np.zeros(n), A_ub=Pn if len(Pn) else None, b_ub=fn if len(Pn) else None,
                A_eq=An if len(An) else None, b_eq=bn if len(An) else None,
                bounds=list(zip(np.where(np.isfinite(lb), lb, None), np.where(np.isfinite(ub), ub, None))),
                method="highs")
    return r.status == 0


@dataclass
class Verdict:
    primal: float  # largest row-normalised violation / (1 + |z|_inf)
    dual: float    # stationarity residual of the NNLS multipliers / (1 + max(|Wz|, |g|))
    objective: float

    def ok(self, tol: float = 1e-6) -> bool:
        return self.primal <= tol and self.dual <= tol


def judge(W, g, A, b, P, f, lb, ub, z) -> Verdict:
    """Scale-free KKT verdict on the point z (see the module docstring)."""
    W, g, A, b, P, f, lb, ub = _parts(W, g, A, b, P, f, lb, ub)
    n = W.shape[0]
    z = np.asarray(z, float)
    if z.shape != (n,) or not np.all(np.isfinite(z)):
        return Verdict(np.inf, np.inf, np.nan)
    zs = 1.0 + np.abs(z).max(initial=0.0)
    keep = np.isfinite(f)
    An, bn = _normalised(A, b)
    Pn, fn = _normalised(P[keep], f[keep])
    d_eq = np.abs(An @ z - bn)
    d_in = Pn @ z - fn
    d_lo = np.where(np.isfinite(lb), lb - z, -np.inf)
    d_up = np.where(np.isfinite(ub), z - ub, -np.inf)
    primal = max([np.max(v, initial=0.0) for v in (d_eq, np.maximum(d_in, 0), d_lo, d_up)]) / zs
    # multipliers fitted independently: columns of C' for the active rows, y >= 0
    cols = [An.T, -An.T]
    cols.append(Pn[np.abs(d_in) <= ACTIVE_TOL * zs].T)
    eye = np.eye(n)
    cols.append(-eye[:, np.abs(d_lo) <= ACTIVE_TOL * zs])
    cols.append(eye[:, np.abs(d_up) <= ACTIVE_TOL * zs])
    C = np.hstack(cols)
    Wz = W @ z
    rhs = -(Wz + g)
    ds = 1.0 + max(np.abs(Wz).max(initial=0.0), np.abs(g).max(initial=0.0))
    if C.shape[1]:
        y, _ = nnls(C / ds, rhs / ds, maxiter=50 * C.shape[1])
        r = rhs - C @ y
    else:
        r = rhs
    dual = np.abs(r).max(initial=0.0) / ds
    return Verdict(primal, dual, float(0.5 * z @ Wz + g @ z))


# ---- random feasible QPs of varied shape and conditioning ---------------------------------------
def varied_random_qp(rng: np.random.Generator):
    """One feasible QP (W dense ndarray, g, A, b, P, f, lb, ub) of random shape, conditioning and row
    scales: feasible by construction (a point z0 satisfies every constraint; some rows are tight at
    z0, some are duplicated or dependent, some absent)."""
    n = int(rng.integers(1, 41))
    kind = rng.integers(0, 4)
    cond = 10.0 ** rng.uniform(0, 8)
    ev = np.geomspace(1.0, cond, n) * 10.0 ** rng.uniform(-4, 4)
    if kind == 0:  # diagonal
        W = np.diag(rng.permutation(ev))
    else:
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        W = (Q * ev) @ Q.T
        W = 0.5 * (W + W.T)
    z0 = rng.standard_normal(n) * 10.0 ** rng.uniform(-2, 2)
    g = rng.standard_normal(n) * 10.0 ** rng.uniform(-3, 3) * ev.max()
    n_eq = int(rng.integers(0, n)) if rng.random() < 0.7 else 0
    if kind == 0 and rng.random() < 0.5:  # many equalities
        n_eq = max(0, n - int(rng.integers(0, 3)))
    n_in = int(rng.integers(0, 3 * n + 1))

    def rows(m):
        M = rng.standard_normal((m, n))
        if m and rng.random() < 0.3:  # sparse rows
            M *= rng.random((m, n)) < 0.3
        return M * 10.0 ** rng.uniform(-6, 6, size=(m, 1)) if rng.random() < 0.5 else M

    A = rows(n_eq)
    if n_eq >= 2 and rng.random() < 0.3:  # a dependent equality
        A[-1] = A[0] * 2.0 - A[1]
    b = A @ z0
    P = rows(n_in)
    slack = np.abs(rng.standard_normal(n_in)) * (rng.random(n_in) < 0.6) * (np.abs(P) @ np.abs(z0) + 1.0)
    f = P @ z0 + slack
    if n_in >= 2 and rng.random() < 0.3:  # a duplicate row
        P[-1], f[-1] = P[0], f[0]
    if n_in and rng.random() < 0.3:  # an absent row with large entries
        P[0] *= 1e12
        f[0] = np.inf
    lb = ub = None
    if rng.random() < 0.7:
        width = np.abs(rng.standard_normal(n)) * (rng.random(n) < 0.7)
        lb = np.where(rng.random(n) < 0.8, z0 - width, -np.inf)
        ub = np.where(rng.random(n) < 0.8, z0 + np.abs(rng.standard_normal(n)) * (rng.random(n) < 0.7), np.inf)
    return W, g, A if n_eq else None, b if n_eq else None, P if n_in else None, f if n_in else None, lb, ub


def classify(qp, solver, QpStatus) -> str:
    """One of "ok", "crash" (an exception on a valid QP), "wrong_optimal", "false_infeasible",
    "unsolved" (not Optimal although DAQP or quadprog gives a point that passes the judge) or
    "unsolved_by_all" (nobody solves it: not counted against locoqp)."""
    from test_solver_oracles import solve_daqp, solve_quadprog

    try:
        res = solver.solve(*qp)
    except Exception as e:  # noqa: BLE001 - every exception on a valid QP is a fault here
        return f"crash: {type(e).__name__}: {e}"
    if res.status == QpStatus.Optimal:
        return "ok" if judge(*qp, res.z).ok() else "wrong_optimal"
    if res.status == QpStatus.Infeasible and lp_feasible(*qp):
        return "false_infeasible"
    oracle_ok = False
    try:
        zd, flag = solve_daqp(*qp)
        oracle_ok = flag == 1 and judge(*qp, zd).ok()
    except Exception:  # noqa: BLE001
        pass
    if not oracle_ok:
        try:
            oracle_ok = judge(*qp, solve_quadprog(*qp)).ok()
        except Exception:  # noqa: BLE001
            pass
    return "unsolved" if oracle_ok else "unsolved_by_all"


def random_set_counts(count: int = 1000, seed: int = 13, settings=None):
    """Counts of classify() over `count` varied random feasible QPs (fixed seed), one warm-started solver."""
    from collections import Counter

    from locoqp import QpSolver, QpStatus

    from locoqp import QpSettings

    rng = np.random.default_rng(seed)
    # no time limit: the counts must not depend on the machine's speed
    solver = QpSolver(settings if settings is not None else QpSettings(time_limit_s=float("inf")))
    counts, examples = Counter(), {}
    for k in range(count):
        verdict = classify(varied_random_qp(rng), solver, QpStatus)
        key = verdict.split(":")[0]
        counts[key] += 1
        examples.setdefault(key, (k, verdict))
    return counts, examples


if __name__ == "__main__":  # python tests/solver_checks.py [count]: the random-set counts
    import sys

    c, ex = random_set_counts(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
    print(dict(c))
    print({k: v for k, v in ex.items() if k != "ok"})
