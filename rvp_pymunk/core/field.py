"""The obstacle force field (paper eq. obj_force), computed once per grid and parameter set.

For a mass at ``x`` and a sensed point ``c`` of weight ``eps`` at distance ``r = |x - c|``
the force is repulsive, directed from ``c`` to ``x``, of magnitude ``a2 eps f(r)`` for
``r <= r_c`` (0 beyond), where ``f`` is a force law (:mod:`rvp_pymunk.core.forcelaw`; the
paper's by default:

    f(r) = 1 / r**n                         for r <= a1
    f(r) = exp(-(r - a1) / a3) / r**n       for a1 < r),

integrated over the sensed region in polar coordinates. On a grid the integral ``dr dtheta``
becomes a sum over cells with weight ``res**2 / r`` (the polar Jacobian), and ``r`` is clamped
below at ``res / 2``. The sum is linear in ``eps`` and in ``a2``: it is the convolution of the
grid with one vector kernel, sampled bilinearly at the masses. The convolution is done by FFT,
or, when the grid has few obstacle cells (a laser scan's returns), as the direct sum of one
kernel per cell, whichever is cheaper (:func:`direct_is_cheaper`); the two agree to round-off
(about ``1e-14`` of the largest value). The field
uses ``min(eps, c_max)`` (:data:`~rvp_pymunk.core.environment.C_MAX`): the paper bounds the
weights, and an unbounded weight (1e6, say) would fling the string off the map. Heavier cells
are still obstacles for every safety check. The field sums over the raster's cells only
(exact points of a point-cloud grid, and points outside its raster, do not enter it).

Sign convention: :func:`kernel` and every field value are the force *on the mass*.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.signal import fftconvolve

from .._shared.types import FloatArray
from .environment import C_MAX, OccupancyGrid
from .forcelaw import ForceLaw, PaperLaw, force_profile

__all__ = ["STACKED_POINTS", "ObstacleField", "brute_force_field", "direct_is_cheaper", "force_profile",
           "kernel"]


def _law(law: ForceLaw | None, a1: float | None, a3: float | None, n: float | None) -> ForceLaw:
    """``law``, or the paper's law of ``(a1, a3, n)``."""
    if law is not None:
        return law
    if a1 is None or a3 is None or n is None:
        raise TypeError("give a force law, or all of a1, a3 and n for the paper's")
    return PaperLaw(a1=a1, a3=a3, n=n)


def kernel(
    offsets: FloatArray, *, res: float, cutoff: float, law: ForceLaw | None = None,
    a1: float | None = None, a2: float = 1.0, a3: float | None = None, n: float | None = None,
) -> FloatArray:
    """Force on a mass at offset ``x - c`` from a cell of unit weight, shape ``(..., 2)``:
    ``a2 f(r) res^2 / r`` (the polar Jacobian) toward the mass, for the force ``law`` (or the
    paper's law of ``a1, a3, n``).

    ``r`` is clamped below at ``res / 2``; a cell exactly under the mass gives no force
    (closer than ``1e-9 res``: its direction is undefined).
    """
    f = _law(law, a1, a3, n)
    r = np.hypot(offsets[..., 0], offsets[..., 1])
    rc = np.maximum(r, 0.5 * res)
    mag = a2 * np.where(rc <= cutoff, f(rc), 0.0) * res**2 / rc
    mag = np.where(r <= cutoff, mag, 0.0)
    # a mass (numerically) on the cell centre gets no force: its direction is undefined
    on = r <= 1e-9 * res
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(on[..., None], 0.0, offsets / np.where(on, 1.0, r)[..., None])
    out: FloatArray = mag[..., None] * unit
    return out


def brute_force_field(
    grid: OccupancyGrid,
    points: ArrayLike,
    *,
    cutoff: float,
    law: ForceLaw | None = None,
    a1: float | None = None,
    a2: float = 1.0,
    a3: float | None = None,
    n: float | None = None,
) -> FloatArray:
    """The field at ``points`` as a direct sum over obstacle cells (the test oracle)."""
    fl = _law(law, a1, a3, n)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    out = np.zeros_like(p)
    src, w = grid.cell_points, np.minimum(grid.cell_weights, C_MAX)
    for k in range(len(p)):
        f = kernel(p[k] - src, res=grid.resolution, law=fl, a2=a2, cutoff=cutoff)
        out[k] = (w[:, None] * f).sum(axis=0)
    return out


