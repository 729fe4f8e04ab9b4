"""Baseline local planners to compare RVP against: pure numpy/scipy, deterministic.

All planners share one signature::

    planner(global_path, grid, *, safety_margin, seed=0, max_iters=...) -> BaselineResult

and return the path with the exact start and goal of ``global_path``. ``safe`` is computed
from :func:`rvp_pymunk.metrics.collision` on the returned path itself, never assumed.

- :func:`unchanged`: the desired global path as it is (the "do nothing" reference).
- :func:`elastic_band`: the elastic band of Quinlan and Khatib (1993), from the paper's
  description: a band of bubbles, internal contraction plus external repulsion, gradient
  descent with a step bounded by the bubble radius, bubbles inserted and removed.
- :func:`potential_field`: artificial-potential-field deformation of the path: repulsion only
  (no springs, no anchors) plus a little Laplacian smoothing.

The distance field
------------------
Both deforming planners use one field ``rho`` built with
``scipy.ndimage.distance_transform_edt``: outside the obstacles, the distance from a cell
centre to the nearest obstacle cell centre (exactly the clearance of the cell centre);
inside an obstacle, minus the distance to the nearest free cell centre plus one cell, so that
``rho`` is 0 on the obstacle's boundary cells and negative deeper in (a signed field: its
gradient still points out of an obstacle that the global path runs through). ``rho`` and its
gradient (``numpy.gradient``) are sampled bilinearly (``scipy.ndimage.map_coordinates``,
``order=1``); outside the grid the border values are used, which under-estimates clearance
there (the projection onto the grid is non-expansive), i.e. errs on the safe side.

Sign convention: the repulsion is ``F = k_r (rho0 - rho) grad(rho)`` for ``rho < rho0``, the
negative gradient of the potential ``V = k_r (rho0 - rho)^2 / 2``: it points away from the
obstacles (along ``+grad(rho)``).

Both remove the component of the repulsion along the path (a tangential force only
re-spaces the points). Symmetric dead ends (a straight path through the centre of a disc, or
through a pinch whose two sides cancel) are broken deterministically: where a point is closer
than ``d_c`` and less than 30 % of its repulsion is normal to the path, the repulsion is
replaced by a push of the same size (at least ``res / 2``) along the path's normal, to one
side drawn once from ``seed``. Both planners are local: a path pinned between two obstacles
closer than ``2 d_c`` stays unsafe (the paper's argument for RVP).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from .._shared.types import FloatArray
from .._shared.validate import integer, positive
from ..core.environment import OccupancyGrid
from ..core.geometry import as_path, densify, normals_of
from ..core.metrics import collision
from ..errors import InputError

__all__ = [
    "BaselineResult",
    "Planner",
    "elastic_band",
    "potential_field",
    "unchanged",
]

logger = logging.getLogger(__name__)



@dataclass(frozen=True)
class BaselineResult:
    """Outcome of a baseline planner."""

    path: FloatArray
    """The local path, float64 ``(M, 2)``, exact start and goal, read-only."""
    safe: bool
    """``not metrics.collision(path, grid, d_c).collides`` on the returned path."""
    status: str
    """``"safe"``, ``"unsafe"``, ``"invalid_start"`` or ``"invalid_goal"``."""
    iterations: int
    """Gradient-descent iterations performed (0 for :func:`unchanged`)."""
    steps: int
    """Point updates summed over the iterations (a work measure)."""
    min_clearance: float
    """Exact minimum clearance of the returned path [m]."""


class Planner(Protocol):
    """The common signature of the baselines."""

    def __call__(
        self,
        global_path: ArrayLike,
        grid: OccupancyGrid,
        *,
        safety_margin: float,
        seed: int = 0,
        max_iters: int = ...,
    ) -> BaselineResult: ...


# -- shared pieces ------------------------------------------------------------------------
def _check(
    global_path: ArrayLike, grid: OccupancyGrid, safety_margin: float, seed: int, max_iters: int
) -> tuple[FloatArray, float]:
    path = as_path(global_path, name="global_path")
    if not isinstance(grid, OccupancyGrid):
        raise InputError(f"grid: expected an OccupancyGrid, got {type(grid).__name__}")
    d_c = positive(safety_margin, "safety_margin")
    integer(seed, "seed", low=0)
    integer(max_iters, "max_iters", low=1)
    return path, d_c


def _result(
    path: FloatArray,
    grid: OccupancyGrid,
    d_c: float,
    iterations: int,
    steps: int,
    status: str | None = None,
) -> BaselineResult:
    out = np.array(path, dtype=np.float64)
    out.setflags(write=False)
    col = collision(out, grid, d_c)
    if status is None:
        status = "unsafe" if col.collides else "safe"
    return BaselineResult(out, not col.collides, status, iterations, steps, col.min_clearance)


def _invalid_endpoint(path: FloatArray, grid: OccupancyGrid, d_c: float) -> str | None:
    clr = grid.clearance(path[[0, -1]])
    if clr[0] < d_c:
        return "invalid_start"
    if clr[1] < d_c:
        return "invalid_goal"
    return None


class _DistanceField:
    """Signed distance ``rho`` to the obstacle cells and its gradient, sampled bilinearly."""

    def __init__(self, grid: OccupancyGrid) -> None:
        obstacle = grid.values > 0
        res = grid.resolution
        outside = ndimage.distance_transform_edt(~obstacle, sampling=res)
        if obstacle.all():
            inside = np.full(obstacle.shape, res)
        else:
            inside = ndimage.distance_transform_edt(obstacle, sampling=res)
        rho = np.where(obstacle, -(inside - res), outside)
        self.rho: FloatArray = np.asarray(rho, dtype=np.float64)
        gy, gx = np.gradient(self.rho, res)
        self.gx: FloatArray = np.asarray(gx, dtype=np.float64)
        self.gy: FloatArray = np.asarray(gy, dtype=np.float64)
        self.origin = np.asarray(grid.origin, dtype=np.float64)
        self.res = res

    def __call__(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``rho`` at the points [m] and its gradient, ``(n,)`` and ``(n, 2)``."""
        col = (points[:, 0] - self.origin[0]) / self.res - 0.5
        row = (points[:, 1] - self.origin[1]) / self.res - 0.5
        coords = np.vstack((row, col))

        def at(a: FloatArray) -> FloatArray:
            out: FloatArray = ndimage.map_coordinates(a, coords, order=1, mode="nearest")
            return out

        return at(self.rho), np.column_stack((at(self.gx), at(self.gy)))


