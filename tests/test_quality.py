"""Path quality (issue 10): the tightening phase, the rescue not pre-empting the paper's
algorithm, the curvature limit, and no kinks added by the spline."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import dense_clearance

import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
from rvp_pymunk.core.planner import Status

KINK_FACTOR = 3.0
"""``c``: the output's largest discrete curvature stays within ``c`` times the masses'."""


def discrete_curvature(path: np.ndarray) -> np.ndarray:
    """Oracle: at each interior vertex, the turning angle over the mean of the two segments
    beside it [1/m], written out point by point."""
    out = []
    for a, b, c in zip(path[:-2], path[1:-1], path[2:], strict=True):
        u, v = b - a, c - b
        turn = abs(math.atan2(u[0] * v[1] - u[1] * v[0], u[0] * v[0] + u[1] * v[1]))
        out.append(turn / (0.5 * (math.hypot(*u) + math.hypot(*v))))
    return np.array(out)


def box_scene() -> tuple[np.ndarray, rvp.OccupancyGrid]:
    values = np.zeros((40, 100))
    values[17:24, 45:55] = 1  # a 2 m x 1.4 m box across the path
    return np.array([[1.0, 4.1], [19.0, 4.1]]), rvp.OccupancyGrid(values, resolution=0.2)


def test_tightening_lowers_the_deviation_and_stays_safe() -> None:
    path, grid = box_scene()
    loose = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, tighten=False))
    tight = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    assert loose.safe and tight.safe and tight.min_clearance >= 0.3
    assert tight.deviation < 0.8 * loose.deviation
    assert any(h.outcome == "tighten" for h in tight.history)


def test_curvature_limit_is_kept_or_reported() -> None:
    path, grid = box_scene()
    free = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    k_free = discrete_curvature(free.path).max()
    # a limit above what the plan reaches: kept, status safe
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, max_curvature=1.01 * k_free))
    assert r.status is Status.SAFE and r.safe
    assert discrete_curvature(r.path).max() <= 1.01 * k_free
    # a limit no safe path can keep around a box: reported, and the path is still safe
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, max_curvature=0.05))
    assert r.status is Status.CURVATURE and r.safe and r.min_clearance >= 0.3
    assert discrete_curvature(r.path).max() > 0.05
    with pytest.raises(rvp.ParamsError):
        rvp.Params(max_curvature=0.0)


@pytest.mark.parametrize("limit", [1.0, 0.5])
def test_a_limit_the_search_misses_is_met_by_making_room_and_rounding(limit: float) -> None:
    path, grid = box_scene()
    free = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    assert discrete_curvature(free.path).max() > 2 * limit  # the string's own turns are sharper
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, max_curvature=limit))
    assert r.status is Status.SAFE and r.safe
    assert discrete_curvature(r.path).max() <= limit
    assert dense_clearance(r.path, grid, grid.resolution / 20) >= 0.3 - 1e-9
    assert np.array_equal(r.path[0], path[0]) and np.array_equal(r.path[-1], path[-1])
    assert r.deviation >= free.deviation  # a gentler detour is a wider one


def test_a_safe_global_path_or_warm_start_over_the_limit_is_rounded_too() -> None:
    v = np.zeros((50, 50))
    v[45:47, 45:47] = 1  # far from the path: the global path is safe as it is
    grid = rvp.OccupancyGrid(v, resolution=0.2)
    corner = np.array([[1.0, 1.0], [5.0, 1.0], [5.0, 5.0]])  # a right-angle turn
    r = rvp.plan(corner, grid, rvp.Params(safety_margin=0.3, max_curvature=1.0))
    assert r.status is Status.SAFE and discrete_curvature(r.path).max() <= 1.0
    assert np.array_equal(r.path[0], corner[0]) and np.array_equal(r.path[-1], corner[-1])
    assert dense_clearance(r.path, grid, grid.resolution / 20) >= 0.3 - 1e-9
    v[4:7, 10:15] = 1
    warm = [[1.0, 1.0], [2.0, 2.5], [4.0, 2.5], [5.0, 1.0]]  # safe, with kinks
    r = rvp.plan([[1.0, 1.0], [5.0, 1.0]], rvp.OccupancyGrid(v, resolution=0.2),
                 rvp.Params(safety_margin=0.3, max_curvature=1.0), initial=warm)
    assert r.status is Status.SAFE and discrete_curvature(r.path).max() <= 1.0


def test_a_limit_no_path_meets_returns_the_gentlest_safe_path_found() -> None:
    """Status.CURVATURE returns the safe path of least maximum curvature among all tried (a
    user review found the unlimited plan's sharpest one returned instead): so a tighter
    unmet limit never gives a sharper path than a looser one that was met."""
    path, grid = box_scene()
    free = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    met = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, max_curvature=1.0))
    assert met.status is Status.SAFE
    for limit in (0.2, 0.05):
        r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, max_curvature=limit))
        assert r.status is Status.CURVATURE and r.safe
        k = discrete_curvature(r.path).max()
        assert limit < k <= discrete_curvature(met.path).max() + 1e-12
        assert k < 0.2 * discrete_curvature(free.path).max()
        assert dense_clearance(r.path, grid, grid.resolution / 20) >= 0.3 - 1e-9
    # a safe global path with kinks: its roundings count too, not only the path as given
    zig = np.array([[1.0, 5.0], [5.0, 8.0], [9.0, 2.0], [19.0, 5.0]])
    empty = rvp.OccupancyGrid(np.zeros((60, 110)), resolution=0.2)
    r = rvp.plan(zig, empty, rvp.Params(safety_margin=0.3, max_curvature=0.05))
    assert r.status is Status.CURVATURE and r.safe
    as_given = rvp.plan(zig, empty, rvp.Params(safety_margin=0.3))
    assert as_given.iterations == 0 and discrete_curvature(as_given.path).max() > 5.0
    assert discrete_curvature(r.path).max() < 0.2 * discrete_curvature(as_given.path).max()


def test_result_curvature_is_the_paths_own_when_returned_as_a_polyline() -> None:
    """``Result.curvature`` was all zeros when the global path came back as it is."""
    from rvp_pymunk.core.metrics import signed_curvature

    empty = rvp.OccupancyGrid(np.zeros((60, 60)), resolution=0.2)
    r = rvp.plan([[2.0, 2.0], [10.0, 2.0], [10.0, 10.0]], empty)  # safe as given: a left turn
    assert r.status is Status.SAFE and r.iterations == 0
    assert len(r.curvature) == len(r.path)
    np.testing.assert_allclose(np.abs(r.curvature)[1:-1], discrete_curvature(r.path),
                               rtol=1e-12, atol=1e-12)
    assert r.curvature.max() > 1.0 and r.curvature.min() >= 0.0  # the turn is to the left
    right = signed_curvature(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, -1.0]]))
    assert right[1] == pytest.approx(-math.pi / 2) and right[0] == right[2] == 0.0
    # an invalid goal returns the global path too, with its curvature
    v = np.zeros((60, 60))
    v[49:52, 49:52] = 1  # on the goal (10, 10)
    bad = rvp.plan([[2.0, 2.0], [10.0, 2.0], [10.0, 10.0]], rvp.OccupancyGrid(v, 0.2))
    assert bad.status is Status.INVALID_GOAL and len(bad.curvature) == len(bad.path)
    assert np.abs(bad.curvature).max() > 1.0


def test_a_wider_plan_its_own_parameters_refuse_gives_no_candidate_not_an_error(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The wider plans' force kernel grows with the margin; where the caller's plan is just
    within MAX_KERNEL_CELLS the wider ones are not: the limit is reported, nothing raised."""
    from rvp_pymunk.core import problem

    path, grid = box_scene()
    p = rvp.Params(safety_margin=0.3, max_curvature=0.5)
    cells = p.resolve(grid.resolution).field_cutoff / grid.resolution
    monkeypatch.setattr(problem, "MAX_KERNEL_CELLS", math.ceil(cells))
    r = rvp.plan(path, grid, p)
    assert r.status is Status.CURVATURE and r.safe and r.min_clearance >= 0.3


def test_the_car_scene_gets_a_drivable_path() -> None:
    from rvp_pymunk.io.scenes import load_scene

    sc = load_scene(Path(__file__).parent.parent / "scenes" / "car_depot.toml")
    limit = sc.params.max_curvature
    assert limit is not None
    r = rvp.plan(sc.global_path, sc.grid, sc.params)
    assert r.status is Status.SAFE
    assert discrete_curvature(r.path).max() <= limit
    assert dense_clearance(r.path, sc.grid, sc.grid.resolution / 20) >= sc.params.safety_margin - 1e-9


def test_curvature_limit_on_bench_scenarios() -> None:
    for i in range(6):
        s = dataset.scenario(i, 2026)
        limit = 4.0
        r = rvp.plan(s.global_path, s.grid,
                     rvp.Params(safety_margin=s.safety_margin, seed=s.seed, max_curvature=limit))
        if r.status is Status.SAFE:
            assert discrete_curvature(r.path).max() <= limit + 1e-9
        else:
            assert r.status is Status.CURVATURE and r.safe
            assert discrete_curvature(r.path).max() > limit


@pytest.mark.parametrize("kinds", [None, ("tree", "bush")])
def test_rescue_never_returns_more_deviation_than_the_paper_alone(
    kinds: tuple[str, ...] | None,
) -> None:
    cfg = dataset.ScenarioConfig() if kinds is None else dataset.ScenarioConfig(kinds=kinds)
    for i in range(15):
        s = dataset.scenario(i, 2026, cfg)
        p = rvp.Params(safety_margin=s.safety_margin, seed=s.seed)
        alone = rvp.plan(s.global_path, s.grid, p.replace(rescue=False))
        if not alone.safe:
            continue
        r = rvp.plan(s.global_path, s.grid, p)
        assert r.safe
        assert r.deviation <= alone.deviation * (1 + 1e-12), i


def test_spline_adds_no_kinks() -> None:
    checked = 0
    for i in range(8):
        s = dataset.scenario(i, 2026)
        r = rvp.plan(s.global_path, s.grid, rvp.Params(safety_margin=s.safety_margin, seed=s.seed))
        rec = [h for h in r.history if np.array_equal(h.path, r.path)]
        if not rec:  # the global path itself, or the rescue's route: no masses behind it
            continue
        k_masses = discrete_curvature(np.asarray(rec[0].masses)).max()
        assert discrete_curvature(r.path).max() <= KINK_FACTOR * k_masses + 1e-9, i
        checked += 1
    assert checked >= 4


@pytest.mark.parametrize("extra", [{}, {"max_iters": 2}, {"decay": 1.25, "max_iters": 4}],
                         ids=["defaults", "two-iterations", "growing"])
def test_going_on_after_the_hand_over_is_the_paper_alone_bit_for_bit(
        extra: dict[str, float]) -> None:
    """Where the paper's loop handed over to the rescue early, the planner goes on with it
    from that point instead of planning again; the path it considers is exactly what
    ``rescue=False`` returns, safe or not (its best pass before the hand-over included)."""
    from rvp_pymunk.core import planner as P
    from rvp_pymunk.core.problem import Problem

    seen = unsafe = 0
    for i in range(30 if extra else 12):
        s = dataset.scenario(i, 2026)
        p = rvp.Params(safety_margin=s.safety_margin, seed=s.seed, **extra)
        prob = Problem(s.global_path, s.grid, p)
        search = P._Search(prob, np.random.default_rng(prob.params.seed), None, "batch", None)
        if search.iterate(prob.global_path, rescue=False, iters=prob.params.max_iters):
            continue
        if search.resume is None:
            continue
        seen += 1
        go_on = P._paper_alone(prob, search, None, "batch", None, 0.0)
        alone = rvp.plan(s.global_path, s.grid, p.replace(rescue=False))
        assert go_on is not None
        assert go_on.path.tobytes() == alone.path.tobytes(), i
        assert go_on.status is alone.status
        unsafe += not alone.safe
    assert seen >= 3
    if extra.get("max_iters") == 2:
        assert unsafe >= 1  # the case where the best pass before the hand-over is the answer


def test_boosted_field_is_the_field_near_the_points_and_weaker_elsewhere() -> None:
    # the tightening's last settling: a2 f_s within a1 of where the weaker settling broke
    # the margin, a2 f_u elsewhere; a weight by position only (the same for every injection)
    from rvp_pymunk.core.field import ObstacleField
    from rvp_pymunk.core.tighten import Boost, _Boosted

    v = np.zeros((40, 60))
    v[18:22, 28:32] = 1.0
    grid = rvp.OccupancyGrid(v, 0.1)
    field = ObstacleField.compute(grid, a1=0.6, a3=0.18, n=1.0, cutoff=1.5)
    boost = Boost(np.array([[2.5, 2.0]]), 0.6, 0.5)
    boosted = _Boosted.of(field, boost, 0.125)
    rng = np.random.default_rng(0)
    pts = rng.uniform((1.0, 0.5), (5.0, 3.5), size=(300, 2))
    near = np.hypot(*(pts - boost.points[0]).T) <= boost.radius
    assert 0 < near.sum() < len(pts)
    got = boosted.sample(pts, 2.0 * boost.factor)
    want = field.sample(pts, 2.0 * boost.factor)
    np.testing.assert_array_equal(got[near], want[near])
    np.testing.assert_allclose(got[~near], field.sample(pts, 2.0 * 0.125)[~near], rtol=1e-12)


def test_tightening_with_the_boost_plans_the_same_with_either_injection(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # paper-like scenario 2 runs the boosted settling; the callback sees one body at a time
    import rvp_pymunk.core.tighten as tighten_mod
    from rvp_pymunk.bench.scenario import ScenarioConfig

    sc = dataset.scenario(2, 2026, ScenarioConfig(kinds=("tree", "bush")))
    p = rvp.Params(safety_margin=sc.safety_margin, seed=sc.seed)
    boosted: list[bool] = []
    real = tighten_mod.settle_back

    def spy(*a, **k):  # type: ignore[no-untyped-def]
        boosted.append(k.get("boost") is not None)
        return real(*a, **k)

    monkeypatch.setattr(tighten_mod, "settle_back", spy)
    a = rvp.plan(sc.global_path, sc.grid, p)
    b = rvp.plan(sc.global_path, sc.grid, p, injection="callback")
    assert any(boosted)
    assert a.safe and np.array_equal(a.path, b.path) and a.steps == b.steps
