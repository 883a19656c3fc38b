"""``--record-qps``: the whole-body QP of every control tick, saved for the solver benchmark.

The file is a ``locoqp.qp_sequence/1`` .npz (see :mod:`locoqp.solver.qp_sequence`), one QP per tick with
its structured Hessian; ``meta`` holds the robot, the scenario and, per tick, the solution the
controller's solver returned (``solutions``, so a replay can be checked against it) and its path.
"""

from __future__ import annotations

from locoqp.solver.qp_sequence import QpSequence


class QpRecorder:
    """Copies the controller's QP after each tick (call :meth:`record` from the loop's ``on_tick``)."""

    def __init__(self, whole_body_controller, *, robot: str, scenario: str):
        self._core = whole_body_controller.core
        self.sequence = QpSequence(meta={"robot": robot, "scenario": scenario})
        self.solutions = []
        self.paths = []

    def record(self, t, q=None, v=None, tau=None, contacts=None) -> None:
        """Copy the QP of the tick just solved (the loop's ``on_tick``; never asks it to stop)."""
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
