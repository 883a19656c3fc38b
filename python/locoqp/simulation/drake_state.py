"""State conversion between Pinocchio's and Drake's conventions, with the joint maps built by name.

Pinocchio (free flyer): q = [p_WB, quat_WB (x, y, z, w), joints],  v = [v_WB in B, w_WB in B, joint rates].
Drake (quaternion floating body): q = [quat_WB (w, x, y, z), p_WB, joints],
                                  v = [w_WB in W, v_WB in W, joint rates]
(both at the root link's frame B, the velocity that of its origin). With R_WB the base orientation:
    v_d[w] = R_WB v[3:6],   v_d[v] = R_WB v[0:3],
i.e. v_d = T v with T(q) = [[0, R_WB, 0], [R_WB, 0, 0], [0, 0, P]] (P the joint permutation), and
M_pin = T^T M_drake T (same kinetic energy). The Drake plant may hold more than the robot (a hose: free
bodies of its own): only the robot's entries are mapped; T is (drake nv, nv), zero on the other rows.
"""

from __future__ import annotations

import numpy as np

from .state import quat_xyzw_to_rotation


class DrakeStateMap:
    """Index maps between the robot's Pinocchio model and a Drake `MultibodyPlant` holding it (by joint name).

    Raises ValueError naming a joint of the Pinocchio model missing from the Drake model instance.
    """

    def __init__(self, pin_model, plant, instance, root_link: str):
        body = plant.GetBodyByName(root_link, instance)
        if not body.is_floating_base_body():
            raise ValueError(f"the Drake model's root link {root_link!r} is not a free body")
        self.fq = int(body.floating_positions_start())
        self.fv = int(body.floating_velocities_start_in_v())
        pin_q, pin_v, d_q, d_v = [], [], [], []
        for j in range(2, pin_model.njoints):
            name = pin_model.names[j]
            if not plant.HasJointNamed(name, instance):
                raise ValueError(f"joint {name!r} of the Pinocchio model is missing from the Drake model")
            dj = plant.GetJointByName(name, instance)
            pin_q.append(pin_model.joints[j].idx_q)
            pin_v.append(pin_model.joints[j].idx_v)
            d_q.append(dj.position_start())
            d_v.append(dj.velocity_start())
        self.nq, self.nv = pin_model.nq, pin_model.nv
        self.d_nq, self.d_nv = plant.num_positions(), plant.num_velocities()
        self.pin_q_idx, self.pin_v_idx = np.array(pin_q, dtype=int), np.array(pin_v, dtype=int)
        self.d_q_idx, self.d_v_idx = np.array(d_q, dtype=int), np.array(d_v, dtype=int)
        fq, fv = self.fq, self.fv
        # q_pin = q_d[_q_gather]; v_pin = v_d[_v_gather], then the base 6 rotated into B
        self._q_gather = np.empty(self.nq, dtype=np.intp)
        self._q_gather[:7] = [fq + 4, fq + 5, fq + 6, fq + 1, fq + 2, fq + 3, fq]
        self._q_gather[self.pin_q_idx] = self.d_q_idx
        self._v_gather = np.empty(self.nv, dtype=np.intp)
        self._v_gather[:6] = [fv + 3, fv + 4, fv + 5, fv, fv + 1, fv + 2]
        self._v_gather[self.pin_v_idx] = self.d_v_idx
        self._x_v_gather = self._v_gather + self.d_nq  # into [q_d, v_d]

    def q_pin_to_drake(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Drake q (d_nq,) with the robot's entries from Pinocchio's q (the others as in ``out``)."""
        out[self._q_gather] = q
        return out

    def q_drake_to_pin(self, q_d: np.ndarray) -> np.ndarray:
        return q_d.take(self._q_gather)

    def x_drake_to_pin(self, x_d: np.ndarray, q: np.ndarray | None = None, v: np.ndarray | None = None) -> tuple:
        """(q, v) in Pinocchio's conventions from Drake's [q_d, v_d] (one gather each, one 2x3 by 3x3 product:
        the base's linear and angular velocity rows times R_WB, i.e. R_WB^T applied to each); into ``q`` (nq,)
        and ``v`` (nv,) if given, else new arrays."""
        q = x_d.take(self._q_gather) if q is None else x_d.take(self._q_gather, out=q)
        v = x_d.take(self._x_v_gather) if v is None else x_d.take(self._x_v_gather, out=v)
        base = v[0:6].reshape(2, 3)
        base[:] = base @ quat_xyzw_to_rotation(q[3:7])
        return q, v

    def v_pin_to_drake(self, q: np.ndarray, v: np.ndarray, out: np.ndarray) -> np.ndarray:
        R_WB = quat_xyzw_to_rotation(q[3:7])
        vv = np.array(v, dtype=float)
        vv[0:3] = R_WB @ v[0:3]
        vv[3:6] = R_WB @ v[3:6]
        out[self._v_gather] = vv
        return out

    def v_drake_to_pin(self, q_d: np.ndarray, v_d: np.ndarray) -> np.ndarray:
        out = v_d.take(self._v_gather)
        fq = self.fq
        w, x, y, z = q_d[fq : fq + 4]
        R_WB = quat_xyzw_to_rotation(np.array([x, y, z, w]))
        out[0:3] = R_WB.T @ out[0:3]
        out[3:6] = R_WB.T @ out[3:6]
        return out

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """T (d_nv, nv) with v_drake = T v_pin at Pinocchio configuration q (see the module docstring)."""
        T = np.zeros((self.d_nv, self.nv))
        R_WB = quat_xyzw_to_rotation(q[3:7])
        T[self.fv : self.fv + 3, 3:6] = R_WB
        T[self.fv + 3 : self.fv + 6, 0:3] = R_WB
        T[self.d_v_idx, self.pin_v_idx] = 1.0
        return T
