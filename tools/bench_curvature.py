"""Drivable paths: how often a curvature limit is met, with and without the round-off.

    python tools/bench_curvature.py [--n 60] [--seed 2026] [--limits 1,2] [--kinds tree,bush]

On the bench's scenarios ``0 .. n - 1`` whose global path collides, for each limit
``kappa_max`` [1/m]: ``rvp.plan`` with ``Params(max_curvature=kappa_max)`` as it is, and with
the round-off of ``rvp_pymunk.core.curvature`` switched off (the search's own safe passes
only, as before it existed), in the same run. Per variant: how many plans end ``safe``
within the limit, ``curvature`` (safe, limit exceeded), or otherwise; the largest discrete
curvature of the safe-within-limit paths (checked here, not trusted); the median deviation
over that of the plan without a limit; CPU time median and p99 (``process_time``). Every
path counted within the limit is verified here: its clearance by the benchmark's exact check
(``bench.verify``, the segments' distance to the obstacle cell centres) and its discrete
curvature.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_plan import verified_clearance

import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
from rvp_pymunk.core import planner
from rvp_pymunk.core.metrics import max_curvature


def run(scs: list[Any], limit: float, free: list[float], round_off: bool) -> dict[str, Any]:
    original = planner._round_off
    if not round_off:
        planner._round_off = lambda *a, **k: False
    outcome: Counter[str] = Counter()
    times, ratios, kmax = [], [], []
    try:
        for sc, dev0 in zip(scs, free, strict=True):
            p = rvp.Params(safety_margin=sc.safety_margin, seed=sc.seed, max_curvature=limit)
            t = time.process_time()
            r = rvp.plan(sc.global_path, sc.grid, p)
            times.append(time.process_time() - t)
            path = np.asarray(r.path)
            k = max_curvature(path)
            ok = (r.status.value == "safe" and k <= limit
                  and verified_clearance(path, sc.grid) >= sc.safety_margin - 1e-9)
            key = "within" if ok else r.status.value
            outcome[key] += 1
            if ok:
                kmax.append(k)
                if dev0 > 0:
                    ratios.append(r.deviation / dev0)
    finally:
        planner._round_off = original
    return {"outcomes": dict(outcome), "max_kappa_within": max(kmax, default=float("nan")),
            "median_dev_ratio": float(np.median(ratios)) if ratios else float("nan"),
            "cpu_median_ms": 1e3 * float(np.median(times)),
            "cpu_p99_ms": 1e3 * float(np.percentile(times, 99))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=60)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--limits", default="1,2")
    ap.add_argument("--kinds", default=None)
    a = ap.parse_args()
    cfg = dataset.ScenarioConfig() if a.kinds is None else dataset.ScenarioConfig(kinds=a.kinds)
    scs = [s for s in (dataset.scenario(i, a.seed, cfg) for i in range(a.n)) if s.path_collides]
    free = [rvp.plan(s.global_path, s.grid,
                     rvp.Params(safety_margin=s.safety_margin, seed=s.seed)).deviation
            for s in scs]
    print(f"{len(scs)} scenarios whose global path collides")
    for limit in (float(x) for x in a.limits.split(",")):
        for on in (False, True):
            res = run(scs, limit, free, on)
            print(f"kappa_max {limit:g} 1/m, round-off {'on ' if on else 'off'}: {res}")


if __name__ == "__main__":
    main()
