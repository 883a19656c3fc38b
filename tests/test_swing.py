"""Swing-foot trajectories: C2, zero end velocity/acceleration, SO(3) interpolation, terrain clearance."""


import numpy as np
import pytest

from locoqp.planning.footsteps import FootPose
from locoqp.planning.swing import SwingTrajectory

POLY = np.array([(0.1, 0.065), (0.1, -0.065), (-0.1, -0.065), (-0.1, 0.065)])


def stair(x, y):
    """One 0.15 m stair with its edge at x = 0.28 (the step lands at x = 0.4, heel at 0.30)."""
    return np.where(np.asarray(x, dtype=float) >= 0.28, 0.15, 0.0)


def make(height_fn=None, end_z=0.0, yaw1=0.3, pitch1=0.0):
    a = FootPose("left", [0.0, 0.1, 0.0], yaw=-0.1)
    b = FootPose("left", [0.4, 0.15, end_z], yaw=yaw1, pitch=pitch1)
    return SwingTrajectory(a, b, 1.0, 1.8, height_fn, POLY, swing_height_m=0.05, clearance_m=0.03), a, b


def test_swing_is_C2_with_zero_velocity_and_acceleration_at_both_ends():
    sw, a, b = make(stair, end_z=0.15)
    h = 1e-5
    ts = np.linspace(1.0 + 2 * h, 1.8 - 2 * h, 97)
    p = lambda t: sw.positions(np.atleast_1d(t))[0]
    for t in ts:
        s = sw.sample(t)
        v_fd = (p(t + h) - p(t - h)) / (2 * h)
        a_fd = (sw.sample(t + h).velocity - sw.sample(t - h).velocity) / (2 * h)
        assert np.allclose(s.velocity, v_fd, atol=1e-6)
        assert np.allclose(s.acceleration, a_fd, atol=1e-4)
    for t in (1.0, 1.8, 0.5, 2.5):
        s = sw.sample(t)
        assert np.all(s.velocity == 0) and np.all(s.acceleration == 0) and np.all(s.angular_velocity == 0)
    # continuity of position, velocity, acceleration across lift-off and touch-down
    for t in (1.0, 1.8):
        lo, hi = sw.sample(t - 1e-7), sw.sample(t + 1e-7)
        assert np.allclose(lo.position, hi.position, atol=1e-9)
        assert np.allclose(lo.velocity, hi.velocity, atol=1e-5)
        assert np.allclose(lo.acceleration, hi.acceleration, atol=1e-2)
    assert np.allclose(sw.sample(1.0).position, a.position) and np.allclose(sw.sample(1.8).position, b.position)
    assert np.allclose(sw.sample(1.0).rotation, a.rotation) and np.allclose(sw.sample(1.8).rotation, b.rotation)


def test_orientation_follows_the_geodesic_and_angular_velocity_matches():
    sw, a, b = make(yaw1=0.6, pitch1=0.2)
    h = 1e-6
    for t in np.linspace(1.05, 1.75, 15):
        R0, R1 = sw.sample(t - h).rotation, sw.sample(t + h).rotation
        dR = R1 @ R0.T
        w_fd = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / 2 / (2 * h)
        s = sw.sample(t)
        assert np.allclose(s.angular_velocity, w_fd, atol=1e-6)
        assert np.allclose(s.rotation @ s.rotation.T, np.eye(3), atol=1e-12)
    # single fixed axis: every intermediate rotation is R0 exp(s w) with w along the same axis
    axis = sw.w_world / np.linalg.norm(sw.w_world)
    for t in np.linspace(1.1, 1.7, 7):
        assert np.allclose(np.cross(sw.sample(t).angular_velocity, axis), 0.0, atol=1e-12)


