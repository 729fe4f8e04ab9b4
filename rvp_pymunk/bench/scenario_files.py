"""Benchmark scenarios on disk: :func:`save` and :func:`load`.

File format
-----------
:func:`save` writes one compressed NumPy archive per scenario, ``scenario_{id:06d}.npz``
(written to a temporary file in the same directory, then ``os.replace``-d into place, so a
reader never sees half a file), plus ``index.json``. No pickled objects: load with
``allow_pickle=False``. Keys of each ``.npz``:

==================== =============== ==========================================================
key                  dtype, shape    meaning
==================== =============== ==========================================================
format               str, ()         ``"rvp-scenario"``
version              int64, ()       format version, 1
values               float64, (H, W) cell weights ``eps`` (row 0 at the bottom)
resolution           float64, ()     cell size [m]
origin               float64, (2,)   lower-left corner of cell (0, 0) [m]
global_path          float64, (N, 2) the desired global path [m]
safety_margin        float64, ()     ``d_c`` [m]
feasible             bool, ()        certified feasible (a sufficient condition)
id                   int64, ()       scenario index ``i``
seed                 int64, ()       benchmark seed ``s``
config               str, ()         :class:`ScenarioConfig` as JSON
n_objects            int64, ()       objects painted on the grid
curvature            float64, ()     curvature level ``c`` in [0, 1]
collision_fraction   float64, ()     arc-length share of the global path with clearance < d_c
path_collides        bool, ()        ``metrics.collision(global_path, grid, d_c).collides``
family               str, ()         ``"arc"``, ``"sine"`` or ``"waypoints"``
==================== =============== ==========================================================

``index.json`` is ``{"format": "rvp-scenarios", "version": 1, "scenarios": [...]}``, one entry
per scenario file (``id``, ``seed``, ``file`` and the difficulty fields), sorted by ``id``.
Saving into a directory that already has an index merges the entries (same ``id`` replaced);
``rvp dataset`` refuses a folder whose scenarios are of another seed or configuration
(:func:`held`).
"""

from __future__ import annotations

import functools
import json
import logging
import math
import os
import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from .._shared.files import atomic_stream
from ..core.environment import OccupancyGrid
from ..core.geometry import as_path
from ..errors import InputError
from .scenario import FAMILIES, Scenario, ScenarioConfig

logger = logging.getLogger(__name__)

__all__ = ["held", "load", "save"]

_FORMAT = "rvp-scenario"
_INDEX_FORMAT = "rvp-scenarios"
_VERSION = 1


# =========================================================================================
# files
# =========================================================================================
def _summary(s: Scenario, name: str) -> dict[str, Any]:
    return {
        "id": s.id,
        "seed": s.seed,
        "file": name,
        "feasible": s.feasible,
        "n_objects": s.n_objects,
        "curvature": s.curvature,
        "collision_fraction": s.collision_fraction,
        "path_collides": s.path_collides,
        "family": s.family,
    }


def _savez(fh: BinaryIO, arrays: dict[str, Any]) -> None:
    np.savez_compressed(fh, **arrays)