STACKED_POINTS = 48
"""Up to this many points :meth:`ObstacleField.sample` interpolates both components in one
call (faster for short strings, slower for long ones: eight corners instead of four)."""


def _public_bilinear(values: FloatArray, coords: FloatArray) -> FloatArray:
    """Bilinear interpolation of ``values`` at ``coords`` (one row per axis), zero outside:
    ``scipy.ndimage.map_coordinates`` with ``order=1, mode="constant", cval=0``."""
    out: FloatArray = ndimage.map_coordinates(values, coords, order=1, mode="constant",
                                              cval=0.0, prefilter=False)
    return out


def _fast_bilinear() -> Callable[[FloatArray, FloatArray], FloatArray] | None:
    """:func:`_public_bilinear` without ``map_coordinates``' per-call checks and dispatch
    (half of its 10 us at a short string's size): the very C routine it calls, with the
    arguments it passes for these options (scipy 1.11-1.17). None, and the public function
    is used, if that routine is not there or does not give the public function's bits on a
    probe of both ranks and points inside, on the edge and outside."""
    try:
        from scipy.ndimage import _nd_image, _ni_support

        code = _ni_support._extend_mode_to_code("constant")
        transform = _nd_image.geometric_transform

        def fast(values: FloatArray, coords: FloatArray) -> FloatArray:
            if values.dtype != np.float64 or values.ndim != len(coords):
                return _public_bilinear(values, coords)  # its checks and its output dtype
            out = np.empty(coords.shape[1:])
            transform(values, None, coords, None, None, out, 1, code, 0.0, 0, None, None)
            return out

        rng = np.random.default_rng(0)
        for shape in ((7, 9), (2, 7, 9)):
            values = rng.normal(size=shape)
            coords = rng.uniform(-2.0, 10.0, size=(len(shape), 64))
            coords[:, :4] = np.array(shape)[:, None] - 1.0  # the last node, exactly
            if not np.array_equal(fast(values, coords), _public_bilinear(values, coords)):
                return None
        return fast
    except Exception:  # any failure of a private routine: the public one
        return None


_BILINEAR = _fast_bilinear() or _public_bilinear
"""How :meth:`ObstacleField.sample` interpolates (``tests/test_field.py`` checks both)."""


def direct_is_cheaper(cells: int, kernel_side: int, size: int) -> bool:
    """Whether the direct sum of ``cells`` kernels of ``kernel_side``^2 values costs less
    than an FFT convolution over ``size`` values (per component). Measured on this
    project's machine (docs/performance.md): a cell costs about 5 us of Python plus 1.5 ns per
    kernel value, an FFT about 80 ns per value of the padded grid."""
    return cells * (4000 + kernel_side * kernel_side) < 50 * size


