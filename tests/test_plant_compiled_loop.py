"""The scenario loop's C++ walking ticks (locoqp.simulation.mujoco_loop) against the Python loop they replace.

The oracle is the Python loop itself (`run_loop(..., compiled=False)`): the same walk, from the same state, must
give the same log row by row (every channel but the clock readings, bit for bit), the same touch-downs and landings, the
same final state and the same fall outcome; with pushes (applied in C++), recovery steps and the re-plan after them too,
for a plain stand (the balance controller's tick in C++) and for a push trial (its settle test in C++).
The negative controls: the same comparison on a walk started 1e-9 rad/s apart in one joint's velocity, and on a push
1 ms longer, finds the logs different. On boxes (steps, stairs) the C++ fall check's ground height is checked against
`Terrain.height` point by point, and a walk that starts on a yawed platform logs the same ticks in both loops.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from locoqp.reports.log import TIMING_CHANNELS
from locoqp.scenarios import SCENARIOS, Scenario, ScenarioOptions
from locoqp.scenarios.runner import run_loop
from locoqp.simulation.mujoco_loop import ground_tables, loop_module
from locoqp.robots import Robot
from locoqp.scenarios.pushes import PUSH_DURATION_S, PushSpec
from locoqp.scenarios.standing import SettleMonitor, standing_controller
from locoqp.simulation import make_plant
from locoqp.simulation.disturbances import Drag
from locoqp.simulation.estimation import StateEstimator, StateNoise
from locoqp.simulation.terrain import Box, HeightField, Terrain

pytestmark = pytest.mark.skipif(loop_module() is None, reason="locoqp._mujoco_loop is not built for this MuJoCo")


def walk(robot="talos", steps=2, duration_s=3.9):
    return Scenario(SCENARIOS["walk"], ScenarioOptions(robot=robot, steps=steps, duration_s=duration_s)).prepare()


def run(scenario, compiled, **kwargs):
    return run_loop(scenario.plant, scenario.robot, scenario.controller, scenario.duration_s, scenario="walk",
                    log=scenario.new_log(), compiled=compiled, **kwargs)


TIMES = (*TIMING_CHANNELS, "solve_time_s", "control_time_s")  # clock readings: differ from run to run


def differing_channels(a, b) -> list:
    """The log channels (times aside) in which two runs differ, bit for bit (NaN equal to NaN)."""
    A, B = a.log.arrays(), b.log.arrays()
    if len(a.log) != len(b.log):
        return ["n_rows"]
    return [k for k in A if k not in TIMES and not np.array_equal(A[k], B[k], equal_nan=True)]


def records(scenario):
    return [(r.t_touchdown_s, None if r.landed is None else r.landed.tolist(), r.landed_yaw)
            for r in scenario.controller.records]


@pytest.fixture(scope="module")
def talos_walks():
    fast, slow = walk(), walk()
    return fast, run(fast, True), slow, run(slow, False)


def test_compiled_walk_logs_the_same_ticks_as_the_python_loop(talos_walks):
    fast, out_fast, slow, out_slow = talos_walks
    assert out_fast.extras["loop"] == "C++" and out_slow.extras["loop"] == "Python"
    assert len(out_fast.log) == round(fast.duration_s / fast.plant.control_dt)
    assert differing_channels(out_fast, out_slow) == []
    assert np.array_equal(out_fast.final_q, out_slow.final_q)
    assert (out_fast.fell, out_fast.fall_time_s) == (out_slow.fell, out_slow.fall_time_s) == (False, None)


@pytest.mark.parametrize("preset, robot", [("turn", "atlas"), ("hose", "talos")])
def test_other_walks_log_the_same_ticks_in_both_loops(preset, robot):
    """Atlas turning, and Talos dragging a hose (a second kinematic tree in MuJoCo, contacts that are not the
    robot's): the same rows and the same final MuJoCo state (the hose's too)."""
    outs = []
    for compiled in (True, False):
        s = Scenario(SCENARIOS[preset], ScenarioOptions(robot=robot, duration_s=0.8)).prepare()
        outs.append((s, run(s, compiled)))
    (a, out_a), (b, out_b) = outs
    assert out_a.extras["loop"] == "C++" and differing_channels(out_a, out_b) == []
    assert np.array_equal(a.plant.data.qpos, b.plant.data.qpos) and np.array_equal(a.plant.data.qvel, b.plant.data.qvel)


def test_compiled_walk_records_the_same_touchdowns_and_landings(talos_walks):
    fast, _, slow, _ = talos_walks
    assert records(fast) == records(slow)
    assert all(r.completed for r in fast.controller.records)  # both steps landed and settled
    assert fast.controller.last_measured == slow.controller.last_measured
    assert np.array_equal(fast.plant.last_saturated, slow.plant.last_saturated)


def test_compiled_walk_times_every_tick(talos_walks):
    _, out_fast, _, _ = talos_walks
    A = out_fast.log.arrays()
    loop, call, sim = (A[k] for k in TIMING_CHANNELS)
    assert np.all(sim > 0) and np.all(call > 0) and np.all(loop >= call + sim)


def test_the_comparison_finds_a_walk_started_apart(talos_walks):
    """Negative control: a velocity 1e-9 rad/s off in one joint makes the logs differ (so equality means something)."""
    _, out_fast, _, _ = talos_walks
    other = walk()
    q, v = other.plant.true_state()
    v[-1] += 1e-9
    other.plant.reset(q, v)
    assert differing_channels(out_fast, run(other, True)) != []


def test_a_fall_ends_both_loops_on_the_same_tick(monkeypatch):
    """The fall check (here every tick is a fall: the fall height above the base) stops both loops before the
    first tick; without stop_on_fall both run on and report the last tick that saw the fall."""
    fast, slow = walk(duration_s=0.05), walk(duration_s=0.05)
    for s in (fast, slow):
        monkeypatch.setattr(s.robot, "fall_height_m", lambda nominal: 10.0)
    a, b = run(fast, True), run(slow, False)
    assert a.extras["loop"] == "C++" and (a.fell, a.fall_time_s, len(a.log)) == (b.fell, b.fall_time_s, len(b.log))
    assert a.fell and len(a.log) == 0
    fast, slow = walk(duration_s=0.05), walk(duration_s=0.05)
    for s in (fast, slow):
        monkeypatch.setattr(s.robot, "fall_height_m", lambda nominal: 10.0)
    a, b = run(fast, True, stop_on_fall=False), run(slow, False, stop_on_fall=False)
    assert (a.fell, a.fall_time_s, len(a.log)) == (b.fell, b.fall_time_s, len(b.log))
    assert a.fell and len(a.log) == 50 and differing_channels(a, b) == []


def pushed(robot, impulse_Ns, time_s, duration_s, steps=0):
    """A walk of `steps` steps (0: the stand scenario) pushed from the back; with the push it steps to recover."""
    opts = dict(robot=robot, duration_s=duration_s, pushes=(PushSpec.named("back", impulse_Ns, time_s),))
    if steps:
        return Scenario(SCENARIOS["walk"], ScenarioOptions(steps=steps, **opts)).prepare()
    return Scenario(SCENARIOS["stand"], ScenarioOptions(**opts)).prepare()


def test_pushed_walk_with_a_recovery_and_a_replan_logs_the_same_ticks_in_both_loops():
    """A push (xfrc_applied before each substep, in C++) makes the walk step to recover; once the recovery plan has
    settled, the C++ loop hands back to Python for the re-plan to the goal and goes on: the same rows, state, touch-downs,
    recoveries and re-plans as the Python loop."""
    outs = []
    for compiled in (True, False):
        s = pushed("talos", 25.0, 1.2, 4.0, steps=3)
        hand_backs, after = [], s.controller.loop_after_recovery
        s.controller.loop_after_recovery = lambda t, q, v: (hand_backs.append(t), after(t, q, v))
        outs.append((s, run(s, compiled), hand_backs))
    (a, out_a, back_a), (b, out_b, back_b) = outs
    assert out_a.extras["loop"] == "C++" and out_b.extras["loop"] == "Python"
    assert len(back_a) == 1 and back_b == []  # the re-plan after the recovery was the Python hand-back
    assert a.controller.recoveries == b.controller.recoveries >= 1
    assert a.controller.ctrl.replans == b.controller.ctrl.replans >= 2  # the recovery, then the re-plan to the goal
    assert differing_channels(out_a, out_b) == []
    assert np.array_equal(a.plant.data.qpos, b.plant.data.qpos) and np.array_equal(a.plant.data.qvel, b.plant.data.qvel)
    assert records(a) == records(b) and not out_a.fell


def test_pushed_stand_that_steps_logs_the_same_ticks_in_both_loops():
    """`stand --push`: the stepping standing controller (the C++ walking tick on a plan with no step) recovers with
    steps, in the C++ loop as in the Python loop."""
    outs = []
    for compiled in (True, False):
        s = pushed("talos", 45.0, 0.5, 2.0)
        outs.append((s, run(s, compiled)))
    (a, out_a), (b, out_b) = outs
    assert out_a.extras["loop"] == "C++" and a.controller.recoveries == b.controller.recoveries >= 1
    assert differing_channels(out_a, out_b) == []
    assert np.array_equal(a.plant.data.qpos, b.plant.data.qpos) and np.array_equal(a.plant.data.qvel, b.plant.data.qvel)


def stand(robot, duration_s):
    return Scenario(SCENARIOS["stand"], ScenarioOptions(robot=robot, duration_s=duration_s)).prepare()


def test_plain_stand_logs_the_same_ticks_in_both_loops():
    """`stand` without pushes: the balance controller's tick (its whole-body QP on both feet, set up from the first
    state before the C++ loop starts) in the C++ loop gives the Python loop's rows and final state, bit for bit."""
    outs = []
    for compiled in (True, False):
        s = stand("atlas", 0.6)
        outs.append((s, run(s, compiled)))
    (a, out_a), (b, out_b) = outs
    assert out_a.extras["loop"] == "C++" and out_b.extras["loop"] == "Python"
    assert len(out_a.log) == 600 and differing_channels(out_a, out_b) == []
    assert np.array_equal(a.plant.data.qpos, b.plant.data.qpos) and np.array_equal(a.plant.data.qvel, b.plant.data.qvel)
    assert np.array_equal(a.controller.ctrl.zmp_target, b.controller.ctrl.zmp_target) and not out_a.fell


