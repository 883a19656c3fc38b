"""Single whole-body QP ticks, checked against independent oracles.

Oracles: Pinocchio's Python bindings (rnea, crba, frame Jacobians) for the equations of motion and for
gravity compensation, and quadprog for the QP itself (the matrices the controller hands its solver).
"""

import numpy as np
import pinocchio as pin
import pytest

from locoqp import _control_testing
from locoqp.control import BalanceController, ControllerError, WholeBodyController
from locoqp.planning import ZmpPlanner
from locoqp.robots import Robot

G = 9.81


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot(request):
    return Robot.load(request.param)


def contact_jacobians(robot, q):
    """Stacked world-aligned point Jacobians (3N, nv), independent of the C++ code."""
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    rows = []
    for side in ("left", "right"):
        foot = robot.feet[side]
        J6 = pin.getFrameJacobian(model, data, foot.frame_id, pin.LOCAL_WORLD_ALIGNED)
        R = data.oMf[foot.frame_id].rotation
        for p in foot.contact_points_F:
            r = R @ p
            rx = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
            rows.append(J6[:3] - rx @ J6[3:])
    return np.vstack(rows)


def standing_controller(robot, q, **kwargs):
    """A controller whose ZMP target is the COM ground projection at q: the static pose is an equilibrium."""
    com = pin.centerOfMass(robot.model, robot.model.createData(), q)
    ctrl = WholeBodyController(robot, **kwargs)
    plan = ZmpPlanner(com_height=robot.com_height_m).balance(com[:2])
    return ctrl, plan


# The force regularization eps |beta|^2 trades a little acceleration for a more even force spread: the
# optimum moves away from q_ddot = 0 by O(eps / w) (2.6e-3 rad/s^2 for Talos at eps = 1e-8). The static
# test uses eps = 1e-10 so that this bias (3e-5 rad/s^2) stays below the tolerances; the next test checks
# that it is the regularization, i.e. that it shrinks in proportion to eps.
STATIC_EPS = 1e-10


def test_static_standing_torques_equal_gravity_compensation(robot):
    q = robot.q_nominal.copy()
    v = np.zeros(robot.nv)
    ctrl, plan = standing_controller(robot, q, force_weight=STATIC_EPS)
    tau = ctrl.step(0.0, q, v, ("left", "right"), plan, q)
    info = ctrl.last_info
    assert info.status == "Optimal" and info.qp_status == "Optimal"
    lam = ctrl.contact_forces
    J = contact_jacobians(robot, q)
    # At rest, at the reference pose, with the ZMP target under the COM, nothing asks for motion.
    assert np.abs(ctrl.q_ddot).max() < 1e-3
    # Gravity compensation with the solved contact forces: tau = (g(q) - J' lambda)[actuated].
    data = robot.model.createData()
    g = pin.rnea(robot.model, data, q, v, np.zeros(robot.nv))
    tau_gc = (g - J.T @ lam.reshape(-1))[6:]
    assert np.abs(tau - tau_gc).max() < 1e-4 * np.abs(tau_gc).max()
    # The forces carry the weight and nothing else.
    total = lam.sum(axis=0)
    assert total[2] == pytest.approx(robot.mass_kg * G, rel=1e-5)  # gravity of the model is 9.81
    assert np.abs(total[:2]).max() < 1e-5 * robot.mass_kg * G
    # Every force lies in its friction cone (the inscribed pyramid is inside it).
    tangential = np.linalg.norm(lam[:, :2], axis=1)
    assert np.all(lam[:, 2] >= -1e-9)
    assert np.all(tangential <= robot.mu * lam[:, 2] + 1e-9)
    assert np.all(tau >= robot.torque_lower) and np.all(tau <= robot.torque_upper)


def test_static_acceleration_bias_is_the_force_regularization(robot):
    q = robot.q_nominal.copy()
    bias = []
    for eps in (1e-8, 1e-9):
        ctrl, plan = standing_controller(robot, q, force_weight=eps)
        ctrl.step(0.0, q, np.zeros(robot.nv), ("left", "right"), plan, q)
        bias.append(np.abs(ctrl.q_ddot).max())
    assert bias[1] == pytest.approx(bias[0] / 10, rel=0.05)


def dynamic_state(robot, seed):
    rng = np.random.default_rng(seed)
    q = robot.q_nominal.copy()
    q[7:] += 0.03 * rng.standard_normal(robot.nu)
    q[7:] = np.clip(q[7:], robot.q_lower, robot.q_upper)
    v = 0.2 * rng.standard_normal(robot.nv)
    return q, v


