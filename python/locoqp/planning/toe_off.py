"""Toe-off: in late double support the trailing foot lifts its heel and pivots about its toe line.

Climbing a stair, the trailing foot leaves the lower tread while the COM is already above the higher
one: with the foot flat, that leg is stretched straight before it lifts off, so the COM cannot be raised
(or moved forward) early, and the stance knee on the higher tread carries the robot bent. Pivoting the
trailing foot about its toe line lengthens that leg by about x_toe sin(phi) (x_toe: toe line ahead of the
sole centre, phi: the pitch), which lets the COM rise over the higher foot before the trailing foot lifts.

With the flat pose X_WF0 = (R0, p0) of the trailing foot, the toe line through p_T = p0 + R0 (x_toe, 0, 0)
along the sole's y axis a = R0 e_y (world frame W, m), tau = (t - t_begin) / T in [0, 1] and the minimum-jerk
s(tau) (zero velocity and acceleration at both ends):

    phi(t) = phi_max s(tau)                      (pitch about a, positive = toes down = heel up)
    R_WF   = R0 Ry(phi),   r = p_WF - p_T = -x_toe R_WF e_x
    w      = a phi_dot,    dw/dt = a phi_ddot
    v_WF   = w x r,        a_WF = dw/dt x r + w x (w x r)

so the toe line stays where it is (the controller keeps only the toe contact points in the QP while the
heel is up: ``WholeBodyController.set_contact_point_mask``) and the swing of that step starts from the
pitched pose at rest (``ToeOff.end_pose``). A toe-off is planned for a step whose foot leaves a tread at
least ``StepLimits.toe_off_min_rise_m`` below the stance foot's (climbing; level or tilted, as on rough ground), over the last
``StepLimits.toe_off_duration_s`` of the double support before its lift-off (at most all of it), with
phi_max = ``StepLimits.toe_off_pitch_rad`` (0: no toe-off).

Toe-first landing (the reverse pivot, ``ToeOff.landing``): a foot that steps down onto a tread a riser below
the stance foot's (``riser_rise_m``, as above) lands on its toes, pitched by phi_max =
``StepLimits.toe_landing_pitch_rad`` about the toe line of its flat foothold X_WF0 = (R0, p0), and lowers its
heel over the first ``StepLimits.toe_off_duration_s`` of the double support after the touch-down (at most half
of it, so that a toe-off of the other foot fits in the rest): phi(t) = phi_max (1 - s(tau)), the same pose,
velocity and acceleration relations as above. Landing on the toes lengthens the stepping leg by about
x_toe sin(phi_max) at the touch-down, so the stance knee on the upper tread need not fold as deep to let the
foot reach down, and the COM lowers across the step while the heel comes down (a heel strike there would
need the longest reach at the worst time). The step's swing ends at the pitched pose (``ToeOff.begin_pose``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoqp.vocabulary import FootPose, Side

from .footsteps import FootstepPlan, riser_rise_m
from .profiles import min_jerk, min_jerk_d1, min_jerk_d2
from .swing import SwingSample

_MIN_DURATION_S = 0.05  # a shorter double support gets no toe-off
TOE_OFF_STEPPING_DOWN = True  # also a foot leaving a tread above the stance foot's (see the module doc)


@dataclass(frozen=True, eq=False)
class ToeOff:
    """The pivot of one trailing foot about its toe line (see the module doc)."""

    side: Side
    step_index: int  # the step that lifts this foot off at t_end_s
    start: FootPose  # the flat pose the foot rests on (sole frame F in W)
    t_begin_s: float
    t_end_s: float  # the step's lift-off
    pitch_rad: float  # phi_max
    toe_x_m: float  # the toe line's x in F (m, ahead of the sole centre)
    landing: bool = False  # the reverse pivot: toes first at t_begin_s (the touch-down), flat at t_end_s

    def __post_init__(self):
        if not (math.isfinite(self.t_begin_s) and math.isfinite(self.t_end_s) and self.t_end_s > self.t_begin_s):
            raise ValueError(f"ToeOff: expected finite t_begin_s < t_end_s, got {self.t_begin_s}, {self.t_end_s}")
        if not (math.isfinite(self.pitch_rad) and 0.0 < self.pitch_rad < 0.5 * math.pi):
            raise ValueError(f"ToeOff.pitch_rad must lie in (0, pi/2), got {self.pitch_rad}")
        if not (math.isfinite(self.toe_x_m) and self.toe_x_m > 0.0):
            raise ValueError(f"ToeOff.toe_x_m must be finite and > 0 (the toe line ahead of the sole centre), got {self.toe_x_m}")

    def active(self, t: float) -> bool:
        """The heel is up (or lifting, or lowering after a toe-first landing) at t: t_begin_s <= t < t_end_s."""
        return self.t_begin_s <= t < self.t_end_s

    def sample(self, t: float) -> SwingSample:
        """Sole pose, velocity and acceleration at t (W; a toe-off is held flat before t_begin_s and pitched after
        t_end_s, a landing pitched before t_begin_s and flat after t_end_s)."""
        T = self.t_end_s - self.t_begin_s
        tau = min(1.0, max(0.0, (t - self.t_begin_s) / T))
        sign = -1.0 if self.landing else 1.0
        phi = self.pitch_rad * (1.0 - min_jerk(tau) if self.landing else min_jerk(tau))
        inside = 0.0 < tau < 1.0
        phid = sign * self.pitch_rad * min_jerk_d1(tau) / T if inside else 0.0
        phidd = sign * self.pitch_rad * min_jerk_d2(tau) / T ** 2 if inside else 0.0
        R0 = self.start.rotation
        c, s = math.cos(phi), math.sin(phi)
        R = R0 @ np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        p_T = self.start.position + self.toe_x_m * R0[:, 0]
        r = -self.toe_x_m * R[:, 0]
        axis = R0[:, 1]
        w, dw = phid * axis, phidd * axis
        v = np.cross(w, r)
        a = np.cross(dw, r) + np.cross(w, v)
        return SwingSample(p_T + r, v, a, R, w, dw)

    def end_pose(self) -> FootPose:
        """The pitched pose at lift-off, where the step's swing starts (a toe-off)."""
        return self._pose_at(self.t_end_s)

    def begin_pose(self) -> FootPose:
        """The pitched pose at the touch-down, where the step's swing ends (a landing)."""
        return self._pose_at(self.t_begin_s)

    def _pose_at(self, t: float) -> FootPose:
        X = self.sample(t)
        roll, pitch, yaw = pin.rpy.matrixToRpy(X.rotation)
        return FootPose(self.side, X.position, float(yaw), float(pitch), float(roll))


