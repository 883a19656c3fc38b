"""Scenarios through their Python entry point (`Scenario`, `run_spec`): pushes go where ``--push`` says,
a run cut short by an error still reports the ticks done, and the push preset's trials count only a
settled recovery; its reduced search and closing demonstration run without a fall for both robots; the stairs
and rough presets run whole for both robots and reach their goal."""

import math

import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.scenarios import SCENARIOS, PushSpec, PushSpecError, Scenario, ScenarioError, ScenarioOptions, parse_push, run_spec
from locoqp.scenarios import standing
from locoqp.scenarios.runner import run_loop


@pytest.mark.parametrize("text, deg, impulse, t", [("front:20@0.5", 180.0, 20.0, 0.5), ("back:1@0", 0.0, 1.0, 0.0),
                                                     ("left:3@2", 270.0, 3.0, 2.0), ("right:3@2", 90.0, 3.0, 2.0),
                                                     ("45:12.5@1.25", 45.0, 12.5, 1.25), ("-90:1@1", -90.0, 1.0, 1.0)])
def test_push_text_form(text, deg, impulse, t):
    p = parse_push(text)
    assert (p.direction_deg, p.impulse_Ns, p.time_s) == (deg, impulse, t)


@pytest.mark.parametrize("text", ["front:0@1", "front:-1@1", "front:inf@1", "front:nan@1", "front:1@inf", "front:1@-0.1",
                                  "up:1@1", "inf:1@1", "front:1", "1@1", ":1@1", "front:x@1"])
def test_bad_push_text_is_rejected(text):
    with pytest.raises(PushSpecError):
        parse_push(text)


def com_shift(pushed, calm, t0_s, t1_s) -> np.ndarray:
    """The horizontal COM difference (2,) between a pushed run and the same run unpushed, at its largest
    in [t0_s, t1_s]."""
    a, b = pushed.log.arrays(), calm.log.arrays()
    n = min(len(a["t_s"]), len(b["t_s"]))
    d = a["p_W_com"][:n, :2] - b["p_W_com"][:n, :2]
    window = (a["t_s"][:n] >= t0_s) & (a["t_s"][:n] <= t1_s)
    d = d[window]
    return d[np.argmax(np.linalg.norm(d, axis=1))]


@pytest.fixture(scope="module")
def calm_stand():
    return run_spec(SCENARIOS["stand"], ScenarioOptions(robot="talos", duration_s=1.0))


@pytest.mark.parametrize("direction_deg", [0.0, 135.0, 270.0])
def test_a_push_moves_the_com_in_its_direction_and_the_robot_recovers(direction_deg, calm_stand):
    """Standing Talos pushed with 15 N s towards ``direction_deg``: against the same run unpushed, the COM's
    shift at the end of the push points that way (within 25 deg: the balance controller reacts less stiffly
    sideways than forwards, and later the COM swings back); the robot stays up."""
    push = PushSpec(direction_deg, 15.0, 0.3)
    r = run_spec(SCENARIOS["stand"], ScenarioOptions(robot="talos", pushes=(push,), duration_s=1.0))
    assert not r.metrics.fell
    far = com_shift(r, calm_stand, 0.3, 0.4)
    angle = math.degrees(math.atan2(far[1], far[0]))
    err = (angle - direction_deg + 180.0) % 360.0 - 180.0
    assert np.linalg.norm(far) > 0.003 and abs(err) < 25.0, (far, angle)
    assert any("push" in e for _, e in r.log.events)


def test_a_push_while_walking_is_applied():
    """``--push`` on a walking scenario: the walk pushed from the right shifts towards +y against the same
    walk unpushed (no step adjustment yet), and does not fall."""
    opts = dict(robot="talos", steps=4, duration_s=2.0)
    calm = run_spec(SCENARIOS["walk"], ScenarioOptions(**opts))
    pushed = run_spec(SCENARIOS["walk"], ScenarioOptions(**opts, pushes=(PushSpec.named("right", 8.0, 1.2),)))
    assert not calm.metrics.fell and not pushed.metrics.fell
    far = com_shift(pushed, calm, 1.2, 1.8)
    assert far[1] > 0.003 and abs(far[1]) > 2 * abs(far[0]), far


def test_options_a_preset_does_not_take_are_rejected_before_running():
    with pytest.raises(ScenarioError, match="ScenarioOptions.pushes"):
        Scenario(SCENARIOS["push"], ScenarioOptions(pushes=(PushSpec(0.0, 1.0, 1.0),)))
    with pytest.raises(ScenarioError, match="ScenarioOptions.steps"):
        Scenario(SCENARIOS["stand"], ScenarioOptions(steps=3))
    with pytest.raises(ScenarioError, match="ScenarioOptions.goal"):
        Scenario(SCENARIOS["walk"], ScenarioOptions(goal=(1.0, 0.0, 0.0)))


def test_an_error_in_the_loop_still_reports_the_ticks_done():
    """The controller raises on its 150th tick: the result holds the error and the metrics of 149 ticks."""
    scenario = Scenario(SCENARIOS["stand"], ScenarioOptions(robot="talos", duration_s=1.0)).prepare()
    step, calls = scenario.controller.step, []

    def failing(t, q, v, contacts=None):
        calls.append(t)
        if len(calls) == 150:
            raise RuntimeError("controller failure")
        return step(t, q, v, contacts)

    scenario.controller.step = failing
    r = scenario.run()
    assert isinstance(r.error, RuntimeError)
    assert r.metrics.ended_by.startswith("error: RuntimeError")
    assert len(r.log) == 149
    assert r.metrics.sim_time_s == pytest.approx(0.148, abs=1e-9)
    assert r.metrics.solve_time_us["median"] > 0


