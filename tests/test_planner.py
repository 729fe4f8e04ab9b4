from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import box_grid, dense_clearance
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvp_pymunk as rvp
from rvp_pymunk.geometry import arc_length, point_to_polyline_distance


def _curve(n: int = 200) -> np.ndarray:
    t = np.linspace(0, 1, n)
    return np.column_stack((1 + 16 * t, 5 + 2 * np.sin(2 * np.pi * t)))


@pytest.mark.parametrize("res", [0.05, 0.1, 0.2, 0.5])
def test_free_space_is_an_equilibrium_at_every_resolution(res: float) -> None:
    grid = rvp.OccupancyGrid(np.zeros((int(10 / res), int(20 / res))), resolution=res)
    path = _curve()
    r = rvp.reshape(path, grid, rvp.Params(safety_margin=max(0.3, 1.5 * res)))
    masses = r.history[0].masses
    # the masses did not move: they are still on the global path
    assert point_to_polyline_distance(masses, path).max() < 1e-9
    # and the output is on the global path to a small fraction of a cell
    assert point_to_polyline_distance(r.path, path).max() < 0.05 * res
    assert r.safe and r.status is rvp.Status.SAFE


def test_far_obstacles_leave_the_path_alone() -> None:
    grid = box_grid((60, 100), 0.2, [(2.0, 4.0, 10.0, 11.5), (14.0, 18.0, 0.2, 0.6)])
    path = _curve()
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    assert r.iterations == 0 and r.steps == 0
    assert point_to_polyline_distance(r.path, path).max() < 1e-9


def test_output_is_evenly_spaced_with_exact_endpoints(one_box) -> None:  # type: ignore[no-untyped-def]
    path, grid = one_box
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    gaps = np.hypot(*np.diff(r.path, axis=0).T)
    assert gaps.max() / gaps.min() < 1.05
    assert np.array_equal(r.path[0], path[0]) and np.array_equal(r.path[-1], path[-1])
    assert r.path.dtype == np.float64 and r.path.shape[1] == 2
    assert len(r.curvature) == len(r.path)
    assert not r.path.flags.writeable


def test_obstacle_on_the_path_is_avoided_and_deviation_reported(one_box) -> None:  # type: ignore[no-untyped-def]
    path, grid = one_box
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    assert r.safe and r.status is rvp.Status.SAFE
    assert dense_clearance(r.path, grid, 0.01) >= 0.3 - 1e-9
    e = point_to_polyline_distance(r.path, path)
    assert r.deviation == pytest.approx(float(np.sum(e**2)))
    assert r.min_clearance == pytest.approx(dense_clearance(r.path, grid, 0.002), abs=2e-3)


def test_symmetric_scene_gives_a_mirror_symmetric_path() -> None:
    # box centred on x = 10, below the path: the scene is symmetric under x -> 20 - x
    grid = box_grid((50, 100), 0.2, [(9.0, 11.0, 3.0, 4.7)])
    path = np.column_stack((np.linspace(1, 19, 91), np.full(91, 5.0)))
    # settle tightly: the steady-state test a_t bounds how far from equilibrium a pass stops
    r = rvp.reshape(path, grid, rvp.Params(safety_margin=0.3, accel_tol=1e-6, max_steps=6000))
    m = r.history[0].masses
    mirrored = np.column_stack((20.0 - m[::-1, 0], m[::-1, 1]))
    assert np.abs(m - mirrored).max() < 1e-3 * grid.resolution
    assert m[:, 1].max() > 5.05  # it was pushed up, away from the box


def test_point_deep_inside_an_obstacle_gets_out() -> None:
    # a 3 m block with the path right through its middle
    grid = box_grid((60, 120), 0.2, [(10.0, 13.0, 4.5, 7.5)])
    path = np.array([[1.0, 6.0], [23.0, 6.0]])
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    assert r.safe
    assert dense_clearance(r.path, grid, 0.01) >= 0.3 - 1e-9


