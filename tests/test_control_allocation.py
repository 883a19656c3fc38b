"""The control tick allocates no heap memory (the house rule for the 1 kHz loop).

Checked with glibc's allocation tracer: a subprocess runs with libc_malloc_debug preloaded, and the C++
hook ``WholeBodyControllerCore._run_ticks(..., trace=True)`` calls mtrace()/muntrace() around a loop of
ticks in C++ (no Python in between). The states come from a closed-loop push, so the loop covers both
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
    core._run_ticks(20 if negative_control else 800, 0.0, Q, V, ctrl.mask, sample, ctrl.q_des, zeros, zeros, trace=True,
                    **swing_args)
    if swing:
        assert core.info.swing_mask == 1
    print("paths", {p: paths.count(p) for p in set(paths)})
    """
)


needs_tracer = pytest.mark.skipif(not MALLOC_DEBUG or not sys.platform.startswith("linux"),
                                  reason="needs glibc's libc_malloc_debug")


def traced_allocations(robot, tmp_path, *extra):
    trace = tmp_path / "mtrace.txt"
    env = dict(os.environ, LD_PRELOAD=MALLOC_DEBUG[0], MALLOC_TRACE=str(trace))
    # the subprocess imports the same locoqp as this test (installed package or a development tree)
    import locoqp

    src = pathlib.Path(locoqp.__file__).resolve().parents[1]
    env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", SCRIPT, robot, *extra], env=env, capture_output=True, text=True,
                         timeout=300)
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
