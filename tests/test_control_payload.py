"""Unmodeled payload while walking: the COM offset estimate (locoqp.control.com_offset) and its compensation.

Oracles: the simulator's COM of robot + payload against the model's COM at the same state (the true offset
d), and the estimator's equations on synthetic data.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

import locoqp.solver  # noqa: F401
from locoqp.control.com_offset import ComOffsetEstimator
from locoqp.robots import Robot
from locoqp.scenarios import walking as W
from locoqp.simulation import Plant
from locoqp.simulation.disturbances import Payload

MG = 1000.0


def test_estimate_converges_to_the_offset_whose_moment_the_plan_missed_in_the_heading_frame():
    d_true_H = np.array([0.01, 0.03])  # m, in the heading frame
    yaw = 0.7
    c, s = math.cos(yaw), math.sin(yaw)
    d_W = np.array([c * d_true_H[0] - s * d_true_H[1], s * d_true_H[0] + c * d_true_H[1]])
    tau = np.array([-MG * d_W[1], MG * d_W[0], 0.0])  # the unplanned moment of an offset d: d x (M g_W)
    est = ComOffsetEstimator(MG, time_constant_s=0.5)
    L = np.zeros(3)
    planned = np.array([2.0, -1.0, 0.0])
    dt = 0.001
    for k in range(8000):
        est.update(k * dt, L, planned, "both", yaw)
        L = L + dt * (planned + tau)  # what happens: the planned rate plus the moment it missed
    np.testing.assert_allclose(est.offset_xy_m, d_W, atol=1e-6)
    np.testing.assert_allclose(est.offset_H_m, d_true_H, atol=1e-6)
    assert not est.saturated


def test_estimate_skips_contact_changes_and_fallback_ticks_and_respects_its_bound():
    est = ComOffsetEstimator(MG, time_constant_s=0.1, max_offset_m=0.02)
    est.update(0.0, np.zeros(3), np.zeros(3), "both")
    est.update(0.001, np.array([1.0, 0.0, 0.0]), np.zeros(3), "left")  # an impact at a contact change: skipped
    assert est.samples == 0 and np.all(est.offset_xy_m == 0.0)
    est.update(0.002, np.array([1.0, 0.0, 0.0]), np.full(3, np.nan), "left")  # a fallback tick: no planned rate
    assert est.samples == 1  # the sample from tick 1 to tick 2 (same contacts, L unchanged: zero)
    est.update(0.003, np.array([5.0, 0.0, 0.0]), np.zeros(3), "left")  # none from the fallback tick on
    assert est.samples == 1 and np.all(est.offset_xy_m == 0.0)
    L = np.array([5.0, 0.0, 0.0])
    for k in range(4, 3000):
        L = L + 0.001 * np.array([-MG * 0.5, 0.0, 0.0])  # a moment of a 0.5 m offset: beyond the bound
        est.update(k * 0.001, L, np.zeros(3), "left")
    np.testing.assert_allclose(np.linalg.norm(est.offset_xy_m), 0.02, rtol=1e-12)
    assert est.saturated and est.offset_xy_m[1] > 0
    with pytest.raises(ValueError, match="time_constant_s"):
        ComOffsetEstimator(MG, time_constant_s=0.0)


def test_atlas_walks_with_an_unmodeled_10kg_payload_at_one_hand_and_estimates_its_com_offset():
    robot = Robot.load("atlas")
    plant = Plant(robot, payloads=[Payload(10.0, robot.links["left_hand"], size_m=(0.1, 0.1, 0.1))],
                  visual_meshes=False)
    fp, goal = W.plan_footsteps(robot, "straight", steps=4, speed_mps=0.2)
    plan = W.build_plan(robot, fp)
    run = W.run_walk(robot, plan, plant, goal=goal, scenario="test")
    assert not run.outcome.fell, f"fell at t = {run.outcome.fall_time_s}"
    s = run.summary
    assert s["steps_completed"] == s["steps_planned"] == 4
    assert s["goal_error_m"] < 0.05
    # the estimate against the true offset: the simulator's COM of robot + payload minus the model's
    q, _ = plant.true_state()
    d_true = plant.com_W()[:2] - pin.centerOfMass(robot.model, robot.model.createData(), q)[:2]
    d_est = run.controller.ctrl.com_offset_estimator.offset_xy_m
    assert np.linalg.norm(d_true) > 0.02  # the load matters (about 2.5 cm, mostly to the left)
    assert np.linalg.norm(d_est - d_true) < 0.01, f"estimate {d_est} vs true offset {d_true}"
