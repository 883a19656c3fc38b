#!/usr/bin/env python3
"""Simulation loop speed: the scenario loop of `locoqp run` per tick against MuJoCo's bare mj_step, same run.

    python bench/bench_sim.py --out results/bench_sim [--seconds 5] [--repeats 3] [--robots talos atlas]
        [--loops "QP walking" ...]

Writes ``bench_sim.md`` (table) and ``bench_sim.png`` into --out.

Every row runs the scenario loop of ``locoqp run`` (`locoqp.scenarios.Scenario`, i.e.
``locoqp.scenarios.runner.run_loop``: state, one bulk contact read, fall check, controller, log row into
preallocated arrays, plant step; a walk's and a QP stand's ticks run in C++, see `locoqp.simulation.mujoco_loop`) and reports
the loop figures that ``locoqp run`` reports (its JSON's
``loop_time_us``, ``controller_call_time_us``, ``sim_step_time_us``), pooled over every tick of every
repeat: per tick the whole loop, the controller call, MuJoCo's own ``mj_step`` (timed inside
``Plant.step``), their medians' ratios, and the real-time factor. Loops: ``PD standing`` (a joint PD in
NumPy: the loop's own cost with a near-free controller), ``QP standing`` (the `stand` preset's
`BalanceController`: its ticks in C++), ``QP walking`` (the `walk` preset, 6 steps, with measured contact: its ticks in C++),
``QP walking, Python loop`` (the same walk in the runner's Python loop, for comparison). Each row by
wall time and by the thread's CPU time (``--clocks``); RTF is always simulated over wall time.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from locoqp.reports.metrics import _time_stats_us, loop_figures  # noqa: E402
from locoqp.scenarios import SCENARIOS, Scenario, ScenarioOptions  # noqa: E402
from locoqp.scenarios.runner import run_loop  # noqa: E402


class PdStanding:
    """Joint PD to the nominal pose (no QP): the loop's cost with a controller that costs nearly nothing."""

    last_info = None

    def __init__(self, robot):
        self.kp, self.kd = robot.pd_gains()
        self.iq, self.iv = robot.actuated_q_indices, robot.actuated_v_indices
        self.q_n = robot.q_nominal[self.iq].copy()
        self.lo, self.hi = np.asarray(robot.torque_lower), np.asarray(robot.torque_upper)
        self._refs = (np.zeros(3), np.zeros(2), (True, True))

    def step(self, t, q, v, contacts=None):
        return np.clip(self.kp * (self.q_n - q[self.iq]) - self.kd * v[self.iv], self.lo, self.hi)

    def references(self, t):
        return self._refs


def scenario(loop: str, robot: str, seconds: float) -> Scenario:
    if loop.startswith("QP walking"):
        return Scenario(SCENARIOS["walk"], ScenarioOptions(robot=robot, steps=6, duration_s=seconds)).prepare()
    s = Scenario(SCENARIOS["stand"], ScenarioOptions(robot=robot, duration_s=seconds)).prepare()
    if loop == "PD standing":
        s.controller = PdStanding(s.robot)
    return s


PYTHON_WALK = "QP walking, Python loop"
LOOPS = ("PD standing", "QP standing", "QP walking", PYTHON_WALK)


def run_once(loop, name, seconds, clock):
    """(log, fell, wall time s, simulated time s, final qpos) of one run of a row's loop. PYTHON_WALK: the same walk in the
    runner's Python loop (``run_loop(..., compiled=False)``), for comparison with the C++ ticks."""
    s = scenario(loop, name, seconds)
    if loop == PYTHON_WALK:
        out = run_loop(s.plant, s.robot, s.controller, s.duration_s, scenario="walk", log=s.new_log(), clock=clock,
                       compiled=False)
        return out.log, out.fell, out.wall_time_s, len(out.log) * s.plant.control_dt, s.plant.data.qpos.copy()
    result = s.run(clock=clock)
    return (result.log, result.metrics.fell, result.metrics.wall_time_s, result.metrics.sim_time_s,
            s.plant.data.qpos.copy())


CLOCKS = {"wall": time.perf_counter, "CPU": time.thread_time}


def bare_mj_step_s(loop, name, seconds, clock, log):
    """MuJoCo's mj_step alone on the run's own trajectory: a fresh plant of the same scenario (same start state)
    stepped with the run's logged torques and nothing else, each ``mujoco.mj_step`` timed by ``clock``. MuJoCo is
    deterministic, so this replays the run exactly (checked: the replay's final state equals the run's).
    Returns (per-step times (s), exact)."""
    s = scenario(loop, name, seconds)
    plant = s.plant
    m, d = plant.model, plant.data
    ids = plant.actuator_ids
    taus = log.arrays()["tau"]
    times = np.empty(len(taus))
    for k, tau in enumerate(taus):
        d.ctrl[ids] = tau
        t0 = clock()
        mujoco.mj_step(m, d, plant.n_substeps)
        times[k] = clock() - t0
    return times, plant


