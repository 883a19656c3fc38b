"""The solver's Python API: input checking, results, settings, recorded sequences, no allocation."""

from __future__ import annotations

import numpy as np
import pytest

import locoqp
from locoqp import BlockDiagonalHessian, QpPath, QpSettings, QpSolver, QpStatus
from locoqp._solver_testing import benchmark_sequence, heap_allocations_in_sequence
from locoqp.solver.qp_sequence import QpSequence
from locoqp.solver.synthetic import controller_like_sequence, random_qp
from test_solver_oracles import solve_quadprog


def _qp(n=4):
    W = np.eye(n) * 2.0
    g = np.arange(n, dtype=float) - 1.0
    A = np.ones((1, n))
    b = np.array([1.0])
    P = np.eye(n)[:2]
    f = np.array([0.2, 0.3])
    lb = np.full(n, -1.0)
    ub = np.full(n, 1.0)
    return dict(W=W, g=g, A=A, b=b, P=P, f=f, lb=lb, ub=ub)


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(P=np.ones((2, 5))), "P has 5 columns, expected n = 4"),
        (dict(A=np.ones((1, 3))), "A has 3 columns, expected n = 4"),
        (dict(b=np.ones(2)), "b has 2 entries, expected 1"),
        (dict(f=np.ones(3)), "f has 3 entries, expected 2"),
        (dict(g=np.ones(5)), "g has 5 entries, expected n = 4"),
        (dict(lb=np.ones(3)), "lb has 3 entries, expected n = 4"),
        (dict(ub=np.ones(2)), "ub has 2 entries"),
        (dict(g=np.array([0.0, np.nan, 0.0, 0.0])), r"g\[1\] is not finite"),
        (dict(b=np.array([np.inf])), r"b\[0\] is not finite"),
        (dict(A=np.array([[1.0, np.nan, 0.0, 0.0]])), r"A\[0, 1\] is not finite"),
        (dict(P=np.array([[1.0, 0, 0, 0], [0, 0, np.inf, 0]])), r"P\[1, 2\] is not finite"),
        (dict(f=np.array([np.nan, 1.0])), r"f\[0\] is NaN"),
        (dict(lb=np.array([np.inf, 0, 0, 0])), r"lb\[0\] is \+inf"),
        (dict(ub=np.array([0, -np.inf, 0, 0])), r"ub\[1\] is -inf"),
        (dict(W=np.ones((4, 3))), "W is 4 x 3, expected a square matrix"),
        (dict(W=np.triu(np.ones((4, 4)))), "W is not symmetric"),
        (dict(W=-np.eye(4)), "W block 0"),
        (dict(W=np.array([[1.0, 2, 0, 0], [2, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])), "W block 0 \\(dense\\) is not positive definite"),
        (dict(P=np.ones(4)), "P must be a 2-D array"),
        (dict(A=None), "A is required when b is given"),
    ],
)
def test_bad_inputs_raise_value_error_naming_the_argument(change, message):
    args = _qp()
    args.update(change)
    with pytest.raises(ValueError, match=message):
        QpSolver().solve(**args)


def test_a_bad_input_does_not_break_the_solver():
    solver = QpSolver()
    with pytest.raises(ValueError):
        solver.solve(**{**_qp(), "g": np.ones(7)})
    res = solver.solve(**_qp())
    assert res.status == QpStatus.Optimal


def test_settings_are_checked_and_documented_defaults_hold():
    s = QpSettings()
    assert s.primal_tolerance == 1e-9 and s.dual_tolerance == 1e-9
    assert s.warm_start and s.use_fallback and s.max_iterations > 0
    with pytest.raises(ValueError, match="max_iterations"):
        QpSolver(QpSettings(max_iterations=0)).solve(**_qp())
    with pytest.raises(ValueError, match="no field 'tolerance'"):
        QpSettings(tolerance=1e-3)


def test_result_exposes_point_multipliers_active_set_and_diagnostics():
    qp = _qp()
    res = QpSolver().solve(**qp)
    assert res.status == QpStatus.Optimal and res.message == ""
    for name in ("z", "y_eq", "y_ineq", "y_bound"):
        assert isinstance(getattr(res, name), np.ndarray)
    assert res.z.shape == (4,) and res.y_eq.shape == (1,) and res.y_ineq.shape == (2,) and res.y_bound.shape == (4,)
    # a cold start adds each active constraint once (dual active set from the unconstrained minimum)
    n_active = len(res.active_set.ineq) + len(res.active_set.lower) + len(res.active_set.upper)
    assert res.solve_time_s > 0 and res.iterations >= n_active >= 1 and res.factorizations >= 1
    assert isinstance(res.path, QpPath)
    z_ref = solve_quadprog(qp["W"], qp["g"], qp["A"], qp["b"], qp["P"], qp["f"], qp["lb"], qp["ub"])
    np.testing.assert_allclose(res.z, z_ref, atol=1e-12)
    assert res.objective == pytest.approx(0.5 * z_ref @ qp["W"] @ z_ref + qp["g"] @ z_ref, abs=1e-12)
    assert set(res.active_set.ineq.tolist()) | set(res.active_set.lower.tolist()) | set(res.active_set.upper.tolist())
    assert "Optimal" in repr(res)


