"""``rvp drive --sensor lidar``: scene keys for moving obstacles, a short drive, the safety of
every cycle against the scan's exact points plus the prior, and the closest-approach report."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rvp_pymunk.cli import main
from rvp_pymunk.core.geometry import densify
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.laser import Scan
from rvp_pymunk.io.moving import MovingCircle
from rvp_pymunk.io.scenes import load_scene
from rvp_pymunk.online.drive import closest_approach, drive

_SCENE = """
name = "{name}"
[environment]
kind = "shapes"
extent = [0.0, {width}, 0.0, 6.0]
resolution = 0.1
{boxes}[drive]
start = [{start[0]}, {start[1]}]
goal = [{goal[0]}, {goal[1]}]
speed = 2.0
rate = 5.0
sensor_range = {sensor_range}
lookahead = 6.0
[params]
safety_margin = 0.3
"""
_BOX = """[[environment.shapes]]
type = "box"
center = [{}, {}]
size = [{}, {}]
"""


def _drive_scene(name: str, width: float, boxes: list[tuple[float, float, float, float]],
                 start: tuple[float, float], goal: tuple[float, float],
                 sensor_range: float) -> str:
    """A drive scene on a ``width`` x 6 m shapes map at 0.1 m with boxes ``(cx, cy, w, h)``:
    2 m/s at 5 Hz, a 6 m look-ahead, a 0.3 m margin."""
    return _SCENE.format(name=name, width=width, boxes="".join(_BOX.format(*b) for b in boxes),
                         start=start, goal=goal, sensor_range=sensor_range)


BASE = _drive_scene("small lidar drive", 14.0, [(7.0, 3.0, 1.0, 1.0)], (1.0, 3.0), (13.0, 3.0),
                    4.0)

PERSON = """
[[drive.moving]]
name = "walker"
radius = 0.3
start = [10.5, 0.5]
velocity = [0.0, 0.4]
"""


def _scene(tmp_path: Path, extra: str = "", name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(BASE + extra)
    return p


def test_moving_keys_are_read(tmp_path: Path) -> None:
    s = load_scene(_scene(tmp_path, PERSON + """
