"""Laser poses from the full 3-D transforms of a bag: upside-down lasers are read mirrored,
tilted ones refused, upright ones exactly as before; where the laser's offset comes from."""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from test_rosbag import bag2

from rvp_pymunk.cli import main
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.rosbag import LEVEL_TOLERANCE_DEG, read_bag
from rvp_pymunk.online.replay import load_log

TS2 = get_typestore(Stores.ROS2_HUMBLE)
T2 = TS2.types

AMIN, INC = -1.0, 0.25
RANGES = np.array([1.0, 1.5, 2.0, np.nan, 3.0, 0.8, 4.0, 2.2, 1.1], np.float32)


# -- an independent oracle: rotation matrices from roll, pitch, yaw ----------------------------
def rot(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def quat(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of ``rot(roll, pitch, yaw)`` (z-y-x Euler angles)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def world_points(chain: list[tuple[tuple[float, float, float], np.ndarray]]) -> np.ndarray:
    """The returns of RANGES in the world, through transforms ``(translation, rotation)``
    from the root down to the laser, in beam order."""
    ok = np.isfinite(RANGES)
    a = AMIN + INC * np.arange(len(RANGES))
    r = RANGES.astype(np.float64)
    p = np.column_stack([r * np.cos(a), r * np.sin(a), np.zeros(len(r))])[ok]
    for t, m in reversed(chain):
        p = p @ m.T + np.asarray(t)
    return p[:, :2]


# -- bags ------------------------------------------------------------------------------------
def _time(t: float) -> Any:
    sec = math.floor(t)
    return T2["builtin_interfaces/msg/Time"](sec=sec, nanosec=round((t - sec) * 1e9))


def _hdr(t: float, frame: str) -> Any:
    return T2["std_msgs/msg/Header"](stamp=_time(t), frame_id=frame)


def scan(t: float, frame: str = "laser") -> Any:
    return T2["sensor_msgs/msg/LaserScan"](
        header=_hdr(t, frame), angle_min=AMIN, angle_max=AMIN + INC * (len(RANGES) - 1),
        angle_increment=INC, time_increment=0.0, scan_time=0.0, range_min=0.1, range_max=30.0,
        ranges=RANGES, intensities=np.zeros(0, np.float32))


Edge = tuple[float, str, str, tuple[float, float, float], tuple[float, float, float]]


def tf(*edges: Edge) -> Any:
    """A TFMessage of ``(stamp, parent, child, (x, y, z), (roll, pitch, yaw))``."""
    trs = []
    for t, parent, child, (x, y, z), rpy in edges:
        qx, qy, qz, qw = quat(*rpy)
        trs.append(T2["geometry_msgs/msg/TransformStamped"](
            header=_hdr(t, parent), child_frame_id=child, transform=T2["geometry_msgs/msg/Transform"](
                translation=T2["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                rotation=T2["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))))
    return T2["tf2_msgs/msg/TFMessage"](transforms=trs)


def odom(t: float, xyz: tuple[float, float, float], rpy: tuple[float, float, float],
         child: str = "base_link") -> Any:
    qx, qy, qz, qw = quat(*rpy)
    v = T2["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    cov = np.zeros(36)
    pose = T2["geometry_msgs/msg/Pose"](
        position=T2["geometry_msgs/msg/Point"](x=xyz[0], y=xyz[1], z=xyz[2]),
        orientation=T2["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
    return T2["nav_msgs/msg/Odometry"](
        header=_hdr(t, "odom"), child_frame_id=child,
        pose=T2["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
        twist=T2["geometry_msgs/msg/TwistWithCovariance"](
            twist=T2["geometry_msgs/msg/Twist"](linear=v, angular=v), covariance=cov))


def bag(path: Path, msgs: list[tuple[str, Any]]) -> Path:
    """A ROS 2 bag (mcap) of ``(topic, message)`` (``test_rosbag.bag2``)."""
    return bag2(path, msgs)


BASE = (1.5, -0.5, 0.0)       # base_link in map at t = 1 (moving to BASE2 at t = 3)
BASE2 = (3.5, 0.5, 0.0)
LASER = (0.25, 0.1, 0.3)      # the laser on the base: 0.25 m ahead, 0.1 m left, 0.3 m up


def tf_bag(path: Path, laser_rpy: tuple[float, float, float]) -> Path:
    """map -> base_link (moving, turning) -> laser (static, ``laser_rpy``); scans at 1, 2, 3 s."""
    return bag(path, [
        ("/tf_static", tf((0.0, "base_link", "laser", LASER, laser_rpy))),
        ("/tf", tf((1.0, "map", "base_link", BASE, (0.0, 0.0, 0.4)))),
        ("/tf", tf((3.0, "map", "base_link", BASE2, (0.0, 0.0, 1.2)))),
        ("/scan", scan(1.0)), ("/scan", scan(2.0)), ("/scan", scan(3.0))])


def base_at(k: int) -> tuple[tuple[float, float, float], np.ndarray]:
    """base_link in map at scan k (1, 2, 3 s): linear in position and heading."""
    w = k / 2
    xyz = tuple(a + w * (b - a) for a, b in zip(BASE, BASE2, strict=True))
    return (xyz[0], xyz[1], xyz[2]), rot(0.0, 0.0, 0.4 + w * 0.8)


# -- upside down, tilted, upright ------------------------------------------------------------------
def test_an_upside_down_laser_is_read_mirrored(tmp_path: Path) -> None:
    data = read_bag(tf_bag(tmp_path / "under", (math.pi, 0.0, 0.0)))
    assert data.pose_source == "tf:map->base_link->laser"
    lg = load_log(tmp_path / "under")  # what rvp replay reads
    for k, (s, t) in enumerate(zip(data.log.scans, lg.scans, strict=True)):
        want = world_points([base_at(k), (LASER, rot(math.pi, 0.0, 0.0))])
        # the scan is stored reversed (increasing angles), so its points come last beam first
        np.testing.assert_allclose(s.points(), want[::-1], rtol=0, atol=1e-5)
        np.testing.assert_array_equal(t.points(), s.points())
        assert s.angle_increment == INC
        np.testing.assert_array_equal(s.ranges, RANGES.astype(np.float64)[::-1])
        assert s.angle_min == pytest.approx(-(AMIN + INC * (len(RANGES) - 1)), abs=1e-6)
        assert s.angle_min == float(np.float32(s.angle_min))  # float32 like every reader's
        # the same scan read upright would be mirrored: far from the truth
        upright = world_points([base_at(k), (LASER, rot(0.0, 0.0, 0.0))])
        assert np.abs(np.sort(upright, axis=0) - np.sort(want, axis=0)).max() > 0.5


def test_upside_down_with_yaw_and_a_small_tilt(tmp_path: Path) -> None:
    rpy = (math.pi - math.radians(3.0), math.radians(2.0), 2.0)  # within the tolerance
    assert LEVEL_TOLERANCE_DEG == 5.0
    data = read_bag(tf_bag(tmp_path / "b", rpy))
    m = rot(*rpy)
    for k, s in enumerate(data.log.scans):
        want = world_points([base_at(k), (LASER, m)])
        # a tilted beam's return projects a little shorter than its range: up to 1 - cos 3.6 deg
        err = np.hypot(*(s.points() - want[::-1]).T)
        assert err.max() < 4.0 * (1 - math.cos(math.radians(3.61))) + 1e-6
        base_t, base_m = base_at(k)
        laser_pos = np.asarray(base_t) + base_m @ np.asarray(LASER)
        assert s.pose[:2] == pytest.approx(laser_pos[:2], abs=1e-9)
        x_axis = (base_m @ m)[:, 0]
        assert s.pose[2] == pytest.approx(math.atan2(x_axis[1], x_axis[0]), abs=1e-9)


@pytest.mark.parametrize("rpy,tilt", [((0.0, math.radians(30.0), 0.0), "30.0"),
                                      ((math.pi, math.radians(-8.0), 0.5), "8.0"),
                                      ((math.pi / 2, 0.0, 0.0), "90.0")])
def test_a_tilted_laser_is_refused(tmp_path: Path, rpy: tuple[float, float, float], tilt: str,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    path = tf_bag(tmp_path / "tilted", rpy)
    with pytest.raises(InputError) as err:
        read_bag(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg
    assert "laser frame 'laser'" in msg and f"tilted {tilt} degrees" in msg
    assert main(["replay", str(path), "--out", str(tmp_path / "out")]) == 2
    e = capsys.readouterr().err
    assert e.count("\n") == 1 and e.startswith("rvp: error: ") and f"tilted {tilt} degrees" in e
    assert "Traceback" not in e and not (tmp_path / "out").exists()


# The poses of these two bags by the reader before it composed 3-D rotations (rotations about z
# only: every heading and every composition the same), as float.hex, bit for bit.
BEFORE_TF = [
    ["0x1.1b604a48b9971p+1", "0x1.c1ff5f74588b8p-4", "0x1.999999999999ap-1"],
    ["0x1.67db7380e110cp+1", "0x1.22745f5124d88p-1", "0x1.147ae147ae148p+0"],
    ["0x1.f3995477ae40ap+1", "0x1.5d53b432a4ce1p+0", "0x1.999999999999ap+0"],
]
BEFORE_ODOM = [
    ["0x1.b0fa923f3f830p+0", "-0x1.3dfe04a8938c1p-2", "0x1.6666666666666p-1"],
    ["0x1.2a6f0bf68e77fp+1", "0x1.5bfa53ddb96d4p-4", "0x1.f5c28f5c28f5cp-1"],
    ["0x1.bfaa543c799a9p+1", "0x1.89da8d6565b88p-1", "0x1.8000000000000p+0"],
]


def upright_bags(tmp_path: Path) -> tuple[Path, Path]:
    """A tf chain map -> odom -> base_link -> laser and an Odometry topic, every rotation
    about z (yaw only), interpolated between samples."""
    tfb = bag(tmp_path / "tf", [
        ("/tf_static", tf((0.0, "base_link", "laser", LASER, (0.0, 0.0, 0.3)))),
        ("/tf", tf((1.0, "map", "odom", (0.5, 0.25, 0.0), (0.0, 0.0, 0.1)),
                   (1.0, "odom", "base_link", BASE, (0.0, 0.0, 0.4)))),
        ("/tf", tf((3.0, "map", "odom", (0.5, 0.25, 0.0), (0.0, 0.0, 0.1)),
                   (3.0, "odom", "base_link", BASE2, (0.0, 0.0, 1.2)))),
        ("/scan", scan(1.0)), ("/scan", scan(1.7)), ("/scan", scan(3.0))])
    odb = bag(tmp_path / "odom", [
        ("/odom", odom(1.0, BASE, (0.0, 0.0, 0.4))), ("/odom", odom(3.0, BASE2, (0.0, 0.0, 1.2))),
        ("/scan", scan(1.0)), ("/scan", scan(1.7)), ("/scan", scan(3.0))])
    return tfb, odb


def test_an_upright_laser_gives_the_same_bits_as_before(tmp_path: Path) -> None:
    tfb, odb = upright_bags(tmp_path)
    got_tf = read_bag(tfb).log
    got_odom = read_bag(odb, base_to_laser=(0.25, 0.1, 0.3)).log
    for lg, before in [(got_tf, BEFORE_TF), (got_odom, BEFORE_ODOM)]:
        assert [[v.hex() for v in s.pose.tolist()] for s in lg.scans] == before
        for s in lg.scans:
            assert s.angle_min == AMIN and s.ranges.tobytes() == RANGES.astype(np.float64).tobytes()


# -- odometry ----------------------------------------------------------------------------------------
def test_odometry_quaternion_and_base_to_laser_in_3d(tmp_path: Path) -> None:
    # the odometry of a base that is upside down (a robot driving on the ceiling, or an
    # odometry frame mounted so): its laser on the base is upside down in the world too
    rpy = (math.pi, 0.0, 0.7)
    path = bag(tmp_path / "o", [("/odom", odom(1.0, (2.0, 1.0, 0.5), rpy)), ("/scan", scan(1.0))])
    data = read_bag(path, base_to_laser=(0.25, 0.1, 0.3))
    (s,) = data.log.scans
    want = world_points([((2.0, 1.0, 0.5), rot(*rpy)), ((0.25, 0.1, 0.0), rot(0.0, 0.0, 0.3))])
    np.testing.assert_allclose(s.points(), want[::-1], rtol=0, atol=1e-5)
    pitched = bag(tmp_path / "p", [("/odom", odom(1.0, (0.0, 0.0, 0.0), (0.0, 0.6, 0.0))),
                                   ("/scan", scan(1.0))])
    with pytest.raises(InputError, match=r"p: topic /scan: laser frame 'laser' is tilted 34\.4 degrees"):
        read_bag(pitched)


def test_odometry_with_the_laser_mounted_by_tf(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    # the common real bag: /odom of base_link, and only /tf_static base_link -> laser (here an
    # under-mounted laser); the tf tree rooted at the base gives no world pose by itself
    path = bag(tmp_path / "b", [
        ("/tf_static", tf((0.0, "base_link", "laser", LASER, (math.pi, 0.0, 0.0)))),
        ("/odom", odom(1.0, BASE, (0.0, 0.0, 0.4))), ("/scan", scan(1.0))])
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        data = read_bag(path, base_to_laser=(5.0, 5.0, 1.0))  # tf knows better: not used
    assert data.pose_source == "odom:/odom+tf:base_link->laser"
    assert "assumed" not in caplog.text
    want = world_points([(BASE, rot(0.0, 0.0, 0.4)), (LASER, rot(math.pi, 0.0, 0.0))])
    np.testing.assert_allclose(data.log.scans[0].points(), want[::-1], rtol=0, atol=1e-5)


def test_a_laser_assumed_at_the_base_is_warned_about(tmp_path: Path,
                                                     caplog: pytest.LogCaptureFixture) -> None:
    path = bag(tmp_path / "b", [("/odom", odom(1.0, BASE, (0.0, 0.0, 0.4))), ("/scan", scan(1.0))])
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        read_bag(path)
    assert "the laser 'laser' is assumed at the origin of 'base_link'" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        read_bag(path, base_to_laser=(0.0, 0.0, 0.0))  # said so: no warning
        read_bag(bag(tmp_path / "l", [("/odom", odom(1.0, BASE, (0.0, 0.0, 0.4), child="laser")),
                                      ("/scan", scan(1.0))]))  # the laser's own odometry
    assert "assumed" not in caplog.text


# -- rvp replay: the pose source options -------------------------------------------------------
def driving_bag(path: Path, extra: list[tuple[str, Any]] | None = None) -> Path:
    """20 scans 0.5 m apart; /odom drives along x, /odom_gt along y; no tf."""
    msgs: list[tuple[str, Any]] = []
    for k in range(20):
        t = 1.0 + k
        msgs += [("/odom", odom(t, (0.5 * k, 0.0, 0.0), (0.0, 0.0, 0.0))),
                 ("/odom_gt", odom(t, (0.0, 0.5 * k, 0.0), (0.0, 0.0, math.pi / 2))),
                 ("/scan", scan(t))]
    return bag(path, msgs + (extra or []))


def _records(out: Path) -> list[dict[str, Any]]:
    import json

    return [json.loads(x) for x in (out / "replay.jsonl").read_text().splitlines()]


def test_cli_odom_topic_and_base_to_laser(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          caplog: pytest.LogCaptureFixture) -> None:
    import json

    path = driving_bag(tmp_path / "two")
    assert main(["replay", str(path), "--out", str(tmp_path / "o0")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "/odom, /odom_gt: give --odom-topic" in err
    assert "give odom_topic" not in err and not (tmp_path / "o0").exists()
    argv = ["replay", str(path), "--every", "5", "--lookahead", "2", "--resolution", "0.1"]
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        assert main([*argv, "--out", str(tmp_path / "o1"), "--odom-topic", "/odom_gt",
                     "--base-to-laser", "0.2,0.1,0.5"]) == 0
    assert "assumed" not in caplog.text
    recs = _records(tmp_path / "o1")
    assert [r["scan"] for r in recs] == [0, 5, 10, 15]
    for r in recs:  # base at (0, k/2) facing +y; laser 0.2 ahead (+y), 0.1 left (-x)
        k = r["scan"]
        assert r["pose"] == pytest.approx([-0.1, 0.5 * k + 0.2, math.pi / 2 + 0.5], abs=1e-9)
    s = json.loads((tmp_path / "o1" / "summary.json").read_text())
    assert s["pose_source"] == "odom:/odom_gt" and s["skipped_messages"] == {}
    out = capsys.readouterr().out
    assert "skipped" not in out and "4 scans planned" in out
    # no offset known: a warning, and the laser at the base's origin
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        assert main([*argv, "--out", str(tmp_path / "o2"), "--odom-topic", "/odom"]) == 0
    assert "the laser 'laser' is assumed at the origin of 'base_link'" in caplog.text
    assert [r["pose"] for r in _records(tmp_path / "o2")] == [
        [0.5 * k, 0.0, 0.0] for k in (0, 5, 10, 15)]


def test_cli_laser_frame(tmp_path: Path) -> None:
    # tf knows two lasers; the scans' frame_id says "laser", --laser-frame picks the other
    msgs: list[tuple[str, Any]] = [("/tf_static", tf(
        (0.0, "base_link", "laser", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        (0.0, "base_link", "rear", (-0.3, 0.0, 0.0), (0.0, 0.0, math.pi))))]
    for k in range(20):
        msgs += [("/tf", tf((1.0 + k, "map", "base_link", (0.5 * k, 0.0, 0.0), (0.0, 0.0, 0.0)))),
                 ("/scan", scan(1.0 + k))]
    path = bag(tmp_path / "b", msgs)
    argv = ["replay", str(path), "--every", "10", "--lookahead", "2", "--resolution", "0.1"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert main([*argv, "--out", str(tmp_path / "r"), "--laser-frame", "rear"]) == 0
    assert [r["pose"] for r in _records(tmp_path / "a")] == [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]]
    rear = [r["pose"] for r in _records(tmp_path / "r")]
    np.testing.assert_allclose(np.array(rear)[:, :2], [[-0.3, 0.0], [4.7, 0.0]], rtol=0, atol=1e-9)
    assert all(abs(abs(p[2]) - math.pi) < 1e-8 for p in rear)  # facing back: +-pi


def test_cli_names_options_not_keywords(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = bag(tmp_path / "twoscans", [("/front", scan(1.0)), ("/rear", scan(1.0)),
                                       ("/odom", odom(1.0, BASE, (0.0, 0.0, 0.0)))])
    with pytest.raises(InputError, match="choose one with scan_topic"):  # the API's own terms
        read_bag(path)
    assert main(["replay", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "choose one with --scan-topic: /front, /rear" in err
    assert "scan_topic" not in err


def test_cli_skipped_messages_are_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import json

    strings = [("/chatter", T2["std_msgs/msg/Bool"](data=True)) for _ in range(3)]
    path = driving_bag(tmp_path / "b", extra=strings)
    assert main(["replay", str(path), "--out", str(tmp_path / "o"), "--odom-topic", "/odom",
                 "--base-to-laser", "0,0,0", "--every", "10", "--lookahead", "2"]) == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["skipped_messages"] == {"std_msgs/msg/Bool": 3}
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "b: messages not replayed (types not read, scans dropped): std_msgs/msg/Bool 3"
    assert len(lines) == 2 and "scans planned" in lines[1]
