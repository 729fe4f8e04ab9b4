"""``rvp drive``: a vehicle follows its local path at constant speed and replans every cycle.

The vehicle knows the stale map everywhere and senses the true world within sensor range, so
obstacles that appeared since the global plan show up as it approaches. Two sensors:

``"lidar"`` (the default)
    A simulated laser (:class:`~rvp_pymunk.online.lidar.LaserModel`, ``beams`` over ``fov``,
    range ``sensor_range``) cast from the vehicle's pose into the true map and the scene's
    moving obstacles at the cycle's time: only what a beam reaches is seen (occlusion).
    What the vehicle plans against at a cycle is its stale map plus the current scan's
    points: :meth:`~rvp_pymunk.OccupancyGrid.from_points` of the stale map's occupied cell
    centres and the scan's returns, over the stale map's extent, every point kept, so the
    replanner's window and its safety verdict measure to the exact returns as ``rvp replay``
    does. Nothing is remembered from earlier scans (a new obstacle out of sight is unknown).
``"grid"``
    The true map's cells within ``sensor_range`` of the pose, the stale map beyond (no
    occlusion; moving obstacles are not supported).

At every control
sample (``rate`` Hz) the :class:`~rvp_pymunk.replan.Replanner` plans a local path from the
current pose; the vehicle then moves ``speed / rate`` metres along it. If the local path
is unsafe, the vehicle moves only along its safe prefix (and stops if there is none). If it is
closer than the margin to what it senses (``invalid_start``: something came up to it), it backs
straight away from the nearest sensed point by up to one step, if that gains clearance and
passes no closer to any other sensed point. With
the lidar it also predicts motion (``predict``, on by default): a
:class:`~rvp_pymunk.online.tracking.Tracker` follows what the stale map does not explain from
scan to scan, and the points of what moves, shifted along its velocity over the next second,
are planned against like returns, so the vehicle keeps the margin from where a person will be
and waits where its path would cross in front of them. Without it (``--no-predict``) a moving
obstacle is planned around where the current scan sees it.

Every run is bounded: it ends at the goal (within :data:`GOAL_TOLERANCE`), after 20 cycles
without moving (stalled), after :data:`NO_PROGRESS_CYCLES` cycles without getting nearer the
goal (no progress: e.g. a moving obstacle parked on it, the vehicle circling), or after
``max_cycles`` cycles, by default ``3 L / (speed / rate) + 50`` for a global path of length
``L``, at most :data:`MAX_CYCLES` (10,000); the report's ``outcome`` says which. A sensor
range beyond the map's diagonal sees the whole map, so it is bounded by the diagonal. A start
or goal closer than the safety margin to the true map's obstacles is refused.

Safety is judged with one definition for every obstacle: the vehicle's position coming
closer than the safety margin to it is a ``collision`` (to a static obstacle of the true map,
and to a moving obstacle's surface alike); ``contact`` says whether it entered a moving one.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._shared.files import FRAMES_OWN, check_outputs, left_from_before, staged_outputs, write_json
from .._shared.types import FloatArray
from .._shared.validate import integer_option, number_option
from .._shared.validate import positive_option as _positive
from ..core.budget import check_steps
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length
from ..core.planner import Result
from ..errors import InputError
from ..io.laser import MAX_BEAMS, Scan
from ..io.moving import MAX_LAPS, MovingCircle
from ..io.scenes import MAX_CYCLES, SENSORS, Scene, drive_settings, load_scene
from .lidar import LaserModel
from .prefix import advance as _advance
from .prefix import retreat as _retreat
from .prefix import safe_prefix as _safe_prefix
from .replanner import Replanner
from .tracking import Tracker, scan_returns

__all__ = ["GOAL_TOLERANCE", "MAX_CYCLES", "NO_PROGRESS_CYCLES", "RANGE_MIN", "DriveReport",
           "closest_approach", "drive", "register", "sense", "sense_lidar", "sensed_grid"]

GOAL_TOLERANCE = 0.01
"""The vehicle has reached the goal when it is within this distance of it [m]. A cycle's
move ends on the goal when the goal is less than a step away along the local path."""

NO_PROGRESS_CYCLES = 300
"""A run ends (``outcome`` "no progress ...") after this many cycles in a row in which the
vehicle got no nearer the goal (by 1 cm) than it had been, measured as the larger of its
distance to the goal and the global path's length left beyond its progress."""

