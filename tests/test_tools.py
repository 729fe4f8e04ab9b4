"""The logic of the measurement tools in tools/: their statistics, comparisons and checks
(the figures of the docs come from them; nothing here is timed)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

TOOLS = Path(__file__).resolve().parents[1] / "tools"


def _tool(name: str) -> ModuleType:
    if str(TOOLS) not in sys.path:
        sys.path.insert(0, str(TOOLS))  # the tools import each other (yardstick, bench_plan)
    spec = importlib.util.spec_from_file_location(f"tool_{name}", TOOLS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_latency_summary_takes_percentiles_of_the_same_scenarios() -> None:
    speed = _tool("bench_speed")
    ta = [0.010 * k for k in range(1, 101)]  # 10 .. 1000 ms
    tb = [0.020 * k for k in range(1, 101)]
    s = speed.latency_summary(ta, tb, [100] * 100, [50] * 100)
    assert s["pymunk"]["median_ms"] == pytest.approx(505.0)
    # p99 of 100 values by linear interpolation: 99.01 % of the way, between the two largest
    assert s["pymunk"]["p99_ms"] == pytest.approx(990.1)
    assert s["pymunk"]["max_ms"] == pytest.approx(1000.0)
    assert s["ratio_median_pymunk_over_numpy"] == pytest.approx(0.5)
    assert s["ratio_p99_pymunk_over_numpy"] == pytest.approx(0.5)
    assert s["pymunk"]["ms_per_step"] == pytest.approx(1e3 * sum(ta) / 10_000)
    assert s["numpy"]["ms_per_step"] == pytest.approx(1e3 * sum(tb) / 5_000)
    with pytest.raises(ValueError):
        speed.latency_summary([1.0], [1.0, 2.0], [1], [1, 2])


@pytest.mark.parametrize("tool", ["bench_plan", "bench_curvature"])
def test_bench_plan_and_curvature_check_the_segments_exactly(tool: str) -> None:
    """Both verified paths by samples every res / 20: a segment passing an obstacle cell's
    centre closer than the margin between two samples passed."""
    from rvp_pymunk.core.environment import OccupancyGrid

    check = _tool(tool).verified_clearance
    v = np.zeros((3, 3))
    v[1, 1] = 1.0  # one obstacle cell, centre (1.5, 1.5)
    path = np.array([[0.013, 1.6], [3.0, 1.6]])  # 0.1 m from the centre, between samples
    assert check(path, OccupancyGrid(v, resolution=1.0)) == pytest.approx(0.1, abs=1e-12)
    assert check(path, OccupancyGrid(np.zeros((3, 3)), resolution=1.0)) == np.inf


def _rec(verified: bool, ends: bool = True, msd: float = 1.0, safe: bool = True,
         t: float = 0.01, steps: int = 10) -> dict[str, object]:
    return {"status": "safe", "safe": safe, "verified": verified, "endpoints_ok": ends,
            "time_s": t, "cpu_s": t, "steps": steps, "msd": msd, "max_curvature": 1.0}


def test_bench_quality_counts_success_as_the_bench_does() -> None:
    """Success is verified *and* from start to goal; a false safe is a safe flag on an
    unverified path; the deviation ratio takes only the scenarios where both succeed, and
    skips (and counts) a lattice msd of 0; the steps of every plan are summed."""
    q = _tool("bench_quality")
    gp = np.array([[0.0, 0.0], [10.0, 0.0]])
    assert q.endpoints_ok(gp.copy(), gp)
    assert not q.endpoints_ok(np.array([[0.0, 0.0], [9.0, 0.0]]), gp)  # a stub
    rows = [
        {"id": 0, "path_collides": True, "feasible": True,
         "rvp": _rec(True, msd=2.0), "lattice": _rec(True, msd=1.0)},
        {"id": 1, "path_collides": True, "feasible": True,  # a stub: no success
         "rvp": _rec(True, ends=False, msd=0.1), "lattice": _rec(True, msd=1.0)},
        {"id": 2, "path_collides": True, "feasible": True,  # unverified, claimed safe
         "rvp": _rec(False, msd=0.1), "lattice": _rec(True, msd=1.0)},
        {"id": 3, "path_collides": True, "feasible": True,  # lattice msd 0: skipped
         "rvp": _rec(True, msd=3.0), "lattice": _rec(True, msd=0.0)},
    ]
    assert [q.success(r["rvp"]) for r in rows] == [True, False, False, True]
    text = q.report(rows, 1, ["rvp", "lattice"])
    line = next(x for x in text.splitlines() if x.startswith("rvp "))
    cells = line.split()
    assert cells[1] == "50.0%" and cells[2] == "1"  # 2 of 4 succeed, 1 false safe
    assert cells[-1] == "40"  # steps of all four plans
    ratio = [x for x in text.splitlines() if x.startswith("rvp ")][1].split()
    assert ratio[1:3] == ["1", "2.00"] and ratio[-1] == "1"  # only scenario 0; 3 skipped


def test_plan_hashes_compare_counts_changed_and_missing_keys() -> None:
    diff = _tool("plan_hashes").differences
    assert diff({"rvp/0": "a", "rvp/1": "b"}, {"rvp/0": "a", "rvp/1": "b"}) == []
    assert diff({"rvp/0": "a", "rvp/1": "b"}, {"rvp/0": "a", "rvp/1": "c"}) == ["rvp/1"]
    assert diff({"rvp/0": "a"}, {"rvp/0": "a", "lattice/0": "x"}) == ["lattice/0"]
    assert diff({"rvp/0": "a", "rvp/2": "z"}, {"rvp/0": "a"}) == ["rvp/2"]


def test_ab_time_takes_the_median_of_per_scenario_ratios() -> None:
    """Each scenario is its own yardstick: the ratio's median, not the medians' ratio."""
    s = _tool("ab_time").summary(np.array([1.0, 1.0, 10.0]), np.array([2.0, 0.5, 5.0]))
    assert s["ratio_median"] == pytest.approx(0.5)  # ratios 2, 0.5, 0.5
    assert s["new_median"] / s["base_median"] == pytest.approx(2.0)  # not this
    assert s["base_p99"] == pytest.approx(np.percentile([1.0, 1.0, 10.0], 99))
    with pytest.raises(ValueError):
        _tool("ab_time").summary(np.array([1.0]), np.array([1.0, 2.0]))


def test_false_safe_oracle_is_the_exact_segment_distance() -> None:
    oracle = _tool("false_safe").oracle
    path = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0]])
    pts = np.array([[2.0, 0.7], [5.0, 1.5], [-1.0, 0.0], [4.3, 3.4]])
    assert oracle(path, pts) == pytest.approx(0.5)  # (4.3, 3.4) to the end (4, 3)
    rng = np.random.default_rng(0)
    many = rng.uniform(-1.0, 5.0, (600, 2))  # more than one chunk of 256
    ab = path[1:] - path[:-1]
    t = np.clip(((many[:, None] - path[:-1]) * ab).sum(-1) / (ab**2).sum(-1), 0.0, 1.0)
    want = np.hypot(*(path[:-1] + t[..., None] * ab - many[:, None]).transpose(2, 0, 1)).min()
    assert oracle(path, many) == pytest.approx(float(want), abs=1e-12)
