"""Posture IK: sole poses and COM reached to 1e-4 within joint limits (Talos, Atlas); derivative relations."""

import numpy as np
import pinocchio as pin
import pytest

from locoqp.planning.posture_ik import IkTargets, PostureIk, PostureIkError
from locoqp.robots import Robot


def qp_solver():
    """The IK's QPs are solved by locoqp's own solver."""
    from locoqp.solver import QpSolver

    return QpSolver()


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot_ik(request):
    robot = Robot.load(request.param)
    return robot, PostureIk.from_robot(robot, qp_solver=qp_solver())


def sole_pose_oracle(robot, q, side):
    """Sole pose from the robot's own model (not the IK's copy): foot frame shifted by the sole centre."""
    m = robot.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, q)
    X = d.oMf[robot.feet[side].frame_id]
    return X.translation + X.rotation @ robot.feet[side].sole_center_F, X.rotation.copy()


def targets_for(robot, ik, dl, dr, dcom, rpy_l=(0, 0, 0), rpy_r=(0, 0, 0), yaw=0.0):
    X = ik.sole_poses(robot.q_nominal)
    c = ik.com(robot.q_nominal)
    feet = {
        "left": (X["left"].translation + dl, pin.utils.rpyToMatrix(*rpy_l) @ X["left"].rotation),
        "right": (X["right"].translation + dr, pin.utils.rpyToMatrix(*rpy_r) @ X["right"].rotation),
    }
    return IkTargets(feet, c + np.asarray(dcom), yaw)


