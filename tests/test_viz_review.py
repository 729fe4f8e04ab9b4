"""A review of the pictures: what each one says (titles, legends, limits) is what its run
gave, every drawn layer has a legend entry, the safety margin is shown, and the figures are
deterministic."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import rvp_pymunk as rvp
from rvp_pymunk.core.planner import IterationRecord
from rvp_pymunk.viz import plots


@pytest.fixture(scope="module")
def planned() -> tuple[rvp.Result, rvp.OccupancyGrid, np.ndarray]:
    values = np.zeros((40, 100))
    values[18:24, 47:53] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    gp = np.array([[1.0, 4.1], [19.0, 4.1]])
    return rvp.plan(gp, grid, rvp.Params(safety_margin=0.3)), grid, gp


# --- plot_result ------------------------------------------------------------------------
def test_the_title_numbers_are_the_results(planned) -> None:
    result, grid, gp = planned
    title = plots.plot_result(result, grid, gp).get_title()
    assert title.startswith(result.status.value)
    assert f"{result.iterations} iteration(s)" in title and f"{result.steps} steps" in title
    assert f"min clearance {result.min_clearance:.2f} m" in title


def test_the_margin_zone_is_the_grids_clearance_below_d_c(planned) -> None:
    result, grid, gp = planned
    ax = plots.plot_result(result, grid, gp)
    _, zone = ax.get_images()
    rgba = np.asarray(zone.get_array())
    ny, nx = rgba.shape[:2]
    x0, x1, y0, y1 = grid.extent
    assert tuple(zone.get_extent()) == pytest.approx(grid.extent)
    xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    gx, gy = np.meshgrid(xs, ys)
    clr = grid.clearance(np.column_stack((gx.ravel(), gy.ravel()))).reshape(ny, nx)
    shaded = rgba[..., 3] > 0
    inside = grid.values[np.floor((gy - y0) / 0.2).astype(int), np.floor((gx - x0) / 0.2).astype(int)] > 0
    np.testing.assert_array_equal(shaded, (clr < 0.3) & ~inside)
    assert shaded.any()


def test_every_drawn_layer_has_a_legend_entry_and_the_legend_is_outside_the_map(planned) -> None:
    result, grid, gp = planned
    ax = plots.plot_result(result, grid, gp)
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    drawn = {ln.get_label() for ln in ax.get_lines()}
    assert drawn <= labels
    assert "within d_c = 0.3 m of an obstacle" in labels
    fig = ax.figure
    fig.canvas.draw()
    box = ax.get_legend().get_window_extent()
    assert box.y1 <= ax.get_window_extent().y0  # below the axes: it hides nothing


def test_the_limits_contain_both_paths_and_the_grid(planned) -> None:
    result, grid, gp = planned
    ax = plots.plot_result(result, grid, gp)
    (xa, xb), (ya, yb) = ax.get_xlim(), ax.get_ylim()
    for p in (result.path, gp):
        assert xa <= p[:, 0].min() and p[:, 0].max() <= xb
        assert ya <= p[:, 1].min() and p[:, 1].max() <= yb
    assert ax.get_aspect() == 1.0


# --- the iterations figure --------------------------------------------------------------
def test_the_iterations_case_is_algorithm_2_proper() -> None:
    """Every pass after the first starts from the one before with its red points inserted
    (no restart from the global path: the planner restarts when a pass ends closer than
    rescue_clearance cells, or stalls), so the figure's words hold."""
    grid, gp, params = plots._iterations_case()
    result = rvp.plan(gp, grid, params)
    recs = result.history
    assert result.safe and len(recs) >= 2
    assert all(r.outcome != "tighten" for r in recs)
    limit = params.rescue_clearance * grid.resolution
    bad = [int((r.check.clearance < r.check.margin).sum()) for r in recs]
    assert bad[0] > 0 and bad[-1] == 0
    assert all(r.check.min_clearance >= limit for r in recs[:-1])
    assert all(b < a for a, b in zip(bad, bad[1:], strict=False))


