"""Robustness sweeps: many trials of the scenarios with parameters varied, run on Ray.

    locoqp sweep SPEC.toml --out DIR [--workers N] [--address auto|ray://HOST:PORT] [--resume] [--limit N]
    locoqp sweep report DIR

Modules: `spec` (the TOML spec and its trials), `adapter` (one trial through the scenario layer),
`worker` (a process that runs trials, robots loaded once), `engine` (Ray actors, recording, resume),
`store` (trials.jsonl, sweep.json, Parquet), `report` (success-rate tables and plots), `cli`.
"""

from locoqp.sweeps.spec import SweepSpec, SweepSpecError, Trial, load_spec, parse_spec

__all__ = ["SweepSpec", "SweepSpecError", "Trial", "load_spec", "parse_spec"]
