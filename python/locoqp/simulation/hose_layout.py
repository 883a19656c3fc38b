"""Where a `Hose` lies at rest when a plant is reset (shared by the MuJoCo and Drake plants)."""

from __future__ import annotations

import math

import numpy as np


def hose_rest_points(p_W_anchor, heading_xy, hose, terrain, max_slope_rad: float = math.radians(60.0)) -> np.ndarray:
    """The hose's link end points (n_links + 1, 3) in W, m: from the anchor p_W_anchor backwards (against the
    horizontal heading_xy of the base's x axis) and down to the terrain at up to max_slope_rad below the
    horizontal, then along the terrain (the capsules' axis one radius above it)."""
    back = -np.asarray(heading_xy, dtype=float)[:2]
    n = np.linalg.norm(back)
    back = back / n if n > 1e-6 else np.array([-1.0, 0.0])
    L, r = hose.link_length_m, hose.radius_m
    dz_max = L * math.sin(max_slope_rad)
    pts = [np.array(p_W_anchor, dtype=float)]
    for _ in range(hose.n_links):
        p = pts[-1]
        dz = 0.0
        for _ in range(4):  # the terrain height where the link ends (fixed point)
            xy = p[:2] + math.sqrt(L * L - dz * dz) * back
            z_rest = float(terrain.height(xy[0], xy[1])) + r
            dz = float(np.clip(z_rest - p[2], -dz_max, dz_max))
        xy = p[:2] + math.sqrt(L * L - dz * dz) * back
        pts.append(np.array([xy[0], xy[1], p[2] + dz]))
    return np.array(pts)
