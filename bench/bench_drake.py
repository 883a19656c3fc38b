"""MuJoCo against Drake: every scenario for each robot in both simulators, the same controller settings.

    python bench/bench_drake.py --out bench/results/drake [--robots talos,atlas] [--scenarios stand,walk,...]
                                [--sims mujoco,drake] [--seeds 0,1,2] [--table-only]
    taskset -c 0 python bench/bench_drake.py --rtf 3     # the loop's real-time factor on one core
    taskset -c 0 python bench/bench_drake.py --tick-parts  # one standing tick in parts, both simulators
    python bench/bench_drake.py --push-check             # Drake at MuJoCo's largest push -20 % / +20 %
    python bench/bench_drake.py --penetration            # the feet's static penetration standing, both simulators
    taskset -c 0 python bench/bench_drake.py --contact-read  # Drake's contact read per tick in parts
    taskset -c 0 python bench/bench_drake.py --step-cost # Drake's step cost per SAP / contact option, welds, stepping
    python bench/bench_drake.py --ablate mujoco,mujoco_no_joint_friction,drake,drake_k1e7,drake_tamsi --robots talos
    python bench/bench_drake.py --push-ablate back:21.9,24,28.1 --robots talos   # the push trials traced per variant
    python bench/bench_drake.py --friction-trace back:28.1 --robots talos       # joint friction torques, both plants

One `locoqp run` per (robot, scenario, simulator), in-process, default options (seed 0), its metrics JSON
kept in --out (a run whose JSON exists is not repeated: delete it to redo it). Then drake.md, with
- the side-by-side table: fell, steps completed / planned, ZMP tracking RMS, goal error, the loop's
  real-time factor (controller + simulator, one process) per simulator;
- the push table: the largest recovered push per direction (bisection, 5 N s resolution), MuJoCo, Drake
  and their ratio (the issue's target: within 20 %).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from locoqp.reports.metrics import compute_metrics
from locoqp.robots import Robot
from locoqp.scenarios import SCENARIOS, ScenarioOptions, run_scenario, standing
from locoqp.scenarios.pushes import PUSH_DURATION_S, PushSpec
from locoqp.scenarios.runner import run_loop
from locoqp.scenarios.scenario import Scenario
from locoqp.scenarios.standing import PUSH_DIRECTIONS, StandingController, push_trial, recovers_from_push
from locoqp.scenarios.walking import prepare_walk, run_walk
from locoqp.simulation import make_plant
from locoqp.simulation.contacts import ContactReading
from locoqp.simulation.drake_scene import DrakeContactOptions

SCENARIO_ORDER = ("stand", "walk", "turn", "stairs", "push", "rough", "payload", "mud", "noisy", "hose")


def result_path(out: Path, robot: str, scenario: str, sim: str, seed: int = 0) -> Path:
    return out / (f"{robot}_{scenario}_{sim}.json" if seed == 0 else f"{robot}_{scenario}_{sim}_seed{seed}.json")


def run_one(robot: str, scenario: str, sim: str, out: Path, seed: int = 0) -> dict:

    path = result_path(out, robot, scenario, sim, seed)
    if path.is_file():
        return json.loads(path.read_text())
    t0 = time.perf_counter()
    m = run_scenario(scenario, ScenarioOptions(robot=robot, sim=sim, seed=seed)).metrics.to_dict()
    m["process_wall_s"] = time.perf_counter() - t0
    path.write_text(json.dumps(m, indent=1) + "\n")
    return m


def _f(x, fmt="{:.3g}"):
    return "-" if x is None else fmt.format(x)


def table(results: dict, robots, scenarios, sims, seeds=(0,)) -> str:
    """results[(robot, scenario, sim)] = metrics (seed 0); results[(robot, scenario, sim, seed)] for other seeds."""
    head = ["robot", "scenario"]
    for col in ("fell", "steps", "ZMP RMS (mm)", "goal error (mm)", "real-time factor"):
        head += [f"{col} {s}" for s in sims]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in robots:
        for sc, seed in ((sc, seed) for sc in scenarios for seed in seeds):
            ms = [results.get((r, sc, s) if seed == 0 else (r, sc, s, seed)) for s in sims]
            if all(m is None for m in ms):
                continue
            row = [r, sc if seed == 0 else f"{sc} (seed {seed})"]
            row += ["-" if m is None else ("yes" if m["fell"] else "no") for m in ms]
            row += ["-" if m is None else f"{m['steps_completed']}/{m['steps_planned']}" for m in ms]
            row += ["-" if m is None else _f(None if m["zmp_tracking_rms_m"] is None else 1e3 * m["zmp_tracking_rms_m"])
                    for m in ms]
            row += ["-" if m is None else _f(None if m["goal_error_m"] is None else 1e3 * m["goal_error_m"]) for m in ms]
            row += ["-" if m is None else _f(m["real_time_factor"], "{:.2f}") for m in ms]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def push_table(results: dict, robots) -> str:
    lines = ["| robot | direction | MuJoCo (N s) | Drake (N s) | Drake / MuJoCo |", "|---|---|---|---|---|"]
    for r in robots:
        pm, pd = results.get((r, "push", "mujoco")), results.get((r, "push", "drake"))
        if pm is None and pd is None:
            continue
        for d in ("front", "back", "left", "right"):
            a = None if pm is None else pm["largest_recovered_push_Ns"][d]
            b = None if pd is None else pd["largest_recovered_push_Ns"][d]
            ratio = "-" if a is None or b is None or a == 0 else f"{b / a:.2f}"
            lines.append(f"| {r} | {d} | {_f(a, '{:.1f}')} | {_f(b, '{:.1f}')} | {ratio} |")
    return "\n".join(lines)


def rtf_table(robots, repeats: int, steps: int = 6, scenarios=("stand", "walk")) -> str:
    """The closed loop's real-time factor of each scenario (the walks with `steps` steps), MuJoCo and Drake
    alternated `repeats` times in
    this process (run it pinned to one core, e.g. ``taskset -c 0``). The loop's per-tick times are taken on this
    thread's CPU clock (``time.thread_time``: what the loop itself costs, not the time other jobs on the core
    take), so the loop's RTF is sim time over the sum of the ticks' CPU times; the process' RTF is sim time
    over the whole run's CPU time (planning and building the plant included). Medians over the repeats; per
    tick the medians of the simulator's step, the controller call and the rest (the glue: state, contacts,
    logging); the ratio Drake / MuJoCo of the loop's RTF per repeat, median."""
    head = ["robot", "scenario", "simulator", "loop RTF (CPU)", "process RTF (CPU)", "sim step (ms)", "controller (ms)",
            "glue (ms)", "Drake / MuJoCo (loop RTF)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r, sc in ((r, sc) for r in robots for sc in scenarios):
        rows = {"mujoco": [], "drake": []}
        for _ in range(repeats):
            for sim in rows:
                c0 = time.process_time()
                walk = {"steps": steps} if SCENARIOS[sc].task != "stand" else {}
                res = Scenario(SCENARIOS[sc], ScenarioOptions(robot=r, sim=sim, **walk)).run(clock=time.thread_time)
                cpu_s = time.process_time() - c0
                a = res.log.arrays()
                loop, call, step = a["loop_time_s"], a["controller_time_s"], a["sim_step_time_s"]
                T = res.metrics.sim_time_s
                rows[sim].append((T / loop.sum(), T / cpu_s, np.median(step), np.median(call), np.median(loop - call - step)))
                print(r, sc, sim, "loop RTF %.2f process RTF %.2f" % rows[sim][-1][:2], flush=True)
        a = {k: np.array(v) for k, v in rows.items()}
        ratio = np.median(a["drake"][:, 0] / a["mujoco"][:, 0])
        for sim, x in a.items():
            med = np.median(x, axis=0)
            lines.append(f"| {r} | {sc} | {sim} | {med[0]:.2f} | {med[1]:.2f} | {1e3 * med[2]:.3f} | {1e3 * med[3]:.3f} | "
                         f"{1e3 * med[4]:.3f} | {ratio:.2f} |")
    return "\n".join(lines)


def push_check(robots, out: Path, margin: float = 0.2) -> str:
    """The issue's push target tested directly: for each robot and direction, MuJoCo's largest recovered push P
    (its push run's JSON in ``out``) is given in Drake at (1 - margin) P and (1 + margin) P (one trial each, as
    the bisection's trials). Drake's own threshold lies within margin of P when it recovers from the first and
    not from the second (then "yes"); "above" / "below" say on which side it lies otherwise."""
    lines = ["| robot | direction | MuJoCo largest (N s) | Drake at -20 % | Drake at +20 % | within 20 % |",
             "|---|---|---|---|---|---|"]
    for r in robots:
        path = out / f"{r}_push_mujoco.json"
        if not path.is_file():
            continue
        ref = json.loads(path.read_text())["largest_recovered_push_Ns"]
        robot = Robot.load(r)
        for d in PUSH_DIRECTIONS:
            lo = recovers_from_push(robot, d, (1 - margin) * ref[d], sim="drake")
            hi = recovers_from_push(robot, d, (1 + margin) * ref[d], sim="drake")
            verdict = "yes" if lo and not hi else ("above" if hi else "below")
            lines.append(f"| {r} | {d} | {ref[d]:.1f} | {'recovered' if lo else 'fell'} | "
                         f"{'recovered' if hi else 'fell'} | {verdict} |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


STEP_COST_VARIANTS = {
    # name: DrakeContactOptions fields
    "default": {},
    "near-rigid threshold 1.0": {"sap_near_rigid_threshold": 1.0},
    "k = 1e6 N/m": {"point_stiffness_N_per_m": 1e6},
    "dissipation time 1 ms": {"relaxation_time_s": 0.001},
    "dissipation time 20 ms": {"relaxation_time_s": 0.02},
    "lagged": {"approximation": "lagged"},
    "similar": {"approximation": "similar"},
    "tamsi": {"approximation": "tamsi"},
}
STEP_COST_PLANT_VARIANTS = {
    # name: DrakePlant arguments (the default contact options): the ways of stepping the same physics
    "Drake's welds kept (merge_welds=False)": {"merge_welds": False},
    "stepped by the Simulator (simulator_steps=True)": {"simulator_steps": True},
    "welds kept, stepped by the Simulator (212e5a1's plant)": {"merge_welds": False, "simulator_steps": True},
}


def step_cost_table(robots, blocks: int = 6, ticks: int = 100) -> str:
    """The cost of Drake's own step (``last_sim_step_s`` on the thread's CPU clock) standing, per contact
    option of STEP_COST_VARIANTS and per way of stepping of STEP_COST_PLANT_VARIANTS: the variants' plants
    stepped in turn, ``ticks`` at a time, ``blocks`` times (the first block not counted), so that they share
    the machine's load alike; median and p99, and the ratio of the medians to the default's."""
    lines = ["| robot | contact option | step median (ms) | step p99 (ms) | / default |", "|---|---|---|---|---|"]
    variants = {name: {"contact": DrakeContactOptions(**fields)} for name, fields in STEP_COST_VARIANTS.items()}
    variants.update(STEP_COST_PLANT_VARIANTS)
    for r in robots:
        robot = Robot.load(r)
        runs = {}
        for name, kwargs in variants.items():
            plant = make_plant(robot, "drake", visual_meshes=False, **kwargs)
            plant.timer = time.thread_time
            plant.reset(robot.q_nominal, preload=True)
            runs[name] = (plant, StandingController(robot), ContactReading(), [])
        for b in range(blocks):
            for plant, ctrl, reading, cost in runs.values():
                for _ in range(ticks):
                    q, v = plant.state()
                    plant.read_contacts(reading)
                    plant.step(ctrl.step(plant.time, q, v, reading))
                    if b:
                        cost.append(plant.last_sim_step_s)
        ref = np.median(runs["default"][3])
        for name, (_, _, _, cost) in runs.items():
            c = np.array(cost)
            lines.append(f"| {r} | {name} | {1e3 * np.median(c):.3f} | {1e3 * np.percentile(c, 99):.3f} | "
                         f"{np.median(c) / ref:.2f} |")
    return "\n".join(lines)


TICK_PARTS = ("state", "contacts", "controller", "step glue", "sim step")


def tick_parts_table(robots, blocks: int = 6, ticks: int = 500) -> str:
    """One standing tick in parts, on the thread's CPU clock, MuJoCo and Drake side by side: `state()`,
    `read_contacts`, the controller's step, the rest of the plant's `step` (input, friction, state read and
    converted, COM) and the simulator's own step (``last_sim_step_s``). The two plants are stepped in turn,
    ``ticks`` at a time, ``blocks`` times (the first block not counted); per part median, p99 and max (ms)."""
    clock = time.thread_time
    lines = ["| robot | simulator | part | median (ms) | p99 (ms) | max (ms) |", "|---|---|---|---|---|---|"]
    for r in robots:
        robot = Robot.load(r)
        runs = {}
        for sim in ("mujoco", "drake"):
            plant = make_plant(robot, sim, visual_meshes=False)
            plant.timer = clock
            plant.reset(robot.q_nominal)
            runs[sim] = (plant, StandingController(robot), ContactReading(), [])
        for b in range(blocks):
            for plant, ctrl, reading, rows in runs.values():
                for _ in range(ticks):
                    t0 = clock()
                    q, v = plant.state()
                    t1 = clock()
                    plant.read_contacts(reading)
                    t2 = clock()
                    tau = ctrl.step(plant.time, q, v, reading)
                    t3 = clock()
                    plant.step(tau)
                    t4 = clock()
                    if b:
                        rows.append((t1 - t0, t2 - t1, t3 - t2, t4 - t3 - plant.last_sim_step_s, plant.last_sim_step_s))
        for sim, (_, _, _, rows) in runs.items():
            x = 1e3 * np.array(rows)
            for k, part in enumerate(TICK_PARTS):
                lines.append(f"| {r} | {sim} | {part} | {np.median(x[:, k]):.3f} | {np.percentile(x[:, k], 99):.3f} | "
                             f"{x[:, k].max():.3f} |")
            tick = x.sum(axis=1)
            lines.append(f"| {r} | {sim} | tick (RTF {1.0 / np.median(tick):.2f}) | {np.median(tick):.3f} | "
                         f"{np.percentile(tick, 99):.3f} | {tick.max():.3f} |")
    return "\n".join(lines)


def contact_read_table(robots, ticks: int = 1500, skip: int = 100) -> str:
    """Drake's contact read per standing tick in parts, on the thread's CPU clock: the first ``Eval`` of the
    contact results port after the step (Drake computing `ContactResults` from the step's sampled memory),
    a second ``Eval`` (the cached value), and `read_contacts` on the cached results (the Python pass over
    the point pairs); median, p99 and max (ms) over ``ticks`` ticks (the first ``skip`` not counted)."""
    clock = time.thread_time
    lines = ["| robot | part | median (ms) | p99 (ms) | max (ms) |", "|---|---|---|---|---|"]
    for r in robots:
        robot = Robot.load(r)
        plant = make_plant(robot, "drake", visual_meshes=False)
        plant.reset(robot.q_nominal, preload=True)
        ctrl, reading, rows = StandingController(robot), ContactReading(), []
        port = plant.plant.get_contact_results_output_port()
        for k in range(ticks):
            q, v = plant.state()
            t0 = clock()
            port.Eval(plant.plant_context)
            t1 = clock()
            port.Eval(plant.plant_context)
            t2 = clock()
            plant.read_contacts(reading)
            t3 = clock()
            plant.step(ctrl.step(plant.time, q, v, reading))
            if k >= skip:
                rows.append((t1 - t0, t2 - t1, t3 - t2))
        x = 1e3 * np.array(rows)
        for i, part in enumerate(("first Eval after the step", "second Eval (cached)", "read_contacts (cached results)")):
            lines.append(f"| {r} | {part} | {np.median(x[:, i]):.3f} | {np.percentile(x[:, i], 99):.3f} | {x[:, i].max():.3f} |")
    return "\n".join(lines)


def penetration_table(robots, stand_s: float = 1.0) -> str:
    """The feet's static penetration standing (the StandingController for ``stand_s`` from the nominal pose):
    per simulator the foot spheres' mean and max depth (MuJoCo: -contact.dist; Drake: its point pairs' depth)
    and the total normal force over the weight; for Drake also its stiffness k and min / max over the spheres
    of force / (k depth) (1 for a linear spring; below 1 where SAP's near-rigid regime saturates it)."""
    lines = ["| robot | simulator | spheres | depth mean (mm) | depth max (mm) | normal force / weight | k (N/m) | "
             "force / (k depth) |", "|---|---|---|---|---|---|---|---|"]
    for r in robots:
        robot = Robot.load(r)
        for sim in ("mujoco", "drake"):
            plant = make_plant(robot, sim, visual_meshes=False)
            plant.reset(robot.q_nominal, preload=True)
            run_loop(plant, robot, StandingController(robot), stand_s, scenario="stand")
            fn = sum(plant.foot_normal_forces_N())
            k, spring = "-", "-"
            if sim == "mujoco":
                d = plant.data
                depth = np.array([-d.contact[i].dist for i in range(d.ncon)])
            else:
                res = plant.plant.get_contact_results_output_port().Eval(plant.plant_context)
                infos = [res.point_pair_contact_info(i) for i in range(res.num_point_pair_contacts())]
                depth = np.array([c.point_pair().depth for c in infos])
                kk = plant.contact_options.point_stiffness_N_per_m
                ratio = [abs(float(np.dot(c.contact_force(), c.point_pair().nhat_BA_W))) / (kk * c.point_pair().depth)
                         for c in infos]
                k, spring = f"{kk:.3g}", f"{min(ratio):.3f} / {max(ratio):.3f}"
            lines.append(f"| {r} | {sim} | {depth.size} | {1e3 * depth.mean():.4f} | {1e3 * depth.max():.4f} | "
                         f"{fn / (plant.total_mass_kg * 9.81):.3f} | {k} | {spring} |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


ABLATIONS = {
    # name: (simulator, what is changed from the default plant, DrakeContactOptions fields)
    "mujoco": ("mujoco", "default: URDF joint friction imported as frictionloss (Talos: 20 joints, 1 N m)", {}),
    "mujoco_no_joint_friction": ("mujoco", "frictionloss 0 on every joint (as drake_no_joint_friction)", {}),
    "mujoco_hard_joint_friction": ("mujoco", "frictionloss as a near-hard constraint: dof_solref 2 ms (MuJoCo's "
                                   "default 20 ms), dof_solimp d = 0.99 (0.9)", {}),
    "drake": ("drake", "default: point stiffness from the weight (standing sinks 0.03 mm), SAP, URDF joint friction "
                       "as a regularised Coulomb torque (drake_friction)", {}),
    "drake_no_joint_friction": ("drake", "no joint friction (Drake's own MultibodyPlant ignores the URDF's)", {}),
    "drake_k1e6": ("drake", "point contacts k = 1e6 N/m (the former default)", {"point_stiffness_N_per_m": 1e6}),
    "drake_k2e6": ("drake", "point contacts k = 2e6 N/m", {"point_stiffness_N_per_m": 2e6}),
    "drake_k3e6": ("drake", "point contacts k = 3e6 N/m", {"point_stiffness_N_per_m": 3e6}),
    "drake_k1e7": ("drake", "point contacts k = 1e7 N/m", {"point_stiffness_N_per_m": 1e7}),
    "drake_k1e6_tau20ms": ("drake", "k = 1e6 N/m, SAP dissipation time 20 ms (4x the default)",
                           {"point_stiffness_N_per_m": 1e6, "relaxation_time_s": 0.02}),
    "drake_tau1ms": ("drake", "SAP dissipation time 1 ms (the default 5 ms: the foot's contact overdamped)",
                     {"relaxation_time_s": 0.001}),
    "drake_tau2ms": ("drake", "SAP dissipation time 2 ms", {"relaxation_time_s": 0.002}),
    "drake_tau3p5ms": ("drake", "SAP dissipation time 3.5 ms = 2 sqrt(delta / g): each foot sphere's spring (k = its "
                                "share of the weight / delta) critically damped standing, as MuJoCo's dampratio 1",
                       {"relaxation_time_s": 0.0035}),
    "drake_tau8ms": ("drake", "SAP dissipation time 8 ms = 2 tc dampratio^2: MuJoCo's solref (tc 4 ms, dampratio 1) as "
                              "the ratio of its damping 2 / (d tc) to its stiffness 1 / (d tc dampratio)^2",
                     {"relaxation_time_s": 0.008}),
    "drake_delta14um": ("drake", "point stiffness from a static penetration of 0.014 mm (MuJoCo's own for Talos "
                                 "standing; the default 0.03 mm): 2.1x stiffer", {"static_penetration_m": 1.4e-5}),
    "drake_delta14um_tau2p4ms": ("drake", "as drake_delta14um, SAP dissipation time 2.4 ms = 2 sqrt(delta / g): "
                                          "critically damped standing, as MuJoCo's dampratio 1",
                                 {"static_penetration_m": 1.4e-5, "relaxation_time_s": 0.0024}),
    "drake_beta1": ("drake", "SAP's near-rigid threshold 1.0 (Drake's default; stiff spheres saturate)",
                    {"sap_near_rigid_threshold": 1.0}),
    "drake_tamsi": ("drake", "TAMSI instead of SAP", {"approximation": "tamsi"}),
}


def ablate(robot_name: str, names, scenario: str = "walk") -> str:
    """Where the simulators differ, one change at a time: a walking scenario (default the 10-step walk) with
    each variant of ABLATIONS."""
    robot = Robot.load(robot_name)
    spec = SCENARIOS[scenario]
    lines = ["| variant | change | fell | steps | ZMP RMS (mm) | COM RMS (mm) | goal error (mm) |", "|---|---|---|---|---|---|---|"]
    for name in names:
        sim, what, fields = ABLATIONS[name]
        extra = {"contact": DrakeContactOptions(**fields)} if sim == "drake" else {}
        if name == "drake_no_joint_friction":
            extra["joint_friction"] = False
        options = ScenarioOptions(robot=robot_name, sim=sim)
        extra["payloads"] = Scenario(spec, options)._payloads()
        if spec.terrain:
            extra["terrain"] = spec.terrain(0)
        plant = make_plant(robot, sim, visual_meshes=False, **extra)
        if name == "mujoco_no_joint_friction":
            plant.model.dof_frictionloss[:] = 0.0
        walk = prepare_walk(robot, spec, options, plant)
        run = run_walk(robot, walk.plan, plant, goal=walk.goal, scenario=scenario)
        s = run.summary
        m = compute_metrics(run.outcome.log, seed=0, fell=run.outcome.fell, wall_time_s=run.outcome.wall_time_s)
        lines.append(f"| {name} | {what} | {'yes' if run.outcome.fell else 'no'} | {s['steps_completed']}/{s['steps_planned']} | "
                     f"{_f(1e3 * m.zmp_tracking_rms_m)} | {_f(1e3 * m.com_tracking_rms_m)} | "
                     f"{_f(None if s['goal_error_m'] is None else 1e3 * s['goal_error_m'])} |")
        print(lines[-1], flush=True)
    return "\n".join(lines)


def _variant_plant(name: str):
    """make_plant(robot, sim, **kw) -> the plant of ABLATIONS[name] (its contact fields; no joint friction)."""
    sim, _, fields = ABLATIONS[name]

    def make(robot, _sim=None, **kw):
        if sim == "drake" and fields:
            kw["contact"] = DrakeContactOptions(**fields)
        if name == "drake_no_joint_friction":
            kw["joint_friction"] = False
        plant = make_plant(robot, sim, **kw)
        if name == "mujoco_no_joint_friction":
            plant.model.dof_frictionloss[:] = 0.0
        if name == "mujoco_hard_joint_friction":
            plant.model.dof_solref[:, 0] = 0.002
            plant.model.dof_solimp[:, :2] = 0.99
        return plant
    return sim, make


def sole_pitch_rad(robot, q, u_W) -> float:
    """The feet's largest pitch along the horizontal direction u_W (rad): the slope from the mean of each sole's
    rear contact points to the mean of its front ones (rocking heel-toe)."""
    pitch = 0.0
    for P in robot.contact_points_world(q).values():
        P = np.asarray(P)
        front = P @ u_W > (P @ u_W).mean()
        run = (P[front] - P[~front]).mean(axis=0)
        pitch = max(pitch, abs(np.arctan2(run[2], np.hypot(run[0], run[1]))))
    return pitch


def push_trace(robot, name: str, direction: str, impulse_Ns: float) -> dict:
    """A no-step push trial's physics in plant variant ``name`` (stand, push at 0.5 s for 0.1 s, 4 s after):
    the impulse the plant delivered (m dv_com over the push minus the ground's horizontal impulse), v_com at
    its end, the feet's largest pitch (rocking, from the sole's front and rear contact points) during and after
    the push (from 1 s), the largest total normal force after 1 s, and the push trial's verdict."""
    sim, make = _variant_plant(name)
    push = PushSpec.named(direction, impulse_Ns, 0.5)
    plant = make(robot, disturbances=[push.disturbance(robot)], visual_meshes=False)
    plant.reset(robot.q_nominal)
    data, rows = robot.model.createData(), []
    u = push.u_W

    def on_tick(t, q, v, tau, contacts):
        qt, vt = plant.true_state()
        pin.centerOfMass(robot.model, data, qt, vt)
        rows.append((t, float(data.vcom[0] @ u), float((contacts.f_W_feet[0] + contacts.f_W_feet[1]) @ u),
                     sole_pitch_rad(robot, qt, u), float(contacts.fn_feet_N.sum())))
        return False

    ctrl = standing.standing_controller(robot)
    monitor = standing.SettleMonitor(plant, after_s=push.time_s + PUSH_DURATION_S, stop_when_settled=False)
    out = run_loop(plant, robot, ctrl, push.time_s + PUSH_DURATION_S + 4.0, scenario="push-trace",
                   on_tick=lambda *a: (monitor(*a), on_tick(*a))[1])
    a = np.array(rows)
    dt = plant.control_dt
    i0, i1 = np.searchsorted(a[:, 0], push.time_s - 1e-9), np.searchsorted(a[:, 0], push.time_s + PUSH_DURATION_S - 1e-9)
    late = a[:, 0] >= 1.0
    mass = pin.computeTotalMass(robot.model)
    com_error = float(np.linalg.norm(plant.com_W()[:2] - np.asarray(ctrl.ctrl.zmp_target)[:2]))
    return {"variant": name, "impulse_Ns": impulse_Ns, "fell": out.fell, "settled_at_s": monitor.settled_at_s,
            "com_error_mm": 1e3 * com_error,
            "delivered_Ns": float(mass * (a[i1, 1] - a[i0, 1]) - a[i0:i1, 2].sum() * dt), "v_com_end_mps": float(a[i1, 1]),
            "pitch_push_deg": float(np.degrees(a[i0:i1 + 100, 3].max())),
            "pitch_late_deg": float(np.degrees(a[late, 3].max())) if late.any() else None,
            "fn_late_max_N": float(a[late, 4].max()) if late.any() else None}


FRICTION_TRACE_JOINTS = ("torso_1_joint", "torso_2_joint", "arm_left_1_joint", "arm_left_2_joint", "arm_left_4_joint",
                         "arm_right_1_joint", "arm_right_2_joint", "head_1_joint")


def joint_friction_torques(plant, names) -> np.ndarray:
    """The joint dry friction torques (N m) of the plant's last step on the joints ``names``: MuJoCo's
    frictionloss constraint forces (its efc rows of type FRICTION_DOF), Drake's `JointFriction` torques."""
    if getattr(plant, "joint_friction", None) is not None:  # DrakePlant with friction
        return plant.joint_friction.torques_of(names)
    if not hasattr(plant, "data"):
        return np.zeros(len(names))
    m, d = plant.model, plant.data
    rows = np.flatnonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF)
    by_dof = {int(d.efc_id[i]): float(d.efc_force[i]) for i in rows}
    return np.array([by_dof.get(int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]), 0.0) for n in names])


