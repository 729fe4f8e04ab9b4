"""Validators of user-given numbers and points, one place for the checks and their messages.

Each returns the value as a Python number (:func:`xy_points`: a float64 array) or raises
:class:`~rvp_pymunk.errors.InputError` (:func:`positive_option`:
:class:`argparse.ArgumentTypeError`, for an ``argparse`` ``type=``) whose message starts
with the name of the value, e.g. ``"resolution: must be finite, got nan"``."""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..errors import InputError
from .types import FloatArray

__all__ = ["SEED_MAX", "finite", "integer", "integer_option", "nonnegative", "number_option",
           "plain_number_text", "positive", "positive_option", "seed", "xy_points"]

SEED_MAX = 2**63 - 1
"""The largest seed: seeds are integers in ``[0, 2**63 - 1]`` (they are stored as int64)."""


def finite(value: object, name: str) -> float:
    """``value`` as a finite float; numeric strings (``"0.25"``, ``"1e3"``) are accepted.

    Examples
    --------
    >>> finite("1e3", "x")
    1000.0
    >>> finite(True, "x")
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: x: expected a number, got True
    """
    if isinstance(value, bool):
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {value!r}")
    return v


def _real(value: object, name: str) -> float:
    """``value`` as a float (maybe not finite); strings and bools are refused."""
    if isinstance(value, bool | np.bool_ | str | bytes):
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None


def positive(value: object, name: str) -> float:
    """``value`` as a positive finite float; strings and bools are refused.

    Examples
    --------
    >>> positive(0.5, "resolution")
    0.5
    >>> positive(0, "resolution")
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: resolution: must be a positive finite number, got 0
    """
    v = _real(value, name)
    if not math.isfinite(v) or v <= 0:
        raise InputError(f"{name}: must be a positive finite number, got {value!r}")
    return v


def nonnegative(value: object, name: str) -> float:
    """``value`` as a finite float ``>= 0``; strings and bools are refused.

    Examples
    --------
    >>> nonnegative(0, "padding")
    0.0
    >>> nonnegative("1", "padding")
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: padding: expected a number, got '1'
    """
    v = _real(value, name)
    if not math.isfinite(v) or v < 0:
        raise InputError(f"{name}: must be a finite number >= 0, got {value!r}")
    return v


def integer(value: object, name: str, *, low: int = 0, high: int | None = None) -> int:
    """``value`` as an int ``>= low`` (and ``<= high``); bools, floats and strings are refused.

    Examples
    --------
    >>> integer(3, "n", low=1)
    3
    >>> integer(-1, "index")
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: index: expected an integer >= 0, got -1
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise InputError(f"{name}: expected an integer >= {low}, got {value!r}")
    if high is not None and value > high:
        raise InputError(f"{name}: expected an integer <= {high:,}, got {value!r}")
    return int(value)


def seed(value: object, name: str = "seed") -> int:
    """``value`` as a seed: an int in ``[0, SEED_MAX]`` (``2**63 - 1``, an int64); the one
    rule for every seed of the package (``rvp dataset``, ``rvp bench``, ``scenario()``).

    Examples
    --------
    >>> seed(2026)
    2026
    >>> seed(2**63)
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: seed: expected an integer in [0, 2**63 - 1], got 9223372036854775808
    """
    if (isinstance(value, bool) or not isinstance(value, int | np.integer)
            or not 0 <= value <= SEED_MAX):
        raise InputError(f"{name}: expected an integer in [0, 2**63 - 1], got {value!r}")
    return int(value)


def xy_points(value: object, name: str, *, min_points: int = 0) -> FloatArray:
    """``value`` as a new float64 ``(N, 2)`` array of finite points, at least
    ``min_points`` of them; booleans and complex numbers are refused, and any other shape
    (no silent reshape: an ``(N, 3)`` array is not ``(3N / 2, 2)`` points).

    Examples
    --------
    >>> xy_points([[0, 1], [2, 3]], "path").tolist()
    [[0.0, 1.0], [2.0, 3.0]]
    >>> xy_points([[0, 1, 2]], "path")
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: path: expected shape (N, 2), got (1, 3)
    >>> xy_points([[0, 1], [float("nan"), 0]], "path")
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: path: point 1 has a NaN or infinite coordinate
    """
    try:
        raw = np.asarray(value, dtype=object) if not isinstance(value, np.ndarray) else value
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: not an array of numbers ({exc})") from None
    if raw.dtype == bool or (raw.dtype == object and any(
            isinstance(v, bool | np.bool_) for v in np.ravel(raw))):
        raise InputError(f"{name}: expected numbers, got booleans")
    if np.iscomplexobj(raw):
        raise InputError(f"{name}: expected real numbers, got complex ones")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: not an array of numbers ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name}: expected shape (N, 2), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise InputError(f"{name}: point {bad} has a NaN or infinite coordinate")
    if len(arr) < min_points:
        raise InputError(f"{name}: need at least {min_points} point"
                         f"{'s' if min_points > 1 else ''}, got {len(arr)}")
    return arr


def plain_number_text(text: str) -> bool:
    """Whether ``text`` is ASCII without digit separators: Python's ``float`` and ``int``
    also read ``"0_3"`` (as 3) and non-ASCII digits, which would misread a number without a
    word (an option, a CSV field)."""
    return text.isascii() and "_" not in text


def _decimal(text: str, what: str) -> str:
    """``text``, if :func:`plain_number_text`, else the option's error."""
    if not plain_number_text(text):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return text


def number_option(text: str) -> float:
    """An ``argparse`` ``type=`` for a number given on the command line (its range is
    checked where it is used).

    Examples
    --------
    >>> number_option("0.3"), number_option("1e3")
    (0.3, 1000.0)
    >>> number_option("0_3")
    Traceback (most recent call last):
    ...
    argparse.ArgumentTypeError: expected a number, got '0_3'
    """
    try:
        return float(_decimal(text, "a number"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def integer_option(text: str) -> int:
    """An ``argparse`` ``type=`` for an integer given on the command line, in decimal ASCII
    (its range is checked where it is used)."""
    try:
        return int(_decimal(text, "an integer"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def positive_option(text: str) -> float:
    """An ``argparse`` ``type=`` for a positive finite number given on the command line."""
    v = number_option(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v
