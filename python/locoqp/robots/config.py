"""The robot config file (TOML): schema, parsing and validation of the file itself.

A robot is a URDF plus one TOML file. Paths in the file are relative to the TOML file, or
``package://<pkg>/...`` URIs resolved against the package directories (see :func:`resolve_path`).
Every key is checked: an unknown key, a missing required key or a value of the wrong type or range is a
:class:`RobotConfigError` naming the file and the field. Checks that need the URDF (frames and joints
exist, masses are positive, the nominal pose stands) are done by :class:`locoqp.robots.Robot`.

Schema (units: m, rad, N, N m, s; ``[...]`` = table, ``?`` = optional with the default shown)::

    [robot]
    name        = "atlas"                  # str
    urdf        = "atlas.urdf"             # path or package:// URI (a file) ...
    mjcf        = "atlas.xml"              # ... or a MuJoCo MJCF file instead (exactly one of urdf, mjcf)
    root_link   = "pelvis"                 # the URDF root link: gets the free-flyer (floating base) joint
    package_dirs = []                      # ? extra folders to resolve package:// URIs against

    [feet.left] / [feet.right]             # both required
    frame          = "l_foot"              # a URDF link or frame name
    contact_points = [[x, y, z], ...]      # >= 1 points in that frame, m (the QP's point contacts)

    [contact]
    mu = 0.8                               # Coulomb friction coefficient, > 0

    [nominal]                              # the standing configuration; unnamed joints are 0
    joints      = { name = value, ... }    # ? joint values, rad
    srdf        = "package://.../x.srdf"   # ? take joint values from this SRDF group_state ...
    srdf_state  = "half_sitting"           # ? ... of this name (joints = {...} then overrides single values)
    com_height  = 0.95                     # ? COM height reference for walking, m (default: the nominal pose's)
    base_yaw    = 0.0                      # ? yaw of the root link, rad, so that the robot faces +x (default: the
                                           #   SRDF state's root_joint orientation if it has one, else 0)
    # The base is always placed so that the lowest contact point is at z = 0 (feet on flat ground).

    [actuation]
    joints        = "all"                  # ? "all" movable joints, or a list of names (others are passive)
    [actuation.torque_limits]              # ? overrides of the URDF effort: name = limit | [lower, upper]
    l_leg_kny = [-300.0, 220.0]

    [gains]                                # controller gains, all ?: each one left out is derived from the
                                           #   robot (locoqp.robots.derived.resolve_gains: Talos' values, the
                                           #   reference, carried over by COM height, mass and knee torque); shown: Talos'
    posture_kp = 40.0, posture_kd = 12.0   # joint posture task, 1/s^2, 1/s (WholeBodyController joint_kp/kd)
    pelvis_kp = 100.0, pelvis_kd = 20.0    # floating-base posture task (base_kp/kd)
    swing_kp = 400.0, swing_kd = 40.0      # swing foot task-space PD (WalkingController swing_kp/kd)
    pd_kp = 1500.0, pd_kd = 30.0           # joint-space PD hold of the simulated robot without the QP
                                           #   (Robot.pd_gains: plant tests, bench_sim), N m/rad, N m s/rad
    fallback_kp = 100.0, fallback_kd = 20.0  # the whole-body controller's gravity-PD fallback (a failed QP and
                                           #   no recent optimal torque), 1/s^2, 1/s
    contact_velocity_gain = 5.0            # alpha (1/s) of the no-slip rows J q_ddot + J_dot v = -alpha J v + eta
                                           #   while walking (WholeBodyController, WalkingController)
    balance_contact_velocity_gain = 20.0   # the same for the standing BalanceController (a stiffer hold of the feet)
    slack_bound = 1.0                      # eta_max (m/s^2) of the no-slip rows' slack eta
    [gains.weights]                        # QP cost weights (all ?, derived likewise; shown: Talos')
    com = 1.0                              # ZMP tracking weight Q = com * I of the ZMP LQR (1/m^2)
    posture = 0.001                        # w of the joint posture rows
    pelvis = 0.01                          # w of the base orientation rows
    pelvis_height = 0.01                   # w of the base height row
    pelvis_xy = 1e-5                       # w of the base x, y rows (small: the ZMP LQR moves the COM)
    swing = 0.01                           # w of the leg joints' rows while walking (the swing foot task)
    slack = 10.0                           # w_eta on the no-slip rows' slack |eta|^2 ((m/s^2)^-2)
    force = 1e-8                           # eps on the friction-cone coordinates |beta|^2 (N^-2)
    [gains.pd_scale]                       # ? per-joint multipliers of pd_kp/pd_kd: name = factor (derived:
                                           #   the joint's torque limit over the knee's, at most 1)

    [walking]                              # step limits and timing (all ?; default derived from the robot,
                                           #   see locoqp.robots.derived: leg length, foot size, stance width)
    max_step_length, max_step_back, max_step_width, min_step_width, nominal_step_width  # m
    max_step_yaw                           # rad
    max_step_height, swing_height, swing_clearance  # m
    foothold_edge_margin, flatness_tolerance        # m
    single_support_s, double_support_s, initial_double_support_s, final_double_support_s  # s
    max_foot_pitch, max_foot_roll          # rad: steepest foothold slope (default: from the ankle's range)
    com_height_m                           # COM height above the support plane while walking, m
                                           #   (default: from leg reach, locoqp.robots.derived.walking_com_height)
    stepping_com_height_m                  # ? the same for a walk on flat ground that recovers from pushes by
                                           #   stepping, m (default: com_height_m; scenarios.walking.walking_com_height)
    toe_off_pitch = 0.0, toe_off_duration_s = 0.3  # heel lift (rad) of the trailing foot when climbing
                                           #   and its duration (0: no toe-off; see planning.toe_off)
    toe_landing_pitch = 0.0                # toes-down pitch (rad) of a foot landing on a lower tread (0: flat)
    step_down_double_support_s = 0.0       # least double support (s) after a step down (0: double_support_s)
    step_down_zmp_shift = 0.0              # ZMP ahead of the stance foot's centre (m) while a foot steps down
    climb_zmp_back = 0.0                   # ZMP behind the stance foot's centre (m) while the trailing foot climbs

    [links]                                # ? URDF links that scenarios refer to by role
    left_hand = "...", right_hand = "...", torso = "..."
"""

