"""Any humanoid from its description: every config key reaches the controller, defaults come from the robot's own
model, structure from the kinematic tree, the IK reaches every reachable posture, `locoqp robot check`."""

import pathlib
import re
import shutil

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot, RobotConfigError
from locoqp.robots.controllers import balance_controller, walking_controller
from locoqp.robots.robot import DATA_DIR

ROOT = pathlib.Path(__file__).resolve().parents[1]
G1 = ROOT / "bench" / "configs" / "g1_29dof.toml"


@pytest.fixture()
def atlas_copy(tmp_path):
    for f in ("atlas.toml", "atlas.urdf"):
        shutil.copy(DATA_DIR / "atlas" / f, tmp_path / f)
    return tmp_path / "atlas.toml"


def _with_gains(path, text):
    """The config at ``path`` with ``text`` (one TOML line) set in its [gains] table (replacing that key's line)."""
    s = path.read_text()
    assert "[gains]\n" in s
    key = text.split("=")[0].strip()
    s, n = re.subn(rf"^{re.escape(key)}\s*=.*$", text, s, count=1, flags=re.M)
    if n == 0:
        s = s.replace("[gains]\n", "[gains]\n" + text + "\n", 1)
    path.write_text(s)
    return Robot.load(path)


@pytest.fixture(scope="module")
def atlas():
    return Robot.load("atlas")


@pytest.fixture(scope="module")
def g1():
    return Robot.load(G1)


# ------------------------------------------------------------------------------------ config keys
def _params(robot, walking=False):
    if walking:
        from locoqp.planning import WalkingPlan

        ctrl = walking_controller(robot, WalkingPlan.from_goal(robot, (0.3, 0.0, 0.0)))
        return ctrl, ctrl.wbc.core.params
    ctrl = balance_controller(robot)
    return ctrl, ctrl.wbc.core.params


KEYS = [
    # (TOML line, walking?, what of the controller it sets)
    ("posture_kp = 55.0", False, lambda c, p: np.array(p.kp)[6:]),
    ("posture_kd = 17.0", False, lambda c, p: np.array(p.kd)[6:]),
    ("pelvis_kp = 150.0", False, lambda c, p: np.array(p.kp)[:6]),
    ("pelvis_kd = 25.0", False, lambda c, p: np.array(p.kd)[:6]),
    ("swing_kp = 300.0", True, lambda c, p: c.swing_kp),
    ("swing_kd = 30.0", True, lambda c, p: c.swing_kd),
    ("weights.posture = 0.002", False, lambda c, p: np.array(p.posture_weight)[6:]),
    ("weights.pelvis = 0.05", False, lambda c, p: np.array(p.posture_weight)[3:6]),
    ("weights.force = 1e-6", False, lambda c, p: p.force_weight),
    ("weights.swing = 0.05", True, lambda c, p: np.array(p.posture_weight)[6:]),
    ("weights.pelvis_height = 0.05", False, lambda c, p: np.array(p.posture_weight)[2]),
    ("weights.pelvis_xy = 1e-4", False, lambda c, p: np.array(p.posture_weight)[:2]),
    ("fallback_kp = 50.0", False, lambda c, p: p.fallback_kp),
    ("fallback_kd = 10.0", False, lambda c, p: p.fallback_kd),
    ("weights.com = 3.0", False, lambda c, p: c.planner.S),
    ("weights.com = 3.0", True, lambda c, p: _replan(c).zmp_plan.S(0.0)),
    ("weights.slack = 3.0", False, lambda c, p: p.slack_weight),
    ("slack_bound = 2.0", True, lambda c, p: p.slack_bound_mps2),
    ("contact_velocity_gain = 8.0", True, lambda c, p: p.contact_velocity_gain),
    ("balance_contact_velocity_gain = 30.0", False, lambda c, p: p.contact_velocity_gain),
]


def _replan(ctrl):
    """A re-plan of the walking controller from its robot's nominal state (``plan_to_goal``)."""
    r = ctrl.robot
    return ctrl.plan_to_goal((0.2, 0.0, 0.0), r.q_nominal, np.zeros(r.nv), 0.0)


