"""The benchmark: records, the independent verifier, resume, failures, parallel runs, CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import box_grid, dense_clearance

from rvp_pymunk import bench, cli
from rvp_pymunk.baselines import BaselineResult
from rvp_pymunk.dataset import Scenario, ScenarioConfig, load, scenario
from rvp_pymunk.errors import InputError

SMALL = ScenarioConfig(map_size=(10.0, 10.0), clutter=(1, 4), path_length=(4.0, 8.0))
FAST = ["rvp", "global_path"]


def records(d: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (d / "results.jsonl").read_text().splitlines()]


def keyed(recs: list[dict[str, Any]]) -> dict[tuple[int, str], dict[str, Any]]:
    """Records by (id, planner), wall time removed (the only field that may differ)."""
    return {(r["id"], r["planner"]): {k: v for k, v in r.items() if k != "time_s"} for r in recs}


@pytest.fixture(scope="module")
def base_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """n=6, rvp and global path, in-process: the reference for the other tests."""
    d = tmp_path_factory.mktemp("base")
    bench.run_bench(d, n=6, seed=3, planners=FAST, config=SMALL, report=False)
    return d


# -- the verifier -------------------------------------------------------------------------
def test_verify_agrees_with_brute_force() -> None:
    grid = box_grid((50, 50), 0.2, [(4.0, 6.0, 4.0, 6.0)])
    rng = np.random.default_rng(0)
    for _ in range(20):
        path = rng.uniform(0.0, 10.0, size=(4, 2))
        ok, clr = bench.verify(path, grid, 0.5)
        truth = dense_clearance(path, grid, 0.02)  # sampled, brute force: never below
        assert truth - 0.011 <= clr <= truth + 1e-12  # sampling misses <= res/20
        assert clr == pytest.approx(grid.polyline_clearance(path), abs=1e-12)  # exact
        assert ok == (clr >= 0.5 - 1e-9)


def test_verify_catches_a_collision_between_vertices() -> None:
    grid = box_grid((50, 50), 0.2, [(4.8, 5.2, 4.8, 5.2)])
    # vertices far from the box, the segment straight through it
    ok, clr = bench.verify(np.array([[1.0, 5.0], [9.0, 5.0]]), grid, 0.3)
    assert not ok
    assert clr < 0.11


def test_verify_is_exact_between_samples() -> None:
    """A segment that passes a cell centre closer than the margin, the closest point falling
    between two of the densified samples, is not verified (the sampled check said yes)."""
    from rvp_pymunk.core.environment import OccupancyGrid

    v = np.zeros((3, 3))
    v[1, 1] = 1.0  # one obstacle cell, centre (1.5, 1.5)
    grid = OccupancyGrid(v, resolution=1.0)
    path = np.array([[0.05, 1.6], [3.0, 1.6]])  # 0.1 m from the centre; samples every 0.098 m
    ok, clr = bench.verify(path, grid, 0.102)
    assert clr == pytest.approx(0.1, abs=1e-12)
    assert not ok


def test_verify_empty_grid() -> None:
    grid = box_grid((10, 10), 0.2, [])
    assert bench.verify(np.array([[0.0, 0.0], [1.0, 1.0]]), grid, 0.3) == (True, float("inf"))


# -- records ------------------------------------------------------------------------------
def test_records_have_every_field(base_run: Path) -> None:
    recs = records(base_run)
    assert len(recs) == 12
    for r in recs:
        assert set(r) == set(bench.RECORD_FIELDS)
        assert r["seed"] == 3 and r["error"] is None
        assert isinstance(r["verified"], bool) and isinstance(r["safe"], bool)
        assert r["false_safe"] == (r["safe"] and not r["verified"])
        assert r["endpoints_ok"] is True and isinstance(r["in_grid"], bool)
        assert r["time_s"] > 0 and r["length_ratio"] > 0 and r["mse_cross_track"] >= 0
        s = scenario(r["id"], 3, SMALL)
        assert r["feasible"] == s.feasible and r["n_objects"] == s.n_objects
        assert r["path_collides"] == s.path_collides
        assert r["safety_margin"] == s.safety_margin
        if r["planner"] == "global_path":
            # the input path itself: zero deviation, verdict = the generator's collision flag
            assert r["deviation"] == 0.0 and r["length_ratio"] == pytest.approx(1.0)
            assert r["verified"] == (not s.path_collides)
            assert r["in_grid"] is True  # the generator keeps it inside the map
        if r["clearance_dense"] is not None:
            assert r["verified"] == (r["clearance_dense"] >= r["safety_margin"] - 1e-9)
            assert r["clearance_dense"] == pytest.approx(r["clearance_exact"], abs=1e-12)
    # some global paths of these scenarios collide: the check is not vacuous
    assert any(r["planner"] == "global_path" and not r["verified"] for r in recs)


def test_summary_agrees_with_jsonl(base_run: Path) -> None:
    summary = bench.summarize(base_run)
    assert json.loads((base_run / "summary.json").read_text()) == summary
    recs = records(base_run)
    ids = {r["id"] for r in recs}
    assert summary["n_scenarios"] == len(ids) == 6
    feas_ids = {r["id"] for r in recs if r["feasible"]}
    assert summary["feasible"] == len(feas_ids)
    for name in FAST:
        rs = [r for r in recs if r["planner"] == name]
        s = summary["planners"][name]
        assert s["n"] == len(rs) == 6
        assert s["success_rate"] == pytest.approx(sum(r["verified"] for r in rs) / len(rs))
        feas = [r for r in rs if r["feasible"]]
        assert s["feasible_success_rate"] == pytest.approx(
            sum(r["verified"] for r in feas) / len(feas))
        assert s["false_safe"] == sum(r["safe"] and not r["verified"] for r in rs)
        assert s["errors"] == 0
        t = [r["time_s"] for r in rs]
        assert s["median_time_s"] == pytest.approx(float(np.median(t)))
        assert s["p99_time_s"] == pytest.approx(float(np.percentile(t, 99)))
        assert s["median_deviation"] == pytest.approx(float(np.median([r["deviation"] for r in rs])))
    assert summary["planners"]["global_path"]["success_rate"] < 1.0


def test_the_summary_of_an_interrupted_run_says_it_is_incomplete(
    base_run: Path, tmp_path: Path
) -> None:
    """After Ctrl-C the summary and report are written from the records so far: they must
    say how many of run.json's tasks are missing, not pass for the finished run."""
    assert bench.summarize(base_run, write=False)["missing_tasks"] == 0
    (tmp_path / "run.json").write_bytes((base_run / "run.json").read_bytes())
    lines = (base_run / "results.jsonl").read_bytes().splitlines(keepends=True)
    (tmp_path / "results.jsonl").write_bytes(b"".join(lines[:7]))
    summary = bench.summarize(tmp_path)
    assert summary["tasks"] == 12 and summary["missing_tasks"] == 5
    text = (bench.write_report(tmp_path, plots=False)).read_text()
    assert "incomplete: 7 of 12 tasks recorded" in text


