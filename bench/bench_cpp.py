"""C++ harness table: locoqp and C++ peers in one process on the same recorded Talos QPs (issue 13).

    python bench/bench_cpp.py [--qps FILE.npz] [--out bench/results] [--repeats 3] [--binary build/bench-cpp/lqbench]

Without --qps it records the default data set first (locoqp.scenarios.recording.record_benchmark_sequence:
push, walk and stairs runs of Talos) and keeps the middle 1000 ticks of each run (3000 QPs,
locoqp.bench.export.window_subset). The QPs are exported to the harness's binary format, the harness
(bench/cpp, build it first: see bench/README.md) runs every solver, and every returned point is checked
here with the one KKT rule of locoqp.bench.kkt. Writes DIR/bench_cpp.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from locoqp.bench.export import window_subset, write_binary
from locoqp.bench.harness_results import read_results
from locoqp.bench.kkt import Qp, kkt_residuals
from locoqp.bench.tables import fmt, markdown_table, summarize
from locoqp.scenarios.recording import record_benchmark_sequence
from locoqp.solver.qp_sequence import QpSequence

ROOT = Path(__file__).resolve().parents[1]
STRUCTURED = "locoqp (C++, structured W)"
DENSE = "locoqp (C++, dense W)"
# Tolerances chosen by bench/tune_tolerances.py (the loosest that passes the 1e-6 KKT rule on its subset).
WARM = {STRUCTURED: "yes (previous active set, recall per size)", DENSE: "yes (previous active set, recall per size)",
        "locoqp (C++, structured W, no recall)": "yes (previous active set)",
        "ProxQP (C++ dense)": "yes (previous result)", "qpOASES (C++ SQProblem, hot start)": "yes (hot start)",
        "DAQP (C)": "yes (working set)", "DAQP (C, given chol(W))": "yes (working set)",
        "eiquadprog (C++)": "no (API has none)", "eiquadprog (C++, given chol(W)^-1)": "no (API has none)",
        "cvxpygen (generated OSQP C)": "yes (previous solution)"}
DEFAULT_TOLERANCES = {"proxqp-eps": 1e-8, "qpoases-tol": 1e-9, "daqp-tol": 1e-9, "cvxpygen-eps": 1e-7}


def recorded_subset(qps: str | None, out: Path, per_run: int = 1000) -> QpSequence:
    """The benchmark's QPs: the middle per_run ticks of each run of the recorded sequence."""
    if qps is None:
        qps = str(out / "recorded_qps.npz")
        if not Path(qps).is_file():
            print(f"recording the controller's QPs into {qps} (a few minutes)")
            record_benchmark_sequence(qps, robot="talos")
    return window_subset(QpSequence.load(qps), per_run)


def run_harness(binary, seq_bin, result_bin, repeats, tolerances, solvers=None, ticks=None, cpu=None) -> None:
    cmd = [str(binary), "--qps", str(seq_bin), "--out", str(result_bin), "--repeats", str(repeats)]
    for k, v in tolerances.items():
        cmd += [f"--{k}", repr(float(v))]
    if solvers:
        cmd += ["--solvers", ",".join(solvers)]
    if ticks:
        cmd += ["--ticks", str(ticks)]
    if cpu is not None:
        cmd = ["taskset", "-c", str(cpu)] + cmd
    subprocess.run(cmd, check=True)