def plan_toe_landings(footsteps: FootstepPlan) -> dict:
    """The toe-first landings of a footstep plan (step index -> `ToeOff` with ``landing``), by its limits'
    ``toe_landing_pitch_rad`` (0: none), ``toe_off_duration_s`` and ``toe_off_min_rise_m``."""
    L = footsteps.limits
    if not L.toe_landing_pitch_rad > 0.0:
        return {}
    toe_x = float(max(x for x, _ in L.foot_polygon))
    out = {}
    for s in footsteps.steps:
        stance = footsteps.foot_pose_at(s.side.other, s.t_touchdown_s)
        if not riser_rise_m(s, stance, L) > 0.0:  # lands down a riser from the stance foot's tread
            continue
        # the double support after the touch-down: until the next lift-off of either foot
        t_next = min([p.t_liftoff_s for p in footsteps.steps if p.t_liftoff_s >= s.t_touchdown_s - 1e-9],
                     default=footsteps.t_end_s)
        T = min(L.toe_off_duration_s, 0.5 * (t_next - s.t_touchdown_s))
        if T < _MIN_DURATION_S:
            continue
        out[s.index] = ToeOff(s.side, s.index, s.pose(), s.t_touchdown_s, s.t_touchdown_s + T,
                              L.toe_landing_pitch_rad, toe_x, landing=True)
    return out


def plan_toe_offs(footsteps: FootstepPlan, landings: dict | None = None) -> dict:
    """The toe-offs of a footstep plan (step index -> `ToeOff`), by its limits' ``toe_off_*`` fields; a toe-off
    begins after the end of a toe-first landing (of ``landings``) in the same double support."""
    L = footsteps.limits
    if not L.toe_off_pitch_rad > 0.0:
        return {}
    toe_x = float(max(x for x, _ in L.foot_polygon))
    landed = [x.t_end_s for x in (landings or {}).values()]
    out = {}
    for s in footsteps.steps:
        stance = footsteps.foot_pose_at(s.side.other, s.t_liftoff_s)
        # the stance foot above (or below) the one this foot leaves, level or not: not riser_rise_m, since on 5 cm rough
        # ground the toe-off off a tilted foothold holds Atlas (seeds 0, 4, 5 fell without it)
        rise = stance.position[2] - s.start.position[2]
        if not (rise >= L.toe_off_min_rise_m or (TOE_OFF_STEPPING_DOWN and -rise >= L.toe_off_min_rise_m)):
            continue
        # the double support before the lift-off: since the last touch-down of either foot
        t_ds = max([p.t_touchdown_s for p in footsteps.steps if p.t_touchdown_s <= s.t_liftoff_s + 1e-9],
                   default=footsteps.t_start_s)
        t_ds = max([t_ds] + [t for t in landed if t <= s.t_liftoff_s + 1e-9])
        T = min(L.toe_off_duration_s, s.t_liftoff_s - t_ds)
        if T < _MIN_DURATION_S:
            continue
        out[s.index] = ToeOff(s.side, s.index, s.start, s.t_liftoff_s - T, s.t_liftoff_s, L.toe_off_pitch_rad, toe_x)
    return out
