"""Robot descriptions: built-ins match their published figures, broken configs fail with a naming error."""

import pathlib
import re
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot, RobotConfigError
from locoqp.robots.robot import DATA_DIR

ATLAS_HEEL_TOE = [(-0.082, 0.0624435, -0.081119), (-0.082, -0.0624435, -0.081119),
                  (0.178, 0.0624435, -0.081119), (0.178, -0.0624435, -0.081119)]


@pytest.fixture(scope="module")
def atlas():
    return Robot.load("atlas")


@pytest.fixture(scope="module")
def talos():
    return Robot.load("talos")


def test_talos_matches_example_robot_data_figures(talos):
    assert (talos.nq, talos.nv, talos.nu) == (39, 38, 32)
    assert talos.mass_kg == pytest.approx(90.272, abs=1e-3)
    assert talos.feet["left"].frame == "left_sole_link" and talos.feet["right"].frame == "right_sole_link"
    # half_sitting from the SRDF: knee 0.859395 rad, and the base height we compute by putting the soles
    # on the ground agrees with the SRDF's root height (1.01927 m) to a millimetre
    assert talos.q_nominal[talos.model.joints[talos.model.getJointId("leg_left_4_joint")].idx_q] == pytest.approx(0.859395)
    assert talos.q_nominal[2] == pytest.approx(1.01927, abs=1e-3)


def test_atlas_matches_reference_figures(atlas):
    m = atlas.model
    assert atlas.mass_kg == pytest.approx(147.72, abs=0.01)
    assert atlas.nv == 34 and atlas.nq == 35 and atlas.nu == 28
    revolute = [j for j in range(2, m.njoints) if m.joints[j].shortname().startswith("JointModelR")]
    assert len(revolute) == 28
    links = {f.name for f in m.frames if f.type == pin.FrameType.BODY}
    assert len(links) == 29
    # limits from the reference (a sample from each chain)
    def lim(n):
        i = atlas.actuated_joint_index(n)
        return atlas.q_lower[i], atlas.q_upper[i], atlas.torque_lower[i], atlas.torque_upper[i]

    assert lim("l_leg_kny") == pytest.approx((0.0, 2.38569, -300.0, 220.0))
    assert lim("l_leg_hpy") == pytest.approx((-1.72072, 0.524821, -260.0, 353.0))
    assert lim("r_leg_hpz") == pytest.approx((-1.22173, 0.174533, -68.0, 105.0))
    assert lim("l_leg_aky") == pytest.approx((-1.0, 0.7, -350.0, 350.0))
    assert lim("l_leg_akx") == pytest.approx((-0.8, 0.8, -130.0, 130.0))
    assert lim("back_bky") == pytest.approx((-0.262, 0.524, -206.843, 206.843))
    assert lim("neck_ay") == pytest.approx((-0.602139, 1.14494, -5.0, 5.0))
    assert lim("r_arm_elx") == pytest.approx((-2.35619, 0.0, -55.0, 55.0))
    # the URDF's effort is the conservative symmetric bound of the asymmetric reference limits
    assert m.effortLimit[m.joints[m.getJointId("l_leg_kny")].idx_v] == pytest.approx(220.0)
    for side in ("left", "right"):
        np.testing.assert_allclose(sorted(map(tuple, atlas.feet[side].contact_points_F)), sorted(ATLAS_HEEL_TOE))


