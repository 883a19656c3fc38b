"""A walking plan: footsteps + ZMP plan + swing trajectories + desired posture, sampled per control tick.

:meth:`WalkingPlan.build` does all the work ahead of time:

1. ZMP reference from the footstep plan (``zmp_reference_from_footstep_plan``: at the stance foot in
   single support, linear between feet in double support) and the ZMP LQR plan
   (``ZmpPlanner(com_height).plan``) -> nominal COM x-y, its derivatives and the LQR terms.
2. A :class:`~locoqp.planning.swing.SwingTrajectory` per step (clears the terrain between footholds).
3. The desired posture on a time grid (``dt_s``, default 100 Hz): the IK (:class:`PostureIk`) for the
   planned sole poses (stance feet fixed, swing foot on its trajectory) and the COM (x-y from the ZMP
   plan, z below), warm-started from the previous sample; then v_des and a_des by the linear relations
   J v = x_dot, J a = x_ddot - J_dot v, projected from central differences of the table (smooth and
   exactly consistent with the task velocities at the grid points).

Climbing, the trailing foot lifts its heel and pivots about its toe line in late double support
(`locoqp.planning.toe_off`): the posture table follows the pivot, the step's swing starts from the pitched
foot, and the sample names the side (the controller then keeps only that foot's toe points in the QP).

Per tick, :meth:`WalkingPlan.sample` only interpolates: q_des by a cubic Hermite spline on the grid
(in the tangent space of the grid point, with precomputed differences), v_des and a_des linearly, plus
the planned contacts (the step in flight and the stance poses by bisection over the step times, the
poses cached). The swing foot's target (evaluated exactly), the stance poses and the COM / ZMP
references are computed when the sample's field is first read, so a control tick pays only for what it
uses (the controller reads the swing target only while a foot is free; the logs read the references).

3-D walking (stairs, height changes). Following the paper's remark that the plans can be shifted in 3-D
by a change of coordinates, the 2-D ZMP plan is computed at a constant COM height h above the *support
plane*, whose height z_s(t) follows the support: the stance foot's height in single support, linear
between the feet in double support (in step with the ZMP reference moving between them). The ZMP
reference in 3-D is (y_d(t), z_s(t)). The COM height reference is z_c(t) = h + z_0 + sum_k dz_k s_k(t): one
C2 minimum-jerk transition per change dz_k of the stance height, ``COM_HEIGHT_BLEND_FRACTION`` (1.0) of
the span from the single support before the change to the end of the one after it (1.8 s for Talos'
0.8 s + 0.2 s timing), centred on a time c and cut to that span. Going up, c is the lift-off of the trailing
foot, at the end of the double support that shifts the weight onto the higher foot (``COM_RISE_CENTRE``): the
COM is about half raised when the trailing leg on the lower tread, pivoting on its toes, lifts off, so that it
still reaches its foothold (with c mid double support that leg's knee reached its 0 limit on 20 cm risers and
Talos fell; raising later loads the stance knee on the upper tread: Atlas' -300 N m knee runs at its limit for
some ticks). Going down, c lies between the lift-off (0) and the touch-down (1) of the foot that steps down: the
earliest of ``COM_DROP_CENTRES`` (0, 0.5, 1) whose plan the robot can carry, i.e. whose planned single-support
joint torques (`_torque_overload`: the static load of the posture table) are within the limits (else the least
overloaded). An early drop lowers the COM during that foot's swing, so its leg reaches the lower tread with
the knee still bent (with c at the touch-down, Talos' stepping leg was stretched straight before it landed on a
20 cm drop and the stance foot lost contact); but the stance knee on the upper tread then carries the robot bent,
which a robot with weaker knees cannot (Atlas' -300 N m knees: on a 15 cm drop one run with c = 0 fell, one
each with c = 0.5 and 1 walked). What this neglects:
the vertical COM acceleration in the ZMP equation (y = c - z/(z_ddot + g) c_ddot is evaluated with
z_ddot = 0); with 0.1 m risers and ~1 s transitions |z_ddot| <= 0.6 m/s^2, a 6 % change of the ZMP's
lever arm, which the whole-body QP absorbs (``ZmpPlanner.plan_with_height`` could take it into account).
"""

from __future__ import annotations

import bisect
import math
import time

import numpy as np
import pinocchio as pin

