"""The recovery re-plan's latency: the C++ `RecoveryPlanner::replan` (capture-point step, ZMP reference, closed-form
TVLQR, swing table, posture table, packed into a WalkingPlanTable), on states where the walking tick re-planned.

For each robot, closed-loop runs in MuJoCo through the Python API: a standing push (the stepping standing
controller; again with the nominal hold posture, ``fit_hold_posture`` off, for the cost of fitting it to the staggered
stance, recovery_planner.hpp) and a push while walking at 0.3 m/s; at every tick that re-planned, the state (t, q, v) and the plan
the tick followed before are kept. Each kept state is then re-planned ``--repeats`` times by
``RecoveryPlanner.time_replan`` (timed in C++ with the steady clock around replan() alone: no Python inside; and
the thread's CPU time, which a preempted call does not accrue),
pinned to one CPU when ``--cpu`` is given. Every call counts. Also reported: the tick's own figure
``WalkingTickReport.time_replan_s`` (the trigger check and the re-plan, as the closed loop ran them).

    PYTHONPATH=python python bench/bench_stepping.py [--robots talos,atlas] [--repeats 500] [--cpu 1] [--json FILE]

Prints median / p99 / max (us) per robot and kind; target: re-plan <= 2 ms. The re-plan allocates (the new
table, the ZMP plan's segments): it is an event, not every tick (docs/realtime.md).
"""

from __future__ import annotations

import argparse
import json
import math
import os

import numpy as np

from locoqp.robots import Robot
from locoqp.scenarios import SCENARIOS, ScenarioOptions, standing, walking
from locoqp.scenarios.pushes import PushSpec
from locoqp.scenarios.runner import run_loop
from locoqp.simulation import Plant, make_plant
from locoqp.simulation.disturbances import Push


def stats_us(seconds) -> dict:
    us = np.asarray(seconds, dtype=float) * 1e6
    return {"n": int(us.size), "median": float(np.median(us)), "p99": float(np.percentile(us, 99)),
            "max": float(np.max(us)), "over_2ms": int(np.sum(us > 2000.0))}


def collect(plant, robot, ctrl, core, duration_s: float) -> tuple:
    """Run closed loop; returns ([(t, q, v, table before)], [tick re-plan times (s)]) of the ticks that re-planned."""
    states, tick_times = [], []
    prev = {"table": core.plan_table}

    def on_tick(t, q, v, tau, contacts):
        r = core.report
        if r.replanned:
            states.append((float(t), np.array(q), np.array(v), prev["table"]))
            tick_times.append(r.time_replan_s)
        prev["table"] = core.plan_table
        return False

    run_loop(plant, robot, ctrl, duration_s, scenario="bench-stepping", on_tick=on_tick)
    return states, tick_times


def standing_states(robot, impulse_Ns: float, **overrides):
    push = PushSpec.named("back", impulse_Ns, 0.5)
    plant = make_plant(robot, "mujoco", disturbances=[push.disturbance(robot)], visual_meshes=False)
    plant.reset(robot.q_nominal)
    ctrl = standing.SteppingStandingController(robot, **overrides)
    return ctrl.ctrl.recovery_planner, collect(plant, robot, ctrl, ctrl.ctrl.core, 3.0)


def walking_states(robot, impulse_Ns: float):
    plant = Plant(robot, visual_meshes=False)
    walk = walking.prepare_walk(robot, SCENARIOS["walk"], ScenarioOptions(robot=robot.name, steps=6, speed_mps=0.3),
                                plant, stepping=True)
    plant.reset(walk.q_initial, preload=True)
    s = walk.plan.footsteps.steps
    t_push = s[2].t_liftoff_s + 0.25 * (s[4].t_liftoff_s - s[2].t_liftoff_s)
    f = impulse_Ns / 0.1
    plant.add_disturbance(Push(force_N=(0.0, f, 0.0), body=robot.links.get("torso", robot.root_link),
                               start_s=t_push, duration_s=0.1))
    core = walk.controller.ctrl.core
    return walk.controller.ctrl.recovery_planner, collect(plant, robot, walk.controller, core, t_push + 2.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="talos,atlas")
    ap.add_argument("--repeats", type=int, default=500)
    ap.add_argument("--cpu", type=int, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})
    impulses = {"talos": (45.0, 25.0), "atlas": (100.0, 40.0)}
    out = {}
    print("| robot | kind | re-plans | calls | replan() median us | p99 us | max us | calls > 2 ms | "
          "thread CPU median / p99 / max us | tick (check + re-plan) median us | max us |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in args.robots.split(","):
        robot = Robot.load(name)
        stand_Ns, walk_Ns = impulses.get(name, (40.0, 25.0))
        runs = (("standing", lambda: standing_states(robot, stand_Ns)),
                # the same push with the nominal hold posture: what fitting it to the staggered stance costs
                ("standing, hold not fitted", lambda: standing_states(robot, stand_Ns, fit_hold_posture=False)),
                ("walking", lambda: walking_states(robot, walk_Ns)))
        for kind, run in runs:
            planner, (states, tick_times) = run()
            if not states:
                print(f"| {name} | {kind} | 0 | - | - | - | - | - | - | - | - |")
                continue
            times = np.vstack([planner.time_replan(table, t, q, v, args.repeats) for t, q, v, table in states])
            a, c, b = stats_us(times[:, 0]), stats_us(times[:, 1]), stats_us(tick_times)
            out[f"{name}/{kind}"] = {"replan_us": a, "replan_cpu_us": c, "tick_replan_us": b}
            print(f"| {name} | {kind} | {len(states)} | {a['n']} | {a['median']:.1f} | {a['p99']:.1f} | {a['max']:.1f} | "
                  f"{a['over_2ms']} | {c['median']:.1f} / {c['p99']:.1f} / {c['max']:.1f} | {b['median']:.1f} | "
                  f"{b['max']:.1f} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    worst = max((v["replan_us"]["max"] for v in out.values()), default=math.nan)
    print(f"worst replan() call: {worst:.1f} us (target <= 2000 us)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