def save(scenarios: Iterable[Scenario], directory: str | os.PathLike[str]) -> Path:
    """Write each scenario to ``directory/scenario_{id:06d}.npz`` and update ``index.json``.

    Every file is written to a temporary file and ``os.replace``-d into place. The format is
    described in the module docstring. Returns the path of ``index.json``.

    Examples
    --------
    >>> import tempfile
    >>> from rvp_pymunk.bench.dataset import generate
    >>> cfg = ScenarioConfig(map_size=(6.0, 6.0), clutter=(1, 2), path_length=(3.0, 4.0))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = save(generate(2, seed=0, config=cfg), d)
    ...     back = load(d)
    ...     sorted(p.name for p in Path(d).iterdir()), [s.id for s in back]
    (['index.json', 'scenario_000000.npz', 'scenario_000001.npz'], [0, 1])
    """
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    index_path = out / "index.json"
    entries: dict[int, dict[str, Any]] = {}
    if index_path.exists():
        try:
            old = json.loads(index_path.read_text())
            for e in old["scenarios"]:
                entries[int(e["id"])] = dict(e)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            logger.warning("%s: unreadable index rewritten (%s)", index_path, exc)
            entries = {}
    for s in scenarios:
        if not isinstance(s, Scenario):
            raise InputError(f"scenarios: expected Scenario objects, got {type(s).__name__}")
        name = f"scenario_{s.id:06d}.npz"
        arrays: dict[str, Any] = {
            "format": np.array(_FORMAT),
            "version": np.int64(_VERSION),
            "values": np.asarray(s.grid.values, dtype=np.float64),
            "resolution": np.float64(s.grid.resolution),
            "origin": np.asarray(s.grid.origin, dtype=np.float64),
            "global_path": np.asarray(s.global_path, dtype=np.float64),
            "safety_margin": np.float64(s.safety_margin),
            "feasible": np.bool_(s.feasible),
            "id": np.int64(s.id),
            "seed": np.int64(s.seed),
            "config": np.array(json.dumps(s.config.to_dict(), sort_keys=True)),
            "n_objects": np.int64(s.n_objects),
            "curvature": np.float64(s.curvature),
            "collision_fraction": np.float64(s.collision_fraction),
            "path_collides": np.bool_(s.path_collides),
            "family": np.array(s.family),
        }
        atomic_stream(out / name, functools.partial(_savez, arrays=arrays))
        entries[s.id] = _summary(s, name)
        logger.debug("saved %s", out / name)
    index = {
        "format": _INDEX_FORMAT,
        "version": _VERSION,
        "scenarios": [entries[k] for k in sorted(entries)],
    }
    text = json.dumps(index, indent=1, sort_keys=True).encode()
    atomic_stream(index_path, lambda fh: fh.write(text))
    return index_path


def _scalar(data: Any, key: str, kind: type, where: Path) -> Any:
    if key not in data:
        raise InputError(f"{where}: missing key {key!r}")
    arr = data[key]
    if arr.shape != ():
        raise InputError(f"{where}: {key!r} must be a scalar, got shape {arr.shape}")
    v = arr.item()
    if kind is bool:
        if arr.dtype != np.bool_:
            raise InputError(f"{where}: {key!r} must be a bool, got {arr.dtype}")
        return bool(v)
    if kind is str:
        if arr.dtype.kind != "U":
            raise InputError(f"{where}: {key!r} must be a string, got {arr.dtype}")
        return str(v)
    if kind is int:
        if arr.dtype.kind not in "iu":
            raise InputError(f"{where}: {key!r} must be an integer, got {arr.dtype}")
        return int(v)
    if arr.dtype.kind not in "iuf":
        raise InputError(f"{where}: {key!r} must be a number, got {arr.dtype}")
    f = float(v)
    if not math.isfinite(f):
        raise InputError(f"{where}: {key!r} is not finite")
    return f


