"""The one place where a sweep trial meets the scenario layer: `run_trial`.

A trial is a scenario preset (task "stand" or "walk") of ``locoqp.scenarios`` run as a `Scenario` with a robot
the worker has loaded once, in the simulator of the sweep (``sweep.simulator``: "mujoco" or "drake"), its plant
changed by the trial's parameters through `TrialHooks` (the scenario's `ScenarioHooks`):

- ``terrain``: kind "flat" or "rough" (``Terrain.rough(seed, amplitude_m)``), replacing the preset's;
- ``friction.coefficient``: of the feet on the ground, plant only (`set_foot_friction`; MuJoCo only);
- ``payload``: mass_kg at link (default the config's left_hand), unknown to the controller;
- ``model_error``: `ModelError` applied to the plant only (MuJoCo only);
- ``estimation``: noise_scale / bias_scale x the scenario layer's plausible estimator noise
  (``presets.scenario_noise``), then latency_s and dropout (`MeasurementDelay`) on what the controller sees;
- ``push``: one `Push` of impulse_Ns over duration_s (default 0.1 s) at body (default the torso), the
  force horizontal at direction_deg from +x towards +y, starting at time_s (stands: default 1.0 s) or,
  on walks, at the gait ``phase`` in [0, 1) of the stride from the liftoff of footstep ``step`` (default 2)
  to the liftoff of footstep step + 2; ``stepping`` = 1: the controller recovers by stepping.

A trial succeeds when the robot did not fall, and walks completed every planned footstep.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from locoqp.errors import LocoqpInputError
from locoqp.scenarios import SCENARIOS, Scenario, ScenarioOptions
from locoqp.scenarios.presets import scenario_noise
from locoqp.scenarios.scenario import ScenarioHooks
from locoqp.simulation.disturbances import Payload, Push
from locoqp.simulation.estimation import MeasurementDelay
from locoqp.simulation.model_error import ModelError, apply_model_error, set_foot_friction
from locoqp.simulation.terrain import Terrain


class TrialError(LocoqpInputError):
    """A trial's parameters do not fit its robot or scenario (recorded on that trial's line)."""


DEFAULT_PUSH_TIME_S = 1.0
DEFAULT_PUSH_DURATION_S = 0.1
DEFAULT_STRIDE_STEP = 2


def trial_success(metrics: dict) -> bool:
    """Not fallen, and every planned footstep completed."""
    return (not metrics["fell"]) and metrics["steps_completed"] >= metrics["steps_planned"]


class _DelayedStatePlant:
    """The plant as the controller sees it through a `MeasurementDelay`: ``state()`` goes through the delay
    (once per tick: the closed loop reads it once per tick), everything else is the plant's."""

    def __init__(self, plant, delay):
        self._plant = plant
        self._delay = delay

    def state(self):
        return self._delay(*self._plant.state())

    def __getattr__(self, name):
        return getattr(self._plant, name)

    def __setattr__(self, name, value):  # e.g. the loop's ``timer``: the plant's own
        if name.startswith("_"):
            object.__setattr__(self, name, value)
        else:
            setattr(self._plant, name, value)


def _link(robot, name: str, where: str) -> str:
    link = robot.links.get(name, name)
    if not robot.model.existFrame(link):
        raise TrialError(f"{where}: robot {robot.name!r} has no link {name!r} (nor a [links] alias of that name)")
    return link


def _terrain(p: dict, spec):
    if not p:
        return spec.terrain(0) if spec.terrain else None
    if p["kind"] == "flat":
        return Terrain.flat()
    kwargs = {} if "amplitude_m" not in p else {"amplitude_m": p["amplitude_m"]}
    if kwargs.get("amplitude_m") == 0.0:
        return Terrain.flat()
    return Terrain.rough(seed=p.get("seed", 0), **kwargs)


def _noise(p: dict, spec):
    if not p.keys() & {"noise_scale", "bias_scale"} and not spec.noise:
        return None
    base = scenario_noise(p.get("seed", 0))
    k_std, k_bias = p.get("noise_scale", 1.0), p.get("bias_scale", 1.0)
    changes = {}
    for f in dataclasses.fields(base):
        v = getattr(base, f.name)
        if f.name.endswith("_std"):
            changes[f.name] = v * k_std
        elif f.name.endswith("_bias"):
            changes[f.name] = tuple(np.asarray(v, dtype=float) * k_bias) if np.ndim(v) else v * k_bias
    return dataclasses.replace(base, **changes)


