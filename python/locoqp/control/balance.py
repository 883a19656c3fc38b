"""`BalanceController`: standing balance on both feet (the paper's section 5 balance controller).

The ZMP plan is the infinite-horizon LQR of the COM-ZMP model (Q = gains.weights.com x I, R = 0: the robot's
`locoqp.robots.references.zmp_planner`) about the centre k of the support polygon measured at the first tick: x_bar = x - [k; 0], S the algebraic Riccati solution,
s1 = 0. The posture reference is the robot's nominal pose, moved horizontally with the feet (the
nominal pose stands at the origin; the robot may stand anywhere), with zero velocity and acceleration.

Measured contact (``step(t, q, v, contacts)`` with the tick's `locoqp.simulation.contacts.ContactReading`):

* both feet stay contacts of the QP (a standing foot has no landing task: one dropped when a push unloads it
  stayed in the air, and the robot ended on one leg);
* of a foot in contact that is rolling, only the points that carry it get force (``ContactPointFilter``, one
  per foot, with hysteresis): a foot rolling about an edge of its sole (tipped by a push) has its centre of
  pressure kept on that edge instead of being asked for a moment it cannot take, which would push it further
  over. Rolling: the foot carries on part of its points and its set of carrying points changed within the last
  ``roll_hold_s``. A foot that has come to rest on part of its points gets all of them again, so that the QP
  presses the lifted ones down and the sole ends flat (a point given no force is never pressed down: with the
  mask kept, a standing foot stayed on three corners). ``rolling`` says which feet are masked;
* ``slipping``: the feet in the QP whose active points slide (the QP's ``TickInfo.slip_mask``, horizontal
  speed above ``WholeBodyControllerParams.slip_speed_mps``).

Without ``contacts`` the controller treats both feet as flat on the ground (the paper's balance controller).
"""

from __future__ import annotations

import numpy as np

from locoqp import _control
from locoqp.robots.references import zmp_planner

from .wbc_outputs import WbcOutputs
from .whole_body import FOOT_ORDER, ControllerError, WholeBodyController, _vec


