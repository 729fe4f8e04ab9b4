"""The obstacle force law: how hard one sensed point pushes a mass at distance ``r``.

A force law is anything that satisfies :class:`ForceLaw`: a radial magnitude ``f(r)`` per
unit obstacle weight ``eps`` and unit gain ``a2``, and the distance where its tail becomes
negligible. The field (:mod:`rvp_pymunk.core.field`) integrates it over the grid, and the
parameters (:meth:`rvp_pymunk.core.params.Params.resolve`) take the default cutoff ``r_c``
from it; neither knows the formula. A law is built from the three length/shape parameters
``(a1, a3, n)`` by a factory (:data:`LawFactory`, e.g. the class :class:`PaperLaw` itself), so
Algorithm 2 can scale ``a1`` by ``lambda^(k-1)`` at iteration ``k``.

The paper's law (eq. obj_force) is :class:`PaperLaw`::

    f(r) = eps a2 / r^n                         for r <= a1
    f(r) = eps a2 exp(-(r - a1) / a3) / r^n     for r > a1

Examples
--------
>>> law = PaperLaw(a1=1.0, a3=1.0, n=1.0)
>>> law([0.5, 1.0, 2.0]).round(4).tolist()
[2.0, 1.0, 0.1839]
>>> round(law.reach(), 3)   # where f(r) / f(a1) falls to 1e-3
6.1
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray

__all__ = ["TAIL_FRACTION", "ForceLaw", "LawFactory", "PaperLaw", "force_profile", "reach"]

TAIL_FRACTION = 1e-3
"""Default cutoff: where the force has fallen to this fraction of its value at ``a1``."""


@runtime_checkable
class ForceLaw(Protocol):
    """A radial, repulsive obstacle force law."""

    @property
    def a1(self) -> float:
        """Radius of the full-strength zone [m] (the reference distance of :meth:`reach`)."""
        ...

    def __call__(self, r: ArrayLike) -> FloatArray:
        """Force magnitude at distances ``r`` [m] per unit ``eps`` and unit ``a2``; finite
        for ``r > 0``."""
        ...

    def reach(self, fraction: float = TAIL_FRACTION) -> float:
        """Smallest ``r >= a1`` beyond which ``f(r) < fraction f(a1)`` [m]."""
        ...


LawFactory = Callable[..., ForceLaw]
"""Builds a law from keyword arguments ``a1, a3, n`` (metres, metres, dimensionless)."""


def force_profile(
    r: ArrayLike, *, a1: float, a2: float, a3: float, n: float, cutoff: float = math.inf
) -> FloatArray:
    """``f(r)``: force magnitude per unit weight of the paper's equation, before the Jacobian.

    Examples
    --------
    >>> force_profile([0.5, 1.0, 2.0], a1=1.0, a2=2.0, a3=1.0, n=1).round(4).tolist()
    [4.0, 2.0, 0.3679]
    """
    r = np.asarray(r, dtype=np.float64)
    tail = np.where(r <= a1, 1.0, np.exp(-(r - a1) / a3))
    with np.errstate(divide="ignore"):
        f = a2 * tail / r**n
    out: FloatArray = np.where(r <= cutoff, f, 0.0)
    return out


def reach(law: ForceLaw, fraction: float = TAIL_FRACTION, *, limit: float = 1e6) -> float:
    """:meth:`ForceLaw.reach` for any law, by bisection on ``law(r) / law(a1)`` (assumes the
    tail decreases beyond ``a1``); at most ``limit`` times ``a1``."""
    a1 = float(law.a1)
    f1 = float(law([a1])[0])
    if not f1 > 0:
        return a1
    hi = 2.0 * a1
    while float(law([hi])[0]) >= fraction * f1 and hi < limit * a1:
        hi *= 2.0
    lo = a1
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if float(law([mid])[0]) < fraction * f1:
            hi = mid
        else:
            lo = mid
    return hi


@dataclass(frozen=True)
class PaperLaw:
    """The paper's force law (eq. obj_force) at unit gain."""

    a1: float
    """Radius of the full-strength zone [m]."""
    a3: float
    """Decay length of the tail beyond ``a1`` [m]."""
    n: float
    """Power of ``1 / r``."""

    def __call__(self, r: ArrayLike) -> FloatArray:
        return force_profile(r, a1=self.a1, a2=1.0, a3=self.a3, n=self.n)

    def reach(self, fraction: float = TAIL_FRACTION) -> float:
        """Closed-form tail ratio ``exp(-(r - a1) / a3) (a1 / r)^n``, bisected."""
        a1, a3, n = self.a1, self.a3, self.n
        r = a1 - a3 * math.log(fraction)  # the exponential alone reaches the fraction here
        lo, hi = a1, r
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if math.exp(-(mid - a1) / a3) * (a1 / mid) ** n < fraction:
                hi = mid
            else:
                lo = mid
        return hi
