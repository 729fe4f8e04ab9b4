"""CPU time of two versions of the planner, scenario by scenario, interleaved.

    python tools/ab_time.py --base DIR_A --new DIR_B [--n 30] [--seed 2026] [--map-size M]
        [--path-length L] [--clutter LO,HI] [--resolution R] [--kinds tree,bush]

``DIR_A`` and ``DIR_B`` are two checkouts of the project (``git worktree add DIR_A COMMIT``).
Each runs in its own worker process (its ``rvp_pymunk`` first on ``sys.path``); the driver
sends both the same scenario of ``rvp_pymunk.bench.dataset`` in turn, alternating which goes
first, so that the machine's drift (up to 1.6 times within an hour on this project's shared
machine) falls on both alike. Each worker reports the plan's CPU time (``process_time``) and
a hash of its path; the driver prints both medians and p99s, the median of the per-scenario
ratio new / base, and how many paths differ. The first plan of each worker (imports, caches)
is run once before timing.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

WORKER = r"""
import hashlib, json, sys, time
import numpy as np
import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
cfg = dataset.ScenarioConfig(**json.loads(sys.argv[1]))
seed = int(sys.argv[2])
print(json.dumps(rvp.__file__), flush=True)  # which checkout this worker runs
for line in sys.stdin:
    s = dataset.scenario(int(line), seed, cfg)
    t = time.process_time()
    r = rvp.plan(s.global_path, s.grid, rvp.Params(safety_margin=s.safety_margin, seed=s.seed))
    cpu = time.process_time() - t
    h = hashlib.sha256(np.ascontiguousarray(r.path).tobytes()).hexdigest()
    print(json.dumps([cpu, h, r.status.value]), flush=True)
"""


def summary(tb: np.ndarray, tn: np.ndarray) -> dict[str, float]:
    """Medians and p99s (linear interpolation) of the base's and the new version's CPU times
    [s], scenario by scenario, and the median of the per-scenario ratio new / base (not the
    ratio of the medians: each scenario is its own yardstick)."""
    tb, tn = np.asarray(tb, dtype=np.float64), np.asarray(tn, dtype=np.float64)
    if tb.shape != tn.shape or not len(tb):
        raise ValueError("summary: one time of each version per scenario, at least one")
    return {"base_median": float(np.median(tb)), "base_p99": float(np.percentile(tb, 99)),
            "new_median": float(np.median(tn)), "new_p99": float(np.percentile(tn, 99)),
            "ratio_median": float(np.median(tn / np.maximum(tb, 1e-12)))}


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--base", required=True, type=Path)
    ap.add_argument("--new", required=True, type=Path)
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--map-size", type=float)
    ap.add_argument("--path-length", type=float)
    ap.add_argument("--clutter")
    ap.add_argument("--resolution", type=float)
    ap.add_argument("--kinds")
    a = ap.parse_args()
    cfg: dict[str, object] = {}
    if a.map_size is not None:
        cfg["map_size"] = [a.map_size, a.map_size]
    if a.path_length is not None:
        cfg["path_length"] = [a.path_length, a.path_length]
    if a.clutter is not None:
        cfg["clutter"] = [int(x) for x in a.clutter.split(",")]
    if a.resolution is not None:
        cfg["resolution"] = a.resolution
    if a.kinds is not None:
        cfg["kinds"] = [k for k in a.kinds.split(",") if k]
    procs = {}
    for name, d in (("base", a.base), ("new", a.new)):
        if not (d / "rvp_pymunk").is_dir():
            ap.error(f"--{name}: {d} holds no rvp_pymunk package")
        env = {**os.environ, "PYTHONPATH": str(d.resolve())}
        procs[name] = subprocess.Popen(
            [sys.executable, "-c", WORKER, json.dumps(cfg), str(a.seed)], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, text=True, env=env, cwd=str(d.resolve()))

    for name, d in (("base", a.base), ("new", a.new)):
        stdout = procs[name].stdout
        assert stdout is not None
        line = stdout.readline()
        where = Path(json.loads(line)).resolve() if line else None
        if where is None or not where.is_relative_to(d.resolve()):
            for p in procs.values():
                p.kill()
            ap.error(f"--{name}: its worker imported rvp_pymunk from {where}, not from {d}")

    def ask(name: str, i: int) -> list[object]:
        p = procs[name]
        assert p.stdin is not None and p.stdout is not None
        p.stdin.write(f"{i}\n")
        p.stdin.flush()
        out: list[object] = json.loads(p.stdout.readline())
        return out

    for name in procs:  # warm-up: imports and caches
        ask(name, 0)
    rows: dict[str, list[list[object]]] = {"base": [], "new": []}
    for i in range(a.n):
        for name in (("base", "new") if i % 2 == 0 else ("new", "base")):
            rows[name].append(ask(name, i))
    for p in procs.values():
        assert p.stdin is not None
        p.stdin.close()
        p.wait()
    tb = np.array([float(r[0]) for r in rows["base"]])  # type: ignore[arg-type]
    tn = np.array([float(r[0]) for r in rows["new"]])  # type: ignore[arg-type]
    differ = sum(x[1] != y[1] for x, y in zip(rows["base"], rows["new"], strict=True))
    st = summary(tb, tn)
    print(f"{a.n} scenarios (seed {a.seed}, config {json.dumps(cfg)}), CPU seconds per plan")
    print(f"base: median {st['base_median']:.3f}  p99 {st['base_p99']:.3f}")
    print(f"new:  median {st['new_median']:.3f}  p99 {st['new_p99']:.3f}")
    print(f"new / base, per scenario: median {st['ratio_median']:.3f}")
    print(f"paths that differ: {differ} of {a.n}")


if __name__ == "__main__":
    main()