class BalanceController(WbcOutputs):
    """Stand on both feet and recover from pushes without stepping.

    Args:
        robot: a `locoqp.robots.Robot`.
        zmp_target: the LQR's ZMP target k (2,) in W (m); default the support-polygon centre at the first tick.
        com_height: COM height (m) of the COM-ZMP model; default robot.com_height_m.
        q_reference: the posture reference (nq,), feet flat at the nominal stance; default robot.q_nominal.
        contact_velocity_gain: alpha (1/s) of the no-slip rows; default the robot's
            gains.balance_contact_velocity_gain (Talos 20, walking's 5: a stiffer hold of the feet roughly doubles
            the sideways push a robot recovers from, measured by bench/bench_control.py: Talos 25 -> 35 N s, Atlas
            29 -> 55 N s, at some cost from the back).
        point_on_N, point_off_N, point_hold_ticks: hysteresis of the per-point filters (a point carries from
            point_on_N up, and stops after point_hold_ticks ticks below point_off_N).
        roll_hold_s: how long after its last change a partial set of carrying points still masks a foot (s).
        **kwargs: weights and gains of `WholeBodyController`.

    ``tau = ctrl.step(t, q, v)`` or ``ctrl.step(t, q, v, contacts)`` (see the module doc); ``ctrl.last_info``
    for the tick's diagnostics.
    """

    def __init__(self, robot, *, zmp_target=None, com_height=None, q_reference=None, contact_velocity_gain=None,
                 point_on_N=1.0, point_off_N=0.1, point_hold_ticks=5, roll_hold_s=0.3,
                 **kwargs):
        self.robot = robot
        self.q_reference = robot.q_nominal.copy() if q_reference is None else _vec("q_reference", q_reference, robot.nq)
        alpha = robot.gains.balance_contact_velocity_gain if contact_velocity_gain is None else contact_velocity_gain
        self.wbc = WholeBodyController(robot, contact_velocity_gain=alpha, **kwargs)
        self.com_height_m = float(robot.com_height_m if com_height is None else com_height)
        self.planner = zmp_planner(robot, self.com_height_m)
        self._fixed_target = None if zmp_target is None else _vec("zmp_target", zmp_target, 2)
        self.plan = None
        self.zmp_target = None
        self.q_des = None
        self.mask = self.wbc.contact_mask(FOOT_ORDER)
        try:
            self._filters = [_control.ContactPointFilter(len(robot.feet[s].contact_points_F), float(point_on_N),
                                                         float(point_off_N), int(point_hold_ticks)) for s in FOOT_ORDER]
        except ValueError as e:
            raise ControllerError(str(e)) from None
        self._point_masks = [f.all_points for f in self._filters]
        self.roll_hold_s = float(roll_hold_s)
        if not (self.roll_hold_s >= 0.0 and np.isfinite(self.roll_hold_s)):
            raise ControllerError(f"roll_hold_s: expected a finite number >= 0 (s), got {roll_hold_s!r}")
        self._carrying = [f.all_points for f in self._filters]
        self._changed_s = [-np.inf, -np.inf]  # when each foot's set of carrying points last changed
        self.rolling = (False, False)  # (left, right): the foot carries on part of its points (last tick)

    @property
    def slipping(self) -> tuple:
        """(left, right): the foot is in the QP and its active points slide (the last tick's slip_mask)."""
        info = self.wbc.last_info
        m = 0 if info is None else info.slip_mask
        return bool(m & 1), bool(m & 2)

    def _use_contacts(self, t, contacts) -> None:
        """Contact and point masks of the QP from the tick's measured contacts (see the module doc)."""
        core = self.wbc.core
        rolling = []
        for k, f in enumerate(self._filters):
            carrying = f.update(contacts.fn_points_N[k])
            if carrying != self._carrying[k]:
                self._carrying[k] = carrying
                self._changed_s[k] = t
            roll = f.rolling and t - self._changed_s[k] <= self.roll_hold_s
            pts = carrying if roll else f.all_points
            rolling.append(roll)
            if pts != self._point_masks[k]:
                core.set_contact_point_mask(k, pts)
                self._point_masks[k] = pts
        self.rolling = tuple(rolling)

    def reset(self, q=None) -> None:
        """Forget the warm start; the next step re-measures the support polygon (or uses q now)."""
        self.wbc.reset()
        self.plan = None
        if q is not None:
            self._setup(_vec("q", q, self.robot.nq))

    def _setup(self, q):
        pts = self.robot.contact_points_world(q)
        centre = np.vstack([pts[s] for s in FOOT_ORDER])[:, :2].mean(axis=0)
        nominal = self.robot.contact_points_world(self.robot.q_nominal)
        centre_nominal = np.vstack([nominal[s] for s in FOOT_ORDER])[:, :2].mean(axis=0)
        self.zmp_target = centre if self._fixed_target is None else self._fixed_target
        self.plan = self.planner.balance(self.zmp_target)
        self.q_des = self.q_reference.copy()
        self.q_des[:2] += centre - centre_nominal

    def prepare(self, q) -> None:
        """What the first step does before its QP, if not done yet: the ZMP target, plan and posture from q."""
        if self.plan is None:
            self._setup(_vec("q", q, self.robot.nq))

    def step(self, t, q, v, contacts=None) -> np.ndarray:
        """One tick: tau (nu,) for the measured state (q, v) (Pinocchio conventions) and, if given, the tick's
        measured contacts (a `ContactReading`: see the module doc)."""
        self.prepare(q)
        if contacts is not None:
            self._use_contacts(float(t), contacts)
        return self.wbc.step(t, q, v, self.mask, self.plan, self.q_des)


__all__ = ["BalanceController", "ControllerError"]
