"""What every map reader shares: error messages that name the file (and line), reading the
file, the ``unknown`` policy and the checks of numbers and origins.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from numbers import Real
from pathlib import Path

import numpy as np

from .._shared.files import read_capped
from .._shared.types import FloatArray
from .._shared.validate import finite
from ..core.environment import MAX_CELLS, OccupancyGrid
from ..errors import InputError

__all__ = [
    "PathArg",
    "Unknown",
    "fail",
    "floats",
    "make_grid",
    "number",
    "origin_xy",
    "read_bytes",
    "read_text",
    "unknown_weight",
]

PathArg = str | os.PathLike[str]
Unknown = str | float


def fail(source: PathArg, what: str, line: int | None = None) -> InputError:
    where = f"{os.fspath(source)}, line {line}" if line is not None else os.fspath(source)
    return InputError(f"{where}: {what}")


MAX_CLOUD_BYTES = 1 << 32
"""Largest point-cloud text read [bytes] (4 GiB): a cloud's size is its number of points, not
of cells (:func:`~rvp_pymunk.io.pointcloud.read_xy_csv`)."""
MAX_TEXT_BYTES = MAX_CELLS + (1 << 24)
"""Largest map text read [bytes]: a Moving AI map of :data:`MAX_CELLS` characters with its
line ends and header (a ROS YAML is far smaller); a larger file, or an endless one such as
``/dev/zero``, is refused before it fills the memory."""


def read_bytes(path: Path, what: str = "file", limit: int | None = None) -> bytes:
    """The file's bytes, at most ``limit`` (default :data:`MAX_TEXT_BYTES`)."""
    limit = MAX_TEXT_BYTES if limit is None else limit
    try:
        data = read_capped(path, limit)
        if data is None:
            raise fail(path, f"{what} larger than {limit:,} bytes, the most read (a map "
                             f"of {MAX_CELLS:.0e} cells, or a point cloud of 4 GiB)")
        return data
    except FileNotFoundError:
        raise fail(path, f"{what} not found") from None
    except IsADirectoryError:
        raise fail(path, f"{what} is a directory") from None
    except OSError as exc:
        raise fail(path, f"cannot read {what} ({exc.strerror or exc})") from None


def read_text(path: Path, limit: int | None = None) -> str:
    """The file as text, at most ``limit`` bytes (default :data:`MAX_TEXT_BYTES`)."""
    data = read_bytes(path, limit=limit)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise fail(path, f"not a text file (byte {exc.start}: {exc.reason})", line) from None


def unknown_weight(unknown: object, source: PathArg) -> float:
    if isinstance(unknown, bool | np.bool_):
        pass  # True/False are no weights
    elif isinstance(unknown, str):
        if unknown.lower() == "occupied":
            return 1.0
        if unknown.lower() == "free":
            return 0.0
    elif isinstance(unknown, Real | np.floating | np.integer):
        w = float(unknown)
        if math.isfinite(w) and 0.0 <= w <= 1.0:
            return w
    raise fail(
        source, f"unknown: expected 'occupied', 'free' or a weight in [0, 1], got {unknown!r}"
    )


def number(value: object, name: str, source: PathArg, line: int | None = None) -> float:
    """``value`` as a finite float (numeric text accepted), or an error naming the file."""
    try:
        return finite(value, name)
    except InputError as exc:
        raise fail(source, str(exc), line) from None


def floats(values: object) -> list[float]:
    """The items of ``values`` as floats; ``TypeError`` or ``ValueError`` unless it is a
    sequence of numbers (a string is none: not its characters, one by one)."""
    if isinstance(values, str | bytes):
        raise TypeError(values)
    return [float(v) for v in values]  # type: ignore[attr-defined]


def origin_xy(origin: object, source: PathArg) -> tuple[float, float]:
    try:
        vals = floats(origin)
    except (TypeError, ValueError):
        raise fail(source, f"origin: expected (x, y), got {origin!r}") from None
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
        raise fail(source, f"origin: expected two finite numbers (x, y), got {origin!r}")
    return vals[0], vals[1]


def make_grid(
    values: FloatArray, resolution: float, origin: Sequence[float], source: PathArg
) -> OccupancyGrid:
    try:
        return OccupancyGrid(values, resolution=resolution, origin=origin)
    except InputError as exc:
        raise fail(source, str(exc)) from None


