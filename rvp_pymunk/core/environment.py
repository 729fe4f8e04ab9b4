"""The sensed environment ``x_eps``: an occupancy grid of obstacle weights.

``values[i, j] = eps >= 0``; the centre of cell ``(i, j)`` is
``origin + ((j + 0.5) * res, (i + 0.5) * res)``: row 0 at the origin, at the bottom (ROS
``OccupancyGrid`` order). A cell with ``eps > 0`` is an obstacle of weight ``eps``.

What the safety checks (``clearance``, ``polyline_clearance``, hence ``delta_c``, the
planner's ``safe`` and ``min_clearance``, invalid starts and goals) measure to, the *sensed
points*, depends on how the grid was made (:attr:`OccupancyGrid.sensed`):

``"points"``
    A grid from a point cloud (:meth:`OccupancyGrid.from_points`,
    :func:`rvp_pymunk.io.maps.read_point_cloud`) keeps the exact points (those of weight
    ``> 0``): distances are to the points themselves, not to the centres of their cells.
    Points outside the raster still count for safety; the obstacle *field* (the force) is
    computed from the raster alone and ignores them.
``"centres"`` (the default for arrays, images, ROS and Moving AI maps)
    An occupied cell is the point at its centre. A path may pass up to ``res / sqrt(2)``
    closer than ``d_c`` to the cell's far corner.
``"squares"`` (opt in: ``OccupancyGrid(values, res, origin, cells="squares")``)
    Conservative: an occupied cell is its whole square, and distances are exact distances to
    the nearest occupied square (0 inside one).

Weights above :data:`C_MAX` are obstacles like any other for safety; the field uses
``min(eps, C_MAX)`` (the paper bounds ``eps`` by ``c_max``). Parts of a path outside the
grid see no obstacles unless exact points lie there.
"""

from __future__ import annotations

import math
import operator
import os
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .._shared.types import FloatArray
from .._shared.validate import nonnegative as _nonnegative
from .._shared.validate import positive as _positive
from ..errors import InputError
from .geometry import densify, point_segment_distance, point_square_distance, segment_square_distance

__all__ = ["CELLS", "C_MAX", "MAX_CELLS", "OccupancyGrid"]

C_MAX = 1.0
"""``c_max``: the largest weight the obstacle field uses; heavier cells push no harder (the
paper bounds ``eps`` by ``c_max``). They are still obstacles for every safety check."""

CELLS = ("centres", "squares")
"""What an occupied cell of a grid without exact points is: its centre, or its square."""

_HALF_DIAG = 1.0 / math.sqrt(2.0)

MAX_COORD = 1e9
"""Largest distance from (0, 0) a grid may reach [m]: UTM and other world coordinates fit
(1e7 m), and the planner's arithmetic stays far from float overflow."""
MAX_POINT = 1e150
"""Largest ``|x|`` or ``|y|`` of an exact sensed point [m]. Points beyond a grid's raster
count for safety wherever they are, but the KD-tree squares coordinate differences: from
about 1e154 m they overflow (scipy refused the query with a bare ``ValueError``)."""
MAX_CELLS = 50_000_000
"""Largest grid built from a description (a point cloud, a scene): 400 MB of float64."""

IntArray = NDArray[np.int64]


def _origin(origin: ArrayLike) -> FloatArray:
    """``origin`` as two finite floats ``(x, y)`` (``InputError`` otherwise)."""
    try:
        org = np.array(origin, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"origin: expected (x, y), got {origin!r}") from None
    if org.shape != (2,) or not np.all(np.isfinite(org)):
        raise InputError(f"origin: expected two finite numbers (x, y), got {origin!r}")
    return org


