#!/usr/bin/env python3
"""Whole-body QP controller: time per control tick, and push recovery while standing.

    python bench/bench_control.py --out results/bench_control [--robots talos atlas] [--seconds 10] [--quick]

Writes ``bench_control.md`` (tables) and ``bench_control.png`` (tick-time distributions, push table) into --out.

Tick time: the C++ controller's own clock (TickInfo.time_*: model update = Pinocchio, QP build, solve),
on a closed-loop MuJoCo run of standing with a 20 N s push (200 N for 0.1 s at the torso, from the
front) at t = 1 s, so the sample includes the ticks where the active set changes. Python overhead of the call is
excluded (it is reported separately: the wall time of ``ctrl.step`` from Python). The same recorded
state sequence is also replayed in a C++ loop (``locoqp._control_testing.run_ticks``: no Python, no simulator between ticks),
which shows the controller's own cost without cache pollution from MuJoCo.

Push recovery: for each direction, the largest impulse (N s) of a 0.1 s push at the torso recovered without a
step, found by bisection: the scenario layer's trial and criterion (`locoqp.scenarios.standing.push_trial`:
not fallen, and settled, feet flat and loaded, base and joints still, COM back within 3 cm), the trial
``locoqp run push`` bisects on (there up to 200 N s, to 5 N s). Directions name where the push comes from: "front" pushes backwards (force
along -x), "back" forwards (+x), "left" to the right (-y), "right" to the left (+y).

Both parts run the controller the scenarios run (`locoqp.robots.controllers.balance_controller`: the robot
config's gains and weights); ``--controller`` overrides its keyword arguments for the timing run.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from locoqp import _control_testing  # noqa: E402  (the C++ replay loop)
from locoqp.robots import Robot  # noqa: E402
from locoqp.robots.controllers import balance_controller  # noqa: E402
from locoqp.scenarios import standing  # noqa: E402
from locoqp.scenarios.pushes import PUSH_DURATION_S, PushSpec  # noqa: E402
from locoqp.simulation import Plant  # noqa: E402

TIMING_PUSH_NS = 20.0
TIMING_PUSH_S = 1.0
PUSH_UPPER_NS = 160.0  # the bisection's upper end


def tick_times(robot, seconds, controller_kwargs=None):
    """Closed-loop standing for `seconds` with a 20 N s push from the front at 1 s; per-tick times and paths."""
    push = PushSpec.named("front", TIMING_PUSH_NS, TIMING_PUSH_S).disturbance(robot)
    plant = Plant(robot, disturbances=[push], visual_meshes=False)
    ctrl = balance_controller(robot, **(controller_kwargs or {}))
    n = int(round(seconds / plant.control_dt))
    rec = {k: np.zeros(n) for k in ("model", "build", "solve", "total", "python", "iterations", "active")}
    paths, statuses = [], []
    qs, vs = np.zeros((robot.nq, n), order="F"), np.zeros((robot.nv, n), order="F")
    clock = time.perf_counter
    for k in range(n):
        q, v = plant.state()
        qs[:, k], vs[:, k] = q, v
        a = clock()
        tau = ctrl.step(plant.time, q, v)
        rec["python"][k] = clock() - a
        i = ctrl.last_info
        rec["model"][k] = i.time_model_update_s
        rec["build"][k] = i.time_qp_build_s
        rec["solve"][k] = i.time_solve_s
        rec["total"][k] = i.time_total_s
        rec["iterations"][k] = i.qp_iterations
        rec["active"][k] = i.active_set_size
        paths.append(i.qp_path)
        statuses.append(i.status)
        plant.step(tau)
    q, _ = plant.state()
    rec["stood"] = bool(q[2] > robot.q_nominal[2] - 0.1)
    rec["paths"] = np.array(paths)
    rec["statuses"] = np.array(statuses)
    # The same state sequence replayed in a C++ loop (no Python, no simulator between the ticks).
    sample, q_des = ctrl.plan.cpp.sample(0.0), ctrl.q_des
    ctrl.wbc.reset()
    zeros = np.zeros(robot.nv)
    rec["replay"] = _control_testing.run_ticks(ctrl.wbc.core, n, 0.0, qs, vs, ctrl.mask, sample, q_des, zeros, zeros)
    return rec


def us(x):
    return 1e6 * np.asarray(x)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="results/bench_control")
    ap.add_argument("--robots", nargs="+", default=["talos", "atlas"])
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the timed closed-loop run (s)")
    ap.add_argument("--quick", action="store_true", help="coarse push bisection (10 N s) and a 3 s timing run")
    ap.add_argument("--controller", default="{}",
                    help="JSON dict of BalanceController keyword arguments for the timing run (with --timing-only)")
    ap.add_argument("--cpu", type=int, default=None,
                    help="pin the process to this core (as a real-time control thread would be); default: not pinned")
    ap.add_argument("--timing-only", action="store_true", help="skip the push-recovery bisection")
    args = ap.parse_args(argv)
    if args.cpu is not None:
        if args.cpu not in os.sched_getaffinity(0):
            ap.error(f"--cpu: core {args.cpu} is not available to this process (available: {sorted(os.sched_getaffinity(0))})")
        os.sched_setaffinity(0, {args.cpu})
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    kwargs = json.loads(args.controller)
    if kwargs and not args.timing_only:
        ap.error("--controller: applies to the timing run only (the push table measures the scenarios' standing "
                 "controller, as `locoqp run push` does); add --timing-only")
    seconds = 3.0 if args.quick else args.seconds
    tol = 10.0 if args.quick else 1.0

    timing, pushes = {}, {}
    for name in args.robots:
        robot = Robot.load(name)
        print(f"[{name}] timing {seconds:g} s closed loop ...", flush=True)
        timing[name] = tick_times(robot, seconds, kwargs)
        pushes[name] = {}
        for d in ([] if args.timing_only else standing.PUSH_DIRECTIONS):
            t0 = time.perf_counter()
            impulse = standing.largest_recovered_impulse(robot, d, upper_Ns=PUSH_UPPER_NS, resolution_Ns=tol)
            pushes[name][d] = (impulse, impulse >= PUSH_UPPER_NS)
            print(f"[{name}] push from the {d}: {impulse:.1f} N s ({time.perf_counter() - t0:.0f} s)", flush=True)

    lines = ["# Whole-body QP controller benchmark", ""]
    lines += [f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
              f"controller options: `{json.dumps(kwargs)}`; "
              f"{'pinned to core %d' % args.cpu if args.cpu is not None else 'not pinned to a core'}.", ""]
    lines += ["## Time per control tick (C++ clock: model update + QP build + solve)", "",
              f"Closed loop in MuJoCo at 1 kHz, {seconds:g} s: standing with a {TIMING_PUSH_NS:g} N s push from the front "
              f"at t = {TIMING_PUSH_S:g} s. "
              "Goal: median <= 50 us, p99 <= 100 us.", "",
              "| robot | nv | QP size (n, n_eq, n_ineq) | median total (us) | p99 total (us) | max (us) | median model / build / solve (us) "
              "| p99 solve (us) | C++ replay median / p99 (us) | Python call median (us) | warm-start ticks | fallback ticks | stood |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in timing.items():
        robot = Robot.load(name)
        n = robot.nv + 7 * 8
        warm = np.mean(r["paths"] == "WarmStart")
        fb = int(np.sum(r["statuses"] != "Optimal"))
        lines.append(
            f"| {name} | {robot.nv} | ({n}, 30, {2 * robot.nu}) | {np.median(us(r['total'])):.1f} | {np.percentile(us(r['total']), 99):.1f} "
            f"| {us(r['total']).max():.0f} | {np.median(us(r['model'])):.1f} / {np.median(us(r['build'])):.1f} / {np.median(us(r['solve'])):.1f} "
            f"| {np.percentile(us(r['solve']), 99):.1f} | {np.median(us(r['replay'])):.1f} / {np.percentile(us(r['replay']), 99):.1f} "
            f"| {np.median(us(r['python'])):.1f} | {100 * warm:.2f} % | {fb} | {'yes' if r['stood'] else 'no'} |")
    lines += ["", "Solver paths per tick:", ""]
    for name, r in timing.items():
        vals, counts = np.unique(r["paths"], return_counts=True)
        lines.append(f"- {name}: " + ", ".join(f"{v} {c}" for v, c in zip(vals, counts))
                     + f"; active-set iterations max {int(r['iterations'].max())}")
    if args.timing_only:
        pushes = {}
    else:
        lines += ["", f"## Push recovery without a step (push of {PUSH_DURATION_S:g} s at the torso, bisection to {tol:g} N s)", "",
                  "Largest impulse (N s) recovered and settled (`locoqp.scenarios.standing.push_trial`); '>=' means the "
                  f"upper end of the search ({PUSH_UPPER_NS:g} N s) was recovered.", "",
                  "| robot | " + " | ".join(f"from the {d}" for d in standing.PUSH_DIRECTIONS) + " |",
                  "|---|" + "---|" * len(standing.PUSH_DIRECTIONS)]
    for name, res in pushes.items():
        lines.append(f"| {name} | " + " | ".join(("&ge; " if top else "") + f"{imp:.0f}" for imp, top in res.values()) + " |")
    (out / "bench_control.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))

    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    for name, r in timing.items():
        t = np.sort(us(r["total"]))
        axes[0].plot(t, np.linspace(0, 1, len(t)), label=f"{name} total")
        s = np.sort(us(r["solve"]))
        axes[0].plot(s, np.linspace(0, 1, len(s)), "--", label=f"{name} solve")
    axes[0].axvline(50, color="gray", lw=0.8)
    axes[0].axvline(100, color="gray", lw=0.8, ls=":")
    axes[0].set_xscale("log")
    axes[0].set_xlabel("time per tick (us)")
    axes[0].set_ylabel("fraction of ticks")
    axes[0].legend()
    axes[0].set_title("Control tick time (C++)")
    width = 0.8 / max(1, len(pushes))
    for k, (name, res) in enumerate(pushes.items()):
        axes[1].bar(np.arange(len(standing.PUSH_DIRECTIONS)) + k * width, [v[0] for v in res.values()], width, label=name)
    axes[1].set_xticks(np.arange(len(standing.PUSH_DIRECTIONS)) + width * (len(pushes) - 1) / 2)
    axes[1].set_xticklabels([f"from the {d}" for d in standing.PUSH_DIRECTIONS])
    axes[1].set_ylabel("largest recovered impulse (N s)")
    if pushes:
        axes[1].legend()
    axes[1].set_title(f"Push recovery ({PUSH_DURATION_S:g} s push at the torso)")
    fig.tight_layout()
    fig.savefig(out / "bench_control.png", dpi=120)
    print(f"wrote {out / 'bench_control.md'} and {out / 'bench_control.png'}")


if __name__ == "__main__":
    main()
