"""Success, honesty and cost of rvp.plan over seeded random scenarios.

    python tools/bench_plan.py [--n 100] [--seed 123] [--resolutions 0.1,0.2,0.25] [--no-rescue]

For each resolution: scenarios from rvp_pymunk.dataset (trees, bushes with soft weights,
rocks, logs and walls, some dropped on the path; d_c = max(0.3, 1.5 res)); each plan's path
is verified by the benchmark's own check, independent of the planner's (``bench.verify``:
the exact distance from the path's segments to the obstacle cell centres, success iff
``>= d_c - 1e-9``, as ``rvp bench`` counts it; a sampled check missed up to res / 20).
Prints success over the feasible scenarios (``success_feasible``) and over all
(``success_all``), false "safe" flags, the rescue fraction, and median / p99 wall time of
the plans (every plan, safe or not), median steps and iterations.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
from rvp_pymunk.bench.verify import verify


def verified_clearance(path: np.ndarray, grid: rvp.OccupancyGrid) -> float:
    """The exact clearance of the polyline ``path`` (its segments, not samples of them) to
    the obstacle cell centres, by the benchmark's verifier (``inf`` on an empty grid)."""
    return verify(path, grid, 0.0)[1]


def run(n: int, seed: int, res: float, rescue: bool) -> dict[str, float]:
    cfg = dataset.ScenarioConfig(resolution=res, map_size=(30.0, 30.0), path_length=(10.0, 30.0))
    rows = []
    for i in range(n):
        sc = dataset.scenario(i, seed, cfg)
        params = rvp.Params(safety_margin=sc.safety_margin, seed=sc.seed, rescue=rescue)
        t0 = time.perf_counter()
        r = rvp.plan(sc.global_path, sc.grid, params)
        dt = time.perf_counter() - t0
        ok = verified_clearance(np.asarray(r.path), sc.grid) >= sc.safety_margin - 1e-9
        rows.append((sc.feasible, ok, r.safe, r.rescued, dt, r.steps, r.iterations, sc.path_collides))
    feas = [r for r in rows if r[0]]
    t = np.array([r[4] for r in rows])
    return {
        "resolution": res, "n": n, "feasible": len(feas),
        "global_path_collides": sum(r[7] for r in rows),
        "success_feasible": sum(r[1] for r in feas) / max(1, len(feas)),
        "success_all": sum(r[1] for r in rows) / n,
        "false_safe": sum(1 for r in rows if r[2] and not r[1]),
        "rescued": sum(r[3] for r in rows),
        "median_ms": 1e3 * float(np.median(t)), "p99_ms": 1e3 * float(np.percentile(t, 99)),
        "median_steps": float(np.median([r[5] for r in rows])),
        "median_iterations": float(np.median([r[6] for r in rows])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=123)
    ap.add_argument("--resolutions", default="0.1,0.2,0.25")
    ap.add_argument("--no-rescue", action="store_true", help="RVP alone: the paper's algorithm with the sided restart, no rescue")
    a = ap.parse_args()
    for res in (float(x) for x in a.resolutions.split(",")):
        print(json.dumps(run(a.n, a.seed, res, not a.no_rescue)), flush=True)


if __name__ == "__main__":
    main()
