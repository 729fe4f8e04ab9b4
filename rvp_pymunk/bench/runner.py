"""The paper's benchmark as a command: ``rvp dataset`` and ``rvp bench``.

A benchmark run is the product of scenarios ``0 .. n-1`` of one seed (see
:mod:`rvp_pymunk.dataset`) and a list of planners from :data:`PLANNERS`. Each task
``(scenario index, planner)`` is computed by :func:`run_task`, a top-level function of plain
arguments: it regenerates the scenario from ``(seed, index, config)`` (cheap and
deterministic, so no grid ever crosses a process boundary or the network), runs the planner,
checks the returned path with an independent verifier (:func:`verify`) and returns one JSON
record. The same function runs in-process (``workers=1``), in a
:class:`concurrent.futures.ProcessPoolExecutor` (``workers=K``) or on a Dask cluster
(``dask=ADDRESS``); the parent process alone writes the records, one line of
``DIR/results.jsonl`` each, appended and ``fsync``-ed as it arrives.

Resuming: a run restarted with the same arguments reads the records already written (a
torn last line is cut off), skips their tasks and computes only the others, so a run killed
at any moment loses nothing that was written, computes nothing twice that was written and
never writes a duplicate line. ``DIR/run.json`` holds the run's arguments; a restart must
keep the seed and the scenario configuration, may raise ``n`` and may add planners (see
:func:`run_bench`).

At the end :func:`summarize` writes ``DIR/summary.json`` and :func:`write_report` writes
``DIR/report.md`` and its PNG plots; both are recomputed from ``results.jsonl`` alone
(``rvp bench --report-only --out DIR``). See ``docs/benchmark.md`` for the record format.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import itertools
import json
import logging
import math
import multiprocessing
import os
import signal
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import fields
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .. import __version__
from .._shared.files import atomic_write, write_json
from .._shared.progress import Progress
from ..core.environment import OccupancyGrid
from ..core.metrics import cross_track_error, max_curvature, path_deviation, path_length
from ..core.params import Params
from ..core.planner import plan
from ..errors import InputError
from . import baselines
from .dataset import Scenario, ScenarioConfig, save, scenario

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "PLANNERS",
    "RECORD_FIELDS",
    "PlanLike",
    "load_records",
    "register",
    "run_bench",
    "run_task",
    "rvp_params",
    "summarize",
    "summary_table",
    "verify",
    "write_report",
]

log = logging.getLogger(__name__)
FloatArray = NDArray[np.float64]

RUN_FORMAT = "rvp-bench-run"
RUN_VERSION = 1
RESULTS = "results.jsonl"
RUN_JSON = "run.json"
SUMMARY = "summary.json"
REPORT = "report.md"
PAPER_SUCCESS = 0.943
"""The success rate RVP reaches in the paper (10,000 random scenarios)."""


# =========================================================================================
# the planners, behind one interface
# =========================================================================================
class PlanLike(Protocol):
    """What a planner of :data:`PLANNERS` returns: :class:`~rvp_pymunk.planner.Result`,
    :class:`~rvp_pymunk.baselines.BaselineResult`, or anything with these attributes."""

    @property
    def path(self) -> ArrayLike: ...

    @property
    def safe(self) -> bool: ...

    @property
    def status(self) -> object: ...

    @property
    def iterations(self) -> int: ...

    @property
    def steps(self) -> int: ...


PlannerFn = Callable[[Scenario], PlanLike]


def rvp_params(s: Scenario, **overrides: Any) -> Params:
    """The parameters of the ``rvp`` planners on scenario ``s``: the scenario's margin and
    seed, the defaults otherwise, then ``overrides``."""
    return Params(safety_margin=s.safety_margin, seed=s.seed, **overrides)


def _rvp(**overrides: Any) -> PlannerFn:
    """RVP with :func:`rvp_params` and ``overrides``."""

    def run(s: Scenario) -> PlanLike:
        return plan(s.global_path, s.grid, rvp_params(s, **overrides))

    return run


def _baseline(fn: baselines.Planner) -> PlannerFn:
    def run(s: Scenario) -> PlanLike:
        return fn(s.global_path, s.grid, safety_margin=s.safety_margin, seed=s.seed)

    return run


_PARAM_FIELDS = {f.name for f in fields(Params)}

PLANNERS: dict[str, PlannerFn] = {"rvp": _rvp()}
"""Planner name -> ``planner(scenario) -> PlanLike``. Tests may add entries."""

UNAVAILABLE: dict[str, str] = {}
"""Planners known by name that this version cannot run, with the reason."""

if "anchors" in _PARAM_FIELDS:
    PLANNERS["rvp_no_anchors"] = _rvp(anchors=False)
else:  # pragma: no cover - depends on the planner's version
    UNAVAILABLE["rvp_no_anchors"] = "Params has no field 'anchors' in this version of the planner"
PLANNERS.update(
    {
        "rvp_no_dampers": _rvp(link_damping=0.0),
        "rvp_single_pass": _rvp(max_iters=1, rescue=False),
        "rvp_no_rescue": _rvp(rescue=False),
        "global_path": _baseline(baselines.unchanged),
        "elastic_band": _baseline(baselines.elastic_band),
        "potential_field": _baseline(baselines.potential_field),
    }
)

RECORD_FIELDS = (
    "id", "seed", "planner", "status", "safe", "verified", "false_safe", "endpoints_ok", "in_grid",
    "clearance_dense", "clearance_exact", "safety_margin", "deviation", "mse_cross_track",
    "length_ratio", "max_curvature", "n_points", "steps", "iterations", "rescued", "time_s",
    "feasible", "n_objects", "curvature", "collision_fraction", "path_collides", "family",
    "error",
)  # fmt: skip
"""The keys of every record of ``results.jsonl`` (see ``docs/benchmark.md``)."""


# =========================================================================================
# the independent check
# =========================================================================================
def _dense(path: FloatArray, spacing: float) -> FloatArray:
    """Vertices plus evenly interpolated points, no two neighbours more than ``spacing``
    apart (written here, apart from the planner's code, on purpose)."""
    if len(path) < 2:
        return path.copy()
    seg = path[1:] - path[:-1]
    pieces = np.maximum(1, np.ceil(np.sqrt((seg**2).sum(axis=1)) / spacing)).astype(np.int64)
    which = np.repeat(np.arange(len(seg)), pieces)
    t = (np.arange(int(pieces.sum())) - np.repeat(np.cumsum(pieces) - pieces, pieces)) / pieces[which]
    out = path[which] + t[:, None] * seg[which]
    return np.vstack((out, path[-1:]))


def verify(path: ArrayLike, grid: OccupancyGrid, safety_margin: float) -> tuple[bool, float]:
    """Independent dense collision check of a path: ``(verified, min clearance)``.

    The polyline is densified to a spacing of at most ``res / 10`` and the distance from
    every point to the nearest obstacle cell centre (``values > 0``; centres from the grid
    convention of ``docs/design.md``, in a :class:`scipy.spatial.cKDTree` built here) is taken.
    ``verified`` iff that minimum is ``>= safety_margin - 1e-9``. None of the planner's own
    checks is used. Sampling can miss at most ``res / 20`` of clearance between samples;
    the exact polyline clearance is recorded beside it.

    Parameters
    ----------
    path : array_like, shape (M, 2)
        The local path [m].
    grid : OccupancyGrid
        The sensed environment.
    safety_margin : float
        ``d_c`` [m].

    Returns
    -------
    verified : bool
        The densified path keeps the margin.
    clearance : float
        Its minimum clearance [m] (``inf`` on an empty grid).

    Examples
    --------
    >>> g = OccupancyGrid([[0, 0, 0], [0, 1, 0], [0, 0, 0]], resolution=1.0)
    >>> verify([[0.0, 0.5], [3.0, 0.5]], g, 0.9)
    (True, 1.0)
    >>> verify([[0.0, 1.5], [3.0, 1.5]], g, 0.5)
    (False, 0.0)
    """
    p = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    i, j = np.nonzero(np.asarray(grid.values) > 0)
    if len(i) == 0:
        return True, math.inf
    res = float(grid.resolution)
    centres = np.asarray(grid.origin, dtype=np.float64) + (np.column_stack((j, i)) + 0.5) * res
    d, _ = cKDTree(centres).query(_dense(p, res / 10.0))
    clr = float(np.min(d))
    return bool(clr >= safety_margin - 1e-9), clr


# =========================================================================================
# one task
# =========================================================================================
@functools.lru_cache(maxsize=8)
def _cached_scenario(seed: int, index: int, config_json: str) -> Scenario:
    return scenario(index, seed, ScenarioConfig.from_dict(json.loads(config_json)))


def _difficulty(s: Scenario) -> dict[str, Any]:
    return {
        "feasible": bool(s.feasible),
        "n_objects": int(s.n_objects),
        "curvature": float(s.curvature),
        "collision_fraction": float(s.collision_fraction),
        "path_collides": bool(s.path_collides),
        "family": s.family,
    }


def _failed(base: dict[str, Any], error: str) -> dict[str, Any]:
    rec = dict.fromkeys(RECORD_FIELDS)
    rec.update(base)
    rec.update(status="error", safe=False, verified=False, false_safe=False, endpoints_ok=False,
               in_grid=False, error=error)
    return rec


def _measure(s: Scenario, res: PlanLike, seconds: float) -> dict[str, Any]:
    """The metrics of one returned path (raises ``InputError`` for a path that is not one)."""
    path = np.array(res.path, dtype=np.float64)
    if path.ndim != 2 or path.shape[1] != 2 or len(path) < 2:
        raise InputError(f"the planner returned a path of shape {path.shape}")
    if not np.all(np.isfinite(path)):
        raise InputError("the planner returned a non-finite path")
    d_c = s.safety_margin
    gp = np.asarray(s.global_path, dtype=np.float64)
    verified, clr_dense = verify(path, s.grid, d_c)
    dense = _dense(path, s.grid.resolution / 10.0)
    e = cross_track_error(dense, gp)
    scale = max(1.0, float(np.abs(gp).max()))
    x0, x1, y0, y1 = s.grid.extent
    ends = max(float(np.hypot(*(path[0] - gp[0]))), float(np.hypot(*(path[-1] - gp[-1]))))
    safe = bool(res.safe)
    status = getattr(res.status, "value", res.status)
    rescued = getattr(res, "rescued", None)
    return {
        "status": str(status),
        "safe": safe,
        "verified": verified,
        "false_safe": safe and not verified,
        "endpoints_ok": ends <= 1e-6 * scale,
        "in_grid": bool(np.all((dense[:, 0] >= x0) & (dense[:, 0] <= x1)
                               & (dense[:, 1] >= y0) & (dense[:, 1] <= y1))),
        "clearance_dense": clr_dense,
        "clearance_exact": float(s.grid.polyline_clearance(path)),
        "deviation": path_deviation(path, gp),
        "mse_cross_track": float(np.mean(e**2)),
        "length_ratio": path_length(path) / path_length(gp),
        "max_curvature": float(max_curvature(path)),
        "n_points": len(path),
        "steps": int(res.steps),
        "iterations": int(res.iterations),
        "rescued": None if rescued is None else bool(rescued),
        "time_s": seconds,
        "error": None,
    }


def run_task(seed: int, index: int, planner: str, config: dict[str, Any]) -> dict[str, Any]:
    """One benchmark task: scenario ``index`` of ``seed`` planned by ``planner``.

    A top-level function of plain arguments, so it runs the same in this process, in a
    spawned worker process and on a Dask worker. It never raises for a failing planner: an
    exception, a non-finite or malformed path becomes a record with ``error`` set.

    Parameters
    ----------
    seed : int
        Benchmark seed.
    index : int
        Scenario index.
    planner : str
        A key of :data:`PLANNERS`.
    config : dict
        :meth:`ScenarioConfig.to_dict` of the run's scenario configuration.

    Returns
    -------
    dict
        One record with the keys :data:`RECORD_FIELDS` (JSON-ready: no NaN or infinity).
    """
    base: dict[str, Any] = {"id": int(index), "seed": int(seed), "planner": planner}
    try:
        s = _cached_scenario(int(seed), int(index), json.dumps(config, sort_keys=True))
    except Exception as exc:
        log.warning("scenario %d of seed %d: %s", index, seed, exc)
        return _failed(base, f"scenario: {type(exc).__name__}: {exc}")
    base.update(_difficulty(s), safety_margin=float(s.safety_margin))
    fn = PLANNERS.get(planner)
    if fn is None:
        return _failed(base, f"unknown planner {planner!r} on this worker")
    t0 = time.perf_counter()
    try:
        res = fn(s)
        seconds = time.perf_counter() - t0
        rec = {**base, **_measure(s, res, seconds)}
    except Exception as exc:
        seconds = time.perf_counter() - t0
        log.warning("scenario %d, %s: %s: %s", index, planner, type(exc).__name__, exc)
        log.debug("%s", traceback.format_exc())
        rec = _failed(base, f"{type(exc).__name__}: {exc}")
        rec["time_s"] = seconds
    return {k: _json_value(rec.get(k)) for k in RECORD_FIELDS}


def _json_value(v: Any) -> Any:
    """``None`` for a non-finite float (JSON has none), the value otherwise."""
    return None if isinstance(v, float) and not math.isfinite(v) else v


# =========================================================================================
# the results file: append-only, fsync-ed, resumable
# =========================================================================================
def _encode(rec: dict[str, Any]) -> bytes:
    return (json.dumps(rec, sort_keys=True, allow_nan=False, separators=(",", ":")) + "\n").encode()


def _read_results(path: Path, *, repair: bool) -> list[dict[str, Any]]:
    """Records of ``results.jsonl``; a torn last line (no newline, or not JSON) is ignored
    and, with ``repair``, cut off the file. A bad line elsewhere raises ``InputError``."""
    if not path.exists():
        return []
    data = path.read_bytes()
    lines = data.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    keep = len(data) - len(tail)
    records: list[dict[str, Any]] = []
    for k, line in enumerate(lines):
        try:
            rec = json.loads(line)
            if not isinstance(rec, dict):
                raise ValueError("not an object")
        except ValueError as exc:
            if k == len(lines) - 1 and not tail:
                keep -= len(line) + 1  # a torn last line that happens to end in a newline
                tail = line
                break
            raise InputError(f"{path}: line {k + 1} is not a JSON record ({exc})") from None
        records.append(rec)
    if tail and repair:
        log.warning("%s: dropping a torn last line (%d bytes)", path, len(tail))
        with open(path, "r+b") as fh:
            fh.truncate(keep)
            fh.flush()
            os.fsync(fh.fileno())
    return records


def load_records(directory: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The records of ``directory/results.jsonl`` (a torn last line ignored, not repaired).

    Raises
    ------
    InputError
        If there is no ``results.jsonl`` or a line other than the last is not JSON.
    """
    path = Path(directory) / RESULTS
    if not path.exists():
        raise InputError(f"{path}: no such file (run `rvp bench` first)")
    return _read_results(path, repair=False)


class _Writer:
    """Appends records to ``results.jsonl``, one ``fsync``-ed line each, no duplicates."""

    def __init__(self, path: Path, done: set[tuple[int, str]], progress: Progress):
        self.fh: IO[bytes] = open(path, "ab")  # closed in close()
        self.done = done
        self.progress = progress
        self.written = 0

    def __call__(self, rec: dict[str, Any]) -> None:
        key = (int(rec["id"]), str(rec["planner"]))
        if key in self.done:  # cannot happen: every task is submitted once
            log.warning("duplicate record %s not written", key)
            return
        self.fh.write(_encode(rec))
        self.fh.flush()
        os.fsync(self.fh.fileno())
        self.done.add(key)
        self.written += 1
        self.progress.update(len(self.done))

    def close(self) -> None:
        self.fh.close()


@contextlib.contextmanager
def _lock(directory: Path) -> Iterator[None]:
    """An exclusive lock on ``directory/.lock`` (POSIX), so two runs cannot share a folder."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(directory / ".lock", "a") as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(f"{directory}: another `rvp bench` is running on this folder") from None
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


# =========================================================================================
# the run's arguments
# =========================================================================================
def _run_args(n: int, seed: int, planners: list[str], config: ScenarioConfig) -> dict[str, Any]:
    return {"format": RUN_FORMAT, "version": RUN_VERSION, "n": n, "seed": seed,
            "planners": planners, "config": config.to_dict(), "rvp_version": __version__}


def _read_run(path: Path) -> dict[str, Any]:
    try:
        run = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: unreadable ({exc})") from None
    if not isinstance(run, dict) or run.get("format") != RUN_FORMAT:
        raise InputError(f"{path}: not an {RUN_FORMAT} file")
    for key, kind in (("n", int), ("seed", int), ("planners", list), ("config", dict)):
        if not isinstance(run.get(key), kind):
            raise InputError(f"{path}: {key!r} missing or malformed")
    return run


def _merge_run(old: dict[str, Any], new: dict[str, Any], where: Path) -> dict[str, Any]:
    """The resume rule: same seed and config; ``n`` may grow; planners may be added."""
    if old["seed"] != new["seed"]:
        raise InputError(f"{where}: this folder holds seed {old['seed']}, not {new['seed']}; "
                         "use another --out")
    if old["config"] != new["config"]:
        diff = sorted(k for k in set(old["config"]) | set(new["config"])
                      if old["config"].get(k) != new["config"].get(k))
        raise InputError(f"{where}: this folder holds another scenario configuration "
                         f"(differs in {', '.join(diff)}); use another --out")
    if new["n"] < old["n"]:
        raise InputError(f"{where}: this folder holds n={old['n']}; --n may only grow")
    missing = [p for p in old["planners"] if p not in new["planners"]]
    if missing:
        raise InputError(f"{where}: --planners must include the folder's planners "
                         f"{','.join(old['planners'])} (missing {','.join(missing)})")
    planners = list(old["planners"]) + [p for p in new["planners"] if p not in old["planners"]]
    return {**old, "n": new["n"], "planners": planners, "rvp_version": new["rvp_version"]}


def _planner_list(planners: Sequence[str] | str | None) -> list[str]:
    if planners is None:
        return list(PLANNERS)
    names = planners.split(",") if isinstance(planners, str) else list(planners)
    out: list[str] = []
    for raw in names:
        name = raw.strip()
        if not name:
            continue
        if name in UNAVAILABLE:
            raise InputError(f"planner {name!r} is not available: {UNAVAILABLE[name]}")
        if name not in PLANNERS:
            raise InputError(f"unknown planner {name!r}; known: {', '.join(PLANNERS)}")
        if name not in out:
            out.append(name)
    if not out:
        raise InputError("--planners: no planner named")
    return out


# =========================================================================================
# executing the tasks
# =========================================================================================
Task = tuple[int, str]
Emit = Callable[[dict[str, Any]], None]


def _crash_record(seed: int, task: Task, config: dict[str, Any], why: str) -> dict[str, Any]:
    base: dict[str, Any] = {"id": task[0], "seed": seed, "planner": task[1]}
    with contextlib.suppress(Exception):
        s = _cached_scenario(seed, task[0], json.dumps(config, sort_keys=True))
        base.update(_difficulty(s), safety_margin=float(s.safety_margin))
    rec = _failed(base, why)
    return {k: rec.get(k) for k in RECORD_FIELDS}


def _worker_init(parent: int) -> None:
    """Worker processes leave Ctrl-C to the parent, which shuts the pool down, and exit
    when the parent is gone (killed with SIGKILL, it cannot shut the pool down)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="rvp-bench-parent-watch", daemon=True).start()


def _run_local(tasks: list[Task], seed: int, config: dict[str, Any], emit: Emit) -> None:
    for i, name in tasks:
        emit(run_task(seed, i, name, config))


@contextlib.contextmanager
def _sigint_flag() -> Iterator[threading.Event]:
    """While inside, Ctrl-C (SIGINT) only sets the event: the pool loop then stops at a
    point of its own choosing, never inside the executor's locks."""
    stop = threading.Event()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is signal.SIG_IGN):  # e.g. under nohup
        yield stop
        return
    old = signal.signal(signal.SIGINT, lambda _sig, _frame: stop.set())
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, old)


