"""A review's scenes that loaded but failed late, silently or without naming the key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rvp_pymunk as rvp
from rvp_pymunk.io.moving import MAX_SPEED, MovingCircle
from rvp_pymunk.scenes import load_scene

ENV = ('[environment]\nkind = "shapes"\nextent = [0.0, 20.0, 0.0, 10.0]\nresolution = 0.2\n'
       '[[environment.shapes]]\ntype = "circle"\ncenter = [10.0, 5.0]\nradius = 1.0\n')
DRIVE = "[drive]\nstart = [2.0, 5.0]\ngoal = [18.0, 5.0]\n"
MOVER = "[[drive.moving]]\nradius = 0.3\n"


def _load_fails(tmp_path: Path, text: str, message: str) -> str:
    p = tmp_path / "s.toml"
    p.write_text(text)
    with pytest.raises(rvp.InputError, match=message) as info:
        load_scene(p)
    msg = str(info.value)
    assert msg.startswith(f"{p}: ") and "\n" not in msg
    return msg


@pytest.mark.parametrize(
    ("mover", "message"),
    [
        ("start = [5.0, 5.0]\nvelocity = [1e300, 1e300]\n",
         r"\[drive\]\.moving\[0\]\.velocity: a speed of 1\.41e\+300 m/s is above 1000 m/s"),
        ("waypoints = [[5.0, 8.0], [5.0, 2.0]]\nspeed = 1e154\n",
         r"\[drive\]\.moving\[0\]\.speed: a speed of 1e\+154 m/s is above"),
        ("waypoints = [[5.0, 8.0], [5e10, 2.0]]\nspeed = 1.0\n",
         r"\[drive\]\.moving\[0\]\.waypoints: coordinates must be within \+-1e\+09 m"),
        ("start = [-2e9, 5.0]\nvelocity = [1.0, 0.0]\n",
         r"\[drive\]\.moving\[0\]\.start: coordinates must be within"),
        # 1 um round at 10 m/s: "more than 1e6 laps" came only after the whole drive
        ("waypoints = [[5.0, 8.0], [5.000001, 8.0]]\nspeed = 10.0\nloop = true\n",
         r"\[drive\]\.moving\[0\]: a loop of 2e-06 m at 10 m/s is lapped 5e\+09 times"),
    ],
)
def test_a_mover_out_of_bounds_is_refused_at_load_naming_the_key(
        tmp_path: Path, mover: str, message: str) -> None:
    _load_fails(tmp_path, ENV + DRIVE + MOVER + mover, message)


def test_the_loop_bound_is_the_longest_drive_at_the_scenes_rate(tmp_path: Path) -> None:
    """A 1 cm loop (2 cm round) at 2 m/s: 1e5 laps in 1,000 s at 10 Hz, 1e7 at 0.1 Hz."""
    mover = MOVER + "waypoints = [[5.0, 8.0], [5.01, 8.0]]\nspeed = 2.0\nloop = true\n"
    p = tmp_path / "ok.toml"
    p.write_text(ENV + DRIVE + mover)
    (m,) = load_scene(p).moving
    assert m.laps(1000.0) == pytest.approx(1e5)
    _load_fails(tmp_path, ENV + DRIVE + "rate = 0.1\n" + mover, r"lapped 1e\+07 times")


def test_drive_refuses_a_loop_its_rate_laps_too_often_before_driving(tmp_path: Path) -> None:
    from rvp_pymunk.online.drive import drive

    p = tmp_path / "ok.toml"
    p.write_text(ENV + DRIVE + MOVER + "waypoints = [[5.0, 8.0], [5.01, 8.0]]\nspeed = 2.0\n"
                 "loop = true\n")
    scene = load_scene(p)
    with pytest.raises(rvp.InputError, match=r"\[drive\]\.moving\[0\]: its loop is lapped "
                                             r"1e\+07 times in a drive of 100000 s"):
        drive(scene, rate=0.1, max_cycles=10_000)


def test_moving_circle_bounds_its_speed() -> None:
    ok = MovingCircle(0.3, start=(0.0, 0.0), velocity=(MAX_SPEED, 0.0))
    assert ok.position(2.0).tolist() == [2 * MAX_SPEED, 0.0]
    with pytest.raises(rvp.InputError, match=r"^velocity: "):
        MovingCircle(0.3, start=(0.0, 0.0), velocity=(MAX_SPEED, 1.0))
    assert np.isfinite(ok.position(1e6)).all()


PATH = "[path]\npoints = [[1.0, 2.0], [19.0, 2.0]]\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (ENV + PATH + DRIVE,
         r": \[path\], \[drive\]\.start/goal: give either \[path\] or \[drive\] start and goal"),
        (ENV + PATH + "[drive]\ngoal = [18.0, 8.0]\n", r": \[path\], \[drive\]\.goal: give either"),
        (ENV + "[drive]\ngoal = [18.0, 8.0]\n", r": \[drive\]\.goal: without \[drive\]\.start"),
        (ENV + "[drive]\nstart = [2.0, 8.0]\n", r": \[drive\]\.start: without \[drive\]\.goal"),
    ],
)
def test_path_and_drive_ends_are_one_or_the_other(tmp_path: Path, text: str, message: str
                                                  ) -> None:
    """A review: [path] won and [drive] start/goal (or a lone goal) were dropped silently."""
    _load_fails(tmp_path, text, message)


def test_a_drive_table_without_ends_still_takes_the_path(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text(ENV + PATH + "[drive]\nspeed = 2.0\n")
    assert load_scene(p).global_path[[0, -1]].tolist() == [[1.0, 2.0], [19.0, 2.0]]


def test_drive_start_equal_to_goal_names_the_file_and_drive(tmp_path: Path) -> None:
    """A review: 'start/goal: need at least 2 points, got 1 distinct', without the file."""
    _load_fails(tmp_path, ENV + "[drive]\nstart = [2.0, 5.0]\ngoal = [2.0, 5.0]\n",
                r": \[drive\]\.goal: \[2\.0, 5\.0\] is the same point as \[drive\]\.start")


@pytest.mark.parametrize(("text", "key"), [("seed = -5\n" + ENV + PATH, ": seed: must be >= 0"),
                                           (ENV + PATH + "[params]\nseed = -5\n",
                                            r": \[params\]\.seed: must be >= 0")])
def test_a_bad_seed_names_the_key_it_came_from(tmp_path: Path, text: str, key: str) -> None:
    """A review: a top-level seed = -5 was reported as [params].seed."""
    _load_fails(tmp_path, text, key)


@pytest.mark.parametrize("vertices", ["[[5.0, 5.0], [10.0, 5.0], [15.0, 5.0]]",
                                      "[[0.1, 0.1], [0.2, 0.2], [0.3, 0.3], [0.2, 0.2]]",
                                      "[[3.0, 3.0], [3.0, 3.0], [3.0, 3.0]]"])
def test_a_polygon_of_collinear_vertices_is_refused_naming_the_shape(
        tmp_path: Path, vertices: str) -> None:
    """A review: collinear vertices loaded and silently painted no obstacle."""
    shape = f'[[environment.shapes]]\ntype = "polygon"\nvertices = {vertices}\n'
    _load_fails(tmp_path, ENV + shape + PATH,
                r": \[environment\]\.shapes\[1\]\.vertices: all on one line \(zero area\)")


def test_a_thin_polygon_is_still_a_polygon() -> None:
    from rvp_pymunk.shapes import Polygon

    assert Polygon([(0.0, 0.0), (10.0, 0.0), (5.0, 1e-6)]).area == pytest.approx(5e-6)


@pytest.mark.parametrize(
    ("shape", "why"),
    [
        ('type = "circle"\ncenter = [100.0, 5.0]\nradius = 1.0\n', "lies outside the grid"),
        ('type = "circle"\ncenter = [10.0, 5.0]\nradius = 0.05\n',
         r"covers no cell centre at 0\.2 m cells"),
        ('type = "polygon"\nvertices = [[5.0, 4.0], [6.0, 4.0], [6.0, 6.0], [6.0, 4.0]]\n',
         r"covers no cell centre at 0\.2 m cells"),
    ],
)
def test_a_shape_that_marks_no_cell_is_refused_naming_it(
        tmp_path: Path, shape: str, why: str) -> None:
    """A review: a circle beyond the extent, one smaller than a cell between the centres and
    a polygon folded onto itself marked no cell, so a path through them was called safe."""
    _load_fails(tmp_path, ENV + "[[environment.shapes]]\n" + shape + PATH,
                rf": \[environment\]\.shapes\[1\]: {why}")


def test_a_shape_that_marks_a_cell_loads(tmp_path: Path) -> None:
    """The refusal is about no cell at all: a small circle over one centre is kept."""
    p = tmp_path / "s.toml"
    p.write_text(ENV + '[[environment.shapes]]\ntype = "circle"\ncenter = [10.1, 2.1]\n'
                 'radius = 0.05\n' + PATH)
    grid = load_scene(p).grid
    assert grid.values[10, 50] > 0 and np.count_nonzero(grid.values[:20]) == 1


SCENES = Path(__file__).parent.parent / "scenes"


@pytest.mark.parametrize(("scene", "warned"), [("drive_depot_person", True), ("one_obstacle", False)])
def test_run_warns_that_it_ignores_the_moving_obstacles(
        tmp_path: Path, caplog: pytest.LogCaptureFixture, scene: str, warned: bool) -> None:
    """A review: rvp run on a scene with a person crossing said 'safe', nothing of the person."""
    import logging

    from rvp_pymunk import cli

    with caplog.at_level(logging.WARNING, logger="rvp_pymunk"):
        assert cli.main(["run", str(SCENES / f"{scene}.toml"), "--out", str(tmp_path)]) == 0
    said = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("rvp run plans against the static map only and ignores its 1 moving obstacle"
               in m and "rvp drive runs them" in m for m in said) == warned


def test_a_kernel_too_wide_for_the_margin_names_the_margin(tmp_path: Path) -> None:
    """A review: safety_margin = 100 was told to lower obstacle_radius, decay or spacing."""
    grid = rvp.OccupancyGrid(np.zeros((50, 100)), 0.2)
    with pytest.raises(rvp.RVPError, match=r"^Params\.field_cutoff: .* lower field_cutoff or "
                                           r"what it derives from: safety_margin, ") as info:
        rvp.plan([[1.0, 5.0], [19.0, 5.0]], grid, rvp.Params(safety_margin=100.0))
    assert "\n" not in str(info.value)
