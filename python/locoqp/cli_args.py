"""Checks of the command line's values, each a small reusable function.

Every check either returns the parsed value or raises ``UsageError`` with one line that names the
flag and what was expected; ``locoqp.cli`` prints that line and exits with code 2. The value parsers
(``finite_float``, ``positive_int``, ...) are factories for argparse's ``type=``; argparse prefixes their
message with ``argument FLAG:``. The output checks (``check_output_file``, ``check_output_folder``) and
``check_display`` run after parsing, before any model is built or any tick simulated, so a bad output
path never costs a run.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

# The push scenario's bisection searches impulses up to this bound (``standing.largest_recovered_impulse``);
# the largest pushes recovered are about a third of it (README). Larger impulses only test the simulator.
MAX_IMPULSE_NS = 200.0


class UsageError(Exception):
    """A bad invocation: reported in one line, exit code 2."""


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def finite_float(*, low: float | None = None, high: float | None = None, low_open: bool = True):
    """argparse type: a finite float in (low, high] (or [low, high] when ``low_open`` is False)."""

    def parse(text: str) -> float:
        value = _number(text)
        below = low is not None and (value <= low if low_open else value < low)
        if below or (high is not None and value > high):
            lo = "-inf" if low is None else f"{low:g}"
            hi = "inf" if high is None else f"{high:g}"
            bracket = "(" if low_open else "["
            raise argparse.ArgumentTypeError(f"expected a number in {bracket}{lo}, {hi}], got {text!r}")
        return value

    return parse


def positive_float(high: float | None = None):
    """argparse type: a finite float > 0 (and <= high if given)."""
    return finite_float(low=0.0, high=high)


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def int_at_least(low: int, high: int | None = None):
    """argparse type: an integer >= low (and <= high if given)."""

    def parse(text: str) -> int:
        value = _integer(text)
        if value < low or (high is not None and value > high):
            bound = f">= {low}" if high is None else f"in [{low}, {high}]"
            raise argparse.ArgumentTypeError(f"expected an integer {bound}, got {text!r}")
        return value

    return parse


def positive_int(high: int | None = None):
    """argparse type: an integer >= 1 (and <= high if given)."""
    return int_at_least(1, high)


def nonnegative_int():
    """argparse type: an integer >= 0 (random seeds)."""
    return int_at_least(0)


def impulse_Ns():
    """argparse type: a push impulse in (0, MAX_IMPULSE_NS] N s."""
    return positive_float(high=MAX_IMPULSE_NS)


def goal_pose():
    """argparse type: X,Y,YAW (m, m, rad), three finite numbers."""

    def parse(text: str) -> tuple[float, float, float]:
        parts = text.split(",")
        if len(parts) != 3:
            raise argparse.ArgumentTypeError(f"expected X,Y,YAW (metres, metres, radians), got {text!r}")
        try:
            return tuple(_number(p) for p in parts)
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(f"expected three finite numbers X,Y,YAW, got {text!r}") from None

    return parse


def _make_folder(folder: Path, flag: str) -> None:
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"{flag}: {str(folder)!r} is a file, expected a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{flag}: cannot create the folder {str(folder)!r}: {exc.strerror}") from None


def check_output_file(path: str, flag: str, suffix: str) -> Path:
    """An output file the run will write: name ends in ``suffix``, not a folder, its folder exists (created
    if needed) and the file can be opened for writing. A file created by the check is removed again."""
    p = Path(path)
    if not path or not path.endswith(suffix):
        raise UsageError(f"{flag} expects a {suffix} file name, got {path!r}")
    if p.is_dir():
        raise UsageError(f"{flag}: {path!r} is a folder, expected a {suffix} file name")
    _make_folder(p.parent, flag)
    existed = p.exists()
    try:
        with open(p, "ab"):
            pass
    except OSError as exc:
        raise UsageError(f"{flag}: cannot write {path!r}: {exc.strerror}") from None
    if not existed:
        p.unlink()
    return p


def check_output_folder(path: str, flag: str) -> Path:
    """An output folder the run will write files into: created if needed, and writable."""
    if not path:
        raise UsageError(f"{flag} expects a folder name, got {path!r}")
    p = Path(path)
    _make_folder(p, flag)
    try:
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as exc:
        raise UsageError(f"{flag}: cannot write into {path!r}: {exc.strerror}") from None
    return p


def check_input_file(path: str, flag: str, what: str) -> Path:
    """An input file the command reads: it exists and is a file."""
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"{flag}: no such file {path!r} (expected {what})")
    return p


def check_npz_file(path: str, flag: str, what: str) -> Path:
    """An input file the command reads with ``numpy.load``: a file, and a NumPy .npz archive without pickled
    objects (an empty, truncated or foreign file gets one line naming the flag, not numpy's exception)."""
    p = check_input_file(path, flag, what)
    try:
        data = np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise UsageError(f"{flag}: {path!r} is not a NumPy .npz archive (expected {what}): {exc}") from None
    if not isinstance(data, np.lib.npyio.NpzFile):  # a plain .npy array
        raise UsageError(f"{flag}: {path!r} holds one array, not a NumPy .npz archive (expected {what})")
    data.close()
    return p


def check_display(flag: str) -> None:
    """A flag that opens a window (MuJoCo's viewer) needs a display."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise UsageError(f"{flag} needs a display (DISPLAY or WAYLAND_DISPLAY is unset); use --video FILE.mp4 "
                            f"to record the run offscreen instead")

