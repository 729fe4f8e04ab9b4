"""The planner: one reshaping pass (Algorithm 1) and the iteration to a safe path
(Algorithm 2), with the outcome of a plan."""

from __future__ import annotations

import enum
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import InputError, ParamsError
from .environment import OccupancyGrid
from .field import ObstacleField
from .geometry import arc_length, as_path, resample
from .metrics import Collision, collision, path_deviation
from .params import Params
from .route import clearance_route
from .spline import fit_resample
from .stepping import Observer, Outcome, integrate
from .string import String

__all__ = ["MAX_MASSES", "IterationRecord", "Result", "Status", "plan", "reshape"]

MAX_MASSES = 100_000
"""Most masses a string may have (and ten times as many output points)."""
MAX_KERNEL_CELLS = 2_000
"""Largest obstacle-force cutoff, in cells of the grid."""

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]


class Status(enum.Enum):
    """How a plan ended. The string value is what the command line and JSON show."""

    SAFE = "safe"
    """The returned path keeps the safety margin everywhere along it."""
    UNSAFE = "unsafe"
    """``max_iters`` reached (and the rescue, if on, failed): the path collides."""
    INVALID_START = "invalid_start"
    """The start is closer than ``d_c`` to an obstacle: no path can be safe."""
    INVALID_GOAL = "invalid_goal"
    """The goal is closer than ``d_c`` to an obstacle: no path can be safe."""
    DIVERGED = "diverged"
    """The integration went non-finite even with smaller steps; the input path is returned."""
    TIMEOUT = "timeout"
    """``time_budget`` ran out; the best path so far is returned (``safe`` tells if it is)."""

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class IterationRecord:
    """One iteration of Algorithm 2, for figures and diagnostics."""

    iteration: int
    masses: FloatArray
    """The masses at the end of the pass."""
    path: FloatArray
    """The spline-resampled path of the pass."""
    check: Collision
    """Its collision check (evaluation points, their clearance)."""
    steps: int
    outcome: str
    rescue: bool


@dataclass(frozen=True)
class Result:
    """Outcome of :func:`plan` or :func:`reshape`. Arrays are float64 and read-only."""

    path: FloatArray
    """Local path ``x_lP``, ``(M, 2)``, evenly spaced in arc length, exact start and goal."""
    safe: bool
    """True only if ``path`` keeps ``safety_margin`` everywhere along it (exact check)."""
    status: Status
    iterations: int
    """Passes of Algorithm 1 run (0 when the global path was already safe)."""
    steps: int
    """Integration steps over all passes."""
    curvature: FloatArray
    """Signed curvature at each point of ``path`` [1/m]."""
    min_clearance: float
    """Exact minimum distance from ``path`` to the sensed points [m]."""
    deviation: float
    """Path deviation ``dP = sum_i e(x_i)^2`` from the global path [m^2]."""
    params: Params
    """The parameters used, every derived field resolved."""
    time_s: float = 0.0
    """Wall-clock planning time [s]."""
    rescued: bool = False
    """True when the path came from the rescue restart (see ``Params.rescue``)."""
    history: tuple[IterationRecord, ...] = field(default=(), repr=False)


