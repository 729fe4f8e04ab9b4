"""The simulated laser against analytic oracles written here."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from rvp_pymunk import OccupancyGrid
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.laser import Scan
from rvp_pymunk.io.moving import MovingCircle
from rvp_pymunk.online.lidar import LaserModel, cast_grid

RES = 0.1


def _grid_with_box(i0: int, i1: int, j0: int, j1: int, shape: tuple[int, int] = (60, 60)
                   ) -> OccupancyGrid:
    v = np.zeros(shape)
    v[i0:i1, j0:j1] = 1.0
    return OccupancyGrid(v, RES)


def test_square_in_front_gives_the_distance_to_its_face() -> None:
    # cells columns 40..44, rows 25..34: the face x = 4.0, y in [2.5, 3.5]
    g = _grid_with_box(25, 35, 40, 45)
    pose = np.array([1.03, 3.01, 0.0])
    s = LaserModel(beams=721, max_range=20.0).scan(g, pose)
    a = s.angles
    # oracle: the beam meets the plane x = 4.0 at y = 3.01 + tan(a) (4.0 - 1.03)
    with np.errstate(divide="ignore", invalid="ignore"):
        y_face = pose[1] + np.tan(a) * (4.0 - pose[0])
    front = (np.cos(a) > 0) & (y_face > 2.5 + 1e-9) & (y_face < 3.5 - 1e-9)
    assert front.sum() > 20
    expect = (4.0 - pose[0]) / np.cos(a[front])
    np.testing.assert_allclose(s.ranges[front], expect, rtol=0, atol=1e-12)
    # every other beam sees nothing (no other obstacle in the grid)
    miss = (np.cos(a) <= 0) | (y_face < 2.5 - 1e-6) | (y_face > 3.5 + 1e-6)
    assert np.all(np.isinf(s.ranges[miss]))


def test_a_box_hides_a_circle_behind_it() -> None:
    g = _grid_with_box(25, 35, 40, 42)  # x in [4.0, 4.2], y in [2.5, 3.5]
    person = MovingCircle(0.3, start=(5.0, 3.0), velocity=(0.0, 0.0))
    s = LaserModel(beams=3600, max_range=20.0).scan(g, (1.0, 3.0, 0.0), [person])
    a, r = s.angles, s.ranges
    hits_box = (np.cos(a) > 0) & (np.abs(3.0 * np.tan(a)) < 0.5 - 1e-9)
    np.testing.assert_allclose(r[hits_box], 3.0 / np.cos(a[hits_box]), atol=1e-12)
    # the circle subtends asin(0.3 / 4) < atan(0.5 / 3): wholly behind the box
    assert math.asin(0.3 / 4.0) < math.atan(0.5 / 3.0)
    assert not np.any(np.abs(r - 3.7) < 0.05)
    # without the box the circle is seen at 4.0 - 0.3 on the axis
    s2 = LaserModel(beams=3600, max_range=20.0).scan(OccupancyGrid(np.zeros((60, 60)), RES),
                                                       (1.0, 3.0, 0.0), [person])
    k = int(np.argmin(np.abs(s2.angles)))
    assert abs(s2.angles[k]) < 1e-12
    assert s2.ranges[k] == pytest.approx(3.7, abs=1e-12)


def test_beams_that_miss_are_inf_and_max_range_is_no_return() -> None:
    g = _grid_with_box(25, 35, 40, 45)
    s = LaserModel(beams=8, max_range=2.0).scan(g, (1.0, 3.0, 0.0))  # face at 3.0 m
    assert np.all(np.isinf(s.ranges))
    assert len(s.points()) == 0
    s = LaserModel(beams=8, max_range=3.5).scan(g, (1.0, 3.0, 0.0))
    assert np.isfinite(s.ranges).sum() == 1


@pytest.mark.parametrize(("beams", "fov"), [(360, 2 * math.pi), (181, math.pi), (1, 1.0)])
def test_beam_count_and_angles(beams: int, fov: float) -> None:
    m = LaserModel(beams=beams, fov=fov)
    s = m.scan(OccupancyGrid(np.zeros((10, 10)), RES), (0.5, 0.5, 0.7))
    assert isinstance(s, Scan) and len(s.ranges) == beams
    if fov == 2 * math.pi:
        np.testing.assert_allclose(s.angles, -math.pi + np.arange(beams) * 2 * math.pi / beams)
    elif beams > 1:
        assert s.angles[0] == pytest.approx(-fov / 2) and s.angles[-1] == pytest.approx(fov / 2)
    else:
        assert s.angles.tolist() == [0.0]


def test_heading_rotates_the_beams() -> None:
    g = _grid_with_box(25, 35, 40, 45)  # face x = 4.0 ahead on the axis y = 3
    m = LaserModel(beams=4, max_range=10.0)
    s0 = m.scan(g, (1.0, 3.0, 0.0))                  # beam 2 (angle 0) points at it
    s1 = m.scan(g, (1.0, 3.0, math.pi / 2))          # beam 1 (-pi/2) points at it now
    assert s0.ranges[2] == pytest.approx(3.0) and np.isinf(s0.ranges[1])
    assert s1.ranges[1] == pytest.approx(3.0) and np.isinf(s1.ranges[2])
    np.testing.assert_allclose(s1.points(), [[4.0, 3.0]], atol=1e-12)


def test_moving_circle_range_follows_ray_circle() -> None:
    empty = OccupancyGrid(np.zeros((100, 100)), RES)
    person = MovingCircle(0.3, start=(6.0, 1.0), velocity=(0.0, 1.0))  # crosses y = 3 at t=2
    m = LaserModel(beams=720, max_range=20.0)
    k = int(np.argmin(np.abs(m.angles)))                               # the beam along +x
    for t in (1.0, 1.8, 2.0, 2.25, 3.5):
        c = person.position(t)
        off = abs(c[1] - 3.0)
        r = m.scan(empty, (1.0, 3.0, 0.0), [person], t=t).ranges[k]
        if off < 0.3:  # oracle: x of the near intersection of y = 3 with the circle
            assert r == pytest.approx(c[0] - math.sqrt(0.09 - off**2) - 1.0, abs=1e-12)
        else:
            assert np.isinf(r)


def test_points_lie_on_occupied_square_boundaries() -> None:
    rng = np.random.default_rng(3)
    v = (rng.random((80, 80)) < 0.05).astype(float)
    v[38:42, 38:42] = 0.0
    g = OccupancyGrid(v, RES, origin=(-1.0, 2.0))
    s = LaserModel(beams=500, max_range=50.0).scan(g, (3.01, 6.02, 0.3))
    pts = s.points()
    assert len(pts) > 400
    i, j = np.nonzero(v > 0)
    lo = np.column_stack((-1.0 + j * RES, 2.0 + i * RES))
    hi = lo + RES
    # distance of each point to each occupied square (0 inside or on it)
    dx = np.maximum(np.maximum(lo[None, :, 0] - pts[:, None, 0], pts[:, None, 0] - hi[None, :, 0]), 0)
    dy = np.maximum(np.maximum(lo[None, :, 1] - pts[:, None, 1], pts[:, None, 1] - hi[None, :, 1]), 0)
    near = np.hypot(dx, dy).min(axis=1)
    assert near.max() < 1e-9
    # and on an edge, not inside: the point is within 1e-9 of a grid line
    fx = np.abs((pts[:, 0] + 1.0) / RES - np.round((pts[:, 0] + 1.0) / RES)) * RES
    fy = np.abs((pts[:, 1] - 2.0) / RES - np.round((pts[:, 1] - 2.0) / RES)) * RES
    assert np.minimum(fx, fy).max() < 1e-9
    # the segment from the laser to each point crosses no occupied square (first hit)
    for p in pts[::25]:
        sample = np.linspace(s.pose[:2], p, 400)[:-2]
        jj = np.floor((sample[:, 0] + 1.0) / RES).astype(int)
        ii = np.floor((sample[:, 1] - 2.0) / RES).astype(int)
        ok = (ii >= 0) & (ii < 80) & (jj >= 0) & (jj < 80)
        assert not np.any(v[ii[ok], jj[ok]] > 0)


def test_laser_inside_an_obstacle_has_no_returns() -> None:
    g = _grid_with_box(0, 60, 0, 60)
    s = LaserModel(beams=16).scan(g, (3.0, 3.0, 0.0))
    assert np.all(s.ranges == 0) and len(s.points()) == 0


def test_noise_is_seeded() -> None:
    g = _grid_with_box(25, 35, 40, 45)
    a = LaserModel(beams=90, noise=0.01, seed=5).scan(g, (1.0, 3.0, 0.0)).ranges
    b = LaserModel(beams=90, noise=0.01, seed=5).scan(g, (1.0, 3.0, 0.0)).ranges
    c = LaserModel(beams=90, noise=0.01, seed=6).scan(g, (1.0, 3.0, 0.0)).ranges
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[np.isfinite(a)], c[np.isfinite(c)])


@pytest.mark.parametrize("kw", [{"beams": 0}, {"fov": 0.0}, {"fov": 7.0}, {"max_range": -1.0},
                                {"noise": -0.1}, {"range_min": 9.0}])
def test_bad_models_are_refused(kw: dict[str, float]) -> None:
    with pytest.raises(InputError):
        LaserModel(**kw)  # type: ignore[arg-type]


def test_cast_grid_agrees_with_a_fine_march() -> None:
    rng = np.random.default_rng(11)
    occ = rng.random((50, 70)) < 0.03
    occ[20:30, 30:40] = False
    a = rng.uniform(-math.pi, math.pi, 200)
    xy = (3.47, 2.51)
    r = cast_grid(occ, RES, (0.0, 0.0), xy, a, 100.0)
    step = 1e-4
    s = np.arange(0, 9.0, step)
    for k in range(0, 200, 10):
        px, py = xy[0] + s * math.cos(a[k]), xy[1] + s * math.sin(a[k])
        j, i = np.floor(px / RES).astype(int), np.floor(py / RES).astype(int)
        ok = (i >= 0) & (i < 50) & (j >= 0) & (j < 70)
        hit = np.flatnonzero(ok & occ[np.where(ok, i, 0), np.where(ok, j, 0)])
        march = s[hit[0]] if len(hit) else math.inf
        if math.isinf(march):
            assert math.isinf(r[k]) or r[k] > 8.99
        else:
            assert r[k] <= march + 1e-12 and march - r[k] < 2 * step


def test_speed_of_a_360_beam_scan_on_400x400(record_property: object) -> None:
    rng = np.random.default_rng(0)
    v = (rng.random((400, 400)) < 0.02).astype(float)
    g = OccupancyGrid(v, 0.05)
    m = LaserModel(beams=360, max_range=8.0)
    m.scan(g, (10.0, 10.0, 0.0))
    t0 = time.perf_counter()
    for _ in range(20):
        s = m.scan(g, (10.01, 10.02, 0.1))
    ms = (time.perf_counter() - t0) / 20 * 1e3
    print(f"360-beam scan on 400x400: {ms:.2f} ms")  # reported, not asserted
    assert np.isfinite(s.ranges).sum() > 300
