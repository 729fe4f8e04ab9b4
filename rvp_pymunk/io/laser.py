"""Laser scans and logs in memory, whatever file they came from (CARMEN logs, ROS bags).

A :class:`Scan` is one planar laser message with the laser's pose in the world frame; a
:class:`LaserLog` is the scans of one recording in order, with the odometry and the
parameters the file carried. Every reader of the package returns these, every writer takes
them, so a log converted to a bag and read back is the same ``LaserLog``.

Beam ``k`` points at ``pose[2] + angle_min + k * angle_increment`` (radians,
counter-clockwise, the laser frame's x axis forward). A range that is NaN, infinite,
``< range_min`` or ``>= range_max`` is no return (``sensor_msgs/LaserScan`` convention).

Precision, so that a log converted to a bag reads back bit for bit: readers store the ranges,
``angle_min``, ``angle_increment``, ``range_min`` and ``range_max`` at float32 precision (that of
``sensor_msgs/LaserScan``; laser ranges are centimetres anyway) and the heading as
:func:`canonical_yaw` of the recorded one (wrapped to (-pi, pi], rounded to 1e-9 rad).

Examples
--------
>>> import numpy as np
>>> s = Scan(index=0, stamp=0.0, pose=np.array([1.0, 2.0, np.pi / 2]),
...          angle_min=0.0, angle_increment=np.pi / 2, ranges=np.array([2.0, np.inf]),
...          range_min=0.05, range_max=40.0)
>>> np.round(s.points(), 9).tolist()
[[1.0, 4.0]]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .._shared.types import BoolArray, FloatArray

__all__ = ["MAX_BEAMS", "NO_ECHO_BAND", "NO_ECHO_BEAMS", "NO_ECHO_CONTEXT", "NO_ECHO_KINDS", "NO_ECHO_MIN",
           "NO_ECHO_SPIKE", "NO_ECHO_SPREAD", "LaserLog", "NoEcho", "Scan", "canonical_yaw",
           "quaternion_to_yaw", "scan_fault", "suspect_no_echo", "yaw_to_quaternion"]

MAX_BEAMS = 100_000
"""The most beams of a simulated scan (``LaserModel``, ``rvp drive --beams``, ``[drive].beams``):
a real planar laser has at most a few thousand per scan, and each beam costs memory in every
cycle, so a mistyped count fails at once instead of exhausting the machine."""
NO_ECHO_KINDS = ("FLASER", "RLASER", "ROBOTLASER1", "ROBOTLASER2")
"""The scans :func:`suspect_no_echo` judges (:attr:`Scan.kind`): CARMEN's laser messages
(also in a bag that ``rvp convert`` made, which keeps them)."""
NO_ECHO_MIN = 10
"""A no-echo code is a value written at least this many times."""
NO_ECHO_BEAMS = 0.05
"""...by at least this share of the beams (and 5): nothing echoes in many directions (the
shipped logs: 58-100 % of their beams), while a geometry that repeats from scan to scan (a
long corridor's grazing beams) gives one value in the same few."""
NO_ECHO_SPREAD = 1.0
"""[m] ...in scans whose poses span at least this (the diagonal of their bounding box): a
code stays the same as the robot moves, the range of a wall does not (a robot standing still
before a far wall repeats its ranges exactly)."""
NO_ECHO_BAND = 0.1
"""[m] Repeated values within this below the code are reported with it (Örebro writes four
values within 8 mm)."""
NO_ECHO_SPIKE = 5
"""A code is written at least this many times as often as any value from
:data:`NO_ECHO_CONTEXT` to :data:`NO_ECHO_BAND` below it: a spike, where the far tail of
real, quantised ranges thins out smoothly."""
NO_ECHO_CONTEXT = 1.0
"""[m] See :data:`NO_ECHO_SPIKE`."""


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw`` about the z axis."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The heading of a quaternion (rotation about z; roll and pitch ignored), in (-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def canonical_yaw(yaw: float) -> float:
    """``yaw`` wrapped to (-pi, pi] and rounded to 1e-9 rad, so that a heading written as a
    quaternion and read back through ``canonical_yaw(quaternion_to_yaw(q))`` gives the same
    bits (the quaternion round trip moves a heading by a few ulps, far less than 1e-9 rad).

    >>> y = canonical_yaw(2.5 + 4 * math.pi)
    >>> y, y == canonical_yaw(quaternion_to_yaw(*yaw_to_quaternion(y)))
    (2.5, True)
    """
    c = round(math.atan2(math.sin(yaw), math.cos(yaw)), 9)
    if c > math.pi:
        c = round(c - 2.0 * math.pi, 9)
    elif c <= -math.pi:
        c = round(c + 2.0 * math.pi, 9)
    return c


def scan_fault(angle_min: float, angle_increment: float, range_min: float, range_max: float,
               beams: int) -> str | None:
    """Why a scan of ``beams`` beams with these angles and range limits cannot be read, or None.

    A return is a range ``r`` with ``range_min <= r < range_max`` and ``r > 0``
    (:meth:`Scan.valid`): limits that leave no such ``r`` (``range_max`` 0 or NaN, ``range_min``
    NaN or not below ``range_max``) would drop every beam, angles that are not finite would
    put every return nowhere, and an ``angle_increment`` of 0 would put all beams in one
    direction. A scan of no beams is no scan at all (a driver's empty message): planned
    against, it would be a world with nothing in it.

    >>> scan_fault(-1.5, 0.01, 0.1, 30.0, 300) is None
    True
    >>> scan_fault(-1.5, 0.01, 0.1, 0.0, 300)
    'range_min 0.1 and range_max 0 leave no range a return (one needs range_min <= r < range_max, r > 0)'
    >>> scan_fault(float("nan"), 0.01, 0.1, 30.0, 300)
    'angle_min nan is not a finite angle'
    >>> scan_fault(-1.5, 0.0, 0.1, 30.0, 300)
    'angle_increment 0 puts all 300 beams in one direction'
    """
    if beams < 1:
        return "no ranges"
    for name, v in (("angle_min", angle_min), ("angle_increment", angle_increment)):
        if not math.isfinite(v):
            return f"{name} {v:g} is not a finite angle"
    if angle_increment == 0 and beams > 1:
        return f"angle_increment 0 puts all {beams} beams in one direction"
    if not (range_min < range_max and range_max > 0):
        return (f"range_min {range_min:g} and range_max {range_max:g} leave no range a return "
                "(one needs range_min <= r < range_max, r > 0)")
    return None


@dataclass(frozen=True, eq=False)
class Scan:
    """One planar laser scan and the laser's pose when it was taken."""

    index: int
    """0-based position among the log's laser messages."""
    stamp: float
    """Time of the scan, seconds (the log's clock)."""
    pose: FloatArray
    """``(3,)``: laser ``x, y`` [m] and heading ``theta`` [rad] in the world frame."""
    angle_min: float
    """Angle of beam 0 in the laser frame [rad]."""
    angle_increment: float
    """Angle between neighbouring beams [rad]."""
    ranges: FloatArray
    """``(n,)``: measured ranges [m]; NaN or inf is no return."""
    range_min: float = 0.0
    """Ranges below are no return [m]."""
    range_max: float = float("inf")
    """Ranges at or above are no return [m]."""
    kind: str = "FLASER"
    """The message it came from (``FLASER``, ``RLASER``, ``ROBOTLASER1``, ``LaserScan``, ...)."""
    frame_id: str = ""
    """The laser's tf frame, where the file names one (a ROS bag's: the frame that placed the
    scan), so that the scans of two lasers on one topic keep a frame each in a bag written of
    them; empty for a CARMEN log, whose laser :attr:`kind` tells (``laser``, ``rear_laser``)."""

    @property
    def angles(self) -> FloatArray:
        """``(n,)``: beam angles in the laser frame [rad], ``angle_min + k * angle_increment``."""
        k = np.arange(len(self.ranges), dtype=np.float64)
        out: FloatArray = float(self.angle_min) + k * float(self.angle_increment)
        return out

    def valid(self, max_range: float | None = None, min_range: float | None = None) -> BoolArray:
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
    pose_source: str = ""
    """Where the poses came from, when the reader says (e.g. ``"odom:/odom"``,
    ``"tf:map->base_link->laser"``, ``"rvp"``, ``"carmen"``)."""

    def __len__(self) -> int:
        return len(self.scans)

    @property
    def trajectory(self) -> FloatArray:
        """``(N, 3)``: the laser pose of every scan."""
        if not self.scans:
            return np.zeros((0, 3))
        return np.array([s.pose for s in self.scans], dtype=np.float64)


#: CARMEN's messages of the second (rear) laser; ``FLASER`` and ``ROBOTLASER1`` are the first's.
REAR_KINDS = ("RLASER", "ROBOTLASER2")
#: The key of :attr:`LaserLog.skipped` counting the rear laser's scans :func:`one_laser` drops.
REAR_SKIPPED = "RLASER/ROBOTLASER2 (the rear laser, not replayed)"
#: The key of :attr:`LaserLog.skipped` counting the scans of a bag's other lasers (another
#: ``frame_id`` on the scan topic) :func:`one_laser` drops.
OTHER_SKIPPED = "LaserScan of another laser (frame_id, not replayed)"


def one_laser(log: LaserLog) -> LaserLog:
    """The log with the scans of one laser only: the first (front) one when it also holds a
    rear laser's (``RLASER``, ``ROBOTLASER2``); in a bag whose scans name several frames (two
    lasers on one topic), those of the frame with the most scans (of equals, the first
    seen). Each laser's poses are its own, so the two interleaved make a trajectory that
    zigzags between them. The scans dropped are counted in :attr:`LaserLog.skipped`
    (:data:`REAR_SKIPPED`, :data:`OTHER_SKIPPED`); the scans kept keep their
    :attr:`Scan.index`."""
    drop = [s.kind in REAR_KINDS for s in log.scans]
    key = REAR_SKIPPED
    if not any(drop) or all(drop):
        counts: dict[str, int] = {}
        for s in log.scans:
            counts[s.frame_id] = counts.get(s.frame_id, 0) + 1
        if len(counts) < 2:
            return log
        keep = max(counts, key=counts.__getitem__)  # the first seen of the most numerous
        drop = [s.frame_id != keep for s in log.scans]
        key = OTHER_SKIPPED
    skipped = dict(log.skipped)
    skipped[key] = skipped.get(key, 0) + sum(drop)
    return replace(log, scans=tuple(s for s, r in zip(log.scans, drop, strict=True) if not r),
                   skipped=skipped)


@dataclass(frozen=True)
class NoEcho:
    """Returns that may be a laser's no-echo value (:func:`suspect_no_echo`)."""

    low: float
    """The smallest of them [m]."""
    high: float
    """The largest of them: the repeated value they are anchored on [m]."""
    readings: int
    """How many there are."""
    share: float
    """Their share of all the log's returns."""

    @property
    def max_range(self) -> float:
        """A ``max_range`` that drops them (and no return farther than 1 cm below them):
        ``low`` rounded down to the centimetre."""
        return math.floor(self.low * 100.0 - 1e-9) / 100.0


def suspect_no_echo(log: LaserLog, max_range: float | None = None) -> NoEcho | None:
    """The returns of ``log`` (those under ``max_range``) that may be a laser's no-echo
    value, or None.

    Many lasers write a fixed value near their limit when nothing echoes (CARMEN logs keep
    it: ``scenes/lidar/README.md``). Such a code is a value written again and again, bit for
    bit, by many beams, from wherever the robot is, with next to nothing beyond it. Suspect
    is the largest value written at least :data:`NO_ECHO_MIN` times by at least
    :data:`NO_ECHO_BEAMS` of the beams (and 5), in scans whose poses span at least
    :data:`NO_ECHO_SPREAD`, when fewer returns lie beyond it than it has readings (a stray
    far return does not hide it) and it is a spike (:data:`NO_ECHO_SPIKE`); reported with
    it are the other values within :data:`NO_ECHO_BAND` below it written more than once. Only the CARMEN laser
    messages (:data:`NO_ECHO_KINDS`) are judged, which do not say where the laser's range
    ends: a ``sensor_msgs/LaserScan`` states its ``range_max``, and a reading below it is a
    return by its contract.

    Nothing is dropped here: a return is a return until the caller lowers ``max_range``, so
    ``safe`` stays measured against every reading that is planned against.

    Examples
    --------
    >>> r = np.r_[np.full(5, 32.763), np.linspace(1.0, 20.0, 95)]
    >>> scans = tuple(Scan(index=k, stamp=float(k), pose=np.array([0.5 * k, 0.0, 0.0]),
    ...               angle_min=0.0, angle_increment=0.06, ranges=np.roll(r, k),
    ...               range_min=0.05, range_max=40.0) for k in range(4))
    >>> ne = suspect_no_echo(LaserLog("x", scans))
    >>> ne.readings, ne.max_range
    (20, 32.76)
    >>> suspect_no_echo(LaserLog("x", scans), max_range=32.7) is None
    True
    """
    judged = [s for s in log.scans if s.kind in NO_ECHO_KINDS and len(s.ranges)]
    masks = [s.valid(max_range) for s in judged]
    if not any(m.any() for m in masks):
        return None
    r = np.concatenate([s.ranges[m] for s, m in zip(judged, masks, strict=True)])
    values, counts = np.unique(r, return_counts=True)
    repeated = np.flatnonzero(counts >= NO_ECHO_MIN)
    if not len(repeated):
        return None
    top = int(repeated[-1])  # the largest value written NO_ECHO_MIN times or more
    code = float(values[top])
    if int(counts[top + 1:].sum()) >= int(counts[top]):
        return None  # many returns beyond it: a value inside the ranges, not at their end
    context = (values >= code - NO_ECHO_CONTEXT) & (values < code - NO_ECHO_BAND)
    if context.any() and counts[top] < NO_ECHO_SPIKE * int(counts[context].max()):
        return None  # no spike above its neighbours: the tail of the ranges, quantised
    beams: set[int] = set()
    poses = []
    for s, m in zip(judged, masks, strict=True):
        hit = np.flatnonzero(m & (s.ranges == code))
        if len(hit):
            beams.update(hit.tolist())
            poses.append(s.pose[:2])
    width = max(len(s.ranges) for s in judged)
    if len(beams) < max(5, NO_ECHO_BEAMS * width):
        return None  # the same few beams: a geometry that repeats (a corridor's grazing beams)
    span = np.ptp(np.array(poses), axis=0)
    if float(np.hypot(*span)) < NO_ECHO_SPREAD:
        return None  # from one place only: a robot standing still repeats a wall's range
    near = (values >= code - NO_ECHO_BAND) & (values <= code) & (counts >= 2)
    low = float(values[near].min())
    n = int(counts[near].sum())
    return NoEcho(low, code, n, n / len(r))