[[drive.moving]]
shape = "circle"
radius = 0.5
waypoints = [[2.0, 1.0], [4.0, 1.0]]
speed = 1.0
loop = true
"""))
    a, b = s.moving
    assert a.name == "walker" and a.radius == 0.3
    np.testing.assert_allclose(a.position(2.5), [10.5, 1.5])
    assert b.name == "moving[1]" and b.loop
    np.testing.assert_allclose(b.position(1.0), [3.0, 1.0])
    np.testing.assert_allclose(b.position(3.0), [3.0, 1.0])  # on the way back


@pytest.mark.parametrize(("extra", "key"), [
    ('[[drive.moving]]\nradius = 0.3\nstart = [1, 1]\n', "[drive].moving[0]: give exactly one"),
    ('[[drive.moving]]\nradius = -1\nstart = [1, 1]\nvelocity = [0, 1]\n',
     "[drive].moving[0].radius"),
    ('[[drive.moving]]\nradius = 0.3\nvelocity = [0, 1]\n', "[drive].moving[0].start: missing"),
    ('[[drive.moving]]\nradius = 0.3\nstart = [1, 1]\nvelocity = [0, 1]\nspeed = 1\n',
     "[drive].moving[0].speed"),
    ('[[drive.moving]]\nradius = 0.3\nwaypoints = [[1, 1]]\nspeed = 1\n',
     "[drive].moving[0].waypoints"),
    ('[[drive.moving]]\nradius = 0.3\nwaypoints = [[1, 1], [1, 1]]\nspeed = 1\n',
     "[drive].moving[0].waypoints: all points"),
    ('[[drive.moving]]\nradius = 0.3\nwaypoints = [[1, 1], [2, 1]]\n',
     "[drive].moving[0].speed: missing"),
    ('[[drive.moving]]\nradius = 0.3\nwaypoints = [[1, 1], [2, 1]]\nspeed = 1\nstart = [1, 1]\n',
     "[drive].moving[0].start"),
    ('[[drive.moving]]\nradius = 0.3\nwaypoints = [[1, 1], [2, 1]]\nspeed = 1\nloop = "yes"\n',
     "[drive].moving[0].loop"),
    ('[[drive.moving]]\nshape = "box"\nradius = 0.3\nstart = [1, 1]\nvelocity = [0, 1]\n',
     "[drive].moving[0].shape"),
    ('[[drive.moving]]\nradius = 0.3\nstart = [1, 1]\nvelocity = [0, 1]\nradious = 1\n',
     "[drive].moving[0].radious: unknown key"),
    ('[[drive.moving]]\nradius = 0.3\nstart = [1, 1]\nvelocity = [0, 1]\nname = 3\n',
     "[drive].moving[0].name"),
])
def test_moving_key_errors_name_file_and_key(tmp_path: Path, extra: str, key: str) -> None:
    p = _scene(tmp_path, extra)
    with pytest.raises(InputError, match=None) as exc:
        load_scene(p)
    assert str(exc.value).startswith(f"{p}: {key}"), str(exc.value)


@pytest.mark.parametrize(("line", "key"), [('sensor = "sonar"', "[drive].sensor"),
                                           ("beams = 0", "[drive].beams"),
                                           ("fov = 400", "[drive].fov")])
def test_drive_sensor_key_errors(tmp_path: Path, line: str, key: str) -> None:
    p = tmp_path / "s.toml"
    p.write_text(BASE.replace("lookahead = 6.0", f"lookahead = 6.0\n{line}"))
    with pytest.raises(InputError) as exc:
        load_scene(p)
    assert str(exc.value).startswith(f"{p}: {key}")


def test_grid_sensor_refuses_moving_obstacles(tmp_path: Path) -> None:
    s = load_scene(_scene(tmp_path, PERSON))
    with pytest.raises(InputError, match="lidar"):
        drive(s, sensor="grid", max_cycles=2)
    assert main(["drive", str(_scene(tmp_path, PERSON)), "--out", str(tmp_path / "o"),
                 "--sensor", "grid"]) == 2


def test_lidar_drive_reaches_the_goal_and_every_safe_cycle_is_safe(tmp_path: Path) -> None:
    scene = load_scene(_scene(tmp_path, PERSON))
    prior = scene.stale_grid
    assert prior is not None
    checked: list[tuple[np.ndarray, np.ndarray, float]] = []
    scans: dict[int, np.ndarray] = {}
    predicted: list[int] = []

    def on_scan(cycle: int, scan, movers) -> None:  # type: ignore[no-untyped-def]
        scans[cycle] = scan.points()
        # the returns of the mover lie on its circle at the cycle's time
        c, r = movers[0]
        d = np.hypot(*(scans[cycle] - c).T) - r
        near = np.abs(d) < 0.05
        assert np.all(np.abs(d[near]) < 1e-9)

    def on_cycle(cycle, pose, res, seen) -> None:  # type: ignore[no-untyped-def]
        # the oracle: the prior's occupied cell centres and this cycle's returns, then only
        # the points the tracker predicts for the walker (a safe plan keeps them all)
        pts = np.vstack((prior.cell_points, scans[cycle]))
        np.testing.assert_array_equal(seen.points[:len(pts)], pts)
        predicted.append(len(seen.points) - len(pts))
        if res.safe and len(pts):
            fine = densify(np.asarray(res.path), 0.01)
            a, b = fine[:-1], fine[1:]
            # exact point-segment distances, brute force, of every point to every piece
            ab = b - a
            t = np.clip(np.einsum("ijk,jk->ij", pts[:, None, :] - a[None], ab)
                        / np.maximum(np.einsum("jk,jk->j", ab, ab), 1e-300), 0.0, 1.0)
            q = a[None] + t[..., None] * ab[None]
            dmin = float(np.hypot(*(pts[:, None, :] - q).transpose(2, 0, 1)).min())
            checked.append((pose, np.asarray(res.path), dmin))

    rep = drive(scene, speed=2.0, rate=5.0, sensor_range=4.0, lookahead=6.0, sensor="lidar",
                beams=180, on_cycle=on_cycle, on_scan=on_scan)
    assert rep.reached_goal and rep.sensor == "lidar"
    assert len(checked) > 10
    assert predicted[0] == 0 and max(predicted) > 0   # the walker was predicted once tracked
    d_c = scene.params.safety_margin
    assert min(c[2] for c in checked) >= d_c - 1e-9
    # one definition of a collision: closer than the margin, to static and moving alike
    assert rep.min_clearance >= d_c
    assert rep.collision == any(m["closest_approach"] < d_c for m in rep.moving)
    # the scan's returns are on the squares' edges: the drive keeps the margin to them too
    assert rep.min_clearance_squares <= rep.min_clearance
    assert rep.min_clearance_squares >= d_c - 1e-9


def test_lidar_does_not_see_through_the_box(tmp_path: Path) -> None:
    from rvp_pymunk.online.drive import sense_lidar
    from rvp_pymunk.online.lidar import LaserModel

    scene = load_scene(_scene(tmp_path))
    assert scene.stale_grid is not None
    behind = MovingCircle(0.2, start=(9.0, 3.0), velocity=(0.0, 0.0))
    _, scan = sense_lidar(scene.grid, scene.stale_grid, (3.0, 3.0, 0.0),
                             LaserModel(beams=720, max_range=10.0), [behind])
    pts = scan.points()
    assert np.all(np.hypot(*(pts - [9.0, 3.0]).T) > 0.25)  # hidden behind the box
    assert np.any(np.abs(pts[:, 0] - 6.5) < 1e-9)           # the box's face x = 6.5 is seen


def test_sensed_grid_is_the_prior_the_returns_and_the_predictions(tmp_path: Path) -> None:
    from rvp_pymunk.online.drive import sense_lidar, sensed_grid
    from rvp_pymunk.online.lidar import LaserModel
    from rvp_pymunk.online.tracking import Tracker

    scene = load_scene(_scene(tmp_path, PERSON))
    prior = scene.stale_grid
    assert prior is not None
    laser = LaserModel(beams=360, max_range=8.0)
    a, b = Tracker(prior), Tracker(prior)
    predicted = 0
    for k in range(8):  # the person walks; both trackers see the same scans
        t = 0.1 * k
        grid, scan = sense_lidar(scene.grid, prior, (9.5, 2.0, 0.0), laser, scene.moving, t,
                                 k, a)
        again = sensed_grid(prior, scan, tracker=b, t=t)
        assert np.array_equal(grid.points, again.points)
        assert np.array_equal(grid.values, again.values)
        # every sensed point is a prior cell, a return, or a prediction of the tracker
        known = np.vstack((prior.cell_points, scan.points()))
        assert np.array_equal(grid.points[: len(known)], known)
        assert np.array_equal(grid.points[len(known):], b.predicted())
        predicted += len(b.predicted())
    assert predicted > 0, "the walking person should have been predicted"
    assert np.array_equal(sensed_grid(prior, scan).points,
                          np.vstack((prior.cell_points, scan.points())))


def test_closest_approach_matches_brute_force(tmp_path: Path) -> None:
    scene = load_scene(_scene(tmp_path, PERSON))
    rep = drive(scene, speed=2.0, rate=5.0, sensor_range=4.0, lookahead=6.0, beams=180)
    (m,) = scene.moving
    rec = rep.moving[0]
    got, when = closest_approach(rep.timed, m)
    assert rec["closest_approach"] == pytest.approx(got) and rec["time"] == pytest.approx(when)
    # brute force: the logged trajectory linearly interpolated in time, 20000 samples
    t = np.linspace(rep.timed[0, 0], rep.timed[-1, 0], 20001)
    x = np.interp(t, rep.timed[:, 0], rep.timed[:, 1])
    y = np.interp(t, rep.timed[:, 0], rep.timed[:, 2])
    c = np.array([m.position(ti) for ti in t])
    brute = np.hypot(x - c[:, 0], y - c[:, 1]) - m.radius
    k = int(np.argmin(brute))
    assert got <= brute[k] + 1e-12
    assert brute[k] - got < 2e-3
    assert abs(t[k] - when) < 0.05 or brute[k] - got < 1e-6
    assert rec["collision"] == (got < scene.params.safety_margin)
    assert rec["contact"] == (got < 0)
    # the time column rises by 1 / rate over each cycle, stops included
    assert rep.timed[-1, 0] == pytest.approx(rep.cycles / 5.0)
    assert np.all(np.diff(rep.timed[:, 0]) >= 0)


def test_closest_approach_of_a_crossing() -> None:
    # vehicle along y = 0 at 1 m/s; circle down x = 5 at 1 m/s, centre at (5, 0) at t = 5
    t = np.arange(0, 10.01, 0.5)
    timed = np.column_stack((t, t, np.zeros_like(t)))
    m = MovingCircle(0.3, start=(5.0, 5.0), velocity=(0.0, -1.0))
    d, when = closest_approach(timed, m)
    assert d == pytest.approx(-0.3) and when == pytest.approx(5.0)
    m2 = MovingCircle(0.3, start=(5.0, 6.0), velocity=(0.0, -1.0))  # a second late
    d2, when2 = closest_approach(timed, m2)
    # relative motion (t - 5, 6 - t): least |.| at t = 5.5, sqrt(0.5)
    assert d2 == pytest.approx(math.sqrt(0.5) - 0.3) and when2 == pytest.approx(5.5)


def test_cli_drive_lidar_reports_moving(tmp_path: Path) -> None:
    out = tmp_path / "o"
    rc = main(["drive", str(_scene(tmp_path, PERSON)), "--out", str(out), "--beams", "120",
               "--fov", "270"])
    d = json.loads((out / "drive.json").read_text())
    assert d["sensor"] == "lidar" and d["beams"] == 120 and d["fov_deg"] == 270
    assert rc == (0 if d["reached_goal"] and not d["collision"] else 1)
    (m,) = d["moving"]
    assert m["name"] == "walker" and isinstance(m["closest_approach"], float)


def test_frames_draw_the_mover_and_the_returns(tmp_path: Path) -> None:
    pygame = pytest.importorskip("pygame")
    from rvp_pymunk.viz.frames import LASER, MOVING, DriveRecorder

    scene = load_scene(_scene(tmp_path, PERSON))
    rec = DriveRecorder(scene.grid, scene.global_path, tmp_path / "f", sensor_range=8.0, every=50)
    drive(scene, speed=2.0, rate=5.0, sensor_range=8.0, lookahead=6.0, beams=90,
          max_cycles=3, on_cycle=rec, on_scan=rec.on_scan)
    frames = rec.finish()
    img = pygame.surfarray.array3d(pygame.image.load(str(frames[0])))
    colours = {tuple(int(x) for x in c) for c in np.unique(img.reshape(-1, 3), axis=0)}
    assert LASER in colours and MOVING in colours


def test_drive_frames_are_the_same_bits_on_every_run(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: two identical drives gave different frames and GIFs, each frame printing
    its plan's wall time; they print the plan's steps now. The second run's clock runs ten
    times as fast: its frames are still the same bits."""
    pytest.importorskip("pygame")
    import time as time_mod

    from rvp_pymunk.core import planner as planner_mod
    from rvp_pymunk.viz.frames import DriveRecorder

    scene = load_scene(_scene(tmp_path, PERSON))
    shots = []
    real = time_mod.perf_counter
    for k in range(2):
        if k == 1:
            monkeypatch.setattr(planner_mod.time, "perf_counter", lambda: 10.0 * real())
        rec = DriveRecorder(scene.grid, scene.global_path, tmp_path / f"f{k}", sensor_range=8.0,
                            every=1)
        drive(scene, speed=2.0, rate=5.0, sensor_range=8.0, lookahead=6.0, beams=90,
              max_cycles=3, on_cycle=rec, on_scan=rec.on_scan)
        shots.append([f.read_bytes() for f in rec.finish()])
    assert len(shots[0]) >= 3 and shots[0] == shots[1]


