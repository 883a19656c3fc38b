"""`make_plant(robot, sim=...)`: the one place a scenario chooses its simulator.

``sim="mujoco"`` builds `locoqp.simulation.Plant`; ``sim="drake"`` builds
`locoqp.simulation.drake_plant.DrakePlant` (the optional ``drake`` extra: ``pip install ".[drake]"``). Both
take the same conditions: terrain, noise, payloads, disturbances, hoses, visual_meshes (and dt_sim,
control_dt). Options only one simulator has are passed through ``**conditions`` (e.g. MuJoCo's
``integrator``, Drake's ``contact``).
"""

from __future__ import annotations

from locoqp.errors import LocoqpInputError

from .plant import Plant

SIMULATORS = ("mujoco", "drake")


class SimulatorUnavailableError(LocoqpInputError):
    """The simulator asked for is unknown or not installed (the message says how to install it)."""


def drake_available() -> bool:
    """True if pydrake imports."""
    try:
        import pydrake.multibody.plant  # noqa: F401
    except ImportError:
        return False
    return True


def make_plant(robot, sim: str = "mujoco", **conditions):
    """A plant of ``robot`` in the simulator ``sim`` ("mujoco" or "drake") with the given conditions."""
    if sim == "mujoco":
        return Plant(robot, **conditions)
    if sim == "drake":
        if not drake_available():
            raise SimulatorUnavailableError("--sim drake needs Drake, which is not installed: "
                                            "pip install \".[drake]\" (the drake wheel, >= 1.51)")
        from .drake_plant import DrakePlant

        return DrakePlant(robot, **conditions)
    raise SimulatorUnavailableError(f"sim must be one of {', '.join(SIMULATORS)}, got {sim!r}")