def _close(ex: ProcessPoolExecutor, *, now: bool) -> None:
    """Shut a pool down: wait for it, or (``now``) cancel and terminate its processes."""
    if not now:
        ex.shutdown(wait=True, cancel_futures=True)
        return
    procs = list((getattr(ex, "_processes", None) or {}).values())  # private; best effort
    ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(5.0)


def _run_pool(tasks: list[Task], seed: int, config: dict[str, Any], emit: Emit, workers: int,
              mp_context: str) -> None:
    """Run ``tasks`` on ``workers`` processes, at most ``4 workers`` in flight, and emit each
    record as it completes. A task whose worker process dies (a crash in native code) is
    found by rerunning the tasks then in flight one by one, and recorded as a failure.
    Ctrl-C stops the run between records and terminates the workers."""
    ctx = multiprocessing.get_context(mp_context)
    queue = deque(tasks)
    window = 4 * workers

    def pool(k: int) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=k, mp_context=ctx, initializer=_worker_init,
                                   initargs=(os.getpid(),))

    def settle(fs: Iterable[Future[dict[str, Any]]], stop: threading.Event, *,
               every: bool) -> set[Future[dict[str, Any]]]:
        """Wait for the first (or ``every``) future, polling for Ctrl-C."""
        fs = list(fs)
        while True:
            done, pending = wait(fs, timeout=0.25,
                                 return_when="ALL_COMPLETED" if every else FIRST_COMPLETED)
            if stop.is_set():
                raise KeyboardInterrupt
            if (done or not fs) and not (every and pending):
                return done

    with _sigint_flag() as stop:
        while queue:
            suspects: list[Task] = []
            ex = pool(workers)
            try:
                inflight: dict[Future[dict[str, Any]], Task] = {}
                broken = False
                while (queue or inflight) and not broken:
                    while queue and len(inflight) < window and not broken:
                        t = queue.popleft()
                        try:
                            inflight[ex.submit(run_task, seed, t[0], t[1], config)] = t
                        except BrokenProcessPool:
                            queue.appendleft(t)
                            broken = True
                    done = settle(inflight, stop, every=broken)
                    if any(isinstance(f.exception(), BrokenProcessPool) for f in done):
                        broken = True
                        done = settle(inflight, stop, every=True)  # broken: all resolve
                    for f in done:
                        t = inflight.pop(f)
                        err = f.exception()
                        if err is None:
                            emit(f.result())
                        elif isinstance(err, BrokenProcessPool):
                            suspects.append(t)
                        elif isinstance(err, Exception):  # e.g. a result that does not pickle
                            emit(_crash_record(seed, t, config, f"{type(err).__name__}: {err}"))
                        else:
                            raise err
            except BaseException:
                _close(ex, now=True)
                raise
            _close(ex, now=False)
            if not suspects:
                continue
            log.warning("a worker process died; rerunning the %d tasks then in flight one by "
                        "one: %s", len(suspects), ", ".join(f"{i}/{p}" for i, p in suspects))
            one = pool(1)
            try:
                for t in sorted(suspects):
                    f = one.submit(run_task, seed, t[0], t[1], config)
                    settle([f], stop, every=True)
                    err = f.exception()
                    if isinstance(err, BrokenProcessPool):
                        log.warning("scenario %d, %s: the worker process died", *t)
                        emit(_crash_record(seed, t, config, "the worker process died"))
                        _close(one, now=True)
                        one = pool(1)
                    elif isinstance(err, Exception):
                        emit(_crash_record(seed, t, config, f"{type(err).__name__}: {err}"))
                    else:
                        emit(f.result())  # raises a BaseException
            except BaseException:
                _close(one, now=True)
                raise
            _close(one, now=False)


