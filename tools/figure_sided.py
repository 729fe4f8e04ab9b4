"""The sided field in one picture: a string laid along a bar, the paper's field, the sided one.

    python tools/figure_sided.py [--out docs/img/sided_field.png]

A 4 m x 0.6 m bar at 15 degrees across a 16 m straight global path (0.1 m cells, 0.3 m
margin). Left: the paper's field along the global path (arrows) and the string after one
pass of Algorithm 1 (``rvp_pymunk.core.planner.reshape``): the two ends of the bar push the
string to two sides, and it settles threading the bar. Right: the sided field's push on the
same masses (one side for the whole bar) and the path of ``rvp.plan(..., rescue=False)``,
which restarts under it after that pass. Deterministic.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import rvp_pymunk as rvp
from rvp_pymunk.core.planner import reshape
from rvp_pymunk.core.problem import Problem
from rvp_pymunk.core.reshape import place_masses
from rvp_pymunk.core.sided import SidedForce

GLOBAL = np.array([[2.0, 5.0], [18.0, 5.0]])
"""The global path: it runs along the bar (``tests/test_sided.py`` uses the same scene)."""


def bar_frame(x: np.ndarray, y: np.ndarray, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates along and across the bar's long axis (its centre at (10, 5))."""
    a = math.radians(angle_deg)
    u = (x - 10.0) * math.cos(a) + (y - 5.0) * math.sin(a)
    v = -(x - 10.0) * math.sin(a) + (y - 5.0) * math.cos(a)
    return u, v


def bar(angle_deg: float = 15.0) -> rvp.OccupancyGrid:
    """A 4 m x 0.6 m bar lying across the line y = 5 at ``angle_deg``, on 0.1 m cells."""
    res = 0.1
    ys, xs = (np.mgrid[0:100, 0:200] + 0.5) * res
    u, v = bar_frame(xs, ys, angle_deg)
    return rvp.OccupancyGrid(((np.abs(u) < 2.0) & (np.abs(v) < 0.3)).astype(float), res)


def across_bar(points: np.ndarray, angle_deg: float = 15.0) -> np.ndarray:
    """Signed distance of ``points`` from the bar's long axis, for those beside the bar."""
    u, v = bar_frame(points[:, 0], points[:, 1], angle_deg)
    return np.asarray(v[np.abs(u) < 2.0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/img/sided_field.png")
    args = ap.parse_args()
    grid = bar()
    p = rvp.Params(safety_margin=0.3, rescue=False)
    one = reshape(GLOBAL, grid, p)
    alone = rvp.plan(GLOBAL, grid, p)
    prob = Problem(GLOBAL, grid, p)
    a1 = prob.params.obstacle_radius
    masses = place_masses(prob.global_path, prob.params.spacing)
    inner = masses[1:-1]
    paper = prob.field(a1).sample(inner, prob.params.obstacle_gain)
    sided = SidedForce(prob.sided(a1), prob.params.obstacle_gain, masses)(inner)

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.0), sharey=True)
    x0, x1, y0, y1 = grid.extent
    for ax, force, title in (
        (axes[0], paper, f"paper's field: one pass threads the bar (clearance "
                         f"{one.min_clearance:.2f} m)"),
        (axes[1], sided, f"sided field: one side for the bar, safe (clearance "
                         f"{alone.min_clearance:.2f} m)"),
    ):
        ax.imshow(grid.values > 0, origin="lower", extent=(x0, x1, y0, y1), cmap="Greys",
                  vmin=0, vmax=1.5)
        ax.plot(*GLOBAL.T, "--", color="tab:blue", lw=1, label="global path")
        scale = 1.0 / max(float(np.abs(force).max()), 1e-12)
        ax.quiver(inner[:, 0], inner[:, 1], force[:, 0] * scale, force[:, 1] * scale,
                  angles="xy", scale_units="xy", scale=1.5, width=0.003, color="tab:orange",
                  label="push on the masses at the start")
        ax.set_xlim(6.5, 13.5)
        ax.set_ylim(3.0, 7.0)
        ax.set_aspect("equal")
        ax.set_title(title, fontsize=9)
    axes[0].plot(*one.path.T, color="tab:red", lw=1.5, label="after one pass")
    axes[1].plot(*alone.path.T, color="tab:green", lw=1.5, label="rescue=False")
    for ax in axes:
        ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout(pad=1.5)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".tmp.png")
    fig.savefig(tmp, dpi=100)
    tmp.replace(out)
    print(f"{out}: one pass {one.status.value} ({one.min_clearance:.3f} m), "
          f"rescue=False {alone.status.value} ({alone.min_clearance:.3f} m)")


if __name__ == "__main__":
    main()
