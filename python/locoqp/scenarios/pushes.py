"""Pushes at the torso: their directions, the ``--push DIR:IMPULSE@TIME`` text form, the `Push` they make.

A push is a constant horizontal force at the robot's torso (its ``[links] torso``, else the root link)
for ``PUSH_DURATION_S`` = 0.1 s, of magnitude impulse_Ns / 0.1 s. Its direction is the direction the
force points in, ``direction_deg`` from +x towards +y in W (0: pushed towards +x, 90: towards +y). The
four named directions are the side the push comes FROM, as a person pushing from there would:
front = pushed towards -x (180 deg), back = towards +x (0 deg), left = towards -y (270 deg),
right = towards +y (90 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from locoqp.errors import LocoqpInputError
from locoqp.simulation.disturbances import Push

PUSH_DURATION_S = 0.1
NAMED_DIRECTIONS_DEG = {"front": 180.0, "back": 0.0, "left": 270.0, "right": 90.0}
PUSH_FORMAT = "DIR:IMPULSE@TIME (DIR front, back, left, right or degrees; IMPULSE N s > 0; TIME s >= 0)"


class PushSpecError(LocoqpInputError):
    """A push that cannot be applied (the message names what was expected)."""


@dataclass(frozen=True)
class PushSpec:
    """A push: towards ``direction_deg`` (W, from +x towards +y), ``impulse_Ns`` over 0.1 s, from ``time_s``.
    ``label``: the direction as given (a name or the angle)."""

    direction_deg: float
    impulse_Ns: float
    time_s: float
    label: str = ""

    def __post_init__(self):
        for name in ("direction_deg", "impulse_Ns", "time_s"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                raise PushSpecError(f"push {name}: expected a finite number, got {x!r}")
        if not self.impulse_Ns > 0:
            raise PushSpecError(f"push impulse_Ns: expected > 0 N s, got {self.impulse_Ns!r}")
        if not self.time_s >= 0:
            raise PushSpecError(f"push time_s: expected >= 0 s, got {self.time_s!r}")

    @classmethod
    def named(cls, direction: str, impulse_Ns: float, time_s: float) -> "PushSpec":
        """A push from a named side (front, back, left, right)."""
        if direction not in NAMED_DIRECTIONS_DEG:
            raise PushSpecError(f"push direction: expected one of {', '.join(NAMED_DIRECTIONS_DEG)} or degrees, "
                                f"got {direction!r}")
        return cls(NAMED_DIRECTIONS_DEG[direction], float(impulse_Ns), float(time_s), direction)

    @property
    def u_W(self) -> np.ndarray:
        """Unit force direction (3,) in W."""
        a = math.radians(self.direction_deg)
        return np.array([math.cos(a), math.sin(a), 0.0])

    def disturbance(self, robot) -> Push:
        """The plant's `Push` at the robot's torso."""
        force = self.u_W * (self.impulse_Ns / PUSH_DURATION_S)
        return Push(force_N=tuple(float(f) for f in force), body=robot.links.get("torso", robot.root_link),
                    start_s=self.time_s, duration_s=PUSH_DURATION_S)

    def describe(self) -> str:
        return f"push {self.label or f'{self.direction_deg:g} deg'} {self.impulse_Ns:g} N s at {self.time_s:g} s"


def parse_push(text: str) -> PushSpec:
    """``DIR:IMPULSE@TIME`` -> PushSpec; PushSpecError (one line, naming the expected form) otherwise."""
    head, sep, time_text = str(text).partition("@")
    direction, sep2, impulse_text = head.partition(":")
    if not sep or not sep2 or not direction:
        raise PushSpecError(f"expected {PUSH_FORMAT}, got {text!r}")
    try:
        impulse, time_s = float(impulse_text), float(time_text)
    except ValueError:
        raise PushSpecError(f"expected {PUSH_FORMAT}, got {text!r}") from None
    if not (math.isfinite(impulse) and impulse > 0):
        raise PushSpecError(f"IMPULSE must be a finite number of N s > 0, got {impulse_text!r} in {text!r}")
    if not (math.isfinite(time_s) and time_s >= 0):
        raise PushSpecError(f"TIME must be a finite number of s >= 0, got {time_text!r} in {text!r}")
    name = direction.strip().lower()
    if name in NAMED_DIRECTIONS_DEG:
        return PushSpec.named(name, impulse, time_s)
    try:
        angle = float(name)
    except ValueError:
        raise PushSpecError(f"DIR must be front, back, left, right or an angle in degrees, got {direction!r} "
                            f"in {text!r}") from None
    if not math.isfinite(angle):
        raise PushSpecError(f"DIR must be a finite angle in degrees, got {direction!r} in {text!r}")
    return PushSpec(angle, impulse, time_s, f"{angle:g} deg")
