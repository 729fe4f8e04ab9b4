"""rvp_pymunk.io.carmen: the shipped CARMEN logs, the beam convention, and bad files."""

from __future__ import annotations

import gzip
import hashlib
import math
import re
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from rvp_pymunk.errors import InputError
from rvp_pymunk.io.carmen import MAX_POSE_COORD, read_carmen

LIDAR = Path(__file__).resolve().parent.parent / "scenes" / "lidar"

# name: (laser lines, beams), from the shared README
SHIPPED = {
    "aces-corrected.log.gz": (440, 180),
    "fhw-corrected.log.gz": (488, 180),
    "freiburg-campus-corrected.log.gz": (2008, 360),
    "orebro-corrected.log.gz": (237, 181),
    "seattle-corrected.log.gz": (241, 361),
}

TAIL = "1.0 host 1.0"  # timestamp host logger_timestamp


def _flaser(ranges: list[float], pose: tuple[float, float, float], n: int | None = None) -> str:
    n = len(ranges) if n is None else n
    r = " ".join(repr(x) for x in ranges)
    p = " ".join(repr(x) for x in pose)
    return f"FLASER {n} {r} {p} {p} {TAIL}"


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def test_checksums_match_the_readme() -> None:
    text = (LIDAR / "README.md").read_text()
    sums = dict((name, digest) for digest, name in re.findall(r"^([0-9a-f]{64})  (\S+)$", text, re.M))
    assert set(sums) == set(SHIPPED)
    for name, digest in sums.items():
        assert hashlib.sha256((LIDAR / name).read_bytes()).hexdigest() == digest, name


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_logs_parse(name: str) -> None:
    lines, beams = SHIPPED[name]
    lg = read_carmen(LIDAR / name)
    assert len(lg) == lines
    assert {len(s.ranges) for s in lg.scans} == {beams}
    assert [s.index for s in lg.scans] == list(range(lines))
    assert {s.kind for s in lg.scans} == {"FLASER"}
    assert lg.skipped == {"NEFF": lines}        # the scan matcher's lines, one per scan
    s = lg.scans[0]
    inc = math.pi / beams if beams % 2 == 0 else math.pi / (beams - 1)
    assert s.angle_increment == float(np.float32(inc))
    assert s.angle_min == float(np.float32(-math.pi / 2))
    assert s.range_max == 40.0
    tr = lg.trajectory
    assert np.all(np.isfinite(tr)) and np.all(np.abs(tr[:, 2]) <= math.pi)
    assert all(s.ranges.dtype == np.float64 for s in lg.scans)
    assert np.array_equal(s.ranges, s.ranges.astype(np.float32).astype(np.float64))
    # ranges >= 40 m (the no-echo readings of all but orebro) and <= 0.05 m are no return
    for sc in lg.scans[:20]:
        ok = sc.valid()
        assert np.all((sc.ranges[ok] > 0.05) & (sc.ranges[ok] < 40.0))
        assert not np.any(ok[(sc.ranges <= 0.05) | (sc.ranges >= 40.0)])


NO_ECHO_ROW = re.compile(r"^\| `([a-z-]+)` \| ([^|]+) \| ([\d,]+) \| ([\d.]+) \|$", re.M)


def test_readme_no_echo_values_are_the_measured_ones() -> None:
    # README: per log, the most frequent range >= 30 m, then the values within 0.1 m of it that
    # occur more than once, with their counts; the reading count; the largest other range
    text = (LIDAR / "README.md").read_text()
    rows = NO_ECHO_ROW.findall(text)
    assert sorted(f"{name}-corrected.log.gz" for name, *_ in rows) == sorted(SHIPPED)
    assert "81.83 m when nothing echoes" not in text
    for name, values, total, largest in rows:
        r = np.concatenate([s.ranges for s in read_carmen(LIDAR / f"{name}-corrected.log.gz").scans])
        counts = Counter(np.round(r[r >= 30], 3).tolist())
        listed = [(float(v), int(n.replace(",", "")))
                  for v, n in re.findall(r"([\d.]+) \(([\d,]+)\)", values)]
        mode = listed[0][0]
        assert listed[0] == counts.most_common(1)[0], name
        assert sorted(listed[1:], key=lambda vn: -vn[1]) == listed[1:], name
        assert {(v, n) for v, n in counts.items() if abs(v - mode) < 0.1 and n > 1} == set(listed), name
        assert int(total.replace(",", "")) == r.size, name
        other = r[~np.isin(np.round(r, 3), [v for v, _ in listed])]
        assert round(float(other.max()), 2) == float(largest), name
    # orebro's no-echo readings are below the default 40 m, as the README warns
    assert "orebro" in text and "--max-range 32.7" in text


