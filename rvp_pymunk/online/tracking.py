"""Moving things in a laser's returns: tracked from scan to scan, predicted ahead.

A planner that sees only where a person is plans a path into where the person will be. The
:class:`Tracker` gives the vehicle of ``rvp drive`` what a serious local planner has, in its
simplest well-understood form (a nearest-neighbour, constant-velocity multi-target tracker,
as in the textbooks on tracking, e.g. Bar-Shalom's):

1. **Unexplained returns.** A return farther than ``explained`` from every occupied cell
   centre of the stale map is something the map does not have (a new pallet, a person).
2. **Clusters.** Those returns, linked when closer than ``link``, are one object each
   (connected components of the link graph).
3. **Association.** Each cluster takes the track of the previous scan's cluster whose
   centroid is nearest, if that is within ``max_speed * dt + link``; each track is taken at
   most once (the nearest pairs first).
4. **Motion evidence.** A return is *in free space* when the previous scan's two beams either
   side of its bearing (seen from the previous pose) both reached farther than it by
   ``free_tol``: a moment ago nothing was there. A static obstacle's
   returns never are (from the previous pose its surface stopped those beams, or hid behind
   something), even when the vehicle's motion reveals a new face of it and its centroid
   jumps; a thing that moves puts its leading edge where the beams passed. The centroid
   of a static obstacle seen from a moving vehicle does jump, which is why the centroid's
   motion alone is no evidence (tried: boxes of the depot scene were 'moving' in a third of
   the cycles).
   A track's velocity is the least-squares slope of its centroid over its last ``window``
   sightings (one difference between two scans is noisy: the beams that catch the edges of
   a person come and go, and a laser sees a different arc of it from a new bearing). A track
   is *moving* when at least ``min_free`` of its returns are in free space in this scan and
   in the one before (one scan's evidence can be range noise: two scans' of a static
   obstacle are rarer still) and its speed is at least ``min_speed``.
5. **Prediction.** A moving track's points, shifted along its latest velocity every ``step``
   seconds up to ``horizon`` seconds: the strip it will sweep. The planner treats those
   points like returns, so it keeps the margin from where the object will be, and the
   vehicle waits (its path's safe prefix ends) where it would cross in front of it.

What it cannot do: an object seen in fewer than three scans is planned around where it is;
one that turns is predicted straight; two closer than ``link`` are one. The free-space test
needs a mover's edge to move past a beam of the last scan (at 360 beams and 10 Hz, a person
crossing at 1 m/s is caught within about 6 m, one at 0.5 m/s within about 3 m; beyond, it is
planned around where it is, like a static obstacle), and a sparse laser (under about 90
beams) splits a person into single returns that never make ``min_free``. Range noise can make
a static obstacle's returns look like free space: ``free_tol`` (0.05 m) suits noise up to
2 cm (sigma); set it to ``4 sigma`` for a noisier laser (measured: with that, no static
obstacle was predicted to move in 300 random worlds with sigma up to 2 cm, nor in 1,600
scans at 3 cm; at 3 cm with 0.05 m, 60 of those scans had a phantom: ``python
tools/bench_tracking.py``). It uses the returns only (no ground truth) and is deterministic.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .._shared.types import FloatArray
from ..core.environment import MAX_POINT, OccupancyGrid
from ..errors import InputError
from ..io.laser import Scan

__all__ = ["Track", "Tracker", "scan_returns"]



@dataclass
class Track:
    """One object followed from scan to scan."""

    ident: int
    centroid: FloatArray
    points: FloatArray
    velocity: FloatArray | None = None
    """The least-squares velocity of its recent centroids [m/s] (None before a second
    sighting)."""
    history: list[tuple[float, FloatArray]] = field(default_factory=list)
    """Its last sightings: time and centroid, oldest first."""
    moving: bool = False
    """In this scan and the one before, enough of its returns were in free space, and it
    moved fast enough (see the module)."""
    evidence: bool = False
    """Enough of its returns were in free space in this scan."""


@dataclass
class Tracker:
    """Tracks what the stale map ``prior`` does not explain; :meth:`update` once per scan.

    Parameters (lengths in metres, times in seconds, speeds in m/s) are the fields below;
    ``explained`` defaults to twice the prior's cell size.
    """

    prior: OccupancyGrid
    _: KW_ONLY  # the settings by name only: Tracker(prior, horizon=2.0)
    link: float = 0.3
    max_speed: float = 3.0
    min_speed: float = 0.2
    horizon: float = 1.0
    step: float = 0.1
    explained: float | None = None
    free_tol: float = 0.05
    min_free: int = 2
    window: int = 5
    tracks: list[Track] = field(default_factory=list, init=False)
    """The current tracks."""
    _t: float | None = field(default=None, init=False, repr=False)
    _scan: Scan | None = field(default=None, init=False, repr=False)
    _next_id: int = field(default=0, init=False, repr=False)
    _tree: cKDTree | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.explained is None:
            self.explained = 2.0 * self.prior.resolution
        for name in ("link", "max_speed", "min_speed", "horizon", "step", "free_tol",
                     "explained"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (
                    math.isfinite(v) and v > 0):
                raise InputError(f"Tracker.{name}: must be a positive number, got {v!r}")
        for name, least in (("min_free", 1), ("window", 2)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < least:
                raise InputError(f"Tracker.{name}: must be an integer >= {least}, got {v!r}")
        if self.horizon < self.step:
            raise InputError(f"Tracker.horizon: must be >= step ({self.step!r}), got "
                             f"{self.horizon!r} (it would predict nothing)")
        pts = self.prior.cell_points
        self._tree = cKDTree(pts) if len(pts) else None

    def unexplained(self, hits: FloatArray) -> FloatArray:
        """The returns farther than ``explained`` from every occupied cell of the prior."""
        hits = np.asarray(hits, dtype=np.float64).reshape(-1, 2)
        if self._tree is None or not len(hits):
            return hits
        d, _ = self._tree.query(hits, distance_upper_bound=self.explained)
        out: FloatArray = hits[np.isinf(d)]
        return out

    def _clusters(self, pts: FloatArray) -> list[FloatArray]:
        if not len(pts):
            return []
        pairs = cKDTree(pts).query_pairs(self.link, output_type="ndarray")
        n = len(pts)
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        k, labels = connected_components(graph, directed=False)
        return [pts[labels == c] for c in range(k)]

    def in_free_space(self, pts: FloatArray) -> FloatArray:
        """Mask of ``pts`` that the previous scan's beams passed (see the module); all False
        without a previous scan."""
        prev = self._scan
        out = np.zeros(len(pts), dtype=bool)
        n = 0 if prev is None else len(prev.ranges)
        inc = 0.0 if prev is None else float(prev.angle_increment)
        if prev is None or not len(pts) or n < 2 or not abs(inc) > 1e-9:
            return out  # no previous scan, or one beam: no beams to have passed anything
        d = pts - prev.pose[:2]
        dist = np.hypot(d[:, 0], d[:, 1])
        # the bearing from beam 0, in [0, 2 pi) the way the beams turn
        rel = np.arctan2(d[:, 1], d[:, 0]) - prev.pose[2] - prev.angle_min
        if inc < 0:
            rel, inc = -rel, -inc
        rel = np.mod(rel, 2.0 * math.pi) / inc
        per_turn = 2.0 * math.pi / inc
        # a full turn of beams wraps around (ROS float32 increments miss 2 pi by ~1e-7);
        # of a partial one, a bearing past the gap's middle lies before beam 0
        full = n >= per_turn - 0.5
        if not full:
            rel = np.where(rel > 0.5 * (n - 1 + per_turn), rel - per_turn, rel)
        k = np.floor(rel).astype(np.int64)
        if full:
            k = np.minimum(k, n - 1)  # past the last beam (n < per_turn): beams n - 1 and 0
        r_prev = prev.ranges
        with np.errstate(invalid="ignore"):
            none = np.isposinf(r_prev) | (r_prev >= prev.range_max)
        # a return reaches its range; no return (inf, or at range_max) reaches range_max; a
        # NaN or a return below range_min (something at the laser) reaches nowhere known
        reach = np.where(prev.valid(), r_prev, np.where(none, prev.range_max, -np.inf))
        ok = np.ones(len(pts), dtype=bool)
        for off in (0, 1):  # the two beams either side of the bearing
            j = k + off
            if full:
                j = np.mod(j, n)
            inside = (j >= 0) & (j < n)
            r = np.where(inside, reach[np.clip(j, 0, n - 1)], -np.inf)
            ok &= r > dist + self.free_tol
        out[:] = ok & (dist > prev.range_min)
        return out

    def update(self, scan: Scan, t: float,
               clear_of: tuple[FloatArray, float] | None = None) -> FloatArray:
        """Take the ``scan`` taken at time ``t`` (its returns in the world frame); return the
        predicted points of the moving tracks, ``(M, 2)`` (none at first); ``clear_of`` as
        in :meth:`predicted`."""
        if not math.isfinite(t) or (self._t is not None and t <= self._t):
            raise InputError(f"Tracker.update: time {t!r} must be finite and after {self._t!r}")
        clusters = self._clusters(self.unexplained(scan_returns(scan, "Tracker.update")))
        dt = None if self._t is None else t - self._t
        old = self.tracks
        new: list[Track] = []
        taken: set[int] = set()
        cents = [c.mean(axis=0) for c in clusters]
        pairs: list[tuple[float, int, int]] = []
        if dt is not None and old:
            reach = self.max_speed * dt + self.link
            for i, c in enumerate(cents):
                for j, tr in enumerate(old):
                    d = float(np.hypot(*(c - tr.centroid)))
                    if d <= reach:
                        pairs.append((d, i, j))
        pairs.sort()
        match: dict[int, int] = {}
        for _, i, j in pairs:
            if i not in match and j not in taken:
                match[i] = j
                taken.add(j)
        for i, (pts, c) in enumerate(zip(clusters, cents, strict=True)):
            if i in match and dt is not None:
                tr = old[match[i]]
                hist = [*tr.history, (t, c)][-self.window:]
                v = _slope(hist)
                evidence = int(self.in_free_space(pts).sum()) >= self.min_free
                moving = bool(evidence and tr.evidence
                              and float(np.hypot(*v)) >= self.min_speed)
                new.append(Track(tr.ident, c, pts, v, history=hist, moving=moving,
                                 evidence=evidence))
            else:
                new.append(Track(self._next_id, c, pts, history=[(t, c)]))
                self._next_id += 1
        self.tracks, self._t, self._scan = new, t, scan
        return self.predicted(clear_of)

    def predicted(self, clear_of: tuple[FloatArray, float] | None = None) -> FloatArray:
        """The moving tracks' points shifted every ``step`` up to ``horizon`` along their
        velocities, ``(M, 2)``. ``clear_of = (centre, radius)``: each track's sweep ends
        before the first shift that brings one of its points within ``radius`` of ``centre``
        (the vehicle: a prediction must not make its own position invalid; where a thing
        heads for the vehicle, the sweep up to it is what the plan must get out of)."""
        taus = self.step * np.arange(1, int(math.floor(self.horizon / self.step + 1e-9)) + 1)
        out = []
        for tr in self.tracks:
            if not (tr.moving and tr.velocity is not None):
                continue
            sweep = tr.points[None, :, :] + taus[:, None, None] * tr.velocity[None, None, :]
            if clear_of is not None:
                centre, radius = clear_of
                near = (np.hypot(*(sweep - centre).transpose(2, 0, 1)) < radius).any(axis=1)
                if near.any():
                    sweep = sweep[: int(np.argmax(near))]
            out.append(sweep.reshape(-1, 2))
        if not out:
            return np.zeros((0, 2))
        return np.vstack(out)

def _slope(hist: list[tuple[float, FloatArray]]) -> FloatArray:
    """The least-squares velocity of ``(t, centroid)`` samples (at least two)."""
    t = np.array([h[0] for h in hist])
    c = np.array([h[1] for h in hist])
    tc = t - t.mean()
    out: FloatArray = (tc @ (c - c.mean(axis=0))) / float(tc @ tc)
    return out


def scan_returns(scan: Scan, who: str) -> FloatArray:
    """``scan``'s returns in the world frame, ``(k, 2)``, after checking what places them:
    an ``InputError`` naming ``who`` and the scan for a non-finite pose, ``angle_min`` or
    ``angle_increment``, or a return beyond :data:`~rvp_pymunk.core.environment.MAX_POINT`
    (a range of 1e300 m: the KD-trees overflow on it)."""
    geometry = (*np.asarray(scan.pose, dtype=np.float64).reshape(-1), scan.angle_min,
                scan.angle_increment)
    if not all(math.isfinite(float(v)) for v in geometry):
        raise InputError(f"{who}: scan {scan.index}: pose, angle_min and angle_increment "
                         f"must be finite, got {tuple(float(v) for v in geometry)}")
    with np.errstate(over="ignore", invalid="ignore"):
        pts = scan.points()
    bad = ~(np.max(np.abs(pts), axis=1) <= MAX_POINT) if len(pts) else np.zeros(0, bool)
    if np.any(bad):  # (an overflow to inf or NaN too)
        k = int(np.argmax(bad))
        r = float(scan.ranges[np.flatnonzero(scan.valid())[k]])
        raise InputError(f"{who}: scan {scan.index}: its return of range {r:.3g} m lies at "
                         f"{pts[k].tolist()}, beyond {MAX_POINT:.0e} m (a corrupt range or "
                         "pose? give the laser's range_max)")
    return pts

