"""Polyline geometry on float64 ``(N, 2)`` arrays: coercion, arc length, distances.

Every path that enters the package goes through :func:`as_path`, the one place where
input is coerced and validated.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from .._shared.validate import xy_points
from ..errors import InputError

__all__ = [
    "PolylineIndex",
    "arc_length",
    "as_path",
    "dense_count",
    "densify",
    "drop_repeats",
    "every_segment",
    "normals_of",
    "point_segment_distance",
    "point_square_distance",
    "point_to_polyline_distance",
    "resample",
    "segment_square_distance",
]



def as_path(points: ArrayLike, *, name: str = "path", min_points: int = 2) -> FloatArray:
    """Coerce ``points`` to a float64 ``(N, 2)`` array, validated.

    Consecutive repeated points are dropped (they carry no direction).

    Raises
    ------
    InputError
        For a wrong shape, non-numeric, NaN or infinite coordinates, or fewer than
        ``min_points`` distinct points.

    Examples
    --------
    >>> as_path([[0, 0], [0, 0], [1, 0]]).tolist()
    [[0.0, 0.0], [1.0, 0.0]]
    """
    arr = xy_points(points, name)
    arr = drop_repeats(arr)
    if len(arr) < min_points:
        raise InputError(
            f"{name}: need at least {min_points} points, got {len(arr)} distinct"
        )
    return np.ascontiguousarray(arr)


def drop_repeats(path: FloatArray) -> FloatArray:
    """``path`` without its consecutive repeated points (the first of each run kept)."""
    if len(path) < 2:
        return path
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.any(path[1:] != path[:-1], axis=1)
    out: FloatArray = path[keep]
    return out


def arc_length(path: FloatArray) -> FloatArray:
    """Cumulative arc length at each vertex, starting at 0."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    return np.concatenate(([0.0], np.cumsum(seg)))


def resample(path: FloatArray, n: int) -> FloatArray:
    """``n >= 2`` points at even arc-length spacing along the polyline; exact endpoints.

    Examples
    --------
    >>> resample(np.array([[0.0, 0.0], [2.0, 0.0]]), 3).tolist()
    [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]
    """
    s = arc_length(path)
    t = np.linspace(0.0, s[-1], n)
    out = np.column_stack((np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])))
    out[0], out[-1] = path[0], path[-1]
    return out


def densify(path: FloatArray, max_spacing: float) -> FloatArray:
    """The vertices plus interpolated points so that no two neighbours are further apart
    than ``max_spacing``. Original vertices are kept exactly.

    Examples
    --------
    >>> densify(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.4).tolist()
    [[0.0, 0.0], [0.3333333333333333, 0.0], [0.6666666666666666, 0.0], [1.0, 0.0]]
    """
    d = np.diff(path, axis=0)
    k = np.maximum(1, np.ceil(np.hypot(d[:, 0], d[:, 1]) / max_spacing)).astype(np.intp)
    seg = np.repeat(np.arange(len(d)), k)
    first = np.concatenate(([0], np.cumsum(k)[:-1]))
    t = (np.arange(int(k.sum())) - first[seg]) / k[seg]
    out = np.empty((len(seg) + 1, 2))
    out[:-1] = path[:-1][seg] + t[:, None] * d[seg]
    out[-1] = path[-1]
    return out


