"""`BalanceController`: standing balance on both feet (the paper's section 5 balance controller).

The ZMP plan is the infinite-horizon LQR of the COM-ZMP model (Q = gains.weights.com x I, R = 0: the robot's
`locoqp.robots.controllers.zmp_planner`) about the centre k of the support polygon measured at the first tick: x_bar = x - [k; 0], S the algebraic Riccati solution,
s1 = 0. The posture reference is the robot's nominal pose, moved horizontally with the feet (the
nominal pose stands at the origin; the robot may stand anywhere), with zero velocity and acceleration.
"""

from __future__ import annotations

import numpy as np

from .wbc_outputs import WbcOutputs
from .whole_body import FOOT_ORDER, ControllerError, WholeBodyController, _vec


class BalanceController(WbcOutputs):
    """Stand on both feet and recover from pushes without stepping.

    Args:
        robot: a `locoqp.robots.Robot`.
        zmp_target: the LQR's ZMP target k (2,) in W (m); default the support-polygon centre at the first tick.
        com_height: COM height (m) of the COM-ZMP model; default robot.com_height_m.
        q_reference: the posture reference (nq,), feet flat at the nominal stance; default robot.q_nominal.
        contact_velocity_gain: alpha (1/s) of the no-slip rows; 20 here (the whole-body QP's default is 5): a
            stiffer hold of the feet roughly doubles the sideways push a robot recovers from (measured by
            bench/bench_control.py: Talos 25 -> 35 N s, Atlas 29 -> 55 N s), at some cost from the back.
        **kwargs: weights and gains of `WholeBodyController`.

    ``tau = ctrl.step(t, q, v)``; ``ctrl.last_info`` for the tick's diagnostics.
    """

    def __init__(self, robot, *, zmp_target=None, com_height=None, q_reference=None, contact_velocity_gain=20.0,
                 **kwargs):
        self.robot = robot
        self.q_reference = robot.q_nominal.copy() if q_reference is None else _vec("q_reference", q_reference, robot.nq)
        self.wbc = WholeBodyController(robot, contact_velocity_gain=contact_velocity_gain, **kwargs)
        self.com_height_m = float(robot.com_height_m if com_height is None else com_height)
        from locoqp.robots.controllers import zmp_planner

        self.planner = zmp_planner(robot, self.com_height_m)
        self._fixed_target = None if zmp_target is None else _vec("zmp_target", zmp_target, 2)
        self.plan = None
        self.zmp_target = None
        self.q_des = None
        self.mask = self.wbc.contact_mask(FOOT_ORDER)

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

    def step(self, t, q, v) -> np.ndarray:
        """One tick: tau (nu,) for the measured state (q, v) (Pinocchio conventions)."""
        if self.plan is None:
            self._setup(_vec("q", q, self.robot.nq))
        return self.wbc.step(t, q, v, self.mask, self.plan, self.q_des)


__all__ = ["BalanceController", "ControllerError"]
