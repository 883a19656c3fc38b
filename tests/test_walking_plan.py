"""Walking plan: ZMP in the stance polygon, posture table consistent with feet/COM targets, stairs in 3-D."""


import numpy as np
import pinocchio as pin
import pytest

from locoqp.planning.footsteps import Side
from locoqp.planning.posture_ik import PostureIk
from locoqp.planning.walking_plan import WalkingPlan
from locoqp.robots import Robot

from test_posture_ik import qp_solver, sole_pose_oracle


def stairs(x, y):
    """Two 0.1 m steps, 0.3 m treads, first edge at x = 0.4."""
    return 0.1 * np.clip(np.floor((np.asarray(x, dtype=float) - 0.4) / 0.3) + 1, 0, 2)


@pytest.fixture(scope="module")
def talos():
    robot = Robot.load("talos")
    return robot, PostureIk.from_robot(robot, qp_solver=qp_solver())


@pytest.fixture(scope="module")
def flat_plan(talos):
    robot, ik = talos
    return robot, WalkingPlan.from_goal(robot, (0.9, 0.1, 0.3), ik=ik)


@pytest.fixture(scope="module")
def stairs_plan(talos):
    robot, ik = talos
    return robot, WalkingPlan.from_goal(robot, (1.2, 0.0, 0.0), height_fn=stairs, ik=ik)


def inside_convex(p, poly, margin=0.0):
    """p strictly inside the counter-clockwise convex polygon poly (n, 2) by at least margin."""
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        e = b - a
        cross = e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])
        if cross / np.linalg.norm(e) < margin:
            return False
    return True


def ccw(pts):
    c = pts.mean(axis=0)
    return pts[np.argsort(np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))]


@pytest.mark.parametrize("which", ["flat_plan", "stairs_plan"])
def test_zmp_reference_stays_inside_the_stance_foot_in_single_support(which, request):
    robot, wp = request.getfixturevalue(which)
    poly = np.array(wp.footsteps.limits.foot_polygon)
    n_ss = 0
    for t in np.arange(wp.t_start_s, wp.t_end_s, 0.01):
        s = wp.sample(t)
        if len(s.contacts) != 1:
            continue
        n_ss += 1
        foot = s.stance[s.contacts[0]]
        corners = ccw(foot.polygon_world(poly)[:, :2])
        assert inside_convex(s.zmp[:2], corners, margin=0.02), f"ZMP reference outside the stance foot at t = {t}"
        assert s.zmp[2] == pytest.approx(foot.position[2])  # 3-D: the ZMP plane is the stance foot's
    assert n_ss > 100


@pytest.mark.parametrize("which", ["flat_plan", "stairs_plan", "atlas_climb_plan"])
def test_posture_table_reaches_feet_and_com_at_grid_points(which, request):
    robot, wp = request.getfixturevalue(which)
    m, d = robot.model, robot.model.createData()
    for i in range(0, len(wp.grid_t), 7):
        t = wp.grid_t[i]
        s = wp.sample(t)
        q = s.q_des
        assert np.allclose(q, wp.q_table[i])
        for side in (Side.LEFT, Side.RIGHT):
            p, R = sole_pose_oracle(robot, q, side.value)
            if side is s.toe_off_side:
                target_p, target_R = s.toe_off.position, s.toe_off.rotation
            elif side in s.contacts:
                target_p, target_R = s.stance[side].position, s.stance[side].rotation
            else:
                target_p, target_R = s.swing.position, s.swing.rotation
            assert np.max(np.abs(p - target_p)) < 1e-4
            assert np.linalg.norm(pin.log3(R.T @ target_R)) < 1e-4
        com = pin.centerOfMass(m, d, q)
        assert np.max(np.abs(com - s.com)) < 1e-4
        # the IK table is within the limits exactly; the sample (interpolated on the manifold) to rounding
        qt = wp.q_table[i][robot.actuated_q_indices]
        assert np.all(qt >= robot.q_lower) and np.all(qt <= robot.q_upper)
        qj = q[robot.actuated_q_indices]
        bad = np.flatnonzero((qj < robot.q_lower - 1e-12) | (qj > robot.q_upper + 1e-12))
        assert bad.size == 0, [(robot.actuated_joint_names[j], qj[j], robot.q_lower[j], robot.q_upper[j]) for j in bad]


