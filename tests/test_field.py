from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rvp_pymunk as rvp
from rvp_pymunk.core import field as field_mod
from rvp_pymunk.field import ObstacleField, brute_force_field, force_profile, kernel

KW = {"a1": 0.55, "a3": 0.3, "n": 1.0, "cutoff": 1.53}  # cutoff off the lattice distances


def _grid(seed: int, res: float) -> rvp.OccupancyGrid:
    rng = np.random.default_rng(seed)
    v = np.zeros((24, 31))
    v[rng.integers(0, 24, 25), rng.integers(0, 31, 25)] = rng.uniform(0.2, 1.0, 25)
    v[5:9, 10:17] = 1.0
    return rvp.OccupancyGrid(v, resolution=res, origin=(-1.0, 2.0))


@pytest.mark.parametrize("direct", [False, True], ids=["fft", "direct"])
@pytest.mark.parametrize("res", [0.05, 0.1, 0.25])
def test_field_matches_brute_force_sum_at_cell_centres(res: float, direct: bool,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    # both ways of convolving (FFT, one kernel per cell) give the oracle's field
    monkeypatch.setattr(field_mod, "direct_is_cheaper", lambda *a: direct)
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


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), cells=st.integers(1, 40), radius=st.integers(0, 12),
       res=st.sampled_from([0.05, 0.1, 0.25]), clearance=st.floats(0.01, 1.0))
def test_direct_sum_and_discs_agree_with_fft_and_distance_transform(
        seed: int, cells: int, radius: int, res: float, clearance: float) -> None:
    # the cheap path for sparse grids (a laser scan) is the same convolution to round-off,
    # and the same set of nodes far from every obstacle, exactly
    from scipy import ndimage
    from scipy.signal import fftconvolve

    rng = np.random.default_rng(seed)
    h, w = (int(v) for v in rng.integers(3, 60, 2))
    eps = np.zeros((h, w))
    idx = rng.choice(h * w, min(cells, h * w), replace=False)
    # weights of exactly 1 (a laser return's) and others take two branches of the sum
    eps.flat[idx] = np.where(rng.random(len(idx)) < 0.5, 1.0, rng.uniform(0.05, 2.0, len(idx)))
    eps = np.pad(eps, radius + 1)
    ker = rng.normal(size=(2 * radius + 1, 2 * radius + 1, 2))
    fx, fy = field_mod._direct_sum(eps, ker)
    for got, comp in ((fx, 0), (fy, 1)):
        want = fftconvolve(eps, ker[..., comp], mode="same")
        assert np.abs(got - want).max() <= 1e-12 * max(1.0, float(np.abs(want).max()))
    far = field_mod._far_by_discs(eps, res, clearance)
    edt = ndimage.distance_transform_edt(eps <= 0) * res >= clearance
    assert np.array_equal(far, edt)


def test_sparse_grid_is_summed_directly_and_dense_by_fft(monkeypatch: pytest.MonkeyPatch) -> None:
    # which way is taken follows the cost model: a few hundred cells (a laser scan) never
    # pay an FFT over the whole window, a full map does
    calls: list[str] = []
    real = field_mod.fftconvolve
    monkeypatch.setattr(field_mod, "fftconvolve",
                        lambda *a, **k: calls.append("fft") or real(*a, **k))
    sparse = np.zeros((300, 300))
    sparse[np.arange(0, 300, 2), 150] = 1.0  # 150 returns along a wall
    ObstacleField.compute(rvp.OccupancyGrid(sparse, 0.05), a1=0.6, a3=0.18, n=1.0, cutoff=1.66)
    assert calls == []
    dense = np.zeros((300, 300))
    dense[100:200, 100:200] = 1.0
    ObstacleField.compute(rvp.OccupancyGrid(dense, 0.05), a1=0.6, a3=0.18, n=1.0, cutoff=1.66)
    assert calls == ["fft", "fft"]


