"""Nothing is lost: a command's outputs replace only its own files. A user's folder where an
output file goes (or a file where an output folder goes) is refused, one line, exit 2, before
the work and with the output folder as it was; a user's file in ``frames/`` stays beside the
new frames, and an earlier run's frames are replaced."""

from __future__ import annotations

from pathlib import Path

import pytest

from rvp_pymunk._shared.files import staged_outputs
from rvp_pymunk.cli import main
from rvp_pymunk.errors import InputError

SCENES = Path(__file__).parent.parent / "scenes"

_DRIVE = """
name = "small drive"
[environment]
kind = "shapes"
extent = [0.0, 8.0, 0.0, 4.0]
resolution = 0.1
[drive]
start = [1.0, 2.0]
goal = [7.0, 2.0]
[params]
safety_margin = 0.3
"""


def _tree(d: Path) -> dict[str, bytes | None]:
    """Every path under ``d`` with a file's bytes (None for a folder)."""
    return {str(p.relative_to(d)): None if p.is_dir() else p.read_bytes() for p in d.rglob("*")}


def _refused(argv: list[str], out: Path, what: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = _tree(out)
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"rvp: error: {what}: is a folder")
    assert _tree(out) == before


def _drive_scene(tmp_path: Path) -> Path:
    p = tmp_path / "drive.toml"
    p.write_text(_DRIVE)
    return p


