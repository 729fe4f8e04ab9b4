"""Writing ROS 2 bags: a :class:`~rvp_pymunk.io.laser.LaserLog` (and the planner's cycles)
as a bag that RViz2 and Foxglove open, and ``rvp convert LOG OUT``.

:func:`write_bag` writes ``/scan`` (``sensor_msgs/LaserScan``), ``/odom`` (``nav_msgs/Odometry``),
``/tf`` (map -> each scan's laser frame: its own, :attr:`~rvp_pymunk.io.laser.Scan.frame_id`,
or ``laser`` / ``rear_laser`` for a CARMEN log's front and rear lasers), the exact pose topics
``/rvp/pose`` and ``/rvp/stamp`` from which :func:`rvp_pymunk.io.rosbag.read_bag` gets back
the same log bit for bit, and, with ``cycles``, ``/rvp/stale_plan`` and ``/rvp/local_path``
(``nav_msgs/Path``) at each cycle's stamp. The bag is built in a temporary folder beside the
target and renamed into place, so a failure leaves nothing behind. :func:`convert` turns a
CARMEN log into such a bag.

The target is the bag *folder*, as with ``ros2 bag record -o NAME``: ``NAME`` becomes a folder
holding ``metadata.yaml`` and ``NAME.mcap`` (or ``NAME.db3``). A target named ``*.mcap`` or
``*.db3`` is refused rather than made into a folder of that name, and so is ``*.bag``, the name
of a ROS 1 bag file, which bag readers would open as one. ``overwrite`` replaces only
an existing ROS 2 bag folder (``metadata.yaml`` and ``*.mcap`` / ``*.db3`` files with their
``-wal`` / ``-shm`` companions, nothing else); a file, a symbolic link, a folder with any other
content, or (for :func:`convert`) the folder holding the input log is refused, so that nothing
but an old bag is ever deleted. The old bag is moved aside only once the new one is complete
and is put back if the swap fails.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import os
import re
import shutil
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .._shared.files import existing_ancestor, is_within
from .._shared.types import FloatArray
from .._shared.validate import positive
from ..errors import InputError
from ._bagmsg import (
    _MAX_SEC,
    _NS,
    FLOAT64,
    FLOAT64_ARRAY,
    LOCAL_PATH_TOPIC,
    META_TOPIC,
    ODOM,
    PATH,
    POSE2D,
    POSE_TOPIC,
    RAW_ODOM_TOPIC,
    SCAN,
    STALE_PLAN_TOPIC,
    STAMP_TOPIC,
    STRING,
    TF,
    PathArg,
    _fail,
    _to_time,
    _why,
)
from .laser import REAR_KINDS, LaserLog, Scan, scan_fault, suspect_no_echo, yaw_to_quaternion

__all__ = ["BAG_FILE_SUFFIXES", "convert", "no_echo_range_max", "register", "write_bag"]

logger = logging.getLogger(__name__)

BAG_FILE_SUFFIXES = {"mcap": ".mcap", "sqlite3": ".db3"}
"""The file suffix of each storage, for the file inside the bag folder."""
LASER_FRAME, REAR_FRAME = "laser", "rear_laser"
"""The tf frames of the scans that name none (a CARMEN log's): a rear laser's (``RLASER``,
``ROBOTLASER2``) and any other's."""
WORLD_FRAME = "map"
"""The frame of the poses, the plans and the paths."""
_METADATA_VERSION: Literal[8] = 8
"""The rosbag2 metadata version written: 9 stores ``offered_qos_profiles`` as a YAML list, which
the ``ros2 bag`` of Humble and Iron cannot parse (they read a string); 8 keeps the string, and
every later rosbag2 reads it."""
_BAG_ENTRY = re.compile(r".+\.(?:mcap|db3)(?:-wal|-shm)?")
"""Names besides ``metadata.yaml`` that a ROS 2 bag folder holds (storage files, SQLite's
write-ahead log and shared memory)."""


def _field(obj: Any, name: str) -> Any:
    if isinstance(obj, Mapping):
        return obj[name]
    return getattr(obj, name)


def _xy(value: Any, what: str) -> FloatArray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what}: not an array of numbers") from None
    if a.size == 0:
        a = a.reshape(0, 2)
    if a.ndim != 2 or a.shape[1] != 2 or not np.all(np.isfinite(a)):
        raise InputError(f"{what}: expected a finite (N, 2) array, got shape {a.shape}")
    return a