def test_results_do_not_change_when_the_solver_solves_again():
    solver = QpSolver()
    r1 = solver.solve(**_qp())
    z1 = r1.z.copy()
    solver.solve(**{**_qp(), "g": np.ones(4) * 5})
    np.testing.assert_array_equal(r1.z, z1)


def test_optional_parts_lists_and_capacity_growth():
    solver = QpSolver()
    res = solver.solve([[2.0, 0.0], [0.0, 2.0]], [1.0, -1.0])
    np.testing.assert_allclose(res.z, [-0.5, 0.5])
    rng = np.random.default_rng(0)
    qp = random_qp(50, 10, 80, rng)  # larger than anything seen: the workspaces grow
    res = solver.solve(*qp)
    assert res.status == QpStatus.Optimal
    np.testing.assert_allclose(res.z, solve_quadprog(*qp), atol=1e-8)
    res = solver.solve(np.eye(3), np.ones(3), lb=np.zeros(3))
    np.testing.assert_allclose(res.z, np.zeros(3))


def test_non_contiguous_and_integer_arrays_are_accepted():
    qp = _qp()
    Wbig = np.zeros((8, 8))
    Wbig[::2, ::2] = qp["W"]
    P_int = np.eye(4, dtype=int)[:2]
    res = QpSolver().solve(Wbig[::2, ::2], qp["g"], qp["A"], qp["b"], P_int, qp["f"], qp["lb"], qp["ub"])
    res_ref = QpSolver().solve(**qp)
    np.testing.assert_allclose(res.z, res_ref.z, atol=1e-14)


def test_c_order_fortran_order_and_strided_matrices_give_the_same_answer():
    """A and P in C order (the fast copy path, rows not a multiple of four), Fortran order and as
    strided views: bitwise the same point."""
    seq = controller_like_sequence(1, seed=2)
    W, g, A, b, P, f, lb, ub = seq[0].as_tuple()
    P, f = np.ascontiguousarray(P[:-1]), f[:-1]
    assert A.flags["C_CONTIGUOUS"] and A.shape[0] % 4 != 0 and P.shape[0] % 4 != 0
    ref = np.array(QpSolver().solve(W, g, A, b, P, f, lb, ub).z)
    big_P = np.zeros((2 * P.shape[0], P.shape[1]))
    big_P[::2] = P
    for A_, P_ in ((np.asfortranarray(A), np.asfortranarray(P)), (A, big_P[::2]), (A[:, :], P[::1])):
        z = np.array(QpSolver().solve(W, g, A_, b, P_, f, lb, ub).z)
        assert np.array_equal(z, ref)


def test_top_level_names_are_exported():
    for name in ("QpSolver", "QpSettings", "QpResult", "QpStatus", "QpPath", "BlockDiagonalHessian"):
        assert getattr(locoqp, name) is getattr(locoqp.solver, name)


def test_block_diagonal_hessian_values_update_in_place():
    H = BlockDiagonalHessian()
    i = H.add_low_rank_plus_diagonal_block(3, 1)
    j = H.add_diagonal_block(2)
    H.set_low_rank(i, np.ones(3), np.array([[1.0, 2.0, 3.0]]), np.array([[2.0]]))
    H.set_diagonal(j, np.array([4.0, 5.0]))
    expected = np.zeros((5, 5))
    u = np.array([1.0, 2.0, 3.0])
    expected[:3, :3] = np.eye(3) + 2.0 * np.outer(u, u)
    expected[3:, 3:] = np.diag([4.0, 5.0])
    np.testing.assert_allclose(H.to_dense(), expected)
    np.testing.assert_allclose(H.multiply(np.arange(5.0)), expected @ np.arange(5.0))
    with pytest.raises(ValueError, match="U of block 0 is 2 x 3, expected 1 x 3"):
        H.set_low_rank(i, np.ones(3), np.ones((2, 3)), np.ones((1, 1)))
    with pytest.raises(ValueError, match="wrong kind"):
        H.set_dense(j, np.eye(2))