def friction_trace(robot_name: str, names, direction: str, impulse_Ns: float, duration_s: float = 3.0,
                   split_s: float | None = None) -> str:
    """Per plant variant, a no-step push trial (push at 0.5 s) for ``duration_s``: per joint of
    FRICTION_TRACE_JOINTS the mean |friction torque| and the joint's RMS rate, and the soles' largest pitch, in
    two windows: from the push to ``split_s`` and from ``split_s`` on (default: the first tick after 1 s at
    which a sole's pitch drops by more than half within 10 ms, the heel striking, in the first variant)."""
    robot = Robot.load(robot_name)
    push = PushSpec.named(direction, impulse_Ns, 0.5)
    vidx = [robot.model.idx_vs[robot.model.getJointId(n)] for n in FRICTION_TRACE_JOINTS]
    traces = {}
    for name in names:
        _, make = _variant_plant(name)
        plant = make(robot, disturbances=[push.disturbance(robot)], visual_meshes=False)
        plant.reset(robot.q_nominal)
        rows = []

        def on_tick(t, q, v, tau, contacts):
            qt, vt = plant.true_state()
            rows.append(np.concatenate([[t, sole_pitch_rad(robot, qt, push.u_W)], vt[vidx],
                                        joint_friction_torques(plant, FRICTION_TRACE_JOINTS)]))
            return False
        run_loop(plant, robot, standing.standing_controller(robot), duration_s, scenario="friction-trace", on_tick=on_tick)
        traces[name] = np.array(rows)
    if split_s is None:
        a = traces[names[0]]
        drop = np.flatnonzero((a[:-10, 0] > 1.0) & (a[10:, 1] < 0.5 * a[:-10, 1]))
        split_s = float(a[drop[0], 0]) if drop.size else 1.5
    k = len(FRICTION_TRACE_JOINTS)
    lines = [f"split at {split_s:.3f} s", "",
             "| variant | window | sole pitch max (deg) | " + " | ".join(
                 f"{j.replace('_joint', '')} |tau_f| (N m) / v rms (rad/s)" for j in FRICTION_TRACE_JOINTS) + " |",
             "|" + "---|" * (3 + k)]
    for name, a in traces.items():
        for lo, hi in ((push.time_s, split_s), (split_s, duration_s + 1.0)):
            w = (a[:, 0] >= lo) & (a[:, 0] < hi)
            cells = [f"{np.abs(a[w, 2 + k + i]).mean():.2f} / {np.sqrt(np.mean(a[w, 2 + i] ** 2)):.3f}" for i in range(k)]
            lines.append(f"| {name} | {lo:.2f}-{min(hi, duration_s):.2f} s | {np.degrees(a[w, 1]).max():.2f} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def push_ablate(robot_name: str, names, direction: str, impulses) -> str:
    """push_trace per plant variant and impulse, as a table."""
    robot = Robot.load(robot_name)
    lines = ["| variant | impulse (N s) | delivered (N s) | v_com after (m/s) | foot pitch in push (deg) | "
             "foot pitch from 1 s (deg) | max normal force from 1 s (N) | fell | settled at (s) | COM error (mm) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for name in names:
        for J in impulses:
            r = push_trace(robot, name, direction, J)
            lines.append(f"| {name} | {J:g} | {r['delivered_Ns']:.2f} | {r['v_com_end_mps']:.3f} | {r['pitch_push_deg']:.2f} | "
                         f"{_f(r['pitch_late_deg'], '{:.2f}')} | {_f(r['fn_late_max_N'], '{:.0f}')} | "
                         f"{'yes' if r['fell'] else 'no'} | {_f(r['settled_at_s'], '{:.2f}')} | {r['com_error_mm']:.1f} |")
            print(lines[-1], flush=True)
    return "\n".join(lines)


def trial_verdict(r: dict) -> str:
    """A `push_trial` result in one cell: recovered / fell / standing but not settled, with its recovery steps,
    settle time and COM error."""
    what = "recovered" if r["recovered"] else "fell" if r["fell"] else (
        "not settled" if r["settled_at_s"] is None else "settled off target")  # (COM beyond the trial's tolerance)
    settled = "" if r["settled_at_s"] is None else f", settled {r['settled_at_s']:.2f} s"
    return f"{what} ({r['recovery_steps']} steps{settled}, COM {1e3 * r['com_error_m']:.0f} mm)"


def push_grid(robot_name: str, direction: str, impulses, sims=("mujoco", "drake"), stepping: bool = True) -> str:
    """One push trial per impulse of a dense grid and per simulator (the bisection's trial: `push_trial` of a
    push from ``direction`` at 0.5 s, with the stepping controller when ``stepping``): where recovery is not
    monotone in the impulse, the bisection's figure depends on which impulses it happens to try."""
    robot = Robot.load(robot_name)
    lines = ["| impulse (N s) | " + " | ".join(sims) + " |", "|---|" + "---|" * len(sims)]
    for J in impulses:
        cells = [trial_verdict(push_trial(robot, PushSpec.named(direction, J, 0.5), sim=s, stepping=stepping))
                 for s in sims]
        lines.append(f"| {J:g} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    return "\n".join(lines)


def _report(path: Path, md: str) -> int:
    """Write one mode's Markdown table to path, print it, and give the exit code 0."""
    path.write_text(md + "\n")
    print(md)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench/results/drake")
    ap.add_argument("--robots", default="talos,atlas")
    ap.add_argument("--scenarios", default=",".join(SCENARIO_ORDER))
    ap.add_argument("--sims", default="mujoco,drake")
    ap.add_argument("--seeds", default="0", help="seeds of the runs (comma-separated; 0 the default)")
    ap.add_argument("--table-only", action="store_true", help="only rebuild drake.md from the JSON files present")
    ap.add_argument("--ablate", metavar="VARIANTS",
                    help="instead: the 10-step walk with plant variants, one change each (" + ", ".join(ABLATIONS) + ")")
    ap.add_argument("--ablate-scenario", default="walk", help="the walking scenario of --ablate (e.g. payload)")
    ap.add_argument("--push-ablate", metavar="DIR:J1,J2,...",
                    help="instead: no-step push trials from DIR with the --ablate VARIANTS (default mujoco,"
                         "mujoco_no_joint_friction,drake), traced: delivered impulse, foot rocking, settling")
    ap.add_argument("--friction-trace", metavar="DIR:J",
                    help="instead: a no-step push trial of J N s from DIR per --ablate VARIANTS (default mujoco,drake): "
                         "the joints' friction torques and rates and the soles' pitch before and after the heel strikes")
    ap.add_argument("--push-grid", metavar="DIR:J0:J1:DJ",
                    help="instead: one push trial from DIR per impulse J0, J0 + DJ, ..., J1 in each of --sims, with the "
                         "stepping controller (--no-step: without), to see whether recovery is monotone (push_grid_DIR.md)")
    ap.add_argument("--no-step", action="store_true", help="--push-grid without the stepping controller")
    ap.add_argument("--push-check", action="store_true",
                    help="instead: Drake given MuJoCo's largest push -20 %% and +20 %% per direction (push_check.md)")
    ap.add_argument("--step-cost", action="store_true",
                    help="instead: the cost of Drake's step standing per SAP / contact option and way of stepping (step_cost.md)")
    ap.add_argument("--tick-parts", action="store_true",
                    help="instead: one standing tick's parts on the CPU clock, MuJoCo and Drake in turn (tick_parts.md)")
    ap.add_argument("--contact-read", action="store_true",
                    help="instead: Drake's contact read per standing tick in parts (contact_read.md)")
    ap.add_argument("--penetration", action="store_true",
                    help="instead: the feet's static penetration standing, both simulators (penetration.md)")
    ap.add_argument("--rtf", type=int, metavar="REPEATS",
                    help="instead: the real-time factor of --rtf-scenarios (6-step walks), both simulators alternated "
                         "REPEATS times (rtf.md)")
    ap.add_argument("--rtf-scenarios", default="stand,walk", help="the scenarios of --rtf")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    robots, scenarios, sims = a.robots.split(","), a.scenarios.split(","), a.sims.split(",")
    seeds = [int(x) for x in a.seeds.split(",")]
    if a.push_ablate:
        d, _, js = a.push_ablate.partition(":")
        names = (a.ablate or "mujoco,mujoco_no_joint_friction,drake").split(",")
        md = "\n\n".join(f"{r}, push from the {d}:\n\n" + push_ablate(r, names, d, [float(j) for j in js.split(",")])
                           for r in robots)
        return _report(out / f"push_ablate_{d}.md", md)
    if a.push_grid:
        d, j0, j1, dj = a.push_grid.split(":")
        grid = np.arange(float(j0), float(j1) + 1e-9, float(dj))
        md = "\n\n".join(f"{r}, push from the {d}, {'without a step' if a.no_step else 'with steps'}:\n\n"
                           + push_grid(r, d, grid, sims, not a.no_step) for r in robots)
        return _report(out / f"push_grid_{d}{'_nostep' if a.no_step else ''}.md", md)
    if a.friction_trace:
        d, _, j = a.friction_trace.partition(":")
        names = (a.ablate or "mujoco,drake").split(",")
        md = "\n\n".join(f"{r}, push of {j} N s from the {d}:\n\n" + friction_trace(r, names, d, float(j)) for r in robots)
        return _report(out / f"friction_trace_{d}.md", md)
    if a.ablate:
        md = "\n\n".join(f"{r} ({a.ablate_scenario}):\n\n" + ablate(r, a.ablate.split(","), a.ablate_scenario)
                           for r in robots)
        return _report(out / f"ablate_{a.ablate_scenario}.md", md)
    if a.push_check:
        md = push_check(robots, out)
        return _report(out / "push_check.md", md)
    if a.step_cost:
        md = step_cost_table(robots)
        return _report(out / "step_cost.md", md)
    if a.tick_parts:
        md = tick_parts_table(robots)
        return _report(out / "tick_parts.md", md)
    if a.contact_read:
        md = contact_read_table(robots)
        return _report(out / "contact_read.md", md)
    if a.penetration:
        md = penetration_table(robots)
        return _report(out / "penetration.md", md)
    if a.rtf:
        md = rtf_table(robots, a.rtf, scenarios=a.rtf_scenarios.split(","))
        return _report(out / "rtf.md", md)
    results = {}
    for sc, seed in ((sc, seed) for sc in scenarios for seed in seeds):
        for r in robots:
            for s in sims:
                key = (r, sc, s) if seed == 0 else (r, sc, s, seed)
                path = result_path(out, r, sc, s, seed)
                if a.table_only:
                    if path.is_file():
                        results[key] = json.loads(path.read_text())
                    continue
                try:
                    m = run_one(r, sc, s, out, seed)
                except Exception as exc:  # a failing run is reported and the others go on
                    print(f"{r:6s} {sc:8s} {s:6s} seed {seed} ERROR {type(exc).__name__}: {exc}", flush=True)
                    continue
                results[key] = m
                print(f"{r:6s} {sc:8s} {s:6s} seed {seed} fell={m['fell']!s:5s} "
                      f"steps={m['steps_completed']}/{m['steps_planned']} rtf={m['real_time_factor']:.2f}", flush=True)
    md = ["# MuJoCo against Drake (bench/bench_drake.py)", "", f"python {sys.version.split()[0]}", "",
          table(results, robots, scenarios, sims, seeds), "", "Largest recovered push:", "", push_table(results, robots), ""]
    (out / "drake.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
