"""Headless pygame frames and the GIF: how many frames, their names, what they show,
reproducibility, and no display needed."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import rvp_pymunk as rvp
from rvp_pymunk import animate as anim

SIZE = (320, 200)


@pytest.fixture(scope="module")
def scene() -> tuple[rvp.OccupancyGrid, np.ndarray, rvp.Params]:
    values = np.zeros((20, 50))
    values[8:13, 23:28] = 1.0  # a 1 m box on the path
    values[2:4, 5:12] = 0.4  # a soft obstacle off the path
    return (rvp.OccupancyGrid(values, resolution=0.2), np.array([[0.5, 2.1], [9.5, 2.1]]),
            rvp.Params(safety_margin=0.3))


def _record(scene, out: Path, every: int) -> tuple[rvp.Result, list[Path]]:
    grid, gp, params = scene
    rec = anim.FrameRecorder(grid, gp, out, every=every, size=SIZE)
    result = rvp.plan(gp, grid, params, observer=rec)
    return result, rec.finish(result)


def _expected(result: rvp.Result, every: int) -> int:
    """Frames kept: step 1 and every multiple of ``every`` in each pass, plus the last."""
    per_pass = [len({1, *range(every, h.steps + 1, every)}) for h in result.history]
    return sum(per_pass) + 1


def _rgb(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        im.load()
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB")).astype(int)


def _near(px: np.ndarray, colour: tuple[int, int, int], tol: int = 10) -> int:
    return int((np.abs(px - np.array(colour)).max(axis=-1) <= tol).sum())


def _digest(paths: list[Path]) -> list[str]:
    return [hashlib.sha256(p.read_bytes()).hexdigest() for p in paths]


@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
@pytest.mark.parametrize("every", [1, 7, 30])
def test_frame_count_follows_every(scene, tmp_path, every) -> None:
    result, frames = _record(scene, tmp_path, every)
    assert result.iterations >= 1 and result.steps == sum(h.steps for h in result.history)
    assert len(frames) == _expected(result, every)
    if every == 1:
        assert len(frames) == result.steps + 1


def test_recorder_keeps_step_one_of_each_pass_and_multiples_of_every(scene, tmp_path) -> None:
    grid, gp, params = scene
    rec = anim.FrameRecorder(grid, gp, tmp_path, every=20, size=SIZE)
    drawn: list[tuple[int, int]] = []
    original = rec.draw

    def spy(frame: rvp.Frame) -> Path:
        drawn.append((frame.iteration, frame.step))
        return original(frame)

    rec.draw = spy  # type: ignore[method-assign]
    result = rvp.plan(gp, grid, params, observer=rec)
    want = [(h.iteration, s) for h in result.history
            for s in sorted({1, *range(20, h.steps + 1, 20)})]
    assert drawn == want
    assert len(rec.frames) == len(want)


def test_frames_are_contiguous_pngs_from_zero_and_nothing_else(scene, tmp_path) -> None:
    _, frames = _record(scene, tmp_path, 10)
    names = [f.name for f in frames]
    assert names == [f"frame_{k:05d}.png" for k in range(len(frames))]
    assert all(f.parent == tmp_path / "frames" for f in frames)
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == names  # no temp files
    for f in (frames[0], frames[-1]):
        assert _rgb(f).shape == (SIZE[1], SIZE[0], 3)


def test_frames_show_obstacles_masses_global_path_and_text(scene, tmp_path) -> None:
    _, frames = _record(scene, tmp_path, 10)
    px = _rgb(frames[1])
    assert len(np.unique(px.reshape(-1, 3), axis=0)) > 8
    assert _near(px, (0, 0, 0), tol=2) > 200  # the box (and text)
    assert _near(px, anim.MASS) > 50  # magenta masses
    assert _near(px, anim.ANCHOR) > 5  # anchors
    soft = round(255 * (1 - 0.4))
    assert _near(px, (soft, soft, soft), tol=1) > 100  # the soft obstacle as a grey level
    header = px[: anim.HEADER_PX]
    assert _near(header, (0, 0, 0), tol=60) > 30  # "iteration k  step s"


def test_last_frame_shows_the_final_local_path(scene, tmp_path) -> None:
    result, frames = _record(scene, tmp_path, 10)
    rec = anim.FrameRecorder(*scene[:2], tmp_path / "x", size=SIZE)
    px = _rgb(frames[-1])
    # the solid magenta path is drawn through the pixels of result.path
    uv = np.rint(rec.to_pixels(result.path)).astype(int)
    hits = [(px[v - 1 : v + 2, u - 1 : u + 2] == anim.MASS).all(axis=-1).any() for u, v in uv]
    assert np.mean(hits) > 0.9
    assert _near(px, anim.ANCHOR) == 0  # no string in the last frame, only the path
    assert _near(px, anim.GLOBAL) > 20  # the dashed global path, where the paths part


def test_to_pixels_is_y_up_and_fits_the_extent(scene, tmp_path) -> None:
    grid, gp, _ = scene
    rec = anim.FrameRecorder(grid, gp, tmp_path, size=SIZE, margin_px=20)
    x0, x1, y0, y1 = grid.extent
    (u0, v0), (u1, v1) = rec.to_pixels([[x0, y0], [x1, y1]])
    assert v1 < v0  # higher y is higher on screen
    assert u0 >= 20 - 1e-9 and u1 <= SIZE[0] - 20 + 1e-9
    assert v1 >= 20 + anim.HEADER_PX - 1e-9 and v0 <= SIZE[1] - 20 + 1e-9
    assert (u1 - u0) / (x1 - x0) == pytest.approx((v0 - v1) / (y1 - y0))  # equal scale


def test_gif_has_one_frame_per_png(scene, tmp_path) -> None:
    _, frames = _record(scene, tmp_path, 15)
    gif = anim.write_gif(frames, tmp_path / "a.gif", fps=25)
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(frames)
        assert im.size == SIZE
        assert im.info["duration"] == 40
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "frames"]


@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_two_runs_give_identical_files(scene, tmp_path) -> None:
    _, a = _record(scene, tmp_path / "a", 10)
    _, b = _record(scene, tmp_path / "b", 10)
    assert len(a) == len(b) and _digest(a) == _digest(b)
    ga = anim.write_gif(a, tmp_path / "a.gif")
    gb = anim.write_gif(b, tmp_path / "b.gif")
    assert ga.read_bytes() == gb.read_bytes()


def test_old_frames_are_removed(scene, tmp_path) -> None:
    stale = tmp_path / "frames" / "frame_00999.png"
    stale.parent.mkdir()
    stale.write_bytes(b"old")
    _, frames = _record(scene, tmp_path, 30)
    assert not stale.exists()
    assert len(list((tmp_path / "frames").glob("frame_*.png"))) == len(frames)


def test_safe_global_path_gives_one_final_frame(tmp_path) -> None:
    grid = rvp.OccupancyGrid(np.zeros((10, 20)), resolution=0.2)
    gp = np.array([[0.5, 1.0], [3.5, 1.0]])
    rec = anim.FrameRecorder(grid, gp, tmp_path, size=SIZE)
    result = rvp.plan(gp, grid, observer=rec)
    assert result.iterations == 0
    assert len(rec.finish(result)) == 1


def test_animate_returns_result_frames_and_gif(scene, tmp_path) -> None:
    grid, gp, params = scene
    ticks: list[int] = []
    result, frames, gif = anim.animate(gp, grid, params, tmp_path, every=25,
                                       progress=ticks.append)
    assert result.safe
    assert len(frames) == _expected(result, 25)
    assert gif == tmp_path / "animation.gif"
    with Image.open(gif) as im:
        assert im.n_frames == len(frames)
    # one tick per integration step, counting the steps of each pass
    assert ticks == [s for h in result.history for s in range(1, h.steps + 1)]
    assert not (tmp_path / "animation.mp4").exists()


def test_write_mp4_without_imageio_ffmpeg_raises(monkeypatch, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails
    with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
        anim.write_mp4([tmp_path / "frame_00000.png"], tmp_path / "a.mp4")


def test_animate_mp4_without_imageio_ffmpeg_fails_before_planning(scene, monkeypatch,
                                                                 tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    grid, gp, params = scene
    with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
        anim.animate(gp, grid, params, tmp_path, mp4=True)
    assert not (tmp_path / "frames").exists()


def test_bad_every_is_refused(scene, tmp_path) -> None:
    with pytest.raises(ValueError, match="every"):
        anim.FrameRecorder(*scene[:2], tmp_path, every=0)


def test_write_gif_needs_frames(tmp_path) -> None:
    with pytest.raises(ValueError, match="no frames"):
        anim.write_gif([], tmp_path / "a.gif")


@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_works_without_display(monkeypatch, tmp_path) -> None:
    """A fresh interpreter with no DISPLAY and no SDL_VIDEODRIVER: frames still render."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("SDL_VIDEODRIVER", raising=False)
    code = textwrap.dedent(
        f"""
        import os, numpy as np, rvp_pymunk as rvp
        from rvp_pymunk.animate import FrameRecorder
        import pygame
        assert "DISPLAY" not in os.environ
        assert os.environ["SDL_VIDEODRIVER"] == "dummy"
        grid = rvp.OccupancyGrid(np.zeros((10, 20)), resolution=0.2)
        rec = FrameRecorder(grid, [[0.5, 1.0], [3.5, 1.0]], {str(tmp_path)!r}, size=(160, 120))
        rec(rvp.Frame(1, 1, np.array([[0.5, 1.0], [2.0, 1.2], [3.5, 1.0]]),
                      np.array([[2.0, 1.0]])))
        print(len(rec.finish()), pygame.display.get_surface() is None)
        """
    )
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "SDL_VIDEODRIVER")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=60, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2", "True"]
    assert "Hello from the pygame community" not in out.stdout
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == [
        "frame_00000.png", "frame_00001.png"]


