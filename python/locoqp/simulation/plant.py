"""`Plant`: a `Robot` simulated by MuJoCo, seen through Pinocchio's conventions.

    plant = Plant(Robot.load("atlas"), terrain=Terrain.flat(), dt_sim=0.001, control_dt=0.001)
    plant.reset()                      # nominal pose, feet on the ground
    q, v = plant.state()               # Pinocchio convention (see locoqp.simulation.state)
    plant.step(tau)                    # tau (nu,) N m in robot.actuated_joint_names order, held for control_dt
    plant.foot_contacts()["left"].normal_force_N, plant.cop_W(), plant.com_W()

A `Hose` (``Plant(..., hoses=[Hose(...)])``) is simulated but is not part of the robot: `state()`,
`mass_matrix()`, `com_W()`, `total_mass_kg` and the contact queries are the robot's alone (the hose's
ground contacts are not robot contacts); `hose_points_W()` gives its shape.

The scenario loop's interface (a plant of another simulator provides the same): ``time``, ``control_dt``,
``terrain``, ``estimator``, ``state()``, ``true_state()``, ``step(tau)``, ``reset(q, v, preload=...)``,
``add_disturbance(d)``, ``com_W()``, ``read_contacts(out)`` (one bulk read of the robot's contacts per tick
into a reused `ContactReading`: per-foot force, normal force, centre of pressure, contact count, and the
force on other bodies for the fall check), ``last_sim_step_s`` (the time the simulator's own step took in
the last ``step``, by the clock ``timer``), ``data.subtree_com[root_body_id]`` (the COM at the state the
contact forces were computed at), ``foot_geom_ids``. A MuJoCo plant also hands the scenario loop's C++ ticks
their tables (`compiled_loop_applies`, `loop_tables`, `note_steps`; see `locoqp.simulation.mujoco_loop`).

Torques beyond the robot's limits saturate at the actuators (as a real drive would);
`plant.last_saturated` tells which did. Non-finite or wrongly shaped torques raise ValueError.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from .contacts import ContactReader, ContactReading, FootContact  # noqa: F401  (FootContact: re-exported)
from locoqp.vocabulary import FOOT_NAMES

from .disturbances import Drag, Hose, Payload, Push
from .estimation import StateEstimator, StateNoise
from .hose_layout import hose_rest_points
from .plant_checks import SimulationDiverged, check_attachments, check_rates, checked_reset_state, sum_foot_contacts
from .scene import FREE_JOINT, ContactOptions, build_spec, hose_names, locate_frame
from .rendering import PlantRenderer, launch_viewer
from .state import StateMap
from .terrain import Box, Terrain


def full_mass_matrix(m, d) -> np.ndarray:
    """MuJoCo's dense mass matrix (nv, nv) in MuJoCo's coordinates (after mj_forward or mj_crb)."""
    M = np.zeros((m.nv, m.nv))
    if hasattr(d, "qM"):  # mujoco < 4
        mujoco.mj_fullM(m, M, d.qM)
    else:
        mujoco.mj_fullM(m, d, M)
    return M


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
        self.control_dt, self.n_substeps = check_rates(dt_sim, control_dt, 0.01, "")
        self.robot = robot
        self.terrain = terrain or Terrain.flat()
        self.dt_sim = float(dt_sim)
        self.payloads, self.hoses = check_attachments(robot, payloads, hoses)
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
        self._last_tau = np.zeros(robot.nu)  # the last step's torque (last_saturated)
        self._stepped = False
        self._zeros_nu = np.zeros(robot.nu)
        self._zeros_mjq, self._zeros_mjv = np.zeros(m.nq), np.zeros(m.nv)
        ids = self.actuator_ids
        self._ctrl_slice = (slice(int(ids[0]), int(ids[0]) + ids.size)
                            if ids.size and np.array_equal(ids, np.arange(ids[0], ids[0] + ids.size)) else None)
        self._meas_cache = None
        self._cf = np.zeros(6)
        self._push_scratch = (np.zeros(3), np.zeros(3))
        self._contact_reader = ContactReader(m, self._geom_side, self._robot_geom)
        self._reading = ContactReading()  # the buffer of the convenience queries (foot_contacts, ...)
        self.timer = time.perf_counter  # the clock of last_sim_step_s (e.g. time.thread_time for CPU time)
        self.last_sim_step_s = 0.0  # time the MuJoCo steps of the last `step` took, by `timer` (s)
        self.reset()
        self.read_contacts(self._reading)  # compiles (or loads) the contact loop now, not on the first tick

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
        q, v = checked_reset_state(self.robot, q, v, height_offset_m)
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
        for hz in self._hoses:
            hose = hz["hose"]
            L = hose.link_length_m
            pts = hose_rest_points(d.site_xpos[hz["anchor"]], R_WB[:2, 0], hose, self.terrain, max_slope_rad)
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
        """Apply joint torques tau (nu,) N m (robot.actuated_joint_names order) for control_dt.

        ``last_sim_step_s`` is then the time the simulator's own steps took (by ``timer``), for the loop's
        figures; a plant of another simulator sets it too."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.robot.nu,):
            raise ValueError(f"step: tau must have shape ({self.robot.nu},) (actuated joints), got {tau.shape}")
        # finiteness by one dot product with zeros: 0 * x is 0 for every finite x, NaN for inf or NaN
        if not tau.dot(self._zeros_nu) == 0.0:
            bad = [self.robot.actuated_joint_names[i] for i in np.flatnonzero(~np.isfinite(tau))]
            raise ValueError(f"step: non-finite torque for {bad}")
        np.copyto(self._last_tau, tau)
        self._stepped = True
        m, d = self.model, self.data
        if self._ctrl_slice is not None:
            d.ctrl[self._ctrl_slice] = tau
        else:
            d.ctrl[self.actuator_ids] = tau
        clock = self.timer
        if self._pushes or self._drags:
            sim_s = 0.0
            for _ in range(self.n_substeps):
                self._apply_disturbances()
                t0 = clock()
                mujoco.mj_step(m, d)
                sim_s += clock() - t0
            self.last_sim_step_s = sim_s
        else:
            t0 = clock()
            if self.n_substeps == 1:
                mujoco.mj_step(m, d)
            else:
                mujoco.mj_step(m, d, self.n_substeps)
            self.last_sim_step_s = clock() - t0
        if not (d.qpos.dot(self._zeros_mjq) == 0.0 and d.qvel.dot(self._zeros_mjv) == 0.0):
            raise SimulationDiverged(f"simulation diverged at t = {d.time:.4f} s (non-finite state)")

    # ------------------------------------------------------------------ the compiled loop (simulation/mujoco_loop.py)
    def compiled_loop_applies(self) -> bool:
        """Whether the scenario loop's C++ ticks can stand in for `state`, `read_contacts` and `step`: ground-truth
        state, flat ground or boxes (the C++ fall check's ground height; a height field runs in Python), no drags
        (applied in Python before each substep; pushes are applied in C++)."""
        return (self.estimator.ground_truth and not self._drags
                and all(isinstance(p, Box) for p in self.terrain.pieces))

    def loop_tables(self) -> dict:
        """The tables the C++ ticks need: the state gathers of `StateMap`, the free joint's addresses, the
        actuators in robot order, the contact reader's geom-pair codes and signs, the root body, the substeps."""
        reader = self._contact_reader
        return {"q_gather": np.ascontiguousarray(self.map._q_gather, dtype=np.int64),
                "v_gather": np.ascontiguousarray(self.map._v_gather, dtype=np.int64),
                "free_qadr": self.map.mj_free_qadr, "free_dadr": self.map.mj_free_dadr,
                "actuator_ids": np.ascontiguousarray(self.actuator_ids, dtype=np.int64),
                "pair": reader._pair, "sign": reader._sign, "root_body": self.root_body_id,
                "n_substeps": self.n_substeps, **self._push_tables()}

    def _push_tables(self) -> dict:
        """The pushes as `_apply_disturbances` applies them: body, point in its frame (m), force in W (N), window (s)."""
        pushes = self._pushes
        return {"push_body": np.array([bid for _, bid, _, _ in pushes], dtype=np.int64),
                "push_p_B": np.array([p_B for _, _, p_B, _ in pushes], dtype=float).reshape(-1, 3),
                "push_f_W": np.array([f_W for _, _, _, f_W in pushes], dtype=float).reshape(-1, 3),
                "push_start_s": np.array([p.start_s for p, _, _, _ in pushes], dtype=float),
                "push_duration_s": np.array([p.duration_s for p, _, _, _ in pushes], dtype=float)}

    def note_steps(self, tau: np.ndarray, sim_step_s: float) -> None:
        """After C++ ticks: the last step's torque (`last_saturated`) and its simulator time (`last_sim_step_s`)."""
        np.copyto(self._last_tau, tau)
        self._stepped = True
        self.last_sim_step_s = float(sim_step_s)
        self._meas_cache = None

    @property
    def last_saturated(self) -> np.ndarray:
        """(nu,) bool: the actuators whose torque of the last `step` was beyond the limits (and saturated)."""
        tau = self._last_tau
        if not self._stepped:
            return np.zeros(self.robot.nu, dtype=bool)
        return (tau < self._ctrl_lo) | (tau > self._ctrl_hi)

    def _apply_disturbances(self):
        m, d = self.model, self.data
        d.xfrc_applied[:] = 0.0
        t = d.time
        if self._pushes:
            mujoco.mj_kinematics(m, d)
            Rp, moment = self._push_scratch
            for push, bid, p_B, f_W in self._pushes:
                if push.active(t):  # the moment (p_W - p_com) x f_W by MuJoCo's functions, as the C++ loop computes it
                    mujoco.mju_mulMatVec3(Rp, d.xmat[bid], p_B)
                    mujoco.mju_cross(moment, d.xpos[bid] + Rp - d.xipos[bid], f_W)
                    d.xfrc_applied[bid, 0:3] += f_W
                    d.xfrc_applied[bid, 3:6] += moment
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
    def live_com_W(self) -> np.ndarray:
        """The robot's centre of mass in W (m) as a view that every `step` updates in place (MuJoCo's
        ``subtree_com`` of the root, computed at the state each step started from): read it per tick without a
        call. The scenario loop logs it."""
        return self.data.subtree_com[self.root_body_id]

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

    def read_contacts(self, out: ContactReading | None = None) -> ContactReading:
        """The robot's contacts in one bulk read (see `locoqp.simulation.contacts`): per foot the net force,
        normal force, centre of pressure and contact count, and the force on other robot bodies.

        Fills ``out`` (a preallocated `ContactReading`, reused tick after tick) and returns it; without
        ``out``, a new one. Forces are those of the last simulation step (MuJoCo computes them at the state
        the step started from). This is the per-tick contact query of the scenario loop: a plant of
        another simulator implements the same method."""
        return self._contact_reader.read(self.data, ContactReading() if out is None else out)

    def foot_contacts(self) -> dict:
        """{"left": FootContact, "right": FootContact} measured from MuJoCo's contact forces (`read_contacts`)."""
        r = self.read_contacts(self._reading)
        out = {}
        for k, s in enumerate(("left", "right")):
            cop = r.p_W_cop_feet[k]
            out[s] = FootContact(r.f_W_feet[k].copy(), float(r.fn_feet_N[k]),
                                 None if np.isnan(cop[0]) else cop.copy(), int(r.n_contacts[k]))
        return out

    def foot_normal_forces_N(self) -> list:
        """[left, right] net normal force on each foot (N): the ``normal_force_N`` of :meth:`foot_contacts`."""
        return self.read_contacts(self._reading).fn_feet_N.tolist()

    def non_foot_contact_force_N(self) -> float:
        """Total magnitude of contact forces on robot geoms other than the foot contacts, N."""
        return float(self.read_contacts(self._reading).non_foot_force_N)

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
    def renderer(self, width: int = 640, height: int = 480, **camera):
        """A `locoqp.simulation.rendering.PlantRenderer` (offscreen; MUJOCO_GL=egl works headless)."""
        return PlantRenderer(self, width, height, **camera)

    def launch_viewer(self):
        """Open MuJoCo's passive viewer (needs a display); call ``handle.sync()`` after steps."""
        return launch_viewer(self)
