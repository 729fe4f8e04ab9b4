"""Scene files: one planning problem in a TOML file (read with :mod:`tomllib`).

A scene names the sensed environment, the desired global path, parameter overrides and
the seed. Paths of files are relative to the scene file. Every mistake is reported as an
:class:`~rvp_pymunk.errors.InputError` naming the file and the key, e.g.
``scenes/x.toml: [path].points: need at least 2 points``; unknown keys are rejected with
the nearest valid name suggested.

Format::

    name = "one obstacle"            # optional
    description = "..."              # optional
    seed = 0                         # optional, overrides params.seed

    [environment]
    kind = "shapes"                  # shapes | image | ros_yaml | movingai | points
    extent = [0.0, 20.0, 0.0, 10.0]  # shapes: xmin, xmax, ymin, ymax [m]
    resolution = 0.2                 # shapes, image, movingai, points [m]
    # file = "maps/x.yaml"           # image, ros_yaml, movingai, points
    # origin = [0.0, 0.0]            # image, movingai, points (image: [x, y, yaw] too)
    # unknown = "occupied"           # ros_yaml, image: occupied | free | weight in [0, 1]
    # padding = 1.0                  # points [m]
    # crop = [x0, x1, y0, y1]        # any kind: keep only this window [m]

    [[environment.shapes]]           # any kind: obstacles added on top (the new ones)
                                     # each must cover a cell centre of the grid
    type = "circle"                  # circle | box | polygon | blob
    center = [10.0, 5.0]
    radius = 1.0
    weight = 1.0                     # optional, the obstacle weight eps > 0

    [path]
    points = [[1.0, 5.0], [19.0, 5.0]]   # or: file = "path.csv" (x, y per line)

    [params]                         # any field of rvp_pymunk.Params
    safety_margin = 0.3

    [drive]                          # drive scenes (``rvp drive``); instead of [path] (not both):
    start = [2.0, 8.0]               # the global path is planned on the stale map
    goal = [28.0, 3.0]               #   (without the added shapes) from start to goal
    speed = 1.0                      # optional [m/s], rate [Hz], sensor_range [m],
    rate = 10.0                      #   lookahead [m], time_budget [s]: all > 0
    # sensor = "lidar"               # optional: lidar | grid (see rvp_pymunk.online.drive)
    # beams = 360                    # optional, lidar: 1 .. 100,000
    # step_budget = 300              # optional: integration steps per plan, 1 .. 1,000,000
    # fov = 360.0                    # optional, lidar: field of view in (0, 360] degrees

    [[drive.moving]]                 # optional: moving obstacles, seen by the lidar only
    shape = "circle"                 # the only shape
    radius = 0.3                     # [m] > 0
    start = [14.0, 4.0]              # either start [m] and velocity [m/s] ...
    velocity = [0.0, 1.0]
    # waypoints = [[14, 4], [14, 10]]  # ... or at least 2 waypoints [m] and speed [m/s] > 0
    # speed = 1.0
    # loop = true                    #   optional: round the waypoints again and again
    # name = "person"                # optional, for reports

A moving obstacle's speed is at most :data:`~rvp_pymunk.io.moving.MAX_SPEED` (1000 m/s),
its coordinates within ``MAX_COORD`` (1e9 m), and a loop may be lapped at most
:data:`~rvp_pymunk.io.moving.MAX_LAPS` (1e6) times in the longest drive at the scene's rate
(10,000 cycles).

A scene file is at most :data:`MAX_SCENE_BYTES` (16 MiB); a larger one (or an endless one
such as ``/dev/zero``) is refused after reading that much.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from .._shared.files import read_capped
from .._shared.hints import did_you_mean
from .._shared.types import FloatArray
from ..core.budget import check_steps
from ..core.environment import MAX_CELLS, OccupancyGrid
from ..core.geometry import as_path
from ..core.params import MAX_STEPS, Params
from ..errors import InputError, RVPError
from . import maps, shapes
from .laser import MAX_BEAMS
from .moving import MAX_LAPS, MovingCircle
from .pointcloud import read_xy_csv
from .rosmap import ros_yaml_image

__all__ = ["MAX_CYCLES", "MAX_SCENE_BYTES", "SENSORS", "Scene", "drive_settings", "load_scene"]



_TOP = {"name", "description", "seed", "environment", "path", "params", "drive"}
_ENV = {
    "kind", "extent", "resolution", "file", "origin", "unknown", "padding", "crop", "shapes",
    "negate", "occupied_thresh", "free_thresh", "mode",
}
_KIND_KEYS = {
    "shapes": {"extent", "resolution"},
    "image": {"file", "resolution", "origin", "unknown", "negate", "occupied_thresh",
              "free_thresh", "mode"},
    "ros_yaml": {"file", "unknown"},
    "movingai": {"file", "resolution", "origin"},
    "points": {"file", "resolution", "origin", "padding"},
}
_SHAPE_KEYS = {
    "circle": {"center", "radius"},
    "box": {"center", "size", "angle"},
    "polygon": {"vertices"},
    "blob": {"center", "radius", "lobes", "roughness", "seed"},
}
_PATH = {"points", "file"}
_DRIVE = {"start", "goal", "speed", "rate", "sensor_range", "lookahead", "time_budget", "moving",
          "sensor", "beams", "fov", "step_budget"}
_MOVING = {"shape", "radius", "start", "velocity", "waypoints", "speed", "loop", "name"}
MAX_CYCLES = 10_000
"""Cap of the number of cycles of :func:`rvp_pymunk.online.drive.drive` (the default's and
``--max-cycles``); here since a scene's waypoint loops are checked against the longest
drive."""
SENSORS = ("lidar", "grid")
"""What ``rvp drive`` senses with; ``[drive].sensor`` and ``--sensor``."""


@dataclass(frozen=True)
class Scene:
    """A loaded scene."""

    name: str
    description: str
    source: Path
    grid: OccupancyGrid
    """The sensed environment (map plus added shapes)."""
    global_path: FloatArray
    params: Params
    stale_grid: OccupancyGrid | None = None
    """The map without the added shapes (what a global planner knew), if shapes were added."""
    drive: Mapping[str, Any] | None = None
    moving: tuple[MovingCircle, ...] = ()
    """The moving obstacles of ``[[drive.moving]]`` (not in :attr:`grid`)."""
    inputs: tuple[Path, ...] = ()
    """The scene file and every file it names (resolved): no output may replace them."""


class _Ctx:
    def __init__(self, source: Path) -> None:
        self.source = source
        self.inputs: list[Path] = [source.resolve()]

    def fail(self, where: str, what: str) -> InputError:
        return InputError(f"{self.source}: {where}: {what}")

    def keys(self, table: Mapping[str, Any], allowed: set[str], where: str) -> None:
        for k in table:
            if k not in allowed:
                hint = did_you_mean(k, allowed)
                raise self.fail(f"{where}.{k}" if where else k, f"unknown key{hint}")

    def table(self, doc: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
        if key not in doc:
            raise self.fail(f"[{key}]" if not where else f"{where}.{key}", "missing")
        v = doc[key]
        if not isinstance(v, dict):
            raise self.fail(f"[{key}]", "expected a table")
        return v

    def number(self, t: Mapping[str, Any], key: str, where: str, *, positive: bool = False,
               default: float | None = None) -> float:
        if key not in t:
            if default is not None:
                return default
            raise self.fail(f"{where}.{key}", "missing")
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(f"{where}.{key}", f"expected a finite number, got {v!r}")
        if positive and v <= 0:
            raise self.fail(f"{where}.{key}", f"must be > 0, got {v!r}")
        return float(v)

    def vector(self, t: Mapping[str, Any], key: str, where: str, n: int | tuple[int, ...]
               ) -> list[float]:
        if key not in t:
            raise self.fail(f"{where}.{key}", "missing")
        v = t[key]
        ns = (n,) if isinstance(n, int) else n
        if not isinstance(v, list) or len(v) not in ns:
            want = " or ".join(str(k) for k in ns)
            raise self.fail(f"{where}.{key}", f"expected a list of {want} numbers, got {v!r}")
        out = []
        for x in v:
            if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
                raise self.fail(f"{where}.{key}", f"expected finite numbers, got {x!r}")
            out.append(float(x))
        return out

    def file(self, t: Mapping[str, Any], where: str) -> Path:
        if "file" not in t:
            raise self.fail(f"{where}.file", "missing")
        v = t["file"]
        if not isinstance(v, str) or not v or "\0" in v:  # no file name holds a NUL
            raise self.fail(f"{where}.file", f"expected a file name, got {v!r}")
        p = (self.source.parent / v).resolve()
        if not p.is_file():
            raise self.fail(f"{where}.file", f"no such file: {v}")
        self.inputs.append(p)
        return p


def _shape(ctx: _Ctx, t: Any, where: str) -> shapes.Shape:
    if not isinstance(t, dict):
        raise ctx.fail(where, "expected a table")
    kind = t.get("type")
    if not isinstance(kind, str) or kind not in _SHAPE_KEYS:
        hint = did_you_mean(kind, _SHAPE_KEYS)
        raise ctx.fail(f"{where}.type", f"expected one of {sorted(_SHAPE_KEYS)}, got {kind!r}{hint}")
    ctx.keys(t, _SHAPE_KEYS[kind] | {"type", "weight"}, where)
    w = ctx.number(t, "weight", where, positive=True, default=1.0)
    try:
        if kind == "circle":
            c = ctx.vector(t, "center", where, 2)
            return shapes.Circle((c[0], c[1]), ctx.number(t, "radius", where, positive=True), w)
        if kind == "box":
            c = ctx.vector(t, "center", where, 2)
            s = ctx.vector(t, "size", where, 2)
            return shapes.Box((c[0], c[1]), (s[0], s[1]),
                              ctx.number(t, "angle", where, default=0.0), w)
        if kind == "polygon":
            vs = t.get("vertices")
            if not isinstance(vs, list) or len(vs) < 3:
                raise ctx.fail(f"{where}.vertices", "need at least 3 [x, y] vertices")
            pts = [tuple(ctx.vector({"vertices": v}, "vertices", where, 2)) for v in vs]
            try:
                return shapes.Polygon(tuple((p[0], p[1]) for p in pts), w)
            except InputError as exc:
                msg = str(exc).removeprefix("Polygon.vertices: ")
                raise ctx.fail(f"{where}.vertices", msg) from None
        c = ctx.vector(t, "center", where, 2)
        lobes = t.get("lobes", 5)
        seed = t.get("seed", 0)
        if not isinstance(lobes, int) or isinstance(lobes, bool) or lobes < 1:
            raise ctx.fail(f"{where}.lobes", f"expected a positive integer, got {lobes!r}")
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise ctx.fail(f"{where}.seed", f"expected an integer, got {seed!r}")
        return shapes.Blob((c[0], c[1]), ctx.number(t, "radius", where, positive=True), lobes,
                           ctx.number(t, "roughness", where, default=0.3), seed, w)
    except InputError as exc:
        if str(exc).startswith(str(ctx.source)):
            raise
        raise ctx.fail(where, str(exc)) from None


def _environment(ctx: _Ctx, env: Mapping[str, Any]) -> tuple[OccupancyGrid, OccupancyGrid | None]:
    w = "[environment]"
    ctx.keys(env, _ENV, w)
    kind = env.get("kind")
    if not isinstance(kind, str) or kind not in _KIND_KEYS:
        hint = did_you_mean(kind, _KIND_KEYS)
        raise ctx.fail(f"{w}.kind", f"expected one of {sorted(_KIND_KEYS)}, got {kind!r}{hint}")
    ctx.keys(env, _KIND_KEYS[kind] | {"kind", "shapes", "crop"}, w)
    try:
        if kind == "shapes":
            x0, x1, y0, y1 = ctx.vector(env, "extent", w, 4)
            if x1 <= x0 or y1 <= y0:
                raise ctx.fail(f"{w}.extent", "need xmin < xmax and ymin < ymax")
            res = ctx.number(env, "resolution", w, positive=True)
            cells = ((x1 - x0) / res) * ((y1 - y0) / res)
            if not cells <= MAX_CELLS:
                raise ctx.fail(f"{w}.extent", f"a grid of {cells:.3g} cells at resolution {res} m "
                               f"is too large (at most {MAX_CELLS:.0e})")
            shape = (max(1, round((y1 - y0) / res)), max(1, round((x1 - x0) / res)))
            base = OccupancyGrid(np.zeros(shape), res, (x0, y0))
        elif kind == "ros_yaml":
            yaml_path = ctx.file(env, w)
            base = maps.read_ros_yaml(yaml_path, unknown=env.get("unknown", "occupied"))
            ctx.inputs.append(ros_yaml_image(yaml_path).resolve())  # its image is read too
        elif kind == "image":
            res = ctx.number(env, "resolution", w, positive=True)
            org = ctx.vector(env, "origin", w, (2, 3)) if "origin" in env else [0.0, 0.0]
            base = maps.read_image(
                ctx.file(env, w), resolution=res, origin=tuple(org),
                negate=_flag(ctx, env, "negate", w),
                occupied_thresh=ctx.number(env, "occupied_thresh", w, default=0.65),
                free_thresh=ctx.number(env, "free_thresh", w, default=0.25),
                mode=str(env.get("mode", "trinary")), unknown=env.get("unknown", "occupied"),
            )
        elif kind == "movingai":
            res = ctx.number(env, "resolution", w, positive=True)
            org = ctx.vector(env, "origin", w, 2) if "origin" in env else [0.0, 0.0]
            base = maps.read_movingai(ctx.file(env, w), resolution=res, origin=tuple(org))
        else:
            res = ctx.number(env, "resolution", w, positive=True)
            porg = ctx.vector(env, "origin", w, 2) if "origin" in env else None
            base = maps.read_point_cloud(
                ctx.file(env, w), resolution=res, origin=porg,
                padding=ctx.number(env, "padding", w, default=1.0),
            )
    except InputError as exc:
        if str(exc).startswith(str(ctx.source)):
            raise
        raise ctx.fail(w, str(exc)) from None
    if "crop" in env:
        base = _crop(ctx, base, ctx.vector(env, "crop", w, 4))
    raw = env.get("shapes", [])
    if not isinstance(raw, list):
        raise ctx.fail(f"{w}.shapes", "expected an array of tables [[environment.shapes]]")
    objs = [_shape(ctx, t, f"{w}.shapes[{k}]") for k, t in enumerate(raw)]
    if not objs:
        return base, None

    def refuse(k: int, obj: shapes.Shape) -> None:
        raise _marks_no_cell(ctx, obj, base, f"{w}.shapes[{k}]")

    return shapes.add_shapes(base, objs, unmarked=refuse), base


def _marks_no_cell(ctx: _Ctx, obj: shapes.Shape, grid: OccupancyGrid, where: str
                   ) -> InputError:
    """The error for a shape that marks no cell of ``grid`` (a cell is marked when its
    centre is inside): the planner and its checks would not know it, and a path through it
    would be called safe."""
    x0, x1, y0, y1 = obj.bounds()
    gx0, gy0 = grid.origin
    h, w = grid.shape
    gx1, gy1 = gx0 + w * grid.resolution, gy0 + h * grid.resolution
    if x1 < gx0 or x0 > gx1 or y1 < gy0 or y0 > gy1:
        why = (f"lies outside the grid (x {gx0:g} to {gx1:g}, y {gy0:g} to {gy1:g} m), "
               "so it would mark no cell")
    else:
        why = (f"covers no cell centre at {grid.resolution:g} m cells, so it would mark no "
               "cell; make it larger or the cells smaller")
    return ctx.fail(where, why)


def _flag(ctx: _Ctx, t: Mapping[str, Any], key: str, where: str) -> bool:
    v = t.get(key, False)
    if v not in (True, False, 0, 1) or isinstance(v, float):
        raise ctx.fail(f"{where}.{key}", f"expected true, false, 0 or 1, got {v!r}")
    return bool(v)


def _crop(ctx: _Ctx, g: OccupancyGrid, box: list[float]) -> OccupancyGrid:
    x0, x1, y0, y1 = box
    gx0, gx1, gy0, gy1 = g.extent
    if x1 <= max(x0, gx0) or x0 >= gx1 or y1 <= max(y0, gy0) or y0 >= gy1 or x1 <= x0 or y1 <= y0:
        raise ctx.fail("[environment].crop", "the window does not overlap the map")
    return g.crop((x0, y0), (x1, y1))


def _path(ctx: _Ctx, t: Mapping[str, Any]) -> FloatArray:
    w = "[path]"
    ctx.keys(t, _PATH, w)
    if ("points" in t) == ("file" in t):
        raise ctx.fail(w, "give exactly one of 'points' or 'file'")
    if "points" in t:
        raw: Any = t["points"]
        where = f"{w}.points"
    else:
        f = ctx.file(t, w)
        where = f"{w}.file"
        try:
            raw = read_xy_csv(f)
        except InputError as exc:
            raise ctx.fail(where, f"{f.name}: not a CSV of x, y numbers ({exc})") from None
        if raw.size == 0:
            raise ctx.fail(where, f"{f.name}: no points in the file")
        if raw.ndim == 2 and raw.shape[1] > 2:
            raw = raw[:, :2]
    try:
        return as_path(raw, name=where)
    except InputError as exc:
        msg = str(exc)
        raise ctx.fail(where, msg.split(": ", 1)[1] if ": " in msg else msg) from None


def _planned_path(ctx: _Ctx, drive: Mapping[str, Any], known: OccupancyGrid, params: Params
                  ) -> FloatArray:
    """The global path of a drive scene: planned on the stale map from start to goal."""
    from ..core.globalplan import global_plan

    start = ctx.vector(drive, "start", "[drive]", 2)
    goal = ctx.vector(drive, "goal", "[drive]", 2)
    if start == goal:  # finite floats both
        raise ctx.fail("[drive].goal", f"{goal} is the same point as [drive].start "
                       "(a drive needs a goal apart from its start)")
    d_c = params.safety_margin
    for name, pt in (("start", start), ("goal", goal)):
        if known.clearance([pt])[0] < d_c:
            raise ctx.fail(f"[drive].{name}", f"{pt} is closer than {d_c} m to the map's obstacles")
    return global_plan(known, start, goal, clearance=1.5 * d_c)


def _path_given(ctx: _Ctx, doc: Mapping[str, Any], drive: Mapping[str, Any] | None) -> bool:
    """Whether the global path is ``[path]`` (else it is planned from ``[drive]`` start and
    goal); one of the two, each complete: either alone would be dropped silently."""
    ends = [k for k in ("start", "goal") if drive is not None and k in drive]
    if ends and "path" in doc:
        raise ctx.fail(f"[path], [drive].{'/'.join(ends)}", "give either [path] or [drive] "
                       "start and goal (the global path is planned from them), not both")
    if len(ends) == 1:
        other = "goal" if ends[0] == "start" else "start"
        raise ctx.fail(f"[drive].{ends[0]}", f"without [drive].{other} (the global path is "
                       "planned from start to goal; or give [path] instead)")
    return not ends


def _moving(ctx: _Ctx, raw: Any, rate: float) -> tuple[MovingCircle, ...]:
    """The ``[[drive.moving]]`` obstacles of a drive at ``rate`` [Hz]."""
    if not isinstance(raw, list):
        raise ctx.fail("[drive].moving", "expected an array of tables [[drive.moving]]")
    out = []
    for k, t in enumerate(raw):
        w = f"[drive].moving[{k}]"
        if not isinstance(t, dict):
            raise ctx.fail(w, "expected a table")
        ctx.keys(t, _MOVING, w)
        kind = t.get("shape", "circle")
        if kind != "circle":
            raise ctx.fail(f"{w}.shape", f"expected 'circle', got {kind!r}")
        r = ctx.number(t, "radius", w, positive=True)
        name = t.get("name", f"moving[{k}]")
        if not isinstance(name, str):
            raise ctx.fail(f"{w}.name", f"expected a string, got {name!r}")
        if ("velocity" in t) == ("waypoints" in t):
            raise ctx.fail(w, "give exactly one of 'velocity' (with 'start') or 'waypoints' "
                              "(with 'speed')")
        if "velocity" in t:
            for bad in ("speed", "loop"):
                if bad in t:
                    raise ctx.fail(f"{w}.{bad}", "only with 'waypoints'")
            kw: dict[str, Any] = {"start": ctx.vector(t, "start", w, 2),
                                  "velocity": ctx.vector(t, "velocity", w, 2)}
        else:
            if "start" in t:
                raise ctx.fail(f"{w}.start", "only with 'velocity' (waypoints start at the first)")
            wps = t["waypoints"]
            if not isinstance(wps, list) or len(wps) < 2:
                raise ctx.fail(f"{w}.waypoints", "need at least 2 [x, y] points")
            pts = [ctx.vector({"waypoints": v}, "waypoints", w, 2) for v in wps]
            if all(p == pts[0] for p in pts):
                raise ctx.fail(f"{w}.waypoints", "all points are the same")
            kw = {"waypoints": pts, "speed": ctx.number(t, "speed", w, positive=True),
                  "loop": _flag(ctx, t, "loop", w)}
        try:
            out.append(MovingCircle(r, name=name, **kw))
        except InputError as exc:  # its message starts with the argument, a key of ours
            key, _, what = str(exc).partition(": ")
            raise ctx.fail(f"{w}.{key}", what) from None
        _check_laps(ctx, out[-1], w, rate)
    return tuple(out)


def _check_laps(ctx: _Ctx, m: MovingCircle, where: str, rate: float) -> None:
    """Refuse a waypoint loop lapped more than ``MAX_LAPS`` times in the longest drive at
    ``rate`` (``MAX_CYCLES`` cycles): its breakpoints could not be listed after the drive."""
    duration = MAX_CYCLES / rate
    if m.laps(duration) + 1 >= MAX_LAPS:
        length = m.speed * duration / m.laps(duration)
        raise ctx.fail(where, f"a loop of {length:.3g} m at {m.speed:g} m/s is lapped "
                              f"{m.laps(duration):.3g} times in the longest drive at {rate:g} Hz "
                              f"({MAX_CYCLES:,} cycles, {duration:g} s), more than {MAX_LAPS:.0e}; "
                              "lengthen the loop or slow it down")


def _drive_keys(ctx: _Ctx, drive: Mapping[str, Any]) -> None:
    """Check the scalar keys of ``[drive]``."""
    for k in ("speed", "rate", "sensor_range", "lookahead", "time_budget"):
        if k in drive:
            ctx.number(drive, k, "[drive]", positive=True)
    if "sensor" in drive and drive["sensor"] not in SENSORS:
        raise ctx.fail("[drive].sensor", f"expected one of {list(SENSORS)}, got "
                       f"{drive['sensor']!r}{did_you_mean(str(drive['sensor']), SENSORS)}")
    b = drive.get("beams", 1)
    if isinstance(b, bool) or not isinstance(b, int) or not 1 <= b <= MAX_BEAMS:
        raise ctx.fail("[drive].beams", f"expected an integer in [1, {MAX_BEAMS:,}], got {b!r}")
    sb = drive.get("step_budget", 1)
    if isinstance(sb, bool) or not isinstance(sb, int) or not 1 <= sb <= MAX_STEPS:
        raise ctx.fail("[drive].step_budget",
                       f"expected an integer in [1, {MAX_STEPS:,}], got {sb!r}")
    if "fov" in drive:
        f = ctx.number(drive, "fov", "[drive]", positive=True)
        if f > 360:
            raise ctx.fail("[drive].fov", f"must be in (0, 360] degrees, got {f!r}")


def _params(ctx: _Ctx, t: Mapping[str, Any], seed: Any) -> Params:
    names = {f.name for f in fields(Params)}
    ctx.keys(t, names, "[params]")
    kw = dict(t)
    if seed is not None:
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise ctx.fail("seed", f"expected an integer, got {seed!r}")
        kw["seed"] = seed
    try:
        return Params(**kw)
    except RVPError as exc:
        msg = str(exc).removeprefix("Params.")
        field = msg.split(":", 1)[0]
        # the top-level seed overrides [params].seed: a bad one is the top-level key's
        key = "seed" if field == "seed" and seed is not None else "[params]." + field
        raise ctx.fail(key, msg.split(": ", 1)[-1]) from None


MAX_SCENE_BYTES = 16 * 1024 * 1024
"""The largest scene file :func:`load_scene` reads [bytes]."""


def _read_capped(src: Path, cap: int) -> bytes:
    """At most ``cap`` bytes of ``src``; :class:`InputError` if it holds more."""
    try:
        data = read_capped(src, cap)
    except OSError as exc:
        raise InputError(f"{src}: cannot read scene file ({exc.strerror or exc})") from None
    if data is None:
        size = f"{cap / 2**20:g} MiB" if cap >= 2**20 else f"{cap} bytes"
        raise InputError(f"{src}: scene file larger than {size} "
                         "(a scene is a small TOML file; maps go in files it names)")
    return data


def load_scene(path: str | Path) -> Scene:
    """Read and validate a scene file.

    Raises
    ------
    InputError
        Naming the file and the key for every problem (missing file, a file larger than
        :data:`MAX_SCENE_BYTES`, bad TOML, unknown or missing key, wrong value).
    """
    src = Path(path)
    ctx = _Ctx(src)
    text = _read_capped(src, MAX_SCENE_BYTES)
    try:
        doc = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{src}: not valid TOML ({exc})") from None
    ctx.keys(doc, _TOP, "")
    env = ctx.table(doc, "environment", "")
    grid, stale = _environment(ctx, env)
    ptab = doc.get("params", {})
    if not isinstance(ptab, dict):
        raise ctx.fail("[params]", "expected a table")
    params = _params(ctx, ptab, doc.get("seed"))
    drive = doc.get("drive")
    if drive is not None:
        if not isinstance(drive, dict):
            raise ctx.fail("[drive]", "expected a table")
        ctx.keys(drive, _DRIVE, "[drive]")
        _drive_keys(ctx, drive)
    moving = (_moving(ctx, drive.get("moving", []), float(drive.get("rate", 10.0)))
              if drive is not None else ())
    if drive is None or _path_given(ctx, doc, drive):
        gpath = _path(ctx, ctx.table(doc, "path", ""))
    else:
        gpath = _planned_path(ctx, drive, stale if stale is not None else grid, params)
    name = doc.get("name", src.stem)
    desc = doc.get("description", "")
    if not isinstance(name, str) or not isinstance(desc, str):
        raise ctx.fail("name", "name and description must be strings")
    return Scene(name, desc, src, grid, gpath, params, stale, drive, moving, tuple(ctx.inputs))


def drive_settings(scene: Scene, **given: Any) -> dict[str, Any]:
    """The drive of ``scene``: each setting ``given`` (not None), else as its ``[drive]``
    table sets it, else the default: ``speed`` [m/s] 1, ``rate`` [Hz] 10, ``sensor_range``
    [m] 8, ``lookahead`` [m] 12, ``sensor`` ``"lidar"``, ``beams`` 360, ``fov_deg`` 360,
    ``time_budget`` [s] the ``[params]`` one (None: no budget), ``step_budget`` None (the
    ``[params]`` one)."""
    d = dict(scene.drive or {})
    budget = d.get("time_budget", scene.params.time_budget)
    steps = d.get("step_budget")
    out: dict[str, Any] = {
        "speed": float(d.get("speed", 1.0)), "rate": float(d.get("rate", 10.0)),
        "sensor_range": float(d.get("sensor_range", 8.0)),
        "lookahead": float(d.get("lookahead", 12.0)), "sensor": str(d.get("sensor", "lidar")),
        "beams": int(d.get("beams", 360)), "fov_deg": float(d.get("fov", 360.0)),
        "time_budget": float(budget) if budget is not None else None,
        "step_budget": int(steps) if steps is not None else None,
    }
    for key, value in given.items():
        if key not in out:
            raise TypeError(f"drive_settings: no setting {key!r}")
        if value is not None:
            out[key] = check_steps(value, key) if key == "step_budget" else value
    return out