@pytest.mark.parametrize("line, walking, read", KEYS,
                         ids=[k[0].split(" =")[0] + ("-walking" if k[1] else "") for k in KEYS])
def test_each_gain_key_changes_the_controllers_parameters(atlas, atlas_copy, line, walking, read):
    before = np.asarray(read(*_params(atlas, walking)), dtype=float)
    changed = np.asarray(read(*_params(_with_gains(atlas_copy, line), walking)), dtype=float)
    assert not np.allclose(before, changed), f"{line} did not reach the controller"


def test_the_com_weight_changes_the_balance_torque(atlas, atlas_copy):
    """The COM cost's weight (ZMP LQR Q) changes what the QP commands for a COM moving sideways."""
    v = np.zeros(atlas.nv)
    v[1] = 0.2  # base (and COM) moving sideways, m/s
    taus = []
    for robot in (atlas, _with_gains(atlas_copy, "weights.com = 10.0")):
        ctrl = balance_controller(robot)
        taus.append(ctrl.step(0.0, robot.q_nominal, v))
    assert np.max(np.abs(taus[0] - taus[1])) > 1.0  # N m


def test_the_reference_config_sets_every_gain_and_derives_to_itself():
    """Talos' config is the one source of the gain values: it sets each one, and the derivation at Talos' own COM
    height and mass gives them back (so a robot of Talos' size and mass gets Talos' gains)."""
    from locoqp.robots.config import Gains
    from locoqp.robots.derived import (GAIN_NAMES, REFERENCE_COM_HEIGHT_M, REFERENCE_KNEE_TORQUE_NM,
                                       REFERENCE_MASS_KG, reference_gains, resolve_gains)

    talos = Robot.load("talos")
    assert set(talos.gains_source.values()) == {"config"}
    assert abs(talos.walking_com_height_m - REFERENCE_COM_HEIGHT_M) < 5e-4
    assert abs(talos.mass_kg - REFERENCE_MASS_KG) < 1e-3
    assert _knee_limit_Nm(talos) == REFERENCE_KNEE_TORQUE_NM
    alone = resolve_gains(Gains(), REFERENCE_COM_HEIGHT_M, REFERENCE_MASS_KG, {}, REFERENCE_KNEE_TORQUE_NM)[0]
    gains, weights = reference_gains()
    for k in GAIN_NAMES:
        assert getattr(alone, k) == pytest.approx(gains[k]) == getattr(talos.gains, k), k
    assert alone.weights == pytest.approx(weights) == talos.gains.weights


def _knee_limit_Nm(robot):
    lim = np.minimum(-robot.torque_lower, robot.torque_upper)
    return min(lim[robot.actuated_joint_index(k)] for k in robot.structure.knee_joint.values())


