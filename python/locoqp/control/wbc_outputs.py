"""`WbcOutputs`: the outputs of the last tick of a controller built on a `WholeBodyController`.

`BalanceController` and `WalkingController` each own a whole-body QP as ``self.wbc``; this mixin
forwards its per-tick outputs so that both expose them the same way.
"""

from __future__ import annotations

import numpy as np


class WbcOutputs:
    """Mixin forwarding the last tick's outputs of ``self.wbc`` (a `WholeBodyController`)."""

    @property
    def last_info(self):
        """Diagnostics of the last tick (``locoqp._control.TickInfo``, see `WholeBodyController.last_info`)."""
        return self.wbc.last_info

    @property
    def contact_forces(self) -> np.ndarray:
        """(N, 3) contact force at each point in W (N), left foot's points first; zero when not in contact."""
        return self.wbc.contact_forces

    def foot_forces(self) -> dict:
        """{"left": (4, 3), "right": (4, 3)} contact forces per foot (W, N)."""
        return self.wbc.foot_forces()

    @property
    def q_ddot(self) -> np.ndarray:
        """Generalized accelerations of the last QP solution (nv,); zero after a fallback tick."""
        return self.wbc.q_ddot


__all__ = ["WbcOutputs"]
