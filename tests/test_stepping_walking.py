"""Pushes while walking (issue 17): the fall prediction of a recovery step in flight, in closed loop (MuJoCo).

A recovery step in flight is judged as it will land: from where its swing sole is now, in the swing time it has left
(RecoveryPlanner::landingCaptures, recovery_planner.hpp). The re-aim's lower bound of min_remaining_swing_s (0.2 s)
near the touch-down grew the predicted DCM by up to e^{omega 0.2 s} (about 1.9 for Talos) and flagged walks that
recovered as falls. A few seconds of simulated time each."""

import numpy as np
import pytest

from locoqp.scenarios import ScenarioOptions, run_scenario
from locoqp.scenarios.pushes import PushSpec

# Talos walking at 0.3 m/s, pushed towards +y at the lift-off of footstep 2 (phase 0 of the stride of the walking
# push grid, sweeps/pushes_walking_stepping_talos.toml): the right foot is in flight, the push sends the DCM to the
# left, the recovery steps with the left foot far out (a 0.6 m stance) and the robot stands in it.
TALOS_OUTWARD_SWING = (90.0, 2.896)
RECOVERED_NS = 25.0  # the issue 17 walking push
FALLING_NS = 50.0  # no chain of steps captures it: the robot falls within a second


def _walk_pushed(impulse_Ns: float, duration_s: float = 5.0):
    direction, t = TALOS_OUTWARD_SWING
    opts = ScenarioOptions(robot="talos", steps=6, speed_mps=0.3, duration_s=duration_s,
                           pushes=(PushSpec(direction, impulse_Ns, t),))
    return run_scenario("walk", opts).metrics


@pytest.fixture(scope="module")
def recovered():
    return _walk_pushed(RECOVERED_NS)


def test_a_walking_push_recovered_by_wide_steps_is_not_flagged_as_a_fall(recovered):
    """Before the fall prediction took the swing's remaining time, this walk was flagged at 3.39 s (the left foot's
    recovery step 50 ms before its touch-down, the DCM predicted 0.2 s ahead: 0.77 m to the left of the right foot
    instead of about 0.45 m) although it recovered."""
    m = recovered
    assert m.ended_by == "completed" and not m.fell
    assert m.recovery_steps >= 2  # the step in flight re-aimed and the wide step of the left foot
    assert m.fall_predicted_at_s is None


def test_a_walking_push_that_falls_is_flagged_before_the_fall():
    """The negative control: the same instant with a push no chain of steps can recover is flagged, before the fall
    and after the push."""
    m = _walk_pushed(FALLING_NS)
    assert m.fell
    assert m.fall_predicted_at_s is not None
    assert TALOS_OUTWARD_SWING[1] < m.fall_predicted_at_s < m.sim_time_s


# Atlas walking at 0.3 m/s, pushed 40 N s towards +y at the lift-off of footstep 2 (phase 0 of the stride of
# sweeps/pushes_walking_stepping_atlas.toml): the left foot steps out to the side
ATLAS_SIDE_PUSH = (90.0, 40.0, 3.49)


def _widest_recovery_stance_m(duration_s: float = 5.0, **stepping) -> float:
    """The widest lateral distance (m, in the heading of the feet) between the two sole centres while both feet are
    down and the tick follows a recovery plan of its own."""
    from locoqp.robots import Robot
    from locoqp.scenarios.presets import SCENARIOS
    from locoqp.scenarios.runner import run_loop
    from locoqp.scenarios.scenario import Scenario

    direction, impulse, t = ATLAS_SIDE_PUSH
    opts = ScenarioOptions(robot="atlas", steps=6, speed_mps=0.3, duration_s=duration_s,
                           pushes=(PushSpec(direction, impulse, t),))
    sc = Scenario(SCENARIOS["walk"], opts, robot=Robot.load("atlas"))
    sc.prepare()
    ctrl = sc.controller.ctrl
    if stepping:
        ctrl.enable_stepping(**stepping)
    widest = [0.0]

    def on_tick(t_s, q, v, tau, contacts):
        if ctrl.plan_is_recovery and ctrl.report.measured_mask == 3:
            left, right = ctrl.measured_feet(q)
            yaw = 0.5 * (left.yaw + right.yaw)
            d = left.position[:2] - right.position[:2]
            widest[0] = max(widest[0], abs(-np.sin(yaw) * d[0] + np.cos(yaw) * d[1]))
        return False

    out = run_loop(sc.observed_plant, sc.robot, sc.controller, sc.duration_s, scenario="walk", on_tick=on_tick)
    assert not out.fell
    return widest[0]


def test_a_recovery_from_a_walk_steps_no_wider_than_the_robots_walking_recovery_width():
    """Atlas' [walking] max_recovery_step_width (0.44 m): the recovery steps of a walk leave a stance the walk can go on
    from. The negative control, the same push with that limit off (the hips' abduction width, 0.69 m), leaves a stance
    wider than it."""
    from locoqp.robots import Robot

    limit = Robot.load("atlas").walking.max_recovery_step_width
    assert limit == pytest.approx(0.44)
    assert _widest_recovery_stance_m() <= limit + 0.02  # the soles land within 2 cm of their target
    assert _widest_recovery_stance_m(walking_max_step_width_m=0.0) > limit + 0.05


def test_a_walking_recovery_width_the_gait_cannot_reach_is_named():
    from locoqp.control.walking import recovery_planner_params
    from locoqp.errors import LocoqpInputError
    from locoqp.robots import Robot

    atlas = Robot.load("atlas")
    assert recovery_planner_params(atlas, 1.0, walking_max_step_width_m=0.0).walking_max_step_width_m == 0.0
    with pytest.raises(LocoqpInputError, match="walking_max_step_width_m"):
        recovery_planner_params(atlas, 1.0, walking_max_step_width_m=0.1)  # below the 0.2 m least width
