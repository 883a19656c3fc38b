"""The control tick allocates no heap memory (the house rule for the 1 kHz loop).

Checked with glibc's allocation tracer: a subprocess runs with libc_malloc_debug preloaded, and the C++
hooks of the test-only module ``locoqp._control_testing`` (``run_ticks``, ``run_walk``) call mtrace()/muntrace()
around a loop of ticks in C++ (no Python in between). The states come from a closed-loop push, so the loop covers both
the warm-start path and active-set changes. Every malloc/realloc of any library in the process (Pinocchio,
Eigen, the solver) during those ticks shows up in the trace.
"""

import os
import pathlib
import subprocess
import sys
import textwrap

import pytest

MALLOC_DEBUG = [p for p in ("/lib/x86_64-linux-gnu/libc_malloc_debug.so.0", "/usr/lib/x86_64-linux-gnu/libc_malloc_debug.so.0",
                            "/lib/aarch64-linux-gnu/libc_malloc_debug.so.0", "/usr/lib64/libc_malloc_debug.so.0")
                if os.path.exists(p)]

SCRIPT = textwrap.dedent(
    """
    import sys
    import numpy as np
    from locoqp.control import BalanceController
    from locoqp.robots import Robot
    from locoqp.simulation import Plant
    from locoqp.simulation.disturbances import Push

    robot = Robot.load(sys.argv[1])
    swing = "swing" in sys.argv[2:]  # the swing-foot task on every tick too
    negative_control = "negative-control" in sys.argv[2:]  # force ProxQP (which allocates): proves the tracer sees allocations
    plant = Plant(robot, disturbances=[Push((-250.0, 80.0, 0.0), robot.links["torso"], 0.05, 0.1)], visual_meshes=False)
    settings = {"max_iterations": 1, "warm_start": False} if negative_control else None
    ctrl = BalanceController(robot, qp_settings=settings)
    qs, vs, paths = [], [], []
    for k in range(60 if negative_control else 400):
        q, v = plant.state()
        plant.step(ctrl.step(plant.time, q, v))
        qs.append(q)
        vs.append(v)
        paths.append(ctrl.last_info.qp_path)
    assert negative_control or "Fallback" not in paths, paths
    core = ctrl.wbc.core
    sample = ctrl.plan.cpp.sample(0.0)
    Q = np.asfortranarray(np.array(qs).T)
    V = np.asfortranarray(np.array(vs).T)
    zeros = np.zeros(robot.nv)
    swing_args = {}
    if swing:
        from locoqp import _control
        from locoqp.control import WalkingController

        legs = WalkingController(robot).leg_v_indices["left"]
        task = _control.SwingFootTask(ctrl.wbc.model, 0, np.asarray(robot.feet["left"].sole_center_F, float),
                                      [int(i) for i in legs], _control.SwingFootTaskParams(400.0, 40.0))
        core.set_swing_foot_task(task)
        swing_args = {"swing_body": 0, "swing_p_WS": np.array([0.0, 0.1, 0.05]), "swing_R_WF": np.eye(3)}
    from locoqp import _control_testing

    _control_testing.run_ticks(core, 20 if negative_control else 800, 0.0, Q, V, ctrl.mask, sample, ctrl.q_des, zeros,
                               zeros, trace=True, **swing_args)
    if swing:
        assert core.info.swing_mask == 1
    print("paths", {p: paths.count(p) for p in set(paths)})
    """
)


needs_tracer = pytest.mark.skipif(not MALLOC_DEBUG or not sys.platform.startswith("linux"),
                                  reason="needs glibc's libc_malloc_debug")


