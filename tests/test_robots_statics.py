"""Single-support statics of the derived defaults (`locoqp.robots.statics`), against Pinocchio's Jacobians: the
sole centre the ankles can hold, and the walking COM height the knees can hold."""

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot
from locoqp.robots.references import posture_at_com_height
from locoqp.robots.statics import KNEE_TORQUE_FRACTION, static_knee_torque_ratio


@pytest.fixture(scope="module")
def romeo():
    return Robot.load("romeo")


def _external_torques(robot, q, side, p_F):
    """J^T f (nv,): the generalized force of the whole weight pushing up at the point p_F of a foot (Pinocchio)."""
    m = robot.model
    d = m.createData()
    pin.computeJointJacobians(m, d, q)
    pin.framesForwardKinematics(m, d, q)
    fid = robot.feet[side].frame_id
    X = d.oMf[fid]
    frame = pin.Frame("cop", m.frames[fid].parentJoint, fid, m.frames[fid].placement * pin.SE3(np.eye(3), p_F),
                      pin.FrameType.OP_FRAME)
    m2 = m.copy()
    cop = m2.addFrame(frame)
    d2 = m2.createData()
    pin.computeJointJacobians(m2, d2, q)
    pin.framesForwardKinematics(m2, d2, q)
    assert np.allclose(d2.oMf[cop].translation, X.act(p_F))
    J = pin.getFrameJacobian(m2, d2, cop, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
    return J.T @ np.array([0.0, 0.0, robot.mass_kg * 9.81])


def _ankles(robot, side):
    s = robot.structure
    chain = s.leg_joints[side]
    return chain[chain.index(s.knee_joint[side]) + 1:]


def test_the_sole_centre_is_the_middle_of_what_the_ankles_can_hold(romeo):
    """Oracle: on a grid over Romeo's sole, the points where the ankle torques that hold the whole weight (minus
    J^T f, Pinocchio) are within the limits; the sole centre is the middle of their box (grid spacing 5 mm)."""
    side = "left"
    P = romeo.feet[side].contact_points_F
    idx = [romeo.actuated_joint_names.index(n) for n in _ankles(romeo, side)]
    vi = romeo.actuated_v_indices[idx]
    lo, hi = romeo.torque_lower[idx], romeo.torque_upper[idx]
    held = []
    for x in np.arange(P[:, 0].min(), P[:, 0].max() + 1e-9, 0.005):
        for y in np.arange(P[:, 1].min(), P[:, 1].max() + 1e-9, 0.005):
            tau = -_external_torques(romeo, romeo.q_nominal, side, np.array([x, y, 0.0]))[vi]
            if np.all(tau >= lo) and np.all(tau <= hi):
                held.append((x, y))
    held = np.array(held)
    middle = 0.5 * (held.min(axis=0) + held.max(axis=0))
    assert held[:, 0].max() < P[:, 0].max() - 0.05  # the limits cut the sole's front (the check can fail)
    np.testing.assert_allclose(romeo.feet[side].sole_center_F[:2], middle, atol=0.005)
    assert not np.allclose(romeo.feet[side].sole_center_F, P.mean(axis=0), atol=0.01)


@pytest.mark.parametrize("name", ["talos", "atlas"])
def test_strong_ankles_keep_the_contact_centroid(name):
    r = Robot.load(name)
    for f in r.feet.values():
        np.testing.assert_array_equal(f.sole_center_F, f.contact_points_F.mean(axis=0))


def test_the_knee_ratio_is_pinocchios_static_knee_torque(romeo):
    q = posture_at_com_height(romeo, romeo.walking_com_height_m)
    worst = 0.0
    for side in ("left", "right"):
        i = romeo.actuated_joint_names.index(romeo.structure.knee_joint[side])
        tau = -_external_torques(romeo, q, side, romeo.feet[side].sole_center_F)[romeo.actuated_v_indices[i]]
        worst = max(worst, abs(tau) / (romeo.torque_upper[i] if tau >= 0 else -romeo.torque_lower[i]))
    assert static_knee_torque_ratio(romeo, q) == pytest.approx(worst, rel=1e-5)  # the IK holds the soles flat to ~1e-6


def test_the_walking_com_height_is_the_lowest_the_knees_hold(romeo):
    """Romeo (38 N m knees, 40.5 kg): at its derived walking height a knee holds the weight on one sole within the
    fraction; 5 mm lower it does not (the bisection found the lowest such height)."""
    h = romeo.walking_com_height_m
    assert h > romeo.com_nominal_W[2]  # raised above the nominal pose's
    assert static_knee_torque_ratio(romeo, posture_at_com_height(romeo, h)) <= KNEE_TORQUE_FRACTION
    assert static_knee_torque_ratio(romeo, posture_at_com_height(romeo, h - 0.005)) > KNEE_TORQUE_FRACTION
    assert any("walking COM height raised" in n for n in romeo.notes)


def test_talos_walking_height_is_left_to_its_reach():
    talos = Robot.load("talos")
    assert not any("walking COM height raised" in n for n in talos.notes)
    assert static_knee_torque_ratio(talos, talos.walking_posture) < KNEE_TORQUE_FRACTION


def test_a_raised_walking_height_cuts_the_longest_step_to_what_the_legs_reach(romeo):
    """Romeo's knees raise its hips to ~0.97 of the leg length: the derived longest step is cut so that, in its
    walking posture (Pinocchio's forward kinematics, not the derivation's hip estimate), a sole half a longest step
    ahead of or behind the hip lies within RAISED_REACH_FRACTION of the leg's reach (at 0.37 L = 0.25 m it did not:
    its trailing leg straightened, ZMP RMS 0.074 m at 0.25 m/s). The posture: the nominal one with the COM at the
    walking height (the walk starts there and holds it to ~7 mm)."""
    from locoqp.robots.derived import RAISED_REACH_FRACTION

    s = romeo.structure
    step = romeo.walking.max_step_length
    assert step < 0.37 * s.leg_length_m - 0.02
    assert romeo.walking.max_step_back == pytest.approx(0.5 * step)
    m = romeo.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, posture_at_com_height(romeo, romeo.walking_com_height_m))
    for side in ("left", "right"):
        hip = d.oMi[m.getJointId(s.leg_joints[side][0])].translation
        sole = d.oMf[romeo.feet[side].frame_id].act(romeo.feet[side].sole_center_F)
        reach = np.hypot(hip[2] - sole[2], 0.5 * step)
        assert reach <= RAISED_REACH_FRACTION * s.leg_length_m + 0.003, side
        assert np.hypot(hip[2] - sole[2], 0.5 * 0.37 * s.leg_length_m) > RAISED_REACH_FRACTION * s.leg_length_m
    assert any("longest step cut" in n for n in romeo.notes)
