"""`WalkingController`: closed-loop walking with the whole-body QP along a `WalkingPlan`.

The walking tick runs in C++ (``locoqp._control.WalkingControllerCore``, see
cpp/include/locoqp/control/walking_controller.hpp, where the maths is documented): per tick at time t on the
plan's clock, with the measured state and foot contact,

1. the plan's sample table (``WalkingPlan.tick_table``, copied into C++ at :meth:`WalkingController.set_plan`):
   planned contacts, the step in flight, the toe-off side and the posture reference q_des, v_des, a_des
   (the plan's IK table, 100 Hz, Hermite-interpolated);
2. the support tracker (the rule of `locoqp.planning.support`): a foot enters the QP only when the plan (with
   early touch-downs) and the measured contact agree;
3. toe-off contact-point masks (only the toe points of a trailing foot whose heel is up);
4. a free foot (swinging, or late / lost contact: its planned pose, lowered while it is late) follows a
   task-space PD of its sole, solved for that leg's joints (``SwingFootTask``, swing_foot_task.hpp);
5. the whole-body QP (``WholeBodyController``), which samples the ZMP plan's LQR terms itself; the leg joints
   get a larger posture weight than the upper body (``leg_weight``);
6. the COM-offset estimate (`locoqp.control.com_offset`) for the next tick's COM-ZMP cost.

This class builds the controller (weights, gains, swing tasks: not on the tick) and forwards the tick to C++:
no Python runs between the state in and the torques out, and nothing allocates but the returned array.

Re-planning: :meth:`WalkingController.set_plan` (a new `WalkingPlan`) restarts the support tracker and the
solver's warm start; :meth:`WalkingController.plan_to_goal` plans from the measured feet and COM state.

Push recovery by stepping: :meth:`WalkingController.enable_stepping` gives the C++ tick a ``RecoveryPlanner``
(cpp/include/locoqp/control/recovery_planner.hpp, the capture-point maths in
cpp/include/locoqp/planning/capture_point_stepper.hpp): when the capture point leaves the region the feet hold,
the tick re-plans a recovery step in C++ and follows it; :meth:`WalkingController.stand` follows a plan with no
step (built in C++) so that a standing robot steps when pushed.

Frames and conventions: world frame W; q, v in Pinocchio's conventions (base quaternion x, y, z, w;
base twist in the base frame); tau in ``robot.actuated_joint_names`` order.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin

import locoqp.solver  # noqa: F401  (import _solver before _control: see the report on ControllerQpSettings)
from locoqp import _control, _planning
from locoqp.planning import FootstepPlanner, PostureIk, StepLimits, WalkingPlan
from locoqp.planning.support import FootMode, SupportState
from locoqp.robots.references import zmp_planner
from locoqp.vocabulary import SIDES, FootPose, Side

from .com_offset import ComOffsetEstimator
from .wbc_outputs import WbcOutputs
from .whole_body import ControllerError, WholeBodyController, _vec

# the C++ controller's events as the texts of WalkingController.events ({side}: "left" / "right")
_EVENT_TEXT = {"early_touchdown": "early_touchdown:{side}", "late_touchdown": "late_touchdown:{side}",
               "touchdown_after_late": "touchdown_after_late:{side}", "lost_contact": "lost_contact:{side}",
               "toe_off_begins": "{side} heel lifts (toe-off)", "toe_off_ends": "{side} toe-off ends", "replan": "replan"}
SINGULAR_DAMPING = 0.05  # swing leg: extra damping at a singular leg (units of J)
SINGULAR_THRESHOLD = 0.05  # below this smallest singular value of the leg Jacobian


class WalkingController(WbcOutputs):
    """Walk along a `locoqp.planning.WalkingPlan` with the whole-body QP (see the module doc).

    Args:
        robot: a `locoqp.robots.Robot`.
        plan: the `WalkingPlan` to follow (may be set later with :meth:`set_plan`).
        leg_weight: posture weight w of the leg joints (default the robot's gains.weights["swing"]).
        leg_kp, leg_kd: posture PD gains of the leg joints (1/s^2, 1/s; default the robot's posture gains).
        swing_kp, swing_kd: task-space PD of a free foot (1/s^2, 1/s; default robot.gains.swing_kp / swing_kd).
        swing_damping: least damping lambda of the leg's damped least-squares inverse.
        swing_singular_damping, swing_singular_threshold: extra damping reached at a singular leg, and the
            smallest singular value of the leg Jacobian below which it sets in (see swing_foot_task.hpp: a leg
            stretched to reach down a step is nearly singular).
        swing_max_acceleration_mps2: bound on the PD part of a free foot's linear acceleration (m/s^2).
        early_touchdown_phase: swing phase after which measured contact is a touch-down (SupportTracker).
        point_on_N, point_off_N, point_hold_ticks: hysteresis of the feet's contact-point filters (a point carries
            from point_on_N up and stops after point_hold_ticks ticks below point_off_N; support_tracker.hpp).
        late_descend_speed_mps, late_max_depth_m: descent of a late foot below its planned pose.
        landing_min_points, landing_max_wait_s: with point forces (``step(..., fn_points_N=...)``), a landing foot
            enters the QP once this many of its points carry it, or this long (s) after its planned touch-down
            (0 points: at its first measured contact; walking_controller.hpp).
        mask_carrying_points: with point forces, give force only to the points that carry a foot (False: to all).
        hold_contact_on_points: with point forces, a landed foot stays in contact while any of its points carries.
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
                 late_max_depth_m: float = 0.05, com_offset_estimator="auto", point_on_N: float = 1.0,
                 point_off_N: float = 0.1, point_hold_ticks: int = 5, landing_min_points: int = 3,
                 landing_max_wait_s: float = 0.1, mask_carrying_points: bool = True,
                 hold_contact_on_points: bool = True, **wbc_kwargs):
        self.robot = robot
        self.wbc = WholeBodyController(robot, **wbc_kwargs)
        core = self.wbc.core
        p = core.params
        # the legs are the joints on the tree path from the root to each foot frame (robot.leg_v_indices)
        self.leg_v_indices = robot.leg_v_indices()
        leg = np.zeros(robot.model.nv - 6, dtype=bool)
        for idx in self.leg_v_indices.values():
            leg[np.asarray(idx, dtype=int) - 6] = True
        w = np.array(p.posture_weight)
        w[6:][leg] = float(robot.gains.weights["swing"] if leg_weight is None else leg_weight)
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
        self.model = robot.model
        self.data = self.model.createData()
        self._frame_ids = {s: self.model.getFrameId(robot.feet[s].frame) for s in ("left", "right")}
        self._sole_offset = {s: np.asarray(robot.feet[s].sole_center_F, dtype=float) for s in ("left", "right")}
        # the swing-foot task-space PD runs in C++ on the controller's own kinematics of the tick (see
        # swing_foot_task.hpp); a leg without six joints gets none (its foot then follows the posture table)
        self._swing_bodies = {}
        for body, side in enumerate(SIDES):  # contact body 0: left foot, 1: right foot (WholeBodyController)
            idx = self.leg_v_indices[side.value]
            if idx.size != 6:
                warnings.warn(f"{robot.name}: the {side.value} leg has {idx.size} joints from the root to its foot, "
                              "not 6: its free foot follows the posture table without the swing-foot task",
                              stacklevel=2)
                continue
            task = _control.SwingFootTask(self.wbc.model, body, self._sole_offset[side.value],
                                          [int(i) for i in idx], self._swing_params)
            core.set_swing_foot_task(task)
            self._swing_bodies[side] = body
        wp = _control.WalkingControllerParams()
        wp.early_touchdown_phase = float(early_touchdown_phase)
        wp.late_descend_speed_mps = float(late_descend_speed_mps)
        wp.late_max_depth_m = float(late_max_depth_m)
        wp.landing_min_points = int(landing_min_points)
        wp.landing_max_wait_s = float(landing_max_wait_s)
        wp.mask_carrying_points = bool(mask_carrying_points)
        wp.hold_contact_on_points = bool(hold_contact_on_points)
        if isinstance(com_offset_estimator, str) and com_offset_estimator == "auto":
            com_offset_estimator = ComOffsetEstimator(float(pin.computeTotalMass(robot.model))
                                                      * float(-robot.model.gravity.linear[2]))
        if com_offset_estimator is not None and not isinstance(com_offset_estimator, ComOffsetEstimator):
            raise ControllerError(f"com_offset_estimator: expected a ComOffsetEstimator, 'auto' or None, "
                                  f"got {com_offset_estimator!r}")
        wp.estimate_com_offset = com_offset_estimator is not None
        if com_offset_estimator is not None:  # its settings; the estimate itself lives in the C++ controller
            wp.com_offset_weight_N = com_offset_estimator.weight_N
            wp.com_offset_time_constant_s = com_offset_estimator.time_constant_s
            wp.com_offset_max_m = com_offset_estimator.max_offset_m
        try:
            self._core = _control.WalkingControllerCore(core, wp)
        except ValueError as e:
            raise ControllerError(str(e)) from None
        self._params = wp
        try:
            self._core.set_point_filter(float(point_on_N), float(point_off_N), int(point_hold_ticks))
        except ValueError as e:
            raise ControllerError(str(e)) from None
        self._step_measured = self._core.step
        self._step_open_loop = self._core.step_open_loop
        self.plan = None
        self._events: list = []
        self._events_read = 0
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
        """Follow ``plan`` from now on (its clock is the controller's t): its sample table goes to the C++
        controller, which restarts the support tracker and the solver's warm start (a re-plan is logged)."""
        try:
            table = plan.tick_table()
            self._core.set_plan(table)
        except ValueError as e:
            raise ControllerError(f"set_plan: {e}") from None
        self.plan = plan

    @property
    def core(self):
        """The C++ walking controller (``locoqp._control.WalkingControllerCore``)."""
        return self._core

    @property
    def replans(self) -> int:
        """Plans handed over after the first one."""
        return self._core.replans

    @property
    def events(self) -> list:
        """(t, text) of the support events, toe-offs and re-plans so far (from the C++ controller's ring)."""
        n = self._core.num_events
        if n != self._events_read:
            for t, kind, side in self._core.events_since(self._events_read):
                self._events.append((t, _EVENT_TEXT[kind].format(side=SIDES[side].value if side >= 0 else "")))
            self._events_read = n
        return self._events

    @property
    def com_offset_estimator(self):
        """The COM-offset estimate of the C++ controller (offset_xy_m, offset_H_m, saturated, samples, reset());
        None when the controller was built without one."""
        return self._core.com_offset_estimator if self._params.estimate_com_offset else None

    early_touchdown_phase = property(lambda self: self._params.early_touchdown_phase)
    late_descend_speed_mps = property(lambda self: self._params.late_descend_speed_mps)
    late_max_depth_m = property(lambda self: self._params.late_max_depth_m)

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

    def plan_to_goal(self, goal, q, v, t_s: float, height_fn=None, close_wide_stance: bool | None = None, **kwargs):
        """Plan from the measured feet and COM state at (q, v, t_s) to ``goal = (x, y, yaw)``, and follow it.
        close_wide_stance: of ``FootstepPlanner.plan_to_goal``; kwargs go to ``WalkingPlan.build``. Returns the plan."""
        q = _vec("q", q, self.robot.nq)
        v = _vec("v", v, self.robot.nv)
        left, right = self.measured_feet(q)
        limits = kwargs.pop("limits", None) or StepLimits.from_robot(self.robot)
        fp = FootstepPlanner(limits, height_fn).plan_to_goal(left, right, goal, t_start_s=float(t_s),
                                                                 close_wide_stance=close_wide_stance)
        h = kwargs.pop("com_height_m", self.robot.walking_com_height_m)
        kwargs.setdefault("zmp_planner", zmp_planner(self.robot, h))
        plan = WalkingPlan.build(fp, kwargs.pop("ik", None) or PostureIk.from_robot(self.robot), com_height_m=h,
                                 height_fn=height_fn, x0=self.com_state(q, v), q_init=q, **kwargs)
        self.set_plan(plan)
        return plan

    def com_state(self, q, v) -> np.ndarray:
        """[c_x, c_y, c_dot_x, c_dot_y] (W, m, m/s) at (q, v): the ZMP plan's initial state for a re-plan."""
        pin.centerOfMass(self.model, self.data, q, v)
        c, cd = self.data.com[0], self.data.vcom[0]
        return np.array([c[0], c[1], cd[0], cd[1]])

    # ------------------------------------------------------------------ stepping
    def enable_stepping(self, com_height_m: float | None = None, q_hold=None, **overrides):
        """Recover from pushes by stepping (see the module doc). com_height_m: the LIP height above the ground
        (default the robot's walking COM height); q_hold: the posture held during a recovery (default the robot's
        walking posture); overrides: fields of `recovery_planner_params`. Returns the C++ ``RecoveryPlanner``."""
        h = float(self.robot.walking_com_height_m if com_height_m is None else com_height_m)
        q_hold = self.robot.walking_posture if q_hold is None else q_hold
        params = recovery_planner_params(self.robot, h, **overrides)
        try:
            planner = _control.RecoveryPlanner(self.wbc.model, [self._sole_offset["left"], self._sole_offset["right"]],
                                               _vec("q_hold", q_hold, self.robot.nq), params)
        except ValueError as e:
            raise ControllerError(str(e)) from None
        self._core.set_recovery_planner(planner)
        self.recovery_planner = planner
        return planner

    def stand(self, q, zmp_target_W, t_s: float = 0.0) -> None:
        """Follow a plan with no step from t_s: balance about zmp_target_W (x, y in W, m) with the feet where they
        are at q (built in C++ by the recovery planner: call `enable_stepping` first)."""
        planner = getattr(self, "recovery_planner", None)
        if planner is None:
            raise ControllerError("WalkingController.stand: call enable_stepping first")
        try:
            self._core.set_plan(planner.stand_plan(float(t_s), np.asarray(zmp_target_W, dtype=float)[:2],
                                                   _vec("q", q, self.robot.nq)))
        except ValueError as e:
            raise ControllerError(f"stand: {e}") from None
        self.plan = None

    @property
    def plan_is_recovery(self) -> bool:
        """The tick follows a recovery plan it made itself (not the last `set_plan`)."""
        return self._core.plan_is_recovery

    @property
    def recoveries(self) -> int:
        """Recovery steps re-planned by the tick so far."""
        return self._core.recoveries

    @property
    def fall_predicted_at_s(self) -> float | None:
        """First time (s) the capture point was beyond every reachable step; None if never."""
        t = self._core.fall_predicted_at_s
        return None if t != t else float(t)

    # ------------------------------------------------------------------ ticks
    def step(self, t, q, v, measured_contact=None, fn_points_N=None) -> np.ndarray:
        """One control tick at time t (s, the plan's clock); returns tau (nu,).

        measured_contact: {"left": bool, "right": bool} from the robot's contact sensing (None: as planned).
        fn_points_N: the measured normal force of each contact point (2, K) N (a
        `locoqp.simulation.contacts.ContactReading`'s ``fn_points_N``), with measured_contact: only the points that
        carry a foot get force in the QP (a foot rolling on an edge is not pushed through it; see
        support_tracker.hpp). q and v go to C++ without a copy when they are contiguous float64 arrays; anything
        else is converted (and bad input named) on a slower path."""
        try:
            if measured_contact is None:
                return self._step_open_loop(t, q, v)
            if fn_points_N is not None:
                return self._core.step_points(t, q, v, measured_contact["left"], measured_contact["right"],
                                              fn_points_N.reshape(-1))
            return self._step_measured(t, q, v, measured_contact["left"], measured_contact["right"])
        except (TypeError, ValueError):
            contacts = None if measured_contact is None else (measured_contact["left"], measured_contact["right"])
            return self._checked_step(t, q, v, contacts)

    def step_contacts(self, t, q, v, left_contact: bool, right_contact: bool) -> np.ndarray:
        """`step` with the measured contact as two booleans (no dictionary)."""
        try:
            return self._step_measured(t, q, v, left_contact, right_contact)
        except (TypeError, ValueError):
            return self._checked_step(t, q, v, (left_contact, right_contact))

    def _checked_step(self, t, q, v, contacts) -> np.ndarray:
        """The tick after the fast call refused its arguments: convert them, or raise ControllerError naming them."""
        if self.plan is None:
            raise ControllerError("WalkingController.step: no plan (give one to the constructor or set_plan)")
        q = _vec("q", q, self.robot.nq)
        v = _vec("v", v, self.robot.nv)
        try:
            if contacts is None:
                return self._step_open_loop(float(t), q, v)
            return self._step_measured(float(t), q, v, bool(contacts[0]), bool(contacts[1]))
        except (TypeError, ValueError) as e:
            raise ControllerError(str(e)) from None

    @property
    def report(self):
        """The last tick's ``locoqp._control.WalkingTickReport``: step in flight, masks, foot modes, the QP's
        torque excess before the clamp (torque_excess_Nm), times."""
        return self._core.report

    @property
    def support_state(self) -> SupportState | None:
        """The last tick's support state (modes, feet in the QP), as `locoqp.planning.support.SupportState`."""
        r = self._core.report
        if self.plan is None or r.t_s != r.t_s:
            return None
        modes = {side: FootMode(m) for side, m in zip(SIDES, r.modes)}
        return SupportState(r.t_s, modes, tuple(s for j, s in enumerate(SIDES) if r.active_mask >> j & 1))

    @property
    def last_sample(self):
        """The plan's sample at the last tick's time (computed in Python on request: for logs and tests)."""
        return self.plan.sample(self._core.report.t_s) if self.plan is not None else None

    def reset(self) -> None:
        """Forget the warm start and restart the support tracker of the current plan. The COM offset estimate
        is kept (a load stays where it is; ``com_offset_estimator.reset()`` forgets it)."""
        self._core.reset()

    # ------------------------------------------------------------------ outputs
    def references(self, t):
        """(nominal COM (3,), ZMP reference (2,), planned (left, right) contact) at t, for logs and plots
        (computed by the C++ controller from the plan's table)."""
        com, zmp, mask = self._core.references(float(t))
        return com, zmp[:2], (bool(mask & 1), bool(mask & 2))


