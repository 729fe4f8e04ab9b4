"""Moving obstacles of drive scenes: circles whose centre is a known function of time.

A :class:`MovingCircle` moves either at a constant ``velocity`` from ``start``, or along
``waypoints`` at a constant ``speed`` (stopping at the last one, or going round the closed
polygon again and again with ``loop=True``). Time ``t`` is seconds since the drive started.

Examples
--------
>>> m = MovingCircle(0.3, start=(0.0, 0.0), velocity=(1.0, 0.0))
>>> m.position(2.5).tolist()
[2.5, 0.0]
>>> w = MovingCircle(0.3, waypoints=((0, 0), (2, 0)), speed=1.0, loop=True)
>>> w.position(1.0).tolist(), w.position(3.0).tolist(), w.position(5.0).tolist()
([1.0, 0.0], [1.0, 0.0], [1.0, 0.0])
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._shared.types import FloatArray
from ..core.environment import MAX_COORD
from ..errors import InputError

__all__ = ["MAX_LAPS", "MAX_SPEED", "MovingCircle"]

MAX_SPEED = 1e3
"""The fastest a moving obstacle may go [m/s]: three times the speed of sound, far above any
person or ground vehicle (the fastest cars stay below 150 m/s). Far beyond it the centre's
arithmetic overflows (a review's velocity of 1e300 m/s made NaN positions)."""
MAX_LAPS = 1_000_000
"""The most laps of a waypoint loop :meth:`MovingCircle.breakpoints` lists in one interval
(one breakpoint per waypoint and lap): a loop lapped more often over a drive is refused
when the scene is loaded (:meth:`MovingCircle.laps`)."""


class MovingCircle:
    """A circle of ``radius`` [m] moving by ``velocity`` from ``start``, or along ``waypoints``.

    Parameters
    ----------
    radius : float
        Radius [m], > 0.
    start, velocity : (2,) sequence, optional
        Position at ``t = 0`` [m] and constant velocity [m/s].
    waypoints : sequence of (2,) points, optional
        At least 2; the centre starts at the first and moves at ``speed`` [m/s].
    speed : float, optional
        With ``waypoints``, > 0.
    loop : bool
        With ``waypoints``: after the last one go back to the first and round again.
    name : str
        For reports.

    Raises
    ------
    InputError
        Unless exactly one of ``velocity`` (with ``start``) and ``waypoints`` (with
        ``speed``) is given, for a non-positive radius or speed, non-finite numbers, a speed
        above :data:`MAX_SPEED`, or a radius or coordinate beyond
        :data:`~rvp_pymunk.core.environment.MAX_COORD` (the reach of a grid). The message
        starts with the argument's name.
    """

    def __init__(self, radius: float, *, start: Sequence[float] | None = None,
                 velocity: Sequence[float] | None = None,
                 waypoints: Sequence[Sequence[float]] | None = None,
                 speed: float | None = None, loop: bool = False, name: str = "") -> None:
        if not (math.isfinite(radius) and 0 < radius <= MAX_COORD):
            raise InputError(f"radius: must be in (0, {MAX_COORD:g}] m, got {radius!r}")
        self.radius = float(radius)
        self.name = name
        self.loop = bool(loop)
        if (velocity is None) == (waypoints is None):
            raise InputError("give exactly one of velocity (with start) or waypoints (with speed)")
        if velocity is not None:
            if start is None:
                raise InputError("velocity: needs start")
            st = np.asarray(start, dtype=np.float64).reshape(-1)
            v = np.asarray(velocity, dtype=np.float64).reshape(-1)
            if st.shape != (2,) or v.shape != (2,) or not np.all(np.isfinite(np.r_[st, v])):
                raise InputError("start, velocity: expected two finite numbers each")
            _within("start", st)
            self.speed = _speed("velocity", float(np.hypot(*v)))
            self.start, self.velocity = st, v
            self.waypoints: FloatArray | None = None
            return
        if start is not None:
            raise InputError("start: only with velocity (waypoints start at their first point)")
        wp = np.asarray(waypoints, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[1] != 2 or len(wp) < 2 or not np.all(np.isfinite(wp)):
            raise InputError("waypoints: expected at least 2 finite [x, y] points")
        if speed is None or not (math.isfinite(speed) and speed > 0):
            raise InputError(f"speed: must be > 0, got {speed!r}")
        _within("waypoints", wp)
        _speed("speed", float(speed))
        if self.loop:
            wp = np.vstack((wp, wp[:1]))
        seg = np.hypot(*np.diff(wp, axis=0).T)
        if seg.sum() <= 0:
            raise InputError("waypoints: all points are the same")
        self.waypoints = wp
        self.speed = float(speed)
        self.start = wp[0].copy()
        self.velocity = np.zeros(2)
        self._s = np.concatenate(([0.0], np.cumsum(seg)))

    def position(self, t: float) -> FloatArray:
        """The centre at time ``t`` [s], ``(2,)``."""
        if self.waypoints is None:
            return np.asarray(self.start + self.velocity * float(t), dtype=np.float64)
        s = self.speed * max(0.0, float(t))
        total = float(self._s[-1])
        s = s % total if self.loop else min(s, total)
        return np.array([np.interp(s, self._s, self.waypoints[:, 0]),
                         np.interp(s, self._s, self.waypoints[:, 1])])

    def laps(self, duration: float) -> float:
        """How many times a waypoint loop is lapped in ``duration`` [s] (0 unless ``loop``)."""
        if self.waypoints is None or not self.loop:
            return 0.0
        return self.speed * float(duration) / float(self._s[-1])

    def breakpoints(self, t0: float, t1: float) -> FloatArray:
        """The times in the open interval ``(t0, t1)`` where the centre's velocity changes,
        sorted: its arrivals at the waypoints (and at the last one, where it stops), and
        ``t = 0`` (before it, :meth:`position` holds the start). Between two consecutive
        ones the centre moves linearly in time. None for a constant velocity."""
        if self.waypoints is None or not t1 > t0:
            return np.zeros(0)
        arrive = self._s / self.speed                    # arrivals at the waypoints, first lap
        period = float(arrive[-1])
        if self.loop:
            lo = max(0, math.floor(max(t0, 0.0) / period))
            hi = math.floor(t1 / period) + 1
            if hi - lo > MAX_LAPS:
                raise InputError(f"breakpoints: more than {MAX_LAPS:.0e} laps in the interval")
            laps = np.arange(lo, hi + 1, dtype=np.float64)
            times = (laps[:, None] * period + arrive[None, :-1]).ravel()
        else:
            times = arrive
        times = np.unique(np.r_[0.0, times])
        return np.asarray(times[(times > t0) & (times < t1)], dtype=np.float64)

    def surface_distance(self, points: FloatArray, t: float) -> FloatArray:
        """Signed distance of ``points`` ``(n, 2)`` to the circle's surface at ``t`` (< 0
        inside)."""
        c = self.position(t)
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return np.asarray(np.hypot(*(p - c).T) - self.radius, dtype=np.float64)

    def __repr__(self) -> str:
        how = (f"waypoints={len(self.waypoints)}, speed={self.speed:g}, loop={self.loop}"
               if self.waypoints is not None else
               f"start={self.start.tolist()}, velocity={self.velocity.tolist()}")
        return f"MovingCircle(radius={self.radius:g}, {how})"


def _within(name: str, xy: FloatArray) -> None:
    """Refuse coordinates beyond ``MAX_COORD`` (no grid reaches them)."""
    if np.abs(xy).max() > MAX_COORD:
        raise InputError(f"{name}: coordinates must be within +-{MAX_COORD:g} m (the reach of "
                         f"a grid), got {np.abs(xy).max():.3g}")


def _speed(name: str, v: float) -> float:
    """``v`` if at most ``MAX_SPEED``, else an :class:`InputError` naming ``name``."""
    if not v <= MAX_SPEED:
        raise InputError(f"{name}: a speed of {v:.3g} m/s is above {MAX_SPEED:g} m/s (far above "
                         "any person or vehicle)")
    return v