def test_swing_over_a_stair_clears_the_terrain_under_the_whole_sole():
    sw, a, b = make(stair, end_z=0.15, yaw1=0.0)
    T = 0.8
    for t in np.linspace(1.0, 1.8, 801)[1:-1]:
        s = sw.sample(t)
        corners = s.position + np.column_stack([POLY, np.zeros(4)]) @ s.rotation.T
        clearance = corners[:, 2] - stair(corners[:, 0], corners[:, 1])
        assert clearance.min() >= -1e-9, f"the sole goes into the stair at t = {t}"
        tau = (t - 1.0) / T
        bump = 64 * tau**3 * (1 - tau) ** 3
        if bump >= 0.1:  # away from the footholds: the clearance margin, full at the apex
            assert clearance.min() >= 0.03 * bump - 1e-9, f"clearance {clearance.min()} at t = {t}"
    # apex at least the swing height above the higher foothold
    assert sw.positions(np.array([1.4]))[0, 2] >= 0.15 + 0.05 - 1e-9


def test_apex_is_raised_to_clear_an_obstacle_between_flat_footholds():
    def kerb(x, y):
        x = np.asarray(x, dtype=float)
        return np.where((x > 0.17) & (x < 0.23), 0.12, 0.0)

    sw, a, b = make(kerb, end_z=0.0, yaw1=0.0)
    blind, _, _ = make(None, end_z=0.0, yaw1=0.0)
    ts = np.linspace(1.0, 1.8, 1601)

    def lowest_clearance(traj):
        worst = np.inf
        for t in ts:
            s = traj.sample(t)
            c = s.position + np.column_stack([POLY, np.zeros(4)]) @ s.rotation.T
            edge = np.vstack([c, 0.5 * (c + np.roll(c, -1, axis=0))])
            worst = min(worst, (edge[:, 2] - kerb(edge[:, 0], edge[:, 1])).min())
        return worst

    assert lowest_clearance(blind) < 0.0  # the nominal 5 cm apex would hit the kerb
    assert lowest_clearance(sw) >= 0.0
    assert sw.apex_height_m > 0.12


def test_flat_swing_apex_is_the_swing_height():
    sw, a, b = make(lambda x, y: np.zeros(np.shape(x)), end_z=0.0)
    assert sw.positions(np.array([1.4]))[0, 2] == pytest.approx(0.05)
    assert sw.positions(np.linspace(1.0, 1.8, 100))[:, 2].min() >= 0.0


def test_bad_timing_is_refused():
    a = FootPose("left", [0, 0, 0])
    with pytest.raises(ValueError, match="t_liftoff_s < t_touchdown_s"):
        SwingTrajectory(a, a, 1.0, 1.0)


def test_swing_down_a_stair_clears_the_edge_with_a_modest_apex_and_lands_vertically():
    """Stepping off a 0.15 m stair: from x = 0 on its top to x = 0.4 on the ground, edge at x = 0.12."""

    def down(x, y):
        return np.where(np.asarray(x, dtype=float) <= 0.12, 0.15, 0.0)

    a = FootPose("left", [0.0, 0.1, 0.15], yaw=0.0)
    b = FootPose("left", [0.4, 0.1, 0.0], yaw=0.0)
    sw = SwingTrajectory(a, b, 1.0, 1.8, down, POLY, swing_height_m=0.05, clearance_m=0.03)
    for t in np.linspace(1.0, 1.8, 801)[1:-1]:
        s = sw.sample(t)
        corners = s.position + np.column_stack([POLY, np.zeros(4)]) @ s.rotation.T
        assert (corners[:, 2] - down(corners[:, 0], corners[:, 1])).min() >= -1e-9, f"into the stair at t = {t}"
    # a symmetric bump would need the foot far above the stair to clear the edge late in the swing
    assert sw.apex_height_m < 0.05 + 0.15 + 0.05
    # the last part of the swing is a vertical descent onto the foothold
    late = sw.positions(np.linspace(1.0 + 0.8 * (1 - sw.lead_b), 1.8, 20))
    assert np.allclose(late[:, :2], b.position[:2], atol=1e-12)
    assert np.all(np.diff(late[:, 2]) <= 1e-12)
