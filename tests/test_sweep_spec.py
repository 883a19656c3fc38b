"""The sweep spec: trials expanded from grids and seeded draws, and one-line errors (exit 2) for bad specs."""

from __future__ import annotations

import pytest

from locoqp.cli import main
from locoqp.sweeps.spec import SweepSpecError, parse_spec

BASE = {"sweep": {"scenario": "stand", "robot": "atlas"}}


def spec_with(**sections):
    raw = {"sweep": dict(BASE["sweep"])}
    for name, table in sections.items():
        raw.setdefault(name, {}).update(table)
    return raw


def test_grids_multiply_and_random_draws_repeat_per_grid_point():
    raw = spec_with(sweep={"robot": ["talos", "atlas"], "samples": 3, "seed": 7},
                    push={"direction_deg": {"linspace": [0, 270, 4]}, "impulse_Ns": {"uniform": [10, 20]}})
    trials = parse_spec(raw).trials()
    assert len(trials) == 2 * 4 * 3
    assert sorted({t.params["push"]["direction_deg"] for t in trials}) == [0.0, 90.0, 180.0, 270.0]
    impulses = {t.params["push"]["impulse_Ns"] for t in trials}
    assert len(impulses) == 3 and all(10 <= x <= 20 for x in impulses)  # the same 3 draws at every grid point
    # robots innermost: a sweep cut short has both robots alike
    assert [t.robot for t in trials[:4]] == ["talos", "atlas", "talos", "atlas"]


def test_trial_ids_are_stable_and_change_with_the_parameters():
    raw = spec_with(push={"direction_deg": [0, 90], "impulse_Ns": {"uniform": [10, 20]}}, sweep={"samples": 2})
    a, b = parse_spec(raw).trials(), parse_spec(raw).trials()
    assert [t.id for t in a] == [t.id for t in b]
    assert len({t.id for t in a}) == 4
    other = parse_spec({**raw, "sweep": {**raw["sweep"], "seed": 1}}).trials()
    assert not {t.id for t in a} & {t.id for t in other}  # another seed draws other impulses


@pytest.mark.parametrize("raw, field", [
    ({"sweep": {"robot": "atlas"}}, "sweep.scenario: missing"),
    (spec_with(sweep={"scenario": "dance"}), "sweep.scenario: unknown scenario 'dance'"),
    (spec_with(sweep={"scenario": "push"}), "sweep.scenario: unknown scenario 'push'"),
    (spec_with(sweep={"worker": 2}), "sweep.worker: unknown key"),
    (spec_with(push={"impulse_Ns": 5, "strength": 1}), "push.strength: unknown key"),
    (spec_with(wind={"speed": 1}), "[wind]: unknown section"),
    (spec_with(push={"impulse_Ns": -5}), "push.impulse_Ns: expected a value in [0, 500]"),
    (spec_with(push={"impulse_Ns": [5, 600]}), "push.impulse_Ns.grid[1]: expected a value in [0, 500]"),
    (spec_with(estimation={"dropout": {"uniform": [0, 1.5]}}), "estimation.dropout.uniform: expected a value in [0, 1)"),
    (spec_with(terrain={"kind": "rough", "seed": {"range": [5, 5]}}), "terrain.seed.range: expected low < high"),
    (spec_with(terrain={"kind": "lava"}), "terrain.kind: expected one of 'flat', 'rough'"),
    (spec_with(terrain={"amplitude_m": 0.02}), "terrain.kind: missing"),
    (spec_with(push={"impulse_Ns": 5, "phase": 0.5}), "push.phase: a gait phase applies to walking scenarios only"),
    (spec_with(push={"direction_deg": 10}), "push.impulse_Ns: missing"),
    (spec_with(sweep={"steps": 4}), "sweep.steps: applies to straight walks only"),
    (spec_with(model_error={"link_mass_scale": "big"}), "model_error.link_mass_scale: expected a number"),
    (spec_with(sweep={"simulator": "bullet"}), "sweep.simulator: expected one of 'mujoco', 'drake', got 'bullet'"),
    # robots are checked before any worker starts (they were found only when Ray ran the first trial)
    (spec_with(sweep={"robot": "robby"}), "sweep.robot: unknown robot 'robby'"),
    (spec_with(sweep={"robot": ["atlas", "/no/such/robot.toml"]}), "sweep.robot: robot config '/no/such/robot.toml' does not exist"),
    (spec_with(sweep={"simulator": "drake"}, friction={"coefficient": 0.5}), "[friction]: applies to sweep.simulator = 'mujoco' only"),
    (spec_with(sweep={"simulator": "drake"}, model_error={"link_mass_scale": [0.9, 1.1]}),
     "[model_error]: applies to sweep.simulator = 'mujoco' only"),
])
def test_bad_spec_names_the_field(raw, field):
    with pytest.raises(SweepSpecError) as e:
        parse_spec(raw)
    assert str(e.value).startswith(field), str(e.value)
    assert "\n" not in str(e.value)


def test_drake_sweep_without_drake_installed_names_the_extra(monkeypatch):
    import locoqp.sweeps.spec as spec_module

    monkeypatch.setattr(spec_module, "drake_available", lambda: False)  # as on a machine without the drake wheel
    with pytest.raises(SweepSpecError, match=r"^sweep.simulator: 'drake' needs Drake, which is not installed: pip "):
        parse_spec(spec_with(sweep={"simulator": "drake"}))
    assert parse_spec(BASE).run_options()["simulator"] == "mujoco"  # the default needs nothing more


def test_bad_spec_file_exits_2_with_one_line(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text('[sweep]\nscenario = "stand"\n[push]\nimpulse_Ns = 5\ndirection = 90\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["locoqp: error: push.direction: unknown key; expected one of: direction_deg, impulse_Ns, duration_s, "
                   "time_s, phase, step, body, stepping"]
    assert not (tmp_path / "out").exists()  # nothing written for a spec that cannot run


def test_missing_spec_file_and_missing_out_exit_2(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "none.toml")]) == 2
    assert "--out DIR is required" in capsys.readouterr().err


@pytest.mark.parametrize("flags, needle", [
    (["--address", "bad host"], "--address: expected auto, HOST:PORT or ray://HOST:PORT, got 'bad host'"),
    (["--address", "127.0.0.1:1"], "--address 127.0.0.1:1: cannot reach the Ray head"),
    (["--workers", "0"], "--workers: expected an integer >= 1, got 0"),
    (["--limit", "-1"], "--limit: expected an integer >= 0, got -1"),
])
def test_bad_engine_flags_exit_2_before_ray_starts(tmp_path, capsys, flags, needle):
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nscenario = "stand"\nrobot = "atlas"\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


def test_report_bins_draws_into_round_intervals_and_directions_into_sectors():
    from locoqp.sweeps.report import Binner

    b = Binner("push.impulse_Ns", [0.02 + 59.78 * k / 99 for k in range(100)])
    assert b.edges == [0, 10, 20, 30, 40, 50, 60]
    assert [b.bin(v) for v in (0.02, 9.99, 10.0, 59.8)] == [0, 0, 1, 5]  # the last bin holds its top edge
    d = Binner("push.direction_deg", [float(k) for k in range(0, 360, 7)])
    assert [d.bin(v) for v in (0.0, 11.0, 12.0, 340.0, 350.0)] == [0, 0, 1, 15, 0]  # 16 sectors centred on 0, 22.5...
    assert Binner("push.impulse_Ns", [5.0, 10.0]).bins() == [5.0, 10.0]  # few values: one bin each
