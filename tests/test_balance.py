"""Closed-loop standing balance in MuJoCo (locoqp.simulation.Plant): the paper's balance controller.

Behaviour asserted: the robot stays up (base height), its COM stays (or returns) over the support
polygon centre, the feet do not move (no step, no slip), the QP is solved on every tick, and the
standing sequence is solved almost always by the warm start alone.
"""

import numpy as np
import pytest

from locoqp.control import BalanceController
from locoqp.robots import Robot
from locoqp.simulation import Plant
from locoqp.simulation.disturbances import Payload, Push

def torso(robot):
    return robot.links["torso"]


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot(request):
    return Robot.load(request.param)


def feet_points(robot, q):
    pts = robot.contact_points_world(q)
    return np.vstack([pts["left"], pts["right"]])


def run(robot, plant, ctrl, duration_s):
    """Closed loop for duration_s; returns per-tick logs."""
    n = int(round(duration_s / plant.control_dt))
    log = {k: [] for k in ("t", "com", "base_z", "status", "path", "tau")}
    for _ in range(n):
        q, v = plant.state()
        tau = ctrl.step(plant.time, q, v)
        info = ctrl.last_info
        log["t"].append(plant.time)
        log["base_z"].append(q[2])
        log["status"].append(info.status)
        log["path"].append(info.qp_path)
        log["tau"].append(tau)
        plant.step(tau)
        log["com"].append(plant.com_W())
    for k in ("t", "com", "base_z", "tau"):
        log[k] = np.array(log[k])
    return log


def test_stands_10s_with_small_com_drift_and_warm_starts(robot):
    plant = Plant(robot, visual_meshes=False)
    ctrl = BalanceController(robot)
    q0, _ = plant.state()
    com0 = plant.com_W()
    feet0 = feet_points(robot, q0)
    log = run(robot, plant, ctrl, 10.0)
    q1, _ = plant.state()
    assert all(s == "Optimal" for s in log["status"])
    assert np.abs(log["com"][-1, :2] - com0[:2]).max() < 0.01
    assert log["base_z"].min() > q0[2] - 0.02
    assert np.abs(feet_points(robot, q1) - feet0).max() < 0.005
    assert np.all(log["tau"] >= robot.torque_lower) and np.all(log["tau"] <= robot.torque_upper)
    # the first tick starts cold; afterwards the previous active set should almost always be optimal
    warm = np.mean([p == "WarmStart" for p in log["path"][1:]])
    print(f"{robot.name}: warm-start fraction on 10 s of standing = {warm:.4f}")
    assert warm > 0.95


def test_recovers_from_30Ns_push_from_the_front(robot):
    """300 N for 0.1 s on the torso from the front (pushing backwards): the COM moves, then returns."""
    push = Push((-300.0, 0.0, 0.0), torso(robot), start_s=0.5, duration_s=0.1)
    plant = Plant(robot, disturbances=[push], visual_meshes=False)
    ctrl = BalanceController(robot)
    q0, _ = plant.state()
    feet0 = feet_points(robot, q0)
    log = run(robot, plant, ctrl, 4.0)
    q1, v1 = plant.state()
    centre = ctrl.zmp_target
    excursion = log["com"][0, 0] - log["com"][:, 0]
    assert excursion.max() > 0.005  # the push did move the robot backwards
    assert log["base_z"].min() > q0[2] - 0.1  # never fell
    moved = feet_points(robot, q1) - feet0
    assert np.abs(moved[:, :2]).max() < 0.01  # no step, no slip
    assert np.abs(moved[:, 2]).max() < 0.005  # feet flat again
    assert np.linalg.norm(log["com"][-1, :2] - centre) < 0.03  # back over the support centre
    assert np.abs(v1[:3]).max() < 0.05  # and at rest
    assert np.mean([s == "Optimal" for s in log["status"]]) > 0.99


def test_stands_holding_unmodeled_10kg(robot):
    """5 kg in each hand (welded to the hand links in MuJoCo), absent from the controller's model."""
    payloads = [Payload(5.0, robot.links["left_hand"]), Payload(5.0, robot.links["right_hand"])]
    plant = Plant(robot, payloads=payloads, visual_meshes=False)
    assert plant.total_mass_kg == pytest.approx(robot.mass_kg + 10.0)
    ctrl = BalanceController(robot)
    q0, _ = plant.state()
    feet0 = feet_points(robot, q0)
    log = run(robot, plant, ctrl, 5.0)
    q1, v1 = plant.state()
    assert log["base_z"].min() > q0[2] - 0.05
    moved = feet_points(robot, q1) - feet0
    assert np.abs(moved).max() < 0.005
    # the true COM (robot + payload) ends over the feet, inside the support polygon, at rest
    com = log["com"][-1]
    lo, hi = feet0[:, :2].min(axis=0), feet0[:, :2].max(axis=0)
    assert np.all(com[:2] > lo + 0.02) and np.all(com[:2] < hi - 0.02)
    assert np.abs(v1[:3]).max() < 0.02
    assert np.abs(log["com"][-1] - log["com"][-500]).max() < 0.002  # settled
    assert all(s == "Optimal" for s in log["status"])


