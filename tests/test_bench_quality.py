"""The bench's path-quality fields and summaries (msd ratios, curvature), its seed rule and
its ways out of a mistyped run (a smaller ``n``, ``--restart``, summaries on every end)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rvp_pymunk import bench, cli
from rvp_pymunk._shared.validate import SEED_MAX, seed
from rvp_pymunk.bench.quality import curvature_p95, curvatures
from rvp_pymunk.core.metrics import max_curvature
from rvp_pymunk.dataset import Scenario, ScenarioConfig, scenario
from rvp_pymunk.errors import InputError

SMALL = ScenarioConfig(map_size=(10.0, 10.0), clutter=(1, 4), path_length=(4.0, 8.0))
QUICK = ["global_path", "lattice"]


def lines(d: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in (d / "results.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def run4(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """n=4 of seed 3, global path and lattice, in-process."""
    d = tmp_path_factory.mktemp("quality")
    bench.run_bench(d, n=4, seed=3, planners=QUICK, config=SMALL, report=False)
    return d


def copy_run(src: Path, dst: Path) -> Path:
    dst.mkdir(parents=True, exist_ok=True)
    for name in ("run.json", "results.jsonl"):
        (dst / name).write_bytes((src / name).read_bytes())
    return dst


# -- the quality fields ---------------------------------------------------------------------
def test_curvatures_agree_with_max_curvature() -> None:
    rng = np.random.default_rng(0)
    path = np.cumsum(rng.normal(size=(40, 2)), axis=0)
    k = curvatures(path)
    assert len(k) == 38 and k.max() == pytest.approx(max_curvature(path))
    assert curvature_p95(path) == pytest.approx(np.percentile(k, 95))
    assert curvature_p95(path) < k.max()


def test_records_hold_msd_and_curvature_p95(run4: Path) -> None:
    for r in lines(run4):
        s = scenario(r["id"], 3, SMALL)
        assert r["msd"] is not None and r["msd"] >= 0 and r["curvature_p95"] is not None
        assert r["curvature_p95"] <= r["max_curvature"] + 1e-12
        if r["planner"] == "global_path":  # the global path deviates by nothing
            assert r["msd"] == pytest.approx(0.0, abs=1e-12)
            assert r["max_curvature"] == pytest.approx(max_curvature(s.global_path))


def _fake(d: Path, recs: list[dict[str, Any]], n: int = 10) -> None:
    run = bench.records.run_args(n, 1, sorted({r["planner"] for r in recs}), SMALL)
    (d / "run.json").write_text(json.dumps(run))
    (d / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))


def _rec(i: int, planner: str, msd: float | None, **kw: Any) -> dict[str, Any]:
    r = {"id": i, "seed": 1, "planner": planner, "status": "safe", "safe": True,
         "verified": True, "false_safe": False, "path_collides": True, "feasible": True,
         "error": None, "max_curvature": float(i), "time_s": 0.01}
    if msd is not None:
        r["msd"] = msd
    r.update(kw)
    return r


def test_deviation_ratios_are_per_scenario_over_lattice(tmp_path: Path) -> None:
    recs = [
        _rec(0, "lattice", 1.0), _rec(0, "rvp", 2.0),
        _rec(1, "lattice", 2.0), _rec(1, "rvp", 8.0),
        _rec(2, "lattice", 1.0), _rec(2, "rvp", 100.0, path_collides=False),  # not colliding
        _rec(3, "lattice", 1.0, verified=False), _rec(3, "rvp", 100.0),  # lattice unverified
        _rec(4, "lattice", 0.0), _rec(4, "rvp", 1.0),  # zero reference: skipped, counted
        _rec(5, "lattice", 1.0), _rec(5, "rvp", 50.0, verified=False),  # rvp unverified
        _rec(6, "lattice", 1.0), _rec(6, "rvp", None),  # an old record without msd
    ]
    _fake(tmp_path, recs)
    s = bench.summarize(tmp_path)["planners"]
    assert s["rvp"]["n_deviation_ratio"] == 2
    assert s["rvp"]["median_deviation_ratio"] == pytest.approx(3.0)
    assert s["rvp"]["p90_deviation_ratio"] == pytest.approx(np.percentile([2.0, 4.0], 90))
    assert s["rvp"]["n_deviation_ratio_zero_reference"] == 1
    assert s["lattice"]["median_deviation_ratio"] == 1.0
    assert s["rvp"]["median_max_curvature"] == pytest.approx(3.0)  # ids 0..6
    assert s["rvp"]["p95_max_curvature"] == pytest.approx(np.percentile(range(7), 95))


def test_without_lattice_the_ratios_are_null_with_a_note(run4: Path, tmp_path: Path) -> None:
    d = copy_run(run4, tmp_path / "r")
    kept = [r for r in lines(d) if r["planner"] != "lattice"]
    for r in kept:
        del r["msd"], r["curvature_p95"]  # an old file, before those fields
    (d / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in kept))
    summary = bench.summarize(d)
    gp = summary["planners"]["global_path"]
    assert summary["deviation_reference"] is None
    assert gp["median_deviation_ratio"] is None and gp["p90_deviation_ratio"] is None
    assert gp["median_max_curvature"] is not None
    bench.write_report(d)
    assert "not among this run's planners" in (d / "report.md").read_text()


def test_report_table_shows_ratios_and_curvature(run4: Path, tmp_path: Path) -> None:
    d = copy_run(run4, tmp_path / "r")
    bench.write_report(d)
    text = (d / "report.md").read_text()
    assert "msd / lattice median" in text and "max curvature p95 [1/m]" in text


# -- duplicates -----------------------------------------------------------------------------
def test_a_duplicated_line_counts_once(run4: Path, tmp_path: Path) -> None:
    d = copy_run(run4, tmp_path / "r")
    raw = (d / "results.jsonl").read_text().splitlines(keepends=True)
    first = json.loads(raw[0])
    changed = dict(first, verified=not first["verified"], time_s=99.0)  # a different duplicate
    (d / "results.jsonl").write_text("".join(raw) + json.dumps(changed) + "\n")
    ref = bench.summarize(run4, write=False)
    got = bench.summarize(d)
    assert got["records"] == ref["records"] == len(raw)
    assert got["planners"] == ref["planners"]  # the first one is the one that counts


# -- seeds ----------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [-1, SEED_MAX + 1, 2**64, True, 1.0, "3"])
def test_one_seed_rule(bad: Any) -> None:
    with pytest.raises(InputError, match=r"\[0, 2\*\*63 - 1\]"):
        seed(bad)
    with pytest.raises(InputError, match=r"\[0, 2\*\*63 - 1\]"):
        scenario(0, bad, SMALL)
    with pytest.raises(InputError, match=r"\[0, 2\*\*63 - 1\]"):
        bench.run_bench(Path("never-created"), n=1, seed=bad)
    assert seed(SEED_MAX) == SEED_MAX
    assert not Path("never-created").exists()


@pytest.mark.parametrize("command", ["dataset", "bench"])
def test_cli_refuses_a_seed_beyond_int64_before_creating_the_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    out = tmp_path / "out"
    argv = [command, "--n", "1", "--seed", str(2**63), "--out", str(out)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "2**63 - 1" in err
    assert not out.exists()


def test_params_seed_bound() -> None:
    from rvp_pymunk import Params

    assert Params(seed=SEED_MAX).seed == SEED_MAX
    with pytest.raises(ValueError):
        Params(seed=SEED_MAX + 1)


# -- kinds ----------------------------------------------------------------------------------
def test_kinds_reach_run_json_and_are_kept_on_resume(tmp_path: Path) -> None:
    argv = ["bench", "--n", "2", "--seed", "3", "--planners", "global_path", "--map-size", "10",
            "10", "--clutter", "1", "4", "--kinds", "tree,bush", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["config"]["kinds"] == ["tree", "bush"]
    assert cli.main([*argv[:-4], "--out", str(tmp_path)]) == 2  # default kinds: refused
    assert cli.main([*argv[:2], "3", *argv[3:]]) == 0  # same kinds, larger n: resumed
    assert json.loads((tmp_path / "run.json").read_text())["config"]["kinds"] == ["tree", "bush"]


# -- a mistyped n ---------------------------------------------------------------------------
def test_a_smaller_n_keeps_the_records_and_summarises_ids_below_it(run4: Path,
                                                                  tmp_path: Path) -> None:
    d = copy_run(run4, tmp_path / "r")
    before = (d / "results.jsonl").read_bytes()
    summary = bench.run_bench(d, n=2, seed=3, planners=QUICK, config=SMALL, report=False)
    assert (d / "results.jsonl").read_bytes() == before  # kept, nothing computed
    assert summary["n_scenarios"] == 2 and summary["records"] == 4
    assert json.loads((d / "summary.json").read_text())["records"] == 4
    assert json.loads((d / "run.json").read_text())["n"] == 2
    again = bench.run_bench(d, n=4, seed=3, planners=QUICK, config=SMALL, report=False)
    assert again["records"] == 8 and (d / "results.jsonl").read_bytes() == before


@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_restart_moves_the_old_run_aside(run4: Path, tmp_path: Path) -> None:
    d = copy_run(run4, tmp_path / "r")
    (d / "summary.json").write_text("{}")
    old = (d / "results.jsonl").read_bytes()
    argv = ["bench", "--n", "1", "--seed", "4", "--planners", "global_path", "--map-size",
            "10", "10", "--clutter", "1", "4", "--out", str(d)]
    assert cli.main(argv) == 2  # another seed: refused without --restart
    assert cli.main([*argv, "--restart"]) == 0
    assert (d / "previous-1" / "results.jsonl").read_bytes() == old
    assert (d / "previous-1" / "summary.json").read_text() == "{}"
    assert [(r["id"], r["seed"]) for r in lines(d)] == [(0, 4)]
    assert json.loads((d / "summary.json").read_text())["seeds"] == [4]
    assert cli.main([*argv, "--restart"]) == 0
    assert (d / "previous-2" / "run.json").exists()


def _boom(s: Scenario) -> Any:
    if s.id == 2:
        raise KeyboardInterrupt  # as Ctrl-C would, inside the in-process loop
    return bench.PLANNERS["global_path"](s)


def test_summary_is_rewritten_when_a_run_is_interrupted(
    run4: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    d = tmp_path / "r"
    d.mkdir()
    (d / "summary.json").write_text('{"stale": true}')
    monkeypatch.setitem(bench.PLANNERS, "boom", _boom)
    with pytest.raises(KeyboardInterrupt):
        bench.run_bench(d, n=4, seed=3, planners=["boom"], config=SMALL, report=True)
    summary = json.loads((d / "summary.json").read_text())
    assert summary["records"] == 2 and summary["planners"]["boom"]["n"] == 2
    assert (d / "report.md").exists()


def test_curvature_ignores_points_within_rounding_of_each_other() -> None:
    """A review's report gave an elastic band's curvature p95 as 5.31e+15 1/m: its
    polyline had runs of points 4.4e-16 m apart, whose heading is noise."""
    from rvp_pymunk.bench.quality import curvature_p95, curvatures

    line = np.column_stack([np.linspace(0.0, 10.0, 41), np.zeros(41)])
    noisy = np.insert(line, 20, line[20] + [4.4e-16, -4.4e-16], axis=0)
    assert curvatures(line).max() == 0.0 and curvatures(noisy).max() < 1e-9
    assert curvature_p95(noisy) < 1e-9
    bend = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert curvatures(bend).tolist() == pytest.approx([np.pi / 2])


def test_the_bench_quality_tool_checks_exactly() -> None:
    """tools/bench_quality.py, whose figures the README quotes, had its own sampled check:
    a segment passing a cell centre closer than the margin between two samples passed."""
    import importlib.util

    from rvp_pymunk.core.environment import OccupancyGrid

    spec = importlib.util.spec_from_file_location(
        "bench_quality", Path(__file__).resolve().parents[1] / "tools" / "bench_quality.py")
    assert spec is not None and spec.loader is not None
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    v = np.zeros((3, 3))
    v[1, 1] = 1.0  # one obstacle cell, centre (1.5, 1.5)
    grid = OccupancyGrid(v, resolution=1.0)
    path = np.array([[0.05, 1.6], [3.0, 1.6]])  # 0.1 m from the centre, between samples
    assert not tool.verified(path, grid, 0.102)
    assert tool.verified(path, grid, 0.1)
