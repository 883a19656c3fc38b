"""Every bad invocation of ``locoqp`` ends in one line naming the flag, exit code 2, before any model is
built or any tick simulated (the checks run in-process here: ``run_scenario`` and the QP recording are
replaced by a guard that fails the test if a run starts)."""

import json
import random
import re
import string
from pathlib import Path

import numpy as np
import pytest

from locoqp import cli, scenarios


@pytest.fixture
def no_run(monkeypatch):
    """Fail the test if the command gets as far as building a scenario or recording QPs."""

    def started(*args, **kwargs):
        raise AssertionError("the run started: the bad flag was not rejected up front")

    monkeypatch.setattr(cli.scenarios, "run_scenario", started)
    monkeypatch.setattr(cli, "record_benchmark_sequence", started)
    monkeypatch.setattr(cli.benchmark, "run", started)
    monkeypatch.setattr(cli, "check_robot", started)


def expect_usage_error(capsys, argv, flag):
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("locoqp: error:"), lines[0]
    assert flag in lines[0], lines[0]
    assert "Traceback" not in captured.err and captured.out == ""


@pytest.fixture
def paths(tmp_path):
    folder = tmp_path / "a_folder.json"  # a folder named like the file the flag expects
    folder.mkdir()
    (tmp_path / "a_folder.mp4").mkdir()
    (tmp_path / "a_folder.npz").mkdir()
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    # Unwritable even for root: a path below a regular file, and a file procfs does not let anyone create.
    return {"dir": tmp_path / "a_folder", "under_file": a_file / "x", "proc": "/proc/locoqp_test", "file": a_file}


OUTPUT_FLAGS = [("--json", ".json"), ("--video", ".mp4"), ("--record-qps", ".npz")]


@pytest.mark.parametrize("flag, suffix", OUTPUT_FLAGS)
@pytest.mark.parametrize("where", ["dir", "under_file", "proc"])
def test_unusable_output_file_is_rejected_before_the_run(capsys, no_run, paths, flag, suffix, where):
    expect_usage_error(capsys, ["run", "stand", "--quiet", flag, f"{paths[where]}{suffix}"], flag)


@pytest.mark.parametrize("where", ["file", "under_file", "proc"])
def test_unusable_plots_folder_is_rejected_before_the_run(capsys, no_run, paths, where):
    expect_usage_error(capsys, ["run", "stand", "--quiet", "--plots", str(paths[where])], "--plots")


def test_unusable_bench_out_and_missing_qps_are_rejected(capsys, no_run, paths, tmp_path):
    expect_usage_error(capsys, ["bench", "solvers", "--out", str(paths["file"])], "--out")
    expect_usage_error(capsys, ["robot", "check", "talos", "--no-smoke", "--out", str(paths["under_file"])], "--out")
    expect_usage_error(capsys, ["bench", "solvers", "--out", str(tmp_path), "--qps", str(tmp_path / "no.npz")], "--qps")


def test_output_check_leaves_no_file_behind(capsys, no_run, tmp_path):
    """The writability probe of --json removes the file it created (the run itself then fails on the guard)."""
    out = tmp_path / "sub" / "run.json"
    with pytest.raises(AssertionError, match="the run started"):
        cli.main(["run", "stand", "--quiet", "--json", str(out)])
    assert out.parent.is_dir() and not out.exists()


BAD_VALUES = [
    (["run", "stand"], "--duration", ["inf", "-inf", "nan", "-1", "0", "1e300", "abc", ""]),
    (["run", "push"], "--impulse", ["inf", "nan", "1e300", "201", "-5", "0", "x"]),
    (["run", "stand"], "--push", ["front:1e300@1", "front:201@1", "front:0@1", "up:1@1", "nan:1@1", "front:1@-1",
                                  "front:1@inf", "front:1", ""]),
    (["run", "rough"], "--seed", ["-1", "1.5", "nan", ""]),
    (["run", "noisy"], "--seed", ["-1"]),
    (["run", "stand"], "--seed", ["3"]),  # nothing in a stand or a flat walk is drawn at random
    (["run", "walk"], "--seed", ["0"]),
    (["run", "walk"], "--steps", ["0", "-3", "201", "2.5", "inf"]),
    (["run", "walk"], "--speed", ["inf", "nan", "-0.1", "0"]),
    (["run", "turn"], "--goal", ["", "1,2", "1,2,3,4", "nan,0,0", "inf,0,0", "a,b,c", ",,"]),
    (["bench", "solvers"], "--repeats", ["0", "-1", "1.5", "inf"]),
]


@pytest.mark.parametrize("prefix, flag, value",
                         [(p, f, v) for p, f, values in BAD_VALUES for v in values])
def test_bad_value_is_rejected_naming_the_flag(capsys, no_run, prefix, flag, value):
    expect_usage_error(capsys, [*prefix, flag, value], flag)


