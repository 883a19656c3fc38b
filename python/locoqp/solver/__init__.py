"""Warm-started active-set QP solver (C++ core, ``locoqp._solver``).

Problem::

    minimize    1/2 z'Wz + g'z
    subject to  A z  = b           (equalities)
                P z <= f           (inequalities; f_i = +inf: row absent)
                lb <= z <= ub      (bounds, handled natively; +-inf: side absent)

``W`` is a dense symmetric positive definite numpy array (its block-diagonal structure is detected) or a
:class:`BlockDiagonalHessian` with Dense, Diagonal and ``diag(d) + U'QU`` blocks.

The fast path is the one of Kuindersma, Permenter and Tedrake (ICRA 2014, eqs. 20-21): the previous
solve's active set is tried first with one Schur-complement KKT solve. If it is not optimal, a dual
active-set method (Goldfarb-Idnani family) continues from it, adding the violated constraint farthest away
in the metric of W (``QpSettings.metric_pricing``); optionally a feasible guess first goes through a
primal active-set phase (``QpSettings.primal_iterations``, off by default). ProxQP is the fallback after
the iteration cap (warm-started; a quick attempt of at most ``fallback_quick_iterations`` first, the full
ones of at most ``fallback_max_iterations`` only if its answer fails; each answer polished and checked).
``res.path`` tells which one produced the answer (both active-set phases report ``ActiveSet``).

Each constraint row is judged by its own norm (``primal_residual`` is row-normalised, absent rows take no
part); ``Infeasible`` is reported only with a checked Farkas certificate; ``QpSettings.time_limit_s``
bounds a solve's time (status ``TimeLimit``, the point reached is returned). Bad data raises
:class:`QpInputError` naming the argument, and leaves the warm start as it was.

Sign convention of the multipliers: ``W z + g + A'y_eq + P'y_ineq + y_bound = 0``, ``y_ineq >= 0``,
``y_bound > 0`` at an active upper bound and ``< 0`` at an active lower bound.

Example::

    from locoqp import QpSolver
    solver = QpSolver()
    res = solver.solve(W, g, A=A, b=b, P=P, f=f, lb=lb, ub=ub)
    res.z, res.status, res.path, res.iterations, res.active_set.ineq
"""

from __future__ import annotations

import numpy as np

from locoqp import _solver
from locoqp.errors import LocoqpInputError
from locoqp._solver import (
    ActiveSet,
    BlockDiagonalHessian,
    QpMethod,
    QpPath,
    QpResult,
    QpSettings,
    QpStatus,
)

__all__ = [
    "QpSolver",
    "QpInputError",
    "QpSettings",
    "QpResult",
    "QpStatus",
    "QpPath",
    "QpMethod",
    "ActiveSet",
    "BlockDiagonalHessian",
]


class QpInputError(LocoqpInputError):
    """Bad QP data or settings: the message names the argument (``W``, ``g``, ``A``, ..., or the
    ``QpSettings`` field) and what was expected. The solver's warm start is left as it was."""


def _f64(x, name: str):
    """x as a float64 numpy array (no copy when it already is one)."""
    if x is None:
        return None
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise QpInputError(f"{name} must be an array of numbers: {e}") from None


class QpSolver:
    """Warm-started QP solver. Keeps the active set between calls (the warm start).

    Args:
        settings: :class:`QpSettings` (defaults: scaled KKT tolerances 1e-9, warm start on, ProxQP
            fallback on, method ActiveSet).

    The C++ workspaces are sized to the largest problem seen so far (they grow when a larger one
    comes; growing forgets the warm start).
    """

    def __init__(self, settings: QpSettings | None = None):
        if settings is not None and not isinstance(settings, QpSettings):
            raise QpInputError(f"settings must be a QpSettings, got {type(settings).__name__}")
        self._core = _solver.QpSolverCore(settings)

    def solve(self, W, g, A=None, b=None, P=None, f=None, lb=None, ub=None) -> QpResult:
        """Solves the QP. W: (n, n) array or BlockDiagonalHessian; g: (n,); A: (n_eq, n), b: (n_eq,);
        P: (n_ineq, n), f: (n_ineq,); lb, ub: (n,). Absent parts: None.

        Raises :class:`QpInputError` (a ``ValueError``, naming the argument) for bad shapes, non-finite
        data or a W that is not positive definite relative to its size.
        """
        if not isinstance(W, BlockDiagonalHessian):
            W = _f64(W, "W")
        args = (W, _f64(g, "g"), _f64(A, "A"), _f64(b, "b"), _f64(P, "P"), _f64(f, "f"), _f64(lb, "lb"), _f64(ub, "ub"))
        try:
            return self._core.solve(*args)
        except ValueError as e:
            raise QpInputError(str(e)) from None

    def solve_two_sided(self, W, g, A=None, b=None, *, C, lo, hi, lb=None, ub=None) -> QpResult:
        """Solves the QP with two-sided rows ``lo <= C z <= hi`` in place of ``P z <= f`` (each row stored
        once; ``-inf`` / ``+inf``: that side absent). C: (n_rows, n_c) with n_c <= n (the columns n_c.. are
        zero). The result has one signed multiplier per row, ``y_ineq = y_hi - y_lo`` (> 0 at the upper
        side, < 0 at the lower one); ``active_set.ineq`` lists the rows with an active side. A two-sided
        row counts as two inequalities of the capacity. Raises :class:`QpInputError` as :meth:`solve` does.
        """
        if not isinstance(W, BlockDiagonalHessian):
            W = _f64(W, "W")
        args = (W, _f64(g, "g"), _f64(A, "A"), _f64(b, "b"), _f64(C, "C"), _f64(lo, "lo"), _f64(hi, "hi"), _f64(lb, "lb"),
                _f64(ub, "ub"))
        if any(a is None for a in args[4:7]):
            raise QpInputError("C, lo and hi are required (use solve() for one-sided rows)")
        try:
            return self._core.solve_two_sided(*args)
        except ValueError as e:
            raise QpInputError(str(e)) from None

    def reset(self) -> None:
        """Forgets the warm start: the next solve starts from the equalities only."""
        self._core.reset()

    @property
    def settings(self) -> QpSettings:
        return self._core.settings

    @settings.setter
    def settings(self, value: QpSettings) -> None:
        try:
            self._core.settings = value
        except ValueError as e:
            raise QpInputError(str(e)) from None
