"""Fixes from a user-level review of ``rvp drive`` and the ``Replanner``: one collision
definition for static and moving obstacles, exact closest approach, projection of a far
pose, the goal tolerance, start/goal on the true map, a read-only global path, argument
checks, the lidar's beam layout."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rvp_pymunk import OccupancyGrid, Params
from rvp_pymunk.cli import main
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.moving import MovingCircle
from rvp_pymunk.io.scenes import load_scene
from rvp_pymunk.online.drive import GOAL_TOLERANCE, MAX_CYCLES, closest_approach, drive
from rvp_pymunk.online.lidar import LaserModel
from rvp_pymunk.online.replanner import Replanner

_SCENE = """
name = "review"
[environment]
kind = "shapes"
extent = [0.0, 20.0, 0.0, 10.0]
resolution = 0.1
{shapes}
[drive]
start = [1.0, 5.0]
goal = [{goal}]
{drive}
[params]
safety_margin = 0.3
"""


def _write(tmp_path: Path, shapes: str = "", drive: str = "", goal: str = "19.0, 5.0",
           name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(_SCENE.format(shapes=shapes, drive=drive, goal=goal))
    return p


def _dense_oracle(timed: np.ndarray, m: MovingCircle, n: int = 200_001) -> tuple[float, float]:
    t = np.linspace(timed[0, 0], timed[-1, 0], n)
    x = np.interp(t, timed[:, 0], timed[:, 1])
    y = np.interp(t, timed[:, 0], timed[:, 2])
    c = np.array([m.position(ti) for ti in t])
    d = np.hypot(x - c[:, 0], y - c[:, 1]) - m.radius
    k = int(np.argmin(d))
    return float(d[k]), float(t[k])


# 1: a mover within the margin is a collision, as a static obstacle is

def test_a_mover_closer_than_the_margin_is_a_collision(tmp_path: Path) -> None:
    p = _write(tmp_path, drive="""[[drive.moving]]
