"""Terrain height queries agree with what MuJoCo collides with (vertical rays cast in the compiled scene)."""

import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.simulation import Box, Plant, Terrain


@pytest.fixture(scope="module")
def atlas():
    return Robot.load("atlas")


def ray_heights(plant, xs, ys):
    import mujoco

    m, d = plant.model, plant.data
    geomgroup = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # terrain geoms are in group 0
    out = []
    gid = np.zeros(1, dtype=np.int32)
    for x, y in zip(xs, ys):
        dist = mujoco.mj_ray(m, d, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]), geomgroup, 1, -1, gid)
        out.append(5.0 - dist)
    return np.array(out)


def terrain_plant(atlas, terrain):
    plant = Plant(atlas, terrain=terrain, visual_meshes=False)
    q = atlas.q_nominal.copy()
    q[:2] = [-20.0, -20.0]  # robot out of the way of the rays
    plant.reset(q)
    return plant


def test_rough_heightfield_height_matches_mujoco(atlas):
    terrain = Terrain.rough(seed=3, center=(1.0, 0.5), half_extent=(1.0, 0.8), cell_m=0.05, amplitude_m=0.05)
    plant = terrain_plant(atlas, terrain)
    rng = np.random.default_rng(0)
    xs, ys = rng.uniform(0.05, 1.95, 300), rng.uniform(-0.25, 1.25, 300)
    h = terrain.height(xs, ys)
    assert np.ptp(h) > 0.02  # really rough
    np.testing.assert_allclose(h, ray_heights(plant, xs, ys), atol=1e-6)


def test_rough_terrain_is_seeded_and_flat_at_the_start():
    a = Terrain.rough(seed=5)
    b = Terrain.rough(seed=5)
    c = Terrain.rough(seed=6)
    xs, ys = np.linspace(0.5, 4.5, 50), np.linspace(-1, 1, 50)
    np.testing.assert_array_equal(a.height(xs, ys), b.height(xs, ys))
    assert np.abs(a.height(xs, ys) - c.height(xs, ys)).max() > 1e-3
    assert a.height(0.0, 0.0) == 0.0 and a.height(0.3, -0.2) == 0.0


def test_stairs_height_matches_mujoco(atlas):
    terrain = Terrain.stairs(start_x=0.5, n_steps=3, rise_m=0.12, run_m=0.3, width_m=1.0)
    plant = terrain_plant(atlas, terrain)
    xs = np.linspace(0.0, 3.5, 141) + 1e-4
    ys = np.full_like(xs, 0.2)
    np.testing.assert_allclose(terrain.height(xs, ys), ray_heights(plant, xs, ys), atol=1e-9)
    assert terrain.height(0.5 + 0.3 * 2.5, 0.0) == pytest.approx(0.36)
    assert terrain.height(0.9, 0.6) == 0.0  # beside the stairs


def test_yawed_box_height_matches_mujoco(atlas):
    terrain = Terrain([Box((1.0, 0.0, 0.05), (0.6, 0.3, 0.1), yaw=0.5)])
    plant = terrain_plant(atlas, terrain)
    rng = np.random.default_rng(1)
    xs, ys = rng.uniform(0.5, 1.5, 200), rng.uniform(-0.5, 0.5, 200)
    np.testing.assert_allclose(terrain.height(xs, ys), ray_heights(plant, xs, ys), atol=1e-9)


def test_robot_stands_on_a_step_top(atlas):
    """The nominal pose shifted onto a platform lands on its feet there."""
    terrain = Terrain([Box((0.0, 0.0, 0.1), (1.0, 1.0, 0.2))])
    plant = Plant(atlas, terrain=terrain, visual_meshes=False)
    q = atlas.q_nominal.copy()
    q[2] += terrain.height(0.0, 0.0) + 0.005
    plant.reset(q)
    kp, kd = atlas.pd_gains()
    qn = atlas.q_nominal[atlas.actuated_q_indices]
    for _ in range(300):
        qs, vs = plant.state()
        plant.step(kp * (qn - qs[atlas.actuated_q_indices]) - kd * vs[atlas.actuated_v_indices])
    fc = plant.foot_contacts()
    assert fc["left"].normal_force_N + fc["right"].normal_force_N == pytest.approx(atlas.mass_kg * 9.81, rel=0.1)
    assert fc["left"].cop_W[2] == pytest.approx(0.2, abs=0.01)