def test_derived_gains_scale_with_the_robot_by_similarity(g1):
    """G1's config sets no gain: each is Talos' carried over by COM height h and mass m. Task gains and the no-slip
    rates keep omega T_c and the damping ratio (kp h, kd sqrt(h), alpha sqrt(h) constant); each QP cost term keeps
    its share (Q h^2, w / h^2 of the angular rows; linear rows and the slack unchanged; eps m^2 constant, G1's knees
    being strong for its weight); the compiled QP holds these values."""
    talos = Robot.load("talos")
    assert set(g1.gains_source.values()) == {"derived"}
    h, m = g1.walking_com_height_m, g1.mass_kg
    h0, m0 = talos.walking_com_height_m, talos.mass_kg
    a, b = g1.gains, talos.gains
    for key in ("contact_velocity_gain", "balance_contact_velocity_gain"):
        assert getattr(a, key) * h**0.5 == pytest.approx(getattr(b, key) * h0**0.5, rel=1e-3), key
    assert a.slack_bound == b.slack_bound and a.weights["slack"] == b.weights["slack"]
    for task in ("posture", "pelvis", "swing", "fallback"):
        kp, kd = getattr(a, f"{task}_kp"), getattr(a, f"{task}_kd")
        assert kp * h == pytest.approx(getattr(b, f"{task}_kp") * h0, rel=1e-3), task
        assert kd * h**0.5 == pytest.approx(getattr(b, f"{task}_kd") * h0**0.5, rel=1e-3), task
        assert kp > getattr(b, f"{task}_kp")  # a smaller robot is faster
    assert a.weights["com"] * h**2 == pytest.approx(b.weights["com"] * h0**2, rel=1e-3)
    for k in ("posture", "pelvis", "swing"):
        assert a.weights[k] / h**2 == pytest.approx(b.weights[k] / h0**2, rel=1e-3), k
    for k in ("pelvis_height", "pelvis_xy"):
        assert a.weights[k] == b.weights[k]
    assert a.weights["force"] * m**2 == pytest.approx(b.weights["force"] * m0**2, rel=1e-3)  # G1's knees are strong
    assert a.pd_kp == pytest.approx(b.pd_kp * (m / m0) * (h / h0), rel=1e-3)
    _, p = _params(g1)
    assert np.array(p.kp)[6] == a.posture_kp and np.array(p.kd)[0] == a.pelvis_kd
    assert p.force_weight == a.weights["force"] and np.array(p.posture_weight)[6] == a.weights["posture"]
    assert (p.slack_weight, p.slack_bound_mps2) == (a.weights["slack"], a.slack_bound)
    assert p.contact_velocity_gain == a.balance_contact_velocity_gain
    assert (p.fallback_kp, p.fallback_kd) == (a.fallback_kp, a.fallback_kd)


def test_the_force_weight_of_weak_knees_is_scaled_by_what_the_knees_hold(atlas):
    """Atlas' knees hold less for its weight than Talos' (tau_k / (m g h) 0.145 against 0.386): its derived force
    weight keeps eps F_k^2 constant, F_k = tau_k / h the force its knee's limit holds at the COM height (with eps m^2
    constant instead, its left knee saturated and it fell to a 0.15 m/s push from the left)."""
    talos = Robot.load("talos")
    F, F0 = _knee_limit_Nm(atlas) / atlas.walking_com_height_m, _knee_limit_Nm(talos) / talos.walking_com_height_m
    assert F / F0 < atlas.mass_kg / talos.mass_kg
    eps = atlas.derived_gains().weights["force"]
    assert eps * F**2 == pytest.approx(talos.gains.weights["force"] * F0**2, rel=1e-3)


def test_derived_pd_scale_is_the_torque_limit_over_the_knees(g1):
    """Without a [gains.pd_scale] table a joint's PD multiplier is min(1, its torque limit / the knee's)."""
    kp, _ = g1.pd_gains()
    lim = np.minimum(-g1.torque_lower, g1.torque_upper)
    knee = min(lim[g1.actuated_joint_index(k)] for k in g1.structure.knee_joint.values())
    assert np.allclose(kp / g1.gains.pd_kp, np.minimum(1.0, lim / knee))
    assert kp.min() < 0.5 * kp.max()  # the wrists are softer than the legs


def test_the_compiled_params_have_no_robot_defaults_of_their_own(atlas):
    """The C++ WholeBodyControllerParams leave the robot's weights and gains unset (NaN): a caller that does not
    give them gets an error naming the field, never a second set of defaults."""
    from locoqp import _control
    from locoqp.control.whole_body import WholeBodyController

    model = WholeBodyController(atlas).model
    p = _control.WholeBodyControllerParams.defaults(model)
    for name in ("force_weight", "fallback_kp", "fallback_kd", "slack_weight", "slack_bound_mps2",
                 "contact_velocity_gain"):
        assert np.isnan(getattr(p, name)), name
    for name in ("posture_weight", "kp", "kd"):
        assert np.all(np.isnan(np.array(getattr(p, name)))), name
    with pytest.raises(ValueError, match="params.posture_weight"):
        p.validate(model)


