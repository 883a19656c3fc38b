"""Write a walk bundle for cpp/examples/walk_replay.cpp: a robot, its walking controller's settings, a walking
plan's sample table and a closed-loop walk recorded in MuJoCo through locoqp's Python API.

    PYTHONPATH=python python cpp/examples/export_walk.py --robot talos --steps 10 --out /tmp/talos_walk.bin \
        [--mujoco /tmp/talos_scene.mjb] [--duration S]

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


def record(robot_name: str, steps: int = 10, speed_mps: float = 0.25, duration_s: float | None = None):
    """A closed-loop straight walk of ``steps`` steps in MuJoCo through the Python API, to 0.5 s after the plan's end
    (or its first ``duration_s``). Returns (robot, plan, the `WalkingController`, {"t" (k,), "q" (k, nq), "v" (k, nv),
    "contacts" (k,) bit 0 left / bit 1 right, "tau" (k, na)})."""
    robot = Robot.load(robot_name)
    fp, goal = W.plan_footsteps(robot, "straight", steps=steps, speed_mps=speed_mps)
    plan = W.build_plan(robot, fp)
    plant = Plant(robot, visual_meshes=False)
    run = W.WalkingScenarioController(robot, plant, plan, goal=goal)
    plant.reset(plan.q_table[0], preload=True)
    ctrl = run.ctrl
    rows = {"t": [], "q": [], "v": [], "contacts": [], "tau": []}
    t_stop = plan.t_end_s + 0.5 if duration_s is None else plant.time + float(duration_s) - 0.5 * plant.control_dt
    while plant.time < t_stop:
        q, v = plant.state()
        m = run._sense()
        tau = ctrl.step(plant.time, q, v, m)
        for key, val in zip(rows, (plant.time, q, v, int(m["left"]) | 2 * int(m["right"]), tau.copy())):
            rows[key].append(val)
        plant.step(tau)
    return robot, plan, ctrl, {k: np.asarray(x) for k, x in rows.items()}, run


def _write_mujoco(f, run, plan, mjb_path: str) -> None:
    """The simulated scene for walk_mujoco.cpp: the compiled MuJoCo model (saved to mjb_path), the start state,
    the index maps between MuJoCo's and Pinocchio's state and the foot-contact tables of the Plant."""
    import mujoco

    plant = run.plant
    plant.reset(plan.q_table[0], preload=True)
    mujoco.mj_saveModel(plant.model, mjb_path, None)
    mp = plant.map
    qa, a = mp.mj_free_qadr, mp.mj_free_dadr
    q_gather = np.empty(mp.nq)
    q_gather[:7] = [qa, qa + 1, qa + 2, qa + 4, qa + 5, qa + 6, qa + 3]  # quaternion (w, x, y, z) -> (x, y, z, w)
    q_gather[mp.pin_q_idx] = mp.mj_qpos_idx
    v_gather = np.empty(mp.nv)
    v_gather[:6] = np.arange(a, a + 6)  # v_pin[0:3] = R_WB' qvel[a:a+3] (world -> base frame), then the gather
    v_gather[mp.pin_v_idx] = mp.mj_dof_idx
    _write(f, "mujoco.model_path", mjb_path)
    for name, value in (("qpos0", plant.data.qpos), ("qvel0", plant.data.qvel), ("time0", plant.data.time),
                        ("q_gather", q_gather), ("v_gather", v_gather), ("free_dadr", a),
                        ("actuator_ids", plant.actuator_ids), ("geom_side", plant._geom_side),
                        ("robot_geom", plant._robot_geom), ("contact_threshold_N", run.contact_threshold_N),
                        ("n_substeps", plant.n_substeps), ("duration_s", plan.t_end_s - plan.t_start_s + 0.5)):
        _write(f, f"mujoco.{name}", np.asarray(value, dtype=float))


def export(robot_name: str, steps: int, out: str, mjb_path: str | None = None,
           duration_s: float | None = None) -> None:
    robot, plan, ctrl, stream, run = record(robot_name, steps, duration_s=duration_s)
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
                                  p.friction_coefficient, p.torque_limit_tolerance_Nm, p.fallback_kp, p.fallback_kd])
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
        if mjb_path:
            _write_mujoco(f, run, plan, mjb_path)
    print(f"{out}: {robot_name}, {len(stream['t'])} ticks, {len(plan.footsteps.steps)} steps, events {len(ctrl.events)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="talos")
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--out", required=True)
    ap.add_argument("--mujoco", default=None, metavar="FILE.mjb",
                    help="also save the MuJoCo scene (for walk_mujoco: the closed loop in C++)")
    ap.add_argument("--duration", type=float, default=None, metavar="S",
                    help="record only the first S seconds of the walk (default: to 0.5 s after the plan's end)")
    a = ap.parse_args()
    export(a.robot, a.steps, a.out, a.mujoco, a.duration)


if __name__ == "__main__":
    main()
