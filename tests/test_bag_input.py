"""Bags that look readable and are not: LaserScans whose range limits hold no return or whose
angles are not finite, bag names that the reader takes for another kind of bag, options that
do not apply to the bag they are given with."""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import warnings
from pathlib import Path
from typing import Any

import pytest
from test_rosbag import bag2, make_log, odom_msg, scan_msg

from rvp_pymunk.cli import main
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.rosbag import read_bag
from rvp_pymunk.io.rosbag_write import write_bag


def driving(path: Path, bad: dict[str, float] | None = None, at: int = 2, n: int = 5) -> Path:
    """A foreign bag of ``n`` scans (frame ``base_link``) and their odometry; scan ``at`` with
    the fields ``bad``."""
    msgs: list[tuple[str, Any]] = []
    for k in range(n):
        m = scan_msg(1.0 + k, frame="base_link")
        if k == at and bad:
            m = dataclasses.replace(m, **bad)
        msgs += [("/odom", odom_msg(1.0 + k, 0.5 * k, 0.0, 0.0)), ("/scan", m)]
    return bag2(path, msgs)


NAN, INF = math.nan, math.inf
BAD_SCANS = [
    ({"range_max": 0.0}, ["range_min 0.1 and range_max 0 leave no range a return"]),
    ({"range_max": NAN}, ["range_max nan"]),
    ({"range_min": 40.0}, ["range_min 40 and range_max 30"]),
    ({"range_min": 30.0}, ["range_min 30 and range_max 30"]),
    ({"range_min": NAN}, ["range_min nan"]),
    ({"angle_min": NAN}, ["angle_min nan is not a finite angle"]),
    ({"angle_min": -INF}, ["angle_min -inf is not a finite angle"]),
    ({"angle_increment": INF}, ["angle_increment inf is not a finite angle"]),
]


@pytest.mark.parametrize("bad,words", BAD_SCANS, ids=[
    "range-max-0", "range-max-nan", "min-above-max", "min-equals-max", "range-min-nan",
    "angle-min-nan", "angle-min-inf", "increment-inf"])
def test_a_scan_that_cannot_hold_a_return_is_refused(tmp_path: Path, bad: dict[str, float],
                                                     words: list[str]) -> None:
    """A review: such scans dropped every beam silently (0 points, all safe), or gave
    "points: NaN or infinite coordinates" and a numpy RuntimeWarning."""
    path = driving(tmp_path / "bad", bad)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError) as err:
            read_bag(path)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{path}: topic /scan: scan 2: ")
    for w in words:
        assert w in msg


def test_good_and_empty_scans_still_read(tmp_path: Path) -> None:
    """The limits are judged on scans that have beams: an empty, zeroed LaserScan loses
    nothing, and an infinite range_max is a laser that states no limit."""
    empty = {"range_min": 0.0, "range_max": 0.0, "angle_min": 0.0, "angle_increment": 0.0,
             "ranges": scan_msg(1.0).ranges[:0]}
    back = read_bag(driving(tmp_path / "empty", empty)).log
    assert len(back.scans) == 5 and len(back.scans[2].ranges) == 0
    assert [len(s.points()) for s in back.scans] == [2, 2, 0, 2, 2]
    back = read_bag(driving(tmp_path / "inf", {"range_max": INF})).log
    assert len(back.scans[2].points()) == 2  # the inf range is still no return


