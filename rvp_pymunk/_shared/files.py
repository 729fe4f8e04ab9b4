"""Atomic file writes: a file is either absent, its old self, or complete; never half-written."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "atomic_bytes",
    "atomic_path",
    "atomic_stream",
    "atomic_write",
    "is_within",
    "staged_outputs",
    "write_csv",
    "write_json",
]


def is_within(path: Path, folder: Path) -> bool:
    """Whether ``path`` is ``folder`` or lies inside it, links resolved (when that fails:
    assumed so, the safe answer for a check before replacing ``folder``)."""
    try:
        p, f = path.resolve(), folder.resolve()
    except (OSError, RuntimeError):
        return True
    return p == f or f in p.parents


def read_capped(path: Path, cap: int) -> bytes | None:
    """The bytes of ``path`` if it holds at most ``cap``, else None (having read ``cap + 1``
    at most: an endless or huge file costs no more); ``OSError`` as ``open`` raises it. The
    callers word their own errors (a scene file, a map)."""
    with open(path, "rb") as fh:
        data = fh.read(cap + 1)
    return data if len(data) <= cap else None


def _mode(target: Path) -> int:
    """The mode the file has, or the one a plain ``open()`` would give it."""
    try:
        return target.stat().st_mode & 0o777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``target`` (same suffix, so writers that pick the
    format from it work); when the block ends without error it is synced and renamed over
    ``target``, otherwise removed and ``target`` left as it was."""
    dest = Path(target)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.stem}.", suffix=dest.suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, _mode(dest))
        os.replace(tmp, dest)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write(target: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``target``, then rename it over."""
    with atomic_path(target) as tmp:
        write(tmp)
    return Path(target)


def atomic_stream(target: str | os.PathLike[str], write: Callable[[BinaryIO], Any]) -> Path:
    """Call ``write(fh)`` with a binary file object, atomically."""
    with atomic_path(target) as tmp, open(tmp, "wb") as fh:
        write(fh)
    return Path(target)


def atomic_bytes(target: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` atomically."""
    return atomic_stream(target, lambda fh: fh.write(data))


def write_json(target: str | os.PathLike[str], data: Any) -> Path:
    """JSON with sorted keys and a final newline, atomically."""
    text = json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n"
    return atomic_bytes(target, text.encode("utf-8"))


def write_csv(target: str | os.PathLike[str], path: NDArray[np.float64], header: str = "x,y") -> Path:
    """A polyline as CSV (``repr`` precision: reading it back gives the same floats)."""
    lines = [header] + [f"{x!r},{y!r}" for x, y in path.tolist()]
    return atomic_bytes(target, ("\n".join(lines) + "\n").encode("utf-8"))


def _user_path(exc: OSError, tmp: Path, dest: Path) -> OSError:
    """``exc`` with its file names under the staging folder ``tmp`` mapped into ``dest``."""
    def fix(name: object) -> object:
        if isinstance(name, str | os.PathLike):
            p = Path(name)
            try:
                rel = p.relative_to(tmp)
            except ValueError:
                return name
            # a temporary name of atomic_path (".stem.XXXX.suffix") stands for its target
            return str(dest / rel)
        return name

    new = type(exc)(exc.errno, exc.strerror or str(exc), fix(exc.filename))
    if exc.filename2 is not None:
        new = type(exc)(exc.errno, exc.strerror or str(exc), fix(exc.filename), None,
                        fix(exc.filename2))
    return new


@contextlib.contextmanager
def staged_outputs(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a fresh staging folder inside the output folder ``target``; a command writes
    all its outputs there. When the block ends without error, every file and folder in it
    is moved into ``target`` (a folder of the same name is replaced whole); otherwise none
    is, and ``target`` keeps its old outputs. Either way the staging folder is removed.

    An ``OSError`` raised in the block names the user's path (under ``target``), not the
    staging folder.
    """
    dest = Path(target)
    dest.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=dest, prefix=".rvp-staging-"))
    try:
        try:
            yield tmp
        except OSError as exc:
            raise _user_path(exc, tmp, dest) from None
        for item in sorted(tmp.iterdir()):
            final = dest / item.name
            if final.is_dir() and not final.is_symlink():
                shutil.rmtree(final)
            os.replace(item, final)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
