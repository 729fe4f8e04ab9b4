"""Seeded, reproducible benchmark scenarios: an unstructured outdoor site and a global path.

A scenario is what a local planner gets in the paper's benchmark: a freshly sensed occupancy
grid and a desired global path planned on stale information, which may cross the objects.
The grid starts empty and gets a random number of objects of an outdoor site:

- trees: small discs, weight 1;
- bushes: lobed blobs (:class:`~rvp_pymunk.shapes.Blob`) with soft weights in ``(0.3, 1]``;
- rocks: irregular (jittered star) polygons, weight 1;
- fallen logs: long thin rotated boxes, weight 1;
- sometimes a short wall: a thin box, half of the time across the path.

Each object is dropped right onto the path with probability ``ScenarioConfig.on_path_fraction``
(at a random arc length in the middle 70 % of the path, offset sideways by less than about
half its size); the others land anywhere on the map.
The global path is one of three families, bent by a curvature level ``c`` in ``[0, 1]``
(``c = 0`` is straight for all of them): a circular arc of sagitta ``c / 2`` times the chord
(``c = 1`` a half circle), a sine of 1 to 4 half waves and amplitude ``0.3 c`` times the chord,
or a natural cubic spline through 1 to 4 random waypoints at lateral offsets up to ``0.45 c``
times the chord. It is scaled to a random arc length, rotated, placed inside the map, and
sampled by arc length at a random vertex spacing (log-uniform; dense or sparse, but never so
sparse that a segment turns more than about 0.5 rad of the curve). An object is redrawn when
one of its cells comes closer than ``d_c + res`` to the start or the goal, so both keep a
clearance of at least ``d_c``.

Reproducibility: scenario ``i`` of seed ``s`` draws everything from
``numpy.random.default_rng([s, i])``, so it depends only on ``(s, i)`` and the config: a
benchmark can compute any subset in any order, in any process, and get the same bits.

Feasibility (:func:`feasible`, :func:`feasible_path`) is a *sufficient* condition: ``True``
means a path with clearance ``>= d_c`` was certified to exist inside the grid's extent (and
:func:`feasible_path` returns one); ``False`` means none was found on the grid, which is not
a proof that none exists (a passage narrower than the grid can resolve, or a detour outside
the grid, which sees no obstacles, is not searched).

File format
-----------
:func:`save` writes one compressed NumPy archive per scenario, ``scenario_{id:06d}.npz``
(written to a temporary file in the same directory, then ``os.replace``-d into place, so a
reader never sees half a file), plus ``index.json``. No pickled objects: load with
``allow_pickle=False``. Keys of each ``.npz``:

==================== =============== ==========================================================
key                  dtype, shape    meaning
==================== =============== ==========================================================
format               str, ()         ``"rvp-scenario"``
version              int64, ()       format version, 1
values               float64, (H, W) cell weights ``eps`` (row 0 at the bottom)
resolution           float64, ()     cell size [m]
origin               float64, (2,)   lower-left corner of cell (0, 0) [m]
global_path          float64, (N, 2) the desired global path [m]
safety_margin        float64, ()     ``d_c`` [m]
feasible             bool, ()        certified feasible (a sufficient condition)
id                   int64, ()       scenario index ``i``
seed                 int64, ()       benchmark seed ``s``
config               str, ()         :class:`ScenarioConfig` as JSON
n_objects            int64, ()       objects painted on the grid
curvature            float64, ()     curvature level ``c`` in [0, 1]
collision_fraction   float64, ()     arc-length share of the global path with clearance < d_c
path_collides        bool, ()        ``metrics.collision(global_path, grid, d_c).collides``
family               str, ()         ``"arc"``, ``"sine"`` or ``"waypoints"``
==================== =============== ==========================================================

``index.json`` is ``{"format": "rvp-scenarios", "version": 1, "scenarios": [...]}``, one entry
per scenario file (``id``, ``seed``, ``file`` and the difficulty fields), sorted by ``id``.
Saving into a directory that already has an index merges the entries (same ``id`` replaced).

Examples
--------
>>> cfg = ScenarioConfig(map_size=(8.0, 8.0), clutter=(2, 4), path_length=(4.0, 6.0))
>>> a, b = scenario(3, seed=1, config=cfg), generate(4, seed=1, config=cfg)[3]
>>> bool(np.array_equal(a.grid.values, b.grid.values))
True
>>> bool(a.grid.clearance(a.global_path[[0, -1]]).min() >= a.safety_margin)
True
"""

from __future__ import annotations

import json
import logging
import math
import os
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.interpolate import CubicSpline
from skimage.graph import MCP_Geometric

from .._shared.files import atomic_stream
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length, as_path, densify, resample
from ..core.metrics import collision, max_curvature
from ..errors import InputError
from ..io.shapes import Blob, Box, Circle, Polygon, Shape, footprint

