"""Plant-side sweep parameters: model error in the plant only, foot friction, state latency and dropout."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot
from locoqp.simulation import Payload, Plant
from locoqp.simulation.estimation import MeasurementDelay
from locoqp.simulation.model_error import ModelError, apply_model_error, set_foot_friction

G = 9.81


@pytest.fixture(scope="module")
def atlas():
    return Robot.load("atlas")


def weight_N(plant) -> float:
    """The plant's gravity force on the free joint (z), at rest: sum of masses x g from the dynamics."""
    import mujoco

    plant.reset(plant.robot.q_nominal)
    mujoco.mj_forward(plant.model, plant.data)
    return float(plant.data.qfrc_bias[plant._root_dofadr + 2])


def test_link_mass_error_scales_the_plant_weight_not_the_controller_model(atlas):
    plant = Plant(atlas, visual_meshes=False)
    w0, m_model = weight_N(plant), pin.computeTotalMass(atlas.model)
    apply_model_error(plant, ModelError(link_mass_scale=1.2, motor_torque_scale=0.8, joint_damping_Nms_per_rad=2.0))
    assert weight_N(plant) == pytest.approx(1.2 * w0, rel=1e-9)
    assert plant.total_mass_kg == pytest.approx(1.2 * m_model, rel=1e-6)
    assert pin.computeTotalMass(atlas.model) == m_model  # the controller's model is untouched
    assert np.all(plant.model.actuator_gainprm[plant.actuator_ids, 0] == 0.8)
    dofs = [plant.model.jnt_dofadr[plant.model.actuator_trnid[a, 0]] for a in plant.actuator_ids]
    assert np.all(plant.model.dof_damping[dofs] >= 2.0) and plant.model.dof_damping[plant._root_dofadr] == 0.0


def test_com_scale_moves_the_plant_com(atlas):
    plant = Plant(atlas, visual_meshes=False)
    plant.reset(atlas.q_nominal)
    c0 = plant.com_W()
    apply_model_error(plant, ModelError(com_scale=0.0))
    plant.reset(atlas.q_nominal)
    assert np.linalg.norm(plant.com_W() - c0) > 1e-3  # every link COM now at its body origin


def test_model_error_refuses_a_plant_with_payloads(atlas):
    plant = Plant(atlas, visual_meshes=False, payloads=[Payload(2.0, atlas.links["left_hand"])])
    with pytest.raises(ValueError, match="payloads"):
        apply_model_error(plant, ModelError(link_mass_scale=1.1))


def test_foot_friction_sets_the_feet_and_rejects_nonpositive(atlas):
    plant = Plant(atlas, visual_meshes=False)
    set_foot_friction(plant, 0.2)
    for ids in plant.foot_geom_ids.values():
        assert np.all(plant.model.geom_friction[ids, 0] == 0.2) and np.all(plant.model.geom_priority[ids] > 0)
    with pytest.raises(ValueError, match="friction coefficient"):
        set_foot_friction(plant, 0.0)


def test_latency_returns_the_measurement_of_n_ticks_ago():
    d = MeasurementDelay(latency_s=0.003, dt_s=0.001)
    seen = [d(np.array([k]), np.array([-k]))[0][0] for k in range(8)]
    assert seen == [0, 0, 0, 0, 1, 2, 3, 4]
    assert MeasurementDelay(0.0, 0.001)(np.ones(1), np.ones(1))[0][0] == 1.0


def test_dropout_holds_the_previous_estimate_at_about_its_rate():
    d = MeasurementDelay(latency_s=0.0, dt_s=0.001, dropout=0.3, seed=4)
    seen = [d(np.array([float(k)]), np.zeros(1))[0][0] for k in range(2000)]
    held = sum(1 for a, b in zip(seen, seen[1:]) if a == b)
    assert 0.25 < held / 1999 < 0.35
    assert all(b in (a, k + 1) for k, (a, b) in enumerate(zip(seen, seen[1:])))  # held, or the new sample
    with pytest.raises(ValueError, match="dropout"):
        MeasurementDelay(0.0, 0.001, dropout=1.0)


def test_push_parameters_give_the_force_direction_impulse_and_body(atlas):
    from locoqp.sweeps.adapter import TrialError, _push

    p = _push(atlas, {"impulse_Ns": 10.0, "direction_deg": 90.0, "duration_s": 0.05, "time_s": 2.0}, None)
    assert np.allclose(p.force_N, (0.0, 200.0, 0.0), atol=1e-9)  # +y (to the left), 10 N s over 0.05 s
    assert p.start_s == 2.0 and p.body == atlas.links["torso"]
    with pytest.raises(TrialError, match="push.body: robot 'atlas' has no link 'tail'"):
        _push(atlas, {"impulse_Ns": 1.0, "body": "tail"}, None)


def test_estimation_scales_multiply_the_plausible_estimator_noise():
    from locoqp.scenarios import SCENARIOS
    from locoqp.scenarios.presets import scenario_noise as _noise
    from locoqp.sweeps.adapter import _noise as sweep_noise

    base = _noise(3)
    n = sweep_noise({"noise_scale": 2.0, "bias_scale": 0.0, "seed": 3}, SCENARIOS["walk"])
    assert n.joint_velocity_std == 2 * base.joint_velocity_std and n.base_orientation_std == 2 * base.base_orientation_std
    assert n.joint_position_bias == 0.0 and n.base_orientation_bias == (0.0, 0.0, 0.0)
    assert sweep_noise({"latency_s": 0.01}, SCENARIOS["walk"]) is None  # latency alone: no noise
    assert sweep_noise({}, SCENARIOS["noisy"]) == _noise(0)  # the noisy preset keeps its noise


@pytest.mark.parametrize("simulator", ["mujoco", "drake"])
def test_a_trial_runs_as_a_scenario_in_the_sweeps_simulator(atlas, simulator):
    if simulator == "drake":
        pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")
    from locoqp.sweeps.adapter import run_trial

    calm = run_trial(atlas, "stand", {"push": {"impulse_Ns": 5.0, "time_s": 0.1}}, {"duration_s": 0.3, "simulator": simulator})
    hard = run_trial(atlas, "stand", {"push": {"impulse_Ns": 150.0, "time_s": 0.1}}, {"duration_s": 1.0, "simulator": simulator})
    assert calm["simulator"] == hard["simulator"] == simulator
    assert calm["ended_by"] == "completed" and not calm["fell"]
    assert calm["sim_time_s"] == pytest.approx(0.3, abs=2e-3)
    assert hard["ended_by"] == "fell" and hard["fell"]  # the trial's push reached this simulator's plant


def test_latency_reaches_what_the_controller_sees(atlas):
    from locoqp.sweeps.adapter import run_trial

    plain = run_trial(atlas, "stand", {}, {"duration_s": 0.3})
    late = run_trial(atlas, "stand", {"estimation": {"latency_s": 0.02}}, {"duration_s": 0.3})
    # the controller acts on a 20 ms old state: its COM tracks the reference worse
    assert late["com_tracking_rms_m"] > 1.5 * plain["com_tracking_rms_m"]


def test_trial_success_needs_no_fall_and_every_footstep():
    from locoqp.sweeps.adapter import trial_success

    assert trial_success({"fell": False, "steps_planned": 0, "steps_completed": 0})  # a stand
    assert trial_success({"fell": False, "steps_planned": 6, "steps_completed": 6})
    assert not trial_success({"fell": True, "steps_planned": 0, "steps_completed": 0})
    assert not trial_success({"fell": False, "steps_planned": 6, "steps_completed": 5})  # up, but not arrived
