"""Point clouds in CSV or ``.npy`` rasterised into a grid: :func:`read_point_cloud`.
"""

from __future__ import annotations

import contextlib
import math
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._shared.types import FloatArray
from .._shared.validate import plain_number_text
from ..core.environment import OccupancyGrid
from ..errors import InputError
from .mapfile import MAX_CLOUD_BYTES, PathArg, fail, number, origin_xy, read_text

__all__ = ["read_point_cloud", "read_xy_csv"]

def _float(field: str) -> float:
    """float(), of plain decimal text only (``"1_5"`` is not 15: :func:`plain_number_text`)."""
    if not plain_number_text(field):
        raise ValueError(field)
    return float(field)


def _parses(field: str) -> bool:
    try:
        float(field)
    except ValueError:
        return False
    return True


_NUMBER_START = re.compile(r"[+-]?\.?\d")
_WORD = re.compile(r"[A-Za-z_]{2}")


def _is_header(fields: list[str]) -> bool:
    """Whether a first line of ``fields`` is a header: its first field is no number, and
    some field is a name: it does not begin like a number (``x``, ``scan``) or holds two
    letters in a row (``1st_x``, ``2d_x``). A typo in a number (``1.o``, ``1.0m``, ``0x1``)
    is none, so a broken first row is an error, not a dropped obstacle."""
    return not _parses(fields[0]) and any(
        _NUMBER_START.match(f) is None or _WORD.search(f) is not None for f in fields)


def read_xy_csv(p: Path) -> FloatArray:
    """Points of a text file, ``(N, 2)`` or ``(N, 3)`` float64: one ``x, y[, weight]`` a line,
    separated by commas or whitespace, an optional header line first (:func:`_is_header`:
    ``x,y`` or ``1st_x,1st_y``, not ``1.0,2.o`` or ``1.o,2.o``), ``#`` comments and blank
    lines skipped. Every problem is an ``InputError`` naming the file and the line."""
    rows: list[list[float]] = []
    ncols = 0
    seen_line = False
    for lineno, raw in enumerate(read_text(p, MAX_CLOUD_BYTES).split("\n"), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f.strip() for f in line.split(",")] if "," in line else line.split()
        try:
            nums = [_float(f) for f in fields]
        except ValueError:
            # the first line may be a header such as "x,y,weight"; a typo in a first data
            # row ("1.0,2.o") is no header: dropping it would lose an obstacle
            if not seen_line and _is_header(fields):
                seen_line = True
                continue
            hint = " (separate the fields by commas or whitespace, not ';')" if ";" in line else ""
            raise fail(p, f"not a number in {line[:60]!r}{hint}", lineno) from None
        seen_line = True
        if len(nums) not in (2, 3):
            raise fail(p, f"expected 2 or 3 columns (x, y[, weight]), got {len(nums)}", lineno)
        if ncols and len(nums) != ncols:
            raise fail(p, f"expected {ncols} columns like the first row, got {len(nums)}", lineno)
        ncols = len(nums)
        if not all(math.isfinite(v) for v in nums):
            raise fail(p, f"NaN or infinite value in {line[:60]!r}", lineno)
        if ncols == 3 and nums[2] < 0:
            raise fail(p, f"negative weight {nums[2]!r}", lineno)
        rows.append(nums)
    if not rows:
        return np.zeros((0, 2), dtype=np.float64)
    return np.array(rows, dtype=np.float64)


def _load_npy(p: Path) -> FloatArray:
    if not p.exists():
        raise fail(p, "file not found")
    try:
        arr = np.load(p, allow_pickle=False)
    except Exception as exc:  # numpy raises ValueError, OSError, EOFError, ... for bad files
        raise fail(p, f"cannot read .npy file ({type(exc).__name__}: {exc})") from None
    if not isinstance(arr, np.ndarray):
        with contextlib.suppress(Exception):
            arr.close()
        raise fail(p, "expected a single .npy array, got an archive")
    if arr.dtype.kind not in "biuf":
        raise fail(p, f"expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise fail(p, f"expected an array of shape (N, 2) or (N, 3), got {arr.shape}")
    data = arr.astype(np.float64)
    bad = np.nonzero(~np.all(np.isfinite(data), axis=1))[0]
    if len(bad):
        raise fail(p, f"NaN or infinite value in row {int(bad[0])}")
    if data.shape[1] == 3 and np.any(data[:, 2] < 0):
        raise fail(p, f"negative weight in row {int(np.nonzero(data[:, 2] < 0)[0][0])}")
    return data


def read_point_cloud(
    path: PathArg,
    *,
    resolution: float,
    origin: Sequence[float] | None = None,
    shape: tuple[int, int] | None = None,
    padding: float = 0.0,
) -> OccupancyGrid:
    """Read a point cloud and rasterise it with :meth:`OccupancyGrid.from_points`.

    Parameters
    ----------
    path : str or os.PathLike
        ``.npy``: an array ``(N, 2)`` or ``(N, 3)``. Anything else is text: one point a line,
        ``x, y[, weight]`` separated by commas or whitespace, an optional header line first
        (``x,y`` or ``1st_x,1st_y``; a first row ``1.0,2.o`` or ``1.o,2.o`` is an error),
        ``#`` comments and blank lines skipped.
    resolution : float
        Cell size, metres.
    origin, shape, padding
        As :meth:`OccupancyGrid.from_points`: without ``origin``/``shape`` the grid covers the
        points plus ``padding`` metres. A cell holds the largest weight of its points (1 when
        the file has no weight column).

    Returns
    -------
    OccupancyGrid

    Raises
    ------
    InputError
        Missing file, a non-number, NaN or infinity, wrong column count, a negative weight, a
        text file without a data row (unless ``origin`` and ``shape`` are given); the
        message names the file and the line (or row).
    """
    p = Path(path)
    res = number(resolution, "resolution", p)
    pad = number(padding, "padding", p)
    org = None if origin is None else origin_xy(origin, p)
    shp: tuple[int, int] | None = None
    if shape is not None:
        try:
            hw = tuple(int(s) for s in shape)
        except (TypeError, ValueError):
            raise fail(p, f"shape: expected (rows, columns), got {shape!r}") from None
        if len(hw) != 2 or min(hw) < 1:
            raise fail(p, f"shape: expected two positive integers, got {shape!r}")
        shp = (hw[0], hw[1])
    npy = p.suffix.lower() == ".npy"
    data = _load_npy(p) if npy else read_xy_csv(p)
    if len(data) == 0 and not npy and (org is None or shp is None):
        raise fail(p, "no x, y rows that parse (x, y[, weight] a line, separated by commas or "
                      "whitespace): an empty cloud needs an explicit origin and shape")
    weights = data[:, 2] if data.shape[1] == 3 else None
    try:
        return OccupancyGrid.from_points(
            data[:, :2], res, weights=weights, origin=org, shape=shp, padding=pad
        )
    except InputError as exc:
        raise fail(p, str(exc)) from None


