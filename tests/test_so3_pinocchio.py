"""locoqp's SO(3) maths is Pinocchio's (exp3, log3, rpy, Quaternion). These tests hold the hand-written
formulas locoqp used before (swing.py's Rodrigues exp / log, footsteps.py's Rz Ry Rx, estimation.py's
rotation-vector quaternion and Hamilton product, scene.py's MuJoCo matrix-to-quaternion, state.py's quaternion-to-matrix) as oracles, and
check that the code that now calls Pinocchio gives the same numbers, also at the degenerate angles
(0, tiny, near pi)."""

import math

import mujoco
import numpy as np
import pytest

from locoqp.planning.swing import SwingTrajectory
from locoqp.robots import Robot
from locoqp.simulation import Plant
from locoqp.simulation.estimation import StateEstimator, StateNoise, perturb_quat_xyzw
from locoqp.simulation.scene import quat_wxyz_from_R
from locoqp.simulation.state import quat_xyzw_to_rotation
from locoqp.vocabulary import FootPose, Side, rotation_zyx

# ---- the old formulas (oracles) -------------------------------------------------------------------


def old_skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def old_exp3(w):
    th = float(np.linalg.norm(w))
    K = old_skew(w)
    if th < 1e-9:
        return np.eye(3) + K
    return np.eye(3) + (math.sin(th) / th) * K + ((1.0 - math.cos(th)) / th**2) * (K @ K)


def old_log3(R):
    c = max(-1.0, min(1.0, 0.5 * (np.trace(R) - 1.0)))
    th = math.acos(c)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-9:
        return 0.5 * v
    if th > math.pi - 1e-6:
        A = 0.5 * (R + np.eye(3))
        axis = np.sqrt(np.maximum(np.diag(A), 0.0))
        i = int(np.argmax(axis))
        axis = A[:, i] / max(axis[i], 1e-12)
        axis /= np.linalg.norm(axis)
        return th * axis
    return th / (2.0 * math.sin(th)) * v


def old_rotation_zyx(yaw, pitch=0.0, roll=0.0):
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def old_rotvec_to_quat_xyzw(r):
    a = np.linalg.norm(r)
    if a < 1e-12:
        return np.array([0.5 * r[0], 0.5 * r[1], 0.5 * r[2], 1.0]) / np.sqrt(1 + 0.25 * a * a)
    s = np.sin(0.5 * a) / a
    return np.array([r[0] * s, r[1] * s, r[2] * s, np.cos(0.5 * a)])


def old_quat_mul_xyzw(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz])


def old_swing_rotation(R0, R1, g):
    """The old SwingTrajectory orientation: R0 exp(g log(R0' R1)) by the old exp / log."""
    return R0 @ old_exp3(g * old_log3(R0.T @ R1))


# ---- test inputs ----------------------------------------------------------------------------------

RNG = np.random.default_rng(7)
ANGLES = [0.0, 1e-12, 1e-7, 0.3, 1.0, 2.5, math.pi - 1e-3, math.pi - 1e-7]


def rotvecs():
    out = []
    for th in ANGLES:
        for _ in range(3):
            axis = RNG.normal(size=3)
            out.append(th * axis / np.linalg.norm(axis))
    return out


@pytest.mark.parametrize("w", rotvecs())
def test_exp3_and_log3_equal_the_old_rodrigues_formulas_and_the_true_log(w):
    import pinocchio as pin

    np.testing.assert_allclose(pin.exp3(w), old_exp3(w), rtol=0, atol=1e-14)
    R = old_exp3(w)
    np.testing.assert_allclose(pin.log3(R), w, rtol=0, atol=1e-13)  # the log is unique below pi
    th = np.linalg.norm(w)
    if th < math.pi - 1e-6:  # the old acos loses digits near pi: 1e-9 at pi - 1e-3
        np.testing.assert_allclose(pin.log3(R), old_log3(R), rtol=0, atol=1e-12 if th < 3.0 else 1e-8)
    # Within 1e-6 of pi the old formula took the axis from R's symmetric part, without its sign: it
    # returned -w for some w (an error of 2 pi in the rotation vector); Pinocchio returns w.


@pytest.mark.parametrize("yaw, pitch, roll", [(0, 0, 0), (0.3, -0.2, 0.1), (math.pi, 0.5, -0.4),
                                              (-2.9, 1.5, 3.0), (1.0, math.pi / 2, 0.2)])
def test_rotation_zyx_equals_the_old_product_of_elementary_rotations(yaw, pitch, roll):
    np.testing.assert_allclose(rotation_zyx(yaw, pitch, roll), old_rotation_zyx(yaw, pitch, roll), rtol=0, atol=1e-15)
    np.testing.assert_allclose(FootPose(Side.LEFT, (0, 0, 0), yaw, pitch, roll).rotation,
                               old_rotation_zyx(yaw, pitch, roll), rtol=0, atol=1e-15)


