"""`BalanceController`: standing balance on both feet (the paper's section 5 balance controller).

The ZMP plan is the infinite-horizon LQR of the COM-ZMP model (Q = I, R = 0) about the centre k of the
support polygon measured at the first tick: x_bar = x - [k; 0], S the algebraic Riccati solution,
s1 = 0. The posture reference is the robot's nominal pose, moved horizontally with the feet (the
nominal pose stands at the origin; the robot may stand anywhere), with zero velocity and acceleration.

Measured contact (``step(t, q, v, contacts)`` with the tick's `locoqp.simulation.contacts.ContactReading`):

* a foot is a contact of the QP only while its measured normal force exceeds ``contact_threshold_N``
  (both feet when neither does: there is nothing better to push on);
* of a foot in contact, only the points that carry it get force (``ContactPointFilter``, one per foot, with
  hysteresis; all points when none is measured): a foot rolling about an edge of its sole (tipped by a push)
  has its centre of pressure kept on that edge instead of being asked for a moment it cannot take, which
  would push it further over. ``rolling`` says which feet carry on part of their points;
* ``slipping``: the feet in the QP whose active points slide (the QP's ``TickInfo.slip_mask``, horizontal
  speed above ``WholeBodyControllerParams.slip_speed_mps``).

Without ``contacts`` the controller treats both feet as flat on the ground (the paper's balance controller).
"""

from __future__ import annotations

import numpy as np

from locoqp import _control
from locoqp.planning import ZmpPlanner

from .wbc_outputs import WbcOutputs
from .whole_body import FOOT_ORDER, ControllerError, WholeBodyController, _vec


class BalanceController(WbcOutputs):
    """Stand on both feet and recover from pushes without stepping.

    Args:
        robot: a `locoqp.robots.Robot`.
        zmp_target: the LQR's ZMP target k (2,) in W (m); default the support-polygon centre at the first tick.
        com_height: COM height (m) of the COM-ZMP model; default robot.com_height_m.
        contact_velocity_gain: alpha (1/s) of the no-slip rows; 20 here (the whole-body default is 5): a
            stiffer hold of the feet roughly doubles the sideways push a robot recovers from (measured by
            bench/bench_control.py: Talos 25 -> 35 N s, Atlas 29 -> 55 N s), at some cost from the back.
        contact_threshold_N: measured normal force above which a foot is a contact (default 3 % of the weight).
        point_on_N, point_off_N, point_hold_ticks: hysteresis of the per-point filters (a point carries from
            point_on_N up, and stops after point_hold_ticks ticks below point_off_N).
        **kwargs: weights and gains of `WholeBodyController`.

    ``tau = ctrl.step(t, q, v)`` or ``ctrl.step(t, q, v, contacts)`` (see the module doc); ``ctrl.last_info``
    for the tick's diagnostics.
    """

    def __init__(self, robot, *, zmp_target=None, com_height=None, contact_velocity_gain=20.0,
                 contact_threshold_N=None, point_on_N=1.0, point_off_N=0.1, point_hold_ticks=5, **kwargs):
        self.robot = robot
        self.wbc = WholeBodyController(robot, contact_velocity_gain=contact_velocity_gain, **kwargs)
        self.com_height_m = float(robot.com_height_m if com_height is None else com_height)
        self.planner = ZmpPlanner(com_height=self.com_height_m)
        self._fixed_target = None if zmp_target is None else _vec("zmp_target", zmp_target, 2)
        self.plan = None
        self.zmp_target = None
        self.q_des = None
        self.mask = self.wbc.contact_mask(FOOT_ORDER)
        self._both = self.mask
        weight_N = float(robot.mass_kg) * 9.81
        self.contact_threshold_N = 0.03 * weight_N if contact_threshold_N is None else float(contact_threshold_N)
        try:
            self._filters = [_control.ContactPointFilter(len(robot.feet[s].contact_points_F), float(point_on_N),
                                                         float(point_off_N), int(point_hold_ticks)) for s in FOOT_ORDER]
        except ValueError as e:
            raise ControllerError(str(e)) from None
        self._point_masks = [f.all_points for f in self._filters]
        self.rolling = (False, False)  # (left, right): the foot carries on part of its points (last tick)

    @property
    def slipping(self) -> tuple:
        """(left, right): the foot is in the QP and its active points slide (the last tick's slip_mask)."""
        info = self.wbc.last_info
        m = 0 if info is None else info.slip_mask
        return bool(m & 1), bool(m & 2)

    def _use_contacts(self, contacts) -> None:
        """Contact and point masks of the QP from the tick's measured contacts (see the module doc)."""
        fn = contacts.fn_feet_N
        mask = sum(1 << k for k in range(2) if fn[k] > self.contact_threshold_N)
        self.mask = mask or self._both
        core = self.wbc.core
        rolling = []
        for k, f in enumerate(self._filters):
            pts = f.update(contacts.fn_points_N[k]) or f.all_points
            rolling.append(f.rolling)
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
        self.q_des = self.robot.q_nominal.copy()
        self.q_des[:2] += centre - centre_nominal

    def step(self, t, q, v, contacts=None) -> np.ndarray:
        """One tick: tau (nu,) for the measured state (q, v) (Pinocchio conventions) and, if given, the tick's
        measured contacts (a `ContactReading`: see the module doc)."""
        if self.plan is None:
            self._setup(_vec("q", q, self.robot.nq))
        if contacts is not None:
            self._use_contacts(contacts)
        return self.wbc.step(t, q, v, self.mask, self.plan, self.q_des)


__all__ = ["BalanceController", "ControllerError"]