def test_a_long_gif_keeps_at_most_max_frames_each_as_long_as_it_stands_for(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A review: GIFs decoded every frame at once (3.4 MB each: 17 GB for a 10,000-cycle
    drive). Beyond MAX_GIF_FRAMES that many are kept, spread evenly with the first and the
    last, never more (a later review: 2,000 frames gave 1,001), each shown as long as the
    frames it stands for (the total duration is that of the source)."""
    from PIL import Image

    from rvp_pymunk.viz import gif as g

    paths = []
    for k in range(12):
        p = tmp_path / f"frame_{k:05d}.png"
        Image.new("RGB", (8, 6), (20 * k, 0, 0)).save(p)
        paths.append(p)
    monkeypatch.setattr(g, "MAX_GIF_FRAMES", 5)
    for n, want in ((12, [0, 3, 6, 8, 11]), (10, [0, 2, 4, 7, 9]), (5, [0, 1, 2, 3, 4])):
        out = g.write_gif(paths[:n], tmp_path / f"a{n}.gif", fps=10.0, hold_last=0.0)
        with Image.open(out) as im:
            reds, durations = [], []
            for i in range(im.n_frames):
                im.seek(i)
                reds.append(im.convert("RGB").getpixel((0, 0))[0])
                durations.append(im.info["duration"])
        assert reds == [20 * k for k in want] and len(reds) <= 5
        assert sum(durations) == 100 * n  # 100 ms a source frame at 10 fps
    Image.new("RGB", (9, 6)).save(paths[3])
    monkeypatch.setattr(g, "MAX_GIF_FRAMES", 1000)
    with pytest.raises(ValueError, match="differ in size"):
        g.write_gif(paths, tmp_path / "b.gif")
    assert not (tmp_path / "b.gif").exists()
