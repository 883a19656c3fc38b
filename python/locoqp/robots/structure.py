"""The robot's structure read from its kinematic tree and its nominal pose, never from joint names.

Everything here is a function of the Pinocchio model (free-flyer root), the two foot frames and the nominal
configuration q_nominal (feet flat on z = 0):

- leg chain of a foot: the joints on the tree path from the root to the foot frame's parent joint, root
  side first (``leg_joints``); the side of every other joint is the side of the world y of its origin in
  the nominal pose (+y left), or "center" within 1 cm of the feet's mid-plane;
- chain roles (``joint_roles``): "leg" (on a leg chain), "trunk" (a joint that moves at least 30 % of the
  robot's mass besides the legs: back / waist joints), "limb" (arms), "head" (a joint off the legs on the
  mid-plane, moving less than 30 %), "distal" (a joint moving less than 0.5 % of the mass: fingers,
  grippers, wrists of small hands);
- lengths: leg length = the chain's reach, |p_hip - p_sole| with the leg straight (sum of the distances between
  consecutive joint origins along the chain and the last one to the sole centre); hip height = the nominal
  height of the leg chain's first joint; knee = the leg joint whose nominal origin is nearest half the hip
  height; the leg length is the longest hip-to-sole distance over the knee's range (the leg's reach);
- feet: length and width of the contact points' bounding box (foot frame x, y), the nominal stance width (the
  sole centres' distance along the mid-plane's normal);
- ankle range (``ankle_margin_rad``): the leg joints below the knee are pitch joints (axis nearest the foot frame's
  y) or roll joints (nearest x); a kind's margin is the least distance of those joints' nominal angles to their
  limits (over both legs, rad; 0 without such a joint): how far a foothold's slope can tilt the foot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

SIDES = ("left", "right")
TRUNK_MASS_FRACTION = 0.3  # a joint off the legs that moves this much of the mass is a trunk joint
DISTAL_MASS_FRACTION = 0.005  # below this, a distal joint (finger, gripper)
CENTER_TOLERANCE_M = 0.01


@dataclass(frozen=True)
class KinematicStructure:
    """See the module doc. Joint lists are joint names (Pinocchio order within a chain: root side first)."""

    leg_joints: dict  # side -> [joint names root -> foot]
    joint_side: dict  # joint name -> "left" | "right" | "center"
    joint_roles: dict  # joint name -> "leg" | "trunk" | "limb" | "head" | "distal"
    subtree_mass_kg: dict  # joint name -> mass moved by the joint (its subtree), kg
    knee_joint: dict  # side -> joint name
    leg_length_m: float  # mean over the legs
    hip_height_m: float  # nominal height of the legs' first joints (mean), m
    knee_height_m: float  # nominal height of the knee joints (mean), m
    foot_length_m: float
    foot_width_m: float
    stance_width_m: float  # nominal distance between the sole centres, m
    joint_origin_W: dict = field(default_factory=dict)  # joint name -> (3,) nominal position in W
    ankle_margin_rad: dict = field(default_factory=lambda: {"pitch": 0.0, "roll": 0.0})  # see the module doc


def _chain_to_root(model, joint_id: int) -> list:
    out = []
    j = joint_id
    while j > 1:  # joint 1 is the free flyer
        out.append(j)
        j = model.parents[j]
    return out[::-1]


def analyse(model, foot_frames: dict, sole_centers_F: dict, contact_points_F: dict, q_nominal) -> KinematicStructure:
    """The `KinematicStructure` of a model (see the module doc)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q_nominal)
    pin.updateFramePlacements(model, data)
    names = {j: model.names[j] for j in range(2, model.njoints)}
    origin = {names[j]: np.array(data.oMi[j].translation) for j in names}

    leg_ids, sole_W = {}, {}
    for s in SIDES:
        fid = model.getFrameId(foot_frames[s])
        leg_ids[s] = _chain_to_root(model, model.frames[fid].parentJoint)
        X = data.oMf[fid]
        sole_W[s] = X.translation + X.rotation @ np.asarray(sole_centers_F[s], dtype=float)
    mid = 0.5 * (sole_W["left"] + sole_W["right"])
    lateral = sole_W["left"] - sole_W["right"]
    lateral[2] = 0.0
    stance_width = float(np.linalg.norm(lateral))
    n_lat = lateral / stance_width if stance_width > 0 else np.array([0.0, 1.0, 0.0])

    # mass moved by each joint: its subtree's inertias
    sub = {j: float(model.inertias[j].mass) for j in range(1, model.njoints)}
    for j in range(model.njoints - 1, 1, -1):
        sub[model.parents[j]] += sub[j]
    total = sum(float(model.inertias[j].mass) for j in range(1, model.njoints))

    leg_set = {names[j]: s for s in SIDES for j in leg_ids[s]}
    side, roles = {}, {}
    for j, n in names.items():
        if n in leg_set:
            side[n], roles[n] = leg_set[n], "leg"
            continue
        y = float((origin[n] - mid) @ n_lat)
        side[n] = "center" if abs(y) < CENTER_TOLERANCE_M else ("left" if y > 0 else "right")
        f = sub[j] / total
        if f >= TRUNK_MASS_FRACTION:
            roles[n] = "trunk"
        elif f < DISTAL_MASS_FRACTION:
            roles[n] = "distal"
        else:
            roles[n] = "head" if side[n] == "center" else "limb"

    lengths, hips, knees, knee_h = [], [], {}, []
    for s in SIDES:
        hip = origin[names[leg_ids[s][0]]]
        hip_h = float(hip[2] - sole_W[s][2])
        hips.append(hip_h)
        inner = leg_ids[s][1:-1] or leg_ids[s]
        k = min(inner, key=lambda j: abs((origin[names[j]][2] - sole_W[s][2]) - 0.5 * hip_h))
        knees[s] = names[k]
        knee_h.append(float(origin[names[k]][2] - sole_W[s][2]))
        lengths.append(_leg_reach(model, k, leg_ids[s][0], model.getFrameId(foot_frames[s]),
                                  np.asarray(sole_centers_F[s], dtype=float), q_nominal))
    P = np.asarray(contact_points_F["left"], dtype=float)
    ankle = {"pitch": [], "roll": []}
    for s in SIDES:
        X_WF = data.oMf[model.getFrameId(foot_frames[s])]
        below = leg_ids[s][[names[j] for j in leg_ids[s]].index(knees[s]) + 1:]
        for j in below:
            axis = revolute_axis(model, j)
            if axis is None:
                continue
            u_F = X_WF.rotation.T @ (data.oMi[j].rotation @ axis)
            kind = "pitch" if abs(u_F[1]) >= abs(u_F[0]) else "roll"
            iq = model.joints[j].idx_q
            a, lo, hi = float(q_nominal[iq]), model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            ankle[kind].append(min(a - lo, hi - a) if np.isfinite(lo) and np.isfinite(hi) else math.pi)
    return KinematicStructure(
        leg_joints={s: [names[j] for j in leg_ids[s]] for s in SIDES},
        joint_side=side,
        joint_roles=roles,
        subtree_mass_kg={names[j]: sub[j] for j in names},
        knee_joint=knees,
        leg_length_m=float(np.mean(lengths)),
        hip_height_m=float(np.mean(hips)),
        knee_height_m=float(np.mean(knee_h)),
        foot_length_m=float(np.ptp(P[:, 0])),
        foot_width_m=float(np.ptp(P[:, 1])),
        stance_width_m=stance_width,
        joint_origin_W=origin,
        ankle_margin_rad={k: float(max(0.0, min(v))) if v else 0.0 for k, v in ankle.items()},
    )


