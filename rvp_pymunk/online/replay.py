"""``rvp replay``: a real laser log replayed scan by scan through the planner.

For every ``every``-th laser scan of the log:

* the sensed environment is that scan's returns in the world frame (with ``accumulate=N``, the
  union of the returns of the last ``N`` scans);
* the stale global plan is the straight chord from the scan's pose to the point ``lookahead``
  metres further along the recorded trajectory (the polyline of the scan poses); scans with
  less than ``lookahead`` metres of trajectory left, or whose chord is shorter than
  ``min_chord``, are skipped (and counted);
* the grid is :meth:`~rvp_pymunk.OccupancyGrid.from_points` of all the returns over a window,
  the chord's bounding box padded by ``max(2 m, lookahead / 2)``, so a 40 m scan does not cost a
  1,600 x 1,600 grid;
* :func:`~rvp_pymunk.plan` reshapes the chord with ``Params(safety_margin=margin, seed=scan)``.

Every plan is then checked by replay itself, not by the planner: ``min_clearance`` is the exact
distance from the local path (a polyline) to every return of the sensed scans, inside the
window or not. A scan is *feasible* when the recorded trajectory between the chord's ends keeps
the margin from those returns: the robot drove there, so a safe path exists. The success rate
is over feasible scans, by the exact check; ``false_safe`` counts plans the planner called safe
that the exact check finds closer than the margin.

Outputs (:func:`write_replay`), every file written atomically: ``replay.jsonl`` (one record per
planned scan), ``summary.json``, ``replay.png`` and, with ``frames=True``,
``frames/frame_00000.png ...`` and ``replay.gif``. matplotlib and PIL are imported by the
drawing functions only.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from .._shared.files import atomic_bytes, atomic_path, write_json
from .._shared.types import FloatArray
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length, densify, point_segment_distance
from ..core.params import Params
from ..core.planner import plan
from ..errors import InputError
from ..io.laser import LaserLog

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["ReplayReport", "chord_end", "exact_clearance", "load_log", "register", "replay",
           "write_replay"]

log = logging.getLogger(__name__)

BAG_SUFFIXES = (".bag", ".mcap", ".db3")
MAX_RANGE_LIMIT = 1e6
"""The largest ``max_range`` accepted [m]: no laser reaches a thousand kilometres, and larger
values overflow the float32 ranges of the readers."""
OUTCOMES = ("safe", "unsafe", "false_safe")
"""``safe``: the exact check passes; ``false_safe``: the planner said safe, the exact check
does not; ``unsafe``: neither."""


# -- loading ------------------------------------------------------------------------------
def load_log(path: str | os.PathLike[str], *, scan_topic: str | None = None,
             max_range: float = 40.0, odom_topic: str | None = None,
             laser_frame: str | None = None,
             base_to_laser: tuple[float, float, float] | None = None) -> LaserLog:
    """Read a laser log, choosing the reader from the file.

    Parameters
    ----------
    path : str or os.PathLike
        A CARMEN log (``.log``, ``.log.gz``, any other file) or a ROS bag (a folder with
        ``metadata.yaml``, or a ``.bag``, ``.mcap`` or ``.db3`` file).
    scan_topic : str, optional
        The ``sensor_msgs/LaserScan`` topic of a bag (default: the reader's choice).
    max_range : float, optional
        Ranges at or beyond are no return [m] (CARMEN logs), at most :data:`MAX_RANGE_LIMIT`.
    odom_topic, laser_frame, base_to_laser : optional
        The pose source of a bag, as :func:`~rvp_pymunk.io.rosbag.read_bag` takes them.
        ``scan_topic`` and these apply to bags only: given with a CARMEN log, an InputError.

    Returns
    -------
    LaserLog

    Raises
    ------
    InputError
        A bad file.
    OSError
        The file cannot be opened.
    """
    max_range = _check_max_range(max_range, "max_range")
    p = Path(path)
    is_bag = (p.is_dir() and (p / "metadata.yaml").is_file()) or p.suffix.lower() in BAG_SUFFIXES
    if is_bag:
        from ..io.rosbag import read_laser_bag  # rosbags loads only when a bag is read

        return read_laser_bag(path, scan_topic=scan_topic, odom_topic=odom_topic,
                              laser_frame=laser_frame, base_to_laser=base_to_laser)
    if p.is_dir():
        raise InputError(f"{path}: a folder without metadata.yaml is neither a ROS 2 bag nor a "
                         f"CARMEN log")
    given = [name for name, v in (("scan_topic", scan_topic), ("odom_topic", odom_topic),
                                  ("laser_frame", laser_frame), ("base_to_laser", base_to_laser))
             if v is not None]
    if given:
        raise InputError(f"{path}: {', '.join(given)}: for ROS bags only, not for a CARMEN log")
    from ..io.carmen import read_carmen

    lg = read_carmen(path, max_range=max_range)
    return lg if lg.pose_source else replace(lg, pose_source="carmen")


# -- geometry -----------------------------------------------------------------------------
def exact_clearance(path: ArrayLike, points: ArrayLike, spacing: float,
                    tree: cKDTree | None = None) -> float:
    """Exact minimum distance from a polyline to a point set (``inf`` with no points).

    The polyline is densified to ``spacing``; a KD-tree gives the nearest point of every
    vertex, and every densified segment that could come closer than the best vertex (its
    endpoints' distance minus half its length) is measured exactly against the points within
    reach of its midpoint.

    Examples
    --------
    >>> exact_clearance([[0.0, 0.0], [10.0, 0.0]], [[5.0, 2.0], [12.0, 0.0]], 4.0)
    2.0
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return math.inf
    line = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    kd = tree if tree is not None else cKDTree(pts)
    dense = densify(line, spacing) if len(line) > 1 else line
    d, _ = kd.query(dense)
    best = float(d.min())
    if len(dense) < 2:
        return best
    a, b = dense[:-1], dense[1:]
    half = 0.5 * np.hypot(*(b - a).T)
    near = np.minimum(d[:-1], d[1:])
    for k in np.nonzero(near - half < best)[0]:
        idx = kd.query_ball_point(0.5 * (a[k] + b[k]), float(near[k] + half[k]))
        if idx:
            best = min(best, float(point_segment_distance(pts[idx], a[k], b[k]).min()))
    return best


def chord_end(xy: FloatArray, s: FloatArray, i: int, lookahead: float) -> tuple[FloatArray, int]:
    """The point ``lookahead`` metres after vertex ``i`` along the polyline ``xy`` (arc
    lengths ``s``), and the index ``j`` of the first vertex at or beyond it; ``j == len(xy)``
    when the polyline is too short.

    Examples
    --------
    >>> xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    >>> end, j = chord_end(xy, arc_length(xy), 0, 2.0)
    >>> end.tolist(), j
    ([1.0, 1.0], 2)
    """
    target = s[i] + lookahead
    j = int(np.searchsorted(s, target, side="left"))
    if j >= len(xy):
        return xy[-1].copy(), len(xy)
    if s[j] == target:
        return xy[j].copy(), j
    t = (target - s[j - 1]) / (s[j] - s[j - 1])
    return xy[j - 1] + t * (xy[j] - xy[j - 1]), j


def _window(a: FloatArray, b: FloatArray, pad: float, res: float
            ) -> tuple[FloatArray, tuple[int, int]]:
    lo = np.minimum(a, b) - pad
    hi = np.maximum(a, b) + pad
    org = np.floor(lo / res) * res
    span = np.ceil((hi - org) / res).astype(np.int64)
    return org, (int(span[1]), int(span[0]))


# -- the replay ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ReplayReport:
    """What :func:`replay` found: one record per planned scan and the summary."""

    records: list[dict[str, Any]]
    """One dict per planned scan (the lines of ``replay.jsonl``)."""
    summary: dict[str, Any]
    """Counts, rates, timing and the options (``summary.json``)."""
    log: LaserLog = field(repr=False)
    """The replayed log (for the drawings)."""


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _check_int(value: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InputError(f"{name}: must be an integer >= 1, got {value!r}")
    return int(value)


def _check_pos(value: float, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise InputError(f"{name}: must be a positive number, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{name}: must be a positive number, got {value!r}")
    return v


def _check_max_range(value: float, name: str) -> float:
    v = _check_pos(value, name)
    if v > MAX_RANGE_LIMIT:
        raise InputError(f"{name}: must be at most {MAX_RANGE_LIMIT:g} m, got {value!r}")
    return v


def _sha256(source: str) -> str | None:
    p = Path(source)
    h = hashlib.sha256()
    if p.is_file():
        files = [p]
    elif p.is_dir():
        files = sorted(f for f in p.rglob("*") if f.is_file())
    else:
        return None
    for f in files:
        if p.is_dir():
            h.update(str(f.relative_to(p)).encode() + b"\0")
        with open(f, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def replay(log_: LaserLog, *, every: int = 1, lookahead: float = 8.0, margin: float = 0.3,
           resolution: float = 0.05, max_range: float = 40.0, accumulate: int = 1,
           params: Params | None = None, progress: Callable[[int, int], None] | None = None,
           min_chord: float = 0.5, time_budget: float | None = None,
           step_budget: int | None = None) -> ReplayReport:
    """Replay a laser log through the planner, every ``every``-th scan.

    Parameters
    ----------
    log_ : LaserLog
        The scans, with their poses (:func:`load_log`).
    every : int, optional
        Plan at scans ``0, every, 2 every, ...``.
    lookahead : float, optional
        Length along the recorded trajectory to the chord's end [m].
    margin : float, optional
        Safety margin [m], of the planner and of the exact checks.
    resolution : float, optional
        Grid cell size [m]; the exact checks densify paths to ``resolution / 2``.
    max_range : float, optional
        Returns at or beyond this range are ignored [m]; at most :data:`MAX_RANGE_LIMIT`.
    accumulate : int, optional
        The sensed environment is the returns of the last ``accumulate`` scans.
    params : Params, optional
        Planner parameters, used as given (their ``safety_margin`` is then the margin of the
        checks); default ``Params(safety_margin=margin, seed=scan)``.
    progress : callable, optional
        ``progress(done, total)`` after every considered scan.
    min_chord : float, optional
        Skip scans whose chord is shorter [m] (the robot turned back).
    time_budget : float, optional
        Wall-clock bound of each plan [s] (``Params.time_budget``): a real-time planner's
        deadline. A plan cut short returns the best path so far, ``safe`` still exact.
        Not with ``params`` (set it there).
    step_budget : int, optional
        Bound of each plan in integration steps (``Params.step_budget``): like
        ``time_budget``, but the same paths on any machine. Not with ``params``.

    Returns
    -------
    ReplayReport

    Raises
    ------
    InputError, ParamsError
        An option out of its domain.

    Examples
    --------
    A robot drives along the middle of a 2 m wide corridor; its laser sees both walls.

    >>> from rvp_pymunk.io.laser import Scan
    >>> a = np.linspace(-np.pi / 2, np.pi / 2, 181)
    >>> with np.errstate(divide="ignore"):
    ...     r = np.where(np.abs(np.sin(a)) > 0.05, 1.0 / np.abs(np.sin(a)), np.inf)
    >>> scans = tuple(Scan(index=k, stamp=float(k), pose=np.array([0.5 * k, 0.0, 0.0]),
    ...                    angle_min=-np.pi / 2, angle_increment=np.pi / 180, ranges=r,
    ...                    range_min=0.05, range_max=40.0) for k in range(30))
    >>> rep = replay(LaserLog("corridor", scans), every=10, lookahead=5.0, margin=0.3,
    ...              resolution=0.1)
    >>> [(r["scan"], r["feasible"], r["outcome"]) for r in rep.records]
    [(0, True, 'safe'), (10, True, 'safe')]
    >>> rep.summary["success_rate"], rep.summary["skipped"]
    (1.0, {'end_of_log': 1, 'short_chord': 0})
    """
    every = _check_int(every, "every")
    accumulate = _check_int(accumulate, "accumulate")
    lookahead = _check_pos(lookahead, "lookahead")
    resolution = _check_pos(resolution, "resolution")
    max_range = _check_max_range(max_range, "max_range")
    min_chord = _check_pos(min_chord, "min_chord")
    if params is not None and not isinstance(params, Params):
        raise InputError(f"params: expected a Params, got {type(params).__name__}")
    if time_budget is not None:
        if params is not None:
            raise InputError("time_budget: give it in params (Params.time_budget) instead")
        time_budget = _check_pos(time_budget, "time_budget")
    if step_budget is not None:
        if params is not None:
            raise InputError("step_budget: give it in params (Params.step_budget) instead")
        step_budget = _check_int(step_budget, "step_budget")
    if params is None:
        # validates the margin and the step budget's bound
        base = Params(safety_margin=margin, time_budget=time_budget, step_budget=step_budget)
        margin = float(base.safety_margin)
    else:
        base = params
        margin = float(params.safety_margin)
    scans = log_.scans
    if not scans:
        raise InputError(f"{log_.source}: no laser scans to replay")
    xy = np.ascontiguousarray(log_.trajectory[:, :2])
    s = arc_length(xy)
    pad = max(2.0, lookahead / 2.0)
    spacing = resolution / 2.0
    returns = [sc.points(max_range=max_range) for sc in scans]
    records: list[dict[str, Any]] = []
    skipped = {"end_of_log": 0, "short_chord": 0}
    todo = range(0, len(scans), every)
    for done, i in enumerate(todo, start=1):
        if s[-1] - s[i] < lookahead:
            skipped["end_of_log"] += 1
        else:
            start = xy[i].copy()
            end, j = chord_end(xy, s, i, lookahead)
            if float(np.hypot(*(end - start))) < min_chord:
                skipped["short_chord"] += 1
            else:
                records.append(_plan_scan(i, scans[i].pose, start, end,
                                          np.vstack([xy[i:j], end[None]]),
                                          np.vstack(returns[max(0, i - accumulate + 1): i + 1]),
                                          margin, resolution, spacing, pad,
                                          params if params is not None else base.replace(seed=i)))
        if progress is not None:
            progress(done, len(todo))
    summary = _summary(records, skipped, log_, margin, {
        "every": every, "lookahead": lookahead, "margin": margin, "resolution": resolution,
        "max_range": max_range, "accumulate": accumulate, "min_chord": min_chord,
        "window_pad": pad, "params": params.as_dict() if params is not None else None,
        "time_budget": time_budget, "step_budget": step_budget,
    })
    return ReplayReport(records=records, summary=summary, log=log_)


def _plan_scan(i: int, pose: FloatArray, start: FloatArray, end: FloatArray,
               driven: FloatArray, pts: FloatArray, margin: float, res: float, spacing: float,
               pad: float, p: Params) -> dict[str, Any]:
    """Plan and check one scan with ``p``; the record of ``replay.jsonl``."""
    org, shape = _window(start, end, pad, res)
    grid = OccupancyGrid.from_points(pts, res, origin=org, shape=shape)
    chord = np.array([start, end])
    t0 = time.perf_counter()
    result = plan(chord, grid, p)
    seconds = time.perf_counter() - t0
    tree = cKDTree(pts) if len(pts) else None
    clearance = exact_clearance(result.path, pts, spacing, tree)
    driven_clearance = exact_clearance(driven, pts, spacing, tree)
    feasible = driven_clearance >= margin
    ok = clearance >= margin
    false_safe = bool(result.safe) and not ok
    outcome = "safe" if ok else ("false_safe" if false_safe else "unsafe")
    log.debug("scan %d: %s, exact clearance %.3f m, %.1f ms", i, result.status.value, clearance,
              seconds * 1e3)
    return {
        "scan": i,
        "pose": [float(v) for v in pose],
        "global_path": chord.tolist(),
        "path": np.asarray(result.path, dtype=np.float64).tolist(),
        "status": result.status.value,
        "safe": bool(result.safe),
        "feasible": bool(feasible),
        "success": bool(ok),
        "outcome": outcome,
        "min_clearance": _json_float(clearance),
        "planner_min_clearance": _json_float(float(result.min_clearance)),
        "trajectory_min_clearance": _json_float(driven_clearance),
        "false_safe": false_safe,
        "time_s": seconds,
        "iterations": int(result.iterations),
        "steps": int(result.steps),
        "rescued": bool(result.rescued),
        "points": len(pts),
        "grid_shape": list(shape),
    }


def _summary(records: list[dict[str, Any]], skipped: dict[str, int], log_: LaserLog,
             margin: float, options: dict[str, Any]) -> dict[str, Any]:
    feas = [r for r in records if r["feasible"]]
    times = np.array([r["time_s"] for r in records], dtype=np.float64)
    return {
        "log": Path(log_.source).name,
        "log_sha256": _sha256(log_.source),
        "laser_scans": len(log_.scans),
        "pose_source": log_.pose_source or None,
        "skipped_messages": {k: int(v) for k, v in sorted(log_.skipped.items()) if v},
        "scans": len(records),
        "skipped": dict(skipped),
        "feasible": len(feas),
        "successes": sum(r["success"] for r in feas),
        "success_rate": (sum(r["success"] for r in feas) / len(feas)) if feas else None,
        "success_rate_all": (sum(r["success"] for r in records) / len(records)) if records else None,
        "planner_safe": sum(r["safe"] for r in records),
        "false_safe": sum(r["false_safe"] for r in records),
        "statuses": {k: sum(r["status"] == k for r in records)
                     for k in sorted({r["status"] for r in records})},
        "median_time_s": float(np.median(times)) if len(times) else None,
        "p99_time_s": float(np.percentile(times, 99)) if len(times) else None,
        "max_time_s": float(times.max()) if len(times) else None,
        "options": options,
    }


# -- outputs ------------------------------------------------------------------------------
def write_replay(report: ReplayReport, out: str | os.PathLike[str], *, frames: bool = False,
                 fps: int = 5, progress: Callable[[int, int], None] | None = None,
                 bag: bool = False) -> list[Path]:
    """Write ``replay.jsonl``, ``summary.json``, ``replay.png`` (and the frames and
    ``replay.gif`` with ``frames=True``) into ``out``, each file atomically. With ``bag=True``
    also ``replay_bag/``: a ROS 2 bag of the scans, the poses, and at each planned scan the
    stale plan (``/rvp/stale_plan``) and the local path (``/rvp/local_path``) as
    ``nav_msgs/Path``, to open in RViz2 or Foxglove. The frames, GIF and bag of an earlier
    replay into ``out`` that this one does not write are removed (replay's own files only)."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    if bag:
        from ..io.rosbag_write import write_bag

        stamps = {s.index: s.stamp for s in report.log.scans}
        cycles = [{"stamp": stamps[r["scan"]], "global_path": r["global_path"], "path": r["path"]}
                  for r in report.records]
        bag_dir = write_bag(d / "replay_bag", report.log, cycles=cycles, overwrite=True)
    lines = "".join(json.dumps(r, sort_keys=True, allow_nan=False) + "\n" for r in report.records)
    written = [atomic_bytes(d / "replay.jsonl", lines.encode("utf-8")),
               write_json(d / "summary.json", report.summary),
               plot_replay(report, d / "replay.png")]
    if frames:
        written += write_frames(report, d, fps=fps, progress=progress)
    if bag:
        written.append(bag_dir)
    _remove_stale(d, frames=frames, bag=bag, source=report.log.source)
    return written


def _remove_stale(d: Path, *, frames: bool, bag: bool, source: str) -> None:
    """Remove what an earlier replay into ``d`` wrote and this one did not (``frames/`` and
    ``replay.gif`` without ``frames``, ``replay_bag/`` without ``bag``), so the folder holds
    one run's outputs. Only replay's own files go: the frames folder's ``frame_*.png`` files
    (the folder itself if nothing else is in it), and ``replay_bag/`` only if it is a ROS 2
    bag folder and nothing else, and not the log being replayed (``source``); anything else
    is kept and logged."""
    from ..io.rosbag_write import _remove_bag, is_bag_folder

    if not frames:
        gif = d / "replay.gif"
        if gif.is_file() and not gif.is_symlink():
            gif.unlink()
        fdir = d / "frames"
        if fdir.is_dir() and not fdir.is_symlink():
            for old in fdir.glob("frame_*.png"):
                if old.is_file() and not old.is_symlink():
                    old.unlink()
            try:
                fdir.rmdir()
            except OSError:
                log.warning("%s: kept, it holds more than replay's frames", fdir)
    old_bag = d / "replay_bag"
    if bag or not (old_bag.exists() or old_bag.is_symlink()):
        return
    src = Path(os.path.abspath(source))
    here = Path(os.path.abspath(old_bag))
    if src == here or here in src.parents:
        return  # the log being replayed: never the outputs' to remove
    if is_bag_folder(old_bag):
        _remove_bag(old_bag)
    else:
        log.warning("%s: kept, it is not only a ROS 2 bag", old_bag)


_COLOURS = {"safe": "tab:green", "unsafe": "tab:red", "false_safe": "magenta"}


def _map_points(report: ReplayReport, limit: int = 300_000) -> FloatArray:
    mr = float(report.summary["options"]["max_range"])
    pts = [sc.points(max_range=mr) for sc in report.log.scans]
    allp = np.vstack(pts) if pts else np.zeros((0, 2))
    if len(allp) > limit:
        allp = allp[:: int(math.ceil(len(allp) / limit))]
    return allp


def _sensed(report: ReplayReport, i: int) -> FloatArray:
    o = report.summary["options"]
    lo = max(0, i - int(o["accumulate"]) + 1)
    pts = [sc.points(max_range=float(o["max_range"])) for sc in report.log.scans[lo: i + 1]]
    return np.vstack(pts)


def _worst(report: ReplayReport, k: int = 4) -> list[dict[str, Any]]:
    """The failed records with the least clearance (or the least clear ones if none failed)."""
    def key(r: dict[str, Any]) -> float:
        c = r["min_clearance"]
        return math.inf if c is None else float(c)

    failed = [r for r in report.records if not r["success"]]
    pool = failed if failed else list(report.records)
    return sorted(pool, key=key)[:k]


def _draw_record(ax: Axes, report: ReplayReport, r: dict[str, Any], *, pad: float) -> None:
    pts = _sensed(report, r["scan"])
    g = np.asarray(r["global_path"])
    path = np.asarray(r["path"])
    lo = np.minimum(g.min(axis=0), path.min(axis=0))
    hi = np.maximum(g.max(axis=0), path.max(axis=0))
    mid, half = (lo + hi) / 2, float((hi - lo).max()) / 2 + pad
    ax.plot(*pts.T, ".", color="0.2", ms=2)
    ax.plot(*g.T, "--", color="tab:blue", lw=1)
    ax.plot(*path.T, "-", color=_COLOURS[r["outcome"]], lw=1.5)
    ax.plot(*g[0], "o", color="k", ms=3)
    if len(pts) and r["min_clearance"] is not None:      # the return nearest to the path
        d, _ = cKDTree(densify(path, 0.01)).query(pts)
        near = pts[int(np.argmin(d))]
        ax.plot(*near, "x", color=_COLOURS[r["outcome"]], ms=6)
    if half > 0:
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal")


def _new_figure(w: float, h: float, dpi: int) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, target: Path, dpi: int) -> Path:
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi)
    return target


def plot_replay(report: ReplayReport, target: str | os.PathLike[str]) -> Path:
    """The whole log: the map of all returns (light), the trajectory, every planned path
    coloured by outcome, and the worst cases as insets; written atomically."""
    from matplotlib.lines import Line2D

    fig = _new_figure(11, 9, 100)
    ax = fig.add_axes((0.06, 0.06, 0.62, 0.88))
    m = _map_points(report)
    ax.plot(*m.T, ",", color="0.75", rasterized=True)
    tr = report.log.trajectory
    ax.plot(tr[:, 0], tr[:, 1], "-", color="k", lw=0.6)
    for r in report.records:
        p = np.asarray(r["path"])
        ax.plot(*p.T, "-", color=_COLOURS[r["outcome"]], lw=1.0 if r["outcome"] == "safe" else 1.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    sm = report.summary
    rate = sm["success_rate"]
    ax.set_title(f"{sm['log']}: {sm['scans']} plans, {sm['feasible']} feasible, success "
                 f"{'-' if rate is None else f'{100 * rate:.1f} %'}, false safe {sm['false_safe']}",
                 fontsize=10)
    n = {k: sum(r["outcome"] == k for r in report.records) for k in OUTCOMES}
    ax.legend(handles=[Line2D([], [], color="k", lw=0.6, label="recorded trajectory")]
              + [Line2D([], [], color=_COLOURS[k], label=f"{k.replace('_', ' ')} ({n[k]})")
                 for k in OUTCOMES], loc="best", fontsize=8)
    worst = _worst(report)
    for k, r in enumerate(worst):
        ins = fig.add_axes((0.72, 0.76 - k * 0.24, 0.26, 0.17))
        _draw_record(ins, report, r, pad=1.0)
        c = r["min_clearance"]
        ins.set_title(f"scan {r['scan']} {r['status']}, {r['outcome'].replace('_', ' ')}\n"
                      f"clearance {'-' if c is None else f'{c:.2f}'} m, feasible {r['feasible']}",
                      fontsize=7)
        ins.tick_params(labelsize=6)
    return _save(fig, Path(target), 100)


def write_frames(report: ReplayReport, out: str | os.PathLike[str], *, fps: int = 5,
                 progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """``out/frames/frame_00000.png ...`` (one per planned scan: the map, the current scan,
    the chord and the reshaped path around the robot) and ``out/replay.gif``."""
    from PIL import Image

    d = Path(out) / "frames"
    d.mkdir(parents=True, exist_ok=True)
    for old in d.glob("frame_*.png"):
        old.unlink()
    m = _map_points(report, limit=200_000)
    tr = report.log.trajectory
    half = float(report.summary["options"]["lookahead"]) + 3.0
    paths: list[Path] = []
    for k, r in enumerate(report.records):
        fig = _new_figure(5, 5, 80)
        ax = fig.add_axes((0.1, 0.08, 0.86, 0.84))
        x, y, th = r["pose"]
        near = (np.abs(m[:, 0] - x) < half) & (np.abs(m[:, 1] - y) < half)
        ax.plot(*m[near].T, ",", color="0.75")
        ax.plot(tr[:, 0], tr[:, 1], "-", color="0.4", lw=0.6)
        _draw_record(ax, report, r, pad=0.0)
        ax.plot([x, x + 0.6 * math.cos(th)], [y, y + 0.6 * math.sin(th)], "k-", lw=2)
        ax.set_xlim(x - half, x + half)
        ax.set_ylim(y - half, y + half)
        c = r["min_clearance"]
        ax.set_title(f"scan {r['scan']}: {r['status']}, {r['outcome'].replace('_', ' ')}, "
                     f"clearance {'-' if c is None else f'{c:.2f}'} m", fontsize=8)
        ax.tick_params(labelsize=6)
        paths.append(_save(fig, d / f"frame_{k:05d}.png", 80))
        if progress is not None:
            progress(k + 1, len(report.records))
    gif = Path(out) / "replay.gif"
    if paths:
        images = []
        for f in paths:
            with Image.open(f) as im:
                images.append(im.convert("RGB").convert("P", palette=Image.Palette.ADAPTIVE))
        with atomic_path(gif) as tmp:
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=int(1000 / max(1, fps)), loop=0)
        paths.append(gif)
    return paths


# -- command line -------------------------------------------------------------------------
def register(sub: Any) -> None:
    """Add ``rvp replay`` to an argparse subparsers object (the command is in
    :mod:`rvp_pymunk.online._replay_cli`)."""
    from ._replay_cli import add_command

    add_command(sub)
