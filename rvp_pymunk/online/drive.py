"""``rvp drive``: a vehicle follows its local path at constant speed and replans every cycle.

The vehicle knows the stale map everywhere and sees the true map within sensor range, so
obstacles that appeared since the global plan show up as it approaches. At every control
sample (``rate`` Hz) the :class:`~rvp_pymunk.replan.Replanner` plans a local path from the
current pose; the vehicle then moves ``speed / rate`` metres along it. If the local path
is unsafe, the vehicle moves only along its safe prefix (and stops if there is none).

Every run is bounded: it ends at the goal, after 20 cycles without moving (stalled), or after
``max_cycles`` cycles, by default ``3 L / (speed / rate) + 50`` for a global path of length
``L``, at most :data:`MAX_CYCLES` (10,000); the report's ``outcome`` says which. A sensor
range beyond the map's diagonal sees the whole map, so it is bounded by the diagonal.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._shared.files import staged_outputs, write_json
from .._shared.validate import positive_option as _positive
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length, densify
from ..core.planner import Result
from ..errors import InputError
from ..io.scenes import Scene, load_scene
from .replanner import Replanner

__all__ = ["MAX_CYCLES", "DriveReport", "drive", "register"]

MAX_CYCLES = 10_000
"""Cap of the default number of cycles of :func:`drive` (``--max-cycles``)."""

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DriveReport:
    reached_goal: bool
    collision: bool
    """The driven trajectory came closer than the safety margin to a true obstacle."""
    min_clearance: float
    cycles: int
    plan_times: list[float]
    trajectory: FloatArray
    global_path: FloatArray
    statuses: list[str] = field(default_factory=list)
    safety_margin: float = 0.0
    reroutes: int = 0
    outcome: str = ""
    """``"reached the goal"``, ``"stalled"`` or ``"did not reach the goal in N cycles"``."""

    def as_dict(self) -> dict[str, Any]:
        t = np.asarray(self.plan_times) if self.plan_times else np.zeros(1)
        return {
            "reached_goal": self.reached_goal,
            "collision": self.collision,
            "min_clearance": self.min_clearance if math.isfinite(self.min_clearance) else None,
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
            "driven_length": float(arc_length(self.trajectory)[-1]) if len(self.trajectory) > 1
            else 0.0,
        }


def sense(true_grid: OccupancyGrid, prior: OccupancyGrid, pose: FloatArray, rng_m: float
          ) -> OccupancyGrid:
    """What the vehicle knows at ``pose``: the true map within ``rng_m``, the prior beyond.

    Both grids must share geometry (the scene's map plus new obstacles, and the map alone).
    """
    rng_m = min(float(rng_m), _diagonal(true_grid, pose))
    xs, ys = true_grid.cell_centres()
    near = (xs[None, :] - pose[0]) ** 2 + (ys[:, None] - pose[1]) ** 2 <= rng_m**2
    values = np.where(near, true_grid.values, prior.values)
    return OccupancyGrid(values, true_grid.resolution, true_grid.origin)


def _diagonal(grid: OccupancyGrid, pose: FloatArray | None = None) -> float:
    """A range that covers the whole grid from ``pose`` (its diagonal plus the distance of
    ``pose`` from the grid's corner): any larger sensor range sees the same."""
    x0, x1, y0, y1 = grid.extent
    d = math.hypot(x1 - x0, y1 - y0)
    if pose is not None:
        d += math.hypot(float(pose[0]) - x0, float(pose[1]) - y0)
    return d


def _advance(path: FloatArray, dist: float) -> FloatArray:
    """The part of ``path`` from its start to arc length ``dist``."""
    s = arc_length(path)
    if dist >= s[-1]:
        return path
    k = int(np.searchsorted(s, dist))
    t = (dist - s[k - 1]) / max(s[k] - s[k - 1], 1e-300)
    end = path[k - 1] + t * (path[k] - path[k - 1])
    return np.vstack((path[:k], end))


def _safe_prefix(result: Result, grid: OccupancyGrid, d_c: float) -> float:
    """Arc length along ``result.path`` before the first point closer than ``d_c``."""
    if result.safe:
        return math.inf
    pts = densify(result.path, 0.5 * grid.resolution)
    clr = grid.clearance(pts)
    bad = np.flatnonzero(clr < d_c)
    if not len(bad):
        return math.inf
    s = arc_length(pts)
    return max(0.0, float(s[bad[0]]) - d_c)


def drive(
    scene: Scene,
    *,
    speed: float = 1.0,
    rate: float = 10.0,
    sensor_range: float = 8.0,
    lookahead: float = 12.0,
    time_budget: float | None = None,
    max_cycles: int | None = None,
    on_cycle: Callable[[int, FloatArray, Result, OccupancyGrid], None] | None = None,
) -> DriveReport:
    """Simulate the vehicle on ``scene`` (see the module docstring).

    Parameters
    ----------
    scene : Scene
        A drive scene: the true grid, the stale grid, the global path on the stale one.
    speed, rate : float
        Vehicle speed [m/s] and replanning rate [Hz]; it moves ``speed / rate`` per cycle.
    sensor_range : float
        What it sees of the true map [m]; bounded by the map's diagonal.
    lookahead, time_budget
        Passed to the :class:`~rvp_pymunk.replan.Replanner`.
    max_cycles : int, optional
        Bound of the cycles; by default ``3 L / (speed / rate) + 50``, at most
        :data:`MAX_CYCLES`.
    on_cycle : callable, optional
        Called after every plan with ``(cycle, pose, result, sensed_grid)``.

    Raises
    ------
    InputError
        For a non-positive or non-finite speed, rate, sensor range or lookahead, or a
        ``max_cycles`` below 1.
    """
    for name, v in (("speed", speed), ("rate", rate), ("sensor_range", sensor_range),
                    ("lookahead", lookahead)):
        if isinstance(v, bool) or not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise InputError(f"{name}: must be a positive number, got {v!r}")
    if max_cycles is not None and (isinstance(max_cycles, bool) or not isinstance(
            max_cycles, int) or max_cycles < 1):
        raise InputError(f"max_cycles: must be an integer >= 1, got {max_cycles!r}")
    sensor_range = min(float(sensor_range), _diagonal(scene.grid))
    truth = scene.grid
    prior = scene.stale_grid if scene.stale_grid is not None else scene.grid
    gpath = scene.global_path
    d_c = scene.params.safety_margin
    goal = gpath[-1]
    step = speed / rate
    if max_cycles is None:
        need = 3.0 * float(arc_length(gpath)[-1]) / step + 50.0
        max_cycles = int(min(need, float(MAX_CYCLES)))
    rp = Replanner(gpath, scene.params, lookahead=lookahead, time_budget=time_budget)
    pose = gpath[0].copy()
    traj = [pose[None]]
    times: list[float] = []
    statuses: list[str] = []
    reached = False
    stalled = 0
    cycles = 0
    outcome = ""
    for cycles in range(1, max_cycles + 1):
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
        if len(moved) > 1:
            traj.append(moved[1:])
        new_pose = moved[-1].copy()
        stalled = stalled + 1 if np.hypot(*(new_pose - pose)) < 1e-6 else 0
        pose = new_pose
        if np.hypot(*(pose - goal)) < max(1e-6, 0.5 * step) or np.hypot(*(pose - goal)) < 1e-9:
            reached = True
            outcome = "reached the goal"
            break
        if stalled >= 20:
            log.warning("vehicle stalled for 20 cycles at %s", pose)
            outcome = "stalled"
            break
    if not outcome:
        outcome = f"did not reach the goal in {cycles} cycles"
        log.warning("drive: %s (max_cycles=%d)", outcome, max_cycles)
    trajectory = np.vstack(traj)
    keep = np.ones(len(trajectory), dtype=bool)
    keep[1:] = np.hypot(*np.diff(trajectory, axis=0).T) > 1e-12
    trajectory = trajectory[keep]
    clr = truth.polyline_clearance(trajectory) if len(trajectory) > 1 else float(
        truth.clearance(trajectory)[0])
    return DriveReport(reached, bool(clr < d_c), clr, cycles, times, trajectory, gpath,
                       statuses, d_c, rp.reroutes, outcome)


def plot_drive(report: DriveReport, scene: Scene, out: Path) -> Path:
    """Map (true obstacles; new ones shaded), global path, driven trajectory; atomically.

    The scene's name is drawn literally (no mathtext); see
    :func:`rvp_pymunk.viz.plots.save_drive_plot`.
    """
    from ..viz.plots import save_drive_plot

    title = (f"{scene.name}: reached={report.reached_goal}, collision={report.collision}, "
             f"min clearance {report.min_clearance:.2f} m")
    return save_drive_plot(scene.grid, scene.stale_grid, report.global_path,
                           report.trajectory, title, out)


def _cmd_drive(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    d = dict(scene.drive or {})
    speed = args.speed if args.speed is not None else float(d.get("speed", 1.0))
    rate = args.rate if args.rate is not None else float(d.get("rate", 10.0))
    rng_m = args.sensor_range if args.sensor_range is not None else float(d.get("sensor_range", 8.0))
    rng_m = min(rng_m, _diagonal(scene.grid))  # more sees nothing more (and 1e300**2 overflows)
    look = float(d.get("lookahead", 12.0))
    budget = d.get("time_budget")
    out = Path(args.out)
    # every output or none: a failure leaves the folder's older set as it was
    with staged_outputs(out) as stage:
        recorder = None
        if args.frames:
            from ..viz.frames import DriveRecorder

            recorder = DriveRecorder(scene.grid, scene.global_path, stage, sensor_range=rng_m)
        rep = drive(scene, speed=speed, rate=rate, sensor_range=rng_m, lookahead=look,
                    time_budget=float(budget) if budget is not None else None,
                    max_cycles=args.max_cycles, on_cycle=recorder)
        if recorder is not None:
            recorder.finish(rep.trajectory)
        write_json(stage / "drive.json", {"scene": scene.name, "speed": speed, "rate": rate,
                                          "sensor_range": rng_m, "lookahead": look,
                                          **rep.as_dict()})
        plot_drive(rep, scene, stage / "drive.png")
    t = np.asarray(rep.plan_times)
    print(f"{scene.name}: reached_goal={rep.reached_goal} collision={rep.collision} "
          f"min_clearance={rep.min_clearance:.3f} m cycles={rep.cycles} ({rep.outcome}) "
          f"plan median {np.median(t) * 1e3:.1f} ms p99 {np.percentile(t, 99) * 1e3:.1f} ms -> {out}")
    return 0 if rep.reached_goal and not rep.collision else 1


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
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
    d.add_argument("--max-cycles", type=_count, default=None,
                   help=f"stop after this many cycles (default 3 L / (speed / rate) + 50 for a "
                        f"global path of length L, at most {MAX_CYCLES})")
    d.add_argument("--frames", action="store_true", help="also dump frames of the run")
    d.set_defaults(func=_cmd_drive)
