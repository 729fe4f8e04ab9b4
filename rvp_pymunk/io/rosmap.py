"""ROS map_server maps, a YAML file and the image it names: :func:`read_ros_yaml` and
:func:`write_ros_yaml`.
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from PIL import Image

from .._shared.files import atomic_files
from ..core.environment import OccupancyGrid
from .image import MODES, check_params, image_grid
from .mapfile import PathArg, Unknown, fail, number, read_text, unknown_weight

__all__ = ["read_ros_yaml", "ros_yaml_image", "write_ros_yaml"]

# -- the YAML file, read by PyYAML ---------------------------------------------------------
# A map_server file is a flat mapping of scalars and lists of scalars. It is parsed by PyYAML's
# safe loader with these changes, so that a file reads as nav2 (yaml-cpp) and the reader before
# PyYAML read it:
# * numbers stay text (the int, float and timestamp resolvers are off) and are converted as
#   yaml-cpp converts text to a double: ``1e3`` (a string in YAML 1.1), ``010`` (octal 8 in
#   YAML 1.1) and ``'0.25'`` all read as the decimal they spell, and only decimal ASCII text
#   is a number (``0_5``, which Python's float() reads as 5, is refused, as by yaml-cpp);
# * a key given twice is an error naming both lines, not "the last one wins";
# * a tab between tokens is blank (``key:\tvalue``), as in YAML and yaml-cpp.
# YAML 1.1 booleans (true/false, yes/no, on/off in lower, Capital or UPPER case) become bools;
# ``negate`` takes them and the ints, and also y/n (yaml-cpp spellings), which stay text.
# Nested mappings and nested lists are refused in the keys map_server reads (none has one);
# other keys are ignored, nested or not, as nav2 ignores them.
_KEYS = frozenset(
    {"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"}
)

_NO_NUMBERS = frozenset(
    {"tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:timestamp"}
)


def _resolvers_without_numbers() -> dict[Any, list[tuple[str, re.Pattern[str]]]]:
    """The safe loader's implicit resolvers (first character -> (tag, regexp)) less numbers."""
    return {
        first: [(tag, rx) for tag, rx in resolvers if tag not in _NO_NUMBERS]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }


class _MapLoader(yaml.SafeLoader):  # type: ignore[misc]  # PyYAML ships no types
    """PyYAML's safe loader, numbers kept as text (:func:`_parse_yaml` refuses duplicate
    keys)."""

    yaml_implicit_resolvers = _resolvers_without_numbers()

    def scan_to_next_token(self) -> None:
        """PyYAML's, but a tab past a line's indentation (or inside ``[...]``) is blank, as YAML
        and yaml-cpp have it (``key:\tvalue``, a trailing tab, a tab before a comment); PyYAML
        takes spaces only."""
        if self.index == 0 and self.peek() == "\ufeff":
            self.forward()
        while True:
            while self.peek() == " " or (
                self.peek() == "\t" and (self.flow_level or self._past_indentation())
            ):
                self.forward()
            if self.peek() == "#":
                while self.peek() not in "\0\r\n\x85\u2028\u2029":
                    self.forward()
            if not self.scan_line_break():
                return
            if not self.flow_level:
                self.allow_simple_key = True

    def _past_indentation(self) -> bool:
        line: str = self.buffer[max(0, self.pointer - self.column) : self.pointer]
        return line.strip(" \t") != ""


_Value = str | bool | list[Any] | None
_Doc = dict[str, tuple[int, _Value]]


def _reads_as_text(s: str) -> bool:
    """``s`` written unquoted reads back as the string ``s`` (not a bool or null)."""
    return not any(rx.match(s) for _, rx in _MapLoader.yaml_implicit_resolvers.get(s[:1], []))


