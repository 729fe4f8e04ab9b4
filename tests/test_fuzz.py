"""Fuzzing: hypothesis over the API, scene files and the command line.

The default profile is fast (small grids, a few dozen examples per test; the whole file in
well under 25 s); ``python -m pytest -m slow tests/test_fuzz.py`` runs the long profile.

Oracles: the API raises nothing but ``ValueError`` subclasses (``rvp.InputError``,
``rvp.ParamsError``); the CLI exits 0, 1 or 2 with no traceback; ``safe`` is true only when
a brute-force distance (densified path against every occupied cell centre, below) agrees;
the ends of every path are exact; a call over :data:`CALL_LIMIT_S` is reported (a warning
in pytest's summary, since a loaded machine can be slow), one over :data:`HANG_LIMIT_S` fails.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import random
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rvp_pymunk as rvp
from rvp_pymunk.cli import main
from rvp_pymunk.core.geometry import as_path
from rvp_pymunk.io.scenes import load_scene
from rvp_pymunk.replan import Replanner

SCENES = Path(__file__).parent.parent / "scenes"
CALL_LIMIT_S = 10.0
"""Generous wall-clock bound of one fuzzed call [s]: slower calls are reported."""
HANG_LIMIT_S = 120.0
"""A call this slow is a hang: the test fails."""

FAST = settings(max_examples=30, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
LONG = settings(max_examples=400, deadline=None,
                derandomize=not os.environ.get("RVP_FUZZ_EXPLORE"),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
"""The slow runs' settings: the same 400 examples every run (CI must not turn red on a draw);
``RVP_FUZZ_EXPLORE=1 python -m pytest -m slow tests/test_fuzz.py`` draws new ones (that is
how the overflow of a scene's 1e308 m circle was found)."""


# --- the independent oracle ---------------------------------------------------------------
def brute_clearance(path: np.ndarray, grid: rvp.OccupancyGrid) -> float:
    """Minimum distance from ``path`` sampled every ``res / 16`` to every occupied cell
    centre. Sampling can only over-estimate the true minimum, so ``safe`` with a brute
    clearance below the margin is a lie."""
    path = np.asarray(path, dtype=float)
    step = grid.resolution / 16.0
    pts = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        k = max(1, int(math.ceil(float(np.hypot(*(b - a))) / step)))
        pts.append(a + (np.arange(1, k + 1)[:, None] / k) * (b - a))
    p = np.concatenate(pts)
    i, j = np.nonzero(np.asarray(grid.values) > 0)
    if len(i) == 0:
        return math.inf
    centres = np.asarray(grid.origin) + (np.column_stack((j, i)) + 0.5) * grid.resolution
    best = math.inf
    for k in range(0, len(p), 512):
        d = np.sqrt(((p[k : k + 512, None, :] - centres[None]) ** 2).sum(-1)).min()
        best = min(best, float(d))
    return best


class SlowCall(UserWarning):
    """A fuzzed call took longer than :data:`CALL_LIMIT_S`."""


class Timer:
    """Measures a call (``time.perf_counter``): over :data:`CALL_LIMIT_S` it is reported
    as a :class:`SlowCall` warning, over :data:`HANG_LIMIT_S` it fails."""

    def __init__(self, what: str = "call") -> None:
        self.what = what

    def __enter__(self) -> Timer:
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.seconds = time.perf_counter() - self.t0
        assert self.seconds < HANG_LIMIT_S, f"{self.what} took {self.seconds:.1f} s (a hang)"
        if self.seconds > CALL_LIMIT_S:
            warnings.warn(f"{self.what} took {self.seconds:.1f} s", SlowCall, stacklevel=2)


# --- strategies -----------------------------------------------------------------------------
coord = st.floats(-1.0, 9.0, allow_nan=False, allow_infinity=False)


@st.composite
def paths(draw: Any) -> list[list[float]]:
    """Ordinary and degenerate polylines: 2 points, repeats, back and forth, tiny steps."""
    kind = draw(st.sampled_from(["random", "repeat", "backforth", "tiny", "line"]))
    if kind == "random":
        return draw(st.lists(st.lists(coord, min_size=2, max_size=2), min_size=2, max_size=8))
    a = draw(st.lists(coord, min_size=2, max_size=2))
    b = draw(st.lists(coord, min_size=2, max_size=2))
    if kind == "repeat":
        return [a, a, b, b, b]
    if kind == "backforth":
        return [a, b, a, b]
    if kind == "tiny":
        return [a, [a[0] + 1e-9, a[1]], [a[0] + 2e-9, a[1] + 1e-9]]
    return [a, b]


@st.composite
def grids(draw: Any) -> rvp.OccupancyGrid:
    rows = draw(st.integers(1, 14))
    cols = draw(st.integers(1, 14))
    res = draw(st.sampled_from([0.1, 0.25, 0.5, 0.7, 1.0]))
    cells = draw(st.lists(st.sampled_from([0.0, 0.0, 0.0, 0.2, 1.0, 5.0]),
                          min_size=rows * cols, max_size=rows * cols))
    origin = draw(st.sampled_from([(0.0, 0.0), (-1.0, 0.5)]))
    return rvp.OccupancyGrid(np.array(cells).reshape(rows, cols), resolution=res, origin=origin)


params_kw = st.fixed_dictionaries({}, optional={
    "safety_margin": st.sampled_from([1e-3, 0.1, 0.3, 1.0, 2.5]),
    "pretension": st.sampled_from([0.0, 0.5, 0.99]),
    "zeta": st.sampled_from([0.0, 1.0, 3.0]),
    "obstacle_gain": st.sampled_from([0.0, 1.5, 50.0]),
    "obstacle_exponent": st.sampled_from([0.0, 1.0, 10.0]),
    "anchor_ratio": st.sampled_from([1e-3, 1.0, 100.0]),
    "anchors": st.booleans(),
    "min_steps_fraction": st.sampled_from([0.0, 0.02, 1.0]),
    "max_steps": st.sampled_from([1, 50, 300]),
    "max_iters": st.sampled_from([1, 3]),
    "decay": st.sampled_from([0.5, 1.0]),
    "smoothing": st.sampled_from([0.0, 0.02, 5.0]),
    "rescue": st.booleans(),
    "rescue_clearance": st.sampled_from([0.0, 0.5, 3.0]),
    "seed": st.sampled_from([0, 7]),
})
bad_params = st.fixed_dictionaries({}, optional={
    "safety_margin": st.sampled_from([0.0, -1.0, math.nan, math.inf]),
    "pretension": st.sampled_from([1.0, -0.1]),
    "max_steps": st.sampled_from([0, 10**9, 2.5]),
    "mass": st.sampled_from([True, "1", None]),
})


def _check_result(r: rvp.Result, path: Any, grid: rvp.OccupancyGrid, p: rvp.Params) -> None:
    gp = as_path(path)
    out = np.asarray(r.path)
    assert out.ndim == 2 and out.shape[1] == 2 and np.all(np.isfinite(out))
    assert np.array_equal(out[0], gp[0]) and np.array_equal(out[-1], gp[-1])
    if r.safe:
        clr = brute_clearance(out, grid)
        assert clr >= p.safety_margin - 1e-9, f"safe, but {clr} < {p.safety_margin}"


def _plan_or_value_error(fn: Any, *args: Any, **kw: Any) -> rvp.Result | None:
    try:
        with Timer():
            return fn(*args, **kw)
    except (rvp.InputError, rvp.ParamsError):
        return None


# --- the API --------------------------------------------------------------------------------
def _api(path: Any, grid: rvp.OccupancyGrid, kw: dict[str, Any], injection: str,
         one_pass: bool) -> None:
    p = rvp.Params(**kw)
    fn = rvp.reshape if one_pass else rvp.plan
    r = _plan_or_value_error(fn, path, grid, p, injection=injection)
    if r is not None:
        _check_result(r, path, grid, p)


@FAST
@given(paths(), grids(), params_kw, st.sampled_from(["batch", "callback"]), st.booleans())
def test_fuzz_api(path: Any, grid: rvp.OccupancyGrid, kw: dict[str, Any], injection: str,
                  one_pass: bool) -> None:
    _api(path, grid, kw, injection, one_pass)


@pytest.mark.slow
@LONG
@given(paths(), grids(), params_kw, st.sampled_from(["batch", "callback"]), st.booleans())
def test_fuzz_api_long(path: Any, grid: rvp.OccupancyGrid, kw: dict[str, Any],
                       injection: str, one_pass: bool) -> None:
    _api(path, grid, kw, injection, one_pass)


@FAST
@given(bad_params)
def test_fuzz_bad_params_are_params_errors(kw: dict[str, Any]) -> None:
    if not kw:
        return
    with pytest.raises(rvp.ParamsError):
        rvp.Params(**kw)


junk = st.one_of(
    st.just([]), st.just([[0.0, 0.0]]), st.just([[0.0, math.nan], [1.0, 1.0]]),
    st.just([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]), st.just([[True, False], [1, 1]]),
    st.just("path"), st.just([[1j, 0], [1, 1]]), st.just([[0.0, 0.0]] * 5),
    st.lists(st.lists(st.floats(), min_size=2, max_size=2), min_size=0, max_size=4),
)


@FAST
@given(junk, st.sampled_from(["batch", "callback", "other"]))
def test_fuzz_bad_input_is_an_input_error(path: Any, injection: str) -> None:
    grid = rvp.OccupancyGrid(np.zeros((4, 4)), resolution=0.5)
    r = _plan_or_value_error(rvp.plan, path, grid, injection=injection)
    if r is not None:
        _check_result(r, path, grid, rvp.Params())


@FAST
@given(st.one_of(
    st.just([[0.0, -1.0]]), st.just([[math.inf]]), st.just([]), st.just([[[1.0]]]),
    st.lists(st.lists(st.sampled_from([0.0, 1.0, -1.0, math.nan, 0.5]), min_size=3,
                      max_size=3), min_size=1, max_size=3)),
    st.sampled_from([0.5, 0.0, -1.0, math.nan, math.inf]))
def test_fuzz_grids_reject_with_input_errors(values: Any, res: float) -> None:
    try:
        g = rvp.OccupancyGrid(values, resolution=res)
    except (rvp.InputError, rvp.ParamsError):
        return
    assert g.resolution > 0 and np.all(np.asarray(g.values) >= 0)


# --- the replanner -------------------------------------------------------------------------
def _replan(grid: rvp.OccupancyGrid, path: Any, poses: list[float], kw: dict[str, Any]
            ) -> None:
    p = rvp.Params(**kw)
    try:
        rp = Replanner(path, p, lookahead=4.0)
    except (rvp.InputError, rvp.ParamsError):
        return
    gp = as_path(path)
    for s in poses:
        pose = gp[0] + s * (gp[-1] - gp[0])
        try:
            with Timer():
                r = rp.update(pose, grid)
        except (rvp.InputError, rvp.ParamsError):
            continue
        out = np.asarray(r.path)
        assert np.all(np.isfinite(out))
        assert np.array_equal(out[0], pose)
        if r.safe:
            assert brute_clearance(out, grid) >= p.safety_margin - 1e-9


@FAST
@given(grids(), paths(), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=4), params_kw)
def test_fuzz_replanner(grid: rvp.OccupancyGrid, path: Any, poses: list[float],
                        kw: dict[str, Any]) -> None:
    _replan(grid, path, poses, kw)