@pytest.mark.parametrize("r", rotvecs())
def test_orientation_noise_equals_the_old_quaternion_product(r):
    q = RNG.normal(size=4)
    q /= np.linalg.norm(q)
    old = old_quat_mul_xyzw(q, old_rotvec_to_quat_xyzw(r))
    old /= np.linalg.norm(old)
    np.testing.assert_allclose(perturb_quat_xyzw(q, r), old, rtol=0, atol=1e-14)


def test_state_estimator_noise_is_unchanged_end_to_end():
    """The seeded measurement: position, orientation (through the new code) and velocities."""
    nq, nv = 7 + 3, 6 + 3
    noise = StateNoise(seed=3, base_orientation_std=0.05, base_orientation_bias=(0.01, -0.02, 0.03),
                       joint_position_std=0.01)
    q = np.r_[0.1, 0.2, 0.9, 0.0, 0.0, math.sin(0.2), math.cos(0.2), 0.1, -0.2, 0.3]
    qm, _ = StateEstimator(nq, nv, noise).measure(q, np.zeros(nv))
    g = np.random.default_rng(3)
    g.standard_normal(3)  # the base position draw
    r = np.asarray(noise.base_orientation_bias) + noise.base_orientation_std * g.standard_normal(3)
    old = old_quat_mul_xyzw(q[3:7], old_rotvec_to_quat_xyzw(r))
    np.testing.assert_allclose(qm[3:7], old / np.linalg.norm(old), rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", range(8))
def test_quaternion_of_a_body_frame_is_the_rotation_mujoco_gives(seed):
    R = old_exp3(np.random.default_rng(seed).normal(size=3))
    q_mj = np.zeros(4)
    mujoco.mju_mat2Quat(q_mj, R.ravel())
    q = quat_wxyz_from_R(R)
    assert abs(abs(q @ q_mj) - 1.0) < 1e-14  # the same rotation (q and -q are)
    R_back = np.zeros(9)
    mujoco.mju_quat2Mat(R_back, q)
    np.testing.assert_allclose(R_back.reshape(3, 3), R, rtol=0, atol=1e-14)


@pytest.mark.parametrize("dyaw, dpitch", [(0.0, 0.0), (1e-10, 0.0), (0.3, 0.0), (-0.35, 0.2), (3.0, 0.0)])
def test_swing_orientation_equals_the_old_geodesic(dyaw, dpitch):
    start = FootPose(Side.LEFT, (0.0, 0.1, 0.0), yaw=0.2, pitch=0.05)
    end = FootPose(Side.LEFT, (0.3, 0.1, 0.0), yaw=0.2 + dyaw, pitch=0.05 + dpitch)
    sw = SwingTrajectory(start, end, 1.0, 1.8)
    for t in np.linspace(0.9, 1.9, 23):
        g = sw._sigma_scalar(sw._tau(t))[0]
        np.testing.assert_allclose(sw.sample(t).rotation, old_swing_rotation(start.rotation, end.rotation, g),
                                   rtol=0, atol=1e-13)


def old_quat_xyzw_to_rotation(q):
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_state_map_rotations_are_pinocchios():
    """`quat_xyzw_to_rotation` (now Pinocchio's quaternion) against the hand-written formula it replaced, and the
    base velocity of `StateMap.v_mj_to_pin` (the per-tick product it keeps in floats) against R_WB' u with R_WB
    from Pinocchio: unit and non-unit quaternions (both normalize), to rounding."""
    plant = Plant(Robot.load("atlas"))
    m = plant.map
    rng = np.random.default_rng(3)
    qpos, qvel = plant.data.qpos.copy(), rng.normal(size=plant.model.nv)
    qa, a = m.mj_free_qadr, m.mj_free_dadr
    for scale in (1.0, 1.0 + 1e-9, 0.5, 3.0):
        for _ in range(50):
            xyzw = rng.normal(size=4)
            xyzw *= scale / np.linalg.norm(xyzw)
            R = quat_xyzw_to_rotation(xyzw)
            assert np.allclose(R, old_quat_xyzw_to_rotation(xyzw), rtol=0, atol=1e-14)
            qpos[qa + 3 : qa + 7] = [xyzw[3], *xyzw[:3]]
            v = m.v_mj_to_pin(qpos, qvel)
            assert np.allclose(v[0:3], R.T @ qvel[a : a + 3], rtol=0, atol=1e-13)
            assert np.array_equal(v[3:], qvel.take(m._v_gather)[3:])
