"""Footstep planning: from a goal pose, a velocity command or an explicit list of steps to timed footholds.

A footstep plan is a time-ordered list of :class:`Footstep` (which foot, where it lands in the world
frame W, its yaw / pitch / roll, when it lifts off and touches down) plus the two initial foot poses.
Timing is a fixed pattern::

    t_start | initial double support | SS step 0 | DS | SS step 1 | DS | ... | SS step N-1 | final DS | t_end

(SS = single support = the step's swing, DS = double support). This is what the ZMP reference
(``locoqp.planning.zmp_reference``) needs: foot positions, yaw, side and the support timings.

Planning (:class:`FootstepPlanner`):

* The motion of a "body" frame B (midway between the feet, yaw of the feet) is split into phases:
  turn in place toward the goal when it lies far off the current heading, walk a cubic Hermite curve
  from the start pose to the goal (straight when the headings agree), turn in place to the goal yaw.
  Short or sideways/backward goals are a single omnidirectional phase.
* Walking phases alternate feet, one step per body pose; the foot lands at B_k (+/-) half the nominal
  width. Omnidirectional phases (turns in place, side steps) step in pairs: the *opening* foot
  (the one on the side of the motion) steps first, then the other foot closes next to it, so the
  stance never narrows below the nominal width.
* Every step is checked in the stance foot's frame against :class:`StepLimits` (forward / backward
  length, width, yaw change, height change). A phase that violates a length/width/yaw limit is re-split
  into more steps; one that cannot be fixed (height change, no flat foothold, too many steps) raises
  :class:`FootstepPlanningError` naming the goal and the limit.
* Terrain (``height_fn(x, y) -> z``, numpy-vectorized, world frame, m): at each foothold the footprint
  (the foot polygon inflated by an edge margin, sampled on a grid) is fitted with a plane. The foot
  takes the plane's height, pitch and roll when the samples lie within ``flatness_tolerance_m`` of it
  and the tilt is within limits; otherwise the foothold is shifted (along the foot, then sideways, by
  up to ``max_foothold_shift_m``) to the nearest flat spot, or the step is refused.

Frames and units: world frame W (z up), positions in m, angles in rad. A foot frame F has its origin at
the sole, x forward, z normal to the sole; ``R_WF = Rz(yaw) Ry(pitch) Rx(roll)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterable, Sequence

import numpy as np

from locoqp.errors import FootstepPlanningError  # noqa: F401  (re-exported: its home was this module)
from locoqp.vocabulary import FootPose, HeightFn, Side, wrap_angle

from .footholds import REST_GAP_TOLERANCE_M, choose_foothold, resting_pose

_TRAILING_CLIMB_STEPS = 0.75  # how far (in step lengths) a trailing foot climbing a riser lands ahead (_check_trailing_climb)
_LEVEL_TREAD_RAD = 1e-3  # a foothold tilted less than this (pitch and roll) is on a level tread (riser_rise_m)
_STEP_UP_M = 0.01  # a foot that lands higher than this above the stance foot steps up (_pull_back_step_up)


@dataclass(frozen=True)
class StepLimits:
    """Per-robot step limits and timing (m, rad, s). Lengths are measured in the stance foot's frame:
    ``forward`` along its x axis, ``width`` the lateral distance to the swing foot (positive on the swing
    foot's own side). Defaults are Talos-sized; see :meth:`talos` and :meth:`atlas`.
    """

    max_step_length_m: float = 0.30  # swing foot ahead of the stance foot
    max_step_back_m: float = 0.15  # swing foot behind the stance foot
    nominal_step_width_m: float = 0.17
    min_step_width_m: float = 0.13
    max_step_width_m: float = 0.35
    max_step_yaw_rad: float = 0.35  # |yaw(swing) - yaw(stance)|
    max_step_up_m: float = 0.15
    max_step_down_m: float = 0.15
    max_foot_pitch_rad: float = 0.35
    max_foot_roll_rad: float = 0.2
    # footprint: the sole polygon in the foot frame, (n, 2) m, e.g. the contact points' x-y
    foot_polygon: tuple = ((0.10, 0.065), (0.10, -0.065), (-0.10, -0.065), (-0.10, 0.065))
    # footprint inflated by this before the flatness check: a foot that lands a few cm off its plan (swing
    # tracking) must not put its heel or toe over a stair's edge
    foothold_edge_margin_m: float = 0.04
    flatness_tolerance_m: float = 0.005  # max distance of footprint samples from their fitted plane
    max_foothold_shift_m: float = 0.15  # how far a foothold may move to find a flat spot
    max_steps: int = 200
    single_support_s: float = 0.8
    double_support_s: float = 0.2
    initial_double_support_s: float = 1.0  # first shift of the weight onto the first stance foot
    final_double_support_s: float = 1.0  # settle at the end
    swing_height_m: float = 0.05  # swing apex above the higher foothold on flat ground
    swing_clearance_m: float = 0.03  # least clearance of the swing sole above terrain between footholds
    # toe-off (locoqp.planning.toe_off): a foot leaving a tread at least toe_off_min_rise_m below the stance
    # foot's pivots about its toe line by toe_off_pitch_rad (0: never) over the last toe_off_duration_s of
    # the double support before its lift-off
    toe_off_pitch_rad: float = 0.0
    toe_off_duration_s: float = 0.3
    toe_off_min_rise_m: float = 0.02
    # toe-first landing (locoqp.planning.toe_off): a foot stepping down a riser (riser_rise_m) lands pitched
    # toes down by toe_landing_pitch_rad (0: never, heel and toes together) and lowers its heel in the double support
    toe_landing_pitch_rad: float = 0.0
    # stepping down (a foot landing a riser below where it left, riser_rise_m): the double support after that
    # touch-down lasts at least step_down_double_support_s (time to take the weight and lower the COM onto the lower
    # tread), and in the single support before it the ZMP reference lies step_down_zmp_shift_m ahead of the stance
    # foot's centre (toward its toes, under the bent stance knee: less knee torque while the COM lowers)
    step_down_double_support_s: float = 0.0
    step_down_zmp_shift_m: float = 0.0
    # climbing: while the trailing foot climbs a riser (riser_rise_m) onto the stance foot's tread, the ZMP reference
    # of that single support lies climb_zmp_back_m behind the stance foot's centre (toward its heel)
    climb_zmp_back_m: float = 0.0

    def __post_init__(self):
        for name in (
            "max_step_length_m", "max_step_width_m", "min_step_width_m", "nominal_step_width_m",
            "max_step_yaw_rad", "single_support_s", "swing_height_m",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"StepLimits.{name} must be finite and > 0, got {v}")
        for name in (
            "max_step_back_m", "max_step_up_m", "max_step_down_m", "max_foot_pitch_rad", "max_foot_roll_rad",
            "foothold_edge_margin_m", "flatness_tolerance_m", "max_foothold_shift_m", "double_support_s",
            "initial_double_support_s", "final_double_support_s", "swing_clearance_m", "toe_off_pitch_rad",
            "toe_off_duration_s", "toe_off_min_rise_m", "toe_landing_pitch_rad",
            "step_down_double_support_s", "step_down_zmp_shift_m", "climb_zmp_back_m",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"StepLimits.{name} must be finite and >= 0, got {v}")
        if not self.min_step_width_m <= self.nominal_step_width_m <= self.max_step_width_m:
            raise ValueError(
                "StepLimits: expected min_step_width_m <= nominal_step_width_m <= max_step_width_m, got "
                f"{self.min_step_width_m}, {self.nominal_step_width_m}, {self.max_step_width_m}"
            )
        poly = np.asarray(self.foot_polygon, dtype=float)
        if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
            raise ValueError(f"StepLimits.foot_polygon must be (n >= 3, 2) points, got shape {poly.shape}")
        for name in ("toe_off_pitch_rad", "toe_landing_pitch_rad"):
            if not getattr(self, name) < 0.5 * math.pi:
                raise ValueError(f"StepLimits.{name} must be < pi/2, got {getattr(self, name)}")

    @property
    def step_duration_s(self) -> float:
        return self.single_support_s + self.double_support_s

    @classmethod
    def talos(cls, **overrides) -> "StepLimits":
        """Talos-sized limits (feet 0.17 m apart in half-sitting, sole about 0.20 x 0.13 m)."""
        return cls(**overrides)

    @classmethod
    def from_robot(cls, robot, **overrides) -> "StepLimits":
        """From a ``locoqp.robots.Robot``: every length, height and time of its ``robot.walking`` (the config's
        [walking] values, the rest derived from the robot's sizes by `locoqp.robots.derived`) and its sole
        polygon (the left foot's contact points, x-y, about its sole centre: the point footsteps place).
        Only the foothold search distance (half the longest step), the step count bound and the toe-off rise keep
        their defaults."""
        w = robot.walking
        pts = np.asarray(robot.feet["left"].contact_points_F, dtype=float)
        c = np.asarray(robot.feet["left"].sole_center_F, dtype=float)
        poly = pts[:, :2] - c[:2]
        ang = np.arctan2(poly[:, 1], poly[:, 0])
        poly = poly[np.argsort(ang)]
        base = dict(
            max_step_length_m=w.max_step_length, max_step_back_m=w.max_step_back, max_step_width_m=w.max_step_width,
            min_step_width_m=w.min_step_width, nominal_step_width_m=w.nominal_step_width,
            max_step_yaw_rad=w.max_step_yaw, max_step_up_m=w.max_step_height, max_step_down_m=w.max_step_height,
            swing_height_m=w.swing_height, swing_clearance_m=w.swing_clearance,
            foothold_edge_margin_m=w.foothold_edge_margin, flatness_tolerance_m=w.flatness_tolerance,
            max_foot_pitch_rad=w.max_foot_pitch, max_foot_roll_rad=w.max_foot_roll,
            max_foothold_shift_m=0.5 * w.max_step_length, single_support_s=w.single_support_s,
            double_support_s=w.double_support_s, initial_double_support_s=w.initial_double_support_s,
            final_double_support_s=w.final_double_support_s, toe_off_pitch_rad=w.toe_off_pitch,
            toe_off_duration_s=w.toe_off_duration_s, toe_landing_pitch_rad=w.toe_landing_pitch,
            step_down_double_support_s=w.step_down_double_support_s, step_down_zmp_shift_m=w.step_down_zmp_shift,
            climb_zmp_back_m=w.climb_zmp_back, foot_polygon=tuple((float(a), float(b)) for a, b in poly),
        )
        base.update(overrides)
        return cls(**base)

    @classmethod
    def atlas(cls, **overrides) -> "StepLimits":
        """Atlas-sized limits (wider stance, sole about 0.26 x 0.13 m)."""
        base = dict(
            max_step_length_m=0.35, max_step_back_m=0.15, nominal_step_width_m=0.26, min_step_width_m=0.20,
            max_step_width_m=0.42, max_step_yaw_rad=0.35, max_step_up_m=0.18, max_step_down_m=0.18,
            foot_polygon=((0.17, 0.065), (0.17, -0.065), (-0.09, -0.065), (-0.09, 0.065)),
        )
        base.update(overrides)
        return cls(**base)


def riser_rise_m(lower: FootPose, upper: FootPose, limits: StepLimits) -> float:
    """The height of a stair riser from the foothold ``lower`` up to ``upper`` (m, negative: down a riser), or 0.0
    when the two are not treads of a stair: both level (pitch and roll below ``_LEVEL_TREAD_RAD``) and at least
    ``limits.toe_off_min_rise_m`` apart in height. The one test of "this step goes up (or down) a riser" that the
    stair rules share: the timing (the longer double support after a step down), the ZMP toward the stance toes,
    the toe-first landings, the trailing-climb rule and the split pair (`FootstepPlanner._place`). A height change
    between tilted footholds (rough ground) is no riser: none of these rules applies to it. (The toe-off,
    `locoqp.planning.toe_off.plan_toe_offs`, also pivots a foot off a tilted foothold: it holds Atlas on 5 cm rough
    ground.)"""
    dz = float(upper.position[2] - lower.position[2])
    if abs(dz) < limits.toe_off_min_rise_m:
        return 0.0
    if max(abs(lower.pitch), abs(lower.roll), abs(upper.pitch), abs(upper.roll)) > _LEVEL_TREAD_RAD:
        return 0.0
    return dz


@dataclass(frozen=True, eq=False)
class Footstep(FootPose):
    """One step: the foot ``side`` lifts off at ``t_liftoff_s`` from ``start`` and touches down at
    ``t_touchdown_s`` at (position, yaw, pitch, roll). ``index`` is its place in the plan."""

    t_liftoff_s: float = 0.0
    t_touchdown_s: float = 0.0
    start: FootPose | None = None
    index: int = 0

    @property
    def swing_duration_s(self) -> float:
        return self.t_touchdown_s - self.t_liftoff_s

    def pose(self) -> FootPose:
        return FootPose(self.side, self.position, self.yaw, self.pitch, self.roll)


@dataclass(frozen=True)
class SupportPhase:
    """A time interval with a constant set of planned contacts. ``swing`` is the step in flight (SS) or None (DS)."""

    t_begin_s: float
    t_end_s: float
    stance: tuple  # tuple of FootPose on the ground during the phase
    swing: Footstep | None


@dataclass(frozen=True, eq=False)
class FootstepPlan:
    """Timed footsteps. Times in s; ``steps`` sorted by time; feet never both in the air."""

    initial_left: FootPose
    initial_right: FootPose
    steps: tuple  # tuple[Footstep, ...]
    t_start_s: float
    limits: StepLimits

    @property
    def t_end_s(self) -> float:
        if not self.steps:
            return self.t_start_s + self.limits.initial_double_support_s + self.limits.final_double_support_s
        return self.steps[-1].t_touchdown_s + self.limits.final_double_support_s

    @property
    def final_left(self) -> FootPose:
        return self._last_pose(Side.LEFT, len(self.steps))

    @property
    def final_right(self) -> FootPose:
        return self._last_pose(Side.RIGHT, len(self.steps))

    def _last_pose(self, side: Side, upto: int) -> FootPose:
        for s in reversed(self.steps[:upto]):
            if s.side is side:
                return s.pose()
        return self.initial_left if side is Side.LEFT else self.initial_right

    def phases(self) -> list:
        """The plan as a list of :class:`SupportPhase` covering [t_start_s, t_end_s]."""
        out = []
        t = self.t_start_s
        feet = {Side.LEFT: self.initial_left, Side.RIGHT: self.initial_right}
        for s in self.steps:
            if s.t_liftoff_s > t:
                out.append(SupportPhase(t, s.t_liftoff_s, (feet[Side.LEFT], feet[Side.RIGHT]), None))
            out.append(SupportPhase(s.t_liftoff_s, s.t_touchdown_s, (feet[s.side.other],), s))
            feet[s.side] = s.pose()
            t = s.t_touchdown_s
        out.append(SupportPhase(t, self.t_end_s, (feet[Side.LEFT], feet[Side.RIGHT]), None))
        return out

    def step_in_flight(self, t: float) -> Footstep | None:
        """The step whose swing contains t (t_liftoff <= t < t_touchdown), else None."""
        for s in self.steps:
            if s.t_liftoff_s <= t < s.t_touchdown_s:
                return s
            if s.t_liftoff_s > t:
                break
        return None

    def in_contact(self, side: Side, t: float) -> bool:
        """The plan's contact state of a foot at time t."""
        s = self.step_in_flight(t)
        return s is None or s.side is not Side(side)

    def foot_pose_at(self, side: Side, t: float) -> FootPose:
        """The foot's last planned contact pose at t (for a swinging foot: where it lifted off)."""
        side = Side(side)
        n = 0
        for i, s in enumerate(self.steps):
            if s.t_touchdown_s <= t:
                n = i + 1
        return self._last_pose(side, n)


# ------------------------------------------------------------------------------------------------
# planner


@dataclass
class _Body:
    x: float
    y: float
    yaw: float


class FootstepPlanner:
    """Plans footsteps within :class:`StepLimits` on a terrain ``height_fn(x, y) -> z`` (flat z = 0 if None).

    All three entry points take the current foot poses and return a :class:`FootstepPlan` starting at
    ``t_start_s``; they raise :class:`FootstepPlanningError` when the request cannot be met.
    """

    def __init__(self, limits: StepLimits | None = None, height_fn: HeightFn | None = None):
        self.limits = limits if limits is not None else StepLimits()
        self.height_fn = height_fn
        poly = np.asarray(self.limits.foot_polygon, dtype=float)
        self._poly = poly
        # footprint samples: the polygon inflated by the edge margin, on a grid over its bounding box
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        m = self.limits.foothold_edge_margin_m
        ux = np.linspace(lo[0] - m, hi[0] + m, 5)
        uy = np.linspace(lo[1] - m, hi[1] + m, 3)
        gx, gy = np.meshgrid(ux, uy)
        self._samples = np.column_stack([gx.ravel(), gy.ravel()])
        self._fit_matrix = np.column_stack([np.ones(len(self._samples)), self._samples])
        self._fit_pinv = np.linalg.pinv(self._fit_matrix)

    # ---------------------------------------------------------------- terrain
    def terrain_height(self, x, y):
        if self.height_fn is None:
            return np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape)
        z = np.asarray(self.height_fn(np.asarray(x, dtype=float), np.asarray(y, dtype=float)), dtype=float)
        if not np.all(np.isfinite(z)):
            raise FootstepPlanningError(f"terrain height_fn returned a non-finite height near ({np.mean(x):.3f}, {np.mean(y):.3f})")
        return z

    def _fit(self, x: float, y: float, yaw: float):
        """Plane fit of the footprint at (x, y, yaw): (z, pitch, roll, max residual)."""
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = self._samples[:, 0], self._samples[:, 1]
        wx = x + c * u - s * v
        wy = y + s * u + c * v
        z = self.terrain_height(wx, wy).reshape(-1)
        coef = self._fit_pinv @ z  # z ~ a + b u + c v in the yawed frame
        resid = float(np.max(np.abs(self._fit_matrix @ coef - z)))
        a, b, cc = coef
        pitch = -math.atan(b)
        roll = math.atan(cc * math.cos(pitch))
        return float(a), pitch, roll, resid

    def _is_flat(self, pitch: float, roll: float, resid: float) -> bool:
        """A fitted footprint (``_fit``) within the flatness tolerance and the pitch and roll limits."""
        L = self.limits
        return resid <= L.flatness_tolerance_m and abs(pitch) <= L.max_foot_pitch_rad and abs(roll) <= L.max_foot_roll_rad

    def foothold(self, side: Side, x: float, y: float, yaw: float, shift: bool = True, what: str = "step",
                 stance: FootPose | None = None) -> FootPose:
        """A foothold at (x, y, yaw) on the terrain: height, pitch and roll from the footprint's plane.
        Shifts it to the nearest flat spot if ``shift`` (else refuses). On a terrain the sole is planned on its
        resting plane, where its corners carry it (`locoqp.planning.footholds`; with ``stance``, only a spot
        whose step from ``stance`` is within the limits)."""
        L = self.limits
        offsets = [(0.0, 0.0)]
        if shift and L.max_foothold_shift_m > 0:
            d = np.arange(0.01, L.max_foothold_shift_m + 1e-9, 0.01)
            cand = [(s * di, 0.0) for di in d for s in (-1.0, 1.0)]  # along the foot first
            cand += [(0.0, s * di) for di in d for s in (-1.0, 1.0)]
            cand += [(sx * di, sy * dj) for di in d for dj in d for sx in (-1.0, 1.0) for sy in (-1.0, 1.0)]
            cand.sort(key=lambda o: math.hypot(*o))
            offsets += cand
        if self.height_fn is not None:
            rest = choose_foothold(self, side, x, y, yaw, offsets, stance, what)
            if rest is not None:
                return rest
        c, s = math.cos(yaw), math.sin(yaw)
        worst = None
        for du, dv in offsets:
            px, py = x + c * du - s * dv, y + s * du + c * dv
            z, pitch, roll, resid = self._fit(px, py, yaw)
            if self._is_flat(pitch, roll, resid):
                return FootPose(side, np.array([px, py, z]), yaw, pitch, roll)
            if worst is None:
                worst = (resid, pitch, roll)
        resid, pitch, roll = worst
        if resid > L.flatness_tolerance_m:
            why, limit = f"footprint deviates {resid:.3f} m from a plane (flatness_tolerance_m={L.flatness_tolerance_m})", "flatness_tolerance_m"
        elif abs(pitch) > L.max_foot_pitch_rad:
            why, limit = f"slope pitch {pitch:.3f} rad exceeds max_foot_pitch_rad={L.max_foot_pitch_rad}", "max_foot_pitch_rad"
        else:
            why, limit = f"slope roll {roll:.3f} rad exceeds max_foot_roll_rad={L.max_foot_roll_rad}", "max_foot_roll_rad"
        reach = f" or anywhere within max_foothold_shift_m={L.max_foothold_shift_m}" if shift else ""
        raise FootstepPlanningError(f"{what}: no flat foothold for the {side.value} foot at ({x:.3f}, {y:.3f}){reach}: {why}", limit)

    def _pull_back_step_up(self, p: FootPose, stance: FootPose, yaw: float) -> FootPose:
        """A foot that climbs onto a higher tread, moved back (against the heading ``yaw``, 1 cm at a time, at
        most ``max_foothold_shift_m``, not behind the stance foot) to the rearmost flat spot at the same height:
        its heel just past the edge margin. On a step up the stance knee on the upper tread carries the robot
        while the COM comes over it from behind, so every cm of step length costs knee torque (Atlas: a 5 cm
        riser with the upper foothold 2 cm beyond the edge margin already saturates the -300 N m knee).

        On a terrain each spot is the sole on its resting plane (`locoqp.planning.footholds.resting_pose`: the
        plane of the corners that carry it, at the foot's own yaw), and a spot whose resting plane hangs a corner
        higher than ``p``'s (or than the rest-gap tolerance) ends the search: a least-squares plane there put
        a tenth of Atlas' 5 cm rough-ground footholds off their resting plane (corners sinking in, others hanging).
        On a level tread the resting plane is the tread, as before."""
        L = self.limits
        c, s = math.cos(yaw), math.sin(yaw)
        on_terrain = self.height_fn is not None
        gap_max = max(resting_pose(self, p.side, p.position[0], p.position[1], p.yaw)[1], REST_GAP_TOLERANCE_M) \
            if on_terrain else 0.0
        best = p
        for k in range(1, int(round(L.max_foothold_shift_m / 0.01)) + 1):
            px, py = p.position[0] - 0.01 * k * c, p.position[1] - 0.01 * k * s
            if c * (px - stance.position[0]) + s * (py - stance.position[1]) < -1e-9:
                break
            if on_terrain:
                pose, gap, ok = resting_pose(self, p.side, px, py, p.yaw)
                ok = ok and gap <= gap_max + 1e-9
            else:
                z, pitch, roll, resid = self._fit(px, py, p.yaw)
                pose, ok = FootPose(p.side, np.array([px, py, z]), p.yaw, pitch, roll), self._is_flat(pitch, roll, resid)
            if not (ok and abs(pose.position[2] - p.position[2]) <= 1e-3):
                break
            best = pose
        return best

    # ---------------------------------------------------------------- checks
    def _check_trailing_climb(self, start: FootPose, stance: FootPose, swing: FootPose, what: str) -> None:
        """A trailing foot that climbs a riser onto the stance foot's tread lands at most ``_TRAILING_CLIMB_STEPS``
        (3/4) of a step length ahead of it (a retryable ``max_step_length_m`` violation: the planner adds a step).
        It leaves the lower tread on its toes while the COM rises over the stance foot, and a longer swing from
        there is more than its leg reaches: Talos, 20 cm up with the riser 0.32 m ahead and the goal 0.75 m,
        planned the trailing foot 0.28 m ahead (a 0.58 m swing up), and its toes lost the lower tread; 0.18-0.22 m
        ahead walked in every layout. At 1/2 a step length, goals 0.65 m ahead took a shuffle step on the lower
        level first, and one of those fell."""
        L = self.limits
        rise = riser_rise_m(start, swing, L)  # 0 between tilted footholds, as on rough ground
        if rise <= 0.0 or abs(swing.position[2] - stance.position[2]) > _STEP_UP_M:
            return
        c, s = math.cos(stance.yaw), math.sin(stance.yaw)
        d = swing.position - stance.position
        fwd = c * d[0] + s * d[1]
        if fwd > _TRAILING_CLIMB_STEPS * L.max_step_length_m + 1e-9:
            raise FootstepPlanningError(f"{what}: a trailing foot climbing {rise:.3f} m lands {fwd:.3f} m ahead of the "
                                        f"stance foot > {_TRAILING_CLIMB_STEPS} max_step_length_m", "max_step_length_m")

    def _check_split_pair(self, opening: FootPose, closing: FootPose, what: str) -> None:
        """The two feet of a pair (side steps, turns, short goals: both step to one body pose) end on one tread: a
        pair that the foothold search split across a riser (one foot shifted back onto the lower tread, the other
        forward onto the upper one) is a retryable ``max_step_length_m`` violation, so the planner takes one more
        body pose. Such a pair's closing foot is no closing step: Atlas, 20 cm up with the riser 0.32 m ahead and the
        goal 0.65 m, got its closing foot a 0.49 m swing up the riser from 0.12 m behind the stance foot (its stance
        foot yawed 0.1 rad while the swing leg swept forward, and the walk fell), and the trailing foot next a 0.52 m
        swing up, where with the pair on one tread the feet climb one after the other from side by side."""
        if riser_rise_m(opening, closing, self.limits) != 0.0:
            raise FootstepPlanningError(f"{what}: the pair's feet end on treads {closing.position[2] - opening.position[2]:+.3f} m "
                                        "apart (split across a riser)", "max_step_length_m")

    def check_step(self, stance: FootPose, swing: FootPose, what: str = "step") -> None:
        """Raises FootstepPlanningError if placing ``swing`` while standing on ``stance`` breaks a limit."""
        L = self.limits
        if swing.side is stance.side:
            raise FootstepPlanningError(f"{what}: swing and stance foot are both {swing.side.value}")
        c, s = math.cos(stance.yaw), math.sin(stance.yaw)
        d = swing.position - stance.position
        fwd = c * d[0] + s * d[1]
        lat = (-s * d[0] + c * d[1]) * swing.side.sign
        dyaw = wrap_angle(swing.yaw - stance.yaw)
        dz = d[2]
        tol = 1e-9
        if fwd > L.max_step_length_m + tol:
            raise FootstepPlanningError(f"{what}: step length {fwd:.3f} m > max_step_length_m={L.max_step_length_m}", "max_step_length_m")
        if -fwd > L.max_step_back_m + tol:
            raise FootstepPlanningError(f"{what}: backward step {-fwd:.3f} m > max_step_back_m={L.max_step_back_m}", "max_step_back_m")
        if lat > L.max_step_width_m + tol:
            raise FootstepPlanningError(f"{what}: step width {lat:.3f} m > max_step_width_m={L.max_step_width_m}", "max_step_width_m")
        if lat < L.min_step_width_m - tol:
            raise FootstepPlanningError(f"{what}: step width {lat:.3f} m < min_step_width_m={L.min_step_width_m}", "min_step_width_m")
        if abs(dyaw) > L.max_step_yaw_rad + tol:
            raise FootstepPlanningError(f"{what}: yaw change {dyaw:.3f} rad exceeds max_step_yaw_rad={L.max_step_yaw_rad}", "max_step_yaw_rad")
        if dz > L.max_step_up_m + tol:
            raise FootstepPlanningError(f"{what}: step up {dz:.3f} m > max_step_up_m={L.max_step_up_m}", "max_step_up_m")
        if -dz > L.max_step_down_m + tol:
            raise FootstepPlanningError(f"{what}: step down {-dz:.3f} m > max_step_down_m={L.max_step_down_m}", "max_step_down_m")

    # ---------------------------------------------------------------- timing
    def _timed(self, left: FootPose, right: FootPose, poses: Sequence[FootPose], t_start_s: float) -> FootstepPlan:
        L = self.limits
        feet = {Side.LEFT: left, Side.RIGHT: right}
        steps = []
        t = t_start_s + L.initial_double_support_s
        for i, p in enumerate(poses):
            steps.append(Footstep(p.side, p.position, p.yaw, p.pitch, p.roll, t, t + L.single_support_s, feet[p.side], i))
            down = riser_rise_m(feet[p.side], p, L) < 0.0
            feet[p.side] = p
            t += L.single_support_s + (max(L.double_support_s, L.step_down_double_support_s) if down else L.double_support_s)
        return FootstepPlan(left, right, tuple(steps), t_start_s, L)

    # ---------------------------------------------------------------- explicit steps
    def plan_steps(self, left: FootPose, right: FootPose, steps: Iterable, t_start_s: float = 0.0,
                   use_terrain: bool = True) -> FootstepPlan:
        """Validates and times an explicit list of steps. Each item is a FootPose, or (side, x, y, yaw)
        [+ z]. Without z (or with ``use_terrain``) the height, pitch and roll come from the terrain; a
        foothold that is not flat is refused (not moved: explicit steps are the user's intent)."""
        left, right = self._initial(left, Side.LEFT), self._initial(right, Side.RIGHT)
        feet = {Side.LEFT: left, Side.RIGHT: right}
        out = []
        for i, item in enumerate(steps):
            what = f"explicit step {i}"
            if isinstance(item, FootPose):
                side, x, y, yaw, z = item.side, item.position[0], item.position[1], item.yaw, item.position[2]
                pose = item.pose() if isinstance(item, Footstep) else item
            else:
                if len(item) not in (4, 5):
                    raise FootstepPlanningError(f"{what}: expected (side, x, y, yaw[, z]), got {item!r}")
                side, x, y, yaw = Side(item[0]), float(item[1]), float(item[2]), float(item[3])
                z = float(item[4]) if len(item) == 5 else None
                pose = None
            if use_terrain or pose is None:
                fh = self.foothold(side, x, y, yaw, shift=False, what=what)
                if z is not None and not use_terrain:
                    fh = replace(fh, position=np.array([x, y, z]))
                pose = fh
            self.check_step(feet[side.other], pose, what)
            feet[side] = pose
            out.append(pose)
        return self._timed(left, right, out, t_start_s)

    # ---------------------------------------------------------------- velocity command
    def plan_velocity(self, left: FootPose, right: FootPose, vx_mps: float, vy_mps: float, yaw_rate_radps: float,
                      n_steps: int, t_start_s: float = 0.0) -> FootstepPlan:
        """Steps that move the body at a constant velocity (vx, vy in the body frame, m/s; yaw rate rad/s)
        for ``n_steps`` steps, then a closing step that brings the feet side by side.
        Mostly forward/backward commands alternate feet; mostly sideways or turning ones step in pairs
        (opening foot first), at one body increment per pair. Refuses a command beyond the limits."""
        if n_steps < 1:
            raise FootstepPlanningError(f"plan_velocity: n_steps must be >= 1, got {n_steps}")
        L = self.limits
        left, right = self._initial(left, Side.LEFT), self._initial(right, Side.RIGHT)
        T = L.step_duration_s
        b0 = self._body(left, right)
        dx, dy, dth = vx_mps * T, vy_mps * T, yaw_rate_radps * T
        what = f"velocity command (vx={vx_mps}, vy={vy_mps}, yaw_rate={yaw_rate_radps})"
        pairs = abs(dx) < max(abs(dy), abs(dth) * L.nominal_step_width_m)
        bodies = []
        b = _Body(b0.x, b0.y, b0.yaw)
        n_body = (n_steps + 1) // 2 if pairs else n_steps
        k = 2.0 if pairs else 1.0
        for _ in range(n_body):
            c, s = math.cos(b.yaw), math.sin(b.yaw)
            b = _Body(b.x + k * (c * dx - s * dy), b.y + k * (s * dx + c * dy), b.yaw + k * dth)
            bodies.append(b)
        first = self._opening_side(dy, dth) if pairs else (Side.LEFT if (dth > 0 or (dth == 0 and dy > 0)) else Side.RIGHT)
        poses = self._place(left, right, b0, bodies, pairs, first, shift=True, what=what)
        return self._timed(left, right, poses, t_start_s)

    # ---------------------------------------------------------------- goal pose
    def plan_to_goal(self, left: FootPose, right: FootPose, goal, t_start_s: float = 0.0,
                     omni_radius_m: float | None = None, max_curve_heading_rad: float = 1.0,
                     close_wide_stance: bool | None = None) -> FootstepPlan:
        """Steps that bring the body frame (midway between the feet, their mean yaw) to ``goal = (x, y, yaw)``
        (world, m, rad), feet side by side at the nominal width at the end.

        Goals within ``omni_radius_m`` (default: two step lengths) are reached by one omnidirectional phase
        (side steps, back steps, turns in place). Farther goals: turn in place toward the goal if it lies
        more than ``max_curve_heading_rad`` off the current heading, walk a curve (cubic Hermite from the
        current heading to the goal heading), turn in place to the goal yaw if needed.

        close_wide_stance: first bring the foot farther from the goal back beside the other when the feet are more
        than max_step_width_m apart sideways (a push-recovery step may leave them as far apart as the hips allow);
        None: only when the plan from the stance as it is fails.
        """
        if close_wide_stance is None:
            args = (left, right, goal, t_start_s, omni_radius_m, max_curve_heading_rad)
            try:
                return self.plan_to_goal(*args, close_wide_stance=False)
            except FootstepPlanningError:
                wide = isinstance(left, FootPose) and isinstance(right, FootPose) and len(goal) >= 2 and \
                    self._closing_step(left, right, goal[:2]) is not None
                if not wide:
                    raise
                return self.plan_to_goal(*args, close_wide_stance=True)
        L = self.limits
        left, right = self._initial(left, Side.LEFT), self._initial(right, Side.RIGHT)
        gx, gy, gyaw = (float(v) for v in goal)
        what = f"goal (x={gx:.3f}, y={gy:.3f}, yaw={gyaw:.3f})"
        if not all(math.isfinite(v) for v in (gx, gy, gyaw)):
            raise FootstepPlanningError(f"{what}: goal must be finite")
        b0 = self._body(left, right)
        if omni_radius_m is None:
            omni_radius_m = 2.0 * L.max_step_length_m
        dxw, dyw = gx - b0.x, gy - b0.y
        dist = math.hypot(dxw, dyw)
        heading = math.atan2(dyw, dxw) if dist > 1e-9 else b0.yaw
        poses: list = []
        feet = {Side.LEFT: left, Side.RIGHT: right}
        cur = b0
        closing = self._closing_step(left, right, (gx, gy)) if close_wide_stance else None
        if closing is not None:  # from a stance wider than the gait allows (a recovery step may be wider)
            poses.append(closing)
            feet[closing.side] = closing
            cur = self._body(feet[Side.LEFT], feet[Side.RIGHT])

        def run_phase(make_bodies, pairs, first, n_min):
            nonlocal cur
            last_err = None
            retryable = ("max_step_length_m", "max_step_back_m", "max_step_width_m", "min_step_width_m",
                         "max_step_yaw_rad", "flatness_tolerance_m")
            n0 = max(1, n_min)
            for n in range(n0, min(L.max_steps, n0 + 30) + 1):
                bodies = make_bodies(n)
                try:
                    ph = self._place(feet[Side.LEFT], feet[Side.RIGHT], cur, bodies, pairs, first, shift=True, what=what)
                except FootstepPlanningError as e:
                    if e.limit in retryable:
                        last_err = e
                        continue
                    raise
                if len(poses) + len(ph) > L.max_steps:
                    break
                for p in ph:
                    feet[p.side] = p
                poses.extend(ph)
                cur = bodies[-1]
                return
            if last_err is not None and last_err.limit == "flatness_tolerance_m":
                raise last_err
            raise FootstepPlanningError(
                f"{what} is unreachable within max_steps={L.max_steps}" + (f" (last violation: {last_err})" if last_err else ""),
                "max_steps",
            )

        def omni(target: _Body):
            dx, dy = target.x - cur.x, target.y - cur.y
            c, s = math.cos(cur.yaw), math.sin(cur.yaw)
            lx, ly = c * dx + s * dy, -s * dx + c * dy  # in the current body frame
            dth = wrap_angle(target.yaw - cur.yaw)
            if math.hypot(lx, ly) < 1e-6 and abs(dth) < 1e-6:
                return
            lat_cap = 0.9 * (L.max_step_width_m - L.nominal_step_width_m)
            n_min = max(
                math.ceil(abs(lx) / (0.9 * (L.max_step_length_m if lx > 0 else max(L.max_step_back_m, 1e-3)))),
                math.ceil(abs(ly) / max(lat_cap, 1e-3)),
                math.ceil(abs(dth) / (0.9 * L.max_step_yaw_rad)),
            )
            start = _Body(cur.x, cur.y, cur.yaw)

            def make(n):
                return [_Body(start.x + dx * k / n, start.y + dy * k / n, start.yaw + dth * k / n) for k in range(1, n + 1)]

            run_phase(make, True, self._opening_side(ly, dth), n_min)

        def curve(h0: float, hg: float):
            p0, p1 = np.array([cur.x, cur.y]), np.array([gx, gy])
            d = float(np.linalg.norm(p1 - p0))
            t0, t1 = d * np.array([math.cos(h0), math.sin(h0)]), d * np.array([math.cos(hg), math.sin(hg)])
            u = np.linspace(0.0, 1.0, 401)[:, None]
            h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
            pts = h00 * p0 + h10 * t0 + h01 * p1 + h11 * t1
            dh00, dh10, dh01, dh11 = 6 * u**2 - 6 * u, 3 * u**2 - 4 * u + 1, -6 * u**2 + 6 * u, 3 * u**2 - 2 * u
            tan = dh00 * p0 + dh10 * t0 + dh01 * p1 + dh11 * t1
            yaw = np.unwrap(np.arctan2(tan[:, 1], tan[:, 0]))
            yaw += cur.yaw - yaw[0] + wrap_angle(h0 - cur.yaw)  # continuous with the current yaw
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
            total_turn = float(np.sum(np.abs(np.diff(yaw))))
            n_min = max(math.ceil(arc[-1] / (0.9 * L.max_step_length_m)), math.ceil(total_turn / (0.9 * L.max_step_yaw_rad)))

            def make(n):
                sk = arc[-1] * np.arange(1, n + 1) / n
                xs, ys, ths = np.interp(sk, arc, pts[:, 0]), np.interp(sk, arc, pts[:, 1]), np.interp(sk, arc, yaw)
                return [_Body(float(a), float(b), float(c)) for a, b, c in zip(xs, ys, ths)]

            turn = wrap_angle(hg - h0)
            if abs(turn) > 1e-3:
                first = Side.LEFT if turn > 0 else Side.RIGHT
            else:
                first = Side.LEFT if wrap_angle(heading - cur.yaw) > 0 else Side.RIGHT
            run_phase(make, False, first, n_min)

        if dist <= omni_radius_m:
            omni(_Body(gx, gy, b0.yaw + wrap_angle(gyaw - b0.yaw)))
        else:
            h0 = b0.yaw if abs(wrap_angle(heading - b0.yaw)) <= max_curve_heading_rad else heading
            hg = gyaw if abs(wrap_angle(gyaw - heading)) <= max_curve_heading_rad else heading
            if abs(wrap_angle(h0 - b0.yaw)) > 1e-6:
                omni(_Body(cur.x, cur.y, cur.yaw + wrap_angle(h0 - cur.yaw)))
            curve(h0, hg)
            if abs(wrap_angle(gyaw - cur.yaw)) > 1e-6:
                omni(_Body(cur.x, cur.y, cur.yaw + wrap_angle(gyaw - cur.yaw)))
        return self._timed(left, right, poses, t_start_s)

    # ---------------------------------------------------------------- helpers
    @staticmethod
    def _opening_side(lateral: float, dyaw: float) -> Side:
        if abs(lateral) > 1e-6:
            return Side.LEFT if lateral > 0 else Side.RIGHT
        return Side.LEFT if dyaw >= 0 else Side.RIGHT

    def _closing_step(self, left: FootPose, right: FootPose, goal_xy) -> FootPose | None:
        """None when the feet are at most max_step_width_m apart sideways (in the left foot's frame); else the
        step that brings the foot farther from goal_xy back beside the other, at nominal_step_width_m, level with
        it and at its yaw (a push-recovery step may leave the feet as far apart as the hips allow)."""
        L = self.limits
        c, s = math.cos(left.yaw), math.sin(left.yaw)
        d = np.asarray(right.position[:2], dtype=float) - np.asarray(left.position[:2], dtype=float)
        if s * d[0] - c * d[1] <= L.max_step_width_m:
            return None
        g = np.asarray(goal_xy, dtype=float)
        far_right = np.linalg.norm(right.position[:2] - g) > np.linalg.norm(left.position[:2] - g)
        mover, stance = (Side.RIGHT, left) if far_right else (Side.LEFT, right)
        off = -L.nominal_step_width_m if far_right else L.nominal_step_width_m
        c, s = math.cos(stance.yaw), math.sin(stance.yaw)
        x, y = stance.position[0] - s * off, stance.position[1] + c * off
        return FootPose(mover, np.array([x, y, stance.position[2]]), stance.yaw)

    def _initial(self, pose: FootPose, side: Side) -> FootPose:
        if not isinstance(pose, FootPose):
            raise FootstepPlanningError(f"initial {side.value} foot must be a FootPose, got {type(pose).__name__}")
        if pose.side is not side:
            raise FootstepPlanningError(f"initial {side.value} foot pose has side {pose.side.value}")
        return pose

    @staticmethod
    def _body(left: FootPose, right: FootPose) -> _Body:
        m = 0.5 * (left.position + right.position)
        yaw = right.yaw + 0.5 * wrap_angle(left.yaw - right.yaw)
        return _Body(float(m[0]), float(m[1]), yaw)

    def _place(self, left, right, b_start, bodies, pairs: bool, first: Side, shift: bool, what: str) -> list:
        """Footholds for a sequence of body poses (see the module doc), each checked against the limits.
        Ends with the feet side by side at the last body pose."""
        L = self.limits
        w2 = 0.5 * L.nominal_step_width_m
        feet = {Side.LEFT: left, Side.RIGHT: right}
        out = []

        def put(side: Side, b: _Body):
            c, s = math.cos(b.yaw), math.sin(b.yaw)
            x, y = b.x - s * side.sign * w2, b.y + c * side.sign * w2
            k = len(out)
            p = self.foothold(side, x, y, b.yaw, shift=shift, what=f"{what}, step {k}", stance=feet[side.other])
            if shift and p.position[2] > feet[side.other].position[2] + _STEP_UP_M:
                p = self._pull_back_step_up(p, feet[side.other], b.yaw)
            self.check_step(feet[side.other], p, f"{what}, step {k} ({side.value})")
            self._check_trailing_climb(feet[side], feet[side.other], p, f"{what}, step {k} ({side.value})")
            feet[side] = p
            out.append(p)

        if pairs:
            for k, b in enumerate(bodies):
                put(first, b)
                put(first.other, b)
                self._check_split_pair(feet[first], feet[first.other], f"{what}, pair {k}")
        else:
            side = first
            for b in bodies:
                put(side, b)
                side = side.other
            put(side, bodies[-1])  # close: feet side by side
        return out


def initial_feet(p_left, yaw_left: float, p_right, yaw_right: float) -> tuple:
    """(left, right) FootPose from positions (3,) and yaws (pitch and roll zero)."""
    return FootPose(Side.LEFT, p_left, yaw_left), FootPose(Side.RIGHT, p_right, yaw_right)
