"""Path-quality measures of the benchmark, the same functions for every planner.

* :func:`curvatures`: the discrete curvature at each interior point of a polyline;
  ``max_curvature`` and ``curvature_p95`` of a record are its maximum and its 95th
  percentile.
* :func:`~rvp_pymunk.bench.lattice.mean_squared_deviation` (re-exported here as
  :func:`msd`): the sampling-independent mean squared deviation from the global path.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from .lattice import mean_squared_deviation as msd

__all__ = ["curvature_p95", "curvatures", "msd"]


def curvatures(path: ArrayLike) -> FloatArray:
    """The discrete curvature at each interior point of a polyline [1/m].

    At point ``i`` (``0 < i < M - 1``) it is the turning angle between the segments
    ``(i-1, i)`` and ``(i, i+1)`` divided by their mean length, as
    :func:`rvp_pymunk.core.metrics.max_curvature` defines it. A point within 1e-9 of the
    scale of the path from the one before it is that point (left out), so the maximum of
    this array is ``max_curvature`` of the path without such points; a record's
    ``max_curvature`` and ``curvature_p95`` are both taken from this array.

    Parameters
    ----------
    path : array_like, shape (M, 2)
        The polyline [m].

    Returns
    -------
    ndarray, shape (K,)
        ``K <= M - 2`` curvatures (empty for fewer than 3 points).

    Examples
    --------
    >>> curvatures([[0, 0], [1, 0], [1, 1]]).round(4).tolist()
    [1.5708]
    >>> curvatures([[0, 0], [1, 0]]).tolist()
    []
    """
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        return np.zeros(0)
    # points within rounding of the one before are that point (a baseline's polyline had
    # runs 4e-16 m apart, whose heading is noise: a curvature of 5e15 1/m in the report)
    tol = 1e-9 * max(1.0, float(np.abs(p).max()))
    step = np.hypot(*np.diff(p, axis=0).T)
    p = p[np.concatenate(([True], step > tol))]
    if len(p) < 3:
        return np.zeros(0)
    d = np.diff(p, axis=0)
    ang = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((np.diff(ang) + np.pi) % (2 * np.pi) - np.pi)
    seg = np.hypot(d[:, 0], d[:, 1])
    mean = 0.5 * (seg[:-1] + seg[1:])
    keep = mean > 0
    out: FloatArray = turn[keep] / mean[keep]
    return out


def curvature_p95(path: ArrayLike) -> float:
    """The 95th percentile (linear interpolation) of :func:`curvatures` [1/m]; 0 for a
    polyline without interior points.

    Examples
    --------
    >>> curvature_p95([[0, 0], [1, 0], [2, 0]])
    0.0
    """
    k = curvatures(path)
    return float(np.percentile(k, 95)) if len(k) else 0.0
