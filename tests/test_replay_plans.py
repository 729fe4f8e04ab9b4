"""``rvp replay --plan-topic``: the stale plan of each scan is a recorded ``nav_msgs/Path``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_bag_pose import T2, _hdr, bag, scan, tf

from rvp_pymunk import OccupancyGrid
from rvp_pymunk.cli import main
from rvp_pymunk.core.geometry import arc_length, point_segment_distance
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.laser import LaserLog, Scan
from rvp_pymunk.io.rosbag_write import write_bag
from rvp_pymunk.online.lidar import LaserModel
from rvp_pymunk.online.plans import RecordedPlans, follow, witness
from rvp_pymunk.online.replay import exact_clearance, load_log_and_plans, plan_ahead, replay

DATA = Path(__file__).parent / "data"


def dist_to_polyline(p: np.ndarray, line: np.ndarray) -> float:
    """Brute force: the distance from ``p`` to the polyline ``line``."""
    if len(line) == 1:
        return float(np.hypot(*(p - line[0])))
    return min(float(point_segment_distance(p[None], a, b)[0]) for a, b in zip(line[:-1], line[1:],
                                                                              strict=True))


coords = st.floats(-20, 20, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(plan=st.lists(st.tuples(coords, coords), min_size=1, max_size=8),
       pos=st.tuples(coords, coords), lookahead=st.floats(0.1, 60))
def test_plan_ahead_is_the_plan_from_its_nearest_point(plan: list[tuple[float, float]],
                                                       pos: tuple[float, float],
                                                       lookahead: float) -> None:
    xy, p = np.array(plan), np.array(pos)
    out = plan_ahead(xy, p, lookahead)
    assert out[0].tolist() == p.tolist()
    assert not np.any(np.all(out[1:] == out[:-1], axis=1)), "a repeated point"
    # after the pose, every point lies on the plan
    for q in out[1:]:
        assert dist_to_polyline(q, xy) <= 1e-9 * (1 + np.abs(xy).max())
    # it joins the plan at the plan's nearest point to the pose (the pose itself if on it)
    on = dist_to_polyline(p, xy) <= 1e-12
    if len(out) > 1 and not on:
        assert np.hypot(*(out[1] - p)) == pytest.approx(dist_to_polyline(p, xy), abs=1e-9)
    # then follows it: lookahead metres in all, the leg to the plan included (the leg alone
    # when it is longer), or to the plan's end
    total = float(arc_length(out)[-1]) if len(out) > 1 else 0.0
    leg = dist_to_polyline(p, xy)
    assert total <= max(lookahead, leg) + 1e-9 * (1 + np.abs(xy).max())
    if total < lookahead - 1e-6 and leg < lookahead and float(arc_length(xy)[-1]) > 0:
        assert out[-1].tolist() == xy[-1].tolist()


def test_plan_ahead_of_a_chord_from_its_start_is_the_chord() -> None:
    chord = np.array([[0.5, -1.0], [6.0, 2.0]])
    assert plan_ahead(chord, chord[0], 8.0).tolist() == chord.tolist()


def test_witness_goes_from_the_pose_to_the_goal_within_the_bound() -> None:
    xy = np.column_stack([np.linspace(0, 10, 21), np.zeros(21)])
    s = arc_length(xy)
    goal = np.array([6.2, 0.3])
    w = witness(xy, s, 2, goal, 20.0)
    assert w is not None
    assert w[0].tolist() == xy[2].tolist() and w[-1].tolist() == goal.tolist()
    assert w[-2].tolist() == [6.0, 0.0]  # the trajectory's vertex nearest the goal
    assert witness(xy, s, 2, goal, 5.0) is None  # longer than the bound: no witness


# -- replay against a recorded plan ---------------------------------------------------------
BUMP = np.array([[0.0, 0.0], [4.0, 0.0], [6.0, 1.0], [8.0, 1.0], [10.0, 0.0], [16.0, 0.0]])
"""A recorded plan that bumps up through a box the robot (driving along y = 0) passed by."""


def boxed_log() -> LaserLog:
    values = np.zeros((120, 400))
    values[75:85, 170:190] = 1.0  # the box: x 6.5-7.5 m, y 0.75-1.25 m (origin -2, -3)
    grid = OccupancyGrid(values, 0.05, origin=(-2.0, -3.0))
    laser = LaserModel(beams=720, max_range=12.0)
    scans = tuple(laser.scan(grid, (0.5 * k, 0.0, 0.0), t=float(k), index=k) for k in range(30))
    return LaserLog("boxed", scans)


def test_replay_reshapes_the_recorded_plan_not_the_chord() -> None:
    lg = boxed_log()
    rep = replay(lg, every=4, lookahead=8.0, resolution=0.05, plans=[(0.0, BUMP)])
    assert rep.summary["options"]["global_plan"] == "recorded"
    assert rep.summary["options"]["plans"] == 1
    assert rep.summary["skipped"] == {"no_plan": 0, "off_plan": 0, "plan_done": 0}
    assert [r["scan"] for r in rep.records] == list(range(0, 30, 4))
    hit = 0
    for r in rep.records:
        g = np.array(r["global_path"])
        pose = np.array(r["pose"][:2])
        assert g[0].tolist() == pose.tolist()
        for q in g[1:]:
            assert dist_to_polyline(q, BUMP) < 1e-9
        pts = lg.scans[r["scan"]].points(max_range=40.0)
        # the record's clearance is the exact one, and success is judged by it
        path_clear = exact_clearance(r["path"], pts, 0.025)
        assert r["min_clearance"] == pytest.approx(path_clear)
        assert r["success"] == (path_clear >= 0.3)
        assert not r["false_safe"]
        hit += exact_clearance(g, pts, 0.025) < 0.3
        assert r["plan_index"] == 0 and r["plan_stamp"] == 0.0
    assert hit >= 3, "the recorded plan should run through the box at several scans"
    feas = [r for r in rep.records if r["feasible"]]
    assert feas and all(r["success"] for r in feas)


def test_scans_before_the_first_plan_or_at_an_empty_one_are_skipped() -> None:
    lg = boxed_log()
    rep = replay(lg, every=1, plans=[(9.5, np.zeros((0, 2))), (4.5, BUMP), (20.0, BUMP)])
    s = {r["scan"]: r for r in rep.records}
    # scans 0-4 precede any plan, 10-19 have the empty plan stamped 9.5 in force
    assert rep.summary["skipped"]["no_plan"] == 5 + 10
    assert sorted(s) == [*range(5, 10), *range(20, 30)]
    assert {s[k]["plan_index"] for k in range(5, 10)} == {0}  # sorted by stamp: 4.5 first
    assert {s[k]["plan_stamp"] for k in range(20, 30)} == {20.0}


@pytest.mark.parametrize("plans, what", [
    ([(0.0, [[0.0, 0.0], [np.nan, 1.0]])], "plan 0: a point is not finite"),
    ([(np.inf, BUMP)], "plan 0: the stamp must be a finite number"),
    ([(0.0, BUMP), (True, BUMP)], "plan 1: the stamp must be a finite number, got True"),
    ([(0.0, BUMP), ("3.5", BUMP)], "plan 1: the stamp must be a finite number"),
    ([0.0], "plan 0: expected a .stamp, points. pair"),
    ([(0.0, [[0.0, 0.0, 0.0], [16.0, 0.0, 0.0]])], r"plan 0: expected \(N, 2\) points, got shape \(2, 3\)"),
    (5, "expected a sequence"),
])
def test_bad_plans_are_named(plans: list, what: str) -> None:
    with pytest.raises(InputError, match=f"plans: {what}"):
        replay(boxed_log(), plans=plans)


def test_a_pose_off_the_plan_or_past_its_end_is_not_planned() -> None:
    lg = boxed_log()  # the robot drives from x = 0 to 14.5 along y = 0
    rep = replay(lg, every=4, plans=[(0.0, [[0.0, 0.0], [4.0, 0.0]])])
    # past x = 3.5 less than min_chord (0.5 m) of the plan is left: not a plan back to its
    # end; at x = 14 the plan's end is more than lookahead (8 m) away
    assert [r["scan"] for r in rep.records] == [0, 4]
    assert rep.summary["skipped"] == {"no_plan": 0, "off_plan": 1, "plan_done": 5}
    far = replay(lg, every=4, plans=[(0.0, BUMP + np.array([100.0, 100.0]))])
    assert far.records == [] and far.summary["skipped"]["off_plan"] == 8
    # the pose may be up to lookahead from the plan, so the grid's window stays bounded
    near = replay(lg, every=4, lookahead=8.0, plans=[(0.0, BUMP + np.array([0.0, 7.5]))])
    assert len(near.records) == 8
    assert max(r["grid_shape"][0] * r["grid_shape"][1] for r in near.records) < 800 * 800


def test_progress_along_a_plan_never_goes_back() -> None:
    # out and back 0.2 m apart: the return leg is nearer to a pose on the outbound one
    plan = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 0.2], [0.0, 0.2]])
    pose = np.array([1.0, 0.15])
    wrong = follow(plan, pose, 3.0)  # the nearest point: on the way back
    assert wrong.along > 10.0
    right = follow(plan, pose, 3.0, slack=0.3)  # within the margin of it, the earliest
    assert right.along == pytest.approx(1.0)
    assert right.path[-1] == pytest.approx([3.85, 0.0])  # 3 m in all, 0.15 m of it to the plan
    later = follow(plan, [0.5, 0.15], 3.0, after=right.along, slack=0.3)
    assert later.along >= right.along  # never behind the point already reached
    rep = replay(boxed_log(), every=2, lookahead=3.0, plans=[(0.0, np.array(
        [[0.0, 0.0], [20.0, 0.0], [20.0, 0.2], [0.0, 0.2]]))])
    alongs = [float(np.hypot(*(np.array(r["global_path"][1]) - [0.0, 0.0]))) for r in rep.records]
    assert alongs == sorted(alongs)  # the robot drives out: each scan joins the plan farther


def test_a_plan_stamped_a_fraction_of_a_nanosecond_after_its_scan_is_in_force() -> None:
    plans = RecordedPlans([(round(2 / 3, 9), BUMP)])  # a Path header: whole nanoseconds
    assert plans.at(2 / 3) == 0 and plans.at(2 / 3 - 1e-3) == -1


def test_replay_bag_round_trip_with_sub_nanosecond_stamps(tmp_path: Path) -> None:
    lg = boxed_log()
    odd = LaserLog("odd", tuple(
        Scan(index=s.index, stamp=2 / 3 + s.index / 3, pose=s.pose, angle_min=s.angle_min,
             angle_increment=s.angle_increment, ranges=s.ranges, range_min=s.range_min,
             range_max=s.range_max) for s in lg.scans))
    first = replay(odd, every=3, plans=[(0.0, BUMP)])
    stamps = {s.index: s.stamp for s in odd.scans}
    cycles = [{"stamp": stamps[r["scan"]], "global_path": r["global_path"], "path": r["path"]}
              for r in first.records]
    bag_dir = write_bag(tmp_path / "b", odd, cycles=cycles)
    back, plans = load_log_and_plans(bag_dir, "/rvp/stale_plan")
    again = replay(back, every=3, plans=plans)
    assert [r["plan_index"] for r in again.records] == list(range(len(first.records)))
    assert [r["global_path"] for r in again.records] == [r["global_path"] for r in first.records]


# -- from a bag -----------------------------------------------------------------------------
def test_replaying_the_stale_plans_of_a_replay_bag_gives_the_same_paths(tmp_path: Path) -> None:
    log = DATA / "aces_small.log"
    first, second = tmp_path / "a", tmp_path / "b"
    assert main(["replay", str(log), "--out", str(first), "--every", "8", "--lookahead", "4",
                 "--bag"]) == 0
    assert main(["replay", str(first / "replay_bag"), "--out", str(second), "--every", "8",
                 "--lookahead", "4", "--plan-topic", "/rvp/stale_plan"]) == 0
    a = {r["scan"]: r for r in map(json.loads, (first / "replay.jsonl").open())}
    b = {r["scan"]: r for r in map(json.loads, (second / "replay.jsonl").open())}
    assert a and set(a) <= set(b)
    for k, r in a.items():  # each scan's plan in force is its own stale chord
        assert b[k]["global_path"] == r["global_path"]
        assert b[k]["path"] == r["path"]
    summary = json.loads((second / "summary.json").read_text())
    assert summary["options"]["plan_topic"] == "/rvp/stale_plan"


def path_msg(t: float, frame: str, pts: np.ndarray) -> object:
    q = T2["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    return T2["nav_msgs/msg/Path"](header=_hdr(t, frame), poses=[
        T2["geometry_msgs/msg/PoseStamped"](header=_hdr(t, frame), pose=T2["geometry_msgs/msg/Pose"](
            position=T2["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=0.0), orientation=q))
        for x, y in pts])


def nav_bag(path: Path, plan_frame: str) -> Path:
    """map -> laser by tf, three scans, one plan in ``plan_frame`` on ``/plan``."""
    return bag(path, [
        ("/tf", tf((1.0, "map", "laser", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))),
        ("/tf", tf((3.0, "map", "laser", (2.0, 0.0, 0.0), (0.0, 0.0, 0.0)))),
        ("/plan", path_msg(0.5, plan_frame, np.array([[0.0, 0.0], [3.0, 0.5], [9.0, 0.5]]))),
        ("/scan", scan(1.0)), ("/scan", scan(2.0)), ("/scan", scan(3.0))])


def test_a_nav_bag_plan_in_the_poses_frame_is_used(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["replay", str(nav_bag(tmp_path / "nav", "map")), "--out", str(out),
                 "--lookahead", "3", "--plan-topic", "/plan"]) == 0
    recs = [json.loads(line) for line in (out / "replay.jsonl").open()]
    assert len(recs) == 3
    for r in recs:
        assert r["plan_index"] == 0
        assert dist_to_polyline(np.array(r["global_path"][1]),
                                np.array([[0.0, 0.0], [3.0, 0.5], [9.0, 0.5]])) < 1e-9


@pytest.mark.parametrize("make, args, words", [
    ("nav_odom", ["--plan-topic", "/plan"], ["/plan", "'odom'", "'map'"]),
    ("nav", ["--plan-topic", "/nope"], ["/nope", "not in the bag", "/plan"]),
    ("nav", ["--plan-topic", "/scan"], ["/scan", "expected nav_msgs/Path"]),
    ("carmen", ["--plan-topic", "/plan"], ["--plan-topic", "ROS bags only"]),
])
def test_bad_plan_topics_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                              make: str, args: list[str], words: list[str]) -> None:
    src = {"nav_odom": lambda: nav_bag(tmp_path / "b", "odom"),
           "nav": lambda: nav_bag(tmp_path / "b", "map"),
           "carmen": lambda: DATA / "aces_small.log"}[make]()
    assert main(["replay", str(src), "--out", str(tmp_path / "out"), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    for w in words:
        assert w in err
    assert not (tmp_path / "out" / "replay.jsonl").exists()


def test_paths_in_several_frames_are_refused(tmp_path: Path) -> None:
    from rvp_pymunk.io.rosbag import read_bag

    pts = np.array([[0.0, 0.0], [3.0, 0.0]])
    src = bag(tmp_path / "mixed", [
        ("/tf", tf((1.0, "map", "laser", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))),
        ("/plan", path_msg(0.5, "map", pts)), ("/plan", path_msg(0.7, "odom", pts)),
        ("/scan", scan(1.0))])
    with pytest.raises(InputError, match=r"topic /plan: its paths are in several frames \(map, odom\)"):
        read_bag(src, path_topic="/plan")


def test_bag_refuses_to_overwrite_the_bag_it_replays(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "a"
    assert main(["replay", str(DATA / "aces_small.log"), "--out", str(out), "--every", "8",
                 "--lookahead", "4", "--bag"]) == 0
    bag_dir = out / "replay_bag"
    before = sorted((p.name, p.stat().st_size) for p in bag_dir.iterdir())
    capsys.readouterr()
    assert main(["replay", str(bag_dir), "--out", str(out), "--bag", "--every", "8",
                 "--lookahead", "4", "--plan-topic", "/rvp/stale_plan"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "is the bag --bag would write" in err
    assert sorted((p.name, p.stat().st_size) for p in bag_dir.iterdir()) == before


def test_plans_with_zero_header_stamps_take_their_record_times(tmp_path: Path) -> None:
    from rosbags.rosbag2 import Writer as Writer2
    from test_rosbag import TS2

    from rvp_pymunk.io.rosbag import read_bag

    first, second = np.array([[0.0, 0.0], [3.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 3.0]])
    src = tmp_path / "zero"
    msgs = [("/tf_static", tf((1.0, "map", "laser", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))), 1.0),
            ("/plan", path_msg(0.0, "map", first), 0.5), ("/scan", scan(1.0), 1.0),
            ("/plan", path_msg(0.0, "map", second), 1.5), ("/scan", scan(2.0), 2.0)]
    with Writer2(src, version=9) as w:
        conns: dict[str, object] = {}
        for topic, m, t in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, m.__msgtype__, typestore=TS2)
            w.write(conns[topic], int(t * 1e9), TS2.serialize_cdr(m, m.__msgtype__))
    data = read_bag(src, path_topic="/plan")
    assert [t for t, _ in data.paths] == [0.5, 1.5]
    lg, plans = load_log_and_plans(src, "/plan")
    rep = replay(lg, lookahead=2.0, plans=plans)
    assert [r["plan_index"] for r in rep.records] == [0, 1]  # not the later plan at scan 1


def test_a_log_without_time_cannot_take_recorded_plans() -> None:
    lg = boxed_log()
    timeless = LaserLog("timeless", tuple(
        Scan(index=s.index, stamp=0.0, pose=s.pose, angle_min=s.angle_min,
             angle_increment=s.angle_increment, ranges=s.ranges, range_min=s.range_min,
             range_max=s.range_max) for s in lg.scans))
    with pytest.raises(InputError, match="timeless: plans: every scan has the same stamp"):
        replay(timeless, plans=[(0.0, BUMP)])
    assert replay(timeless, every=10).records  # the chord needs no time


@pytest.mark.parametrize("position, lookahead, what", [
    ([float("nan"), 0.0], 5.0, "position"), ([0.0], 5.0, "position"),
    ([0.0, 0.0], float("nan"), "lookahead"), ([0.0, 0.0], -1.0, "lookahead"),
    ([0.0, 0.0], 0.0, "lookahead")])
def test_plan_ahead_names_a_bad_position_or_lookahead(position: list[float], lookahead: float,
                                                      what: str) -> None:
    # a NaN pose raised an IndexError; a NaN or negative lookahead returned a path silently
    with pytest.raises(InputError, match=f"plan_ahead: {what}"):
        plan_ahead([[0.0, 1.0], [4.0, 1.0]], position, lookahead)


def test_plan_ahead_and_exact_clearance_take_numpy_numbers() -> None:
    plan_xy = [[0.0, 1.0], [4.0, 1.0]]
    assert np.array_equal(plan_ahead(plan_xy, [0.0, 0.0], np.float32(2.0)),
                          plan_ahead(plan_xy, [0.0, 0.0], 2.0))
    line, pts = [[0.0, 0.0], [10.0, 0.0]], [[5.0, 2.0]]
    assert exact_clearance(line, pts, np.float32(0.5)) == exact_clearance(line, pts, 0.5) == 2.0


@pytest.mark.parametrize("plan_xy, what", [
    ([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]], r"expected shape \(N, 2\), got \(2, 3\)"),
    ([0.0, 0.0, 1.0], r"expected shape \(N, 2\), got \(3,\)"),
    ([[0.0, 0.0], [float("nan"), 1.0], [4.0, 0.0]], "point 1 has a NaN or infinite"),
    ([[0.0, 0.0], [float("inf"), 0.0], [4.0, 0.0]], "point 1 has a NaN or infinite"),
    (np.zeros((0, 2)), "need at least 1 point, got 0")])
def test_plan_ahead_names_a_bad_plan(plan_xy: object, what: str) -> None:
    # an (N, 3) plan was reshaped into other points and followed; NaN, inf and (3,) plans
    # raised an IndexError or a numpy ValueError
    with pytest.raises(InputError, match=f"plan_ahead: plan_xy: {what}"):
        plan_ahead(plan_xy, [1.0, 0.0], 5.0)


def test_follow_names_a_bad_plan() -> None:
    with pytest.raises(InputError, match=r"follow: plan_xy: expected shape \(N, 2\)"):
        follow([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]], [1.0, 0.0], 5.0)


@pytest.mark.parametrize("path, points, what", [
    ([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]], [[0.0, 3.9]], r"path: expected shape \(N, 2\)"),
    ([[0.0, 0.0], [4.0, 0.0]], [[2.0, 5.0, 0.0], [0.0, 0.0, 0.0]],
     r"points: expected shape \(N, 2\)"),
    ([[0.0, 0.0], [float("nan"), 1.0], [4.0, 0.0]], [[2.0, 1.0]],
     "path: point 1 has a NaN or infinite"),
    ([[0.0, 0.0], [4.0, 0.0]], [[2.0, 1.0], [float("nan"), 0.0]],
     "points: point 1 has a NaN or infinite"),
    (np.zeros((0, 2)), [[2.0, 1.0]], "path: need at least 1 point, got 0"),
    (np.zeros((0, 2)), np.zeros((0, 2)), "path: need at least 1 point, got 0")])
def test_exact_clearance_names_a_bad_path_or_points(path: object, points: object,
                                                    what: str) -> None:
    # (N, 3) arrays were reshaped into other points (clearance 0.0); NaN points and an
    # empty path raised scipy or numpy errors, a NaN vertex a message about densifying
    with pytest.raises(InputError, match=f"exact_clearance: {what}"):
        exact_clearance(path, points, 0.1)


def test_exact_clearance_of_no_points_is_infinite() -> None:
    assert exact_clearance([[0.0, 0.0], [1.0, 0.0]], [], 0.1) == math.inf
    assert exact_clearance([[3.0, 4.0]], [[0.0, 0.0]], 0.1) == 5.0