def test_even_beam_count_points(tmp_path: Path) -> None:
    # n = 4, increment pi/4 from -pi/2; pose (1, 2) heading pi/2: world angles 0, 45, 90, 135 deg
    f = _write(tmp_path / "even.log", [_flaser([1.0, 2.0, 3.0, 4.0], (1.0, 2.0, math.pi / 2))])
    s = read_carmen(f).scans[0]
    r2 = math.sqrt(2.0)
    expected = [[2.0, 2.0], [1.0 + r2, 2.0 + r2], [1.0, 5.0], [1.0 - 2 * r2, 2.0 + 2 * r2]]
    np.testing.assert_allclose(s.points(), expected, atol=1e-6)


def test_odd_beam_count_points_and_no_return_limits(tmp_path: Path) -> None:
    # n = 5, increment pi/4 (pi / (n - 1)) from -pi/2; 0.05 and 40 are no return, 0.051 is one
    f = _write(tmp_path / "odd.log", [_flaser([1.0, 0.05, 40.0, 39.99, 0.051], (0.0, 0.0, 0.0))])
    s = read_carmen(f).scans[0]
    c = 39.99 / math.sqrt(2.0)
    np.testing.assert_allclose(s.points(), [[0.0, -1.0], [c, c], [0.0, 0.051]], atol=1e-5)
    assert s.valid().tolist() == [True, False, False, True, True]


def test_max_range_keyword(tmp_path: Path) -> None:
    f = _write(tmp_path / "mr.log", [_flaser([1.0, 30.0], (0.0, 0.0, 0.0))])
    assert len(read_carmen(f).scans[0].points()) == 2
    assert len(read_carmen(f, max_range=20.0).scans[0].points()) == 1


def test_robotlaser1_line(tmp_path: Path) -> None:
    # 3 readings from -pi/2 every pi/2, 2 remissions, laser at (1, 2) heading 0
    line = (f"ROBOTLASER1 0 {-math.pi / 2!r} {math.pi!r} {math.pi / 2!r} 30.0 0.01 0 "
            f"3 1.0 2.0 35.0 2 0.5 0.6 1.0 2.0 0.0 0.9 2.0 0.0 0.1 0.0 0.5 0.3 0.0 {TAIL}")
    lg = read_carmen(_write(tmp_path / "rl.log", [line]))
    s = lg.scans[0]
    assert s.kind == "ROBOTLASER1" and s.range_max == 30.0    # the laser's own max_range
    np.testing.assert_allclose(s.points(), [[1.0, 1.0], [3.0, 2.0]], atol=1e-6)
    np.testing.assert_array_equal(s.pose, [1.0, 2.0, 0.0])


def test_rlaser_odom_param_and_unknown_types_counted(tmp_path: Path) -> None:
    lines = [
        "# CARMEN Logfile", "", "PARAM robot_front_laser_max 81.9 1.0 host 1.0",
        "ODOM 1.5 2.5 0.25 0.1 0.0 0.0 3.0 host 3.0",
        "RAWLASER1 0 -1.57 3.14 0.0175 81.9 0.01 0 2 1.0 2.0 0 4.0 host 4.0",
        "TRUEPOS 0 0 0 0 0 0 5.0 host 5.0", "SYNC tag 6.0 host 6.0", "TRUEPOS 1 1 1 1 1 1 7.0 h 7",
        _flaser([1.0, 2.0], (0.0, 0.0, 7.0)).replace("FLASER", "RLASER"),
    ]
    lg = read_carmen(_write(tmp_path / "mixed.log", lines))
    assert lg.skipped == {"RAWLASER1": 1, "TRUEPOS": 2, "SYNC": 1}
    assert lg.params == {"robot_front_laser_max": "81.9"}
    assert lg.odometry.tolist() == [[3.0, 1.5, 2.5, 0.25]]
    s = lg.scans[0]
    assert s.kind == "RLASER"
    assert s.pose[2] == round(7.0 - 2 * math.pi, 9)          # canonical_yaw