@pytest.fixture(scope="module")
def talos():
    return Robot.load("talos")


def test_a_trial_counts_only_once_the_robot_has_settled(talos):
    """Negative control of the settle criterion: the same recoverable push counts as recovered with 4 s to
    settle, not with 0.3 s (the feet and the base are still moving then), although the robot is up in both."""
    push = PushSpec.named("back", 15.0, 0.5)
    long = standing.push_trial(talos, push, recover_s=4.0)
    short = standing.push_trial(talos, push, recover_s=0.3)
    assert long["recovered"] and long["settled_at_s"] is not None
    assert not short["fell"] and short["settled_at_s"] is None and not short["recovered"]


@pytest.mark.parametrize("robot_name", ["talos", "atlas"])
def test_reduced_push_preset_search_and_demonstration_do_not_fall(robot_name):
    """The push preset's code paths, reduced for CI: a coarse bisection (up to 80 N s, 20 N s resolution:
    three trials) from the front and the back, then the closing demonstration at 70 % of each, 4 s apart,
    in one run: no fall.
    (The full preset: ``locoqp run push --robot NAME``.)"""
    robot = Robot.load(robot_name)
    found = {d: standing.largest_recovered_impulse(robot, d, upper_Ns=80.0, resolution_Ns=20.0) for d in ("front", "back")}
    assert all(v > 0 for v in found.values()), found
    pushes = tuple(standing.demonstration_pushes(found))
    assert [p.impulse_Ns for p in pushes] == [standing.DEMO_FRACTION * found["front"], standing.DEMO_FRACTION * found["back"]]
    r = run_spec(SCENARIOS["stand"], ScenarioOptions(robot=robot_name, pushes=pushes,
                                                     duration_s=pushes[-1].time_s + standing.DEMO_SPACING_S))
    assert not r.metrics.fell and r.metrics.ended_by == "completed"


# The stairs and rough presets whole, as ``locoqp run stairs|rough --robot NAME`` runs them (issue 19: the CLI's
# short-form tests stop after 2.5 s, before the first riser). The stairs walk in the C++ loop (boxes), the rough
# ground in the Python loop (a height field): about 26 + 13 s (Talos) and 15 + 15 s (Atlas) simulated.
GOAL_TOLERANCE_M = 0.02  # the feet's midpoint at the end against the goal (the presets end within 5 mm)
GOAL_YAW_TOLERANCE_RAD = 0.05  # (Talos on rough ground ends 0.03 rad off)


def stairs_top_m() -> float:
    """The height of the stairs preset's landing above the ground (m), from its terrain."""
    terrain = SCENARIOS["stairs"].terrain(0)
    return max(terrain.height(x, 0.0) for x in np.linspace(0.0, 3.0, 301))


@pytest.mark.parametrize("robot_name, preset", [
    ("talos", "stairs"), ("talos", "rough"), ("atlas", "rough"), ("atlas", "stairs"),
])
def test_stairs_and_rough_presets_walk_to_their_goal(robot_name, preset):
    """The whole preset, default options (seed 0): no fall, the run completed, every planned footstep landed
    (the rough preset's 10; on the stairs at least one per longest step to the goal), no torque beyond the limits,
    the feet end at the goal; on the stairs the COM rose by the landing's height (it went up the steps, not around
    them) and came down again."""
    spec = SCENARIOS[preset]
    scenario = Scenario(spec, ScenarioOptions(robot=robot_name))
    r = scenario.run()
    m = r.metrics
    assert not m.fell and m.ended_by == "completed", (m.ended_by, m.steps_completed, m.steps_planned)
    if preset == "rough":
        assert m.steps_planned == spec.steps
    else:
        assert m.steps_planned >= math.ceil(spec.goal[0] / scenario.robot.walking.max_step_length), m.steps_planned
    assert m.steps_completed == m.steps_planned
    assert m.torque_limit_violations == 0 and m.safe_fallback_count == 0
    assert m.goal_error_m < GOAL_TOLERANCE_M and m.goal_error_yaw < GOAL_YAW_TOLERANCE_RAD, (m.goal_error_m, m.goal_error_yaw)
    if preset == "stairs":
        z = r.log.arrays()["p_W_com"][:, 2]
        top = stairs_top_m()
        assert z.max() - z[0] > 0.9 * top, (z.max() - z[0], top)
        assert abs(z[-1] - z[0]) < 0.1 * top, (z[-1] - z[0], top)


@pytest.mark.parametrize("compiled, loop", [(True, "C++"), (False, "Python")])
def test_a_fall_ends_the_run_in_either_loop(compiled, loop):
    """A push far beyond what standing recovers (200 N s from the front at 0.3 s): each loop (the C++ one and the
    Python one, which noise, terrain, video and QP recording use) detects the fall and stops the run there, well
    before the 4 s asked for. Negative control: with stop_on_fall=False the same loop runs on to the end."""
    from_front = Scenario(SCENARIOS["stand"], ScenarioOptions(duration_s=4.0, pushes=(parse_push("front:200@0.3"),)))
    from_front.prepare()
    out = run_loop(from_front.observed_plant, from_front.robot, from_front.controller, 4.0, scenario="stand",
                   compiled=compiled)
    assert out.log.loop == loop
    assert out.fell and 0.3 < out.fall_time_s < 1.5
    assert len(out.log) < 1500  # the ticks stop at the fall
    if compiled:  # the negative control once (a whole 4 s run): the loop can run past a fall
        again = Scenario(SCENARIOS["stand"], ScenarioOptions(duration_s=4.0, pushes=(parse_push("front:200@0.3"),)))
        again.prepare()
        cont = run_loop(again.observed_plant, again.robot, again.controller, 4.0, scenario="stand", stop_on_fall=False)
        assert len(cont.log) == 4000