def run_measured(robot, plant, ctrl, duration_s, use_contacts=True):
    """Closed loop with the tick's measured contacts (or without, the controller's old blind mode); per tick the
    measured point forces, the QP's planned normal force per point, the rolling flags and the base height."""
    reading = plant.read_contacts()
    n_pts = [len(robot.feet[s].contact_points_F) for s in ("left", "right")]
    log = {k: [] for k in ("fn_meas", "fn_qp", "rolling", "base_z", "status")}
    for _ in range(int(round(duration_s / plant.control_dt))):
        q, v = plant.state()
        plant.read_contacts(reading)
        tau = ctrl.step(plant.time, q, v, reading if use_contacts else None)
        lam = ctrl.wbc.contact_forces[:, 2]  # planned normal force per model point, left's then right's
        log["fn_meas"].append(np.concatenate([reading.fn_points_N[0, :n_pts[0]], reading.fn_points_N[1, :n_pts[1]]]))
        log["fn_qp"].append(np.array(lam))
        log["rolling"].append(ctrl.rolling)
        log["base_z"].append(q[2])
        log["status"].append(ctrl.last_info.status)
        plant.step(tau)
    return {k: np.array(v) for k, v in log.items()}


@pytest.mark.parametrize("use_contacts", [True, False])
def test_a_foot_rolled_onto_its_edge_is_not_pushed_through_it(robot, use_contacts):
    """A sideways push (the torso toward +y) rolls the feet onto their outer edges. With the measured contacts the
    QP puts no force on the points in the air while a foot rolls, the robot recovers and its soles end flat (every
    point carrying); the blind controller (negative control) asks the lifted points for force."""
    impulse = {"talos": 26.0, "atlas": 45.0}[robot.name]
    push = Push((0.0, impulse / 0.1, 0.0), torso(robot), start_s=0.5, duration_s=0.1)
    plant = Plant(robot, disturbances=[push], visual_meshes=False)
    ctrl = BalanceController(robot)
    q0, _ = plant.state()
    log = run_measured(robot, plant, ctrl, 3.0, use_contacts)
    n = len(robot.feet["left"].contact_points_F)
    lifted = (log["fn_meas"] < 1.0) & (log["fn_meas"].sum(axis=1, keepdims=True) > 50.0)  # points in the air
    assert lifted.any(axis=1).sum() > 20  # the push did roll a foot onto an edge
    if use_contacts:
        rolling = np.repeat(log["rolling"], n, axis=1)  # (ticks, points): the point's foot is masked
        assert rolling.any(axis=0).any()
        masked = lifted & rolling
        f_masked = np.where(masked, log["fn_qp"], 0.0).max(axis=1)[masked.any(axis=1)]
        # a point drops from the QP within the filter's hold ticks: force on under 2 % of those ticks
        assert np.mean(f_masked > 1.0) < 0.02
        assert log["base_z"].min() > q0[2] - 0.1  # recovered
        assert (log["fn_meas"][-100:] > 1.0).all()  # and the soles are flat again: every point carries
    else:
        ticks = lifted.any(axis=1)
        f_lifted = np.where(lifted, log["fn_qp"], 0.0).max(axis=1)[ticks]
        # the blind QP pushes on points that are off the ground (measured: 28 % of those ticks, mean 12-66 N)
        assert np.mean(f_lifted > 1.0) > 0.1 and f_lifted.mean() > 5.0


@pytest.mark.parametrize("mu", [0.05, 1.0])
def test_foot_slip_is_detected_on_ice_and_not_on_dry_ground(mu):
    """A sideways push on Talos standing on ice (mu = 0.05, the controller assumes its own mu): the soles slide and
    the QP's slip flags say so; on dry ground (mu = 1, the negative control) the same push slides nothing."""
    from locoqp.simulation.model_error import set_foot_friction

    robot = Robot.load("talos")
    push = Push((0.0, 150.0, 0.0), torso(robot), start_s=0.3, duration_s=0.1)
    plant = Plant(robot, disturbances=[push], visual_meshes=False)
    set_foot_friction(plant, mu)
    ctrl = BalanceController(robot)
    reading = plant.read_contacts()
    slips, speed = 0, 0.0
    for _ in range(800):
        q, v = plant.state()
        tau = ctrl.step(plant.time, q, v, plant.read_contacts(reading))
        slips += any(ctrl.slipping)
        speed = max(speed, ctrl.last_info.max_slip_speed_mps)
        plant.step(tau)
    if mu < 0.1:
        assert slips > 10 and speed > 0.05
    else:
        assert slips == 0 and speed < 0.05
