"""The C++ swing-foot task (swing_foot_task.hpp) against Pinocchio's Python bindings.

Oracle: the sole point's Jacobian and classical acceleration from pinocchio (frame Jacobian shifted to
the sole centre, forwardKinematics with zero acceleration), and the damped least-squares equations
written out in NumPy.
"""

import numpy as np
import pinocchio as pin
import pytest

from locoqp import _control
from locoqp.control import ControllerError, WholeBodyController
from locoqp.control.walking import WalkingController
from locoqp.planning import ZmpPlanner
from locoqp.robots import Robot


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot(request):
    return Robot.load(request.param)


def random_state(robot, seed):
    rng = np.random.default_rng(seed)
    q = robot.q_nominal.copy()
    q[robot.actuated_q_indices] += 0.1 * rng.standard_normal(robot.nu)
    q[:3] += 0.05 * rng.standard_normal(3)
    quat = pin.Quaternion(pin.exp3(0.1 * rng.standard_normal(3)))
    q[3:7] = quat.coeffs()
    v = rng.standard_normal(robot.nv)
    return q, v


def sole_kinematics(robot, side, q, v):
    """(p_WS, R_WF, J_S (6, nv), V_S (6,), J_S_dot v (6,)) of the sole centre, from pinocchio in Python."""
    m, d = robot.model, robot.model.createData()
    fid = m.getFrameId(robot.feet[side].frame)
    pin.forwardKinematics(m, d, q, v, np.zeros(m.nv))
    pin.computeJointJacobians(m, d, q)
    pin.updateFramePlacements(m, d)
    X = d.oMf[fid]
    r = X.rotation @ np.asarray(robot.feet[side].sole_center_F, dtype=float)
    J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED).copy()
    J[:3] -= pin.skew(r) @ J[3:]
    V = J @ v
    acc = pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
    w = V[3:]
    Jdv = np.concatenate([acc.linear + np.cross(acc.angular, r) + np.cross(w, np.cross(w, r)), acc.angular])
    return X.translation + r, X.rotation, J, V, Jdv


def make_task(robot, wbc, side, kp, kd, damping, max_acc=np.inf):
    """A SwingFootTask of one foot, on the leg joints WalkingController finds (returned with the task)."""
    leg = np.asarray(WalkingController(robot).leg_v_indices[side])
    body = wbc.contact_mask((side,)).bit_length() - 1
    params = _control.SwingFootTaskParams(kp, kd, damping, max_acc)
    task = _control.SwingFootTask(wbc.model, body, np.asarray(robot.feet[side].sole_center_F, float),
                                  [int(i) for i in leg], params)
    return task, leg


@pytest.mark.parametrize("side", ["left", "right"])
def test_swing_task_leg_acceleration_realizes_the_commanded_sole_acceleration(robot, side):
    wbc = WholeBodyController(robot)
    kp, kd = 400.0, 40.0
    task, leg = make_task(robot, wbc, side, kp, kd, damping=1e-9)
    dyn = _control.RobotDynamics(wbc.model)
    rng = np.random.default_rng(3)
    for seed in range(3):
        q, v = random_state(robot, seed)
        dyn.update(q, v)
        p, R, J, V, Jdv = sole_kinematics(robot, side, q, v)
        p_des = p + 0.02 * rng.standard_normal(3)
        R_des = pin.exp3(0.05 * rng.standard_normal(3)) @ R
        v_t, w_t, a_t, dw_t = (rng.standard_normal(3) for _ in range(4))
        q_des0 = robot.q_nominal.copy()
        v_des0 = rng.standard_normal(robot.nv)
        a_des0 = rng.standard_normal(robot.nv)
        q_des, v_des, a_des = task.apply(dyn, q, v, p_des, R_des, v_t, w_t, a_t, dw_t, q_des0, v_des0, a_des0)
        np.testing.assert_allclose(task.sole_jacobian, J, atol=1e-10)
        np.testing.assert_allclose(task.sole_bias_acceleration, Jdv, atol=1e-9)
        # the commanded sole acceleration, from the oracle's kinematics
        e = np.concatenate([p_des - p, pin.log3(R_des @ R.T)])
        A_cmd = np.concatenate([a_t, dw_t]) + kp * e + kd * (np.concatenate([v_t, w_t]) - V)
        np.testing.assert_allclose(J @ a_des + Jdv, A_cmd, rtol=1e-6, atol=1e-6)
        rest = np.setdiff1d(np.arange(robot.nv), leg)
        np.testing.assert_array_equal(a_des[rest], a_des0[rest])
        np.testing.assert_array_equal(v_des[leg], v[leg])
        np.testing.assert_array_equal(v_des[rest], v_des0[rest])
        np.testing.assert_array_equal(q_des[leg + 1], q[leg + 1])
        rest_q = np.setdiff1d(np.arange(robot.nq), leg + 1)
        np.testing.assert_array_equal(q_des[rest_q], q_des0[rest_q])


