"""The benchmark's own collision check, written apart from the planner's code on purpose.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from .._shared.types import FloatArray
from ..core.environment import OccupancyGrid

__all__ = ["dense_samples", "verify"]


def dense_samples(path: FloatArray, spacing: float) -> FloatArray:
    """Vertices plus evenly interpolated points, no two neighbours more than ``spacing``
    apart (written here, apart from the planner's code, on purpose)."""
    if len(path) < 2:
        return path.copy()
    seg = path[1:] - path[:-1]
    pieces = np.maximum(1, np.ceil(np.sqrt((seg**2).sum(axis=1)) / spacing)).astype(np.int64)
    which = np.repeat(np.arange(len(seg)), pieces)
    t = (np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)) / pieces[which]
    out = path[which] + t[:, None] * seg[which]
    return np.vstack((out, path[-1:]))


def _segment_distance(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Exact distance from each segment ``a[k] b[k]`` to the point ``c[k]`` (written here,
    apart from the planner's geometry, on purpose)."""
    ab = b - a
    ll = (ab**2).sum(axis=1)
    t = np.clip(((c - a) * ab).sum(axis=1) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
    out: FloatArray = np.hypot(*(a + t[:, None] * ab - c).T)
    return out


def verify(path: ArrayLike, grid: OccupancyGrid, safety_margin: float) -> tuple[bool, float]:
    """Independent exact collision check of a path: ``(verified, min clearance)``.

    The exact minimum distance from the polyline (its segments, not only sampled points) to
    the nearest obstacle cell centre (``values > 0``; centres from the grid convention of
    ``docs/design.md``, in a :class:`scipy.spatial.cKDTree` built here) is taken: the path is
    densified to pieces of at most ``res / 10``, each piece's midpoint distance bounds the
    minimum, and the pieces that can reach below that bound are measured exactly to every
    centre near them. ``verified`` iff that minimum is ``>= safety_margin - 1e-9``. None of
    the planner's own checks is used (``grid.polyline_clearance``, the planner's, is
    recorded beside it as a cross-check).

    Parameters
    ----------
    path : array_like, shape (M, 2)
        The local path [m].
    grid : OccupancyGrid
        The sensed environment.
    safety_margin : float
        ``d_c`` [m].

    Returns
    -------
    verified : bool
        The path keeps the margin.
    clearance : float
        Its exact minimum clearance [m] (``inf`` on an empty grid).

    Examples
    --------
    >>> g = OccupancyGrid([[0, 0, 0], [0, 1, 0], [0, 0, 0]], resolution=1.0)
    >>> verify([[0.0, 0.5], [3.0, 0.5]], g, 0.9)
    (True, 1.0)
    >>> verify([[0.0, 1.5], [3.0, 1.5]], g, 0.5)
    (False, 0.0)
    """
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    i, j = np.nonzero(np.asarray(grid.values) > 0)
    if len(i) == 0:
        return True, math.inf
    res = float(grid.resolution)
    centres = np.asarray(grid.origin, dtype=np.float64) + (np.column_stack((j, i)) + 0.5) * res
    tree = cKDTree(centres)
    pts = dense_samples(p, res / 10.0)
    if len(pts) < 2:
        d, _ = tree.query(pts)
        clr = float(np.min(d))
        return bool(clr >= safety_margin - 1e-9), clr
    a, b = pts[:-1], pts[1:]
    mid = 0.5 * (a + b)
    half = 0.5 * np.hypot(*(b - a).T)
    dmid, _ = tree.query(mid)
    ub = float(np.min(dmid))  # a midpoint lies on its piece: the minimum is at most this
    # a piece is no closer than dmid - half to any centre: only those below ub can hold the
    # minimum, and the centres that can are within ub + half of its midpoint
    near = np.flatnonzero(dmid - half <= ub + 1e-9 * max(1.0, ub))
    lists = tree.query_ball_point(mid[near], ub + half[near] + 1e-9 * max(1.0, ub))
    seg = np.repeat(near, [len(x) for x in lists])
    idx = np.fromiter((c for x in lists for c in x), dtype=np.int64, count=len(seg))
    d = _segment_distance(a[seg], b[seg], centres[idx])
    clr = min(ub, float(d.min())) if len(d) else ub
    return bool(clr >= safety_margin - 1e-9), clr
