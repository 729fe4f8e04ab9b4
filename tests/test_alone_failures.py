"""tools/alone_failures.py's classes, on paths whose class is known by construction."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import rvp_pymunk as rvp

_SPEC = importlib.util.spec_from_file_location(
    "alone_failures", Path(__file__).resolve().parents[1] / "tools" / "alone_failures.py")
assert _SPEC is not None and _SPEC.loader is not None
alone = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(alone)


def _grid(boxes: list[tuple[int, int, int, int]]) -> rvp.OccupancyGrid:
    v = np.zeros((60, 100))
    for r0, r1, c0, c1 in boxes:
        v[r0:r1, c0:c1] = 1.0
    return rvp.OccupancyGrid(v, 0.1)


STRAIGHT = np.column_stack((np.linspace(1.0, 9.0, 81), np.full(81, 3.0)))


@pytest.mark.parametrize(("boxes", "kind"), [
    ([(10, 50, 50, 52)], "through"),                 # a wall across the path
    ([(0, 28, 48, 52), (32, 60, 48, 52)], "squeezed"),  # a 0.4 m gap for a 0.3 m margin
    ([(32, 40, 48, 52)], "close"),                   # a block 0.15 m beside the path
])
def test_classes(boxes: list[tuple[int, int, int, int]], kind: str) -> None:
    grid = _grid(boxes)
    got, bad = alone.classify(STRAIGHT, grid, 0.3)
    assert got == kind
    assert len(bad) and np.all(grid.clearance(bad) < 0.3)