def test_swing_task_damping_and_acceleration_bound_limit_the_leg_acceleration(robot):
    wbc = WholeBodyController(robot)
    dyn = _control.RobotDynamics(wbc.model)
    q, v = random_state(robot, 7)
    dyn.update(q, v)
    p, R, J, V, Jdv = sole_kinematics(robot, "left", q, v)
    z3 = np.zeros(3)
    far = p + np.array([0.0, 0.0, 1.0])  # 1 m away: the PD term asks 400 m/s^2
    args = (dyn, q, v, far, R, z3, z3, z3, z3, robot.q_nominal.copy(), np.zeros(robot.nv), np.zeros(robot.nv))
    task, leg = make_task(robot, wbc, "left", 400.0, 0.0, damping=1e-9, max_acc=5.0)
    a_leg = task.apply(*args)[2]
    # the linear PD part is scaled to norm 5: the realized sole acceleration is 5 m/s^2 (plus -J_dot v) towards the target
    A = J @ a_leg + Jdv
    np.testing.assert_allclose(np.linalg.norm(A[:3]), 5.0, rtol=1e-6)
    # damping: the damped least-squares solution is the regularized one, written out
    task_d, _ = make_task(robot, wbc, "left", 400.0, 0.0, damping=0.3)
    a_d = task_d.apply(*args)[2]
    Jl = J[:, leg]
    rhs = np.concatenate([400.0 * (far - p), 400.0 * pin.log3(R @ R.T)]) - Jdv  # a_des = 0
    x = np.linalg.solve(Jl @ Jl.T + 0.09 * np.eye(6), rhs)
    np.testing.assert_allclose(a_d[leg], Jl.T @ x, rtol=1e-9, atol=1e-9)


