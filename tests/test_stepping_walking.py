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


def _widest_recovery_stance_m(duration_s: float = 5.0, robot: str = "atlas", push=ATLAS_SIDE_PUSH, fell=False,
                              **stepping) -> float:
    """The widest lateral distance (m, in the heading of the feet) between the two sole centres while both feet are
    down and the tick follows a recovery plan of its own; the walk (0.3 m/s, 6 steps, the push (direction_deg,
    impulse_Ns, t_s)) must end fallen or not as `fell` says (None: either)."""
    from locoqp.robots import Robot
    from locoqp.scenarios.presets import SCENARIOS
    from locoqp.scenarios.runner import run_loop
    from locoqp.scenarios.scenario import Scenario

    direction, impulse, t = push
    opts = ScenarioOptions(robot=robot, steps=6, speed_mps=0.3, duration_s=duration_s,
                           pushes=(PushSpec(direction, impulse, t),))
    sc = Scenario(SCENARIOS["walk"], opts, robot=Robot.load(robot))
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
    if fell is not None:
        assert out.fell == fell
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


# Talos walking at 0.3 m/s, pushed 25 N s from 67.5 deg at phase 0.125 of the stride from footstep 2 (its lift-off
# 2.896 s + 0.125 x 1.9 s; a cell of the walking push grid): the right foot in flight is re-aimed inwards, then the
# left foot steps out from the stance that first step left
TALOS_SECOND_STEP_PUSH = (67.5, 25.0, 3.1335)


def test_a_second_recovery_step_from_a_walk_stays_within_the_follow_up_width_and_the_walk_goes_on():
    """Talos' [walking] max_follow_up_recovery_step_width (0.40 m): the step after the first one of a recovery from
    a walk. The negative control, that limit off: the second step goes 0.6 m wide (the hips' width). Whether the walk
    on from that stance then falls depends on the last bits of the arithmetic: it fell at 8.5 s of the 9 s run on an
    AMD EPYC (AVX2) and did not on an Intel Xeon (AVX-512), so only the width is asserted there."""
    from locoqp.robots import Robot

    limit = Robot.load("talos").walking.max_follow_up_recovery_step_width
    assert limit == pytest.approx(0.40)
    assert _widest_recovery_stance_m(9.0, "talos", TALOS_SECOND_STEP_PUSH) <= limit + 0.02
    assert _widest_recovery_stance_m(9.0, "talos", TALOS_SECOND_STEP_PUSH, fell=None,
                                     walking_follow_up_max_step_width_m=0.0) > limit + 0.1


# The walking push grid's cell of Talos pushed 25 N s from 135 deg at phase 0 of the stride from footstep 2
# (sweeps/pushes_walking_stepping_talos.toml): four recovery steps leave the feet 0.63 m apart, and the walk
# re-planned from there closes that stance first
TALOS_WIDE_STANCE_CELL = {"push": {"direction_deg": 135.0, "impulse_Ns": 25.0, "phase": 0.0, "step": 2, "stepping": 1}}
# the walk on from a recovery stance wider than the gait with the gait's first weight shift (1 s)
NO_WIDE_STANCE_SHIFT = {"wide_stance_initial_double_support_s": None}


def _grid_cell_walk(params: dict, walking=None, duration_s: float = 9.0):
    """The metrics of a walking push grid trial (0.3 m/s, 6 steps) as the sweep runs it, the first duration_s;
    walking: [walking] values of the robot replaced."""
    import dataclasses

    from locoqp.robots import Robot
    from locoqp.sweeps.adapter import trial_scenario

    rob = Robot.load("talos")
    if walking:
        rob.walking = dataclasses.replace(rob.walking, **walking)
    options = {"duration_s": duration_s, "steps": 6, "speed_mps": 0.3}
    result = trial_scenario(rob, "walk", params, options).prepare().run()
    assert result.error is None
    return result.metrics


