"""Animated GIFs from PNG frames, without pygame: :func:`write_gif`."""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._shared.files import atomic_path

__all__ = ["MAX_GIF_FRAMES", "write_gif"]

log = logging.getLogger(__name__)

MAX_GIF_FRAMES = 1000
"""The most frames a GIF takes (50 s at 20 fps): Pillow keeps every frame's delta until the
file is written, about half a megabyte each here; all the PNG frames are kept."""


def _kept(n: int) -> list[int]:
    """The frames of ``n`` a GIF keeps: all up to :data:`MAX_GIF_FRAMES`, else
    :data:`MAX_GIF_FRAMES` of them spread evenly, the first and the last among them.

    >>> _kept(3), len(_kept(2000)), _kept(2000)[:3], _kept(2000)[-1]
    ([0, 1, 2], 1000, [0, 2, 4], 1999)
    """
    if n <= MAX_GIF_FRAMES:
        return list(range(n))
    return [int(k) for k in np.round(np.linspace(0.0, n - 1.0, MAX_GIF_FRAMES))]


def write_gif(
    frames: Sequence[str | os.PathLike[str]],
    gif_path: str | os.PathLike[str],
    *,
    fps: float = 20.0,
    hold_last: float = 1.0,
    adaptive: bool = False,
) -> Path:
    """Assemble PNG frames into an animated GIF (looping), written atomically.

    Parameters
    ----------
    frames : sequence of path-like
        The PNG files, in order; all the same size.
    gif_path : path-like
        The GIF to write.
    fps : float
        Frames per second (GIF stores durations in 10 ms units).
    hold_last : float
        The last frame stays at least this long [s].
    adaptive : bool
        Quantise each frame to its own adaptive palette (figures with smooth colours), not
        Pillow's default.

    Returns
    -------
    Path
        ``gif_path``.

    Notes
    -----
    The frames are decoded one at a time: Pillow keeps only each one's palette delta (all
    of them decoded at once took 3.4 MB a frame). Beyond :data:`MAX_GIF_FRAMES` that many
    are kept, spread evenly, each shown as long as the frames it stands for. Pillow
    merges consecutive frames that are pixel-identical into one (adding up their
    durations); frames of a :class:`FrameRecorder` always differ (their step text does).
    """
    from PIL import Image

    if not frames:
        raise ValueError("write_gif: no frames")
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"fps: must be a positive number, got {fps!r}")
    keep = _kept(len(frames))
    if len(keep) < len(frames):
        log.info("%s: %d frames, %d of them in the GIF (at most %d)", gif_path, len(frames),
                 len(keep), MAX_GIF_FRAMES)

    def load(f: str | os.PathLike[str]) -> Any:
        with Image.open(f) as im:
            rgb = im.convert("RGB")
        return rgb.convert("P", palette=Image.Palette.ADAPTIVE) if adaptive else rgb

    first = load(frames[0])

    def rest() -> Iterator[Any]:
        for k in keep[1:]:
            im = load(frames[k])
            if im.size != first.size:
                raise ValueError("write_gif: frames differ in size")
            yield im

    ms = 1000.0 / fps
    durations = [max(10, round(ms * (b - a))) for a, b in zip(keep[:-1], keep[1:], strict=True)]
    durations.append(max(10, round(ms), round(1000.0 * hold_last)))
    out = Path(gif_path)
    with atomic_path(out) as tmp:
        first.save(tmp, format="GIF", save_all=True, append_images=rest(), duration=durations,
                   loop=0)
    log.info("wrote %s (%d frames)", out, len(keep))
    return out
