"""The solver's time on a recorded QP sequence, on its fast path and with the fallback forced.

    python bench/bench_solver_worst_case.py --qps walk.npz [--ticks 600] [--repeats 5] [--dump-z z.npz]

``--qps`` is a sequence recorded by ``locoqp run walk --record-qps walk.npz`` (or
``locoqp.scenarios.recording.record_benchmark_sequence``). Two runs of the C++ timing loop (the C++
``QpSolver::solve`` call, warm-started from tick to tick, every tick counted, failures included):

- ``fast path``: default settings (the controller's case);
- ``fallback forced``: ``QpSettings(force_fallback=True)``: on every QP the active-set method is
  skipped and ProxQP (warm-started from the previous tick's working set's point, at most
  ``fallback_max_iterations``) and its polish run: the worst case the iteration caps allow.

Prints median / p99 / max of the per-QP solve time (every repeat's every solve) and the status and path
counts, the cold first QP's time of each repeat and the tick of the slowest single solve; the fallback-forced
solver reserves the fallback for every size of the sequence first, as the controller does for its contact
layout (``--no-reserve``: only the capacity's, to compare); with ``--fallback-repeats`` R > 1 also ``per_qp_median``: the same figures of each QP's median
over the R repeats (a scheduler stall on a busy machine then no longer sets the max). ``--dump-z`` writes
the fast path's points (to compare two builds bitwise). Run two builds one after the other, alternately,
several times (the machine is noisy) and compare the medians side by side.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np

try:  # the test-only module (where the benchmark loop lives from this version on)
    from locoqp._solver_testing import benchmark_sequence
except ImportError:  # an older build: the loop was in the shipped module
    from locoqp._solver import benchmark_sequence
from locoqp import QpSettings
from locoqp.solver.qp_sequence import QpSequence


def summary(times_s: np.ndarray) -> dict:
    t = np.asarray(times_s).ravel() * 1e6
    return {"median_us": float(np.median(t)), "p99_us": float(np.percentile(t, 99)), "max_us": float(t.max())}


def sizes_of(qps) -> list:
    """The distinct (n, n_eq, n_ineq) of a sequence: what a controller reserves the fallback for from its
    contact layout (``QpSolver::reserveFallback``; double and single support)."""
    return sorted({(q[1].size, q[2].shape[0], q[4].shape[0]) for q in qps})


def run(qps, settings, repeats, cpu_time=False, reserve=()):
    out = benchmark_sequence(qps, settings, repeats, True, cpu_time, list(reserve))
    status = Counter(int(s) for s in out["status"])
    path = Counter(int(p) for p in out["path"])
    return out, summary(out["time_s"]), status, path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--qps", required=True, help="recorded QP sequence (.npz)")
    ap.add_argument("--ticks", type=int, default=0, help="use the first TICKS QPs (0: all)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the fast-path loop")
    ap.add_argument("--fallback-repeats", type=int, default=1, help="repeats of the fallback-forced loop")
    ap.add_argument("--fast-only", action="store_true", help="skip the fallback-forced loop")
    ap.add_argument("--cpu-time", action="store_true",
                    help="time each solve by the thread's CPU time (immune to preemption on a busy machine)")
    ap.add_argument("--dump-z", help="write the fast path's points to this .npz")
    ap.add_argument("--json", help="write the figures to this file")
    ap.add_argument("--no-reserve", action="store_true",
                    help="do not reserve the fallback for the sequence's sizes first (only the capacity's is)")
    args = ap.parse_args(argv)
    seq = QpSequence.load(args.qps)
    qps = [q.as_tuple() for q in seq.qps[: args.ticks or None]]
    fast, fast_s, fast_status, fast_path = run(qps, QpSettings(), args.repeats, args.cpu_time)
    figures = {"qps": len(qps), "clock": "thread CPU time" if args.cpu_time else "wall (steady clock)", "fast_path": {**fast_s, "status": dict(fast_status), "path": dict(fast_path)}}
    if not args.fast_only:
        forced_settings = QpSettings(force_fallback=True)
        reserve = () if args.no_reserve else sizes_of(qps)
        forced, forced_s, forced_status, forced_path = run(qps, forced_settings, args.fallback_repeats, args.cpu_time,
                                                           reserve)
        t_us = np.asarray(forced["time_s"]) * 1e6
        figures["fallback_forced"] = {**forced_s, "status": dict(forced_status), "path": dict(forced_path),
                                      "reserved_sizes": [list(r) for r in reserve],
                                      "first_qp_us": [float(x) for x in t_us[:, 0]],
                                      "slowest_tick": int(np.argmax(t_us.max(axis=0))),
                                      "fallback_max_iterations": forced_settings.fallback_max_iterations,
                                      "fallback_quick_iterations": forced_settings.fallback_quick_iterations,
                                      "fallback_tolerance": forced_settings.fallback_tolerance}
        if args.fallback_repeats > 1:
            figures["fallback_forced"]["per_qp_median"] = summary(np.median(np.asarray(forced["time_s"]), axis=0))
    print(json.dumps(figures, indent=1))
    if args.dump_z:
        np.savez(args.dump_z, *[np.asarray(z) for z in fast["z"]])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh, indent=1)


if __name__ == "__main__":
    main()
