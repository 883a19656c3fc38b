"""The ``locoqp`` command line.

    locoqp run SCENARIO [--robot NAME|CONFIG.toml] [--duration S] [--steps N] [--speed M/S]
                        [--goal X,Y,YAW] [--impulse NS] [--push DIR:IMPULSE@TIME ...] [--seed N] [--video FILE.mp4] [--plots DIR] [--json FILE]
                        [--viewer] [--record-qps FILE.npz] [--sim mujoco|drake]
    locoqp bench solvers [--qps FILE.npz | --robot NAME] [--out DIR] [--solvers a,b] [--repeats N]
    locoqp robot check CONFIG.toml [--out DIR] [--no-smoke]
    locoqp sweep SPEC.toml --out DIR [--workers N] [--address auto|ray://HOST:PORT] [--resume] [--limit N]
    locoqp sweep report DIR
    locoqp list

Errors in the invocation (unknown scenario, robot or option, a goal that cannot be reached, a value out of
range, an output that cannot be written, --viewer without a display) print one line to stderr that names
the flag, and exit with code 2, without a traceback. Values and outputs are checked (``locoqp.cli_args``)
before any model is built. Ctrl-C stops the run and still writes what
was asked for (JSON, plots, recorded QPs) from the ticks simulated so far; the exit code is then 130.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tqdm import tqdm

from locoqp import scenarios
from locoqp.robots.check import check as check_robot
from locoqp.sweeps import cli as sweep_cli
from locoqp.cli_args import (
    MAX_IMPULSE_NS,
    UsageError,
    check_display,
    check_npz_file,
    check_output_file,
    check_output_folder,
    goal_pose,
    impulse_Ns,
    nonnegative_int,
    positive_float,
    positive_int,
)
from locoqp.errors import LocoqpInputError
from locoqp.planning.footsteps import StepLimits
from locoqp.reports.plots import write_plots
from locoqp.robots.robot import builtin_robots
from locoqp.scenarios.recording import record_benchmark_sequence
from locoqp.bench import solvers as benchmark
from locoqp.scenarios.pushes import PushSpecError, parse_push

MAX_STEPS = StepLimits.max_steps  # the footstep planner's own bound on a plan's length
MAX_DURATION_S = 86400.0  # one day of simulated time: the bound of --duration (the tick log grows with it)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        raise UsageError(message)


def _parse_push(text):
    """argparse type of --push: a `PushSpec`, its impulse bounded as --impulse's (larger ones only diverge the
    simulation)."""
    try:
        push = parse_push(text)
    except PushSpecError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if push.impulse_Ns > MAX_IMPULSE_NS:
        raise argparse.ArgumentTypeError(f"IMPULSE must be at most {MAX_IMPULSE_NS:g} N s, got {push.impulse_Ns:g} in {text!r}")
    return push


# ScenarioOptions field -> the flag that sets it (for the "does not apply" errors)
_OPTION_FLAGS = {"steps": "--steps", "speed_mps": "--speed", "goal": "--goal", "impulse_Ns": "--impulse",
                 "pushes": "--push"}


def _check_flags(spec, options, args) -> None:
    """UsageError for a flag the scenario does not take, or a value it cannot use."""
    bad = spec.inapplicable_options(options)
    if bad:
        name, why = bad[0]
        raise UsageError(f"{_OPTION_FLAGS[name]} {why}")
    if args.steps is not None and args.steps < 1:
        raise UsageError(f"--steps must be >= 1, got {args.steps}")
    if args.seed is not None and not spec.uses_seed:
        seeded = ", ".join(name for name, s in scenarios.SCENARIOS.items() if s.uses_seed)
        raise UsageError(f"--seed does not apply to scenario {spec.name!r} (nothing in it is drawn at random; "
                         f"it applies to: {seeded})")


def _build_parser(scenario_names) -> argparse.ArgumentParser:
    parser = _Parser(prog="locoqp", description="Humanoid balance and walking by a whole-body QP (Kuindersma et al. 2014).")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub.required = True

    run = sub.add_parser("run", help="run a scenario in MuJoCo or Drake (--sim)")
    run.add_argument("scenario", help="one of: " + ", ".join(scenario_names))
    run.add_argument("--robot", default="talos", help="built-in robot name (talos, atlas) or a robot TOML file")
    run.add_argument("--duration", type=positive_float(high=MAX_DURATION_S),
                     help="simulated time (s, at most one day)")
    run.add_argument("--steps", type=positive_int(high=MAX_STEPS),
                     help=f"number of footsteps (walking scenarios, at most {MAX_STEPS})")
    run.add_argument("--speed", type=positive_float(), help="forward speed (m/s) for walking scenarios")
    run.add_argument("--goal", type=goal_pose(), help="goal pose X,Y,YAW (m, m, rad) for walking scenarios")
    run.add_argument("--impulse", type=impulse_Ns(),
                     help=f"push scenario: push with this impulse (N s, at most {MAX_IMPULSE_NS:g}) from each side instead of "
                          "searching the largest")
    run.add_argument("--push", type=_parse_push, action="append", default=[], metavar="DIR:IMPULSE@TIME",
                     help="stand and walking scenarios: push the torso for 0.1 s with IMPULSE N s at TIME s; DIR is "
                          "the side it comes from (front, back, left, right) or the direction it points in, in degrees "
                          "(0 = towards +x, 90 = towards +y); repeatable")
    run.add_argument("--seed", type=nonnegative_int(), help="random seed >= 0 of the rough terrain or the estimation "
                                                             "noise (rough, noisy; default 0)")
    run.add_argument("--video", help="write an MP4 rendered offscreen, camera following the robot")
    run.add_argument("--plots", help="write PNG figures into this folder")
    run.add_argument("--json", help="write the run's metrics (schema locoqp.run/1) to this file")
    run.add_argument("--sim", choices=("mujoco", "drake"), default="mujoco",
                     help="simulator: mujoco (default) or drake (needs the drake extra: pip install \".[drake]\")")
    run.add_argument("--viewer", action="store_true", help="show the live MuJoCo viewer (needs a display)")
    run.add_argument("--record-qps", help="record every tick's QP into this .npz file")
    run.add_argument("--quiet", action="store_true", help="no progress bar")

    bench = sub.add_parser("bench", help="benchmarks")
    bench_sub = bench.add_subparsers(dest="bench", parser_class=_Parser)
    bench_sub.required = True
    solvers = bench_sub.add_parser("solvers", help="locoqp's QP solver against peer solvers on controller QP sequences")
    solvers.add_argument("--qps", help="recorded QP sequence (.npz from locoqp run --record-qps); default: record "
                                       "the QPs of standing with pushes, walking and stairs runs first")
    solvers.add_argument("--robot", default="talos", help="robot whose controller QPs are recorded (without --qps)")
    solvers.add_argument("--out", default="bench/results", help="output folder for the markdown table and the PNG")
    solvers.add_argument("--solvers", help="comma-separated subset of solvers")
    solvers.add_argument("--repeats", type=positive_int(), default=3, help="timing repetitions per QP")

    robot = sub.add_parser("robot", help="robot configs")
    robot_sub = robot.add_subparsers(dest="robot_command", parser_class=_Parser)
    robot_sub.required = True
    check = robot_sub.add_parser("check", help="validate a robot config, print its card, draw it, stand and walk 4 steps")
    check.add_argument("config", help="a robot TOML file or a built-in robot name")
    check.add_argument("--out", help="folder for the picture (default results/robot_check/NAME)")
    check.add_argument("--no-smoke", action="store_true", help="skip the stand and walk smoke tests")

    sweep_cli.add_arguments(sub.add_parser("sweep", help="robustness sweeps on Ray (see locoqp.sweeps)"))
    sub.add_parser("list", help="list scenarios and robots")
    return parser


class ProgressBar:
    """A progress bar on stderr (tqdm) fed with the fraction done, 0..1. It appears at the first update, so a
    run rejected before it starts prints its one error line only."""

    def __init__(self, label: str, enabled: bool = True):
        self.label = label
        self.enabled = enabled
        self._bar = None

    def update(self, fraction_done: float) -> None:
        if not self.enabled:
            return
        if self._bar is None:
            self._bar = tqdm(total=1.0, desc=self.label, file=sys.stderr,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]")
        self._bar.update(min(max(fraction_done, 0.0), 1.0) - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _summary_table(metrics: dict) -> str:
    def fmt(v, unit=""):
        if v is None:
            return "-"
        if isinstance(v, bool):
            return "yes" if v else "no"
        if isinstance(v, float):
            return f"{v:.4g}{unit}"
        return f"{v}{unit}"

    st = metrics["solve_time_us"]
    ct = metrics["control_step_time_us"]
    rows = [
        ("robot / scenario", f"{metrics['robot']} / {metrics['scenario']} ({metrics['simulator']})"),
        ("fell", fmt(metrics["fell"]) + (f" ({metrics['fall_reason']})" if metrics.get("fall_reason") else "")),
        ("sim time / wall time", f"{fmt(metrics['sim_time_s'], ' s')} / {fmt(metrics['wall_time_s'], ' s')} "
                                 f"(x{fmt(metrics['real_time_factor'])} real time)"),
        ("distance", fmt(metrics["distance_m"], " m")),
        ("steps completed / planned", f"{metrics['steps_completed']} / {metrics['steps_planned']}"),
        ("goal error", fmt(metrics["goal_error_m"], " m")),
        ("ZMP / COM tracking RMS", f"{fmt(metrics['zmp_tracking_rms_m'], ' m')} / {fmt(metrics['com_tracking_rms_m'], ' m')}"),
        ("QP solve (median/p99/max)", f"{fmt(st['median'])} / {fmt(st['p99'])} / {fmt(st['max'])} us"),
        ("control step (median/p99/max)", f"{fmt(ct['median'])} / {fmt(ct['p99'])} / {fmt(ct['max'])} us"),
        *[(f"{label} (median/p99/max)", f"{fmt(x['median'])} / {fmt(x['p99'])} / {fmt(x['max'])} us")
          for label, x in (("loop tick", metrics["loop_time_us"]), ("controller call", metrics["controller_call_time_us"]),
                           ("simulator step", metrics["sim_step_time_us"]))],
        ("loop / simulator step (medians)", "-" if not metrics["loop_to_sim_step_ratio"] else
         "{loop:.2f}x, without the controller call {loop_without_controller:.2f}x".format(**metrics["loop_to_sim_step_ratio"])),
        ("warm-start ticks", f"{metrics['warm_start_fraction'] * 100:.1f} %"),
        ("fallback solver / safe fallback", f"{metrics['fallback_count']} / {metrics['safe_fallback_count']}"),
        ("torque limit violations", str(metrics["torque_limit_violations"])),
    ]
    if metrics.get("largest_recovered_push_Ns"):
        pushes = ", ".join(f"{k} {v:.0f}" for k, v in metrics["largest_recovered_push_Ns"].items())
        rows.append(("largest recovered push (N s)", pushes))
    if metrics.get("largest_recovered_push_with_steps_Ns"):
        pushes = ", ".join(f"{k} {v:.0f}" for k, v in metrics["largest_recovered_push_with_steps_Ns"].items())
        rows.append(("... with steps (N s)", pushes))
    if metrics.get("recovery_steps") is not None:
        t = metrics.get("fall_predicted_at_s")
        rows.append(("recovery steps / fall predicted", f"{metrics['recovery_steps']} / "
                     + ("no" if t is None else f"at {t:.3f} s")))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)


def check_run_args(args) -> None:
    """The run's flags that argparse's types cannot check alone, checked before anything is built."""
    if args.scenario not in scenarios.SCENARIOS:
        raise UsageError(f"unknown scenario {args.scenario!r}; expected one of: {', '.join(scenarios.SCENARIOS)}")
    for flag, path, suffix in (("--video", args.video, ".mp4"), ("--record-qps", args.record_qps, ".npz"),
                               ("--json", args.json, ".json")):
        if path is not None:  # the folders exist before the run starts (the video encoder writes from the first tick)
            check_output_file(path, flag, suffix)
    if args.plots is not None:
        check_output_folder(args.plots, "--plots")
    if args.viewer:
        check_display("--viewer")


def _cmd_run(args) -> int:
    check_run_args(args)
    options = scenarios.ScenarioOptions(
        robot=args.robot,
        duration_s=args.duration,
        steps=args.steps,
        speed_mps=args.speed,
        goal=args.goal,
        seed=0 if args.seed is None else args.seed,
        impulse_Ns=args.impulse,
        pushes=tuple(args.push),
        video_path=args.video,
        viewer=args.viewer,
        record_qps_path=args.record_qps,
        sim=args.sim,
    )
    _check_flags(scenarios.SCENARIOS[args.scenario], options, args)
    bar = ProgressBar(f"{args.scenario} ({args.robot})", enabled=not args.quiet)
    try:
        result = scenarios.run_scenario(args.scenario, options, progress=bar.update)
    finally:
        bar.close()
    metrics = result.metrics.to_dict()
    if args.json:  # also when the run was cut short (a fall, Ctrl-C, an error in the loop): the ticks that ran
        Path(args.json).write_text(json.dumps(metrics, indent=2) + "\n")
    if args.plots and len(result.log):
        write_plots(result.log, args.plots)
    if result.error is not None:
        raise result.error
    print(_summary_table(metrics))
    if result.interrupted:
        print("interrupted: the results above cover the ticks simulated so far", file=sys.stderr)
        return 130
    return 0


def _cmd_bench(args) -> int:
    if args.bench != "solvers":
        raise UsageError(f"unknown benchmark {args.bench!r}")
    check_output_folder(args.out, "--out")
    qps = args.qps
    if qps is not None:
        check_npz_file(qps, "--qps", "a .npz written by locoqp run --record-qps")
    else:
        # The default data set: QPs recorded from real closed-loop runs of the controller.
        qps = str(Path(args.out) / "recorded_qps.npz")
        bar = ProgressBar(f"recording controller QPs ({args.robot})")
        try:
            seq = record_benchmark_sequence(qps, robot=args.robot, progress=bar.update)
        finally:
            bar.close()
        print(f"recorded {len(seq)} QPs from {', '.join(r['scenario'] for r in seq.meta['runs'])} into {qps}")
        for r in seq.meta["runs"]:
            if r["fell"]:
                print(f"note: the robot fell in the {r['scenario']} run; its QPs end there", file=sys.stderr)
    try:
        return benchmark.run(qps_path=qps, out_dir=args.out, solver_names=args.solvers, repeats=args.repeats)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _cmd_robot(args) -> int:
    if args.out is not None:
        check_output_folder(args.out, "--out")
    return check_robot(args.config, out_dir=args.out, smoke=not args.no_smoke)


def _cmd_sweep(args) -> int:
    return sweep_cli.run(args)


def _cmd_list(args) -> int:
    print("scenarios:")
    for name, spec in scenarios.SCENARIOS.items():
        print(f"  {name:10s} {spec.description}")
    print("robots: " + ", ".join(builtin_robots()) + " (or a path to a robot TOML file)")
    return 0


def main(argv=None) -> int:
    parser = _build_parser(list(scenarios.SCENARIOS))
    try:
        args = parser.parse_args(argv)
        handler = {"run": _cmd_run, "bench": _cmd_bench, "list": _cmd_list, "robot": _cmd_robot,
                   "sweep": _cmd_sweep}[args.command]
        return handler(args)
    except (UsageError, LocoqpInputError) as exc:  # a bad invocation or an input the library rejects: one line
        print(f"locoqp: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("locoqp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
