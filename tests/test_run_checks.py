"""The run's own verdicts, each criterion on its own: a fall (base height, a body other than the feet on the
ground), a failed QP tick in the log, a torque outside the limits in the metrics, a settled stance. Each test gives one case per
criterion on each side of its threshold, so that dropping any one criterion fails it (tests/mutations)."""

from __future__ import annotations

import numpy as np
import pytest

from locoqp import _control_testing
from locoqp.control import BalanceController
from locoqp.reports.log import PATH_ACTIVE_SET, PATH_SAFE_FALLBACK, PATH_WARM_START, RunLog
from locoqp.reports.metrics import compute_metrics
from locoqp.robots import Robot
from locoqp.scenarios import standing
from locoqp.scenarios.runner import FALL_CONTACT_FORCE_N, fall_detected, tick_path_code
from locoqp.simulation import Plant
from locoqp.simulation.contacts import ContactReading


@pytest.fixture(scope="module")
def atlas():
    return Robot.load("atlas")


def test_fall_detection_reads_the_base_height_and_the_non_foot_contacts(atlas):
    nominal = float(atlas.q_nominal[2])
    low = atlas.fall_height_m(nominal)
    assert 0.0 < low < nominal
    calm = ContactReading()
    assert not fall_detected(atlas, nominal, nominal, calm)
    assert not fall_detected(atlas, low + 1e-3, nominal, calm)
    assert fall_detected(atlas, low - 1e-3, nominal, calm)  # the base sank below the fall height
    knee_down = ContactReading()
    knee_down.non_foot_force_N = FALL_CONTACT_FORCE_N + 1.0
    assert fall_detected(atlas, nominal, nominal, knee_down)  # up, but another body pushes on the ground
    knee_down.non_foot_force_N = FALL_CONTACT_FORCE_N - 1.0
    assert not fall_detected(atlas, nominal, nominal, knee_down)


def test_a_robot_lying_on_the_ground_is_a_fall_by_both_criteria(atlas):
    """The oracle is MuJoCo's own contact list: the robot laid on its back touches the ground with its torso."""
    plant = Plant(atlas, visual_meshes=False)
    q = atlas.q_nominal.copy()
    q[2] = 0.2
    q[3:7] = (0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4))  # pitched 90 deg: on its back
    plant.reset(q)
    for _ in range(20):
        plant.step(np.zeros(atlas.nu))
    contacts = plant.read_contacts(ContactReading())
    q, _ = plant.true_state()
    assert contacts.non_foot_force_N > FALL_CONTACT_FORCE_N
    assert q[2] < atlas.fall_height_m(float(atlas.q_nominal[2]))
    assert fall_detected(atlas, q[2], float(atlas.q_nominal[2]), contacts)


def test_a_failed_tick_is_logged_as_the_safe_fallback(atlas):
    """The log's solver path of a tick whose QP failed (the solver failure injected by the test hooks) is the
    safe fallback; a solved tick keeps its solver path."""
    ctrl = BalanceController(atlas)
    q, v = atlas.q_nominal.copy(), np.zeros(atlas.nv)
    ctrl.step(0.0, q, v)
    assert ctrl.last_info.status == "Optimal"
    assert tick_path_code(ctrl.last_info) in (PATH_WARM_START, PATH_ACTIVE_SET)
    _control_testing.inject_solver_failure(ctrl.wbc.core, 1)
    ctrl.step(0.001, q, v)
    assert ctrl.last_info.status != "Optimal"
    assert tick_path_code(ctrl.last_info) == PATH_SAFE_FALLBACK
    assert tick_path_code(None) == -1  # a controller without a QP


def _log(taus, excess):
    log = RunLog(robot="r", scenario="s", tau_lower=-np.ones(2), tau_upper=np.ones(2))
    for k, (tau, e) in enumerate(zip(taus, excess)):
        log.append(t_s=0.001 * k, p_W_com=np.zeros(3), p_W_com_ref=np.zeros(3), p_W_zmp=np.zeros(2),
                   p_W_zmp_ref=np.zeros(2), contact_plan=np.ones(2, bool), contact_measured=np.ones(2, bool),
                   f_W_feet=np.zeros((2, 3)), tau=np.asarray(tau, float), torque_excess_Nm=e, solve_time_s=1e-5,
                   control_time_s=2e-5, iterations=0, path=0, base_height_m=1.0)
    return log


def test_torque_limit_violations_count_commanded_torques_outside_the_limits_too():
    """Ticks whose commanded torque leaves [-1, 1] N m count, as do ticks whose QP torque exceeded it before the
    clamp; a tick at the limit, or within the 1e-6 N m tolerance, does not."""
    taus = [(1.0, -1.0), (1.0 + 5e-7, 0.0), (1.5, 0.0), (0.0, -1.01), (0.0, 0.0)]
    excess = [0.0, 0.0, 0.0, 0.0, 0.5]
    m = compute_metrics(_log(taus, excess), seed=0, fell=False, wall_time_s=1.0)
    assert m.torque_limit_violations == 3


def test_settled_means_both_feet_loaded_and_base_and_joints_still(atlas):
    """`SettleMonitor.still` on a real standing state (MuJoCo's contacts after 0.2 s of balance): still; the same
    state with the base or one joint moving just over its threshold, or with a foot unloaded, is not."""
    plant = Plant(atlas, visual_meshes=False)
    plant.reset(atlas.q_nominal)
    ctrl = standing.StandingController(atlas)
    for _ in range(200):
        q, v = plant.state()
        plant.step(ctrl.step(plant.time, q, v))
    contacts = plant.read_contacts(ContactReading())
    monitor = standing.SettleMonitor(plant, after_s=0.0)
    _, v = plant.true_state()
    assert monitor.still(v, contacts)
    for index, speed in ((0, standing.SETTLE_BASE_SPEED_MPS), (4, standing.SETTLE_BASE_RATE_RADPS),
                         (9, standing.SETTLE_JOINT_RATE_RADPS)):
        moving = v.copy()
        moving[index] = 1.01 * speed + abs(v[index])
        assert not monitor.still(moving, contacts), index
    contacts.fn_feet_N[1] = 0.0  # the right foot carries nothing
    assert not monitor.still(v, contacts)


@pytest.mark.parametrize("v_x", [-0.5, 0.5])
def test_saturated_contact_forces_stay_in_the_friction_cone(atlas, v_x):
    """Standing Atlas moving at 0.5 m/s backwards (forwards) on feet of friction 0.05: the QP wants more
    horizontal force than friction allows, so the forces reach the edge of their pyramid; every contact force
    must still satisfy |f_xy| <= mu f_z (the oracle: the Coulomb cone itself, not the QP's own basis), and the
    total pushes against the motion."""
    mu = 0.05
    ctrl = BalanceController(atlas, mu=mu)
    q, v = atlas.q_nominal.copy(), np.zeros(atlas.nv)
    v[0] = v_x  # base linear velocity in the base frame (aligned with W at the nominal pose)
    ctrl.step(0.0, q, v)
    assert ctrl.last_info.status == "Optimal"
    lam = ctrl.wbc.contact_forces
    assert np.all(lam[:, 2] >= -1e-9)
    assert np.all(np.linalg.norm(lam[:, :2], axis=1) <= mu * lam[:, 2] + 1e-6)
    total = lam.sum(axis=0)
    assert -np.sign(v_x) * total[0] > 0.9 * mu * total[2]  # at the cone's edge: friction saturated
