"""Metrics of a run: the stable schema written by ``locoqp run ... --json FILE``.

Schema ``locoqp.run/1``; every field is always present (``null`` where it does not apply):

=============================  ===========================================================================
field                          meaning
=============================  ===========================================================================
schema                         "locoqp.run/1"
robot, scenario                names as given on the command line
seed                           random seed of the run (terrain, noise)
fell                           true if the base dropped below the robot's fall height or a non-foot
                               body touched the ground
sim_time_s                     simulated time (s)
wall_time_s                    wall-clock time of the closed loop (s), without video rendering and viewer time
real_time_factor               sim_time_s / wall_time_s
distance_m                     horizontal distance the COM travelled from start to end (m)
steps_planned                  footsteps in the plan (0 for standing scenarios)
steps_completed                footsteps whose touch-down happened before the run ended
goal_error_m, goal_error_yaw   final error to the goal pose (m, rad) of the walking frame: the midpoint of the
                               two feet and their mean yaw, as measured in the simulator; null without a goal
zmp_tracking_rms_m             RMS of measured ZMP - reference ZMP over ticks with contact (m)
com_tracking_rms_m             RMS of measured COM - nominal COM (horizontal) (m)
solve_time_us                  {median, p99, max} of the per-tick QP solve time (us)
control_step_time_us           {median, p99, max} of model update + QP build + solve (us)
warm_start_fraction            fraction of ticks solved by the warm-started active set alone
iteration_histogram            {iterations: number of ticks}
fallback_count                 ticks solved by the fallback solver (ProxQP)
safe_fallback_count            ticks where the controller used its safe fallback torques
torque_limit_violations        ticks whose QP torque exceeded [tau_lower, tau_upper] before the clamp by more
                               than the acceptance tolerance (WholeBodyControllerParams.torque_limit_tolerance_Nm,
                               1e-5 N m), or whose commanded torque left the limits (must be 0)
largest_recovered_push_Ns      {direction: impulse} for push scenarios, else null (without a step)
largest_recovered_push_with_steps_Ns  {direction: impulse} recovered with steps (push preset), else null
fall_predicted_at_s            first time the capture point was beyond every reachable step (controllers that
                               step, `locoqp.control.walking`), else null
recovery_steps                 recovery steps re-planned on the tick (controllers that step), else null
ended_by                       "completed", "fell", "interrupted" (Ctrl-C, viewer closed) or "error: ..." (an
                               exception in the loop): the metrics always cover the ticks that ran
loop_time_us                   {median, p99, max} of the wall time of a whole loop tick (state, contact read,
                               fall check, controller, log row, plant step) (us)
controller_call_time_us        {median, p99, max} of the controller call as the loop sees it (us)
sim_step_time_us               {median, p99, max} of the simulator's own step (MuJoCo's mj_step) (us)
loop_to_sim_step_ratio         {"loop": median loop tick / median mj_step, "loop_without_controller": median
                               (loop tick - controller call) / median mj_step}, measured in the same run
simulator                      "mujoco" or "drake" (``locoqp run --sim``)
fall_reason                    why the run counts as a fall (the base below the fall height, a non-foot body on
                               the ground, or the simulator's divergence: a non-finite state, Drake's contact
                               solver failing), one line; null unless fell
=============================  ===========================================================================
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from locoqp.reports.log import PATH_FALLBACK_SOLVER, PATH_SAFE_FALLBACK, PATH_WARM_START, RunLog

SCHEMA_VERSION = "locoqp.run/1"


@dataclass
class RunMetrics:
    schema: str
    robot: str
    scenario: str
    seed: int
    fell: bool
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    distance_m: float
    steps_planned: int
    steps_completed: int
    goal_error_m: float | None
    goal_error_yaw: float | None
    zmp_tracking_rms_m: float | None
    com_tracking_rms_m: float | None
    solve_time_us: dict
    control_step_time_us: dict
    warm_start_fraction: float
    iteration_histogram: dict
    fallback_count: int
    safe_fallback_count: int
    torque_limit_violations: int
    largest_recovered_push_Ns: dict | None
    ended_by: str = "completed"
    largest_recovered_push_with_steps_Ns: dict | None = None
    fall_predicted_at_s: float | None = None
    recovery_steps: int | None = None
    loop_time_us: dict | None = None
    controller_call_time_us: dict | None = None
    sim_step_time_us: dict | None = None
    loop_to_sim_step_ratio: dict | None = None
    simulator: str = "mujoco"
    fall_reason: str | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def _time_stats_us(seconds: np.ndarray) -> dict:
    if seconds.size == 0:
        return {"median": None, "p99": None, "max": None}
    us = seconds * 1e6
    return {
        "median": float(np.median(us)),
        "p99": float(np.percentile(us, 99)),
        "max": float(np.max(us)),
    }


def _rms(x: np.ndarray) -> float | None:
    if x.size == 0:
        return None
    return float(math.sqrt(np.mean(np.sum(x * x, axis=-1))))


def compute_metrics(
    log: RunLog,
    *,
    seed: int,
    fell: bool,
    wall_time_s: float,
    steps_planned: int = 0,
    steps_completed: int = 0,
    goal_error_m: float | None = None,
    goal_error_yaw: float | None = None,
    largest_recovered_push_Ns: dict | None = None,
    ended_by: str = "completed",
    largest_recovered_push_with_steps_Ns: dict | None = None,
    fall_predicted_at_s: float | None = None,
    recovery_steps: int | None = None,
    simulator: str = "mujoco",
    fall_reason: str | None = None,
    torque_tolerance: float = 1e-6,
    torque_excess_tolerance_Nm: float = 1e-5,
) -> RunMetrics:
    """Summarise a run log into the ``locoqp.run/1`` schema."""
    a = log.arrays()
    n = len(log)
    sim_time = float(a["t_s"][-1] - a["t_s"][0]) if n > 1 else 0.0
    if n:
        com = a["p_W_com"]
        distance = float(np.linalg.norm(com[-1, :2] - com[0, :2]))
        zmp_err = a["p_W_zmp"] - a["p_W_zmp_ref"]
        in_contact = np.all(np.isfinite(zmp_err), axis=1)
        zmp_rms = _rms(zmp_err[in_contact])
        com_rms = _rms(a["p_W_com"][:, :2] - a["p_W_com_ref"][:, :2])
        tau = a["tau"]
        commanded_out = np.any((tau < log.tau_lower - torque_tolerance) | (tau > log.tau_upper + torque_tolerance), axis=1)
        violations = int(np.sum(commanded_out | (a["torque_excess_Nm"] > torque_excess_tolerance_Nm)))
        paths = a["path"].astype(int)
        iters, counts = np.unique(a["iterations"].astype(int), return_counts=True)
        histogram = {str(int(i)): int(c) for i, c in zip(iters, counts)}
    else:
        distance, zmp_rms, com_rms, violations = 0.0, None, None, 0
        paths = np.zeros(0, dtype=int)
        histogram = {}
    return RunMetrics(
        schema=SCHEMA_VERSION,
        robot=log.robot,
        scenario=log.scenario,
        seed=int(seed),
        fell=bool(fell),
        sim_time_s=sim_time,
        wall_time_s=float(wall_time_s),
        real_time_factor=(sim_time / wall_time_s) if wall_time_s > 0 else 0.0,
        distance_m=distance,
        steps_planned=int(steps_planned),
        steps_completed=int(steps_completed),
        goal_error_m=goal_error_m,
        goal_error_yaw=goal_error_yaw,
        zmp_tracking_rms_m=zmp_rms,
        com_tracking_rms_m=com_rms,
        solve_time_us=_time_stats_us(a["solve_time_s"] if n else np.zeros(0)),
        control_step_time_us=_time_stats_us(a["control_time_s"] if n else np.zeros(0)),
        warm_start_fraction=float(np.mean(paths == PATH_WARM_START)) if n else 0.0,
        iteration_histogram=histogram,
        fallback_count=int(np.sum(paths == PATH_FALLBACK_SOLVER)),
        safe_fallback_count=int(np.sum(paths == PATH_SAFE_FALLBACK)),
        torque_limit_violations=violations,
        largest_recovered_push_Ns=largest_recovered_push_Ns,
        ended_by=ended_by,
        largest_recovered_push_with_steps_Ns=largest_recovered_push_with_steps_Ns,
        fall_predicted_at_s=fall_predicted_at_s,
        recovery_steps=recovery_steps,
        simulator=simulator,
        fall_reason=fall_reason if fell else None,
        **loop_figures(a),
    )


def loop_figures(a: dict) -> dict:
    """The loop's per-tick timing figures (see the schema) from a log's arrays (``RunLog.arrays()``)."""
    loop, call, sim = a["loop_time_s"], a["controller_time_s"], a["sim_step_time_s"]
    sim_median = float(np.median(sim)) if sim.size else 0.0
    ratio = None
    if sim_median > 0:
        ratio = {"loop": float(np.median(loop)) / sim_median,
                 "loop_without_controller": float(np.median(loop - call)) / sim_median}
    return {"loop_time_us": _time_stats_us(loop), "controller_call_time_us": _time_stats_us(call),
            "sim_step_time_us": _time_stats_us(sim), "loop_to_sim_step_ratio": ratio}