# ---------------------------------------------------------------------------------------
class _Problem:
    """Validated input and the caches shared by the passes of one plan."""

    def __init__(self, global_path: ArrayLike, grid: OccupancyGrid, params: Params | None):
        if not isinstance(grid, OccupancyGrid):
            raise InputError(f"grid: expected an OccupancyGrid, got {type(grid).__name__}")
        if params is None:
            params = Params()
        if not isinstance(params, Params):
            raise InputError(f"params: expected a Params, got {type(params).__name__}")
        self.global_path = as_path(global_path, name="global_path")
        self.grid = grid
        self.params = params.resolve(grid.resolution)
        p = self.params
        assert p.spacing is not None and p.out_spacing is not None and p.field_cutoff is not None
        length = float(arc_length(self.global_path)[-1])
        for what, spacing, most in (("masses", p.spacing, MAX_MASSES),
                                    ("output points", p.out_spacing, 10 * MAX_MASSES)):
            count = length / spacing
            if not count <= most:
                raise InputError(
                    f"global_path: {length:.3g} m long is {count:.3g} {what} at spacing "
                    f"{spacing:.3g} m (at most {most}); split the path or raise the spacing"
                )
        if not p.field_cutoff / grid.resolution <= MAX_KERNEL_CELLS:
            raise ParamsError(
                f"Params.field_cutoff: {p.field_cutoff:.3g} m is "
                f"{p.field_cutoff / grid.resolution:.3g} cells at resolution {grid.resolution} m "
                f"(at most {MAX_KERNEL_CELLS}); lower obstacle_radius, obstacle_decay or spacing"
            )
        # the field and the rescue route only need the map around the path: on a large
        # map, work on a window (the collision check always uses the whole grid)
        pad = max(5.0, 0.5 * length) + (self.params.field_cutoff or 0.0)
        self.window = grid.crop(self.global_path.min(axis=0) - pad,
                                self.global_path.max(axis=0) + pad)
        self._fields: dict[float, ObstacleField] = {}
        self._strings: dict[tuple[int, float | None], String] = {}

    def string(self, masses: FloatArray, params: Params) -> String:
        """A string for ``masses``: a pooled one of the same size, reset, or a new one."""
        key = (len(masses), params.dt)
        s = self._strings.get(key)
        if s is None or s.params is not params or type(s) is not String:
            s = String(masses, params)
            self._strings[key] = s
        else:
            s.reset(masses)
        return s

    def field(self, a1: float) -> ObstacleField:
        if a1 not in self._fields:
            p = self.params
            assert p.obstacle_decay is not None and p.field_cutoff is not None
            ratio = a1 / (p.obstacle_radius or a1)
            self._fields[a1] = ObstacleField.compute(
                self.window,
                a1=a1,
                a3=p.obstacle_decay * ratio,
                n=p.obstacle_exponent,
                cutoff=p.field_cutoff * ratio,
                stiff_clearance=0.5 * p.safety_margin,
            )
        return self._fields[a1]

    def check(self, path: FloatArray, *, exact: bool = True) -> Collision:
        return collision(path, self.grid, self.params.safety_margin, exact=exact)


def _masses(path: FloatArray, h: float, extra_s: FloatArray | None = None) -> FloatArray:
    """Resample ``path`` at spacing about ``h``, plus points at arc lengths ``extra_s``."""
    s = arc_length(path)
    n = max(3, int(math.ceil(s[-1] / h)) + 1)
    t = np.linspace(0.0, s[-1], n)
    if extra_s is not None and len(extra_s):
        # one inserted mass per half spacing at most, and none on top of a regular one
        gap = s[-1] / (n - 1)
        e = np.unique(np.clip(extra_s, 0.0, s[-1]))
        keep = np.zeros(len(e), dtype=bool)
        last = -np.inf
        for k, v in enumerate(e):
            if v - last >= 0.5 * gap:
                keep[k] = True
                last = v
        e = e[keep][: 3 * n]  # never more than three inserted masses per regular one
        near = np.abs(e[:, None] - t[None, :]).min(axis=1) < 0.25 * gap
        t = np.union1d(t, e[~near])
    out = np.column_stack((np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])))
    out[0], out[-1] = path[0], path[-1]
    return out


