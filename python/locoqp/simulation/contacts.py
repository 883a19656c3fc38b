"""Bulk read of a plant's robot contacts, once per control tick: `ContactReading` and `ContactReader`.

`Plant.read_contacts(out)` fills a preallocated `ContactReading` from MuJoCo's contact and constraint
arrays in one pass, without per-contact Python and without ``mj_contactForce`` for the feet: a loop
over the contacts compiled by numba (a dependency; a few us per tick), else, where numba is not
available, the same sums in NumPy (a few tens of us):

* Contact forces in the contact frame from ``efc_force``. Pyramidal cone (condim 3, MuJoCo's
  ``mju_decodePyramid``): with the four edge forces e_0..e_3 of a contact and its friction mu_1, mu_2,
  f_n = e_0 + e_1 + e_2 + e_3, f_t1 = mu_1 (e_0 - e_1), f_t2 = mu_2 (e_2 - e_3). Elliptic cone: the
  three entries are (f_n, f_t1, f_t2).
* In W: f_W = f_n n_W + f_t1 t1_W + f_t2 t2_W with the rows (n, t1, t2) of ``contact.frame``, as the force
  of geom1 on geom2, negated when the robot's geom is geom1 (so every force is the one ON the robot).
* Per foot (sum over its contacts): the net force f_W (3,) N, the normal force f_n N, the centre of
  pressure sum(f_n p_W) / sum(f_n) m, the number of contacts.
* Per contact point of a foot (the sphere geom ``{side}_foot_contact_{i}`` of the robot config's point i, the
  order of the controller's contact points): its normal force f_n N, summed over its MuJoCo contacts. A foot
  rolling about an edge shows as points whose force drops to zero while the others carry the foot.
* Other robot bodies touching anything (the fall check): the sum of the magnitudes of their contact
  forces, by ``mj_contactForce`` for those contacts only (none while the robot stands or walks).

The plant's geoms are sorted once into a (ngeom, ngeom) table: for a geom pair, 0 / 1 (the left /
right foot on the terrain), 2 (not a robot contact: a hose on the terrain, or two robot geoms), 3 (another
robot body).

A plant of another simulator provides the same ``read_contacts(out) -> ContactReading``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import re

import mujoco
import numpy as np


PAIR_LEFT, PAIR_RIGHT, PAIR_NONE, PAIR_BODY = 0, 1, 2, 3  # PAIR_NONE: not a robot contact
MAX_FOOT_POINTS = 16  # contact points per foot that ContactReading.fn_points_N holds (the C++ point masks: 32)
_POINT_GEOM = re.compile(r"^(left|right)_foot_contact_(\d+)$")  # the foot sphere geoms of simulation.scene


def foot_point_of_geom(model) -> np.ndarray:
    """(ngeom,) int: index i of the foot contact point a geom ``{side}_foot_contact_{i}`` stands for, -1 for other
    geoms. Raises ValueError for a point index beyond MAX_FOOT_POINTS."""
    out = np.full(model.ngeom, -1, dtype=np.int64)
    for g in range(model.ngeom):
        m = _POINT_GEOM.match(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "")
        if m is not None:
            i = int(m.group(2))
            if i >= MAX_FOOT_POINTS:
                raise ValueError(f"foot contact geom {m.group(0)!r}: at most {MAX_FOOT_POINTS} points per foot")
            out[g] = i
    return out


@dataclass(frozen=True)
class FootContact:
    """Measured contact of one foot (world frame W).

    force_W (3,) N: total contact force on the foot; normal_force_N: its component along the contact normals
    (sum over contacts); cop_W (3,) m: centre of pressure of the normal forces (None when not in contact);
    n_contacts: number of active MuJoCo contacts.
    """

    force_W: np.ndarray
    normal_force_N: float
    cop_W: np.ndarray | None
    n_contacts: int

    @property
    def in_contact(self) -> bool:
        return self.n_contacts > 0 and self.normal_force_N > 0.0


class ContactReading:
    """One tick's robot contacts, world frame W (the buffers are reused: copy what you keep).

    f_W_feet (2, 3) N: net contact force on [left, right] foot; fn_feet_N (2,) N: its normal component
    (sum over contacts of the force along each contact normal); p_W_cop_feet (2, 3) m: centre of pressure of
    each foot's normal forces (NaN when the foot carries nothing); p_W_cop (3,) m: centre of pressure of both
    feet's normal forces (the ZMP on flat ground; NaN when neither foot carries load); n_contacts (2,): active contacts per
    foot; fn_points_N (2, MAX_FOOT_POINTS) N: normal force of each contact point of each foot (0 for a point that
    does not touch, and beyond the foot's points); non_foot_force_N: sum of |f| over contacts of other robot bodies.
    """

    __slots__ = ("f_W_feet", "fn_feet_N", "p_W_cop_feet", "p_W_cop", "n_contacts", "fn_points_N", "non_foot_force_N")

    def __init__(self):
        self.f_W_feet = np.zeros((2, 3))
        self.fn_feet_N = np.zeros(2)
        self.p_W_cop_feet = np.full((2, 3), np.nan)
        self.p_W_cop = np.full(3, np.nan)
        self.n_contacts = np.zeros(2, dtype=int)
        self.fn_points_N = np.zeros((2, MAX_FOOT_POINTS))
        self.non_foot_force_N = 0.0

    def clear(self) -> None:
        self.f_W_feet.fill(0.0)
        self.fn_feet_N.fill(0.0)
        self.p_W_cop_feet.fill(np.nan)
        self.p_W_cop.fill(np.nan)
        self.n_contacts.fill(0)
        self.fn_points_N.fill(0.0)
        self.non_foot_force_N = 0.0

    def in_contact(self, threshold_N: float = 0.0) -> tuple:
        """(left, right): the foot has a contact and its normal force is above threshold_N."""
        fl, fr = self.fn_feet_N.tolist()
        nl, nr = self.n_contacts.tolist()
        return (nl > 0 and fl > threshold_N), (nr > 0 and fr > threshold_N)

    def point_masks(self, threshold_N: float = 0.0) -> tuple:
        """(left, right) bit masks of the contact points whose normal force is above threshold_N (bit i: point i)."""
        bits = (self.fn_points_N > threshold_N) @ _POINT_BITS
        return int(bits[0]), int(bits[1])


_POINT_BITS = (1 << np.arange(MAX_FOOT_POINTS)).astype(np.int64)

class ContactReader:
    """The per-plant tables of `ContactReading` (see the module doc); ``read(data, out)`` per tick.

    geom_side (ngeom,): 0 / 1 for the left / right foot geoms, -1 else; robot_geom (ngeom,) bool; geom_point
    (ngeom,): the contact point index of a foot geom, -1 else (default: from the geom names, `foot_point_of_geom`).
    """

    def __init__(self, model, geom_side: np.ndarray, robot_geom: np.ndarray, geom_point: np.ndarray | None = None):
        self.model = model
        self._point = np.ascontiguousarray(foot_point_of_geom(model) if geom_point is None else geom_point,
                                           dtype=np.int64)
        side = np.asarray(geom_side, dtype=int)
        robot = np.asarray(robot_geom, dtype=bool)
        code = np.where(side >= 0, side, PAIR_BODY)  # what the robot geom of a pair is
        one_robot = robot[:, None] != robot[None, :]
        robot_is_2 = np.broadcast_to(robot[None, :], one_robot.shape)
        pair = np.where(one_robot, np.where(robot_is_2, code[None, :], code[:, None]), PAIR_NONE)
        self._pair = np.ascontiguousarray(pair, dtype=np.uint8)
        self._sign = np.ascontiguousarray(np.where(robot_is_2, 1.0, -1.0))
        self._body_idx = np.zeros(64, dtype=np.int64)
        self._moment = np.zeros((2, 3))
        self._kernel = compiled_contact_loop()
        self.compiled = self._kernel is not None  # use the compiled loop (False: the NumPy sums)
        # per geom pair: weights of its force in the per-foot sums [left, right] and a body-contact flag,
        # unsigned (normal force, centre of pressure, counts) and signed (+1: the robot geom is geom2)
        self._w = np.zeros(pair.shape + (3,))
        for k, col in ((PAIR_LEFT, 0), (PAIR_RIGHT, 1), (PAIR_BODY, 2)):
            self._w[..., col] = pair == k
        self._w_signed = self._w[..., :2] * np.where(robot_is_2, 1.0, -1.0)[..., None]
        self.pyramidal = int(model.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
        # contact-frame force without the friction factors: pyramid edges -> (f_n, f_t1 / mu_1, f_t2 / mu_2)
        self._decode = (np.array([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 0.0, 1.0], [1.0, 0.0, -1.0]])
                        if self.pyramidal else np.eye(3))
        self._edges = np.arange(self._decode.shape[0])
        self._cf = np.zeros(6)

    def read(self, data, out: ContactReading) -> ContactReading:
        n = data.ncon
        if n == 0:
            out.clear()
            return out
        if not self.compiled:
            return self._read_numpy(data, out)
        if n > self._body_idx.size:
            self._body_idx = np.zeros(2 * n, dtype=np.int64)
        con = data.contact
        n_body = self._kernel(n, con.geom, con.efc_address, con.dim, data.efc_force, con.frame, con.pos,
                                  con.friction, self._pair, self._sign, self._point, self.pyramidal, out.f_W_feet,
                                  out.fn_feet_N, out.p_W_cop_feet, out.p_W_cop, out.n_contacts, out.fn_points_N,
                                  self._moment, self._body_idx)
        out.non_foot_force_N = self._body_force_N(data, self._body_idx[:n_body]) if n_body else 0.0
        return out

    def _read_numpy(self, data, out: ContactReading) -> ContactReading:
        con = data.contact
        g = con.geom
        g1, g2 = g[:, 0], g[:, 1]
        w = self._w[g1, g2]  # (n, 3): left, right, other robot body
        ws = self._w_signed[g1, g2]  # (n, 2)
        adr = con.efc_address
        if adr.min() < 0:  # contacts without constraint rows (beyond the margin) carry nothing
            w = w * (adr >= 0)[:, None]
            ws = ws * (adr >= 0)[:, None]
        counts = w.sum(axis=0)
        out.non_foot_force_N = self._body_force_N(data, np.flatnonzero(w[:, 2])) if counts[2] > 0 else 0.0
        out.n_contacts[:] = counts[:2]
        # constraint rows of every contact (clipped: rows of contacts that are not foot contacts are weighted 0)
        f_c = data.efc_force.take(adr[:, None] + self._edges, mode="clip") @ self._decode  # (n, 3)
        if self.pyramidal:
            f_c[:, 1:] *= con.friction[:, :2]
        f_W = np.einsum("mi,mij->mj", f_c, con.frame.reshape(-1, 3, 3))
        wf = w[:, :2].T  # (2, n)
        fn = wf @ f_c[:, 0]
        out.fn_points_N.fill(0.0)
        robot_g = np.where(self._sign[g1, g2] > 0, g2, g1)
        pt = self._point[robot_g]
        on_foot = (wf.sum(axis=0) > 0) & (pt >= 0)
        np.add.at(out.fn_points_N, (np.argmax(wf[:, on_foot], axis=0), pt[on_foot]), f_c[on_foot, 0])
        out.fn_feet_N[:] = fn
        out.f_W_feet[:] = ws.T @ f_W
        moment = wf @ (f_c[:, :1] * con.pos)  # (2, 3): sum of f_n p_W per foot
        fl, fr = fn.tolist()
        if fl > 1e-9 and fr > 1e-9:
            np.divide(moment, fn[:, None], out=out.p_W_cop_feet)
        else:
            for k, f in enumerate((fl, fr)):
                out.p_W_cop_feet[k] = moment[k] / f if f > 1e-9 else np.nan
        total = fl + fr
        if total > 1e-9:
            np.divide(moment[0] + moment[1], total, out=out.p_W_cop)
        else:
            out.p_W_cop.fill(np.nan)
        return out

    def _body_force_N(self, data, indices) -> float:
        """Sum of |f| over the contacts ``indices`` (mj_contactForce, contact by contact)."""
        s = 0.0
        for i in indices.tolist():
            mujoco.mj_contactForce(self.model, data, i, self._cf)
            s += math.sqrt(self._cf[0] ** 2 + self._cf[1] ** 2 + self._cf[2] ** 2)
        return s


def _reduce_contacts_py(n, geom, efc_address, dim, efc_force, frame, pos, friction, pair, sign, point, pyramidal,
                        f_W_feet, fn_feet_N, p_W_cop_feet, p_W_cop, n_contacts, fn_points_N, moment, body_idx):
    """The per-foot sums of the module doc over contacts 0..n-1, into the output arrays; the indices of
    other robot bodies' contacts into ``body_idx``; returns their number. (Compiled by numba.)"""
    for k in range(2):
        fn_feet_N[k] = 0.0
        n_contacts[k] = 0
        for j in range(3):
            f_W_feet[k, j] = 0.0
            moment[k, j] = 0.0
        for j in range(fn_points_N.shape[1]):
            fn_points_N[k, j] = 0.0
    n_body = 0
    for i in range(n):
        code = pair[geom[i, 0], geom[i, 1]]
        a = efc_address[i]
        if code == PAIR_NONE or a < 0:
            continue
        if code == PAIR_BODY:
            body_idx[n_body] = i
            n_body += 1
            continue
        if dim[i] == 1:  # frictionless
            f_n, f_t1, f_t2 = efc_force[a], 0.0, 0.0
        elif pyramidal:
            e0, e1, e2, e3 = efc_force[a], efc_force[a + 1], efc_force[a + 2], efc_force[a + 3]
            f_n = e0 + e1 + e2 + e3
            f_t1 = friction[i, 0] * (e0 - e1)
            f_t2 = friction[i, 1] * (e2 - e3)
            if dim[i] > 3:  # torsional / rolling edges carry normal force too
                for r in range(4, 2 * (dim[i] - 1)):
                    f_n += efc_force[a + r]
        else:
            f_n, f_t1, f_t2 = efc_force[a], efc_force[a + 1], efc_force[a + 2]
        s = sign[geom[i, 0], geom[i, 1]]
        for j in range(3):
            f_W_feet[code, j] += s * (f_n * frame[i, j] + f_t1 * frame[i, 3 + j] + f_t2 * frame[i, 6 + j])
            moment[code, j] += f_n * pos[i, j]
        fn_feet_N[code] += f_n
        n_contacts[code] += 1
        pt = point[geom[i, 1]] if s > 0 else point[geom[i, 0]]
        if pt >= 0:
            fn_points_N[code, pt] += f_n
    total = fn_feet_N[0] + fn_feet_N[1]
    for j in range(3):
        for k in range(2):
            p_W_cop_feet[k, j] = moment[k, j] / fn_feet_N[k] if fn_feet_N[k] > 1e-9 else np.nan
        p_W_cop[j] = (moment[0, j] + moment[1, j]) / total if total > 1e-9 else np.nan
    return n_body


_COMPILED = []


def compiled_contact_loop():
    """`_reduce_contacts_py` compiled by numba (cached on disk), or None without numba. Imported on first use:
    numba takes about a second to import, which a command that simulates nothing should not pay."""
    if not _COMPILED:
        try:
            import numba
        except ImportError:  # pragma: no cover - depends on the installation
            _COMPILED.append(None)
        else:
            _COMPILED.append(numba.njit(cache=True, nogil=True)(_reduce_contacts_py))
    return _COMPILED[0]