def test_the_walk_on_from_a_wide_recovery_stance_lifts_the_far_foot_early_and_goes_on():
    """Talos' [walking] wide_stance_initial_double_support_s (0.5 s): the walk re-planned from the 0.63 m stance
    lifts the far foot while the COM is still on its way to the stance foot, and goes on. The negative control, the
    gait's 1 s weight shift: the far leg reaches its hip roll limit before the pelvis is over the stance foot and the
    walk on falls (at 8.35 s; the grid cell fell, README)."""
    from locoqp.robots import Robot

    assert Robot.load("talos").walking.wide_stance_initial_double_support_s == pytest.approx(0.5)
    m = _grid_cell_walk(TALOS_WIDE_STANCE_CELL)
    assert not m.fell and m.recovery_steps >= 3
    assert _grid_cell_walk(TALOS_WIDE_STANCE_CELL, NO_WIDE_STANCE_SHIFT).fell


def test_a_follow_up_recovery_width_below_the_least_step_width_is_named():
    from locoqp.control.walking import recovery_planner_params
    from locoqp.errors import LocoqpInputError
    from locoqp.robots import Robot

    with pytest.raises(LocoqpInputError, match="walking_follow_up_max_step_width_m"):
        recovery_planner_params(Robot.load("talos"), 0.9, walking_follow_up_max_step_width_m=0.1)  # below 0.16 m


def test_the_decision_after_a_check_late_in_a_recovery_swing_is_the_re_aims_best_step():
    """check() in a recovery swing with less than min_remaining_swing_s left does not re-aim; it no longer chooses
    the re-aim's step on the tick, lastDecision() does when read: the same decision as a re-plan from that state
    (the re-aim's swing bounds), not the landing prediction's (the swing time left). No simulation."""
    from locoqp.robots import Robot
    from locoqp.scenarios.presets import SCENARIOS
    from locoqp.scenarios.scenario import Scenario

    robot = Robot.load("talos")
    sc = Scenario(SCENARIOS["walk"], ScenarioOptions(robot="talos", steps=6, speed_mps=0.3, stepping=True),
                  robot=robot).prepare()
    ctrl = sc.controller.ctrl
    planner, walk = ctrl.recovery_planner, ctrl.core.plan_table
    q = np.asarray(robot.walking_posture, dtype=float)
    v = np.zeros(robot.nv)
    v[1] = 0.8  # the base moving sideways: the DCM well outside the walk's
    planner.check(walk, 0.5, q, v, False)  # the walk (before its first lift-off): a recovery from a walk
    rec = planner.replan(walk, 0.5, q, v)
    lift_off, touch_down = float(rec.steps[0, 1]), float(rec.steps[0, 2])
    t = touch_down - 0.5 * planner.params.min_remaining_swing_s
    assert lift_off < t
    c = planner.check(rec, t, q, v, True)
    assert c.in_recovery_swing and not c.triggered
    after_check = planner.last_decision
    planner.replan(rec, t, q, v)
    re_aim = planner.last_decision
    assert after_check.swing_s == pytest.approx(re_aim.swing_s)
    assert after_check.swing_s >= planner.params.min_remaining_swing_s - 1e-12  # the re-aim's bound, not the 0.05 s left
    np.testing.assert_allclose(after_check.p_target_W, re_aim.p_target_W, atol=1e-12)
    assert after_check.steps_to_capture == re_aim.steps_to_capture and after_check.swing_side == re_aim.swing_side


