"""STL meshes as Wavefront OBJ for Drake's VTK renderer (it draws .obj / .gltf, not .stl).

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
