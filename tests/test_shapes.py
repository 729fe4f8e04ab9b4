"""Tests of rvp_pymunk.shapes: rasterised areas, orientation, even-odd, seeds, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rvp_pymunk.environment import OccupancyGrid
from rvp_pymunk.errors import InputError
from rvp_pymunk.shapes import Blob, Box, Circle, Polygon, add_shapes, footprint, rasterize

RES = 0.02
SHAPE = (200, 200)  # a 4 m x 4 m grid


def _area(obj: object) -> float:
    g = rasterize([obj], shape=SHAPE, resolution=RES, origin=(0.0, 0.0))  # type: ignore[list-item]
    return float(np.count_nonzero(g.values)) * RES**2


def _perimeter(verts: np.ndarray) -> float:
    return float(np.sum(np.hypot(*(np.roll(verts, -1, axis=0) - verts).T)))


CONCAVE = [(1.0, 1.0), (3.0, 1.0), (3.0, 3.0), (2.4, 3.0), (2.4, 1.6), (1.6, 1.6), (1.6, 3.0),
           (1.0, 3.0)]  # a U, opening upwards


@pytest.mark.parametrize(
    ("obj", "perimeter"),
    [
        (Circle((2.0, 2.0), 1.0), 2 * math.pi * 1.0),
        (Circle((1.013, 2.71), 0.37), 2 * math.pi * 0.37),
        (Box((2.0, 2.0), (3.0, 0.5)), 7.0),
        (Box((2.0, 2.0), (2.5, 0.7), angle=0.61), 6.4),
        (Polygon([(0.5, 0.5), (3.5, 0.8), (2.0, 3.4)]),
         _perimeter(np.array([(0.5, 0.5), (3.5, 0.8), (2.0, 3.4)]))),
        (Polygon(CONCAVE), _perimeter(np.array(CONCAVE))),
    ],
)
def test_area_matches_analytic_within_a_cell_band(obj: object, perimeter: float) -> None:
    # the cells whose centre classification can differ lie in a band of half-width
    # res / sqrt(2) around the boundary: |error| <= perimeter * res * sqrt(2) / 2 (+ corners)
    tol = perimeter * RES * math.sqrt(2) / 2 + 4 * RES**2
    assert abs(_area(obj) - obj.area) <= tol  # type: ignore[attr-defined]


def test_blob_area_matches_its_polar_integral() -> None:
    b = Blob((2.0, 2.0), 1.0, lobes=5, roughness=0.35, seed=11)
    th = np.linspace(0, 2 * np.pi, 20001)
    r = b.radius_at(th)
    numeric = 0.5 * np.trapezoid(r**2, th)
    assert b.area == pytest.approx(numeric, rel=1e-6)
    perim = float(np.sum(np.hypot(*np.diff(np.column_stack((r * np.cos(th), r * np.sin(th))),
                                           axis=0).T)))
    assert abs(_area(b) - b.area) <= perim * RES * math.sqrt(2) / 2
    # and it really is lobed: the radius varies by about the roughness
    assert r.max() - r.min() > 0.3 * b.radius


def test_circle_lands_on_the_right_cells_row_zero_at_the_bottom() -> None:
    g = rasterize([Circle((1.0, 3.0), 0.3)], shape=(50, 30), resolution=0.1, origin=(0.0, 0.0))
    assert np.allclose(g.points.mean(axis=0), [1.0, 3.0], atol=0.05)
    rows = np.nonzero(g.values)[0]
    assert rows.min() >= 26 and rows.max() <= 33  # y = 3 is row 29.5, near the top


def test_origin_offsets_the_grid() -> None:
    g = rasterize([Circle((11.0, -4.0), 0.3)], shape=(20, 20), resolution=0.1,
                  origin=(10.0, -5.0))
    assert np.allclose(g.points.mean(axis=0), [11.0, -4.0], atol=0.05)


@pytest.mark.parametrize(("angle", "x_extent", "y_extent"), [(0.0, 2.0, 0.5),
                                                             (math.pi / 2, 0.5, 2.0)])
def test_box_size_is_along_its_own_axes(angle: float, x_extent: float, y_extent: float) -> None:
    g = rasterize([Box((2.0, 2.0), (2.0, 0.5), angle=angle)], shape=SHAPE, resolution=RES)
    pts = g.points
    assert np.ptp(pts[:, 0]) == pytest.approx(x_extent, abs=2 * RES)
    assert np.ptp(pts[:, 1]) == pytest.approx(y_extent, abs=2 * RES)


def test_box_rotates_counter_clockwise() -> None:
    box = Box((1.0, 1.0), (2.0, 0.3), angle=math.pi / 4)
    assert box.mask([1.6, 1.6], [1.6, 0.4]).tolist() == [True, False]


def test_rotated_box_is_symmetric_under_180_degrees() -> None:
    # centre on a cell centre, so the point reflection maps cell centres onto cell centres
    centre = (2.01, 2.01)
    box = Box(centre, (2.3, 0.45), angle=0.7)
    m = rasterize([box], shape=SHAPE, resolution=RES).values > 0
    assert m.sum() > 100
    # cell k reflects onto cell 200 - k: m[i, j] == m[200 - i, 200 - j]
    assert np.array_equal(m, np.roll(m[::-1, ::-1], (1, 1), axis=(0, 1)))
    flipped = rasterize([Box(centre, (2.3, 0.45), angle=0.7 + math.pi)], shape=SHAPE,
                        resolution=RES).values > 0
    assert np.array_equal(m, flipped)


def test_polygon_even_odd_on_a_concave_polygon() -> None:
    u = Polygon(CONCAVE)
    xs = np.array([1.3, 2.7, 2.0, 2.0, 3.5, 2.0])
    ys = np.array([2.5, 2.5, 2.5, 1.3, 2.0, 0.5])
    #       left arm, right arm, notch, base, outside right, below
    assert u.mask(xs, ys).tolist() == [True, True, False, True, False, False]
    # clockwise order fills the same cells
    assert np.array_equal(Polygon(CONCAVE[::-1]).mask(xs, ys), u.mask(xs, ys))


def test_polygon_even_odd_leaves_a_pentagram_centre_empty() -> None:
    ang = np.pi / 2 + 4 * np.pi * np.arange(5) / 5  # star order: every second vertex
    star = Polygon(np.column_stack((2 + np.cos(ang), 2 + np.sin(ang))))  # type: ignore[arg-type]
    assert not star.mask(2.0, 2.0)  # wound twice: even
    tip = (2.0, 2.0 + 0.9)  # inside the top spike: wound once
    assert star.mask(*tip)


def test_blob_is_deterministic_from_its_seed() -> None:
    a = rasterize([Blob((2.0, 2.0), 1.0, lobes=4, roughness=0.3, seed=5)], shape=SHAPE,
                  resolution=RES)
    b = rasterize([Blob((2.0, 2.0), 1.0, lobes=4, roughness=0.3, seed=5)], shape=SHAPE,
                  resolution=RES)
    c = rasterize([Blob((2.0, 2.0), 1.0, lobes=4, roughness=0.3, seed=6)], shape=SHAPE,
                  resolution=RES)
    assert np.array_equal(a.values, b.values)
    assert not np.array_equal(a.values, c.values)


def test_blob_radius_stays_within_its_roughness() -> None:
    b = Blob((0.0, 0.0), 2.0, lobes=7, roughness=0.4, seed=3)
    r = b.radius_at(np.linspace(0, 2 * np.pi, 5000))
    assert r.min() >= 2.0 * 0.6 - 1e-12 and r.max() <= 2.0 * 1.4 + 1e-12
    assert np.allclose(b.radius_at(np.array([0.1])), b.radius_at(np.array([0.1 + 2 * np.pi])))


def test_overlaps_keep_the_largest_weight() -> None:
    g = rasterize([Circle((1.0, 1.0), 0.5, weight=0.4), Circle((1.0, 1.0), 0.2, weight=0.9),
                   Box((1.0, 1.0), (0.2, 0.2), weight=0.1)], shape=(100, 100), resolution=0.02)
    assert g.values.max() == 0.9
    assert set(np.unique(g.values)) == {0.0, 0.4, 0.9}


def test_add_shapes_keeps_what_is_there_and_copies() -> None:
    base = OccupancyGrid(np.full((10, 10), 0.5), resolution=0.1)
    out = add_shapes(base, [Circle((0.5, 0.5), 0.2, weight=0.2), Circle((0.5, 0.5), 0.1)])
    assert out.values.min() == 0.5 and out.values.max() == 1.0
    assert base.values.max() == 0.5
    assert out.resolution == base.resolution and np.array_equal(out.origin, base.origin)


def test_footprint_matches_rasterize() -> None:
    obj = Polygon(CONCAVE)
    g = rasterize([obj], shape=(80, 90), resolution=0.05, origin=(0.2, 0.1))
    i, j = footprint(obj, shape=(80, 90), resolution=0.05, origin=(0.2, 0.1))
    assert np.array_equal(np.sort(i * 90 + j), np.flatnonzero(g.values.ravel()))


@settings(max_examples=30, deadline=None)
@given(cs=st.lists(st.tuples(st.floats(-1.0, 3.0), st.floats(-1.0, 3.0), st.floats(0.001, 0.3)),
                   min_size=1, max_size=6),
       points=st.booleans())
def test_add_shapes_names_exactly_the_shapes_that_mark_no_cell(
    cs: list[tuple[float, float, float]], points: bool
) -> None:
    """``unmarked`` reports, in order, the shapes whose footprint is empty (the scene loader
    refuses them), with one rasterisation: the grid painted is the one without the hook."""
    objs = [Circle((x, y), r) for x, y, r in cs]
    base = (OccupancyGrid.from_points(np.array([[0.3, 0.3]]), 0.1, origin=(0.0, 0.0),
                                      shape=(20, 20))
            if points else OccupancyGrid(np.zeros((20, 20)), 0.1))
    got: list[int] = []
    out = add_shapes(base, objs, unmarked=lambda k, s: got.append(k))
    want = [k for k, o in enumerate(objs)
            if not len(footprint(o, shape=(20, 20), resolution=0.1, origin=(0.0, 0.0))[0])]
    assert got == want
    plain = add_shapes(base, objs)
    assert np.array_equal(out.values, plain.values)
    assert np.array_equal(out.points, plain.points)


def test_shape_off_the_grid_paints_nothing() -> None:
    g = rasterize([Circle((50.0, 50.0), 1.0)], shape=(10, 10), resolution=0.1)
    assert not g.values.any()


@settings(max_examples=40, deadline=None)
@given(
    cx=st.floats(-0.5, 2.5), cy=st.floats(-0.5, 2.5), r=st.floats(0.01, 1.5),
    w=st.floats(0.5, 2.0), h=st.floats(0.05, 1.0), angle=st.floats(-4.0, 4.0),
)
def test_windowed_rasterisation_equals_brute_force(
    cx: float, cy: float, r: float, w: float, h: float, angle: float
) -> None:
    shape, res = (40, 50), 0.05
    xs = (np.arange(shape[1]) + 0.5) * res
    ys = (np.arange(shape[0]) + 0.5) * res
    for obj in (Circle((cx, cy), r), Box((cx, cy), (w, h), angle=angle),
                Blob((cx, cy), r, lobes=3, roughness=0.3, seed=1)):
        got = rasterize([obj], shape=shape, resolution=res).values > 0
        want = obj.mask(xs[None, :], ys[:, None])
        assert np.array_equal(got, want)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Circle((0.0, 0.0), 0.0), "Circle.radius"),
        (lambda: Circle((0.0, 0.0), -1.0), "Circle.radius"),
        (lambda: Circle((float("nan"), 0.0), 1.0), "Circle.center"),
        (lambda: Circle((0.0, 0.0), 1.0, weight=0.0), "Circle.weight"),
        (lambda: Box((0.0, 0.0), (0.0, 1.0)), "Box.size"),
        (lambda: Box((0.0, 0.0), (1.0, -2.0)), "Box.size"),
        (lambda: Box((0.0, float("nan")), (1.0, 1.0)), "Box.center"),
        (lambda: Box((0.0, 0.0), (1.0, 1.0), angle=float("inf")), "Box.angle"),
        (lambda: Polygon([(0.0, 0.0), (1.0, 0.0)]), "Polygon.vertices"),
        (lambda: Polygon([(0.0, 0.0), (1.0, float("nan")), (0.0, 1.0)]), "Polygon.vertices"),
        (lambda: Blob((0.0, 0.0), -0.5), "Blob.radius"),
        (lambda: Blob((0.0, 0.0), 1.0, roughness=1.0), "Blob.roughness"),
        (lambda: Blob((0.0, 0.0), 1.0, lobes=0), "Blob.lobes"),
        (lambda: Blob((0.0, 0.0), 1.0, seed=-1), "Blob.seed"),
        (lambda: Blob((float("nan"), 0.0), 1.0), "Blob.center"),
    ],
)
def test_invalid_shapes_raise_naming_shape_and_field(make: object, message: str) -> None:
    with pytest.raises(InputError, match=message.replace(".", r"\.")):
        make()  # type: ignore[operator]


def test_rasterize_rejects_a_non_shape() -> None:
    with pytest.raises(InputError, match="not a shape"):
        rasterize([(1.0, 2.0)], shape=(5, 5), resolution=0.1)  # type: ignore[list-item]


def test_rasterize_rejects_a_bad_resolution() -> None:
    with pytest.raises(InputError, match="resolution"):
        rasterize([], shape=(5, 5), resolution=0.0)


@pytest.mark.parametrize("radius", [1e308, 1.7e308])
def test_a_shape_far_larger_than_the_grid_paints_all_of_it(radius: float) -> None:
    # its bounds divided by the cell size overflow to an infinite index: no error, no
    # overflow warning, every cell painted (the fuzzer's seed 3133 found the traceback)
    import warnings

    grid = OccupancyGrid(np.zeros((50, 100)), 0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = add_shapes(grid, [Circle(center=(10.0, 5.2), radius=radius, weight=1.0)])
    assert np.all(out.values == 1.0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), res=st.sampled_from([0.1, 0.2]),
       margin=st.sampled_from([0.2, 0.3]))
def test_shapes_on_a_point_cloud_keep_the_points_and_are_checked_too(
        seed: int, res: float, margin: float) -> None:
    # a point-cloud grid with shapes painted on still measures to its exact points, and to
    # the painted cells: a path flagged safe keeps the margin from both (brute force here)
    import rvp_pymunk as rvp

    rng = np.random.default_rng(seed)
    pts = rng.uniform((2.0, 3.0), (8.0, 7.0), size=(int(rng.integers(5, 60)), 2))
    base = OccupancyGrid.from_points(pts, res, padding=2.0)
    circle = Circle(tuple(rng.uniform((3.0, 3.5), (7.0, 6.5))), float(rng.uniform(0.1, 0.5)))
    grid = add_shapes(base, [circle])
    assert grid.sensed == "points"
    i, j = footprint(circle, shape=base.shape, resolution=res, origin=base.origin)
    painted = base.origin + (np.column_stack((j, i)) + 0.5) * res
    known = {tuple(p) for p in np.round(grid.points, 9)}
    assert all(tuple(p) in known for p in np.round(pts, 9))
    assert all(tuple(p) in known for p in np.round(painted, 9))
    r = rvp.plan([[0.5, 5.0], [9.5, 5.0]], grid, rvp.Params(safety_margin=margin, seed=seed))
    t = np.linspace(0.0, 1.0, 20)[None, :, None]
    seg = (r.path[:-1, None, :] * (1 - t) + r.path[1:, None, :] * t).reshape(-1, 2)
    obstacles = np.vstack((pts, painted))
    d = np.sqrt(((seg[:, None, :] - obstacles[None]) ** 2).sum(axis=2)).min()
    if r.safe:
        assert d >= margin - 1e-9


def test_shapes_keep_a_conservative_grid_conservative() -> None:
    g = OccupancyGrid(np.zeros((10, 10)), resolution=0.5, cells="squares")
    out = add_shapes(g, [Circle((2.5, 2.5), 0.4)])
    assert out.cells == "squares" and out.sensed == "squares"
    assert float(out.clearance([[2.25, 3.5]])[0]) == pytest.approx(0.5)
