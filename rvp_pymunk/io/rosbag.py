"""ROS bags: laser scans, poses, costmaps and paths in; a :class:`LaserLog` out as a ROS 2 bag.

:func:`read_bag` reads ROS 1 (``.bag``) and ROS 2 bags (a folder with ``metadata.yaml``, or a
bare ``.db3`` / ``.mcap`` file) through the pure-Python ``rosbags`` library, no ROS install
needed:

* ``sensor_msgs/LaserScan`` -> :class:`~rvp_pymunk.io.laser.Scan` (NaN and inf are no return);
  a scan whose range limits hold no return or whose angles are not finite is refused;
* the laser pose of every scan, from the first source that applies:

  1. ``odom_topic`` when given (``nav_msgs/Odometry``);
  2. our own exact pose topics (``/rvp/pose``, ``/rvp/stamp``) in a bag :func:`write_bag` made;
  3. ``/tf`` and ``/tf_static`` (``tf2_msgs/TFMessage``), the chain from the root frame (e.g.
     ``map -> odom -> base_link -> laser``) to the laser frame, or to ``base_link`` /
     ``base_footprint`` / ``base`` followed by the fixed offset ``base_to_laser``; a tree
     whose root is a base frame (only ``base_link -> laser``) is no world pose;
  4. the bag's one ``nav_msgs/Odometry`` topic.

  Poses are interpolated linearly in position and in angle between the two samples around
  the scan's stamp (the sample itself when the stamps are equal; the first or last one
  outside their span). An Odometry pose is that of its ``child_frame_id``; unless that is
  the laser frame, the tf chain from that frame to the laser is applied to it, else
  ``base_to_laser`` (if neither is known, the laser is taken at the base's origin, with a
  warning).

  The transforms are composed in 3-D (roll and pitch too). A laser whose z axis is within
  :data:`LEVEL_TOLERANCE_DEG` of straight up is upright; of straight down, upside down (an
  under-mounted laser): its scan is stored mirrored (ranges reversed, ``angle_min`` negated
  to the far end), the heading that of its x axis on the ground. Any other laser is tilted
  and refused: its returns are no planar scan. When every rotation is about z alone the
  poses are the planar composition, bit for bit as they always were.
* ``nav_msgs/OccupancyGrid`` (maps, costmaps) -> :class:`~rvp_pymunk.environment.OccupancyGrid`;
* ``nav_msgs/Path`` -> ``(N, 2)`` arrays.

Topics of other types are skipped and counted in :attr:`LaserLog.skipped`. Every problem with
a file is an :class:`~rvp_pymunk.errors.InputError` of one line naming the file (and the topic);
no exception of ``rosbags`` leaks.

:func:`rvp_pymunk.io.rosbag_write.write_bag` writes a :class:`LaserLog` (and optionally the
planner's cycles) as a ROS 2 bag, from which :func:`read_bag` gets back the same log bit for
bit; ``rvp convert LOG OUT`` is its command line.

Examples
--------
>>> import tempfile
>>> from pathlib import Path
>>> scans = tuple(Scan(index=k, stamp=0.1 * k, pose=np.array([0.5 * k, 0.0, 0.25]),
...                    angle_min=-1.5, angle_increment=0.75, ranges=np.array([1.0, np.inf, 2.5, 3.0, 0.5]),
...                    range_min=0.25, range_max=40.0) for k in range(3))
>>> from rvp_pymunk.io.rosbag_write import write_bag
>>> with tempfile.TemporaryDirectory() as tmp:
...     out = write_bag(Path(tmp) / "run", LaserLog("demo", scans))
...     back = read_bag(out).log
>>> [s.stamp for s in back.scans] == [s.stamp for s in scans]
True
>>> bool(np.array_equal(back.trajectory, LaserLog("demo", scans).trajectory))
True
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._shared.types import BoolArray, FloatArray
from ..core.environment import MAX_CELLS, OccupancyGrid
from ..errors import InputError
from ._frames import (
    LEVEL_TOLERANCE_DEG,  # noqa: F401 (the readers' bound, rosbag.LEVEL_TOLERANCE_DEG)
    _chain,
    _chain_track,
    _Edges,
    _laser_poses,
    _offset,
    _planar,
    _Track,
    _track,
    _with_offset,
)
from .laser import LaserLog, Scan, canonical_yaw, quaternion_to_yaw, scan_fault
from .mapfile import unknown_weight as _unknown_weight

__all__ = ["BagData", "read_bag", "read_laser_bag"]

logger = logging.getLogger(__name__)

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
_BASE_FRAMES = ("base_link", "base_footprint", "base")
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


def _pose_of(p: Any) -> tuple[float, float, float]:
    """``x, y, yaw`` of a ``geometry_msgs/Pose`` or ``Transform``."""
    pos = p.position if hasattr(p, "position") else p.translation
    q = p.orientation if hasattr(p, "orientation") else p.rotation
    return float(pos.x), float(pos.y), quaternion_to_yaw(float(q.x), float(q.y), float(q.z), float(q.w))


def _pose7_of(p: Any) -> tuple[float, ...]:
    """``x, y, z, qx, qy, qz, qw`` of a ``geometry_msgs/Pose`` or ``Transform``."""
    pos = p.position if hasattr(p, "position") else p.translation
    q = p.orientation if hasattr(p, "orientation") else p.rotation
    return (float(pos.x), float(pos.y), float(pos.z), float(q.x), float(q.y), float(q.z), float(q.w))


# -- the result -----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class BagData:
    """What :func:`read_bag` found in a bag."""

    log: LaserLog
    """The laser scans with the laser pose of each."""
    paths: list[tuple[float, FloatArray]] = field(default_factory=list)
    """``(stamp, (N, 2) array)`` of every message of the ``nav_msgs/Path`` topic read."""
    grids: list[tuple[float, OccupancyGrid]] = field(default_factory=list)
    """``(stamp, grid)`` of every message of the ``nav_msgs/OccupancyGrid`` topic read."""
    topics: dict[str, str] = field(default_factory=dict)
    """Every topic of the bag with its message type."""
    pose_source: str = ""
    """Where the poses came from: ``"rvp"``, ``"odom:/topic"`` or ``"tf:map->...->laser"``."""
    world_frame: str = ""
    """The frame the poses are in: the root of the tf chain, the Odometry's ``frame_id``,
    ``map`` in a bag of :func:`write_bag`; empty without scans."""
    path_frame: str = ""
    """The ``frame_id`` of the ``nav_msgs/Path`` messages read (empty without any)."""


# -- reading ------------------------------------------------------------------------------------
def _typestore_for(path: Path) -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if path.suffix == ".bag" else Stores.ROS2_HUMBLE)


def _pick(path: Path, topics: Mapping[str, str], msgtype: str, wanted: str | None, what: str,
          *, required: bool, prefer: str | None = None) -> str | None:
    """The topic to read for ``msgtype``: ``wanted`` if given, else the only one (or ``prefer``)."""
    have = sorted(t for t, ty in topics.items() if ty == msgtype)
    short = msgtype.replace("/msg/", "/")
    if wanted is not None:
        if wanted not in topics:
            listed = ", ".join(have) if have else "none"
            raise _fail(path, f"topic {wanted}: not in the bag ({short} topics: {listed})")
        if topics[wanted] != msgtype:
            raise _fail(path, f"topic {wanted}: is {topics[wanted]}, expected {short}")
        return wanted
    if len(have) == 1:
        return have[0]
    if prefer is not None and prefer in have:
        return prefer
    if not have:
        if required:
            listed = ", ".join(f"{t} ({ty.replace('/msg/', '/')})" for t, ty in sorted(topics.items()))
            raise _fail(path, f"no {short} topic (the bag has: {listed or 'no topics'})")
        return None
    if required:
        raise _fail(path, f"{len(have)} {short} topics, choose one with {what}: {', '.join(have)}")
    logger.warning("%s: %d %s topics (%s); none read, choose one with %s", path, len(have), short,
                ", ".join(have), what)
    return None


def _read_messages(path: Path, choose: Any) -> tuple[dict[str, str], dict[str, int],
                                                     dict[str, list[tuple[int, Any]]]]:
    """Open the bag, let ``choose(topics)`` name the topics to read, read them.

    Returns the topics (name -> type), their message counts, and ``(record ns, message)`` per
    topic read. Any failure of ``rosbags`` becomes an InputError naming the file.
    """
    from rosbags.highlevel import AnyReader

    try:
        reader = AnyReader([path], default_typestore=_typestore_for(path))
        reader.open()
    except Exception as exc:
        raise _fail(path, f"cannot read the bag ({_why(exc)})") from None
    try:
        infos = reader.topics
        topics = {name: str(info.msgtype or "") for name, info in infos.items()}
        counts = {name: int(info.msgcount) for name, info in infos.items()}
        wanted: set[str] = set(choose(topics))
        msgs: dict[str, list[tuple[int, Any]]] = {t: [] for t in wanted}
        conns = [c for c in reader.connections if c.topic in wanted]
        if conns:
            for con, ts, raw in reader.messages(connections=conns):
                msgs[con.topic].append((int(ts), reader.deserialize(raw, con.msgtype)))
    except InputError:
        raise
    except Exception as exc:
        raise _fail(path, f"cannot read the bag ({_why(exc)})") from None
    finally:
        with contextlib.suppress(Exception):
            reader.close()
    return topics, counts, msgs


def _grid_of(path: Path, topic: str, msg: Any, unknown_w: float,
             lethal: int | None = None) -> OccupancyGrid:
    info = msg.info
    w, h, res = int(info.width), int(info.height), float(info.resolution)
    if w < 1 or h < 1 or w * h > MAX_CELLS:
        raise _fail(path, f"topic {topic}: grid of {w} x {h} cells (1 to {MAX_CELLS:.0e})")
    data = np.asarray(msg.data).astype(np.int16).reshape(-1)
    if data.size != w * h:
        raise _fail(path, f"topic {topic}: grid of {w} x {h} cells with {data.size} values")
    x0, y0, _z0, qx, qy, qz, qw = _pose7_of(info.origin)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    # any rotation (a yaw, or a roll that mirrors the map) moves cells off their place
    angle = 2.0 * math.atan2(math.sqrt(qx * qx + qy * qy + qz * qz), abs(qw)) if norm else 0.0
    if not norm or not all(math.isfinite(v) for v in (x0, y0, qx, qy, qz, qw)) or angle > 1e-9:
        raise _fail(path, f"topic {topic}: grid origin rotated by {angle:.6g} rad (quaternion "
                          f"{qx:g}, {qy:g}, {qz:g}, {qw:g}); only axis-aligned grids are "
                          "supported")
    d = data.reshape(h, w)  # row-major from the bottom row, as OccupancyGrid
    known = (d >= 0) & (d <= 100)
    if lethal is None:
        values = np.where(known, d / 100.0, unknown_w)
    else:  # a costmap: only lethal costs are obstacles (the margin replaces the inflation)
        values = np.where(known, (d >= lethal).astype(np.float64), unknown_w)
    try:
        return OccupancyGrid(values, res, (x0, y0))
    except InputError as exc:
        raise _fail(path, f"topic {topic}: {exc}") from None


def _tf_edges(msgs: Iterable[tuple[int, Any]]) -> _Edges:
    """child -> (parent, [(stamp ns, (x, y, z, qx, qy, qz, qw))]) of every transform in
    TFMessages."""
    edges: _Edges = {}
    for _, m in msgs:
        for tr in m.transforms:
            child = str(tr.child_frame_id).lstrip("/")
            parent = str(tr.header.frame_id).lstrip("/")
            if child not in edges or edges[child][0] != parent:
                edges[child] = (parent, [])  # a re-parented frame: the latest parent wins
            edges[child][1].append((_stamp_ns(tr.header), _pose7_of(tr.transform)))
    return edges


def _meta(src: Path, topics: Mapping[str, str], counts: Mapping[str, int],
          msgs: Mapping[str, list[tuple[int, Any]]]) -> tuple[dict[str, Any], dict[str, int]]:
    """Our metadata topic (if any) and the skipped message types with their counts."""
    skipped: dict[str, int] = {}
    for t, ty in topics.items():
        if ty not in KNOWN_TYPES:
            skipped[ty or "?"] = skipped.get(ty or "?", 0) + counts.get(t, 0)
    meta: dict[str, Any] = {}
    if msgs.get(META_TOPIC):
        try:
            meta = dict(json.loads(str(msgs[META_TOPIC][-1][1].data)))
        except (ValueError, TypeError):
            logger.warning("%s: topic %s: not our metadata, ignored", src, META_TOPIC)
    for k, v in dict(meta.get("skipped", {})).items():
        skipped[str(k)] = skipped.get(str(k), 0) + int(v)
    return meta, skipped


def _path_of(src: Path, topic: str, m: Any) -> FloatArray:
    """The ``(N, 2)`` points of a ``nav_msgs/Path``; non-finite ones are refused."""
    xy = np.array([[p.pose.position.x, p.pose.position.y] for p in m.poses],
                  dtype=np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(xy)):
        k = int(np.flatnonzero(~np.isfinite(xy).all(axis=1))[0])
        raise _fail(src, f"topic {topic}: path pose {k} is not finite ({xy[k].tolist()})")
    return xy


def _odom_poses(src: Path, topic: str, om: list[tuple[int, Any]], at: NDArray[np.int64]
                ) -> tuple[_Track, FloatArray, str]:
    """The poses of the Odometry topic's child frame at the stamps ``at`` (interpolated), the
    raw odometry ``(k, 4)`` and the child frame."""
    if not om:
        raise _fail(src, f"topic {topic}: no messages")
    ost = np.array([_stamp_ns(m.header) for _, m in om], dtype=np.int64)
    raw7 = np.array([_pose7_of(m.pose.pose) for _, m in om], dtype=np.float64).reshape(-1, 7)
    order = np.argsort(ost, kind="stable")
    ost, raw7 = ost[order], raw7[order]
    odometry = np.column_stack([[_stamp_s(om[i][1].header) for i in order], _planar(raw7)])
    n_out = int(((at < ost[0]) | (at > ost[-1])).sum())
    if n_out:
        logger.warning("%s: %d scans outside the time span of %s; their pose is the nearest end",
                       src, n_out, topic)
    return _track(ost, raw7, at), odometry, str(om[0][1].child_frame_id).lstrip("/")


def _tf_or_odom(src: Path, edges: _Edges, frame: str, at: NDArray[np.int64], odom_t: str | None,
                msgs: Mapping[str, list[tuple[int, Any]]], use_tf: bool,
                off3: tuple[float, float, float], *, given: bool
                ) -> tuple[_Track | None, FloatArray, str]:
    """The laser's track from tf (when ``use_tf``) or else the Odometry topic ``odom_t``, the
    raw odometry and the pose source; ``None`` when neither gives it."""
    track: _Track | None = None
    odometry, source = np.zeros((0, 4)), ""

    def no_offset(base: str) -> None:
        if not given:
            logger.warning("%s: poses from %s: the laser %r is assumed at the origin of %r (no "
                           "tf %s->%s, no base-to-laser offset given)", src, source, frame, base,
                           base, frame)

    if use_tf:
        target = frame if frame in edges else next((b for b in _BASE_FRAMES if b in edges), None)
        chain = _chain(edges, target) if target is not None else []
        if chain and chain[0] not in _BASE_FRAMES:  # a tree rooted at the base has no world pose
            track = _chain_track(edges, chain, at)
            source = "tf:" + "->".join(chain)
            if chain[-1] != frame:  # the chain ends at a base frame
                track = _with_offset(track, off3)
                source += f"+base_to_laser->{frame}"
                no_offset(chain[-1])
            elif given:
                logger.warning("%s: the base-to-laser offset given is not used: tf gives %s",
                               src, source[3:])
    if track is None and odom_t is not None:
        track, odometry, child = _odom_poses(src, odom_t, msgs[odom_t], at)
        source = f"odom:{odom_t}"
        if child != frame:
            chain = _chain(edges, frame)
            if child in chain[:-1]:  # tf gives the laser's pose on the odometry's frame
                sub = chain[chain.index(child):]
                track = track.then(_chain_track(edges, sub, at))
                source += "+tf:" + "->".join(sub)
                if given:
                    logger.warning("%s: the base-to-laser offset given is not used: tf gives "
                                   "%s", src, "->".join(sub))
            else:
                track = _with_offset(track, off3)
                no_offset(child or "?")
        elif given:
            logger.warning("%s: the base-to-laser offset given is not used: %s gives the laser "
                           "frame %r", src, odom_t, frame)
    return track, odometry, source


def _own_poses(src: Path, scan_t: str, rec: NDArray[np.int64],
               msgs: Mapping[str, list[tuple[int, Any]]]
               ) -> tuple[FloatArray, list[float], FloatArray] | None:
    """The poses, stamps and raw odometry of our own topics (a bag of :func:`write_bag`) for
    the scans recorded at ``rec``; None when the bag has none that match them."""
    own_pose, own_stamp = msgs.get(POSE_TOPIC, []), msgs.get(STAMP_TOPIC, [])
    if not (own_pose and len(own_pose) == len(rec) == len(own_stamp)):
        return None
    if not [t for t, _ in own_pose] == rec.tolist() == [t for t, _ in own_stamp]:
        logger.warning("%s: topics %s and %s do not match %s; ignored", src, POSE_TOPIC,
                       STAMP_TOPIC, scan_t)
        return None
    odometry = np.zeros((0, 4))
    if msgs.get(RAW_ODOM_TOPIC):
        raw = np.asarray(msgs[RAW_ODOM_TOPIC][-1][1].data, dtype=np.float64)
        if raw.size % 4 == 0:
            odometry = raw.reshape(-1, 4).copy()
    return (np.array([[m.x, m.y, m.theta] for _, m in own_pose], dtype=np.float64),
            [float(m.data) for _, m in own_stamp], odometry)


def _placement_unused(src: Path, laser_frame: str | None, scan_frame: str, offset: bool) -> None:
    """Warn of a laser frame or offset given for a bag of :func:`write_bag`: not used."""
    why = f"the poses on {POSE_TOPIC} are the laser's (a bag rvp wrote)"
    if offset:
        logger.warning("%s: the base-to-laser offset given is not used: %s", src, why)
    if laser_frame and laser_frame != scan_frame:
        logger.warning("%s: the laser frame %r given is not used: %s, of the scans' frame %r",
                       src, laser_frame, why, scan_frame)


def _scans(src: Path, topic: str, scan_msgs: list[tuple[int, Any]], poses: FloatArray,
           stamps: list[float], meta: dict[str, Any], mirrored: BoolArray) -> list[Scan]:
    """The :class:`Scan` of every LaserScan message, with its pose (heading canonical).

    A ``mirrored`` scan (an upside-down laser) is stored as the level scan it is: its beam at
    ``theta`` in the laser frame points at ``-theta`` from the laser's x axis, so the ranges are
    reversed and ``angle_min`` becomes ``-(angle_min + (n - 1) angle_increment)`` (rounded to
    float32 as every reader's), the increment unchanged.
    """
    kinds: list[str] = []
    for kind, n in meta.get("kinds", []):
        kinds += [str(kind)] * int(n)
    if len(kinds) != len(scan_msgs):
        kinds = ["LaserScan"] * len(scan_msgs)
    scans = []
    for k, (_, m) in enumerate(scan_msgs):
        pose = np.array([poses[k, 0], poses[k, 1], canonical_yaw(float(poses[k, 2]))])
        if not np.all(np.isfinite(pose)):
            raise _fail(src, f"topic {topic}: scan {k}: pose is not finite")
        amin, inc = float(m.angle_min), float(m.angle_increment)
        ranges = np.asarray(m.ranges, dtype=np.float32).astype(np.float64)
        why = scan_fault(amin, inc, float(m.range_min), float(m.range_max), len(ranges))
        if why is not None:
            raise _fail(src, f"topic {topic}: scan {k}: {why}")
        if mirrored[k]:
            amin = float(np.float32(-(amin + (len(ranges) - 1) * inc)))
            ranges = ranges[::-1].copy()
        scans.append(Scan(index=k, stamp=stamps[k], pose=pose, angle_min=amin,
                          angle_increment=inc, ranges=ranges,
                          range_min=float(m.range_min), range_max=float(m.range_max),
                          kind=kinds[k]))
    return scans


def _laser_log(src: Path, topics: Mapping[str, str], msgs: Mapping[str, list[tuple[int, Any]]],
               scan_t: str, meta: dict[str, Any], skipped: dict[str, int], *,
               odom_topic: str | None, chosen_odom: str | None, tf: bool,
               laser_frame: str | None, base_to_laser: tuple[float, float, float] | None,
               off3: tuple[float, float, float]) -> tuple[LaserLog, str]:
    """The scans of topic ``scan_t`` with their poses, and their pose source (:func:`read_bag`)."""
    scan_msgs = msgs[scan_t]
    if not scan_msgs:
        raise _fail(src, f"topic {scan_t}: no messages")
    rec = np.array([ts for ts, _ in scan_msgs], dtype=np.int64)
    hdr_ns = np.array([_stamp_ns(m.header) for _, m in scan_msgs], dtype=np.int64)
    stamps = [_stamp_s(m.header) for _, m in scan_msgs]
    zero = len(hdr_ns) > 1 and not hdr_ns.any()
    if zero:
        hdr_ns = rec.copy()
        stamps = [_seconds(int(t // _NS), int(t % _NS)) for t in rec]
    scan_frame = str(scan_msgs[0][1].header.frame_id).lstrip("/") or "laser"
    frame = laser_frame or scan_frame

    poses: FloatArray | None = None
    mirrored = np.zeros(len(scan_msgs), dtype=bool)
    track: _Track | None = None
    odometry = np.zeros((0, 4))
    source = ""
    own = None if odom_topic is not None else _own_poses(src, scan_t, rec, msgs)
    if own is not None:
        poses, stamps, odometry = own
        source = "rvp"
        _placement_unused(src, laser_frame, scan_frame, base_to_laser is not None)
    if zero and source != "rvp":  # our own bags keep the log's stamps, zero or not
        logger.warning("%s: topic %s: every header stamp is zero; using the record times", src, scan_t)
    if poses is None:
        edges = (_tf_edges(m for t, ty in topics.items() if ty == TF for m in msgs.get(t, []))
                 if tf else {})
        track, odometry, source = _tf_or_odom(src, edges, frame, hdr_ns, chosen_odom, msgs,
                                              odom_topic is None and tf, off3,
                                              given=base_to_laser is not None)
    if track is not None:
        poses, mirrored = _laser_poses(src, scan_t, frame, track)
    if poses is None:
        what = f"no tf chain to frame {frame!r}" if tf else "tf disabled"
        odoms = sorted(t for t, ty in topics.items() if ty == ODOM)
        odo = (f"nav_msgs/Odometry topics {', '.join(odoms)}: give odom_topic" if odoms
               else "no nav_msgs/Odometry topic")
        raise _fail(src, f"topic {scan_t}: no pose source (no {POSE_TOPIC}, {what}, {odo})")

    read = _scans(src, scan_t, scan_msgs, poses, stamps, meta, mirrored)
    params = {str(k): str(v) for k, v in dict(meta.get("params", {})).items()}
    return (LaserLog(source=os.fspath(src), scans=tuple(read), odometry=odometry,
                     params=params, skipped=skipped, pose_source=source), source)


def read_bag(
    path: PathArg,
    *,
    scan_topic: str | None = None,
    odom_topic: str | None = None,
    tf: bool = True,
    laser_frame: str | None = None,
    base_to_laser: tuple[float, float, float] | None = None,
    path_topic: str | None = None,
    grid_topic: str | None = None,
    unknown: str | float = "occupied",
    lethal_cost: int | None = None,
    scans: bool = True,
) -> BagData:
    """Read the laser scans, their poses, paths and grids of a ROS 1 or ROS 2 bag.

    Parameters
    ----------
    path : path-like
        A ROS 1 ``.bag`` file, a ROS 2 bag folder (with ``metadata.yaml``), or a bare ROS 2
        ``.db3`` / ``.mcap`` file.
    scan_topic : str, optional
        The ``sensor_msgs/LaserScan`` topic; by default the bag's only one.
    odom_topic : str, optional
        Take the poses from this ``nav_msgs/Odometry`` topic (see the module's pose order).
    tf : bool, default True
        Allow ``/tf`` and ``/tf_static`` as the pose source.
    laser_frame : str, optional
        The laser's tf frame; by default the ``frame_id`` of the first scan (or ``laser``).
    base_to_laser : (x, y, yaw), optional
        The laser's fixed pose on the robot base [m, m, rad], applied when the pose source
        gives the base (a tf chain ending at a base frame, an Odometry of another child frame
        that tf does not link to the laser frame). Not given there: the laser is taken to be
        at the base's origin, with a warning. Given where the poses are the laser's (tf or an
        Odometry of the laser frame, a bag of :func:`write_bag`), it is not used, with a
        warning; so is a ``laser_frame`` other than the scans' in a bag of :func:`write_bag`.
    path_topic, grid_topic : str, optional
        The ``nav_msgs/Path`` and ``nav_msgs/OccupancyGrid`` topics; by default the only one
        (``/rvp/local_path`` among several in a bag of :func:`write_bag`); none is read when
        there are several and no choice.
    unknown : {"occupied", "free"} or float, default "occupied"
        Weight of the unknown grid cells (-1), as in :func:`~rvp_pymunk.maps.read_ros_yaml`.
    scans : bool, default True
        Read the laser scans and their poses. Without them (``False``, or a bag with grids
        or paths and no LaserScan topic, as a nav2 recording of ``/map`` and ``/plan``)
        ``log`` has no scans and no pose source is needed.
    lethal_cost : int, optional
        For a costmap (nav2's inflated ``nav_msgs/OccupancyGrid``): only cells of at least
        this cost (0-100) are obstacles, of weight 1, the others free; the planner's
        ``safety_margin`` then stands for the inflation. By default every cost ``c > 0`` is an
        obstacle of weight ``c / 100`` (a map_server map), so an inflation band is an
        obstacle too and the margin comes on top of it.

    Returns
    -------
    BagData

    Raises
    ------
    InputError
        A missing or unreadable bag, no or several LaserScan topics, no pose source, a bad
        message; one line naming the file and the topic.
    """
    src = Path(path)
    unknown_w = _unknown_weight(unknown, src)
    off3 = _offset(src, base_to_laser)
    if lethal_cost is not None and (isinstance(lethal_cost, bool | np.bool_) or not (
            isinstance(lethal_cost, int | np.integer) and 1 <= lethal_cost <= 100)):
        raise _fail(src, f"lethal_cost: expected an integer cost 1 to 100, got {lethal_cost!r}")
    if not src.exists():
        raise _fail(src, "bag not found")
    if src.is_dir() and not (src / "metadata.yaml").is_file():
        raise _fail(src, "not a ROS 2 bag folder (no metadata.yaml)")
    if src.is_dir() and src.suffix == ".bag":  # rosbags opens any *.bag as a ROS 1 bag file
        raise _fail(src, f"a ROS 2 bag folder named like a ROS 1 bag file, which the bag reader "
                         f"opens as one; rename the folder to {src.with_suffix('').name}")

    chosen: dict[str, str | None] = {}

    def choose(topics: Mapping[str, str]) -> set[str]:
        # maps and plans alone only when the bag has no LaserScan at all (several: choose)
        alone = SCAN not in topics.values() and bool({GRID, PATH} & set(topics.values()))
        chosen["scan"] = (_pick(src, topics, SCAN, scan_topic, "scan_topic",
                                required=scan_topic is not None or not alone) if scans else None)
        chosen["odom"] = (_pick(src, topics, ODOM, odom_topic, "odom_topic", required=False)
                          if odom_topic is not None or sum(t == ODOM for t in topics.values()) == 1
                          else None)
        chosen["path"] = _pick(src, topics, PATH, path_topic, "path_topic", required=False,
                               prefer=LOCAL_PATH_TOPIC)
        chosen["grid"] = _pick(src, topics, GRID, grid_topic, "grid_topic", required=False)
        want = {t for t in chosen.values() if t is not None}
        own = {POSE_TOPIC: POSE2D, STAMP_TOPIC: FLOAT64, RAW_ODOM_TOPIC: FLOAT64_ARRAY,
               META_TOPIC: STRING}
        want |= {t for t, ty in own.items() if topics.get(t) == ty}
        if tf:
            want |= {t for t, ty in topics.items() if ty == TF}
        return want

    topics, counts, msgs = _read_messages(src, choose)
    scan_t = chosen["scan"]
    meta, skipped = _meta(src, topics, counts, msgs)

    if scan_t is None:  # maps and plans only (a nav2 recording, or scans=False)
        source = ""
        laser_log = LaserLog(source=os.fspath(src), scans=(), skipped=skipped)
    else:
        laser_log, source = _laser_log(src, topics, msgs, scan_t, meta, skipped,
                                       odom_topic=odom_topic, chosen_odom=chosen["odom"], tf=tf,
                                       laser_frame=laser_frame, base_to_laser=base_to_laser,
                                       off3=off3)

    paths, path_frame = _paths(src, chosen["path"], msgs)
    grids = ([] if chosen["grid"] is None else
             [(_stamp_s(m.header), _grid_of(src, chosen["grid"], m, unknown_w, lethal_cost))
              for _, m in msgs[chosen["grid"]]])
    logger.info("%s: %d scans from %s, poses from %s, %d paths, %d grids", src,
                len(laser_log.scans), scan_t, source, len(paths), len(grids))
    return BagData(log=laser_log, paths=paths, grids=grids, topics=dict(topics), pose_source=source,
                   world_frame=_world_frame(source, chosen["odom"], msgs), path_frame=path_frame)


def _world_frame(source: str, odom_t: str | None, msgs: Mapping[str, list[tuple[int, Any]]]
                 ) -> str:
    """The frame of the poses of ``source`` (:attr:`BagData.pose_source`)."""
    if source == "rvp":
        return "map"  # write_bag's frame
    if source.startswith("tf:"):
        return source[3:].split("->", 1)[0]
    if source.startswith("odom:") and odom_t is not None and msgs.get(odom_t):
        return str(msgs[odom_t][0][1].header.frame_id).lstrip("/")
    return ""


def _paths(src: Path, topic: str | None, msgs: Mapping[str, list[tuple[int, Any]]]
           ) -> tuple[list[tuple[float, FloatArray]], str]:
    """``(stamp, points)`` of every message of the Path ``topic`` and their one ``frame_id``
    (paths in several frames are refused)."""
    if topic is None or not msgs.get(topic):
        return [], ""
    frames = sorted({str(m.header.frame_id).lstrip("/") for _, m in msgs[topic]})
    if len(frames) > 1:
        raise _fail(src, f"topic {topic}: its paths are in several frames ({', '.join(frames)})")
    stamps = [_stamp_s(m.header) for _, m in msgs[topic]]
    if len(stamps) > 1 and not any(stamps):
        logger.warning("%s: topic %s: every header stamp is zero; using the record times", src,
                       topic)
        stamps = [_seconds(int(t // _NS), int(t % _NS)) for t, _ in msgs[topic]]
    return ([(t, _path_of(src, topic, m)) for t, (_, m) in zip(stamps, msgs[topic], strict=True)],
            frames[0])


def read_laser_bag(path: PathArg, **kw: Any) -> LaserLog:
    """The :class:`LaserLog` of :func:`read_bag` (same keywords)."""
    return read_bag(path, **kw).log


# -- writing ------------------------------------------------------------------------------------