class SteppingOutputs:
    """Mixin of an adapter that holds a `WalkingController` as ``self.ctrl``: its push-recovery outputs."""

    recoveries = property(lambda self: self.ctrl.recoveries, doc="Recovery steps re-planned on the tick.")
    fall_predicted_at_s = property(lambda self: self.ctrl.fall_predicted_at_s,
                                   doc="First time (s) the capture point was beyond every reachable step; None if never.")


RECOVERY_ABDUCTION_FRACTION = 0.6  # of the hip roll range a recovery step may use in each leg


def recovery_step_width_m(robot, abduction_fraction: float = RECOVERY_ABDUCTION_FRACTION) -> float:
    """The widest lateral recovery step (m, between the sole centres) that the hips' abduction allows: both legs
    rolled out by alpha = abduction_fraction x the hip roll joint's smaller limit |q|, each sole then moving out by
    h sin(alpha), h the hip roll joint's height above the soles in the nominal posture:
        w_max = |y_L - y_R| + 2 h sin(alpha)          (sole centres' lateral distance at the nominal posture).
    The hip roll joint of a leg is its joint whose axis is closest to the forward (x) axis at the nominal posture,
    the first such in the chain (the hip's). The rest of the range is left to the balance at touch-down."""

    m = robot.model
    d = m.createData()
    q = robot.q_nominal
    pin.computeJointJacobians(m, d, q)
    pin.framesForwardKinematics(m, d, q)
    soles = robot.contact_points_world(q)
    c = {side: np.mean(np.asarray(soles[side]), axis=0) for side in ("left", "right")}
    reach = []
    for side in ("left", "right"):
        best = None
        for name in robot.leg_joints[side]:
            j = m.getJointId(name)
            jm = m.joints[j]
            if jm.nv != 1:
                continue
            axis = pin.getJointJacobian(m, d, j, pin.ReferenceFrame.WORLD)[3:, jm.idx_v]
            score = abs(axis[0]) / max(np.linalg.norm(axis), 1e-12)
            if best is None or score > best[0] + 1e-6:
                best = (score, j)
        j = best[1]
        iq = m.joints[j].idx_q
        alpha = abduction_fraction * min(abs(m.lowerPositionLimit[iq]), abs(m.upperPositionLimit[iq]))
        h = float(d.oMi[j].translation[2] - c[side][2])
        reach.append(h * math.sin(alpha))
    return float(abs(c["left"][1] - c["right"][1]) + sum(reach))


