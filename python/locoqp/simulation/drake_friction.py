"""Joint dry (Coulomb) friction for Drake's `MultibodyPlant`, from the URDF's ``<dynamics friction=...>``.

Drake's parser ignores a URDF joint's ``friction`` (MultibodyPlant has no joint dry friction,
RobotLocomotion/drake#18932); MuJoCo's URDF importer reads the same attribute as the joint's
``frictionloss``. Talos' URDF gives F = 1 N m on its torso, head, arm and gripper joints; with it Drake's Talos
walks the payload and hose scenarios as MuJoCo's does, and after a push from the back its friction torques
are MuJoCo's joint by joint until the heels strike (README, Drake section: ``bench_drake.py --friction-trace``).
`JointFriction` applies
it, per discrete step of dt_s, through the plant's applied generalized force input, as a regularised
Coulomb torque on each such joint i:

    tau_f,i = -F_i v_i / max(|v_i|, v_s,i)        (N m; v_i rad/s or m/s, the joint's rate at the step's start)

That is -F_i sign(v_i) sliding (|v_i| >= v_s,i) and a viscous damping c_i = F_i / v_s,i (N m s/rad) near rest.
The torque is not an actuator's: it does not pass the actuators' limits, and the controller never sees it.

Stability. Drake's applied forces are explicit (evaluated at the step's start), so near rest the joint is
I_i dv/dt = -c_i v with explicit Euler: v+ = (1 - dt c_i / I_i) v. It decays without a sign flip if
dt c_i / I_i <= 1 and is stable if it is < 2. I_i (kg m^2) is the joint's smallest inertia: the one it
has when every other degree of freedom (the free base's too) is free, I_i = 1 / (M^-1)_ii of the plant's
mass matrix M at the reset pose. Choosing

    v_s,i = F_i dt / (GAIN I_i)        (rad/s), i.e. dt c_i / I_i = GAIN = 0.5,

halves v per step near rest (no overshoot, margin 4 to the stability limit), at the smallest v_s the step
allows: v_s is the rate at which the joint creeps under a steady torque tau < F (v = v_s tau / F); a sharper
Coulomb law (smaller v_s) needs a smaller dt or an implicit (constraint) model such as MuJoCo's. For
Talos at 1 kHz (F = 1 N m): I_i = 0.15 and 0.26 kg m^2 on the torso (v_s 0.013 and 0.008 rad/s), 0.004 to
0.19 kg m^2 on the arms (v_s 0.01 to 0.5 rad/s), 0.005 and 0.03 kg m^2 on the head (0.44, 0.07 rad/s),
0.0011 kg m^2 on the grippers (1.8 rad/s); `JointFriction.inertia` and `.v_s` give the values.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

GAIN = 0.5  # dt c / I near rest: the fraction of a joint's rate the friction removes per step (< 1: no overshoot)


def urdf_joint_friction(urdf_xml: str) -> dict:
    """{joint name: F (N m, or N for a prismatic joint)} of every joint whose ``<dynamics friction>`` > 0."""
    out = {}
    for j in ET.fromstring(urdf_xml).iter("joint"):
        d = j.find("dynamics")
        if d is not None and float(d.get("friction", "0")) > 0.0:
            out[j.get("name")] = float(d.get("friction"))
    return out


class JointFriction:
    """The regularised Coulomb friction of the module docstring on ``friction`` {joint name: F} of ``instance``.

    Build after Finalize with the plant's context at the reset pose (it sets v_s from the mass matrix there);
    then ``apply(plant_context)`` once per discrete step, before it.
    """

    def __init__(self, plant, instance, friction: dict, dt_s: float, plant_context):
        self._port = plant.get_applied_generalized_force_input_port()
        self.names = sorted(friction)
        self.dofs = np.array([plant.GetJointByName(n, instance).velocity_start() for n in self.names], dtype=int)
        self.F = np.array([friction[n] for n in self.names], dtype=float)
        M_inv_diag = np.diag(np.linalg.inv(plant.CalcMassMatrix(plant_context)))
        self.inertia = 1.0 / M_inv_diag[self.dofs]  # kg m^2: each joint's smallest (all others free)
        self.v_s = self.F * dt_s / (GAIN * self.inertia)  # rad/s
        self._nv = plant.num_velocities()
        self._tau = np.zeros(self._nv)
        self._neg_F = -self.F
        self._vi, self._den = np.zeros(len(self.dofs)), np.zeros(len(self.dofs))  # per-step buffers (no allocation)
        self._plant = plant
        self.enabled = len(self.names) > 0
        self._fixed = None  # the input's FixedInputPortValue, set in place each step (no new value per step)

    def torques(self, v: np.ndarray) -> np.ndarray:
        """(nv,) generalized forces for Drake's velocities v (nv,): tau_f on the friction joints, 0 elsewhere."""
        vi, den = self._vi, self._den
        np.take(v, self.dofs, out=vi)
        np.maximum(np.abs(vi, out=den), self.v_s, out=den)
        np.multiply(self._neg_F, vi, out=vi)
        self._tau.put(self.dofs, np.divide(vi, den, out=vi))
        return self._tau

    def torques_of(self, names) -> np.ndarray:
        """The friction torques of the last `apply` (N m) on the joints ``names`` (0 for a joint without friction)."""
        index = dict(zip(self.names, self.dofs))
        return np.array([self._tau[index[n]] if n in index else 0.0 for n in names])

    def apply(self, plant_context) -> None:
        """Set the applied generalized force input to this step's friction torques."""
        self._set(plant_context, self.torques(self._plant.GetVelocities(plant_context)))

    def clear(self, plant_context) -> None:
        """No friction torque (the input set to zeros)."""
        self._tau[:] = 0.0
        self._set(plant_context, self._tau)

    def _set(self, plant_context, tau: np.ndarray) -> None:
        if self._fixed is None:
            self._fixed = self._port.FixValue(plant_context, tau)
        else:
            self._fixed.GetMutableData().get_mutable_value().SetFromVector(tau)