def _storage_plugin(storage: str) -> tuple[Any, str]:
    from rosbags.rosbag2 import StoragePlugin

    s = storage.lower()
    if s not in ("mcap", "sqlite3"):
        raise InputError(f"storage: expected 'mcap' or 'sqlite3', got {storage!r}")
    if s == "mcap":
        plugin = getattr(StoragePlugin, "MCAP", None)
        if plugin is not None:
            return plugin, "mcap"
        logger.warning("this rosbags has no mcap storage; writing sqlite3")
    return StoragePlugin.SQLITE3, "sqlite3"


def _check_log(log: LaserLog) -> None:
    if not isinstance(log, LaserLog):
        raise InputError(f"log: expected a LaserLog, got {type(log).__name__}")
    if not log.scans:
        raise InputError(f"{log.source}: no scans to write")
    rounded = 0
    for s in log.scans:
        if not (math.isfinite(s.stamp) and 0 <= s.stamp < _MAX_SEC):
            raise InputError(f"{log.source}: scan {s.index}: stamp {s.stamp!r} is not a time in "
                             f"[0, {_MAX_SEC}) s (builtin_interfaces/Time)")
        if not np.all(np.isfinite(s.pose)):
            raise InputError(f"{log.source}: scan {s.index}: pose is not finite")
        if not isinstance(s.frame_id, str):
            raise InputError(f"{log.source}: scan {s.index}: frame_id {s.frame_id!r} is not a "
                             "string")
        vals = np.array([s.angle_min, s.angle_increment, s.range_min, s.range_max], dtype=np.float64)
        with np.errstate(over="ignore"):
            amin, inc, lo, hi = (float(v) for v in vals.astype(np.float32))  # as LaserScan holds them
        why = scan_fault(amin, inc, lo, hi, len(s.ranges))
        if why is not None:  # read_bag would drop it: refused, so the bag reads back whole
            raise InputError(f"{log.source}: scan {s.index}: {why}")
        with np.errstate(over="ignore"):
            if (np.any(vals.astype(np.float32).astype(np.float64) != vals)
                    or np.any(s.ranges.astype(np.float32).astype(np.float64)[np.isfinite(s.ranges)]
                              != s.ranges[np.isfinite(s.ranges)])):
                rounded += 1
    if rounded:
        logger.warning("%s: %d scans have values that are not float32; LaserScan rounds them",
                    log.source, rounded)
    if len(log.scans) > 1 and len({s.stamp for s in log.scans}) == 1:  # a log with no times
        logger.warning("%s: all %d scans have one stamp (%.9g s): the bag's messages lie within "
                       "%d ns, which ros2 bag play sends at once, and tf keeps only the first "
                       "map -> laser transform of a stamp", log.source, len(log.scans),
                       log.scans[0].stamp, len(log.scans) - 1)


def angle_max(angle_min: float, angle_increment: float, beams: int) -> float:
    """The ``angle_max`` of a LaserScan of ``beams`` beams: the angle of its last beam,
    ``angle_min + (beams - 1) angle_increment`` computed in float64 from the float32 values the
    message holds and rounded to float32 once (float32 arithmetic rounds twice, a float32 step
    off the last beam for three of the shipped logs' lasers), so that a reader's
    ``round((angle_max - angle_min) / angle_increment) + 1`` is ``beams``.

    >>> a, inc = float(np.float32(-np.pi / 2)), float(np.float32(np.pi / 360))
    >>> am = angle_max(a, inc, 361)
    >>> am == float(np.float32(a + 360 * inc)), round((am - a) / inc) + 1
    (True, 361)
    """
    with np.errstate(over="ignore"):
        return float(np.float32(float(angle_min) + max(beams - 1, 0) * float(angle_increment)))


