"""How far a vehicle may drive along a local path: its prefix that keeps the margin.

:func:`safe_prefix` is what ``rvp drive`` moves along when a cycle's local path is unsafe;
:func:`retreat` where it backs off to when something came up to it; :func:`advance` cuts a
path at an arc length.
"""

from __future__ import annotations

import math

import numpy as np

from .._shared.types import FloatArray
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length, densify
from ..core.planner import Result

__all__ = ["advance", "retreat", "safe_prefix"]


def advance(path: FloatArray, dist: float) -> FloatArray:
    """The part of ``path`` from its start to arc length ``dist``."""
    s = arc_length(path)
    if dist >= s[-1]:
        return path
    k = int(np.searchsorted(s, dist))
    t = (dist - s[k - 1]) / max(s[k] - s[k - 1], 1e-300)
    end = path[k - 1] + t * (path[k] - path[k - 1])
    return np.vstack((path[:k], end))


def safe_prefix(result: Result, grid: OccupancyGrid, d_c: float) -> float:
    """Arc length along ``result.path`` that the vehicle may drive (``inf``: all of it, for
    a safe path): ``d_c`` before the first sample (``res / 2`` apart) closer than ``d_c``,
    unless the path dips below ``d_c`` between samples before that (by the exact check):
    then, as when no sample is closer, ``d_c`` before the first piece that can dip."""
    if result.safe:
        return math.inf
    pts = densify(result.path, 0.5 * grid.resolution)
    clr = grid.clearance(pts)
    s = arc_length(pts)
    half = 0.5 * np.hypot(*np.diff(pts, axis=0).T)
    can_dip = np.flatnonzero(np.minimum(clr[:-1], clr[1:]) - half < d_c)  # (1-Lipschitz)
    bad = np.flatnonzero(clr < d_c)
    if len(bad):
        cut = max(0.0, float(s[bad[0]]) - d_c)
        if cut == 0.0:
            return cut
        part = advance(pts, cut)
        if grid.polyline_clearance(part) >= d_c:
            return cut
        # a dip between samples comes first: the first piece that dips, by the exact check
        for i in can_dip:
            if grid.polyline_clearance(pts[i : i + 2]) < d_c:
                return max(0.0, float(s[i]) - d_c)
    if not len(can_dip):
        return math.inf
    return max(0.0, float(s[can_dip[0]]) - d_c)


def retreat(pose: FloatArray, seen: OccupancyGrid, step: float) -> FloatArray:
    """Where a vehicle closer than the margin to a sensed point goes: up to ``step`` straight
    away from the nearest point, if that gains clearance (something walked up to it) and
    the move comes no closer to any other point on the way (it never passes through one;
    on a grid of squares, no closer to any square than the pose is), else nowhere.
    ``(1, 2)`` or ``(2, 2)``: the pose and the new pose."""
    pts = seen.points
    if not len(pts):
        return pose[None]
    dist = np.hypot(*(pts - pose).T)
    k = int(np.argmin(dist))
    d = float(dist[k])
    if not d > 0:
        return pose[None]
    away = (pose - pts[k]) / d
    # no closer than the pose is to anything: d itself, but less for squares (whose nearest
    # face is nearer than its centre), which would otherwise refuse every move
    now = float(seen.clearance(pose[None])[0])
    for frac in (1.0, 0.5, 0.25):
        move = np.vstack((pose, pose + frac * step * away))
        if (seen.clearance(move[1:])[0] > d + 1e-9
                and seen.polyline_clearance(move) >= now - 1e-9 * max(1.0, now)):
            return move
    return pose[None]
