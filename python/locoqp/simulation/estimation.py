"""State estimate handed to the controller: ground truth, or truth plus seeded white noise and constant bias.

All quantities in Pinocchio's conventions (see `locoqp.simulation.state`). Orientation noise/bias is a
rotation vector (rad) applied in the base frame: R_meas = R_true exp([n]x). Joint entries are scalars
(same for every joint) or arrays over the nv - 6 joints in Pinocchio's v-order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class StateNoise:
    """Standard deviations (white, per measurement) and constant biases. Units: m, rad, m/s, rad/s."""

    seed: int = 0
    joint_position_std: float = 0.0
    joint_velocity_std: float = 0.0
    base_position_std: float = 0.0
    base_orientation_std: float = 0.0
    base_linear_velocity_std: float = 0.0
    base_angular_velocity_std: float = 0.0
    joint_position_bias: object = 0.0
    joint_velocity_bias: object = 0.0
    base_position_bias: tuple = (0.0, 0.0, 0.0)
    base_orientation_bias: tuple = (0.0, 0.0, 0.0)
    base_linear_velocity_bias: tuple = (0.0, 0.0, 0.0)
    base_angular_velocity_bias: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for k in ("joint_position_std", "joint_velocity_std", "base_position_std", "base_orientation_std",
                  "base_linear_velocity_std", "base_angular_velocity_std"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"StateNoise.{k}: expected a finite standard deviation >= 0, got {v!r}")


def perturb_quat_xyzw(quat_xyzw, r) -> np.ndarray:
    """The unit quaternion (x, y, z, w) of R exp([r]x): ``quat_xyzw`` (of R) rotated by the rotation vector
    r (rad) in its own (body) frame. Pinocchio's SO(3) exponential and quaternion product."""
    quat = pin.Quaternion(np.asarray(quat_xyzw, dtype=float)) * pin.Quaternion(pin.exp3_quat(np.asarray(r, dtype=float)))
    quat.normalize()
    return quat.coeffs()


class StateEstimator:
    """measure(q, v) -> (q_meas, v_meas). With ``noise=None`` it returns copies of the truth."""

    def __init__(self, nq: int, nv: int, noise: StateNoise | None = None):
        self.nq, self.nv = nq, nv
        self.noise = noise
        self.rng = np.random.default_rng(noise.seed if noise else 0)
        nj = nv - 6
        if noise is not None:
            for k in ("joint_position_bias", "joint_velocity_bias"):
                b = np.broadcast_to(np.asarray(getattr(noise, k), dtype=float), (nj,)) if np.ndim(getattr(noise, k)) == 0 else np.asarray(getattr(noise, k), dtype=float)
                if b.shape != (nj,) or not np.all(np.isfinite(b)):
                    raise ValueError(f"StateNoise.{k}: expected a scalar or {nj} finite values, got shape {b.shape}")
            self._jpb = np.broadcast_to(np.asarray(noise.joint_position_bias, dtype=float), (nj,)).copy()
            self._jvb = np.broadcast_to(np.asarray(noise.joint_velocity_bias, dtype=float), (nj,)).copy()

    @property
    def ground_truth(self) -> bool:
        return self.noise is None

    def measure(self, q: np.ndarray, v: np.ndarray):
        if self.noise is None:
            return q.copy(), v.copy()
        n, g = self.noise, self.rng
        nj = self.nv - 6
        qm, vm = q.copy(), v.copy()
        qm[0:3] += np.asarray(n.base_position_bias) + n.base_position_std * g.standard_normal(3)
        r = np.asarray(n.base_orientation_bias, dtype=float) + n.base_orientation_std * g.standard_normal(3)
        qm[3:7] = perturb_quat_xyzw(q[3:7], r)
        qm[7:] += self._jpb + n.joint_position_std * g.standard_normal(nj)
        vm[0:3] += np.asarray(n.base_linear_velocity_bias) + n.base_linear_velocity_std * g.standard_normal(3)
        vm[3:6] += np.asarray(n.base_angular_velocity_bias) + n.base_angular_velocity_std * g.standard_normal(3)
        vm[6:] += self._jvb + n.joint_velocity_std * g.standard_normal(nj)
        return qm, vm


class MeasurementDelay:
    """Latency and dropout of the state estimate, applied to the stream of measurements, one per tick.

    ``delay(q, v)`` takes tick k's measurement and returns the one the controller sees at tick k: the
    measurement of tick k - n with n = round(latency_s / dt_s) (the first one while fewer than n exist),
    except that with probability ``dropout`` a tick gets no new estimate and the controller sees the same
    state as at the previous tick (a seeded Bernoulli draw per tick).
    """

    def __init__(self, latency_s: float, dt_s: float, dropout: float = 0.0, seed: int = 0):
        if not (np.isfinite(latency_s) and latency_s >= 0):
            raise ValueError(f"MeasurementDelay.latency_s: expected a finite value >= 0 s, got {latency_s!r}")
        if not (np.isfinite(dt_s) and dt_s > 0):
            raise ValueError(f"MeasurementDelay.dt_s: expected a positive tick period, got {dt_s!r}")
        if not (np.isfinite(dropout) and 0 <= dropout < 1):
            raise ValueError(f"MeasurementDelay.dropout: expected a probability in [0, 1), got {dropout!r}")
        self.latency_ticks = int(round(latency_s / dt_s))
        self.dropout = float(dropout)
        self.rng = np.random.default_rng(seed)
        self._buffer = []  # the last latency_ticks + 1 measurements, oldest first
        self._last = None

    def __call__(self, q: np.ndarray, v: np.ndarray):
        self._buffer.append((q.copy(), v.copy()))
        if len(self._buffer) > self.latency_ticks + 1:
            del self._buffer[0]
        if self._last is not None and self.dropout > 0 and self.rng.random() < self.dropout:
            return self._last[0].copy(), self._last[1].copy()
        self._last = self._buffer[0]
        return self._last[0].copy(), self._last[1].copy()
