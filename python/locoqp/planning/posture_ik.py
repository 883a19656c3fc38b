"""Desired posture by inverse kinematics: q_des for given sole poses and COM position, and v_des, a_des.

One IK sample solves, by iterating a small QP on the linearized kinematics (Gauss-Newton / SQP steps
on the configuration manifold, q <- q (+) dq),

    minimize_dq   1/2 sum_i w_i (dq_i - e_i)^2 + 1/2 lambda |dq|^2         e = q_ref (-) q   (nv,)
    subject to    J_S dq = err_S          for each sole S (6 rows: LOCAL_WORLD_ALIGNED, [linear; angular])
                  J_com dq = com_des - com(q)                            (3 rows)
                  q_lower - q_j <= dq_j <= q_upper - q_j                  (joint limits, each 1-DOF joint)
                  |dq| <= trust region                                     (step bound)

until the sole pose errors (position m, rotation rad) and the COM error (m) are below ``tolerance``.
The posture term is scaled by ``posture_decay ** iteration`` (default 0.5): the first step goes to the
linearized optimum, the later ones mostly correct the tasks. (Plain Gauss-Newton steps ignore the
constraints' curvature and can drift along the null space instead of converging.) Warm-started along a
plan, the posture keeps being pulled toward the optimum from sample to sample. The task targets of
one step are limited to ``max_target_step_m`` / ``max_target_step_rad`` and the step itself to
``trust_region``.
err_S = [p_des - p; log3(R_des R')] (world frame). q_ref is the nominal posture with its base yaw turned
to the requested base yaw; w_i are per-joint weights (a cheaper back gives more torso sway, a high base
orientation weight keeps the pelvis upright); the base position has weight 0 (it is fixed by the feet
and the COM). Every QP is solved by locoqp's own solver (``locoqp.solver.QpSolver``); the call is in
:meth:`PostureIk._solve_qp`.

Derivatives (:meth:`PostureIk.velocity`, :meth:`PostureIk.acceleration`): the linear relations
J v = x_dot and J a = x_ddot - J_dot v, taken as the W-weighted projection of a reference (e.g. a finite
difference along an IK table) onto those equalities:
v = v_ref + W^-1 J' (J W^-1 J')^-1 (x_dot - J v_ref). For a constant Jacobian and q_ref, the IK
solution's own derivative is exactly this projection of v_ref = q_ref_dot, so the result is consistent
with the table and reaches the task velocities exactly. Joints held at a limit are kept still.

Conventions: Pinocchio's (q = [p_WB, quat_WB (x, y, z, w), joints], v with the base twist in the base
frame). A sole frame S is the robot's foot frame shifted by the foot's sole centre (no rotation).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from locoqp.solver import QpSolver
from locoqp.vocabulary import FOOT_NAMES


ELASTIC_WEIGHT = 1e6  # weight of the task rows' residual when a step's targets are out of its bounds


def _optimal(res) -> bool:
    return str(getattr(res.status, "name", str(res.status))).endswith("Optimal")


class PostureIkError(RuntimeError):
    """The IK did not reach its targets (out of reach, joint limits, QP failure). The message says which."""


def default_joint_weights(joint_names) -> dict:
    """Weights by joint name (case-insensitive patterns): back/torso 10, legs 1, arms 3, head/neck 10,
    grippers/fingers 10; anything else 1.

    The back was 0.3: with it, the IK of a walking plan (warm-started from sample to sample with a
    decaying posture pull) drifted along the null space of the foot and COM tasks near the trailing leg's
    reach on a step onto a stair: Atlas's planned pelvis pitched 0.4 rad and the back yawed +/-0.2 rad
    between 0.1 s samples, which the whole-body QP followed into the back and hip yaw torque limits and a
    fall on a 5 cm stair. Back 3 with pelvis orientation 30 instead made Talos fall on the two-riser
    ``stairs`` scenario. Pass ``joint_weights`` for more sway."""
    rules = [
        (r"torso|back|waist|chest|spine", 10.0),
        (r"leg|hip|knee|kn[xy]|ank|ak[xy]|foot", 1.0),
        (r"gripper|finger|hand|thumb", 10.0),
        (r"arm|shoulder|elbow|wrist|sh[xyz]|el[xy]|wr[xy]", 3.0),
        (r"head|neck", 10.0),
    ]
    out = {}
    for n in joint_names:
        w = 1.0
        for pat, val in rules:
            if re.search(pat, n, re.IGNORECASE):
                w = val
                break
        out[n] = w
    return out


@dataclass
class IkTargets:
    """Targets of one IK sample (world frame W). ``feet[side] = (p_WS (3,), R_WS (3, 3))`` for the sole
    frames; ``com`` (3,) m; ``base_yaw`` (rad) for the nominal posture's pelvis heading."""

    feet: dict
    com: np.ndarray
    base_yaw: float = 0.0