def _one_pass(
    prob: _Problem,
    start_path: FloatArray,
    *,
    iteration: int,
    extra_s: FloatArray | None,
    label: int | None = None,
    rng: np.random.Generator,
    observer: Observer | None,
    injection: str,
    deadline: float | None,
) -> tuple[FloatArray, FloatArray, FloatArray, int, Outcome, Collision]:
    """Algorithm 1 from ``start_path``: masses, string, integration, spline.

    Returns the output path, its curvature, the final masses, steps, the outcome and the
    path's (sampled) collision check.
    """
    p = prob.params
    assert p.spacing is not None and p.obstacle_radius is not None and p.out_spacing is not None
    lam = p.decay ** (iteration - 1)
    a1 = p.obstacle_radius * lam
    scale = p.obstacle_gain * lam
    masses = _masses(start_path, p.spacing, extra_s)
    fld = prob.field(a1)
    steps = 0
    run = None
    for attempt in range(3):
        pp = p if attempt == 0 else p.replace(dt=(run.dt if run else 1.0) * 0.25)
        string = prob.string(masses, pp) if attempt == 0 else String(masses, pp)
        run = integrate(
            string, fld, scale, pp, prob.grid, rng=rng,
            iteration=label if label is not None else iteration,
            observer=observer, injection=injection, deadline=deadline,
        )
        steps += run.steps
        if run.outcome is not Outcome.DIVERGED:
            break
        log.warning("pass %d diverged at dt=%.3g s; retrying with a smaller step", iteration, run.dt)
    assert run is not None
    if run.outcome is Outcome.DIVERGED:
        return (start_path, np.zeros(len(start_path)), masses, steps, run.outcome,
                prob.check(start_path, exact=False))
    path, kappa = fit_resample(
        run.positions, p.out_spacing, smoothing=p.smoothing, scale=prob.grid.resolution
    )
    chk = prob.check(path, exact=False)
    if p.smoothing > 0 and chk.collides:
        # smoothing may cut a corner the masses kept: interpolate them instead
        alt, alt_k = fit_resample(run.positions, p.out_spacing, smoothing=0.0)
        alt_chk = prob.check(alt, exact=False)
        if not alt_chk.collides:
            path, kappa, chk = alt, alt_k, alt_chk
    return path, kappa, run.positions, steps, run.outcome, chk


def _freeze(a: FloatArray) -> FloatArray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _result(
    prob: _Problem,
    path: FloatArray,
    curvature: FloatArray,
    status: Status | None,
    iterations: int,
    steps: int,
    t0: float,
    *,
    rescued: bool = False,
    history: tuple[IterationRecord, ...] = (),
    check: Collision | None = None,
) -> Result:
    chk = check if check is not None else prob.check(path)
    safe = not chk.collides
    if status is None:
        status = Status.SAFE if safe else Status.UNSAFE
    return Result(
        path=_freeze(path),
        safe=safe,
        status=status,
        iterations=iterations,
        steps=steps,
        curvature=_freeze(curvature),
        min_clearance=chk.min_clearance,
        deviation=path_deviation(path, prob.global_path),
        params=prob.params,
        time_s=time.perf_counter() - t0,
        rescued=rescued,
        history=history,
    )


def _evenly(prob: _Problem, path: FloatArray) -> FloatArray:
    """The input path resampled evenly at the output spacing (points on the path)."""
    assert prob.params.out_spacing is not None
    n = max(2, int(math.ceil(arc_length(path)[-1] / prob.params.out_spacing)) + 1)
    return resample(path, n)


def _check_injection(injection: str) -> None:
    if injection not in ("batch", "callback"):
        raise InputError(f"injection: expected 'batch' or 'callback', got {injection!r}")


def _endpoint_status(prob: _Problem) -> Status | None:
    d_c = prob.params.safety_margin
    clr = prob.grid.clearance(prob.global_path[[0, -1]])
    if clr[0] < d_c:
        return Status.INVALID_START
    if clr[1] < d_c:
        return Status.INVALID_GOAL
    return None