def _runs(values: Sequence[Any]) -> list[list[Any]]:
    """``values`` as runs ``[[value, count], ...]`` (the meta topic's compact lists)."""
    out: list[list[Any]] = []
    for v in values:
        if out and out[-1][0] == v:
            out[-1][1] += 1
        else:
            out.append([v, 1])
    return out


def _frame(s: Scan) -> str:
    """The tf frame of ``s`` in the bag: its own (a bag's scans, each of its laser), else
    ``rear_laser`` for a rear laser's scans and ``laser`` for any other's; never ``map``,
    the frame the poses are in."""
    if s.frame_id and s.frame_id != WORLD_FRAME:
        return s.frame_id
    return REAR_FRAME if s.kind in REAR_KINDS else LASER_FRAME


def _write_into(bag_dir: Path, log: LaserLog, cycles: list[tuple[float, FloatArray, FloatArray]],
                plugin: Any, shown_range_max: float | None = None) -> None:
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    Pose, PoseStamped = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/PoseStamped"]
    Vector3 = T["geometry_msgs/msg/Vector3"]

    def header(t: float, frame: str) -> Any:
        sec, nsec = _to_time(t)
        return Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=frame)

    def quat(yaw: float) -> Any:
        x, y, z, w = yaw_to_quaternion(yaw)
        return Quat(x=x, y=y, z=z, w=w)

    def pose(x: float, y: float, yaw: float) -> Any:
        return Pose(position=Point(x=x, y=y, z=0.0), orientation=quat(yaw))

    cov = np.zeros(36, dtype=np.float64)
    with Writer(bag_dir, version=_METADATA_VERSION, storage_plugin=plugin) as w:
        conn = {topic: w.add_connection(topic, ty, typestore=ts) for topic, ty in (
            ("/scan", SCAN), ("/odom", ODOM), ("/tf", TF), (POSE_TOPIC, POSE2D),
            (STAMP_TOPIC, FLOAT64), (META_TOPIC, STRING))}

        def put(topic: str, rec_ns: int, msg: Any) -> None:
            w.write(conn[topic], rec_ns, ts.serialize_cdr(msg, msg.__msgtype__))

        # the scans' own range_max, for read_bag, where the LaserScans show a smaller one
        maxes = [float(np.float32(s.range_max)) for s in log.scans]
        meta = {"writer": "rvp_pymunk", "source": os.path.basename(log.source),
                "params": log.params, "skipped": log.skipped,
                "kinds": _runs([s.kind for s in log.scans]), "range_max": _runs(maxes),
                "frames": _runs([s.frame_id for s in log.scans])}
        shown = math.inf if shown_range_max is None else float(np.float32(shown_range_max))
        first_ns = sum(x * m for x, m in zip(_to_time(log.scans[0].stamp), (_NS, 1), strict=True))
        put(META_TOPIC, first_ns, T[STRING](data=json.dumps(meta, sort_keys=True)))
        if len(log.odometry):
            odo = np.asarray(log.odometry, dtype=np.float64).reshape(-1, 4)
            conn[RAW_ODOM_TOPIC] = w.add_connection(RAW_ODOM_TOPIC, FLOAT64_ARRAY, typestore=ts)
            dims = [T["std_msgs/msg/MultiArrayDimension"](label="odometry", size=len(odo), stride=odo.size),
                    T["std_msgs/msg/MultiArrayDimension"](label="stamp_x_y_theta", size=4, stride=4)]
            put(RAW_ODOM_TOPIC, first_ns, T[FLOAT64_ARRAY](
                layout=T["std_msgs/msg/MultiArrayLayout"](dim=dims, data_offset=0),
                data=odo.reshape(-1).copy()))
        prev = -1
        for s in log.scans:
            sec, nsec = _to_time(s.stamp)
            rec = max(sec * _NS + nsec, prev + 1)  # strictly increasing: the order survives
            if rec != sec * _NS + nsec and prev >= 0:
                logger.debug("scan %d: record time moved after the previous one", s.index)
            prev = rec
            x, y, th = (float(v) for v in s.pose)
            frame = _frame(s)
            amin, inc = float(np.float32(s.angle_min)), float(np.float32(s.angle_increment))
            put("/scan", rec, T[SCAN](
                header=header(s.stamp, frame), angle_min=amin,
                angle_max=angle_max(amin, inc, len(s.ranges)), angle_increment=inc,
                time_increment=0.0, scan_time=0.0, range_min=float(np.float32(s.range_min)),
                range_max=min(float(np.float32(s.range_max)), shown),
                ranges=np.asarray(s.ranges, dtype=np.float32), intensities=np.zeros(0, np.float32)))
            put("/odom", rec, T[ODOM](
                header=header(s.stamp, WORLD_FRAME), child_frame_id=frame,
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(x, y, th), covariance=cov),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=Vector3(x=0.0, y=0.0, z=0.0),
                                                       angular=Vector3(x=0.0, y=0.0, z=0.0)),
                    covariance=cov)))
            put("/tf", rec, T[TF](transforms=[T["geometry_msgs/msg/TransformStamped"](
                header=header(s.stamp, WORLD_FRAME), child_frame_id=frame,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=Vector3(x=x, y=y, z=0.0), rotation=quat(th)))]))
            put(POSE_TOPIC, rec, T[POSE2D](x=x, y=y, theta=th))
            put(STAMP_TOPIC, rec, T[FLOAT64](data=float(s.stamp)))
        if cycles:
            conn[STALE_PLAN_TOPIC] = w.add_connection(STALE_PLAN_TOPIC, PATH, typestore=ts)
            conn[LOCAL_PATH_TOPIC] = w.add_connection(LOCAL_PATH_TOPIC, PATH, typestore=ts)
            for t, stale, local in cycles:
                sec, nsec = _to_time(t)
                for topic, xy in ((STALE_PLAN_TOPIC, stale), (LOCAL_PATH_TOPIC, local)):
                    d = np.diff(xy, axis=0)
                    yaws = np.arctan2(d[:, 1], d[:, 0]).tolist() if len(xy) > 1 else [0.0]
                    yaws = [*yaws, yaws[-1]][: len(xy)]
                    h = header(t, WORLD_FRAME)
                    put(topic, sec * _NS + nsec, T[PATH](header=h, poses=[
                        PoseStamped(header=h, pose=pose(float(px), float(py), yaw))
                        for (px, py), yaw in zip(xy, yaws, strict=True)]))


