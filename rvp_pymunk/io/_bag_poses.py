"""Where the laser was at each scan of a bag, for :func:`rvp_pymunk.io.rosbag.read_bag`.

The sources, in :func:`read_bag`'s order: our own pose topics (a bag of ``write_bag``), tf (the
chain from the world to each scan's own laser frame, on the tf topics of the scan topic's
namespace), ``nav_msgs/Odometry``. A scan outside the time span of a moving transform or
odometry it needs has no pose (tf2 does not extrapolate either): it is dropped and counted.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._shared.types import BoolArray, FloatArray
from ._bagmsg import (
    ODOM,
    POSE_TOPIC,
    RAW_ODOM_TOPIC,
    STAMP_TOPIC,
    TF,
    _bad_quaternion,
    _fail,
    _pose7_of,
    _stamp_ns,
    _stamp_s,
)
from ._frames import _chain, _chain_track, _Edges, _laser_poses, _planar, _Track, _track, _with_offset

logger = logging.getLogger("rvp_pymunk.io.rosbag")  # the reader's messages, under its name

_BASE_FRAMES = ("base_link", "base_footprint", "base")
#: The key of :attr:`LaserLog.skipped` counting the scans dropped for want of a pose.
NO_POSE = "sensor_msgs/msg/LaserScan (outside its poses' time span)"


def _namespace(topic: str) -> str:
    """``/robot1/tf`` -> ``/robot1``; ``/tf`` and ``tf`` -> ``""``."""
    return ("/" + topic.strip("/")).rsplit("/", 1)[0]


def tf_topics(src: Path, topics: Mapping[str, str], scan_t: str) -> list[str]:
    """The tf topics that can place the scans of ``scan_t``: those in its namespace or one above
    it (``/robot1/scan``: ``/robot1/tf``, ``/robot1/tf_static``, ``/tf``), not another robot's
    (``/robot2/tf``); all of them when the scans are not namespaced and the other tf topics
    are all of one namespace (one robot whose tf is namespaced and its scans are not)."""
    have = sorted(t for t, ty in topics.items() if ty == TF)
    ns = _namespace(scan_t)
    mine = [t for t in have if _namespace(t) in ("", ns) or ns.startswith(_namespace(t) + "/")]
    if not ns and len({_namespace(t) for t in have if t not in mine}) == 1:
        mine = have  # scans not namespaced beside one robot's namespaced tf
    if len(mine) < len(have):
        logger.info("%s: tf of %s from %s; %s left out (another namespace)", src, scan_t,
                    ", ".join(mine) or "no topic", ", ".join(t for t in have if t not in mine))
    return mine


def zero_stamped(src: Path, topic: str, stamps: list[int] | list[float] | NDArray[np.int64],
                 what: str = "header stamp", *, warn: bool = True) -> bool:
    """Whether every one of a topic's (several) ``stamps`` is zero: a driver that stamps
    nothing. Its messages are then timed by their record times, and (``warn``) a warning
    says so (:func:`warn_record_times`)."""
    zero = len(stamps) > 1 and not any(np.asarray(stamps) != 0)
    if zero and warn:
        warn_record_times(src, topic, what)
    return zero


def warn_record_times(src: Path, topic: str, what: str = "header stamp") -> None:
    """Warn that ``topic``'s messages are timed by their record times, every ``what`` being
    zero."""
    logger.warning("%s: topic %s: every %s is zero; using the record times", src, topic, what)


def tf_edges(src: Path, msgs: Mapping[str, list[tuple[int, Any]]], topics: list[str]
             ) -> tuple[_Edges, frozenset[str]]:
    """child -> (parent, [(stamp ns, (x, y, z, qx, qy, qz, qw))]) of every transform on the tf
    ``topics``, and the static frames: those on ``tf_static`` topics only, which hold at
    every time with their latest value (as tf2's do). A frame on topics of two namespaces (a
    robot's own ``/robot1/tf`` and ``/tf``) is taken from the deeper one, with a warning; a
    topic whose stamps are all zero is timed by its record times (as the scans are); a
    transform that is no pose is refused."""
    edges: _Edges = {}
    depth: dict[str, int] = {}
    dynamic: set[str] = set()
    for topic in sorted(topics, key=lambda t: -_namespace(t).count("/")):
        d = _namespace(topic).count("/")
        shadowed: set[str] = set()
        static = topic.rstrip("/").endswith("tf_static")
        stamped = msgs.get(topic, [])
        zero = not static and zero_stamped(
            src, topic, [_stamp_ns(tr.header) for _, m in stamped for tr in m.transforms],
            "transform's stamp")
        for ts, m in stamped:
            for tr in m.transforms:
                child = str(tr.child_frame_id).lstrip("/")
                parent = str(tr.header.frame_id).lstrip("/")
                if depth.setdefault(child, d) != d:
                    shadowed.add(child)
                    continue
                p7 = _pose7_of(tr.transform)
                if _bad_quaternion(p7):
                    raise _fail(src, f"topic {topic}: transform {parent}->{child} is no pose "
                                     f"({', '.join(f'{v:g}' for v in p7)})")
                if child not in edges or edges[child][0] != parent:
                    edges[child] = (parent, [])  # a re-parented frame: the latest parent wins
                if static and child not in dynamic:  # the latest value of a static one
                    edges[child][1][:] = [(_stamp_ns(tr.header), p7)]
                else:
                    dynamic.add(child)
                    edges[child][1].append((ts if zero else _stamp_ns(tr.header), p7))
        if shadowed:
            logger.warning("%s: topic %s: frames %s are on a tf topic of a deeper namespace too; "
                           "that one is used", src, topic, ", ".join(sorted(shadowed)))
    return edges, frozenset(set(edges) - dynamic)


def _odom_poses(src: Path, topic: str, om: list[tuple[int, Any]], at: NDArray[np.int64]
                ) -> tuple[_Track, FloatArray, str]:
    """The poses of the Odometry topic's child frame at the stamps ``at`` (interpolated), the
    raw odometry ``(k, 4)`` and the child frame."""
    if not om:
        raise _fail(src, f"topic {topic}: no messages")
    ost = np.array([_stamp_ns(m.header) for _, m in om], dtype=np.int64)
    p7s = [_pose7_of(m.pose.pose) for _, m in om]
    bad = next((k for k, p in enumerate(p7s) if _bad_quaternion(p)), None)
    if bad is not None:
        raise _fail(src, f"topic {topic}: message {bad}: the pose is no pose "
                         f"({', '.join(f'{v:g}' for v in p7s[bad])})")
    raw7 = np.array(p7s, dtype=np.float64).reshape(-1, 7)
    order = np.argsort(ost, kind="stable")
    ost, raw7 = ost[order], raw7[order]
    odometry = np.column_stack([[_stamp_s(om[i][1].header) for i in order], _planar(raw7)])
    return _track(ost, raw7, at), odometry, str(om[0][1].child_frame_id).lstrip("/")


@dataclass(frozen=True)
class _Where:
    """How to place one laser frame's scans (see :func:`read_bag`)."""

    edges: _Edges
    static: frozenset[str]  # the frames of static transforms
    odom_t: str | None  # the Odometry topic to fall back on
    use_tf: bool
    off3: tuple[float, float, float]
    given: bool  # base_to_laser given
    explicit: bool  # the laser frame named by the caller, not taken from the scans
    root: str | None  # express the poses in this frame when the tf chain passes it


def _tf_or_odom(src: Path, frame: str, at: NDArray[np.int64],
                msgs: Mapping[str, list[tuple[int, Any]]], w: _Where
                ) -> tuple[_Track | None, FloatArray, str]:
    """The laser's track from tf (when ``use_tf``) or else the Odometry topic ``odom_t``, the
    raw odometry and the pose source; ``None`` when neither gives it."""
    edges, odom_t = w.edges, w.odom_t
    track: _Track | None = None
    odometry, source = np.zeros((0, 4)), ""
    odom_child = (str(msgs[odom_t][0][1].child_frame_id).lstrip("/")
                  if odom_t is not None and msgs.get(odom_t) else None)
    if w.explicit and w.use_tf and frame not in edges and frame != odom_child and not w.given:
        known = sorted(edges) or ["none"]
        raise _fail(src, f"laser_frame {frame!r}: no tf transform has it as child frame "
                         f"(tf frames: {', '.join(known[:12])})"
                         + (f" and it is not the child frame of {odom_t}" if odom_t else ""))

    def no_offset(base: str) -> None:
        if not w.given:
            logger.warning("%s: poses from %s: the laser %r is assumed at the origin of %r (no "
                           "tf %s->%s, no base-to-laser offset given)", src, source, frame, base,
                           base, frame)

    if w.use_tf:
        target = frame if frame in edges else next((b for b in _BASE_FRAMES if b in edges), None)
        chain = _chain(edges, target) if target is not None else []
        if (w.root is not None and w.root in chain[:-1] and w.root not in _BASE_FRAMES
                and w.root != odom_child):
            chain = chain[chain.index(w.root):]  # the poses in the plans' frame
        # a tree rooted at the base, or at the frame an Odometry tracks, has no world pose;
        # nor has a chain of fixed transforms only when an Odometry topic is there to move it
        world = bool(chain) and chain[0] not in _BASE_FRAMES and chain[0] != odom_child
        if world and odom_child is not None and all(
                c in w.static or len({p for _, p in edges[c][1]}) == 1 for c in chain[1:]):
            logger.warning("%s: tf %s holds fixed transforms only; the poses are taken from %s",
                           src, "->".join(chain), odom_t)
            world = False
        if world:
            track = _chain_track(edges, chain, at, w.static)
            source = "tf:" + "->".join(chain)
            if chain[-1] != frame:  # the chain ends at a base frame
                track = _with_offset(track, w.off3)
                source += f"+base_to_laser->{frame}"
                no_offset(chain[-1])
            elif w.given:
                logger.warning("%s: the base-to-laser offset given is not used: tf gives %s",
                               src, source[3:])
    if track is None and odom_t is not None:
        track, odometry, child = _odom_poses(src, odom_t, msgs[odom_t], at)
        source = f"odom:{odom_t}"
        if child != frame:
            chain = _chain(edges, frame)
            if child in chain[:-1]:  # tf gives the laser's pose on the odometry's frame
                sub = chain[chain.index(child):]
                track = track.then(_chain_track(edges, sub, at, w.static))
                source += "+tf:" + "->".join(sub)
                if w.given:
                    logger.warning("%s: the base-to-laser offset given is not used: tf gives "
                                   "%s", src, "->".join(sub))
            else:
                track = _with_offset(track, w.off3)
                no_offset(child or "?")
        elif w.given:
            logger.warning("%s: the base-to-laser offset given is not used: %s gives the laser "
                           "frame %r", src, odom_t, frame)
    return track, odometry, source


def scan_poses(src: Path, scan_t: str, frames: list[str], at: NDArray[np.int64],
               topics: Mapping[str, str], msgs: Mapping[str, list[tuple[int, Any]]], w: _Where
               ) -> tuple[FloatArray, BoolArray, BoolArray, FloatArray, str]:
    """The planar laser pose of every scan, stamped ``at`` in laser frame ``frames[k]``: each
    frame's scans placed by their own frame. Returns the poses ``(n, 3)``, which scans are seen
    mirrored, which have a pose (the others are to be dropped), the raw odometry and the pose
    source (the sources of the frames joined by ``"; "`` when they differ)."""
    n = len(frames)
    poses, mirrored = np.zeros((n, 3)), np.zeros(n, dtype=bool)
    covered = np.zeros(n, dtype=bool)
    odometry, sources = np.zeros((0, 4)), []
    several = len(set(frames)) > 1
    for frame in dict.fromkeys(frames):
        idx = np.flatnonzero(np.array(frames) == frame)
        if several and frame not in w.edges:
            # one base_to_laser (or the base's origin) cannot place two lasers
            raise _fail(src, f"topic {scan_t}: its scans are in laser frames "
                             f"{', '.join(dict.fromkeys(frames))}, and no tf transform places "
                             f"{frame!r}")
        track, odo, source = _tf_or_odom(src, frame, at[idx], msgs, w)
        if track is None:
            what = f"no tf chain to frame {frame!r}" if w.use_tf else "tf disabled"
            odoms = sorted(t for t, ty in topics.items() if ty == ODOM)
            have = (f"nav_msgs/Odometry topics {', '.join(odoms)}: give odom_topic" if odoms
                    else "no nav_msgs/Odometry topic")
            raise _fail(src, f"topic {scan_t}: no pose source (no {POSE_TOPIC}, {what}, {have})")
        keep = track.covered  # a scan without a pose is not judged level or tilted
        covered[idx] = keep
        poses[idx[keep]], mirrored[idx[keep]] = _laser_poses(src, scan_t, frame,
                                                             track.subset(keep), idx[keep])
        odometry = odo if len(odo) else odometry
        sources.append(source)
    roots = {s.split(":", 1)[1].split("->", 1)[0] if s.startswith("tf:") else s.split("+")[0]
             for s in sources}
    if len(roots) > 1:
        raise _fail(src, f"topic {scan_t}: its laser frames {', '.join(dict.fromkeys(frames))} "
                         f"are placed in different worlds ({'; '.join(sources)})")
    return poses, mirrored, covered, odometry, "; ".join(dict.fromkeys(sources))


def own_poses(src: Path, scan_t: str, rec: NDArray[np.int64],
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


def placement_unused(src: Path, laser_frame: str | None, scan_frame: str, offset: bool) -> None:
    """Warn of a laser frame or offset given for a bag of :func:`write_bag`: not used."""
    why = f"the poses on {POSE_TOPIC} are the laser's (a bag rvp wrote)"
    if offset:
        logger.warning("%s: the base-to-laser offset given is not used: %s", src, why)
    if laser_frame and laser_frame != scan_frame:
        logger.warning("%s: the laser frame %r given is not used: %s, of the scans' frame %r",
                       src, laser_frame, why, scan_frame)
