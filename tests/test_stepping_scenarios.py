"""Push recovery by stepping in closed loop (MuJoCo), both robots: the push preset (reduced: its demonstration at a
given impulse, no search) and a push while walking, each run to completion without a fall, with the recovery
step re-planned on the C++ tick. A few seconds of simulated time each."""

import math

import numpy as np
import pytest

from locoqp.planning.footsteps import StepLimits
from locoqp.robots import Robot
from locoqp.scenarios import ScenarioOptions, run_scenario
from locoqp.scenarios.pushes import PushSpec

# the push preset's demonstration impulse (N s, from each side in turn): above the no-step limit from the back
# (Talos 22 N s, Atlas 69 N s without a step), within the with-step one in every direction
PRESET_IMPULSE_NS = {"talos": 35.0, "atlas": 70.0}
# (direction deg, impulse N s, time s): walking at 0.3 m/s, at the issue 17 impulses; Talos towards +y a quarter of the
# stride from footstep 2's lift-off (without stepping it falls), Atlas towards +x at that lift-off. Atlas' walk with
# stepping is 5 cm lower ([walking] stepping_com_height_m): it holds the push a quarter of the stride on (4.09 s)
# without a step, and this one with one (without stepping, at 1.05 m, it does not fall from it either)
WALK_PUSH = {"talos": (90.0, 25.0, 3.37), "atlas": (0.0, 40.0, 3.49)}


@pytest.fixture(scope="module", params=["talos", "atlas"])
def robot_name(request):
    Robot.load(request.param)  # fails here, not inside a run, if the robot does not load
    return request.param


def test_push_preset_demonstration_steps_and_does_not_fall(robot_name):
    res = run_scenario("push", ScenarioOptions(robot=robot_name, impulse_Ns=PRESET_IMPULSE_NS[robot_name]))
    m = res.metrics
    assert m.ended_by == "completed" and not m.fell
    assert m.recovery_steps >= 1  # at least one push was recovered by a step re-planned on the tick
    assert m.fall_predicted_at_s is None


def test_walking_push_replans_a_step_and_walks_on_to_the_goal(robot_name):
    direction, impulse, t = WALK_PUSH[robot_name]
    opts = ScenarioOptions(robot=robot_name, steps=6, speed_mps=0.3, pushes=(PushSpec(direction, impulse, t),))
    m = run_scenario("walk", opts).metrics
    assert m.ended_by == "completed" and not m.fell
    assert m.recovery_steps >= 1
    assert m.steps_completed >= m.steps_planned
    assert m.goal_error_m is not None and m.goal_error_m < 0.05
    assert m.fall_predicted_at_s is None
    assert math.isfinite(m.sim_time_s)


def test_a_push_beyond_every_reachable_step_is_flagged_before_the_fall():
    """The fall prediction: a push no step can recover (Talos, 150 N s from the front) is flagged before the robot
    falls; a push recovered by a step (the negative control, 35 N s from the back) is not."""
    big = run_scenario("stand", ScenarioOptions(robot="talos", duration_s=3.0,
                                                pushes=(PushSpec.named("front", 150.0, 0.5),))).metrics
    assert big.fell and big.fall_predicted_at_s is not None and big.fall_predicted_at_s < big.sim_time_s
    small = run_scenario("stand", ScenarioOptions(robot="talos", duration_s=3.0,
                                                  pushes=(PushSpec.named("back", 35.0, 0.5),))).metrics
    assert not small.fell and small.recovery_steps >= 1 and small.fall_predicted_at_s is None


def test_a_walking_push_beyond_every_reachable_step_is_flagged_before_the_fall():
    """The fall prediction while walking: Talos, 100 N s towards +y at the instant of WALK_PUSH, falls and is flagged
    before it does; the negative control is WALK_PUSH itself (25 N s, recovered, not flagged:
    test_walking_push_replans_a_step_and_walks_on_to_the_goal)."""
    direction, _, t = WALK_PUSH["talos"]
    opts = ScenarioOptions(robot="talos", steps=6, speed_mps=0.3, duration_s=6.0,
                           pushes=(PushSpec(direction, 100.0, t),))
    m = run_scenario("walk", opts).metrics
    assert m.fell and m.fall_predicted_at_s is not None and t < m.fall_predicted_at_s < m.sim_time_s


def test_a_push_recovered_after_a_first_step_that_does_not_capture_is_not_flagged():
    """The fall prediction's false positive of a multi-step recovery: Talos, 55 N s from the back, recovers in three
    steps although its first step (by the LIP) captures the DCM neither alone nor with a second one; a fall is
    predicted only from a second such step in a row (recovery_planner.hpp)."""
    m = run_scenario("stand", ScenarioOptions(robot="talos", duration_s=3.0,
                                              pushes=(PushSpec.named("back", 55.0, 0.5),))).metrics
    assert not m.fell and m.recovery_steps >= 2 and m.fall_predicted_at_s is None


