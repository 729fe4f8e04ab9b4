"""Obstacle shapes rasterised onto an occupancy grid.

A cell of the grid gets the weight ``w`` of a shape when its *centre* is inside the shape;
where shapes overlap the cell keeps the largest weight (``max``, not a sum, so a weight stays
in ``(0, c_max]``). The grid geometry is the one of :class:`~rvp_pymunk.environment.OccupancyGrid`:
the centre of cell ``(i, j)`` is ``origin + ((j + 0.5) * res, (i + 0.5) * res)``, row 0 at the
bottom.

Every shape is a small frozen dataclass with

- ``mask(xs, ys)``: a boolean array, true where the point ``(xs, ys)`` is inside the shape
  (``xs`` and ``ys`` broadcast against each other, e.g. a row of x and a column of y);
- ``bounds()``: ``(xmin, xmax, ymin, ymax)``, a box that contains the shape, metres;
- ``area``: the analytic area, square metres;
- ``weight``: the obstacle weight ``eps > 0`` it paints.

Shapes validate themselves: a non-positive radius or size, a NaN coordinate or a polygon with
fewer than three vertices raises :class:`~rvp_pymunk.errors.InputError` naming the shape and
the field.

Examples
--------
>>> g = rasterize([Circle((1.0, 1.0), 0.5)], shape=(20, 20), resolution=0.1, origin=(0, 0))
>>> round(float(g.values.sum()) * 0.1**2, 3)  # 80 cells; pi * 0.5^2 = 0.785
0.8
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import BoolArray, FloatArray, IntArray
from .._shared.validate import finite
from ..core.environment import OccupancyGrid
from ..errors import InputError

__all__ = [
    "Blob",
    "Box",
    "Circle",
    "Polygon",
    "Shape",
    "add_shapes",
    "footprint",
    "rasterize",
]



@runtime_checkable
class Shape(Protocol):
    """What :func:`rasterize` needs of a shape."""

    @property
    def weight(self) -> float:
        """Obstacle weight ``eps > 0`` painted into the cells inside the shape."""
        ...

    def mask(self, xs: ArrayLike, ys: ArrayLike) -> BoolArray:
        """True where the point ``(xs, ys)`` is inside the shape."""
        ...

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of a box containing the shape [m]."""
        ...


# -- validation helpers -------------------------------------------------------------------
def _point(value: object, owner: str, name: str) -> tuple[float, float]:
    try:
        arr = np.array(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"{owner}.{name}: expected (x, y), got {value!r}") from None
    if arr.shape != (2,):
        raise InputError(f"{owner}.{name}: expected two numbers (x, y), got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{owner}.{name}: NaN or infinite coordinate in {value!r}")
    return (float(arr[0]), float(arr[1]))


def _number(value: object, owner: str, name: str) -> float:
    return finite(value, f"{owner}.{name}")


def _positive(value: object, owner: str, name: str) -> float:
    v = _number(value, owner, name)
    if v <= 0:
        raise InputError(f"{owner}.{name}: must be > 0, got {value!r}")
    return v


def _xy(xs: ArrayLike, ys: ArrayLike) -> tuple[FloatArray, FloatArray]:
    x, y = np.broadcast_arrays(np.asarray(xs, dtype=np.float64), np.asarray(ys, dtype=np.float64))
    return x, y


