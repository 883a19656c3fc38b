"""Run a sweep on Ray: one `TrialWorker` actor per worker, results recorded as each trial ends.

    summary = run_sweep(load_spec("sweeps/pushes_standing.toml"), "results/pushes", workers=2)

Without ``address`` Ray starts embedded in this process (``num_cpus = workers``); with ``address``
("auto", "HOST:PORT" or "ray://HOST:PORT") the sweep joins that cluster and defaults to one worker per
CPU of the cluster. The cluster's nodes must be able to import locoqp (install it on each).

Each actor holds up to two trials (one running, one queued, so it never waits for the driver). When an
actor's process dies, its trials go back into the queue and a new actor takes its place; a trial that
killed ``MAX_WORKER_DEATHS`` workers is recorded as an error. Ctrl-C stops the sweep: what finished is on
disk, and ``--resume`` runs the rest.
"""

from __future__ import annotations

import collections
import logging
import os
import re
import socket
import sys
import time
from dataclasses import dataclass

from tqdm import tqdm

from locoqp.errors import LocoqpInputError
from locoqp.sweeps.store import ResultStore
from locoqp.sweeps.worker import TrialWorker

MAX_WORKER_DEATHS = 3
IN_FLIGHT_PER_WORKER = 2
_ADDRESS = re.compile(r"^(auto|(ray://)?[A-Za-z0-9_.\-\[\]:]+:\d+)$")


class SweepEngineError(LocoqpInputError):
    """Ray cannot be started or joined as asked (bad --address, --workers)."""


@dataclass
class SweepSummary:
    counts: dict
    ran: int  # trials run by this invocation
    wall_s: float  # from the first trial submitted to the last recorded
    workers: int
    interrupted: bool

    @property
    def trials_per_s(self) -> float:
        return self.ran / self.wall_s if self.wall_s > 0 else float("nan")


