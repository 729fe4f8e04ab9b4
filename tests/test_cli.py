from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from rvp_pymunk.cli import main

SCENES = Path(__file__).parent.parent / "scenes"
DATA = Path(__file__).parent / "data"


def _nonblank(png: Path) -> bool:
    img = np.asarray(Image.open(png).convert("RGB"))
    return img.ndim == 3 and len(np.unique(img.reshape(-1, 3), axis=0)) > 8


def test_run_safe_scene_writes_outputs_and_exits_0(tmp_path: Path) -> None:
    code = main(["run", str(SCENES / "one_obstacle.toml"), "--out", str(tmp_path)])
    assert code == 0
    r = json.loads((tmp_path / "result.json").read_text())
    for key in ("status", "safe", "iterations", "steps", "deviation", "min_clearance",
                "planning_time_s", "params"):
        assert key in r
    assert r["status"] == "safe" and r["safe"] is True
    assert r["min_clearance"] >= r["params"]["safety_margin"]
    path = np.loadtxt(tmp_path / "path.csv", delimiter=",", skiprows=1)
    assert path.shape[1] == 2 and len(path) == r["path_points"]
    assert _nonblank(tmp_path / "plot.png")
    # the local path is drawn in magenta
    img = np.asarray(Image.open(tmp_path / "plot.png").convert("RGB")).astype(int)
    magenta = (img[..., 0] > 200) & (img[..., 1] < 80) & (img[..., 2] > 200)
    assert magenta.sum() > 50


def _run_scene(tmp_path: Path, toml: str) -> tuple[int, dict[str, Any], Path]:
    """``rvp run`` of a scene written from ``toml``: exit code, result.json, output folder."""
    scene = tmp_path / "scene.toml"
    scene.write_text(toml)
    out = tmp_path / "out"
    code = main(["run", str(scene), "--out", str(out)])
    return code, json.loads((out / "result.json").read_text()), out


def test_run_unsafe_scene_exits_1(tmp_path: Path) -> None:
    # a wall across the whole map: no path can pass, the planner ends unsafe
    code, r, _ = _run_scene(
        tmp_path,
        '[environment]\nkind = "shapes"\nextent = [0, 10, 0, 6]\nresolution = 0.2\n'
        '[[environment.shapes]]\ntype = "box"\ncenter = [5, 3]\nsize = [0.6, 8]\n'
        "[path]\npoints = [[1, 3], [9, 3]]\n[params]\nmax_iters = 2\n")
    assert code == 1
    assert r["safe"] is False and r["status"] == "unsafe"


def test_run_reports_the_limits_curvature_and_exits_1_over_it(tmp_path: Path) -> None:
    from rvp_pymunk.core.metrics import max_curvature

    # a safe right-angle corner, with a limit no safe path through it can keep
    code, r, out = _run_scene(
        tmp_path,
        '[environment]\nkind = "shapes"\nextent = [0, 6, 0, 6]\nresolution = 0.2\n'
        '[[environment.shapes]]\ntype = "box"\ncenter = [5.5, 0.5]\nsize = [0.4, 0.4]\n'
        "[path]\npoints = [[1, 1], [5, 1.2], [5, 5]]\n[params]\nmax_curvature = 0.01\n")
    assert code == 1
    assert r["status"] == "curvature" and r["safe"] is True
    path = np.loadtxt(out / "path.csv", delimiter=",", skiprows=1)
    assert r["max_curvature"] == pytest.approx(max_curvature(path), rel=1e-9)
    assert r["max_curvature"] > 0.01


