"""Solver benchmark: locoqp against other QP solvers on controller-shaped QP sequences.

Run ``python bench/bench_solvers.py --out DIR`` (or ``--qps FILE.npz`` to replay QPs recorded by the
controller, format in :mod:`locoqp.solver.qp_sequence`). Writes ``DIR/bench_solvers.md`` (tables) and
``DIR/bench_solvers.png`` (time distributions), plus the raw times in ``DIR/bench_solvers_times.npz``.

Protocol (a noisy 2-core machine):

- every solver gets the same QPs, tick after tick, warm-started from its own previous tick where its
  API allows (see :mod:`locoqp.solver.benchmark_peers`);
- the solvers are interleaved by chunks of ``--chunk`` consecutive ticks (default 50): each solver runs
  the chunk's ticks (warm-started from its own previous tick), then the next solver, in an order that
  rotates from chunk to chunk and from repeat to repeat. Chunks (not single ticks) keep each solver's
  workspace in cache as in a control loop, while spreading the machine's noise over all solvers. The
  whole sequence is repeated ``--repeats`` times and each tick's time is the median over the repeats;
- timed: the solver's own API calls (for Python solvers their Python overhead counts; the conversion of
  the problem into their input format is done beforehand and not timed). Every input array is read
  once right before its timed call (warm cache, as in a controller that has just built the QP);
- locoqp is timed twice: through its Python API (``QpSolver.solve``, same conditions as the peers),
  and in a C++ loop (``locoqp._solver_testing.benchmark_sequence``: the C++ ``QpSolver::solve`` call as the
  controller makes it);
- every returned point is checked independently: scaled primal residual, and the smallest scaled dual
  residual over multipliers of the constraints active at the point (bounded least squares, signs
  enforced). A point missing 1e-6 on either is a failure, not a time.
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

from locoqp._solver_testing import benchmark_sequence
from locoqp.solver import QpSolver
from locoqp.solver.benchmark_peers import ALL_PEERS, Qp
from locoqp.solver.qp_sequence import QpSequence
from locoqp.solver.synthetic import controller_like_sequence

KKT_FAIL = 1e-6
LOCOQP_CPP = "locoqp (C++ loop)"
LOCOQP_PY = "locoqp (Python API)"


# ---- independent KKT check --------------------------------------------------------------------------
def kkt_check(qp: Qp, z, active_tol: float = KKT_FAIL):
    """(primal, dual) scaled residuals of the point z, with the best multipliers for the constraints
    active at z (equalities free, active inequalities and bounds sign-constrained). inf if z is None."""
    from scipy.optimize import lsq_linear

    if z is None or not np.all(np.isfinite(z)):
        return np.inf, np.inf
    z = np.asarray(z, dtype=float)
    n = qp.n
    Az, Pz = qp.A @ z, qp.P @ z
    viol = [np.abs(Az - qp.b), np.maximum(Pz - qp.f, 0), np.maximum(qp.lb - z, 0), np.maximum(z - qp.ub, 0)]
    rp = max([v.max() for v in viol if v.size] + [0.0])
    sp = 1 + max([np.abs(v).max() for v in (Az, qp.b, Pz, z) if v.size] + [0.0])
    thr = active_tol * sp
    act_p = np.where(np.isfinite(qp.f) & (qp.f - Pz <= thr))[0]
    act_l = np.where(np.isfinite(qp.lb) & (z - qp.lb <= thr))[0]
    act_u = np.where(np.isfinite(qp.ub) & (qp.ub - z <= thr))[0]
    cols = [qp.A.T, qp.P[act_p].T, -np.eye(n)[:, act_l], np.eye(n)[:, act_u]]
    M = np.hstack(cols)
    neq = qp.A.shape[0]
    lo = np.concatenate([np.full(neq, -np.inf), np.zeros(M.shape[1] - neq)])
    r0 = qp.W @ z + qp.g
    if M.shape[1]:
        sol = lsq_linear(M, -r0, bounds=(lo, np.full(M.shape[1], np.inf)), method="bvls", lsmr_tol="auto")
        v = sol.x
    else:
        v = np.zeros(0)
    Ay = qp.A.T @ v[:neq]
    Py = qp.P[act_p].T @ v[neq : neq + len(act_p)]
    yb = M[:, neq + len(act_p) :] @ v[neq + len(act_p) :]
    rd = np.abs(r0 + Ay + Py + yb).max()
    sd = 1 + max(np.abs(qp.W @ z).max(), np.abs(qp.g).max(), np.abs(Ay).max() if Ay.size else 0.0,
                 np.abs(Py).max() if Py.size else 0.0, np.abs(yb).max() if yb.size else 0.0)
    return rp / sp, rd / sd


def _touch(arrays) -> float:
    s = 0.0
    for a in arrays:
        if isinstance(a, np.ndarray):
            s += float(np.add.reduce(a, axis=None, where=np.isfinite(a))) if a.size else 0.0
    return s


def _touch_prepared(d) -> float:
    if isinstance(d, tuple):
        return sum(_touch_prepared(x) for x in d)
    if isinstance(d, np.ndarray):
        return _touch([d])
    if hasattr(d, "data") and isinstance(getattr(d, "data"), np.ndarray):  # scipy sparse
        return _touch([d.data])
    return 0.0


# ---- one sequence -------------------------------------------------------------------------------------
def run_sequence(seq: QpSequence, repeats: int, peers, chunk: int = 50, log=print):
    T = len(seq)
    dense = [Qp(q.W.to_dense(), q.g, q.A, q.b, q.P, q.f, q.lb, q.ub) for q in seq]
    structured = [q.as_tuple() for q in seq]
    prepared = {p.name: [p.prepare(qp) for qp in dense] for p in peers}
    names = [LOCOQP_CPP, LOCOQP_PY] + [p.name for p in peers]
    times = {nm: np.full((repeats, T), np.nan) for nm in names}
    zs = {nm: [None] * T for nm in names}
    sink = 0.0
    for r in range(repeats):
        t0 = time.time()
        out = benchmark_sequence(structured, None, 1, True)
        times[LOCOQP_CPP][r] = out["time_s"][0]
        zs[LOCOQP_CPP] = [np.asarray(z) for z in out["z"]]
        py = QpSolver()
        for p in peers:
            p.reset()
        runners = [(LOCOQP_PY, None)] + [(p.name, p) for p in peers]
        for ci, c0 in enumerate(range(0, T, chunk)):
            k = (ci + r) % len(runners)
            for nm, p in runners[k:] + runners[:k]:
                for t in range(c0, min(T, c0 + chunk)):
                    if p is None:
                        args = structured[t]
                        sink += _touch(args[1:])
                        s = time.perf_counter()
                        res = py.solve(*args)
                        e = time.perf_counter()
                        z = np.array(res.z, copy=True) if res.status.name == "Optimal" else None
                    else:
                        d = prepared[nm][t]
                        sink += _touch_prepared(d)
                        s = time.perf_counter()
                        try:
                            z = p.solve(d)
                        except Exception as ex:  # a solver error is a failure of that solver on that tick
                            z = None
                            if r == 0 and t < 3:
                                log(f"  {nm}: {type(ex).__name__}: {ex}")
                        e = time.perf_counter()
                    times[nm][r, t] = e - s
                    if r == repeats - 1:
                        zs[nm][t] = z
        log(f"  repeat {r + 1}/{repeats} done in {time.time() - t0:.1f} s")
    # independent KKT check of every returned point (last repeat)
    kkt = {nm: np.array([kkt_check(dense[t], zs[nm][t]) for t in range(T)]) for nm in names}
    return names, times, kkt, out


def summarize(names, times, kkt):
    rows = {}
    for nm in names:
        per_tick = np.median(times[nm], axis=0) * 1e6  # us
        worst = np.max(kkt[nm], axis=1)
        ok = worst <= KKT_FAIL
        t_ok = per_tick[ok]
        rows[nm] = dict(
            median=float(np.median(t_ok)) if t_ok.size else np.nan,
            p99=float(np.percentile(t_ok, 99)) if t_ok.size else np.nan,
            max=float(np.max(t_ok)) if t_ok.size else np.nan,
            failures=int((~ok).sum()),
            worst_primal=float(np.max(kkt[nm][ok, 0])) if ok.any() else np.nan,
            worst_dual=float(np.max(kkt[nm][ok, 1])) if ok.any() else np.nan,
            per_tick=per_tick,
            ok=ok,
        )
    return rows


def _fmt(v, digits=1):
    if v is None or not np.isfinite(v):
        return "-"
    if v >= 1000:
        return f"{v:,.0f}"
    return f"{v:.{digits}f}"


def markdown_table(rows, peers_warm):
    ref_c = rows[LOCOQP_CPP]["median"]
    ref_p = rows[LOCOQP_PY]["median"]
    lines = [
        "| solver | warm start | median (us) | p99 (us) | max (us) | median / locoqp C++ | median / locoqp Python | KKT failures (> 1e-6) | worst primal | worst dual |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    order = sorted(rows, key=lambda k: (rows[k]["failures"] > 0, rows[k]["median"] if np.isfinite(rows[k]["median"]) else 1e18))
    for nm in order:
        r = rows[nm]
        warm = "yes" if nm in (LOCOQP_CPP, LOCOQP_PY) or peers_warm.get(nm) else "no"
        lines.append(
            f"| {nm} | {warm} | {_fmt(r['median'])} | {_fmt(r['p99'])} | {_fmt(r['max'])} | "
            f"{_fmt(r['median'] / ref_c, 1)}x | {_fmt(r['median'] / ref_p, 1)}x | {r['failures']} | "
            f"{r['worst_primal']:.1e} | {r['worst_dual']:.1e} |"
        )
    return "\n".join(lines)


def plot(all_rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(all_rows), figsize=(7 * len(all_rows), 5), squeeze=False)
    for ax, (title, rows) in zip(axes[0], all_rows.items()):
        order = sorted(rows, key=lambda k: rows[k]["median"] if np.isfinite(rows[k]["median"]) else 1e18)
        for nm in order:
            t = np.sort(rows[nm]["per_tick"][rows[nm]["ok"]])
            if t.size == 0:
                continue
            lw = 2.5 if nm.startswith("locoqp") else 1.2
            ax.step(t, np.arange(1, t.size + 1) / t.size, where="post", lw=lw, label=f"{nm} ({_fmt(rows[nm]['median'])} us)")
        ax.set_xscale("log")
        ax.set_xlabel("solve time per tick (us, median over repeats)")
        ax.set_ylabel("fraction of ticks")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def machine_info():
    cpu = platform.processor() or "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return dict(cpu=cpu, cores=os.cpu_count(), python=platform.python_version(), platform=platform.platform(),
                load=os.getloadavg() if hasattr(os, "getloadavg") else None)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="bench/results", help="output directory (default bench/results)")
    ap.add_argument("--qps", default=None, help="replay a recorded QP sequence (.npz, locoqp.qp_sequence/1)")
    ap.add_argument("--ticks", type=int, default=1000, help="ticks per generated sequence")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--switch-every", type=int, default=250, help="ticks between contact switches (generated)")
    ap.add_argument("--solvers", default="all", help="comma-separated peer names, or 'all', or 'none'")
    ap.add_argument("--chunk", type=int, default=50, help="ticks a solver runs before the next one takes over")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = print

    peers = []
    wanted = None if args.solvers == "all" else set() if args.solvers == "none" else {
        name.strip().lower() for name in args.solvers.split(",") if name.strip()}
    known = {cls.name.lower() for cls in ALL_PEERS}
    if wanted and wanted - known:
        raise ValueError(f"--solvers: unknown solver(s) {sorted(wanted - known)}; expected names from "
                         f"{sorted(cls.name for cls in ALL_PEERS)} (any case), 'all' or 'none'")
    for cls in ALL_PEERS:
        if wanted is not None and cls.name.lower() not in wanted:
            continue
        p = cls()
        try:
            p.available()
            peers.append(p)
        except Exception as e:  # missing package or licence
            log(f"skipping {cls.name}: {type(e).__name__}: {e}")

    if args.qps:
        seqs = {f"recorded: {Path(args.qps).name}": QpSequence.load(args.qps)}
    else:
        seqs = {
            f"controller-shaped, slowly varying, contact switch every {args.switch_every} ticks": controller_like_sequence(
                args.ticks, seed=args.seed, switch_every=args.switch_every),
            "controller-shaped, 10x faster variation": controller_like_sequence(
                args.ticks, seed=args.seed + 1, switch_every=args.switch_every, variation=10.0),
        }
    info = machine_info()
    started = datetime.datetime.now().isoformat(timespec="seconds")
    all_rows, raw = {}, {}
    md = [
        "# QP solver benchmark",
        "",
        f"Run {started} on {info['cpu']} ({info['cores']} cores), Python {info['python']}, load average at start "
        f"{info['load']}. {args.repeats} repeats, solvers interleaved by chunks of {args.chunk} ticks, per-tick median over repeats.",
        "",
        "Timed: each solver's own API calls (Python solvers through their Python API; input conversion not timed), "
        "locoqp through Python (`QpSolver.solve`) and in a C++ loop (`QpSolver::solve`, the controller's call). "
        "Every point is checked independently (scaled primal residual and best scaled dual residual over "
        "sign-constrained multipliers of the active constraints); a miss of 1e-6 is a failure and its time is dropped.",
        "",
        "Peer tolerances (the loosest that passes the 1e-6 check, see locoqp.solver.benchmark_peers): "
        + (", ".join(f"{p.name} {p.tol:.0e}" for p in peers if getattr(p, "tol", None)) or "-") + ".",
        "",
    ]
    for title, seq in seqs.items():
        q0 = seq[0]
        log(f"sequence '{title}': {len(seq)} QPs, first n = {q0.n}, n_eq = {q0.A.shape[0]}, n_ineq = {q0.P.shape[0]}")
        names, times, kkt, cpp_out = run_sequence(seq, args.repeats, peers, args.chunk, log)
        rows = summarize(names, times, kkt)
        all_rows[title] = rows
        for nm in names:
            raw[f"{title} | {nm}"] = times[nm]
        paths = np.bincount(cpp_out["path"], minlength=4)
        sizes = sorted({(q.n, q.A.shape[0], q.P.shape[0]) for q in seq})
        md += [
            f"## {title}",
            "",
            f"{len(seq)} QPs; sizes (n, n_eq, n_ineq): {sizes}. locoqp paths: warm start {paths[1]}, "
            f"active-set iterations {paths[2]}, fallback {paths[3]}.",
            "",
            markdown_table(rows, {p.name: p.warm for p in peers}),
            "",
        ]
        peers_ok = [nm for nm in rows if not nm.startswith("locoqp") and rows[nm]["failures"] == 0]
        if peers_ok:
            best = min(peers_ok, key=lambda k: rows[k]["median"])
            md += [
                f"Fastest other solver without failures: {best}, median {_fmt(rows[best]['median'])} us = "
                f"{rows[best]['median'] / rows[LOCOQP_CPP]['median']:.1f}x locoqp's C++ median and "
                f"{rows[best]['median'] / rows[LOCOQP_PY]['median']:.1f}x locoqp's Python median.",
                "",
            ]
        log(markdown_table(rows, {p.name: p.warm for p in peers}))
    plot(all_rows, out / "bench_solvers.png")
    md += ["![solve-time distributions](bench_solvers.png)", ""]
    md += [f"Load average at the end: {os.getloadavg() if hasattr(os, 'getloadavg') else None}.", ""]
    (out / "bench_solvers.md").write_text("\n".join(md))
    np.savez_compressed(out / "bench_solvers_times.npz", **{k: v for k, v in raw.items()},
                        meta=np.array(json.dumps(dict(info=info, started=started, args=vars(args)))))
    log(f"wrote {out / 'bench_solvers.md'} and {out / 'bench_solvers.png'}")
    return all_rows


def run(qps_path=None, out_dir="bench/results", solver_names=None, repeats: int = 3, ticks: int = 1000) -> int:
    """Entry point for ``locoqp bench solvers``: the benchmark on a recorded sequence (``qps_path``) or on
    generated controller-shaped sequences. Returns 0 (exit code)."""
    argv = ["--out", str(out_dir), "--repeats", str(repeats), "--ticks", str(ticks)]
    if qps_path:
        argv += ["--qps", str(qps_path)]
    if solver_names:
        argv += ["--solvers", solver_names if isinstance(solver_names, str) else ",".join(solver_names)]
    main(argv)
    return 0


if __name__ == "__main__":
    main()
