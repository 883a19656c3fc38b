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
in the QP          no contact   a BOUNCE: contact lost for less than                yes        as before
                   (briefly)    ``lost_contact_delay_s`` (default 10 ms)
=================  ===========  ==================================================  =========  ===========

The bounce rule: a foot that was in the QP stays in it (and in its mode) while its measured contact has
been lost for less than ``lost_contact_delay_s``. With stiff contacts a sole on uneven ground rests on
three of its corners and rocks over the diagonal when the centre of pressure crosses it: the impact of the
fourth corner unloads the foot for a tick or two. Taking that for a lost contact drops the stance foot from
the QP for those ticks, which can throw the robot (Atlas on the rough-ground walk over terrain seeds 0-7:
5 of 8 walk without the delay, 6 of 8 with it; the rocking itself remains, see the walking benchmark).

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

from .footsteps import FootstepPlan, Side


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

    def __init__(self, plan: FootstepPlan, early_touchdown_phase: float = 0.5, lost_contact_delay_s: float = 0.01):
        if not 0.0 < early_touchdown_phase <= 1.0:
            raise ValueError(f"SupportTracker: early_touchdown_phase must be in (0, 1], got {early_touchdown_phase}")
        if not (lost_contact_delay_s >= 0.0 and np.isfinite(lost_contact_delay_s)):
            raise ValueError(f"SupportTracker: lost_contact_delay_s must be finite and >= 0, got {lost_contact_delay_s}")
        self.plan = plan
        self.early_touchdown_phase = float(early_touchdown_phase)
        self.lost_contact_delay_s = float(lost_contact_delay_s)
        self._in_qp = {Side.LEFT: True, Side.RIGHT: True}  # in the QP at the last update
        self._loss_since = {Side.LEFT: None, Side.RIGHT: None}  # plan time a QP foot's measured contact was lost
        self._early = {Side.LEFT: None, Side.RIGHT: None}  # index of the step touched down early
        self._confirmed = {Side.LEFT: True, Side.RIGHT: True}  # stance confirmed since the last touch-down
        self._late_since = {Side.LEFT: None, Side.RIGHT: None}  # plan time the late touch-down began
        self._last_mode = {Side.LEFT: FootMode.STANCE, Side.RIGHT: FootMode.STANCE}

    def reset(self, plan: FootstepPlan | None = None) -> None:
        self.__init__(plan if plan is not None else self.plan, self.early_touchdown_phase, self.lost_contact_delay_s)

    def late_since(self, side) -> float | None:
        """Plan time at which the current late touch-down of ``side`` began (None if not late)."""
        return self._late_since[Side(side)]

    def update(self, t_s: float, measured_contact: dict, step_in_flight=_UNKNOWN) -> SupportState:
        """Modes and QP contacts at plan time t_s given measured contact {side: bool} ("left"/"right" or Side keys).

        step_in_flight: ``plan.step_in_flight(t_s)`` when the caller has it already (a Footstep or None)."""
        meas = {Side.LEFT: _get(measured_contact, Side.LEFT), Side.RIGHT: _get(measured_contact, Side.RIGHT)}
        step = self.plan.step_in_flight(t_s) if step_in_flight is _UNKNOWN else step_in_flight
        modes, events = {}, []
        bouncing = set()
        for side in (Side.LEFT, Side.RIGHT):  # the bounce rule: a QP foot whose contact was lost just now
            if meas[side] or not self._in_qp[side]:
                self._loss_since[side] = None
                continue
            if self._loss_since[side] is None:
                self._loss_since[side] = t_s
            if t_s - self._loss_since[side] < self.lost_contact_delay_s:
                bouncing.add(side)
        for side in (Side.LEFT, Side.RIGHT):
            if side in bouncing and not (step is not None and step.side is side and self._early[side] != step.index):
                modes[side] = self._last_mode[side]  # stays as it was (STANCE or EARLY_TOUCHDOWN), in the QP
                continue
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
        # in the QP: plan (effective, with early touch-downs) and measurement agree (or a bounce)
        active = tuple(s for s in (Side.LEFT, Side.RIGHT) if modes[s] in IN_QP and (meas[s] or s in bouncing))
        for side in (Side.LEFT, Side.RIGHT):
            self._in_qp[side] = side in active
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
