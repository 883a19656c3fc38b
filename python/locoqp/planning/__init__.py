"""Planning: footsteps -> ZMP reference -> ZMP LQR plan (the paper's low-dimensional layer).

* :mod:`locoqp.planning.zmp_reference`: footsteps and support timings -> piecewise-linear ZMP knots.
* :mod:`locoqp.planning.zmp`: :class:`ZmpPlanner` (LQR / time-varying LQR on the COM-ZMP model) and
  the resulting :class:`ZmpPlan` (C++ core: ``locoqp._planning``).

Names are loaded on first use, so that pure-Python submodules (footsteps, swing) import without the
compiled module.
"""

from importlib import import_module as _import_module

_EXPORTS = {
    "ZmpPlan": "locoqp.planning.zmp",
    "ZmpPlanner": "locoqp.planning.zmp",
    "ZmpPlanningError": "locoqp.planning.zmp",
    "ZmpReference": "locoqp.planning.zmp_reference",
    "zmp_reference_from_footstep_plan": "locoqp.planning.zmp_reference",
    "zmp_reference_from_footsteps": "locoqp.planning.zmp_reference",
    "zmp_reference_from_support_points": "locoqp.planning.zmp_reference",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'locoqp.planning' has no attribute {name!r}")
    value = getattr(_import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
