"""DrakePlant's fast paths against their general forms, to the bit: the step run as the plant's own discrete
update (the default) against Drake's `Simulator` (``simulator_steps=True``), and the flat-ground contact read
(the normal not read) against the read of every pair's normal."""

from __future__ import annotations

import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.scenarios.standing import StandingController
from locoqp.simulation import Push
from locoqp.simulation.contacts import ContactReading

pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")


def _standing_run(plant, robot, ticks: int) -> np.ndarray:
    """Per tick: time, Drake's [q, v], the contact reading's per-point normal forces and foot forces."""
    ctrl, reading, rows = StandingController(robot), ContactReading(), []
    for _ in range(ticks):
        q, v = plant.state()
        plant.read_contacts(reading)
        plant.step(ctrl.step(plant.time, q, v, reading))
        rows.append(np.concatenate([[plant.time], plant.plant.GetPositionsAndVelocities(plant.plant_context),
                                    reading.fn_points_N.ravel(), reading.f_W_feet.ravel()]))
    return np.array(rows)


def test_the_plants_own_update_steps_as_the_simulator_does():
    """Talos standing with its joint friction and a sideways push from 0.05 s to 0.15 s (the feet roll, contacts
    come and go): every tick the same to the bit in both ways of stepping."""
    from locoqp.simulation.drake_plant import DrakePlant

    robot = Robot.load("talos")
    push = Push(body=robot.root_link, force_N=(0.0, 300.0, 0.0), start_s=0.05, duration_s=0.1)
    runs = []
    for simulator_steps in (True, False):
        plant = DrakePlant(robot, disturbances=[push], simulator_steps=simulator_steps)
        assert plant.joint_friction is not None
        plant.reset(robot.q_nominal, preload=True)
        runs.append(_standing_run(plant, robot, 300))
    via_simulator, direct = runs
    assert np.ptp(via_simulator[:, -6:-3].sum(axis=1)) > 1.0  # (the push moved the contact forces)
    assert np.array_equal(direct, via_simulator)


def test_the_flat_ground_contact_read_is_the_general_read():
    """Talos standing, pushed sideways (the feet roll: 2 to 8 point pairs, each foot as either geometry of its
    pair): every tick, every field of the flat-ground read equals the general read of the same results."""
    from locoqp.simulation.drake_plant import DrakePlant

    robot = Robot.load("talos")
    push = Push(body=robot.root_link, force_N=(0.0, 400.0, 0.0), start_s=0.05, duration_s=0.1)
    plant = DrakePlant(robot, disturbances=[push])
    plant.reset(robot.q_nominal, preload=True)
    assert plant._flat_ground
    ctrl, flat, general = StandingController(robot), ContactReading(), ContactReading()
    fields = ("f_W_feet", "fn_feet_N", "p_W_cop_feet", "p_W_cop", "n_contacts", "fn_points_N")
    counts = set()
    for _ in range(300):
        q, v = plant.state()
        plant._flat_ground = True
        plant.read_contacts(flat)
        plant._flat_ground = False
        plant.read_contacts(general)
        for f in fields:
            assert np.array_equal(getattr(flat, f), getattr(general, f), equal_nan=True), f
        counts.add(int(flat.n_contacts.sum()))
        plant.step(ctrl.step(plant.time, q, v, flat))
    assert len(counts) > 2  # (contacts came and went)
