from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rvp_pymunk.geometry import arc_length
from rvp_pymunk.spline import fit_resample

# masses of a settled string (dataset scenario 657 of seed 2026) on which FITPACK's smoothing
# fit, with strongly weighted ends, once returned a curve 168 km long
WILD = np.array([
    [10.214, 10.1633], [10.1711, 10.046], [10.3442, 10.0384], [10.6444, 10.1147],
    [11.2649, 10.1521], [12.3139, 8.9445], [12.5693, 8.8221], [12.7448, 8.7051],
    [12.749, 8.7862], [13.1822, 9.973], [13.9562, 10.1247], [14.443, 9.8438],
    [14.8127, 9.5746], [15.303, 9.1477], [15.5496, 8.636], [15.6987, 8.294],
    [15.8387, 8.0214], [15.9663, 7.8354], [16.1429, 7.7512],
])


def _check(points: np.ndarray, spacing: float, smoothing: float) -> None:
    path, kappa = fit_resample(points, spacing, smoothing=smoothing, scale=0.2)
    assert np.all(np.isfinite(path)) and np.all(np.isfinite(kappa))
    assert np.array_equal(path[0], points[0]) and np.array_equal(path[-1], points[-1])
    assert arc_length(path)[-1] <= 1.5 * arc_length(points)[-1] + 1e-9
    gaps = np.hypot(*np.diff(path, axis=0).T)
    assert gaps.max() <= spacing * 1.2 + 1e-9


def test_a_fit_never_runs_wild() -> None:
    for smoothing in (0.0, 0.02, 0.5):
        _check(WILD, 0.2, smoothing)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 5), st.floats(0, 5)), min_size=3, max_size=30),
       st.sampled_from([0.0, 0.02, 0.5]))
def test_random_masses_give_tame_even_curves(pts: list[tuple[float, float]], sm: float) -> None:
    p = np.array(pts, dtype=float)
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.hypot(*np.diff(p, axis=0).T) > 1e-3
    p = p[keep]
    if len(p) < 3 or arc_length(p)[-1] < 0.5:
        return
    _check(p, 0.1, sm)
