"""rvp_pymunk: the Reshaping Viscoelastic-String Path-Planner (RVP) on pymunk.

Mayilvahanan, Sarvesh, Gopalswamy, *Reshaping Viscoelastic-String Path-Planner (RVP)*,
IROS 2023 (arXiv 2303.00947).

>>> import numpy as np, rvp_pymunk as rvp
>>> grid = rvp.OccupancyGrid(np.zeros((20, 20)), resolution=0.2)
>>> rvp.plan([[0.5, 2.0], [3.5, 2.0]], grid, rvp.Params(safety_margin=0.3)).status.value
'safe'
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from . import _compat
from .core.environment import OccupancyGrid
from .core.field import ObstacleField, brute_force_field, force_profile
from .core.forcelaw import ForceLaw, PaperLaw
from .core.metrics import collision, cross_track_error, path_deviation, path_length
from .core.params import Params
from .core.planner import IterationRecord, Result, Status, plan, reshape
from .core.problem import Model
from .core.reshape import Frame
from .errors import InputError, ParamsError, RVPError

_compat.install()

try:
    __version__ = version("rvp-pymunk")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

__all__ = [
    "ForceLaw",
    "Frame",
    "InputError",
    "IterationRecord",
    "Model",
    "ObstacleField",
    "OccupancyGrid",
    "PaperLaw",
    "Params",
    "ParamsError",
    "RVPError",
    "Result",
    "Status",
    "__version__",
    "brute_force_field",
    "collision",
    "cross_track_error",
    "force_profile",
    "path_deviation",
    "path_length",
    "plan",
    "reshape",
]
