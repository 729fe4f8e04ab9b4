"""The package's structure holds: layers import downward only, the core loads no drawing
library, old import paths still work, and the model takes another force law or string."""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import rvp_pymunk as rvp
from rvp_pymunk.core.field import ObstacleField, brute_force_field
from rvp_pymunk.core.forcelaw import ForceLaw, PaperLaw, reach

PKG = Path(rvp.__file__).parent
# a module may import from its own layer and the layers to its right, never to its left
LAYERS = ["cli", "bench", "online", "viz", "io", "core", "_shared", "errors"]


def _layer(module: str) -> str:
    """The layer of ``rvp_pymunk.<layer>[...]``; the package root (``__version__``) is
    ``__init__``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in [*LAYERS, "_compat"] else "__init__"


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """``(imported module, line, at module level)`` of the package-internal imports."""
    rel = path.relative_to(PKG.parent).with_suffix("")
    mod = ".".join(rel.parts)
    pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    if path.name == "__init__.py":
        mod = pkg
    tree = ast.parse(path.read_text())
    top = set(map(id, tree.body))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = pkg.split(".")
            base = base[: len(base) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
            names = [target] if node.module else [f"{target}.{a.name}" for a in node.names]
            out += [(t, node.lineno, id(node) in top) for t in names]
    return out


MODULES = sorted(p for p in PKG.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_flow_downward(path: Path) -> None:
    me = _layer(".".join(path.relative_to(PKG.parent).with_suffix("").parts))
    if me in ("__init__", "_compat"):
        return
    for target, line, top in _imports(path):
        other = _layer(target)
        if other in ("__init__", "_compat") or other == me:
            continue
        if path.name == "environment.py" and not top:
            continue  # the documented exception: OccupancyGrid's file constructors
        assert LAYERS.index(other) > LAYERS.index(me), (
            f"{path.relative_to(PKG)}:{line} imports {target}: layer {me!r} reaches up to {other!r}"
        )


def test_core_knows_nothing_above_it_at_import_time() -> None:
    """The core's only upward reference is the lazy one of OccupancyGrid's file readers."""
    for path in (PKG / "core").rglob("*.py"):
        for target, line, top in _imports(path):
            if _layer(target) not in ("core", "_shared", "errors"):
                assert not top, f"{path.name}:{line} imports {target} at module level"
                assert path.name == "environment.py", f"{path.name}:{line} imports {target}"


def test_planning_loads_no_drawing_library() -> None:
    code = (
        "import sys, numpy as np, rvp_pymunk as rvp\n"
        "g = rvp.OccupancyGrid(np.pad(np.ones((3, 3)), 10), resolution=0.2)\n"
        "r = rvp.plan([[0.5, 2.3], [4.0, 2.3]], g, rvp.Params(safety_margin=0.3))\n"
        "import rvp_pymunk.cli, rvp_pymunk.online.replanner, rvp_pymunk.bench\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'pygame'))\n"
        "print(r.safe, bad)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True []", out.stdout + out.stderr


@pytest.mark.parametrize(
    ("old", "new"),
    [("planner", "core.planner"), ("maps", "io.maps"), ("replan", "online.replanner"),
     ("metrics", "core.metrics"), ("dataset", "bench.dataset"), ("render", "viz.plots")],
)
def test_old_import_paths_are_the_new_modules(old: str, new: str) -> None:
    import importlib

    a = importlib.import_module(f"rvp_pymunk.{old}")
    b = importlib.import_module(f"rvp_pymunk.{new}")
    assert a is b
    assert b.__spec__ is not None and b.__spec__.name == f"rvp_pymunk.{new}"


def test_modules_stay_readable() -> None:
    """Signals of the layout issue: no module past 700 lines, no function past 100."""
    for path in MODULES:
        lines = path.read_text().splitlines()
        assert len(lines) <= 700, f"{path.relative_to(PKG)}: {len(lines)} lines"
        for node in ast.walk(ast.parse("\n".join(lines))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                body = node.body[1:] if ast.get_docstring(node) else node.body
                n = (body[-1].end_lineno or 0) - body[0].lineno + 1 if body else 0
                assert n <= 100, f"{path.relative_to(PKG)}:{node.lineno} {node.name}: {n} lines"


# -- another force law, defined here, planned with ----------------------------------------
@dataclass(frozen=True)
class GaussianLaw:
    """f(r) = exp(-(r / a1)^2 / 2): smooth, no singularity, its own reach."""

    a1: float
    a3: float
    n: float

    def __call__(self, r: object) -> np.ndarray:
        r = np.asarray(r, dtype=np.float64)
        return np.exp(-0.5 * (r / self.a1) ** 2) / self.a1

    def reach(self, fraction: float = 1e-3) -> float:
        return reach(self, fraction)


def test_a_second_force_law_plugs_in() -> None:
    law = GaussianLaw(a1=0.6, a3=0.2, n=1.0)
    assert isinstance(law, ForceLaw)
    # its reach is where exp(-(r^2 - a1^2) / (2 a1^2)) = 1e-3
    expect = 0.6 * np.sqrt(1.0 + 2.0 * np.log(1e3))
    assert law.reach() == pytest.approx(expect, rel=1e-9)
    p = rvp.Params(safety_margin=0.3).resolve(0.1, law=GaussianLaw)
    assert p.field_cutoff == pytest.approx(GaussianLaw(p.obstacle_radius, 0, 1).reach(), rel=1e-12)
    # the field follows the law (against the brute-force sum with the same law)
    values = np.zeros((30, 30))
    values[14:16, 14:16] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.1)
    f = ObstacleField.compute(grid, law=law, cutoff=2.0)
    xs, ys = grid.cell_centres()
    pts = np.array([(x, y) for y in ys for x in xs])
    oracle = brute_force_field(grid, pts, law=law, cutoff=2.0)
    np.testing.assert_allclose(f.at_nodes(grid).reshape(-1, 2), oracle,
                               atol=1e-9 * np.abs(oracle).max())
    paper = brute_force_field(grid, pts, law=PaperLaw(a1=0.6, a3=0.2, n=1.0), cutoff=2.0)
    assert np.abs(paper - oracle).max() > 0.1 * np.abs(oracle).max()
    # and a plan with it is a plan: safe, exact ends, and different from the paper's law
    values = np.zeros((50, 120))
    values[22:28, 55:61] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    path = [[1.0, 5.0], [23.0, 5.0]]
    params = rvp.Params(safety_margin=0.3, obstacle_gain=3.0)
    g = rvp.plan(path, grid, params, model=rvp.Model(force_law=GaussianLaw))
    q = rvp.plan(path, grid, params)
    assert g.safe and g.min_clearance >= 0.3
    np.testing.assert_array_equal(g.path[[0, -1]], np.array(path))
    assert g.params.field_cutoff != q.params.field_cutoff


def test_the_paper_law_is_the_default_model_bit_for_bit() -> None:
    values = np.zeros((40, 100))
    values[18:23, 48:53] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    path = [[1.0, 4.1], [19.0, 4.1]]
    a = rvp.plan(path, grid, rvp.Params(safety_margin=0.3))
    b = rvp.plan(path, grid, rvp.Params(safety_margin=0.3),
                 model=rvp.Model(force_law=PaperLaw))
    np.testing.assert_array_equal(a.path, b.path)


def test_a_second_string_model_plugs_in() -> None:
    """The string is a parameter too: a subclass that counts its steps is used."""
    from rvp_pymunk.core.string import String

    class Counting(String):
        made = 0

        def __init__(self, *a: object, **k: object) -> None:
            super().__init__(*a, **k)  # type: ignore[arg-type]
            Counting.made += 1

    values = np.zeros((40, 100))
    values[18:23, 48:53] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    r = rvp.plan([[1.0, 4.1], [19.0, 4.1]], grid, rvp.Params(safety_margin=0.3),
                 model=rvp.Model(string=Counting))
    assert r.safe and r.iterations >= 1 and Counting.made >= 1


def test_model_must_be_a_model() -> None:
    grid = rvp.OccupancyGrid(np.zeros((10, 10)), resolution=0.2)
    with pytest.raises(rvp.InputError, match="model"):
        rvp.plan([[0.1, 0.1], [1.0, 1.0]], grid, model="pymunk")  # type: ignore[arg-type]


def test_every_subpackage_ships() -> None:
    """pyproject finds packages (``rvp_pymunk.*``); a folder of modules without an
    ``__init__.py`` would be left out of a wheel and break a non-editable install."""
    text = (PKG.parent / "pyproject.toml").read_text()
    assert '[tool.setuptools.packages.find]' in text and '"rvp_pymunk.*"' in text
    for folder in {p.parent for p in MODULES}:
        assert (folder / "__init__.py").exists(), f"{folder.relative_to(PKG)} has no __init__.py"
