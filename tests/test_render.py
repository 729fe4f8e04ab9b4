"""Plots and paper figures: the right artists with the right data, PNGs that decode and
show what they should (obstacles, the magenta local path), atomic writes."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

import rvp_pymunk as rvp
from rvp_pymunk import render
from rvp_pymunk._shared.files import atomic_path

MAGENTA = (255, 0, 255)
BLUE = (0, 0, 255)
BLACK = (0, 0, 0)


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        im.load()
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB")).astype(int)


def _count_near(px: np.ndarray, colour: tuple[int, int, int], tol: int = 12) -> int:
    return int((np.abs(px - np.array(colour)).max(axis=-1) <= tol).sum())


def _distinct(px: np.ndarray) -> int:
    packed = (px[..., 0] << 16) | (px[..., 1] << 8) | px[..., 2]
    return len(np.unique(packed))


@pytest.fixture(scope="module")
def case() -> tuple[rvp.Result, rvp.OccupancyGrid, np.ndarray]:
    values = np.zeros((40, 100))
    values[18:24, 47:53] = 1.0  # a box on the path
    values[30:34, 10:20] = 0.5  # a soft obstacle, away from it
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    gp = np.array([[1.0, 4.1], [10.0, 4.3], [19.0, 4.1]])
    result = rvp.plan(gp, grid, rvp.Params(safety_margin=0.3))
    assert result.iterations >= 1  # the local path differs from the global one
    return result, grid, gp


@pytest.fixture(scope="module")
def figures(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], float, list[int]]:
    out = tmp_path_factory.mktemp("figures")
    messages: list[int] = []
    t0 = time.perf_counter()
    paths = render.make_figures(out, progress=messages.append)
    return paths, time.perf_counter() - t0, messages


# --- plot_result ----------------------------------------------------------------------
def test_plot_result_draws_dashed_blue_global_and_solid_magenta_local(case) -> None:
    result, grid, gp = case
    ax = render.plot_result(result, grid, gp)
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    g, loc = lines["global path"], lines["local path"]
    assert g.get_linestyle() == "--"
    assert to_rgb(g.get_color()) == (0.0, 0.0, 1.0)
    np.testing.assert_array_equal(g.get_xydata(), gp)
    assert loc.get_linestyle() == "-"
    assert to_rgb(loc.get_color()) == (1.0, 0.0, 1.0)
    np.testing.assert_array_equal(loc.get_xydata(), result.path)


def test_plot_result_marks_start_and_goal_and_has_a_legend(case) -> None:
    result, grid, gp = case
    ax = render.plot_result(result, grid, gp)
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    np.testing.assert_array_equal(lines["start"].get_xydata(), gp[:1])
    np.testing.assert_array_equal(lines["goal"].get_xydata(), gp[-1:])
    assert lines["start"].get_marker() == "o" and lines["goal"].get_marker() == "*"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["global path", "local path", "start", "goal",
                      "within d_c = 0.3 m of an obstacle"]


def test_plot_result_shows_the_grid_in_metres_with_equal_aspect(case) -> None:
    result, grid, gp = case
    ax = render.plot_result(result, grid, gp)
    img, zone = ax.get_images()  # the obstacles, then the zone within the margin of them
    assert img.origin == "lower" and zone.origin == "lower"
    assert tuple(img.get_extent()) == pytest.approx(grid.extent)
    np.testing.assert_array_equal(np.asarray(img.get_array()), grid.values)
    # weight 1 maps to black, 0 to white, the soft 0.5 to a grey level
    rgba = img.to_rgba(np.array([[0.0, 0.5, 1.0]]))[0, :, :3]
    assert rgba[0].tolist() == [1.0, 1.0, 1.0] and rgba[2].tolist() == [0.0, 0.0, 0.0]
    assert 0.2 < rgba[1][0] < 0.8
    assert ax.get_aspect() == 1.0
    x0, x1 = ax.get_xlim()
    assert x0 <= grid.extent[0] and x1 >= grid.extent[1]
    assert "[m]" in ax.get_xlabel() and "[m]" in ax.get_ylabel()


def test_plot_result_draws_on_a_given_axes_with_its_title(case) -> None:
    from matplotlib.figure import Figure

    result, grid, gp = case
    fig = Figure()
    ax = fig.add_subplot()
    assert render.plot_result(result, grid, gp, ax=ax, title="mine") is ax
    assert ax.get_title() == "mine"
    default = render.plot_result(result, grid, gp)
    assert result.status.value in default.get_title()


def test_save_plot_writes_a_png_with_obstacles_and_the_magenta_path(case, tmp_path) -> None:
    result, grid, gp = case
    out = render.save_plot(result, grid, gp, tmp_path / "sub" / "plan.png")
    assert out == tmp_path / "sub" / "plan.png"
    px = _pixels(out)
    assert _distinct(px) > 50
    assert _count_near(px, MAGENTA) > 200  # the local path
    assert _count_near(px, BLUE) > 50  # the global path
    assert _count_near(px, BLACK, tol=4) > 500  # the box
    assert [p.name for p in out.parent.iterdir()] == ["plan.png"]  # no temp file left


def test_save_plot_replaces_an_existing_file(case, tmp_path) -> None:
    result, grid, gp = case
    out = tmp_path / "plan.png"
    out.write_bytes(b"old")
    render.save_plot(result, grid, gp, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.png"]


def test_atomic_output_leaves_the_old_file_when_writing_fails(tmp_path) -> None:
    out = tmp_path / "x.png"
    out.write_bytes(b"old")
    with pytest.raises(OSError), atomic_path(out) as tmp:
        tmp.write_bytes(b"half")
        raise OSError("disk full")
    assert out.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.png"]


# --- the figures ----------------------------------------------------------------------
def test_make_figures_writes_every_figure(figures) -> None:
    paths, _seconds, messages = figures
    assert [p.name for p in paths] == [name for name, _ in render.FIGURES]
    assert len(paths) == 5 and all(p.is_file() for p in paths)
    assert messages == [1, 2, 3, 4, 5]
    for p in paths:
        px = _pixels(p)
        assert px.shape[0] > 200 and px.shape[1] > 400
        assert _distinct(px) > 100, p.name


@pytest.mark.parametrize(
    "name", ["scenarios.png", "reshaping_over_time.png", "iterations.png", "random_scenario.png"]
)
def test_path_figures_show_obstacles_and_the_local_path(figures, name) -> None:
    paths, _, _ = figures
    px = _pixels(next(p for p in paths if p.name == name))
    assert _count_near(px, MAGENTA) > 100
    assert _count_near(px, BLACK, tol=4) > 1000


def test_iterations_figure_has_green_and_red_evaluation_points(figures) -> None:
    paths, _, _ = figures
    px = _pixels(next(p for p in paths if p.name == "iterations.png"))
    green = tuple(int(render.SAFE_COLOUR[k : k + 2], 16) for k in (1, 3, 5))
    red = tuple(int(render.UNSAFE_COLOUR[k : k + 2], 16) for k in (1, 3, 5))
    assert _count_near(px, green, tol=20) > 200
    assert _count_near(px, red, tol=20) > 50


def test_iterations_case_needs_several_iterations() -> None:
    grid, gp, params = render._iterations_case()
    result = rvp.plan(gp, grid, params)
    assert result.safe and result.iterations >= 2
    first = result.history[0].check
    assert np.any(first.clearance < first.margin)  # red points in the first panel


def test_force_profile_figure_marks_a1(tmp_path) -> None:
    out = render.figure_force_profile(rvp.Params(obstacle_radius=0.8), tmp_path / "f.png")
    px = _pixels(out)
    assert _distinct(px) > 50
    assert _count_near(px, (214, 39, 40), tol=20) > 100  # the a1 line and point (tab:red)


def test_reshaping_figure_draws_the_requested_steps(tmp_path, monkeypatch) -> None:
    drawn: list[str] = []
    from matplotlib.axes import Axes

    original = Axes.plot

    def spy(self, *args, **kwargs):
        drawn.append(str(kwargs.get("label", "")))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Axes, "plot", spy)
    render.figure_reshaping_over_time(tmp_path / "r.png", steps=(1, 3, 10_000))
    steps = [s for s in drawn if s.startswith("masses, step")]
    assert steps[:2] == ["masses, step 1", "masses, step 3"]
    assert len(steps) == 3 and steps[-1].endswith("(settled)")  # 10_000 skipped, final kept


def test_random_scenario_is_seeded_and_keeps_the_endpoints_clear() -> None:
    g1, p1 = render.random_scenario(5)
    g2, p2 = render.random_scenario(5)
    g3, _ = render.random_scenario(6)
    np.testing.assert_array_equal(g1.values, g2.values)
    np.testing.assert_array_equal(p1, p2)
    assert not np.array_equal(g1.values, g3.values)
    assert g1.values.sum() > 50
    assert np.all(g1.clearance(p1[[0, -1]]) >= 0.9)
