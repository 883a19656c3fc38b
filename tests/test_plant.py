"""The MuJoCo plant against Pinocchio (an independent implementation of the same URDF) and physics."""

import numpy as np
import pinocchio as pin
import pytest
from plant_checks import assert_com_and_mass_matrix_match_pinocchio, assert_state_round_trips, random_state

from locoqp.robots import Robot
from locoqp.simulation import Drag, Payload, Plant, Push, StateNoise
from locoqp.simulation.plant import full_mass_matrix

G = 9.81


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot(request):
    return Robot.load(request.param)


@pytest.fixture(scope="module")
def plant(robot):
    return Plant(robot, visual_meshes=False)


def test_state_conversion_round_trips(robot, plant):
    assert_state_round_trips(robot, plant, np.random.default_rng(1), 5)


def test_mass_com_and_mass_matrix_agree_with_pinocchio(robot, plant):
    assert plant.total_mass_kg == pytest.approx(robot.mass_kg, rel=1e-9)
    assert_com_and_mass_matrix_match_pinocchio(robot, plant, np.random.default_rng(2), 4)


def test_kinetic_energy_and_com_velocity_agree(robot, plant):
    """Checks the velocity convention itself (world vs local linear velocity) through physical quantities."""
    import mujoco

    rng = np.random.default_rng(3)
    d = robot.model.createData()
    for _ in range(3):
        q, v = random_state(robot, rng)
        plant.reset(q, v)
        mujoco.mj_forward(plant.model, plant.data)
        mujoco.mj_subtreeVel(plant.model, plant.data)
        pin.centerOfMass(robot.model, d, q, v)
        np.testing.assert_allclose(plant.data.subtree_linvel[plant.root_body_id], d.vcom[0], atol=1e-9)
        M = pin.crba(robot.model, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        qvel = plant.data.qvel
        M_mj = full_mass_matrix(plant.model, plant.data)
        assert 0.5 * qvel @ M_mj @ qvel == pytest.approx(0.5 * v @ M @ v, rel=1e-9)


def test_forward_dynamics_with_named_actuator_map_agrees_with_aba(robot, plant):
    """tau in the robot's actuated order reaches the right MuJoCo joints: MuJoCo's acceleration equals
    Pinocchio's ABA (robot in the air, at rest, random torques within limits)."""
    import mujoco

    rng = np.random.default_rng(4)
    d = robot.model.createData()
    plant.model.dof_frictionloss[:] = 0.0  # URDF joint friction: a MuJoCo constraint that ABA does not have
    for _ in range(3):
        q, _ = random_state(robot, rng, height=3.0)
        plant.reset(q, np.zeros(robot.nv))
        tau = rng.uniform(robot.torque_lower, robot.torque_upper) * 0.5
        plant.data.ctrl[plant.actuator_ids] = tau
        mujoco.mj_forward(plant.model, plant.data)
        assert plant.data.ncon == 0
        tau_full = np.zeros(robot.nv)
        tau_full[robot.actuated_v_indices] = tau
        a_pin = pin.aba(robot.model, d, q, np.zeros(robot.nv), tau_full)
        T = plant.map.velocity_map(q)  # with v = 0: qacc = T a
        np.testing.assert_allclose(plant.data.qacc, T @ a_pin, rtol=1e-6, atol=1e-6 * np.abs(a_pin).max())


def test_foot_contact_geoms_sit_on_the_config_contact_points(robot, plant):
    rng = np.random.default_rng(5)
    q, v = random_state(robot, rng)
    plant.reset(q, v)
    P = robot.contact_points_world(q)
    r = plant.model.geom_size[plant.foot_geom_ids["left"][0], 0]
    for side in ("left", "right"):
        fid = robot.feet[side].frame_id
        d = robot.model.createData()
        pin.framesForwardKinematics(robot.model, d, q)
        z_F = d.oMf[fid].rotation[:, 2]
        centers = plant.data.geom_xpos[plant.foot_geom_ids[side]]
        np.testing.assert_allclose(centers - r * z_F, P[side], atol=1e-9)


def stand_pd(plant, robot, seconds, record=None):
    kp, kd = robot.pd_gains()
    qn = robot.q_nominal[robot.actuated_q_indices]
    for _ in range(int(round(seconds / plant.control_dt))):
        q, v = plant.state()
        plant.step(kp * (qn - q[robot.actuated_q_indices]) - kd * v[robot.actuated_v_indices])
        if record is not None:
            record(plant)


def test_drop_from_2cm_lands_on_the_feet_and_stays_bounded(robot):
    plant = Plant(robot, visual_meshes=False)  # body geoms collide with the ground, so a fall would show
    plant.reset(height_offset_m=0.02)
    z0 = robot.q_nominal[2]
    worst = {"non_foot": 0.0, "z_dev": 0.0, "tilt": 0.0}

    def record(p):
        q, _ = p.true_state()
        worst["non_foot"] = max(worst["non_foot"], p.non_foot_contact_force_N())
        worst["z_dev"] = max(worst["z_dev"], abs(q[2] - z0))
        worst["tilt"] = max(worst["tilt"], 2 * np.arccos(min(1.0, abs(q[6]))))

    stand_pd(plant, robot, 1.0, record)
    q, v = plant.true_state()
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
    assert worst["non_foot"] == 0.0
    assert worst["z_dev"] < 0.05
    assert worst["tilt"] < 0.1
    fc = plant.foot_contacts()
    assert fc["left"].in_contact and fc["right"].in_contact
    total = fc["left"].normal_force_N + fc["right"].normal_force_N
    assert total == pytest.approx(robot.mass_kg * G, rel=0.1)
    assert np.abs(v).max() < 2.0


def test_cop_lies_in_the_support_polygon_under_the_com_when_standing(robot):
    plant = Plant(robot, visual_meshes=False)
    plant.reset()
    stand_pd(plant, robot, 0.3)
    cop = plant.cop_W()
    com = plant.com_W()
    q, _ = plant.true_state()
    P = robot.contact_points_world(q)
    xy = np.vstack([P["left"][:, :2], P["right"][:, :2]])
    assert xy[:, 0].min() <= cop[0] <= xy[:, 0].max() and xy[:, 1].min() <= cop[1] <= xy[:, 1].max()
    assert abs(cop[2]) < 0.01
    # quasi-static: the COP is near the ground projection of the COM (up to the COM acceleration's share)
    assert np.linalg.norm(cop[:2] - com[:2]) < 0.05


def test_push_in_the_air_changes_com_velocity_by_impulse_over_mass():
    robot = Robot.load("atlas")
    F, T = np.array([300.0, -150.0, 0.0]), 0.1
    plant = Plant(robot, visual_meshes=False, disturbances=[Push(tuple(F), "utorso", 0.0, T, point_m=(0.1, 0.0, 0.4))])
    q = robot.q_nominal.copy()
    q[2] = 5.0
    plant.reset(q)
    for _ in range(150):
        plant.step(np.zeros(robot.nu))
    pin_d = robot.model.createData()
    qt, vt = plant.true_state()
    pin.centerOfMass(robot.model, pin_d, qt, vt)
    np.testing.assert_allclose(pin_d.vcom[0][:2], F[:2] * T / robot.mass_kg, rtol=0.02)


def test_payload_adds_its_weight_to_the_feet():
    robot = Robot.load("atlas")
    plant = Plant(robot, visual_meshes=False, payloads=[Payload(10.0, "utorso", offset_m=(-0.1, 0.0, 0.3))])
    assert plant.total_mass_kg == pytest.approx(robot.mass_kg + 10.0)
    plant.reset()
    stand_pd(plant, robot, 0.3)
    fc = plant.foot_contacts()
    assert fc["left"].normal_force_N + fc["right"].normal_force_N == pytest.approx((robot.mass_kg + 10.0) * G, rel=0.05)
    assert robot.model.nv == 34  # the controller's model is untouched


def test_mud_drag_opposes_link_velocities_only_below_its_height():
    """All links in mud (no gravity), moving at 1 m/s with joints held by PD. Checks: the first step's total
    drag is -c n v; linear momentum changes by exactly the applied drag impulse; the decay is close to the
    rigid-body prediction exp(-c n t / m) (links flex a little); no drag when the mud is below the robot."""
    robot = Robot.load("atlas")
    c, t = 20.0, 0.2
    links = tuple(f.name for f in robot.model.frames if f.type == pin.FrameType.BODY)
    q = robot.q_nominal.copy()
    q[2] = 5.0
    v = np.zeros(robot.nv)
    v[0] = 1.0
    d = robot.model.createData()
    kp, kd = robot.pd_gains()
    qn = robot.q_nominal[robot.actuated_q_indices]
    vx = {}
    for below in (10.0, 1.0):  # mud deeper than the robot's height, then below its feet
        plant = Plant(robot, visual_meshes=False, disturbances=[Drag(links, c, below_height_m=below)])
        plant.model.opt.gravity[:] = 0.0
        plant.reset(q, v)
        impulse = np.zeros(3)
        for k in range(int(round(t / plant.dt_sim))):
            qs, vs = plant.state()
            plant.step(kp * (qn - qs[robot.actuated_q_indices]) - kd * vs[robot.actuated_v_indices])
            f = plant.data.xfrc_applied[:, :3].sum(axis=0)
            if k == 0 and below > 5:
                np.testing.assert_allclose(f, [-c * len(links), 0.0, 0.0], atol=1e-9)
            impulse += f * plant.dt_sim
        qt, vt = plant.true_state()
        pin.centerOfMass(robot.model, d, qt, vt)
        vx[below] = d.vcom[0][0]
        # (equal up to the time discretization: momentum depends on q, which moves within a step)
        dP = robot.mass_kg * (d.vcom[0] - [1.0, 0.0, 0.0])
        assert np.linalg.norm(dP - impulse) <= 1e-3 * max(np.linalg.norm(impulse), 1.0)
    assert vx[10.0] == pytest.approx(np.exp(-c * len(links) * t / robot.mass_kg), rel=0.1)
    assert vx[1.0] == pytest.approx(1.0, abs=1e-6)


def test_noisy_estimate_is_seeded_biased_and_truth_by_default():
    robot = Robot.load("atlas")
    plant = Plant(robot, visual_meshes=False)
    q_true, v_true = plant.true_state()
    q, v = plant.state()
    np.testing.assert_array_equal(q, q_true)
    noise = StateNoise(seed=7, joint_position_std=0.01, joint_velocity_std=0.1, joint_position_bias=0.02,
                       base_orientation_std=0.0, base_position_bias=(0.0, 0.0, 0.05))
    samples = []
    for _ in range(2):
        p = Plant(robot, visual_meshes=False, noise=noise)
        runs = []
        for _ in range(200):
            p.step(np.zeros(robot.nu))
            qm, _ = p.state()
            qt, _ = p.true_state()
            runs.append(qm - qt)
        samples.append(np.array(runs))
    np.testing.assert_array_equal(samples[0], samples[1])  # seeded
    err = samples[0]
    assert err[:, 7:].mean() == pytest.approx(0.02, abs=0.002)
    assert err[:, 7:].std() == pytest.approx(0.01, rel=0.1)
    assert err[:, 2].mean() == pytest.approx(0.05, abs=1e-9)


def test_bad_torques_raise():
    robot = Robot.load("atlas")
    plant = Plant(robot, visual_meshes=False)
    with pytest.raises(ValueError, match=r"tau must have shape \(28,\)"):
        plant.step(np.zeros(27))
    tau = np.zeros(28)
    tau[robot.actuated_joint_index("l_leg_kny")] = np.nan
    with pytest.raises(ValueError, match=r"non-finite torque for \['l_leg_kny'\]"):
        plant.step(tau)


def test_torques_saturate_at_the_asymmetric_limits():
    import mujoco

    robot = Robot.load("atlas")
    plant = Plant(robot, visual_meshes=False)
    i = robot.actuated_joint_index("l_leg_kny")
    tau = np.zeros(robot.nu)
    tau[i] = -1000.0
    plant.step(tau)
    assert plant.last_saturated[i] and plant.last_saturated.sum() == 1
    jid = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_JOINT, "l_leg_kny")
    assert plant.data.qfrc_actuator[plant.model.jnt_dofadr[jid]] == pytest.approx(-300.0)


