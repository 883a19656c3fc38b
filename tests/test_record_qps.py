"""`locoqp run ... --record-qps FILE.npz` records every tick's QP; the controller's recorded solutions
and a replay through a fresh solver both equal quadprog's on every recorded QP (an independent dense
Goldfarb-Idnani solver: the QPs are strictly convex, so the minimizer is unique), and the recorded QPs
are the controller's (same shape, structured Hessian)."""

import subprocess
import sys

import numpy as np
import pytest
import quadprog

from locoqp.scenarios.recording import recorded_solutions
from locoqp.solver import QpSolver, QpStatus
from locoqp.solver.qp_sequence import QpSequence


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("qps") / "stand.npz"
    proc = subprocess.run([sys.executable, "-m", "locoqp.cli", "run", "stand", "--duration", "0.3", "--quiet",
                           "--record-qps", str(path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return QpSequence.load(path)


def test_one_qp_per_tick_with_the_paper_structure(recorded):
    assert len(recorded) == 300
    assert recorded.meta["robot"] == "talos" and recorded.meta["scenario"] == "stand"
    qp = recorded[0]
    # z = [q_ddot (nv = 38), beta (4 per point, 8 points), eta (3 per point)]
    assert qp.n == 38 + 32 + 24
    assert qp.A.shape == (6 + 24, qp.n)
    K = type(qp.W).BlockKind
    kinds = [qp.W.kind(i) for i in range(qp.W.num_blocks)]
    # q_ddot block diag(w) + U'QU with U the 2 x nv COM rows; beta and eta blocks diagonal (2x2 inverse only)
    assert kinds[0] == K.LowRankPlusDiagonal and qp.W.block_size(0) == 38 and qp.W.block_rank(0) == 2
    assert all(k == K.Diagonal for k in kinds[1:])


def solve_with_quadprog(qp):
    """quadprog on the recorded QP: min 1/2 z'Wz - a'z s.t. C'z >= c, the first meq rows equalities."""
    n = qp.n
    fin = np.isfinite(qp.f)
    kl, ku = np.isfinite(qp.lb), np.isfinite(qp.ub)
    C = np.hstack([qp.A.T, -qp.P[fin].T, np.eye(n)[:, kl], -np.eye(n)[:, ku]])
    c = np.concatenate([qp.b, -qp.f[fin], qp.lb[kl], -qp.ub[ku]])
    z, objective = quadprog.solve_qp(np.ascontiguousarray(qp.dense_W()), -qp.g, np.ascontiguousarray(C), c,
                                     meq=len(qp.b))[:2]
    return z, objective


def objective(qp, z):
    return 0.5 * z @ qp.dense_W() @ z + qp.g @ z


def test_recorded_and_replayed_solutions_equal_an_independent_solver(recorded):
    solutions = recorded_solutions(recorded)
    assert len(solutions) == len(recorded)
    solver = QpSolver()
    compared = 0
    for qp, z_ctrl in zip(recorded, solutions):
        z_ref, obj_ref = solve_with_quadprog(qp)
        scale = 1.0 + np.max(np.abs(z_ref))
        res = solver.solve(*qp.as_tuple())
        assert res.status == QpStatus.Optimal
        assert np.max(np.abs(res.z - z_ref)) <= 1e-6 * scale
        assert abs(objective(qp, res.z) - obj_ref) <= 1e-8 * (1.0 + abs(obj_ref))
        if z_ctrl is not None:  # the tick's answer as the controller recorded it
            assert np.max(np.abs(z_ctrl - z_ref)) <= 1e-6 * scale
            compared += 1
    assert compared >= 0.95 * len(recorded)


def test_benchmark_recording_concatenates_the_runs(tmp_path, monkeypatch):
    """`locoqp bench solvers` without --qps records its data set from closed-loop runs, one part per run."""
    from locoqp.scenarios import recording

    monkeypatch.setattr(recording, "BENCHMARK_RUNS", (("stand", {"duration_s": 0.2}), ("walk", {"steps": 1, "duration_s": 0.3})))
    path = tmp_path / "bench.npz"
    seq = recording.record_benchmark_sequence(path, robot="talos")
    loaded = QpSequence.load(path)
    assert len(loaded) == len(seq) == 200 + 300
    runs = loaded.meta["runs"]
    assert [r["scenario"] for r in runs] == ["stand", "walk"]
    assert [r["first_tick"] for r in runs] == [0, 200] and [r["ticks"] for r in runs] == [200, 300]
    assert not any(r["fell"] for r in runs)
    assert len(recorded_solutions(loaded)) == len(loaded)