def _run_dask(tasks: list[Task], seed: int, config: dict[str, Any], emit: Emit,
              address: str) -> None:
    """Run ``tasks`` on the Dask cluster at ``address``, results streamed back with
    ``distributed.as_completed``; at most ``4 x`` the cluster's threads in flight."""
    try:  # untyped: used as Any
        distributed: Any = importlib.import_module("distributed")
    except ImportError:
        raise InputError("--dask needs Dask: install rvp-pymunk[distributed]") from None
    try:
        client = distributed.Client(address, timeout=30)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--dask {address}: cannot connect to the scheduler ({exc})") from None
    try:
        threads = sum(client.nthreads().values())
        window = max(16, 4 * threads)
        log.info("dask: %s, %d worker threads", address, threads)
        todo = iter(tasks)
        by_key: dict[Any, Task] = {}
        ac = distributed.as_completed()

        def submit(t: Task) -> None:
            fut = client.submit(run_task, seed, t[0], t[1], config, pure=False)
            by_key[fut.key] = t
            ac.add(fut)

        for t in itertools.islice(todo, window):
            submit(t)
        for fut in ac:
            t = by_key.pop(fut.key)
            if fut.status == "error":
                err = fut.exception()
                if not isinstance(err, Exception):
                    raise err
                log.warning("scenario %d, %s: %s: %s", t[0], t[1], type(err).__name__, err)
                emit(_crash_record(seed, t, config, f"{type(err).__name__}: {err}"))
            else:
                emit(fut.result())
            fut.release()
            nxt = next(todo, None)
            if nxt is not None:
                submit(nxt)
    finally:
        client.close()


