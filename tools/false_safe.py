"""Count ``safe=True`` plans that break the margin to the *given* points (issue 9).

Plans ``--n`` random problems on grids built by :meth:`OccupancyGrid.from_points` (random
clustered clouds, 0.05-0.2 m cells, 0.1-0.5 m margins, ``Params(max_iters=4)``, seeded by
``--seed``) and checks each returned path with a
brute-force oracle: the exact minimum distance from the path's segments to every given
point. Prints the false-safe count, the median planning time and the median time of one
exact check of the returned path (fresh grid, KD-tree built) to the points and to the
cell centres::

    python tools/false_safe.py --n 200
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def oracle(path: np.ndarray, pts: np.ndarray) -> float:
    """Exact min distance from the polyline ``path`` to the points ``pts`` (brute force)."""
    a, b = path[:-1], path[1:]
    best = np.inf
    for k in range(0, len(pts), 256):
        p = pts[k:k + 256][:, None, :]
        ab = b - a
        den = np.maximum((ab * ab).sum(axis=1), 1e-300)
        t = np.clip(((p - a) * ab).sum(axis=2) / den, 0.0, 1.0)
        q = a + t[..., None] * ab
        best = min(best, float(np.sqrt(((q - p) ** 2).sum(axis=2)).min()))
    return best


def main() -> None:
    from rvp_pymunk import OccupancyGrid, Params, plan

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="write the numbers to this file")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    false_safe, safe, times, worst = 0, 0, [], np.inf
    check_pts: list[float] = []
    check_centres: list[float] = []
    for _ in range(a.n):
        res = float(rng.uniform(0.05, 0.2))
        d_c = float(rng.uniform(0.1, 0.5))
        centres = rng.uniform([1.0, 0.5], [9.0, 5.5], size=(int(rng.integers(2, 8)), 2))
        pts = np.vstack([c + rng.normal(scale=rng.uniform(0.05, 0.4), size=(40, 2))
                         for c in centres])
        grid = OccupancyGrid.from_points(pts, res, origin=(0.0, 0.0), shape=(
            int(6 / res) + 1, int(10 / res) + 1))
        y0, y1 = rng.uniform(0.5, 5.5, size=2)
        gp = [[0.3, y0], [9.7, y1]]
        t0 = time.perf_counter()
        r = plan(gp, grid, Params(safety_margin=d_c, max_iters=4))
        times.append(time.perf_counter() - t0)
        # the cost of the exact check alone: to the points vs to the cell centres (fresh
        # grids, so each pays for building its KD-tree)
        from rvp_pymunk.core.metrics import collision
        for g, acc in ((OccupancyGrid(grid.values, res, grid.origin, points=pts)
                        if hasattr(grid, "sensed") else None, check_pts),
                       (OccupancyGrid(grid.values, res, grid.origin), check_centres)):
            if g is None:
                continue
            t1 = time.perf_counter()
            collision(r.path, g, d_c)
            acc.append(time.perf_counter() - t1)
        if r.safe:
            safe += 1
            m = oracle(np.asarray(r.path), pts)
            worst = min(worst, m - d_c)
            false_safe += m < d_c
    out = {"plans": a.n, "safe": safe, "false_safe": int(false_safe),
           "worst_violation_m": float(-worst) if worst < 0 else 0.0,
           "median_plan_s": float(np.median(times)),
           "median_check_points_s": float(np.median(check_pts)) if check_pts else None,
           "median_check_centres_s": float(np.median(check_centres))}
    print(json.dumps(out))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f)


if __name__ == "__main__":
    main()
