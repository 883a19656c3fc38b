"""`Robot`: a humanoid described by a URDF (for Pinocchio) and a TOML config (see `locoqp.robots.config`).

Conventions (Pinocchio's, used by every locoqp stage):
- q (nq,) = [p_WB (3), quat_WB (x, y, z, w), joint positions in Pinocchio's joint order];
- v (nv,) = [v_B (3), w_B (3) -- the base's linear and angular velocity in the base (local) frame, joint rates];
- W is the world frame (z up, flat ground at z = 0), B the root link frame.
- The actuated joints are listed in v-order; torques ``tau`` (nu,) are in that order everywhere.
"""

from __future__ import annotations

import pathlib
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, QhullError

from locoqp.vocabulary import FOOT_NAMES

from .config import Gains, RobotConfig, RobotConfigError, parse_config
from .derived import RAISED_REACH_FRACTION, ik_joint_weights, reachable_step_length, resolve_gains, resolve_walking
from .mjcf import UNLIMITED_VELOCITY, load_mjcf
from .references import lowered_posture, posture_at_com_height
from .statics import (KNEE_TORQUE_FRACTION, holdable_sole_center, joint_slabs, knee_holding_com_height,
                      static_knee_torque_ratio)
from .structure import analyse

DATA_DIR = pathlib.Path(__file__).resolve().parent / "data"

# Contact points must be within this height of the ground in the nominal pose (m).
_FLAT_FEET_TOL_M = 5e-3
# a link's principal moments of inertia are at least mass x this^2 (see _regularize_singular_inertias)
_MIN_GYRATION_RADIUS_M = 1e-3


def builtin_robots() -> list[str]:
    """Names accepted by `Robot.load` besides a path: folders ``data/<name>/<name>.toml``."""
    return sorted(p.name for p in DATA_DIR.iterdir() if (p / f"{p.name}.toml").is_file())


@dataclass(frozen=True)
class Foot:
    """One foot: a Pinocchio frame and its contact points.

    contact_points_F (n, 3): points in the foot frame F, m. The QP applies point contact forces at these.
    holdable_F: the sole centre the ankles can hold (`locoqp.robots.statics`), None: the contact points' centroid.
    """

    side: str
    frame: str
    frame_id: int
    contact_points_F: np.ndarray
    holdable_F: np.ndarray | None = None

    @property
    def sole_center_F(self) -> np.ndarray:
        """The point footstep plans place, in the foot frame (m): the centroid of the contact points, or of the part
        of the sole within the ankles' torque limits when the limits cut the sole (`locoqp.robots.statics`)."""
        return self.contact_points_F.mean(axis=0) if self.holdable_F is None else self.holdable_F


def _resolve_package_uris(text: str, package_dirs) -> str:
    """Replace ``package://pkg/rest`` by an absolute path when ``<dir>/pkg/rest`` exists (else keep it)."""

    def repl(m):
        rest = m.group(1).lstrip("/")
        for d in package_dirs:
            cand = pathlib.Path(d) / rest
            if cand.exists():
                return str(cand.resolve())
        return m.group(0)

    return re.sub(r"package://([^\"'\s<>]+)", repl, text)


def _resolve_relative_meshes(root: ET.Element, base: pathlib.Path) -> None:
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename")
        if fn and "://" not in fn and not pathlib.Path(fn).is_absolute():
            mesh.set("filename", str((base / fn).resolve()))


