"""Walking scenarios: plans for each route, the closed-loop adapter and the walking metrics.

Routes (all start from the robot's nominal stance at the origin, heading +x, standing on the terrain):

* ``straight``: ``n`` steps forward at a speed (the step length is speed x step period; above the
  robot's step length the step timing is shortened, down to `min_single_support_s`).
* ``goal``: steps to a goal pose (x, y, yaw): turn in place if the goal lies far off the heading, walk a
  curve, turn to the goal yaw (``FootstepPlanner.plan_to_goal``).
* ``turn``: a turn in place by ``TURN_IN_PLACE_RAD`` first, then a curve from that heading to the goal.
* ``side``: side steps to (0, y).

The adapter (:class:`WalkingScenarioController`) feeds the plant's measured foot contact (net normal
force above ``contact_threshold_N``) to the `WalkingController`, and records for each planned step when
it touched down and where (the true sole centre when the step's stance ends), so a run reports steps
completed, landing errors and the final error to the goal.

The goal pose is the one of the footstep planner's body frame: midway between the two sole centres,
their mean yaw. ``goal_error_m`` is the horizontal distance of the final (true) feet midpoint to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from locoqp.control.walking import SteppingOutputs
from locoqp.errors import LocoqpInputError
from locoqp.planning.footsteps import FootstepPlanner, FootstepPlanningError, StepLimits
from locoqp.planning.posture_ik import PostureIk, PostureIkError
from locoqp.planning.walking_plan import WalkingPlan
from locoqp.robots.controllers import walking_controller
from locoqp.robots.references import zmp_planner
from locoqp.robots.robot import convex_hull_2d
from locoqp.robots.structure import pendulum_time_s
from locoqp.scenarios.runner import run_loop
from locoqp.simulation.disturbances import Drag
from locoqp.simulation.plant import Plant
from locoqp.simulation.terrain import HeightField
from locoqp.vocabulary import FootPose, Side, wrap_angle

MIN_SINGLE_SUPPORT_TC = 1.0  # the shortest single support, in pendulum time constants (min_single_support_s)
TURN_IN_PLACE_RAD = -0.6
SETTLE_S = 1.0  # simulated time after the plan's end
RECOVERY_SETTLE_S = 0.5  # after a recovery step is down, before walking on to the goal
REPLAN_RETRY_S = 0.25  # a re-plan to the goal that failed is tried again this much later (not on every tick)
RECOVERY_EXTRA_S = 8.0  # simulated time added to a walk that may step to recover: the recovery, then the walk re-planned
# to the goal (its closing step, initial and final double supports; at 4 s the last step of Atlas had not settled)
MUD_DAMPING_NS_PER_M = 60.0  # per link (shin, ankle, foot of each leg)
MUD_DEPTH_M = 0.3


class WalkingScenarioError(LocoqpInputError):
    """A walking route that cannot be planned with the options given (the message says why)."""


# ----------------------------------------------------------------------------------------------- plans
def nominal_feet(robot, height_fn=None) -> tuple:
    """(left, right) FootPose of the soles in the robot's nominal pose; with a terrain ``height_fn(x, y)``
    the soles stand on it (each sole centre raised to the terrain height under it: a walk may start on a
    platform)."""
    X = PostureIk.from_robot(robot).sole_poses(robot.q_nominal)
    feet = []
    for s in ("left", "right"):
        p = np.array(X[s].translation, dtype=float)
        if height_fn is not None:
            p[2] += float(height_fn(p[0], p[1]))
        feet.append(FootPose(Side(s), p, float(pin.rpy.matrixToRpy(X[s].rotation)[2])))
    return tuple(feet)


def min_single_support_s(robot) -> float:
    """The shortest single support a fast straight walk may use (s): ``MIN_SINGLE_SUPPORT_TC`` pendulum time
    constants sqrt(h / g) of the robot's walking COM height h (Talos 0.30 s, Atlas 0.33 s)."""
    return MIN_SINGLE_SUPPORT_TC * pendulum_time_s(robot.walking_com_height_m)


