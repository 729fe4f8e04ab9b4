"""The viscoelastic string as pymunk bodies and springs (paper Fig. 1).

The first and last points are fixed (start and goal). Each interior point is a dynamic
body of mass ``m`` and infinite moment, with no shape. Neighbours are joined by
``pymunk.DampedSpring`` (stiffness ``k_p``, damper ``b_link``, rest length ``(1 - tau) l_i``);
each interior point is tied to its own anchor point by a zero-rest-length spring of
stiffness ``k_a`` and no damper. Start, goal and anchors are attachment points on the
space's static body: physically identical to one static body each (docs/design.md),
and it spares building N static bodies per pass. Anchors are solved so that the initial configuration is an
exact equilibrium (paper eq. anchor_calc): ``x_a,i = x_i - F_links,i(x0) / k_a``.

The absolute viscous term ``b x'`` of paper eq. 1 is exact at C speed through
``space.damping = exp(-b / m)``: pymunk multiplies each velocity by ``damping ** dt`` per
step, the exact solution of ``m v' = -b v`` over ``dt``.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable

import numpy as np
import pymunk
import pymunk.batch as pb

from .._shared.types import FloatArray
from .params import Params

__all__ = ["String", "equilibrium", "link_forces"]

ForceFn = Callable[[FloatArray], FloatArray]

_PV = pb.BodyFields.POSITION | pb.BodyFields.VELOCITY

# The setters of many bodies call Chipmunk's own setters directly, the very calls that
# ``Body.position = ...`` (``velocity``, ``force``) makes, without a Python property and
# attribute hook per body (or spring): a 1 km string has thousands of them. (``pymunk.batch``'s body
# setter is no substitute: it does not give the same trajectories.)
_lib = pymunk._chipmunk.lib
_ZERO = (0.0, 0.0)


class _Buffers(threading.local):
    """The ``pymunk.batch`` buffers of this thread, shared by all its strings.

    A ``pymunk.batch.Buffer`` allocates two C arrays (``pmFloatArrayNew``,
    ``pmIntArrayNew``) that nothing ever frees (pymunk 7.4: no finalizer, no free method),
    and they grow to the largest batch read into them. Three buffers per string leaked
    about 2 KB of C heap for every string built, which the soak saw as resident memory
    growing lap after lap. A few buffers per thread, re-used, leak nothing per string.
    """

    def __init__(self) -> None:
        self.read = pb.Buffer()
        """Filled by ``get_space_bodies`` (cleared before every use)."""
        self.force = pb.Buffer()
        """Points at the ``_force`` array of the string that last stepped (``force_of``)."""
        self.force_of: FloatArray | None = None


_BUFFERS = _Buffers()


def link_forces(x: FloatArray, rest: FloatArray, k_p: float) -> FloatArray:
    """Net force of the neighbour springs on every point of the chain ``x``, ``(N, 2)``.

    A spring of rest length ``L`` between points at distance ``l`` pulls both ends toward
    each other with ``k_p (l - L)`` (pushes them apart when compressed).
    """
    d = np.diff(x, axis=0)
    length = np.hypot(d[:, 0], d[:, 1])
    t = k_p * (length - rest) / np.where(length > 0, length, 1.0)
    f_seg = t[:, None] * d  # force on the left end of each segment
    out = np.zeros_like(x)
    out[:-1] += f_seg
    out[1:] -= f_seg
    return out


def equilibrium(eq: FloatArray, params: Params) -> tuple[FloatArray, FloatArray]:
    """Rest lengths of the links and anchors of the interior points that make the chain
    ``eq`` an exact equilibrium (paper eq. anchor_calc): ``L_i = (1 - tau) |eq_{i+1} - eq_i|``
    and ``x_a,i = eq_i - F_links,i(eq) / k_a``."""
    rest = (1.0 - params.pretension) * np.hypot(*np.diff(eq, axis=0).T)
    anchors = eq[1:-1] - link_forces(eq, rest, params.k_p)[1:-1] / params.k_a
    return rest, anchors


class String:
    """The string of masses for one pass of Algorithm 1.

    Parameters
    ----------
    x0 : (N, 2) float64
        Initial positions; ``x0[0]`` and ``x0[-1]`` are the fixed start and goal.
    params : Params
        Resolved parameters (see :meth:`Params.resolve`).
    anchor_path : (N, 2) float64, optional
        The configuration that is made the free-space equilibrium (default ``x0``).

    Notes
    -----
    A string keeps every body and spring it has built: :meth:`reset` to another number of
    points adds or removes them at the end of the chain (and builds only what it never
    had). In pymunk's space the springs are in chain order, each interior point's tether
    right after the link on its right::

        start-link, link 1, tether 1, link 2, tether 2, ..., goal-link, tether N-2

    a layout that adding and removing at the end keeps. Chipmunk applies a step's spring
    impulses in that order, and every body sees its own ones in the same order as when all
    the links came before all the tethers (left link, right link, tether; a tether has no
    damper, so its damping impulse is zero): the same trajectories, bit for bit, whether a
    string was built new or resized, and as before this layout (``tests/test_string.py``).
    """

    resizable = True
    """:meth:`reset` takes any number of points (``Problem`` keeps one string per time step).
    A subclass whose ``__init__`` or ``reset`` does more per body (a shape, say) sets it to
    False unless its ``reset`` does that for the bodies a resize adds."""

    def __init__(
        self, x0: FloatArray, params: Params, *, anchor_path: FloatArray | None = None
    ) -> None:
        self.params = params
        self._b_link = params.link_damping if params.link_damping is not None else params.damping
        space = pymunk.Space()
        space.iterations = 2
        space.damping = math.exp(-params.damping / params.mass)
        self.space = space
        # Start, goal and the anchors are points fixed in the world: attachment points on
        # the space's own static body (at the origin, unrotated, so a local anchor point is
        # its world position). Physically the same as one static body each, and far fewer
        # pymunk objects to build per pass.
        self._fixed = space.static_body
        self._pool: list[pymunk.Body] = []
        """Every movable body built, in chain order; the first ``n - 2`` are in the space."""
        self._inner: list[pymunk.DampedSpring] = []
        """``_inner[i]`` links ``_pool[i]`` and ``_pool[i + 1]``."""
        self._tied: list[pymunk.DampedSpring] = []
        """``_tied[i]`` ties ``_pool[i]`` to its anchor."""
        self._last: dict[int, pymunk.DampedSpring] = {}
        """The goal's link when ``_pool[i]`` is the last movable body."""
        self._first: pymunk.DampedSpring | None = None
        self._m = 0  # movable bodies in the space
        self._eq: FloatArray | None = None
        self._callback = False  # a velocity callback is installed on the pool's bodies
        self._steps = 0  # steps taken by step_callback (a whole-string force's clock)
        self.reset(x0, anchor_path=anchor_path)

    def _layout(self, k: int) -> None:
        """Put exactly ``k`` movable bodies and their springs in the space (see the class
        notes), removing and adding at the end only: Chipmunk removes an object by moving
        the last one into its place, so the last one is all that ever goes."""
        m, sp = self._m, self.space
        ties = self.params.anchors  # the ablation without anchors leaves the string untethered
        if m:
            out = [self._tied[m - 1]] if ties else []
            out.append(self._last[m - 1])
            for j in range(m - 2, k - 2, -1):  # shrinking: the pairs beyond the new end
                if ties:
                    out.append(self._tied[j])
                out.append(self._inner[j])
            sp.remove(*out)
            if k < m:
                sp.remove(*self._pool[k:m][::-1])
        p, fixed, zero = self.params, self._fixed, _ZERO
        while len(self._pool) < k:
            self._pool.append(pymunk.Body(p.mass, math.inf))
        pool = self._pool
        while len(self._inner) < k - 1:
            i = len(self._inner)
            self._inner.append(pymunk.DampedSpring(pool[i], pool[i + 1], zero, zero, 0.0,
                                                   p.k_p, self._b_link))
        while ties and len(self._tied) < k:
            self._tied.append(pymunk.DampedSpring(pool[len(self._tied)], fixed, zero, zero,
                                                  0.0, p.k_a, 0.0))
        if self._first is None:
            self._first = pymunk.DampedSpring(fixed, pool[0], zero, zero, 0.0, p.k_p,
                                              self._b_link)
        last = self._last.get(k - 1)
        if last is None:
            last = self._last[k - 1] = pymunk.DampedSpring(pool[k - 1], fixed, zero, zero, 0.0,
                                                           p.k_p, self._b_link)
        if k > m:
            sp.add(*pool[m:k])  # dynamic bodies only: batch order = chain order
        new: list[pymunk.DampedSpring] = [self._first] if m == 0 else []
        for j in range(max(m - 1, 0), k - 1):
            new.append(self._inner[j])
            if ties:
                new.append(self._tied[j])
        new.append(last)
        if ties:
            new.append(self._tied[k - 1])
        sp.add(*new)
        self._m = k
        self.n = k + 2
        self.movable = pool[:k]
        self._cbodies = [b._body for b in self.movable]
        self._links = [self._first, *self._inner[: k - 1], last]
        self._tethers = self._tied[:k] if ties else []
        self._force = np.zeros(2 * k)
        self._check_order()

    def reset(self, x0: FloatArray, *, anchor_path: FloatArray | None = None) -> None:
        """Start a new pass from ``x0``: exactly the state a new ``String(x0, params,
        anchor_path=...)`` starts in (positions, zero velocities, rest lengths, anchors),
        building only the pymunk objects this string never had (``x0`` may have another
        number of points)."""
        if len(x0) < 3:
            raise ValueError("String: need at least 3 points (one movable)")
        p = self.params
        eq = np.asarray(x0 if anchor_path is None else anchor_path, dtype=np.float64)
        if len(eq) != len(x0):  # checked before anything changes
            raise ValueError(f"String: anchor_path has {len(eq)} points, x0 {len(x0)}")
        if len(x0) - 2 != self._m:
            self._layout(len(x0) - 2)
        if self._callback:
            # a new string steps with Chipmunk's own velocity update (the batch injection)
            for b in self._pool:
                b.velocity_func = pymunk.Body.update_velocity
            self._callback = False
        if self._eq is None or eq.shape != self._eq.shape or eq.tobytes() != self._eq.tobytes():
            # new rest lengths and anchors (the same bits as before when the equilibrium is
            # the same, as in every settling of the tightening phase: then they are kept)
            self._eq = eq.copy()
            self.rest, self.anchors = equilibrium(eq, p)
            for sp, L in zip(self._links, self.rest.tolist(), strict=True):
                _lib.cpDampedSpringSetRestLength(sp._constraint, L)
            if p.anchors:
                for sp, xa in zip(self._tethers, self.anchors.tolist(), strict=True):
                    _lib.cpDampedSpringSetAnchorB(sp._constraint, xa)
        self.start = np.array(x0[0], dtype=np.float64)
        self.goal = np.array(x0[-1], dtype=np.float64)
        self._links[0].anchor_a = (float(x0[0][0]), float(x0[0][1]))
        self._links[-1].anchor_b = (float(x0[-1][0]), float(x0[-1][1]))
        for b, q in zip(self._cbodies, np.asarray(x0[1:-1], dtype=np.float64).tolist(),
                        strict=True):
            _lib.cpBodySetPosition(b, q)
            _lib.cpBodySetVelocity(b, _ZERO)
            _lib.cpBodySetForce(b, _ZERO)

    def _check_order(self) -> None:
        ids = _BUFFERS.read
        ids.clear()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, ids)
        got = list(memoryview(ids.int_buf()).cast("P"))[: len(self.movable)]
        if got != [b.id for b in self.movable]:  # pragma: no cover - pymunk contract
            raise RuntimeError("pymunk.batch body order differs from the chain order")

    # -- state ----------------------------------------------------------------------
    def state(self) -> tuple[FloatArray, FloatArray]:
        """Positions and velocities of the movable points, each ``(N - 2, 2)`` (copies)."""
        buf = _BUFFERS.read
        buf.clear()
        pb.get_space_bodies(self.space, _PV, buf)
        raw = np.frombuffer(buf.float_buf(), dtype=np.float64)
        rec = raw[: 4 * len(self.movable)].reshape(-1, 4).copy()  # one copy: the buffer is reused
        return rec[:, 0:2], rec[:, 2:4]

    def positions(self) -> FloatArray:
        """All ``N`` positions, start and goal included."""
        x, _ = self.state()
        return np.vstack((self.start, x, self.goal))

    def set_positions(self, x: FloatArray) -> None:
        """Move the movable points (used by the stagnation perturbation)."""
        for b, p in zip(self._cbodies, np.asarray(x, dtype=np.float64).tolist(), strict=True):
            _lib.cpBodySetPosition(b, p)

    # -- stepping -------------------------------------------------------------------
    def step_batch(
        self,
        force_fn: ForceFn,
        dt: float,
        state: tuple[FloatArray, FloatArray] | None = None,
    ) -> None:
        """One step with the obstacle forces written in one batched call.

        pymunk integrates positions first and velocities second, so the velocity update of
        a step sees the new positions ``x + v dt``; the forces are evaluated there, which
        is exactly what :meth:`step_callback` computes inside the velocity callback.
        ``state``, if given, is the current :meth:`state` (a caller that has just read it
        saves reading it again).
        """
        x, v = self.state() if state is None else state
        pred = x + v * dt
        self._force.reshape(-1, 2)[:] = force_fn(pred)
        bufs = _BUFFERS
        if bufs.force_of is not self._force:
            bufs.force.set_float_buf(self._force)
            bufs.force_of = self._force
        pb.set_space_bodies(self.space, pb.BodyFields.FORCE, bufs.force)
        self.space.step(dt)

    def install_callback(self, force_fn: ForceFn) -> None:
        """Inject the field with a custom ``velocity_func`` on every movable body.

        A ``force_fn`` with a true ``whole_string`` attribute (the sided field of
        :mod:`.sided`, whose push depends on the masses together) is called once a step,
        in the step's first callback, with every movable body's new position; each body's
        callback then takes its own row. Chipmunk moves every body before it calls the
        first velocity callback, so those are the positions :meth:`step_batch` predicts.
        """
        if getattr(force_fn, "whole_string", False):
            rows = {b: i for i, b in enumerate(self.movable)}
            seen, forces = -1, np.zeros((0, 2))

            def whole_func(
                body: pymunk.Body, gravity: tuple[float, float], damping: float, dt: float
            ) -> None:
                nonlocal seen, forces
                if seen != self._steps:
                    seen, forces = self._steps, force_fn(self.state()[0])
                f = forces[rows[body]]
                body.force = (float(f[0]), float(f[1]))
                pymunk.Body.update_velocity(body, gravity, damping, dt)

            for b in self.movable:
                b.velocity_func = whole_func
            self._callback = True
            return

        def velocity_func(
            body: pymunk.Body, gravity: tuple[float, float], damping: float, dt: float
        ) -> None:
            p = body.position
            f = force_fn(np.array([[p.x, p.y]]))[0]
            body.force = (float(f[0]), float(f[1]))
            pymunk.Body.update_velocity(body, gravity, damping, dt)

        for b in self.movable:
            b.velocity_func = velocity_func
        self._callback = True

    def step_callback(self, dt: float) -> None:
        """One step; forces come from the installed velocity callback."""
        self._steps += 1
        self.space.step(dt)
