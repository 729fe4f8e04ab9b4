"""CARMEN laser logs (``.log``, ``.log.gz``, ``.clf``): the scans, their poses and the odometry.

The CARMEN logger writes one message per line, ``NAME fields... timestamp host
logger_timestamp``. :func:`read_carmen` understands

``FLASER`` / ``RLASER`` (front and rear laser, the "old" format with the pose on the line)
    ``n r_0 ... r_{n-1} x y theta odom_x odom_y odom_theta timestamp host logger_timestamp``.
    ``x y theta`` is the (corrected) laser pose in the world frame. The message has no angles:
    beam ``k`` points at ``theta - pi/2 + k * pi / n`` for even ``n`` (180, 360 beams over 180
    degrees) and at ``theta - pi/2 + k * pi / (n - 1)`` for odd ``n`` (181, 361), the convention
    of the Radish/Freiburg logs shipped in ``scenes/lidar``.
``ROBOTLASER1`` / ``ROBOTLASER2``
    ``laser_type start_angle fov angular_resolution max_range accuracy remission_mode
    num_readings r_0 ... num_remissions m_0 ... laser_x laser_y laser_theta robot_x robot_y
    robot_theta tv rv forward_safety_dist side_safety_dist turn_axis timestamp host
    logger_timestamp`` (CARMEN's ``carmen_robot_laser_message``); beam ``k`` points at
    ``start_angle + k * angular_resolution`` from the laser pose.
``ODOM``
    ``x y theta tv rv accel timestamp host logger_timestamp``: kept in
    :attr:`~rvp_pymunk.io.laser.LaserLog.odometry` as ``stamp, x, y, theta``.
``PARAM``
    ``name value ...``: kept in :attr:`~rvp_pymunk.io.laser.LaserLog.params`.
``#`` comments and blank lines
    ignored (and a UTF-8 byte order mark at the start of the file).

Every other message (``RAWLASER1..4``, which have no pose, ``TRUEPOS``, ``SYNC``, ``NEFF``
of the scan matcher, ...) is skipped and counted in
:attr:`~rvp_pymunk.io.laser.LaserLog.skipped`.

No return: a range ``>= max_range`` (40 m by default, a keyword; the shipped logs' lasers write
a fixed value when nothing echoes, 50 m to 81.91 m, and 32.76 m in the Örebro log, see
``scenes/lidar/README.md``) or ``<= 0.05`` m. An infinite range, or one too large for float32,
is no return too (it is ``>= max_range``). ``range_min`` is stored as the smallest float32
above 0.05, so that :meth:`~rvp_pymunk.io.laser.Scan.valid`'s ``r >= range_min`` keeps exactly
the ranges ``> 0.05``. Ranges, angles and range limits are at
float32 precision and headings pass through :func:`~rvp_pymunk.io.laser.canonical_yaw`, as
:mod:`rvp_pymunk.io.laser` requires of every reader.

Bad input raises :class:`~rvp_pymunk.errors.InputError` naming the file and the 1-based line:
a truncated line, a beam count that does not match the ranges on the line, a non-numeric
field, a NaN range, a ``ROBOTLASER`` ``max_range`` not above 0.05 m (every beam would be no
return), a NaN or infinite timestamp (``1e400`` parses as infinite), a NaN or infinite pose
(laser, robot or odometry) or one with ``|x|`` or ``|y|`` above :data:`MAX_POSE_COORD`
(1e7 m), a corrupt or truncated gzip stream, a file larger than ``max_bytes`` uncompressed, or
a log with no laser message at all.
"""

from __future__ import annotations

import gzip
import io
import logging
import math
import os
import warnings
import zlib
from collections.abc import Iterator

import numpy as np

from ..errors import InputError
from .laser import LaserLog, Scan, canonical_yaw

__all__ = ["DEFAULT_MAX_RANGE", "MAX_BYTES", "MAX_POSE_COORD", "MIN_RANGE", "read_carmen"]

log = logging.getLogger(__name__)

DEFAULT_MAX_RANGE = 40.0
"""Ranges at or beyond are no return [m] (below the no-echo value of four of the five shipped
logs, 50 m to 81.91 m; the Örebro log's is 32.76 m, see ``scenes/lidar/README.md``)."""
MIN_RANGE = 0.05
"""Ranges at or below are no return [m]."""
MAX_BYTES = 1 << 30
"""Largest log read, uncompressed [bytes] (1 GiB)."""
MAX_BEAMS = 100_000
"""Largest beam count accepted on one line."""
MAX_POSE_COORD = 1e7
"""Largest ``|x|`` or ``|y|`` of a pose accepted [m] (10,000 km: any real map fits, and squares
and sums of coordinates stay far from float overflow). A pose's bound, not a grid's: the grid
made of the returns may reach to ``core.environment.MAX_COORD`` (1e9 m)."""


