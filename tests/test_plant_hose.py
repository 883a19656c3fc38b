"""A dragged multi-link hose in the MuJoCo plant: the robot's state, mass matrix and COM stay Pinocchio's
(the hose is a separate kinematic tree pinned to the robot), the hose adds its mass, lies on the ground,
is dragged, and its ground contacts are not the robot's."""

import numpy as np
import pinocchio as pin
import pytest
from plant_checks import assert_com_and_mass_matrix_match_pinocchio, assert_state_round_trips

from locoqp.robots import Robot
from locoqp.simulation import Plant
from locoqp.simulation.disturbances import Hose

G = 9.81


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot(request):
    return Robot.load(request.param)


def make_hose(robot, **kw):
    args = dict(attach_link=robot.root_link, attach_offset_m=(-0.15, 0.0, 0.0), n_links=8, length_m=3.0,
                radius_m=0.02, total_mass_kg=6.0)
    args.update(kw)
    return Hose(**args)


@pytest.fixture(scope="module")
def plant(robot):
    return Plant(robot, visual_meshes=False, hoses=[make_hose(robot)])


@pytest.mark.parametrize("field, value", [("n_links", 0), ("n_links", 2.5), ("length_m", -1.0), ("radius_m", 0.0),
                                          ("radius_m", 0.3), ("total_mass_kg", float("nan")), ("friction", -0.1),
                                          ("joint_damping_Nms_per_rad", -1.0), ("attach_offset_m", (0.0, 1.0)),
                                          ("attach_link", "")])
def test_bad_hose_field_is_named(field, value):
    kw = dict(attach_link="pelvis")
    kw[field] = value
    with pytest.raises(ValueError, match=f"Hose.{field}"):
        Hose(**kw)


def test_hose_on_an_unknown_link_is_named():
    robot = Robot.load("atlas")
    with pytest.raises(ValueError, match="no_such_link"):
        Plant(robot, visual_meshes=False, hoses=[Hose("no_such_link")])


def test_hose_adds_its_degrees_of_freedom_and_mass_to_mujoco_only(robot, plant):
    n = 8
    assert plant.model.nv == robot.nv + 6 + 3 * (n - 1)
    assert plant.model.nq == robot.nq + 7 + 4 * (n - 1)
    assert plant.model.body_mass.sum() == pytest.approx(robot.mass_kg + 6.0, rel=1e-9)
    assert plant.hose_mass_kg == pytest.approx(6.0, rel=1e-12)
    assert plant.total_mass_kg == pytest.approx(robot.mass_kg, rel=1e-9)  # the robot's subtree alone


def test_state_conversion_round_trips_with_a_hose(robot, plant):
    assert_state_round_trips(robot, plant, np.random.default_rng(1), 4)


def test_robot_mass_matrix_and_com_agree_with_pinocchio_with_a_hose(robot, plant):
    assert_com_and_mass_matrix_match_pinocchio(robot, plant, np.random.default_rng(2), 3)


def test_hose_is_laid_out_from_its_anchor_behind_the_robot_onto_the_ground(robot, plant):
    hose = plant.hoses[0]
    q = robot.q_nominal.copy()
    yaw = 0.7
    q[3:7] = [0.0, 0.0, np.sin(0.5 * yaw), np.cos(0.5 * yaw)]
    plant.reset(q, preload=True)
    P = plant.hose_points_W()
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    plant_q, _ = plant.true_state()  # preloaded: the base is a few mm lower
    pin.framesForwardKinematics(robot.model, d, plant_q)
    X = d.oMf[robot.model.getFrameId(robot.root_link)]
    np.testing.assert_allclose(P[0], X.act(np.array(hose.attach_offset_m)), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(np.diff(P, axis=0), axis=1), hose.link_length_m, rtol=1e-9)
    back = -np.array([np.cos(yaw), np.sin(yaw)])
    along = (P[:, :2] - P[0, :2]) @ back
    assert np.all(np.diff(along) > 0)  # every link points backwards
    np.testing.assert_allclose((P[:, :2] - P[0, :2]) @ np.array([-back[1], back[0]]), 0.0, atol=1e-9)
    assert np.all(P[-4:, 2] == pytest.approx(hose.radius_m, abs=1e-9))  # the far part rests on the ground


def stand_pd(plant, robot, seconds):
    kp, kd = robot.pd_gains()
    qn = robot.q_nominal[robot.actuated_q_indices]
    for _ in range(int(round(seconds / plant.control_dt))):
        q, v = plant.state()
        plant.step(kp * (qn - q[robot.actuated_q_indices]) - kd * v[robot.actuated_v_indices])


