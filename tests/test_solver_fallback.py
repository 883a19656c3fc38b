"""The fallback (issue 13, bounded in time): a quick ProxQP attempt first (warm-started, rows normalised,
one Ruiz sweep, QpSettings.fallback_quick_iterations), the full attempts only when its polished answer
fails the checks, and ProxQP's workspace kept between calls. Judged by the benchmark's scale-free KKT
rule and by the fast path's own answer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from locoqp import QpPath, QpSettings, QpSolver, QpStatus
from locoqp._solver_testing import heap_allocations_in_sequence
from locoqp.bench import kkt as harness_kkt
from locoqp.solver.qp_sequence import QpSequence
from locoqp.solver.synthetic import random_qp

TICKS = Path(__file__).parent / "data" / "solver_ticks_975_976.npz"


@pytest.mark.parametrize("quick", [3, 1, 0])
def test_forced_fallback_on_recorded_talos_ticks_gives_the_fast_paths_answer(quick):
    """Two recorded Talos QPs (n = 94): with the fallback forced, the answer (quick attempt or not) is
    Optimal, passes the benchmark's KKT rule, and is the fast path's point."""
    seq = QpSequence.load(TICKS)
    for tick in seq:
        qp = tick.as_tuple()
        fast = QpSolver().solve(*qp)
        assert fast.status == QpStatus.Optimal and fast.path != QpPath.Fallback
        z_fast = np.array(fast.z)
        res = QpSolver(QpSettings(force_fallback=True, fallback_quick_iterations=quick)).solve(*qp)
        assert res.status == QpStatus.Optimal and res.path == QpPath.Fallback, res.message
        primal, dual = harness_kkt.kkt_residuals(harness_kkt.Qp.from_recorded(tick), res.z)
        assert primal <= 1e-9 and dual <= 1e-9, (primal, dual)
        np.testing.assert_allclose(res.z, z_fast, rtol=1e-6, atol=1e-9 * (1 + np.abs(z_fast).max()))


def test_kept_fallback_workspace_gives_a_fresh_solvers_answer():
    """One solver (its capacity set by the first, largest QP) runs the fallback on QPs of seven different
    sizes, twice over (more sizes than it keeps ProxQP workspaces for, so some are reused and some
    replaced): every answer is bitwise the one a fresh solver gives (no state of an earlier ProxQP run
    leaks into a later one)."""
    rng = np.random.default_rng(21)
    sizes = [(45, 9, 60), (30, 6, 40), (40, 8, 60), (30, 6, 40), (25, 0, 30), (40, 8, 60), (35, 5, 20), (20, 4, 25)]
    qps = [random_qp(n, neq, nin, rng) for n, neq, nin in sizes] * 2
    settings = QpSettings(force_fallback=True, warm_start=False)
    kept = QpSolver(settings)
    for qp in qps:
        res = kept.solve(*qp)
        z, status, iterations = np.array(res.z), res.status, res.iterations
        fresh = QpSolver(settings).solve(*qp)
        assert status == fresh.status == QpStatus.Optimal, res.message
        assert iterations == fresh.iterations
        np.testing.assert_array_equal(z, fresh.z)


def test_quick_attempt_cap_is_checked():
    with pytest.raises(ValueError, match="fallback_quick_iterations"):
        QpSolver(QpSettings(fallback_quick_iterations=-1)).solve(*random_qp(5, 1, 4, np.random.default_rng(0)))
    assert QpSettings().fallback_quick_iterations == 3


def _single_support_like(qp, n_eq):
    """The recorded double-support QP with only its first n_eq equality rows (the 6 floating-base rows
    and the first contact body's points): the sizes of a controller's single-support QP."""
    W, g, A, b, P, f, lb, ub = qp
    return (W, g, A[:n_eq], b[:n_eq], P, f, lb, ub)


def test_reserved_fallback_size_makes_a_size_change_allocate_nothing_more():
    """A solver sized for the double-support QP (94 x 30 x 64) runs the forced fallback on both recorded
    ticks and on their single-support cut (18 equality rows). With the single-support size reserved
    (QpSolver::reserveFallback, as the controller does from its contact layout), the mixed sequence
    allocates exactly as much as the same number of fallbacks of one size (what ProxQP's own init
    allocates); without it, more (the negative control: ProxQP's workspace and the dense copy of the new
    size)."""
    qps = [tick.as_tuple() for tick in QpSequence.load(TICKS)]
    mixed = qps + [_single_support_like(q, 18) for q in qps]
    forced = QpSettings(force_fallback=True)
    one_size = heap_allocations_in_sequence(qps * 2, forced)
    if one_size == -1:
        pytest.skip("the allocation counter needs glibc")
    reserved = heap_allocations_in_sequence(mixed, forced, [(94, 18, 64)])
    not_reserved = heap_allocations_in_sequence(mixed, forced)
    assert reserved == one_size
    assert not_reserved > reserved


@pytest.mark.parametrize("size, name", [((0, 0, 0), "n = 0"), ((95, 18, 64), "n = 95"), ((94, 31, 64), "n_eq = 31"),
                                        ((94, 18, -1), "n_ineq = -1")])
def test_reserve_fallback_names_a_size_outside_the_capacity(size, name):
    qps = [tick.as_tuple() for tick in QpSequence.load(TICKS)]
    with pytest.raises(ValueError, match=f"reserveFallback: {name}, expected"):
        heap_allocations_in_sequence(qps[:1], QpSettings(force_fallback=True), [size])
