#!/usr/bin/env python3
"""Write locoqp's own Atlas model, ``python/locoqp/robots/data/atlas/atlas.urdf``, from the figures below.

The figures (link masses, centres of mass and inertias; joint origins, axes, position/velocity/effort
limits and damping) are those of the Atlas v3 description the reference paper's controller ran on
(Kuindersma, Permenter, Tedrake, ICRA 2014): Drake's ``examples/Atlas/urdf/atlas_minimal_contact.urdf``
(BSD 3-Clause), typed in here as data. The visuals are our own primitive shapes (no meshes), and each foot
gets a collision box whose four bottom corners are the reference's four foot contact points; the other
links use their visual primitives as collision shapes.

Torque limits: the URDF ``effort`` written here is the reference's symmetric, conservative bound
(min(|effort_min|, effort_max)); the asymmetric ``effort_min``/``effort_max`` figures, which standard URDF
cannot carry, are kept in ``atlas.toml`` (``[actuation.torque_limits]``) and used by locoqp.

Run from the repository root:  python tools/write_atlas_urdf.py  (add --check to compare with the
committed file instead of writing it).
"""

import argparse
import math
import pathlib
import sys

# link -> (mass kg, COM in link frame m, inertia about COM (ixx, ixy, ixz, iyy, iyz, izz) kg m^2)
LINKS = {
    'l_clav': (3.45, (0.0, 0.048, 0.084), (0.011, 0.0, 0.0, 0.009, -0.004, 0.004)),
    'l_farm': (3.388, (0.0, -0.065, 0.0), (0.00656, 0.0, 0.0, 0.00358, 0.0, 0.00656)),
    'l_foot': (2.05, (0.027, 0.0, -0.067), (0.002, 0.0, 0.0, 0.007, 0.0, 0.008)),
    'l_hand': (2.509, (0.0, 0.0, 0.0), (0.00265, 0.0, 0.0, 0.00446, 0.0, 0.00446)),
    'l_larm': (2.509, (0.0, 0.0, 0.0), (0.00265, 0.0, 0.0, 0.00446, 0.0, 0.00446)),
    'l_lglut': (0.866, (0.0133341, 0.0170484, -0.0312052), (0.000691326, -2.24344e-05, 2.50508e-06, 0.00126856, 0.000137862, 0.00106487)),
    'l_lleg': (5.479, (0.001, 0.0, -0.187), (0.077, 0.0, -0.003, 0.076, 0.0, 0.01)),
    'l_scap': (3.012, (0.0, 0.0, 0.0), (0.00319, 0.0, 0.0, 0.00583, 0.0, 0.00583)),
    'l_talus': (0.125, (0.0, 0.0, 0.0), (1.01674e-05, 0.0, 0.0, 8.42775e-06, 0.0, 1.30101e-05)),
    'l_uarm': (3.388, (0.0, -0.065, 0.0), (0.00656, 0.0, 0.0, 0.00358, 0.0, 0.00656)),
    'l_uglut': (0.648, (0.00529262, -0.00344732, 0.00313046), (0.00074276, -3.79607e-08, -2.79549e-05, 0.000688179, -3.2735e-08, 0.00041242)),
    'l_uleg': (9.209, (0.0, 0.0, -0.21), (0.09, 0.0, 0.0, 0.09, 0.0, 0.02)),
    'ltorso': (2.409, (-0.0112984, -3.15366e-06, 0.0746835), (0.0039092, -5.04491e-08, -0.000342157, 0.00341694, 4.87119e-07, 0.00174492)),
    'mtorso': (0.69, (-0.00816266, -0.0131245, 0.0305974), (0.000454181, -6.10764e-05, 3.94009e-05, 0.000483282, 5.27463e-05, 0.000444215)),
    'pelvis': (17.882, (0.0111, 0.0, 0.0271), (0.1244, 0.0008, -0.0007, 0.0958, -0.0005, 0.1167)),
    'r_clav': (3.45, (0.0, -0.048, 0.084), (0.011, 0.0, 0.0, 0.009, 0.004, 0.004)),
    'r_farm': (3.388, (0.0, 0.065, 0.0), (0.00656, 0.0, 0.0, 0.00358, 0.0, 0.00656)),
    'r_foot': (2.05, (0.027, 0.0, -0.067), (0.002, 0.0, 0.0, 0.007, 0.0, 0.008)),
    'r_hand': (2.509, (0.0, 0.0, 0.0), (0.00265, 0.0, 0.0, 0.00446, 0.0, 0.00446)),
    'r_larm': (2.509, (0.0, 0.0, 0.0), (0.00265, 0.0, 0.0, 0.00446, 0.0, 0.00446)),
    'r_lglut': (0.866, (0.0133341, -0.0170484, -0.0312052), (0.000691326, 2.24344e-05, 2.50508e-06, 0.00126856, -0.000137862, 0.00106487)),
    'r_lleg': (5.479, (0.001, 0.0, -0.187), (0.077, -0.0, -0.003, 0.076, -0.0, 0.01)),
    'r_scap': (3.012, (0.0, 0.0, 0.0), (0.00319, 0.0, 0.0, 0.00583, 0.0, 0.00583)),
    'r_talus': (0.125, (0.0, 0.0, 0.0), (1.01674e-05, 0.0, 0.0, 8.42775e-06, 0.0, 1.30101e-05)),
    'r_uarm': (3.388, (0.0, 0.065, 0.0), (0.00656, 0.0, 0.0, 0.00358, 0.0, 0.00656)),
    'r_uglut': (0.648, (0.00529262, 0.00344732, 0.00313046), (0.00074276, 3.79607e-08, -2.79549e-05, 0.000688179, 3.2735e-08, 0.00041242)),
    'r_uleg': (9.209, (0.0, 0.0, -0.21), (0.09, 0.0, 0.0, 0.09, 0.0, 0.02)),
    'utorso': (52.0, (-0.0923, 0.0, 0.3), (1.466, 0.00362, 0.336, 1.51, 0.001, 1.3)),
    'head': (1.477574, (-0.075493, 3.3383e-05, 0.02774), (0.0036053766, -1.5797e-06, -0.00089293, 0.002080106, -6.8415e-07, 0.001782985)),
}
# (joint, parent link, child link, origin xyz in parent m (rpy all zero), axis, lower rad, upper rad,
#  URDF effort N m, effort_min N m or None, effort_max N m or None, velocity rad/s, damping N m s/rad)
JOINTS = [
    ('back_bkx', 'mtorso', 'utorso', (0.0, 0.0, 0.05), (1.0, 0.0, 0.0), -0.698132, 0.698132, 200.0, None, None, 12.0, 0.1),
    ('back_bky', 'ltorso', 'mtorso', (0.0, 0.0, 0.16197), (0.0, 1.0, 0.0), -0.262, 0.524, 206.843, None, None, 12.0, 0.1),
    ('back_bkz', 'pelvis', 'ltorso', (-0.0125, 0.0, 0.0), (0.0, 0.0, 1.0), -0.663225, 0.663225, 114.0, None, None, 12.0, 0.1),
    ('l_arm_elx', 'l_uarm', 'l_larm', (0.0, 0.119, 0.00921), (1.0, 0.0, 0.0), 0.0, 2.35619, 55.0, None, None, 12.0, 0.1),
    ('l_arm_ely', 'l_scap', 'l_uarm', (0.0, 0.187, 0.016), (0.0, 1.0, 0.0), 0.0, 3.14159, 55.0, None, None, 12.0, 0.1),
    ('l_arm_shx', 'l_clav', 'l_scap', (0.0, 0.14035, 0.19609), (1.0, 0.0, 0.0), -1.5708, 1.5708, 107.0, None, None, 12.0, 0.1),
    ('l_arm_usy', 'utorso', 'l_clav', (0.06441, 0.13866, 0.10718), (0.0, 0.5, 0.866025), -1.5708, 0.785398, 75.0, None, None, 12.0, 0.1),
    ('l_arm_mwx', 'l_farm', 'l_hand', (0.0, 0.119, 0.00921), (1.0, 0.0, 0.0), -1.1781, 1.1781, 55.0, None, None, 12.0, 0.1),
    ('l_arm_uwy', 'l_larm', 'l_farm', (0.0, 0.187, -0.00921), (0.0, 1.0, 0.0), 0.0, 3.14159, 55.0, None, None, 12.0, 0.1),
    ('l_leg_akx', 'l_talus', 'l_foot', (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -0.8, 0.8, 130.0, None, None, 12.0, 1.0),
    ('l_leg_aky', 'l_lleg', 'l_talus', (0.0, 0.0, -0.422), (0.0, 1.0, 0.0), -1.0, 0.7, 350.0, None, None, 12.0, 1.0),
    ('l_leg_hpx', 'l_uglut', 'l_lglut', (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -0.523599, 0.523599, 250.0, -343.0, 250.0, 12.0, 0.1),
    ('l_leg_hpy', 'l_lglut', 'l_uleg', (0.05, 0.0, -0.05), (0.0, 1.0, 0.0), -1.72072, 0.524821, 260.0, -260.0, 353.0, 12.0, 0.1),
    ('l_leg_hpz', 'pelvis', 'l_uglut', (0.0, 0.089, 0.0), (0.0, 0.0, 1.0), -0.174533, 1.22173, 68.0, -105.0, 68.0, 12.0, 0.1),
    ('l_leg_kny', 'l_uleg', 'l_lleg', (-0.05, 0.0, -0.374), (0.0, 1.0, 0.0), 0.0, 2.38569, 220.0, -300.0, 220.0, 12.0, 0.1),
    ('neck_ay', 'utorso', 'head', (0.21672, 0.0, 0.53796), (0.0, 1.0, 0.0), -0.602139, 1.14494, 5.0, None, None, 12.0, 0.1),
    ('r_arm_elx', 'r_uarm', 'r_larm', (0.0, -0.119, 0.00921), (1.0, 0.0, 0.0), -2.35619, 0.0, 55.0, None, None, 12.0, 0.1),
    ('r_arm_ely', 'r_scap', 'r_uarm', (0.0, -0.187, 0.016), (0.0, 1.0, 0.0), 0.0, 3.14159, 55.0, None, None, 12.0, 0.1),
    ('r_arm_shx', 'r_clav', 'r_scap', (0.0, -0.14035, 0.19609), (1.0, 0.0, 0.0), -1.5708, 1.5708, 107.0, None, None, 12.0, 0.1),
    ('r_arm_usy', 'utorso', 'r_clav', (0.06441, -0.13866, 0.10718), (0.0, 0.5, -0.866025), -1.5708, 0.785398, 75.0, None, None, 12.0, 0.1),
    ('r_arm_mwx', 'r_farm', 'r_hand', (0.0, -0.119, 0.00921), (1.0, 0.0, 0.0), -1.1781, 1.1781, 55.0, None, None, 12.0, 0.1),
    ('r_arm_uwy', 'r_larm', 'r_farm', (0.0, -0.187, -0.00921), (0.0, 1.0, 0.0), 0.0, 3.14159, 55.0, None, None, 12.0, 0.1),
    ('r_leg_akx', 'r_talus', 'r_foot', (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -0.8, 0.8, 130.0, None, None, 12.0, 1.0),
    ('r_leg_aky', 'r_lleg', 'r_talus', (0.0, 0.0, -0.422), (0.0, 1.0, 0.0), -1.0, 0.7, 350.0, None, None, 12.0, 1.0),
    ('r_leg_hpx', 'r_uglut', 'r_lglut', (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), -0.523599, 0.523599, 250.0, -250.0, 343.0, 12.0, 0.1),
    ('r_leg_hpy', 'r_lglut', 'r_uleg', (0.05, 0.0, -0.05), (0.0, 1.0, 0.0), -1.72072, 0.524821, 260.0, -260.0, 353.0, 12.0, 0.1),
    ('r_leg_hpz', 'pelvis', 'r_uglut', (0.0, -0.089, 0.0), (0.0, 0.0, 1.0), -1.22173, 0.174533, 68.0, -68.0, 105.0, 12.0, 0.1),
    ('r_leg_kny', 'r_uleg', 'r_lleg', (-0.05, 0.0, -0.374), (0.0, 1.0, 0.0), 0.0, 2.38569, 220.0, -300.0, 220.0, 12.0, 0.1),
]

# The four contact points of each foot, in the foot link frame (m): heel and toe corners of the sole.
FOOT_CONTACT_X = (-0.082, 0.178)
FOOT_CONTACT_Y = 0.0624435
FOOT_SOLE_Z = -0.081119

HALF_PI = 0.5 * math.pi
# Visual primitives (our own, approximate): link -> list of (kind, size, xyz, rpy, material).
# kind: "box" (size = x y z), "cylinder" (size = radius length, axis along z before rpy), "sphere" (radius).
ALONG_Y = (HALF_PI, 0.0, 0.0)
NONE = (0.0, 0.0, 0.0)


def _arm_visuals(s):
    """s = +1 for the left arm, -1 for the right arm (the arm links extend along +/- y)."""
    return {
        "clav": [("cylinder", (0.055, 0.16), (0.0, s * 0.07, 0.1), (HALF_PI * 0.6 * s, 0.0, 0.0), "dark")],
        "scap": [("cylinder", (0.055, 0.187), (0.0, s * 0.0935, 0.0), ALONG_Y, "orange")],
        "uarm": [("cylinder", (0.05, 0.119), (0.0, s * 0.06, 0.0), ALONG_Y, "dark")],
        "larm": [("cylinder", (0.048, 0.187), (0.0, s * 0.0935, 0.0), ALONG_Y, "orange")],
        "farm": [("cylinder", (0.045, 0.119), (0.0, s * 0.06, 0.0), ALONG_Y, "dark")],
        "hand": [("box", (0.09, 0.2, 0.05), (0.0, s * 0.14, 0.0), NONE, "grey")],
    }


def _leg_visuals():
    sole_len = FOOT_CONTACT_X[1] - FOOT_CONTACT_X[0]
    sole_cx = 0.5 * (FOOT_CONTACT_X[0] + FOOT_CONTACT_X[1])
    return {
        "uglut": [("sphere", (0.05,), NONE, NONE, "dark")],
        "lglut": [("sphere", (0.055,), (0.02, 0.0, -0.03), NONE, "dark")],
        "uleg": [("cylinder", (0.075, 0.374), (-0.025, 0.0, -0.187), NONE, "orange")],
        "lleg": [("cylinder", (0.06, 0.422), (0.0, 0.0, -0.211), NONE, "grey")],
        "talus": [("sphere", (0.035,), NONE, NONE, "dark")],
        "foot": [("box", (sole_len, 2 * FOOT_CONTACT_Y, 0.05), (sole_cx, 0.0, FOOT_SOLE_Z + 0.025), NONE, "dark")],
    }


def visuals():
    out = {
        "pelvis": [("box", (0.22, 0.3, 0.16), (0.0, 0.0, 0.0), NONE, "grey")],
        "ltorso": [("sphere", (0.06,), (0.0, 0.0, 0.08), NONE, "dark")],
        "mtorso": [("sphere", (0.06,), (0.0, 0.0, 0.03), NONE, "dark")],
        "utorso": [("box", (0.34, 0.42, 0.46), (-0.04, 0.0, 0.3), NONE, "orange")],
        "head": [("box", (0.16, 0.16, 0.16), (-0.06, 0.0, 0.03), NONE, "grey")],
    }
    for side, s in (("l", 1.0), ("r", -1.0)):
        for k, v in _arm_visuals(s).items():
            out[f"{side}_{k}"] = v
        for k, v in _leg_visuals().items():
            out[f"{side}_{k}"] = v
    return out


MATERIALS = {"orange": "0.91 0.44 0.03 1", "dark": "0.2 0.2 0.22 1", "grey": "0.6 0.6 0.62 1"}


def physical_inertia(inertia):
    """The inertia with its principal moments raised, if needed, to satisfy the triangle inequality
    I1 + I2 >= I3 (a real body's inertia does). Only the reference's head violates it
    (0.00142 + 0.00208 < 0.00397 kg m^2); MuJoCo would silently replace it, Pinocchio would keep it, and
    the controller's model and the plant would disagree. Returns the 6 entries and whether it changed."""
    import numpy as np

    ixx, ixy, ixz, iyy, iyz, izz = inertia
    I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    w, V = np.linalg.eigh(I)  # ascending
    deficit = w[2] - (w[0] + w[1])
    if deficit <= 0:
        return inertia, False
    w = w + np.array([0.5, 0.5, 0.0]) * deficit * 1.02
    J = V @ np.diag(w) @ V.T
    return (J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2], J[2, 2]), True


def _f(x):
    return repr(float(x))


def _v(xs):
    return " ".join(_f(x) for x in xs)


def _geometry(kind, size):
    if kind == "box":
        return f'<box size="{_v(size)}"/>'
    if kind == "cylinder":
        return f'<cylinder radius="{_f(size[0])}" length="{_f(size[1])}"/>'
    if kind == "sphere":
        return f'<sphere radius="{_f(size[0])}"/>'
    raise ValueError(kind)


def tree_order():
    """Links in depth-first order from the pelvis, so the file reads top-down."""
    children = {}
    for j in JOINTS:
        children.setdefault(j[1], []).append(j)
    order, joints = [], []

    def visit(link):
        order.append(link)
        for j in children.get(link, []):
            joints.append(j)
            visit(j[2])

    visit("pelvis")
    return order, joints


def write_urdf():
    vis = visuals()
    links, joints = tree_order()
    assert sorted(links) == sorted(LINKS), "every link must be reached from the pelvis"
    lines = [
        '<?xml version="1.0"?>',
        "<!-- Generated by tools/write_atlas_urdf.py: edit the figures there, not this file. -->",
        "<!-- Atlas v3 (the robot of Kuindersma, Permenter, Tedrake, ICRA 2014): inertial and joint figures of",
        "     Drake's atlas_minimal_contact.urdf (BSD 3-Clause); primitive visuals and foot boxes are locoqp's. -->",
        '<robot name="atlas">',
    ]
    for name, rgba in MATERIALS.items():
        lines.append(f'  <material name="{name}"><color rgba="{rgba}"/></material>')
    for link in links:
        mass, com, inertia = LINKS[link]
        inertia, changed = physical_inertia(inertia)
        ixx, ixy, ixz, iyy, iyz, izz = (round(x, 12) for x in inertia)
        lines.append(f'  <link name="{link}">')
        if changed:
            lines.append("    <!-- inertia: principal moments raised to satisfy I1 + I2 >= I3 (see tools/write_atlas_urdf.py) -->")
        lines.append("    <inertial>")
        lines.append(f'      <origin xyz="{_v(com)}" rpy="0 0 0"/>')
        lines.append(f'      <mass value="{_f(mass)}"/>')
        lines.append(
            f'      <inertia ixx="{_f(ixx)}" ixy="{_f(ixy)}" ixz="{_f(ixz)}" iyy="{_f(iyy)}" iyz="{_f(iyz)}" izz="{_f(izz)}"/>'
        )
        lines.append("    </inertial>")
        for kind, size, xyz, rpy, mat in vis.get(link, []):
            lines.append("    <visual>")
            lines.append(f'      <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>')
            lines.append(f"      <geometry>{_geometry(kind, size)}</geometry>")
            lines.append(f'      <material name="{mat}"/>')
            lines.append("    </visual>")
        if not link.endswith("_foot"):
            # the same primitives as collision shapes (the simulator lets them touch the terrain in a fall)
            for kind, size, xyz, rpy, mat in vis.get(link, []):
                lines.append("    <collision>")
                lines.append(f'      <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>')
                lines.append(f"      <geometry>{_geometry(kind, size)}</geometry>")
                lines.append("    </collision>")
        if link.endswith("_foot"):
            # collision box whose four bottom corners are the contact points
            sx = FOOT_CONTACT_X[1] - FOOT_CONTACT_X[0]
            cx = 0.5 * (FOOT_CONTACT_X[0] + FOOT_CONTACT_X[1])
            lines.append("    <collision>")
            lines.append(f'      <origin xyz="{_v((cx, 0.0, FOOT_SOLE_Z + 0.025))}" rpy="0 0 0"/>')
            lines.append(f'      <geometry>{_geometry("box", (sx, 2 * FOOT_CONTACT_Y, 0.05))}</geometry>')
            lines.append("    </collision>")
        lines.append("  </link>")
    for name, parent, child, xyz, axis, lo, hi, effort, emin, emax, vel, damping in joints:
        lines.append(f'  <joint name="{name}" type="revolute">')
        lines.append(f'    <parent link="{parent}"/>')
        lines.append(f'    <child link="{child}"/>')
        lines.append(f'    <origin xyz="{_v(xyz)}" rpy="0 0 0"/>')
        lines.append(f'    <axis xyz="{_v(axis)}"/>')
        lines.append(f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}" velocity="{_f(vel)}"/>')
        lines.append(f'    <dynamics damping="{_f(damping)}" friction="0.0"/>')
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def asymmetric_torque_limits():
    """joint -> (effort_min, effort_max) for the joints whose reference limits are asymmetric."""
    return {j[0]: (j[8], j[9]) for j in JOINTS if j[8] is not None and (j[8], j[9]) != (-j[7], j[7])}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if the committed file differs")
    parser.add_argument(
        "--out",
        type=pathlib.Path,
        default=pathlib.Path(__file__).resolve().parents[1] / "python/locoqp/robots/data/atlas/atlas.urdf",
    )
    args = parser.parse_args(argv)
    text = write_urdf()
    if args.check:
        if args.out.read_text() != text:
            print(f"{args.out} differs from the figures in {__file__}", file=sys.stderr)
            return 1
        return 0
    args.out.write_text(text)
    print(f"wrote {args.out} ({len(LINKS)} links, {len(JOINTS)} joints, {sum(v[0] for v in LINKS.values()):.3f} kg)")
    print("asymmetric torque limits (for atlas.toml):")
    for k, (lo, hi) in asymmetric_torque_limits().items():
        print(f"  {k} = [{lo}, {hi}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