def _check_cycles(cycles: Sequence[Any] | None) -> list[tuple[float, FloatArray, FloatArray]]:
    """``(stamp, global_path, path)`` of every cycle, checked."""
    out = []
    for k, c in enumerate(cycles or ()):
        try:
            t = float(_field(c, "stamp"))
            stale, local = _field(c, "global_path"), _field(c, "path")
        except (KeyError, AttributeError, TypeError, ValueError) as exc:
            raise InputError(f"cycles[{k}]: expected stamp, global_path and path ({_why(exc)})") from None
        if not (math.isfinite(t) and 0 <= t < _MAX_SEC):
            raise InputError(f"cycles[{k}]: stamp {t!r} is not a time in [0, {_MAX_SEC}) s")
        out.append((t, _xy(stale, f"cycles[{k}].global_path"), _xy(local, f"cycles[{k}].path")))
    return out


def write_bag(
    out: PathArg,
    log: LaserLog,
    *,
    cycles: Sequence[Any] | None = None,
    storage: str = "mcap",
    overwrite: bool = False,
    shown_range_max: float | None = None,
) -> Path:
    """Write a :class:`LaserLog` as a ROS 2 bag folder, atomically.

    Topics: ``/scan`` (``sensor_msgs/LaserScan``, in the scan's own frame, its
    :attr:`~rvp_pymunk.io.laser.Scan.frame_id`, as a bag's two lasers on one topic; a scan of
    none, a CARMEN log's, in ``laser``, or ``rear_laser`` for a rear laser's scans,
    ``RLASER`` / ``ROBOTLASER2``), ``/odom`` (``nav_msgs/Odometry`` of the laser pose, frame
    ``map``, child the scan's frame), ``/tf`` (``map ->`` the scan's frame), ``/rvp/pose``
    (``geometry_msgs/Pose2D``: the float64 pose unchanged) and
    ``/rvp/stamp`` (``std_msgs/Float64``: the float seconds of the scan), ``/rvp/meta``
    (``std_msgs/String``, JSON: params, skipped counts, message kinds, frames), ``/rvp/odometry``
    (``std_msgs/Float64MultiArray``, the raw odometry, when the log has some) and, with
    ``cycles``, ``/rvp/stale_plan`` and ``/rvp/local_path`` (``nav_msgs/Path``, frame ``map``).
    Header stamps are the scan's seconds rounded to the nanosecond; record times increase
    strictly so that the scan order survives any reader. The metadata is rosbag2's version 8,
    which ``ros2 bag`` of Humble and of every later distribution reads.

    Parameters
    ----------
    out : path-like
        The bag folder to create (``run`` makes ``run/metadata.yaml`` and ``run/run.mcap``); a
        name ending in ``.mcap``, ``.db3`` or ``.bag`` (a ROS 1 bag file) is refused.
    log : LaserLog
        The scans; stamps must be finite and >= 0.
    cycles : sequence, optional
        Objects or mappings with ``stamp`` [s], ``global_path`` ``(N, 2)`` and ``path``
        ``(M, 2)``, one per planning cycle.
    storage : {"mcap", "sqlite3"}, default "mcap"
        The ROS 2 storage; ``mcap`` falls back to ``sqlite3`` (logged) if this ``rosbags``
        lacks it.
    overwrite : bool, default False
        Replace an existing ``out`` if it is a ROS 2 bag folder (``metadata.yaml`` and
        ``*.mcap`` / ``*.db3`` files, nothing else); otherwise an existing ``out`` is an error.
        The old bag is removed only after the new one is in place.
    shown_range_max : float, optional
        A ``range_max`` [m] for the LaserScans where it is below a scan's own: what ROS tools
        take for the sensor's limit (a laser's no-echo readings above it are then no return
        for RViz2, Foxglove and costmaps, REP 117). The ranges are written unchanged, and
        ``/rvp/meta`` keeps each scan's own ``range_max``, which
        :func:`~rvp_pymunk.io.rosbag.read_bag` gives back.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    InputError
        ``out`` exists (without ``overwrite``, or is not a bag folder), ``out`` ends in
        ``.mcap`` / ``.db3`` / ``.bag``, a bad log or cycle; nothing is left behind and nothing
        is deleted.
    """
    # absolute: the swap below moves dest, which may be the current folder (a relative
    # path from inside it, such as "../run", would then point elsewhere)
    dest = Path(os.path.abspath(_bag_folder(out, storage)))
    plugin, name = _storage_plugin(storage)
    if shown_range_max is not None:
        positive(shown_range_max, "shown_range_max")
    _check_log(log)
    checked = _check_cycles(cycles)
    _check_target(dest, overwrite)
    _check_parent(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=dest.parent, prefix=f".{dest.name}."))
    new, old = tmp / dest.name, tmp / f"{dest.name}.old"
    moved = swapped = False
    try:
        try:
            _write_into(new, log, checked, plugin, shown_range_max)
        except InputError:
            raise
        except Exception as exc:  # rosbags' WriterError, serialisation errors
            from rosbags.rosbag2 import WriterError
            from rosbags.serde import SerdeError

            if isinstance(exc, WriterError | SerdeError):
                raise _fail(dest, f"cannot write the bag ({_why(exc)})") from None
            raise
        if dest.exists() or dest.is_symlink():
            _check_target(dest, overwrite)  # again: it may have changed while the bag was written
            os.replace(dest, old)  # overwrite: move the old bag aside, then swap
            moved = True
        try:
            os.replace(new, dest)
            swapped = True
        except BaseException:
            if moved:
                try:
                    os.replace(old, dest)  # put the old bag back
                    moved = False
                except OSError as exc:
                    # neither bag is at dest: keep both where they are, and say where
                    raise _fail(dest, f"could not be replaced, and the old bag could not be "
                                      f"put back ({_why(exc)}): it is in {old}, the new one "
                                      f"in {new}") from None
            raise
    finally:
        if not moved or swapped:
            shutil.rmtree(new, ignore_errors=True)  # ours: the new bag, if not swapped in
        if moved and swapped:
            _remove_bag(old)  # only once the new bag is in place
        try:
            tmp.rmdir()
        except OSError:
            if not (moved and not swapped):
                logger.warning("%s: could not remove the temporary folder %s", dest, tmp)
    logger.info("%s: %d scans written (%s storage)", dest, len(log.scans), name)
    return dest


