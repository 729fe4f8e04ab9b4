"""Issue 12: inputs that used to crash, hang or leave half an output set behind."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import rvp_pymunk as rvp
from rvp_pymunk.cli import main
from rvp_pymunk.core.params import MAX_STEPS, MIN_STEPS_CAP
from rvp_pymunk.core.problem import MAX_KERNEL_CELLS, Problem
from rvp_pymunk.io.scenes import load_scene
from rvp_pymunk.online import drive as drive_mod
from rvp_pymunk.online.drive import MAX_CYCLES, drive

SCENES = Path(__file__).parent.parent / "scenes"


def test_max_steps_has_a_documented_bound() -> None:
    with pytest.raises(rvp.ParamsError, match="max_steps: must be <= 1000000"):
        rvp.Params(max_steps=10**9)
    assert rvp.Params(max_steps=MAX_STEPS).max_steps == MAX_STEPS


def test_a_large_max_steps_does_not_force_a_long_wait() -> None:
    v = np.zeros((20, 40))
    v[8:12, 18:22] = 1.0
    grid = rvp.OccupancyGrid(v, resolution=0.25)
    path = [[0.5, 2.5], [9.5, 2.5]]
    r = rvp.reshape(path, grid, rvp.Params(max_steps=MAX_STEPS))
    # the string settles once the capped wait is over, long before max_steps
    assert r.steps < 20 * MIN_STEPS_CAP


def test_default_wait_is_unchanged() -> None:
    p = rvp.Params()
    assert min(int(np.ceil(p.min_steps_fraction * p.max_steps)), MIN_STEPS_CAP) == 30


# --- rvp drive ----------------------------------------------------------------------------
def _drive_scene(tmp_path: Path, name: str = "small drive") -> Path:
    scene = tmp_path / "d.toml"
    scene.write_text(
        f"name = {json.dumps(name)}\n"
        '[environment]\nkind = "shapes"\nextent = [0, 12, 0, 6]\nresolution = 0.25\n'
        '[[environment.shapes]]\ntype = "circle"\ncenter = [6, 3]\nradius = 0.6\n'
        "[drive]\nstart = [1, 3]\ngoal = [11, 3]\nspeed = 2.0\nrate = 5.0\nsensor_range = 4.0\n"
        "lookahead = 6.0\n"
    )
    return scene


def test_without_max_detour_no_pass_starts_from_a_runaway_string() -> None:
    """A review: Params(obstacle_exponent=10, max_detour=None), in range, flung the string to
    paths of 1-2 km for an 11 m plan, and each next pass started from there with tens of
    thousands of masses: minutes per plan (this one did not end in 300 s). A pass's path
    longer than RUNAWAY (L + 2 d_c) now starts no other pass; the verdict stays exact."""
    from test_fuzz import brute_clearance

    from rvp_pymunk.core.geometry import arc_length
    from rvp_pymunk.core.problem import RUNAWAY

    rng = np.random.default_rng(0)
    gp = np.column_stack((np.linspace(0, 11, 6), rng.normal(0, 0.5, 6)))
    pts = np.vstack([gp[k] + rng.normal(0, 0.3, 2) + rng.normal(0, 0.4, (60, 2))
                     * rng.uniform(0.1, 1, 2) for k in (1, 2, 3)])
    grid = rvp.OccupancyGrid.from_points(pts, 0.05, padding=1.0)
    p = rvp.Params(safety_margin=0.1, max_detour=None, obstacle_exponent=10.0)
    r = rvp.plan(gp, grid, p)
    limit = RUNAWAY * (float(arc_length(gp)[-1]) + 2 * 0.1)
    spacing = p.resolve(0.05).spacing
    assert any(arc_length(h.path)[-1] > limit for h in r.history)  # it did run away
    # no pass's string was laid along such a path: at most the limit's worth of masses
    assert max(len(h.masses) for h in r.history) <= 1.1 * limit / spacing + 10
    assert not r.safe or brute_clearance(r.path, grid) >= 0.1 - 1e-9


def test_drive_with_an_absurd_sensor_range_is_the_whole_map(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = _drive_scene(tmp_path)
    rc = main(["drive", str(scene), "--out", str(tmp_path / "o"), "--sensor-range", "1e300"])
    assert rc in (0, 1), capsys.readouterr().err
    d = json.loads((tmp_path / "o" / "drive.json").read_text())
    assert math.isfinite(d["sensor_range"]) and d["sensor_range"] <= math.hypot(12, 6) + 1e-9
    assert (tmp_path / "o" / "drive.png").stat().st_size > 0


def test_drive_at_a_crawl_stops_after_max_cycles(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scene = _drive_scene(tmp_path)
    rc = main(["drive", str(scene), "--out", str(tmp_path / "o"), "--speed", "0.0001",
               "--max-cycles", "5"])
    assert rc == 1
    d = json.loads((tmp_path / "o" / "drive.json").read_text())
    assert d["cycles"] == 5 and d["reached_goal"] is False
    assert d["outcome"] == "did not reach the goal in 5 cycles"
    assert "did not reach the goal in 5 cycles" in capsys.readouterr().out


def test_drive_default_cycles_are_capped(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scene = load_scene(_drive_scene(tmp_path))
    monkeypatch.setattr(drive_mod, "MAX_CYCLES", 4)  # the default bound is min(3 L / step + 50, cap)
    rep = drive(scene, speed=1e-6)
    assert MAX_CYCLES == 10_000
    assert rep.cycles == 4 and not rep.reached_goal
    assert rep.outcome == "did not reach the goal in 4 cycles"
    with pytest.raises(rvp.InputError, match="max_cycles"):
        drive(scene, max_cycles=0)


@pytest.mark.parametrize("name", ["$\\frac{$", "a $x$ b", "100% $$ \\ {", "^_~"])
def test_any_scene_name_draws(tmp_path: Path, name: str,
                              capsys: pytest.CaptureFixture[str]) -> None:
    scene = _drive_scene(tmp_path, name)
    rc = main(["drive", str(scene), "--out", str(tmp_path / "o")])
    assert rc in (0, 1), capsys.readouterr().err
    assert "Traceback" not in capsys.readouterr().err
    assert json.loads((tmp_path / "o" / "drive.json").read_text())["scene"] == name
    assert (tmp_path / "o" / "drive.png").read_bytes()[:4] == b"\x89PNG"


def test_user_titles_draw_literally() -> None:
    from rvp_pymunk.viz.plots import plot_result

    grid = rvp.OccupancyGrid(np.zeros((8, 16)), resolution=0.25)
    line = [[0.5, 1.0], [3.5, 1.0]]
    ax = plot_result(rvp.plan(line, grid), grid, line, title="$\\frac{$")
    ax.figure.canvas.draw()  # mathtext would raise ValueError here
    assert ax.get_title() == "$\\frac{$"


def test_drive_uses_no_pyplot() -> None:
    src = (Path(__file__).parent.parent / "rvp_pymunk" / "online" / "drive.py").read_text()
    assert "pyplot" not in src


# --- scene files ------------------------------------------------------------------------
@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_run_on_an_endless_file_is_refused(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "/dev/zero", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "/dev/zero" in err and "16 MiB" in err


def test_a_scene_file_over_the_cap_is_refused(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    from rvp_pymunk.io import scenes

    src = tmp_path / "big.toml"
    src.write_bytes(b"# " + b"x" * 200 + b"\n")
    monkeypatch.setattr(scenes, "MAX_SCENE_BYTES", 100)
    with pytest.raises(rvp.InputError, match=r"big\.toml: scene file larger than"):
        load_scene(src)


# --- whole output sets ------------------------------------------------------------------
def test_run_writes_all_outputs_or_none(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    from rvp_pymunk.viz import plots

    out = tmp_path / "o"
    assert main(["run", str(SCENES / "free_space.toml"), "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(before) == {"path.csv", "plot.png", "result.json"}

    def broken(*_: object, **__: object) -> None:
        raise OSError(28, "No space left on device", str(out / "plot.png"))

    monkeypatch.setattr(plots, "save_plot", broken)
    assert main(["run", str(SCENES / "one_obstacle.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(out / "plot.png") in err and ".rvp-staging" not in err
    # the old set, untouched and complete; no staging folder left behind
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_staged_errors_name_the_users_path(tmp_path: Path) -> None:
    from rvp_pymunk._shared.files import staged_outputs

    with pytest.raises(OSError) as info, staged_outputs(tmp_path / "o") as stage:
        (stage / "sub").mkdir()
        open(stage / "sub" / "missing" / "x.json", "rb")
    assert info.value.filename == str(tmp_path / "o" / "sub" / "missing" / "x.json")
    assert not (tmp_path / "o").exists()  # the folder it made goes too


def test_staged_errors_name_the_users_path_from_a_relative_target_and_nested_temps(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a review: with a relative --out the absolute temporary paths a writer reports (a bag
    # written under a temporary folder of its own) were left as they were, and an InputError
    # naming the staging folder passed through
    import errno

    from rvp_pymunk._shared.files import staged_outputs

    monkeypatch.chdir(tmp_path)
    with pytest.raises(OSError) as info, staged_outputs("o2") as stage:
        inner = stage.resolve() / ".replay_bag.j1_d2scd" / "replay_bag" / "replay_bag.mcap"
        raise OSError(errno.ENOSPC, "No space left on device", str(inner))
    assert info.value.filename == str(Path("o2") / "replay_bag" / "replay_bag" /
                                      "replay_bag.mcap")
    with pytest.raises(rvp.InputError) as err, staged_outputs("o2") as stage:
        raise rvp.InputError(f"{stage.resolve()}/replay_bag: cannot write the bag (x)")
    assert str(err.value) == "o2/replay_bag: cannot write the bag (x)"
    with pytest.raises(rvp.InputError) as err, staged_outputs("o2") as stage:
        raise rvp.InputError(f"cannot write {stage.resolve()}/.plan.abcd1234.csv. Also "
                             f"/mnt/{stage.name}/y is not ours")
    assert str(err.value) == f"cannot write o2/plan.csv. Also /mnt/{stage.name}/y is not ours"
    assert not Path("o2").exists()


def test_run_help_lists_the_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "0 status safe" in text
    assert "1 the planner finished but the path is unsafe, or safe but over the scene's " \
        "max_curvature" in text
    assert "2 bad input" in text


# --- long paths ---------------------------------------------------------------------------
def _noisy(n: int, length: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, length, n)
    return np.column_stack((x, 5.0 + 3.0 * np.sin(x / 40.0) + rng.normal(0.0, 0.05, n)))


@pytest.mark.parametrize("seed", range(24))
def test_tree_distance_agrees_with_all_pairs(seed: int) -> None:
    # the same bits: Problem.deviation and cross_track_error switch between the two by size
    from rvp_pymunk.core import geometry

    rng = np.random.default_rng(seed)
    m = int(rng.integers(2, 600))
    n = int(rng.integers(1, 3000))
    scale = rng.choice([0.01, 1.0, 10.0], size=(m, 1))
    poly = np.cumsum(rng.normal(0.0, 1.0, (m, 2)) * scale, axis=0)
    pts = poly[rng.integers(0, m, n)] + rng.normal(0.0, float(rng.choice([0.01, 1, 30])), (n, 2))
    if seed % 3 == 1:  # on a lattice: many exact ties between segments
        poly = np.round(poly, 1)
        pts = np.round(pts, 1)
    fast = geometry._tree_distance(pts, poly)
    oracle = geometry._all_pairs_distance(pts, poly)
    np.testing.assert_array_equal(fast, oracle)


@pytest.mark.parametrize("seed", range(6))
def test_a_path_far_from_a_short_polyline_is_measured_every_segment(seed: int) -> None:
    """A diverged pass's path of 145,000 points, kilometres long, against an 11 m chord took
    60 s (a KD-tree ball around a far point holds most of a polyline densified that finely).
    Far points now try every segment and a chord is always tried segment by segment; the
    distances are the same bits, and the tree is no denser than 64 points a segment."""
    from rvp_pymunk.core import geometry

    rng = np.random.default_rng(seed)
    m = int(rng.integers(17, 300))  # more segments than FEW_SEGMENTS: the tree's branch
    poly = np.cumsum(rng.normal(0.0, 0.5, (m, 2)), axis=0)
    walk = np.cumsum(rng.normal(0.0, 3.0, (20_000, 2)), axis=0) + poly[m // 2]
    pts = np.vstack([walk, poly + rng.normal(0.0, 0.01, poly.shape), [[1e5, -3e4]]])
    np.testing.assert_array_equal(geometry._tree_distance(pts, poly),
                                  geometry._all_pairs_distance(pts, poly))
    assert geometry.dense_count(len(pts), poly) == 64 * (m - 1)
    chord = poly[[0, -1]]
    assert geometry.FEW_SEGMENTS >= 1
    np.testing.assert_array_equal(geometry.point_to_polyline_distance(pts, chord),
                                  geometry._all_pairs_distance(pts, chord))
    far = geometry.PolylineIndex(poly, geometry.dense_count(len(pts), poly))
    assert far.far > 0 and bool((np.hypot(*(pts - poly.mean(axis=0)).T) > 10 * far.far).any())


def test_path_deviation_scales_and_keeps_small_inputs_bit_identical(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from rvp_pymunk.core import geometry

    gp = _noisy(10_000, 1000.0, seed=1)
    path = _noisy(10_000, 1000.0, seed=2)
    pairs: list[int] = []
    all_pairs = geometry._all_pairs_distance

    def spy(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
        pairs.append(len(points) * (len(polyline) - 1))
        return all_pairs(points, polyline)

    monkeypatch.setattr(geometry, "_all_pairs_distance", spy)
    dev = rvp.path_deviation(path, gp)
    assert pairs == []  # 10^8 pairs: candidate segments from the KD-tree, not every pair
    tiny = geometry.point_to_polyline_distance(path[:20], gp[:50])
    assert pairs == [20 * 49]  # a small input tries every segment
    np.testing.assert_array_equal(tiny, geometry._tree_distance(path[:20], gp[:50]))
    oracle = float(np.sum(geometry._all_pairs_distance(path[::50], gp) ** 2))
    assert abs(float(np.sum(rvp.cross_track_error(path[::50], gp) ** 2)) - oracle) \
        < 1e-9
    assert dev > 0
    small = _noisy(300, 30.0)
    assert np.array_equal(geometry.point_to_polyline_distance(small, gp[:200]),
                          geometry._all_pairs_distance(small, gp[:200]))


def test_spline_of_many_points_is_fast_and_honest(monkeypatch: pytest.MonkeyPatch) -> None:
    from rvp_pymunk.core import spline
    from rvp_pymunk.core.spline import fit_resample

    pts = _noisy(10_000, 1000.0)
    searches: list[int] = []
    splprep = spline.splprep

    def spy(*args: object, **kw: object) -> object:
        if kw.get("task", 0) != -1 and kw.get("s", 0.0) != 0.0:
            searches.append(len(kw.get("u", ())))  # type: ignore[arg-type]
        return splprep(*args, **kw)

    monkeypatch.setattr(spline, "splprep", spy)
    path, kappa = fit_resample(pts, 0.2, smoothing=0.02, scale=0.4)
    # no O(N^2) knot search of FITPACK's above SMOOTHING_POINTS_LIMIT: fixed knots
    assert searches == []
    fit_resample(pts[:300], 0.2, smoothing=0.02, scale=0.4)
    assert searches == [300]  # below it, FITPACK's own smoothing spline
    assert np.array_equal(path[0], pts[0]) and np.array_equal(path[-1], pts[-1])
    assert len(path) == len(kappa)
    from rvp_pymunk.core.geometry import point_to_polyline_distance

    assert point_to_polyline_distance(path, pts).max() < 0.3  # follows the points
    assert np.all(np.isfinite(kappa))


def _long_scene(res: float) -> tuple[np.ndarray, rvp.OccupancyGrid]:
    """The issue's 1 km of 10,000 noisy points, one 1 m obstacle on it halfway."""
    gp = _noisy(10_000, 1000.0)
    w, h = int(round(1010 / res)), int(round(20 / res))
    xs, ys = -5.0 + (np.arange(w) + 0.5) * res, -5.0 + (np.arange(h) + 0.5) * res
    cy = float(np.interp(500.0, gp[:, 0], gp[:, 1]))
    v = np.zeros((h, w))
    v[np.ix_(np.abs(ys - cy) <= 0.5, np.abs(xs - 500.0) <= 0.5)] = 1.0
    return gp, rvp.OccupancyGrid(v, resolution=res, origin=(-5.0, -5.0))


