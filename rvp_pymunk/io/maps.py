"""Read occupancy maps from files into an :class:`~rvp_pymunk.OccupancyGrid`.

Formats:

* **ROS map_server YAML + image** (:func:`read_ros_yaml`, :func:`write_ros_yaml`), decoded
  exactly as nav2_map_server's ``map_io`` does (trinary, scale and raw modes, ``negate``,
  channel averaging, alpha);
* a **plain image** read the same way with thresholds given in Python (:func:`read_image`);
* **Moving AI** ``.map`` benchmark grids (:func:`read_movingai`);
* **point clouds** in CSV or ``.npy`` (:func:`read_point_cloud`).

:func:`load_grid` picks the reader from the file suffix. Every problem with a file (missing,
unreadable, bad key, bad value) raises :class:`~rvp_pymunk.errors.InputError` whose message
starts with the file's path and names the key or line at fault.

Images and ``.map`` text store their first row at the *top*; the grid's row 0 is at the
bottom (the origin), so rows are flipped on reading and on writing.

Examples
--------
>>> import pathlib, tempfile
>>> with tempfile.TemporaryDirectory() as d:
...     csv = pathlib.Path(d) / "scan.csv"
...     _ = csv.write_text("x,y,weight\\n0.05,0.05,1\\n0.35,0.15,0.5\\n")
...     g = load_grid(csv, resolution=0.1)
>>> g.values.tolist()
[[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.5]]
"""

from __future__ import annotations

import contextlib
import inspect
import io
import logging
import math
import os
import re
from collections.abc import Callable, Sequence
from numbers import Real
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from .._shared.files import atomic_bytes
from ..core.environment import OccupancyGrid
from ..errors import InputError

__all__ = [
    "load_grid",
    "read_image",
    "read_movingai",
    "read_point_cloud",
    "read_ros_yaml",
    "write_ros_yaml",
]

log = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
PathArg = str | os.PathLike[str]
Unknown = str | float

_MODES = ("trinary", "scale", "raw")
# Moving AI terrain: passable and blocked characters.
_MOVINGAI_FREE = b".GS"
_MOVINGAI_BLOCKED = b"@OTW"
# GraphicsMagick (Q16, as nav2 links it) stores every channel as a 16-bit quantum.
_QUANTUM_MAX = 65535.0


# -- small helpers ----------------------------------------------------------------------------
def _fail(source: PathArg, what: str, line: int | None = None) -> InputError:
    where = f"{os.fspath(source)}, line {line}" if line is not None else os.fspath(source)
    return InputError(f"{where}: {what}")


def _read_bytes(path: Path, what: str = "file") -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise _fail(path, f"{what} not found") from None
    except IsADirectoryError:
        raise _fail(path, f"{what} is a directory") from None
    except OSError as exc:
        raise _fail(path, f"cannot read {what} ({exc.strerror or exc})") from None


def _read_text(path: Path) -> str:
    data = _read_bytes(path)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise _fail(path, f"not a text file (byte {exc.start}: {exc.reason})", line) from None


def _unknown_weight(unknown: object, source: PathArg) -> float:
    if isinstance(unknown, bool | np.bool_):
        pass  # True/False are no weights
    elif isinstance(unknown, str):
        if unknown.lower() == "occupied":
            return 1.0
        if unknown.lower() == "free":
            return 0.0
    elif isinstance(unknown, Real | np.floating | np.integer):
        w = float(unknown)
        if math.isfinite(w) and 0.0 <= w <= 1.0:
            return w
    raise _fail(
        source, f"unknown: expected 'occupied', 'free' or a weight in [0, 1], got {unknown!r}"
    )


def _number(value: object, name: str, source: PathArg, line: int | None = None) -> float:
    if isinstance(value, bool):
        raise _fail(source, f"{name}: expected a number, got {value!r}", line)
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise _fail(source, f"{name}: expected a number, got {value!r}", line) from None
    if not math.isfinite(v):
        raise _fail(source, f"{name}: must be finite, got {value!r}", line)
    return v


def _origin_xy(origin: object, source: PathArg) -> tuple[float, float]:
    try:
        vals = [float(v) for v in origin]  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise _fail(source, f"origin: expected (x, y), got {origin!r}") from None
    if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
        raise _fail(source, f"origin: expected two finite numbers (x, y), got {origin!r}")
    return vals[0], vals[1]


def _make_grid(
    values: FloatArray, resolution: float, origin: Sequence[float], source: PathArg
) -> OccupancyGrid:
    try:
        return OccupancyGrid(values, resolution=resolution, origin=origin)
    except InputError as exc:
        raise _fail(source, str(exc)) from None


# -- a small YAML reader, enough for map_server files -----------------------------------------
# PyYAML is not a dependency of the project; map_server YAML files are flat mappings of
# scalars and one list (``origin``), which this reader covers: ``key: value`` lines, flow lists
# ``[a, b, c]`` (also over several lines), block lists (``- a`` lines under ``key:``), single-
# and double-quoted strings and ``#`` comments. Anything else is an InputError naming the line.

