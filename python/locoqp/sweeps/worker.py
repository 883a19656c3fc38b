"""`TrialWorker`: runs trials one after the other in one process, loading each robot once.

The engine makes each worker a Ray actor (one process per worker); the same class runs in-process for
the single-trial baseline of the throughput benchmark.
"""

from __future__ import annotations

import os
import socket
import time
import traceback

from locoqp.robots import Robot
from locoqp.sweeps.adapter import run_trial, trial_success


class TrialWorker:
    def __init__(self):
        self._robots = {}  # name -> Robot, built on first use and kept for every later trial
        self.robot_loads = 0

    def robot(self, name: str):
        if name not in self._robots:
            self._robots[name] = Robot.load(name)
            self.robot_loads += 1
        return self._robots[name]

    def identity(self) -> dict:
        return {"host": socket.gethostname(), "pid": os.getpid(), "robot_loads": self.robot_loads}

    def run(self, trial: dict, options: dict) -> dict:
        """Run one trial (``Trial.to_dict()``); returns its record for ``trials.jsonl``. An exception in the
        trial is caught and recorded (its type, message and the last frame), never raised."""
        t0 = time.perf_counter()
        record = dict(trial)
        try:
            metrics = run_trial(self.robot(trial["robot"]), trial["scenario"], trial["params"], options)
            record.update(metrics=metrics, success=trial_success(metrics), error=None)
        except Exception as exc:  # noqa: BLE001 - recorded on the trial's line
            where = traceback.extract_tb(exc.__traceback__)[-1]
            record.update(metrics=None, success=None,
                          error=f"{type(exc).__name__}: {exc} (at {os.path.basename(where.filename)}:{where.lineno})")
        record["worker"] = self.identity()
        record["trial_wall_s"] = time.perf_counter() - t0
        return record
