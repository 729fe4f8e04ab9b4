"""``rvp drive``: a vehicle follows its local path at constant speed and replans every cycle.

The vehicle knows the stale map everywhere and sees the true map within sensor range, so
obstacles that appeared since the global plan show up as it approaches. At every control
sample (``rate`` Hz) the :class:`~rvp_pymunk.replan.Replanner` plans a local path from the
current pose; the vehicle then moves ``speed / rate`` metres along it. If the local path
is unsafe, the vehicle moves only along its safe prefix (and stops if there is none).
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

from .._shared.files import atomic_write, write_json
from .._shared.validate import positive_option as _positive
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length, densify
from ..core.planner import Result
from ..errors import InputError
from ..io.scenes import Scene, load_scene
from .replanner import Replanner

__all__ = ["DriveReport", "drive", "register"]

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
            "driven_length": float(arc_length(self.trajectory)[-1]) if len(self.trajectory) > 1
            else 0.0,
        }


def sense(true_grid: OccupancyGrid, prior: OccupancyGrid, pose: FloatArray, rng_m: float
          ) -> OccupancyGrid:
    """What the vehicle knows at ``pose``: the true map within ``rng_m``, the prior beyond.

    Both grids must share geometry (the scene's map plus new obstacles, and the map alone).
    """
    xs, ys = true_grid.cell_centres()
    near = (xs[None, :] - pose[0]) ** 2 + (ys[:, None] - pose[1]) ** 2 <= rng_m**2
    values = np.where(near, true_grid.values, prior.values)
    return OccupancyGrid(values, true_grid.resolution, true_grid.origin)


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
    """Simulate the vehicle on ``scene`` (see the module docstring)."""
    for name, v in (("speed", speed), ("rate", rate), ("sensor_range", sensor_range),
                    ("lookahead", lookahead)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise InputError(f"{name}: must be a positive number, got {v!r}")
    truth = scene.grid
    prior = scene.stale_grid if scene.stale_grid is not None else scene.grid
    gpath = scene.global_path
    d_c = scene.params.safety_margin
    goal = gpath[-1]
    step = speed / rate
    if max_cycles is None:
        max_cycles = int(3 * arc_length(gpath)[-1] / step) + 50
    rp = Replanner(gpath, scene.params, lookahead=lookahead, time_budget=time_budget)
    pose = gpath[0].copy()
    traj = [pose[None]]
    times: list[float] = []
    statuses: list[str] = []
    reached = False
    stalled = 0
    cycles = 0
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
            break
        if stalled >= 20:
            log.warning("vehicle stalled for 20 cycles at %s", pose)
            break
    trajectory = np.vstack(traj)
    keep = np.ones(len(trajectory), dtype=bool)
    keep[1:] = np.hypot(*np.diff(trajectory, axis=0).T) > 1e-12
    trajectory = trajectory[keep]
    clr = truth.polyline_clearance(trajectory) if len(trajectory) > 1 else float(
        truth.clearance(trajectory)[0])
    return DriveReport(reached, bool(clr < d_c), clr, cycles, times, trajectory, gpath,
                       statuses, d_c, rp.reroutes)


def plot_drive(report: DriveReport, scene: Scene, out: Path) -> Path:
    """Map (true obstacles; new ones shaded), global path, driven trajectory; atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = scene.grid
    fig, ax = plt.subplots(figsize=(10, 10 * (g.extent[3] - g.extent[2])
                                    / max(g.extent[1] - g.extent[0], 1e-9) + 0.8))
    ax.imshow(g.values, origin="lower", extent=g.extent, cmap="Greys", vmin=0, vmax=1)
    if scene.stale_grid is not None:
        new = np.where((g.values > 0) & (scene.stale_grid.values == 0), 1.0, np.nan)
        ax.imshow(new, origin="lower", extent=g.extent, cmap="autumn", vmin=0, vmax=1, alpha=0.8)
    ax.plot(*report.global_path.T, "b--", lw=1.5, label="global path (stale map)")
    ax.plot(*report.trajectory.T, "m-", lw=2, label="driven trajectory")
    ax.plot(*report.global_path[0], "go", ms=8, label="start")
    ax.plot(*report.global_path[-1], "r*", ms=12, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{scene.name}: reached={report.reached_goal}, collision={report.collision}, "
                 f"min clearance {report.min_clearance:.2f} m")
    ax.legend(loc="best", fontsize=8)

    def save(p: Path) -> None:
        fig.savefig(p, format="png", dpi=100, bbox_inches="tight")

    atomic_write(out, save)
    plt.close(fig)
    return out


def _cmd_drive(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    d = dict(scene.drive or {})
    speed = args.speed if args.speed is not None else float(d.get("speed", 1.0))
    rate = args.rate if args.rate is not None else float(d.get("rate", 10.0))
    rng_m = args.sensor_range if args.sensor_range is not None else float(d.get("sensor_range", 8.0))
    look = float(d.get("lookahead", 12.0))
    budget = d.get("time_budget")
    out = Path(args.out)
    recorder = None
    if args.frames:
        from ..viz.frames import DriveRecorder

        recorder = DriveRecorder(scene.grid, scene.global_path, out, sensor_range=rng_m)
    rep = drive(scene, speed=speed, rate=rate, sensor_range=rng_m, lookahead=look,
                time_budget=float(budget) if budget is not None else None,
                on_cycle=recorder)
    if recorder is not None:
        recorder.finish(rep.trajectory)
    write_json(out / "drive.json", {"scene": scene.name, "speed": speed, "rate": rate,
                                    "sensor_range": rng_m, "lookahead": look, **rep.as_dict()})
    plot_drive(rep, scene, out / "drive.png")
    t = np.asarray(rep.plan_times)
    print(f"{scene.name}: reached_goal={rep.reached_goal} collision={rep.collision} "
          f"min_clearance={rep.min_clearance:.3f} m cycles={rep.cycles} "
          f"plan median {np.median(t) * 1e3:.1f} ms p99 {np.percentile(t, 99) * 1e3:.1f} ms -> {out}")
    return 0 if rep.reached_goal and not rep.collision else 1


def register(sub: Any) -> None:
    d = sub.add_parser("drive", help="simulate a vehicle replanning along a scene")
    d.add_argument("scene", help="drive scene (TOML with a [drive] table)")
    d.add_argument("--out", required=True, help="output folder")
    d.add_argument("--speed", type=_positive, default=None, help="vehicle speed [m/s] (default 1)")
    d.add_argument("--rate", type=_positive, default=None, help="replanning rate [Hz] (default 10)")
    d.add_argument("--sensor-range", type=_positive, default=None,
                   help="sensor range [m] (default 8)")
    d.add_argument("--frames", action="store_true", help="also dump frames of the run")
    d.set_defaults(func=_cmd_drive)