def test_a_stand_whose_step_is_replaced_runs_in_python(monkeypatch):
    """The C++ standing tick stands for BalanceController's own step only: with that step replaced, the Python loop
    runs (and calls the replacement)."""
    s = stand("talos", 0.02)
    calls = []
    step = s.controller.ctrl.step
    monkeypatch.setattr(s.controller.ctrl, "step", lambda *a, **k: (calls.append(1), step(*a, **k))[1])
    assert run(s, True).extras["loop"] == "Python" and len(calls) == 20


def push_trial_run(robot, impulse_Ns, compiled, stepping=False, monitor_cls=None):
    """`push_trial`'s run (a stand pushed from the back at 0.5 s, its SettleMonitor as on_tick) in one loop."""
    push, r = PushSpec.named("back", impulse_Ns, 0.5), Robot.load(robot)
    plant = make_plant(r, "mujoco", disturbances=[push.disturbance(r)], visual_meshes=False)
    plant.reset(r.q_nominal)
    ctrl = standing_controller(r, stepping)
    monitor = (monitor_cls or SettleMonitor)(plant, after_s=push.time_s + PUSH_DURATION_S)
    out = run_loop(plant, r, ctrl, push.time_s + PUSH_DURATION_S + 2.0, scenario="push-trial",
                   on_tick=monitor, compiled=compiled)
    return plant, out, monitor


