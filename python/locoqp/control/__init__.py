"""Control: the whole-body QP of Kuindersma, Permenter and Tedrake (ICRA 2014), one solve per tick.

* :class:`WholeBodyController`: the QP controller (C++ core ``locoqp._control`` on Pinocchio, solved by
  locoqp's own warm-started active-set solver) for any contact set, ZMP plan and posture reference.
* :class:`BalanceController`: standing balance: the infinite-horizon ZMP LQR about the support-polygon
  centre, both feet in contact, the robot's nominal pose as the posture reference.
* :class:`WalkingController`: walking along a ``locoqp.planning.WalkingPlan`` (support state from the plan
  and measured contact, swing feet tracked in the world frame, posture from the plan's IK).
* :class:`ComOffsetEstimator`: the offset of the true COM from the model's (an unmodeled payload), from the
  angular momentum rate the QP did not plan; `WalkingController` compensates it by default.

    >>> from locoqp.robots import Robot
    >>> from locoqp.control import BalanceController
    >>> robot = Robot.load("talos")
    >>> ctrl = BalanceController(robot)
    >>> tau = ctrl.step(t, q, v)          # q, v in Pinocchio's conventions
    >>> ctrl.last_info.qp_path            # 'WarmStart', 'ActiveSet' or 'Fallback'
"""

from .balance import BalanceController
from .com_offset import ComOffsetEstimator
from .walking import WalkingController
from .whole_body import ControllerError, TickInfo, WholeBodyController

__all__ = ["WholeBodyController", "BalanceController", "WalkingController", "ComOffsetEstimator", "TickInfo",
           "ControllerError"]
