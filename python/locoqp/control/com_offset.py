"""`ComOffsetEstimator`: the horizontal offset of the true centre of mass from the controller's model.

An unmodeled load (e.g. a payload of mass m_p held at p_L) moves the COM of robot + load away from the
model's COM c: the true COM is c + d, d = m_p (p_L - c) / (M + m_p) (M the model's mass), horizontally.

Where d shows. Not in the centre of pressure: the feet are light, so the ankle torques the QP sends set the
measured centre of pressure p_meas to the QP's own p_QP (seen within 2 mm in the Atlas payload walk while
d = (0.5, 2.5) cm). Not in the model COM's acceleration either: the load's force is vertical, so the
horizontal contact forces, and with them the model COM's acceleration, are the QP's. It shows in the
centroidal angular momentum L_G of the model (about its COM, world frame W): the load's weight at p_L and
the extra m_p g the feet carry at p_meas make a moment the QP did not plan,
    tau_res = dL_G/dt - (dL_G/dt)_QP = m_p g (p_meas - p_L) x e_z,
and with the true COM over the centre of pressure (p_meas ~ c + d on average), m_p (p_L - p_meas) = M d:
    d_x = tau_res,y / (M g),   d_y = -tau_res,x / (M g).
The estimate is a first-order low-pass (time constant ``time_constant_s``, longer than a step so that the
step-to-step motion averages out; the finite differences of L_G telescope under it) of that sample,
    tau_res,k = (L_G,k - L_G,k-1) / dt - (dL_G/dt)_QP,k-1,
(L_G from the measured state, (dL_G/dt)_QP the QP's planned rate: ``WholeBodyControllerCore.angular_momentum``
and ``planned_angular_momentum_rate``), filtered in the heading frame of the base (yaw only) so that a
load fixed to the body turns with it. A sample spans two ticks with the same contact set and an optimal
QP (no touch-down impact, no fallback). The estimate is bounded in norm by ``max_offset_m``
(``saturated`` says when the bound holds it).

The controller uses d through ``WholeBodyControllerParams.com_offset_xy_m`` (m, W): its COM-ZMP (LQR)
cost takes c + d as the COM, so that the true COM follows the plan. The QP's dynamics stay the model's, so
its planned rate does not include the unmodeled moment and the sample does not depend on the compensation:
the estimate is a filter of the unmodeled moment, not an integrator.
"""

from __future__ import annotations

import math

import numpy as np


class ComOffsetEstimator:
    """Low-pass estimate of the COM offset d (W, m) from the unplanned centroidal angular momentum rate.

    Args:
        weight_N: M g, the model's weight (N), > 0.
        time_constant_s: low-pass time constant (s), > 0.
        max_offset_m: bound on |d| (m), > 0.
    """

    def __init__(self, weight_N: float, time_constant_s: float = 1.0, max_offset_m: float = 0.1):
        for name, val in (("weight_N", weight_N), ("time_constant_s", time_constant_s), ("max_offset_m", max_offset_m)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"ComOffsetEstimator: {name} must be finite and > 0, got {val!r}")
        self.weight_N = float(weight_N)
        self.time_constant_s = float(time_constant_s)
        self.max_offset_m = float(max_offset_m)
        self.reset()

    def reset(self) -> None:
        """Back to d = 0, no previous tick."""
        self._d_H = [0.0, 0.0]  # the estimate in the heading frame H of the base (x forward, y left)
        self._yaw = 0.0
        self._prev = None  # (t, L_x, L_y, planned rate x, y, contact key) of the previous usable tick
        self.saturated = False
        self.samples = 0

    def update(self, t_s: float, angular_momentum_W, planned_angular_momentum_rate_W, contact_key=None,
               base_yaw_rad: float = 0.0) -> np.ndarray:
        """One control tick at t_s (s): the model's centroidal angular momentum at the measured state
        (kg m^2/s, W), the QP's planned rate of this tick (N m, W; NaN after a fallback), a key of the tick's
        contact set (a sample spans two ticks with equal keys) and the base yaw (rad). Returns d (2,) in W (m)."""
        self._yaw = float(base_yaw_rad)
        lx, ly = float(angular_momentum_W[0]), float(angular_momentum_W[1])
        rx, ry = float(planned_angular_momentum_rate_W[0]), float(planned_angular_momentum_rate_W[1])
        t = float(t_s)
        if not (math.isfinite(lx) and math.isfinite(ly) and math.isfinite(t)):
            raise ValueError(f"ComOffsetEstimator.update: non-finite t_s {t_s} or angular_momentum_W {angular_momentum_W}")
        prev = self._prev
        if prev is not None and prev[5] == contact_key and t > prev[0]:
            dt = t - prev[0]
            tx = (lx - prev[1]) / dt - prev[3]
            ty = (ly - prev[2]) / dt - prev[4]
            ex, ey = ty / self.weight_N, -tx / self.weight_N
            c, s = math.cos(self._yaw), math.sin(self._yaw)
            hx, hy = c * ex + s * ey, -s * ex + c * ey  # into the heading frame
            a = dt / (self.time_constant_s + dt)
            dx = self._d_H[0] + a * (hx - self._d_H[0])
            dy = self._d_H[1] + a * (hy - self._d_H[1])
            n = math.hypot(dx, dy)
            self.saturated = n > self.max_offset_m
            if self.saturated:
                dx, dy = dx * self.max_offset_m / n, dy * self.max_offset_m / n
            self._d_H = [dx, dy]
            self.samples += 1
        usable = math.isfinite(rx) and math.isfinite(ry)
        self._prev = (t, lx, ly, rx, ry, contact_key) if usable else None
        return self.offset_xy_m

    @property
    def offset_H_m(self) -> np.ndarray:
        """d (2,) in the heading frame of the base at the last update (m)."""
        return np.array(self._d_H)

    @property
    def offset_xy_m(self) -> np.ndarray:
        """d (2,) in W (m)."""
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        dx, dy = self._d_H
        return np.array([c * dx - s * dy, s * dx + c * dy])


__all__ = ["ComOffsetEstimator"]