def _shape(shape: Any) -> tuple[int, int]:
    """``shape`` as two whole numbers >= 1 (rows, columns): a tuple, list or array of ints
    or numpy integers."""
    try:
        if not isinstance(shape, tuple | list | np.ndarray):
            raise TypeError
        items = list(shape)
        if len(items) != 2 or any(
                isinstance(n, (bool, np.bool_)) for n in items):
            raise TypeError
        rows, cols = (operator.index(n) for n in items)
    except (TypeError, ValueError):
        rows = cols = 0
    if rows < 1 or cols < 1:
        raise InputError(f"shape: expected two whole numbers >= 1 (rows, columns), got {shape!r}")
    return rows, cols


def _point_cloud(points: ArrayLike, weights: ArrayLike | None) -> tuple[FloatArray, FloatArray]:
    """Validated ``(N, 2)`` finite points and their ``N`` finite weights ``>= 0``."""
    try:
        pts = np.array(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"points: not an array of numbers ({exc})") from None
    if pts.size == 0:
        pts = pts.reshape(0, 2)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InputError(f"points: expected shape (N, 2), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError("points: NaN or infinite coordinates")
    if len(pts) and not float(np.abs(pts).max()) <= MAX_POINT:
        raise InputError(f"points: a coordinate of {float(np.abs(pts).max()):.3g} m is too "
                         f"large (beyond {MAX_POINT:.0e} m distances overflow; a unit mistake?)")
    if weights is None:
        w = np.ones(len(pts))
    else:
        try:
            w = np.array(weights, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InputError(f"weights: not an array of numbers ({exc})") from None
        if w.shape != (len(pts),):
            raise InputError(f"weights: expected {len(pts)} values, got {w.shape[0]}")
        if not np.all(np.isfinite(w)) or np.any(w < 0):
            raise InputError("weights: must be finite and >= 0")
    return pts, w


def _cell_index(pts: FloatArray, res: float, org: FloatArray, shape: tuple[int, int]
                ) -> tuple[IntArray, IntArray, NDArray[np.bool_]]:
    """Row and column of the cell of each point (in float first: a point far outside the
    raster has one beyond int64), and whether it is inside the raster."""
    jf = np.floor((pts[:, 0] - org[0]) / res)
    i_f = np.floor((pts[:, 1] - org[1]) / res)
    inside = (i_f >= 0) & (i_f < shape[0]) & (jf >= 0) & (jf < shape[1])
    return i_f[inside].astype(np.int64), jf[inside].astype(np.int64), inside


def _with_empty_cells(values: FloatArray, res: float, org: FloatArray, pts: FloatArray,
                      w: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The exact points ``pts`` (weights ``w``) and the centre of every occupied cell of
    ``values`` that holds none of them (its weight): an occupied cell is never lost."""
    held = np.zeros(values.shape, dtype=bool)
    i, j, _ = _cell_index(pts, res, org, values.shape)
    held[i, j] = True
    ei, ej = np.nonzero((values > 0) & ~held)
    if len(ei):
        pts = np.vstack((pts, org + (np.column_stack((ej, ei)) + 0.5) * res))
        w = np.concatenate((w, values[ei, ej]))
    return np.ascontiguousarray(pts, dtype=np.float64), np.ascontiguousarray(w, dtype=np.float64)


class OccupancyGrid:
    """An occupancy grid of obstacle weights, row 0 at the bottom.

    Parameters
    ----------
    values : array_like, shape (H, W)
        Obstacle weight ``eps >= 0`` of each cell (booleans are weight 1).
    resolution : float
        Cell size in metres.
    origin : (float, float)
        World coordinates of the lower-left corner of cell ``(0, 0)``, metres.
    cells : {"centres", "squares"}
        What an occupied cell is for the safety checks when there are no exact ``points``:
        the point at its centre (the default) or its whole square (conservative).
    points : array_like, shape (K, 2), optional
        The exact sensed points the raster was made from (see :meth:`from_points`): the
        safety checks measure to them (those of weight ``> 0``) instead of to the cells; an
        occupied cell that holds none of them counts as its centre (it joins the points).
    point_weights : array_like, shape (K,), optional
        Their weights (1 by default).

    Examples
    --------
    >>> g = OccupancyGrid([[0, 1], [0, 0]], resolution=0.5, origin=(1.0, 2.0))
    >>> g.points.tolist()
    [[1.75, 2.25]]
    >>> float(g.clearance([[1.75, 3.25]])[0])
    1.0
    >>> sq = OccupancyGrid([[0, 1], [0, 0]], resolution=0.5, origin=(1.0, 2.0), cells="squares")
    >>> float(sq.clearance([[1.75, 3.25]])[0])
    0.75
    """

    def __init__(
        self,
        values: ArrayLike,
        resolution: float = 0.2,
        origin: ArrayLike = (0.0, 0.0),
        *,
        cells: str = "centres",
        points: ArrayLike | None = None,
        point_weights: ArrayLike | None = None,
    ) -> None:
        try:
            raw = np.asarray(values)
            complex_values = bool(np.iscomplexobj(raw))
            arr = np.array(raw, dtype=np.float64) if not complex_values else raw
        except (TypeError, ValueError) as exc:
            raise InputError(f"grid values: not an array of numbers ({exc})") from None
        if complex_values:
            raise InputError("grid values: complex numbers (cell weights are real, >= 0)")
        if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise InputError(f"grid values: expected a non-empty 2-D array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError("grid values: NaN or infinite cell values")
        if np.any(arr < 0):
            raise InputError("grid values: negative cell values (eps must be >= 0)")
        self.resolution = _positive(resolution, "resolution")
        org = _origin(origin)
        far = np.abs(org) + np.array(arr.shape[::-1]) * self.resolution
        if not np.all(far <= MAX_COORD):
            raise InputError(f"origin: the grid reaches {float(far.max()):.3g} m from (0, 0), "
                             f"beyond {MAX_COORD:.0e} m (no map is that large; a unit mistake?)")
        arr.setflags(write=False)
        org.setflags(write=False)
        self.values: FloatArray = arr
        self.origin: FloatArray = org
        if cells not in CELLS:
            raise InputError(f"cells: expected one of {CELLS}, got {cells!r}")
        self.cells: str = cells
        self._exact: tuple[FloatArray, FloatArray] | None = None
        if points is not None:
            if cells != "centres":
                raise InputError("cells: exact points and cells='squares' exclude each other")
            pts, w = _point_cloud(points, point_weights)
            keep = w > 0
            self._keep(*_with_empty_cells(arr, self.resolution, org, pts[keep], w[keep]))
        elif point_weights is not None:
            raise InputError("point_weights: given without points")

    def _keep(self, pts: FloatArray, w: FloatArray) -> None:
        """Keep the valid exact points ``pts`` (weights ``w > 0``), every occupied cell
        holding one (what :func:`_with_empty_cells` makes sure of)."""
        pts, w = np.ascontiguousarray(pts, np.float64), np.ascontiguousarray(w, np.float64)
        pts.setflags(write=False)
        w.setflags(write=False)
        self._exact = (pts, w)

    @property
    def sensed(self) -> str:
        """What the safety checks measure to: ``"points"`` (the exact points the grid was
        built from), ``"centres"`` or ``"squares"`` (of the occupied cells)."""
        return "points" if self._exact is not None else self.cells

    # -- construction -----------------------------------------------------------------
    @classmethod
    def from_points(
        cls,
        points: ArrayLike,
        resolution: float = 0.2,
        *,
        weights: ArrayLike | None = None,
        origin: ArrayLike | None = None,
        shape: tuple[int, int] | None = None,
        padding: float = 0.0,
    ) -> OccupancyGrid:
        """Rasterise a point cloud (a lidar scan, say) into a grid that keeps the points.

        A cell holds the largest weight of the points that fall in it (weight 1 by default).
        Without ``origin``/``shape`` the grid covers the points plus ``padding`` metres.
        The grid keeps every point of weight ``> 0``, inside its raster or not: the safety
        checks measure to them exactly (:attr:`sensed` is ``"points"``); the field uses the
        raster only.

        Examples
        --------
        >>> g = OccupancyGrid.from_points([[0.05, 0.05], [0.95, 0.45]], resolution=0.1)
        >>> g.values.shape, int(g.values.sum())
        ((5, 10), 2)
        >>> round(float(g.clearance([[0.0, 0.0]])[0]), 12), g.sensed  # the point (0.05, 0.05)
        (0.070710678119, 'points')
        """
        res = _positive(resolution, "resolution")
        pts, w = _point_cloud(points, weights)
        padding = _nonnegative(padding, "padding")
        if origin is None:
            if len(pts) == 0:
                raise InputError("points: empty point cloud needs an explicit origin and shape")
            org = np.floor((pts.min(axis=0) - padding) / res) * res
        else:
            org = _origin(origin)
        if shape is not None:
            shape = _shape(shape)
        if shape is None:
            if len(pts) == 0:
                raise InputError("points: empty point cloud needs an explicit origin and shape")
            top = pts.max(axis=0) + padding
            span = (top - org) / res
            if not np.all(span < MAX_CELLS):
                raise InputError(f"points: the cloud spans {span.max():.3g} cells at resolution "
                                 f"{res} m, too large (at most {MAX_CELLS:.0e} cells)")
            shape = (int(np.floor(span[1])) + 1, int(np.floor(span[0])) + 1)
        if not (0 < shape[0] * shape[1] <= MAX_CELLS):
            raise InputError(
                f"points: a grid of {shape[0]} x {shape[1]} cells at resolution {res} m is "
                f"too large (at most {MAX_CELLS:.0e} cells); crop the cloud or coarsen it"
            )
        values = np.zeros(shape, dtype=np.float64)
        if len(pts):
            i, j, inside = _cell_index(pts, res, org, shape)
            np.maximum.at(values, (i, j), w[inside])
        grid = cls(values, resolution=res, origin=org)
        keep = w > 0
        grid._keep(pts[keep], w[keep])  # each occupied cell holds a point: it was made so
        return grid

    @classmethod
    def from_ros_yaml(cls, path: str | os.PathLike[str], *, unknown: str | float = "occupied"
                      ) -> OccupancyGrid:
        """Read a ROS map_server map (YAML + image); see :func:`rvp_pymunk.maps.read_ros_yaml`.

        Unknown cells are obstacles by default (``unknown="free"`` or a weight in [0, 1]).
        """
        from ..io.maps import read_ros_yaml

        return read_ros_yaml(path, unknown=unknown)

    @classmethod
    def from_movingai(
        cls, path: str | os.PathLike[str], *, resolution: float, origin: ArrayLike = (0.0, 0.0)
    ) -> OccupancyGrid:
        """Read a Moving AI ``.map`` at ``resolution`` metres per cell; see
        :func:`rvp_pymunk.maps.read_movingai`."""
        from ..io.maps import read_movingai

        return read_movingai(path, resolution=resolution, origin=tuple(np.asarray(origin, float)))

    @classmethod
    def from_point_cloud_file(
        cls, path: str | os.PathLike[str], *, resolution: float, padding: float = 1.0
    ) -> OccupancyGrid:
        """Read a point cloud file (CSV or ``.npy``, optional weights); see
        :func:`rvp_pymunk.maps.read_point_cloud`."""
        from ..io.maps import read_point_cloud

        return read_point_cloud(path, resolution=resolution, padding=padding)

    def to_ros_yaml(self, path: str | os.PathLike[str]) -> None:
        """Write the grid as a ROS map_server map (trinary PGM + YAML), the pair all or nothing."""
        from ..io.maps import write_ros_yaml

        write_ros_yaml(self, path)

    # -- geometry ---------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(rows, columns)``."""
        return (int(self.values.shape[0]), int(self.values.shape[1]))

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the grid's outer edges, metres."""
        h, w = self.shape
        x0, y0 = float(self.origin[0]), float(self.origin[1])
        return (x0, x0 + w * self.resolution, y0, y0 + h * self.resolution)

    def cell_centres(self) -> tuple[FloatArray, FloatArray]:
        """x of each column centre and y of each row centre."""
        h, w = self.shape
        xs = self.origin[0] + (np.arange(w) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(h) + 0.5) * self.resolution
        return xs, ys

    def crop(self, lo: ArrayLike, hi: ArrayLike, *, margin: float = 1.0) -> OccupancyGrid:
        """The cells whose extent meets the box ``lo``-``hi`` [m], at least one cell.

        The crop keeps :attr:`cells`; a grid with exact points keeps those within ``margin``
        [m] of the cropped extent, those inside the box (beyond the raster too) and those of
        its cells. A check on the crop therefore ignores what lies further out: the
        planner's own verdict uses the whole grid it was passed.

        Examples
        --------
        >>> g = OccupancyGrid(np.arange(12.0).reshape(3, 4), resolution=1.0)
        >>> c = g.crop((1.5, 0.5), (3.0, 2.0))
        >>> c.values.tolist(), c.origin.tolist()
        ([[1.0, 2.0], [5.0, 6.0]], [1.0, 0.0])
        """
        lo_, hi_ = np.asarray(lo, float).reshape(2), np.asarray(hi, float).reshape(2)
        res = self.resolution
        h, w = self.shape
        j0 = int(np.clip(math.floor((lo_[0] - self.origin[0]) / res), 0, w - 1))
        i0 = int(np.clip(math.floor((lo_[1] - self.origin[1]) / res), 0, h - 1))
        j1 = int(np.clip(math.ceil((hi_[0] - self.origin[0]) / res), j0 + 1, w))
        i1 = int(np.clip(math.ceil((hi_[1] - self.origin[1]) / res), i0 + 1, h))
        org = self.origin + np.array([j0, i0]) * res
        if self._exact is None:
            return OccupancyGrid(self.values[i0:i1, j0:j1], res, org, cells=self.cells)
        pts, wts = self._exact
        top = org + np.array([j1 - j0, i1 - i0]) * res
        keep = np.all((pts >= org - margin) & (pts <= top + margin), axis=1) | np.all(
            (pts >= lo_) & (pts <= hi_), axis=1)
        # and those the grid places in a cropped cell: by rounding, one can lie just outside
        # the crop's extent, and its cell would be left without a point
        i, j, inside = _cell_index(pts, res, self.origin, self.shape)
        keep[inside] |= (i >= i0) & (i < i1) & (j >= j0) & (j < j1)
        # the points as they are: every occupied cell holds one already (its centre if no
        # other), and placing them on the crop's origin again could round one across an edge
        out = OccupancyGrid(self.values[i0:i1, j0:j1], res, org)
        out._keep(pts[keep], wts[keep])
        return out

    @cached_property
    def _cells(self) -> tuple[FloatArray, FloatArray]:
        i, j = np.nonzero(self.values > 0)
        pts = self.origin + (np.column_stack((j, i)) + 0.5) * self.resolution
        return np.ascontiguousarray(pts, dtype=np.float64), self.values[i, j].copy()

    @property
    def cell_points(self) -> FloatArray:
        """Centres of the cells with ``eps > 0``, ``(K, 2)`` (what the field sums over)."""
        return self._cells[0]

    @property
    def cell_weights(self) -> FloatArray:
        """The weight ``eps`` of each cell of :attr:`cell_points`."""
        return self._cells[1]

    @property
    def points(self) -> FloatArray:
        """The sensed points ``x_eps``: the exact points of a grid built from them, else
        the centres of the cells with ``eps > 0`` (the squares' centres with
        ``cells="squares"``), ``(K, 2)``."""
        return self._exact[0] if self._exact is not None else self._cells[0]

    @property
    def weights(self) -> FloatArray:
        """The weight ``eps`` of each sensed point."""
        return self._exact[1] if self._exact is not None else self._cells[1]

    @cached_property
    def _tree(self) -> cKDTree | None:
        # one tree, built on first use and kept (the grid is immutable)
        return cKDTree(self.points) if len(self.points) else None

    def _candidates(self, q: FloatArray, radius: FloatArray) -> tuple[IntArray, IntArray]:
        """Flattened ``(query index, point index)`` of the points within ``radius`` of
        each ``q``."""
        assert self._tree is not None
        cand = self._tree.query_ball_point(q, radius)
        lengths = np.fromiter((len(c) for c in cand), dtype=np.int64, count=len(cand))
        seg = np.repeat(np.arange(len(q), dtype=np.int64), lengths)
        idx = np.fromiter((k for c in cand for k in c), dtype=np.int64, count=int(lengths.sum()))
        return seg, idx

    def clearance(self, points: ArrayLike) -> FloatArray:
        """Distance from each point to the nearest sensed point, or occupied square with
        ``cells="squares"`` (``inf`` with none).

        Examples
        --------
        >>> g = OccupancyGrid.from_points([[0.26, 0.0]], resolution=0.2, origin=(0, -0.1),
        ...                               shape=(1, 2))
        >>> round(float(g.clearance([[0.0, 0.0]])[0]), 12)  # the point, not its cell centre
        0.26
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if self._tree is None:
            return np.full(len(p), np.inf)
        d, _ = self._tree.query(p)
        d = np.asarray(d, dtype=np.float64)
        if self.sensed != "squares" or not len(p):
            return d
        # the nearest square's centre is within d + half diagonal of the nearest centre's
        half = 0.5 * self.resolution
        q, idx = self._candidates(p, d + _HALF_DIAG * self.resolution + 1e-12)
        ds = point_square_distance(p[q], self.points[idx], half)
        out = np.full(len(p), np.inf)
        np.minimum.at(out, q, ds)
        return out

    def polyline_clearance(self, path: ArrayLike) -> float:
        """Exact minimum distance from the polyline (its segments, not only its vertices) to
        the sensed points (or occupied squares); ``inf`` with none."""
        p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if self._tree is None:
            return math.inf
        if len(p) == 1:
            return float(self.clearance(p)[0])
        # short pieces, so that the candidate ball around each midpoint stays small
        fine = densify(p, self.resolution)
        a, b = fine[:-1], fine[1:]
        mid = 0.5 * (a + b)
        half = 0.5 * np.hypot(*(b - a).T)
        dmid, _ = self._tree.query(mid)
        dmid = np.asarray(dmid, dtype=np.float64)
        squares = self.sensed == "squares"
        reach = half + (_HALF_DIAG * self.resolution if squares else 0.0)
        # The minimum is at most the least midpoint distance ``ub`` (a midpoint is on its
        # segment, and within dmid of a point, so of that point's square), and a piece is
        # no closer than ``dmid - reach`` to anything: only the pieces that can reach below
        # ``ub`` are measured (a few near the closest approach, not the whole path). The
        # slack keeps every piece whose computed distance could tie the minimum.
        ub = float(dmid.min())
        near = np.flatnonzero(dmid - reach <= ub + 1e-9 * max(1.0, ub))
        a, b, mid, half, dmid = a[near], b[near], mid[near], half[near], dmid[near]
        if squares:
            # a square within D of the segment has its centre within D + half + half
            # diagonal of the midpoint, and D <= dmid (the midpoint is on the segment)
            seg, idx = self._candidates(mid, dmid + half + _HALF_DIAG * self.resolution + 1e-12)
            d = segment_square_distance(a[seg], b[seg], self.points[idx], 0.5 * self.resolution)
            return float(d.min())
        seg, idx = self._candidates(mid, dmid + half + 1e-12)
        d = point_segment_distance(self.points[idx], a[seg], b[seg])
        return float(d.min())

    def __repr__(self) -> str:
        h, w = self.shape
        return (
            f"OccupancyGrid({h}x{w}, resolution={self.resolution:g}, "
            f"origin=({self.origin[0]:g}, {self.origin[1]:g}), obstacles={len(self.points)}"
            + (f", sensed={self.sensed!r})" if self.sensed != "centres" else ")")
        )
