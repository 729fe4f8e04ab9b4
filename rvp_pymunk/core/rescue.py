"""The rescue, our departure from the paper: a new start when the string cannot succeed.

RVP cannot change the side of an obstacle the string passes. Where a thin wall crosses the
path, the field pushes the masses *along* the string, and further iterations only push the
rest of the path out. When Algorithm 2 ends unsafe (or a pass leaves the string inside an
obstacle, or an iteration makes no progress), the planner lays the string along a
clearance-respecting grid route (:func:`rvp_pymunk.core.route.clearance_route`, which also
stays near the global path) and runs the iterations again from there. The route itself is
the answer when the string cannot improve it.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from skimage.graph import MCP_Geometric

from .._shared.types import BoolArray, FloatArray
from .environment import OccupancyGrid
from .geometry import densify, point_segment_distance, point_to_polyline_distance
from .problem import Problem, evenly
from .route import RouteMaps, _cell, clearance_route
from .spline import fit_resample

__all__ = [
    "GUIDE_SMOOTHING",
    "MAX_VIAS",
    "TIGHT_DEVIATION_WEIGHT",
    "Guide",
    "rescue_guide",
    "skips_path",
    "tight_route",
    "via_points",
]

GUIDE_SMOOTHING = (0.5, 0.1, 0.0)
"""Spline smoothing tried on the route's staircase of cell centres, most first."""
TIGHT_DEVIATION_WEIGHT = 20.0
"""Deviation weight of :func:`tight_route` (the guide's route uses the default 0.5)."""


@dataclass(frozen=True)
class Guide:
    """The path the rescue restarts the string from."""

    path: FloatArray
    curvature: FloatArray
    safe: bool
    """Whether ``path`` itself keeps the margin (sampled check): then it is an answer."""
    make_anchor: Callable[[], FloatArray] = field(repr=False, compare=False)

    @functools.cached_property
    def anchor(self) -> FloatArray:
        """A route on the same side of the obstacles that hugs the global path
        (:func:`tight_route`): the tightening phase ties the rescued string's anchors to it.
        Routed on first use (a plan whose deadline leaves no time to tighten never needs
        it: a third of the rescue's time), then kept."""
        return self.make_anchor()


MAX_VIAS = 32
"""A global path that needs more via points than this (it reverses every few margins, after
its jitter below the margin is smoothed away) gets no rescue: each via is a leg to route."""


def _simplified(path: FloatArray, tolerance: float) -> list[int]:
    """The vertices of ``path`` that Douglas-Peucker keeps at ``tolerance`` [m]: the first,
    the last, and the corners; wiggles within the tolerance go."""
    keep = [0, len(path) - 1]
    todo = [(0, len(path) - 1)]
    while todo:
        i, j = todo.pop()
        if j <= i + 1:
            continue
        d = point_segment_distance(path[i + 1:j], path[i], path[j])
        k = int(np.argmax(d))
        if d[k] > tolerance:
            keep.append(i + 1 + k)
            todo += [(i, i + 1 + k), (i + 1 + k, j)]
    return sorted(keep)


def via_points(prob: Problem, *, blocked: bool = False) -> list[int]:
    """The vertices of the global path, in order, that a route must pass: one wherever the
    path heads more than a right angle away from its heading at the last one (out and
    back, a loop, a U-turn around a block), if it keeps the margin there. A route between
    the ends alone would cut such a path short: from the start straight to a goal beside
    it. A path that turns less (the usual stale plan) has none and is routed end to end.
    The headings are those of the path simplified to the margin (Douglas-Peucker), so that
    jitter below it makes no via. ``blocked``: also the vias closer than the margin to an
    obstacle (a route cannot pass them where they are).

    >>> from rvp_pymunk.core.environment import OccupancyGrid
    >>> from rvp_pymunk.core.params import Params
    >>> grid = OccupancyGrid(np.zeros((10, 10)), 1.0)
    >>> via_points(Problem([[1, 1], [8, 1], [8, 2], [1, 2]], grid, Params()))
    [2]
    """
    vias = _turns(prob)
    return vias if blocked else _keeping_margin(prob, vias)