def test_log_and_gz_give_identical_laser_logs(tmp_path: Path) -> None:
    gz = LIDAR / "orebro-corrected.log.gz"
    plain = tmp_path / "orebro.log"
    plain.write_bytes(gzip.decompress(gz.read_bytes()))
    a, b = read_carmen(gz), read_carmen(plain)
    assert len(a) == len(b)
    for x, y in zip(a.scans, b.scans, strict=True):
        assert (x.index, x.stamp, x.angle_min, x.angle_increment, x.range_min, x.range_max,
                x.kind) == (y.index, y.stamp, y.angle_min, y.angle_increment, y.range_min,
                            y.range_max, y.kind)
        assert np.array_equal(x.pose, y.pose) and np.array_equal(x.ranges, y.ranges)
    assert np.array_equal(a.odometry, b.odometry)
    assert (a.params, a.skipped) == (b.params, b.skipped)


GOOD = _flaser([1.0, 2.0, 3.0, 4.0], (0.0, 0.0, 0.0))
BAD_LINES = {
    "truncated": ("FLASER 4 1.0 2.0 3.0", "truncated line"),
    "wrong_beam_count": (_flaser([1.0, 2.0, 3.0], (0.0, 0.0, 0.0), n=4), "wrong beam count"),
    "too_many_ranges": (_flaser([1.0, 2.0, 3.0, 4.0, 5.0], (0.0, 0.0, 0.0), n=4), "wrong beam count"),
    "non_numeric_range": (GOOD.replace(" 2.0 ", " 2.0x ", 1), "non-numeric"),
    "non_numeric_count": (GOOD.replace("FLASER 4", "FLASER four"), "non-numeric"),
    "fractional_count": (GOOD.replace("FLASER 4", "FLASER 4.5"), "integer"),
    "nan_pose": (_flaser([1.0, 2.0, 3.0, 4.0], (0.0, float("nan"), 0.0)), "NaN"),
    "inf_heading": (_flaser([1.0, 2.0, 3.0, 4.0], (0.0, 0.0, float("inf"))), "NaN or infinite"),
    "odom_non_numeric": ("ODOM 0 0 zero 0 0 0 1.0 host 1.0", "non-numeric"),
    "odom_truncated": ("ODOM 0 0", "truncated"),
    "odom_nan": ("ODOM nan 0 0 0 0 0 1.0 host 1.0", "NaN"),
    "param_truncated": ("PARAM lonely", "truncated"),
    "robotlaser_truncated": ("ROBOTLASER1 0 -1.57 3.14 1.57 30 0.01 0 3 1.0 2.0 35.0 0 1.0 2.0",
                             "truncated"),
    "robotlaser_wrong_count": ("ROBOTLASER1 0 -1.57 3.14 1.57 30 0.01 0 3 1.0 2.0 0 "
                               f"1 2 0 1 2 0 0 0 0 0 0 {TAIL}", "wrong beam count"),
    # absurd values: 1e400 parses as inf; 1e308 is finite but no place on a map
    "inf_timestamp": (GOOD.replace(TAIL, "1e400 host 1.0"), "NaN or infinite timestamp '1e400'"),
    "nan_timestamp": (GOOD.replace(TAIL, "nan host 1.0"), "NaN or infinite timestamp"),
    "huge_x": (_flaser([1.0, 2.0, 3.0, 4.0], (1e308, 0.0, 0.0)), r"above 1e\+07 m"),
    "huge_y": (_flaser([1.0, 2.0, 3.0, 4.0], (0.0, -1.5e7, 0.0)), r"pose x y theta .*above 1e\+07 m"),
    "huge_odometry": (GOOD.replace("0.0 0.0 0.0 1.0 host", "0.0 2e7 0.0 1.0 host"),
                      r"odometry pose .*above 1e\+07 m"),
    "nan_range": (GOOD.replace(" 2.0 ", " nan ", 1), r"NaN range 'nan' at beam 1 \(field 3\)"),
    "odom_inf_timestamp": ("ODOM 0 0 0 0 0 0 1e400 host 1.0", "NaN or infinite timestamp"),
    "odom_huge": ("ODOM 0 1e308 0 0 0 0 1.0 host 1.0", r"above 1e\+07 m"),
    "robotlaser_inf_timestamp": ("ROBOTLASER1 0 -1.57 3.14 1.57 30 0.01 0 3 1.0 2.0 3.0 0 "
                                 "1 2 0 1 2 0 0 0 0 0 0 1e400 host 1.0", "NaN or infinite timestamp"),
    "robotlaser_huge_pose": ("ROBOTLASER1 0 -1.57 3.14 1.57 30 0.01 0 3 1.0 2.0 3.0 0 "
                             f"1e308 2 0 1 2 0 0 0 0 0 0 {TAIL}", r"laser pose .*above 1e\+07 m"),
    "robotlaser_huge_robot": ("ROBOTLASER1 0 -1.57 3.14 1.57 30 0.01 0 3 1.0 2.0 3.0 0 "
                              f"1 2 0 1 -3e7 0 0 0 0 0 0 {TAIL}", r"robot pose .*above 1e\+07 m"),
    "robotlaser_max_range_below_floor": ("ROBOTLASER1 0 -1.57 3.14 1.57 0.05 0.01 0 3 1.0 2.0 3.0 0 "
                                         f"1 2 0 1 2 0 0 0 0 0 0 {TAIL}",
                                         r"max_range '0.05' is not above the 0.05 m floor"),
    "robotlaser_nan_range": ("ROBOTLASER1 0 -1.57 3.14 1.57 30 0.01 0 3 1.0 NaN 3.0 0 "
                             f"1 2 0 1 2 0 0 0 0 0 0 {TAIL}", r"NaN range 'NaN' at beam 1 \(field 10\)"),
}


