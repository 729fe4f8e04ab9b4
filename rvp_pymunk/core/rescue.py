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
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from .._shared.types import FloatArray
from .problem import Problem, evenly
from .route import RouteMaps, clearance_route
from .spline import fit_resample

__all__ = ["GUIDE_SMOOTHING", "TIGHT_DEVIATION_WEIGHT", "Guide", "rescue_guide", "tight_route"]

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


def tight_route(prob: Problem, maps: RouteMaps | None = None) -> FloatArray:
    """A grid route that keeps the margin at the cell centres but otherwise hugs the global
    path: ``d_need = d_c`` and deviation weight :data:`TIGHT_DEVIATION_WEIGHT`."""
    p = prob.params
    return clearance_route(
        prob.window, prob.global_path[0], prob.global_path[-1], p.safety_margin,
        reference=prob.global_path, deviation_weight=TIGHT_DEVIATION_WEIGHT,
        clearance_wanted=p.safety_margin, maps=maps,
    )


def rescue_guide(prob: Problem) -> Guide:
    """The smoothest version of the clearance route that keeps the margin (the route's
    spline at decreasing smoothing, then the route itself), or the smoothest one if none
    does."""
    p = prob.params
    maps = RouteMaps(prob.window, prob.global_path[0], prob.global_path[-1], p.safety_margin)
    route = clearance_route(
        prob.window, prob.global_path[0], prob.global_path[-1], p.safety_margin,
        reference=prob.global_path, maps=maps,
    )

    def anchor() -> FloatArray:
        return tight_route(prob, maps)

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
