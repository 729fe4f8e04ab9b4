"""The bags ``rvp replay --bag`` and ``rvp convert`` write, against what ROS tools take from
them, after a review: a LaserScan's ``angle_max`` off the last beam by a float32 step, a
replay's bag showing a laser's no-echo readings as returns (``rvp convert`` hid them), the
scans of a bag's two lasers written in one tf frame."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_bag_pose import bag, scan, tf
from test_rosbag import keep_topics

from rvp_pymunk.cli import main
from rvp_pymunk.io.carmen import read_carmen
from rvp_pymunk.io.laser import OTHER_SKIPPED, LaserLog, one_laser
from rvp_pymunk.io.rosbag import read_laser_bag
from rvp_pymunk.io.rosbag_write import convert, write_bag

LIDAR = Path(__file__).resolve().parents[1] / "scenes" / "lidar"


def raw(bag: Path, topic: str) -> list[Any]:
    """The messages of ``topic`` as a ROS tool deserialises them."""
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        return [r.deserialize(data, c.msgtype) for c, _, data in
                r.messages([c for c in r.connections if c.topic == topic])]


@pytest.mark.parametrize("name", sorted(p.name for p in LIDAR.glob("*.log.gz")))
def test_angle_max_is_the_last_beam_of_every_shipped_log(tmp_path: Path, name: str) -> None:
    """A reader that counts the beams from the angles (laser_geometry and many others:
    round((angle_max - angle_min) / angle_increment) + 1) gets len(ranges), in float64 and in
    float32 arithmetic; and angle_max is the float32 nearest to the last beam's angle from the
    float32 angle_min and angle_increment (float32 arithmetic put it a step off for the
    freiburg, orebro and seattle lasers: 1.5707964 for 1.5707963 at orebro's 181st beam)."""
    log = read_carmen(LIDAR / name)
    seen: dict[tuple[int, float, float], Any] = {}
    for s in log.scans:  # one scan of each beam layout of the log
        seen.setdefault((len(s.ranges), s.angle_min, s.angle_increment), s)
    bag = write_bag(tmp_path / "run", LaserLog(name, tuple(seen.values())))
    msgs = raw(bag, "/scan")
    assert len(msgs) == len(seen)
    for m in msgs:
        n = len(m.ranges)
        amin, amax, inc = (np.float32(v) for v in (m.angle_min, m.angle_max, m.angle_increment))
        assert (float(amin), float(amax), float(inc)) == (m.angle_min, m.angle_max,
                                                          m.angle_increment)  # float32 values
        assert round((float(amax) - float(amin)) / float(inc)) + 1 == n
        assert round(float((amax - amin) / inc)) + 1 == n  # a C++ reader's float arithmetic
        assert amax == np.float32(float(amin) + (n - 1) * float(inc))


def sick_log(folder: Path) -> Path:
    """A CARMEN log of a SICK in 8 m mode: 10 of its 100 beams read 8.191 m (no echo)."""
    rows = []
    for k in range(12):
        r = [2.0 + 0.01 * b for b in range(90)] + [8.191] * 10
        rows.append(f"FLASER 100 {' '.join(map(repr, r))} {0.5 * k} 0.0 0.0 {0.5 * k} 0.0 0.0 "
                    f"{float(k)} host {float(k)}")
    src = folder / "sick.log"
    src.write_text("\n".join(rows) + "\n")
    return src


def test_a_replay_bag_hides_no_echo_readings_as_convert_does(tmp_path: Path) -> None:
    """rvp replay --bag wrote LaserScans of range_max 40 m, so RViz2 drew the 8.191 m
    no-echo readings as a wall; its LaserScans now show the range_max rvp convert gives the
    same log (just below 8.191 m), and reading the bag back still gives the log's scans,
    their own range_max included."""
    src = sick_log(tmp_path)
    assert main(["replay", str(src), "--out", str(tmp_path / "out"), "--lookahead", "2",
                 "--bag"]) == 0
    bag = tmp_path / "out" / "replay_bag"
    shown = {m.range_max for m in raw(bag, "/scan")}
    converted = {m.range_max for m in raw(convert(src, tmp_path / "conv"), "/scan")}
    assert shown == converted and len(shown) == 1
    (top,) = shown
    assert top < np.float32(8.191) and top >= 8.18  # the real returns (to 2.89 m) stay below
    for m in raw(bag, "/scan"):
        r = np.asarray(m.ranges)
        assert np.count_nonzero(r > top) == 10  # the no-echo readings: beyond range_max
    log, back = read_carmen(src), read_laser_bag(bag)
    assert len(back) == len(log)
    for s, t in zip(log.scans, back.scans, strict=True):
        assert (s.index, s.stamp, s.kind, s.range_min, s.range_max) == (
            t.index, t.stamp, t.kind, t.range_min, t.range_max)
        assert s.ranges.tobytes() == t.ranges.tobytes()
        assert s.pose.tobytes() == t.pose.tobytes()


Z = (0.0, 0.0, 0.0)


def two_laser_bag(path: Path) -> Path:
    """A robot bag whose front and rear lasers publish on one topic, at the same stamps:
    base_link moves along y = 2, laser_front 0.3 m ahead, laser_rear 0.4 m behind facing back."""
    msgs: list[tuple[str, Any]] = [
        ("/tf_static", tf((0.0, "base_link", "laser_front", (0.3, 0.0, 0.0), Z),
                          (0.0, "base_link", "laser_rear", (-0.4, 0.0, 0.0), (0.0, 0.0, math.pi))))]
    msgs += [("/tf", tf((t, "map", "base_link", (t, 2.0, 0.0), Z))) for t in (1.0, 2.0, 3.0, 4.0)]
    for t in (1.5, 2.5, 3.5):
        msgs += [("/scan", scan(t, "laser_front")), ("/scan", scan(t, "laser_rear"))]
    return bag(path, msgs)


def test_a_replay_of_two_lasers_on_one_topic_plans_one_in_its_own_frame(tmp_path: Path) -> None:
    """A bag's front and rear lasers on one topic: the replay planned both, along a
    trajectory zigzagging between their poses, and wrote them all in frame ``laser``. It now
    replays the laser with the most scans (of equals the first seen), the others counted,
    and its bag keeps that laser's own frame on /scan, /tf and /odom, so that a reader of
    those standard topics alone places every scan where the replay had it."""
    src = two_laser_bag(tmp_path / "robot")
    both = read_laser_bag(src)
    assert [s.frame_id for s in both.scans] == ["laser_front", "laser_rear"] * 3
    out = tmp_path / "out"
    assert main(["replay", str(src), "--out", str(out), "--lookahead", "0.5", "--bag"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["skipped_messages"][OTHER_SKIPPED] == 3
    front = [s for s in both.scans if s.frame_id == "laser_front"]
    recs = [json.loads(line) for line in (out / "replay.jsonl").read_text().splitlines()]
    assert recs and {r["scan"] for r in recs} <= {s.index for s in front}
    written = out / "replay_bag"
    want = ["laser_front"] * 3
    assert [m.header.frame_id for m in raw(written, "/scan")] == want
    assert [m.transforms[0].child_frame_id for m in raw(written, "/tf")] == want
    assert [m.child_frame_id for m in raw(written, "/odom")] == want
    std = read_laser_bag(keep_topics(written, tmp_path / "std", {"/scan", "/tf"}))
    assert std.pose_source == "tf:map->laser_front"
    np.testing.assert_allclose(std.trajectory, np.array([s.pose for s in front]), rtol=0,
                               atol=1e-9)
    back = read_laser_bag(written)  # our own topics: the same scans, frames included
    assert [s.frame_id for s in back.scans] == want
    assert back.trajectory.tobytes() == np.array([s.pose for s in front]).tobytes()


def test_one_laser_keeps_the_most_numerous_frame() -> None:
    """:func:`one_laser` on frames: the most scans win, of equals the first seen; a log of one
    frame (or of none, CARMEN's) is the same object."""
    from dataclasses import replace

    lg = read_carmen(LIDAR / "aces-corrected.log.gz")
    assert one_laser(lg) is lg
    frames = ["b", "a", "a", "b", "c", "a"]
    scans = tuple(replace(s, frame_id=f) for s, f in zip(lg.scans[:6], frames, strict=True))
    kept = one_laser(LaserLog("x", scans))
    assert [s.frame_id for s in kept.scans] == ["a", "a", "a"]
    assert kept.skipped[OTHER_SKIPPED] == 3
    tie = one_laser(LaserLog("x", scans[:4]))
    assert [s.frame_id for s in tie.scans] == ["b", "b"]


def test_a_carmen_log_keeps_its_laser_and_rear_laser_frames(tmp_path: Path) -> None:
    """A CARMEN log names no frame: its scans are written in ``laser`` and ``rear_laser`` by
    their kind, as before, and read back without one; a scan's frame ``map`` (the poses'
    own) is never used for a laser."""
    from dataclasses import replace

    lg = read_carmen(LIDAR / "aces-corrected.log.gz")
    kinds = ["FLASER", "RLASER", "FLASER"]
    scans = tuple(replace(s, kind=k) for s, k in zip(lg.scans[:3], kinds, strict=True))
    scans = (*scans, replace(lg.scans[3], frame_id="map"))
    written = write_bag(tmp_path / "run", LaserLog("two.log", scans))
    assert [m.header.frame_id for m in raw(written, "/scan")] == [
        "laser", "rear_laser", "laser", "laser"]
    assert [s.frame_id for s in read_laser_bag(written).scans] == ["", "", "", "map"]
