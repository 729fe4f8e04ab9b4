from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rvp_pymunk as rvp
from rvp_pymunk.field import ObstacleField, brute_force_field, force_profile, kernel

KW = {"a1": 0.55, "a3": 0.3, "n": 1.0, "cutoff": 1.53}  # cutoff off the lattice distances


def _grid(seed: int, res: float) -> rvp.OccupancyGrid:
    rng = np.random.default_rng(seed)
    v = np.zeros((24, 31))
    v[rng.integers(0, 24, 25), rng.integers(0, 31, 25)] = rng.uniform(0.2, 1.0, 25)
    v[5:9, 10:17] = 1.0
    return rvp.OccupancyGrid(v, resolution=res, origin=(-1.0, 2.0))


@pytest.mark.parametrize("res", [0.05, 0.1, 0.25])
def test_fft_field_matches_brute_force_sum_at_cell_centres(res: float) -> None:
    grid = _grid(1, res)
    kw = {k: v * (res / 0.1) if k != "n" else v for k, v in KW.items()}
    f = ObstacleField.compute(grid, **kw)
    xs, ys = grid.cell_centres()
    pts = np.array([(x, y) for y in ys for x in xs])
    oracle = brute_force_field(grid, pts, a2=1.0, **kw)
    np.testing.assert_allclose(f.at_nodes(grid).reshape(-1, 2), oracle,
                               atol=1e-9 * np.abs(oracle).max())


def test_field_is_linear_in_gain_and_weight() -> None:
    grid = _grid(2, 0.1)
    pts = np.array([[0.3, 2.9], [1.1, 3.3], [2.0, 4.0]])
    f1 = brute_force_field(grid, pts, a2=1.0, **KW)
    f3 = brute_force_field(grid, pts, a2=3.0, **KW)
    np.testing.assert_allclose(f3, 3 * f1)
    # linear in the weights up to c_max (the grid's weights are in [0, 1]) ...
    g2 = rvp.OccupancyGrid(0.5 * grid.values, grid.resolution, grid.origin)
    np.testing.assert_allclose(brute_force_field(g2, pts, a2=1.0, **KW), 0.5 * f1)
    # ... and saturated beyond: a weight of 1e6 pushes as hard as one of c_max
    from rvp_pymunk.core.environment import C_MAX
    heavy = rvp.OccupancyGrid((grid.values > 0) * 1e6, grid.resolution, grid.origin)
    unit = rvp.OccupancyGrid((grid.values > 0) * C_MAX, grid.resolution, grid.origin)
    np.testing.assert_allclose(brute_force_field(heavy, pts, a2=1.0, **KW),
                               brute_force_field(unit, pts, a2=1.0, **KW))
    fh = ObstacleField.compute(heavy, **KW).sample(pts)
    np.testing.assert_allclose(fh, ObstacleField.compute(unit, **KW).sample(pts))


def test_single_cell_pushes_away_radially_and_decays() -> None:
    v = np.zeros((41, 41))
    v[20, 20] = 1.0
    grid = rvp.OccupancyGrid(v, 0.1, origin=(-2.05, -2.05))  # the cell centre is (0, 0)
    f = ObstacleField.compute(grid, a1=0.4, a3=0.2, n=1.0, cutoff=1.5)
    r = np.linspace(0.1, 1.4, 14)
    for ang in (0.0, 0.7, 2.0):
        p = np.column_stack((r * np.cos(ang), r * np.sin(ang)))
        force = f.sample(p)
        radial = (force * p).sum(axis=1) / r
        tangential = force[:, 0] * p[:, 1] - force[:, 1] * p[:, 0]
        assert np.all(radial > 0)  # repulsive: from the sensed point to the mass
        assert np.all(np.diff(radial) < 0)  # weaker further out
        assert np.abs(tangential).max() < 0.05 * radial.max()


def test_profile_matches_the_paper_formula() -> None:
    r = np.array([0.2, 0.5, 1.0, 2.0])
    f = force_profile(r, a1=0.5, a2=2.0, a3=0.4, n=2.0)
    expect = 2.0 * np.where(r <= 0.5, 1.0, np.exp(-(r - 0.5) / 0.4)) / r**2
    np.testing.assert_allclose(f, expect)


def test_no_force_beyond_padding_and_in_free_space() -> None:
    grid = _grid(3, 0.1)
    f = ObstacleField.compute(grid, **KW)
    far = np.array([[100.0, 100.0], [-50.0, 3.0]])
    assert np.all(f.sample(far) == 0.0)
    empty = rvp.OccupancyGrid(np.zeros((10, 10)), 0.1)
    fe = ObstacleField.compute(empty, **KW)
    assert np.all(fe.sample(np.array([[0.5, 0.5]])) == 0.0) and fe.stiffness == 0.0


@settings(max_examples=30, deadline=None)
@given(st.floats(-3, 3), st.floats(-3, 3))
def test_kernel_is_odd_and_clamped(dx: float, dy: float) -> None:
    off = np.array([[dx, dy], [-dx, -dy]])
    k = kernel(off, res=0.1, a1=0.5, a2=1.0, a3=0.3, n=1.0, cutoff=2.0)
    np.testing.assert_allclose(k[0], -k[1], atol=1e-12)
    # the clamp at res/2 bounds the magnitude: a2 * res^2 / (res/2)^(n+1)
    assert np.hypot(*k[0]) <= 1.0 * 0.1**2 / 0.05**2 + 1e-9
