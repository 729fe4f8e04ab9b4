"""What one plan may spend: wall-clock time, integration steps, or both.

``Params.time_budget`` is a real-time deadline: the plan returns the best safe path found by
then, so which path that is depends on the machine's speed and load. ``Params.step_budget``
bounds the same work in integration steps instead (summed over every pass of the plan, the
rescue's, the tightening's and the curvature round-off's included): the plan stops at the
same step on any machine, so the same input gives the same path, bit for bit, and a test or
a benchmark can rely on it. A step costs about 20-100 us here (``docs/performance.md``), so
a step budget bounds the time roughly, not exactly: the obstacle field, the rescue's route
and the checks are not steps.

One :class:`Budget` serves a whole plan. :func:`rvp_pymunk.core.reshape.integrate` counts
its steps into it, stops at the last step the step limit allows and looks at the clock every
``DEADLINE_EVERY`` steps; the planner looks between passes. So a plan's ``Result.steps``
never exceeds its ``step_budget``. :meth:`Budget.part` is the share the paper's loop may
spend before it hands over to the rescue (``planner.HANDOVER``): the same counter and clock,
a lower limit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from ..errors import InputError
from .params import MAX_STEPS

__all__ = ["Budget", "check_steps"]


def check_steps(value: int, name: str) -> int:
    """``value`` as a step budget, an integer in ``[1, MAX_STEPS]``; :class:`InputError`
    naming ``name`` (a command line's option) otherwise."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InputError(f"{name}: must be an integer >= 1, got {value!r}")
    if value > MAX_STEPS:
        raise InputError(f"{name}: must be <= {MAX_STEPS:,}, got {value}")
    return value


@dataclass
class Budget:
    """A plan's limits and what it has spent of them. Build it with :meth:`of`."""

    t0: float
    """``time.perf_counter()`` when the plan began."""
    seconds: float | None
    """The wall-clock limit [s] after ``t0``, or None."""
    steps: int | None
    """The limit of integration steps, or None."""
    _used: list[int] = field(default_factory=lambda: [0])
    """Steps spent so far, shared with every :meth:`part` (one list, so all see it)."""
    share: bool = False
    """A :meth:`part`: reaching it is a hand-over, not the plan's budget cutting work."""
    _cut: list[bool] = field(default_factory=lambda: [False])
    """Whether the whole budget stopped some work (shared with every part)."""

    @classmethod
    def of(cls, t0: float, seconds: float | None, steps: int | None) -> Budget | None:
        """The budget of a plan begun at ``t0``; None when it has no limit at all."""
        if seconds is None and steps is None:
            return None
        return cls(t0, seconds, steps)

    @property
    def used(self) -> int:
        """Integration steps spent so far."""
        return self._used[0]

    def count(self, steps: int) -> None:
        """Add ``steps`` spent (by an integration, or by a nested plan)."""
        self._used[0] += steps

    def steps_left(self) -> int | None:
        """Steps an integration may still take (None: no step limit; may be <= 0)."""
        return None if self.steps is None else self.steps - self._used[0]

    def spent(self, pending: int = 0, *, steps: bool = True) -> bool:
        """True once a limit is reached; ``pending``: steps of a running integration that
        are not counted yet; ``steps=False``: for work that takes no integration steps (a
        spline fit), only the clock counts. Ask it only where work would go on otherwise: a
        True of the whole budget (not of a :meth:`part`) records that the budget cut the
        plan short."""
        out = (steps and self.steps is not None and self._used[0] + pending >= self.steps) or (
            self.seconds is not None and time.perf_counter() - self.t0 > self.seconds)
        if out:
            self.stopped()
        return out

    def stopped(self) -> None:
        """Record that this budget stopped some work (nothing for a :meth:`part`)."""
        if not self.share:
            self._cut[0] = True

    @property
    def cut(self) -> bool:
        """Whether the whole budget stopped some work of the plan so far."""
        return self._cut[0]

    def part(self, fraction: float) -> Budget:
        """The first ``fraction`` of this budget: the same clock and counter, each limit
        scaled by ``fraction`` (steps rounded down, at least one)."""
        return Budget(
            self.t0,
            None if self.seconds is None else fraction * self.seconds,
            None if self.steps is None else max(1, math.floor(fraction * self.steps)),
            self._used, True, self._cut,
        )

    def left(self) -> tuple[float | None, int | None]:
        """What is left of each limit (None where there is none); either may be <= 0."""
        sec = None if self.seconds is None else self.seconds - (time.perf_counter() - self.t0)
        return sec, self.steps_left()
