"""State conversion between Pinocchio's and MuJoCo's conventions, with the joint maps built by name.

Pinocchio (free flyer):  q = [p_WB, quat_WB (x, y, z, w), joints],  v = [v_B in B, w_B in B, joint rates].
MuJoCo (free joint):   qpos = [p_WB, quat_WB (w, x, y, z), joints], qvel = [v_B in W, w_B in B, joint rates].

Both place the base frame B at the root link frame, so with R_WB the base orientation:
    qvel[0:3] = R_WB v[0:3],   qvel[3:6] = v[3:6],
i.e. qvel = T v with T = blockdiag(R_WB, I_3, P) (P the joint permutation), and the joint-space mass matrices
relate by M_pin = T^T M_mj T (same kinetic energy). Joint order differs between the two models (MuJoCo
orders bodies depth-first as the URDF lists them, Pinocchio its own way): everything maps by joint name.

The MuJoCo model may hold more than the robot (e.g. a dragged `Hose`: its own kinematic tree, unknown to
Pinocchio). Only the robot's entries are mapped: MuJoCo-side arrays have the MuJoCo model's sizes
(``mj_nq``, ``mj_nv``), their other entries are left as they are (or qpos0 / zero when allocated here), and
T is (mj_nv, nv), zero on the other degrees of freedom. Every joint of the robot's subtree in MuJoCo must
be a joint of the Pinocchio model.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin


def quat_xyzw_to_rotation(qxyzw: np.ndarray) -> np.ndarray:
    """R_WB (3, 3) of a quaternion (x, y, z, w), normalized first (Pinocchio's / Eigen's quaternion)."""
    return pin.Quaternion(np.asarray(qxyzw, dtype=float)).normalized().toRotationMatrix()


class StateMap:
    """Index maps between a Pinocchio free-flyer model and a MuJoCo model with a free joint on the root.

    pin_q[i] <-> mj_qpos[j] for the 1-DOF joints: ``pin_q_idx[k]`` <-> ``mj_qpos_idx[k]``; likewise
    ``pin_v_idx[k]`` <-> ``mj_dof_idx[k]``. Built from joint names; raises ValueError naming any joint
    missing from either model.
    """

    def __init__(self, pin_model, mj_model, free_joint_name: str):
        jid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, free_joint_name)
        if jid < 0 or mj_model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"MuJoCo model has no free joint named {free_joint_name!r}")
        self.mj_free_qadr = int(mj_model.jnt_qposadr[jid])
        self.mj_free_dadr = int(mj_model.jnt_dofadr[jid])
        names = [pin_model.names[j] for j in range(2, pin_model.njoints)]
        pin_q, pin_v, mj_q, mj_v = [], [], [], []
        for j, n in zip(range(2, pin_model.njoints), names):
            mid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, n)
            if mid < 0:
                raise ValueError(f"joint {n!r} of the Pinocchio model is missing from the MuJoCo model")
            pin_q.append(pin_model.joints[j].idx_q)
            pin_v.append(pin_model.joints[j].idx_v)
            mj_q.append(int(mj_model.jnt_qposadr[mid]))
            mj_v.append(int(mj_model.jnt_dofadr[mid]))
        # the robot's subtree in MuJoCo (the free joint's body and its descendants) has exactly these joints
        root_body = int(mj_model.jnt_bodyid[jid])
        in_robot = np.zeros(mj_model.nbody, dtype=bool)
        in_robot[root_body] = True
        for b in range(root_body + 1, mj_model.nbody):  # parents come before their children
            in_robot[b] = in_robot[mj_model.body_parentid[b]]
        robot_joints = [j for j in range(mj_model.njnt) if in_robot[mj_model.jnt_bodyid[j]]]
        n_q = sum(7 if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE else
                  4 if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL else 1 for j in robot_joints)
        if len(robot_joints) != len(names) + 1 or n_q != pin_model.nq:
            extra = sorted(set(mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}" for j in robot_joints)
                           - set(names) - {free_joint_name})
            raise ValueError(
                f"the robot's MuJoCo subtree has joints the Pinocchio model lacks ({extra}): Pinocchio nq={pin_model.nq}, "
                f"nv={pin_model.nv}; MuJoCo robot subtree nq={n_q}"
            )
        self.joint_names = names
        self.pin_q_idx = np.array(pin_q, dtype=int)
        self.pin_v_idx = np.array(pin_v, dtype=int)
        self.mj_qpos_idx = np.array(mj_q, dtype=int)
        self.mj_dof_idx = np.array(mj_v, dtype=int)
        self.nq, self.nv = pin_model.nq, pin_model.nv
        self.mj_nq, self.mj_nv = int(mj_model.nq), int(mj_model.nv)
        self._mj_qpos0 = np.array(mj_model.qpos0, dtype=float)
        # full velocity permutation: v_mj[perm_v_mj] = v_pin[perm_v_pin] (base part handled by R)
        self._base_d = np.arange(self.mj_free_dadr, self.mj_free_dadr + 6)
        # gathers for the per-tick MuJoCo -> Pinocchio conversion: q_pin = qpos[_q_gather] (quaternion
        # reordered), v_pin = qvel[_v_gather] except v_pin[0:3] = R_WB' qvel[a:a+3] (written after the gather)
        qa, a = self.mj_free_qadr, self.mj_free_dadr
        self._q_gather = np.empty(self.nq, dtype=np.intp)
        self._q_gather[:7] = [qa, qa + 1, qa + 2, qa + 4, qa + 5, qa + 6, qa + 3]
        self._q_gather[self.pin_q_idx] = self.mj_qpos_idx
        self._v_gather = np.empty(self.nv, dtype=np.intp)
        self._v_gather[:6] = np.arange(a, a + 6)
        self._v_gather[self.pin_v_idx] = self.mj_dof_idx

    # -- configuration
    def q_pin_to_mj(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """MuJoCo qpos (mj_nq,) with the robot's entries from q; the others from ``out`` (default qpos0)."""
        out = self._mj_qpos0.copy() if out is None else out
        a = self.mj_free_qadr
        out[a : a + 3] = q[0:3]
        out[a + 3] = q[6]
        out[a + 4 : a + 7] = q[3:6]
        out[self.mj_qpos_idx] = q[self.pin_q_idx]
        return out

    def q_mj_to_pin(self, qpos: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio q (nq,) from MuJoCo qpos (one gather)."""
        if out is None:
            return qpos.take(self._q_gather)
        np.take(qpos, self._q_gather, out=out)
        return out

    # -- velocity (needs the orientation)
    def v_pin_to_mj(self, q_pin: np.ndarray, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """MuJoCo qvel (mj_nv,) with the robot's entries from v; the others from ``out`` (default zero)."""
        out = np.zeros(self.mj_nv) if out is None else out
        R_WB = quat_xyzw_to_rotation(q_pin[3:7])
        a = self.mj_free_dadr
        out[a : a + 3] = R_WB @ v[0:3]
        out[a + 3 : a + 6] = v[3:6]
        out[self.mj_dof_idx] = v[self.pin_v_idx]
        return out

    def v_mj_to_pin(self, qpos: np.ndarray, qvel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio v (nv,) from MuJoCo qpos, qvel: v[0:3] = R_WB' qvel[a:a+3] (R_WB of the normalized
        quaternion, the rotation of `quat_xyzw_to_rotation`), the rest one gather.

        The one quaternion product written out by hand, in Python floats, because it runs on every tick of the
        Python loop: ``python bench/bench_state_map.py`` measures it against the same product through
        Pinocchio's quaternion (2.1x its time side by side; the difference is about 7 % of the median Python-loop
        standing tick of the same run, 2026-12-17, loaded machine), and the C++ loop (``locoqp._mujoco_loop``, ``readState``) repeats this arithmetic in this order so that
        both loops log the same rows bit for bit (Eigen's rotation differs in the last bit for about half of
        all quaternions)."""
        if out is None:
            out = qvel.take(self._v_gather)
        else:
            np.take(qvel, self._v_gather, out=out)
        a, qa = self.mj_free_dadr, self.mj_free_qadr
        w, x, y, z = qpos[qa + 3 : qa + 7].tolist()
        u0, u1, u2 = qvel[a : a + 3].tolist()
        s = 1.0 / (w * w + x * x + y * y + z * z)  # 2 / |q|^2 below: the rotation of the normalized quaternion
        xx, yy, zz, xy, xz, yz, wx, wy, wz = x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z
        t = 2.0 * s
        # R_WB' u, R_WB[i][j] as in quat_xyzw_to_rotation
        out[0] = (1.0 - t * (yy + zz)) * u0 + t * (xy + wz) * u1 + t * (xz - wy) * u2
        out[1] = t * (xy - wz) * u0 + (1.0 - t * (xx + zz)) * u1 + t * (yz + wx) * u2
        out[2] = t * (xz + wy) * u0 + t * (yz - wx) * u1 + (1.0 - t * (xx + yy)) * u2
        return out

    def velocity_map(self, q_pin: np.ndarray) -> np.ndarray:
        """T (mj_nv, nv) with qvel = T v_pin at configuration q_pin (zero rows: degrees of freedom not the robot's)."""
        T = np.zeros((self.mj_nv, self.nv))
        a = self.mj_free_dadr
        T[a : a + 3, 0:3] = quat_xyzw_to_rotation(q_pin[3:7])
        T[a + 3 : a + 6, 3:6] = np.eye(3)
        T[self.mj_dof_idx, self.pin_v_idx] = 1.0
        return T

    def mass_matrix_mj_to_pin(self, q_pin: np.ndarray, M_mj: np.ndarray) -> np.ndarray:
        """M_pin = T^T M_mj T (see the module docstring); M_mj (mj_nv, mj_nv), the result (nv, nv).

        Exact for the robot when the MuJoCo model's other trees (a hose) are separate kinematic trees:
        MuJoCo's mass matrix has no coupling between trees."""
        T = self.velocity_map(q_pin)
        return T.T @ M_mj @ T
