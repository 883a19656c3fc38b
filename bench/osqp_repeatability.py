"""Why OSQP's failure count swung between runs (402 failed ticks in one, 0 in another; issue 13).

    python bench/osqp_repeatability.py --qps bench/results/recorded_qps.npz [--ticks 300]

Runs OSQP (the adapter of locoqp.bench.peers, warm-started tick after tick) twice over the same ticks,
cold each time, with OSQP's default adaptive_rho_interval = 0 (the interval is set from the measured
setup time, so the iterates depend on the machine's speed at that moment) or a fixed interval of 25
iterations, each with the 0.2 s time limit the earlier benchmark used and without a time limit. Prints, for each setting, how many ticks give a different point in the two
runs and how many fail the KKT rule of locoqp.bench.kkt in each run.
"""

from __future__ import annotations

import argparse

import numpy as np

from locoqp.bench.export import window_subset
from locoqp.bench.kkt import KKT_TOL, Qp, kkt_residuals
from locoqp.bench.peers import Osqp
from locoqp.solver.qp_sequence import QpSequence


def one_run(peer: Osqp, dense: list) -> list:
    peer.reset()
    return [peer.solve(peer.prepare(q)) for q in dense]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--qps", required=True)
    ap.add_argument("--ticks", type=int, default=300, help="consecutive ticks from the middle of each run")
    args = ap.parse_args(argv)
    dense = [Qp.from_recorded(q) for q in window_subset(QpSequence.load(args.qps), args.ticks)]
    for interval, limit_s in ((0, 0.2), (25, 0.2), (0, None), (25, None)):
        peer = Osqp()
        peer.rho_interval, peer.time_limit_s = interval, limit_s
        runs = [one_run(peer, dense) for _ in range(2)]
        differ = sum(1 for a, b in zip(*runs) if (a is None) != (b is None) or (a is not None and not np.array_equal(a, b)))
        fails = [sum(max(kkt_residuals(q, z)) > KKT_TOL for q, z in zip(dense, run)) for run in runs]
        print(f"adaptive_rho_interval={interval}, time_limit={limit_s} s: {differ} of {len(dense)} ticks differ between two runs; "
              f"KKT failures {fails[0]} and {fails[1]} (tol {peer.tol:g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
