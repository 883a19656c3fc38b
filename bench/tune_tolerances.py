"""Regenerates each peer's tolerance: the loosest that passes the 1e-6 KKT rule (locoqp.bench.kkt).

    python bench/tune_tolerances.py --qps bench/results/recorded_qps.npz [--per-run 30] [--out bench/results]
                                    [--binary build/bench-cpp/lqbench] [--python-peers all|none|a,b]

On a subset of the recorded QPs (the middle --per-run consecutive ticks of each recorded run, warm-started
tick after tick as in the benchmarks), every candidate tolerance from loose to tight is tried for each peer
with a tolerance setting: the C++ harness's peers (ProxQP eps_abs, qpOASES terminationTolerance, DAQP
primal_tol) and the Python peers (their ``tol``, see locoqp.bench.peers). The chosen value is the loosest
with no failure (the sweep stops there); if none passes, the one with the fewest failures (the loosest
among those). Tightening also stops once a candidate's median solve time exceeds --max-median-ms. Writes DIR/tolerances.json (read by
bench_cpp.py and bench_solvers.py with --tolerances) and DIR/tolerances.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from locoqp.bench.export import window_subset, write_binary
from locoqp.bench.harness_results import read_results
from locoqp.bench.kkt import KKT_TOL, Qp, kkt_residuals
from locoqp.bench.solvers import select_peers
from locoqp.solver.qp_sequence import QpSequence

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_cpp import DEFAULT_TOLERANCES, run_harness  # noqa: E402

CANDIDATES = [1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]
CPP_FAMILY = {"proxqp-eps": "proxqp", "qpoases-tol": "qpoases", "daqp-tol": "daqp", "cvxpygen-eps": "cvxpygen"}


def failures(dense, zs) -> int:
    return sum(max(kkt_residuals(q, z)) > KKT_TOL for q, z in zip(dense, zs))


def choose(trials: list) -> float:
    """trials: [(tol, failures, median_ms)] from loose to tight."""
    passing = [t for t, f, _ in trials if f == 0]
    if passing:
        return passing[0]
    fewest = min(f for _, f, _ in trials)
    return next(t for t, f, _ in trials if f == fewest)


def sweep(run_one, max_median_ms: float) -> list:
    trials = []
    for tol in CANDIDATES:
        fails, median_ms = run_one(tol)
        if fails is None:  # the solver is not in this build
            return []
        trials.append((tol, fails, median_ms))
        print(f"    tol {tol:g}: {fails} failures, median {median_ms:.3f} ms", flush=True)
        if fails == 0 or median_ms > max_median_ms:  # the loosest passing one is found, or tighter is too slow
            break
    return trials


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--qps", required=True, help="recorded sequence (.npz)")
    ap.add_argument("--per-run", type=int, default=30)
    ap.add_argument("--out", default="bench/results")
    ap.add_argument("--binary", default=str(Path(__file__).resolve().parents[1] / "build" / "bench-cpp" / "lqbench"))
    ap.add_argument("--python-peers", default="all", help="Python peers to sweep: all, none or names")
    ap.add_argument("--max-median-ms", type=float, default=20.0)
    args = ap.parse_args(argv)
    seq = window_subset(QpSequence.load(args.qps), args.per_run)
    dense = [Qp.from_recorded(q) for q in seq]
    sizes = [q.n for q in seq]
    result = {"cpp": {}, "python": {}, "trials": {}, "subset": seq.meta["windows"]}
    with tempfile.TemporaryDirectory() as tmp:
        seq_bin = Path(tmp) / "qps.bin"
        write_binary(seq, seq_bin)
        if Path(args.binary).is_file():
            for flag, fam in CPP_FAMILY.items():
                print(f"C++ {fam}:")

                def run_cpp(tol, flag=flag, fam=fam):
                    res_bin = Path(tmp) / f"{fam}.bin"
                    run_harness(args.binary, seq_bin, res_bin, 1, {**DEFAULT_TOLERANCES, flag: tol}, solvers=[fam])
                    rows = read_results(res_bin, sizes)
                    if not rows:
                        return None, 0.0
                    worst = max(rows, key=lambda nm: failures(dense, rows[nm]["z"]))  # all rows of the family
                    return failures(dense, rows[worst]["z"]), 1e3 * float(np.median(rows[worst]["times_s"]))

                trials = sweep(run_cpp, args.max_median_ms)
                if not trials:
                    print(f"  {fam} is not in this harness build")
                    continue
                result["cpp"][flag] = choose(trials)
                result["trials"][f"C++ {fam}"] = trials
        else:
            print(f"no harness at {args.binary}: C++ peers not swept")
        for peer in select_peers(args.python_peers) if args.python_peers != "none" else []:
            if peer.tol is None:
                continue
            print(f"Python {peer.name}:")

            def run_py(tol, peer=peer):
                peer.tol = tol
                peer.reset()
                zs, times = [], []
                for q in dense:
                    d = peer.prepare(q)
                    t0 = time.perf_counter()
                    try:
                        zs.append(peer.solve(d))
                    except Exception:  # a solver error is a failed tick
                        zs.append(None)
                    times.append(time.perf_counter() - t0)
                return failures(dense, zs), 1e3 * float(np.median(times))

            trials = sweep(run_py, args.max_median_ms)
            result["python"][peer.name] = choose(trials)
            result["trials"][f"Python {peer.name}"] = trials
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tolerances.json").write_text(json.dumps(result, indent=1))
    md = [f"# Peer tolerances (`python bench/tune_tolerances.py {' '.join(sys.argv[1:])}`)", "",
          f"{len(seq)} QPs (windows {seq.meta['windows']}); rule: row-normalised KKT residuals <= {KKT_TOL:g}.", "",
          "| peer | chosen | trials (tolerance: failures, median ms) |", "|---|---:|---|"]
    chosen = {**{f"C++ {CPP_FAMILY[k]}": v for k, v in result["cpp"].items()},
              **{f"Python {k}": v for k, v in result["python"].items()}}
    for name, trials in result["trials"].items():
        md.append(f"| {name} | {chosen[name]:g} | " + "; ".join(f"{t:g}: {f}, {m:.2f}" for t, f, m in trials) + " |")
    (out / "tolerances.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