_YamlValue = str | list[str] | None
_Doc = dict[str, tuple[int, _YamlValue]]
_NULLS = frozenset({"", "~", "null", "Null", "NULL"})
_KEY_RE = re.compile(
    r"""(?!-(?:\s|$))("(?:[^"\\]|\\.)*"|'(?:[^']|'')*'|[^\s"'#:\[\]{},][^:]*?)\s*:(?:\s+|$)(.*)$"""
)


def _strip_comment(line: str) -> str:
    """``line`` without a trailing ``# comment`` (a ``#`` inside quotes is kept)."""
    quote = ""
    i = 0
    while i < len(line):
        c = line[i]
        if quote:
            if quote == '"' and c == "\\":
                i += 2
                continue
            if c == quote:
                if quote == "'" and line[i + 1 : i + 2] == "'":
                    i += 2
                    continue
                quote = ""
        elif c in "\"'" and (i == 0 or line[i - 1] in " \t[,:-"):
            quote = c
        elif c == "#" and (i == 0 or line[i - 1] in " \t"):
            return line[:i].rstrip()
        i += 1
    return line.rstrip()


def _split_flow(text: str) -> list[str]:
    """Split the inside of a flow list at commas outside quotes."""
    parts: list[str] = []
    quote = ""
    start = 0
    i = 0
    while i < len(text):
        c = text[i]
        if quote:
            if quote == '"' and c == "\\":
                i += 2
                continue
            if c == quote:
                if quote == "'" and text[i + 1 : i + 2] == "'":
                    i += 2
                    continue
                quote = ""
        elif c in "\"'" and not text[start:i].strip():
            quote = c
        elif c == ",":
            parts.append(text[start:i])
            start = i + 1
        i += 1
    parts.append(text[start:])
    if parts and not parts[-1].strip() and len(parts) > 1:
        parts.pop()  # a trailing comma: "[1, 2, ]"
    if len(parts) == 1 and not parts[0].strip():
        return []
    return parts


_ESCAPES = {"\\": "\\", '"': '"', "/": "/", "n": "\n", "t": "\t", "r": "\r", "0": "\0", " ": " "}


def _scalar(token: str, source: PathArg, line: int) -> str | None:
    """The text of one scalar (quotes removed), or None for a YAML null."""
    t = token.strip()
    if t[:1] == '"':
        if len(t) < 2 or t[-1] != '"' or (t.endswith('\\"') and not t.endswith('\\\\"')):
            raise _fail(source, f"unterminated double-quoted string {t!r}", line)
        out: list[str] = []
        body = t[1:-1]
        i = 0
        while i < len(body):
            c = body[i]
            if c == "\\":
                esc = body[i + 1 : i + 2]
                if esc not in _ESCAPES:
                    raise _fail(source, f"unsupported escape \\{esc} in {t!r}", line)
                out.append(_ESCAPES[esc])
                i += 2
            elif c == '"':
                raise _fail(source, f"stray double quote in {t!r}", line)
            else:
                out.append(c)
                i += 1
        return "".join(out)
    if t[:1] == "'":
        if len(t) < 2 or t[-1] != "'" or "'" in t[1:-1].replace("''", ""):
            raise _fail(source, f"unterminated single-quoted string {t!r}", line)
        return t[1:-1].replace("''", "'")
    if t in _NULLS:
        return None
    if t[0] in "[]{}&*!|>%@`":
        raise _fail(
            source,
            f"unsupported YAML syntax {t!r} (a flat map_server file "
            "has only scalars and [x, y, yaw] lists)",
            line,
        )
    return t


def _parse_yaml(path: Path) -> _Doc:
    """Parse a flat map_server YAML file: ``{key: (line number, value)}``."""
    text = _read_text(path)
    lines = text.split("\n")
    doc: _Doc = {}
    n = 0
    while n < len(lines):
        lineno = n + 1
        raw = lines[n].rstrip("\r")
        n += 1
        if "\t" in raw[: len(raw) - len(raw.lstrip())]:
            raise _fail(path, "tab in indentation (YAML forbids tabs there)", lineno)
        line = _strip_comment(raw)
        if not line.strip():
            continue
        if line.strip() in ("---", "...") and not line[0].isspace():
            if line.strip() == "---" and doc:
                raise _fail(path, "a second YAML document is not supported", lineno)
            continue
        if line[0].isspace():
            raise _fail(
                path,
                "indented line: nested YAML is not supported in a map file "
                "(expected flat 'key: value' lines)",
                lineno,
            )
        m = _KEY_RE.match(line)
        if m is None:
            raise _fail(path, f"expected 'key: value', got {raw.strip()!r}", lineno)
        key_tok, rest = m.group(1), m.group(2).strip()
        key = _scalar(key_tok, path, lineno)
        if key is None or key == "":
            raise _fail(path, f"empty key in {raw.strip()!r}", lineno)
        if key in doc:
            raise _fail(path, f"duplicate key '{key}' (first on line {doc[key][0]})", lineno)
        value: _YamlValue
        if rest.startswith("["):
            # a flow list, possibly continued on the next lines
            buf = rest
            while not _closes(buf, path, lineno):
                if n >= len(lines):
                    raise _fail(path, f"key '{key}': unterminated list '['", lineno)
                buf += " " + _strip_comment(lines[n].rstrip("\r")).strip()
                n += 1
            close = _closes(buf, path, lineno)
            inner, after = buf[1 : close - 1], buf[close:]
            if after.strip():
                raise _fail(
                    path, f"key '{key}': unexpected text {after.strip()!r} after ']'", lineno
                )
            items: list[str] = []
            for part in _split_flow(inner):
                if not part.strip():
                    raise _fail(path, f"key '{key}': empty list item", lineno)
                item = _scalar(part, path, lineno)
                if item is None:
                    raise _fail(path, f"key '{key}': null list item", lineno)
                items.append(item)
            value = items
        elif rest == "":
            # a block list ("- item" lines) or null
            items = []
            while n < len(lines):
                nxt = _strip_comment(lines[n].rstrip("\r"))
                if not nxt.strip():
                    n += 1
                    continue
                mm = re.match(r"\s*-(?:\s+(.*)|$)", nxt)
                if mm is None:
                    break
                item = _scalar(mm.group(1) or "", path, n + 1)
                if item is None:
                    raise _fail(path, f"key '{key}': null list item", n + 1)
                items.append(item)
                n += 1
            value = items if items else None
        else:
            value = _scalar(rest, path, lineno)
        doc[key] = (lineno, value)
    return doc


