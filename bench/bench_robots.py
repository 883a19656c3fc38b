"""Robot portability benchmark: every robot through the same commands, one row per robot.

    PYTHONPATH=python python bench/bench_robots.py [--robots talos,atlas,romeo,icub,g1] [--out bench/results/robots]

Per robot (a built-in name or a robot TOML file; NAME:derived is that robot with the task gains and QP weights of
its [gains] table left out, so derived from the robot: e.g. atlas:derived):
- stand: ``locoqp run stand`` (10 s), fell or not;
- walk: ``locoqp run walk --steps 10``: fell, steps completed / planned, goal error, ZMP tracking RMS;
- turn: ``locoqp run turn``: the same figures;
- push: standing, one push of 0.15 m/s COM velocity change (impulse = 0.15 m/s x the robot's mass) from each of
  front, back, left, right (``locoqp.scenarios.standing.recovers_from_push``): recovered or not.
Writes robots.md (the table) and robots.json into ``--out``. Run it in another checkout (e.g. main) with the
same arguments to compare: the figures are those of the scenario API the CLI calls.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import tempfile
import time
from pathlib import Path

from locoqp.robots import Robot
from locoqp.robots.config import WEIGHT_NAMES
from locoqp.robots.derived import GAIN_NAMES
from locoqp.scenarios import ScenarioOptions, run_scenario
from locoqp.scenarios.standing import recovers_from_push

PUSH_DELTA_V_MPS = 0.15
DIRECTIONS = ("front", "back", "left", "right")


def without_gains(name: str, folder: Path) -> str:
    """A copy of robot ``name``'s config folder in ``folder`` whose TOML leaves out every task gain and QP weight
    (GAIN_NAMES but the joint PD hold, WEIGHT_NAMES) of its [gains] table: the path of the copied TOML."""
    src = Robot.load(name).config.path
    dst = Path(shutil.copytree(src.parent, folder / src.parent.name)) / src.name
    keys = [k for k in GAIN_NAMES if not k.startswith("pd_")] + [f"weights.{k}" for k in WEIGHT_NAMES]
    text = re.sub(rf"^({'|'.join(re.escape(k) for k in keys)})\s*=.*\n", "", dst.read_text(), flags=re.M)
    dst.write_text(text)
    return str(dst)


def _scenario(robot: str, name: str, **kw) -> dict:
    t0 = time.perf_counter()
    try:
        m = run_scenario(name, ScenarioOptions(robot=robot, **kw)).metrics.to_dict()
    except Exception as e:  # a run that cannot start is a row too
        return {"error": f"{type(e).__name__}: {e}"[:200]}
    m["bench_wall_s"] = time.perf_counter() - t0
    return m


def _pushes(robot_name: str) -> dict:
    robot = Robot.load(robot_name)
    impulse = PUSH_DELTA_V_MPS * robot.mass_kg
    out = {"impulse_Ns": impulse}
    for d in DIRECTIONS:
        try:
            out[d] = bool(recovers_from_push(robot, d, impulse))
        except Exception as e:
            out[d] = f"{type(e).__name__}: {e}"[:120]
    return out


def _walk_cells(m: dict) -> str:
    if "error" in m:
        return f"error: {m['error']} | | |"
    ge = m.get("goal_error_m")
    return (f"{'FELL' if m['fell'] else 'ok'} | {m['steps_completed']}/{m['steps_planned']} | "
            f"{'-' if ge is None else f'{ge:.3f}'} | {m['zmp_tracking_rms_m']:.4f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", default="talos,atlas,romeo,icub")
    ap.add_argument("--out", default="bench/results/robots")
    ap.add_argument("--skip-push", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench_robots_"))
    for spec in args.robots.split(","):
        r = without_gains(spec[: -len(":derived")], tmp / str(len(rows))) if spec.endswith(":derived") else spec
        row = {"stand": _scenario(r, "stand"), "walk": _scenario(r, "walk", steps=10), "turn": _scenario(r, "turn")}
        if not args.skip_push:
            row["push"] = _pushes(r)
        rows[spec] = row
        print(spec, json.dumps({k: (v if k == "push" else {x: v.get(x) for x in ("fell", "steps_completed", "steps_planned",
                                                                                 "goal_error_m", "zmp_tracking_rms_m", "error")})
                             for k, v in row.items()}), flush=True)
    lines = ["| robot | stand | walk 10 | steps | goal err m | ZMP RMS m | turn | steps | goal err m | ZMP RMS m | "
             "push 0.15 m/s (N s): front back left right |", "|" + "---|" * 11]
    for r, row in rows.items():
        st = row["stand"]
        stand = "error" if "error" in st else ("FELL" if st["fell"] else "ok")
        p = row.get("push")
        push = "-" if p is None else f"{p['impulse_Ns']:.1f}: " + " ".join(
            ("ok" if p[d] is True else ("FELL" if p[d] is False else "error")) for d in DIRECTIONS)
        lines.append(f"| {r} | {stand} | {_walk_cells(row['walk'])} | {_walk_cells(row['turn'])} | {push} |")
    (out / "robots.md").write_text("\n".join(lines) + "\n")
    (out / "robots.json").write_text(json.dumps(rows, indent=1, default=str) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
