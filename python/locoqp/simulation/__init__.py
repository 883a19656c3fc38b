"""The MuJoCo plant: a `Robot` in a terrain, stepped with joint torques, observed in Pinocchio's conventions.

Modules: `plant` (Plant), `scene` (MjSpec builder), `terrain`, `state` (Pinocchio <-> MuJoCo conversion),
`estimation` (noisy state estimate), `disturbances` (pushes, payloads, mud), `rendering` (video, viewer);
`factory.make_plant(robot, sim="mujoco"|"drake")` chooses the simulator (`drake_plant`: the Drake plant).
Headless rendering: MUJOCO_GL=egl is set here when no display is present and mujoco is not yet imported.
"""

import os as _os
import sys as _sys

if "mujoco" not in _sys.modules and "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

from .disturbances import Drag, Hose, Payload, Push  # noqa: E402
from .estimation import StateEstimator, StateNoise  # noqa: E402
from .factory import SIMULATORS, SimulatorUnavailableError, make_plant  # noqa: E402
from .plant import FootContact, Plant  # noqa: E402
from .scene import ContactOptions  # noqa: E402
from .state import StateMap  # noqa: E402
from .terrain import Box, HeightField, Terrain  # noqa: E402

__all__ = ["Plant", "FootContact", "Terrain", "Box", "HeightField", "Push", "Payload", "Drag", "Hose", "StateNoise",
           "StateEstimator", "ContactOptions", "StateMap", "make_plant", "SIMULATORS",
           "SimulatorUnavailableError"]
