"""Build the MuJoCo model of a `Robot` in a terrain, programmatically with MjSpec, from the robot's URDF.

What the scene contains:
- the URDF (MuJoCo's URDF importer; static links fused into their parent), a free joint named ``root`` on
  the root link;
- a torque motor per actuated joint (in the robot's actuated order, named ``<joint>_motor``), with
  ``ctrlrange`` = the robot's (possibly asymmetric) torque limits, and the joint's ``actfrcrange`` set to the
  same so that MuJoCo's URDF effort clamp agrees;
- foot contacts: per config contact point p_F a sphere of radius r whose lowest point is p_F when the sole is
  flat (center p_F + r z_F), condim 3, the config's friction, priority 1 so its friction/solref win;
- the URDF's own collision geoms are disabled, except (optionally) against the terrain so a fall lands
  on the body instead of passing through the floor; no self-collision at all;
- terrain (ground plane and pieces), a light, a tracking-friendly visual setup;
- payloads (`Payload`) welded to links;
- hoses (`Hose`): each a separate kinematic tree (a free joint on its first link, ball joints between
  links) whose first end is pinned to a site on the robot by a "connect" equality constraint, so the
  robot's subtree (its joints, mass matrix, COM) stays exactly the Pinocchio model's. Capsule geoms with
  contype BODY and no affinity: they touch the terrain (whose affinity is FEET | BODY) and nothing else.
  Names: bodies ``locoqp_hose<k>_link<i>``, joints ``locoqp_hose<k>_free`` / ``locoqp_hose<k>_ball<i>``,
  sites ``locoqp_hose<k>_anchor`` (on the robot) and ``locoqp_hose<k>_pin``, equality ``locoqp_hose<k>``
  (see `hose_names`). The plant lays the hose out on the terrain at reset.
"""

from __future__ import annotations

import pathlib
import re
import warnings
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from .terrain import CONTACT_BODY, CONTACT_FEET, Terrain

FREE_JOINT = "root"

# Hose: the pin's soft-constraint time constant (s, damping ratio 1; >= 2 dt_sim for a stable constraint)
HOSE_PIN_SOLREF = (0.004, 1.0)
# rotor-like inertia added to each hose ball joint (kg m^2): keeps the thin links' twist (about the hose
# axis, inertia m r^2 / 2 ~ 3e-4 kg m^2 for a 0.75 kg, 3 cm link) well conditioned at 1 kHz
HOSE_ARMATURE_KGM2 = 1e-3


def hose_names(k: int, n_links: int) -> dict:
    """Names of hose k's MuJoCo elements (see the module docstring)."""
    p = f"locoqp_hose{k}"
    return {"links": [f"{p}_link{i}" for i in range(n_links)], "free": f"{p}_free",
            "balls": [f"{p}_ball{i}" for i in range(1, n_links)], "anchor": f"{p}_anchor", "pin": f"{p}_pin",
            "equality": p}


@dataclass(frozen=True)
class ContactOptions:
    """Contact model of the feet (MuJoCo soft contacts; see MuJoCo's solref/solimp docs).

    sphere_radius_m: radius of the foot contact spheres; solref (timeconst s, dampratio); solimp (5 values);
    torsional/rolling friction of the spheres; cone "pyramidal" or "elliptic".
    """

    sphere_radius_m: float = 0.005
    solref: tuple = (0.004, 1.0)
    solimp: tuple = (0.95, 0.99, 0.001, 0.5, 2.0)
    torsional_friction: float = 0.0
    rolling_friction: float = 0.0
    cone: str = "pyramidal"


def quat_wxyz_from_R(R) -> np.ndarray:
    """MuJoCo's (w, x, y, z) unit quaternion of a rotation matrix (Pinocchio's conversion)."""
    x, y, z, w = pin.Quaternion(np.asarray(R, dtype=float)).coeffs()
    return np.array([w, x, y, z])


def locate_frame(robot, name: str):
    """(pinocchio parent joint name, R_JF, p_JF) for a link/frame of the robot.

    The MuJoCo body of a Pinocchio joint has the joint's frame (the child link frame of that URDF joint),
    so this places a point of any link, fused or not, in a MuJoCo body.
    """
    m = robot.model
    if not m.existFrame(name):
        raise ValueError(f"{name!r} is not a link or frame of robot {robot.name!r}")
    f = m.frames[m.getFrameId(name)]
    return m.names[f.parentJoint], np.array(f.placement.rotation), np.array(f.placement.translation)


