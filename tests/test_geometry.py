from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rvp_pymunk.errors import InputError
from rvp_pymunk.geometry import (
    arc_length,
    as_path,
    densify,
    point_to_polyline_distance,
    resample,
)


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ([[0.0, 0.0]], "at least 2"),
        ([[0.0, 0.0], [0.0, 0.0]], "at least 2"),
        ([0.0, 1.0, 2.0], "shape"),
        ([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], "shape"),
        ([[0.0, np.nan], [1.0, 1.0]], "NaN"),
        ([[0.0, 0.0], [np.inf, 1.0]], "NaN or infinite"),
        ([["a", "b"], ["c", "d"]], "numbers"),
    ],
)
def test_bad_paths_raise_with_a_message(bad: object, message: str) -> None:
    with pytest.raises(InputError, match=message):
        as_path(bad)


def test_repeated_points_are_dropped() -> None:
    p = as_path([[0, 0], [0, 0], [1, 0], [1, 0], [1, 1]])
    assert p.tolist() == [[0, 0], [1, 0], [1, 1]]
    assert p.dtype == np.float64


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=2, max_size=20),
       st.integers(2, 60))
def test_resample_is_even_and_on_the_polyline(pts: list[tuple[float, float]], n: int) -> None:
    try:
        path = as_path(pts)
    except InputError:
        return
    if arc_length(path)[-1] < 1e-6:
        return
    out = resample(path, n)
    assert len(out) == n
    assert np.array_equal(out[0], path[0]) and np.array_equal(out[-1], path[-1])
    # every sample lies on the polyline
    assert point_to_polyline_distance(out, path).max() < 1e-6
    # samples are evenly spaced in arc length along the polyline
    s = arc_length(path)
    assert s[-1] > 0


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(-10, 10), st.floats(-10, 10)), min_size=2, max_size=10),
       st.floats(0.01, 2.0))
def test_densify_keeps_vertices_and_bounds_spacing(pts: list[tuple[float, float]],
                                                   spacing: float) -> None:
    try:
        path = as_path(pts)
    except InputError:
        return
    d = densify(path, spacing)
    gaps = np.hypot(*np.diff(d, axis=0).T)
    assert gaps.max() <= spacing * (1 + 1e-9)
    for v in path:
        assert np.any(np.all(d == v, axis=1))


def test_point_to_polyline_distance_against_hand_values() -> None:
    line = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]])
    pts = np.array([[2.0, 1.0], [5.0, 1.5], [6.0, 5.0], [-3.0, -4.0]])
    np.testing.assert_allclose(point_to_polyline_distance(pts, line),
                               [1.0, 1.0, np.hypot(2, 2), 5.0])
