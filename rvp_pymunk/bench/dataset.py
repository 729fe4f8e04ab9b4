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

The scenario's types are in :mod:`~rvp_pymunk.bench.scenario`, the feasibility certificate in
:mod:`~rvp_pymunk.bench.feasibility` and the ``.npz`` files in
:mod:`~rvp_pymunk.bench.scenario_files`; this module re-exports their public names.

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

import logging
import math

import numpy as np
from scipy.interpolate import CubicSpline

from .._shared.types import FloatArray
from .._shared.validate import integer
from .._shared.validate import seed as valid_seed
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length, densify, resample
from ..core.metrics import collision, max_curvature
from ..errors import InputError
from ..io.shapes import Blob, Box, Circle, Polygon, Shape, footprint
from .feasibility import feasible, feasible_path
from .scenario import FAMILIES, Scenario, ScenarioConfig
from .scenario_files import load, save

__all__ = [
    "FAMILIES",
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


def scenario(index: int, seed: int = 0, config: ScenarioConfig | None = None) -> Scenario:
    """Scenario ``index`` of benchmark ``seed``; it depends only on ``(seed, index, config)``.

    Parameters
    ----------
    index : int
        Scenario index ``i >= 0``.
    seed : int
        Benchmark seed ``s``, an integer in ``[0, 2**63 - 1]``
        (:func:`rvp_pymunk._shared.validate.seed`).
    config : ScenarioConfig, optional
        Generator knobs (default ``ScenarioConfig()``).

    Examples
    --------
    >>> cfg = ScenarioConfig(map_size=(8.0, 8.0), clutter=(1, 3), path_length=(4.0, 6.0))
    >>> s = scenario(0, seed=5, config=cfg)
    >>> s.global_path.dtype, s.grid.resolution, s.safety_margin
    (dtype('float64'), 0.2, 0.3)
    """
    i = integer(index, "index")
    s = valid_seed(seed)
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
    count = integer(n, "n")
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
    probs: tuple[float, ...]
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


