"""Drake's foot contacts: the point stiffness derived from the robot's weight, checked by the penetrations and
forces Drake itself reports for the standing robot (its contact results)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot
from locoqp.scenarios.runner import run_loop
from locoqp.scenarios.standing import SettleMonitor, StandingController
from locoqp.simulation import Payload, Push, make_plant
from locoqp.simulation.contacts import ContactReading
from locoqp.simulation.drake_scene import DrakeContactOptions
from locoqp.simulation.plant_checks import sum_foot_contacts

pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")


def _standing_contacts(plant, robot, duration_s: float = 0.2):
    """(depths m, normal forces N) of the foot spheres from Drake's contact results after standing ``duration_s``."""
    plant.reset(robot.q_nominal, preload=True)
    out = run_loop(plant, robot, StandingController(robot), duration_s, scenario="stand")
    assert not out.fell
    res = plant.plant.get_contact_results_output_port().Eval(plant.plant_context)
    infos = [res.point_pair_contact_info(i) for i in range(res.num_point_pair_contacts())]
    return (np.array([c.point_pair().depth for c in infos]),
            np.array([-np.dot(c.contact_force(), c.point_pair().nhat_BA_W) for c in infos]))


@pytest.mark.parametrize("name", ["talos", "atlas"])
def test_derived_stiffness_sinks_the_standing_robot_by_the_static_penetration(name):
    robot = Robot.load(name)
    plant = make_plant(robot, "drake")
    opts = plant.contact_options
    n = sum(len(f.contact_points_F) for f in robot.feet.values())
    assert opts.point_stiffness_N_per_m == pytest.approx(plant.total_mass_kg * 9.81 / (n * opts.static_penetration_m))
    depths, fn = _standing_contacts(plant, robot)
    assert depths.size == n
    # each sphere a linear spring of stiffness k (none in SAP's near-rigid regime, where it would saturate)
    assert np.allclose(np.abs(fn), opts.point_stiffness_N_per_m * depths, rtol=0.01)
    # every sphere carries part of the weight: the mean depth is delta (the loads differ a little per sphere)
    assert np.mean(depths) == pytest.approx(opts.static_penetration_m, rel=0.02)
    assert np.max(depths) < 1.5 * opts.static_penetration_m


def test_payload_adds_its_weight_to_the_derived_stiffness():
    robot = Robot.load("atlas")
    bare = make_plant(robot, "drake").contact_options.point_stiffness_N_per_m
    loaded = make_plant(robot, "drake", payloads=[Payload(mass_kg=10.0, body=robot.links["left_hand"],
                                                          size_m=(0.1, 0.1, 0.1))]).contact_options.point_stiffness_N_per_m
    assert loaded / bare == pytest.approx((robot_mass_kg(robot) + 10.0) / robot_mass_kg(robot))


def robot_mass_kg(robot) -> float:
    return float(pin.computeTotalMass(robot.model))


def test_given_stiffness_is_kept_and_checked():
    assert DrakeContactOptions(point_stiffness_N_per_m=1e6).for_weight(900.0, 8).point_stiffness_N_per_m == 1e6
    assert DrakeContactOptions(static_penetration_m=1e-4).for_weight(800.0, 8).point_stiffness_N_per_m == pytest.approx(1e6)
    with pytest.raises(ValueError, match="DrakeContactOptions.static_penetration_m"):
        DrakeContactOptions(static_penetration_m=0.0)
    with pytest.raises(ValueError, match="for_weight"):
        DrakeContactOptions().for_weight(0.0, 8)


def test_read_contacts_sums_the_contact_list_per_foot():
    """The per-tick bulk read against the per-contact list (`contacts`, summed by `sum_foot_contacts`), on a
    stance with the feet unevenly loaded and one foot partly off the ground (a push sideways)."""
    robot = Robot.load("talos")
    plant = make_plant(robot, "drake", disturbances=[Push(body=robot.root_link, force_N=(0.0, 400.0, 0.0),
                                                          start_s=0.05, duration_s=0.1)])
    plant.reset(robot.q_nominal, preload=True)
    reading, stale, seen_partial = ContactReading(), ContactReading(), False
    # each foot sphere's contact point index from its geometry's name, "{side}_foot_contact_{i}" (drake_scene)
    inspector = plant.scene_graph.model_inspector()
    point_of = {int(g.get_value()): (k, int(inspector.GetName(g).rsplit("_", 1)[1]))
                for k, side in enumerate(("left", "right")) for g in plant.foot_geometry_ids[side]}

    def check(t, q, v, tau, contacts):
        nonlocal seen_partial
        listed = plant.contacts()
        fc = sum_foot_contacts(listed, lambda g: plant._side_of_id.get(g, -1))
        fn_points = np.zeros_like(reading.fn_points_N)
        for g, _, _, f_W, n_W in listed:
            fn_points[point_of[g]] += float(f_W @ n_W)
        plant.read_contacts(reading)
        for k, side in enumerate(("left", "right")):
            assert reading.n_contacts[k] == fc[side].n_contacts
            assert np.allclose(reading.f_W_feet[k], fc[side].force_W, atol=1e-9)
            assert reading.fn_feet_N[k] == pytest.approx(fc[side].normal_force_N, abs=1e-9)
            if fc[side].cop_W is not None:
                assert np.allclose(reading.p_W_cop_feet[k], fc[side].cop_W, atol=1e-12)
        # per contact point (what BalanceController's point filters see of a rolling foot, as from MuJoCo)
        assert np.allclose(reading.fn_points_N, fn_points, atol=1e-9)
        seen_partial |= 0 < min(reading.n_contacts) < 4 and (reading.fn_points_N[:, :4] > 0).sum() >= 5
        # a reused buffer holding another tick's (here: garbage) values is overwritten in full, points beyond the
        # foot's and the centre of pressure of an unloaded foot (NaN) included
        for f in ("f_W_feet", "fn_feet_N", "p_W_cop_feet", "p_W_cop", "n_contacts", "fn_points_N"):
            getattr(stale, f).fill(7)
        stale.non_foot_force_N = 7.0
        plant.read_contacts(stale)
        for f in ContactReading.__slots__:
            assert np.array_equal(np.asarray(getattr(stale, f)), np.asarray(getattr(reading, f)), equal_nan=True), f
        return False

    run_loop(plant, robot, StandingController(robot), 0.4, scenario="stand", on_tick=check)
    assert seen_partial


@pytest.mark.parametrize("sim", ["mujoco", "drake"])
def test_settle_monitor_sees_every_sole_contact_in_either_simulator(sim):
    """The push trials' flat-feet check reads the plant's own contacts(): true standing, false with the robot
    rolled 0.03 rad about the base's x axis (the outer spheres of one foot lifted by a few mm)."""
    robot = Robot.load("talos")
    plant = make_plant(robot, sim)
    plant.reset(robot.q_nominal, preload=True)
    run_loop(plant, robot, StandingController(robot), 0.2, scenario="stand")
    monitor = SettleMonitor(plant, after_s=0.0)
    assert monitor.soles_flat()
    q = robot.q_nominal.copy()
    q[3:7] = (pin.Quaternion(pin.rpy.rpyToMatrix(0.03, 0.0, 0.0)) * pin.Quaternion(q[6], *q[3:6])).coeffs()
    plant.reset(q, height_offset_m=-0.002)
    plant.step(np.zeros(robot.nu))
    lifted = sum(len(ids) for ids in monitor.sole_geoms) - len(
        {int(g) for g, _, _, f, n in plant.contacts() if float(f @ n) > 0.0})
    assert lifted > 0 and not monitor.soles_flat()
