"""Swing-foot trajectories: the sole frame F from lift-off to touch-down, C2, clearing the terrain.

With tau = (t - t_liftoff) / T in [0, 1] (T = swing duration, s) and the footholds X_WF0 = (R0, p0),
X_WF1 = (R1, p1) (world frame W, m):

    s(tau)   = 10 tau^3 - 15 tau^4 + 6 tau^5                (minimum jerk: s, s', s'' = 0, 0, 0 / 1, 0, 0)
    b(tau)   = 64 tau^3 (1 - tau)^3                         (bump: b = b' = b'' = 0 at both ends, b(1/2) = 1)
    sigma(tau) = s(clip((tau - a) / (1 - a - b), 0, 1))     (horizontal progress over [a, 1 - b])
    p_xy     = p0_xy + (p1_xy - p0_xy) sigma(tau)
    p_z      = p0_z + (p1_z - p0_z) s(tau) + h b(tau)
    R_WF     = R0 exp(sigma(tau) [w]x),  w = log(R0' R1)    (geodesic on SO(3))

so position and orientation are piecewise polynomial in t (C2 everywhere, since s has zero first and
second derivatives at 0 and 1; zero velocity and acceleration at lift-off and touch-down). The
world-frame angular velocity is R0 w sigma'(tau) and its derivative R0 w sigma''(tau) (the axis R0 w
is fixed in W).

On flat ground a = b = 0 (sigma = s). On a change of height |p1_z - p0_z| > 1 mm the horizontal motion
is held back: going up, the foot first rises vertically (a = ``vertical_fraction``, b =
``set_down_fraction``) so that the toe clears the stair's edge early; going down, it is over the lower
tread early and descends vertically at the end (a = ``set_down_fraction``, b = ``vertical_fraction``), so
that the heel clears the edge it steps off
without the huge apex a symmetric bump would need (the bump can only lift the foot where it is
horizontally, and a foot that moves forward until touch-down is over the edge late in the swing).
The short vertical phase at the other end lifts the foot off (or sets it down) square, so that a
horizontal tracking lag does not put the heel on a stair's edge.

The bump amplitude h (m, above the chord between the footholds) is the larger of
``swing_height_m + d / 2``, with d = p1_z - p0_z going up (the apex ``swing_height_m`` above the higher
foothold) and d = min(p0_z - p1_z, ``swing_height_m``) going down (a drop up to the swing height, as on rough
ground, is treated as a step up; a deeper one does not lift the foot that far above the upper tread first, which
only swings the heavy leg high: Atlas' trailing leg leaving a 20 cm platform with the apex 7 cm above the upper
tread flexed hip and knee to 1.1 and 2.2 rad, the stance hip pitch at its limit), and the least h that keeps every
sampled sole point (the foot polygon, with the interpolated orientation) at
least ``clearance_m * b(tau)`` above the terrain along the path (the margin is full at the apex and
fades at the footholds, where the sole rests on the ground). Samples with b(tau) < 0.1 (the first and
last ~12 % of the swing, when the foot has moved less than 2 % of the step) are on the footholds and
not checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoqp.vocabulary import FootPose, HeightFn

from .profiles import bump, bump_d1, bump_d2, min_jerk, min_jerk_d1, min_jerk_d2

_MAX_APEX_M = 1.0


@dataclass(frozen=True)
class SwingSample:
    """The swing foot's desired sole frame at one time (world frame, LOCAL_WORLD_ALIGNED velocities)."""

    position: np.ndarray  # p_WF (3,), m
    velocity: np.ndarray  # v_WF (3,), m/s
    acceleration: np.ndarray  # a_WF (3,), m/s^2 (second derivative of p_WF)
    rotation: np.ndarray  # R_WF (3, 3)
    angular_velocity: np.ndarray  # w_WF in W (3,), rad/s
    angular_acceleration: np.ndarray  # dw_WF/dt in W (3,), rad/s^2