__all__ = [
    "Scenario",
    "ScenarioConfig",
    "feasible",
    "feasible_path",
    "generate",
    "load",
    "save",
    "scenario",
]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_FORMAT = "rvp-scenario"
_INDEX_FORMAT = "rvp-scenarios"
_VERSION = 1
FAMILIES = ("arc", "sine", "waypoints")


# =========================================================================================
# configuration
# =========================================================================================
def _f(default: Any, doc: str) -> Any:
    return field(default=default, metadata={"doc": doc})


@dataclass(frozen=True, kw_only=True)
class ScenarioConfig:
    """Knobs of the scenario generator. Lengths in metres.

    Ranges are inclusive ``(low, high)`` pairs; each scenario draws its own value from them.

    Examples
    --------
    >>> ScenarioConfig().d_c, ScenarioConfig(resolution=0.4).d_c
    (0.3, 0.6)
    >>> ScenarioConfig(resolution=1.0)
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.InputError: ScenarioConfig.resolution: must be in [0.05, 0.5], got 1.0
    """

    map_size: tuple[float, float] = _f((20.0, 20.0), "(width, height) of the map [m], >= 4")
    resolution: float = _f(0.2, "res [m]: cell size of the grid, in [0.05, 0.5]")
    clutter: tuple[int, int] = _f((5, 25), "number of objects (besides a wall), int range")
    curvature: tuple[float, float] = _f(
        (0.0, 1.0), "curvature level c [-] of the global path, range within [0, 1]"
    )
    path_length: tuple[float, float] = _f(
        (6.0, 20.0), "arc length of the global path [m] (shrunk if it cannot fit the map)"
    )
    sample_spacing: tuple[float, float] = _f(
        (0.1, 2.0), "vertex spacing of the global path [m], drawn log-uniformly"
    )
    safety_margin: float | None = _f(None, "d_c [m]: required clearance; auto max(0.3, 1.5 res)")
    on_path_fraction: float = _f(
        0.3, "probability that an object is dropped onto the path (expected share), in [0, 1]"
    )
    wall_probability: float = _f(0.2, "probability of a short wall, in [0, 1]")
    kinds: tuple[str, ...] = _f(
        ("tree", "bush", "rock", "log", "wall"),
        "obstacle kinds drawn (of tree, bush, rock, log, wall); ('tree', 'bush') is the "
        "paper-like family",
    )

    def __post_init__(self) -> None:
        name = "ScenarioConfig"
        w, h = _pair(self.map_size, f"{name}.map_size", float, ordered=False)
        if min(w, h) < 4.0 or max(w, h) > 1000.0:
            raise InputError(f"{name}.map_size: each side must be in [4, 1000] m, got {(w, h)}")
        object.__setattr__(self, "map_size", (w, h))
        res = _num(self.resolution, f"{name}.resolution")
        if not 0.05 <= res <= 0.5:
            raise InputError(f"{name}.resolution: must be in [0.05, 0.5], got {self.resolution!r}")
        object.__setattr__(self, "resolution", res)
        lo, hi = _pair(self.clutter, f"{name}.clutter", int)
        if lo < 0:
            raise InputError(f"{name}.clutter: must be >= 0, got {self.clutter!r}")
        object.__setattr__(self, "clutter", (lo, hi))
        c = _pair(self.curvature, f"{name}.curvature", float)
        if c[0] < 0 or c[1] > 1:
            raise InputError(f"{name}.curvature: must lie within [0, 1], got {self.curvature!r}")
        object.__setattr__(self, "curvature", c)
        pl = _pair(self.path_length, f"{name}.path_length", float)
        if pl[0] <= 0:
            raise InputError(f"{name}.path_length: must be > 0, got {self.path_length!r}")
        object.__setattr__(self, "path_length", pl)
        sp = _pair(self.sample_spacing, f"{name}.sample_spacing", float)
        if sp[0] <= 0:
            raise InputError(f"{name}.sample_spacing: must be > 0, got {self.sample_spacing!r}")
        object.__setattr__(self, "sample_spacing", sp)
        if self.safety_margin is not None:
            d = _num(self.safety_margin, f"{name}.safety_margin")
            if d <= 0:
                raise InputError(f"{name}.safety_margin: must be > 0, got {self.safety_margin!r}")
            object.__setattr__(self, "safety_margin", d)
        kinds = self.kinds
        if isinstance(kinds, str):
            kinds = tuple(k.strip() for k in kinds.split(","))
        if not isinstance(kinds, tuple | list) or not kinds or any(
            k not in ALL_KINDS for k in kinds
        ):
            raise InputError(f"{name}.kinds: expected a non-empty list of {', '.join(ALL_KINDS)}, "
                             f"got {self.kinds!r}")
        object.__setattr__(self, "kinds", tuple(k for k in ALL_KINDS if k in kinds))
        for key in ("on_path_fraction", "wall_probability"):
            v = _num(getattr(self, key), f"{name}.{key}")
            if not 0 <= v <= 1:
                raise InputError(f"{name}.{key}: must be in [0, 1], got {getattr(self, key)!r}")
            object.__setattr__(self, key, v)

    @property
    def d_c(self) -> float:
        """The safety margin in use [m]: ``safety_margin`` or ``max(0.3, 1.5 res)``."""
        if self.safety_margin is not None:
            return self.safety_margin
        return max(0.3, round(1.5 * self.resolution, 12))

    @property
    def grid_shape(self) -> tuple[int, int]:
        """``(rows, columns)`` of the grid covering the map."""
        w, h = self.map_size
        return (math.ceil(h / self.resolution - 1e-9), math.ceil(w / self.resolution - 1e-9))

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of the fields (tuples become lists)."""
        return {f.name: _jsonable(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ScenarioConfig:
        """The inverse of :meth:`to_dict`; unknown keys raise ``InputError``."""
        if not isinstance(data, dict):
            raise InputError(f"ScenarioConfig: expected a JSON object, got {type(data).__name__}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise InputError(f"ScenarioConfig: unknown fields {unknown}")
        kwargs: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in data.items()
        }
        return cls(**kwargs)


def _jsonable(v: Any) -> Any:
    return list(v) if isinstance(v, tuple) else v


def _num(value: Any, name: str) -> float:
    if isinstance(value, bool):
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{name}: must be finite, got {value!r}")
    return v


def _pair(value: Any, name: str, kind: type, *, ordered: bool = True) -> tuple[Any, Any]:
    try:
        a, b = value
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a pair (low, high), got {value!r}") from None
    lo: Any
    hi: Any
    if kind is int:
        for v in (a, b):
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise InputError(f"{name}: expected integers, got {value!r}")
        lo, hi = int(a), int(b)
    else:
        lo, hi = _num(a, name), _num(b, name)
    if ordered and lo > hi:
        raise InputError(f"{name}: low > high in {value!r}")
    return lo, hi


# =========================================================================================
# the scenario
# =========================================================================================
@dataclass(frozen=True, eq=False)
class Scenario:
    """One benchmark problem: a grid, a desired global path, a margin, difficulty fields."""

    id: int
    """Index ``i`` of the scenario within its seed."""
    seed: int
    """Benchmark seed ``s``; the scenario is drawn from ``default_rng([s, i])``."""
    grid: OccupancyGrid
    """The sensed environment ``x_eps``."""
    global_path: FloatArray
    """The desired global path ``x_dGP``, float64 ``(N, 2)`` [m], read-only."""
    safety_margin: float
    """``d_c`` [m]."""
    feasible: bool
    """A path with clearance ``>= d_c`` is certified to exist (sufficient condition)."""
    n_objects: int
    """Objects painted on the grid."""
    curvature: float
    """Curvature level ``c`` in ``[0, 1]`` of the global path."""
    collision_fraction: float
    """Arc-length share of the global path with clearance ``< d_c`` (sampled at res/4)."""
    path_collides: bool
    """The global path fails the exact collision check ``delta_c``."""
    family: str
    """Family of the global path: ``"arc"``, ``"sine"`` or ``"waypoints"``."""
    config: ScenarioConfig
    """The generator's configuration."""

    @property
    def start(self) -> FloatArray:
        """First point of the global path [m]."""
        out: FloatArray = self.global_path[0]
        return out

    @property
    def goal(self) -> FloatArray:
        """Last point of the global path [m]."""
        out: FloatArray = self.global_path[-1]
        return out

    def __repr__(self) -> str:
        return (
            f"Scenario(id={self.id}, seed={self.seed}, {self.grid!r}, path={len(self.global_path)}"
            f" pts {self.family} c={self.curvature:.2f}, d_c={self.safety_margin:g}, "
            f"objects={self.n_objects}, collides={self.path_collides}, feasible={self.feasible})"
        )


