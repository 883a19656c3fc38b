"""`Scenario`: one run of a preset, its robot, plant and controller built in one place, then run closed loop.

    scenario = Scenario(SCENARIOS["walk"], ScenarioOptions(robot="atlas", steps=6))
    result = scenario.run()        # RunResult: metrics (schema locoqp.run/1), log, interrupted, error

Entry point for sweeps and scripts: ``run_spec(spec, options) -> RunResult`` (``run_scenario(name, options)``
for a preset by name). ``spec`` is a `ScenarioSpec` (a preset of ``SCENARIOS``, or a variant made with
``dataclasses.replace``, e.g. other terrain), ``options`` a `ScenarioOptions` (robot, seed, steps, speed,
goal, pushes, ...). It raises `ScenarioError` (a `LocoqpInputError`) for options the preset does not take
or cannot run with, before anything is simulated. Once the loop runs, it always returns a `RunResult`
whose metrics cover the ticks that ran: a fall (``metrics.fell``), Ctrl-C (``interrupted``) or an
exception in the loop (``error`` holds it; ``metrics.ended_by`` says which) ends the run early.

What a run is made of (`Scenario.prepare`):

* the robot (`Robot.load`), the plant (`Plant`: the preset's terrain, noise, payload, hose, mud, pushes);
* the controller: `StandingController` (stand, push) or `WalkingScenarioController` (walks: the plan of
  the preset's route with the options);
* the push preset first finds its pushes (the largest recovered without a step per direction, by
  bisection over separate trials; see `locoqp.scenarios.standing`) unless ``options.impulse_Ns`` is given.

A caller that changes the run beyond the preset and its options (a sweep trial: model error, a push timed
on the walk's plan, a delayed state) passes `ScenarioHooks`, and may pass a loaded ``robot`` to reuse it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from locoqp.errors import LocoqpInputError
from locoqp.reports.log import RunLog
from locoqp.reports.metrics import RunMetrics, compute_metrics
from locoqp.robots import Robot
from locoqp.scenarios import standing, walking
from locoqp.scenarios.presets import SCENARIOS, ScenarioOptions, ScenarioSpec, scenario_hose, scenario_noise
from locoqp.scenarios.pushes import PushSpec
from locoqp.scenarios.qp_recorder import QpRecorder
from locoqp.scenarios.runner import run_loop
from locoqp.simulation import make_plant
from locoqp.simulation.disturbances import Payload
from locoqp.simulation.rendering import VideoRecorder

PUSH_SEARCH_SHARE = 0.8  # of the progress bar, for the push preset's search


class ScenarioError(LocoqpInputError):
    """A scenario cannot run with the options given (the message says which option and why)."""


@dataclass
class RunResult:
    """A run's metrics and tick log; ``interrupted`` (Ctrl-C, viewer closed) and ``error`` (the exception
    that ended the loop, None if none) say whether it ended early."""

    metrics: RunMetrics
    log: RunLog
    interrupted: bool
    error: BaseException | None = None


class ScenarioHooks:
    """What a caller changes in the run a `Scenario` builds; the defaults change nothing. Each method gets the
    scenario (its robot, spec, options; then its plant, controller, walk)."""

    def plant_conditions(self, scenario) -> dict:
        """Conditions of ``make_plant`` that replace the preset's (e.g. noise, payloads)."""
        return {}

    def plant_built(self, scenario) -> None:
        """The plant is built and not yet reset: changes to its model go here."""

    def prepared(self, scenario) -> None:
        """The plant is reset and the controller built: disturbances timed on the walk's plan, and
        ``scenario.observed_plant`` (what the loop reads the state from; default the plant) go here."""


def check_options(spec: ScenarioSpec, options: ScenarioOptions) -> None:
    """ScenarioError for the first option that ``spec`` does not take."""
    bad = spec.inapplicable_options(options)
    if bad:
        name, why = bad[0]
        raise ScenarioError(f"ScenarioOptions.{name} {why}")
    for p in options.pushes:
        if not isinstance(p, PushSpec):
            raise ScenarioError(f"ScenarioOptions.pushes: expected PushSpec objects, got {p!r}")