import locoqp.solver  # noqa: F401  (import _solver before _control, as locoqp.control.walking does)
from locoqp import _control
from locoqp.robots.references import zmp_planner
from locoqp.vocabulary import SIDES, FootPose, HeightFn, Side, wrap_angle

from .footsteps import FootstepPlan, FootstepPlanner, StepLimits
from .posture_ik import IkTargets, PostureIk, PostureIkError
from .profiles import min_jerk, min_jerk_d1, min_jerk_d2
from .swing import SwingSample, SwingTrajectory
from .toe_off import plan_toe_landings, plan_toe_offs
from .zmp import ZmpPlanner
from .zmp_reference import zmp_reference_from_footstep_plan

# Width of a COM height transition as a fraction of the span from the start of the single support before
# the height change to the end of the one after it (1: from lift-off of the step onto the new height to
# the end of the following single support).
COM_HEIGHT_BLEND_FRACTION = 1.0
COM_RISE_CENTRE = 1.0  # where in the double support onto the higher foot the rise is half done (0 touch-down, 1 lift-off)
# where the COM drop onto a lower tread is centred, between the lift-off (0) and the touch-down (1) of the foot that
# steps down: the first of these whose planned single-support torques are within the limits (`_torque_overload`)
COM_DROP_CENTRES = (0.0, 0.5, 1.0, 1.25, 1.5)


class WalkingSample:
    """What the walking controller needs at one tick (world frame W, SI units, Pinocchio conventions).

    The contacts, the swing side, the ZMP plan time and the posture reference are computed by
    :meth:`WalkingPlan.sample`; the other fields (swing target, stance poses, COM and ZMP references)
    are computed on first access and cached, so a control tick pays only for what it reads.

    Fields:
        t_s: the time asked for (s).
        zmp_plan_time_s: the time at which to sample / hand the ZMP plan (same clock; clamped at start).
        contacts: planned contact sides (Side), left first.
        toe_off_side: the contact side whose heel is up (pivoting about its toe line, `locoqp.planning.toe_off`)
            or None; toe_off: its sole target (`SwingSample`; None without a toe-off).
        swing_side: the swinging side (Side) or None.
        swing: the swing sole target (`SwingSample`; None in double support).
        stance: Side -> FootPose of each planned contact.
        com, comd, comdd: (3,) nominal COM (m, m/s, m/s^2).
        zmp: (3,) ZMP reference: x-y of the plan, z = support plane height (m).
        support_height_m: support plane height (m).
        q_des (nq,), v_des (nv,), a_des (nv,): the posture reference.
    """

    __slots__ = ("t_s", "zmp_plan_time_s", "contacts", "swing_side", "toe_off_side", "q_des", "v_des", "a_des",
                 "_plan", "_step", "_swing", "_stance", "_com", "_toe")

    def __init__(self, plan, t_s, zmp_plan_time_s, contacts, step, q_des, v_des, a_des, toe_off=None):
        self.t_s = t_s
        self.zmp_plan_time_s = zmp_plan_time_s
        self.contacts = contacts
        self._toe = toe_off
        self.toe_off_side = toe_off.side if toe_off is not None else None
        self._step = step
        self.swing_side = step.side if step is not None else None
        self.q_des, self.v_des, self.a_des = q_des, v_des, a_des
        self._plan = plan
        self._swing = self._stance = self._com = None

    @property
    def step(self):
        """The footstep in flight at t_s (``FootstepPlan.step_in_flight``), or None in double support."""
        return self._step

    @property
    def swing(self) -> SwingSample | None:
        if self._swing is None and self._step is not None:
            self._swing = self._plan.swings[self._step.index].sample(self.t_s)
        return self._swing

    @property
    def toe_off(self) -> SwingSample | None:
        return self._toe.sample(self.t_s) if self._toe is not None else None

    @property
    def stance(self) -> dict:
        if self._stance is None:
            self._stance = {s: self._plan.foot_pose_at(s, self.t_s) for s in self.contacts}
        return self._stance

    def _com_refs(self) -> tuple:
        if self._com is None:
            zs_ = self._plan.zmp_plan.cpp.sample(self.zmp_plan_time_s)
            x_d, u_d, y = zs_.x_d, zs_.u_d, zs_.y_d
            z, zd, zdd = self._plan.com_height_reference(self.t_s)
            zs = self._plan.support_height(self.t_s)
            self._com = (np.array([x_d[0], x_d[1], z]), np.array([x_d[2], x_d[3], zd]),
                         np.array([u_d[0], u_d[1], zdd]), np.array([y[0], y[1], zs]), zs)
        return self._com

    com = property(lambda self: self._com_refs()[0], doc="(3,) nominal COM, m")
    comd = property(lambda self: self._com_refs()[1], doc="(3,) nominal COM velocity, m/s")
    comdd = property(lambda self: self._com_refs()[2], doc="(3,) nominal COM acceleration, m/s^2")
    zmp = property(lambda self: self._com_refs()[3], doc="(3,) ZMP reference (x-y of the plan, z = support plane), m")
    support_height_m = property(lambda self: self._com_refs()[4], doc="support plane height, m")


