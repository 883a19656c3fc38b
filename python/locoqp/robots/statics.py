"""The sole centre the ankles can hold: where footsteps put the ZMP, within the ankle joints' torque limits.

Standing on one foot, statically, the ground pushes with the weight m g z_hat at the centre of pressure p (in the
sole plane). About a joint below the knee with axis u through o (both in the foot frame F, z_F the sole normal),
that force has the moment m g u . ((p - o) x z_hat) = m g n . (p - o), n = z_hat x u = (-u_y, u_x); the joint holds
it with the torque tau = -m g n . (p - o) (the joint acts on the foot side of the chain). Its limits
tau_min <= tau <= tau_max make a slab of the sole plane:

    -tau_max / (m g)  <=  n . (p - o)  <=  -tau_min / (m g).

The sole centre (``Foot.sole_center_F``: the point footstep plans place, the single-support ZMP reference) is the
centroid of the contact points when every contact point lies in every slab (Talos, Atlas: unchanged); otherwise
it is the vertex centroid of the contact polygon clipped by the slabs, so that the ZMP plan sits in the middle of
the part of the sole the ankles can hold the weight over. Romeo (40.5 kg, ankle pitch 25.8 N m) holds the COP at
most 6.5 cm from its ankle axis, whose foot reaches 15 cm in front of it: its sole centre moves from 3.25 cm in
front of the ankle to below it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .structure import revolute_axis

GRAVITY_MPS2 = 9.81


def joint_slabs(model, data, foot_frame_id: int, joint_ids, lower_Nm, upper_Nm, mass_kg: float) -> list:
    """[(n (2,), o (2,), lo_m, hi_m)] per revolute joint: lo_m <= n . (p - o) <= hi_m on the sole plane (foot frame
    x, y, m) at the placements in ``data`` (frame placements updated)."""
    X_WF = data.oMf[foot_frame_id]
    mg = mass_kg * GRAVITY_MPS2
    out = []
    for jid, lo, hi in zip(joint_ids, lower_Nm, upper_Nm):
        axis_j = revolute_axis(model, jid)
        if axis_j is None:  # a prismatic joint holds no moment
            continue
        X_Wj = data.oMi[jid]
        u_F = X_WF.rotation.T @ (X_Wj.rotation @ axis_j)
        o_F = X_WF.actInv(X_Wj).translation
        n = np.array([-u_F[1], u_F[0]])
        out.append((n, o_F[:2].copy(), -float(hi) / mg, -float(lo) / mg))
    return out


def clip_polygon(poly: np.ndarray, n: np.ndarray, o: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """A convex polygon (k, 2) clipped to lo <= n . (p - o) <= hi (Sutherland-Hodgman, one slab); may be empty."""
    for sign, bound in ((1.0, hi), (-1.0, -lo)):
        if len(poly) == 0:
            return poly
        d = sign * ((poly - o) @ n) - bound  # <= 0 inside
        out = []
        for i in range(len(poly)):
            a, b, da, db = poly[i], poly[(i + 1) % len(poly)], d[i], d[(i + 1) % len(poly)]
            if da <= 0:
                out.append(a)
            if (da < 0 < db) or (db < 0 < da):
                out.append(a + (b - a) * (da / (da - db)))
        poly = np.array(out).reshape(-1, 2)
    return poly


def holdable_sole_center(points_F: np.ndarray, hull_xy: np.ndarray, slabs: list) -> tuple:
    """(sole centre (3,) in F, clipped polygon (k, 2) or None when no slab cuts the contact points): see the module
    doc. When the slabs leave no area (a robot that cannot stand on one foot within its limits), the point of the
    sole nearest to every slab's middle line in the least-squares sense, clamped to the contact polygon's box."""
    P = np.asarray(points_F, dtype=float)
    inside = all(np.all(((P[:, :2] - o) @ n >= lo - 1e-12) & ((P[:, :2] - o) @ n <= hi + 1e-12)) for n, o, lo, hi in slabs)
    if inside:
        return P.mean(axis=0), None
    poly = np.asarray(hull_xy, dtype=float)
    for n, o, lo, hi in slabs:
        poly = clip_polygon(poly, n, o, lo, hi)
    if len(poly) >= 3:
        xy = poly.mean(axis=0)
    else:
        A = np.array([n for n, _, _, _ in slabs])
        b = np.array([n @ o + 0.5 * (lo + hi) for n, o, lo, hi in slabs])
        xy = np.clip(np.linalg.lstsq(A, b, rcond=None)[0], P[:, :2].min(axis=0), P[:, :2].max(axis=0))
        poly = None
    return np.array([xy[0], xy[1], float(P[:, 2].mean())]), poly


# ------------------------------------------------------------------------------------------ the knee
KNEE_TORQUE_FRACTION = 0.75  # of the knee's limit, statically, the weight on one sole (Talos 0.42, iCub 0.71)
TOP_REACH_FRACTION = 0.99  # the highest walking hip: this fraction of the leg's reach above the sole


def static_knee_torque_ratio(robot, q) -> float:
    """The knee torque that holds the whole weight over one sole centre statically, over the knee's limit in that
    direction (the larger of the two legs) at the posture q (feet flat): tau = -m g n . (c - o) with the knee's
    (n, o) of `joint_slabs` and c the sole centre (see the module doc)."""
    m, s = robot.model, robot.structure
    data = m.createData()
    pin.framesForwardKinematics(m, data, q)
    mg = robot.mass_kg * GRAVITY_MPS2
    worst = 0.0
    for side, foot in robot.feet.items():
        knee = s.knee_joint[side]
        i = robot.actuated_joint_names.index(knee)
        (n, o, _, _), = joint_slabs(m, data, foot.frame_id, [m.getJointId(knee)], [-1.0], [1.0], robot.mass_kg)
        tau = -mg * float(n @ (np.asarray(foot.sole_center_F)[:2] - o))
        limit = robot.torque_upper[i] if tau >= 0 else -robot.torque_lower[i]
        worst = max(worst, abs(tau) / limit)
    return worst


def knee_holding_com_height(robot, h_low_m: float, posture_at, fraction: float = KNEE_TORQUE_FRACTION,
                            iterations: int = 12) -> float:
    """The lowest walking COM height >= h_low_m (m) whose posture (``posture_at(h) -> q``, the IK with the feet at
    their nominal poses) holds the weight on one sole with at most ``fraction`` of the knee's torque limit
    (`static_knee_torque_ratio`), by bisection; at most the height whose hip stands at TOP_REACH_FRACTION of the
    leg's reach (a weaker knee walks there: nearly straight legs)."""
    s = robot.structure
    h_top = float(robot.com_nominal_W[2] + TOP_REACH_FRACTION * s.leg_length_m - s.hip_height_m)
    if h_top <= h_low_m or static_knee_torque_ratio(robot, posture_at(h_low_m)) <= fraction:
        return float(h_low_m)
    if static_knee_torque_ratio(robot, posture_at(h_top)) > fraction:
        return h_top
    lo, hi = h_low_m, h_top
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if static_knee_torque_ratio(robot, posture_at(mid)) <= fraction:
            hi = mid
        else:
            lo = mid
    return float(hi)