# --- scene files and the command line --------------------------------------------------------
SHIPPED = (SCENES / "one_obstacle.toml").read_text()
VALUES = ["0", "-1", "1e308", "-1e308", "nan", "inf", '"x"', "[]", "[1]", "true", "{}",
          "0.5", "3", "[[0, 0]]", '"$\\\\frac{$"']


def mutate(text: str, rnd: random.Random) -> str:
    """One to three edits of a scene: a line dropped or duplicated, a value or a key
    replaced, a character flipped."""
    lines = text.splitlines()
    for _ in range(rnd.randint(1, 3)):
        k = rnd.randrange(len(lines))
        op = rnd.randrange(5)
        if op == 0:
            del lines[k]
            if not lines:
                lines = [""]
        elif op == 1:
            lines.insert(k, lines[k])
        elif op == 2 and "=" in lines[k]:
            key = lines[k].split("=", 1)[0]
            lines[k] = f"{key}= {rnd.choice(VALUES)}"
        elif op == 3 and "=" in lines[k]:
            lines[k] = rnd.choice(["pionts", "radius", "kind", "seed", "weight"]) + " =" \
                + lines[k].split("=", 1)[1]
        elif lines[k]:
            i = rnd.randrange(len(lines[k]))
            lines[k] = lines[k][:i] + rnd.choice("[]{}=\"',.#0-") + lines[k][i + 1 :]
    return "\n".join(lines) + "\n"


