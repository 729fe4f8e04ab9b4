"""``rvp replay``: a real laser log replayed scan by scan through the planner.

For every ``every``-th laser scan of the log:

* the sensed environment is that scan's returns in the world frame (with ``accumulate=N``, the
  union of the returns of the last ``N`` scans);
* the stale global plan is the straight chord from the scan's pose to the point ``lookahead``
  metres further along the recorded trajectory (the polyline of the scan poses); scans with
  less than ``lookahead`` metres of trajectory left, or whose chord is shorter than
  ``min_chord``, are skipped (and counted). With ``plans`` (a bag's recorded
  ``nav_msgs/Path`` topic, ``--plan-topic``) it is instead the leg from the pose to the last
  plan stamped at or before the scan, then on along that plan, ``lookahead`` metres in all
  (:mod:`rvp_pymunk.online.plans`); scans farther than ``lookahead`` from it are skipped;
* the grid is :meth:`~rvp_pymunk.OccupancyGrid.from_points` of all the returns over a window,
  the stale plan's bounding box padded by ``max(2 m, lookahead / 2)``, so a 40 m scan does not
  cost a 1,600 x 1,600 grid;
* :func:`~rvp_pymunk.plan` reshapes the stale plan with ``Params(safety_margin=margin,
  seed=scan)``.

Every plan is then checked by replay itself, not by the planner: ``min_clearance`` is the exact
distance from the local path (a polyline) to every return of the sensed scans, inside the
window or not. A scan is *feasible* when the recorded trajectory between the chord's ends keeps
the margin from those returns: the robot drove there, so a safe path exists (with ``plans``:
the trajectory to its point nearest the plan's end, then to that end), and it is no longer
than the planner's detour bound allows a path to be. The success rate is over feasible scans,
by the exact check; ``false_safe`` counts plans the planner called safe that the exact check
finds closer than the margin.

Outputs (:func:`write_replay`), all or none: ``replay.jsonl`` (one record per
planned scan), ``summary.json``, ``replay.png`` and, with ``frames=True``,
``frames/frame_00000.png ...`` and ``replay.gif`` (drawn by :mod:`._replay_figures`, which
imports matplotlib and PIL in its functions only).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from .._shared.files import FRAMES_OWN, atomic_bytes, is_within, staged_outputs, write_json
from .._shared.types import FloatArray
from .._shared.validate import positive, xy_points
from ..core.environment import MAX_CELLS, OccupancyGrid
from ..core.geometry import arc_length, densify, point_segment_distance
from ..core.params import Params
from ..core.planner import plan
from ..core.problem import MAX_KERNEL_CELLS
from ..errors import InputError
from ..io.laser import OTHER_SKIPPED, REAR_SKIPPED, LaserLog, one_laser, suspect_no_echo
from ..io.rosbag_write import names_a_bag as _is_bag
from ._replay_figures import plot_replay, write_frames
from .plans import RecordedPlans, chord_end, follow, plan_ahead, witness

__all__ = ["ReplayReport", "chord_end", "exact_clearance", "load_log", "load_log_and_plans",
           "plan_ahead", "register", "replay", "write_replay"]

log = logging.getLogger(__name__)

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
    is_bag = _is_bag(p)
    if is_bag:
        from ..io.rosbag import read_laser_bag  # rosbags loads only when a bag is read

        return read_laser_bag(path, scan_topic=scan_topic, odom_topic=odom_topic,
                              laser_frame=laser_frame, base_to_laser=base_to_laser)
    if p.is_dir():
        raise InputError(f"{path}: a folder without metadata.yaml is neither a ROS 2 bag nor a "
                         f"CARMEN log")
    if p.name.lower().endswith(".bag.active"):
        raise InputError(f"{path}: a ROS 1 bag that rosbag record did not close; "
                         "`rosbag reindex` it and name it .bag")
    given = [name for name, v in (("scan_topic", scan_topic), ("odom_topic", odom_topic),
                                  ("laser_frame", laser_frame), ("base_to_laser", base_to_laser))
             if v is not None]
    if given:
        raise InputError(f"{path}: {', '.join(given)}: for ROS bags only, not for a CARMEN log")
    from ..io.carmen import read_carmen

    lg = read_carmen(path, max_range=max_range)
    return lg if lg.pose_source else replace(lg, pose_source="carmen")


# -- geometry -----------------------------------------------------------------------------
def load_log_and_plans(path: str | os.PathLike[str], plan_topic: str, *,
                       scan_topic: str | None = None, odom_topic: str | None = None,
                       laser_frame: str | None = None,
                       base_to_laser: tuple[float, float, float] | None = None
                       ) -> tuple[LaserLog, list[tuple[float, FloatArray]]]:
    """A ROS bag's laser log (as :func:`load_log`) and the global plans recorded on its
    ``nav_msgs/Path`` topic ``plan_topic``, for :func:`replay`'s ``plans``, in one read.

    Raises
    ------
    InputError
        Not a bag, no such Path topic, no plan on it, or plans in another frame than the
        poses (one line naming the file, the topic and both frames).
    """
    p = Path(path)
    if not (p.exists() or p.is_symlink()):
        raise InputError(f"{path}: not found")
    if not _is_bag(p):
        raise InputError(f"{path}: plan_topic: recorded plans are read from ROS bags only")
    from ..io.rosbag import read_bag

    data = read_bag(path, scan_topic=scan_topic, odom_topic=odom_topic,
                    laser_frame=laser_frame, base_to_laser=base_to_laser, path_topic=plan_topic)
    if not data.paths:
        raise InputError(f"{path}: topic {plan_topic}: no messages")
    if not any(len(xy) for _, xy in data.paths):
        raise InputError(f"{path}: topic {plan_topic}: every plan is empty")
    if data.world_frame and data.path_frame and data.world_frame != data.path_frame:
        raise InputError(f"{path}: topic {plan_topic}: the plans are in frame "
                         f"{data.path_frame!r}, the poses in {data.world_frame!r} "
                         f"({data.log.pose_source}); give odom_topic an Odometry in the plans' "
                         f"frame, or a bag whose tf reaches it")
    if not (data.world_frame and data.path_frame):
        log.warning("%s: topic %s: the plans' frame %r and the poses' frame %r cannot be "
                    "compared; taken to be the same", path, plan_topic, data.path_frame,
                    data.world_frame)
    return data.log, data.paths


MAX_DENSE = 10_000_000
"""Most points :func:`exact_clearance` densifies a path into."""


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

    Raises
    ------
    InputError
        For a path that is not a non-empty ``(N, 2)`` array of finite points, points that
        are not an ``(M, 2)`` one (empty: ``inf``), a spacing that is not a positive number,
        or a path too long to densify at it.
    """
    spacing = positive(spacing, "exact_clearance: spacing")
    line = xy_points(path, "exact_clearance: path", min_points=1)
    if (points.size == 0 if isinstance(points, np.ndarray)
            else isinstance(points, list | tuple) and not points):  # [] as well as (0, 2)
        return math.inf
    pts = xy_points(points, "exact_clearance: points")
    if len(line) > 1:
        count = float(np.hypot(*np.diff(line, axis=0).T).sum()) / spacing
        if not count <= MAX_DENSE:
            raise InputError(f"exact_clearance: the path densified at {spacing:g} m is "
                             f"{count:.3g} points (at most {MAX_DENSE:.0e}); raise the spacing")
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