def straight_limits(robot, speed_mps: float, step_length_m: float | None = None) -> StepLimits:
    """Step limits whose timing and length walk at ``speed_mps``; raises WalkingScenarioError beyond the robot.

    Without ``step_length_m`` the configured timing is kept while speed x step period is within 95 % of the
    longest step; above, the steps are 95 % of the longest one and the period shrinks (same single / double
    support ratio). With ``step_length_m`` (at most the longest step) the period is step_length_m / speed_mps.
    Either way the single support may not fall below `min_single_support_s`."""
    L = StepLimits.from_robot(robot)
    if not (math.isfinite(speed_mps) and speed_mps > 0):
        raise WalkingScenarioError(f"--speed must be positive, got {speed_mps}")
    T = L.single_support_s + L.double_support_s
    if step_length_m is None:
        if speed_mps * T <= 0.95 * L.max_step_length_m:
            return L
        step_length_m = 0.95 * L.max_step_length_m
    elif not (math.isfinite(step_length_m) and 0 < step_length_m <= L.max_step_length_m):
        raise WalkingScenarioError(
            f"step_length_m must be in (0, max_step_length_m={L.max_step_length_m:.3f}], got {step_length_m}")
    T_new = step_length_m / speed_mps
    ss = L.single_support_s * T_new / T
    ss_min = min_single_support_s(robot)
    if ss < ss_min - 1e-12:
        vmax = step_length_m / (ss_min * T / L.single_support_s)
        raise WalkingScenarioError(
            f"--speed {speed_mps} m/s is beyond {robot.name}'s walking limits (at most {vmax:.2f} m/s: steps of "
            f"{step_length_m:.2f} m with single support >= {ss_min:.3f} s)")
    return StepLimits.from_robot(robot, single_support_s=ss, double_support_s=L.double_support_s * T_new / T)


def plan_footsteps(robot, route: str, *, steps: int = 10, speed_mps: float = 0.2, goal=None, height_fn=None,
                   limits: StepLimits | None = None):
    """Footstep plan of a route (see the module doc), from the nominal stance standing on the terrain.
    Returns (FootstepPlan, goal (x, y, yaw))."""
    left, right = nominal_feet(robot, height_fn)
    b0 = 0.5 * (left.position + right.position)
    if route == "straight":
        if steps < 1:
            raise WalkingScenarioError(f"--steps must be >= 1, got {steps}")
        L = limits or straight_limits(robot, speed_mps)
        T = L.single_support_s + L.double_support_s
        planner = FootstepPlanner(L, height_fn)
        if steps == 1:
            fp = planner.plan_steps(left, right, [(Side.LEFT, left.position[0] + speed_mps * T, left.position[1], 0.0)])
        else:
            fp = planner.plan_velocity(left, right, speed_mps, 0.0, 0.0, steps - 1)
    elif route in ("goal", "side", "turn"):
        if goal is None:
            raise WalkingScenarioError(f"route {route!r} needs a goal")
        L = limits or StepLimits.from_robot(robot)
        planner = FootstepPlanner(L, height_fn)
        if route == "turn":
            first = planner.plan_to_goal(left, right, (b0[0], b0[1], TURN_IN_PLACE_RAD))
            l1, r1 = first.final_left, first.final_right
            second = planner.plan_to_goal(l1, r1, goal, max_curve_heading_rad=2.0)
            poses = [s.pose() for s in first.steps] + [s.pose() for s in second.steps]
            fp = planner.plan_steps(left, right, poses)
        else:
            fp = planner.plan_to_goal(left, right, goal)
    else:
        raise WalkingScenarioError(f"unknown route {route!r}; expected straight, goal, turn or side")
    fl, fr = fp.final_left, fp.final_right
    m = 0.5 * (fl.position + fr.position)
    yaw = fr.yaw + 0.5 * wrap_angle(fl.yaw - fr.yaw)
    achieved_goal = (float(m[0]), float(m[1]), float(yaw))
    return fp, (tuple(float(g) for g in goal) if goal is not None else achieved_goal)