@pytest.mark.parametrize("seed", [0, 1])
def test_solution_satisfies_equations_of_motion(robot, seed):
    """H q_ddot + C = B tau + J' lambda for the returned q_ddot, tau and forces (all 38 rows)."""
    q, v = dynamic_state(robot, seed)
    ctrl = BalanceController(robot)
    tau = ctrl.step(0.0, q, v)
    assert ctrl.last_info.status == "Optimal"
    model, data = robot.model, robot.model.createData()
    H = pin.crba(model, data, q)
    H = np.triu(H) + np.triu(H, 1).T
    C = pin.nonLinearEffects(model, data, q, v)
    J = contact_jacobians(robot, q)
    lam = ctrl.contact_forces.reshape(-1)
    residual = H @ ctrl.q_ddot + C - np.concatenate([np.zeros(6), tau]) - J.T @ lam
    assert np.abs(residual).max() < 1e-8 * max(1.0, np.abs(C).max())
    assert np.all(tau >= robot.torque_lower) and np.all(tau <= robot.torque_upper)
    f = ctrl.contact_forces
    assert np.all(np.linalg.norm(f[:, :2], axis=1) <= robot.mu * f[:, 2] + 1e-9)


def solve_with_quadprog(ctrl):
    """The controller's last QP, solved by quadprog (dense Goldfarb-Idnani): an independent solver."""
    quadprog = pytest.importorskip("quadprog")
    core = ctrl.core
    W = core.qp_hessian()
    g = core.qp_gradient()
    A, b = core.qp_equalities()
    P, f = core.qp_inequalities()
    lb, ub = core.qp_bounds()
    n = len(g)
    fixed = np.flatnonzero(lb == ub)
    E = np.vstack([A, np.eye(n)[fixed]])
    e = np.concatenate([b, lb[fixed]])
    rows, rhs = [E], [e]
    finite = np.isfinite(f)
    rows.append(-P[finite])
    rhs.append(-f[finite])
    lo = np.flatnonzero(np.isfinite(lb) & (lb != ub))
    hi = np.flatnonzero(np.isfinite(ub) & (lb != ub))
    rows += [np.eye(n)[lo], -np.eye(n)[hi]]
    rhs += [lb[lo], -ub[hi]]
    Cmat = np.vstack(rows)
    z, objective = quadprog.solve_qp(W, -g, Cmat.T, np.concatenate(rhs), meq=E.shape[0])[:2]
    return z, objective


@pytest.mark.parametrize("seed", [0, 3])
def test_qp_solution_matches_quadprog(robot, seed):
    """Same optimal value and accelerations as quadprog on the same QP.

    beta itself is compared loosely: only eps = 1e-8 fixes how the weight is spread over the points
    (the internal forces between the feet), so it is determined to about solver tolerance / eps."""
    q, v = dynamic_state(robot, seed)
    ctrl = BalanceController(robot)
    ctrl.step(0.0, q, v)
    z_ref, obj_ref = solve_with_quadprog(ctrl.wbc)
    info = ctrl.last_info
    z = ctrl.wbc.core.qp_solution()
    nv = robot.nv
    assert info.objective == pytest.approx(obj_ref, rel=1e-7, abs=1e-7)
    assert np.abs(z[:nv] - z_ref[:nv]).max() < 1e-5 * max(1.0, np.abs(z_ref[:nv]).max())
    V = ctrl.wbc.core.friction_basis
    lam = (V @ z[nv:nv + 4 * len(ctrl.contact_forces)].reshape(-1, 4).T).T
    lam_ref = (V @ z_ref[nv:nv + 4 * len(ctrl.contact_forces)].reshape(-1, 4).T).T
    assert np.abs(lam.sum(axis=0) - lam_ref.sum(axis=0)).max() < 1e-6 * robot.mass_kg * G


def test_hessian_has_the_papers_structure(robot):
    """W's q_ddot block is diag(2 w) + U' (2 Q_u) U with U = J_com,xy; the beta and eta blocks are diagonal."""
    q, v = dynamic_state(robot, 5)
    ctrl = BalanceController(robot)
    ctrl.step(0.0, q, v)
    W = ctrl.wbc.core.qp_hessian()
    nv = robot.nv
    Jcom = pin.jacobianCenterOfMass(robot.model, robot.model.createData(), q)[:2]
    w = ctrl.wbc.core.params.posture_weight
    h = ctrl.com_height_m
    Qu = (h / G) ** 2 * robot.gains.weights["com"] * np.eye(2)  # D'QD with Q = gains.weights.com I, R = 0
    assert np.allclose(W[:nv, :nv], np.diag(2 * w) + Jcom.T @ (2 * Qu) @ Jcom, rtol=1e-6, atol=1e-12)
    assert np.count_nonzero(W[nv:, :nv]) == 0
    rest = W[nv:, nv:]
    assert np.count_nonzero(rest - np.diag(np.diag(rest))) == 0


