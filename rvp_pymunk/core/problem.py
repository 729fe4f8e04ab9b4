"""One planning problem: the validated input, the model it is solved with, and the caches
its passes share (obstacle fields per ``a1``, pooled strings).

:class:`Model` is the extension point: the string (the pymunk one by default) and the
force law (the paper's by default) are passed in, not hard-coded, so another integrator
(``tools/yardstick.py``) or another force law plans through the same Algorithms 1 and 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from ..errors import InputError, ParamsError
from .environment import OccupancyGrid
from .field import ObstacleField
from .forcelaw import LawFactory, PaperLaw
from .geometry import PolylineIndex, arc_length, as_path, dense_count, every_segment, resample
from .metrics import Collision, collision, path_deviation
from .params import Params, Resolved
from .sided import SidedField
from .string import String

__all__ = ["MAX_KERNEL_CELLS", "MAX_MASSES", "RUNAWAY", "Model", "Problem", "StringModel",
           "check_kernel"]

MAX_MASSES = 100_000
"""Most masses a string may have (and ten times as many output points)."""
MAX_KERNEL_CELLS = 2_000
"""Largest obstacle-force cutoff, in cells of the grid."""
RUNAWAY = 100.0
"""Without ``Params.max_detour``, a pass whose path is longer than this times ``L + 2 d_c``
starts no other pass (:meth:`Problem.runaway`)."""

ForceFn = Callable[[FloatArray], FloatArray]


class StringModel(Protocol):
    """What Algorithm 1 needs of a string (:class:`rvp_pymunk.core.string.String` is one)."""

    params: Any
    n: int
    """Number of points, start and goal included."""
    start: FloatArray
    goal: FloatArray
    anchors: FloatArray

    def reset(self, x0: FloatArray) -> None:
        """Start a new pass from ``x0`` (the same number of points, or any number if the
        class has ``resizable = True``), anchors re-solved."""

    def state(self) -> tuple[FloatArray, FloatArray]:
        """Positions and velocities of the movable points, each ``(N - 2, 2)``."""
        ...

    def positions(self) -> FloatArray:
        """All ``N`` positions, start and goal included."""
        ...

    def set_positions(self, x: FloatArray) -> None:
        """Move the movable points."""

    def step_batch(self, force_fn: ForceFn, dt: float, state: Any = None) -> None:
        """One step with the obstacle forces of ``force_fn`` at the predicted positions."""

    def install_callback(self, force_fn: ForceFn) -> None:
        """Inject ``force_fn`` through a per-body velocity callback. A ``force_fn`` with a
        true ``whole_string`` attribute (the sided field, :mod:`.sided`) must be called with
        all the movable points together, once a step."""

    def step_callback(self, dt: float) -> None:
        """One step with the installed callback."""


@dataclass(frozen=True)
class Model:
    """The physics a plan runs: the string and the force law.

    Examples
    --------
    >>> Model().string is String and Model().force_law is PaperLaw
    True
    """

    string: Callable[[FloatArray, Params], StringModel] = String
    """``string(masses, params)`` builds a string (a class satisfying :class:`StringModel`)."""
    force_law: LawFactory = PaperLaw
    """``force_law(a1=, a3=, n=)`` builds the obstacle force law (see :mod:`.forcelaw`)."""


DEFAULT_MODEL = Model()


MAX_CHECK_POINTS = 10_000_000
"""The most points the collision check may sample a global path at (``res / 2`` apart):
a 500 km path at 0.1 m cells; beyond, its arrays alone would take gigabytes (a review's
1e8 m path on 1e-9 m cells asked for 153 GiB)."""


def check_kernel(params: Resolved, resolution: float) -> None:
    """Refuse (:class:`~rvp_pymunk.errors.ParamsError`) resolved ``params`` whose force
    cutoff is more than :data:`MAX_KERNEL_CELLS` cells of a grid of ``resolution`` [m]."""
    if not params.field_cutoff / resolution <= MAX_KERNEL_CELLS:
        raise ParamsError(
            f"Params.field_cutoff: {params.field_cutoff:.3g} m is "
            f"{params.field_cutoff / resolution:.3g} cells at resolution {resolution} m "
            f"(at most {MAX_KERNEL_CELLS}); lower field_cutoff or what it derives from: "
            "safety_margin, obstacle_radius, obstacle_decay or spacing"
        )


class Problem:
    """Validated input and the caches shared by the passes of one plan."""

    def __init__(self, global_path: ArrayLike, grid: OccupancyGrid, params: Params | None,
                 model: Model | None = None):
        if not isinstance(grid, OccupancyGrid):
            raise InputError(f"grid: expected an OccupancyGrid, got {type(grid).__name__}")
        if params is None:
            params = Params()
        if not isinstance(params, Params):
            raise InputError(f"params: expected a Params, got {type(params).__name__}")
        if model is None:
            model = DEFAULT_MODEL
        if not isinstance(model, Model):
            raise InputError(f"model: expected a Model, got {type(model).__name__}")
        self.model = model
        self.global_path = as_path(global_path, name="global_path")
        self.grid = grid
        self.params: Resolved = params.resolve(grid.resolution, law=model.force_law)
        p = self.params
        length = float(arc_length(self.global_path)[-1])
        self.length = length
        """Length ``L`` of the global path [m]."""
        for what, spacing, most, fix in (
                ("masses", p.spacing, MAX_MASSES, "raise the spacing"),
                ("output points", p.out_spacing, 10 * MAX_MASSES, "raise the spacing"),
                ("collision-check points", 0.5 * grid.resolution, MAX_CHECK_POINTS,
                 "coarsen the grid")):
            count = length / spacing
            if not count <= most:
                raise InputError(
                    f"global_path: {length:.3g} m long is {count:.3g} {what} at spacing "
                    f"{spacing:.3g} m (at most {most}); split the path or {fix}"
                )
        check_kernel(p, grid.resolution)
        # the field and the rescue route only need the map around the path: on a large
        # map, work on a window (the collision check always uses the whole grid)
        pad = max(5.0, 0.5 * length) + p.field_cutoff
        self.window = grid.crop(self.global_path.min(axis=0) - pad,
                                self.global_path.max(axis=0) + pad)
        self._fields: dict[float, ObstacleField] = {}
        self._sided: dict[float, SidedField] = {}
        self._strings: dict[tuple[int | None, float | None], StringModel] = {}
        self._indexes: dict[int, PolylineIndex] = {}

    def string(self, masses: FloatArray, params: Params, *, pooled: bool = True) -> StringModel:
        """A string for ``masses``: a pooled one, reset, or a new one. A string whose
        ``reset`` takes any size (``resizable``, as :class:`String`) is pooled per time
        step, others per size too. (A resize is cheaper than a new string even for a big
        shrink: freeing a string's space unlinks its springs from the static body oldest
        first, a walk past every newer one, where a resize removes the newest first.)"""
        make = self.model.string
        if not pooled:
            return make(masses, params)
        resizable = getattr(make, "resizable", False) is True
        key = (None if resizable else len(masses), params.dt)
        s = self._strings.get(key)
        if s is None or s.params is not params or type(s) is not make:
            s = make(masses, params)
            self._strings[key] = s
        else:
            s.reset(masses)
        return s

    def sided(self, a1: float) -> SidedField:
        """:meth:`field` with its zones (:mod:`.sided`), made on first use."""
        if a1 not in self._sided:
            self._sided[a1] = SidedField.of(self.field(a1), self.window)
        return self._sided[a1]

    def field(self, a1: float) -> ObstacleField:
        """The field of the window for radius ``a1`` (Algorithm 2 scales ``a1`` by
        ``lambda^(k-1)``; ``a3`` and the cutoff scale with it)."""
        if a1 not in self._fields:
            p = self.params
            ratio = a1 / (p.obstacle_radius or a1)
            a3 = p.obstacle_decay * ratio
            self._fields[a1] = ObstacleField.compute(
                self.window,
                law=self.model.force_law(a1=a1, a3=a3, n=p.obstacle_exponent),
                cutoff=p.field_cutoff * ratio,
                stiff_clearance=0.5 * p.safety_margin,
            )
        return self._fields[a1]

    def kernel_fits(self, iteration: int) -> bool:
        """Whether iteration ``iteration``'s force kernel is within :data:`MAX_KERNEL_CELLS`:
        ``a1``, ``a3`` and the cutoff grow by ``decay^(k-1)`` at iteration ``k`` (the first
        is checked when the problem is made). In logarithms: the power may overflow."""
        p = self.params
        if p.decay <= 1.0 or iteration <= 1:
            return True
        grown = math.log(p.field_cutoff / self.grid.resolution) + (iteration - 1) * math.log(
            p.decay)
        return grown <= math.log(MAX_KERNEL_CELLS)

    def check(self, path: FloatArray, *, exact: bool = True) -> Collision:
        """Collision ``delta_c`` of ``path`` against the whole grid the caller passed."""
        return collision(path, self.grid, self.params.safety_margin, exact=exact)

    def deviation(self, path: FloatArray) -> float:
        """:func:`~rvp_pymunk.core.metrics.path_deviation` of ``path`` from the global path,
        the same bits; a long path reuses one KD-tree over the global path for every
        candidate (:class:`~rvp_pymunk.core.geometry.PolylineIndex`)."""
        pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        gp = self.global_path
        if every_segment(len(pts), gp):
            return path_deviation(pts, gp)
        key = dense_count(len(pts), gp)
        index = self._indexes.get(key)
        if index is None:
            if len(self._indexes) >= 4:
                self._indexes.clear()
            index = self._indexes[key] = PolylineIndex(gp, key)
        return float(np.sum(index.distance(pts) ** 2))

    def detour_limit(self) -> float:
        """The longest path that may be called safe [m]: ``max_detour (L + 2 d_c)``."""
        return self.params.detour_limit(self.length)

    def too_long(self, path: FloatArray) -> bool:
        """Whether ``path`` is a detour longer than :meth:`detour_limit`."""
        return bool(arc_length(path)[-1] > self.detour_limit())

    def runaway(self, path: FloatArray) -> bool:
        """Whether a pass's ``path`` is too long to start another pass from: longer than
        :meth:`detour_limit`, or, without one (``max_detour=None``), than
        :data:`RUNAWAY` ``(L + 2 d_c)``: a string flung that far holds a hundred times the
        masses of the plan, and a pass of it takes minutes, for no path anyone drives."""
        limit = self.detour_limit()
        if math.isinf(limit):
            limit = RUNAWAY * (self.length + 2.0 * self.params.safety_margin)
        return bool(arc_length(path)[-1] > limit)

    def endpoints_clear(self) -> tuple[bool, bool]:
        """Whether the start and the goal keep the margin (else no path can be safe)."""
        d_c = self.params.safety_margin
        clr = self.grid.clearance(self.global_path[[0, -1]])
        return bool(clr[0] >= d_c), bool(clr[1] >= d_c)


def evenly(path: FloatArray, spacing: float) -> FloatArray:
    """``path`` resampled evenly at about ``spacing`` (points on the path)."""
    n = max(2, int(math.ceil(arc_length(path)[-1] / spacing)) + 1)
    return resample(path, n)


def freeze(a: FloatArray) -> FloatArray:
    """A contiguous read-only float64 copy (results are immutable)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a