def test_v_des_and_a_des_match_differences_of_q_des(flat_plan):
    robot, wp = flat_plan
    m = robot.model
    h = 1e-3
    ts = np.arange(wp.t_start_s + 0.5, wp.t_end_s - 0.5, 0.137)
    errs_v, errs_a, scale_v, scale_a = [], [], [], []
    for t in ts:
        qm, _, _ = wp.posture(t - h)
        qp, _, _ = wp.posture(t + h)
        _, vm, _ = wp.posture(t - h)
        _, vp, _ = wp.posture(t + h)
        _, v, a = wp.posture(t)
        v_fd = pin.difference(m, qm, qp) / (2 * h)
        errs_v.append(np.max(np.abs(v_fd - v)))
        errs_a.append(np.max(np.abs((vp - vm) / (2 * h) - a)))
        scale_v.append(np.max(np.abs(v)))
        scale_a.append(np.max(np.abs(a)))
    assert max(errs_v) < 0.02 * max(max(scale_v), 0.1)
    assert max(errs_a) < 0.1 * max(max(scale_a), 1.0)


def test_sample_reports_planned_contacts_and_swing_targets(flat_plan):
    robot, wp = flat_plan
    fp = wp.footsteps
    st = fp.steps[1]
    mid = 0.5 * (st.t_liftoff_s + st.t_touchdown_s)
    s = wp.sample(mid)
    assert s.contacts == (st.side.other,) and s.swing_side is st.side
    assert np.allclose(s.swing.position, wp.swings[st.index].sample(mid).position)
    s = wp.sample(st.t_touchdown_s + 0.05)
    assert set(s.contacts) == {Side.LEFT, Side.RIGHT} and s.swing is None
    assert np.allclose(s.stance[st.side].position, st.position)
    # the nominal COM follows the ZMP plan
    assert np.allclose(s.com[:2], wp.zmp_plan.com(st.t_touchdown_s + 0.05))
    assert s.zmp_plan_time_s == pytest.approx(st.t_touchdown_s + 0.05)


def test_stairs_com_height_follows_the_support_height(stairs_plan):
    robot, wp = stairs_plan
    h = wp.com_height_m
    start = wp.sample(wp.t_start_s)
    end = wp.sample(wp.t_end_s)
    z_feet0 = 0.5 * (wp.footsteps.initial_left.position[2] + wp.footsteps.initial_right.position[2])
    assert start.com[2] == pytest.approx(h + z_feet0, abs=1e-9)
    assert end.com[2] == pytest.approx(h + 0.2, abs=1e-9)
    zs = np.array([wp.com_height_reference(t)[0] for t in np.arange(wp.t_start_s, wp.t_end_s, 0.01)])
    assert np.all(np.diff(zs) >= -2e-4)  # only going up (the nominal feet start 0.1 mm above z = 0)
    zdd = np.array([wp.com_height_reference(t)[2] for t in np.arange(wp.t_start_s, wp.t_end_s, 0.01)])
    assert np.max(np.abs(zdd)) < 1.0


def test_atlas_walk_plan_builds_and_reaches_targets():
    robot = Robot.load("atlas")
    ik = PostureIk.from_robot(robot, qp_solver=qp_solver())
    wp = WalkingPlan.from_goal(robot, (0.8, 0.0, 0.0), ik=ik)
    s = wp.sample(0.5 * (wp.footsteps.steps[0].t_liftoff_s + wp.footsteps.steps[0].t_touchdown_s))
    p, _ = sole_pose_oracle(robot, s.q_des, s.swing_side.value)
    assert np.max(np.abs(p - s.swing.position)) < 1e-3  # between grid points: interpolation
    # (the IK's speed, wp.ik_times_s, is a benchmark figure, not a test: no wall-clock assertion here)


