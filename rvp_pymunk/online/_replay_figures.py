"""The pictures of ``rvp replay``: ``replay.png`` and the frames with ``replay.gif``
(:func:`rvp_pymunk.online.replay.write_replay` writes them). matplotlib and PIL are
imported by the drawing functions only."""

from __future__ import annotations

import bisect
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial import cKDTree

from .._shared.files import atomic_path
from .._shared.types import FloatArray
from ..core.geometry import densify

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .replay import ReplayReport

__all__ = ["plot_replay", "write_frames"]


_COLOURS = {"safe": "tab:green", "unsafe": "tab:red", "false_safe": "magenta"}


def _map_points(report: ReplayReport, limit: int = 300_000) -> FloatArray:
    mr = float(report.summary["options"]["max_range"])
    pts = [sc.points(max_range=mr) for sc in report.log.scans]
    allp = np.vstack(pts) if pts else np.zeros((0, 2))
    if len(allp) > limit:
        allp = allp[:: int(math.ceil(len(allp) / limit))]
    return allp


def _sensed(report: ReplayReport, scan: int) -> FloatArray:
    """The points planned against at the scan of index ``scan`` (:attr:`Scan.index`)."""
    o = report.summary["options"]
    i = bisect.bisect_left(report.log.scans, scan, key=lambda sc: sc.index)  # in index order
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
    """One record: this scan's returns, the stale plan (dashed blue), the local path in its
    outcome's colour, the start, and the return nearest to the path (a cross); each artist
    labelled, for the legend of :data:`RECORD_KEYS`."""
    pts = _sensed(report, r["scan"])
    g = np.asarray(r["global_path"])
    path = np.asarray(r["path"])
    lo = np.minimum(g.min(axis=0), path.min(axis=0))
    hi = np.maximum(g.max(axis=0), path.max(axis=0))
    mid, half = (lo + hi) / 2, float((hi - lo).max()) / 2 + pad
    colour = _COLOURS[r["outcome"]]
    ax.plot(*pts.T, ".", color="0.2", ms=2, label="returns planned against")
    ax.plot(*g.T, "--", color="tab:blue", lw=1, label="stale plan (chord)")
    ax.plot(*path.T, "-", color=colour, lw=1.5, label=f"local path ({_said(r['outcome'])})")
    ax.plot(*g[0], "o", color="k", ms=3, label="robot")
    if len(pts) and r["min_clearance"] is not None:      # the return nearest to the path
        d, _ = cKDTree(densify(path, 0.01)).query(pts)
        near = pts[int(np.argmin(d))]
        ax.plot(*near, "x", color=colour, ms=6, label="return nearest the path")
    if half > 0:
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_aspect("equal")


def _said(outcome: str) -> str:
    """An outcome in words: the exact check's verdict on the planned path."""
    return {"safe": "keeps the margin", "unsafe": "inside the margin",
            "false_safe": "called safe, inside the margin"}[outcome]


def _record_title(r: dict[str, Any], margin: float) -> str:
    c = r["min_clearance"]
    clr = "-" if c is None else f"{c:.2f} m"
    return (f"scan {r['scan']}: planner {r['status']}; exact check: {_said(r['outcome'])}\n"
            f"clearance {clr} (d_c {margin:g} m), feasible: {'yes' if r['feasible'] else 'no'}")


def _new_figure(w: float, h: float, dpi: int) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, target: Path, dpi: int) -> Path:
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    return target