def test_push_trial_settles_on_the_same_tick_in_both_loops():
    """The push preset's trial: its settle test (SettleMonitor, the loop's on_tick) runs in C++ and stops the loop on
    the tick the Python loop's on_tick stops it: the same rows, settle times and final state."""
    (pa, a, ma), (pb, b, mb) = push_trial_run("talos", 10.0, True), push_trial_run("talos", 10.0, False)
    assert a.extras["loop"] == "C++" and b.extras["loop"] == "Python"
    assert ma.settled_at_s is not None and (ma.settled_at_s, ma.since_s) == (mb.settled_at_s, mb.since_s)
    assert len(a.log) == len(b.log) < 2600 and differing_channels(a, b) == []  # stopped once settled, before the end
    assert np.array_equal(pa.data.qpos, pb.data.qpos) and np.array_equal(pa.data.qvel, pb.data.qvel)


def test_a_replaced_settle_test_runs_in_python():
    class Stricter(SettleMonitor):
        def still(self, v, contacts):
            return False

    _, out, monitor = push_trial_run("talos", 10.0, True, monitor_cls=Stricter)
    assert out.extras["loop"] == "Python" and monitor.settled_at_s is None


def test_the_comparison_finds_a_push_one_substep_longer():
    """Negative control of the pushed runs: the same stand with the push lasting 1 ms longer is told apart."""
    a, b = pushed("talos", 45.0, 0.5, 0.8), pushed("talos", 45.0, 0.5, 0.8)
    (d, bid, p_B, f_W), = b.plant._pushes
    b.plant._pushes[0] = (dataclasses.replace(d, duration_s=d.duration_s + 1e-3), bid, p_B, f_W)
    assert differing_channels(run(a, True), run(b, True)) != []


