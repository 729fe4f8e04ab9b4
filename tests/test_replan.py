from __future__ import annotations

import numpy as np
import pytest
from conftest import box_grid

import rvp_pymunk as rvp
from rvp_pymunk.globalplan import global_plan
from rvp_pymunk.replan import Replanner, crop


def test_global_plan_keeps_its_clearance_and_ends() -> None:
    grid = box_grid((60, 100), 0.2, [(9.0, 10.0, 0.0, 9.0), (13.0, 14.0, 3.0, 12.0)])
    p = global_plan(grid, (2.0, 6.0), (18.0, 6.0), clearance=0.45)
    assert np.array_equal(p[0], [2.0, 6.0]) and np.array_equal(p[-1], [18.0, 6.0])
    assert grid.polyline_clearance(p) >= 0.45
    gaps = np.hypot(*np.diff(p, axis=0).T)
    assert gaps.max() <= 0.2 + 1e-9


def test_crop_keeps_cells_where_they_are() -> None:
    rng = np.random.default_rng(0)
    grid = rvp.OccupancyGrid((rng.random((40, 50)) < 0.1).astype(float), 0.2, (3.0, -1.0))
    c = crop(grid, (5.0, 1.0), (9.0, 4.0))
    assert set(map(tuple, c.points.round(9))) <= set(map(tuple, grid.points.round(9)))
    inside = grid.points[(grid.points[:, 0] > 5.2) & (grid.points[:, 0] < 8.8)
                         & (grid.points[:, 1] > 1.2) & (grid.points[:, 1] < 3.8)]
    assert set(map(tuple, inside.round(9))) <= set(map(tuple, c.points.round(9)))


def test_replanner_warm_starts_and_keeps_progress() -> None:
    grid = box_grid((50, 150), 0.2, [(14.0, 15.2, 4.4, 5.6)])
    rp = Replanner([[1.0, 5.0], [29.0, 5.0]], rvp.Params(safety_margin=0.3), lookahead=20.0)
    first = rp.update((1.0, 5.0), grid)
    assert first.safe and first.iterations >= 1
    # the vehicle moves a little along its path; nothing new is seen: the warm start is safe
    pose = np.asarray(first.path)[3]
    second = rp.update(pose, grid)
    assert second.safe and second.iterations == 0
    assert np.array_equal(second.path[0], pose)
    assert rp.progress > 0 and rp.cycles == 2


def test_replanner_time_budget_reports_timeout() -> None:
    # the paper's loop alone under a budget that cannot be met: a timeout, its flag exact;
    # with the rescue, the loop hands over at once and the rescue's route is the answer
    grid = box_grid((50, 150), 0.2, [(8.0, 9.0, 3.0, 7.0), (14.0, 15.2, 4.4, 5.6)])
    for rescue in (False, True):
        rp = Replanner([[1.0, 5.0], [29.0, 5.0]], rvp.Params(safety_margin=0.3, rescue=rescue),
                       lookahead=25.0, time_budget=1e-6)
        r = rp.update((1.0, 5.0), grid)
        assert r.safe == (grid.polyline_clearance(r.path) >= 0.3)
        if rescue:
            assert r.status is rvp.Status.SAFE and r.rescued and r.iterations == 1
        else:
            assert r.status is rvp.Status.TIMEOUT and not r.safe


def test_replanner_reroutes_when_the_corridor_is_blocked() -> None:
    # a wall blocks the straight corridor beyond the look-ahead's reach of a way around
    grid = box_grid((60, 150), 0.2, [(10.0, 10.6, 0.0, 10.0)])
    rp = Replanner([[1.0, 5.0], [29.0, 5.0]], rvp.Params(safety_margin=0.3, rescue=False),
                   lookahead=12.0, reroute_after=2)
    for _ in range(3):
        rp.update((1.0, 5.0), grid)
    assert rp.reroutes >= 1 and rp.blocked is None
    assert grid.polyline_clearance(rp.global_path) >= 0.3