def _start_ray(workers: int | None, address: str | None):
    """Start or join Ray; returns (ray module, number of workers, whether we started it)."""
    try:
        import ray
    except ImportError:
        raise SweepEngineError("locoqp sweep runs on Ray, which is not installed: pip install \"locoqp[sweep]\" "
                               "(or pip install ray tqdm)") from None

    if address not in (None, "auto"):
        _check_reachable(address)
    if ray.is_initialized():
        started = False
    else:
        kwargs = dict(include_dashboard=False, logging_level=logging.ERROR, log_to_driver=False)
        try:
            if address is None:
                ray.init(num_cpus=workers or os.cpu_count() or 1, **kwargs)
            else:
                ray.init(address=address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise SweepEngineError(f"--address {address}: cannot join the Ray cluster: {first}") from None
        started = True
    if workers is None:
        workers = max(int(ray.cluster_resources().get("CPU", 1)), 1)
    return ray, workers, started


def _check_reachable(address: str, timeout_s: float = 10.0) -> None:
    """A TCP connection to HOST:PORT (Ray itself retries an unreachable head for minutes)."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise SweepEngineError(f"--address {address}: cannot reach the Ray head ({exc.strerror or exc})") from None


class _Bar:
    """tqdm progress bar: trials done (of those this run has to do), failed, estimated time left."""

    def __init__(self, total: int, enabled: bool):
        self.failed = self.errors = 0
        self.bar = None
        if enabled:
            self.bar = tqdm(total=total, unit="trial", desc="sweep", file=sys.stderr, dynamic_ncols=True)

    def update(self, record: dict) -> None:
        self.errors += bool(record.get("error"))
        self.failed += record.get("success") is False
        if self.bar is not None:
            self.bar.set_postfix_str(f"failed {self.failed}, errors {self.errors}", refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_sweep(spec, out_dir, *, workers: int | None = None, address: str | None = None, resume: bool = False,
              limit: int | None = None, progress: bool = True, on_record=None) -> SweepSummary:
    """Run the trials of ``spec`` missing from ``out_dir`` (all of them unless ``resume``), at most ``limit``.

    on_record(record, worker_pids) is called after each trial is recorded (tests use it to kill a worker)."""
    if limit is not None and limit < 0:
        raise SweepEngineError(f"--limit: expected an integer >= 0, got {limit}")
    if address is not None and not _ADDRESS.match(address):
        raise SweepEngineError(f"--address: expected auto, HOST:PORT or ray://HOST:PORT, got {address!r}")
    if workers is not None and workers < 1:
        raise SweepEngineError(f"--workers: expected an integer >= 1, got {workers}")
    trials = spec.trials()
    store = ResultStore(out_dir, spec, resume)
    todo = [t for t in trials if t.id not in store.done_ids]
    if limit is not None:
        todo = todo[:limit]
    store.write_manifest(len(trials), "running")
    if not todo:
        store.write_parquet()
        store.write_manifest(len(trials), "complete" if not store.counts(len(trials))["missing"] else "partial")
        store.close()
        return SweepSummary(store.counts(len(trials)), 0, 0.0, 0, False)

    ray, n_workers, started = _start_ray(workers, address)
    Actor = ray.remote(num_cpus=1, max_restarts=0)(TrialWorker)
    options = spec.run_options()
    queue = collections.deque(t.to_dict() for t in todo)
    deaths = collections.Counter()
    inflight = {}  # future -> (actor, trial)
    actors = []
    pids = {}
    bar = _Bar(len(todo), progress)
    ran, interrupted = 0, False
    t0 = time.perf_counter()

    def add_actor():
        a = Actor.remote()
        actors.append(a)
        pids[a] = a.identity.remote()
        return a

    def feed(actor):
        while queue and sum(1 for a, _ in inflight.values() if a is actor) < IN_FLIGHT_PER_WORKER:
            trial = queue.popleft()
            inflight[actor.run.remote(trial, options)] = (actor, trial)

    try:
        for _ in range(min(n_workers, len(todo))):
            add_actor()
        _check_workers_start(ray, pids, address)
        while True:
            for a in actors:
                feed(a)
            if not inflight:
                break
            ready, _ = ray.wait(list(inflight), num_returns=1)
            for fut in ready:
                actor, trial = inflight.pop(fut)
                try:
                    record = ray.get(fut)
                except ray.exceptions.RayError as exc:
                    if isinstance(exc, ray.exceptions.RayTaskError):
                        raise  # the worker catches a trial's exceptions: this is a bug of the engine itself
                    if actor in actors:  # replace it once (its other trials fail the same way)
                        actors.remove(actor)
                        ray.kill(actor)
                        add_actor()
                    record = _worker_died(trial, exc, deaths)
                    if record is None:
                        queue.appendleft(trial)
                        continue
                store.append(record)
                ran += 1
                bar.update(record)
                if on_record is not None:
                    on_record(record, {a: p for a, p in pids.items() if a in actors})
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        wall = time.perf_counter() - t0
        for a in actors:
            ray.kill(a)
        if started:
            ray.shutdown()
        counts = store.counts(len(trials))
        status = "interrupted" if interrupted else ("complete" if not counts["missing"] else "partial")
        store.write_parquet()
        store.write_manifest(len(trials), status, last_run={"workers": n_workers, "address": address or "embedded",
                                                            "trials_run": ran, "wall_s": wall})
        store.close()
    return SweepSummary(counts, ran, wall, n_workers, interrupted)


def _check_workers_start(ray, pids: dict, address) -> None:
    """Every actor starts (it imports locoqp): else one error for the sweep, not one per trial."""
    try:
        ray.get(list(pids.values()))
    except ray.exceptions.RayError as exc:
        where = "the cluster's nodes" if address else "this machine"
        cause = next((s for s in str(exc).splitlines() if "Error" in s and "ray::" not in s), type(exc).__name__)
        raise SweepEngineError(f"the Ray workers cannot start a locoqp TrialWorker ({cause.strip()}); is locoqp "
                               f"installed on {where}?") from None


def _worker_died(trial: dict, exc, deaths: collections.Counter):
    """None (run the trial again) or, after MAX_WORKER_DEATHS, its error record."""
    deaths[trial["id"]] += 1
    if deaths[trial["id"]] < MAX_WORKER_DEATHS:
        return None
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return {**trial, "metrics": None, "success": None, "worker": None, "trial_wall_s": None,
            "error": f"{type(exc).__name__}: the worker process died {MAX_WORKER_DEATHS} times running this trial "
                     f"({first})"}