# -- resume -------------------------------------------------------------------------------
def test_resume_after_a_kill(base_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    d = tmp_path / "run"
    d.mkdir()
    for name in ("run.json", "results.jsonl"):
        (d / name).write_bytes((base_run / name).read_bytes())
    full = (d / "results.jsonl").read_bytes().splitlines(keepends=True)
    # a kill: lines 3 and 8 never written (other tasks finished first), the last one torn
    kept = [line for k, line in enumerate(full) if k not in (3, 8)]
    torn = kept[-1][: len(kept[-1]) // 2]
    survivors = kept[:-1]
    (d / "results.jsonl").write_bytes(b"".join(survivors) + torn)

    calls: list[tuple[int, str]] = []
    for name in FAST:
        fn = bench.PLANNERS[name]

        def counted(s: Scenario, fn: Any = fn, name: str = name) -> Any:
            calls.append((s.id, name))
            return fn(s)

        monkeypatch.setitem(bench.PLANNERS, name, counted)
    bench.run_bench(d, n=6, seed=3, planners=FAST, config=SMALL, report=False)

    after = (d / "results.jsonl").read_bytes()
    assert after.startswith(b"".join(survivors))  # surviving lines byte-identical, in place
    recs = records(d)
    keys = [(r["id"], r["planner"]) for r in recs]
    assert len(keys) == len(set(keys)) == 12  # no duplicates
    assert set(keys) == {(i, p) for i in range(6) for p in FAST}  # no gaps
    lost = {(json.loads(line)["id"], json.loads(line)["planner"]) for line in full} - {
        (json.loads(line)["id"], json.loads(line)["planner"]) for line in survivors}
    assert sorted(calls) == sorted(lost) and len(calls) == 3  # only the missing ones ran
    assert keyed(recs) == keyed(records(base_run))  # and they came out the same

    # run again: nothing to do, nothing written
    calls.clear()
    bench.run_bench(d, n=6, seed=3, planners=FAST, config=SMALL, report=False)
    assert calls == [] and (d / "results.jsonl").read_bytes() == after


def test_resume_may_grow_n_and_add_planners(base_run: Path, tmp_path: Path) -> None:
    d = tmp_path / "run"
    d.mkdir()
    for name in ("run.json", "results.jsonl"):
        (d / name).write_bytes((base_run / name).read_bytes())
    bench.run_bench(d, n=7, seed=3, planners=[*FAST, "potential_field"], config=SMALL,
                    report=False)
    keys = {(r["id"], r["planner"]) for r in records(d)}
    assert keys == {(i, p) for i in range(7) for p in [*FAST, "potential_field"]}
    run = json.loads((d / "run.json").read_text())
    assert run["n"] == 7 and run["planners"] == [*FAST, "potential_field"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seed", "4"], "seed"),
        (["--kinds", "tree,bush"], "kinds"),
        (["--planners", "rvp"], "must include"),
        (["--clutter", "1", "5"], "clutter"),
    ],
)
def test_resume_with_other_arguments_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    args = {"--n": ["3"], "--seed": ["3"], "--planners": ["global_path,elastic_band"],
            "--map-size": ["10", "10"], "--clutter": ["1", "4"]}
    first = [a for k, v in args.items() for a in (k, *v)]
    assert cli.main(["bench", *first, "--out", str(tmp_path)]) == 0
    before = (tmp_path / "results.jsonl").read_bytes()
    capsys.readouterr()
    args.update({argv[0]: argv[1:]})
    second = [a for k, v in args.items() for a in (k, *v)]
    assert cli.main(["bench", *second, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert (tmp_path / "results.jsonl").read_bytes() == before


def test_resume_by_another_version_is_refused(base_run: Path, tmp_path: Path) -> None:
    """Records of two versions of the planners would be summarised as one run, and
    run.json would then name only the newer version: refused, the folder left as it was."""
    for name in ("run.json", "results.jsonl"):
        (tmp_path / name).write_bytes((base_run / name).read_bytes())
    run = json.loads((tmp_path / "run.json").read_text())
    run["rvp_version"] = "0.0.1"
    (tmp_path / "run.json").write_text(json.dumps(run))
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    with pytest.raises(InputError, match=r"rvp-pymunk 0\.0\.1"):
        bench.run_bench(tmp_path, n=7, seed=3, planners=FAST, config=SMALL, report=False)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before


def test_records_without_run_json_are_refused(base_run: Path, tmp_path: Path) -> None:
    (tmp_path / "results.jsonl").write_bytes((base_run / "results.jsonl").read_bytes())
    with pytest.raises(InputError, match=r"without run\.json"):
        bench.run_bench(tmp_path, n=6, seed=3, planners=FAST, config=SMALL, report=False)


def test_a_corrupt_line_before_the_end_is_refused(base_run: Path, tmp_path: Path) -> None:
    (tmp_path / "run.json").write_bytes((base_run / "run.json").read_bytes())
    lines = (base_run / "results.jsonl").read_bytes().splitlines(keepends=True)
    (tmp_path / "results.jsonl").write_bytes(lines[0] + b"{garbage\n" + lines[1])
    with pytest.raises(InputError, match="line 2"):
        bench.run_bench(tmp_path, n=6, seed=3, planners=FAST, config=SMALL, report=False)


# -- failures -----------------------------------------------------------------------------
def _boom(s: Scenario) -> BaselineResult:
    raise RuntimeError(f"boom on {s.id}")


def _nan(s: Scenario) -> BaselineResult:
    p = np.array(s.global_path, dtype=np.float64)
    p[1] = np.nan
    return BaselineResult(p, True, "safe", 1, 1, 0.0)


def test_a_failing_planner_is_recorded_and_the_run_continues(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(bench.PLANNERS, "boom", _boom)
    monkeypatch.setitem(bench.PLANNERS, "nan", _nan)
    summary = bench.run_bench(tmp_path, n=3, seed=3, planners=["boom", "global_path", "nan"],
                              config=SMALL, report=False)
    recs = records(tmp_path)
    assert len(recs) == 9
    for r in recs:
        assert set(r) == set(bench.RECORD_FIELDS)
        if r["planner"] == "boom":
            assert r["error"] == f"RuntimeError: boom on {r['id']}"
            assert r["status"] == "error" and r["verified"] is False and r["safe"] is False
            assert r["feasible"] is not None  # difficulty fields still recorded
        elif r["planner"] == "nan":
            assert "non-finite" in r["error"] and r["verified"] is False
        else:
            assert r["error"] is None
    assert summary["planners"]["boom"]["errors"] == 3
    assert summary["planners"]["nan"]["errors"] == 3
    assert summary["planners"]["boom"]["success_rate"] == 0.0
    assert summary["planners"]["global_path"]["errors"] == 0


def _detour(s: Scenario) -> BaselineResult:
    p = np.array(s.global_path[[0, -1]], dtype=np.float64)
    return BaselineResult(np.insert(p, 1, [-5.0, -5.0], axis=0), True, "safe", 0, 0, 0.0)


def test_a_path_leaving_the_grid_is_flagged(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                            ) -> None:
    monkeypatch.setitem(bench.PLANNERS, "detour", _detour)
    summary = bench.run_bench(tmp_path, n=2, seed=3, planners=["detour", "global_path"],
                              config=SMALL, report=False)
    recs = {(r["id"], r["planner"]): r for r in records(tmp_path)}
    assert [recs[(i, "detour")]["in_grid"] for i in range(2)] == [False, False]
    assert [recs[(i, "global_path")]["in_grid"] for i in range(2)] == [True, True]
    assert recs[(0, "detour")]["endpoints_ok"] is True
    assert summary["planners"]["detour"]["left_grid"] == 2
    assert summary["planners"]["global_path"]["left_grid"] == 0


def _rounding_kink(s: Scenario) -> BaselineResult:
    """The global path with a point 1e-13 m after its second one, off to the side: a heading
    of pure rounding noise (a baseline's polylines had such runs)."""
    p = np.array(s.global_path, dtype=np.float64)
    q = np.insert(p, 2, p[1] + [0.0, 1e-13], axis=0)
    return BaselineResult(q, False, "unsafe", 0, 0, 0.0)


def test_max_curvature_leaves_out_rounding_noise_like_its_p95() -> None:
    """The record's max_curvature is the maximum of the curvatures its curvature_p95 is the
    95th percentile of (bench.quality.curvatures): a point within rounding of the one
    before it is that point, not a sharp turn (here 14 1/m on a path of 0.05 1/m)."""
    from rvp_pymunk.bench import quality

    bench.PLANNERS["_rounding_kink"] = _rounding_kink
    try:
        rec = bench.run_task(3, 0, "_rounding_kink", SMALL.to_dict())
    finally:
        del bench.PLANNERS["_rounding_kink"]
    s = scenario(0, 3, SMALL)
    k = quality.curvatures(_rounding_kink(s).path)
    assert rec["error"] is None
    assert rec["max_curvature"] == pytest.approx(float(k.max()), rel=1e-12)
    assert rec["max_curvature"] < 1.0


def _stub(s: Scenario) -> BaselineResult:
    """A 1 cm stub from the start: collision-free, and going nowhere."""
    p = np.array(s.global_path[:1], dtype=np.float64)
    return BaselineResult(np.vstack((p, p + 0.01)), True, "safe", 0, 0, 0.0)


def test_a_path_that_does_not_reach_the_goal_is_no_success(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Success is a collision-free path from the start to the goal: a verified stub that
    stops short of the goal counted as one (endpoint_failures said so, the rate did not)."""
    monkeypatch.setitem(bench.PLANNERS, "stub", _stub)
    summary = bench.run_bench(tmp_path, n=2, seed=3, planners=["stub", "lattice"],
                              config=SMALL, report=False)
    recs = [r for r in records(tmp_path) if r["planner"] == "stub"]
    assert all(r["verified"] and not r["endpoints_ok"] for r in recs)
    s = summary["planners"]["stub"]
    assert s["endpoint_failures"] == 2
    assert s["success"] == 0 and s["success_rate"] == 0.0
    assert s["feasible_success_rate"] in (0.0, None) and s["colliding_success_rate"] in (0.0, None)
    assert s["n_deviation_ratio"] == 0  # no flattering msd of a path that goes nowhere


def _die(s: Scenario) -> BaselineResult:
    if s.id == 1:
        os._exit(3)  # a crash in native code: the worker process dies
    return _nan(s)


@pytest.mark.skipif(sys.platform != "linux", reason="needs the fork start method")
def test_a_dying_worker_process_is_a_recorded_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(bench.PLANNERS, "die", _die)  # forked workers inherit the patch
    bench.run_bench(tmp_path, n=3, seed=3, planners=["global_path", "die"], config=SMALL,
                    workers=2, report=False, mp_context="fork")
    recs = {(r["id"], r["planner"]): r for r in records(tmp_path)}
    assert len(recs) == 6 and len(records(tmp_path)) == 6
    assert recs[(1, "die")]["error"] == "the worker process died"
    assert "non-finite" in recs[(0, "die")]["error"]  # the others ran normally
    assert all(recs[(i, "global_path")]["error"] is None for i in range(3))


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.slow  # 14 s: the report re-plans its gallery on the way out
def test_ctrl_c_stops_a_pool_run_between_records(tmp_path: Path) -> None:
    script = tmp_path / "run_cli.py"
    script.write_text(  # SIGINT may be ignored when the tests run in the background
        "import signal, sys\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from rvp_pymunk.cli import main\nif __name__ == '__main__':\n"
        "    sys.exit(main(sys.argv[1:]))\n"
    )
    out = tmp_path / "run"
    argv = ["bench", "--n", "100", "--seed", "3", "--planners", "rvp,global_path",
            "--map-size", "10", "10", "--clutter", "1", "4", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, str(script), *argv, "--workers", "2"],
                            stderr=subprocess.PIPE, text=True)
    results = out / "results.jsonl"
    deadline = time.monotonic() + 60
    while not (results.exists() and results.stat().st_size > 0):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in err
    lines = results.read_bytes()
    assert lines.endswith(b"\n") and 0 < lines.count(b"\n") < 200  # stopped early, whole lines
    # the interrupted run's summary is rewritten from what was recorded, not left stale
    summary = json.loads((out / "summary.json").read_text())
    assert summary["records"] == lines.count(b"\n")
    assert cli.main([*argv, "--workers", "1"]) == 0
    keys = [(r["id"], r["planner"]) for r in records(out)]
    assert len(keys) == len(set(keys)) == 200


@pytest.mark.skipif(sys.platform != "linux", reason="reads /proc")
def test_ctrl_c_while_the_workers_start_prints_no_traceback(tmp_path: Path) -> None:
    """A terminal's Ctrl-C goes to the whole process group: worker processes still
    importing (before their initializer ignores SIGINT) printed a KeyboardInterrupt
    traceback each under the parent's one line."""
    script = tmp_path / "run_cli.py"
    script.write_text(
        "import signal, sys\nsignal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "from rvp_pymunk.cli import main\nif __name__ == '__main__':\n"
        "    sys.exit(main(sys.argv[1:]))\n"
    )
    argv = ["bench", "--n", "20", "--seed", "3", "--planners", "global_path", "--map-size",
            "10", "10", "--clutter", "1", "4", "--workers", "2", "--out", str(tmp_path / "o")]
    proc = subprocess.Popen([sys.executable, str(script), *argv], stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    deadline = time.monotonic() + 60
    while not (children.exists() and children.read_text().strip()):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    time.sleep(0.2)  # the workers are importing
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err


# -- parallel and distributed -------------------------------------------------------------
@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_two_workers_give_the_same_records(base_run: Path, tmp_path: Path) -> None:
    bench.run_bench(tmp_path, n=6, seed=3, planners=FAST, config=SMALL, workers=2, report=False)
    recs = records(tmp_path)
    assert len(recs) == 12
    assert keyed(recs) == keyed(records(base_run))


def test_dask_gives_the_same_records(base_run: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        bench.run_bench(tmp_path, n=6, seed=3, planners=FAST, config=SMALL,
                        dask=cluster.scheduler_address, report=False)
    recs = records(tmp_path)
    assert len(recs) == 12
    assert keyed(recs) == keyed(records(base_run))


def test_dask_missing_exits_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # import raises ImportError
    code = cli.main(["bench", "--n", "1", "--seed", "0", "--planners", "global_path",
                     "--dask", "tcp://127.0.0.1:1", "--out", str(tmp_path)])
    assert code == 2
    assert "install rvp-pymunk[distributed]" in capsys.readouterr().err


class _FakeDask:
    """A ``distributed`` stand-in whose scheduler is lost after ``keep`` results: the
    futures submitted after that come back ``cancelled``, as distributed's do."""

    def __init__(self, keep: int, broken: str, worker_version: str | None = None) -> None:
        self.keep = keep
        fake = self
        here = {"rvp_pymunk": "1.0", "numpy": "2.0", "scipy": "1.0", "pymunk": "7.0"}
        there = {**here, "rvp_pymunk": worker_version or here["rvp_pymunk"]}

        class Future:
            def __init__(self, key: int, value: Any) -> None:
                self.key, self.value = key, value
                lost = key >= fake.keep and broken == "cancelled"
                self.status = "cancelled" if lost else "finished"

            def result(self) -> Any:
                if self.status == "cancelled":
                    raise RuntimeError(f"{self.key} cancelled for reason: "
                                       "scheduler-connection-lost.")
                if self.key >= fake.keep:  # "reset": the transfer of the result breaks
                    raise ConnectionResetError(104, "Connection reset by peer")
                return self.value

            def exception(self) -> None:
                return None

            def release(self) -> None:
                pass

        class Client:
            def __init__(self, address: str, timeout: float) -> None:
                self.count = 0

            def nthreads(self) -> dict[str, int]:
                return {"w": 1}

            def get_versions(self, packages: list[str]) -> dict[str, Any]:
                return {"client": {"packages": here}, "workers": {"w": {"packages": there}}}

            def submit(self, fn: Any, *args: Any, pure: bool) -> Future:
                self.count += 1
                return Future(self.count - 1, fn(*args))

            def close(self) -> None:
                pass

        class AsCompleted(list[Any]):
            def add(self, f: Any) -> None:
                self.append(f)

            def __iter__(self) -> Any:
                while self:
                    yield self.pop(0)

        self.Client, self.as_completed = Client, AsCompleted


@pytest.mark.parametrize("broken", ["cancelled", "reset"])
def test_a_lost_dask_scheduler_exits_2_and_keeps_the_records(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    broken: str
) -> None:
    """The scheduler dies mid-run: one line and exit 2 (it was a traceback and exit 1, or
    an empty file name and a socket's repr), the records that came back kept, the summary
    saying the run is incomplete."""
    monkeypatch.setitem(sys.modules, "distributed", _FakeDask(keep=2, broken=broken))
    code = cli.main(["bench", "--n", "3", "--seed", "0", "--planners", "global_path",
                     "--dask", "tcp://127.0.0.1:1", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("rvp: error: --dask tcp://127.0.0.1:1: the cluster was lost")
    assert "resume" in err and err.count("\n") == 1
    assert len(records(tmp_path)) == 2
    assert json.loads((tmp_path / "summary.json").read_text())["missing_tasks"] == 1


def test_a_dask_worker_of_another_version_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A worker with another rvp-pymunk (or numpy, scipy, pymunk) would mix its records
    with this machine's in one run: refused before any task, nothing left in --out."""
    monkeypatch.setitem(sys.modules, "distributed",
                        _FakeDask(keep=9, broken="cancelled", worker_version="0.0.1"))
    out = tmp_path / "o"
    code = cli.main(["bench", "--n", "2", "--seed", "0", "--planners", "global_path",
                     "--dask", "tcp://127.0.0.1:1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "rvp_pymunk 0.0.1" in err and err.count("\n") == 1
    assert not out.exists()


def _tree(d: Path) -> dict[str, bytes | None]:
    return {str(q.relative_to(d)): None if q.is_dir() else q.read_bytes() for q in d.rglob("*")}


def test_a_bench_that_fails_before_planning_leaves_no_files(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """A review: a --dask that does not answer left run.json, an empty results.jsonl and
    .lock (here: a missing Dask, which fails at the same point, before any record)."""
    monkeypatch.setitem(sys.modules, "distributed", None)
    out = tmp_path / "new" / "run"
    argv = ["bench", "--n", "1", "--seed", "0", "--planners", "global_path",
            "--dask", "tcp://127.0.0.1:1", "--out", str(out)]
    assert cli.main(argv) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # not even the folders it made
    # a folder of the user's: it stays, with their file, and nothing else
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("mine")
    assert cli.main([*argv[:-1], str(tmp_path / "mine")]) == 2
    assert _tree(tmp_path / "mine") == {"notes.txt": b"mine"}


def test_a_resumed_bench_that_fails_before_planning_leaves_the_run_as_it_was(
        base_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Resuming with an added planner rewrites run.json: a failure before the first record
    puts it back, or the next resume without that planner would be refused. With
    --restart, the run moved aside comes back."""
    d = tmp_path / "run"
    d.mkdir()
    for name in ("run.json", "results.jsonl", ".lock"):
        (d / name).write_bytes((base_run / name).read_bytes())
    before = _tree(d)
    monkeypatch.setitem(sys.modules, "distributed", None)
    for restart in (False, True):
        with pytest.raises(InputError, match="needs Dask"):
            bench.run_bench(d, n=7, seed=3, planners=[*FAST, "potential_field"], config=SMALL,
                            report=False, dask="tcp://127.0.0.1:1", restart=restart)
        assert _tree(d) == before
    monkeypatch.undo()
    bench.run_bench(d, n=6, seed=3, planners=FAST, config=SMALL, report=False)  # resumes
    assert (d / "results.jsonl").read_bytes() == before["results.jsonl"]


# -- the command line ---------------------------------------------------------------------
@pytest.mark.slow  # an end-to-end run; CI runs it with -m slow
def test_cli_bench_writes_summary_and_report(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "--n", "3", "--seed", "2", "--planners", "rvp,global_path",
            "--map-size", "10", "10", "--clutter", "1", "4", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "| rvp | 3 |" in out and "| global_path | 3 |" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["planners"]) == {"rvp", "global_path"}
    assert summary["n_scenarios"] == 3
    report = (tmp_path / "report.md").read_text()
    assert "| rvp | 3 |" in report
    for png in ("success_by_difficulty.png", "deviation.png", "time.png", "worst_rvp.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({png})" in report
    # the summary is recomputed from the jsonl alone
    (tmp_path / "summary.json").unlink()
    assert cli.main(["bench", "--report-only", "--out", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "summary.json").read_text()) == summary


@pytest.mark.parametrize(
    "argv",
    [
        ["--planners", "rvp,nope"],
        ["--workers", "0"],
        ["--workers", "100000"],  # a typo: one process per task in flight, the memory gone
        ["--n", "0"],
        ["--workers", "2", "--dask", "tcp://127.0.0.1:1"],
        ["--resolution", "5"],
    ],
)
def test_cli_bench_bad_input_exits_2(tmp_path: Path, argv: list[str],
                                     capsys: pytest.CaptureFixture[str]) -> None:
    base = {"--n": "2", "--seed": "0"}
    for k in ("--n",):
        if k in argv:
            base.pop(k)
    args = [a for kv in base.items() for a in kv]
    assert cli.main(["bench", *args, *argv, "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err.startswith("rvp: error:")
    assert not (tmp_path / "o" / "results.jsonl").exists()


@pytest.mark.parametrize("name", ["summary.json", "report.md", "results.jsonl", ".lock"])
def test_cli_bench_refuses_a_folder_in_the_way_before_planning(
    tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """A folder where an output file goes: exit 2 with one line before any task runs (the
    summary's was found only after every task had been computed)."""
    (tmp_path / name).mkdir()
    argv = ["bench", "--n", "1", "--seed", "0", "--planners", "global_path", "--out",
            str(tmp_path)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("rvp: error:") and name in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_summary_and_report_read_the_records_once(base_run: Path, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """The end of a run reads ``results.jsonl`` once for ``summary.json`` and ``report.md``
    (it was read three times: a 100,000-scenario run's file is large), and writes what
    :func:`summarize` and :func:`write_report` write."""
    import shutil

    from rvp_pymunk.bench import report as report_mod

    d = tmp_path / "run"
    shutil.copytree(base_run, d)
    want = bench.summarize(d, write=False)
    want_md = bench.write_report(d, plots=False).read_text()
    calls = []
    real = report_mod.load_records
    monkeypatch.setattr(report_mod, "load_records", lambda x: calls.append(x) or real(x))
    (d / "report.md").unlink()
    got = report_mod.summarize_and_report(d, report=False)
    assert calls == [d] and got == want
    assert json.loads((d / "summary.json").read_text()) == want
    assert not (d / "report.md").exists()  # report=False: the summary only
    monkeypatch.setattr(report_mod, "_plot_difficulty", lambda *a: (_ for _ in ()).throw(
        KeyboardInterrupt))  # no plots drawn: the text is what write_report(plots=False) gives
    with pytest.raises(KeyboardInterrupt):
        report_mod.summarize_and_report(d)
    assert len(calls) == 2 and (d / "report.md").read_text() == want_md


def test_cli_report_only_without_results_exits_2(tmp_path: Path) -> None:
    assert cli.main(["bench", "--report-only", "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize("extra", [["--n", "3"], ["--seed", "2"], ["--planners", "rvp"],
                                   ["--kinds", "tree"], ["--restart"], ["--workers", "2"],
                                   ["--seed", "0"], ["--n", "0"]])
def test_cli_report_only_refuses_run_options(base_run: Path, tmp_path: Path, extra: list[str],
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """--report-only summarises the folder as run.json says: an --n 3 (or any option of a
    run) was silently ignored, the summary over all ids passing for one over 3. Also a
    --seed 0 (a review: 0 == False, and the check took it for an option not given)."""
    for name in ("run.json", "results.jsonl"):
        (tmp_path / name).write_bytes((base_run / name).read_bytes())
    assert cli.main(["bench", "--report-only", *extra, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rvp: error: --report-only") and extra[0] in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.jsonl", "run.json"]


def test_cli_dataset_refuses_an_index_folder_before_writing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A folder named index.json: exit 2 with one line, no scenario written (they were all
    written, then the index failed, after a warning)."""
    (tmp_path / "index.json").mkdir()
    assert cli.main(["dataset", "--n", "2", "--seed", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rvp: error:") and "index.json" in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.json"]


def test_cli_dataset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["dataset", "--n", "4", "--seed", "7", "--map-size", "10", "10", "--clutter", "1", "4",
            "--resolution", "0.25", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    back = load(tmp_path)
    assert isinstance(back, list) and [s.id for s in back] == [0, 1, 2, 3]
    cfg = ScenarioConfig(map_size=(10.0, 10.0), clutter=(1, 4), resolution=0.25)
    for s in back:
        fresh = scenario(s.id, 7, cfg)
        assert np.array_equal(s.grid.values, fresh.grid.values) and s.grid.resolution == 0.25
    feas = 100 * sum(s.feasible for s in back) / 4
    coll = 100 * sum(s.path_collides for s in back) / 4
    line = capsys.readouterr().out
    assert line.startswith("4 scenarios") and f"feasible {feas:.1f} %" in line
    assert f"global path collides {coll:.1f} %" in line


def test_ctrl_c_while_the_report_draws_still_writes_report_md(
        base_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A user review: Ctrl-C after the records were done (in the plots) left no report.md."""
    import shutil

    from rvp_pymunk.bench import report as report_mod

    d = tmp_path / "run"
    shutil.copytree(base_run, d)
    (d / "report.md").unlink(missing_ok=True)
    calls: list[Path] = []
    real = report_mod._plot_ecdf

    def interrupted(*args: object, **kw: object) -> Path:
        if calls:
            raise KeyboardInterrupt
        calls.append(real(*args, **kw))  # type: ignore[arg-type]
        return calls[-1]

    monkeypatch.setattr(report_mod, "_plot_ecdf", interrupted)
    with pytest.raises(KeyboardInterrupt):
        report_mod.write_report(d)
    text = (d / "report.md").read_text()
    assert "(success_by_difficulty.png)" in text and "(deviation.png)" in text
    assert "(time.png)" not in text  # the plot it was drawing is not linked
    assert text.startswith("# RVP benchmark report") and "records, 6 scenarios" in text
