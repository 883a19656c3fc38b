"""`DrakePlant`: a `Robot` simulated by Drake's discrete `MultibodyPlant`, with the interface of `Plant`.

    plant = DrakePlant(Robot.load("atlas"), terrain=Terrain.flat(), dt_sim=0.001)
    plant.reset()                  # nominal pose, feet on the ground
    q, v = plant.state()           # Pinocchio conventions (see locoqp.simulation.drake_state)
    plant.step(tau)                # tau (nu,) N m in robot.actuated_joint_names order, held for control_dt
    plant.foot_contacts()["left"].normal_force_N, plant.cop_W(), plant.com_W()

The scene (contact model, terrain, payloads) is described in `locoqp.simulation.drake_scene`. Stepping is
the discrete plant's own update (SAP by default) by dt_sim per update, run directly (as Drake's `Simulator`
would run it, without its event scheduling; ``simulator_steps=True``: through the Simulator). Contact
forces are the plant's sampled outputs: those of the last discrete step (use_sampled_output_ports), so
reading them costs no extra contact solve.

Disturbances (`locoqp.simulation.disturbances`), as in the MuJoCo plant:
- `Push`: an `ExternallyAppliedSpatialForce` at the push point, while ``push.active(t)`` at a step's start;
- `Drag` (mud): f = -c v_com (W) at the COM of each listed body whose COM is below the height, per dt_sim;
- `Payload`: a box body welded to its link (a part of the robot's model instance: in com_W, total_mass_kg);
- `Hose`: a chain of capsule links (a free first link, `BallRpyJoint`s between links with the hose's
  damping), pinned to the robot by SAP's ball constraint (force, no moment), in its own model instance, so
  the robot's state and mass matrix are the Pinocchio model's. It touches the terrain only.
Joint dry friction: the URDF's ``<dynamics friction>`` (MuJoCo's frictionloss), a regularised Coulomb
torque per dt_sim through the applied generalized force input (`locoqp.simulation.drake_friction`).
Noise: the shared `StateEstimator` on the true state, drawn once per simulation step.

Torques beyond the robot's limits saturate at the actuators (clamped to [lower, upper] before they are
applied, as MuJoCo's ctrlrange does); `last_saturated` tells which did. Non-finite or wrongly shaped
torques raise ValueError.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pinocchio as pin

from .contacts import ContactReading
from .disturbances import Drag, Hose, Payload, Push
from .drake_friction import JointFriction, urdf_joint_friction
from .drake_hose import add_hose, hose_points_W, lay_out_hoses
from .drake_render import DrakeRenderer
from .drake_scene import DrakeContactOptions, build_drake_scene, drake_body_of, terrain_needs_hydroelastic
from .drake_state import DrakeStateMap
from .estimation import StateEstimator, StateNoise
from .factory import SimulatorUnavailableError
from .plant import FootContact, combined_cop_W
from .plant_checks import SimulationDiverged, check_attachments, check_rates, checked_reset_state, sum_foot_contacts
from .terrain import Terrain


QUATERNION_NORM_TOLERANCE = 1e-9  # |norm - 1| of a free body's quaternion beyond which a step rescales it


class DrakePlant:
    """Drake simulation of a robot (see the module docstring). Arguments as `Plant`'s, and:

    contact: `DrakeContactOptions` (point spheres with SAP by default; hydroelastic boxes as an option).
    visual_meshes: add the URDF's visuals, the terrain's, the feet's, payloads' and hoses' and a VTK renderer (video).
    joint_friction: apply the URDF's joint dry friction (``<dynamics friction>``, MuJoCo's frictionloss) as
    `locoqp.simulation.drake_friction` models it; False: none (Drake's own behaviour, for ablations).
    merge_welds: each URDF fixed joint's child link lumped into its parent (`drake_welds`: the same rigid bodies,
    Talos' standing step 0.86x the time); False: a Drake weld per fixed joint (for A/B).
    simulator_steps: step through Drake's `Simulator` (``AdvanceTo``, one per control period); False (default):
    the plant's discrete update run directly (``ExecuteForcedEvents`` on the plant's context, which in sampled
    mode runs the same unrestricted update as the Simulator's periodic event: the same state and contact
    results to the bit, without the Simulator's event scheduling), the time then set to k dt_sim.
    """

    def __init__(self, robot, terrain: Terrain | None = None, dt_sim: float = 0.001, control_dt: float | None = None,
                 noise: StateNoise | None = None, payloads=(), disturbances=(), contact: DrakeContactOptions | None = None,
                 visual_meshes: bool = False, hoses=(), joint_friction: bool = True, merge_welds: bool = True,
                 simulator_steps: bool = False):
        from pydrake.systems.analysis import Simulator

        self.control_dt, self.n_substeps = check_rates(dt_sim, control_dt, 0.001, " (a discrete plant at 1 kHz or finer)")
        self.robot = robot
        self.terrain = terrain or Terrain.flat()
        self.dt_sim = float(dt_sim)
        self.payloads, self.hoses = check_attachments(robot, payloads, hoses)
        self.contact_options = (contact or DrakeContactOptions()).for_weight(
            self._weight_N(), sum(len(f.contact_points_F) for f in robot.feet.values()))
        if hoses and self.contact_options.approximation == "tamsi":
            raise ValueError("a Hose needs SAP's ball constraint: DrakeContactOptions.approximation must not be 'tamsi'")
        builder, plant, sg, inst, feet, terrain_ids = build_drake_scene(
            robot, self.terrain, self.contact_options, dt_sim, self.payloads, with_visuals=visual_meshes,
            merge_welds=merge_welds)
        self._hoses = [add_hose(plant, robot, inst, k, h, visual_meshes) for k, h in enumerate(self.hoses)]
        plant.Finalize()
        self._filter_robot_collisions(plant, sg, [inst] + [hz.instance for hz in self._hoses])
        self._with_visuals = visual_meshes
        self.diagram = builder.Build()
        self.plant, self.scene_graph, self.instance = plant, sg, inst
        self._robot_instances = [inst]
        self.simulator = Simulator(self.diagram)  # (it initializes the state at reset; `step` steps the plant itself)
        self.simulator_steps = simulator_steps
        self._execute_step = plant.ExecuteForcedEvents
        self.context = self.simulator.get_mutable_context()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.map = DrakeStateMap(robot.model, plant, inst, robot.root_link)
        self._root_body = plant.GetBodyByName(robot.root_link, inst)
        # the first entries of the free bodies' quaternions (w, x, y, z) in Drake's q: the robot's, the hoses'
        self._quat_starts = [plant.get_body(b).floating_positions_start() for b in plant.GetFloatingBaseBodies()
                             if plant.get_body(b).has_quaternion_dofs()]
        self._nq_drake = plant.num_positions()
        self._geom_side = {g: k for k, side in enumerate(("left", "right")) for g in feet[side]}
        self._terrain_ids = set(terrain_ids)
        self.foot_geometry_ids = feet
        self.hydroelastic = self.contact_options.model == "hydroelastic" or terrain_needs_hydroelastic(self.terrain)
        self._u = np.zeros(plant.num_actuated_dofs())
        B = plant.MakeActuationMatrix()  # (nv_drake, nu): checks the actuators' order against the robot's
        for i, name in enumerate(robot.actuated_joint_names):
            if B[plant.GetJointByName(name, inst).velocity_start(), i] != 1.0:
                raise RuntimeError(f"actuator {i} of the Drake plant does not drive joint {name!r}")
        self._u_fixed = plant.get_actuation_input_port().FixValue(self.plant_context, self._u)
        self._force_port = plant.get_applied_spatial_force_input_port()
        self._contact_port = plant.get_contact_results_output_port()
        self._force_port.FixValue(self.plant_context, [])
        self._lo, self._hi = np.asarray(robot.torque_lower, float), np.asarray(robot.torque_upper, float)
        self.estimator = StateEstimator(robot.nq, robot.nv, noise)
        self._pushes, self._drags = [], []
        for d in disturbances:
            self.add_disturbance(d)
        self._last_tau = None
        self._tau_buf = np.zeros(robot.nu)  # the last step's torques (as given), reused
        self._q_buf, self._v_buf = np.zeros(robot.nq), np.zeros(robot.nv)  # the true state of the last step, reused
        self._meas_cache = self._truth_cache = self._feet_cache = None
        self._n_steps = 0
        self.timer = time.perf_counter  # the clock of last_sim_step_s (the scenario loop sets its own)
        self.last_sim_step_s = 0.0  # time Drake's own steps of the last `step` took, by `timer` (s)
        self._com_W = np.zeros(3)  # live_com_W: updated at the end of every step
        self._reading = ContactReading()  # foot_contacts' buffer
        # the contact points per foot that _read_point_contacts sums (the rest of fn_points_N stays 0)
        self._n_points_buf = max(len(f.contact_points_F) for f in robot.feet.values())
        self._flat_ground = not self.terrain.pieces  # the feet touch only the ground half-space (see _read_point_contacts)
        # the feet's geometries as the ints `contacts` names them (GeometryId.get_value()), as MuJoCo's geom ids
        self.foot_geom_ids = {s: np.array(sorted(int(g.get_value()) for g in ids)) for s, ids in feet.items()}
        self._side_of_id = {int(g.get_value()): k for g, k in self._geom_side.items()}
        # geometry value -> (side, contact point index): the spheres are registered in the config's point order
        # (drake_scene.foot_geometries); a hydroelastic foot box has no point (index -1)
        self._point_of_id = {int(g.get_value()): (k, i if self.contact_options.model == "point" else -1)
                             for k, side in enumerate(("left", "right")) for i, g in enumerate(feet[side])}
        self.joint_friction = None
        self.reset()
        friction = urdf_joint_friction(robot.urdf_xml) if joint_friction and robot.mjcf_path is None else {}
        if friction:  # v_s from the mass matrix at the reset pose (see drake_friction)
            self.joint_friction = JointFriction(plant, inst, friction, self.dt_sim, self.plant_context)

    @staticmethod
    def _filter_robot_collisions(plant, sg, instances):
        """No collision among the robot's (and the hoses') geometries: they touch the terrain only."""
        from pydrake.geometry import CollisionFilterDeclaration, GeometrySet

        ids = [g for inst in instances for b in plant.GetBodyIndices(inst)
               for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
        sg.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids)))

    # ------------------------------------------------------------------ properties
    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.context.get_time())

    @property
    def total_mass_kg(self) -> float:
        """Mass of the simulated robot including payloads, kg (not the hoses)."""
        return float(self.plant.CalcTotalMass(self.plant_context, [self.instance]))

    @property
    def hose_mass_kg(self) -> float:
        return float(sum(self.plant.CalcTotalMass(self.plant_context, [hz.instance]) for hz in self._hoses))

    def add_disturbance(self, d) -> None:
        """Add a `Push` or `Drag` (payloads and hoses are given at construction: they change the model)."""
        if isinstance(d, Push):
            body, R, p = drake_body_of(self.plant, self.robot, self.instance, d.body)
            self._pushes.append((d, body.index(), R @ np.asarray(d.point_m, dtype=float) + p, np.asarray(d.force_N, float)))
        elif isinstance(d, Drag):
            bodies = {drake_body_of(self.plant, self.robot, self.instance, b)[0].index() for b in d.bodies}
            self._drags.append((d, sorted(bodies)))
        elif isinstance(d, Payload):
            raise ValueError("a Payload changes the model: pass it as DrakePlant(..., payloads=[...])")
        elif isinstance(d, Hose):
            raise ValueError("a Hose changes the model: pass it as DrakePlant(..., hoses=[...])")
        else:
            raise ValueError(f"expected a Push or Drag, got {d!r}")

    # ------------------------------------------------------------------ state
    def reset(self, q: np.ndarray | None = None, v: np.ndarray | None = None, height_offset_m: float = 0.0,
              preload: bool = False) -> None:
        """Set the state (Pinocchio conventions; default the robot's nominal pose at rest), time 0.

        preload: a robot at rest with feet on (or up to 5 mm above) the ground and no height offset is
        lowered to the static penetration of the point contacts, dz = -(m g / (n k) + gap), n the foot
        spheres within 5 mm of the ground, k their stiffness (exact for a level stance on flat ground).
        Nothing is changed with hydroelastic contact (its model, or a height field), a moving robot or no
        ground within 5 mm."""
        q, v = checked_reset_state(self.robot, q, v, height_offset_m)
        if preload and height_offset_m == 0.0 and not np.any(v) and not self.hydroelastic:
            q[2] += self._static_penetration_m(q)
        self.context.SetTime(0.0)
        plant, pc = self.plant, self.plant_context
        qd = plant.GetPositions(pc)
        vd = np.zeros(plant.num_velocities())
        plant.SetPositions(pc, self.map.q_pin_to_drake(q, qd))
        plant.SetVelocities(pc, self.map.v_pin_to_drake(q, v, vd))
        if self._hoses:
            lay_out_hoses(self)
        self._n_steps = 0
        self._meas_cache = self._truth_cache = self._feet_cache = None
        self._last_tau = None
        self._u[:] = 0.0
        self._u_fixed.GetMutableData().get_mutable_value().SetFromVector(self._u)
        self._force_port.FixValue(pc, [])
        self._forces_applied = False
        if self.joint_friction is not None:
            self.joint_friction.clear(pc)
        self._sample_contacts_at_rest()

    def _sample_contacts_at_rest(self) -> None:
        """Fill Drake's sampled contact results for the state just set (they start empty): one discrete step
        with zero torques, then the state and time put back. The contact forces read before the first
        `step` are then those of the reset state under zero torques, as MuJoCo's reset reports them."""
        plant, pc = self.plant, self.plant_context
        x0 = plant.GetPositionsAndVelocities(pc).copy()
        self.simulator.Initialize()
        self.simulator.AdvanceTo(self.dt_sim)
        plant.SetPositionsAndVelocities(pc, x0)
        self.context.SetTime(0.0)
        self.simulator.Initialize()

    def _static_penetration_m(self, q, gap_max_m: float = 0.005) -> float:
        pts = self.robot.contact_points_world(q)
        gaps = [float(p[2] - self.terrain.height(p[0], p[1])) for side in pts.values() for p in side]
        n = sum(1 for g in gaps if g <= gap_max_m)
        if n == 0 or min(gaps) < -1e-9:
            return 0.0
        return -(self._weight_N() / (n * self.contact_options.point_stiffness_N_per_m) + min(gaps))

    def _weight_N(self) -> float:
        """The weight the feet carry standing: the robot's and its payloads' (not the hoses'), N."""
        return (float(pin.computeTotalMass(self.robot.model)) + sum(p.mass_kg for p in self.payloads)) * 9.81

    def true_state(self):
        """(q, v): the simulator's exact state in Pinocchio's conventions (converted once per step)."""
        if self._truth_cache is None or self._truth_cache[0] != self._n_steps:
            x = self.plant.GetPositionsAndVelocities(self.plant_context)
            self._truth_cache = (self._n_steps, *self.map.x_drake_to_pin(x))
        return self._truth_cache[1].copy(), self._truth_cache[2].copy()

    def state(self):
        """(q, v) as the controller sees it: ground truth, or with the configured noise (drawn once per step)."""
        if self.estimator.ground_truth:
            return self.true_state()
        key = self._n_steps
        if self._meas_cache is None or self._meas_cache[0] != key:
            self._meas_cache = (key, self.estimator.measure(*self.true_state()))
        q, v = self._meas_cache[1]
        return q.copy(), v.copy()

    # ------------------------------------------------------------------ stepping
    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques tau (nu,) N m (robot.actuated_joint_names order) for control_dt."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.robot.nu,):
            raise ValueError(f"step: tau must have shape ({self.robot.nu},) (actuated joints), got {tau.shape}")
        if not math.isfinite(tau.sum()) and not np.all(np.isfinite(tau)):  # (a finite sum: all finite)
            bad = [self.robot.actuated_joint_names[i] for i in np.flatnonzero(~np.isfinite(tau))]
            raise ValueError(f"step: non-finite torque for {bad}")
        np.copyto(self._tau_buf, tau)
        self._last_tau = self._tau_buf
        np.minimum(np.maximum(tau, self._lo, out=self._u), self._hi, out=self._u)  # np.clip, without its overhead
        self._u_fixed.GetMutableData().get_mutable_value().SetFromVector(self._u)
        n0 = self._n_steps * self.n_substeps
        t0 = self.timer()
        try:
            if self.simulator_steps:
                if self._pushes or self._drags or self.joint_friction is not None:
                    for i in range(self.n_substeps):
                        if self._pushes or self._drags:
                            self._apply_disturbances()
                        if self.joint_friction is not None:
                            self.joint_friction.apply(self.plant_context)
                        self.simulator.AdvanceTo((n0 + i + 1) * self.dt_sim)
                else:
                    self.simulator.AdvanceTo((n0 + self.n_substeps) * self.dt_sim)
            else:  # the plant's own discrete step (its forced unrestricted update), then the time set as AdvanceTo sets it
                pc, root, execute = self.plant_context, self.context, self._execute_step
                for i in range(self.n_substeps):
                    if self._pushes or self._drags:
                        self._apply_disturbances()
                    if self.joint_friction is not None:
                        self.joint_friction.apply(pc)
                    execute(pc, False)
                    root.SetTime((n0 + i + 1) * self.dt_sim)
        except RuntimeError as e:  # SAP's (or TAMSI's) failure to solve the step's contact problem
            first = str(e).strip().split(". ")[0].splitlines()[0].rstrip(".") if str(e).strip() else type(e).__name__
            raise SimulationDiverged(f"Drake's step failed at t = {self.time:.4f} s: {first}") from None
        self.last_sim_step_s = self.timer() - t0
        self._n_steps += 1
        self._feet_cache = None
        x = self.plant.GetPositionsAndVelocities(self.plant_context)
        if not math.isfinite(x.sum()):
            raise SimulationDiverged(f"simulation diverged at t = {self.time:.4f} s (non-finite state)")
        self._normalize_quaternions(x)
        self._truth_cache = (self._n_steps, *self.map.x_drake_to_pin(x, self._q_buf, self._v_buf))
        self._com_W[:] = self.plant.CalcCenterOfMassPositionInWorld(self.plant_context, self._robot_instances)

    def _normalize_quaternions(self, x: np.ndarray) -> None:
        """Rescale the free bodies' quaternions in ``x`` (Drake's [q, v], this step's) and in the context to unit
        norm, as MuJoCo's step does. Drake's discrete update q+ = q + dt N(q) v+ is a first-order step on
        the unit sphere: each step adds about (dt |w| / 2)^2 to the norm squared, and Drake does not rescale
        (an Atlas 4-step walk ends at norm 1 + 1e-4, a fall reaches 1 + 2e-3, beyond the controller's 1e-3).
        Rescaled once the norm is off by more than QUATERNION_NORM_TOLERANCE (a walk's slow turns: one
        `SetPositions` in many steps)."""
        changed = False
        for i in self._quat_starts:
            n = math.sqrt(float(x[i] ** 2 + x[i + 1] ** 2 + x[i + 2] ** 2 + x[i + 3] ** 2))
            if abs(n - 1.0) > QUATERNION_NORM_TOLERANCE:
                x[i : i + 4] /= n
                changed = True
        if changed:
            self.plant.SetPositions(self.plant_context, x[: self._nq_drake])

    @property
    def last_saturated(self) -> np.ndarray:
        """(nu,) bool: the actuators whose torque of the last `step` was beyond the limits (and saturated)."""
        tau = self._last_tau
        if tau is None:
            return np.zeros(self.robot.nu, dtype=bool)
        return (tau < self._lo) | (tau > self._hi)

    def _apply_disturbances(self):
        from pydrake.multibody.math import SpatialForce
        from pydrake.multibody.plant import ExternallyAppliedSpatialForce

        plant, pc, t = self.plant, self.plant_context, self.time
        forces = []

        def force(body_index, p_BoBq_B, f_W):
            F = ExternallyAppliedSpatialForce()
            F.body_index = body_index
            F.p_BoBq_B = p_BoBq_B
            F.F_Bq_W = SpatialForce(np.zeros(3), f_W)
            forces.append(F)

        for push, bi, p_B, f_W in self._pushes:
            if push.active(t):
                force(bi, p_B, f_W)
        for drag, bodies in self._drags:
            for bi in bodies:
                body = plant.get_body(bi)
                p_BoBcm_B = body.CalcCenterOfMassInBodyFrame(pc)
                if body.EvalPoseInWorld(pc).multiply(p_BoBcm_B)[2] < drag.below_height_m:
                    v_W = body.CalcCenterOfMassTranslationalVelocityInWorld(pc)
                    force(bi, p_BoBcm_B, -drag.damping_Ns_per_m * v_W)
        if forces or self._forces_applied:  # a new value only when there is or was a force
            self._force_port.FixValue(pc, forces)
            self._forces_applied = bool(forces)

    # ------------------------------------------------------------------ measurements
    def com_W(self) -> np.ndarray:
        """Centre of mass of the simulated robot (with payloads, without hoses) in the world frame, m."""
        return np.array(self.plant.CalcCenterOfMassPositionInWorld(self.plant_context, [self.instance]))

    def _contact_results(self):
        return self._contact_port.Eval(self.plant_context)

    def contacts(self):
        """List of (geometry_robot, geometry_other, pos_W, force_on_robot_W, normal_W) for every contact of a
        robot geometry with the terrain (the normal points from the terrain into the robot), the geometries as
        ints (``GeometryId.get_value()``, the ids of ``foot_geom_ids``). Point contacts at their contact point;
        hydroelastic ones at their centre of pressure."""
        res = self._contact_results()
        out = []
        for i in range(res.num_point_pair_contacts()):
            info = res.point_pair_contact_info(i)
            pp = info.point_pair()
            a_robot, b_robot = pp.id_A in self._geom_side, pp.id_B in self._geom_side
            if a_robot == b_robot:
                continue
            f_B = np.array(info.contact_force())
            n_BA = np.array(pp.nhat_BA_W)
            a, b = int(pp.id_A.get_value()), int(pp.id_B.get_value())
            if a_robot:
                out.append((a, b, np.array(info.contact_point()), -f_B, n_BA))
            else:
                out.append((b, a, np.array(info.contact_point()), f_B, -n_BA))
        for i in range(res.num_hydroelastic_contacts()):
            info = res.hydroelastic_contact_info(i)
            s = info.contact_surface()
            m_robot, n_robot = s.id_M() in self._geom_side, s.id_N() in self._geom_side
            if m_robot == n_robot:
                continue
            F = info.F_Ac_W()  # on body A (geometry M's body), at the surface's centroid C
            f, tau_C = np.array(F.translational()), np.array(F.rotational())
            n = np.array(s.face_normal(0)) if s.num_faces() else np.array([0.0, 0.0, 1.0])  # out of N, into M
            sign = 1.0 if m_robot else -1.0
            f, tau_C, n_robot_W = sign * f, sign * tau_C, (n if m_robot else -n)
            c = np.array(s.centroid())
            fn = float(f @ n_robot_W)
            cop = c + np.cross(n_robot_W, tau_C) / fn if fn > 1e-9 else c
            g_robot, g_other = (s.id_M(), s.id_N()) if m_robot else (s.id_N(), s.id_M())
            out.append((int(g_robot.get_value()), int(g_other.get_value()), cop, f, n_robot_W))
        return out

    def foot_contacts(self) -> dict:
        """{"left": FootContact, "right": FootContact} from Drake's contact results of the last step (n_contacts:
        point pairs or hydroelastic surfaces), as `read_contacts`; computed once per step."""
        if self._feet_cache is None:
            r = self.read_contacts(self._reading)
            self._feet_cache = {
                s: FootContact(r.f_W_feet[k].copy(), float(r.fn_feet_N[k]),
                               None if np.isnan(r.p_W_cop_feet[k, 0]) else r.p_W_cop_feet[k].copy(), int(r.n_contacts[k]))
                for k, s in enumerate(("left", "right"))}
        return self._feet_cache

    def live_com_W(self) -> np.ndarray:
        """The robot's centre of mass in W (m), an array updated in place at the end of every `step` (as
        `Plant.live_com_W`)."""
        return self._com_W

    def read_contacts(self, out: ContactReading | None = None) -> ContactReading:
        """The robot's contacts of the last step as a `ContactReading` (the scenario loop's per-tick query, as
        `Plant.read_contacts`): per foot the net force, the normal force sum(f . n), the centre of pressure
        sum((f . n) p) / sum(f . n) and the number of contacts; per contact point (sphere) of a foot its normal
        force (``fn_points_N``, what `BalanceController` and the rough-ground walk see of a rolling foot, as in
        MuJoCo; 0 for the hydroelastic foot boxes, which have no points).

        With point contacts `_read_point_contacts` (one pass over Drake's point pairs); with hydroelastic contact
        through `contacts`. A pair (A, B) with the foot geometry A: the force on the robot is -f (Drake's
        ``contact_force`` acts on B), the normal into the robot nhat_BA, so f_n = -f . nhat_BA; with the
        foot geometry B: +f and -nhat_BA, the same f_n."""
        out = ContactReading() if out is None else out
        if self.hydroelastic:
            out.clear()
            contacts = self.contacts()
            self._fill_reading(out, sum_foot_contacts(contacts, lambda g: self._side_of_id.get(g, -1)))
            for g, _, _, f_W, n_W in contacts:
                k, j = self._point_of_id.get(g, (-1, -1))
                if j >= 0:
                    out.fn_points_N[k, j] += float(f_W @ n_W)
            return out
        return self._read_point_contacts(out)

    def _read_point_contacts(self, out: ContactReading) -> ContactReading:
        """`read_contacts` for point contact: one pass over Drake's point pairs (six binding calls each, the
        geometries looked up by their int value), every sum in plain Python floats and lists, and the
        `ContactReading` written by one whole-array assignment per field (no ``clear``, no numpy element
        access per contact). Per pair: fn = -f . nhat_BA (the same for either order, see `read_contacts`); on
        flat ground (a foot's only possible partner the half-space z <= 0, whose normal in W is exactly +z) the
        normal is not read: fn = -f_z (the foot A) or +f_z (the foot B), what the dot product gives to the bit
        (``_flat_ground = False``: always read)."""
        res = self._contact_results()
        point_of = self._point_of_id
        n_pts = self._n_points_buf
        flat = self._flat_ground
        acc = ([0.0] * 7, [0.0] * 7)  # per foot: f_W (3), f_n, sum f_n p (3)
        fn_points = [[0.0] * n_pts, [0.0] * n_pts]
        count = [0, 0]
        for i in range(res.num_point_pair_contacts()):
            info = res.point_pair_contact_info(i)
            pp = info.point_pair()
            kp = point_of.get(pp.id_A.get_value())
            sign = -1.0
            if kp is None:
                kp = point_of.get(pp.id_B.get_value())
                if kp is None:
                    continue  # a hose on the terrain
                sign = 1.0
            k, j = kp
            fx, fy, fz = info.contact_force().tolist()
            px, py, pz = info.contact_point().tolist()
            if flat:  # nhat_BA = +z (the foot A) or -z (the foot B): -f . nhat_BA = sign fz, the same bits
                fn = sign * fz
            else:
                nx, ny, nz = pp.nhat_BA_W.tolist()
                fn = -(fx * nx + fy * ny + fz * nz)
            a = acc[k]
            a[0] += sign * fx
            a[1] += sign * fy
            a[2] += sign * fz
            a[3] += fn
            a[4] += fn * px
            a[5] += fn * py
            a[6] += fn * pz
            count[k] += 1
            fn_points[k][j] += fn
        (l, r), nan = acc, math.nan
        out.f_W_feet[:] = (l[0:3], r[0:3])
        out.fn_feet_N[:] = (l[3], r[3])
        out.p_W_cop_feet[:] = [(a[4] / a[3], a[5] / a[3], a[6] / a[3]) if a[3] > 1e-9 else (nan, nan, nan) for a in acc]
        total = l[3] + r[3]
        out.p_W_cop[:] = (((l[4] + r[4]) / total, (l[5] + r[5]) / total, (l[6] + r[6]) / total) if total > 1e-9
                          else (nan, nan, nan))
        out.n_contacts[:] = count
        out.fn_points_N[:, :n_pts] = fn_points
        if n_pts < out.fn_points_N.shape[1]:
            out.fn_points_N[:, n_pts:] = 0.0
        out.non_foot_force_N = 0.0
        return out

    @staticmethod
    def _fill_reading(out: ContactReading, fc: dict) -> None:
        for k, side in enumerate(("left", "right")):
            c = fc[side]
            out.f_W_feet[k] = c.force_W
            out.fn_feet_N[k] = c.normal_force_N
            out.n_contacts[k] = c.n_contacts
            if c.cop_W is not None:
                out.p_W_cop_feet[k] = c.cop_W
        cop = combined_cop_W(fc)
        if cop is not None:
            out.p_W_cop[:] = cop

    def foot_normal_forces_N(self) -> list:
        """[left, right] net normal force on each foot (N), as `foot_contacts`."""
        fc = self.foot_contacts()
        return [fc["left"].normal_force_N, fc["right"].normal_force_N]

    def non_foot_contact_force_N(self) -> float:
        """Contact force on robot geometries other than the feet, N: always 0 here, since the Drake scene gives
        the robot no collision geometry besides its feet (a fall is seen from the base height)."""
        return 0.0

    def cop_W(self) -> np.ndarray | None:
        """Centre of pressure of all foot normal forces, world frame, m; None if airborne."""
        return combined_cop_W(self.foot_contacts())

    def mass_matrix(self) -> np.ndarray:
        """Drake's joint-space mass matrix of the robot at the current state, in Pinocchio's coordinates (nv, nv)."""
        M = self.plant.CalcMassMatrix(self.plant_context)
        q, _ = self.true_state()
        T = self.map.velocity_map(q)
        return T.T @ M @ T

    def hose_points_W(self, k: int = 0) -> np.ndarray:
        """Hose k's link end points (n_links + 1, 3) in the world frame, m (row 0 the pinned end)."""
        if not 0 <= k < len(self._hoses):
            raise ValueError(f"hose_points_W: k must be in [0, {len(self._hoses)}), got {k}")
        return hose_points_W(self, self._hoses[k])

    # ------------------------------------------------------------------ viewing
    def renderer(self, width: int = 640, height: int = 480, **camera):
        """A `drake_render.DrakeRenderer` (Drake's VTK engine, headless; needs visual_meshes=True)."""
        return DrakeRenderer(self, width, height, **camera)

    def launch_viewer(self):
        raise SimulatorUnavailableError("--viewer is MuJoCo's live viewer: with --sim drake use --video (Drake's VTK renderer)")