def _parse_yaml(path: Path) -> _Doc:
    """Parse a flat map_server YAML file: ``{key: (line number, value)}``."""
    text = read_text(path)
    try:
        loader = _MapLoader(text)  # its reader refuses control characters at once
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, exc.position) + 1
        raise fail(path, f"character #x{exc.character:04x} is not allowed in YAML", line) from None
    try:
        root = loader.get_single_node()
        if root is None:
            return {}
        if not isinstance(root, yaml.MappingNode):
            raise fail(path, "expected 'key: value' lines", root.start_mark.line + 1)
        seen: dict[tuple[str, str], int] = {}
        doc: _Doc = {}
        for key_node, value_node in root.value:
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode):
                continue  # a complex key: no map_server key
            name = (key_node.tag, key_node.value)
            if name in seen:
                raise fail(path, f"duplicate key {key_node.value!r} (first on line "
                                 f"{seen[name]})", line)
            seen[name] = line
            if key_node.value not in _KEYS or key_node.tag != "tag:yaml.org,2002:str":
                continue  # only the keys map_server reads are constructed: nav2 ignores the rest
            items = value_node.value if isinstance(value_node, yaml.SequenceNode) else []
            if isinstance(value_node, yaml.MappingNode) or any(
                not isinstance(item, yaml.ScalarNode) for item in items
            ):
                raise fail(
                    path,
                    f"key '{key_node.value}': nested YAML is not supported in a map file "
                    "(expected scalars and [x, y, yaw] lists)",
                    value_node.start_mark.line + 1,
                )
            doc[key_node.value] = (line, loader.construct_object(value_node, deep=True))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        what = "; ".join(s for s in (exc.context, exc.problem) if s) or "invalid YAML"
        raise fail(path, what, mark.line + 1 if mark is not None else None) from None
    except yaml.YAMLError as exc:
        raise fail(path, f"invalid YAML ({' '.join(str(exc).split())})") from None
    finally:
        loader.dispose()
    for key, (line, value) in doc.items():
        if isinstance(value, list) and any(v is None for v in value):
            raise fail(path, f"key '{key}': null list item", line)
    return doc


# -- typed access to the parsed YAML -----------------------------------------------------------
def _require(doc: _Doc, key: str, path: Path) -> tuple[int, _Value]:
    if key not in doc:
        raise fail(path, f"missing required key '{key}'")
    line, value = doc[key]
    if value is None:
        raise fail(path, f"key '{key}' has no value", line)
    return line, value


# yaml-cpp converts text with a C++ stream: decimal ASCII digits only. Python's float() also
# takes digit separators and non-ASCII digits ("0_5" is 5.0), which would misread a map.
_DECIMAL = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")
_NOT_FINITE = re.compile(r"[-+]?(?:inf|infinity|nan)", re.IGNORECASE)  # refused by number()


def _yaml_number(value: object, what: str, path: Path, line: int) -> float:
    if isinstance(value, str) and not (_DECIMAL.fullmatch(value) or _NOT_FINITE.fullmatch(value)):
        raise fail(path, f"{what}: expected a number, got {value!r}", line)
    return number(value, what, path, line)


def _yaml_float(doc: _Doc, key: str, path: Path) -> float:
    line, value = _require(doc, key, path)
    if isinstance(value, list):
        raise fail(path, f"key '{key}': expected a number, got a list", line)
    return _yaml_number(value, f"key '{key}'", path, line)


def _yaml_bool_or_int(doc: _Doc, key: str, path: Path) -> bool:
    # nav2 reads ``negate`` as an int and, failing that, as a bool (yaml-cpp spellings)
    line, value = _require(doc, key, path)
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        if re.fullmatch(r"[-+]?[0-9]+", value):
            return int(value) != 0
        low = value.lower()
        if value in (low, low.capitalize(), low.upper()):
            if low in ("true", "yes", "on", "y"):
                return True
            if low in ("false", "no", "off", "n"):
                return False
    raise fail(path, f"key '{key}': expected 0, 1, true or false, got {value!r}", line)


def _image_of(doc: _Doc, yaml_path: Path) -> Path:
    """The image file the map's YAML names (relative to the YAML's folder)."""
    line, image = _require(doc, "image", yaml_path)
    if not isinstance(image, str):
        what = "a list" if isinstance(image, list) else repr(image)
        raise fail(yaml_path, f"key 'image': expected a file name, got {what}", line)
    if not image:
        raise fail(yaml_path, "key 'image' is empty", line)
    if "\0" in image:  # a YAML "\0" escape; no file name holds one
        raise fail(yaml_path, f"key 'image': expected a file name, got {image!r}", line)
    image_path = Path(image)
    return image_path if image_path.is_absolute() else yaml_path.parent / image_path


def ros_yaml_image(path: PathArg) -> Path:
    """The image file a ROS map_server YAML names (as :func:`read_ros_yaml` reads it)."""
    return _image_of(_parse_yaml(Path(path)), Path(path))


