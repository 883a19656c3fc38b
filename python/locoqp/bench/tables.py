"""Summary tables shared by the Python solver table and the C++ harness table.

Every tick counts: a tick whose point fails the KKT check of :mod:`locoqp.bench.kkt` (or for which the
solver returned no point or reported a failure) is a failure, counted in the failures column, and its
time stays in the median, p99 and max (a failed solve took that time too).
"""

from __future__ import annotations

import numpy as np

from locoqp.bench.kkt import KKT_TOL


def summarize(times_s: np.ndarray, kkt: np.ndarray, reported_ok: np.ndarray | None = None) -> dict:
    """One row. times_s: (repeats, T) seconds; kkt: (T, 2) primal and dual residuals; reported_ok: (T,)
    whether the solver itself reported success (None: not known). A tick's time is its median over the
    repeats."""
    per_tick = np.median(times_s, axis=0) * 1e6
    worst = np.max(kkt, axis=1)
    ok = worst <= KKT_TOL
    if reported_ok is not None:
        ok &= reported_ok.astype(bool)
    checked = kkt[np.isfinite(worst)]
    return dict(
        median=float(np.median(per_tick)),
        p99=float(np.percentile(per_tick, 99)),
        max=float(np.max(per_tick)),
        failures=int((~ok).sum()),
        no_point=int((~np.isfinite(worst)).sum()),
        worst_primal=float(checked[:, 0].max()) if checked.size else np.inf,
        worst_dual=float(checked[:, 1].max()) if checked.size else np.inf,
        per_tick=per_tick,
        ok=ok,
    )


def fmt(v, digits: int = 1) -> str:
    if v is None or not np.isfinite(v):
        return "-"
    if v >= 1000:
        return f"{v:,.0f}"
    return f"{v:.{digits}f}"


def markdown_table(rows: dict, reference: str, notes: dict | None = None) -> str:
    """Rows sorted by median; ratios to ``reference``'s median. notes: name -> warm-start column text."""
    notes = notes or {}
    ref = rows[reference]["median"]
    lines = [
        f"| solver | warm start | median (us) | p99 (us) | max (us) | median / {reference} | failures (KKT > 1e-6 or no point) | worst primal | worst dual |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for nm in sorted(rows, key=lambda k: rows[k]["median"]):
        r = rows[nm]
        lines.append(
            f"| {nm} | {notes.get(nm, '')} | {fmt(r['median'])} | {fmt(r['p99'])} | {fmt(r['max'])} | "
            f"{fmt(r['median'] / ref, 2)}x | {r['failures']} | {r['worst_primal']:.1e} | {r['worst_dual']:.1e} |")
    return "\n".join(lines)