class WalkingPlan:
    """Time-indexed plan (see the module doc). Build with :meth:`build` or :meth:`from_goal`."""

    def __init__(self, footsteps: FootstepPlan, zmp_reference, zmp_plan, swings: dict, ik: PostureIk, grid_t,
                 q, v, a, support_knots, com_knots, com_height_m: float, build_time_s: float, ik_times_s,
                 toe_offs: dict | None = None, toe_landings: dict | None = None):
        self.footsteps = footsteps
        self.zmp_reference = zmp_reference
        self.zmp_plan = zmp_plan
        self.swings = swings  # step index -> SwingTrajectory
        self.toe_offs = dict(toe_offs or {})  # step index -> ToeOff (the heel lift before that step's lift-off)
        self.toe_landings = dict(toe_landings or {})  # step index -> ToeOff (landing: the heel lowers after it)
        self._toe_windows = _toe_windows(self.toe_offs, self.toe_landings)
        self.ik = ik
        self.model = ik.model
        self.grid_t = grid_t
        self.q_table, self.v_table, self.a_table = q, v, a
        self._va_table = np.hstack([v, a])  # [v_des a_des] rows: one linear interpolation per tick
        self.dt_s = float(grid_t[1] - grid_t[0]) if len(grid_t) > 1 else 1.0
        self._dq = np.array([pin.difference(self.model, q[i], q[i + 1]) for i in range(len(q) - 1)])
        self._support_t, self._support_z = support_knots
        self._com_z0, self._com_blends = com_knots
        self.com_height_m = float(com_height_m)
        self.build_time_s = float(build_time_s)
        self.ik_times_s = np.asarray(ik_times_s)
        self.t_start_s = float(grid_t[0])
        self.t_end_s = float(grid_t[-1])
        # per-tick look-ups: the step in flight and the stance poses by bisection over the step times
        # (valid when the swings are ordered and do not overlap, as a walking plan's are; else the plan's scan)
        steps = footsteps.steps
        self._liftoff_s = [s.t_liftoff_s for s in steps]
        self._touchdown_s = [s.t_touchdown_s for s in steps]
        self._ordered_steps = all(self._touchdown_s[i] <= self._liftoff_s[i + 1] and
                                  self._liftoff_s[i] <= self._liftoff_s[i + 1] for i in range(len(steps) - 1))
        self._pose_cache = {}  # (Side, number of touch-downs before t) -> (FootPose, R_WF)
        self._zmp_start_s = self.zmp_plan.start_time
        self._tick_table = None
        self.com_drop_centre = 1.0  # where the COM drops onto a lower tread (COM_DROP_CENTRES; set by build)
        self.torque_overload = None  # _torque_overload of a plan with a drop (set by build), else None

    # ------------------------------------------------------------------ building
    @classmethod
    def from_goal(cls, robot, goal, height_fn: HeightFn | None = None, limits: StepLimits | None = None,
                  left: FootPose | None = None, right: FootPose | None = None, t_start_s: float = 0.0, **kwargs) -> "WalkingPlan":
        """Plans footsteps to ``goal = (x, y, yaw)`` from the robot's nominal stance (or the given feet) and
        builds the plan. kwargs go to :meth:`build`."""
        limits = limits if limits is not None else StepLimits.from_robot(robot)
        ik = kwargs.pop("ik", None) or PostureIk.from_robot(robot)
        if left is None or right is None:
            X = ik.sole_poses(robot.q_nominal)
            left = left or FootPose(Side.LEFT, X["left"].translation, float(pin.rpy.matrixToRpy(X["left"].rotation)[2]))
            right = right or FootPose(Side.RIGHT, X["right"].translation, float(pin.rpy.matrixToRpy(X["right"].rotation)[2]))
        fp = FootstepPlanner(limits, height_fn).plan_to_goal(left, right, goal, t_start_s=t_start_s)
        kwargs.setdefault("q_init", robot.q_nominal)
        kwargs.setdefault("com_height_m", getattr(robot, "walking_com_height_m", robot.com_height_m))
        if "zmp_planner" not in kwargs:  # the robot's LQR (its gains.weights.com)
            kwargs["zmp_planner"] = zmp_planner(robot, kwargs["com_height_m"])
        return cls.build(fp, ik, height_fn=height_fn, **kwargs)

    @classmethod
    def build(cls, footsteps: FootstepPlan, ik: PostureIk, com_height_m: float, height_fn: HeightFn | None = None,
              zmp_planner=None, x0=None, q_init=None, dt_s: float = 0.01) -> "WalkingPlan":
        """Builds the plan (see the module doc).

        Args:
            footsteps: the timed footstep plan.
            ik: the posture IK of the robot.
            com_height_m: COM height h above the support plane (m), e.g. ``robot.walking_com_height_m``.
            height_fn: terrain for the swing clearance (None: flat).
            zmp_planner: a ``ZmpPlanner`` (default ``ZmpPlanner(com_height=com_height_m)``).
            x0: initial COM state [c_x, c_y, c_dot_x, c_dot_y] (default at rest over the first ZMP knot).
            q_init: start of the first IK (default the nominal posture).
            dt_s: grid step of the posture table (s).
        Raises PostureIkError (with the plan time) when a posture cannot be reached.
        """
        t_build = time.perf_counter()
        if not (math.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"WalkingPlan.build: dt_s must be finite and > 0, got {dt_s}")
        if not (math.isfinite(com_height_m) and com_height_m > 0):
            raise ValueError(f"WalkingPlan.build: com_height_m must be finite and > 0, got {com_height_m}")
        drops = any(p.position[2] < p.start.position[2] - 1e-3 for p in footsteps.steps)
        args = (footsteps, ik, com_height_m, height_fn, zmp_planner, x0, q_init, dt_s)
        if not drops:
            return cls._build(*args, 1.0, t_build)
        # each COM-drop candidate screened on a sparse IK pass (the samples `_torque_overload` checks), the table
        # built once, for the first candidate within the limits (else the least overloaded)
        ranked, error = [], None
        for centre in COM_DROP_CENTRES:
            try:
                overload = cls._build(*args, centre, t_build, screen_stride=_OVERLOAD_STRIDE)
            except PostureIkError as e:  # out of reach with this drop: try the next one
                error = error or e
                continue
            ranked.append((overload, centre))
            if overload <= 1.0:
                ranked = [ranked[-1]]
                break
        for _, centre in sorted(ranked):
            try:
                plan = cls._build(*args, centre, t_build)
            except PostureIkError as e:  # reached on the sparse pass, not on the full grid
                error = error or e
                continue
            plan.com_drop_centre = centre
            plan.torque_overload = _torque_overload(plan)
            return plan
        raise error

    @classmethod
    def _build(cls, footsteps, ik, com_height_m, height_fn, zmp_planner, x0, q_init, dt_s, drop_centre, t_build,
               screen_stride: int | None = None):
        """`build` with the COM drop centred at ``drop_centre`` (see COM_DROP_CENTRES). With ``screen_stride``: only
        the posture of every ``screen_stride``-th grid sample in single support (warm-started from the previous one),
        and the largest static overload of those postures (`_torque_overload`) instead of a plan."""
        L = footsteps.limits
        ref = zmp_reference_from_footstep_plan(footsteps)
        planner = zmp_planner if zmp_planner is not None else ZmpPlanner(com_height=com_height_m)
        zplan = planner.plan(ref.times, ref.knots, x0)
        landings = plan_toe_landings(footsteps)
        toe_offs = plan_toe_offs(footsteps, landings)
        swings = {  # a step after a toe-off starts from the pitched foot, one onto a toe-first landing ends pitched
            s.index: SwingTrajectory(toe_offs[s.index].end_pose() if s.index in toe_offs else s.start,
                                     landings[s.index].begin_pose() if s.index in landings else s.pose(),
                                     s.t_liftoff_s, s.t_touchdown_s, height_fn, L.foot_polygon,
                                     L.swing_height_m, L.swing_clearance_m)
            for s in footsteps.steps
        }
        toe_windows = _toe_windows(toe_offs, landings)
        support_knots, com_knots = _support_heights(footsteps, ref, drop_centre)

        t0, t1 = footsteps.t_start_s, footsteps.t_end_s
        n = int(math.floor((t1 - t0) / dt_s + 1e-9)) + 1
        grid = t0 + dt_s * np.arange(n)
        if grid[-1] < t1 - 1e-9:
            grid = np.append(grid, grid[-1] + dt_s)
        N = len(grid)
        nv = ik.nv
        q = np.empty((N, ik.model.nq))
        xdot = np.empty((N, 15))
        xddot = np.empty((N, 15))
        ik_times = np.empty(N)
        com = zplan.com(grid)
        comd = zplan.comd(grid)
        comdd = zplan.comdd(grid)
        zc, zcd, zcdd = _blend(com_knots[0], com_knots[1], grid)
        zc = zc + com_height_m
        qk = q_init if q_init is not None else None
        overload = _StaticOverload(ik) if screen_stride else None
        for i, t in enumerate(grid):
            step = footsteps.step_in_flight(t)
            if overload is not None and (step is None or i % screen_stride):
                continue
            feet, vel, acc, yaws = {}, np.zeros(12), np.zeros(12), []
            for j, side in enumerate(SIDES):
                if step is not None and step.side is side:
                    sw = swings[step.index].sample(t)
                    feet[side.value] = (sw.position, sw.rotation)
                    vel[6 * j: 6 * j + 6] = np.concatenate([sw.velocity, sw.angular_velocity])
                    acc[6 * j: 6 * j + 6] = np.concatenate([sw.acceleration, sw.angular_acceleration])
                    tau = min(1.0, max(0.0, (t - step.t_liftoff_s) / step.swing_duration_s))
                    yaws.append(step.start.yaw + min_jerk(tau) * wrap_angle(step.yaw - step.start.yaw))
                else:
                    p = footsteps.foot_pose_at(side, t)
                    toe = _toe_off_at(toe_windows, t)
                    if toe is not None and toe.side is side:  # the heel lifts: pivot about the toe line
                        ts = toe.sample(t)
                        feet[side.value] = (ts.position, ts.rotation)
                        vel[6 * j: 6 * j + 6] = np.concatenate([ts.velocity, ts.angular_velocity])
                        acc[6 * j: 6 * j + 6] = np.concatenate([ts.acceleration, ts.angular_acceleration])
                    else:
                        feet[side.value] = (p.position, p.rotation)
                    yaws.append(p.yaw)
            base_yaw = yaws[1] + 0.5 * wrap_angle(yaws[0] - yaws[1])
            target = IkTargets(feet, np.array([com[i, 0], com[i, 1], zc[i]]), base_yaw)
            try:
                r = ik.solve(target, qk)
            except PostureIkError as e:
                raise PostureIkError(f"WalkingPlan.build: posture at plan time t = {t:.3f} s: {e}") from None
            q[i] = qk = r.q
            ik_times[i] = r.total_time_s
            if overload is not None:
                overload.add(qk, step.side.other)
                continue
            xdot[i] = np.concatenate([vel, [comd[i, 0], comd[i, 1], zcd[i]]])
            xddot[i] = np.concatenate([acc, [comdd[i, 0], comdd[i, 1], zcdd[i]]])
        if overload is not None:
            return overload.worst
        # v, a: projections of central differences onto J v = x_dot, J a = x_ddot - J_dot v
        v = np.zeros((N, nv))
        a = np.zeros((N, nv))
        for i in range(N):
            lo, hi = max(0, i - 1), min(N - 1, i + 1)
            vref = pin.difference(ik.model, q[lo], q[hi]) / (grid[hi] - grid[lo]) if hi > lo else np.zeros(nv)
            v[i] = ik.velocity(q[i], xdot[i], vref)
        for i in range(N):
            lo, hi = max(0, i - 1), min(N - 1, i + 1)
            aref = (v[hi] - v[lo]) / (grid[hi] - grid[lo]) if hi > lo else np.zeros(nv)
            a[i] = ik.acceleration(q[i], v[i], xddot[i], aref)
        return cls(footsteps, ref, zplan, swings, ik, grid, q, v, a, support_knots, com_knots, com_height_m,
                   time.perf_counter() - t_build, ik_times, toe_offs, landings)

    # ------------------------------------------------------------------ per tick
    def support_height(self, t: float) -> float:
        """Height z_s(t) of the support plane (m): the ZMP reference's z."""
        return float(np.interp(t, self._support_t, self._support_z))

    def com_height_reference(self, t: float) -> tuple:
        """(z, z_dot, z_ddot) of the COM reference at t (m, m/s, m/s^2)."""
        z, zd, zdd = self._com_z0 + self.com_height_m, 0.0, 0.0
        for a, b, dz in self._com_blends:
            if t <= a:
                continue
            if t >= b:
                z += dz
                continue
            T = b - a
            tau = (t - a) / T
            z += dz * min_jerk(tau)
            zd += dz * min_jerk_d1(tau) / T
            zdd += dz * min_jerk_d2(tau) / T ** 2
        return z, zd, zdd

    def posture(self, t: float) -> tuple:
        """(q_des, v_des, a_des) at t, interpolated on the grid (held outside it)."""
        N = len(self.grid_t)
        x = (t - self.t_start_s) / self.dt_s
        if x <= 0.0 or N == 1:
            return self.q_table[0].copy(), self.v_table[0].copy(), self.a_table[0].copy()
        i = int(x)
        if i >= N - 1:
            return self.q_table[-1].copy(), self.v_table[-1].copy(), self.a_table[-1].copy()
        s = x - i
        h = self.dt_s
        h10, h01, h11 = s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        dx = (h * h10) * self.v_table[i] + h01 * self._dq[i] + (h * h11) * self.v_table[i + 1]
        qd = pin.integrate(self.model, self.q_table[i], dx)
        va = (1 - s) * self._va_table[i] + s * self._va_table[i + 1]
        nv = self.v_table.shape[1]
        return qd, va[:nv], va[nv:]

    def step_in_flight(self, t: float):
        """The footstep whose swing contains t (``FootstepPlan.step_in_flight``, by bisection)."""
        if not self._ordered_steps:
            return self.footsteps.step_in_flight(t)
        i = bisect.bisect_right(self._liftoff_s, t) - 1
        if i >= 0 and t < self._touchdown_s[i]:
            return self.footsteps.steps[i]
        return None

    def foot_pose_at(self, side: Side, t: float) -> FootPose:
        """``FootstepPlan.foot_pose_at(side, t)``, cached per side and number of touch-downs before t."""
        return self.foot_pose_and_rotation(side, t)[0]

    def foot_pose_and_rotation(self, side: Side, t: float) -> tuple:
        """(``foot_pose_at(side, t)``, its R_WF (3, 3), read-only), cached per side and number of
        touch-downs before t, so a control tick does not rebuild them."""
        side = Side(side)
        if not self._ordered_steps:
            pose = self.footsteps.foot_pose_at(side, t)
            return pose, pose.rotation
        key = (side, bisect.bisect_right(self._touchdown_s, t))
        entry = self._pose_cache.get(key)
        if entry is None:
            pose = self.footsteps.foot_pose_at(side, t)
            R = pose.rotation
            R.setflags(write=False)
            entry = self._pose_cache[key] = (pose, R)
        return entry

    def tick_table(self):
        """The plan's per-tick sample table for the C++ walking tick (``locoqp._control.WalkingPlanTable``, see
        cpp/include/locoqp/control/walking_plan_table.hpp): the posture table, the steps and their swing
        trajectories, the stance poses, the toe-off windows, the ZMP plan and the COM / support heights, copied
        once (built on first use and cached)."""
        if self._tick_table is None:
            self._tick_table = _build_tick_table(self)
        return self._tick_table

    def tick_table_arrays(self) -> dict:
        """The NumPy arrays `tick_table` is built from (e.g. to hand the plan to a C++ program)."""
        return _tick_table_arrays(self)

    def sample(self, t: float) -> WalkingSample:
        """Everything the walking controller needs at time t (s); the swing target, stance poses and COM /
        ZMP references are computed when first read (see `WalkingSample`)."""
        step = self.step_in_flight(t)
        contacts = SIDES if step is None else ((Side.RIGHT,) if step.side is Side.LEFT else (Side.LEFT,))
        tz = max(t, self._zmp_start_s)
        qd, vd, ad = self.posture(t)
        toe = _toe_off_at(self._toe_windows, t) if step is None else None
        return WalkingSample(self, t, tz, contacts, step, qd, vd, ad, toe)


