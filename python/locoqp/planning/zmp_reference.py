"""ZMP reference from footsteps: piecewise-linear ZMP knots with double- and single-support durations.

As in the paper (Kuindersma, Permenter, Tedrake, ICRA 2014, section 5), the desired ZMP y_d(t) stays at
the stance foot during single support and moves linearly from one stance foot to the next during
double support. Walking starts and ends in double support with the ZMP between the feet::

    t_start | [initial hold] | initial DS: y_d -> stance 0 | SS 0 | DS: -> stance 1 | SS 1 | ...
            | SS n-1 | final DS: -> final ZMP | [final hold] | t_end

The result is a :class:`ZmpReference` (knot times (m,), s; knots (m, 2) in the world frame W, m),
exactly the input of :meth:`locoqp.planning.ZmpPlanner.plan`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from locoqp.planning.footsteps import riser_rise_m
from locoqp.planning.zmp import ZmpPlanningError
from locoqp.vocabulary import FOOT_NAMES, Side

__all__ = [
    "ZmpReference",
    "zmp_reference_from_support_points",
    "zmp_reference_from_footsteps",
    "zmp_reference_from_footstep_plan",
]


@dataclass(frozen=True)
class SupportInterval:
    """A phase of the reference: 'double' or 'single' support over [t_begin_s, t_end_s]; ``stance``
    is the index of the stance point for single support (None for double support)."""

    t_begin_s: float
    t_end_s: float
    kind: str
    stance: int | None = None


@dataclass(frozen=True)
class ZmpReference:
    """Piecewise-linear ZMP reference: knots (m, 2) in W (m) at strictly increasing times (m,) (s)."""

    times: np.ndarray
    knots: np.ndarray
    phases: tuple = ()

    @property
    def start_time(self) -> float:
        return float(self.times[0])

    @property
    def end_time(self) -> float:
        return float(self.times[-1])

    def at(self, t) -> np.ndarray:
        """y_d(t) by linear interpolation (held constant outside the knots); (2,) or (len(t), 2)."""
        t = np.asarray(t, dtype=float)
        out = np.stack([np.interp(t, self.times, self.knots[:, i]) for i in range(2)], axis=-1)
        return out


def _duration(name: str, value, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ZmpPlanningError(f"{name}: expected a duration (s), got {value!r}") from None
    if not np.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        raise ZmpPlanningError(f"{name}: expected a finite duration {'>=' if allow_zero else '>'} 0 (s), got {v!r}")
    return v


def _point(name: str, value) -> np.ndarray:
    p = np.asarray(value, dtype=float).reshape(-1)
    if p.shape not in ((2,), (3,)) or not np.all(np.isfinite(p)):
        raise ZmpPlanningError(f"{name}: expected a finite 2-D (or 3-D) point (m), got {value!r}")
    return p[:2].copy()


def zmp_reference_from_support_points(
    stance_points,
    *,
    initial_zmp,
    final_zmp,
    single_support_s: float,
    double_support_s: float,
    t_start: float = 0.0,
    initial_double_support_s: float | None = None,
    final_double_support_s: float | None = None,
    initial_hold_s: float = 0.0,
    final_hold_s: float = 0.0,
) -> ZmpReference:
    """ZMP knots for a sequence of single-support phases.

    Args:
        stance_points: (n, 2) ZMP location during each single-support phase (the stance foot centre), W, m.
        initial_zmp, final_zmp: (2,) ZMP at the start and at the end (between the feet), W, m.
        single_support_s, double_support_s: phase durations (s, > 0).
        initial_double_support_s, final_double_support_s: first and last double support (default
            double_support_s).
        initial_hold_s, final_hold_s: time (s, >= 0) the ZMP rests at initial_zmp / final_zmp.
    """
    pts = np.asarray(stance_points, dtype=float)
    if pts.size == 0:
        pts = pts.reshape(0, 2)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or not np.all(np.isfinite(pts)):
        raise ZmpPlanningError(f"stance_points: expected a finite (n, 2) array of points (m), got shape {pts.shape}")
    pts = pts[:, :2]
    y0 = _point("initial_zmp", initial_zmp)
    yf = _point("final_zmp", final_zmp)
    ss = _duration("single_support_s", single_support_s)
    ds = _duration("double_support_s", double_support_s)
    ds0 = ds if initial_double_support_s is None else _duration("initial_double_support_s", initial_double_support_s)
    dsf = ds if final_double_support_s is None else _duration("final_double_support_s", final_double_support_s)
    h0 = _duration("initial_hold_s", initial_hold_s, allow_zero=True)
    hf = _duration("final_hold_s", final_hold_s, allow_zero=True)
    try:
        t = float(t_start)
    except (TypeError, ValueError):
        raise ZmpPlanningError(f"t_start: expected a time (s), got {t_start!r}") from None
    if not np.isfinite(t):
        raise ZmpPlanningError("t_start: must be finite")

    times, knots, phases = [t], [y0], []
    if h0 > 0.0:
        phases.append(SupportInterval(t, t + h0, "double"))
        t += h0
        times.append(t), knots.append(y0)
    for k, p in enumerate(pts):
        d = ds0 if k == 0 else ds
        phases.append(SupportInterval(t, t + d, "double"))
        t += d
        times.append(t), knots.append(p)
        phases.append(SupportInterval(t, t + ss, "single", k))
        t += ss
        times.append(t), knots.append(p)
    phases.append(SupportInterval(t, t + dsf, "double"))
    t += dsf
    times.append(t), knots.append(yf)
    if hf > 0.0:
        phases.append(SupportInterval(t, t + hf, "double"))
        t += hf
        times.append(t), knots.append(yf)
    return ZmpReference(np.array(times), np.array(knots), tuple(phases))


def zmp_reference_from_footsteps(
    landings,
    initial_left,
    initial_right,
    *,
    first_swing: str = "left",
    **timing,
) -> ZmpReference:
    """ZMP knots for alternating footsteps.

    Args:
        landings: (n, 2) (or (n, 3)) where each step puts its foot, in order; sides alternate starting
            with ``first_swing`` ('left' or 'right'). W, m.
        initial_left, initial_right: initial foot centres (2,) (or (3,)), W, m.
        first_swing: the foot that steps first.
        **timing: single_support_s, double_support_s and the optional arguments of
            :func:`zmp_reference_from_support_points`.

    The stance during step k is the other foot's latest position; the walk starts and ends with the
    ZMP midway between the feet.
    """
    if first_swing not in FOOT_NAMES:
        raise ZmpPlanningError(f"first_swing: expected one of {FOOT_NAMES}, got {first_swing!r}")
    L = _point("initial_left", initial_left)
    R = _point("initial_right", initial_right)
    land = np.asarray(landings, dtype=float)
    if land.size == 0:
        land = land.reshape(0, 2)
    if land.ndim != 2 or land.shape[1] not in (2, 3) or not np.all(np.isfinite(land)):
        raise ZmpPlanningError(f"landings: expected a finite (n, 2) array of foot positions (m), got shape {land.shape}")
    feet = {Side.LEFT: L, Side.RIGHT: R}
    side = Side(first_swing)
    stance = []
    for p in land[:, :2]:
        other = side.other
        stance.append(feet[other].copy())
        feet[side] = p.copy()
        side = other
    return zmp_reference_from_support_points(
        np.array(stance).reshape(-1, 2),
        initial_zmp=0.5 * (L + R),
        final_zmp=0.5 * (feet[Side.LEFT] + feet[Side.RIGHT]),
        **timing,
    )


def _foot_centre(pose, polygon) -> np.ndarray:
    if polygon is not None and hasattr(pose, "polygon_world"):
        return np.asarray(pose.polygon_world(np.asarray(polygon, dtype=float)), dtype=float)[:, :2].mean(axis=0)
    return np.asarray(pose.position, dtype=float)[:2].copy()


def zmp_reference_from_footstep_plan(footstep_plan, foot_polygon: Sequence | None = None, final_hold_s: float = 0.0) -> ZmpReference:
    """ZMP knots for a timed footstep plan (``locoqp.planning.footsteps.FootstepPlan`` or anything with
    a ``phases()`` method returning phases with ``t_begin_s``, ``t_end_s``, ``stance`` (foot poses with
    ``position``) and ``swing`` (None in double support)).

    The ZMP sits at the stance foot's centre (the centroid of ``foot_polygon``, given in the foot frame;
    default ``footstep_plan.limits.foot_polygon`` if present, else the foot frame origin) in single
    support, moves linearly during double support, and starts and ends midway between the feet. While the
    swing foot steps down a riser (``locoqp.planning.footsteps.riser_rise_m`` from where it left to where it lands
    < 0: level treads at least ``limits.toe_off_min_rise_m`` apart), the single-support ZMP lies
    ``limits.step_down_zmp_shift_m`` ahead of that centre, along the stance foot's x axis; while the trailing foot
    climbs a riser (from below both the stance foot and its landing), ``limits.climb_zmp_back_m`` behind it.
    """
    limits = getattr(footstep_plan, "limits", None)
    if foot_polygon is None:
        foot_polygon = getattr(limits, "foot_polygon", None)
    shift_m = float(getattr(limits, "step_down_zmp_shift_m", 0.0))
    back_m = float(getattr(limits, "climb_zmp_back_m", 0.0))
    hf = _duration("final_hold_s", final_hold_s, allow_zero=True)
    phases = list(footstep_plan.phases())
    if not phases:
        raise ZmpPlanningError("footstep_plan: has no support phases")
    times, knots, out = [], [], []

    def add(t, y):
        if times and t <= times[-1] + 1e-12:
            if np.allclose(y, knots[-1]):
                return
            raise ZmpPlanningError(f"footstep_plan: the ZMP would jump at t = {t} s (a double support of zero duration)")
        times.append(float(t)), knots.append(np.asarray(y, dtype=float))

    first = phases[0]
    if first.swing is None:
        add(first.t_begin_s, np.mean([_foot_centre(p, foot_polygon) for p in first.stance], axis=0))
    for k, ph in enumerate(phases):
        if ph.swing is None:
            out.append(SupportInterval(ph.t_begin_s, ph.t_end_s, "double"))
            if k == len(phases) - 1:
                add(ph.t_end_s, np.mean([_foot_centre(p, foot_polygon) for p in ph.stance], axis=0))
        else:
            c = _foot_centre(ph.stance[0], foot_polygon)
            if shift_m and riser_rise_m(ph.swing.start, ph.swing, limits) < 0.0:  # a step down a riser
                c = c + shift_m * np.asarray(ph.stance[0].rotation, dtype=float)[:2, 0]
            elif back_m and riser_rise_m(ph.swing.start, ph.swing, limits) > 0.0 and \
                    riser_rise_m(ph.swing.start, ph.stance[0], limits) > 0.0:  # the trailing foot climbs
                c = c - back_m * np.asarray(ph.stance[0].rotation, dtype=float)[:2, 0]
            out.append(SupportInterval(ph.t_begin_s, ph.t_end_s, "single", k))
            add(ph.t_begin_s, c)
            add(ph.t_end_s, c)
    if hf > 0.0:
        add(times[-1] + hf, knots[-1])
    if len(times) < 2:
        raise ZmpPlanningError("footstep_plan: spans no time (need at least two ZMP knots)")
    return ZmpReference(np.array(times), np.array(knots), tuple(out))
