"""`WalkingController`: closed-loop walking with the whole-body QP along a `WalkingPlan`.

Per control tick (time t on the plan's clock, s):

1. ``sample = plan.sample(t)``: planned contacts, swing target, nominal COM, ZMP reference and the
   posture reference q_des, v_des, a_des (the plan's IK table, 100 Hz, interpolated).
2. ``SupportTracker.update(t, measured)``: a foot enters the QP only when the plan (with early
   touch-downs) and the measured contact agree (see `locoqp.planning.support`).
3. A free foot (swinging, or late / lost contact: ``late_touchdown_target`` keeps a late foot descending
   below its planned touch-down pose) follows a task-space PD of its sole, solved for that leg's joints by
   damped least squares in the C++ controller, on the tick's own kinematics (``SwingFootTask``, see
   cpp/include/locoqp/control/swing_foot_task.hpp): the leg's q_des, v_des are set to the measured q, v
   and its a_des to the task's joint accelerations.
4. ``WholeBodyController.step(zmp_plan_time_s, q, v, active contacts, plan.zmp_plan, q_des, v_des,
   a_des)``: the C++ controller samples the ZMP plan (the LQR terms) itself; swing-foot and posture
   tracking enter through q_ddot_des = a_des + Kp (q_des (-) q) - Kd (v - v_des). The leg joints get a
   larger posture weight than the upper body (``leg_weight``) so that the swing foot follows its
   trajectory while the arms and the back give way. The C++ controller resets its warm start when the
   contact set changes.

Re-planning: :meth:`WalkingController.set_plan` (a new `WalkingPlan`, e.g. when the step plan changes)
restarts the support tracker and the solver's warm start; :meth:`WalkingController.plan_to_goal` plans
from the measured feet and COM state.

Frames and conventions: world frame W; q, v in Pinocchio's conventions (base quaternion x, y, z, w;
base twist in the base frame); tau in ``robot.actuated_joint_names`` order.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin

import locoqp.solver  # noqa: F401  (import _solver before _control: see the report on ControllerQpSettings)
from locoqp import _control, _planning
from locoqp.planning.support import FootMode, SupportTracker, late_touchdown_target
from locoqp.vocabulary import SIDES, FootPose, Side

from .com_offset import ComOffsetEstimator
from .wbc_outputs import WbcOutputs
from .whole_body import ControllerError, WholeBodyController, _vec

_ON_SWING = (FootMode.SWING, FootMode.LIFTING, FootMode.EARLY_TOUCHDOWN)  # free feet that follow the swing
_DESCENDING = (FootMode.LATE_TOUCHDOWN, FootMode.LOST_CONTACT)  # free feet that keep coming down
_Z3 = np.zeros(3)
_Z3.setflags(write=False)
SINGULAR_DAMPING = 0.05  # swing leg: extra damping at a singular leg (units of J)
SINGULAR_THRESHOLD = 0.05  # below this smallest singular value of the leg Jacobian
_LEG = re.compile(r"leg|hip|knee|kn[xy]|ank|ak[xy]", re.IGNORECASE)


class WalkingController(WbcOutputs):
    """Walk along a `locoqp.planning.WalkingPlan` with the whole-body QP (see the module doc).

    Args:
        robot: a `locoqp.robots.Robot`.
        plan: the `WalkingPlan` to follow (may be set later with :meth:`set_plan`).
        leg_weight: posture weight w of the leg joints (default 10 x the robot's posture weight).
        leg_kp, leg_kd: posture PD gains of the leg joints (1/s^2, 1/s; default the robot's posture gains).
        swing_kp, swing_kd: task-space PD of a free foot (1/s^2, 1/s; default robot.gains.swing_kp / swing_kd).
        swing_damping: least damping lambda of the leg's damped least-squares inverse.
        swing_singular_damping, swing_singular_threshold: extra damping reached at a singular leg, and the
            smallest singular value of the leg Jacobian below which it sets in (see swing_foot_task.hpp: a leg
            stretched to reach down a step is nearly singular).
        swing_max_acceleration_mps2: bound on the PD part of a free foot's linear acceleration (m/s^2).
        early_touchdown_phase: swing phase after which measured contact is a touch-down (SupportTracker).
        late_descend_speed_mps, late_max_depth_m: descent of a late foot below its planned pose.
        com_offset_estimator: a `ComOffsetEstimator` of an unmodeled COM offset (e.g. a payload), "auto"
            (default: one with the model's weight and default settings) or None (no compensation). Updated
            every tick from the angular momentum rate the QP did not plan; its estimate enters the
            QP's COM-ZMP cost (``WholeBodyControllerParams.com_offset_xy_m``, see `locoqp.control.com_offset`).
        **wbc_kwargs: weights and gains of `WholeBodyController` (joint_kp, contact_velocity_gain, ...).

    ``tau = ctrl.step(t, q, v, measured_contact={"left": bool, "right": bool})``. Without
    ``measured_contact`` the plan's contacts are taken as measured (open-loop support).
    """

    def __init__(self, robot, plan=None, *, leg_weight=None, leg_kp=None, leg_kd=None, swing_kp=None, swing_kd=None,
                 swing_damping: float = 1e-3, swing_singular_damping: float = SINGULAR_DAMPING,
                 swing_singular_threshold: float = SINGULAR_THRESHOLD, swing_max_acceleration_mps2: float = math.inf,
                 early_touchdown_phase: float = 0.5, late_descend_speed_mps: float = 0.1,
                 late_max_depth_m: float = 0.05, com_offset_estimator="auto", **wbc_kwargs):
        self.robot = robot
        self.wbc = WholeBodyController(robot, **wbc_kwargs)
        core = self.wbc.core
        p = core.params
        names = list(robot.actuated_joint_names)
        leg = np.array([bool(_LEG.search(n)) for n in names])
        self.leg_v_indices = {s: np.array([6 + i for i, n in enumerate(names) if leg[i] and _is_side(n, s)])
                              for s in ("left", "right")}
        w = np.array(p.posture_weight)
        base_w = float(robot.gains.weights.get("posture", 1e-3))
        w[6:][leg] = 10.0 * base_w if leg_weight is None else float(leg_weight)
        p.posture_weight = w
        if leg_kp is not None or leg_kd is not None:
            kp, kd = np.array(p.kp), np.array(p.kd)
            if leg_kp is not None:
                kp[6:][leg] = float(leg_kp)
            if leg_kd is not None:
                kd[6:][leg] = float(leg_kd)
            p.kp, p.kd = kp, kd
        try:
            core.set_params(p)
        except ValueError as e:
            raise ControllerError(str(e)) from None
        self._swing_params = _control.SwingFootTaskParams(
            float(robot.gains.swing_kp if swing_kp is None else swing_kp),
            float(robot.gains.swing_kd if swing_kd is None else swing_kd),
            float(swing_damping), float(swing_max_acceleration_mps2), float(swing_singular_damping),
            float(swing_singular_threshold))
        try:
            self._swing_params.validate()
        except ValueError as e:
            raise ControllerError(str(e)) from None
        self.early_touchdown_phase = float(early_touchdown_phase)
        self.late_descend_speed_mps = float(late_descend_speed_mps)
        self.late_max_depth_m = float(late_max_depth_m)
        self.model = robot.model
        self.data = self.model.createData()
        self._frame_ids = {s: self.model.getFrameId(robot.feet[s].frame) for s in ("left", "right")}
        self._sole_offset = {s: np.asarray(robot.feet[s].sole_center_F, dtype=float) for s in ("left", "right")}
        # the swing-foot task-space PD runs in C++ on the controller's own kinematics of the tick (see
        # swing_foot_task.hpp); a leg without six joints gets none (its foot then follows the posture table)
        self._masks = {}
        for k in range(4):
            act = tuple(side for j, side in enumerate(SIDES) if k >> j & 1)
            self._masks[act] = self.wbc.contact_mask(tuple(side.value for side in act))
        self._body = {side: self.wbc.contact_mask((side.value,)).bit_length() - 1 for side in SIDES}
        self._swing_bodies = {}
        for side in SIDES:
            idx = self.leg_v_indices[side.value]
            if idx.size == 6:
                task = _control.SwingFootTask(self.wbc.model, self._body[side], self._sole_offset[side.value],
                                              [int(i) for i in idx], self._swing_params)
                core.set_swing_foot_task(task)
                self._swing_bodies[side] = self._body[side]
        self._set_swing_ref = core.set_swing_foot_reference
        # toe-off (locoqp.planning.toe_off): while the heel of a trailing foot is up, only its toe points (the
        # contact points at the front edge, within 1 mm of the foremost) stay in the QP
        self._point_masks = {}
        for side in SIDES:
            x = np.asarray(robot.feet[side.value].contact_points_F, dtype=float)[:, 0]
            toe = sum(1 << j for j in range(len(x)) if x[j] >= x.max() - 1e-3)
            self._point_masks[side] = ((1 << len(x)) - 1, toe)
        self._toe_off = {side: False for side in SIDES}
        if isinstance(com_offset_estimator, str) and com_offset_estimator == "auto":
            com_offset_estimator = ComOffsetEstimator(float(pin.computeTotalMass(robot.model))
                                                      * float(-robot.model.gravity.linear[2]))
        if com_offset_estimator is not None and not isinstance(com_offset_estimator, ComOffsetEstimator):
            raise ControllerError(f"com_offset_estimator: expected a ComOffsetEstimator, 'auto' or None, "
                                  f"got {com_offset_estimator!r}")
        self.com_offset_estimator = com_offset_estimator
        self._core_step_plan = core.step_plan
        self._zmp_cpp = None
        self.plan = None
        self.tracker = None
        self.last_sample = None
        self.support_state = None
        self.events: list = []  # (t, text) of support events and re-plans
        self.replans = 0
        self._free_since = {}
        if plan is not None:
            self.set_plan(plan)

    # ------------------------------------------------------------------ swing gains
    def _set_swing_param(self, name: str, value: float) -> None:
        old = self._swing_params
        p = _control.SwingFootTaskParams(old.kp, old.kd, old.damping, old.max_linear_acceleration_mps2,
                                         old.singular_damping, old.singular_value_threshold)
        setattr(p, name, float(value))
        try:
            p.validate()
            self._swing_params = p
            for body in self._swing_bodies.values():
                self.wbc.core.set_swing_foot_task_params(body, p)
        except ValueError as e:
            raise ControllerError(str(e)) from None

    swing_kp = property(lambda self: self._swing_params.kp, lambda self, x: self._set_swing_param("kp", x),
                        doc="Kp (1/s^2) of the free feet's task-space PD.")
    swing_kd = property(lambda self: self._swing_params.kd, lambda self, x: self._set_swing_param("kd", x),
                        doc="Kd (1/s) of the free feet's task-space PD.")
    swing_damping = property(lambda self: self._swing_params.damping,
                             lambda self, x: self._set_swing_param("damping", x),
                             doc="lambda of the swing leg's damped least-squares inverse.")
    swing_max_acceleration_mps2 = property(
        lambda self: self._swing_params.max_linear_acceleration_mps2,
        lambda self, x: self._set_swing_param("max_linear_acceleration_mps2", x),
        doc="Bound on the PD part of a free foot's linear acceleration (m/s^2).")

    # ------------------------------------------------------------------ plans
    def set_plan(self, plan) -> None:
        """Follow ``plan`` from now on (its clock is the controller's t). Restarts the support tracker and
        the solver's warm start."""
        if self.plan is not None:
            self.replans += 1
            self.events.append((plan.t_start_s, "replan"))
        self.plan = plan
        cpp = getattr(plan.zmp_plan, "cpp", plan.zmp_plan)
        self._zmp_cpp = cpp if isinstance(cpp, _planning.ZmpPlan) else None  # else WholeBodyController.step's checks
        self.tracker = SupportTracker(plan.footsteps, early_touchdown_phase=self.early_touchdown_phase)
        self.wbc.reset()

    def measured_feet(self, q) -> tuple:
        """(left, right) FootPose of the soles at q (yaw from the sole rotation)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        out = []
        for s in ("left", "right"):
            X = self.data.oMf[self._frame_ids[s]]
            p = X.translation + X.rotation @ self._sole_offset[s]
            yaw = float(pin.rpy.matrixToRpy(X.rotation)[2])
            out.append(FootPose(Side(s), p, yaw))
        return tuple(out)

    def plan_to_goal(self, goal, q, v, t_s: float, height_fn=None, **kwargs):
        """Plan from the measured feet and COM state at (q, v, t_s) to ``goal = (x, y, yaw)``, and follow it.
        kwargs go to ``WalkingPlan.from_goal``. Returns the plan."""
        from locoqp.planning import FootstepPlanner, PostureIk, StepLimits, WalkingPlan

        q = _vec("q", q, self.robot.nq)
        v = _vec("v", v, self.robot.nv)
        left, right = self.measured_feet(q)
        limits = kwargs.pop("limits", None) or StepLimits.from_robot(self.robot)
        fp = FootstepPlanner(limits, height_fn).plan_to_goal(left, right, goal, t_start_s=float(t_s))
        plan = WalkingPlan.build(fp, kwargs.pop("ik", None) or PostureIk.from_robot(self.robot),
                                 com_height_m=kwargs.pop("com_height_m", self.robot.walking_com_height_m), height_fn=height_fn,
                                 x0=self.com_state(q, v), q_init=q, **kwargs)
        self.set_plan(plan)
        return plan

    def com_state(self, q, v) -> np.ndarray:
        """[c_x, c_y, c_dot_x, c_dot_y] (W, m, m/s) at (q, v): the ZMP plan's initial state for a re-plan."""
        pin.centerOfMass(self.model, self.data, q, v)
        c, cd = self.data.com[0], self.data.vcom[0]
        return np.array([c[0], c[1], cd[0], cd[1]])

    # ------------------------------------------------------------------ ticks
    def step(self, t, q, v, measured_contact=None) -> np.ndarray:
        """One control tick at time t (s, the plan's clock); returns tau (nu,).

        measured_contact: {"left": bool, "right": bool} from the robot's contact sensing (None: as planned)."""
        if self.plan is None:
            raise ControllerError("WalkingController.step: no plan (give one to the constructor or set_plan)")
        t = float(t)
        s = self.plan.sample(t)
        if measured_contact is None:
            measured_contact = {side.value: side in s.contacts for side in SIDES}
        st = self.tracker.update(t, measured_contact, s.step)
        for e in st.events:
            self.events.append((t, e))
        active = st.active
        for side in SIDES:
            toe = s.toe_off_side is side
            if toe is not self._toe_off[side]:
                self.wbc.core.set_contact_point_mask(self._body[side], self._point_masks[side][toe])
                self._toe_off[side] = toe
                self.events.append((t, f"{side.value} {'heel lifts (toe-off)' if toe else 'toe-off ends'}"))
        if len(active) < 2:  # a free foot: its leg follows the task-space PD (C++, on this tick's kinematics)
            for side in SIDES:
                if side not in active and side in self._swing_bodies:
                    p, R, vel, w, a, dw = self._free_foot_target(side, st.modes[side], s, t)
                    self._set_swing_ref(self._swing_bodies[side], p, R, vel, w, a, dw)
        tau = self._wbc_step(s.zmp_plan_time_s, q, v, active, s.q_des, s.v_des, s.a_des)
        est = self.com_offset_estimator
        if est is not None:  # the offset for the next tick, from this tick's angular momentum and planned rate
            core = self.wbc.core
            x, y, z, w = q[3], q[4], q[5], q[6]
            yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            core.set_com_offset(est.update(t, core.angular_momentum, core.planned_angular_momentum_rate, active, yaw))
        if self._free_since:
            modes = st.modes
            for side in SIDES:
                if modes[side] not in _DESCENDING:
                    self._free_since.pop(side, None)
        self.last_sample = s
        self.support_state = st
        return tau

    def _wbc_step(self, t_zmp, q, v, active, q_des, v_des, a_des) -> np.ndarray:
        """``self.wbc.step`` with the ZMP plan and contact mask prepared at ``set_plan``: straight to the C++
        controller (which checks shapes and finiteness) when q and v are float arrays of the right shape."""
        mask = self._masks[active]
        if self._zmp_cpp is None or not (_is_vec(q, self.robot.nq) and _is_vec(v, self.robot.nv)):
            return self.wbc.step(t_zmp, q, v, mask, self.plan.zmp_plan, q_des, v_des, a_des)
        try:
            return self._core_step_plan(t_zmp, q, v, mask, self._zmp_cpp, q_des, v_des, a_des)
        except ValueError as e:
            _vec("q", q, self.robot.nq)  # name the bad entries the way WholeBodyController.step does
            _vec("v", v, self.robot.nv)
            raise ControllerError(str(e)) from None

    def _free_foot_target(self, side: Side, mode: FootMode, s, t: float):
        """(p (3,), R (3, 3), v (3,), w (3,), a (3,), dw (3,)) in W for a foot that is not in the QP."""
        z3 = _Z3
        if s.swing_side is side and mode in _ON_SWING and s.swing is not None:
            w = s.swing
            return w.position, w.rotation, w.velocity, w.angular_velocity, w.acceleration, w.angular_acceleration
        pose, R = self.plan.foot_pose_and_rotation(side, t)
        if mode in _DESCENDING:
            # keep coming down until contact is measured (late touch-down) or found again (lost contact)
            since = self._free_since.setdefault(side, t)
            p, v, a = late_touchdown_target(pose.position, t, since, self.late_descend_speed_mps, self.late_max_depth_m)
            return p, R, v, z3, a, z3
        return pose.position, R, z3, z3, z3, z3

    def reset(self) -> None:
        """Forget the warm start and restart the support tracker of the current plan. The COM offset estimate
        is kept (a load stays where it is; ``com_offset_estimator.reset()`` forgets it)."""
        self.wbc.reset()
        if self.plan is not None:
            self.tracker = SupportTracker(self.plan.footsteps, early_touchdown_phase=self.early_touchdown_phase)

    # ------------------------------------------------------------------ outputs
    def references(self, t):
        """(nominal COM (3,), ZMP reference (2,), planned (left, right) contact) at t, for logs and plots."""
        s = self.last_sample if self.last_sample is not None and self.last_sample.t_s == t else self.plan.sample(t)
        planned = tuple(side in s.contacts for side in SIDES)
        return s.com, s.zmp[:2], planned


def _is_vec(x, n: int) -> bool:
    """x is a C-contiguous float64 array of shape (n,) (what the C++ controller takes without a copy)."""
    return type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (n,) and x.flags.c_contiguous


def _is_side(joint_name: str, side: str) -> bool:
    n = joint_name.lower()
    if side == "left":
        return bool(re.search(r"(^|_)l(eft)?_|left", n))
    return bool(re.search(r"(^|_)r(ight)?_|right", n))


__all__ = ["WalkingController"]
