"""ROS bags: write -> read round trips, pose sources, costmaps, paths, bad bags, the CLI."""

from __future__ import annotations

import dataclasses
import logging
import math
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from rvp_pymunk.cli import main
from rvp_pymunk.errors import InputError
from rvp_pymunk.io import _bagmsg, rosbag_write
from rvp_pymunk.io._bag_poses import NO_POSE
from rvp_pymunk.io.laser import LaserLog, Scan, canonical_yaw, quaternion_to_yaw, yaw_to_quaternion
from rvp_pymunk.io.rosbag import BagData, read_bag, read_laser_bag
from rvp_pymunk.io.rosbag_write import write_bag

DATA = Path(__file__).parent / "data"
TS2 = get_typestore(Stores.ROS2_HUMBLE)
TS1 = get_typestore(Stores.ROS1_NOETIC)


# -- building logs and foreign bags ---------------------------------------------------------------
def make_log(n: int = 12, beams: int = 37, seed: int = 0, t0: float = 1_119_000_000.123456) -> LaserLog:
    """A log whose every number is awkward: float32 ranges with NaN/inf, stamps 1 us apart at a
    Unix-time offset, headings near +-pi."""
    rng = np.random.default_rng(seed)
    scans = []
    for k in range(n):
        r = rng.uniform(0.01, 50.0, beams).astype(np.float32).astype(np.float64)
        r[rng.integers(0, beams, 3)] = np.nan
        r[rng.integers(0, beams, 2)] = np.inf
        yaw = canonical_yaw(math.pi - 1e-3 + 2e-3 * rng.random() + 0.7 * k)
        scans.append(Scan(index=k, stamp=t0 + k * 1e-6 + rng.random() * 1e-7,
                          pose=np.array([rng.normal() * 100, rng.normal() * 100, yaw]),
                          angle_min=float(np.float32(-2.0943951)),
                          angle_increment=float(np.float32(2 * 2.0943951 / (beams - 1))),
                          ranges=r, range_min=float(np.float32(0.05)), range_max=float(np.float32(40.0)),
                          kind="FLASER" if k < n // 2 else "RLASER"))
    odo = np.column_stack([t0 + np.arange(5) * 0.1, rng.normal(size=(5, 2)), rng.uniform(-3, 3, 5)])
    return LaserLog(source="made.log", scans=tuple(scans), odometry=odo,
                    params={"robot_frontlaser_offset": "0.0"}, skipped={"NMEA": 4})


def same_scans(a: LaserLog, b: LaserLog) -> None:
    assert len(a) == len(b)
    for s, t in zip(a.scans, b.scans, strict=True):
        assert (s.index, s.stamp, s.kind) == (t.index, t.stamp, t.kind)
        assert s.pose.tobytes() == t.pose.tobytes()
        assert (s.angle_min, s.angle_increment, s.range_min, s.range_max) == (
            t.angle_min, t.angle_increment, t.range_min, t.range_max)
        assert s.ranges.tobytes() == t.ranges.tobytes()  # NaN and inf included, bit for bit


T2 = TS2.types


def _time(t: float) -> Any:
    sec = math.floor(t)
    return T2["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9))


def _hdr(t: float, frame: str) -> Any:
    return T2["std_msgs/msg/Header"](stamp=_time(t), frame_id=frame)


def _hdr1(t: float, frame: str) -> Any:
    return TS1.types["std_msgs/msg/Header"](seq=0, stamp=_time(t), frame_id=frame)


def scan_msg(t: float, frame: str = "laser", ros1: bool = False, n: int = 4) -> Any:
    T = TS1.types if ros1 else T2
    return T["sensor_msgs/msg/LaserScan"](
        header=(_hdr1 if ros1 else _hdr)(t, frame), angle_min=-0.5, angle_max=1.0,
        angle_increment=0.5, time_increment=0.0, scan_time=0.0, range_min=0.1, range_max=30.0,
        ranges=np.array([1.0, np.nan, np.inf, 2.5][:n], np.float32), intensities=np.zeros(0, np.float32))


def _pose(x: float, y: float, yaw: float, ros1: bool = False) -> Any:
    T = TS1.types if ros1 else T2
    qx, qy, qz, qw = yaw_to_quaternion(yaw)
    return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                                       orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))


def odom_msg(t: float, x: float, y: float, yaw: float, child: str = "base_link", ros1: bool = False) -> Any:
    T = TS1.types if ros1 else T2
    v = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    cov = np.zeros(36)
    return T["nav_msgs/msg/Odometry"](
        header=(_hdr1 if ros1 else _hdr)(t, "odom"), child_frame_id=child,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(x, y, yaw, ros1), covariance=cov),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=v, angular=v), covariance=cov))