@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_a_long_noisy_path_is_planned_and_tightened_locally() -> None:
    """A 1 km path of 10,000 noisy points with one obstacle on it (the issue's case; tools/
    bench_speed.py --long times it): safe, exact ends, bounded length, and the tightening,
    which settles only the stretch near the obstacle on a string this long, leaves no more
    deviation than the first safe pass."""
    from rvp_pymunk.core import tighten as tighten_mod
    from rvp_pymunk.core.problem import Problem

    gp, grid = _long_scene(0.1)
    sizes: set[int] = set()
    r = rvp.plan(gp, grid, rvp.Params(), observer=lambda f: sizes.add(len(f.positions)))
    loose = rvp.plan(gp, grid, rvp.Params(tighten=False))
    assert r.safe and r.status is rvp.Status.SAFE and loose.safe
    assert r.min_clearance >= r.params.safety_margin
    assert np.array_equal(r.path[0], gp[0]) and np.array_equal(r.path[-1], gp[-1])
    assert rvp.path_length(r.path) < 1.05 * rvp.path_length(loose.path)
    assert r.deviation <= loose.deviation
    assert r.iterations > loose.iterations  # the tightening ran
    masses = np.asarray(loose.history[0].masses)
    assert len(masses) > tighten_mod.LOCAL_MASSES
    # one stretch around the obstacle, a few hundred masses of the 4,000
    prob = Problem(gp, grid, rvp.Params())
    parts = tighten_mod.stretches(prob, masses, masses)
    assert len(parts) == 1 and parts[0][1] - parts[0][0] < 400
    i, j = parts[0]
    assert masses[i, 0] < 495.0 and masses[j, 0] > 505.0  # the obstacle inside
    # the observer sees the whole string while a stretch settles
    assert sizes == {len(masses)}


