"""`Plant.read_contacts` (one bulk NumPy read of MuJoCo's contact arrays) against the per-contact oracle
`Plant.contacts()`, which asks MuJoCo's ``mj_contactForce`` for every contact: the feet's forces, normal
forces, centres of pressure and counts, and the force on other bodies, for both cones and both robots,
by both implementations (the compiled contact loop and the NumPy sums)."""

import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.simulation import ContactOptions, Plant
from locoqp.simulation.contacts import compiled_contact_loop


def oracle(plant):
    """Per foot (force_W, normal force, CoP, count) and the non-foot force, from mj_contactForce per contact."""
    side_of = {int(g): k for k, s in enumerate(("left", "right")) for g in plant.foot_geom_ids[s]}
    f = np.zeros((2, 3)); fn = np.zeros(2); mom = np.zeros((2, 3)); n = np.zeros(2, dtype=int); other = 0.0
    for g, _, pos, f_W, n_W in plant.contacts():
        k = side_of.get(int(g))
        if k is None:
            other += np.linalg.norm(f_W)
            continue
        c = float(f_W @ n_W)
        f[k] += f_W; fn[k] += c; mom[k] += c * pos; n[k] += 1
    return f, fn, mom, n, other


def check(plant, reading):
    f, fn, mom, n, other = oracle(plant)
    scale = max(1.0, np.abs(f).max())
    np.testing.assert_allclose(reading.f_W_feet, f, atol=1e-9 * scale)
    np.testing.assert_allclose(reading.fn_feet_N, fn, atol=1e-9 * scale)
    np.testing.assert_array_equal(reading.n_contacts, n)
    for k in range(2):
        if fn[k] > 1e-6:
            np.testing.assert_allclose(reading.p_W_cop_feet[k], mom[k] / fn[k], atol=1e-9)
        else:
            assert np.isnan(reading.p_W_cop_feet[k]).all()
    assert reading.non_foot_force_N == pytest.approx(other, rel=1e-9, abs=1e-9)
    return fn, other


@pytest.mark.parametrize("robot_name", ["talos", "atlas"])
@pytest.mark.parametrize("cone", ["pyramidal", "elliptic"])
def test_bulk_contact_read_equals_mj_contact_force_per_contact(robot_name, cone):
    """Standing on PD with a sideways shove, then falling over: the bulk read equals the oracle on every
    tick, through one-foot phases (the shove) and body contacts (the fall)."""
    robot = Robot.load(robot_name)
    plant = Plant(robot, visual_meshes=False, contact=ContactOptions(cone=cone))
    plant.reset()
    kp, kd = robot.pd_gains()
    iq, iv = robot.actuated_q_indices, robot.actuated_v_indices
    qn = robot.q_nominal[iq]
    reading = plant.read_contacts()
    seen_feet = seen_body = 0
    for k in range(1500):
        q, v = plant.state()
        gain = 1.0 if k < 300 else 0.02  # then nearly limp: it falls, other bodies touch the ground
        tau = np.clip(gain * (kp * (qn - q[iq]) - kd * v[iv]), robot.torque_lower, robot.torque_upper)
        plant.step(tau)
        if k % 10 == 0:
            reader = plant._contact_reader
            for compiled in ({True, False} if compiled_contact_loop() is not None else {False}):
                reader.compiled = compiled
                fn, other = check(plant, plant.read_contacts(reading))
            seen_feet += fn.sum() > 0
            seen_body += other > 0
    assert seen_feet > 10 and seen_body > 5, (seen_feet, seen_body)  # both kinds of contact were compared


def test_combined_cop_is_the_normal_force_weighted_mean_of_the_feet():
    robot = Robot.load("talos")
    plant = Plant(robot, visual_meshes=False)
    plant.reset()
    for _ in range(50):
        plant.step(np.zeros(robot.nu))
    r = plant.read_contacts()
    fn = r.fn_feet_N
    assert (fn > 0).all()
    np.testing.assert_allclose(r.p_W_cop, (fn[0] * r.p_W_cop_feet[0] + fn[1] * r.p_W_cop_feet[1]) / fn.sum(), atol=1e-12)
    np.testing.assert_allclose(plant.cop_W(), r.p_W_cop, atol=1e-12)


def test_the_compiled_contact_loop_is_used_when_numba_is_installed():
    """The fast path is not silently off: with numba importable, the plant's reader uses the compiled loop."""
    pytest.importorskip("numba", reason="numba is not installed: the NumPy sums are used")
    plant = Plant(Robot.load("talos"), visual_meshes=False)
    assert compiled_contact_loop() is not None and plant._contact_reader.compiled