def walking_com_height(robot, height_fn=None, stepping: bool = False) -> float:
    """COM height above the support plane for walking (m): ``robot.walking_com_height_m`` (the config's
    ``[walking] com_height_m``, else derived from leg reach, `locoqp.robots.derived`); for a walk that recovers
    from pushes by stepping on flat ground (``stepping``, no terrain ``height_fn``) the config's
    ``[walking] stepping_com_height_m`` when it gives one.

    Atlas' is 5 cm lower (1.00 m, its bent-knee stance): at 1.05 m its trailing leg left the ground nearly straight
    (the plan's knee 0.29 rad at lift-off, the pelvis pitched 0.28 rad forward to reach the foot) and a push at that
    instant straightened it against its 0 rad knee and 0.52 rad hip pitch limits (the walking push grid, README).
    The other walks keep 1.05 m, the stance knee's torque margin: at 1.02 m 20 cm down the stairs fell, and at
    1.03 m the walk with an unmodeled 10 kg payload (tests/test_control_payload.py)."""
    low = getattr(robot.walking, "stepping_com_height_m", None)
    if stepping and height_fn is None and low is not None:
        return float(low)
    return float(robot.walking_com_height_m)


def build_plan(robot, footsteps, height_fn=None, com_height_m: float | None = None, stepping: bool = False):
    """The `WalkingPlan` of a footstep plan (ZMP LQR with the robot's COM weight, swing trajectories, IK posture
    table started from the robot's walking posture); at `walking_com_height` (of a walk that recovers by
    ``stepping`` or not) unless com_height_m is given."""
    h = walking_com_height(robot, height_fn, stepping) if com_height_m is None else com_height_m
    return WalkingPlan.build(footsteps, PostureIk.from_robot(robot), com_height_m=h, height_fn=height_fn,
                             q_init=robot.walking_posture, zmp_planner=zmp_planner(robot, h))


def mud_bodies(robot) -> list:
    """Links of the shins and feet (``Robot.mud_bodies``: from each knee down, found in the kinematic tree)."""
    return robot.mud_bodies()


# ------------------------------------------------------------------------------------------ adapter
def settle_time_s(steps, i: int, t_end_s: float) -> float:
    """When step i's stance has settled (its landing pose is recorded): the next step's lift-off, or the plan's
    end after the last step."""
    return float(steps[i + 1].t_liftoff_s) if i + 1 < len(steps) else float(t_end_s)


def loaded_at_settle(steps, i: int) -> bool:
    """Must step i's foot be loaded at its settle time? Yes, unless the next step moves the same foot again (e.g.
    turning in place): the weight then stays on the other foot and this one lifts at the settle time, so its
    measured touch-down (contact after mid-swing) is what says it landed."""
    return i + 1 >= len(steps) or steps[i + 1].side != steps[i].side


@dataclass
class StepRecord:
    index: int
    side: str
    planned: np.ndarray  # (3,) planned sole centre, m
    planned_yaw: float
    t_touchdown_s: float | None = None  # first measured contact after the swing's midpoint
    landed: np.ndarray | None = None  # (3,) true sole centre when the step's stance settled, m
    landed_yaw: float | None = None

    @property
    def completed(self) -> bool:
        return self.landed is not None

    @property
    def landing_error_m(self) -> float | None:
        return None if self.landed is None else float(np.linalg.norm(self.landed[:2] - self.planned[:2]))


class FootContactSensor:
    """Measured foot contact for every control tick: each foot's net normal force
    (``Plant.foot_normal_forces_N``, which skips building the full contact list) against a threshold."""

    def __init__(self, plant, threshold_N: float):
        self.plant = plant
        self.threshold_N = float(threshold_N)

    def normal_forces_N(self) -> list:
        """[left, right] net normal force on the feet (N)."""
        return self.plant.foot_normal_forces_N()

    def __call__(self, threshold_N: float | None = None) -> dict:
        """{"left": bool, "right": bool}: net normal force of each foot above threshold_N (default self.threshold_N)."""
        th = self.threshold_N if threshold_N is None else threshold_N
        fl, fr = self.normal_forces_N()
        return {"left": fl > th, "right": fr > th}