@pytest.mark.parametrize(("table", "key"), [("[environment]", "kind"),
                                            ("[[environment.shapes]]", "type")])
def test_a_non_string_kind_is_an_input_error(tmp_path: Path, table: str, key: str) -> None:
    """Found by tests/test_fuzz.py: ``kind = []`` raised TypeError (unhashable list)."""
    text = (SCENES / "one_obstacle.toml").read_text()
    lines = text.splitlines()
    start = lines.index(table)
    k = next(i for i in range(start, len(lines)) if lines[i].startswith(f"{key} ="))
    lines[k] = f"{key} = []"
    src = tmp_path / "s.toml"
    src.write_text("\n".join(lines) + "\n")
    with pytest.raises(rvp.InputError, match=rf"\.{key}: expected one of"):
        load_scene(src)


def _wall() -> rvp.OccupancyGrid:
    v = np.zeros((100, 100))
    v[:, 49:51] = 1.0
    return rvp.OccupancyGrid(v, 0.2)


@pytest.mark.parametrize("decay", [3.0, 1e3, 1e300])
def test_a_growing_force_stops_before_a_kernel_that_would_not_fit(
        decay: float, caplog: pytest.LogCaptureFixture) -> None:
    # lambda^(k-1) grows a1, a3 and the cutoff: at decay 3 the eighth iteration's kernel is
    # 2,187 times the first's (5 GB and 25 s on this wall before; 1e3 was killed for memory).
    # The loop now stops at the first iteration whose kernel would pass the bound
    wall = _wall()
    p = rvp.Params(decay=decay, rescue=False)
    prob = Problem([[2.0, 10.0], [18.0, 10.0]], wall, p)
    fits = [k for k in range(1, p.max_iters + 1) if prob.kernel_fits(k)]
    assert fits == list(range(1, len(fits) + 1)) and len(fits) < p.max_iters
    reach = prob.params.field_cutoff * decay ** (len(fits) - 1) / wall.resolution
    assert reach <= MAX_KERNEL_CELLS < reach * decay
    with caplog.at_level("INFO", logger="rvp_pymunk"):
        r = rvp.plan([[2.0, 10.0], [18.0, 10.0]], wall, p)
    assert r.iterations <= len(fits) and not r.safe
    assert f"iteration {len(fits) + 1}: the growing force would reach over" in caplog.text


