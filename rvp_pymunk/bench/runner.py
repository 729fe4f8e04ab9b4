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

import contextlib
import dataclasses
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
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np

from .._shared.files import atomic_bytes, write_json
from .._shared.progress import Progress
from .._shared.validate import integer
from .._shared.validate import seed as valid_seed
from ..core.metrics import cross_track_error, path_deviation, path_length
from ..errors import InputError
from .dataset import Scenario, ScenarioConfig, scenario
from .planners import PLANNERS, PlanLike
from .quality import curvatures, msd
from .records import (
    RECORD_FIELDS,
    RESULTS,
    RUN_JSON,
    FolderLock,
    ResultsWriter,
    lock_folder,
    merge_run,
    move_run_aside,
    planner_list,
    read_results,
    read_run,
    run_args,
)
from .report import summarize_and_report
from .scenario import MAX_SCENARIOS
from .verify import dense_samples, verify

__all__ = ["run_bench", "run_task"]

log = logging.getLogger(__name__)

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
    dense = dense_samples(path, s.grid.resolution / 10.0)
    e = cross_track_error(dense, gp)
    scale = max(1.0, float(np.abs(gp).max()))
    x0, x1, y0, y1 = s.grid.extent
    ends = max(float(np.hypot(*(path[0] - gp[0]))), float(np.hypot(*(path[-1] - gp[-1]))))
    safe = bool(res.safe)
    status = getattr(res.status, "value", res.status)
    rescued = getattr(res, "rescued", None)
    kappa = curvatures(path)  # one definition for both: points within rounding are one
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
        "max_curvature": float(kappa.max()) if len(kappa) else 0.0,
        "curvature_p95": float(np.percentile(kappa, 95)) if len(kappa) else 0.0,
        "msd": msd(path, gp),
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
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # drops a Ctrl-C pending since the start
    if hasattr(signal, "pthread_sigmask"):  # started with SIGINT blocked: see _spawning
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="rvp-bench-parent-watch", daemon=True).start()


@contextlib.contextmanager
def _spawning() -> Iterator[None]:
    """Around a ``submit`` (which starts a worker process when one is due): SIGINT blocked,
    so the process starts with it blocked and a terminal's Ctrl-C to the process group
    waits, while it imports, for :func:`_worker_init` to ignore it (it raised
    ``KeyboardInterrupt`` in the imports, a traceback per worker). Here, a Ctrl-C then
    arrives when the block ends."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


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
                            with _spawning():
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
                    with _spawning():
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


def _lost(address: str, what: str) -> InputError:
    """The one-line error of a run whose Dask cluster went away."""
    return InputError(f"--dask {address}: the cluster was lost ({what}); the records so far "
                      "are kept: run the same command again to resume")


_PACKAGES = ("rvp_pymunk", "numpy", "scipy", "pymunk")
"""The packages whose versions decide a record's bits: a Dask worker must run this
machine's."""


def _same_versions(client: Any, address: str) -> None:
    """``InputError`` for a worker that runs other versions of :data:`_PACKAGES` than this
    client (its records would mix with this machine's in one run)."""
    versions = client.get_versions(packages=list(_PACKAGES))
    here = versions["client"]["packages"]
    for worker, info in sorted(versions["workers"].items()):
        there = info["packages"]
        odd = [f"{p} {there.get(p)} (here {here.get(p)})" for p in _PACKAGES
               if there.get(p) != here.get(p)]
        if odd:
            raise InputError(f"--dask {address}: worker {worker} runs {', '.join(odd)}; "
                             "every worker must run this machine's versions")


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
        _same_versions(client, address)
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
            elif fut.status != "finished":  # cancelled or lost: the cluster, not the task
                raise _lost(address, f"task {t[0]}/{t[1]} came back {fut.status}")
            else:
                try:
                    rec = fut.result()
                except (OSError, CancelledError) as exc:  # the result's transfer broke
                    raise _lost(address, f"{type(exc).__name__}: {exc}") from None
                emit(rec)
            fut.release()
            nxt = next(todo, None)
            if nxt is not None:
                submit(nxt)
    finally:
        client.close()


# =========================================================================================
# the run
# =========================================================================================
def _outputs_after_a_failure(directory: Path, report: bool) -> None:
    """Rewrite the summary (and report) of a run that ended by an exception, so no stale
    summary outlives it; a failure here is logged, never raised over the original one."""
    if not (directory / RESULTS).exists() or (directory / RESULTS).stat().st_size == 0:
        return
    try:
        summarize_and_report(directory, report=report)
    except Exception as exc:
        log.warning("%s: the summary of the interrupted run was not written (%s: %s)",
                    directory, type(exc).__name__, exc)


def _done(old: list[dict[str, Any]], seed: int, results: Path) -> set[tuple[int, str]]:
    """The tasks ``(id, planner)`` the records ``old`` of ``results`` hold (all of ``seed``)."""
    done: set[tuple[int, str]] = set()
    for rec in old:
        key = (int(rec.get("id", -1)), str(rec.get("planner")))
        if rec.get("seed") != seed:
            raise InputError(f"{results}: a record of seed {rec.get('seed')}, not {seed}")
        if key in done:
            log.warning("%s: duplicate record %s (kept the first)", results, key)
        done.add(key)
    return done


