"""Model error in the PLANT only: the simulated robot differs from the controller's Pinocchio model.

``apply_model_error(plant, ModelError(link_mass_scale=1.1))`` changes the compiled MuJoCo model of a
`Plant` in place (call it before ``plant.reset``); the controller keeps the robot's nominal model.

For every body of the robot (the root body and its subtree; hoses are separate trees):

- m_i <- link_mass_scale * m_i, and I_i <- link_mass_scale * inertia_scale * I_i (a uniformly denser link
  scales its inertia with its mass);
- c_i <- com_scale * c_i: the COM offset in the body frame (``body_ipos``);

for every actuated joint: the applied torque is motor_torque_scale x the commanded one (the actuator gain),
still saturated at the joint's torque limits (``actfrcrange``); dry friction ``joint_friction_Nm``
(MuJoCo's ``frictionloss``) and viscous damping ``joint_damping_Nms_per_rad`` are added.

``set_foot_friction(plant, mu)`` sets the Coulomb friction coefficient between the feet and the ground
(the foot geoms' friction wins over the terrain's: they have the higher contact priority).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class ModelError:
    link_mass_scale: float = 1.0
    com_scale: float = 1.0
    inertia_scale: float = 1.0
    motor_torque_scale: float = 1.0
    joint_friction_Nm: float = 0.0
    joint_damping_Nms_per_rad: float = 0.0

    def __post_init__(self):
        for name in ("link_mass_scale", "inertia_scale", "motor_torque_scale"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"ModelError.{name}: expected a positive finite scale, got {v!r}")
        for name in ("com_scale", "joint_friction_Nm", "joint_damping_Nms_per_rad"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"ModelError.{name}: expected a finite value >= 0, got {v!r}")


def robot_body_ids(plant) -> np.ndarray:
    """MuJoCo body ids of the robot: its root body and every body below it."""
    m = plant.model
    ids = []
    for b in range(1, m.nbody):
        a = b
        while a > 0 and a != plant.root_body_id:
            a = m.body_parentid[a]
        if a == plant.root_body_id:
            ids.append(b)
    return np.array(ids, dtype=int)


def _actuated_dofs(plant) -> np.ndarray:
    m = plant.model
    return np.array([m.jnt_dofadr[m.actuator_trnid[a, 0]] for a in plant.actuator_ids], dtype=int)


def apply_model_error(plant, error: ModelError) -> None:
    """Change ``plant.model`` in place by ``error`` (see the module docstring).

    Not with payloads: MuJoCo fuses a welded payload into its link's body, so its mass would be scaled too."""
    if plant.payloads:
        raise ValueError("apply_model_error: the plant has payloads (fused into their links' bodies by MuJoCo, "
                         "they would be scaled with them); model error and payloads cannot be combined")
    m = plant.model
    bodies = robot_body_ids(plant)
    m.body_mass[bodies] *= error.link_mass_scale
    m.body_inertia[bodies] *= error.link_mass_scale * error.inertia_scale
    m.body_ipos[bodies] *= error.com_scale
    m.actuator_gainprm[plant.actuator_ids, 0] *= error.motor_torque_scale
    dofs = _actuated_dofs(plant)
    m.dof_frictionloss[dofs] += error.joint_friction_Nm
    m.dof_damping[dofs] += error.joint_damping_Nms_per_rad
    _recompute_derived(plant)


def set_foot_friction(plant, mu: float) -> None:
    """Coulomb friction coefficient mu of the feet on the ground (plant only; the controller keeps robot.mu)."""
    if not (np.isfinite(mu) and mu > 0):
        raise ValueError(f"friction coefficient: expected a positive finite number, got {mu!r}")
    for ids in plant.foot_geom_ids.values():
        plant.model.geom_friction[ids, 0] = mu


def _recompute_derived(plant) -> None:
    """Subtree masses and the constant parts MuJoCo derives from the masses (mj_setConst)."""
    mujoco.mj_setConst(plant.model, plant.data)
