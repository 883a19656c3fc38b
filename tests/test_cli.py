"""The `locoqp` command line: bad invocations fail in one line with exit code 2; short headless runs
write the locoqp.run/1 JSON with every field present and finite."""

import json
import math
import re
import signal
import subprocess
import sys

import pytest

from locoqp.reports.metrics import RunMetrics


def run_cli(*args):
    """The command in a subprocess, waited for however long it takes (no wall-clock limit: CI has its own)."""
    return subprocess.run([sys.executable, "-m", "locoqp.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["run", "dance"], "unknown scenario 'dance'"),
        (["run", "stand", "--robot", "no_such_robot"], "no_such_robot"),
        (["run", "stand", "--duration", "-1"], "argument --duration: expected a number in (0, 86400], got '-1'"),
        (["run", "push", "--impulse", "1e300"], "argument --impulse: expected a number in (0, 200]"),
        (["run", "stand", "--bogus"], "unrecognized arguments: --bogus"),
        (["run", "stand", "--steps", "4"], "--steps does not apply"),
        (["run", "stand", "--impulse", "10"], "--impulse applies to the push scenario only"),
        (["run", "push", "--goal", "1,2"], "argument --goal: expected X,Y,YAW"),
        (["run", "stand", "--json", "out.txt"], "--json expects a .json file name"),
        (["run", "stand", "--json", "/proc/locoqp_test.json"], "--json: cannot write"),
        (["run", "stand", "--push", "front:inf@0.5"], "argument --push: IMPULSE must be a finite number"),
        (["run", "stand", "--push", "front:-5@0.5"], "argument --push: IMPULSE must be a finite number of N s > 0"),
        (["run", "stand", "--push", "front:1e400@0.5"], "argument --push: IMPULSE must be a finite number"),
        (["run", "walk", "--push", "up:5@0.5"], "argument --push: DIR must be front, back, left, right or an angle"),
        (["run", "walk", "--push", "nan:5@0.5"], "argument --push: DIR must be a finite angle"),
        (["run", "stand", "--push", "90:5@-1"], "argument --push: TIME must be a finite number of s >= 0"),
        (["run", "stand", "--push", "90:5"], "argument --push: expected DIR:IMPULSE@TIME"),
        (["run", "push", "--push", "90:5@1"], "--push does not apply to scenario 'push'"),
        (["bench", "nothing"], "invalid choice: 'nothing'"),
    ],
)
def test_bad_invocation_exits_2_with_one_line(args, needle):
    proc = run_cli(*args)
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("locoqp: error:")
    assert needle in lines[0]
    assert "Traceback" not in proc.stderr


def _check_schema(metrics: dict):
    assert metrics["schema"] == "locoqp.run/1"
    assert set(metrics) == set(RunMetrics.__dataclass_fields__)
    for key in ("sim_time_s", "wall_time_s", "real_time_factor", "distance_m", "warm_start_fraction"):
        assert math.isfinite(metrics[key]), key
    for key in ("solve_time_us", "control_step_time_us"):
        for stat in ("median", "p99", "max"):
            assert math.isfinite(metrics[key][stat]) and metrics[key][stat] > 0, (key, stat)
    assert metrics["torque_limit_violations"] == 0
    assert sum(metrics["iteration_histogram"].values()) > 0


@pytest.mark.parametrize("robot", ["talos", "atlas"])
def test_stand_writes_json_and_plots(tmp_path, robot):
    out = tmp_path / "run.json"
    plots = tmp_path / "plots"
    proc = run_cli("run", "stand", "--robot", robot, "--duration", "2", "--json", str(out), "--plots", str(plots), "--quiet")
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads(out.read_text())
    _check_schema(metrics)
    assert metrics["robot"] == robot and metrics["scenario"] == "stand"
    assert metrics["fell"] is False
    assert metrics["sim_time_s"] == pytest.approx(2.0, abs=0.01)
    assert metrics["distance_m"] < 0.01
    assert {p.name for p in plots.iterdir()} >= {"zmp.png", "com.png", "contacts.png", "torques.png", "solve_time.png"}
    assert "warm-start ticks" in proc.stdout


