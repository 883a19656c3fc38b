"""`Plant`: a `Robot` simulated by MuJoCo, seen through Pinocchio's conventions.

    plant = Plant(Robot.load("atlas"), terrain=Terrain.flat(), dt_sim=0.001, control_dt=0.001)
    plant.reset()                      # nominal pose, feet on the ground
    q, v = plant.state()               # Pinocchio convention (see locoqp.simulation.state)
    plant.step(tau)                    # tau (nu,) N m in robot.actuated_joint_names order, held for control_dt
    plant.foot_contacts()["left"].normal_force_N, plant.cop_W(), plant.com_W()

A `Hose` (``Plant(..., hoses=[Hose(...)])``) is simulated but is not part of the robot: `state()`,
`mass_matrix()`, `com_W()`, `total_mass_kg` and the contact queries are the robot's alone (the hose's
ground contacts are not robot contacts); `hose_points_W()` gives its shape.

Torques beyond the robot's limits saturate at the actuators (as a real drive would);
`plant.last_saturated` tells which did. Non-finite or wrongly shaped torques raise ValueError.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from locoqp.vocabulary import FOOT_NAMES

from .disturbances import Drag, Hose, Payload, Push
from .estimation import StateEstimator, StateNoise
from .scene import FREE_JOINT, ContactOptions, build_spec, hose_names, locate_frame
from .rendering import PlantRenderer, launch_viewer
from .state import StateMap
from .terrain import Terrain


def full_mass_matrix(m, d) -> np.ndarray:
    """MuJoCo's dense mass matrix (nv, nv) in MuJoCo's coordinates (after mj_forward or mj_crb)."""
    M = np.zeros((m.nv, m.nv))
    if hasattr(d, "qM"):  # mujoco < 4
        mujoco.mj_fullM(m, M, d.qM)
    else:
        mujoco.mj_fullM(m, d, M)
    return M


@dataclass(frozen=True)
class FootContact:
    """Measured contact of one foot (world frame W).

    force_W (3,) N: total contact force on the foot; normal_force_N: its component along the contact normals
    (sum over contacts); cop_W (3,) m: centre of pressure of the normal forces (None when not in contact);
    n_contacts: number of active MuJoCo contacts.
    """

    force_W: np.ndarray
    normal_force_N: float
    cop_W: np.ndarray | None
    n_contacts: int

    @property
    def in_contact(self) -> bool:
        return self.n_contacts > 0 and self.normal_force_N > 0.0


def combined_cop_W(foot_contacts: dict) -> np.ndarray | None:
    """Centre of pressure (W, m) of the normal forces of both feet, from ``Plant.foot_contacts()``'s result;
    None when neither foot carries load."""
    fn = foot_contacts["left"].normal_force_N + foot_contacts["right"].normal_force_N
    if fn <= 1e-9:
        return None
    mom = sum(c.normal_force_N * c.cop_W for c in foot_contacts.values() if c.cop_W is not None)
    return mom / fn


class Plant:
    """MuJoCo simulation of a robot (see the module docstring).

    Args:
        robot: a `locoqp.robots.Robot`.
        terrain: a `Terrain` (default flat ground).
        dt_sim: simulation time step, s (<= 0.001 recommended).
        control_dt: period of `step` (torques held constant), s; a multiple of dt_sim (default dt_sim).
        integrator: "implicitfast" (default), "rk4", "euler" or "implicit".
        noise: `StateNoise` for `state()`; None = ground truth.
        payloads: `Payload`s welded to links (not in the robot's Pinocchio model).
        hoses: `Hose`s pinned to links and dragged on the ground (not in the robot's model; laid out at reset).
        disturbances: `Push` and `Drag` objects (more can be added with `add_disturbance`).
        contact: `ContactOptions` of the feet.
        collide_body_with_terrain: the URDF's collision geoms touch the terrain (never each other).
        visual_meshes: load the URDF's meshes (visuals only; False is faster to build).
    """

    def __init__(self, robot, terrain: Terrain | None = None, dt_sim: float = 0.001, control_dt: float | None = None,
                 integrator: str = "implicitfast", noise: StateNoise | None = None, payloads=(), disturbances=(),
                 contact: ContactOptions | None = None, collide_body_with_terrain: bool = True,
                 visual_meshes: bool = True, hoses=()):
        if not (np.isfinite(dt_sim) and 0 < dt_sim <= 0.01):
            raise ValueError(f"dt_sim must be in (0, 0.01] s, got {dt_sim}")
        control_dt = dt_sim if control_dt is None else control_dt
        n_sub = control_dt / dt_sim
        if not (np.isfinite(n_sub) and n_sub >= 1 - 1e-9 and abs(n_sub - round(n_sub)) < 1e-6):
            raise ValueError(f"control_dt ({control_dt} s) must be a positive multiple of dt_sim ({dt_sim} s)")
        self.robot = robot
        self.terrain = terrain or Terrain.flat()
        self.dt_sim = float(dt_sim)
        self.control_dt = float(control_dt)
        self.n_substeps = int(round(n_sub))
        for p in payloads:
            if not isinstance(p, Payload):
                raise ValueError(f"payloads: expected Payload objects, got {p!r}")
        self.payloads = tuple(payloads)
        for h in hoses:
            if not isinstance(h, Hose):
                raise ValueError(f"hoses: expected Hose objects, got {h!r}")
            locate_frame(robot, h.attach_link)  # ValueError naming the link if it is not the robot's
        self.hoses = tuple(hoses)
        self.spec, foot_geom_names = build_spec(robot, self.terrain, contact, self.payloads, dt_sim, integrator,
                                                collide_body_with_terrain, visual_meshes, hoses=self.hoses)
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self.map = StateMap(robot.model, self.model, FREE_JOINT)
        m = self.model
        root_jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, FREE_JOINT)
        self.root_body_id = int(m.jnt_bodyid[root_jid])
        self._root_qadr = int(m.jnt_qposadr[root_jid])
        self._root_dofadr = int(m.jnt_dofadr[root_jid])
        # actuators by name, robot order
        self.actuator_ids = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{n}_motor") for n in robot.actuated_joint_names]
        )
        if np.any(self.actuator_ids < 0):
            raise RuntimeError("actuator lookup failed")
        self._ctrl_lo = m.actuator_ctrlrange[self.actuator_ids, 0].copy()
        self._ctrl_hi = m.actuator_ctrlrange[self.actuator_ids, 1].copy()
        self.foot_geom_ids = {
            side: np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in names])
            for side, names in foot_geom_names.items()
        }
        self._geom_side = np.full(m.ngeom, -1, dtype=int)
        for k, side in enumerate(FOOT_NAMES):
            self._geom_side[self.foot_geom_ids[side]] = k
        self._robot_geom = np.zeros(m.ngeom, dtype=bool)
        root_id = self.root_body_id
        for g in range(m.ngeom):
            b = m.geom_bodyid[g]
            while b > 0 and b != root_id:
                b = m.body_parentid[b]
            self._robot_geom[g] = b == root_id
        self._hoses = [self._hose_ids(k, h) for k, h in enumerate(self.hoses)]
        self.hose_geom_ids = np.array([g for hz in self._hoses for g in hz["geoms"]], dtype=int)
        self.estimator = StateEstimator(robot.nq, robot.nv, noise)
        self._pushes, self._drags = [], []
        for d in disturbances:
            self.add_disturbance(d)
        self.time_offset = 0.0
        self._last_tau = None  # the last step's torque (last_saturated)
        self._zeros_nu = np.zeros(robot.nu)
        self._zeros_mjq, self._zeros_mjv = np.zeros(m.nq), np.zeros(m.nv)
        ids = self.actuator_ids
        self._ctrl_slice = (slice(int(ids[0]), int(ids[0]) + ids.size)
                            if ids.size and np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)) else None)
        self._meas_cache = None
        self._cf = np.zeros(6)
        self._fast_geom_tables = None  # (robot geom flags, foot side per geom) as lists, for foot_normal_forces_N
        self.reset()

    # ------------------------------------------------------------------ properties
    @property
    def time(self) -> float:
        """Simulation time, s."""
        return float(self.data.time)

    @property
    def total_mass_kg(self) -> float:
        """Mass of the simulated robot including payloads, kg (not the hoses: see hose_mass_kg)."""
        return float(self.model.body_subtreemass[self.root_body_id])

    @property
    def hose_mass_kg(self) -> float:
        """Total mass of the hoses in the MuJoCo model, kg."""
        return float(sum(self.model.body_subtreemass[hz["bodies"][0]] for hz in self._hoses))

    def _hose_ids(self, k: int, hose: Hose) -> dict:
        m = self.model
        names = hose_names(k, hose.n_links)

        def mid(obj, n):
            i = mujoco.mj_name2id(m, obj, n)
            if i < 0:
                raise RuntimeError(f"hose element {n!r} missing from the compiled model")
            return int(i)

        bodies = [mid(mujoco.mjtObj.mjOBJ_BODY, n) for n in names["links"]]
        free = mid(mujoco.mjtObj.mjOBJ_JOINT, names["free"])
        balls = [mid(mujoco.mjtObj.mjOBJ_JOINT, n) for n in names["balls"]]
        return {
            "hose": hose,
            "bodies": bodies,
            "geoms": [g for g in range(m.ngeom) if m.geom_bodyid[g] in bodies],
            "free_qadr": int(m.jnt_qposadr[free]), "free_dadr": int(m.jnt_dofadr[free]),
            "ball_qadr": [int(m.jnt_qposadr[j]) for j in balls],
            "ball_dadr": [int(m.jnt_dofadr[j]) for j in balls],
            "anchor": mid(mujoco.mjtObj.mjOBJ_SITE, names["anchor"]),
            "equality": mid(mujoco.mjtObj.mjOBJ_EQUALITY, names["equality"]),
        }

    def hose_points_W(self, k: int = 0) -> np.ndarray:
        """Hose k's link end points (n_links + 1, 3) in the world frame, m: row 0 the pinned end, last the far end."""
        if not 0 <= k < len(self._hoses):
            raise ValueError(f"hose_points_W: k must be in [0, {len(self._hoses)}), got {k}")
        hz = self._hoses[k]
        mujoco.mj_kinematics(self.model, self.data)
        L = hz["hose"].link_length_m
        pts = [self.data.xpos[b].copy() for b in hz["bodies"]]
        last = hz["bodies"][-1]
        pts.append(self.data.xpos[last] + self.data.xmat[last].reshape(3, 3)[:, 0] * L)
        return np.array(pts)

    def _mj_body_for(self, link: str):
        jname, R_JF, p_JF = locate_frame(self.robot, link)
        body = self.robot.root_link if jname in ("root_joint", "universe") else None
        if body is None:
            jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, jname)
            return int(self.model.jnt_bodyid[jid]), R_JF, p_JF
        return self.root_body_id, R_JF, p_JF

    def add_disturbance(self, d) -> None:
        """Add a `Push` or `Drag` (payloads are given at construction: they change the model)."""
        if isinstance(d, Push):
            bid, R, p = self._mj_body_for(d.body)
            self._pushes.append((d, bid, R @ np.asarray(d.point_m, dtype=float) + p, np.asarray(d.force_N, dtype=float)))
        elif isinstance(d, Drag):
            ids = sorted({self._mj_body_for(b)[0] for b in d.bodies})
            self._drags.append((d, np.array(ids)))
        elif isinstance(d, Payload):
            raise ValueError("a Payload changes the model: pass it as Plant(..., payloads=[...])")
        elif isinstance(d, Hose):
            raise ValueError("a Hose changes the model: pass it as Plant(..., hoses=[...])")
        else:
            raise ValueError(f"expected a Push or Drag, got {d!r}")

    # ------------------------------------------------------------------ state
    def reset(self, q: np.ndarray | None = None, v: np.ndarray | None = None, height_offset_m: float = 0.0,
              preload: bool = False) -> None:
        """Set the state (Pinocchio conventions; default the robot's nominal pose at rest), time 0.

        height_offset_m raises the base (e.g. 0.02 for a drop test).

        preload (default False; the walking scenarios use it): a robot set down at rest with its feet on (or up to 5 mm above) the ground,
        and no height offset, is lowered to the static penetration of MuJoCo's soft contacts, so that the
        feet carry the weight from the first step (instead of nothing for a few ticks of free fall, then
        an uneven impact). The offset dz <= 0 is the root of the vertical residual of the static inverse
        dynamics, r(dz) = qfrc_inverse_z(q + dz e_z, v = 0, qdot = 0) (weight minus contact force), found
        by bisection: the equilibrium depth that solref/solimp give for this load. Nothing is changed when
        the robot moves or there is no ground within 5 mm below its feet."""
        q = self.robot.q_nominal.copy() if q is None else np.array(q, dtype=float)
        v = np.zeros(self.robot.nv) if v is None else np.array(v, dtype=float)
        if q.shape != (self.robot.nq,) or not np.all(np.isfinite(q)):
            raise ValueError(f"reset: q must be {self.robot.nq} finite values, got shape {q.shape}")
        if v.shape != (self.robot.nv,) or not np.all(np.isfinite(v)):
            raise ValueError(f"reset: v must be {self.robot.nv} finite values, got shape {v.shape}")
        nrm = np.linalg.norm(q[3:7])
        if not abs(nrm - 1.0) < 1e-6:
            raise ValueError(f"reset: the base quaternion q[3:7] (x, y, z, w) must have unit norm, got {nrm}")
        q[2] += height_offset_m
        mujoco.mj_resetData(self.model, self.data)
        self.map.q_pin_to_mj(q, self.data.qpos)
        self.map.v_pin_to_mj(q, v, self.data.qvel)
        if preload and height_offset_m == 0.0 and not np.any(v):
            eqs = [hz["equality"] for hz in self._hoses]
            self.data.eq_active[eqs] = 0  # the hoses are laid out below, after the robot is placed
            try:
                self.data.qpos[self._root_qadr + 2] += self._static_penetration_m()
            finally:
                self.data.eq_active[eqs] = 1
        if self._hoses:
            self._lay_out_hoses()
        mujoco.mj_forward(self.model, self.data)
        self._meas_cache = None

    def _lay_out_hoses(self, max_slope_rad: float = math.radians(60.0)) -> None:
        """Place each hose at rest from its anchor on the robot backwards (against the base's heading, in
        the horizontal plane) and down to the terrain at up to max_slope_rad below the horizontal, then
        along the terrain (its capsules touching it)."""
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        R_WB = d.xmat[self.root_body_id].reshape(3, 3)
        back = -R_WB[:2, 0]
        n = np.linalg.norm(back)
        back = back / n if n > 1e-6 else np.array([-1.0, 0.0])
        for hz in self._hoses:
            hose = hz["hose"]
            L, r = hose.link_length_m, hose.radius_m
            dz_max = L * math.sin(max_slope_rad)
            pts = [d.site_xpos[hz["anchor"]].copy()]
            for _ in range(hose.n_links):
                p = pts[-1]
                dz = 0.0
                for _ in range(4):  # the terrain height where the link ends (fixed point)
                    xy = p[:2] + math.sqrt(L * L - dz * dz) * back
                    z_rest = float(self.terrain.height(xy[0], xy[1])) + r
                    dz = float(np.clip(z_rest - p[2], -dz_max, dz_max))
                xy = p[:2] + math.sqrt(L * L - dz * dz) * back
                pts.append(np.array([xy[0], xy[1], p[2] + dz]))
            R_prev = None
            for i in range(hose.n_links):
                x = (pts[i + 1] - pts[i]) / L
                y = np.cross([0.0, 0.0, 1.0], x)
                y /= np.linalg.norm(y)
                R = np.column_stack([x, y, np.cross(x, y)])
                quat = np.zeros(4)
                if i == 0:
                    a = hz["free_qadr"]
                    d.qpos[a : a + 3] = pts[0]
                    mujoco.mju_mat2Quat(quat, R.ravel())
                    d.qpos[a + 3 : a + 7] = quat
                    d.qvel[hz["free_dadr"] : hz["free_dadr"] + 6] = 0.0
                else:
                    mujoco.mju_mat2Quat(quat, (R_prev.T @ R).ravel())
                    a = hz["ball_qadr"][i - 1]
                    d.qpos[a : a + 4] = quat
                    d.qvel[hz["ball_dadr"][i - 1] : hz["ball_dadr"][i - 1] + 3] = 0.0
                R_prev = R

    def _static_penetration_m(self, depth_max_m: float = 0.005) -> float:
        """Base height change dz in [-depth_max_m, 0] at which the contacts carry the robot at rest (see reset)."""
        m, d = self.model, self.data
        z0 = float(d.qpos[self._root_qadr + 2])

        def residual(dz):
            d.qpos[self._root_qadr + 2] = z0 + dz
            d.qvel[:] = 0.0
            d.qacc[:] = 0.0
            mujoco.mj_inverse(m, d)
            return float(d.qfrc_inverse[self._root_dofadr + 2])

        try:
            r0 = residual(0.0)
            if r0 <= 0.0:
                return 0.0  # already carried (or pressed in)
            if residual(-depth_max_m) > 0.0:
                return 0.0  # no support within depth_max_m below: in the air (a drop), leave the pose as given
            lo, hi = -depth_max_m, 0.0  # residual(lo) <= 0 < residual(hi)
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if residual(mid) > 0.0:
                    hi = mid
                else:
                    lo = mid
            return 0.5 * (lo + hi)
        finally:
            d.qpos[self._root_qadr + 2] = z0

    def true_state(self):
        """(q, v): the simulator's exact state in Pinocchio's conventions."""
        d = self.data
        return self.map.q_mj_to_pin(d.qpos), self.map.v_mj_to_pin(d.qpos, d.qvel)

    def state(self):
        """(q, v) as the controller sees it: ground truth, or with the configured noise and bias.

        The noise is drawn once per simulation step: calling state() twice in a step returns the same values."""
        if self.estimator.ground_truth:
            return self.true_state()
        key = self.data.time
        if self._meas_cache is not None and self._meas_cache[0] == key:
            q, v = self._meas_cache[1]
            return q.copy(), v.copy()
        q, v = self.true_state()
        meas = self.estimator.measure(q, v)
        self._meas_cache = (key, meas)
        return meas[0].copy(), meas[1].copy()

    # ------------------------------------------------------------------ stepping
    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques tau (nu,) N m (robot.actuated_joint_names order) for control_dt."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.robot.nu,):
            raise ValueError(f"step: tau must have shape ({self.robot.nu},) (actuated joints), got {tau.shape}")
        # finiteness by one dot product with zeros: 0 * x is 0 for every finite x, NaN for inf or NaN
        if not tau.dot(self._zeros_nu) == 0.0:
            bad = [self.robot.actuated_joint_names[i] for i in np.flatnonzero(~np.isfinite(tau))]
            raise ValueError(f"step: non-finite torque for {bad}")
        self._last_tau = tau.copy()
        m, d = self.model, self.data
        if self._ctrl_slice is not None:
            d.ctrl[self._ctrl_slice] = tau
        else:
            d.ctrl[self.actuator_ids] = tau
        if self._pushes or self._drags:
            for _ in range(self.n_substeps):
                self._apply_disturbances()
                mujoco.mj_step(m, d)
        elif self.n_substeps == 1:
            mujoco.mj_step(m, d)
        else:
            mujoco.mj_step(m, d, self.n_substeps)
        if not (d.qpos.dot(self._zeros_mjq) == 0.0 and d.qvel.dot(self._zeros_mjv) == 0.0):
            raise FloatingPointError(f"simulation diverged at t = {d.time:.4f} s (non-finite state)")

    @property
    def last_saturated(self) -> np.ndarray:
        """(nu,) bool: the actuators whose torque of the last `step` was beyond the limits (and saturated)."""
        tau = self._last_tau
        if tau is None:
            return np.zeros(self.robot.nu, dtype=bool)
        return (tau < self._ctrl_lo) | (tau > self._ctrl_hi)

    def _apply_disturbances(self):
        m, d = self.model, self.data
        d.xfrc_applied[:] = 0.0
        t = d.time
        if self._pushes:
            mujoco.mj_kinematics(m, d)
            for push, bid, p_B, f_W in self._pushes:
                if push.active(t):
                    p_W = d.xpos[bid] + d.xmat[bid].reshape(3, 3) @ p_B
                    d.xfrc_applied[bid, 0:3] += f_W
                    d.xfrc_applied[bid, 3:6] += np.cross(p_W - d.xipos[bid], f_W)
        if self._drags:
            if not self._pushes:
                mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_comVel(m, d)
            vel = np.zeros(6)
            for drag, ids in self._drags:
                for bid in ids:
                    if d.xipos[bid, 2] < drag.below_height_m:
                        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, int(bid), vel, 0)
                        d.xfrc_applied[bid, 0:3] += -drag.damping_Ns_per_m * vel[3:6]

    # ------------------------------------------------------------------ measurements
    def com_W(self) -> np.ndarray:
        """Centre of mass of the simulated robot (with payloads, without hoses) in the world frame, m (at the current state)."""
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        return self.data.subtree_com[self.root_body_id].copy()

    def contacts(self):
        """List of (geom_robot, geom_other, pos_W, force_on_robot_W, normal_W) for every robot-terrain contact
        (a hose's contacts with the terrain are not the robot's: not listed)."""
        m, d = self.model, self.data
        out = []
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = c.geom1, c.geom2
            r1, r2 = self._robot_geom[g1], self._robot_geom[g2]
            if r1 == r2:
                continue
            mujoco.mj_contactForce(m, d, i, self._cf)
            frame = c.frame.reshape(3, 3)
            f_W = frame.T @ self._cf[:3]  # force of geom1 on geom2, world frame
            n_W = frame[0].copy()
            if r2:
                out.append((g2, g1, c.pos.copy(), f_W, n_W))
            else:
                out.append((g1, g2, c.pos.copy(), -f_W, -n_W))
        return out

    def foot_contacts(self) -> dict:
        """{"left": FootContact, "right": FootContact} measured from MuJoCo's contact forces."""
        acc = {s: [np.zeros(3), 0.0, np.zeros(3), 0] for s in FOOT_NAMES}
        for g_robot, _, pos, f_W, n_W in self.contacts():
            k = self._geom_side[g_robot]
            if k < 0:
                continue
            a = acc[FOOT_NAMES[k]]
            fn = float(f_W @ n_W)
            a[0] += f_W
            a[1] += fn
            a[2] += fn * pos
            a[3] += 1
        out = {}
        for s, (f, fn, mom, n) in acc.items():
            out[s] = FootContact(f, fn, mom / fn if fn > 1e-9 else None, n)
        return out

    def foot_normal_forces_N(self) -> list:
        """[left, right] net normal force on each foot (N): the ``normal_force_N`` of :meth:`foot_contacts`
        (same contacts), without building the contact list, for every control tick.

        The normal force of a contact is read from the constraint forces directly: the sum of its pyramid
        edge forces (MuJoCo's pyramidal cone; with an elliptic cone or a frictionless contact the first
        entry), which is what ``mj_contactForce`` returns as its normal component (f_W . n_W in
        `foot_contacts`, equal up to rounding)."""
        d = self.data
        fn = [0.0, 0.0]
        if d.ncon == 0:
            return fn
        if self._fast_geom_tables is None:
            self._fast_geom_tables = (self._robot_geom.tolist(), self._geom_side.tolist(),
                                      int(self.model.opt.cone) == int(mujoco.mjtCone.mjCONE_PYRAMIDAL))
        robot, side, pyramidal = self._fast_geom_tables
        con = d.contact
        efc = None
        for g1, g2, adr, dim in zip(con.geom1.tolist(), con.geom2.tolist(), con.efc_address.tolist(), con.dim.tolist()):
            r1, r2 = robot[g1], robot[g2]
            if r1 == r2 or adr < 0:
                continue
            k = side[g2 if r2 else g1]
            if k < 0:
                continue
            if efc is None:
                efc = d.efc_force.tolist()
            if pyramidal and dim > 1:
                fn[k] += sum(efc[adr : adr + 2 * (dim - 1)])
            else:
                fn[k] += efc[adr]
        return fn

    def non_foot_contact_force_N(self) -> float:
        """Total magnitude of contact forces on robot geoms other than the foot contacts, N."""
        return float(sum(np.linalg.norm(f) for g, _, _, f, _ in self.contacts() if self._geom_side[g] < 0))

    def cop_W(self) -> np.ndarray | None:
        """Centre of pressure of all foot normal forces (the ZMP on flat ground), world frame, m; None if airborne."""
        return combined_cop_W(self.foot_contacts())

    def mass_matrix(self) -> np.ndarray:
        """MuJoCo's joint-space mass matrix at the current state, in Pinocchio's coordinates (nv, nv)."""
        mujoco.mj_forward(self.model, self.data)
        M = full_mass_matrix(self.model, self.data)
        q, _ = self.true_state()
        return self.map.mass_matrix_mj_to_pin(q, M)

    # ------------------------------------------------------------------ viewing
    def renderer(self, width: int = 640, height: int = 480):
        """A `locoqp.simulation.rendering.PlantRenderer` (offscreen; MUJOCO_GL=egl works headless)."""
        return PlantRenderer(self, width, height)

    def launch_viewer(self):
        """Open MuJoCo's passive viewer (needs a display); call ``handle.sync()`` after steps."""
        return launch_viewer(self)
