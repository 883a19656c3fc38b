"""The hose in Drake: its own model instance pinned by a ball constraint, so the robot's state, COM and mass
matrix stay Pinocchio's; laid out onto the ground; the pin holds while the robot stands."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot
from locoqp.simulation import make_plant
from plant_checks import assert_com_and_mass_matrix_match_pinocchio, assert_state_round_trips
from test_plant_hose import make_hose, stand_pd

pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")
G = 9.81


@pytest.fixture(scope="module")
def robot():
    return Robot.load("talos")


@pytest.fixture(scope="module")
def plant(robot):
    return make_plant(robot, "drake", hoses=[make_hose(robot)])


def test_hose_adds_degrees_of_freedom_but_not_to_the_robot(robot, plant):
    n = plant.hoses[0].n_links
    assert plant.plant.num_velocities() == robot.nv + 6 + 3 * (n - 1)
    assert plant.hose_mass_kg == pytest.approx(6.0, rel=1e-12)
    assert plant.total_mass_kg == pytest.approx(robot.mass_kg, rel=1e-9)
    assert_state_round_trips(robot, plant, np.random.default_rng(1), 3)
    assert_com_and_mass_matrix_match_pinocchio(robot, plant, np.random.default_rng(2), 2)


def test_hose_is_laid_out_from_its_anchor_onto_the_ground_and_the_pin_holds(robot, plant):
    hose = plant.hoses[0]
    plant.reset(preload=True)
    P = plant.hose_points_W()
    q, _ = plant.true_state()
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)

    def anchor_W():
        qq, _ = plant.true_state()
        pin.framesForwardKinematics(robot.model, d, qq)
        return d.oMf[robot.model.getFrameId(robot.root_link)].act(np.array(hose.attach_offset_m))

    np.testing.assert_allclose(P[0], anchor_W(), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.diff(P, axis=0), axis=1), hose.link_length_m, rtol=1e-9)
    assert np.all(P[-4:, 2] == pytest.approx(hose.radius_m, abs=1e-9))
    stand_pd(plant, robot, 0.4)
    P = plant.hose_points_W()
    assert np.linalg.norm(P[0] - anchor_W()) < 5e-3  # SAP's ball constraint: compliant, mm-level
    assert np.all(P[-4:, 2] < hose.radius_m + 0.01)  # the far part still rests on the ground
    fc = plant.foot_contacts()
    feet = fc["left"].normal_force_N + fc["right"].normal_force_N
    assert robot.mass_kg * G < feet < (robot.mass_kg + 6.0) * G  # the robot carries the hanging part only