RANGE_MIN = 0.05
"""The simulated lidar's ``range_min`` [m]: the sensor range must exceed it."""

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DriveReport:
    reached_goal: bool
    collision: bool
    """The driven trajectory came closer than the safety margin to a true static obstacle
    or to a moving obstacle's surface (see :attr:`moving`): one definition for both."""
    min_clearance: float
    cycles: int
    plan_times: list[float]
    trajectory: FloatArray
    global_path: FloatArray
    statuses: list[str] = field(default_factory=list)
    safety_margin: float = 0.0
    reroutes: int = 0
    outcome: str = ""
    """``"reached the goal"``, ``"stalled"``, ``"no progress toward the goal in N cycles"``
    or ``"did not reach the goal in N cycles"``."""
    timed: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """``(M, 3)``: ``t, x, y`` of the vehicle, every vertex it drove through with its time
    (it covers each cycle's piece at constant speed in ``1 / rate`` s; standing still too)."""
    moving: list[dict[str, Any]] = field(default_factory=list)
    """Per moving obstacle: ``name``, ``radius``, ``closest_approach`` (the least distance of
    the vehicle's position to its surface over the run, < 0 inside, exact), ``time`` of it,
    ``collision`` (closest approach < the safety margin, as for static obstacles) and
    ``contact`` (closest approach < 0: the vehicle's position entered it)."""
    sensor: str = "grid"
    min_clearance_squares: float = math.inf
    """Least distance of the trajectory to the true map's occupied cells as whole squares
    (:attr:`min_clearance` measures to their centres, as the grid sensor plans)."""
    blocked: dict[str, Any] | None = None
    """When the replanner's last reroute found no global route that keeps the margin on
    what the vehicle knew (:attr:`~rvp_pymunk.online.replanner.Replanner.blocked`):
    the exact least ``clearance`` [m] of the best route found, and a ``point`` ``[x, y]``
    near where it is least. It tells why a vehicle stalled."""

    def as_dict(self) -> dict[str, Any]:
        t = np.asarray(self.plan_times) if self.plan_times else np.zeros(1)
        return {
            "reached_goal": self.reached_goal,
            "collision": self.collision,
            "min_clearance": self.min_clearance if math.isfinite(self.min_clearance) else None,
            "min_clearance_squares": self.min_clearance_squares
            if math.isfinite(self.min_clearance_squares) else None,
            "safety_margin": self.safety_margin,
            "cycles": self.cycles,
            "plan_time_s": {
                "median": float(np.median(t)),
                "p99": float(np.percentile(t, 99)),
                "max": float(t.max()),
                "per_cycle": [float(x) for x in self.plan_times],
            },
            "statuses": {s: self.statuses.count(s) for s in sorted(set(self.statuses))},
            "reroutes": self.reroutes,
            "outcome": self.outcome,
            "sensor": self.sensor,
            "moving": self.moving,
            "blocked": self.blocked,
            "driven_length": float(arc_length(self.trajectory)[-1]) if len(self.trajectory) > 1
            else 0.0,
            "trajectory": self.timed.tolist(),
        }


def sense(true_grid: OccupancyGrid, prior: OccupancyGrid, pose: FloatArray, rng_m: float
          ) -> OccupancyGrid:
    """What the vehicle knows at ``pose``: the true map within ``rng_m``, the prior beyond.

    Both grids must share geometry (the scene's map plus new obstacles, and the map alone).
    It keeps what the checks measure to: cells (as ``true_grid``'s) or exact points.
    """
    if "points" in (true_grid.sensed, prior.sensed):  # (points may lie beyond the raster)
        if "squares" in (true_grid.sensed, prior.sensed):
            raise InputError("sense: a grid of exact points and one of squares cannot merge")
        tp, pp = true_grid.points, prior.points
        tin, out = np.hypot(*(tp - pose).T) <= rng_m, np.hypot(*(pp - pose).T) > rng_m
        w = np.concatenate((true_grid.weights[tin], prior.weights[out]))
        return OccupancyGrid.from_points(np.vstack((tp[tin], pp[out])), true_grid.resolution,
                                         weights=w, origin=true_grid.origin, shape=true_grid.shape)
    rng_m = min(float(rng_m), _diagonal(true_grid, pose))  # (its square never overflows)
    xs, ys = true_grid.cell_centres()
    near = (xs[None, :] - pose[0]) ** 2 + (ys[:, None] - pose[1]) ** 2 <= rng_m**2
    values = np.where(near, true_grid.values, prior.values)
    return OccupancyGrid(values, true_grid.resolution, true_grid.origin, cells=true_grid.cells)


