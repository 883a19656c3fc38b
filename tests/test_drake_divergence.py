"""A simulated robot that diverges is a fall, in Drake as in MuJoCo: the loop ends with ``fell`` and a reason,
never with an exception; a run that does not fall is not flagged. Drake's free-body quaternions stay unit.
On a height field (compliant hydroelastic foot spheres) Drake's standing robot sinks about what it sinks on
flat ground (point contacts), not the 0.5 mm of the fixed modulus that let Atlas' stance foot rock every tick."""

from __future__ import annotations

import numpy as np
import pytest

from locoqp.reports.metrics import compute_metrics
from locoqp.robots import Robot
from locoqp.scenarios import standing
from locoqp.scenarios.runner import run_loop
from locoqp.simulation import Push, make_plant
from locoqp.simulation.drake_plant import QUATERNION_NORM_TOLERANCE
from locoqp.simulation.terrain import Terrain

pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")

HUGE_N = 1e300  # a push no simulator integrates: SAP's step fails (Drake), the state turns non-finite (MuJoCo)


@pytest.fixture(scope="module")
def atlas():
    return Robot.load("atlas")


def _stand(robot, sim, force_N):
    pushes = [Push(force_N=(force_N, 0.0, 0.0), body=robot.links.get("torso", robot.root_link), start_s=0.01,
                   duration_s=0.01)] if force_N else []
    plant = make_plant(robot, sim, disturbances=pushes)
    plant.reset(robot.q_nominal)
    out = run_loop(plant, robot, standing.standing_controller(robot), 0.03, scenario="stand")
    return out, compute_metrics(out.log, seed=0, fell=out.fell, wall_time_s=out.wall_time_s, simulator=sim,
                                fall_reason=out.fall_reason, ended_by="fell" if out.fell else "completed").to_dict()


@pytest.mark.parametrize("sim, reason", [("drake", "Drake's step failed at t = 0.0100 s"),
                                         ("mujoco", "simulation diverged at t = 0.0110 s (non-finite state)")])
def test_divergence_ends_the_run_as_a_fall_with_its_reason(atlas, sim, reason):
    out, metrics = _stand(atlas, sim, HUGE_N)
    assert out.fell and 0.01 <= out.fall_time_s <= 0.012
    assert out.fall_reason.startswith(reason), out.fall_reason
    assert metrics["fell"] and metrics["ended_by"] == "fell" and metrics["fall_reason"] == out.fall_reason
    assert len(out.log) == 10  # the ticks before the push all logged; the diverged step's row is not


@pytest.mark.parametrize("sim", ["drake", "mujoco"])
def test_a_run_that_stands_is_not_flagged(atlas, sim):
    """The negative control: the same 30 ms stand without the push."""
    out, metrics = _stand(atlas, sim, 0.0)
    assert not out.fell and out.fall_reason is None and len(out.log) == 30
    assert not metrics["fell"] and metrics["fall_reason"] is None


def test_drake_quaternion_stays_unit_while_spinning(atlas):
    """A base spinning at 20 rad/s in free flight for 0.2 s: Drake's first-order quaternion update alone would
    grow the norm by about 200 (dt w / 2)^2 / 2 = 0.01; the plant rescales it whenever it is off by more than
    QUATERNION_NORM_TOLERANCE (here every step), as MuJoCo's step does."""
    plant = make_plant(atlas, "drake")
    q = atlas.q_nominal.copy()
    q[2] += 5.0
    v = np.zeros(atlas.nv)
    v[3:6] = [12.0, -9.0, 13.0]  # rad/s, body frame: |w| = 20
    plant.reset(q, v)
    fq = plant.map.fq
    for _ in range(200):
        plant.step(np.zeros(atlas.nu))
        n = np.linalg.norm(plant.plant.GetPositions(plant.plant_context)[fq:fq + 4])
        assert abs(n - 1.0) <= 2 * QUATERNION_NORM_TOLERANCE
    q1, _ = plant.true_state()
    assert abs(np.linalg.norm(q1[3:7]) - 1.0) <= 2 * QUATERNION_NORM_TOLERANCE


def _standing_sink_m(robot, terrain) -> np.ndarray:
    """Each foot corner's depth below the terrain (m) after 0.3 s of standing in Drake on ``terrain``."""
    plant = make_plant(robot, "drake", terrain=terrain)
    plant.reset(robot.q_nominal)
    out = run_loop(plant, robot, standing.standing_controller(robot), 0.3, scenario="stand")
    assert not out.fell
    q, _ = plant.true_state()
    P = np.concatenate(list(robot.contact_points_world(q).values()))
    return terrain.height(P[:, 0], P[:, 1]) - P[:, 2]


def test_drake_feet_on_a_height_field_sink_about_as_on_flat_ground(atlas):
    """The robot starts on the height field's flat patch, so both stands are on the plane z = 0: the rough one
    through the compliant hydroelastic spheres (modulus from the weight: 0.044 mm measured), the flat one
    through the point contacts (delta = 0.03 mm by construction). With the fixed 3e8 Pa modulus used before,
    0.58 mm; with the exact sphere's W / (n pi delta^2), 0.094 mm."""
    delta = make_plant(atlas, "drake").contact_options.static_penetration_m
    flat = _standing_sink_m(atlas, Terrain.flat())
    rough = _standing_sink_m(atlas, Terrain.rough(seed=0))
    assert np.all(flat > 0) and np.all(rough > 0)  # every corner carries
    assert np.mean(flat) == pytest.approx(delta, rel=0.05)
    assert delta < np.mean(rough) < 2 * delta, np.mean(rough)
