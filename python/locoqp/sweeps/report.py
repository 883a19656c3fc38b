"""``locoqp sweep report DIR``: success rates per parameter bin, and plots, from ``DIR/trials.jsonl``.

Writes ``DIR/report.md`` (returned as text) and ``DIR/plots/*.png`` (matplotlib, Agg):

- for every parameter that varies, a table of the success rate per bin and robot (a numeric parameter with
  at most 16 distinct values has a bin per value, else about 8 equal bins of a round width; push directions
  16 bins of 22.5 deg);
  a trial that raised counts in "errors", not in the rate;
- below each, the median ZMP tracking RMS (mm) per bin of the trials that did not fall;
- with exactly two varying parameters, their cross table per robot;
- plots where the parameter exists: ``push_directions.png`` (polar: fraction of pushes recovered per
  direction, over every other parameter, one panel per robot and scenario), ``success_vs_<parameter>.png`` for the terrain
  amplitude, every model-error key and the estimation latency.

The success rate of a bin is successes / trials run to the end (no error), shown as ``k/n (p %)``.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

from matplotlib.figure import Figure

from locoqp.sweeps.store import MANIFEST, SweepFolderError, read_records

MAX_EXACT_BINS = 16
N_BINS = 8
PLOTTED = ("terrain.amplitude_m", "estimation.latency_s")


def _flat_params(rec: dict) -> dict:
    return {f"{s}.{k}": v for s, keys in (rec.get("params") or {}).items() for k, v in keys.items()}


class Binner:
    """Bins of one parameter over the values seen: exact values (few, or names) or equal-width intervals."""

    def __init__(self, key: str, values):
        self.key = key
        vals = sorted(set(values), key=lambda v: (isinstance(v, str), v))
        self.numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals)
        self.exact = not self.numeric or len(vals) <= MAX_EXACT_BINS
        self.values = vals
        if key == "push.direction_deg" and not self.exact:
            self.edges = [22.5 * i - 11.25 for i in range(17)]
        elif not self.exact:
            self.edges = _round_edges(float(vals[0]), float(vals[-1]))

    def bin(self, v):
        if self.exact:
            return v
        if self.key == "push.direction_deg":
            v = (v + 11.25) % 360.0 - 11.25
        for i in range(len(self.edges) - 1):
            if v < self.edges[i + 1] or i == len(self.edges) - 2:
                return i
        return len(self.edges) - 2

    def bins(self) -> list:
        return self.values if self.exact else list(range(len(self.edges) - 1))

    def label(self, b) -> str:
        if self.exact:
            return f"{b:g}" if self.numeric else str(b)
        return f"[{self.edges[b]:.4g}, {self.edges[b + 1]:.4g})"

    def centre(self, b) -> float:
        return float(b) if self.exact else 0.5 * (self.edges[b] + self.edges[b + 1])


def _round_edges(lo: float, hi: float) -> list:
    """About N_BINS equal bins covering [lo, hi], the width 1, 2, 2.5 or 5 x 10^k, the edges its multiples."""
    raw = (hi - lo) / N_BINS or 1.0
    k = 10.0 ** math.floor(math.log10(raw))
    step = next(m * k for m in (1, 2, 2.5, 5, 10) if m * k >= raw * (1 - 1e-9))
    first = math.floor(lo / step + 1e-9) * step
    n = max(int(math.ceil((hi - first) / step - 1e-9)), 1)  # the last bin is closed: hi is in it
    digits = max(0, 2 - int(math.floor(math.log10(step))))
    return [round(first + i * step, digits) for i in range(n + 1)]


class Tally:
    def __init__(self):
        self.ok = self.n = self.errors = 0

    def add(self, rec: dict) -> None:
        if rec.get("error"):
            self.errors += 1
        else:
            self.n += 1
            self.ok += bool(rec.get("success"))

    @property
    def rate(self) -> float:
        return self.ok / self.n if self.n else float("nan")

    def cell(self, single: bool = False) -> str:
        """``k/n (p %)``; with ``single`` (a table of one trial per cell) "yes", "no" or "err"."""
        if single and self.n + self.errors == 1:
            return "err" if self.errors else ("yes" if self.ok else "no")
        if not self.n:
            return f"- ({self.errors} errors)" if self.errors else "-"
        text = f"{self.ok}/{self.n} ({100 * self.rate:.0f} %)"
        return text + (f", {self.errors} err" if self.errors else "")


def _group(rec: dict) -> str:
    return f"{rec['robot']} {rec['scenario']}"


def _table(header: list, rows: list) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def varying_parameters(records) -> dict:
    """{key: Binner} of the parameters that take more than one value."""
    values = defaultdict(list)
    for r in records:
        for k, v in _flat_params(r).items():
            values[k].append(v)
    return {k: Binner(k, vs) for k, vs in values.items() if len(set(vs)) > 1}


def success_by_bin(records, binner: Binner) -> dict:
    """{group: {bin: Tally}} with group "robot scenario"."""
    out = defaultdict(lambda: defaultdict(Tally))
    for r in records:
        v = _flat_params(r).get(binner.key)
        if v is not None:
            out[_group(r)][binner.bin(v)].add(r)
    return out


def write_report(folder: str | Path) -> str:
    folder = Path(folder)
    records = read_records(folder)
    if not records:
        raise SweepFolderError(f"sweep report: {str(folder)!r} holds no trials (no {folder / 'trials.jsonl'})")
    manifest = json.loads((folder / MANIFEST).read_text()) if (folder / MANIFEST).is_file() else {}
    groups = sorted({_group(r) for r in records})
    name = (manifest.get("spec", {}).get("sweep", {}) or {}).get("name", folder.name)
    c = manifest.get("counts", {})
    parts = [f"# Sweep {name}", "",
             f"{len(records)} trials recorded of {c.get('trials', '?')} ({folder}); success: not fallen, every "
             f"planned footstep completed.", ""]
    overall = defaultdict(Tally)
    for r in records:
        overall[_group(r)].add(r)
    parts += [_table(["robot scenario", "succeeded"], [[g, overall[g].cell()] for g in groups]), ""]
    params = varying_parameters(records)
    for key, binner in params.items():
        tallies = success_by_bin(records, binner)
        rows = [[binner.label(b)] + [tallies[g][b].cell() for g in groups] for b in binner.bins()]
        parts += [f"## Success by {key}", "", _table([key] + groups, rows), ""]
        parts += _tracking_table(records, binner, groups)
    if len(params) == 2:
        parts += _cross_tables(records, *params.values(), groups)
    plots = write_plots(folder / "plots", records, params, groups)
    if plots:
        parts += ["Plots: " + ", ".join(str(p.relative_to(folder)) for p in plots), ""]
    text = "\n".join(parts)
    (folder / "report.md").write_text(text + "\n")
    return text


def _tracking_table(records, binner: Binner, groups) -> list:
    """Median ZMP tracking RMS (mm) per bin and group, over the trials that ran to the end."""
    vals = defaultdict(list)
    for r in records:
        m = r.get("metrics") or {}
        v = _flat_params(r).get(binner.key)
        if v is not None and m.get("zmp_tracking_rms_m") is not None and not m.get("fell"):
            vals[(_group(r), binner.bin(v))].append(1e3 * m["zmp_tracking_rms_m"])
    if not vals:
        return []

    def cell(g, b):
        xs = sorted(vals.get((g, b), []))
        if not xs:
            return "-"
        mid = len(xs) // 2
        return f"{(xs[mid] if len(xs) % 2 else 0.5 * (xs[mid - 1] + xs[mid])):.1f}"

    rows = [[binner.label(b)] + [cell(g, b) for g in groups] for b in binner.bins()]
    return [f"Median ZMP tracking RMS (mm) of the trials that did not fall, by {binner.key}:", "",
            _table([binner.key] + groups, rows), ""]


def _cross_tables(records, a: Binner, b: Binner, groups) -> list:
    parts = []
    for g in groups:
        t = defaultdict(Tally)
        for r in records:
            if _group(r) == g:
                p = _flat_params(r)
                t[(a.bin(p[a.key]), b.bin(p[b.key]))].add(r)
        single = all(v.n + v.errors <= 1 for v in t.values())
        rows = [[a.label(x)] + [t[(x, y)].cell(single) for y in b.bins()] for x in a.bins()]
        parts += [f"## {g}: success by {a.key} x {b.key}" + (" (one trial a cell)" if single else ""), "",
                  _table([f"{a.key} \\ {b.key}"] + [b.label(y) for y in b.bins()], rows), ""]
    return parts


def write_plots(out: Path, records, params: dict, groups) -> list:
    """The report's PNG figures into ``out`` (Matplotlib's `Figure` objects: the global backend is left alone)."""
    written = []
    out.mkdir(parents=True, exist_ok=True)
    if "push.direction_deg" in params:
        d = params["push.direction_deg"]
        t = success_by_bin(records, d)
        fig = Figure(figsize=(4.2 * len(groups), 4.6))
        axes = fig.subplots(1, len(groups), subplot_kw={"projection": "polar"}, squeeze=False)
        for ax, g in zip(axes[0], groups):
            bins = [b for b in d.bins() if t[g][b].n]
            if bins:
                th = [math.radians(d.centre(b)) for b in bins + bins[:1]]
                ax.plot(th, [t[g][b].rate for b in bins + bins[:1]], marker="o")
                ax.fill(th, [t[g][b].rate for b in bins + bins[:1]], alpha=0.2)
            ax.set_ylim(0, 1.0)
            ax.set_title(f"{g}: {sum(t[g][b].n for b in bins)} pushes", fontsize=10)
        fig.suptitle("fraction of pushes recovered by force direction (0 deg: pushed forward, 90: to the left)",
                     fontsize=10)
        written.append(_save(fig, out / "push_directions.png"))
    for key, binner in params.items():
        if not binner.numeric or not (key in PLOTTED or key.startswith("model_error.")):
            continue
        fig = Figure(figsize=(6, 4))
        ax = fig.subplots()
        t = success_by_bin(records, binner)
        for g in groups:
            bins = [b for b in binner.bins() if t[g][b].n]
            ax.plot([binner.centre(b) for b in bins], [t[g][b].rate for b in bins], marker="o", label=g)
        ax.set_xlabel(key)
        ax.set_ylabel("success rate")
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
        ax.legend()
        written.append(_save(fig, out / f"success_vs_{key.replace('.', '_')}.png"))
    return written


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
