"""Global paths that double back or close on themselves: the rescue follows them, not a
shortcut between their ends (a review found a crash on a loop, and an out-and-back plan
answered by a 0.54 m path flagged safe that never left the start)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_fuzz import brute_clearance

import rvp_pymunk as rvp
from rvp_pymunk.core.geometry import densify, point_to_polyline_distance
from rvp_pymunk.core.problem import Problem
from rvp_pymunk.core.rescue import MAX_VIAS, rescue_guide, skips_path, via_points


def _wall() -> rvp.OccupancyGrid:
    v = np.zeros((50, 100))
    v[15:35, 50] = 1.0  # a thin wall across y = 3..7 at x = 10
    return rvp.OccupancyGrid(v, 0.2)


def _far(path: np.ndarray, global_path: np.ndarray) -> float:
    """How far the global path gets from ``path`` (its point left farthest behind)."""
    return float(point_to_polyline_distance(densify(np.asarray(global_path, float), 0.05),
                                            path).max())


@pytest.mark.parametrize("global_path", [
    [[1, 5], [19, 5], [1, 5]],                      # out and back to the start
    [[1, 5], [19, 5], [1, 5.5]],                    # out and back beside it
    [[1, 5], [19, 5], [19, 8], [1, 8], [1, 5]],     # a loop
])
@pytest.mark.parametrize("max_curvature", [None, 1.0])
def test_a_path_that_doubles_back_is_followed_around_the_wall(
        global_path: list[list[float]], max_curvature: float | None) -> None:
    grid = _wall()
    p = rvp.Params(safety_margin=0.3, max_curvature=max_curvature)
    r = rvp.plan(global_path, grid, p)
    assert r.safe and brute_clearance(r.path, grid) >= 0.3 - 1e-9
    np.testing.assert_array_equal(r.path[[0, -1]], np.asarray(global_path, float)[[0, -1]])
    # it goes where the global path goes: to x = 19 and back, not a shortcut
    assert r.path[:, 0].max() > 18.0
    assert _far(r.path, np.asarray(global_path, float)) < 3.0


def test_the_end_to_end_route_of_an_out_and_back_path_is_found_to_skip_it() -> None:
    gp = np.array([[1, 5], [19, 5], [1, 5.5]], float)
    prob = Problem(gp, _wall(), rvp.Params(safety_margin=0.3))
    assert via_points(prob) == [1]
    assert skips_path(np.array([[1, 5], [1, 5.5]], float), prob)
    assert not skips_path(gp, prob)


def test_via_points_are_where_the_heading_turns_back() -> None:
    grid = rvp.OccupancyGrid(np.zeros((40, 40)), 0.5)
    p = rvp.Params()
    # an L turns a right angle (no via); a U turns back (one); a zig-zag never does
    assert via_points(Problem([[1, 1], [15, 1], [15, 15]], grid, p)) == []
    assert via_points(Problem([[1, 1], [15, 1], [15, 5], [1, 5]], grid, p)) == [2]
    zig = [[x, 1 + (x % 2)] for x in range(1, 19)]
    assert via_points(Problem(zig, grid, p)) == []
    # a full circle: a via each time the heading is more than a right angle from the last
    t = np.linspace(0, 2 * np.pi, 73)[:-1]
    ring = np.column_stack([10 + 5 * np.cos(t), 10 + 5 * np.sin(t)])
    vias = via_points(Problem(ring, grid, p))
    assert len(vias) == 3 and vias == sorted(vias)


def test_a_via_point_inside_the_margin_is_not_used() -> None:
    v = np.zeros((40, 40))
    v[10, 30] = 1.0  # a cell at the U-turn's corner (x = 15.25, y = 5.25)
    grid = rvp.OccupancyGrid(v, 0.5)
    prob = Problem([[1, 1], [15, 1], [15, 5], [1, 5]], grid, rvp.Params(safety_margin=0.5))
    assert via_points(prob) == []


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 10.0), st.floats(-4.0, 4.0)), min_size=1, max_size=6))
def test_a_route_never_skips_a_straight_chord(inner: list[tuple[float, float]]) -> None:
    """Any route from one end of a straight chord to the other crosses the perpendicular at
    every chord point, no farther from it than the route strays: ``skips_path`` is never
    true for a chord, so the rescue of a replay's chord is the end-to-end route as before."""
    gp = np.array([[0.0, 0.0], [10.0, 0.0]])
    prob = Problem(gp, rvp.OccupancyGrid(np.zeros((40, 60)), 0.25, (-2.0, -5.0)), rvp.Params())
    route = np.array([[0.0, 0.0], *inner, [10.0, 0.0]])
    assert not skips_path(route, prob)