@pytest.mark.parametrize("key, table", [("com_kp = 40.0", "gains"), ("torso_kd = 1.0", "gains"),
                                        ("weights.torque = 1e-6", "gains")])
def test_removed_keys_are_named_with_the_reason(atlas_copy, key, table):
    with pytest.raises(RobotConfigError, match=r"gains\.(weights\.)?\w+: no longer a config key"):
        _with_gains(atlas_copy, key)


def test_a_urdf_path_that_is_a_directory_is_named(atlas_copy):
    s = atlas_copy.read_text().replace('urdf = "atlas.urdf"', 'urdf = "."')
    atlas_copy.write_text(s)
    with pytest.raises(RobotConfigError, match=r"robot\.urdf: .* is not a file"):
        Robot.load(atlas_copy)


# --------------------------------------------------------------------------- derived defaults
def test_step_limits_scale_with_the_robot_when_not_configured(atlas_copy):
    """Without a [walking] table every limit is derived from the robot's sizes, not Talos' numbers."""
    from locoqp.planning import StepLimits

    s = atlas_copy.read_text()
    atlas_copy.write_text(s[: s.index("[walking]")] + s[s.index("[links]"):])
    r = Robot.load(atlas_copy)
    L = StepLimits.from_robot(r)
    st = r.structure
    assert L.max_step_length_m == pytest.approx(0.37 * st.leg_length_m)
    assert L.max_step_back_m == pytest.approx(0.5 * L.max_step_length_m)
    assert L.foothold_edge_margin_m == pytest.approx(0.19 * st.foot_length_m)  # Atlas' foot: 0.26 m
    assert L.nominal_step_width_m == pytest.approx(st.stance_width_m)
    tc = np.sqrt(r.walking_com_height_m / 9.81)
    assert L.initial_double_support_s == pytest.approx(3.33 * tc)
    assert L.swing_clearance_m == pytest.approx(0.6 * L.swing_height_m)
    # the steepest foothold from the ankle's range: Atlas' aky stands at -0.58 rad in [-1.0, 0.7], akx at 0 in
    # [-0.8, 0.8]
    assert st.ankle_margin_rad == pytest.approx({"pitch": 0.42, "roll": 0.8})
    assert (L.max_foot_pitch_rad, L.max_foot_roll_rad) == pytest.approx((0.41 * 0.42, 0.38 * 0.8))


def test_a_straight_legged_robot_walks_with_bent_knees(g1):
    """G1's nominal pose (the URDF's zero pose) has straight knees; the derived walking height bends them."""
    knee = [g1.model.joints[g1.model.getJointId(g1.structure.knee_joint[s])].idx_q for s in ("left", "right")]
    assert np.all(np.abs(g1.q_nominal[knee]) < 1e-9)
    assert g1.walking_com_height_m < g1.com_height_m - 0.02
    assert np.all(np.abs(g1.walking_posture[knee]) > 0.3)


def test_the_ik_reaches_a_lower_com_from_straight_knees_and_refuses_the_unreachable(g1):
    from locoqp.planning.posture_ik import IkTargets, PostureIk, PostureIkError

    ik = PostureIk.from_robot(g1, q_reference=g1.q_nominal)  # the straight-legged reference
    X = ik.sole_poses(g1.q_nominal)
    feet = {s: (X[s].translation, X[s].rotation) for s in X}
    com = g1.com_nominal_W.copy()
    res = ik.solve(IkTargets(feet, com - [0.0, 0.0, 0.08]), q_init=g1.q_nominal)
    assert res.com_error <= ik.tolerance and res.foot_error <= ik.tolerance
    with pytest.raises(PostureIkError, match="no convergence"):
        ik.solve(IkTargets(feet, com + [0.0, 0.0, 0.3]), q_init=g1.q_nominal)  # 0.3 m above the straight legs


