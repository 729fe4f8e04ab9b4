"""Tests of rvp_pymunk.dataset: reproducibility, clearance, feasibility certificates, files."""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

from rvp_pymunk.dataset import (
    Scenario,
    ScenarioConfig,
    feasible,
    feasible_path,
    generate,
    load,
    save,
    scenario,
)
from rvp_pymunk.environment import OccupancyGrid
from rvp_pymunk.errors import InputError
from rvp_pymunk.metrics import collision, max_curvature
from rvp_pymunk.shapes import Box, Circle, add_shapes, rasterize

SMALL = ScenarioConfig(map_size=(10.0, 10.0), clutter=(3, 10), path_length=(4.0, 10.0))


def _same(a: Scenario, b: Scenario) -> None:
    assert a.grid.values.tobytes() == b.grid.values.tobytes()
    assert a.global_path.tobytes() == b.global_path.tobytes()
    assert a.grid.resolution == b.grid.resolution
    assert a.grid.origin.tobytes() == b.grid.origin.tobytes()
    for f in ("id", "seed", "safety_margin", "feasible", "n_objects", "curvature",
              "collision_fraction", "path_collides", "family", "config"):
        assert getattr(a, f) == getattr(b, f), f


@pytest.fixture(scope="module")
def default_batch() -> list[Scenario]:
    return generate(20, seed=7)


# -- reproducibility ----------------------------------------------------------------------
def test_scenario_alone_equals_scenario_in_a_batch_and_repeats() -> None:
    batch = generate(6, seed=3, config=SMALL)
    for i in (5, 0, 3):  # any order
        _same(scenario(i, seed=3, config=SMALL), batch[i])
    again = generate(6, seed=3, config=SMALL)
    for a, b in zip(batch, again, strict=True):
        _same(a, b)


def test_different_seeds_and_indices_differ() -> None:
    a = scenario(0, seed=1, config=SMALL)
    b = scenario(0, seed=2, config=SMALL)
    c = scenario(1, seed=1, config=SMALL)
    for other in (b, c):
        assert not np.array_equal(a.global_path, other.global_path) or not np.array_equal(
            a.grid.values, other.grid.values
        )


def test_default_config_geometry_and_margin(default_batch: list[Scenario]) -> None:
    s = default_batch[0]
    assert s.grid.shape == (100, 100) and s.grid.resolution == 0.2
    assert s.safety_margin == 0.3 == ScenarioConfig().d_c
    assert s.global_path.dtype == np.float64 and s.global_path.shape[1] == 2
    assert not s.global_path.flags.writeable
    xmin, xmax, ymin, ymax = s.grid.extent
    for t in default_batch:
        p = t.global_path
        assert p[:, 0].min() >= xmin and p[:, 0].max() <= xmax
        assert p[:, 1].min() >= ymin and p[:, 1].max() <= ymax


def test_start_and_goal_keep_the_margin(default_batch: list[Scenario]) -> None:
    for s in default_batch + generate(10, seed=1, config=SMALL):
        assert s.grid.clearance(s.global_path[[0, -1]]).min() >= s.safety_margin


def test_difficulty_fields_are_consistent(default_batch: list[Scenario]) -> None:
    for s in default_batch:
        assert s.path_collides == collision(s.global_path, s.grid, s.safety_margin).collides
        assert 0.0 <= s.collision_fraction <= 1.0
        if s.collision_fraction > 0:
            assert s.path_collides
        assert 0 <= s.n_objects <= ScenarioConfig().clutter[1] + 1
        assert s.family in ("arc", "sine", "waypoints")
    assert any(s.path_collides for s in default_batch)
    assert any(s.n_objects > 0 for s in default_batch)
    # soft bushes: some weights strictly between 0.3 and 1
    w = np.concatenate([s.grid.weights for s in default_batch])
    assert w.min() > 0.3 and w.max() == 1.0 and np.any(w < 1.0)


def test_curvature_knob_bends_the_path() -> None:
    straight = ScenarioConfig(map_size=(10.0, 10.0), clutter=(0, 0), curvature=(0.0, 0.0),
                              path_length=(4.0, 8.0))
    curved = ScenarioConfig(map_size=(10.0, 10.0), clutter=(0, 0), curvature=(1.0, 1.0),
                            path_length=(4.0, 8.0))
    for i in range(5):
        s = scenario(i, config=straight)
        assert max_curvature(s.global_path) < 1e-6
        assert s.curvature == 0.0
    assert np.median([max_curvature(scenario(i, config=curved).global_path)
                      for i in range(5)]) > 0.5


