"""Would last tick's Schur factor do for this tick? A measurement on a recorded QP sequence.

    python -m locoqp.bench.schur_reuse --qps bench/results/recorded_qps_3000.npz [--ticks N]

The warm-start path factors S = R_F W_FF^-1 R_F' of the working rows R (equalities and active inequality
rows) over the free variables F from scratch every tick. The rows change with the robot's state, so S
changes every tick even when the working set does not. For each tick whose active set (rows and bounds)
is the previous tick's, this prints the distance of S_t from S_(t-1) in the metric that matters for
reusing the old factor L_(t-1) L_(t-1)' = S_(t-1) as a preconditioner:

    rho_t = max |eig(I - S_(t-1)^-1 S_t)|,

and the iterations that reuse would need to reach a relative error of 1e-10 in the multipliers:
iterative refinement (x <- x + S_(t-1)^-1 (r - S_t x)) contracts by rho per iteration; preconditioned
conjugate gradients by (sqrt(k) - 1) / (sqrt(k) + 1) with k = (1 + rho) / (1 - rho) (Golub and Van Loan,
Matrix Computations, 4th ed., 11.3). Each iteration costs two products with R, one with W^-1 and the two
triangular solves, about what one solve for the multipliers costs, to compare with forming and factoring S.
The active sets come from locoqp's own solves of the sequence, in order (warm-started).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from locoqp import QpSolver
from locoqp.solver.qp_sequence import QpSequence

TARGET = 1e-10


def working_schur(qp, W: np.ndarray, rows: np.ndarray, free: np.ndarray) -> np.ndarray:
    """S = R_F W_FF^-1 R_F' for the equality rows and the inequality rows `rows`, free variables `free`."""
    R = np.vstack([qp.A, qp.P[rows]])[:, free]
    return R @ np.linalg.solve(W[np.ix_(free, free)], R.T)


def iterations_needed(rho: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(iterative refinement, preconditioned CG) iterations to contract the error by TARGET."""
    rho = np.minimum(rho, 1.0 - 1e-15)
    kappa = (1.0 + rho) / (1.0 - rho)
    cg = (np.sqrt(kappa) - 1.0) / (np.sqrt(kappa) + 1.0)
    return np.ceil(np.log(TARGET) / np.log(rho)), np.ceil(np.log(TARGET) / np.log(np.maximum(cg, 1e-300)))


def measure(seq: QpSequence) -> dict:
    solver = QpSolver()
    prev = None
    rhos = []
    for q in seq:
        res = solver.solve(q.W, q.g, A=q.A, b=q.b, P=q.P, f=q.f, lb=q.lb, ub=q.ub)
        rows = np.array(res.active_set.ineq, dtype=int)
        free = np.ones(q.g.size, bool)
        free[np.array(res.active_set.lower, dtype=int)] = False
        free[np.array(res.active_set.upper, dtype=int)] = False
        free &= q.lb != q.ub
        W = np.asarray(q.W.to_dense())
        key = (q.A.shape[0], tuple(rows), tuple(free))
        if prev is not None and prev[0] == key:
            S_new, S_old = working_schur(q, W, rows, free), working_schur(prev[1], prev[2], rows, free)
            rhos.append(np.abs(np.linalg.eigvals(np.eye(len(S_new)) - np.linalg.solve(S_old, S_new))).max())
        prev = (key, q, W)
    rho = np.asarray(rhos)
    refine, cg = iterations_needed(rho)
    pct = {f"p{p}": p for p in (50, 90, 99, 100)}
    return {
        "ticks": len(seq),
        "same_active_set_as_previous": int(rho.size),
        "rho": {k: float(np.percentile(rho, p)) for k, p in pct.items()},
        "refinement_iterations": {k: float(np.percentile(refine, p)) for k, p in pct.items()},
        "pcg_iterations": {k: float(np.percentile(cg, p)) for k, p in pct.items()},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--qps", required=True, help="recorded QP sequence (.npz)")
    ap.add_argument("--ticks", type=int, default=0, help="the first TICKS QPs only (0: all)")
    args = ap.parse_args(argv)
    if args.ticks < 0:
        ap.error("--ticks: expected a count >= 0")
    seq = QpSequence.load(args.qps)
    if args.ticks:
        seq = QpSequence(seq.qps[: args.ticks], seq.meta)
    print(json.dumps(measure(seq), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