def test_atlas_urdf_is_what_the_generator_writes():
    import subprocess
    import sys

    root = pathlib.Path(__file__).resolve().parents[1]
    gen = root / "tools" / "write_atlas_urdf.py"
    if not gen.exists():
        pytest.skip("tools/ not present (installed package)")
    r = subprocess.run([sys.executable, str(gen), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("name", ["talos", "atlas"])
def test_nominal_pose_stands_feet_flat_with_com_over_support(name, atlas, talos):
    robot = {"atlas": atlas, "talos": talos}[name]
    P = robot.contact_points_world(robot.q_nominal)
    z = np.concatenate([P["left"][:, 2], P["right"][:, 2]])
    assert z.min() == pytest.approx(0.0, abs=1e-9)
    assert z.max() < 5e-3
    c = pin.centerOfMass(robot.model, robot.model.createData(), robot.q_nominal)
    xy = np.vstack([P["left"][:, :2], P["right"][:, :2]])
    assert xy[:, 0].min() < c[0] < xy[:, 0].max() and xy[:, 1].min() < c[1] < xy[:, 1].max()
    assert 0.8 < robot.com_height_m < 1.05
    lo, hi = robot.model.lowerPositionLimit[7:], robot.model.upperPositionLimit[7:]
    assert np.all(robot.q_nominal[7:] >= lo) and np.all(robot.q_nominal[7:] <= hi)


def test_atlas_stance_has_bent_knees(atlas):
    i = atlas.actuated_q_indices[atlas.actuated_joint_index("l_leg_kny")]
    assert atlas.q_nominal[i] > 0.5
    assert 0.9 <= atlas.com_height_m <= 1.02


def test_description_is_plain_and_in_v_order(atlas):
    d = atlas.description()
    assert d["feet"]["left"]["frame"] == "l_foot"
    assert d["torque_lower"].shape == (28,) and d["mu"] == atlas.mu
    # v-order: the actuated v indices increase
    assert np.all(np.diff(d["actuated_v_indices"]) > 0)
    # the URDF string rebuilds the same model
    m2 = pin.buildModelFromXML(d["urdf_xml"], pin.JointModelFreeFlyer())
    assert m2.nv == atlas.nv and sum(i.mass for i in m2.inertias) == pytest.approx(atlas.mass_kg)


def test_talos_urdf_xml_has_no_package_uris(talos):
    assert "package://" not in talos.urdf_xml


def test_unknown_builtin_name_lists_the_builtins():
    with pytest.raises(RobotConfigError, match=r"unknown robot 'nao'.*atlas.*talos"):
        Robot.load("nao")


# ---------------------------------------------------------------------------------- broken configs
@pytest.fixture()
def atlas_copy(tmp_path):
    """A writable copy of the atlas config and URDF."""
    src = DATA_DIR / "atlas"
    for f in ("atlas.toml", "atlas.urdf"):
        shutil.copy(src / f, tmp_path / f)
    return tmp_path / "atlas.toml"


def _edit(path, old, new, count=1):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, count))


def test_loading_copy_by_path_works(atlas_copy):
    r = Robot.load(atlas_copy)
    assert r.nv == 34


def test_missing_foot_frame_is_named(atlas_copy):
    _edit(atlas_copy, 'frame = "l_foot"', 'frame = "l_foot_sole"')
    with pytest.raises(RobotConfigError, match=r"feet\.left\.frame 'l_foot_sole' is not a link or frame"):
        Robot.load(atlas_copy)


def test_unknown_key_is_named(atlas_copy):
    _edit(atlas_copy, "mu = 1.0", "mu = 1.0\nfriction = 0.5")
    with pytest.raises(RobotConfigError, match=r"unknown key\(s\) in \[contact\]: friction"):
        Robot.load(atlas_copy)


def test_unknown_top_level_table_is_named(atlas_copy):
    atlas_copy.write_text(atlas_copy.read_text() + "\n[controller]\nrate = 1000\n")
    with pytest.raises(RobotConfigError, match=r"unknown key\(s\) in \[top level\]: controller"):
        Robot.load(atlas_copy)


def test_foot_without_contact_points_is_named(atlas_copy):
    text = atlas_copy.read_text()
    text = re.sub(r"(\[feet\.right\]\nframe = \"r_foot\"\ncontact_points = )\[.*?\]\]", r"\1[]", text, flags=re.S)
    atlas_copy.write_text(text)
    with pytest.raises(RobotConfigError, match=r"feet\.right\.contact_points: a foot needs at least one contact point"):
        Robot.load(atlas_copy)


def test_zero_mass_link_is_named(atlas_copy):
    urdf = atlas_copy.parent / "atlas.urdf"
    root = ET.parse(urdf).getroot()
    for link in root.findall("link"):
        if link.get("name") == "l_talus":
            link.find("inertial/mass").set("value", "0.0")
            for k in ("ixx", "iyy", "izz"):
                link.find("inertial/inertia").set(k, "0.0")
    ET.ElementTree(root).write(urdf)
    with pytest.raises(RobotConfigError, match=r"joint 'l_leg_aky' moves a body of non-positive mass"):
        Robot.load(atlas_copy)


