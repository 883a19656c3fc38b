"""Standing scenarios: balance on both feet, the largest push recovered without a step, and with steps.

The push preset finds, per direction, the largest impulse recovered without a step (`StandingController`,
feet fixed) and the largest recovered with steps (`SteppingStandingController`: the C++ walking tick steps
when the capture point leaves the feet's holdable region), each by bisection over separate trials; then it
shows, in one run with the stepping controller, one push per direction at ``DEMO_FRACTION`` of the larger
figure, one after the other with ``DEMO_SPACING_S`` between them.

A trial counts as recovered only when the robot has not fallen and has SETTLED (`SettleMonitor`):
for ``SETTLE_WINDOW_S`` without a break, both feet flat (every contact point of each sole touching, with
load), the base still (linear speed <= ``SETTLE_BASE_SPEED_MPS``, angular <= ``SETTLE_BASE_RATE_RADPS``)
and the joints still (every joint speed <= ``SETTLE_JOINT_RATE_RADPS``), with the COM back within
``com_tolerance_m`` of the balance target. A robot whose feet are still rocking at the end of the
trial, or that stands again only by luck, has not recovered.
"""

from __future__ import annotations

import numpy as np

from locoqp.control.balance import BalanceController
from locoqp.control.walking import SteppingOutputs
from locoqp.control.whole_body import WholeBodyController
from locoqp.planning.footsteps import StepLimits
from locoqp.robots.controllers import balance_controller, walking_controller
from locoqp.robots.robot import convex_hull_2d
from locoqp.scenarios.pushes import NAMED_DIRECTIONS_DEG, PUSH_DURATION_S, PushSpec
from locoqp.scenarios.runner import run_loop
from locoqp.simulation import make_plant
from locoqp.simulation.mujoco_loop import no_step_bookkeeping

PUSH_DIRECTIONS = tuple(NAMED_DIRECTIONS_DEG)  # front, back, left, right: the side a push comes from
SETTLE_WINDOW_S = 0.5
SETTLE_BASE_SPEED_MPS = 0.02
SETTLE_BASE_RATE_RADPS = 0.05
SETTLE_JOINT_RATE_RADPS = 0.2
# the closing demonstration pushes at this fraction of each largest recovered impulse (with noisy state
# estimates, 0.8 fell on one of three seeds on Talos; 0.7 on none of three)
DEMO_FRACTION = 0.7
DEMO_SPACING_S = 4.0  # between the demonstration's pushes (a trial settles within about 2 s of its push)
DEMO_FIRST_S = 0.5
# the standing recovery's step back (x the gait's step length: Atlas 0.5 m, Talos 0.375 m) and the time the ZMP is
# held at the touch-down DCM after a step into a staggered stance (s; README, push section)
STEP_BACK_FACTOR = 1.25
TOUCHDOWN_CAPTURE_HOLD_S = 0.6


def _own(obj, cls) -> bool:
    """obj's step is cls's own (not replaced on obj or in a subclass)."""
    return type(obj).step is cls.step and "step" not in vars(obj)


class StandingController:
    """`BalanceController` with the references the run log wants."""

    def __init__(self, robot, **kwargs):
        self.robot = robot
        self.ctrl = balance_controller(robot, **kwargs)

    def step(self, t, q, v, contacts=None):
        """Torques of tick t (the standing controller does not use the measured ``contacts``)."""
        return self.ctrl.step(t, q, v)

    @property
    def last_info(self):
        return self.ctrl.last_info

    def support_polygons(self, q0):
        """[(t_start, t_end, vertices (k, 2) in W)]: both feet, the whole run."""
        pts = self.robot.contact_points_world(q0)
        return [(0.0, float("inf"), convex_hull_2d(np.vstack([pts["left"][:, :2], pts["right"][:, :2]])))]

    def references(self, t):
        k = self.ctrl.zmp_target
        com_ref = np.array([k[0], k[1], self.ctrl.com_height_m])
        return com_ref, k, (True, True)

    walking_core = None  # no walking tick: the C++ loop runs `standing_tick` instead

    def standing_tick(self, q0) -> dict:
        """The C++ loop's standing tick (`locoqp.simulation.mujoco_loop`) for a run that starts at q0 (the first tick's
        q): the controller set up from q0 as its first step sets itself up, its C++ whole-body QP, the balance plan, the
        posture reference and the references of `references`. None when the controller uses measured contact."""
        c = self.ctrl
        if not (_own(self, StandingController) and _own(c, BalanceController) and _own(c.wbc, WholeBodyController)):
            return None  # a step replaced (e.g. by a test): the Python loop runs it
        c.prepare(q0)
        com_ref, zmp_ref, _ = self.references(0.0)
        return {"whole_body": c.wbc.core, "plan": c.plan.cpp, "q_des": np.array(c.q_des, dtype=float),
                "contact_mask": int(c.mask), "p_W_com_ref": com_ref, "p_W_zmp_ref": np.asarray(zmp_ref, dtype=float)}

    def loop_bookkeeping(self) -> dict:
        return no_step_bookkeeping(0.0)

    def apply_loop_bookkeeping(self, tables, first, next_settle, measured_mask) -> None:
        """Nothing to hand back: a standing run records no steps."""

    @property
    def whole_body(self):
        """The `WholeBodyController` whose QP this controller solves (for --record-qps)."""
        return self.ctrl.wbc