@pytest.mark.parametrize("integrator", ["implicitfast", "rk4"])
def test_control_period_is_a_whole_number_of_sim_steps(integrator):
    robot = Robot.load("atlas")
    plant = Plant(robot, dt_sim=0.0005, control_dt=0.002, integrator=integrator, visual_meshes=False)
    assert plant.n_substeps == 4
    stand_pd(plant, robot, 0.1)
    assert plant.time == pytest.approx(0.1)
    q, _ = plant.true_state()
    assert abs(q[2] - robot.q_nominal[2]) < 0.02
    with pytest.raises(ValueError, match=r"control_dt .* must be a positive multiple of dt_sim"):
        Plant(robot, dt_sim=0.001, control_dt=0.0015, visual_meshes=False)


def test_unknown_disturbance_body_is_named():
    robot = Robot.load("atlas")
    with pytest.raises(ValueError, match=r"'l_wing' is not a link or frame of robot 'atlas'"):
        Plant(robot, visual_meshes=False, disturbances=[Push((1.0, 0.0, 0.0), "l_wing", 0.0, 0.1)])


def _static_vertical_residual_N(plant):
    """Weight minus the contacts' vertical support at the current pose at rest (MuJoCo's inverse dynamics)."""
    import mujoco

    m, d = plant.model, plant.data
    qpos, qvel = d.qpos.copy(), d.qvel.copy()
    d.qvel[:] = 0.0
    d.qacc[:] = 0.0
    mujoco.mj_inverse(m, d)
    r = float(d.qfrc_inverse[plant._root_dofadr + 2])
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    return r