def _repulsion(
    rho: FloatArray,
    grad: FloatArray,
    normal: FloatArray,
    *,
    rho0: float,
    gain: float,
    d_c: float,
    side: float,
    push: float,
) -> FloatArray:
    """The repulsion ``k_r (rho0 - rho) grad(rho)`` within ``rho0``, tangential part removed.

    Where a point is closer than ``d_c`` and its repulsion is mostly along the path (less
    than 30 % of it normal: the path runs straight into an obstacle, or through a pinch whose
    two sides cancel), it is replaced by a push of the same size (at least ``push``) along
    ``side * normal``: a deterministic way out of a symmetric dead end.
    """
    f = (gain * np.clip(rho0 - rho, 0.0, None))[:, None] * grad
    fn = np.einsum("ij,ij->i", f, normal)
    out: FloatArray = fn[:, None] * normal
    full = np.hypot(f[:, 0], f[:, 1])
    stuck = (rho < d_c) & (np.abs(fn) <= 0.3 * full)
    if np.any(stuck):
        out[stuck] = side * np.maximum(full[stuck], push)[:, None] * normal[stuck]
    return out


def _clamp(step: FloatArray, limit: FloatArray) -> FloatArray:
    n = np.hypot(step[:, 0], step[:, 1])
    scale = np.where(n > limit, limit / np.where(n > 0, n, 1.0), 1.0)
    out: FloatArray = step * scale[:, None]
    return out


def _side(seed: int) -> float:
    return 1.0 if np.random.default_rng(seed).random() < 0.5 else -1.0


# -- the planners ---------------------------------------------------------------------------
def unchanged(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    *,
    safety_margin: float,
    seed: int = 0,
    max_iters: int = 1,
) -> BaselineResult:
    """The desired global path as it is (``seed`` and ``max_iters`` are unused).

    Examples
    --------
    >>> g = OccupancyGrid([[0, 0, 0], [0, 1, 0], [0, 0, 0]], resolution=1.0)
    >>> r = unchanged([[0.0, 0.5], [3.0, 0.5]], g, safety_margin=0.5)
    >>> r.safe, r.status, r.min_clearance
    (True, 'safe', 1.0)
    """
    path, d_c = _check(global_path, grid, safety_margin, seed, max_iters)
    return _result(path, grid, d_c, 0, 0, _invalid_endpoint(path, grid, d_c))