def _bag_folder(out: PathArg, storage: str) -> Path:
    """``out`` as the bag folder; a ``.mcap`` / ``.db3`` / ``.bag`` name or no name at all is
    refused."""
    dest = Path(out)
    if dest.name in ("", ".", ".."):
        raise _fail(dest, "not a folder name to create the bag under")
    suffix = dest.suffix.lower()
    if suffix in (*BAG_FILE_SUFFIXES.values(), ".bag"):
        stem = dest.with_suffix("")
        ext = BAG_FILE_SUFFIXES.get(str(storage).lower(), ".mcap")
        why = ("a .bag is a ROS 1 bag file, which rvp replay and other readers would open as one"
               if suffix == ".bag" else "a ROS 2 bag is a folder, as with ros2 bag record -o NAME")
        raise _fail(dest, f"OUT is the bag folder to create, not a {suffix} file ({why}); use "
                          f"{stem}, which will hold {stem.name}{ext} and metadata.yaml")
    return dest


def _check_parent(dest: Path) -> None:
    """Raise unless the folders above ``dest`` are folders, or can be made (a file on the way
    would fail ``mkdir`` with a bare "File exists")."""
    up = existing_ancestor(dest)
    if not up.is_dir():
        raise _fail(dest, f"cannot be made: {up} is a file, not a folder")