def test_a_via_point_left_out_never_lets_a_shortcut_through() -> None:
    """A second review: three lanes with a U-turn vertex inside the margin; the via there
    was left out and the route through the others skipped two lanes, flagged safe. The
    legged route is checked again: no rescue then, and what is returned follows the path
    (or is not called safe)."""
    v = np.zeros((50, 100))
    v[12:38, 50] = 1.0
    v[25, 95] = 1.0  # 0.14 m from the U-turn vertex (19, 5)
    grid = rvp.OccupancyGrid(v, 0.2)
    gp = np.array([[1, 3], [19, 3], [19, 5], [1, 5], [1, 7], [19, 7]], float)
    p = rvp.Params(safety_margin=0.3)
    prob = Problem(gp, grid, p)
    assert via_points(prob) == [4] and via_points(prob, blocked=True) == [2, 4]
    r = rvp.plan(gp, grid, p)
    assert not (r.safe and skips_path(r.path, prob))
    # the route passes the covered vertex at the nearest clear point: all three lanes
    assert r.safe and brute_clearance(r.path, grid) >= 0.3 - 1e-9
    assert _far(r.path, gp) < 1.0


def test_a_dip_whose_vertex_an_obstacle_covers_is_rescued_around_it() -> None:
    """A review (bench scenario 146 of seed 2026): the path dips into a blob and back out,
    its U-turn vertex inside the blob. The route through the clear vias cut the dip off and
    was refused as a skip: no rescue, an unsafe answer. Now the covered via is passed at the
    nearest clear point, and the route goes round the blob."""
    v = np.zeros((60, 100))
    v[8:22, 45:56] = 1.0  # a blob over the dip's vertex (10, 3)
    grid = rvp.OccupancyGrid(v, 0.2)
    gp = np.array([[10, 11], [10, 3], [11, 11]], float)  # down into the blob, back up
    prob = Problem(gp, grid, rvp.Params(safety_margin=0.3))
    assert via_points(prob) == [] and via_points(prob, blocked=True) == [1]
    guide = rescue_guide(prob)
    assert guide is not None and guide.safe
    assert not skips_path(guide.path, prob)
    assert brute_clearance(guide.path, grid) >= 0.3 - 1e-9
    assert guide.path[:, 1].min() < 4.0  # down beside the blob, as the path goes down


