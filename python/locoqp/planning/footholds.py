"""Footholds on uneven ground: where a rigid sole comes to rest, and which of its corners carry it.

The simulated (and a real) sole touches the ground at its contact points only (the corners of the sole
polygon). Set down at (x, y, yaw) on a terrain z = h(x, y), a rigid sole rests on the *resting plane*:
in the yawed foot frame with corner coordinates (u_i, v_i) and terrain heights h_i under them, the plane
z = a + b u + c v that is lowest at the load point (u_0, v_0) (the sole centre, where the foot's weight
acts) among the planes on or above every corner:

    minimize  a + b u_0 + c v_0    subject to   a + b u_i + c v_i >= h_i   for every corner i.

A linear programme in (a, b, c) whose optimum is a plane through three corners (a facet of the upper
convex hull of the lifted corners (u_i, v_i, h_i) above the load point); found here by enumerating the
corner triples. The corners on the plane carry the foot; every other corner hangs ``gap`` above the ground
(the largest is `RestingSupport.gap_m`). A rectangular sole on a twisted patch (h_1 - h_2 + h_3 - h_4 != 0
for the corners in order) rests on the three corners of its high diagonal and rocks over that diagonal
when the centre of pressure crosses it: a gap of a few mm is what made the rough-ground walks fall.

`choose_foothold` plans a step's foothold from these: among the planner's candidate offsets (nearest
first), each at the planned yaw and, where that hangs a corner, turned by the yaw changes ``rest_yaws_rad``
(smallest first), the first within ``rest_search_m`` whose footprint passes the planner's flatness check,
whose resting plane is within the pitch / roll limits, whose gap is at most ``rest_gap_tolerance_m`` and
whose step passes the planner's step limits (width, length, ...); failing that, the one with the smallest
gap within ``rest_search_m``, or beyond it the nearest that passes the checks. A candidate is at most
``rest_along_m`` from the nominal spot along the foot (moved 10 cm back, the next step grew beyond the step
length limit). Atlas, 50 seeds x 10 steps: a 6 cm search at the planned yaw left 25 % of the footholds on three
corners at 3 cm (gap > 1.05 mm; p90 2.2 mm) and 33 % at 5 cm (p90 3.9 mm); 10 cm (6 cm along) with +/-0.05, 0.1
rad leave 18 % (p90 1.8 mm) and 27 % (p90 3.0 mm). The foot is planned ON its resting
plane (height, pitch and roll of the plane, not of a least-squares fit that lets some corners sink in and
others hang).

Frames and units: world frame W (z up), m, rad; the yawed foot frame has x forward along the foot's yaw;
pitch and roll as in `locoqp.planning.footsteps` (R_WF = Rz(yaw) Ry(pitch) Rx(roll)).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from locoqp.errors import FootstepPlanningError
from locoqp.vocabulary import FootPose, Side

REST_GAP_TOLERANCE_M = 0.001  # a corner hanging less than this is pressed down by the soft contact under load
REST_SEARCH_M = 0.10  # how far from the nominal foothold a spot with a small gap is looked for (was 0.06)
REST_ALONG_M = 0.06  # ... and at most this far along the foot (a longer shift made the next step too long)
REST_YAWS_RAD = (0.0, 0.05, -0.05, 0.1, -0.1)  # yaw changes of the foot (rad) tried at each spot, the planned yaw first
_ON_PLANE_M = 1e-6  # a corner this close to the resting plane carries the foot


@dataclass(frozen=True)
class RestingSupport:
    """The resting plane of a rigid sole (see the module doc), in the yawed foot frame at the sole centre.

    z_m: plane height at the sole centre (W z, m); slope_u, slope_v: dz/du, dz/dv; carrying: bool per
    corner, on the plane; gap_m: the largest height of a corner above the terrain under it (0: all carry).
    """

    z_m: float
    slope_u: float
    slope_v: float
    carrying: np.ndarray
    gap_m: float

    @property
    def pitch_rad(self) -> float:
        return -math.atan(self.slope_u)

    @property
    def roll_rad(self) -> float:
        return math.atan(self.slope_v * math.cos(self.pitch_rad))


def corners_world(corners_F: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """(k, 2) W x-y of the sole corners (k, 2) (yawed foot frame, about the sole centre) at (x, y, yaw)."""
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = corners_F[:, 0], corners_F[:, 1]
    return np.column_stack([x + c * u - s * v, y + s * u + c * v])


def _resting_planes(P: np.ndarray, h: np.ndarray, load_F) -> tuple:
    """Batched resting planes: corners P (k, 2), heights h (m, k) -> (z at the load point (m,), coef (m, 3) of
    z = a + b u + c v, height of each corner above its terrain (m, k))."""
    M = np.column_stack([np.ones(len(P)), P])
    load = np.array([1.0, float(load_F[0]), float(load_F[1])])
    m = h.shape[0]
    best_z = np.full(m, np.inf)
    best_coef = np.zeros((m, 3))
    for tri in itertools.combinations(range(len(P)), 3):
        A = M[list(tri)]
        if abs(np.linalg.det(A)) < 1e-12:  # collinear corners span no plane
            continue
        coef = np.linalg.solve(A, h[:, list(tri)].T).T  # (m, 3)
        ok = ((coef @ M.T - h).min(axis=1) >= -1e-9) & (coef @ load < best_z - 1e-12)  # no corner sinks in
        best_z = np.where(ok, coef @ load, best_z)
        best_coef[ok] = coef[ok]
    if not np.all(np.isfinite(best_z)):  # unreachable for three non-collinear corners (the LP is bounded)
        raise ValueError("resting_support: the corners are collinear")
    return best_z, best_coef, np.maximum(best_coef @ M.T - h, 0.0)


def resting_support(corners_F: np.ndarray, heights_m: np.ndarray, load_F=(0.0, 0.0)) -> RestingSupport:
    """The resting plane of a sole with corners (k >= 3, 2) over terrain heights (k,) (see the module doc)."""
    P = np.asarray(corners_F, dtype=float)
    h = np.asarray(heights_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2 or P.shape[0] < 3 or h.shape != (P.shape[0],):
        raise ValueError(f"resting_support: expected corners (k >= 3, 2) and heights (k,), got {P.shape}, {h.shape}")
    z, coef, above = _resting_planes(P, h[None, :], load_F)
    return RestingSupport(float(z[0]), float(coef[0, 1]), float(coef[0, 2]), above[0] <= _ON_PLANE_M,
                          float(above[0].max()))


def resting_support_at(planner, x: float, y: float, yaw: float) -> RestingSupport:
    """The resting plane of the planner's sole polygon set down at (x, y, yaw) on its terrain."""
    poly = planner._poly
    xy = corners_world(poly, x, y, yaw)
    return resting_support(poly, planner.terrain_height(xy[:, 0], xy[:, 1]).reshape(-1))


