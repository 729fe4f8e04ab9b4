"""The numpy yardstick: the same string model integrated with plain vectorised numpy.

Every speed figure of the project is also reported as a ratio against this integrator,
measured in the same run on the same scenarios (tools/bench_speed.py). It is a drop-in
for :class:`rvp_pymunk.string.String` (same methods :func:`rvp_pymunk.stepping.integrate`
uses), so a whole plan can run on it through the planner's model argument:

    from yardstick import NUMPY_MODEL
    rvp.plan(path, grid, params, model=NUMPY_MODEL)

The model is the one pymunk integrates: positions first (``x += v dt``), then velocities:
absolute damping ``v *= exp(-b dt / m)``, the obstacle force and the spring forces at the
new positions, and the link dampers as an exact exponential decay of each link's relative
normal velocity (one Jacobi sweep where pymunk runs Gauss-Seidel iterations), so the
trajectories agree closely but not bit for bit.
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

    def step_batch(self, force_fn: Callable[[FloatArray], FloatArray], dt: float,
                   state: object = None) -> None:
        p = self.params
        x, v = self._x, self._v
        x[1:-1] += v[1:-1] * dt
        f = np.zeros_like(x)
        f[1:-1] = force_fn(x[1:-1])
        f += link_forces(x, self.rest, p.k_p)
        if p.anchors:
            f[1:-1] += p.k_a * (self.anchors - x[1:-1])
        v[1:-1] = v[1:-1] * math.exp(-p.damping * dt / p.mass) + f[1:-1] * (dt / p.mass)
        # link dampers: exact decay of each link's relative normal velocity
        d = np.diff(x, axis=0)
        n = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-300)[:, None]
        inv_m = np.full(self.n, 1.0 / p.mass)
        inv_m[[0, -1]] = 0.0
        k = inv_m[:-1] + inv_m[1:]
        vrn = np.einsum("ij,ij->i", v[1:] - v[:-1], n)
        j = -vrn * (1.0 - np.exp(-self._b_link * dt * k)) / k
        imp = j[:, None] * n
        v[:-1] -= imp * inv_m[:-1, None]
        v[1:] += imp * inv_m[1:, None]
        v[[0, -1]] = 0.0


NUMPY_MODEL = Model(string=NumpyString)
"""The planner's model with the yardstick string: ``rvp.plan(..., model=NUMPY_MODEL)``."""