# ------------------------------------------------------------------------------ tree structure
def test_legs_come_from_the_tree_not_joint_names():
    romeo = Robot.load("romeo")  # joint names LHipYaw ... without l_ / left
    assert romeo.leg_joints["left"][:4] == ["LHipYaw", "LHipRoll", "LHipPitch", "LKneePitch"]
    assert romeo.structure.knee_joint == {"left": "LKneePitch", "right": "RKneePitch"}
    assert all(romeo.structure.joint_side[n] == "left" for n in ("LShoulderPitch", "LElbowRoll"))
    assert romeo.structure.joint_roles["TrunkYaw"] == "trunk"


def test_ik_weights_per_chain_match_the_named_rules_on_talos_and_atlas(atlas):
    from locoqp.planning.posture_ik import default_joint_weights

    for robot in (atlas, Robot.load("talos")):
        assert robot.ik_joint_weights == default_joint_weights(robot.joint_names)


def test_mud_hose_and_fall_come_from_geometry(atlas):
    s = atlas.structure
    assert set(atlas.mud_bodies()) == {"l_lleg", "l_talus", "l_foot", "r_lleg", "r_talus", "r_foot"}
    link, offset = atlas.hose_attachment()
    assert link == atlas.root_link and offset[0] < -0.03
    h = atlas.fall_height_m(atlas.q_nominal[2])
    assert h == pytest.approx(atlas.q_nominal[2] - (s.hip_height_m - s.knee_height_m))


# ------------------------------------------------------------------------------ step counting
def test_a_step_counts_as_landed_by_a_load_its_plan_gives_it(atlas):
    """Two steps of one foot in a row: at the second one's lift-off (the first one's settle time) the plan keeps the
    weight on the other foot, so the first step's foot cannot be required to be loaded then; every other step's
    foot carries a good share of the weight at its settle time (the plan's ZMP is the oracle of the load)."""
    from locoqp.planning.footsteps import FootstepPlanner, Side, StepLimits
    from locoqp.scenarios import walking as W

    left, right = W.nominal_feet(atlas)
    planner = FootstepPlanner(StepLimits.from_robot(atlas))
    y = left.position[1] + 0.04  # Atlas' nominal stance is narrower than its min_step_width
    fp = planner.plan_steps(left, right, [(Side.LEFT, left.position[0] + 0.1, y, 0.0),
                                          (Side.LEFT, left.position[0] + 0.2, y, 0.0),
                                          (Side.RIGHT, right.position[0] + 0.2, right.position[1], 0.0)])
    plan = W.build_plan(atlas, fp)
    for i, step in enumerate(fp.steps):
        t = W.settle_time_s(fp.steps, i, fp.t_end_s) - 1e-3  # the tick before it
        s = plan.sample(t)
        assert step.side in s.contacts, i
        p, other = np.asarray(step.position[:2]), s.stance[step.side.other].position[:2]
        share = 1.0 - np.linalg.norm(s.zmp[:2] - p) / np.linalg.norm(other - p)  # the ZMP's way to this foot
        if W.loaded_at_settle(fp.steps, i):
            assert share > 0.25, f"step {i}: its foot carries {share:.2f} of the weight at t = {t:.2f} s"
        else:
            assert share < 0.05, f"step {i}: {share:.2f}"
    assert [W.loaded_at_settle(fp.steps, i) for i in range(3)] == [False, True, True]