def test_swing_foot_carries_no_force(robot):
    q = robot.q_nominal.copy()
    ctrl, plan = standing_controller(robot, q)
    ctrl.step(0.0, q, np.zeros(robot.nv), ("left",), plan, q)
    forces = ctrl.foot_forces()
    assert np.all(forces["right"] == 0.0)
    assert forces["left"][:, 2].sum() > 0.5 * robot.mass_kg * G
    assert ctrl.last_info.num_active_points == len(robot.feet["left"].contact_points_F)


def test_contact_set_change_resets_the_warm_start(robot):
    q = robot.q_nominal.copy()
    ctrl, plan = standing_controller(robot, q)
    v = np.zeros(robot.nv)
    ctrl.step(0.0, q, v, ("left", "right"), plan, q)
    ctrl.step(0.001, q, v, ("left", "right"), plan, q)
    assert not ctrl.last_info.active_set_reset
    ctrl.step(0.002, q, v, ("left",), plan, q)
    assert ctrl.last_info.active_set_reset


def test_non_finite_state_raises_naming_it(robot):
    ctrl = BalanceController(robot)
    q = robot.q_nominal.copy()
    v = np.zeros(robot.nv)
    v[7] = np.nan
    with pytest.raises(ControllerError, match="v"):
        ctrl.step(0.0, q, v)
    q[0] = np.inf
    with pytest.raises(ValueError, match="q"):
        ctrl.step(0.0, q, np.zeros(robot.nv))
    with pytest.raises(ValueError, match=r"q: expected shape"):
        ctrl.step(0.0, q[:-1], np.zeros(robot.nv))


def test_bad_quaternion_raises(robot):
    ctrl = BalanceController(robot)
    q = robot.q_nominal.copy()
    q[3:7] = [0.0, 0.0, 0.0, 2.0]
    with pytest.raises(ValueError, match="quaternion"):
        ctrl.step(0.0, q, np.zeros(robot.nv))


def test_solver_failure_falls_back_to_limited_torques(robot):
    """A failed QP is never silent: the last optimal torque is held, then gravity + PD, all saturated."""
    q, v = dynamic_state(robot, 7)
    ctrl = BalanceController(robot)
    tau_good = ctrl.step(0.0, q, v).copy()
    core = ctrl.wbc.core
    hold = core.params.fallback_hold_ticks
    _control_testing.inject_solver_failure(core, hold + 1)
    for k in range(hold):
        tau = ctrl.step(0.001 * (k + 1), q, v)
        assert ctrl.last_info.status == "FallbackLastTorque"
        assert "injected" in ctrl.last_info.qp_message
        assert np.array_equal(tau, tau_good)
    tau = ctrl.step(1.0, q, v)
    assert ctrl.last_info.status == "FallbackGravityPd"
    assert np.all(tau >= robot.torque_lower) and np.all(tau <= robot.torque_upper)
    assert np.all(np.isfinite(tau))
    ctrl.step(1.001, q, v)
    assert ctrl.last_info.status == "Optimal"


def test_iteration_limit_gives_saturated_fallback():
    """A QP the solver may not finish (one iteration, no fallback solver, cold start) is reported, and the
    torque is the gravity + PD fallback within the limits."""
    robot = Robot.load("talos")
    ctrl = BalanceController(robot, qp_settings={"max_iterations": 1, "use_fallback": False, "warm_start": False})
    q, v = dynamic_state(robot, 2)
    tau = ctrl.step(0.0, q, v)
    info = ctrl.last_info
    assert info.qp_status == "IterationLimit"
    assert info.status == "FallbackGravityPd"
    assert np.all(tau >= robot.torque_lower) and np.all(tau <= robot.torque_upper)


def test_stored_references_make_step_take_only_the_state():
    robot = Robot.load("talos")
    q = robot.q_nominal.copy()
    ctrl, plan = standing_controller(robot, q)
    with pytest.raises(ControllerError, match="plan"):
        ctrl.step(0.0, q, np.zeros(robot.nv))
    ctrl.set_reference(plan=plan, q_des=q)
    tau = ctrl.step(0.0, q, np.zeros(robot.nv))
    tau_explicit = ctrl.step(0.0, q, np.zeros(robot.nv), ("left", "right"), plan, q)
    assert np.allclose(tau, tau_explicit)


