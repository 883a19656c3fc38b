"""Per-point foot contact (`ContactReading.fn_points_N`, `point_masks`) against an oracle: MuJoCo's
``mj_contactForce`` per contact, attributed to the contact point by the sphere geom's name, while a robot
rocks a foot onto one edge (some points unload) and falls."""

import mujoco
import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.simulation import Plant
from locoqp.simulation.contacts import compiled_contact_loop


def point_forces_oracle(plant):
    """(2, 16) normal force per foot contact point from mj_contactForce, by the geom names."""
    out = np.zeros((2, 16))
    for g, _, _, f_W, n_W in plant.contacts():
        name = mujoco.mj_id2name(plant.model, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or ""
        if "_foot_contact_" in name:
            side, i = name.split("_foot_contact_")
            out[("left", "right").index(side), int(i)] += float(f_W @ n_W)
    return out


@pytest.mark.parametrize("robot_name", ["talos", "atlas"])
def test_point_normal_forces_equal_mj_contact_force_per_point(robot_name):
    robot = Robot.load(robot_name)
    plant = Plant(robot, visual_meshes=False)
    plant.reset()
    kp, kd = robot.pd_gains()
    iq, iv = robot.actuated_q_indices, robot.actuated_v_indices
    qn = robot.q_nominal[iq]
    reading = plant.read_contacts()
    partial = 0  # ticks where a loaded foot had an unloaded point: the case the masks are for
    for k in range(1200):
        q, v = plant.state()
        gain = 1.0 if k < 200 else 0.03  # nearly limp after 0.2 s: it tips over, the soles roll onto edges
        tau = np.clip(gain * (kp * (qn - q[iq]) - kd * v[iv]), robot.torque_lower, robot.torque_upper)
        plant.step(tau)
        if k % 10:
            continue
        want = point_forces_oracle(plant)
        reader = plant._contact_reader
        for compiled in ({True, False} if compiled_contact_loop() is not None else {False}):
            reader.compiled = compiled
            r = plant.read_contacts(reading)
            np.testing.assert_allclose(r.fn_points_N, want, atol=1e-9 * max(1.0, want.max()))
            np.testing.assert_allclose(r.fn_points_N.sum(axis=1), r.fn_feet_N, atol=1e-6)
        n_pts = len(robot.feet["left"].contact_points_F)
        masks = r.point_masks(1.0)
        for s in range(2):
            assert masks[s] == sum(1 << i for i in range(16) if want[s, i] > 1.0)
            if r.fn_feet_N[s] > 50.0 and 0 < bin(masks[s]).count("1") < n_pts:
                partial += 1
    assert partial > 0  # the comparison saw feet on part of their points
