"""Algorithm 2 of the paper: iterate reshaping passes until the path is collision-free.

:func:`plan` follows the paper's Algorithm 2 (``x_lP <- x_dGP``; while ``delta_c(x_lP)``:
run Algorithm 1 (:func:`rvp_pymunk.core.reshape.one_pass`) with ``a1, a2`` scaled by
``lambda^(k-1)``, insert the violating evaluation points ``x_add``, stop at ``max_iters``),
restarting once from ``x_dGP`` under the sided field (:mod:`rvp_pymunk.core.sided`) when a
pass leaves the string through an obstacle or stalls; then, if that ends unsafe, the rescue
(:mod:`rvp_pymunk.core.rescue`). :func:`reshape` is one
pass of Algorithm 1 alone. Both return an immutable :class:`Result`.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from ..errors import InputError, ParamsError
from .budget import Budget
from .curvature import round_off
from .environment import OccupancyGrid
from .geometry import arc_length, as_path
from .metrics import Collision, max_curvature, signed_curvature
from .params import Params
from .problem import MAX_KERNEL_CELLS, MAX_MASSES, RUNAWAY, Model, Problem, evenly, freeze
from .rescue import Guide, rescue_guide
from .reshape import Observer, Outcome, check_injection, one_pass
from .tighten import ROUTE_FACTOR, tighten

__all__ = ["MAX_MASSES", "IterationRecord", "Model", "Result", "Status", "plan", "reshape"]

log = logging.getLogger(__name__)

HANDOVER = 0.4
"""Under ``Params.time_budget`` (with the rescue on), the share of the budget the paper's
loop may spend before it hands over to the rescue, its pass cut short there. A real-time
plan needs a safe path by its deadline first, and the rescue needs time of its own: its
grid route takes about 20 ms on a laser scan's window of 0.05 m cells (docs/performance.md).
Without a budget, or when the loop ends sooner, nothing changes."""

WARM_END_TOLERANCE = 1e-3
"""[cells] A warm start (``plan(initial=...)``) may start and end this far from the global
path's ends, in grid cells; its ends are then moved onto them. A fraction of a cell: a
move the grid cannot resolve, yet far above the rounding of coordinates in any frame
(about 1e-9 m at UTM northings), so the same warm start is accepted or refused in a local
frame and in a map frame far from its origin (a tolerance relative to the coordinates was
5 m at UTM northings)."""


class Status(enum.Enum):
    """How a plan ended. The string value is what the command line and JSON show."""

    SAFE = "safe"
    """The returned path keeps the safety margin everywhere along it (to every sensed point,
    or occupied square, of the whole grid passed) and is no absurd detour
    (``Params.max_detour``)."""
    UNSAFE = "unsafe"
    """``max_iters`` reached (and the rescue, if on, failed): the path collides."""
    INVALID_START = "invalid_start"
    """The start is closer than ``d_c`` to an obstacle: no path can be safe."""
    INVALID_GOAL = "invalid_goal"
    """The goal is closer than ``d_c`` to an obstacle: no path can be safe."""
    DIVERGED = "diverged"
    """The integration went non-finite even with smaller steps; the input path is returned
    (and it collides: an input path, evenly resampled, that keeps the margin is ``SAFE``)."""
    TIMEOUT = "timeout"
    """``time_budget`` ran out; the best path so far is returned (``safe`` tells if it is)."""
    DETOUR_TOO_LONG = "detour_too_long"
    """The path keeps the margin but is longer than ``Params.max_detour (L + 2 d_c)``
    (``L`` the global path's length): an absurd detour (off the map, say) is not safe."""
    CURVATURE = "curvature"
    """Safe paths were found, but none within ``Params.max_curvature``, even with more room
    and rounding (:mod:`rvp_pymunk.core.curvature`): the safe one of least maximum curvature
    is returned (``safe`` is true, the limit is exceeded)."""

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
    """True only if ``path`` keeps ``safety_margin`` everywhere along it (exact check against
    the whole grid passed) and is no longer than ``Params.max_detour`` allows."""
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
    """The parameters used, every derived field resolved but ``dt``: ``None`` there means the
    time step was chosen per pass from the stiffest mode (it changes with the gain)."""
    time_s: float = 0.0
    """Wall-clock planning time [s]."""
    rescued: bool = False
    """True when the path came from the rescue restart (see ``Params.rescue``)."""
    history: tuple[IterationRecord, ...] = field(default=(), repr=False)


# ---------------------------------------------------------------------------------------
def _result(
    prob: Problem,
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
    deviation: float | None = None,
) -> Result:
    """The :class:`Result` of ``path``: ``check`` its exact collision check and ``deviation``
    its deviation when already known (computed otherwise)."""
    chk = check if check is not None else prob.check(path)
    # an end closer than d_c makes no path safe, also where the endpoint's distance and the
    # segment's round to the two sides of d_c
    safe = not chk.collides and status not in (Status.INVALID_START, Status.INVALID_GOAL)
    if safe and status is Status.DIVERGED:
        status = None  # the input path returned keeps the margin: the status says so
    if safe and prob.too_long(path):
        safe = False
        if status is None or status is Status.TIMEOUT:
            status = Status.DETOUR_TOO_LONG
    if status is None:
        status = Status.SAFE if safe else Status.UNSAFE
    return Result(
        path=freeze(path),
        safe=safe,
        status=status,
        iterations=iterations,
        steps=steps,
        curvature=freeze(curvature),
        min_clearance=chk.min_clearance,
        deviation=prob.deviation(path) if deviation is None else deviation,
        params=prob.params,
        time_s=time.perf_counter() - t0,
        rescued=rescued,
        history=history,
    )


def _endpoint_status(prob: Problem) -> Status | None:
    start_ok, goal_ok = prob.endpoints_clear()
    if not start_ok:
        return Status.INVALID_START
    if not goal_ok:
        return Status.INVALID_GOAL
    return None


def reshape(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    params: Params | None = None,
    *,
    observer: Observer | None = None,
    injection: str = "batch",
    model: Model | None = None,
) -> Result:
    """One pass of Algorithm 1: the string settles once under the obstacle force.

    The returned path is spline-resampled; ``safe`` says whether it keeps the margin.
    ``model`` swaps the string or the force law (:class:`~rvp_pymunk.core.problem.Model`).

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
    check_injection(injection)
    prob = Problem(global_path, grid, params, model)
    bad = _endpoint_status(prob)
    if bad is not None:
        first = evenly(prob.global_path, prob.params.out_spacing)
        return _result(prob, first, signed_curvature(first), bad, 0, 0, t0)
    rng = np.random.default_rng(prob.params.seed)
    ps = one_pass(prob, prob.global_path, iteration=1, extra_s=None, rng=rng,
                  observer=observer, injection=injection)
    status = Status.DIVERGED if ps.outcome is Outcome.DIVERGED else None
    path, kappa = ps.path, ps.curvature
    if status is Status.DIVERGED:
        path = evenly(prob.global_path, prob.params.out_spacing)
        kappa = signed_curvature(path)
    chk = prob.check(path)
    rec = IterationRecord(1, freeze(ps.masses), freeze(path), chk, ps.steps, ps.outcome.value,
                          False)
    return _result(prob, path, kappa, status, 1, ps.steps, t0, history=(rec,), check=chk)


@dataclass(frozen=True)
class _Best:
    """The best pass so far: safe before unsafe, then least deviation (safe) or most
    clearance (unsafe)."""

    rank: tuple[float, float]
    path: FloatArray
    curvature: FloatArray
    rescued: bool
    check: Collision | None = None
    """The exact collision check of ``path`` when the pass made one (the tightening's)."""

    def known(self) -> dict[str, Any]:
        """What :func:`_result` need not compute again for this path."""
        return {"check": self.check,
                "deviation": self.rank[1] if self.rank[0] == 0.0 else None}


class _Search:
    """The state of Algorithm 2 across its passes: history, steps, best path, time."""

    def __init__(self, prob: Problem, rng: np.random.Generator, observer: Observer | None,
                 injection: str, budget: Budget | None):
        self.prob, self.rng, self.observer = prob, rng, observer
        self.injection, self.budget = injection, budget
        self.history: list[IterationRecord] = []
        self.steps = 0
        self.best: _Best | None = None
        self.safe: list[_Best] = []
        """Every safe pass, for the curvature limit to choose among."""
        self.timed_out = False
        self.guide: Guide | None = None
        """The rescue's guide: the tightening ties a rescued string's anchors to its tight
        route (``guide.anchor``)."""
        self.handover: Budget | None = None
        """When a budget is set: the share of it after which the paper's loop hands over
        to the rescue (:data:`HANDOVER`), its pass cut short there."""
        self.resume: tuple[int, FloatArray, FloatArray | None, Mapping[str, Any],
                           _Best | None] | None = None
        """Where the paper's loop stopped early for the rescue (before ``max_iters``): the next
        iteration, its start path (the global path, under the sided field) and ``x_add``, the
        generator's state, the best (unsafe) pass so far; :func:`_paper_alone` goes on from
        there."""

    def _keep(self, ps_path: FloatArray, kappa: FloatArray, c: Collision, rescue: bool,
              *, exact: bool = False) -> bool:
        """Remember the pass if it is the best so far (``exact``: ``c`` is its exact check);
        True if it is safe (and no absurd detour)."""
        safe = not c.collides and not self.prob.too_long(ps_path)
        rank = (0.0 if safe else 1.0,
                self.prob.deviation(ps_path) if safe else -c.min_clearance)
        cand = _Best(rank, ps_path, kappa, rescue, c if exact else None)
        if safe:
            self.safe.append(cand)
        if self.best is None or rank < self.best.rank:
            self.best = cand
        return safe

    def within_curvature(self) -> bool:
        """Apply ``Params.max_curvature``: the best becomes the safe pass of least deviation
        within the limit; False (the best becomes the safe pass of least maximum curvature)
        when no safe pass is within it."""
        limit = self.prob.params.max_curvature
        if limit is None or not self.safe:
            return True
        kmax = [max_curvature(c.path) for c in self.safe]
        ok = [c for c, k in zip(self.safe, kmax, strict=True) if k <= limit]
        if ok:
            self.best = min(ok, key=lambda c: c.rank)
            return True
        self.best = self.safe[int(np.argmin(kmax))]
        return False

    def iterate(self, start: FloatArray, *, rescue: bool, iters: int, first: int = 1,
                extra: FloatArray | None = None, handover: bool = True,
                sided: bool = False) -> bool:
        """Algorithm 2's loop from ``start`` (iterations ``first .. iters``, the first with
        the masses ``extra`` inserted); True when a pass gave a safe path. A pass of the
        paper's field that leaves the string through an obstacle, or makes no progress, is
        followed by a restart from the global path under the sided field (:mod:`.sided`;
        ``sided``: from the start). With ``handover`` (and ``Params.rescue``) the loop stops
        there instead, for the rescue, and :attr:`resume` says where the restart would
        begin."""
        prob, p = self.prob, self.prob.params
        res = prob.grid.resolution
        early = p.rescue and handover
        x = start
        prev: tuple[int, float] | None = None
        hand = self.handover if early and not rescue else None
        for k in range(first, iters + 1):
            if not prob.kernel_fits(k):
                # Params.decay > 1: this iteration's force would reach beyond the kernel bound
                log.info("iteration %d: the growing force would reach over %d cells: stop", k,
                         MAX_KERNEL_CELLS)
                return False
            ps = one_pass(prob, x, iteration=k, extra_s=extra, label=len(self.history) + 1,
                          rng=self.rng, observer=self.observer, injection=self.injection,
                          budget=self.budget if hand is None else hand, sided=sided)
            c = ps.check
            self.steps += ps.steps
            self.history.append(IterationRecord(len(self.history) + 1, freeze(ps.masses),
                                                freeze(ps.path), c, ps.steps,
                                                ps.outcome.value, rescue))
            if ps.outcome is not Outcome.DIVERGED and self._keep(ps.path, ps.curvature, c, rescue):
                return True
            if hand is not None and hand.spent():  # (a pass cut at the hand-over is past it)
                # the share of the budget the paper's loop may spend is spent: the rest is
                # the rescue's (no resume: a pass cut short is no state rescue=False reaches).
                # Even past the deadline (a first pass whose field alone took longer): the
                # rescue's route is a safe answer where the unsafe pass is none
                log.info("pass %d: %.0f %% of the time budget spent: go to the rescue", k,
                         100 * HANDOVER)
                return False
            if self.budget is not None and self.budget.spent():
                self.timed_out = True
                return False
            if prob.runaway(ps.path):
                # an absurd detour (a huge gain or time step flung the string away): the next
                # pass would start from it, with a string of that length; stop here
                log.info("pass %d gave a path longer than max_detour allows (or, without it, "
                         "%g times the plan's): stop", k, RUNAWAY)
                return False
            bad_pts = c.clearance < p.safety_margin
            n_bad = int(bad_pts.sum())
            # insert the violating evaluation points into the next string (x_add); they lie
            # on the path, in order, so their arc length is the path's
            x_next, extra_next = ps.path, arc_length(c.points)[bad_pts]
            stalled = prev is not None and n_bad >= prev[0] and (
                c.min_clearance <= prev[1] + 0.05 * res)
            if not rescue and not sided and (
                    stalled or c.min_clearance < p.rescue_clearance * res):
                # the string still runs through an obstacle after a full pass (the field
                # pushes it along itself there, or the two ends of an obstacle pushed it to
                # two sides), or it stalled: more passes from here only push the rest further
                # out. Restart from the global path under the sided field (or, with the
                # rescue on, hand over to it first)
                log.info("pass %d left the string through an obstacle or stalled: %s", k,
                         "go to the rescue" if early else "restart under the sided field")
                if early:
                    if k < iters:
                        self.resume = (k + 1, prob.global_path, None,
                                       self.rng.bit_generator.state, self.best)
                    return False
                x, extra, prev, sided = prob.global_path, None, None, True
                continue
            if early and rescue and stalled:
                log.info("no progress at iteration %d: stop", k)
                return False
            prev = (n_bad, c.min_clearance)
            x, extra = x_next, extra_next
        return False

    def tighten(self) -> None:
        """The tightening phase (:mod:`rvp_pymunk.core.tighten`) from the best safe path:
        the safe settlings with less deviation replace it."""
        best = self.best
        if best is None or best.rank[0] != 0.0:
            return
        if self.budget is not None and self.budget.spent():
            return  # no budget left (nor, for a rescued string, for its tight route)
        for s in tighten(self.prob, best.path, rng=self.rng, first_label=len(self.history) + 1,
                         observer=self.observer, injection=self.injection,
                         budget=self.budget,
                         anchor_path=(self.guide.anchor if best.rescued and self.guide
                                      else None),
                         first=ROUTE_FACTOR if best.rescued else 1.0):
            self.steps += s.steps
            self.history.append(IterationRecord(len(self.history) + 1, freeze(s.masses),
                                                freeze(s.path), s.check, s.steps,
                                                "tighten", best.rescued))
            if not s.check.collides:
                self._keep(s.path, s.curvature, s.check, best.rescued, exact=True)


def _go_on(prob: Problem, search: _Search, observer: Observer | None, injection: str,
           budget: Budget | None, *, carry: bool) -> tuple[_Search, bool] | None:
    """Algorithm 2's loop without the rescue, from where ``search`` handed over to it: the
    same passes ``rescue=False`` would run next (the sided restart: same start, generator
    state and best pass so far); the search (after ``search``'s passes and steps if
    ``carry``) and whether a pass was safe. None when the budget is spent before it starts."""
    if budget is not None and budget.spent():
        return None
    assert search.resume is not None
    k, x, extra, state, best = search.resume
    rng = np.random.default_rng()
    rng.bit_generator.state = state
    alone = _Search(prob, rng, observer, injection, budget)
    alone.best = best
    if carry:
        alone.history, alone.steps = list(search.history), search.steps
    ok = alone.iterate(x, rescue=False, iters=prob.params.max_iters, first=k, extra=extra,
                       handover=False, sided=True)
    return alone, ok


def _paper_alone(prob: Problem, search: _Search, observer: Observer | None, injection: str,
                 budget: Budget | None, t0: float) -> Result | None:
    """:func:`_go_on`, then the tightening; the same path and status as ``rescue=False``
    (short of the curvature round-off, which it does not run), its own passes only in
    ``history``. None when the budget is spent before it starts."""
    on = _go_on(prob, search, observer, injection, budget, carry=False)
    if on is None:
        return None
    alone, ok = on
    p = prob.params
    if ok and p.tighten:
        alone.tighten()
    if alone.best is None:  # no pass but diverged ones: the input path, as rescue=False's
        first = evenly(prob.global_path, p.out_spacing)
        return _result(prob, first, signed_curvature(first),
                       Status.TIMEOUT if alone.timed_out else Status.DIVERGED,
                       len(alone.history), alone.steps, t0, history=tuple(alone.history))
    final = Status.TIMEOUT if alone.timed_out and not ok else None
    if ok and not alone.within_curvature():
        final = Status.TIMEOUT if _cut(alone) else Status.CURVATURE
    return _result(prob, alone.best.path, alone.best.curvature, final, len(alone.history),
                   alone.steps, t0, history=tuple(alone.history), **alone.best.known())


def _round_off(prob: Problem, search: _Search, params: Params | None,
               observer: Observer | None, injection: str, model: Model | None) -> bool:
    """Make room and round (:mod:`rvp_pymunk.core.curvature`) when no safe pass is within
    ``Params.max_curvature``; True (and ``search.best`` is the rounded path) on success.
    The plans with a wider margin go into ``search``'s history and steps."""
    user = params if params is not None else Params()

    def replan(margin: float) -> tuple[FloatArray | None, int, bool]:
        seconds = steps = None
        if search.budget is not None:
            if search.budget.spent():
                return None, 0, False
            seconds, steps = search.budget.left()
        try:
            r = plan(prob.global_path, prob.grid,
                     user.replace(safety_margin=margin, max_curvature=None, time_budget=seconds,
                                  step_budget=steps),
                     observer=observer, injection=injection, model=model)
        except (InputError, ParamsError) as exc:  # the wider plan's own parameters
            log.info("no plan with margin %.3g m to round off: %s", margin, exc)
            return None, 0, False
        search.history.extend(r.history)
        if search.budget is not None:
            search.budget.count(r.steps)  # a nested plan's steps are this plan's too
            if (steps is not None and r.steps >= steps) or (
                    seconds is not None and r.time_s >= seconds):
                search.budget.stopped()  # it used all it was given: it may have been cut
        return (r.path if r.safe else None), r.steps, r.rescued

    found = round_off(prob, [(c.path, c.rescued) for c in search.safe], replan,
                      budget=search.budget)
    search.steps += found.steps
    search.timed_out = search.timed_out or found.cut_short
    rounded = found.rounded
    if rounded is None:
        g = found.gentlest
        b = search.best
        if g is not None and (b is None or max_curvature(g.path) < max_curvature(b.path)):
            # no path within the limit: the gentlest safe one of all tried (Status.CURVATURE)
            search.best = _Best((0.0, g.deviation), g.path, g.curvature, g.rescued, g.check)
        return False
    search.best = _Best((0.0, rounded.deviation), rounded.path, rounded.curvature,
                        rounded.rescued, rounded.check)
    return True


def _safe_as_given(prob: Problem, path: FloatArray, check: Collision, params: Params | None,
                   observer: Observer | None, injection: str, model: Model | None,
                   budget: Budget | None, t0: float) -> Result:
    """The result of a path that is safe as it was given (the global path, a warm start):
    itself, or, when it is over ``Params.max_curvature``, its round-off."""
    p = prob.params
    kappa = signed_curvature(path)  # a polyline: its discrete curvature
    if _kink(p, path) is None:
        return _result(prob, path, kappa, None, 0, 0, t0, check=check)
    search = _Search(prob, np.random.default_rng(p.seed), observer, injection, budget)
    search.best = _Best((0.0, prob.deviation(path)), path, kappa, False, check)
    search.safe.append(search.best)
    ok = _round_off(prob, search, params, observer, injection, model)
    status = None if ok else Status.TIMEOUT if _cut(search) else Status.CURVATURE
    b = search.best  # the rounded path; else the gentlest safe one (maybe the path itself)
    return _result(prob, b.path, b.curvature, status, len(search.history), search.steps, t0,
                   rescued=b.rescued, history=tuple(search.history), **b.known())


def _cut(search: _Search) -> bool:
    """Whether the budget cut the search short: an unmet curvature limit is then
    ``Status.TIMEOUT`` (not found in the budget), not ``Status.CURVATURE`` (not found)."""
    return search.timed_out or (search.budget is not None and search.budget.cut)


def _within(p: Params, path: FloatArray) -> bool:
    """Whether ``path`` keeps ``p.max_curvature`` (always, without a limit)."""
    return p.max_curvature is None or max_curvature(path) <= p.max_curvature


def _kink(p: Params, path: FloatArray) -> Status | None:
    """``Status.CURVATURE`` if ``path`` (returned as it is) exceeds ``p.max_curvature``."""
    return None if _within(p, path) else Status.CURVATURE


def _start_path(prob: Problem, initial: ArrayLike | None, first: FloatArray) -> FloatArray:
    """The string's start: the global path, or the warm start ``initial`` with the exact
    ends of the global path."""
    if initial is None:
        return prob.global_path
    start_path = as_path(initial, name="initial")
    gap = max(np.hypot(*(start_path[0] - first[0])), np.hypot(*(start_path[-1] - first[-1])))
    most = WARM_END_TOLERANCE * prob.grid.resolution
    if not gap <= most:
        raise InputError(f"initial: must start and end where global_path does (within "
                         f"{most:.3g} m), an end is {gap:.3g} m away")
    if prob.too_long(start_path):
        # no path that long may be returned, and a string laid along it costs its length
        log.warning("initial: %.3g m long, beyond the %.3g m max_detour (L + 2 d_c) allows: "
                    "not used, the string starts from the global path",
                    float(arc_length(start_path)[-1]), prob.detour_limit())
        return prob.global_path
    start_path = start_path.copy()
    start_path[0], start_path[-1] = first[0], first[-1]
    return start_path


def plan(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    params: Params | None = None,
    *,
    observer: Observer | None = None,
    injection: str = "batch",
    initial: ArrayLike | None = None,
    model: Model | None = None,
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
        Called with a :class:`~rvp_pymunk.core.reshape.Frame` after every integration step.
    injection : {"batch", "callback"}
        How the obstacle force reaches pymunk: one batched call per step, or a velocity
        callback per body. Same trajectories, bit for bit.
    initial : array_like, shape (K, 2), optional
        A warm start: the string starts from this path (same start and goal as
        ``global_path``) instead of from the global path; deviation is still measured from
        ``global_path``. If it is already safe it is returned as it is. One longer than
        ``max_detour (L + 2 d_c)`` is not used (logged): no path that long may be returned.
    model : Model, optional
        Another string or force law (:class:`~rvp_pymunk.core.problem.Model`); the pymunk
        string and the paper's law by default.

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
    check_injection(injection)
    prob = Problem(global_path, grid, params, model)
    p = prob.params
    budget = Budget.of(t0, p.time_budget, p.step_budget)
    bad = _endpoint_status(prob)
    first = evenly(prob.global_path, p.out_spacing)
    start_path = _start_path(prob, initial, first)
    if bad is not None:
        return _result(prob, first, signed_curvature(first), bad, 0, 0, t0)
    if not prob.check(prob.global_path, exact=False).collides:
        # the global path is safe: it is the answer (paper Algorithm 2, line 2)
        fchk = prob.check(first)
        if not fchk.collides:
            return _safe_as_given(prob, first, fchk, params, observer, injection, model,
                                  budget, t0)
    if start_path is not prob.global_path:
        warm = evenly(start_path, p.out_spacing)
        wchk = prob.check(warm)
        if not wchk.collides:
            return _safe_as_given(prob, warm, wchk, params, observer, injection, model,
                                  budget, t0)
    search = _Search(prob, np.random.default_rng(p.seed), observer, injection, budget)
    if budget is not None:
        search.handover = budget.part(HANDOVER)
    ok = search.iterate(start_path, rescue=False, iters=p.max_iters)
    guide = rescue_guide(prob) if not ok and not search.timed_out and p.rescue else None
    if guide is None and not ok and p.rescue and search.resume is not None:
        # no route follows the path: the paper's loop, stopped early for the rescue, goes
        # on to its end, then tightens and rounds off below: the answer is rescue=False's
        on = _go_on(prob, search, observer, injection, budget, carry=True)
        if on is None:
            search.timed_out = True  # the budget was spent at the handover
        else:
            search, ok = on
    if guide is not None:
        log.info("Algorithm 2 ended unsafe; restarting from a clearance route")
        search.guide = guide
        if budget is not None and budget.spent():
            search.timed_out = True  # no budget left for the string: only the route
        else:
            ok = search.iterate(guide.path, rescue=True, iters=min(3, p.max_iters))
        if not ok and guide.safe and not prob.too_long(guide.path):
            # the string could not improve on the route (or had no time to): the route
            # itself is the answer
            search.best = _Best((0.0, prob.deviation(guide.path)),
                                guide.path, guide.curvature, True)
            search.safe.append(search.best)
            ok = True
    if ok and p.tighten:
        search.tighten()
    history = tuple(search.history)
    if search.best is None:
        status = Status.TIMEOUT if search.timed_out else Status.DIVERGED
        return _result(prob, first, signed_curvature(first), status, len(history), search.steps,
                       t0, history=history)
    final = Status.TIMEOUT if search.timed_out and not ok else None
    if ok and not search.within_curvature() and not _round_off(prob, search, params, observer,
                                                               injection, model):
        final = Status.TIMEOUT if _cut(search) else Status.CURVATURE
    history = tuple(search.history)
    best = search.best
    out = _result(prob, best.path, best.curvature, final, len(history), search.steps, t0,
                  rescued=best.rescued, history=history, **best.known())
    if out.rescued and out.safe and search.resume is not None and not search.timed_out:
        # the paper's loop stopped early for the rescue: go on with it to its end (exactly
        # what rescue=False returns) and keep it if it is safe with less deviation
        alone = _paper_alone(prob, search, observer, injection, budget, t0)
        if alone is not None:
            # within Params.max_curvature, measured (a run-on the budget cut is TIMEOUT
            # whether it keeps the limit or not)
            better = alone.safe and _within(p, alone.path) and (
                not _within(p, out.path) or alone.deviation <= out.deviation)
            # the answer is the better run's, the work is both runs' (an observer saw both)
            out = dataclasses.replace(
                alone if better else out, time_s=time.perf_counter() - t0,
                iterations=out.iterations + alone.iterations, steps=out.steps + alone.steps,
                history=out.history + alone.history)
    if out.status is Status.CURVATURE and _cut(search):
        # the run-on was cut by the budget (or never began): not found in the budget
        out = dataclasses.replace(out, status=Status.TIMEOUT)
    return out
