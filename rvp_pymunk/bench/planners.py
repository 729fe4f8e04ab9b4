"""The planners a benchmark compares, behind one interface: ``planner(scenario) -> PlanLike``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields
from typing import Any, Protocol

from numpy.typing import ArrayLike

from ..core.params import Params
from ..core.planner import plan
from . import baselines
from .dataset import Scenario
from .lattice import lattice

__all__ = ["PLANNERS", "UNAVAILABLE", "PlanLike", "PlannerFn", "rvp_params"]


class PlanLike(Protocol):
    """What a planner of :data:`PLANNERS` returns: :class:`~rvp_pymunk.planner.Result`,
    :class:`~rvp_pymunk.baselines.BaselineResult`, or anything with these attributes."""

    @property
    def path(self) -> ArrayLike: ...

    @property
    def safe(self) -> bool: ...

    @property
    def status(self) -> object: ...

    @property
    def iterations(self) -> int: ...

    @property
    def steps(self) -> int: ...


PlannerFn = Callable[[Scenario], PlanLike]


def rvp_params(s: Scenario, **overrides: Any) -> Params:
    """The parameters of the ``rvp`` planners on scenario ``s``: the scenario's margin and
    seed, the defaults otherwise, then ``overrides``."""
    return Params(safety_margin=s.safety_margin, seed=s.seed, **overrides)


def _rvp(**overrides: Any) -> PlannerFn:
    """RVP with :func:`rvp_params` and ``overrides``."""

    def run(s: Scenario) -> PlanLike:
        return plan(s.global_path, s.grid, rvp_params(s, **overrides))

    return run


def _baseline(fn: baselines.Planner) -> PlannerFn:
    def run(s: Scenario) -> PlanLike:
        return fn(s.global_path, s.grid, safety_margin=s.safety_margin, seed=s.seed)

    return run


_PARAM_FIELDS = {f.name for f in fields(Params)}

def _lattice(s: Scenario) -> PlanLike:
    """The Frenet lattice, the minimum-deviation yardstick (:mod:`.lattice`)."""
    return lattice(s.global_path, s.grid, safety_margin=s.safety_margin, seed=s.seed)


PLANNERS: dict[str, PlannerFn] = {"rvp": _rvp()}
"""Planner name -> ``planner(scenario) -> PlanLike``. Tests may add entries."""

UNAVAILABLE: dict[str, str] = {}
"""Planners known by name that this version cannot run, with the reason."""

if "anchors" in _PARAM_FIELDS:
    PLANNERS["rvp_no_anchors"] = _rvp(anchors=False)
else:  # pragma: no cover - depends on the planner's version
    UNAVAILABLE["rvp_no_anchors"] = "Params has no field 'anchors' in this version of the planner"
PLANNERS.update(
    {
        "rvp_no_dampers": _rvp(link_damping=0.0),
        "rvp_single_pass": _rvp(max_iters=1, rescue=False),
        "rvp_no_rescue": _rvp(rescue=False),
        "global_path": _baseline(baselines.unchanged),
        "elastic_band": _baseline(baselines.elastic_band),
        "potential_field": _baseline(baselines.potential_field),
        "lattice": _lattice,
    }
)

