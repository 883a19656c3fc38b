"""Time-scaling profiles of the swing foot and the toe-off, over the phase tau in [0, 1] (scalars or arrays).

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5      minimum jerk: s, s', s'' = 0, 0, 0 at 0 and 1, 0, 0 at 1
    b(tau) = 64 tau^3 (1 - tau)^3               bump: b = b' = b'' = 0 at both ends, b(1/2) = 1

``*_d1`` and ``*_d2`` are the first and second derivatives with respect to tau.
"""

from __future__ import annotations


def min_jerk(x):
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5."""
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


def min_jerk_d1(x):
    """s'(tau) = 30 tau^2 (1 - tau)^2."""
    return 30.0 * x * x * (1.0 - x) * (1.0 - x)


def min_jerk_d2(x):
    """s''(tau) = 60 tau (1 - tau) (1 - 2 tau)."""
    return 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)


def bump(x):
    """b(tau) = 64 tau^3 (1 - tau)^3."""
    y = x * (1.0 - x)
    return 64.0 * y * y * y


def bump_d1(x):
    """b'(tau) = 192 tau^2 (1 - tau)^2 (1 - 2 tau)."""
    y = x * (1.0 - x)
    return 192.0 * y * y * (1.0 - 2.0 * x)


def bump_d2(x):
    """b''(tau) = 384 tau (1 - tau) (1 - 2 tau)^2 - 384 tau^2 (1 - tau)^2."""
    y = x * (1.0 - x)
    return 384.0 * y * (1.0 - 2.0 * x) ** 2 - 384.0 * y * y
