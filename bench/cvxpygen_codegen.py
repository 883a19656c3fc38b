"""Generates cvxpygen's OSQP-based C solver for the recorded Talos QP, for the C++ harness (bench/cpp).

    /work/venv-cvxpygen/bin/python bench/cvxpygen_codegen.py --out build/bench-deps/cvxpygen

(cvxpygen installs pip's cmake 4.x, so it lives in its own virtual environment: ``python -m venv
VENV && VENV/bin/pip install cvxpygen``.) The problem is the recorded one with its structure as
parameters, so that the generated solver gets what locoqp's structured row gets:

    minimize    1/2 (|sqrt(d0) o z0|^2 + |M0 z0|^2 + |sqrt(d1) o z1|^2 + |sqrt(d2) o z2|^2) + g'z
    subject to  A z = b,  P z <= f,  lb <= z <= ub

with z = (z0, z1, z2) split as W's blocks (a diag(d0) + U'QU block with M0 = Q^1/2 U, and two diagonal
blocks). A has --max-eq rows: ticks with fewer equalities pad it with zero rows (0 = 0). Absent rows and
sides are +-1e20 (OSQP treats them as inactive bounds).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cvxpy as cp
from cvxpygen import cpg


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="build/bench-deps/cvxpygen")
    ap.add_argument("--blocks", default="38,32,24", help="sizes of W's blocks: low-rank-plus-diagonal, diagonal, diagonal")
    ap.add_argument("--rank", type=int, default=2)
    ap.add_argument("--max-eq", type=int, default=30)
    ap.add_argument("--ineq", type=int, default=64)
    args = ap.parse_args(argv)
    s0, s1, s2 = (int(x) for x in args.blocks.split(","))
    n = s0 + s1 + s2
    z0, z1, z2 = cp.Variable(s0, name="z0"), cp.Variable(s1, name="z1"), cp.Variable(s2, name="z2")
    z = cp.hstack([z0, z1, z2])
    sd0, sd1, sd2 = (cp.Parameter(s, name=f"sd{i}", nonneg=True) for i, s in enumerate((s0, s1, s2)))
    M0 = cp.Parameter((args.rank, s0), name="M0")
    g = cp.Parameter(n, name="g")
    A, b = cp.Parameter((args.max_eq, n), name="A"), cp.Parameter(args.max_eq, name="b")
    P, f = cp.Parameter((args.ineq, n), name="P"), cp.Parameter(args.ineq, name="f")
    lb, ub = cp.Parameter(n, name="lb"), cp.Parameter(n, name="ub")
    cost = 0.5 * (cp.sum_squares(cp.multiply(sd0, z0)) + cp.sum_squares(M0 @ z0) + cp.sum_squares(cp.multiply(sd1, z1))
                  + cp.sum_squares(cp.multiply(sd2, z2))) + g @ z
    problem = cp.Problem(cp.Minimize(cost), [A @ z == b, P @ z <= f, z >= lb, z <= ub])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cpg.generate_code(problem, code_dir=str(out), solver="OSQP", wrapper=False)
    print(f"generated {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
