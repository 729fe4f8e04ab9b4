"""Tests of rvp_pymunk.baselines: free space, endpoints, honest safe flag, a disc, determinism."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest

from rvp_pymunk.baselines import BaselineResult, elastic_band, potential_field, unchanged
from rvp_pymunk.dataset import ScenarioConfig, generate
from rvp_pymunk.environment import OccupancyGrid
from rvp_pymunk.errors import InputError
from rvp_pymunk.geometry import point_to_polyline_distance
from rvp_pymunk.shapes import Circle, rasterize

PLANNERS = [unchanged, elastic_band, potential_field]
Planner = Callable[..., BaselineResult]
D_C = 0.3


def _hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    return float(max(point_to_polyline_distance(a, b).max(),
                     point_to_polyline_distance(b, a).max()))


def _dense_min_clearance(path: np.ndarray, obstacles: np.ndarray, spacing: float) -> float:
    """Independent check: brute-force distance from points every `spacing` along the path to
    every obstacle point (no KD-tree, no segment formula)."""
    pieces = []
    for a, b in itertools.pairwise(path):
        k = max(1, math.ceil(np.hypot(*(b - a)) / spacing))
        t = np.linspace(0.0, 1.0, k + 1)[:, None]
        pieces.append(a + t * (b - a))
    pts = np.concatenate(pieces)
    best = np.inf
    for i in range(0, len(pts), 512):
        d = pts[i : i + 512, None, :] - obstacles[None, :, :]
        best = min(best, float(np.sqrt((d**2).sum(axis=2)).min()))
    return best


@pytest.fixture(scope="module")
def cases() -> list[tuple[np.ndarray, OccupancyGrid, float]]:
    cfg = ScenarioConfig(map_size=(10.0, 10.0), clutter=(3, 8), path_length=(4.0, 9.0))
    return [(s.global_path, s.grid, s.safety_margin) for s in generate(8, seed=21, config=cfg)]


@pytest.fixture(scope="module")
def results(
    cases: list[tuple[np.ndarray, OccupancyGrid, float]],
) -> dict[str, list[BaselineResult]]:
    return {
        f.__name__: [f(p, g, safety_margin=d, max_iters=150) for p, g, d in cases]
        for f in PLANNERS
    }


# -- free space ---------------------------------------------------------------------------
def _far_grid() -> OccupancyGrid:
    # one obstacle, far (> rho0 = d_c + 2 res) from every path below
    return rasterize([Circle((9.5, 9.5), 0.2)], shape=(100, 100), resolution=0.1)


CURVE = np.column_stack((np.linspace(1, 6, 40), 3 + np.sin(np.linspace(0, 3, 40))))


@pytest.mark.parametrize("planner", [unchanged, potential_field])
@pytest.mark.parametrize("grid", [_far_grid(), OccupancyGrid(np.zeros((50, 50)), 0.2)])
def test_free_space_returns_the_global_path(planner: Planner, grid: OccupancyGrid) -> None:
    r = planner(CURVE, grid, safety_margin=D_C)
    assert r.safe and r.status == "safe"
    assert r.path.shape == CURVE.shape
    assert np.max(np.abs(r.path - CURVE)) <= 1e-9


def test_elastic_band_in_free_space_returns_a_straight_global_path() -> None:
    line = np.column_stack((np.linspace(1, 7, 25), np.linspace(2, 5, 25)))
    r = elastic_band(line, _far_grid(), safety_margin=D_C)
    assert r.safe
    assert _hausdorff(r.path, line) <= 1e-9


def test_elastic_band_with_no_obstacle_contracts_to_the_chord() -> None:
    r = elastic_band(CURVE, OccupancyGrid(np.zeros((50, 50)), 0.2), safety_margin=D_C)
    assert r.path.tolist() == [CURVE[0].tolist(), CURVE[-1].tolist()]


# -- endpoints, types, the safe flag --------------------------------------------------------
def test_endpoints_are_exact_and_paths_well_formed(
    cases: list[tuple[np.ndarray, OccupancyGrid, float]], results: dict[str, list[BaselineResult]]
) -> None:
    for name, rs in results.items():
        for (p, _, _), r in zip(cases, rs, strict=True):
            assert r.path.dtype == np.float64 and r.path.ndim == 2 and r.path.shape[1] == 2, name
            assert np.array_equal(r.path[0], p[0]) and np.array_equal(r.path[-1], p[-1]), name
            assert np.all(np.isfinite(r.path)), name
            assert not r.path.flags.writeable
            assert r.status in ("safe", "unsafe")
            assert r.safe == (r.status == "safe")
            assert 0 <= r.iterations <= 150


def test_safe_flag_agrees_with_an_independent_dense_check(
    cases: list[tuple[np.ndarray, OccupancyGrid, float]], results: dict[str, list[BaselineResult]]
) -> None:
    verdicts = set()
    for rs in results.values():
        for (_, g, d_c), r in zip(cases, rs, strict=True):
            spacing = g.resolution / 10
            m = _dense_min_clearance(r.path, g.points, spacing)
            # the samples are on the path: the true minimum is <= m, and >= m - spacing / 2
            if m < d_c:
                assert not r.safe
            elif m - spacing / 2 >= d_c:
                assert r.safe
            assert r.min_clearance <= m + 1e-9
            verdicts.add(r.safe)
    assert verdicts == {True, False}  # both outcomes occurred, so the check could fail


def test_deforming_baselines_beat_doing_nothing(results: dict[str, list[BaselineResult]]) -> None:
    base = sum(r.safe for r in results["unchanged"])
    for name in ("elastic_band", "potential_field"):
        assert sum(r.safe for r in results[name]) > base


# -- a single disc on the path --------------------------------------------------------------
DISC = rasterize([Circle((5.0, 3.0), 0.8)], shape=(60, 100), resolution=0.1)
LINE = np.array([[1.0, 3.0], [9.0, 3.0]])  # straight through the disc's centre


@pytest.mark.parametrize("seed", [0, 2])
def test_elastic_band_clears_a_disc_on_the_path(seed: int) -> None:
    assert not unchanged(LINE, DISC, safety_margin=D_C).safe
    r = elastic_band(LINE, DISC, safety_margin=D_C, seed=seed)
    assert r.safe and r.status == "safe"
    assert DISC.polyline_clearance(r.path) >= D_C
    assert r.iterations < 400  # converged, did not run out
    assert np.array_equal(r.path[[0, -1]], LINE)


def test_potential_field_clears_a_disc_on_the_path() -> None:
    r = potential_field(LINE, DISC, safety_margin=D_C)
    assert r.safe and DISC.polyline_clearance(r.path) >= D_C
    assert np.array_equal(r.path[[0, -1]], LINE)


def test_the_seed_picks_the_side_of_a_symmetric_obstacle() -> None:
    sides = {
        float(np.sign(np.mean(elastic_band(LINE, DISC, safety_margin=D_C, seed=s).path[:, 1])
                      - 3.0))
        for s in range(6)
    }
    assert sides == {-1.0, 1.0}


# -- determinism, invalid endpoints, input ----------------------------------------------------
@pytest.mark.parametrize("planner", PLANNERS)
def test_deterministic(
    planner: Planner, cases: list[tuple[np.ndarray, OccupancyGrid, float]]
) -> None:
    p, g, d = cases[1]
    a = planner(p, g, safety_margin=d, seed=3, max_iters=100)
    b = planner(p, g, safety_margin=d, seed=3, max_iters=100)
    assert a.path.tobytes() == b.path.tobytes()
    assert (a.safe, a.status, a.iterations, a.steps) == (b.safe, b.status, b.iterations, b.steps)


@pytest.mark.parametrize("planner", PLANNERS)
@pytest.mark.parametrize(("path", "status"), [
    (np.array([[5.0, 3.5], [9.0, 5.0]]), "invalid_start"),
    (np.array([[1.0, 5.0], [5.2, 3.0]]), "invalid_goal"),
])
def test_endpoint_inside_the_margin(planner: Planner, path: np.ndarray, status: str) -> None:
    r = planner(path, DISC, safety_margin=D_C)
    assert r.status == status and not r.safe
    assert np.array_equal(r.path[[0, -1]], path[[0, -1]])


@pytest.mark.parametrize("planner", PLANNERS)
def test_bad_margin_raises(planner: Planner) -> None:
    with pytest.raises(InputError, match="safety_margin"):
        planner(LINE, DISC, safety_margin=0.0)


@pytest.mark.parametrize("planner", PLANNERS)
def test_bad_max_iters_raises(planner: Planner) -> None:
    with pytest.raises(InputError, match="max_iters"):
        planner(LINE, DISC, safety_margin=D_C, max_iters=0)


def test_bad_path_raises() -> None:
    with pytest.raises(InputError, match="global_path"):
        elastic_band([[1.0, 2.0]], DISC, safety_margin=D_C)