def test_swing_task_damping_grows_near_a_singular_leg_as_written_out(robot):
    """lambda^2 = damping^2 + singular_damping^2 (1 - (sigma_min / threshold)^2) below the threshold (sigma_min of
    the leg Jacobian from NumPy's SVD); the constant damping at a bent leg."""
    wbc = WholeBodyController(robot)
    dyn = _control.RobotDynamics(wbc.model)
    leg = np.asarray(WalkingController(robot).leg_v_indices["left"])
    body = wbc.contact_mask(("left",)).bit_length() - 1
    params = _control.SwingFootTaskParams(400.0, 40.0, 1e-3, np.inf, 0.05, 0.05)
    task = _control.SwingFootTask(wbc.model, body, np.asarray(robot.feet["left"].sole_center_F, float),
                                  [int(i) for i in leg], params)
    z3, zv = np.zeros(3), np.zeros(robot.nv)
    for knee in (None, 0.0):  # the nominal bent knee, then the leg stretched straight
        q = robot.q_nominal.copy()
        if knee is not None:
            q[leg[3] + 1] = knee  # v index i is q index i + 1 (the base quaternion)
        dyn.update(q, zv)
        p, R, J, V, Jdv = sole_kinematics(robot, "left", q, zv)
        target = p + np.array([0.0, 0.0, -0.02])
        a_leg = task.apply(dyn, q, zv, target, R, z3, z3, z3, z3, robot.q_nominal.copy(), zv.copy(), zv.copy())[2]
        Jl = J[:, leg]
        sigma = np.linalg.svd(Jl, compute_uv=False).min()
        lam2 = 1e-6 + (0.05 ** 2 * (1.0 - (sigma / 0.05) ** 2) if sigma < 0.05 else 0.0)
        assert task.last_damping == pytest.approx(np.sqrt(lam2), rel=1e-9)
        if knee is None:
            assert sigma > 0.05 and task.last_damping == pytest.approx(1e-3)
        else:
            assert sigma < 0.03 and task.last_damping > 0.03
        rhs = np.concatenate([400.0 * (target - p), np.zeros(3)]) - Jdv
        x = np.linalg.solve(Jl @ Jl.T + lam2 * np.eye(6), rhs)
        np.testing.assert_allclose(a_leg[leg], Jl.T @ x, rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("field, value", [("singular_damping", -0.1), ("singular_value_threshold", 0.0)])
def test_swing_task_bad_singular_damping_is_refused_naming_it(field, value):
    params = _control.SwingFootTaskParams(400.0, 40.0, 1e-3)
    setattr(params, field, value)
    with pytest.raises(ValueError, match=field):
        params.validate()


def test_swing_reference_applies_to_one_tick_only(robot):
    wbc = WholeBodyController(robot)
    task, leg = make_task(robot, wbc, "left", 400.0, 40.0, damping=1e-3)
    core = wbc.core
    core.set_swing_foot_task(task)
    q = robot.q_nominal.copy()
    v = np.zeros(robot.nv)
    com = pin.centerOfMass(robot.model, robot.model.createData(), q)
    plan = ZmpPlanner(com_height=robot.com_height_m).balance(com[:2])
    p, R, *_ = sole_kinematics(robot, "left", q, v)
    z3 = np.zeros(3)
    core.set_swing_foot_reference(0, p + [0, 0, 0.05], R, z3, z3, z3, z3)
    wbc.step(0.0, q, v, ("right",), plan, q)
    assert wbc.last_info.swing_mask == 1
    qdd_swing = wbc.q_ddot[leg].copy()
    wbc.step(0.001, q, v, ("right",), plan, q)
    assert wbc.last_info.swing_mask == 0
    assert np.linalg.norm(qdd_swing) > 1.0  # the 5 cm lift asked for leg motion; the next tick holds the pose
    assert np.linalg.norm(wbc.q_ddot[leg]) < 0.1 * np.linalg.norm(qdd_swing)
    with pytest.raises(ValueError, match="no swing-foot task"):
        core.set_swing_foot_reference(1, p, R, z3, z3, z3, z3)
    with pytest.raises(ValueError, match="non-finite"):
        core.set_swing_foot_reference(0, p * np.nan, R, z3, z3, z3, z3)
    with pytest.raises(ValueError, match="leg_v_indices"):
        _control.SwingFootTask(wbc.model, 0, np.zeros(3), [6, 7, 8], _control.SwingFootTaskParams(1.0, 1.0))
    with pytest.raises(ValueError, match="damping"):
        _control.SwingFootTaskParams(1.0, 1.0, 0.0).validate()


def test_walking_controller_swing_gains_reach_the_cpp_task(robot):
    ctrl = WalkingController(robot, swing_kp=123.0)
    assert ctrl.swing_kp == 123.0
    ctrl.swing_kd = 7.0
    for body in (0, 1):
        p = ctrl.wbc.core.swing_foot_task(body).params
        assert (p.kp, p.kd) == (123.0, 7.0)
    with pytest.raises(ControllerError, match="damping"):
        ctrl.swing_damping = -1.0
    assert ctrl.swing_damping == 1e-3
