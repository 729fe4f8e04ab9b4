"""Output of a pass: smoothing spline through the masses, even arc-length resampling,
curvature at every output point (from the spline's derivatives)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import splev, splprep

from .geometry import arc_length, resample

__all__ = ["fit_resample"]

FloatArray = NDArray[np.float64]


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
        out = resample(pts, m)
        return out, np.zeros(m)
    u = s_chord / total
    w = np.ones(len(pts))
    w[[0, -1]] = 1e3  # the ends are pinned; they are also set exactly below
    s = len(pts) * (smoothing * scale) ** 2
    tck, _ = splprep(pts.T, u=u, w=w, k=k, s=s)
    # arc length of the spline from a dense evaluation, then even samples of it
    ud = np.linspace(0.0, 1.0, max(200, 8 * m))
    dense = np.column_stack(splev(ud, tck))
    sd = arc_length(dense)
    target = np.linspace(0.0, sd[-1], m)
    uq = np.interp(target, sd, ud)
    x, y = splev(uq, tck)
    path = np.column_stack((x, y))
    path[0], path[-1] = points[0], points[-1]
    dx, dy = splev(uq, tck, der=1)
    ddx, ddy = splev(uq, tck, der=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        kappa = (dx * ddy - dy * ddx) / np.power(dx * dx + dy * dy, 1.5)
    kappa = np.nan_to_num(np.asarray(kappa, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    return path, kappa
