"""The real-time schedule under ``Params.time_budget``: the paper's loop hands over to the
rescue after its share of the budget, a safe route is an answer even when no time is left
for the string, and without a budget nothing changes. The clock is never asserted on: the
share is set to 0 (the hand-over at once) and the deadline forced to pass by a sleep."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import box_grid, dense_clearance

import rvp_pymunk as rvp
from rvp_pymunk.core import planner
from rvp_pymunk.core.problem import Problem
from rvp_pymunk.core.rescue import rescue_guide, tight_route
from rvp_pymunk.core.reshape import DEADLINE_EVERY


@pytest.fixture
def wall() -> tuple[np.ndarray, rvp.OccupancyGrid]:
    # a wall across the chord with a gap above it: the chord collides; the rescue's route
    # goes through the gap and keeps the margin
    grid = box_grid((60, 100), 0.2, [(9.6, 10.4, 0.0, 7.4)])
    return np.array([[1.0, 5.0], [19.0, 5.0]]), grid


def test_the_paper_loop_hands_over_to_the_rescue_after_its_share(monkeypatch, wall) -> None:  # type: ignore[no-untyped-def]
    path, grid = wall
    monkeypatch.setattr(planner, "HANDOVER", 0.0)  # the share is spent before the first look
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, time_budget=1e3))
    first = r.history[0]
    assert not first.rescue and first.outcome == "timeout" and first.steps <= DEADLINE_EVERY
    # the next pass is the rescue's, and it is not cut at the hand-over (only the paper's
    # loop is): the paper's loop ran one (cut) pass only
    assert r.history[1].rescue and r.history[1].outcome != "timeout"
    assert r.rescued and r.safe and r.status is rvp.Status.SAFE
    assert dense_clearance(r.path, grid, 0.01) >= 0.3 - 1e-9
    # no run-on of the paper's loop after the rescue: a pass cut short is no state that
    # rescue=False reaches, so the guarantee is not claimed from it
    assert all(h.rescue for h in r.history[1:])


def test_a_safe_route_is_the_answer_when_no_time_is_left(monkeypatch, wall) -> None:  # type: ignore[no-untyped-def]
    path, grid = wall
    monkeypatch.setattr(planner, "HANDOVER", 0.0)
    budget = 0.05

    def late_guide(prob: Problem):  # type: ignore[no-untyped-def]
        g = rescue_guide(prob)
        time.sleep(budget)  # the deadline passes while the route is made
        return g

    monkeypatch.setattr(planner, "rescue_guide", late_guide)
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, time_budget=budget))
    guide = rescue_guide(Problem(path, grid, rvp.Params(safety_margin=0.3)))
    assert guide.safe
    # the route itself, flagged safe because it is (not a timeout), no string pass after it
    assert r.status is rvp.Status.SAFE and r.safe and r.rescued
    np.testing.assert_array_equal(r.path, guide.path)
    assert dense_clearance(r.path, grid, 0.01) >= 0.3 - 1e-9
    assert not any(h.rescue for h in r.history)
    assert not any(h.outcome == "tighten" for h in r.history)


def test_a_first_pass_past_the_deadline_still_goes_to_the_rescue(monkeypatch, wall) -> None:  # type: ignore[no-untyped-def]
    # the paper's first pass overruns the whole budget (a slow field, say): its unsafe path
    # is no answer while the rescue's route keeps the margin, so the route is made and taken
    path, grid = wall
    budget = 0.02

    def slow(frame) -> None:  # type: ignore[no-untyped-def]
        time.sleep(budget / 4)  # every step of the first pass: past the deadline at step 10

    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, time_budget=budget), observer=slow)
    assert not r.history[0].rescue and r.history[0].outcome == "timeout"
    assert r.rescued and r.safe and r.status is rvp.Status.SAFE
    assert dense_clearance(r.path, grid, 0.01) >= 0.3 - 1e-9


def test_no_budget_and_a_generous_budget_plan_alike(wall) -> None:  # type: ignore[no-untyped-def]
    path, grid = wall
    free = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    loose = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, time_budget=1e3))
    assert free.rescued  # the case the schedule is about
    np.testing.assert_array_equal(free.path, loose.path)
    assert (free.steps, free.iterations) == (loose.steps, loose.iterations)


def test_the_guides_tight_route_is_made_once_on_demand(monkeypatch, wall) -> None:  # type: ignore[no-untyped-def]
    path, grid = wall
    prob = Problem(path, grid, rvp.Params(safety_margin=0.3))
    calls = []
    from rvp_pymunk.core import rescue

    real = rescue.tight_route

    def counted(*a, **k):  # type: ignore[no-untyped-def]
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(rescue, "tight_route", counted)
    g = rescue.rescue_guide(prob)
    assert calls == []
    a = g.anchor
    assert g.anchor is a and calls == [1]
    np.testing.assert_array_equal(a, tight_route(prob))


@pytest.mark.parametrize("budget", [1e-4, 3e-3, 0.02])
def test_a_budgeted_plan_never_claims_more_than_its_path_gives(budget: float) -> None:
    # wherever the clock cuts a plan (it differs from run to run), the flag and the status
    # hold for the path returned: safe only if the dense check keeps the margin, and then
    # the status is safe
    from rvp_pymunk.bench import dataset

    for i in range(6):
        s = dataset.scenario(i, 11)
        r = rvp.plan(s.global_path, s.grid,
                     rvp.Params(safety_margin=s.safety_margin, seed=s.seed, time_budget=budget))
        clear = dense_clearance(r.path, s.grid, 0.01) >= s.safety_margin - 1e-9
        assert not r.safe or clear
        assert r.safe == (r.status is rvp.Status.SAFE)
        if not r.safe:
            assert r.status is not rvp.Status.CURVATURE  # no limit was set