# ---------------------------------------------------------------------------------------------------
def _tick_table_arrays(plan: "WalkingPlan") -> dict:
    """The arrays of `WalkingPlan.tick_table` (names as in cpp/examples/walk_replay.cpp's bundle)."""
    fp = plan.footsteps
    steps = fp.steps
    if not plan._ordered_steps:
        raise ValueError("WalkingPlan.tick_table: the steps overlap or are out of order")
    side_index = {Side.LEFT: 0, Side.RIGHT: 1}
    step_rows = np.array([[side_index[s.side], s.t_liftoff_s, s.t_touchdown_s] for s in steps], dtype=float).reshape(-1, 3)
    swing_rows = np.empty((len(steps), 45))
    for i, s in enumerate(steps):
        w = plan.swings[s.index]
        # the C++ table samples R0 exp(g [w]x) by Rodrigues: R0 + sin(g th)/th R0 K + (1 - cos(g th))/th^2 R0 K^2,
        # th = |w_rel|, K = [w_rel]x
        K = pin.skew(w.w_rel)
        swing_rows[i] = np.concatenate([[w.t0, w.T], w.p0, w.dp, np.ravel(w.R0), np.ravel(w.R0 @ K), np.ravel(w.R0 @ K @ K),
                                        w.w_rel, w.R0 @ w.w_rel, [np.linalg.norm(w.w_rel), w.apex_height_m, w.lead_a,
                                                                  w.lead_b]])
    touchdowns = [-math.inf] + [s.t_touchdown_s for s in steps]  # the pose after k touch-downs, k = 0..n
    stance = {side: np.array([np.concatenate([p.position, np.ravel(p.rotation)])
                              for p in (fp.foot_pose_at(side, t) for t in touchdowns)]) for side in SIDES}
    nv = plan.v_table.shape[1]
    return {
        "t_start": plan.t_start_s, "dt": plan.dt_s, "q": plan.q_table, "v": plan.v_table, "a": plan.a_table,
        "dq": plan._dq if len(plan._dq) else np.zeros((0, nv)), "steps": step_rows, "swings": swing_rows,
        "stance_left": stance[Side.LEFT], "stance_right": stance[Side.RIGHT],
        "toe_offs": np.array([[side_index[x.side], x.t_begin_s, x.t_end_s] for x in plan._toe_windows],
                             dtype=float).reshape(-1, 3),
        "com_z0": plan._com_z0 + plan.com_height_m, "com_blends": np.array(plan._com_blends, dtype=float).reshape(-1, 3),
        "support_t": np.asarray(plan._support_t, dtype=float), "support_z": np.asarray(plan._support_z, dtype=float),
    }


