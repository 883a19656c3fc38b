"""A URDF's fixed joints merged away: each child link of a fixed joint lumped into its parent link, for Drake.

Drake's `MultibodyPlant` keeps a URDF's fixed joint as a weld mobilizer and its child as a body of its own,
which every pass over the tree of every discrete step visits (Talos: 27 welds, sensor frames, soles, wrist
force sensors and the grippers' mimic-stripped fingers, beside 33 moving bodies; Atlas none). A weld makes
the two links one rigid body, so lumping them changes no dynamics (Pinocchio's URDF parser does the same).
For a fixed joint J from parent link P to child link C, with X_PC = (R, p) the joint's origin:

- C's inertial is added to P's, both expressed in P: mass m = m_P + m_C, centre of mass
  c = (m_P c_P + m_C (R c_C + p)) / m, rotational inertia about c in P's axes
  I = sum_i R_i I_i R_i^T + m_i (|d_i|^2 E - d_i d_i^T), d_i = c_i - c (R_i the inertial frame of link i in P);
- every joint whose parent is C gets P as parent and origin X_PC X_CJ; C's visuals (kept for video) move to P
  with origin X_PC X_CV;
- J and C are removed.

A fixed joint to a link named "world" is kept (Drake's world body: the weld that `DrakeStateMap` then rejects
with its own message, the root not being free). Collisions are not handled (`urdf_for_drake` removes them first). Links then no longer exist in the Drake
model by name: the project finds its frames through the Pinocchio model (`drake_scene.drake_body_of`: the child
body of the frame's moving parent joint), which the merge leaves in place. What is defined per Drake body
follows the composite body: a `Drag` acts at the COM of a listed link's body, for a Talos foot now with its
sole link's 0.01 kg (the README's mud walk: ZMP RMS +1.5 %).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin


def _origin(el) -> tuple:
    """(R (3, 3), p (3,)) of an element's <origin xyz rpy> (identity when absent)."""
    o = None if el is None else el.find("origin")
    if o is None:
        return np.eye(3), np.zeros(3)
    xyz = np.array([float(x) for x in o.get("xyz", "0 0 0").split()])
    rpy = np.array([float(x) for x in o.get("rpy", "0 0 0").split()])
    return pin.rpy.rpyToMatrix(rpy), xyz


def _set_origin(el, R: np.ndarray, p: np.ndarray) -> None:
    o = el.find("origin")
    if o is None:
        o = ET.Element("origin")
        el.insert(0, o)
    o.set("xyz", " ".join(repr(float(x)) for x in p))
    o.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(R)))


def _inertial(link) -> tuple:
    """(m kg, c (3,) m, I (3, 3) kg m^2 about c in the link's axes) of a link's <inertial> (zeros when absent)."""
    el = link.find("inertial")
    if el is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    R, c = _origin(el)
    mass = el.find("mass")
    m = 0.0 if mass is None else float(mass.get("value", "0"))
    i = el.find("inertia")
    g = (lambda k: 0.0 if i is None else float(i.get(k, "0")))  # noqa: E731
    I = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")], [g("ixz"), g("iyz"), g("izz")]])
    return m, c, R @ I @ R.T


def _write_inertial(link, m: float, c: np.ndarray, I: np.ndarray) -> None:
    old = link.find("inertial")
    if old is not None:
        link.remove(old)
    if m <= 0.0:
        return
    el = ET.SubElement(link, "inertial")
    ET.SubElement(el, "origin", xyz=" ".join(repr(float(x)) for x in c), rpy="0 0 0")
    ET.SubElement(el, "mass", value=repr(float(m)))
    ET.SubElement(el, "inertia", ixx=repr(float(I[0, 0])), ixy=repr(float(I[0, 1])), ixz=repr(float(I[0, 2])),
                  iyy=repr(float(I[1, 1])), iyz=repr(float(I[1, 2])), izz=repr(float(I[2, 2])))


def merge_fixed_joints(xml: str) -> str:
    """The URDF ``xml`` with every fixed joint's child link lumped into its parent (see the module docstring)."""
    root = ET.fromstring(xml)
    links = {l.get("name"): l for l in root.findall("link")}
    while True:
        fixed = next((j for j in root.findall("joint") if j.get("type") == "fixed"
                      and j.find("parent").get("link") in links and j.find("child").get("link") in links
                      and j.find("parent").get("link") != "world"), None)
        if fixed is None:
            break
        P, C = links[fixed.find("parent").get("link")], links[fixed.find("child").get("link")]
        R, p = _origin(fixed)
        mP, cP, IP = _inertial(P)
        mC, cC, IC = _inertial(C)
        cC, IC = R @ cC + p, R @ IC @ R.T
        m = mP + mC
        if m > 0.0:
            c = (mP * cP + mC * cC) / m
            I = np.zeros((3, 3))
            for mi, ci, Ii in ((mP, cP, IP), (mC, cC, IC)):
                d = ci - c
                I += Ii + mi * (float(d @ d) * np.eye(3) - np.outer(d, d))
            _write_inertial(P, m, c, I)
        for j in root.findall("joint"):
            if j is not fixed and j.find("parent").get("link") == C.get("name"):
                j.find("parent").set("link", P.get("name"))
                Rj, pj = _origin(j)
                _set_origin(j, R @ Rj, R @ pj + p)
        for v in C.findall("visual"):
            Rv, pv = _origin(v)
            _set_origin(v, R @ Rv, R @ pv + p)
            C.remove(v)
            P.append(v)
        root.remove(fixed)
        root.remove(C)
        del links[C.get("name")]
    return ET.tostring(root, encoding="unicode")