@pytest.mark.parametrize("hold_s", [0.0, 0.5])
def test_a_standing_recovery_holds_the_zmp_at_the_touchdown_dcm_before_the_stance_midpoint(hold_s):
    """touchdown_capture_hold_s: from 20 ms after the recovery step's touch-down the ZMP reference sits at the DCM
    predicted at touch-down (inside the new support: its nearest point there), held for that long, then goes to the
    midpoint of the two soles over settle_double_support_s. Off (0, the walking default) it goes from the stance sole
    straight to the midpoint. The oracle: the midpoint of the stance sole and the step's target, the decision's
    predicted DCM. No simulation."""
    from locoqp.robots import Robot
    from locoqp.scenarios.standing import SteppingStandingController

    robot = Robot.load("atlas")
    ctrl = SteppingStandingController(robot, touchdown_capture_hold_s=hold_s)
    planner, stand = ctrl.ctrl.recovery_planner, ctrl.ctrl.core.plan_table
    q = np.asarray(robot.q_nominal, dtype=float)
    v = np.zeros(robot.nv)
    v[0] = -0.45  # the base moving back: the DCM behind the heels
    assert planner.check(stand, 0.0, q, v, False).triggered
    rec = planner.replan(stand, 0.0, q, v)
    d = planner.last_decision
    assert d.capturable  # the DCM at touch-down inside the new support: the held ZMP is that DCM itself
    td = float(rec.steps[0, 2])
    ctrl.ctrl.core.set_plan(rec)
    zmp = lambda t: np.asarray(ctrl.ctrl.references(t)[1], dtype=float)  # noqa: E731
    p = planner.params
    t_mid = td + (0.02 + hold_s if hold_s > 0 else 0.0) + p.settle_double_support_s
    mid = zmp(t_mid + 0.5 * p.hold_s)
    np.testing.assert_allclose(zmp(t_mid), mid, atol=1e-9)
    assert np.linalg.norm(d.xi_touchdown_W - mid) > 0.05  # the two references differ by more than the tolerance
    if hold_s > 0:
        for t in (td + 0.02, td + 0.02 + 0.5 * hold_s, td + 0.02 + hold_s):
            np.testing.assert_allclose(zmp(t), d.xi_touchdown_W, atol=1e-9)
        # negative control: the same state with the setting off is elsewhere at those times
        off = SteppingStandingController(robot, touchdown_capture_hold_s=0.0)
        off.ctrl.recovery_planner.check(off.ctrl.core.plan_table, 0.0, q, v, False)
        off.ctrl.core.set_plan(off.ctrl.recovery_planner.replan(off.ctrl.core.plan_table, 0.0, q, v))
        assert np.linalg.norm(np.asarray(off.ctrl.references(td + 0.02 + 0.5 * hold_s)[1]) - d.xi_touchdown_W) > 0.02
    else:
        z = zmp(td + 0.5 * p.settle_double_support_s)  # halfway from the stance sole's z_s to the midpoint
        np.testing.assert_allclose(z, 0.5 * (np.asarray(d.zmp_swing_W) + mid), atol=1e-9)


def test_a_negative_touchdown_capture_hold_is_named():
    from locoqp.control.walking import recovery_planner_params
    from locoqp.errors import LocoqpInputError
    from locoqp.robots import Robot

    with pytest.raises(LocoqpInputError, match="touchdown_capture_hold_s"):
        recovery_planner_params(Robot.load("atlas"), 0.9, touchdown_capture_hold_s=-0.1)


def test_the_touchdown_capture_is_left_out_for_a_sideways_step_below_its_stagger():
    """touchdown_capture_min_stagger_m: a sideways step (soles side by side after it) keeps the plain plan, the ZMP
    from the stance sole straight to the midpoint; with no stagger threshold the same step holds the ZMP at the
    touch-down DCM (the negative control). No simulation."""
    from locoqp.robots import Robot
    from locoqp.scenarios.standing import SteppingStandingController

    robot = Robot.load("atlas")
    q = np.asarray(robot.q_nominal, dtype=float)
    v = np.zeros(robot.nv)
    v[1] = 0.5  # the base moving left: a step of the left foot sideways
    refs = {}
    for stagger in (0.1, 0.0):
        ctrl = SteppingStandingController(robot, touchdown_capture_hold_s=0.5, touchdown_capture_min_stagger_m=stagger)
        planner, stand = ctrl.ctrl.recovery_planner, ctrl.ctrl.core.plan_table
        assert planner.check(stand, 0.0, q, v, False).triggered
        rec = planner.replan(stand, 0.0, q, v)
        d = planner.last_decision
        td = float(rec.steps[0, 2])
        ctrl.ctrl.core.set_plan(rec)
        refs[stagger] = (np.asarray(ctrl.ctrl.references(td + 0.2)[1], dtype=float), np.asarray(d.xi_touchdown_W))
    assert d.capturable
    np.testing.assert_allclose(refs[0.0][0], refs[0.0][1], atol=1e-9)  # no threshold: held at the DCM
    assert np.linalg.norm(refs[0.1][0] - refs[0.1][1]) > 0.02  # below the threshold: on its way to the midpoint