def test_loops_that_need_python_per_tick_run_in_python():
    """A drag (applied in Python before each substep), state noise, an on_tick callback or a height field: the
    Python loop runs."""
    s = walk(duration_s=0.02)
    s.plant.add_disturbance(Drag(bodies=(s.robot.root_link,), damping_Ns_per_m=1.0, below_height_m=0.1))
    assert run(s, True).extras["loop"] == "Python"
    s = walk(duration_s=0.02)
    assert run(s, True, on_tick=lambda *a: False).extras["loop"] == "Python"
    s = walk(duration_s=0.02)
    s.plant.estimator = StateEstimator(s.robot.nq, s.robot.nv, StateNoise(seed=1))
    assert run(s, True).extras["loop"] == "Python"
    s = walk(duration_s=0.02)
    s.plant.terrain = Terrain([HeightField()])  # a height field's ground height is not in the C++ loop
    assert run(s, True).extras["loop"] == "Python"


# A yawed platform the robot starts on (5 cm), a step beyond it and the stairs preset's flight further on.
BOXES = [Box((0.2, 0.0, 0.025), (2.0, 1.2, 0.05), yaw=0.3), Box((1.5, 0.3, 0.06), (0.4, 0.5, 0.12), yaw=-1.1),
         *Terrain.stairs(start_x=2.0, n_steps=2, rise_m=0.1, run_m=0.4, landing_m=0.6).pieces]


def test_the_c_loops_ground_height_is_the_terrains_to_the_bit():
    """The C++ ground height (module ground_height, what the fall check subtracts) against `Terrain.height` at points
    spread over the boxes, their edges and the flat ground around them, and on flat ground (no box)."""
    terrain = Terrain(BOXES)
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-1.5, 5.5, 4000), rng.uniform(-1.2, 1.2, 4000)
    corners = np.array([[b.center[0] + sx * 0.5 * b.size[0] * np.cos(b.yaw) - sy * 0.5 * b.size[1] * np.sin(b.yaw),
                         b.center[1] + sx * 0.5 * b.size[0] * np.sin(b.yaw) + sy * 0.5 * b.size[1] * np.cos(b.yaw)]
                        for b in BOXES for sx in (-1, 1) for sy in (-1, 1)])
    x, y = np.concatenate([x, corners[:, 0], corners[:, 0] + 1e-12]), np.concatenate([y, corners[:, 1], corners[:, 1]])
    h = loop_module().ground_height(ground_tables(terrain), x, y)
    assert np.array_equal(h, terrain.height(x, y))
    assert len(np.unique(h)) == 5  # 0, the two boxes' tops (5, 12 cm) and the flight's 10 and 20 cm
    assert not loop_module().ground_height(ground_tables(Terrain()), x, y).any()


def on_a_platform(compiled, duration_s=0.8):
    spec = dataclasses.replace(SCENARIOS["stairs"], terrain=lambda seed: Terrain(BOXES[:1]))
    s = Scenario(spec, ScenarioOptions(robot="talos", duration_s=duration_s, goal=(0.6, 0.0, 0.0))).prepare()
    z0 = float(s.plant.true_state()[0][2])
    return s, run(s, compiled), z0


def test_a_walk_on_boxes_logs_the_same_ticks_in_both_loops():
    """The stairs preset's walk, started on the yawed 5 cm platform: it runs in C++ and logs the same rows (the base
    height above the platform, not above z = 0) and ends in the same state as the Python loop."""
    (a, out_a, z0), (b, out_b, _) = on_a_platform(True), on_a_platform(False)
    assert out_a.extras["loop"] == "C++" and out_b.extras["loop"] == "Python"
    assert differing_channels(out_a, out_b) == []
    assert np.array_equal(a.plant.data.qpos, b.plant.data.qpos) and np.array_equal(a.plant.data.qvel, b.plant.data.qvel)
    assert out_a.log.arrays()["base_height_m"][0] == z0 - 0.05  # measured from the platform's top
