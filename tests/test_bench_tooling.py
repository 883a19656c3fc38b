"""The benchmark tooling: the one KKT rule every table uses, failure counting, and the peers' update paths."""

from __future__ import annotations

import numpy as np
import pytest

from locoqp.bench.kkt import KKT_TOL, Qp, kkt_residuals, passes
from locoqp.bench.tables import summarize
from locoqp.solver.synthetic import controller_like_sequence


def _box_qp(scale_row: float = 1.0) -> Qp:
    """min 1/2 |z|^2 - (10, 1)'z  s.t.  s * z0 <= s * 1 (s = scale_row), z1 <= 5: optimum (1, 1)."""
    return Qp(W=np.eye(2), g=np.array([-10.0, -1.0]), A=np.zeros((0, 2)), b=np.zeros(0),
              P=np.array([[scale_row, 0.0]]), f=np.array([scale_row]), lb=np.full(2, -np.inf), ub=np.array([np.inf, 5.0]))


def test_kkt_rule_accepts_the_optimum_at_any_row_scale():
    for s in (1e-9, 1.0, 1e9):
        p, d = kkt_residuals(_box_qp(s), np.array([1.0, 1.0]))
        assert p <= 1e-15 and d <= 1e-12


def test_kkt_rule_rejects_a_violation_hidden_by_a_huge_row():
    # issue 13: a global scale let a row scaled by 1e9 hide a violation of 0.16. Here z0 = 1.16 violates
    # z0 <= 1 by 0.16 whatever the row's scale; the rule must say so at every scale.
    z = np.array([1.16, 1.0])
    primal = [kkt_residuals(_box_qp(s), z)[0] for s in (1.0, 1e9)]
    assert primal[0] == pytest.approx(primal[1], rel=1e-12)
    assert primal[1] > 0.1


def test_kkt_rule_rejects_a_feasible_point_that_is_not_optimal():
    assert passes(_box_qp(), np.array([1.0, 1.0]))
    assert not passes(_box_qp(), np.array([1.0, 0.5]))  # feasible, but the gradient in z1 is not balanced
    assert not passes(_box_qp(), np.array([0.0, 1.0]))  # feasible, but the row's multiplier would be negative


def test_kkt_rule_treats_absent_rows_as_absent():
    qp = _box_qp()
    qp.f[:] = np.inf  # the row is absent: the optimum is (10, 1)
    assert passes(qp, np.array([10.0, 1.0]))
    assert not passes(qp, np.array([1.0, 1.0]))


def test_no_point_is_a_failure_and_failed_ticks_keep_their_time():
    times = np.array([[1e-6, 2e-6, 500e-6]])
    kkt = np.array([[0.0, 0.0], [0.0, 0.0], [np.inf, np.inf]])
    row = summarize(times, kkt)
    assert row["failures"] == 1 and row["no_point"] == 1
    assert row["max"] == pytest.approx(500.0)  # the failed tick's 500 us stays in the max
    reported = summarize(times, np.zeros((3, 2)), reported_ok=np.array([True, False, True]))
    assert reported["failures"] == 1  # a reported failure counts even with a good point


@pytest.fixture(scope="module")
def ticks():
    return [Qp.from_recorded(q) for q in controller_like_sequence(6, seed=3, variation=10.0)]


def _peer(name):
    from locoqp.bench import peers

    cls = {c.name: c for c in peers.ALL_PEERS}[name]
    module = {"DAQP": "daqp", "ProxQP": "proxsuite", "OSQP": "osqp", "PIQP": "piqp", "Clarabel": "clarabel"}[name]
    pytest.importorskip(module, reason=f"{name}'s package ({module}) is in the bench extra, not installed here")
    return cls()


# HiGHS is left out: without a time limit its QP solver stalls on some of these ticks (minutes), and with
# one the test would depend on the machine's speed.
@pytest.mark.parametrize("name", ["DAQP", "ProxQP", "OSQP", "PIQP", "Clarabel"])
def test_update_api_peers_solve_every_new_tick(name, ticks):
    """The adapters set up once and pass each tick's data through the update API: every tick's point must
    be that tick's optimum (a stale update would leave the previous tick's point)."""
    peer = _peer(name)
    if peer.tol is not None:
        peer.tol = min(peer.tol, 1e-10)
    peer.time_limit_s = 1e6  # no time limit: the test must not depend on the machine's speed
    peer.reset()
    zs = [peer.solve(peer.prepare(q)) for q in ticks]
    ref = [np.asarray(z) for z in zs]
    assert peer.obj is not None  # the solver object was kept, not rebuilt and dropped
    for q, z in zip(ticks, ref):
        assert z is not None
        p, d = kkt_residuals(q, z)
        assert p <= KKT_TOL, (name, p)
    # the ticks differ, so equal consecutive points would mean stale data
    assert all(not np.allclose(a, b) for a, b in zip(ref, ref[1:]))
