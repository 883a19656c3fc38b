"""The words every stage shares: which foot (``Side``), the feet's order, where a foot is (``FootPose``),
terrain heights and yaw angles.

- ``Side.LEFT`` / ``Side.RIGHT`` name a foot. Their values ``"left"`` / ``"right"`` are the keys of the
  robot config's feet (``robot.feet["left"]``), of contact dictionaries and of the compiled controller's
  contact names: ``FOOT_NAMES`` holds them, in ``SIDES`` order.
- ``SIDES = (Side.LEFT, Side.RIGHT)`` is the order of the feet everywhere an order matters: contact masks
  (bit j is ``SIDES[j]``), stacked per-foot arrays (left first), the QP's contact blocks.
- A foot frame F has its origin at the sole, x forward, z normal to the sole; in the world frame W (z up),
  ``R_WF = Rz(yaw) Ry(pitch) Rx(roll)`` (m, rad).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pinocchio as pin

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""Terrain height z = height_fn(x, y) in W (m), numpy-vectorized."""


class Side(str, enum.Enum):
    """A foot."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def other(self) -> "Side":
        return Side.RIGHT if self is Side.LEFT else Side.LEFT

    @property
    def sign(self) -> float:
        """+1 for the left foot (lies at +y of the body), -1 for the right."""
        return 1.0 if self is Side.LEFT else -1.0


SIDES = (Side.LEFT, Side.RIGHT)
FOOT_NAMES = tuple(side.value for side in SIDES)  # ("left", "right")


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi) (rad)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def rotation_zyx(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (3x3), Pinocchio's roll-pitch-yaw convention."""
    return pin.rpy.rpyToMatrix(float(roll), float(pitch), float(yaw))


@dataclass(frozen=True, eq=False)
class FootPose:
    """Where a foot is (or will be) placed: sole frame F in the world frame W."""

    side: Side
    position: np.ndarray  # p_WF, (3,), m
    yaw: float = 0.0  # rad
    pitch: float = 0.0  # rad, positive = toes down
    roll: float = 0.0  # rad, positive = left edge up

    def __post_init__(self):
        object.__setattr__(self, "side", Side(self.side))
        p = np.asarray(self.position, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"FootPose.position must be 3 finite numbers (m), got {self.position!r}")
        p.setflags(write=False)
        object.__setattr__(self, "position", p)

    @property
    def rotation(self) -> np.ndarray:
        """R_WF (3x3)."""
        return rotation_zyx(self.yaw, self.pitch, self.roll)

    def transform(self) -> np.ndarray:
        """X_WF as a 4x4 homogeneous matrix."""
        X = np.eye(4)
        X[:3, :3] = self.rotation
        X[:3, 3] = self.position
        return X

    def polygon_world(self, polygon: np.ndarray) -> np.ndarray:
        """Foot polygon points (n, 2) in F mapped to W, (n, 3)."""
        poly = np.asarray(polygon, dtype=float)
        pts = np.column_stack([poly, np.zeros(len(poly))])
        return self.position + pts @ self.rotation.T