def _closes(buf: str, source: PathArg, line: int) -> int:
    """Index just past the ``]`` closing the flow list that ``buf`` opens, or 0 if none yet."""
    quote = ""
    i = 1
    while i < len(buf):
        c = buf[i]
        if quote:
            if quote == '"' and c == "\\":
                i += 2
                continue
            if c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c in "[{":
            raise _fail(source, f"nested list or mapping in {buf.strip()!r} is not supported", line)
        elif c == "]":
            return i + 1
        i += 1
    return 0


# -- typed access to the parsed YAML -----------------------------------------------------------
def _require(doc: _Doc, key: str, path: Path) -> tuple[int, _YamlValue]:
    if key not in doc:
        raise _fail(path, f"missing required key '{key}'")
    line, value = doc[key]
    if value is None:
        raise _fail(path, f"key '{key}' has no value", line)
    return line, value


def _yaml_float(doc: _Doc, key: str, path: Path) -> float:
    line, value = _require(doc, key, path)
    if not isinstance(value, str):
        raise _fail(path, f"key '{key}': expected a number, got a list", line)
    return _number(value, f"key '{key}'", path, line)


def _yaml_bool_or_int(doc: _Doc, key: str, path: Path) -> bool:
    # nav2 reads ``negate`` as an int and, failing that, as a bool (yaml-cpp spellings)
    line, value = _require(doc, key, path)
    if isinstance(value, str):
        if re.fullmatch(r"[-+]?\d+", value):
            return int(value) != 0
        low = value.lower()
        if value in (low, low.capitalize(), low.upper()):
            if low in ("true", "yes", "on", "y"):
                return True
            if low in ("false", "no", "off", "n"):
                return False
    raise _fail(path, f"key '{key}': expected 0, 1, true or false, got {value!r}", line)


# -- image decoding (nav2 map_io) --------------------------------------------------------------
def _read_quanta(image_path: Path, source: PathArg) -> tuple[FloatArray, FloatArray | None]:
    """Pixels of an image as 16-bit quanta: colour ``(H, W, 3)`` and alpha ``(H, W)`` or None.

    The alpha channel follows GraphicsMagick's ``matte``: present for RGBA/LA/PA images and for
    images with a ``tRNS`` transparency entry.
    """
    if not image_path.exists():
        raise _fail(source, f"image file not found: {os.fspath(image_path)}")
    try:
        with Image.open(image_path) as img:
            img.load()
            mode = img.mode
            if mode.startswith("I;16") or mode == "I":
                grey = np.asarray(img, dtype=np.float64)
                grey = np.clip(grey, 0.0, _QUANTUM_MAX)
                colour = np.repeat(grey[:, :, None], 3, axis=2)
                return colour, None
            if mode == "F":
                raise ValueError("floating-point images are not supported")
            has_alpha = mode in ("RGBA", "LA", "PA", "RGBa", "La") or "transparency" in img.info
            conv = img.convert("RGBA" if has_alpha else "RGB")
            # 8-bit values v become the quanta v * 257 exactly (ScaleCharToQuantum)
            arr = np.asarray(conv, dtype=np.float64) * 257.0
    except InputError:
        raise
    except Exception as exc:  # Pillow raises many types for broken files
        raise _fail(
            source, f"cannot read image {os.fspath(image_path)} ({type(exc).__name__}: {exc})"
        ) from None
    if arr.ndim != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise _fail(source, f"image {os.fspath(image_path)} is empty")
    return arr[:, :, :3], (arr[:, :, 3] if has_alpha else None)


def _round_half_away(x: FloatArray) -> FloatArray:
    r = np.rint(x)
    ties = (x - np.floor(x)) == 0.5
    r[ties] = np.where(x[ties] >= 0, np.ceil(x[ties]), np.floor(x[ties]))
    return r


