"""Joint dry friction in Drake (locoqp.simulation.drake_friction): a URDF pendulum held by its friction below
the gravity torque's F and swinging above it; Talos' friction read as MuJoCo reads it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from locoqp.robots import Robot
from locoqp.simulation import make_plant
from locoqp.simulation.drake_friction import JointFriction, urdf_joint_friction

pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")

MASS_KG, ARM_M, G = 2.0, 1.0, 9.81
TAU_GRAVITY_NM = MASS_KG * G * ARM_M  # the arm held horizontal: 19.62 N m about the joint
DT_S, T_S = 0.001, 0.5


def _pendulum_urdf(friction_Nm: float) -> str:
    """A 2 kg point-like bob 1 m along x from a revolute joint about y (pitch), fixed to the world."""
    return f"""<robot name="pendulum">
  <link name="world"/>
  <link name="arm"><inertial><origin xyz="{ARM_M} 0 0"/><mass value="{MASS_KG}"/>
    <inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="pivot" type="revolute"><parent link="world"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-10" upper="10" effort="100" velocity="100"/><dynamics damping="0" friction="{friction_Nm}"/></joint>
</robot>"""


def swing_rad(friction_Nm: float, with_friction: bool = True) -> float:
    """|angle change| of the pendulum released at rest, horizontal, after T_S of 1 kHz discrete steps."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.systems.analysis import Simulator

    xml = _pendulum_urdf(friction_Nm)
    plant = MultibodyPlant(DT_S)
    (inst,) = Parser(plant).AddModelsFromString(xml, "urdf")
    plant.Finalize()
    sim = Simulator(plant)
    ctx = sim.get_mutable_context()
    plant.SetPositions(ctx, [0.0])
    friction = JointFriction(plant, inst, urdf_joint_friction(xml), DT_S, ctx)
    assert friction.names == ["pivot"] and np.isclose(friction.inertia[0], MASS_KG * ARM_M**2, rtol=1e-2)
    for i in range(round(T_S / DT_S)):
        if with_friction:
            friction.apply(ctx)
        else:
            friction.clear(ctx)
        sim.AdvanceTo((i + 1) * DT_S)
    return abs(float(plant.GetPositions(ctx)[0]))


def test_friction_above_the_load_holds_the_joint():
    # creep below F: v = v_s tau / F (the regularisation), v_s = F dt / (0.5 I); the bound is 1.5 times that drift
    F = 1.5 * TAU_GRAVITY_NM
    creep_rad = F * DT_S / (0.5 * MASS_KG * ARM_M**2) * TAU_GRAVITY_NM / F * T_S
    assert swing_rad(F) < 1.5 * creep_rad < 0.02


def test_friction_below_the_load_lets_it_swing_and_no_friction_swings_freely():
    moved = swing_rad(0.5 * TAU_GRAVITY_NM)
    free = swing_rad(1.5 * TAU_GRAVITY_NM, with_friction=False)  # negative control: the holding F, switched off
    assert moved > 0.3
    assert free > moved  # friction still slows it


def test_talos_friction_is_mujocos_frictionloss():
    robot = Robot.load("talos")
    F = urdf_joint_friction(robot.urdf_xml)
    mj = make_plant(robot, "mujoco")
    loss = {mujoco.mj_id2name(mj.model, mujoco.mjtObj.mjOBJ_JOINT, j): float(mj.model.dof_frictionloss[mj.model.jnt_dofadr[j]])
            for j in range(mj.model.njnt) if mj.model.dof_frictionloss[mj.model.jnt_dofadr[j]] > 0}
    assert F == loss and len(F) == 20