def _index_arg(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise InputError(f"{name}: expected an integer >= 0, got {value!r}")
    return int(value)


def scenario(index: int, seed: int = 0, config: ScenarioConfig | None = None) -> Scenario:
    """Scenario ``index`` of benchmark ``seed``; it depends only on ``(seed, index, config)``.

    Parameters
    ----------
    index : int
        Scenario index ``i >= 0``.
    seed : int
        Benchmark seed ``s >= 0``.
    config : ScenarioConfig, optional
        Generator knobs (default ``ScenarioConfig()``).

    Examples
    --------
    >>> cfg = ScenarioConfig(map_size=(8.0, 8.0), clutter=(1, 3), path_length=(4.0, 6.0))
    >>> s = scenario(0, seed=5, config=cfg)
    >>> s.global_path.dtype, s.grid.resolution, s.safety_margin
    (dtype('float64'), 0.2, 0.3)
    """
    i = _index_arg(index, "index")
    s = _index_arg(seed, "seed")
    cfg = ScenarioConfig() if config is None else config
    if not isinstance(cfg, ScenarioConfig):
        raise InputError(f"config: expected a ScenarioConfig, got {type(cfg).__name__}")
    rng = np.random.default_rng([s, i])
    return _draw(rng, i, s, cfg)


def generate(n: int, seed: int = 0, config: ScenarioConfig | None = None) -> list[Scenario]:
    """Scenarios ``0 .. n-1`` of benchmark ``seed`` (each as :func:`scenario` gives it).

    Examples
    --------
    >>> cfg = ScenarioConfig(map_size=(6.0, 6.0), clutter=(0, 2), path_length=(3.0, 4.0))
    >>> [s.id for s in generate(3, seed=0, config=cfg)]
    [0, 1, 2]
    """
    count = _index_arg(n, "n")
    return [scenario(i, seed, config) for i in range(count)]


# -- the global path ----------------------------------------------------------------------
def _curve(rng: np.random.Generator, family: str, c: float) -> FloatArray:
    """A dense curve from (0, 0) to (1, 0) in chord units, bent by level ``c``."""
    t = np.linspace(0.0, 1.0, 2001)
    sign = 1.0 if rng.random() < 0.5 else -1.0
    if family == "arc":
        sag = 0.5 * c
        if sag < 1e-6:
            return np.column_stack((t, np.zeros_like(t)))
        radius = (0.25 + sag * sag) / (2.0 * sag)
        y0 = sag - radius  # centre (0.5, y0); the arc passes over the top
        beta = math.atan2(-y0, 0.5)
        theta = (math.pi - beta) + t * (2.0 * beta - math.pi)
        pts = np.column_stack((0.5 + radius * np.cos(theta), y0 + radius * np.sin(theta)))
        pts[:, 1] *= sign
    elif family == "sine":
        k = int(rng.integers(1, 5))
        pts = np.column_stack((t, sign * 0.3 * c * np.sin(math.pi * k * t)))
    else:
        m = int(rng.integers(1, 5))
        xs = (np.arange(1, m + 1) + rng.uniform(-0.3, 0.3, m)) / (m + 1)
        ys = 0.45 * c * rng.uniform(-1.0, 1.0, m)
        way = np.vstack(([0.0, 0.0], np.column_stack((xs, ys)), [1.0, 0.0]))
        u = arc_length(way)
        pts = CubicSpline(u / u[-1], way, bc_type="natural")(t)
    pts[0], pts[-1] = (0.0, 0.0), (1.0, 0.0)
    return np.asarray(pts, dtype=np.float64)


def _place(
    rng: np.random.Generator, curve: FloatArray, length: float, cfg: ScenarioConfig
) -> FloatArray:
    """Scale ``curve`` to arc length ``length``, rotate and translate it into the map."""
    w, h = cfg.map_size
    margin = min(1.0, 0.1 * min(w, h))
    avail = np.array([w - 2 * margin, h - 2 * margin])
    base = curve * (length / arc_length(curve)[-1])
    best: tuple[float, FloatArray] | None = None
    for _ in range(12):
        phi = rng.uniform(0.0, 2.0 * math.pi)
        rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        pts = base @ rot.T
        size = pts.max(axis=0) - pts.min(axis=0)
        shrink = float(min(1.0, *(avail / np.maximum(size, 1e-12))))
        if best is None or shrink > best[0]:
            best = (shrink, pts)
        if shrink >= 1.0:
            break
    assert best is not None
    shrink, pts = best
    if shrink < 1.0:
        pts = pts * shrink
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    low = np.array([margin, margin]) - lo
    high = np.array([w - margin, h - margin]) - hi
    offset = low + rng.random(2) * np.maximum(high - low, 0.0)
    return np.asarray(pts + offset, dtype=np.float64)


def _sample(rng: np.random.Generator, dense: FloatArray, cfg: ScenarioConfig) -> FloatArray:
    lo, hi = cfg.sample_spacing
    spacing = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    kappa = max_curvature(dense)
    if kappa > 0:
        spacing = min(spacing, 0.5 / kappa)  # at most ~0.5 rad of the curve per segment
    length = float(arc_length(dense)[-1])
    n = max(2, math.ceil(length / spacing) + 1)
    return resample(dense, n)


# -- the objects --------------------------------------------------------------------------
def _object(rng: np.random.Generator, kind: str, pos: FloatArray, heading: float) -> Shape:
    centre = (float(pos[0]), float(pos[1]))
    if kind == "tree":
        return Circle(centre, float(rng.uniform(0.15, 0.45)))
    if kind == "bush":
        return Blob(
            centre,
            float(rng.uniform(0.4, 1.2)),
            lobes=int(rng.integers(3, 8)),
            roughness=float(rng.uniform(0.1, 0.4)),
            seed=int(rng.integers(0, 2**31 - 1)),
            weight=1.0 - float(rng.uniform(0.0, 0.7)),  # in (0.3, 1]
        )
    if kind == "rock":
        nv = int(rng.integers(5, 10))
        r = float(rng.uniform(0.3, 0.9))
        ang = 2 * math.pi * (np.arange(nv) + rng.uniform(-0.3, 0.3, nv)) / nv + rng.uniform(0, 6.3)
        rad = r * rng.uniform(0.55, 1.0, nv)
        verts = np.column_stack((pos[0] + rad * np.cos(ang), pos[1] + rad * np.sin(ang)))
        return Polygon(tuple(map(tuple, verts.tolist())))
    if kind == "log":
        size = (float(rng.uniform(1.5, 4.0)), float(rng.uniform(0.2, 0.45)))
        return Box(centre, size, angle=float(rng.uniform(0.0, math.pi)))
    # a wall: across the path (heading given) or anywhere
    size = (float(rng.uniform(2.0, 5.0)), float(rng.uniform(0.15, 0.3)))
    return Box(centre, size, angle=heading)


_KINDS = ("tree", "bush", "rock", "log")
_KIND_P = (0.35, 0.30, 0.20, 0.15)
ALL_KINDS = (*_KINDS, "wall")
"""The obstacle kinds of the generator; :attr:`ScenarioConfig.kinds` picks among them."""
_RADIUS = {"tree": 0.3, "bush": 0.8, "rock": 0.6, "log": 0.3, "wall": 0.2}  # typical, for offsets


def _on_path(rng: np.random.Generator, path: FloatArray) -> tuple[FloatArray, FloatArray]:
    """A point at arc length in [0.15, 0.85] of the path and the unit tangent there."""
    s = arc_length(path)
    q = rng.uniform(0.15, 0.85) * s[-1]
    k = int(np.clip(np.searchsorted(s, q) - 1, 0, len(path) - 2))
    seg = path[k + 1] - path[k]
    ln = float(np.hypot(*seg))
    tangent = seg / ln if ln > 0 else np.array([1.0, 0.0])
    pos = path[k] + tangent * (q - s[k])
    return pos, tangent


def _draw(rng: np.random.Generator, index: int, seed: int, cfg: ScenarioConfig) -> Scenario:
    res, d_c = cfg.resolution, cfg.d_c
    shape = cfg.grid_shape
    origin = np.zeros(2)
    w, h = cfg.map_size

    # the global path
    c = float(rng.uniform(*cfg.curvature))
    family = FAMILIES[int(rng.integers(0, len(FAMILIES)))]
    length = float(rng.uniform(*cfg.path_length))
    dense = _place(rng, _curve(rng, family, c), length, cfg)
    path = _sample(rng, dense, cfg)
    ends = path[[0, -1]]
    keep_out = d_c + res  # one cell of slack beyond the margin

    # the objects
    n_obj = int(rng.integers(cfg.clutter[0], cfg.clutter[1] + 1))
    jobs: list[tuple[str, bool]] = []
    kinds = tuple(k for k in _KINDS if k in cfg.kinds)
    if kinds == _KINDS:
        probs = _KIND_P
    else:  # a sub-family: the same odds among the kinds it keeps
        probs = tuple(p / sum(_KIND_P[_KINDS.index(k)] for k in kinds)
                      for p in (_KIND_P[_KINDS.index(k)] for k in kinds))
    for _ in range(n_obj if kinds else 0):
        kind = str(rng.choice(kinds, p=probs))
        jobs.append((kind, bool(rng.random() < cfg.on_path_fraction)))
    if "wall" in cfg.kinds and rng.random() < cfg.wall_probability:
        jobs.append(("wall", bool(rng.random() < 0.5)))

    values = np.zeros(shape, dtype=np.float64)
    painted = 0
    for kind, on_path in jobs:
        for _attempt in range(20):
            if on_path:
                pos, tangent = _on_path(rng, path)
                normal = np.array([-tangent[1], tangent[0]])
                pos = pos + normal * rng.uniform(-0.5, 0.5) * _RADIUS[kind]
                heading = math.atan2(normal[1], normal[0])  # a wall across the path
            else:
                pos = rng.random(2) * np.array([w, h])
                heading = float(rng.uniform(0.0, math.pi))
            obj = _object(rng, kind, pos, heading)
            i, j = footprint(obj, shape=shape, resolution=res, origin=origin)
            if len(i) == 0:
                continue
            cells = origin + (np.column_stack((j, i)) + 0.5) * res
            gap = np.hypot(*(cells[:, None, :] - ends[None, :, :]).transpose(2, 0, 1))
            if gap.min() < keep_out:
                continue
            values[i, j] = np.maximum(values[i, j], float(obj.weight))  # cells are unique
            painted += 1
            break
        else:
            logger.debug("scenario %d/%d: %s dropped after 20 attempts", seed, index, kind)

    grid = OccupancyGrid(values, resolution=res, origin=origin)
    path.setflags(write=False)
    return Scenario(
        id=index,
        seed=seed,
        grid=grid,
        global_path=path,
        safety_margin=d_c,
        feasible=feasible(grid, path[0], path[-1], d_c),
        n_objects=painted,
        curvature=c,
        collision_fraction=_collision_fraction(path, grid, d_c),
        path_collides=collision(path, grid, d_c).collides,
        family=family,
        config=cfg,
    )


def _collision_fraction(path: FloatArray, grid: OccupancyGrid, d_c: float) -> float:
    pts = densify(path, 0.25 * grid.resolution)
    bad = (grid.clearance(pts) < d_c).astype(np.float64)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    total = float(seg.sum())
    return float(np.sum(seg * 0.5 * (bad[:-1] + bad[1:])) / total) if total > 0 else 0.0


# =========================================================================================
# feasibility: a certified path with clearance >= d_c
# =========================================================================================
def _free_cells(grid: OccupancyGrid, d_c: float) -> BoolArray:
    """Cells whose centre is free configuration space for the certificate.

    A cell is free when the distance from its centre to the nearest obstacle cell centre is
    at least ``d_c + res * sqrt(2) / 2``. Why that bound: two 8-connected neighbouring
    centres are at most ``res * sqrt(2)`` apart, so every point of the segment joining them
    lies within ``res * sqrt(2) / 2`` of one of the two endpoints; clearance is 1-Lipschitz
    (a distance function), so the point's clearance is at least the endpoint's minus
    ``res * sqrt(2) / 2``, i.e. at least ``d_c``. A polyline through neighbouring free
    centres therefore keeps clearance ``d_c`` everywhere, not only at its vertices.
    """
    obstacle = grid.values > 0
    if not obstacle.any():
        return np.ones(grid.shape, dtype=bool)
    # exact Euclidean distance (metres) from every cell centre to the nearest obstacle centre
    dist = ndimage.distance_transform_edt(~obstacle, sampling=grid.resolution)
    free: BoolArray = dist >= d_c + grid.resolution * math.sqrt(2.0) / 2.0
    return free


def _anchors(
    grid: OccupancyGrid, free: BoolArray, point: FloatArray, d_c: float, k: int = 16
) -> list[tuple[int, int]]:
    """Free cells among the ``k`` nearest to ``point`` joined to it by a straight segment
    that keeps clearance ``d_c`` (checked exactly), nearest first."""
    ii, jj = np.nonzero(free)
    if len(ii) == 0:
        return []
    centres = grid.origin + (np.column_stack((jj, ii)) + 0.5) * grid.resolution
    d = np.hypot(*(centres - point).T)
    k = min(k, len(d))
    near = np.argpartition(d, k - 1)[:k]
    near = near[np.lexsort((near, d[near]))]  # by distance, ties by index: deterministic
    out = []
    for n in near:
        if grid.polyline_clearance(np.vstack((point, centres[n]))) >= d_c:
            out.append((int(ii[n]), int(jj[n])))
    return out


def _endpoints(start: ArrayLike, goal: ArrayLike, d_c: float) -> tuple[FloatArray, FloatArray]:
    pts = []
    for value, name in ((start, "start"), (goal, "goal")):
        try:
            p = np.array(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"{name}: expected (x, y), got {value!r}") from None
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise InputError(f"{name}: expected two finite numbers (x, y), got {value!r}")
        pts.append(p)
    if _num(d_c, "d_c") <= 0:
        raise InputError(f"d_c: must be > 0, got {d_c!r}")
    return pts[0], pts[1]


def _certify(
    grid: OccupancyGrid, start: ArrayLike, goal: ArrayLike, d_c: float, *, route: bool
) -> tuple[bool, FloatArray | None]:
    a, b = _endpoints(start, goal, d_c)
    if min(grid.clearance(np.vstack((a, b)))) < d_c:
        return False, None
    if grid.polyline_clearance(np.vstack((a, b))) >= d_c:
        return True, as_path(np.vstack((a, b)), min_points=1)
    free = _free_cells(grid, d_c)
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
    sa, sb = _anchors(grid, free, a, d_c), _anchors(grid, free, b, d_c)
    pairs = [(p, q) for p in sa for q in sb if labels[p] == labels[q]]
    if not pairs:
        return False, None
    if not route:
        return True, None
    p, q = pairs[0]
    costs = np.where(labels == labels[p], 1.0, np.inf)
    mcp = MCP_Geometric(costs, fully_connected=True)
    mcp.find_costs([p], [q])
    cells = np.array(mcp.traceback(q), dtype=np.float64)
    # drop interior cells on straight runs: the merged segment is the union of the unit steps
    step = np.diff(cells, axis=0)
    turn = np.any(step[1:] != step[:-1], axis=1)
    keep = np.concatenate(([True], turn, [True]))
    centres = grid.origin + (cells[keep][:, ::-1] + 0.5) * grid.resolution
    path = as_path(np.vstack((a, centres, b)), min_points=1)
    clr = grid.polyline_clearance(path)
    if clr < d_c:  # cannot happen by the bound above; never certify what does not hold
        logger.warning("feasible_path: certificate failed (clearance %g < %g)", clr, d_c)
        return False, None
    return True, path


def feasible(grid: OccupancyGrid, start: ArrayLike, goal: ArrayLike, d_c: float) -> bool:
    """Is a path with clearance ``>= d_c`` from ``start`` to ``goal`` certified to exist?

    A sufficient condition (``True`` is a certificate, ``False`` is "none found"): the free
    cells are the centres with distance ``>= d_c + res sqrt(2) / 2`` to every obstacle
    centre (see :func:`_free_cells` for why a polyline through 8-connected free centres then
    keeps clearance ``d_c``); start and goal must join a free cell by a straight segment that
    keeps clearance ``d_c``, and those cells must share an 8-connected component
    (``scipy.ndimage.label``). A straight start-goal segment that keeps the margin is
    accepted directly. An endpoint closer than ``d_c`` to an obstacle is never feasible.

    Examples
    --------
    >>> v = np.zeros((10, 10)); v[:, 5] = 1  # a wall across the map
    >>> g = OccupancyGrid(v, resolution=0.5)
    >>> feasible(g, (1.0, 2.5), (4.0, 2.5), 0.3)
    False
    >>> feasible(g, (1.0, 2.5), (1.0, 4.5), 0.3)
    True
    """
    ok, _ = _certify(grid, start, goal, d_c, route=False)
    return ok


def feasible_path(
    grid: OccupancyGrid, start: ArrayLike, goal: ArrayLike, d_c: float
) -> FloatArray | None:
    """The certified path of :func:`feasible`, float64 ``(N, 2)``, or ``None``.

    It runs ``start``, a chain of 8-connected free cell centres (the cheapest route of
    ``skimage.graph.MCP_Geometric`` within the component, straight runs merged), ``goal``;
    its exact clearance (``grid.polyline_clearance``) is checked to be ``>= d_c``.

    Examples
    --------
    >>> v = np.zeros((10, 10)); v[2:10, 5] = 1  # a wall with a gap at the bottom
    >>> g = OccupancyGrid(v, resolution=0.5)
    >>> p = feasible_path(g, (1.0, 4.0), (4.0, 4.0), 0.3)
    >>> bool(g.polyline_clearance(p) >= 0.3), p[0].tolist(), p[-1].tolist()
    (True, [1.0, 4.0], [4.0, 4.0])
    """
    _, path = _certify(grid, start, goal, d_c, route=True)
    return path


# =========================================================================================
# files
# =========================================================================================
def _atomic_write(target: Path, write: Any) -> None:
    atomic_stream(target, write)


def _summary(s: Scenario, name: str) -> dict[str, Any]:
    return {
        "id": s.id,
        "seed": s.seed,
        "file": name,
        "feasible": s.feasible,
        "n_objects": s.n_objects,
        "curvature": s.curvature,
        "collision_fraction": s.collision_fraction,
        "path_collides": s.path_collides,
        "family": s.family,
    }


def save(scenarios: Iterable[Scenario], directory: str | os.PathLike[str]) -> Path:
    """Write each scenario to ``directory/scenario_{id:06d}.npz`` and update ``index.json``.

    Every file is written to a temporary file and ``os.replace``-d into place. The format is
    described in the module docstring. Returns the path of ``index.json``.

    Examples
    --------
    >>> import tempfile
    >>> cfg = ScenarioConfig(map_size=(6.0, 6.0), clutter=(1, 2), path_length=(3.0, 4.0))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = save(generate(2, seed=0, config=cfg), d)
    ...     back = load(d)
    ...     sorted(p.name for p in Path(d).iterdir()), [s.id for s in back]
    (['index.json', 'scenario_000000.npz', 'scenario_000001.npz'], [0, 1])
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    index_path = out / "index.json"
    entries: dict[int, dict[str, Any]] = {}
    if index_path.exists():
        try:
            old = json.loads(index_path.read_text())
            for e in old["scenarios"]:
                entries[int(e["id"])] = dict(e)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            logger.warning("%s: unreadable index rewritten (%s)", index_path, exc)
            entries = {}
    for s in scenarios:
        if not isinstance(s, Scenario):
            raise InputError(f"scenarios: expected Scenario objects, got {type(s).__name__}")
        name = f"scenario_{s.id:06d}.npz"
        arrays: dict[str, Any] = {
            "format": np.array(_FORMAT),
            "version": np.int64(_VERSION),
            "values": np.asarray(s.grid.values, dtype=np.float64),
            "resolution": np.float64(s.grid.resolution),
            "origin": np.asarray(s.grid.origin, dtype=np.float64),
            "global_path": np.asarray(s.global_path, dtype=np.float64),
            "safety_margin": np.float64(s.safety_margin),
            "feasible": np.bool_(s.feasible),
            "id": np.int64(s.id),
            "seed": np.int64(s.seed),
            "config": np.array(json.dumps(s.config.to_dict(), sort_keys=True)),
            "n_objects": np.int64(s.n_objects),
            "curvature": np.float64(s.curvature),
            "collision_fraction": np.float64(s.collision_fraction),
            "path_collides": np.bool_(s.path_collides),
            "family": np.array(s.family),
        }
        _atomic_write(out / name, lambda fh, a=arrays: np.savez_compressed(fh, **a))
        entries[s.id] = _summary(s, name)
        logger.debug("saved %s", out / name)
    index = {
        "format": _INDEX_FORMAT,
        "version": _VERSION,
        "scenarios": [entries[k] for k in sorted(entries)],
    }
    text = json.dumps(index, indent=1, sort_keys=True).encode()
    _atomic_write(index_path, lambda fh: fh.write(text))
    return index_path


def _scalar(data: Any, key: str, kind: type, where: Path) -> Any:
    if key not in data:
        raise InputError(f"{where}: missing key {key!r}")
    arr = data[key]
    if arr.shape != ():
        raise InputError(f"{where}: {key!r} must be a scalar, got shape {arr.shape}")
    v = arr.item()
    if kind is bool:
        if arr.dtype != np.bool_:
            raise InputError(f"{where}: {key!r} must be a bool, got {arr.dtype}")
        return bool(v)
    if kind is str:
        if arr.dtype.kind != "U":
            raise InputError(f"{where}: {key!r} must be a string, got {arr.dtype}")
        return str(v)
    if kind is int:
        if arr.dtype.kind not in "iu":
            raise InputError(f"{where}: {key!r} must be an integer, got {arr.dtype}")
        return int(v)
    if arr.dtype.kind not in "iuf":
        raise InputError(f"{where}: {key!r} must be a number, got {arr.dtype}")
    f = float(v)
    if not math.isfinite(f):
        raise InputError(f"{where}: {key!r} is not finite")
    return f


def _load_file(path: Path) -> Scenario:
    try:
        with np.load(path, allow_pickle=False) as data:
            if _scalar(data, "format", str, path) != _FORMAT:
                raise InputError(f"{path}: not an {_FORMAT} file")
            version = _scalar(data, "version", int, path)
            if version != _VERSION:
                raise InputError(f"{path}: unsupported format version {version}")
            for key in ("values", "origin", "global_path"):
                if key not in data:
                    raise InputError(f"{path}: missing key {key!r}")
            values = np.array(data["values"])
            origin = np.array(data["origin"])
            gpath = np.array(data["global_path"])
            fields_ = {
                "resolution": _scalar(data, "resolution", float, path),
                "safety_margin": _scalar(data, "safety_margin", float, path),
                "feasible": _scalar(data, "feasible", bool, path),
                "id": _scalar(data, "id", int, path),
                "seed": _scalar(data, "seed", int, path),
                "config": _scalar(data, "config", str, path),
                "n_objects": _scalar(data, "n_objects", int, path),
                "curvature": _scalar(data, "curvature", float, path),
                "collision_fraction": _scalar(data, "collision_fraction", float, path),
                "path_collides": _scalar(data, "path_collides", bool, path),
                "family": _scalar(data, "family", str, path),
            }
    except InputError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: not a readable scenario file ({exc})") from None
    try:
        if values.dtype != np.float64 or gpath.dtype != np.float64:
            raise InputError("values and global_path must be float64")
        grid = OccupancyGrid(values, resolution=fields_["resolution"], origin=origin)
        gp = as_path(gpath, name="global_path")
        if len(gp) != len(gpath):
            raise InputError("global_path has repeated points")
        if fields_["safety_margin"] <= 0:
            raise InputError("safety_margin must be > 0")
        try:
            cfg_dict = json.loads(fields_["config"])
        except ValueError as exc:
            raise InputError(f"config is not valid JSON ({exc})") from None
        cfg = ScenarioConfig.from_dict(cfg_dict)
        if fields_["family"] not in FAMILIES:
            raise InputError(f"unknown family {fields_['family']!r}")
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    except TypeError as exc:  # a config field of the wrong type
        raise InputError(f"{path}: bad config ({exc})") from None
    gp.setflags(write=False)
    return Scenario(
        id=fields_["id"],
        seed=fields_["seed"],
        grid=grid,
        global_path=gp,
        safety_margin=fields_["safety_margin"],
        feasible=fields_["feasible"],
        n_objects=fields_["n_objects"],
        curvature=fields_["curvature"],
        collision_fraction=fields_["collision_fraction"],
        path_collides=fields_["path_collides"],
        family=fields_["family"],
        config=cfg,
    )


def load(path_or_directory: str | os.PathLike[str]) -> Scenario | list[Scenario]:
    """Read one scenario file, or every scenario of a directory (in ``index.json`` order, or
    sorted by file name without an index).

    Raises
    ------
    InputError
        Naming the file, for a missing, unreadable or malformed file.
    """
    p = Path(path_or_directory)
    if p.is_dir():
        index_path = p / "index.json"
        names: Sequence[str]
        if index_path.exists():
            try:
                index = json.loads(index_path.read_text())
                if index.get("format") != _INDEX_FORMAT:
                    raise InputError(f"{index_path}: not an {_INDEX_FORMAT} index")
                names = [str(e["file"]) for e in index["scenarios"]]
            except InputError:
                raise
            except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
                raise InputError(f"{index_path}: unreadable index ({exc})") from None
        else:
            names = sorted(q.name for q in p.glob("scenario_*.npz"))
        return [_load_file(p / n) for n in names]
    if not p.exists():
        raise InputError(f"{p}: no such file or directory")
    return _load_file(p)

