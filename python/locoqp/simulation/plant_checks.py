"""Argument checks and contact sums shared by the MuJoCo `Plant` and the `DrakePlant` (one place for both)."""

from __future__ import annotations

import numpy as np

from .contacts import FootContact
from .disturbances import Hose, Payload
from .scene import locate_frame


class SimulationDiverged(FloatingPointError):
    """The simulator cannot go on from the robot's state: a non-finite state, or (Drake) its contact solver
    failed on the step. The scenario loop reports it as a fall (``fell``, with this message as the reason):
    a state the simulator cannot integrate is one a robot does not stand in."""


def check_rates(dt_sim: float, control_dt: float | None, dt_max_s: float, what: str):
    """(control_dt, n_substeps) for a simulation step dt_sim in (0, dt_max_s] and a control period that is a
    positive multiple of it (default dt_sim); ValueError naming the bad one."""
    if not (np.isfinite(dt_sim) and 0 < dt_sim <= dt_max_s):
        raise ValueError(f"dt_sim must be in (0, {dt_max_s}] s{what}, got {dt_sim}")
    control_dt = dt_sim if control_dt is None else control_dt
    n_sub = control_dt / dt_sim
    if not (np.isfinite(n_sub) and n_sub >= 1 - 1e-9 and abs(n_sub - round(n_sub)) < 1e-6):
        raise ValueError(f"control_dt ({control_dt} s) must be a positive multiple of dt_sim ({dt_sim} s)")
    return float(control_dt), int(round(n_sub))


def check_attachments(robot, payloads, hoses):
    """(payloads, hoses) as tuples, each checked to be a `Payload` / a `Hose` on a link of the robot."""
    for p in payloads:
        if not isinstance(p, Payload):
            raise ValueError(f"payloads: expected Payload objects, got {p!r}")
    for h in hoses:
        if not isinstance(h, Hose):
            raise ValueError(f"hoses: expected Hose objects, got {h!r}")
        locate_frame(robot, h.attach_link)  # ValueError naming the link if it is not the robot's
    return tuple(payloads), tuple(hoses)


def checked_reset_state(robot, q, v, height_offset_m: float):
    """(q, v) copies for `reset` (default the nominal pose at rest), q's base raised by height_offset_m."""
    q = robot.q_nominal.copy() if q is None else np.array(q, dtype=float)
    v = np.zeros(robot.nv) if v is None else np.array(v, dtype=float)
    if q.shape != (robot.nq,) or not np.all(np.isfinite(q)):
        raise ValueError(f"reset: q must be {robot.nq} finite values, got shape {q.shape}")
    if v.shape != (robot.nv,) or not np.all(np.isfinite(v)):
        raise ValueError(f"reset: v must be {robot.nv} finite values, got shape {v.shape}")
    nrm = np.linalg.norm(q[3:7])
    if not abs(nrm - 1.0) < 1e-6:
        raise ValueError(f"reset: the base quaternion q[3:7] (x, y, z, w) must have unit norm, got {nrm}")
    q[2] += height_offset_m
    return q, v


def sum_foot_contacts(contacts, side_of) -> dict:
    """{"left": FootContact, "right": FootContact} from (geometry, other, pos_W, f_W, n_W) contacts, with
    side_of(geometry) 0 (left), 1 (right) or -1 (not a foot): per foot the total force, the normal force
    sum(f . n) and the centre of pressure sum((f . n) pos) / sum(f . n)."""
    acc = {s: [np.zeros(3), 0.0, np.zeros(3), 0] for s in ("left", "right")}
    for g, _, pos, f_W, n_W in contacts:
        k = side_of(g)
        if k < 0:
            continue
        a = acc["left" if k == 0 else "right"]
        fn = float(f_W @ n_W)
        a[0] += f_W
        a[1] += fn
        a[2] += fn * pos
        a[3] += 1
    return {s: FootContact(f, fn, mom / fn if fn > 1e-9 else None, n) for s, (f, fn, mom, n) in acc.items()}
