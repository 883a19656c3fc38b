"""One scale-free KKT check for every solver in every benchmark table (C++ harness and Python table).

For the QP ``minimize 1/2 z'Wz + g'z  s.t.  A z = b,  P z <= f,  lb <= z <= ub`` and a returned point z,
every constraint is a row ``a'z (=, <=) c`` (bounds are rows ``+-e_j``; rows with an infinite
right-hand side are absent and take part in nothing). With ``s_z = max(1, |z|_inf)``:

- primal residual of row i: ``viol_i / max(|a_i|_2 * s_z, |c_i|)`` with ``viol_i = |a_i'z - c_i|``
  (equality) or ``max(a_i'z - c_i, 0)`` (inequality). Scaling a row and its right-hand side by any
  factor leaves it unchanged (issue 13: a global scale let rows scaled by 1e9 hide violations of 0.16);
- active rows: inequalities with slack ``c_i - a_i'z <= tol * max(|a_i|_2 * s_z, |c_i|)``;
- multipliers are fitted independently of the solver (solvers report them in different conventions):
  with the rows normalised to unit norm, the equality multipliers free and the active inequalities'
  multipliers >= 0, the weighted least-squares residual of stationarity ``W z + g + sum_i y_i a_i``
  is minimised (non-negative least squares after projecting out the equality rows);
- dual residual of variable j: ``|(W z + g + sum_i y_i a_i)_j| / max(|W_j|_2 * s_z, |g_j|,
  sum_i |y_i a_ij|)``; scaling the objective (W, g, hence y) or a row (hence its y_i) leaves it unchanged.

A point passes when the largest primal and the largest dual residual are both <= ``KKT_TOL`` (1e-6).
Multipliers live only on active rows, so complementarity holds to the same relative tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls

KKT_TOL = 1e-6
_TINY = 1e-300


@dataclass
class Qp:
    """One QP as dense numpy arrays (+-inf where absent)."""

    W: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    P: np.ndarray
    f: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    @property
    def n(self) -> int:
        return self.W.shape[0]

    def shape_key(self):
        return (self.n, self.A.shape[0], self.P.shape[0])

    @classmethod
    def from_recorded(cls, q) -> "Qp":
        """From a :class:`locoqp.solver.qp_sequence.RecordedQp` (its Hessian made dense)."""
        return cls(np.asarray(q.W.to_dense()), q.g, q.A, q.b, q.P, q.f, q.lb, q.ub)


def _rows(qp: Qp):
    """(R, c, is_eq): every present constraint as a row R_i z (=, <=) c_i."""
    n = qp.n
    I = np.eye(n)
    fin_f, fin_l, fin_u = np.isfinite(qp.f), np.isfinite(qp.lb), np.isfinite(qp.ub)
    R = np.vstack([qp.A, qp.P[fin_f], -I[fin_l], I[fin_u]])
    c = np.concatenate([qp.b, qp.f[fin_f], -qp.lb[fin_l], qp.ub[fin_u]])
    is_eq = np.zeros(len(c), bool)
    is_eq[: len(qp.b)] = True
    return R, c, is_eq


def kkt_residuals(qp: Qp, z, tol: float = KKT_TOL):
    """(primal, dual): the largest row-normalised residuals of the point z (see the module doc).
    (inf, inf) if z is None or not finite."""
    if z is None:
        return np.inf, np.inf
    z = np.asarray(z, dtype=float).reshape(-1)
    if z.shape != (qp.n,) or not np.all(np.isfinite(z)):
        return np.inf, np.inf
    R, c, is_eq = _rows(qp)
    s_z = max(1.0, float(np.abs(z).max(initial=0.0)))
    norms = np.linalg.norm(R, axis=1)
    denom = np.maximum(np.maximum(norms * s_z, np.abs(c)), _TINY)
    Rz = R @ z
    viol = np.where(is_eq, np.abs(Rz - c), np.maximum(Rz - c, 0.0))
    primal = float((viol / denom).max(initial=0.0))
    active = is_eq | (c - Rz <= tol * denom)
    Ra = R[active] / np.maximum(norms[active], _TINY)[:, None]
    eq_a = is_eq[active]
    r0 = qp.W @ z + qp.g
    w = np.maximum(np.maximum(np.linalg.norm(qp.W, axis=1) * s_z, np.abs(qp.g)), _TINY)
    y = _fit_multipliers(Ra[eq_a].T / w[:, None], Ra[~eq_a].T / w[:, None], -r0 / w)
    ya = np.zeros(len(Ra))
    ya[eq_a], ya[~eq_a] = y
    terms = Ra.T * ya  # column i: y_i a_i
    stat = r0 + terms.sum(axis=1)
    dden = np.maximum(w, np.abs(terms).sum(axis=1))
    dual = float((np.abs(stat) / dden).max(initial=0.0))
    return primal, dual


def _fit_multipliers(E, G, r):
    """(y_eq, y_in): min |E y_eq + G y_in - r|_2 with y_in >= 0 (E's columns projected out, then NNLS)."""
    if E.shape[1]:
        Q, _ = np.linalg.qr(E)
        proj = lambda M: M - Q @ (Q.T @ M)  # noqa: E731
        Gp, rp = proj(G), proj(r)
    else:
        Gp, rp = G, r
    y_in = nnls(Gp, rp, maxiter=50 * max(1, G.shape[1]))[0] if G.shape[1] else np.zeros(0)
    y_eq = np.linalg.lstsq(E, r - G @ y_in, rcond=None)[0] if E.shape[1] else np.zeros(0)
    return y_eq, y_in


def passes(qp: Qp, z, tol: float = KKT_TOL) -> bool:
    """True if the point z passes the check (both residuals <= tol)."""
    p, d = kkt_residuals(qp, z, tol)
    return p <= tol and d <= tol