def recovery_planner_params(robot, com_height_m: float, **overrides):
    """``locoqp._control.RecoveryPlannerParams`` of a robot: the step limits of `StepLimits.from_robot` (length,
    the sole rectangle; backwards as far as forwards; as wide as `recovery_step_width_m`; from a walk at most the [walking] max_recovery_step_width, its steps after the first at most max_follow_up_recovery_step_width), the LIP at com_height_m, the ZMP LQR's Q = gains.weights.com x I. overrides:
    fields of the params or of their ``stepper`` (CapturePointStepperParams), by name."""
    L = StepLimits.from_robot(robot)
    sp = _planning.CapturePointStepperParams()
    sp.gravity_mps2 = float(-robot.model.gravity.linear[2])
    sp.com_height_m = float(com_height_m)
    sp.max_step_length_m = float(L.max_step_length_m)
    # a recovery step may go back as far as forward (the walking limit on stepping back is a gait choice)
    sp.max_step_back_m = float(max(L.max_step_back_m, L.max_step_length_m))
    sp.min_step_width_m = float(L.min_step_width_m)
    # a recovery step may go as wide as the hips' abduction allows (the walking limit is a gait choice)
    sp.max_step_width_m = float(max(L.max_step_width_m, recovery_step_width_m(robot)))
    sp.max_step_reach_m = float(math.hypot(L.max_step_length_m, sp.max_step_width_m))
    poly = np.asarray(L.foot_polygon, dtype=float)
    sp.foot_half_length_m = float(0.5 * np.ptp(poly[:, 0]))
    sp.foot_half_width_m = float(0.5 * np.ptp(poly[:, 1]))
    rp = _control.RecoveryPlannerParams()
    rp.apex_height_m = float(L.swing_height_m)
    # a recovery step from a walk: the robot's [walking] max_recovery_step_width (None: no narrower than the above)
    rp.walking_max_step_width_m = float(robot.walking.max_recovery_step_width or 0.0)
    rp.walking_follow_up_max_step_width_m = float(robot.walking.max_follow_up_recovery_step_width or 0.0)
    rp.Q = float(robot.gains.weights["com"]) * np.eye(2)
    for name, value in overrides.items():
        target = sp if hasattr(sp, name) else rp if hasattr(rp, name) else None
        if target is None:
            raise ControllerError(f"recovery planner: unknown setting {name!r}")
        setattr(target, name, value)
    rp.stepper = sp
    try:
        rp.validate()
    except ValueError as e:
        raise ControllerError(str(e)) from None
    return rp


__all__ = ["SteppingOutputs", "WalkingController", "recovery_planner_params", "recovery_step_width_m"]
