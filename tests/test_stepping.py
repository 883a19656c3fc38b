"""The capture-point stepper's maths (cpp/include/locoqp/planning/capture_point_stepper.hpp) against independent
oracles: the LIP integrated numerically, scipy's convex hull, brute-force distances, and the step limits written
out again here. Cheap: no simulation."""

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from locoqp import _planning as P

G, Z = 9.81, 0.9
OMEGA = math.sqrt(G / Z)


def params(**kw):
    p = P.CapturePointStepperParams()
    p.gravity_mps2, p.com_height_m = G, Z
    p.max_step_length_m, p.max_step_back_m = 0.3, 0.3
    p.min_step_width_m, p.max_step_width_m, p.max_step_reach_m = 0.16, 0.35, 0.46
    p.foot_half_length_m, p.foot_half_width_m = 0.1, 0.065
    for k, v in kw.items():
        setattr(p, k, v)
    return p


def lip_rollout(c0, cd0, zmp, T, n=4000):
    """The LIP c_ddot = omega^2 (c - p) integrated by RK4 in n steps (an oracle independent of the closed form)."""
    x = np.concatenate([c0, cd0]).astype(float)
    dt = T / n

    def f(x):
        return np.concatenate([x[2:], OMEGA**2 * (x[:2] - zmp)])

    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:2], x[2:]


def dcm_rollout(xi0, zmp0, zmp1, T, n=4000):
    """xi_dot = omega (xi - p(t)), p going linearly from zmp0 to zmp1 over T, integrated by RK4 (an oracle)."""
    xi, dt = np.asarray(xi0, dtype=float), T / n
    zmp0, zmp1 = np.asarray(zmp0, dtype=float), np.asarray(zmp1, dtype=float)

    def f(t, x):
        return OMEGA * (x - (zmp0 + (zmp1 - zmp0) * t / T))

    for i in range(n):
        t = i * dt
        k1 = f(t, xi)
        k2 = f(t + 0.5 * dt, xi + 0.5 * dt * k1)
        k3 = f(t + 0.5 * dt, xi + 0.5 * dt * k2)
        k4 = f(t + dt, xi + dt * k3)
        xi = xi + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return xi


def test_the_capture_point_under_a_zmp_ramp_matches_the_integrated_dcm():
    rng = np.random.default_rng(4)
    for _ in range(5):
        xi0, p0, p1 = rng.normal(0, 0.1, 2), rng.normal(0, 0.1, 2), rng.normal(0, 0.1, 2)
        T = float(rng.uniform(0.05, 0.4))
        np.testing.assert_allclose(P.predict_capture_point_ramp(xi0, p0, p1, OMEGA, T), dcm_rollout(xi0, p0, p1, T),
                                   atol=1e-9)
        # a ramp that does not move is the ZMP held
        np.testing.assert_allclose(P.predict_capture_point_ramp(xi0, p0, p0, OMEGA, T),
                                   P.predict_capture_point(xi0, p0, OMEGA, T), atol=1e-12)
        # negative control: the ZMP held at either end misses the integrated DCM (the check tells them apart)
        for held in (p0, p1):
            assert np.linalg.norm(P.predict_capture_point(xi0, held, OMEGA, T) - dcm_rollout(xi0, p0, p1, T)) > 1e-4


def test_capture_point_is_com_plus_velocity_over_omega():
    c, cd = np.array([0.1, -0.2]), np.array([0.5, 0.3])
    omega = P.lip_omega(G, Z)
    assert omega == pytest.approx(OMEGA)
    np.testing.assert_allclose(P.capture_point(c, cd, omega), c + cd / OMEGA)


def test_predicted_capture_point_matches_the_integrated_lip():
    rng = np.random.default_rng(0)
    for _ in range(5):
        c0, cd0, zmp = rng.normal(0, 0.1, 2), rng.normal(0, 0.4, 2), rng.normal(0, 0.05, 2)
        T = float(rng.uniform(0.1, 0.6))
        c1, cd1 = lip_rollout(c0, cd0, zmp, T)
        xi0 = P.capture_point(c0, cd0, OMEGA)
        np.testing.assert_allclose(P.predict_capture_point(xi0, zmp, OMEGA, T), c1 + cd1 / OMEGA, atol=1e-7)


def test_a_capture_point_on_the_zmp_stays_there_and_the_com_converges_to_it():
    c0, zmp = np.array([0.0, 0.0]), np.array([0.1, 0.05])
    cd0 = (zmp - c0) * OMEGA  # xi = zmp: the captured state
    c1, cd1 = lip_rollout(c0, cd0, zmp, 2.0, n=20000)
    np.testing.assert_allclose(c1 + cd1 / OMEGA, zmp, atol=1e-6)
    assert np.linalg.norm(c1 - zmp) < 0.01 * np.linalg.norm(c0 - zmp)


