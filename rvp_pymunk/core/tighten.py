"""The tightening phase, our departure from the paper: let a safe string settle back.

Algorithm 2 re-solves the anchors around each pass's path, so every pass pushes the string
further out and a detour ends far wider than the margin needs. Once a path is safe,
:func:`tighten` lays the string along it but ties the anchors to the *global* path (the
free-space equilibrium is ``x_dGP`` again), and lets it settle under a weaker obstacle
force ``f a2``: the anchors pull the string back toward the global path until the force
balances them. :func:`tighten` searches ``f`` for the weakest force that leaves the string
safe (a weaker force lets the string come closer), then settles it once more with the force
weak everywhere but where the weaker force broke the margin (:func:`tighten`: one obstacle
seldom needs the gain another does). Each settled string is spline-resampled and checked
exactly; the safe one of least deviation is kept. It is RVP's own physics
doing the work; no path leaves it unless it keeps the margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .._shared.types import FloatArray
from .budget import Budget
from .field import ObstacleField
from .geometry import resample
from .problem import Problem
from .reshape import Frame, Observer, Outcome, Pass, integrate, place_masses, spline_output
from .string import equilibrium

__all__ = ["LOCAL_MASSES", "LOCAL_PAD", "MAX_FACTOR", "MAX_SETTLES", "MIN_FACTOR", "ROUTE_FACTOR",
           "Boost", "Settled", "settle_back", "stretches", "tighten"]

MAX_SETTLES = 4
"""Most settlings of the gain search of one tightening phase (the local settling of
:func:`tighten` comes on top)."""
MAX_FACTOR = 4.0
"""Strongest gain fraction tried when the string does not stay safe at ``a2`` itself."""
MIN_FACTOR = 0.01
"""Weakest gain fraction tried."""
ROUTE_FACTOR = 1.0 / 1024.0
"""First gain fraction for a string anchored to a tight route (the rescue's): the route
already keeps the margin, so the string barely needs the force (on the benchmark's paper-like
scenes every rescued string stayed safe down to ``1/4096``). Below :data:`MIN_FACTOR`, so a
safe first settling is the only one; ``1/64`` left the string wider than the route needs
(``rvp bench --n 200 --seed 2026 --kinds tree,bush``: median deviation ratio 1.23 -> 1.19,
same steps)."""
LOCAL_MASSES = 2000
"""Above this many masses a settling integrates only the stretches of the string that can
move (:func:`stretches`): the masses near an obstacle's field or far from their anchors'
equilibrium, with :data:`LOCAL_PAD` masses on each side; the rest stay at the equilibrium,
where the whole string would settle them (to the steady-state tolerance). A 1 km string of
4,000 masses with one obstacle integrates a few hundred. Up to this many, the whole string
settles (ordinary plans are unchanged)."""
LOCAL_PAD = 50
"""Masses added on each side of a moving stretch: a displacement of the chain decays by a
factor of about 4 per mass (anchors as stiff as the links), so 50 masses away it is nil."""


@dataclass(frozen=True)
class Settled(Pass):
    """One settling of the tightening phase: a :class:`~rvp_pymunk.core.reshape.Pass` (its
    ``check`` exact) and the gain fraction it ran under."""

    factor: float = 1.0
    """The fraction ``f`` of ``a2`` used."""


@dataclass(frozen=True)
class Boost:
    """A stronger gain around some points: within ``radius`` of ``points`` the string feels
    ``factor * a2`` instead of the settling's own fraction."""

    points: FloatArray
    """``(K, 2)``: where the weaker force broke the margin."""
    radius: float
    """[m]"""
    factor: float


@dataclass(frozen=True)
class _Boosted(ObstacleField):
    """``field`` times ``low / boost.factor`` except within ``boost.radius`` of
    ``boost.points``, where it is ``field`` itself (sampled at scale ``boost.factor a2``, the
    weaker gain elsewhere is ``low a2``). The weight depends on the position alone, so the
    batched and the callback injection agree."""

    tree: cKDTree | None = None
    radius: float = 0.0
    low: float = 1.0
    """The weight away from the points, ``low / boost.factor``."""

    @classmethod
    def of(cls, field: ObstacleField, boost: Boost, low: float) -> _Boosted:
        return cls(field.fx, field.fy, field.origin, field.res, field.stiffness,
                   tree=cKDTree(boost.points), radius=boost.radius, low=low / boost.factor)

    def sample(self, points: FloatArray, scale: float = 1.0) -> FloatArray:
        out = super().sample(points, scale)
        assert self.tree is not None
        d, _ = self.tree.query(points, distance_upper_bound=self.radius)
        out[np.isinf(d)] *= self.low
        return out


def settle_back(
    prob: Problem,
    start_path: FloatArray,
    factor: float,
    *,
    rng: np.random.Generator,
    label: int = 1,
    observer: Observer | None = None,
    injection: str = "batch",
    budget: Budget | None = None,
    anchor_path: FloatArray | None = None,
    boost: Boost | None = None,
) -> Settled | None:
    """The string laid along ``start_path``, anchored to ``anchor_path`` (the global path by
    default), settled under ``factor * a2`` (``boost.factor * a2`` near the ``boost``'s
    points); None if the integration diverged. Above :data:`LOCAL_MASSES` masses only its
    :func:`stretches` that can move are integrated."""
    p = prob.params
    anchor = place_masses(prob.global_path if anchor_path is None else anchor_path, p.spacing)
    x0 = resample(start_path, len(anchor))
    field = prob.field(p.obstacle_radius)
    if boost is not None:
        field = _Boosted.of(field, boost, factor)
        factor = boost.factor
    scale = p.obstacle_gain * factor
    if len(anchor) > LOCAL_MASSES and p.anchors:
        parts = stretches(prob, anchor, x0)
        if parts != [(0, len(anchor) - 1)]:
            return _settle_stretches(prob, anchor, x0, parts, field, factor, rng=rng,
                                     label=label, observer=observer, injection=injection,
                                     budget=budget)
    string = prob.string(anchor, p)
    string.set_positions(x0[1:-1])
    run = integrate(string, field, scale, p, prob.grid, rng=rng, iteration=label,
                    observer=observer, injection=injection, budget=budget)
    if run.outcome is Outcome.DIVERGED:
        return None
    path, kappa, chk = spline_output(prob, run.positions, exact=True)
    return Settled(path, kappa, run.positions, run.steps, run.outcome, chk, factor=factor)


def stretches(prob: Problem, anchor: FloatArray, x0: FloatArray) -> list[tuple[int, int]]:
    """The stretches ``(i, j)`` (masses ``i`` and ``j`` their fixed ends) of a string of
    equilibrium ``anchor`` laid along ``x0`` that a settling can move: around every mass
    that starts, or rests, within reach of an obstacle cell's field (the cutoff plus the
    margin and two spacings), or starts further than the margin from the equilibrium's points,
    :data:`LOCAL_PAD` masses on each side; overlapping stretches are merged."""
    p = prob.params
    n = len(anchor)
    cells = prob.window.cell_points  # the raster cells the field sums over
    # off the equilibrium's line by more than the margin (sliding along it is no move: the
    # start is resampled by arc length, so a smoothed start runs ahead of its anchors); the
    # distance to the nearest equilibrium point bounds the distance to the line from above
    off, _ = cKDTree(anchor).query(x0, distance_upper_bound=2.0 * p.safety_margin)
    moved = off > p.safety_margin
    near = moved
    if len(cells):
        reach = p.field_cutoff + p.safety_margin + 2.0 * p.spacing
        tree = cKDTree(cells)
        d0, _ = tree.query(x0, distance_upper_bound=reach)
        d1, _ = tree.query(anchor, distance_upper_bound=reach)
        near = near | (np.minimum(d0, d1) <= reach)
    near[[0, -1]] = False
    out: list[tuple[int, int]] = []
    for k in np.flatnonzero(near).tolist():
        lo, hi = max(0, k - LOCAL_PAD - 1), min(n - 1, k + LOCAL_PAD + 1)
        if out and lo <= out[-1][1]:
            out[-1] = (out[-1][0], hi)
        else:
            out.append((lo, hi))
    return out


def _settle_stretches(
    prob: Problem,
    anchor: FloatArray,
    x0: FloatArray,
    parts: list[tuple[int, int]],
    field: ObstacleField,
    factor: float,
    *,
    rng: np.random.Generator,
    label: int,
    observer: Observer | None,
    injection: str,
    budget: Budget | None,
) -> Settled | None:
    """:func:`settle_back` of the stretches ``parts`` alone, one string each (anchors solved
    on the same equilibrium, so those of its masses are the whole string's); every other
    mass stays at its equilibrium. The observer sees the whole string."""
    p = prob.params
    full = anchor.copy()
    steps = 0
    outcome = Outcome.SETTLED
    for i, j in parts:
        string = prob.string(anchor[i : j + 1], p)
        string.set_positions(x0[i + 1 : j])
        obs = observer if observer is None else _whole(observer, full, i, j, prob)
        run = integrate(string, field, p.obstacle_gain * factor, p, prob.grid, rng=rng,
                        iteration=label, observer=obs, injection=injection, budget=budget)
        steps += run.steps
        if run.outcome is Outcome.DIVERGED:
            return None
        full[i : j + 1] = run.positions
        if run.outcome is Outcome.TIMEOUT:
            outcome = Outcome.TIMEOUT
            break
        if run.outcome is Outcome.MAX_STEPS:
            outcome = Outcome.MAX_STEPS
    path, kappa, chk = spline_output(prob, full, exact=True)
    return Settled(path, kappa, full, steps, outcome, chk, factor=factor)


def _whole(observer: Observer, full: FloatArray, i: int, j: int, prob: Problem) -> Observer:
    """``observer`` shown the whole string while the stretch ``i .. j`` settles."""
    _, anchors = equilibrium(full.copy(), prob.params)

    def show(fr: Frame) -> None:
        pos = full.copy()
        pos[i : j + 1] = fr.positions
        observer(Frame(fr.iteration, fr.step, pos, anchors))

    return show


def tighten(
    prob: Problem,
    safe_path: FloatArray,
    *,
    rng: np.random.Generator,
    first_label: int = 1,
    observer: Observer | None = None,
    injection: str = "batch",
    budget: Budget | None = None,
    settles: int = MAX_SETTLES,
    anchor_path: FloatArray | None = None,
    first: float = 1.0,
) -> list[Settled]:
    """Search the gain fraction ``f`` for the weakest force that still leaves the string
    safe: ``f = first`` first, then quartered while the settling is safe or doubled (up to
    :data:`MAX_FACTOR`) while it is not, then bisected (geometrically) between the weakest
    safe and the strongest unsafe fraction; each settling starts from the last safe path.
    At most ``settles`` settlings; stops when the ``budget`` is spent. Then, when the search ended
    between a weakest safe fraction ``f_s`` and a weaker unsafe one ``f_u``, one settling
    more from the last safe path under ``f_u`` everywhere but within ``a1`` (the field's
    radius) of the points where the ``f_u`` settling broke the margin, where it is ``f_s``
    (:class:`Boost`): a single gain must be the one the most demanding obstacle needs, and
    lets the string bulge wider than the margin needs past every other. Returns the
    settlings run, in order (the caller keeps the safe one of least deviation).
    ``anchor_path`` as in :func:`settle_back`."""
    out: list[Settled] = []
    x = safe_path
    safe_f: float | None = None
    unsafe_f: float | None = None
    f = first
    for k in range(settles):
        if budget is not None and budget.spent():
            break
        s = settle_back(prob, x, f, rng=rng, label=first_label + k, observer=observer,
                        injection=injection, budget=budget, anchor_path=anchor_path)
        if s is None or s.outcome is Outcome.TIMEOUT:
            break
        out.append(s)
        if s.check.collides:
            unsafe_f = f if unsafe_f is None else max(unsafe_f, f)
        else:
            safe_f = f if safe_f is None else min(safe_f, f)
            x = s.path
        if safe_f is None:
            f *= 2.0
            if f > MAX_FACTOR:
                break
        elif unsafe_f is None:
            f *= 0.25
            if f < MIN_FACTOR:
                break
        else:
            f = math.sqrt(safe_f * unsafe_f)
    weaker = _weaker(out, safe_f)
    if safe_f is not None and weaker is not None and not (
        budget is not None and budget.spent()
    ):
        p = prob.params
        chk = weaker.check
        boost = Boost(chk.points[chk.clearance < p.safety_margin], p.obstacle_radius, safe_f)
        s = settle_back(prob, x, weaker.factor, rng=rng, label=first_label + len(out),
                        observer=observer, injection=injection, budget=budget,
                        anchor_path=anchor_path, boost=boost)
        if s is not None and s.outcome is not Outcome.TIMEOUT:
            out.append(s)
    return out


def _weaker(out: list[Settled], safe_f: float | None) -> Settled | None:
    """The unsafe settling of ``out`` of the strongest fraction below ``safe_f`` (None when
    there is none, or no safe one)."""
    if safe_f is None:
        return None
    below = [s for s in out if s.check.collides and s.factor < safe_f]
    return max(below, key=lambda s: s.factor) if below else None