def _window(path: FloatArray, pad: float, res: float) -> tuple[FloatArray, tuple[int, int]]:
    """The grid's origin and shape: the bounding box of ``path``, padded, on the cells."""
    lo = path.min(axis=0) - pad
    hi = path.max(axis=0) + pad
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
           step_budget: int | None = None,
           plans: Sequence[tuple[float, ArrayLike]] | None = None) -> ReplayReport:
    """Replay a laser log through the planner, every ``every``-th scan.

    Parameters
    ----------
    log_ : LaserLog
        The scans, with their poses (:func:`load_log`).
    every : int, optional
        Plan at scans ``0, every, 2 every, ...``.
    lookahead : float, optional
        Length along the recorded trajectory to the chord's end [m]; with ``plans``, the
        stale plan's length in all (the leg from the pose to the plan included), and the
        farthest the pose may be from the plan.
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
        Skip scans whose chord is shorter [m] (the robot turned back); with ``plans``, those
        with less of the plan left ahead (``plan_done``).
    time_budget : float, optional
        Wall-clock bound of each plan [s] (``Params.time_budget``): a real-time planner's
        deadline. A plan cut short returns the best path so far, ``safe`` still exact.
        Not with ``params`` (set it there).
    step_budget : int, optional
        Bound of each plan in integration steps (``Params.step_budget``): like
        ``time_budget``, but the same paths on any machine. Not with ``params``.
    plans : sequence of (stamp, (N, 2) points), optional
        Recorded global plans (a bag's ``nav_msgs/Path`` topic, :func:`load_log_and_plans`),
        in the poses' frame. Given, the stale plan of a scan is the last plan stamped at or
        before it (:class:`~rvp_pymunk.online.plans.RecordedPlans`), seen from the pose
        (:func:`~rvp_pymunk.online.plans.follow`: the leg from the pose to the plan's point
        nearest it, then on along the plan, ``lookahead`` metres in all; the nearest point is
        the earliest within ``margin`` of it, never behind the point reached at an earlier
        scan of the same plan), not the chord. Skipped and counted: scans before the first
        plan or under an empty one (``no_plan``), farther than ``lookahead`` from the plan
        (``off_plan``), or with less than ``min_chord`` of it left (``plan_done``). The
        witness of feasibility is the recorded trajectory from the pose to its point nearest
        the stale plan's end, then to that end.

    In both modes a witness counts only if it is no longer than the planner's detour bound,
    ``max_detour (L + 2 d_c)`` (``L`` the stale plan's length): a path the planner may
    return.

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
    log_ = _front_laser(log_)
    scans = log_.scans
    if not scans:
        raise InputError(f"{log_.source}: no laser scans to replay")
    xy = np.ascontiguousarray(log_.trajectory[:, :2])
    s = arc_length(xy)
    pad = max(2.0, lookahead / 2.0)
    _check_window(base, margin, lookahead, pad, resolution)
    spacing = resolution / 2.0
    returns = [sc.points(max_range=max_range) for sc in scans]
    records: list[dict[str, Any]] = []
    skipped = {"end_of_log": 0, "short_chord": 0}
    recorded = RecordedPlans(plans) if plans is not None else None
    if recorded is not None:
        skipped = {"no_plan": 0, "off_plan": 0, "plan_done": 0}
        _check_timed(log_)
    reached: dict[int, float] = {}  # the arc length reached along each plan
    todo = range(0, len(scans), every)
    for done, i in enumerate(todo, start=1):
        idx = scans[i].index  # among the log's laser messages (a bag's unposed ones dropped)
        p_i = params if params is not None else base.replace(seed=idx)
        sensed = returns[max(0, i - accumulate + 1): i + 1]
        if recorded is not None:
            k = recorded.at(scans[i].stamp)
            seen = None if k < 0 or not len(recorded.points[k]) else follow(
                recorded.points[k], xy[i], lookahead, after=reached.get(k, 0.0), slack=margin)
            why = ("no_plan" if seen is None else "off_plan" if seen.offset > lookahead
                   else "plan_done" if seen.remaining < min_chord else "")
            if why:
                skipped[why] += 1
            else:
                assert seen is not None
                reached[k] = seen.along
                bound = p_i.detour_limit(float(arc_length(seen.path)[-1]))
                rec = _plan_scan(idx, scans[i].pose, seen.path,
                                 witness(xy, s, i, seen.path[-1], bound), np.vstack(sensed),
                                 margin, resolution, spacing, pad, p_i)
                rec["plan_index"], rec["plan_stamp"] = k, float(recorded.stamps[k])
                records.append(rec)
        elif s[-1] - s[i] < lookahead:
            skipped["end_of_log"] += 1
        else:
            start = xy[i].copy()
            end, j = chord_end(xy, s, i, lookahead)
            length = float(np.hypot(*(end - start)))
            if length < min_chord:
                skipped["short_chord"] += 1
            else:
                # the trajectory is a witness only if the planner may return a path that long;
                # else (the robot turned round) a shorter stretch to its nearest vertex, as
                # with recorded plans
                bound = p_i.detour_limit(length)
                driven = (np.vstack([xy[i:j], end[None]]) if lookahead <= bound
                          else witness(xy, s, i, end, bound))
                records.append(_plan_scan(idx, scans[i].pose, np.array([start, end]), driven,
                                          np.vstack(sensed), margin, resolution, spacing, pad,
                                          p_i))
        if progress is not None:
            progress(done, len(todo))
    echo = suspect_no_echo(log_, max_range)
    if echo is not None:
        log.info("%s: %d returns (%.1f %%) at %.3f-%.3f m may be the laser's no-echo value; "
                 "they are planned against as returns (max_range %.2f drops them)",
                 log_.source, echo.readings, 100 * echo.share, echo.low, echo.high,
                 echo.max_range)
    summary = _summary(records, skipped, log_, margin, {
        "every": every, "lookahead": lookahead, "margin": margin, "resolution": resolution,
        "max_range": max_range, "accumulate": accumulate, "min_chord": min_chord,
        "window_pad": pad, "params": params.as_dict() if params is not None else None,
        "time_budget": time_budget, "step_budget": step_budget,
        "global_plan": "chord" if recorded is None else "recorded",
        "plans": None if recorded is None else len(recorded),
    })
    summary["no_echo_suspect"] = None if echo is None else {
        "low": echo.low, "high": echo.high, "readings": echo.readings, "share": echo.share,
        "max_range": echo.max_range}
    return ReplayReport(records=records, summary=summary, log=log_)


def _check_window(p: Params, margin: float, lookahead: float, pad: float, res: float) -> None:
    """That every plan's grid and force kernel are within the planner's bounds, named in
    the options' terms before any scan is planned."""
    side = (lookahead + 2.0 * pad) / res + 2.0  # a plan's bounding box, padded, in cells
    if not side * side <= MAX_CELLS:
        raise InputError(f"resolution: {res:g} m cells make a plan's window up to "
                         f"{side:.3g} x {side:.3g} cells around a {lookahead:g} m lookahead "
                         f"(at most {MAX_CELLS:.0e} cells); coarsen the resolution")
    reach = p.resolve(res).field_cutoff / res
    if not reach <= MAX_KERNEL_CELLS:
        raise InputError(f"margin: {margin:g} m at resolution {res:g} m makes the obstacle "
                         f"force reach {reach:.3g} cells (at most {MAX_KERNEL_CELLS}); lower "
                         "the margin or coarsen the resolution")


