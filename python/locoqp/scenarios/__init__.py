"""Scenarios: a robot, a scene, a task and its disturbances, run closed loop and measured.

``run_scenario(name, ScenarioOptions(...))`` is what ``locoqp run NAME`` calls; ``SCENARIOS`` lists the
presets.
"""

from __future__ import annotations

from dataclasses import dataclass

from locoqp.errors import LocoqpInputError
from locoqp.reports.log import RunLog
from locoqp.reports.metrics import RunMetrics, compute_metrics
from locoqp.scenarios.presets import SCENARIOS, ScenarioOptions, ScenarioSpec, _hose, _noise
from locoqp.scenarios.runner import run_loop


class ScenarioError(LocoqpInputError):
    """A scenario cannot run with the options given (the message says which option and why)."""


@dataclass
class RunResult:
    metrics: RunMetrics
    log: RunLog
    interrupted: bool


def _load_robot(name_or_path: str):
    from locoqp.robots import Robot

    return Robot.load(name_or_path)


def _payload(robot, spec: ScenarioSpec):
    from locoqp.simulation.disturbances import Payload

    hand = robot.links.get("left_hand")
    if hand is None:
        raise ScenarioError(f"scenario {spec.name!r} attaches a payload at the left hand, but robot {robot.name!r} "
                            f"has no [links] left_hand in its config")
    return [Payload(mass_kg=spec.payload_kg, body=hand, size_m=(0.1, 0.1, 0.1))]


def run_scenario(name: str, options: ScenarioOptions | None = None, progress=None) -> RunResult:
    """Run preset ``name`` closed loop; returns its metrics (schema ``locoqp.run/1``) and the tick log."""
    options = options or ScenarioOptions()
    if name not in SCENARIOS:
        raise ScenarioError(f"unknown scenario {name!r}; expected one of: {', '.join(SCENARIOS)}")
    return run_spec(SCENARIOS[name], options, progress)


def run_spec(spec: ScenarioSpec, options: ScenarioOptions | None = None, progress=None) -> RunResult:
    """Run a scenario given by its spec (a preset or a variant of one, e.g. other terrain); see run_scenario."""
    from locoqp.scenarios import standing
    from locoqp.simulation import make_plant

    options = options or ScenarioOptions()
    name = spec.name
    for flag, value in (("--steps", options.steps), ("--speed", options.speed_mps), ("--goal", options.goal)):
        if value is not None and spec.task in ("stand", "push"):
            raise ScenarioError(f"{flag} does not apply to scenario {name!r} (the robot stands)")
    if spec.task == "walk":
        if options.goal is not None and spec.route == "straight":
            raise ScenarioError(f"--goal does not apply to scenario {name!r} (it walks straight: use --steps, --speed)")
        if (options.steps is not None or options.speed_mps is not None) and spec.route != "straight":
            raise ScenarioError(f"--steps and --speed do not apply to scenario {name!r} (it walks to a --goal)")
        if options.steps is not None and options.steps < 1:
            raise ScenarioError(f"--steps must be >= 1, got {options.steps}")
    robot = _load_robot(options.robot)
    duration = spec.duration_s if options.duration_s is None else options.duration_s

    pushes_recovered = None
    disturbances = []
    if options.impulse_Ns is not None and spec.task != "push":
        raise ScenarioError(f"--impulse applies to the push scenario only, not to {name!r}")
    if spec.task == "push":
        directions = list(standing.PUSH_DIRECTIONS)
        if options.impulse_Ns is None:
            # Largest impulse per direction by bisection (separate short runs), then one run showing them all.
            pushes_recovered = {}
            for i, direction in enumerate(directions):
                if progress is not None:
                    progress(0.8 * i / len(directions))
                pushes_recovered[direction] = standing.largest_recovered_impulse(robot, direction, sim=options.sim)
            impulses = pushes_recovered
        else:
            if not options.impulse_Ns > 0:
                raise ScenarioError(f"--impulse must be positive (N s), got {options.impulse_Ns}")
            impulses = {d: options.impulse_Ns for d in directions}
        period = max(duration / len(directions), 1.0)
        for i, direction in enumerate(directions):
            disturbances.append(standing.push_disturbance(robot, direction, impulses[direction],
                                                          start_s=0.5 + i * period))
        duration = max(duration, 0.5 + len(directions) * period)

    plant = make_plant(robot, options.sim, terrain=spec.terrain(options.seed) if spec.terrain else None,
                       noise=_noise(options.seed) if spec.noise else None,
                       payloads=_payload(robot, spec) if spec.payload_kg > 0 else (),
                       disturbances=disturbances, visual_meshes=bool(options.video_path or options.viewer),
                       hoses=[_hose(robot, spec.hose_kg)] if spec.hose_kg > 0 else ())
    walk = None
    if spec.task == "walk":
        from locoqp.scenarios import walking

        walk = walking.prepare_walk(robot, spec, options, plant)
        controller = walk.controller
        if duration is None:
            duration = walk.duration_s
    if walk is None:
        plant.reset(robot.q_nominal)
    else:  # feet loaded from the first tick (no free fall onto the ground when the walk starts)
        plant.reset(walk.q_initial, preload=True)
    if walk is None:
        controller = standing.StandingController(robot)

    video = viewer = None
    if options.video_path:
        from locoqp.simulation.rendering import VideoRecorder

        video = VideoRecorder(plant, options.video_path)
    if options.viewer:
        viewer = plant.launch_viewer()
    loop_progress = None
    if progress is not None:
        base = 0.8 if spec.task == "push" else 0.0
        loop_progress = lambda f: progress(base + (1 - base) * f)  # noqa: E731
    recorder = None
    if options.record_qps_path:
        from locoqp.scenarios.recording import QpRecorder

        recorder = QpRecorder(controller.ctrl.wbc, robot=robot.name, scenario=name)
    try:
        out = run_loop(plant, robot, controller, duration, scenario=name, progress=loop_progress,
                       video=video, viewer=viewer, on_tick=None if recorder is None else recorder.record)
    finally:
        if video is not None:
            video.close()
        if viewer is not None:
            viewer.close()
        if recorder is not None:
            recorder.save(options.record_qps_path)
    for d in disturbances:
        out.log.events.append((d.start_s, f"push {d.force_N} N for {d.duration_s} s"))
    walk_metrics = {}
    if walk is not None:
        for t, e in controller.ctrl.events:
            out.log.events.append((t, e))
        summary = controller.summary()
        walk_metrics = {k: summary[k] for k in ("steps_planned", "steps_completed", "goal_error_m", "goal_error_yaw")}
    metrics = compute_metrics(out.log, seed=options.seed, fell=out.fell, wall_time_s=out.wall_time_s,
                              largest_recovered_push_Ns=pushes_recovered, simulator=options.sim, **walk_metrics)
    return RunResult(metrics=metrics, log=out.log, interrupted=out.interrupted)


__all__ = ["SCENARIOS", "RunResult", "ScenarioError", "ScenarioOptions", "ScenarioSpec", "run_scenario", "run_spec"]