from __future__ import annotations

import math
import os
import pathlib
import sys
from dataclasses import dataclass, field

from locoqp.errors import LocoqpInputError
from locoqp.vocabulary import FOOT_NAMES

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class RobotConfigError(LocoqpInputError):
    """A robot config file or its URDF is invalid. The message names the file, the field and what was expected."""


# Optional [links] table: URDF links that scenarios refer to by their role (payloads at a hand, pushes at
# the torso). A scenario that needs a role the config lacks says so.
LINK_ROLES = ("left_hand", "right_hand", "torso")


@dataclass(frozen=True)
class FootConfig:
    frame: str
    contact_points: tuple  # ((x, y, z), ...) in the foot frame, m


@dataclass(frozen=True)
class Gains:
    """Controller gains and QP weights as the config gives them (see the module doc for units). None (a missing
    weight): derived from the robot (`locoqp.robots.derived.resolve_gains`, Talos' values carried over by the
    robot's size and mass), their one source. `Robot.gains` holds the resolved values."""

    posture_kp: float | None = None
    posture_kd: float | None = None
    pelvis_kp: float | None = None
    pelvis_kd: float | None = None
    swing_kp: float | None = None
    swing_kd: float | None = None
    pd_kp: float | None = None
    pd_kd: float | None = None
    fallback_kp: float | None = None
    fallback_kd: float | None = None
    contact_velocity_gain: float | None = None
    balance_contact_velocity_gain: float | None = None
    slack_bound: float | None = None
    weights: dict = field(default_factory=dict)  # QP weight name (WEIGHT_NAMES) -> value; a missing one is derived
    pd_scale: dict = field(default_factory=dict)  # joint name -> multiplier of pd_kp and pd_kd; missing: derived