name = "m"
radius = 0.4
start = [12.0, 5.0]
velocity = [-2.0, 0.0]
""")
    # a vehicle that reacts to where the mover is only (no prediction) lets it come near
    rep = drive(load_scene(p), max_cycles=400, predict=False)
    (m,) = rep.moving
    assert 0.0 <= m["closest_approach"] < 0.3    # near, not inside: 0.077 m in the review
    assert m["collision"] and not m["contact"]
    assert rep.collision
    assert main(["drive", str(p), "--out", str(tmp_path / "o"), "--no-predict"]) == 1
    d = json.loads((tmp_path / "o" / "drive.json").read_text())
    assert d["predict"] is False and d["collision"]
    # predicting where it goes (the default), the vehicle gets out of its way in time
    ahead = drive(load_scene(p), max_cycles=400)
    assert ahead.reached_goal and not ahead.collision
    assert ahead.moving[0]["closest_approach"] >= 0.3


# 2: a waypoint turn-around between two time stamps is not cut

def test_closest_approach_sees_a_turn_between_stamps(tmp_path: Path) -> None:
    p = _write(tmp_path, drive="rate = 1.0\n")
    m = MovingCircle(0.3, waypoints=[[1.5, 7.3], [1.5, 5.1]], speed=4.4, loop=True)
    # the vehicle still at the start for 1 s, stamped at 0 and 1 s; the mover is at its
    # turn-around (1.5, 5.1) at t = 0.5 s and back at (1.5, 7.3) at t = 1 s
    timed = np.array([[0.0, 1.0, 5.0], [1.0, 1.0, 5.0]])
    d, when = closest_approach(timed, m)
    assert d == pytest.approx(math.hypot(0.5, 0.1) - 0.3, abs=1e-12)
    assert when == pytest.approx(0.5, abs=1e-12)
    od, _ = _dense_oracle(timed, m)
    assert d <= od + 1e-12 and od - d < 1e-6
    # the review's run: the mover in the scene
    rep = drive(load_scene(p), rate=1.0, moving=[m], max_cycles=30)
    got = rep.moving[0]["closest_approach"]
    od, _ = _dense_oracle(rep.timed, m)
    assert got <= od + 1e-12 and od - got < 1e-3   # the oracle's spacing: 7e-4 m of motion
    assert got < -0.19 and rep.moving[0]["contact"]


@pytest.mark.parametrize("seed", range(5))
def test_closest_approach_is_exact_on_random_piecewise_linear_motions(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.2, 1.0, 12)])
    timed = np.column_stack((t, np.cumsum(rng.normal(0, 0.5, (13, 2)), axis=0)))
    m = MovingCircle(0.2, waypoints=rng.normal(0, 1.0, (4, 2)), speed=float(rng.uniform(1, 5)),
                     loop=bool(seed % 2))
    d, when = closest_approach(timed, m)
    od, _ = _dense_oracle(timed, m)
    assert d <= od + 1e-12 and od - d < 1e-4
    x = np.interp(when, timed[:, 0], timed[:, 1])
    y = np.interp(when, timed[:, 0], timed[:, 2])
    assert math.hypot(x - m.position(when)[0], y - m.position(when)[1]) - 0.2 == pytest.approx(
        d, abs=1e-9)


def test_breakpoints_are_the_waypoint_arrivals() -> None:
    m = MovingCircle(0.3, waypoints=[[0, 0], [2, 0], [2, 1]], speed=1.0, loop=True)
    # lap: 2 + 1 + sqrt(5)
    lap = 3.0 + math.sqrt(5.0)
    np.testing.assert_allclose(m.breakpoints(0.0, lap + 2.5), [2.0, 3.0, lap, lap + 2.0])
    stop = MovingCircle(0.3, waypoints=[[0, 0], [2, 0]], speed=2.0)
    assert stop.breakpoints(0.0, 5.0).tolist() == [1.0]
    assert MovingCircle(0.3, start=(0, 0), velocity=(1, 0)).breakpoints(0.0, 9.0).size == 0


# 3: a first pose far along the path is projected onto the whole path

def test_first_pose_far_along_the_path_does_not_drive_back() -> None:
    grid = OccupancyGrid(np.zeros((50, 150)), 0.2)
    rp = Replanner([[1, 5], [29, 5]], Params(safety_margin=0.3), lookahead=8.0)
    r = rp.update((20.0, 5.0), grid)
    assert rp.progress == pytest.approx(19.0)
    assert r.path[-1][0] == pytest.approx(28.0)     # forward, not back to x = 9
    # a jump later on: from x = 3 to x = 24
    rp2 = Replanner([[1, 5], [29, 5]], Params(safety_margin=0.3), lookahead=8.0)
    rp2.update((3.0, 5.0), grid)
    r2 = rp2.update((24.0, 5.0), grid)
    assert rp2.progress == pytest.approx(23.0) and r2.path[-1][0] > 24.0


def test_windowed_projection_with_a_long_segment() -> None:
    grid = OccupancyGrid(np.zeros((50, 150)), 0.2)
    rp = Replanner([[1, 5], [29, 5]], Params(safety_margin=0.3), lookahead=8.0)
    rp.update((1.0, 5.0), grid)
    rp.update((6.0, 5.5), grid)          # within the lookahead: the windowed projection
    assert rp.progress == pytest.approx(5.0)


# 4: the goal is reached within a fixed tolerance, not half a step

def test_a_long_step_does_not_report_the_goal_early(tmp_path: Path) -> None:
    rep = drive(load_scene(_write(tmp_path)), speed=13.0, rate=1.0, sensor="grid")
    assert rep.reached_goal
    assert float(np.hypot(*(rep.trajectory[-1] - [19.0, 5.0]))) <= GOAL_TOLERANCE


# 5: start or goal in the true map's obstacles; a goal that stays unreachable

@pytest.mark.parametrize(("which", "centre"), [("goal", "19.0, 5.0"), ("start", "1.0, 5.0")])
def test_start_or_goal_in_a_new_obstacle_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                    which: str, centre: str) -> None:
    p = _write(tmp_path, shapes=f"""[[environment.shapes]]