def __getattr__(name: str) -> float:
    """``MAX_COORD``, this module's name of :data:`MAX_POSE_COORD` in v0.2's first builds:
    deprecated (it was also the name of the grid-reach bound, 1e9 m)."""
    if name == "MAX_COORD":
        warnings.warn("rvp_pymunk.io.carmen.MAX_COORD is deprecated: use MAX_POSE_COORD",
                      DeprecationWarning, stacklevel=2)
        return MAX_POSE_COORD
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


_POSE_LASERS = ("FLASER", "RLASER")
_ROBOT_LASERS = ("ROBOTLASER1", "ROBOTLASER2")
_F32_MIN_RANGE = float(np.nextafter(np.float32(MIN_RANGE), np.float32(np.inf)))


def _f32(x: float) -> float:
    return float(np.float32(x))


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


class _Line:
    """One message line being parsed, for messages that name the file and the line."""

    def __init__(self, source: str, lineno: int, tokens: list[str]) -> None:
        self.source = source
        self.lineno = lineno
        self.tokens = tokens
        self.kind = tokens[0]

    def fail(self, what: str) -> InputError:
        return InputError(f"{self.source}:{self.lineno}: {self.kind}: {what}")

    def number(self, i: int, name: str) -> float:
        if i >= len(self.tokens):
            raise self.fail(f"truncated line: no {name} (field {i})")
        try:
            return float(self.tokens[i])
        except ValueError:
            raise self.fail(f"non-numeric {name} {self.tokens[i]!r} (field {i})") from None

    def count(self, i: int, name: str) -> int:
        v = self.number(i, name)
        if not (v.is_integer() and 0 <= v <= MAX_BEAMS):
            raise self.fail(f"{name} must be an integer in [0, {MAX_BEAMS}], got {self.tokens[i]!r}")
        return int(v)

    def numbers(self, start: int, n: int, name: str) -> np.ndarray:
        stop = start + n
        if stop > len(self.tokens):
            raise self.fail(f"truncated line: {name} needs fields {start}..{stop - 1}, "
                            f"the line has {len(self.tokens)} fields")
        try:
            return np.array(self.tokens[start:stop], dtype=np.float64)
        except ValueError:
            for k in range(start, stop):
                self.number(k, name)
            raise  # pragma: no cover - number() raised

    def pose(self, start: int, name: str) -> np.ndarray:
        p = self.numbers(start, 3, name)
        if not np.all(np.isfinite(p)):
            raise self.fail(f"NaN or infinite {name} {self.tokens[start:start + 3]}")
        if np.any(np.abs(p[:2]) > MAX_POSE_COORD):
            raise self.fail(f"{name} {self.tokens[start:start + 3]}: |x| or |y| above "
                            f"{MAX_POSE_COORD:g} m, not a position on a map")
        return p

    def stamp(self, i: int) -> float:
        t = self.number(i, "timestamp")
        if not math.isfinite(t):
            raise self.fail(f"NaN or infinite timestamp {self.tokens[i]!r} (field {i})")
        return t

    def ranges(self, raw: np.ndarray, start: int) -> np.ndarray:
        """``raw`` at float32 precision as float64; NaN is refused, anything too large for
        float32 becomes inf (no return)."""
        nan = np.flatnonzero(np.isnan(raw))
        if len(nan):
            k = int(nan[0])
            raise self.fail(f"NaN range {self.tokens[start + k]!r} at beam {k} (field {start + k})")
        with np.errstate(over="ignore"):
            return np.asarray(raw.astype(np.float32), dtype=np.float64)


def _flaser(line: _Line, index: int, max_range: float) -> Scan:
    """``FLASER n r_0..r_{n-1} x y theta odom_x odom_y odom_theta timestamp host logger_ts``."""
    n = line.count(1, "beam count n")
    if n < 2:
        raise line.fail(f"need at least 2 beams, got n={n}")
    rest = line.tokens[2:]
    # the host is the first non-numeric field after the numbers: n ranges, 6 pose, timestamp
    # (or, with none, a host named by a number: then the line must hold exactly the fields
    # n calls for); fields after the logger timestamp are ignored, as CARMEN's own reader does
    host = next((k for k, t in enumerate(rest) if not _is_number(t)), None)
    if host is None and len(rest) == n + 9:  # exactly: else a wrong n would pass unseen
        host = n + 7
    if host is None:
        raise line.fail(f"truncated line: {len(rest)} numbers after n={n} and no host field "
                        f"(expected {n} ranges, 6 pose values, timestamp, host, logger timestamp)")
    if host != n + 7 and len(rest) - host > 2:  # a word among the numbers, not the host
        raise line.fail(f"non-numeric field {rest[host]!r} (field {host + 2})")
    if host != n + 7:
        raise line.fail(f"wrong beam count: n={n} but the line has {host - 7} ranges "
                        f"before the 6 pose values and the timestamp")
    ranges = line.ranges(np.array(rest[:n], dtype=np.float64), 2)
    pose = line.pose(2 + n, "pose x y theta")
    line.pose(2 + n + 3, "odometry pose")
    stamp = line.stamp(2 + n + 6)
    inc = math.pi / n if n % 2 == 0 else math.pi / (n - 1)
    return Scan(index=index, stamp=stamp,
                pose=np.array([pose[0], pose[1], canonical_yaw(pose[2])]),
                angle_min=_f32(-math.pi / 2), angle_increment=_f32(inc), ranges=ranges,
                range_min=_F32_MIN_RANGE, range_max=_f32(max_range), kind=line.kind)


