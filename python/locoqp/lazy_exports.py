"""A package's public names loaded on first use (a module-level ``__getattr__``, PEP 562).

    __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

``_EXPORTS`` maps each public name to the module that defines it. The first access to a name imports that module
and keeps the value in the package's namespace, so later accesses are plain attribute reads; ``dir()`` lists the
package's ``__all__``. This keeps ``import locoqp`` (and ``import locoqp.planning``) cheap: Pinocchio, MuJoCo and
the compiled modules are imported only by the stages that need them.
"""

from __future__ import annotations

from importlib import import_module


def lazy_exports(package: str, exports: dict, namespace: dict) -> tuple:
    """(``__getattr__``, ``__dir__``) for the package ``package`` whose globals are ``namespace``."""

    def __getattr__(name):
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(module), name)
        namespace[name] = value
        return value

    def __dir__():
        return namespace["__all__"]

    return __getattr__, __dir__