def test_a_growing_force_that_stops_early_is_not_refused() -> None:
    # a review: refusing up front (as if all max_iters always ran) refused plans that end
    # safe in a few iterations; they plan again
    v = np.zeros((40, 100))
    v[18:23, 48:53] = 1.0
    grid = rvp.OccupancyGrid(v, resolution=0.2)
    path = [[1.0, 4.1], [19.0, 4.1]]
    r = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, decay=3.0))
    assert r.safe
    long = rvp.plan(path, grid, rvp.Params(safety_margin=0.3, decay=1.5, max_iters=20))
    assert long.safe


def test_smoothing_has_a_documented_bound() -> None:
    # 1e300 overflowed the spline's misfit bound (a traceback from rvp run)
    with pytest.raises(rvp.ParamsError, match="smoothing: must be <= 100"):
        rvp.Params(smoothing=1e300)
    assert rvp.Params(smoothing=100).smoothing == 100


def test_a_warm_start_longer_than_any_returnable_path_is_not_used(
        caplog: pytest.LogCaptureFixture) -> None:
    # an initial 280 km long on an 8 m problem took 83 s and 3.5 GB; no path longer than
    # max_detour (L + 2 d_c) may be returned, so the string starts from the global path
    v = np.zeros((50, 50))
    v[20:30, 20:30] = 1.0
    grid = rvp.OccupancyGrid(v, 0.2)
    path = [[1.0, 5.0], [9.0, 5.0]]
    far = [[1.0, 5.0], [1e5, 1e5], [9.0, 5.0]]
    with caplog.at_level("WARNING", logger="rvp_pymunk"):
        r = rvp.plan(path, grid, rvp.Params(), initial=far)
    assert "initial: 2.83e+05 m long" in caplog.text
    plain = rvp.plan(path, grid, rvp.Params())
    assert np.array_equal(r.path, plain.path) and r.safe
    # a warm start within the bound is still the string's start (another path here)
    near = [[1.0, 5.0], [5.0, 8.0], [9.0, 5.0]]
    warm = rvp.plan(path, grid, rvp.Params(), initial=near)
    assert warm.safe and not np.array_equal(warm.path, plain.path)


