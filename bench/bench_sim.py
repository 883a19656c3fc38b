#!/usr/bin/env python3
"""Simulation speed: real-time factor of Talos and Atlas standing, on one core.

    python bench/bench_sim.py --out results/bench_sim [--seconds 5] [--robots talos atlas]

Writes ``bench_sim.md`` (table) and ``bench_sim.png`` (real-time factor per robot and loop part) into --out.

The loop is ``run_loop(plant, controller, seconds)``: every control period it reads ``plant.state()``,
calls ``controller(t, q, v) -> tau`` and steps the plant. A controller is any callable with that signature;
`pd_standing_controller` (joint PD to the nominal pose) is the default. To benchmark the whole-body QP,
pass another factory in `CONTROLLERS` (name -> factory(robot, plant) -> controller).
Measured per robot and controller: wall time per tick split into plant.step (MuJoCo), plant.state
(conversion to Pinocchio's conventions) and the controller; RTF = simulated time / wall time (> 1 is faster
than real time), for the plant alone and for the whole loop, and for the loop also against the process's
CPU time (less sensitive to other jobs on a shared machine).
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from locoqp.robots import Robot  # noqa: E402
from locoqp.simulation import Plant  # noqa: E402


def pd_standing_controller(robot, plant):
    kp, kd = robot.pd_gains()
    qn = robot.q_nominal[robot.actuated_q_indices].copy()
    iq, iv = robot.actuated_q_indices, robot.actuated_v_indices

    def controller(t, q, v):
        return kp * (qn - q[iq]) - kd * v[iv]

    return controller


def balance_controller(robot, plant):
    """The whole-body QP standing balance controller (locoqp.control.BalanceController)."""
    from locoqp.control import BalanceController

    return BalanceController(robot).step


def walking_controller(robot, plant):
    """The whole-body QP walking controller on the `walk` scenario's plan (6 steps), with measured contact."""
    from locoqp.scenarios import SCENARIOS, ScenarioOptions
    from locoqp.scenarios.walking import prepare_walk

    walk = prepare_walk(robot, SCENARIOS["walk"], ScenarioOptions(robot=robot.name, steps=6), plant)
    plant.reset(walk.q_initial)
    return walk.controller.step


CONTROLLERS = {"PD standing": pd_standing_controller, "QP standing": balance_controller,
               "QP walking": walking_controller}


def run_loop(plant, controller, seconds):
    """Run ``controller(t, q, v) -> tau`` in closed loop for `seconds` of simulated time.

    Returns wall times (s): {"total", "step" (plant.step), "state" (plant.state), "controller"}."""
    n = int(round(seconds / plant.control_dt))
    t_step = t_state = t_ctrl = 0.0
    clock = time.perf_counter
    t0 = clock()
    c0 = time.process_time()
    for _ in range(n):
        a = clock()
        q, v = plant.state()
        b = clock()
        tau = controller(plant.time, q, v)
        c = clock()
        plant.step(tau)
        d = clock()
        t_state += b - a
        t_ctrl += c - b
        t_step += d - c
    return {"total": clock() - t0, "cpu": time.process_time() - c0, "step": t_step, "state": t_state,
            "controller": t_ctrl}


def bench_robot(name, seconds, repeats):
    robot = Robot.load(name)
    rows = []
    for cname, factory in CONTROLLERS.items():
        best = None
        for _ in range(repeats):
            plant = Plant(robot, visual_meshes=False)
            ctrl = factory(robot, plant)
            w = run_loop(plant, ctrl, seconds)
            if best is None or w["total"] < best["total"]:
                best, z_end = w, plant.true_state()[0][2]
        ticks = seconds / plant.control_dt
        rows.append({"robot": name, "loop": cname, "sim_s": seconds, "wall_s": best["total"],
                     "rtf": seconds / best["total"], "rtf_plant": seconds / best["step"],
                     "rtf_cpu": seconds / best["cpu"],
                     "us_step": 1e6 * best["step"] / ticks, "us_state": 1e6 * best["state"] / ticks,
                     "us_ctrl": 1e6 * best["controller"] / ticks, "us_per_tick": 1e6 * best["total"] / ticks,
                     "base_z_end": z_end, "base_z_nominal": robot.q_nominal[2], "nv": robot.nv})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--robots", nargs="+", default=["talos", "atlas"])
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.robots:
        rows += bench_robot(name, args.seconds, args.repeats)
    import mujoco

    lines = [
        "# Simulation speed (one core)",
        "",
        f"MuJoCo {mujoco.__version__}, dt_sim = control_dt = 1 ms, implicitfast, flat ground, 4 contact spheres per foot; "
        f"{platform.processor() or platform.machine()}, Python {platform.python_version()}. "
        f"Best of {args.repeats} runs of {args.seconds:g} s simulated. RTF = simulated / wall time.",
        "",
        "| robot | nv | loop | us/tick: plant.step | plant.state | controller | total | RTF plant only | RTF loop | RTF loop (CPU time) | base z end / nominal (m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(f"| {r['robot']} | {r['nv']} | {r['loop']} | {r['us_step']:.1f} | {r['us_state']:.1f} | "
                     f"{r['us_ctrl']:.1f} | {r['us_per_tick']:.1f} | {r['rtf_plant']:.1f} | {r['rtf']:.1f} | {r['rtf_cpu']:.1f} | "
                     f"{r['base_z_end']:.3f} / {r['base_z_nominal']:.3f} |")
    lines += ["", "plant.step = MuJoCo (one 1 ms step) plus torque checks; plant.state = reading the state in "
              "Pinocchio's conventions; controller = the callback (PD: a joint PD in NumPy; QP: the whole-body controller through its Python API, walking including the plan sampling, support tracking and contact sensing in Python; the swing-foot task runs in C++ inside the controller's tick). "
              "RTF loop (CPU time): simulated time over the process's CPU time (the wall-time RTF drops when other jobs share the cores; this one much less)."]
    (args.out / "bench_sim.md").write_text("\n".join(lines) + "\n")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    bars = [("plant.step only", "rtf_plant", None)] + [(f"loop: {c}", "rtf", c) for c in CONTROLLERS]
    width = 0.8 / len(bars)
    loops = bars
    for k, (label, key, loop) in enumerate(bars):
        vals = [next(r[key] for r in rows if r["robot"] == n and (loop is None or r["loop"] == loop)) for n in args.robots]
        ax.bar(np.arange(len(args.robots)) + k * width, vals, width, label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.axhline(5.0, color="r", lw=0.8, ls=":", label="goal 5x")
    ax.set_xticks(np.arange(len(args.robots)) + 0.5 * width * (len(loops) - 1), args.robots)
    ax.set_ylabel("real-time factor")
    ax.set_title("MuJoCo plant, 1 kHz, one core")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "bench_sim.png", dpi=120)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