def test_a_case_that_needs_several_iterations_ends_safe() -> None:
    grid = box_grid((50, 100), 0.2, [(8.0, 12.0, 3.5, 6.5)])
    path = np.array([[1.0, 5.0], [19.0, 5.0]])
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, rescue=False))
    assert r.iterations > 1
    assert r.safe and not r.rescued
    assert r.history[0].check.collides  # the first pass alone was not enough


def test_same_seed_same_bits_and_across_processes(one_box) -> None:  # type: ignore[no-untyped-def]
    path, grid = one_box
    a = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, seed=7))
    b = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, seed=7))
    assert a.path.tobytes() == b.path.tobytes()
    code = (
        "import numpy as np, rvp_pymunk as rvp, sys\n"
        "v=np.zeros((50,100)); xs=(np.arange(100)+.5)*.2; ys=(np.arange(50)+.5)*.2\n"
        "v[np.ix_((ys>=4.0)&(ys<=5.6),(xs>=9.0)&(xs<=11.0))]=1\n"
        "r=rvp.plan([[1.0,5.0],[19.0,5.0]], rvp.OccupancyGrid(v,0.2), rvp.Params(safety_margin=.3, seed=7))\n"
        "sys.stdout.write(r.path.tobytes().hex())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == a.path.tobytes().hex()


def test_invalid_start_and_goal_return_the_input_path() -> None:
    grid = box_grid((50, 100), 0.2, [(0.6, 1.4, 4.6, 5.4), (18.6, 19.4, 0.0, 1.0)])
    r = rvp.plan([[1.0, 5.0], [19.0, 5.0]], grid, rvp.Params(safety_margin=0.3))
    assert r.status is rvp.Status.INVALID_START and not r.safe
    assert point_to_polyline_distance(r.path, np.array([[1.0, 5.0], [19.0, 5.0]])).max() < 1e-9
    r = rvp.plan([[10.0, 5.0], [19.0, 1.0]], grid, rvp.Params(safety_margin=0.3))
    assert r.status is rvp.Status.INVALID_GOAL and not r.safe
    assert str(r.status) == "invalid_goal"


def test_a_huge_time_step_never_returns_a_non_finite_path(one_box) -> None:  # type: ignore[no-untyped-def]
    path, grid = one_box
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, dt=50.0, rescue=False, max_iters=2))
    assert np.all(np.isfinite(r.path))
    # dt=50 flings the string ~20 km out: that absurd detour was once called safe (issue 12)
    assert any(h.outcome == "diverged" for h in r.history) or r.safe or (
        r.status is rvp.Status.DETOUR_TOO_LONG)
    long = float(np.hypot(*np.diff(r.path, axis=0).T).sum()) > 3.0 * (18.0 + 0.6)
    assert r.safe == (not long and dense_clearance(r.path, grid, 0.01) >= 0.3)
    # no pass starts from an absurd detour (a string 20 km long took seconds to build and
    # free): Algorithm 2 stops at the first one
    assert not long or len(r.history) == 1


def test_observer_sees_every_step_and_costs_nothing_when_absent(one_box) -> None:  # type: ignore[no-untyped-def]
    path, grid = one_box
    frames: list[rvp.Frame] = []
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3), observer=frames.append)
    assert len(frames) == r.steps
    assert all(np.array_equal(f.positions[0], path[0]) for f in frames)
    plain = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    assert plain.path.tobytes() == r.path.tobytes()


def test_callback_injection_gives_the_same_plan(one_box) -> None:  # type: ignore[no-untyped-def]
    path, grid = one_box
    a = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    b = rvp.plan(path, grid, rvp.Params(safety_margin=0.3), injection="callback")
    assert a.path.tobytes() == b.path.tobytes() and a.steps == b.steps


