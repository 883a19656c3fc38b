"""Planning: footsteps -> ZMP reference -> ZMP LQR plan (the paper's low-dimensional layer).

* :mod:`locoqp.planning.footsteps`: :class:`FootstepPlanner` (goal pose, velocity command or explicit
  steps; per-robot limits; terrain-aware footholds).
* :mod:`locoqp.planning.zmp_reference`: footsteps and support timings -> piecewise-linear ZMP knots.
* :mod:`locoqp.planning.zmp`: :class:`ZmpPlanner` (LQR / time-varying LQR on the COM-ZMP model) and
  the resulting :class:`ZmpPlan` (C++ core: ``locoqp._planning``).
* :mod:`locoqp.planning.swing`, :mod:`locoqp.planning.support`: swing-foot trajectories; which feet are in
  the QP (plan and measured contact).
* :mod:`locoqp.planning.toe_off`: the trailing foot's heel lift about its toe line when climbing.
* :mod:`locoqp.planning.posture_ik`: the desired posture q_des by inverse kinematics (QPs solved by
  locoqp's solver).
* :mod:`locoqp.planning.walking_plan`: all of the above along one walk, sampled per control tick.

Names are loaded on first use, so that pure-Python submodules (footsteps, swing) import without the
compiled module.
"""

from locoqp.lazy_exports import lazy_exports as _lazy_exports

_EXPORTS = {
    "FootPose": "locoqp.vocabulary",
    "Footstep": "locoqp.planning.footsteps",
    "FootstepPlan": "locoqp.planning.footsteps",
    "FootstepPlanner": "locoqp.planning.footsteps",
    "FootstepPlanningError": "locoqp.planning.footsteps",
    "Side": "locoqp.vocabulary",
    "StepLimits": "locoqp.planning.footsteps",
    "SwingTrajectory": "locoqp.planning.swing",
    "SwingSample": "locoqp.planning.swing",
    "ToeOff": "locoqp.planning.toe_off",
    "plan_toe_offs": "locoqp.planning.toe_off",
    "SupportTracker": "locoqp.planning.support",
    "SupportState": "locoqp.planning.support",
    "FootMode": "locoqp.planning.support",
    "PostureIk": "locoqp.planning.posture_ik",
    "IkTargets": "locoqp.planning.posture_ik",
    "IkResult": "locoqp.planning.posture_ik",
    "PostureIkError": "locoqp.planning.posture_ik",
    "WalkingPlan": "locoqp.planning.walking_plan",
    "WalkingSample": "locoqp.planning.walking_plan",
    "ZmpPlan": "locoqp.planning.zmp",
    "ZmpPlanner": "locoqp.planning.zmp",
    "ZmpPlanningError": "locoqp.planning.zmp",
    "ZmpReference": "locoqp.planning.zmp_reference",
    "zmp_reference_from_footstep_plan": "locoqp.planning.zmp_reference",
    "zmp_reference_from_footsteps": "locoqp.planning.zmp_reference",
    "zmp_reference_from_support_points": "locoqp.planning.zmp_reference",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = _lazy_exports(__name__, _EXPORTS, globals())