def test_hose_ground_contacts_are_not_robot_contacts(robot):
    """Standing with the hose on the ground: MuJoCo has hose-terrain contacts that carry part of the hose's
    weight, the robot's contact queries do not see them, and feet + hose contacts carry robot + hose."""
    import mujoco

    plant = Plant(robot, visual_meshes=False, hoses=[make_hose(robot)])
    plant.reset(preload=True)
    stand_pd(plant, robot, 0.4)
    m, d = plant.model, plant.data
    hose_geoms = set(plant.hose_geom_ids.tolist())
    f = np.zeros(6)
    hose_normal, n_hose = 0.0, 0
    for i in range(d.ncon):
        c = d.contact[i]
        if c.geom1 in hose_geoms or c.geom2 in hose_geoms:
            mujoco.mj_contactForce(m, d, i, f)
            hose_normal += f[0]
            n_hose += 1
    assert n_hose >= 4 and hose_normal > 0.3 * 6.0 * G
    assert not any(g in hose_geoms or o in hose_geoms for g, o, *_ in plant.contacts())
    assert plant.non_foot_contact_force_N() == 0.0
    fc = plant.foot_contacts()
    feet = fc["left"].normal_force_N + fc["right"].normal_force_N
    assert robot.mass_kg * G < feet < (robot.mass_kg + 6.0) * G  # the robot carries the hose's hanging part
    assert feet + hose_normal == pytest.approx((robot.mass_kg + 6.0) * G, rel=0.03)


def test_hose_is_dragged_when_the_base_moves():
    """The robot's base is driven forward at 0.5 m/s (its state prescribed each tick, in the air): the pin holds
    and the hose's far end follows along the ground."""
    robot = Robot.load("talos")
    hose = make_hose(robot)
    plant = Plant(robot, visual_meshes=False, hoses=[hose])
    q = robot.q_nominal.copy()
    q[2] += 0.1  # feet off the ground
    plant.reset(q)
    far0 = plant.hose_points_W()[-1].copy()
    speed, T = 0.5, 1.5
    v = np.zeros(robot.nv)
    v[0] = speed  # base frame = world frame (upright, yaw 0)
    np.testing.assert_allclose(q[3:7], [0, 0, 0, 1], atol=1e-12)
    worst_gap = 0.0
    for k in range(int(round(T / plant.control_dt))):
        qk = q.copy()
        qk[0] += speed * k * plant.control_dt
        plant.map.q_pin_to_mj(qk, plant.data.qpos)
        plant.map.v_pin_to_mj(qk, v, plant.data.qvel)
        plant.step(np.zeros(robot.nu))
        P = plant.hose_points_W()
        anchor = plant.data.site_xpos[plant._hoses[0]["anchor"]]
        worst_gap = max(worst_gap, float(np.linalg.norm(P[0] - anchor)))
    far = plant.hose_points_W()[-1]
    assert worst_gap < 0.01  # the pin holds (soft constraint: a few mm)
    assert far[0] - far0[0] > speed * T - 0.3  # dragged nearly all the way (minus the hanging part lifting)
    assert abs(far[2] - hose.radius_m) < 0.01  # still on the ground


def test_short_hose_walk_does_not_fall():
    from locoqp.scenarios import SCENARIOS, ScenarioOptions, run_scenario

    assert SCENARIOS["hose"].hose_kg > 0
    res = run_scenario("hose", ScenarioOptions(robot="talos", steps=4))
    m = res.metrics.to_dict()
    assert not m["fell"]
    assert m["steps_completed"] == m["steps_planned"] == 4
    assert m["goal_error_m"] < 0.05


def test_hose_given_as_a_disturbance_is_refused_with_the_way_to_pass_it():
    robot = Robot.load("atlas")
    plant = Plant(robot, visual_meshes=False)
    with pytest.raises(ValueError, match="hoses="):
        plant.add_disturbance(Hose("pelvis"))
    with pytest.raises(ValueError, match="hoses: expected Hose"):
        Plant(robot, visual_meshes=False, hoses=["pelvis"])


def test_state_map_refuses_a_joint_in_the_robots_subtree_that_pinocchio_lacks():
    """Extra MuJoCo joints are fine in their own trees (a hose), not inside the robot."""
    import mujoco

    from locoqp.simulation import StateMap
    from locoqp.simulation.scene import FREE_JOINT, build_spec

    robot = Robot.load("atlas")
    spec, _ = build_spec(robot, visual_meshes=False, hoses=[make_hose(robot)])
    StateMap(robot.model, spec.compile(), FREE_JOINT)  # the hose's joints are outside the robot: accepted
    b = spec.body(robot.root_link).add_body()
    b.name = "extra_body"
    b.mass, b.inertia, b.explicitinertial = 1.0, [0.01, 0.01, 0.01], True
    j = b.add_joint()
    j.name = "extra_hinge"
    j.type = mujoco.mjtJoint.mjJNT_HINGE
    with pytest.raises(ValueError, match="extra_hinge"):
        StateMap(robot.model, spec.compile(), FREE_JOINT)


def test_hose_is_laid_out_on_the_terrain_surface():
    """Behind the robot a 10 cm box: the hose's link ends past its descent rest on whichever surface is below."""
    from locoqp.simulation import Box, Terrain

    robot = Robot.load("talos")
    terrain = Terrain(pieces=(Box(center=(-1.6, 0.0, 0.05), size=(1.0, 1.0, 0.1)),))
    hose = make_hose(robot)
    plant = Plant(robot, terrain=terrain, visual_meshes=False, hoses=[hose])
    plant.reset(preload=True)
    P = plant.hose_points_W()
    ground = np.array([float(terrain.height(x, y)) for x, y in P[:, :2]]) + hose.radius_m
    assert P[0, 2] > ground[0] + 0.5  # the pinned end is up at the pelvis
    on = P[4:]
    np.testing.assert_allclose(on[:, 2], ground[4:], atol=1e-9)
    assert np.any(ground[4:] > 0.1) and np.any(ground[4:] < 0.05)  # both surfaces are used