def _mj_body_of_joint(spec_or_model_names, robot, joint_name):
    """Body name in the MuJoCo spec that carries a Pinocchio joint (root_joint -> the root link)."""
    if joint_name == "root_joint" or joint_name == "universe":
        return robot.root_link
    return spec_or_model_names[joint_name]


MUJOCO_MESH_FORMATS = (".stl", ".obj", ".msh")  # mesh files MuJoCo decodes (not .dae)


def drop_unsupported_meshes(xml: str) -> tuple:
    """(xml, dropped): the URDF without the <visual> and <collision> elements whose mesh file MuJoCo cannot decode
    (see MUJOCO_MESH_FORMATS), and the file names dropped. The feet stand on the config's contact points either
    way; `build_spec` gives each foot a box spanning its contact points to be seen in renders instead."""
    dropped = []

    def repl(m):
        fn = re.search(r'filename\s*=\s*"([^"]+)"', m.group(0))
        if fn and not fn.group(1).lower().endswith(MUJOCO_MESH_FORMATS):
            dropped.append(fn.group(1))
            return ""
        return m.group(0)

    for tag in ("visual", "collision"):
        xml = re.sub(rf"<{tag}\b[^>]*>(?:(?!</{tag}>).)*?<mesh\b(?:(?!</{tag}>).)*?</{tag}>", repl, xml, flags=re.S)
    return xml, dropped


def _urdf_for_mujoco(xml: str, strip_meshes: bool) -> str:
    if strip_meshes == "visual" or strip_meshes is True:
        # drop every <visual> whose geometry is a mesh (collision meshes stay: a fall lands on them)
        xml = re.sub(r"<visual\b[^>]*>(?:(?!</visual>).)*?<mesh\b(?:(?!</visual>).)*?</visual>", "", xml, flags=re.S)
    if strip_meshes is True:
        xml = re.sub(r"<collision\b[^>]*>(?:(?!</collision>).)*?<mesh\b(?:(?!</collision>).)*?</collision>", "", xml, flags=re.S)
    tag = '<mujoco><compiler strippath="false" discardvisual="false" balanceinertia="false" fusestatic="true"/></mujoco>'
    out, n = re.subn(r"(<robot\b[^>]*>)", lambda m: m.group(1) + tag, xml, count=1)
    if n != 1:
        raise ValueError("URDF has no <robot> element")
    return out