def _decode(
    colour: FloatArray,
    alpha: FloatArray | None,
    *,
    mode: str,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    unknown: float,
) -> FloatArray:
    """nav2 map_io's per-pixel rule, vectorised; returns weights in image row order."""
    if mode == "trinary":
        total = colour.sum(axis=2)
        count = 3
        if alpha is not None:  # "average in alpha with color channels in Trinary mode"
            total = total + alpha
            count = 4
        shade = (total / count) / _QUANTUM_MAX
        occ = shade if negate else 1.0 - shade
        out = np.where(occupied_thresh < occ, 1.0, np.where(occ < free_thresh, 0.0, unknown))
    elif mode == "scale":
        shade = (colour.sum(axis=2) / 3) / _QUANTUM_MAX
        occ = shade if negate else 1.0 - shade
        mid = np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0) / 100.0
        out = np.where(occupied_thresh < occ, 1.0, np.where(occ < free_thresh, 0.0, mid))
        if alpha is not None:
            out[alpha != _QUANTUM_MAX] = unknown
    else:  # raw: the grey value itself is the occupancy in percent; negate is ignored
        shade = (colour.sum(axis=2) / 3) / _QUANTUM_MAX
        pct = _round_half_away(shade * 255.0)
        out = np.where((pct >= 0) & (pct <= 100), pct / 100.0, unknown)
    return np.asarray(out, dtype=np.float64)


def _rotated_grid(
    values: FloatArray, resolution: float, x0: float, y0: float, yaw: float, source: PathArg
) -> OccupancyGrid:
    """Rotate the cells with weight > 0 about the origin by ``yaw`` and re-rasterise them."""
    h, w = values.shape
    i, j = np.nonzero(values > 0)
    c, s = math.cos(yaw), math.sin(yaw)
    u = (j + 0.5) * resolution
    v = (i + 0.5) * resolution
    pts = np.column_stack((x0 + c * u - s * v, y0 + s * u + c * v))
    cu = np.array([0.0, w, 0.0, w]) * resolution
    cv = np.array([0.0, 0.0, h, h]) * resolution
    cx, cy = x0 + c * cu - s * cv, y0 + s * cu + c * cv
    lo = np.array([cx.min(), cy.min()])
    shape = (
        max(1, math.ceil((cy.max() - lo[1]) / resolution)),
        max(1, math.ceil((cx.max() - lo[0]) / resolution)),
    )
    log.warning(
        "%s: origin yaw %.6g rad; the grid is axis-aligned, so its %d cells with weight > 0 "
        "were rotated into the world frame and re-rasterised at %g m (cells may merge or "
        "split; cells of weight 0 are not kept apart from the map's outside)",
        os.fspath(source),
        yaw,
        len(i),
        resolution,
    )
    try:
        return OccupancyGrid.from_points(
            pts, resolution, weights=values[i, j], origin=lo, shape=shape
        )
    except InputError as exc:
        raise _fail(source, str(exc)) from None


def _image_grid(
    image_path: Path,
    source: PathArg,
    *,
    resolution: float,
    origin: tuple[float, float, float],
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str,
    unknown: float,
) -> OccupancyGrid:
    colour, alpha = _read_quanta(image_path, source)
    values = _decode(
        colour,
        alpha,
        mode=mode,
        negate=negate,
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
        unknown=unknown,
    )
    values = np.ascontiguousarray(values[::-1])  # first image row is the top of the map
    x0, y0, yaw = origin
    if math.remainder(yaw, math.tau) == 0.0:
        return _make_grid(values, resolution, (x0, y0), source)
    return _rotated_grid(values, resolution, x0, y0, yaw, source)


def _check_params(
    source: PathArg,
    resolution: float,
    occupied_thresh: float,
    free_thresh: float,
    mode: str,
    *,
    yaml: bool,
) -> None:
    def name(key: str) -> str:
        return f"key '{key}'" if yaml else key

    if resolution <= 0:
        raise _fail(source, f"{name('resolution')}: must be positive, got {resolution!r}")
    for key, t in (("occupied_thresh", occupied_thresh), ("free_thresh", free_thresh)):
        if not 0.0 <= t <= 1.0:
            raise _fail(source, f"{name(key)}: must be in [0, 1], got {t!r}")
    if free_thresh > occupied_thresh:
        raise _fail(
            source,
            f"{name('free_thresh')} ({free_thresh!r}) must not exceed "
            f"occupied_thresh ({occupied_thresh!r})",
        )
    if mode == "scale" and free_thresh == occupied_thresh:
        raise _fail(source, f"{name('mode')} 'scale' needs free_thresh < occupied_thresh")


