"""Path quality against the yardstick: RVP's deviation over the Frenet lattice's.

    python tools/bench_quality.py [--n 200] [--seed 2026] [--start 0] [--json FILE]
        [--map-size M] [--path-length L] [--clutter LO,HI] [--resolution R] [--kinds tree,bush]
        [--planners rvp,rvp_no_rescue,lattice] [--params JSON]

On scenarios ``start .. start + n - 1`` of ``rvp_pymunk.dataset.scenario(i, seed)`` (the
bench's default family; ``--map-size``, ``--path-length``, ``--clutter`` change its
``ScenarioConfig``, ``--resolution`` its cell size; ``--kinds tree,bush`` is the paper-like
family) it runs

* ``rvp``: ``rvp.plan`` with ``Params(safety_margin=d_c, seed=s.seed)`` (with its rescue),
* ``rvp_no_rescue``: the same with ``rescue=False`` (the paper's Algorithms 1-2 with the
  sided restart of ``rvp_pymunk.core.sided``, RVP alone),
* ``lattice``: the Frenet-lattice minimum-deviation planner (defaults),

(``--params '{"decay": 1.5}'`` adds ``Params`` fields to both RVP planners),

and verifies every path with the benchmark's own check, independent of the planner's
(``bench.verify``: the exact distance from the path's segments to the obstacle cell centres,
success iff ``>= d_c - 1e-9`` and the path runs from the start to the goal, as ``rvp bench``
counts success). Per planner: success rate, flags that lied, median / p99 plan time (every
plan, safe or not), the integration steps of all its plans, median / p95 of ``metrics.max_curvature`` (turning angle over
the mean of the two segments beside each vertex) over its verified paths, median mean squared
deviation. Times are wall clock (``perf_counter``) and this process's CPU time
(``process_time``, less sensitive to other load on a shared machine). Then the ratio ``msd(rvp) / msd(lattice)`` (``mean_squared_deviation``: the
trapezoid mean over points 0.05 m apart along the path of the squared distance to the global
path) over the scenarios where the global path collides and both paths verify; scenarios
where the lattice's deviation is 0 are skipped and counted. Each planner runs once on
scenario ``start`` before timing (imports, caches). Deterministic except the times.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
from rvp_pymunk.bench.lattice import lattice, mean_squared_deviation
from rvp_pymunk.bench.verify import verify
from rvp_pymunk.core.metrics import max_curvature

Planner = Callable[[dataset.Scenario], Any]

EXTRA: dict[str, Any] = {}
"""More ``Params`` fields for the two RVP planners (``--params``)."""

PLANNERS: dict[str, Planner] = {
    "rvp": lambda s: rvp.plan(s.global_path, s.grid,
                              rvp.Params(safety_margin=s.safety_margin, seed=s.seed, **EXTRA)),
    "rvp_no_rescue": lambda s: rvp.plan(
        s.global_path, s.grid,
        rvp.Params(safety_margin=s.safety_margin, seed=s.seed, **{**EXTRA, "rescue": False}),
    ),
    "lattice": lambda s: lattice(s.global_path, s.grid, safety_margin=s.safety_margin, seed=s.seed),
}


def verified(path: np.ndarray, grid: rvp.OccupancyGrid, d_c: float) -> bool:
    """The benchmark's check, ``bench.verify``: the exact distance from the segments (not
    samples of them, which missed up to res / 20) to every obstacle cell centre."""
    return verify(path, grid, d_c)[0]


def endpoints_ok(path: np.ndarray, global_path: np.ndarray) -> bool:
    """The path starts and ends where the global path does, within ``1e-6`` of its scale
    (``rvp bench``'s ``endpoints_ok``: a collision-free stub is no success)."""
    gp = np.asarray(global_path, dtype=np.float64)
    if len(path) < 2:
        return False
    ends = max(float(np.hypot(*(path[0] - gp[0]))), float(np.hypot(*(path[-1] - gp[-1]))))
    return ends <= 1e-6 * max(1.0, float(np.abs(gp).max()))


def run(n: int, seed: int, start: int, config: dataset.ScenarioConfig, names: list[str]) -> list[dict[str, Any]]:
    first = dataset.scenario(start, seed, config)
    for name in names:
        PLANNERS[name](first)
    rows = []
    for i in range(start, start + n):
        s = dataset.scenario(i, seed, config)
        row: dict[str, Any] = {"id": i, "path_collides": bool(s.path_collides), "feasible": bool(s.feasible)}
        for name in names:
            fn = PLANNERS[name]
            t0, c0 = time.perf_counter(), time.process_time()
            r = fn(s)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            path = np.asarray(r.path, dtype=np.float64)
            ok = verified(path, s.grid, s.safety_margin)
            row[name] = {
                "status": str(getattr(r.status, "value", r.status)),
                "safe": bool(r.safe),
                "verified": ok,
                "endpoints_ok": endpoints_ok(path, s.global_path),
                "time_s": dt,
                "cpu_s": cpu,
                "steps": int(getattr(r, "steps", 0)),
                "msd": mean_squared_deviation(path, s.global_path),
                "max_curvature": float(max_curvature(path)),
            }
        rows.append(row)
    return rows


def success(x: dict[str, Any]) -> bool:
    """A record's success as ``rvp bench`` counts it: verified and from start to goal."""
    return bool(x["verified"]) and x.get("endpoints_ok") is not False


def _q(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else float("nan")


def report(rows: list[dict[str, Any]], seed: int, names: list[str]) -> str:
    n = len(rows)
    out = [f"{n} scenarios of dataset.scenario(i, {seed}), ids {rows[0]['id']}..{rows[-1]['id']}; "
           f"global path collides in {sum(r['path_collides'] for r in rows)}", ""]
    out.append(f"{'planner':<15}{'success':>9}{'false safe':>11}{'median ms':>10}{'p99 ms':>8}"
               f"{'cpu med':>8}{'cpu p99':>8}{'kappa med':>10}{'kappa p95':>10}{'msd med':>9}{'steps':>9}")
    for name in names:
        rec = [r[name] for r in rows]
        ok = [x for x in rec if success(x)]
        t = [1e3 * x["time_s"] for x in rec]
        c = [1e3 * x["cpu_s"] for x in rec]
        kap = [x["max_curvature"] for x in ok]
        out.append(f"{name:<15}{100 * len(ok) / n:>8.1f}%{sum(x['safe'] and not x['verified'] for x in rec):>11d}"
                   f"{_q(t, 50):>10.1f}{_q(t, 99):>8.1f}{_q(c, 50):>8.1f}{_q(c, 99):>8.1f}{_q(kap, 50):>10.2f}{_q(kap, 95):>10.2f}"
                   f"{_q([x['msd'] for x in ok], 50):>9.3f}{sum(x.get('steps', 0) for x in rec):>9d}")
    if "lattice" not in names:
        return "\n".join(out)
    out += ["", "msd(planner) / msd(lattice), global path colliding, both verified:",
            f"{'planner':<15}{'n':>5}{'median':>8}{'p90':>8}{'min':>7}{'< 1':>6}{'skipped (lattice msd 0)':>25}"]
    for name in (x for x in names if x != "lattice"):
        both = [r for r in rows if r["path_collides"] and success(r[name]) and success(r["lattice"])]
        zero = [r for r in both if r["lattice"]["msd"] == 0.0]
        ratio = [r[name]["msd"] / r["lattice"]["msd"] for r in both if r["lattice"]["msd"] > 0.0]
        out.append(f"{name:<15}{len(ratio):>5d}{_q(ratio, 50):>8.2f}{_q(ratio, 90):>8.2f}"
                   f"{min(ratio, default=float('nan')):>7.2f}{sum(x < 1 for x in ratio):>6d}{len(zero):>25d}")
    lat_fail = [r["id"] for r in rows if not success(r["lattice"])]
    out += ["", f"lattice without a path ({len(lat_fail)}): {lat_fail}"]
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--json", help="write the per-scenario records to this file")
    ap.add_argument("--map-size", type=float, help="square map side [m] (default the dataset's)")
    ap.add_argument("--path-length", type=float, help="global path length [m] (default the dataset's range)")
    ap.add_argument("--clutter", help="LO,HI number of objects (default the dataset's)")
    ap.add_argument("--resolution", type=float, help="cell size [m] (default the dataset's, 0.2)")
    ap.add_argument("--kinds", help="comma-separated obstacle kinds, e.g. tree,bush (the paper-like family)")
    ap.add_argument("--planners", default=",".join(PLANNERS), help=f"comma-separated, of {', '.join(PLANNERS)}")
    ap.add_argument("--params", help='more Params fields for rvp and rvp_no_rescue, as JSON, e.g. '
                    '\'{"decay": 1.5}\' (the margin and seed stay the scenario\'s)')
    a = ap.parse_args()
    if a.params is not None:
        try:
            extra = json.loads(a.params)
            if not isinstance(extra, dict) or {"safety_margin", "seed"} & set(extra):
                raise ValueError("a JSON object without safety_margin and seed")
            rvp.Params(**extra)  # validates names and values
        except (ValueError, TypeError, rvp.ParamsError) as exc:
            ap.error(f"--params: {exc}")
        EXTRA.update(extra)
    kw: dict[str, Any] = {}
    if a.map_size is not None:
        kw["map_size"] = (a.map_size, a.map_size)
    if a.path_length is not None:
        kw["path_length"] = (a.path_length, a.path_length)
    if a.resolution is not None:
        kw["resolution"] = a.resolution
    if a.clutter is not None:
        try:
            lo, hi = (int(x) for x in a.clutter.split(","))
        except ValueError:
            ap.error(f"--clutter: expected LO,HI (two integers), got {a.clutter!r}")
        kw["clutter"] = (lo, hi)
    if a.kinds is not None:
        kw["kinds"] = tuple(k.strip() for k in a.kinds.split(",") if k.strip())
    names = [x for x in a.planners.split(",") if x]
    unknown = sorted(set(names) - set(PLANNERS))
    if unknown:
        ap.error(f"unknown planners {unknown}; known: {sorted(PLANNERS)}")
    rows = run(a.n, a.seed, a.start, dataset.ScenarioConfig(**kw), names)
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(rows, f, indent=1)
    print(report(rows, a.seed, names))


if __name__ == "__main__":
    main()
