"""Read occupancy maps from files into an :class:`~rvp_pymunk.OccupancyGrid`.

Formats, one module each (this module re-exports their readers):

* **ROS map_server YAML + image** (:mod:`~rvp_pymunk.io.rosmap`: :func:`read_ros_yaml`,
  :func:`write_ros_yaml`), decoded exactly as nav2 Humble's ``map_io`` does (trinary,
  scale and raw modes, ``negate``, channel averaging, alpha);
* a **plain image** read the same way with thresholds given in Python
  (:mod:`~rvp_pymunk.io.image`: :func:`read_image`);
* **Moving AI** ``.map`` benchmark grids (:mod:`~rvp_pymunk.io.movingai`: :func:`read_movingai`);
* **point clouds** in CSV or ``.npy`` (:mod:`~rvp_pymunk.io.pointcloud`: :func:`read_point_cloud`).

:func:`load_grid` picks the reader from the file suffix. Every problem with a file (missing,
unreadable, bad key, bad value) raises :class:`~rvp_pymunk.errors.InputError` whose message
starts with the file's path and names the key or line at fault.

Images and ``.map`` text store their first row at the *top*; the grid's row 0 is at the
bottom (the origin), so rows are flipped on reading and on writing.

Examples
--------
>>> import pathlib, tempfile
>>> with tempfile.TemporaryDirectory() as d:
...     csv = pathlib.Path(d) / "scan.csv"
...     _ = csv.write_text("x,y,weight\\n0.05,0.05,1\\n0.35,0.15,0.5\\n")
...     g = load_grid(csv, resolution=0.1)
>>> g.values.tolist()
[[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.5]]
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..core.environment import OccupancyGrid
from .image import read_image
from .mapfile import PathArg, fail
from .movingai import read_movingai
from .pointcloud import read_point_cloud
from .rosmap import read_ros_yaml, write_ros_yaml

__all__ = [
    "load_grid",
    "read_image",
    "read_movingai",
    "read_point_cloud",
    "read_ros_yaml",
    "write_ros_yaml",
]

_READERS: dict[str, Callable[..., OccupancyGrid]] = {
    ".yaml": read_ros_yaml,
    ".yml": read_ros_yaml,
    ".map": read_movingai,
    ".csv": read_point_cloud,
    ".npy": read_point_cloud,
    ".png": read_image,
    ".pgm": read_image,
}


def load_grid(path: PathArg, **kw: Any) -> OccupancyGrid:
    """Read a map, choosing the reader from the file suffix.

    ``.yaml``/``.yml``: :func:`read_ros_yaml`; ``.map``: :func:`read_movingai`;
    ``.csv``/``.npy``: :func:`read_point_cloud`; ``.png``/``.pgm``: :func:`read_image` (a
    ROS-style trinary image by default). Keyword arguments go to the reader; ``.map``, point
    clouds and images need ``resolution``.

    Raises
    ------
    InputError
        An unsupported suffix, an option the reader does not take, a missing ``resolution``,
        or any error of the reader.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    reader = _READERS.get(suffix)
    if reader is None:
        raise fail(
            p,
            f"unsupported map file type {suffix or '(no suffix)'!r} "
            f"(expected one of {', '.join(sorted(_READERS))})",
        )
    params = inspect.signature(reader).parameters
    options = [k for k, prm in params.items() if prm.kind is inspect.Parameter.KEYWORD_ONLY]
    for k in kw:
        if k not in options:
            raise fail(p, f"option {k!r} is not one of {reader.__name__}'s: {', '.join(options)}")
    for k in options:
        if params[k].default is inspect.Parameter.empty and k not in kw:
            raise fail(p, f"a {suffix} file needs {k}=... ({reader.__name__})")
    return reader(p, **kw)