def bench_robot(name, seconds, repeats, clock_name, loops=LOOPS):
    rows = []
    for loop in loops:
        parts, fell, wall, sim, ran, bare, exact = [], False, 0.0, 0.0, set(), [], True
        for _ in range(repeats):
            log, fell_once, wall_s, sim_s, final_qpos = run_once(loop, name, seconds, CLOCKS[clock_name])
            parts.append(log.arrays())
            times, replay = bare_mj_step_s(loop, name, seconds, CLOCKS[clock_name], log)
            bare.append(times)
            exact &= bool(np.array_equal(replay.data.qpos, final_qpos))
            ran.add(log.loop)
            fell |= fell_once
            wall += wall_s
            sim += sim_s
        pooled = {k: np.concatenate([p[k] for p in parts]) for k in ("loop_time_s", "controller_time_s", "sim_step_time_s")}
        bare_s = np.concatenate(bare)
        rows.append({"robot": name, "loop": loop, "in": "/".join(sorted(ran)), "clock": clock_name,
                     "ticks": len(pooled["loop_time_s"]), "fell": fell, "bare_mj_step_us": _time_stats_us(bare_s),
                     "loop_to_bare": float(np.median(pooled["loop_time_s"]) / np.median(bare_s)), "replay_exact": exact,
                     "rtf": sim / wall if wall > 0 else float("nan"), **loop_figures(pooled)})
    return rows


def _stats(d):
    return f"{d['median']:.1f} / {d['p99']:.1f} / {d['max']:.0f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=pathlib.Path, required=True)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--robots", nargs="+", default=["talos", "atlas"])
    ap.add_argument("--loops", nargs="+", default=list(LOOPS), choices=list(LOOPS), help="the rows to run (default: all)")
    ap.add_argument("--clocks", nargs="+", default=list(CLOCKS), choices=list(CLOCKS),
                    help="per-tick timings by wall time (what a user waits) and by the thread's CPU time "
                         "(less disturbed by other jobs on a shared machine)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for clock_name in args.clocks:
        for name in args.robots:
            rows += bench_robot(name, args.seconds, args.repeats, clock_name, args.loops)
    lines = [
        "# Scenario loop speed (one core)",
        "",
        f"MuJoCo {mujoco.__version__}, dt_sim = control_dt = 1 ms, implicitfast; {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}. {args.repeats} runs of {args.seconds:g} s simulated per row, every tick pooled. "
        "Per tick, us: median / p99 / max. Ratios: of the medians, measured in the same runs.",
        "",
        "| clock | robot | loop | loop runs in | ticks | loop tick | controller call | mj_step in the loop | bare mj_step (replay) | loop / mj_step | loop / bare mj_step | (loop - controller) / mj_step | RTF | fell |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ratio = r["loop_to_sim_step_ratio"]
        lines.append(f"| {r['clock']} | {r['robot']} | {r['loop']} | {r['in']} | {r['ticks']} | {_stats(r['loop_time_us'])} | "
                     f"{_stats(r['controller_call_time_us'])} | {_stats(r['sim_step_time_us'])} | "
                     f"{_stats(r['bare_mj_step_us'])}{'' if r['replay_exact'] else ' (replay inexact)'} | {ratio['loop']:.2f} | "
                     f"{r['loop_to_bare']:.2f} | "
                     f"{ratio['loop_without_controller']:.2f} | {r['rtf']:.2f} | {'yes' if r['fell'] else 'no'} |")
    lines += ["", "loop tick = one whole tick of `locoqp run`'s loop; controller call = the controller's step and "
              "references as the loop calls them; mj_step = MuJoCo's own step (timed inside Plant.step, or around "
              "mj_step in the C++ loop); loop runs in = Python (locoqp.scenarios.runner) or C++ (its walking ticks "
              "in locoqp._mujoco_loop: same tick, same figures); bare mj_step (replay) = MuJoCo's mj_step alone, called from "
              "Python on a fresh plant replaying the run's torques (the same trajectory, checked exactly), nothing "
              "else between steps."]
    (args.out / "bench_sim.md").write_text("\n".join(lines) + "\n")

    fig = Figure(figsize=(7, 3.5))
    ax = fig.subplots()
    width = 0.8 / len(args.loops)
    for k, loop in enumerate(args.loops):
        vals = [next(r["loop_to_sim_step_ratio"]["loop"] for r in rows
                     if r["robot"] == n and r["loop"] == loop and r["clock"] == args.clocks[-1]) for n in args.robots]
        ax.bar(np.arange(len(args.robots)) + k * width, vals, width, label=loop)
    ax.axhline(2.0, color="r", lw=0.8, ls=":", label="target 2x")
    ax.set_xticks(np.arange(len(args.robots)) + 0.5 * width * (len(args.loops) - 1), args.robots)
    ax.set_ylabel(f"loop tick / mj_step ({args.clocks[-1]})")
    ax.set_title("Scenario loop per tick, against MuJoCo's mj_step")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "bench_sim.png", dpi=120)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
