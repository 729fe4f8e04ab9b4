"""A simulated planar laser: beams cast into the true map and the moving obstacles.

:class:`LaserModel` turns a pose into a :class:`~rvp_pymunk.io.laser.Scan`, the same type
the log readers return, so a simulated scan is planned against exactly like a recorded one.

Geometry
    An occupied cell (``eps > 0``) is its whole square. A beam's range is the distance to
    the first boundary of an occupied square it crosses: an exact grid traversal
    (Amanatides-Woo), vectorised over the beams, that visits every vertical and horizontal
    grid line the beam crosses within ``max_range`` and keeps the nearest crossing into an
    occupied cell. What lies behind is occluded. Cells outside the grid are free. A beam
    through a corner shared by a free and an occupied cell may report either cell; its return
    is on the occupied square's boundary either way (within rounding).
Moving obstacles
    :class:`~rvp_pymunk.io.moving.MovingCircle` at their position at the scan's time, hit
    analytically (ray-circle); a beam returns the nearer of the map and the circles.
No return
    A beam that hits nothing within ``max_range`` has range ``inf``; one that hits within
    ``range_min`` (a laser inside an obstacle) is below ``range_min``, no return by the
    :mod:`~rvp_pymunk.io.laser` convention too.
Ranges
    float64, not rounded to float32 (as :mod:`~rvp_pymunk.io.laser` readers do), so that a
    return lies exactly on the obstacle's boundary; ``noise`` adds Gaussian range noise from
    the model's own generator, seeded by ``seed``.

Examples
--------
>>> import numpy as np
>>> from rvp_pymunk import OccupancyGrid
>>> v = np.zeros((20, 20)); v[8:12, 15:17] = 1          # a wall at x in [1.5, 1.7]
>>> g = OccupancyGrid(v, 0.1)
>>> s = LaserModel(beams=4, max_range=5.0).scan(g, (1.0, 1.0, 0.0))
>>> s.angles.tolist() == [-np.pi, -np.pi / 2, 0.0, np.pi / 2]
True
>>> [round(float(r), 9) for r in s.ranges]                 # only the beam along +x hits
[inf, inf, 0.5, inf]
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from ..core.environment import OccupancyGrid
from ..errors import InputError
from ..io.laser import MAX_BEAMS, Scan
from ..io.moving import MovingCircle

__all__ = ["LaserModel", "cast_circles", "cast_grid"]


def cast_grid(occupied: np.ndarray, resolution: float, origin: ArrayLike, xy: ArrayLike,
              angles: ArrayLike, max_range: float) -> FloatArray:
    """Range of each beam from ``xy`` at world ``angles`` to the first occupied square.

    Parameters
    ----------
    occupied : (h, w) bool array
        Row 0 at the bottom (``origin``), as :class:`~rvp_pymunk.OccupancyGrid`.
    resolution : float
        Cell size [m].
    origin : (2,) array_like
        World position of the grid's lower-left corner [m].
    xy : (2,) array_like
        The beams' common start [m].
    angles : (n,) array_like
        World angles of the beams [rad].
    max_range : float
        Crossings beyond are not looked at [m]; ``inf`` is the whole grid.

    Returns
    -------
    (n,) float64 array
        Distance along each beam to its first crossing into an occupied cell (0 if ``xy``
        is in one), ``inf`` if none within ``max_range``.
    """
    occ = np.asarray(occupied, dtype=bool)
    h, w = occ.shape
    res = float(resolution)
    pxy = np.asarray(xy, dtype=np.float64).reshape(-1)
    org = np.asarray(origin, dtype=np.float64).reshape(-1)
    ox = float(pxy[0]) - float(org[0])
    oy = float(pxy[1]) - float(org[1])
    a = np.asarray(angles, dtype=np.float64).reshape(-1)
    out = np.full(len(a), np.inf)
    j0, i0 = math.floor(ox / res), math.floor(oy / res)
    if 0 <= i0 < h and 0 <= j0 < w and occ[i0, j0]:
        return np.zeros(len(a))
    big = float(max_range) if max_range > 0 else 0.0
    # one free cell of padding all round: indices clipped to [-1, n] land in it
    padded = np.zeros((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = occ
    flat = padded.ravel()
    stride = w + 2
    axes = []
    for o, c0, n_lines, o2, n_other, dd, d2 in (
            (ox, j0, w, oy, h, np.cos(a), np.sin(a)), (oy, i0, h, ox, w, np.sin(a), np.cos(a))):
        idx = np.flatnonzero(dd != 0)
        pos = dd[idx] > 0
        first = np.where(pos, c0 + 1, c0)                       # first line crossed
        t0 = (first * res - o) / dd[idx]                         # its distance
        dt = res / np.abs(dd[idx])                               # between lines
        step = np.where(pos, 1, -1)
        # lines up to the grid's far edge (and at most max_range / res + 1)
        need = max(n_lines - c0, c0 + 1, 1)
        if math.isfinite(big):
            need = min(need, int(math.ceil(big / res)) + 2)
        axes.append((idx, first, t0, dt, step, o2, n_other, d2[idx], n_lines, need))
    chunk = 16
    k0 = 0
    while True:
        busy = False
        for axis, (idx, first, t0, dt, step, o2, n_other, d2, n_lines, need) in enumerate(axes):
            if k0 >= need:
                continue
            # beams whose next crossing on this axis is nearer than their best hit so far
            live = np.flatnonzero(t0 + k0 * dt < np.minimum(out[idx], big))
            if not len(live):
                continue
            busy = True
            b = idx[live]
            k = np.arange(k0, min(k0 + chunk, need), dtype=np.int64)[None, :]
            t = t0[live, None] + k * dt[live, None]
            line = first[live, None] + k * step[live, None]
            cell = np.clip(np.where(step[live, None] > 0, line, line - 1), -1, n_lines)
            other = np.clip(np.floor((o2 + t * d2[live, None]) / res), -1, n_other
                            ).astype(np.int64)
            flat_i = ((other + 1) * stride + cell + 1 if axis == 0
                      else (cell + 1) * stride + other + 1)
            hit = flat[flat_i] & (t < big)
            best = np.where(hit, t, np.inf).min(axis=1)
            out[b] = np.minimum(out[b], best)
        if not busy:
            return out
        k0 += chunk
        chunk *= 2  # near hits end most beams early; the rest go in ever fewer, larger steps


def cast_circles(xy: ArrayLike, angles: ArrayLike, centres: ArrayLike, radii: ArrayLike
                 ) -> FloatArray:
    """Range of each beam from ``xy`` to the nearest circle (ray-circle, exact); ``inf``
    for none, 0 for a start inside a circle."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1)[:2]
    a = np.asarray(angles, dtype=np.float64).reshape(-1)
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    out = np.full(len(a), np.inf)
    if not len(c):
        return out
    d = np.column_stack((np.cos(a), np.sin(a)))           # (n, 2)
    rel = c - p                                            # (m, 2)
    b = d @ rel.T                                          # (n, m): projection of centres
    cc = np.einsum("ij,ij->i", rel, rel) - r**2            # (m,): > 0 outside
    disc = b**2 - cc[None, :]
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    t = np.where((disc >= 0) & (t >= 0), t, np.inf)
    t = np.where((cc <= 0)[None, :], 0.0, t)               # inside: 0
    return np.asarray(t.min(axis=1), dtype=np.float64)


