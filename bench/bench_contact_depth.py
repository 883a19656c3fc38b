"""How deep Drake's foot spheres sink at a given point-contact stiffness k: standing, and in the payload walk.

    PYTHONPATH=python python bench/bench_contact_depth.py [--robots talos,atlas] [--stiffness 1e6 1e7]
                                                          [--stand-s 1.0] [--walk-s 3.5]

For each robot and each k (N/m per sphere; ``default`` is the plant's own, derived from the robot's weight):

* standing: the ``stand`` preset for ``--stand-s`` s in Drake; the mean and the largest depth of the foot
  spheres' point pairs at the last tick (the static sinkage);
* the ``payload`` walk (10 kg at the left hand, unknown to the controller) for ``--walk-s`` s: the largest
  depth of any sphere over those ticks, and whether it fell.

Depths are Drake's own contact results (``PointPairContactInfo.point_pair().depth``), read after every control
tick. Deterministic simulations: the figures do not depend on the machine's load. Needs the ``drake`` extra.
"""

from __future__ import annotations

import argparse

import numpy as np

from locoqp.scenarios import SCENARIOS, Scenario, ScenarioOptions
from locoqp.scenarios.runner import run_loop
from locoqp.scenarios.scenario import ScenarioHooks
from locoqp.simulation.drake_scene import DrakeContactOptions


class _Stiffness(ScenarioHooks):
    def __init__(self, k_N_per_m):
        self.k_N_per_m = k_N_per_m

    def plant_conditions(self, scenario) -> dict:
        return {} if self.k_N_per_m is None else {"contact": DrakeContactOptions(point_stiffness_N_per_m=self.k_N_per_m)}


def sphere_depths_m(plant) -> np.ndarray:
    """The depth (m) of every point pair of Drake's contact results at the plant's current state."""
    res = plant.plant.get_contact_results_output_port().Eval(plant.plant_context)
    return np.array([res.point_pair_contact_info(i).point_pair().depth for i in range(res.num_point_pair_contacts())])


def run_depths(robot: str, preset: str, duration_s: float, k_N_per_m) -> tuple:
    """(per-tick depth arrays, fell, the plant's stiffness) of ``preset`` in Drake for ``duration_s``."""
    scenario = Scenario(SCENARIOS[preset], ScenarioOptions(robot=robot, sim="drake", duration_s=duration_s),
                        hooks=_Stiffness(k_N_per_m)).prepare()
    ticks = []
    outcome = run_loop(scenario.observed_plant, scenario.robot, scenario.controller, duration_s, scenario=preset,
                       on_tick=lambda *_: ticks.append(sphere_depths_m(scenario.plant)))
    return ticks, outcome.fell, scenario.plant.contact_options.point_stiffness_N_per_m


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default="talos,atlas")
    ap.add_argument("--stiffness", nargs="+", default=["default", "1e6"], help="k per sphere (N/m), or 'default'")
    ap.add_argument("--stand-s", type=float, default=1.0)
    ap.add_argument("--walk-s", type=float, default=3.5, help="simulated s of the payload walk (0: skip it)")
    args = ap.parse_args(argv)
    print("| robot | k (N/m) | standing depth mean (mm) | standing depth max (mm) | payload walk: deepest (mm) | fell |")
    print("|---|---|---:|---:|---:|---|")
    for robot in args.robots.split(","):
        for k_text in args.stiffness:
            k = None if k_text == "default" else float(k_text)
            stand, _, k_used = run_depths(robot, "stand", args.stand_s, k)
            last = stand[-1]
            deepest, fell = "-", "-"
            if args.walk_s > 0:
                walk, fell_walk, _ = run_depths(robot, "payload", args.walk_s, k)
                deepest, fell = f"{1e3 * max(float(d.max(initial=0.0)) for d in walk):.3f}", str(fell_walk)
            print(f"| {robot} | {k_used:.3g} | {1e3 * last.mean():.4f} | {1e3 * last.max():.4f} | {deepest} | {fell} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
