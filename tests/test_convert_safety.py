"""``rvp convert`` / ``write_bag``: --overwrite replaces only a bag folder, the bag's
``range_max`` clips nothing the log holds, and an OUT named ``*.mcap`` is refused."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rvp_pymunk.cli import main
from rvp_pymunk.errors import InputError
from rvp_pymunk.io import rosbag_write
from rvp_pymunk.io.carmen import read_carmen
from rvp_pymunk.io.laser import LaserLog, Scan
from rvp_pymunk.io.rosbag import read_laser_bag
from rvp_pymunk.io.rosbag_write import convert, write_bag

DATA = Path(__file__).parent / "data"
ACES = DATA / "aces_small.log"


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (relative name -> content), for before/after comparisons."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _log(n: int = 2) -> LaserLog:
    scans = tuple(Scan(index=k, stamp=1.0 + k, pose=np.array([0.0, 0.0, 0.0]), angle_min=0.0,
                       angle_increment=float(np.float32(0.5)), ranges=np.array([1.0, 2.0]),
                       range_min=float(np.float32(0.05)), range_max=40.0) for k in range(n))
    return LaserLog("made.log", scans)


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


def _one_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rvp: error: "), err
    return lines[0]


# -- 1. --overwrite deletes nothing but an old bag -----------------------------------------------
def test_the_reviews_case_keeps_the_log_and_the_notes(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "d"
    d.mkdir()
    (d / "aces_small.log").write_bytes(ACES.read_bytes())
    (d / "notes.txt").write_text("keep\n")
    before = _tree(tmp_path)
    code, err = _run(["convert", str(d / "aces_small.log"), str(d), "--overwrite"], capsys)
    assert code == 2
    line = _one_line(err)
    assert f"{d}: holds the input log" in line and "refusing" in line
    assert _tree(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]  # no temporary folder left


def _regular_file(p: Path) -> Path:
    (p / "out.txt").write_text("precious\n")
    return p / "out.txt"


def _folder_with_notes(p: Path) -> Path:
    out = write_bag(p / "bag", _log())
    (out / "notes.txt").write_text("mine\n")  # a bag folder plus a user's file
    return out


def _folder_with_subfolder(p: Path) -> Path:
    out = write_bag(p / "bag", _log())
    (out / "sub").mkdir()
    (out / "sub" / "x.mcap").write_text("not ours\n")
    return out


def _folder_without_metadata(p: Path) -> Path:
    (p / "bag").mkdir()
    (p / "bag" / "bag.mcap").write_text("looks like a bag file\n")
    return p / "bag"


def _any_folder_tree(p: Path) -> Path:
    (p / "home" / "docs").mkdir(parents=True)
    (p / "home" / "docs" / "thesis.tex").write_text("\\begin{document}\n")
    (p / "home" / "metadata.yaml").write_text("not a bag\n")
    return p / "home"


def _symlink_to_a_bag(p: Path) -> Path:
    out = write_bag(p / "real", _log())
    (p / "link").symlink_to(out, target_is_directory=True)
    return p / "link"


REFUSED = {
    "regular-file": (_regular_file, "is a file, not a ROS 2 bag folder"),
    "folder-with-notes": (_folder_with_notes, "holds 'notes.txt' besides the bag"),
    "folder-with-subfolder": (_folder_with_subfolder, "holds 'sub' besides the bag"),
    "no-metadata": (_folder_without_metadata, "has no metadata.yaml"),
    "folder-tree": (_any_folder_tree, "holds 'docs' besides the bag"),
    "symlink": (_symlink_to_a_bag, "is a symbolic link"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_overwrite_refuses_what_is_not_a_bag_folder(tmp_path: Path, case: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    make, words = REFUSED[case]
    work = tmp_path / "work"
    work.mkdir()
    out = make(work)
    before = _tree(work)
    code, err = _run(["convert", str(ACES), str(out), "--overwrite"], capsys)
    assert code == 2
    line = _one_line(err)
    assert line.startswith(f"rvp: error: {out}: ") and words in line
    assert _tree(work) == before  # every file still there, unchanged
    with pytest.raises(InputError, match="refusing to delete it"):
        write_bag(out, _log(), overwrite=True)  # the library refuses as well
    assert _tree(work) == before


def test_overwrite_refuses_the_input_log_itself(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.log"
    log.write_bytes(ACES.read_bytes())
    code, err = _run(["convert", str(log), str(log), "--overwrite"], capsys)
    assert code == 2 and f"{log}: is the input log; refusing" in _one_line(err)
    assert log.read_bytes() == ACES.read_bytes()


def test_overwrite_refuses_a_bag_folder_holding_the_input(tmp_path: Path) -> None:
    out = write_bag(tmp_path / "bag", _log())
    src = out / "bag.mcap"  # absurd but possible: the "log" is a file of the bag
    before = _tree(tmp_path)
    with pytest.raises(InputError, match="holds the input log"):
        convert(src, out, overwrite=True)
    assert _tree(tmp_path) == before


def test_overwrite_replaces_a_bag_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = write_bag(tmp_path / "bag", _log(n=5), storage="sqlite3")
    for companion in ("bag.db3-wal", "bag.db3-shm"):  # SQLite's files belong to the bag too
        (out / companion).write_bytes(b"")
    code, _ = _run(["convert", str(ACES), str(out), "--overwrite"], capsys)
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert len(read_laser_bag(out)) == 20
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_a_failed_conversion_keeps_the_old_bag(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = write_bag(tmp_path / "bag", _log(n=5))
    before = _tree(tmp_path)
    real = rosbag_write._write_into

    def dies(bag_dir: Path, *a: Any) -> None:
        real(bag_dir, *a)
        raise RuntimeError("disk full")

    monkeypatch.setattr(rosbag_write, "_write_into", dies)
    with pytest.raises(RuntimeError):
        convert(ACES, out, overwrite=True)
    assert _tree(tmp_path) == before and len(read_laser_bag(out)) == 5


def test_a_failed_swap_puts_the_old_bag_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = write_bag(tmp_path / "bag", _log(n=5))
    before = _tree(tmp_path)
    real = os.replace
    swaps: list[tuple[str, str]] = []

    def swap_fails(a: Any, b: Any) -> None:
        a, b = os.fspath(a), os.fspath(b)
        if str(out) in (a, b):
            swaps.append((Path(a).name, Path(b).name))
            if len(swaps) == 2:  # the old bag is aside; renaming the new one into place fails
                raise OSError(28, "No space left on device")
        real(a, b)

    monkeypatch.setattr(rosbag_write.os, "replace", swap_fails)
    with pytest.raises(OSError, match="No space left"):
        write_bag(out, _log(n=3), overwrite=True)
    assert swaps == [("bag", "bag.old"), ("bag", "bag"), ("bag.old", "bag")]  # aside, fail, back
    assert _tree(tmp_path) == before and len(read_laser_bag(out)) == 5


def test_a_file_added_while_writing_is_not_deleted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = write_bag(tmp_path / "bag", _log(n=5))
    real = rosbag_write._write_into

    def meanwhile(bag_dir: Path, *a: Any) -> None:
        real(bag_dir, *a)
        (out / "added.txt").write_text("written while the bag was converted\n")

    monkeypatch.setattr(rosbag_write, "_write_into", meanwhile)
    with pytest.raises(InputError, match=r"holds 'added\.txt' besides the bag"):
        write_bag(out, _log(n=3), overwrite=True)
    assert (out / "added.txt").is_file() and len(read_laser_bag(out)) == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_without_overwrite_an_existing_bag_is_kept(tmp_path: Path) -> None:
    out = write_bag(tmp_path / "bag", _log(n=5))
    with pytest.raises(InputError, match="exists already"):
        convert(ACES, out)
    assert len(read_laser_bag(out)) == 5


def test_an_out_under_a_file_is_refused_in_the_users_terms(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """A review: 'rvp convert LOG afile/sub' said '.../afile: File exists', and only after
    reading the log."""
    def no(*_a: object, **_k: object) -> None:
        raise AssertionError("the log was read before OUT was checked")

    taken = tmp_path / "afile"
    taken.write_text("x\n")
    for out in (taken / "sub", taken / "sub" / "deeper"):
        with monkeypatch.context() as m:
            m.setattr("rvp_pymunk.io.carmen.read_carmen", no)
            code, err = _run(["convert", str(ACES), str(out)], capsys)
        assert code == 2
        assert _one_line(err) == f"rvp: error: {out}: cannot be made: {taken} is a file, not a folder"
    with pytest.raises(InputError, match="afile is a file, not a folder"):
        write_bag(taken / "sub", _log())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]
    assert taken.read_text() == "x\n"


def test_the_cli_names_the_option_not_the_keyword(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    out = write_bag(tmp_path / "overwrite", _log())
    code, err = _run(["convert", str(ACES), str(out)], capsys)
    assert code == 2
    assert _one_line(err) == f"rvp: error: {out}: exists already (use --overwrite)"


# -- 2. range_max clips nothing the log holds ------------------------------------------------------
def _far_log(tmp_path: Path) -> Path:
    # beams: 45 m and 49.5 m returns, a 0.03 m reading, 81.83 m no-echo, 2 m; then 10 m ... 30 m
    lines = ["FLASER 5 45.0 49.5 0.03 81.83 2.0 1.0 2.0 0.0 1.0 2.0 0.0 10.0 host 10.0",
             "FLASER 5 10.0 20.0 30.0 0.0 5.5 1.0 2.0 0.5 1.0 2.0 0.5 11.0 host 11.0"]
    f = tmp_path / "far.log"
    f.write_text("\n".join(lines) + "\n")
    return f


def test_a_45_m_return_survives_the_round_trip(tmp_path: Path) -> None:
    bag = read_laser_bag(convert(_far_log(tmp_path), tmp_path / "bag"))
    s = bag.scans[0]
    assert s.range_max == float(np.nextafter(np.float32(81.83), np.float32(np.inf)))
    assert s.valid(max_range=49.0).tolist() == [True, False, False, False, True]  # 45 m kept
    assert s.valid(max_range=50.0).tolist() == [True, True, False, False, True]
    assert s.valid().tolist() == [True, True, False, True, True]  # nothing clipped


@pytest.mark.parametrize("max_range", [5.0, 40.0, 45.0, 49.0, 49.6, 81.83, 81.84, 100.0])
def test_bag_and_log_give_the_same_returns(tmp_path: Path, max_range: float) -> None:
    for src in (_far_log(tmp_path), ACES):
        lg = read_carmen(src, max_range=max_range)  # as rvp replay LOG --max-range M
        out = tmp_path / f"bag_{src.stem}"
        bag = read_laser_bag(out if out.exists() else convert(src, out))
        assert len(bag) == len(lg)
        for a, b in zip(lg.scans, bag.scans, strict=True):
            assert np.array_equal(a.points(max_range=max_range), b.points(max_range=max_range))


def test_the_aces_no_echo_readings_are_inside_range_max(tmp_path: Path) -> None:
    bag = read_laser_bag(convert(ACES, tmp_path / "bag"))
    top = max(float(np.max(s.ranges)) for s in read_carmen(ACES).scans)
    assert top == 50.0  # aces writes 50 m for no echo
    assert {s.range_max for s in bag.scans} == {float(np.nextafter(np.float32(50.0), np.float32(60)))}
    assert any(s.valid(max_range=60.0).sum() > s.valid(max_range=49.99).sum() for s in bag.scans)


def _laser_scans(bag: Path) -> list[Any]:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as r:
        conn = [c for c in r.connections if c.topic == "/scan"]
        return [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(conn)]


def test_ros_tools_are_shown_a_range_max_below_the_no_echo_value(tmp_path: Path) -> None:
    """A review: the LaserScans' range_max was above aces' 50 m no-echo value, so RViz2,
    Foxglove and a costmap took those readings (2 % of the beams here, a quarter on the
    campus log) for walls (REP 117: a range above range_max is no return). The LaserScans
    now show 49.99 m; the ranges are as in the log, and read_bag gives the log's limit
    back, so a replay of the bag still sees every return the log has."""
    bag = convert(ACES, tmp_path / "bag")
    shown = _laser_scans(bag)
    assert {float(m.range_max) for m in shown} == {float(np.float32(49.99))}
    log = read_carmen(ACES, max_range=float(np.finfo(np.float32).max))
    for m, s in zip(shown, log.scans, strict=True):
        assert np.array_equal(np.asarray(m.ranges, np.float64), s.ranges)
    assert sum(int((np.asarray(m.ranges) >= m.range_max).sum()) for m in shown) >= 70
    back = read_laser_bag(bag)
    assert {s.range_max for s in back.scans} == {float(np.nextafter(np.float32(50.0),
                                                                    np.float32(60)))}


def test_a_bag_without_our_range_max_reads_its_laserscans_own(tmp_path: Path) -> None:
    """A bag whose meta topic lacks the scans' range_max (a bag written before it, or
    filtered to fewer scans) reads each LaserScan's range_max, as any bag's."""
    old = read_laser_bag(DATA / "aces_small")
    assert [s.range_max for s in old.scans] == [
        float(m.range_max) for m in _laser_scans(DATA / "aces_small")]
    with pytest.raises(InputError, match="shown_range_max: must be"):
        write_bag(tmp_path / "b", _log(), shown_range_max=-1.0)
    back = read_laser_bag(write_bag(tmp_path / "c", _log(), shown_range_max=30.0))
    assert [s.range_max for s in back.scans] == [40.0, 40.0]
    assert {float(m.range_max) for m in _laser_scans(tmp_path / "c")} == {30.0}


def test_a_robotlaser_keeps_its_own_smaller_maximum(tmp_path: Path) -> None:
    line = (f"ROBOTLASER1 0 {-math.pi / 2!r} {math.pi!r} {math.pi / 2!r} 30.0 0.01 0 "
            "3 1.0 45.0 35.0 0 1.0 2.0 0.0 0.9 2.0 0.0 0.1 0.0 0.5 0.3 0.0 1.0 host 1.0")
    (tmp_path / "rl.log").write_text(line + "\n")
    s = read_laser_bag(convert(tmp_path / "rl.log", tmp_path / "bag")).scans[0]
    assert s.range_max == 30.0 and s.valid().tolist() == [True, False, False]


def test_write_bag_keeps_range_max_as_given(tmp_path: Path) -> None:
    lg = _log()
    back = read_laser_bag(write_bag(tmp_path / "bag", lg))
    assert [s.range_max for s in back.scans] == [40.0, 40.0]


# -- 3. OUT is the bag folder, never NAME.mcap/NAME.mcap.mcap ------------------------------------
@pytest.mark.parametrize("name,storage", [("c7.mcap", "mcap"), ("c7.db3", "sqlite3"),
                                          ("c7.MCAP", "mcap"), ("c7.db3", "mcap"),
                                          ("c7.bag", "mcap"), ("c7.BAG", "sqlite3")])
def test_an_out_named_like_a_bag_file_is_refused(tmp_path: Path, name: str, storage: str,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / name
    code, err = _run(["convert", str(ACES), str(out), "--storage", storage], capsys)
    assert code == 2
    line = _one_line(err)
    ext = ".mcap" if storage == "mcap" else ".db3"
    assert line.startswith(f"rvp: error: {out}: OUT is the bag folder") and f"use {tmp_path / 'c7'}" in line
    assert f"hold c7{ext}" in line
    if name.lower().endswith(".bag"):  # a review: run.bag was made, and replay could not open it
        assert "a .bag is a ROS 1 bag file" in line
    assert list(tmp_path.iterdir()) == []


def test_the_bag_folder_holds_name_dot_mcap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["convert", str(ACES), str(tmp_path / "c7")]) == 0
    assert sorted(p.name for p in (tmp_path / "c7").iterdir()) == ["c7.mcap", "metadata.yaml"]
    assert capsys.readouterr().out.strip().endswith(f"-> {tmp_path / 'c7'} (mcap)")


def test_help_explains_out_and_overwrite(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["convert", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "ros2 bag record -o NAME" in text
    assert "An OUT ending in .mcap, .db3 or .bag (a ROS 1 bag file) is refused" in text
    assert "replace OUT if it is a ROS 2 bag folder" in text


# -- 4. a bad log line reaches the user as file:line ---------------------------------------------
def test_an_infinite_timestamp_stops_convert_at_its_line(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "bad.log"
    f.write_text("FLASER 2 1.0 2.0 0 0 0 0 0 0 1.0 host 1.0\n"
                 "FLASER 2 1.0 2.0 0 0 0 0 0 0 1e400 host 1.0\n")
    code, err = _run(["convert", str(f), str(tmp_path / "bag")], capsys)
    assert code == 2 and _one_line(err).startswith(f"rvp: error: {f}:2: FLASER: NaN or infinite timestamp")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.log"]


def test_when_neither_bag_can_be_put_in_place_both_are_kept(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: a failed swap whose put-back failed too deleted the old bag."""
    out = write_bag(tmp_path / "bag", _log(n=5))
    real = os.replace
    calls: list[int] = []

    def fails_after_aside(a: Any, b: Any) -> None:
        if str(out) in (os.fspath(a), os.fspath(b)):
            calls.append(1)
            if len(calls) >= 2:  # the old bag is aside; the swap and the put-back both fail
                raise OSError(39, "Directory not empty")
        real(a, b)

    monkeypatch.setattr(rosbag_write.os, "replace", fails_after_aside)
    with pytest.raises(InputError, match="old bag could not be put back") as err:
        write_bag(out, _log(n=3), overwrite=True)
    monkeypatch.setattr(rosbag_write.os, "replace", real)
    kept = [p for p in tmp_path.rglob("metadata.yaml")]
    assert len(kept) == 2  # the old bag and the new one, both where the error says
    olds = [p.parent for p in kept if p.parent.name == "bag.old"]
    assert len(olds) == 1 and str(olds[0]) in str(err.value)
    assert len(read_laser_bag(olds[0])) == 5


def test_overwrite_from_inside_the_bag_by_a_relative_path(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: `cd b && rvp convert LOG ../b --overwrite` moved the current folder away and
    left the bag in a hidden temporary folder."""
    out = write_bag(tmp_path / "b", _log(n=5))
    monkeypatch.chdir(out)
    write_bag(Path("..") / "b", _log(n=3), overwrite=True)
    assert len(read_laser_bag(tmp_path / "b")) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]  # no temporary folder left