CASES = [
    ("stance_com_shift", [0, 0, 0], [0, 0, 0], [0.03, -0.06, -0.02], (0, 0, 0), (0, 0, 0), 0.0),
    ("swing_up_forward_yawed", [0.2, 0.02, 0.08], [0, 0, 0], [0.05, -0.07, -0.03], (0, 0.1, 0.25), (0, 0, 0), 0.12),
    ("stair_stance", [0.25, 0, 0.1], [0.0, 0, 0], [0.12, 0.0, 0.03], (0, 0, 0), (0, 0, 0), 0.0),
    ("turned_feet", [0.05, 0.03, 0], [-0.05, 0.0, 0], [0.0, 0.0, -0.02], (0, 0, 0.3), (0, 0, 0.3), 0.3),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_ik_reaches_sole_poses_and_com_within_joint_limits(robot_ik, case):
    robot, ik = robot_ik
    _, dl, dr, dc, rl, rr, yaw = case
    tg = targets_for(robot, ik, np.array(dl), np.array(dr), dc, rl, rr, yaw)
    res = ik.solve(tg, robot.q_nominal)
    q = res.q
    for side in ("left", "right"):
        p, R = sole_pose_oracle(robot, q, side)
        assert np.max(np.abs(p - tg.feet[side][0])) < 1e-4
        assert np.linalg.norm(pin.log3(R.T @ tg.feet[side][1])) < 1e-4
    com = pin.centerOfMass(robot.model, robot.model.createData(), q)
    assert np.max(np.abs(com - tg.com)) < 1e-4
    qj = q[robot.actuated_q_indices]
    assert np.all(qj >= robot.q_lower - 1e-12) and np.all(qj <= robot.q_upper + 1e-12)
    assert abs(np.linalg.norm(q[3:7]) - 1.0) < 1e-12


def test_joint_limit_bounds_hold_when_the_nominal_posture_would_cross_them(robot_ik):
    robot, _ = robot_ik
    # a tighter upper knee limit than the nominal knee angle: the IK must stay under it
    model = pin.Model(robot.model)
    knee = [n for n in robot.joint_names if ("knee" in n or "kny" in n or n.endswith("leg_left_4_joint") or n == "leg_right_4_joint")]
    if not knee:
        knee = [n for n in robot.joint_names if n.endswith("_4_joint") and "leg" in n]
    q_nom = robot.q_nominal
    for n in knee:
        iq = model.joints[model.getJointId(n)].idx_q
        model.upperPositionLimit[iq] = q_nom[iq] - 0.05
    ik = PostureIk(model, {s: robot.feet[s].frame for s in ("left", "right")}, q_nom,
                   sole_offsets={s: robot.feet[s].sole_center_F for s in ("left", "right")}, qp_solver=qp_solver())
    tg = targets_for(robot, ik, np.zeros(3), np.zeros(3), [0.0, 0.0, 0.005])
    q0 = q_nom.copy()
    for n in knee:
        iq = model.joints[model.getJointId(n)].idx_q
        q0[iq] = model.upperPositionLimit[iq]
    res = ik.solve(tg, q0)
    for n in knee:
        iq = model.joints[model.getJointId(n)].idx_q
        assert res.q[iq] <= model.upperPositionLimit[iq] + 1e-12
    assert res.com_error < 1e-4 and res.foot_error < 1e-4


def test_unreachable_foot_target_raises(robot_ik):
    robot, ik = robot_ik
    tg = targets_for(robot, ik, np.array([1.5, 0, 0]), np.zeros(3), [0, 0, 0])
    with pytest.raises(PostureIkError):
        ik.solve(tg, robot.q_nominal)


def test_velocity_and_acceleration_satisfy_the_task_relations(robot_ik):
    robot, ik = robot_ik
    tg = targets_for(robot, ik, np.array([0.1, 0, 0.05]), np.zeros(3), [0.03, -0.05, -0.02])
    q = ik.solve(tg, robot.q_nominal).q
    rng = np.random.default_rng(3)
    xdot = rng.normal(size=15) * 0.1
    xddot = rng.normal(size=15) * 0.5
    v = ik.velocity(q, xdot)
    a = ik.acceleration(q, v, xddot)
    # oracle: finite differences of the forward kinematics along q(t) = q (+) (v t + a t^2 / 2)
    m, d = robot.model, robot.model.createData()

    def task(t):
        qt = pin.integrate(m, q, v * t + 0.5 * a * t * t)
        out = []
        pin.framesForwardKinematics(m, d, qt)
        for s in ("left", "right"):
            X = d.oMf[robot.feet[s].frame_id]
            out.append((X.translation + X.rotation @ robot.feet[s].sole_center_F, X.rotation.copy()))
        return out, pin.centerOfMass(m, d, qt)

    h = 1e-4
    (fm, cm), (f0, c0), (fp, cp) = task(-h), task(0.0), task(h)
    for i, s in enumerate(("left", "right")):
        lin_v = (fp[i][0] - fm[i][0]) / (2 * h)
        ang_v = pin.log3(fp[i][1] @ fm[i][1].T) / (2 * h)
        lin_a = (fp[i][0] - 2 * f0[i][0] + fm[i][0]) / h**2
        assert np.allclose(lin_v, xdot[6 * i: 6 * i + 3], atol=1e-6)
        assert np.allclose(ang_v, xdot[6 * i + 3: 6 * i + 6], atol=1e-6)
        assert np.allclose(lin_a, xddot[6 * i: 6 * i + 3], atol=2e-3)
    assert np.allclose((cp - cm) / (2 * h), xdot[12:], atol=1e-6)
    assert np.allclose((cp - 2 * c0 + cm) / h**2, xddot[12:], atol=2e-3)


def test_cheap_back_joints_sway_the_torso_more(robot_ik):
    robot, _ = robot_ik
    back = [n for n in robot.joint_names if any(k in n for k in ("torso", "back"))]
    if not back:
        pytest.skip("no back joints")
    sway = {}
    for w in (0.05, 20.0):
        ik = PostureIk.from_robot(robot, joint_weights={n: w for n in back}, qp_solver=qp_solver())
        tg = targets_for(robot, ik, np.zeros(3), np.zeros(3), [0.0, -0.06, 0.0])
        q = ik.solve(tg, robot.q_nominal).q
        iv = [robot.model.joints[robot.model.getJointId(n)].idx_q for n in back]
        sway[w] = np.linalg.norm(q[iv] - robot.q_nominal[iv])
    assert sway[0.05] > 3 * sway[20.0]


def test_default_solver_is_locoqps():
    from locoqp.solver import QpSolver

    ik = PostureIk.from_robot(Robot.load("talos"))
    assert isinstance(ik.qp_solver, QpSolver)
