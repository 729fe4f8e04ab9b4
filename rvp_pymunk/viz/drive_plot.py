"""The plot of ``rvp drive`` (``drive.png``), with matplotlib (Agg, no display).

What it shows: the true map (obstacles black; those not on the stale map the global path
was planned on, orange), the zone within the safety margin of them (light red), the global
path (dashed blue), the driven trajectory (solid magenta), start and goal, and each moving
obstacle's track over the run (dotted red) with the obstacle where it came closest to the
vehicle (a red circle of its radius) and the vehicle then (a black ring). Every layer has
a legend entry, below the map.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from .._shared.types import FloatArray
from ..core.environment import OccupancyGrid
from .plots import (
    GLOBAL_COLOUR,
    GOAL_COLOUR,
    LOCAL_COLOUR,
    START_COLOUR,
    _draw_margin,
    _margin_patch,
    _new_figure,
    _save_figure,
    literal_title,
)

if TYPE_CHECKING:
    from matplotlib.patches import Patch

__all__ = ["MOVING_COLOUR", "NEW_COLOUR", "MoverTrack", "save_drive_plot"]

NEW_COLOUR = "#e08000"
"""Obstacles of the true map that the stale map did not have (orange)."""
MOVING_COLOUR = "#c81e1e"
"""Moving obstacles: their track (dotted) and where they came closest (a circle)."""


@dataclass(frozen=True)
class MoverTrack:
    """A moving obstacle as ``drive.png`` draws it."""

    name: str
    radius: float
    """[m]"""
    track: FloatArray
    """``(K, 2)``: its centre over the run."""
    closest_at: FloatArray
    """``(2,)``: its centre at the closest approach."""
    vehicle_at: FloatArray
    """``(2,)``: the vehicle then."""
    closest: float
    """The closest approach to its surface [m] (``DriveReport.moving``)."""


def save_drive_plot(
    grid: OccupancyGrid,
    stale_grid: OccupancyGrid | None,
    global_path: ArrayLike,
    trajectory: ArrayLike,
    title: str,
    out: str | os.PathLike[str],
    *,
    moving: Sequence[MoverTrack] = (),
    margin: float | None = None,
) -> Path:
    """The plot of ``rvp drive``, written to a PNG atomically; returns its path.

    Parameters
    ----------
    grid : OccupancyGrid
        The true map (obstacles black).
    stale_grid : OccupancyGrid or None
        The stale map of the global plan; cells occupied only in ``grid`` are orange.
    global_path : array_like, shape (N, 2)
        The global path planned on the stale map (dashed blue).
    trajectory : array_like, shape (K, 2)
        What the vehicle drove (solid magenta).
    title : str
        Drawn literally (no mathtext), so any scene name works.
    out : path-like
        The PNG file.
    moving : sequence of MoverTrack
        The moving obstacles: track, and where they came closest.
    margin : float, optional
        The safety margin [m]: the zone closer than it to the true map's obstacles is shaded.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    gp = np.asarray(global_path, dtype=np.float64).reshape(-1, 2)
    traj = np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)
    x0, x1, y0, y1 = grid.extent
    fig = _new_figure((10.0, 10.0 * (y1 - y0) / max(x1 - x0, 1e-9) + 1.4))
    ax = fig.add_subplot()
    ax.imshow(grid.values, origin="lower", extent=grid.extent, cmap="Greys", vmin=0, vmax=1,
              interpolation="nearest")
    extra: list[object] = []
    if stale_grid is not None:
        new = (grid.values > 0) & (stale_grid.values == 0)
        if new.any():
            rgba = np.zeros((*new.shape, 4))
            rgba[new] = (*_rgb(NEW_COLOUR), 1.0)
            ax.imshow(rgba, origin="lower", extent=grid.extent, interpolation="nearest")
            extra.append(Patch(facecolor=NEW_COLOUR, label="obstacle not on the stale map"))
    if margin is not None:
        _draw_margin(ax, grid, margin)
        extra.append(_margin_patch(margin))
    ax.plot(gp[:, 0], gp[:, 1], "--", color=GLOBAL_COLOUR, lw=1.5, label="global path (stale map)",
            zorder=3)
    ax.plot(traj[:, 0], traj[:, 1], "-", color=LOCAL_COLOUR, lw=2, label="driven trajectory",
            zorder=2.5)
    for k, m in enumerate(moving):
        first = k == 0
        ax.plot(m.track[:, 0], m.track[:, 1], ":", color=MOVING_COLOUR, lw=1.5, zorder=3,
                label="moving obstacle's track" if first else None)
        ax.add_patch(_circle(m.closest_at, m.radius, MOVING_COLOUR))
        ax.plot(*m.vehicle_at, "o", ms=9, mfc="none", mec="black", mew=1.5, zorder=4,
                label="vehicle at the closest approach" if first else None)
        ax.annotate(f"{m.name}: {m.closest:.2f} m", xy=tuple(m.closest_at), fontsize=8,
                    xytext=(8, 8), textcoords="offset points", color=MOVING_COLOUR, zorder=6)
    if moving:
        extra.append(Line2D([], [], marker="o", ls="none", ms=9, color=MOVING_COLOUR,
                            label="moving obstacle at the closest approach"))
    ax.plot(gp[0, 0], gp[0, 1], "o", color=START_COLOUR, mec="black", ms=8, label="start",
            zorder=5)
    ax.plot(gp[-1, 0], gp[-1, 1], "*", color=GOAL_COLOUR, mec="black", ms=13, label="goal",
            zorder=5)
    lo = np.min(np.vstack([gp, traj, *(m.track for m in moving)]), axis=0)
    hi = np.max(np.vstack([gp, traj, *(m.track for m in moving)]), axis=0)
    pad = 0.02 * max(x1 - x0, y1 - y0)
    ax.set_xlim(min(x0, lo[0]) - pad, max(x1, hi[0]) + pad)
    ax.set_ylim(min(y0, lo[1]) - pad, max(y1, hi[1]) + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    literal_title(ax, title)
    handles, _ = ax.get_legend_handles_labels()
    fig.legend(handles=[*handles, *extra], loc="outside lower center", ncol=4, fontsize=8,
               frameon=False)
    return _save_figure(fig, out)


def _rgb(colour: str) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    return to_rgb(colour)


def _circle(centre: FloatArray, radius: float, colour: str) -> Patch:
    from matplotlib.patches import Circle

    return Circle((float(centre[0]), float(centre[1])), radius, facecolor=colour, alpha=0.8,
                  edgecolor="black", linewidth=0.8, zorder=4)
