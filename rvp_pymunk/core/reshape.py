"""Algorithm 1 of the paper: one reshaping pass of the viscoelastic string.

:func:`one_pass` is the whole of it, in the paper's order:

1. place the masses along the start path at spacing ``h``, with the violating evaluation
   points ``x_add`` of the previous pass inserted (:func:`place_masses`);
2. build the string: neighbour springs and dampers, anchors solved so that the start is an
   exact equilibrium (paper eq. anchor_calc; :mod:`.string`);
3. integrate ``m x'' + b x' = F_p + F_o`` (paper eq. 1) under the obstacle field
   (eq. obj_force; :mod:`.field`; or, when Algorithm 2 restarts after a failed pass, the
   sided field of :mod:`.sided`) until steady state (:func:`integrate`);
4. fit the smoothing spline through the settled masses and resample it (:mod:`.spline`).

The integration:

- fixed time step ``dt`` (pymunk's integrator is explicit; see :func:`stable_dt`);
- steady state: after ``min(p_min * max_steps, MIN_STEPS_CAP)`` steps (1000 at most),
  every ``|x''| < a_t``;
- divergence: a non-finite or runaway position stops the pass (it is never returned);
- stagnation: masses with clearance ``< d_c`` that have settled are stuck in a local
  minimum of the field (the pushes of the cells around them cancel); a contiguous group of
  them is moved sideways, toward the nearer side where the clearance is enough, and the
  integration goes on (paper: perturb_path). The side is chosen by probing; a tie is broken
  by the seeded generator, so the same input gives the same bits. At most 8 perturbations
  per pass, and none after one that left the string, settled again, no less stuck (as many
  masses too close, the least clearance not better by ``res / 20``).
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .._shared.types import FloatArray
from ..errors import InputError
from .budget import Budget
from .environment import OccupancyGrid
from .field import ObstacleField
from .geometry import arc_length, normals_of
from .metrics import Collision
from .params import MIN_STEPS_CAP, Params
from .problem import ForceFn, Problem, StringModel
from .sided import SidedField, SidedForce
from .spline import fit_resample

__all__ = ["Frame", "Integration", "Observer", "Outcome", "Pass", "check_injection", "integrate", "one_pass",
           "place_masses", "spline_output", "stable_dt"]

log = logging.getLogger(__name__)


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
    """How an integration ended."""

    SETTLED = "settled"
    MAX_STEPS = "max_steps"
    DIVERGED = "diverged"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class Integration:
    """The end of one integration: all masses, steps, how it ended."""

    positions: FloatArray
    steps: int
    outcome: Outcome
    perturbations: int
    dt: float


def check_injection(injection: str) -> None:
    """``injection`` must be ``"batch"`` or ``"callback"`` (:class:`InputError` otherwise)."""
    if injection not in ("batch", "callback"):
        raise InputError(f"injection: expected 'batch' or 'callback', got {injection!r}")


def stable_dt(params: Params, field_stiffness: float) -> float:
    """Time step for the explicit integrator: half the stability limit ``2 / omega_max``.

    ``omega_max^2 = (k_a + 4 k_p + k_field) / m``, where ``k_field`` is the largest
    gradient of the (scaled) obstacle field.
    """
    if params.dt is not None:
        return params.dt
    w = math.sqrt((params.k_a + 4.0 * params.k_p + field_stiffness) / params.mass)
    return 0.5 * 2.0 / w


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
    string: StringModel,
    field: ObstacleField,
    scale: float,
    params: Params,
    grid: OccupancyGrid,
    *,
    rng: np.random.Generator,
    iteration: int = 1,
    observer: Observer | None = None,
    injection: str = "batch",
    budget: Budget | None = None,
    sided: SidedField | None = None,
) -> Integration:
    """Run one pass of Algorithm 1 on ``string`` under ``scale`` times ``field``; or, given
    ``sided`` (``field`` with its zones), under the sided field (:mod:`.sided`). Its steps
    are counted into ``budget``, and it stops (``Outcome.TIMEOUT``) when that is spent."""
    check_injection(injection)
    dt = stable_dt(params, field.stiffness * scale)
    a_t = params.accel_tol if params.accel_tol is not None else 0.0
    d_c = params.safety_margin
    min_steps = min(int(math.ceil(params.min_steps_fraction * params.max_steps)), MIN_STEPS_CAP)
    x0 = string.positions()
    force_fn: ForceFn
    if scale <= 0:
        force_fn = np.zeros_like
    elif sided is not None:
        force_fn = SidedForce(sided, scale, x0)
    else:
        force_fn = lambda p: field.sample(p, scale)  # noqa: E731
    if injection == "callback":
        string.install_callback(force_fn)
    span = float(np.ptp(x0, axis=0).max()) + 1.0
    limit = 1e3 * span
    centre = x0.mean(axis=0)
    x, v_prev = string.state()
    v = v_prev
    perturbations = 0
    max_perturb = 8
    last: tuple[int, float] | None = None
    outcome = Outcome.MAX_STEPS
    step = 0
    steps_left = budget.steps_left() if budget is not None else None
    for step in range(1, params.max_steps + 1):
        if steps_left is not None and step > steps_left:  # a step budget ends exactly
            assert budget is not None
            budget.stopped()
            step -= 1
            outcome = Outcome.TIMEOUT
            break
        if injection == "batch":
            string.step_batch(force_fn, dt, (x, v))
        else:
            string.step_callback(dt)
        x, v = string.state()
        # one reduction finds both a runaway and a non-finite position (NaN < limit is false)
        if not float(np.abs(x - centre).max()) < limit:
            outcome = Outcome.DIVERGED
            break
        if observer is not None:
            observer(
                Frame(iteration, step, np.vstack((string.start, x, string.goal)), string.anchors)
            )
        if step >= min_steps:  # the acceleration is only needed once a steady state may be
            acc = (v - v_prev) / dt
            if float(np.max(np.einsum("ij,ij->i", acc, acc))) < a_t * a_t:
                # settled: stuck masses (too close, not moving) get perturbed, else done
                # a perturbation after which the string settled back no less stuck is not
                # repeated: from the same place it would be the same move, and each one
                # costs a new settling (most of the steps of a stalled pass)
                clr = grid.clearance(x) if len(grid.points) else None
                score = _stuck_score(clr, d_c)
                futile = score is not None and last is not None and (
                    score[0] >= last[0] and score[1] <= last[1] + 0.05 * grid.resolution)
                if perturbations < max_perturb and not futile and _perturb(string, x, clr, grid,
                                                                           d_c, rng):
                    last = score
                    perturbations += 1
                    x, v_prev = string.state()
                    v = v_prev
                    continue
                outcome = Outcome.SETTLED
                break
        v_prev = v
        if budget is not None and step % DEADLINE_EVERY == 0 and budget.spent(step):
            outcome = Outcome.TIMEOUT
            break
    if budget is not None:
        budget.count(step)
    full = np.vstack((string.start, x, string.goal))
    return Integration(full, step, outcome, perturbations, dt)


def _stuck_score(clr: FloatArray | None, d_c: float) -> tuple[int, float] | None:
    """How stuck masses of clearance ``clr`` are: (how many are closer than ``d_c``, the
    least clearance); None when none is (or nothing was sensed)."""
    if clr is None:
        return None
    n = int(np.count_nonzero(clr < d_c))
    return (n, float(clr.min())) if n else None


def _perturb(
    string: StringModel, x: FloatArray, clr: FloatArray | None, grid: OccupancyGrid, d_c: float,
    rng: np.random.Generator,
) -> bool:
    """Move each settled group of too-close masses (``clr``: their clearance, None when
    nothing was sensed) sideways; True if any moved."""
    if clr is None:
        return False
    stuck = clr < d_c
    if not np.any(stuck):
        return False
    full = np.vstack((string.start, x, string.goal))
    normals = normals_of(full)[1:-1]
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


# ---------------------------------------------------------------------------------------
# the pass
# ---------------------------------------------------------------------------------------
def place_masses(path: FloatArray, h: float, extra_s: FloatArray | None = None) -> FloatArray:
    """Resample ``path`` at spacing about ``h``, plus points at arc lengths ``extra_s``
    (Algorithm 2's ``x_add``: more masses where the last pass violated the margin)."""
    s = arc_length(path)
    n = max(3, int(math.ceil(s[-1] / h)) + 1)
    t = np.linspace(0.0, s[-1], n)
    if extra_s is not None and len(extra_s):
        # one inserted mass per half spacing at most, and none on top of a regular one
        gap = s[-1] / (n - 1)
        e = np.unique(np.clip(extra_s, 0.0, s[-1]))
        keep = np.zeros(len(e), dtype=bool)
        last = -np.inf
        for k, v in enumerate(e):
            if v - last >= 0.5 * gap:
                keep[k] = True
                last = v
        e = e[keep][: 3 * n]  # never more than three inserted masses per regular one
        near = np.abs(e[:, None] - t[None, :]).min(axis=1) < 0.25 * gap
        t = np.union1d(t, e[~near])
    out = np.column_stack((np.interp(t, s, path[:, 0]), np.interp(t, s, path[:, 1])))
    out[0], out[-1] = path[0], path[-1]
    return out


@dataclass(frozen=True)
class Pass:
    """The outcome of one pass of Algorithm 1."""

    path: FloatArray
    """The spline-resampled path (the start path if the pass diverged)."""
    curvature: FloatArray
    """Signed curvature at each point of ``path`` [1/m]."""
    masses: FloatArray
    """The masses at the end of the pass, start and goal included."""
    steps: int
    """Integration steps, retries included."""
    outcome: Outcome
    check: Collision
    """The sampled collision check of ``path``."""


DEADLINE_EVERY = 10
"""Steps between two looks at the plan's :class:`~rvp_pymunk.core.budget.Budget` (a step
costs 20-100 us, a look well under 1 us)."""
MAX_RETRIES = 3
"""A pass that diverges is retried with a quarter of the step, at most this many times."""


def one_pass(
    prob: Problem,
    start_path: FloatArray,
    *,
    iteration: int,
    extra_s: FloatArray | None,
    rng: np.random.Generator,
    label: int | None = None,
    observer: Observer | None = None,
    injection: str = "batch",
    budget: Budget | None = None,
    sided: bool = False,
) -> Pass:
    """Algorithm 1 from ``start_path``, with ``a1, a2`` scaled by ``lambda^(iteration-1)``.

    ``label`` is the iteration number the observer's frames carry (Algorithm 2 counts the
    rescue's passes on), ``iteration`` by default. ``sided``: under the sided field
    (:mod:`.sided`) instead of the paper's.
    """
    p = prob.params
    lam = p.decay ** (iteration - 1)
    a1 = p.obstacle_radius * lam
    scale = p.obstacle_gain * lam
    masses = place_masses(start_path, p.spacing, extra_s)
    fld = prob.field(a1)
    steps = 0
    run: Integration | None = None
    for attempt in range(MAX_RETRIES):
        pp = p if attempt == 0 else p.replace(dt=(run.dt if run else 1.0) * 0.25)
        string = prob.string(masses, pp, pooled=attempt == 0)
        run = integrate(
            string, fld, scale, pp, prob.grid, rng=rng,
            iteration=label if label is not None else iteration,
            observer=observer, injection=injection, budget=budget,
            sided=prob.sided(a1) if sided else None,
        )
        steps += run.steps
        if run.outcome is not Outcome.DIVERGED:
            break
        log.warning("pass %d diverged at dt=%.3g s; retrying with a smaller step", iteration, run.dt)
    assert run is not None
    if run.outcome is Outcome.DIVERGED:
        return Pass(start_path, np.zeros(len(start_path)), masses, steps, run.outcome,
                    prob.check(start_path, exact=False))
    path, kappa, chk = spline_output(prob, run.positions, exact=False)
    return Pass(path, kappa, run.positions, steps, run.outcome, chk)


def spline_output(prob: Problem, masses: FloatArray, *, exact: bool
                  ) -> tuple[FloatArray, FloatArray, Collision]:
    """The output of a settled string: the smoothing spline through the ``masses``, evenly
    resampled, with its curvature and collision check (sampled or ``exact``). Smoothing may
    cut a corner the masses kept: then the masses are interpolated instead."""
    p = prob.params
    path, kappa = fit_resample(masses, p.out_spacing, smoothing=p.smoothing,
                               scale=prob.grid.resolution)
    chk = prob.check(path, exact=exact)
    if p.smoothing > 0 and chk.collides:
        alt, alt_k = fit_resample(masses, p.out_spacing, smoothing=0.0)
        alt_chk = prob.check(alt, exact=exact)
        if not alt_chk.collides:
            path, kappa, chk = alt, alt_k, alt_chk
    return path, kappa, chk