def _check_urdf_inertias(root: ET.Element, urdf_path) -> None:
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name")
        mass_el = inertial.find("mass")
        try:
            mass = float(mass_el.get("value")) if mass_el is not None else 0.0
        except (TypeError, ValueError):
            raise RobotConfigError(f"{urdf_path}: link {name!r}: <mass value> is not a number") from None
        if not np.isfinite(mass) or mass < 0.0:
            raise RobotConfigError(f"{urdf_path}: link {name!r} has mass {mass} kg (expected a finite mass >= 0)")
        inertia = inertial.find("inertia")
        if inertia is not None:
            try:
                ixx, ixy, ixz, iyy, iyz, izz = (float(inertia.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"))
            except ValueError:
                raise RobotConfigError(f"{urdf_path}: link {name!r}: <inertia> has a non-numeric entry") from None
            I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            if not np.all(np.isfinite(I)) or np.linalg.eigvalsh(I).min() < -1e-9 * max(1.0, np.abs(I).max()):
                raise RobotConfigError(
                    f"{urdf_path}: link {name!r} has an inertia matrix that is not positive semi-definite "
                    f"(eigenvalues {np.linalg.eigvalsh(I)})"
                )
            w = np.linalg.eigvalsh(I)
            if w[0] + w[1] < w[2] * (1 - 1e-6) - 1e-12:
                raise RobotConfigError(
                    f"{urdf_path}: link {name!r} has principal moments of inertia {w} that violate the triangle "
                    "inequality I1 + I2 >= I3 (no rigid body has them; simulators would silently change them)"
                )


def _fix_massless_joints(root: ET.Element) -> list:
    """Turn every movable joint whose child subtree carries no mass (e.g. a hand's fingers modelled without
    inertia) into a fixed joint at its zero position: a joint that moves no mass has no dynamics to control.
    Returns the names of the joints fixed."""
    mass = {}
    for link in root.findall("link"):
        m_el = link.find("inertial/mass")
        try:
            mass[link.get("name")] = float(m_el.get("value")) if m_el is not None else 0.0
        except (TypeError, ValueError):
            mass[link.get("name")] = 0.0
    children = {}
    for j in root.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j.find("child").get("link"))

    def subtree_mass(link):
        return mass.get(link, 0.0) + sum(subtree_mass(c) for c in children.get(link, ()))

    fixed = []
    for j in root.findall("joint"):
        if j.get("type") in ("revolute", "continuous", "prismatic") and not subtree_mass(j.find("child").get("link")) > 0:
            j.set("type", "fixed")
            fixed.append(j.get("name"))
    return fixed


def _regularize_singular_inertias(root: ET.Element) -> list:
    """Raise the principal moments of every link with mass whose inertia is singular (a zero moment: no rigid body
    has it; MuJoCo rejects it) to at least mass x (1 mm)^2, the inertia of a 1 mm radius of gyration. Returns the
    links changed. Pinocchio and MuJoCo then load the same inertia."""
    changed = []
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    for link in root.findall("link"):
        m_el, i_el = link.find("inertial/mass"), link.find("inertial/inertia")
        if m_el is None or i_el is None:
            continue
        mass = float(m_el.get("value", "0"))
        ixx, ixy, ixz, iyy, iyz, izz = (float(i_el.get(k, "0")) for k in keys)
        I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        floor = mass * _MIN_GYRATION_RADIUS_M ** 2
        w, V = np.linalg.eigh(I)
        if mass > 0 and w.min() < floor:
            I = V @ np.diag(np.maximum(w, floor)) @ V.T
            for k, v in zip(keys, (I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2])):
                i_el.set(k, repr(float(v)))
            changed.append(link.get("name"))
    return changed


def _urdf_root_link(root: ET.Element, urdf_path) -> str:
    links = [l.get("name") for l in root.findall("link")]
    children = {j.find("child").get("link") for j in root.findall("joint") if j.find("child") is not None}
    roots = [l for l in links if l not in children]
    if len(roots) != 1:
        raise RobotConfigError(f"{urdf_path}: expected exactly one root link (a tree), found {roots}")
    return roots[0]


def _srdf_root_yaw(srdf_path, state: str) -> float | None:
    """Yaw (rad) of the ``root_joint`` quaternion (x, y, z, w) of an SRDF group_state, if it gives one."""
    for gs in ET.parse(srdf_path).getroot().iter("group_state"):
        if gs.get("name") == state:
            for j in gs.findall("joint"):
                vals = j.get("value", "").split()
                if len(vals) == 7:
                    x, y, z, w = (float(v) for v in vals[3:])
                    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
    return None