def test_empty_site_is_feasible_and_clear() -> None:
    cfg = ScenarioConfig(map_size=(8.0, 8.0), clutter=(0, 0), wall_probability=0.0)
    s = scenario(0, config=cfg)
    assert s.n_objects == 0 and not s.grid.values.any()
    assert s.feasible and not s.path_collides and s.collision_fraction == 0.0


@pytest.mark.parametrize("res", [0.05, 0.5])
def test_resolution_extremes(res: float) -> None:
    cfg = ScenarioConfig(map_size=(6.0, 6.0), resolution=res, clutter=(2, 4),
                         path_length=(3.0, 5.0))
    s = scenario(2, seed=4, config=cfg)
    assert s.grid.resolution == res
    assert s.safety_margin == max(0.3, 1.5 * res) or math.isclose(s.safety_margin, 1.5 * res)
    assert s.grid.clearance(s.global_path[[0, -1]]).min() >= s.safety_margin


# -- feasibility --------------------------------------------------------------------------
def test_certified_path_keeps_the_margin_and_joins_start_to_goal(
    default_batch: list[Scenario],
) -> None:
    dense = ScenarioConfig(map_size=(10.0, 10.0), clutter=(25, 40), path_length=(6.0, 10.0))
    cases = default_batch[:10] + generate(8, seed=2, config=dense)
    n_routed = 0
    for s in cases:
        p = feasible_path(s.grid, s.start, s.goal, s.safety_margin)
        assert (p is not None) == s.feasible == feasible(s.grid, s.start, s.goal,
                                                         s.safety_margin)
        if p is None:
            continue
        assert p.dtype == np.float64 and p.ndim == 2 and p.shape[1] == 2
        assert np.array_equal(p[0], s.start) and np.array_equal(p[-1], s.goal)
        assert s.grid.polyline_clearance(p) >= s.safety_margin
        n_routed += len(p) > 2
    assert n_routed >= 3  # the check exercised routes through the grid, not only chords


def test_a_wall_across_the_whole_map_makes_a_scenario_infeasible() -> None:
    for i in range(30):
        s = scenario(i, seed=11, config=SMALL)
        chord = s.goal - s.start
        if np.hypot(*chord) > 3.0 and s.feasible:
            break
    else:
        pytest.fail("no scenario with a long chord")
    mid = 0.5 * (s.start + s.goal)
    angle = math.atan2(chord[1], chord[0]) + math.pi / 2  # the perpendicular bisector
    wall = Box((float(mid[0]), float(mid[1])), (40.0, 0.4), angle=angle)
    grid = add_shapes(s.grid, [wall])
    assert grid.clearance(np.vstack((s.start, s.goal))).min() >= s.safety_margin
    assert not feasible(grid, s.start, s.goal, s.safety_margin)
    assert feasible_path(grid, s.start, s.goal, s.safety_margin) is None


def test_gap_wider_than_the_bound_is_feasible_narrower_is_not() -> None:
    res, d_c = 0.1, 0.3
    bound = d_c + res * math.sqrt(2) / 2
    for gap, expected in ((2 * bound + 4 * res, True), (2 * d_c - 0.1, False)):
        # a wall at x = 5 with a gap of width `gap` (between obstacle cell centres)
        lo, hi = 5.0 - gap / 2, 5.0 + gap / 2
        g = rasterize([Box((5.0, lo / 2), (0.3, lo)), Box((5.0, (10 + hi) / 2), (0.3, 10 - hi))],
                      shape=(100, 100), resolution=res)
        assert feasible(g, (2.0, 5.0), (8.0, 5.0), d_c) is expected


def test_endpoint_inside_the_margin_is_infeasible() -> None:
    g = rasterize([Circle((2.0, 2.0), 0.3)], shape=(40, 40), resolution=0.1)
    assert not feasible(g, (2.0, 2.5), (3.5, 3.5), 0.3)
    assert feasible(g, (2.0, 2.8), (3.5, 3.5), 0.3)


def test_feasible_rejects_bad_input() -> None:
    g = OccupancyGrid(np.zeros((5, 5)), resolution=0.1)
    with pytest.raises(InputError, match="start"):
        feasible(g, (float("nan"), 0.0), (0.1, 0.1), 0.3)


