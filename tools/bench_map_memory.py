"""Peak memory of reading a map image, against the grid it gives.

    python tools/bench_map_memory.py [--size 1500x2000] [--modes L,RGB,RGBA]

Writes a random image of each Pillow mode to a temporary folder, reads it with
``rvp_pymunk.io.image.read_image`` under ``tracemalloc`` (numpy's allocations are traced,
Pillow's own pixel buffers are not) and reports the peak bytes per cell and the ratio to the
yardstick measured in the same run: the 8 bytes per cell of the float64 grid that stays.
"""

from __future__ import annotations

import argparse
import tempfile
import tracemalloc
from pathlib import Path

import numpy as np
from PIL import Image

from rvp_pymunk.io.image import read_image

CHANNELS = {"L": 0, "RGB": 3, "RGBA": 4, "LA": 2}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="1500x2000", help="H x W of the image (default 1500x2000)")
    ap.add_argument("--modes", default="L,RGB,RGBA",
                    help="Pillow modes among L, LA, RGB, RGBA (default L,RGB,RGBA)")
    a = ap.parse_args()
    try:
        h, w = (int(v) for v in a.size.lower().split("x"))
        if h < 1 or w < 1:
            raise ValueError
    except ValueError:
        ap.error(f"--size: expected H x W, two integers >= 1, got {a.size!r}")
    bad = [m for m in a.modes.split(",") if m not in CHANNELS]
    if bad:
        ap.error(f"--modes: unknown {bad}; choose from {', '.join(CHANNELS)}")
    rng = np.random.default_rng(0)
    print("| mode | peak [B/cell] | kept [B/cell] | peak / grid |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for mode in a.modes.split(","):
            c = CHANNELS[mode]
            shape = (h, w) if c == 0 else (h, w, c)
            f = Path(tmp) / f"{mode}.png"
            Image.fromarray(rng.integers(0, 256, shape, dtype=np.uint8), mode).save(f)
            tracemalloc.start()
            g = read_image(f, resolution=0.05)
            kept, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
            grid = g.values.nbytes
            print(f"| {mode} | {peak / (h * w):.1f} | {kept / (h * w):.1f} | {peak / grid:.2f} |")


if __name__ == "__main__":
    main()
