"""Soak test of the online replanner: ``rvp drive``'s loop (the scene's rate, 10 Hz) for N cycles.

The vehicle drives a drive scene (default ``scenes/drive_depot.toml``) from its start to its
goal, again and again, until N replanning cycles have run. It reports

* memory: the process's resident set size (``/proc/self/statm``; or, with
  ``--tracemalloc``, Python's traced allocations) after the first cycle, after every lap
  and at the end, and whether the end is within 10 % of the start and of the first lap's
  end (the warm-up: the first lap imports and allocates what every later lap re-uses, and
  glibc raises its mmap threshold once a large array is freed, so later large arrays live
  on the heap, whose freed pages stay resident until ``malloc_trim``);
* per lap (``laps_detail``): the cycles so far, the RSS, the C heap in use (glibc's
  ``mallinfo2``: what is allocated and not freed, whatever pages it sits on), the live
  pymunk objects (``Space``, ``Body``, ``Constraint``, ``Shape``, found by ``gc``) and the
  number of objects ``gc`` tracks; with ``--trim``, also the RSS after ``malloc_trim(0)``,
  which returns free heap pages to the system (a leak grows the heap in use and the
  trimmed RSS; fragmentation grows only the untrimmed RSS; a trim also changes what the
  later laps' untrimmed RSS would have been);
* lies: results that said ``safe`` while an independent check (a KD-tree of the sensed
  points of the grid the planner was given: the laser's returns themselves, or the occupied
  cell centres of a grid of cells; against the path densified to ``res / 8``) finds a point
  closer than the margin; and, for information, safe results
  closer than the margin to the true map (obstacles beyond sensor range are unknown to the
  planner, so those are not lies);
* cycle time: median, p99 and max of ``Replanner.update``.

Usage::

    python tools/soak.py --cycles 10000 [--scene scenes/drive_depot.toml] [--trim] [--json out.json]
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import gc
import json
import math
import os
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pymunk
from scipy.spatial import cKDTree

from rvp_pymunk.core.environment import OccupancyGrid
from rvp_pymunk.core.planner import Result
from rvp_pymunk.io.scenes import load_scene
from rvp_pymunk.online.drive import drive

ROOT = Path(__file__).resolve().parent.parent


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (0 where /proc is missing)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


class _MallInfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in (
        "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
        "fordblks", "keepcost")]


def _libc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name) if name else None
    except OSError:
        return None
    if libc is None or not hasattr(libc, "mallinfo2") or not hasattr(libc, "malloc_trim"):
        return None  # not glibc (or glibc < 2.33)
    libc.mallinfo2.restype = _MallInfo2
    return libc


LIBC = _libc()


def heap_in_use() -> int | None:
    """Bytes of the C heap allocated and not freed (glibc's ``mallinfo2``; None elsewhere)."""
    if LIBC is None:
        return None
    mi = LIBC.mallinfo2()
    return int(mi.uordblks + mi.hblkhd)


def trim() -> bool:
    """Return the C heap's free pages to the system (glibc's ``malloc_trim(0)``)."""
    if LIBC is None:
        return False
    LIBC.malloc_trim(0)
    return True


PYMUNK_TYPES = (pymunk.Space, pymunk.Body, pymunk.Constraint, pymunk.Shape)


def live_objects() -> dict[str, int]:
    """Live pymunk objects by base class, and all objects ``gc`` tracks (after a collection)."""
    gc.collect()
    objs = gc.get_objects()
    out = {t.__name__: sum(isinstance(o, t) for o in objs) for t in PYMUNK_TYPES}
    out["gc_tracked"] = len(objs)
    return out


def brute_clearance(path: np.ndarray, grid: OccupancyGrid) -> float:
    """Distance from ``path`` (densified to res / 8) to the nearest sensed obstacle point of
    ``grid``: the points themselves for a grid built from points (the simulated laser's
    returns), the occupied cell centres otherwise (what ``safe`` promises, see the README)."""
    obstacles = np.asarray(grid.points, dtype=np.float64)
    if len(obstacles) == 0:
        return math.inf
    step = grid.resolution / 8.0
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        k = max(1, int(math.ceil(float(np.hypot(*(b - a))) / step)))
        pts.append(a + (np.arange(1, k + 1)[:, None] / k) * (b - a))
    d, _ = cKDTree(obstacles).query(np.concatenate(pts))
    return float(d.min())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=10_000, help="replanning cycles (10000)")
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "drive_depot.toml"))
    ap.add_argument("--rate", type=float, default=None,
                    help="replanning rate [Hz] (default the scene's, else 10)")
    ap.add_argument("--tracemalloc", action="store_true",
                    help="measure Python allocations instead of RSS (slower)")
    ap.add_argument("--trim", action="store_true",
                    help="also report, per lap, the RSS after malloc_trim(0) (glibc)")
    ap.add_argument("--json", default=None, help="also write the report here")
    args = ap.parse_args(argv)
    if args.cycles < 1:
        ap.error("--cycles: must be >= 1")
    scene = load_scene(args.scene)
    truth = scene.grid
    margin = scene.params.safety_margin
    if args.tracemalloc:
        tracemalloc.start()

    def memory() -> int:
        return tracemalloc.get_traced_memory()[0] if args.tracemalloc else rss_bytes()

    counts = {"cycles": 0, "safe": 0, "lies": 0, "unsafe_vs_truth": 0}
    mem_start: list[int] = []
    times: list[float] = []

    def check(cycle: int, pose: np.ndarray, result: Result, seen: OccupancyGrid) -> None:
        counts["cycles"] += 1
        if not mem_start:
            mem_start.append(memory())
        if result.safe:
            counts["safe"] += 1
            path = np.asarray(result.path)
            if brute_clearance(path, seen) < margin - 1e-9:
                counts["lies"] += 1
            if brute_clearance(path, truth) < margin - 1e-9:
                counts["unsafe_vs_truth"] += 1

    laps = 0
    per_lap: list[int] = []
    detail: list[dict[str, object]] = []
    t0 = time.perf_counter()
    while counts["cycles"] < args.cycles:
        # every setting not given is the scene's [drive] one, as for rvp drive
        rep = drive(scene, rate=args.rate, max_cycles=args.cycles - counts["cycles"],
                    on_cycle=check)
        times.extend(rep.plan_times)
        laps += 1
        ran = rep.cycles
        del rep  # measure without the lap's report alive
        per_lap.append(memory())
        row: dict[str, object] = {"lap": laps, "cycles": counts["cycles"],
                                  "rss_mib": round(rss_bytes() / 2**20, 2)}
        heap = heap_in_use()
        if heap is not None:
            row["heap_in_use_mib"] = round(heap / 2**20, 3)
        if args.tracemalloc:
            row["traced_mib"] = round(tracemalloc.get_traced_memory()[0] / 2**20, 3)
        if args.trim and trim():
            row["rss_trimmed_mib"] = round(rss_bytes() / 2**20, 2)
        row.update(live_objects())
        detail.append(row)
        print(json.dumps(row), file=sys.stderr, flush=True)
        if ran == 0:
            break
    wall = time.perf_counter() - t0
    mem_end = per_lap[-1] if per_lap else memory()  # before any --trim of the last lap
    t = np.asarray(times)
    start = mem_start[0] if mem_start else 0
    warm = per_lap[0] if len(per_lap) > 1 and per_lap[0] else None
    report = {
        "scene": scene.name,
        "cycles": counts["cycles"],
        "laps": laps,
        "wall_s": wall,
        "memory": "tracemalloc" if args.tracemalloc else "rss",
        "memory_start_mib": start / 2**20,
        "memory_end_mib": mem_end / 2**20,
        "memory_growth": (mem_end - start) / start if start else None,
        "memory_flat_within_10pct": bool(start and mem_end <= 1.1 * start),
        "memory_after_each_lap_mib": [round(m / 2**20, 2) for m in per_lap],
        "memory_growth_after_first_lap": (mem_end - warm) / warm if warm else None,
        "memory_flat_within_10pct_after_first_lap": bool(warm and mem_end <= 1.1 * warm)
        if warm else None,
        "laps_detail": detail,
        "safe_results": counts["safe"],
        "lies": counts["lies"],
        "safe_but_closer_than_margin_to_true_map": counts["unsafe_vs_truth"],
        "cycle_ms": {"median": float(np.median(t)) * 1e3, "p99": float(np.percentile(t, 99)) * 1e3,
                     "max": float(t.max()) * 1e3},
    }
    text = json.dumps(report, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")
    return 0 if counts["lies"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
