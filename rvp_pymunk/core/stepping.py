"""Algorithm 1: step the string until it settles, with stagnation handling.

- fixed time step ``dt`` (pymunk's integrator is explicit; see :func:`stable_dt`);
- steady state: after ``p_min * max_steps`` steps, every ``|x''| < a_t``;
- divergence: a non-finite or runaway position stops the pass (it is never returned);
- stagnation: masses with clearance ``< d_c`` that have settled are stuck in a local
  minimum of the field (the pushes of the cells around them cancel); a contiguous group of
  them is moved sideways, toward the nearer side where the clearance is enough, and the
  integration goes on (paper: perturb_path). The side is chosen by probing; a tie is broken
  by the seeded generator, so the same input gives the same bits.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .environment import OccupancyGrid
from .field import ObstacleField
from .params import Params
from .string import String

__all__ = ["Frame", "Integration", "Outcome", "integrate", "stable_dt"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Frame:
    """What an observer sees after each step."""

    iteration: int
    """Iteration of Algorithm 2 (1-based)."""
    step: int
    """Step of this pass (1-based)."""
    positions: FloatArray
    """All masses, start and goal included, ``(N, 2)``."""
    anchors: FloatArray
    """The anchor of each interior mass, ``(N - 2, 2)``."""


Observer = Callable[[Frame], None]


class Outcome(enum.Enum):
    SETTLED = "settled"
    MAX_STEPS = "max_steps"
    DIVERGED = "diverged"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class Integration:
    positions: FloatArray
    steps: int
    outcome: Outcome
    perturbations: int
    dt: float


def stable_dt(params: Params, field_stiffness: float) -> float:
    """Time step for the explicit integrator: half the stability limit ``2 / omega_max``.

    ``omega_max^2 = (k_a + 4 k_p + k_field) / m``, where ``k_field`` is the largest
    gradient of the (scaled) obstacle field.
    """
    if params.dt is not None:
        return params.dt
    w = math.sqrt((params.k_a + 4.0 * params.k_p + field_stiffness) / params.mass)
    return 0.5 * 2.0 / w


def _normals(x: FloatArray) -> FloatArray:
    t = np.zeros_like(x)
    t[1:-1] = x[2:] - x[:-2]
    t[0] = x[1] - x[0]
    t[-1] = x[-1] - x[-2]
    t /= np.maximum(np.hypot(t[:, 0], t[:, 1]), 1e-300)[:, None]
    return np.column_stack((-t[:, 1], t[:, 0]))


def _groups(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Runs of True as (start, stop) index pairs."""
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def _probe_side(
    grid: OccupancyGrid, pts: FloatArray, normal: FloatArray, d_c: float, reach: float
) -> tuple[float, float]:
    """Smallest sideways shifts ``(+, -)`` along ``normal`` that give every point of
    ``pts`` clearance ``>= d_c`` (``inf`` when none within ``reach``)."""
    step = 0.5 * grid.resolution
    ts = np.arange(step, reach + step, step)
    out = []
    for sign in (1.0, -1.0):
        cand = pts[None, :, :] + sign * ts[:, None, None] * normal[None, None, :]
        ok = grid.clearance(cand.reshape(-1, 2)).reshape(len(ts), len(pts)).min(axis=1) >= d_c
        idx = np.flatnonzero(ok)
        out.append(float(ts[idx[0]]) if len(idx) else math.inf)
    return out[0], out[1]


def integrate(
    string: String,
    field: ObstacleField,
    scale: float,
    params: Params,
    grid: OccupancyGrid,
    *,
    rng: np.random.Generator,
    iteration: int = 1,
    observer: Observer | None = None,
    injection: str = "batch",
    deadline: float | None = None,
) -> Integration:
    """Run one pass of Algorithm 1 on ``string`` under ``scale`` times ``field``."""
    if injection not in ("batch", "callback"):
        raise ValueError(f"injection: expected 'batch' or 'callback', got {injection!r}")
    dt = stable_dt(params, field.stiffness * scale)
    a_t = params.accel_tol if params.accel_tol is not None else 0.0
    d_c = params.safety_margin
    min_steps = int(math.ceil(params.min_steps_fraction * params.max_steps))
    force_fn = (lambda p: field.sample(p, scale)) if scale > 0 else (lambda p: np.zeros_like(p))
    if injection == "callback":
        string.install_callback(force_fn)
    x0 = string.positions()
    span = float(np.ptp(x0, axis=0).max()) + 1.0
    limit = 1e3 * span
    centre = x0.mean(axis=0)
    x, v_prev = string.state()
    v = v_prev
    perturbations = 0
    max_perturb = 8
    outcome = Outcome.MAX_STEPS
    step = 0
    for step in range(1, params.max_steps + 1):
        if injection == "batch":
            string.step_batch(force_fn, dt, (x, v))
        else:
            string.step_callback(dt)
        x, v = string.state()
        if not (np.all(np.isfinite(x)) and np.abs(x - centre).max() < limit):
            outcome = Outcome.DIVERGED
            break
        if observer is not None:
            observer(
                Frame(iteration, step, np.vstack((string.start, x, string.goal)), string.anchors)
            )
        acc = (v - v_prev) / dt
        v_prev = v
        if step >= min_steps and float(np.max(np.einsum("ij,ij->i", acc, acc))) < a_t * a_t:
            # settled: stuck masses (too close, not moving) get perturbed, else done
            if perturbations < max_perturb and _perturb(string, x, grid, d_c, rng):
                perturbations += 1
                x, v_prev = string.state()
                v = v_prev
                continue
            outcome = Outcome.SETTLED
            break
        if deadline is not None and step % 50 == 0 and time.perf_counter() > deadline:
            outcome = Outcome.TIMEOUT
            break
    full = np.vstack((string.start, x, string.goal))
    return Integration(full, step, outcome, perturbations, dt)


def _perturb(
    string: String, x: FloatArray, grid: OccupancyGrid, d_c: float, rng: np.random.Generator
) -> bool:
    """Move each settled group of too-close masses sideways; True if any moved."""
    if not len(grid.points):
        return False
    clr = grid.clearance(x)
    stuck = clr < d_c
    if not np.any(stuck):
        return False
    full = np.vstack((string.start, x, string.goal))
    normals = _normals(full)[1:-1]
    moved = x.copy()
    reach = 6.0 * d_c + 20.0 * grid.resolution
    any_moved = False
    for a, b in _groups(stuck):
        pts = x[a:b]
        n = normals[a:b].mean(axis=0)
        norm = math.hypot(float(n[0]), float(n[1]))
        if norm < 1e-12:
            continue
        n = n / norm
        plus, minus = _probe_side(grid, pts, n, d_c, reach + float(np.ptp(pts, axis=0).max()))
        if math.isinf(plus) and math.isinf(minus):
            continue
        if plus == minus:
            sign = 1.0 if rng.random() < 0.5 else -1.0
        else:
            sign = 1.0 if plus < minus else -1.0
        shift = min(plus, minus)
        moved[a:b] += sign * shift * n
        any_moved = True
    if any_moved:
        string.set_positions(moved)
    return any_moved