def _turns(prob: Problem) -> list[int]:
    """Every via of :func:`via_points`, those inside the margin too."""
    gp = prob.global_path
    corners = _simplified(gp, prob.params.safety_margin)
    seg = np.diff(gp[corners], axis=0)
    heading = np.arctan2(seg[:, 1], seg[:, 0])  # of the segment leaving each corner
    vias: list[int] = []
    ref = heading[0]
    for k in range(1, len(heading)):
        if abs(math.remainder(float(heading[k] - ref), 2 * math.pi)) > math.pi / 2 + 1e-9:
            vias.append(corners[k])  # the path now heads back against where it headed
            ref = heading[k]
    return vias


def _keeping_margin(prob: Problem, vias: list[int]) -> list[int]:
    """Those of ``vias`` that keep the margin."""
    if not vias:
        return vias
    clear = prob.grid.clearance(prob.global_path[vias]) >= prob.params.safety_margin
    return [k for k, ok in zip(vias, clear, strict=True) if ok]


def skips_path(route: FloatArray, prob: Problem) -> bool:
    """Whether ``route`` leaves out part of the global path: some point of the path is
    farther from the route than twice the farthest the route strays from the path, plus
    the margin both sides. A detour around an obstacle strays about as far as the path
    points it passes by; a shortcut along the path itself (out and back: start and goal
    side by side) strays little and leaves the far end of the path far behind."""
    d_c, res = prob.params.safety_margin, prob.grid.resolution
    gp = densify(prob.global_path, res)
    far = float(point_to_polyline_distance(gp, route).max())
    stray = float(point_to_polyline_distance(densify(route, res), prob.global_path).max())
    return far > 2.0 * stray + 2.0 * d_c


_Leg = tuple[FloatArray, FloatArray, FloatArray]


def _legs(prob: Problem, vias: list[int], at: dict[int, FloatArray] | None = None
          ) -> list[_Leg]:
    """``(start, goal, reference)`` of each leg between the ends and ``vias``: the whole
    global path when there is none, else the leg's own part of it (the route of a loop's
    last side would hug its first). ``at``: where a route passes a via other than at the
    via itself (a via inside the margin: the nearest point clear of it)."""
    gp = prob.global_path
    cuts = [0, *vias, len(gp) - 1]
    pos = {} if at is None else at
    legs = [(pos.get(i, gp[i]), pos.get(j, gp[j]), gp if not vias else gp[i:j + 1])
            for i, j in itertools.pairwise(cuts)]
    return [leg for leg in legs if not np.array_equal(leg[0], leg[1])]


def _nearest_clear(maps: RouteMaps, points: FloatArray, clearance: float,
                   path: FloatArray | None = None, vias: list[int] | None = None
                   ) -> FloatArray | None:
    """For each of ``points``, the nearest cell centre of ``maps``' grid whose clearance is
    at least ``clearance`` (to within half a cell), ``(K, 2)``; None if no cell has it.

    With the global ``path`` and the index of each point on it (``vias``), the nearest such
    cell on the point's own side (:func:`_own_side`): the straight-line nearest one may lie
    beyond a thin wall, and the route to it then goes round the wall through the next room.
    Where no cell of that clearance is on the point's side, the straight-line nearest."""
    big = maps.big
    far = maps.clr < clearance
    if far.all():  # the transform has no target: its indices would be -1, off the grid
        return None
    _, (ii, jj) = ndimage.distance_transform_edt(far, return_indices=True)
    at = [_cell(big, q) for q in points]  # each point's cell, as the routes index them
    cells = np.array([(jj[c], ii[c]) for c in at], dtype=np.float64).reshape(-1, 2)
    if path is not None and vias is not None:
        for n, (q, k) in enumerate(zip(points, vias, strict=True)):
            side = _own_side(big, path, k, q)
            if side is None or side[ii[at[n]], jj[at[n]]]:
                continue  # nothing to measure the side from, or the nearest is on it
            ok = side & ~far
            if ok.any():  # the nearest to the point's cell of those, first in row order
                gi, gj = np.nonzero(ok)
                best = int(np.argmin((gi - at[n][0]) ** 2 + (gj - at[n][1]) ** 2))
                cells[n] = (gj[best], gi[best])
    out: FloatArray = big.origin + (cells + 0.5) * big.resolution
    return out