@pytest.mark.parametrize("case", sorted(BAD_LINES))
def test_bad_line_names_file_and_line(tmp_path: Path, case: str) -> None:
    bad, what = BAD_LINES[case]
    f = _write(tmp_path / f"{case}.log", ["# header", GOOD, bad, GOOD])
    with pytest.raises(InputError, match=rf"{re.escape(str(f))}:3: .*({what})"):
        read_carmen(f)


def test_bounds_and_huge_ranges_are_accepted(tmp_path: Path) -> None:
    # |x|, |y| at the bound are fine; a range too large for float32 (or 1e400, inf) is no return
    # without a numpy overflow warning
    lines = [_flaser([1.0, 1e39, 2.0, 3.0], (1e7, -1e7, 0.0)),
             GOOD.replace(" 2.0 ", " 1e400 ", 1).replace(" 3.0 ", " -inf ", 1)]
    f = _write(tmp_path / "edge.log", lines)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lg = read_carmen(f)
    assert MAX_POSE_COORD == 1e7
    assert lg.scans[0].pose.tolist() == [1e7, -1e7, 0.0]
    assert lg.scans[0].ranges.tolist() == [1.0, math.inf, 2.0, 3.0]
    assert lg.scans[0].valid().tolist() == [True, False, True, True]
    assert lg.scans[1].ranges.tolist() == [1.0, math.inf, -math.inf, 4.0]
    assert lg.scans[1].valid().tolist() == [True, False, False, True]