@pytest.mark.parametrize("lift_m", [0.0, 0.003])
def test_reset_preloads_the_feet_so_that_they_carry_the_weight_at_rest(robot, lift_m):
    """Set down on the ground (or 3 mm above it), the robot is lowered to the contacts' static depth: at rest
    the feet carry the weight (the static vertical residual vanishes) and touch from the first step on.
    Without the preload the feet carry (almost) nothing at first, and nothing at all from 3 mm up."""
    weight = robot.mass_kg * G
    q = robot.q_nominal.copy()
    q[2] += lift_m
    raw = Plant(robot, visual_meshes=False)
    raw.reset(q, preload=False)
    assert _static_vertical_residual_N(raw) > 0.8 * weight
    plant = Plant(robot, visual_meshes=False)
    plant.reset(q, preload=True)
    assert abs(_static_vertical_residual_N(plant)) < 0.01 * weight
    assert -lift_m - 0.002 < plant.true_state()[0][2] - q[2] < 0.0
    stand_pd(plant, robot, 0.001)
    stand_pd(raw, robot, 0.001)
    fc = plant.foot_contacts()
    assert fc["left"].in_contact and fc["right"].in_contact
    if lift_m > 0:
        assert not raw.foot_contacts()["left"].in_contact and not raw.foot_contacts()["right"].in_contact


def test_reset_leaves_a_robot_in_the_air_or_with_a_height_offset_where_it_was_put(robot):
    plant = Plant(robot, visual_meshes=False)
    plant.reset(height_offset_m=0.02, preload=True)
    assert plant.true_state()[0][2] == pytest.approx(robot.q_nominal[2] + 0.02, abs=1e-12)
    q = robot.q_nominal.copy()
    q[2] += 0.05
    plant.reset(q, preload=True)
    assert plant.true_state()[0][2] == pytest.approx(q[2], abs=1e-12)