def test_push_with_fixed_impulse_recovers(tmp_path):
    out = tmp_path / "push.json"
    proc = run_cli("run", "push", "--impulse", "20", "--duration", "4", "--json", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads(out.read_text())
    _check_schema(metrics)
    assert metrics["fell"] is False
    assert metrics["sim_time_s"] >= 4.0


WALKING_SCENARIOS = ["walk", "turn", "stairs", "rough", "payload", "mud", "hose", "noisy"]


@pytest.mark.parametrize("scenario", WALKING_SCENARIOS)
def test_each_walking_scenario_runs_headless_in_short_form(tmp_path, scenario):
    """The first 2.5 s of each walking preset (Talos): it steps off without falling and the JSON is complete."""
    out = tmp_path / f"{scenario}.json"
    proc = run_cli("run", scenario, "--duration", "2.5", "--json", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads(out.read_text())
    _check_schema(metrics)
    assert metrics["scenario"] == scenario
    assert metrics["fell"] is False
    assert metrics["steps_planned"] > 0
    assert metrics["zmp_tracking_rms_m"] is not None and math.isfinite(metrics["zmp_tracking_rms_m"])


def _wait_for_progress(stream, pattern=re.compile(r"\b([1-9][0-9]*)%\|")):
    """Read the progress bar on ``stream`` until it shows 1 % or more of the run done (the loop is running);
    returns what was read. EOF first (the process ended) returns what was read too."""
    seen = ""
    while True:
        ch = stream.read(1)
        if not ch:
            return seen
        seen += ch
        if pattern.search(seen[-40:]):
            return seen


def test_ctrl_c_keeps_what_was_written(tmp_path):
    """SIGINT during a run ends it early; the JSON and plots of the ticks done are still written, exit 130.
    The signal is sent when the progress bar shows the loop running (a condition, not a time)."""
    out = tmp_path / "stand.json"
    plots = tmp_path / "plots"
    duration_s = 600.0  # long enough that the run cannot end before the signal on any machine
    proc = subprocess.Popen([sys.executable, "-m", "locoqp.cli", "run", "stand", "--duration", str(duration_s),
                             "--json", str(out), "--plots", str(plots)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            # SIGINT handled as Ctrl-C even where this test runs with it ignored (a background
                            # job of a non-interactive shell), which the child would inherit
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = _wait_for_progress(proc.stderr)
    assert proc.poll() is None, seen  # still running: the signal lands inside the loop
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate()
    assert proc.returncode == 130, seen + stderr
    assert "interrupted" in stderr
    metrics = json.loads(out.read_text())
    _check_schema(metrics)
    assert metrics["ended_by"] == "interrupted"
    assert 0.0 < metrics["sim_time_s"] < duration_s
    assert (plots / "zmp.png").exists()


def test_a_fall_still_writes_the_json_of_the_ticks_done(tmp_path):
    """A push far beyond what standing recovers (the largest --push takes, 200 N s): the robot falls, the run stops
    there, the JSON says so."""
    out = tmp_path / "fall.json"
    proc = run_cli("run", "stand", "--push", "front:200@0.3", "--duration", "4", "--json", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads(out.read_text())
    _check_schema(metrics)
    assert metrics["fell"] is True and metrics["ended_by"] == "fell"
    # the run stops at the fall (about 0.3 s after the push), not at the end of --duration
    assert 0.3 < metrics["sim_time_s"] < 1.5


def test_loop_figures_are_reported(tmp_path):
    """`locoqp run` reports the loop's per-tick figures (the ones bench/bench_sim.py reports)."""
    out = tmp_path / "stand.json"
    proc = run_cli("run", "stand", "--duration", "0.3", "--json", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    m = json.loads(out.read_text())
    for key in ("loop_time_us", "controller_call_time_us", "sim_step_time_us"):
        assert 0 < m[key]["median"] <= m[key]["p99"] <= m[key]["max"], key
    # a tick holds its controller call and its simulator step
    assert m["loop_time_us"]["median"] > m["controller_call_time_us"]["median"]
    assert m["loop_time_us"]["median"] > m["sim_step_time_us"]["median"]
    assert m["loop_to_sim_step_ratio"]["loop"] > m["loop_to_sim_step_ratio"]["loop_without_controller"] > 1.0
    assert "loop / simulator step" in proc.stdout


def test_output_folders_are_created(tmp_path):
    """--json, --plots and --record-qps into folders that do not exist yet (as the README's main job does)."""
    base = tmp_path / "not" / "yet"
    proc = run_cli("run", "stand", "--duration", "0.2", "--json", str(base / "a" / "run.json"), "--plots",
                   str(base / "plots"), "--record-qps", str(base / "b" / "qps.npz"), "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert (base / "a" / "run.json").is_file() and (base / "b" / "qps.npz").is_file()
    assert (base / "plots" / "zmp.png").is_file()