# ------------------------------------------------------------------------------- robot check
def test_robot_check_prints_the_card_draws_the_pose_and_walks(tmp_path, capsys):
    from locoqp.cli import main

    assert main(["robot", "check", str(G1), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for text in ("mass 33.341 kg", "walking", "support polygon", "max_step_back_m", "weights", "sole centres",
                 "as the whole-body QP got them", "4/4 steps landed", "max_foot_pitch_rad", "max_foot_roll_rad",
                 "weights.slack", "slack_bound", "contact_velocity_gain", "balance_contact_velocity_gain"):
        assert text in out
    assert (tmp_path / "nominal_pose.png").stat().st_size > 10_000


def test_robot_check_of_a_bad_config_is_one_line_and_exit_2(atlas_copy, capsys):
    from locoqp.cli import main

    atlas_copy.write_text(atlas_copy.read_text().replace('urdf = "atlas.urdf"', 'urdf = "."'))
    assert main(["robot", "check", str(atlas_copy), "--no-smoke"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robot.urdf" in err[0]


# ------------------------------------------------------------------------------------ MJCF input
def test_an_mjcf_that_mujoco_writes_from_atlas_loads_the_same_robot_and_stands(atlas, tmp_path):
    """`[robot] mjcf`: Pinocchio's MJCF parser gives the URDF's model; MuJoCo loads the file itself and it stands."""
    import warnings

    import mujoco

    from locoqp.scenarios.runner import run_loop
    from locoqp.scenarios.standing import StandingController
    from locoqp.simulation import Plant
    from locoqp.simulation.scene import _urdf_for_mujoco

    spec = mujoco.MjSpec.from_string(_urdf_for_mujoco(atlas.urdf_xml, strip_meshes="visual"))
    spec.worldbody.first_body().add_freejoint()
    spec.compile()
    (tmp_path / "atlas.xml").write_text(spec.to_xml())
    cfg = (DATA_DIR / "atlas" / "atlas.toml").read_text().replace('urdf = "atlas.urdf"', 'mjcf = "atlas.xml"')
    (tmp_path / "atlas.toml").write_text(cfg)
    m = Robot.load(tmp_path / "atlas.toml")
    assert m.mjcf_path is not None and (m.nq, m.nv, m.nu) == (atlas.nq, atlas.nv, atlas.nu)
    assert m.mass_kg == pytest.approx(atlas.mass_kg, rel=1e-7)  # MuJoCo writes 6 significant digits
    np.testing.assert_allclose(m.q_nominal, atlas.q_nominal, atol=1e-9)
    np.testing.assert_allclose(m.com_nominal_W, atlas.com_nominal_W, atol=1e-6)
    np.testing.assert_allclose(m.torque_upper, atlas.torque_upper)
    assert np.all(np.isinf(m.velocity_limit))  # MJCF has no joint velocity limits: none, not the URDF stand-in
    assert m.actuated_joint_names == atlas.actuated_joint_names
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plant = Plant(m, visual_meshes=False)
    plant.reset(m.q_nominal)
    out = run_loop(plant, m, StandingController(m), 1.0, scenario="mjcf")
    assert not out.fell
    assert np.linalg.norm(plant.com_W()[:2] - m.com_nominal_W[:2]) < 0.01


def test_an_mjcf_with_another_root_is_named(tmp_path):
    (tmp_path / "a.xml").write_text('<mujoco><worldbody><body name="torso"><freejoint/><geom size="0.1"/>'
                                    '</body></worldbody></mujoco>')
    cfg = (DATA_DIR / "atlas" / "atlas.toml").read_text().replace('urdf = "atlas.urdf"', 'mjcf = "a.xml"')
    (tmp_path / "a.toml").write_text(cfg)
    with pytest.raises(RobotConfigError, match=r"robot\.root_link is 'pelvis' but the root body of a\.xml is 'torso'"):
        Robot.load(tmp_path / "a.toml")


# ------------------------------------------------------------------------------- standing posture
def test_a_straight_legged_robot_balances_in_its_walking_posture(g1, atlas):
    """G1's URDF pose has straight knees: it balances with the knees bent to its walking height (and recovers a
    0.15 m/s push from the front, which its straight-legged pose did not); Atlas balances in its nominal pose."""
    from locoqp.robots.references import standing_posture
    from locoqp.scenarios.pushes import PushSpec
    from locoqp.scenarios.standing import push_trial

    q, h = standing_posture(atlas)
    np.testing.assert_array_equal(q, atlas.q_nominal)
    q, h = standing_posture(g1)
    assert h == pytest.approx(g1.walking_com_height_m)
    assert balance_controller(g1).q_reference == pytest.approx(g1.walking_posture)
    out = push_trial(g1, PushSpec.named("front", 0.15 * g1.mass_kg, 0.5))
    assert out["recovered"], out
