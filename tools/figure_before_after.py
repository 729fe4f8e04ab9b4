"""Two local paths of one scene on its map: before and after a change (README figure).

    rvp run scenes/depot.toml --out new            # this version
    (an older checkout) rvp run scenes/depot.toml --out old
    python tools/figure_before_after.py scenes/depot.toml old/path.csv new/path.csv \
        --labels "v0.1" "v0.2 (tightening)" --out docs/img/depot_before_after.png
"""

from __future__ import annotations

import argparse

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rvp_pymunk.core.metrics import cross_track_error
from rvp_pymunk.io.scenes import load_scene


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--labels", nargs=2, default=["before", "after"])
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    sc = load_scene(a.scene)
    gp = sc.global_path
    paths = [np.loadtxt(p, delimiter=",", skiprows=1) for p in (a.before, a.after)]
    lo = np.min([p.min(axis=0) for p in [gp, *paths]], axis=0) - 1.5
    hi = np.max([p.max(axis=0) for p in [gp, *paths]], axis=0) + 1.5
    g = sc.grid.crop(lo, hi)
    fig = Figure(figsize=(10, 3.6), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x0, x1, y0, y1 = g.extent
    ax.imshow(np.clip(g.values, 0, 1), origin="lower", extent=(x0, x1, y0, y1), cmap="Greys",
              vmin=0, vmax=1, interpolation="nearest")
    ax.plot(gp[:, 0], gp[:, 1], "--", color="tab:blue", lw=1.2, label="global path")
    for p, lab, col in zip(paths, a.labels, ("tab:orange", "magenta"), strict=True):
        e = cross_track_error(p, gp)
        print(f"{lab}: max offset {e.max():.3f} m, RMS {np.sqrt(np.mean(e**2)):.3f} m "
              "(the deviation is in each run's result.json)")
        ax.plot(p[:, 0], p[:, 1], color=col, lw=1.8,
                label=f"{lab}: max offset {e.max():.2f} m, RMS {np.sqrt(np.mean(e**2)):.2f} m")
    ax.set_aspect("equal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(sc.name, fontsize=9, parse_math=False)
    fig.tight_layout()
    fig.savefig(a.out)
    print(a.out)


if __name__ == "__main__":
    main()