def sense_lidar(true_grid: OccupancyGrid, prior: OccupancyGrid, pose: ArrayLike,
                laser: LaserModel, moving: Sequence[MovingCircle] = (), t: float = 0.0,
                index: int = 0, tracker: Tracker | None = None,
                clear_of: tuple[FloatArray, float] | None = None) -> tuple[OccupancyGrid, Scan]:
    """What the vehicle knows at ``pose`` (x, y, heading) with a laser: the stale map
    ``prior`` plus the returns of a scan of ``true_grid`` and ``moving`` at time ``t``,
    and, given a ``tracker`` (of this prior), the points it predicts for what moves
    (``clear_of``: see :meth:`~rvp_pymunk.online.tracking.Tracker.predicted`).

    Returns
    -------
    (OccupancyGrid, Scan)
        :meth:`~rvp_pymunk.OccupancyGrid.from_points` of the prior's sensed points (their
        weights; see :func:`sensed_grid`) and the scan's returns (weight 1), on the prior's
        geometry: its safety checks measure to exactly those points. And the scan.
    """
    scan = laser.scan(true_grid, pose, moving, t=t, index=index)
    return sensed_grid(prior, scan, tracker=tracker, t=t, clear_of=clear_of), scan


def sensed_grid(prior: OccupancyGrid, scan: Scan, *, tracker: Tracker | None = None,
                t: float | None = None, clear_of: tuple[FloatArray, float] | None = None
                ) -> OccupancyGrid:
    """What a vehicle knows after a real or simulated ``scan``, for
    :meth:`Replanner.update <rvp_pymunk.online.replanner.Replanner.update>`: the stale map
    ``prior``'s sensed points (their weights: its cell centres, or its exact points; a prior
    of ``cells="squares"`` is an ``InputError``) and the scan's returns (weight 1), and,
    given a ``tracker`` (of this prior), the points it predicts for what moves, its
    :meth:`~rvp_pymunk.online.tracking.Tracker.update` at time ``t`` (``clear_of``: the
    vehicle's ``(xy, radius)``, which no sweep enters). On the prior's geometry, as
    :meth:`~rvp_pymunk.OccupancyGrid.from_points`: the safety checks measure to exactly those
    points. ``t`` [s] is required with a tracker (its scans' times increase).
    """
    if prior.sensed == "squares":  # a grid of points cannot hold squares: not their centres
        raise InputError("sensed_grid: a prior of cells='squares' cannot merge with exact "
                         "returns (a grid of points); give a prior of centres or of points")
    hits = scan_returns(scan, "sensed_grid")
    if tracker is not None:
        if t is None:
            raise InputError("sensed_grid: t (the scan's time) is required with a tracker")
        hits = np.vstack((hits, tracker.update(scan, t, clear_of)))
    pts = np.vstack((prior.points, hits))
    w = np.concatenate((prior.weights, np.ones(len(hits))))
    return OccupancyGrid.from_points(pts, prior.resolution, weights=w, origin=prior.origin,
                                     shape=prior.shape)


