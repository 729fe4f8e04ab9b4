"""The drive's tracker (:mod:`rvp_pymunk.online.tracking`): what moves is tracked from scan to
scan and predicted ahead; what stands still, seen from a moving laser, is never predicted
to move; and in the shipped person scene prediction turns a collision into a clear pass."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rvp_pymunk import OccupancyGrid
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.moving import MovingCircle
from rvp_pymunk.online.lidar import LaserModel
from rvp_pymunk.online.tracking import Tracker

RES = 0.1
LASER = LaserModel(beams=360, max_range=8.0, range_min=0.05)


def _free(w: int = 120, h: int = 80) -> OccupancyGrid:
    return OccupancyGrid(np.zeros((h, w)), RES)


def test_a_walker_is_tracked_and_predicted_where_it_will_be() -> None:
    world = _free()
    walker = MovingCircle(0.3, start=[6.0, 1.5], velocity=[0.0, 1.0], name="walker")
    tr = Tracker(world)  # the prior is the empty map: the walker is unexplained
    pose = np.array([3.0, 4.0, 0.0])
    moving_seen = 0
    for k in range(12):
        t = 0.1 * k
        pred = tr.update(LASER.scan(world, pose, [walker], t=t, index=k), t)
        moving = [x for x in tr.tracks if x.moving]
        if k == 0:
            assert len(pred) == 0 and not moving   # one sighting: no velocity yet
        if not moving:
            continue
        moving_seen += 1
        (track,) = moving
        assert track.velocity is not None
        assert np.hypot(*(track.velocity - [0.0, 1.0])) < 0.25
        # every predicted point lies on the walker where it will be (its surface, shifted)
        taus = tr.step * np.arange(1, 11)
        per = len(track.points)
        assert len(pred) == per * len(taus)
        for i, tau in enumerate(taus):
            centre = walker.position(t + tau)
            d = np.hypot(*(pred[i * per:(i + 1) * per] - centre).T)
            assert np.all(np.abs(d - 0.3) < 0.05 + 0.25 * tau)
    assert moving_seen >= 9   # from the second or third scan on


@settings(max_examples=20, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), beams=st.sampled_from([90, 180, 360, 720]),
       fov=st.sampled_from([90.0, 180.0, 360.0]), noise=st.sampled_from([0.0, 0.005, 0.02]),
       spin=st.booleans())
def test_a_static_world_seen_from_a_moving_laser_is_never_predicted_to_move(
        seed: int, beams: int, fov: float, noise: float, spin: bool) -> None:
    # new boxes the prior does not have, passed by a laser on a curve (or turning in place):
    # its view of each box changes (new faces, centroids that jump), but their returns are
    # not where the last scan's beams passed, so nothing is predicted; with range noise, at
    # the documented free_tol of 4 sigma (at least 0.05 m)
    rng = np.random.default_rng(seed)
    v = np.zeros((80, 120))
    for _ in range(int(rng.integers(2, 7))):
        i, j = int(rng.integers(0, 70)), int(rng.integers(0, 110))
        v[i:i + int(rng.integers(1, 10)), j:j + int(rng.integers(1, 10))] = 1.0
    world = OccupancyGrid(v, RES)
    laser = LaserModel(beams=beams, fov=math.radians(fov), max_range=8.0, range_min=0.05,
                       noise=noise, seed=seed)
    tr = Tracker(_free(), free_tol=max(0.05, 4.0 * noise))
    speed, turn = float(rng.uniform(0.5, 2.0)), float(rng.uniform(-0.8, 0.8))
    if spin:
        speed, turn = 0.0, float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 3.0))
    x, y, th = 1.0, float(rng.uniform(1.0, 7.0)), float(rng.uniform(-math.pi, math.pi))
    for k in range(25):
        if world.clearance(np.array([[x, y]]))[0] < 0.4 or not (0 < x < 12 and 0 < y < 8):
            break
        t = 0.1 * k
        pred = tr.update(laser.scan(world, (x, y, th), t=t, index=k), t)
        assert len(pred) == 0 and not any(a.moving for a in tr.tracks)
        th = math.remainder(th + turn * 0.1, 2.0 * math.pi)
        x, y = x + speed * 0.1 * math.cos(th), y + speed * 0.1 * math.sin(th)


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, math.pi, -math.pi + 1e-3])
@pytest.mark.parametrize(("fov", "f32"), [(90.0, False), (180.0, False), (360.0, False),
                                          (360.0, True)])
def test_a_walker_is_seen_moving_at_any_heading_and_field_of_view(heading: float, fov: float,
                                                                 f32: bool) -> None:
    # the bearing of a return is measured from the previous scan's first beam, wrapped (a
    # heading near pi used to leave half of a partial view, and float32 beam spacings, as
    # ROS writes them, part of a full one, blind to motion)
    world = _free()
    laser = LaserModel(beams=181 if fov < 360 else 360, fov=math.radians(fov), max_range=8.0,
                       range_min=0.05)
    pose = np.array([3.0, 4.0, heading])
    ahead = pose[:2] + 2.5 * np.array([math.cos(heading), math.sin(heading)])
    side = np.array([-math.sin(heading), math.cos(heading)])
    walker = MovingCircle(0.3, start=(ahead - 1.2 * side).tolist(), velocity=side.tolist())
    tr = Tracker(world)
    moving = 0
    for k in range(12):
        scan = laser.scan(world, pose, [walker], t=0.1 * k, index=k)
        if f32:
            scan = dataclasses.replace(scan, angle_increment=float(np.float32(
                scan.angle_increment)), angle_min=float(np.float32(scan.angle_min)))
        tr.update(scan, 0.1 * k)
        moving += any(x.moving for x in tr.tracks)
    assert moving >= 8


def test_a_one_beam_laser_gives_no_motion_evidence_and_no_warning() -> None:
    world = _free()
    one = LaserModel(beams=1, max_range=8.0, range_min=0.05)
    walker = MovingCircle(0.3, start=[6.0, 4.0], velocity=[1.0, 0.0])
    tr = Tracker(world)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in range(4):
            tr.update(one.scan(world, (3.0, 4.0, 0.0), [walker], t=0.1 * k), 0.1 * k)
    assert not any(x.moving for x in tr.tracks)


def test_a_sweep_ends_before_it_reaches_the_vehicle() -> None:
    # a walker heading straight for the laser: its predicted sweep stops short of it, so the
    # vehicle's own position is never made invalid by a prediction
    world = _free()
    walker = MovingCircle(0.3, start=[7.0, 4.0], velocity=[-1.5, 0.0])
    tr = Tracker(world)
    pose = np.array([4.0, 4.0, 0.0])
    cut = 0
    for k in range(8):
        t = 0.1 * k
        free = tr.update(LASER.scan(world, pose, [walker], t=t, index=k), t)
        pred = tr.predicted(clear_of=(pose[:2], 0.5))
        if len(pred):
            assert np.hypot(*(pred - pose[:2]).T).min() >= 0.5
        # the sweep is cut exactly when, uncut, it would reach into that radius
        reaches = bool(len(free)) and np.hypot(*(free - pose[:2]).T).min() < 0.5
        assert (len(free) > len(pred)) == reaches
        cut += reaches
    assert cut > 0


def test_what_the_prior_explains_is_not_tracked() -> None:
    v = np.zeros((80, 120))
    v[30:50, 60:62] = 1.0  # a wall in the stale map and in the world
    world = OccupancyGrid(v, RES)
    tr = Tracker(world)
    tr.update(LASER.scan(world, (3.0, 4.0, 0.0)), 0.0)
    assert tr.tracks == []


def test_the_same_scans_give_the_same_tracks() -> None:
    world = _free()
    walker = MovingCircle(0.3, start=[6.0, 1.5], velocity=[0.0, 1.0])
    outs = []
    for _ in range(2):
        tr = Tracker(world)
        outs.append([tr.update(LASER.scan(world, (3.0, 4.0, 0.0), [walker], t=0.1 * k), 0.1 * k)
                     for k in range(5)])
    for a, b in zip(*outs, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(("kw", "name"), [({"link": 0.0}, "link"), ({"horizon": -1.0}, "horizon"),
                                          ({"step": math.nan}, "step"),
                                          ({"min_free": True}, "min_free"),
                                          ({"window": 1}, "window"), ({"window": 2.5}, "window"),
                                          ({"explained": math.nan}, "explained"),
                                          ({"explained": -0.1}, "explained"),
                                          ({"horizon": 0.05, "step": 0.1}, "horizon")])
def test_bad_tracker_settings_are_refused_by_name(kw: dict, name: str) -> None:
    with pytest.raises(InputError, match=f"Tracker.{name}"):
        Tracker(_free(), **kw)


def test_time_must_go_forward() -> None:
    world = _free()
    tr = Tracker(world)
    scan = LASER.scan(world, (3.0, 4.0, 0.0))
    tr.update(scan, 1.0)
    with pytest.raises(InputError, match=r"after 1\.0"):
        tr.update(scan, 1.0)


@pytest.mark.slow
def test_prediction_keeps_the_margin_from_the_person_in_the_shipped_scene() -> None:
    from pathlib import Path

    from rvp_pymunk.io.scenes import load_scene
    from rvp_pymunk.online.drive import drive

    scene = load_scene(Path(__file__).parents[1] / "scenes" / "drive_depot_person.toml")
    kw = {"speed": 1.0, "rate": 10.0, "sensor_range": 5.0, "lookahead": 8.0}
    seen = drive(scene, **kw, predict=False)
    ahead = drive(scene, **kw)
    assert seen.moving[0]["collision"] and seen.moving[0]["closest_approach"] < 0.3
    assert ahead.reached_goal and not ahead.collision
    assert ahead.moving[0]["closest_approach"] >= scene.params.safety_margin


def _prev(tr: Tracker, ranges: np.ndarray, inc: float, range_min: float = 0.0,
          range_max: float = 200.0) -> None:
    """Make ``ranges`` the tracker's previous scan, from the origin, beam 0 along +x."""
    from rvp_pymunk.io.laser import Scan

    tr._scan = Scan(0, 0.0, np.zeros(3), 0.0, inc, ranges, range_min, range_max)


