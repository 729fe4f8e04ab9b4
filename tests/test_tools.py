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
