"""Feasibility of a scenario: a *certified* path with clearance ``>= d_c`` inside the grid.

:func:`feasible` and :func:`feasible_path` are a sufficient condition: ``True`` means such a
path exists (:func:`feasible_path` returns one); ``False`` means none was found on the grid.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage
from skimage.graph import MCP_Geometric

from .._shared.types import BoolArray, FloatArray
from .._shared.validate import finite
from ..core.environment import OccupancyGrid
from ..core.geometry import as_path
from ..errors import InputError

logger = logging.getLogger(__name__)

__all__ = ["feasible", "feasible_path"]

# =========================================================================================
# feasibility: a certified path with clearance >= d_c
# =========================================================================================
def _free_cells(grid: OccupancyGrid, d_c: float) -> BoolArray:
    """Cells whose centre is free configuration space for the certificate.

    A cell is free when the distance from its centre to the nearest obstacle cell centre is
    at least ``d_c + res * sqrt(2) / 2``. Why that bound: two 8-connected neighbouring
    centres are at most ``res * sqrt(2)`` apart, so every point of the segment joining them
    lies within ``res * sqrt(2) / 2`` of one of the two endpoints; clearance is 1-Lipschitz
    (a distance function), so the point's clearance is at least the endpoint's minus
    ``res * sqrt(2) / 2``, i.e. at least ``d_c``. A polyline through neighbouring free
    centres therefore keeps clearance ``d_c`` everywhere, not only at its vertices.
    """
    obstacle = grid.values > 0
    if not obstacle.any():
        return np.ones(grid.shape, dtype=bool)
    # exact Euclidean distance (metres) from every cell centre to the nearest obstacle centre
    dist = ndimage.distance_transform_edt(~obstacle, sampling=grid.resolution)
    free: BoolArray = dist >= d_c + grid.resolution * math.sqrt(2.0) / 2.0
    return free


def _anchors(
    grid: OccupancyGrid, free: BoolArray, point: FloatArray, d_c: float, k: int = 16
) -> list[tuple[int, int]]:
    """Free cells among the ``k`` nearest to ``point`` joined to it by a straight segment
    that keeps clearance ``d_c`` (checked exactly), nearest first."""
    ii, jj = np.nonzero(free)
    if len(ii) == 0:
        return []
    centres = grid.origin + (np.column_stack((jj, ii)) + 0.5) * grid.resolution
    d = np.hypot(*(centres - point).T)
    k = min(k, len(d))
    near = np.argpartition(d, k - 1)[:k]
    near = near[np.lexsort((near, d[near]))]  # by distance, ties by index: deterministic
    out = []
    for n in near:
        if grid.polyline_clearance(np.vstack((point, centres[n]))) >= d_c:
            out.append((int(ii[n]), int(jj[n])))
    return out


def _endpoints(start: ArrayLike, goal: ArrayLike, d_c: float) -> tuple[FloatArray, FloatArray]:
    pts = []
    for value, name in ((start, "start"), (goal, "goal")):
        try:
            p = np.array(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"{name}: expected (x, y), got {value!r}") from None
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise InputError(f"{name}: expected two finite numbers (x, y), got {value!r}")
        pts.append(p)
    if finite(d_c, "d_c") <= 0:
        raise InputError(f"d_c: must be > 0, got {d_c!r}")
    return pts[0], pts[1]


def _certify(
    grid: OccupancyGrid, start: ArrayLike, goal: ArrayLike, d_c: float, *, route: bool
) -> tuple[bool, FloatArray | None]:
    a, b = _endpoints(start, goal, d_c)
    if min(grid.clearance(np.vstack((a, b)))) < d_c:
        return False, None
    if grid.polyline_clearance(np.vstack((a, b))) >= d_c:
        return True, as_path(np.vstack((a, b)), min_points=1)
    free = _free_cells(grid, d_c)
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
    sa, sb = _anchors(grid, free, a, d_c), _anchors(grid, free, b, d_c)
    pairs = [(p, q) for p in sa for q in sb if labels[p] == labels[q]]
    if not pairs:
        return False, None
    if not route:
        return True, None
    p, q = pairs[0]
    costs = np.where(labels == labels[p], 1.0, np.inf)
    mcp = MCP_Geometric(costs, fully_connected=True)
    mcp.find_costs([p], [q])
    cells = np.array(mcp.traceback(q), dtype=np.float64)
    # drop interior cells on straight runs: the merged segment is the union of the unit steps
    step = np.diff(cells, axis=0)
    turn = np.any(step[1:] != step[:-1], axis=1)
    keep = np.concatenate(([True], turn, [True]))
    centres = grid.origin + (cells[keep][:, ::-1] + 0.5) * grid.resolution
    path = as_path(np.vstack((a, centres, b)), min_points=1)
    clr = grid.polyline_clearance(path)
    if clr < d_c:  # cannot happen by the bound above; never certify what does not hold
        logger.warning("feasible_path: certificate failed (clearance %g < %g)", clr, d_c)
        return False, None
    return True, path


def feasible(grid: OccupancyGrid, start: ArrayLike, goal: ArrayLike, d_c: float) -> bool:
    """Is a path with clearance ``>= d_c`` from ``start`` to ``goal`` certified to exist?

    A sufficient condition (``True`` is a certificate, ``False`` is "none found"): the free
    cells are the centres with distance ``>= d_c + res sqrt(2) / 2`` to every obstacle
    centre (see :func:`_free_cells` for why a polyline through 8-connected free centres then
    keeps clearance ``d_c``); start and goal must join a free cell by a straight segment that
    keeps clearance ``d_c``, and those cells must share an 8-connected component
    (``scipy.ndimage.label``). A straight start-goal segment that keeps the margin is
    accepted directly. An endpoint closer than ``d_c`` to an obstacle is never feasible.

    Examples
    --------
    >>> v = np.zeros((10, 10)); v[:, 5] = 1  # a wall across the map
    >>> g = OccupancyGrid(v, resolution=0.5)
    >>> feasible(g, (1.0, 2.5), (4.0, 2.5), 0.3)
    False
    >>> feasible(g, (1.0, 2.5), (1.0, 4.5), 0.3)
    True
    """
    ok, _ = _certify(grid, start, goal, d_c, route=False)
    return ok


def feasible_path(
    grid: OccupancyGrid, start: ArrayLike, goal: ArrayLike, d_c: float
) -> FloatArray | None:
    """The certified path of :func:`feasible`, float64 ``(N, 2)``, or ``None``.

    It runs ``start``, a chain of 8-connected free cell centres (the cheapest route of
    ``skimage.graph.MCP_Geometric`` within the component, straight runs merged), ``goal``;
    its exact clearance (``grid.polyline_clearance``) is checked to be ``>= d_c``.

    Examples
    --------
    >>> v = np.zeros((10, 10)); v[2:10, 5] = 1  # a wall with a gap at the bottom
    >>> g = OccupancyGrid(v, resolution=0.5)
    >>> p = feasible_path(g, (1.0, 4.0), (4.0, 4.0), 0.3)
    >>> bool(g.polyline_clearance(p) >= 0.3), p[0].tolist(), p[-1].tolist()
    (True, [1.0, 4.0], [4.0, 4.0])
    """
    _, path = _certify(grid, start, goal, d_c, route=True)
    return path


