"""The Frenet-lattice yardstick and the mean squared deviation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rvp_pymunk.bench.dataset import ScenarioConfig, scenario
from rvp_pymunk.bench.lattice import _dp, _Obstacles, _polyline_distance, lattice, mean_squared_deviation
from rvp_pymunk.core.environment import OccupancyGrid
from rvp_pymunk.core.geometry import densify, point_to_polyline_distance, resample
from rvp_pymunk.errors import InputError

RES = 0.2
D_C = 0.3


def brute_clearance(path: np.ndarray, grid: OccupancyGrid, spacing: float = 0.005) -> float:
    """Densified path against every obstacle cell centre, no KD-tree."""
    p = densify(np.asarray(path, dtype=float), spacing)
    i, j = np.nonzero(grid.values > 0)
    if len(i) == 0:
        return math.inf
    c = grid.origin + (np.column_stack((j, i)) + 0.5) * grid.resolution
    best = math.inf
    for k in range(0, len(p), 512):
        best = min(best, float(np.sqrt(((p[k : k + 512, None] - c[None]) ** 2).sum(-1)).min()))
    return best


def disc_grid(shape: tuple[int, int], centre: tuple[float, float], radius: float) -> OccupancyGrid:
    h, w = shape
    xs = (np.arange(w) + 0.5) * RES
    ys = (np.arange(h) + 0.5) * RES
    v = ((xs[None, :] - centre[0]) ** 2 + (ys[:, None] - centre[1]) ** 2 <= radius**2).astype(float)
    return OccupancyGrid(v, resolution=RES)


# -- the dynamic programme ------------------------------------------------------------------
@pytest.mark.parametrize("trial", range(40))
def test_dp_is_optimal_against_enumeration(trial: int) -> None:
    rng = np.random.default_rng(trial)
    n_st, n_off = int(rng.integers(2, 6)), int(rng.integers(1, 5))
    jump = int(rng.integers(0, 3))
    cost = rng.random((n_st, n_off)) * 3
    ok = rng.random((n_st, n_off)) < 0.8
    smooth = rng.random(n_st - 1) * 2 if trial % 2 else float(rng.random())
    edges = rng.random((n_st - 1, n_off, 2 * jump + 1)) < 0.85 if trial % 3 else None
    ecost = rng.random((n_st - 1, n_off, 2 * jump + 1)) if trial % 4 else None
    sm = np.broadcast_to(smooth, (n_st - 1,))
    best, arg = math.inf, None
    for seq in itertools.product(range(n_off), repeat=n_st):
        if not all(ok[k, i] for k, i in enumerate(seq)):
            continue
        total = sum(cost[k, i] for k, i in enumerate(seq))
        good = True
        for k in range(n_st - 1):
            i, j = seq[k], seq[k + 1]
            if abs(j - i) > jump or (edges is not None and not edges[k, j, i - j + jump]):
                good = False
                break
            total += sm[k] * (j - i) ** 2 + (0.0 if ecost is None else ecost[k, j, i - j + jump])
        if good and total < best - 1e-12:
            best, arg = total, seq
    got = _dp(cost, ok, jump, smooth, edges, ecost)
    if arg is None:
        assert got is None
        return
    assert got is not None
    idx, total = got
    assert total == pytest.approx(best, abs=1e-12)
    # the indices returned achieve the cost returned, within the constraints
    assert all(ok[k, i] for k, i in enumerate(idx))
    again = sum(cost[k, i] for k, i in enumerate(idx)) + sum(
        sm[k] * (idx[k + 1] - idx[k]) ** 2
        + (0.0 if ecost is None else ecost[k, idx[k + 1], idx[k] - idx[k + 1] + jump])
        for k in range(n_st - 1)
    )
    assert again == pytest.approx(total, abs=1e-12)
    assert np.all(np.abs(np.diff(idx)) <= jump)


def test_segments_clear_is_exact() -> None:
    rng = np.random.default_rng(5)
    v = (rng.random((30, 30)) < 0.05).astype(float)
    g = OccupancyGrid(v, resolution=RES)
    obs = _Obstacles(g)
    a = rng.random((3000, 2)) * 6
    b = a + rng.normal(scale=0.3, size=a.shape)
    ca, cb = obs.clearance(a), obs.clearance(b)
    got = obs.segments_clear(a, b, ca, cb, D_C)
    from rvp_pymunk.core.geometry import point_segment_distance

    truth = point_segment_distance(g.points[None], a[:, None], b[:, None]).min(axis=1) >= D_C
    assert np.array_equal(got, truth)
    assert 0 < truth.sum() < len(truth)  # the sample has both kinds


# -- the planner ----------------------------------------------------------------------------
def test_free_space_returns_the_global_path() -> None:
    g = disc_grid((50, 100), (10.0, 9.0), 0.5)  # far from the path
    gp = np.array([[1.0, 3.0], [6.0, 3.5], [12.0, 2.5], [19.0, 3.0]])
    r = lattice(gp, g, safety_margin=D_C)
    assert r.status == "safe" and r.safe
    assert np.array_equal(r.path, gp)
    assert mean_squared_deviation(r.path, gp) == pytest.approx(0.0, abs=1e-24)


def test_round_obstacle_detour_is_safe_and_tight() -> None:
    radius, cy = 0.8, 5.0
    g = disc_grid((50, 100), (10.0, cy), radius)
    gp = np.array([[1.0, cy], [19.0, cy]])
    r = lattice(gp, g, safety_margin=D_C)
    assert r.status == "safe" and r.safe
    clr = brute_clearance(r.path, g)
    assert clr >= D_C - 1e-9
    assert r.min_clearance == pytest.approx(clr, abs=0.005)
    assert clr <= D_C + RES  # it hugs the obstacle: not much more than needed
    # analytic minimum of the largest offset: pass the disc's extreme cells by d_c
    top = float(np.abs(g.points[:, 1] - cy).max())
    need = top + D_C
    off = float(np.abs(r.path[:, 1] - cy).max())
    assert need - 1e-9 <= off <= need + RES
    assert off <= radius + D_C + RES
    # one side only
    side = np.sign(r.path[:, 1] - cy)
    assert len(set(side[side != 0].tolist())) == 1
    assert mean_squared_deviation(r.path, gp) > 0


def test_mirrored_scene_gives_mirrored_path() -> None:
    shape = (50, 100)
    cy = shape[0] * RES / 2  # the grid's centre line
    g = disc_grid(shape, (10.0, cy + 0.3), 0.7)  # off-centre: a unique optimum below
    m = OccupancyGrid(g.values[::-1], resolution=RES)
    gp = np.array([[1.0, cy], [19.0, cy]])
    a = lattice(gp, g, safety_margin=D_C)
    b = lattice(gp, m, safety_margin=D_C)
    assert a.safe and b.safe
    assert np.all(a.path[:, 1] <= cy + 1e-9)  # goes round the short side
    mirrored = a.path * [1.0, -1.0] + [0.0, 2 * cy]
    assert mirrored.shape == b.path.shape
    np.testing.assert_allclose(b.path, mirrored, atol=1e-9)


def test_symmetric_obstacle_tie_is_broken_by_the_seed() -> None:
    shape = (50, 100)
    cy = shape[0] * RES / 2
    g = disc_grid(shape, (10.0, cy), 0.7)
    gp = np.array([[1.0, cy], [19.0, cy]])
    sides = set()
    for seed in range(6):
        r = lattice(gp, g, safety_margin=D_C, seed=seed)
        assert r.safe
        assert r.path.tolist() == lattice(gp, g, safety_margin=D_C, seed=seed).path.tolist()
        sides.add(float(np.sign(r.path[np.argmax(np.abs(r.path[:, 1] - cy)), 1] - cy)))
    assert sides == {-1.0, 1.0}


def test_curved_path_endpoints_exact_and_safe() -> None:
    t = np.linspace(0, np.pi, 40)
    gp = np.column_stack((10 + 7 * np.cos(t[::-1]), 2 + 6 * np.sin(t[::-1])))
    g = disc_grid((60, 100), (10.0, 8.0), 0.9)  # on the top of the arc
    r = lattice(gp, g, safety_margin=D_C)
    assert r.status == "safe" and r.safe
    assert r.path[0].tolist() == gp[0].tolist() and r.path[-1].tolist() == gp[-1].tolist()
    assert brute_clearance(r.path, g) >= D_C - 1e-9
    assert r.path.dtype == np.float64 and r.path.shape[1] == 2
    assert not r.path.flags.writeable


def test_dataset_paths_are_exactly_safe() -> None:
    cfg = ScenarioConfig(map_size=(10.0, 10.0), clutter=(4, 10), path_length=(5.0, 9.0))
    n_safe = 0
    for i in range(8):
        s = scenario(i, 3, cfg)
        r = lattice(s.global_path, s.grid, safety_margin=s.safety_margin, seed=s.seed)
        assert r.path[0].tolist() == s.global_path[0].tolist()
        assert r.path[-1].tolist() == s.global_path[-1].tolist()
        clr = brute_clearance(r.path, s.grid, 0.01)
        # the safe flag never lies (the exact check), and agrees with a dense oracle
        assert r.safe == (r.min_clearance >= s.safety_margin)
        if r.safe:
            n_safe += 1
            assert clr >= s.safety_margin - 1e-9
        else:
            assert r.status == "unsafe"
    assert n_safe >= 6


def test_blocked_corridor_is_unsafe() -> None:
    v = np.zeros((30, 60))
    v[:, 29:31] = 1  # a wall across the whole map
    g = OccupancyGrid(v, resolution=RES)
    gp = np.array([[1.0, 3.0], [11.0, 3.0]])
    r = lattice(gp, g, safety_margin=D_C)
    assert r.status == "unsafe" and not r.safe
    assert np.array_equal(r.path, gp)
    # outside the grid nothing is sensed: allowed there, it walks round the wall's end
    r2 = lattice(gp, g, safety_margin=D_C, within_grid=False)
    assert r2.safe and (r2.path[:, 1].min() < 0.0 or r2.path[:, 1].max() > 6.0)


def test_invalid_endpoints() -> None:
    g = disc_grid((50, 100), (10.0, 5.0), 0.5)
    r = lattice([[10.0, 5.2], [19.0, 5.0]], g, safety_margin=D_C)
    assert r.status == "invalid_start" and not r.safe
    # the top cell centre of the disc is at y = 5.3: 0.2 from the goal
    r = lattice([[1.0, 5.0], [10.0, 5.5]], g, safety_margin=D_C)
    assert r.status == "invalid_goal" and not r.safe
    assert r.path.tolist() == [[1.0, 5.0], [10.0, 5.5]]


def test_bad_input() -> None:
    g = disc_grid((10, 10), (1.0, 1.0), 0.3)
    with pytest.raises(InputError):
        lattice([[0.0, 0.0]], g, safety_margin=D_C)
    with pytest.raises(InputError):
        lattice([[0.0, 0.0], [1.0, 0.0]], g, safety_margin=0.0)
    with pytest.raises(InputError):
        lattice([[0.0, 0.0], [1.0, 0.0]], np.zeros((3, 3)), safety_margin=D_C)  # type: ignore[arg-type]
    with pytest.raises(InputError):
        lattice([[0.0, 0.0], [1.0, 0.0]], g, safety_margin=D_C, seed=-1)


# -- the deviation measure -----------------------------------------------------------------
def test_msd_by_hand() -> None:
    assert mean_squared_deviation([[0, 1], [2, 1]], [[0, 0], [2, 0]]) == pytest.approx(1.0)
    # a tent of height 1 over [0, 2]: e(s) = s / sqrt 2 on the first leg, mean of e^2 is 1/3
    tent = [[0, 0], [1, 1], [2, 0]]
    assert mean_squared_deviation(tent, [[0, 0], [2, 0]], 0.01) == pytest.approx(1 / 3, rel=1e-4)
    # by hand with 3 points (spacing the half length): e = 0, 1, 0, trapezoid weights
    # 1/2, 1, 1/2 over n - 1 = 2: (0 + 1 + 0) / 2
    assert mean_squared_deviation(tent, [[0, 0], [2, 0]], math.sqrt(2)) == pytest.approx(0.5)
    # the distance is to the polyline, not to its vertices
    assert mean_squared_deviation([[5, 2], [6, 2]], [[0, 0], [10, 0]]) == pytest.approx(4.0)


def test_msd_does_not_depend_on_the_sampling() -> None:
    t = np.linspace(0, 2 * np.pi, 30)
    path = np.column_stack((t, np.sin(t)))
    gp = np.array([[0.0, 0.0], [3.0, 0.5], [6.3, 0.0]])
    ref = mean_squared_deviation(path, gp)
    for spacing in (0.5, 0.13, 0.02):
        assert mean_squared_deviation(densify(path, spacing), gp) == pytest.approx(ref, rel=1e-9)
    # resampled evenly at other counts: the same curve up to the chords, close values
    for n in (200, 1000):
        assert mean_squared_deviation(resample(densify(path, 0.001), n), gp) == pytest.approx(ref, rel=2e-3)
    # unlike the vertex sum, which grows with the number of vertices
    assert ref > 0


def test_polyline_distance_is_exact() -> None:
    rng = np.random.default_rng(2)
    poly = np.cumsum(rng.normal(size=(60, 2)), axis=0)
    pts = rng.normal(size=(500, 2)) * 5 + poly.mean(axis=0)
    np.testing.assert_allclose(_polyline_distance(pts, poly), point_to_polyline_distance(pts, poly),
                               rtol=0, atol=1e-12)
