"""Old import paths, from before the package had subpackages, keep working.

``import rvp_pymunk.planner`` gives the module :mod:`rvp_pymunk.core.planner` itself (not a
copy), so code written against v0.1 runs unchanged; new code imports the new paths.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from types import ModuleType

MOVED = {
    "geometry": "core.geometry",
    "params": "core.params",
    "environment": "core.environment",
    "field": "core.field",
    "string": "core.string",
    "stepping": "core.reshape",
    "spline": "core.spline",
    "planner": "core.planner",
    "route": "core.route",
    "globalplan": "core.globalplan",
    "metrics": "core.metrics",
    "maps": "io.maps",
    "shapes": "io.shapes",
    "scenes": "io.scenes",
    "replan": "online.replanner",
    "drive": "online.drive",
    "dataset": "bench.dataset",
    "baselines": "bench.baselines",
    "render": "viz.plots",
    "animate": "viz.frames",
}
"""Old module name (``rvp_pymunk.<old>``) -> its place now (``rvp_pymunk.<new>``)."""

_PACKAGE = __name__.rpartition(".")[0]


class _Aliases(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds ``rvp_pymunk.<old>`` and loads it as the module at its new place."""

    def find_spec(self, fullname: str, path: object = None, target: object = None
                  ) -> importlib.machinery.ModuleSpec | None:
        parent, _, leaf = fullname.rpartition(".")
        if parent != _PACKAGE or leaf not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def __init__(self) -> None:
        self._specs: dict[str, importlib.machinery.ModuleSpec | None] = {}

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        module = importlib.import_module(f"{_PACKAGE}.{MOVED[spec.name.rpartition('.')[2]]}")
        self._specs[module.__name__] = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        """Nothing to run: the module at the new place is already executed. The import
        machinery has just set ``__spec__`` to the alias's; give the module its own back."""
        module.__spec__ = self._specs.pop(module.__name__, module.__spec__)


def install() -> None:
    """Put the alias finder on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _Aliases) for f in sys.meta_path):
        sys.meta_path.append(_Aliases())