class LaserModel:
    """A planar laser of ``beams`` beams over ``fov`` radians (see the module docstring).

    Parameters
    ----------
    beams : int
        Number of beams, in [1, :data:`~rvp_pymunk.io.laser.MAX_BEAMS`] (100,000).
    fov : float
        Field of view [rad], in (0, 2 pi]. A full circle has beams ``2 pi / beams`` apart,
        one of them at angle 0 (the heading) and the rest symmetric about it: from ``-pi``
        for an even count, from ``-(beams - 1) pi / beams`` for an odd one. A smaller field
        spans ``[-fov / 2, fov / 2]`` with both ends (an odd count has a beam at 0). A single
        beam points along the heading (angle 0) for any ``fov``.
    max_range : float
        Beyond is no return (``inf``) [m].
    range_min : float
        Returns nearer are no return [m].
    noise : float
        Standard deviation of Gaussian range noise [m], 0 for exact ranges.
    seed : int
        Seed of the noise generator (the only randomness).
    """

    def __init__(self, beams: int = 360, fov: float = 2.0 * math.pi, max_range: float = 8.0,
                 range_min: float = 0.05, noise: float = 0.0, seed: int = 0) -> None:
        if isinstance(beams, bool) or not isinstance(beams, int) or not 1 <= beams <= MAX_BEAMS:
            raise InputError(f"beams: must be an integer in [1, {MAX_BEAMS:,}], got {beams!r}")
        if isinstance(fov, bool) or not (isinstance(fov, int | float) and math.isfinite(fov)
                                         and 0 < fov <= 2.0 * math.pi + 1e-12):
            raise InputError(f"fov: must be in (0, 2 pi] radians, got {fov!r}")
        if not (max_range > 0) or math.isnan(max_range):
            raise InputError(f"max_range: must be > 0, got {max_range!r}")
        if not (math.isfinite(range_min) and 0 <= range_min < max_range):
            raise InputError(f"range_min: must be in [0, max_range), got {range_min!r}")
        if not (math.isfinite(noise) and noise >= 0):
            raise InputError(f"noise: must be >= 0, got {noise!r}")
        self.beams, self.fov = beams, float(min(fov, 2.0 * math.pi))
        self.max_range, self.range_min, self.noise = float(max_range), float(range_min), float(noise)
        self._rng = np.random.default_rng(seed)
        if beams == 1:
            self.angle_min, self.angle_increment = 0.0, 0.0
        elif self.fov >= 2.0 * math.pi - 1e-12:
            # beam beams // 2 is at 0: centred on the heading for even and odd counts alike
            self.angle_increment = 2.0 * math.pi / beams
            self.angle_min = -(beams // 2) * self.angle_increment
        else:
            self.angle_min, self.angle_increment = -self.fov / 2.0, self.fov / (beams - 1)

    @property
    def angles(self) -> FloatArray:
        """``(beams,)``: beam angles in the laser frame [rad]."""
        out: FloatArray = self.angle_min + np.arange(self.beams, dtype=np.float64) * self.angle_increment
        return out

    def scan(self, grid: OccupancyGrid, pose: ArrayLike, moving: Sequence[MovingCircle] = (),
             *, t: float = 0.0, index: int = 0) -> Scan:
        """The scan from ``pose`` (x, y[, theta]) into ``grid`` and ``moving`` at time ``t``.

        Raises
        ------
        InputError
            For a pose that is not 2 or 3 finite numbers.
        """
        p = np.asarray(pose, dtype=np.float64).reshape(-1)
        if p.shape not in ((2,), (3,)) or not np.all(np.isfinite(p)):
            raise InputError(f"pose: expected finite (x, y) or (x, y, theta), got {pose!r}")
        if p.shape == (2,):
            p = np.r_[p, 0.0]
        world = p[2] + self.angles
        r = cast_grid(grid.values > 0, grid.resolution, grid.origin, p[:2], world,
                      self.max_range)
        if moving:
            cen = np.array([m.position(t) for m in moving])
            rad = np.array([m.radius for m in moving])
            r = np.minimum(r, cast_circles(p[:2], world, cen, rad))
        if self.noise > 0:
            r = r + self._rng.normal(0.0, self.noise, size=r.shape)
        r = np.where(r < self.max_range, r, np.inf)
        return Scan(index=index, stamp=float(t), pose=p, angle_min=self.angle_min,
                    angle_increment=self.angle_increment, ranges=r, range_min=self.range_min,
                    range_max=self.max_range, kind="simulated")
