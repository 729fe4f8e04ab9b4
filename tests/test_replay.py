"""rvp replay: records, chords, the feasibility witness, the exact check, the command line."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rvp_pymunk import Params, cli
from rvp_pymunk.errors import InputError
from rvp_pymunk.io.carmen import read_carmen
from rvp_pymunk.io.laser import LaserLog, Scan
from rvp_pymunk.online.replay import exact_clearance, load_log, replay, write_replay

LIDAR = Path(__file__).resolve().parent.parent / "scenes" / "lidar"
FIELDS = {"scan", "pose", "global_path", "path", "status", "safe", "feasible", "min_clearance",
          "planner_min_clearance", "false_safe", "time_s"}


# -- oracles, independent of the package ----------------------------------------------------
def brute_clearance(path: np.ndarray, points: np.ndarray) -> float:
    """Exact distance from a polyline to points: every segment against every point."""
    path = np.asarray(path, dtype=float)
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) == 0:
        return math.inf
    a, b = path[:-1, None, :], path[1:, None, :]
    ab = b - a
    den = (ab**2).sum(-1)
    t = np.clip(((points[None] - a) * ab).sum(-1) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    q = a + t[..., None] * ab
    return float(np.sqrt(((points[None] - q) ** 2).sum(-1)).min())


def walk(xy: np.ndarray, i: int, length: float) -> np.ndarray:
    """The point ``length`` metres after vertex ``i`` along ``xy``, by walking the segments."""
    left = length
    for k in range(i, len(xy) - 1):
        seg = float(np.hypot(*(xy[k + 1] - xy[k])))
        if seg >= left and seg > 0:
            return xy[k] + (left / seg) * (xy[k + 1] - xy[k])
        left -= seg
    raise AssertionError("trajectory too short")


# -- synthetic logs -------------------------------------------------------------------------
def raycast(pose: np.ndarray, angles: np.ndarray, walls: list[tuple[float, float, float, float]]
            ) -> np.ndarray:
    """Ranges from ``pose`` along ``pose[2] + angles`` to the nearest wall segment (inf: none)."""
    out = np.full(len(angles), np.inf)
    d = np.column_stack([np.cos(pose[2] + angles), np.sin(pose[2] + angles)])
    for x0, y0, x1, y1 in walls:
        e = np.array([x1 - x0, y1 - y0])
        w = np.array([x0 - pose[0], y0 - pose[1]])
        den = d[:, 0] * e[1] - d[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (w[0] * e[1] - w[1] * e[0]) / den
            u = (w[0] * d[:, 1] - w[1] * d[:, 0]) / den
        hit = (np.abs(den) > 1e-12) & (t > 0) & (u >= 0) & (u <= 1)
        out[hit] = np.minimum(out[hit], t[hit])
    return out


def corridor_log(n: int = 40, step: float = 0.5, half_width: float = 1.0,
                 extra: list[tuple[float, float, float, float]] | None = None) -> LaserLog:
    walls = [(-5.0, half_width, 60.0, half_width), (-5.0, -half_width, 60.0, -half_width)]
    walls += extra or []
    angles = -math.pi / 2 + np.arange(181) * math.pi / 180
    scans = []
    for k in range(n):
        pose = np.array([k * step, 0.0, 0.0])
        scans.append(Scan(index=k, stamp=float(k), pose=pose, angle_min=-math.pi / 2,
                          angle_increment=math.pi / 180, ranges=raycast(pose, angles, walls),
                          range_min=0.05, range_max=40.0))
    return LaserLog(source="corridor", scans=tuple(scans))


def write_carmen(lg: LaserLog, path: Path) -> Path:
    lines = ["# synthetic CARMEN log", "PARAM robot_use_laser on nohost 0"]
    for s in lg.scans:
        r = " ".join(f"{v:.4f}" if np.isfinite(v) else "81.83" for v in s.ranges)
        p = " ".join(repr(float(v)) for v in s.pose)
        lines.append(f"FLASER {len(s.ranges)} {r} {p} {p} {s.stamp!r} test {s.stamp!r}")
        lines.append("NEFF 30")
    path.write_text("\n".join(lines) + "\n")
    return path


def sensed(lg: LaserLog, i: int, accumulate: int = 1, max_range: float = 40.0) -> np.ndarray:
    return np.vstack([s.points(max_range=max_range) for s in lg.scans[max(0, i - accumulate + 1): i + 1]])


# -- the library --------------------------------------------------------------------------
def test_records_have_the_fields() -> None:
    lg = corridor_log()
    rep = replay(lg, every=10, lookahead=5.0, margin=0.3, resolution=0.1)
    assert [r["scan"] for r in rep.records] == [0, 10, 20]        # 30 leaves < 5 m
    assert rep.summary["skipped"] == {"end_of_log": 1, "short_chord": 0}
    for r in rep.records:
        assert FIELDS <= set(r)
        p = np.asarray(r["path"], dtype=np.float64)
        assert p.ndim == 2 and p.shape[1] == 2 and len(p) >= 2
        assert r["status"] == "safe" and r["safe"] and r["feasible"] and not r["false_safe"]
        assert r["time_s"] > 0
        assert r["min_clearance"] == pytest.approx(brute_clearance(p, sensed(lg, r["scan"])), abs=1e-12)
    s = rep.summary
    assert (s["scans"], s["feasible"], s["success_rate"], s["false_safe"]) == (3, 3, 1.0, 0)
    assert s["options"]["lookahead"] == 5.0 and s["options"]["every"] == 10


def test_chord_endpoints_are_exact() -> None:
    # an L-shaped, unevenly sampled trajectory with a pause (repeated pose)
    xs = [0.0, 0.3, 1.1, 1.1, 2.0, 3.7, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
    ys = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.3, 2.2, 4.0, 6.5, 9.0]
    scans = tuple(Scan(index=k, stamp=float(k), pose=np.array([x, y, 0.3]), angle_min=0.0,
                       angle_increment=0.1, ranges=np.array([np.inf]))
                  for k, (x, y) in enumerate(zip(xs, ys, strict=True)))
    lg = LaserLog("L", scans)
    rep = replay(lg, every=1, lookahead=4.0, margin=0.3, resolution=0.1)
    xy = lg.trajectory[:, :2]
    assert [r["scan"] for r in rep.records] == list(range(10))      # 14 m long: s <= 10
    for r in rep.records:
        g = np.asarray(r["global_path"])
        assert g.shape == (2, 2)
        assert g[0].tolist() == xy[r["scan"]].tolist()              # bit for bit
        np.testing.assert_allclose(g[1], walk(xy, r["scan"], 4.0), rtol=0, atol=1e-12)
        assert r["pose"] == [float(v) for v in lg.scans[r["scan"]].pose]
    # scan 4 at (2, 0): 3 m to the corner, then 1 m up
    np.testing.assert_allclose(rep.records[4]["global_path"][1], [5.0, 1.0], atol=1e-12)


def test_short_chord_skipped() -> None:
    # out and back: after 4 m the robot is where it started
    xs = [0.0, 1.0, 2.0, 1.0, 0.0, 0.0]
    scans = tuple(Scan(index=k, stamp=float(k), pose=np.array([x, 0.0, 0.0]), angle_min=0.0,
                       angle_increment=0.1, ranges=np.array([np.inf])) for k, x in enumerate(xs))
    rep = replay(LaserLog("back", scans), every=1, lookahead=4.0, resolution=0.1)
    assert rep.records == [] and rep.summary["skipped"] == {"end_of_log": 5, "short_chord": 1}
    assert rep.summary["success_rate"] is None


def test_feasibility_witness_on_a_corridor() -> None:
    lg = corridor_log(half_width=1.0)
    ok = replay(lg, every=10, lookahead=5.0, margin=0.3, resolution=0.1)
    tight = replay(lg, every=10, lookahead=5.0, margin=1.2, resolution=0.1)
    assert [r["feasible"] for r in ok.records] == [True, True, True]
    assert [r["feasible"] for r in tight.records] == [False, False, False]   # walls 1 m away
    assert tight.summary["feasible"] == 0 and tight.summary["success_rate"] is None
    # a pillar 0.2 m beside the driven line between x = 6 and 7: scans 10 (x = 5) sees it on
    # its chord (5 -> 10 m), scan 0 (0 -> 5 m) does not reach it
    pil = corridor_log(extra=[(6.0, 0.2, 7.0, 0.2)])
    rep = replay(pil, every=10, lookahead=5.0, margin=0.3, resolution=0.1)
    byscan = {r["scan"]: r for r in rep.records}
    assert byscan[0]["feasible"] and not byscan[10]["feasible"]
    for r in rep.records:
        i = r["scan"]
        driven = np.vstack([pil.trajectory[i: i + 11, :2]])          # 5 m = 10 steps of 0.5
        c = brute_clearance(driven, sensed(pil, i))
        assert r["trajectory_min_clearance"] == pytest.approx(c, abs=1e-12)
        assert r["feasible"] == (c >= 0.3)


def test_exact_clearance_matches_brute_force() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        path = np.cumsum(rng.normal(size=(rng.integers(2, 12), 2)), axis=0)
        pts = rng.normal(scale=3.0, size=(rng.integers(1, 200), 2))
        got = exact_clearance(path, pts, float(rng.uniform(0.01, 1.0)))
        assert got == pytest.approx(brute_clearance(path, pts), abs=1e-12)
    assert exact_clearance([[0.0, 0.0], [1.0, 0.0]], np.zeros((0, 2)), 0.1) == math.inf


def _check_false_safe(lg: LaserLog, rep_records: list[dict], margin: float, res: float,
                      accumulate: int = 1) -> int:
    """The oracle: each record's false_safe flag and clearance against brute force; returns
    how many plans were false safe."""
    n = 0
    for r in rep_records:
        c = brute_clearance(np.asarray(r["path"]), sensed(lg, r["scan"], accumulate))
        assert (r["min_clearance"] if r["min_clearance"] is not None else math.inf) == \
            pytest.approx(c, abs=1e-9)
        assert r["false_safe"] == (r["safe"] and c < margin)
        if r["false_safe"]:
            n += 1
            # only the rasterisation of the points to cell centres can explain it
            assert margin - c <= res * math.sqrt(2) / 2 + 1e-9
    return n


def test_false_safe_is_detected_by_the_exact_check() -> None:
    # the driven line y = 0.03 passes a return at y = 0.31 (0.28 m < margin 0.3) whose cell
    # [0.3, 0.4) has its centre 0.32 m away: a planner that checked cell centres called the
    # chord safe; the planner now measures to the return itself, and replay's own exact check
    # agrees with it
    pts = [np.array([4.0, 0.31])]
    scans = []
    for k in range(25):
        pose = np.array([0.5 * k, 0.03, 0.0])
        if k == 0:
            d = pts[0] - pose[:2]
            ranges = np.array([float(np.hypot(*d))])
            amin = float(math.atan2(d[1], d[0]))
        else:
            ranges, amin = np.array([np.inf]), 0.0
        scans.append(Scan(index=k, stamp=float(k), pose=pose, angle_min=amin,
                          angle_increment=0.01, ranges=ranges, range_max=40.0))
    lg = LaserLog("offcentre", tuple(scans))
    rep = replay(lg, every=100, lookahead=8.0, margin=0.3, resolution=0.1)
    (r,) = rep.records
    assert not r["feasible"]                                    # the robot itself passed at 0.28 m
    assert not r["false_safe"]
    if r["safe"]:
        assert r["min_clearance"] >= 0.3
        assert np.asarray(r["path"]).tobytes() != np.asarray(r["global_path"]).tobytes()
    assert _check_false_safe(lg, rep.records, 0.3, 0.1) == 0


def test_false_safe_never_true_on_a_real_log() -> None:
    full = read_carmen(LIDAR / "orebro-corrected.log.gz")
    lg = LaserLog(full.source, full.scans[:120])
    rep = replay(lg, every=30, lookahead=6.0, margin=0.3, resolution=0.05)
    assert len(rep.records) >= 3
    assert rep.summary["log_sha256"] is not None
    assert _check_false_safe(lg, rep.records, 0.3, 0.05) == 0


def test_accumulate_senses_the_last_scans() -> None:
    lg = corridor_log(extra=[(2.0, -0.5, 2.0, 0.5)])   # a wall across at x = 2, seen from x < 2
    one = replay(lg, every=10, lookahead=5.0, resolution=0.1, accumulate=1)
    three = replay(lg, every=10, lookahead=5.0, resolution=0.1, accumulate=3)
    assert len(one.records) == len(three.records) == 3
    assert all(a["points"] > b["points"] for a, b in zip(three.records[1:], one.records[1:], strict=True))
    assert three.records[0]["points"] == one.records[0]["points"]     # scan 0 has no past
    _check_false_safe(lg, three.records, 0.3, 0.1, accumulate=3)


@pytest.mark.parametrize(("kw", "what"), [({"every": 0}, "every"), ({"accumulate": 0}, "accumulate"),
                                          ({"lookahead": -1.0}, "lookahead"),
                                          ({"resolution": float("nan")}, "resolution"),
                                          ({"margin": -0.1}, "safety_margin"),
                                          ({"time_budget": 0.0}, "time_budget"),
                                          ({"time_budget": 0.1, "params": Params()},
                                           "time_budget"),
                                          ({"step_budget": 0}, "step_budget"),
                                          ({"step_budget": 2.5}, "step_budget"),
                                          ({"step_budget": 10**7}, "step_budget"),
                                          ({"step_budget": 100, "params": Params()},
                                           "step_budget")])
def test_bad_options(kw: dict, what: str) -> None:
    from rvp_pymunk.errors import RVPError

    with pytest.raises(RVPError, match=what):
        replay(corridor_log(n=5), **kw)


def test_importing_replay_does_not_import_matplotlib() -> None:
    code = "import sys, rvp_pymunk.online.replay; sys.exit('matplotlib' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_replaying_the_converted_bag_gives_the_same_paths_bit_for_bit(tmp_path: Path) -> None:
    """Issue 9's round trip: CARMEN log -> ``rvp convert`` -> ROS 2 bag -> replay, against
    replaying the log itself (20 real ACES scans)."""
    from rvp_pymunk.cli import main

    data = Path(__file__).parent / "data"
    log_path = data / "aces_small.log"
    assert main(["convert", str(log_path), str(tmp_path / "bag")]) == 0
    a = replay(load_log(log_path), every=3, lookahead=2.0)
    b = replay(load_log(tmp_path / "bag"), every=3, lookahead=2.0)
    assert len(a.records) == len(b.records) > 0
    for ra, rb in zip(a.records, b.records, strict=True):
        assert ra["scan"] == rb["scan"] and ra["pose"] == rb["pose"]
        assert ra["global_path"] == rb["global_path"]
        assert np.asarray(ra["path"]).tobytes() == np.asarray(rb["path"]).tobytes()
        assert ra["status"] == rb["status"] and ra["min_clearance"] == rb["min_clearance"]


def test_a_folder_that_is_no_bag_is_refused(tmp_path: Path) -> None:
    from rvp_pymunk.errors import InputError

    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    with pytest.raises(InputError, match="bag"):
        load_log(tmp_path / "bag")


# -- outputs and the command line -----------------------------------------------------------
def _no_temp_files(d: Path) -> None:
    assert not [p for p in d.rglob("*") if p.name.startswith(".")]


def test_write_replay_outputs_are_whole(tmp_path: Path) -> None:
    # a pillar 0.2 m off the driven line and a 0.9 m margin in a 2 m corridor: failures too,
    # so replay.png draws them as insets
    lg = corridor_log(n=25, extra=[(6.0, 0.2, 7.0, 0.2)])
    rep = replay(lg, every=8, lookahead=4.0, resolution=0.1, margin=0.9)
    assert any(not r["success"] for r in rep.records)
    write_replay(rep, tmp_path, frames=True)
    lines = (tmp_path / "replay.jsonl").read_text().splitlines()
    assert [json.loads(x)["scan"] for x in lines] == [r["scan"] for r in rep.records]
    assert json.loads((tmp_path / "summary.json").read_text())["scans"] == len(rep.records)
    assert (tmp_path / "replay.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert [f.name for f in frames] == [f"frame_{k:05d}.png" for k in range(len(rep.records))]
    from PIL import Image

    with Image.open(tmp_path / "replay.gif") as im:
        assert im.n_frames == len(rep.records)
    _no_temp_files(tmp_path)


def test_a_second_replay_into_the_folder_leaves_no_outputs_of_the_first(tmp_path: Path) -> None:
    """A user review: frames/, replay.gif and replay_bag/ of an earlier run stayed beside a
    later run's replay.jsonl. Replay's own files go; a user's file beside them stays."""
    lg = corridor_log(n=25)
    rep = replay(lg, every=8, lookahead=4.0, resolution=0.1)
    write_replay(rep, tmp_path, frames=True, bag=True)
    assert (tmp_path / "replay.gif").is_file() and (tmp_path / "replay_bag").is_dir()
    write_replay(rep, tmp_path)
    assert not (tmp_path / "replay.gif").exists()
    assert not (tmp_path / "frames").exists() and not (tmp_path / "replay_bag").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "replay.jsonl", "replay.png", "summary.json"]
    write_replay(rep, tmp_path, frames=True)
    (tmp_path / "frames" / "notes.txt").write_text("mine")
    write_replay(rep, tmp_path)
    assert [p.name for p in (tmp_path / "frames").iterdir()] == ["notes.txt"]


