"""`WalkingController`: closed-loop walking with the whole-body QP along a `WalkingPlan`.

Per control tick (time t on the plan's clock, s):

1. ``sample = plan.sample(t)``: planned contacts, swing target, nominal COM, ZMP reference and the
   posture reference q_des, v_des, a_des (the plan's IK table, 100 Hz, interpolated).
2. ``SupportTracker.update(t, measured)``: a foot enters the QP only when the plan (with early
   touch-downs) and the measured contact agree (see `locoqp.planning.support`).
3. Late touch-down (planned contact, none measured): the foot keeps descending below its planned
   touch-down pose (``late_touchdown_target``). The descent enters through q_des / v_des of that leg's
   joints: dq_leg = J_leg^-1 [dp; 0], J_leg the 6 x 6 Jacobian of the sole (LOCAL_WORLD_ALIGNED) with
   respect to the leg's own joints (the base and the other joints held).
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
from locoqp.planning.footsteps import FootPose, Side
from locoqp.planning.support import FootMode, SupportTracker, late_touchdown_target

from .whole_body import ControllerError, WholeBodyController, _vec

SIDES = (Side.LEFT, Side.RIGHT)
_LEG = re.compile(r"leg|hip|knee|kn[xy]|ank|ak[xy]", re.IGNORECASE)


class WalkingController:
    """Walk along a `locoqp.planning.WalkingPlan` with the whole-body QP (see the module doc).

    Args:
        robot: a `locoqp.robots.Robot`.
        plan: the `WalkingPlan` to follow (may be set later with :meth:`set_plan`).
        leg_weight: posture weight w of the leg joints (default 10 x the robot's posture weight).
        leg_kp, leg_kd: posture PD gains of the leg joints (1/s^2, 1/s; default the robot's posture gains).
        early_touchdown_phase: swing phase after which measured contact is a touch-down (SupportTracker).
        late_descend_speed_mps, late_max_depth_m: descent of a late foot below its planned pose.
        **wbc_kwargs: weights and gains of `WholeBodyController` (joint_kp, contact_velocity_gain, ...).

    ``tau = ctrl.step(t, q, v, measured_contact={"left": bool, "right": bool})``. Without
    ``measured_contact`` the plan's contacts are taken as measured (open-loop support).
    """

    def __init__(self, robot, plan=None, *, leg_weight=None, leg_kp=None, leg_kd=None, swing_kp=None, swing_kd=None,
                 early_touchdown_phase: float = 0.5, late_descend_speed_mps: float = 0.1,
                 late_max_depth_m: float = 0.05, **wbc_kwargs):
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
        self._kp = np.array(p.kp)
        self._kd = np.array(p.kd)
        self.swing_kp = float(robot.gains.swing_kp if swing_kp is None else swing_kp)
        self.swing_kd = float(robot.gains.swing_kd if swing_kd is None else swing_kd)
        self.early_touchdown_phase = float(early_touchdown_phase)
        self.late_descend_speed_mps = float(late_descend_speed_mps)
        self.late_max_depth_m = float(late_max_depth_m)
        self.model = robot.model
        self.data = self.model.createData()
        self._frame_ids = {s: self.model.getFrameId(robot.feet[s].frame) for s in ("left", "right")}
        self._sole_offset = {s: np.asarray(robot.feet[s].sole_center_F, dtype=float) for s in ("left", "right")}
        self.plan = None
        self.tracker = None
        self.last_sample = None
        self.support_state = None
        self.events: list = []  # (t, text) of support events and re-plans
        self.replans = 0
        self._prev_active = None
        if plan is not None:
            self.set_plan(plan)

    # ------------------------------------------------------------------ plans
    def set_plan(self, plan) -> None:
        """Follow ``plan`` from now on (its clock is the controller's t). Restarts the support tracker and
        the solver's warm start."""
        if self.plan is not None:
            self.replans += 1
            self.events.append((plan.t_start_s, "replan"))
        self.plan = plan
        self.tracker = SupportTracker(plan.footsteps, early_touchdown_phase=self.early_touchdown_phase)
        self.wbc.reset()
        self._prev_active = None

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
                                 com_height_m=kwargs.pop("com_height_m", self.robot.com_height_m), height_fn=height_fn,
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
        st = self.tracker.update(t, measured_contact)
        for e in st.events:
            self.events.append((t, e))
        q_des, v_des, a_des = s.q_des, s.v_des, s.a_des
        for side in SIDES:
            mode = st.modes[side]
            if mode is FootMode.LATE_TOUCHDOWN:
                q_des, v_des = self._lower_foot(side, t, q_des, v_des)
            if side not in st.active:
                a_des = self._swing_feedback(side.value, q, v, q_des, v_des, a_des)
        active = tuple(x.value for x in st.active)
        tau = self.wbc.step(s.zmp_plan_time_s, q, v, active, self.plan.zmp_plan, q_des, v_des, a_des)
        self.last_sample = s
        self.support_state = st
        self._prev_active = active
        return tau

    def _swing_feedback(self, side: str, q, v, q_des, v_des, a_des):
        """a_des plus the extra PD that brings a free leg's joints from the posture gains (Kp, Kd) to the
        swing gains: a_des_i + (Kp_s - Kp_i) e_i + (Kd_s - Kd_i) (v_des_i - v_i) on the leg's dofs i."""
        idx = self.leg_v_indices[side]
        if idx.size == 0:
            return a_des
        qi = idx + 1  # 1-DOF joints after the free flyer: q index = v index + 1
        e = q_des[qi] - q[qi]
        a = np.array(a_des, dtype=float, copy=True)
        a[idx] += (self.swing_kp - self._kp[idx]) * e + (self.swing_kd - self._kd[idx]) * (v_des[idx] - v[idx])
        return a

    def _lower_foot(self, side: Side, t: float, q_des, v_des):
        """q_des, v_des with the ``side`` foot lowered below its planned touch-down pose (late touch-down)."""
        since = self.tracker.late_since(side)
        p_td = self.plan.footsteps.foot_pose_at(side, t).position
        p, vel, _ = late_touchdown_target(p_td, t, since, self.late_descend_speed_mps, self.late_max_depth_m)
        dp = p - p_td
        if not np.any(dp) and not np.any(vel):
            return q_des, v_des
        m, d = self.model, self.data
        name = side.value
        fid = self._frame_ids[name]
        pin.computeJointJacobians(m, d, q_des)
        pin.updateFramePlacements(m, d)
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
        idx = self.leg_v_indices[name]
        Jl = J[:, idx]
        # the sole centre moves like the frame origin (no rotation asked): offset only changes J's linear rows slightly
        rhs_p = np.concatenate([dp, np.zeros(3)])
        rhs_v = np.concatenate([vel, np.zeros(3)])
        try:
            dq = np.linalg.solve(Jl, rhs_p)
            dv = np.linalg.solve(Jl, rhs_v)
        except np.linalg.LinAlgError:
            return q_des, v_des
        q_des = q_des.copy()
        v_des = v_des.copy()
        dq_full = np.zeros(m.nv)
        dq_full[idx] = dq
        q_des = pin.integrate(m, q_des, dq_full)
        v_des[idx] += dv
        return q_des, v_des

    def reset(self) -> None:
        """Forget the warm start and restart the support tracker of the current plan."""
        self.wbc.reset()
        if self.plan is not None:
            self.tracker = SupportTracker(self.plan.footsteps, early_touchdown_phase=self.early_touchdown_phase)

    # ------------------------------------------------------------------ outputs
    def references(self, t):
        """(nominal COM (3,), ZMP reference (2,), planned (left, right) contact) at t, for logs and plots."""
        s = self.last_sample if self.last_sample is not None and self.last_sample.t_s == t else self.plan.sample(t)
        planned = tuple(side in s.contacts for side in SIDES)
        return s.com, s.zmp[:2], planned

    @property
    def last_info(self):
        return self.wbc.last_info

    @property
    def contact_forces(self) -> np.ndarray:
        return self.wbc.contact_forces

    def foot_forces(self) -> dict:
        return self.wbc.foot_forces()

    @property
    def q_ddot(self) -> np.ndarray:
        return self.wbc.q_ddot


def _is_side(joint_name: str, side: str) -> bool:
    n = joint_name.lower()
    if side == "left":
        return bool(re.search(r"(^|_)l(eft)?_|left", n))
    return bool(re.search(r"(^|_)r(ight)?_|right", n))


__all__ = ["WalkingController"]