def test_a_sideways_push_beyond_the_gait_step_width_is_recovered_by_a_wider_step():
    """Talos, 60 N s from the left (1.4x its no-step limit): the recovery step may be as wide as the hips' abduction
    allows (recovery_step_width_m, 0.63 m) and recovers it; the negative control, the same push with the recovery
    step limited to the gait's 0.35 m, falls."""
    from locoqp.scenarios.standing import push_trial

    talos = Robot.load("talos")
    push = PushSpec.named("left", 60.0, 0.5)
    wide = push_trial(talos, push, stepping=True, recover_s=2.5)
    assert wide["recovered"] and not wide["fell"] and wide["recovery_steps"] >= 1
    narrow = push_trial(talos, push, stepping=True, recover_s=2.5,
                        stepping_overrides={"max_step_width_m": 0.35, "max_step_reach_m": 0.46})
    assert narrow["fell"] and not narrow["recovered"]



def test_a_push_from_the_front_is_recovered_by_a_step_back_placed_from_the_inset_heel_zmp():
    """Atlas, 85 N s from the front (1.2x its no-step limit): with the touch-down DCM of the step back predicted from a
    stance ZMP at the sole's centre instead of the planned heel edge (swing_zmp_heel_margin_m = the half length,
    heel_inset_on_edge_only; the measured single-support ZMP stays 5-8 cm ahead of that edge), the robot steps back
    and does not fall. The negative control, the prediction from the heel edge itself, places the step
    short and falls."""
    from locoqp.scenarios.standing import push_trial

    atlas = Robot.load("atlas")
    push = PushSpec.named("front", 85.0, 0.5)
    half_length = 0.5 * float(np.ptp(np.asarray(StepLimits.from_robot(atlas).foot_polygon)[:, 0]))
    # the step back as long as the gait's step (0.4 m) and no ZMP held at the touch-down DCM, as when this was measured
    # (with the standing recovery's longer step and held ZMP the heel-edge prediction recovers 85 N s too)
    measured = {"max_step_back_m": float(StepLimits.from_robot(atlas).max_step_length_m), "touchdown_capture_hold_s": 0.0}
    inset = push_trial(atlas, push, stepping=True, recover_s=2.0,
                       stepping_overrides={**measured, "swing_zmp_heel_margin_m": half_length,
                                           "heel_inset_on_edge_only": True})
    assert not inset["fell"] and inset["recovery_steps"] >= 1 and inset["fall_predicted_at_s"] is None
    edge = push_trial(atlas, push, stepping=True, recover_s=2.0,
                      stepping_overrides={**measured, "swing_zmp_heel_margin_m": 0.0, "heel_inset_on_edge_only": False})
    assert edge["fell"]


def test_a_step_back_settles_with_the_com_over_the_stance_when_the_hold_posture_is_fitted_to_it():
    """Atlas, 75 N s from the front (1.1x its no-step limit), the step back placed from the inset heel ZMP: it lands
    staggered, and with the hold posture fitted to that stance (fit_hold_posture: the soles at their landed poses,
    the COM over the final ZMP knot) the stance settles with the COM within the trial's 3 cm of its target. The
    negative control, the nominal hold posture (feet side by side), settles 4 cm off it, a push not recovered."""
    from locoqp.scenarios.standing import push_trial

    atlas = Robot.load("atlas")
    push = PushSpec.named("front", 75.0, 0.5)
    half_length = 0.5 * float(np.ptp(np.asarray(StepLimits.from_robot(atlas).foot_polygon)[:, 0]))
    # the step back as long as the gait's step (0.4 m), as when this was measured
    inset = {"swing_zmp_heel_margin_m": half_length, "heel_inset_on_edge_only": True,
             "max_step_back_m": float(StepLimits.from_robot(atlas).max_step_length_m), "touchdown_capture_hold_s": 0.0}
    fitted = push_trial(atlas, push, stepping=True, recover_s=2.5, stepping_overrides={**inset, "fit_hold_posture": True})
    assert fitted["recovered"] and fitted["recovery_steps"] >= 1 and fitted["com_error_m"] < 0.03
    nominal = push_trial(atlas, push, stepping=True, recover_s=2.5, stepping_overrides={**inset, "fit_hold_posture": False})
    assert not nominal["fell"] and nominal["settled_at_s"] is not None and nominal["com_error_m"] > 0.03


def test_a_step_back_with_the_zmp_held_at_the_touchdown_dcm_recovers_what_either_alone_does_not():
    """The standing recovery's defaults (standing_recovery_settings): Atlas steps back up to 0.5 m (1.25x its gait's
    step) and, into the staggered stance, holds the ZMP at the touch-down DCM before the midpoint; it recovers 75 N s
    and 110 N s from the front. The negative controls: the longer step without the held ZMP falls at 75 N s, the 0.4 m
    step without it (the settings before) falls at 110 N s."""
    from locoqp.scenarios.standing import push_trial

    atlas = Robot.load("atlas")
    off = {"touchdown_capture_hold_s": 0.0}
    for impulse in (75.0, 110.0):
        res = push_trial(atlas, PushSpec.named("front", impulse, 0.5), stepping=True)
        assert res["recovered"] and res["recovery_steps"] >= 1 and res["fall_predicted_at_s"] is None, impulse
    assert push_trial(atlas, PushSpec.named("front", 75.0, 0.5), stepping=True, stepping_overrides=off)["fell"]
    short = {**off, "max_step_back_m": float(StepLimits.from_robot(atlas).max_step_length_m)}
    assert push_trial(atlas, PushSpec.named("front", 110.0, 0.5), stepping=True, stepping_overrides=short)["fell"]