def reshape(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    params: Params | None = None,
    *,
    observer: Observer | None = None,
    injection: str = "batch",
) -> Result:
    """One pass of Algorithm 1: the string settles once under the obstacle force.

    The returned path is spline-resampled; ``safe`` says whether it keeps the margin.

    Examples
    --------
    >>> import numpy as np
    >>> grid = OccupancyGrid(np.zeros((50, 50)), resolution=0.2)
    >>> line = np.array([[1.0, 5.0], [9.0, 5.0]])
    >>> r = reshape(line, grid, Params(safety_margin=0.3))
    >>> bool(r.safe), float(np.abs(r.path[:, 1] - 5.0).max()) < 1e-9
    (True, True)
    """
    t0 = time.perf_counter()
    _check_injection(injection)
    prob = _Problem(global_path, grid, params)
    bad = _endpoint_status(prob)
    if bad is not None:
        return _result(prob, _evenly(prob, prob.global_path), np.zeros(0), bad, 0, 0, t0)
    rng = np.random.default_rng(prob.params.seed)
    path, kappa, masses, steps, outcome, _ = _one_pass(
        prob, prob.global_path, iteration=1, extra_s=None, rng=rng, observer=observer,
        injection=injection, deadline=None,
    )
    status = Status.DIVERGED if outcome is Outcome.DIVERGED else None
    if status is Status.DIVERGED:
        path = _evenly(prob, prob.global_path)
        kappa = np.zeros(len(path))
    chk = prob.check(path)
    rec = IterationRecord(1, _freeze(masses), _freeze(path), chk, steps, outcome.value, False)
    return _result(prob, path, kappa, status, 1, steps, t0, history=(rec,), check=chk)