BROKEN = {
    "garbage.toml": ("this is = = not toml", "not valid TOML"),
    "misspelt.toml": ('[environment]\nkind = "shapes"\nextent = [0, 10, 0, 10]\nresolution = 0.2\n'
                      "[path]\npionts = [[1, 1], [2, 2]]\n", "did you mean 'points'"),
    "missing.toml": ('[environment]\nkind = "shapes"\nextent = [0, 10, 0, 10]\n'
                     "resolution = 0.2\n", "[path]: missing"),
    "nan.toml": ('[environment]\nkind = "shapes"\nextent = [0, 10, 0, 10]\nresolution = 0.2\n'
                 "[path]\npoints = [[1, nan], [2, 2]]\n", "NaN"),
    "onepoint.toml": ('[environment]\nkind = "shapes"\nextent = [0, 10, 0, 10]\nresolution = 0.2\n'
                      "[path]\npoints = [[1, 1]]\n", "need at least 2 points"),
    "nomap.toml": ('[environment]\nkind = "movingai"\nfile = "nope.map"\nresolution = 0.5\n'
                   "[path]\npoints = [[1, 1], [2, 2]]\n", "no such file: nope.map"),
}


@pytest.mark.parametrize("name", sorted(BROKEN))
@pytest.mark.parametrize("command", ["run", "animate"])
def test_broken_scenes_exit_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           name: str, command: str) -> None:
    text, message = BROKEN[name]
    scene = tmp_path / name
    scene.write_text(text)
    code = main([command, str(scene), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and str(scene) in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "out" / "result.json").exists()


def test_missing_scene_file_and_bad_options_exit_2(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(tmp_path / "none.toml")]) == 2
    assert "cannot read scene file" in capsys.readouterr().err
    assert main(["animate", str(SCENES / "one_obstacle.toml"), "--out", str(tmp_path),
                 "--every", "0"]) == 2
    assert main(["frobnicate"]) == 2


@pytest.mark.parametrize(
    ("command", "option", "value"),
    [("replay", "--margin", "0_3"), ("replay", "--every", "1_0"), ("replay", "--resolution", "\u0660.\u0665"),
     ("animate", "--fps", "2_0"), ("drive", "--beams", "3_60"), ("drive", "--fov", "2_70"),
     ("drive", "--speed", "1_5"), ("bench", "--n", "1_0"), ("bench", "--resolution", "0_2")],
)
def test_a_number_option_is_decimal_ascii(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          command: str, option: str, value: str) -> None:
    """A review: Python's float() read --margin 0_3 as 3.0 m (a digit separator), and
    non-ASCII digits as digits; an option is now refused unless it spells a decimal."""
    target = {"replay": [str(DATA / "aces_small")], "animate": [str(SCENES / "one_obstacle.toml")],
              "drive": [str(SCENES / "drive_depot.toml")], "bench": ["--seed", "1"]}[command]
    assert main([command, *target, "--out", str(tmp_path / "o"), option, value]) == 2
    err = capsys.readouterr().err
    assert f"argument {option}: expected " in err and repr(value) in err
    assert not (tmp_path / "o").exists()


def test_help_and_version_exit_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0
    assert "rvp" in capsys.readouterr().out
    for cmd in (["--help"], ["run", "--help"], ["animate", "--help"], ["figures", "--help"],
                ["drive", "--help"]):
        assert main(cmd) == 0


@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_animate_writes_contiguous_frames_and_a_gif(tmp_path: Path) -> None:
    code = main(["animate", str(SCENES / "one_obstacle.toml"), "--out", str(tmp_path),
                 "--every", "10", "--fps", "10"])
    assert code == 0
    frames = sorted((tmp_path / "frames").glob("frame_*.png"))
    assert [f.name for f in frames] == [f"frame_{k:05d}.png" for k in range(len(frames))]
    assert len(frames) >= 3 and _nonblank(frames[0])
    gif = Image.open(tmp_path / "animation.gif")
    assert gif.n_frames == len(frames)