def traced_allocations(robot, tmp_path, *extra, script=SCRIPT):
    trace = tmp_path / "mtrace.txt"
    env = dict(os.environ, LD_PRELOAD=MALLOC_DEBUG[0], MALLOC_TRACE=str(trace))
    # the subprocess imports the same locoqp as this test (installed package or a development tree)
    import locoqp

    src = pathlib.Path(locoqp.__file__).resolve().parents[1]
    env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")])
    # no timeout: the script ends on its own (a fixed number of ticks); how long it takes depends on the machine
    out = subprocess.run([sys.executable, "-c", script, robot, *extra], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = trace.read_text().splitlines()
    assert lines and lines[0].startswith("= Start"), lines[:3]
    allocations = [ln for ln in lines if ln.startswith("@") and (" + " in ln or " < " in ln or " > " in ln)]
    return allocations, out.stdout


@needs_tracer
@pytest.mark.parametrize("robot", ["talos", "atlas"])
def test_control_tick_does_not_allocate(robot, tmp_path):
    allocations, stdout = traced_allocations(robot, tmp_path)
    assert "ActiveSet" in stdout  # the state sequence did change the active set
    assert allocations == [], f"{len(allocations)} heap allocations during 800 ticks, e.g. {allocations[:5]}"


@needs_tracer
def test_control_tick_with_a_swing_foot_task_does_not_allocate(tmp_path):
    allocations, _ = traced_allocations("atlas", tmp_path, "swing")
    assert allocations == [], f"{len(allocations)} heap allocations during 800 ticks, e.g. {allocations[:5]}"


@needs_tracer
def test_allocation_tracer_sees_the_proxqp_fallback(tmp_path):
    """Negative control: with one active-set iteration allowed, every tick runs ProxQP, which allocates."""
    allocations, stdout = traced_allocations("talos", tmp_path, "negative-control")
    assert "Fallback" in stdout
    assert len(allocations) > 20


# ------------------------------------------------------------------------------------------------ walking
# The walking tick (locoqp._control.WalkingControllerCore: plan sample, support tracker, swing targets, toe-off
# masks, COM-offset estimate, the QP) over whole walks, replayed in C++ by _control_testing.run_walk under the
# tracer. The states are the plan's own posture reference at each tick (so that every tick is a real walking
# QP with contact switches as planned); the measured contact follows the plan except where a walk injects a late
# touch-down (contact seen 40 ms after the planned touch-down), an early one (contact at 75 % of a swing) and a
# re-plan (a second table handed over half-way).
WALK_SCRIPT = textwrap.dedent(
    """
    import dataclasses, sys
    import numpy as np
    from locoqp import _control_testing
    from locoqp.control import WalkingController
    from locoqp.planning.footsteps import StepLimits
    from locoqp.robots import Robot
    from locoqp.scenarios import walking as W
    from locoqp.simulation.terrain import Terrain

    robot = Robot.load(sys.argv[1])
    kind = sys.argv[2]
    negative_control = "negative-control" in sys.argv[3:]
    if kind == "stairs":  # a climb of two risers, the trailing foot pivoting about its toes (toe-off)
        terrain = Terrain.stairs(start_x=0.3, n_steps=1, rise_m=0.1, run_m=0.3, landing_m=1.0, descend=False)
        limits = dataclasses.replace(StepLimits.from_robot(robot), toe_off_pitch_rad=0.15)
        fp, _ = W.plan_footsteps(robot, "goal", goal=(0.7, 0.0, 0.0), height_fn=terrain.height, limits=limits)
        plan = W.build_plan(robot, fp, height_fn=terrain.height)
        assert plan.toe_offs, "the climb plans no toe-off"
    else:
        fp, _ = W.plan_footsteps(robot, "straight", steps=10, speed_mps=0.3)
        plan = W.build_plan(robot, fp)
    ctrl = WalkingController(robot, plan)
    dt = 0.001
    ts = np.arange(plan.t_start_s, plan.t_end_s + 0.2, dt)
    Q = np.empty((robot.nq, ts.size))
    V = np.empty((robot.nv, ts.size))
    contacts = np.empty(ts.size, dtype=np.int32)
    steps = plan.footsteps.steps
    late, early = steps[2], steps[5 % len(steps)]
    for k, t in enumerate(ts):
        s = plan.sample(t)
        Q[:, k], V[:, k] = s.q_des, s.v_des
        c = {side.value for side in s.contacts}
        if kind != "stairs":
            if late.t_touchdown_s <= t < late.t_touchdown_s + 0.04:
                c.discard(late.side.value)
            if early.t_liftoff_s + 0.75 * early.swing_duration_s <= t < early.t_touchdown_s:
                c.add(early.side.value)
        contacts[k] = ("left" in c) | 2 * ("right" in c)
    first = plan.tick_table()
    plan._tick_table = None  # a second table of the same plan, for the re-plan hand-over
    replan = plan.tick_table()
    # warm up untraced: the first ticks establish the warm start; then back to the plan's start
    _control_testing.run_walk(ctrl.core, ts[:5], Q[:, :5], V[:, :5], contacts[:5])
    ctrl.core.set_plan(first)
    n = 50 if negative_control else ts.size
    tau, times, excess, status = _control_testing.run_walk(
        ctrl.core, ts[:n], np.asfortranarray(Q[:, :n]), np.asfortranarray(V[:, :n]), contacts[:n], trace=True,
        replan_tick=n // 2, replan=replan, allocate_each_tick=negative_control)
    ev = [e for _, e in ctrl.events]
    print("ticks", n, "replans", ctrl.replans, "fallbacks", int(np.sum(status != 0)), "max_excess", float(excess.max()))
    print("events", sorted(set(e.split(":")[0] for e in ev)))
    """
)


@needs_tracer
@pytest.mark.parametrize("robot", ["talos", "atlas"])
@pytest.mark.parametrize("kind", ["walk", "stairs"])
def test_walking_tick_does_not_allocate_over_a_whole_walk(robot, kind, tmp_path):
    """walk: 10 steps with a late and an early touch-down and a re-plan; stairs: a climb with toe-off."""
    allocations, stdout = traced_allocations(robot, tmp_path, kind, script=WALK_SCRIPT)
    if kind == "walk":
        for event in ("late_touchdown", "early_touchdown", "touchdown_after_late"):
            assert event in stdout, stdout
    else:
        assert "heel lifts (toe-off)" in stdout, stdout
    assert "replans 2" in stdout  # the untraced restart and the traced hand-over
    assert allocations == [], f"{len(allocations)} heap allocations during the walk, e.g. {allocations[:5]}"


@needs_tracer
def test_allocation_tracer_sees_an_allocation_on_the_walking_tick(tmp_path):
    """Negative control: the same replay with one heap allocation per tick is caught, tick by tick."""
    allocations, _ = traced_allocations("talos", tmp_path, "walk", "negative-control", script=WALK_SCRIPT)
    assert len(allocations) >= 50  # one per tick (the frees are not counted)
