"""One run traced per tick: the trial a sweep would run, with what the README's fall narratives quote, into an .npz.

    PYTHONPATH=python python bench/trace_run.py rough --robot atlas --seed 13 --amplitude 0.05
    PYTHONPATH=python python bench/trace_run.py walk --robot atlas --steps 6 --speed 0.3 --duration 18 \\
        --push-direction 180 --push-phase 0.5 --impulse 40 --stepping
    PYTHONPATH=python python bench/trace_run.py stand --robot atlas --push 180:75@1.0 --stepping --duration 5
    PYTHONPATH=python python bench/trace_run.py rough --robot atlas --seed 1 --sim drake

The run is built as a sweep trial is (`locoqp.sweeps.adapter.trial_scenario`: the preset, the terrain of
``--seed`` / ``--amplitude``, the push of the trial's [push] table) in the simulator of ``--sim`` (mujoco, the
default, or drake: the same trial, controller and settings in Drake's plant, whose contact reading fills the same
fields) and run in the scenario's Python loop with an ``on_tick`` that copies, per tick t (the loop's own log gives
the rest):

- ``fn_points_N`` (n, 2, P): the measured normal force of each contact point (corner) of [left, right] foot (N);
- ``fn_feet_N`` (n, 2): the same reading's per-foot normal force (N);
- ``in_qp`` (n, 2): the foot is a contact of the tick's QP (the walking tick's active mask; planned contact for a
  controller without one);
- from the run's log: ``contact_plan``, ``contact_measured``, ``p_W_zmp`` / ``p_W_zmp_ref``, ``p_W_com`` /
  ``p_W_com_ref`` (m), ``path`` (0 warm start, 1 active set, 2 fallback solver, 3 safe fallback),
  ``torque_excess_Nm`` (the QP's torque beyond the limits, before the clamp), ``tau`` (N m);
- ``load_joint`` / ``load_ratio`` (n,): the joint with the largest |tau| / its limit (the limit on tau's side);
- ``q_joints`` (n, n_a): the measured joint positions (rad), for the joints at their position limits.

It prints: the fall (time, reason), each step's touch-down against its planned one (the run's step records: first
measured contact after mid swing), each landed foot's lowest and median normal force over the 0.3 s after its
touch-down and its lost contacts there (measured contact on one tick, off on the next), per planned single support
the measured ZMP against its reference (median and range of the difference), the
ticks where a corner's force changed by more than 500 N from the tick before, the largest |ZMP - reference|,
fallback ticks and torque excess (above 1e-6 N m: the QP's rounding is below it), and the joints at their torque
limit (|tau| >= 99.9 % of it) and at their position limits (within 1 mrad), the five with the most ticks.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

from locoqp.errors import LocoqpInputError
from locoqp.robots import Robot
from locoqp.scenarios import SCENARIOS
from locoqp.simulation.contacts import MAX_FOOT_POINTS
from locoqp.sweeps.adapter import trial_scenario

SIDES = ("left", "right")
JUMP_N = 500.0  # a corner's force change from one tick to the next that counts as a jump
AFTER_TOUCHDOWN_S = 0.3  # the window after a touch-down whose lowest load is reported
AT_LIMIT = 0.999  # |tau| at this share of its limit counts as at the limit
AT_POSITION_LIMIT_RAD = 1e-3  # a joint this close to a position limit is at it
EXCESS_NM = 1e-6  # torque excess above this counts (the QP's rounding is below it)
SHOWN = 5  # joints listed per limit kind


class TickTrace:
    """The loop's ``on_tick``: per tick the corner forces, the per-foot force, the QP's contacts; and the step
    records of every footstep plan the run followed (a recovery re-plans), with their planned touch-downs."""

    def __init__(self, robot, controller, n_ticks: int):
        self.controller = controller
        self.n_points = max(len(robot.feet[s].contact_points_F) for s in SIDES)
        if self.n_points > MAX_FOOT_POINTS:
            raise ValueError(f"robot {robot.name!r}: more than {MAX_FOOT_POINTS} contact points per foot")
        self.fn_points_N = np.zeros((n_ticks, 2, self.n_points))
        self.fn_feet_N = np.zeros((n_ticks, 2))
        self.in_qp = np.zeros((n_ticks, 2), dtype=bool)
        self._iq = robot.actuated_q_indices
        self.q_joints = np.zeros((n_ticks, len(self._iq)))
        self.n = 0
        self.plans = []  # [(step records, footsteps)] in the order the run followed them

    def __call__(self, t, q, v, tau, contacts) -> bool:
        k = self.n
        self.fn_points_N[k] = contacts.fn_points_N[:, :self.n_points]
        self.fn_feet_N[k] = contacts.fn_feet_N
        self.q_joints[k] = q[self._iq]
        ctrl = getattr(self.controller, "ctrl", None)
        if ctrl is not None and hasattr(ctrl, "report"):
            mask = ctrl.report.active_mask
            self.in_qp[k] = (bool(mask & 1), bool(mask & 2))
        else:
            self.in_qp[k] = self.controller.references(t)[2]
        records = getattr(self.controller, "records", None)
        if records is not None and (not self.plans or self.plans[-1][0] is not records):
            self.plans.append((records, list(self.controller.plan.footsteps.steps)))
        self.n += 1
        return False

    def steps(self) -> list:
        """[(plan number, step index, side, planned touch-down s, measured touch-down s or None)]."""
        return [(i, s.index, s.side.value, float(s.t_touchdown_s), r.t_touchdown_s)
                for i, (records, steps) in enumerate(self.plans) for r, s in zip(records, steps)]


def trial_params(args) -> dict:
    """The sweep trial's parameters (its [terrain] and [push] tables) from the command line; ValueError (naming
    the flag) for a malformed or impossible push."""
    params = {}
    if args.amplitude is not None:
        params["terrain"] = {"kind": "rough" if args.amplitude > 0 else "flat", "seed": args.seed,
                             "amplitude_m": args.amplitude}
    elif args.seed:
        params["terrain"] = {"kind": "rough", "seed": args.seed}
    push = {}
    if args.push:
        try:
            where, when = args.push.split("@")
            direction, impulse = where.split(":")
            push = {"direction_deg": float(direction), "impulse_Ns": float(impulse), "time_s": float(when)}
        except ValueError:
            raise ValueError(f"--push: expected DIR:IMPULSE@TIME (deg, N s, s), got {args.push!r}") from None
    elif args.impulse is not None:
        if SCENARIOS[args.scenario].task != "walk":
            raise ValueError(f"--impulse: a push timed on the gait needs a walk; {args.scenario!r} is not one "
                             "(use --push DIR:IMPULSE@TIME)")
        if not 0.0 <= args.push_phase < 1.0:
            raise ValueError(f"--push-phase: expected a gait phase in [0, 1), got {args.push_phase}")
        push = {"direction_deg": args.push_direction, "impulse_Ns": args.impulse, "phase": args.push_phase,
                "step": args.push_step}
    if push:
        if not (math.isfinite(push["impulse_Ns"]) and push["impulse_Ns"] > 0):
            raise ValueError(f"--impulse / --push: expected a positive finite impulse (N s), got {push['impulse_Ns']}")
        push["stepping"] = int(args.stepping)
        params["push"] = push
    return params


def trace(robot, scenario: str, params: dict, options: dict) -> tuple:
    """Run the trial with its per-tick trace: (RunResult, dict of per-tick arrays, step list of `TickTrace.steps`)."""
    sc = trial_scenario(robot, scenario, params, options).prepare()
    n_ticks = int(round(sc.duration_s / sc.plant.control_dt)) + 1
    tracer = TickTrace(robot, sc.controller, n_ticks)
    result = sc.run(on_tick=tracer)
    if result.error is not None:  # as a sweep trial: an exception that ended the loop is raised again
        raise result.error
    log = result.log.arrays()
    n = tracer.n
    out = {k: log[k][:n] for k in ("t_s", "contact_plan", "contact_measured", "p_W_zmp", "p_W_zmp_ref", "p_W_com",
                                     "p_W_com_ref", "path", "torque_excess_Nm", "tau", "f_W_feet")}
    out.update(fn_points_N=tracer.fn_points_N[:n], fn_feet_N=tracer.fn_feet_N[:n], in_qp=tracer.in_qp[:n],
               q_joints=tracer.q_joints[:n])
    lo, hi = np.asarray(robot.torque_lower), np.asarray(robot.torque_upper)
    tau = out["tau"]
    ratio = np.abs(tau) / np.where(tau >= 0, hi, -lo)
    out["load_joint"] = np.argmax(ratio, axis=1) if n else np.zeros(0, dtype=int)
    out["load_ratio"] = ratio[np.arange(n), out["load_joint"]]
    out["at_limit"] = ratio >= AT_LIMIT
    q = out["q_joints"]
    out["at_q_lower"] = q <= np.asarray(robot.q_lower) + AT_POSITION_LIMIT_RAD
    out["at_q_upper"] = q >= np.asarray(robot.q_upper) - AT_POSITION_LIMIT_RAD
    return result, out, tracer.steps()


def summary_lines(robot, result, tr: dict, steps: list) -> list:
    """The printed summary (module doc)."""
    m = result.metrics
    t = tr["t_s"]
    lines = [f"{robot.name} {m.scenario}: ended by {m.ended_by} at {t[-1] if len(t) else 0.0:.3f} s"
             + (f": {m.fall_reason}" if m.fell else "")
             + f"; steps {m.steps_completed}/{m.steps_planned}"]
    for plan, i, side, t_plan, t_meas in steps:
        if t_meas is None:
            if t_plan <= t[-1]:
                lines.append(f"  plan {plan} step {i} {side}: planned touch-down {t_plan:.3f} s, none measured")
            continue
        dt = t_meas - t_plan
        k = (t >= t_meas) & (t <= t_meas + AFTER_TOUCHDOWN_S)
        j = SIDES.index(side)
        low = tr["fn_feet_N"][k, j]
        lost = int((tr["contact_measured"][k, j][:-1] & ~tr["contact_measured"][k, j][1:]).sum())
        lowest = (f"lowest load {low.min():.0f} N at {t[k][np.argmin(low)]:.3f} s, median {np.median(low):.0f} N, "
                  f"{lost} lost contacts" if low.size else "no ticks after it")
        lines.append(f"  plan {plan} step {i} {side}: touch-down {t_meas:.3f} s, planned {t_plan:.3f} s "
                     f"({'late' if dt > 0 else 'early'} {abs(dt) * 1e3:.0f} ms); over {AFTER_TOUCHDOWN_S} s after it "
                     + lowest)
    jumps = np.abs(np.diff(tr["fn_points_N"], axis=0)).max(axis=2) if len(t) > 1 else np.zeros((0, 2))
    for j, side in enumerate(SIDES):
        hit = np.flatnonzero(jumps[:, j] > JUMP_N)
        if hit.size:
            lines.append(f"  {side} foot: {hit.size} ticks with a corner-force jump > {JUMP_N:.0f} N "
                         f"({t[hit[0] + 1]:.3f}-{t[hit[-1] + 1]:.3f} s), largest {jumps[:, j].max():.0f} N; "
                         f"largest corner force {tr['fn_points_N'][:, j].max():.0f} N")
        else:
            lines.append(f"  {side} foot: no corner-force jump > {JUMP_N:.0f} N")
    lines += _single_supports(t, tr)
    err = np.linalg.norm(tr["p_W_zmp"] - tr["p_W_zmp_ref"], axis=1)
    if np.isfinite(err).any():
        k = int(np.nanargmax(err))
        d = tr["p_W_zmp"][k] - tr["p_W_zmp_ref"][k]
        lines.append(f"  largest |ZMP - reference| {err[k]:.3f} m at {t[k]:.3f} s (dx {d[0]:+.3f}, dy {d[1]:+.3f} m)")
    if len(t):
        c = tr["p_W_com"][-1, :2] - tr["p_W_com_ref"][-1, :2]
        lines.append(f"  COM - reference at the end: dx {c[0]:+.3f}, dy {c[1]:+.3f} m")
    path = tr["path"]
    exc = tr["torque_excess_Nm"]
    lines.append(f"  solver: {int((path == 2).sum())} fallback-solver ticks, {int((path == 3).sum())} safe-fallback "
                 f"ticks; torque excess > {EXCESS_NM:g} N m on {int((exc > EXCESS_NM).sum())} ticks "
                 f"(max {exc.max() if len(exc) else 0:.3g} N m)")
    names, q = robot.actuated_joint_names, tr["q_joints"]
    lines.append("  at the torque limit: " + _at_limit(names, t, tr["at_limit"], None))
    lines.append("  at the lower position limit: " + _at_limit(names, t, tr["at_q_lower"], q))
    lines.append("  at the upper position limit: " + _at_limit(names, t, tr["at_q_upper"], q))
    return lines


def _single_supports(t, tr) -> list:
    """Per planned single support (one foot in ``contact_plan``): measured ZMP - reference, median and range."""
    plan = tr["contact_plan"]
    single = plan.sum(axis=1) == 1
    edges = np.flatnonzero(np.diff(np.concatenate(([0], single.astype(int), [0]))))
    out = []
    for a, b in zip(edges[::2], edges[1::2]):
        d = tr["p_W_zmp"][a:b] - tr["p_W_zmp_ref"][a:b]
        d = d[np.isfinite(d).all(axis=1)]
        if not len(d):
            continue
        side = SIDES[int(np.argmax(plan[a]))]
        out.append(f"  single support on {side} {t[a]:.3f}-{t[b - 1]:.3f} s: ZMP - reference dx median "
                   f"{np.median(d[:, 0]):+.3f} ({d[:, 0].min():+.3f}..{d[:, 0].max():+.3f}), dy median "
                   f"{np.median(d[:, 1]):+.3f} ({d[:, 1].min():+.3f}..{d[:, 1].max():+.3f}) m")
    return out


def _at_limit(names, t, at, q) -> str:
    """The SHOWN joints with the most ticks in ``at`` (n, n_a): ticks, the first, and q there (rad) unless q is None."""
    hits = sorted(((int(at[:, i].sum()), i) for i in range(at.shape[1]) if at[:, i].any() and not at[:, i].all()),
                  reverse=True)  # a joint at its limit on every tick (a gripper at rest) is left out
    parts = []
    for n, i in hits[:SHOWN]:
        k = int(np.argmax(at[:, i]))
        where = f" ({q[k, i]:+.3f} rad)" if q is not None else ""
        parts.append(f"{names[i]} {n} ticks from {t[k]:.3f} s{where}")
    more = f" and {len(hits) - SHOWN} more joints" if len(hits) > SHOWN else ""
    return (", ".join(parts) + more) or "none"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenario", choices=list(SCENARIOS), help="a preset of locoqp.scenarios")
    ap.add_argument("--robot", default="talos")
    ap.add_argument("--seed", type=int, default=0, help="terrain seed (rough ground)")
    ap.add_argument("--amplitude", type=float, help="height-field amplitude (m); 0: flat")
    ap.add_argument("--steps", type=int, help="footsteps (default the preset's)")
    ap.add_argument("--speed", type=float, help="walking speed (m/s, default the preset's)")
    ap.add_argument("--duration", type=float, help="run length (s, default the preset's)")
    ap.add_argument("--push", help="DIR:IMPULSE@TIME: a push from direction DIR (deg from +x towards +y) of "
                                   "IMPULSE N s at TIME s")
    ap.add_argument("--impulse", type=float, help="a push timed on the gait, as the walking push sweeps (N s)")
    ap.add_argument("--push-direction", type=float, default=0.0, help="deg, with --impulse")
    ap.add_argument("--push-phase", type=float, default=0.0, help="gait phase in [0, 1) of the stride, with --impulse")
    ap.add_argument("--push-step", type=int, default=2, help="the stride's first footstep, with --impulse")
    ap.add_argument("--stepping", action="store_true", help="recover from the push by stepping")
    ap.add_argument("--sim", choices=("mujoco", "drake"), default="mujoco",
                    help="simulator of the traced run (default mujoco; drake needs the drake extra)")
    ap.add_argument("--out", help="the trace's .npz (default: none written)")
    args = ap.parse_args(argv)
    if args.seed < 0:
        ap.error(f"--seed: expected a non-negative integer, got {args.seed}")
    for name in ("amplitude", "speed", "duration"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v >= 0):
            ap.error(f"--{name}: expected a finite non-negative number, got {v}")
    if args.out and not os.path.isdir(os.path.dirname(os.path.abspath(args.out))):
        ap.error(f"--out: the folder of {args.out!r} does not exist")
    options = {"duration_s": args.duration, "steps": args.steps, "speed_mps": args.speed, "simulator": args.sim}
    try:
        params = trial_params(args)
    except ValueError as e:
        ap.error(str(e))
    try:  # a robot, or trial parameters, the scenario layer rejects (TrialError, ScenarioError: one line each)
        robot = Robot.load(args.robot)
        result, tr, steps = trace(robot, args.scenario, params, options)
    except LocoqpInputError as e:
        ap.error(str(e))
    print("\n".join(summary_lines(robot, result, tr, steps)))
    if args.out:
        np.savez_compressed(args.out, joint_names=np.array(robot.actuated_joint_names), **tr)
        print(f"trace: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
