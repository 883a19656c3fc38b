"""Python solver table: locoqp's Python API against other QP solvers' Python APIs, on the same QP sequences.

Run ``locoqp bench solvers`` (records the controller's QPs first) or ``python bench/bench_solvers.py --out
DIR`` (``--qps FILE.npz`` replays recorded QPs, format in :mod:`locoqp.solver.qp_sequence`). Writes
``DIR/bench_solvers.md`` (tables) and ``DIR/bench_solvers.png`` (time distributions), plus the raw times
in ``DIR/bench_solvers_times.npz``. The C++ comparison (locoqp's C++ call against C++ peers, in one
process) is ``bench/bench_cpp.py``.

Protocol (a noisy 2-core machine):

- every solver gets the same QPs, tick after tick, and keeps its solver object between ticks, passing the
  new data through its update API where it has one (see :mod:`locoqp.bench.peers`);
- the solvers are interleaved by chunks of ``--chunk`` consecutive ticks (default 50) in an order that
  rotates from chunk to chunk and from repeat to repeat; the whole sequence is repeated ``--repeats``
  times (each repeat starts every solver cold) and each tick's time is the median over the repeats;
- timed: the solver's own API calls, Python overhead included, for locoqp too (``QpSolver.solve``); the
  conversion into each solver's input format is done beforehand and not timed, and every input array is
  read once right before its timed call (warm cache);
- every tick counts: a point is checked with the one KKT rule of :mod:`locoqp.bench.kkt` (row-normalised,
  1e-6); a tick with no point, a reported failure (locoqp: status other than Optimal) or a point that
  misses the rule is a failure, counted, and its time stays in the median, p99 and max.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from locoqp.bench.export import window_subset
from locoqp.bench.kkt import Qp, kkt_residuals
from locoqp.bench.peers import ALL_PEERS
from locoqp.bench.tables import fmt, markdown_table, summarize
from locoqp.solver import QpSolver
from locoqp.solver.qp_sequence import QpSequence
from locoqp.solver.synthetic import controller_like_sequence

LOCOQP_PY = "locoqp (Python API)"


def _touch(d) -> float:
    """Reads every array of a prepared input once (the sum of its finite entries)."""
    if isinstance(d, (tuple, list)):
        return sum(_touch(x) for x in d)
    if hasattr(d, "data") and isinstance(getattr(d, "data"), np.ndarray):  # scipy sparse
        d = d.data
    if isinstance(d, np.ndarray) and d.dtype.kind == "f" and d.size:
        return float(np.add.reduce(d, axis=None, where=np.isfinite(d)))
    return 0.0


class _LocoqpPy:
    """locoqp's Python API as a peer (same protocol): the structured Hessian the controller records."""

    name, warm = LOCOQP_PY, True

    def reset(self):
        self.solver = QpSolver()

    def solve(self, args):
        res = self.solver.solve(*args)
        return np.array(res.z, copy=True) if res.status.name == "Optimal" else None


def run_sequence(seq: QpSequence, repeats: int, peers, chunk: int = 50, log=print):
    """{name: (times (repeats, T) s, kkt (T, 2))} for locoqp's Python API and every peer."""
    T = len(seq)
    dense = [Qp.from_recorded(q) for q in seq]
    runners = [_LocoqpPy()] + list(peers)
    times = {p.name: np.full((repeats, T), np.nan) for p in runners}
    zs = {p.name: [None] * T for p in runners}
    sink = 0.0
    for r in range(repeats):
        t0 = time.time()
        for p in runners:
            p.reset()
        for ci, c0 in enumerate(range(0, T, chunk)):
            k = (ci + r) % len(runners)
            for p in runners[k:] + runners[:k]:
                for t in range(c0, min(T, c0 + chunk)):
                    d = seq[t].as_tuple() if p.name == LOCOQP_PY else p.prepare(dense[t])
                    sink += _touch(d)
                    s = time.perf_counter()
                    try:
                        z = p.solve(d)
                    except Exception as ex:  # a solver error is a failure of that solver on that tick
                        z = None
                        if r == 0 and t < 3:
                            log(f"  {p.name}: {type(ex).__name__}: {ex}")
                    times[p.name][r, t] = time.perf_counter() - s
                    if r == repeats - 1:
                        zs[p.name][t] = z
        log(f"  repeat {r + 1}/{repeats} done in {time.time() - t0:.1f} s")
    return {nm: (times[nm], np.array([kkt_residuals(dense[t], zs[nm][t]) for t in range(T)])) for nm in times}


def plot(all_rows, path):
    fig = Figure(figsize=(7 * len(all_rows), 5))
    axes = fig.subplots(1, len(all_rows), squeeze=False)
    for ax, (title, rows) in zip(axes[0], all_rows.items()):
        for nm in sorted(rows, key=lambda k: rows[k]["median"]):
            t = np.sort(rows[nm]["per_tick"])
            ax.step(t, np.arange(1, t.size + 1) / t.size, where="post", lw=2.5 if nm.startswith("locoqp") else 1.2,
                    label=f"{nm} ({fmt(rows[nm]['median'])} us, {rows[nm]['failures']} failed)")
        ax.set_xscale("log")
        ax.set_xlabel("solve time per tick (us, median over repeats; failed ticks included)")
        ax.set_ylabel("fraction of ticks")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def machine_info():
    cpu = platform.processor() or "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return dict(cpu=cpu, cores=os.cpu_count(), python=platform.python_version(), load=os.getloadavg())


