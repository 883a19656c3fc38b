"""A sweep's results folder: ``trials.jsonl``, ``sweep.json`` and (with pyarrow) ``trials.parquet``.

``trials.jsonl`` holds one JSON object a line, appended, flushed and fsync'ed as each trial ends:

    {"id": ..., "robot": ..., "scenario": ..., "params": {section: {key: value}},
     "metrics": <locoqp.run/1 metrics, or null>, "success": true|false|null,
     "error": null | "ExceptionType: message", "worker": {"host", "pid", "robot_loads"}, "trial_wall_s": ...}

A trial that raised has ``metrics`` and ``success`` null and its exception in ``error``. A line cut short
by a crash (the last one) is dropped when the folder is reopened, so that trial runs again on --resume.
``sweep.json`` (rewritten atomically) is the manifest: the spec, ``"engine": "ray"``, versions, counts.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from importlib import metadata
from pathlib import Path

import locoqp
from locoqp.errors import LocoqpInputError

TRIALS = "trials.jsonl"
MANIFEST = "sweep.json"
PARQUET = "trials.parquet"


class SweepFolderError(LocoqpInputError):
    """The output folder cannot take this sweep (the message says why and what to do)."""


def read_records(folder: str | Path) -> list:
    """The complete records of ``folder/trials.jsonl`` (a cut-short last line is skipped)."""
    path = Path(folder) / TRIALS
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and "id" in rec:
            out.append(rec)
    return out


def versions() -> dict:
    out = {"python": platform.python_version()}
    for dist in ("locoqp", "ray", "mujoco", "pin", "numpy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            mod = sys.modules.get(dist)
            out[dist] = getattr(mod, "__version__", None)
    if out.get("locoqp") is None:
        out["locoqp"] = getattr(locoqp, "__version__", None)
    return out


class ResultStore:
    """Open ``folder`` for a sweep of ``spec`` (a `SweepSpec`); ``done_ids`` are the trials recorded there.

    Without resume the folder must hold no trials yet; with resume its manifest must be of the same spec."""

    def __init__(self, folder: str | Path, spec, resume: bool):
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SweepFolderError(f"--out: cannot create the folder {str(folder)!r}: {exc.strerror}") from None
        self.path = self.folder / TRIALS
        records = read_records(self.folder)
        manifest = self.folder / MANIFEST
        if records and not resume:
            raise SweepFolderError(f"--out: {str(folder)!r} already holds {len(records)} trials; pass --resume to "
                                   f"run the missing ones, or choose another folder")
        if resume and manifest.is_file():
            old = json.loads(manifest.read_text()).get("spec_digest")
            if old != spec.digest:
                raise SweepFolderError(f"--resume: {str(folder)!r} holds a sweep of another spec "
                                       f"(digest {old}, this spec {spec.digest})")
        self._rewrite_clean(records)
        self.records = {r["id"]: r for r in records}
        self.spec = spec
        self._file = open(self.path, "a")
        self.started = time.time()

    def _rewrite_clean(self, records) -> None:
        """Drop a cut-short line (and anything unreadable) so the file holds whole records only."""
        if not self.path.is_file():
            return
        text = self.path.read_text()
        if not text or (len(text.splitlines()) == len(records) and text.endswith("\n")):
            return
        tmp = self.path.with_suffix(".jsonl.tmp")
        tmp.write_text("".join(json.dumps(r) + "\n" for r in records))
        os.replace(tmp, self.path)

    @property
    def done_ids(self) -> set:
        return set(self.records)

    def append(self, record: dict) -> None:
        """Record a finished trial: one line, flushed to disk before returning."""
        self._file.write(json.dumps(record) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self.records[record["id"]] = record

    def counts(self, n_trials: int) -> dict:
        recs = self.records.values()
        errors = sum(1 for r in recs if r.get("error"))
        success = sum(1 for r in recs if r.get("success"))
        return {"trials": n_trials, "recorded": len(self.records), "succeeded": success,
                "unsuccessful": len(self.records) - success - errors, "errors": errors,
                "missing": n_trials - len(self.records)}

    def write_manifest(self, n_trials: int, status: str, **extra) -> None:
        doc = {
            "schema": "locoqp.sweep/1",
            "engine": "ray",
            "status": status,
            "spec": self.spec.raw,
            "spec_digest": self.spec.digest,
            "counts": self.counts(n_trials),
            "versions": versions(),
            "updated": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            **extra,
        }
        tmp = self.folder / (MANIFEST + ".tmp")
        tmp.write_text(json.dumps(doc, indent=2, default=str) + "\n")
        os.replace(tmp, self.folder / MANIFEST)

    def write_parquet(self) -> bool:
        """trials.parquet (params and scalar metrics as columns) when pyarrow is installed; True if written."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            return False
        rows = [flatten_record(r) for r in self.records.values()]
        pq.write_table(pa.Table.from_pylist(rows), self.folder / PARQUET)
        return True

    def close(self) -> None:
        self._file.close()


def flatten_record(rec: dict) -> dict:
    """One flat row: id, robot, scenario, success, error, params.<section>.<key>, metrics.<scalar field>."""
    row = {k: rec.get(k) for k in ("id", "robot", "scenario", "success", "error", "trial_wall_s")}
    for section, keys in (rec.get("params") or {}).items():
        for k, v in keys.items():
            row[f"params.{section}.{k}"] = v
    for k, v in (rec.get("metrics") or {}).items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            row[f"metrics.{k}"] = float(v)  # one column type whether a value came out int or float
        elif isinstance(v, (str, bool)) or v is None:
            row[f"metrics.{k}"] = v
    return row
