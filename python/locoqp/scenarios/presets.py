"""The scenario presets of ``locoqp run``: each one a robot task in a scene with its disturbances."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


@dataclass(frozen=True)
class ScenarioOptions:
    """Options of one run (the command line's flags). None means the scenario's default."""

    robot: str = "talos"
    duration_s: float | None = None
    steps: int | None = None
    speed_mps: float | None = None
    goal: tuple | None = None  # (x m, y m, yaw rad) in W
    impulse_Ns: float | None = None  # push scenario: push with this impulse instead of searching the largest
    seed: int = 0
    video_path: str | None = None
    viewer: bool = False
    record_qps_path: str | None = None


@dataclass(frozen=True)
class ScenarioSpec:
    """A preset: what the robot does (``task``), where (``terrain``) and what happens to it."""

    name: str
    description: str
    task: str  # "stand" | "push"
    duration_s: float
    terrain: Callable = field(default=None)  # seed -> Terrain (None: flat)
    payload_kg: float = 0.0  # unmodeled payload at the left hand
    noise: bool = False  # noisy, biased state estimates


def _noise(seed: int):
    """Measurement noise and bias of a plausible state estimator (joint encoders, IMU + leg odometry)."""
    from locoqp.simulation.estimation import StateNoise

    return StateNoise(
        seed=seed,
        joint_position_std=2e-4,
        joint_velocity_std=5e-3,
        base_position_std=1e-3,
        base_orientation_std=2e-3,
        base_linear_velocity_std=5e-3,
        base_angular_velocity_std=5e-3,
        joint_position_bias=5e-4,
        base_orientation_bias=(0.005, -0.005, 0.0),
        base_linear_velocity_bias=(0.005, 0.0, 0.0),
    )


SCENARIOS: dict[str, ScenarioSpec] = {
    s.name: s
    for s in (
        ScenarioSpec("stand", "stand on both feet (infinite-horizon LQR about the support-polygon centre)", "stand", 10.0),
        ScenarioSpec("push", "largest push recovered without a step from the front, back, left and right (bisection), "
                             "then all four in one run", "push", 12.0),
        ScenarioSpec("payload", "stand holding a 10 kg payload at the left hand that the controller does not know of",
                     "stand", 10.0, payload_kg=10.0),
        ScenarioSpec("noisy", "stand on noisy, biased state estimates (joints and base)", "stand", 10.0, noise=True),
    )
}