# =========================================================================================
# the run
# =========================================================================================
def run_bench(
    out: str | os.PathLike[str],
    *,
    n: int,
    seed: int,
    planners: Sequence[str] | str | None = None,
    config: ScenarioConfig | None = None,
    workers: int = 1,
    dask: str | None = None,
    report: bool = True,
    mp_context: str = "spawn",
) -> dict[str, Any]:
    """Run (or resume) the benchmark into ``out``; return the summary.

    Parameters
    ----------
    out : path
        Output folder: ``run.json``, ``results.jsonl``, ``summary.json``, ``report.md``.
    n : int
        Scenarios ``0 .. n-1``.
    seed : int
        Benchmark seed of :func:`rvp_pymunk.dataset.scenario`.
    planners : sequence of str or comma-separated str, optional
        Keys of :data:`PLANNERS` (default: all).
    config : ScenarioConfig, optional
        Scenario generator knobs (default ``ScenarioConfig()``).
    workers : int
        ``1``: in this process; ``K > 1``: a pool of ``K`` worker processes.
    dask : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); overrides ``workers``.
    report : bool
        Also write ``report.md`` and its plots (the summary is always written).
    mp_context : str
        Start method of the worker processes (``"spawn"`` by default: the task function
        is importable, so nothing depends on fork).

    Returns
    -------
    dict
        What :func:`summarize` returns.

    Raises
    ------
    InputError
        For bad arguments and for a folder that holds another run: a restart must use the
        same ``seed`` and ``config``; ``n`` may grow and planners may be added (the stored
        arguments are then extended), nothing else changes.
    """
    for name, v, low in (("n", n, 1), ("seed", seed, 0), ("workers", workers, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise InputError(f"{name}: expected an integer >= {low}, got {v!r}")
    names = _planner_list(planners)
    cfg = ScenarioConfig() if config is None else config
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    run_path, results = directory / RUN_JSON, directory / RESULTS
    with _lock(directory):
        wanted = _run_args(n, seed, names, cfg)
        if run_path.exists():
            run = _merge_run(_read_run(run_path), wanted, run_path)
        elif results.exists() and results.stat().st_size > 0:
            raise InputError(f"{results}: records without {RUN_JSON}; use another --out")
        else:
            run = wanted
        old = _read_results(results, repair=True)
        done: set[tuple[int, str]] = set()
        for rec in old:
            key = (int(rec.get("id", -1)), str(rec.get("planner")))
            if rec.get("seed") != seed:
                raise InputError(f"{results}: a record of seed {rec.get('seed')}, not {seed}")
            if key in done:
                log.warning("%s: duplicate record %s (kept the first)", results, key)
            done.add(key)
        write_json(run_path, run)
        tasks = [(i, p) for i in range(n) for p in names if (i, p) not in done]
        total = n * len(names)
        log.info("bench: %d tasks, %d already recorded, %d to run", total, total - len(tasks),
                 len(tasks))
        prog = Progress(total, "bench")
        prog.update(total - len(tasks))
        writer = _Writer(results, done, prog)
        plain = cfg.to_dict()
        try:
            if not tasks:
                pass
            elif dask is not None:
                _run_dask(tasks, seed, plain, writer, dask)
            elif workers == 1:
                _run_local(tasks, seed, plain, writer)
            else:
                _run_pool(tasks, seed, plain, writer, workers, mp_context)
        finally:
            writer.close()
            prog.close()
        summary = summarize(directory)
        if report:
            write_report(directory)
    return summary


# =========================================================================================
# summary and report
# =========================================================================================
def _median(xs: Iterable[Any]) -> float | None:
    v = [float(x) for x in xs if x is not None]
    return float(np.median(v)) if v else None


def _percentile(xs: Iterable[Any], q: float) -> float | None:
    v = [float(x) for x in xs if x is not None]
    return float(np.percentile(v, q)) if v else None


def _rate(k: int, n: int) -> float | None:
    return k / n if n else None


def _planner_stats(recs: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in recs if r.get("error") is None]
    feas = [r for r in recs if r.get("feasible")]
    coll = [r for r in recs if r.get("path_collides")]
    wins = sum(bool(r.get("verified")) for r in recs)
    statuses: dict[str, int] = {}
    for r in recs:
        statuses[str(r.get("status"))] = statuses.get(str(r.get("status")), 0) + 1
    disagree = sum(
        r.get("clearance_exact") is not None and r.get("safety_margin") is not None
        and bool(r["verified"]) != (r["clearance_exact"] >= r["safety_margin"] - 1e-9)
        for r in ok
    )
    return {
        "n": len(recs),
        "success": wins,
        "success_rate": _rate(wins, len(recs)),
        "feasible_n": len(feas),
        "feasible_success_rate": _rate(sum(bool(r.get("verified")) for r in feas), len(feas)),
        "colliding_n": len(coll),
        "colliding_success_rate": _rate(sum(bool(r.get("verified")) for r in coll), len(coll)),
        "safe_claimed": sum(bool(r.get("safe")) for r in recs),
        "false_safe": sum(bool(r.get("false_safe")) for r in recs),
        "errors": sum(r.get("error") is not None for r in recs),
        "endpoint_failures": sum(r.get("endpoints_ok") is False for r in ok),
        "left_grid": sum(r.get("in_grid") is False for r in ok),
        "exact_disagreements": int(disagree),
        "median_time_s": _median(r.get("time_s") for r in recs),
        "p99_time_s": _percentile((r.get("time_s") for r in recs), 99),
        "median_deviation": _median(r.get("deviation") for r in ok),
        "median_mse_cross_track": _median(r.get("mse_cross_track") for r in ok),
        "median_length_ratio": _median(r.get("length_ratio") for r in ok),
        "statuses": dict(sorted(statuses.items())),
    }


def _scenarios(records: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    """Difficulty fields of each scenario id (from its first record that has them)."""
    out: dict[int, dict[str, Any]] = {}
    for r in records:
        if r.get("feasible") is not None and int(r["id"]) not in out:
            out[int(r["id"])] = r
    return out


def summarize(directory: str | os.PathLike[str], *, write: bool = True) -> dict[str, Any]:
    """Statistics per planner from ``directory/results.jsonl`` alone; ``summary.json``.

    Success is the paper's: the returned path is verified collision-free (``verified``).

    Parameters
    ----------
    directory : path
        A benchmark folder.
    write : bool
        Write ``directory/summary.json`` (atomically).

    Returns
    -------
    dict
        ``{"planners": {name: {"n", "success_rate", "feasible_success_rate", "false_safe",
        "median_time_s", "p99_time_s", "median_deviation", "errors", ...}}, "n_scenarios",
        "feasible", "path_collides", "records"}`` (rates are ``None`` over no scenario).
    """
    d = Path(directory)
    records = load_records(d)
    by_planner: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by_planner.setdefault(str(r.get("planner")), []).append(r)
    order = {name: k for k, name in enumerate(PLANNERS)}  # registry order, then by name
    names = sorted(by_planner, key=lambda p: (order.get(p, len(order)), p))
    scen = _scenarios(records)
    summary = {
        "planners": {p: _planner_stats(by_planner[p]) for p in names},
        "n_scenarios": len({int(r["id"]) for r in records}),
        "feasible": sum(bool(s.get("feasible")) for s in scen.values()),
        "path_collides": sum(bool(s.get("path_collides")) for s in scen.values()),
        "records": len(records),
        "seeds": sorted({int(r["seed"]) for r in records}),
    }
    if write:
        write_json(d / SUMMARY, summary)
    return summary


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{1e3 * x:.1f}"


def _num(x: float | None, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def summary_table(summary: dict[str, Any]) -> str:
    """The per-planner table of a summary, as Markdown."""
    head = ("| planner | n | success | feasible | global path collides | false safe | errors "
            "| left grid | median dP [m²] | median MSE [m²] | median length ratio "
            "| median time [ms] | p99 time [ms] |\n" + "|---" * 13 + "|\n")
    rows = []
    for name, s in summary["planners"].items():
        rows.append(
            f"| {name} | {s['n']} | {_pct(s['success_rate'])} | {_pct(s['feasible_success_rate'])} "
            f"| {_pct(s['colliding_success_rate'])} | {s['false_safe']} | {s['errors']} "
            f"| {s['left_grid']} "
            f"| {_num(s['median_deviation'])} | {_num(s['median_mse_cross_track'])} "
            f"| {_num(s['median_length_ratio'], '.4f')} | {_ms(s['median_time_s'])} "
            f"| {_ms(s['p99_time_s'])} |"
        )
    return head + "\n".join(rows) + "\n"


def _figure(size: tuple[float, float]) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, target: Path) -> Path:
    def write(p: Path) -> None:
        fig.savefig(p, format="png", dpi=100, bbox_inches="tight")

    return atomic_write(target, write)


def _bins(values: FloatArray, k: int) -> FloatArray:
    edges = np.unique(np.quantile(values, np.linspace(0.0, 1.0, k + 1)))
    if len(edges) < 2:
        edges = np.array([values.min(), values.min() + 1.0])
    return np.asarray(edges, dtype=np.float64)


def _plot_difficulty(records: list[dict[str, Any]], planners: list[str], target: Path) -> Path:
    fig = _figure((11.0, 4.2))
    axes = fig.subplots(1, 2)
    for ax, key, label in ((axes[0], "n_objects", "objects in the scenario"),
                           (axes[1], "collision_fraction", "share of the global path in collision")):
        vals = np.array([float(r[key]) for r in records if r.get(key) is not None])
        if len(vals) == 0:
            continue
        edges = _bins(vals, 6)
        for p in planners:
            rs = [r for r in records if r["planner"] == p and r.get(key) is not None]
            x = np.array([float(r[key]) for r in rs])
            ok = np.array([bool(r.get("verified")) for r in rs])
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
            centres, rates = [], []
            for b in range(len(edges) - 1):
                sel = idx == b
                if sel.any():
                    centres.append(0.5 * (edges[b] + edges[b + 1]))
                    rates.append(100.0 * ok[sel].mean())
            ax.plot(centres, rates, "o-", label=p)
        ax.set_xlabel(label + " (quantile bins)")
        ax.set_ylabel("success (verified collision-free) [%]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Success by difficulty")
    return _save(fig, target)


def _plot_ecdf(records: list[dict[str, Any]], planners: list[str], key: str, xlabel: str,
               target: Path, linthresh: float) -> Path:
    fig = _figure((7.0, 4.5))
    ax: Axes = fig.subplots()
    for p in planners:
        v = np.sort([float(r[key]) for r in records if r["planner"] == p and r.get(key) is not None])
        if len(v):
            ax.step(v, np.arange(1, len(v) + 1) / len(v), where="post", label=p)
    ax.set_xscale("symlog", linthresh=linthresh)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of scenarios")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, target)


def _worst(records: list[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """The ``k`` worst records: errors, then unverified by clearance, then by deviation."""

    def key(r: dict[str, Any]) -> tuple[int, float]:
        if r.get("error") is not None:
            return (0, 0.0)
        if not r.get("verified"):
            return (1, float(r.get("clearance_exact") or 0.0))
        return (2, -float(r.get("mse_cross_track") or 0.0))

    return sorted(records, key=lambda r: (*key(r), int(r["id"])))[:k]


def _plot_gallery(worst: list[dict[str, Any]], config: ScenarioConfig, target: Path) -> Path:
    from ..viz.plots import plot_result

    cols = min(3, len(worst))
    rows = math.ceil(len(worst) / cols)
    fig = _figure((5.0 * cols, 5.0 * rows))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, r in zip(axes, worst, strict=False):
        s = scenario(int(r["id"]), int(r["seed"]), config)
        head = f"#{s.id}: {r['status']}, verified={r['verified']}"
        try:
            res = plan(s.global_path, s.grid, rvp_params(s))
            plot_result(res, s.grid, s.global_path, ax=ax,
                        title=f"{head}\nclearance {res.min_clearance:.3f} m "
                              f"(d_c {s.safety_margin:g}), dP {res.deviation:.3g} m²")
        except Exception as exc:
            ax.set_title(f"{head}\n{type(exc).__name__}: {exc}", fontsize=9)
    for ax in axes[len(worst):]:
        ax.set_axis_off()
    fig.suptitle("rvp: the worst cases (rerun from the scenario seed)")
    return _save(fig, target)


def write_report(directory: str | os.PathLike[str]) -> Path:
    """``report.md`` and its plots from ``results.jsonl`` (and ``run.json`` for the gallery).

    Plots: ``success_by_difficulty.png``, ``deviation.png`` and ``time.png`` (distributions
    per planner), ``worst_rvp.png`` (at most 6 worst cases of ``rvp``, each rerun from its
    scenario seed). Every file is written atomically. Returns the path of ``report.md``.
    """
    d = Path(directory)
    summary = summarize(d, write=False)
    records = load_records(d)
    planners = list(summary["planners"])
    run = _read_run(d / RUN_JSON) if (d / RUN_JSON).exists() else None
    plots = [
        ("Success by difficulty", _plot_difficulty(records, planners, d / "success_by_difficulty.png")),
        ("Mean squared cross-track error (distribution)",
         _plot_ecdf(records, planners, "mse_cross_track", "mean squared cross-track error [m²]",
                    d / "deviation.png", 1e-4)),
        ("Planning time (distribution)",
         _plot_ecdf(records, planners, "time_s", "planning time [s]", d / "time.png", 1e-3)),
    ]
    rvp_recs = [r for r in records if r["planner"] == "rvp"]
    if rvp_recs and run is not None:
        cfg = ScenarioConfig.from_dict(run["config"])
        plots.append(("rvp: worst cases", _plot_gallery(_worst(rvp_recs, 6), cfg,
                                                        d / "worst_rvp.png")))
    lines = [
        "# RVP benchmark report",
        "",
        f"{summary['records']} records, {summary['n_scenarios']} scenarios "
        f"(seed {', '.join(map(str, summary['seeds']))}), {summary['feasible']} certified "
        f"feasible, {summary['path_collides']} whose global path collides.",
        "",
        "Success = the returned path is verified collision-free by the benchmark's own dense "
        "check (the paper's !delta_c). *feasible*: over the certified-feasible scenarios; "
        "*global path collides*: over the scenarios where the input path is in collision. "
        "*left grid*: paths that leave the sensed grid (nothing is known there, so the check "
        "sees no obstacle). dP sums over the returned points and so depends on how densely a "
        "planner samples its path; the MSE (mean over the path densified to res/10) does not. "
        f"The paper reports {100 * PAPER_SUCCESS:.1f} % for RVP over 10,000 scenarios.",
        "",
        summary_table(summary),
    ]
    if run is not None:
        lines += ["", "Scenario configuration: `" + json.dumps(run["config"], sort_keys=True)
                  + "`", ""]
    for title, p in plots:
        lines += [f"## {title}", "", f"![{title}]({p.name})", ""]
    text = "\n".join(lines)

    def write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    return atomic_write(d / REPORT, write)


# =========================================================================================
# the commands
# =========================================================================================
def _config(args: argparse.Namespace) -> ScenarioConfig:
    kw: dict[str, Any] = {}
    if args.resolution is not None:
        kw["resolution"] = args.resolution
    if args.map_size is not None:
        kw["map_size"] = tuple(args.map_size)
    if args.clutter is not None:
        kw["clutter"] = tuple(args.clutter)
    if args.curvature is not None:
        kw["curvature"] = tuple(args.curvature)
    return ScenarioConfig(**kw)


def _cmd_dataset(args: argparse.Namespace) -> int:
    if args.n < 1 or args.seed < 0:
        raise InputError("--n must be >= 1 and --seed >= 0")
    cfg = _config(args)
    prog = Progress(args.n, "dataset")
    stats = {"feasible": 0, "collides": 0}

    def scenarios() -> Iterator[Scenario]:
        for i in range(args.n):
            s = scenario(i, args.seed, cfg)
            stats["feasible"] += s.feasible
            stats["collides"] += s.path_collides
            prog.update(i + 1)
            yield s

    index = save(scenarios(), args.out)
    prog.close()
    print(f"{args.n} scenarios (seed {args.seed}) -> {index.parent}: "
          f"feasible {100 * stats['feasible'] / args.n:.1f} %, "
          f"global path collides {100 * stats['collides'] / args.n:.1f} %")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if args.report_only:
        summary = summarize(out)
        write_report(out)
        print(summary_table(summary), end="")
        print(f"-> {out / SUMMARY}, {out / REPORT}")
        return 0
    if args.n is None or args.seed is None:
        raise InputError("--n and --seed are required (unless --report-only)")
    if args.dask is not None and args.workers is not None:
        raise InputError("--workers and --dask exclude each other")
    t0 = time.perf_counter()
    summary = run_bench(out, n=args.n, seed=args.seed, planners=args.planners,
                        config=_config(args), dask=args.dask,
                        workers=1 if args.workers is None else args.workers)
    wall = time.perf_counter() - t0
    print(summary_table(summary), end="")
    print(f"{summary['records']} records, {summary['n_scenarios']} scenarios "
          f"({summary['feasible']} feasible) in {wall:.1f} s -> {out / SUMMARY}, {out / REPORT}")
    return 0


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--resolution", type=float, default=None, metavar="R",
                   help="grid cell size [m] (default 0.2)")
    p.add_argument("--map-size", type=float, nargs=2, default=None, metavar=("W", "H"),
                   help="map width and height [m] (default 20 20)")
    p.add_argument("--clutter", type=int, nargs=2, default=None, metavar=("LO", "HI"),
                   help="number of objects, a range (default 5 25)")
    p.add_argument("--curvature", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="curvature level of the global path, within [0, 1] (default 0 1)")


def register(sub: Any) -> None:
    """Add the ``dataset`` and ``bench`` commands to the ``rvp`` subparsers ``sub``."""
    d = sub.add_parser("dataset", help="write seeded benchmark scenarios (.npz) to a folder")
    d.add_argument("--n", type=int, required=True, help="number of scenarios")
    d.add_argument("--seed", type=int, required=True, help="benchmark seed")
    d.add_argument("--out", required=True, help="output folder")
    _add_config_args(d)
    d.set_defaults(func=_cmd_dataset)

    b = sub.add_parser("bench", help="run the planners on seeded scenarios (resumable)")
    b.add_argument("--n", type=int, default=None, help="number of scenarios")
    b.add_argument("--seed", type=int, default=None, help="benchmark seed")
    b.add_argument("--planners", default=None,
                   help=f"comma-separated planners (default all: {','.join(PLANNERS)})")
    b.add_argument("--workers", type=int, default=None, help="local worker processes (default 1)")
    b.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run on a Dask scheduler, e.g. tcp://host:8786")
    b.add_argument("--out", required=True, help="output folder (resumed if it holds a run)")
    b.add_argument("--report-only", action="store_true",
                   help="only recompute summary.json and report.md from results.jsonl")
    _add_config_args(b)
    b.set_defaults(func=_cmd_bench)
