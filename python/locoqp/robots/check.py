"""``locoqp robot check CONFIG.toml``: validate a robot config, print its robot card, draw its nominal pose and run
a short stand and a 4-step walk in MuJoCo.

The card shows what the controller will use, with every derived default: mass, degrees of freedom, torque limits,
the support polygon, the COM heights, the legs found in the kinematic tree, the step limits (``StepLimits.from_robot``)
and the gains and weights (``locoqp.robots.controllers``). A bad config raises `RobotConfigError` (one line naming
the field; the CLI exits with code 2); a smoke test that falls makes the command exit with code 1.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure

from locoqp.control.whole_body import WholeBodyController
from locoqp.planning.footsteps import StepLimits
from locoqp.scenarios import walking as W
from locoqp.scenarios.runner import run_loop
from locoqp.scenarios.standing import StandingController
from locoqp.simulation import Plant
from locoqp.simulation.scene import drop_unsupported_meshes

from .derived import GAIN_NAMES
from .references import posture_at_com_height
from .robot import Robot, convex_hull_2d
from .statics import KNEE_TORQUE_FRACTION, static_knee_torque_ratio

STAND_S = 2.0
WALK_STEPS = 4


def qp_parameters_line(robot) -> str:
    """The weights and gains the compiled whole-body controller holds when built for ``robot`` (what reached it)."""
    p = WholeBodyController(robot).core.params
    w, kp, kd = (np.asarray(x) for x in (p.posture_weight, p.kp, p.kd))
    return (f"posture weight joints {w[6]:g}, base x/y {w[0]:g}, z {w[2]:g}, rotation {w[3]:g}; kp joints {kp[6]:g}, "
            f"base {kp[0]:g}; kd joints {kd[6]:g}, base {kd[0]:g}; force_weight {p.force_weight:g}; fallback kp "
            f"{p.fallback_kp:g}, kd {p.fallback_kd:g}; slack_weight {p.slack_weight:g}, slack_bound_mps2 "
            f"{p.slack_bound_mps2:g}; contact_velocity_gain {p.contact_velocity_gain:g}")


def gains_lines(robot) -> list:
    """The gains and QP weights, each with its source: the config's value (with what would be derived, for
    comparison) or derived from the robot (`derived.resolve_gains`: Talos' scaled by COM height, mass and knee
    torque)."""
    g, src = robot.gains, robot.gains_source
    derived = robot.derived_gains()

    def cell(key, value, alone):
        return f"{key} {value:.4g}" + ("" if src[key] == "derived" else f" (config; derived {alone:.4g})")

    lines = [f"  gains and QP weights (derived: Talos' scaled by walking COM height {robot.walking_com_height_m:.3f} m "
             f"and mass {robot.mass_kg:.1f} kg, the force weight by the knee's torque limit over that height, see "
             "locoqp.robots.derived):",
             "    gains: " + ", ".join(cell(k, getattr(g, k), getattr(derived, k)) for k in GAIN_NAMES),
             "    weights: " + ", ".join(cell(f"weights.{k}", v, derived.weights[k]) for k, v in g.weights.items())]
    scale = sorted(g.pd_scale.items(), key=lambda kv: kv[1])[:4]
    lines.append(f"    pd_scale ({src['pd_scale']}): " + (", ".join(f"{n} {v:.3g}" for n, v in scale) + ", ..."
                                                        if scale else "none"))
    return lines


def robot_card(robot) -> str:
    """The robot card (plain text, one fact a line)."""
    s = robot.structure
    P = robot.contact_points_world(robot.q_nominal)
    hull = convex_hull_2d(np.vstack([P["left"][:, :2], P["right"][:, :2]]))
    lines = [
        f"robot {robot.name}: {robot.urdf_path}",
        f"  mass {robot.mass_kg:.3f} kg; DOF nq {robot.nq}, nv {robot.nv}, actuated {robot.nu}",
        f"  COM height: nominal {robot.com_nominal_W[2]:.3f} m, walking {robot.walking_com_height_m:.3f} m",
        f"  leg length (reach) {s.leg_length_m:.3f} m, hip height {s.hip_height_m:.3f} m, knee height "
        f"{s.knee_height_m:.3f} m; foot {s.foot_length_m:.3f} x {s.foot_width_m:.3f} m; stance width "
        f"{s.stance_width_m:.3f} m",
    ]
    for side in ("left", "right"):
        lines.append(f"  {side} leg (root -> {robot.feet[side].frame}): {', '.join(s.leg_joints[side])} "
                     f"(knee {s.knee_joint[side]})")
    ratio = static_knee_torque_ratio(robot, posture_at_com_height(robot, robot.walking_com_height_m))
    lines.append("  sole centres (foot frame, m; the point footsteps place): " + ", ".join(
        f"{side} {np.round(robot.feet[side].sole_center_F, 4).tolist()}" for side in ("left", "right"))
        + f"; at the walking height a knee holds the weight on one sole with {100 * ratio:.0f} % of its limit "
        f"(derived heights keep it within {100 * KNEE_TORQUE_FRACTION:.0f} %)")
    roles = {}
    for n, r in s.joint_roles.items():
        roles.setdefault(r, []).append(n)
    lines.append("  chains: " + "; ".join(f"{r} {len(v)}" for r, v in sorted(roles.items())))
    lines.append("  support polygon (W, m): " + ", ".join(f"({x:.3f}, {y:.3f})" for x, y in hull))
    lines.append("  torque limits (N m), velocity limits (rad/s):")
    for n, lo, hi, vel in zip(robot.actuated_joint_names, robot.torque_lower, robot.torque_upper, robot.velocity_limit):
        lines.append(f"    {n:28s} [{lo:9.2f}, {hi:9.2f}]  {'none' if not np.isfinite(vel) else f'{vel:.3g}'}")
    L = StepLimits.from_robot(robot)
    lines.append("  step limits (StepLimits.from_robot):")
    for f in dataclasses.fields(L):
        if f.name != "foot_polygon":
            lines.append(f"    {f.name:28s} {getattr(L, f.name):.4g}")
    lines += gains_lines(robot)
    lines.append("  as the whole-body QP got them: " + qp_parameters_line(robot))
    dropped = drop_unsupported_meshes(robot.urdf_xml)[1] if robot.mjcf_path is None else []
    notes = list(robot.notes)
    if dropped:
        kinds = ", ".join(sorted({Path(f).suffix for f in dropped}))
        notes.append(f"MuJoCo cannot decode {len(dropped)} mesh files ({kinds}): the plant leaves them out; the feet "
                     "stand on the contact points (drawn as boxes)")
    for note in notes:
        lines.append(f"  note: {note}")
    return "\n".join(lines)


def draw_nominal_pose(robot, path) -> Path:
    """A side view (x-z), a front view (y-z) and a top view of the nominal pose: the kinematic tree as segments
    between joint origins, the contact points (red), the COM (black) and the support polygon. Writes a PNG."""
    m = robot.model
    d = m.createData()
    pin.forwardKinematics(m, d, robot.q_nominal)
    o = np.array([d.oMi[j].translation for j in range(m.njoints)])
    P = robot.contact_points_world(robot.q_nominal)
    pts = np.vstack([P["left"], P["right"]])
    com = robot.com_nominal_W
    fig = Figure(figsize=(13, 5))
    axes = fig.subplots(1, 3)
    for ax, (i, j, name) in zip(axes[:2], ((0, 2, "side (x-z)"), (1, 2, "front (y-z)"))):
        for k in range(2, m.njoints):
            p = m.parents[k]
            ax.plot([o[p, i], o[k, i]], [o[p, j], o[k, j]], "-o", color="0.4", ms=2, lw=1)
        ax.plot(pts[:, i], pts[:, j], "rs", ms=5, label="contact points")
        ax.plot(com[i], com[j], "ko", ms=8, label="COM")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_aspect("equal")
        ax.set_title(f"{robot.name}: {name}")
    hull = convex_hull_2d(pts[:, :2])
    axes[2].fill(hull[:, 0], hull[:, 1], alpha=0.3, label="support polygon")
    axes[2].plot(pts[:, 0], pts[:, 1], "rs", ms=5)
    axes[2].plot(com[0], com[1], "ko", ms=8)
    axes[2].set_aspect("equal")
    axes[2].set_title("top (x-y)")
    axes[0].legend(loc="upper left", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


def smoke_tests(robot) -> dict:
    """A short stand (STAND_S) and a WALK_STEPS straight walk in MuJoCo: {"stand": {...}, "walk": {...}}."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the meshes note is on the card already
        plant = Plant(robot, visual_meshes=False)
    plant.reset(robot.q_nominal)
    stand = run_loop(plant, robot, StandingController(robot), STAND_S, scenario="check-stand")
    out["stand"] = {"fell": stand.fell, "duration_s": STAND_S}
    fp, _ = W.plan_footsteps(robot, "straight", steps=WALK_STEPS, speed_mps=0.5 * robot.walking.max_step_length
                             / (robot.walking.single_support_s + robot.walking.double_support_s))
    plan = W.build_plan(robot, fp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plant = Plant(robot, visual_meshes=False)
    run = W.run_walk(robot, plan, plant, scenario="check-walk")
    out["walk"] = {"fell": run.outcome.fell, "steps_completed": run.summary["steps_completed"],
                   "steps_planned": run.summary["steps_planned"]}
    return out


def check(config: str, out_dir: str | None = None, smoke: bool = True, echo=print) -> int:
    """The command: 0 if the config loads and the smoke tests pass, 1 if a smoke test fails (a bad config raises
    RobotConfigError)."""
    robot = Robot.load(config)
    echo(robot_card(robot))
    folder = Path(out_dir) if out_dir else Path("results") / "robot_check" / robot.name
    png = draw_nominal_pose(robot, folder / "nominal_pose.png")
    echo(f"  picture of the nominal pose: {png}")
    if not smoke:
        return 0
    res = smoke_tests(robot)
    st, wk = res["stand"], res["walk"]
    echo(f"  smoke test: stand {st['duration_s']:.0f} s: {'FELL' if st['fell'] else 'ok'}; walk {WALK_STEPS} steps: "
         f"{'FELL' if wk['fell'] else 'ok'}, {wk['steps_completed']}/{wk['steps_planned']} steps landed")
    ok = not st["fell"] and not wk["fell"] and wk["steps_completed"] == wk["steps_planned"]
    return 0 if ok else 1
