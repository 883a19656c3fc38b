"""The walking COM height of a straight-legged robot: derived from leg reach against the nominal one.

    PYTHONPATH=python python bench/bench_walking_height.py bench/configs/g1_29dof.toml bench/configs/g1_nominal_height.toml talos

Per robot config: a 10-step straight walk at 0.25 m/s in MuJoCo; the planned knee angle's smallest magnitude and the
knee's largest planned acceleration (the IK table), fell or not, steps landed, the measured contact switches of both
feet and the peak foot force over the weight. ``g1_nominal_height.toml`` is G1 with the walking COM height forced to
its straight-legged nominal one (the default before it was derived from leg reach).
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

from locoqp.robots import Robot
from locoqp.scenarios import walking as W
from locoqp.simulation import Plant


def main(configs) -> int:
    warnings.simplefilter("ignore")
    for cfg in configs:
        r = Robot.load(cfg)
        fp, _ = W.plan_footsteps(r, "straight", steps=10, speed_mps=0.25)
        plan = W.build_plan(r, fp)
        joints = [r.model.joints[r.model.getJointId(r.structure.knee_joint[s])] for s in ("left", "right")]
        a_max = float(np.max(np.abs(plan.a_table[:, [j.idx_v for j in joints]])))
        q_min = float(np.min(np.abs(plan.q_table[:, [j.idx_q for j in joints]])))
        run = W.run_walk(r, plan, Plant(r, visual_meshes=False), scenario="walking-height")
        a = run.outcome.log.arrays()
        switches = int(np.sum(np.abs(np.diff(a["contact_measured"].astype(int), axis=0))))
        f = float(np.linalg.norm(a["f_W_feet"], axis=2).max() / (r.mass_kg * 9.81))
        print(f"{cfg}: walking COM {r.walking_com_height_m:.3f} m; planned knee min |q| {q_min:.3f} rad, max |a| "
              f"{a_max:.0f} rad/s^2; fell {run.outcome.fell}; steps {run.summary['steps_completed']}/"
              f"{run.summary['steps_planned']}; measured contact switches {switches}; peak foot force {f:.2f} x weight")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:] or ["bench/configs/g1_29dof.toml", "bench/configs/g1_nominal_height.toml"]))
