"""``--record-qps``: the whole-body QP of every control tick, saved for the solver benchmark.

The file is a ``locoqp.qp_sequence/1`` .npz (see :mod:`locoqp.solver.qp_sequence`), one QP per tick with
its structured Hessian; ``meta`` holds the robot, the scenario and, per tick, the solution the
controller's solver returned (``solutions``, so a replay can be checked against it) and its path.
"""

from __future__ import annotations

import numpy as np


class QpRecorder:
    """Copies the controller's QP after each tick (call :meth:`record` from the loop's ``on_tick``)."""

    def __init__(self, whole_body_controller, *, robot: str, scenario: str):
        from locoqp.solver.qp_sequence import QpSequence

        self._core = whole_body_controller.core
        self.sequence = QpSequence(meta={"robot": robot, "scenario": scenario})
        self.solutions = []
        self.paths = []

    def record(self, t, q=None, v=None, tau=None) -> None:
        core = self._core
        info = core.info
        A, b = core.qp_equalities()
        P, f = core.qp_inequalities()
        lb, ub = core.qp_bounds()
        self.sequence.append(core.qp_structured_hessian(), core.qp_gradient(), A, b, P, f, lb, ub, t_s=t)
        optimal = info.qp_status == "Optimal"
        self.solutions.append(core.qp_solution().tolist() if optimal else None)
        self.paths.append(info.qp_path)

    def save(self, path) -> None:
        self.sequence.meta["solutions"] = self.solutions
        self.sequence.meta["paths"] = self.paths
        self.sequence.save(path)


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
    import tempfile
    from pathlib import Path

    from locoqp.scenarios import ScenarioOptions, run_scenario
    from locoqp.solver.qp_sequence import QpSequence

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