# ---- recorded sequences ------------------------------------------------------------------------------
def test_qp_sequence_round_trips_through_npz(tmp_path):
    seq = controller_like_sequence(6, seed=9, switch_every=3)  # includes a size change
    path = tmp_path / "qps.npz"
    seq.save(path)
    back = QpSequence.load(path)
    assert len(back) == len(seq) and back.meta["seed"] == 9
    for a, b in zip(seq, back):
        np.testing.assert_array_equal(a.W.to_dense(), b.W.to_dense())
        for name in ("g", "A", "b", "P", "f", "lb", "ub"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert [a.W.kind(i) for i in range(a.W.num_blocks)] == [b.W.kind(i) for i in range(b.W.num_blocks)]
    s1, s2 = QpSolver(), QpSolver()
    for a, b in zip(seq, back):
        np.testing.assert_array_equal(s1.solve(*a.as_tuple()).z, s2.solve(*b.as_tuple()).z)


def test_qp_sequence_rejects_another_format(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, format=np.array("something/1"))
    with pytest.raises(ValueError, match="format is 'something/1'"):
        QpSequence.load(path)


# ---- the C++ loop and allocation-free solves ---------------------------------------------------------
def test_cpp_benchmark_loop_matches_python_solves():
    seq = controller_like_sequence(20, seed=5, switch_every=10)
    qps = [q.as_tuple() for q in seq]
    out = benchmark_sequence(qps, None, 2)
    assert out["time_s"].shape == (2, 20) and np.all(out["time_s"] > 0)
    solver = QpSolver()
    for t, q in enumerate(qps):
        res = solver.solve(*q)
        assert out["status"][t] == int(res.status.value)
        np.testing.assert_allclose(out["z"][t], res.z, atol=1e-12)


def test_solve_does_not_allocate_on_the_active_set_paths():
    seq = controller_like_sequence(120, seed=6, switch_every=40)  # warm starts, iterations, size changes
    rng = np.random.default_rng(1)
    randoms = [random_qp(30, 6, 50, rng) for _ in range(5)]
    allocations = heap_allocations_in_sequence([q.as_tuple() for q in seq] + randoms)
    if allocations == -1:
        pytest.skip("the allocation counter needs glibc")
    assert allocations == 0
    # the counter does count: the ProxQP fallback allocates
    forced = heap_allocations_in_sequence(randoms[:1], QpSettings(max_iterations=1))
    assert forced > 0


def test_test_hooks_live_only_in_the_test_module():
    """The allocation counter and the C++ timing loop are in locoqp._solver_testing, which importing the
    package (and its solver) never loads; the shipped module has no hook."""
    import subprocess
    import sys

    code = ("import sys, locoqp, locoqp.solver, locoqp._solver as s; "
            "assert 'locoqp._solver_testing' not in sys.modules, 'loaded'; "
            "assert not hasattr(s, 'benchmark_sequence') and not hasattr(s, '_heap_allocations_in_sequence'), 'hooks'")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


# ---- the Schur-reuse measurement (locoqp.bench.schur_reuse) -----------------------------------------------
def test_schur_reuse_iteration_count_is_what_refinement_takes():
    """With S_new = (1 - rho) S_old, refinement with S_old's factor contracts the error by exactly rho per
    iteration: the predicted count is the count that iterating takes to reach the target."""
    from locoqp.bench.schur_reuse import TARGET, iterations_needed

    rng = np.random.default_rng(3)
    M = rng.standard_normal((6, 6))
    S_old = M @ M.T + 6 * np.eye(6)
    for rho in (0.3, 2e-3):
        S_new = (1 - rho) * S_old
        x_true = rng.standard_normal(6)
        r, x, k = S_new @ x_true, np.zeros(6), 0
        while np.linalg.norm(x - x_true) > TARGET * np.linalg.norm(x_true) * (1 + 1e-9):
            x = x + np.linalg.solve(S_old, r - S_new @ x)
            k += 1
        refine, cg = iterations_needed(np.array([rho]))
        assert refine[0] == k
        assert 1 <= cg[0] <= refine[0]


def test_schur_reuse_measures_consecutive_ticks_of_a_sequence():
    from locoqp.bench.schur_reuse import measure

    seq = QpSequence(controller_like_sequence(8, seed=2, switch_every=100).qps)
    out = measure(seq)
    assert out["ticks"] == 8 and 1 <= out["same_active_set_as_previous"] <= 7
    assert 0.0 < out["rho"]["p50"] < 1.0
