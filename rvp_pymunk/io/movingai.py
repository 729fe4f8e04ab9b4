"""Moving AI benchmark ``.map`` grids: :func:`read_movingai`.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..core.environment import MAX_CELLS, OccupancyGrid
from .mapfile import PathArg, fail, make_grid, number, origin_xy, read_text

__all__ = ["read_movingai"]

log = logging.getLogger(__name__)

_MOVINGAI_FREE = b".GS"
_MOVINGAI_BLOCKED = b"@OTW"


def read_movingai(
    path: PathArg, *, resolution: float, origin: Sequence[float] = (0.0, 0.0)
) -> OccupancyGrid:
    """Read a Moving AI benchmark ``.map`` grid.

    The header is ``type octile``, ``height H``, ``width W`` and ``map`` on their own lines
    (``height`` and ``width`` in either order; a missing ``type`` line is accepted and
    logged at INFO, as some distributed copies lack it), then ``H`` rows of ``W`` characters, the
    first row at the top of the map. ``.``, ``G`` and ``S`` (swamp) are free; ``@``, ``O``,
    ``T`` (trees) and ``W`` (water) are blocked, weight 1. Any other character is an error.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.map`` file.
    resolution : float
        Metres per cell (the file has none).
    origin : (float, float), default (0, 0)
        World position of the lower-left corner of the map.

    Returns
    -------
    OccupancyGrid
        ``H x W``, row 0 = the last row of the file.

    Raises
    ------
    InputError
        Bad header, wrong row count or length, unknown character; the message names the file
        and the line.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "tiny.map"
    ...     _ = f.write_text("type octile\\nheight 2\\nwidth 3\\nmap\\n@..\\n..T\\n")
    ...     g = read_movingai(f, resolution=1.0)
    >>> g.values.tolist()
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    """
    p = Path(path)
    org = origin_xy(origin, p)
    res = number(resolution, "resolution", p)
    lines = [ln.rstrip("\r") for ln in read_text(p).split("\n")]

    header: dict[str, tuple[int, str]] = {}
    n = 0
    while True:
        if n >= len(lines):
            raise fail(p, "header: file ends before the 'map' line")
        words = lines[n].split()
        n += 1
        if not words:
            continue
        key = words[0].lower()
        if key == "map" and len(words) == 1:
            break
        if key not in ("type", "height", "width") or len(words) != 2:
            raise fail(
                p,
                f"header: expected 'type octile', 'height H', 'width W' or 'map', "
                f"got {lines[n - 1].strip()[:40]!r}",
                n,
            )
        if key in header:
            raise fail(p, f"header: duplicate '{key}' line (first on line {header[key][0]})", n)
        header[key] = (n, words[1])
    if "type" not in header:
        # a known variant in circulation (copies of the benchmark maps without the first
        # line, such as the shipped lak503d.map): octile is the only type there is
        log.info("%s: no 'type octile' header line; reading it as octile", os.fspath(p))
    elif header["type"][1].lower() != "octile":
        raise fail(
            p,
            f"header: unsupported map type {header['type'][1]!r} (expected octile)",
            header["type"][0],
        )
    dims: dict[str, int] = {}
    for key in ("height", "width"):
        if key not in header:
            raise fail(p, f"header: missing '{key}' line before 'map'", n)
        line, text = header[key]
        if not re.fullmatch(r"[0-9]+", text) or int(text) < 1:  # ASCII (\d takes any digit)
            raise fail(p, f"header: {key} must be a positive integer, got {text!r}", line)
        dims[key] = int(text)
    h, w = dims["height"], dims["width"]
    if h * w > MAX_CELLS:
        raise fail(p, f"header: {h} x {w} cells, too large (at most {MAX_CELLS:.0e})")
    first_row_line = n + 1

    rows = [ln.rstrip() for ln in lines[n:]]
    while rows and not rows[-1]:
        rows.pop()
    for r, row in enumerate(rows[:h]):  # first: a blank or short line is not "extra data"
        if len(row) != w:
            raise fail(
                p, f"map row {r} has {len(row)} characters, expected width {w}", first_row_line + r
            )
    if len(rows) < h:
        raise fail(
            p, f"expected {h} map rows after the 'map' line, found {len(rows)} (truncated file?)"
        )
    if len(rows) > h:
        raise fail(p, f"extra data after the {h} map rows", first_row_line + h)
    try:
        grid = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(h, w)
    except UnicodeEncodeError as exc:
        r, col = divmod(exc.start, w)
        raise fail(
            p, f"column {col + 1}: non-ASCII character {rows[r][col]!r}", first_row_line + r
        ) from None
    blocked = np.isin(grid, np.frombuffer(_MOVINGAI_BLOCKED, dtype=np.uint8))
    free = np.isin(grid, np.frombuffer(_MOVINGAI_FREE, dtype=np.uint8))
    bad = np.argwhere(~(blocked | free))
    if len(bad):
        r, col = (int(x) for x in bad[0])
        raise fail(
            p,
            f"column {col + 1}: unknown terrain character {chr(grid[r, col])!r} "
            "(expected one of . G S @ O T W)",
            first_row_line + r,
        )
    values = np.ascontiguousarray(blocked[::-1], dtype=np.float64)
    return make_grid(values, res, org, p)


