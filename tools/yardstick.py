"""The numpy yardstick: the same string model integrated with plain vectorised numpy.

Every speed figure of the project is also reported as a ratio against this integrator,
measured in the same run on the same scenarios (tools/bench_speed.py). It is a drop-in
for :class:`rvp_pymunk.string.String` (same methods :func:`rvp_pymunk.stepping.integrate`
uses), so a whole plan can run on it through the planner's model argument:

    from yardstick import NUMPY_MODEL
    rvp.plan(path, grid, params, model=NUMPY_MODEL)

The model is the one pymunk integrates, in Chipmunk's order (``cpSpaceStep``): positions
first (``x += v dt``); then the springs' impulses at the new positions (the links and the
anchor tethers, ``cpDampedSpring``'s pre-step), *before* the velocity update, so that
pymunk's absolute damping ``v *= exp(-b dt / m)`` damps them too; then the velocity update
with the obstacle force (``v = v damping + f dt / m``); then ``ITERATIONS`` Gauss-Seidel
sweeps of the link dampers along the chain (each moves a link's relative normal velocity
the share ``1 - exp(-b_link dt k)`` of its way to the sweep's target, ``k`` the link's
inverse masses, as ``cpDampedSpring``'s ``applyImpulse``), each sweep solved at once as the first-order
recurrence it is along the chain (:func:`gauss_seidel_chain`). Tethers have no damper. The
trajectories agree with pymunk's to rounding (``tests/test_yardstick.py``), so the yardstick
does the same work as the planner's string, in numpy.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from rvp_pymunk import Model, Params
from rvp_pymunk.core.string import equilibrium, link_forces

FloatArray = NDArray[np.float64]


class NumpyString:
    """Same interface as :class:`rvp_pymunk.string.String`, integrated in numpy."""

    def __init__(self, x0: FloatArray, params: Params, *, anchor_path: FloatArray | None = None):
        if len(x0) < 3:
            raise ValueError("String: need at least 3 points (one movable)")
        self.params = params
        eq = x0 if anchor_path is None else anchor_path
        self.n = len(x0)
        self.rest, self.anchors = equilibrium(eq, params)
        self.start = np.array(x0[0], dtype=np.float64)
        self.goal = np.array(x0[-1], dtype=np.float64)
        self._x = np.array(x0, dtype=np.float64)  # all points, ends fixed
        self._v = np.zeros_like(self._x)
        self._decay = None
        b_link = params.link_damping if params.link_damping is not None else params.damping
        self._b_link = b_link
        self.movable = range(self.n - 2)

    def reset(self, x0: FloatArray, *, anchor_path: FloatArray | None = None) -> None:
        self.__init__(x0, self.params, anchor_path=anchor_path)  # type: ignore[misc]

    def state(self) -> tuple[FloatArray, FloatArray]:
        return self._x[1:-1].copy(), self._v[1:-1].copy()

    def positions(self) -> FloatArray:
        return self._x.copy()

    def set_positions(self, x: FloatArray) -> None:
        self._x[1:-1] = x

    def install_callback(self, force_fn: Callable[[FloatArray], FloatArray]) -> None:
        raise NotImplementedError("the yardstick has only the batched injection")

    def step_callback(self, dt: float) -> None:
        raise NotImplementedError("the yardstick has only the batched injection")

    def step_batch(self, force_fn: Callable[[FloatArray], FloatArray], dt: float,
                   state: object = None) -> None:
        p = self.params
        x, v = self._x, self._v
        x[1:-1] += v[1:-1] * dt
        # the springs' pre-step impulses, at the new positions, before the velocity update
        f = link_forces(x, self.rest, p.k_p)[1:-1]
        if p.anchors:
            f += p.k_a * (self.anchors - x[1:-1])
        v[1:-1] += f * (dt / p.mass)
        # the velocity update: absolute damping (space.damping ** dt), then the obstacle force
        v[1:-1] = v[1:-1] * math.exp(-p.damping * dt / p.mass) + force_fn(x[1:-1]) * (dt / p.mass)
        # the link dampers: ITERATIONS Gauss-Seidel sweeps along the chain
        d = np.diff(x, axis=0)
        length = np.hypot(d[:, 0], d[:, 1])
        n = d / np.where(length > 0, length, math.inf)[:, None]  # Chipmunk: 0 for a 0 link
        inv_m = np.full(self.n, 1.0 / p.mass)
        inv_m[[0, -1]] = 0.0
        k = inv_m[:-1] + inv_m[1:]
        coef = (1.0 - np.exp(-self._b_link * dt * k)) / k  # v_coef * nMass
        # body i's impulse from link i - 1 changes link i's relative velocity by g_i j_{i-1}
        g = np.zeros(len(k))
        g[1:] = np.einsum("ij,ij->i", n[1:], n[:-1]) * inv_m[1:-1]
        target = np.zeros(len(k))
        for _ in range(ITERATIONS):
            base = np.einsum("ij,ij->i", v[1:] - v[:-1], n)
            j = gauss_seidel_chain((target - base) * coef, coef * g)
            prev = np.concatenate(([0.0], j[:-1]))
            target = base - g * prev + j * k  # vrn + v_damp, as Chipmunk keeps it
            imp = j[:, None] * n
            v[:-1] -= imp * inv_m[:-1, None]
            v[1:] += imp * inv_m[1:, None]
        v[[0, -1]] = 0.0


ITERATIONS = 2
"""Solver iterations per step: ``space.iterations`` of :class:`rvp_pymunk.core.string.String`."""


def gauss_seidel_chain(a: FloatArray, b: FloatArray) -> FloatArray:
    """``j`` with ``j_0 = a_0`` and ``j_i = a_i + b_i j_{i-1}``: one Gauss-Seidel sweep
    along a chain, solved in ``O(log N)`` vectorised steps (a doubling scan over the affine
    maps ``j -> a_i + b_i j``), stopped once the products of ``b`` are below rounding.

    >>> gauss_seidel_chain(np.array([1.0, 1.0, 1.0]), np.array([0.0, 0.5, 0.5])).tolist()
    [1.0, 1.5, 1.75]
    """
    a, b = np.array(a, dtype=np.float64), np.array(b, dtype=np.float64)
    b[:1] = 0.0
    s = 1
    while s < len(a) and np.any(np.abs(b[s:]) > 1e-20):
        a[s:] = a[s:] + b[s:] * a[:-s]
        b[s:] = b[s:] * b[:-s]
        b[:s] = 0.0
        s *= 2
    return a


NUMPY_MODEL = Model(string=NumpyString)
"""The planner's model with the yardstick string: ``rvp.plan(..., model=NUMPY_MODEL)``."""
