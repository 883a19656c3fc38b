"""Write a walk bundle for cpp/examples/walk_replay.cpp: a robot, its walking controller's settings, a walking
plan's sample table and a closed-loop walk recorded in MuJoCo through locoqp's Python API.

    PYTHONPATH=python python cpp/examples/export_walk.py --robot talos --steps 10 --out /tmp/talos_walk.bin

The bundle format is described in walk_replay.cpp (named float64 matrices and strings).
"""

from __future__ import annotations

import argparse
import struct

import numpy as np

import locoqp.solver  # noqa: F401  (before locoqp.control)
from locoqp.robots import Robot
from locoqp.scenarios import walking as W
from locoqp.simulation import Plant


def _write(f, name: str, value) -> None:
    key = name.encode()
    f.write(struct.pack("<I", len(key)) + key)
    if isinstance(value, str):
        data = value.encode()
        f.write(struct.pack("<BQQ", 1, len(data), 1) + data)
        return
    a = np.ascontiguousarray(np.atleast_2d(np.asarray(value, dtype="<f8")))
    f.write(struct.pack("<BQQ", 0, a.shape[0], a.shape[1]) + a.tobytes())


def record(robot_name: str, steps: int = 10, speed_mps: float = 0.25):
    """A closed-loop straight walk of ``steps`` steps in MuJoCo through the Python API. Returns (robot, plan, the
    `WalkingController`, {"t" (k,), "q" (k, nq), "v" (k, nv), "contacts" (k,) bit 0 left / bit 1 right, "tau" (k, na)})."""
    robot = Robot.load(robot_name)
    fp, goal = W.plan_footsteps(robot, "straight", steps=steps, speed_mps=speed_mps)
    plan = W.build_plan(robot, fp)
    plant = Plant(robot, visual_meshes=False)
    run = W.WalkingScenarioController(robot, plant, plan, goal=goal)
    plant.reset(plan.q_table[0], preload=True)
    ctrl = run.ctrl
    rows = {"t": [], "q": [], "v": [], "contacts": [], "tau": []}
    while plant.time < plan.t_end_s + 0.5:
        q, v = plant.state()
        m = run._sense()
        tau = ctrl.step(plant.time, q, v, m)
        for key, val in zip(rows, (plant.time, q, v, int(m["left"]) | 2 * int(m["right"]), tau.copy())):
            rows[key].append(val)
        plant.step(tau)
    return robot, plan, ctrl, {k: np.asarray(x) for k, x in rows.items()}


def export(robot_name: str, steps: int, out: str) -> None:
    robot, plan, ctrl, stream = record(robot_name, steps)
    core = ctrl.wbc.core
    p = core.params
    with open(out, "wb") as f:
        f.write(b"LOCOQPWALK1\n")
        _write(f, "urdf", robot.urdf_xml)
        for i, side in enumerate(("left", "right")):
            _write(f, f"contact_frame_{i}", robot.feet[side].frame)
            _write(f, f"contact_points_{i}", np.asarray(robot.feet[side].contact_points_F, dtype=float))
            if core.has_swing_foot_task(i):
                task = core.swing_foot_task(i)
                sp = task.params
                _write(f, f"swing.{i}.legs", np.asarray(task.leg_v_indices, dtype=float))
                _write(f, f"swing.{i}.p_FS", task.sole_offset_F)
                _write(f, f"swing.{i}.params", [sp.kp, sp.kd, sp.damping, sp.singular_damping,
                                                sp.singular_value_threshold, sp.max_linear_acceleration_mps2])
        for name in ("posture_weight", "kp", "kd", "tau_min", "tau_max", "q_min", "q_max"):
            _write(f, f"wbc.{name}", getattr(p, name))
        _write(f, "wbc.scalars", [p.force_weight, p.slack_weight, p.slack_bound_mps2, p.contact_velocity_gain,
                                  p.friction_coefficient, p.torque_limit_tolerance_Nm])
        est = ctrl.com_offset_estimator
        _write(f, "walking.params", [ctrl.early_touchdown_phase, ctrl.late_descend_speed_mps, ctrl.late_max_depth_m,
                                     float(est is not None), est.weight_N if est else 0.0,
                                     est.time_constant_s if est else 1.0, est.max_offset_m if est else 0.1])
        arrays = plan.tick_table_arrays()
        for name, value in arrays.items():
            _write(f, f"plan.{name}", value)
        zp = plan.zmp_plan.cpp
        _write(f, "zmp.times", np.asarray(zp.knot_times))
        _write(f, "zmp.knots", np.asarray(zp.zmp_knots))
        _write(f, "zmp.x0", zp.sample(zp.start_time).x_d)
        _write(f, "zmp.com_height", plan.com_height_m)
        _write(f, "zmp.Q", np.asarray(zp.Q))
        _write(f, "zmp.R", np.asarray(zp.R))
        _write(f, "zmp.gravity", zp.gravity)
        for name, value in stream.items():
            _write(f, f"stream.{name}", value)
    print(f"{out}: {robot_name}, {len(stream['t'])} ticks, {len(plan.footsteps.steps)} steps, events {len(ctrl.events)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="talos")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    export(a.robot, a.steps, a.out)


if __name__ == "__main__":
    main()
