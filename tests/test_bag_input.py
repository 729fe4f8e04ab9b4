"""Bags that look readable and are not: malformed LaserScans (range limits that hold no
return, angles not finite, an increment of 0, no ranges: dropped and counted), bag names that
the reader takes for another kind of bag, options that do not apply to the bag they are given
with."""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_rosbag import bag2, make_log, odom_msg, scan_msg

from rvp_pymunk.cli import main
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.rosbag import MALFORMED, read_bag
from rvp_pymunk.io.rosbag_write import write_bag


def driving(path: Path, bad: dict[str, Any] | None = None, at: int | None = 2, n: int = 5
            ) -> Path:
    """A foreign bag of ``n`` scans (frame ``base_link``) and their odometry; scan ``at`` (every
    scan, with None) with the fields ``bad``."""
    msgs: list[tuple[str, Any]] = []
    for k in range(n):
        m = scan_msg(1.0 + k, frame="base_link")
        if bad and at in (k, None):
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
    ({"angle_increment": NAN}, ["angle_increment nan is not a finite angle"]),
    ({"angle_increment": 0.0}, ["angle_increment 0 puts all 4 beams in one direction"]),
    ({"ranges": scan_msg(1.0).ranges[:0]}, ["no ranges"]),
    ({"range_min": 0.0, "range_max": 0.0, "angle_min": 0.0, "angle_increment": 0.0,
      "ranges": scan_msg(1.0).ranges[:0]}, ["no ranges"]),
]
BAD_IDS = ["range-max-0", "range-max-nan", "min-above-max", "min-equals-max", "range-min-nan",
           "angle-min-nan", "angle-min-inf", "increment-inf", "increment-nan", "increment-0",
           "no-ranges", "zeroed-empty"]


@pytest.mark.parametrize("bad,words", BAD_SCANS, ids=BAD_IDS)
def test_a_malformed_scan_is_dropped_and_counted(tmp_path: Path, bad: dict[str, Any],
                                                 words: list[str],
                                                 caplog: pytest.LogCaptureFixture) -> None:
    """A review: one malformed LaserScan refused a whole field bag (angles not finite, limits
    that hold no return), or was read as a scan (an increment of 0: every beam in one
    direction; no ranges: a world with nothing in it, all plans safe). It is dropped now,
    counted under MALFORMED and named in one warning with the topic and how many; the others
    keep their indices."""
    path = driving(tmp_path / "bad", bad)
    with warnings.catch_warnings(), caplog.at_level(logging.WARNING, "rvp_pymunk.io.rosbag"):
        warnings.simplefilter("error")
        lg = read_bag(path).log
    assert [s.index for s in lg.scans] == [0, 1, 3, 4]
    assert lg.skipped == {MALFORMED: 1}
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 1 and "\n" not in said[0]
    assert said[0].startswith(f"{path}: topic /scan: 1 of 5 scans are malformed and dropped "
                              "(the first, scan 2: ")
    for w in words:
        assert w in said[0]


@pytest.mark.parametrize("bad,words", BAD_SCANS, ids=BAD_IDS)
def test_a_topic_of_malformed_scans_only_is_refused(tmp_path: Path, bad: dict[str, Any],
                                                    words: list[str]) -> None:
    path = driving(tmp_path / "bad", bad, at=None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InputError) as err:
            read_bag(path)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: topic /scan: every scan is malformed (5 of 5; scan 0: ")
    for w in words:
        assert w in msg


def test_an_infinite_range_max_still_reads(tmp_path: Path) -> None:
    """An infinite range_max is a laser that states no limit; one beam needs no increment."""
    back = read_bag(driving(tmp_path / "inf", {"range_max": INF})).log
    assert len(back.scans) == 5 and len(back.scans[2].points()) == 2  # inf is still no return
    one = {"ranges": scan_msg(1.0).ranges[:1], "angle_increment": 0.0}
    back = read_bag(driving(tmp_path / "one", one)).log
    assert len(back.scans) == 5 and len(back.scans[2].points()) == 1


def test_cli_replay_drops_a_malformed_scan_and_refuses_a_bag_of_them(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """One malformed scan of a field bag: the replay runs on the others and summary.json
    counts it; every scan malformed: exit 2 with one line, nothing written."""
    path = driving(tmp_path / "one", {"range_max": 0.0}, at=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["replay", str(path), "--out", str(tmp_path / "o"), "--lookahead", "1"]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["skipped_messages"] == {MALFORMED: 1} and summary["laser_scans"] == 4
    capsys.readouterr()
    path = driving(tmp_path / "zero", {"range_max": 0.0}, at=None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["replay", str(path), "--out", str(tmp_path / "z"), "--lookahead", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"rvp: error: {path}: topic /scan: every scan is malformed (5 of 5; "
                          "scan 0: range_min 0.1 and range_max 0")
    assert not (tmp_path / "z").exists()


@pytest.mark.parametrize("bad,words", [
    ({"range_max": 0.0}, "range_max 0"),
    ({"range_min": 1.0, "range_max": 1.00000001}, "range_min 1 and range_max 1 "),
    ({"angle_increment": NAN}, "angle_increment nan"),
    ({"angle_increment": 0.0}, "angle_increment 0 puts all 37 beams"),
    ({"ranges": np.zeros(0)}, "no ranges"),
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


def test_malformed_scans_and_scans_without_a_pose_say_both(tmp_path: Path) -> None:
    """No scan left because those with a pose are malformed and the others lie outside the
    poses' time span: the error says both counts (it said 'every scan is malformed' of
    scans, one of which was well formed)."""
    msgs: list[tuple[str, Any]] = [("/scan", scan_msg(0.2, frame="base_link"))]
    for k in range(3):
        msgs.append(("/odom", odom_msg(1.0 + k, 0.5 * k, 0.0, 0.0)))
    for t in (1.5, 2.5):
        msgs.append(("/scan", dataclasses.replace(scan_msg(t, frame="base_link"),
                                                  angle_increment=math.nan)))
    path = bag2(tmp_path / "mixed", msgs)
    with pytest.raises(InputError) as err:
        read_bag(path)
    msg = str(err.value)
    assert "\n" not in msg and "every scan is malformed" not in msg
    assert f"{path}: topic /scan: no scan is left: 2 malformed, 1 without a pose (3 in all" in msg