WEIGHT_NAMES = ("com", "posture", "pelvis", "pelvis_height", "pelvis_xy", "swing", "slack", "force")
# keys that were documented but never read by any controller: a config naming them gets this reason
REMOVED_KEYS = {
    "com_kp": "the COM is driven by the ZMP LQR (its weight: gains.weights.com), not a PD",
    "com_kd": "the COM is driven by the ZMP LQR (its weight: gains.weights.com), not a PD",
    "torso_kp": "the torso follows the joint posture task (gains.posture_kp)",
    "torso_kd": "the torso follows the joint posture task (gains.posture_kd)",
    "weights.torso": "the torso follows the joint posture task (gains.weights.posture)",
    "weights.torque": "the QP has no torque cost (torques are bounded by the limits)",
}


@dataclass(frozen=True)
class WalkingLimits:
    """The [walking] table as written: None = derive from the robot (`locoqp.robots.derived`)."""

    max_step_length: float | None = None
    max_step_back: float | None = None
    max_step_width: float | None = None
    min_step_width: float | None = None
    nominal_step_width: float | None = None
    max_step_yaw: float | None = None
    max_step_height: float | None = None
    swing_height: float | None = None
    swing_clearance: float | None = None
    foothold_edge_margin: float | None = None
    flatness_tolerance: float | None = None
    max_foot_pitch: float | None = None  # rad: steepest foothold pitch (None: from the ankle pitch joints' range)
    max_foot_roll: float | None = None  # rad: steepest foothold roll (None: from the ankle roll joints' range)
    single_support_s: float | None = None
    double_support_s: float | None = None
    initial_double_support_s: float | None = None
    final_double_support_s: float | None = None
    com_height_m: float | None = None  # walking COM height above the support plane (None: from leg reach)
    # m: the walking COM height of a walk on flat ground that recovers from pushes by stepping (None: com_height_m);
    # a lower one leaves the swing knee a bend for a step the plan did not have
    stepping_com_height_m: float | None = None
    # m: a push-recovery step taken from a walk at most this wide, between the sole centres (None: as wide as the
    # hips' abduction allows, locoqp.control.walking.recovery_step_width_m; recovery_planner.hpp)
    max_recovery_step_width: float | None = None
    # m: the steps of such a recovery after its first one at most this wide (None: as the first;
    # RecoveryPlannerParams.walking_follow_up_max_step_width_m)
    max_follow_up_recovery_step_width: float | None = None
    # s: the first weight shift of the walk re-planned to the goal after a recovery that left the feet wider apart
    # sideways than max_step_width (None: initial_double_support_s); a shorter one lifts the far foot while the COM is
    # still on its way to the stance foot (locoqp.scenarios.walking)
    wide_stance_initial_double_support_s: float | None = None
    toe_off_pitch: float = 0.0  # rad: heel lift of the trailing foot when climbing (0: none; see planning.toe_off)
    toe_off_duration_s: float = 0.3
    toe_landing_pitch: float = 0.0  # rad: toes-down pitch of a foot landing on a lower tread (0: flat landing)
    step_down_double_support_s: float = 0.0  # s: least double support after a step down (0: double_support_s)
    step_down_zmp_shift: float = 0.0  # m: ZMP ahead of the stance foot's centre in the single support of a step down
    climb_zmp_back: float = 0.0  # m: ZMP behind the upper stance foot's centre while the trailing foot climbs a riser


# [walking] keys that may be zero
_WALKING_NONNEGATIVE = ("max_step_height", "min_step_width", "toe_off_pitch", "toe_landing_pitch",
                        "step_down_double_support_s", "step_down_zmp_shift", "climb_zmp_back", "max_step_back", "swing_clearance",
                        "foothold_edge_margin", "flatness_tolerance", "double_support_s")


