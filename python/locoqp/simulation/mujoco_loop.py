"""The scenario loop's walking ticks in C++ against MuJoCo: `compiled_walking_loop` (``locoqp._mujoco_loop``).

`locoqp.scenarios.runner.run_loop` runs a walk in a MuJoCo `Plant` through this when it can: each tick,

    state (MuJoCo -> Pinocchio) -> bulk contact read -> fall check -> walking tick, touch-down bookkeeping,
    references -> log row (the RunLog's preallocated arrays) -> ctrl = tau -> mj_step -> divergence check

runs in C++ (cpp/bindings/mujoco_loop_module.cpp) with the arithmetic of the Python path in the same order
(`locoqp.simulation.state.StateMap`, `locoqp.simulation.contacts`, `Plant.step`, the runner), on MuJoCo's own
mjModel / mjData and without the GIL; Python runs once per chunk of ticks (the progress bar). The per-tick figures
(loop, controller call, mj_step) are the same quantities as the Python loop's, by the same clock.

Pushes (`Push`, e.g. ``--push``) are applied in C++ before each substep with the arithmetic of
`Plant._apply_disturbances`. A walk that steps to recover from a push hands back to Python once per recovery, when
its recovery plan has settled (the module's AFTER_RECOVERY), for the re-plan to the goal
(``WalkingScenarioController.loop_after_recovery``, from the tick's own t, q, v; that tick's references are then
taken from the new plan, as in the Python loop), then goes on in C++. That tick's controller_time_s does not include
the re-plan (the Python loop's does).

The fall check's base height is taken above the terrain's top surface under the base: flat ground, or boxes (steps,
stairs: `ground_tables`, `Terrain.height`'s arithmetic in C++). A height field (rough ground) runs in Python.

It applies when: the compiled module loads and was built against the MuJoCo that is imported; the plant is a
MuJoCo `Plant` with ground-truth state, flat ground or boxes and no drags (a drag runs Python per substep); the
controller holds the C++ walking tick (``walking_core`` and ``loop_bookkeeping``: `WalkingScenarioController`,
`SteppingStandingController`) or is the plain standing controller (``standing_tick``: `StandingController`, whose
`BalanceController` tick is the C++ whole-body QP alone, set up from the run's first state before the loop); the
clock is ``time.perf_counter`` or ``time.thread_time``; nothing runs per tick in Python (no video or viewer, and no
``on_tick`` but a push trial's `SettleMonitor`, whose settle test runs in C++ and stops the loop as its ``on_tick``
would: the module's SETTLED). Else `compiled_walking_loop` returns None and the runner runs its Python loop.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from locoqp.simulation.plant import Plant
from locoqp.simulation.terrain import Box

_CLOCKS = {time.perf_counter: "wall", time.thread_time: "cpu"}
_MODULE = []


def loop_module():
    """``locoqp._mujoco_loop`` when it is built and matches the imported MuJoCo, else None."""
    if not _MODULE:
        try:
            from locoqp import _mujoco_loop
        except ImportError:
            _MODULE.append(None)
        else:
            _MODULE.append(_mujoco_loop if _mujoco_loop.MUJOCO_VERSION == mujoco.mj_version() else None)
    return _MODULE[0]


def no_step_bookkeeping(contact_threshold_N: float) -> dict:
    """``loop_bookkeeping`` of a controller with no planned steps to record (e.g. `SteppingStandingController`)."""
    return {"touchdown_from_s": np.zeros(0), "touchdown_until_s": np.zeros(0), "settle_s": np.zeros(0),
            "step_side": np.zeros(0, dtype=np.int64), "touchdown_s": np.zeros(0), "settle_q": np.zeros((0, 0)),
            "settle_measured": np.zeros(0, dtype=bool), "next_settle": 0,
            "contact_threshold_N": float(contact_threshold_N), "recovery_settle_s": float("nan")}


NO_SETTLE_TEST = {"settle_after_s": float("nan"), "settle_window_s": 0.0, "settle_base_speed_mps": 0.0,
                  "settle_base_rate_radps": 0.0, "settle_joint_rate_radps": 0.0, "settle_stop": False,
                  "sole_side": np.zeros(0, dtype=np.int8), "settle_since_s": float("nan"), "settled_at_s": float("nan")}


def ground_tables(terrain) -> dict:
    """The terrain's boxes for the C++ fall check (`Box.height`'s quantities, computed here as it computes them):
    centre (x, y) m, (cos yaw, sin yaw), half sizes (x, y) m, top z m; one row per box. Flat ground: no rows."""
    boxes = [p for p in terrain.pieces if isinstance(p, Box)]
    if len(boxes) != len(terrain.pieces):
        raise ValueError("ground_tables: only flat ground and boxes run in the C++ loop")
    return {"ground_box_xy": np.array([b.center[:2] for b in boxes], dtype=float).reshape(-1, 2),
            "ground_box_cos_sin": np.array([(np.cos(b.yaw), np.sin(b.yaw)) for b in boxes], dtype=float).reshape(-1, 2),
            "ground_box_half_xy": np.array([(0.5 * b.size[0], 0.5 * b.size[1]) for b in boxes],
                                           dtype=float).reshape(-1, 2),
            "ground_box_top_z": np.array([b.center[2] + 0.5 * b.size[2] for b in boxes], dtype=float)}


class CompiledWalkingLoop:
    """The C++ ticks of one `run_loop` (see the module doc). ``run(n, stop_on_fall)`` returns the module's status
    (RAN, FELL, NON_FINITE_TORQUE, DIVERGED; an AFTER_RECOVERY hand-back is served inside); ``row`` is the log's next
    row; ``finish()`` hands the touch-down bookkeeping back to the controller and the last step's torque and timing
    to the plant."""

    def __init__(self, module, plant, controller, log, clock_name: str, fall_height_m: float, fall_contact_force_N: float,
                 standing: dict | None = None, settle=None):
        self.module, self.plant, self.controller, self.log = module, plant, controller, log
        self.settle = settle  # a SettleMonitor (the push trial's on_tick), tested in C++
        self.standing = standing  # the standing tick's inputs (a controller without a walking tick)
        self._fixed = {"fall_height_m": float(fall_height_m), "fall_contact_force_N": float(fall_contact_force_N),
                       "clock": clock_name}
        self._fell, self._fall_time_s = False, float("nan")  # of the loops before the last hand-back
        self._start(int(log.n_rows))

    def _start(self, row: int) -> None:
        self.tables = self.controller.loop_bookkeeping()
        config = {**self.plant.loop_tables(), **ground_tables(self.plant.terrain), **self.tables, **self._fixed,
                  **(NO_SETTLE_TEST if self.settle is None else self.settle.loop_tables()), "row": row}
        if config["settle_q"].shape[0] == 0:
            config["settle_q"] = np.zeros((0, self.plant.robot.nq))
        self._next_settle = self.tables["next_settle"]
        core, M = self.controller.walking_core, self.module
        if core is not None:
            self._loop = M.MujocoWalkingLoop(self.plant.model, self.plant.data, core, config, self.log.buffers)
        else:
            self._loop = M.MujocoWalkingLoop(self.plant.model, self.plant.data, **self.standing, config=config,
                                             log=self.log.buffers)

    def run(self, n_ticks: int, stop_on_fall: bool) -> int:
        end = self.row + int(n_ticks)
        while True:
            status = self._loop.run(end - self.row, bool(stop_on_fall))
            if status != self.module.AFTER_RECOVERY:
                return status
            settled = self._loop.settle_stop  # the tick that handed back also settled: re-plan, then stop
            self._plan_again()
            if settled:
                return self.module.SETTLED
            if self.row >= end:
                return self.module.RAN

    def _plan_again(self) -> None:
        """AFTER_RECOVERY: the controller plans again from the tick's state; a new C++ loop takes its tables."""
        lp = self._loop
        t, q, v = lp.tick_t_s, np.array(lp.tick_q), np.array(lp.tick_v)
        if lp.fell:
            self._fell, self._fall_time_s = True, lp.fall_time_s
        self.finish()
        self.controller.loop_after_recovery(t, q, v)
        # the tick's references as the Python loop takes them: after the re-plan (the plan it hands over to)
        row, B = lp.row - 1, self.log.buffers
        B["p_W_com_ref"][row], B["p_W_zmp_ref"][row], B["contact_plan"][row] = self.controller.references(t)
        self._start(lp.row)

    row = property(lambda self: self._loop.row)
    fell = property(lambda self: self._fell or self._loop.fell)
    fall_time_s = property(lambda self: self._loop.fall_time_s if self._loop.fell else self._fall_time_s)

    def finish(self) -> None:
        lp = self._loop
        self.controller.apply_loop_bookkeeping(self.tables, self._next_settle, lp.next_settle, lp.measured_mask)
        self._next_settle = lp.next_settle
        if self.settle is not None:
            self.settle.apply_loop_state(lp.settle_since_s, lp.settled_at_s)
        if lp.stepped:
            self.plant.note_steps(lp.applied_tau, lp.last_sim_step_s)


def compiled_walking_loop(plant, controller, log, *, clock, fall_height_m: float, fall_contact_force_N: float,
                          settle=None) -> CompiledWalkingLoop | None:
    """The C++ loop for this run, or None when it does not apply (module doc). fall_height_m: the base height
    below which the robot has fallen; fall_contact_force_N: the force on other robot bodies that means a fall;
    settle: the run's `SettleMonitor` (its test runs in C++; the loop stops once it says so), or None."""
    module = loop_module()
    clock_name = _CLOCKS.get(clock)
    if (module is None or clock_name is None or not isinstance(plant, Plant) or not plant.compiled_loop_applies()
            or not hasattr(controller, "loop_bookkeeping")):
        return None
    standing = None
    if controller.walking_core is None:
        standing = controller.standing_tick(plant.state()[0]) if hasattr(controller, "standing_tick") else None
        if standing is None:
            return None
    return CompiledWalkingLoop(module, plant, controller, log, clock_name, fall_height_m, fall_contact_force_N, standing,
                               settle)


__all__ = ["CompiledWalkingLoop", "compiled_walking_loop", "ground_tables", "loop_module", "no_step_bookkeeping"]