class SwingTrajectory:
    """Sole trajectory of one step (see the module doc). Held at the start pose before lift-off and at
    the touch-down pose after touch-down, with zero velocity and acceleration."""

    def __init__(self, start: FootPose, end: FootPose, t_liftoff_s: float, t_touchdown_s: float,
                 height_fn: HeightFn | None = None, foot_polygon=None, swing_height_m: float = 0.05,
                 clearance_m: float = 0.03, n_samples: int = 60, vertical_fraction: float = 0.25,
                 set_down_fraction: float = 0.1):
        if not (math.isfinite(t_liftoff_s) and math.isfinite(t_touchdown_s) and t_touchdown_s > t_liftoff_s):
            raise ValueError(f"SwingTrajectory: expected finite t_liftoff_s < t_touchdown_s, got {t_liftoff_s}, {t_touchdown_s}")
        if not (swing_height_m >= 0 and clearance_m >= 0):
            raise ValueError(f"SwingTrajectory: swing_height_m and clearance_m must be >= 0, got {swing_height_m}, {clearance_m}")
        if not (0.0 <= vertical_fraction and 0.0 <= set_down_fraction and vertical_fraction + set_down_fraction < 0.9):
            raise ValueError(f"SwingTrajectory: vertical_fraction and set_down_fraction must be >= 0 with a sum < 0.9, "
                             f"got {vertical_fraction}, {set_down_fraction}")
        self.start, self.end = start, end
        self.t0, self.t1 = float(t_liftoff_s), float(t_touchdown_s)
        self.T = self.t1 - self.t0
        self.p0 = np.array(start.position, dtype=float)
        self.dp = np.array(end.position, dtype=float) - self.p0
        self.R0 = start.rotation
        self.w_rel = pin.log3(self.R0.T @ end.rotation)
        self.w_world = self.R0 @ self.w_rel  # fixed rotation axis * angle, in W
        self.R1 = end.rotation
        self.lead_a, self.lead_b = 0.0, 0.0  # the horizontal window [a, 1 - b] of tau
        if self.dp[2] > 1e-3:
            self.lead_a, self.lead_b = float(vertical_fraction), float(set_down_fraction)
        elif self.dp[2] < -1e-3:
            self.lead_a, self.lead_b = float(set_down_fraction), float(vertical_fraction)
        # up (or level): the apex swing_height_m above the higher foothold; down: the drop counted up to
        # swing_height_m, raised below to what clears the terrain (see the module doc)
        rise_m = self.dp[2] if self.dp[2] >= 0.0 else min(-self.dp[2], swing_height_m)
        h = swing_height_m + 0.5 * rise_m
        self.required_apex_m = 0.0
        self.min_clearance_m = math.inf
        if height_fn is not None:
            poly = np.asarray(foot_polygon if foot_polygon is not None else ((0.1, 0.065), (0.1, -0.065), (-0.1, -0.065), (-0.1, 0.065)), dtype=float)
            # polygon corners and edge midpoints
            pts = np.vstack([poly, 0.5 * (poly + np.roll(poly, -1, axis=0))])
            pts3 = np.column_stack([pts, np.zeros(len(pts))])
            tau = np.linspace(0.0, 1.0, n_samples + 2)[1:-1]
            b = bump(tau)
            keep = b >= 0.1
            tau, b = tau[keep], b[keep]
            s = min_jerk(tau)
            sig = self._sigma(tau)[0]
            corners = np.empty((len(tau), len(pts), 3))
            for i, (si, gi) in enumerate(zip(s, sig)):
                R = self.R0 @ pin.exp3(gi * self.w_rel)
                p = self.p0 + gi * self.dp
                p[2] = self.p0[2] + si * self.dp[2]
                corners[i] = p + pts3 @ R.T  # without the bump
            ground = np.asarray(height_fn(corners[..., 0], corners[..., 1]), dtype=float).reshape(corners.shape[:2])
            if not np.all(np.isfinite(ground)):
                raise ValueError("SwingTrajectory: terrain height_fn returned a non-finite height along the swing path")
            need = ((ground - corners[..., 2]).max(axis=1) + clearance_m * b) / b
            self.required_apex_m = float(max(need.max(), 0.0))
            h = max(h, self.required_apex_m)
            if h > _MAX_APEX_M:
                raise ValueError(
                    f"SwingTrajectory: clearing the terrain between ({self.p0[0]:.3f}, {self.p0[1]:.3f}) and "
                    f"({end.position[0]:.3f}, {end.position[1]:.3f}) needs a bump of {h:.3f} m > {_MAX_APEX_M} m"
                )
            self.min_clearance_m = float(np.min(corners[..., 2] + h * b[:, None] - ground))
        self.apex_height_m = float(h)

    # -------------------------------------------------------------------------------------------
    def _tau(self, t: float) -> float:
        return min(1.0, max(0.0, (t - self.t0) / self.T))

    def _sigma(self, tau):
        """Horizontal progress sigma(tau) and its first two derivatives with respect to t (arrays)."""
        tau = np.asarray(tau, dtype=float)
        span = 1.0 - self.lead_a - self.lead_b
        u = np.clip((tau - self.lead_a) / span, 0.0, 1.0)
        k = 1.0 / (span * self.T)
        return min_jerk(u), min_jerk_d1(u) * k, min_jerk_d2(u) * k * k

    def _sigma_scalar(self, tau: float) -> tuple:
        """`_sigma` for one tau (floats; the same arithmetic without NumPy's per-call overhead)."""
        span = 1.0 - self.lead_a - self.lead_b
        u = min(1.0, max(0.0, (tau - self.lead_a) / span))
        k = 1.0 / (span * self.T)
        return min_jerk(u), min_jerk_d1(u) * k, min_jerk_d2(u) * k * k

    def sample(self, t: float) -> SwingSample:
        """Desired sole pose, velocity and acceleration at time t (s)."""
        tau = self._tau(t)
        inside = 0.0 < tau < 1.0
        s = min_jerk(tau)
        g, g1, g2 = self._sigma_scalar(tau)
        p = self.p0 + g * self.dp
        p[2] = self.p0[2] + s * self.dp[2] + self.apex_height_m * bump(tau)
        R = self.R0 @ pin.exp3(g * self.w_rel)
        if not inside:
            z = np.zeros(3)
            return SwingSample(p, z, z.copy(), R, z.copy(), z.copy())
        T = self.T
        s1, s2 = min_jerk_d1(tau) / T, min_jerk_d2(tau) / T**2
        v = g1 * self.dp
        a = g2 * self.dp
        v[2] = s1 * self.dp[2] + self.apex_height_m * bump_d1(tau) / T
        a[2] = s2 * self.dp[2] + self.apex_height_m * bump_d2(tau) / T**2
        return SwingSample(p, v, a, R, g1 * self.w_world, g2 * self.w_world)

    def positions(self, ts) -> np.ndarray:
        """Vectorized sole positions (n, 3) at times ts."""
        tau = np.clip((np.asarray(ts, dtype=float) - self.t0) / self.T, 0.0, 1.0)
        p = self.p0 + self._sigma(tau)[0][:, None] * self.dp
        p[:, 2] = self.p0[2] + min_jerk(tau) * self.dp[2] + self.apex_height_m * bump(tau)
        return p

    def velocities(self, ts) -> np.ndarray:
        tau = np.clip((np.asarray(ts, dtype=float) - self.t0) / self.T, 0.0, 1.0)
        v = self._sigma(tau)[1][:, None] * self.dp
        v[:, 2] = min_jerk_d1(tau) / self.T * self.dp[2] + self.apex_height_m * bump_d1(tau) / self.T
        return v

    def accelerations(self, ts) -> np.ndarray:
        tau = np.clip((np.asarray(ts, dtype=float) - self.t0) / self.T, 0.0, 1.0)
        a = self._sigma(tau)[2][:, None] * self.dp
        a[:, 2] = min_jerk_d2(tau) / self.T**2 * self.dp[2] + self.apex_height_m * bump_d2(tau) / self.T**2
        inside = (tau > 0) & (tau < 1)
        a[~inside] = 0.0
        return a
