"""The metrics of the paper (section II): cross-track error, path deviation ``dP``,
collision ``delta_c`` with margin ``d_c``, clearance, length, curvature."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from .environment import OccupancyGrid
from .geometry import arc_length, as_path, densify, point_to_polyline_distance

__all__ = [
    "Collision",
    "collision",
    "cross_track_error",
    "max_curvature",
    "path_deviation",
    "path_length",
    "signed_curvature",
]



def cross_track_error(points: ArrayLike, global_path: ArrayLike) -> FloatArray:
    """``e(y)``: exact distance from each point to the polyline ``x_dGP``."""
    return point_to_polyline_distance(
        np.asarray(points, dtype=np.float64).reshape(-1, 2), as_path(global_path)
    )


def path_deviation(path: ArrayLike, global_path: ArrayLike) -> float:
    """``dP(x_lP, x_dGP) = sum_i e(x_i)^2`` over the points of ``path`` [m^2].

    Examples
    --------
    >>> path_deviation([[0, 0], [1, 1], [2, 0]], [[0, 0], [2, 0]])
    1.0
    """
    return float(np.sum(cross_track_error(path, global_path) ** 2))


def path_length(path: ArrayLike) -> float:
    """Length of the polyline [m]."""
    return float(arc_length(as_path(path))[-1])


def max_curvature(path: ArrayLike) -> float:
    """Largest discrete curvature of the polyline [1/m] (turning angle over mean spacing)."""
    kappa = signed_curvature(path)
    return float(np.max(np.abs(kappa))) if len(kappa) >= 3 else 0.0


def signed_curvature(path: ArrayLike) -> FloatArray:
    """Discrete signed curvature at each vertex of the polyline [1/m]: the turning angle
    (left positive) over the mean of the two segments beside it, 0 at the ends; its largest
    magnitude is :func:`max_curvature`. The curvature of a path returned as a polyline (the
    global path when it is already safe), where there is no spline to differentiate.

    Examples
    --------
    >>> signed_curvature([[0, 0], [1, 0], [1, 1]]).tolist()   # a left turn of 90 degrees
    [0.0, 1.5707963267948966, 0.0]
    """
    p = as_path(path)
    out = np.zeros(len(p))
    if len(p) < 3:
        return out
    d = np.diff(p, axis=0)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = (np.diff(ang) + np.pi) % (2 * np.pi) - np.pi
    seg = np.hypot(*d.T)
    out[1:-1] = turn / (0.5 * (seg[:-1] + seg[1:]))
    return out


class Collision(NamedTuple):
    """Result of the dense collision check ``delta_c``."""

    collides: bool
    """True when some point of the polyline has clearance ``< d_c``."""
    min_clearance: float
    """Exact minimum distance from the polyline's segments to the sensed points [m]."""
    points: FloatArray
    """The evaluation points (vertices plus interpolated ones, at most ``res / 2`` apart)."""
    clearance: FloatArray
    """Clearance of each evaluation point [m]."""

    margin: float
    """The safety margin ``d_c`` the check used [m]."""

    @property
    def violating(self) -> FloatArray:
        """``x_add``: the evaluation points closer than the margin."""
        return self.points[self.clearance < self.margin]


def collision(
    path: ArrayLike, grid: OccupancyGrid, safety_margin: float, *, exact: bool = True
) -> Collision:
    """``delta_c``: does the polyline come closer than ``safety_margin`` to a sensed point?

    The verdict holds between the evaluation points too: it uses the exact
    segment-to-point distance, or, with ``exact=False``, skips that computation when the
    evaluation points (at most ``res / 2`` apart, so every point of the path is within
    ``res / 4`` of one) already decide it: some closer than the margin (collides), or all
    further than ``margin + res / 4`` (safe, since clearance is 1-Lipschitz). Then
    ``min_clearance`` is the evaluation points' minimum, an upper bound of the exact one.
    The evaluation points and their clearances are returned for the insertion step of
    Algorithm 2.

    Examples
    --------
    >>> g = OccupancyGrid([[0, 0, 0], [0, 1, 0], [0, 0, 0]], resolution=1.0)
    >>> collision([[0.0, 0.0], [3.0, 3.0]], g, 0.5).collides
    True
    >>> round(collision([[0.0, 2.5], [3.0, 2.5]], g, 0.5).min_clearance, 6)
    1.0
    """
    p = as_path(path)
    pts = densify(p, 0.5 * grid.resolution)
    clr = grid.clearance(pts)
    smin = float(clr.min())
    if not exact and (smin < safety_margin or smin >= safety_margin + 0.25 * grid.resolution):
        return Collision(bool(smin < safety_margin), smin, pts, clr, float(safety_margin))
    m = grid.polyline_clearance(p)
    return Collision(bool(m < safety_margin), m, pts, clr, float(safety_margin))
