"""Sweeps on embedded Ray: every trial recorded exactly once, through a trial's exception, a worker killed
in the middle of a sweep, and the whole command killed then resumed. Trials are 0.3 s Atlas stands."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import locoqp

from locoqp.sweeps.engine import IN_FLIGHT_PER_WORKER, run_sweep
from locoqp.sweeps.report import write_report
from locoqp.sweeps.spec import load_spec, parse_spec

ray = pytest.importorskip("ray", reason="the sweep engine needs ray (pip install '.[test]')")

ROOT = Path(__file__).resolve().parents[1]


def stand_spec(n_directions: int, **push):
    return {"sweep": {"scenario": "stand", "robot": "atlas", "duration_s": 0.3},
            "push": {"direction_deg": {"linspace": [0, 360 - 360 / n_directions, n_directions]}, "impulse_Ns": 5,
                     "time_s": 0.1, **push}}


def lines(folder) -> list:
    return [json.loads(s) for s in (Path(folder) / "trials.jsonl").read_text().splitlines()]


def assert_each_trial_once(folder, spec) -> list:
    recs = lines(folder)
    ids = [r["id"] for r in recs]
    assert sorted(ids) == sorted(t.id for t in spec.trials()), "every trial recorded exactly once"
    return recs


@pytest.fixture(scope="module")
def embedded_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_four_trial_sweep_records_metrics_errors_and_manifest(embedded_ray, tmp_path):
    # two pushes at the torso, two at a link Atlas does not have: those raise, recorded on their lines
    spec = parse_spec(stand_spec(2, body=["torso", "no_such_link"]))
    out = tmp_path / "sweep"
    summary = run_sweep(spec, out, workers=2, progress=False)
    recs = assert_each_trial_once(out, spec)
    assert len(recs) == 4 and summary.ran == 4
    good = [r for r in recs if r["params"]["push"]["body"] == "torso"]
    bad = [r for r in recs if r["params"]["push"]["body"] == "no_such_link"]
    for r in good:
        assert r["error"] is None and r["success"] is True
        assert r["metrics"]["schema"] == "locoqp.run/1" and r["metrics"]["sim_time_s"] == pytest.approx(0.3, abs=2e-3)
        assert r["metrics"]["torque_limit_violations"] == 0
    for r in bad:
        assert r["metrics"] is None and r["success"] is None
        assert r["error"].startswith("TrialError: push.body: robot 'atlas' has no link 'no_such_link'")
    # one worker process per actor, each loading its robot once: trials on both, two per worker
    assert len({r["worker"]["pid"] for r in recs}) == 2
    assert all(r["worker"]["robot_loads"] == 1 for r in recs)  # the robot built once per worker, then reused
    m = json.loads((out / "sweep.json").read_text())
    assert m["engine"] == "ray" and m["status"] == "complete" and m["spec"] == spec.raw
    assert m["counts"] == {"trials": 4, "recorded": 4, "succeeded": 2, "unsuccessful": 0, "errors": 2, "missing": 0}
    assert m["versions"]["ray"] == ray.__version__
    import pyarrow.parquet as pq

    table = pq.read_table(out / "trials.parquet").to_pylist()
    assert sorted(r["id"] for r in table) == sorted(r["id"] for r in recs)
    assert {r["params.push.body"] for r in table} == {"torso", "no_such_link"}
    report = write_report(out)
    assert "| 0 | 1/1 (100 %), 1 err |" in report.replace("- (1 errors)", "")
    assert (out / "plots" / "push_directions.png").is_file()


def test_worker_killed_mid_sweep_is_replaced_and_each_trial_recorded_once(embedded_ray, tmp_path):
    spec = parse_spec(stand_spec(8))
    out = tmp_path / "sweep"
    killed, originals, later = [], [], set()

    def kill_a_worker(record, workers):
        if not killed:  # after the first trial: SIGKILL the process of another worker, which holds trials
            originals.extend(ray.get(p)["pid"] for p in workers.values())
            victim = next(p for p in originals if p != record["worker"]["pid"])
            os.kill(victim, signal.SIGKILL)
            killed.append(victim)
        else:  # the engine's workers at each later record
            later.update(ray.get(p)["pid"] for p in workers.values())

    summary = run_sweep(spec, out, workers=2, progress=False, on_record=kill_a_worker)
    recs = assert_each_trial_once(out, spec)
    pids = [r["worker"]["pid"] for r in recs[1:] if r["worker"]]
    # A new worker process took the dead one's place: it is among the workers by the time the dead one's trials,
    # run again, are recorded. Which worker runs them depends on the machine's speed (on a busy machine the other
    # one may drain the queue before the new one has started), so the records' pids are not asserted on.
    assert killed and later - set(originals)
    # after the kill the dead worker's pid can only be on trials it had finished before it died (their results
    # already returned, recorded afterwards), at most the trials it held in flight
    assert pids.count(killed[0]) <= IN_FLIGHT_PER_WORKER
    assert all(r["error"] is None for r in recs)
    assert summary.counts["missing"] == 0
    # nothing left to do: --resume runs no trial and adds no line
    again = run_sweep(spec, out, workers=2, resume=True, progress=False)
    assert again.ran == 0 and len(lines(out)) == 8


def test_killed_command_resumes_with_each_trial_once(tmp_path):
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text('[sweep]\nscenario = "stand"\nrobot = "atlas"\nduration_s = 0.3\n'
                         '[push]\ndirection_deg = { linspace = [0, 315, 8] }\nimpulse_Ns = 5\ntime_s = 0.1\n')
    out = tmp_path / "sweep"
    # the command imports the same locoqp as this test (the installed package or a development tree)
    src = Path(locoqp.__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(src), os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, "-m", "locoqp.cli", "sweep", str(spec_path), "--out", str(out), "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    # killed on a condition (two trials on disk), not after a time: however slow the machine, the same point
    path = out / "trials.jsonl"
    while proc.poll() is None and not (path.is_file() and len(path.read_text().splitlines()) >= 2):
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before it could be killed"
    os.killpg(proc.pid, signal.SIGKILL)  # the command and its embedded Ray, at once
    proc.wait()
    first = lines(out)
    assert 2 <= len(first) < 8
    res = subprocess.run(cmd + ["--resume"], env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    spec = load_spec(spec_path)
    recs = assert_each_trial_once(out, spec)
    assert [r["id"] for r in recs[: len(first)]] == [r["id"] for r in first]  # the first run's lines kept as they were
    assert f"this run: {8 - len(first)} trials" in res.stdout
    m = json.loads((out / "sweep.json").read_text())
    assert m["status"] == "complete" and m["counts"]["recorded"] == 8


def test_resume_refuses_another_spec_and_a_fresh_run_refuses_a_used_folder(tmp_path, capsys):
    from locoqp.cli import main
    from locoqp.sweeps.store import ResultStore

    spec = parse_spec(stand_spec(2))
    store = ResultStore(tmp_path, spec, resume=False)
    store.write_manifest(2, "running")
    store.append({**spec.trials()[0].to_dict(), "metrics": None, "success": None, "error": "x"})
    store.close()
    with open(tmp_path / "trials.jsonl", "a") as f:
        f.write('{"id": "cut sho')  # a line cut short by a crash: dropped, that trial runs again
    again = ResultStore(tmp_path, spec, resume=True)
    assert again.done_ids == {spec.trials()[0].id}
    again.append({**spec.trials()[1].to_dict(), "metrics": None, "success": None, "error": "y"})
    again.close()
    assert [r["error"] for r in lines(tmp_path)] == ["x", "y"]  # whole lines only, the new one not glued to the cut one
    other = tmp_path / "other.toml"
    other.write_text('[sweep]\nscenario = "stand"\nrobot = "talos"\n')
    assert main(["sweep", str(other), "--out", str(tmp_path), "--resume"]) == 2
    assert "--resume: " in capsys.readouterr().err
    assert main(["sweep", str(other), "--out", str(tmp_path)]) == 2
    assert "already holds 2 trials; pass --resume" in capsys.readouterr().err


def test_example_specs_parse():
    counts = {p.stem: len(load_spec(p).trials()) for p in sorted((ROOT / "sweeps").glob("*.toml"))}
    assert counts["pushes_walking"] == 2 * 16 * 4
    assert counts["rough_ground"] == 2 * 4 * 50
    assert counts["stand_1000"] == 1000
    assert {"pushes_standing", "model_error", "latency"} <= set(counts)
