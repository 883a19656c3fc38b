#!/usr/bin/env python3
"""The per-tick MuJoCo -> Pinocchio velocity conversion: `StateMap.v_mj_to_pin` (its base rotation written out
in Python floats) against the same conversion through Pinocchio's quaternion, side by side in one process.

    python bench/bench_state_map.py [--robot talos] [--calls 20000] [--repeats 7]

Prints per-call times (best of --repeats batches of --calls, alternated), their ratio, the largest difference
of the two results and the share of random quaternions where they differ in any bit, and, for scale, the
median loop tick of a 1 s `stand` run in the Python loop (the loop that calls it once per tick).
"""

from __future__ import annotations

import argparse
import timeit

import numpy as np
import pinocchio as pin

from locoqp.scenarios import SCENARIOS, Scenario, ScenarioOptions


def v_mj_to_pin_pinocchio(state_map, qpos: np.ndarray, qvel: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The same conversion with R_WB from Pinocchio's (Eigen's) normalized quaternion."""
    np.take(qvel, state_map._v_gather, out=out)
    a, qa = state_map.mj_free_dadr, state_map.mj_free_qadr
    w, x, y, z = qpos[qa + 3 : qa + 7].tolist()
    out[0:3] = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix().T @ qvel[a : a + 3]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="talos")
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()

    scenario = Scenario(SCENARIOS["stand"], ScenarioOptions(robot=args.robot, duration_s=1.0)).prepare()
    plant = scenario.plant
    state_map = plant.map
    qpos, qvel = plant.data.qpos.copy(), plant.data.qvel.copy()
    qvel[:] = np.random.default_rng(0).normal(size=qvel.shape)
    out = np.empty(state_map.nv)
    candidates = {"floats (StateMap.v_mj_to_pin)": lambda: state_map.v_mj_to_pin(qpos, qvel, out),
                  "Pinocchio quaternion": lambda: v_mj_to_pin_pinocchio(state_map, qpos, qvel, out)}
    best = {k: float("inf") for k in candidates}
    for _ in range(args.repeats):  # alternated, so that both see the same machine load
        for k, f in candidates.items():
            best[k] = min(best[k], timeit.timeit(f, number=args.calls) / args.calls)

    rng = np.random.default_rng(1)
    n_diff, max_diff, n = 0, 0.0, 10000
    a_out, b_out = np.empty(state_map.nv), np.empty(state_map.nv)
    qa = state_map.mj_free_qadr
    for _ in range(n):
        quat = rng.normal(size=4)
        qpos[qa + 3 : qa + 7] = quat / np.linalg.norm(quat)
        a = state_map.v_mj_to_pin(qpos, qvel, a_out)
        b = v_mj_to_pin_pinocchio(state_map, qpos, qvel, b_out)
        n_diff += not np.array_equal(a, b)
        max_diff = max(max_diff, float(np.abs(a - b).max()))

    result = scenario.run()
    tick_us = 1e6 * float(np.median(result.log.arrays()["loop_time_s"]))
    (fk, ft), (pk, pt) = best.items()
    print(f"{fk}: {ft * 1e6:.2f} us per call; {pk}: {pt * 1e6:.2f} us per call; ratio {pt / ft:.2f}x")
    print(f"difference: max {max_diff:.2g}, any bit in {100 * n_diff / n:.0f} % of {n} random quaternions")
    print(f"stand, Python loop: median tick {tick_us:.1f} us; the floats take {100 * ft * 1e6 / tick_us:.1f} %, "
          f"Pinocchio's would take {100 * pt * 1e6 / tick_us:.1f} %")


if __name__ == "__main__":
    main()
