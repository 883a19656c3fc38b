"""Stair benchmark: the highest single riser each robot walks up and down, found by bisection.

    python bench/bench_stairs.py --out bench/results/stairs [--robots talos,atlas] [--max-rise 0.3] [--tol 0.005]
        [--check-step 0.025]
    python bench/bench_stairs.py --layouts --rises 0.15,0.2 --out bench/results/stairs_layouts [--robots talos,atlas]

One riser at x = 0.3 m ahead of the start: up, the robot starts on the ground and walks to a goal 0.7 m
ahead on the higher level; down, it starts on a platform of that height and walks off its edge to the
same goal on the ground. The robot config's step-height limit ([walking] max_step_height) is lifted for
the search, so the limit found is the controller's and the hardware's, not the config's. A riser counts
as walked when the robot does not fall, completes every planned step and both soles end on the goal
level within 1 cm. Each row also reports the peak knee torque against its limit (the joint that limits
Atlas on stairs). Writes stairs.md and stairs.json; prints the table.

With ``--layouts``: no bisection; each riser of ``--rises``, up and down, in the 9 layouts of LAYOUTS (the riser
0.28, 0.30, 0.32 m ahead x the goal 0.65, 0.70, 0.75 m), counted walked per robot and direction (same criterion);
the failures are listed with their layout and cause. Writes stairs_layouts.md and stairs_layouts.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import locoqp.solver  # noqa: F401  (before locoqp.control)
from locoqp.planning.footsteps import StepLimits
from locoqp.robots import Robot
from locoqp.scenarios import walking as W
from locoqp.simulation import Plant
from locoqp.simulation.terrain import Box, Terrain

RISER_X_M = 0.3
GOAL_X_M = 0.7
LAYOUTS = [(rx, gx) for rx in (0.28, 0.30, 0.32) for gx in (0.65, 0.70, 0.75)]  # (riser x, goal x), m


def stair_terrain(rise_m: float, down: bool, riser_x_m: float = RISER_X_M) -> Terrain:
    """One riser at x = riser_x_m: a step up onto a 1.3 m tread, or the edge of a 1.8 m platform (down)."""
    if down:
        return Terrain([Box((riser_x_m - 0.9, 0.0, 0.5 * rise_m), (1.8, 1.5, rise_m))])
    return Terrain.stairs(start_x=riser_x_m, n_steps=1, rise_m=rise_m, run_m=0.3, landing_m=1.0, descend=False)


def knee_joints(robot) -> list:
    return [i for i, n in enumerate(robot.actuated_joint_names) if "kny" in n or "knee" in n or "leg_left_4" in n
            or "leg_right_4" in n]


def walk_stair(robot, rise_m: float, down: bool, riser_x_m: float = RISER_X_M, goal_x_m: float = GOAL_X_M,
               **limit_overrides) -> dict:
    """One closed-loop walk over one riser at ``riser_x_m`` to a goal at ``goal_x_m`` (see the module doc); a dict
    of what happened."""
    terrain = stair_terrain(rise_m, down, riser_x_m)
    limits = StepLimits.from_robot(robot, max_step_up_m=max(rise_m, 1e-3) + 1e-6,
                                   max_step_down_m=max(rise_m, 1e-3) + 1e-6, **limit_overrides)
    t0 = time.perf_counter()
    try:
        fp, _ = W.plan_footsteps(robot, "goal", goal=(goal_x_m, 0.0, 0.0), height_fn=terrain.height, limits=limits)
        plan = W.build_plan(robot, fp, height_fn=terrain.height)
    except Exception as e:  # a walk that cannot be planned is a failure with its reason
        return {"rise_m": rise_m, "riser_x_m": riser_x_m, "goal_x_m": goal_x_m, "ok": False, "error": f"{type(e).__name__}: {e}"[:200]}
    plant = Plant(robot, terrain=terrain, visual_meshes=False)
    fl, fr = fp.final_left, fp.final_right
    m = 0.5 * (fl.position + fr.position)
    run = W.run_walk(robot, plan, plant, goal=(m[0], m[1], 0.0), scenario="stair")
    s = run.summary
    tau = run.outcome.log.arrays()["tau"]
    kn = knee_joints(robot)
    lo, hi = np.asarray(robot.torque_lower)[kn], np.asarray(robot.torque_upper)[kn]
    z_goal = 0.0 if down else rise_m
    z = [float(run.controller.true_sole(side)[0][2]) for side in ("left", "right")]
    ok = (not run.outcome.fell and s["steps_completed"] == s["steps_planned"]
          and all(abs(zi - z_goal) < 0.01 for zi in z))
    return {
        "rise_m": rise_m, "riser_x_m": riser_x_m, "goal_x_m": goal_x_m, "ok": bool(ok), "fell": bool(run.outcome.fell), "fall_time_s": run.outcome.fall_time_s,
        "steps": f"{s['steps_completed']}/{s['steps_planned']}", "goal_error_m": s["goal_error_m"],
        "knee_tau_min_Nm": float(tau[:, kn].min()) if len(tau) else None,
        "knee_tau_max_Nm": float(tau[:, kn].max()) if len(tau) else None,
        "knee_limits_Nm": [float(lo.min()), float(hi.max())],
        "knee_saturated_ticks": int(np.sum((tau[:, kn] <= lo + 1e-2) | (tau[:, kn] >= hi - 1e-2))) if len(tau) else 0,
        "wall_s": time.perf_counter() - t0,
    }


def highest(robot, down: bool, max_rise_m: float, tol_m: float, check_step_m: float = 0.025, log=print) -> tuple:
    """(highest riser walked (m) or 0, every run) by bisection between 0 and max_rise_m, starting at 10 cm,
    then every ``check_step_m`` below it not yet walked (bisection assumes that every lower riser is walked
    too; a failure below the result is reported with its run)."""
    runs = []
    lo, hi = 0.0, max_rise_m
    rise = min(0.1, max_rise_m)
    while hi - lo > tol_m:
        r = walk_stair(robot, rise, down)
        runs.append(r)
        log(f"  {robot.name} {'down' if down else 'up'} {rise * 100:.1f} cm: "
            + ("ok" if r["ok"] else f"failed ({r.get('error') or ('fell at %.2f s' % r['fall_time_s'] if r['fell'] else r['steps'])})"))
        if r["ok"]:
            lo = rise
        else:
            hi = rise
        rise = 0.5 * (lo + hi)
    done = {round(r["rise_m"], 6) for r in runs}
    for rise in np.arange(check_step_m, lo, check_step_m):
        if round(float(rise), 6) in done:
            continue
        r = walk_stair(robot, float(rise), down)
        runs.append(r)
        log(f"  {robot.name} {'down' if down else 'up'} {rise * 100:.1f} cm (check below): " + ("ok" if r["ok"] else "FAILED"))
    return lo, runs


def write_report(stem: Path, title: str, note: str, lines: list, results) -> None:
    """stem.md (title, where and when it was measured, ``note``, the table ``lines``) and stem.json; prints the md."""
    md = [f"# {title}", "", f"Measured {time.strftime('%Y-%m-%d')} on {platform.node()} (Python "
          f"{platform.python_version()}), {note}", "", *lines, ""]
    stem.with_suffix(".md").write_text("\n".join(md))
    stem.with_suffix(".json").write_text(json.dumps(results, indent=1, default=str) + "\n")
    print("\n".join(md))


def failure_text(r: dict) -> str:
    """Why a run did not walk, in a few words."""
    if r["ok"]:
        return "ok"
    return r.get("error") or (f"fell at {r['fall_time_s']:.2f} s" if r["fell"] else f"{r['steps']} steps")


def layouts_table(robots, rises, directions=("up", "down"), log=print) -> tuple:
    """(markdown lines, results): each riser up and down in every layout of LAYOUTS (see the module doc)."""
    lines = ["| robot | direction | riser | layouts walked | failures (riser x, goal x: cause) |", "|---|---|---|---|---|"]
    results = {}
    for name in robots:
        robot = Robot.load(name)
        for d in directions:
            down = d == "down"
            for rise in rises:
                runs = []
                for rx, gx in LAYOUTS:
                    r = walk_stair(robot, rise, down, rx, gx)
                    runs.append(r)
                    log(f"  {name} {d} {rise * 100:.1f} cm, riser {rx:.2f} m, goal {gx:.2f} m: {failure_text(r)}")
                results[f"{name} {d} {rise:.3f}"] = runs
                bad = [f"{r['riser_x_m']:.2f}, {r['goal_x_m']:.2f}: {failure_text(r)[:60]}" for r in runs if not r["ok"]]
                lines.append(f"| {name} | {d} | {rise * 100:.1f} cm | {sum(r['ok'] for r in runs)} of {len(runs)} "
                             f"| {'; '.join(bad) or '-'} |")
    return lines, results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench/results/stairs")
    ap.add_argument("--robots", default="talos,atlas")
    ap.add_argument("--max-rise", type=float, default=0.3, help="upper end of the search (m)")
    ap.add_argument("--tol", type=float, default=0.005, help="bisection tolerance (m)")
    ap.add_argument("--check-step", type=float, default=0.025,
                    help="the risers below the highest walked that are also walked, every CHECK_STEP m")
    ap.add_argument("--layouts", action="store_true", help="count the 9 layouts walked at each of --rises instead")
    ap.add_argument("--rises", default="0.15,0.2", help="risers (m) of --layouts, comma-separated")
    ap.add_argument("--directions", default="up,down", help="directions: up, down or both")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.layouts:
        rises = [float(x) for x in args.rises.split(",")]
        lines, results = layouts_table(args.robots.split(","), rises, args.directions.split(","))
        write_report(out / "stairs_layouts", "Stair benchmark: one riser in 9 layouts",
                     f"{len(LAYOUTS)} layouts (riser x {sorted({a for a, _ in LAYOUTS})} m, goal x "
                     f"{sorted({b for _, b in LAYOUTS})} m), {time.perf_counter() - t0:.0f} s wall in all.", lines, results)
        return
    results = {}
    lines = ["| robot | direction | highest riser walked | first failure above it | failures below it "
             "| knee torque at the highest (min / max, limits) |",
             "|---|---|---|---|---|---|"]
    for name in args.robots.split(","):
        robot = Robot.load(name)
        for down in [d == "down" for d in args.directions.split(",")]:
            best, runs = highest(robot, down, args.max_rise, args.tol, args.check_step)
            results[f"{name} {'down' if down else 'up'}"] = {"highest_m": best, "runs": runs}
            good = [r for r in runs if r["ok"] and r["rise_m"] == best]
            bad = sorted((r for r in runs if not r["ok"] and r["rise_m"] > best), key=lambda r: r["rise_m"])
            fail = "-" if not bad else (f"{bad[0]['rise_m'] * 100:.1f} cm: "
                                        + (bad[0].get("error") or ("fell" if bad[0]["fell"] else bad[0]["steps"]))[:80])
            kt = "-" if not good else (f"{good[0]['knee_tau_min_Nm']:.0f} / {good[0]['knee_tau_max_Nm']:.0f} N m "
                                       f"({good[0]['knee_limits_Nm'][0]:.0f} / {good[0]['knee_limits_Nm'][1]:.0f})")
            below = ", ".join(f"{r['rise_m'] * 100:.1f} cm" for r in runs if not r["ok"] and r["rise_m"] < best) or "none"
            lines.append(f"| {name} | {'down' if down else 'up'} | {best * 100:.1f} cm | {fail} | {below} | {kt} |")
    write_report(out / "stairs", "Stair benchmark: highest single riser",
                 f"bisection to {args.tol * 100:.1f} cm between 0 and {args.max_rise * 100:.0f} cm (every "
                 f"{args.check_step * 100:.1f} cm below the highest walked too), "
                 f"{time.perf_counter() - t0:.0f} s wall in all.", lines, results)


if __name__ == "__main__":
    main()
