"""DrakePlant: Pinocchio conventions checked against Pinocchio, the disturbances against momentum, and the
controller standing and walking in Drake (the CI's Drake runs)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot
from locoqp.scenarios import ScenarioOptions, run_scenario
from locoqp.scenarios.runner import run_loop
from locoqp.scenarios.standing import StandingController
from locoqp.scenarios.walking import mud_bodies
from locoqp.simulation import Drag, Payload, Push, make_plant
from locoqp.simulation.drake_scene import DrakeContactOptions
from locoqp.simulation.drake_state import DrakeStateMap
from locoqp.simulation.state import quat_xyzw_to_rotation

pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot(request):
    return Robot.load(request.param)


def _tumbling_state(robot):
    """A base 2 m up, rotated about all axes, moving and spinning (body-frame twist), joints moving."""
    q = robot.q_nominal.copy()
    q[2] += 2.0
    R = pin.rpy.rpyToMatrix(0.3, -0.4, 1.7)
    q[3:7] = pin.Quaternion(R).coeffs()  # (x, y, z, w)
    v = np.zeros(robot.nv)
    v[0:6] = [0.8, -0.5, 1.2, 0.6, -0.9, 1.1]
    v[6:] = 0.2
    return q, v


def fd_velocity_error(robot, plant, to_pin=None, dt_steps: int = 1) -> float:
    """max |pin.difference(q0, q1) / dt - v1| over a free-flight step (a discrete plant moves q by dt times its
    new velocity, q1 = q0 (+) dt v1), with the plant's state read by ``to_pin(plant) -> (q, v)`` (default
    plant.true_state)."""
    to_pin = to_pin or (lambda p: p.true_state())
    q0, v0 = _tumbling_state(robot)
    plant.reset(q0, v0)
    qa, va = to_pin(plant)
    for _ in range(dt_steps):
        plant.step(np.zeros(robot.nu))
    qb, vb = to_pin(plant)
    dt = dt_steps * plant.control_dt
    v_fd = pin.difference(robot.model, qa, qb) / dt
    return float(np.max(np.abs(v_fd - vb)))


def test_reported_velocity_is_the_finite_difference_of_positions(robot):
    plant = make_plant(robot, "drake")
    q0, v0 = _tumbling_state(robot)
    plant.reset(q0, v0)
    q, v = plant.true_state()
    assert np.allclose(q, q0, atol=1e-12) and np.allclose(v, v0, atol=1e-12)  # the round trip
    assert fd_velocity_error(robot, plant) < 1e-3  # m/s, rad/s, against speeds of order 1


def test_finite_difference_check_catches_a_world_frame_velocity(robot):
    """Negative control of the test above: reading Drake's world-frame base velocity as Pinocchio's body-frame
    one (the MuJoCo / Drake vs Pinocchio mix-up) must fail the same check."""
    plant = make_plant(robot, "drake")
    m = plant.map

    def mixed_up(p):
        x = p.plant.GetPositionsAndVelocities(p.plant_context)
        qd, vd = x[: m.d_nq], x[m.d_nq :]
        q, v = m.q_drake_to_pin(qd), m.v_drake_to_pin(qd, vd)
        R_WB = quat_xyzw_to_rotation(q[3:7])
        v[0:3] = R_WB @ v[0:3]  # world frame left as is
        return q, v

    assert fd_velocity_error(robot, plant, mixed_up) > 0.1


def test_mass_matrix_and_mass_match_pinocchio(robot):
    plant = make_plant(robot, "drake")
    q, v = _tumbling_state(robot)
    plant.reset(q, v)
    data = robot.model.createData()
    M = pin.crba(robot.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    assert np.allclose(plant.mass_matrix(), M, atol=1e-9)
    assert plant.total_mass_kg == pytest.approx(pin.computeTotalMass(robot.model), rel=1e-9)
    assert np.allclose(plant.com_W(), pin.centerOfMass(robot.model, data, q), atol=1e-9)


def test_push_changes_the_momentum_by_its_impulse(robot):
    """In free flight: m (v_com(T) - v_com(0)) = (F + m g) T, the push at a point off the COM of a torso link."""
    F = np.array([120.0, -80.0, 40.0])
    T = 0.05
    push = Push(tuple(F), robot.links.get("torso", robot.root_link), 0.0, T, point_m=(0.05, 0.1, 0.2))
    plant = make_plant(robot, "drake", disturbances=[push])
    q, _ = _tumbling_state(robot)
    plant.reset(q, np.zeros(robot.nv))
    data = robot.model.createData()
    m = plant.total_mass_kg

    def p_com():
        q, v = plant.true_state()
        pin.centerOfMass(robot.model, data, q, v)
        return m * np.array(data.vcom[0])

    h0 = p_com()
    for _ in range(int(round(T / plant.control_dt))):
        plant.step(np.zeros(robot.nu))
    dh = p_com() - h0
    assert np.allclose(dh, (F + m * np.array([0.0, 0.0, -9.81])) * T, rtol=1e-3, atol=1e-3)


def test_mud_drag_opposes_the_velocity_of_the_links_below_its_height(robot):
    """In free flight: the momentum changes by sum_k dt (m g - c sum_i v_i(t_k)), v_i the COM velocities of the
    dragged links' bodies at each step's start, computed by Pinocchio from the reported state (the bodies:
    those of the links' parent joints); with the drag's height below the robot nothing but gravity acts."""
    links = tuple(mud_bodies(robot))
    joints = sorted({robot.model.frames[robot.model.getFrameId(b)].parentJoint for b in links})
    c, n_steps = 40.0, 20
    v0 = np.array([0.6, -0.3, 0.2])
    for below_m, dragged in ((10.0, True), (0.5, False)):
        plant = make_plant(robot, "drake", disturbances=[Drag(links, c, below_height_m=below_m)])
        q, _ = _tumbling_state(robot)
        v = np.zeros(robot.nv)
        v[0:3] = quat_xyzw_to_rotation(q[3:7]).T @ v0  # body-frame velocity of a pure translation at v0 (W)
        plant.reset(q, v)
        data = robot.model.createData()
        m = plant.total_mass_kg

        def momentum_and_link_velocities():
            qq, vv = plant.true_state()
            pin.centerOfMass(robot.model, data, qq, vv)
            pin.forwardKinematics(robot.model, data, qq, vv)
            v_links = [data.oMi[j].rotation @ (data.v[j].linear + np.cross(data.v[j].angular, robot.model.inertias[j].lever))
                       for j in joints]
            return m * np.array(data.vcom[0]), np.sum(v_links, axis=0)

        h0, v_sum = momentum_and_link_velocities()
        expected = np.zeros(3)
        for _ in range(n_steps):
            expected += plant.control_dt * (m * np.array([0.0, 0.0, -9.81]) - (c * v_sum if dragged else 0.0))
            plant.step(np.zeros(robot.nu))
            h, v_sum = momentum_and_link_velocities()
        assert np.allclose(h - h0, expected, rtol=1e-2, atol=1e-3)
        if dragged:  # the drag is felt: far from gravity alone
            assert np.linalg.norm(h - h0 - m * np.array([0.0, 0.0, -9.81]) * n_steps * plant.control_dt) > 1.0


def test_payload_adds_its_mass_and_torques_saturate(robot):
    plant = make_plant(robot, "drake", payloads=[Payload(10.0, robot.links["left_hand"])])
    assert plant.total_mass_kg == pytest.approx(pin.computeTotalMass(robot.model) + 10.0, rel=1e-9)
    tau = np.asarray(robot.torque_upper) * 3.0
    tau[0] = 0.5 * robot.torque_lower[0]
    plant.step(tau)
    applied = plant.plant.get_actuation_input_port().Eval(plant.plant_context)
    assert np.allclose(applied[1:], robot.torque_upper[1:]) and applied[0] == pytest.approx(tau[0])
    assert plant.last_saturated[1:].all() and not plant.last_saturated[0]
    with pytest.raises(ValueError, match="non-finite"):
        plant.step(np.full(robot.nu, np.nan))


def test_stands_with_the_feet_carrying_the_weight(robot):
    plant = make_plant(robot, "drake")
    plant.reset(robot.q_nominal)
    ctrl = StandingController(robot)
    out = run_loop(plant, robot, ctrl, 1.5, scenario="stand")
    assert not out.fell
    fc = plant.foot_contacts()
    assert fc["left"].in_contact and fc["right"].in_contact
    weight = plant.total_mass_kg * 9.81
    assert fc["left"].normal_force_N + fc["right"].normal_force_N == pytest.approx(weight, rel=0.05)
    assert np.linalg.norm(plant.com_W()[:2] - ctrl.ctrl.zmp_target) < 0.02


def test_walks_six_steps_in_drake(robot):
    m = run_scenario("walk", ScenarioOptions(robot=robot.name, steps=6, sim="drake")).metrics
    assert m.simulator == "drake"
    assert not m.fell
    assert m.steps_completed == m.steps_planned == 6
    assert m.goal_error_m < 0.05
    assert m.torque_limit_violations == 0


def test_state_map_rejects_a_model_without_the_robots_joints():
    robot = Robot.load("atlas")
    plant = make_plant(robot, "drake")
    other = Robot.load("talos")
    with pytest.raises(ValueError, match="missing from the Drake model"):
        DrakeStateMap(other.model, plant.plant, plant.instance, robot.root_link)


@pytest.mark.parametrize("options", [{"model": "hydroelastic"}, {"approximation": "tamsi"}], ids=["hydroelastic", "tamsi"])
def test_contact_options_carry_the_weight_standing(options):
    """The optional contact models: compliant hydroelastic foot boxes (SAP), and TAMSI with the point contacts."""
    robot = Robot.load("atlas")
    plant = make_plant(robot, "drake", contact=DrakeContactOptions(**options))
    plant.reset(robot.q_nominal)
    out = run_loop(plant, robot, StandingController(robot), 0.5, scenario="stand")
    fc = plant.foot_contacts()
    assert not out.fell and fc["left"].in_contact and fc["right"].in_contact
    assert fc["left"].normal_force_N + fc["right"].normal_force_N == pytest.approx(plant.total_mass_kg * 9.81, rel=0.02)
    cop = plant.cop_W()
    feet = robot.contact_points_world(robot.q_nominal)
    pts = np.vstack([feet["left"], feet["right"]])
    assert pts[:, 0].min() < cop[0] < pts[:, 0].max() and pts[:, 1].min() < cop[1] < pts[:, 1].max()


def test_bad_contact_option_is_named():
    with pytest.raises(ValueError, match="DrakeContactOptions.model"):
        DrakeContactOptions(model="soft")
    with pytest.raises(ValueError, match="DrakeContactOptions.point_stiffness_N_per_m"):
        DrakeContactOptions(point_stiffness_N_per_m=-1.0)