def test_viewer_without_display_is_rejected_before_the_run(capsys, no_run, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    expect_usage_error(capsys, ["run", "stand", "--viewer"], "--viewer")


def _fuzz_strings(rng, n):
    """Random non-numeric strings: letters, punctuation and the odd digit, never a valid number."""
    alphabet = string.ascii_letters + string.punctuation + " "
    out = []
    while len(out) < n:
        s = "".join(rng.choice(alphabet + "0123456789") for _ in range(rng.randint(1, 12)))
        try:
            float(s)
        except ValueError:
            if "," not in s:  # commas would make a --goal with three fields; those are fuzzed below
                out.append(s)
    return out


FUZZ_FLAGS = [(["run", "stand"], "--duration"), (["run", "push"], "--impulse"), (["run", "rough"], "--seed"),
              (["run", "walk"], "--steps"), (["run", "walk"], "--speed"), (["run", "turn"], "--goal"),
              (["bench", "solvers"], "--repeats")]


@pytest.mark.parametrize("prefix, flag", FUZZ_FLAGS)
def test_fuzzed_values_are_rejected_naming_the_flag(capsys, no_run, prefix, flag):
    rng = random.Random(flag)
    bad = _fuzz_strings(rng, 5)
    bad.append(",".join(rng.choice(["1", "x", "nan", "", "1e999"]) for _ in range(3)) if flag == "--goal"
               else str(-rng.randint(1, 10**6)))
    if flag == "--goal" and all(p not in ("x", "nan", "", "1e999") for p in bad[-1].split(",")):
        bad[-1] += ",0"  # four fields
    for value in bad:
        expect_usage_error(capsys, [*prefix, flag, value], flag)


def test_a_robot_config_whose_srdf_is_a_folder_is_rejected_naming_the_key(capsys, tmp_path):
    """A robot TOML whose [nominal] srdf names a folder: one line naming nominal.srdf, exit 2 (it was an
    IsADirectoryError traceback)."""
    romeo = (Path(cli.__file__).parent / "robots" / "data" / "romeo" / "romeo.toml").read_text()
    assert romeo.count("\nsrdf = ") == 1
    config = tmp_path / "romeo.toml"
    config.write_text(re.sub(r"\nsrdf = .*", f"\nsrdf = {json.dumps(str(tmp_path))}", romeo))
    expect_usage_error(capsys, ["robot", "check", str(config), "--no-smoke", "--out", str(tmp_path / "out")],
                       "nominal.srdf")


def test_a_binary_robot_config_or_sweep_spec_is_rejected_as_not_toml(capsys, tmp_path):
    """A file that is not UTF-8 text (TOML is): one line, exit 2 (it was a UnicodeDecodeError traceback)."""
    binary = tmp_path / "binary.toml"
    binary.write_bytes(bytes(range(256)))
    expect_usage_error(capsys, ["robot", "check", str(binary), "--no-smoke", "--out", str(tmp_path / "o")],
                       "not valid TOML")
    expect_usage_error(capsys, ["sweep", str(binary), "--out", str(tmp_path / "out")], "not valid TOML")


@pytest.mark.parametrize("content", ["empty", "text", "npy"])
def test_a_qps_file_that_is_not_an_npz_archive_is_rejected_naming_the_flag(capsys, no_run, tmp_path, content):
    """--qps of an empty file, a text file or a single .npy array: one line naming --qps (an empty one was an
    EOFError traceback)."""
    path = tmp_path / "qps.npz"
    if content == "npy":
        with path.open("wb") as f:
            np.save(f, np.zeros(3))
    else:
        path.write_text("" if content == "empty" else "not an archive\n")
    expect_usage_error(capsys, ["bench", "solvers", "--qps", str(path), "--out", str(tmp_path / "out")], "--qps")


def test_a_push_after_the_run_ends_is_rejected(capsys, monkeypatch, tmp_path):
    """A --push that starts at or after the run's end would never act: one line naming --push, exit 2, before
    any tick (the stand's duration is known up front; the check runs in `Scenario`, so the API refuses it too)."""

    def build_then_stop(name, options, progress=None):
        scenarios.Scenario(scenarios.SCENARIOS[name], options)
        raise AssertionError("the run started: the late push was not rejected")

    monkeypatch.setattr(cli.scenarios, "run_scenario", build_then_stop)
    expect_usage_error(capsys, ["run", "stand", "--duration", "1", "--push", "front:10@1"], "--push")
    expect_usage_error(capsys, ["run", "stand", "--push", "front:10@1e300"], "--push")
    with pytest.raises(AssertionError, match="the run started"):  # negative control: a push inside the run
        cli.main(["run", "stand", "--duration", "1", "--push", "front:10@0.5"])


def test_a_push_after_the_planned_walk_is_rejected_once_the_plan_is_known(tmp_path):
    """A walk's duration comes from its plan: `Scenario.prepare` refuses a push after it."""
    options = scenarios.ScenarioOptions(steps=2, pushes=(scenarios.parse_push("front:10@1000"),))
    with pytest.raises(scenarios.ScenarioError, match=r"--push.*run's end"):
        scenarios.Scenario(scenarios.SCENARIOS["walk"], options).prepare()