def brute_signed_distance(hull_pts, x):
    """> 0 inside (distance to the nearest edge), < 0 outside (distance to the polygon), by brute force."""
    h = ConvexHull(hull_pts)
    v = hull_pts[h.vertices]
    d_edges = []
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        e = b - a
        s = np.clip(np.dot(x - a, e) / np.dot(e, e), 0, 1)
        d_edges.append(np.linalg.norm(x - (a + s * e)))
    inside = np.all(h.equations[:, :2] @ x + h.equations[:, 2] <= 0)
    return min(d_edges) if inside else -min(d_edges)


def test_hull_and_signed_distance_match_scipy_and_brute_force():
    rng = np.random.default_rng(1)
    for _ in range(10):
        pts = rng.normal(0, 0.1, (12, 2))
        mine = P.convex_hull(pts)
        ref = pts[ConvexHull(pts).vertices]
        assert sorted(map(tuple, np.round(mine, 12))) == sorted(map(tuple, np.round(ref, 12)))
        area = 0.5 * np.sum(mine[:, 0] * np.roll(mine[:, 1], -1) - np.roll(mine[:, 0], -1) * mine[:, 1])
        assert area > 0  # counter-clockwise
        for x in rng.normal(0, 0.15, (20, 2)):
            assert P.hull_signed_distance(pts, x) == pytest.approx(brute_signed_distance(pts, x), abs=1e-12)


