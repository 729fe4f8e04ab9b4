"""``safe`` means clear of every given point (or occupied square) by ``d_c`` (issues 9, 12).

Every oracle here is brute force, written in this file: the path densified to 1e-3 m plus
exact point-segment distances to every given point; for squares, a ternary search of the
(convex) distance along each segment to every occupied square.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rvp_pymunk import OccupancyGrid, Params, plan
from rvp_pymunk.core.metrics import path_length
from rvp_pymunk.core.planner import Status
from rvp_pymunk.errors import InputError
from rvp_pymunk.online.replanner import Replanner

FAST = settings(max_examples=25, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def seg_point_oracle(path: np.ndarray, pts: np.ndarray, *, dense: bool = True) -> float:
    """min over segments and points of the exact distance (clamped projection); with
    ``dense``, also checked against the path densified to 1e-3 m."""
    path = np.asarray(path, float)
    a_all, b_all = path[:-1], path[1:]
    # segments far from every point cannot be the nearest (a cheap, safe filter for the
    # kilometre-long paths of issue 12): keep those within 2 m of the points' box
    lo, hi = pts.min(0) - 2.0, pts.max(0) + 2.0
    seg_lo, seg_hi = np.minimum(a_all, b_all), np.maximum(a_all, b_all)
    near = np.all((seg_hi >= lo) & (seg_lo <= hi), axis=1)
    exact = np.inf
    for k in np.array_split(np.flatnonzero(near), max(1, int(near.sum()) // 200)):
        a, b = a_all[k][:, None, :], b_all[k][:, None, :]
        ab = b - a
        t = np.clip(((pts[None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300),
                    0, 1)
        q = a + t[..., None] * ab
        exact = min(exact, float(np.sqrt(((q - pts[None]) ** 2).sum(-1)).min()))
    if not dense:
        return exact
    # and the densified path, an upper bound within 5e-4 of it
    fine = [path[:1]]
    for p0, p1 in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(p1 - p0)) / 1e-3)))
        fine.append(p0 + np.linspace(0, 1, n + 1)[1:, None] * (p1 - p0))
    dense = np.vstack(fine)
    dmin = min(float(np.sqrt(((dense[k:k + 2000, None] - pts[None]) ** 2).sum(-1)).min())
               for k in range(0, len(dense), 2000))
    assert exact <= dmin + 1e-12 and dmin - exact <= 5e-4 + 1e-12
    return exact


def square_dist(p: np.ndarray, c: np.ndarray, half: float) -> np.ndarray:
    g = np.maximum(np.abs(p - c) - half, 0.0)
    return np.sqrt((g**2).sum(-1))


def seg_square_oracle(path: np.ndarray, centres: np.ndarray, half: float) -> float:
    """Distance from a segment to a square is convex along the segment: ternary search."""
    path = np.asarray(path, float)
    a, b = path[:-1][:, None, :], path[1:][:, None, :]
    lo = np.zeros((len(a), len(centres)))
    hi = np.ones_like(lo)
    c = centres[None]
    for _ in range(80):
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        f1 = square_dist(a + m1[..., None] * (b - a), c, half)
        f2 = square_dist(a + m2[..., None] * (b - a), c, half)
        hi = np.where(f1 <= f2, m2, hi)
        lo = np.where(f1 <= f2, lo, m1)
    t = 0.5 * (lo + hi)
    return float(square_dist(a + t[..., None] * (b - a), c, half).min())


clouds = st.tuples(
    st.integers(0, 2**32 - 1),
    st.floats(0.05, 0.3),
    st.floats(0.1, 0.6),
)


def _cloud(seed: int, n: int = 60) -> tuple[np.random.Generator, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = rng.uniform([2.0, 0.5], [6.0, 3.5], size=(int(rng.integers(1, 4)), 2))
    pts = np.vstack([c + rng.normal(scale=0.3, size=(n // len(centres), 2)) for c in centres])
    return rng, pts


@FAST
@given(clouds)
def test_point_grid_safe_means_clear_of_every_given_point(case: tuple[int, float, float]) -> None:
    seed, res, d_c = case
    rng, pts = _cloud(seed)
    # an explicit raster that leaves some points outside it: they count all the same
    grid = OccupancyGrid.from_points(pts, res, origin=(0.0, 0.0),
                                     shape=(int(3.0 / res), int(8.0 / res)))
    gp = [[0.2, float(rng.uniform(0.5, 3.5))], [7.8, float(rng.uniform(0.5, 3.5))]]
    r = plan(gp, grid, Params(safety_margin=d_c, max_iters=3))
    truth = seg_point_oracle(np.asarray(r.path), pts)
    assert abs(r.min_clearance - truth) <= 1e-9
    if r.safe:
        assert truth >= d_c
    # the endpoints are judged against the points too
    ends = np.hypot(*(pts[:, None, :] - np.asarray(gp)[None]).transpose(2, 0, 1)).min(axis=0)
    if ends[0] < d_c:
        assert r.status is Status.INVALID_START
    elif ends[1] < d_c:
        assert r.status is Status.INVALID_GOAL


@FAST
@given(clouds)
def test_point_grid_clearance_is_to_the_points(case: tuple[int, float, float]) -> None:
    seed, res, _ = case
    rng, pts = _cloud(seed, 40)
    grid = OccupancyGrid.from_points(pts, res, padding=0.5)
    q = rng.uniform(pts.min(0) - 1, pts.max(0) + 1, size=(50, 2))
    brute = np.sqrt(((q[:, None] - pts[None]) ** 2).sum(-1)).min(axis=1)
    np.testing.assert_allclose(grid.clearance(q), brute, rtol=0, atol=1e-12)
    path = q[:6]
    assert abs(grid.polyline_clearance(path) - seg_point_oracle(path, pts)) <= 1e-9


def test_invalid_start_when_the_point_is_close_but_its_cell_centre_is_not() -> None:
    # the point (0.41, 0) is 0.26 m from the start; its cell's centre (0.5, 0.1) is 0.36 m
    grid = OccupancyGrid.from_points([[0.41, 0.0]], 0.2, origin=(-2.0, -2.0), shape=(20, 40))
    np.testing.assert_allclose(grid.cell_points, [[0.5, 0.1]])
    r = plan([[0.15, 0.0], [5.0, 0.0]], grid, Params(safety_margin=0.3))
    assert r.status is Status.INVALID_START and not r.safe
    centres = plan([[0.15, 0.0], [5.0, 0.0]], OccupancyGrid(grid.values, 0.2, grid.origin),
                   Params(safety_margin=0.3))
    assert centres.status is not Status.INVALID_START  # what the cell centre alone says


def test_points_outside_the_raster_still_count() -> None:
    grid = OccupancyGrid.from_points([[5.0, 1.0], [50.0, 1.0]], 0.2, origin=(0, 0), shape=(10, 100))
    assert len(grid.points) == 2 and int((grid.values > 0).sum()) == 1
    assert float(grid.clearance([[50.0, 1.2]])[0]) == pytest.approx(0.2)
    r = plan([[48.0, 1.1], [52.0, 1.1]], grid, Params(safety_margin=0.3))
    assert not r.safe or seg_point_oracle(np.asarray(r.path), grid.points) >= 0.3
    assert abs(r.min_clearance - seg_point_oracle(np.asarray(r.path), grid.points)) <= 1e-9


def test_crop_of_a_point_grid_keeps_the_points_near_it() -> None:
    pts = np.array([[1.03, 1.07], [4.0, 1.0], [9.0, 9.0]])
    grid = OccupancyGrid.from_points(pts, 0.5, origin=(0, 0), shape=(20, 20))
    c = grid.crop((0.0, 0.0), (4.6, 2.0), margin=0.2)
    assert c.sensed == "points" and c.points.tolist() == pts[:2].tolist()
    assert float(c.clearance([[1.0, 1.0]])[0]) == pytest.approx(np.hypot(0.03, 0.07))


@FAST
@given(clouds)
def test_squares_mode_safe_means_clear_of_every_occupied_square(
    case: tuple[int, float, float]
) -> None:
    seed, res, d_c = case
    rng = np.random.default_rng(seed)
    h, w = int(3.0 / res), int(8.0 / res)
    v = np.zeros((h, w))
    for _ in range(int(rng.integers(1, 4))):
        i, j = int(rng.integers(0, h)), int(rng.integers(w // 5, 4 * w // 5))
        v[max(0, i - 2):i + 2, max(0, j - 2):j + 2] = 1.0
    grid = OccupancyGrid(v, res, (0.0, 0.0), cells="squares")
    i, j = np.nonzero(v)
    centres = (np.column_stack((j, i)) + 0.5) * res
    gp = [[0.1, float(rng.uniform(0.3, 2.7))], [7.9, float(rng.uniform(0.3, 2.7))]]
    r = plan(gp, grid, Params(safety_margin=d_c, max_iters=3))
    path = np.asarray(r.path)
    truth = seg_square_oracle(path, centres, 0.5 * res)
    assert abs(r.min_clearance - truth) <= 1e-9
    if r.safe:
        assert truth >= d_c
    ends = square_dist(np.asarray(gp)[:, None], centres[None], 0.5 * res).min(axis=1)
    if ends[0] < d_c:
        assert r.status is Status.INVALID_START
    q = rng.uniform(-1, 9, size=(40, 2))
    np.testing.assert_allclose(grid.clearance(q),
                               square_dist(q[:, None], centres[None], 0.5 * res).min(axis=1),
                               rtol=0, atol=1e-12)
    # and the crop keeps the mode
    assert grid.crop((1, 1), (3, 2)).cells == "squares"


def test_squares_are_stricter_than_centres() -> None:
    v = np.zeros((10, 30))
    v[4:6, 14:16] = 1
    line = [[0.1, 1.5], [5.9, 1.5]]  # 0.4 m from the centres, 0.3 m from the squares
    centres = plan(line, OccupancyGrid(v, 0.2), Params(safety_margin=0.35))
    squares = plan(line, OccupancyGrid(v, 0.2, cells="squares"), Params(safety_margin=0.35))
    assert centres.iterations == 0 and centres.safe
    assert squares.iterations > 0 or not squares.safe
    assert not squares.safe or squares.min_clearance >= 0.35


# --- issue 12 -----------------------------------------------------------------------------
def _woods(n: int, box: float) -> OccupancyGrid:
    """The map of issue 12: 1 % random cells, a clearing, a box on the path."""
    rng = np.random.default_rng(0)
    v = (rng.random((n, n)) < 0.01) * 1.0
    m = n // 2
    v[m - 50:m + 50, m - 100:m + 100] = 0
    v[m - 4:m + 4, m - 3:m + 4] = box
    return OccupancyGrid(v, resolution=0.2)


def test_replanner_judges_its_path_on_everything_sensed() -> None:
    """The repro of issue 12: a gain that flings the string kilometres out of the look-ahead
    window (no detour bound, one pass, no rescue, to keep it fast). The path is clear inside
    the window, not outside it; the window check alone said safe."""
    grid = _woods(800, 1.0)
    p = Params(safety_margin=0.3, obstacle_gain=1e12, max_detour=None, max_iters=1,
               rescue=False)
    r = Replanner([[71, 80.1], [89, 80.1]], p, lookahead=40).update([71, 80.1], grid)
    path = np.asarray(r.path)
    truth = seg_point_oracle(path, grid.points, dense=False)
    assert path_length(path) > 100  # the mechanism: the path left the window
    assert abs(r.min_clearance - truth) <= 1e-9
    assert truth < 0.3 and not r.safe and r.status is Status.UNSAFE


def test_no_absurd_path_is_called_safe_with_huge_weights() -> None:
    """Issue 12: weights of 1e6 made an 18 m problem a 'safe' path 80 m to 2 km long."""
    grid = _woods(800, 1e6)
    gp = [[71, 80.1], [89, 80.1]]
    p = Params(safety_margin=0.3)
    limit = 3.0 * (18.0 + 0.6)
    for r in (plan(gp, grid, p), Replanner(gp, p, lookahead=40).update(gp[0], grid)):
        assert path_length(r.path) <= limit or r.status is Status.DETOUR_TOO_LONG
        if r.safe:
            assert path_length(r.path) <= limit
            truth = seg_point_oracle(np.asarray(r.path), grid.points, dense=False)
            assert abs(r.min_clearance - truth) < 1e-9
            assert r.min_clearance >= 0.3


def test_no_absurd_path_is_called_safe_with_a_huge_gain() -> None:
    grid = _woods(800, 1.0)
    gp = [[71, 80.1], [89, 80.1]]
    p = Params(safety_margin=0.3, obstacle_gain=1e12, max_iters=1, rescue=False)
    limit = 3.0 * (18.0 + 0.6)
    for r in (plan(gp, grid, p), Replanner(gp, p, lookahead=40).update(gp[0], grid)):
        assert not r.safe or path_length(r.path) <= limit
        if path_length(r.path) > limit:
            assert r.status in (Status.DETOUR_TOO_LONG, Status.UNSAFE)


def test_max_detour_flags_a_long_safe_path() -> None:
    v = np.zeros((60, 60))
    v[20:40, 25:35] = 1  # a 2 x 4 m block across a 4 m path
    grid = OccupancyGrid(v, 0.2)
    gp = [[4.0, 6.0], [8.0, 6.0]]
    free = plan(gp, grid, Params(safety_margin=0.3, max_detour=None))
    assert free.safe and path_length(free.path) > 1.2 * (4.0 + 0.6)
    tight = plan(gp, grid, Params(safety_margin=0.3, max_detour=1.2))
    assert not tight.safe and tight.status is Status.DETOUR_TOO_LONG


@pytest.mark.parametrize("kw, what", [
    ({"shape": (0, 5), "origin": (0.0, 0.0)}, "shape"),
    ({"shape": (-1, -5), "origin": (0.0, 0.0)}, "shape"),
    ({"shape": (2.5, 5), "origin": (0.0, 0.0)}, "shape"),
    ({"padding": "1"}, "padding"), ({"padding": float("nan")}, "padding"),
    ({"origin": (1.0,)}, "origin"), ({"origin": (0.0, float("inf"))}, "origin"),
    ({"padding": np.True_}, "padding"), ({"padding": 10**400}, "padding"),
    ({"shape": {20, 10}, "origin": (0.0, 0.0)}, "shape"),
    ({"shape": range(3, 5), "origin": (0.0, 0.0)}, "shape")])
def test_from_points_names_a_bad_shape_origin_or_padding(kw: dict[str, Any], what: str) -> None:
    # were: "too large" for (0, 5), raw ValueErrors and TypeErrors for the others
    with pytest.raises(InputError, match=f"^{what}: "):
        OccupancyGrid.from_points([[0.5, 0.5]], 0.2, **kw)


def test_from_points_takes_numpy_numbers_for_shape_and_padding() -> None:
    # a review: the new checks refused np.array([5, 5]) and np.float32(0.5) for a while
    a = OccupancyGrid.from_points([[0.5, 0.5]], 0.2, origin=(0.0, 0.0), shape=np.array([5, 5]))
    b = OccupancyGrid.from_points([[0.5, 0.5]], 0.2, origin=(0.0, 0.0), shape=(5, 5))
    assert a.shape == b.shape == (5, 5) and np.array_equal(a.values, b.values)
    c = OccupancyGrid.from_points([[0.5, 0.5]], 0.2, padding=np.float32(0.5))
    assert c.shape == OccupancyGrid.from_points([[0.5, 0.5]], 0.2, padding=0.5).shape
    with pytest.raises(InputError, match=r"^shape: "):
        OccupancyGrid.from_points([[0.5, 0.5]], 0.2, origin=(0.0, 0.0), shape=(True, 5))


@pytest.mark.parametrize("far", [1e154, 1e200, -1.7e308])
def test_a_point_too_far_for_the_distance_arithmetic_is_an_input_error(far: float) -> None:
    # a review: a point at 1e154 m made the KD-tree's squared distances overflow, and plan()
    # raised scipy's bare ValueError ("Encountering floating point overflow")
    pts = [[5.0, 0.1], [far, 0.0]]
    with pytest.raises(InputError, match=r"^points: "):
        OccupancyGrid.from_points(pts, 0.2, origin=(-1.0, -5.0), shape=(50, 60))
    with pytest.raises(InputError, match=r"^points: "):
        OccupancyGrid(np.zeros((5, 5)), 0.2, points=pts)


def test_a_far_point_that_the_arithmetic_holds_still_counts() -> None:
    pts = [[5.0, 0.1], [1e100, 0.0], [-1e100, -1e100]]
    g = OccupancyGrid.from_points(pts, 0.2, origin=(-1.0, -5.0), shape=(50, 60))
    assert g.polyline_clearance([[0.0, 0.0], [10.0, 0.0]]) == pytest.approx(0.1)
    r = plan([[0.0, 0.0], [10.0, 0.0]], g, Params(safety_margin=0.3))
    assert r.safe and seg_point_oracle(r.path, np.array(pts[:1])) >= 0.3 - 1e-9


def test_an_occupied_cell_without_a_given_point_still_counts() -> None:
    # a review: OccupancyGrid(values, points=...) measured to the points alone, so an occupied
    # cell that holds none of them (here all of them: no points at all) was no obstacle for
    # safety, and a path straight through the block was called safe
    values = np.zeros((50, 100))
    values[20:28, 45:52] = 1.0
    grid = OccupancyGrid(values, 0.2, points=np.zeros((0, 2)))
    centres = OccupancyGrid(values, 0.2).points
    np.testing.assert_array_equal(np.sort(grid.points, axis=0), np.sort(centres, axis=0))
    r = plan([[1.0, 5.0], [19.0, 5.0]], grid, Params(safety_margin=0.3))
    assert r.safe and seg_point_oracle(r.path, centres) >= 0.3 - 1e-9
    # a cell that holds a point is that point (not its centre too)
    one = OccupancyGrid([[0.0, 1.0]], 1.0, points=[[1.2, 0.3]])
    assert one.points.tolist() == [[1.2, 0.3]]
    # and the crop of a grid of points keeps exactly its points
    cloud = OccupancyGrid.from_points([[0.4, 0.4], [1.0, 1.0], [2.2, 0.2]], 0.2)
    assert cloud.crop((0.0, 0.0), (1.1, 1.1)).points.tolist() == [[0.4, 0.4], [1.0, 1.0],
                                                                  [2.2, 0.2]]


def test_a_crop_keeps_the_point_of_each_of_its_occupied_cells() -> None:
    # a review: x = 1.7 lies in cell 17 (1.7 / 0.1 rounds to 17) but below 17 * 0.1 (1.7 + 1
    # ulp), the crop's left edge; with margin=0 the crop dropped the point and kept its
    # occupied cell with no point in it: the crop's checks saw nothing there
    x = 1.7
    grid = OccupancyGrid.from_points([[x, 1.0]], 0.1, origin=(0, 0), shape=(30, 30))
    c = grid.crop((1.75, 0.5), (2.5, 1.5), margin=0.0)
    assert c.values.sum() == 1.0 and c.origin[0] > x  # the occupied cell is in the crop
    assert c.points.tolist() == [[x, 1.0]]
    assert c.clearance([[1.71, 1.0]])[0] < 0.02
