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


def verify(path: ArrayLike, grid: OccupancyGrid, safety_margin: float) -> tuple[bool, float]:
    """Independent dense collision check of a path: ``(verified, min clearance)``.

    The polyline is densified to a spacing of at most ``res / 10`` and the distance from
    every point to the nearest obstacle cell centre (``values > 0``; centres from the grid
    convention of ``docs/design.md``, in a :class:`scipy.spatial.cKDTree` built here) is taken.
    ``verified`` iff that minimum is ``>= safety_margin - 1e-9``. None of the planner's own
    checks is used. Sampling can miss at most ``res / 20`` of clearance between samples;
    the exact polyline clearance is recorded beside it.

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
        The densified path keeps the margin.
    clearance : float
        Its minimum clearance [m] (``inf`` on an empty grid).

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
    d, _ = cKDTree(centres).query(dense_samples(p, res / 10.0))
    clr = float(np.min(d))
    return bool(clr >= safety_margin - 1e-9), clr


