"""Scenarios: a robot, a scene, a task and its disturbances, run closed loop and measured.

``run_scenario(name, ScenarioOptions(...))`` is what ``locoqp run NAME`` calls; ``run_spec(spec, options)``
runs any `ScenarioSpec` (the entry point of sweeps); ``SCENARIOS`` lists the presets. Modules: `scenario`
(the `Scenario` object: plant and controller built in one place, the run), `presets` (specs, options),
`runner` (the per-tick loop), `standing` (balance, push trials), `walking` (plans and the walking
adapter), `pushes` (``--push``), `qp_recorder` and `recording` (``--record-qps``, the solver benchmark's data).
"""

from __future__ import annotations

from locoqp.scenarios.presets import SCENARIOS, ScenarioOptions, ScenarioSpec
from locoqp.scenarios.pushes import PushSpec, PushSpecError, parse_push
from locoqp.scenarios.scenario import RunResult, Scenario, ScenarioError, run_scenario, run_spec

__all__ = ["SCENARIOS", "PushSpec", "PushSpecError", "RunResult", "Scenario", "ScenarioError", "ScenarioOptions",
           "ScenarioSpec", "parse_push", "run_scenario", "run_spec"]
