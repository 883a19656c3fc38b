"""The walking tick, state in to torques out, on recorded walks: the C++ tick and the Python binding above it.

For each robot: a closed-loop 10-step walk in MuJoCo through the Python API is recorded (time, q, v, measured
contact). Its states are then replayed through a fresh `WalkingController`, pinned to one CPU, side by side in
rounds (every tick counts, fallbacks included):

- ``cpp``: a C++ loop over the ticks (``locoqp._control_testing.run_walk``, no Python between the ticks); the time
  of each tick is the controller's own steady-clock time, state in to torques out (``WalkingTickReport``);
- ``python``: ``WalkingController.step(t, q, v, {"left": .., "right": ..})`` from Python, timed around the call
  with ``time.perf_counter``; ``overhead`` is that time minus the C++ tick time the same call reported.

Of the ``python`` rounds it also prints where the tick's time goes, by the controllers' own steady-clock stamps
(medians): the walking part before the QP (``WalkingTickReport.time_plan_s``: plan table, support tracker, swing
targets), the whole-body step's dynamics (``TickInfo.time_model_update_s``: input checks, Pinocchio's RNEA, CRBA,
frame Jacobians), its QP build (``time_qp_build_s``: posture and swing-foot tasks, the QP's matrices), the solve
(``time_solve_s``) and the rest of the tick (torque, COM-offset estimate, timing).

    PYTHONPATH=python python bench/bench_walking_tick.py [--robots talos atlas] [--cpu 1] [--rounds 3] [--json FILE]

Prints median / p99 / max (us) per robot; targets: tick median <= 35 us, p99 <= 80 us; overhead <= 5 us.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "cpp" / "examples"))

from export_walk import record  # noqa: E402

from locoqp import _control_testing  # noqa: E402
from locoqp.control import WalkingController  # noqa: E402


def stats_us(seconds) -> dict:
    us = np.asarray(seconds) * 1e6
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99)), "max": float(np.max(us))}


def bench_robot(name: str, rounds: int) -> dict:
    robot, plan, _, s, _ = record(name)
    ctrl = WalkingController(robot, plan)
    Q, V = np.asfortranarray(s["q"].T), np.asfortranarray(s["v"].T)
    contacts = s["contacts"].astype(np.int32)
    cpp, py, py_inner = [], [], []
    parts = {k: [] for k in PARTS}
    step = ctrl.step
    report = ctrl.core
    for _ in range(rounds):  # side by side, round after round
        ctrl.set_plan(plan)
        _, times, _, _ = _control_testing.run_walk(ctrl.core, s["t"], Q, V, contacts)
        cpp.extend(times)
        ctrl.set_plan(plan)
        for t, q, v, c in zip(s["t"], s["q"], s["v"], contacts):
            meas = {"left": bool(c & 1), "right": bool(c & 2)}
            t0 = time.perf_counter()
            step(t, q, v, meas)
            py.append(time.perf_counter() - t0)
            py_inner.append(report.report.time_total_s)
            for k, x in tick_parts(report.report, ctrl.last_info).items():
                parts[k].append(x)
    py, py_inner = np.asarray(py), np.asarray(py_inner)
    return {"robot": name, "ticks": int(len(s["t"])), "rounds": rounds, "cpp_tick_us": stats_us(cpp),
            "python_step_us": stats_us(py), "python_overhead_us": stats_us(py - py_inner),
            "parts_median_us": {k: float(np.median(v) * 1e6) for k, v in parts.items()}, "events": len(ctrl.events)}


PARTS = ("walking before the QP", "dynamics", "QP build", "QP solve", "rest")


def tick_parts(report, info) -> dict:
    """The tick's time (s) by part (module doc), from one tick's WalkingTickReport and TickInfo."""
    wbc = (info.time_model_update_s, info.time_qp_build_s, info.time_solve_s)
    return dict(zip(PARTS, (report.time_plan_s, *wbc, report.time_total_s - report.time_plan_s - sum(wbc))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["talos", "atlas"], help="names, space- or comma-separated")
    ap.add_argument("--cpu", type=int, default=1, help="CPU to pin to (-1: no pinning)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    if a.cpu >= 0:
        os.sched_setaffinity(0, {a.cpu})
    out = []
    for name in [n for arg in a.robots for n in arg.split(",") if n]:
        r = bench_robot(name, a.rounds)
        out.append(r)
        row = lambda k: " / ".join(f"{r[k][x]:.1f}" for x in ("median", "p99", "max"))  # noqa: E731
        print(f"{name}: {r['ticks']} ticks x {r['rounds']} rounds (median / p99 / max, us): C++ tick {row('cpp_tick_us')}; "
              f"Python step {row('python_step_us')}; binding overhead {row('python_overhead_us')}")
        print("   median per part (us): " + "; ".join(f"{k} {x:.1f}" for k, x in r["parts_median_us"].items()))
    if a.json:
        pathlib.Path(a.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