# -- public readers ----------------------------------------------------------------------------
def read_ros_yaml(path: PathArg, *, unknown: Unknown = "occupied") -> OccupancyGrid:
    """Read a ROS map_server map: the YAML file and the image it names.

    The keys are those of nav2_map_server's ``map_io``: ``image`` (path, relative to the YAML
    file unless absolute), ``resolution`` (m/pixel), ``origin`` ``[x, y, yaw]`` of the
    lower-left pixel, ``negate`` (an int, nonzero meaning true, or a bool),
    ``occupied_thresh``, ``free_thresh`` and the optional ``mode`` (``trinary`` by default,
    ``scale`` or ``raw``, any case). Other keys are ignored. Beyond nav2, the thresholds must lie
    in ``[0, 1]`` with ``free_thresh <= occupied_thresh`` (strictly less in ``scale`` mode).

    Each pixel is decoded with ``map_io``'s arithmetic (channels as the 16-bit quanta of the
    GraphicsMagick nav2 links, an 8-bit value ``v`` being ``257 v``): ``shade``
    is the mean of the red, green and blue channels in ``[0, 1]`` (in ``trinary`` mode an alpha
    channel, opaque = 1, is averaged in too) and ``p = 1 - shade`` (``shade`` with ``negate``).

    * ``trinary``: ``p > occupied_thresh`` is occupied (weight 1), ``p < free_thresh`` free
      (weight 0), anything else unknown; both comparisons are strict, as in ``map_io``.
    * ``scale``: as trinary, but a pixel between the thresholds gets the soft weight
      ``rint(100 (p - free_thresh) / (occupied_thresh - free_thresh)) / 100``; a pixel that is
      not fully opaque is unknown.
    * ``raw``: the grey value ``v`` (0..255) itself: ``0 <= v <= 100`` is the weight
      ``v / 100``, anything above (255 is ROS's unknown) is unknown; ``negate`` is ignored.

    The first image row is the top of the map; rows are flipped so that row 0 lies at the
    origin.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file.
    unknown : {"occupied", "free"} or float, default "occupied"
        Weight of the unknown cells: ``"occupied"`` (1) by default, because a planner must not
        drive into space it has not seen; ``"free"`` (0); or a weight in ``[0, 1]``.

    Returns
    -------
    OccupancyGrid
        Exact for ``yaw == 0``. For a nonzero yaw the cells with weight > 0 are rotated into the
        world frame and re-rasterised at the same resolution with
        :meth:`OccupancyGrid.from_points` over the bounding box of the rotated map (a warning is
        logged): the axis-aligned grid cannot hold a rotated one.

    Raises
    ------
    InputError
        Missing or unreadable YAML or image, missing key, bad value; the message names the
        file and the key.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     folder = pathlib.Path(d)
    ...     _ = (folder / "m.pgm").write_bytes(b"P5\\n3 2\\n255\\n" + bytes([0, 254, 205] * 2))
    ...     _ = (folder / "m.yaml").write_text(
    ...         "image: m.pgm\\nresolution: 0.5\\norigin: [-1.0, 2.0, 0.0]\\n"
    ...         "negate: 0\\noccupied_thresh: 0.65\\nfree_thresh: 0.196\\n")
    ...     g = read_ros_yaml(folder / "m.yaml", unknown=0.5)
    >>> g.values.tolist(), g.origin.tolist(), g.resolution
    ([[1.0, 0.0, 0.5], [1.0, 0.0, 0.5]], [-1.0, 2.0], 0.5)
    """
    yaml_path = Path(path)
    unknown_w = _unknown_weight(unknown, yaml_path)
    doc = _parse_yaml(yaml_path)

    line, image = _require(doc, "image", yaml_path)
    if not isinstance(image, str):
        raise _fail(yaml_path, "key 'image': expected a file name, got a list", line)
    if not image:
        raise _fail(yaml_path, "key 'image' is empty", line)
    image_path = Path(image)
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path

    resolution = _yaml_float(doc, "resolution", yaml_path)
    line, org = _require(doc, "origin", yaml_path)
    if not isinstance(org, list) or len(org) != 3:
        got = f"{len(org)} elements" if isinstance(org, list) else repr(org)
        raise _fail(yaml_path, f"key 'origin': expected a list [x, y, yaw], got {got}", line)
    x0, y0, yaw = (_number(v, "key 'origin'", yaml_path, line) for v in org)
    free_thresh = _yaml_float(doc, "free_thresh", yaml_path)
    occupied_thresh = _yaml_float(doc, "occupied_thresh", yaml_path)
    mode = "trinary"
    if "mode" in doc:
        line, m = _require(doc, "mode", yaml_path)
        if not isinstance(m, str) or m.lower() not in _MODES:
            raise _fail(yaml_path, f"key 'mode': expected trinary, scale or raw, got {m!r}", line)
        mode = m.lower()
    negate = _yaml_bool_or_int(doc, "negate", yaml_path)
    _check_params(yaml_path, resolution, occupied_thresh, free_thresh, mode, yaml=True)
    return _image_grid(
        image_path,
        yaml_path,
        resolution=resolution,
        origin=(x0, y0, yaw),
        negate=negate,
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
        mode=mode,
        unknown=unknown_w,
    )


