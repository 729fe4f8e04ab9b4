"""The tightening phase, our departure from the paper: let a safe string settle back.

Algorithm 2 re-solves the anchors around each pass's path, so every pass pushes the string
further out and a detour ends far wider than the margin needs. Once a path is safe,
:func:`tighten` lays the string along it but ties the anchors to the *global* path (the
free-space equilibrium is ``x_dGP`` again), and lets it settle under a weaker obstacle
force ``f a2``: the anchors pull the string back toward the global path until the force
balances them. :func:`tighten` searches ``f`` for the weakest force that leaves the string
safe (a weaker force lets the string come closer). Each settled string is spline-resampled
and checked exactly; the safe one of least deviation is kept. It is RVP's own physics
doing the work; no path leaves it unless it keeps the margin.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._shared.types import FloatArray
from .geometry import resample
from .problem import Problem
from .reshape import Observer, Outcome, Pass, integrate, place_masses, spline_output

__all__ = ["MAX_FACTOR", "MAX_SETTLES", "MIN_FACTOR", "ROUTE_FACTOR", "Settled", "settle_back", "tighten"]

MAX_SETTLES = 4
"""Most settlings of one tightening phase."""
MAX_FACTOR = 4.0
"""Strongest gain fraction tried when the string does not stay safe at ``a2`` itself."""
MIN_FACTOR = 0.01
"""Weakest gain fraction tried."""
ROUTE_FACTOR = 1.0 / 64.0
"""First gain fraction for a string anchored to a tight route (the rescue's): the route
already keeps the margin, so a weak force is usually enough."""


@dataclass(frozen=True)
class Settled(Pass):
    """One settling of the tightening phase: a :class:`~rvp_pymunk.core.reshape.Pass` (its
    ``check`` exact) and the gain fraction it ran under."""

    factor: float = 1.0
    """The fraction ``f`` of ``a2`` used."""


def settle_back(
    prob: Problem,
    start_path: FloatArray,
    factor: float,
    *,
    rng: np.random.Generator,
    label: int = 1,
    observer: Observer | None = None,
    injection: str = "batch",
    deadline: float | None = None,
    anchor_path: FloatArray | None = None,
) -> Settled | None:
    """The string laid along ``start_path``, anchored to ``anchor_path`` (the global path by
    default), settled under ``factor * a2``; None if the integration diverged."""
    p = prob.params
    anchor = place_masses(prob.global_path if anchor_path is None else anchor_path, p.spacing)
    string = prob.string(anchor, p)
    x0 = resample(start_path, len(anchor))
    string.set_positions(x0[1:-1])
    run = integrate(string, prob.field(p.obstacle_radius), p.obstacle_gain * factor, p,
                    prob.grid, rng=rng, iteration=label, observer=observer,
                    injection=injection, deadline=deadline)
    if run.outcome is Outcome.DIVERGED:
        return None
    path, kappa, chk = spline_output(prob, run.positions, exact=True)
    return Settled(path, kappa, run.positions, run.steps, run.outcome, chk, factor=factor)


def tighten(
    prob: Problem,
    safe_path: FloatArray,
    *,
    rng: np.random.Generator,
    first_label: int = 1,
    observer: Observer | None = None,
    injection: str = "batch",
    deadline: float | None = None,
    settles: int = MAX_SETTLES,
    anchor_path: FloatArray | None = None,
    first: float = 1.0,
) -> list[Settled]:
    """Search the gain fraction ``f`` for the weakest force that still leaves the string
    safe: ``f = first`` first, then quartered while the settling is safe or doubled (up to
    :data:`MAX_FACTOR`) while it is not, then bisected (geometrically) between the weakest
    safe and the strongest unsafe fraction; each settling starts from the last safe path.
    At most ``settles`` settlings; stops at the ``deadline``. Returns the settlings run, in
    order (the caller keeps the safe one of least deviation). ``anchor_path`` as in
    :func:`settle_back`."""
    out: list[Settled] = []
    x = safe_path
    safe_f: float | None = None
    unsafe_f: float | None = None
    f = first
    for k in range(settles):
        if deadline is not None and time.perf_counter() > deadline:
            break
        s = settle_back(prob, x, f, rng=rng, label=first_label + k, observer=observer,
                        injection=injection, deadline=deadline, anchor_path=anchor_path)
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
    return out
