"""A global planner for the stale map: shortest path with clearance, smoothed.

The route is a minimum-cost path over the grid (scikit-image's ``MCP_Geometric``, see
:func:`rvp_pymunk.route.clearance_route`) with a strong penalty on cells closer than the
wanted clearance, then shortened greedily: from each kept vertex, jump to the farthest
later vertex whose straight segment keeps the clearance (exact check). The result is a
polyline of few vertices, resampled at ``spacing``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from ..errors import InputError
from .environment import OccupancyGrid
from .geometry import arc_length, as_path, resample
from .route import clearance_route

__all__ = ["global_plan", "shortcut"]



def shortcut(route: FloatArray, grid: OccupancyGrid, clearance: float) -> FloatArray:
    """Drop vertices of ``route`` while every straight jump keeps ``clearance``."""
    out = [0]
    i = 0
    n = len(route)
    while i < n - 1:
        lo, hi = i + 1, n - 1
        # the farthest j with a clear segment (binary search on a monotone guess, then
        # step back until clear: a clear jump to j does not imply one to j - 1 in general)
        j = hi
        while j > lo and grid.polyline_clearance(route[[i, j]]) < clearance:
            j = lo + (j - lo) // 2 if j - lo > 8 else j - 1
        out.append(j)
        i = j
    return route[out]


def global_plan(
    grid: OccupancyGrid,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    clearance: float,
    spacing: float | None = None,
) -> FloatArray:
    """Shortest path with ``clearance`` [m] from ``start`` to ``goal`` on ``grid``.

    Returns a polyline ``(N, 2)`` with exact endpoints, evenly resampled at ``spacing``
    (default: the grid resolution). Where no route keeps the clearance, the cheapest one
    is returned (it passes closer than asked); check it with :func:`~rvp_pymunk.collision`.

    Examples
    --------
    >>> import numpy as np
    >>> v = np.zeros((50, 50)); v[10:40, 24:26] = 1          # a wall in the middle
    >>> g = OccupancyGrid(v, 0.2)
    >>> p = global_plan(g, (1.0, 5.0), (9.0, 5.0), clearance=0.3)
    >>> bool(g.polyline_clearance(p) >= 0.3)
    True
    """
    ends: Any = [start, goal]
    se = as_path(ends, name="start/goal")
    if clearance <= 0 or not np.isfinite(clearance):
        raise InputError(f"clearance: must be a positive number, got {clearance!r}")
    route = clearance_route(grid, se[0], se[1], clearance)
    short = shortcut(route, grid, clearance)
    step = spacing if spacing is not None else grid.resolution
    n = max(2, int(np.ceil(arc_length(short)[-1] / step)) + 1)
    return resample(short, n)
