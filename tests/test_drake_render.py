"""Drake's VTK rendering of the plant (headless), and the STL -> OBJ conversion it needs for Talos' meshes."""

from __future__ import annotations

import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.simulation import Terrain, make_plant
from locoqp.simulation.drake_meshes import height_field_obj, obj_for_stl, stl_triangles

pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")


def test_binary_and_ascii_stl_give_the_same_triangles(tmp_path):
    tri = np.random.default_rng(0).standard_normal((5, 3, 3)).astype(np.float32)
    rec = np.zeros(5, dtype=np.dtype([("nv", "<f4", 12), ("attr", "<u2")]))
    rec["nv"][:, 3:] = tri.reshape(5, 9)
    binary = tmp_path / "a.stl"
    binary.write_bytes(b"COLOR=" + b"\0" * 74 + np.uint32(5).tobytes() + rec.tobytes())
    ascii_ = tmp_path / "b.stl"
    ascii_.write_text("solid x\n" + "".join("facet normal 0 0 1\nouter loop\n" + "".join(
        f"vertex {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in t.astype(float)) + "endloop\nendfacet\n" for t in tri) + "endsolid x\n")
    np.testing.assert_array_equal(stl_triangles(binary), tri.astype(float))
    np.testing.assert_array_equal(stl_triangles(ascii_), tri.astype(float))
    obj = open(obj_for_stl(binary)).read().splitlines()
    assert sum(line.startswith("v ") for line in obj) == 15 and sum(line.startswith("f ") for line in obj) == 5
    (tmp_path / "c.stl").write_bytes(b"\0" * 90)
    with pytest.raises(ValueError, match="not an STL"):
        stl_triangles(tmp_path / "c.stl")


def test_the_robot_is_in_the_rendered_image():
    """The tracking camera sees the robot: its image differs from images of empty ground in a good share of
    the pixels, while two images of empty ground elsewhere do not differ."""
    robot = Robot.load("atlas")
    plant = make_plant(robot, "drake", visual_meshes=True)
    view = plant.renderer(160, 120)

    def changed_pixels(a, b) -> float:
        return float((np.abs(a.astype(float) - b.astype(float)).max(axis=2) > 30).mean())

    with_robot = view.render()
    z = robot.q_nominal[2]
    view.target_W = np.array([0.0, 10.0, z])  # aimed at empty ground 10 m to the left, then to the right
    empty_left = view.render()
    view.target_W = np.array([0.0, -10.0, z])
    empty_right = view.render()
    assert changed_pixels(empty_left, empty_right) < 0.005  # the background is the same everywhere
    assert changed_pixels(with_robot, empty_left) > 0.03  # the robot covers a good part of the image


def test_height_field_mesh_is_the_terrain_surface():
    """Every triangle of the rough ground's mesh faces up, and a point inside it at barycentric weights w has
    the height Terrain.height gives (the MuJoCo surface), up to the OBJ's 7 digits."""
    terrain = Terrain.rough(seed=3)
    lines = open(height_field_obj(terrain.pieces[0])).read().splitlines()
    V = np.array([[float(t) for t in ln.split()[1:]] for ln in lines if ln.startswith("v ")])
    F = np.array([[int(t.split("/")[0]) - 1 for t in ln.split()[1:]] for ln in lines if ln.startswith("f ")])
    P = V[F]
    n = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    assert len(F) > 1000 and np.all(n[:, 2] > 0)
    w = np.random.default_rng(0).dirichlet(np.ones(3), size=len(F))
    pts = np.einsum("fk,fkd->fd", w, P)
    np.testing.assert_allclose(pts[:, 2], terrain.height(pts[:, 0], pts[:, 1]), atol=1e-6)
