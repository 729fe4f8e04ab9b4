"""Where a bag's scans are placed, against first principles: a review found scan points put in
the wrong place without a word (tf of two robots merged, a late tf extrapolated, every scan
placed by the first one's frame, a fixed tf chain taken for a world pose, unnormalised
quaternions), so that ``safe`` was judged against a shifted world."""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_bag_pose import T2, _hdr, bag, odom, scan, tf, world_points

from rvp_pymunk.cli import main
from rvp_pymunk.errors import InputError
from rvp_pymunk.io._bag_poses import NO_POSE
from rvp_pymunk.io.carmen import read_carmen
from rvp_pymunk.io.laser import REAR_SKIPPED, one_laser
from rvp_pymunk.io.rosbag import read_bag
from rvp_pymunk.online.replay import replay

Z = (0.0, 0.0, 0.0)


def _pts(s: Any) -> np.ndarray:
    return np.asarray(s.points(max_range=30.0))


def _laser_at(x: float, y: float, yaw: float) -> np.ndarray:
    """RANGES seen by a level laser at ``(x, y, yaw)``: the oracle of test_bag_pose."""
    c, s_ = math.cos(yaw), math.sin(yaw)
    return world_points([((x, y, 0.0), np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1.0]]))])


def test_each_robots_scans_are_placed_by_its_own_tf(tmp_path: Path) -> None:
    """Two robots in one bag, nav2's multi-robot layout: /robot1/tf and /robot2/tf carry the
    same frame names. robot1's scans are placed by robot1's tf only."""
    msgs: list[tuple[str, Any]] = []
    for k in range(4):
        t = 1.0 + k
        msgs += [("/robot1/tf", tf((t, "odom", "base_link", (float(k), 0.0, 0.0), Z))),
                 ("/robot2/tf", tf((t, "odom", "base_link", (float(k), 10.0, 0.0), Z)))]
    msgs += [("/robot1/tf_static", tf((0.0, "base_link", "laser", Z, Z))),
             ("/robot2/tf_static", tf((0.0, "base_link", "laser", Z, Z)))]
    msgs += [("/robot1/scan", scan(t)) for t in (1.5, 2.5)]
    msgs += [("/robot2/scan", scan(t)) for t in (1.5, 2.5)]
    b = bag(tmp_path / "two", msgs)
    for robot, y in (("/robot1", 0.0), ("/robot2", 10.0)):
        lg = read_bag(b, scan_topic=f"{robot}/scan").log
        assert [s.pose.tolist() for s in lg.scans] == [[0.5, y, 0.0], [1.5, y, 0.0]]
        np.testing.assert_allclose(_pts(lg.scans[0]), _laser_at(0.5, y, 0.0), atol=1e-6)