class WalkingScenarioController(SteppingOutputs):
    """`WalkingController` in a scenario: measured contact from the plant, step bookkeeping, references.

    Args:
        robot, plant: the robot and its `Plant`.
        plan: the `WalkingPlan`.
        goal: (x, y, yaw) the run should reach (default the plan's final stance).
        contact_threshold_N: net normal force above which a foot counts as in contact (default 3 % of the weight).
        use_contact_points: give the controller each contact point's measured normal force: the landing gate and
            the contact hold of walking_controller.hpp, and with ``mask_carrying_points`` (default True) only the
            points that carry a foot get force in the QP. Off by default; `prepare_walk` turns it on over a height
            field with the mask off (ROUGH_CONTROLLER_OPTIONS: with the mask Atlas fell more often on 5 cm ground).
        **controller_kwargs: `WalkingController` options.
    """

    def __init__(self, robot, plant, plan, goal=None, contact_threshold_N: float | None = None, stepping: bool = False,
                 use_contact_points: bool = False, **controller_kwargs):
        self.robot = robot
        self.plant = plant
        self.ctrl = walking_controller(robot, plan, **controller_kwargs)
        self.stepping = bool(stepping)
        self.com_height_m = float(plan.com_height_m)  # the walk's (and its re-plans', its recovery LIP's) COM height
        if self.stepping:
            self.ctrl.enable_stepping(com_height_m=self.com_height_m)
        self._done_before = []  # step records of plans given up for a recovery (completed ones count)
        self._recovery_end_s = None
        self._replan_retry_at_s = -math.inf  # a failed re-plan to the goal is tried again from this time on (s)
        self.contact_threshold_N = (0.03 * _mass_kg(robot) * 9.81 if contact_threshold_N is None
                                    else float(contact_threshold_N))
        self.goal = goal
        self._track(plan.footsteps)
        self._data = robot.model.createData()
        self._fids = {s: robot.model.getFrameId(robot.feet[s].frame) for s in ("left", "right")}
        self._sole = {s: np.asarray(robot.feet[s].sole_center_F, dtype=float) for s in ("left", "right")}
        self.last_measured = None
        self.use_contact_points = bool(use_contact_points)
        self._sense = FootContactSensor(plant, self.contact_threshold_N)

    @property
    def plan(self):
        return self.ctrl.plan

    def step(self, t, q, v, contacts=None):
        """Torques of tick t; ``contacts``: the loop's `ContactReading` of the tick (default: read the plant)."""
        if contacts is None:
            meas = self._sense(self.contact_threshold_N)
        else:
            left, right = contacts.in_contact(self.contact_threshold_N)
            meas = {"left": left, "right": right}
        self.last_measured = meas
        points = contacts.fn_points_N if contacts is not None and self.use_contact_points else None
        tau = self.ctrl.step(t, q, v, meas, points)
        if self.stepping and self.ctrl.plan_is_recovery:
            self._after_recovery(t, q, v)
        else:
            if points is not None:  # a stance foot the tick holds in the QP on its carrying points counts as landed
                active = self.ctrl.report.active_mask
                meas = {"left": meas["left"] or bool(active & 1), "right": meas["right"] or bool(active & 2)}
            self._bookkeep(t, meas)
        return tau

    def _after_recovery(self, t, q, v):
        """While the tick follows a recovery plan of its own: once its last step is down and the double support
        has settled (RECOVERY_SETTLE_S), plan again from the measured state to the goal (`plan_to_goal`: a Python
        re-plan, an event) and go on."""
        table = self.ctrl.core.plan_table
        steps = table.steps
        end = (float(steps[-1, 2]) if len(steps) else table.t_start_s) + RECOVERY_SETTLE_S
        if self._recovery_end_s is None or end != self._recovery_end_s:
            self._recovery_end_s = end
        if t < end or self.goal is None or t < self._replan_retry_at_s:
            return
        try:
            # a recovery step may leave the feet wider apart than the gait: close the stance first (planned from the
            # wide stance as it is, the walk creeps to the goal in dozens of short steps)
            plan = self.ctrl.plan_to_goal(self.goal, q, v, t, close_wide_stance=True, com_height_m=self.com_height_m,
                                          zmp_planner=zmp_planner(self.robot, self.com_height_m),
                                          limits=self._walk_on_limits(q))
        except (FootstepPlanningError, PostureIkError):
            self._replan_retry_at_s = t + REPLAN_RETRY_S  # stay in the recovery stance (it balances), try again later
            return
        self._done_before.extend(r for r in self.records if r.completed)
        self._track(plan.footsteps)
        self._recovery_end_s = None

    def _walk_on_limits(self, q) -> StepLimits:
        """The step limits of the walk re-planned after a recovery at q: the robot's, with its [walking]
        wide_stance_initial_double_support_s as the first weight shift when the feet are farther apart sideways (in
        the left foot's frame) than max_step_width_m. From a stance that wide the far leg reaches its hip roll limit
        before the pelvis is over the stance foot (Talos: 0.52 rad with the feet 0.6 m apart, README): its foot lifts
        off while the COM is still moving toward the stance foot rather than standing over it."""
        limits = StepLimits.from_robot(self.robot)
        ds = self.robot.walking.wide_stance_initial_double_support_s
        if ds is None:
            return limits
        left, right = self.ctrl.measured_feet(q)
        c, s = math.cos(left.yaw), math.sin(left.yaw)
        d = np.asarray(right.position[:2], dtype=float) - np.asarray(left.position[:2], dtype=float)
        if s * d[0] - c * d[1] <= limits.max_step_width_m:  # the lateral distance FootstepPlanner._closing_step reads
            return limits
        return StepLimits.from_robot(self.robot, initial_double_support_s=float(ds))

    def _track(self, fp):
        """Step records and their settle times for the footstep plan ``fp`` (from its first step)."""
        self.records = [StepRecord(s.index, s.side.value, np.array(s.position, dtype=float), float(s.yaw))
                        for s in fp.steps]
        self._settle_t = [settle_time_s(fp.steps, i, fp.t_end_s) for i in range(len(fp.steps))]
        self._loaded_at_settle = [loaded_at_settle(fp.steps, i) for i in range(len(fp.steps))]
        self._next = 0

    def _bookkeep(self, t, meas):
        fp = self.plan.footsteps
        for rec, step in zip(self.records, fp.steps):
            if rec.t_touchdown_s is None and meas[rec.side] and t >= step.t_liftoff_s + 0.5 * step.swing_duration_s \
                    and t <= self._settle_t[rec.index]:
                rec.t_touchdown_s = float(t)
        while self._next < len(self.records) and t >= self._settle_t[self._next]:
            rec = self.records[self._next]
            if rec.t_touchdown_s is not None and (meas[rec.side] or not self._loaded_at_settle[self._next]):
                p, yaw = self.true_sole(rec.side)
                rec.landed, rec.landed_yaw = p, yaw
            self._next += 1

    # ------------------------------------------------------------------ the compiled loop (simulation/mujoco_loop.py)
    @property
    def walking_core(self):
        """The C++ walking tick the compiled scenario loop calls in place of `step` (None: `step` must run)."""
        if type(self).step is not WalkingScenarioController.step or "step" in vars(self):
            return None  # a step of its own (a subclass, a test's wrapper) runs in Python
        return getattr(self.ctrl, "core", None) if self.ctrl.plan is not None else None

    def loop_bookkeeping(self) -> dict:
        """`_bookkeep`'s state as arrays for the compiled loop: per step its touch-down window [from, until] (s),
        its settle time (s), its side (0 left, 1 right), its touch-down time so far (NaN: none); the next step to
        settle, buffers for the state and measured contact at each settle, the contact threshold (N)."""
        steps = self.plan.footsteps.steps
        recs = self.records
        return {"touchdown_from_s": np.array([s.t_liftoff_s + 0.5 * s.swing_duration_s for s in steps[:len(recs)]]),
                "touchdown_until_s": np.array([self._settle_t[r.index] for r in recs], dtype=float),
                "settle_s": np.array(self._settle_t[:len(recs)], dtype=float),
                "step_side": np.array([0 if r.side == "left" else 1 for r in recs], dtype=np.int64),
                "touchdown_s": np.array([np.nan if r.t_touchdown_s is None else r.t_touchdown_s for r in recs]),
                "settle_q": np.zeros((len(recs), self.robot.nq)), "settle_measured": np.zeros(len(recs), dtype=bool),
                "next_settle": self._next, "contact_threshold_N": self.contact_threshold_N,
                "recovery_settle_s": RECOVERY_SETTLE_S if self.stepping and self.goal is not None else float("nan")}

    def loop_after_recovery(self, t, q, v) -> None:
        """The compiled loop's hand-back once the recovery plan has settled: `_after_recovery` of the tick (t, q, v)."""
        self._after_recovery(t, q, v)

    def apply_loop_bookkeeping(self, tables: dict, first: int, next_settle: int, measured_mask: int) -> None:
        """The compiled loop's touch-downs, and the landings of steps first..next_settle-1 from their settle states
        (as `_bookkeep` at each settle time)."""
        for rec, t in zip(self.records, tables["touchdown_s"].tolist()):
            if rec.t_touchdown_s is None and t == t:
                rec.t_touchdown_s = float(t)
        for i in range(first, next_settle):
            rec = self.records[i]
            if rec.t_touchdown_s is not None and (tables["settle_measured"][i] or not self._loaded_at_settle[i]):
                rec.landed, rec.landed_yaw = self.sole_at(tables["settle_q"][i], rec.side)
        self._next = next_settle
        self.last_measured = {"left": bool(measured_mask & 1), "right": bool(measured_mask & 2)}

    def true_sole(self, side: str):
        """(sole centre (3,), yaw) of a foot from the plant's true state."""
        return self.sole_at(self.plant.true_state()[0], side)

    def sole_at(self, q, side: str):
        """(sole centre (3,), yaw) of a foot at configuration q."""
        m, d = self.robot.model, self._data
        pin.framesForwardKinematics(m, d, q)
        X = d.oMf[self._fids[side]]
        return X.translation + X.rotation @ self._sole[side], float(pin.rpy.matrixToRpy(X.rotation)[2])

    @property
    def last_info(self):
        return self.ctrl.last_info

    @property
    def events(self) -> list:
        """[(t_s, text)]: the walking controller's events (touch-downs, re-plans, ...)."""
        return self.ctrl.events

    @property
    def whole_body(self):
        """The `WholeBodyController` whose QP this controller solves (for --record-qps)."""
        return self.ctrl.wbc

    def references(self, t):
        return self.ctrl.references(t)

    def support_polygons(self, q0=None):
        """[(t_begin, t_end, vertices (k, 2) in W)] of the planned support, one per phase."""
        fp = self.plan.footsteps
        poly = np.asarray(fp.limits.foot_polygon, dtype=float)
        out = []
        phases = fp.phases()
        for i, ph in enumerate(phases):
            pts = np.vstack([p.polygon_world(poly)[:, :2] for p in ph.stance])
            t1 = float("inf") if i == len(phases) - 1 else ph.t_end_s
            out.append((ph.t_begin_s, t1, convex_hull_2d(pts)))
        return out

    # ------------------------------------------------------------------ results
    def summary(self) -> dict:
        """Steps planned / completed, landing errors (m), final error to the goal (m, rad)."""
        done = [r for r in self.records if r.completed]
        errs = [r.landing_error_m for r in done]
        done = self._done_before + done  # with steps of plans given up for a recovery (their landing errors aside)
        out = {
            "steps_planned": len(self._done_before) + len(self.records),
            "steps_completed": len(done),
            "landing_error_max_m": max(errs) if errs else None,
            "landing_error_rms_m": float(np.sqrt(np.mean(np.square(errs)))) if errs else None,
            "goal_error_m": None,
            "goal_error_yaw": None,
        }
        if self.goal is not None:
            (pl, yl), (pr, yr) = self.true_sole("left"), self.true_sole("right")
            m = 0.5 * (pl + pr)
            yaw = yr + 0.5 * wrap_angle(yl - yr)
            out["goal_error_m"] = float(math.hypot(m[0] - self.goal[0], m[1] - self.goal[1]))
            out["goal_error_yaw"] = float(abs(wrap_angle(yaw - self.goal[2])))
        return out


