"""The scenario loop's walking ticks in C++ against MuJoCo: `compiled_walking_loop` (``locoqp._mujoco_loop``).

`locoqp.scenarios.runner.run_loop` runs a walk in a MuJoCo `Plant` through this when it can: each tick,

    state (MuJoCo -> Pinocchio) -> bulk contact read -> fall check -> walking tick, touch-down bookkeeping,
    references -> log row (the RunLog's preallocated arrays) -> ctrl = tau -> mj_step -> divergence check

runs in C++ (cpp/bindings/mujoco_loop_module.cpp) with the arithmetic of the Python path in the same order
(`locoqp.simulation.state.StateMap`, `locoqp.simulation.contacts`, `Plant.step`, the runner), on MuJoCo's own
mjModel / mjData and without the GIL; Python runs once per chunk of ticks (the progress bar). The per-tick figures
(loop, controller call, mj_step) are the same quantities as the Python loop's, by the same clock.

It applies when: the compiled module loads and was built against the MuJoCo that is imported; the plant is a
MuJoCo `Plant` with ground-truth state, flat ground and no pushes or drags (those run Python per substep); the
controller is a walking scenario controller (``loop_bookkeeping``); the clock is ``time.perf_counter`` or
``time.thread_time``; nothing runs per tick in Python (no ``on_tick``, video or viewer). Else
`compiled_walking_loop` returns None and the runner runs its Python loop.
"""

from __future__ import annotations

import time

import numpy as np

_CLOCKS = {time.perf_counter: "wall", time.thread_time: "cpu"}
_MODULE = []


def loop_module():
    """``locoqp._mujoco_loop`` when it is built and matches the imported MuJoCo, else None."""
    if not _MODULE:
        try:
            import mujoco

            from locoqp import _mujoco_loop
        except ImportError:
            _MODULE.append(None)
        else:
            _MODULE.append(_mujoco_loop if _mujoco_loop.MUJOCO_VERSION == mujoco.mj_version() else None)
    return _MODULE[0]


class CompiledWalkingLoop:
    """The C++ ticks of one `run_loop` (see the module doc). ``run(n, stop_on_fall)`` returns the module's status
    (RAN, FELL, NON_FINITE_TORQUE, DIVERGED); ``row`` is the log's next row; ``finish()`` hands the touch-down
    bookkeeping back to the controller and the last step's torque and timing to the plant."""

    def __init__(self, module, plant, controller, log, clock_name: str, fall_height_m: float, fall_contact_force_N: float):
        self.module, self.plant, self.controller = module, plant, controller
        self.tables = controller.loop_bookkeeping()
        config = {**plant.loop_tables(), **self.tables, "fall_height_m": float(fall_height_m),
                  "fall_contact_force_N": float(fall_contact_force_N), "clock": clock_name, "row": int(log.n_rows)}
        self._next_settle = self.tables["next_settle"]
        self._loop = module.MujocoWalkingLoop(plant.model, plant.data, controller.walking_core, config, log.buffers)

    def run(self, n_ticks: int, stop_on_fall: bool) -> int:
        return self._loop.run(int(n_ticks), bool(stop_on_fall))

    row = property(lambda self: self._loop.row)
    fell = property(lambda self: self._loop.fell)
    fall_time_s = property(lambda self: self._loop.fall_time_s)

    def finish(self) -> None:
        lp = self._loop
        self.controller.apply_loop_bookkeeping(self.tables, self._next_settle, lp.next_settle, lp.measured_mask)
        self._next_settle = lp.next_settle
        if lp.stepped:
            self.plant.note_steps(lp.applied_tau, lp.last_sim_step_s)


def compiled_walking_loop(plant, controller, log, *, clock, fall_height_m: float,
                          fall_contact_force_N: float) -> CompiledWalkingLoop | None:
    """The C++ loop for this run, or None when it does not apply (module doc). fall_height_m: the base height
    below which the robot has fallen; fall_contact_force_N: the force on other robot bodies that means a fall."""
    from locoqp.simulation.plant import Plant

    module = loop_module()
    clock_name = _CLOCKS.get(clock)
    if (module is None or clock_name is None or not isinstance(plant, Plant) or not plant.compiled_loop_applies()
            or not hasattr(controller, "loop_bookkeeping") or controller.walking_core is None):
        return None
    return CompiledWalkingLoop(module, plant, controller, log, clock_name, fall_height_m, fall_contact_force_N)


__all__ = ["CompiledWalkingLoop", "compiled_walking_loop", "loop_module"]