def test_scans_outside_the_time_span_of_a_moving_transform_are_dropped(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """tf starts 2 s after the first scan and ends before the last: those scans have no
    pose (tf2 would refuse to extrapolate); they are dropped, counted and keep no place in
    the numbering of the others. A replay's records keep the scans' own indices."""
    msgs: list[tuple[str, Any]] = [("/tf_static", tf((0.0, "base_link", "laser", Z, Z)))]
    msgs += [("/tf", tf((t, "map", "base_link", (t, 0.0, 0.0), Z))) for t in (3.0, 4.0, 5.0, 6.0)]
    msgs += [("/scan", scan(t)) for t in (1.0, 2.0, 3.0, 3.5, 4.5, 6.0, 7.0)]
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        lg = read_bag(bag(tmp_path / "late", msgs)).log
    assert [s.index for s in lg.scans] == [2, 3, 4, 5]
    assert [s.pose[0] for s in lg.scans] == [3.0, 3.5, 4.5, 6.0]
    assert lg.skipped[NO_POSE] == 3
    assert "3 of 7 scans lie outside the time span" in caplog.text
    rep = replay(lg, every=1, lookahead=1.0, min_chord=0.1)
    assert [r["scan"] for r in rep.records] == [2, 3, 4]


def test_a_static_transform_holds_at_any_time_with_its_latest_value(tmp_path: Path) -> None:
    """/tf_static holds at every time, its latest value winning (tf2's rule: a republished
    calibration replaces the old one, it is not interpolated between the two). On /tf the
    same transform, even repeated unchanged, holds only between its first and last stamp
    (tf2 does not extrapolate it; odometry that stops may be a robot that went on)."""
    static = [("/tf_static", tf((5.0, "map", "laser", (2.0, 1.0, 0.0), Z))),
              ("/tf_static", tf((6.0, "map", "laser", (2.5, 1.0, 0.0), Z)))]
    scans = [("/scan", scan(t)) for t in (1.0, 5.5, 9.0)]
    lg = read_bag(bag(tmp_path / "held", static + scans)).log
    assert [s.index for s in lg.scans] == [0, 1, 2] and NO_POSE not in lg.skipped
    assert [s.pose[0] for s in lg.scans] == [2.5, 2.5, 2.5]
    same = [("/tf", tf((t, "map", "laser", (2.0, 1.0, 0.0), Z))) for t in (5.0, 6.0)]
    lg = read_bag(bag(tmp_path / "tf", same + scans)).log
    assert [s.index for s in lg.scans] == [1] and lg.skipped[NO_POSE] == 2


@pytest.mark.parametrize("scans_zero", [False, True])
def test_zero_stamped_transforms_take_their_record_times(
        tmp_path: Path, caplog: pytest.LogCaptureFixture, scans_zero: bool) -> None:
    """A driver that stamps nothing: its topic is timed by its record times, and one warning
    per topic says so (the transforms' and, when zero too, the scans')."""
    msgs: list[tuple[str, Any]] = [
        ("/tf", tf((0.0, "map", "laser", (float(t), 0.0, 0.0), Z))) for t in (1, 2, 3)]
    msgs += [("/scan", scan(0.0 if scans_zero else t)) for t in (1.5, 2.5)]
    b = tmp_path / "zero"
    from rosbags.rosbag2 import Writer as Writer2
    from test_rosbag import TS2

    with Writer2(b, version=9) as w:
        conns: dict[str, Any] = {}
        for k, (topic, m) in enumerate(msgs):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, m.__msgtype__, typestore=TS2)
            t = (1, 2, 3)[k] if topic == "/tf" else (1.5, 2.5)[k - 3]
            w.write(conns[topic], int(t * 1e9), TS2.serialize_cdr(m, m.__msgtype__))
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io"):
        lg = read_bag(b).log
    assert [s.pose[0] for s in lg.scans] == pytest.approx([1.5, 2.5])
    if scans_zero:
        assert [s.stamp for s in lg.scans] == pytest.approx([1.5, 2.5])
    said = [r.getMessage() for r in caplog.records if "using the record times" in r.getMessage()]
    want = ["topic /tf: every transform's stamp is zero"]
    if scans_zero:
        want.append("topic /scan: every header stamp is zero")
    assert len(said) == len(want) and all(
        any(w in m for m in said) for w in want), said


def test_no_scan_in_the_time_span_is_an_error(tmp_path: Path) -> None:
    msgs: list[tuple[str, Any]] = [
        ("/tf", tf((t, "map", "laser", (t, 0.0, 0.0), Z))) for t in (5.0, 6.0)]
    msgs += [("/scan", scan(t)) for t in (1.0, 2.0)]
    with pytest.raises(InputError, match="no scan lies in the time span of its poses"):
        read_bag(bag(tmp_path / "none", msgs))