def point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance from points ``p`` to segments ``a-b`` (all broadcast, shape ``(..., 2)``)."""
    ab = b - a
    den = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(den > 0, den, 1.0)
    t = np.clip(t, 0.0, 1.0)
    q = a + t[..., None] * ab
    d: FloatArray = np.hypot(*np.moveaxis(p - q, -1, 0))
    return d


def point_square_distance(p: FloatArray, c: FloatArray, half: float) -> FloatArray:
    """Distance from points ``p`` to the axis-aligned squares of centres ``c`` and half side
    ``half`` (0 inside), broadcast over ``(..., 2)``.

    Examples
    --------
    >>> point_square_distance(np.array([[3.5, 4.5], [0.2, 0.0]]), np.zeros(2), 0.5).tolist()
    [5.0, 0.0]
    """
    g = np.maximum(np.abs(np.asarray(p, np.float64) - c) - half, 0.0)
    d: FloatArray = np.hypot(g[..., 0], g[..., 1])
    return d


def segment_square_distance(a: FloatArray, b: FloatArray, c: FloatArray, half: float
                            ) -> FloatArray:
    """Exact distance from the segments ``a-b`` to the axis-aligned squares of centres ``c``
    and half side ``half`` (0 where they meet), all ``(K, 2)``.

    Two disjoint convex polygons are closest at a vertex of one of them, so the distance is
    the least of the segment's ends to the square and of the square's corners to the
    segment; the segments that cross a square (a Liang-Barsky clip) are at 0.

    Examples
    --------
    >>> a, b = np.array([[-2.0, 1.0], [-2.0, 0.0]]), np.array([[2.0, 1.0], [2.0, 0.0]])
    >>> segment_square_distance(a, b, np.zeros((2, 2)), 0.5).tolist()
    [0.5, 0.0]
    """
    a, b, c = (np.asarray(v, np.float64).reshape(-1, 2) for v in (a, b, c))
    d = np.minimum(point_square_distance(a, c, half), point_square_distance(b, c, half))
    for sx, sy in ((-1, -1), (-1, 1), (1, -1), (1, 1)):
        corner = c + half * np.array([sx, sy], dtype=np.float64)
        d = np.minimum(d, point_segment_distance(corner, a, b))
    # Liang-Barsky: the part of t in [0, 1] where a + t (b - a) is inside the square
    ab = b - a
    lo, hi = c - half, c + half
    t0, t1 = np.zeros(len(a)), np.ones(len(a))
    meets = np.ones(len(a), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(2):
            flat = ab[:, k] == 0
            inside = (a[:, k] >= lo[:, k]) & (a[:, k] <= hi[:, k])
            meets &= ~flat | inside
            ta = (lo[:, k] - a[:, k]) / ab[:, k]
            tb = (hi[:, k] - a[:, k]) / ab[:, k]
            t0 = np.where(flat, t0, np.maximum(t0, np.minimum(ta, tb)))
            t1 = np.where(flat, t1, np.minimum(t1, np.maximum(ta, tb)))
    meets &= t0 <= t1
    out: FloatArray = np.where(meets, 0.0, d)
    return out


ALL_PAIRS_LIMIT = 10_000
"""Above this many point-segment pairs :func:`point_to_polyline_distance` finds candidate
segments with a KD-tree instead of trying every segment: the same distances, bit for bit (the
candidates hold the nearest segment, and each pair's distance is the same expression), and
cheaper from about 10,000 pairs on (0.65 against 0.83 ms at 20,000 pairs, 2.9 against 25 ms
at 400,000 on this project's machine; it was 4,000,000)."""


FEW_SEGMENTS = 16
"""A polyline of at most this many segments (a replay's chord has one) is tried segment by
segment for any number of points: ``O(N)``, where the KD-tree's ball around a point far
from a short polyline holds a large part of its densified points (a diverged pass's 21 km
path against an 11 m chord took 60 s; all pairs, 10 ms)."""


def point_to_polyline_distance(points: FloatArray, polyline: FloatArray) -> FloatArray:
    """Exact distance from each point to the polyline (the cross-track error ``e(y)``).

    Up to :data:`ALL_PAIRS_LIMIT` point-segment pairs, or :data:`FEW_SEGMENTS` segments,
    every segment is tried; beyond, a
    KD-tree over the densified polyline gives each point the few segments that can be the
    nearest (``O((N + M) log M)``), and the exact distance to those is taken.

    Examples
    --------
    >>> line = np.array([[0.0, 0.0], [10.0, 0.0]])
    >>> point_to_polyline_distance(np.array([[5.0, 2.0], [-3.0, 4.0]]), line).tolist()
    [2.0, 5.0]
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    polyline = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    if len(polyline) == 1:
        return np.asarray(np.hypot(*(points - polyline[0]).T), dtype=np.float64)
    if every_segment(len(points), polyline):
        return _all_pairs_distance(points, polyline)
    return _tree_distance(points, polyline)


def every_segment(n_points: int, polyline: FloatArray) -> bool:
    """Whether :func:`point_to_polyline_distance` tries every segment for ``n_points``
    points (up to :data:`ALL_PAIRS_LIMIT` pairs or :data:`FEW_SEGMENTS` segments), rather
    than a KD-tree's candidates; the one rule for it and for the planner's deviation."""
    segments = len(polyline) - 1
    return segments <= FEW_SEGMENTS or n_points * segments <= ALL_PAIRS_LIMIT


def _all_pairs_distance(points: FloatArray, polyline: FloatArray) -> FloatArray:
    """Every point against every segment: ``O(N M)``, the oracle of :func:`_tree_distance`."""
    best = np.full(len(points), np.inf)
    a, b = polyline[:-1], polyline[1:]
    # chunk over points to bound memory at O(chunk * segments)
    chunk = max(1, 2_000_000 // max(1, len(a)))
    for i in range(0, len(points), chunk):
        p = points[i : i + chunk, None, :]
        best[i : i + chunk] = point_segment_distance(p, a[None], b[None]).min(axis=1)
    return best


def _tree_distance(points: FloatArray, polyline: FloatArray) -> FloatArray:
    """:func:`_all_pairs_distance` through candidate segments (see :class:`PolylineIndex`)."""
    return PolylineIndex(polyline, dense_count(len(points), polyline)).distance(points)


def dense_count(n_points: int, polyline: FloatArray) -> int:
    """How many points :func:`_tree_distance` densifies ``polyline`` to for ``n_points``
    query points (the key of a reusable :class:`PolylineIndex`)."""
    segments = len(polyline) - 1
    # no denser than 64 points a segment: a huge path (a diverged pass's) made the spacing
    # tiny, and the tree slow to query from far away, for no fewer candidates near it
    return min(max(n_points, segments), 64 * segments, 1_000_000)


class PolylineIndex:
    """A KD-tree over ``polyline`` densified to about ``n_dense`` points, for the exact
    distance of many points to it (:meth:`distance`); built once, it serves every query
    (the planner measures each candidate path's deviation from one global path).

    The polyline is densified to spacing ``delta``; every point of it is then within
    ``delta / 2`` of a dense point of its own segment. With ``d0`` the distance of a point
    to its nearest dense point, its nearest polyline point is at most ``d0``, so a dense
    point of the nearest segment lies within ``d0 + delta / 2``: the segments of the dense
    points in that ball (a dense vertex stands for both of its segments) hold the nearest.
    """

    def __init__(self, polyline: FloatArray, n_dense: int) -> None:
        from scipy.spatial import cKDTree

        a, b = polyline[:-1], polyline[1:]
        seglen = np.hypot(*(b - a).T)
        total = float(seglen.sum())
        delta = max(total / n_dense, 1e-12 * max(1.0, float(np.abs(polyline).max())))
        k = np.maximum(1, np.ceil(seglen / delta)).astype(np.intp)
        seg = np.repeat(np.arange(len(a)), k)
        first = np.concatenate(([0], np.cumsum(k)[:-1]))
        t = (np.arange(int(k.sum())) - first[seg]) / k[seg]
        dense = np.vstack((a[seg] + t[:, None] * (b - a)[seg], polyline[-1:]))
        self.a, self.b = a, b
        self.seg = np.concatenate((seg, [len(a) - 1]))
        self.vertex = np.concatenate((t == 0.0, [True]))
        self.delta_max = float((seglen / k).max())
        self.scale = 1e-12 * max(1.0, float(np.abs(dense).max()))
        self.tree = cKDTree(dense)
        self.polyline = polyline
        self.lo, self.hi = polyline.min(axis=0), polyline.max(axis=0)
        # the ball of a point at d0 from a straight stretch holds about 2 sqrt(d0 / delta) of
        # its dense points, each some ten times dearer than a segment tried in numpy: beyond
        # this d0 every segment is tried
        self.far = self.delta_max * (len(a) / 20.0) ** 2

    def distance(self, points: FloatArray) -> FloatArray:
        """Exact distance from each of ``points`` to the polyline (the points far from it
        against every segment, :func:`_all_pairs_distance`: the same distances)."""
        # a point farther than ``far`` from the polyline's box is farther from the polyline
        box = np.hypot(*np.maximum(0.0, np.maximum(self.lo - points, points - self.hi)).T)
        far = box > self.far
        if not far.any():
            return self._near(points, self.tree.query(points)[0])
        best = np.full(len(points), np.inf)
        best[far] = _all_pairs_distance(points[far], self.polyline)
        near = np.flatnonzero(~far)
        best[near] = self._near(points[near], self.tree.query(points[near])[0])
        return best

    def _near(self, points: FloatArray, d0: FloatArray) -> FloatArray:
        a, b, seg, vertex, tree = self.a, self.b, self.seg, self.vertex, self.tree
        radius = d0 + 0.5 * self.delta_max
        radius = radius * (1.0 + 1e-12) + self.scale
        best = np.full(len(points), np.inf)
        chunk = 4096
        for i in range(0, len(points), chunk):
            lists = tree.query_ball_point(points[i : i + chunk], radius[i : i + chunk])
            counts = np.fromiter((len(x) for x in lists), dtype=np.intp, count=len(lists))
            idx = np.fromiter((j for x in lists for j in x), dtype=np.intp,
                              count=int(counts.sum()))
            owner = np.repeat(np.arange(len(lists)), counts)
            # each dense point's own segment, and the previous one for a vertex
            prev = vertex[idx] & (seg[idx] > 0)
            cand = np.concatenate((seg[idx], seg[idx][prev] - 1))
            own = np.concatenate((owner, owner[prev]))
            d = point_segment_distance(points[i + own], a[cand], b[cand])
            part = np.full(len(lists), np.inf)
            np.minimum.at(part, own, d)
            best[i : i + chunk] = part
        return best


def normals_of(x: FloatArray) -> FloatArray:
    """Unit normals (the tangent rotated +90 degrees) at every point of the polyline ``x``:
    central differences inside, one-sided at the ends; zero where the tangent is zero.

    Examples
    --------
    >>> normals_of(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])).tolist()
    [[-0.0, 1.0], [-0.0, 1.0], [-0.0, 1.0]]
    """
    t = np.zeros_like(x)
    t[1:-1] = x[2:] - x[:-2]
    t[0] = x[1] - x[0]
    t[-1] = x[-1] - x[-2]
    t /= np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-300)[:, None]
    return np.column_stack((-t[:, 1], t[:, 0]))