def test_the_beams_either_side_of_a_bearing_past_the_last_beam_are_the_last_and_the_first() -> None:
    # a full turn whose 360 beams span a little less than 2 pi: a bearing between the last
    # beam and beam 0 lies between those two, not between beams 0 and 1
    tr = Tracker(_free())
    inc = 2 * math.pi / 360.4
    p = 2.0 * np.array([[math.cos(360.2 * inc), math.sin(360.2 * inc)]])
    r = np.full(360, 100.0)
    r[1] = 0.5
    _prev(tr, r, inc)
    assert tr.in_free_space(p).tolist() == [True]
    r = np.full(360, 100.0)
    r[359] = 0.5
    _prev(tr, r, inc)
    assert tr.in_free_space(p).tolist() == [False]


def test_a_beam_without_a_known_reach_is_no_evidence_of_free_space() -> None:
    # NaN and a return below range_min (something at the laser) say nothing of what lies
    # beyond; no return (inf) is free up to range_max
    tr = Tracker(_free())
    inc = 2 * math.pi / 8
    p = np.array([[1.0, 0.0]])    # on beam 0, between beams 7 and 0 / 0 and 1: beams 0, 1
    for r0, free in ((np.nan, False), (0.01, False), (np.inf, True), (5.0, True), (0.9, False)):
        r = np.full(8, 5.0)
        r[0] = r0
        _prev(tr, r, inc, range_min=0.05, range_max=8.0)
        assert tr.in_free_space(p).tolist() == [free], r0


@pytest.mark.parametrize("field", ["angle_min", "angle_increment"])
def test_a_scan_of_non_finite_geometry_is_refused_by_name(field: str) -> None:
    world = _free()
    scan = dataclasses.replace(LASER.scan(world, (3.0, 4.0, 0.0)), **{field: math.nan})
    with pytest.raises(InputError, match="must be finite"):
        Tracker(world).update(scan, 0.0)


def test_the_settings_are_by_name_only() -> None:
    with pytest.raises(TypeError):
        Tracker(_free(), 2.0)  # type: ignore[misc]
    assert Tracker(_free(), horizon=2.0).horizon == 2.0
    assert "tracks" not in {f for f in Tracker.__init__.__code__.co_varnames}