UTM = (500000.0, 5000000.0)
"""A map frame far from its origin: UTM easting and northing [m]."""


@pytest.mark.parametrize("frame", [(0.0, 0.0), UTM])
def test_a_warm_start_off_the_start_is_judged_the_same_in_any_frame(
        frame: tuple[float, float]) -> None:
    # the tolerance was 1e-6 of the largest coordinate: 3 m off was refused near the
    # origin and taken at UTM northings (its start silently moved 3 m), 5e-5 m the opposite
    x0, y0 = frame
    v = np.zeros((100, 200))
    v[45:55, 55:65] = 1.0  # a 1 m box on the global path, around (x0 + 5, y0)
    grid = rvp.OccupancyGrid(v, 0.1, (x0 - 1.0, y0 - 5.0))
    path = np.array([[x0, y0], [x0 + 10.0, y0]])
    far = [[x0, y0 + 3.0], [x0 + 5.0, y0 + 3.0], [x0 + 10.0, y0]]
    with pytest.raises(rvp.InputError, match="initial: must start and end where global_path"):
        rvp.plan(path, grid, rvp.Params(), initial=far)
    near = [[x0, y0 + 5e-5], [x0 + 5.0, y0 + 2.0], [x0 + 10.0, y0]]  # 1/2000 of a cell
    r = rvp.plan(path, grid, rvp.Params(), initial=near)
    assert r.safe and r.path[0].tolist() == [x0, y0] and r.path[-1].tolist() == [x0 + 10, y0]
    assert float(np.abs(r.path[:, 1] - y0).max()) > 1.0  # the warm start, round the box