def read_image(
    path: PathArg,
    *,
    resolution: float,
    origin: Sequence[float] = (0.0, 0.0, 0.0),
    negate: bool = False,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.25,
    mode: str = "trinary",
    unknown: Unknown = "occupied",
) -> OccupancyGrid:
    """Read a map image (PGM, PNG, ...) as :func:`read_ros_yaml` does, without a YAML file.

    Parameters
    ----------
    path : str or os.PathLike
        The image. Its first row is the top of the map.
    resolution : float
        Metres per pixel.
    origin : sequence of float, default (0, 0, 0)
        ``(x, y)`` or ``(x, y, yaw)`` of the lower-left pixel, as the YAML ``origin`` key.
    negate, occupied_thresh, free_thresh, mode, unknown
        As the YAML keys and the ``unknown`` policy of :func:`read_ros_yaml` (the thresholds
        default to nav2 map_saver's 0.65 and 0.25).

    Returns
    -------
    OccupancyGrid

    Raises
    ------
    InputError
        Missing or unreadable image, or a bad parameter; the message names the file.
    """
    image_path = Path(path)
    unknown_w = _unknown_weight(unknown, image_path)
    res = _number(resolution, "resolution", image_path)
    try:
        org = [float(v) for v in origin]
    except (TypeError, ValueError):
        raise _fail(image_path, f"origin: expected (x, y[, yaw]), got {origin!r}") from None
    if len(org) == 2:
        org.append(0.0)
    if len(org) != 3 or not all(math.isfinite(v) for v in org):
        raise _fail(image_path, f"origin: expected (x, y[, yaw]) finite, got {origin!r}")
    occ_t = _number(occupied_thresh, "occupied_thresh", image_path)
    free_t = _number(free_thresh, "free_thresh", image_path)
    if not isinstance(mode, str) or mode.lower() not in _MODES:
        raise _fail(image_path, f"mode: expected trinary, scale or raw, got {mode!r}")
    mode = mode.lower()
    if not isinstance(negate, bool | int | np.integer):
        raise _fail(image_path, f"negate: expected a bool, got {negate!r}")
    _check_params(image_path, res, occ_t, free_t, mode, yaml=False)
    return _image_grid(
        image_path,
        image_path,
        resolution=res,
        origin=(org[0], org[1], org[2]),
        negate=bool(negate),
        occupied_thresh=occ_t,
        free_thresh=free_t,
        mode=mode,
        unknown=unknown_w,
    )


def read_movingai(
    path: PathArg, *, resolution: float, origin: Sequence[float] = (0.0, 0.0)
) -> OccupancyGrid:
    """Read a Moving AI benchmark ``.map`` grid.

    The header is ``type octile``, ``height H``, ``width W`` and ``map`` on their own lines
    (``height`` and ``width`` in either order; a missing ``type`` line is accepted with a
    warning, as some distributed copies lack it), then ``H`` rows of ``W`` characters, the
    first row at the top of the map. ``.``, ``G`` and ``S`` (swamp) are free; ``@``, ``O``,
    ``T`` (trees) and ``W`` (water) are blocked, weight 1. Any other character is an error.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.map`` file.
    resolution : float
        Metres per cell (the file has none).
    origin : (float, float), default (0, 0)
        World position of the lower-left corner of the map.

    Returns
    -------
    OccupancyGrid
        ``H x W``, row 0 = the last row of the file.

    Raises
    ------
    InputError
        Bad header, wrong row count or length, unknown character; the message names the file
        and the line.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "tiny.map"
    ...     _ = f.write_text("type octile\\nheight 2\\nwidth 3\\nmap\\n@..\\n..T\\n")
    ...     g = read_movingai(f, resolution=1.0)
    >>> g.values.tolist()
    [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
    """
    p = Path(path)
    org = _origin_xy(origin, p)
    res = _number(resolution, "resolution", p)
    lines = [ln.rstrip("\r") for ln in _read_text(p).split("\n")]

    header: dict[str, tuple[int, str]] = {}
    n = 0
    while True:
        if n >= len(lines):
            raise _fail(p, "header: file ends before the 'map' line")
        words = lines[n].split()
        n += 1
        if not words:
            continue
        key = words[0].lower()
        if key == "map" and len(words) == 1:
            break
        if key not in ("type", "height", "width") or len(words) != 2:
            raise _fail(
                p,
                f"header: expected 'type octile', 'height H', 'width W' or 'map', "
                f"got {lines[n - 1].strip()[:40]!r}",
                n,
            )
        if key in header:
            raise _fail(p, f"header: duplicate '{key}' line (first on line {header[key][0]})", n)
        header[key] = (n, words[1])
    if "type" not in header:
        log.warning("%s: no 'type octile' header line; reading it as octile", os.fspath(p))
    elif header["type"][1].lower() != "octile":
        raise _fail(
            p,
            f"header: unsupported map type {header['type'][1]!r} (expected octile)",
            header["type"][0],
        )
    dims: dict[str, int] = {}
    for key in ("height", "width"):
        if key not in header:
            raise _fail(p, f"header: missing '{key}' line before 'map'", n)
        line, text = header[key]
        if not re.fullmatch(r"\d+", text) or int(text) < 1:
            raise _fail(p, f"header: {key} must be a positive integer, got {text!r}", line)
        dims[key] = int(text)
    h, w = dims["height"], dims["width"]
    first_row_line = n + 1

    rows = [ln.rstrip() for ln in lines[n:]]
    while rows and not rows[-1]:
        rows.pop()
    if len(rows) < h:
        raise _fail(
            p, f"expected {h} map rows after the 'map' line, found {len(rows)} (truncated file?)"
        )
    if len(rows) > h:
        raise _fail(p, f"extra data after the {h} map rows", first_row_line + h)
    for r, row in enumerate(rows):
        if len(row) != w:
            raise _fail(
                p, f"map row {r} has {len(row)} characters, expected width {w}", first_row_line + r
            )
    try:
        grid = np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(h, w)
    except UnicodeEncodeError as exc:
        r, col = divmod(exc.start, w)
        raise _fail(
            p, f"column {col + 1}: non-ASCII character {rows[r][col]!r}", first_row_line + r
        ) from None
    blocked = np.isin(grid, np.frombuffer(_MOVINGAI_BLOCKED, dtype=np.uint8))
    free = np.isin(grid, np.frombuffer(_MOVINGAI_FREE, dtype=np.uint8))
    bad = np.argwhere(~(blocked | free))
    if len(bad):
        r, col = (int(x) for x in bad[0])
        raise _fail(
            p,
            f"column {col + 1}: unknown terrain character {chr(grid[r, col])!r} "
            "(expected one of . G S @ O T W)",
            first_row_line + r,
        )
    values = np.ascontiguousarray(blocked[::-1], dtype=np.float64)
    return _make_grid(values, res, org, p)