def test_frames_draw_the_predicted_sweep(tmp_path: Path) -> None:
    pygame = pytest.importorskip("pygame")
    from rvp_pymunk.viz.frames import PREDICTED, DriveRecorder

    scene = load_scene(_scene(tmp_path, """
[[drive.moving]]
name = "crosser"
radius = 0.3
start = [4.0, 0.6]
velocity = [0.0, 1.5]
"""))
    prior = scene.stale_grid if scene.stale_grid is not None else scene.grid

    def drawn(predict: bool) -> bool:
        """Whether a frame of the drive shows the predicted sweep's colour."""
        out = tmp_path / ("p" if predict else "n")
        rec = DriveRecorder(scene.grid, scene.global_path, out, sensor_range=4.0, every=1,
                            prior=prior)
        drive(scene, speed=2.0, rate=5.0, sensor_range=4.0, lookahead=6.0, beams=360,
              max_cycles=12, on_cycle=rec, on_scan=rec.on_scan, predict=predict)
        return any(bool(np.all(pygame.surfarray.array3d(pygame.image.load(str(f)))
                               == np.array(PREDICTED), axis=-1).any())
                   for f in rec.finish()[:-1])

    # the walker is tracked within the first cycles: its sweep is drawn, and only then
    assert drawn(True)
    assert not drawn(False)


