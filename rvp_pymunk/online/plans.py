"""The stale plans of a replay: the chord along the recorded trajectory (:func:`chord_end`),
or a recorded global plan (a bag's ``nav_msgs/Path`` topic).

:class:`RecordedPlans` says which plan is in force at a scan: the last one stamped at or
before it. :func:`follow` sees that plan from the robot's pose, as a path-following
controller does: the leg from the pose to where it joins the plan (the plan's point nearest
the pose: the earliest segment within ``slack`` of the nearest, then on along the plan while
the segments come nearer; never behind the point reached at an earlier scan of the same
plan), then on along the plan, ``lookahead`` metres in all. :func:`witness` is the
recorded trajectory to the end of that stale plan, when it is a path the planner may return.

Examples
--------
>>> plans = RecordedPlans([(2.0, [[0.0, 1.0], [4.0, 1.0], [4.0, 5.0]])])
>>> plans.at(1.0), plans.at(2.0)
(-1, 0)
>>> seen = follow(plans.points[0], [1.0, 0.0], 5.0)
>>> seen.path.tolist(), seen.offset, seen.remaining
([[1.0, 0.0], [1.0, 1.0], [4.0, 1.0], [4.0, 2.0]], 1.0, 7.0)
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from .._shared.validate import positive, xy_points
from ..core.geometry import arc_length, drop_repeats
from ..errors import InputError

__all__ = ["SNAP", "STAMP_TOLERANCE", "RecordedPlans", "Seen", "chord_end", "follow", "plan_ahead",
           "witness"]

STAMP_TOLERANCE = 1e-6
"""[s] A plan stamped this little after a scan is in force at it: a bag's header stamps
hold nanoseconds, a scan's exact float stamp may lie a fraction of one before its plan's."""


SNAP = 1e-9
"""[m] The end of a stale plan this near a vertex of the plan is that vertex."""


class RecordedPlans:
    """Recorded plans ``(stamp, points)``, sorted by stamp (equal stamps: the later given
    wins); ``points`` ``(N, 2)`` in the poses' frame, or empty (no plan then)."""

    def __init__(self, plans: Iterable[tuple[Any, ArrayLike]]):
        items: list[tuple[float, FloatArray]] = []
        try:
            given = list(plans)
        except TypeError:
            raise InputError("plans: expected a sequence of (stamp, (N, 2) points)") from None
        for k, item in enumerate(given):
            try:
                t, pts = item
            except (TypeError, ValueError):
                raise InputError(f"plans: plan {k}: expected a (stamp, points) pair") from None
            if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t):
                raise InputError(f"plans: plan {k}: the stamp must be a finite number, got {t!r}")
            try:
                xy = np.asarray(pts, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(f"plans: plan {k}: points are not numbers") from None
            if xy.size == 0:
                xy = np.zeros((0, 2))
            if xy.ndim != 2 or xy.shape[1] != 2:
                raise InputError(f"plans: plan {k}: expected (N, 2) points, got shape {xy.shape}")
            if not np.all(np.isfinite(xy)):
                raise InputError(f"plans: plan {k}: a point is not finite")
            items.append((float(t), xy))
        order = sorted(range(len(items)), key=lambda k: items[k][0])
        self.stamps: FloatArray = np.array([items[k][0] for k in order], dtype=np.float64)
        self.points: list[FloatArray] = [items[k][1] for k in order]

    def __len__(self) -> int:
        return len(self.points)

    def at(self, stamp: float) -> int:
        """Index of the plan in force at ``stamp`` (see :data:`STAMP_TOLERANCE`); -1 before
        the first."""
        return int(np.searchsorted(self.stamps, stamp + STAMP_TOLERANCE, side="right")) - 1


@dataclass(frozen=True)
class Seen:
    """A recorded plan seen from a pose (:func:`follow`)."""

    path: FloatArray
    """The stale plan: the pose, then the plan from ``foot``, ``lookahead`` metres in all
    (less where the plan ends)."""
    along: float
    """Arc length of ``foot`` along the plan [m]."""
    offset: float
    """Distance from the pose to ``foot`` [m]."""
    remaining: float
    """Length of the plan after ``foot`` [m]."""


def follow(plan_xy: ArrayLike, position: ArrayLike, lookahead: float, *, after: float = 0.0,
           slack: float = 0.0) -> Seen:
    """The plan ``plan_xy`` seen from ``position``: where it joins the plan (``foot``: the
    plan's point nearest the position at or after arc length ``after``; with ``slack``, the
    earliest segment within ``slack`` of the nearest, then the next ones while they come
    nearer, so that a plan that comes back close to itself is joined where the robot is
    along it), then on along the plan (to its end when less is left): ``lookahead`` metres in
    all, the leg from the position to ``foot`` included (so that a stale plan followed again
    from its own start is itself); consecutive repeated points dropped.

    Raises
    ------
    InputError
        For a plan that is not a non-empty ``(N, 2)`` array of finite points, or a position
        that is not two finite numbers.
    """
    return _follow(xy_points(plan_xy, "follow: plan_xy", min_points=1),
                   _position(position, "follow: position"), lookahead, after, slack)


def _position(position: ArrayLike, name: str) -> FloatArray:
    pos = np.asarray(position, dtype=np.float64).reshape(-1)
    if pos.shape != (2,) or not np.all(np.isfinite(pos)):
        raise InputError(f"{name} must be two finite numbers, got {position!r}")
    return pos


def _follow(xy: FloatArray, p: FloatArray, lookahead: float, after: float, slack: float
            ) -> Seen:
    """:func:`follow` on a validated plan ``xy`` and position ``p``."""
    s = arc_length(xy)
    if len(xy) == 1 or s[-1] == 0.0:
        k, foot, along = len(xy) - 1, xy[-1], float(s[-1])
    else:
        a, ab = xy[:-1], np.diff(xy, axis=0)
        seg = s[1:] - s[:-1]
        l2 = np.einsum("ij,ij->i", ab, ab)
        lo = np.clip((after - s[:-1]) / np.where(seg > 0, seg, 1.0), 0.0, 1.0)
        t = np.einsum("ij,ij->i", p - a, ab) / np.where(l2 > 0, l2, 1.0)
        t = np.clip(t, lo, 1.0)
        feet = a + t[:, None] * ab
        d = np.hypot(*(feet - p).T)
        d[s[1:] < after] = math.inf  # segments wholly before the point already reached
        k = int(np.flatnonzero(d <= d.min() + slack)[0])
        while k + 1 < len(d) and d[k + 1] < d[k]:  # then on to the local nearest along it
            k += 1
        foot, along = feet[k], float(s[k] + t[k] * seg[k])
    offset = float(np.hypot(*(foot - p)))
    poly = np.vstack([foot, xy[k + 1:]])
    rest = max(lookahead - offset, 0.0)  # lookahead long in all, the leg to the plan included
    # at a vertex when within SNAP of it, so that a stale plan followed again is itself
    end, j = chord_end(poly, arc_length(poly), 0, rest, snap=SNAP)
    return Seen(drop_repeats(np.vstack([p, poly[:j], end])), along, offset,
                float(s[-1]) - along)


def plan_ahead(plan_xy: ArrayLike, position: ArrayLike, lookahead: float) -> FloatArray:
    """The stale plan seen from ``position``: ``position``, then the plan from its point
    nearest ``position``, ``lookahead`` metres in all (:func:`follow`'s ``path``, from the
    plan's start).

    Examples
    --------
    >>> plan_ahead([[0.0, 1.0], [4.0, 1.0], [4.0, 5.0]], [1.0, 0.0], 5.0).tolist()
    [[1.0, 0.0], [1.0, 1.0], [4.0, 1.0], [4.0, 2.0]]

    Raises
    ------
    InputError
        For a plan that is not a non-empty ``(N, 2)`` array of finite points, a position
        that is not two finite numbers, or a lookahead that is not a positive number.
    """
    xy = xy_points(plan_xy, "plan_ahead: plan_xy", min_points=1)
    pos = _position(position, "plan_ahead: position")
    return _follow(xy, pos, positive(lookahead, "plan_ahead: lookahead"), 0.0, 0.0).path


def chord_end(xy: FloatArray, s: FloatArray, i: int, lookahead: float, *, snap: float = 0.0
              ) -> tuple[FloatArray, int]:
    """The point ``lookahead`` metres after vertex ``i`` along the polyline ``xy`` (arc
    lengths ``s``), and the index ``j`` of the first vertex at or beyond it; ``j == len(xy)``
    when the polyline is too short. A point within ``snap`` [m] of a vertex is that vertex.

    Examples
    --------
    >>> xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    >>> end, j = chord_end(xy, arc_length(xy), 0, 2.0)
    >>> end.tolist(), j
    ([1.0, 1.0], 2)
    """
    target = s[i] + lookahead
    j = int(np.searchsorted(s, target - snap, side="left"))
    if j >= len(xy):
        return xy[-1].copy(), len(xy)
    if s[j] <= target + snap:
        return xy[j].copy(), j
    t = (target - s[j - 1]) / (s[j] - s[j - 1])
    return xy[j - 1] + t * (xy[j] - xy[j - 1]), j


def witness(xy: FloatArray, s: FloatArray, i: int, goal: FloatArray, limit: float
            ) -> FloatArray | None:
    """The recorded trajectory ``xy`` (arc lengths ``s``) from vertex ``i`` to its vertex
    nearest ``goal`` within ``limit`` metres of arc, then to ``goal``: a path from the pose to
    the stale plan's end, if it is at most ``limit`` long (else None)."""
    last = int(np.searchsorted(s, s[i] + limit, side="right"))
    j = i + int(np.argmin(np.hypot(*(xy[i:last] - goal).T)))
    if s[j] - s[i] + float(np.hypot(*(goal - xy[j]))) > limit:
        return None
    return np.vstack([xy[i:j + 1], goal[None]])
