"""Per-tick fast paths of walking agree with the straightforward computations they replace."""

import numpy as np
import pytest

from locoqp.planning.footsteps import Side
from locoqp.planning.posture_ik import PostureIk
from locoqp.planning.walking_plan import WalkingPlan
from locoqp.robots import Robot
from locoqp.scenarios.walking import FootContactSensor
from locoqp.simulation import Plant

from test_posture_ik import qp_solver


@pytest.fixture(scope="module")
def talos_plan():
    robot = Robot.load("talos")
    ik = PostureIk.from_robot(robot, qp_solver=qp_solver())
    return robot, WalkingPlan.from_goal(robot, (0.6, 0.1, 0.3), ik=ik)


def test_plan_step_and_stance_lookups_equal_the_footstep_plans_scan(talos_plan):
    _, wp = talos_plan
    fp = wp.footsteps
    edges = [t for s in fp.steps for t in (s.t_liftoff_s, s.t_touchdown_s)]
    ts = np.concatenate([np.linspace(wp.t_start_s - 0.1, wp.t_end_s + 0.1, 997), edges, np.nextafter(edges, -np.inf)])
    for t in ts:
        assert wp.step_in_flight(t) is fp.step_in_flight(t)
        for side in (Side.LEFT, Side.RIGHT):
            pose, R = wp.foot_pose_and_rotation(side, t)
            ref = fp.foot_pose_at(side, t)
            assert np.array_equal(pose.position, ref.position) and pose.yaw == ref.yaw
            assert np.array_equal(R, ref.rotation)


def test_lazy_sample_fields_equal_their_sources(talos_plan):
    _, wp = talos_plan
    step = wp.footsteps.steps[1]
    for t in (wp.t_start_s, 0.5 * (step.t_liftoff_s + step.t_touchdown_s), step.t_touchdown_s + 0.05, wp.t_end_s):
        s = wp.sample(t)
        in_flight = wp.footsteps.step_in_flight(t)
        assert s.contacts == tuple(x for x in (Side.LEFT, Side.RIGHT) if in_flight is None or in_flight.side is not x)
        if in_flight is None:
            assert s.swing is None and s.swing_side is None
        else:
            assert s.swing_side is in_flight.side
            assert np.array_equal(s.swing.position, wp.swings[in_flight.index].sample(t).position)
        zs = wp.zmp_plan.cpp.sample(s.zmp_plan_time_s)
        z, zd, zdd = wp.com_height_reference(t)
        assert np.array_equal(s.com, [zs.x_d[0], zs.x_d[1], z]) and np.array_equal(s.comdd, [zs.u_d[0], zs.u_d[1], zdd])
        assert np.array_equal(s.zmp, [zs.y_d[0], zs.y_d[1], wp.support_height(t)])
        q, v, a = wp.posture(t)
        assert np.array_equal(s.q_des, q) and np.array_equal(s.v_des, v) and np.array_equal(s.a_des, a)


def test_foot_contact_sensor_equals_the_plants_foot_normal_forces():
    robot = Robot.load("talos")
    plant = Plant(robot, visual_meshes=False)
    plant.reset(robot.q_nominal, preload=True)
    sensor = FootContactSensor(plant, 30.0)
    rng = np.random.default_rng(0)
    kp, kd = robot.pd_gains()
    qn = robot.q_nominal[robot.actuated_q_indices]
    seen = set()
    for k in range(600):  # a PD stance shaken by random torques: contacts come and go
        q, v = plant.state()
        tau = kp * (qn - q[robot.actuated_q_indices]) - kd * v[robot.actuated_v_indices] + rng.normal(0, 60, robot.nu)
        plant.step(tau)
        fc = plant.foot_contacts()
        ref = [fc["left"].normal_force_N, fc["right"].normal_force_N]
        got = sensor.normal_forces_N()
        assert got == pytest.approx(ref, rel=1e-12, abs=1e-9)
        seen.add(plant.data.ncon)
    assert max(seen) >= 4  # several contact points were exercised