def in_stance_frame(p, stance, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    d = np.asarray(p) - np.asarray(stance)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def within_limits(local, swing_side, p, tol=1e-9):
    """The step limits of the stepper, written out: forward/back, width towards the swing side (no crossing), reach."""
    sign = 1.0 if swing_side == 0 else -1.0
    return (-p.max_step_back_m - tol <= local[0] <= p.max_step_length_m + tol
            and p.min_step_width_m - tol <= sign * local[1] <= p.max_step_width_m + tol
            and np.hypot(*local) <= p.max_step_reach_m + tol)


def test_placements_are_clamped_to_the_step_limits_without_leg_crossing():
    p = params()
    stepper = P.CapturePointStepper(p)
    rng = np.random.default_rng(2)
    crossing_desired = 0
    for _ in range(300):
        stance, yaw = rng.normal(0, 0.2, 2), float(rng.uniform(-1, 1))
        side = int(rng.integers(0, 2))
        desired = stance + rng.normal(0, 0.4, 2)
        out = stepper.clamp_placement(desired, stance, yaw, side)
        assert within_limits(in_stance_frame(out, stance, yaw), side, p)
        # a placement already within the limits is kept as it is
        if within_limits(in_stance_frame(desired, stance, yaw), side, p):
            np.testing.assert_allclose(out, desired, atol=1e-12)
        # negative control: the unclamped placements include leg crossings, which the check flags
        if not within_limits(in_stance_frame(desired, stance, yaw), side, p):
            crossing_desired += 1
    assert crossing_desired > 50


def test_a_small_push_is_captured_by_a_step_beyond_the_predicted_capture_point():
    p = params(weight_shift_ramp=True)
    stepper = P.CapturePointStepper(p)
    left, right = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    xi = np.array([0.12, 0.0])  # forward, out of the feet (their front edge is at x = 0.1)
    d = stepper.choose_step(xi, np.zeros(2), left, 0.0, right, 0.0)
    assert d.capturable and d.capture_margin_m >= 0
    stance = right if d.swing_side == 0 else left
    assert p.min_swing_s - 1e-12 <= d.swing_s <= p.max_swing_s + 1e-12
    # the LIP: the weight shift (the ZMP from r0 to the planned swing ZMP z_s), then the swing about the predicted one
    xi_lo = dcm_rollout(xi, d.zmp_shift_W, d.zmp_swing_W, d.shift_s)
    np.testing.assert_allclose(d.xi_touchdown_W, P.predict_capture_point(xi_lo, d.zmp_predicted_W, stepper.omega,
                                                                         d.swing_s))
    # weight_shift_ramp = False (the default): r0 held over the weight shift, a DCM at lift-off the ramp's oracle misses
    held = P.CapturePointStepper(params()).choose_step(xi, np.zeros(2), left, 0.0, right, 0.0)
    xi_lo_held = P.predict_capture_point(xi, held.zmp_shift_W, stepper.omega, held.shift_s)
    np.testing.assert_allclose(held.xi_touchdown_W, P.predict_capture_point(xi_lo_held, held.zmp_predicted_W,
                                                                            stepper.omega, held.swing_s))
    assert np.linalg.norm(xi_lo_held - xi_lo) > 1e-3
    u = (d.xi_touchdown_W - stance) / np.linalg.norm(d.xi_touchdown_W - stance)
    if d.clamp_m == 0:
        np.testing.assert_allclose(d.p_target_W, d.xi_touchdown_W + p.offset_m * u, atol=1e-12)
    assert within_limits(in_stance_frame(d.p_target_W, stance, 0.0), d.swing_side, p)
    assert d.p_target_W[0] > 0.1  # a step forward


def test_lateral_capture_points_never_make_the_legs_cross():
    p = params()
    stepper = P.CapturePointStepper(p)
    left, right = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    for y in np.linspace(-0.3, 0.3, 13):
        for x in (-0.15, 0.0, 0.15):
            d = stepper.choose_step(np.array([x, y]), np.zeros(2), left, 0.0, right, 0.0)
            stance = right if d.swing_side == 0 else left
            local = in_stance_frame(d.p_target_W, stance, 0.0)
            assert within_limits(local, d.swing_side, p)
            # the swing foot stays on its own side of the stance foot, at least the minimum width away
            assert (local[1] if d.swing_side == 0 else -local[1]) >= p.min_step_width_m - 1e-9


def test_a_capture_point_beyond_every_reachable_step_predicts_a_fall():
    stepper = P.CapturePointStepper(params())
    left, right = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    d = stepper.choose_step(np.array([1.5, 0.0]), np.zeros(2), left, 0.0, right, 0.0)
    assert not d.capturable and not d.capturable_in_two and d.capture_margin_m < 0 and d.clamp_m > 0


def test_a_step_in_flight_keeps_its_foot_and_its_remaining_time():
    stepper = P.CapturePointStepper(params())
    left, right = np.array([0.2, 0.1]), np.array([0.0, -0.1])
    d = stepper.choose_step(np.array([0.25, 0.05]), right, left, 0.0, right, 0.0, 0, 0.2, 0.3)
    assert d.swing_side == 0 and d.shift_s == 0.0 and 0.2 - 1e-12 <= d.swing_s <= 0.3 + 1e-12


def test_bad_stepper_settings_are_named():
    with pytest.raises(ValueError, match="min_step_width_m"):
        P.CapturePointStepper(params(min_step_width_m=-0.1))
    with pytest.raises(ValueError, match="max_swing_s"):
        P.CapturePointStepper(params(min_swing_s=0.5, max_swing_s=0.3))


def test_the_swing_foot_is_placed_no_further_than_its_speed_allows():
    """|p_target - p_swing_now| <= max_swing_speed_mps x T (the feet in a normal stance, so the step limits, a convex
    region holding the swing sole now, never push the pulled-back placement out again)."""
    left, right = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    rng = np.random.default_rng(3)
    xis = rng.uniform([-0.5, -0.5], [0.5, 0.5], (200, 2))
    slow = P.CapturePointStepper(params(max_swing_speed_mps=0.5))
    fast = P.CapturePointStepper(params(max_swing_speed_mps=5.0))
    bound, beyond_when_fast = 0, 0
    for xi in xis:
        d = slow.choose_step(xi, np.zeros(2), left, 0.0, right, 0.0)
        start = left if d.swing_side == 0 else right
        travel = np.linalg.norm(d.p_target_W - start)
        assert travel <= 0.5 * d.swing_s + 1e-9
        bound += travel > 0.5 * d.swing_s - 1e-6
        f = fast.choose_step(xi, np.zeros(2), left, 0.0, right, 0.0)
        # negative control: without the limit the same check fails on some of these pushes
        beyond_when_fast += np.linalg.norm(f.p_target_W - (left if f.swing_side == 0 else right)) > 0.5 * f.swing_s + 1e-6
    assert bound > 10 and beyond_when_fast > 10


def test_two_steps_capture_what_one_cannot_and_agree_with_a_second_step_chosen_from_the_first_touchdown():
    """capturable_in_two: the other foot steps from the first step's touch-down (weight_shift_s = 0 here, so the
    oracle is choose_step for a step of that foot in flight from the first target as stance)."""
    p = params(weight_shift_s=0.0)
    stepper = P.CapturePointStepper(p)
    left, right = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    only_two = 0
    for x in np.linspace(-0.6, 0.8, 57):
        for y in np.linspace(-0.4, 0.4, 17):
            d = stepper.choose_step(np.array([x, y]), np.zeros(2), left, 0.0, right, 0.0)
            assert d.capturable_in_two or not d.capturable  # one step capturing is two steps capturing
            if d.capturable:
                continue
            other = 1 - d.swing_side
            feet = [left, right]
            feet[d.swing_side] = d.p_target_W
            d2 = stepper.choose_step(d.xi_touchdown_W, d.zmp_swing_W, feet[0], 0.0, feet[1], 0.0, other,
                                     p.min_swing_s, p.max_swing_s)
            assert d.capturable_in_two == d2.capturable
            only_two += d.capturable_in_two
    assert only_two >= 2  # the two-step region is larger than the one-step one
    far = stepper.choose_step(np.array([1.5, 0.0]), np.zeros(2), left, 0.0, right, 0.0)
    assert not far.capturable and not far.capturable_in_two


def test_steps_to_capture_follows_the_chain_of_steps_chosen_from_each_touchdown():
    """steps_to_capture (N-step capturability, up to kMaxCaptureSteps = 3): the feet alternate, each step chosen from
    the touch-down of the one before (weight_shift_s = 0 here: the oracle is choose_step for that foot in flight from
    the previous target as stance). Three steps capture DCMs that two cannot; beyond every chain, 0 (a fall)."""
    p = params(weight_shift_s=0.0)
    stepper = P.CapturePointStepper(p)
    left, right = np.array([0.0, 0.1]), np.array([0.0, -0.1])
    counts = {0: 0, 1: 0, 2: 0, 3: 0}
    for x in np.linspace(-0.9, 1.1, 41):
        for y in np.linspace(-0.5, 0.5, 11):
            d = stepper.choose_step(np.array([x, y]), np.zeros(2), left, 0.0, right, 0.0)
            feet, prev, expected = [left, right], d, 1 if d.capturable else 0
            for n in (2, 3):
                if expected:
                    break
                feet[prev.swing_side] = prev.p_target_W
                nxt = stepper.choose_step(prev.xi_touchdown_W, prev.zmp_swing_W, feet[0], 0.0, feet[1], 0.0,
                                          1 - prev.swing_side, p.min_swing_s, p.max_swing_s)
                expected = n if nxt.capturable else 0
                prev = nxt
            assert d.steps_to_capture == expected
            assert d.capturable_in_two == (expected in (1, 2))
            counts[expected] += 1
    assert counts[3] >= 2 and counts[0] >= 2  # the three-step region is larger than the two-step one, and bounded


def test_the_touchdown_capture_point_is_predicted_with_the_zmp_ahead_of_the_heel_edge():
    """swing_zmp_heel_margin_m: the ZMP of the touch-down prediction sits that far ahead of the stance sole's heel edge
    (margin_m from its other edges), the planned swing ZMP stays at the edge (margin_m); pushed from the front, the
    step back then lands further back, beyond the DCM the inset ZMP lets run; pushed from the back nothing changes.
    The oracle: the sole rectangle written out again, nearest point by clamping in the sole frame (yawed feet)."""
    left, right, yaw = np.array([0.0, 0.1]), np.array([0.0, -0.1]), 0.3
    R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    left, right = R @ left, R @ right
    xi = R @ np.array([-0.1005, 0.01])  # just behind the heels (at -0.1 in the feet's frame)
    edge = P.CapturePointStepper(params()).choose_step(xi, np.zeros(2), left, yaw, right, yaw)
    inset = P.CapturePointStepper(params(swing_zmp_heel_margin_m=0.07))
    d = inset.choose_step(xi, np.zeros(2), left, yaw, right, yaw)
    stance = right if d.swing_side == 0 else left
    xi_lo = P.predict_capture_point(xi, d.zmp_shift_W, inset.omega, d.shift_s)  # r0 held (weight_shift_ramp off)
    p = params()

    def nearest_on_sole(x, heel):
        local = R.T @ (x - stance)
        lo, hi = [-(0.1 - heel), -(0.065 - p.margin_m)], [0.1 - p.margin_m, 0.065 - p.margin_m]
        return stance + R @ np.clip(local, lo, hi)

    xi_lo_held = P.predict_capture_point(xi, d.zmp_shift_W, inset.omega, d.shift_s)
    np.testing.assert_allclose(d.zmp_swing_W, nearest_on_sole(xi_lo_held, p.margin_m), atol=1e-12)
    np.testing.assert_allclose(d.zmp_predicted_W, nearest_on_sole(xi_lo_held, 0.07), atol=1e-12)
    np.testing.assert_allclose(d.xi_touchdown_W, P.predict_capture_point(xi_lo, d.zmp_predicted_W, inset.omega,
                                                                         d.swing_s), atol=1e-12)
    # negative control: at the default (margin_m) the predicted ZMP is the planned one
    np.testing.assert_allclose(edge.zmp_predicted_W, edge.zmp_swing_W, atol=1e-12)
    back = lambda dec: (R.T @ dec.p_target_W)[0]  # noqa: E731  (the step's x in the feet's frame)
    assert back(d) < back(edge) - 0.05
    # the same DCM mirrored ahead of the toes: the same step with and without the heel margin
    ahead = R @ np.array([0.1005, 0.01])
    np.testing.assert_allclose(inset.choose_step(ahead, np.zeros(2), left, yaw, right, yaw).p_target_W,
                               P.CapturePointStepper(params()).choose_step(ahead, np.zeros(2), left, yaw, right,
                                                                           yaw).p_target_W, atol=1e-12)
    # a DCM over the rear half of the stance sole: the inset moves the predicted ZMP ahead of it, unless
    # heel_inset_on_edge_only (the planned ZMP is not on the heel edge there)
    over = R @ np.array([-0.05, -0.05])
    d_over = inset.choose_step(over, np.zeros(2), left, yaw, right, yaw)
    assert np.linalg.norm(d_over.zmp_predicted_W - d_over.zmp_swing_W) > 1e-3
    only = P.CapturePointStepper(params(swing_zmp_heel_margin_m=0.07, heel_inset_on_edge_only=True))
    d_only = only.choose_step(over, np.zeros(2), left, yaw, right, yaw)
    np.testing.assert_allclose(d_only.zmp_predicted_W, d_only.zmp_swing_W, atol=1e-12)
    with pytest.raises(ValueError, match="swing_zmp_heel_margin_m"):
        P.CapturePointStepper(params(swing_zmp_heel_margin_m=-0.01))



@pytest.mark.parametrize("robot_name, dp_left", [("atlas", (-0.35, 0.02)), ("talos", (0.0, 0.3))])
def test_hold_posture_fitted_to_a_staggered_stance_puts_the_soles_and_com_where_asked(robot_name, dp_left):
    """fitHoldPosture (hold_posture.hpp) against Pinocchio's own forward kinematics: the left sole moved by dp_left
    (a step back, a wide step), the COM target the new soles' midpoint; the fitted posture has each sole within
    5 mm and 0.01 rad of its target and the COM within 2 mm of its own (the damping's pull towards q_ref leaves a
    few mm); q_ref itself (the nominal posture over that midpoint) misses the moved sole by half the step."""
    import pinocchio as pin

    from locoqp import _control
    from locoqp.robots import Robot
    from locoqp.robots.controllers import walking_controller

    robot = Robot.load(robot_name)
    model, data = robot.model, robot.model.createData()
    p_FS = [np.asarray(robot.feet[s].sole_center_F, dtype=float) for s in ("left", "right")]

    def soles_and_com(q):
        pin.framesForwardKinematics(model, data, q)
        com = pin.centerOfMass(model, data, q)
        X = [data.oMf[model.getFrameId(robot.feet[s].frame)] for s in ("left", "right")]
        return [x.translation + x.rotation @ p for x, p in zip(X, p_FS)], [x.rotation.copy() for x in X], com

    q0 = robot.q_nominal
    p0, R0, _ = soles_and_com(q0)
    target = [p0[0] + np.array([dp_left[0], dp_left[1], 0.0]), p0[1]]
    com_xy = 0.5 * (target[0] + target[1])[:2]
    q_ref = q0.copy()
    q_ref[:2] += 0.5 * np.asarray(dp_left)
    q, iterations, residual = _control.fit_hold_posture(walking_controller(robot).wbc.model, p_FS, target, R0, com_xy,
                                                        q_ref)
    p, R, com = soles_and_com(q)
    for side in range(2):
        assert np.linalg.norm(p[side] - target[side]) < 5e-3
        angle = np.linalg.norm(pin.log3(R0[side] @ R[side].T))
        assert angle < 1e-2
    assert np.linalg.norm(com[:2] - com_xy) < 2e-3
    assert residual < 1e-2 and iterations >= 1
    assert np.all(q[7:] >= model.lowerPositionLimit[7:] - 1e-9) and np.all(q[7:] <= model.upperPositionLimit[7:] + 1e-9)
    p_ref, _, _ = soles_and_com(q_ref)  # the negative control: the nominal posture does not reach the moved sole
    assert np.linalg.norm(p_ref[0] - target[0]) > 0.1