def _build_tick_table(plan: "WalkingPlan"):
    """``locoqp._control.WalkingPlanTable`` of ``plan`` (see `WalkingPlan.tick_table`)."""
    a = _tick_table_arrays(plan)
    zmp = getattr(plan.zmp_plan, "cpp", plan.zmp_plan)
    return _control.WalkingPlanTable(a["t_start"], a["dt"], a["q"], a["v"], a["a"], a["dq"], a["steps"], a["swings"],
                                     a["stance_left"], a["stance_right"], a["toe_offs"], zmp, a["com_z0"],
                                     a["com_blends"], a["support_t"], a["support_z"])


_OVERLOAD_STRIDE = 5  # grid samples between the postures whose static load is checked


def _torque_overload(plan: "WalkingPlan", stride: int = _OVERLOAD_STRIDE) -> float:
    """The largest static joint torque of the planned single-support postures over its limit, max |tau_j| / tau_max_j
    (every ``stride``-th grid sample, `_StaticOverload`)."""
    load = _StaticOverload(plan.ik)
    for i in range(0, len(plan.grid_t), stride):
        step = plan.step_in_flight(float(plan.grid_t[i]))
        if step is not None:
            load.add(plan.q_table[i], step.side.other)
    return load.worst


class _StaticOverload:
    """The largest static joint torque over its limit, max_j |tau_j| / tau_max_j, of single-support postures q:
    tau = g(q) - J_S' f, with g Pinocchio's generalized gravity and f the stance sole's wrench that the floating
    base's six rows determine (J_S,base' f = g_base). Static, because the posture table's accelerations (differences
    of IK solutions) are too rough for the inverse dynamics of light joints; in double support the split of the
    load between the feet is the QP's choice, so those postures are not checked."""

    def __init__(self, ik: PostureIk):
        self.ik, self.model = ik, ik.model
        self.data = self.model.createData()
        lim = np.asarray(self.model.effortLimit[6:], dtype=float)
        self.limit = np.where(lim > 0, lim, np.inf)
        self.worst = 0.0

    def add(self, q: np.ndarray, stance: Side) -> None:
        m, d = self.model, self.data
        g = pin.computeGeneralizedGravity(m, d, q)
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        J = pin.getFrameJacobian(m, d, self.ik.frame_ids[stance.value], pin.LOCAL_WORLD_ALIGNED)
        f = np.linalg.lstsq(J[:, :6].T, g[:6], rcond=None)[0]
        self.worst = max(self.worst, float(np.max(np.abs(g[6:] - J[:, 6:].T @ f) / self.limit)))