def test_each_scan_is_placed_by_its_own_laser_frame(tmp_path: Path) -> None:
    """Front and rear lasers publishing on one topic (a laser merger's input, some drivers):
    each scan is placed by its own frame_id, not the first scan's."""
    rear = (-0.4, 0.0, 0.0)
    msgs: list[tuple[str, Any]] = [
        ("/tf_static", tf((0.0, "base_link", "laser_front", (0.3, 0.0, 0.0), Z),
                          (0.0, "base_link", "laser_rear", rear, (0.0, 0.0, math.pi))))]
    msgs += [("/tf", tf((t, "map", "base_link", (t, 2.0, 0.0), Z))) for t in (1.0, 2.0, 3.0)]
    msgs += [("/scan", scan(1.5, "laser_front")), ("/scan", scan(1.6, "laser_rear")),
             ("/scan", scan(2.5, "laser_front"))]
    lg = read_bag(bag(tmp_path / "fr", msgs)).log
    np.testing.assert_allclose(lg.scans[0].pose, [1.8, 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(lg.scans[1].pose[:2], [1.2, 2.0], atol=1e-12)
    assert math.cos(lg.scans[1].pose[2]) == pytest.approx(-1.0, abs=1e-12)
    np.testing.assert_allclose(_pts(lg.scans[1]), _laser_at(1.2, 2.0, math.pi), atol=1e-6)
    with pytest.raises(InputError, match="in 2 laser frames"):
        read_bag(tmp_path / "fr", laser_frame="laser_front")


def test_a_chain_of_fixed_transforms_is_moved_by_the_odometry(tmp_path: Path,
                                                              caplog: pytest.LogCaptureFixture
                                                              ) -> None:
    """tf holds only robot1/base_link -> laser (fixed) and /odom moves a frame of another
    name: the tf tree is the robot's own, not a world pose; the poses come from /odom."""
    msgs: list[tuple[str, Any]] = [
        ("/tf_static", tf((0.0, "robot1/base_link", "laser", (0.2, 0.0, 0.0), Z)))]
    msgs += [("/odom", odom(t, (t, 0.0, 0.0), Z, child="robot1/base_link")) for t in (1.0, 2.0, 3.0)]
    msgs += [("/scan", scan(t)) for t in (1.5, 2.5)]
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        data = read_bag(bag(tmp_path / "fixed", msgs))
    assert data.pose_source == "odom:/odom+tf:robot1/base_link->laser"
    assert [s.pose[0] for s in data.log.scans] == pytest.approx([1.7, 2.7], abs=1e-12)


def test_a_quaternion_is_normalised_and_a_zero_one_refused(tmp_path: Path) -> None:
    def scaled_tf(t: float, k: float, q: tuple[float, float, float, float]) -> Any:
        return T2["tf2_msgs/msg/TFMessage"](transforms=[T2["geometry_msgs/msg/TransformStamped"](
            header=_hdr(t, "map"), child_frame_id="laser",
            transform=T2["geometry_msgs/msg/Transform"](
                translation=T2["geometry_msgs/msg/Vector3"](x=1.0, y=0.0, z=0.0),
                rotation=T2["geometry_msgs/msg/Quaternion"](
                    x=k * q[0], y=k * q[1], z=k * q[2], w=k * q[3])))])

    q90 = (0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4))
    b = bag(tmp_path / "q", [("/tf_static", scaled_tf(0.0, 2.0, q90)), ("/scan", scan(1.0))])
    assert read_bag(b).log.scans[0].pose[2] == pytest.approx(math.pi / 2, abs=1e-9)
    b0 = bag(tmp_path / "q0", [("/tf_static", scaled_tf(0.0, 0.0, q90)), ("/scan", scan(1.0))])
    with pytest.raises(InputError, match="transform map->laser is no pose"):
        read_bag(b0)


def test_a_laser_frame_given_is_found_or_refused(tmp_path: Path) -> None:
    msgs: list[tuple[str, Any]] = [
        ("/tf_static", tf((0.0, "base_link", "laser", (0.5, 0.0, 0.0), Z))),
        ("/tf", tf((1.0, "map", "base_link", (1.0, 0.0, 0.0), Z))),
        ("/tf", tf((2.0, "map", "base_link", (2.0, 0.0, 0.0), Z))),
        ("/scan", scan(1.5, "/laser"))]
    b = bag(tmp_path / "lf", msgs)
    assert read_bag(b, laser_frame="/laser").log.scans[0].pose[0] == pytest.approx(2.0)
    with pytest.raises(InputError, match="laser_frame 'nosuch': no tf transform has it"):
        read_bag(b, laser_frame="nosuch")
    # named with its offset on the base, a frame tf does not know is the user's to name
    lg = read_bag(b, laser_frame="nosuch", base_to_laser=(0.1, 0.0, 0.0)).log
    assert lg.scans[0].pose[0] == pytest.approx(1.6)


def test_poses_are_expressed_in_the_plans_frame_on_the_tf_chain(tmp_path: Path) -> None:
    """robot_localization's navsat layout: earth -> map (fixed) -> base_link; plans in map.
    The poses are given in map, the plans' frame, not in the tree's root."""
    def path_msg(t: float) -> Any:
        ps = [T2["geometry_msgs/msg/PoseStamped"](header=_hdr(t, "map"), pose=T2["geometry_msgs/msg/Pose"](
            position=T2["geometry_msgs/msg/Point"](x=x, y=0.0, z=0.0),
            orientation=T2["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
            for x in (0.0, 5.0)]
        return T2["nav_msgs/msg/Path"](header=_hdr(t, "map"), poses=ps)

    msgs: list[tuple[str, Any]] = [
        ("/tf_static", tf((0.0, "earth", "map", (1000.0, 2000.0, 0.0), Z),
                          (0.0, "base_link", "laser", Z, Z)))]
    msgs += [("/tf", tf((t, "map", "base_link", (t, 0.0, 0.0), Z))) for t in (1.0, 2.0)]
    root_bag = bag(tmp_path / "root", [*msgs, ("/scan", scan(1.5))])
    msgs += [("/plan", path_msg(1.0)), ("/scan", scan(1.5))]
    b = bag(tmp_path / "earth", msgs)
    data = read_bag(b, path_topic="/plan")
    assert data.world_frame == "map" == data.path_frame
    assert data.log.scans[0].pose[0] == pytest.approx(1.5)
    assert read_bag(root_bag).world_frame == "earth"  # no plans: the root, as before
    assert read_bag(root_bag).log.scans[0].pose[0] == pytest.approx(1001.5)


def test_a_carmen_log_of_two_lasers_replays_the_front_one(tmp_path: Path) -> None:
    """FLASER and RLASER interleaved: each laser's pose is its own, so together they make a
    zigzag trajectory (the review: 170 m of it for 10 m driven, and nothing planned)."""
    lines = []
    for k in range(120):
        x, t = 0.05 * k, 10.0 + 0.1 * k
        for kind, off, th in (("FLASER", 0.2, 0.0), ("RLASER", -0.2, math.pi)):
            r = " ".join(["5.0"] * 9)
            lines.append(f"{kind} 9 {r} {x + off:.4f} 0.0 {th:.6f} {x:.4f} 0.0 0.0 {t:.3f} "
                         f"host {t:.3f}")
    (tmp_path / "fr.log").write_text("\n".join(lines) + "\n")
    log = read_carmen(tmp_path / "fr.log")
    front = one_laser(log)
    assert {s.kind for s in front.scans} == {"FLASER"} and front.skipped[REAR_SKIPPED] == 120
    assert [s.index for s in front.scans] == list(range(0, 240, 2))
    rep = replay(log, every=20, lookahead=2.0)
    assert rep.records and all(r["scan"] % 2 == 0 for r in rep.records)
    assert all(math.dist(*r["global_path"]) == pytest.approx(2.0) for r in rep.records)


def test_cli_laser_frame_not_in_tf_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                           ) -> None:
    msgs: list[tuple[str, Any]] = [("/tf", tf((t, "map", "laser", (t, 0.0, 0.0), Z)))
                                   for t in (1.0, 2.0)]
    b = bag(tmp_path / "b", [*msgs, ("/scan", scan(1.5))])
    out = tmp_path / "out"
    assert main(["replay", str(b), "--out", str(out), "--laser-frame", "nosuch"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--laser-frame 'nosuch'" in err[0] and not out.exists()


def test_cli_refusals_name_the_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A review's small points: each is one line, exit 2, nothing written."""
    data = Path(__file__).parent / "data"
    active = tmp_path / "run.bag.active"
    active.write_bytes(b"#ROSBAG V2.0\n")
    cases = [
        (["replay", str(active), "--out", str(tmp_path / "o1")], "rosbag record did not close"),
        (["convert", str(data / "aces_small" / "aces_small.mcap"), str(tmp_path / "o2")],
         "is a ROS bag already, not a CARMEN log"),
        (["replay", str(data / "aces_small"), "--out", str(tmp_path / "o3"), "--margin", "1000"],
         "--margin: 1000 m"),
    ]
    inside = tmp_path / "bagcopy"
    import shutil

    shutil.copytree(data / "aces_small", inside)
    cases.append((["replay", str(inside), "--out", str(inside / "out")],
                  "inside the bag folder replayed"))
    for argv, words in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], (argv, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bagcopy", "run.bag.active"]
    assert sorted(p.name for p in inside.iterdir()) == ["aces_small.mcap", "metadata.yaml"]


def test_an_upper_case_bag_suffix_is_read_as_a_ros1_bag(tmp_path: Path) -> None:
    from rvp_pymunk.io.rosbag import _typestore_for

    def types(name: str) -> set[str]:
        return set(_typestore_for(Path(name)).fielddefs)

    assert types("RUN.BAG") == types("run.bag") != types("run.mcap")


def test_second_review_bag_layouts(tmp_path: Path) -> None:
    """Front and rear lasers placed through Odometry are one world; scans not namespaced
    beside one robot's namespaced tf read it; the poses' frame changes only for a plan topic
    named, and never to a base frame; tf=False with a laser frame and Odometry reads (with a
    warning); a laser frame tf does not know, among several, is refused."""
    st = [("/tf_static", tf((0.0, "base_link", "laser_front", (0.3, 0.0, 0.0), Z),
                            (0.0, "base_link", "laser_rear", (-0.3, 0.0, 0.0), (0.0, 0.0, math.pi))))]
    odo = [("/odom", odom(t, (t, 0.0, 0.0), Z)) for t in (1.0, 2.0, 3.0)]
    sc = [("/scan", scan(1.5, "laser_front")), ("/scan", scan(1.6, "laser_rear"))]
    lg = read_bag(bag(tmp_path / "c1", st + odo + sc)).log
    assert [round(s.pose[0], 9) for s in lg.scans] == [1.8, 1.3]

    ns = [("/tf_static", tf((0.0, "base_link", "laser", (0.3, 0.0, 0.0), Z)))]
    ns += [("/robot1/tf", tf((t, "map", "base_link", (t, 0.0, 0.0), Z))) for t in (1.0, 2.0)]
    lg = read_bag(bag(tmp_path / "c2", [*ns, ("/scan", scan(1.5))])).log
    assert lg.scans[0].pose[0] == pytest.approx(1.8)

    def path_in(frame: str) -> Any:
        ps = [T2["geometry_msgs/msg/PoseStamped"](header=_hdr(1.0, frame), pose=T2["geometry_msgs/msg/Pose"](
            position=T2["geometry_msgs/msg/Point"](x=x, y=0.0, z=0.0),
            orientation=T2["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))
            for x in (0.0, 1.0)]
        return T2["nav_msgs/msg/Path"](header=_hdr(1.0, frame), poses=ps)

    ch = [("/tf_static", tf((0.0, "base_link", "laser", Z, Z)))]
    ch += [("/tf", tf((t, "map", "odom", (100.0, 0.0, 0.0), Z), (t, "odom", "base_link", (t, 0.0, 0.0), Z)))
           for t in (1.0, 2.0)]
    b = bag(tmp_path / "c8", [*ch, ("/local_plan", path_in("odom")), ("/scan", scan(1.5))])
    assert read_bag(b).log.scans[0].pose[0] == pytest.approx(101.5)  # not named: map
    assert read_bag(b, path_topic="/local_plan").log.scans[0].pose[0] == pytest.approx(1.5)
    b = bag(tmp_path / "c16", [*ch, ("/p", path_in("base_link")), ("/scan", scan(1.5))])
    assert read_bag(b, path_topic="/p").log.scans[0].pose[0] == pytest.approx(101.5)

    lg = read_bag(bag(tmp_path / "c19", [*odo, ("/scan", scan(1.5))]), tf=False,
                  laser_frame="laser").log
    assert lg.scans[0].pose[0] == pytest.approx(1.5)
    one = [("/tf_static", tf((0.0, "base_link", "laser_front", (0.3, 0.0, 0.0), Z)))]
    with pytest.raises(InputError, match="no tf transform places 'laser_rear'"):
        read_bag(bag(tmp_path / "c20", one + odo + sc))
