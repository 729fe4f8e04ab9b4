"""The sided field, our departure from the paper: one obstacle, one side of the string.

Inside an obstacle the paper's field points to the obstacle's nearest edge, so it splits a
string that runs along an obstacle: the masses near one end leave on one side, those near
the other end on the other, and the settled string threads the obstacle between its two
bulges. No later pass of Algorithm 2 undoes that, since each starts from the last: on the
bench's first 200 scenarios (``tools/alone_failures.py``), 69 of the 79 failures of
``rescue=False`` ran through an occupied cell.

:class:`SidedForce` is the field with one side per obstacle. Each node of the field carries
a depth weight ``w = max(0, 1 - d / OUTER_CELLS)``, ``d`` its distance in cells to the
nearest occupied cell centre, and a *zone*: the connected group of nodes within
:data:`LABEL_CELLS` of occupied centres it belongs to (:class:`SidedField`). When the string
first touches a zone in a pass, the zone's side ``s`` is the sign of the sum, over the
masses then in it, of the paper's push along each mass's normal: the side the paper's field
favours. From then on a mass of weight ``w`` feels

    ``(1 - w) F(x) + w s |F(x)| n_i``

with ``F`` the paper's field and ``n_i`` the string's normal at mass ``i`` where the pass
started: at an occupied centre (``w = 1``) the paper's magnitude turned to the zone's side,
all the masses of one obstacle to one side, blending into the paper's push across the band
(where the two point opposite ways, ``|1 - 2w| |F|``). ``n_i`` is fixed for the pass, so the
force is a continuous field of each mass's position; a normal taken from the moving string
folded it, and a weight that jumps (a hard edge) left passes that never settled. Where
``w = 0`` it is the paper's field, bit for bit: beyond ``OUTER_CELLS + sqrt(2)`` cells of every
occupied centre (the weight is interpolated between nodes).

Algorithm 2 (:mod:`rvp_pymunk.core.planner`) uses it only where the paper's passes fail.
Without the rescue, when a pass leaves the string through an obstacle, or makes no progress,
the next pass restarts from the global path under the sided field; with the rescue on, the
planner hands over to the rescue there and runs this restart afterwards, when the rescue's
path is safe, keeping whichever deviates less. The depth band was chosen on the
bench's first 200 scenarios (``rescue=False``, colliding ones), with a first version of this
module whose zones lay on the grid's cells rather than the field's nodes: from 0 to 3 cells
97.4 % on the default family and 100 % on the paper-like one; from 1 to 3 cells 98.4 % on both
with more passes that never settled; from 1 to 2 cells 95.8 %; from 0 to 1 cell 75 % (default
family). This module, 0 to 3 cells: 96.9 % and 100 %.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .._shared.types import FloatArray, IntArray
from .environment import OccupancyGrid
from .field import _BILINEAR, STACKED_POINTS, ObstacleField
from .geometry import normals_of

__all__ = ["LABEL_CELLS", "OUTER_CELLS", "SidedField", "SidedForce"]

OUTER_CELLS = 3.0
"""Distance [cells] from an occupied cell centre at which a node's depth weight reaches 0
(linearly from 1 at the centre); between nodes the weight is interpolated."""
LABEL_CELLS = OUTER_CELLS + 1.5
"""Nodes within this many cells of an occupied centre are grouped into zones: a point of
nonzero depth weight has one of its four bilinear nodes within :data:`OUTER_CELLS`, so its
nearest node lies within ``OUTER_CELLS + sqrt(2)``, inside a zone."""


@dataclass(frozen=True)
class SidedField:
    """An obstacle field with the depth weight and zone of each of its nodes.

    The weight rides as a third channel beside the field's two, so one interpolation gives
    a mass its push and its weight (:meth:`sample`)."""

    field: ObstacleField
    stack: FloatArray
    """``(3, H, W)`` on the field's nodes: its ``fx``, ``fy`` and the depth weight ``w``, 1 at
    an occupied cell centre, ``1 - d / OUTER_CELLS`` at ``d`` cells from the nearest, 0
    beyond :data:`OUTER_CELLS`."""
    label: IntArray
    """Zone of each node, ``(H, W)``; 0 outside every zone."""
    _last: FloatArray = dataclasses.field(init=False, repr=False, compare=False)
    """The last node's row and column, ``(2, 1)`` (for :meth:`zone_of`)."""

    def __post_init__(self) -> None:
        h, w = self.label.shape
        object.__setattr__(self, "_last", np.array([[h - 1.0], [w - 1.0]]))

    @classmethod
    def of(cls, field: ObstacleField, grid: OccupancyGrid) -> SidedField:
        """The sided field of ``field``, computed on ``grid`` (its occupied cells)."""
        pad = int(round((grid.origin[0] - field.origin[0]) / field.res))
        occupied = np.pad(grid.values > 0, pad)
        if occupied.shape != field.fx.shape:
            raise ValueError("field: not computed on this grid")
        if np.any(occupied):
            dist = ndimage.distance_transform_edt(~occupied)
        else:
            dist = np.full(occupied.shape, math.inf)
        weight = np.clip(1.0 - dist / OUTER_CELLS, 0.0, 1.0)
        label, _ = ndimage.label(dist < LABEL_CELLS, structure=np.ones((3, 3), dtype=bool))
        stack = np.ascontiguousarray(np.stack((field.fx, field.fy, weight)), dtype=np.float64)
        return cls(field, stack, np.asarray(label, dtype=np.intp))

    @property
    def weight(self) -> FloatArray:
        """The depth weight at each node, ``(H, W)``."""
        out: FloatArray = self.stack[2]
        return out

    def sample(self, points: FloatArray, scale: float
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``scale`` times the field at ``points`` (the same bits as
        :meth:`ObstacleField.sample`), the depth weight there (0 outside the grid), and the
        points' coordinates in nodes, ``(2, N)``, for :meth:`zone_of`."""
        return self._sample(points, scale, None)

    def _sample(self, points: FloatArray, scale: float, buf: FloatArray | None
                ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`sample`; ``buf`` a ``(3, 3 N)`` scratch array whose first row holds the
        channels ``0, 1, 2`` of each point in turn (:meth:`scratch`), or None."""
        fld = self.field
        n = len(points)
        # the same two operations on the same floats as the field's own sampling
        coords = (points[:, ::-1].T - fld.node0) * (1.0 / fld.res)
        if n <= STACKED_POINTS:
            # all three channels of a point side by side: one interpolation call
            c3 = self.scratch(n) if buf is None else buf
            c3[1:].reshape(2, n, 3)[:] = coords[:, :, None]
            out = _BILINEAR(self.stack, c3).reshape(n, 3)
            f, w = out[:, :2], out[:, 2]
        else:
            f = np.empty((n, 2))
            f[:, 0] = _BILINEAR(fld.fx, coords)
            f[:, 1] = _BILINEAR(fld.fy, coords)
            w = _BILINEAR(self.weight, coords)
        f *= scale
        return f, w, coords

    @staticmethod
    def scratch(n: int) -> FloatArray:
        """The scratch array of :meth:`_sample` for ``n`` points (up to
        :data:`STACKED_POINTS`)."""
        buf = np.empty((3, 3 * n))
        buf[0].reshape(n, 3)[:] = (0.0, 1.0, 2.0)
        return buf

    def zone_of(self, coords: FloatArray) -> IntArray:
        """Zone of the node nearest to each of ``coords`` (from :meth:`sample`)."""
        ij = np.rint(coords)
        np.maximum(ij, 0.0, out=ij)  # np.clip's bounds, without its dispatch
        np.minimum(ij, self._last, out=ij)
        k = ij.astype(np.intp)
        out: IntArray = self.label[k[0], k[1]]
        return out

    def at(self, points: FloatArray) -> tuple[FloatArray, IntArray]:
        """Depth weight and zone at ``points``, ``(N, 2)``."""
        _, w, coords = self.sample(points, 1.0)
        return w, self.zone_of(coords)


class SidedForce:
    """The sided field of one pass: ``scale`` times the field, its direction chosen per
    zone (see the module). Call it with the positions of the string's movable masses, in
    order, ``(N - 2, 2)``; the zones' sides are remembered from the first touch on, so one
    instance serves one pass."""

    whole_string = True
    """The push of one mass depends on the others (a zone's side is chosen by all the masses
    that first touch it): a velocity callback evaluates it for the whole string once a
    step (:meth:`String.install_callback <rvp_pymunk.core.string.String.install_callback>`)."""

    def __init__(self, sided: SidedField, scale: float, start: FloatArray):
        """``start``: all the string's points where the pass starts, ``(N, 2)`` (their
        normals are the masses' ``n_i``)."""
        self.sided, self.scale = sided, scale
        self.normals: FloatArray = normals_of(np.asarray(start, dtype=np.float64))[1:-1]
        self._side = np.zeros(int(sided.label.max()) + 1)
        """Side of each zone (+1 along the masses' normals, -1 against), 0 until touched."""
        self._inside: IntArray = np.zeros(0, dtype=np.intp)
        """The masses of nonzero weight at the last call that had any, their zones and their
        push directions ``s n_i`` (reused while the masses and their zones are the same)."""
        self._zones: IntArray = np.zeros(0, dtype=np.intp)
        self._towards: FloatArray = np.zeros((0, 2))
        n = len(self.normals)
        self._scratch = SidedField.scratch(n) if n <= STACKED_POINTS else None

    @property
    def sides(self) -> dict[int, float]:
        """The zones touched so far and their sides."""
        return {int(z): float(self._side[z]) for z in np.flatnonzero(self._side)}

    def __call__(self, points: FloatArray) -> FloatArray:
        if len(points) != len(self.normals):
            raise ValueError(f"SidedForce: {len(points)} points for a string of "
                             f"{len(self.normals)} movable masses (call it with all of them)")
        f, w, coords = self.sided._sample(points, self.scale, self._scratch)
        inside = np.flatnonzero(w)
        if not len(inside):
            return f
        zi = self.sided.zone_of(coords[:, inside])
        last = self._inside
        if len(inside) != len(last) or (inside != last).any() or (zi != self._zones).any():
            n = self.normals[inside]
            side = self._side[zi]
            if not side.all():  # a zone touched for the first time: the masses in it choose
                fi = f[inside]
                for z in np.unique(zi[side == 0]).tolist():
                    here = zi == z
                    push = float(np.einsum("ij,ij->", fi[here], n[here]))
                    self._side[z] = 1.0 if push >= 0.0 else -1.0
                side = self._side[zi]
            self._inside, self._zones, self._towards = inside, zi, side[:, None] * n
        fi = f[inside]
        mag = np.hypot(fi[:, 0], fi[:, 1])[:, None]
        f[inside] = fi + w[inside, None] * (mag * self._towards - fi)
        return f
