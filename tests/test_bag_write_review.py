"""The bags ``rvp replay --bag`` and ``rvp convert`` write, against what ROS tools take from
them, after a review: a LaserScan's ``angle_max`` off the last beam by a float32 step, a
replay's bag showing a laser's no-echo readings as returns (``rvp convert`` hid them)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rvp_pymunk.cli import main
from rvp_pymunk.io.carmen import read_carmen
from rvp_pymunk.io.laser import LaserLog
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
