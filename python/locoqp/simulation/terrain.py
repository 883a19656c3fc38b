"""Terrain: flat ground, boxes (steps, stairs) and a seeded height field, with a height query.

A `Terrain` is the flat ground plane z = 0 plus pieces on top of it. ``terrain.height(x, y)`` (m, world
frame) is the top surface, the same one MuJoCo collides with: max over the pieces, 0 where there is none.
Pieces:
- `Box`: an axis-aligned-in-yaw box standing on the ground or floating (center, size, yaw).
- `Terrain.stairs(...)`: a flight of `Box` steps (rise, run, width), optionally with a landing and descent.
- `HeightField`: rough ground from seeded smoothed noise over a rectangle, flat near a given point.
  MuJoCo triangulates each grid cell; `height` interpolates on the same triangles (checked by a ray test).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter

# geom contact bits: terrain has conaffinity FEET | BODY so that feet (contype FEET) and optionally
# the robot's own collision geoms (contype BODY) touch it, but never each other.
CONTACT_FEET = 1
CONTACT_BODY = 2


@dataclass(frozen=True)
class Box:
    """A box: center (x, y, z) m, full size (sx, sy, sz) m, yaw rad about z."""

    center: tuple
    size: tuple
    yaw: float = 0.0

    def __post_init__(self):
        if len(self.center) != 3 or len(self.size) != 3:
            raise ValueError(f"Box: center and size must have 3 entries, got {self.center}, {self.size}")
        if min(self.size) <= 0:
            raise ValueError(f"Box: size must be positive (m), got {self.size}")

    def height(self, x, y):
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        dx, dy = np.asarray(x) - self.center[0], np.asarray(y) - self.center[1]
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        inside = (np.abs(lx) <= 0.5 * self.size[0]) & (np.abs(ly) <= 0.5 * self.size[1])
        return np.where(inside, self.center[2] + 0.5 * self.size[2], -np.inf)

    def add_to_spec(self, spec, name, rgba, friction):
        g = spec.worldbody.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [0.5 * self.size[0], 0.5 * self.size[1], 0.5 * self.size[2]]
        g.pos = list(self.center)
        g.quat = [np.cos(0.5 * self.yaw), 0.0, 0.0, np.sin(0.5 * self.yaw)]
        g.rgba = rgba
        g.friction = friction
        g.contype = 0
        g.conaffinity = CONTACT_FEET | CONTACT_BODY


@dataclass(frozen=True)
class HeightField:
    """Rough ground over the rectangle center +/- half_extent (m): elevation in [0, amplitude_m].

    Elevations are white noise (numpy Generator(seed)) smoothed with a Gaussian of `correlation_m`, scaled
    to [0, amplitude_m], and blended to 0 within `flat_radius_m` of `flat_center` (where the robot starts).
    Grid spacing `cell_m`. MuJoCo's sample (r, c) lies at x = x0 - hx + c dx, y = y0 - hy + r dy.
    """

    center: tuple = (2.0, 0.0)
    half_extent: tuple = (3.0, 2.0)
    cell_m: float = 0.04
    amplitude_m: float = 0.03
    correlation_m: float = 0.15
    seed: int = 0
    flat_center: tuple = (0.0, 0.0)
    flat_radius_m: float = 0.6
    elevation: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.cell_m <= 0 or self.amplitude_m <= 0 or min(self.half_extent) <= 0:
            raise ValueError("HeightField: cell_m, amplitude_m and half_extent must be positive")
        ncol = int(round(2 * self.half_extent[0] / self.cell_m)) + 1
        nrow = int(round(2 * self.half_extent[1] / self.cell_m)) + 1
        rng = np.random.default_rng(self.seed)
        z = gaussian_filter(rng.standard_normal((nrow, ncol)), sigma=max(self.correlation_m / self.cell_m, 0.5), mode="reflect")
        z = (z - z.min()) / max(np.ptp(z), 1e-12)
        xs, ys = self._grid(nrow, ncol)
        X, Y = np.meshgrid(xs, ys)
        d = np.hypot(X - self.flat_center[0], Y - self.flat_center[1])
        blend = np.clip((d - self.flat_radius_m) / max(0.5 * self.flat_radius_m, 1e-6), 0.0, 1.0)
        z = z * blend
        z = z / max(z.max(), 1e-12)  # normalized [0, 1]; MuJoCo scales by amplitude_m
        object.__setattr__(self, "elevation", z)

    def _grid(self, nrow, ncol):
        xs = np.linspace(self.center[0] - self.half_extent[0], self.center[0] + self.half_extent[0], ncol)
        ys = np.linspace(self.center[1] - self.half_extent[1], self.center[1] + self.half_extent[1], nrow)
        return xs, ys

    def height(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        nrow, ncol = self.elevation.shape
        dx = 2 * self.half_extent[0] / (ncol - 1)
        dy = 2 * self.half_extent[1] / (nrow - 1)
        u = (x - (self.center[0] - self.half_extent[0])) / dx
        w = (y - (self.center[1] - self.half_extent[1])) / dy
        inside = (u >= 0) & (u <= ncol - 1) & (w >= 0) & (w <= nrow - 1)
        c = np.clip(np.floor(u).astype(int), 0, ncol - 2)
        r = np.clip(np.floor(w).astype(int), 0, nrow - 2)
        fu = np.clip(u - c, 0.0, 1.0)
        fw = np.clip(w - r, 0.0, 1.0)
        Z = self.elevation
        z00, z10, z01, z11 = Z[r, c], Z[r, c + 1], Z[r + 1, c], Z[r + 1, c + 1]
        # MuJoCo splits each cell along the (c, r) - (c+1, r+1) diagonal
        lower = fu >= fw  # triangle (00, 10, 11)
        h_lower = z00 + fu * (z10 - z00) + fw * (z11 - z10)
        h_upper = z00 + fw * (z01 - z00) + fu * (z11 - z01)
        h = np.where(lower, h_lower, h_upper) * self.amplitude_m
        return np.where(inside, h, -np.inf)

    def add_to_spec(self, spec, name, rgba, friction):
        nrow, ncol = self.elevation.shape
        hf = spec.add_hfield()
        hf.name = name
        hf.nrow = nrow
        hf.ncol = ncol
        hf.size = [self.half_extent[0], self.half_extent[1], self.amplitude_m, 0.05]
        hf.userdata = self.elevation.astype(np.float32).ravel().tolist()
        g = spec.worldbody.add_geom()
        g.name = name
        g.type = mujoco.mjtGeom.mjGEOM_HFIELD
        g.hfieldname = name
        g.pos = [self.center[0], self.center[1], 0.0]
        g.rgba = rgba
        g.friction = friction
        g.contype = 0
        g.conaffinity = CONTACT_FEET | CONTACT_BODY


class Terrain:
    """Flat ground z = 0 plus pieces (`Box`, `HeightField`). ``height(x, y)`` is the top surface (m)."""

    def __init__(self, pieces=(), friction: float | None = None):
        self.pieces = list(pieces)
        self.friction = friction  # None: the feet's friction (from the robot config) is used
        for p in self.pieces:
            if not hasattr(p, "height") or not hasattr(p, "add_to_spec"):
                raise ValueError(f"Terrain: {p!r} is not a terrain piece (Box, HeightField)")

    # ---------------------------------------------------------------- constructors
    @classmethod
    def flat(cls) -> "Terrain":
        return cls()

    @classmethod
    def stairs(
        cls,
        start_x: float = 1.0,
        n_steps: int = 4,
        rise_m: float = 0.1,
        run_m: float = 0.3,
        width_m: float = 1.5,
        y: float = 0.0,
        landing_m: float = 1.0,
        descend: bool = True,
    ) -> "Terrain":
        """Steps up along +x from ``start_x``, a landing, then (if `descend`) the same steps down."""
        if n_steps < 1 or rise_m <= 0 or run_m <= 0 or width_m <= 0 or landing_m <= 0:
            raise ValueError("Terrain.stairs: n_steps >= 1 and positive rise_m, run_m, width_m, landing_m expected")
        boxes = []
        x = start_x
        for i in range(n_steps):
            h = (i + 1) * rise_m
            boxes.append(Box((x + 0.5 * run_m, y, 0.5 * h), (run_m, width_m, h)))
            x += run_m
        h = n_steps * rise_m
        boxes.append(Box((x + 0.5 * landing_m, y, 0.5 * h), (landing_m, width_m, h)))
        x += landing_m
        if descend:
            for i in range(n_steps):
                h = (n_steps - i) * rise_m
                boxes.append(Box((x + 0.5 * run_m, y, 0.5 * h), (run_m, width_m, h)))
                x += run_m
        return cls(boxes)

    @classmethod
    def rough(cls, seed: int = 0, **kwargs) -> "Terrain":
        """A `HeightField` of rough ground (see its parameters)."""
        return cls([HeightField(seed=seed, **kwargs)])

    # ---------------------------------------------------------------- queries
    def height(self, x, y):
        """Terrain height (m) at world (x, y); arrays broadcast."""
        h = np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape)
        for p in self.pieces:
            h = np.maximum(h, p.height(x, y))
        return h if h.ndim else float(h)

    def add_to_spec(self, spec, friction):
        """Add the ground plane and the pieces to a MjSpec (friction triple from the robot if not set)."""
        fr = friction if self.friction is None else [self.friction, friction[1], friction[2]]
        tex = spec.add_texture()
        tex.name = "ground_tex"
        tex.type = mujoco.mjtTexture.mjTEXTURE_2D
        tex.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
        tex.rgb1 = [0.32, 0.36, 0.4]
        tex.rgb2 = [0.26, 0.3, 0.34]
        tex.width = 512
        tex.height = 512
        mat = spec.add_material()
        mat.name = "ground_mat"
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground_tex"
        mat.texrepeat = [1, 1]
        mat.texuniform = True
        g = spec.worldbody.add_geom()
        g.name = "ground"
        g.type = mujoco.mjtGeom.mjGEOM_PLANE
        g.size = [0, 0, 0.05]
        g.material = "ground_mat"
        g.friction = fr
        g.contype = 0
        g.conaffinity = CONTACT_FEET | CONTACT_BODY
        for i, p in enumerate(self.pieces):
            rgba = [0.55, 0.5, 0.42, 1.0] if isinstance(p, Box) else [0.45, 0.42, 0.35, 1.0]
            p.add_to_spec(spec, f"terrain_{i}", rgba, fr)
