"""The MuJoCo plant: a `Robot` in a terrain, stepped with joint torques, observed in Pinocchio's conventions.

Modules: `plant` (Plant), `scene` (MjSpec builder), `terrain`, `state` (Pinocchio <-> MuJoCo conversion),
`estimation` (noisy state estimate), `disturbances` (pushes, payloads, mud), `rendering` (video, viewer);
`factory.make_plant(robot, sim="mujoco"|"drake")` chooses the simulator (`drake_plant`: the Drake plant).
Headless rendering: MUJOCO_GL=egl is set by the package root (`locoqp/__init__.py`), before any module imports mujoco.
"""

from .disturbances import Drag, Hose, Payload, Push
from .estimation import StateEstimator, StateNoise
from .factory import SIMULATORS, SimulatorUnavailableError, make_plant
from .plant import FootContact, Plant
from .scene import ContactOptions
from .state import StateMap
from .terrain import Box, HeightField, Terrain

__all__ = ["Plant", "FootContact", "Terrain", "Box", "HeightField", "Push", "Payload", "Drag", "Hose", "StateNoise",
           "StateEstimator", "ContactOptions", "StateMap", "make_plant", "SIMULATORS",
           "SimulatorUnavailableError"]
