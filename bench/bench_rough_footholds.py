"""How many planned rough-ground footholds lie off their resting plane, and how far their corners hang.

    PYTHONPATH=python python bench/bench_rough_footholds.py [--robots talos,atlas] [--amplitudes 0.03,0.05] [--seeds 50]

Plans the ``rough`` preset's walk (10 steps straight at 0.2 m/s, `locoqp.scenarios.walking.plan_footsteps`) over
the height field of each seed and amplitude, and compares every foothold with the resting plane of its sole at its
(x, y, yaw) (`locoqp.planning.footholds.resting_support_at`): "off" is a height more than 0.5 mm or a pitch / roll
more than 5 mrad away from it. The gap is the resting plane's (the highest corner above the terrain). Planning
only: seconds, and the same figures on any machine.
"""

from __future__ import annotations

import argparse

import numpy as np

from locoqp.planning.footholds import resting_support_at
from locoqp.planning.footsteps import FootstepPlanner
from locoqp.robots import Robot
from locoqp.scenarios.walking import plan_footsteps, straight_limits
from locoqp.simulation.terrain import Terrain

OFF_Z_M, OFF_ANGLE_RAD = 5e-4, 5e-3


def footholds_off_plane(robot, amplitude_m: float, seeds) -> tuple:
    """(footholds off their resting plane, footholds, gaps (m) of every foothold's resting plane)."""
    limits = straight_limits(robot, 0.2)
    off, gaps = 0, []
    for seed in seeds:
        terrain = Terrain.rough(seed=seed, amplitude_m=amplitude_m)
        fp, _ = plan_footsteps(robot, "straight", steps=10, speed_mps=0.2, height_fn=terrain.height)
        planner = FootstepPlanner(limits, terrain.height)
        for s in fp.steps:
            rest = resting_support_at(planner, s.position[0], s.position[1], s.yaw)
            off += (abs(s.position[2] - rest.z_m) > OFF_Z_M or abs(s.pitch - rest.pitch_rad) > OFF_ANGLE_RAD
                    or abs(s.roll - rest.roll_rad) > OFF_ANGLE_RAD)
            gaps.append(rest.gap_m)
    return off, len(gaps), np.asarray(gaps)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default="talos,atlas")
    ap.add_argument("--amplitudes", default="0.03,0.05", help="height-field amplitudes (m), comma-separated")
    ap.add_argument("--seeds", type=int, default=50, help="terrain seeds 0 .. SEEDS-1")
    args = ap.parse_args(argv)
    print("| robot | amplitude | footholds off their resting plane | gap median / p90 / max (mm) | gap > 1.05 mm |")
    print("|---|---|---:|---|---:|")
    for name in args.robots.split(","):
        robot = Robot.load(name)
        for amp in (float(a) for a in args.amplitudes.split(",")):
            off, n, g = footholds_off_plane(robot, amp, range(args.seeds))
            print(f"| {name} | {amp * 100:.0f} cm | {off} of {n} | {np.median(g) * 1e3:.2f} / {np.percentile(g, 90) * 1e3:.2f} / "
                  f"{g.max() * 1e3:.2f} | {np.mean(g > 1.05e-3) * 100:.0f} % |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
