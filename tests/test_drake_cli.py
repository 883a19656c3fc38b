"""`locoqp run --sim drake`: the JSON says which simulator ran; without Drake installed, one line and exit 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest


HANG_GUARD_S = 600  # only against a hung child: the outcome is its exit code and JSON (these runs take seconds)


def run_cli(*args, env=None, timeout=HANG_GUARD_S):
    """The CLI in a child process; ``timeout`` guards against a hang only (subprocess.TimeoutExpired fails the
    test loudly, it never decides a pass)."""
    return subprocess.run([sys.executable, "-m", "locoqp.cli", *args], capture_output=True, text=True, timeout=timeout,
                          env=env)


def _one_error_line(proc, needle):
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("locoqp: error:") and needle in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_sim_drake_without_drake_installed_exits_2_with_one_line(tmp_path):
    """A pydrake that cannot be imported (shadowing the real one on the path) stands for a missing extra."""
    fake = tmp_path / "pydrake"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise ImportError('No module named pydrake (the drake extra is not installed)')\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path)] + [p for p in sys.path if p])
    proc = run_cli("run", "stand", "--duration", "0.1", "--sim", "drake", "--quiet", env=env)
    _one_error_line(proc, 'pip install ".[drake]"')
    # the negative control: the same environment runs MuJoCo fine
    ok = run_cli("run", "stand", "--duration", "0.05", "--quiet", env=env)
    assert ok.returncode == 0, ok.stderr


def test_unknown_simulator_exits_2():
    _one_error_line(run_cli("run", "stand", "--sim", "gazebo"), "invalid choice: 'gazebo'")


def test_json_names_the_simulator(tmp_path):
    pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")
    for sim in ("drake", "mujoco"):
        out = tmp_path / f"{sim}.json"
        proc = run_cli("run", "stand", "--duration", "0.2", "--sim", sim, "--json", str(out), "--quiet")
        assert proc.returncode == 0, proc.stderr
        metrics = json.loads(out.read_text())
        assert metrics["simulator"] == sim and metrics["schema"] == "locoqp.run/1"
        assert not metrics["fell"] and metrics["torque_limit_violations"] == 0