def test_the_iterations_panels_say_what_each_pass_was(tmp_path: Path, monkeypatch) -> None:
    from matplotlib.figure import Figure

    titles: list[str] = []
    saved: list[Figure] = []
    original = plots._save_figure

    def spy(fig, out):
        saved.append(fig)
        return original(fig, out)

    monkeypatch.setattr(plots, "_save_figure", spy)
    plots.figure_iterations(tmp_path / "i.png")
    (fig,) = saved
    grid, gp, params = plots._iterations_case()
    result = rvp.plan(gp, grid, params)
    titles = [ax.get_title() for ax in fig.axes]
    assert len(titles) == len(result.history)
    for t, rec in zip(titles, result.history, strict=True):
        n = int((rec.check.clearance < rec.check.margin).sum())
        assert t.startswith(f"iteration {rec.iteration}: {n} evaluation points")
        assert f"min clearance {rec.check.min_clearance:.2f} m, {rec.steps} steps" in t
    sup = fig.get_suptitle()
    assert f"{result.status.value} after {result.iterations} iteration(s)" in sup
    assert f"min clearance {result.min_clearance:.2f} m" in sup
    assert all(ax.get_legend() is None for ax in fig.axes) and len(fig.legends) == 1


def test_a_tightening_pass_is_not_called_an_iteration() -> None:
    grid, gp, _ = plots._iterations_case()
    result = rvp.plan(gp, grid, rvp.Params(safety_margin=0.4, rescue=False))
    tight = [r for r in result.history if r.outcome == "tighten"]
    assert tight  # the default plan tightens after its first safe pass
    rec: IterationRecord = tight[0]
    title = plots._pass_title(rec, 3, last=False)
    assert title.startswith(f"tightening settling (pass {rec.iteration})")
    assert "inserted" not in title and "iteration" not in title


# --- the other figures ------------------------------------------------------------------
def test_the_random_scenario_is_planned_under_a_step_budget_not_a_clock(
        tmp_path: Path, monkeypatch) -> None:
    seen: list[rvp.Params] = []
    original = plots.plan

    def spy(gp, grid, params=None, **kw):
        seen.append(params)
        return original(gp, grid, params, **kw)

    monkeypatch.setattr(plots, "plan", spy)
    plots.figure_random_scenario(tmp_path / "r.png")
    (p,) = seen
    assert p.time_budget is None and p.step_budget == plots.RANDOM_STEP_BUDGET


