"""Regressions found reviewing the changes after 1bd6270."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from rvp_pymunk.core.environment import OccupancyGrid
from rvp_pymunk.io.laser import LaserLog, Scan
from rvp_pymunk.online.prefix import retreat
from rvp_pymunk.online.replay import _front_laser


def test_retreat_moves_on_a_grid_of_squares() -> None:
    # one occupied cell; the pose 0.15 m from its square, 0.255 m from its centre: backing
    # straight away gains clearance and passes nothing, as on a grid of centres
    v = np.zeros((20, 20))
    v[10, 10] = 1
    pose = np.array([2.35, 2.15])
    for cells in ("centres", "squares"):
        g = OccupancyGrid(v, 0.2, cells=cells)
        move = retreat(pose, g, 0.3)
        assert move.shape == (2, 2), cells
        assert g.clearance(move[1:])[0] > g.clearance(pose[None])[0]
        assert g.polyline_clearance(move) >= g.clearance(pose[None])[0] - 1e-9


def _scan(k: int, frame: str) -> Scan:
    return Scan(index=k, stamp=float(k), pose=np.zeros(3), angle_min=0.0,
                angle_increment=0.1, ranges=np.ones(3), range_max=5.0,
                kind="LaserScan", frame_id=frame)


def test_front_laser_names_the_laser_kept(caplog: pytest.LogCaptureFixture) -> None:
    # the first scan is of laser "b", the most of laser "a": "a" is kept, and the warning
    # must not call the dropped "b" scans "other frames than the first laser"
    log_ = LaserLog(source="two.bag", scans=(_scan(0, "b"), _scan(1, "a"), _scan(2, "a")))
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.online.replay"):
        front = _front_laser(log_)
    assert [s.frame_id for s in front.scans] == ["a", "a"]
    text = caplog.text
    assert "1 scans" in text and "'a'" in text
    assert "first laser" not in text
