"""Meshes as Wavefront OBJ for Drake: STL visuals (its VTK renderer draws .obj / .gltf, not .stl) and the
surface of a `HeightField` (a rigid hydroelastic mesh: Drake's point contact would take a mesh's convex hull).

A binary STL is an 80-byte header, a uint32 triangle count n, then n records of 50 bytes: the facet normal
and three vertices (12 float32) and a uint16 attribute. An ASCII STL lists ``vertex x y z`` lines. Each
converted file (vertices, facet normals, faces) is written once into a cache folder under the system's temporary directory, named by a hash
of its path and modification time.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path

import numpy as np


def stl_triangles(path) -> np.ndarray:
    """(n, 3, 3) float vertices of the triangles of a binary or ASCII STL file."""
    data = Path(path).read_bytes()
    if len(data) >= 84:
        n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if 84 + 50 * n == len(data):
            rec = np.frombuffer(data, dtype=np.dtype([("nv", "<f4", 12), ("attr", "<u2")]), count=n, offset=84)
            return rec["nv"][:, 3:].reshape(n, 3, 3).astype(float)
    text = data.decode("ascii", errors="replace")
    v = re.findall(r"vertex\s+(\S+)\s+(\S+)\s+(\S+)", text)
    if not v or len(v) % 3:
        raise ValueError(f"{path}: not an STL file (binary size or ASCII vertices do not match)")
    return np.array(v, dtype=float).reshape(-1, 3, 3)


def obj_for_stl(path) -> str:
    """The path of an OBJ file with the STL's triangles (converted once, cached)."""
    st = os.stat(path)
    key = hashlib.sha1(f"{os.path.abspath(path)}:{st.st_mtime_ns}:{st.st_size}".encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "locoqp_drake_meshes"
    out = folder / f"{Path(path).stem}_{key}.obj"
    if not out.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        tri = stl_triangles(path)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # facet normals (right-hand winding)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
        lines = [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in tri.reshape(-1, 3)]
        lines += [f"vn {x:.6g} {y:.6g} {z:.6g}" for x, y, z in n]
        lines += [f"f {3 * i + 1}//{i + 1} {3 * i + 2}//{i + 1} {3 * i + 3}//{i + 1}" for i in range(len(tri))]
        tmp = out.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text("\n".join(lines) + "\n")
        tmp.replace(out)  # atomic: concurrent runs never read a half-written file
    return str(out)


def stl_uris_as_obj(xml: str) -> str:
    """The URDF text with every absolute ``filename="/...stl"`` replaced by its cached OBJ."""
    return re.sub(r'filename="(/[^"]+\.[sS][tT][lL])"', lambda m: f'filename="{obj_for_stl(m.group(1))}"', xml)


def height_field_obj(hf) -> str:
    """An OBJ of a `HeightField`'s surface (cached like the STL conversions): MuJoCo's triangles, each grid
    cell (r, c) split along its (r, c) - (r + 1, c + 1) diagonal, so `HeightField.height` is this surface.
    Triangles whose three corners are at zero height are left out (the ground plane is there)."""
    Z = hf.elevation * hf.amplitude_m
    nrow, ncol = Z.shape
    xs, ys = hf._grid(nrow, ncol)
    key = hashlib.sha1(np.ascontiguousarray(Z).tobytes() + np.array([xs[0], ys[0], xs[-1], ys[-1]]).tobytes()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "locoqp_drake_meshes"
    out = folder / f"height_field_{key}.obj"
    if out.is_file():
        return str(out)
    X, Y = np.meshgrid(xs, ys)
    lines = [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in zip(X.ravel(), Y.ravel(), Z.ravel())]
    i = (np.arange(nrow - 1)[:, None] * ncol + np.arange(ncol - 1)[None, :]).ravel() + 1  # (r, c), 1-based
    faces = np.concatenate([np.column_stack([i, i + 1, i + ncol + 1]), np.column_stack([i, i + ncol + 1, i + ncol])])
    z = Z.ravel()
    faces = faces[np.any(z[faces - 1] > 0.0, axis=1)]
    P = np.column_stack([X.ravel(), Y.ravel(), z])[faces - 1]  # (n, 3 corners, 3)
    nrm = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    lines += [f"vn {x:.6g} {y:.6g} {w:.6g}" for x, y, w in nrm]
    lines += [f"f {a}//{k} {b}//{k} {c}//{k}" for k, (a, b, c) in enumerate(faces, start=1)]
    folder.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(out)
    return str(out)
