"""Atomic file writes: a file is either absent, its old self, or complete; never half-written.
Files written together (:func:`atomic_files`, :func:`staged_outputs`) are all new or all old,
short of a crash between their renames."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError

__all__ = [
    "FRAMES_OWN",
    "atomic_bytes",
    "atomic_files",
    "atomic_path",
    "atomic_stream",
    "atomic_write",
    "check_out_folder",
    "check_out_name",
    "check_outputs",
    "existing_ancestor",
    "is_within",
    "left_from_before",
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
    tmp = _temp_beside(dest)
    try:
        yield tmp
        _seal(tmp, dest)
        os.replace(tmp, dest)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _temp_beside(dest: Path) -> Path:
    """A new empty temporary file beside ``dest``, named ``.stem.XXXXXXXX.suffix``."""
    if dest.is_dir() and not dest.is_symlink():  # named here: the rename would name the temp file
        raise IsADirectoryError(errno.EISDIR, "is a folder, not a file to write", str(dest))
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.stem}.", suffix=dest.suffix)
    os.close(fd)
    return Path(name)


def _seal(tmp: Path, dest: Path) -> None:
    """Sync the written temporary file ``tmp`` and give it the mode ``dest`` has (or would)."""
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.chmod(tmp, _mode(dest))


def atomic_files(writes: Sequence[tuple[str | os.PathLike[str], bytes]]) -> list[Path]:
    """Write each ``(target, data)`` of ``writes``, all or nothing: every file is staged and
    synced beside its target first, then the targets are replaced in order, each by a rename.
    If a write or a rename fails, the targets already replaced get their old selves back (a
    hard link, else a copy, of each kept beside it until then) or, if absent before, are
    removed; the error is raised. The renames are not one: between two of them (or after a
    crash there) the first new file is beside the second old one, and an old file is kept
    in a ``.stem.XXXXXXXX.old`` folder beside it until the last rename."""
    staged: list[tuple[Path, Path]] = []
    kept: list[tuple[Path, Path | None]] = []  # each target replaced, and its old self
    try:
        for target, data in writes:
            dest = Path(target)
            staged.append((_temp_beside(dest), dest))
            staged[-1][0].write_bytes(data)
            _seal(*staged[-1])
        try:
            for tmp, dest in staged:
                old = _keep_old(dest)
                try:
                    os.replace(tmp, dest)
                except BaseException:
                    if old is not None:  # dest is its old self still
                        shutil.rmtree(old.parent, ignore_errors=True)
                    raise
                kept.append((dest, old))
        except BaseException as exc:
            for dest, old in reversed(kept):
                _put_back(dest, old, exc)
            kept.clear()  # put back: nothing left to remove
            raise
    finally:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        for _, old in kept:
            if old is not None:
                shutil.rmtree(old.parent, ignore_errors=True)
    return [dest for _, dest in staged]


def _keep_old(dest: Path) -> Path | None:
    """A hard link to what ``dest`` is (a file, or a symbolic link itself), else a copy, in a
    new folder beside it; None if there is nothing at ``dest``."""
    if not (dest.exists() or dest.is_symlink()):
        return None
    folder = Path(tempfile.mkdtemp(dir=dest.parent, prefix=f".{dest.stem}.", suffix=".old"))
    old = folder / dest.name
    try:
        try:
            os.link(dest, old, follow_symlinks=False)
        except (OSError, NotImplementedError):  # no hard links here
            if dest.is_symlink():
                os.symlink(os.readlink(dest), old)
            elif dest.is_file():
                shutil.copy2(dest, old)
            else:
                raise
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return old


def _put_back(dest: Path, old: Path | None, exc: BaseException) -> None:
    """Give ``dest`` its old self ``old`` back (None: remove it); if that fails too, say so
    in a note on ``exc`` and leave ``old`` where it is."""
    try:
        if old is None:
            dest.unlink(missing_ok=True)
        else:
            os.replace(old, dest)
            old.parent.rmdir()
    except OSError as err:
        where = "removed" if old is None else f"restored (its old self is {old})"
        exc.add_note(f"{dest}: could not be {where}: {err}")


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


FRAMES_OWN = ("frames/frame_*.png",)
"""The frames an earlier run of a command that dumps frames (``rvp animate``, ``rvp drive``,
``rvp replay``) wrote, for :func:`staged_outputs`' ``own``: a run with frames replaces them,
and the user's other files in ``frames/`` stay."""


def left_from_before(out: Path, names: Iterable[str]) -> list[str]:
    """Which of the optional outputs ``names`` (relative to ``out``; ``frames/``: its
    ``frame_*.png`` files) an earlier run left in ``out``, for a run that did not write them,
    to tell the user. Never removed: a symlink or a user's file may be among them."""
    left = []
    for name in names:
        path = out / name.rstrip("/")
        if name == "frames/" and path.is_dir():
            if next(path.glob("frame_*.png"), None) is not None:
                left.append(name)
        elif path.exists():
            left.append(name)
    return left