def _point_rows_target(robot, q, v, side, alpha, active):
    """The no-slip row targets J_k q_ddot = -J_dot_k v - alpha J_k v + w x (w x (p_k - p_C)) of a foot's active
    points (C: their centroid), from Pinocchio's frame velocity and (classical) acceleration at q_ddot = 0."""
    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q, v, np.zeros(robot.nv))
    pin.updateFramePlacements(model, data)
    foot = robot.feet[side]
    R = data.oMf[foot.frame_id].rotation
    vel = pin.getFrameVelocity(model, data, foot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    acc = pin.getFrameClassicalAcceleration(model, data, foot.frame_id, pin.LOCAL_WORLD_ALIGNED)
    w, dw = vel.angular, acc.angular
    r = [R @ foot.contact_points_F[k] for k in active]
    rc = np.mean(r, axis=0)
    out = []
    for rk in r:
        v_k = vel.linear + np.cross(w, rk)
        jdv_k = acc.linear + np.cross(dw, rk) + np.cross(w, np.cross(w, rk))  # a_P at q_ddot = 0
        out.append(-jdv_k - alpha * v_k + np.cross(w, np.cross(w, rk - rc)))
    return np.concatenate(out)


def test_toe_points_alone_carry_the_foot_and_their_rows_let_it_pivot(robot):
    """A point mask keeping the right foot's toe points (a heel lift): no force at its heel, rows for the toe
    points only, with the rigid-body term taken about their centroid (on the pivot axis: no centripetal
    target), and the same optimum as quadprog on the same QP."""
    q, v = dynamic_state(robot, 2)
    ctrl = BalanceController(robot)
    core = ctrl.wbc.core
    body = ctrl.wbc.contact_mask(("right",)).bit_length() - 1
    x = robot.feet["right"].contact_points_F[:, 0]
    toe = [k for k in range(len(x)) if x[k] >= x.max() - 1e-3]
    heel = [k for k in range(len(x)) if k not in toe]
    ctrl.step(0.0, q, v)
    core.set_contact_point_mask(body, sum(1 << k for k in toe))
    assert core.contact_point_mask(body) == sum(1 << k for k in toe)
    ctrl.step(0.001, q, v)
    info = ctrl.last_info
    assert info.status == "Optimal" and info.active_set_reset
    n_left = len(robot.feet["left"].contact_points_F)
    assert info.num_active_points == n_left + len(toe)
    A, b = core.qp_equalities()
    assert A.shape[0] == 6 + 3 * (n_left + len(toe))
    alpha = core.params.contact_velocity_gain
    target = _point_rows_target(robot, q, v, "right", alpha, toe)
    assert np.abs(b[-3 * len(toe):] - target).max() < 1e-8 * max(1.0, np.abs(target).max())
    assert np.all(ctrl.foot_forces()["right"][heel] == 0.0)
    z_ref, obj_ref = solve_with_quadprog(ctrl.wbc)
    assert info.objective == pytest.approx(obj_ref, rel=1e-7, abs=1e-7)
    # all points again: the full foot carries force and the warm start restarts
    core.set_contact_point_mask(body, (1 << len(x)) - 1)
    ctrl.step(0.002, q, v)
    assert ctrl.last_info.active_set_reset and ctrl.last_info.num_active_points == n_left + len(x)


@pytest.mark.parametrize("mask", [0, 1 << 4])
def test_point_mask_with_no_point_or_a_point_the_foot_lacks_is_refused(robot, mask):
    ctrl = BalanceController(robot)
    with pytest.raises(ValueError, match="point_mask"):
        ctrl.wbc.core.set_contact_point_mask(0, mask)


def test_standing_on_one_foot_and_the_other_foots_toes_shares_the_weight(robot):
    """At rest with the COM between the feet, the toe line of the right foot takes its share of the weight."""
    q = robot.q_nominal.copy()
    ctrl, plan = standing_controller(robot, q)
    body = ctrl.contact_mask(("right",)).bit_length() - 1
    x = robot.feet["right"].contact_points_F[:, 0]
    toe = [k for k in range(len(x)) if x[k] >= x.max() - 1e-3]
    ctrl.core.set_contact_point_mask(body, sum(1 << k for k in toe))
    ctrl.step(0.0, q, np.zeros(robot.nv), ("left", "right"), plan, q)
    assert ctrl.last_info.status == "Optimal"
    f = ctrl.foot_forces()
    weight = robot.mass_kg * G
    assert f["right"][toe, 2].sum() > 0.2 * weight
    assert f["left"][:, 2].sum() + f["right"][:, 2].sum() == pytest.approx(weight, rel=2e-3)  # small accelerations
