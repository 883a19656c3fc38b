"""``locoqp sweep``: the command line of the sweeps (registered by ``locoqp.cli``).

    locoqp sweep SPEC.toml --out DIR [--workers N] [--address auto|ray://HOST:PORT] [--resume] [--limit N] [--quiet]
    locoqp sweep report DIR

Exit codes: 0 done, 2 bad spec or invocation (one line naming the field), 130 interrupted (Ctrl-C: the
finished trials are recorded; --resume runs the rest).
"""

from __future__ import annotations

import sys

from locoqp.errors import LocoqpInputError
from locoqp.sweeps.engine import run_sweep
from locoqp.sweeps.report import write_report
from locoqp.sweeps.spec import load_spec


class SweepUsageError(LocoqpInputError):
    """A bad ``locoqp sweep`` invocation."""


def add_arguments(parser) -> None:
    parser.add_argument("spec", help="sweep spec (TOML, see sweeps/*.toml), or 'report' to summarise DIR")
    parser.add_argument("dir", nargs="?", help="with 'report': the sweep's output folder")
    parser.add_argument("--out", help="output folder (trials.jsonl, sweep.json, trials.parquet)")
    parser.add_argument("--workers", type=int, help="Ray actors (default: the CPUs of the machine or cluster)")
    parser.add_argument("--address", help="join a Ray cluster: auto, HOST:PORT or ray://HOST:PORT (default: embedded)")
    parser.add_argument("--resume", action="store_true", help="run only the trials missing from --out")
    parser.add_argument("--limit", type=int, help="run at most N of the missing trials")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    if args.spec == "report":
        if args.dir is None:
            raise SweepUsageError("sweep report: expected the sweep's output folder: locoqp sweep report DIR")
        print(write_report(args.dir))
        return 0
    if args.dir is not None:
        raise SweepUsageError(f"sweep: unexpected argument {args.dir!r} (the output folder is given by --out)")
    if args.out is None:
        raise SweepUsageError("sweep: --out DIR is required (where trials.jsonl and sweep.json go)")
    if args.limit is not None and args.limit < 0:
        raise SweepUsageError(f"--limit: expected an integer >= 0, got {args.limit}")
    spec = load_spec(args.spec)
    summary = run_sweep(spec, args.out, workers=args.workers, address=args.address, resume=args.resume,
                        limit=args.limit, progress=not args.quiet)
    c = summary.counts
    print(f"{c['recorded']} of {c['trials']} trials recorded ({c['succeeded']} succeeded, {c['unsuccessful']} failed, "
          f"{c['errors']} errors), {c['missing']} missing; this run: {summary.ran} trials in {summary.wall_s:.1f} s "
          f"on {summary.workers} workers -> {args.out}/trials.jsonl")
    if summary.interrupted:
        print("interrupted: the finished trials are recorded; --resume runs the rest", file=sys.stderr)
        return 130
    return 0
