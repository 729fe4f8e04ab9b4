"""The sensed environment ``x_eps``: an occupancy grid of obstacle weights.

``values[i, j] = eps`` in ``[0, c_max]``; the centre of cell ``(i, j)`` is
``origin + ((j + 0.5) * res, (i + 0.5) * res)``: row 0 at the origin, at the bottom (ROS
``OccupancyGrid`` order). A cell with ``eps > 0`` is an obstacle of weight ``eps``; its centre
is a sensed point. Parts of a path outside the grid see no obstacles.
"""

from __future__ import annotations

import math
import os
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .._shared.validate import positive as _positive
from ..errors import InputError
from .geometry import densify, point_segment_distance

__all__ = ["MAX_CELLS", "OccupancyGrid"]

MAX_CELLS = 50_000_000
"""Largest grid built from a description (a point cloud, a scene): 400 MB of float64."""

FloatArray = NDArray[np.float64]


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

    Examples
    --------
    >>> g = OccupancyGrid([[0, 1], [0, 0]], resolution=0.5, origin=(1.0, 2.0))
    >>> g.points.tolist()
    [[1.75, 2.25]]
    >>> float(g.clearance([[1.75, 3.25]])[0])
    1.0
    """

    def __init__(
        self,
        values: ArrayLike,
        resolution: float = 0.2,
        origin: ArrayLike = (0.0, 0.0),
    ) -> None:
        try:
            arr = np.array(values, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InputError(f"grid values: not an array of numbers ({exc})") from None
        if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise InputError(f"grid values: expected a non-empty 2-D array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError("grid values: NaN or infinite cell values")
        if np.any(arr < 0):
            raise InputError("grid values: negative cell values (eps must be >= 0)")
        self.resolution = _positive(resolution, "resolution")
        try:
            org = np.array(origin, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"origin: expected (x, y), got {origin!r}") from None
        if org.shape != (2,) or not np.all(np.isfinite(org)):
            raise InputError(f"origin: expected two finite numbers (x, y), got {origin!r}")
        arr.setflags(write=False)
        org.setflags(write=False)
        self.values: FloatArray = arr
        self.origin: FloatArray = org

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
        """Rasterise a point cloud (a lidar scan, say) into a grid.

        A cell holds the largest weight of the points that fall in it (weight 1 by default).
        Without ``origin``/``shape`` the grid covers the points plus ``padding`` metres.

        Examples
        --------
        >>> g = OccupancyGrid.from_points([[0.05, 0.05], [0.95, 0.45]], resolution=0.1)
        >>> g.values.shape, int(g.values.sum())
        ((5, 10), 2)
        """
        res = _positive(resolution, "resolution")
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
        if weights is None:
            w = np.ones(len(pts))
        else:
            w = np.array(weights, dtype=np.float64).reshape(-1)
            if w.shape != (len(pts),):
                raise InputError(f"weights: expected {len(pts)} values, got {w.shape[0]}")
            if not np.all(np.isfinite(w)) or np.any(w < 0):
                raise InputError("weights: must be finite and >= 0")
        if padding < 0 or not math.isfinite(padding):
            raise InputError(f"padding: must be >= 0, got {padding!r}")
        if origin is None:
            if len(pts) == 0:
                raise InputError("points: empty point cloud needs an explicit origin and shape")
            org = np.floor((pts.min(axis=0) - padding) / res) * res
        else:
            org = np.array(origin, dtype=np.float64).reshape(2)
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
            j = np.floor((pts[:, 0] - org[0]) / res).astype(np.int64)
            i = np.floor((pts[:, 1] - org[1]) / res).astype(np.int64)
            inside = (i >= 0) & (i < shape[0]) & (j >= 0) & (j < shape[1])
            np.maximum.at(values, (i[inside], j[inside]), w[inside])
        return cls(values, resolution=res, origin=org)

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
        """Write the grid as a ROS map_server map (trinary PGM + YAML), atomically."""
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

    def crop(self, lo: ArrayLike, hi: ArrayLike) -> OccupancyGrid:
        """The cells whose extent meets the box ``lo``-``hi`` [m], at least one cell.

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
        return OccupancyGrid(self.values[i0:i1, j0:j1], res,
                             self.origin + np.array([j0, i0]) * res)

    @cached_property
    def _obstacles(self) -> tuple[FloatArray, FloatArray]:
        i, j = np.nonzero(self.values > 0)
        pts = self.origin + (np.column_stack((j, i)) + 0.5) * self.resolution
        return np.ascontiguousarray(pts, dtype=np.float64), self.values[i, j].copy()

    @property
    def points(self) -> FloatArray:
        """The sensed points ``x_eps``: centres of the cells with ``eps > 0``, ``(K, 2)``."""
        return self._obstacles[0]

    @property
    def weights(self) -> FloatArray:
        """The weight ``eps`` of each sensed point."""
        return self._obstacles[1]

    @cached_property
    def _tree(self) -> cKDTree | None:
        return cKDTree(self.points) if len(self.points) else None

    def clearance(self, points: ArrayLike) -> FloatArray:
        """Distance from each point to the nearest sensed point (``inf`` with none)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if self._tree is None:
            return np.full(len(p), np.inf)
        d, _ = self._tree.query(p)
        return np.asarray(d, dtype=np.float64)

    def polyline_clearance(self, path: ArrayLike) -> float:
        """Exact minimum distance from the polyline (its segments, not only its vertices) to
        the sensed points; ``inf`` with none."""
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
        cand = self._tree.query_ball_point(mid, dmid + half + 1e-12)
        lengths = np.fromiter((len(c) for c in cand), dtype=np.int64, count=len(cand))
        seg = np.repeat(np.arange(len(mid)), lengths)
        idx = np.fromiter((k for c in cand for k in c), dtype=np.int64, count=int(lengths.sum()))
        d = point_segment_distance(self.points[idx], a[seg], b[seg])
        return float(d.min())

    def __repr__(self) -> str:
        h, w = self.shape
        return (
            f"OccupancyGrid({h}x{w}, resolution={self.resolution:g}, "
            f"origin=({self.origin[0]:g}, {self.origin[1]:g}), obstacles={len(self.points)})"
        )