@pytest.mark.parametrize("name", ["plot.png", "path.csv", "result.json"])
def test_run_refuses_a_folder_named_like_an_output(tmp_path: Path, name: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    (out / name).mkdir(parents=True)
    (out / name / "notes.txt").write_text("mine")
    _refused(["run", str(SCENES / "free_space.toml")], out, out / name, capsys)


def test_drive_refuses_a_folder_named_like_an_output(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    (out / "drive.png").mkdir(parents=True)
    (out / "drive.png" / "notes.txt").write_text("mine")
    _refused(["drive", str(_drive_scene(tmp_path)), "--max-cycles", "2"], out, out / "drive.png",
             capsys)


def test_animate_refuses_a_folder_named_like_the_gif(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    (out / "animation.gif").mkdir(parents=True)
    _refused(["animate", str(SCENES / "free_space.toml")], out, out / "animation.gif", capsys)


def test_animate_keeps_a_users_file_in_frames_and_replaces_old_frames(tmp_path: Path) -> None:
    out = tmp_path / "o"
    (out / "frames").mkdir(parents=True)
    (out / "frames" / "mynotes.txt").write_text("mine")
    (out / "frames" / "frame_00999.png").write_bytes(b"an earlier run's frame")
    assert main(["animate", str(SCENES / "free_space.toml"), "--out", str(out)]) == 0
    assert (out / "frames" / "mynotes.txt").read_text() == "mine"
    assert sorted(p.name for p in (out / "frames").iterdir()) == ["frame_00000.png", "mynotes.txt"]


def test_drive_frames_keep_a_users_file(tmp_path: Path) -> None:
    out = tmp_path / "o"
    (out / "frames").mkdir(parents=True)
    (out / "frames" / "mynotes.txt").write_text("mine")
    main(["drive", str(_drive_scene(tmp_path)), "--max-cycles", "2", "--frames", "--out", str(out)])
    names = sorted(p.name for p in (out / "frames").iterdir())
    assert "mynotes.txt" in names and "frame_00000.png" in names
    assert (out / "drive.gif").is_file()


def test_a_file_where_the_frames_folder_goes_is_refused(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "frames").write_text("mine")
    assert main(["animate", str(SCENES / "free_space.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out / 'frames'}: is in the way of an output folder" in err
    assert sorted(p.name for p in out.iterdir()) == ["frames"]
    assert (out / "frames").read_text() == "mine"


def test_staged_outputs_move_nothing_when_one_path_is_in_the_way(tmp_path: Path) -> None:
    """Checked again when the outputs move in (the folder may have changed meanwhile): a
    folder named like a frame stops all of them, before any is moved."""
    out = tmp_path / "o"
    (out / "frames" / "frame_00001.png").mkdir(parents=True)
    with pytest.raises(InputError, match=r"frame_00001\.png: is a folder"), \
            staged_outputs(out, own=("frames/frame_*.png",)) as stage:
        (stage / "a.json").write_text("{}")
        (stage / "frames").mkdir()
        for k in range(3):
            (stage / "frames" / f"frame_{k:05d}.png").write_bytes(b"png")
    assert _tree(out) == {"frames": None, "frames/frame_00001.png": None}


def test_out_that_is_a_file_is_refused_in_the_users_terms(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    taken = tmp_path / "afile"
    taken.write_text("x\n")
    for argv in (["run", str(SCENES / "free_space.toml")],
                 ["animate", str(SCENES / "free_space.toml")],
                 ["drive", str(_drive_scene(tmp_path))],
                 ["bench", "--n", "1", "--seed", "0", "--planners", "global_path"],
                 ["dataset", "--n", "1", "--seed", "0"],
                 ["figures"]):
        assert main([*argv, "--out", str(taken)]) == 2
        err = capsys.readouterr().err
        assert err == f"rvp: error: {taken}: --out is a file, not a folder\n"
        assert main([*argv, "--out", str(taken / "sub")]) == 2
        err = capsys.readouterr().err
        assert err == f"rvp: error: {taken / 'sub'}: --out cannot be made: {taken} is a file, not a folder\n"
    assert taken.read_text() == "x\n"


def test_errors_name_the_target_not_a_temporary_file(tmp_path: Path) -> None:
    from rvp_pymunk._shared.files import atomic_path

    (tmp_path / "x.png").mkdir()
    with pytest.raises(IsADirectoryError) as info, atomic_path(tmp_path / "x.png"):
        pass
    assert info.value.filename == str(tmp_path / "x.png")
    with pytest.raises(OSError) as info2, staged_outputs(tmp_path / "o") as stage:
        raise OSError(28, "No space left on device", str(stage / ".replay.ab_3xy9z.png"))
    assert info2.value.filename == str(tmp_path / "o" / "replay.png")


def test_an_output_never_replaces_a_file_the_scene_reads(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    """A review: a scene whose path file is path.csv, run with --out its own folder, had
    path.csv replaced by the output path, and the next run planned a different problem."""
    (tmp_path / "path.csv").write_text("x,y\n1.0,5.0\n19.0,5.0\n")
    (tmp_path / "s.toml").write_text(
        '[environment]\nkind = "shapes"\nextent = [0.0, 20.0, 0.0, 10.0]\nresolution = 0.2\n'
        '[[environment.shapes]]\ntype = "circle"\ncenter = [10.0, 5.2]\nradius = 1.0\n'
        '[path]\nfile = "path.csv"\n')
    before = (tmp_path / "path.csv").read_bytes()
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "which this command reads" in err[0] and "path.csv" in err[0]
    assert (tmp_path / "path.csv").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["path.csv", "s.toml"]
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out")]) == 0


def test_the_image_a_ros_map_names_is_an_input_too(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """A map whose image is plot.png, run with --out its own folder, would have had its image
    replaced by the plot (found by the last review of Scene.inputs)."""
    import numpy as np

    import rvp_pymunk as rvp
    from rvp_pymunk.io.rosmap import write_ros_yaml

    write_ros_yaml(rvp.OccupancyGrid(np.zeros((20, 40)), 0.1), tmp_path / "m.yaml",
                   image=tmp_path / "plot.png")
    (tmp_path / "s.toml").write_text(
        '[environment]\nkind = "ros_yaml"\nfile = "m.yaml"\n[path]\npoints = [[0.5, 1.0], [3.5, 1.0]]\n')
    before = (tmp_path / "plot.png").read_bytes()
    assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path)]) == 2
    assert "which this command reads" in capsys.readouterr().err
    assert (tmp_path / "plot.png").read_bytes() == before



@pytest.mark.parametrize("error", [KeyboardInterrupt, InputError, OSError])
def test_a_failed_command_leaves_no_folder_it_made(tmp_path: Path, error: type) -> None:
    """A command that fails or is interrupted (Ctrl-C) removes the output folders it made
    (``--out new/a/b``), and keeps those that were there, with what they hold."""
    out = tmp_path / "new" / "a" / "b"
    with pytest.raises(error), staged_outputs(out) as stage:
        (stage / "half.png").write_bytes(b"x")
        raise error("stop")
    assert sorted(tmp_path.iterdir()) == []
    kept = tmp_path / "kept"
    kept.mkdir()
    (kept / "old.txt").write_text("old")
    with pytest.raises(error), staged_outputs(kept / "sub") as stage:
        raise error("stop")
    assert [p.name for p in kept.iterdir()] == ["old.txt"]
    with pytest.raises(error), staged_outputs(kept) as stage:
        raise error("stop")
    assert [p.name for p in kept.iterdir()] == ["old.txt"]
    with staged_outputs(tmp_path / "made" / "c") as stage:  # success keeps them
        (stage / "r.json").write_text("{}")
    assert (tmp_path / "made" / "c" / "r.json").read_text() == "{}"


def test_interrupted_cli_run_leaves_no_output_folder(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """``rvp run`` interrupted while it writes its plot: exit 130, the path file it had
    written gone, and no folder left of ``--out``."""
    import rvp_pymunk.viz.plots as plots

    def interrupt(*a: object, **k: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "save_plot", interrupt)
    scene = Path(__file__).resolve().parents[1] / "scenes" / "one_obstacle.toml"
    code = main(["run", str(scene), "--out", str(tmp_path / "o" / "p")])
    assert code == 130 and not (tmp_path / "o").exists()