def standing_recovery_settings(robot) -> dict:
    """The `recovery_planner_params` settings of a recovery from standing (a walk's recovery keeps the defaults):
    the step back placed from a swing ZMP predicted at the stance sole's centre when the plan holds it at the heel
    edge (swing_zmp_heel_margin_m = the sole's half length, heel_inset_on_edge_only: in single support the measured
    ZMP stays 5-8 cm ahead of that edge, the stance knee and hip at their torque limits), and the hold posture
    fitted to the stance the step lands in (fit_hold_posture); a step back up to ``STEP_BACK_FACTOR`` x the gait's
    step length, and into such a staggered stance (soles at least 0.1 m apart along the heading) the ZMP held at the
    DCM predicted at touch-down for ``TOUCHDOWN_CAPTURE_HOLD_S`` before it goes to the stance midpoint
    (touchdown_capture_hold_s: the longer step alone fell at pushes the 0.4 m one recovers, the DCM running on past
    the midpoint). README, push section: what each one measured."""
    limits = StepLimits.from_robot(robot)
    poly = np.asarray(limits.foot_polygon, dtype=float)
    return {"swing_zmp_heel_margin_m": float(0.5 * np.ptp(poly[:, 0])), "heel_inset_on_edge_only": True,
            "fit_hold_posture": True, "max_step_back_m": float(STEP_BACK_FACTOR * limits.max_step_length_m),
            "touchdown_capture_hold_s": TOUCHDOWN_CAPTURE_HOLD_S, "touchdown_capture_min_stagger_m": 0.1}


class SteppingStandingController(SteppingOutputs):
    """Stand with the C++ walking tick on a plan with no step (balance about the nominal COM's x, y), and step
    when a push sends the capture point out of the feet's holdable region (`WalkingController.enable_stepping`):
    one or more recovery steps, re-planned in C++ on the tick, then a stance again.

    ``contact_threshold_N``: net normal force above which a foot counts as in contact (default 3 % of the
    weight); overrides: `recovery_planner_params` fields, over `standing_recovery_settings`."""

    def __init__(self, robot, contact_threshold_N: float | None = None, **overrides):
        self.robot = robot
        self.ctrl = walking_controller(robot)
        q0 = robot.q_nominal
        soles = robot.contact_points_world(q0)
        ground_z = float(np.mean(np.vstack([soles["left"], soles["right"]])[:, 2]))
        self.com_height_m = float(robot.com_nominal_W[2] - ground_z)
        self.ctrl.enable_stepping(com_height_m=self.com_height_m, q_hold=q0,
                                  **{**standing_recovery_settings(robot), **overrides})
        self.zmp_target = np.array(robot.com_nominal_W[:2], dtype=float)
        self.ctrl.stand(q0, self.zmp_target, 0.0)
        mass = float(np.sum([i.mass for i in robot.model.inertias]))
        self.contact_threshold_N = 0.03 * mass * 9.81 if contact_threshold_N is None else float(contact_threshold_N)

    def step(self, t, q, v, contacts=None):
        """Torques of tick t, with the measured foot contact of ``contacts`` (the loop's ContactReading)."""
        if contacts is None:
            return self.ctrl.step(t, q, v)
        left, right = contacts.in_contact(self.contact_threshold_N)
        return self.ctrl.step_contacts(t, q, v, left, right)

    @property
    def last_info(self):
        return self.ctrl.last_info

    def support_polygons(self, q0):
        return StandingController.support_polygons(self, q0)

    def references(self, t):
        return self.ctrl.references(t)

    @property
    def whole_body(self):
        return self.ctrl.wbc

    # the compiled loop (locoqp.simulation.mujoco_loop): the C++ tick is this controller's whole step
    @property
    def walking_core(self):
        return self.ctrl.core if _own(self, SteppingStandingController) else None

    def loop_bookkeeping(self) -> dict:
        return no_step_bookkeeping(self.contact_threshold_N)

    def apply_loop_bookkeeping(self, tables, first, next_settle, measured_mask) -> None:
        pass  # no planned steps to record


