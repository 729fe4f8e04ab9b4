"""The files of a benchmark run: ``results.jsonl`` (append-only, ``fsync``-ed, resumable)
and ``run.json`` (the run's arguments).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any

from .. import __version__
from .._shared.progress import Progress
from ..errors import InputError
from .dataset import ScenarioConfig
from .planners import PLANNERS, UNAVAILABLE

__all__ = [
    "RECORD_FIELDS",
    "REPORT",
    "RESULTS",
    "RUN_FILES",
    "RUN_JSON",
    "SUMMARY",
    "FolderLock",
    "ResultsWriter",
    "config_diff",
    "load_records",
    "lock_folder",
    "merge_run",
    "move_run_aside",
    "planner_list",
    "read_results",
    "read_run",
    "run_args",
    "unique_records",
]

log = logging.getLogger(__name__)

RUN_FORMAT = "rvp-bench-run"
RUN_VERSION = 1
RESULTS = "results.jsonl"
RUN_JSON = "run.json"
SUMMARY = "summary.json"
REPORT = "report.md"

RECORD_FIELDS = (
    "id", "seed", "planner", "status", "safe", "verified", "false_safe", "endpoints_ok", "in_grid",
    "clearance_dense", "clearance_exact", "safety_margin", "deviation", "mse_cross_track",
    "length_ratio", "max_curvature", "curvature_p95", "msd", "n_points", "steps", "iterations",
    "rescued", "time_s",
    "feasible", "n_objects", "curvature", "collision_fraction", "path_collides", "family",
    "error",
)  # fmt: skip
"""The keys of every record of ``results.jsonl`` (see ``docs/benchmark.md``)."""


# =========================================================================================
# the results file: append-only, fsync-ed, resumable
# =========================================================================================
def _encode(rec: dict[str, Any]) -> bytes:
    return (json.dumps(rec, sort_keys=True, allow_nan=False, separators=(",", ":")) + "\n").encode()


def read_results(path: Path, *, repair: bool) -> list[dict[str, Any]]:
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
    return read_results(path, repair=False)


def unique_records(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The first record of each ``(id, planner)``, in file order (a duplicated line, which
    the runner never writes but a hand-merged file may hold, counts once).

    Examples
    --------
    >>> recs = [{"id": 0, "planner": "a", "v": 1}, {"id": 0, "planner": "a", "v": 2}]
    >>> [r["v"] for r in unique_records(recs)]
    [1]
    """
    seen: set[tuple[int, str]] = set()
    out: list[dict[str, Any]] = []
    for r in records:
        key = (int(r.get("id", -1)), str(r.get("planner")))
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


class ResultsWriter:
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


@dataclasses.dataclass
class FolderLock:
    """The lock of :func:`lock_folder`: ``created`` when this call made ``.lock``; set
    ``discard`` to remove it again on release (a run that failed before it wrote anything)."""

    path: Path
    created: bool
    discard: bool = False


@contextlib.contextmanager
def lock_folder(directory: Path) -> Iterator[FolderLock]:
    """An exclusive lock on ``directory/.lock`` (POSIX), so two runs cannot share a folder.
    A lock file removed by its holder (``discard``) is removed before it is unlocked; a run
    that locked it meanwhile sees another file at the path, and locks that one instead."""
    path = directory / ".lock"
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield FolderLock(path, False)
        return
    for _ in range(100):
        created = not (path.exists() or path.is_symlink())
        fh = open(path, "a")  # closed below, after the unlock
        try:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                raise InputError(f"{directory}: another `rvp bench` is running on this folder") from None
            try:
                same = os.path.samestat(os.fstat(fh.fileno()), os.stat(path))
            except FileNotFoundError:
                same = False
            if not same:  # its holder removed it before we locked it: lock the new one
                continue
            lock = FolderLock(path, created)
            try:
                yield lock
            finally:
                if lock.discard and lock.created:
                    path.unlink(missing_ok=True)
                fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
            return
        finally:
            fh.close()
    raise InputError(f"{directory}: another `rvp bench` is running on this folder")


# =========================================================================================
# the run's arguments
# =========================================================================================
def run_args(n: int, seed: int, planners: list[str], config: ScenarioConfig) -> dict[str, Any]:
    """The contents of ``run.json`` for these arguments."""
    return {"format": RUN_FORMAT, "version": RUN_VERSION, "n": n, "seed": seed,
            "planners": planners, "config": config.to_dict(), "rvp_version": __version__}


def read_run(path: Path) -> dict[str, Any]:
    """``run.json``, checked (``InputError`` for an unreadable or foreign file)."""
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


def config_diff(old: dict[str, Any], new: dict[str, Any]) -> str:
    """The fields in which two :meth:`ScenarioConfig.to_dict` differ, comma-separated."""
    return ", ".join(sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k)))


def merge_run(old: dict[str, Any], new: dict[str, Any], where: Path) -> dict[str, Any]:
    """The resume rule: same seed, config and package version; planners may be added;
    ``n`` may change (a smaller ``n`` keeps every record but summarises only the ids below
    it)."""
    if old["seed"] != new["seed"]:
        raise InputError(f"{where}: this folder holds seed {old['seed']}, not {new['seed']}; "
                         "use another --out")
    if old.get("rvp_version") != new["rvp_version"]:
        raise InputError(f"{where}: this folder holds records of rvp-pymunk "
                         f"{old.get('rvp_version')}, not {new['rvp_version']}; use --restart "
                         "or another --out")
    if old["config"] != new["config"]:
        raise InputError(f"{where}: this folder holds another scenario configuration "
                         f"(differs in {config_diff(old['config'], new['config'])}); "
                         "use another --out")
    if new["n"] < old["n"]:
        log.warning("%s: n lowered from %d to %d: the records of ids >= %d are kept but left "
                    "out of the summary", where, old["n"], new["n"], new["n"])
    missing = [p for p in old["planners"] if p not in new["planners"]]
    if missing:
        raise InputError(f"{where}: --planners must include the folder's planners "
                         f"{','.join(old['planners'])} (missing {','.join(missing)})")
    planners = list(old["planners"]) + [p for p in new["planners"] if p not in old["planners"]]
    return {**old, "n": new["n"], "planners": planners}


RUN_FILES = (RUN_JSON, RESULTS, SUMMARY, REPORT, "success_by_difficulty.png", "deviation.png",
             "time.png", "worst_rvp.png")
"""The files of a run in its folder (what ``--restart`` moves aside)."""


def move_run_aside(directory: Path) -> Path | None:
    """Move the run files of ``directory`` (:data:`RUN_FILES`) into ``directory/previous-K``
    (``K`` the first free integer from 1); return that folder, ``None`` if there was none.
    Nothing is deleted."""
    present = [name for name in RUN_FILES if (directory / name).exists()]
    if not present:
        return None
    k = 1
    while (directory / f"previous-{k}").exists():
        k += 1
    target = directory / f"previous-{k}"
    target.mkdir()
    for name in present:
        os.replace(directory / name, target / name)
    log.warning("%s: the previous run moved to %s", directory, target)
    return target


def planner_list(planners: Sequence[str] | str | None) -> list[str]:
    """Planner names (a list or ``"a,b"``; ``None`` is all), checked against :data:`PLANNERS`."""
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