def test_replanner_rejects_bad_input() -> None:
    with pytest.raises(rvp.InputError, match="lookahead"):
        Replanner([[0, 0], [1, 1]], lookahead=-1.0)
    rp = Replanner([[0, 0], [10, 0]])
    with pytest.raises(rvp.InputError, match="pose"):
        rp.update((np.nan, 0.0), rvp.OccupancyGrid(np.zeros((5, 5)), 0.2))


def _gap_wall(gap: float) -> rvp.OccupancyGrid:
    """A 10 x 20 m room at 0.1 m cells, closed above and below, and a wall across it at
    x = 10 m with a gap of ``gap`` metres around y = 5 m."""
    v = np.zeros((100, 200))
    v[[0, -1], :] = 1.0
    ys = (np.arange(100) + 0.5) * 0.1
    v[np.abs(ys - 5.0) > gap / 2, 99:101] = 1.0
    return rvp.OccupancyGrid(v, 0.1)


def test_replanner_reports_a_blocked_route_and_takes_no_worse_one(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # the only way through is a gap narrower than 2 d_c: no route keeps the margin. The
    # replanner says where it is blocked, asks again only every reroute_after unsafe
    # cycles, and never swaps its global path for one that passes closer to the obstacles
    import rvp_pymunk.core.globalplan as gp_mod

    grid = _gap_wall(0.4)
    asked: list[float] = []
    real = gp_mod.global_plan
    monkeypatch.setattr(gp_mod, "global_plan",
                        lambda *a, **k: asked.append(k["clearance"]) or real(*a, **k))
    path = [[1.0, 5.0], [19.0, 5.0]]
    rp = Replanner(path, rvp.Params(safety_margin=0.3), lookahead=12.0, reroute_after=2)
    before = grid.polyline_clearance(rp.global_path)
    for _ in range(4):
        assert not rp.update((8.0, 5.0), grid).safe
    assert asked == [1.5 * 0.3, 0.3] * 2  # cycles 2 and 4 only, each at 1.5 d_c then d_c
    assert rp.blocked is not None
    point, clearance = rp.blocked
    assert clearance < 0.3
    assert np.hypot(*(point - [10.0, 5.0])) < 0.5  # at the gap
    assert grid.polyline_clearance(rp.global_path) >= before


def test_replanner_clears_blocked_once_a_route_keeps_the_margin() -> None:
    grid = _gap_wall(1.4)  # wide enough: 0.7 m to each side
    rp = Replanner([[1.0, 5.0], [19.0, 5.0]], rvp.Params(safety_margin=0.3), lookahead=12.0)
    rp.blocked = (np.array([0.0, 0.0]), 0.1)  # as a blocked reroute left it
    rp._reroute(np.array([8.0, 5.0]), grid)
    assert rp.blocked is None and rp.reroutes == 1
    assert grid.polyline_clearance(rp.global_path) >= 0.3


def test_reroute_never_takes_a_narrower_path_than_the_one_it_measured() -> None:
    # a one-cell gap in a wall: the widest route's resampling once cut a corner and the
    # installed path passed closer than the route that was compared (a review's case)
    v = np.zeros((45, 20))
    v[:, 10] = 1
    v[18, 10] = 0
    g = rvp.OccupancyGrid(v, 0.2)
    start, goal = np.array([0.5, 6.5]), np.array([3.5, 7.3])
    old = np.array([start, [1.8, 3.765], [2.4, 3.765], goal])
    rp = Replanner(old, rvp.Params(safety_margin=0.3), reroute_after=1)
    rp._reroute(start, g)
    assert rp.blocked is not None
    assert g.polyline_clearance(rp.global_path) >= g.polyline_clearance(old)
    assert rp.blocked[1] == g.polyline_clearance(rp.global_path)  # the exact least clearance


def test_reroute_is_not_blocked_when_the_widest_route_keeps_the_margin() -> None:
    # a wall of laser returns with a 0.7 m gap: the global planner, measuring to cell
    # centres, passes 0.28 m from a return; the widest route keeps 0.34 m: not blocked
    ys = np.arange(0.0, 6.0, 0.03)
    ys = ys[(ys < 2.68) | (ys > 3.38)]
    g = rvp.OccupancyGrid.from_points(np.column_stack((np.full(len(ys), 1.63), ys)), 0.1,
                                      origin=(0, 0), shape=(60, 40))
    start, goal = np.array([0.93, 2.76]), np.array([3.05, 1.04])
    rp = Replanner(np.array([start, [1.63, 2.0], goal]), rvp.Params(safety_margin=0.3),
                   reroute_after=1)
    rp._reroute(start, g)
    assert rp.blocked is None and rp.reroutes == 1
    assert g.polyline_clearance(rp.global_path) >= 0.3


def test_reroute_takes_the_best_candidate_by_its_polyline() -> None:
    # a slanted wall of returns, as squares, with a 0.55 m gap: the widest route by cell
    # centres steps diagonally past a square's corner (0 m); the global planner's route
    # passes 0.1 m. The best polyline is taken, and blocked reports its exact clearance
    ys = np.arange(0.0, 6.0, 0.03)
    ys = ys[(ys < 2.234) | (ys > 2.787)]
    a = 0.3018
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    wall = (np.column_stack((np.full(len(ys), 1.566), ys)) - [1.566, 3.0]) @ rot + [1.566, 3.0]
    cells = rvp.OccupancyGrid.from_points(wall, 0.2, origin=(0, 0), shape=(30, 20))
    g = rvp.OccupancyGrid(cells.values, 0.2, cells="squares")
    start, goal = np.array([0.667, 4.712]), np.array([3.190, 2.744])
    rp = Replanner(np.array([start, goal]), rvp.Params(safety_margin=0.3), reroute_after=1)
    rp._reroute(start, g)
    assert rp.blocked is not None
    assert rp.blocked[1] == g.polyline_clearance(rp.global_path) > 0.05


class _Counted:
    """Counts the clearance queries of a grid, and stops a slide that would never end."""

    def __init__(self, grid: rvp.OccupancyGrid, most: int = 10_000) -> None:
        self.grid, self.most, self.calls = grid, most, 0
        self.clearance = grid.clearance

    def __call__(self, points: object) -> object:
        self.calls += 1
        if self.calls > self.most:
            raise RuntimeError("the local goal's slide does not end")
        return self.clearance(points)


def test_replanner_refuses_parameters_that_do_not_fit_the_grid_before_sliding(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # at 1e-9 m cells the default cutoff is 1.7e9 cells: plan() would refuse it, and the
    # goal's slide in steps of one cell (q + 1e-9 == q at q = 1e8) must not come first
    grid = rvp.OccupancyGrid.from_points([[1e8, 0.0]], resolution=1e-9, origin=(0.0, 0.0),
                                         shape=(1, 1))
    counted = _Counted(grid)
    monkeypatch.setattr(grid, "clearance", counted)
    rp = Replanner([[0.0, 0.0], [2e8, 0.0]], rvp.Params(safety_margin=0.3), lookahead=1e8)
    with pytest.raises(rvp.ParamsError, match="field_cutoff"):
        rp.update((0.0, 0.0), grid)
    assert counted.calls == 0


def test_replanner_slide_of_the_local_goal_ends_where_a_step_is_below_float_spacing(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # the local goal (1e8 + 10 m along) is on an obstacle and 1e-9 m cells are below the
    # float spacing there (1.5e-8 m): sliding by one cell would never move it
    big = 1e8
    grid = rvp.OccupancyGrid.from_points([[big + 10.0, 0.0]], resolution=1e-9,
                                         origin=(big + 10.0, 0.0), shape=(1, 1))
    counted = _Counted(grid)
    monkeypatch.setattr(grid, "clearance", counted)
    seen: list[np.ndarray] = []

    def fake_plan(ref: np.ndarray, *args: object, **kwargs: object) -> object:
        seen.append(np.asarray(ref))
        raise RuntimeError("planned")

    monkeypatch.setattr("rvp_pymunk.online.replanner.plan", fake_plan)
    rp = Replanner([[0.0, 0.0], [big + 20.0, 0.0]],
                   rvp.Params(safety_margin=0.3, field_cutoff=1e-6), lookahead=10.0)
    with pytest.raises(RuntimeError, match="planned"):
        rp.update((big, 0.0), grid)
    assert counted.calls < 100
    goal = seen[0][-1]
    # the first clear point past the obstacle, to within the (bounded) slide's step
    assert grid.clearance(goal[None])[0] >= 0.3
    assert big + 10.3 <= goal[0] < big + 10.3 + 1e-3 and goal[1] == 0.0


def test_replanner_slides_the_local_goal_one_cell_at_a_time(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # a wall across the path at the look-ahead: the local goal is the first point past it,
    # in steps of one cell from the look-ahead, as a loop adding the resolution finds it
    grid = box_grid((80, 400), 0.05, [(9.0, 11.0, 0.5, 3.5)])
    seen: list[np.ndarray] = []

    def fake_plan(ref: np.ndarray, *args: object, **kwargs: object) -> object:
        seen.append(np.asarray(ref))
        raise RuntimeError("planned")

    monkeypatch.setattr("rvp_pymunk.online.replanner.plan", fake_plan)
    rp = Replanner([[0.5, 2.0], [19.5, 2.0]], rvp.Params(safety_margin=0.3), lookahead=10.0)
    with pytest.raises(RuntimeError, match="planned"):
        rp.update((0.5, 2.0), grid)

    def at(q: float) -> list[float]:
        return [float(np.interp(q, [0.0, 19.0], [0.5, 19.5])), 2.0]

    q = 10.0
    while grid.clearance([at(q)])[0] < 0.3:
        q = min(19.0, q + 0.05)
    assert q > 10.5 and seen[0][-1].tolist() == at(q)


@pytest.mark.parametrize("frame", [(0.0, 0.0), (500000.0, 5000000.0)])
def test_replanner_near_its_goal_decides_the_same_in_any_frame(
        frame: tuple[float, float]) -> None:
    # "the pose is the local goal" was within 1e-9 of the largest coordinate: 5 mm at UTM
    # northings, where a pose 3 mm short was refused and it planned near the origin
    x0, y0 = frame
    grid = rvp.OccupancyGrid(np.zeros((100, 400)), 0.05, origin=(x0 - 1.0, y0 - 2.5))
    rp = Replanner([[x0, y0], [x0 + 10.0, y0]], rvp.Params(safety_margin=0.3), lookahead=8.0)
    rp.update((x0, y0), grid)
    r = rp.update((x0 + 10.0 - 0.003, y0), grid)
    assert r.safe and r.path[0].tolist() == [x0 + 10.0 - 0.003, y0]
    assert r.path[-1].tolist() == [x0 + 10.0, y0]
    with pytest.raises(rvp.InputError, match="is the local goal itself"):
        rp.update((x0 + 10.0, y0), grid)


def test_a_pose_near_a_point_beyond_the_raster_is_an_invalid_start() -> None:
    # a review: the look-ahead window (a crop of the sensed grid) kept only the points within
    # 1 m of the raster, so a vehicle 4 m off the raster, 0.2 m from a return out there, got
    # status "unsafe" (judged on the whole grid afterwards) where plan() says invalid_start
    # (rvp drive backs away on invalid_start only)
    grid = rvp.OccupancyGrid.from_points([[-4.0, 0.2], [5.0, 1.5]], 0.1, origin=(0.0, -2.0),
                                         shape=(40, 100))
    gp = [[-4.0, 0.0], [8.0, 0.0]]
    assert rvp.plan(gp, grid, rvp.Params(safety_margin=0.3)).status is rvp.Status.INVALID_START
    rp = Replanner(gp, rvp.Params(safety_margin=0.3), lookahead=12.0)
    r = rp.update((-4.0, 0.0), grid)
    assert r.status is rvp.Status.INVALID_START and not r.safe
    # a crop keeps the points inside the box asked for, also beyond the raster
    c = grid.crop((-5.0, -1.0), (1.0, 1.0))
    assert c.points.tolist() == [[-4.0, 0.2]]
