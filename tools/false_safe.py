"""Count ``safe=True`` plans that break the margin to the *given* points (issue 9).

Plans ``--n`` random problems on grids built by :meth:`OccupancyGrid.from_points` (random
clustered clouds, 0.05-0.2 m cells, 0.1-0.5 m margins) and checks each returned path with a
brute-force oracle: the exact minimum distance from the path's segments to every given
point. Prints the false-safe count and the median planning time::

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
        if r.safe:
            safe += 1
            m = oracle(np.asarray(r.path), pts)
            worst = min(worst, m - d_c)
            false_safe += m < d_c
    out = {"plans": a.n, "safe": safe, "false_safe": int(false_safe),
           "worst_violation_m": float(-worst) if worst < 0 else 0.0,
           "median_plan_s": float(np.median(times))}
    print(json.dumps(out))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f)


if __name__ == "__main__":
    main()
