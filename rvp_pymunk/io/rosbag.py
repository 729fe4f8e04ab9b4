"""ROS bags: laser scans, poses, costmaps and paths in; a :class:`LaserLog` out as a ROS 2 bag.

:func:`read_bag` reads ROS 1 (``.bag``) and ROS 2 bags (a folder with ``metadata.yaml``, or a
bare ``.db3`` / ``.mcap`` file) through the pure-Python ``rosbags`` library, no ROS install
needed:

* ``sensor_msgs/LaserScan`` -> :class:`~rvp_pymunk.io.laser.Scan` (NaN and inf are no return);
  a malformed scan (no ranges, angles not finite, an ``angle_increment`` of 0 for several
  beams, range limits that hold no return: :func:`~rvp_pymunk.io.laser.scan_fault`) is
  dropped and counted in :attr:`LaserLog.skipped` (:data:`MALFORMED`), with a warning naming
  the topic and how many; a topic of malformed scans only is refused;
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
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._shared.types import BoolArray, FloatArray
from ..core.environment import MAX_CELLS, OccupancyGrid
from ..errors import InputError
from ._bag_poses import (
    NO_POSE,
    _Where,
    own_poses,
    placement_unused,
    scan_poses,
    tf_edges,
    tf_topics,
    warn_record_times,
    zero_stamped,
)
from ._bagmsg import (
    _NS,
    FLOAT64,
    FLOAT64_ARRAY,
    GRID,
    KNOWN_TYPES,
    LOCAL_PATH_TOPIC,
    META_TOPIC,
    ODOM,
    PATH,
    POSE2D,
    POSE_TOPIC,
    RAW_ODOM_TOPIC,
    SCAN,
    STAMP_TOPIC,
    STRING,
    PathArg,
    _fail,
    _pose7_of,
    _seconds,
    _stamp_ns,
    _stamp_s,
    _why,
)
from ._frames import (
    LEVEL_TOLERANCE_DEG,  # noqa: F401 (the readers' bound, rosbag.LEVEL_TOLERANCE_DEG)
    _offset,
)
from .laser import LaserLog, Scan, canonical_yaw, scan_fault
from .mapfile import unknown_weight as _unknown_weight

__all__ = ["MALFORMED", "BagData", "read_bag", "read_laser_bag"]

logger = logging.getLogger(__name__)
#: The key of :attr:`LaserLog.skipped` counting the malformed LaserScans dropped.
MALFORMED = "sensor_msgs/msg/LaserScan (malformed)"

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

    return get_typestore(Stores.ROS1_NOETIC if path.suffix.lower() == ".bag"
                         else Stores.ROS2_HUMBLE)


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


def _unrun(runs: Any, n: int, kind: Callable[[Any], Any]) -> list[Any] | None:
    """The ``n`` values of the meta topic's runs ``[[value, count], ...]``, or None when
    they are missing, malformed or of another length (a bag not all of write_bag's)."""
    out: list[Any] = []
    try:
        for value, count in runs:
            c = int(count)
            if not 0 <= c <= n - len(out):
                return None
            out += [kind(value)] * c
    except (TypeError, ValueError, OverflowError):
        return None
    return out if len(out) == n else None


def _scans(src: Path, topic: str, scan_msgs: list[tuple[int, Any]], poses: FloatArray,
           stamps: list[float], meta: dict[str, Any], mirrored: BoolArray, keep: BoolArray,
           frames: list[str] | None) -> tuple[list[Scan], list[tuple[int, str]]]:
    """The :class:`Scan` of every well-formed LaserScan message to ``keep``, with its pose
    (heading canonical), its index among all the topic's messages and its laser frame:
    ``frames``, or in a bag of write_bag (``frames`` None) the scan's own, kept in the meta
    topic; and ``(index, why)`` of the malformed ones (:func:`~rvp_pymunk.io.laser.scan_fault`).

    A ``mirrored`` scan (an upside-down laser) is stored as the level scan it is: its beam at
    ``theta`` in the laser frame points at ``-theta`` from the laser's x axis, so the ranges are
    reversed and ``angle_min`` becomes ``-(angle_min + (n - 1) angle_increment)`` (rounded to
    float32 as every reader's), the increment unchanged.
    """
    kinds = _unrun(meta.get("kinds"), len(scan_msgs), str) or ["LaserScan"] * len(scan_msgs)
    # a bag of write_bag keeps each scan's own range_max (its LaserScans may show a smaller)
    maxes = _unrun(meta.get("range_max"), len(scan_msgs), float)
    if frames is None:
        frames = _unrun(meta.get("frames"), len(scan_msgs), str) or [""] * len(scan_msgs)
    scans, bad = [], []
    for k, (_, m) in enumerate(scan_msgs):
        if not keep[k]:
            continue
        amin, inc = float(m.angle_min), float(m.angle_increment)
        rmax = float(m.range_max) if maxes is None else maxes[k]
        ranges = np.asarray(m.ranges, dtype=np.float32).astype(np.float64)
        why = scan_fault(amin, inc, float(m.range_min), rmax, len(ranges))
        if why is not None:
            bad.append((k, why))
            continue
        pose = np.array([poses[k, 0], poses[k, 1], canonical_yaw(float(poses[k, 2]))])
        if not np.all(np.isfinite(pose)):
            raise _fail(src, f"topic {topic}: scan {k}: pose is not finite")
        if mirrored[k]:
            amin = float(np.float32(-(amin + (len(ranges) - 1) * inc)))
            ranges = ranges[::-1].copy()
        scans.append(Scan(index=k, stamp=stamps[k], pose=pose, angle_min=amin,
                          angle_increment=inc, ranges=ranges,
                          range_min=float(m.range_min), range_max=rmax, kind=kinds[k],
                          frame_id=frames[k]))
    return scans, bad


def _drop_malformed(src: Path, topic: str, bad: list[tuple[int, str]], read: list[Scan],
                    n: int, skipped: dict[str, int]) -> None:
    """Count the malformed scans ``bad`` of ``topic`` (of ``n``) in ``skipped``, with a
    warning; raise when no scan is ``read`` besides them."""
    if not bad:
        return
    k, why = bad[0]
    if not read and len(bad) == n:
        raise _fail(src, f"topic {topic}: every scan is malformed ({n} of {n}; scan {k}: {why})")
    if not read:  # the others lie outside the poses' time span
        raise _fail(src, f"topic {topic}: no scan is left: {len(bad)} malformed, {n - len(bad)} "
                         f"without a pose ({n} in all; scan {k}: {why})")
    skipped[MALFORMED] = len(bad)
    logger.warning("%s: topic %s: %d of %d scans are malformed and dropped (the first, scan "
                   "%d: %s)", src, topic, len(bad), n, k, why)


def _laser_log(src: Path, topics: Mapping[str, str], msgs: Mapping[str, list[tuple[int, Any]]],
               scan_t: str, meta: dict[str, Any], skipped: dict[str, int], *,
               odom_topic: str | None, chosen_odom: str | None, tf: bool, tf_t: list[str],
               laser_frame: str | None, base_to_laser: tuple[float, float, float] | None,
               off3: tuple[float, float, float], root: str | None) -> tuple[LaserLog, str]:
    """The scans of topic ``scan_t`` with their poses, and their pose source (:func:`read_bag`)."""
    scan_msgs = msgs[scan_t]
    if not scan_msgs:
        raise _fail(src, f"topic {scan_t}: no messages")
    rec = np.array([ts for ts, _ in scan_msgs], dtype=np.int64)
    hdr_ns = np.array([_stamp_ns(m.header) for _, m in scan_msgs], dtype=np.int64)
    stamps = [_stamp_s(m.header) for _, m in scan_msgs]
    zero = zero_stamped(src, scan_t, hdr_ns, warn=False)  # warned below: not for our own bags
    if zero:
        hdr_ns = rec.copy()
        stamps = [_seconds(int(t // _NS), int(t % _NS)) for t in rec]
    frames = [str(m.header.frame_id).lstrip("/") or "laser" for _, m in scan_msgs]
    n = len(scan_msgs)
    covered = np.ones(n, dtype=bool)
    own = None if odom_topic is not None else own_poses(src, scan_t, rec, msgs)
    if laser_frame and len(set(frames)) > 1 and own is None:  # our own bags need no frame
        raise _fail(src, f"topic {scan_t}: its scans are in {len(set(frames))} laser frames "
                         f"({', '.join(dict.fromkeys(frames))}); without laser_frame each is "
                         "placed by its own")
    if own is not None:
        poses, stamps, odometry = own
        mirrored = np.zeros(n, dtype=bool)
        source = "rvp"
        placement_unused(src, laser_frame, frames[0], base_to_laser is not None)
    else:
        if zero:  # our own bags keep the log's stamps, zero or not
            warn_record_times(src, scan_t)
        edges, static = tf_edges(src, msgs, tf_t) if tf else ({}, frozenset())
        where = _Where(edges=edges, static=static, odom_t=chosen_odom,
                       use_tf=odom_topic is None and tf, off3=off3,
                       given=base_to_laser is not None, explicit=bool(laser_frame), root=root)
        poses, mirrored, covered, odometry, source = scan_poses(
            src, scan_t, [laser_frame] * n if laser_frame else frames, hdr_ns, topics, msgs,
            where)
        if not covered.any():
            raise _fail(src, f"topic {scan_t}: no scan lies in the time span of its poses "
                             f"({source}): a transform on /tf, or an Odometry, gives a pose "
                             "only between its first and last stamp; it is not extrapolated")
        if not covered.all():
            skipped[NO_POSE] = int((~covered).sum())
            logger.warning("%s: topic %s: %d of %d scans lie outside the time span of their "
                           "poses (%s) and are dropped: poses are not extrapolated", src, scan_t,
                           skipped[NO_POSE], n, source)

    placed = None if own is not None else [laser_frame] * n if laser_frame else frames
    read, bad = _scans(src, scan_t, scan_msgs, poses, stamps, meta, mirrored, covered, placed)
    _drop_malformed(src, scan_t, bad, read, n, skipped)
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
    tf_t: list[str] = []
    laser_frame = laser_frame.lstrip("/") if laser_frame else laser_frame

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
        if tf and chosen["scan"] is not None:
            tf_t[:] = tf_topics(src, topics, chosen["scan"])
            want |= set(tf_t)
        return want

    topics, counts, msgs = _read_messages(src, choose)
    scan_t = chosen["scan"]
    meta, skipped = _meta(src, topics, counts, msgs)

    paths, path_frame = _paths(src, chosen["path"], msgs)
    if scan_t is None:  # maps and plans only (a nav2 recording, or scans=False)
        source = ""
        laser_log = LaserLog(source=os.fspath(src), scans=(), skipped=skipped)
    else:
        laser_log, source = _laser_log(src, topics, msgs, scan_t, meta, skipped,
                                       odom_topic=odom_topic, chosen_odom=chosen["odom"], tf=tf,
                                       tf_t=tf_t, laser_frame=laser_frame,
                                       base_to_laser=base_to_laser, off3=off3,
                                       root=(path_frame or None) if path_topic else None)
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
    if zero_stamped(src, topic, stamps):
        stamps = [_seconds(int(t // _NS), int(t % _NS)) for t, _ in msgs[topic]]
    return ([(t, _path_of(src, topic, m)) for t, (_, m) in zip(stamps, msgs[topic], strict=True)],
            frames[0])


def read_laser_bag(path: PathArg, **kw: Any) -> LaserLog:
    """The :class:`LaserLog` of :func:`read_bag` (same keywords)."""
    return read_bag(path, **kw).log


# -- writing ------------------------------------------------------------------------------------