OCTILE_STRETCH = math.sqrt(4.0 - 2.0 * math.sqrt(2.0))
"""The most an 8-connected grid distance exceeds the straight line (1.082, at 22.5 deg)."""


def _own_side(big: OccupancyGrid, path: FloatArray, k: int, q: FloatArray
              ) -> BoolArray | None:
    """The cells on the side of an obstacle where vertex ``k`` of ``path`` (at ``q``) is:
    those reached from where the path is, through cells that are not occupied, no farther
    than the straight way through ``q`` (times :data:`OCTILE_STRETCH`, plus a cell). The
    path is at the vertex's cell if that is free, else where it was last before the vertex
    and first after it (it entered and left the obstacle that covers the vertex there): a
    vertex inside a wall is on the side the path came from, not on the wall's nearer face.
    Boolean, the shape of ``big``; None when the path is nowhere free."""
    free = big.values <= 0
    res = big.resolution
    seeds = [_cell(big, q)] if free[_cell(big, q)] else [
        c for c in (_first_free(big, free, part) for part in (path[k::-1], path[k:]))
        if c is not None]
    if not seeds:
        return None
    h, w = big.shape
    gi, gj = np.mgrid[0:h, 0:w]
    qc = (q - big.origin) / res - 0.5  # the vertex in cell units, centres at integers
    to_q = np.hypot(gj - qc[0], gi - qc[1])
    cost = np.where(free, 1.0, np.inf)
    side = np.zeros((h, w), dtype=bool)
    for s in seeds:
        reach, _ = MCP_Geometric(cost, fully_connected=True).find_costs([s])
        straight = math.hypot(s[1] - qc[0], s[0] - qc[1]) + to_q
        side |= reach <= OCTILE_STRETCH * straight + 1.0
    return side


def _first_free(big: OccupancyGrid, free: BoolArray, part: FloatArray
                ) -> tuple[int, int] | None:
    """The first free cell of ``big`` that the polyline ``part`` passes, if any."""
    if len(part) < 2:
        return None
    for q in densify(part, 0.5 * big.resolution):
        c = _cell(big, q)
        if free[c]:
            return c
    return None


def _route(prob: Problem, legs: list[_Leg], maps: RouteMaps, deviation_weight: float = 0.5,
           clearance_wanted: float | None = None) -> FloatArray:
    """The leg routes of :func:`clearance_route` joined into one."""
    p = prob.params
    parts = [clearance_route(prob.window, a, b, p.safety_margin, reference=ref, maps=maps,
                             deviation_weight=deviation_weight,
                             clearance_wanted=clearance_wanted)
             for a, b, ref in legs]
    return np.vstack([parts[0], *(r[1:] for r in parts[1:])])


def _maps(prob: Problem, legs: list[_Leg]) -> RouteMaps:
    """The maps of the route: of its ends alone (the end-to-end route, as it always was),
    or of the global path's box, shared by every leg."""
    gp = prob.global_path
    if len(legs) == 1:
        return RouteMaps(prob.window, legs[0][0], legs[0][1], prob.params.safety_margin)
    return RouteMaps(prob.window, gp.min(axis=0), gp.max(axis=0), prob.params.safety_margin)


