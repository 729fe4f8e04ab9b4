"""tools/yardstick.py integrates the very model of ``core/string.py``, step for step.

Every speed ratio of the docs is the planner's time over this yardstick's on the same
scenarios, so a yardstick that integrated another model (fewer steps to settle, or more)
would bias every ratio. It used to add the spring forces after pymunk's absolute damping,
which damps them in Chipmunk (the springs' impulses come in the pre-step, before the
velocity update), and ran one Jacobi sweep of the dampers where pymunk runs two
Gauss-Seidel ones: its plans took about twice the planner's steps.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
from rvp_pymunk.core.string import String

TOOLS = Path(__file__).resolve().parents[1] / "tools"


def _tool(name: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(name, TOOLS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, mod)
    spec.loader.exec_module(mod)
    return mod


ys = _tool("yardstick")


def _chain(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n)
    x0 = np.column_stack((10.0 * t, np.sin(3.0 * t)))
    return x0, x0[1:-1] + rng.normal(0.0, 0.3, (n - 2, 2))


@pytest.mark.parametrize("kw", [
    {}, {"anchors": False}, {"link_damping": 0.0}, {"zeta": 0.3, "omega": 2.0},
    {"mass": 3.0, "anchor_ratio": 0.5, "pretension": 0.2},
])
def test_the_yardstick_moves_as_the_pymunk_string(kw: dict[str, Any]) -> None:
    p = rvp.Params(safety_margin=0.3, **kw).resolve(0.2)
    x0, moved = _chain(15, 1)
    a, b = String(x0, p), ys.NumpyString(x0, p)
    a.set_positions(moved)
    b.set_positions(moved)

    def force(q: np.ndarray) -> np.ndarray:  # a smooth position-dependent push
        return np.column_stack((0.1 * np.sin(q[:, 1]), 0.3 * np.cos(q[:, 0])))

    for dt in [0.3] * 40 + [0.1] * 40:
        a.step_batch(force, dt)
        b.step_batch(force, dt)
        xa, va = a.state()
        xb, vb = b.state()
        assert np.abs(xa - xb).max() < 1e-9
        assert np.abs(va - vb).max() < 1e-9


def test_the_yardstick_runs_as_many_solver_iterations_as_the_string() -> None:
    p = rvp.Params().resolve(0.2)
    assert String(_chain(5, 0)[0], p).space.iterations == ys.ITERATIONS


def test_a_plan_on_the_yardstick_is_the_planners_plan() -> None:
    """Same steps, same path to rounding: a ratio of times is a ratio of the same work."""
    sc = dataset.scenario(0, 7, dataset.ScenarioConfig(
        map_size=(12.0, 12.0), path_length=(8.0, 8.0), clutter=(3, 6)))
    p = rvp.Params(safety_margin=sc.safety_margin, seed=sc.seed)
    a = rvp.plan(sc.global_path, sc.grid, p)
    b = rvp.plan(sc.global_path, sc.grid, p, model=ys.NUMPY_MODEL)
    assert (a.steps, a.status) == (b.steps, b.status)
    assert np.allclose(a.path, b.path, atol=1e-9)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 64, 1000])
def test_the_chain_sweep_is_the_sequential_recurrence(n: int) -> None:
    rng = np.random.default_rng(n)
    a, b = rng.normal(size=n), rng.uniform(-0.6, 0.6, n)
    want, prev = np.empty(n), 0.0
    for i in range(n):
        prev = want[i] = a[i] + (b[i] * prev if i else 0.0)
    assert np.allclose(ys.gauss_seidel_chain(a, b), want, rtol=1e-12, atol=1e-14)
