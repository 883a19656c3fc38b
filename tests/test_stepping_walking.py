"""Pushes while walking (issue 17): the fall prediction of a recovery step in flight, in closed loop (MuJoCo).

A recovery step in flight is judged as it will land: from where its swing sole is now, in the swing time it has left
(RecoveryPlanner::landingCaptures, recovery_planner.hpp). The re-aim's lower bound of min_remaining_swing_s (0.2 s)
near the touch-down grew the predicted DCM by up to e^{omega 0.2 s} (about 1.9 for Talos) and flagged walks that
recovered as falls. A few seconds of simulated time each."""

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
