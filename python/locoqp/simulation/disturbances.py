"""External disturbances the controller does not model.

- `Push`: a force (N, world frame) at a point of a body (m, in that link's frame), from `start_s` for
  `duration_s`. Applied through MuJoCo's ``xfrc_applied`` as the force at the body's COM plus the moment
  (p_point - p_com) x f.
- `Payload`: an extra rigid body (mass kg, box of `size_m`) welded to a link at `offset_m` (link frame).
  Built into the MuJoCo model only: the controller's Pinocchio model does not know it.
- `Drag`: viscous drag ("mud") on chosen links whose COM is below `below_height_m`:
  f = -damping_Ns_per_m * v_com (world frame), applied at the COM.
- `Hose`: a multi-link hose pinned to a link and dragged along the ground (capsules and ball joints, a
  separate kinematic tree in the MuJoCo model, so the robot's own state, mass matrix and COM are unchanged).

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


@dataclass(frozen=True)
class Hose:
    """A hose (or cable) dragged by the robot: a chain of `n_links` capsules, unknown to the controller.

    attach_link: the robot link (URDF link or frame name, e.g. ``robot.root_link`` or ``robot.links["torso"]``)
    the hose's first end is pinned to, at `attach_offset_m` (m, in that link's frame). The pin is a ball
    pivot (a MuJoCo "connect" equality constraint): it transmits force, no moment.
    n_links links of length_m / n_links each, capsules of radius_m, total_mass_kg spread evenly.
    joint_damping_Nms_per_rad / joint_stiffness_Nm_per_rad: of the ball joints between consecutive links
    (the stiffness pulls towards a straight hose). friction: sliding friction coefficient with the
    ground (it wins over the terrain's). The hose touches the terrain only, never the robot or itself.
    At ``Plant.reset`` it is laid out behind the robot (against its heading): from the attach point down
    to the terrain, then along it.
    """

    attach_link: str
    attach_offset_m: tuple = (0.0, 0.0, 0.0)
    n_links: int = 8
    length_m: float = 3.0
    radius_m: float = 0.03
    total_mass_kg: float = 6.0
    joint_damping_Nms_per_rad: float = 0.5
    joint_stiffness_Nm_per_rad: float = 0.0
    friction: float = 0.5

    def __post_init__(self):
        if not isinstance(self.attach_link, str) or not self.attach_link:
            raise ValueError(f"Hose.attach_link: expected a link name, got {self.attach_link!r}")
        _vec3(self.attach_offset_m, "Hose.attach_offset_m")
        if isinstance(self.n_links, bool) or not isinstance(self.n_links, (int, np.integer)) or self.n_links < 1:
            raise ValueError(f"Hose.n_links must be an integer >= 1, got {self.n_links!r}")
        for name in ("length_m", "radius_m", "total_mass_kg"):
            x = getattr(self, name)
            if not (np.isfinite(x) and x > 0):
                raise ValueError(f"Hose.{name} must be positive and finite, got {x!r}")
        if not self.radius_m < 0.5 * self.link_length_m:
            raise ValueError(f"Hose.radius_m ({self.radius_m} m) must be less than half a link's length "
                             f"({self.link_length_m} m = length_m / n_links)")
        for name in ("joint_damping_Nms_per_rad", "joint_stiffness_Nm_per_rad", "friction"):
            x = getattr(self, name)
            if not (np.isfinite(x) and x >= 0):
                raise ValueError(f"Hose.{name} must be >= 0 and finite, got {x!r}")

    @property
    def link_length_m(self) -> float:
        return self.length_m / self.n_links

    @property
    def link_mass_kg(self) -> float:
        return self.total_mass_kg / self.n_links