def _candidates(planner, px: np.ndarray, py: np.ndarray, yaw: float) -> tuple:
    """For sole centres (px, py) (k,) (W, m) at `yaw`: W x, y, resting height, pitch, roll and gap of each candidate,
    and whether it passes the planner's flatness check and the pitch / roll limits."""
    L = planner.limits
    c, s = math.cos(yaw), math.sin(yaw)
    # the planner's flatness check of the inflated footprint (its least-squares plane), for all candidates
    su, sv = planner._samples[:, 0], planner._samples[:, 1]
    z = planner.terrain_height(px[:, None] + c * su - s * sv, py[:, None] + s * su + c * sv).reshape(len(px), -1)
    fit = z @ planner._fit_pinv.T
    resid = np.abs(fit @ planner._fit_matrix.T - z).max(axis=1)
    fit_pitch = -np.arctan(fit[:, 1])
    fit_roll = np.arctan(fit[:, 2] * np.cos(fit_pitch))
    # the resting planes of the sole's corners
    P = planner._poly
    h = planner.terrain_height(px[:, None] + c * P[:, 0] - s * P[:, 1],
                               py[:, None] + s * P[:, 0] + c * P[:, 1]).reshape(len(px), -1)
    rz, coef, above = _resting_planes(P, h, (0.0, 0.0))
    pitch = -np.arctan(coef[:, 1])
    roll = np.arctan(coef[:, 2] * np.cos(pitch))
    ok = ((resid <= L.flatness_tolerance_m) & (np.abs(fit_pitch) <= L.max_foot_pitch_rad)
          & (np.abs(fit_roll) <= L.max_foot_roll_rad) & (np.abs(pitch) <= L.max_foot_pitch_rad)
          & (np.abs(roll) <= L.max_foot_roll_rad))
    return px, py, rz, pitch, roll, above.max(axis=1), ok