def test_cli_replay_refuses_the_scan_in_one_line(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = driving(tmp_path / "zero", {"range_max": 0.0}, at=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["replay", str(path), "--out", str(tmp_path / "o"), "--lookahead", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"rvp: error: {path}: topic /scan: scan 0: range_min 0.1 and range_max 0")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("bad,words", [
    ({"range_max": 0.0}, "range_max 0"),
    ({"range_min": 1.0, "range_max": 1.00000001}, "range_min 1 and range_max 1 "),
    ({"angle_increment": NAN}, "angle_increment nan"),
])
def test_write_bag_refuses_a_scan_read_bag_would(tmp_path: Path, bad: dict[str, float],
                                                 words: str) -> None:
    """The round trip holds for what write_bag accepts: limits that are apart in float64 but
    equal as LaserScan's float32 are refused too."""
    lg = make_log(n=3)
    lg = dataclasses.replace(lg, scans=tuple(dataclasses.replace(s, **bad) if s.index == 1 else s
                                             for s in lg.scans))
    with pytest.raises(InputError, match=rf"^made\.log: scan 1: .*{words}"):
        write_bag(tmp_path / "run", lg)
    assert list(tmp_path.iterdir()) == []


# -- folders: a ROS 2 bag reads, anything else is one line naming it -----------------------------
def test_cli_replay_of_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A review: ``rvp convert LOG run.bag`` made a ROS 2 bag folder ``run.bag`` that replay
    could not open ("AnyReaderError: Could not open file 'run.bag': Is a directory")."""
    lg = make_log(n=4)  # one laser's scans: a rear laser's would not be replayed
    lg = dataclasses.replace(lg, scans=tuple(dataclasses.replace(s, kind="FLASER")
                                             for s in lg.scans))
    bag = write_bag(tmp_path / "run", lg)
    (tmp_path / "run").rename(tmp_path / "run.bag")
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (tmp_path / "plain").mkdir()
    (tmp_path / "empty.bag").mkdir()
    for folder, words in [
            (tmp_path / "run.bag", "a ROS 2 bag folder named like a ROS 1 bag file, which the bag "
                                   "reader opens as one; rename the folder to run"),
            (junk, "cannot read the bag (A metadata key is missing"),
            (tmp_path / "plain", "a folder without metadata.yaml is neither a ROS 2 bag nor a "
                                 "CARMEN log"),
            (tmp_path / "empty.bag", "not a ROS 2 bag folder (no metadata.yaml)")]:
        assert main(["replay", str(folder), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"rvp: error: {folder}: {words}")
        assert err.count("\n") == 1 and "ReaderError" not in err and "Traceback" not in err
    (tmp_path / "run.bag").rename(bag)  # the same folder, named as a ROS 2 bag: it replays
    argv = ["replay", str(bag), "--out", str(tmp_path / "o"), "--lookahead", "20"]
    assert main(argv) == 0
    assert "3 scans planned" in capsys.readouterr().out  # the 4th has no chord left


# -- the laser's placement given where the poses are the laser's already ------------------------
def test_laser_placement_given_for_a_bag_rvp_wrote_is_warned_about(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """A review: --laser-frame and --base-to-laser were silently ignored on a bag of
    ``rvp convert``. Its poses (/rvp/pose) are the laser's: they stay, with a warning each."""
    lg = make_log(n=4)
    bag = write_bag(tmp_path / "run", lg)
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        same = read_bag(bag, laser_frame="laser")  # the scans' own frame: nothing to say
    assert caplog.text == ""
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        back = read_bag(bag, laser_frame="front_laser", base_to_laser=(0.2, 0.1, 0.5))
    assert back.pose_source == same.pose_source == "rvp"
    assert back.log.trajectory.tobytes() == same.log.trajectory.tobytes() == lg.trajectory.tobytes()
    assert "the base-to-laser offset given is not used: the poses on /rvp/pose are the laser's" in caplog.text
    assert "the laser frame 'front_laser' given is not used" in caplog.text
    assert "of the scans' frame 'laser'" in caplog.text


def test_an_offset_given_for_odometry_of_the_laser_frame_is_warned_about(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """The same silence in a foreign bag: an Odometry whose child frame is the laser."""
    msgs: list[tuple[str, Any]] = []
    for k in range(3):
        msgs += [("/odom", odom_msg(1.0 + k, 0.5 * k, 0.0, 0.0, child="laser")),
                 ("/scan", scan_msg(1.0 + k))]
    bag = bag2(tmp_path / "odo", msgs)
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        plain = read_bag(bag).log.trajectory
    assert caplog.text == ""
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        given = read_bag(bag, base_to_laser=(0.2, 0.0, 0.0)).log.trajectory
    assert given.tobytes() == plain.tobytes()
    assert "the base-to-laser offset given is not used: /odom gives the laser frame 'laser'" in caplog.text


def test_cli_replay_warns_of_the_options_not_used(tmp_path: Path, caplog: pytest.LogCaptureFixture,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    data = Path(__file__).parent / "data"
    assert main(["convert", str(data / "aces_small.log"), str(tmp_path / "bag")]) == 0
    argv = ["replay", str(tmp_path / "bag"), "--every", "3", "--lookahead", "2"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    with caplog.at_level(logging.WARNING, logger="rvp_pymunk.io.rosbag"):
        assert main([*argv, "--out", str(tmp_path / "b"), "--laser-frame", "front",
                     "--base-to-laser", "0.2,0,0"]) == 0
    assert "base-to-laser offset given is not used" in caplog.text
    assert "laser frame 'front' given is not used" in caplog.text
    a, b = ([(r["pose"], r["path"]) for r in map(json.loads, (tmp_path / d / "replay.jsonl")
                                                    .read_text().splitlines())] for d in "ab")
    assert a == b and len(a) > 0  # the same plans: the poses are those of the bag
    capsys.readouterr()
