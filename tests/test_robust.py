"""Issue 12: inputs that used to crash, hang or leave half an output set behind."""

from __future__ import annotations

import time

import numpy as np
import pytest

import rvp_pymunk as rvp
from rvp_pymunk.core.params import MAX_STEPS, MIN_STEPS_CAP


def test_max_steps_has_a_documented_bound() -> None:
    with pytest.raises(rvp.ParamsError, match="max_steps: must be <= 1000000"):
        rvp.Params(max_steps=10**9)
    assert rvp.Params(max_steps=MAX_STEPS).max_steps == MAX_STEPS


def test_a_large_max_steps_does_not_force_a_long_wait() -> None:
    v = np.zeros((20, 40))
    v[8:12, 18:22] = 1.0
    grid = rvp.OccupancyGrid(v, resolution=0.25)
    path = [[0.5, 2.5], [9.5, 2.5]]
    t0 = time.perf_counter()
    r = rvp.reshape(path, grid, rvp.Params(max_steps=MAX_STEPS))
    assert time.perf_counter() - t0 < 30
    # the string settles once the capped wait is over, long before max_steps
    assert r.steps < 20 * MIN_STEPS_CAP


def test_default_wait_is_unchanged() -> None:
    p = rvp.Params()
    assert min(int(np.ceil(p.min_steps_fraction * p.max_steps)), MIN_STEPS_CAP) == 30
