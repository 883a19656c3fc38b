"""Planning: footsteps -> ZMP reference -> ZMP LQR plan (the paper's low-dimensional layer).

* :mod:`locoqp.planning.zmp_reference`: footsteps and support timings -> piecewise-linear ZMP knots.
* :mod:`locoqp.planning.zmp`: :class:`ZmpPlanner` (LQR / time-varying LQR on the COM-ZMP model) and
  the resulting :class:`ZmpPlan`.
"""

from locoqp.planning.zmp import ZmpPlan, ZmpPlanner, ZmpPlanningError
from locoqp.planning.zmp_reference import (
    ZmpReference,
    zmp_reference_from_footstep_plan,
    zmp_reference_from_footsteps,
    zmp_reference_from_support_points,
)

__all__ = [
    "ZmpPlan",
    "ZmpPlanner",
    "ZmpPlanningError",
    "ZmpReference",
    "zmp_reference_from_footstep_plan",
    "zmp_reference_from_footsteps",
    "zmp_reference_from_support_points",
]