def _gz_corrupt(tmp_path: Path) -> Path:
    data = bytearray(gzip.compress(("\n".join([GOOD] * 2000) + "\n").encode()))
    for k in range(len(data) // 2, len(data) // 2 + 40):
        data[k] ^= 0xFF
    f = tmp_path / "corrupt.log.gz"
    f.write_bytes(bytes(data))
    return f


def _gz_truncated(tmp_path: Path) -> Path:
    data = gzip.compress(("\n".join([GOOD] * 2000) + "\n").encode())
    f = tmp_path / "truncated.log.gz"
    f.write_bytes(data[: len(data) // 2])
    return f


def _gz_bad_trailer(tmp_path: Path) -> Path:
    data = bytearray(gzip.compress((GOOD + "\n").encode()))
    data[-8] ^= 0xFF   # CRC
    f = tmp_path / "crc.log.gz"
    f.write_bytes(bytes(data))
    return f


def _empty(tmp_path: Path) -> Path:
    return _write(tmp_path / "empty.log", ["# only a comment", "ODOM 0 0 0 0 0 0 1.0 host 1.0"])


@pytest.mark.parametrize("make", [_gz_corrupt, _gz_truncated, _gz_bad_trailer],
                         ids=["corrupt", "truncated", "bad_crc"])
def test_bad_gzip_names_file_and_line(tmp_path: Path, make: object) -> None:
    f = make(tmp_path)  # type: ignore[operator]
    with pytest.raises(InputError, match=rf"{re.escape(str(f))}:\d+: corrupt or truncated gzip"):
        read_carmen(f)


def test_log_without_laser_lines_names_the_file(tmp_path: Path) -> None:
    f = _empty(tmp_path)
    with pytest.raises(InputError, match=rf"{re.escape(str(f))}: no laser message"):
        read_carmen(f)


def test_size_cap(tmp_path: Path) -> None:
    f = _write(tmp_path / "big.log", [GOOD] * 100)
    with pytest.raises(InputError, match=rf"{re.escape(str(f))}:\d+: the log is larger than 1000 bytes"):
        read_carmen(f, max_bytes=1000)
    assert len(read_carmen(f)) == 100


def test_missing_file_is_oserror(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        read_carmen(tmp_path / "nope.log")


@pytest.mark.parametrize("first", ["# CARMEN Logfile", "FLASER"], ids=["comment", "flaser"])
@pytest.mark.parametrize("gz", [False, True], ids=["plain", "gzip"])
def test_a_utf8_byte_order_mark_is_ignored(tmp_path: Path, first: str, gz: bool) -> None:
    """A review: a BOM made the first line an unknown message "\\ufeff#", and a first FLASER
    line was dropped as one."""
    lines = [_flaser([1.0, 2.0, 3.0, 4.0], (0.5 * k, 0.0, 0.0)) for k in range(3)] + ["NEFF 30"]
    if first != "FLASER":
        lines.insert(0, first)
    plain = _write(tmp_path / "plain.log", lines).read_bytes()
    data = b"\xef\xbb\xbf" + plain
    bom = tmp_path / ("bom.log.gz" if gz else "bom.log")
    bom.write_bytes(gzip.compress(data) if gz else data)
    want, got = read_carmen(tmp_path / "plain.log"), read_carmen(bom)
    assert got.skipped == want.skipped == {"NEFF": 1}
    assert len(got) == len(want) == 3
    assert got.trajectory.tobytes() == want.trajectory.tobytes()
    assert [s.ranges.tobytes() for s in got.scans] == [s.ranges.tobytes() for s in want.scans]


def test_fields_after_the_logger_timestamp_and_a_numeric_host_are_read(tmp_path: Path) -> None:
    """CARMEN's own reader ignores fields after the logger timestamp, and a host may be
    named by a number; both were refused ("non-numeric field 'host'", "no host field")."""
    good = _flaser([1.0, 2.0, 3.0, 4.0], (1.0, 2.0, 0.5))
    ref = read_carmen(_write(tmp_path / "ref.log", [good])).scans[0]
    extra = read_carmen(_write(tmp_path / "extra.log", [good + " 7 more"])).scans[0]
    numeric = read_carmen(_write(tmp_path / "num.log", [good.replace(" host ", " 42 ")])).scans[0]
    for s in (extra, numeric):
        np.testing.assert_array_equal(s.ranges, ref.ranges)
        np.testing.assert_array_equal(s.pose, ref.pose)
        assert s.stamp == ref.stamp
    # a word among the numbers is still named, and a wrong count still refused
    bad = good.replace(" 2.0 3.0 ", " 2.0 x3 ", 1)
    with pytest.raises(InputError, match=r"non-numeric field 'x3' \(field 4\)"):
        read_carmen(_write(tmp_path / "bad.log", [bad]))
    with pytest.raises(InputError, match="wrong beam count"):
        read_carmen(_write(tmp_path / "n.log", [_flaser([1.0, 2.0, 3.0, 4.0], (1.0, 2.0, 0.5), n=3)]))


def test_a_numeric_host_does_not_hide_a_wrong_beam_count(tmp_path: Path) -> None:
    """A second review: with the host a number, n = 3 over four ranges was read, the fourth
    range taken for x (a scan placed in the wrong world)."""
    line = _flaser([1.0, 2.0, 3.0, 4.0], (10.0, 20.0, 0.5), n=3).replace(" host ", " 7 ")
    with pytest.raises(InputError, match=r"truncated line|wrong beam count"):
        read_carmen(_write(tmp_path / "n.log", [line]))
