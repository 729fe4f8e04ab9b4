"""Drivable paths: meeting ``Params.max_curvature`` when no pass of the search does.

The string settles where the field balances the springs, and a detour begins with a turn as
sharp as the masses make it (the depot's first detour turns at about 4 1/m). When no safe
pass or settling is within the limit, :func:`round_off` makes room and rounds the path:

1. *room*: the plan is run again with a wider margin, ``d_c (1 + w)`` for ``w`` in
   :data:`ROOM` (``w = 0`` is the search's own safe paths), so that the string's detour
   leaves space beside the obstacles;
2. *rounding*: each safe path goes through the output's smoothing spline again
   (:func:`~rvp_pymunk.core.spline.fit_resample`) with a larger RMS misfit allowance,
   ``s h`` for ``s`` in :data:`SMOOTHING`, which trades a little of that space for
   gentler turns.

A candidate is kept only if the exact check finds the caller's margin ``d_c`` everywhere
along it, it is no absurd detour (``Params.max_detour``) and its discrete curvature
(:func:`~rvp_pymunk.core.metrics.max_curvature`) is within the limit; the least room that
gives one, and there the candidate of least deviation, wins. The work is bounded: at most
``len(ROOM) - 1`` more plans (without a curvature limit, so this never recurses), and
``len(SMOOTHING)`` spline fits per safe path; the plan's budget (``Params.time_budget``,
``Params.step_budget``) is checked before every plan and every fit.

The wider margin is capped at the start's and the goal's clearance (a robot beside a wall
still gets room elsewhere). The wider plans resolve their own defaults (``h``, ``a1``,
``a3``, the cutoff grow with the margin) from the parameters the caller gave; a fully
resolved ``Params`` (``Result.params``) keeps its values, so it can round differently.
A wider plan that its own parameters make invalid (a force kernel too large for the
grid, say) gives no candidate.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .._shared.types import FloatArray
from .budget import Budget
from .metrics import Collision, max_curvature, signed_curvature
from .problem import Problem
from .spline import fit_resample

__all__ = ["ROOM", "SMOOTHING", "Found", "Rounded", "room_margins", "round_off"]

log = logging.getLogger(__name__)

ROOM = (0.0, 0.5, 1.0)
"""Extra margin, as fractions of ``d_c``, that the string is given to round its turns in."""
SMOOTHING = (0.25, 0.5, 1.0, 2.0)
"""RMS misfit allowances of the rounding spline, as fractions of the mass spacing ``h``."""


@dataclass(frozen=True)
class Rounded:
    """A path within the curvature limit, with what it took."""

    path: FloatArray
    curvature: FloatArray
    check: Collision
    deviation: float
    room: float
    """The extra margin ``w`` (fraction of ``d_c``) of the plan it came from."""
    smoothing: float
    """The misfit allowance ``s`` (fraction of ``h``) of its spline."""
    rescued: bool
    """Whether the path it was rounded from came from the rescue."""


Replan = Callable[[float], "tuple[FloatArray | None, int, bool]"]
"""``replan(margin)``: the path of a plan with that safety margin (None if not safe), the
integration steps it took, and whether it was rescued."""


@dataclass(frozen=True)
class Found:
    """What :func:`round_off` found: the rounded path (None if none), the integration steps
    spent, and whether the budget cut it short."""

    rounded: Rounded | None
    steps: int
    cut_short: bool
    gentlest: Rounded | None = None
    """When no candidate is within the limit: the safe one (the caller's margin, no absurd
    detour) of least maximum curvature among all tried, rounded or not; ties by deviation."""


def room_margins(prob: Problem) -> list[float]:
    """The wider margins of the plans that make room: ``d_c (1 + w)`` for ``w`` in
    :data:`ROOM`, but no wider than the start's and the goal's clearance (a wider margin
    would make them invalid and give no plan at all), each once, each wider than ``d_c``."""
    d_c = prob.params.safety_margin
    cap = float(prob.grid.clearance(prob.global_path[[0, -1]]).min())
    out: list[float] = []
    for w in ROOM[1:]:
        m = min(d_c * (1.0 + w), cap)
        if m > d_c * (1.0 + 1e-6) and (not out or m > out[-1] * (1.0 + 1e-6)):
            out.append(m)
    return out


def round_off(prob: Problem, safe_paths: Sequence[tuple[FloatArray, bool]], replan: Replan,
              *, budget: Budget | None = None) -> Found:
    """The safe path of least deviation within ``prob.params.max_curvature`` that making room
    and rounding give. ``safe_paths`` are the search's safe paths, each with whether it was
    rescued; ``replan(margin)`` plans with a wider margin (:func:`room_margins`)."""
    p = prob.params
    limit = p.max_curvature
    if limit is None:
        return Found(None, 0, False)
    best: Rounded | None = None
    gentlest: tuple[float, float, Rounded] | None = None  # (max curvature, deviation, it)
    steps = 0

    def consider(cand: FloatArray, kappa: FloatArray, k_max: float, w: float, s: float,
                 rescued: bool) -> Rounded | None:
        """``cand`` (of maximum curvature ``k_max``) as a :class:`Rounded` if it is safe;
        remembered as the gentlest when it is."""
        nonlocal gentlest
        chk = prob.check(cand)
        if chk.collides or prob.too_long(cand):
            return None
        out = Rounded(cand, kappa, chk, prob.deviation(cand), w, s, rescued)
        key = (k_max, out.deviation)
        if gentlest is None or key < gentlest[:2]:
            gentlest = (*key, out)
        return out

    def found(cut_short: bool) -> Found:
        return Found(best, steps, cut_short,
                     None if best is not None or gentlest is None else gentlest[2])

    for margin in [p.safety_margin, *room_margins(prob)]:
        if margin == p.safety_margin:
            bases = list(safe_paths)
        else:
            if budget is not None and budget.spent():
                return found(True)
            path, n, rescued = replan(margin)
            steps += n
            bases = [] if path is None else [(path, rescued)]
        w = margin / p.safety_margin - 1.0
        for base, from_rescue in bases:
            if margin != p.safety_margin:  # a wider plan's own path (the search's are known)
                kb = signed_curvature(base)
                consider(base, kb, float(np.max(np.abs(kb), initial=0.0)), w, 0.0, from_rescue)
            for s in SMOOTHING:
                if budget is not None and budget.spent(steps=False):  # a fit takes no steps
                    return found(best is None)
                cand, kappa = fit_resample(base, p.out_spacing, smoothing=s, scale=p.spacing)
                k_max = max_curvature(cand)
                within = k_max <= limit
                if not within and gentlest is not None and k_max >= gentlest[0]:
                    continue  # neither within the limit nor gentler than one already found
                r = consider(cand, kappa, k_max, w, s, from_rescue)
                if r is not None and within and (best is None or r.deviation < best.deviation):
                    best = r
        if best is not None:
            break  # the least room that works: more room only deviates more
    if best is not None:
        log.info("curvature limit met with %.2g d_c more room and smoothing %.2g h",
                 best.room, best.smoothing)
    return found(False)