# -- configuration ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"resolution": 0.01}, "resolution"),
        ({"resolution": 0.6}, "resolution"),
        ({"clutter": (5, 2)}, "clutter"),
        ({"clutter": (1.5, 2)}, "clutter"),
        ({"curvature": (0.0, 1.5)}, "curvature"),
        ({"map_size": (2.0, 10.0)}, "map_size"),
        ({"safety_margin": -0.1}, "safety_margin"),
        ({"on_path_fraction": 1.2}, "on_path_fraction"),
        ({"sample_spacing": (0.0, 1.0)}, "sample_spacing"),
        # huge: a typo would draw a billion objects, or a 3.2 GB grid, in every task
        ({"clutter": (5, 1_000_000_000)}, "clutter"),
        ({"map_size": (1000.0, 1000.0), "resolution": 0.05}, "cells"),
    ],
)
def test_bad_config_raises(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(InputError, match=message):
        ScenarioConfig(**kwargs)  # type: ignore[arg-type]


def test_config_json_round_trip() -> None:
    cfg = ScenarioConfig(map_size=(12.0, 9.0), resolution=0.1, safety_margin=0.4)
    back = ScenarioConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back == cfg


def test_config_from_dict_rejects_unknown_fields() -> None:
    with pytest.raises(InputError, match="unknown"):
        ScenarioConfig.from_dict({"resolution": 0.2, "colour": "red"})


# -- files --------------------------------------------------------------------------------
def test_save_load_round_trip(tmp_path: Path) -> None:
    batch = generate(3, seed=5, config=SMALL)
    index = save(batch, tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["index.json", "scenario_000000.npz", "scenario_000001.npz",
                     "scenario_000002.npz"]
    meta = json.loads(index.read_text())
    assert [e["id"] for e in meta["scenarios"]] == [0, 1, 2]
    back = load(tmp_path)
    assert isinstance(back, list)
    for a, b in zip(batch, back, strict=True):
        _same(a, b)
    one = load(tmp_path / "scenario_000001.npz")
    assert isinstance(one, Scenario)
    _same(one, batch[1])
    # saving more merges the index
    save([scenario(7, seed=5, config=SMALL)], tmp_path)
    assert [s.id for s in load(tmp_path)] == [0, 1, 2, 7]  # type: ignore[union-attr]


def test_loaded_scenario_regenerates_from_its_seed(tmp_path: Path) -> None:
    save([scenario(4, seed=9, config=SMALL)], tmp_path)
    s = load(tmp_path / "scenario_000004.npz")
    assert isinstance(s, Scenario)
    _same(s, scenario(s.id, s.seed, s.config))


def test_corrupted_npz_raises_naming_the_file(tmp_path: Path) -> None:
    save([scenario(0, config=SMALL)], tmp_path)
    f = tmp_path / "scenario_000000.npz"
    f.write_bytes(f.read_bytes()[: len(f.read_bytes()) // 2])
    with pytest.raises(InputError, match=r"scenario_000000\.npz"):
        load(f)


def test_garbage_file_raises_naming_the_file(tmp_path: Path) -> None:
    f = tmp_path / "scenario_000001.npz"
    f.write_bytes(b"not a zip at all")
    with pytest.raises(InputError, match=r"scenario_000001\.npz"):
        load(f)


def test_npz_with_a_missing_key_raises(tmp_path: Path) -> None:
    save([scenario(0, config=SMALL)], tmp_path)
    f = tmp_path / "scenario_000000.npz"
    with np.load(f) as data:
        arrays = {k: data[k] for k in data.files if k != "global_path"}
    bad = tmp_path / "scenario_000099.npz"
    np.savez_compressed(bad, **arrays)
    with pytest.raises(InputError, match=r"scenario_000099\.npz.*global_path"):
        load(bad)


def test_npz_with_nan_values_raises(tmp_path: Path) -> None:
    save([scenario(0, config=SMALL)], tmp_path)
    f = tmp_path / "scenario_000000.npz"
    with np.load(f) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["values"] = arrays["values"].copy()
    arrays["values"][0, 0] = np.nan
    np.savez_compressed(f, **arrays)
    with pytest.raises(InputError, match=r"scenario_000000\.npz"):
        load(f)


def test_npz_with_a_bad_config_raises(tmp_path: Path) -> None:
    save([scenario(0, config=SMALL)], tmp_path)
    f = tmp_path / "scenario_000000.npz"
    with zipfile.ZipFile(f) as z:
        assert "config.npy" in z.namelist()
    with np.load(f) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["config"] = np.array('{"resolution": "fine"}')
    np.savez_compressed(f, **arrays)
    with pytest.raises(InputError, match=r"scenario_000000\.npz"):
        load(f)


def test_corrupted_index_raises_naming_it(tmp_path: Path) -> None:
    save([scenario(0, config=SMALL)], tmp_path)
    (tmp_path / "index.json").write_text("{ nope")
    with pytest.raises(InputError, match=r"index\.json"):
        load(tmp_path)


def test_missing_path_raises(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load(tmp_path / "nothing.npz")


def test_no_temporary_files_left_behind(tmp_path: Path) -> None:
    save(generate(2, config=SMALL), tmp_path)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_bad_index_arguments_raise() -> None:
    with pytest.raises(InputError, match="index"):
        scenario(-1)


def test_paper_like_family_has_trees_and_bushes_only() -> None:
    """``kinds=('tree', 'bush')``: the paper's obstacle kinds; weights of bushes are soft."""
    from rvp_pymunk.bench import dataset as ds

    cfg = ScenarioConfig(kinds=("bush", "tree"))
    assert cfg.kinds == ("tree", "bush")  # canonical order
    assert ScenarioConfig.from_dict(cfg.to_dict()) == cfg
    drawn: list[str] = []
    real = ds._object

    def spy(rng: object, kind: str, pos: object, heading: float) -> object:
        drawn.append(kind)
        return real(rng, kind, pos, heading)  # type: ignore[arg-type]

    ds._object = spy  # type: ignore[assignment]
    try:
        for i in range(15):
            ds.scenario(i, 5, cfg)
    finally:
        ds._object = real
    assert drawn and set(drawn) <= {"tree", "bush"} and {"tree", "bush"} <= set(drawn)


@pytest.mark.parametrize("bad", [(), ("tree", "boulder"), "rock,,", 3])
def test_kinds_must_be_known(bad: object) -> None:
    with pytest.raises(InputError, match="kinds"):
        ScenarioConfig(kinds=bad)  # type: ignore[arg-type]


def test_cli_dataset_refuses_a_folder_of_another_seed_or_config(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A review: seed 9, then seed 10, then another resolution into one folder mixed them."""
    from rvp_pymunk import cli

    small = ["--map-size", "6", "6", "--clutter", "0", "2"]
    out = tmp_path / "ds"
    assert cli.main(["dataset", "--n", "3", "--seed", "9", *small, "--out", str(out)]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert cli.main(["dataset", "--n", "2", "--seed", "10", *small, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out}:" in err and "seed 9, not 10" in err
    assert cli.main(["dataset", "--n", "2", "--seed", "9", *small, "--resolution", "0.5",
                     "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out}:" in err and "differs in resolution" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # nothing written
    back = load(out)
    assert isinstance(back, list) and {(s.seed, s.grid.resolution) for s in back} == {(9, 0.2)}
    # the same seed and configuration may rewrite or add ids
    assert cli.main(["dataset", "--n", "2", "--seed", "9", *small, "--out", str(out)]) == 0
    assert "2 scenarios (seed 9)" in capsys.readouterr().out
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert cli.main(["dataset", "--n", "4", "--seed", "9", *small, "--out", str(out)]) == 0
    assert [s.id for s in load(out)] == [0, 1, 2, 3]  # type: ignore[union-attr]


def test_cli_dataset_refuses_a_stray_scenario_file_of_another_seed(tmp_path: Path) -> None:
    """A file the index does not list still counts: it is in the folder."""
    from rvp_pymunk import cli

    cfg = ScenarioConfig(map_size=(6.0, 6.0), clutter=(0, 2))
    save([scenario(5, seed=1, config=cfg)], tmp_path)
    (tmp_path / "index.json").unlink()
    argv = ["dataset", "--n", "1", "--seed", "2", "--map-size", "6", "6", "--clutter", "0", "2",
            "--out", str(tmp_path)]
    assert cli.main(argv) == 2
    assert not (tmp_path / "index.json").exists()