def plot_replay(report: ReplayReport, target: str | os.PathLike[str]) -> Path:
    """The whole log: the map of all returns (light), the trajectory, every planned path
    coloured by outcome, and the worst cases as insets (the failed plans of least clearance,
    or with none failed the least clear plans, as their heading says); written
    atomically."""
    from matplotlib.lines import Line2D

    from .replay import OUTCOMES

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
                 f"{'-' if rate is None else f'{100 * rate:.1f} %'} of the feasible, false safe "
                 f"{sm['false_safe']}",
                 fontsize=10)
    n = {k: sum(r["outcome"] == k for r in report.records) for k in OUTCOMES}
    ax.legend(handles=[Line2D([], [], color="0.75", marker=".", ls="none", label="all returns"),
                       Line2D([], [], color="k", lw=0.6, label="recorded trajectory")]
              + [Line2D([], [], color=_COLOURS[k], label=f"local path: {_said(k)} ({n[k]})")
                 for k in OUTCOMES]
              + [Line2D([], [], color="0.2", marker=".", ms=3, ls="none",
                        label="insets: the scan's returns"),
                 Line2D([], [], color="tab:blue", ls="--", lw=1, label="insets: stale plan (chord)"),
                 Line2D([], [], color="k", marker="x", ls="none",
                        label="insets: return nearest the path")], loc="best", fontsize=8)
    worst = _worst(report)
    failed = any(not r["success"] for r in report.records)
    if worst:
        fig.text(0.85, 0.975, "failed plans, least clearance first" if failed else
                 "no plan failed: the least clear plans", ha="center", va="top", fontsize=9)
    margin = float(sm["options"]["margin"])
    for k, r in enumerate(worst):
        ins = fig.add_axes((0.72, 0.745 - k * 0.235, 0.26, 0.16))
        _draw_record(ins, report, r, pad=1.0)
        ins.set_title(_record_title(r, margin), fontsize=7)
        ins.tick_params(labelsize=6)
        ins.set_xlabel("x [m]", fontsize=6, labelpad=1)
        ins.set_ylabel("y [m]", fontsize=6, labelpad=1)
    return _save(fig, Path(target), 100)


def write_frames(report: ReplayReport, out: str | os.PathLike[str], *, fps: int = 5,
                 progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """``out/frames/frame_00000.png ...`` (one per planned scan: the map, the current scan,
    the chord and the reshaped path around the robot, with a legend and axes in metres)
    and ``out/replay.gif``."""

    d = Path(out) / "frames"
    d.mkdir(parents=True, exist_ok=True)
    for old in d.glob("frame_*.png"):
        old.unlink()
    m = _map_points(report, limit=200_000)
    tr = report.log.trajectory
    half = float(report.summary["options"]["lookahead"]) + 3.0
    margin = float(report.summary["options"]["margin"])
    paths: list[Path] = []
    for k, r in enumerate(report.records):
        fig = _new_figure(6.4, 7.0, 100)
        ax = fig.add_axes((0.12, 0.22, 0.84, 0.69))
        x, y, th = r["pose"]
        near = (np.abs(m[:, 0] - x) < half) & (np.abs(m[:, 1] - y) < half)
        ax.plot(*m[near].T, ",", color="0.75", label="all returns of the log")
        ax.plot(tr[:, 0], tr[:, 1], "-", color="0.4", lw=0.6, label="recorded trajectory")
        _draw_record(ax, report, r, pad=0.0)
        ax.plot([x, x + 0.6 * math.cos(th)], [y, y + 0.6 * math.sin(th)], "k-", lw=2,
                label="heading")
        ax.set_xlim(x - half, x + half)
        ax.set_ylim(y - half, y + half)
        ax.set_title(_record_title(r, margin), fontsize=9)
        ax.tick_params(labelsize=8)
        ax.set_xlabel("x [m]", fontsize=9)
        ax.set_ylabel("y [m]", fontsize=9)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, fontsize=8,
                  frameon=False, markerscale=2)
        paths.append(_save(fig, d / f"frame_{k:05d}.png", 100))
        if progress is not None:
            progress(k + 1, len(report.records))
    gif = Path(out) / "replay.gif"
    if paths:  # decoded one at a time, at most MAX_GIF_FRAMES of them (viz.gif)
        from ..viz.gif import write_gif

        write_gif(paths, gif, fps=max(1, fps), hold_last=0.0, adaptive=True)
        paths.append(gif)
    return paths


# -- command line -------------------------------------------------------------------------
