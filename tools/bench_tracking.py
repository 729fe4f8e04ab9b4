"""What the drive's tracker catches and what it mistakes: the figures the docs quote.

    python tools/bench_tracking.py [--part range,noise,worlds] [--worlds 300]

``range``: a walker (r = 0.3 m) crossing in front of a standing 360-beam laser at 10 Hz, at
2-8 m and 0.5-1.5 m/s, in an empty world: in how many of its 11 scans after the first it is
a moving track. ``noise``: three new boxes beside a corridor that the stale map does not
have, passed at 1 m/s by a 360-beam laser with Gaussian range noise sigma = 0-3 cm, 10 seeds
x 160 scans: in how many scans a static box is predicted to move, at the default
``free_tol`` (0.05 m) and at ``max(0.05, 4 sigma)``. ``worlds``: random static worlds of
boxes (lasers of 30-720 beams over 90-360 degrees, noise 0-2 cm, on curves, straight or
turning in place, 30 scans each; ``free_tol = max(0.05, 4 sigma)``): in how many anything is
ever predicted to move. Deterministic (seeded); no timing.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from rvp_pymunk import OccupancyGrid
from rvp_pymunk.io.moving import MovingCircle
from rvp_pymunk.online.lidar import LaserModel
from rvp_pymunk.online.tracking import Tracker


def detection_range() -> None:
    world = OccupancyGrid(np.zeros((200, 200)), 0.1)
    laser = LaserModel(beams=360, max_range=12.0)
    pose = np.array([2.0, 10.0, 0.0])
    speeds = (0.5, 1.0, 1.5)
    print("| crossing at | " + " | ".join(f"{v} m/s" for v in speeds) + " |")
    print("|---|" + "---|" * len(speeds))
    for dist in (2.0, 3.0, 4.0, 5.0, 6.0, 8.0):
        row = []
        for speed in speeds:
            tr = Tracker(world)
            w = MovingCircle(0.3, start=[pose[0] + dist, pose[1] - 0.6], velocity=[0.0, speed])
            moving = 0
            for k in range(12):
                t = 0.1 * k
                tr.update(laser.scan(world, pose, [w], t=t, index=k), t)
                moving += any(x.moving for x in tr.tracks)
            row.append(f"{moving}/11")
        print(f"| {dist:g} m | " + " | ".join(row) + " |")


def phantoms_under_noise() -> None:
    v = np.zeros((80, 200))
    v[10:20, 40:50] = v[55:70, 90:96] = v[15:22, 140:160] = 1.0
    world, prior = OccupancyGrid(v, 0.1), OccupancyGrid(np.zeros((80, 200)), 0.1)
    print("| range noise sigma | free_tol 0.05 m | free_tol max(0.05, 4 sigma) |")
    print("|---|---|---|")
    for noise in (0.0, 0.01, 0.02, 0.03):
        counts = []
        for tol in (0.05, max(0.05, 4.0 * noise)):
            n = 0
            for seed in range(10):
                laser = LaserModel(beams=360, max_range=8.0, noise=noise, seed=seed)
                tr = Tracker(prior, free_tol=tol)
                for k in range(160):  # 1 m/s along y = 4 m, 10 Hz
                    t = 0.1 * k
                    n += len(tr.update(laser.scan(world, (1.0 + 0.1 * k, 4.0, 0.0), t=t,
                                                  index=k), t)) > 0
            counts.append(f"{n} of 1,600 scans")
        print(f"| {noise * 100:g} cm | " + " | ".join(counts) + " |")


def static_worlds(n: int) -> None:
    bad = []
    for seed in range(n):
        rng = np.random.default_rng(seed)
        v = np.zeros((80, 120))
        for _ in range(int(rng.integers(2, 9))):
            i, j = int(rng.integers(0, 70)), int(rng.integers(0, 110))
            v[i:i + int(rng.integers(1, 10)), j:j + int(rng.integers(1, 10))] = 1.0
        world = OccupancyGrid(v, 0.1)
        beams = int(rng.choice([30, 60, 90, 180, 360, 720]))
        fov = math.radians(float(rng.choice([90, 180, 270, 360])))
        noise = float(rng.choice([0.0, 0.0, 0.005, 0.02]))
        laser = LaserModel(beams=beams, fov=fov, max_range=float(rng.choice([5.0, 8.0])),
                           range_min=0.05, noise=noise, seed=seed)
        tr = Tracker(OccupancyGrid(np.zeros((80, 120)), 0.1), free_tol=max(0.05, 4.0 * noise))
        mode = str(rng.choice(["curve", "spin", "straight"]))
        speed, turn = float(rng.uniform(0.3, 2.0)), float(rng.uniform(-0.8, 0.8))
        if mode == "spin":
            speed, turn = 0.0, float(rng.choice([-1, 1]) * rng.uniform(0.5, 3.0))
        if mode == "straight":
            turn = 0.0
        x, y = float(rng.uniform(0.5, 11.5)), float(rng.uniform(0.5, 7.5))
        th = float(rng.uniform(-math.pi, math.pi))
        for k in range(30):
            if world.clearance(np.array([[x, y]]))[0] < 0.4 or not (0 < x < 12 and 0 < y < 8):
                break
            t = 0.1 * k
            if len(tr.update(laser.scan(world, (x, y, th), t=t, index=k), t)):
                bad.append((seed, beams, round(math.degrees(fov)), noise, mode))
                break
            th = math.remainder(th + turn * 0.1, 2.0 * math.pi)
            x, y = x + speed * 0.1 * math.cos(th), y + speed * 0.1 * math.sin(th)
    print(f"random static worlds with anything predicted to move: {len(bad)} of {n}")
    for b in bad:
        print("  seed, beams, fov, noise, motion:", b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", default="range,noise,worlds",
                    help="comma-separated: range, noise, worlds (default all)")
    ap.add_argument("--worlds", type=int, default=300, help="random static worlds (default 300)")
    a = ap.parse_args()
    parts = [p.strip() for p in a.part.split(",") if p.strip()]
    unknown = sorted(set(parts) - {"range", "noise", "worlds"})
    if unknown:
        ap.error(f"--part: unknown {unknown}; choose from range, noise, worlds")
    if a.worlds < 1:
        ap.error(f"--worlds: must be >= 1, got {a.worlds}")
    if "range" in parts:
        detection_range()
    if "noise" in parts:
        phantoms_under_noise()
    if "worlds" in parts:
        static_worlds(a.worlds)


if __name__ == "__main__":
    main()