def _robotlaser(line: _Line, index: int, max_range: float) -> Scan:
    """``ROBOTLASER1 laser_type start_angle fov angular_resolution max_range accuracy
    remission_mode num_readings r... num_remissions m... laser_x laser_y laser_theta robot_x
    robot_y robot_theta tv rv forward_safety_dist side_safety_dist turn_axis timestamp host
    logger_timestamp``."""
    cfg = line.numbers(1, 7, "laser configuration")
    start, _fov, res, laser_max = (float(v) for v in cfg[1:5])
    if not (math.isfinite(start) and math.isfinite(res) and res > 0):
        raise line.fail(f"bad start_angle/angular_resolution {line.tokens[2]!r} {line.tokens[4]!r}")
    n = line.count(8, "num_readings")
    if n < 1:
        raise line.fail("no readings")
    raw = line.numbers(9, n, "ranges")
    m = line.count(9 + n, "num_remissions")
    after = 10 + n + m
    # laser pose (3), robot pose (3), tv rv forward side turn_axis (5), timestamp
    if len(line.tokens) < after + 12:
        raise line.fail(f"truncated line or wrong beam count: {len(line.tokens)} fields, expected "
                        f"{after + 14} for {n} readings and {m} remissions")
    host = next((k for k in range(9, len(line.tokens)) if not _is_number(line.tokens[k])), None)
    if host is not None and host != after + 12 and len(line.tokens) - host <= 2:
        raise line.fail(f"wrong beam count: {n} readings and {m} remissions put the host at field "
                        f"{after + 12}, the line has it at field {host}")
    line.numbers(10 + n, m, "remissions")
    pose = line.pose(after, "laser pose")
    line.pose(after + 3, "robot pose")
    line.numbers(after + 6, 5, "velocities and safety distances")
    stamp = line.stamp(after + 11)
    if len(line.tokens) > after + 14:
        raise line.fail(f"wrong beam count or extra fields: {len(line.tokens)} fields, expected "
                        f"{after + 14} for {n} readings and {m} remissions")
    hi = max_range if not (math.isfinite(laser_max) and laser_max > 0) else min(max_range, laser_max)
    if _f32(hi) <= _F32_MIN_RANGE:  # would drop every beam without a word
        raise line.fail(f"max_range {line.tokens[5]!r} is not above the {MIN_RANGE:g} m floor of "
                        "the returns: no reading could be one")
    ranges = line.ranges(raw, 9)
    return Scan(index=index, stamp=stamp,
                pose=np.array([pose[0], pose[1], canonical_yaw(pose[2])]),
                angle_min=_f32(start), angle_increment=_f32(res), ranges=ranges,
                range_min=_F32_MIN_RANGE, range_max=_f32(hi), kind=line.kind)


def _odom(line: _Line) -> tuple[float, float, float, float]:
    """``ODOM x y theta tv rv accel timestamp host logger_timestamp`` -> ``stamp, x, y, theta``."""
    line.numbers(1, 7, "x y theta tv rv accel timestamp")
    x, y, theta = line.pose(1, "pose")
    return line.stamp(7), float(x), float(y), float(theta)


def _open(path: str) -> io.BufferedIOBase:
    with open(path, "rb") as fh:
        magic = fh.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(path, "rb")
    return open(path, "rb")


