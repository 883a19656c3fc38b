"""Figures of a run, for a locomotion engineer: written as PNG files by ``locoqp run ... --plots DIR``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from locoqp.reports.log import RunLog
from locoqp.vocabulary import FOOT_NAMES


def _figure(nrows: int = 1, ncols: int = 1, **kwargs):
    """A figure and its axes, without pyplot: Matplotlib's object API draws with the Agg canvas and never
    touches the global backend (a notebook or GUI session importing locoqp keeps its own)."""
    fig = Figure(figsize=kwargs.pop("figsize"))
    return fig, fig.subplots(nrows, ncols, **kwargs)


def write_plots(log: RunLog, out_dir: str | Path) -> list[Path]:
    """Write the run's figures into ``out_dir``; returns the files written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    a = log.arrays()
    if len(log) == 0:
        raise ValueError("write_plots: the run log is empty (no control tick was recorded)")
    t = a["t_s"]
    files = []

    def save(fig, name):
        path = out / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        files.append(path)

    # ZMP: top view with support polygons, and x/y against time.
    fig, axes = _figure(1, 2, figsize=(12, 4.5))
    ax = axes[0]
    for _, _, poly in log.support_polygons:
        poly = np.asarray(poly)
        closed = np.vstack([poly, poly[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color="0.7", lw=0.8)
    ax.plot(a["p_W_zmp_ref"][:, 0], a["p_W_zmp_ref"][:, 1], "k--", lw=1.2, label="ZMP reference")
    ax.plot(a["p_W_zmp"][:, 0], a["p_W_zmp"][:, 1], "C3", lw=0.8, alpha=0.8, label="measured ZMP")
    ax.plot(a["p_W_com"][:, 0], a["p_W_com"][:, 1], "C0", lw=1.2, label="COM")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Top view (world frame), support polygons in grey")
    ax.legend(fontsize=8)
    ax = axes[1]
    for i, name in enumerate("xy"):
        ax.plot(t, a["p_W_zmp_ref"][:, i], f"C{i}--", lw=1.0, label=f"ZMP ref {name}")
        ax.plot(t, a["p_W_zmp"][:, i], f"C{i}", lw=0.6, alpha=0.6, label=f"ZMP {name}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m")
    ax.set_title("ZMP reference vs measured")
    ax.legend(fontsize=8, ncol=2)
    save(fig, "zmp.png")

    # COM against the nominal COM.
    fig, axes = _figure(3, 1, figsize=(10, 7), sharex=True)
    for i, name in enumerate("xyz"):
        axes[i].plot(t, a["p_W_com_ref"][:, i], "k--", lw=1.0, label="nominal")
        axes[i].plot(t, a["p_W_com"][:, i], "C0", lw=1.0, label="measured")
        axes[i].set_ylabel(f"COM {name} (m)")
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    save(fig, "com.png")

    # Contact timeline and forces.
    fig, axes = _figure(2, 1, figsize=(10, 6), sharex=True)
    for i, foot in enumerate(FOOT_NAMES):
        axes[0].fill_between(t, i + 0.05, i + 0.45, where=a["contact_plan"][:, i].astype(bool), color="0.6", step="post",
                             label="plan" if i == 0 else None)
        axes[0].fill_between(t, i + 0.55, i + 0.95, where=a["contact_measured"][:, i].astype(bool), color="C2", step="post",
                             label="measured" if i == 0 else None)
    axes[0].set_yticks([0.5, 1.5], list(FOOT_NAMES))
    axes[0].set_title("Foot contact")
    axes[0].legend(fontsize=8, loc="upper right")
    for i, foot in enumerate(FOOT_NAMES):
        axes[1].plot(t, a["f_W_feet"][:, i, 2], f"C{i}", label=f"{foot} normal")
        axes[1].plot(t, np.linalg.norm(a["f_W_feet"][:, i, :2], axis=1), f"C{i}:", label=f"{foot} tangential")
    axes[1].set_ylabel("N")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(fontsize=8)
    save(fig, "contacts.png")

    # Torques normalised by their limits: 1 is the limit.
    fig, ax = _figure(figsize=(10, 4))
    tau = a["tau"]
    upper = np.asarray(log.tau_upper)
    lower = np.asarray(log.tau_lower)
    ratio = np.where(tau >= 0, tau / np.where(upper > 0, upper, np.inf), tau / np.where(lower < 0, -lower, np.inf))
    ax.plot(t, ratio, lw=0.5)
    ax.axhline(1.0, color="k", lw=1)
    ax.axhline(-1.0, color="k", lw=1)
    ax.set_ylim(-1.1, 1.1)
    ax.set_ylabel("tau / limit")
    ax.set_xlabel("t (s)")
    ax.set_title("Joint torques against their limits (each line one joint)")
    save(fig, "torques.png")

    # Solve time per tick and its histogram, coloured by solver path.
    fig, axes = _figure(1, 2, figsize=(12, 4))
    us = a["solve_time_s"] * 1e6
    names = ["warm start", "active set", "fallback solver", "safe fallback"]
    for p, name in enumerate(names):
        sel = a["path"] == p
        if np.any(sel):
            axes[0].plot(t[sel], us[sel], ".", ms=1.5, color=f"C{p}", label=name)
    axes[0].set_xlabel("t (s)")
    axes[0].set_ylabel("QP solve time (us)")
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8, markerscale=6)
    axes[1].hist(us, bins=60, color="C0")
    axes[1].set_xlabel("QP solve time (us)")
    axes[1].set_ylabel("ticks")
    axes[1].set_title(f"median {np.median(us):.1f} us, p99 {np.percentile(us, 99):.1f} us")
    save(fig, "solve_time.png")
    return files
