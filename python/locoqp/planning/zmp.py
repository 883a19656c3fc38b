"""ZMP planning by LQR on the COM-ZMP model (Kuindersma, Permenter, Tedrake, ICRA 2014, section 2).

The model, in the world frame W and SI units::

    x = [c_x, c_y, c_dot_x, c_dot_y]    COM position (m) and velocity (m/s)
    u = c_ddot                          COM acceleration (m/s^2)
    x_dot = A x + B u,   y = C x + D u,   D = -z / (z_ddot + g) I      (y: ZMP, m)

and the cost ``int (y - y_d)' Q (y - y_d) + u' R u dt + x_bar(t_f)' Q_f x_bar(t_f)`` (Q > 0, R >= 0,
Q_f the algebraic Riccati solution, x_bar = x - [y_d(t_f); 0]). The optimal cost-to-go is
``J*(x_bar, t) = x_bar' S(t) x_bar + x_bar' s1(t) + s0(t)`` and the optimal policy
``u = -K(t) x_bar - k_ff(t)``.

The work is done in C++ (``locoqp._planning``): for a constant COM height in closed form (S constant,
s1, s0 and the nominal COM exact per segment of the piecewise-linear ZMP reference), for a known COM
height trajectory z(t) by RK4 on a fine grid. See ``cpp/include/locoqp/planning/zmp_planner.hpp`` for
the derivation. A :class:`ZmpPlan` is evaluated at any t >= start_time (scalar or array); beyond
``end_time`` it continues as the balance plan about the final ZMP.

Example::

    planner = ZmpPlanner(com_height=0.9)
    plan = planner.plan(times, zmp_knots, x0)      # times (n,), zmp_knots (n, 2), x0 (4,)
    plan.com(1.3), plan.S(1.3), plan.K(np.linspace(0, plan.duration, 100))
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

from locoqp import _planning
from locoqp.errors import LocoqpInputError

__all__ = ["ZmpPlanner", "ZmpPlan", "ZmpPlanningError"]

GRAVITY = 9.81


class ZmpPlanningError(LocoqpInputError):
    """Bad input to the ZMP planner (names the argument and what was expected)."""


def _scalar(name: str, value, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ZmpPlanningError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0.0):
        raise ZmpPlanningError(f"{name}: expected a finite number{' > 0' if positive else ''}, got {v!r}")
    return v


def _array(name: str, value, shape: tuple, what: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ZmpPlanningError(f"{name}: expected {what}, got {value!r}") from None
    ok = a.ndim == len(shape) and all(s is None or s == d for s, d in zip(shape, a.shape))
    if not ok:
        raise ZmpPlanningError(f"{name}: expected {what}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ZmpPlanningError(f"{name}: values must be finite")
    return np.ascontiguousarray(a)


def _call(fn, *args):
    """Calls into C++, turning its std::invalid_argument (ValueError) into ZmpPlanningError."""
    try:
        return fn(*args)
    except ZmpPlanningError:
        raise
    except ValueError as e:
        raise ZmpPlanningError(str(e)) from None


class ZmpPlanner:
    """LQR ZMP planner on the COM-ZMP model.

    Args:
        com_height: COM height z above the ZMP plane (m, > 0), used by :meth:`plan` and :meth:`balance`.
        Q: ZMP tracking weight (2x2, symmetric positive definite, 1/m^2); default identity.
        R: COM acceleration weight (2x2, symmetric positive semidefinite); default zero, as in the paper.
        gravity: g (m/s^2, > 0).
        max_step: largest RK4 step (s) of :meth:`plan_with_height`.

    Raises:
        ZmpPlanningError (a ValueError) naming the bad argument.
    """

    def __init__(self, com_height: float = 1.0, Q=None, R=None, *, gravity: float = GRAVITY, max_step: float = 0.01):
        z = _scalar("com_height", com_height, positive=True)
        Qm = np.eye(2) if Q is None else _array("Q", Q, (2, 2), "a 2x2 matrix")
        Rm = np.zeros((2, 2)) if R is None else _array("R", R, (2, 2), "a 2x2 matrix")
        g = _scalar("gravity", gravity, positive=True)
        h = _scalar("max_step", max_step, positive=True)
        self._cpp = _call(_planning.ZmpPlanner, z, Qm, Rm, g, h)

    @property
    def com_height(self) -> float:
        return self._cpp.com_height

    @property
    def S(self) -> np.ndarray:
        """Algebraic Riccati solution S_inf (4x4) at the planner's height."""
        return np.array(self._cpp.S)

    @property
    def K(self) -> np.ndarray:
        """Infinite-horizon gain K_inf (2x4): u = -K x_bar - k_ff."""
        return np.array(self._cpp.K)

    def _inputs(self, times, zmp_knots, x0):
        t = _array("times", times, (None,), "a 1-D array of knot times (s)")
        if t.size < 2:
            raise ZmpPlanningError(f"times: expected at least 2 knot times, got {t.size}")
        if not np.all(np.diff(t) > 0.0):
            k = int(np.argmin(np.diff(t) > 0.0)) + 1
            raise ZmpPlanningError(f"times: must be strictly increasing (times[{k}] = {t[k]} <= times[{k - 1}] = {t[k - 1]})")
        y = _array("zmp_knots", zmp_knots, (t.size, 2), f"an ({t.size}, 2) array of ZMP knots (m), one per time")
        if x0 is None:
            x = np.array([y[0, 0], y[0, 1], 0.0, 0.0])
        else:
            x = _array("x0", x0, (4,), "the initial COM state [c_x, c_y, c_dot_x, c_dot_y] (m, m/s)")
        return t, y, x

    def plan(self, times, zmp_knots, x0=None) -> "ZmpPlan":
        """Closed-form plan at the constant COM height.

        Args:
            times: knot times (n,), s, strictly increasing (n >= 2); the plan spans [times[0], times[-1]].
            zmp_knots: ZMP reference knots (n, 2) in W (m); the reference is linear between knots.
            x0: initial COM state (4,) [c; c_dot] at times[0]; default at rest above the first knot.
        """
        t, y, x = self._inputs(times, zmp_knots, x0)
        return ZmpPlan(_call(self._cpp.plan, t, y, x))

    def plan_with_height(self, times, zmp_knots, x0, height_times, height, height_dot=None, height_ddot=None) -> "ZmpPlan":
        """Plan for a known COM height trajectory z(t) (numeric time-varying LQR).

        z(t) is the quintic Hermite interpolant of (height, height_dot, height_ddot) at height_times, which
        must cover [times[0], times[-1]]. When height_dot / height_ddot are omitted they are taken from
        a not-a-knot cubic spline through the heights (zero for a constant height).
        """
        t, y, x = self._inputs(times, zmp_knots, x0)
        th = _array("height_times", height_times, (None,), "a 1-D array of height knot times (s)")
        if th.size < 2:
            raise ZmpPlanningError(f"height_times: expected at least 2 knot times, got {th.size}")
        if not np.all(np.diff(th) > 0.0):
            raise ZmpPlanningError("height_times: must be strictly increasing")
        z = _array("height", height, (th.size,), f"an array of {th.size} COM heights (m), one per height time")
        if np.any(z <= 0.0):
            raise ZmpPlanningError(f"height: COM heights must be > 0 (m), got min {z.min()}")
        if height_dot is None or height_ddot is None:
            if th.size >= 4:
                spline = CubicSpline(th, z)
                zd_fit, zdd_fit = spline(th, 1), spline(th, 2)
            else:
                zd_fit = np.gradient(z, th) if th.size > 1 else np.zeros_like(z)
                zdd_fit = np.zeros_like(z)
        zd = zd_fit if height_dot is None else _array("height_dot", height_dot, (th.size,), f"{th.size} COM height rates (m/s)")
        zdd = zdd_fit if height_ddot is None else _array("height_ddot", height_ddot, (th.size,), f"{th.size} COM height accelerations (m/s^2)")
        return ZmpPlan(_call(self._cpp.plan_with_height, t, y, x, th, z, np.ascontiguousarray(zd), np.ascontiguousarray(zdd)))

    def balance(self, zmp_target, x0=None, start_time: float = 0.0) -> "ZmpPlan":
        """Infinite-horizon LQR about the ZMP target k (2,) in W (m): x_bar = x - [k; 0], s1 = 0, s0 = 0.

        The nominal state is [k; 0] at rest, or, given x0 (4,), the closed-loop decay from x0 at start_time.
        """
        k = _array("zmp_target", zmp_target, (2,), "a 2-D ZMP target (m)")
        t0 = _scalar("start_time", start_time)
        x = None if x0 is None else _array("x0", x0, (4,), "the initial COM state [c_x, c_y, c_dot_x, c_dot_y] (m, m/s)")
        return ZmpPlan(_call(self._cpp.balance, k, x, t0))