# ------------------------------------------------------------------------------------ scenario glue
@dataclass
class PreparedWalk:
    controller: "WalkingScenarioController"
    plan: object
    goal: tuple
    duration_s: float
    q_initial: np.ndarray  # the plan's first posture (feet where the robot stands, COM at the walking height)


# On a height field (in MuJoCo) the walk senses each contact point: a landing foot enters the QP once three of its corners
# carry it (walking_controller.hpp, landing_min_points), not on the first corner that touches.
ROUGH_CONTROLLER_OPTIONS = {"use_contact_points": True, "mask_carrying_points": False}


def prepare_walk(robot, spec, options, plant, stepping: bool | None = None) -> PreparedWalk:
    """Plan the walk of a walking `ScenarioSpec` (with the command line's options) and build its controller;
    adds the mud drag to ``plant`` when the spec asks for it. ``stepping``: recover from pushes by stepping
    (default: when the options carry pushes)."""
    height_fn = plant.terrain.height if spec.terrain is not None else None
    steps = spec.steps if options.steps is None else options.steps
    speed = spec.speed_mps if options.speed_mps is None else options.speed_mps
    goal = spec.goal if options.goal is None else tuple(options.goal)
    stepping = bool(options.pushes) if stepping is None else stepping
    try:
        fp, goal = plan_footsteps(robot, spec.route, steps=steps, speed_mps=speed, goal=goal, height_fn=height_fn)
        plan = build_plan(robot, fp, height_fn=height_fn, stepping=stepping)
    except PostureIkError as e:
        raise WalkingScenarioError(f"scenario {spec.name!r}: the walk is out of {robot.name}'s reach: {e}") from None
    except FootstepPlanningError as e:
        raise WalkingScenarioError(f"scenario {spec.name!r}: {e}") from None
    if spec.mud:
        plant.add_disturbance(Drag(tuple(mud_bodies(robot)), MUD_DAMPING_NS_PER_M, MUD_DEPTH_M))
    # MuJoCo's plant: its readings carry each point's force (Drake's do not)
    rough = isinstance(plant, Plant) and any(isinstance(p, HeightField) for p in plant.terrain.pieces)
    ctrl = WalkingScenarioController(robot, plant, plan, goal=goal, stepping=stepping,
                                     **(ROUGH_CONTROLLER_OPTIONS if rough else {}))
    extra = RECOVERY_EXTRA_S if stepping else 0.0  # a recovery, then the walk re-planned to the goal, take longer
    return PreparedWalk(ctrl, plan, goal, plan.t_end_s - plan.t_start_s + SETTLE_S + extra, plan.q_table[0].copy())


# ------------------------------------------------------------------------------------------- a run
@dataclass
class WalkingRun:
    outcome: object  # runner.LoopOutcome
    controller: WalkingScenarioController
    summary: dict = field(default_factory=dict)


def run_walk(robot, plan, plant, duration_s: float | None = None, *, goal=None, scenario: str = "walk", progress=None,
             video=None, viewer=None, **controller_kwargs) -> WalkingRun:
    """Closed-loop walk of ``plan`` in ``plant`` for ``duration_s`` (default: the plan plus ``SETTLE_S``).
    The plant is reset to the plan's first posture (its feet are the robot's nominal stance)."""
    plant.reset(plan.q_table[0], preload=True)
    ctrl = WalkingScenarioController(robot, plant, plan, goal=goal, **controller_kwargs)
    T = plan.t_end_s - plant.time + SETTLE_S if duration_s is None else duration_s
    out = run_loop(plant, robot, ctrl, T, scenario=scenario, progress=progress, video=video, viewer=viewer)
    out.log.events.extend(ctrl.events)
    return WalkingRun(out, ctrl, ctrl.summary())


def _mass_kg(robot) -> float:
    return float(pin.computeTotalMass(robot.model))