@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_drive_on_a_small_scene(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = tmp_path / "d.toml"
    scene.write_text(
        '[environment]\nkind = "shapes"\nextent = [0, 20, 0, 8]\nresolution = 0.2\n'
        '[[environment.shapes]]\ntype = "circle"\ncenter = [10, 4]\nradius = 0.8\n'
        "[drive]\nstart = [1, 4]\ngoal = [19, 4]\nspeed = 2.0\nrate = 5.0\nsensor_range = 5.0\n"
        "lookahead = 8.0\n"
    )
    out = tmp_path / "o"
    (out / "frames").mkdir(parents=True)  # an earlier run's frames and GIF, a user's file
    for name in ("frames/frame_00000.png", "drive.gif", "frames/notes.txt"):
        (out / name).write_bytes(b"old")
    assert main(["drive", str(scene), "--out", str(out)]) == 0
    # a review: a run without --frames left them, looking like its own; it says so now, and
    # removes nothing (a symlink or a user's file may be among them)
    assert f"{out}: frames/ and drive.gif are an earlier run's" in capsys.readouterr().out
    assert all((out / n).read_bytes() == b"old" for n in ("frames/frame_00000.png", "drive.gif"))
    d = json.loads((tmp_path / "o" / "drive.json").read_text())
    assert d["reached_goal"] is True and d["collision"] is False
    assert d["min_clearance"] >= 0.3
    assert d["plan_time_s"]["p99"] >= d["plan_time_s"]["median"] > 0
    assert _nonblank(tmp_path / "o" / "drive.png")


@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_animate_mp4(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                     monkeypatch: pytest.MonkeyPatch) -> None:
    from rvp_pymunk import animate

    def missing() -> None:
        raise RuntimeError("MP4 output needs the optional package imageio-ffmpeg")

    with monkeypatch.context() as m:
        m.setattr(animate, "_require_ffmpeg", missing)
        code = main(["animate", str(SCENES / "one_obstacle.toml"), "--out", str(tmp_path / "a"),
                     "--mp4"])
    err = capsys.readouterr().err
    assert code == 2 and "imageio-ffmpeg" in err and len(err.strip().splitlines()) == 1
    pytest.importorskip("imageio_ffmpeg")
    code = main(["animate", str(SCENES / "one_obstacle.toml"), "--out", str(tmp_path / "b"),
                 "--every", "20", "--mp4"])
    assert code == 0
    mp4 = (tmp_path / "b" / "animation.mp4").read_bytes()
    assert len(mp4) > 1000 and mp4[4:8] == b"ftyp"




def _tree(folder: Path) -> dict[str, tuple[bool, bytes, int]]:
    """Every file and folder under ``folder``: is it a folder, its bytes, its mtime."""
    return {str(p.relative_to(folder)): (p.is_dir(), b"" if p.is_dir() else p.read_bytes(),
                                          p.stat().st_mtime_ns) for p in folder.rglob("*")}


@pytest.mark.parametrize("out", ["", "   ", "\t"], ids=["empty", "spaces", "tab"])
@pytest.mark.parametrize("argv, option", [
    pytest.param(["run", str(SCENES / "one_obstacle.toml"), "--out"], "--out", id="run"),
    pytest.param(["animate", str(SCENES / "one_obstacle.toml"), "--out"], "--out",
                 id="animate"),
    pytest.param(["figures", "--out"], "--out", id="figures"),
    pytest.param(["dataset", "--n", "1", "--seed", "1", "--out"], "--out", id="dataset"),
    pytest.param(["bench", "--n", "1", "--seed", "1", "--planners", "rvp", "--out"], "--out",
                 id="bench"),
    pytest.param(["drive", str(SCENES / "drive_depot.toml"), "--out"], "--out", id="drive"),
    pytest.param(["replay", str(DATA / "aces_small.log"), "--every", "50", "--frames",
                  "--bag", "--out"], "--out", id="replay"),
    pytest.param(["convert", str(DATA / "aces_small.log")], "OUT", id="convert")])
def test_an_empty_output_is_refused_before_any_work(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
        argv: list[str], option: str, out: str) -> None:
    # an empty --out was the current folder: rvp replay LOG --out "" replayed into it and
    # replaced its earlier frames/, replay.gif and replay_bag/
    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "frame_0000.png").write_bytes(b"earlier")
    (tmp_path / "replay.gif").write_bytes(b"earlier")
    (tmp_path / "result.json").write_text("{}")
    before = _tree(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main([*argv, out]) == 2
    err = capsys.readouterr().err
    assert err == f"rvp: error: {option}: must name an output folder, got {out!r}\n"
    assert _tree(tmp_path) == before