@dataclass(frozen=True)
class RobotConfig:
    """The parsed TOML file (paths resolved, types and ranges checked; nothing checked against the URDF yet)."""

    path: pathlib.Path
    name: str
    urdf_path: pathlib.Path  # the URDF, or the MJCF file when mjcf is True
    root_link: str
    package_dirs: tuple
    feet: dict  # "left"/"right" -> FootConfig
    mu: float
    nominal_joints: dict
    srdf_path: pathlib.Path | None
    srdf_state: str | None
    com_height: float | None
    actuated: tuple | None  # None = all movable joints
    torque_limits: dict  # name -> (lower, upper)
    gains: Gains
    walking: WalkingLimits
    links: dict = field(default_factory=dict)  # role (LINK_ROLES) -> URDF link name
    mjcf: bool = False  # urdf_path is an MJCF file ([robot] mjcf)
    base_yaw: float | None = None  # nominal yaw of the root link, rad (None: the SRDF state's root_joint, else 0)


def default_package_dirs() -> list[pathlib.Path]:
    """Folders searched for ``package://<pkg>/...``: ``<prefix>/share`` of each cmeel prefix on sys.path
    (where example-robot-data installs), then ``$ROS_PACKAGE_PATH``."""
    dirs = []
    for p in sys.path:
        share = pathlib.Path(p) / "cmeel.prefix" / "share"
        if share.is_dir() and share not in dirs:
            dirs.append(share)
    for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if p:
            dirs.append(pathlib.Path(p))
    return dirs


def resolve_path(value: str, base_dir: pathlib.Path, package_dirs, where: str) -> pathlib.Path:
    """A path from the config: absolute, relative to ``base_dir``, or ``package://pkg/rest`` looked up as
    ``<dir>/pkg/rest`` in ``package_dirs``. Raises RobotConfigError (naming ``where``) if it does not exist."""
    if value.startswith("package://"):
        rest = value[len("package://") :].lstrip("/")
        for d in package_dirs:
            cand = pathlib.Path(d) / rest
            if cand.exists():
                return cand.resolve()
        raise RobotConfigError(
            f"{where}: {value!r} not found in the package directories "
            f"{[str(d) for d in package_dirs]} (is the package installed, e.g. example-robot-data?)"
        )
    p = pathlib.Path(value)
    if not p.is_absolute():
        p = base_dir / p
    if not p.exists():
        raise RobotConfigError(f"{where}: file {str(p)!r} does not exist")
    return p.resolve()


class _Table:
    """A TOML table whose keys are consumed one by one; `finish` reports any key left (unknown)."""

    def __init__(self, data, where: str, file: pathlib.Path):
        if not isinstance(data, dict):
            raise RobotConfigError(f"{file}: [{where}] must be a table, got {type(data).__name__}")
        self.data = dict(data)
        self.where = where
        self.file = file

    def _name(self, key):
        return f"{self.file}: {self.where}.{key}" if self.where else f"{self.file}: {key}"

    def error(self, key, msg):
        return RobotConfigError(f"{self._name(key)}: {msg}")

    def has(self, key):
        return key in self.data

    def take(self, key, kind, default=..., *, positive=False, nonnegative=False):
        if key not in self.data:
            if default is ...:
                raise self.error(key, f"missing required key (expected {kind.__name__ if isinstance(kind, type) else kind})")
            return default
        value = self.data.pop(key)
        if kind is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise self.error(key, f"expected a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise self.error(key, f"expected a finite number, got {value!r}")
            if positive and not value > 0:
                raise self.error(key, f"expected a positive number, got {value!r}")
            if nonnegative and not value >= 0:
                raise self.error(key, f"expected a non-negative number, got {value!r}")
        elif kind is str:
            if not isinstance(value, str) or not value:
                raise self.error(key, f"expected a non-empty string, got {value!r}")
        elif kind is dict:
            if not isinstance(value, dict):
                raise self.error(key, f"expected a table, got {value!r}")
        elif kind is list:
            if not isinstance(value, list):
                raise self.error(key, f"expected a list, got {value!r}")
        return value

    def sub(self, key, required=True):
        if key not in self.data:
            if required:
                raise self.error(key, "missing required table")
            return _Table({}, f"{self.where}.{key}" if self.where else key, self.file)
        value = self.data.pop(key)
        return _Table(value, f"{self.where}.{key}" if self.where else key, self.file)

    def finish(self, allowed=None):
        if self.data:
            keys = ", ".join(sorted(self.data))
            hint = f" (allowed: {', '.join(sorted(allowed))})" if allowed else ""
            raise RobotConfigError(f"{self.file}: unknown key(s) in [{self.where or 'top level'}]: {keys}{hint}")


def _number_table(t: _Table, what: str, positive=False) -> dict:
    out = {}
    for key in list(t.data):
        out[key] = t.take(key, float, positive=positive)
    return out


def _point(value, t: _Table, key, i):
    if (
        not isinstance(value, list)
        or len(value) != 3
        or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in value)
    ):
        raise t.error(key, f"point {i} must be [x, y, z] (3 finite numbers, m), got {value!r}")
    return tuple(float(x) for x in value)