type = "circle"
center = [{centre}]
radius = 0.5
""")
    scene = load_scene(p)
    with pytest.raises(InputError, match=rf"\[drive\]\.{which} .*true map"):
        drive(scene)
    assert main(["drive", str(p), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and which in err[0] and "Traceback" not in err[0]


def test_a_mover_parked_on_the_goal_ends_the_run(tmp_path: Path) -> None:
    p = _write(tmp_path, drive="""speed = 2.0
rate = 5.0
[[drive.moving]]
name = "parked"
radius = 0.4
start = [19.0, 5.0]
velocity = [0.0, 0.0]
""")
    rep = drive(load_scene(p), max_cycles=2000)
    assert not rep.reached_goal
    assert rep.cycles < 2000
    assert rep.outcome.startswith(("no progress", "stalled"))


# 6: the global path is read-only; set_global_path replaces it

def test_global_path_is_read_only_and_set_global_path_resets() -> None:
    grid = OccupancyGrid(np.zeros((50, 150)), 0.2)
    rp = Replanner([[1, 5], [29, 5]], Params(safety_margin=0.3), lookahead=8.0)
    rp.update((1.0, 5.0), grid)
    with pytest.raises(AttributeError):
        rp.global_path = np.array([[1.0, 5.0], [10.0, 8.0], [29.0, 5.0]])  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        rp.global_path[0, 0] = 3.0
    rp.set_global_path([[1, 5], [10, 8], [29, 5]])
    assert rp.progress == 0.0 and rp.last is None and len(rp.global_path) == 3
    r = rp.update((1.0, 5.0), grid)
    assert r.safe
    with pytest.raises(InputError, match="global_path"):
        rp.set_global_path([[1, 5]])


# 7: reroute_after

@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "5"])
def test_reroute_after_must_be_a_positive_integer(bad: object) -> None:
    with pytest.raises(InputError, match="reroute_after"):
        Replanner([[1, 5], [29, 5]], reroute_after=bad)  # type: ignore[arg-type]


def test_reroute_after_accepts_none_and_ints() -> None:
    assert Replanner([[1, 5], [29, 5]], reroute_after=None).reroute_after is None
    assert Replanner([[1, 5], [29, 5]], reroute_after=np.int64(2)).reroute_after == 2  # type: ignore[arg-type]


# 8: a single beam points forward; full-circle layouts are centred on the heading

@pytest.mark.parametrize("fov", [2 * math.pi, math.radians(359), 1.0])
def test_one_beam_points_forward(fov: float) -> None:
    assert LaserModel(beams=1, fov=fov).angles.tolist() == [0.0]


@pytest.mark.parametrize("beams", [2, 3, 4, 5, 360, 361])
def test_full_circle_beams_are_centred_on_the_heading(beams: int) -> None:
    a = LaserModel(beams=beams).angles
    assert np.any(np.abs(a) < 1e-12)                     # one beam along the heading
    np.testing.assert_allclose(np.diff(a), 2 * math.pi / beams)
    assert a.min() >= -math.pi - 1e-12 and a.max() < math.pi
    # symmetric about 0: every beam but one at pi (even counts) has its mirror image
    off = a[np.abs(np.abs(a) - math.pi) > 1e-9]
    np.testing.assert_allclose(np.sort(off), np.sort(-off), atol=1e-12)


# 9: the sensor range must exceed the lidar's least range, named as the user gave it

def test_sensor_range_below_range_min_names_the_option(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _write(tmp_path)
    assert main(["drive", str(p), "--out", str(tmp_path / "o"), "--sensor-range", "1e-9"]) == 2
    err = capsys.readouterr().err
    assert "--sensor-range" in err and "0.05" in err and "range_min" not in err
    with pytest.raises(InputError, match="sensor_range"):
        drive(load_scene(p), sensor_range=0.01)


# 10: --max-cycles is capped as documented

def test_max_cycles_is_capped(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = _write(tmp_path)
    assert main(["drive", str(p), "--out", str(tmp_path / "o"),
                 "--max-cycles", str(MAX_CYCLES + 1)]) == 2
    assert "max-cycles" in capsys.readouterr().err
    with pytest.raises(InputError, match="max_cycles"):
        drive(load_scene(p), max_cycles=MAX_CYCLES + 1)


# 11: the beams are bounded: 10^8 beams were OOM-killed after 40 s

def test_beams_are_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rvp_pymunk.io.laser import MAX_BEAMS

    assert MAX_BEAMS == 100_000
    p = _write(tmp_path)
    assert main(["drive", str(p), "--out", str(tmp_path / "o"), "--beams", "100000000"]) == 2
    assert "--beams: must be at most 100000" in capsys.readouterr().err
    big = _write(tmp_path, drive=f"beams = {MAX_BEAMS + 1}", name="big.toml")
    assert main(["drive", str(big), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == (f"rvp: error: {big}: [drive].beams: expected an integer in [1, 100,000], "
                   "got 100001\n")
    assert not (tmp_path / "o").exists()
    with pytest.raises(InputError, match=r"beams: must be an integer in \[1, 100,000\]"):
        LaserModel(beams=MAX_BEAMS + 1)
    assert LaserModel(beams=MAX_BEAMS).beams == MAX_BEAMS


def test_a_first_pose_near_the_start_of_a_loop_keeps_the_loop() -> None:
    """A review: projecting a first pose onto the whole path skipped a patrol loop whose end
    comes back near its start (progress 23.8 of 23.8), and most of an out-and-back path."""
    grid = OccupancyGrid(np.zeros((60, 60)), 0.2, origin=(-2.0, -2.0))
    loop = Replanner([[0, 0], [6, 0], [6, 6], [0, 6], [0, 0.2]], Params(safety_margin=0.3),
                     lookahead=4.0)
    loop.update((0.0, 0.15), grid)
    assert loop.progress < 1.0
    back = Replanner([[0, 0], [8, 0], [8, 1], [0, 1]], Params(safety_margin=0.3),
                     lookahead=4.0)
    back.update((0.5, 0.6), grid)
    assert back.progress < 1.0


def test_a_crawl_toward_the_goal_is_progress(tmp_path: Path) -> None:
    """A review: the 300-cycle rule's fixed 1 cm cut a slow run that was driving straight at
    its goal."""
    from rvp_pymunk.online.drive import NO_PROGRESS_CYCLES

    # 3e-5 m a cycle: 300 cycles close 9 mm, under the old fixed 1 cm
    rep = drive(load_scene(_write(tmp_path, goal="1.025, 5.0")), speed=3e-4, rate=10.0,
                sensor="grid", max_cycles=NO_PROGRESS_CYCLES + 300)
    assert rep.reached_goal and rep.cycles > NO_PROGRESS_CYCLES, rep.outcome


def test_an_update_at_the_goal_says_so() -> None:
    """A review: an update with the pose exactly at the path's end raised 'global_path: need
    at least 2 points', a message about an input the user never gave."""
    grid = OccupancyGrid(np.zeros((50, 150)), 0.2)
    rp = Replanner([[1, 5], [29, 5]], Params(safety_margin=0.3), lookahead=8.0)
    with pytest.raises(InputError, match="is the local goal itself, the end of the global"):
        rp.update((29.0, 5.0), grid)
    assert rp.update((28.5, 5.0), grid).safe  # just short of it: a plan as usual


