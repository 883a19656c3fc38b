"""Push recovery on the walking tick and the heap: the capture-point check runs every tick without allocating; the
re-plan (an event) allocates, and the tracer sees it. The walk replay and the tracer of test_control_allocation."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

from test_control_allocation import WALK_SCRIPT, needs_tracer, traced_allocations  # noqa: E402

_BUILD = "ctrl = WalkingController(robot, plan)\n"
assert _BUILD in WALK_SCRIPT
# stepping on; "force-replan": a walking trigger of 0.1 um (the replayed states are the plan's own, within about 10 um of its DCM), so that the tick re-plans (and allocates)
STEPPING_SCRIPT = WALK_SCRIPT.replace(_BUILD, _BUILD + (
    "ctrl.enable_stepping(**({'walking_error_m': 1e-7} if 'force-replan' in sys.argv[3:] else {}))\n")) + \
    'print("recoveries", ctrl.recoveries)\n'


@needs_tracer
def test_the_recovery_check_does_not_allocate_over_a_whole_walk(tmp_path):
    allocations, stdout = traced_allocations("talos", tmp_path, "walk", script=STEPPING_SCRIPT)
    assert "recoveries 0" in stdout, stdout  # checked on every tick, never triggered on the planned walk
    assert allocations == [], f"{len(allocations)} heap allocations during the walk, e.g. {allocations[:5]}"


@needs_tracer
def test_the_tracer_sees_the_recovery_replan_allocate(tmp_path):
    """Negative control of the above, and the documented exception: a re-plan on the tick allocates."""
    allocations, stdout = traced_allocations("talos", tmp_path, "walk", "force-replan", script=STEPPING_SCRIPT)
    assert "recoveries 0" not in stdout, stdout
    assert len(allocations) > 0