_TEMP_NAME = re.compile(r"\.(?P<stem>.+)\.[a-z0-9_]{8}(?P<suffix>(\.[^.]*)?)")
"""A temporary name of :func:`atomic_path` (``.stem.XXXXXXXX.suffix``)."""


def _user_name(name: str, tmp: Path, dest: Path) -> str:
    """A path under the staging folder ``tmp``, as the user's path under ``dest``: a
    temporary name of :func:`atomic_path` (``.stem.XXXXXXXX.suffix``) stands for its target,
    as the first component under ``tmp`` (a staged folder) or the last (a staged file);
    ``tmp`` and ``name`` are compared as absolute paths. Other names are kept as given."""
    try:
        rel = Path(os.path.abspath(name)).relative_to(os.path.abspath(tmp))
    except ValueError:
        return name
    parts = list(rel.parts)
    for k in {0, len(parts) - 1} if parts else ():
        m = _TEMP_NAME.fullmatch(parts[k])
        if m is not None:
            parts[k] = m["stem"] + m["suffix"]
    return str(dest.joinpath(*parts))


def _user_text(text: str, tmp: Path, dest: Path) -> str:
    """``text`` (an error message) with every path under ``tmp`` it names made the user's: a
    path starts the text or follows a space, quote, parenthesis or ``=``, and ends before
    a space, quote or colon (a full stop or comma after it is kept as it is)."""
    roots = sorted({str(tmp), os.path.abspath(tmp)}, key=len, reverse=True)
    pattern = re.compile(r"(?:^|(?<=[\s'\"(=]))(?:" + "|".join(re.escape(r) for r in roots)
                         + r")(?:/[^\s:'\"]*)?")

    def user(m: re.Match[str]) -> str:
        path = m.group(0)
        core = path.rstrip(".,;)")
        return _user_name(core, tmp, dest) + path[len(core):]

    return pattern.sub(user, text)


def _user_path(exc: OSError, tmp: Path, dest: Path) -> OSError:
    """``exc`` with its file names under the staging folder ``tmp`` mapped into ``dest``."""
    def fix(name: object) -> object:
        if isinstance(name, str | os.PathLike):
            return _user_name(os.fspath(name), tmp, dest)
        return name

    new = type(exc)(exc.errno, exc.strerror or str(exc), fix(exc.filename))
    if exc.filename2 is not None:
        new = type(exc)(exc.errno, exc.strerror or str(exc), fix(exc.filename), None,
                        fix(exc.filename2))
    return new


def existing_ancestor(path: Path) -> Path:
    """The nearest folder above ``path`` that exists (or is a symbolic link): where
    ``path.mkdir(parents=True)`` starts making folders."""
    up = path.parent
    while not (up.exists() or up.is_symlink()) and up != up.parent:
        up = up.parent
    return up


def check_out_name(text: str, what: str = "--out") -> None:
    """That the output folder or file ``text`` given as the option ``what`` names one:
    ``InputError`` naming ``what`` if it is empty or only white space (``Path("")`` is the
    current folder, whose earlier outputs a command would replace)."""
    if not text.strip():
        raise InputError(f"{what}: must name an output folder, got {text!r}")


def check_out_folder(out: Path, what: str = "--out") -> None:
    """That the output folder ``out`` (the option ``what``) is, or can be made, a writable
    folder; nothing is created. ``InputError`` naming ``out`` and ``what`` otherwise."""
    if out.is_symlink() and not out.exists():
        raise InputError(f"{out}: {what} is a broken symbolic link")
    if out.exists():
        if not out.is_dir():
            raise InputError(f"{out}: {what} is a file, not a folder")
        if not os.access(out, os.W_OK | os.X_OK):
            raise InputError(f"{out}: {what} folder is not writable")
        return
    up = existing_ancestor(out)
    if not up.is_dir():
        raise InputError(f"{out}: {what} cannot be made: {up} is a file, not a folder")
    if not os.access(up, os.W_OK | os.X_OK):
        raise InputError(f"{out}: {what} cannot be made: {up} is not writable")


def _in_the_way(final: Path, folder: bool) -> InputError | None:
    """The error for an existing ``final`` that an output file (``folder`` False) or an output
    folder may not replace: a folder where a file goes, anything but a folder where a folder
    goes (a symbolic link where a file goes is replaced, the link only)."""
    if folder:
        if not (final.exists() or final.is_symlink()) or (final.is_dir() and not final.is_symlink()):
            return None
        return InputError(f"{final}: is in the way of an output folder of that name (it is not a "
                          "folder); move it away or choose another output folder")
    if final.is_dir() and not final.is_symlink():
        return InputError(f"{final}: is a folder, where an output file of that name goes; move "
                          "it away or choose another output folder")
    return None