class SettleMonitor:
    """``on_tick`` of a trial: has the robot settled (see the module doc) after ``after_s``?

    ``settled_at_s``: the time the settle window was first complete (None until then). Returns True (stop
    the run) once settled when ``stop_when_settled``."""

    def __init__(self, plant, after_s: float, window_s: float = SETTLE_WINDOW_S, stop_when_settled: bool = True):
        self.after_s = float(after_s)
        self.window_s = float(window_s)
        self.stop = stop_when_settled
        self.plant = plant
        self.sole_geoms = [set(np.asarray(plant.foot_geom_ids[s]).tolist()) for s in ("left", "right")]
        self.since_s = None
        self.settled_at_s = None

    @property
    def compiled_settle_test(self) -> bool:
        """The scenario loop may run this test in C++ (`loop_tables`): its own tests, not replaced ones."""
        return all(getattr(type(self), k) is getattr(SettleMonitor, k) for k in ("__call__", "still", "soles_flat"))

    def loop_tables(self) -> dict:
        """The C++ loop's settle test (`locoqp.simulation.mujoco_loop`): this monitor's thresholds and state, and
        per MuJoCo geom the foot whose sole it is (0 left, 1 right, -1 none)."""
        nan = float("nan")
        sole_side = np.full(self.plant.model.ngeom, -1, dtype=np.int8)
        for k, ids in enumerate(self.sole_geoms):
            sole_side[sorted(ids)] = k
        return {"settle_after_s": self.after_s, "settle_window_s": self.window_s,
                "settle_base_speed_mps": SETTLE_BASE_SPEED_MPS, "settle_base_rate_radps": SETTLE_BASE_RATE_RADPS,
                "settle_joint_rate_radps": SETTLE_JOINT_RATE_RADPS, "settle_stop": bool(self.stop), "sole_side": sole_side,
                "settle_since_s": nan if self.since_s is None else float(self.since_s),
                "settled_at_s": nan if self.settled_at_s is None else float(self.settled_at_s)}

    def apply_loop_state(self, since_s: float, settled_at_s: float) -> None:
        """The C++ settle test's state after its ticks (NaN: None)."""
        self.since_s = None if np.isnan(since_s) else float(since_s)
        self.settled_at_s = None if np.isnan(settled_at_s) else float(settled_at_s)

    def soles_flat(self) -> bool:
        """Every contact geometry of each sole touching with load, from the plant's own ``contacts()`` (any
        simulator: its geometry ids are those of ``plant.foot_geom_ids``)."""
        touching = {int(g) for g, _, _, f_W, n_W in self.plant.contacts() if float(f_W @ n_W) > 0.0}
        return all(ids <= touching for ids in self.sole_geoms)

    def still(self, v, contacts) -> bool:
        fl, fr = contacts.fn_feet_N.tolist()
        if not (fl > 0.0 and fr > 0.0):
            return False
        if not (np.linalg.norm(v[0:3]) <= SETTLE_BASE_SPEED_MPS and np.linalg.norm(v[3:6]) <= SETTLE_BASE_RATE_RADPS
                and np.max(np.abs(v[6:]), initial=0.0) <= SETTLE_JOINT_RATE_RADPS):
            return False
        return self.soles_flat()  # the per-contact list last: only once the rest holds

    def __call__(self, t, q, v, tau, contacts) -> bool:
        if self.settled_at_s is not None:
            return self.stop
        if t < self.after_s or not self.still(v, contacts):
            self.since_s = None
            return False
        if self.since_s is None:
            self.since_s = t
        if t - self.since_s >= self.window_s:
            self.settled_at_s = float(t)
            return self.stop
        return False


def standing_controller(robot, stepping: bool = False, stepping_overrides: dict | None = None):
    """The standing controller: `SteppingStandingController` (with `recovery_planner_params` overrides
    ``stepping_overrides``) when ``stepping``, else `StandingController`."""
    return SteppingStandingController(robot, **(stepping_overrides or {})) if stepping else StandingController(robot)


