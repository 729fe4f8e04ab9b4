"""A clearance-respecting grid route: the planner's rescue, and a global planner.

A minimum-cost path over the grid's cell centres (scikit-image's ``MCP_Geometric``, an
8-connected Dijkstra with geometric step lengths), where the cost of a cell is

    1 + w_dev * (e / d_c)^2 + w_clr * max(0, (d_need - clearance) / res)^2 (+ 10^6 if clearance < d_c),

``e`` being the cross-track error to a reference path (zero weight without one) and
``d_need = d_c + res`` the clearance wanted for the route's cells. Cells that are closer
than the margin are very expensive, not forbidden, so a route always exists between two
cells of the grid; whether it is safe is for the caller to check.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from skimage.graph import MCP_Geometric

from .._shared.types import FloatArray
from ..errors import InputError
from .environment import MAX_CELLS, OccupancyGrid
from .geometry import densify

__all__ = ["RouteMaps", "clearance_map", "clearance_route", "widest_route"]



def clearance_map(grid: OccupancyGrid) -> FloatArray:
    """Distance from each cell centre to the nearest obstacle cell centre [m] (inf if none)."""
    occ = grid.values > 0
    if not np.any(occ):
        return np.full(grid.shape, np.inf)
    d: FloatArray = ndimage.distance_transform_edt(~occ) * grid.resolution
    return d


def _distance_to(grid: OccupancyGrid, polyline: FloatArray) -> FloatArray:
    """Distance from each cell centre to the polyline, to within half a cell [m]."""
    pts = densify(polyline, 0.5 * grid.resolution)
    h, w = grid.shape
    j = np.floor((pts[:, 0] - grid.origin[0]) / grid.resolution).astype(np.intp)
    i = np.floor((pts[:, 1] - grid.origin[1]) / grid.resolution).astype(np.intp)
    ok = (i >= 0) & (i < h) & (j >= 0) & (j < w)
    on = np.zeros((h, w), dtype=bool)
    on[i[ok], j[ok]] = True
    if not on.any():
        return np.zeros((h, w))
    d: FloatArray = ndimage.distance_transform_edt(~on) * grid.resolution
    return d


def _cell(grid: OccupancyGrid, p: FloatArray) -> tuple[int, int]:
    h, w = grid.shape
    j = int(np.clip(np.floor((p[0] - grid.origin[0]) / grid.resolution), 0, w - 1))
    i = int(np.clip(np.floor((p[1] - grid.origin[1]) / grid.resolution), 0, h - 1))
    return i, j


class RouteMaps:
    """What every route between one ``start`` and ``goal`` on one grid shares: the grid
    grown to contain both endpoints (the outside is free), its clearance map, and the
    distance map of a reference path (made on first use). The rescue routes twice with
    other weights; the distance transforms are made once."""

    def __init__(self, grid: OccupancyGrid, start: FloatArray, goal: FloatArray,
                 safety_margin: float) -> None:
        res = grid.resolution
        # grow the grid so that start, goal and a margin around them are inside
        lo = np.minimum(np.minimum(start, goal) - 2 * safety_margin, grid.origin)
        hi = np.maximum(
            np.maximum(start, goal) + 2 * safety_margin,
            grid.origin + np.array(grid.shape[::-1]) * res,
        )
        cells = np.ceil((hi - lo) / res) + 1.0  # (an overestimate of the grown grid's)
        if not float(cells[0]) * float(cells[1]) <= MAX_CELLS:
            raise InputError(
                f"start/goal: a route from {start.tolist()} to {goal.tolist()} on this "
                f"{res:g} m grid needs it grown to {float(cells[0]) * float(cells[1]):.3g} "
                f"cells (at most {MAX_CELLS:.0e}): a point far outside the map (a unit or "
                "frame mistake?)")
        pad_lo = np.ceil((grid.origin - lo) / res).astype(int)
        pad_hi = np.ceil((hi - (grid.origin + np.array(grid.shape[::-1]) * res)) / res
                         ).astype(int)
        values = np.pad(grid.values, ((pad_lo[1], pad_hi[1]), (pad_lo[0], pad_hi[0])))
        self.key = (grid, start.tobytes(), goal.tobytes(), safety_margin)
        self.box = (np.minimum(start, goal), np.maximum(start, goal))
        self.big = OccupancyGrid(values, res, grid.origin - pad_lo * res)
        self.clr = clearance_map(self.big)
        self._dist: tuple[bytes, FloatArray] | None = None

    def distance_to(self, reference: FloatArray) -> FloatArray:
        """:func:`_distance_to` of ``reference`` on the grown grid (kept for the next)."""
        key = np.ascontiguousarray(reference, dtype=np.float64).tobytes()
        if self._dist is None or self._dist[0] != key:
            self._dist = (key, _distance_to(self.big, reference))
        return self._dist[1]

    def serves(self, grid: OccupancyGrid, start: FloatArray, goal: FloatArray,
               safety_margin: float) -> bool:
        """Whether these maps serve a route from ``start`` to ``goal``: made for them, or
        for a box that holds both (one set of maps for every leg of a route), on ``grid``
        with ``safety_margin``."""
        if self.key[0] is not grid or self.key[3] != safety_margin:
            return False
        if self.key[1:3] == (start.tobytes(), goal.tobytes()):
            return True
        lo, hi = self.box
        return bool(np.all(lo <= np.minimum(start, goal)) and np.all(np.maximum(start, goal) <= hi))


def clearance_route(
    grid: OccupancyGrid,
    start: FloatArray,
    goal: FloatArray,
    safety_margin: float,
    *,
    reference: FloatArray | None = None,
    deviation_weight: float = 0.5,
    clearance_weight: float = 1e3,
    clearance_wanted: float | None = None,
    maps: RouteMaps | None = None,
) -> FloatArray:
    """Route from ``start`` to ``goal`` through cell centres, ``(N, 2)``, exact endpoints.

    ``clearance_wanted`` is ``d_need`` [m], ``safety_margin + res`` by default. The grid is
    extended to contain both endpoints (the outside is free). ``maps``: the
    :class:`RouteMaps` of these ``grid, start, goal, safety_margin`` (or of a box holding
    both), shared between routes.
    """
    res = grid.resolution
    if maps is None or not maps.serves(grid, start, goal, safety_margin):
        maps = RouteMaps(grid, start, goal, safety_margin)
    big, clr = maps.big, maps.clr
    need = safety_margin + res if clearance_wanted is None else clearance_wanted
    short = np.maximum(0.0, (need - clr) / res)
    cost = 1.0 + clearance_weight * short**2
    # a cell closer than the margin itself cannot be on a safe path: a wall of cost that a
    # route crosses only where nothing else connects (next to a start or goal that sits
    # close to an obstacle, say), never to save a detour
    cost[clr < safety_margin] += 1e6
    if reference is not None and deviation_weight > 0:
        e = maps.distance_to(reference)
        cost += deviation_weight * (e / safety_margin) ** 2
    return _cheapest(cost, big, start, goal)


def _cheapest(cost: FloatArray, big: OccupancyGrid, start: FloatArray, goal: FloatArray
              ) -> FloatArray:
    """The minimum-cost 8-connected route over ``cost`` (on the cells of ``big``) from the
    cell of ``start`` to that of ``goal``, through cell centres, with the exact endpoints."""
    mcp = MCP_Geometric(cost, fully_connected=True)
    s, g = _cell(big, start), _cell(big, goal)
    mcp.find_costs([s], [g])
    cells = np.array(mcp.traceback(g), dtype=np.float64)
    pts = big.origin + (cells[:, ::-1] + 0.5) * big.resolution
    return np.vstack((start, pts[1:-1], goal)) if len(pts) > 2 else np.vstack((start, goal))


def widest_route(grid: OccupancyGrid, start: FloatArray, goal: FloatArray
                 ) -> tuple[FloatArray, float]:
    """The route from ``start`` to ``goal`` through cell centres whose least clearance at
    them (``grid.clearance``: to the sensed points themselves, or squares, as every safety
    check measures) is the largest any such route has, and that clearance [m]: the
    bottleneck between them. Among those routes, the shortest (8-connected). The grid is
    extended as :func:`clearance_route` does. The clearance is the cells': the segments
    between them can pass closer (a diagonal step past a square's corner, between two
    returns), so a caller measures the polyline itself.

    The bottleneck is found by bisection over the clearance values: the largest ``c`` for
    which the cells of clearance ``>= c`` connect the start's cell to the goal's.

    Examples
    --------
    >>> v = np.zeros((30, 60)); v[:, 29:31] = 1; v[14:16, 29:31] = 0   # a wall, a 0.4 m gap
    >>> route, c = widest_route(OccupancyGrid(v, 0.2), np.array([1.0, 3.0]),
    ...                         np.array([11.0, 3.0]))
    >>> at_wall = route[np.abs(route[:, 0] - 6.0) < 0.2]
    >>> round(c, 3), bool(len(at_wall) and np.all(np.abs(at_wall[:, 1] - 3.0) < 0.2))
    (0.2, True)
    """
    maps = RouteMaps(grid, start, goal, 0.0)
    big = maps.big
    if grid.sensed == "centres":
        clr = maps.clr  # the distances between cell centres already
    else:
        h, w = big.shape
        jj, ii = np.meshgrid(np.arange(w), np.arange(h))
        centres = big.origin + (np.column_stack((jj.ravel(), ii.ravel())) + 0.5) * big.resolution
        clr = grid.clearance(centres).reshape(h, w)
    s, g = _cell(big, start), _cell(big, goal)
    if np.isinf(clr).all():
        best = float("inf")
        allowed = np.ones(clr.shape, dtype=bool)
    else:
        top = min(clr[s], clr[g])
        values = np.unique(clr[clr <= top])
        eight = np.ones((3, 3), dtype=bool)

        def connected(c: float) -> bool:
            labels, _ = ndimage.label(clr >= c, structure=eight)
            return bool(labels[s] != 0 and labels[s] == labels[g])

        lo, hi = 0, len(values) - 1  # values[lo] always connects (the least of them)
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if connected(float(values[mid])):
                lo = mid
            else:
                hi = mid - 1
        best = float(values[lo])
        allowed = clr >= best
    return _cheapest(np.where(allowed, 1.0, 1e9), big, start, goal), best
