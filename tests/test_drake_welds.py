"""The URDF's fixed joints merged away for Drake (`locoqp.simulation.drake_welds`): the same rigid bodies, checked
against Pinocchio on a small URDF and against Drake's own welds on Talos (27 fixed joints)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from locoqp.robots import Robot
from locoqp.simulation.drake_welds import merge_fixed_joints

# a base, a fixed child rotated and offset with an off-axis inertia, a fixed grandchild, and a revolute joint
# whose parent is the fixed child (its origin must be re-expressed in the base)
SMALL_URDF = """<robot name="small">
  <link name="base"><inertial><origin xyz="0.01 0.02 -0.03" rpy="0.1 0.2 0.3"/><mass value="2.0"/>
    <inertia ixx="0.05" ixy="0.001" ixz="-0.002" iyy="0.06" iyz="0.003" izz="0.07"/></inertial></link>
  <link name="sensor"><inertial><origin xyz="0.1 -0.05 0.2" rpy="-0.4 0.5 0.6"/><mass value="0.7"/>
    <inertia ixx="0.004" ixy="0.0002" ixz="0.0001" iyy="0.005" iyz="-0.0003" izz="0.006"/></inertial></link>
  <link name="frame"/>
  <link name="arm"><inertial><origin xyz="0 0 -0.2" rpy="0 0 0"/><mass value="1.5"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.003"/></inertial></link>
  <joint name="sensor_fix" type="fixed"><parent link="base"/><child link="sensor"/>
    <origin xyz="0.3 0.1 -0.2" rpy="0.7 -0.3 1.1"/></joint>
  <joint name="frame_fix" type="fixed"><parent link="sensor"/><child link="frame"/>
    <origin xyz="0.05 0 0" rpy="0 0 0.5"/></joint>
  <joint name="arm_joint" type="revolute"><parent link="sensor"/><child link="arm"/>
    <origin xyz="0.0 0.2 0.1" rpy="0.2 0.1 -0.4"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="5"/></joint>
</robot>"""


def _dynamics(xml: str, q: np.ndarray, v: np.ndarray):
    model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
    data = model.createData()
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T, pin.rnea(model, data, q, v, np.zeros(model.nv)), model


def test_merged_urdf_has_the_same_dynamics_in_pinocchio():
    """Pinocchio lumps fixed joints itself: the original and the merged URDF give the same mass matrix and bias
    forces at a tumbling state, and the merged URDF has no fixed joint and no merged link left."""
    merged = merge_fixed_joints(SMALL_URDF)
    assert "fixed" not in merged and 'name="sensor"' not in merged and 'name="frame"' not in merged
    q = pin.neutral(pin.buildModelFromXML(SMALL_URDF, pin.JointModelFreeFlyer()))
    q[:3] = [0.1, -0.2, 0.3]
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.3, -0.4, 1.7)).coeffs()
    q[7] = 0.8
    v = np.array([0.8, -0.5, 1.2, 0.6, -0.9, 1.1, 1.5])
    M0, b0, m0 = _dynamics(SMALL_URDF, q, v)
    M1, b1, m1 = _dynamics(merged, q, v)
    assert m1.nbodies == m0.nbodies  # (Pinocchio's bodies: the universe, the base, the arm)
    assert np.allclose(M1, M0, atol=1e-12, rtol=0) and np.allclose(b1, b0, atol=1e-12, rtol=0)
    assert np.abs(M0 - M0[0, 0] * np.eye(7)).max() > 0.1  # (not a trivial mass matrix)


def test_talos_merged_in_drake_is_drakes_welded_talos():
    """Drake's Talos with its 27 fixed joints merged: 27 bodies fewer, no weld, and the same mass matrix and the
    same state after 20 steps from a tumbling state under constant torques as with Drake's welds."""
    pytest.importorskip("pydrake", reason="the drake extra (pip install '.[drake]') is part of the test extra")
    from locoqp.simulation.drake_plant import DrakePlant
    from pydrake.multibody.tree import JointIndex

    robot = Robot.load("talos")
    welded, merged = DrakePlant(robot, merge_welds=False), DrakePlant(robot)
    assert welded.plant.num_bodies() - merged.plant.num_bodies() == 27
    assert all(merged.plant.get_joint(JointIndex(i)).num_velocities() > 0 for i in range(merged.plant.num_joints()))
    q = robot.q_nominal.copy()
    q[2] += 2.0
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.3, -0.4, 1.7)).coeffs()
    v = np.zeros(robot.nv)
    v[:6], v[6:] = [0.8, -0.5, 1.2, 0.6, -0.9, 1.1], 0.2
    tau = 0.3 * np.asarray(robot.torque_upper)
    for p in (welded, merged):
        p.reset(q, v)
    assert np.allclose(merged.mass_matrix(), welded.mass_matrix(), atol=1e-12, rtol=0)
    for _ in range(20):
        welded.step(tau)
        merged.step(tau)
    (qw, vw), (qm, vm) = welded.true_state(), merged.true_state()
    assert np.abs(qw - q).max() > 0.01  # (it moved)
    assert np.allclose(qm, qw, atol=1e-9, rtol=0) and np.allclose(vm, vw, atol=1e-9, rtol=0)
