"""Map images decoded as nav2 Humble's ``map_io`` does (trinary, scale and raw modes,
``negate``, channel averaging, alpha): :func:`read_image`, and the decoding that
:func:`~rvp_pymunk.io.rosmap.read_ros_yaml` shares (see there for where nav2 Jazzy and later
differ).
"""

from __future__ import annotations

import logging
import math
import os
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from .._shared.types import FloatArray
from ..core.environment import MAX_CELLS, OccupancyGrid
from ..errors import InputError
from .mapfile import PathArg, Unknown, fail, floats, make_grid, number, unknown_weight

__all__ = ["MODES", "check_params", "image_grid", "read_image"]

log = logging.getLogger(__name__)

_QUANTUM_MAX = 65535.0
MODES = ("trinary", "scale", "raw")


# -- image decoding (nav2 Humble's map_io) -----------------------------------------------------
CHUNK_CELLS = 1 << 18
"""Pixels decoded at a time (:func:`image_grid`): the float64 temporaries of nav2's rule are
made for this many pixels, not for the whole image (which took about 64 bytes a pixel)."""


@dataclass(frozen=True)
class _Pixels:
    """An image's pixels as read, in their own integer type: ``data`` is ``(H, W)`` grey
    16-bit-or-wider quanta (``grey``; ``transparent``: the grey value a PNG's ``tRNS`` entry
    makes transparent, or None), or ``(H, W, 3|4)`` 8-bit channels (RGB, RGBA)."""

    data: np.ndarray
    grey: bool
    has_alpha: bool
    transparent: int | None = None

    def quanta(self, r0: int, r1: int) -> tuple[FloatArray, FloatArray | None]:
        """Rows ``r0:r1`` as 16-bit quanta: colour ``(h, W, 3)`` and alpha ``(h, W)`` or None,
        float64 (the values of the whole image's conversion, element by element)."""
        if self.grey:
            raw = self.data[r0:r1]
            g = np.clip(np.asarray(raw, dtype=np.float64), 0.0, _QUANTUM_MAX)
            alpha = None
            if self.transparent is not None:
                alpha = np.where(raw == self.transparent, 0.0, _QUANTUM_MAX)
            return np.repeat(g[:, :, None], 3, axis=2), alpha
        # 8-bit values v become the quanta v * 257 exactly (ScaleCharToQuantum)
        arr = np.asarray(self.data[r0:r1], dtype=np.float64) * 257.0
        return arr[:, :, :3], (arr[:, :, 3] if self.has_alpha else None)


def _read_pixels(image_path: Path, source: PathArg) -> _Pixels:
    """The pixels of an image (see :class:`_Pixels`). The alpha channel follows
    GraphicsMagick's ``matte``: present for RGBA/LA/PA images and for images with a ``tRNS``
    transparency entry."""
    if not image_path.exists():
        raise fail(source, f"image file not found: {os.fspath(image_path)}")
    try:
        # Pillow warns of a large image as a "bomb" (and refuses one past twice its limit):
        # the size is checked here, against MAX_CELLS, below Pillow's limit
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img = Image.open(image_path)
        with img:
            w, h = img.size  # from the header, before any pixel is decoded
            if w * h > MAX_CELLS:
                raise fail(source, f"image {os.fspath(image_path)} is {w} x {h} pixels, too "
                                   f"large (at most {MAX_CELLS:.0e} cells)")
            img.load()
            mode = img.mode
            if mode.startswith("I;16") or mode == "I":
                trns = img.info.get("transparency")
                trns = trns if isinstance(trns, int) else None
                px = _Pixels(np.asarray(img), grey=True, has_alpha=trns is not None,
                             transparent=trns)
                if px.data.ndim != 2 or px.data.shape[0] < 1 or px.data.shape[1] < 1:
                    raise ValueError("empty")
                return px
            if mode == "F":
                raise ValueError("floating-point images are not supported")
            has_alpha = mode in ("RGBA", "LA", "PA", "RGBa", "La") or "transparency" in img.info
            arr = np.asarray(img.convert("RGBA" if has_alpha else "RGB"))
    except InputError:
        raise
    except Image.DecompressionBombError:
        raise fail(source, f"image {os.fspath(image_path)} is over "
                           f"{2 * (Image.MAX_IMAGE_PIXELS or 0):.3g} pixels, too large "
                           f"(at most {MAX_CELLS:.0e} cells)") from None
    except Exception as exc:  # Pillow raises many types for broken files
        raise fail(
            source, f"cannot read image {os.fspath(image_path)} ({type(exc).__name__}: {exc})"
        ) from None
    if arr.ndim != 3 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise fail(source, f"image {os.fspath(image_path)} is empty")
    return _Pixels(arr, grey=False, has_alpha=has_alpha)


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
    """nav2 Humble map_io's per-pixel rule, vectorised; returns weights in image row order."""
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
        raise fail(source, str(exc)) from None


def image_grid(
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
    px = _read_pixels(image_path, source)
    h, w = px.data.shape[:2]
    values = np.empty((h, w))
    rows = max(1, CHUNK_CELLS // w)
    for r0 in range(0, h, rows):
        r1 = min(h, r0 + rows)
        colour, alpha = px.quanta(r0, r1)
        # the first image row is the top of the map: rows r0:r1 land flipped at the end
        values[h - r1 : h - r0] = _decode(
            colour, alpha, mode=mode, negate=negate, occupied_thresh=occupied_thresh,
            free_thresh=free_thresh, unknown=unknown,
        )[::-1]
    del px
    x0, y0, yaw = origin
    if math.remainder(yaw, math.tau) == 0.0:
        return make_grid(values, resolution, (x0, y0), source)
    return _rotated_grid(values, resolution, x0, y0, yaw, source)


def check_params(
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
        raise fail(source, f"{name('resolution')}: must be positive, got {resolution!r}")
    for key, t in (("occupied_thresh", occupied_thresh), ("free_thresh", free_thresh)):
        if not 0.0 <= t <= 1.0:
            raise fail(source, f"{name(key)}: must be in [0, 1], got {t!r}")
    if free_thresh > occupied_thresh:
        raise fail(
            source,
            f"{name('free_thresh')} ({free_thresh!r}) must not exceed "
            f"occupied_thresh ({occupied_thresh!r})",
        )
    if mode == "scale" and free_thresh == occupied_thresh:
        raise fail(source, f"{name('mode')} 'scale' needs free_thresh < occupied_thresh")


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
    unknown_w = unknown_weight(unknown, image_path)
    res = number(resolution, "resolution", image_path)
    try:
        org = floats(origin)
    except (TypeError, ValueError):
        raise fail(image_path, f"origin: expected (x, y[, yaw]), got {origin!r}") from None
    if len(org) == 2:
        org.append(0.0)
    if len(org) != 3 or not all(math.isfinite(v) for v in org):
        raise fail(image_path, f"origin: expected (x, y[, yaw]) finite, got {origin!r}")
    occ_t = number(occupied_thresh, "occupied_thresh", image_path)
    free_t = number(free_thresh, "free_thresh", image_path)
    if not isinstance(mode, str) or mode.lower() not in MODES:
        raise fail(image_path, f"mode: expected trinary, scale or raw, got {mode!r}")
    mode = mode.lower()
    if not isinstance(negate, bool | int | np.integer):
        raise fail(image_path, f"negate: expected a bool, got {negate!r}")
    check_params(image_path, res, occ_t, free_t, mode, yaml=False)
    return image_grid(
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