def test_a_cycle_that_drives_beyond_what_was_sensed_is_warned_about(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """A review drove 30 m per cycle with 8 m of sensor range: the vehicle followed a path
    checked against nothing it had seen and collided (the report said so). It is warned."""
    import logging

    from rvp_pymunk.io.scenes import load_scene
    from rvp_pymunk.online.drive import drive

    scene = load_scene(Path(__file__).parent.parent / "scenes" / "drive_depot.toml")
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.online.drive"):
        drive(scene, speed=30.0, rate=1.0, sensor_range=8.0, max_cycles=1)
    assert "into what it has not sensed" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.online.drive"):
        drive(scene, speed=1.0, rate=10.0, sensor_range=8.0, max_cycles=1)
    assert "not sensed" not in caplog.text


def test_the_grid_sensor_keeps_what_the_checks_measure_to() -> None:
    # a review: sense() rebuilt the known grid from the cells' values, so a true map of
    # exact points (a point cloud, a rotated ROS map) was judged by its cell centres, and a
    # map of squares by the squares' centres: a plan 0.2 m from them was called safe at 0.3
    from rvp_pymunk.online.drive import sense

    pts = OccupancyGrid.from_points([[5.0, 0.201], [15.0, 0.201]], 0.2, origin=(-2.0, -2.0),
                                    shape=(20, 120))
    prior = OccupancyGrid.from_points([[15.0, 0.201]], 0.2, origin=(-2.0, -2.0),
                                      shape=(20, 120))
    seen = sense(pts, prior, np.zeros(2), 8.0)  # the first point in range, the second beyond
    assert seen.sensed == "points"
    np.testing.assert_array_equal(seen.points, [[5.0, 0.201], [15.0, 0.201]])
    r = Replanner([[0.0, 0.0], [9.0, 0.0]], Params(safety_margin=0.3)).update((0.0, 0.0), seen)
    from rvp_pymunk.core.geometry import densify

    near = np.hypot(*(densify(np.asarray(r.path), 1e-3) - [5.0, 0.201]).T).min()
    assert r.safe and near >= 0.3 - 1e-6
    v = np.zeros((20, 120))
    v[11, 35] = 1.0
    sq = OccupancyGrid(v, 0.2, (-2.0, -2.0), cells="squares")
    assert sense(sq, sq, np.zeros(2), 8.0).sensed == "squares"


def test_the_safe_prefix_stops_before_a_dip_between_its_samples() -> None:
    # a review: the prefix was cut at the first sample (res / 2 apart) closer than d_c; a path
    # whose samples all keep d_c but that dips below it between two of them (the exact check
    # made it unsafe) was driven whole
    import dataclasses

    from rvp_pymunk import plan
    from rvp_pymunk.online.drive import _safe_prefix

    grid = OccupancyGrid.from_points([[1.0, 0.299]], 0.2, origin=(-1.0, -1.0), shape=(10, 20))
    free = plan([[0.0, 0.0], [2.0, 0.0]], OccupancyGrid(np.zeros((10, 20)), 0.2, (-1.0, -1.0)))
    path = np.column_stack((np.linspace(0.0, 2.0, 26), np.zeros(26)))  # samples 0.08 m apart
    assert grid.clearance(path).min() >= 0.3 > grid.polyline_clearance(path)
    r = dataclasses.replace(free, path=path, safe=False)
    assert _safe_prefix(r, grid, 0.3) <= 1.0 - 0.3


def test_the_grid_sensor_sees_a_point_beyond_the_raster_within_range() -> None:
    # a review: sense() clipped the range to the raster's diagonal (enough for cells), so a
    # true point beyond the raster but within range was not seen, and the prior's stale one
    # there was kept
    from rvp_pymunk.online.drive import sense

    true = OccupancyGrid.from_points([[-30.0, 0.0]], 0.2, origin=(0.0, 0.0), shape=(20, 20))
    prior = OccupancyGrid.from_points([[-30.0, 1.0]], 0.2, origin=(0.0, 0.0), shape=(20, 20))
    seen = sense(true, prior, np.array([1.0, 1.0]), 100.0)
    np.testing.assert_array_equal(seen.points, [[-30.0, 0.0]])
    far = sense(true, prior, np.array([1.0, 1.0]), 10.0)  # out of range: the prior's
    np.testing.assert_array_equal(far.points, [[-30.0, 1.0]])
