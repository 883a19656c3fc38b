"""Build the Drake scene of a `Robot` in a terrain: a discrete `MultibodyPlant` + `SceneGraph` from the robot's URDF.

What the scene contains (the Drake counterpart of `locoqp.simulation.scene`):
- the URDF, parsed by Drake, with its <visual>, <collision>, <transmission> and <mimic> elements removed
  (Drake rejects <mimic> on 0-DOF joints, e.g. Talos' grippers; transmissions would add actuators of
  their own). The root link becomes a free body (Drake's quaternion floating joint);
- the URDF's fixed joints merged away (`drake_welds`: each child link lumped into its parent, the same rigid
  bodies; Drake's tree otherwise keeps a weld and a body per fixed joint, which every step visits);
- a `JointActuator` per actuated joint, added in ``robot.actuated_joint_names`` order, so the actuation
  input vector u is tau in the robot's order; effort limit max(|lower|, |upper|) (the plant clamps to the
  possibly asymmetric [lower, upper] itself before applying u);
- foot contacts (`DrakeContactOptions.model`):
  - "point": per config contact point p_F a sphere of radius r centred at p_F + r z_F (its lowest point is
    p_F when the sole is flat), point contact with stiffness k and dissipation (SAP: relaxation time tau_d;
    TAMSI: Hunt-Crossley d);
  - "hydroelastic": one compliant hydroelastic box per foot spanning the contact points' rectangle
    (thickness `hydro_box_thickness_m`, top at the sole plane + thickness), against rigid terrain;
- friction: Coulomb mu_s = mu_d = robot.mu on the feet and the terrain (Drake combines two geometries'
  frictions as 2 mu1 mu2 / (mu1 + mu2), so equal values give robot.mu, as MuJoCo's foot priority does);
- the robot's geometries never collide with each other (one collision filter over all of them);
- terrain: a half space z <= 0, `Box` pieces as boxes, a `HeightField` as a triangle mesh of the same
  surface as MuJoCo's (`drake_meshes.height_field_obj`). Drake's point contact would see only a mesh's
  convex hull, so with a height field the contact model is hydroelastic: the terrain is rigid
  hydroelastic and the foot spheres are compliant hydroelastic spheres (modulus
  `sphere_hydroelastic_modulus_Pa`, from the robot's weight as the point stiffness is), each giving a small
  pressure patch instead of a point;
- payloads (`Payload`) as rigid bodies welded to links; hoses (`Hose`): see `drake_hose`;
- with visuals (for video): the URDF's visuals, the ground, terrain, feet, payloads, and a VTK renderer.

The URDF's own collision shapes are not used (Talos' are meshes): a fall is detected from the base
height alone in Drake (MuJoCo adds body-ground contacts; see `DrakePlant.non_foot_contact_force_N`).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, replace

import numpy as np

from .drake_meshes import height_field_obj, stl_uris_as_obj
from .drake_render import add_renderer
from .drake_welds import merge_fixed_joints
from .scene import locate_frame
from .terrain import Box, HeightField, Terrain


@dataclass(frozen=True)
class DrakeContactOptions:
    """Contact model of the feet in Drake.

    model: "point" (spheres at the contact points) or "hydroelastic" (a compliant box per foot).
    approximation: the discrete solver, "sap" (default) or "tamsi" (also "lagged", "similar": SAP variants).
    sphere_radius_m: radius of the foot spheres (point model).
    point_stiffness_N_per_m: stiffness k of each foot sphere's contact with the terrain (Drake combines two
    geometries' stiffnesses in series, k1 k2 / (k1 + k2), so the sphere and the terrain each get 2k). None
    (the default): derived from the robot's weight by `for_weight`, k = W / (n delta) with W = m g the weight
    (robot and payloads), n the foot spheres and delta = ``static_penetration_m``: the robot standing on all
    n spheres sinks delta. Why (measured, README): in the 10 kg payload walk Atlas' stance foot carries its
    1550 N on the sole's outer edge, 2 of its 4 spheres; with a fixed k = 1e6 N/m each sinks about 1 mm
    there, the foot rolls about that edge and Atlas falls at 3.5 s (k = 2e6 too); with k >= 3e6 N/m it
    walks the 10 steps, as in MuJoCo. delta = 0.03 mm lies in MuJoCo's own static penetrations here (0.014
    mm Talos, 0.044 mm Atlas: solref 4 ms), and gives Atlas (148 kg) 6.0e6 N/m, Talos (90 kg) 3.7e6 N/m.
    static_penetration_m: delta of the derived stiffness.
    sap_near_rigid_threshold: SAP's beta (Castro, Permenter, Han, "An unconstrained convex formulation of
    compliant contact", T-RO 2022, sec. V.B): a contact whose regularization 1 / (dt (dt + tau_d) k) is below
    beta^2 w / (4 pi^2) (w its Delassus diagonal, 1/kg) is near-rigid and gets that regularization instead:
    its stiffness saturates. 0.5 here: with Drake's default 1.0 Atlas' toe spheres standing get 0.67 k (their
    force over k times their depth, measured), with 0.5 all spheres get k.
    relaxation_time_s: SAP's dissipation time scale tau_d (normal force k (phi - tau_d phidot) with phi the
    penetration); hunt_crossley_dissipation_s_per_m: TAMSI's.
    hydroelastic_modulus_Pa, hydro_box_thickness_m, hydro_resolution_m: the compliant foot boxes.
    sphere_hydroelastic_modulus_Pa: the foot spheres' modulus E on a height field. None (the default): derived
    from the robot's weight by `for_weight`, as the point stiffness is, E = pi W / (n delta^2) (Atlas 6.3e11 Pa,
    Talos 3.8e11 Pa). An exact sphere of modulus E pressed d into a rigid plane carries F = pi E d^2 (d << r: the
    pressure E (depth into the sphere) / r over the cut disk of radius sqrt(2 r d)), so W / (n pi delta^2)
    would sink it delta; Drake's tessellated sphere (resolution hint r / 2) carries less near its tip: standing
    on the plane, both robots sank 0.094 mm (3.1 delta) at that modulus, and sink 0.044 mm at pi^2 times it
    (1.5 delta; MuJoCo's own static penetrations are 0.014-0.044 mm), against 0.58 / 0.48 mm (Atlas / Talos)
    with the fixed 3e8 Pa used before. Why (measured, README): at 3e8 Pa the stance foot in single support
    rocked from its inner to its outer corners and back every 1 ms tick (the ankle roll torque flipping by
    about 150 N m), and Atlas fell on rough seed 1 where MuJoCo walks; from 1e9 Pa up the rocking is gone.
    """

    model: str = "point"
    approximation: str = "sap"
    sphere_radius_m: float = 0.005
    point_stiffness_N_per_m: float | None = None
    static_penetration_m: float = 3.0e-5
    relaxation_time_s: float = 0.005
    sap_near_rigid_threshold: float = 0.5
    hunt_crossley_dissipation_s_per_m: float = 20.0
    hydroelastic_modulus_Pa: float = 5.0e6
    hydro_box_thickness_m: float = 0.02
    hydro_resolution_m: float = 0.02
    sphere_hydroelastic_modulus_Pa: float | None = None

    def __post_init__(self):
        if self.model not in ("point", "hydroelastic"):
            raise ValueError(f"DrakeContactOptions.model must be 'point' or 'hydroelastic', got {self.model!r}")
        if self.approximation not in ("sap", "tamsi", "lagged", "similar"):
            raise ValueError("DrakeContactOptions.approximation must be one of sap, tamsi, lagged, similar, "
                             f"got {self.approximation!r}")
        if not (np.isfinite(self.sap_near_rigid_threshold) and self.sap_near_rigid_threshold >= 0):
            raise ValueError("DrakeContactOptions.sap_near_rigid_threshold must be >= 0 and finite, got "
                             f"{self.sap_near_rigid_threshold!r}")
        for k in ("sphere_radius_m", "point_stiffness_N_per_m", "static_penetration_m", "relaxation_time_s",
                  "hydroelastic_modulus_Pa", "hydro_box_thickness_m", "hydro_resolution_m",
                  "sphere_hydroelastic_modulus_Pa"):
            x = getattr(self, k)
            if x is None and k in ("point_stiffness_N_per_m", "sphere_hydroelastic_modulus_Pa"):
                continue
            if not (np.isfinite(x) and x > 0):
                raise ValueError(f"DrakeContactOptions.{k} must be positive and finite, got {x!r}")


    def for_weight(self, weight_N: float, n_spheres: int) -> "DrakeContactOptions":
        """These options with the point stiffness and the spheres' hydroelastic modulus resolved: as given, or
        k = weight_N / (n_spheres delta) and E = pi weight_N / (n_spheres delta^2)."""
        if self.point_stiffness_N_per_m is not None and self.sphere_hydroelastic_modulus_Pa is not None:
            return self
        if not (weight_N > 0 and n_spheres > 0):
            raise ValueError(f"DrakeContactOptions.for_weight: weight_N and n_spheres must be positive, got "
                             f"{weight_N!r}, {n_spheres!r}")
        per_sphere_N, delta = float(weight_N) / n_spheres, self.static_penetration_m
        k = self.point_stiffness_N_per_m
        E = self.sphere_hydroelastic_modulus_Pa
        return replace(self, point_stiffness_N_per_m=per_sphere_N / delta if k is None else k,
                       sphere_hydroelastic_modulus_Pa=np.pi * per_sphere_N / delta ** 2 if E is None else E)


def urdf_for_drake(xml: str, visuals: bool = False) -> str:
    """The robot's URDF without collisions, transmissions and mimic tags, and without visuals unless ``visuals``
    (their absolute mesh paths as file:// URIs, which Drake wants when it parses a string; STL meshes as
    OBJ, which Drake's renderer draws)."""
    for tag in ("collision", "transmission") + (() if visuals else ("visual",)):
        xml = re.sub(rf"<{tag}\b.*?</{tag}>", "", xml, flags=re.S)
    if visuals:
        xml = stl_uris_as_obj(xml)
    xml = re.sub(r'filename="/', 'filename="file:///', xml)
    return re.sub(r"<mimic\b[^>]*/>", "", xml)


def drake_body_of(plant, robot, instance, link: str):
    """(Drake body, X_BF as (R, p)) for a link or frame of the robot: the child body of the frame's Pinocchio
    parent joint (the root link for the free flyer), and the frame's placement in it."""
    jname, R_JF, p_JF = locate_frame(robot, link)
    if jname in ("root_joint", "universe"):
        return plant.GetBodyByName(robot.root_link, instance), R_JF, p_JF
    return plant.GetJointByName(jname, instance).child_body(), R_JF, p_JF


def terrain_needs_hydroelastic(terrain: Terrain) -> bool:
    return any(isinstance(p, HeightField) for p in terrain.pieces)


def _contact_properties(opts: DrakeContactOptions, mu: float, *, stiffness_N_per_m: float | None = None,
                        hydro: str | None = None):
    from pydrake.geometry import AddCompliantHydroelasticProperties, AddContactMaterial, AddRigidHydroelasticProperties, ProximityProperties
    from pydrake.multibody.plant import CoulombFriction

    props = ProximityProperties()
    AddContactMaterial(dissipation=opts.hunt_crossley_dissipation_s_per_m,
                       point_stiffness=2.0 * opts.point_stiffness_N_per_m if stiffness_N_per_m is None else stiffness_N_per_m,
                       friction=CoulombFriction(mu, mu), properties=props)
    props.AddProperty("material", "relaxation_time", opts.relaxation_time_s)
    if hydro == "compliant":
        AddCompliantHydroelasticProperties(opts.hydro_resolution_m, opts.hydroelastic_modulus_Pa, props)
    elif hydro == "compliant_sphere":
        AddCompliantHydroelasticProperties(0.5 * opts.sphere_radius_m, opts.sphere_hydroelastic_modulus_Pa, props)
    elif hydro == "rigid":
        AddRigidHydroelasticProperties(props)
    return props


def _add_terrain(plant, terrain: Terrain, props, with_visuals: bool) -> list:
    """Ground, boxes and height-field columns on the world body; returns their geometry ids."""
    from pydrake.geometry import Box as DBox, HalfSpace
    from pydrake.math import RigidTransform, RotationMatrix

    world = plant.world_body()
    ids = [plant.RegisterCollisionGeometry(world, RigidTransform(), HalfSpace(), "ground", props)]
    if with_visuals:
        plant.RegisterVisualGeometry(world, RigidTransform([0.0, 0.0, -0.05]), DBox(400.0, 400.0, 0.1), "ground",
                                     np.array([0.55, 0.6, 0.65, 1.0]))
    shapes = []
    for i, p in enumerate(terrain.pieces):
        if isinstance(p, Box):
            X = RigidTransform(RotationMatrix.MakeZRotation(p.yaw), np.asarray(p.center, dtype=float))
            shapes.append((f"terrain_{i}", X, DBox(*map(float, p.size))))
        elif isinstance(p, HeightField):
            from pydrake.geometry import Mesh

            shapes.append((f"terrain_{i}", RigidTransform(), Mesh(height_field_obj(p))))
        else:
            raise ValueError(f"the Drake plant has no model of terrain piece {p!r}")
    for name, X, shape in shapes:
        ids.append(plant.RegisterCollisionGeometry(world, X, shape, name, props))
        if with_visuals:
            plant.RegisterVisualGeometry(world, X, shape, name, np.array([0.55, 0.5, 0.42, 1.0]))
    return ids


def foot_geometries(plant, robot, instance, opts: DrakeContactOptions, with_visuals: bool,
                    hydro_spheres: bool = False) -> dict:
    """Register the feet's contact geometries; {"left": [GeometryId], "right": [...]}."""
    from pydrake.geometry import Box as DBox, Sphere
    from pydrake.math import RigidTransform, RotationMatrix

    out = {}
    for side, foot in robot.feet.items():
        body, R_BF, p_BF = drake_body_of(plant, robot, instance, foot.frame)
        pts = np.asarray(foot.contact_points_F, dtype=float)
        ids = []
        if opts.model == "point":
            props = _contact_properties(opts, robot.mu, hydro="compliant_sphere" if hydro_spheres else None)
            r = opts.sphere_radius_m
            for i, p_F in enumerate(pts):
                X = RigidTransform(R_BF @ (p_F + np.array([0.0, 0.0, r])) + p_BF)
                ids.append(plant.RegisterCollisionGeometry(body, X, Sphere(r), f"{side}_foot_contact_{i}", props))
                if with_visuals:
                    plant.RegisterVisualGeometry(body, X, Sphere(r), f"{side}_foot_contact_{i}", np.array([0.9, 0.1, 0.1, 1.0]))
        else:
            props = _contact_properties(opts, robot.mu, hydro="compliant")
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            t = opts.hydro_box_thickness_m
            size = (float(hi[0] - lo[0]), float(hi[1] - lo[1]), t)
            c_F = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), float(lo[2]) + 0.5 * t])
            X = RigidTransform(RotationMatrix(R_BF), R_BF @ c_F + p_BF)
            ids.append(plant.RegisterCollisionGeometry(body, X, DBox(*size), f"{side}_foot_box", props))
            if with_visuals:
                plant.RegisterVisualGeometry(body, X, DBox(*size), f"{side}_foot_box", np.array([0.9, 0.1, 0.1, 1.0]))
        out[side] = ids
    return out