def checked_rows(results: dict, dense: list) -> dict:
    """One summary row per solver, every point checked with the KKT rule."""
    rows = {}
    for name, r in results.items():
        T = r["times_s"].shape[1]
        kkt = np.array([kkt_residuals(dense[t], r["z"][t]) for t in range(T)])
        rows[name] = summarize(r["times_s"], kkt, r["reported_ok"])
        bad = np.nonzero(~rows[name]["ok"])[0]
        if name.startswith("locoqp") and bad.size:
            print(f"{name}: failed ticks {bad.tolist()[:10]}, residuals {kkt[bad[:10]].tolist()}")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--qps", help="recorded sequence (.npz); default: record it into --out first")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--per-run", type=int, default=1000, help="ticks kept from the middle of each recorded run")
    ap.add_argument("--binary", default=str(ROOT / "build" / "bench-cpp" / "lqbench"))
    ap.add_argument("--cpu", type=int, help="pin the harness to this CPU (taskset)")
    ap.add_argument("--tolerances", help="JSON from bench/tune_tolerances.py (default: the values in this file)")
    ap.add_argument("--reuse", action="store_true", help="check and tabulate the harness output already in --out")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        ap.error("--repeats: expected at least 1")
    if not args.reuse and not Path(args.binary).is_file():
        ap.error(f"--binary: {args.binary} not found; build the harness first (bench/README.md)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tol = dict(DEFAULT_TOLERANCES)
    if args.tolerances:
        tol.update({k: v for k, v in json.loads(Path(args.tolerances).read_text()).get("cpp", {}).items()})
    seq = recorded_subset(args.qps, out, args.per_run)
    seq_bin, res_bin = out / "bench_cpp_qps.bin", out / "bench_cpp_results.bin"
    write_binary(seq, seq_bin)
    load0 = os.getloadavg()
    if not args.reuse:
        run_harness(args.binary, seq_bin, res_bin, args.repeats, tol, cpu=args.cpu)
    load1 = os.getloadavg()
    dense = [Qp.from_recorded(q) for q in seq]
    rows = checked_rows(read_results(res_bin, [q.n for q in seq]), dense)
    md = report(rows, seq, args, tol, load0, load1)
    (out / "bench_cpp.md").write_text(md)
    print(md)
    return 0


def report(rows, seq, args, tol, load0, load1) -> str:
    s = rows[STRUCTURED]
    peers = {k: v for k, v in rows.items() if not k.startswith("locoqp")}
    clean = [k for k, v in peers.items() if v["failures"] == 0]
    fastest = min(clean, key=lambda k: peers[k]["median"]) if clean else None
    cmd = "python bench/bench_cpp.py " + " ".join(sys.argv[1:]) if argv_is_cli() else "bench_cpp.main(...)"
    lines = [
        "# C++ harness: locoqp and C++ peers in one process",
        "",
        f"`{cmd}` on {datetime.datetime.now().isoformat(timespec='seconds')}, {len(seq)} recorded Talos QPs "
        f"(windows {seq.meta.get('windows')}), {args.repeats} repeats, per-tick median over repeats; load average "
        f"{load0[0]:.1f} before, {load1[0]:.1f} after. Tolerances: {tol}.",
        "",
        "Every tick counts: failures (no point, a reported failure, or a point that misses the row-normalised "
        "1e-6 KKT rule of locoqp.bench.kkt) are counted and their times stay in the median, p99 and max.",
        "",
        markdown_table(rows, STRUCTURED, WARM),
        "",
        f"Targets (issue 13): structured median {fmt(s['median'])} us (<= 8), p99 {fmt(s['p99'])} us (<= 20), "
        f"max {fmt(s['max'])} us (<= 150).",
    ]
    if fastest:
        lines.append(f"Fastest C++ peer without failures: {fastest}, median {fmt(peers[fastest]['median'])} us = "
                     f"{peers[fastest]['median'] / s['median']:.1f}x locoqp's structured median (target >= 10x); "
                     f"dense-W row: {rows[DENSE]['median'] / s['median']:.1f}x the structured median (target <= 3x), "
                     f"fastest peer / dense W = {peers[fastest]['median'] / rows[DENSE]['median']:.1f}x (target >= 5x).")
    return "\n".join(lines) + "\n"


def argv_is_cli() -> bool:
    return Path(sys.argv[0]).name == "bench_cpp.py"


if __name__ == "__main__":
    sys.exit(main())
