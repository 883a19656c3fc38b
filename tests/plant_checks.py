"""Checks shared by the plant tests: the MuJoCo plant against Pinocchio on random states."""

import numpy as np
import pinocchio as pin


def random_state(robot, rng, height=2.0):
    """A random (q, v) of the robot in Pinocchio's conventions, its base at `height` (m) in the air."""
    m = robot.model
    q = pin.randomConfiguration(m, np.maximum(m.lowerPositionLimit, -3.0), np.minimum(m.upperPositionLimit, 3.0))
    q[:3] = [rng.uniform(-1, 1), rng.uniform(-1, 1), height]
    quat = rng.standard_normal(4)
    q[3:7] = quat / np.linalg.norm(quat)
    return q, rng.standard_normal(robot.nv)


def assert_state_round_trips(robot, plant, rng, n):
    """reset(q, v) then true_state() gives (q, v) back, for n random states."""
    for _ in range(n):
        q, v = random_state(robot, rng)
        plant.reset(q, v)
        q2, v2 = plant.true_state()
        np.testing.assert_allclose(q2, q, atol=1e-12)
        np.testing.assert_allclose(v2, v, atol=1e-12)


def assert_com_and_mass_matrix_match_pinocchio(robot, plant, rng, n):
    """The plant's COM and (robot) mass matrix equal Pinocchio's at n random configurations."""
    d = robot.model.createData()
    for _ in range(n):
        q, v = random_state(robot, rng)
        plant.reset(q, v)
        np.testing.assert_allclose(plant.com_W(), pin.centerOfMass(robot.model, d, q), atol=1e-9)
        M_pin = pin.crba(robot.model, d, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        np.testing.assert_allclose(plant.mass_matrix(), M_pin, atol=1e-8 * np.abs(M_pin).max())