def test_the_force_profile_labels_every_line(tmp_path: Path, monkeypatch) -> None:
    saved = []
    original = plots._save_figure
    monkeypatch.setattr(plots, "_save_figure", lambda fig, out: saved.append(fig) or original(fig, out))
    plots.figure_force_profile(rvp.Params(), tmp_path / "f.png")
    (fig,) = saved
    for ax in fig.axes:
        labels = {t.get_text() for t in ax.get_legend().get_texts()}
        drawn = {ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")}
        assert drawn <= labels
    log_ax = fig.axes[1]
    assert any("10^{-3}" in t.get_text() for t in log_ax.get_legend().get_texts())
    assert re.search(r"d_c = 0\.3 m on 0\.2 m cells", fig.get_suptitle())


# --- drive.png --------------------------------------------------------------------------
_DRIVE = """
name = "walker drive"
[environment]
kind = "shapes"
extent = [0.0, 14.0, 0.0, 6.0]
resolution = 0.1
[[environment.shapes]]
type = "box"
center = [7.0, 3.0]
size = [1.0, 1.0]
[drive]
start = [1.0, 3.0]
goal = [13.0, 3.0]
speed = 2.0
rate = 5.0
sensor_range = 4.0
lookahead = 6.0
[[drive.moving]]
name = "walker"
radius = 0.3
start = [10.5, 0.5]
velocity = [0.0, 0.4]
[params]
safety_margin = 0.3
"""


def test_drive_png_draws_the_movers_and_its_title_is_the_reports(tmp_path: Path,
                                                                 monkeypatch) -> None:
    from rvp_pymunk.io.scenes import load_scene
    from rvp_pymunk.online.drive import drive, plot_drive
    from rvp_pymunk.viz import drive_plot

    (tmp_path / "s.toml").write_text(_DRIVE)
    scene = load_scene(tmp_path / "s.toml")
    rep = drive(scene, beams=90)
    saved = []
    original = drive_plot._save_figure
    monkeypatch.setattr(drive_plot, "_save_figure",
                        lambda fig, out: saved.append(fig) or original(fig, out))
    plot_drive(rep, scene, tmp_path / "drive.png")
    (fig,) = saved
    ax = fig.axes[0]
    title = ax.get_title()
    (mover,) = rep.moving
    assert f"min clearance {rep.min_clearance:.2f} m" in title
    assert f"walker closest {mover['closest_approach']:.2f} m" in title
    assert f"{rep.outcome}, collision={rep.collision}" in title and f"{rep.cycles} cycles" in title
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    (legend,) = fig.legends
    labels = {t.get_text() for t in legend.get_texts()}
    assert {k for k in lines if not k.startswith("_")} <= labels
    assert "within d_c = 0.3 m of an obstacle" in labels
    assert "moving obstacle at the closest approach" in labels
    track = lines["moving obstacle's track"].get_xydata()
    m = scene.moving[0]
    np.testing.assert_allclose(track[0], m.position(float(rep.timed[0, 0])))
    np.testing.assert_allclose(track[-1], m.position(float(rep.timed[-1, 0])))
    (circle,) = ax.patches
    np.testing.assert_allclose(circle.center, m.position(float(mover["time"])))
    assert circle.radius == pytest.approx(0.3)
    # the vehicle at that time is as far from the mover's surface as the report says
    veh = lines["vehicle at the closest approach"].get_xydata()[0]
    assert np.hypot(*(veh - np.asarray(circle.center))) - 0.3 == pytest.approx(
        mover["closest_approach"], abs=1e-9)
    (xa, xb), (ya, yb) = ax.get_xlim(), ax.get_ylim()
    for p in (rep.trajectory, track):
        assert xa <= p[:, 0].min() and p[:, 0].max() <= xb
        assert ya <= p[:, 1].min() and p[:, 1].max() <= yb


# --- frames: a key and a scale bar ------------------------------------------------------
def _band(path: Path) -> np.ndarray:
    from PIL import Image

    from rvp_pymunk.viz.frames import KEY_PX

    with Image.open(path) as im:
        px = np.asarray(im.convert("RGB")).astype(int)
    return px[-KEY_PX:]


def _has(px: np.ndarray, colour: tuple[int, int, int]) -> bool:
    return bool((np.abs(px - np.array(colour)).max(axis=-1) <= 2).any())


def test_string_frames_carry_a_key_of_what_they_draw_and_a_scale_bar(tmp_path: Path) -> None:
    from rvp_pymunk.viz import frames as fr

    values = np.zeros((20, 50))
    values[8:13, 23:28] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    line = np.array([[0.5, 2.1], [9.5, 2.1]])
    rec = fr.FrameRecorder(grid, line, tmp_path, every=50, size=(640, 360))
    result = rvp.plan(line, grid, rvp.Params(safety_margin=0.3), observer=rec)
    paths = rec.finish(result)
    first, last = _band(paths[0]), _band(paths[-1])
    for colour in (fr.MASS, fr.SPRING, fr.ANCHOR, fr.GLOBAL, fr.START, fr.GOAL):
        assert _has(first, colour), colour
    assert not _has(last, fr.ANCHOR)  # the last frame draws no string: no anchor in its key
    assert _has(last, fr.MASS) and _has(last, fr.GLOBAL)
    # nothing of the map is hidden by the key: the drawing ends above the band
    x0, _, y0, _ = grid.extent
    ((_, v_low),) = rec.to_pixels([[x0, y0]])
    assert v_low <= 360 - fr.KEY_PX


def test_the_scale_bar_is_a_round_length() -> None:
    from rvp_pymunk.viz.frames import _scale_length

    assert [_scale_length(m) for m in (0.09, 1.0, 1.9, 4.99, 5.0, 120.0)] == [
        0.05, 1.0, 1.0, 2.0, 5.0, 100.0]


def test_drive_frames_key_lists_only_the_layers_drawn(tmp_path: Path) -> None:
    from rvp_pymunk.io.scenes import load_scene
    from rvp_pymunk.online.drive import drive
    from rvp_pymunk.viz.frames import DriveRecorder

    still = _DRIVE.split("[[drive.moving]]")[0] + "[params]\nsafety_margin = 0.3\n"
    (tmp_path / "s.toml").write_text(still)
    scene = load_scene(tmp_path / "s.toml")
    rec = DriveRecorder(scene.grid, scene.global_path, tmp_path / "f", sensor_range=4.0,
                        every=1)
    returns: list[int] = []

    def on_scan(cycle, scan, moving):
        returns.append(len(scan.points()))
        rec.on_scan(cycle, scan, moving)

    drive(scene, beams=90, max_cycles=3, sensor_range=7.0, on_cycle=rec, on_scan=on_scan)
    rec.finish()
    assert len(rec.keys) == 3 == len(returns)
    assert all("moving" not in k and "predicted" not in k for k in rec.keys)
    assert all({"vehicle", "local path", "global path"} <= set(k) for k in rec.keys)
    assert [("scan" in k) for k in rec.keys] == [n > 0 for n in returns]
    assert any(returns)
    assert "trail" not in rec.keys[0] and "trail" in rec.keys[1]


# --- replay.png and the replay frames ---------------------------------------------------
def test_replay_pictures_say_what_each_record_says(tmp_path: Path, monkeypatch) -> None:
    from rvp_pymunk.online import _replay_figures as rf
    from rvp_pymunk.online.replay import load_log, replay

    rep = replay(load_log(Path(__file__).parent / "data" / "aces_small.log"), every=5,
                 lookahead=2.0)
    figs = []
    original = rf._save
    monkeypatch.setattr(rf, "_save", lambda fig, target, dpi: figs.append(fig)
                        or original(fig, target, dpi))
    rf.plot_replay(rep, tmp_path / "replay.png")
    rf.write_frames(rep, tmp_path)
    overview, *frames = figs
    assert len(frames) == len(rep.records) > 0
    by_scan = {r["scan"]: r for r in rep.records}
    for fig in [*frames, overview]:
        axes = fig.axes if fig is not overview else fig.axes[1:]
        for ax in axes:
            title = ax.get_title()
            scan = int(re.match(r"scan (\d+): ", title).group(1))
            r = by_scan[scan]
            assert f"planner {r['status']}; exact check: " in title
            clr = "-" if r["min_clearance"] is None else f"{r['min_clearance']:.2f} m"
            assert f"clearance {clr} (d_c 0.3 m)" in title
            assert f"feasible: {'yes' if r['feasible'] else 'no'}" in title
            assert "[m]" in ax.get_xlabel() and "[m]" in ax.get_ylabel()
    for fig in frames:
        (ax,) = fig.axes
        labels = {t.get_text() for t in ax.get_legend().get_texts()}
        drawn = {ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")}
        assert drawn <= labels and "stale plan (chord)" in labels
    title = overview.axes[0].get_title()
    sm = rep.summary
    assert f"{sm['scans']} plans, {sm['feasible']} feasible" in title
    assert f"false safe {sm['false_safe']}" in title


def test_a_curvature_limited_plan_states_its_curvature_as_result_json_does(planned) -> None:
    from rvp_pymunk.core.metrics import max_curvature

    _, grid, gp = planned
    result = rvp.plan(gp, grid, rvp.Params(safety_margin=0.3, max_curvature=2.0))
    title = plots.plot_result(result, grid, gp).get_title()
    assert f"max curvature {max_curvature(result.path):.2f} 1/m (limit 2)" in title
    free = rvp.plan(gp, grid, rvp.Params(safety_margin=0.3))
    assert "curvature" not in plots.plot_result(free, grid, gp).get_title()


def test_reshaping_figure_shows_the_anchors_over_the_masses_and_the_margin(
        tmp_path: Path, monkeypatch) -> None:
    saved = []
    original = plots._save_figure
    monkeypatch.setattr(plots, "_save_figure", lambda fig, out: saved.append(fig) or original(fig, out))
    plots.figure_reshaping_over_time(tmp_path / "r.png")
    (fig,) = saved
    (ax,) = fig.axes
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    anchors = lines["anchors"]
    masses = [ln for k, ln in lines.items() if k.startswith("masses, step")]
    assert masses and all(anchors.get_zorder() > m.get_zorder() for m in masses)
    assert anchors.get_markerfacecolor() == "none"  # hollow: the masses show through
    labels = {t.get_text() for t in ax.get_legend().get_texts()}
    assert set(lines) - {k for k in lines if k.startswith("_")} <= labels
    assert "within d_c = 0.3 m of an obstacle" in labels
    last = masses[-1].get_label().split()[2]
    assert ax.get_title().startswith(f"one reshaping pass (Algorithm 1): {last} steps")


def test_frames_shade_the_margin_zone_where_the_grid_is_closer_than_d_c(tmp_path: Path) -> None:
    from rvp_pymunk.viz import frames as fr

    values = np.zeros((20, 50))
    values[8:13, 23:28] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    line = np.array([[0.5, 2.1], [9.5, 2.1]])
    rec = fr.FrameRecorder(grid, line, tmp_path, size=(640, 360), safety_margin=0.3)
    px = np.asarray(__import__("pygame").surfarray.array3d(rec._background))  # (w, h, 3)
    zone = (px == np.array(fr.MARGIN_ZONE)).all(axis=-1)
    u, v = np.nonzero(zone)
    world = np.column_stack((rec._x0 + (u + 0.5 - rec._ox) / rec._scale,
                             rec._y0 + (rec._oy - (v + 0.5)) / rec._scale))
    assert len(world) > 100
    assert np.all(grid.clearance(world) < 0.3)
    # and the free pixels just outside it are not shaded: the ring is about d_c wide
    assert world[:, 0].min() > 4.6 - 0.3 - 0.05 and world[:, 0].max() < 5.6 + 0.3 + 0.05
    result = rvp.plan(line, grid, rvp.Params(safety_margin=0.3))
    paths = rec.finish(result)
    assert _has(_band(paths[-1]), fr.MARGIN_ZONE)  # named in the key


def test_animate_passes_the_plans_margin(tmp_path: Path) -> None:
    from rvp_pymunk.viz import frames as fr

    values = np.zeros((20, 50))
    values[8:13, 23:28] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    line = np.array([[0.5, 2.1], [9.5, 2.1]])
    _, paths, _ = fr.animate(line, grid, rvp.Params(safety_margin=0.4, max_steps=60), tmp_path,
                             every=30)
    from PIL import Image

    with Image.open(paths[0]) as im:
        px = np.asarray(im.convert("RGB")).astype(int)
    assert (np.abs(px - np.array(fr.MARGIN_ZONE)).max(axis=-1) == 0).sum() > 100


def test_drive_frames_draw_what_the_stale_map_lacks_in_orange(tmp_path: Path) -> None:
    import pygame

    from rvp_pymunk.viz import frames as fr

    true = np.zeros((20, 50))
    true[8:13, 23:28] = 1.0
    true[2:4, 5:8] = 1.0
    stale = true.copy()
    stale[8:13, 23:28] = 0.0  # the box in the middle is new
    grid = rvp.OccupancyGrid(true, resolution=0.2)
    rec = fr.DriveRecorder(grid, [[0.5, 2.1], [9.5, 2.1]], tmp_path, sensor_range=3.0,
                           stale=rvp.OccupancyGrid(stale, resolution=0.2), size=(640, 400))
    px = pygame.surfarray.array3d(rec._background)
    u, v = np.nonzero((px == np.array(fr.NEW_OBSTACLE)).all(axis=-1))
    world = np.column_stack((rec._x0 + (u + 0.5 - rec._ox) / rec._scale,
                             rec._y0 + (rec._oy - (v + 0.5)) / rec._scale))
    assert len(world) > 100
    assert world[:, 0].min() >= 4.6 - 0.02 and world[:, 0].max() <= 5.6 + 0.02  # the box only
    assert world[:, 1].min() >= 1.6 - 0.02 and world[:, 1].max() <= 2.6 + 0.02
    old = (px == 0).all(axis=-1).sum()
    assert old > 50  # the old obstacle stays black
    paths = rec.finish(np.array([[0.5, 2.1], [1.0, 2.1]]))
    assert _has(_band(paths[-1]), fr.NEW_OBSTACLE)


def test_replay_png_of_no_plan_names_no_insets(tmp_path: Path, monkeypatch) -> None:
    from rvp_pymunk.online import _replay_figures as rf
    from rvp_pymunk.online.replay import load_log, replay

    rep = replay(load_log(Path(__file__).parent / "data" / "aces_small.log"))  # 8 m: none
    assert not rep.records
    figs = []
    original = rf._save
    monkeypatch.setattr(rf, "_save", lambda fig, target, dpi: figs.append(fig)
                        or original(fig, target, dpi))
    rf.plot_replay(rep, tmp_path / "replay.png")
    (fig,) = figs
    assert len(fig.axes) == 1 and not fig.texts
    assert "0 plans" in fig.axes[0].get_title()


def test_frame_headers_number_the_passes_as_the_history_does(tmp_path: Path, monkeypatch) -> None:
    from rvp_pymunk.viz import frames as fr

    texts: list[str] = []
    original = fr.FrameRecorder._text
    monkeypatch.setattr(fr.FrameRecorder, "_text",
                        lambda self, surf, text: texts.append(text) or original(self, surf, text))
    values = np.zeros((20, 50))
    values[8:13, 23:28] = 1.0
    grid = rvp.OccupancyGrid(values, resolution=0.2)
    line = np.array([[0.5, 2.1], [9.5, 2.1]])
    result, _, _ = fr.animate(line, grid, rvp.Params(safety_margin=0.3), tmp_path, every=1)
    assert any(h.outcome == "tighten" for h in result.history)  # the case tightens
    *steps, final = texts
    seen = [tuple(map(int, re.fullmatch(r"pass (\d+)  step (\d+)", t).groups())) for t in steps]
    # the k-th pass is history[k - 1] (whose own labels start again at 1 after the rescue)
    assert sorted({k for k, _ in seen}) == list(range(1, len(result.history) + 1))
    for k, h in enumerate(result.history, start=1):  # every step of every pass, every=1
        assert max(s for n, s in seen if n == k) == h.steps
    assert final == (f"final: {result.status.value}, {result.iterations} pass(es), "
                     f"{result.steps} steps, min clearance {result.min_clearance:.2f} m")


def test_rvp_run_plot_names_the_scene_over_the_results_numbers(tmp_path: Path,
                                                              monkeypatch) -> None:
    import json

    from rvp_pymunk.cli import main

    scene = Path(__file__).parents[1] / "scenes" / "one_obstacle.toml"
    titles: list[str] = []
    original = plots._save_figure
    monkeypatch.setattr(plots, "_save_figure", lambda fig, out: titles.append(
        fig.axes[0].get_title()) or original(fig, out))
    assert main(["run", str(scene), "--out", str(tmp_path / "o")]) == 0
    res = json.loads((tmp_path / "o" / "result.json").read_text())
    (title,) = titles
    name, summary = title.split("\n")
    assert name == res["scene"]
    assert summary == (f"{res['status']}: {res['iterations']} iteration(s), {res['steps']} "
                       f"steps, min clearance {res['min_clearance']:.2f} m")