def test_with_no_route_the_rescue_returns_what_the_paper_alone_returns(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: when the rescue found no route, the planner returned the best pass before
    the handover (unsafe, 1 iteration) where rescue=False went on and found a safe path. It
    now goes on with the paper's loop: the same path, bit for bit, as rescue=False."""
    from rvp_pymunk.bench import dataset
    from rvp_pymunk.bench.planners import rvp_params
    from rvp_pymunk.core import planner

    s = dataset.scenario(146, 2026)  # the paper's loop stalls, hands over, then succeeds
    gp, grid, p = s.global_path, s.grid, rvp_params(s)
    alone = rvp.plan(gp, grid, p.replace(rescue=False))
    monkeypatch.setattr(planner, "rescue_guide", lambda prob: None)
    r = rvp.plan(gp, grid, p)
    assert alone.safe and r.safe and not r.rescued
    np.testing.assert_array_equal(r.path, alone.path)
    assert r.status == alone.status and r.steps >= alone.steps


def test_jitter_below_the_margin_makes_no_via_and_too_many_vias_no_rescue() -> None:
    grid = rvp.OccupancyGrid(np.zeros((50, 100)), 0.2)
    p = rvp.Params(safety_margin=0.3)
    x = np.linspace(1, 19, 4000)
    xs = x + np.where(np.arange(len(x)) % 2, 0.02, -0.02)  # every step back and forth
    gp = np.vstack([np.c_[xs, np.full(len(x), 5.0)], np.c_[xs[::-1], np.full(len(x), 5.5)]])
    assert len(via_points(Problem(gp, grid, p))) == 1
    # a zig-zag whose legs turn 67 degrees (kept by the simplification: 1 m > the margin)
    zig = np.array([[1 + 3.0 * k, 5 + 1.0 * (k % 2)] for k in range(6)])
    back = np.vstack([zig, zig[::-1] + np.array([0.0, 2.5])])  # then a real reversal
    assert via_points(Problem(back, grid, p)) == [len(zig)]  # where it heads back
    # a path that reverses more often than MAX_VIAS: no rescue at all
    many = np.array([[1.0 + 18.0 * (k % 2), 1.0 + 0.12 * k] for k in range(MAX_VIAS + 6)])
    assert len(via_points(Problem(many, grid, p))) > MAX_VIAS
    assert rescue_guide(Problem(many, grid, p)) is None


def test_a_blocked_via_with_no_clear_cell_anywhere_is_not_moved_off_the_grid() -> None:
    """A review: with no cell of the wanted clearance, the nearest-clear transform has no
    target and gave cell (row -1, column 0), a point below the grid's corner: the route
    through it went there. There is then no point to pass the via at: no such route."""
    from rvp_pymunk.core.rescue import _nearest_clear
    from rvp_pymunk.core.route import RouteMaps

    grid = rvp.OccupancyGrid(np.ones((20, 20)), 0.1)
    maps = RouteMaps(grid, np.array([0.5, 0.5]), np.array([1.5, 1.5]), 0.2)
    assert _nearest_clear(maps, np.array([[1.0, 1.0]]), 0.3) is None


def test_with_no_route_and_a_curvature_limit_the_paper_alone_is_rounded_off_too(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: the paper's loop run on when no rescue route was found returned its own
    verdict, without the curvature round-off rescue=False runs: over Params.max_curvature it
    said "curvature" where rescue=False rounded the path off and said "safe"."""
    from rvp_pymunk.bench import dataset
    from rvp_pymunk.bench.planners import rvp_params
    from rvp_pymunk.core import planner

    s = dataset.scenario(146, 2026)  # its paper-alone path has a kink of 20 1/m
    gp, grid = s.global_path, s.grid
    p = rvp_params(s).replace(max_curvature=10.0)
    alone = rvp.plan(gp, grid, p.replace(rescue=False))
    monkeypatch.setattr(planner, "rescue_guide", lambda prob: None)
    r = rvp.plan(gp, grid, p)
    assert alone.status is rvp.Status.SAFE and r.status is alone.status and r.safe
    np.testing.assert_array_equal(r.path, alone.path)


def test_a_blocked_via_beyond_max_vias_leaves_the_route_through_the_clear_ones() -> None:
    """A review: MAX_VIAS was checked on every via, those inside the margin too, before the
    route through the clear ones was tried: a serpentine of 32 clear vias (which that route
    follows) and one inside an obstacle got no rescue at all, where it got one before."""
    v = np.zeros((150, 110))
    v[40:43, 94:97] = 1.0  # over the vertex (19, 8.2)
    grid = rvp.OccupancyGrid(v, 0.2)
    gp = np.array([[1 + 18.0 * (k % 2), 1 + 0.8 * k] for k in range(35)])
    prob = Problem(gp, grid, rvp.Params(safety_margin=0.3))
    assert len(via_points(prob)) == MAX_VIAS < len(via_points(prob, blocked=True))
    guide = rescue_guide(prob)
    assert guide is not None and not skips_path(guide.path, prob)


def test_a_vertex_inside_a_wall_is_passed_on_the_side_the_path_comes_from() -> None:
    """The via of a U-turn whose vertex is inside a 0.4 m wall, nearer its far face, was
    moved to the nearest clear cell in a straight line: beyond the wall. The only safe
    answer was then the rescue's route round the wall's end, into the next room and back
    (deviation 658 m^2). It is now moved to the side the path comes from."""
    v = np.zeros((50, 100))
    v[5:45, 50:52] = 1.0  # a wall x = 10 .. 10.4, y = 1 .. 9
    grid = rvp.OccupancyGrid(v, 0.2)
    gp = np.array([[2, 4], [10.3, 5], [2, 6]], float)  # from the left, 0.3 m into the wall
    p = rvp.Params(safety_margin=0.3)
    assert via_points(Problem(gp, grid, p), blocked=True) == [1]
    r = rvp.plan(gp, grid, p)
    assert r.safe and brute_clearance(r.path, grid) >= 0.3 - 1e-9
    assert r.path[:, 0].max() < 10.0  # never beyond the wall
    assert r.deviation < 1.0


def test_a_vertex_on_a_thin_wall_is_passed_on_the_side_the_path_comes_from() -> None:
    """The same with a one-cell wall and the path from the right: the straight-line nearest
    clear cells on both faces are equally far, and the tie went to the left face: the
    rescue's guide went round the wall. It stays on the right now."""
    grid = _wall()
    gp = np.array([[18, 4], [10.1, 5], [18, 6]], float)  # the vertex in the wall's cells
    guide = rescue_guide(Problem(gp, grid, rvp.Params(safety_margin=0.3)))
    assert guide is not None and guide.safe
    assert guide.path[:, 0].min() > 10.2  # right of the wall
    assert np.all(np.abs(guide.path[:, 1] - 5.0) < 1.5)  # not round its ends, y = 3 and 7


def test_a_via_in_an_alcove_is_not_moved_through_its_back_wall() -> None:
    """A via inside the margin at the back of a 0.6 m alcove whose back wall is one cell
    thick: the nearest cell of the wanted clearance in a straight line is in the room behind
    that wall; the nearest on the via's side is at the alcove's mouth."""
    from rvp_pymunk.core.rescue import _nearest_clear
    from rvp_pymunk.core.route import RouteMaps

    v = np.zeros((60, 60))
    v[30, :] = 1.0  # a thin wall y = 6 .. 6.2 between two rooms
    v[24:30, 27] = v[24:30, 31] = 1.0  # the alcove's sides, below it: x 5.6 .. 6.2 free
    grid = rvp.OccupancyGrid(v, 0.2)
    gp = np.array([[3, 2], [5.9, 5.9], [9, 2]], float)
    maps = RouteMaps(grid, gp.min(axis=0), gp.max(axis=0), 0.3)
    straight = _nearest_clear(maps, gp[[1]], 0.5)
    assert straight is not None and straight[0, 1] > 6.2  # beyond the wall: the old choice
    moved = _nearest_clear(maps, gp[[1]], 0.5, gp, [1])
    assert moved is not None
    np.testing.assert_allclose(moved, [[5.9, 4.5]])  # the alcove's mouth
    assert grid.clearance(moved)[0] >= 0.5 - 0.1