def test_grid_sensor_frames_draw_no_predictions(tmp_path: Path) -> None:
    # without a tracker the recorder is not told the prior: no sensed cell is drawn as one
    pygame = pytest.importorskip("pygame")
    from rvp_pymunk.viz.frames import PREDICTED

    out = tmp_path / "g"
    assert main(["drive", str(_scene(tmp_path)), "--out", str(out), "--sensor", "grid",
                 "--frames", "--max-cycles", "6"]) in (0, 1)
    frames = sorted((out / "frames").glob("*.png"))
    assert frames
    for f in frames:
        img = pygame.surfarray.array3d(pygame.image.load(str(f))).reshape(-1, 3)
        assert not (img == PREDICTED).all(axis=1).any()


def test_cli_drive_step_budget_is_recorded_and_runs_the_same_twice(tmp_path: Path) -> None:
    p = _scene(tmp_path, PERSON)
    runs = []
    for k in range(2):
        out = tmp_path / f"s{k}"
        assert main(["drive", str(p), "--out", str(out), "--max-cycles", "15",
                     "--step-budget", "40"]) in (0, 1)
        d = json.loads((out / "drive.json").read_text())
        assert d["step_budget"] == 40
        runs.append({k: v for k, v in d.items() if k != "plan_time_s"})
    assert runs[0] == runs[1]   # the same drive, bit for bit in its report, on any machine
    # the scene's [drive] step_budget is the default; a bad one is refused by its key
    q = tmp_path / "q.toml"
    q.write_text(BASE.replace("lookahead = 6.0", "lookahead = 6.0\nstep_budget = 25"))
    assert main(["drive", str(q), "--out", str(tmp_path / "q"), "--max-cycles", "3"]) in (0, 1)
    assert json.loads((tmp_path / "q" / "drive.json").read_text())["step_budget"] == 25
    q.write_text(BASE.replace("lookahead = 6.0", "lookahead = 6.0\nstep_budget = 2.5"))
    with pytest.raises(InputError, match=r"\[drive\]\.step_budget"):
        load_scene(q)
    for bad in ("0", "1.5", "2000000"):
        try:
            rc = main(["drive", str(p), "--out", str(tmp_path / "x"), "--step-budget", bad])
        except SystemExit as exc:  # argparse's refusal
            rc = exc.code
        assert rc == 2
    assert not (tmp_path / "x").exists()