def parse_config(path: str | pathlib.Path) -> RobotConfig:
    """Parse and check a robot TOML file (see the module docstring for the schema)."""
    path = pathlib.Path(path)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise RobotConfigError(f"robot config {str(path)!r} {what} (expected a .toml file or a built-in name)")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:  # TOML is UTF-8 text
        raise RobotConfigError(f"{path}: not valid TOML: {e}") from None
    path = path.resolve()
    base = path.parent
    top = _Table(data, "", path)

    rob = top.sub("robot")
    name = rob.take("name", str)
    extra_dirs = rob.take("package_dirs", list, [])
    pkg_dirs = []
    for d in extra_dirs:
        if not isinstance(d, str):
            raise rob.error("package_dirs", f"expected a list of folder paths, got {d!r}")
        p = pathlib.Path(d)
        pkg_dirs.append(p if p.is_absolute() else base / p)
    pkg_dirs += default_package_dirs()
    if rob.has("urdf") and rob.has("mjcf"):
        raise rob.error("mjcf", "give either robot.urdf or robot.mjcf, not both")
    model_key = "mjcf" if rob.has("mjcf") else "urdf"
    urdf_path = resolve_path(rob.take(model_key, str), base, pkg_dirs, f"{path}: robot.{model_key}")
    if not urdf_path.is_file():
        raise rob.error(model_key, f"{str(urdf_path)!r} is not a file (expected the robot's {model_key.upper()} file)")
    root_link = rob.take("root_link", str)
    rob.finish({"name", "urdf", "mjcf", "root_link", "package_dirs"})

    feet_t = top.sub("feet")
    feet = {}
    for side in FOOT_NAMES:
        ft = feet_t.sub(side)
        frame = ft.take("frame", str)
        pts = ft.take("contact_points", list)
        if len(pts) == 0:
            raise ft.error("contact_points", "a foot needs at least one contact point [x, y, z] in its frame (m), got []")
        pts = tuple(_point(p, ft, "contact_points", i) for i, p in enumerate(pts))
        ft.finish({"frame", "contact_points"})
        feet[side] = FootConfig(frame, pts)
    feet_t.finish(set(FOOT_NAMES))

    ct = top.sub("contact")
    mu = ct.take("mu", float, positive=True)
    ct.finish({"mu"})

    nt = top.sub("nominal", required=False)
    joints_t = nt.sub("joints", required=False)
    nominal_joints = _number_table(joints_t, "nominal.joints")
    srdf_path = None
    srdf_state = None
    if nt.has("srdf"):
        srdf_path = resolve_path(nt.take("srdf", str), base, pkg_dirs, f"{path}: nominal.srdf")
        if not srdf_path.is_file():
            raise nt.error("srdf", f"{str(srdf_path)!r} is not a file (expected the robot's SRDF file)")
        srdf_state = nt.take("srdf_state", str)
    elif nt.has("srdf_state"):
        raise nt.error("srdf_state", "given without nominal.srdf (the SRDF file to read it from)")
    com_height = nt.take("com_height", float, None, positive=True)
    base_yaw = nt.take("base_yaw", float, None)
    nt.finish({"joints", "srdf", "srdf_state", "com_height", "base_yaw"})

    at = top.sub("actuation", required=False)
    actuated = None
    if at.has("joints"):
        value = at.data["joints"]
        if value == "all":
            at.take("joints", str)
        else:
            value = at.take("joints", list)
            if not value or not all(isinstance(v, str) for v in value):
                raise at.error("joints", f'expected "all" or a non-empty list of joint names, got {value!r}')
            if len(set(value)) != len(value):
                raise at.error("joints", "joint names repeat")
            actuated = tuple(value)
    tl = at.sub("torque_limits", required=False)
    torque_limits = {}
    for key in list(tl.data):
        v = tl.data.pop(key)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if not v > 0:
                raise tl.error(key, f"a symmetric torque limit must be positive (N m), got {v!r}")
            torque_limits[key] = (-float(v), float(v))
        elif (
            isinstance(v, list)
            and len(v) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)
        ):
            lo, hi = float(v[0]), float(v[1])
            if not (lo < hi) or not (lo <= 0.0 <= hi):
                raise tl.error(key, f"expected [lower, upper] with lower < upper and lower <= 0 <= upper (N m), got {v!r}")
            torque_limits[key] = (lo, hi)
        else:
            raise tl.error(key, f"expected a positive number or [lower, upper] (N m), got {v!r}")
    at.finish({"joints", "torque_limits"})

    gt = top.sub("gains", required=False)
    for key in list(gt.data):
        if key in REMOVED_KEYS:
            raise gt.error(key, f"no longer a config key: {REMOVED_KEYS[key]}")
    scalar_keys = [k for k in Gains.__dataclass_fields__ if k not in ("weights", "pd_scale")]
    gvals = {key: gt.take(key, float, None, nonnegative=True) for key in scalar_keys}
    wt = gt.sub("weights", required=False)
    weights = {}
    for key in list(wt.data):
        if f"weights.{key}" in REMOVED_KEYS:
            raise wt.error(key, f"no longer a config key: {REMOVED_KEYS['weights.' + key]}")
        if key not in WEIGHT_NAMES:
            raise wt.error(key, f"unknown QP weight (allowed: {', '.join(sorted(WEIGHT_NAMES))})")
        weights[key] = wt.take(key, float, positive=True)
    st = gt.sub("pd_scale", required=False)
    pd_scale = _number_table(st, "gains.pd_scale", positive=True)
    gt.finish(set(gvals) | {"weights", "pd_scale"})
    gains = Gains(**gvals, weights=weights, pd_scale=pd_scale)

    wk = top.sub("walking", required=False)
    wdef = WalkingLimits()
    wvals = {k: wk.take(k, float, getattr(wdef, k), positive=k not in _WALKING_NONNEGATIVE, nonnegative=True)
             for k in WalkingLimits.__dataclass_fields__}
    wk.finish(set(WalkingLimits.__dataclass_fields__))
    walking = WalkingLimits(**wvals)
    lo_w, nom_w, hi_w = walking.min_step_width, walking.nominal_step_width, walking.max_step_width
    if lo_w is not None and hi_w is not None and lo_w > hi_w:
        raise RobotConfigError(f"{path}: walking.min_step_width ({lo_w}) > walking.max_step_width ({hi_w})")
    if nom_w is not None and ((lo_w is not None and nom_w < lo_w) or (hi_w is not None and nom_w > hi_w)):
        raise RobotConfigError(f"{path}: walking.nominal_step_width must lie in [min_step_width, max_step_width]")

    lk = top.sub("links", required=False)
    links = {key: lk.take(key, str, None) for key in LINK_ROLES}
    lk.finish(set(LINK_ROLES))
    links = {k: v for k, v in links.items() if v is not None}

    top.finish({"robot", "feet", "contact", "nominal", "actuation", "gains", "walking", "links"})
    return RobotConfig(
        path=path,
        name=name,
        urdf_path=urdf_path,
        root_link=root_link,
        package_dirs=tuple(pkg_dirs),
        feet=feet,
        mu=mu,
        nominal_joints=nominal_joints,
        srdf_path=srdf_path,
        srdf_state=srdf_state,
        com_height=com_height,
        actuated=actuated,
        torque_limits=torque_limits,
        gains=gains,
        walking=walking,
        links=links,
        mjcf=model_key == "mjcf",
        base_yaw=base_yaw,
    )
