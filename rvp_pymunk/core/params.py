"""Parameters of the planner: one frozen, keyword-only dataclass.

Every field states its unit and its symbol in the paper (Mayilvahanan et al., IROS 2023) or
in ``docs/design.md``. Fields that default to ``None`` are derived from the grid resolution
and the safety margin by :meth:`Params.resolve`, so that a user only has to pass the margin;
the result is a :class:`Resolved`, the same fields with every derived one set.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..errors import ParamsError
from .forcelaw import LawFactory, PaperLaw

__all__ = ["MAX_STEPS", "MIN_STEPS_CAP", "Params", "Resolved"]

MAX_STEPS = 1_000_000
"""Upper bound of ``Params.max_steps``: one integration never runs longer."""
MIN_STEPS_CAP = 1000
"""The wait before a steady state may be declared is ``min(ceil(p_min max_steps),
MIN_STEPS_CAP)`` steps, so a large ``max_steps`` does not force a long wait (the default
``p_min = 0.02``, ``max_steps = 1500`` waits 30 steps)."""


def _f(default: Any, doc: str, **meta: Any) -> Any:
    return field(default=default, metadata={"doc": doc, **meta})


@dataclass(frozen=True, kw_only=True)
class Params:
    """All knobs of RVP. Lengths in metres, times in seconds, masses in kg, forces in N.

    Examples
    --------
    >>> p = Params(safety_margin=0.3)
    >>> p.safety_margin
    0.3
    >>> Params(safety_margin=-1)
    Traceback (most recent call last):
    ...
    rvp_pymunk.errors.ParamsError: Params.safety_margin: must be > 0, got -1
    """

    # --- the problem -----------------------------------------------------------------
    safety_margin: float = _f(0.3, "d_c [m]: required clearance from every sensed point", gt=0)
    spacing: float | None = _f(
        None, "h [m]: spacing of the masses along the string; auto max(2 res, d_c)", gt=0
    )
    # --- the obstacle force (paper eq. obj_force) ---------------------------------------
    obstacle_radius: float | None = _f(
        None, "a1 [m]: radius of the full-strength force zone; auto d_c + h", gt=0
    )
    obstacle_gain: float = _f(
        1.5, "a2 [N m^(n-1)]: obstacle force scale, relative to k_p = m omega^2 = 1 N/m", ge=0
    )
    obstacle_decay: float | None = _f(
        None, "a3 [m]: decay length of the force beyond a1; auto 0.3 a1", gt=0
    )
    obstacle_exponent: float = _f(1.0, "n [-]: power of 1/r in the force", ge=0, le=10)
    field_cutoff: float | None = _f(
        None, "r_c [m]: cells beyond contribute nothing; auto where the tail is 1e-3 of it at a1",
        gt=0,
    )
    # --- the string ------------------------------------------------------------------
    mass: float = _f(1.0, "m [kg]: mass of each point", gt=0)
    omega: float = _f(1.0, "omega [rad/s]: natural frequency; k_p = m omega^2", gt=0)
    zeta: float = _f(1.0, "zeta [-]: damping ratio; b = 2 m zeta omega", ge=0)
    anchor_ratio: float = _f(1.0, "c [-]: anchor stiffness over path stiffness, k_a = c k_p", gt=0)
    pretension: float = _f(0.5, "tau [-]: rest length (1 - tau) l_i of the neighbour links", ge=0, lt=1)
    link_damping: float | None = _f(
        None, "b_link [N s/m]: damper of the neighbour links; auto b", ge=0
    )
    anchors: bool = _f(
        True, "ablation: False removes the anchor springs (the string is a pretensioned chain)"
    )
    # --- stepping (Algorithm 1) ---------------------------------------------------------
    dt: float | None = _f(None, "dt [s]: fixed time step; auto from the stiffest mode", gt=0)
    accel_tol: float | None = _f(
        None, "a_t [m/s^2]: steady state when every |x''| < a_t; auto 0.02 res k_a / m", gt=0
    )
    min_steps_fraction: float = _f(
        0.02, "p_min [-]: no steady state before min(p_min max_steps, MIN_STEPS_CAP = 1000) "
        "steps", ge=0, le=1
    )
    max_steps: int = _f(1500, "max steps of one integration, at most MAX_STEPS = 1,000,000",
                        gt=0, le=1_000_000)
    # --- iterations (Algorithm 2) -------------------------------------------------------
    decay: float = _f(1.0, "lambda [-]: a1 and a2 scaled by lambda^(k-1) at iteration k", gt=0)
    max_iters: int = _f(8, "max iterations of Algorithm 2, at most 1000", gt=0, le=1000)
    # --- output ----------------------------------------------------------------------
    smoothing: float = _f(
        0.02, "s [-]: spline smoothing, RMS misfit allowed as a fraction of res, at most 100",
        ge=0, le=100
    )
    out_spacing: float | None = _f(None, "[m]: spacing of the output points; auto h / 2", gt=0)
    # --- beyond the paper ------------------------------------------------------------
    rescue: bool = _f(
        True, "if Algorithm 2 ends unsafe, restart it from a clearance-respecting grid route"
    )
    rescue_clearance: float = _f(
        0.5, "[res]: a pass that leaves the path closer than this (in cells) to an obstacle "
        "goes to the rescue at once (without the rescue: restarts under the sided field)",
        ge=0
    )
    max_detour: float | None = _f(
        3.0, "[-]: a path longer than max_detour (L + 2 d_c), L the global path's length, is "
        "not safe (status detour_too_long): no absurd path is called safe; None: no bound (a "
        "pass whose path is over 100 (L + 2 d_c) long starts no other pass)",
        ge=1,
    )
    tighten: bool = _f(
        True, "after the first safe path, let the string settle back toward the global path "
        "(anchors on it) under a weaker obstacle gain, keeping the safe settling of least "
        "deviation"
    )
    max_curvature: float | None = _f(
        None, "kappa_max [1/m]: largest discrete curvature allowed at every output point "
        "(metrics.max_curvature: turning angle over the mean of the two segments beside it); "
        "when no pass keeps it, the plan makes room and rounds the path (core/curvature.py); "
        "None is no limit", gt=0
    )
    time_budget: float | None = _f(
        None, "[s]: wall-clock budget of plan(), a real-time deadline: the paper's loop hands over "
        "to the rescue at 40 % of it; the best safe path so far is returned", gt=0
    )
    step_budget: int | None = _f(
        None, "[steps]: budget of plan() in integration steps over all its passes, at most "
        "MAX_STEPS: like time_budget (the hand-over at 40 %, the best safe path so far), but "
        "the same path on any machine", gt=0, le=MAX_STEPS
    )
    seed: int = _f(0, "seed of every random choice (perturbations)", ge=0, le=2**63 - 1)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            if f.type in ("bool",):
                if not isinstance(v, bool):
                    raise ParamsError(f"Params.{f.name}: expected true or false, got {v!r}")
                continue
            if isinstance(v, np.integer | np.floating):  # numpy scalars are numbers too
                v = v.item()
                object.__setattr__(self, f.name, v)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ParamsError(f"Params.{f.name}: expected a number, got {v!r}")
            if f.type in ("int", "int | None") and not isinstance(v, int):
                raise ParamsError(f"Params.{f.name}: expected an integer, got {v!r}")
            if not math.isfinite(v):
                raise ParamsError(f"Params.{f.name}: must be finite, got {v!r}")
            m = f.metadata
            for key, ok, word in (
                ("gt", operator.gt, ">"),
                ("ge", operator.ge, ">="),
                ("lt", operator.lt, "<"),
                ("le", operator.le, "<="),
            ):
                if key in m and not ok(v, m[key]):
                    raise ParamsError(f"Params.{f.name}: must be {word} {m[key]}, got {v!r}")

    # --- derived quantities ---------------------------------------------------------------
    def replace(self, **changes: Any) -> Params:
        """A copy with some fields changed (validated); unknown names raise ``ParamsError``."""
        names = {f.name for f in fields(self)}
        for k in changes:
            if k not in names:
                raise ParamsError(f"Params: unknown field {k!r}")
        return dataclasses.replace(self, **changes)

    def resolve(self, resolution: float, *, law: LawFactory = PaperLaw) -> Resolved:
        """A copy with every ``None`` field set from the grid ``resolution`` (metres); the
        default cutoff ``r_c`` is where the force ``law`` has fallen to 1e-3 of its value at
        ``a1`` (:meth:`ForceLaw.reach <rvp_pymunk.core.forcelaw.ForceLaw.reach>`)."""
        res = float(resolution)
        d_c = self.safety_margin
        h = self.spacing if self.spacing is not None else max(2.0 * res, d_c)
        a1 = self.obstacle_radius if self.obstacle_radius is not None else d_c + h
        a3 = self.obstacle_decay if self.obstacle_decay is not None else 0.3 * a1
        cutoff = self.field_cutoff if self.field_cutoff is not None else law(
            a1=a1, a3=a3, n=self.obstacle_exponent
        ).reach()
        try:
            k_a = self.anchor_ratio * self.mass * self.omega**2
        except OverflowError:
            raise ParamsError(
                f"Params: k_a = anchor_ratio m omega^2 overflows (mass={self.mass!r}, "
                f"omega={self.omega!r}, anchor_ratio={self.anchor_ratio!r}); one of those is "
                "out of range") from None
        a_t = self.accel_tol if self.accel_tol is not None else 0.02 * res * k_a / self.mass
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        values.update(
            spacing=h,
            obstacle_radius=a1,
            obstacle_decay=a3,
            field_cutoff=cutoff,
            link_damping=self.link_damping if self.link_damping is not None else self.damping,
            accel_tol=a_t,
            out_spacing=self.out_spacing if self.out_spacing is not None else 0.5 * h,
        )
        try:
            return Resolved(**values)
        except ParamsError as exc:
            # a derived field out of its domain names fields the caller never set: say
            # which of theirs it comes from (Params(mass=1e308) made link_damping infinite)
            for name, inputs in _DERIVED_FROM.items():
                if str(exc).startswith(f"Params.{name}:") and getattr(self, name) is None:
                    raise ParamsError(
                        f"{exc} (derived from {inputs}; one of those is out of range)"
                    ) from None
            raise

    @property
    def k_p(self) -> float:
        """Neighbour link stiffness ``k_p = m omega^2`` [N/m]."""
        return self.mass * self.omega**2

    @property
    def k_a(self) -> float:
        """Anchor stiffness ``k_a = c k_p`` [N/m]."""
        return self.anchor_ratio * self.k_p

    @property
    def damping(self) -> float:
        """Absolute viscous damping ``b = 2 m zeta omega`` [N s/m] (paper eq. 1)."""
        return 2.0 * self.mass * self.zeta * self.omega

    def detour_limit(self, length: float) -> float:
        """The longest path that may be called safe for a global path ``length`` long [m]:
        ``max_detour (L + 2 d_c)``, or ``inf`` without a bound."""
        if self.max_detour is None:
            return math.inf
        return self.max_detour * (length + 2.0 * self.safety_margin)

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of the fields (JSON-ready)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def describe(cls) -> list[tuple[str, str]]:
        """``(name, doc)`` of every field, for docs and ``--help``."""
        return [(f.name, f.metadata["doc"]) for f in fields(cls)]


_DERIVED_FROM = {
    "spacing": "safety_margin and the grid resolution",
    "obstacle_radius": "safety_margin and spacing",
    "obstacle_decay": "obstacle_radius",
    "field_cutoff": "obstacle_radius, obstacle_decay and obstacle_exponent",
    "link_damping": "mass, zeta and omega (b = 2 m zeta omega)",
    "accel_tol": "anchor_ratio, omega and the grid resolution",
    "out_spacing": "spacing",
}
"""The fields each derived one is computed from when left ``None``, for error messages."""


@dataclass(frozen=True, kw_only=True)
class Resolved(Params):
    """:class:`Params` with every derived field set (:meth:`Params.resolve`): the planner's
    own view of its parameters, typed so that no derived field can be ``None``."""

    spacing: float = _f(0.0, "h [m]: spacing of the masses", gt=0)
    obstacle_radius: float = _f(0.0, "a1 [m]: radius of the full-strength force zone", gt=0)
    obstacle_decay: float = _f(0.0, "a3 [m]: decay length of the force beyond a1", gt=0)
    field_cutoff: float = _f(0.0, "r_c [m]: cells beyond contribute nothing", gt=0)
    link_damping: float = _f(0.0, "b_link [N s/m]: damper of the neighbour links", ge=0)
    accel_tol: float = _f(0.0, "a_t [m/s^2]: steady state when every |x''| < a_t", gt=0)
    out_spacing: float = _f(0.0, "[m]: spacing of the output points", gt=0)

    def resolve(self, resolution: float, *, law: LawFactory = PaperLaw) -> Resolved:
        """Already resolved: itself."""
        return self