def revolute_axis(model, jid: int) -> np.ndarray | None:
    """The joint's rotation axis in its own frame (unit 3-vector), from its motion subspace; None if prismatic."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    J = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)
    col = J[3:, model.joints[jid].idx_v]
    norm = float(np.linalg.norm(col))
    return None if norm < 1e-9 else col / norm


def _leg_reach(model, knee: int, hip: int, foot_frame: int, sole_F, q_nominal, n: int = 61) -> float:
    """Longest hip-joint-to-sole distance over the knee's range (the other joints nominal): the leg's reach, m."""
    data = model.createData()
    jm = model.joints[knee]
    lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
    lo, hi = (lo, hi) if np.isfinite(lo) and np.isfinite(hi) else (-math.pi, math.pi)
    q = np.array(q_nominal, dtype=float)
    best = 0.0
    for a in np.linspace(lo, hi, n):
        q[jm.idx_q] = a
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        X = data.oMf[foot_frame]
        best = max(best, float(np.linalg.norm(X.translation + X.rotation @ sole_F - data.oMi[hip].translation)))
    return best


def pendulum_time_s(com_height_m: float, gravity_mps2: float = 9.81) -> float:
    """sqrt(h / g) (s): the time constant of the linear inverted pendulum of height h."""
    return math.sqrt(com_height_m / gravity_mps2)