def build_spec(robot, terrain: Terrain | None = None, contact: ContactOptions | None = None, payloads=(),
               dt_sim: float = 0.001, integrator: str = "implicitfast", collide_body_with_terrain: bool = True,
               visual_meshes: bool = True, offscreen_size=(1280, 720), hoses=()):
    """The MjSpec of the scene (not compiled). See the module docstring."""
    terrain = terrain or Terrain.flat()
    contact = contact or ContactOptions()
    urdf_xml, dropped = drop_unsupported_meshes(robot.urdf_xml)
    if dropped:
        kinds = sorted({pathlib.Path(f).suffix for f in dropped})
        warnings.warn(f"{robot.name}: MuJoCo cannot load {len(dropped)} mesh files ({', '.join(kinds)}): their visual "
                      "and collision geoms are left out of the plant; the feet stand on the config's contact points "
                      "(shown as boxes)")
    try:
        if getattr(robot, "mjcf_path", None) is not None:  # an MJCF robot: MuJoCo reads its own file
            spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
            spec.compiler.fusestatic = True
        else:
            spec = mujoco.MjSpec.from_string(_urdf_for_mujoco(urdf_xml, strip_meshes=False if visual_meshes else "visual"))
    except Exception as e:
        if not visual_meshes or getattr(robot, "mjcf_path", None) is not None:
            raise
        # e.g. .dae meshes (unsupported by MuJoCo): fall back to a model without meshes
        warnings.warn(f"MuJoCo could not load the meshes of {robot.name} ({e}); building the plant without meshes")
        spec = mujoco.MjSpec.from_string(_urdf_for_mujoco(urdf_xml, strip_meshes=True))

    spec.modelname = f"locoqp_{robot.name}"
    spec.option.timestep = dt_sim
    integrators = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                   "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}
    if integrator not in integrators:
        raise ValueError(f"integrator must be one of {sorted(integrators)}, got {integrator!r}")
    spec.option.integrator = integrators[integrator]
    cones = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}
    if contact.cone not in cones:
        raise ValueError(f"ContactOptions.cone must be one of {sorted(cones)}, got {contact.cone!r}")
    spec.option.cone = cones[contact.cone]
    spec.visual.global_.offwidth = int(offscreen_size[0])
    spec.visual.global_.offheight = int(offscreen_size[1])

    root = spec.worldbody.first_body()
    if root is None or root.name != robot.root_link:
        raise ValueError(f"MuJoCo's root body is {getattr(root, 'name', None)!r}, expected {robot.root_link!r}")
    fj = next((j for j in root.joints if j.type == mujoco.mjtJoint.mjJNT_FREE), None) or root.add_freejoint()
    fj.name = FREE_JOINT

    # robot geoms: visuals stay visual (group 1); collisions only against the terrain (optional), and
    # never for the foot bodies: their contact with the ground is the config's contact points only
    foot_bodies = set()
    for foot in robot.feet.values():
        jname = locate_frame(robot, foot.frame)[0]
        foot_bodies.add(robot.root_link if jname == "root_joint" else spec.joint(jname).parent.name)
    for body in spec.bodies:
        for g in body.geoms:
            if g.contype == 0 and g.conaffinity == 0:
                g.group = 1
                continue
            g.contype = CONTACT_BODY if (collide_body_with_terrain and body.name not in foot_bodies) else 0
            g.conaffinity = 0
            g.group = 3
            g.rgba = [0.8, 0.3, 0.3, 0.0]  # invisible in renders by default

    # joints carrying a pinocchio joint: mujoco body names
    joint_body = {}
    for body in spec.bodies:
        for j in body.joints:
            joint_body[j.name] = body.name

    # actuators (robot order) and actuator force ranges
    for name, lo, hi in zip(robot.actuated_joint_names, robot.torque_lower, robot.torque_upper):
        j = spec.joint(name)
        if j is None:
            raise ValueError(f"actuated joint {name!r} is missing from the MuJoCo model")
        j.actfrcrange = [float(lo), float(hi)]
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a = spec.add_actuator()
        a.name = f"{name}_motor"
        a.target = name
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.biastype = mujoco.mjtBias.mjBIAS_NONE
        a.gainprm[0] = 1.0
        a.ctrlrange = [float(lo), float(hi)]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE

    # foot contact spheres
    r = contact.sphere_radius_m
    if not r > 0:
        raise ValueError(f"ContactOptions.sphere_radius_m must be positive, got {r}")
    friction = [robot.mu, contact.torsional_friction, contact.rolling_friction]
    foot_geoms = {}
    for side, foot in robot.feet.items():
        jname, R_JF, p_JF = locate_frame(robot, foot.frame)
        body = spec.body(_mj_body_of_joint(joint_body, robot, jname))
        names = []
        for i, p_F in enumerate(foot.contact_points_F):
            g = body.add_geom()
            g.name = f"{side}_foot_contact_{i}"
            g.type = mujoco.mjtGeom.mjGEOM_SPHERE
            g.size = [r, 0, 0]
            g.pos = (R_JF @ (p_F + np.array([0.0, 0.0, r])) + p_JF).tolist()
            g.contype = CONTACT_FEET
            g.conaffinity = 0
            g.condim = 3
            g.priority = 1
            g.friction = friction
            g.solref = list(contact.solref)
            g.solimp = list(contact.solimp)
            g.rgba = [0.9, 0.1, 0.1, 1.0]
            g.group = 2
            g.mass = 0.0
            names.append(g.name)
        foot_geoms[side] = names
        if dropped:  # a visual box spanning the contact points (the foot's own mesh was dropped)
            P = np.asarray(foot.contact_points_F, dtype=float)
            lo, hi = P.min(axis=0), P.max(axis=0)
            g = body.add_geom()
            g.name = f"{side}_foot_box"
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            half = np.maximum(0.5 * (hi - lo), 1e-3)
            half[2] = max(half[2], 0.01)
            g.size = half.tolist()
            g.pos = (R_JF @ (0.5 * (lo + hi) + np.array([0.0, 0.0, half[2]])) + p_JF).tolist()
            g.quat = quat_wxyz_from_R(R_JF).tolist()
            g.contype = 0
            g.conaffinity = 0
            g.mass = 0.0
            g.group = 1
            g.rgba = [0.5, 0.5, 0.5, 1.0]

    # payloads
    for k, pl in enumerate(payloads):
        jname, R_JF, p_JF = locate_frame(robot, pl.body)
        parent = spec.body(_mj_body_of_joint(joint_body, robot, jname))
        b = parent.add_body()
        b.name = f"payload_{k}"
        b.pos = (R_JF @ np.asarray(pl.offset_m, dtype=float) + p_JF).tolist()
        b.quat = quat_wxyz_from_R(R_JF).tolist()
        b.mass = float(pl.mass_kg)
        b.inertia = pl.inertia_diag()
        b.explicitinertial = True
        g = b.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [0.5 * s for s in pl.size_m]
        g.contype = 0
        g.conaffinity = 0
        g.mass = 0.0
        g.rgba = [0.2, 0.5, 0.9, 0.8]
        g.group = 1

    for k, hose in enumerate(hoses):
        _add_hose(spec, robot, joint_body, k, hose)

    terrain.add_to_spec(spec, friction)
    light = spec.worldbody.add_light()
    light.pos = [0, 0, 6]
    light.dir = [0, 0, -1]
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.diffuse = [0.7, 0.7, 0.7]
    light.castshadow = True
    return spec, foot_geoms


