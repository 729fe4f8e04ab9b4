"""``Params.step_budget``: a plan's work bounded in integration steps, over all its passes.
The invariants: the plan never takes more steps than its budget, the paper's loop hands over
to the rescue within its share, ``safe`` is still exact, and the path does not depend on the
machine's speed (a plan slowed down step by step returns the same bits)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from conftest import box_grid, dense_clearance
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvp_pymunk as rvp
from rvp_pymunk.core import planner
from rvp_pymunk.core.budget import Budget
from rvp_pymunk.errors import ParamsError


def _wall() -> tuple[np.ndarray, rvp.OccupancyGrid]:
    # a wall across the chord with a gap above it: the paper's loop needs many passes, the
    # rescue's route goes through the gap
    grid = box_grid((60, 100), 0.2, [(9.6, 10.4, 0.0, 7.4)])
    return np.array([[1.0, 5.0], [19.0, 5.0]]), grid


def _paper_loop_steps(r: rvp.Result) -> int:
    """Steps of the paper's loop before the first rescued pass."""
    total = 0
    for h in r.history:
        if h.rescue:
            break
        total += h.steps
    return total


@settings(max_examples=20, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(budget=st.integers(1, 2500), curvature=st.sampled_from([None, 0.8, 0.3]))
def test_a_plan_never_takes_more_steps_than_its_budget(budget: int, curvature: float | None) -> None:
    path, grid = _wall()
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, step_budget=budget,
                                        max_curvature=curvature))
    assert r.steps == sum(h.steps for h in r.history)
    assert r.steps <= budget
    # the paper's loop hands over to the rescue within its share
    assert _paper_loop_steps(r) <= max(1, math.floor(planner.HANDOVER * budget))
    # an unmet curvature limit is 'not found' only when the budget did not run out: spent
    # to the last step, it is 'not found in the budget'
    if r.status is rvp.Status.CURVATURE:
        assert r.steps < budget
    if curvature is not None and r.steps == budget and r.safe:
        assert r.status in (rvp.Status.SAFE, rvp.Status.TIMEOUT)
    # the flag is exact whatever the budget cut
    if r.safe:
        assert dense_clearance(r.path, grid, 0.01) >= 0.3 - 1e-9


def test_without_a_limit_the_budget_changes_nothing() -> None:
    path, grid = _wall()
    free = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    roomy = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, step_budget=10 * free.steps))
    assert free.steps > 0
    np.testing.assert_array_equal(roomy.path, free.path)
    assert (roomy.status, roomy.steps, roomy.iterations) == (free.status, free.steps,
                                                             free.iterations)


def test_a_tight_budget_still_gives_the_rescue_route() -> None:
    path, grid = _wall()
    free = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, step_budget=50))
    assert free.steps > 50  # the budget does cut this plan
    assert r.safe and r.rescued and r.steps <= 50
    assert dense_clearance(r.path, grid, 0.01) >= 0.3 - 1e-9


def test_the_path_does_not_depend_on_the_machine_speed() -> None:
    # the same plan with every step slowed down (a loaded machine) gives the same bits
    path, grid = _wall()
    p = rvp.Params(safety_margin=0.3, step_budget=120)
    fast = rvp.plan(path, grid, p)

    def slow(frame) -> None:  # type: ignore[no-untyped-def]
        time.sleep(2e-4)

    slowed = rvp.plan(path, grid, p, observer=slow)
    assert slowed.time_s > fast.time_s  # it really ran slower
    np.testing.assert_array_equal(slowed.path, fast.path)
    assert (slowed.status, slowed.steps, slowed.safe) == (fast.status, fast.steps, fast.safe)
    assert fast.steps <= 120 and any(h.outcome == "timeout" for h in fast.history)


def test_the_budget_counts_every_part_on_one_counter() -> None:
    b = Budget.of(time.perf_counter(), None, 100)
    assert b is not None and Budget.of(0.0, None, None) is None
    share = b.part(0.4)
    assert share.steps == 40 and share.steps_left() == 40
    share.count(30)  # steps of the paper's loop count against the whole budget too
    assert b.used == 30 and b.steps_left() == 70 and not share.spent()
    assert share.spent(pending=10) and not b.spent(pending=10)
    b.count(70)
    assert b.spent() and b.steps_left() == 0
    assert b.left() == (None, 0)


@pytest.mark.parametrize("bad", [0, -5, 2.5, True, "100", 10**7])
def test_a_bad_step_budget_is_refused_by_name(bad) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ParamsError, match="step_budget"):
        rvp.Params(step_budget=bad)


def _review_problem(trial: int, seed: int = 1) -> tuple[np.ndarray, rvp.OccupancyGrid, int,
                                                        float, np.ndarray | None]:
    """Problem ``trial`` of a review's random generator (walls of boxes, a chord, a step
    budget, a curvature limit, sometimes a warm start)."""
    rng = np.random.default_rng(seed)
    for k in range(trial + 1):
        v = np.zeros((50, 100))
        for _ in range(rng.integers(1, 6)):
            i, j = rng.integers(0, 45), rng.integers(15, 85)
            v[i:i + rng.integers(2, 12), j:j + rng.integers(2, 8)] = 1
        g = rvp.OccupancyGrid(v, 0.2)
        path = np.array([[1.0, rng.uniform(2, 8)], [19.0, rng.uniform(2, 8)]])
        if g.clearance(path[[0, -1]]).min() < 0.4:
            continue
        n = int(rng.choice([20, 100, 300, 1000, 3000, 10000, 100000]))
        curv = float(rng.choice([0.3, 0.8, 2.0]))
        init = None
        if rng.random() < 0.3:
            mid = (path[0] + path[1]) / 2 + [0, rng.uniform(-3, 3)]
            init = np.array([path[0], mid, path[1]])
        if k == trial:
            return path, g, n, curv, init
    raise AssertionError("the trial was skipped")


def test_a_cut_run_on_over_the_limit_does_not_replace_a_path_within_it() -> None:
    # the review's case: under a budget of 100 steps the paper's run-on ended 'timeout' with
    # a smaller deviation but a curvature of 3.8 1/m over the 2.0 limit, and replaced the
    # main search's safe path within the limit (1.26 1/m)
    path, grid, _, _, _ = _review_problem(204)
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, step_budget=100, max_curvature=2.0))
    assert r.safe and np.abs(np.asarray(r.curvature)).max() <= 2.0 + 1e-9
    from rvp_pymunk.core.metrics import max_curvature

    assert max_curvature(r.path) <= 2.0