def _lines(path: str, source: str, max_bytes: int) -> Iterator[tuple[int, str]]:
    """``(1-based line number, text)`` of the file, decompressed, with the size cap."""
    lineno = 0
    total = 0
    try:
        with _open(path) as fh:
            for raw in fh:
                lineno += 1
                total += len(raw)
                if total > max_bytes:
                    raise InputError(f"{source}:{lineno}: the log is larger than {max_bytes} bytes "
                                     f"uncompressed; refusing to read it (split it, or raise "
                                     f"max_bytes)")
                text = raw.decode("utf-8", errors="replace")
                # a UTF-8 byte order mark (Windows editors write one) is no part of the message
                yield lineno, text.removeprefix("\ufeff") if lineno == 1 else text
    except (gzip.BadGzipFile, EOFError, zlib.error) as exc:
        raise InputError(f"{source}:{lineno + 1}: corrupt or truncated gzip stream ({exc})") from None
    except OSError as exc:
        if isinstance(exc, FileNotFoundError | PermissionError | IsADirectoryError):
            raise
        raise InputError(f"{source}:{lineno + 1}: cannot read the log ({exc})") from None


def read_carmen(path: str | os.PathLike[str], *, max_range: float = DEFAULT_MAX_RANGE,
                max_bytes: int = MAX_BYTES) -> LaserLog:
    """Read a CARMEN log (plain or gzipped) into a :class:`~rvp_pymunk.io.laser.LaserLog`.

    Parameters
    ----------
    path : str or os.PathLike
        The log. Gzip is recognised by its magic bytes, whatever the name.
    max_range : float, optional
        Ranges at or beyond are no return [m]; default 40 m (below the value four of the five
        shipped logs write for no echo, 50 m to 81.91 m; see ``scenes/lidar/README.md``). For
        ``ROBOTLASER`` messages the laser's own ``max_range`` applies if smaller.
    max_bytes : int, optional
        Refuse a log larger than this uncompressed (default 1 GiB).

    Returns
    -------
    LaserLog
        The laser messages (``FLASER``, ``RLASER``, ``ROBOTLASER1/2``) in file order, the
        ``ODOM`` messages, the ``PARAM`` values and the counts of the skipped message types.
        ``source`` is ``path`` as given.

    Raises
    ------
    InputError
        A malformed line (``file:line: message``: truncated, non-numeric, a NaN range, a NaN
        or infinite timestamp, a pose not finite or beyond :data:`MAX_POSE_COORD`), a corrupt gzip
        stream, a file over ``max_bytes``, or no laser message in the file.
    OSError
        The file cannot be opened.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "tiny.log").write_text(
    ...     "# a comment\\nPARAM robot_use_laser on nohost 0\\n"
    ...     "ODOM 0 0 0 0 0 0 0.5 host 0.5\\n"
    ...     "FLASER 2 1.0 81.83 1.0 2.0 0.0 1.0 2.0 0.0 1.0 host 1.0\\nNEFF 30\\n")
    >>> lg = read_carmen(d / "tiny.log")
    >>> len(lg), lg.params, lg.skipped, lg.odometry.tolist()
    (1, {'robot_use_laser': 'on'}, {'NEFF': 1}, [[0.5, 0.0, 0.0, 0.0]])
    >>> s = lg.scans[0]          # beam 0 at theta - pi/2: straight down from (1, 2)
    >>> np.round(s.points(), 6).tolist()
    [[1.0, 1.0]]
    """
    if isinstance(max_range, bool) or not (isinstance(max_range, int | float)
                                           and math.isfinite(max_range) and max_range > MIN_RANGE):
        raise InputError(f"max_range: must be a number > {MIN_RANGE} m, got {max_range!r}")
    fspath = os.fspath(path)
    source = str(fspath)
    if os.path.isdir(fspath):
        raise InputError(f"{source}: is a folder, not a CARMEN log")
    scans: list[Scan] = []
    odom: list[tuple[float, float, float, float]] = []
    params: dict[str, str] = {}
    skipped: dict[str, int] = {}
    for lineno, text in _lines(fspath, source, max_bytes):
        tokens = text.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        line = _Line(source, lineno, tokens)
        kind = tokens[0]
        if kind in _POSE_LASERS:
            scans.append(_flaser(line, len(scans), max_range))
        elif kind in _ROBOT_LASERS:
            scans.append(_robotlaser(line, len(scans), max_range))
        elif kind == "ODOM":
            odom.append(_odom(line))
        elif kind == "PARAM":
            if len(tokens) < 3:
                raise line.fail("truncated line: expected PARAM name value")
            params[tokens[1]] = tokens[2]
        else:
            skipped[kind] = skipped.get(kind, 0) + 1
    if not scans:
        raise InputError(f"{source}: no laser message (FLASER, RLASER, ROBOTLASER1) in the log")
    if skipped:
        log.info("%s: skipped %s", source, ", ".join(f"{v} {k}" for k, v in sorted(skipped.items())))
    odometry = np.array(odom, dtype=np.float64).reshape(-1, 4)
    return LaserLog(source=source, scans=tuple(scans), odometry=odometry, params=params,
                    skipped=skipped)