def test_points_outside_the_grid_see_no_obstacles() -> None:
    grid = box_grid((20, 20), 0.2, [(1.0, 3.0, 1.0, 3.0)])
    path = np.array([[10.0, 10.0], [20.0, 10.0]])  # far outside the 4 m x 4 m grid
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    assert r.safe and r.iterations == 0


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ([[1.0, 1.0]], "at least 2"),
        ([[1.0, 1.0, 1.0]], "shape"),
        ([[np.nan, 1.0], [2.0, 2.0]], "NaN"),
        ([[np.inf, 1.0], [2.0, 2.0]], "infinite"),
    ],
)
def test_bad_paths_raise_value_errors(path: object, message: str) -> None:
    grid = rvp.OccupancyGrid(np.zeros((10, 10)), 0.2)
    with pytest.raises(ValueError, match=message):
        rvp.plan(path, grid)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("values", "res", "message"),
    [
        (np.zeros((5, 5)), 0.0, "resolution: must be a positive"),
        (np.zeros((5, 5)), -0.2, "resolution: must be a positive"),
        (np.zeros((5, 5)), float("nan"), "resolution: must be a positive"),
        (-np.ones((5, 5)), 0.2, "negative"),
        (np.full((5, 5), np.nan), 0.2, "NaN"),
        (np.zeros(5), 0.2, "2-D"),
    ],
)
def test_bad_grids_raise_value_errors(values: np.ndarray, res: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        rvp.OccupancyGrid(values, resolution=res)


def test_wrong_argument_types_are_named() -> None:
    with pytest.raises(ValueError, match="grid: expected an OccupancyGrid"):
        rvp.plan([[0, 0], [1, 1]], np.zeros((5, 5)))  # type: ignore[arg-type]


@st.composite
def scenes(draw: st.DrawFn) -> tuple[np.ndarray, rvp.OccupancyGrid, float]:
    res = draw(st.sampled_from([0.1, 0.2, 0.25]))
    d_c = max(0.3, 1.5 * res)
    w, h = 16.0, 8.0
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    v = np.zeros((int(h / res), int(w / res)))
    xs = (np.arange(v.shape[1]) + 0.5) * res
    ys = (np.arange(v.shape[0]) + 0.5) * res
    for _ in range(draw(st.integers(0, 6))):
        cx, cy = rng.uniform(3, 13), rng.uniform(1, 7)
        rad = rng.uniform(0.2, 1.2)
        m = (xs[None] - cx) ** 2 + (ys[:, None] - cy) ** 2 <= rad**2
        v[m] = rng.choice([1.0, rng.uniform(0.2, 1.0)])
    k = draw(st.integers(2, 8))
    px = np.linspace(1.0, 15.0, k)
    py = 4.0 + rng.uniform(-2.5, 2.5, k)
    path = np.column_stack((px, py))
    return path, rvp.OccupancyGrid(v, res), d_c


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_random_scenes_give_finite_paths_and_an_honest_safe_flag(
    scene: tuple[np.ndarray, rvp.OccupancyGrid, float],
) -> None:
    path, grid, d_c = scene
    r = rvp.plan(path, grid, rvp.Params(safety_margin=d_c, max_iters=4))
    assert np.all(np.isfinite(r.path)) and r.path.shape[1] == 2
    assert np.array_equal(r.path[0], path[0]) and np.array_equal(r.path[-1], path[-1])
    independent = dense_clearance(r.path, grid, 0.005)
    if r.safe:
        assert independent >= d_c - 1e-9
    else:
        assert r.status is not rvp.Status.SAFE
    if r.status in (rvp.Status.INVALID_START, rvp.Status.INVALID_GOAL):
        assert not r.safe
    assert arc_length(r.path)[-1] >= np.hypot(*(path[-1] - path[0])) - 1e-9


@pytest.mark.parametrize(
    ("path", "params", "error", "message"),
    [
        ([[1.0, 5.0], [1e300, 5.0]], {}, rvp.InputError, "masses at spacing"),
        ([[True, 5.0], [1.0, 2.0]], {}, rvp.InputError, "booleans"),
        ([[1.0, 1.0], [2.0, 2.0]], {"spacing": 1e300}, rvp.ParamsError, "field_cutoff"),
    ],
)
def test_absurd_input_is_refused_with_a_message(path: object, params: dict[str, float],
                                                error: type, message: str) -> None:
    grid = rvp.OccupancyGrid(np.zeros((10, 10)), 0.2)
    with pytest.raises(error, match=message):
        rvp.plan(path, grid, rvp.Params(**params))  # type: ignore[arg-type]


def test_bad_injection_and_seed_are_refused() -> None:
    grid = rvp.OccupancyGrid(np.zeros((10, 10)), 0.2)
    with pytest.raises(rvp.InputError, match="injection"):
        rvp.plan([[0, 0], [1, 1]], grid, injection="nonsense")
    with pytest.raises(rvp.ParamsError, match="seed: must be >= 0"):
        rvp.Params(seed=-1)
    with pytest.raises(rvp.InputError, match="too large"):
        rvp.OccupancyGrid.from_points([[0.0, 0.0], [1e300, 1.0]], resolution=0.2)
    assert rvp.Params(seed=np.int64(3)).seed == 3


def test_a_diverged_plan_that_returns_a_safe_path_says_safe() -> None:
    # a review: the global path's spike reaches the point, its even resampling (out_spacing
    # 5 m) skips the spike and keeps the margin; every pass diverged, and the result was
    # status "diverged" with safe=True: the status must agree with the flag
    grid = rvp.OccupancyGrid.from_points([[5.0, 1.0]], 0.2, origin=(-1, -3), shape=(30, 60))
    spike = [[0, 0], [4.9, 0], [5.0, 1.1], [5.1, 0], [10, 0]]
    p = rvp.Params(safety_margin=0.3, out_spacing=5.0, dt=1e8, rescue=False, max_iters=2)
    for r in (rvp.plan(spike, grid, p), rvp.reshape(spike, grid, p)):
        assert all(h.outcome == "diverged" for h in r.history)
        assert r.safe and dense_clearance(r.path, grid, 0.01) >= 0.3
        assert r.status is rvp.Status.SAFE
    r = rvp.plan([[0, 1.0], [10, 1.0]], grid, p.replace(out_spacing=None))
    assert r.status is rvp.Status.DIVERGED and not r.safe  # an unsafe input path: diverged


def test_an_invalid_start_is_never_safe_even_at_a_tie_of_roundings() -> None:
    # a review: the point is 0.3 m from the start to the last bit; the KD-tree's distance
    # rounds to 0.29999999999999993 (invalid start), the segment's to 0.3 (keeps the margin),
    # and the result was status invalid_start with safe=True
    start, goal = [0.19986317012618082, -0.96907549366905], [4.619467840314968, -3.3072573854912957]
    pt = [-0.06531311008514638, -0.8287845801597152]
    grid = rvp.OccupancyGrid.from_points([pt], 0.2, origin=(-1.0, -4.5), shape=(40, 40))
    assert grid.clearance([start])[0] < 0.3 <= grid.polyline_clearance(np.array([start, goal]))
    for r in (rvp.plan([start, goal], grid, rvp.Params(safety_margin=0.3)),
              rvp.reshape([start, goal], grid, rvp.Params(safety_margin=0.3)),
              rvp.plan([goal, start], grid, rvp.Params(safety_margin=0.3))):
        assert r.status in (rvp.Status.INVALID_START, rvp.Status.INVALID_GOAL)
        assert not r.safe


def test_with_no_rescue_route_and_every_pass_diverged_the_status_is_diverged(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # a review: the paper's loop handed over, no rescue route was found, and the paper's loop
    # went on (_paper_alone) with every pass diverged: it returned None, taken for a spent
    # budget, and the plan said "timeout" (no budget was set) with the first pass only in
    # its history, where rescue=False says "diverged" after all its passes
    from rvp_pymunk.core import planner

    grid = rvp.OccupancyGrid.from_points([[5.0, 1.0]], 0.2, origin=(-1, -3), shape=(30, 60))
    p = rvp.Params(safety_margin=0.3, dt=1e8, max_iters=3)
    path = [[0, 1.0], [10, 1.0]]
    alone = rvp.plan(path, grid, p.replace(rescue=False))
    monkeypatch.setattr(planner, "rescue_guide", lambda prob: None)
    r = rvp.plan(path, grid, p)
    assert alone.status is r.status is rvp.Status.DIVERGED and not r.safe
    assert len(r.history) == len(alone.history) == 3
    np.testing.assert_array_equal(r.path, alone.path)
