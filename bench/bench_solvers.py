"""Benchmark locoqp's QP solver against DAQP, quadprog, ProxQP, OSQP, PIQP, Clarabel, qpOASES, HiGHS
and Gurobi on controller-shaped QP sequences (or recorded ones: --qps FILE.npz).

    python bench/bench_solvers.py --out bench/results/ [--qps FILE.npz] [--ticks 1000] [--repeats 3]

Writes bench_solvers.md (tables: median, p99, max per solver and ratios to locoqp) and
bench_solvers.png into --out. The protocol is described in locoqp.bench.solvers.
"""

from locoqp.bench.solvers import main

if __name__ == "__main__":
    main()