def test_a_stale_bag_is_removed_only_if_it_is_replays_own(tmp_path: Path) -> None:
    """A review: the stale-output cleanup deleted the bag being replayed, the bag files of a
    folder with a user's notes in it, and a folder of .db3 files without metadata.yaml; a
    folder named frame_x.png stopped the run."""
    from rvp_pymunk.io.rosbag_write import write_bag
    from rvp_pymunk.online.replay import load_log

    lg = corridor_log(n=25)
    rep = replay(lg, every=8, lookahead=4.0, resolution=0.1)
    # a user's notes beside the bag: the whole folder stays
    write_replay(rep, tmp_path, bag=True)
    (tmp_path / "replay_bag" / "NOTES.txt").write_text("mine")
    before = sorted(p.name for p in (tmp_path / "replay_bag").iterdir())
    write_replay(rep, tmp_path)
    assert sorted(p.name for p in (tmp_path / "replay_bag").iterdir()) == before
    # bag-like files without metadata.yaml: kept
    (tmp_path / "replay_bag" / "NOTES.txt").unlink()
    (tmp_path / "replay_bag" / "metadata.yaml").unlink()
    write_replay(rep, tmp_path)
    assert (tmp_path / "replay_bag").is_dir()
    # the bag being replayed is the folder's replay_bag: it stays
    d = tmp_path / "again"
    bag = write_bag(d / "replay_bag", lg)
    rep2 = replay(load_log(bag), every=8, lookahead=4.0, resolution=0.1)
    write_replay(rep2, d)
    assert (bag / "metadata.yaml").is_file()
    # a folder named like a frame is no frame
    (tmp_path / "frames" / "frame_x.png").mkdir(parents=True)
    write_replay(rep, tmp_path)
    assert (tmp_path / "frames" / "frame_x.png").is_dir()