def test_negative_mass_is_named(atlas_copy):
    _edit(atlas_copy.parent / "atlas.urdf", '<mass value="17.882"/>', '<mass value="-1.0"/>')
    with pytest.raises(RobotConfigError, match=r"link 'pelvis' has mass -1.0 kg"):
        Robot.load(atlas_copy)


def test_missing_required_key_is_named(atlas_copy):
    _edit(atlas_copy, 'root_link = "pelvis"\n', "")
    with pytest.raises(RobotConfigError, match=r"robot\.root_link: missing required key"):
        Robot.load(atlas_copy)


def test_wrong_root_link_is_named(atlas_copy):
    _edit(atlas_copy, 'root_link = "pelvis"', 'root_link = "utorso"')
    with pytest.raises(RobotConfigError, match=r"root_link is 'utorso' but the root link of atlas.urdf is 'pelvis'"):
        Robot.load(atlas_copy)


def test_nominal_joint_outside_limits_is_named(atlas_copy):
    _edit(atlas_copy, "l_leg_kny = 1.11", "l_leg_kny = -0.2")
    with pytest.raises(RobotConfigError, match=r"nominal value of 'l_leg_kny' is -0.2 rad, outside its limits"):
        Robot.load(atlas_copy)


def test_nominal_pose_with_a_lifted_foot_is_rejected(atlas_copy):
    _edit(atlas_copy, "r_leg_kny = 1.11", "r_leg_kny = 1.4")
    with pytest.raises(RobotConfigError, match=r"the (left|right) foot is not flat on the ground"):
        Robot.load(atlas_copy)


def test_unknown_nominal_joint_is_named(atlas_copy):
    _edit(atlas_copy, "l_arm_shx = -1.3", "l_arm_shx = -1.3\nl_arm_shz = 0.1")
    with pytest.raises(RobotConfigError, match=r"nominal\.joints\.l_arm_shz: not a movable joint"):
        Robot.load(atlas_copy)


def test_bad_torque_limit_is_named(atlas_copy):
    _edit(atlas_copy, "l_leg_kny = [-300.0, 220.0]", "l_leg_kny = [220.0, -300.0]")
    with pytest.raises(RobotConfigError, match=r"torque_limits\.l_leg_kny: expected \[lower, upper\]"):
        Robot.load(atlas_copy)


def test_non_positive_friction_is_named(atlas_copy):
    _edit(atlas_copy, "mu = 1.0", "mu = 0.0")
    with pytest.raises(RobotConfigError, match=r"contact\.mu: expected a positive number"):
        Robot.load(atlas_copy)


def test_broken_urdf_xml_is_named(atlas_copy):
    (atlas_copy.parent / "atlas.urdf").write_text("<robot name='x'><link name='a'>")
    with pytest.raises(RobotConfigError, match=r"atlas.urdf: not valid URDF XML"):
        Robot.load(atlas_copy)


def test_missing_urdf_file_is_named(atlas_copy):
    (atlas_copy.parent / "atlas.urdf").unlink()
    with pytest.raises(RobotConfigError, match=r"robot\.urdf: file .*atlas.urdf' does not exist"):
        Robot.load(atlas_copy)


def test_walking_com_height_comes_from_the_config_else_from_the_robot(atlas_copy, talos):
    r = Robot.load(atlas_copy)
    assert r.walking_com_height_m == pytest.approx(1.05)
    assert r.walking_com_height_m > r.com_height_m  # Atlas walks above its bent-knee stance
    assert talos.walking_com_height_m == pytest.approx(talos.com_height_m)  # no [walking] com_height_m
    _edit(atlas_copy, "com_height_m = 1.05\n", "")
    derived = Robot.load(atlas_copy)
    # without the key: raised above the bent-knee stance for the knees (locoqp.robots.statics), toward the 1.05 m
    # that was tuned by hand
    assert derived.com_nominal_W[2] + 0.01 < derived.walking_com_height_m < 1.05


def test_non_positive_walking_com_height_is_named(atlas_copy):
    _edit(atlas_copy, "com_height_m = 1.05", "com_height_m = 0.0")
    with pytest.raises(RobotConfigError, match=r"walking\.com_height_m: expected a positive number"):
        Robot.load(atlas_copy)