def _segment_origin_distance(a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Least ``|a + u (b - a)|`` over ``u`` in [0, 1] per row, and its ``u``."""
    ab = b - a
    den = np.einsum("ij,ij->i", ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(den > 0, -np.einsum("ij,ij->i", a, ab) / den, 0.0)
    u = np.clip(u, 0.0, 1.0)
    return np.hypot(*(a + u[:, None] * ab).T), u


def closest_approach(timed: ArrayLike, obstacle: MovingCircle) -> tuple[float, float]:
    """Least distance of the vehicle to ``obstacle``'s surface, and when (exact).

    ``timed`` is ``(M, 3)`` of ``t, x, y`` (:attr:`DriveReport.timed`), the vehicle moving
    linearly between rows. The timeline is split at the rows' times and at the obstacle's
    :meth:`~rvp_pymunk.io.moving.MovingCircle.breakpoints` (its waypoint arrivals), the
    vehicle's position interpolated there: on each piece both move linearly, so the least
    distance of the piece is that of the relative motion's segment to the origin (closed
    form), and the least over the pieces is the exact least distance of the two motions.
    """
    tx = np.asarray(timed, dtype=np.float64).reshape(-1, 3)
    if len(tx) > 1:
        t = tx[:, 0]
        extra = obstacle.breakpoints(float(t[0]), float(t[-1]))
        if len(extra):  # drop the breakpoints at a row's time (the nearest row, O(B log M))
            j = np.clip(np.searchsorted(t, extra), 1, len(t) - 1)
            near = np.minimum(np.abs(extra - t[j - 1]), np.abs(extra - t[j]))
            extra = extra[near > 1e-12]
        if len(extra):
            i = np.clip(np.searchsorted(t, extra, side="right") - 1, 0, len(t) - 2)
            span = t[i + 1] - t[i]
            u = np.where(span > 0, (extra - t[i]) / np.where(span > 0, span, 1.0), 0.0)
            xy = tx[i, 1:] + u[:, None] * (tx[i + 1, 1:] - tx[i, 1:])
            tx = np.vstack((tx, np.column_stack((extra, xy))))
            tx = tx[np.argsort(tx[:, 0], kind="stable")]
    c = np.array([obstacle.position(t) for t in tx[:, 0]])
    rel = tx[:, 1:] - c
    if len(rel) == 1:
        return float(np.hypot(*rel[0]) - obstacle.radius), float(tx[0, 0])
    d, u = _segment_origin_distance(rel[:-1], rel[1:])
    k = int(np.argmin(d))
    when = float(tx[k, 0] + u[k] * (tx[k + 1, 0] - tx[k, 0]))
    return float(d[k] - obstacle.radius), when


def _diagonal(grid: OccupancyGrid, pose: FloatArray | None = None) -> float:
    """A range that covers the whole grid from ``pose`` (its diagonal plus the distance of
    ``pose`` from the grid's corner): any larger sensor range sees the same."""
    x0, x1, y0, y1 = grid.extent
    d = math.hypot(x1 - x0, y1 - y0)
    if pose is not None:
        d += math.hypot(float(pose[0]) - x0, float(pose[1]) - y0)
    return d


def drive(
    scene: Scene,
    *,
    speed: float | None = None,
    rate: float | None = None,
    sensor_range: float | None = None,
    lookahead: float | None = None,
    time_budget: float | None = None,
    max_cycles: int | None = None,
    on_cycle: Callable[[int, FloatArray, Result, OccupancyGrid], None] | None = None,
    sensor: str | None = None,
    beams: int | None = None,
    fov: float | None = None,
    moving: Sequence[MovingCircle] | None = None,
    on_scan: Callable[[int, Scan, list[tuple[FloatArray, float]]], None] | None = None,
    predict: bool = True,
    step_budget: int | None = None,
) -> DriveReport:
    """Simulate the vehicle on ``scene`` (see the module docstring).

    Every setting not given is the scene's ``[drive]`` one, as for ``rvp drive``, else the
    default named here (:func:`drive_settings`).

    Parameters
    ----------
    scene : Scene
        A drive scene: the true grid, the stale grid, the global path on the stale one.
    speed, rate : float
        Vehicle speed [m/s] (1) and replanning rate [Hz] (10); it moves ``speed / rate`` per
        cycle.
    sensor_range : float
        What it sees of the true map [m] (8); bounded by the map's diagonal.
    lookahead, time_budget
        Passed to the :class:`~rvp_pymunk.replan.Replanner` (12 m; the scene's
        ``[drive]`` or ``[params]`` budget).
    max_cycles : int, optional
        Bound of the cycles; by default ``3 L / (speed / rate) + 50``, at most
        :data:`MAX_CYCLES`.
    on_cycle : callable, optional
        Called after every plan with ``(cycle, pose, result, sensed_grid)``.
    sensor : {"lidar", "grid"}
        How it senses (see the module docstring; ``"lidar"``).
    beams, fov
        The lidar's beam count (360) and field of view [rad] (``2 pi``; ``[drive].fov`` is
        in degrees) around the heading (the direction of the last move).
    moving : sequence of MovingCircle, optional
        Moving obstacles (by default the scene's); cycle ``k`` (from 1) happens at time
        ``(k - 1) / rate``.
    on_scan : callable, optional
        With the lidar, called before every plan with ``(cycle, scan, [(centre, radius)
        of each moving obstacle now])``.
    predict : bool, optional
        With the lidar, track what the stale map does not explain from scan to scan and
        plan against where the moving things will be over the next second too
        (:class:`~rvp_pymunk.online.tracking.Tracker`).
    step_budget : int, optional
        Each plan's integration steps (``Params.step_budget``; the scene's ``[drive]`` one,
        else its ``[params]`` one).

    Raises
    ------
    InputError
        For a non-positive or non-finite speed, rate, sensor range or lookahead, a lidar's
        sensor range not above :data:`RANGE_MIN`, a ``max_cycles`` not in
        [1, :data:`MAX_CYCLES`], an unknown sensor, moving obstacles with the grid sensor,
        or a start or goal closer than the safety margin to the true map's obstacles.
    """
    given = drive_settings(scene, speed=speed, rate=rate, sensor_range=sensor_range,
                           lookahead=lookahead, time_budget=time_budget, sensor=sensor,
                           beams=beams, fov_deg=None,
                           step_budget=step_budget)
    speed, rate, sensor_range, lookahead, time_budget, sensor, beams = (given[k] for k in (
        "speed", "rate", "sensor_range", "lookahead", "time_budget", "sensor", "beams"))
    fov = math.radians(given["fov_deg"]) if fov is None else fov  # the bits given, if given
    steps = given["step_budget"]
    params = scene.params if steps is None else scene.params.replace(step_budget=steps)
    movers = tuple(scene.moving if moving is None else moving)
    _check_args(scene, movers, sensor, max_cycles, speed=speed, rate=rate,
                sensor_range=sensor_range, lookahead=lookahead)
    sensor_range = min(float(sensor_range), _diagonal(scene.grid))
    laser = (LaserModel(beams=beams, fov=fov, max_range=sensor_range, range_min=RANGE_MIN)
             if sensor == "lidar" else None)
    truth = scene.grid
    prior = scene.stale_grid if scene.stale_grid is not None else scene.grid
    gpath = scene.global_path
    d_c = scene.params.safety_margin
    goal = gpath[-1]
    step = speed / rate
    max_cycles = _max_cycles(gpath, step, sensor_range, lookahead, d_c, max_cycles)
    _check_laps(scene, movers, max_cycles / rate)
    rp = Replanner(gpath, params, lookahead=lookahead, time_budget=time_budget)
    tracker = Tracker(prior) if laser is not None and predict else None
    pose = gpath[0].copy()
    heading = math.atan2(*(gpath[1] - gpath[0])[::-1])
    dt = 1.0 / rate
    timed = [np.r_[0.0, pose][None]]
    traj = [pose[None]]
    times: list[float] = []
    statuses: list[str] = []
    reached = False
    stalled = 0
    cycles = 0
    best_togo = math.inf
    no_progress = 0
    reroutes = 0
    outcome = ""
    for cycles in range(1, max_cycles + 1):
        now = (cycles - 1) * dt
        if laser is not None:
            seen, scan = sense_lidar(truth, prior, np.r_[pose, heading], laser, movers, now,
                                     cycles - 1, tracker, (pose, d_c + step))
            if on_scan is not None:
                on_scan(cycles, scan, [(m.position(now), m.radius) for m in movers])
        else:
            seen = sense(truth, prior, pose, sensor_range)
        t0 = time.perf_counter()
        res = rp.update(pose, seen)
        times.append(time.perf_counter() - t0)
        statuses.append(res.status.value)
        if on_cycle is not None:
            on_cycle(cycles, pose, res, seen)
        allowed = min(step, _safe_prefix(res, seen, d_c))
        if res.status.value in ("invalid_start", "diverged"):
            allowed = 0.0
        moved = _advance(np.asarray(res.path), allowed) if allowed > 0 else pose[None]
        if res.status.value == "invalid_start":
            moved = _retreat(pose, seen, step)
        if len(moved) > 1:
            traj.append(moved[1:])
            s_m = arc_length(moved)
            frac = s_m[1:] / s_m[-1] if s_m[-1] > 0 else np.ones(len(moved) - 1)
            timed.append(np.column_stack((now + frac * dt, moved[1:])))
        else:
            timed.append(np.r_[now + dt, pose][None])
        new_pose = moved[-1].copy()
        if np.hypot(*(new_pose - pose)) > 1e-9:
            heading = math.atan2(new_pose[1] - pose[1], new_pose[0] - pose[0])
        stalled = stalled + 1 if np.hypot(*(new_pose - pose)) < 1e-6 else 0
        pose = new_pose
        to_goal = float(np.hypot(*(pose - goal)))
        if to_goal <= GOAL_TOLERANCE:
            reached = True
            outcome = "reached the goal"
            break
        if stalled >= 20:
            log.warning("vehicle stalled for 20 cycles at %s", pose)
            outcome = "stalled"
            break
        togo = max(to_goal, rp.remaining)
        if rp.reroutes != reroutes:  # a new global path: measure afresh
            reroutes, best_togo, no_progress = rp.reroutes, togo, 0
        elif togo < best_togo - min(0.01, 0.5 * NO_PROGRESS_CYCLES * step):
            # nearer by 1 cm (less for a crawl whose 300 steps cover less than 2 cm)
            best_togo, no_progress = togo, 0
        else:
            no_progress += 1
        if no_progress >= NO_PROGRESS_CYCLES:
            outcome = f"no progress toward the goal in {NO_PROGRESS_CYCLES} cycles"
            log.warning("drive: %s, %.3f m from it at %s", outcome, to_goal, pose)
            break
    if not outcome:
        outcome = f"did not reach the goal in {cycles} cycles"
        log.warning("drive: %s (max_cycles=%d)", outcome, max_cycles)
    return _report(scene, rp, movers, traj, timed, cycles, times, statuses, reached, outcome,
                   sensor)


def _check_args(scene: Scene, movers: tuple[MovingCircle, ...], sensor: str,
                max_cycles: int | None, **positive: float) -> None:
    """The checks of :func:`drive`'s arguments and of the scene's start and goal."""
    for name, v in positive.items():
        if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise InputError(f"{name}: must be a positive number, got {v!r}")
    if max_cycles is not None and (isinstance(max_cycles, bool) or not isinstance(
            max_cycles, int) or not 1 <= max_cycles <= MAX_CYCLES):
        raise InputError(f"max_cycles: must be an integer in [1, {MAX_CYCLES}], "
                         f"got {max_cycles!r}")
    if sensor not in SENSORS:
        raise InputError(f"sensor: expected one of {list(SENSORS)}, got {sensor!r}")
    if movers and sensor != "lidar":
        raise InputError("moving obstacles are sensed by the lidar only (sensor='lidar')")
    if sensor == "lidar" and not positive["sensor_range"] > RANGE_MIN:
        raise InputError(f"sensor_range: must be > {RANGE_MIN} m (the lidar's range_min), "
                         f"got {positive['sensor_range']!r}")
    gpath, d_c = scene.global_path, scene.params.safety_margin
    ends = scene.grid.clearance(gpath[[0, -1]])
    for name, pt, c in (("start", gpath[0], ends[0]), ("goal", gpath[-1], ends[1])):
        if c < d_c:
            raise InputError(f"{scene.source}: [drive].{name} {pt.tolist()} is {c:.3f} m from "
                             f"the true map's obstacles, closer than the {d_c:g} m margin")


def _check_laps(scene: Scene, movers: tuple[MovingCircle, ...], duration: float) -> None:
    """Refuse a waypoint loop lapped more than ``MAX_LAPS`` times in ``duration`` [s] (the
    scene checked its rate; a lower ``rate`` makes a longer drive): its closest approach
    could not be computed after the drive."""
    for k, m in enumerate(movers):
        if m.laps(duration) + 1 >= MAX_LAPS:
            where = f"[drive].moving[{k}]" if movers == scene.moving else f"moving[{k}]"
            raise InputError(f"{scene.source}: {where}: its loop is lapped {m.laps(duration):.3g} "
                             f"times in a drive of {duration:g} s, more than {MAX_LAPS:.0e}; "
                             "raise the rate or lower max_cycles")


def _report(scene: Scene, rp: Replanner, movers: tuple[MovingCircle, ...],
            traj: list[FloatArray], timed: list[FloatArray], cycles: int, times: list[float],
            statuses: list[str], reached: bool, outcome: str, sensor: str) -> DriveReport:
    """The :class:`DriveReport` of a finished run: clearances, closest approaches, verdict."""
    truth, d_c = scene.grid, scene.params.safety_margin
    trajectory = np.vstack(traj)
    keep = np.ones(len(trajectory), dtype=bool)
    keep[1:] = np.hypot(*np.diff(trajectory, axis=0).T) > 1e-12
    trajectory = trajectory[keep]
    clr = truth.polyline_clearance(trajectory) if len(trajectory) > 1 else float(
        truth.clearance(trajectory)[0])
    tx = np.vstack(timed)
    squares = OccupancyGrid(truth.values, truth.resolution, truth.origin, cells="squares")
    clr_sq = squares.polyline_clearance(trajectory) if len(trajectory) > 1 else float(
        squares.clearance(trajectory)[0])
    report_moving = []
    for k, m in enumerate(movers):
        d, when = closest_approach(tx, m)
        report_moving.append({"name": m.name or f"moving[{k}]", "radius": m.radius,
                              "closest_approach": d, "time": when, "collision": bool(d < d_c),
                              "contact": bool(d < 0)})
    hit = bool(clr < d_c) or any(r["collision"] for r in report_moving)
    blocked = None if rp.blocked is None else {"point": [float(v) for v in rp.blocked[0]],
                                               "clearance": rp.blocked[1]}
    return DriveReport(reached, hit, clr, cycles, times, trajectory, scene.global_path,
                       statuses, d_c, rp.reroutes, outcome, tx, report_moving, sensor, clr_sq,
                       blocked)


def plot_drive(report: DriveReport, scene: Scene, out: Path) -> Path:
    """Map (true obstacles; new ones shaded), the margin zone, global path, driven
    trajectory, and each moving obstacle's track with where it came closest; atomically.

    The title's numbers are the report's (as ``drive.json`` has them); the scene's name is
    drawn literally (no mathtext); see :func:`rvp_pymunk.viz.drive_plot.save_drive_plot`.
    """
    from ..viz.drive_plot import MoverTrack, save_drive_plot

    tx = report.timed
    times = tx[:, 0] if len(tx) else np.zeros(1)
    tracks = []
    for m, rep in zip(scene.moving, report.moving, strict=True):
        when = float(rep["time"])
        at = (np.array([np.interp(when, tx[:, 0], tx[:, 1]), np.interp(when, tx[:, 0], tx[:, 2])])
              if len(tx) else np.asarray(report.trajectory[0], dtype=np.float64))
        tracks.append(MoverTrack(str(rep["name"]), float(rep["radius"]),
                                 np.array([m.position(float(t)) for t in times]),
                                 m.position(when), at, float(rep["closest_approach"])))
    near = "".join(f", {t.name} closest {t.closest:.2f} m" for t in tracks)
    title = (f"{scene.name}\n{report.outcome}, "
             f"collision={report.collision}, min clearance {report.min_clearance:.2f} m{near}, "
             f"{report.cycles} cycles")
    return save_drive_plot(scene.grid, scene.stale_grid, report.global_path,
                           report.trajectory, title, out, moving=tracks,
                           margin=report.safety_margin)


def _max_cycles(gpath: FloatArray, step: float, sensor_range: float, lookahead: float,
            d_c: float, max_cycles: int | None) -> int:
    """``max_cycles``, by default ``3 L / step + 50`` (at most :data:`MAX_CYCLES`); warns of a
    cycle that drives beyond what the vehicle senses."""
    if step > min(sensor_range, lookahead) - d_c:
        log.warning("drive: each cycle drives %.3g m (speed / rate), as far as the sensor range "
                    "(%.3g m) or the lookahead (%.3g m), less the margin: the vehicle follows "
                    "its path into what it has not sensed; raise the rate", step, sensor_range,
                    lookahead)
    if max_cycles is None:
        need = 3.0 * float(arc_length(gpath)[-1]) / step + 50.0
        max_cycles = int(min(need, float(MAX_CYCLES)))
    return max_cycles


def _cmd_drive(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    if args.step_budget is not None:
        check_steps(args.step_budget, "--step-budget")
    d = drive_settings(scene)
    # the step budget the plans run under: the option, else the scene's [drive] one, else
    # its [params] one
    steps = args.step_budget if args.step_budget is not None else d["step_budget"]
    speed = args.speed if args.speed is not None else d["speed"]
    rate = args.rate if args.rate is not None else d["rate"]
    rng_m = args.sensor_range if args.sensor_range is not None else d["sensor_range"]
    sensor = args.sensor if args.sensor is not None else d["sensor"]
    if sensor == "lidar" and not rng_m > RANGE_MIN:
        what = "--sensor-range" if args.sensor_range is not None else f"{scene.source}: [drive].sensor_range"
        raise InputError(f"{what}: must be > {RANGE_MIN} m (the lidar's least range), got {rng_m:g}")
    rng_m = min(rng_m, _diagonal(scene.grid))  # more sees nothing more (and 1e300**2 overflows)
    look = d["lookahead"]
    beams = args.beams if args.beams is not None else d["beams"]
    fov = args.fov if args.fov is not None else d["fov_deg"]
    if scene.moving and sensor != "lidar":
        raise InputError(f"{scene.source}: [[drive.moving]] obstacles are seen by the lidar only; "
                         "drop --sensor grid")
    # the budget the plans run under: the option, else the scene's [drive] or [params] one
    budget = args.time_budget if args.time_budget is not None else d["time_budget"]
    predicting = sensor == "lidar" and not args.no_predict
    out = Path(args.out)
    frames = ("frames/", "drive.gif") if args.frames else ()
    check_outputs(out, ("drive.json", "drive.png", *frames), inputs=scene.inputs)
    # every output or none: a failure leaves the folder's older set as it was; an earlier
    # run's frames are replaced by this one's, a user's files beside them stay
    with staged_outputs(out, own=FRAMES_OWN if args.frames else ()) as stage:
        recorder = None
        if args.frames:
            from ..viz.frames import DriveRecorder

            # the prior tells the recorder which sensed points are the tracker's predictions
            prior = scene.stale_grid if scene.stale_grid is not None else scene.grid
            recorder = DriveRecorder(scene.grid, scene.global_path, stage, sensor_range=rng_m,
                                     prior=prior if predicting else None,
                                     safety_margin=scene.params.safety_margin,
                                     stale=scene.stale_grid)
        rep = drive(scene, speed=speed, rate=rate, sensor_range=rng_m, lookahead=look,
                    time_budget=budget,
                    max_cycles=args.max_cycles, on_cycle=recorder, sensor=sensor, beams=beams,
                    fov=math.radians(fov),
                    on_scan=recorder.on_scan if recorder is not None else None,
                    predict=not args.no_predict, step_budget=steps)
        if recorder is not None:
            recorder.finish(rep.trajectory, text=f"{rep.outcome}, {rep.cycles} cycles, min "
                            f"clearance {rep.min_clearance:.2f} m" + "".join(
                                f", {m['name']} {m['closest_approach']:.2f} m"
                                for m in rep.moving))
        write_json(stage / "drive.json", {"scene": scene.name, "speed": speed, "rate": rate,
                                          "sensor_range": rng_m, "lookahead": look,
                                          "beams": beams if sensor == "lidar" else None,
                                          "fov_deg": fov if sensor == "lidar" else None,
                                          "time_budget": budget,
                                          "step_budget": steps if steps is not None
                                          else scene.params.step_budget,
                                          "predict": predicting,
                                          **rep.as_dict()})
        plot_drive(rep, scene, stage / "drive.png")
    t = np.asarray(rep.plan_times)
    near = "".join(f" {m['name']} closest {m['closest_approach']:.3f} m" for m in rep.moving)
    why = ""
    if rep.blocked is not None and not rep.reached_goal:
        bx, by = rep.blocked["point"]
        why = (f"; no global route found keeps the {rep.safety_margin:g} m margin on what was "
               f"sensed: the best passes {rep.blocked['clearance']:.3f} m from an obstacle near "
               f"({bx:.2f}, {by:.2f})")
    print(f"{scene.name}: sensor={sensor} reached_goal={rep.reached_goal} "
          f"collision={rep.collision}{near} "
          f"min_clearance={rep.min_clearance:.3f} m cycles={rep.cycles} ({rep.outcome}{why}) "
          f"plan median {np.median(t) * 1e3:.1f} ms p99 {np.percentile(t, 99) * 1e3:.1f} ms -> {out}")
    left = [] if args.frames else left_from_before(out, ("frames/", "drive.gif"))
    if left:
        print(f"{out}: {' and '.join(left)} are an earlier run's (this one wrote no frames)")
    return 0 if rep.reached_goal and not rep.collision else 1


def _count(text: str, most: int | None = None) -> int:
    v = integer_option(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
    if most is not None and v > most:
        raise argparse.ArgumentTypeError(f"must be at most {most}, got {text!r}")
    return v


def _cycles(text: str) -> int:
    return _count(text, MAX_CYCLES)


def _beams(text: str) -> int:
    return _count(text, MAX_BEAMS)


def _fov(text: str) -> float:
    v = number_option(text)
    if not (0 < v <= 360):
        raise argparse.ArgumentTypeError(f"must be in (0, 360] degrees, got {text!r}")
    return v


def register(sub: Any) -> None:
    d = sub.add_parser("drive", help="simulate a vehicle replanning along a scene")
    d.add_argument("scene", help="drive scene (TOML with a [drive] table)")
    d.add_argument("--out", required=True, help="output folder")
    d.add_argument("--speed", type=_positive, default=None, help="vehicle speed [m/s] (default 1)")
    d.add_argument("--rate", type=_positive, default=None, help="replanning rate [Hz] (default 10)")
    d.add_argument("--sensor-range", type=_positive, default=None,
                   help="sensor range [m] (default 8; beyond the map's diagonal it sees the "
                        "whole map)")
    d.add_argument("--max-cycles", type=_cycles, default=None,
                   help=f"stop after this many cycles (default 3 L / (speed / rate) + 50 for a "
                        f"global path of length L, at most {MAX_CYCLES})")
    d.add_argument("--sensor", choices=SENSORS, default=None,
                   help="lidar (default): a simulated laser cast into the true map and the "
                        "moving obstacles, planned against as the stale map plus the scan's "
                        "points; grid: the true map's cells within sensor range (no occlusion, "
                        "no moving obstacles)")
    d.add_argument("--beams", type=_beams, default=None,
                   help=f"lidar beams (default 360, at most {MAX_BEAMS:,})")
    d.add_argument("--fov", type=_fov, default=None,
                   help="lidar field of view [degrees] around the heading (default 360)")
    d.add_argument("--time-budget", type=_positive, default=None, metavar="S",
                   help="bound each plan's wall time [s], a real-time deadline (default: the "
                        "scene's [drive] time_budget, else its [params] one, else none)")
    d.add_argument("--step-budget", type=_count, default=None, metavar="N",
                   help="bound each plan's work in integration steps: the same runs on any "
                        "machine (default: the scene's [drive] step_budget, else its [params] "
                        "one, else none)")
    d.add_argument("--no-predict", action="store_true",
                   help="lidar: plan against where things are only, without tracking what "
                        "moves and predicting where it will be over the next second")
    d.add_argument("--frames", action="store_true", help="also dump frames of the run")
    d.set_defaults(func=_cmd_drive)