def _load_csv(p: Path) -> FloatArray:
    rows: list[list[float]] = []
    ncols = 0
    seen_line = False
    for lineno, raw in enumerate(_read_text(p).split("\n"), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f.strip() for f in line.split(",")] if "," in line else line.split()
        try:
            nums = [float(f) for f in fields]
        except ValueError:
            if not seen_line:  # the first line may be a header such as "x,y,weight"
                seen_line = True
                continue
            raise _fail(p, f"not a number in {line[:60]!r}", lineno) from None
        seen_line = True
        if len(nums) not in (2, 3):
            raise _fail(p, f"expected 2 or 3 columns (x, y[, weight]), got {len(nums)}", lineno)
        if ncols and len(nums) != ncols:
            raise _fail(p, f"expected {ncols} columns like the first row, got {len(nums)}", lineno)
        ncols = len(nums)
        if not all(math.isfinite(v) for v in nums):
            raise _fail(p, f"NaN or infinite value in {line[:60]!r}", lineno)
        if ncols == 3 and nums[2] < 0:
            raise _fail(p, f"negative weight {nums[2]!r}", lineno)
        rows.append(nums)
    if not rows:
        return np.zeros((0, 2), dtype=np.float64)
    return np.array(rows, dtype=np.float64)


def _load_npy(p: Path) -> FloatArray:
    if not p.exists():
        raise _fail(p, "file not found")
    try:
        arr = np.load(p, allow_pickle=False)
    except Exception as exc:  # numpy raises ValueError, OSError, EOFError, ... for bad files
        raise _fail(p, f"cannot read .npy file ({type(exc).__name__}: {exc})") from None
    if not isinstance(arr, np.ndarray):
        with contextlib.suppress(Exception):
            arr.close()
        raise _fail(p, "expected a single .npy array, got an archive")
    if arr.dtype.kind not in "biuf":
        raise _fail(p, f"expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] not in (2, 3):
        raise _fail(p, f"expected an array of shape (N, 2) or (N, 3), got {arr.shape}")
    data = arr.astype(np.float64)
    bad = np.nonzero(~np.all(np.isfinite(data), axis=1))[0]
    if len(bad):
        raise _fail(p, f"NaN or infinite value in row {int(bad[0])}")
    if data.shape[1] == 3 and np.any(data[:, 2] < 0):
        raise _fail(p, f"negative weight in row {int(np.nonzero(data[:, 2] < 0)[0][0])}")
    return data


def read_point_cloud(
    path: PathArg,
    *,
    resolution: float,
    origin: Sequence[float] | None = None,
    shape: tuple[int, int] | None = None,
    padding: float = 0.0,
) -> OccupancyGrid:
    """Read a point cloud and rasterise it with :meth:`OccupancyGrid.from_points`.

    Parameters
    ----------
    path : str or os.PathLike
        ``.npy``: an array ``(N, 2)`` or ``(N, 3)``. Anything else is text: one point a line,
        ``x, y[, weight]`` separated by commas or whitespace, an optional header line first,
        ``#`` comments and blank lines skipped.
    resolution : float
        Cell size, metres.
    origin, shape, padding
        As :meth:`OccupancyGrid.from_points`: without ``origin``/``shape`` the grid covers the
        points plus ``padding`` metres. A cell holds the largest weight of its points (1 when
        the file has no weight column).

    Returns
    -------
    OccupancyGrid

    Raises
    ------
    InputError
        Missing file, a non-number, NaN or infinity, wrong column count, a negative weight; the
        message names the file and the line (or row).
    """
    p = Path(path)
    res = _number(resolution, "resolution", p)
    pad = _number(padding, "padding", p)
    org = None if origin is None else _origin_xy(origin, p)
    shp: tuple[int, int] | None = None
    if shape is not None:
        try:
            hw = tuple(int(s) for s in shape)
        except (TypeError, ValueError):
            raise _fail(p, f"shape: expected (rows, columns), got {shape!r}") from None
        if len(hw) != 2 or min(hw) < 1:
            raise _fail(p, f"shape: expected two positive integers, got {shape!r}")
        shp = (hw[0], hw[1])
    data = _load_npy(p) if p.suffix.lower() == ".npy" else _load_csv(p)
    weights = data[:, 2] if data.shape[1] == 3 else None
    try:
        return OccupancyGrid.from_points(
            data[:, :2], res, weights=weights, origin=org, shape=shp, padding=pad
        )
    except InputError as exc:
        raise _fail(p, str(exc)) from None


_READERS: dict[str, Callable[..., OccupancyGrid]] = {
    ".yaml": read_ros_yaml,
    ".yml": read_ros_yaml,
    ".map": read_movingai,
    ".csv": read_point_cloud,
    ".npy": read_point_cloud,
    ".png": read_image,
    ".pgm": read_image,
}


def load_grid(path: PathArg, **kw: Any) -> OccupancyGrid:
    """Read a map, choosing the reader from the file suffix.

    ``.yaml``/``.yml``: :func:`read_ros_yaml`; ``.map``: :func:`read_movingai`;
    ``.csv``/``.npy``: :func:`read_point_cloud`; ``.png``/``.pgm``: :func:`read_image` (a
    ROS-style trinary image by default). Keyword arguments go to the reader; ``.map``, point
    clouds and images need ``resolution``.

    Raises
    ------
    InputError
        An unsupported suffix, an option the reader does not take, a missing ``resolution``,
        or any error of the reader.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    reader = _READERS.get(suffix)
    if reader is None:
        raise _fail(
            p,
            f"unsupported map file type {suffix or '(no suffix)'!r} "
            f"(expected one of {', '.join(sorted(_READERS))})",
        )
    params = inspect.signature(reader).parameters
    options = [k for k, prm in params.items() if prm.kind is inspect.Parameter.KEYWORD_ONLY]
    for k in kw:
        if k not in options:
            raise _fail(p, f"option {k!r} is not one of {reader.__name__}'s: {', '.join(options)}")
    for k in options:
        if params[k].default is inspect.Parameter.empty and k not in kw:
            raise _fail(p, f"a {suffix} file needs {k}=... ({reader.__name__})")
    return reader(p, **kw)


# -- writing -----------------------------------------------------------------------------------
def _atomic_write(target: Path, data: bytes) -> None:
    """Write ``data`` to a temporary file beside ``target``, then rename it over ``target``."""
    atomic_bytes(target, data)


def _yaml_str(s: str) -> str:
    if re.fullmatch(r"[A-Za-z0-9_./][A-Za-z0-9_./ -]*(?<! )", s) and s not in _NULLS:
        return s
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def write_ros_yaml(
    grid: OccupancyGrid, yaml_path: PathArg, *, image: PathArg | None = None
) -> None:
    """Write ``grid`` as a ROS map_server map: a trinary image and its YAML file.

    Cells with weight > 0 become black (0, occupied), the others 254 (free); the YAML says
    ``mode: trinary``, ``negate: 0``, ``occupied_thresh: 0.65``, ``free_thresh: 0.25`` and
    ``origin: [x, y, 0]``, so :func:`read_ros_yaml` (or nav2) gives back the same occupied and
    free cells, origin and resolution, with weights 1. The first image row is the grid's top
    row. Both files are written atomically (a temporary file in the same folder, then
    ``os.replace``), the image first.

    Parameters
    ----------
    grid : OccupancyGrid
    yaml_path : str or os.PathLike
        The YAML file to write.
    image : str or os.PathLike, optional
        The image file, relative to the YAML file's folder unless absolute; written into the
        YAML as given. Default: the YAML file name with suffix ``.pgm``. A ``.pgm`` is a binary
        8-bit PGM (P5), a ``.png`` an 8-bit grey PNG.

    Raises
    ------
    InputError
        Not a grid, a missing folder, an unsupported image suffix, or a write failure.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> g = OccupancyGrid([[0, 0.4], [0, 0]], resolution=0.5, origin=(1.0, 2.0))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     write_ros_yaml(g, pathlib.Path(d) / "m.yaml")
    ...     back = read_ros_yaml(pathlib.Path(d) / "m.yaml")
    >>> back.values.tolist(), back.origin.tolist()
    ([[0.0, 1.0], [0.0, 0.0]], [1.0, 2.0])
    """
    target = Path(yaml_path)
    if not isinstance(grid, OccupancyGrid):
        raise _fail(target, f"expected an OccupancyGrid, got {type(grid).__name__}")
    if not target.parent.is_dir():
        raise _fail(target, f"folder {os.fspath(target.parent)} does not exist")
    image_ref = Path(target.with_suffix(".pgm").name) if image is None else Path(image)
    image_path = image_ref if image_ref.is_absolute() else target.parent / image_ref
    if not image_path.parent.is_dir():
        raise _fail(target, f"image folder {os.fspath(image_path.parent)} does not exist")
    if image_path.resolve() == target.resolve():
        raise _fail(target, "the image and the YAML file are the same file")
    suffix = image_path.suffix.lower()
    h, w = grid.shape
    pixels = np.where(grid.values[::-1] > 0, 0, 254).astype(np.uint8)
    if suffix == ".pgm":
        data = f"P5\n{w} {h}\n255\n".encode("ascii") + pixels.tobytes()
    elif suffix == ".png":
        buf = io.BytesIO()
        Image.fromarray(pixels, mode="L").save(buf, format="PNG")
        data = buf.getvalue()
    else:
        raise _fail(target, f"image: unsupported suffix {suffix!r} (expected .pgm or .png)")
    x0, y0 = (float(v) for v in grid.origin)
    text = (
        f"image: {_yaml_str(image_ref.as_posix())}\n"
        "mode: trinary\n"
        f"resolution: {float(grid.resolution)!r}\n"
        f"origin: [{x0!r}, {y0!r}, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.25\n"
    )
    try:
        _atomic_write(image_path, data)
        _atomic_write(target, text.encode("utf-8"))
    except OSError as exc:
        raise _fail(target, f"cannot write map ({exc.strerror or exc})") from None
