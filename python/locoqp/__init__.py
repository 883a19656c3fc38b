"""locoqp: humanoid balance and walking by a whole-body QP, after Kuindersma, Permenter and Tedrake (ICRA 2014).

The pipeline, one subpackage per stage:

    planning (footsteps -> ZMP reference -> ZMP LQR plan)
      -> control (whole-body QP each tick)
        -> solver (warm-started active-set QP)
          -> simulation (MuJoCo plant)

``robots`` loads the robot descriptions that every stage shares, ``scenarios`` puts the stages together
and ``cli`` is the ``locoqp`` command.

The top-level names are loaded on first use, so that ``import locoqp`` stays cheap (Pinocchio and MuJoCo
are imported only by the stages that need them).
"""

import os as _os
import sys as _sys

from .lazy_exports import lazy_exports as _lazy_exports

# Headless rendering: MuJoCo picks its GL backend when it is first imported, and several subpackages import it
# (robots.mjcf, simulation), so the default is set here, before any of them: EGL when there is no display and
# the user chose no backend (MUJOCO_GL=glfw|egl|osmesa is left as it is).
if "mujoco" not in _sys.modules and "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"

# public name -> subpackage that defines it
_EXPORTS = {
    "QpSolver": "locoqp.solver",
    "QpSettings": "locoqp.solver",
    "QpResult": "locoqp.solver",
    "QpStatus": "locoqp.solver",
    "QpPath": "locoqp.solver",
    "BlockDiagonalHessian": "locoqp.solver",
    "ZmpPlanner": "locoqp.planning",
    "ZmpPlan": "locoqp.planning",
    "FootstepPlanner": "locoqp.planning",
    "WalkingPlan": "locoqp.planning",
    "Robot": "locoqp.robots",
    "RobotConfigError": "locoqp.robots",
    "Plant": "locoqp.simulation",
    "BalanceController": "locoqp.control",
    "WholeBodyController": "locoqp.control",
    "WalkingController": "locoqp.control",
}

__all__ = sorted(_EXPORTS) + ["__version__"]

__getattr__, __dir__ = _lazy_exports(__name__, _EXPORTS, globals())