def tf_msg(*edges: tuple[float, str, str, float, float, float]) -> Any:
    trs = []
    for t, parent, child, x, y, yaw in edges:
        qx, qy, qz, qw = yaw_to_quaternion(yaw)
        trs.append(T2["geometry_msgs/msg/TransformStamped"](
            header=_hdr(t, parent), child_frame_id=child, transform=T2["geometry_msgs/msg/Transform"](
                translation=T2["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0),
                rotation=T2["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))))
    return T2["tf2_msgs/msg/TFMessage"](transforms=trs)


def grid_msg(t: float, w: int, h: int, res: float, origin: tuple[float, float, float],
             data: np.ndarray) -> Any:
    info = T2["nav_msgs/msg/MapMetaData"](map_load_time=_time(t), resolution=res, width=w, height=h,
                                          origin=_pose(*origin))
    return T2["nav_msgs/msg/OccupancyGrid"](header=_hdr(t, "map"), info=info,
                                            data=np.asarray(data, np.int8))


def path_msg(t: float, xy: list[tuple[float, float]]) -> Any:
    return T2["nav_msgs/msg/Path"](header=_hdr(t, "map"), poses=[
        T2["geometry_msgs/msg/PoseStamped"](header=_hdr(t, "map"), pose=_pose(x, y, 0.0)) for x, y in xy])


def imu_msg(t: float) -> Any:
    q = T2["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    v = T2["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    c = np.zeros(9)
    return T2["sensor_msgs/msg/Imu"](header=_hdr(t, "imu"), orientation=q, orientation_covariance=c,
                                     angular_velocity=v, angular_velocity_covariance=c,
                                     linear_acceleration=v, linear_acceleration_covariance=c)


def bag2(path: Path, msgs: list[tuple[str, Any]], storage: str = "mcap") -> Path:
    """A ROS 2 bag of ``(topic, message)``, record time = the header stamp (or 0.5 s)."""
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer2(path, version=9, storage_plugin=plugin) as w:
        conns: dict[str, Any] = {}
        for topic, m in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, m.__msgtype__, typestore=TS2)
            h = getattr(m, "header", None)
            ns = h.stamp.sec * 10**9 + h.stamp.nanosec if h is not None else 500_000_000
            w.write(conns[topic], ns, TS2.serialize_cdr(m, m.__msgtype__))
    return path


# -- write -> read -------------------------------------------------------------------------------
@pytest.mark.parametrize("t0", [1_119_000_000.123456, 0.0123456789], ids=["unix", "sub-ns"])
@pytest.mark.parametrize("storage,suffix", [("mcap", ".mcap"), ("sqlite3", ".db3")])
def test_round_trip_is_bit_exact(tmp_path: Path, storage: str, suffix: str, t0: float) -> None:
    lg = make_log(t0=t0)  # sub-ns: stamps a nanosecond Time cannot hold, kept by /rvp/stamp
    out = write_bag(tmp_path / "run", lg, storage=storage)
    assert out == tmp_path / "run"
    assert [p.suffix for p in out.iterdir() if p.name != "metadata.yaml"] == [suffix]
    data = read_bag(out)
    assert isinstance(data, BagData) and data.pose_source == "rvp"
    same_scans(lg, data.log)
    assert data.log.odometry.tobytes() == lg.odometry.tobytes()
    assert data.log.params == lg.params and data.log.skipped == lg.skipped
    assert data.topics["/scan"] == "sensor_msgs/msg/LaserScan"
    # the bare storage file reads the same
    same_scans(lg, read_laser_bag(next(out.glob(f"*{suffix}"))))
    if t0 < 1:  # the header stamps alone would not have given these bits
        assert any(_bagmsg._seconds(*_bagmsg._to_time(s.stamp)) != s.stamp for s in lg.scans)


def keep_topics(src: Path, dst: Path, keep: set[str]) -> Path:
    """A copy of the bag ``src`` with only the topics ``keep`` (raw messages, same times)."""
    from rosbags.highlevel import AnyReader

    with AnyReader([src]) as r, Writer2(dst, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {c.topic: w.add_connection(c.topic, c.msgtype, typestore=r.typestore)
                 for c in r.connections if c.topic in keep}
        for c, t, raw in r.messages([c for c in r.connections if c.topic in keep]):
            w.write(conns[c.topic], t, raw)
    return dst


@pytest.mark.parametrize("keep,source", [({"/scan", "/odom"}, "odom:/odom"),
                                         ({"/scan", "/tf"}, "tf:map->laser; tf:map->rear_laser")])
def test_standard_topics_alone_give_the_same_poses_and_order(tmp_path: Path, keep: set[str],
                                                             source: str) -> None:
    """Without our exact topics (Odometry or tf only): poses bit-exact thanks to canonical_yaw,
    stamps within a nanosecond, order and pose lookup unchanged. The Odometry holds each
    laser's pose under its own child frame, one body a topic for a reader of it alone: a log of
    one laser there; tf places the front and the rear laser's scans apart."""
    lg = make_log(n=20)
    if "/odom" in keep:
        lg = dataclasses.replace(lg, scans=tuple(dataclasses.replace(s, kind="FLASER")
                                                 for s in lg.scans))
    bag = keep_topics(write_bag(tmp_path / "run", lg), tmp_path / "std", keep)
    back = read_bag(bag)
    assert back.pose_source == source and set(back.topics) == keep
    assert back.log.trajectory.tobytes() == lg.trajectory.tobytes()
    got = np.array([s.stamp for s in back.log.scans])
    want = np.array([s.stamp for s in lg.scans])
    assert np.all(np.abs(got - want) <= 1e-9 + 2 * np.spacing(want))
    assert np.all(np.diff(got) > 0)  # 1 us apart at 1.1e9 s: still distinct and ordered
    for s in lg.scans:  # the quaternion of every heading reads back as the same bits
        assert canonical_yaw(quaternion_to_yaw(*yaw_to_quaternion(float(s.pose[2])))) == s.pose[2]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_metadata_is_what_ros2_bag_of_humble_and_later_parses(tmp_path: Path, storage: str) -> None:
    """A review: the metadata was version 9, whose offered_qos_profiles is a YAML list; the
    rosbag2 of Humble and Iron reads that field as a string ("yaml-cpp: bad conversion", ros2
    bag info and play refuse the bag, ros2/rosbag2#2013). Version 8 keeps the string, which
    every later rosbag2 still reads."""
    import yaml

    out = write_bag(tmp_path / "run", make_log(n=3), cycles=[
        {"stamp": 1_119_000_000.5, "global_path": [[0.0, 0.0], [1.0, 0.0]],
         "path": [[0.0, 0.0], [1.0, 0.0]]}], storage=storage)
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 8 and info["storage_identifier"] == storage
    topics = [t["topic_metadata"] for t in info["topics_with_message_count"]]
    assert {t["name"] for t in topics} >= {"/scan", "/odom", "/tf", "/rvp/local_path"}
    assert all(isinstance(t["offered_qos_profiles"], str) for t in topics)
    assert all(isinstance(t["type_description_hash"], str) for t in topics)
    same_scans(make_log(n=3), read_laser_bag(out))


def test_a_rear_laser_has_its_own_frame(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """A review: the front and the rear laser of a CARMEN log (FLASER and RLASER) were both
    written in frame ``laser``, one map -> laser transform jumping between them; tf (and a
    reader of the standard topics) then placed a scan at the other laser's pose when the two
    share a stamp. Each laser now has its own frame."""
    base = make_log(n=4)
    kinds, stamps = ["FLASER", "RLASER", "FLASER", "RLASER"], [10.0, 10.0, 11.0, 11.0]
    lg = LaserLog("two.log", tuple(dataclasses.replace(s, kind=k, stamp=t) for s, k, t in
                                   zip(base.scans, kinds, stamps, strict=True)))
    bag = write_bag(tmp_path / "run", lg)
    std = read_bag(keep_topics(bag, tmp_path / "std", {"/scan", "/tf"}))  # as tf places them
    assert std.log.trajectory.tobytes() == lg.trajectory.tobytes()
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        frames: dict[str, list[Any]] = {
            c.topic: [r.deserialize(raw, c.msgtype) for _, _, raw in r.messages([c])]
            for c in r.connections if c.topic in ("/scan", "/tf", "/odom")}
    want = ["laser", "rear_laser", "laser", "rear_laser"]
    assert [m.header.frame_id for m in frames["/scan"]] == want
    assert [m.transforms[0].child_frame_id for m in frames["/tf"]] == want
    assert [m.child_frame_id for m in frames["/odom"]] == want
    with caplog.at_level(logging.WARNING):  # our own bag: the laser frame given is not used
        same_scans(lg, read_laser_bag(bag, laser_frame="front"))
    assert "laser frame 'front' given is not used" in caplog.text


def test_order_survives_stamps_that_go_back_or_repeat(tmp_path: Path) -> None:
    base = make_log(n=4)
    stamps = [5.0, 2.0, 2.0, 7.25]
    lg = LaserLog("x", tuple(Scan(index=k, stamp=t, pose=s.pose, angle_min=s.angle_min,
                                  angle_increment=s.angle_increment, ranges=s.ranges)
                             for k, (t, s) in enumerate(zip(stamps, base.scans, strict=True))))
    back = read_laser_bag(write_bag(tmp_path / "b", lg))
    assert [s.stamp for s in back.scans] == stamps
    assert back.trajectory.tobytes() == lg.trajectory.tobytes()


def test_stamp_to_time_is_monotonic_and_within_half_a_nanosecond() -> None:
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([rng.uniform(0, 2e9, 2000), rng.uniform(0, 1, 2000), [0.0, 1.0 - 1e-12]]))
    ns = [sec * 10**9 + nsec for sec, nsec in map(_bagmsg._to_time, t)]
    assert all(0 <= n for n in ns) and ns == sorted(ns)
    back = np.array([_bagmsg._seconds(*_bagmsg._to_time(v)) for v in t])
    assert np.all(np.abs(back - t) <= 0.5e-9 + 2 * np.spacing(t))


def test_cycles_become_paths(tmp_path: Path) -> None:
    class Cycle:
        def __init__(self, stamp: float, g: np.ndarray, p: np.ndarray) -> None:
            self.stamp, self.global_path, self.path = stamp, g, p

    g = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 1.0]])
    cycles = [Cycle(1_119_000_000.5, g, g + 0.25), {"stamp": 1_119_000_001.0, "global_path": g,
                                                     "path": g[:2] - 1.0}]
    out = write_bag(tmp_path / "c", make_log(), cycles=cycles)
    local = read_bag(out).paths
    assert [t for t, _ in local] == [1_119_000_000.5, 1_119_000_001.0]
    assert local[0][1].tolist() == (g + 0.25).tolist() and local[1][1].tolist() == (g[:2] - 1.0).tolist()
    stale = read_bag(out, path_topic="/rvp/stale_plan").paths
    assert [p.tolist() for _, p in stale] == [g.tolist(), g.tolist()]


def test_mcap_falls_back_to_sqlite3_when_missing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 caplog: pytest.LogCaptureFixture) -> None:
    import rosbags.rosbag2

    class OnlySqlite:
        SQLITE3 = StoragePlugin.SQLITE3

    monkeypatch.setattr(rosbags.rosbag2, "StoragePlugin", OnlySqlite)
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        out = write_bag(tmp_path / "b", make_log(n=2))
    assert any(out.glob("*.db3")) and "sqlite3" in caplog.text
    same_scans(make_log(n=2), read_laser_bag(out))


def test_values_that_are_not_float32_are_reported(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    s = make_log(n=1).scans[0]
    lg = LaserLog("x", (Scan(index=0, stamp=1.0, pose=s.pose, angle_min=0.1, angle_increment=0.01,
                             ranges=np.full(3, 1.0 / 3.0)),))
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        back = read_laser_bag(write_bag(tmp_path / "b", lg))
    assert "not float32" in caplog.text
    assert back.scans[0].ranges.tolist() == [float(np.float32(1 / 3))] * 3


def test_scans_of_one_stamp_are_reported(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """A review: Örebro's and freiburg-campus's logs stamp every scan 0, and their bags were
    written without a word: every message at 0 s (record times a nanosecond apart), which ros2
    bag play sends at once and in which tf keeps only the first map -> laser transform."""
    base = make_log(n=3)
    lg = LaserLog("zero.log", tuple(dataclasses.replace(s, stamp=0.0) for s in base.scans))
    with caplog.at_level(logging.WARNING):
        back = read_laser_bag(write_bag(tmp_path / "zero", lg))
    assert "all 3 scans have one stamp (0 s)" in caplog.text and "ros2 bag play" in caplog.text
    assert [s.stamp for s in back.scans] == [0.0] * 3  # the log as it is, bit for bit
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        write_bag(tmp_path / "timed", base)
    assert "one stamp" not in caplog.text


# -- overwriting and leftovers --------------------------------------------------------------------
def test_refuses_to_overwrite_and_overwrites_on_request(tmp_path: Path) -> None:
    out = write_bag(tmp_path / "b", make_log(n=2))
    with pytest.raises(InputError, match=r"b: exists already"):
        write_bag(out, make_log(n=3))
    assert len(read_laser_bag(out)) == 2
    write_bag(out, make_log(n=3), overwrite=True, storage="sqlite3")
    assert len(read_laser_bag(out)) == 3 and any(out.glob("*.db3")) and not any(out.glob("*.mcap"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]


def test_nothing_is_left_behind_on_failure(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(InputError, match=r"cycles\[0\]\.path"):
        write_bag(tmp_path / "b", make_log(), cycles=[{"stamp": 1.0, "global_path": [[0, 0]],
                                                      "path": [[0, np.nan]]}])
    late = make_log(n=1, t0=2.0**31)
    with pytest.raises(InputError, match=r"made.log: scan 0: stamp .* not a time in \[0, 2147483647\)"):
        write_bag(tmp_path / "b", late)
    with pytest.raises(InputError, match="no scans"):
        write_bag(tmp_path / "b", LaserLog("empty", ()))
    real = rosbag_write._write_into

    def dies(bag_dir: Path, *a: Any) -> None:
        real(bag_dir, *a)  # a complete bag in the temporary folder, then a crash
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(rosbag_write, "_write_into", dies)
    with pytest.raises(RuntimeError):
        write_bag(tmp_path / "b", make_log())
    assert list(tmp_path.iterdir()) == []


# -- reading foreign bags -------------------------------------------------------------------------
def test_odometry_is_interpolated_in_position_and_angle(tmp_path: Path) -> None:
    bag = bag2(tmp_path / "o", [
        ("/odom", odom_msg(10.0, 0.0, 0.0, 3.0)), ("/odom", odom_msg(12.0, 2.0, 4.0, -3.0)),
        ("/scan", scan_msg(9.0)), ("/scan", scan_msg(10.0)), ("/scan", scan_msg(10.5)),
        ("/scan", scan_msg(12.0)), ("/scan", scan_msg(13.0))])
    off = (0.2, -0.1, 0.5)
    data = read_bag(bag, base_to_laser=off)
    assert data.pose_source == "odom:/odom"
    # by hand: at 10.5 s a quarter of the way; the heading turns the short way through pi
    w = 0.25
    yaw = 3.0 + w * (2 * math.pi - 6.0)
    x, y = 0.0 + w * 2.0, 0.0 + w * 4.0
    want = (x + 0.2 * math.cos(yaw) + 0.1 * math.sin(yaw), y + 0.2 * math.sin(yaw) - 0.1 * math.cos(yaw),
            canonical_yaw(yaw + 0.5))
    got = data.log.scans[1].pose
    assert data.log.scans[1].index == 2
    assert got[:2] == pytest.approx(want[:2], abs=1e-12) and got[2] == want[2]
    # at a sample exactly; the scans before and after the odometry are dropped, not given
    # the nearest end's pose (which is where the robot was not), and counted
    assert [s.index for s in data.log.scans] == [1, 2, 3]
    assert data.log.skipped == {NO_POSE: 2}
    yaws = [s.pose[2] for s in data.log.scans]
    assert yaws[0] == canonical_yaw(3.0 + 0.5) and yaws[2] == canonical_yaw(-3.0 + 0.5)
    assert data.log.odometry[:, 0].tolist() == [10.0, 12.0]
    # an Odometry of the laser frame itself gets no offset
    bag_l = bag2(tmp_path / "l", [("/odom", odom_msg(10.0, 1.0, 2.0, 0.25, child="laser")),
                                  ("/scan", scan_msg(10.0))])
    assert read_laser_bag(bag_l, base_to_laser=off).scans[0].pose.tolist() == [1.0, 2.0, 0.25]


def test_tf_chain_map_odom_base_laser(tmp_path: Path) -> None:
    bag = bag2(tmp_path / "t", [
        ("/tf_static", tf_msg((0.0, "base_link", "laser", 0.3, 0.1, math.pi / 2))),
        ("/tf", tf_msg((1.0, "map", "odom", 1.0, 0.0, 0.0),
                       (1.0, "odom", "base_link", 0.0, 0.0, 0.0))),
        ("/tf", tf_msg((3.0, "map", "odom", 1.0, 0.0, 0.0),
                       (3.0, "odom", "base_link", 2.0, 2.0, math.pi / 2))),
        ("/scan", scan_msg(2.0)), ("/odom", odom_msg(2.0, 9.0, 9.0, 0.0))])
    data = read_bag(bag, base_to_laser=(5.0, 5.0, 1.0))  # ignored: tf reaches the laser frame
    assert data.pose_source == "tf:map->odom->base_link->laser"
    # base at t=2: (1, 1, pi/4) in odom, +1 in x in map; laser offset (0.3, 0.1) turned by pi/4
    c = math.cos(math.pi / 4)
    want = [2.0 + c * 0.3 - c * 0.1, 1.0 + c * 0.3 + c * 0.1, canonical_yaw(3 * math.pi / 4)]
    assert data.log.scans[0].pose.tolist() == pytest.approx(want, abs=1e-12)
    # tf=False: the bag's one Odometry topic
    assert read_bag(bag, tf=False).log.scans[0].pose.tolist() == [9.0, 9.0, 0.0]


def test_tf_without_the_laser_frame_uses_base_to_laser(tmp_path: Path) -> None:
    bag = bag2(tmp_path / "t", [
        ("/tf", tf_msg((1.0, "map", "odom", 1.0, 2.0, math.pi / 2),
                       (1.0, "odom", "base_link", 1.0, 0.0, 0.0))),
        ("/scan", scan_msg(1.0, frame="front_laser"))])
    data = read_bag(bag, base_to_laser=(0.5, 0.0, -math.pi / 2))
    assert data.pose_source == "tf:map->odom->base_link+base_to_laser->front_laser"
    # base_link at (1, 3, pi/2); laser 0.5 ahead of it, facing the map's x axis
    assert data.log.scans[0].pose.tolist() == pytest.approx([1.0, 3.5, 0.0], abs=1e-12)


def test_costmap_values_unknown_policy_and_orientation(tmp_path: Path) -> None:
    w, h = 4, 3
    data = np.zeros((h, w), np.int8)
    data[1, 2] = 100  # row 1 from the bottom, column 2
    data[2, 3] = 50
    data[0, 0] = -1
    msgs = [("/scan", scan_msg(1.0)), ("/odom", odom_msg(1.0, 0.0, 0.0, 0.0)),
            ("/costmap", grid_msg(1.5, w, h, 0.5, (10.0, 20.0, 0.0), data.reshape(-1))),
            ("/plan", path_msg(1.25, [(0.0, 0.0), (1.0, 0.5), (2.0, 2.0)]))]
    bag = bag2(tmp_path / "g", msgs)
    d = read_bag(bag, unknown="free")
    (stamp, g), = d.grids
    assert stamp == 1.5 and g.values.shape == (3, 4) and g.resolution == 0.5
    assert g.origin.tolist() == [10.0, 20.0]
    pts = {tuple(p): wt for p, wt in zip(g.points.tolist(), g.weights.tolist(), strict=True)}
    assert pts == {(11.25, 20.75): 1.0, (11.75, 21.25): 0.5}
    occ = read_bag(bag).grids[0][1]  # unknown occupied by default
    assert occ.values[0, 0] == 1.0 and [10.25, 20.25] in occ.points.tolist()
    assert read_bag(bag, unknown=0.25).grids[0][1].values[0, 0] == 0.25
    (pt, xy), = d.paths
    assert pt == 1.25 and xy.tolist() == [[0.0, 0.0], [1.0, 0.5], [2.0, 2.0]]
    rot = bag2(tmp_path / "r", [*msgs[:2], ("/costmap", grid_msg(1.5, w, h, 0.5, (10.0, 20.0, 0.3),
                                                                   data.reshape(-1)))])
    with pytest.raises(InputError, match=r"r: topic /costmap: grid origin rotated by 0\.3"):
        read_bag(rot)
    with pytest.raises(InputError, match="unknown"):
        read_bag(bag, unknown="maybe")


def test_ros1_bag(tmp_path: Path) -> None:
    path = tmp_path / "old.bag"
    with Writer1(path) as w:
        cs = w.add_connection("/base_scan", "sensor_msgs/msg/LaserScan", typestore=TS1)
        co = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=TS1)
        for t, m, c in [(1.0, odom_msg(1.0, 0.0, 0.0, 0.0, ros1=True), co),
                        (1.5, scan_msg(1.5, ros1=True), cs),
                        (2.0, odom_msg(2.0, 1.0, -1.0, 1.0, ros1=True), co)]:
            w.write(c, int(t * 1e9), TS1.serialize_ros1(m, m.__msgtype__))
    lg = read_laser_bag(path)
    assert len(lg) == 1 and lg.scans[0].stamp == 1.5 and lg.scans[0].kind == "LaserScan"
    assert lg.scans[0].pose.tolist() == [0.5, -0.5, 0.5]
    assert lg.scans[0].valid().tolist() == [True, False, False, True]
    assert lg.scans[0].angles.tolist() == [-0.5, 0.0, 0.5, 1.0]


def test_unknown_types_are_skipped_and_counted(tmp_path: Path) -> None:
    bag = bag2(tmp_path / "u", [("/imu", imu_msg(1.0)), ("/imu", imu_msg(1.1)), ("/imu", imu_msg(1.2)),
                                ("/scan", scan_msg(1.0)), ("/odom", odom_msg(1.0, 0.0, 0.0, 0.0))])
    lg = read_laser_bag(bag)
    assert len(lg) == 1 and lg.skipped == {"sensor_msgs/msg/Imu": 3}


def test_the_shipped_aces_bag() -> None:
    lg = read_laser_bag(DATA / "aces_small")
    assert len(lg) == 20 and {len(s.ranges) for s in lg.scans} == {180}
    assert lg.scans[0].stamp == 21.0199 and lg.scans[0].pose.tolist() == [0.89706, -0.180771, -0.454003]
    assert lg.scans[0].angle_increment == float(np.float32(math.pi / 180))
    assert np.all(np.diff([s.stamp for s in lg.scans]) > 0)
    assert lg.params["simulator_num_readings"] == "180" and lg.skipped == {"NEFF": 19}
    assert 150 < int(lg.scans[0].valid().sum()) < 180  # 50 m readings are no return


def test_convert_matches_the_shipped_bag(tmp_path: Path) -> None:
    out = rosbag_write.convert(DATA / "aces_small.log", tmp_path / "a")
    new, old = read_laser_bag(out), read_laser_bag(DATA / "aces_small")
    assert len(new) == len(old) == 20
    for s, t in zip(new.scans, old.scans, strict=True):
        assert s.ranges.tobytes() == t.ranges.tobytes() and s.pose.tobytes() == t.pose.tobytes()
        assert s.stamp == pytest.approx(t.stamp, abs=1e-6)


# -- bad bags -------------------------------------------------------------------------------------
def _no_scan(p: Path) -> Path:
    return bag2(p / "noscan", [("/odom", odom_msg(1.0, 0.0, 0.0, 0.0))])


def _two_scans(p: Path) -> Path:
    return bag2(p / "twoscans", [("/front", scan_msg(1.0)), ("/rear", scan_msg(1.0)),
                                 ("/odom", odom_msg(1.0, 0.0, 0.0, 0.0))])


def _no_pose(p: Path) -> Path:
    return bag2(p / "nopose", [("/scan", scan_msg(1.0))])


def _two_odoms(p: Path) -> Path:
    return bag2(p / "twoodoms", [("/scan", scan_msg(1.0)), ("/odom", odom_msg(1.0, 0.0, 0.0, 0.0)),
                                 ("/odom_gt", odom_msg(1.0, 0.0, 0.0, 0.0))])


def _corrupt_ros1(p: Path) -> Path:
    (p / "junk.bag").write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 4)
    return p / "junk.bag"


def _truncated_mcap(p: Path) -> Path:
    out = write_bag(p / "cut", make_log())
    f = next(out.glob("*.mcap"))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    return out


def _folder_without_metadata(p: Path) -> Path:
    (p / "empty").mkdir()
    return p / "empty"


def _not_a_bag(p: Path) -> Path:
    (p / "notes.txt").write_text("hello\n")
    return p / "notes.txt"


@pytest.mark.parametrize("make,kw,words", [
    (lambda p: p / "missing.bag", {}, ["missing.bag", "not found"]),
    (_folder_without_metadata, {}, ["empty", "no metadata.yaml"]),
    (_not_a_bag, {}, ["notes.txt", "cannot read the bag"]),
    (_corrupt_ros1, {}, ["junk.bag", "cannot read the bag"]),
    (_truncated_mcap, {}, ["cut", "cannot read the bag"]),
    (_no_scan, {}, ["noscan", "no sensor_msgs/LaserScan topic", "/odom (nav_msgs/Odometry)"]),
    (_two_scans, {}, ["twoscans", "/front, /rear", "scan_topic"]),
    (_two_scans, {"scan_topic": "/side"}, ["twoscans", "topic /side", "/front, /rear"]),
    (_two_scans, {"scan_topic": "/odom"}, ["twoscans", "topic /odom", "expected sensor_msgs/LaserScan"]),
    (_no_pose, {}, ["nopose", "topic /scan", "no pose source"]),
    (_no_pose, {"tf": False}, ["nopose", "topic /scan", "tf disabled"]),
    (_two_odoms, {}, ["twoodoms", "topic /scan", "/odom, /odom_gt", "odom_topic"]),
    (_no_pose, {"odom_topic": "/odom"}, ["nopose", "topic /odom", "not in the bag"]),
], ids=["missing", "no-metadata", "not-a-bag", "corrupt-ros1", "truncated-mcap", "no-scan",
        "two-scans", "scan-topic-missing", "scan-topic-wrong-type", "no-pose", "no-pose-tf-off",
        "two-odoms", "odom-topic-missing"])
def test_bad_bags_give_one_line_naming_file_and_topic(tmp_path: Path, make: Any, kw: dict[str, Any],
                                                      words: list[str]) -> None:
    path = make(tmp_path)
    with pytest.raises(InputError) as err:
        read_bag(path, **kw)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(str(path) + ": ")
    for w in words:
        assert w in msg


# -- command line ---------------------------------------------------------------------------------
@pytest.fixture
def fake_carmen(monkeypatch: pytest.MonkeyPatch) -> None:
    """A stand-in ``rvp_pymunk.io.carmen`` (the real one is written elsewhere)."""
    mod = types.ModuleType("rvp_pymunk.io.carmen")

    def read_carmen(path: Any, **kw: Any) -> LaserLog:
        if not Path(path).is_file():
            raise InputError(f"{path}: file not found")
        return make_log(n=3)

    mod.read_carmen = read_carmen  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "rvp_pymunk.io.carmen", mod)


def test_cli_convert_exit_0(tmp_path: Path, fake_carmen: None, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "a.log").write_text("FLASER ...\n")
    assert main(["convert", str(tmp_path / "a.log"), str(tmp_path / "bag"), "--storage", "sqlite3"]) == 0
    same_scans(make_log(n=3), read_laser_bag(tmp_path / "bag"))
    assert any((tmp_path / "bag").glob("*.db3"))
    assert main(["convert", str(tmp_path / "a.log"), str(tmp_path / "bag"), "--overwrite"]) == 0
    assert any((tmp_path / "bag").glob("*.mcap"))
    capsys.readouterr()


@pytest.mark.parametrize("case", ["missing-log", "out-exists", "bad-storage"])
def test_cli_convert_exit_2_one_line(tmp_path: Path, fake_carmen: None, case: str,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "a.log").write_text("FLASER ...\n")
    (tmp_path / "exists").mkdir()
    argv = {"missing-log": ["convert", str(tmp_path / "nope.log"), str(tmp_path / "b")],
            "out-exists": ["convert", str(tmp_path / "a.log"), str(tmp_path / "exists")],
            "bad-storage": ["convert", str(tmp_path / "a.log"), str(tmp_path / "b"),
                            "--storage", "zip"]}[case]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    if case != "bad-storage":  # argparse prints its usage too
        assert len(err.strip().splitlines()) == 1 and err.startswith("rvp: error: ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.log", "exists"]


def test_costmap_mirrored_lethal_threshold_nan_path_and_size(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: a grid origin rolled by pi (a mirrored map) was read as unrotated; nav2's
    inflation band was an obstacle with no way to say which costs are lethal; a NaN path pose
    was returned; a grid's size was not bounded."""
    from rvp_pymunk.io import rosbag

    w, h = 4, 3
    data = np.zeros((h, w), np.int8)
    data[1, 2] = 100
    data[2, 3] = 60  # inflation
    head = [("/scan", scan_msg(1.0)), ("/odom", odom_msg(1.0, 0.0, 0.0, 0.0))]
    g = grid_msg(1.5, w, h, 0.5, (10.0, 20.0, 0.0), data.reshape(-1))
    g.info.origin.orientation.x, g.info.origin.orientation.w = 1.0, 0.0  # roll pi
    with pytest.raises(InputError, match=r"grid origin rotated by 3\.14159"):
        read_bag(bag2(tmp_path / "m", [*head, ("/costmap", g)]))
    ok = bag2(tmp_path / "c", [*head, ("/costmap", grid_msg(1.5, w, h, 0.5, (10.0, 20.0, 0.0),
                                                            data.reshape(-1)))])
    by_cost = read_bag(ok).grids[0][1]
    assert sorted(by_cost.weights.tolist()) == [0.6, 1.0]
    lethal = read_bag(ok, lethal_cost=99).grids[0][1]
    assert lethal.points.tolist() == [[11.25, 20.75]] and lethal.weights.tolist() == [1.0]
    with pytest.raises(InputError, match="lethal_cost"):
        read_bag(ok, lethal_cost=0)
    bad = bag2(tmp_path / "p", [*head, ("/plan", path_msg(1.25, [(0.0, 0.0), (math.nan, 1.0)]))])
    with pytest.raises(InputError, match=r"topic /plan: path pose 1 is not finite"):
        read_bag(bad)
    monkeypatch.setattr(rosbag, "MAX_CELLS", 11)
    with pytest.raises(InputError, match=r"grid of 4 x 3 cells \(1 to"):
        read_bag(ok)


def test_a_bag_of_a_map_and_a_plan_reads_without_scans(tmp_path: Path) -> None:
    """A review: a nav2 recording of /map and /plan could not be read (no LaserScan topic),
    nor the map of a bag whose scans have no pose source."""
    data = np.zeros((3, 4), np.int8)
    data[1, 2] = 100
    plan = path_msg(1.25, [(0.0, 0.0), (1.0, 0.5)])
    grid = grid_msg(1.5, 4, 3, 0.5, (10.0, 20.0, 0.0), data.reshape(-1))
    nav2 = read_bag(bag2(tmp_path / "nav2", [("/map", grid), ("/plan", plan)]))
    assert len(nav2.log.scans) == 0 and nav2.pose_source == ""
    assert nav2.grids[0][1].points.tolist() == [[11.25, 20.75]]
    assert nav2.paths[0][1].tolist() == [[0.0, 0.0], [1.0, 0.5]]
    no_pose = bag2(tmp_path / "np", [("/scan", scan_msg(1.0)), ("/map", grid)])
    with pytest.raises(InputError, match="no pose source"):
        read_bag(no_pose)
    maps_only = read_bag(no_pose, scans=False)
    assert len(maps_only.log.scans) == 0 and len(maps_only.grids) == 1
    # a bag of nothing but a scan topic's neighbours still says what it lacks
    with pytest.raises(InputError, match="no sensor_msgs/LaserScan topic"):
        read_bag(bag2(tmp_path / "odo", [("/odom", odom_msg(1.0, 0.0, 0.0, 0.0))]))
    with pytest.raises(InputError, match="no laser scans to replay"):
        from rvp_pymunk.online.replay import load_log, replay

        replay(load_log(tmp_path / "nav2"))


def test_two_scan_topics_beside_a_map_still_ask_which(tmp_path: Path) -> None:
    """A review: with a map in the bag, two LaserScan topics silently gave no scans."""
    grid = grid_msg(1.5, 2, 2, 0.5, (0.0, 0.0, 0.0), np.zeros(4, np.int8))
    bag = bag2(tmp_path / "two", [("/front", scan_msg(1.0)), ("/rear", scan_msg(1.0)),
                                  ("/odom", odom_msg(1.0, 0.0, 0.0, 0.0)), ("/map", grid)])
    with pytest.raises(InputError, match="2 sensor_msgs/LaserScan topics, choose one"):
        read_bag(bag)
    assert len(read_bag(bag, scans=False).grids) == 1
    with pytest.raises(InputError, match="lethal_cost"):
        read_bag(bag, scans=False, lethal_cost=True)
