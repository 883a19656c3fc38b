"""Speed benchmark: the fastest straight walk each robot sustains for 20 steps on flat ground, found by bisection.

    python bench/bench_speed.py --out bench/results/speed [--robots talos,atlas] [--steps 20] [--tol 0.02]

A speed v is *walked* when at least one gait setting within the robot's limits walks ``--steps`` steps at v in
MuJoCo (closed loop, the `walk` scenario's plan and controller) without a fall, every planned step landing. The
settings tried at v, in order: step length s = f x 0.95 x max_step_length for f in ``--step-fractions`` (longest
first), step period T = s / v, single / double support in the config's ratio
(`locoqp.scenarios.walking.straight_limits`); a setting whose single support falls below the robot's floor
(`min_single_support_s`, one pendulum time constant) is out of the robot's limits and not tried. Bisection on v
between ``--v-lo`` and ``--v-hi`` to ``--tol``, then a check of every ``--check-step`` below the result (bisection
assumes that every slower speed is walked too; a failure below it is reported).

Per robot: the fastest speed walked and its setting, the measured sustained speed (the true sole positions at
touch-down: forward distance from the 3rd to the 3rd-last step over the time between their touch-downs),
the first failure above it (fell at t, or steps landed). Writes speed.md and speed.json; prints the table.
The command line walks the same gait: ``locoqp run walk --robot R --steps 20 --speed V`` (its default step
length is the 0.95 x max_step_length of f = 1).
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import locoqp.solver  # noqa: F401  (before locoqp.control)
from locoqp.robots import Robot
from locoqp.scenarios import walking as W
from locoqp.simulation import Plant

from bench_stairs import write_report  # noqa: E402  (bench/ is the script's directory)


def sustained_speed_mps(records) -> float | None:
    """Forward speed (m/s) between the 3rd and the 3rd-last landed step: true sole x at settle over the time
    between their measured touch-downs (None with fewer than 6 landed steps)."""
    done = [r for r in records if r.completed and r.t_touchdown_s is not None]
    if len(done) < 6:
        return None
    a, b = done[2], done[-3]
    return float((b.landed[0] - a.landed[0]) / (b.t_touchdown_s - a.t_touchdown_s))


def walk_straight(robot, speed_mps: float, step_length_m: float, steps: int) -> dict:
    """One closed-loop straight walk of ``steps`` steps of ``step_length_m`` at ``speed_mps``; a dict of what happened."""
    row = {"speed_mps": speed_mps, "step_length_m": step_length_m}
    try:
        L = W.straight_limits(robot, speed_mps, step_length_m=step_length_m)
    except W.WalkingScenarioError as e:
        return {**row, "ok": False, "out_of_limits": True, "error": str(e)[:200]}
    row.update(single_support_s=L.single_support_s, double_support_s=L.double_support_s)
    t0 = time.perf_counter()
    try:
        fp, goal = W.plan_footsteps(robot, "straight", steps=steps, speed_mps=speed_mps, limits=L)
        plan = W.build_plan(robot, fp)
    except Exception as e:  # a walk that cannot be planned is a failure with its reason
        return {**row, "ok": False, "error": f"{type(e).__name__}: {e}"[:200]}
    run = W.run_walk(robot, plan, Plant(robot, visual_meshes=False), goal=goal, scenario="speed")
    s = run.summary
    ok = not run.outcome.fell and s["steps_completed"] == s["steps_planned"]
    return {**row, "ok": bool(ok), "fell": bool(run.outcome.fell), "fall_time_s": run.outcome.fall_time_s,
            "steps": f"{s['steps_completed']}/{s['steps_planned']}", "goal_error_m": s["goal_error_m"],
            "sustained_speed_mps": sustained_speed_mps(run.controller.records), "wall_s": time.perf_counter() - t0}


def walk_speed(robot, speed_mps: float, steps: int, fractions, log=print) -> tuple:
    """(walked, runs) at one speed: the settings of the module doc in order, until one walks."""
    runs = []
    s_max = 0.95 * robot.walking.max_step_length
    for f in fractions:
        r = walk_straight(robot, speed_mps, f * s_max, steps)
        if r.get("out_of_limits"):
            continue
        runs.append(r)
        log(f"  {robot.name} {speed_mps:.3f} m/s, steps {f * s_max:.3f} m, T {f * s_max / speed_mps:.3f} s: "
            + ("ok" if r["ok"] else (r.get("error") or (f"fell at {r['fall_time_s']:.2f} s" if r["fell"] else r["steps"]))))
        if r["ok"]:
            return True, runs
    return False, runs


def fastest(robot, steps: int, v_lo: float, v_hi: float, tol: float, fractions, check_step: float, log=print):
    """(fastest speed walked or None, its run, every run) by bisection (see the module doc)."""
    runs, best = [], None
    ok, rs = walk_speed(robot, v_lo, steps, fractions, log)
    runs += rs
    if not ok:
        return None, None, runs
    best = rs[-1]
    lo, hi = v_lo, v_hi
    while hi - lo > tol:
        v = 0.5 * (lo + hi)
        ok, rs = walk_speed(robot, v, steps, fractions, log)
        runs += rs
        if ok:
            lo, best = v, rs[-1]
        else:
            hi = v
    done = {round(r["speed_mps"], 6) for r in runs if r["ok"]}
    for v in np.arange(check_step, lo, check_step):
        if v < v_lo or round(float(v), 6) in done:
            continue
        ok, rs = walk_speed(robot, float(v), steps, fractions, log)
        for r in rs:
            r["check_below"] = True
        runs += rs
    return lo, best, runs


HEADER = ("| robot | fastest speed walked | setting (step length, period, single / double support) "
          "| measured sustained speed | goal error | first failure above it | failures below it | runs |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench/results/speed")
    ap.add_argument("--robots", default="talos,atlas")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--v-lo", type=float, default=0.3, help="lower end of the search (m/s), must be walked")
    ap.add_argument("--v-hi", type=float, default=1.5, help="upper end of the search (m/s)")
    ap.add_argument("--tol", type=float, default=0.02, help="bisection tolerance (m/s)")
    ap.add_argument("--step-fractions", default="1.0,0.85,0.7", help="step lengths tried, x 0.95 max_step_length")
    ap.add_argument("--check-step", type=float, default=0.1, help="speeds below the result checked every (m/s)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    fractions = [float(f) for f in args.step_fractions.split(",")]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results, lines = {}, [HEADER, "|" + "---|" * HEADER.count(" | ") + "---|"]
    for robot in map(Robot.load, args.robots.split(",")):
        name = robot.name
        v, best, runs = fastest(robot, args.steps, args.v_lo, args.v_hi, args.tol, fractions, args.check_step)
        results[name] = {"fastest_mps": v, "best": best, "runs": runs}
        if v is None:
            lines.append(f"| {name} | none (not even {args.v_lo} m/s) | - | - | - | - | - | {len(runs)} |")
            continue
        bad = sorted((r for r in runs if not r["ok"] and r["speed_mps"] > v), key=lambda r: r["speed_mps"])
        fail = "-" if not bad else (f"{bad[0]['speed_mps']:.3f} m/s: "
                                    + (bad[0].get("error") or (f"fell at {bad[0]['fall_time_s']:.2f} s"
                                                               if bad[0]["fell"] else bad[0]["steps"]))[:80])
        below = sorted({round(r["speed_mps"], 3) for r in runs if r.get("check_below") and not r["ok"]}
                       - {round(r["speed_mps"], 3) for r in runs if r.get("check_below") and r["ok"]})
        setting = (f"{best['step_length_m']:.3f} m, {best['step_length_m'] / v:.3f} s, "
                   f"{best['single_support_s']:.3f} / {best['double_support_s']:.3f} s")
        vs = best["sustained_speed_mps"]
        lines.append(f"| {name} | {v:.3f} m/s ({best['steps']} steps) | {setting} | "
                     f"{'-' if vs is None else f'{vs:.3f} m/s'} | {best['goal_error_m']:.3f} m | {fail} | "
                     f"{', '.join(f'{b:g} m/s' for b in below) or 'none'} | {len(runs)} |")
    write_report(out / "speed", "Speed benchmark: fastest sustained straight walk",
                 f"{args.steps} steps on flat ground, bisection to {args.tol} m/s between {args.v_lo} and {args.v_hi} m/s, "
                 f"step lengths {args.step_fractions} x 0.95 max_step_length, {time.perf_counter() - t0:.0f} s wall in all.",
                 lines, results)


if __name__ == "__main__":
    main()
