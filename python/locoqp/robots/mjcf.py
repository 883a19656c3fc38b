"""MJCF input (``[robot] mjcf = "..."``): the model from Pinocchio's MJCF parser, the plant from MuJoCo natively.

The controller's C++ model is built from URDF text (`locoqp._control.RobotModel`), so an MJCF robot also gets an
equivalent URDF written from the Pinocchio model (`urdf_from_model`): one link per body moved by a joint (its
combined inertia, in the joint frame), one joint per 1-DOF joint (placement, axis, limits, effort), and every other
frame of the model (sites, fused bodies) as a massless link on a fixed joint. The MuJoCo plant loads the MJCF file
itself (`locoqp.simulation.scene.build_spec`).

The MJCF's root body must be the config's ``robot.root_link``; if it has no free joint, one is added (with MuJoCo's
MjSpec, into a temporary copy next to the original so that relative mesh paths still resolve) before Pinocchio parses
it, so that its root is a free flyer.
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from .config import RobotConfigError


UNLIMITED_VELOCITY = 1e9  # rad/s: the URDF's stand-in for an MJCF joint without a velocity limit (urdfdom needs a number)


def _with_free_root(path: Path, root_link: str, where) -> tuple:
    """(MJCF text with a free joint on its root body, root body name)."""
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as e:  # MuJoCo's own message names the element
        raise RobotConfigError(f"{path}: MuJoCo could not read the MJCF: {e}") from None
    root = spec.worldbody.first_body()
    if root is None:
        raise RobotConfigError(f"{path}: the MJCF's worldbody has no body")
    if root.name != root_link:
        raise RobotConfigError(f"{where}: robot.root_link is {root_link!r} but the root body of {path.name} is {root.name!r}")
    if not any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in root.joints):
        fj = root.add_freejoint()
        fj.name = "root_joint"
    return spec.to_xml(), root.name


def load_mjcf(path: Path, root_link: str, where):
    """(pinocchio.Model with a free-flyer root, URDF text of the same model) of an MJCF file."""
    xml, _ = _with_free_root(path, root_link, where)
    fd, tmp = tempfile.mkstemp(suffix=".xml", prefix=".locoqp_", dir=str(path.parent))
    try:
        with os.fdopen(fd, "w") as f:
            f.write(xml)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            out = pin.buildModelFromMJCF(tmp)
    except Exception as e:
        raise RobotConfigError(f"{path}: Pinocchio could not build a model from the MJCF: {e}") from None
    finally:
        os.unlink(tmp)
    model = out[0] if isinstance(out, tuple) else out
    if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
        raise RobotConfigError(f"{path}: the MJCF's root body does not float (expected a free joint on {root_link!r})")
    return model, urdf_from_model(model, root_link)


def _origin(X) -> str:
    xyz = " ".join(repr(float(v)) for v in X.translation)
    rpy = " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(X.rotation))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _inertial(I) -> str:
    m = float(I.mass)
    c = " ".join(repr(float(v)) for v in I.lever)
    J = [[float(v) for v in row] for row in np.asarray(I.inertia)]
    return (f'<inertial><origin xyz="{c}" rpy="0 0 0"/><mass value="{m!r}"/><inertia ixx="{J[0][0]!r}" '
            f'ixy="{J[0][1]!r}" ixz="{J[0][2]!r}" iyy="{J[1][1]!r}" iyz="{J[1][2]!r}" izz="{J[2][2]!r}"/></inertial>')


def _axis(jm) -> tuple:
    name = jm.shortname()
    for suffix, kind in (("RX", "revolute"), ("RY", "revolute"), ("RZ", "revolute"),
                         ("PX", "prismatic"), ("PY", "prismatic"), ("PZ", "prismatic")):
        if name == f"JointModel{suffix}":
            return kind, {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1"}[suffix[1]]
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        a = np.asarray(jm.extract().axis, dtype=float)
        return ("revolute" if "Revolute" in name else "prismatic"), " ".join(repr(float(v)) for v in a)
    raise RobotConfigError(f"joint type {name} is not supported (only 1-DOF revolute and prismatic joints)")


def urdf_from_model(model, root_link: str) -> str:
    """URDF text of a free-flyer Pinocchio model (see the module doc)."""
    body = {}  # joint id -> link name
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint not in body and f.placement.isIdentity(1e-12):
            body[f.parentJoint] = f.name
    body[1] = root_link
    for j in range(2, model.njoints):
        body.setdefault(j, f"{model.names[j]}_link")
    parts = [f'<robot name="{root_link}">']
    for j in range(1, model.njoints):
        parts.append(f'<link name="{body[j]}">{_inertial(model.inertias[j])}</link>')
    for j in range(2, model.njoints):
        jm = model.joints[j]
        kind, axis = _axis(jm)
        lo, hi = float(model.lowerPositionLimit[jm.idx_q]), float(model.upperPositionLimit[jm.idx_q])
        eff, vel = float(model.effortLimit[jm.idx_v]), float(model.velocityLimit[jm.idx_v])
        vel = vel if np.isfinite(vel) else UNLIMITED_VELOCITY
        lim = (f'<limit lower="{lo!r}" upper="{hi!r}" effort="{eff!r}" velocity="{vel!r}"/>'
               if np.isfinite(lo) and np.isfinite(hi) else f'<limit effort="{eff!r}" velocity="{vel!r}"/>')
        parts.append(f'<joint name="{model.names[j]}" type="{kind}"><parent link="{body[model.parents[j]]}"/>'
                     f'<child link="{body[j]}"/>{_origin(model.jointPlacements[j])}<axis xyz="{axis}"/>{lim}</joint>')
    names = set(body.values()) | {model.names[j] for j in range(model.njoints)}
    for f in model.frames:
        if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME) and f.name not in names and f.parentJoint >= 1:
            parts.append(f'<link name="{f.name}"/><joint name="{f.name}_fixed" type="fixed"><parent link="{body[f.parentJoint]}"/>'
                         f'<child link="{f.name}"/>{_origin(f.placement)}</joint>')
            names.add(f.name)
    parts.append("</robot>")
    return "\n".join(parts)