def elastic_band(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    *,
    safety_margin: float,
    seed: int = 0,
    max_iters: int = 400,
) -> BaselineResult:
    """Elastic band (Quinlan and Khatib, 1993) deforming the global path.

    The band is a chain of bubbles ``b_0 .. b_n`` (initially the vertices of the global path;
    ``b_0`` and ``b_n``, start and goal, never move). The bubble at ``b`` has free radius
    ``rho(b)`` and *safe* radius ``r(b) = rho(b) - d_c - 0.75 res`` (the bilinear field is
    within ``res / sqrt(2)`` of the true clearance): inside it the clearance is ``>= d_c``.
    Each iteration

    1. the internal contraction force pulls each bubble towards the midpoint of its
       neighbours, ``f_c = k_c ((b_{i-1} + b_{i+1}) / 2 - b_i)`` with ``k_c = 0.25``;
    2. the external force is the repulsion ``f_r = k_r (rho0 - rho) grad(rho)`` for
       ``rho < rho0``, ``k_r = 1``, ``rho0 = d_c + 2 res``, with its component along the band
       removed (as in the paper, so that bubbles do not slide along it) and the seeded
       sideways push of the module docstring where it is mostly tangential;
    3. gradient descent ``b_i <- b_i + f_c + f_r``, each step no longer than
       ``max(rho(b_i) / 2, res / 2)``, so a bubble cannot jump across an obstacle;
    4. a bubble is inserted at the midpoint of two neighbours whose safe bubbles do not
       overlap (``|b_i - b_{i+1}| > r_i + r_{i+1}``) and are more than ``res`` apart, and a
       bubble is removed when its neighbours' safe bubbles overlap by a wide margin
       (``|b_{i-1} - b_{i+1}| < (r_{i-1} + r_{i+1}) / 2``): it is redundant (at most
       ``10 L / res`` bubbles for a band of initial length ``L``).

    until the largest step across the band is below ``1e-2 res`` and no bubble was
    inserted, or ``max_iters``. ``iterations`` counts the descent iterations, ``steps`` the
    bubble updates. An elastic band shortens: with no obstacle at all the band is the chord
    from start to goal; a straight global path far from obstacles is returned as it is.

    Examples
    --------
    >>> v = np.zeros((30, 50)); v[13:17, 23:27] = 1  # a block on the path
    >>> g = OccupancyGrid(v, resolution=0.1)
    >>> r = elastic_band([[0.5, 1.5], [4.5, 1.5]], g, safety_margin=0.3)
    >>> r.safe, r.path[0].tolist(), r.path[-1].tolist()
    (True, [0.5, 1.5], [4.5, 1.5])
    """
    path, d_c = _check(global_path, grid, safety_margin, seed, max_iters)
    bad = _invalid_endpoint(path, grid, d_c)
    if bad is not None:
        return _result(path, grid, d_c, 0, 0, bad)
    if len(grid.points) == 0:
        # nothing repels: the contraction alone straightens the band onto the chord
        return _result(path[[0, -1]], grid, d_c, 0, 0)
    res = grid.resolution
    field = _DistanceField(grid)
    rho0 = d_c + 2.0 * res
    slack = 0.75 * res
    k_c, k_r = 0.25, 1.0
    side = _side(int(seed))
    tol = 1e-2 * res
    b = path.copy()
    cap = max(100, int(10 * float(np.sum(np.hypot(*np.diff(b, axis=0).T))) / res))
    iters = steps = 0
    for iters in range(1, max_iters + 1):  # noqa: B007 - the count is reported
        rho, grad = field(b[1:-1])
        normal = normals_of(b)[1:-1]
        f = k_c * (0.5 * (b[:-2] + b[2:]) - b[1:-1]) + _repulsion(
            rho, grad, normal, rho0=rho0, gain=k_r, d_c=d_c, side=side, push=0.5 * res
        )
        step = _clamp(f, np.maximum(0.5 * rho, 0.5 * res))
        b[1:-1] += step
        steps += len(step)
        # the shape converges when the bubbles stop moving across the band (sliding along
        # it only re-spaces them)
        moved = float(np.max(np.abs(np.einsum("ij,ij->i", step, normal)))) if len(step) else 0.0
        n_before = len(b)
        b = _rebubble(b, field, d_c, slack, res, cap)
        if moved < tol and len(b) <= n_before:
            break
    logger.debug("elastic_band: %d iterations, %d bubbles", iters, len(b))
    return _result(as_path(b, name="band"), grid, d_c, iters, steps)


