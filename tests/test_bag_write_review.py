"""The bags ``rvp replay --bag`` and ``rvp convert`` write, against what ROS tools take from
them, after a review: a LaserScan's ``angle_max`` off the last beam by a float32 step."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rvp_pymunk.io.carmen import read_carmen
from rvp_pymunk.io.laser import LaserLog
from rvp_pymunk.io.rosbag_write import write_bag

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
