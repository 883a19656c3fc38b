"""The closed loop of a scenario: robot -> plant -> controller, one control tick at a time, logged.

A controller here is anything with ``step(t, q, v, contacts) -> tau`` (``contacts``: the tick's
`locoqp.simulation.contacts.ContactReading`; tau over the robot's actuated joints, N m), ``last_info``
(a ``locoqp._control.TickInfo``, or None for a controller without a QP) and ``references(t)`` returning
the nominal COM position (3,) in W (m), the ZMP reference (2,) in W (m) and the planned contact state
(left, right) of the tick.

One tick of :func:`run_loop` does only this: read the state, read the contacts once in bulk
(``plant.read_contacts``, into a reused buffer), check for a fall (base height and non-foot contact force
from that same read), call the controller, write the tick's row into the log's preallocated arrays, step
the plant. Per tick it times the whole tick, the controller call (``step``, ``last_info`` and
``references``: the controller's work) and the simulator's own step
(``plant.last_sim_step_s``): `locoqp run` and ``bench/bench_sim.py`` report these same figures.

A run of the C++ walking tick in a MuJoCo plant (flat ground, true state, no drag, nothing per tick in Python; pushes
are applied in C++) runs these same ticks in C++ (`locoqp.simulation.mujoco_loop`): the same rows, bit for bit, and
the same figures, timed in C++.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from locoqp.reports.log import (
    PATH_ACTIVE_SET,
    PATH_FALLBACK_SOLVER,
    PATH_SAFE_FALLBACK,
    PATH_WARM_START,
    RunLog,
)
from locoqp.simulation.contacts import ContactReading
from locoqp.simulation.plant_checks import SimulationDiverged
from locoqp.simulation.mujoco_loop import compiled_walking_loop

_QP_PATH_CODES = {"WarmStart": PATH_WARM_START, "ActiveSet": PATH_ACTIVE_SET, "Fallback": PATH_FALLBACK_SOLVER}
FALL_CONTACT_FORCE_N = 5.0  # fallen: a body other than the feet pushes on the ground with more than this
PROGRESS_TICKS = 50  # ticks between progress reports


@dataclass
class LoopOutcome:
    """What the loop saw: the log, whether the robot fell (when, and why: `fall_reason`'s line, or the
    simulator's `SimulationDiverged` message), the loop's wall time (without video rendering and viewer time,
    which ``extras["render_time_s"]`` holds), interruption."""

    log: RunLog
    fell: bool
    fall_time_s: float | None
    wall_time_s: float
    interrupted: bool
    final_q: np.ndarray
    extras: dict = field(default_factory=dict)
    fall_reason: str | None = None


def fall_detected(robot, base_height_m: float, nominal_base_height_m: float, contacts: ContactReading) -> bool:
    """Fallen: the base sank below ``robot.fall_height_m`` (the hips down by a thigh from the nominal base height
    above the ground), or a body other than the feet pushes on the terrain with more than 5 N (from the tick's
    contact reading)."""
    return (base_height_m < robot.fall_height_m(nominal_base_height_m)
            or contacts.non_foot_force_N > FALL_CONTACT_FORCE_N)


def fall_reason(robot, base_height_m: float, nominal_base_height_m: float, contacts: ContactReading) -> str | None:
    """Which of `fall_detected`'s two tests holds, as one line (None: neither)."""
    low = robot.fall_height_m(nominal_base_height_m)
    if base_height_m < low:
        return f"the base is {base_height_m:.3f} m above the ground, below the fall height {low:.3f} m"
    if contacts.non_foot_force_N > FALL_CONTACT_FORCE_N:
        return (f"a body other than the feet pushes on the ground with {contacts.non_foot_force_N:.1f} N "
                f"(> {FALL_CONTACT_FORCE_N:g} N)")
    return None


def tick_path_code(info) -> int:
    """The solver-path code of a tick for the log (see ``locoqp.reports.log``; -1: a controller without a QP)."""
    if info is None:
        return -1
    if info.status != "Optimal":
        return PATH_SAFE_FALLBACK
    return _QP_PATH_CODES[info.qp_path]


def run_loop(plant, robot, controller, duration_s: float, *, scenario: str, progress=None, on_tick=None,
             stop_on_fall: bool = True, video=None, viewer=None, log: RunLog | None = None,
             clock=time.perf_counter, compiled: bool = True) -> LoopOutcome:
    """Run the closed loop for ``duration_s`` of simulated time (see the module doc for one tick).

    on_tick(t, q, v, tau, contacts), if given, is called after each control step (before the plant steps);
    when it returns True, the loop ends after that tick's step.
    video: a ``VideoRecorder`` (captures at its own frame rate); viewer: a passive MuJoCo viewer handle.
    log: the `RunLog` to fill (default a new one); it holds every tick done, also when the loop ends early.
    clock: the clock of the per-tick timings (default wall time; ``time.thread_time`` gives CPU time, which
    a busy machine disturbs less); the plant's ``timer`` is set to it for the run. The outcome's
    ``wall_time_s`` is wall time in any case.
    compiled: run the ticks in C++ where `locoqp.simulation.mujoco_loop.compiled_walking_loop` applies (a walk in
    MuJoCo without on_tick, video or viewer: the same tick, the same figures); False: always the Python loop.
    ``extras["loop"]`` says which ran ("C++" or "Python").
    Ctrl-C ends the loop early; the outcome says so and holds the ticks done. A `SimulationDiverged` of the
    plant's step (non-finite state, Drake's contact solver failing) is a fall at that time, its message the
    reason. Any other exception in the loop propagates, with the ticks done in ``log`` (the caller can still
    report them).
    """
    if log is None:
        log = RunLog(robot=robot.name, scenario=scenario, tau_lower=np.asarray(robot.torque_lower),
                     tau_upper=np.asarray(robot.torque_upper))
    q0, _ = plant.true_state()
    if hasattr(controller, "support_polygons"):
        log.support_polygons.extend(controller.support_polygons(q0))
    terrain = plant.terrain
    ground = (lambda x, y: 0.0) if not terrain.pieces else terrain.height  # noqa: E731
    nominal_base_height = float(q0[2] - ground(q0[0], q0[1]))
    t0 = plant.time
    n_ticks = int(round(duration_s / plant.control_dt))
    log.reserve(log.n_rows + n_ticks)
    B = log.buffers
    (b_t, b_com, b_com_ref, b_zmp, b_zmp_ref, b_plan, b_meas, b_f, b_tau, b_solve, b_ctrl_t, b_iter, b_path,
     b_base, b_loop, b_call, b_sim, b_excess) = (B[k] for k in ("t_s", "p_W_com", "p_W_com_ref", "p_W_zmp",
                                                                 "p_W_zmp_ref", "contact_plan", "contact_measured",
                                                                 "f_W_feet", "tau", "solve_time_s", "control_time_s",
                                                                 "iterations", "path", "base_height_m", "loop_time_s",
                                                                 "controller_time_s", "sim_step_time_s",
                                                                 "torque_excess_Nm"))
    noisy = not plant.estimator.ground_truth
    com = plant.live_com_W()  # an array the plant updates in place in every step
    contacts = ContactReading()
    fell, fall_time, interrupted = False, None, False
    reason = None
    render_s = 0.0  # video and viewer time, kept out of the loop's wall time (the real-time factor)
    plant.timer = clock
    fast = None
    # a SettleMonitor of this plant as on_tick: its test runs in the C++ loop
    settle = on_tick if getattr(on_tick, "compiled_settle_test", False) and on_tick.plant is plant else None
    if compiled and (on_tick is None or settle is not None) and video is None and viewer is None:
        fast = compiled_walking_loop(plant, controller, log, clock=clock,
                                     fall_height_m=robot.fall_height_m(nominal_base_height),
                                     fall_contact_force_N=FALL_CONTACT_FORCE_N, settle=settle)
    wall_start = time.perf_counter()
    row = log.n_rows

    def reason_now():  # the fall test on the plant's present state
        q_true = plant.true_state()[0]
        plant.read_contacts(contacts)
        return fall_reason(robot, q_true[2] - ground(q_true[0], q_true[1]), nominal_base_height, contacts)

    if fast is not None:
        try:
            fell, fall_time, interrupted, completed = _run_compiled(fast, plant, log, n_ticks, stop_on_fall, progress,
                                                                    t0, duration_s)
            if fell:  # the C++ tick stopped on the state it found fallen
                reason = reason_now() or "fallen (the C++ loop's fall test)"
            if completed:
                last = reason_now()
                if last is not None:
                    fell, fall_time, reason = True, plant.time, last
        except SimulationDiverged as e:
            fell, fall_time, reason = True, plant.time, str(e)
        if progress is not None:
            progress(1.0)
        return _outcome(plant, log, fell, fall_time, wall_start, render_s, interrupted, "C++", reason)
    try:
        for k in range(n_ticks):
            tick_start = clock()
            t = plant.time
            q, v = plant.state()
            q_true = plant.true_state()[0] if noisy else q
            plant.read_contacts(contacts)
            base_height = q_true[2] - ground(q_true[0], q_true[1])
            if fall_detected(robot, base_height, nominal_base_height, contacts):
                fell, fall_time = True, t
                reason = fall_reason(robot, base_height, nominal_base_height, contacts)
                if stop_on_fall:
                    break
            call_start = clock()
            tau = controller.step(t, q, v, contacts)
            info = controller.last_info
            com_ref, zmp_ref, contact_plan = controller.references(t)
            call_s = clock() - call_start
            stop = on_tick is not None and on_tick(t, q, v, tau, contacts)
            b_t[row] = t
            b_com[row] = com
            b_com_ref[row] = com_ref
            b_zmp[row] = contacts.p_W_cop[:2]
            b_zmp_ref[row] = zmp_ref
            b_plan[row] = contact_plan
            b_meas[row] = contacts.in_contact()
            b_f[row] = contacts.f_W_feet
            b_tau[row] = tau
            if info is not None:
                b_solve[row] = info.time_solve_s
                b_ctrl_t[row] = info.time_total_s
                b_iter[row] = info.qp_iterations
                b_excess[row] = info.torque_violation_Nm
            b_path[row] = tick_path_code(info)
            b_base[row] = base_height
            b_call[row] = call_s
            plant.step(tau)
            b_sim[row] = plant.last_sim_step_s
            b_loop[row] = clock() - tick_start
            row += 1
            log.n_rows = row
            if stop:
                break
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
            if progress is not None and k % PROGRESS_TICKS == 0:
                progress((t - t0) / duration_s)
        else:  # the outcome of the last step
            last = reason_now()
            if last is not None:
                fell, fall_time, reason = True, plant.time, last
    except KeyboardInterrupt:
        interrupted = True
    except SimulationDiverged as e:  # the simulator cannot go on from this state: a fall
        if not fell:
            fell, fall_time, reason = True, plant.time, str(e)
    if progress is not None:
        progress(1.0)
    return _outcome(plant, log, fell, fall_time, wall_start, render_s, interrupted, "Python", reason)


def _outcome(plant, log, fell, fall_time, wall_start, render_s, interrupted, loop, reason) -> LoopOutcome:
    log.loop = loop
    return LoopOutcome(log=log, fell=fell, fall_time_s=fall_time,
                       wall_time_s=time.perf_counter() - wall_start - render_s,
                       interrupted=interrupted, final_q=plant.true_state()[0],
                       extras={"render_time_s": render_s, "loop": loop}, fall_reason=reason if fell else None)


def _run_compiled(fast, plant, log, n_ticks, stop_on_fall, progress, t0, duration_s):
    """`run_loop`'s ticks in C++, in chunks of PROGRESS_TICKS between progress reports (Ctrl-C is seen between
    chunks). Returns (fell, fall_time_s, interrupted, completed: every tick ran). The exceptions of the Python
    loop's plant step (non-finite torque, a diverged simulation) are raised the same way."""
    fell, fall_time, interrupted, completed = False, None, False, False
    first = log.n_rows
    try:
        while True:
            done = fast.row - first
            if done >= n_ticks:
                completed = True
                break
            status = fast.run(min(PROGRESS_TICKS, n_ticks - done), stop_on_fall)
            log.n_rows = fast.row
            if status in (fast.module.FELL, fast.module.SETTLED):  # SETTLED: the settle test's on_tick stop
                break
            if status == fast.module.NON_FINITE_TORQUE:
                tau = log.buffers["tau"][fast.row]
                bad = [plant.robot.actuated_joint_names[i] for i in np.flatnonzero(~np.isfinite(tau))]
                raise ValueError(f"step: non-finite torque for {bad}")
            if status == fast.module.DIVERGED:
                raise SimulationDiverged(f"simulation diverged at t = {plant.data.time:.4f} s (non-finite state)")
            if progress is not None:
                progress((plant.time - t0) / duration_s)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        log.n_rows = fast.row
        fast.finish()
    if fast.fell:
        fell, fall_time = True, fast.fall_time_s
    return fell, fall_time, interrupted, completed
