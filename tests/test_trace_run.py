"""bench/trace_run.py's per-tick trace is the run it traces: on a short flat walk, its corner forces sum to the
run's per-foot force and its touch-downs are the run's (the same trial run untraced, and the first tick of the
trace's own forces above the contact threshold after mid swing). With ``--sim drake`` it traces the trial in
Drake's plant: the untraced Drake trial's log, to the bit, and not MuJoCo's."""

from __future__ import annotations

import importlib.util
import pathlib

import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.sweeps.adapter import trial_scenario

ROOT = pathlib.Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("trace_run", ROOT / "bench" / "trace_run.py")
trace_run = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(trace_run)

OPTIONS = {"steps": 2, "duration_s": 4.0, "speed_mps": None}


@pytest.fixture(scope="module")
def traced():
    robot = Robot.load("talos")
    result, tr, steps = trace_run.trace(robot, "walk", {}, OPTIONS)
    untraced = trial_scenario(robot, "walk", {}, OPTIONS)
    untraced.run()
    return robot, result, tr, steps, untraced


def test_corner_forces_sum_to_the_runs_foot_force(traced):
    _, result, tr, _, _ = traced
    f_z = tr["f_W_feet"][:, :, 2]  # the run's log: on flat ground the contact normals are +z
    assert len(tr["t_s"]) == result.log.n_rows > 0
    assert f_z.max() > 100.0  # the feet carry the robot
    np.testing.assert_allclose(tr["fn_points_N"].sum(axis=2), f_z, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(tr["fn_feet_N"], f_z, rtol=1e-9, atol=1e-6)


def test_touchdowns_are_the_runs(traced):
    _, result, tr, steps, untraced = traced
    assert result.metrics.steps_completed == 2 and not result.metrics.fell
    measured = [t for *_, t in steps]
    assert measured == [r.t_touchdown_s for r in untraced.controller.records]
    threshold = untraced.controller.contact_threshold_N
    for (_, i, side, t_plan, t_meas), step in zip(steps, untraced.controller.plan.footsteps.steps):
        j = trace_run.SIDES.index(side)
        after = (tr["t_s"] >= step.t_liftoff_s + 0.5 * step.swing_duration_s) & (tr["fn_feet_N"][:, j] > threshold)
        assert t_meas == pytest.approx(tr["t_s"][np.argmax(after)], abs=1e-12)
        assert abs(t_meas - t_plan) < 0.05  # flat ground: on time to a few ticks


def test_summary_names_each_step_and_the_torque_limits(traced):
    robot, result, tr, steps, _ = traced
    text = "\n".join(trace_run.summary_lines(robot, result, tr, steps))
    assert "ended by completed" in text
    assert text.count("touch-down ") == 2
    assert "at the torque limit: none" in text


def test_sim_drake_traces_the_drake_trial():
    pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")
    robot = Robot.load("talos")
    options = {"steps": None, "duration_s": 0.3, "speed_mps": None}
    params = {"push": {"direction_deg": 180.0, "impulse_Ns": 20.0, "time_s": 0.1, "stepping": 0}}
    result, tr, _ = trace_run.trace(robot, "stand", params, dict(options, simulator="drake"))
    untraced = trial_scenario(robot, "stand", params, dict(options, simulator="drake"))
    log = untraced.run().log.arrays()
    assert type(untraced.plant).__name__ == "DrakePlant"
    assert len(tr["t_s"]) == len(log["t_s"]) == 300
    np.testing.assert_array_equal(tr["f_W_feet"], log["f_W_feet"])
    np.testing.assert_array_equal(tr["tau"], log["tau"])
    np.testing.assert_allclose(tr["fn_points_N"].sum(axis=2), tr["fn_feet_N"], rtol=1e-9, atol=1e-6)
    _, mujoco, _ = trace_run.trace(robot, "stand", params, options)  # the negative control: the default simulator
    assert np.abs(mujoco["fn_feet_N"] - tr["fn_feet_N"]).max() > 1.0  # N: two contact models, not one run


def test_sim_option_rejects_an_unknown_simulator(capsys):
    with pytest.raises(SystemExit) as e:
        trace_run.main(["stand", "--sim", "bullet"])
    assert e.value.code == 2
    assert "--sim: invalid choice: 'bullet'" in capsys.readouterr().err
