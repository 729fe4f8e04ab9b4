"""Regressions found reviewing the changes after 1bd6270."""

from __future__ import annotations

import numpy as np

from rvp_pymunk.core.environment import OccupancyGrid
from rvp_pymunk.online.prefix import retreat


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