def _front_laser(log_: LaserLog) -> LaserLog:
    """:func:`~rvp_pymunk.io.laser.one_laser`, saying so when another laser's scans go."""
    front = one_laser(log_)
    for key, which, kept in (
            (REAR_SKIPPED, "the rear laser (RLASER, ROBOTLASER2)", "the front laser's"),
            (OTHER_SKIPPED, "the scan topic's other lasers (frame_id; the one of the most "
             "scans is replayed)",
             f"those of frame {front.scans[0].frame_id!r}" if front.scans else "")):
        n = front.skipped.get(key, 0) - log_.skipped.get(key, 0)
        if n:
            log.warning("%s: %d scans of %s are not replayed; %s are (each laser's poses are "
                        "its own)", log_.source, n, which, kept)
    return front


def _check_timed(log_: LaserLog) -> None:
    """That the scans' stamps can match recorded plans to them (not all one value)."""
    scans = log_.scans
    if len(scans) > 1 and len({sc.stamp for sc in scans}) == 1:
        raise InputError(f"{log_.source}: plans: every scan has the same stamp "
                         f"({scans[0].stamp}); recorded plans cannot be matched to the scans "
                         "by time")


def _plan_scan(i: int, pose: FloatArray, stale: FloatArray, driven: FloatArray | None,
               pts: FloatArray, margin: float, res: float, spacing: float, pad: float,
               p: Params) -> dict[str, Any]:
    """Plan the stale plan ``stale`` against the returns ``pts`` with ``p`` and check it,
    ``driven`` the witness of feasibility (None: none known); the record of
    ``replay.jsonl``."""
    org, shape = _window(stale, pad, res)
    grid = OccupancyGrid.from_points(pts, res, origin=org, shape=shape)
    t0 = time.perf_counter()
    result = plan(stale, grid, p)
    seconds = time.perf_counter() - t0
    tree = cKDTree(pts) if len(pts) else None
    clearance = exact_clearance(result.path, pts, spacing, tree)
    driven_clearance = (-math.inf if driven is None
                        else exact_clearance(driven, pts, spacing, tree))
    feasible = driven_clearance >= margin
    ok = clearance >= margin
    false_safe = bool(result.safe) and not ok
    outcome = "safe" if ok else ("false_safe" if false_safe else "unsafe")
    log.debug("scan %d: %s, exact clearance %.3f m, %.1f ms", i, result.status.value, clearance,
              seconds * 1e3)
    return {
        "scan": i,
        "pose": [float(v) for v in pose],
        "global_path": stale.tolist(),
        "path": np.asarray(result.path, dtype=np.float64).tolist(),
        "status": result.status.value,
        "safe": bool(result.safe),
        "feasible": bool(feasible),
        "success": bool(ok),
        "outcome": outcome,
        "min_clearance": _json_float(clearance),
        "planner_min_clearance": _json_float(float(result.min_clearance)),
        "trajectory_min_clearance": _json_float(driven_clearance),
        "witness": driven is not None,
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
_BAG_OWN = tuple(f"replay_bag/{g}" for g in ("metadata.yaml", "*.mcap", "*.db3", "*.mcap-wal",
                                              "*.mcap-shm", "*.db3-wal", "*.db3-shm"))
"""The files of an earlier ``replay_bag/`` (a bag folder and nothing else), which a replay
with a bag replaces."""


def write_replay(report: ReplayReport, out: str | os.PathLike[str], *, frames: bool = False,
                 fps: int = 5, progress: Callable[[int, int], None] | None = None,
                 bag: bool = False) -> list[Path]:
    """Write ``replay.jsonl``, ``summary.json``, ``replay.png`` (and the frames and
    ``replay.gif`` with ``frames=True``) into ``out``: all of them or, when one fails or an
    output path is taken by something else (a folder named ``replay.png``), none
    (:func:`rvp_pymunk._shared.files.staged_outputs`). With ``bag=True`` also ``replay_bag/``:
    a ROS 2 bag of the scans, the poses, and at each planned scan the stale plan
    (``/rvp/stale_plan``) and the local path (``/rvp/local_path``) as ``nav_msgs/Path``, to
    open in RViz2 or Foxglove; an existing ``replay_bag/`` is replaced only if it is a bag
    folder and nothing else, and not the log replayed. The frames, GIF and bag of an earlier
    replay into ``out`` that this one does not write are removed (replay's own files only);
    a user's file in ``frames/`` stays."""
    d = Path(out)
    if bag:
        _check_bag_target(d / "replay_bag", report.log.source)
    own = (FRAMES_OWN if frames else ()) + (_BAG_OWN if bag else ())
    with staged_outputs(d, own=own) as stage:
        if bag:
            from ..io.rosbag_write import no_echo_range_max, write_bag

            stamps = {s.index: s.stamp for s in report.log.scans}
            cycles = [{"stamp": stamps[r["scan"]], "global_path": r["global_path"],
                       "path": r["path"]} for r in report.records]
            write_bag(stage / "replay_bag", report.log, cycles=cycles,  # as rvp convert
                      shown_range_max=no_echo_range_max(report.log))
        lines = "".join(json.dumps(r, sort_keys=True, allow_nan=False) + "\n"
                        for r in report.records)
        staged = [atomic_bytes(stage / "replay.jsonl", lines.encode("utf-8")),
                  write_json(stage / "summary.json", report.summary),
                  plot_replay(report, stage / "replay.png")]
        if frames:
            staged += write_frames(report, stage, fps=fps, progress=progress)
        if bag:
            staged.append(stage / "replay_bag")
        written = [d / p.relative_to(stage) for p in staged]
    _remove_stale(d, frames=frames, bag=bag, source=report.log.source)
    return written


def _check_bag_target(old: Path, source: str | os.PathLike[str], *, writer: str = "the bag",
                     out: str = "output folder") -> None:
    """Raise unless ``old`` (``out/replay_bag``) is free, or a bag folder and nothing else
    that is not the log being replayed (``source``). ``writer`` and ``out`` name the bag and
    the output folder in the messages (the command line's ``--bag`` and ``--out``)."""
    from ..io.rosbag_write import is_bag_folder

    if not (old.exists() or old.is_symlink()):
        return
    if is_within(Path(source), old):
        raise InputError(f"{source}: is the bag {writer} would write ({old}); choose another "
                         f"{out}")
    if not is_bag_folder(old):
        raise InputError(f"{old}: exists and is not only a ROS 2 bag; {writer} would replace it "
                         f"(move it away or choose another {out})")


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


def register(sub: Any) -> None:
    """Add ``rvp replay`` to an argparse subparsers object (the command is in
    :mod:`rvp_pymunk.online._replay_cli`)."""
    from ._replay_cli import add_command

    add_command(sub)
