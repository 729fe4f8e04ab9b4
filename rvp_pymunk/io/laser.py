"""Laser scans and logs in memory, whatever file they came from (CARMEN logs, ROS bags).

A :class:`Scan` is one planar laser message with the laser's pose in the world frame; a
:class:`LaserLog` is the scans of one recording in order, with the odometry and the
parameters the file carried. Every reader of the package returns these, every writer takes
them, so a log converted to a bag and read back is the same ``LaserLog``.

Beam ``k`` points at ``pose[2] + angles[k]`` (radians, counter-clockwise, the laser frame's
x axis forward). A range that is NaN, infinite, ``< range_min`` or ``>= range_max`` is no
return (``sensor_msgs/LaserScan`` convention).

Examples
--------
>>> import numpy as np
>>> s = Scan(index=0, stamp=0.0, pose=np.array([1.0, 2.0, np.pi / 2]),
...          angles=np.array([0.0, np.pi / 2]), ranges=np.array([2.0, np.inf]),
...          range_min=0.05, range_max=40.0)
>>> np.round(s.points(), 9).tolist()
[[1.0, 4.0]]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["LaserLog", "Scan"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Scan:
    """One planar laser scan and the laser's pose when it was taken."""

    index: int
    """0-based position among the log's laser messages."""
    stamp: float
    """Time of the scan, seconds (the log's clock)."""
    pose: FloatArray
    """``(3,)``: laser ``x, y`` [m] and heading ``theta`` [rad] in the world frame."""
    angles: FloatArray
    """``(n,)``: beam angles in the laser frame [rad]."""
    ranges: FloatArray
    """``(n,)``: measured ranges [m]; NaN or inf is no return."""
    range_min: float = 0.0
    """Ranges below are no return [m]."""
    range_max: float = float("inf")
    """Ranges at or above are no return [m]."""
    kind: str = "FLASER"
    """The message it came from (``FLASER``, ``RLASER``, ``ROBOTLASER1``, ``LaserScan``, ...)."""

    def valid(self, max_range: float | None = None, min_range: float | None = None) -> NDArray[np.bool_]:
        """Mask of the beams that returned, within ``[min_range, max_range)`` if given."""
        lo = self.range_min if min_range is None else max(self.range_min, min_range)
        hi = self.range_max if max_range is None else min(self.range_max, max_range)
        r = self.ranges
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r >= lo) & (r < hi) & (r > 0)

    def points(self, max_range: float | None = None, min_range: float | None = None) -> FloatArray:
        """The returns in the world frame, ``(k, 2)`` float64, in beam order."""
        ok = self.valid(max_range, min_range)
        a = self.pose[2] + self.angles[ok]
        r = self.ranges[ok]
        return np.column_stack([self.pose[0] + r * np.cos(a), self.pose[1] + r * np.sin(a)])


@dataclass(frozen=True, eq=False)
class LaserLog:
    """The laser scans of one recording, in order, with what else the file carried."""

    source: str
    """Where it was read from (a file name), for messages."""
    scans: tuple[Scan, ...]
    """The laser messages, in file order."""
    odometry: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))
    """``(k, 4)``: ``stamp, x, y, theta`` of the odometry messages (raw, uncorrected)."""
    params: dict[str, str] = field(default_factory=dict)
    """``PARAM`` lines (CARMEN) or other key/value metadata."""
    skipped: dict[str, int] = field(default_factory=dict)
    """Message types not understood, with how many of each were skipped."""

    def __len__(self) -> int:
        return len(self.scans)

    @property
    def trajectory(self) -> FloatArray:
        """``(N, 3)``: the laser pose of every scan."""
        if not self.scans:
            return np.zeros((0, 3))
        return np.array([s.pose for s in self.scans], dtype=np.float64)