def push_trial(robot, push: PushSpec, *, recover_s: float = 4.0, com_tolerance_m: float = 0.03,
               sim: str = "mujoco", stepping: bool = False, stepping_overrides: dict | None = None) -> dict:
    """One trial in simulator ``sim``: stand, push, and watch for ``recover_s`` after the push for a settled stance
    (with ``stepping``: the stepping controller, whose settled stance may be a new one; the COM is then compared
    with the balance target of the plan it ends on).

    Returns {"recovered": bool, "fell": bool, "settled_at_s": float | None, "com_error_m": float,
    "recovery_steps": int, "fall_predicted_at_s": float | None}."""
    plant = make_plant(robot, sim, disturbances=[push.disturbance(robot)], visual_meshes=False)
    plant.reset(robot.q_nominal)
    ctrl = standing_controller(robot, stepping, stepping_overrides)
    monitor = SettleMonitor(plant, after_s=push.time_s + PUSH_DURATION_S)
    out = run_loop(plant, robot, ctrl, push.time_s + PUSH_DURATION_S + recover_s, scenario="push-trial",
                   on_tick=monitor)
    target = ctrl.references(plant.time)[1] if stepping else ctrl.ctrl.zmp_target
    com_error = float(np.linalg.norm(plant.com_W()[:2] - np.asarray(target)[:2]))
    recovered = (not out.fell and not out.interrupted and monitor.settled_at_s is not None
                 and com_error < com_tolerance_m)
    if out.interrupted:
        raise KeyboardInterrupt
    return {"recovered": bool(recovered), "fell": bool(out.fell), "settled_at_s": monitor.settled_at_s,
            "com_error_m": com_error, "recovery_steps": int(getattr(ctrl, "recoveries", 0)),
            "fall_predicted_at_s": getattr(ctrl, "fall_predicted_at_s", None)}


def recovers_from_push(robot, direction: str, impulse_Ns: float, *, settle_s: float = 0.5, **trial) -> bool:
    """One trial (`push_trial`) of a push from the named ``direction`` at ``settle_s``: recovered and settled?"""
    return push_trial(robot, PushSpec.named(direction, impulse_Ns, settle_s), **trial)["recovered"]


def largest_recovered_impulse(robot, direction: str, *, upper_Ns: float = 200.0, resolution_Ns: float = 5.0,
                              lower_Ns: float = 0.0, **trial) -> float:
    """Bisection for the largest impulse (N s) from ``direction`` recovered (and settled): without a step, or with
    steps when ``stepping=True`` is among the trial options. ``lower_Ns``: an impulse known to be recovered.

    Assumes recovery is monotone in the impulse (true in practice for a standing balance controller; with steps
    it is an assumption the figure rests on); the answer is within ``resolution_Ns`` below the threshold found.
    """
    lo, hi = float(lower_Ns), upper_Ns
    if recovers_from_push(robot, direction, hi, **trial):
        return hi
    while hi - lo > resolution_Ns:
        mid = 0.5 * (lo + hi)
        if recovers_from_push(robot, direction, mid, **trial):
            lo = mid
        else:
            hi = mid
    return lo


def push_preset_search(robot, *, sim: str = "mujoco", directions=PUSH_DIRECTIONS, progress=None,
                       upper_Ns: float = 200.0, resolution_Ns: float = 5.0) -> tuple:
    """The push preset's search: per direction the largest impulse recovered without a step, then with steps
    (bisection from the no-step figure up when the stepping controller recovers that one too, else from 0). Returns ({direction: N s} without, {direction: N s} with steps)."""
    without, with_steps = {}, {}
    for i, direction in enumerate(directions):
        if progress is not None:
            progress(i / len(directions))
        without[direction] = largest_recovered_impulse(robot, direction, sim=sim, upper_Ns=upper_Ns,
                                                       resolution_Ns=resolution_Ns)
        # the stepping controller is another controller: its lower bound is a trial of its own, not assumed
        known = without[direction] if without[direction] > 0 and recovers_from_push(
            robot, direction, without[direction], sim=sim, stepping=True) else 0.0
        with_steps[direction] = largest_recovered_impulse(robot, direction, sim=sim, upper_Ns=upper_Ns,
                                                          resolution_Ns=resolution_Ns, lower_Ns=known, stepping=True)
    return without, with_steps


def demonstration_pushes(largest_Ns: dict, fraction: float = DEMO_FRACTION, spacing_s: float = DEMO_SPACING_S,
                         first_s: float = DEMO_FIRST_S) -> list:
    """The closing demonstration of the push preset: one push per direction at ``fraction`` of its largest
    recovered impulse, ``spacing_s`` apart (directions with nothing recovered are left out)."""
    out = []
    for direction, impulse in largest_Ns.items():
        if impulse > 0:
            out.append(PushSpec.named(direction, fraction * impulse, first_s + len(out) * spacing_s))
    return out


