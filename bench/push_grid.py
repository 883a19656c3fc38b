"""The standing push trials on a grid of impulses: per direction, one `push_trial` (the push preset's trial: a 0.1 s
push at the torso at 0.5 s, recovered only once settled) with steps at every impulse from --lo to --hi in --step
N s, with the standing recovery's settings (`locoqp.scenarios.standing.standing_recovery_settings`) or with the
settings before 2026-12-17 (``--old``: the step back as long as the gait's step, no ZMP held at the touch-down DCM).
Recovery with steps is not monotone in the impulse, so the bisection's figure (README, push section) is one draw;
this grid shows what it rests on.

    PYTHONPATH=python python bench/push_grid.py --robot atlas [--lo 70] [--hi 150] [--step 5] [--old]

Prints per direction a row of R (recovered), F (fell), n (neither: not settled, or the COM off its target), the
first impulse not recovered, and the count recovered over all directions.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from locoqp.planning.footsteps import StepLimits
from locoqp.robots import Robot
from locoqp.scenarios.pushes import PushSpec
from locoqp.scenarios.standing import PUSH_DIRECTIONS, push_trial


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="atlas")
    ap.add_argument("--lo", type=float, default=70.0, help="first impulse (N s, > 0)")
    ap.add_argument("--hi", type=float, default=150.0, help="last impulse (N s, >= --lo, at most 200)")
    ap.add_argument("--step", type=float, default=5.0, help="impulse step (N s, > 0)")
    ap.add_argument("--old", action="store_true", help="the standing recovery's settings before 2026-12-17")
    args = ap.parse_args(argv)
    if not (math.isfinite(args.lo) and args.lo > 0):
        ap.error(f"--lo: expected a positive impulse (N s), got {args.lo}")
    if not (math.isfinite(args.hi) and args.lo <= args.hi <= 200.0):
        ap.error(f"--hi: expected an impulse in [--lo, 200] N s, got {args.hi}")
    if not (math.isfinite(args.step) and args.step > 0):
        ap.error(f"--step: expected a positive impulse step (N s), got {args.step}")
    robot = Robot.load(args.robot)
    overrides = {}
    if args.old:
        overrides = {"max_step_back_m": float(StepLimits.from_robot(robot).max_step_length_m),
                     "touchdown_capture_hold_s": 0.0}
    impulses = np.arange(args.lo, args.hi + 1e-9, args.step)
    total = 0
    for direction in PUSH_DIRECTIONS:
        row, first_miss = "", None
        for impulse in impulses:
            res = push_trial(robot, PushSpec.named(direction, float(impulse), 0.5), stepping=True,
                             stepping_overrides=overrides)
            row += "R" if res["recovered"] else "F" if res["fell"] else "n"
            total += bool(res["recovered"])
            if not res["recovered"] and first_miss is None:
                first_miss = float(impulse)
        print(f"{direction:>5}: {row}  first miss {first_miss}", flush=True)
    print(f"recovered {total} of {len(impulses) * len(PUSH_DIRECTIONS)} ({args.robot}, {args.lo:g}-{args.hi:g} N s "
          f"every {args.step:g}{', old settings' if args.old else ''})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