def test_a_path_too_long_for_its_grid_to_check_is_refused_by_name() -> None:
    """A review's 1e8 m path on 1e-9 m cells reached the collision check and asked for
    153 GiB; the check's samples (res / 2 apart) are bounded up front, with a named error."""
    g = rvp.OccupancyGrid.from_points([[0.5, 1.0]], resolution=1e-7, origin=(0, 0), shape=(1, 1))
    with pytest.raises(rvp.InputError, match=r"collision-check points .* coarsen the grid"):
        rvp.plan([[0, 0], [1, 0]], g, rvp.Params(field_cutoff=1e-5))
    g = rvp.OccupancyGrid.from_points([[0.5, 1.0]], resolution=1e-6, origin=(0, 0), shape=(1, 1))
    assert rvp.plan([[0, 0], [1, 0]], g, rvp.Params(field_cutoff=1e-5)).safe  # 2e6: fine


def test_the_number_of_scenarios_is_bounded(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                            ) -> None:
    """A review's `rvp bench --n 99999999999` built its task list up front and took 24 GB
    before the kernel killed it; `--n` is now at most MAX_SCENARIOS, refused up front."""
    from rvp_pymunk.bench.scenario import MAX_SCENARIOS

    for cmd in ("bench", "dataset"):
        argv = [cmd, "--n", str(MAX_SCENARIOS + 1), "--seed", "1", "--out", str(tmp_path / cmd)]
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"--n: expected an integer <= {MAX_SCENARIOS:,}" in err[0]
        assert not (tmp_path / cmd).exists()


