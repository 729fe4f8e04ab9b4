"""Write a random cluttered scene file (trees, bushes, rocks, logs) from a seed.

    python tools/make_random_scene.py --seed 7 --out scenes/random_clutter.toml
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    t = np.linspace(0, 1, 9)
    ys = 10 + 3.5 * np.sin(2 * np.pi * (0.8 * t + rng.uniform()))
    pts = np.column_stack((2 + 36 * t, ys))
    lines = [
        'name = "random cluttered scenario"',
        f'description = "Trees, bushes, rocks and logs around a curved path (tools/make_random_scene.py --seed {a.seed})."',
        "",
        "[environment]",
        'kind = "shapes"',
        "extent = [0.0, 40.0, 0.0, 20.0]",
        "resolution = 0.2",
    ]
    for k in range(22):
        on_path = k < 8
        c = pts[rng.integers(1, 8)] + rng.normal(0, 1.0, 2) if on_path else rng.uniform([0, 0], [40, 20])
        if np.hypot(*(c - pts[0])) < 2.0 or np.hypot(*(c - pts[-1])) < 2.0:
            continue
        kind = rng.choice(["tree", "bush", "rock", "log"])
        lines += ["", "[[environment.shapes]]"]
        if kind == "tree":
            lines += ['type = "circle"', f"center = [{c[0]:.2f}, {c[1]:.2f}]", f"radius = {rng.uniform(0.2, 0.6):.2f}"]
        elif kind == "bush":
            lines += ['type = "blob"', f"center = [{c[0]:.2f}, {c[1]:.2f}]", f"radius = {rng.uniform(0.6, 1.4):.2f}",
                      f"lobes = {rng.integers(4, 8)}", "roughness = 0.3", f"seed = {rng.integers(1000)}",
                      f"weight = {rng.uniform(0.3, 1.0):.2f}"]
        elif kind == "rock":
            n = rng.integers(5, 8)
            ang = np.sort(rng.uniform(0, 2 * np.pi, n))
            r = rng.uniform(0.5, 1.2, n)
            vs = ", ".join(f"[{c[0] + ri * np.cos(q):.2f}, {c[1] + ri * np.sin(q):.2f}]" for ri, q in zip(r, ang, strict=True))
            lines += ['type = "polygon"', f"vertices = [{vs}]"]
        else:
            lines += ['type = "box"', f"center = [{c[0]:.2f}, {c[1]:.2f}]",
                      f"size = [{rng.uniform(2.0, 4.0):.2f}, {rng.uniform(0.3, 0.5):.2f}]",
                      f"angle = {rng.uniform(0, np.pi):.3f}"]
    lines += ["", "[path]", "points = [" + ", ".join(f"[{x:.2f}, {y:.2f}]" for x, y in pts) + "]",
              "", "[params]", "safety_margin = 0.3", f"seed = {a.seed}", ""]
    a.out.write_text("\n".join(lines))


if __name__ == "__main__":
    main()