GAP = _drive_scene("a gap too narrow", 12.0,
                   [(6.0, 0.1, 12.0, 0.2), (6.0, 5.9, 12.0, 0.2),   # closed above and below
                    (6.0, 1.4, 0.4, 2.8), (6.0, 4.6, 0.4, 2.8)],    # a wall, a 0.4 m gap
                   (3.0, 3.0), (11.0, 3.0), 5.0)


def test_cli_drive_says_where_no_route_keeps_the_margin(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the wall's gap is 0.4 m wide, under 2 d_c: the vehicle must stop before it, touch
    # nothing, and say where it is blocked: on the wall (every route crosses it, and
    # nothing else comes near a route; the laser has seen only the wall's near face, so the
    # narrowest place may be between two of its returns rather than in the gap)
    p = tmp_path / "gap.toml"
    p.write_text(GAP)
    out = tmp_path / "o"
    rc = main(["drive", str(p), "--out", str(out), "--beams", "180", "--max-cycles", "16"])
    d = json.loads((out / "drive.json").read_text())
    assert rc == 1 and not d["reached_goal"] and not d["collision"]
    assert d["blocked"] is not None and d["blocked"]["clearance"] < 0.3
    assert abs(d["blocked"]["point"][0] - 6.0) < 0.5
    assert "no global route found keeps the 0.3 m margin" in capsys.readouterr().out


def test_cli_drive_time_budget_overrides_the_scene_and_is_recorded(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the scene's [drive] time_budget, else its [params] one, is the default; --time-budget
    # overrides it, reaches the replanner and is recorded; a budget that cannot be met
    # leaves every cycle's flag exact (no collision); a bad one exits 2
    from rvp_pymunk.online import drive as drive_mod

    seen: list[float | None] = []
    real = drive_mod.Replanner

    def spy(*a: object, **k: object) -> object:
        seen.append(k.get("time_budget") or a[1].time_budget)  # type: ignore[attr-defined]
        return real(*a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(drive_mod, "Replanner", spy)
    p = tmp_path / "b.toml"
    p.write_text(BASE.replace("lookahead = 6.0", "lookahead = 6.0\ntime_budget = 0.5"))
    out = tmp_path / "o"
    assert main(["drive", str(p), "--out", str(out), "--max-cycles", "3"]) in (0, 1)
    assert json.loads((out / "drive.json").read_text())["time_budget"] == 0.5 == seen[-1]
    q = tmp_path / "q.toml"
    q.write_text(BASE.replace("safety_margin = 0.3", "safety_margin = 0.3\ntime_budget = 0.25"))
    assert main(["drive", str(q), "--out", str(tmp_path / "q"), "--max-cycles", "3"]) in (0, 1)
    assert json.loads((tmp_path / "q" / "drive.json").read_text())["time_budget"] == 0.25
    assert seen[-1] == 0.25
    rc = main(["drive", str(p), "--out", str(out), "--max-cycles", "12",
               "--time-budget", "1e-6"])
    d = json.loads((out / "drive.json").read_text())
    assert d["time_budget"] == 1e-6 == seen[-1] and not d["collision"] and rc in (0, 1)
    assert main(["drive", str(p), "--out", str(tmp_path / "x"), "--time-budget", "0"]) == 2
    assert not (tmp_path / "x").exists()


def test_sensed_grid_needs_the_time_with_a_tracker(tmp_path: Path) -> None:
    from rvp_pymunk.online.drive import sense_lidar, sensed_grid
    from rvp_pymunk.online.lidar import LaserModel
    from rvp_pymunk.online.tracking import Tracker

    scene = load_scene(_scene(tmp_path))
    assert scene.stale_grid is not None
    _, scan = sense_lidar(scene.grid, scene.stale_grid, (3.0, 3.0, 0.0), LaserModel(beams=90))
    with pytest.raises(InputError, match=r"t \(the scan's time\) is required with a tracker"):
        sensed_grid(scene.stale_grid, scan, tracker=Tracker(scene.stale_grid))


def _no_return() -> Scan:
    return Scan(index=0, stamp=0.0, pose=np.zeros(3), angle_min=0.0, angle_increment=0.1,
                ranges=np.array([np.inf]))


def test_sensed_grid_keeps_the_exact_points_of_a_prior_made_of_points() -> None:
    # the point (5, 0.201) lies in the cell of centre (5.1, 0.3): judged against the centre,
    # the straight path y = 0 keeps 0.3 m, but the prior's point is 0.201 m from it
    from rvp_pymunk import OccupancyGrid, Params
    from rvp_pymunk.online.drive import sensed_grid
    from rvp_pymunk.online.replanner import Replanner

    prior = OccupancyGrid.from_points([[5.0, 0.201]], 0.2, origin=(-2.0, -2.0), shape=(20, 60))
    grid = sensed_grid(prior, _no_return())
    assert grid.sensed == "points"
    np.testing.assert_array_equal(grid.points, prior.points)
    r = Replanner([[0.0, 0.0], [9.0, 0.0]], Params(safety_margin=0.3)).update((0.0, 0.0), grid)
    d = np.hypot(*(densify(np.asarray(r.path), 0.001) - [5.0, 0.201]).T).min()
    assert r.safe and d >= 0.3 - 1e-6


def test_sensed_grid_refuses_a_prior_of_squares() -> None:
    # a grid of exact points cannot hold squares: merging would measure to their centres
    from rvp_pymunk import OccupancyGrid
    from rvp_pymunk.online.drive import sensed_grid

    v = np.zeros((20, 60))
    v[11, 35] = 1.0
    prior = OccupancyGrid(v, 0.2, (-2.0, -2.0), cells="squares")
    with pytest.raises(InputError, match="squares"):
        sensed_grid(prior, _no_return())


def test_python_drive_takes_the_scenes_drive_table(tmp_path: Path) -> None:
    """``drive(load_scene(...))`` drives as the scene's ``[drive]`` table says, as ``rvp
    drive`` does (it took its own defaults: 1 m/s at 10 Hz, an 8 m sensor, where the
    person scene says 5 m); an argument given still wins."""
    extra = "beams = 90\nfov = 270.0\nstep_budget = 150\n"
    text = BASE.replace("lookahead = 6.0\n", "lookahead = 6.0\n" + extra)
    (tmp_path / "s.toml").write_text(text)
    scene = load_scene(tmp_path / "s.toml")
    table = drive(scene, max_cycles=6, predict=False)
    spelled = drive(scene, max_cycles=6, predict=False, speed=2.0, rate=5.0, sensor_range=4.0,
                    lookahead=6.0, beams=90, fov=math.radians(270.0), step_budget=150)
    assert table.trajectory.tobytes() == spelled.trajectory.tobytes()
    assert table.statuses == spelled.statuses
    other = drive(scene, max_cycles=6, predict=False, speed=1.0)
    assert not np.array_equal(other.trajectory[-1], table.trajectory[-1])
    out = tmp_path / "o"
    assert main(["drive", str(tmp_path / "s.toml"), "--out", str(out), "--max-cycles", "6",
                 "--no-predict"]) in (0, 1)
    rec = json.loads((out / "drive.json").read_text())
    assert (rec["speed"], rec["rate"], rec["sensor_range"], rec["lookahead"], rec["beams"],
            rec["fov_deg"], rec["step_budget"]) == (2.0, 5.0, 4.0, 6.0, 90, 270.0, 150)
    assert rec["cycles"] == table.cycles and rec["min_clearance"] == pytest.approx(
        table.min_clearance, abs=1e-12)


def test_drive_json_holds_the_trajectory_its_claims_come_from(tmp_path: Path) -> None:
    """``drive.json``'s ``trajectory`` (``[t, x, y]``) lets a user check the run's claims: its
    static clearance (exact, to the true map's cell centres, brute force here), its closest
    approach to the walker (sampled densely in time), its length and its timing."""
    out = tmp_path / "o"
    main(["drive", str(_scene(tmp_path, PERSON)), "--out", str(out), "--no-predict"])
    rec = json.loads((out / "drive.json").read_text())
    tr = np.array(rec["trajectory"])
    assert tr.shape[1] == 3 and np.all(np.diff(tr[:, 0]) >= 0) and tr[0, 0] == 0.0
    xy = tr[:, 1:]
    seg = np.hypot(*np.diff(xy, axis=0).T)
    assert float(seg.sum()) == pytest.approx(rec["driven_length"], rel=1e-12)
    scene = load_scene(_scene(tmp_path, PERSON))
    i, j = np.nonzero(scene.grid.values > 0)
    cells = scene.grid.origin + (np.column_stack((j, i)) + 0.5) * scene.grid.resolution
    a, b = xy[:-1], xy[1:]
    ab = b - a
    t = np.clip(np.einsum("ijk,jk->ij", cells[:, None, :] - a[None], ab)
                / np.maximum(np.einsum("jk,jk->j", ab, ab), 1e-300), 0.0, 1.0)
    d = np.hypot(*(cells[:, None, :] - (a[None] + t[..., None] * ab[None])).transpose(2, 0, 1))
    assert float(d.min()) == pytest.approx(rec["min_clearance"], abs=1e-9)
    walker = scene.moving[0]
    ts = np.linspace(0.0, tr[-1, 0], 20001)
    pos = np.column_stack((np.interp(ts, tr[:, 0], xy[:, 0]), np.interp(ts, tr[:, 0], xy[:, 1])))
    gap = np.hypot(*(pos - np.array([walker.position(x) for x in ts])).T) - walker.radius
    got = rec["moving"][0]["closest_approach"]
    assert got <= float(gap.min()) + 1e-12 and float(gap.min()) - got < 0.01


@pytest.mark.parametrize("fov", ["wide", None, True, float("nan"), 7.0])
def test_a_bad_field_of_view_is_an_input_error(tmp_path: Path, fov: object) -> None:
    """``drive(..., fov=...)`` or a laser of a field of view that is not a number in
    (0, 2 pi] is an ``InputError`` naming ``fov`` (a string was a bare ``TypeError``)."""
    from rvp_pymunk.online.lidar import LaserModel

    with pytest.raises(InputError, match="fov"):
        LaserModel(fov=fov)  # type: ignore[arg-type]
    if fov is not None:
        with pytest.raises(InputError, match="fov"):
            drive(load_scene(_scene(tmp_path)), fov=fov, max_cycles=1)  # type: ignore[arg-type]
