"""The online replanner as a vehicle drives it: blocked paths, odd inputs (review cases)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from conftest import box_grid

import rvp_pymunk as rvp
from rvp_pymunk.online.drive import _advance, _safe_prefix
from rvp_pymunk.replan import Replanner


def test_a_path_blocked_to_its_end_is_reported_not_refused(
        caplog: pytest.LogCaptureFixture) -> None:
    # a wall covers the global path from 0.6 m ahead of the start to its end (longer than
    # the look-ahead): no clear local goal is left. Driven as `rvp drive` drives (along the
    # safe prefix only), every cycle gives a result (no InputError claiming the vehicle is
    # at the end of its global path), starting at the pose, never called safe when it
    # comes closer than the margin, and once the vehicle has gone as far as it safely can
    # the status says the goal is not clear
    caplog.set_level(logging.ERROR)
    grid = box_grid((50, 150), 0.2, [(1.6, 29.0, 4.6, 5.4)])
    d_c = 0.3
    rp = Replanner([[1.0, 5.0], [29.0, 5.0]], rvp.Params(safety_margin=d_c), lookahead=12.0,
                   reroute_after=None)
    pose = np.array([1.0, 5.0])
    statuses = []
    for _ in range(10):
        r = rp.update(pose, grid)
        statuses.append(r.status)
        assert np.array_equal(r.path[0], pose)
        assert r.safe == (grid.polyline_clearance(r.path) >= d_c)
        allowed = min(0.1, _safe_prefix(r, grid, d_c))
        if allowed > 0:
            pose = _advance(np.asarray(r.path), allowed)[-1]
        assert grid.clearance(pose[None])[0] >= d_c  # it never drove into the margin
    assert statuses[-1] is rvp.Status.INVALID_GOAL


def test_a_lookahead_too_short_for_the_grid_is_named() -> None:
    grid = rvp.OccupancyGrid(np.zeros((20, 60)), 0.2)
    rp = Replanner([[1.0, 2.0], [11.0, 2.0]], lookahead=1e-9)
    with pytest.raises(rvp.InputError, match=r"^lookahead"):
        rp.update((1.0, 2.0), grid)


@pytest.mark.parametrize("pose", ["ab", ("x", 1.0), [[1.0], [2.0, 3.0]], object()])
def test_a_pose_that_is_not_numbers_is_an_input_error(pose: object) -> None:
    rp = Replanner([[0.0, 0.0], [10.0, 0.0]])
    with pytest.raises(rvp.InputError, match=r"^pose"):
        rp.update(pose, rvp.OccupancyGrid(np.zeros((5, 5)), 0.2))  # type: ignore[arg-type]


def test_a_boolean_lookahead_is_refused() -> None:
    with pytest.raises(rvp.InputError, match=r"^lookahead"):
        Replanner([[0.0, 0.0], [10.0, 0.0]], lookahead=True)


_FAR_GOAL = """
name = "far goal"
[environment]
kind = "shapes"
extent = [0.0, 20.0, 0.0, 10.0]
resolution = 0.2
[drive]
start = [1.0, 5.0]
goal = [GOAL, 5.0]
[params]
safety_margin = 0.3
"""


@pytest.mark.parametrize("goal", ["1e200", "1e6"])
def test_a_drive_goal_far_outside_the_map_is_one_error_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], goal: str) -> None:
    # the global plan grew the grid to hold the goal: at 1e200 m numpy's pad failed with a
    # traceback, at 1e6 m it tried a 2.5e8-cell grid (minutes, gigabytes)
    from rvp_pymunk.cli import main

    scene = tmp_path / "far.toml"
    scene.write_text(_FAR_GOAL.replace("GOAL", goal))
    assert main(["drive", str(scene), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rvp: error: start/goal") and "cells" in err[0]
    assert not (tmp_path / "out" / "drive.json").exists()


def test_a_route_is_never_planned_on_a_grid_grown_beyond_the_cell_limit() -> None:
    from rvp_pymunk.core.environment import MAX_CELLS
    from rvp_pymunk.globalplan import global_plan

    grid = rvp.OccupancyGrid(np.zeros((50, 100)), 0.2)
    far = 0.2 * MAX_CELLS / 50 * 2  # twice as many cells as allowed beside the map
    with pytest.raises(rvp.InputError, match=r"^start/goal"):
        global_plan(grid, (1.0, 5.0), (far, 5.0), clearance=0.3)
    near = global_plan(grid, (1.0, 5.0), (30.0, 5.0), clearance=0.3)  # outside, but near
    assert np.array_equal(near[-1], [30.0, 5.0])


def test_the_safe_prefix_keeps_the_margin_before_a_later_collision() -> None:
    # a path that dips below the margin between two samples (0.2985 m from a return at
    # x = 1) and later runs into an obstacle (x = 1.8): the prefix was cut d_c before the
    # first sample closer than d_c only, and went through the dip
    import dataclasses

    from rvp_pymunk import plan

    grid = rvp.OccupancyGrid.from_points([[1.0, 0.2985], [1.8, 0.0]], 0.2, origin=(-1.0, -1.0),
                                         shape=(10, 20))
    free = plan([[0.0, 0.0], [2.0, 0.0]], rvp.OccupancyGrid(np.zeros((10, 20)), 0.2, (-1.0, -1.0)))
    path = np.column_stack((np.linspace(0.0, 2.0, 26), np.zeros(26)))  # samples 0.08 m apart
    r = dataclasses.replace(free, path=path, safe=False)
    cut = _safe_prefix(r, grid, 0.3)
    assert 0.0 < cut < 1.0
    assert grid.polyline_clearance(_advance(path, cut)) >= 0.3


def test_a_retreat_never_passes_through_another_sensed_point() -> None:
    # something walked up to the vehicle from the left (0.2 m) and a return lies 0.21 m to
    # its right: a 0.5 m retreat straight away from the nearest ends 0.29 m from both, a
    # gain, but drove through the right-hand point. A retreat never comes closer to any
    # point than the vehicle was
    from rvp_pymunk.online.drive import _retreat

    pose = np.array([0.0, 0.0])
    seen = rvp.OccupancyGrid.from_points([[-0.2, 0.0], [0.21, 0.0], [0.0, 3.0]], 0.2,
                                         origin=(-2.0, -2.0), shape=(30, 30))
    d = float(seen.clearance(pose[None])[0])
    for step in (0.05, 0.1, 0.5, 2.0):
        move = _retreat(pose, seen, step)
        assert np.array_equal(move[0], pose)
        if len(move) > 1:
            assert seen.clearance(move[-1:])[0] > d
            assert seen.polyline_clearance(move) >= d - 1e-9


@pytest.mark.parametrize(("pose", "ranges"), [
    ((np.nan, 5.0, 0.0), (1.0, 2.0)),
    ((5.0, 5.0, np.inf), (1.0, 2.0)),
    ((5.0, 5.0, 0.0), (1e300, 2.0)),
    ((1e200, 5.0, 0.0), (1.0, 2.0)),
])
@pytest.mark.parametrize("track", [False, True])
def test_a_scan_that_cannot_be_placed_is_an_input_error_naming_it(
        pose: tuple[float, ...], ranges: tuple[float, ...], track: bool) -> None:
    # with the tracker a 1e300 m return overflowed scipy's KD-tree (a bare ValueError);
    # without it a NaN pose was "points: NaN or infinite coordinates", naming no scan
    from rvp_pymunk.io.laser import Scan
    from rvp_pymunk.online.drive import sensed_grid
    from rvp_pymunk.online.tracking import Tracker

    prior = rvp.OccupancyGrid(np.zeros((50, 150)), 0.2)
    scan = Scan(7, 0.0, np.asarray(pose), -np.pi, np.pi, np.asarray(ranges))
    tracker = Tracker(prior) if track else None
    with pytest.raises(rvp.InputError, match=r"^sensed_grid: scan 7: "):
        sensed_grid(prior, scan, tracker=tracker, t=0.0)
    if track:
        with pytest.raises(rvp.InputError, match=r"^Tracker.update: scan 7: "):
            Tracker(prior).update(scan, 0.0)


@pytest.mark.parametrize("sensed", [np.zeros((5, 5)), None, [[0.0, 1.0]]])
def test_a_sensed_environment_that_is_not_a_grid_is_an_input_error(sensed: object) -> None:
    rp = Replanner([[0.0, 0.0], [10.0, 0.0]])
    with pytest.raises(rvp.InputError, match=r"^sensed: expected an OccupancyGrid"):
        rp.update((0.0, 0.0), sensed)  # type: ignore[arg-type]
    assert rp.cycles == 0 and rp.last is None  # nothing of the replanner changed


@pytest.mark.parametrize("params", [{"safety_margin": 0.3}, 0.3])
def test_params_that_are_not_params_are_an_input_error(params: object) -> None:
    with pytest.raises(rvp.InputError, match=r"^params: expected a Params"):
        Replanner([[0.0, 0.0], [10.0, 0.0]], params)  # type: ignore[arg-type]


def test_a_refused_update_leaves_the_replanner_as_it_was() -> None:
    """An update that raises (here a pose at the end of the global path) changes nothing:
    the next update plans as if it had not been made (it had moved the progress along the
    path to the end, so the next pose was planned to the goal from there)."""
    grid = box_grid((40, 120), 0.1, [(5.0, 5.6, 1.6, 2.4)])
    gp = [[0.5, 2.0], [11.5, 2.0]]
    made: list[Replanner] = []
    for refused in (False, True):
        rp = Replanner(gp, rvp.Params(safety_margin=0.3, seed=1), lookahead=4.0)
        rp.update([1.0, 2.0], grid)
        if refused:
            before = (rp.progress, rp.cycles, np.array(rp.last).tobytes())
            with pytest.raises(rvp.InputError, match="the end of the global path"):
                rp.update([11.5, 2.0], grid)
            assert (rp.progress, rp.cycles, np.array(rp.last).tobytes()) == before
        made.append(rp)
    a, b = (rp.update([2.0, 2.0], grid) for rp in made)
    assert np.asarray(a.path).tobytes() == np.asarray(b.path).tobytes()
    assert made[0].progress == made[1].progress < 3.0
