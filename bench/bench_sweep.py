"""Sweep throughput: trials per second on Ray with W workers against the single-trial rate.

    PYTHONPATH=python python bench/bench_sweep.py [--spec sweeps/stand_1000.toml] [--trials 16] [--workers 2]

The single-trial rate is one process running trials one after the other (robot loaded before the clock
starts), measured before and after the Ray run (the machine is shared: the two bracket it). The Ray rate
is trials recorded / wall time from the first trial submitted to the last one recorded, with the actors'
start-up and robot loading inside it; Ray's own start (ray.init) is outside. Target: ray rate >= 0.9 x
workers x single rate. Same trials in both: the first --trials of the spec (serial runs do half of them
each time).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

from locoqp.sweeps.engine import run_sweep
from locoqp.sweeps.spec import load_spec
from locoqp.sweeps.worker import TrialWorker


def serial_rate(trials, options) -> tuple:
    w = TrialWorker()
    for name in {t.robot for t in trials}:
        w.robot(name)
    t0 = time.perf_counter()
    for t in trials:
        rec = w.run(t.to_dict(), options)
        if rec["error"]:
            raise RuntimeError(rec["error"])
    wall = time.perf_counter() - t0
    return len(trials) / wall, wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="sweeps/stand_1000.toml")
    ap.add_argument("--trials", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args(argv)

    spec = load_spec(args.spec)
    trials = spec.trials()[: args.trials]
    half = trials[: max(len(trials) // 2, 1)]
    r_before, w_before = serial_rate(half, spec.run_options())
    with tempfile.TemporaryDirectory() as out:
        summary = run_sweep(spec, os.path.join(out, "sweep"), workers=args.workers, limit=args.trials, progress=False)
    r_after, w_after = serial_rate(half, spec.run_options())
    r_single = 0.5 * (r_before + r_after)
    ratio = summary.trials_per_s / (args.workers * r_single)
    fig = {"spec": args.spec, "trials": args.trials, "workers": args.workers,
           "single_rate_before_per_s": r_before, "single_rate_after_per_s": r_after,
           "ray_rate_per_s": summary.trials_per_s, "ray_wall_s": summary.wall_s,
           "ratio_to_workers_x_single": ratio, "load_average_1min": os.getloadavg()[0]}
    print(f"single trial rate: {r_before:.3f} /s before, {r_after:.3f} /s after ({len(half)} trials each)")
    print(f"Ray, {args.workers} workers: {summary.ran} trials in {summary.wall_s:.1f} s = {summary.trials_per_s:.3f} /s")
    print(f"ratio to {args.workers} x single rate: {ratio:.2f} (target >= 0.9); 1-min load average {fig['load_average_1min']:.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(fig, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