def resting_pose(planner, side: Side, x: float, y: float, yaw: float) -> tuple:
    """The sole set down at (x, y, yaw) on its resting plane (a `FootPose` with the plane's height, pitch and roll),
    the plane's gap (m) and whether it passes the planner's flatness check and the pitch / roll limits."""
    _, _, rz, pitch, roll, gap, ok = _candidates(planner, np.array([x], dtype=float), np.array([y], dtype=float), yaw)
    return FootPose(side, np.array([x, y, rz[0]]), yaw, float(pitch[0]), float(roll[0])), float(gap[0]), bool(ok[0])


def choose_foothold(planner, side: Side, x: float, y: float, yaw: float, offsets, stance: FootPose | None,
                    what: str, rest_gap_tolerance_m: float = REST_GAP_TOLERANCE_M,
                    rest_search_m: float | None = None, rest_yaws_rad=None,
                    rest_along_m: float | None = None):
    """The foothold of a step near (x, y, yaw) (see the module doc), or None when no candidate offset
    (du, dv) (m, in the yawed frame, the planner's search order, nearest first) passes the footprint and
    step checks. A small gap is searched for within ``rest_search_m`` of (x, y) only (a foot moved further
    makes the next step longer): the first with gap <= rest_gap_tolerance_m, else the smallest gap there;
    with none there, the nearest candidate further out that passes the checks. rest_yaws_rad: the yaw changes
    tried (its first entry 0: the planned yaw), a turned candidate only where the planned yaw passes the checks
    with a gap above the tolerance (on level treads the foot keeps its yaw). rest_along_m: the largest shift
    along the foot of a spot searched for its gap. None: the module's defaults.

    planner: a `locoqp.planning.FootstepPlanner` (its terrain, limits, footprint samples and `check_step`);
    stance: the stance foot of the step (None: no step check)."""
    rest_yaws_rad = REST_YAWS_RAD if rest_yaws_rad is None else rest_yaws_rad
    rest_search_m = REST_SEARCH_M if rest_search_m is None else rest_search_m
    rest_along_m = REST_ALONG_M if rest_along_m is None else rest_along_m
    off = np.asarray(offsets, dtype=float).reshape(-1, 2)
    c, s = math.cos(yaw), math.sin(yaw)
    px0, py0 = x + c * off[:, 0] - s * off[:, 1], y + s * off[:, 0] + c * off[:, 1]
    cands = [_candidates(planner, px0, py0, yaw + dyaw) for dyaw in rest_yaws_rad]
    dist = np.tile(np.hypot(off[:, 0], off[:, 1]), len(cands))
    turn = np.repeat(np.abs(np.asarray(rest_yaws_rad, dtype=float)), len(off))
    px, py, rz, pitch, roll, gap, ok = (np.concatenate([c[k] for c in cands]) for k in range(7))
    # a turned foot only where the planned yaw passes the checks but hangs a corner (never on level treads)
    n = len(off)
    ok[n:] &= np.tile(ok[:n] & (gap[:n] > rest_gap_tolerance_m), len(cands) - 1)
    yaws = np.repeat(yaw + np.asarray(rest_yaws_rad, dtype=float), len(off))
    order = np.lexsort((turn, dist))  # nearest first, the planned yaw first among equals
    # a spot moved along the foot by more than rest_along_m lengthens the next step beyond the limits
    along = np.tile(np.abs(off[:, 0]), len(cands))
    near = (dist <= rest_search_m + 1e-9) & (along <= rest_along_m + 1e-9)
    best = None  # (gap, pose): the smallest gap near (x, y)
    for i in order[ok[order]].tolist():
        if best is not None and not near[i]:
            return best[1]
        pose = FootPose(side, np.array([px[i], py[i], rz[i]]), float(yaws[i]), float(pitch[i]), float(roll[i]))
        if stance is not None:
            try:
                planner.check_step(stance, pose, what)
            except FootstepPlanningError:
                continue
        if not near[i] or gap[i] <= rest_gap_tolerance_m:
            return pose
        if best is None or gap[i] < best[0]:
            best = (gap[i], pose)
    return None if best is None else best[1]


__all__ = ["REST_GAP_TOLERANCE_M", "REST_SEARCH_M", "REST_YAWS_RAD", "RestingSupport", "choose_foothold", "corners_world",
           "resting_pose", "resting_support", "resting_support_at"]