def _convolve(eps: FloatArray, ker: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``fftconvolve(eps, ker[..., c], mode="same")`` for both components ``c``, or
    :func:`_direct_sum` when that is cheaper."""
    if direct_is_cheaper(int(np.count_nonzero(eps)), ker.shape[0], eps.size):
        return _direct_sum(eps, ker)
    return (fftconvolve(eps, ker[..., 0], mode="same"),
            fftconvolve(eps, ker[..., 1], mode="same"))


def _direct_sum(eps: FloatArray, ker: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The "same" convolution of ``eps`` with both components of the odd square kernel
    ``ker`` as a sum of one kernel per nonzero cell. ``eps`` is padded by more than the
    kernel's radius, so every kernel placed on one of its nonzero cells lies inside it."""
    ii, jj = np.nonzero(eps)
    rad = ker.shape[0] // 2
    # both components at once: one slice addition per cell into a (2, H, W) array, whose
    # two planes are the contiguous fx and fy; a weight of 1 (every laser return) adds the
    # kernel itself (1.0 * k is k: the same bits)
    kk = np.ascontiguousarray(np.moveaxis(ker, -1, 0))
    f = np.zeros((2, *eps.shape))
    for a, b, w in zip(ii.tolist(), jj.tolist(), eps[ii, jj].tolist(), strict=True):
        block = f[:, a - rad : a + rad + 1, b - rad : b + rad + 1]
        if w == 1.0:
            block += kk
        else:
            block += w * kk
    return f[0], f[1]


def _far(eps: FloatArray, res: float, clearance: float) -> NDArray[np.bool_]:
    """Nodes at least ``clearance`` [m] from every obstacle cell (``eps > 0``): the distance
    transform's test, or :func:`_far_by_discs` when that is cheaper (the same answer)."""
    if not math.isfinite(clearance):
        return np.zeros(eps.shape, dtype=bool)  # every node is a finite way from a cell
    rad = int(math.ceil(clearance / res))
    if direct_is_cheaper(int(np.count_nonzero(eps > 0)), 2 * rad + 1, eps.size):
        return _far_by_discs(eps, res, clearance)
    far: NDArray[np.bool_] = ndimage.distance_transform_edt(eps <= 0) * res >= clearance
    return far


def _far_by_discs(eps: FloatArray, res: float, clearance: float) -> NDArray[np.bool_]:
    """:func:`_far` as the complement of a disc around each obstacle cell: the distance
    transform's own float expression (``sqrt(di^2 + dj^2) res``) on the cell offsets, so
    the same nodes."""
    ii, jj = np.nonzero(eps > 0)
    rad = int(math.ceil(clearance / res))
    k = np.arange(-rad, rad + 1, dtype=np.float64)
    disc = np.sqrt(k[:, None] ** 2 + k[None, :] ** 2) * res < clearance
    near = np.zeros(eps.shape, dtype=bool)
    h, w = eps.shape
    for a, b in zip(ii.tolist(), jj.tolist(), strict=True):
        a0, b0 = max(0, a - rad), max(0, b - rad)
        a1, b1 = min(h, a + rad + 1), min(w, b + rad + 1)
        near[a0:a1, b0:b1] |= disc[a0 - a + rad : a1 - a + rad, b0 - b + rad : b1 - b + rad]
    out: NDArray[np.bool_] = ~near
    return out


@dataclass(frozen=True)
class ObstacleField:
    """The force field of one grid for one force law and cutoff ``r_c``, per unit ``a2``.

    ``fx, fy`` hold the force at the centres of a grid padded by the cutoff on every side
    (so masses outside the grid still feel obstacles near its edge, and beyond the padding
    the field is exactly zero). The field is linear in ``a2``: :meth:`sample` takes it as a
    scale, so one convolution serves every iteration that only changes ``a2``.
    """

    fx: FloatArray
    fy: FloatArray
    origin: FloatArray  # lower-left corner of padded cell (0, 0)
    res: float
    stiffness: float
    """Largest gradient ``|dF/dx|`` of the field, per unit ``a2`` [N/m], over the nodes at
    least ``stiff_clearance`` from every obstacle cell (all nodes when 0)."""

    @classmethod
    def compute(
        cls,
        grid: OccupancyGrid,
        *,
        cutoff: float,
        law: ForceLaw | None = None,
        a1: float | None = None,
        a3: float | None = None,
        n: float | None = None,
        stiff_clearance: float = 0.0,
    ) -> ObstacleField:
        """Convolve the grid with the kernel of unit gain ``a2 = 1`` of the force ``law``
        (or of the paper's law of ``a1, a3, n``).

        ``stiff_clearance`` [m] leaves out of :attr:`stiffness` the nodes closer than that to
        an obstacle cell: at and inside obstacle cells the clamped field is far stiffer than
        where a settled string lies. The field is bounded, so an explicit step that is too
        long there only kicks a mass out; the springs, the unbounded forces, keep their bound.
        """
        res = grid.resolution
        rad = int(math.ceil(cutoff / res))
        pad = rad + 1
        # weights above c_max push no harder (they stay obstacles for the safety checks)
        eps = np.pad(np.minimum(grid.values, C_MAX), pad)
        origin = grid.origin - pad * res
        if not np.any(eps > 0):
            z = np.zeros_like(eps)
            return cls(z, z.copy(), origin, res, 0.0)
        k = np.arange(-rad, rad + 1) * res
        off = np.stack(np.meshgrid(k, k, indexing="xy"), axis=-1)  # off[p, q] = (x_q, y_p)
        ker = kernel(off, res=res, law=_law(law, a1, a3, n), cutoff=cutoff)
        fx, fy = _convolve(eps, ker)
        # FFT round-off leaves ~1e-16 noise where the field is exactly zero; remove it
        ax, ay = np.abs(fx), np.abs(fy)
        tol = 1e-12 * max(float(ax.max()), float(ay.max()), 1e-300)
        fx[ax < tol] = 0.0
        fy[ay < tol] = 0.0
        # |dF/dx| per node from one-sided differences (x along axis 1, y along axis 0)
        gx = np.abs(np.diff(fx, axis=1))[:-1, :]
        gy = np.abs(np.diff(fy, axis=0))[:, :-1]
        cx = np.abs(np.diff(fx, axis=0))[:, :-1]
        cy = np.abs(np.diff(fy, axis=1))[:-1, :]
        grad = (np.maximum(gx, gy) + np.maximum(cx, cy)) / res
        if stiff_clearance > 0:
            far = _far(eps, res, stiff_clearance)
            # a difference spans two nodes: both must be far
            far = far[:-1, :-1] & far[1:, :-1] & far[:-1, 1:] & far[1:, 1:]
            grad = np.where(far, grad, 0.0)
        stiff = float(grad.max(initial=0.0))
        return cls(fx, fy, origin, res, stiff)

    @functools.cached_property
    def _stacked(self) -> FloatArray:
        """``fx`` and ``fy`` as one ``(2, H, W)`` array, for :meth:`sample` of short strings."""
        return np.ascontiguousarray(np.stack((self.fx, self.fy)))

    def sample(self, points: FloatArray, scale: float = 1.0) -> FloatArray:
        """Bilinear interpolation of ``scale`` times the field at ``points``, ``(N, 2)``.

        Outside the padded grid the force is zero (the padding is wider than the cutoff,
        so the field is already zero at its edge). Up to :data:`STACKED_POINTS` points, both
        components come from one interpolation of the stacked field at the integer third
        coordinates 0 and 1: the same bits as two interpolations, with one call's overhead
        (most of the cost of a short string's step).
        """
        n = len(points)
        # (p - (o + res / 2)) / res per axis, rows (y) first
        coords = (points[:, ::-1].T - self.node0) * (1.0 / self.res)
        if n <= STACKED_POINTS:
            c3 = np.empty((3, 2 * n))
            c3[0].reshape(n, 2)[:] = (0.0, 1.0)  # both components of a point side by side
            c3[1:].reshape(2, n, 2)[:] = coords[:, :, None]
            out: FloatArray = _BILINEAR(self._stacked, c3).reshape(n, 2)
        else:
            out = np.empty((n, 2))
            out[:, 0] = _BILINEAR(self.fx, coords)
            out[:, 1] = _BILINEAR(self.fy, coords)
        out *= scale
        return out

    @functools.cached_property
    def node0(self) -> FloatArray:
        """The position of node ``(0, 0)``, ``(2, 1)``: its y, then its x."""
        half = 0.5 * self.res
        return np.array([[self.origin[1] + half], [self.origin[0] + half]])

    def at_nodes(self, grid: OccupancyGrid) -> FloatArray:
        """The field at the original grid's cell centres, ``(H, W, 2)`` (unit gain)."""
        pad = int(round((grid.origin[0] - self.origin[0]) / self.res))
        h, w = grid.shape
        sl = (slice(pad, pad + h), slice(pad, pad + w))
        return np.stack((self.fx[sl], self.fy[sl]), axis=-1)