class Scenario:
    """One run of ``spec`` with ``options`` (see the module doc). Attributes after `prepare`: robot, plant,
    controller, observed_plant, duration_s, pushes (the `PushSpec`s applied), walk (the `PreparedWalk` of a walk,
    else None), largest_recovered_push_Ns (the push preset's search result, else None).

    robot: the loaded `Robot` of ``options.robot`` to use (default: loaded here); hooks: `ScenarioHooks`."""

    def __init__(self, spec: ScenarioSpec, options: ScenarioOptions | None = None, *, robot=None,
                 hooks: ScenarioHooks | None = None):
        self.spec = spec
        self.options = options or ScenarioOptions()
        check_options(spec, self.options)
        if self.options.impulse_Ns is not None and not self.options.impulse_Ns > 0:
            raise ScenarioError(f"ScenarioOptions.impulse_Ns must be positive (N s), got {self.options.impulse_Ns}")
        self.robot = robot if robot is not None else Robot.load(self.options.robot)
        self.hooks = hooks or ScenarioHooks()
        self.plant = self.observed_plant = self.controller = self.walk = None
        self.largest_recovered_push_Ns = None
        self.largest_recovered_push_with_steps_Ns = None
        self.pushes = list(self.options.pushes)
        self.duration_s = spec.duration_s if self.options.duration_s is None else self.options.duration_s
        self._check_push_times()

    def _check_push_times(self) -> None:
        """ScenarioError for a push of ``options.pushes`` that starts at or after the run's end (it would never act).
        Called once the duration is known: here for a stand, after the plan for a walk."""
        if self.duration_s is None:
            return
        for p in self.options.pushes:
            if p.time_s >= self.duration_s:
                raise ScenarioError(f"{p.describe()} (--push, ScenarioOptions.pushes): not before the run's end at "
                                    f"{self.duration_s:.4g} s, so it would never act")

    # ------------------------------------------------------------------ building
    def _push_preset_pushes(self, progress=None) -> list:
        """The push preset's pushes: the search (or --impulse), then one push per direction, spaced."""
        if self.options.impulse_Ns is None:
            without, with_steps = standing.push_preset_search(
                self.robot, sim=self.options.sim,
                progress=None if progress is None else (lambda f: progress(PUSH_SEARCH_SHARE * f)))
            self.largest_recovered_push_Ns, self.largest_recovered_push_with_steps_Ns = without, with_steps
            return standing.demonstration_pushes({d: max(without[d], with_steps[d]) for d in without})
        # --impulse: that push from each side in turn, spread over the run (at least 1 s apart)
        spacing = max((self.duration_s or 0.0) / len(standing.PUSH_DIRECTIONS), 1.0)
        return standing.demonstration_pushes({d: self.options.impulse_Ns for d in standing.PUSH_DIRECTIONS},
                                             fraction=1.0, spacing_s=spacing)

    def _payloads(self) -> list:
        if self.spec.payload_kg <= 0:
            return []
        hand = self.robot.links.get("left_hand")
        if hand is None:
            raise ScenarioError(f"scenario {self.spec.name!r} attaches a payload at the left hand, but robot "
                                f"{self.robot.name!r} has no [links] left_hand in its config")
        return [Payload(mass_kg=self.spec.payload_kg, body=hand, size_m=(0.1, 0.1, 0.1))]

    def prepare(self, progress=None) -> "Scenario":
        """Build the plant and the controller (the push preset: after its search), reset the plant."""
        spec, options, robot = self.spec, self.options, self.robot
        if spec.task == "push":
            self.pushes = self._push_preset_pushes(progress)
            spacing = (self.pushes[-1].time_s - self.pushes[0].time_s) / (len(self.pushes) - 1) if len(self.pushes) > 1 \
                else standing.DEMO_SPACING_S
            end_s = max((p.time_s for p in self.pushes), default=0.0) + spacing
            self.duration_s = max(self.duration_s or 0.0, end_s)
        conditions = dict(terrain=spec.terrain(options.seed) if spec.terrain else None,
                          noise=scenario_noise(options.seed) if spec.noise else None, payloads=self._payloads(),
                          disturbances=[p.disturbance(robot) for p in self.pushes],
                          visual_meshes=bool(options.video_path or options.viewer),
                          hoses=[scenario_hose(robot, spec.hose_kg)] if spec.hose_kg > 0 else ())
        conditions.update(self.hooks.plant_conditions(self))
        self.plant = self.observed_plant = make_plant(robot, options.sim, **conditions)
        self.hooks.plant_built(self)
        if spec.task == "walk":
            self.walk = walking.prepare_walk(robot, spec, options, self.plant, stepping=options.stepping)
            self.controller = self.walk.controller
            if self.duration_s is None:
                self.duration_s = self.walk.duration_s
                self._check_push_times()
            self.plant.reset(self.walk.q_initial, preload=True)  # feet loaded from the first tick
        else:  # the push preset and a stand with pushes step to recover (standing.SteppingStandingController)
            stepping = bool(self.pushes) if options.stepping is None else options.stepping
            self.controller = standing.standing_controller(robot, stepping=stepping)
            self.plant.reset(robot.q_nominal)
        self.hooks.prepared(self)
        return self

    # ------------------------------------------------------------------ running
    def new_log(self) -> RunLog:
        return RunLog(robot=self.robot.name, scenario=self.spec.name, tau_lower=self.robot.torque_lower,
                      tau_upper=self.robot.torque_upper)

    def run(self, progress=None, clock=time.perf_counter, on_tick=None) -> RunResult:
        """Prepare (if not done) and run the closed loop; the result covers the ticks that ran (module doc).
        ``clock``: of the loop's per-tick timings; ``on_tick``: called after each control step, as
        `locoqp.scenarios.runner.run_loop`'s (it runs the Python loop; e.g. bench/trace_run.py's per-tick trace)."""
        log = self.new_log()
        try:
            if self.plant is None:
                self.prepare(progress)
        except KeyboardInterrupt:  # during the push preset's search: report what it found
            return self._result(log, fell=False, wall_time_s=0.0, ended_by="interrupted", interrupted=True)
        options = self.options
        video = viewer = recorder = None
        base = PUSH_SEARCH_SHARE if (self.spec.task == "push" and options.impulse_Ns is None) else 0.0
        loop_progress = None if progress is None else (lambda f: progress(base + (1 - base) * f))
        if options.record_qps_path:
            recorder = QpRecorder(self.controller.whole_body, robot=self.robot.name, scenario=self.spec.name)
            if on_tick is not None:
                raise ScenarioError("Scenario.run: on_tick and options.record_qps_path each take the loop's on_tick")
        error, out = None, None
        try:
            if options.video_path:
                video = VideoRecorder(self.plant, options.video_path)
            if options.viewer:
                viewer = self.plant.launch_viewer()
            out = run_loop(self.observed_plant, self.robot, self.controller, self.duration_s, scenario=self.spec.name,
                           progress=loop_progress, video=video, viewer=viewer, log=log, clock=clock,
                           on_tick=on_tick if recorder is None else recorder.record)
        except Exception as exc:  # the ticks done stay in the log and are reported
            error = exc
        finally:
            if video is not None:
                video.close()
            if viewer is not None:
                viewer.close()
            if recorder is not None:
                recorder.save(options.record_qps_path)
        for p in self.pushes:
            log.events.append((p.time_s, p.describe()))
        if out is None:
            return self._result(log, fell=False, wall_time_s=float(log.arrays()["loop_time_s"].sum()),
                                ended_by=f"error: {type(error).__name__}: {error}", interrupted=False, error=error)
        ended_by = "interrupted" if out.interrupted else "fell" if out.fell else "completed"
        return self._result(log, fell=out.fell, wall_time_s=out.wall_time_s, ended_by=ended_by,
                            interrupted=out.interrupted, fall_reason=out.fall_reason)

    def _result(self, log, *, fell, wall_time_s, ended_by, interrupted, error=None, fall_reason=None) -> RunResult:
        walk_metrics = {}
        if self.walk is not None:
            log.events.extend(self.controller.events)
            summary = self.controller.summary()
            walk_metrics = {k: summary[k] for k in ("steps_planned", "steps_completed", "goal_error_m", "goal_error_yaw")}
        metrics = compute_metrics(log, seed=self.options.seed, fell=fell, wall_time_s=wall_time_s,
                                  largest_recovered_push_Ns=self.largest_recovered_push_Ns, ended_by=ended_by,
                                  largest_recovered_push_with_steps_Ns=self.largest_recovered_push_with_steps_Ns,
                                  fall_predicted_at_s=getattr(self.controller, "fall_predicted_at_s", None),
                                  recovery_steps=getattr(self.controller, "recoveries", None),
                                  simulator=self.options.sim, fall_reason=fall_reason, **walk_metrics)
        return RunResult(metrics=metrics, log=log, interrupted=interrupted, error=error)


def run_spec(spec: ScenarioSpec, options: ScenarioOptions | None = None, progress=None) -> RunResult:
    """Run a scenario given by its spec (a preset or a variant of one) with ``options``: the entry point of
    sweeps (see the module doc). ``progress(fraction)`` is called now and then, if given."""
    return Scenario(spec, options).run(progress)


def run_scenario(name: str, options: ScenarioOptions | None = None, progress=None) -> RunResult:
    """Run preset ``name`` closed loop; returns its metrics (schema ``locoqp.run/1``) and the tick log."""
    if name not in SCENARIOS:
        raise ScenarioError(f"unknown scenario {name!r}; expected one of: {', '.join(SCENARIOS)}")
    return run_spec(SCENARIOS[name], options, progress)
