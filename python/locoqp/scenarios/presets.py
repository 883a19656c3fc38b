"""The scenario presets of ``locoqp run``: each one a robot task in a scene with its disturbances."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from locoqp.simulation.disturbances import Hose
from locoqp.simulation.estimation import StateNoise
from locoqp.simulation.terrain import Terrain


@dataclass(frozen=True)
class ScenarioOptions:
    """Options of one run (the command line's flags). None means the scenario's default."""

    robot: str = "talos"
    duration_s: float | None = None
    steps: int | None = None
    speed_mps: float | None = None
    goal: tuple | None = None  # (x m, y m, yaw rad) in W
    impulse_Ns: float | None = None  # push scenario: push with this impulse instead of searching the largest
    pushes: tuple = ()  # `PushSpec`s at the torso (stand and walking scenarios)
    seed: int = 0
    video_path: str | None = None
    viewer: bool = False
    record_qps_path: str | None = None
    sim: str = "mujoco"  # the simulator: "mujoco" or "drake" (locoqp.simulation.make_plant)
    stepping: bool | None = None  # recover from pushes by stepping; None: when the run has pushes


@dataclass(frozen=True)
class ScenarioSpec:
    """A preset: what the robot does (``task``), where (``terrain``) and what happens to it."""

    name: str
    description: str
    task: str  # "stand" | "push" | "walk"
    duration_s: float | None  # None for walks: the plan's duration plus a settling time
    terrain: Callable = field(default=None)  # seed -> Terrain (None: flat)
    payload_kg: float = 0.0  # unmodeled payload at the left hand
    noise: bool = False  # noisy, biased state estimates
    # walking (task "walk"): route "straight" (steps, speed_mps) | "goal" | "turn" (goal x, y, yaw)
    route: str | None = None
    steps: int = 10
    speed_mps: float = 0.25
    goal: tuple | None = None
    mud: bool = False  # viscous drag on shins and feet below 0.3 m
    hose_kg: float = 0.0  # unmodeled hose dragged from the back of the pelvis (see scenario_hose)

    @property
    def uses_seed(self) -> bool:
        """Whether ``ScenarioOptions.seed`` changes the run: it draws the rough terrain or the estimation noise."""
        return self.noise or self.terrain is _rough

    def inapplicable_options(self, options: ScenarioOptions) -> list:
        """[(ScenarioOptions field, why it does not apply)] for the options set that this preset does not take."""
        out = []
        stands = self.task in ("stand", "push")
        for name in ("steps", "speed_mps", "goal"):
            if getattr(options, name) is not None and stands:
                out.append((name, f"does not apply to scenario {self.name!r} (the robot stands)"))
        if self.task == "walk":
            if options.goal is not None and self.route == "straight":
                out.append(("goal", f"does not apply to scenario {self.name!r} (it walks straight: use --steps, --speed)"))
            for name in ("steps", "speed_mps"):
                if getattr(options, name) is not None and self.route != "straight":
                    out.append((name, f"does not apply to scenario {self.name!r} (it walks to a --goal)"))
        if options.impulse_Ns is not None and self.task != "push":
            out.append(("impulse_Ns", f"applies to the push scenario only, not to {self.name!r}"))
        if options.pushes and self.task == "push":
            out.append(("pushes", f"does not apply to scenario {self.name!r} (it finds its own pushes: use --impulse)"))
        return out


def _stairs(seed: int):
    """Two 10 cm risers up (0.4 m treads), a 0.6 m landing, two down, starting 0.5 m ahead."""
    return Terrain.stairs(start_x=0.5, n_steps=2, rise_m=0.1, run_m=0.4, landing_m=0.6)


def _rough(seed: int):
    return Terrain.rough(seed=seed)


def scenario_noise(seed: int):
    """Measurement noise and bias of a plausible state estimator (joint encoders, IMU + leg odometry)."""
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


def scenario_hose(robot, mass_kg: float):
    """The dragged hose: 3 m in 8 links (4 cm diameter), pinned at the back of the root link (pelvis,
    ``Robot.hose_attachment``), friction 0.5 on the ground (rubber on concrete is 0.5-0.8)."""
    link, offset = robot.hose_attachment()
    return Hose(attach_link=link, attach_offset_m=offset, n_links=8, length_m=3.0,
                radius_m=0.02, total_mass_kg=mass_kg, joint_damping_Nms_per_rad=0.5, friction=0.5)


SCENARIOS: dict[str, ScenarioSpec] = {
    s.name: s
    for s in (
        ScenarioSpec("stand", "stand on both feet (infinite-horizon LQR about the support-polygon centre; with --push it "
                              "steps to recover)", "stand", 10.0),
        ScenarioSpec("push", "largest push recovered without a step and with steps from the front, back, left and "
                             "right (bisection), then all four in one run, stepping to recover", "push", 12.0),
        ScenarioSpec("walk", "walk straight (--steps, default 10; --speed m/s)", "walk", None, route="straight"),
        ScenarioSpec("turn", "turn in place, then walk a curve to --goal (default 1.0,0.5,0.8)", "walk", None,
                     route="turn", goal=(1.0, 0.5, 0.8)),
        ScenarioSpec("stairs", "walk up two 10 cm steps, across a landing and down again (--goal x,0,0 past them)",
                     "walk", None, terrain=_stairs, route="goal", goal=(3.0, 0.0, 0.0)),
        ScenarioSpec("rough", "walk straight over rough ground (random height field up to 3 cm, --seed)", "walk", None,
                     terrain=_rough, route="straight", speed_mps=0.2),
        ScenarioSpec("payload", "walk with a 10 kg payload at the left hand that the controller does not know of",
                     "walk", None, payload_kg=10.0, route="straight", speed_mps=0.2),
        ScenarioSpec("mud", "walk through mud: viscous drag on the shins and feet below 0.3 m", "walk", None,
                     mud=True, route="straight", speed_mps=0.2),
        ScenarioSpec("hose", "walk straight dragging a 3 m, 6 kg hose (8 links) from the back of the pelvis, "
                             "unknown to the controller", "walk", None, hose_kg=6.0, route="straight", speed_mps=0.2),
        ScenarioSpec("noisy", "walk on noisy, biased state estimates (joints and base)", "walk", None, noise=True,
                     route="straight", speed_mps=0.2),
    )
}