def plan(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    params: Params | None = None,
    *,
    observer: Observer | None = None,
    injection: str = "batch",
    initial: ArrayLike | None = None,
) -> Result:
    """Algorithm 2: reshape the global path until it is collision-free.

    Parameters
    ----------
    global_path : array_like, shape (N, 2)
        The desired global path ``x_dGP`` [m]; consecutive repeated points are dropped.
    grid : OccupancyGrid
        The sensed environment. Parts of the path outside the grid see no obstacles.
    params : Params, optional
        Defaults work on metre-scale maps; usually only ``safety_margin`` is set.
    observer : callable, optional
        Called with a :class:`~rvp_pymunk.stepping.Frame` after every integration step.
    injection : {"batch", "callback"}
        How the obstacle force reaches pymunk: one batched call per step, or a velocity
        callback per body. Same trajectories, bit for bit.
    initial : array_like, shape (K, 2), optional
        A warm start: the string starts from this path (same start and goal as
        ``global_path``) instead of from the global path; deviation is still measured from
        ``global_path``. If it is already safe it is returned as it is.

    Returns
    -------
    Result
        ``result.safe`` is true only if ``result.path`` keeps the margin everywhere.

    Examples
    --------
    >>> import numpy as np
    >>> values = np.zeros((40, 100)); values[18:23, 48:53] = 1  # a 1 m box on the path
    >>> grid = OccupancyGrid(values, resolution=0.2)
    >>> r = plan([[1.0, 4.1], [19.0, 4.1]], grid, Params(safety_margin=0.3))
    >>> r.status.value, bool(r.min_clearance >= 0.3)
    ('safe', True)
    """
    t0 = time.perf_counter()
    _check_injection(injection)
    prob = _Problem(global_path, grid, params)
    p = prob.params
    deadline = t0 + p.time_budget if p.time_budget is not None else None
    bad = _endpoint_status(prob)
    first = _evenly(prob, prob.global_path)
    start_path = prob.global_path
    if initial is not None:
        start_path = as_path(initial, name="initial")
        gap = max(np.hypot(*(start_path[0] - first[0])), np.hypot(*(start_path[-1] - first[-1])))
        if gap > 1e-6 * max(1.0, float(np.abs(first).max())):
            raise InputError("initial: must start and end where global_path does")
        start_path = start_path.copy()
        start_path[0], start_path[-1] = first[0], first[-1]
    if bad is not None:
        return _result(prob, first, np.zeros(len(first)), bad, 0, 0, t0)
    chk = prob.check(prob.global_path, exact=False)
    if not chk.collides:
        # the global path is safe: it is the answer (paper Algorithm 2, line 2)
        fchk = prob.check(first)
        if not fchk.collides:
            return _result(prob, first, np.zeros(len(first)), None, 0, 0, t0, check=fchk)
    if initial is not None:
        warm = _evenly(prob, start_path)
        wchk = prob.check(warm)
        if not wchk.collides:
            return _result(prob, warm, np.zeros(len(warm)), None, 0, 0, t0, check=wchk)
    rng = np.random.default_rng(p.seed)
    history: list[IterationRecord] = []
    total_steps = 0
    best: tuple[float, float, FloatArray, FloatArray, bool] | None = None  # (-safe, dev, ...)
    timed_out = False

    def run(start: FloatArray, rescue: bool, iters: int) -> bool:
        nonlocal total_steps, best, timed_out
        x = start
        extra: FloatArray | None = None
        prev: tuple[int, float] | None = None
        for k in range(1, iters + 1):
            path, kappa, masses, steps, outcome, c = _one_pass(
                prob, x, iteration=k, extra_s=extra, label=len(history) + 1, rng=rng,
                observer=observer,
                injection=injection, deadline=deadline,
            )
            total_steps += steps
            history.append(
                IterationRecord(len(history) + 1, _freeze(masses), _freeze(path), c, steps,
                                outcome.value, rescue)
            )
            if outcome is not Outcome.DIVERGED:
                safe = not c.collides
                key = (0.0 if safe else 1.0, path_deviation(path, prob.global_path)
                       if safe else -c.min_clearance)
                if best is None or key < (best[0], best[1]):
                    best = (key[0], key[1], path, kappa, rescue)
                if safe:
                    return True
            if outcome is Outcome.TIMEOUT or (
                deadline is not None and time.perf_counter() > deadline
            ):
                timed_out = True
                return False
            bad_pts = c.clearance < p.safety_margin
            n_bad = int(bad_pts.sum())
            if p.rescue and not rescue and c.min_clearance < p.rescue_clearance * prob.grid.resolution:
                # the string still runs through an obstacle after a full pass: the field
                # pushes it along itself there (a thin wall across it, say), and more passes
                # only push the rest further out. Hand over to the rescue at once.
                log.info("string still inside an obstacle after pass %d: go to the rescue", k)
                return False
            if p.rescue and prev is not None and n_bad >= prev[0] and (
                c.min_clearance <= prev[1] + 0.05 * prob.grid.resolution
            ):
                log.info("no progress at iteration %d: stop, go to the rescue", k)
                return False
            prev = (n_bad, c.min_clearance)
            # insert the violating evaluation points into the next string (x_add)
            x = path
            # the evaluation points lie on the path, in order: their arc length is the path's
            extra = arc_length(c.points)[bad_pts]
        return False

    ok = run(start_path, rescue=False, iters=p.max_iters)
    if not ok and not timed_out and p.rescue:
        log.info("Algorithm 2 ended unsafe; restarting from a clearance route")
        route = clearance_route(
            prob.window, prob.global_path[0], prob.global_path[-1], p.safety_margin,
            reference=prob.global_path,
        )
        # smooth the staircase of cell centres, as much as the clearance allows; RVP then
        # reshapes the string from there
        assert p.out_spacing is not None
        guides = [fit_resample(route, p.out_spacing, smoothing=sm, scale=grid.resolution)
                  for sm in (0.5, 0.1, 0.0)]
        even = _evenly(prob, route)
        guides.append((even, np.zeros(len(even))))
        safe_guide = next((gk for gk in guides if not prob.check(gk[0], exact=False).collides),
                          None)
        guide, guide_k = safe_guide if safe_guide is not None else guides[0]
        ok = run(guide, rescue=True, iters=min(3, p.max_iters))
        if not ok and not timed_out and safe_guide is not None:
            # the string could not improve on the route: the route itself is the answer
            best = (0.0, path_deviation(guide, prob.global_path), guide, guide_k, True)
            ok = True
    if best is None:
        status = Status.TIMEOUT if timed_out else Status.DIVERGED
        return _result(prob, first, np.zeros(len(first)), status, len(history), total_steps, t0,
                       history=tuple(history))
    _, _, path, kappa, rescued = best
    final = Status.TIMEOUT if timed_out and not ok else None
    return _result(prob, path, kappa, final, len(history), total_steps, t0,
                   rescued=rescued, history=tuple(history))
