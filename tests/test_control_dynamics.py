"""RobotDynamics (the controller's model update) against Pinocchio's Python bindings at random states."""

import numpy as np
import pinocchio as pin
import pytest

from locoqp import _control
from locoqp.control import WholeBodyController
from locoqp.robots import Robot


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot(request):
    return Robot.load(request.param)


def states(robot, n=3, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = robot.q_nominal.copy()
        q[robot.actuated_q_indices] += 0.2 * rng.standard_normal(robot.nu)
        q[3:7] = pin.Quaternion(pin.exp3(0.3 * rng.standard_normal(3))).coeffs()
        yield q, rng.standard_normal(robot.nv)


def test_com_terms_equal_pinocchios_center_of_mass(robot):
    dyn = _control.RobotDynamics(WholeBodyController(robot).model)
    d = robot.model.createData()
    for q, v in states(robot):
        dyn.update(q, v)
        pin.centerOfMass(robot.model, d, q, v, np.zeros(robot.nv))
        np.testing.assert_allclose(dyn.com_position, d.com[0], atol=1e-12)
        np.testing.assert_allclose(dyn.com_velocity, d.vcom[0], atol=1e-12)
        np.testing.assert_allclose(dyn.com_bias_acceleration, d.acom[0], atol=1e-11)
        J = pin.jacobianCenterOfMass(robot.model, d, q)
        np.testing.assert_allclose(dyn.com_jacobian, J, atol=1e-12)


def test_mass_matrix_nonlinear_effects_and_foot_frames_equal_pinocchios(robot):
    dyn = _control.RobotDynamics(WholeBodyController(robot).model)
    m, d = robot.model, robot.model.createData()
    for q, v in states(robot, seed=1):
        dyn.update(q, v)
        H = pin.crba(m, d, q)
        H = np.triu(H) + np.triu(H, 1).T
        np.testing.assert_allclose(dyn.mass_matrix, H, atol=1e-10)
        np.testing.assert_allclose(dyn.nonlinear_effects, pin.nonLinearEffects(m, d, q, v), atol=1e-9)
        pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        for b, side in enumerate(("left", "right")):
            fid = m.getFrameId(robot.feet[side].frame)
            np.testing.assert_allclose(dyn.contact_body_jacobian(b),
                                       pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED), atol=1e-12)
            V = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            A = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            np.testing.assert_allclose(dyn.contact_body_twists[:, b], V.vector, atol=1e-12)
            np.testing.assert_allclose(dyn.contact_body_bias_accelerations[:, b], A.vector, atol=1e-10)


def test_centroidal_angular_momentum_and_its_bias_rate_equal_pinocchios(robot):
    dyn = _control.RobotDynamics(WholeBodyController(robot).model)
    m, d = robot.model, robot.model.createData()
    for q, v in states(robot, seed=2):
        dyn.update(q, v)
        h = pin.computeCentroidalMomentum(m, d, q, v)
        np.testing.assert_allclose(dyn.centroidal_angular_momentum, h.angular, atol=1e-11)
        dh = pin.computeCentroidalMomentumTimeVariation(m, d, q, v, np.zeros(m.nv))
        np.testing.assert_allclose(dyn.centroidal_angular_bias, dh.angular, atol=1e-9)
        np.testing.assert_allclose(dyn.centroidal_momentum_matrix, pin.computeCentroidalMap(m, d, q), atol=1e-11)
