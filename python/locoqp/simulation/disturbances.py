"""External disturbances the controller does not model.

- `Push`: a force (N, world frame) at a point of a body (m, in that link's frame), from `start_s` for
  `duration_s`. Applied through MuJoCo's ``xfrc_applied`` as the force at the body's COM plus the moment
  (p_point - p_com) x f.
- `Payload`: an extra rigid body (mass kg, box of `size_m`) welded to a link at `offset_m` (link frame).
  Built into the MuJoCo model only: the controller's Pinocchio model does not know it.
- `Drag`: viscous drag ("mud") on chosen links whose COM is below `below_height_m`:
  f = -damping_Ns_per_m * v_com (world frame), applied at the COM.

Body names are URDF link (or frame) names; links fused into their parent by MuJoCo are found through
the Pinocchio frame tree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _vec3(v, what):
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: expected 3 finite numbers, got {v!r}")
    return a


@dataclass(frozen=True)
class Push:
    force_N: tuple
    body: str
    start_s: float
    duration_s: float
    point_m: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        _vec3(self.force_N, "Push.force_N")
        _vec3(self.point_m, "Push.point_m")
        if not self.duration_s > 0 or not np.isfinite(self.start_s):
            raise ValueError(f"Push: duration_s must be > 0 and start_s finite, got {self.start_s}, {self.duration_s}")

    def active(self, t):
        return self.start_s <= t < self.start_s + self.duration_s


@dataclass(frozen=True)
class Payload:
    mass_kg: float
    body: str
    offset_m: tuple = (0.0, 0.0, 0.0)
    size_m: tuple = (0.2, 0.2, 0.2)

    def __post_init__(self):
        if not self.mass_kg > 0:
            raise ValueError(f"Payload.mass_kg must be positive, got {self.mass_kg}")
        _vec3(self.offset_m, "Payload.offset_m")
        if min(_vec3(self.size_m, "Payload.size_m")) <= 0:
            raise ValueError(f"Payload.size_m must be positive, got {self.size_m}")

    def inertia_diag(self):
        sx, sy, sz = self.size_m
        m = self.mass_kg
        return [m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12]


@dataclass(frozen=True)
class Drag:
    bodies: tuple
    damping_Ns_per_m: float
    below_height_m: float

    def __post_init__(self):
        if isinstance(self.bodies, str) or not len(self.bodies):
            raise ValueError(f"Drag.bodies: expected a non-empty list of link names, got {self.bodies!r}")
        if not self.damping_Ns_per_m >= 0:
            raise ValueError(f"Drag.damping_Ns_per_m must be >= 0, got {self.damping_Ns_per_m}")
