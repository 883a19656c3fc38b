"""Atlas' swing leg keeps its knee bent: in the walking plan at every lift-off, and in closed loop through the swing
after a push while walking (issue 17's walking push grid, sweeps/pushes_walking_stepping_atlas.toml).

At the walking COM height of 1.05 m the trailing leg left the ground nearly straight: the plan's posture (the IK of
the footstep plan) had its knee at 0.29 rad at each lift-off and pitched the pelvis 0.28 rad forward to reach the
trailing foot. Pushed from the front at that instant (180 deg, 40 N s, phase 0.5 of the grid's stride) the pelvis
pitched back by 0.4 rad, the leg straightened (`l_leg_kny` at its 0 rad lower limit for 488 ticks, the hip pitch at
its 0.52 rad upper limit), the foot went back and up instead of forward and the robot fell. The robot's
[walking] com_height_m (robots/data/atlas/atlas.toml) now leaves the knee a margin; these tests fail with the old
1.05 m (seen once: the plan's lift-off knee 0.29 rad < 0.45, pitch 0.28 rad > 0.2; the pushed swing's knee at 0.00).
A few seconds of simulated time."""

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot
from locoqp.scenarios.walking import walking_com_height
from locoqp.sweeps.adapter import trial_scenario

WALK = {"steps": 6, "speed_mps": 0.3}  # the walking push grid's walk
KNEE_AT_LIFTOFF_MIN_RAD = 0.45  # the plan's swing knee at lift-off (was 0.29 at 1.05 m)
PELVIS_PITCH_MAX_RAD = 0.2  # the plan's pelvis pitch, forward or back (was 0.28 at 1.05 m)
KNEE_IN_PUSHED_SWING_MIN_RAD = 0.1  # the closed-loop swing knee after the push (was 0.00, its lower limit)
# the grid's cell 180 deg / phase 0.5 (pushed backwards at the left foot's lift-off, footstep 3), 40 N s
PUSH = {"direction_deg": 180.0, "impulse_Ns": 40.0, "phase": 0.5, "step": 2, "duration_s": 0.1, "stepping": 1}


@pytest.fixture(scope="module")
def atlas():
    return Robot.load("atlas")


def _knee_q_index(robot, side: str) -> int:
    return robot.model.joints[robot.model.getJointId(robot.structure.knee_joint[side])].idx_q


def _pitch(q) -> float:
    """The base's pitch (rad, positive: nose down) from its quaternion q[3:7] (x, y, z, w)."""
    R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    return float(np.arcsin(-R[2, 0]))


def test_planned_swing_knee_is_bent_at_every_liftoff_of_a_walk_that_steps_to_recover(atlas):
    sc = trial_scenario(atlas, "walk", {"push": PUSH}, dict(WALK, duration_s=1.0)).prepare()
    plan = sc.controller.plan
    steps = plan.footsteps.steps
    assert len(steps) >= 6
    pitches = [_pitch(plan.sample(t).q_des) for t in np.arange(plan.t_start_s, plan.t_end_s, 0.02)]
    assert max(abs(p) for p in pitches) <= PELVIS_PITCH_MAX_RAD
    for s in steps:
        q = plan.sample(s.t_liftoff_s + 1e-3).q_des
        assert q[_knee_q_index(atlas, s.side.value)] >= KNEE_AT_LIFTOFF_MIN_RAD, (s.index, s.side)


def test_swing_knee_stays_off_its_limit_when_pushed_at_liftoff(atlas):
    sc = trial_scenario(atlas, "walk", {"push": PUSH}, dict(WALK, duration_s=6.2)).prepare()
    liftoff = sc.controller.plan.footsteps.steps[3]
    assert liftoff.side.value == "left"
    iq = _knee_q_index(atlas, "left")
    knee = []

    def on_tick(t, q, v, tau, contacts):
        if liftoff.t_liftoff_s <= t <= liftoff.t_liftoff_s + 1.2:  # the swing and its (recovery) re-aim
            knee.append(q[iq])
        return False

    res = sc.run(on_tick=on_tick)
    assert res.error is None
    assert not res.metrics.fell
    assert len(knee) > 1000
    assert min(knee) >= KNEE_IN_PUSHED_SWING_MIN_RAD


def test_only_a_flat_walk_that_steps_to_recover_walks_lower(atlas):
    """The lower COM is a flat walk's with push recovery by stepping: a walk without it, or over a terrain (stairs,
    a height field), plans at [walking] com_height_m (the stance knee's torque margin: at 1.02 m 20 cm down the stairs
    fell, at 1.03 m the walk with an unmodeled 10 kg payload)."""
    flat, ground = None, (lambda x, y: 0.0 * x)
    assert walking_com_height(atlas, flat, stepping=True) == pytest.approx(1.0)
    assert walking_com_height(atlas, ground, stepping=True) == pytest.approx(atlas.walking_com_height_m)
    assert walking_com_height(atlas, flat, stepping=False) == pytest.approx(atlas.walking_com_height_m)
    assert atlas.walking_com_height_m == pytest.approx(1.05)
    plain = trial_scenario(atlas, "walk", {}, dict(WALK, duration_s=1.0)).prepare()
    assert plain.controller.plan.com_height_m == pytest.approx(atlas.walking_com_height_m)
    stairs = trial_scenario(atlas, "stairs", {"push": PUSH}, {"duration_s": 1.0}).prepare()
    assert stairs.controller.plan.com_height_m == pytest.approx(atlas.walking_com_height_m)
