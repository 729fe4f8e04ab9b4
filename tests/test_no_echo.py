"""Returns that may be a laser's no-echo value are reported, never dropped."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rvp_pymunk.cli import main
from rvp_pymunk.io.carmen import read_carmen
from rvp_pymunk.io.laser import NO_ECHO_BAND, LaserLog, Scan, suspect_no_echo
from rvp_pymunk.online.replay import replay

LIDAR = Path(__file__).resolve().parents[1] / "scenes" / "lidar"


def log_of(ranges: np.ndarray, per_scan: int = 100) -> LaserLog:
    r = np.asarray(ranges, dtype=np.float32).astype(np.float64)
    scans = tuple(Scan(index=k, stamp=float(k), pose=np.array([0.2 * k, 0.0, 0.0]),
                       angle_min=-1.5, angle_increment=3.0 / per_scan,
                       ranges=r[k * per_scan:(k + 1) * per_scan], range_min=0.05, range_max=40.0)
                  for k in range(len(r) // per_scan))
    return LaserLog("synthetic", scans)


@settings(max_examples=60, deadline=None)
@given(code=st.floats(5.0, 39.0), k=st.integers(0, 60), seed=st.integers(0, 2**32 - 1))
def test_a_repeated_largest_value_is_suspect_exactly_when_it_is_many(code: float, k: int,
                                                                   seed: int) -> None:
    rng = np.random.default_rng(seed)
    real = rng.uniform(0.5, code - 0.5, 4000 - k)  # every real return well below the code
    ranges = rng.permutation(np.r_[real, np.full(k, code)])
    lg = log_of(ranges)
    got = suspect_no_echo(lg)
    if k >= 10:  # written 10 times, by many beams, from poses 7.8 m apart, a spike
        assert got is not None and got.readings >= k
        assert got.high == pytest.approx(code, abs=1e-5)
        # its max_range drops every reading of the code and keeps every return more than
        # NO_ECHO_BAND + 1 cm below it
        kept = np.concatenate([s.ranges[s.valid(got.max_range)] for s in lg.scans])
        assert not np.any(np.isclose(kept, code, atol=1e-5))
        below = np.concatenate([s.ranges[s.valid()] for s in lg.scans])
        below = below[below < code - NO_ECHO_BAND - 0.01]
        assert len(kept) >= len(below)
        # below that max_range nothing is suspect any more (the real returns are all distinct)
        assert suspect_no_echo(lg, got.max_range) is None
    else:
        assert got is None


def test_a_spread_of_far_returns_is_not_suspect() -> None:
    # a robot standing still before a far wall: the same 30 beams each scan, each a bit
    # farther than its neighbour (1 cm quantised): the top 10 cm are many, no value dominates
    per = np.r_[np.linspace(1.0, 9.0, 70), np.round(np.linspace(11.6, 11.9, 30), 2)]
    assert suspect_no_echo(log_of(np.tile(per, 40))) is None


def test_a_long_corridors_grazing_beams_are_not_suspect() -> None:
    # a robot drives down a straight corridor 2 m wide: the beams 2 degrees off its axis hit
    # the walls 28.65 m ahead from every pose, the log's largest return, scan after scan
    a = np.deg2rad(np.arange(-90, 91))
    with np.errstate(divide="ignore"):
        r = np.where(np.abs(np.sin(a)) >= np.sin(np.deg2rad(2)), 1.0 / np.abs(np.sin(a)), np.inf)
    r = np.round(r, 2)
    scans = tuple(Scan(index=k, stamp=float(k), pose=np.array([0.5 * k, 0.0, 0.0]),
                       angle_min=-np.pi / 2, angle_increment=np.pi / 180, ranges=r,
                       range_min=0.05, range_max=40.0) for k in range(200))
    assert suspect_no_echo(LaserLog("corridor", scans)) is None


def coded_log() -> LaserLog:
    """50 readings of a 32.763 m code spread over ten scans 0.2 m apart, among 950 returns."""
    ranges = np.r_[np.full(50, 32.763), np.linspace(1.0, 20.0, 950)]
    return log_of(np.random.default_rng(0).permutation(ranges))


def test_a_laserscan_is_trusted_to_its_range_max() -> None:
    lg = coded_log()
    assert suspect_no_echo(lg) is not None
    scans = tuple(replace(s, kind="LaserScan") for s in lg.scans)
    assert suspect_no_echo(LaserLog("bag", scans)) is None


def test_nothing_is_dropped_by_the_suspicion() -> None:
    lg = coded_log()
    before = [s.points() for s in lg.scans]
    rep = replay(lg, every=3, lookahead=0.6, resolution=0.1)
    echo = rep.summary["no_echo_suspect"]
    assert echo["readings"] == 50 and echo["max_range"] == 32.76
    assert all(np.array_equal(a, s.points()) for a, s in zip(before, lg.scans, strict=True))


def test_a_robot_standing_still_before_a_far_wall_is_not_suspect() -> None:
    # seattle's scan 80 looks through an opening at a flat wall: 19 beams read exactly
    # 4.76 m, its farthest return; ten copies of it are a robot standing still
    s = read_carmen(LIDAR / "seattle-corrected.log.gz").scans[80]
    assert suspect_no_echo(LaserLog("still", (s,) * 10)) is None


def test_a_moving_robot_in_a_room_is_not_suspect() -> None:
    # 181 beams, 1 cm steps, 5 mm noise, driving down a 20 m x 3 m hall: far walls repeat
    # their quantised ranges now and then, from many beams and poses, but never as a spike
    rng = np.random.default_rng(3)
    a = np.deg2rad(np.arange(-90, 91))
    scans = []
    for k in range(300):
        x, y = 1.0 + 0.06 * k, 1.5
        c, sn = np.cos(a), np.sin(a)
        with np.errstate(divide="ignore"):
            tx = np.where(c > 0, (20.0 - x) / c, np.where(c < 0, -x / c, np.inf))
            ty = np.where(sn > 0, (3.0 - y) / sn, np.where(sn < 0, -y / sn, np.inf))
        r = np.round((np.minimum(tx, ty) + rng.normal(0, 0.005, len(a))) / 0.01) * 0.01
        scans.append(Scan(index=k, stamp=float(k), pose=np.array([x, y, 0.0]),
                          angle_min=-np.pi / 2, angle_increment=np.pi / 180,
                          ranges=r.astype(np.float32).astype(np.float64), range_min=0.05,
                          range_max=40.0))
    assert suspect_no_echo(LaserLog("hall", tuple(scans))) is None


def test_a_stray_far_return_does_not_hide_the_code() -> None:
    lg = read_carmen(LIDAR / "orebro-corrected.log.gz")
    first = lg.scans[0]
    r = first.ranges.copy()
    r[90] = 35.0  # one reading beyond the code
    stray = LaserLog("stray", (replace(first, ranges=r), *lg.scans[1:]))
    ne = suspect_no_echo(stray)
    assert ne is not None and ne.high == pytest.approx(32.767, abs=1e-3)


def test_orebro_at_its_own_value_still_reports_what_is_left() -> None:
    # --max-range 32.76 (the README's "32.76 m") leaves 33 readings of 32.759 m, from 29 beams
    ne = suspect_no_echo(read_carmen(LIDAR / "orebro-corrected.log.gz", max_range=32.76))
    assert ne is not None and ne.readings == 33 and ne.max_range == 32.75


def test_the_shipped_logs_only_orebro_is_suspect_under_40_m() -> None:
    for name in ("aces", "fhw", "seattle"):
        assert suspect_no_echo(read_carmen(LIDAR / f"{name}-corrected.log.gz")) is None
    ne = suspect_no_echo(read_carmen(LIDAR / "orebro-corrected.log.gz"))
    assert ne is not None and ne.readings == 968 and ne.max_range == 32.75
    # a --max-range below the no-echo values (32.7 m; the logs' README gives 32.64-32.75) leaves
    # nothing suspect
    assert suspect_no_echo(read_carmen(LIDAR / "orebro-corrected.log.gz", max_range=32.7)) is None


def test_the_command_line_says_it_and_summary_records_it(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    rows = []
    for k in range(12):
        r = [2.0 + 0.01 * b for b in range(90)] + [8.191] * 10  # a SICK in 8 m mode
        rows.append(f"FLASER 100 {' '.join(map(repr, r))} {0.5 * k} 0.0 0.0 {0.5 * k} 0.0 0.0 "
                    f"{float(k)} host {float(k)}")
    src = tmp_path / "sick.log"
    src.write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"
    assert main(["replay", str(src), "--out", str(out), "--lookahead", "2"]) == 0
    said = capsys.readouterr().out
    assert "120 returns (10.0 %) at 8.191 m" in said and "--max-range 8.19" in said
    assert "may be the laser's no-echo value" in said
    summary = json.loads((out / "summary.json").read_text())
    assert summary["no_echo_suspect"]["max_range"] == 8.19
    assert main(["replay", str(src), "--out", str(out), "--lookahead", "2",
                 "--max-range", "8.19"]) == 0
    assert "no-echo" not in capsys.readouterr().out
    assert json.loads((out / "summary.json").read_text())["no_echo_suspect"] is None