def _check_target(dest: Path, overwrite: bool) -> None:
    """Raise unless ``dest`` is free, or (``overwrite``) a ROS 2 bag folder that may be replaced."""
    if not (dest.exists() or dest.is_symlink()):
        return
    if not overwrite:
        raise _fail(dest, "exists already (use overwrite)")
    why = ("overwrite replaces only a ROS 2 bag folder (metadata.yaml and *.mcap / *.db3 "
           "files); refusing to delete it")
    if dest.is_symlink():
        raise _fail(dest, f"is a symbolic link, not a ROS 2 bag folder; {why}")
    if not dest.is_dir():
        raise _fail(dest, f"is a file, not a ROS 2 bag folder; {why}")
    if not (dest / "metadata.yaml").is_file():
        raise _fail(dest, f"has no metadata.yaml, so it is not a ROS 2 bag folder; {why}")
    try:
        with os.scandir(dest) as it:
            others = sorted(e.name for e in it if not _is_bag_entry(e))
    except OSError as exc:
        raise _fail(dest, f"cannot list the folder ({_why(exc)}); refusing to replace it") from None
    if others:
        more = f" and {len(others) - 1} more" if len(others) > 1 else ""
        raise _fail(dest, f"holds {others[0]!r}{more} besides the bag; {why}")


