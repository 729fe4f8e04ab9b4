"""Why RVP alone fails: every failure of ``rescue=False``, classified and drawn.

    python tools/alone_failures.py [--n 200] [--seed 2026] [--kinds tree,bush] [--out DIR]

On the bench's scenarios ``0 .. n - 1`` whose global path collides, ``rvp.plan`` with
``Params(rescue=False)`` (the bench's ``rvp_no_rescue``). Each plan that does not end safe
(by its flag, or by the benchmark's exact check, ``bench.verify``, for a flag that lied) is
classified at the evaluation points of its returned path that are closer than ``d_c`` to an
obstacle (the obstacle points are the grid's occupied cell centres, or its exact points):

- ``through``: the path runs through an occupied cell (clearance under half a cell's
  diagonal): a thin wall across the string, a corner slipped between two masses, or obstacles
  that touch with the string between them; only a change of side is safe;
- ``squeezed``: otherwise, when at some such point there are obstacle points closer than
  ``d_c`` on *both* sides of the path: the path threads a gap narrower than ``2 d_c``
  between two obstacles, where the pushes of both sides balance; no string on that side of
  both can be safe, and the string cannot change sides (only a route around the whole
  group, as the rescue lays, is safe);
- ``close``: otherwise: pushed out on one side, but not far enough.

Writes ``DIR/alone_failures.json`` (counts, and per failure its id, class, clearance) and
``DIR/alone_failures.png`` (the first twelve failures: grid, global path dashed, returned
path, the points closer than ``d_c`` in magenta).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy.spatial import cKDTree

import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
from rvp_pymunk.bench.scenario import ScenarioConfig
from rvp_pymunk.bench.verify import verify
from rvp_pymunk.core.geometry import normals_of


def obstacle_points(grid: rvp.OccupancyGrid) -> np.ndarray:
    pts = np.asarray(grid.points, dtype=np.float64).reshape(-1, 2)
    return pts if len(pts) else np.asarray(grid.cell_points, dtype=np.float64).reshape(-1, 2)


def classify(path: np.ndarray, grid: rvp.OccupancyGrid, d_c: float) -> tuple[str, np.ndarray]:
    """The class of an unsafe ``path`` and its evaluation points closer than ``d_c``."""
    chk = rvp.collision(path, grid, d_c)
    bad = chk.clearance < d_c
    pts = chk.points[bad]
    normals = normals_of(chk.points)[bad]
    obst = obstacle_points(grid)
    tree = cKDTree(obst)
    if chk.min_clearance < grid.resolution / np.sqrt(2.0):  # inside an occupied square
        return "through", pts
    for p, n in zip(pts, normals, strict=True):
        near = obst[tree.query_ball_point(p, d_c)]
        side = (near - p) @ n
        if np.any(side > 0) and np.any(side < 0):
            return "squeezed", pts
    return "close", pts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--kinds", default=None, help="obstacle kinds, e.g. tree,bush")
    ap.add_argument("--out", type=Path, default=Path("alone-failures"))
    a = ap.parse_args(argv)
    cfg = ScenarioConfig() if a.kinds is None else ScenarioConfig(
        kinds=tuple(a.kinds.split(",")))
    a.out.mkdir(parents=True, exist_ok=True)
    fails: list[dict[str, Any]] = []
    drawn: list[tuple[Any, Any, np.ndarray]] = []
    planned = 0
    for i in range(a.n):
        sc = dataset.scenario(i, a.seed, cfg)
        if not sc.path_collides:
            continue
        planned += 1
        r = rvp.plan(sc.global_path, sc.grid,
                     rvp.Params(safety_margin=sc.safety_margin, seed=sc.seed, rescue=False))
        if r.safe and verify(np.asarray(r.path), sc.grid, sc.safety_margin)[0]:
            continue  # a failure is any plan not safe by the benchmark's own check too
        kind, bad = classify(np.asarray(r.path), sc.grid, sc.safety_margin)
        fails.append({"id": i, "class": kind, "status": r.status.value,
                      "min_clearance": float(r.min_clearance),
                      "safety_margin": sc.safety_margin})
        if len(drawn) < 12:
            drawn.append((sc, r, bad))
    counts = Counter(f["class"] for f in fails)
    summary = {"scenarios": a.n, "seed": a.seed, "kinds": a.kinds, "planned": planned,
               "failed": len(fails), "classes": dict(counts), "failures": fails}
    (a.out / "alone_failures.json").write_text(json.dumps(summary, indent=2) + "\n")
    if drawn:
        fig, axs = plt.subplots(3, 4, figsize=(16, 12))
        for ax in axs.flat:
            ax.set_axis_off()
        for ax, (sc, r, bad), f in zip(axs.flat, drawn, fails, strict=False):
            g = sc.grid
            h, w = g.shape
            ax.set_axis_on()
            ax.imshow(g.values > 0, origin="lower", cmap="Greys", extent=(
                g.origin[0], g.origin[0] + w * g.resolution,
                g.origin[1], g.origin[1] + h * g.resolution))
            ax.plot(*sc.global_path.T, "--", color="tab:blue", lw=1)
            ax.plot(*np.asarray(r.path).T, "-", color="tab:red", lw=1.5)
            ax.plot(*bad.T, "o", color="m", ms=2)
            both = np.vstack((sc.global_path, r.path))
            lo, hi = both.min(axis=0) - 1.0, both.max(axis=0) + 1.0
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            ax.set_aspect("equal")
            ax.set_title(f"#{f['id']} {f['class']}: {f['min_clearance']:.2f} m < "
                         f"{f['safety_margin']:.2f}", fontsize=9)
        fig.suptitle("rescue=False: failures (dashed the global path, red the returned path, "
                     "magenta closer than d_c)")
        fig.tight_layout()
        fig.savefig(a.out / "alone_failures.png", dpi=80)
        plt.close(fig)
    print(f"{planned} colliding scenarios, {len(fails)} failures of rescue=False: "
          + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + f" -> {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