def _files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too), by relative path."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_atomic_files_stage_everything_before_replacing_anything(tmp_path: Path) -> None:
    from rvp_pymunk._shared.files import atomic_files

    (tmp_path / "a.txt").write_bytes(b"old a")
    (tmp_path / "b").mkdir()  # the second target is a folder: refused while staging
    with pytest.raises(IsADirectoryError):
        atomic_files([(tmp_path / "a.txt", b"new a"), (tmp_path / "b", b"new b")])
    assert _files(tmp_path) == {"a.txt": b"old a"}
    assert atomic_files([(tmp_path / "a.txt", b"new a"), (tmp_path / "c.txt", b"c")]) == [
        tmp_path / "a.txt", tmp_path / "c.txt"]
    assert _files(tmp_path) == {"a.txt": b"new a", "c.txt": b"c"}


@pytest.mark.parametrize("links", [True, False])
def test_atomic_files_put_the_first_back_when_the_second_rename_fails(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, links: bool) -> None:
    """The old first file comes back as it was, the same file (a hard link kept of it), or
    a copy where the file system has no hard links."""
    import os

    from rvp_pymunk._shared.files import atomic_files

    (tmp_path / "a.txt").write_bytes(b"old a")
    (tmp_path / "b.txt").write_bytes(b"old b")
    inode = (tmp_path / "a.txt").stat().st_ino
    real = os.replace

    def replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if os.fspath(dst).endswith("b.txt"):
            raise OSError(5, "Input/output error")
        real(src, dst)

    def no_link(*args: object, **kwargs: object) -> None:
        raise OSError(1, "Operation not permitted")

    monkeypatch.setattr(os, "replace", replace)
    if not links:
        monkeypatch.setattr(os, "link", no_link)
    with pytest.raises(OSError, match="Input/output error"):
        atomic_files([(tmp_path / "a.txt", b"new a"), (tmp_path / "b.txt", b"new b")])
    assert _files(tmp_path) == {"a.txt": b"old a", "b.txt": b"old b"}
    assert ((tmp_path / "a.txt").stat().st_ino == inode) is links
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]


def test_atomic_files_keep_an_old_file_they_cannot_put_back(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Nothing is lost: when the first file cannot be put back either, its old self is left
    in the folder beside it that kept it, and a note on the error names it."""
    import os

    from rvp_pymunk._shared.files import atomic_files

    (tmp_path / "a.txt").write_bytes(b"old a")
    real = os.replace

    def replace(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        if os.fspath(dst).endswith("b.txt") or ".old" in os.fspath(src):
            raise OSError(5, "Input/output error")
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError) as info:
        atomic_files([(tmp_path / "a.txt", b"new a"), (tmp_path / "b.txt", b"new b")])
    (kept,) = [p for p in tmp_path.rglob("a.txt") if p.parent != tmp_path]
    assert kept.read_bytes() == b"old a" and kept.parent.name.endswith(".old")
    assert info.value.__notes__ == [
        f"{tmp_path / 'a.txt'}: could not be restored (its old self is {kept}): "
        "[Errno 5] Input/output error"]
