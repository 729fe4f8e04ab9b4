"""Make ``tests/data/aces_small/`` (a ROS 2 bag) from ``tests/data/aces_small.log`` (CARMEN).

An interim stand-in for ``rvp convert aces_small.log aces_small`` until the CARMEN reader
(``rvp_pymunk.io.carmen``) is on this branch: it parses only what this excerpt holds
(``PARAM``, ``ODOM``, ``FLASER`` with an even beam count), by the conventions of the data's
README (beam ``k`` of ``n`` at ``theta - pi/2 + k pi / n``; ranges >= 40 m or <= 0.05 m no
return), and writes the bag with :func:`rvp_pymunk.io.rosbag.write_bag`.
``tests/test_rosbag.py::test_convert_matches_the_shipped_bag`` checks the real reader
against it once that exists.

Run from the repository root: ``python tests/data/make_aces_small.py [--overwrite]``.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from rvp_pymunk.io.laser import LaserLog, Scan, canonical_yaw
from rvp_pymunk.io.rosbag import write_bag

HERE = Path(__file__).resolve().parent


def read_excerpt(path: Path) -> LaserLog:
    scans: list[Scan] = []
    odom: list[list[float]] = []
    params: dict[str, str] = {}
    skipped: dict[str, int] = {}
    for line in path.read_text().splitlines():
        f = line.split()
        if not f or f[0].startswith("#"):
            continue
        if f[0] == "PARAM":
            params[f[1]] = f[2]
        elif f[0] == "ODOM":
            odom.append([float(f[7]), float(f[1]), float(f[2]), canonical_yaw(float(f[3]))])
        elif f[0] == "FLASER":
            n = int(f[1])
            assert n % 2 == 0, "odd beam counts are not in this excerpt"
            r = np.array(f[2 : 2 + n], dtype=np.float32).astype(np.float64)
            x, y, th = (float(v) for v in f[2 + n : 5 + n])
            stamp = float(f[8 + n])
            scans.append(Scan(index=len(scans), stamp=stamp, pose=np.array([x, y, canonical_yaw(th)]),
                              angle_min=float(np.float32(-math.pi / 2)),
                              angle_increment=float(np.float32(math.pi / n)), ranges=r,
                              range_min=float(np.float32(0.05)), range_max=float(np.float32(40.0)),
                              kind="FLASER"))
        else:
            skipped[f[0]] = skipped.get(f[0], 0) + 1
    return LaserLog(source=path.name, scans=tuple(scans), odometry=np.array(odom).reshape(-1, 4),
                    params=params, skipped=skipped)


if __name__ == "__main__":
    out = write_bag(HERE / "aces_small", read_excerpt(HERE / "aces_small.log"),
                    overwrite="--overwrite" in sys.argv[1:])
    print(f"wrote {out.relative_to(Path.cwd()) if out.is_relative_to(Path.cwd()) else out.name}")