@dataclass
class IkResult:
    q: np.ndarray
    iterations: int
    foot_error: float  # max over feet of max(|position error| m, |rotation error| rad)
    com_error: float  # m
    qp_time_s: float
    total_time_s: float


class PostureIk:
    """IK for the sole frames and the COM (see the module doc).

    Args:
        model: pinocchio Model with a free-flyer root (not modified: a copy gets the sole frames).
        foot_frames: {"left": frame name, "right": frame name}.
        q_nominal: (nq,) nominal posture (its base yaw is replaced per sample).
        sole_offsets: {"left": (3,), "right": (3,)} sole centre in the foot frame (default 0).
        joint_weights: {joint name: weight > 0} overriding :func:`default_joint_weights`.
        base_orientation_weight: weight of the pelvis orientation's distance to the nominal one.
        damping: lambda, added to every weight (regularizes the base translation).
        tolerance: convergence threshold on sole pose errors (m, rad) and COM error (m).
        qp_solver: object with ``solve(W, g, A=, b=, P=, f=, lb=, ub=) -> result (.z, .status)``;
            default ``locoqp.solver.QpSolver()``.
    """

    def __init__(self, model, foot_frames: dict, q_nominal, sole_offsets: dict | None = None,
                 joint_weights: dict | None = None, base_orientation_weight: float = 10.0, damping: float = 1e-4,
                 tolerance: float = 1e-6, max_iterations: int = 30, trust_region: float = 0.4,
                 max_target_step_m: float = 0.05, max_target_step_rad: float = 0.2, posture_decay: float = 0.5,
                 qp_solver=None):
        if model.joints[1].shortname() != "JointModelFreeFlyer":
            raise ValueError(f"PostureIk: model must have a free-flyer root joint, got {model.joints[1].shortname()}")
        q_nominal = np.asarray(q_nominal, dtype=float).reshape(-1)
        if q_nominal.shape != (model.nq,):
            raise ValueError(f"PostureIk: q_nominal must have shape ({model.nq},), got {q_nominal.shape}")
        self.model = pin.Model(model)
        self.frame_ids = {}
        for side in FOOT_NAMES:
            name = foot_frames.get(side)
            if name is None or not self.model.existFrame(name):
                raise ValueError(f"PostureIk: foot_frames[{side!r}] = {name!r} is not a frame of the model")
            f = self.model.frames[self.model.getFrameId(name)]
            off = np.zeros(3) if sole_offsets is None else np.asarray(sole_offsets[side], dtype=float).reshape(3)
            placement = f.placement * pin.SE3(np.eye(3), off)
            self.frame_ids[side] = self.model.addFrame(
                pin.Frame(f"locoqp_{side}_sole", f.parentJoint, f.parentFrame, placement, pin.FrameType.OP_FRAME)
            )
        self.data = self.model.createData()
        self.q_nominal = q_nominal.copy()
        nv = self.model.nv
        self.nv = nv
        names = [self.model.names[j] for j in range(2, self.model.njoints)]
        w_by_name = default_joint_weights(names)
        if joint_weights:
            for n, w in joint_weights.items():
                if n not in w_by_name:
                    raise ValueError(f"PostureIk: joint_weights names {n!r}, not a joint of the model")
                if not (math.isfinite(w) and w >= 0):
                    raise ValueError(f"PostureIk: joint_weights[{n!r}] must be finite and >= 0, got {w}")
                w_by_name[n] = float(w)
        w = np.zeros(nv)
        w[3:6] = base_orientation_weight
        self.lower = np.full(nv, -np.inf)
        self.upper = np.full(nv, np.inf)
        self.joint_v_index = []
        for j in range(2, self.model.njoints):
            jm = self.model.joints[j]
            if jm.nv != 1 or jm.nq != 1:
                raise ValueError(f"PostureIk: joint {self.model.names[j]!r} is not 1-DOF")
            w[jm.idx_v] = w_by_name[self.model.names[j]]
            self.lower[jm.idx_v] = self.model.lowerPositionLimit[jm.idx_q]
            self.upper[jm.idx_v] = self.model.upperPositionLimit[jm.idx_q]
        self.weights = w
        self.damping = float(damping)
        self.W_diag = w + self.damping
        self.W = np.diag(self.W_diag)
        self.tolerance = float(tolerance)
        self.max_iterations = int(max_iterations)
        self.trust_region = float(trust_region)
        self.max_target_step_m = float(max_target_step_m)
        self.max_target_step_rad = float(max_target_step_rad)
        if not 0.0 <= posture_decay <= 1.0:
            raise ValueError(f"PostureIk: posture_decay must be in [0, 1], got {posture_decay}")
        self.posture_decay = float(posture_decay)
        self._jq = np.arange(7, self.model.nq)  # joint q indices (1-DOF joints after the free flyer)
        self._jv = np.arange(6, nv)
        self._joint_names = [self.model.names[j] for j in range(2, self.model.njoints)]  # in _jv order
        if qp_solver is None:
            qp_solver = QpSolver()
        self.qp_solver = qp_solver
        self._J = np.zeros((15, nv))

    @classmethod
    def from_robot(cls, robot, q_reference=None, **kwargs) -> "PostureIk":
        """From a ``locoqp.robots.Robot``: its model, foot frames, sole centres, the IK weights of its chains
        (``robot.ik_joint_weights``, from the kinematic tree) and its walking posture (``robot.walking_posture``,
        or ``q_reference``) as the reference."""
        weights = dict(robot.ik_joint_weights)
        weights.update(kwargs.pop("joint_weights", None) or {})
        return cls(
            robot.model,
            {s: robot.feet[s].frame for s in FOOT_NAMES},
            robot.walking_posture if q_reference is None else q_reference,
            sole_offsets={s: robot.feet[s].sole_center_F for s in FOOT_NAMES},
            joint_weights=weights,
            **kwargs,
        )

    # ------------------------------------------------------------------ kinematics
    def reference(self, base_yaw: float, q_base_position=None) -> np.ndarray:
        """The nominal posture with its pelvis turned to ``base_yaw`` (rad)."""
        q = self.q_nominal.copy()
        R = pin.utils.rpyToMatrix(0.0, 0.0, base_yaw) @ pin.Quaternion(self.q_nominal[3:7]).matrix()
        q[3:7] = pin.Quaternion(R).coeffs()
        if q_base_position is not None:
            q[:3] = q_base_position
        return q

    def sole_poses(self, q) -> dict:
        """{side: pin.SE3 X_WS} at q."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return {s: pin.SE3(self.data.oMf[self.frame_ids[s]]) for s in FOOT_NAMES}

    def com(self, q) -> np.ndarray:
        return np.array(pin.centerOfMass(self.model, self.data, q, False))

    def _task(self, q, targets: IkTargets, jacobians: bool):
        m, d = self.model, self.data
        if jacobians:
            pin.computeJointJacobians(m, d, q)
        pin.framesForwardKinematics(m, d, q)
        c = pin.centerOfMass(m, d, q, False)
        err = np.empty(15)
        foot_err = 0.0
        for i, s in enumerate(FOOT_NAMES):
            p_des, R_des = targets.feet[s]
            X = d.oMf[self.frame_ids[s]]
            ep = np.asarray(p_des) - X.translation
            er = pin.log3(np.asarray(R_des) @ X.rotation.T)
            err[6 * i: 6 * i + 3], err[6 * i + 3: 6 * i + 6] = ep, er
            foot_err = max(foot_err, float(np.max(np.abs(ep))), float(np.max(np.abs(er))))
            if jacobians:
                self._J[6 * i: 6 * i + 6] = pin.getFrameJacobian(m, d, self.frame_ids[s], pin.LOCAL_WORLD_ALIGNED)
        err[12:15] = np.asarray(targets.com) - c
        if jacobians:
            self._J[12:15] = pin.jacobianCenterOfMass(m, d, q, False)
        return err, foot_err, float(np.max(np.abs(err[12:15])))

    # ------------------------------------------------------------------ the QP (one place)
    def _solve_qp(self, W, g, A, b, lb, ub) -> np.ndarray:
        res = self.qp_solver.solve(W, g, A=A, b=b, lb=lb, ub=ub)
        if _optimal(res):
            return np.array(res.z, dtype=float)
        # The step's task targets cannot be met within the step bounds (e.g. lowering the hips from a straight
        # knee, where the knee's first-order effect on the height vanishes): take the bounded step that comes
        # closest, i.e. the task rows made elastic, A dq + s = b with rho |s|^2 in the cost (rho >> W). Only
        # the convergence check decides "out of reach".
        n, m = W.shape[0], A.shape[0]
        rho = ELASTIC_WEIGHT * max(1.0, float(np.max(np.diag(W))))
        We = np.zeros((n + m, n + m))
        We[:n, :n] = W
        We[n:, n:] = rho * np.eye(m)
        res = self.qp_solver.solve(We, np.concatenate([g, np.zeros(m)]), A=np.hstack([A, np.eye(m)]), b=b,
                                   lb=np.concatenate([lb, np.full(m, -np.inf)]),
                                   ub=np.concatenate([ub, np.full(m, np.inf)]))
        if not _optimal(res):
            status = getattr(res.status, "name", str(res.status))
            raise PostureIkError(f"PostureIk: the IK QP was not solved (status {status}), even with elastic task rows")
        return np.array(res.z[:n], dtype=float)

    # ------------------------------------------------------------------ IK
    def solve(self, targets: IkTargets, q_init=None) -> IkResult:
        """q reaching the targets (see the module doc), started from ``q_init`` (default: the reference
        posture placed at the feet). Raises PostureIkError if it does not converge."""
        t_start = time.perf_counter()
        q = (np.array(q_init, dtype=float) if q_init is not None else self._initial_guess(targets))
        q_ref = self.reference(targets.base_yaw)
        qp_time = 0.0
        tr = self.trust_region
        for it in range(self.max_iterations + 1):
            err, foot_err, com_err = self._task(q, targets, jacobians=True)
            if foot_err <= self.tolerance and com_err <= self.tolerance:
                return IkResult(q, it, foot_err, com_err, qp_time, time.perf_counter() - t_start)
            if it == self.max_iterations:
                break
            # bounded step on the targets (the linearization is trusted only nearby)
            b = err.copy()
            for i in range(2):
                ep, er = b[6 * i: 6 * i + 3], b[6 * i + 3: 6 * i + 6]
                npn, nrn = np.linalg.norm(ep), np.linalg.norm(er)
                if npn > self.max_target_step_m:
                    ep *= self.max_target_step_m / npn
                if nrn > self.max_target_step_rad:
                    er *= self.max_target_step_rad / nrn
            nc = np.linalg.norm(b[12:15])
            if nc > self.max_target_step_m:
                b[12:15] *= self.max_target_step_m / nc
            q_ref[:3] = q[:3]
            e = pin.difference(self.model, q, q_ref)
            # posture pull, halved every iteration: the first step goes to the linearized optimum, later
            # ones mostly correct the tasks (Gauss-Newton steps without the constraints' curvature can
            # otherwise wander along the null space instead of converging)
            g = -(self.posture_decay ** it) * self.weights * e
            lb = np.full(self.nv, -tr)
            ub = np.full(self.nv, tr)
            lb[self._jv] = np.maximum(lb[self._jv], self.lower[self._jv] - q[self._jq])
            ub[self._jv] = np.minimum(ub[self._jv], self.upper[self._jv] - q[self._jq])
            t0 = time.perf_counter()
            dq = self._solve_qp(self.W, g, self._J, b, lb, ub)
            qp_time += time.perf_counter() - t0
            q = pin.integrate(self.model, q, dq)
            # stay exactly inside the limits (the step bound holds them up to rounding)
            q[self._jq] = np.clip(q[self._jq], self.lower[self._jv], self.upper[self._jv])
        raise PostureIkError(
            f"PostureIk: no convergence in {self.max_iterations} iterations: sole error {foot_err:.2e} (m or rad), "
            f"COM error {com_err:.2e} m (tolerance {self.tolerance}); targets out of reach?"
            + self._limits_hit(q)
        )

    def _limits_hit(self, q: np.ndarray) -> str:
        """' Joints at a limit: name (lower|upper), ...' for the 1-DOF joints of q at a position limit ('' if none)."""
        qj = q[self._jq]
        at_lo = qj <= self.lower[self._jv] + 1e-6
        at_hi = qj >= self.upper[self._jv] - 1e-6
        names = [self._joint_names[k] + (" (lower)" if at_lo[k] else " (upper)")
                 for k in np.flatnonzero(at_lo | at_hi)]
        return f" Joints at a limit: {', '.join(names)}" if names else ""

    def _initial_guess(self, targets: IkTargets) -> np.ndarray:
        q = self.reference(targets.base_yaw)
        pin.framesForwardKinematics(self.model, self.data, q)
        mid_now = 0.5 * sum(self.data.oMf[self.frame_ids[s]].translation for s in FOOT_NAMES)
        mid_des = 0.5 * sum(np.asarray(targets.feet[s][0]) for s in FOOT_NAMES)
        q[:3] += mid_des - mid_now
        c = self.com(q)
        q[2] += targets.com[2] - c[2]
        return q

    # ------------------------------------------------------------------ derivatives
    def _project(self, J, rhs, ref, q) -> np.ndarray:
        """argmin |x - ref|_W  s.t.  J x = rhs, joints at a limit held (x_j = 0)."""
        free = np.ones(self.nv, dtype=bool)
        at_lo = q[self._jq] <= self.lower[self._jv] + 1e-9
        at_hi = q[self._jq] >= self.upper[self._jv] - 1e-9
        free[self._jv[at_lo | at_hi]] = False
        x = np.where(free, ref, 0.0)
        Jf = J[:, free]
        Winv = 1.0 / self.W_diag[free]
        S = (Jf * Winv) @ Jf.T
        r = rhs - J @ x
        lam = np.linalg.lstsq(S, r, rcond=None)[0]
        x[free] += Winv * (Jf.T @ lam)
        return x

    def task_jacobian(self, q) -> np.ndarray:
        """The stacked (15, nv) Jacobian [J_left; J_right; J_com] at q (sole frames LOCAL_WORLD_ALIGNED)."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        J = np.empty((15, self.nv))
        for i, s in enumerate(FOOT_NAMES):
            J[6 * i: 6 * i + 6] = pin.getFrameJacobian(m, d, self.frame_ids[s], pin.LOCAL_WORLD_ALIGNED)
        J[12:15] = pin.jacobianCenterOfMass(m, d, q, False)
        return J

    def velocity(self, q, task_velocity, v_ref=None) -> np.ndarray:
        """v with J v = task_velocity = [v_L, w_L, v_R, w_R, com_dot] (15,), closest to v_ref in the W-norm."""
        J = self.task_jacobian(q)
        ref = np.zeros(self.nv) if v_ref is None else np.asarray(v_ref, dtype=float)
        return self._project(J, np.asarray(task_velocity, dtype=float), ref, q)

    def acceleration(self, q, v, task_acceleration, a_ref=None) -> np.ndarray:
        """a with J a + J_dot v = task_acceleration = [a_L, dw_L, a_R, dw_R, com_ddot] (15,) (classical
        accelerations of the sole origins, world frame), closest to a_ref in the W-norm."""
        m, d = self.model, self.data
        J = self.task_jacobian(q)
        pin.forwardKinematics(m, d, q, v, np.zeros(self.nv))
        drift = np.empty(15)
        for i, s in enumerate(FOOT_NAMES):
            acc = pin.getFrameClassicalAcceleration(m, d, self.frame_ids[s], pin.LOCAL_WORLD_ALIGNED)
            drift[6 * i: 6 * i + 3], drift[6 * i + 3: 6 * i + 6] = acc.linear, acc.angular
        pin.centerOfMass(m, d, q, v, np.zeros(self.nv), False)
        drift[12:15] = d.acom[0]
        ref = np.zeros(self.nv) if a_ref is None else np.asarray(a_ref, dtype=float)
        return self._project(J, np.asarray(task_acceleration, dtype=float) - drift, ref, q)
