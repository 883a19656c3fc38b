"""Support state: which feet are contacts in the whole-body QP, from the plan and the measured contact.

Rule: a foot is in the QP only when the (effective) plan says contact *and* the foot is measured in
contact. The effective plan is the footstep plan, modified by early touch-downs:

=================  ===========  ==================================================  =========  ===========
plan               measured     case                                                in QP      foot target
=================  ===========  ==================================================  =========  ===========
stance             contact      normal stance                                       yes        hold (contact)
swing              no contact   normal swing                                        no         swing trajectory
swing, tau < e     contact      lift-off not yet seen (foot still unloading)        no         swing trajectory
swing, tau >= e    contact      EARLY touch-down: the plan's touch-down is moved    yes        hold (contact)
                                to now (latched until the planned touch-down)
stance (just       no contact   LATE touch-down: the foot keeps coming down         no         touch-down pose,
touched down)                   (planned pose, then lowered at ``descend_speed``                then lower
                                down to ``max_extra_depth``) until contact is seen
stance (was        no contact   LOST contact (foot lifted / slipping): left out     no         hold the
confirmed)                      of the QP, its pose held                                        planned pose
=================  ===========  ==================================================  =========  ===========

``tau`` is the swing phase (t - t_liftoff) / T and ``e`` is ``early_touchdown_phase`` (default 0.5:
contact in the second half of the swing is a touch-down, in the first half it is the foot still
leaving the ground). After an early touch-down the foot stays a contact for the rest of its planned
swing, even if the contact flickers (the latch), and the plan continues on its own clock: the ZMP plan
is not re-timed (the lead's walking controller may re-plan on this event; :attr:`SupportState.events`
reports it). Measured contact may be debounced by the caller (e.g. a force threshold with hysteresis).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from locoqp.vocabulary import Side

from .footsteps import FootstepPlan


class FootMode(str, enum.Enum):
    STANCE = "stance"  # in the QP
    SWING = "swing"  # following the swing trajectory
    LIFTING = "lifting"  # planned swing, contact still measured early in the swing: swing trajectory, not in QP
    EARLY_TOUCHDOWN = "early_touchdown"  # measured contact late in the swing: in the QP
    LATE_TOUCHDOWN = "late_touchdown"  # planned contact not yet measured: keep coming down, not in QP
    LOST_CONTACT = "lost_contact"  # planned stance, confirmed before, contact lost: not in QP


IN_QP = (FootMode.STANCE, FootMode.EARLY_TOUCHDOWN)


@dataclass
class SupportState:
    """Result of :meth:`SupportTracker.update`."""

    t_s: float
    modes: dict  # Side -> FootMode
    active: tuple  # sides in the QP, ("left", "right") order
    events: list = field(default_factory=list)  # strings: "early_touchdown:left", "late_touchdown:right", ...

    def in_qp(self, side) -> bool:
        return Side(side) in self.active


def active_contacts(planned: dict, measured: dict) -> tuple:
    """Stateless rule: the sides with planned *and* measured contact ({side: bool}, "left"/"right" or Side keys)."""
    return tuple(s for s in (Side.LEFT, Side.RIGHT) if _get(planned, s) and _get(measured, s))


def _get(d: dict, side: Side) -> bool:
    return bool(d[side] if side in d else d[side.value])


_UNKNOWN = object()  # SupportTracker.update: the step in flight is looked up in the plan


class SupportTracker:
    """Stateful support logic over a :class:`FootstepPlan` (see the module doc). Call :meth:`update` once per tick."""

    def __init__(self, plan: FootstepPlan, early_touchdown_phase: float = 0.5):
        if not 0.0 < early_touchdown_phase <= 1.0:
            raise ValueError(f"SupportTracker: early_touchdown_phase must be in (0, 1], got {early_touchdown_phase}")
        self.plan = plan
        self.early_touchdown_phase = float(early_touchdown_phase)
        self._early = {Side.LEFT: None, Side.RIGHT: None}  # index of the step touched down early
        self._confirmed = {Side.LEFT: True, Side.RIGHT: True}  # stance confirmed since the last touch-down
        self._late_since = {Side.LEFT: None, Side.RIGHT: None}  # plan time the late touch-down began
        self._last_mode = {Side.LEFT: FootMode.STANCE, Side.RIGHT: FootMode.STANCE}

    def reset(self, plan: FootstepPlan | None = None) -> None:
        self.__init__(plan if plan is not None else self.plan, self.early_touchdown_phase)

    def late_since(self, side) -> float | None:
        """Plan time at which the current late touch-down of ``side`` began (None if not late)."""
        return self._late_since[Side(side)]

    def update(self, t_s: float, measured_contact: dict, step_in_flight=_UNKNOWN) -> SupportState:
        """Modes and QP contacts at plan time t_s given measured contact {side: bool} ("left"/"right" or Side keys).

        step_in_flight: ``plan.step_in_flight(t_s)`` when the caller has it already (a Footstep or None)."""
        meas = {Side.LEFT: _get(measured_contact, Side.LEFT), Side.RIGHT: _get(measured_contact, Side.RIGHT)}
        step = self.plan.step_in_flight(t_s) if step_in_flight is _UNKNOWN else step_in_flight
        modes, events = {}, []
        for side in (Side.LEFT, Side.RIGHT):
            swinging = step is not None and step.side is side
            if swinging:
                self._confirmed[side] = False
                self._late_since[side] = None
                tau = (t_s - step.t_liftoff_s) / step.swing_duration_s
                if self._early[side] == step.index:
                    mode = FootMode.EARLY_TOUCHDOWN  # latched
                elif meas[side] and tau >= self.early_touchdown_phase:
                    self._early[side] = step.index
                    mode = FootMode.EARLY_TOUCHDOWN
                    events.append(f"early_touchdown:{side.value}")
                elif meas[side]:
                    mode = FootMode.LIFTING
                else:
                    mode = FootMode.SWING
            else:
                if meas[side]:
                    mode = FootMode.STANCE
                    self._confirmed[side] = True
                    if self._late_since[side] is not None:
                        events.append(f"touchdown_after_late:{side.value}")
                    self._late_since[side] = None
                elif self._last_mode[side] == FootMode.EARLY_TOUCHDOWN:
                    # planned touch-down reached after an early one: it was confirmed then
                    mode = FootMode.LOST_CONTACT
                    self._confirmed[side] = True
                elif self._confirmed[side]:
                    mode = FootMode.LOST_CONTACT
                else:
                    mode = FootMode.LATE_TOUCHDOWN
                    if self._late_since[side] is None:
                        self._late_since[side] = t_s
                        events.append(f"late_touchdown:{side.value}")
            if mode != self._last_mode[side] and mode == FootMode.LOST_CONTACT:
                events.append(f"lost_contact:{side.value}")
            modes[side] = mode
            self._last_mode[side] = mode
        # in the QP: plan (effective, with early touch-downs) and measurement agree
        active = tuple(s for s in (Side.LEFT, Side.RIGHT) if modes[s] in IN_QP and meas[s])
        return SupportState(t_s, modes, active, events)


def late_touchdown_target(p_touchdown, t_s: float, t_late_since_s: float, descend_speed_mps: float = 0.1,
                          max_extra_depth_m: float = 0.05):
    """Sole target during a late touch-down: the planned touch-down position lowered at
    ``descend_speed_mps`` since ``t_late_since_s``, by at most ``max_extra_depth_m`` (then held).
    Returns (position (3,), velocity (3,), acceleration (3,)) in the world frame."""
    p = np.array(p_touchdown, dtype=float)
    depth = descend_speed_mps * max(0.0, t_s - t_late_since_s)
    v = np.zeros(3)
    if depth < max_extra_depth_m:
        v[2] = -descend_speed_mps
    p[2] -= min(depth, max_extra_depth_m)
    return p, v, np.zeros(3)