def _rebubble(
    b: FloatArray, field: _DistanceField, d_c: float, slack: float, res: float, cap: int
) -> FloatArray:
    """Drop redundant bubbles, then insert bubbles where neighbours' safe bubbles do not
    overlap (at most ``cap`` bubbles)."""
    rho, _ = field(b)
    r = np.maximum(rho - d_c - slack, 0.0)
    # removal: bubble i (interior) is redundant when b_{i-1} and b_{i+1} overlap widely;
    # within a run of consecutive candidates drop every other one (never two neighbours)
    if len(b) > 2:
        far = np.hypot(*(b[2:] - b[:-2]).T)
        cand = np.flatnonzero(far < 0.5 * (r[:-2] + r[2:]))
        if len(cand):
            first = np.concatenate(([True], np.diff(cand) > 1))
            start = np.maximum.accumulate(np.where(first, np.arange(len(cand)), 0))
            drop = cand[(np.arange(len(cand)) - start) % 2 == 0] + 1
            keep = np.ones(len(b), dtype=bool)
            keep[drop] = False
            b, r = b[keep], r[keep]
    gap = np.hypot(*np.diff(b, axis=0).T)
    ins = (gap > r[:-1] + r[1:]) & (gap > res)
    if np.any(ins) and len(b) < cap:
        mids = 0.5 * (b[:-1][ins] + b[1:][ins])
        b = np.insert(b, np.flatnonzero(ins) + 1, mids, axis=0)
    return b


def potential_field(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    *,
    safety_margin: float,
    seed: int = 0,
    max_iters: int = 400,
) -> BaselineResult:
    """Artificial-potential-field deformation of the global path: repulsion only.

    The path is densified to points at most ``res / 2`` apart (its vertices kept exactly).
    Each iteration every interior point is moved by the repulsion
    ``k_r (rho0 - rho) grad(rho)`` for ``rho < rho0`` (``k_r = 1``, ``rho0 = d_c + 2 res``),
    its component along the path removed, the step at most ``res / 2``; there are no springs
    and no anchors. Then a small Laplacian smoothing acts on the *displacements* ``D`` of the
    points near obstacles (``rho < rho0 + res``): ``D_i += 0.25 (D_{i-1} + D_{i+1} - 2 D_i)``,
    so that neighbours move together without a restoring force and points far from every
    obstacle stay on the global path. A segment stretched beyond ``res`` gets a midpoint.
    Stop when no point moves more than ``1e-2 res`` (net of repulsion and smoothing) and
    none was inserted, or at ``max_iters``. When nothing moved (no obstacle within ``rho0``
    of the path), the global path is returned exactly as it was given.

    Examples
    --------
    >>> v = np.zeros((30, 50)); v[14:16, 24:26] = 1
    >>> g = OccupancyGrid(v, resolution=0.1)
    >>> r = potential_field([[0.5, 1.5], [4.5, 1.5]], g, safety_margin=0.3)
    >>> r.safe, r.path[0].tolist(), r.path[-1].tolist()
    (True, [0.5, 1.5], [4.5, 1.5])
    """
    path, d_c = _check(global_path, grid, safety_margin, seed, max_iters)
    bad = _invalid_endpoint(path, grid, d_c)
    if bad is not None:
        return _result(path, grid, d_c, 0, 0, bad)
    if len(grid.points) == 0:
        return _result(path, grid, d_c, 0, 0)
    res = grid.resolution
    field = _DistanceField(grid)
    rho0 = d_c + 2.0 * res
    k_r, beta = 1.0, 0.25
    side = _side(int(seed))
    tol = 1e-2 * res
    base = densify(path, 0.5 * res)  # the points' places on the global path
    disp = np.zeros_like(base)
    iters = steps = 0
    for iters in range(1, max_iters + 1):  # noqa: B007 - the count is reported
        p = base + disp
        rho, grad = field(p[1:-1])
        normal = normals_of(p)[1:-1]
        f = _repulsion(rho, grad, normal, rho0=rho0, gain=k_r, d_c=d_c, side=side, push=0.5 * res)
        step = _clamp(f, np.full(len(f), 0.5 * res))
        before = disp.copy()
        disp[1:-1] += step
        near = rho < rho0 + res
        if np.any(near):
            lap = disp[:-2] + disp[2:] - 2.0 * disp[1:-1]
            disp[1:-1][near] += beta * lap[near]
        steps += len(step)
        moved = float(np.max(np.hypot(*(disp - before).T)))  # net: repulsion and smoothing
        p = base + disp
        gap = np.hypot(*np.diff(p, axis=0).T)
        long = gap > res
        if np.any(long) and len(p) < 20_000:
            at = np.flatnonzero(long) + 1
            base = np.insert(base, at, 0.5 * (base[:-1][long] + base[1:][long]), axis=0)
            disp = np.insert(disp, at, 0.5 * (disp[:-1][long] + disp[1:][long]), axis=0)
        elif moved < tol:
            break
    logger.debug("potential_field: %d iterations, %d points", iters, len(base))
    if not np.any(disp):
        return _result(path, grid, d_c, iters, steps)
    return _result(as_path(base + disp, name="path"), grid, d_c, iters, steps)