def _add_hose(spec, robot, joint_body, k: int, hose) -> None:
    """Hose k (a `Hose`): links along +x of their frames (origin at the end nearer the robot), straight
    along -x from the world origin here; `Plant.reset` lays it out."""
    names = hose_names(k, hose.n_links)
    jname, R_JF, p_JF = locate_frame(robot, hose.attach_link)
    parent = spec.body(_mj_body_of_joint(joint_body, robot, jname))
    anchor = parent.add_site()
    anchor.name = names["anchor"]
    anchor.pos = (R_JF @ np.asarray(hose.attach_offset_m, dtype=float) + p_JF).tolist()
    anchor.group = 4
    L, r, m = hose.link_length_m, hose.radius_m, hose.link_mass_kg
    body = spec.worldbody
    for i in range(hose.n_links):
        body = body.add_body()
        body.name = names["links"][i]
        if i == 0:
            body.pos = [0.0, 0.0, r]
            body.quat = [0.0, 0.0, 0.0, 1.0]  # x along world -x
            fj = body.add_freejoint()
            fj.name = names["free"]
            pin_site = body.add_site()
            pin_site.name = names["pin"]
            pin_site.group = 4
        else:
            body.pos = [L, 0.0, 0.0]
            j = body.add_joint()
            j.name = names["balls"][i - 1]
            j.type = mujoco.mjtJoint.mjJNT_BALL
            j.damping = [hose.joint_damping_Nms_per_rad, 0.0, 0.0]
            j.stiffness = [hose.joint_stiffness_Nm_per_rad, 0.0, 0.0]
            j.armature = HOSE_ARMATURE_KGM2
        # a solid rod: I_axis = m r^2 / 2, I_perp = m (3 r^2 + L^2) / 12 about its centre
        body.mass = m
        body.ipos = [0.5 * L, 0.0, 0.0]
        body.inertia = [0.5 * m * r * r, m * (3 * r * r + L * L) / 12, m * (3 * r * r + L * L) / 12]
        body.explicitinertial = True
        g = body.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        g.fromto = [0.0, 0.0, 0.0, L, 0.0, 0.0]
        g.size = [r, 0.0, 0.0]
        g.mass = 0.0
        g.contype = CONTACT_BODY
        g.conaffinity = 0
        g.condim = 3
        g.priority = 2  # its friction wins over the terrain's
        g.friction = [hose.friction, 0.005, 0.0001]
        g.rgba = [0.95, 0.6, 0.1, 1.0] if i % 2 == 0 else [0.2, 0.2, 0.2, 1.0]
        g.group = 1  # visible with the robot's visuals; not in group 0 (terrain ray queries)
    eq = spec.add_equality()
    eq.name = names["equality"]
    eq.type = mujoco.mjtEq.mjEQ_CONNECT
    eq.objtype = mujoco.mjtObj.mjOBJ_SITE
    eq.name1 = names["anchor"]
    eq.name2 = names["pin"]
    eq.solref = list(HOSE_PIN_SOLREF)
