"""Per-tick record of a closed-loop run.

Every vector is expressed in the world frame W unless its name says otherwise; units are SI
(m, m/s, N, N m, s). One row is appended per control tick; :meth:`RunLog.arrays` turns the rows into
numpy arrays for the metrics and the plots.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Names of the per-tick channels, their meaning, and their shape per tick ("tau": the actuated joints).
CHANNELS = {
    "t_s": "control time (s)",
    "p_W_com": "measured COM position, (3,) m (at the state the tick's contact forces were computed at: "
               "the start of the last simulation step)",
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
    "loop_time_s": "wall time of the whole loop tick: state, contacts, fall check, controller, log, plant step (s)",
    "controller_time_s": "wall time of the controller calls of the tick (step, last_info, references), seen from the loop (s)",
    "sim_step_time_s": "wall time of the simulator's own step(s) of the tick (MuJoCo's mj_step) (s)",
}
_SHAPES = {"p_W_com": (3,), "p_W_com_ref": (3,), "p_W_zmp": (2,), "p_W_zmp_ref": (2,), "contact_plan": (2,),
           "contact_measured": (2,), "f_W_feet": (2, 3)}
_DTYPES = {"contact_plan": bool, "contact_measured": bool, "iterations": np.int32, "path": np.int8}
TIMING_CHANNELS = ("loop_time_s", "controller_time_s", "sim_step_time_s")

PATH_WARM_START = 0
PATH_ACTIVE_SET = 1
PATH_FALLBACK_SOLVER = 2
PATH_SAFE_FALLBACK = 3


@dataclass
class RunLog:
    """The per-tick log of a run in preallocated arrays (one row per control tick), plus the run's static facts.

    A loop reserves its ticks once (:meth:`reserve`), writes row ``k`` of the arrays of :attr:`buffers`
    and then sets ``n_rows = k + 1``: nothing is allocated per tick. :meth:`append` (a whole row by
    channel name) grows the arrays as needed. :meth:`arrays` gives the rows written so far.
    """

    robot: str
    scenario: str
    tau_lower: np.ndarray
    tau_upper: np.ndarray
    support_polygons: list = field(default_factory=list)  # (t_start_s, t_end_s, (k,2) vertices in W)
    events: list = field(default_factory=list)  # (t_s, text), e.g. pushes
    loop: str = ""  # which scenario loop wrote the rows: "C++" or "Python" (locoqp.scenarios.runner.run_loop)
    n_rows: int = 0
    buffers: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.buffers:
            self.reserve(256)

    def reserve(self, n_ticks: int) -> None:
        """Make room for at least ``n_ticks`` rows in total (keeps the rows written)."""
        cap = len(self.buffers["t_s"]) if self.buffers else 0
        if n_ticks <= cap:
            return
        n_a = len(self.tau_lower)
        for key in CHANNELS:
            shape = (n_a,) if key == "tau" else _SHAPES.get(key, ())
            new = np.zeros((n_ticks, *shape), dtype=_DTYPES.get(key, float))
            if cap:
                new[: self.n_rows] = self.buffers[key][: self.n_rows]
            self.buffers[key] = new

    def append(self, **row) -> None:
        """Append one row: every channel of :data:`CHANNELS` but the timing ones (zero if left out)."""
        missing = CHANNELS.keys() - row.keys() - set(TIMING_CHANNELS)
        extra = row.keys() - CHANNELS.keys()
        if missing or extra:
            raise ValueError(f"RunLog.append: missing channels {sorted(missing)}, unknown channels {sorted(extra)}")
        k = self.n_rows
        if k >= len(self.buffers["t_s"]):
            self.reserve(2 * k)
        for key, value in row.items():
            self.buffers[key][k] = value
        self.n_rows = k + 1

    def __len__(self) -> int:
        return self.n_rows

    def arrays(self) -> dict[str, np.ndarray]:
        """All channels as numpy arrays (views of the rows written) with the tick as the first axis."""
        return {key: buf[: self.n_rows] for key, buf in self.buffers.items()}
