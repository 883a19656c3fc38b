"""The solver benchmark's default data set: the QPs of closed-loop runs, recorded with `QpRecorder`.

The file is a ``locoqp.qp_sequence/1`` .npz (see :mod:`locoqp.solver.qp_sequence`), one QP per tick with
its structured Hessian; ``meta`` holds the robot, the scenario and, per tick, the solution the
controller's solver returned (``solutions``, so a replay can be checked against it) and its path.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from locoqp.scenarios.presets import ScenarioOptions
from locoqp.scenarios.qp_recorder import QpRecorder  # noqa: F401  (the recorder of --record-qps)
from locoqp.scenarios.scenario import run_scenario
from locoqp.solver.qp_sequence import QpSequence


def recorded_solutions(sequence) -> list:
    """The controller's solutions stored with a recorded sequence (None where the tick was not optimal)."""
    return [None if z is None else np.asarray(z) for z in sequence.meta.get("solutions", [])]


# The closed-loop runs whose QPs make the solver benchmark's default data set: standing with pushes from
# four sides, walking (contact switches every step), stairs (height changes). (scenario, options).
BENCHMARK_RUNS = (
    ("push", {"impulse_Ns": 20.0, "duration_s": 4.0}),  # below the smallest recovered push (Talos, 24 N s from the back)
    ("walk", {"steps": 4}),
    ("stairs", {"duration_s": 6.0}),
)


def record_benchmark_sequence(path, robot: str = "talos", progress=None):
    """Records the QPs of :data:`BENCHMARK_RUNS` for ``robot`` into one ``.npz`` sequence at ``path``.

    Returns the sequence. Each run's ticks follow the previous run's; ``meta["runs"]`` lists the
    scenario, first tick, number of ticks and whether the robot fell (a run that falls ends early).
    """
    combined = QpSequence(meta={"robot": robot, "scenario": "benchmark", "runs": [], "solutions": [], "paths": []})
    with tempfile.TemporaryDirectory() as tmp:
        for i, (scenario, kwargs) in enumerate(BENCHMARK_RUNS):
            part = Path(tmp) / f"{scenario}.npz"
            result = run_scenario(scenario, ScenarioOptions(robot=robot, record_qps_path=str(part), **kwargs),
                                  progress=None if progress is None else
                                  (lambda f, i=i: progress((i + f) / len(BENCHMARK_RUNS))))
            seq = QpSequence.load(part)
            combined.meta["runs"].append({"scenario": scenario, "first_tick": len(combined), "ticks": len(seq),
                                          "fell": result.metrics.fell})
            combined.meta["solutions"].extend(seq.meta.get("solutions", []))
            combined.meta["paths"].extend(seq.meta.get("paths", []))
            combined.qps.extend(seq.qps)
    combined.save(path)
    return combined
