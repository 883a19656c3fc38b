"""The `Hose` in Drake: a chain of capsule links in its own model instance, pinned to the robot by a ball constraint.

Link i is a rod of length L = length_m / n_links along +x of its frame (origin at the end nearer the robot),
mass m, inertia m r^2 / 2 about its axis and m (3 r^2 + L^2) / 12 across it at its centre. Link 0 is a free
body; link i > 0 hangs from link i-1's far end by a `BallRpyJoint` with the hose's damping. SAP's ball
constraint holds link 0's origin at the anchor point on the robot (force only, no moment), so the robot's
own tree is the Pinocchio model's. Capsule friction b is chosen so that Drake's combined friction with the
terrain's a, 2 a b / (a + b), is the hose's h: b = h a / (2 a - h).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .drake_scene import DrakeContactOptions, _contact_properties, drake_body_of
from .hose_layout import hose_rest_points


@dataclass
class DrakeHose:
    hose: object
    instance: object
    links: list  # Drake bodies, pinned end first
    balls: list  # BallRpyJoints (n_links - 1)
    anchor_body: object
    p_anchor_B: np.ndarray  # anchor point in the anchor body's frame, m


def add_hose(plant, robot, robot_instance, k: int, hose, with_visuals: bool) -> DrakeHose:
    from pydrake.geometry import Capsule
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.tree import BallRpyJoint, FixedOffsetFrame, RotationalInertia, SpatialInertia

    if hose.joint_stiffness_Nm_per_rad != 0.0:
        raise ValueError("Hose.joint_stiffness_Nm_per_rad: the Drake plant models a hose without joint stiffness (0 expected)")
    a = robot.mu
    h = hose.friction
    if not 2 * a > h:
        raise ValueError(f"Hose.friction ({h}) must be below twice the terrain's friction ({a}) in Drake")
    inst = plant.AddModelInstance(f"locoqp_hose{k}")
    L, r, m = hose.link_length_m, hose.radius_m, hose.link_mass_kg
    I = RotationalInertia(0.5 * m * r * r, m * (3 * r * r + L * L) / 12, m * (3 * r * r + L * L) / 12)
    M = SpatialInertia.MakeFromCentralInertia(m, np.array([0.5 * L, 0.0, 0.0]), I)
    # the capsules' point stiffness 2e6 N/m (a light chain: in series with the terrain's, 1.6-1.7e6 N/m)
    props = _contact_properties(DrakeContactOptions(point_stiffness_N_per_m=1.0e6), h * a / (2 * a - h))
    X_capsule = RigidTransform(RotationMatrix.MakeYRotation(0.5 * math.pi), [0.5 * L, 0.0, 0.0])
    links, balls = [], []
    for i in range(hose.n_links):
        body = plant.AddRigidBody(f"locoqp_hose{k}_link{i}", inst, M)
        plant.RegisterCollisionGeometry(body, X_capsule, Capsule(r, L), f"locoqp_hose{k}_capsule{i}", props)
        if with_visuals:
            rgba = [0.95, 0.6, 0.1, 1.0] if i % 2 == 0 else [0.2, 0.2, 0.2, 1.0]
            plant.RegisterVisualGeometry(body, X_capsule, Capsule(r, L), f"locoqp_hose{k}_capsule{i}", np.array(rgba))
        if i > 0:
            F = plant.AddFrame(FixedOffsetFrame(f"locoqp_hose{k}_end{i - 1}", links[-1].body_frame(),
                                               RigidTransform([L, 0.0, 0.0])))
            balls.append(plant.AddJoint(BallRpyJoint(f"locoqp_hose{k}_ball{i}", F, body.body_frame(),
                                                     hose.joint_damping_Nms_per_rad)))
        links.append(body)
    anchor, R_BF, p_BF = drake_body_of(plant, robot, robot_instance, hose.attach_link)
    p_anchor = R_BF @ np.asarray(hose.attach_offset_m, dtype=float) + p_BF
    plant.AddBallConstraint(anchor, p_anchor, links[0], np.zeros(3))
    return DrakeHose(hose, inst, links, balls, anchor, p_anchor)


def lay_out_hoses(dp, max_slope_rad: float = math.radians(60.0)) -> None:
    """Each hose at rest from its anchor backwards (against the base's heading) down to the terrain at up to
    max_slope_rad, then along it (as the MuJoCo plant lays it out)."""
    from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
    from pydrake.multibody.math import SpatialVelocity

    plant, pc = dp.plant, dp.plant_context
    R_WB = plant.EvalBodyPoseInWorld(pc, dp._root_body).rotation().matrix()
    for hz in dp._hoses:
        X_WA = plant.EvalBodyPoseInWorld(pc, hz.anchor_body)
        pts = hose_rest_points(X_WA.multiply(hz.p_anchor_B), R_WB[:2, 0], hz.hose, dp.terrain, max_slope_rad)
        R_prev = None
        for i, body in enumerate(hz.links):
            x = (pts[i + 1] - pts[i]) / hz.hose.link_length_m
            y = np.cross([0.0, 0.0, 1.0], x)
            y /= np.linalg.norm(y)
            R = np.column_stack([x, y, np.cross(x, y)])
            if i == 0:
                plant.SetFreeBodyPose(pc, body, RigidTransform(RotationMatrix(R), pts[0]))
                plant.SetFreeBodySpatialVelocity(pc, body, SpatialVelocity(np.zeros(6)))
            else:
                ball = hz.balls[i - 1]
                ball.set_angles(pc, RollPitchYaw(RotationMatrix(R_prev.T @ R)).vector())
                ball.set_angular_velocity(pc, np.zeros(3))
            R_prev = R


def hose_points_W(dp, hz: DrakeHose) -> np.ndarray:
    plant, pc = dp.plant, dp.plant_context
    pts = []
    for body in hz.links:
        X = plant.EvalBodyPoseInWorld(pc, body)
        pts.append(np.array(X.translation()))
    X = plant.EvalBodyPoseInWorld(pc, hz.links[-1])
    pts.append(np.array(X.multiply(np.array([hz.hose.link_length_m, 0.0, 0.0]))))
    return np.array(pts)
