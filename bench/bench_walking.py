"""Walking benchmark: the scenario suite per robot, closed loop in MuJoCo, one row per run.

    python bench/bench_walking.py --out bench/results/walking [--robots talos,atlas] [--quick]

Rows: straight 20 steps at the fastest speed the robot sustains (bisection over speed, `bench_speed.fastest`, with
the command line's step length: 0.95 x max_step_length, the timing shortened down to the single-support floor), turn in place + curve, curve to a goal, side steps, stairs (10 cm up and down),
the highest single stair climbed, rough ground (the preset, then 16 terrain seeds), 10 kg payload at the left
hand, a dragged hose (3 m, 6 kg, 8 links, from the back of the pelvis), mud, noisy estimates.
Each row: fell, distance, steps completed / planned, goal error, ZMP and COM tracking RMS, per-tick QP
solve time (median / p99 / max), warm-start fraction, fallback count (ProxQP) and safe-fallback ticks.
Writes walking.md, walking.png and the run figures of the fast straight walk (<robot>_straight/).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from locoqp.reports.plots import write_plots
from locoqp.robots import Robot
from locoqp.scenarios import SCENARIOS, ScenarioOptions, run_spec
from locoqp.simulation.terrain import Terrain

from bench_speed import fastest  # noqa: E402  (bench/ is the script's directory)


def _stair(rise_m: float):
    def make(seed: int):
        return Terrain.stairs(start_x=0.3, n_steps=1, rise_m=rise_m, run_m=0.3, landing_m=1.0, descend=False)

    return make


def _run(robot: str, spec, options=None):
    options = options or ScenarioOptions(robot=robot)
    t0 = time.perf_counter()
    try:
        res = run_spec(spec, options)
    except Exception as e:  # a walk that cannot be planned is a row too
        return {"error": f"{type(e).__name__}: {e}"[:160]}
    m = res.metrics.to_dict()
    m["bench_wall_s"] = time.perf_counter() - t0
    m["_log"] = res.log
    return m


def fastest_straight(robot: str, quick: bool, log=print):
    """Fastest speed (m/s) walked for 20 steps (6 with ``quick``) by `bench_speed.fastest`, and the metrics of
    that walk as a scenario run (the `walk` scenario with --steps and --speed, as a user runs it)."""
    steps = 6 if quick else 20
    v, _, _ = fastest(Robot.load(robot), steps, 0.3, 1.5, 0.1 if quick else 0.02, (1.0,), 10.0, log)
    if v is None:
        return None, None
    return v, _run(robot, SCENARIOS["walk"], ScenarioOptions(robot=robot, steps=steps, speed_mps=v))


ROUGH_SEEDS = 16  # terrain seeds of the rough-ground row


def suite(robot: str, quick: bool, log=print):
    rows = []
    v, m = fastest_straight(robot, quick, log)
    rows.append((f"straight {6 if quick else 20} steps at {f'{v:.3f}' if v else '-'} m/s (the fastest walked)", m))
    walk = SCENARIOS["walk"]
    variants = [
        ("turn in place + curve to (1.0, 0.5, 0.8)", SCENARIOS["turn"], None),
        ("curve to (2.0, 1.0, 1.0)", dataclasses.replace(walk, name="curve", route="goal", goal=(2.0, 1.0, 1.0)), None),
        ("side steps to (0, 0.5, 0)", dataclasses.replace(walk, name="side", route="goal", goal=(0.0, 0.5, 0.0)), None),
        ("stairs 2 x 10 cm up and down", SCENARIOS["stairs"], None),
    ]
    if not quick:
        variants += [
            ("rough ground (3 cm)", SCENARIOS["rough"], None),
            ("10 kg payload, left hand", SCENARIOS["payload"], None),
            ("dragged hose (3 m, 6 kg, 8 links)", SCENARIOS["hose"], None),
            ("mud (drag below 0.3 m)", SCENARIOS["mud"], None),
            ("noisy estimates", SCENARIOS["noisy"], None),
        ]
    for label, spec, opts in variants:
        log(f"  {robot}: {label}")
        rows.append((label, _run(robot, spec, opts or ScenarioOptions(robot=robot))))
    if not quick:  # rough ground over more terrain seeds than the preset's (seed 0, the row above)
        walked, fell = [], []
        for seed in range(ROUGH_SEEDS):
            m = _run(robot, SCENARIOS["rough"], ScenarioOptions(robot=robot, seed=seed))
            good = "error" not in m and not m["fell"] and m["steps_completed"] == m["steps_planned"]
            (walked if good else fell).append(seed)
            log(f"  {robot}: rough ground, seed {seed}: {'ok' if good else 'failed'}")
        rows.append((f"rough ground (3 cm), seeds 0-{ROUGH_SEEDS - 1}: {len(walked)} of {ROUGH_SEEDS} walked"
                     + (f" (failed: seeds {', '.join(map(str, fell))})" if fell else ""), None))
    # highest single stair climbed
    best = None
    for rise in ([0.05, 0.1] if quick else [0.05, 0.075, 0.1, 0.125, 0.15]):
        spec = dataclasses.replace(walk, name="stair", terrain=_stair(rise), route="goal", goal=(0.7, 0.0, 0.0))
        m = _run(robot, spec)
        good = "error" not in m and not m["fell"] and m["steps_completed"] == m["steps_planned"]
        log(f"  {robot}: one stair of {rise * 100:.1f} cm: {'ok' if good else 'failed'}")
        if not good:
            if best is None:
                best = (rise, m)
            break
        best = (rise, m)
    if best is not None:
        rows.append((f"highest single stair: {best[0] * 100:.1f} cm" + ("" if not best[1].get("fell") else " (fell)"), best[1]))
    return rows, v


def _fmt(x, nd=3):
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{x:.{nd}f}" if isinstance(x, float) else str(x)


def table(results) -> str:
    head = ("| robot | scenario | fell | distance m | steps | goal err m | ZMP RMS m | COM RMS m | solve us median / p99 / max "
            "| warm start | fallback / safe |")
    lines = [head, "|" + "|".join(["---"] * 11) + "|"]
    for robot, rows in results.items():
        for label, m in rows:
            if m is None:
                lines.append(f"| {robot} | {label} | - | - | - | - | - | - | - | - | - |")
                continue
            if "error" in m:
                lines.append(f"| {robot} | {label} | not planned: {m['error']} | | | | | | | | |")
                continue
            st = m["solve_time_us"]
            lines.append(
                f"| {robot} | {label} | {_fmt(m['fell'])} | {_fmt(m['distance_m'], 2)} | {m['steps_completed']} / {m['steps_planned']} "
                f"| {_fmt(m['goal_error_m'])} | {_fmt(m['zmp_tracking_rms_m'])} | {_fmt(m['com_tracking_rms_m'])} "
                f"| {_fmt(st['median'], 0)} / {_fmt(st['p99'], 0)} / {_fmt(st['max'], 0)} "
                f"| {m['warm_start_fraction'] * 100:.1f} % | {m['fallback_count']} / {m['safe_fallback_count']} |")
    return "\n".join(lines)


def figure(results, path):
    fig = Figure(figsize=(11, 3.6 * len(results)))
    axes = fig.subplots(len(results), 1, squeeze=False)
    for ax, (robot, rows) in zip(axes[:, 0], results.items()):
        labels, med, p99, fell = [], [], [], []
        for label, m in rows:
            if not m or "error" in m:
                continue
            labels.append(label.split(" (")[0][:28])
            med.append(m["solve_time_us"]["median"])
            p99.append(m["solve_time_us"]["p99"])
            fell.append(m["fell"])
        x = np.arange(len(labels))
        ax.bar(x - 0.2, med, 0.4, label="median")
        ax.bar(x + 0.2, p99, 0.4, label="p99")
        for i, f in enumerate(fell):
            if f:
                ax.text(x[i], max(p99[i], med[i]), "fell", ha="center", va="bottom", color="red", fontsize=8)
        ax.set_xticks(x, labels, rotation=25, ha="right", fontsize=8)
        ax.set_ylabel("QP solve per tick (us)")
        ax.set_title(f"{robot}: walking suite")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench/results/walking")
    ap.add_argument("--robots", default="talos,atlas")
    ap.add_argument("--quick", action="store_true", help="a short suite (for a smoke run)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results, fastest = {}, {}
    t0 = time.perf_counter()
    for robot in args.robots.split(","):
        rows, v = suite(robot, args.quick)
        results[robot] = rows
        fastest[robot] = v
        if rows and rows[0][1] and "_log" in rows[0][1]:
            write_plots(rows[0][1]["_log"], out / f"{robot}_straight")
    md = [
        "# Walking benchmark", "",
        f"Measured {time.strftime('%Y-%m-%d')} on {platform.node()} ({platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}), {time.perf_counter() - t0:.0f} s wall in all.", "",
        "Fastest sustained straight speed (bisection, `bench/bench_speed.py`): "
        + ", ".join(f"{r} {f'{v:.3f}' if v else '-'} m/s" for r, v in fastest.items()), "",
        table(results), "",
        "![solve times](walking.png)", "",
    ]
    (out / "walking.md").write_text("\n".join(md) + "\n")
    figure(results, out / "walking.png")
    clean = {r: [(label, {k: v for k, v in (m or {}).items() if k != "_log"}) for label, m in rows]
             for r, rows in results.items()}
    (out / "walking.json").write_text(json.dumps(clean, indent=1, default=str) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
