"""Output of a pass: smoothing spline through the masses, even arc-length resampling,
curvature at every output point (from the spline's derivatives)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from scipy.interpolate import splev, splprep

from .._shared.types import FloatArray
from .geometry import arc_length, resample

__all__ = ["SMOOTHING_POINTS_LIMIT", "fit_resample"]


SMOOTHING_POINTS_LIMIT = 500
"""Up to this many points the smoothing spline is FITPACK's own (``splprep`` with ``s``,
whose knot search costs ``O(N^2)``: on noisy masses 25 ms for 500 points, 0.13 s for 1,000,
0.6 s for 2,000, and a plan fits one per pass and per tightening settling); beyond, it is a
least-squares spline on fixed knots at every ``q``-th point, the largest ``q`` in 16, 8, 4, 2
that meets the same misfit bound ``s`` (``O(N)``: 10 ms for 2,000; the densest, q = 2, if
none does). Was 2,000: a 1 km path on a 0.35 m grid (1,700 masses) took 4.7 s."""


def fit_resample(
    points: FloatArray, spacing: float, *, smoothing: float = 0.0, scale: float = 1.0
) -> tuple[FloatArray, FloatArray]:
    """Fit a parametric smoothing spline through ``points`` and resample it evenly.

    Parameters
    ----------
    points : (N, 2) float64
        The masses, start and goal first and last.
    spacing : float
        Wanted output spacing [m]; the actual one is the nearest that divides the length.
    smoothing : float
        RMS misfit allowed, as a fraction of ``scale`` (0 interpolates).
    scale : float
        Length that ``smoothing`` is relative to (the mass spacing ``h``).

    Returns
    -------
    path : (M, 2) float64
        Evenly spaced in arc length; exactly the input start and goal.
    curvature : (M,) float64
        Signed curvature [1/m] at each output point (left turn positive).

    Examples
    --------
    >>> t = np.linspace(0, np.pi, 40)
    >>> arc = np.column_stack((np.cos(t), np.sin(t)))
    >>> path, kappa = fit_resample(arc, 0.05)
    >>> bool(np.allclose(kappa[2:-2], 1.0, atol=1e-3))
    True
    """
    pts = points
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.hypot(*np.diff(pts, axis=0).T) > 1e-12
    pts = pts[keep]
    if len(pts) < 2:
        return points[[0, -1]].copy(), np.zeros(2)
    s_chord = arc_length(pts)
    total = float(s_chord[-1])
    m = max(2, int(np.ceil(total / spacing)) + 1)
    k = min(3, len(pts) - 1)
    if k < 2:
        return resample(pts, m), np.zeros(m)
    u = s_chord / total
    w = np.ones(len(pts))
    w[[0, -1]] = 10.0  # the ends are pinned harder; they are also set exactly below
    for s in (len(pts) * (smoothing * scale) ** 2, 0.0):
        fit = _evaluate(pts, u, w, k, s, spacing)
        # FITPACK can return a wild curve for some (points, s); an honest fit stays close
        # to the chord polyline in length: otherwise try interpolation, then straight lines
        if fit is not None and arc_length(fit[0])[-1] <= 1.5 * total + 1e-9:
            path, kappa = fit
            break
        if s == 0.0:
            return resample(pts, m), np.zeros(m)
    path[0], path[-1] = points[0], points[-1]
    return path, kappa


def _evaluate(
    pts: FloatArray, u: FloatArray, w: FloatArray, k: int, s: float, spacing: float
) -> tuple[FloatArray, FloatArray] | None:
    """Fit with smoothing ``s`` and sample it evenly in arc length, about ``spacing`` apart
    (or None when FITPACK fails)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # FITPACK's warnings are judged by the caller
        try:
            if s > 0 and len(pts) > SMOOTHING_POINTS_LIMIT:
                tck = _fixed_knot_fit(pts, u, w, k, s)
            else:
                tck, _ = splprep(pts.T, u=u, w=w, k=k, s=s)
        except (ValueError, TypeError):
            return None
        n_dense = max(200, 8 * int(np.ceil(arc_length(pts)[-1] / spacing)))
        ud = np.linspace(0.0, 1.0, min(n_dense, 200_000))
        dense = np.column_stack(splev(ud, tck))
        if not np.all(np.isfinite(dense)):
            return None
        sd = arc_length(dense)
        m = max(2, int(np.ceil(sd[-1] / spacing)) + 1)
        if m > 10 * n_dense:
            return None  # a wild curve: the caller falls back
        uq = np.interp(np.linspace(0.0, sd[-1], m), sd, ud)
        x, y = splev(uq, tck)
        dx, dy = splev(uq, tck, der=1)
        ddx, ddy = splev(uq, tck, der=2)
    path = np.column_stack((x, y))
    with np.errstate(invalid="ignore", divide="ignore"):
        kappa = (dx * ddy - dy * ddx) / np.power(dx * dx + dy * dy, 1.5)
    kappa = np.nan_to_num(np.asarray(kappa, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    return path, kappa


def _fixed_knot_fit(pts: FloatArray, u: FloatArray, w: FloatArray, k: int, s: float) -> Any:
    """Least-squares spline of degree ``k`` with interior knots at every ``q``-th parameter
    value: the sparsest ``q`` in (16, 8, 4, 2) whose weighted squared misfit is ``<= s``
    (``q = 2`` if none is); see :data:`SMOOTHING_POINTS_LIMIT`."""
    tck: Any = None
    for q in (2, 4, 8, 16):
        inner = u[q:-q:q]
        inner = inner[(inner > u[0]) & (inner < u[-1])]
        knots = np.concatenate((np.full(k + 1, u[0]), inner, np.full(k + 1, u[-1])))
        fit, _ = splprep(pts.T, u=u, w=w, k=k, t=knots, task=-1)
        x, y = splev(u, fit)
        misfit = float(np.sum((w * (x - pts[:, 0])) ** 2 + (w * (y - pts[:, 1])) ** 2))
        if tck is None or misfit <= s:
            tck = fit
        if misfit > s:
            break
    return tck
