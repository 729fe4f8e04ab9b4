"""Memory that repeated plans must not accumulate (the soak's flat-memory requirement).

pymunk's ``batch.Buffer`` allocates C arrays that nothing frees, so a buffer made per
string leaked C heap for every string built; ``tracemalloc`` cannot see it. The strings
share a few buffers per thread instead: these tests count the buffers made and the pymunk
objects left alive, and check that sharing the buffers changes no trajectory.
"""

from __future__ import annotations

import gc
import threading
from collections.abc import Iterator

import numpy as np
import pymunk
import pymunk.batch as pb
import pytest

import rvp_pymunk as rvp
from rvp_pymunk import Params
from rvp_pymunk.string import String


def _wavy(n: int, shift: float = 0.0) -> np.ndarray:
    t = np.linspace(0, 1, n)
    return np.column_stack((10 * t, 1.5 * np.sin(2 * np.pi * t + shift) + 0.3 * t**2))


def _field(q: np.ndarray) -> np.ndarray:
    return np.column_stack((np.sin(q[:, 1]), np.cos(3 * q[:, 0]) * 0.5))


@pytest.fixture
def buffers_made(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[int]]:
    """A one-element list: how many ``pymunk.batch.Buffer`` were made since the fixture."""
    made = [0]
    init = pb.Buffer.__init__

    def counting(self: pb.Buffer) -> None:
        made[0] += 1
        init(self)

    monkeypatch.setattr(pb.Buffer, "__init__", counting)
    yield made


def _live_pymunk() -> int:
    gc.collect()
    kinds = (pymunk.Space, pymunk.Body, pymunk.Constraint, pymunk.Shape)
    return sum(isinstance(o, kinds) for o in gc.get_objects())


def test_building_and_stepping_strings_makes_no_new_buffers(buffers_made: list[int]) -> None:
    p = Params().resolve(0.2)
    warm = String(_wavy(10), p)  # this thread's shared buffers exist from here on
    warm.step_batch(_field, 0.07)
    before = buffers_made[0]
    for n in range(5, 45, 2):
        s = String(_wavy(n), p)
        s.step_batch(_field, 0.07)
        s.state()
    assert buffers_made[0] == before  # was 3 per string, each never freed


def test_repeated_plans_leave_no_buffers_or_pymunk_objects(
    buffers_made: list[int], one_box: tuple[np.ndarray, rvp.OccupancyGrid]
) -> None:
    path, grid = one_box
    params = Params(safety_margin=0.3)
    first = rvp.plan(path, grid, params)
    assert first.safe
    del first
    live, before = _live_pymunk(), buffers_made[0]
    for _ in range(5):
        r = rvp.plan(path, grid, params)
        assert r.safe
    del r
    assert buffers_made[0] == before
    assert _live_pymunk() <= live


def test_strings_sharing_the_buffers_step_as_if_alone() -> None:
    p = Params().resolve(0.2)
    x_a, x_b = _wavy(25), _wavy(17, shift=0.4)
    alone = {}
    for name, x0 in (("a", x_a), ("b", x_b)):
        s = String(x0, p)
        for _ in range(60):
            s.step_batch(_field, 0.07)
        alone[name] = s.state()
    a, b = String(x_a, p), String(x_b, p)
    for _ in range(60):  # interleaved: the shared force buffer switches every step
        a.step_batch(_field, 0.07)
        b.step_batch(_field, 0.07)
    for name, s in (("a", a), ("b", b)):
        x, v = s.state()
        assert np.array_equal(x, alone[name][0]) and np.array_equal(v, alone[name][1])


def test_a_string_in_another_thread_steps_as_in_this_one() -> None:
    p = Params().resolve(0.2)

    def run() -> tuple[np.ndarray, np.ndarray]:
        s = String(_wavy(21), p)
        for _ in range(60):
            s.step_batch(_field, 0.07)
        return s.state()

    here = run()
    there: list[tuple[np.ndarray, np.ndarray]] = []
    t = threading.Thread(target=lambda: there.append(run()))
    t.start()
    t.join()
    assert len(there) == 1
    assert np.array_equal(here[0], there[0][0]) and np.array_equal(here[1], there[0][1])