def select_peers(spec: str, tolerances: dict | None = None, log=print) -> list:
    """Peer objects for ``--solvers`` ('all', 'none' or comma-separated names, any case)."""
    wanted = None if spec == "all" else set() if spec == "none" else {
        s.strip().lower() for s in spec.split(",") if s.strip()}
    short = {cls.name.lower().split()[0]: cls.name.lower() for cls in ALL_PEERS}  # "qpoases" for "qpOASES (casadi)"
    wanted = None if wanted is None else {short.get(w, w) for w in wanted}
    known = {cls.name.lower() for cls in ALL_PEERS}
    if wanted and wanted - known:
        raise ValueError(f"--solvers: unknown solver(s) {sorted(wanted - known)}; expected names from "
                         f"{sorted(cls.name for cls in ALL_PEERS)} (any case), 'all' or 'none'")
    peers = []
    for cls in ALL_PEERS:
        if wanted is not None and cls.name.lower() not in wanted:
            continue
        p = cls()
        if tolerances and cls.name in tolerances:
            p.tol = float(tolerances[cls.name])
        try:
            p.available()
            peers.append(p)
        except Exception as e:  # missing package or licence
            log(f"skipping {cls.name}: {type(e).__name__}: {e}")
    return peers


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="bench/results", help="output directory (default bench/results)")
    ap.add_argument("--qps", default=None, help="replay a recorded QP sequence (.npz, locoqp.qp_sequence/1)")
    ap.add_argument("--per-run", type=int, default=1000,
                    help="with --qps: ticks kept from the middle of each recorded run (0: all)")
    ap.add_argument("--ticks", type=int, default=1000, help="ticks per generated sequence")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--switch-every", type=int, default=250, help="ticks between contact switches (generated)")
    ap.add_argument("--solvers", default="all", help="comma-separated peer names, or 'all', or 'none'")
    ap.add_argument("--chunk", type=int, default=50, help="ticks a solver runs before the next one takes over")
    ap.add_argument("--tolerances", help="JSON from bench/tune_tolerances.py (its 'python' entry)")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        raise ValueError(f"--repeats: expected at least 1, got {args.repeats}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tolerances = json.loads(Path(args.tolerances).read_text()).get("python", {}) if args.tolerances else None
    peers = select_peers(args.solvers, tolerances)
    if args.qps:
        seq = QpSequence.load(args.qps)
        seqs = {f"recorded: {Path(args.qps).name}": window_subset(seq, args.per_run) if args.per_run else seq}
    else:
        seqs = {
            f"controller-shaped, slowly varying, contact switch every {args.switch_every} ticks": controller_like_sequence(
                args.ticks, seed=args.seed, switch_every=args.switch_every),
            "controller-shaped, 10x faster variation": controller_like_sequence(
                args.ticks, seed=args.seed + 1, switch_every=args.switch_every, variation=10.0),
        }
    info = machine_info()
    started = datetime.datetime.now().isoformat(timespec="seconds")
    md = [
        "# QP solver benchmark (Python APIs)", "",
        f"Run {started} on {info['cpu']} ({info['cores']} cores), Python {info['python']}, load average at start "
        f"{info['load']}. {args.repeats} repeats, solvers interleaved by chunks of {args.chunk} ticks, per-tick "
        "median over repeats.", "",
        "Timed: each solver's own Python API calls (input conversion not timed), locoqp through `QpSolver.solve`. "
        "Every tick counts: a tick with no point, a reported failure or a point missing the row-normalised 1e-6 "
        "KKT rule (locoqp.bench.kkt) is a failure, and its time stays in the median, p99 and max.", "",
        "Peer tolerances (bench/tune_tolerances.py): " + ", ".join(f"{p.name} {p.tol:.0e}" for p in peers if p.tol) + ".",
        "",
    ]
    all_rows, raw = {}, {}
    for title, seq in seqs.items():
        print(f"sequence '{title}': {len(seq)} QPs")
        res = run_sequence(seq, args.repeats, peers, args.chunk)
        rows = {nm: summarize(t, k) for nm, (t, k) in res.items()}
        all_rows[title] = rows
        raw.update({f"{title} | {nm}": t for nm, (t, _) in res.items()})
        notes = {LOCOQP_PY: "yes", **{p.name: "yes" if p.warm else "no" for p in peers}}
        table = markdown_table(rows, LOCOQP_PY, notes)
        md += [f"## {title}", "", f"{len(seq)} QPs.", "", table, ""]
        print(table)
    plot(all_rows, out / "bench_solvers.png")
    md += ["![solve-time distributions](bench_solvers.png)", "", f"Load average at the end: {os.getloadavg()}.", ""]
    (out / "bench_solvers.md").write_text("\n".join(md))
    np.savez_compressed(out / "bench_solvers_times.npz", **raw,
                        meta=np.array(json.dumps(dict(info=info, started=started, args=vars(args)))))
    print(f"wrote {out / 'bench_solvers.md'} and {out / 'bench_solvers.png'}")
    return all_rows


def run(qps_path=None, out_dir="bench/results", solver_names=None, repeats: int = 3, ticks: int = 1000) -> int:
    """Entry point for ``locoqp bench solvers``. Returns 0 (exit code)."""
    argv = ["--out", str(out_dir), "--repeats", str(repeats), "--ticks", str(ticks)]
    if qps_path:
        argv += ["--qps", str(qps_path)]
    if solver_names:
        argv += ["--solvers", solver_names if isinstance(solver_names, str) else ",".join(solver_names)]
    main(argv)
    return 0


if __name__ == "__main__":
    main()