def _load_file(path: Path) -> Scenario:
    try:
        with np.load(path, allow_pickle=False) as data:
            if _scalar(data, "format", str, path) != _FORMAT:
                raise InputError(f"{path}: not an {_FORMAT} file")
            version = _scalar(data, "version", int, path)
            if version != _VERSION:
                raise InputError(f"{path}: unsupported format version {version}")
            for key in ("values", "origin", "global_path"):
                if key not in data:
                    raise InputError(f"{path}: missing key {key!r}")
            values = np.array(data["values"])
            origin = np.array(data["origin"])
            gpath = np.array(data["global_path"])
            fields_ = {
                "resolution": _scalar(data, "resolution", float, path),
                "safety_margin": _scalar(data, "safety_margin", float, path),
                "feasible": _scalar(data, "feasible", bool, path),
                "id": _scalar(data, "id", int, path),
                "seed": _scalar(data, "seed", int, path),
                "config": _scalar(data, "config", str, path),
                "n_objects": _scalar(data, "n_objects", int, path),
                "curvature": _scalar(data, "curvature", float, path),
                "collision_fraction": _scalar(data, "collision_fraction", float, path),
                "path_collides": _scalar(data, "path_collides", bool, path),
                "family": _scalar(data, "family", str, path),
            }
    except InputError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{path}: not a readable scenario file ({exc})") from None
    try:
        if values.dtype != np.float64 or gpath.dtype != np.float64:
            raise InputError("values and global_path must be float64")
        grid = OccupancyGrid(values, resolution=fields_["resolution"], origin=origin)
        gp = as_path(gpath, name="global_path")
        if len(gp) != len(gpath):
            raise InputError("global_path has repeated points")
        if fields_["safety_margin"] <= 0:
            raise InputError("safety_margin must be > 0")
        try:
            cfg_dict = json.loads(fields_["config"])
        except ValueError as exc:
            raise InputError(f"config is not valid JSON ({exc})") from None
        cfg = ScenarioConfig.from_dict(cfg_dict)
        if fields_["family"] not in FAMILIES:
            raise InputError(f"unknown family {fields_['family']!r}")
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    except TypeError as exc:  # a config field of the wrong type
        raise InputError(f"{path}: bad config ({exc})") from None
    gp.setflags(write=False)
    return Scenario(
        id=fields_["id"],
        seed=fields_["seed"],
        grid=grid,
        global_path=gp,
        safety_margin=fields_["safety_margin"],
        feasible=fields_["feasible"],
        n_objects=fields_["n_objects"],
        curvature=fields_["curvature"],
        collision_fraction=fields_["collision_fraction"],
        path_collides=fields_["path_collides"],
        family=fields_["family"],
        config=cfg,
    )


def held(directory: str | os.PathLike[str]) -> dict[tuple[int, str], int]:
    """What the scenario files of ``directory`` are of: ``{(seed, config JSON): count}``.

    Every ``scenario_*.npz`` counts, listed in ``index.json`` or not (a file the index
    forgot is still in the folder). Only the ``seed`` and ``config`` keys are read. Empty
    for a folder without scenario files, or no folder.

    Raises
    ------
    InputError
        Naming the file, for one that is not a readable scenario file.
    """
    out: dict[tuple[int, str], int] = {}
    d = Path(directory)
    if not d.is_dir():
        return out
    for f in sorted(d.glob("scenario_*.npz")):
        try:
            with np.load(f, allow_pickle=False) as data:
                key = (_scalar(data, "seed", int, f), _scalar(data, "config", str, f))
            cfg = json.dumps(json.loads(key[1]), sort_keys=True)
        except InputError:
            raise
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise InputError(f"{f}: not a readable scenario file ({exc})") from None
        out[key[0], cfg] = out.get((key[0], cfg), 0) + 1
    return out


def load(path_or_directory: str | os.PathLike[str]) -> Scenario | list[Scenario]:
    """Read one scenario file, or every scenario of a directory (in ``index.json`` order, or
    sorted by file name without an index).

    Raises
    ------
    InputError
        Naming the file, for a missing, unreadable or malformed file.
    """
    p = Path(path_or_directory)
    if p.is_dir():
        index_path = p / "index.json"
        names: Sequence[str]
        if index_path.exists():
            try:
                index = json.loads(index_path.read_text())
                if index.get("format") != _INDEX_FORMAT:
                    raise InputError(f"{index_path}: not an {_INDEX_FORMAT} index")
                names = [str(e["file"]) for e in index["scenarios"]]
            except InputError:
                raise
            except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
                raise InputError(f"{index_path}: unreadable index ({exc})") from None
        else:
            names = sorted(q.name for q in p.glob("scenario_*.npz"))
        return [_load_file(p / n) for n in names]
    if not p.exists():
        raise InputError(f"{p}: no such file or directory")
    return _load_file(p)