def test_cli_replay_refuses_a_broken_out_link_and_a_user_folder_for_the_bag_first(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Before planning: a broken symbolic link as --out, and --bag over a replay_bag/ that is
    not only a bag (a review found both refused only after the whole replay)."""
    from rvp_pymunk.cli import main

    data = Path(__file__).parent / "data"
    link = tmp_path / "bl"
    link.symlink_to(tmp_path / "nowhere")
    assert main(["replay", str(data / "aces_small.log"), "--out", str(link)]) == 2
    assert "broken symbolic link" in capsys.readouterr().err
    out = tmp_path / "o"
    (out / "replay_bag").mkdir(parents=True)
    (out / "replay_bag" / "thesis.txt").write_text("mine")
    assert main(["replay", str(data / "aces_small.log"), "--out", str(out), "--bag"]) == 2
    err = capsys.readouterr().err
    assert "not only a ROS 2 bag" in err and err.count("\n") == 1
    assert sorted(p.name for p in out.iterdir()) == ["replay_bag"]  # nothing planned or written


def test_cli_replay_exit_0(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = write_carmen(corridor_log(n=25), tmp_path / "corridor.log")
    out = tmp_path / "out"
    assert cli.main(["replay", str(log), "--out", str(out), "--every", "8", "--lookahead", "4",
                     "--resolution", "0.1", "--margin", "0.25", "--accumulate", "2"]) == 0
    captured = capsys.readouterr()
    assert "corridor.log: 3 scans planned" in captured.out
    s = json.loads((out / "summary.json").read_text())
    assert (s["scans"], s["feasible"], s["success_rate"], s["false_safe"]) == (3, 3, 1.0, 0)
    assert s["options"]["margin"] == 0.25 and s["options"]["accumulate"] == 2
    assert s["log"] == "corridor.log" and len(s["log_sha256"]) == 64
    assert sorted(p.name for p in out.iterdir()) == ["replay.jsonl", "replay.png", "summary.json"]
    _no_temp_files(out)


def _garbage(tmp_path: Path) -> tuple[Path, str]:
    log = write_carmen(corridor_log(n=3), tmp_path / "bad.log")
    text = log.read_text().splitlines()
    text[4] = text[4][:200]                    # line 5: a truncated FLASER
    log.write_text("\n".join(text) + "\n")
    return log, f"{log}:5:"


def _missing(tmp_path: Path) -> tuple[Path, str]:
    return tmp_path / "nope.log.gz", "nope.log.gz"


def _not_a_log(tmp_path: Path) -> tuple[Path, str]:
    p = tmp_path / "photo.log.gz"
    p.write_bytes(b"\x1f\x8b\x08\x00garbage")
    return p, "photo.log.gz:1: corrupt or truncated gzip"


@pytest.mark.parametrize("make", [_garbage, _missing, _not_a_log], ids=["truncated", "missing", "gzip"])
def test_cli_replay_bad_file_exit_2_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             make: object) -> None:
    log, what = make(tmp_path)  # type: ignore[operator]
    out = tmp_path / "out"
    assert cli.main(["replay", str(log), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rvp: error: ") and what in err
    assert "Traceback" not in err
    assert not out.exists()


def test_cli_replay_bad_option_exit_2_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = write_carmen(corridor_log(n=3), tmp_path / "c.log")
    assert cli.main(["replay", str(log), "--out", str(tmp_path / "o"), "--every", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--every" in err


@pytest.mark.slow
def test_replay_a_whole_shipped_log(tmp_path: Path) -> None:
    assert cli.main(["replay", str(LIDAR / "aces-corrected.log.gz"), "--out", str(tmp_path),
                     "--every", "5", "--frames"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["scans"] >= 80 and s["feasible"] >= 70
    assert s["success_rate"] >= 0.9
    recs = [json.loads(x) for x in (tmp_path / "replay.jsonl").read_text().splitlines()]
    lg = read_carmen(LIDAR / "aces-corrected.log.gz")
    _check_false_safe(lg, recs, 0.3, 0.05)
    _no_temp_files(tmp_path)


def test_replay_bag_carries_the_plans(tmp_path: Path) -> None:
    """``--bag``: the scans and, per planned scan, the stale plan and the local path."""
    from rvp_pymunk.cli import main
    from rvp_pymunk.io.rosbag import read_bag

    data = Path(__file__).parent / "data"
    assert main(["replay", str(data / "aces_small.log"), "--out", str(tmp_path / "r"),
                 "--every", "5", "--lookahead", "2", "--bag"]) == 0
    recs = [json.loads(x) for x in (tmp_path / "r" / "replay.jsonl").read_text().splitlines()]
    bag = read_bag(tmp_path / "r" / "replay_bag", path_topic="/rvp/local_path")
    assert len(bag.log) == 20
    assert len(bag.paths) == len(recs) > 0
    for (_, xy), r in zip(bag.paths, recs, strict=True):
        np.testing.assert_array_equal(xy, np.asarray(r["path"]))


def test_time_budget_bounds_each_plan_and_never_lies() -> None:
    # a box in the corridor makes a chord plan; a budget that cannot be met cuts the paper's
    # loop short (its first pass, then the rescue's route) with the safe flag still exact,
    # and a generous one changes nothing, bit for bit
    lg = corridor_log(n=30, extra=[(9.0, -0.25, 9.0, 0.25), (9.0, 0.25, 9.3, 0.25),
                                   (9.3, 0.25, 9.3, -0.25), (9.3, -0.25, 9.0, -0.25)])
    kw = {"every": 6, "lookahead": 5.0, "margin": 0.3, "resolution": 0.1}
    free = replay(lg, **kw)
    tight = replay(lg, **kw, time_budget=1e-6)
    loose = replay(lg, **kw, time_budget=1e3)
    assert tight.summary["options"]["time_budget"] == 1e-6
    planned = [(f, t) for f, t in zip(free.records, tight.records, strict=True)
               if f["iterations"] > 0]
    assert planned and all(t["iterations"] < f["iterations"] for f, t in planned)
    assert tight.summary["false_safe"] == 0
    _check_false_safe(lg, tight.records, 0.3, 0.1)
    assert [r["path"] for r in loose.records] == [r["path"] for r in free.records]


def test_step_budget_bounds_each_plan_the_same_on_every_run() -> None:
    # the same box: a step budget cuts the plans at the same step on every run (unlike a
    # wall-clock budget), every plan within it, the safe flag still exact
    lg = corridor_log(n=30, extra=[(9.0, -0.25, 9.0, 0.25), (9.0, 0.25, 9.3, 0.25),
                                   (9.3, 0.25, 9.3, -0.25), (9.3, -0.25, 9.0, -0.25)])
    kw = {"every": 6, "lookahead": 5.0, "margin": 0.3, "resolution": 0.1}
    free = replay(lg, **kw)
    a = replay(lg, **kw, step_budget=40)
    b = replay(lg, **kw, step_budget=40)
    assert a.summary["options"]["step_budget"] == 40
    assert all(r["steps"] <= 40 for r in a.records) and any(r["steps"] == 40 for r in a.records)
    drop = ("time_s",)
    assert [{k: v for k, v in r.items() if k not in drop} for r in a.records] == [
        {k: v for k, v in r.items() if k not in drop} for r in b.records]
    cut = [(f, t) for f, t in zip(free.records, a.records, strict=True) if f["iterations"] > 0]
    assert cut and any(t["path"] != f["path"] for f, t in cut)   # the budget did cut
    assert a.summary["false_safe"] == 0
    _check_false_safe(lg, a.records, 0.3, 0.1)


@pytest.mark.parametrize("value", ["0", "1.5", "x"])
def test_cli_bad_step_budget(tmp_path: Path, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    log = write_carmen(corridor_log(n=3), tmp_path / "c.log")
    try:
        rc = cli.main(["replay", str(log), "--out", str(tmp_path / "o"), "--step-budget", value])
    except SystemExit as exc:  # argparse's own refusal of a non-integer
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert "--step-budget" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


# -- options of the command line ----------------------------------------------------------------
@pytest.mark.parametrize("opt", [["--scan-topic", "/scan"], ["--odom-topic", "/odom"],
                                 ["--laser-frame", "laser"], ["--base-to-laser", "0.1,0,0"]])
def test_cli_bag_options_are_refused_for_a_carmen_log(tmp_path: Path, opt: list[str],
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    log = write_carmen(corridor_log(n=3), tmp_path / "c.log")
    assert cli.main(["replay", str(log), "--out", str(tmp_path / "o"), *opt]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rvp: error: {log}: {opt[0]}: for ROS bags only")
    assert not (tmp_path / "o").exists()
    from rvp_pymunk.errors import InputError

    kw = opt[0][2:].replace("-", "_")
    with pytest.raises(InputError, match=f"c.log: {kw}: for ROS bags only"):   # the API's terms
        load_log(log, **{kw: (0.1, 0.0, 0.0) if kw == "base_to_laser" else opt[1]})


@pytest.mark.parametrize("text", ["1,2", "a,b,c", "1,2,nan", "1,2,3,4", ""])
def test_cli_bad_base_to_laser(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> None:
    log = write_carmen(corridor_log(n=3), tmp_path / "c.log")
    assert cli.main(["replay", str(log), "--out", str(tmp_path / "o"), "--base-to-laser", text]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--base-to-laser: expected X,Y,YAW" in err


def test_cli_summary_has_skipped_messages_and_pose_source(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    log = write_carmen(corridor_log(n=25), tmp_path / "corridor.log")   # a NEFF line per scan
    out = tmp_path / "out"
    assert cli.main(["replay", str(log), "--out", str(out), "--every", "8", "--lookahead", "4",
                     "--resolution", "0.1"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["skipped_messages"] == {"NEFF": 25} and s["pose_source"] == "carmen"
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "corridor.log: messages not replayed (types not read, scans dropped): NEFF 25"
    assert len(lines) == 2
    # only nonzero counts; none for a log made in memory
    lg = corridor_log(n=12)
    zero = LaserLog("z", lg.scans, skipped={"NEFF": 0, "GPS": 2})
    assert replay(zero, every=10, lookahead=2.0, resolution=0.1).summary["skipped_messages"] == {"GPS": 2}
    plain = replay(lg, every=10, lookahead=2.0, resolution=0.1).summary
    assert plain["skipped_messages"] == {} and plain["pose_source"] is None


def test_cli_max_range_error_names_the_option(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = write_carmen(corridor_log(n=3), tmp_path / "c.log")
    assert cli.main(["replay", str(log), "--out", str(tmp_path / "o"), "--max-range", "0.01"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--max-range: must be" in err and "max_range" not in err


@pytest.mark.parametrize("value", ["1e300", "2e6", "inf"])
def test_absurd_max_range_is_refused_without_warnings(tmp_path: Path, value: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    import warnings

    from rvp_pymunk.errors import InputError

    log = write_carmen(corridor_log(n=3), tmp_path / "c.log")
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # a numpy overflow warning would raise here
        assert cli.main(["replay", str(log), "--out", str(tmp_path / "o"), "--max-range", value]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("rvp: error: --max-range: must be")
        for call in (lambda: load_log(log, max_range=float(value)),
                     lambda: replay(corridor_log(n=3), max_range=float(value))):
            with pytest.raises(InputError, match="max_range: must be"):
                call()
    # the largest accepted range works, silently
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(load_log(log, max_range=1e6)) == 3


@pytest.mark.parametrize("case", ["file", "under-file"])
def test_cli_bad_out_is_refused_before_planning(tmp_path: Path, case: str,
                                                monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    from rvp_pymunk.online import _replay_cli as replay_cli

    def no(*_a: object, **_k: object) -> None:
        raise AssertionError("read or planned before --out was checked")

    monkeypatch.setattr(replay_cli, "load_log", no)
    monkeypatch.setattr(replay_cli, "replay", no)
    log = write_carmen(corridor_log(n=3), tmp_path / "c.log")
    (tmp_path / "taken").write_text("x\n")
    out = tmp_path / "taken" if case == "file" else tmp_path / "taken" / "sub" / "out"
    assert cli.main(["replay", str(log), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rvp: error: {out}: --out ")
    assert ("--out is a file, not a folder" if case == "file" else "taken is a file") in err
    assert (tmp_path / "taken").read_text() == "x\n"


def _tree(d: Path) -> dict[str, bytes | None]:
    return {str(p.relative_to(d)): None if p.is_dir() else p.read_bytes() for p in d.rglob("*")}


@pytest.mark.parametrize("taken", ["replay.png", "replay.jsonl", "frames/frame_00001.png"])
def test_a_failed_replay_leaves_the_folder_as_it_was(tmp_path: Path, taken: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """A review: with a folder named replay.png, replay exited 2 naming a temporary file
    (.replay.XXXX.png) with replay.jsonl and summary.json already written. Refused before
    planning when the CLI can tell (a top-level name), else when the outputs move in; the
    error names the path, and nothing is written."""
    log = write_carmen(corridor_log(n=25), tmp_path / "c.log")
    out = tmp_path / "out"
    (out / taken).mkdir(parents=True)
    (out / "notes.txt").write_text("mine")
    before = _tree(out)
    argv = ["replay", str(log), "--out", str(out), "--every", "8", "--lookahead", "4",
            "--resolution", "0.1", "--frames"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err == (f"rvp: error: {out / taken}: is a folder, where an output file of that name "
                   "goes; move it away or choose another output folder\n")
    assert _tree(out) == before


def test_write_replay_writes_nothing_when_a_path_is_taken(tmp_path: Path) -> None:
    from rvp_pymunk.errors import InputError

    rep = replay(corridor_log(n=25), every=8, lookahead=4.0, resolution=0.1)
    write_replay(rep, tmp_path)
    before = _tree(tmp_path)
    (tmp_path / "replay.gif").mkdir()
    with pytest.raises(InputError, match=r"replay\.gif: is a folder"):
        write_replay(rep, tmp_path, frames=True)
    assert _tree(tmp_path) == {**before, "replay.gif": None}


def test_replay_frames_keep_a_users_file_and_replace_old_frames(tmp_path: Path) -> None:
    rep = replay(corridor_log(n=25), every=8, lookahead=4.0, resolution=0.1)
    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "mynotes.txt").write_text("mine")
    (tmp_path / "frames" / "frame_00999.png").write_bytes(b"an earlier run's")
    write_replay(rep, tmp_path, frames=True)
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == [
        *(f"frame_{k:05d}.png" for k in range(len(rep.records))), "mynotes.txt"]


def test_a_turning_robot_gets_the_shorter_witness_the_planner_may_return() -> None:
    # out along a corridor to x = 2.3 and back: 4 m of trajectory end at x = 0.6, a chord of
    # 0.6 m whose 4 m stretch is longer than the planner may make a path (3 (0.6 + 0.6) m);
    # the stretch to the outbound vertex nearest the chord's end is the witness instead
    walls = [(-5.0, 1.0, 60.0, 1.0), (-5.0, -1.0, 60.0, -1.0)]
    angles = -math.pi + np.arange(360) * math.pi / 180
    xs = np.r_[np.arange(0.0, 2.3, 0.25), 2.3, np.arange(2.3, -1.0, -0.25)[1:]]
    scans = tuple(Scan(index=k, stamp=float(k), pose=np.array([x, 0.0, 0.0]),
                       angle_min=-math.pi, angle_increment=math.pi / 180,
                       ranges=raycast(np.array([x, 0.0, 0.0]), angles, walls),
                       range_min=0.05, range_max=40.0) for k, x in enumerate(xs))
    rep = replay(LaserLog("u-turn", scans), every=100, lookahead=4.0, resolution=0.1)
    (r,) = rep.records
    assert r["global_path"] == [[0.0, 0.0], [pytest.approx(0.6), 0.0]]
    assert r["witness"] and r["feasible"]
    assert r["trajectory_min_clearance"] == pytest.approx(1.0)
    tight = replay(LaserLog("u-turn", scans), every=100, lookahead=4.0, resolution=0.1,
                   params=Params(safety_margin=0.3, max_detour=1.0))
    assert tight.records[0]["witness"]  # 0.75 m out, 0.15 m back: within 1.0 (0.6 + 0.6)


@pytest.mark.parametrize("spacing", [0.0, -1.0, float("nan"), float("inf"), 1e-9])
def test_exact_clearance_names_a_bad_spacing(spacing: float) -> None:
    # 0 and NaN gave "negative dimensions", 1e-9 a 74 GiB MemoryError
    with pytest.raises(InputError, match="exact_clearance: "):
        exact_clearance([[0.0, 0.0], [100.0, 0.0]], [[5.0, 1.0]], spacing)


@pytest.mark.parametrize("option, value, words", [
    ("--margin", "1000", "margin: 1000 m at resolution 0.05 m makes the obstacle force reach"),
    ("--resolution", "1e-4", "resolution: 0.0001 m cells make a plan's window up to")])
def test_cli_replay_names_a_margin_or_resolution_beyond_the_planners_bounds(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str,
        words: str) -> None:
    # were the planner's own words (Params.field_cutoff ..., "crop the cloud"), at the first
    # scan; now the option, before anything is planned or written
    from rvp_pymunk.cli import main

    data = Path(__file__).parent / "data"
    out = tmp_path / "out"
    assert main(["replay", str(data / "aces_small.log"), "--out", str(out), option, value]) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_second_bag_replaces_the_first_and_a_users_folder_is_refused(tmp_path: Path) -> None:
    from rvp_pymunk.errors import InputError

    rep = replay(corridor_log(n=25), every=8, lookahead=4.0, resolution=0.1)
    write_replay(rep, tmp_path, bag=True)
    (tmp_path / "replay_bag" / "old_0.db3").write_bytes(b"an earlier bag's storage file")
    write_replay(rep, tmp_path, bag=True)
    assert sorted(p.name for p in (tmp_path / "replay_bag").iterdir()) == [
        "metadata.yaml", "replay_bag.mcap"]
    assert len(load_log(tmp_path / "replay_bag")) == len(rep.log)
    (tmp_path / "replay_bag" / "thesis.txt").write_text("mine")
    before = _tree(tmp_path)
    with pytest.raises(InputError, match="replay_bag: exists and is not only a ROS 2 bag"):
        write_replay(rep, tmp_path, bag=True)
    assert _tree(tmp_path) == before
