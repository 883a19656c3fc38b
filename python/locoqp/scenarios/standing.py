"""Standing scenarios: balance on both feet, pushes, payloads, noisy estimates (no stepping)."""

from __future__ import annotations

import numpy as np

from locoqp.scenarios.runner import run_loop

# Direction a push comes FROM -> unit force direction in W (x forward, y left).
PUSH_DIRECTIONS = {
    "front": np.array([-1.0, 0.0, 0.0]),
    "back": np.array([1.0, 0.0, 0.0]),
    "left": np.array([0.0, -1.0, 0.0]),
    "right": np.array([0.0, 1.0, 0.0]),
}
PUSH_DURATION_S = 0.1


class StandingController:
    """`BalanceController` with the references the run log wants."""

    def __init__(self, robot, **kwargs):
        from locoqp.control import BalanceController

        self.robot = robot
        self.ctrl = BalanceController(robot, **kwargs)

    def step(self, t, q, v):
        return self.ctrl.step(t, q, v)

    @property
    def last_info(self):
        return self.ctrl.last_info

    def support_polygons(self, q0):
        """[(t_start, t_end, vertices (k, 2) in W)]: both feet, the whole run."""
        from locoqp.robots.robot import convex_hull_2d

        pts = self.robot.contact_points_world(q0)
        return [(0.0, float("inf"), convex_hull_2d(np.vstack([pts["left"][:, :2], pts["right"][:, :2]])))]

    def references(self, t):
        k = self.ctrl.zmp_target
        com_ref = np.array([k[0], k[1], self.ctrl.com_height_m])
        return com_ref, k, (True, True)


def push_disturbance(robot, direction: str, impulse_Ns: float, start_s: float, duration_s: float = PUSH_DURATION_S):
    """A push of ``impulse_Ns`` at the robot's torso (its ``[links] torso``, else the root link), from
    ``direction``, over ``duration_s``."""
    from locoqp.simulation.disturbances import Push

    if direction not in PUSH_DIRECTIONS:
        raise ValueError(f"direction: expected one of {sorted(PUSH_DIRECTIONS)}, got {direction!r}")
    if not impulse_Ns >= 0:
        raise ValueError(f"impulse_Ns: expected >= 0, got {impulse_Ns}")
    force = PUSH_DIRECTIONS[direction] * (impulse_Ns / duration_s)
    return Push(force_N=tuple(force), body=robot.links.get("torso", robot.root_link), start_s=start_s, duration_s=duration_s)


def recovers_from_push(robot, direction: str, impulse_Ns: float, *, settle_s: float = 0.5, recover_s: float = 3.0,
                       com_tolerance_m: float = 0.03, sim: str = "mujoco") -> bool:
    """One trial in simulator ``sim``: stand, push, and check the robot is up with its COM back near the
    target at the end."""
    from locoqp.simulation import make_plant

    push = push_disturbance(robot, direction, impulse_Ns, start_s=settle_s)
    plant = make_plant(robot, sim, disturbances=[push], visual_meshes=False)
    plant.reset(robot.q_nominal)
    ctrl = StandingController(robot)
    out = run_loop(plant, robot, ctrl, settle_s + PUSH_DURATION_S + recover_s, scenario="push-trial")
    if out.fell or out.interrupted:
        return False
    com = plant.com_W()
    return bool(np.linalg.norm(com[:2] - ctrl.ctrl.zmp_target) < com_tolerance_m)


def largest_recovered_impulse(robot, direction: str, *, upper_Ns: float = 200.0, resolution_Ns: float = 5.0,
                              **trial) -> float:
    """Bisection for the largest impulse (N s) from ``direction`` recovered without a step.

    Assumes recovery is monotone in the impulse (true in practice for a standing balance controller);
    the answer is within ``resolution_Ns`` below the true threshold.
    """
    lo, hi = 0.0, upper_Ns
    if recovers_from_push(robot, direction, hi, **trial):
        return hi
    while hi - lo > resolution_Ns:
        mid = 0.5 * (lo + hi)
        if recovers_from_push(robot, direction, mid, **trial):
            lo = mid
        else:
            hi = mid
    return lo