@pytest.mark.parametrize("n", [1, 7, field_mod.STACKED_POINTS])
def test_short_strings_sample_the_same_bits_in_one_call(n: int,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    # the one-call interpolation of the stacked field is an optimisation, not another field:
    # inside, across the edge and outside the padded grid it gives what two calls give
    f = ObstacleField.compute(_grid(4, 0.1), **KW)
    rng = np.random.default_rng(n)
    lo, hi = f.origin - 1.0, f.origin + np.array(f.fx.shape[::-1]) * f.res + 1.0
    pts = rng.uniform(lo, hi, size=(n, 2))
    one = f.sample(pts, 0.7)
    monkeypatch.setattr(field_mod, "STACKED_POINTS", 0)
    assert np.array_equal(one, f.sample(pts, 0.7))
    assert np.abs(one).max() > 0 or n == 1


def test_infinite_stiffness_clearance_leaves_no_node_in_the_bound() -> None:
    # no node is infinitely far from an obstacle cell: the bound is over no node (0), as the
    # distance transform's test gave; the disc test must not try to build an infinite disc
    f = ObstacleField.compute(_grid(5, 0.1), **KW, stiff_clearance=math.inf)
    assert f.stiffness == 0.0


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 120), h=st.integers(2, 40),
       w=st.integers(2, 40), stacked=st.booleans())
def test_the_fast_interpolation_is_map_coordinates_bit_for_bit(
        seed: int, n: int, h: int, w: int, stacked: bool) -> None:
    # the private fast path is taken (on this scipy) and gives map_coordinates' bits, inside,
    # on the edge and outside the grid, for both ranks the field samples
    from scipy import ndimage

    assert field_mod._BILINEAR is not field_mod._public_bilinear
    rng = np.random.default_rng(seed)
    shape = (2, h, w) if stacked else (h, w)
    values = rng.normal(size=shape)
    coords = rng.uniform(-3.0, max(h, w) + 2.0, size=(len(shape), n))
    if stacked:
        coords[0] = rng.integers(0, 2, n)
    want = ndimage.map_coordinates(values, coords, order=1, mode="constant", cval=0.0,
                                   prefilter=False)
    assert np.array_equal(field_mod._BILINEAR(values, coords), want)


@pytest.mark.parametrize("n", [5, 48, 49, 300])
def test_sample_is_the_same_with_the_public_interpolation(
        n: int, monkeypatch: pytest.MonkeyPatch) -> None:
    # both ways of sampling (one stacked call up to STACKED_POINTS, two above) give the same
    # bits through the fast path and through map_coordinates itself (the fallback)
    f = ObstacleField.compute(_grid(3, 0.1), **KW)
    pts = np.random.default_rng(n).uniform([-2.0, 1.0], [3.0, 6.0], size=(n, 2))
    fast = f.sample(pts, 1.7)
    monkeypatch.setattr(field_mod, "_BILINEAR", field_mod._public_bilinear)
    assert np.array_equal(fast, f.sample(pts, 1.7))


def test_the_public_interpolation_is_used_when_the_private_one_differs(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from scipy.ndimage import _nd_image

    def broken(*a: object) -> None:
        raise TypeError("changed signature")

    monkeypatch.setattr(_nd_image, "geometric_transform", broken)
    assert field_mod._fast_bilinear() is None

    monkeypatch.undo()
    assert field_mod._fast_bilinear() is not None
    # a routine that runs but does not give map_coordinates' bits is not used either
    monkeypatch.setattr(field_mod, "_public_bilinear", lambda v, c: np.zeros(c.shape[1:]) + 1.0)
    assert field_mod._fast_bilinear() is None


def test_the_fast_interpolation_leaves_other_inputs_to_map_coordinates() -> None:
    # a field of another dtype keeps map_coordinates' output, a rank mismatch its error
    from scipy import ndimage

    values = np.random.default_rng(3).normal(size=(6, 7)).astype(np.float32)
    coords = np.array([[0.5, 2.25, 5.0], [1.5, 3.0, 6.5]])
    want = ndimage.map_coordinates(values, coords, order=1, mode="constant", cval=0.0,
                                   prefilter=False)
    got = field_mod._BILINEAR(values, coords)
    assert got.dtype == want.dtype and np.array_equal(got, want)
    with pytest.raises(RuntimeError):
        field_mod._BILINEAR(np.zeros((2, 6, 7)), coords)