def _folders_to_make(directory: Path) -> list[Path]:
    """The folders ``directory.mkdir(parents=True)`` will create, deepest first."""
    made: list[Path] = []
    p = directory
    while not (p.exists() or p.is_symlink()) and p != p.parent:
        made.append(p)
        p = p.parent
    return made


@dataclasses.dataclass
class _Setup:
    """What a bench call did to its folder before its first record, undone by :meth:`undo`
    when it fails before it records anything (a Dask scheduler that does not answer, a bad
    resume, Ctrl-C): the files it created go (``run.json``, an empty ``results.jsonl``, with
    the lock file on release), ``run.json`` gets its old bytes back and a run it moved aside
    by ``restart`` comes back. The files of a resumable run that were there before stay."""

    directory: Path
    lock: FolderLock
    new: set[str]
    old_run: bytes | None = None
    aside: Path | None = None
    undone: bool = False

    def undo(self) -> None:
        d = self.directory
        try:
            for name in sorted(self.new):
                p = d / name
                if name != RESULTS or (p.is_file() and p.stat().st_size == 0):
                    p.unlink(missing_ok=True)
            if self.old_run is not None and (d / RUN_JSON).read_bytes() != self.old_run:
                atomic_bytes(d / RUN_JSON, self.old_run)
            if self.aside is not None:
                for p in sorted(self.aside.iterdir()):
                    if not (d / p.name).exists():
                        os.replace(p, d / p.name)
                self.aside.rmdir()
        except OSError as exc:
            log.warning("%s: the folder could not be put back as it was (%s)", d, exc)
            return
        self.lock.discard = self.undone = True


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
    restart: bool = False,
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
        ``1``: in this process; ``K > 1``: a pool of ``K`` worker processes, at most 4 per
        core of this machine (more machines: ``dask``).
    dask : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); overrides ``workers``.
    report : bool
        Also write ``report.md`` and its plots (the summary is always written).
    mp_context : str
        Start method of the worker processes (``"spawn"`` by default: the task function
        is importable, so nothing depends on fork).
    restart : bool
        Start afresh: the folder's run files move to ``out/previous-K/`` first (nothing is
        deleted), so any ``n``, seed, planners and config are accepted.

    Returns
    -------
    dict
        What :func:`summarize` returns.

    Raises
    ------
    InputError
        For bad arguments and for a folder that holds another run: a resumed run must use
        the same ``seed`` and ``config``; planners may be added and ``n`` may change (a
        smaller ``n`` keeps the records of the ids above it but summarises only ``0 .. n-1``),
        nothing else changes.

    Notes
    -----
    ``summary.json`` (and with ``report``, ``report.md``) is rewritten from the unique
    records whenever the run ends: normally, and also when it ends by an error or Ctrl-C
    after records were written (the original exception then propagates).
    """
    integer(n, "n", low=1, high=MAX_SCENARIOS)
    # 4 per core: beyond, processes only cost memory (each holds numpy, scipy, pymunk)
    integer(workers, "workers", low=1, high=4 * (os.cpu_count() or 1))
    valid_seed(seed)
    names = planner_list(planners)
    cfg = ScenarioConfig() if config is None else config
    directory = Path(out)
    made = _folders_to_make(directory)
    directory.mkdir(parents=True, exist_ok=True)
    setup: _Setup | None = None
    try:
        with lock_folder(directory) as lock:
            setup = _Setup(directory, lock, {name for name in (RUN_JSON, RESULTS)
                                             if not (directory / name).exists()})
            return _run_in(setup, n=n, seed=seed, names=names, cfg=cfg, workers=workers,
                           dask=dask, report=report, mp_context=mp_context, restart=restart)
    except BaseException:
        if setup is not None and setup.undone:
            for folder in made:  # the folders this call made, once empty again
                try:
                    folder.rmdir()
                except OSError:
                    break
        raise


def _run_in(setup: _Setup, *, n: int, seed: int, names: list[str], cfg: ScenarioConfig,
            workers: int, dask: str | None, report: bool, mp_context: str,
            restart: bool) -> dict[str, Any]:
    """The body of :func:`run_bench`, in its locked folder ``setup.directory``."""
    directory = setup.directory
    run_path, results = directory / RUN_JSON, directory / RESULTS
    writer: ResultsWriter | None = None
    try:
        wanted = run_args(n, seed, names, cfg)
        if restart:
            setup.aside = move_run_aside(directory)
            setup.new = {name for name in (RUN_JSON, RESULTS) if not (directory / name).exists()}
        if run_path.exists():
            setup.old_run = run_path.read_bytes()
            run = merge_run(read_run(run_path), wanted, run_path)
        elif results.exists() and results.stat().st_size > 0:
            raise InputError(f"{results}: records without {RUN_JSON}; use another --out")
        else:
            run = wanted
        done = _done(read_results(results, repair=True), seed, results)
        write_json(run_path, run)
        tasks = [(i, p) for i in range(n) for p in names if (i, p) not in done]
        total = n * len(names)
        log.info("bench: %d tasks, %d already recorded, %d to run", total, total - len(tasks),
                 len(tasks))
        prog = Progress(total, "bench")
        prog.update(total - len(tasks))
        writer = ResultsWriter(results, done, prog)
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
    except BaseException:
        if writer is None or writer.written == 0:
            setup.undo()  # nothing recorded: the folder as it was before this call
        else:
            _outputs_after_a_failure(directory, report)
        raise
    return summarize_and_report(directory, report=report)
