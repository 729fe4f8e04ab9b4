"""Atomic file writes: a file is either absent, its old self, or complete; never half-written."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

__all__ = ["atomic_bytes", "atomic_path", "atomic_stream", "atomic_write", "write_csv", "write_json"]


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