def _push_start_s(p: dict, walk) -> float:
    if "phase" not in p and "step" not in p:
        return p.get("time_s", DEFAULT_PUSH_TIME_S)
    steps = walk.plan.footsteps.steps
    k = p.get("step", DEFAULT_STRIDE_STEP)
    if k + 2 >= len(steps):
        raise TrialError(f"push.step: the stride from footstep {k} needs footsteps up to {k + 2}, "
                         f"but the walk plans {len(steps)} (raise sweep.steps)")
    t0, t1 = steps[k].t_liftoff_s, steps[k + 2].t_liftoff_s
    return t0 + p.get("phase", 0.0) * (t1 - t0)


def _push(robot, p: dict, walk):
    duration = p.get("duration_s", DEFAULT_PUSH_DURATION_S)
    a = math.radians(p.get("direction_deg", 0.0))
    f = p["impulse_Ns"] / duration
    body = _link(robot, p["body"], "push.body") if "body" in p else robot.links.get("torso", robot.root_link)
    return Push(force_N=(f * math.cos(a), f * math.sin(a), 0.0), body=body, start_s=_push_start_s(p, walk),
                duration_s=duration)


class TrialHooks(ScenarioHooks):
    """A trial's parameters applied to the `Scenario` (see the module doc)."""

    def __init__(self, params: dict):
        self.params = params

    def plant_conditions(self, scenario) -> dict:
        robot, spec, params = scenario.robot, scenario.spec, self.params
        out = {"noise": _noise(params.get("estimation", {}), spec)}
        pay = params.get("payload", {})
        if pay.get("mass_kg", 0.0) > 0:
            out["payloads"] = [Payload(mass_kg=pay["mass_kg"], body=_link(robot, pay.get("link", "left_hand"),
                                                                          "payload.link"), size_m=(0.1, 0.1, 0.1))]
        return out

    def plant_built(self, scenario) -> None:
        if "model_error" in self.params:
            apply_model_error(scenario.plant, ModelError(**self.params["model_error"]))
        if "friction" in self.params:
            set_foot_friction(scenario.plant, self.params["friction"]["coefficient"])

    def prepared(self, scenario) -> None:
        plant, est = scenario.plant, self.params.get("estimation", {})
        if "push" in self.params:
            plant.add_disturbance(_push(scenario.robot, self.params["push"], scenario.walk))
        if est.get("latency_s", 0.0) > 0 or est.get("dropout", 0.0) > 0:
            delay = MeasurementDelay(est.get("latency_s", 0.0), plant.control_dt, est.get("dropout", 0.0),
                                     seed=est.get("seed", 0))
            scenario.observed_plant = _DelayedStatePlant(plant, delay)


def trial_scenario(robot, scenario: str, params: dict, options: dict) -> Scenario:
    """The `Scenario` of one trial (not yet run): preset ``scenario`` with ``robot`` (a loaded `Robot`), the trial's
    ``params`` as `TrialHooks`, and ``options`` (see `run_trial`)."""
    spec = SCENARIOS[scenario]
    terrain = _terrain(params.get("terrain", {}), spec)
    if terrain is not None:
        spec = dataclasses.replace(spec, terrain=lambda seed, t=terrain: t)
    opts = ScenarioOptions(robot=robot.name, duration_s=options.get("duration_s"), steps=options.get("steps"),
                           speed_mps=options.get("speed_mps"), seed=params.get("terrain", {}).get("seed", 0),
                           sim=options.get("simulator") or "mujoco",
                           stepping=bool(params.get("push", {}).get("stepping", 0)))
    return Scenario(spec, opts, robot=robot, hooks=TrialHooks(params))


def run_trial(robot, scenario: str, params: dict, options: dict) -> dict:
    """Run one trial with ``robot`` (a loaded `Robot`, reused across trials); returns its metrics
    (schema ``locoqp.run/1``, as a dict). ``options``: duration_s, steps, speed_mps (None: the preset's) and
    simulator ("mujoco" or "drake", default mujoco). An exception that ends the loop is raised again."""
    result = trial_scenario(robot, scenario, params, options).run()
    if result.error is not None:
        raise result.error
    return result.metrics.to_dict()
