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

import locoqp._planning  # noqa: F401  (binds the planning types that locoqp._control takes)
import locoqp._solver  # noqa: F401
from locoqp import _control


class ComOffsetEstimator(_control.ComOffsetEstimatorCore):
    """Low-pass estimate of the COM offset d (W, m) from the unplanned centroidal angular momentum rate (the C++
    estimator of cpp/include/locoqp/control/com_offset_estimator.hpp, which the walking tick runs).

    Args:
        weight_N: M g, the model's weight (N), > 0.
        time_constant_s: low-pass time constant (s), > 0.
        max_offset_m: bound on |d| (m), > 0.
    Attributes: offset_xy_m (d in W), offset_H_m (d in the heading frame), saturated, samples.
    """

    def __init__(self, weight_N: float, time_constant_s: float = 1.0, max_offset_m: float = 0.1):
        for name, val in (("weight_N", weight_N), ("time_constant_s", time_constant_s), ("max_offset_m", max_offset_m)):
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0):
                raise ValueError(f"ComOffsetEstimator: {name} must be finite and > 0, got {val!r}")
        super().__init__(float(weight_N), float(time_constant_s), float(max_offset_m))

    def update(self, t_s: float, angular_momentum_W, planned_angular_momentum_rate_W, contact_key=None,
               base_yaw_rad: float = 0.0) -> np.ndarray:
        """One control tick at t_s (s): the model's centroidal angular momentum at the measured state
        (kg m^2/s, W), the QP's planned rate of this tick (N m, W; NaN after a fallback), a key of the tick's
        contact set (any hashable: a sample spans two ticks with equal keys) and the base yaw (rad). Returns d (2,)
        in W (m)."""
        L = np.asarray(angular_momentum_W, dtype=float)[:3]
        rate = np.asarray(planned_angular_momentum_rate_W, dtype=float)[:3]
        return super().update(float(t_s), L, rate, hash(contact_key), float(base_yaw_rad))


__all__ = ["ComOffsetEstimator"]
