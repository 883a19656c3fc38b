"""ZMP planning benchmark: plan time for a 10-footstep walk (about 16 s of horizon).

Times, in one run on this machine:
  * locoqp closed form (constant COM height): the plan alone (Riccati solution cached in the planner)
    and, for the headline ratio, construction + plan: locoqp's ZmpPlanner solves its Riccati equation in
    the constructor, Drake's Plan solves its own, so only construction + plan is the same work;
  * locoqp numeric time-varying LQR (known COM height z(t), RK4 grid),
  * Drake's closed-form ZmpPlanner (pydrake.planning.ZmpPlanner) on the same reference, run in a
    separate Python (pydrake's wheel may live in another virtual environment) as a subprocess,
and checks that the nominal COM of the three agree. Writes bench_zmp.md and bench_zmp.png into --out.

    python bench/bench_zmp.py --out results/bench_zmp [--drake-python /work/venv-drake/bin/python]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import textwrap
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from locoqp.planning import ZmpPlanner, zmp_reference_from_footsteps

COM_HEIGHT = 0.9
GRAVITY = 9.81

DRAKE_SCRIPT = textwrap.dedent(
    """
    import json, sys, time
    import numpy as np
    from pydrake.planning import ZmpPlanner
    from pydrake.trajectories import PiecewisePolynomial
    from importlib.metadata import version
    cfg = json.load(sys.stdin)
    times = np.array(cfg["times"]); knots = np.array(cfg["knots"])
    x0 = np.array(cfg["x0"]); ts = np.array(cfg["sample_times"])
    zmp_d = PiecewisePolynomial.FirstOrderHold(times, knots.T)
    Q = np.array(cfg["Q"]); R = np.array(cfg["R"])
    samples = []
    for _ in range(cfg["warmup"]):
        ZmpPlanner().Plan(zmp_d, x0, cfg["height"], cfg["gravity"], Q, R)
    for _ in range(cfg["repeats"]):
        planner = ZmpPlanner()
        t0 = time.perf_counter()
        planner.Plan(zmp_d, x0, cfg["height"], cfg["gravity"], Q, R)
        samples.append(time.perf_counter() - t0)
    com = np.array([planner.get_nominal_com(t) for t in ts]).reshape(len(ts), 2)
    print(json.dumps({"times_s": samples, "com": com.tolist(), "S": planner.get_Vxx().tolist(),
                      "version": version("drake")}))
    """
)


def walk_reference(n_steps=10, step_length=0.25, width=0.2, ss=0.8, ds=0.4):
    """10 alternating steps forward; the last one closes the feet. Horizon about 16 s."""
    landings = []
    for k in range(n_steps):
        x = step_length * (k + 1) if k < n_steps - 1 else step_length * (n_steps - 1)
        landings.append([x, width / 2 if k % 2 == 0 else -width / 2])
    return zmp_reference_from_footsteps(np.array(landings), [0.0, width / 2], [0.0, -width / 2],
                                        single_support_s=ss, double_support_s=ds, initial_hold_s=1.0,
                                        final_hold_s=2.6)


def time_call(fn, repeats, warmup=3):
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return np.array(out)


def interleaved_with_drake(locoqp_fn, cfg):
    """(locoqp times, Drake result) measured alternately in this process, or None if pydrake is absent."""
    try:
        from pydrake.planning import ZmpPlanner as DrakeZmpPlanner
        from pydrake.trajectories import PiecewisePolynomial
    except ImportError:
        return None
    zmp_d = PiecewisePolynomial.FirstOrderHold(np.array(cfg["times"]), np.array(cfg["knots"]).T)
    x0, Q, R = np.array(cfg["x0"]), np.array(cfg["Q"]), np.array(cfg["R"])

    def drake_plan():
        planner = DrakeZmpPlanner()
        planner.Plan(zmp_d, x0, cfg["height"], cfg["gravity"], Q, R)
        return planner

    for _ in range(cfg["warmup"]):
        locoqp_fn(), drake_plan()
    t_l, t_d = [], []
    for i in range(cfg["repeats"]):
        for which in ((0, 1) if i % 2 == 0 else (1, 0)):  # alternate who goes first
            t0 = time.perf_counter()
            planner = locoqp_fn() if which == 0 else drake_plan()
            (t_l if which == 0 else t_d).append(time.perf_counter() - t0)
            if which == 1:
                last = planner
    com = np.array([last.get_nominal_com(t) for t in cfg["sample_times"]]).reshape(-1, 2)
    return np.array(t_l), {"times_s": t_d, "com": com.tolist(), "S": np.asarray(last.get_Vxx()).tolist(),
                           "version": version("drake")}


def run_drake(drake_python, cfg):
    if not drake_python or not Path(drake_python).exists():
        return None, f"Drake interpreter not found ({drake_python})"
    try:
        proc = subprocess.run([drake_python, "-c", DRAKE_SCRIPT], input=json.dumps(cfg), capture_output=True,
                              text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as e:
        return None, f"Drake run failed: {e}"
    if proc.returncode != 0:
        return None, "Drake run failed: " + proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "?"
    return json.loads(proc.stdout.strip().splitlines()[-1]), None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="output directory (markdown + PNG)")
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--drake-python", default=os.environ.get("LOCOQP_DRAKE_PYTHON", "/work/venv-drake/bin/python"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    ref = walk_reference()
    Q, R = np.eye(2), np.zeros((2, 2))
    x0 = np.array([0.0, 0.0, 0.0, 0.0])
    planner = ZmpPlanner(com_height=COM_HEIGHT, Q=Q, R=R, gravity=GRAVITY)
    horizon = ref.end_time - ref.start_time

    # Height trajectories for the numeric path: constant (to compare with the closed form) and varying
    # (a 2 cm bob at the step frequency, the case the numeric path exists for).
    th = np.linspace(ref.start_time, ref.end_time, 161)
    z_const = np.full(th.size, COM_HEIGHT)
    om = 2 * np.pi / 1.2
    z_var = COM_HEIGHT + 0.02 * np.sin(om * th)
    zd_var = 0.02 * om * np.cos(om * th)
    zdd_var = -0.02 * om**2 * np.sin(om * th)

    t_cf = time_call(lambda: planner.plan(ref.times, ref.knots, x0), args.repeats)
    t_nc = time_call(lambda: planner.plan_with_height(ref.times, ref.knots, x0, th, z_const, np.zeros_like(th),
                                                      np.zeros_like(th)), args.repeats)
    t_nv = time_call(lambda: planner.plan_with_height(ref.times, ref.knots, x0, th, z_var, zd_var, zdd_var),
                     args.repeats)
    t_init = time_call(lambda: ZmpPlanner(com_height=COM_HEIGHT, Q=Q, R=R), args.repeats)
    # Drake's ContinuousAlgebraicRiccatiEquation rejects R = 0 (the paper's default) as "not detectable",
    # so the side-by-side comparison uses Drake's default weights, Q = I, R = 0.1 I, for both planners.
    R_drake = 0.1 * np.eye(2)
    planner_d = ZmpPlanner(com_height=COM_HEIGHT, Q=Q, R=R_drake, gravity=GRAVITY)
    t_cf_d = time_call(lambda: planner_d.plan(ref.times, ref.knots, x0), args.repeats)
    plan_cf_d = planner_d.plan(ref.times, ref.knots, x0)

    plan_cf = planner.plan(ref.times, ref.knots, x0)
    plan_nc = planner.plan_with_height(ref.times, ref.knots, x0, th, z_const, np.zeros_like(th), np.zeros_like(th))
    plan_nv = planner.plan_with_height(ref.times, ref.knots, x0, th, z_var, zd_var, zdd_var)
    ts = np.linspace(ref.start_time, ref.end_time, 1601)
    ticks = np.arange(ref.start_time, ref.end_time, 1e-3)
    t_sample = time_call(lambda: plan_cf.evaluate(ticks), 5, warmup=1) / ticks.size

    cfg = {"times": ref.times.tolist(), "knots": ref.knots.tolist(), "x0": x0.tolist(), "height": COM_HEIGHT,
           "gravity": GRAVITY, "Q": Q.tolist(), "R": R_drake.tolist(), "sample_times": ts.tolist(),
           "repeats": args.repeats, "warmup": 3}
    # The same work for both: locoqp's construction (its Riccati solve) + plan against Drake's Plan.
    fair = interleaved_with_drake(lambda: ZmpPlanner(com_height=COM_HEIGHT, Q=Q, R=R_drake, gravity=GRAVITY).plan(
        ref.times, ref.knots, x0), cfg)
    if fair is not None:
        t_full_d, drake = fair
        drake_err, where = None, "same process, calls alternated"
    else:
        t_full_d = time_call(lambda: ZmpPlanner(com_height=COM_HEIGHT, Q=Q, R=R_drake, gravity=GRAVITY).plan(
            ref.times, ref.knots, x0), args.repeats)
        drake, drake_err = run_drake(args.drake_python, cfg)
        where = "separate interpreter"

    com_cf = plan_cf.com(ts)
    dev_nc = np.abs(plan_nc.com(ts) - com_cf).max()
    dev_nv = np.abs(plan_nv.com(ts) - com_cf).max()
    track = np.abs(plan_cf.zmp(ts) - plan_cf.zmp_ref(ts)).max()

    ms = lambda a: 1e3 * float(np.median(a))
    rows = [
        ("locoqp closed form (constant height)", ms(t_cf), f"{len(ref.times) - 1} segments"),
        ("locoqp closed form, R = 0.1 I", ms(t_cf_d), "Drake's default weights"),
        ("locoqp numeric, constant z(t) = 0.9 m", ms(t_nc), f"{plan_nc.cpp.num_grid_nodes} RK4 nodes"),
        ("locoqp numeric, z(t) = 0.9 + 0.02 sin(2 pi t / 1.2) m", ms(t_nv), f"{plan_nv.cpp.num_grid_nodes} RK4 nodes"),
        ("locoqp ZmpPlanner construction (ARE)", ms(t_init), "once per height / weights"),
        ("locoqp construction + closed-form plan, R = 0.1 I", ms(t_full_d), "the work of Drake's Plan"),
    ]
    lines = [
        "# ZMP planning benchmark",
        "",
        f"10-footstep walk, {horizon:.1f} s horizon, {len(ref.times)} ZMP knots, COM height {COM_HEIGHT} m, "
        f"Q = I, R = 0. Median of {args.repeats} plans, wall time of the Python call (includes the binding).",
        f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"{os.cpu_count()} cores.",
        "",
        "| planner | plan time (ms) | notes |",
        "|---|---:|---|",
    ]
    lines += [f"| {a} | {b:.3f} | {c} |" for a, b, c in rows]
    if drake is not None:
        t_d = 1e3 * float(np.median(drake["times_s"]))
        dev_d = np.abs(np.array(drake["com"]) - plan_cf_d.com(ts)).max()
        dS = np.abs(np.array(drake["S"]) - plan_cf_d.S(0.0)).max()
        lines.append(f"| Drake {drake['version']} ZmpPlanner.Plan (closed form), R = 0.1 I | {t_d:.3f} | same reference, {where} |")
        lines += [
            "",
            f"**Fair ratio, Drake Plan / locoqp construction + plan (the same work: each solves its Riccati "
            f"equation and plans; both R = 0.1 I): {t_d / ms(t_full_d):.1f}x** (locoqp is faster when > 1). "
            f"With locoqp's Riccati solution reused across plans (same height and weights), plan alone: "
            f"{t_d / ms(t_cf_d):.1f}x; this is not the same work as Drake's Plan. Numeric time-varying path: {ms(t_nv):.3f} ms (goal <= 5 ms); Drake / numeric: {t_d / ms(t_nv):.2f}x.",
            "",
            f"Agreement (R = 0.1 I): nominal COM, Drake vs locoqp closed form, max |difference| = {dev_d:.2e} m; "
            f"S (Drake's Vxx) vs ours: {dS:.2e}. Drake's Riccati solver rejects R = 0 (the paper's default); "
            "locoqp solves it (Hamiltonian sign function).",
        ]
    else:
        lines += ["", f"Drake: not measured ({drake_err})."]
    lines += [
        f"Nominal COM, numeric (constant z) vs closed form: {dev_nc:.2e} m; varying height vs constant: {dev_nv:.2e} m.",
        f"Nominal ZMP tracking error (closed form, R = 0): max {1e3 * track:.2f} mm.",
        f"Sampling the plan (the per-tick call, via Python in bulk): {1e6 * float(np.median(t_sample)):.2f} us per sample.",
        "The paper reports about 1/4 s per plan.",
        "",
        "![ZMP plan](bench_zmp.png)",
        "",
    ]
    (out / "bench_zmp.md").write_text("\n".join(lines))

    fig = Figure(figsize=(16, 4.5))
    axes = fig.subplots(1, 3)
    ax = axes[0]
    ax.plot(plan_cf.zmp_ref(ts)[:, 0], plan_cf.zmp_ref(ts)[:, 1], "k--", lw=1, label="ZMP reference")
    ax.plot(plan_cf.zmp(ts)[:, 0], plan_cf.zmp(ts)[:, 1], "C1", lw=1, label="nominal ZMP")
    ax.plot(com_cf[:, 0], com_cf[:, 1], "C0", lw=2, label="nominal COM")
    ax.plot(plan_nv.com(ts)[:, 0], plan_nv.com(ts)[:, 1], "C2:", lw=1.5, label="COM, varying height")
    ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)"), ax.set_title("walk, top view"), ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(ts, plan_cf.zmp_ref(ts)[:, 1], "k--", lw=1, label="y_d")
    ax.plot(ts, plan_cf.zmp(ts)[:, 1], "C1", lw=1, label="nominal ZMP y")
    ax.plot(ts, com_cf[:, 1], "C0", lw=2, label="COM y")
    if drake is not None:
        ax.plot(ts, plan_cf_d.com(ts)[:, 1], "C4", lw=1, label="COM y, R = 0.1 I")
        ax.plot(ts[::40], np.array(drake["com"])[::40, 1], "kx", ms=4, label="Drake COM y, R = 0.1 I")
    ax.set_xlabel("t (s)"), ax.set_ylabel("y (m)"), ax.set_title("lateral"), ax.legend(fontsize=8)
    ax = axes[2]
    names = ["closed form", "numeric\nconst z", "numeric\nvarying z"]
    vals = [ms(t_cf), ms(t_nc), ms(t_nv)]
    if drake is not None:
        names.insert(1, "closed form\nR = 0.1 I")
        vals.insert(1, ms(t_cf_d))
    if drake is not None:
        names.append("Drake\nclosed form")
        vals.append(1e3 * float(np.median(drake["times_s"])))
    ax.bar(names, vals, color=["C0", "C4", "C2", "C2", "C7"][-len(vals):] if drake is not None else ["C0", "C2", "C2"])
    ax.set_yscale("log"), ax.set_ylabel("plan time (ms, log)"), ax.set_title(f"{horizon:.0f} s horizon, 10 steps")
    for i, v in enumerate(vals):
        ax.text(i, v, f"{v:.3f}", ha="center", va="bottom", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "bench_zmp.png", dpi=110)
    print((out / "bench_zmp.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