def _toe_windows(toe_offs: dict, landings: dict | None = None) -> list:
    """The plan's toe-offs and toe-first landings (step index -> ToeOff) in time order (they do not overlap)."""
    return sorted([*toe_offs.values(), *(landings or {}).values()], key=lambda x: x.t_begin_s)


def _toe_off_at(windows: list, t: float):
    """The toe-off in progress at t (at most one: each lies in a double support), or None."""
    for x in windows:
        if x.active(t):
            return x
        if x.t_begin_s > t:
            return None
    return None


def _support_heights(fp: FootstepPlan, ref, drop_centre: float = 1.0):
    """Support-plane height at the ZMP knots, and the COM-blend knots (times, heights above z = 0)."""
    phases = fp.phases()
    zs = []
    for t in ref.times:
        z = None
        for ph in phases:
            if ph.swing is not None and ph.t_begin_s - 1e-9 <= t <= ph.t_end_s + 1e-9:
                z = float(ph.stance[0].position[2])
                break
        if z is None:  # first or last knot: between the feet of that double support
            ph = phases[0] if t <= phases[0].t_end_s else phases[-1]
            z = float(np.mean([p.position[2] for p in ph.stance]))
        zs.append(z)
    # COM height blends: one minimum-jerk transition per change of support height, superposed
    seq = [(None, float(np.mean([p.position[2] for p in phases[0].stance])))]  # (single-support phase, height)
    for ph in phases:
        if ph.swing is not None:
            seq.append((ph, float(ph.stance[0].position[2])))
    seq.append((None, float(np.mean([p.position[2] for p in phases[-1].stance]))))
    t_begin, t_end = phases[0].t_begin_s, phases[-1].t_end_s
    blends = []  # (t_from, t_to, dz)
    for k in range(len(seq) - 1):
        (pa, za), (pb, zb) = seq[k], seq[k + 1]
        dz = zb - za
        if abs(dz) < 1e-12:
            continue
        ds_begin = pa.t_end_s if pa is not None else t_begin  # touch-down of the foot at the new height
        ds_end = pb.t_begin_s if pb is not None else t_end
        lo = pa.t_begin_s if pa is not None else t_begin
        hi = pb.t_end_s if pb is not None else t_end
        # centred on the weight transfer going up (the COM is close to its height above the higher foot
        # when that foot's single support begins: a low COM there saturates the stance knee), on the
        # touch-down going down (half lowered when the lower foot lands, so that it can reach down)
        c = (COM_RISE_CENTRE * ds_end + (1 - COM_RISE_CENTRE) * ds_begin if dz > 0
             else drop_centre * ds_begin + (1 - drop_centre) * (pa.t_begin_s if pa is not None else t_begin))
        half = 0.5 * (hi - lo) * COM_HEIGHT_BLEND_FRACTION
        a, b = max(lo, c - half), min(hi, c + half)
        if b - a < 1e-6:
            a, b = lo, hi
        blends.append((a, b, dz))
    return (np.asarray(ref.times, dtype=float), np.array(zs)), (seq[0][1], blends)


def _blend(z0, blends, t):
    """z0 + sum of minimum-jerk transitions dz over [t_from, t_to] (C2): z, z_dot, z_ddot at times t."""
    t = np.asarray(t, dtype=float)
    z, zd, zdd = np.full(t.shape, z0), np.zeros(t.shape), np.zeros(t.shape)
    for a, b, dz in blends:
        T = b - a
        tau = np.clip((t - a) / T, 0.0, 1.0)
        z += dz * min_jerk(tau)
        zd += dz * min_jerk_d1(tau) / T
        zdd += dz * min_jerk_d2(tau) / T ** 2
    return z, zd, zdd
