"""Per-tick record of a closed-loop run.

Every vector is expressed in the world frame W unless its name says otherwise; units are SI
(m, m/s, N, N m, s). One row is appended per control tick; :meth:`RunLog.arrays` turns the rows into
numpy arrays for the metrics and the plots.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Names of the per-tick channels and their meaning. Shapes are per tick.
CHANNELS = {
    "t_s": "control time (s)",
    "p_W_com": "measured COM position, (3,) m",
    "p_W_com_ref": "nominal COM position from the ZMP plan, (3,) m (z: planned height)",
    "p_W_zmp": "measured ZMP / centre of pressure of the foot contact forces, (2,) m (NaN when airborne)",
    "p_W_zmp_ref": "ZMP reference y_d(t), (2,) m",
    "contact_plan": "feet in contact according to the plan, (2,) bool [left, right]",
    "contact_measured": "feet in contact according to the simulator, (2,) bool [left, right]",
    "f_W_feet": "measured net contact force per foot, (2, 3) N",
    "tau": "commanded joint torques, (n_a,) N m",
    "torque_excess_Nm": "the QP torque's largest excess over the torque limits before the clamp (N m; 0 within)",
    "solve_time_s": "QP solve time of the tick (s)",
    "control_time_s": "whole control step: model update + QP build + solve (s)",
    "iterations": "active-set iterations of the tick's QP",
    "path": "solver path of the tick: 0 warm start, 1 active set, 2 fallback solver, 3 controller safe fallback",
    "base_height_m": "floating-base (pelvis) height above the ground under it (m)",
}

PATH_WARM_START = 0
PATH_ACTIVE_SET = 1
PATH_FALLBACK_SOLVER = 2
PATH_SAFE_FALLBACK = 3


@dataclass
class RunLog:
    """Append-only log, one row per control tick, plus the run's static facts."""

    robot: str
    scenario: str
    tau_lower: np.ndarray
    tau_upper: np.ndarray
    support_polygons: list = field(default_factory=list)  # (t_start_s, t_end_s, (k,2) vertices in W)
    events: list = field(default_factory=list)  # (t_s, text), e.g. pushes
    _rows: dict = field(default_factory=lambda: {k: [] for k in CHANNELS})

    def append(self, **row) -> None:
        missing = CHANNELS.keys() - row.keys()
        extra = row.keys() - CHANNELS.keys()
        if missing or extra:
            raise ValueError(f"RunLog.append: missing channels {sorted(missing)}, unknown channels {sorted(extra)}")
        for key, value in row.items():
            self._rows[key].append(value)

    def __len__(self) -> int:
        return len(self._rows["t_s"])

    def arrays(self) -> dict[str, np.ndarray]:
        """All channels as numpy arrays with the tick as the first axis."""
        out = {}
        for key, rows in self._rows.items():
            out[key] = np.asarray(rows) if rows else np.zeros((0,))
        return out