def names_a_bag(p: Path) -> bool:
    """Whether ``p`` names a ROS bag: a folder with ``metadata.yaml``, or by its suffix
    (``.bag``, ``.mcap``, ``.db3``)."""
    return ((p.is_dir() and (p / "metadata.yaml").is_file())
            or p.suffix.lower() in (*BAG_FILE_SUFFIXES.values(), ".bag"))


def is_bag_folder(folder: Path) -> bool:
    """Whether ``folder`` is a real folder holding ``metadata.yaml`` and nothing but a ROS 2
    bag's files (what ``overwrite`` may replace)."""
    try:
        _check_target(folder, True)
    except InputError:
        return False
    return folder.is_dir() and not folder.is_symlink()


def _is_bag_entry(entry: os.DirEntry[str]) -> bool:
    if not entry.is_file(follow_symlinks=False):
        return False
    return entry.name == "metadata.yaml" or _BAG_ENTRY.fullmatch(entry.name) is not None


def _remove_bag(folder: Path) -> None:
    """Delete an old bag folder moved aside: its bag files only, then the folder."""
    try:
        with os.scandir(folder) as it:
            for e in it:
                if _is_bag_entry(e):
                    os.unlink(e.path)
        folder.rmdir()
    except OSError as exc:
        logger.warning("%s: the replaced bag could not be removed entirely (%s)", folder, _why(exc))


def convert(src: PathArg, out: PathArg, **kw: Any) -> Path:
    """Read a CARMEN log (:func:`rvp_pymunk.io.carmen.read_carmen`) and write it as a ROS 2 bag.

    Keywords go to :func:`write_bag` (``storage``, ``overwrite``, ``cycles``). ``out`` is checked
    before the log is read: it must not exist, or (``overwrite``) be a ROS 2 bag folder that does
    not hold the log.

    Every scan's ``range_max`` is just above the largest finite range in the log (the
    float32 after it; 40 m if the log has no range above ``range_min``), or the laser's own
    maximum where a ``ROBOTLASER`` message gives a smaller one. So the bag clips nothing the log
    holds, and replaying the bag or the log with any ``--max-range`` gives the same returns.
    A laser that writes a fixed value when nothing echoes (``scenes/lidar/README.md``,
    :func:`~rvp_pymunk.io.laser.suspect_no_echo`) would have those readings drawn as walls by
    ROS tools: the LaserScans then show a ``range_max`` just below them
    (``shown_range_max`` of :func:`write_bag`: no return for RViz2, Foxglove and costmaps, REP
    117), while ``/rvp/meta`` keeps the scan's own, which ``rvp replay`` reads.
    """
    dest = _bag_folder(out, str(kw.get("storage", "mcap")))
    if dest.exists() or dest.is_symlink():
        source = Path(src)
        if kw.get("overwrite", False) and is_within(source, dest):
            what = "is the input log" if dest.is_file() else f"holds the input log {source}"
            raise _fail(dest, f"{what}; refusing to replace it")
        _check_target(dest, bool(kw.get("overwrite", False)))  # before reading a long log
    _check_parent(dest)
    try:
        from .carmen import read_carmen
    except ModuleNotFoundError as exc:
        if exc.name != f"{__package__}.carmen":
            raise
        raise _fail(src, "cannot read CARMEN logs: rvp_pymunk.io.carmen is not in this install") from None
    source = Path(src)
    if source.exists() and names_a_bag(source):
        raise _fail(src, "is a ROS bag already, not a CARMEN log: rvp replay reads it as it is")
    log = _sensor_range_max(read_carmen(src, max_range=_NO_CLIP))
    return write_bag(dest, log, shown_range_max=no_echo_range_max(log), **kw)


