"""How often the measured contact of a foot in planned stance changes, on rough ground against flat ground.

    PYTHONPATH=python python bench/bench_rough_contacts.py [--robot atlas] [--seeds 0 1] [--window 0.15]

Runs the ``rough`` preset (10 steps at 0.2 m/s on the seeded height field) and the same walk on flat ground
(the ``walk`` preset with ``--steps 10 --speed 0.2``), and counts, per run, the ticks at which a foot's
measured contact (``contact_measured``: its net normal force above the contact threshold) flips while the plan
has that foot in stance (``contact_plan`` true on both ticks). Flips within ``--window`` s after the foot's
planned touch-down are counted apart ("at touch-down": the landing foot bouncing); the rest are "in stance"
(a sole rocking on three corners). Deterministic simulations: the counts do not depend on the machine's load.
"""

from __future__ import annotations

import argparse

import numpy as np

from locoqp.scenarios import ScenarioOptions, run_scenario


def stance_contact_flips(log_arrays: dict, window_s: float) -> tuple:
    """(flips in stance, flips within ``window_s`` after a planned touch-down), summed over both feet."""
    t = log_arrays["t_s"]
    plan = log_arrays["contact_plan"].astype(bool)
    measured = log_arrays["contact_measured"].astype(bool)
    in_stance = at_touch_down = 0
    for foot in range(plan.shape[1]):
        touch_down_t = -np.inf
        for k in range(1, len(t)):
            if plan[k, foot] and not plan[k - 1, foot]:
                touch_down_t = t[k]
            if not (plan[k, foot] and plan[k - 1, foot]) or measured[k, foot] == measured[k - 1, foot]:
                continue
            if t[k] - touch_down_t <= window_s:
                at_touch_down += 1
            else:
                in_stance += 1
    return in_stance, at_touch_down


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robot", default="atlas")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="height-field seeds of the rough runs")
    ap.add_argument("--window", type=float, default=0.15, help="s after a planned touch-down counted apart")
    args = ap.parse_args(argv)
    runs = [("walk (flat)", "walk", 0)] + [(f"rough, seed {s}", "rough", s) for s in args.seeds]
    print(f"| {args.robot} | fell | steps | flips in stance | flips within {args.window} s of a touch-down |")
    print("|---|---|---|---:|---:|")
    for label, preset, seed in runs:
        res = run_scenario(preset, ScenarioOptions(robot=args.robot, seed=seed, steps=10, speed_mps=0.2))
        in_stance, at_td = stance_contact_flips(res.log.arrays(), args.window)
        m = res.metrics
        print(f"| {label} | {m.fell} | {m.steps_completed}/{m.steps_planned} | {in_stance} | {at_td} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