def tight_route(prob: Problem, legs: list[_Leg] | None = None,
                maps: RouteMaps | None = None) -> FloatArray:
    """A grid route that keeps the margin at the cell centres but otherwise hugs the global
    path: ``d_need = d_c`` and deviation weight :data:`TIGHT_DEVIATION_WEIGHT`; along the
    ``legs`` of the guide's route (end to end by default)."""
    p = prob.params
    legs = _legs(prob, []) if legs is None else legs
    return _route(prob, legs, _maps(prob, legs) if maps is None else maps,
                  deviation_weight=TIGHT_DEVIATION_WEIGHT, clearance_wanted=p.safety_margin)


def rescue_guide(prob: Problem) -> Guide | None:
    """The smoothest version of the clearance route that keeps the margin (the route's
    spline at decreasing smoothing, then the route itself), or the smoothest one if none
    does. The route runs end to end, unless that :func:`skips_path`: then through the
    :func:`via_points` (:func:`_via_route`: one inside the margin is passed at the nearest
    clear point on its side). None when no route follows the path: it skips part of it even
    through its via points, there are none or more than :data:`MAX_VIAS`, or the path closes
    on itself."""
    legs = _legs(prob, [])
    maps = _maps(prob, legs) if legs else None
    route = _route(prob, legs, maps) if maps is not None else None
    if route is None or skips_path(route, prob):
        found = _via_route(prob)
        if found is None:
            return None
        route, legs, maps = found
    assert maps is not None
    return _guide(prob, route, legs, maps)


def _via_route(prob: Problem) -> tuple[FloatArray, list[_Leg], RouteMaps] | None:
    """The route through the :func:`via_points` that keep the margin; if it skips part of
    the path, through every via, each one inside the margin passed at the nearest point on
    its side (:func:`_nearest_clear`) that keeps the route's wanted clearance (a U-turn
    whose vertex an obstacle covers: the route goes round the obstacle there, and does not
    cut the U-turn off). None if that skips too, no cell keeps that clearance, there is no
    via, or more than :data:`MAX_VIAS` (each route is limited on the vias it passes)."""
    every = _turns(prob)
    clear = _keeping_margin(prob, every)
    box = None  # the maps of the global path's box, made once for both routes
    if clear and len(clear) <= MAX_VIAS:  # (the limit on these alone, as it always was)
        legs = _legs(prob, clear)
        maps = _maps(prob, legs)
        box = maps if len(legs) > 1 else None
        route = _route(prob, legs, maps)
        if not skips_path(route, prob):
            return route, legs, maps
        if clear == every:
            return None
    if not every or len(every) > MAX_VIAS:
        return None
    blocked = [k for k in every if k not in clear]
    every_legs = _legs(prob, every)
    maps = box if box is not None and len(every_legs) > 1 else _maps(prob, every_legs)
    p = prob.params
    moved = _nearest_clear(maps, prob.global_path[blocked],
                           p.safety_margin + prob.grid.resolution, prob.global_path, blocked)
    if moved is None:
        return None
    legs = _legs(prob, every, dict(zip(blocked, moved, strict=True)))
    route = _route(prob, legs, maps)
    return None if skips_path(route, prob) else (route, legs, maps)


def _guide(prob: Problem, route: FloatArray, legs: list[_Leg], maps: RouteMaps) -> Guide:
    p = prob.params

    def anchor() -> FloatArray:
        return tight_route(prob, legs, maps)

    def guides() -> Iterator[tuple[FloatArray, FloatArray]]:
        # made one by one: most plans take the first (a spline fit and a check each)
        for sm in GUIDE_SMOOTHING:
            yield fit_resample(route, p.out_spacing, smoothing=sm, scale=prob.grid.resolution)
        even = evenly(route, p.out_spacing)
        yield even, np.zeros(len(even))

    rest = guides()
    smoothest = next(rest)
    for path, kappa in itertools.chain([smoothest], rest):
        if not prob.check(path, exact=False).collides:
            return Guide(path, kappa, True, anchor)
    return Guide(*smoothest, False, anchor)
