"""`WholeBodyController`: Python face of the C++ whole-body QP (see whole_body_controller.hpp).

Shapes: q (nq,), v (nv,) in Pinocchio's conventions (base quaternion x, y, z, w; base twist in the
base frame); tau (nu,) in ``robot.actuated_joint_names`` order; contact forces (N, 3) in the world frame
W, N = 4 points per foot, left foot first.
"""

from __future__ import annotations

import numpy as np

import locoqp._planning as _planning  # binds ZmpPlanSample / ZmpPlan, which locoqp._control takes
import locoqp._solver  # noqa: F401  (binds QpSettings, the type of the params' qp field)
from locoqp import _control
from locoqp.errors import LocoqpInputError
from locoqp.vocabulary import FOOT_NAMES

TickInfo = _control.TickInfo


class ControllerError(LocoqpInputError):
    """Bad controller input or configuration (the message names the argument)."""


FOOT_ORDER = FOOT_NAMES  # the compiled controller's contact order (locoqp.vocabulary.SIDES)


def _vec(name, x, n):
    a = np.ascontiguousarray(x, dtype=float)
    if a.shape != (n,):
        raise ControllerError(f"{name}: expected shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.flatnonzero(~np.isfinite(a))[:5].tolist()
        raise ControllerError(f"{name}: non-finite entries at indices {bad}")
    return a


class WholeBodyController:
    """The whole-body QP controller for a `locoqp.robots.Robot`.

    Gains and weights: each None takes its value from ``robot.gains`` (the config's, or derived from the robot by
    `locoqp.robots.derived.resolve_gains` from Talos' config: their one source):
        joint_kp, joint_kd: posture PD on the joints (1/s^2, 1/s); gains.posture_kp / posture_kd.
        base_kp, base_kd: posture PD on the floating base (pelvis); gains.pelvis_kp / pelvis_kd.
        joint_weight: w of (q_ddot_des - q_ddot)^2 on the joints; gains.weights["posture"].
        base_height_weight, base_orientation_weight, base_xy_weight: w on the base's z, angular and x, y dofs;
            gains.weights["pelvis_height"], ["pelvis"], ["pelvis_xy"] (x, y small: the COM LQR moves the COM).
        force_weight: eps on |beta|^2 (N^-2); gains.weights["force"].
        fallback_kp, fallback_kd: the gravity-PD fallback (1/s^2, 1/s); gains.fallback_kp / fallback_kd.
        slack_weight, slack_bound: w_eta and eta_max (m/s^2) of the no-slip rows' slack eta; gains.weights["slack"],
            gains.slack_bound.
        contact_velocity_gain: alpha (1/s) of the no-slip rows J q_ddot + J_dot v = -alpha J v + c + eta;
            gains.contact_velocity_gain (BalanceController passes gains.balance_contact_velocity_gain).
        mu: friction coefficient of the pyramid; robot.mu.
        qp_settings: dict of solver settings (``locoqp.QpSettings`` field names).
    Torque limits are robot.torque_lower / torque_upper, position limits robot.q_lower / q_upper.
    """

    def __init__(self, robot, *, joint_kp=None, joint_kd=None, base_kp=None, base_kd=None, joint_weight=None,
                 base_height_weight=None, base_orientation_weight=None, base_xy_weight=None, force_weight=None,
                 fallback_kp=None, fallback_kd=None, slack_weight=None, slack_bound=None, contact_velocity_gain=None,
                 mu=None, qp_settings=None):
        if robot.nu != robot.nv - 6 or not np.array_equal(robot.actuated_v_indices, np.arange(6, robot.nv)):
            raise ControllerError(
                f"{robot.name}: the whole-body controller needs every joint actuated "
                f"(nu = {robot.nu}, nv - 6 = {robot.nv - 6})")
        self.robot = robot
        bodies = [(robot.feet[s].frame, np.asarray(robot.feet[s].contact_points_F, dtype=float)) for s in FOOT_ORDER]
        self.model = _control.RobotModel(robot.urdf_xml, bodies)
        if list(self.model.actuated_joint_names) != list(robot.actuated_joint_names):
            raise ControllerError(f"{robot.name}: joint order of the controller model differs from the robot's")
        self.points_per_foot = [len(b[1]) for b in bodies]
        g = robot.gains
        nv = robot.nv
        p = _control.WholeBodyControllerParams.defaults(self.model)  # limits from the model; weights unset (NaN)

        def pick(value, default):
            return float(default if value is None else value)

        w = np.full(nv, pick(joint_weight, g.weights["posture"]))
        w[0:2] = pick(base_xy_weight, g.weights["pelvis_xy"])
        w[2] = pick(base_height_weight, g.weights["pelvis_height"])
        w[3:6] = pick(base_orientation_weight, g.weights["pelvis"])
        p.posture_weight = w
        kp = np.full(nv, pick(joint_kp, g.posture_kp))
        kd = np.full(nv, pick(joint_kd, g.posture_kd))
        kp[:6] = pick(base_kp, g.pelvis_kp)
        kd[:6] = pick(base_kd, g.pelvis_kd)
        p.kp, p.kd = kp, kd
        p.force_weight = pick(force_weight, g.weights["force"])
        p.fallback_kp = pick(fallback_kp, g.fallback_kp)
        p.fallback_kd = pick(fallback_kd, g.fallback_kd)
        p.slack_weight = pick(slack_weight, g.weights["slack"])
        p.slack_bound_mps2 = pick(slack_bound, g.slack_bound)
        p.contact_velocity_gain = pick(contact_velocity_gain, g.contact_velocity_gain)
        p.friction_coefficient = float(robot.mu if mu is None else mu)
        p.tau_min = np.asarray(robot.torque_lower, dtype=float)
        p.tau_max = np.asarray(robot.torque_upper, dtype=float)
        q_min = np.array(p.q_min)
        q_max = np.array(p.q_max)
        q_min[robot.actuated_q_indices] = robot.q_lower
        q_max[robot.actuated_q_indices] = robot.q_upper
        p.q_min, p.q_max = q_min, q_max
        if qp_settings:
            s = p.qp
            for k, val in dict(qp_settings).items():
                if not hasattr(s, k):
                    raise ControllerError(f"qp_settings: unknown setting {k!r}")
                setattr(s, k, val)
            p.qp = s
        try:
            self._core = _control.WholeBodyControllerCore(self.model, p)
        except ValueError as e:
            raise ControllerError(str(e)) from None
        self._zeros_v = np.zeros(nv)
        self._ref = {"contacts": FOOT_ORDER, "plan": None, "q_des": None, "v_des": None, "a_des": None}

    def set_reference(self, *, contacts=None, plan=None, q_des=None, v_des=None, a_des=None) -> None:
        """Store tick inputs that `step` uses when they are not passed (contacts default both feet)."""
        r = self.robot
        if contacts is not None:
            self.contact_mask(contacts)
            self._ref["contacts"] = contacts
        if plan is not None:
            self._ref["plan"] = plan
        if q_des is not None:
            self._ref["q_des"] = _vec("q_des", q_des, r.nq).copy()
        if v_des is not None:
            self._ref["v_des"] = _vec("v_des", v_des, r.nv).copy()
        if a_des is not None:
            self._ref["a_des"] = _vec("a_des", a_des, r.nv).copy()

    # ------------------------------------------------------------------ ticks
    def contact_mask(self, contacts) -> int:
        """Bit mask of the feet in contact: from an int, names ("left", "right") or a {name: bool} dict."""
        if isinstance(contacts, (int, np.integer)):
            return int(contacts)
        if isinstance(contacts, dict):
            contacts = [k for k, on in contacts.items() if on]
        mask = 0
        for name in contacts:
            if name not in FOOT_ORDER:
                raise ControllerError(f"contacts: unknown foot {name!r}, expected one of {FOOT_ORDER}")
            mask |= 1 << FOOT_ORDER.index(name)
        return mask

    def step(self, t, q, v, contacts=None, plan=None, q_des=None, v_des=None, a_des=None) -> np.ndarray:
        """One control tick; returns tau (nu,), always within the torque limits.

        contacts: feet in contact (see `contact_mask`). plan: a `locoqp.planning.ZmpPlan` (sampled at t in
        C++), a ``locoqp._planning.ZmpPlan`` or a ``locoqp._planning.ZmpPlanSample``.
        q_des (nq,), v_des, a_des (nv,, default zero): the posture reference.
        Inputs not given come from `set_reference` (contacts: both feet; v_des, a_des: zero).
        Raises ControllerError for wrong shapes or non-finite values, or a missing plan / q_des.
        """
        r = self.robot
        ref = self._ref
        contacts = ref["contacts"] if contacts is None else contacts
        plan = ref["plan"] if plan is None else plan
        q_des = ref["q_des"] if q_des is None else q_des
        v_des = ref["v_des"] if v_des is None else v_des
        a_des = ref["a_des"] if a_des is None else a_des
        if plan is None:
            raise ControllerError("plan: no ZMP plan given (pass plan= or call set_reference(plan=...))")
        if q_des is None:
            raise ControllerError("q_des: no posture reference given (pass q_des= or call set_reference(q_des=...))")
        q = _vec("q", q, r.nq)
        v = _vec("v", v, r.nv)
        q_des = _vec("q_des", q_des, r.nq)
        v_des = self._zeros_v if v_des is None else _vec("v_des", v_des, r.nv)
        a_des = self._zeros_v if a_des is None else _vec("a_des", a_des, r.nv)
        mask = self.contact_mask(contacts)
        cpp_plan = getattr(plan, "cpp", plan)
        try:
            if isinstance(cpp_plan, _planning.ZmpPlanSample):
                return self._core.step(float(t), q, v, mask, cpp_plan, q_des, v_des, a_des)
            if isinstance(cpp_plan, _planning.ZmpPlan):
                return self._core.step_plan(float(t), q, v, mask, cpp_plan, q_des, v_des, a_des)
        except ValueError as e:
            raise ControllerError(str(e)) from None
        raise ControllerError(f"plan: expected a ZmpPlan or ZmpPlanSample, got {type(plan).__name__}")

    def reset(self) -> None:
        """Forget the warm start and the last good torque."""
        self._core.reset()

    # ------------------------------------------------------------------ outputs
    @property
    def last_info(self) -> TickInfo:
        """Diagnostics of the last tick: status ('Optimal', 'FallbackLastTorque', 'FallbackGravityPd'),
        qp_status, qp_path ('WarmStart', 'ActiveSet', 'Fallback'), qp_iterations, active_set_size,
        residuals, times (time_model_update_s, time_qp_build_s, time_solve_s, time_total_s)."""
        return self._core.info

    @property
    def tau(self) -> np.ndarray:
        return self._core.tau

    @property
    def q_ddot(self) -> np.ndarray:
        """Generalized accelerations of the last QP solution (nv,); zero after a fallback tick."""
        return self._core.q_ddot

    @property
    def contact_forces(self) -> np.ndarray:
        """(N, 3) contact force at each point in W (N), left foot's points first; zero when not in contact."""
        return self._core.contact_forces

    def foot_forces(self) -> dict:
        """{"left": (4, 3), "right": (4, 3)} contact forces per foot (W, N)."""
        f = self.contact_forces
        n0 = self.points_per_foot[0]
        return {"left": f[:n0], "right": f[n0:]}

    @property
    def core(self):
        """The C++ controller (``locoqp._control.WholeBodyControllerCore``), e.g. for the QP matrices."""
        return self._core