def no_echo_range_max(log: LaserLog) -> float | None:
    """The ``shown_range_max`` of :func:`write_bag` for ``log``: just below the returns
    that may be the laser's no-echo value (:func:`~rvp_pymunk.io.laser.suspect_no_echo`), so
    that ROS tools do not draw them as walls; None when there are none. ``rvp convert`` and
    ``rvp replay --bag`` both write their bags' LaserScans with it."""
    echo = suspect_no_echo(log)
    if echo is None:
        return None
    # below the least of them, strictly (ROS tools keep r <= range_max)
    shown = min(echo.max_range, float(np.nextafter(np.float32(echo.low), np.float32(0))))
    logger.info("%s: %d readings at %.3f-%.3f m look like the laser's no-echo value: the "
                "LaserScans show range_max %.4f m, so ROS tools do not draw them", log.source,
                echo.readings, echo.low, echo.high, shown)
    return shown


_NO_CLIP = float(np.finfo(np.float32).max)
"""The ``max_range`` :func:`convert` reads with: no range is cut by the reader."""
_MIN_RANGE = 0.05
"""CARMEN's no-return floor [m] (:data:`rvp_pymunk.io.carmen.MIN_RANGE`)."""
_EMPTY_RANGE_MAX = 40.0
"""``range_max`` of a log with no range above the floor [m] (nothing to clip then)."""


def _sensor_range_max(log: LaserLog) -> LaserLog:
    """``log`` with every scan's ``range_max`` the float32 just above the largest finite range
    of the log (capped by the scan's own ``range_max``), so that it clips nothing."""
    finite = [float(r.max()) for s in log.scans
              if len(r := s.ranges[np.isfinite(s.ranges)])]
    top = max(finite, default=0.0)
    with np.errstate(over="ignore"):
        above = float(np.nextafter(np.float32(top), np.float32(np.inf)))
    hi = above if top > _MIN_RANGE else _EMPTY_RANGE_MAX
    scans = tuple(dataclasses.replace(s, range_max=min(s.range_max, hi)) for s in log.scans)
    return dataclasses.replace(log, scans=scans)


# -- command line -------------------------------------------------------------------------------
_OVERWRITE_WORD = re.compile(r"(?<![\w/.\\-])overwrite(?![\w/.\\-])")


def _cmd_convert(args: argparse.Namespace) -> int:
    try:
        out = convert(args.log, args.out, storage=args.storage, overwrite=args.overwrite)
    except InputError as exc:  # the library's messages name its keyword: name the option
        raise InputError(_OVERWRITE_WORD.sub("--overwrite", str(exc))) from None
    print(f"{args.log} -> {out} ({args.storage})")
    return 0


def register(sub: Any) -> None:
    """Add ``rvp convert LOG OUT [--storage mcap|sqlite3] [--overwrite]`` to ``sub``."""
    c = sub.add_parser(
        "convert", help="convert a CARMEN laser log into a ROS 2 bag",
        description="Convert a CARMEN laser log into a ROS 2 bag folder. OUT is the folder, as "
                    "with ros2 bag record -o NAME: 'rvp convert run.log run1' makes run1/ holding "
                    "metadata.yaml and run1.mcap (run1.db3 with --storage sqlite3). An OUT ending "
                    "in .mcap, .db3 or .bag (a ROS 1 bag file) is refused. The bag clips nothing "
                    "the log holds; its LaserScans show a range_max just below a laser's "
                    "no-echo value, so that ROS tools do not draw those readings.")
    c.add_argument("log", metavar="LOG", help="CARMEN log (.log or .log.gz)")
    c.add_argument("out", metavar="OUT", help="bag folder to create (not a .mcap/.db3/.bag file name)")
    c.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap",
                   help="ROS 2 storage (default mcap)")
    c.add_argument("--overwrite", action="store_true",
                   help="replace OUT if it is a ROS 2 bag folder (metadata.yaml and *.mcap / "
                        "*.db3 files only, not holding LOG); any other OUT is refused, and the "
                        "old bag is removed only once the new one is in place")
    c.set_defaults(func=_cmd_convert, out_option="OUT")  # the name rvp's check of it uses