# -- shapes -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Circle:
    """A disc (a tree trunk, a post).

    Parameters
    ----------
    center : (float, float)
        Centre [m].
    radius : float
        Radius [m], > 0.
    weight : float
        Obstacle weight ``eps`` [-], > 0.

    Examples
    --------
    >>> Circle((0.0, 0.0), 1.0).mask([0.5, 1.5], [0.0, 0.0]).tolist()
    [True, False]
    >>> Circle((0.0, 0.0), -1.0)
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: Circle.radius: must be > 0, got -1.0
    """

    center: tuple[float, float]
    radius: float
    weight: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, "Circle", "center"))
        object.__setattr__(self, "radius", _positive(self.radius, "Circle", "radius"))
        object.__setattr__(self, "weight", _positive(self.weight, "Circle", "weight"))

    @property
    def area(self) -> float:
        """``pi r^2`` [m^2]."""
        return math.pi * self.radius**2

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` [m]."""
        (cx, cy), r = self.center, self.radius
        return (cx - r, cx + r, cy - r, cy + r)

    def mask(self, xs: ArrayLike, ys: ArrayLike) -> BoolArray:
        """True where ``(xs, ys)`` is inside the closed disc."""
        x, y = _xy(xs, ys)
        out: BoolArray = np.hypot(x - self.center[0], y - self.center[1]) <= self.radius
        return out


@dataclass(frozen=True)
class Box:
    """A rectangle of size ``(w, h)`` rotated by ``angle`` about its centre (a log, a wall).

    Parameters
    ----------
    center : (float, float)
        Centre [m].
    size : (float, float)
        Width along the box's own x axis and height along its y axis [m], both > 0.
    angle : float
        Counter-clockwise rotation of the box's x axis from the world x axis [rad].
    weight : float
        Obstacle weight ``eps`` [-], > 0.

    Examples
    --------
    >>> b = Box((0.0, 0.0), (4.0, 1.0), angle=math.pi / 2)
    >>> b.mask([0.0, 1.0], [1.5, 0.0]).tolist()
    [True, False]
    """

    center: tuple[float, float]
    size: tuple[float, float] = (1.0, 1.0)
    angle: float = 0.0
    weight: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, "Box", "center"))
        try:
            w, h = self.size
        except (TypeError, ValueError):
            raise InputError(f"Box.size: expected (w, h), got {self.size!r}") from None
        object.__setattr__(
            self, "size", (_positive(w, "Box", "size"), _positive(h, "Box", "size"))
        )
        object.__setattr__(self, "angle", _number(self.angle, "Box", "angle"))
        object.__setattr__(self, "weight", _positive(self.weight, "Box", "weight"))

    @property
    def area(self) -> float:
        """``w h`` [m^2]."""
        return self.size[0] * self.size[1]

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` [m]."""
        c, s = abs(math.cos(self.angle)), abs(math.sin(self.angle))
        hw, hh = 0.5 * self.size[0], 0.5 * self.size[1]
        ex, ey = c * hw + s * hh, s * hw + c * hh
        cx, cy = self.center
        return (cx - ex, cx + ex, cy - ey, cy + ey)

    def mask(self, xs: ArrayLike, ys: ArrayLike) -> BoolArray:
        """True where ``(xs, ys)`` is inside the closed rectangle."""
        x, y = _xy(xs, ys)
        dx, dy = x - self.center[0], y - self.center[1]
        c, s = math.cos(self.angle), math.sin(self.angle)
        u = c * dx + s * dy  # coordinates in the box's own frame
        v = -s * dx + c * dy
        out: BoolArray = (np.abs(u) <= 0.5 * self.size[0]) & (np.abs(v) <= 0.5 * self.size[1])
        return out


@dataclass(frozen=True)
class Polygon:
    """A polygon filled by the even-odd rule (a rock); it may be concave or self-crossing.

    Parameters
    ----------
    vertices : sequence of (float, float)
        At least three vertices [m], in order, not all on one line; the polygon closes
        itself.
    weight : float
        Obstacle weight ``eps`` [-], > 0.

    Examples
    --------
    >>> sq = Polygon([(0, 0), (2, 0), (2, 2), (0, 2)])
    >>> sq.mask([1.0, 3.0], [1.0, 1.0]).tolist(), sq.area
    ([True, False], 4.0)
    """

    vertices: Sequence[Sequence[float]]
    """Stored as a tuple of ``(x, y)`` float tuples."""
    weight: float = 1.0

    def __post_init__(self) -> None:
        try:
            arr = np.array(self.vertices, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(
                f"Polygon.vertices: not a sequence of (x, y) numbers: {self.vertices!r}"
            ) from None
        if arr.ndim != 2 or arr.shape[1] != 2:
            raise InputError(f"Polygon.vertices: expected shape (N, 2), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError("Polygon.vertices: NaN or infinite coordinate")
        if len(arr) < 3:
            raise InputError(f"Polygon.vertices: need at least 3 vertices, got {len(arr)}")
        sv = np.linalg.svd(arr - arr.mean(axis=0), compute_uv=False)
        if not sv[1] > 1e-12 * sv[0]:  # relative to its size: rounding of collinear points
            raise InputError("Polygon.vertices: all on one line (zero area), it would paint "
                             "no obstacle")
        verts = tuple((float(x), float(y)) for x, y in arr)
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "weight", _positive(self.weight, "Polygon", "weight"))

    @property
    def array(self) -> FloatArray:
        """The vertices as a float64 ``(N, 2)`` array."""
        return np.array(self.vertices, dtype=np.float64)

    @property
    def area(self) -> float:
        """Absolute shoelace area [m^2]; the filled area only for a simple polygon."""
        v = self.array
        x, y = v[:, 0], v[:, 1]
        return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` [m]."""
        v = self.array
        return (float(v[:, 0].min()), float(v[:, 0].max()), float(v[:, 1].min()),
                float(v[:, 1].max()))

    def mask(self, xs: ArrayLike, ys: ArrayLike) -> BoolArray:
        """True where ``(xs, ys)`` is inside by the even-odd rule (crossing parity of a ray
        towards +x), vectorised over the points, one pass per edge."""
        x, y = _xy(xs, ys)
        inside = np.zeros(x.shape, dtype=bool)
        v = self.array
        for (x1, y1), (x2, y2) in zip(v, np.roll(v, -1, axis=0), strict=True):
            if y1 == y2:
                continue  # a horizontal edge never crosses the half-open test below
            straddles = (y1 > y) != (y2 > y)
            x_cross = x1 + (y - y1) * ((x2 - x1) / (y2 - y1))
            inside ^= straddles & (x < x_cross)
        return inside


