"""Speed and memory of the planner, every figure beside the numpy yardstick of the same run.

    python tools/bench_speed.py [--n 50] [--seed 7] [--out speed.json] [--quick] [--long | --field]

Sections (seeded inputs, wall-clock on this machine, so read the ratios first):
1. plan latency on the standard local problem (a 40 m path, a 0.2 m grid, about 100
   masses, cluttered): median and p99 over the scenarios of each one's best of 3 runs,
   pymunk planner and numpy yardstick on the same scenarios, steps per plan and time per
   step separately (every plan is timed, safe or not; the safe counts stand beside);
2. time per step against the number of masses (50 to 1,000), pymunk and numpy;
3. the obstacle field (FFT convolution) against the grid size (100^2 to 2,000^2 cells)
   and against the number of obstacle cells; and a laser scan's window (0.05 m cells, 100 to
   3,000 returns) as computed (one kernel per cell below the cost model's threshold) beside
   the FFT forced in the same run; ``--field`` runs this section alone (grids up to 500^2);
4. peak memory (tracemalloc) of one plan: Python's and numpy's allocations; Chipmunk's
   bodies and springs are C allocations that tracemalloc does not see;
5. a long path (the issue's 1 km of 10,000 noisy points, one 1 m obstacle on it; grids of
   0.1 m (about 4,000 masses), 0.2, 0.35 and 0.5 m (1,200 masses); 0.1 m alone with
   ``--quick``, also with ``--long``): best of 3 plans with the tightening phase, beside the same
   plan with ``Params(tighten=False)`` in the same run (the yardstick: the ratio is what the
   tightening costs; the issue asks for at most 2 s in all). ``--long`` runs this alone.

``--quick``: 10 scenarios in section 1 (unless ``--n``), 50 steps per size in section 2,
grids up to 500^2 in section 3.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from yardstick import NUMPY_MODEL, NumpyString

import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
from rvp_pymunk.core.field import ObstacleField
from rvp_pymunk.core.string import String

STANDARD = dataset.ScenarioConfig(
    resolution=0.2, map_size=(44.0, 44.0), path_length=(40.0, 40.0), clutter=(15, 40)
)


def _pct(a: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(a), q))


def latency(n: int, seed: int, repeat: int = 3) -> dict[str, object]:
    rows = []
    for i in range(n):
        sc = dataset.scenario(i, seed, STANDARD)
        params = rvp.Params(safety_margin=sc.safety_margin, seed=sc.seed)
        # best of `repeat` runs per scenario: the machine is shared and noisy, and the plan is
        # deterministic, so the fastest run is the one least disturbed
        ta = tb = math.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            a = rvp.plan(sc.global_path, sc.grid, params)
            ta = min(ta, time.perf_counter() - t0)
            t0 = time.perf_counter()
            b = rvp.plan(sc.global_path, sc.grid, params, model=NUMPY_MODEL)
            tb = min(tb, time.perf_counter() - t0)
        rows.append((ta, tb, a.steps, b.steps, a.safe, b.safe, a.iterations, len(a.history[0].masses)
                     if a.history else 0))
    summary = latency_summary([r[0] for r in rows], [r[1] for r in rows],
                              [r[2] for r in rows], [r[3] for r in rows])
    pym, nump = summary["pymunk"], summary["numpy"]
    assert isinstance(pym, dict) and isinstance(nump, dict)
    pym.update(safe=sum(r[4] for r in rows),
               iterations_median=float(np.median([r[6] for r in rows])))
    nump.update(safe=sum(r[5] for r in rows))
    return {"n": n, "timing": f"best of {repeat} runs per scenario",
            "masses_median": float(np.median([r[7] for r in rows if r[7]] or [0])), **summary}


def latency_summary(ta: list[float], tb: list[float], steps_a: list[int], steps_b: list[int]
                    ) -> dict[str, object]:
    """Median, p99 (linear interpolation between the order statistics, numpy's default) and
    their ratios, of the pymunk planner's times ``ta`` and the yardstick's ``tb`` [s], one
    per scenario, the same scenarios in the same order (every plan counts, safe or not).

    >>> s = latency_summary([1.0, 2.0, 3.0], [2.0, 2.0, 6.0], [10, 20, 30], [10, 20, 30])
    >>> s["ratio_median_pymunk_over_numpy"], s["pymunk"]["ms_per_step"]
    (1.0, 100.0)
    """
    if len(ta) != len(tb) or not ta:
        raise ValueError("latency_summary: one time of each per scenario, at least one")
    return {
        "pymunk": {"median_ms": 1e3 * float(np.median(ta)), "p99_ms": 1e3 * _pct(ta, 99),
                   "max_ms": 1e3 * max(ta), "steps_median": float(np.median(steps_a)),
                   "ms_per_step": 1e3 * sum(ta) / max(1, sum(steps_a))},
        "numpy": {"median_ms": 1e3 * float(np.median(tb)), "p99_ms": 1e3 * _pct(tb, 99),
                  "max_ms": 1e3 * max(tb), "steps_median": float(np.median(steps_b)),
                  "ms_per_step": 1e3 * sum(tb) / max(1, sum(steps_b))},
        "ratio_median_pymunk_over_numpy": float(np.median(ta)) / float(np.median(tb)),
        "ratio_p99_pymunk_over_numpy": _pct(ta, 99) / _pct(tb, 99),
    }


def per_step(sizes: list[int], steps: int) -> dict[str, object]:
    sc = dataset.scenario(0, 7, STANDARD)
    p = rvp.Params(safety_margin=sc.safety_margin).resolve(0.2)
    f = ObstacleField.compute(sc.grid, a1=p.obstacle_radius, a3=p.obstacle_decay, n=1.0,
                              cutoff=p.field_cutoff)
    out = {}
    for m in sizes:
        t = np.linspace(0, 1, m)
        x0 = np.column_stack((2 + 40 * t, 22 + 5 * np.sin(3 * t)))
        res = {}
        for name, cls in (("pymunk", String), ("numpy", NumpyString)):
            s = cls(x0, p)
            fn = lambda q: f.sample(q, p.obstacle_gain)  # noqa: E731
            for _ in range(20):
                s.step_batch(fn, 0.1)
            t0 = time.perf_counter()
            for _ in range(steps):
                s.step_batch(fn, 0.1)
            res[name] = 1e6 * (time.perf_counter() - t0) / steps
        build = time.perf_counter()
        String(x0, p)
        res["pymunk_build_ms"] = 1e3 * (time.perf_counter() - build)
        res["ratio"] = res["pymunk"] / res["numpy"]
        out[str(m)] = res
    ms = np.array(sizes, float)
    us = np.array([out[str(m)]["pymunk"] for m in sizes])
    slope = float(np.polyfit(np.log(ms[1:]), np.log(us[1:]), 1)[0])
    return {"us_per_step": out, "loglog_slope_pymunk": slope}


def field_cost(sides: list[int]) -> dict[str, object]:
    rng = np.random.default_rng(0)
    out = {}
    for side in sides:
        v = (rng.random((side, side)) < 0.05).astype(float)
        g = rvp.OccupancyGrid(v, 0.2)
        t0 = time.perf_counter()
        ObstacleField.compute(g, a1=0.7, a3=0.21, n=1.0, cutoff=2.2)
        dt = time.perf_counter() - t0
        G = (side + 26) ** 2
        out[str(side)] = {"ms": 1e3 * dt, "ns_per_GlogG": 1e9 * dt / (G * math.log(G))}
    dens = {}
    for frac in (0.001, 0.01, 0.05, 0.2):
        v = (rng.random((500, 500)) < frac).astype(float)
        g = rvp.OccupancyGrid(v, 0.2)
        t0 = time.perf_counter()
        ObstacleField.compute(g, a1=0.7, a3=0.21, n=1.0, cutoff=2.2)
        dens[str(int(v.sum()))] = 1e3 * (time.perf_counter() - t0)
    return {"by_grid_side": out, "ms_by_obstacle_cells_500x500": dens, "laser_window": laser_window()}


def laser_window(repeats: int = 5) -> dict[str, dict[str, float]]:
    """A replay's window (0.05 m cells, 9 x 16 m, the default 0.3 m margin's law) with a
    scan's returns along walls: the field as computed beside the FFT forced, best of
    ``repeats`` each, alternated."""
    from rvp_pymunk.core import field as field_mod

    p = rvp.Params(safety_margin=0.3).resolve(0.05)
    kw: dict[str, Any] = {"a1": p.obstacle_radius, "a3": p.obstacle_decay, "n": p.obstacle_exponent,
          "cutoff": p.field_cutoff, "stiff_clearance": 0.15}
    rng = np.random.default_rng(1)
    real = field_mod.direct_is_cheaper
    out = {}
    for returns in (100, 300, 1000, 3000):
        v = np.zeros((182, 316))
        v.flat[rng.choice(v.size, returns, replace=False)] = 1.0
        g = rvp.OccupancyGrid(v, 0.05)
        best = {"computed": math.inf, "fft": math.inf}
        for _ in range(repeats):
            for way in best:
                field_mod.direct_is_cheaper = real if way == "computed" else (lambda *a: False)
                t0 = time.perf_counter()
                ObstacleField.compute(g, **kw)
                best[way] = min(best[way], time.perf_counter() - t0)
        field_mod.direct_is_cheaper = real
        rad = int(math.ceil(p.field_cutoff / 0.05))
        direct = real(returns, 2 * rad + 1, (182 + 2 * rad + 2) * (316 + 2 * rad + 2))
        out[str(returns)] = {"ms": 1e3 * best["computed"], "fft_ms": 1e3 * best["fft"],
                             "ratio": best["computed"] / best["fft"], "direct": float(direct)}
    return out


def memory(seed: int) -> dict[str, float]:
    sc = dataset.scenario(0, seed, STANDARD)
    params = rvp.Params(safety_margin=sc.safety_margin)
    tracemalloc.start()
    rvp.plan(sc.global_path, sc.grid, params)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {"plan_peak_MiB": peak / 2**20, "grid_cells": float(sc.grid.values.size)}


def long_scene(resolution: float = 0.1, n: int = 10_000, length: float = 1000.0,
               seed: int = 0) -> tuple[np.ndarray, rvp.OccupancyGrid]:
    """The issue's long path: ``n`` points over ``length`` metres along a slow sine with
    5 cm noise, and one 1 m square obstacle on it halfway."""
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, length, n)
    gp = np.column_stack((x, 5.0 + 3.0 * np.sin(x / 40.0) + rng.normal(0.0, 0.05, n)))
    x0 = y0 = -5.0
    w, h = int(round((length + 10.0) / resolution)), int(round(20.0 / resolution))
    xs = x0 + (np.arange(w) + 0.5) * resolution
    ys = y0 + (np.arange(h) + 0.5) * resolution
    cx = 0.5 * length
    cy = float(np.interp(cx, gp[:, 0], gp[:, 1]))
    v = np.zeros((h, w))
    v[np.ix_(np.abs(ys - cy) <= 0.5, np.abs(xs - cx) <= 0.5)] = 1.0
    return gp, rvp.OccupancyGrid(v, resolution=resolution, origin=(x0, y0))


LONG_RESOLUTIONS = (0.1, 0.2, 0.35, 0.5)


def long_path(resolutions: tuple[float, ...] = LONG_RESOLUTIONS, repeat: int = 3
              ) -> dict[str, object]:
    out: dict[str, object] = {}
    for res in resolutions:
        gp, grid = long_scene(res)
        best = {True: math.inf, False: math.inf}
        last = {}
        for _ in range(repeat):
            for tight in (False, True):
                t0 = time.perf_counter()
                r = rvp.plan(gp, grid, rvp.Params(tighten=tight))
                best[tight] = min(best[tight], time.perf_counter() - t0)
                last[tight] = r
        r = last[True]
        out[str(res)] = {
            "points": len(gp), "masses": len(r.history[0].masses) if r.history else 0,
            "full_s": best[True], "yardstick_no_tighten_s": best[False],
            "ratio_full_over_yardstick": best[True] / best[False],
            "status": r.status.value, "steps": r.steps,
            "yardstick_steps": last[False].steps,
            "min_clearance": r.min_clearance,
            "deviation": r.deviation, "yardstick_deviation": last[False].deviation,
        }
    return {"timing": f"best of {repeat} runs, alternating", "issue_target_s": 2.0,
            "by_resolution": out}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=None,
                    help="scenarios of section 1 (default 50; 10 with --quick)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--quick", action="store_true",
                    help="smaller sizes: 10 scenarios unless --n, 50 steps, grids to 500^2, "
                    "the long path on 0.1 m cells only (also with --long)")
    only = ap.add_mutually_exclusive_group()
    only.add_argument("--long", action="store_true", help="only section 5, the long path")
    only.add_argument("--field", action="store_true", help="only section 3, the obstacle field")
    a = ap.parse_args()
    if a.n is not None and a.n < 1:
        ap.error(f"--n: must be >= 1, got {a.n}")
    if a.field:
        text = json.dumps({"field": field_cost([100, 250, 500])}, indent=2)
        print(text)
        if a.out:
            a.out.write_text(text + "\n")
        return
    if a.long:
        text = json.dumps({"long_path": long_path((0.1,) if a.quick else LONG_RESOLUTIONS)},
                          indent=2)
        print(text)
        if a.out:
            a.out.write_text(text + "\n")
        return
    sizes = [50, 100, 200, 500, 1000]
    sides = [100, 250, 500, 1000, 2000] if not a.quick else [100, 250, 500]
    report = {
        "latency": latency(a.n if a.n is not None else (10 if a.quick else 50), a.seed),
        "per_step": per_step(sizes, 300 if not a.quick else 50),
        "field": field_cost(sides),
        "memory": memory(a.seed),
        "long_path": long_path((0.1,) if a.quick else LONG_RESOLUTIONS),
    }
    text = json.dumps(report, indent=2)
    print(text)
    if a.out:
        a.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