def add_payloads(plant, robot, instance, payloads, with_visuals: bool) -> None:
    """Each `Payload` a rigid box body welded to its link (in the robot's model instance: its mass is the robot's)."""
    from pydrake.geometry import Box as DBox
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.tree import RotationalInertia, SpatialInertia

    for k, pl in enumerate(payloads):
        parent, R_BF, p_BF = drake_body_of(plant, robot, instance, pl.body)
        I = RotationalInertia(*pl.inertia_diag())
        M = SpatialInertia.MakeFromCentralInertia(pl.mass_kg, np.zeros(3), I)
        body = plant.AddRigidBody(f"payload_{k}", instance, M)
        X = RigidTransform(RotationMatrix(R_BF), R_BF @ np.asarray(pl.offset_m, dtype=float) + p_BF)
        plant.WeldFrames(parent.body_frame(), body.body_frame(), X)
        if with_visuals:
            plant.RegisterVisualGeometry(body, RigidTransform(), DBox(*map(float, pl.size_m)), f"payload_{k}",
                                         np.array([0.2, 0.5, 0.9, 0.8]))


def build_drake_scene(robot, terrain: Terrain, opts: DrakeContactOptions, dt_sim: float, payloads=(),
                      with_visuals: bool = False, merge_welds: bool = True):
    """(builder, plant, scene_graph, robot instance, {side: [GeometryId]}, terrain geometry ids), plant not finalized.

    merge_welds: the URDF's fixed joints merged away (`drake_welds.merge_fixed_joints`: the same rigid bodies,
    fewer bodies in Drake's tree, a cheaper step); False: every URDF link a Drake body."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    rough = terrain_needs_hydroelastic(terrain)
    hydro = opts.model == "hydroelastic" or rough
    cfg = MultibodyPlantConfig(time_step=float(dt_sim), discrete_contact_approximation=opts.approximation,
                               contact_model="hydroelastic_with_fallback" if hydro else "point",
                               use_sampled_output_ports=True, sap_near_rigid_threshold=opts.sap_near_rigid_threshold)
    plant, scene_graph = AddMultibodyPlant(cfg, builder)
    if with_visuals:
        add_renderer(scene_graph)
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.ERROR)  # the URDF's joint friction is ignored by Drake: said in the README
    try:
        urdf = urdf_for_drake(robot.urdf_xml, with_visuals)
        (instance,) = Parser(plant).AddModelsFromString(merge_fixed_joints(urdf) if merge_welds else urdf, "urdf")
    finally:
        drake_log.setLevel(level)
    for name, lo, hi in zip(robot.actuated_joint_names, robot.torque_lower, robot.torque_upper):
        plant.AddJointActuator(f"{name}_motor", plant.GetJointByName(name, instance), float(max(abs(lo), abs(hi))))
    feet = foot_geometries(plant, robot, instance, opts, with_visuals, hydro_spheres=rough and opts.model == "point")
    add_payloads(plant, robot, instance, payloads, with_visuals)
    terrain_ids = _add_terrain(plant, terrain, _contact_properties(opts, robot.mu, hydro="rigid" if hydro else None),
                               with_visuals)
    return builder, plant, scene_graph, instance, feet, terrain_ids