def read_ros_yaml(path: PathArg, *, unknown: Unknown = "occupied") -> OccupancyGrid:
    """Read a ROS map_server map: the YAML file and the image it names.

    The keys are those of nav2_map_server's ``map_io``: ``image`` (path, relative to the YAML
    file unless absolute), ``resolution`` (m/pixel), ``origin`` ``[x, y, yaw]`` of the
    lower-left pixel, ``negate`` (an int, nonzero meaning true, or a bool),
    ``occupied_thresh``, ``free_thresh`` and the optional ``mode`` (``trinary`` by default,
    ``scale`` or ``raw``, any case). Other keys are ignored. Beyond nav2, the thresholds must lie
    in ``[0, 1]`` with ``free_thresh <= occupied_thresh`` (strictly less in ``scale`` mode).

    Each pixel is decoded with the arithmetic of nav2 Humble's ``map_io`` (and ROS 1
    map_server's rule; channels as the 16-bit quanta of the GraphicsMagick nav2 links, an
    8-bit value ``v`` being ``257 v``): ``shade``
    is the mean of the red, green and blue channels in ``[0, 1]`` (in ``trinary`` mode an alpha
    channel, opaque = 1, is averaged in too) and ``p = 1 - shade`` (``shade`` with ``negate``).

    * ``trinary``: ``p > occupied_thresh`` is occupied (weight 1), ``p < free_thresh`` free
      (weight 0), anything else unknown; both comparisons are strict, as in Humble's
      ``map_io``.
    * ``scale``: as trinary, but a pixel between the thresholds gets the soft weight
      ``rint(100 (p - free_thresh) / (occupied_thresh - free_thresh)) / 100``; a pixel that is
      not fully opaque is unknown.
    * ``raw``: the grey value ``v`` (0..255) itself: ``0 <= v <= 100`` is the weight
      ``v / 100``, anything above (255 is ROS's unknown) is unknown; ``negate`` is ignored.

    nav2 from Jazzy 1.3.7 on (Kilted, Rolling) decodes differently: ``p >= occupied_thresh``
    and ``p <= free_thresh`` in float32, colour greyed by luminance, and in ``trinary`` mode
    too every pixel not fully opaque unknown. The two agree on opaque grey images except at a
    pixel on a threshold (to float32 precision) or a rounding tie in ``scale`` mode.

    The first image row is the top of the map; rows are flipped so that row 0 lies at the
    origin. A nonzero yaw is applied (see Returns); nav2's costmaps and AMCL ignore it.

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
    unknown_w = unknown_weight(unknown, yaml_path)
    doc = _parse_yaml(yaml_path)

    image_path = _image_of(doc, yaml_path)

    resolution = _yaml_float(doc, "resolution", yaml_path)
    line, org = _require(doc, "origin", yaml_path)
    if not isinstance(org, list) or len(org) != 3:
        got = f"{len(org)} elements" if isinstance(org, list) else repr(org)
        raise fail(yaml_path, f"key 'origin': expected a list [x, y, yaw], got {got}", line)
    x0, y0, yaw = (_yaml_number(v, "key 'origin'", yaml_path, line) for v in org)
    free_thresh = _yaml_float(doc, "free_thresh", yaml_path)
    occupied_thresh = _yaml_float(doc, "occupied_thresh", yaml_path)
    mode = "trinary"
    if "mode" in doc:
        line, m = _require(doc, "mode", yaml_path)
        if not isinstance(m, str) or m.lower() not in MODES:
            raise fail(yaml_path, f"key 'mode': expected trinary, scale or raw, got {m!r}", line)
        mode = m.lower()
    negate = _yaml_bool_or_int(doc, "negate", yaml_path)
    check_params(yaml_path, resolution, occupied_thresh, free_thresh, mode, yaml=True)
    return image_grid(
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


def _yaml_str(s: str) -> str:
    if re.fullmatch(r"[A-Za-z0-9_./][A-Za-z0-9_./ -]*(?<! )", s) and _reads_as_text(s):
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
    row. The pair is written all or nothing (:func:`~rvp_pymunk._shared.files.atomic_files`):
    both files are staged beside their targets first, then renamed over them, the image
    first; if either fails, the old image and YAML (or none) are left as they were. Only
    between the two renames is the new image beside the old YAML.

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
        raise fail(target, f"expected an OccupancyGrid, got {type(grid).__name__}")
    if not target.parent.is_dir():
        raise fail(target, f"folder {os.fspath(target.parent)} does not exist")
    image_ref = Path(target.with_suffix(".pgm").name) if image is None else Path(image)
    image_path = image_ref if image_ref.is_absolute() else target.parent / image_ref
    if not image_path.parent.is_dir():
        raise fail(target, f"image folder {os.fspath(image_path.parent)} does not exist")
    if image_path.resolve() == target.resolve():
        raise fail(target, "the image and the YAML file are the same file")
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
        raise fail(target, f"image: unsupported suffix {suffix!r} (expected .pgm or .png)")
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
        atomic_files([(image_path, data), (target, text.encode("utf-8"))])
    except OSError as exc:
        raise fail(target, f"cannot write map ({exc.strerror or exc})") from None