@pytest.fixture(scope="module")
def atlas_climb_plan():
    from locoqp.simulation.terrain import Terrain

    robot = Robot.load("atlas")
    terrain = Terrain.stairs(start_x=0.3, n_steps=1, rise_m=0.1, run_m=0.3, landing_m=1.0, descend=False)
    ik = PostureIk.from_robot(robot, qp_solver=qp_solver())
    return robot, WalkingPlan.from_goal(robot, (0.7, 0.0, 0.0), height_fn=terrain.height, ik=ik)


def test_climbing_plans_a_toe_off_for_the_foot_leaving_the_lower_tread_only(atlas_climb_plan):
    robot, wp = atlas_climb_plan
    fp, L = wp.footsteps, wp.footsteps.limits
    assert L.toe_off_pitch_rad > 0
    climbing = [s.index for s in fp.steps
                if fp.foot_pose_at(s.side.other, s.t_liftoff_s).position[2] - s.start.position[2] > 0.05]
    assert len(climbing) == 1 and sorted(wp.toe_offs) == climbing
    toe = wp.toe_offs[climbing[0]]
    assert toe.t_end_s == fp.steps[climbing[0]].t_liftoff_s
    assert toe.t_end_s - toe.t_begin_s == pytest.approx(min(L.toe_off_duration_s, L.double_support_s))
    assert wp.sample(toe.t_begin_s - 0.01).toe_off_side is None
    assert wp.sample(0.5 * (toe.t_begin_s + toe.t_end_s)).toe_off_side is toe.side
    assert wp.sample(toe.t_end_s + 0.01).toe_off_side is None


def test_toe_off_posture_pivots_the_foot_about_its_fixed_toe_line(atlas_climb_plan):
    """Along the posture table the trailing sole's toe corners stay on the tread while its heel rises to
    (toe - heel) sin(pitch) at lift-off, and the step's swing starts from that pitched pose."""
    robot, wp = atlas_climb_plan
    (index, toe), = wp.toe_offs.items()
    side = toe.side.value
    poly = np.asarray(wp.footsteps.limits.foot_polygon)
    front = poly[poly[:, 0] >= poly[:, 0].max() - 1e-9]
    back = poly[poly[:, 0] <= poly[:, 0].min() + 1e-9]
    R0, p0 = toe.start.rotation, toe.start.position
    toe_W = [p0 + R0 @ np.array([x, y, 0.0]) for x, y in front]
    checked = 0
    for i, t in enumerate(wp.grid_t):
        if not toe.t_begin_s <= t <= toe.t_end_s:
            continue
        p, R = sole_pose_oracle(robot, wp.q_table[i], side)
        for (x, y), pw in zip(front, toe_W):
            assert np.max(np.abs(p + R @ np.array([x, y, 0.0]) - pw)) < 2e-4
        checked += 1
    assert checked >= 20
    p, R = sole_pose_oracle(robot, wp.posture(toe.t_end_s)[0], side)
    heel_rise = (p + R @ np.array([back[0, 0], back[0, 1], 0.0]))[2] - p0[2]
    assert heel_rise == pytest.approx((front[0, 0] - back[0, 0]) * np.sin(toe.pitch_rad), abs=1e-3)
    swing0 = wp.swings[index].sample(toe.t_end_s)
    end = toe.sample(toe.t_end_s)
    assert np.allclose(swing0.position, end.position, atol=1e-9) and np.allclose(swing0.rotation, end.rotation, atol=1e-9)


def test_toe_off_velocity_and_acceleration_are_the_derivatives_of_its_pose(atlas_climb_plan):
    _, wp = atlas_climb_plan
    (toe,) = wp.toe_offs.values()
    h = 1e-5
    for t in np.linspace(toe.t_begin_s + 0.01, toe.t_end_s - 0.01, 7):
        a, b, c = toe.sample(t - h), toe.sample(t), toe.sample(t + h)
        assert np.allclose((c.position - a.position) / (2 * h), b.velocity, atol=1e-6)
        assert np.allclose((c.velocity - a.velocity) / (2 * h), b.acceleration, atol=1e-4)
        assert np.allclose(pin.log3(a.rotation.T @ c.rotation) / (2 * h), b.rotation.T @ b.angular_velocity, atol=1e-6)
        assert np.allclose((c.angular_velocity - a.angular_velocity) / (2 * h), b.angular_acceleration, atol=1e-4)