def _srdf_state(srdf_path, state: str) -> dict:
    try:
        root = ET.parse(srdf_path).getroot()
    except ET.ParseError as e:
        raise RobotConfigError(f"{srdf_path}: not valid XML: {e}") from None
    names = []
    for gs in root.iter("group_state"):
        names.append(gs.get("name"))
        if gs.get("name") == state:
            out = {}
            for j in gs.findall("joint"):
                vals = j.get("value", "").split()
                if len(vals) == 1:
                    out[j.get("name")] = float(vals[0])
            return out
    raise RobotConfigError(f"{srdf_path}: no group_state named {state!r} (found {names}) for nominal.srdf_state")


def convex_hull_2d(pts: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2D points (m), starting at the lexicographically smallest vertex.

    Qhull (scipy.spatial.ConvexHull) for a hull with an area. Degenerate inputs have no area, which Qhull
    rejects: fewer than three distinct points are returned as they are, sorted; collinear points as the two
    ends of their segment. Both have fewer than three vertices, which ``point_in_convex_polygon`` treats as
    containing no point.
    """
    P = np.unique(np.asarray(pts, dtype=float).reshape(-1, 2), axis=0)  # sorted lexicographically
    if len(P) < 3:
        return P
    try:
        hull = ConvexHull(P)
    except QhullError:  # all points on one line
        return P[[0, -1]]
    v = hull.vertices  # counter-clockwise in 2-D (Qhull's order)
    k = int(np.argmin(v))  # P is sorted, so the smallest index is the lexicographically smallest vertex
    return P[np.roll(v, -k)]


def point_in_convex_polygon(p, hull: np.ndarray, margin: float = 0.0) -> bool:
    """True if the 2D point p is inside the CCW convex polygon `hull`, at least `margin` (m) from its edges."""
    if len(hull) < 3:
        return False
    for i in range(len(hull)):
        a, b = hull[i], hull[(i + 1) % len(hull)]
        e = b - a
        n = np.array([-e[1], e[0]]) / np.linalg.norm(e)  # inward normal for CCW
        if (p - a) @ n < margin:
            return False
    return True


class Robot:
    """A humanoid robot: Pinocchio model (free-flyer root) + the config's feet, limits, nominal pose and gains.

    Load with ``Robot.load("talos")``, ``Robot.load("atlas")`` or ``Robot.load("path/to/robot.toml")``.

    Attributes (shapes with nq, nv, nu = number of actuated joints):
        name, config (RobotConfig), urdf_path, urdf_xml (str, package:// and relative mesh paths made absolute),
        model (pinocchio.Model), nq, nv, nu, mass_kg,
        joint_names: movable joints (not the root) in Pinocchio order,
        actuated_joint_names (nu,), actuated_v_indices (nu,) into v, actuated_q_indices (nu,) into q,
        torque_lower, torque_upper (nu,) N m (asymmetric allowed),
        q_lower, q_upper (nu,) rad, velocity_limit (nu,) rad/s, inf: none (of the actuated joints),
        feet: {"left": Foot, "right": Foot}, mu, q_nominal (nq,), com_nominal_W (3,), com_height_m,
        walking_com_height_m,
        gains (Gains, every entry resolved: the config's or derived), gains_source (key -> "config" | "derived"),
        walking (WalkingLimits), root_link.
    """

    def __init__(self, config: RobotConfig):
        self.config = config
        self.name = config.name
        self.urdf_path = config.urdf_path
        self.root_link = config.root_link
        upath = config.urdf_path
        self.notes = []  # what was changed from the files, and why (printed by locoqp robot check)
        self.mjcf_path = upath if config.mjcf else None
        if config.mjcf:
            _, self.urdf_xml = load_mjcf(upath, config.root_link, config.path)
        else:
            self.urdf_xml = self._urdf_xml(config, upath)
        try:
            model = pin.buildModelFromXML(self.urdf_xml, pin.JointModelFreeFlyer())
        except Exception as e:  # pinocchio raises RuntimeError/ValueError with its own text
            raise RobotConfigError(f"{upath}: Pinocchio could not build a model: {e}") from None
        self.model = model
        self.nq, self.nv = model.nq, model.nv
        self.mass_kg = float(sum(model.inertias[j].mass for j in range(1, model.njoints)))

        # every body moved by a joint must carry mass (else the dynamics are singular)
        for j in range(1, model.njoints):
            if not model.inertias[j].mass > 0.0:
                raise RobotConfigError(
                    f"{upath}: joint {model.names[j]!r} moves a body of non-positive mass "
                    f"({model.inertias[j].mass} kg, including links fixed to it); every moving link needs mass > 0"
                )
        for j in range(2, model.njoints):
            if model.joints[j].nq != 1 or model.joints[j].nv != 1:
                raise RobotConfigError(
                    f"{upath}: joint {model.names[j]!r} has nq={model.joints[j].nq}, nv={model.joints[j].nv}; "
                    "only 1-DOF revolute/prismatic joints are supported (use 'revolute' with limits instead of 'continuous')"
                )
        self.joint_names = [model.names[j] for j in range(2, model.njoints)]
        name_to_jid = {model.names[j]: j for j in range(2, model.njoints)}

        # feet
        self.feet = {}
        for side, fc in config.feet.items():
            if not model.existFrame(fc.frame):
                raise RobotConfigError(
                    f"{config.path}: feet.{side}.frame {fc.frame!r} is not a link or frame of {upath.name}"
                )
            self.feet[side] = Foot(side, fc.frame, model.getFrameId(fc.frame), np.array(fc.contact_points, dtype=float))
        if self.feet["left"].frame == self.feet["right"].frame:
            raise RobotConfigError(f"{config.path}: feet.left.frame and feet.right.frame are the same frame")
        self.mu = config.mu
        for role, link in config.links.items():
            if not model.existFrame(link):
                raise RobotConfigError(f"{config.path}: links.{role} {link!r} is not a link or frame of {upath.name}")
        self.links = dict(config.links)  # role -> link name (see config.LINK_ROLES)

        # actuation
        if config.actuated is None:
            act = list(self.joint_names)
        else:
            for n in config.actuated:
                if n not in name_to_jid:
                    raise RobotConfigError(f"{config.path}: actuation.joints: {n!r} is not a movable joint of {upath.name}")
            act = [n for n in self.joint_names if n in set(config.actuated)]  # v-order
        self.actuated_joint_names = act
        jids = [name_to_jid[n] for n in act]
        self.actuated_v_indices = np.array([model.joints[j].idx_v for j in jids], dtype=int)
        self.actuated_q_indices = np.array([model.joints[j].idx_q for j in jids], dtype=int)
        self.nu = len(act)
        for n in config.torque_limits:
            if n not in act:
                raise RobotConfigError(f"{config.path}: actuation.torque_limits.{n}: not an actuated joint")
        lo, hi = np.empty(self.nu), np.empty(self.nu)
        for i, n in enumerate(act):
            if n in config.torque_limits:
                lo[i], hi[i] = config.torque_limits[n]
            else:
                e = float(model.effortLimit[self.actuated_v_indices[i]])
                if not (np.isfinite(e) and e > 0):
                    raise RobotConfigError(
                        f"{upath}: joint {n!r} has no positive effort limit ({e}); set actuation.torque_limits.{n} in {config.path.name}"
                    )
                lo[i], hi[i] = -e, e
        self.torque_lower, self.torque_upper = lo, hi
        self.q_lower = np.array(model.lowerPositionLimit[self.actuated_q_indices])
        self.q_upper = np.array(model.upperPositionLimit[self.actuated_q_indices])
        self.velocity_limit = np.array(model.velocityLimit[self.actuated_v_indices])
        if config.mjcf:  # MJCF has no joint velocity limits: the URDF stand-in (mjcf.UNLIMITED_VELOCITY) means none
            self.velocity_limit[self.velocity_limit >= UNLIMITED_VELOCITY] = np.inf
        for n in config.gains.pd_scale:
            if n not in act:
                raise RobotConfigError(f"{config.path}: gains.pd_scale.{n}: not an actuated joint")

        # nominal pose
        values = {}
        if config.srdf_path is not None:
            srdf = _srdf_state(config.srdf_path, config.srdf_state)
            # An SRDF may describe a larger robot (e.g. with grippers): joints absent from this model are skipped.
            values.update({k: v for k, v in srdf.items() if k in name_to_jid})
        for n, val in config.nominal_joints.items():
            if n not in name_to_jid:
                raise RobotConfigError(f"{config.path}: nominal.joints.{n}: not a movable joint of {upath.name}")
            values[n] = val
        q = pin.neutral(model)
        for n, val in values.items():
            j = name_to_jid[n]
            lo_q, hi_q = model.lowerPositionLimit[model.joints[j].idx_q], model.upperPositionLimit[model.joints[j].idx_q]
            if not (lo_q - 1e-9 <= val <= hi_q + 1e-9):
                raise RobotConfigError(
                    f"{config.path}: nominal value of {n!r} is {val} rad, outside its limits [{lo_q}, {hi_q}]"
                )
            q[model.joints[j].idx_q] = val
        q[:3] = 0.0
        yaw = config.base_yaw
        if yaw is None and config.srdf_path is not None:
            yaw = _srdf_root_yaw(config.srdf_path, config.srdf_state)
        yaw = 0.0 if yaw is None else float(yaw)
        q[3:7] = [0.0, 0.0, np.sin(0.5 * yaw), np.cos(0.5 * yaw)]
        data = model.createData()
        P = self._contact_points_world(q, data)
        z = np.concatenate([P["left"][:, 2], P["right"][:, 2]])
        q[2] = -z.min()
        P = self._contact_points_world(q, data)
        for side in FOOT_NAMES:
            h = P[side][:, 2]
            if h.max() > _FLAT_FEET_TOL_M:
                raise RobotConfigError(
                    f"{config.path}: in the nominal pose the {side} foot is not flat on the ground: its contact "
                    f"points are {np.round(h, 4).tolist()} m above it (tolerance {_FLAT_FEET_TOL_M} m); fix nominal.joints"
                )
        self.q_nominal = q
        self.com_nominal_W = np.array(pin.centerOfMass(model, data, q))
        hull = convex_hull_2d(np.vstack([P["left"][:, :2], P["right"][:, :2]]))
        if not point_in_convex_polygon(self.com_nominal_W[:2], hull):
            raise RobotConfigError(
                f"{config.path}: in the nominal pose the COM (x, y) = {np.round(self.com_nominal_W[:2], 4).tolist()} m "
                "is outside the support polygon of the contact points; fix nominal.joints or the contact points"
            )
        self.com_height_m = float(config.com_height if config.com_height is not None else self.com_nominal_W[2])
        self.structure = self._analyse(q)
        if self._hold_soles_within_ankle_limits(q, data):
            self.structure = self._analyse(q)
        # every [walking] key the config leaves out, derived from the robot's sizes (locoqp.robots.derived)
        self.walking = resolve_walking(config.walking, self.structure, self.com_height_m)
        if config.walking.com_height_m is None:  # high enough for the knees to hold the weight on one sole
            self._raise_walking_com_for_the_knees()
        # walking COM height above the support plane ([walking] com_height_m; default from leg reach and knee torque)
        self.walking_com_height_m = float(self.walking.com_height_m)
        self._walking_posture = None
        # every gain and QP weight the config leaves out: Talos' scaled by COM height and mass (derived.resolve_gains)
        self.gains, self.gains_source = self._resolve_gains()

    def _resolve_gains(self, given: Gains | None = None):
        """`derived.resolve_gains` of the config's gains (or of ``given``: ``Gains()`` derives every one)."""
        limit = {n: min(-lo, hi) for n, lo, hi in zip(self.actuated_joint_names, self.torque_lower, self.torque_upper)}
        knee = min(limit.get(k, np.inf) for k in self.structure.knee_joint.values())
        if not np.isfinite(knee):  # a passive knee: scale by the strongest actuated joint
            knee = max(limit.values())
        g = self.config.gains if given is None else given
        return resolve_gains(g, self.walking_com_height_m, self.mass_kg, limit, knee)

    def derived_gains(self) -> Gains:
        """Every gain and weight derived from the robot (what a config without [gains] would get; the card compares
        the config's values with these)."""
        return self._resolve_gains(Gains())[0]

    def _hip_height_m(self, q) -> float:
        """The legs' first joints above their soles in ``q`` (mean over the legs, m; Pinocchio's kinematics)."""
        m = self.model
        d = m.createData()
        pin.framesForwardKinematics(m, d, q)
        z = [d.oMi[m.getJointId(self.structure.leg_joints[side][0])].translation[2]
             - d.oMf[self.feet[side].frame_id].act(self.feet[side].sole_center_F)[2] for side in FOOT_NAMES]
        return float(np.mean(z))

    def _raise_walking_com_for_the_knees(self) -> None:
        """Raise the derived walking COM height until a knee holds the weight on one sole within
        `statics.KNEE_TORQUE_FRACTION` of its limit (`statics.knee_holding_com_height`); noted on the card."""
        h0 = float(self.walking.com_height_m)
        h = knee_holding_com_height(self, h0, lambda x: posture_at_com_height(self, x))
        if h <= h0 + 1e-4:
            return
        ratio0 = static_knee_torque_ratio(self, posture_at_com_height(self, h0))
        w = replace(self.config.walking, com_height_m=h)
        s_reach = None
        if w.max_step_length is None:  # the legs must still reach a longest step from the raised hip
            s_reach = reachable_step_length(self.structure, self._hip_height_m(posture_at_com_height(self, h)))
            if s_reach < self.walking.max_step_length:
                w = replace(w, max_step_length=s_reach)
            else:
                s_reach = None
        self.walking = resolve_walking(w, self.structure, self.com_height_m)
        if s_reach is not None:
            self.notes.append(
                f"longest step cut to {s_reach:.3f} m: what the legs reach from the raised hip within "
                f"{100 * RAISED_REACH_FRACTION:.1f} % of the leg length (the trailing knee bent)")
        self.notes.append(
            f"walking COM height raised from {h0:.3f} m (leg reach) to {h:.3f} m: at {h0:.3f} m a knee holds the weight "
            f"on one sole with {100 * ratio0:.0f} % of its torque limit, more than {100 * KNEE_TORQUE_FRACTION:.0f} %")

    def _analyse(self, q):
        return analyse(self.model, {s: f.frame for s, f in self.feet.items()},
                       {s: f.sole_center_F for s, f in self.feet.items()},
                       {s: f.contact_points_F for s, f in self.feet.items()}, q)

    def _hold_soles_within_ankle_limits(self, q, data) -> bool:
        """Move each sole centre into the part of the sole its ankle joints (the leg joints below the knee) can hold
        the weight over (`locoqp.robots.statics`); noted on the card. True if a sole centre moved."""
        m, s = self.model, self.structure
        pin.framesForwardKinematics(m, data, q)
        moved = False
        for side, foot in self.feet.items():
            chain = s.leg_joints[side]
            below = [n for n in chain[chain.index(s.knee_joint[side]) + 1:] if n in self.actuated_joint_names]
            idx = [self.actuated_joint_names.index(n) for n in below]
            slabs = joint_slabs(m, data, foot.frame_id, [m.getJointId(n) for n in below], self.torque_lower[idx],
                                self.torque_upper[idx], self.mass_kg)
            centre, poly = holdable_sole_center(foot.contact_points_F, convex_hull_2d(foot.contact_points_F[:, :2]),
                                                slabs)
            if not np.allclose(centre, foot.contact_points_F.mean(axis=0)):
                self.feet[side] = Foot(side, foot.frame, foot.frame_id, foot.contact_points_F, centre)
                self.notes.append(
                    f"{side} sole centre moved from the contact points' centroid {np.round(foot.contact_points_F.mean(axis=0), 4).tolist()} "
                    f"to {np.round(centre, 4).tolist()} m (foot frame): the ankle joints ({', '.join(below)}) hold "
                    f"the weight only over part of the sole")
                moved = True
        return moved

    def _urdf_xml(self, config, upath) -> str:
        """The URDF text, checked, with package:// and relative mesh paths made absolute, massless joints fixed and
        singular inertias raised (each change noted in self.notes)."""
        try:
            tree = ET.parse(upath)
        except ET.ParseError as e:
            raise RobotConfigError(f"{upath}: not valid URDF XML: {e}") from None
        root = tree.getroot()
        if root.tag != "robot":
            raise RobotConfigError(f"{upath}: root element is <{root.tag}>, expected <robot>")
        _check_urdf_inertias(root, upath)
        urdf_root = _urdf_root_link(root, upath)
        if urdf_root != config.root_link:
            raise RobotConfigError(
                f"{config.path}: robot.root_link is {config.root_link!r} but the root link of {upath.name} is "
                f"{urdf_root!r} (the floating base must be the URDF root)"
            )
        _resolve_relative_meshes(root, upath.parent)
        fixed = _fix_massless_joints(root)
        if fixed:
            self.notes.append(f"{len(fixed)} joints move no mass and are fixed at 0: {', '.join(fixed)}")
        raised = _regularize_singular_inertias(root)
        if raised:
            self.notes.append(f"{len(raised)} links have a singular inertia, raised to a 1 mm radius of gyration: "
                              f"{', '.join(raised)}")
        xml = ET.tostring(root, encoding="unicode")
        return _resolve_package_uris(xml, config.package_dirs)

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, name_or_path: str | pathlib.Path) -> "Robot":
        """A built-in robot by name (see `builtin_robots()`), or a robot TOML file by path."""
        s = str(name_or_path)
        cand = DATA_DIR / s / f"{s}.toml"
        if "/" not in s and "\\" not in s and not s.endswith(".toml"):
            if cand.is_file():
                return cls(parse_config(cand))
            raise RobotConfigError(f"unknown robot {s!r}: expected one of {builtin_robots()} or a path to a .toml file")
        return cls(parse_config(s))

    # ------------------------------------------------------------------ helpers
    def _contact_points_world(self, q, data=None):
        data = data or self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        out = {}
        for side, foot in self.feet.items():
            M = data.oMf[foot.frame_id]
            out[side] = foot.contact_points_F @ M.rotation.T + M.translation
        return out

    def contact_points_world(self, q) -> dict:
        """{"left": (n, 3), "right": (n, 3)}: the contact points in the world frame at configuration q (m)."""
        return self._contact_points_world(np.asarray(q, dtype=float))

    # ------------------------------------------------------------------ structure from the tree
    @property
    def leg_joints(self) -> dict:
        """{"left": [...], "right": [...]}: the joints from the root to each foot frame (root side first)."""
        return self.structure.leg_joints

    def leg_v_indices(self) -> dict:
        """{side: (k,) indices into v of that leg's joints}."""
        m = self.model
        return {s: np.array([m.joints[m.getJointId(n)].idx_v for n in js], dtype=int) for s, js in self.leg_joints.items()}

    @property
    def ik_joint_weights(self) -> dict:
        """Posture weight of each joint in the IK, by its chain role (`locoqp.robots.derived.ik_joint_weights`)."""
        return ik_joint_weights(self.structure)

    def mud_bodies(self) -> list:
        """Links of the shins and feet: the bodies moved by the leg joints from the knee (the leg joint nearest half
        the hip height) down to each foot."""
        m = self.model
        out = []
        for s, js in self.leg_joints.items():
            below = {m.getJointId(n) for n in js[js.index(self.structure.knee_joint[s]):]}
            out += [f.name for f in m.frames if f.type == pin.FrameType.BODY and f.parentJoint in below and f.name not in out]
        return out

    def hose_attachment(self) -> tuple:
        """(link, offset (3,) m in its frame): the back of the root link, one radius of gyration about its vertical
        axis behind the root's centre of mass (the link's own size: sqrt(I_zz / m))."""
        I = self.model.inertias[1]  # the root joint's body (links fused to it included)
        r = float(np.sqrt(max(I.inertia[2, 2], 1e-9) / max(I.mass, 1e-9)))
        c = np.array(I.lever, dtype=float)
        return self.root_link, (float(c[0] - r), float(c[1]), float(c[2]))

    def fall_height_m(self, nominal_base_height_m: float) -> float:
        """Base height above the ground (m) below which the robot has fallen: the hips sunk by a thigh (the nominal
        hip-to-knee height), from a nominal base height."""
        s = self.structure
        return float(nominal_base_height_m - (s.hip_height_m - s.knee_height_m))

    @property
    def walking_posture(self) -> np.ndarray:
        """The IK's reference posture for walking (nq,): the nominal pose when its COM is at the walking height or
        below it; else the nominal pose with the COM lowered to the walking height, knees bent (solved once by the
        IK from a seed whose knees are bent by 0.3 rad toward the middle of their range: a straight knee is a
        singular point where the IK cannot lower the hips)."""
        if self._walking_posture is None:
            self._walking_posture = lowered_posture(self)
        return self._walking_posture

    def actuated_joint_index(self, name: str) -> int:
        """Index of an actuated joint in tau (raises KeyError naming the joint)."""
        try:
            return self.actuated_joint_names.index(name)
        except ValueError:
            raise KeyError(f"{name!r} is not an actuated joint of {self.name}") from None

    def pd_gains(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint-space PD gains (nu,) each: Kp N m/rad, Kd N m s/rad (gains.pd_kp/kd times gains.pd_scale, both
        resolved: `derived.resolve_gains`): the PD hold of the simulated robot without the QP (plant tests,
        bench_sim); not used by the QP controllers."""
        scale = np.array([self.gains.pd_scale[n] for n in self.actuated_joint_names])
        return self.gains.pd_kp * scale, self.gains.pd_kd * scale

    def description(self) -> dict:
        """Everything the controller needs, as plain Python/NumPy values (no Pinocchio objects)."""
        g = self.gains
        return {
            "name": self.name,
            "urdf_xml": self.urdf_xml,
            "root_link": self.root_link,
            "nq": self.nq,
            "nv": self.nv,
            "mass_kg": self.mass_kg,
            "feet": {
                side: {
                    "frame": f.frame,
                    "contact_points_F": f.contact_points_F.copy(),
                    "sole_center_F": f.sole_center_F,
                }
                for side, f in self.feet.items()
            },
            "mu": self.mu,
            "actuated_joint_names": list(self.actuated_joint_names),
            "actuated_v_indices": self.actuated_v_indices.copy(),
            "actuated_q_indices": self.actuated_q_indices.copy(),
            "torque_lower": self.torque_lower.copy(),
            "torque_upper": self.torque_upper.copy(),
            "q_lower": self.q_lower.copy(),
            "q_upper": self.q_upper.copy(),
            "velocity_limit": self.velocity_limit.copy(),
            "q_nominal": self.q_nominal.copy(),
            "com_height_m": self.com_height_m,
            "walking_com_height_m": self.walking_com_height_m,
            "gains": {
                **{k: getattr(g, k) for k in g.__dataclass_fields__ if k not in ("weights", "pd_scale")},
                "weights": dict(g.weights),
                "pd_kp": self.pd_gains()[0],
                "pd_kd": self.pd_gains()[1],
            },
            "leg_joints": {s: list(v) for s, v in self.structure.leg_joints.items()},
            "walking": {k: getattr(self.walking, k) for k in self.walking.__dataclass_fields__},
        }

    def __repr__(self):
        return f"Robot({self.name!r}, nq={self.nq}, nv={self.nv}, nu={self.nu}, mass={self.mass_kg:.3f} kg)"