def check_outputs(out: Path, names: Iterable[str], what: str = "--out",
                  inputs: Iterable[Path] = ()) -> None:
    """:func:`check_out_folder`, then that no output of ``names`` (paths relative to ``out``,
    a folder's with a final ``/``) is in the way of something :func:`staged_outputs` would
    not replace, nor is (or holds) one of the ``inputs`` the command reads (a scene's path
    file named ``path.csv``); to call before the work, so a refusal costs nothing. Nothing
    is created."""
    check_out_folder(out, what)
    for name in names:
        final = out / name.rstrip("/")
        for source in inputs:
            if is_within(source, final):
                raise InputError(f"{what} {out}: the output {final} would replace {source}, "
                                 "which this command reads; write elsewhere")
        err = _in_the_way(final, name.endswith("/"))
        if err is not None:
            raise err


def _moves(tmp: Path, dest: Path) -> list[tuple[Path, Path]]:
    """The renames that move the staged tree ``tmp`` into ``dest``: a staged folder whole
    where ``dest`` has none of its name, else its entries one by one; ``InputError`` (and
    nothing moved) if an existing path is in the way (:func:`_in_the_way`)."""
    moves: list[tuple[Path, Path]] = []
    for item in sorted(tmp.iterdir()):
        final = dest / item.name
        is_folder = item.is_dir() and not item.is_symlink()
        err = _in_the_way(final, is_folder)
        if err is not None:
            raise err
        if is_folder and final.is_dir():
            moves += _moves(item, final)
        else:
            moves.append((item, final))
    return moves


def _files_of(moves: list[tuple[Path, Path]]) -> set[Path]:
    """The final paths of every file the renames put in place."""
    out: set[Path] = set()
    for src, final in moves:
        if src.is_dir() and not src.is_symlink():
            out |= {final / p.relative_to(src) for p in src.rglob("*")}
        else:
            out.add(final)
    return out


@contextlib.contextmanager
def staged_outputs(target: str | os.PathLike[str], own: Iterable[str] = ()) -> Iterator[Path]:
    """Yield a fresh staging folder inside the output folder ``target``; a command writes
    all its outputs there. When the block ends without error, every file in it is moved to
    its place under ``target``; otherwise none is, and ``target`` keeps its old outputs.
    Either way the staging folder is removed.

    Only the paths of the new outputs are replaced: a staged folder whose name exists as a
    folder is merged into it, the other files there kept. ``own`` holds glob patterns
    relative to ``target`` (``"frames/frame_*.png"``) of the files an earlier run of the
    command wrote: those this run did not write again are removed (plain files only). An
    existing folder where a file goes, or a non-folder where a folder goes, is refused with
    an ``InputError`` naming it, before anything is moved (:func:`check_outputs` tells so
    before the work).

    An ``OSError`` raised in the block names the user's path (under ``target``), not the
    staging folder. When the block fails (an error, Ctrl-C), the folders made for
    ``target`` go again if they are still empty: the file system is as it was.
    """
    dest = Path(target)
    made = _missing_folders(dest)
    dest.mkdir(parents=True, exist_ok=True)
    done = False
    try:
        yield from _staged(dest, own)
        done = True
    finally:
        if not done:
            for folder in made:  # the deepest first; one that holds anything stays
                try:
                    folder.rmdir()
                except OSError:
                    break


def _missing_folders(path: Path) -> list[Path]:
    """``path`` and those of its ancestors that do not exist yet, the deepest first."""
    out: list[Path] = []
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


def _staged(dest: Path, own: Iterable[str]) -> Iterator[Path]:
    """The body of :func:`staged_outputs` once ``dest`` exists."""
    tmp = Path(tempfile.mkdtemp(dir=dest, prefix=".rvp-staging-"))
    try:
        try:
            yield tmp
        except OSError as exc:
            raise _user_path(exc, tmp, dest) from None
        except InputError as exc:
            if len(exc.args) == 1 and type(exc).__str__ is BaseException.__str__:
                exc.args = (_user_text(str(exc), tmp, dest),)  # its own type, the user's paths
            raise
        moves = _moves(tmp, dest)
        written = _files_of(moves)
        for src, final in moves:
            try:
                os.replace(src, final)  # a rename within one folder's file system
            except OSError as exc:
                raise _user_path(exc, tmp, dest) from None
        for pattern in own:
            for old in sorted(dest.glob(pattern)):
                if old not in written and old.is_file() and not old.is_symlink():
                    old.unlink()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