class ZmpPlan:
    """A ZMP plan: LQR solution and nominal COM trajectory, evaluable at t >= start_time.

    Every method of time takes a scalar t (s) or an array of times; the result gains a leading axis
    for arrays. Beyond end_time the plan is the balance plan about the final ZMP.
    The C++ object (``locoqp._planning.ZmpPlan``) is :attr:`cpp`; the whole-body controller takes it.
    """

    def __init__(self, cpp: "_planning.ZmpPlan"):
        if not isinstance(cpp, _planning.ZmpPlan):
            raise TypeError("ZmpPlan wraps a locoqp._planning.ZmpPlan; build plans with ZmpPlanner")
        self._cpp = cpp

    def __repr__(self) -> str:
        return (f"ZmpPlan(kind={self.kind!r}, start_time={self.start_time:g}, end_time={self.end_time:g}, "
                f"knots={len(self._cpp.knot_times)})")

    # --- description ------------------------------------------------------------------------------
    @property
    def cpp(self) -> "_planning.ZmpPlan":
        """The wrapped C++ plan (what locoqp._control consumes)."""
        return self._cpp

    @property
    def kind(self) -> str:
        """'closed_form' (constant height), 'numeric' (known height trajectory) or 'balance'."""
        return self._cpp.kind

    @property
    def start_time(self) -> float:
        return self._cpp.start_time

    @property
    def end_time(self) -> float:
        """End t_f of the horizon (s); inf for a balance plan."""
        return self._cpp.end_time

    @property
    def duration(self) -> float:
        """end_time - start_time (s); inf for a balance plan."""
        return self._cpp.duration

    @property
    def x_bar_origin(self) -> np.ndarray:
        """Origin of x_bar (4,): [y_d(t_f); 0] (walking) or [k; 0] (balance)."""
        return np.array(self._cpp.x_bar_origin)

    @property
    def Q(self) -> np.ndarray:
        return np.array(self._cpp.Q)

    @property
    def R(self) -> np.ndarray:
        return np.array(self._cpp.R)

    @property
    def terminal_cost(self) -> np.ndarray:
        """Q_f (4x4), the algebraic Riccati solution at t_f."""
        return np.array(self._cpp.terminal_cost)

    @property
    def knot_times(self) -> np.ndarray:
        return np.array(self._cpp.knot_times)

    @property
    def zmp_knots(self) -> np.ndarray:
        return np.array(self._cpp.zmp_knots)

    # --- evaluation -------------------------------------------------------------------------------
    def _times(self, t):
        ts = np.asarray(t, dtype=float)
        if ts.ndim > 1:
            raise ZmpPlanningError(f"t: expected a time or a 1-D array of times (s), got shape {ts.shape}")
        flat = np.atleast_1d(ts)
        if not np.all(np.isfinite(flat)):
            raise ZmpPlanningError("t: times must be finite")
        if flat.size and flat.min() < self.start_time:
            raise ZmpPlanningError(f"t: the plan starts at {self.start_time} s, got t = {flat.min()} s")
        return np.ascontiguousarray(flat), ts.ndim == 0

    def evaluate(self, t) -> dict:
        """All quantities at t: S, s1, s0, K, k_ff, x_d, u_d, y_d (reference), zmp (nominal), com_height,
        com_height_ddot. Arrays with a leading time axis unless t is a scalar."""
        ts, scalar = self._times(t)
        d = self._cpp.sample_arrays(ts)
        n = ts.size
        out = {
            "S": d["S"].reshape(n, 4, 4),
            "s1": d["s1"],
            "s0": d["s0"],
            "K": d["K"].reshape(n, 2, 4),
            "k_ff": d["k_ff"],
            "x_d": d["x_d"],
            "u_d": d["u_d"],
            "y_d": d["y_d"],
            "com_height": d["com_height"],
            "com_height_ddot": d["com_height_ddot"],
        }
        h = out["com_height"] / (out["com_height_ddot"] + self._cpp.gravity)
        out["zmp"] = out["x_d"][:, :2] - h[:, None] * out["u_d"]
        if scalar:
            out = {k: (float(v[0]) if v.ndim == 1 else v[0]) for k, v in out.items()}
        return out

    def _one(self, t, key):
        return self.evaluate(t)[key]

    def S(self, t):
        """Quadratic term of the cost-to-go (4x4)."""
        return self._one(t, "S")

    def s1(self, t):
        """Linear term of the cost-to-go (4,)."""
        return self._one(t, "s1")

    def s0(self, t):
        """Constant term of the cost-to-go."""
        return self._one(t, "s0")

    def K(self, t):
        """Feedback gain (2x4): u = -K x_bar - k_ff."""
        return self._one(t, "K")

    def k_ff(self, t):
        """Feedforward term (2,), m/s^2."""
        return self._one(t, "k_ff")

    def state(self, t):
        """Nominal COM state x_d = [c; c_dot] (4,), m and m/s."""
        return self._one(t, "x_d")

    def com(self, t):
        """Nominal COM position (2,), m."""
        x = self._one(t, "x_d")
        return x[..., :2]

    def comd(self, t):
        """Nominal COM velocity (2,), m/s."""
        x = self._one(t, "x_d")
        return x[..., 2:]

    def comdd(self, t):
        """Nominal COM acceleration u_d (2,), m/s^2."""
        return self._one(t, "u_d")

    def zmp_ref(self, t):
        """ZMP reference y_d (2,), m."""
        return self._one(t, "y_d")

    def zmp(self, t):
        """ZMP of the nominal trajectory, C x_d + D u_d (2,), m."""
        return self._one(t, "zmp")

    def com_height(self, t):
        """COM height z (m)."""
        return self._one(t, "com_height")

    def sample(self, t: float) -> "_planning.ZmpPlanSample":
        """The C++ ZmpPlanSample at t (what the whole-body controller reads on a tick)."""
        ts, _ = self._times(float(t))
        return self._cpp.sample(float(ts[0]))