@dataclass(frozen=True)
class Blob:
    """A star-shaped, bush-like blob with a seeded wavy outline.

    Its boundary in polar coordinates about ``center`` is
    ``r(theta) = radius * (1 + roughness * S(theta))`` with
    ``S(theta) = sum_k a_k sin(f_k theta + phi_k)``: three sinusoids, the first of frequency
    ``lobes``, two more of distinct integer frequencies, amplitudes normalised so that
    ``sum a_k = 1`` (hence ``|S| <= 1`` and ``r > 0`` for ``roughness < 1``). Frequencies,
    amplitudes and phases come from ``numpy.random.default_rng(seed)``: the same seed gives
    the same blob.

    Parameters
    ----------
    center : (float, float)
        Centre [m].
    radius : float
        Mean radius [m], > 0.
    lobes : int
        Main number of lobes, in ``[1, 64]``.
    roughness : float
        Relative depth of the lobes, in ``[0, 1)``.
    seed : int
        Seed of the outline, >= 0.
    weight : float
        Obstacle weight ``eps`` [-], > 0 (bushes are soft: below 1).

    Examples
    --------
    >>> b = Blob((0.0, 0.0), 1.0, lobes=5, roughness=0.3, seed=7)
    >>> bool(b.mask(0.0, 0.0)), bool(b.mask(1.4, 0.0))
    (True, False)
    >>> b.radius_at(np.array([0.0])).tolist() == Blob((0, 0), 1.0, 5, 0.3, 7).radius_at(
    ...     np.array([0.0])).tolist()
    True
    """

    center: tuple[float, float]
    radius: float
    lobes: int = 5
    roughness: float = 0.3
    seed: int = 0
    weight: float = 1.0
    _terms: tuple[tuple[float, float, float], ...] = field(
        init=False, repr=False, compare=False, default=()
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _point(self.center, "Blob", "center"))
        object.__setattr__(self, "radius", _positive(self.radius, "Blob", "radius"))
        if isinstance(self.lobes, bool) or not isinstance(self.lobes, int | np.integer):
            raise InputError(f"Blob.lobes: expected an integer, got {self.lobes!r}")
        if not 1 <= self.lobes <= 64:
            raise InputError(f"Blob.lobes: must be in [1, 64], got {self.lobes!r}")
        object.__setattr__(self, "lobes", int(self.lobes))
        rough = _number(self.roughness, "Blob", "roughness")
        if not 0 <= rough < 1:
            raise InputError(f"Blob.roughness: must be in [0, 1), got {self.roughness!r}")
        object.__setattr__(self, "roughness", rough)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise InputError(f"Blob.seed: expected an integer, got {self.seed!r}")
        if self.seed < 0:
            raise InputError(f"Blob.seed: must be >= 0, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "weight", _positive(self.weight, "Blob", "weight"))
        object.__setattr__(self, "_terms", self._make_terms())

    def _make_terms(self) -> tuple[tuple[float, float, float], ...]:
        rng = np.random.default_rng(self.seed)
        candidates = [f for f in range(2, 3 * self.lobes + 3) if f != self.lobes]
        extra = rng.choice(candidates, size=2, replace=False)
        freqs = [self.lobes, int(extra[0]), int(extra[1])]
        amps = np.concatenate(([1.0], rng.uniform(0.2, 0.5, size=2)))
        amps = amps / amps.sum()
        phases = rng.uniform(0.0, 2.0 * math.pi, size=3)
        return tuple(
            (float(f), float(a), float(p)) for f, a, p in zip(freqs, amps, phases, strict=True)
        )

    def radius_at(self, theta: ArrayLike) -> FloatArray:
        """Boundary radius ``r(theta)`` [m] at polar angle ``theta`` [rad]."""
        t = np.asarray(theta, dtype=np.float64)
        s = np.zeros_like(t)
        for f, a, p in self._terms:
            s = s + a * np.sin(f * t + p)
        out: FloatArray = self.radius * (1.0 + self.roughness * s)
        return out

    @property
    def area(self) -> float:
        """``0.5 * integral r(theta)^2 dtheta = pi R^2 (1 + roughness^2 sum a_k^2 / 2)``
        [m^2] (the frequencies are distinct, so cross terms vanish)."""
        sq = sum(a * a for _, a, _ in self._terms)
        return math.pi * self.radius**2 * (1.0 + 0.5 * self.roughness**2 * sq)

    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` [m]."""
        r = self.radius * (1.0 + self.roughness)
        cx, cy = self.center
        return (cx - r, cx + r, cy - r, cy + r)

    def mask(self, xs: ArrayLike, ys: ArrayLike) -> BoolArray:
        """True where ``(xs, ys)`` is inside the closed blob."""
        x, y = _xy(xs, ys)
        dx, dy = x - self.center[0], y - self.center[1]
        out: BoolArray = np.hypot(dx, dy) <= self.radius_at(np.arctan2(dy, dx))
        return out


# -- rasterisation ------------------------------------------------------------------------
def _geometry(
    shape: tuple[int, int], resolution: float, origin: ArrayLike
) -> tuple[tuple[int, int], float, FloatArray]:
    try:
        h, w = (int(shape[0]), int(shape[1]))
    except (TypeError, ValueError, IndexError):
        raise InputError(f"shape: expected (rows, columns), got {shape!r}") from None
    if h < 1 or w < 1:
        raise InputError(f"shape: expected positive (rows, columns), got {shape!r}")
    res = _positive(resolution, "grid", "resolution")
    org = np.array(_point(origin, "grid", "origin"), dtype=np.float64)
    return (h, w), res, org


def _window(
    s: Shape, shape: tuple[int, int], res: float, org: FloatArray
) -> tuple[slice, slice, BoolArray] | None:
    """Rows and columns whose centres may lie inside ``s``, and the mask over them."""
    xmin, xmax, ymin, ymax = s.bounds()
    h, w = shape

    def index(v: float, o: float, n: int) -> float:
        # cell j has its centre at o + (j + 0.5) res; a shape far larger than the grid (a
        # radius of 1e308, say) overflows to an infinite index: clamp it to just outside
        with np.errstate(over="ignore", invalid="ignore"):
            t = float((np.float64(v) - o) / res - 0.5)
        return min(max(t, -2.0), n + 2.0)

    j0 = max(0, math.ceil(index(xmin, org[0], w) - 1e-9))
    j1 = min(w, math.floor(index(xmax, org[0], w) + 1e-9) + 1)
    i0 = max(0, math.ceil(index(ymin, org[1], h) - 1e-9))
    i1 = min(h, math.floor(index(ymax, org[1], h) + 1e-9) + 1)
    if j0 >= j1 or i0 >= i1:
        return None
    xs = org[0] + (np.arange(j0, j1) + 0.5) * res
    ys = org[1] + (np.arange(i0, i1) + 0.5) * res
    m = np.asarray(s.mask(xs[None, :], ys[:, None]), dtype=bool)
    return slice(i0, i1), slice(j0, j1), m


def _paint(values: FloatArray, shapes: Iterable[Shape], res: float, org: FloatArray,
           unmarked: Callable[[int, Shape], None] | None = None) -> None:
    h, w = values.shape
    for k, s in enumerate(shapes):
        if not isinstance(s, Shape):
            raise InputError(f"shapes: {s!r} is not a shape (needs mask, bounds, weight)")
        win = _window(s, (h, w), res, org)
        if win is None or not win[2].any():
            if unmarked is not None:
                unmarked(k, s)
            continue
        rows, cols, m = win
        sub = values[rows, cols]
        np.maximum(sub, np.where(m, float(s.weight), 0.0), out=sub)


def footprint(
    obj: Shape, *, shape: tuple[int, int], resolution: float, origin: ArrayLike
) -> tuple[IntArray, IntArray]:
    """Row and column indices of the cells of a grid whose centres are inside ``obj``.

    Examples
    --------
    >>> i, j = footprint(Circle((0.3, 0.1), 0.15), shape=(2, 5), resolution=0.2, origin=(0, 0))
    >>> i.tolist(), j.tolist()
    ([0], [1])
    """
    geom, res, org = _geometry(shape, resolution, origin)
    win = _window(obj, geom, res, org)
    if win is None:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty.copy()
    rows, cols, m = win
    i, j = np.nonzero(m)
    return (i + rows.start).astype(np.intp), (j + cols.start).astype(np.intp)


def rasterize(
    shapes: Sequence[Shape] | Iterable[Shape],
    *,
    shape: tuple[int, int],
    resolution: float,
    origin: ArrayLike = (0.0, 0.0),
) -> OccupancyGrid:
    """A new grid, empty but for ``shapes`` (overlaps keep the largest weight).

    Parameters
    ----------
    shapes : iterable of Shape
        The obstacles.
    shape : (int, int)
        ``(rows, columns)`` of the grid.
    resolution : float
        Cell size [m].
    origin : (float, float)
        Lower-left corner of cell ``(0, 0)`` [m].

    Examples
    --------
    >>> g = rasterize([Box((0.5, 0.5), (0.6, 0.6), weight=0.5), Circle((0.5, 0.5), 0.1)],
    ...               shape=(5, 5), resolution=0.2)
    >>> g.values[1:4, 1:4].tolist()
    [[0.5, 0.5, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 0.5]]
    """
    geom, res, org = _geometry(shape, resolution, origin)
    values = np.zeros(geom, dtype=np.float64)
    _paint(values, shapes, res, org)
    return OccupancyGrid(values, resolution=res, origin=org)


def add_shapes(grid: OccupancyGrid, shapes: Sequence[Shape] | Iterable[Shape], *,
               unmarked: Callable[[int, Shape], None] | None = None) -> OccupancyGrid:
    """A copy of ``grid`` with ``shapes`` painted on (cell-wise max with what is there).

    The copy keeps what the safety checks measure to (:attr:`OccupancyGrid.sensed`): the
    occupied cells' centres or squares, as ``grid``; for a grid with exact points, those
    points and the centre of every cell a shape paints. ``unmarked(k, shape)``, if given,
    is called for each shape (``k`` its index) whose footprint holds no cell centre of the
    grid, in order, before the copy is made (it may raise).

    Examples
    --------
    >>> g = OccupancyGrid([[0.0, 0.7]], resolution=1.0)
    >>> add_shapes(g, [Circle((1.5, 0.5), 0.2, weight=0.4)]).values.tolist()
    [[0.0, 0.7]]
    """
    res, org = grid.resolution, np.asarray(grid.origin, dtype=np.float64)
    if grid.sensed != "points":
        values = np.array(grid.values, dtype=np.float64)
        _paint(values, shapes, res, org, unmarked)
        return OccupancyGrid(values, resolution=res, origin=org, cells=grid.cells)
    # a grid that keeps exact points (a point cloud, a rotated ROS map): the checks measure to
    # them, so the shapes must join them, or a path is judged against a world without the
    # shapes' cells: each painted cell's centre becomes a point, of the shape's weight there
    paint = np.zeros(grid.shape)
    _paint(paint, shapes, res, org, unmarked)
    i, j = np.nonzero(paint > 0)
    centres = org + (np.column_stack((j, i)) + 0.5) * res
    return OccupancyGrid(np.maximum(grid.values, paint), resolution=res, origin=org,
                         points=np.vstack((grid.points, centres)),
                         point_weights=np.concatenate((grid.weights, paint[i, j])))
