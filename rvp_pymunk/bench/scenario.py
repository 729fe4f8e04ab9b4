"""The benchmark scenario's types: :class:`ScenarioConfig` (the generator's knobs) and
:class:`Scenario` (one problem: a grid, a global path, a margin and difficulty fields)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .._shared.types import FloatArray
from .._shared.validate import finite
from ..core.environment import MAX_CELLS, OccupancyGrid
from ..errors import InputError

__all__ = ["FAMILIES", "Scenario", "ScenarioConfig"]

FAMILIES = ("arc", "sine", "waypoints")
ALL_KINDS = ("tree", "bush", "rock", "log", "wall")
"""The obstacle kinds of the generator; :attr:`ScenarioConfig.kinds` picks among them."""


MAX_CLUTTER = 10_000
"""The most objects a scenario draws (:attr:`ScenarioConfig.clutter`): 10,000 take about
3 s to paint; a typo of a billion hung every task."""

MAX_SCENARIOS = 100_000
"""The most scenarios ``rvp dataset`` and ``rvp bench`` take: ten times the paper's 10,000. A
typo of more (99999999999) built its task list up front and took the machine's memory."""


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

    map_size: tuple[float, float] = _f(
        (20.0, 20.0), "(width, height) of the map [m], in [4, 1000], at most 5e7 cells"
    )
    resolution: float = _f(0.2, "res [m]: cell size of the grid, in [0.05, 0.5]")
    clutter: tuple[int, int] = _f(
        (5, 25), "number of objects (besides a wall), int range within [0, 10,000]"
    )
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
        res = finite(self.resolution, f"{name}.resolution")
        if not 0.05 <= res <= 0.5:
            raise InputError(f"{name}.resolution: must be in [0.05, 0.5], got {self.resolution!r}")
        object.__setattr__(self, "resolution", res)
        rows, cols = self.grid_shape
        if rows * cols > MAX_CELLS:
            raise InputError(f"{name}: a {w:g} m x {h:g} m map of {res:g} m cells is "
                             f"{rows * cols:,} cells (at most {MAX_CELLS:,}); coarsen the "
                             "resolution or shrink the map")
        lo, hi = _pair(self.clutter, f"{name}.clutter", int)
        if lo < 0 or hi > MAX_CLUTTER:
            raise InputError(f"{name}.clutter: must be within [0, {MAX_CLUTTER:,}], "
                             f"got {self.clutter!r}")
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
            d = finite(self.safety_margin, f"{name}.safety_margin")
            if d <= 0:
                raise InputError(f"{name}.safety_margin: must be > 0, got {self.safety_margin!r}")
            object.__setattr__(self, "safety_margin", d)
        kinds: Any = self.kinds  # a str or list is accepted, then made a tuple
        if isinstance(kinds, str):
            kinds = tuple(k.strip() for k in kinds.split(","))
        if not isinstance(kinds, tuple | list) or not kinds or any(
            k not in ALL_KINDS for k in kinds
        ):
            raise InputError(f"{name}.kinds: expected a non-empty list of {', '.join(ALL_KINDS)}, "
                             f"got {self.kinds!r}")
        object.__setattr__(self, "kinds", tuple(k for k in ALL_KINDS if k in kinds))
        for key in ("on_path_fraction", "wall_probability"):
            v = finite(getattr(self, key), f"{name}.{key}")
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
        lo, hi = finite(a, name), finite(b, name)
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