def _cli(args: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with Timer(" ".join(args)), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(args)
    return rc, err.getvalue()


@FAST
@given(st.binary(max_size=300))
def test_fuzz_scene_bytes(tmp_path: Path, data: bytes) -> None:
    src = tmp_path / "x.toml"
    src.write_bytes(data)
    try:
        load_scene(src)
    except rvp.InputError as exc:
        assert str(src) in str(exc)


def _mutated_run(tmp_path: Path, seed: int) -> int:
    here = Path(tempfile.mkdtemp(dir=tmp_path))
    src = here / "m.toml"
    src.write_text(mutate(SHIPPED, random.Random(seed)))
    rc, err = _cli(["run", str(src), "--out", str(here / "o")])
    assert rc in (0, 1, 2), (rc, err)
    assert "Traceback" not in err
    if rc == 2:
        assert err.count("\n") == 1, err
    else:
        out = here / "o"
        assert {p.name for p in out.iterdir()} == {"result.json", "path.csv", "plot.png"}
    return rc


@FAST
@given(st.integers(0, 2**32 - 1))
def test_fuzz_cli_run_on_mutated_scenes(tmp_path: Path, seed: int) -> None:
    _mutated_run(tmp_path, seed)


def test_mutations_reach_every_exit_code(tmp_path: Path) -> None:
    """The mutator is not a no-op: over a fixed set of seeds it makes scenes that plan
    (0 or 1) and scenes that are refused (2)."""
    codes = {_mutated_run(tmp_path, seed) for seed in range(12)}
    assert 2 in codes and codes & {0, 1}


@pytest.mark.slow
@LONG
@given(st.integers(0, 2**32 - 1))
def test_fuzz_cli_run_on_mutated_scenes_long(tmp_path: Path, seed: int) -> None:
    _mutated_run(tmp_path, seed)
