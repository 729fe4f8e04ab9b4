"""Online replanning: RVP at every control sample of a moving vehicle.

:class:`Replanner` keeps the global path and its last local path between calls. At each
:meth:`Replanner.update` it takes the part of the global path within a look-ahead distance
of the vehicle, re-shapes it around what the sensors see now, warm-started from the last
local path, within an optional time budget.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length, as_path, densify, point_to_polyline_distance
from ..core.metrics import collision
from ..core.params import Params
from ..core.planner import Result, Status, plan
from ..core.problem import check_kernel
from ..errors import InputError

__all__ = ["Replanner", "crop"]

log = logging.getLogger(__name__)


def crop(grid: OccupancyGrid, lo: ArrayLike, hi: ArrayLike) -> OccupancyGrid:
    """The part of ``grid`` inside the box ``lo``-``hi`` [m]; see :meth:`OccupancyGrid.crop`."""
    return grid.crop(lo, hi)


def _at(path: FloatArray, s: FloatArray, q: float) -> FloatArray:
    return np.array([np.interp(q, s, path[:, 0]), np.interp(q, s, path[:, 1])])


def _project(path: FloatArray, s: FloatArray, p: FloatArray, lo: float = -math.inf,
             hi: float = math.inf) -> tuple[float, float]:
    """Arc length of the point of ``path`` nearest ``p`` among those with arc length in
    ``[lo, hi]`` (the whole path by default), and its distance to ``p``.

    Each segment's part inside the window is searched (a segment that only overlaps the
    window counts with that part), so a window that meets the path always gives a point."""
    a, b = path[:-1], path[1:]
    ab = b - a
    length = np.sqrt(np.einsum("ij,ij->i", ab, ab))
    den = np.maximum(length**2, 1e-300)
    # the part of each segment inside the window, as parameters [u0, u1] of [0, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        u0 = np.where(length > 0, (lo - s[:-1]) / length, 0.0)
        u1 = np.where(length > 0, (hi - s[:-1]) / length, 1.0)
    u0, u1 = np.clip(u0, 0.0, 1.0), np.clip(u1, 0.0, 1.0)
    inside = (s[1:] >= lo - 1e-9) & (s[:-1] <= hi + 1e-9)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / den, u0, np.maximum(u0, u1))
    q = a + t[:, None] * ab
    d = np.where(inside, np.hypot(*(q - p).T), np.inf)
    k = int(np.argmin(d))
    if not np.isfinite(d[k]):  # the window misses the path: its nearer end
        q_s = float(np.clip(lo, 0.0, s[-1]))
        return q_s, float(np.hypot(*(_at(path, s, q_s) - p)))
    return float(s[k] + t[k] * length[k]), float(d[k])


AT_GOAL = 1e-6
"""[cells] A pose this near every point of its local problem (in grid cells) is the local
goal itself: nothing is left to plan. Relative to the grid, not to the coordinates (that
was 5 mm at UTM northings, 1e-9 m near the origin), so the decision is the same in any
frame: far below anything the grid resolves, far above the rounding of coordinates in any
frame (about 1e-9 m at UTM northings)."""

SLIDE_SAMPLES = 2**20
"""At most about this many points of the global path are tried for a clear local goal,
forward and as many back: the slide's step is the grid resolution, or longer on a path
more than this many cells long."""

_SLIDE_CHUNK = 64
"""Points tried in the first clearance query of a slide; each next query tries twice as
many (to 2**16)."""


def _slide_step(resolution: float, length: float, total: float) -> float:
    """The local goal's slide step [m]: the grid ``resolution``, at least ``length /
    SLIDE_SAMPLES`` (a bounded number of tries along the ``length`` m that may be slid
    over) and at least 4 float spacings of the arc length ``total`` (each step moves the
    goal: ``q + step > q``)."""
    return max(resolution, length / SLIDE_SAMPLES, 4.0 * float(np.spacing(total)))


def _slide(path: FloatArray, s: FloatArray, sensed: OccupancyGrid, d_c: float, start: float,
           step: float, stop: float) -> float:
    """The first of ``start``, ``start + step``, ... (each the last plus ``step``, as a loop
    adding it would give) whose point of ``path`` keeps ``d_c`` from ``sensed``, or the
    first at or beyond ``stop``; forward (``step > 0``) the arc lengths are capped at
    ``stop``. Tried in vectorised chunks; with ``|step|`` from :func:`_slide_step`, a
    bounded number of them."""
    q, m = start, _SLIDE_CHUNK
    first = True
    while True:
        # sequential sums: the same floats as repeated ``q + step``
        qs = np.cumsum(np.concatenate(([q], np.full(m, step))))
        if not first:
            qs = qs[1:]  # q itself was tried in the last chunk
        if step > 0:
            qs = np.minimum(qs, stop)
            done = qs >= stop
        else:
            done = qs <= stop
        pts = np.column_stack((np.interp(qs, s, path[:, 0]), np.interp(qs, s, path[:, 1])))
        done |= sensed.clearance(pts) >= d_c
        if np.any(done):
            return float(qs[int(np.argmax(done))])
        q, m, first = float(qs[-1]), min(2 * m, 2**16), False


def _judge(result: Result, sensed: OccupancyGrid, d_c: float) -> Result:
    """``result`` judged against everything sensed, not only the look-ahead window it was
    planned in: ``safe``, ``status`` and ``min_clearance`` from the exact check of its path
    against the whole grid (issue 12: a path that left the window was called safe)."""
    chk = collision(result.path, sensed, d_c)
    safe = result.safe and not chk.collides
    status = Status.UNSAFE if result.safe and not safe else result.status
    if safe == result.safe and chk.min_clearance == result.min_clearance:
        return result
    return dataclasses.replace(result, safe=safe, status=status,
                               min_clearance=chk.min_clearance)


class Replanner:
    """Stateful local planner for a vehicle following ``global_path``.

    Parameters
    ----------
    global_path : (N, 2) array
        The desired global path (planned on stale information).
    params : Params
        Planner parameters; ``params.time_budget`` (or ``time_budget`` here) bounds each
        cycle: the best safe path found so far is returned with status ``timeout``.
    lookahead : float
        Length of global path re-shaped at each cycle [m].
    time_budget : float, optional
        Wall-clock budget per :meth:`update` [s].
    reroute_after : int or None
        After this many unsafe cycles in a row, plan a new global path (an integer >= 1);
        ``None``: never.

    ``lookahead``, ``time_budget`` and ``reroute_after`` are keyword-only. The global path
    is read-only (:attr:`global_path`); :meth:`set_global_path` replaces it.

    Progress along the global path (:attr:`progress`) only grows. At each update the pose
    is projected onto the part of the path from ``progress - 1 m`` to ``progress +
    lookahead``; on the first update after construction (or :meth:`set_global_path`), and
    whenever the pose is farther than ``lookahead`` from that window's nearest point (the
    vehicle jumped), it is projected onto the whole path instead.

    Each cycle plans on a window of the sensed grid around the look-ahead, but its result
    is judged on the whole sensed grid: ``safe``, ``status`` and ``min_clearance`` come from
    the exact check of the returned path against everything the caller passed.

    Examples
    --------
    >>> import numpy as np
    >>> from rvp_pymunk import OccupancyGrid, Params
    >>> v = np.zeros((50, 150)); v[22:28, 70:76] = 1
    >>> grid = OccupancyGrid(v, 0.2)
    >>> rp = Replanner([[1.0, 5.0], [29.0, 5.0]], Params(safety_margin=0.3), lookahead=12.0)
    >>> r = rp.update((1.0, 5.0), grid)
    >>> r.safe, r.path[0].tolist()
    (True, [1.0, 5.0])
    """

    def __init__(
        self,
        global_path: ArrayLike,
        params: Params | None = None,
        *,
        lookahead: float = 15.0,
        time_budget: float | None = None,
        reroute_after: int | None = 5,
    ) -> None:
        self._path: FloatArray = as_path(global_path, name="global_path")
        p = params if params is not None else Params()
        if not isinstance(p, Params):
            raise InputError(f"params: expected a Params or None, got {type(p).__name__}")
        if isinstance(lookahead, bool) or not (isinstance(lookahead, int | float)
                                               and math.isfinite(lookahead) and lookahead > 0):
            raise InputError(f"lookahead: must be a positive number, got {lookahead!r}")
        if time_budget is not None:
            p = p.replace(time_budget=time_budget)
        self.params: Params = p
        self.lookahead = float(lookahead)
        if reroute_after is not None and (isinstance(reroute_after, bool) or not isinstance(
                reroute_after, int | np.integer) or reroute_after < 1):
            raise InputError(f"reroute_after: must be an integer >= 1 or None, "
                             f"got {reroute_after!r}")
        self.reroute_after = None if reroute_after is None else int(reroute_after)
        """After this many unsafe cycles in a row, plan a new global path on what is known
        now (stale map plus sensed obstacles) from the pose to the goal; ``None``: never."""
        self._s = arc_length(self._path)
        self.progress = 0.0
        """Arc length along the global path reached so far [m]."""
        self.last: FloatArray | None = None
        self._last_goal_s = 0.0
        self.cycles = 0
        self.reroutes = 0
        self._unsafe = 0
        self.blocked: tuple[FloatArray, float] | None = None
        """Set when the last reroute found no global route that keeps the margin on what is
        known: the exact least clearance [m] of the best route it found, and a point of that
        route near where it is least (to within the collision check's spacing); None
        otherwise (or before any reroute)."""

    @property
    def global_path(self) -> FloatArray:
        """The global path followed, ``(N, 2)`` (a read-only view; a reroute replaces it).
        Replace it with :meth:`set_global_path`."""
        view = self._path.view()
        view.flags.writeable = False
        return view

    @property
    def remaining(self) -> float:
        """Length of the global path left beyond :attr:`progress` [m]."""
        return max(0.0, float(self._s[-1]) - self.progress)

    def set_global_path(self, global_path: ArrayLike) -> None:
        """Follow ``global_path`` from now on: validated as in the constructor; progress,
        the last local path (the warm start), the count of unsafe cycles and
        :attr:`blocked` start afresh (the next update projects the pose onto the whole
        new path). :attr:`cycles` and :attr:`reroutes` are kept.

        Raises
        ------
        InputError
            For a path that is not at least 2 finite distinct ``(x, y)`` points.
        """
        self._replace(as_path(global_path, name="global_path"))
        self._unsafe = 0
        self.blocked = None

    def _replace(self, path: FloatArray) -> None:
        self._path = path
        self._s = arc_length(path)
        self.progress = 0.0
        self.last = None
        self._last_goal_s = 0.0

    @property
    def goal(self) -> FloatArray:
        end: FloatArray = self._path[-1]
        return end

    def update(self, pose: ArrayLike, sensed: OccupancyGrid) -> Result:
        """Plan the local path from ``pose`` (x, y) [m] in the sensed environment."""
        gp = self._path
        try:
            p = np.asarray(pose, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            p = np.full(0, np.nan)  # not numbers: refused below, as any other bad pose
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise InputError(f"pose: expected finite (x, y), got {pose!r}")
        if not isinstance(sensed, OccupancyGrid):
            raise InputError(f"sensed: expected an OccupancyGrid (e.g. OccupancyGrid(values, "
                             f"resolution) or OccupancyGrid.from_points), got "
                             f"{type(sensed).__name__}")
        s = self._s
        total = float(s[-1])
        q_s, dist = _project(gp, s, p, self.progress - 1.0, self.progress + self.lookahead)
        if dist > self.lookahead:
            # far from the window (a first pose or a jump far along): the whole path. Not
            # whenever the pose is new: on a loop or an out-and-back path the whole path's
            # nearest point can be its end, a lap away
            q_s = _project(gp, s, p)[0]
        # the replanner's state changes only once the plan is made: an update refused (or
        # failed) leaves it as it was
        progress = max(self.progress, q_s)
        s_goal = min(total, progress + self.lookahead)
        d_c = self.params.safety_margin
        # parameters that do not fit the grid are refused before any work on it
        resolved = self.params.resolve(sensed.resolution)
        check_kernel(resolved, sensed.resolution)
        cutoff = resolved.field_cutoff
        # the local goal must itself be clear: slide it forward (or back) along the path
        if s_goal < total:
            step = _slide_step(sensed.resolution, total - progress, total)
            q = _slide(gp, s, sensed, d_c, s_goal, step, total)
            if sensed.clearance(_at(gp, s, q)[None])[0] < d_c:
                q = _slide(gp, s, sensed, d_c, s_goal, -step, progress)
                back = _at(gp, s, q)
                if (sensed.clearance(back[None])[0] < d_c
                        or not np.hypot(*(back - p)) > AT_GOAL * sensed.resolution):
                    # no clear point is left ahead of the pose (the path is blocked from
                    # here to its end): plan to the look-ahead point itself; the result
                    # says it is not clear (invalid_goal), never that the robot is at the
                    # end of the global path
                    q = s_goal
            s_goal = q
        goal = gp[-1] if s_goal >= total else _at(gp, s, s_goal)
        offset = float(np.hypot(*(p - _at(gp, s, progress))))
        s_join = min(s_goal, progress + max(2.0 * offset, 1e-3))
        inner = gp[(s > s_join) & (s < s_goal)]
        ref = np.vstack((p, inner, goal))
        if not np.any(np.hypot(*(ref[1:] - p).T) > AT_GOAL * sensed.resolution):
            if s_goal >= total:
                raise InputError(f"pose: {p.tolist()} is the local goal itself, the end of "
                                 "the global path: the robot is there, nothing is left to plan")
            raise InputError(f"lookahead: {self.lookahead!r} m puts the local goal on the pose "
                             f"{p.tolist()} (closer than the grid's {sensed.resolution:g} m "
                             "cells resolve); give a longer lookahead")
        warm = self._warm(p, goal, s_goal)
        pts = np.vstack((ref, warm)) if warm is not None else ref
        pad = 2.0 * d_c + 4.0 + 4.0 * (cutoff or 0.0)
        window = crop(sensed, pts.min(axis=0) - pad, pts.max(axis=0) + pad)
        result = plan(ref, window, self.params, initial=warm)
        result = _judge(result, sensed, d_c)
        self.progress = progress
        self.last = np.array(result.path)
        self._last_goal_s = s_goal
        self.cycles += 1
        self._unsafe = 0 if result.safe else self._unsafe + 1
        if self.reroute_after is not None and self._unsafe >= self.reroute_after:
            self._reroute(p, sensed)
        return result

    def _reroute(self, pose: FloatArray, known: OccupancyGrid) -> None:
        """Replace the global path by a new one planned on ``known`` (the local planner is
        stuck: the stale plan's corridor is blocked beyond the look-ahead).

        Candidates, each measured by the exact clearance of its polyline to ``known``: the
        global planner's route at ``1.5 d_c``, then at ``d_c``, then (when neither keeps the
        margin) the widest route (:func:`~rvp_pymunk.core.route.widest_route`, shortcut
        without coming closer). The first that keeps the margin replaces the global path
        and clears :attr:`blocked`. When none does, :attr:`blocked` is the best one's least
        clearance and where, and it replaces the global path only if it passes farther from
        the obstacles than what is left of the current one. Either way the count of unsafe
        cycles starts again, so a blocked vehicle asks again after ``reroute_after`` more
        cycles (something may have moved), not at every cycle."""
        from ..core.globalplan import global_plan, shortcut
        from ..core.route import widest_route

        goal = self.goal
        d_c = self.params.safety_margin
        self._unsafe = 0
        found: list[tuple[float, FloatArray]] = []
        for clearance in (1.5 * d_c, d_c):
            try:
                cand = global_plan(known, pose, goal, clearance=clearance)
            except InputError:
                return
            found.append((known.polyline_clearance(cand), cand))
            if found[-1][0] >= d_c:
                break
        else:
            route, _ = widest_route(known, pose, goal)
            # the shortcut's jumps keep at least the route's own clearance
            short = shortcut(route, known, known.polyline_clearance(route))
            cand = densify(short, known.resolution)  # the same polyline, its vertices kept
            found.append((known.polyline_clearance(cand), cand))
        clearance, new = max(found, key=lambda f: f[0])
        if clearance >= d_c:
            self.blocked = None
        else:
            chk = collision(new, known, d_c)
            self.blocked = (chk.points[int(np.argmin(chk.clearance))].copy(), clearance)
            log.info("local planner stuck for %d cycles and no global route found keeps the "
                     "margin: the best passes %.3f m from an obstacle near (%.2f, %.2f)",
                     self.reroute_after, clearance, *self.blocked[0])
            rest = np.vstack((pose, self._path[self._s > self.progress]))
            now = known.polyline_clearance(rest) if len(rest) > 1 else math.inf
            if not clearance > now:
                return
        log.info("local planner stuck for %d cycles: new global path from %s",
                 self.reroute_after, pose)
        self._replace(new)
        self.reroutes += 1

    def _warm(self, p: FloatArray, goal: FloatArray, s_goal: float) -> FloatArray | None:
        """The last local path from the point nearest ``p``, extended to the new goal."""
        if self.last is None or len(self.last) < 2:
            return None
        last = self.last
        d = point_to_polyline_distance(p[None], last)[0]
        if d > 2.0 * self.params.safety_margin + 1.0:
            return None  # the vehicle left the last path: no warm start
        k = int(np.argmin(np.hypot(*(last - p).T)))
        gp = self._path
        s = self._s
        tail = gp[(s > self._last_goal_s) & (s < s_goal)]
        body = last[k + 1 :]
        if np.hypot(*(body[-1] - goal)) < 1e-9 if len(body) else False:
            body = body[:-1]
        warm = np.vstack((p, body, tail, goal))
        keep = np.ones(len(warm), dtype=bool)
        keep[1:] = np.hypot(*np.diff(warm, axis=0).T) > 1e-9
        warm = warm[keep]
        return warm if len(warm) >= 2 else None
