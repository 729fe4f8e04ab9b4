"""The messages of a ROS bag as :mod:`rvp_pymunk.io.rosbag` reads and writes them: the message
types and our own topic names, times, poses, and the one-line error naming the file."""

from __future__ import annotations

import math
import os
from typing import Any

from ..errors import InputError

PathArg = str | os.PathLike[str]

SCAN = "sensor_msgs/msg/LaserScan"
ODOM = "nav_msgs/msg/Odometry"
TF = "tf2_msgs/msg/TFMessage"
GRID = "nav_msgs/msg/OccupancyGrid"
PATH = "nav_msgs/msg/Path"
POSE2D = "geometry_msgs/msg/Pose2D"
FLOAT64 = "std_msgs/msg/Float64"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
STRING = "std_msgs/msg/String"
#: The message types :func:`read_bag` understands; topics of any other type are skipped.
KNOWN_TYPES = frozenset({SCAN, ODOM, TF, GRID, PATH, POSE2D, FLOAT64, FLOAT64_ARRAY, STRING})

# Our own topics: the exact float64 pose and stamp of every scan, the raw odometry, metadata.
POSE_TOPIC = "/rvp/pose"
STAMP_TOPIC = "/rvp/stamp"
RAW_ODOM_TOPIC = "/rvp/odometry"
META_TOPIC = "/rvp/meta"
STALE_PLAN_TOPIC = "/rvp/stale_plan"
LOCAL_PATH_TOPIC = "/rvp/local_path"
_NS = 1_000_000_000
_MAX_SEC = 2**31 - 1  # builtin_interfaces/Time.sec is an int32


def _fail(source: PathArg, what: str) -> InputError:
    return InputError(f"{os.fspath(source)}: {what}")


def _why(exc: BaseException) -> str:
    """The reason of ``exc`` on one line, without the class name of rosbags' own errors."""
    text = " ".join(str(exc).split())
    if not text or not type(exc).__module__.startswith("rosbags"):
        text = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
    return text


# -- time ---------------------------------------------------------------------------------------
def _to_time(t: float) -> tuple[int, int]:
    """``(sec, nanosec)`` of ``t`` seconds, nanoseconds rounded to nearest (monotonic in t).

    >>> _to_time(1.5), _to_time(2.9999999999)
    ((1, 500000000), (3, 0))
    """
    sec = math.floor(t)
    nsec = round((t - sec) * 1e9)  # t - floor(t) is exact in binary floating point
    if nsec >= _NS:
        sec, nsec = sec + 1, nsec - _NS
    return int(sec), int(nsec)


def _seconds(sec: int, nanosec: int) -> float:
    return float(sec) + float(nanosec) * 1e-9


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * _NS + int(header.stamp.nanosec)


def _stamp_s(header: Any) -> float:
    return _seconds(int(header.stamp.sec), int(header.stamp.nanosec))


def _pose7_of(p: Any) -> tuple[float, ...]:
    """``x, y, z, qx, qy, qz, qw`` of a ``geometry_msgs/Pose`` or ``Transform``, the quaternion
    normalised unless it is a unit one already (to 1e-9, kept as it is, bit for bit). A zero or
    non-finite quaternion is returned as it is: the callers refuse it, naming the topic."""
    pos = p.position if hasattr(p, "position") else p.translation
    q = p.orientation if hasattr(p, "orientation") else p.rotation
    qx, qy, qz, qw = float(q.x), float(q.y), float(q.z), float(q.w)
    n2 = qx * qx + qy * qy + qz * qz + qw * qw
    if math.isfinite(n2) and n2 > 0.0 and abs(n2 - 1.0) > 1e-9:
        n = math.sqrt(n2)
        qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
    return (float(pos.x), float(pos.y), float(pos.z), qx, qy, qz, qw)


def _bad_quaternion(p7: tuple[float, ...]) -> bool:
    """A pose of :func:`_pose7_of` with a quaternion that is no rotation (zero, NaN, inf)."""
    return not all(math.isfinite(v) for v in p7) or not any(p7[3:])
