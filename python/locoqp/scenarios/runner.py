"""The closed loop of a scenario: robot -> plant -> controller, one control tick at a time, logged.

A controller here is anything with ``step(t, q, v) -> tau`` (tau over the robot's actuated joints, N m),
``last_info`` (a ``locoqp._control.TickInfo``) and ``references(t)`` returning the nominal COM position
(3,) in W (m), the ZMP reference (2,) in W (m) and the planned contact state (left, right) of the tick.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from locoqp.simulation.plant import combined_cop_W
from locoqp.reports.log import (
    PATH_ACTIVE_SET,
    PATH_FALLBACK_SOLVER,
    PATH_SAFE_FALLBACK,
    PATH_WARM_START,
    RunLog,
)

_QP_PATH_CODES = {"WarmStart": PATH_WARM_START, "ActiveSet": PATH_ACTIVE_SET, "Fallback": PATH_FALLBACK_SOLVER}


@dataclass
class LoopOutcome:
    """What the loop saw: the log, whether the robot fell (and when), the loop's wall time (without video
    rendering and viewer time, which ``extras["render_time_s"]`` holds), interruption."""

    log: RunLog
    fell: bool
    fall_time_s: float | None
    wall_time_s: float
    interrupted: bool
    final_q: np.ndarray
    extras: dict = field(default_factory=dict)


def fall_detected(plant, robot, base_height_m: float, nominal_base_height_m: float) -> bool:
    """Fallen: the base sank below ``robot.fall_height_m`` (the hips down by a thigh from the nominal base height
    above the ground), or a body other than the feet pushes on the terrain with more than 5 N."""
    return base_height_m < robot.fall_height_m(nominal_base_height_m) or plant.non_foot_contact_force_N() > 5.0


def tick_path_code(info) -> int:
    """The solver-path code of a tick for the log (see ``locoqp.reports.log``)."""
    if info.status != "Optimal":
        return PATH_SAFE_FALLBACK
    return _QP_PATH_CODES[info.qp_path]


def run_loop(plant, robot, controller, duration_s: float, *, scenario: str, progress=None, on_tick=None,
             stop_on_fall: bool = True, video=None, viewer=None) -> LoopOutcome:
    """Run the closed loop for ``duration_s`` of simulated time.

    on_tick(t, q, v, tau), if given, is called after each control step (before the plant steps).
    video: a ``VideoRecorder`` (captures at its own frame rate); viewer: a passive MuJoCo viewer handle.
    Ctrl-C ends the loop early; the outcome says so and holds the ticks done.
    """
    log = RunLog(robot=robot.name, scenario=scenario, tau_lower=np.asarray(robot.torque_lower),
                 tau_upper=np.asarray(robot.torque_upper))
    q0, _ = plant.true_state()
    if hasattr(controller, "support_polygons"):
        log.support_polygons.extend(controller.support_polygons(q0))
    nominal_base_height = float(q0[2] - plant.terrain.height(q0[0], q0[1]))
    t0 = plant.time
    n_ticks = int(round(duration_s / plant.control_dt))
    fell, fall_time, interrupted = False, None, False
    render_s = 0.0  # video and viewer time, kept out of the loop's wall time (the real-time factor)
    wall_start = time.perf_counter()
    try:
        for k in range(n_ticks):
            t = plant.time
            q, v = plant.state()
            tau = controller.step(t, q, v)
            info = controller.last_info
            if on_tick is not None:
                on_tick(t, q, v, tau)
            q_true, _ = plant.true_state()
            feet = plant.foot_contacts()
            cop = combined_cop_W(feet)  # from the contacts just measured (not a second contact pass)
            com_ref, zmp_ref, contact_plan = controller.references(t)
            base_height = float(q_true[2] - plant.terrain.height(q_true[0], q_true[1]))
            log.append(
                t_s=t,
                p_W_com=plant.com_W(),
                p_W_com_ref=np.asarray(com_ref, dtype=float),
                p_W_zmp=np.full(2, np.nan) if cop is None else np.asarray(cop[:2], dtype=float),
                p_W_zmp_ref=np.asarray(zmp_ref, dtype=float),
                contact_plan=np.asarray(contact_plan, dtype=bool),
                contact_measured=np.array([feet["left"].in_contact, feet["right"].in_contact]),
                f_W_feet=np.array([feet["left"].force_W, feet["right"].force_W]),
                tau=np.array(tau, dtype=float),
                torque_excess_Nm=info.torque_violation_Nm,
                solve_time_s=info.time_solve_s,
                control_time_s=info.time_total_s,
                iterations=info.qp_iterations,
                path=tick_path_code(info),
                base_height_m=base_height,
            )
            plant.step(tau)
            if video is not None or viewer is not None:
                t_render = time.perf_counter()
                if video is not None:
                    video.capture()
                if viewer is not None:
                    if not viewer.is_running():
                        interrupted = True
                        break
                    viewer.sync()
                render_s += time.perf_counter() - t_render
            if fall_detected(plant, robot, base_height, nominal_base_height):
                fell, fall_time = True, t
                if stop_on_fall:
                    break
            if progress is not None and k % 50 == 0:
                progress((t - t0) / duration_s)
    except KeyboardInterrupt:
        interrupted = True
    if progress is not None:
        progress(1.0)
    q_final, _ = plant.true_state()
    return LoopOutcome(log=log, fell=fell, fall_time_s=fall_time,
                       wall_time_s=time.perf_counter() - wall_start - render_s,
                       interrupted=interrupted, final_q=q_final, extras={"render_time_s": render_s})
