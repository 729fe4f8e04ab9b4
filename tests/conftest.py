"""Shared fixtures and an independent clearance oracle for the tests."""

from __future__ import annotations

import numpy as np
import pytest

import rvp_pymunk as rvp


def dense_clearance(path: np.ndarray, grid: rvp.OccupancyGrid, spacing: float) -> float:
    """Minimum distance from a polyline, sampled every ``spacing``, to the obstacle cell
    centres, by brute force (no KD-tree, no code of the package)."""
    path = np.asarray(path, dtype=float)
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        t = np.arange(1, k + 1)[:, None] / k
        pts.append(a + t * (b - a))
    p = np.concatenate(pts)
    i, j = np.nonzero(grid.values > 0)
    if len(i) == 0:
        return float("inf")
    c = grid.origin + (np.column_stack((j, i)) + 0.5) * grid.resolution
    best = np.inf
    for k in range(0, len(p), 256):
        d = np.sqrt(((p[k : k + 256, None, :] - c[None]) ** 2).sum(-1)).min()
        best = min(best, float(d))
    return best


def box_grid(
    shape: tuple[int, int], res: float, boxes: list[tuple[float, float, float, float]]
) -> rvp.OccupancyGrid:
    """Grid with axis-aligned boxes ``(xmin, xmax, ymin, ymax)`` in metres set to 1."""
    v = np.zeros(shape)
    xs = (np.arange(shape[1]) + 0.5) * res
    ys = (np.arange(shape[0]) + 0.5) * res
    for x0, x1, y0, y1 in boxes:
        v[np.ix_((ys >= y0) & (ys <= y1), (xs >= x0) & (xs <= x1))] = 1.0
    return rvp.OccupancyGrid(v, resolution=res)


@pytest.fixture
def one_box() -> tuple[np.ndarray, rvp.OccupancyGrid]:
    grid = box_grid((50, 100), 0.2, [(9.0, 11.0, 4.0, 5.6)])
    path = np.array([[1.0, 5.0], [19.0, 5.0]])
    return path, grid
