"""Headless animation of the string settling: pygame-ce frames to PNG, then a GIF.

:class:`FrameRecorder` is a plan observer (see :class:`~rvp_pymunk.stepping.Frame`): it
draws every ``every``-th integration step, and the first step of each pass, on an off-screen
:class:`pygame.Surface` and saves it as ``out_dir/frames/frame_00000.png``,
``frame_00001.png``, ... numbered contiguously in the order drawn. Nothing opens a window:
the SDL video driver defaults to ``dummy`` and no display mode is set, so it runs with no
``DISPLAY``. :func:`write_gif` assembles the frames with Pillow; :func:`animate` does it all.

What a frame shows (world coordinates, y up, fitted to the grid extent and the global path):
obstacles as grey levels of their weight (black for 1 or more), the free space within the
safety margin of them light red (when the recorder is given the margin), the global path dashed
blue, the anchors (small orange squares) with a thin line from each mass to its anchor (the
anchor springs), the springs between neighbouring masses (dark grey), the masses (magenta
circles), start (green circle) and goal (red star), ``"pass k  step s"`` (the k-th pass
of the plan, ``Result.history[k - 1]``) at the
top, and at the bottom a key (a swatch and a name for each of those) with a scale bar in
metres. The last frame (:meth:`FrameRecorder.finish`) shows the final local path, solid
magenta.

Output is reproducible: the same input gives the same frame files, byte for byte (no
timestamps, no randomness).

Examples
--------
>>> import tempfile, numpy as np, rvp_pymunk as rvp
>>> values = np.zeros((20, 50)); values[9:12, 24:27] = 1
>>> grid = rvp.OccupancyGrid(values, resolution=0.2)
>>> line = np.array([[0.5, 2.1], [9.5, 2.1]])
>>> with tempfile.TemporaryDirectory() as d:
...     rec = FrameRecorder(grid, line, d, every=25, size=(320, 200))
...     result = rvp.plan(line, grid, rvp.Params(max_steps=400), observer=rec)
...     frames = rec.finish(result)
...     [f.name for f in frames[:2]], len(frames) == 1 + sum(
...         h.steps // 25 + 1 for h in result.history)
(['frame_00000.png', 'frame_00001.png'], True)
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._shared.files import atomic_path
from .._shared.types import FloatArray
from ..core.environment import OccupancyGrid
from ..core.geometry import as_path
from ..core.params import Params
from ..core.planner import Result, plan
from ..core.reshape import Frame
from ..io.laser import Scan
from .gif import write_gif

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
import pygame  # after the environment: headless, no banner

__all__ = ["FrameRecorder", "animate", "write_gif", "write_mp4"]

log = logging.getLogger(__name__)
Colour = tuple[int, int, int]

BACKGROUND: Colour = (255, 255, 255)
GLOBAL: Colour = (0, 0, 255)
MASS: Colour = (255, 0, 255)
"""Masses and the final local path: magenta, as in the matplotlib plots."""
SPRING: Colour = (70, 70, 70)
ANCHOR: Colour = (230, 120, 0)
ANCHOR_SPRING: Colour = (255, 190, 110)
START: Colour = (0, 160, 0)
GOAL: Colour = (220, 0, 0)
TEXT: Colour = (0, 0, 0)
MOVING: Colour = (200, 30, 30)
"""Moving obstacles of ``rvp drive``."""
LASER: Colour = (0, 170, 170)
"""The current scan's returns."""
PREDICTED: Colour = (130, 60, 210)
"""Where the tracker predicts what moves will be (``rvp drive``)."""
NEW_OBSTACLE: Colour = (224, 128, 0)
"""``rvp drive``: obstacles of the true map that the stale map lacks (orange, as in
``drive.png``)."""
MARGIN_ZONE: Colour = (250, 214, 199)
"""Free space closer than the safety margin to an obstacle (light red, as in the plots)."""
HEADER_PX = 30
"""Height of the text band at the top of a frame [px]."""
KEY_PX = 24
"""Height of the key band at the bottom of a frame [px]: a swatch and a name for each layer
drawn, and a scale bar in metres."""
KeyEntry = tuple[str, Colour, str]
"""``(kind, colour, label)`` of the key; kind one of ``dot``, ``ring``, ``square``,
``line``, ``thin``, ``dashed``, ``circle``, ``star``."""
STRING_KEY: tuple[KeyEntry, ...] = (
    ("dot", MASS, "mass"), ("line", SPRING, "spring"), ("square", ANCHOR, "anchor"),
    ("thin", ANCHOR_SPRING, "anchor spring"), ("dashed", GLOBAL, "global path"),
    ("dot", START, "start"), ("star", GOAL, "goal"))
"""The key of a frame of the string (:meth:`FrameRecorder.draw`)."""
FINAL_KEY: tuple[KeyEntry, ...] = (
    ("line", MASS, "local path"), ("dashed", GLOBAL, "global path"), ("dot", START, "start"),
    ("star", GOAL, "goal"))
"""The key of the last frame (:meth:`FrameRecorder.finish`)."""
DRIVE_KEY: tuple[KeyEntry, ...] = (
    ("dot", TEXT, "vehicle"), ("line", MASS, "local path"), ("line", SPRING, "trail"),
    ("dot", MOVING, "moving"), ("dot", LASER, "scan"), ("dot", PREDICTED, "predicted"),
    ("circle", ANCHOR_SPRING, "sensor range"), ("dashed", GLOBAL, "global path"),
    ("star", GOAL, "goal"))
"""The key of an ``rvp drive`` frame (:class:`DriveRecorder`): each frame shows the entries
of the layers it draws (no scan, no mover, no prediction: no entry)."""
DRIVE_FINAL_KEY: tuple[KeyEntry, ...] = (
    ("line", MASS, "driven trajectory"), ("dashed", GLOBAL, "global path"),
    ("dot", START, "start"), ("star", GOAL, "goal"))


def _font(size: int) -> pygame.font.Font:
    if not pygame.font.get_init():
        pygame.font.init()
    return pygame.font.Font(None, size)  # pygame's bundled default font: same on every host


class FrameRecorder:
    """A plan observer that draws the string to PNG frames, headless.

    Parameters
    ----------
    grid : OccupancyGrid
        The sensed environment (drawn once, as the background).
    global_path : array_like, shape (N, 2)
        The desired global path [m], drawn dashed blue.
    out_dir : path-like
        Frames go to ``out_dir/frames/``; old ``frame_*.png`` files there are removed.
    every : int
        Keep every ``every``-th step (``step % every == 0``), plus step 1 of each pass. A
        pass of ``s`` steps thus gives ``s // every + 1`` frames (``s`` when ``every == 1``).
    size : (int, int)
        Frame width and height [px].
    margin_px : int
        Free border around the drawing [px].
    safety_margin : float, optional
        The margin ``d_c`` [m]: free space closer than it to an obstacle is drawn light red
        (:data:`MARGIN_ZONE`), and the key names it. :func:`animate` passes the plan's.
    stale : OccupancyGrid, optional
        The stale map the global path was planned on (``rvp drive``), of ``grid``'s shape:
        cells occupied in ``grid`` only are drawn orange (:data:`NEW_OBSTACLE`), keyed.

    Notes
    -----
    Use it as ``plan(..., observer=recorder)``, then call :meth:`finish`. The world-to-pixel
    transform is fixed at construction (the union of ``grid.extent`` and the bounds of the
    global path, equal scale in x and y, y up); masses that move outside it are clipped.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        global_path: ArrayLike,
        out_dir: str | os.PathLike[str],
        *,
        every: int = 5,
        size: tuple[int, int] = (960, 600),
        margin_px: int = 20,
        safety_margin: float | None = None,
        stale: OccupancyGrid | None = None,
    ) -> None:
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every: expected an integer >= 1, got {every!r}")
        width, height = (int(size[0]), int(size[1]))
        if (margin_px < 0 or width - 2 * margin_px < 16
                or height - 2 * margin_px - HEADER_PX - KEY_PX < 16):
            raise ValueError(f"size {size!r} too small for margin_px={margin_px}")
        self.grid = grid
        self.safety_margin = safety_margin
        self.stale = stale if stale is not None and stale.shape == grid.shape else None
        self.global_path = as_path(global_path, name="global_path")
        self.every = every
        self.size = (width, height)
        self.frames_dir = Path(out_dir) / "frames"
        self.frames_dir.mkdir(parents=True, exist_ok=True)
        earlier = sorted(self.frames_dir.glob("frame_*.png"))
        for f in earlier:
            f.unlink()
        if earlier:
            log.info("removed %d old frames from %s", len(earlier), self.frames_dir)
        self._paths: list[Path] = []
        self._last: Frame | None = None
        self._passes = 0
        """Passes of the string drawn so far (a frame of step 1 starts one)."""
        # world -> pixel: fit the grid extent and the global path, equal scale, y up
        x0, x1, y0, y1 = grid.extent
        gp = self.global_path
        x0, x1 = min(x0, float(gp[:, 0].min())), max(x1, float(gp[:, 0].max()))
        y0, y1 = min(y0, float(gp[:, 1].min())), max(y1, float(gp[:, 1].max()))
        avail_w = width - 2 * margin_px
        avail_h = height - 2 * margin_px - HEADER_PX - KEY_PX
        self._scale = min(avail_w / max(x1 - x0, 1e-12), avail_h / max(y1 - y0, 1e-12))
        self._x0 = x0
        self._y0 = y0
        self._ox = margin_px + 0.5 * (avail_w - self._scale * (x1 - x0))
        self._oy = height - margin_px - KEY_PX - 0.5 * (avail_h - self._scale * (y1 - y0))
        self._font = _font(24)
        self._key_font = _font(18)
        self._background = self._draw_background()

    # -- geometry ---------------------------------------------------------------------
    def to_pixels(self, points: ArrayLike) -> FloatArray:
        """World points ``(N, 2)`` [m] to pixel coordinates ``(N, 2)`` (x right, y down).

        Examples
        --------
        >>> import tempfile, numpy as np, rvp_pymunk as rvp
        >>> grid = rvp.OccupancyGrid(np.zeros((10, 20)), resolution=0.5)  # 10 m x 5 m
        >>> with tempfile.TemporaryDirectory() as d:
        ...     rec = FrameRecorder(grid, [[0, 0], [10, 5]], d, size=(240, 180), margin_px=20)
        ...     rec.to_pixels([[0.0, 0.0], [10.0, 5.0]]).tolist()
        [[34.0, 136.0], [206.0, 50.0]]
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        u = self._ox + (p[:, 0] - self._x0) * self._scale
        v = self._oy - (p[:, 1] - self._y0) * self._scale
        return np.column_stack((u, v))

    def _draw_background(self) -> pygame.Surface:
        """White canvas, obstacles (grey levels of the weights), dashed global path."""
        width, height = self.size
        g = self.grid
        # world coordinates of every pixel centre, then the cell under it
        u = np.arange(width) + 0.5
        v = np.arange(height) + 0.5
        wx = self._x0 + (u - self._ox) / self._scale
        wy = self._y0 + (self._oy - v) / self._scale
        j = np.floor((wx - g.origin[0]) / g.resolution).astype(np.intp)
        i = np.floor((wy - g.origin[1]) / g.resolution).astype(np.intp)
        rows, cols = g.shape
        ok_j = (j >= 0) & (j < cols)
        ok_i = (i >= 0) & (i < rows)
        weight = g.values[np.clip(i, 0, rows - 1)[None, :], np.clip(j, 0, cols - 1)[:, None]]
        weight = np.where(ok_j[:, None] & ok_i[None, :], weight, 0.0)  # (width, height)
        grey = np.round(255.0 * (1.0 - np.clip(weight, 0.0, 1.0))).astype(np.uint8)
        rgb = np.repeat(grey[:, :, None], 3, axis=2)
        if self.stale is not None:  # what the global plan did not know of
            old = self.stale.values[np.clip(i, 0, rows - 1)[None, :],
                                    np.clip(j, 0, cols - 1)[:, None]]
            rgb[(weight > 0) & (old <= 0)] = NEW_OBSTACLE
        if self.safety_margin is not None and self.safety_margin > 0 and len(g.points):
            # free pixels closer than the margin to an obstacle (the grid's exact clearance)
            px, py = np.meshgrid(wx, wy, indexing="ij")
            free = weight <= 0
            near = g.clearance(np.column_stack((px[free], py[free]))) < self.safety_margin
            zone = np.zeros_like(free)
            zone[free] = near
            rgb[zone] = MARGIN_ZONE
        surf = pygame.surfarray.make_surface(rgb)
        # the grid's outline, so that free space inside and outside it can be told apart
        ex = self.to_pixels([[g.extent[0], g.extent[3]], [g.extent[1], g.extent[2]]])
        pygame.draw.rect(surf, (200, 200, 200),
                         pygame.Rect(_ipt(ex[0]), _ipt(ex[1] - ex[0] + 1)), 1)
        _dashed(surf, GLOBAL, self.to_pixels(self.global_path), width=2)
        return surf

    # -- drawing ----------------------------------------------------------------------
    def _endpoints(self, surf: pygame.Surface) -> None:
        s, gl = self.to_pixels(self.global_path[[0, -1]])
        pygame.draw.circle(surf, START, _ipt(s), 7)
        pygame.draw.circle(surf, TEXT, _ipt(s), 7, 1)
        star = _star(gl, 10.0, 4.0)
        pygame.draw.polygon(surf, GOAL, star)
        pygame.draw.polygon(surf, TEXT, star, 1)

    def _text(self, surf: pygame.Surface, text: str) -> None:
        img = self._font.render(text, True, TEXT, BACKGROUND)
        surf.fill(BACKGROUND, pygame.Rect(0, 0, self.size[0], HEADER_PX))
        surf.blit(img, (10, (HEADER_PX - img.get_height()) // 2 + 2))

    def _key(self, surf: pygame.Surface, entries: Sequence[KeyEntry]) -> list[str]:
        """The key band at the bottom: a scale bar (right), then a swatch and a name per
        entry from the left, as many as fit; returns the labels drawn."""
        width, height = self.size
        top = height - KEY_PX
        surf.fill(BACKGROUND, pygame.Rect(0, top, width, KEY_PX))
        mid = top + KEY_PX // 2
        right = width - 10
        metres = _scale_length(80.0 / self._scale)
        bar = metres * self._scale
        img = self._key_font.render(f"{metres:g} m", True, TEXT, BACKGROUND)
        right -= img.get_width()
        surf.blit(img, (right, mid - img.get_height() // 2))
        right -= 6
        pygame.draw.line(surf, TEXT, (round(right - bar), mid), (right, mid), 2)
        for x in (round(right - bar), right):
            pygame.draw.line(surf, TEXT, (x, mid - 4), (x, mid + 4), 1)
        limit = round(right - bar) - 12
        if self.stale is not None and bool(((self.grid.values > 0)
                                            & (self.stale.values <= 0)).any()):
            entries = [*entries, ("square", NEW_OBSTACLE, "new obstacle")]
        if self.safety_margin is not None and self.safety_margin > 0:
            entries = [*entries, ("square", MARGIN_ZONE, f"within d_c = {self.safety_margin:g} m")]
        for font in (self._key_font, *(_font(k) for k in (15, 12))):  # the largest that fits
            if 10 + sum(34 + font.size(e[2])[0] for e in entries) - 14 <= limit:
                break
        x, drawn = 10, []
        for kind, colour, label in entries:
            img = font.render(label, True, TEXT, BACKGROUND)
            if x + 22 + img.get_width() > limit:
                log.debug("frame key: no room for %r and after", label)
                break
            _swatch(surf, kind, colour, (x + 8, mid))
            surf.blit(img, (x + 20, mid - img.get_height() // 2 + 1))
            x += 20 + img.get_width() + 14
            drawn.append(label)
        return drawn

    def _save(self, surf: pygame.Surface) -> Path:
        out = self.frames_dir / f"frame_{len(self._paths):05d}.png"
        with atomic_path(out) as tmp:
            pygame.image.save(surf, str(tmp))
        self._paths.append(out)
        return out

    def draw(self, frame: Frame) -> Path:
        """Draw ``frame`` (whatever its step) as the next PNG; returns its path."""
        surf = self._background.copy()
        x = self.to_pixels(frame.positions)
        a = self.to_pixels(frame.anchors)
        for p, q in zip(x[1:-1], a, strict=True):  # anchor springs
            pygame.draw.line(surf, ANCHOR_SPRING, _ipt(p), _ipt(q), 1)
        for q in a:  # anchors
            pygame.draw.rect(surf, ANCHOR, pygame.Rect(_ipt(q - 2.0), (5, 5)))
        pygame.draw.lines(surf, SPRING, False, [_ipt(p) for p in x], 2)  # neighbour links
        for p in x[1:-1]:  # masses
            pygame.draw.circle(surf, MASS, _ipt(p), 4)
        self._endpoints(surf)
        # the n-th pass of the plan, Result.history[n - 1]: not Frame.iteration, which
        # starts again at 1 where the paper's loop runs on after the rescue (as
        # IterationRecord.iteration does), and counts the tightening settlings too
        if frame.step == 1 or self._last is None or frame.step <= self._last.step:
            self._passes += 1
        self._text(surf, f"pass {self._passes}  step {frame.step}")
        self._key(surf, STRING_KEY)
        self._last = frame
        return self._save(surf)

    def __call__(self, frame: Frame) -> None:
        """Observer entry point: draws the frame if its step is kept (see ``every``)."""
        if frame.step == 1 or frame.step % self.every == 0:
            self.draw(frame)

    def finish(self, result: Result | None = None) -> list[Path]:
        """Draw the last frame and return every frame path, in order.

        With ``result`` the last frame shows its local path (solid magenta) and its status;
        without, the masses of the last observed step joined as the path.
        """
        surf = self._background.copy()
        if result is not None:
            path = np.asarray(result.path, dtype=np.float64)
            clr = ("inf" if math.isinf(result.min_clearance)
                   else f"{result.min_clearance:.2f} m")
            text = (f"final: {result.status.value}, {result.iterations} pass(es), "
                    f"{result.steps} steps, min clearance {clr}")
        elif self._last is not None:
            path = self._last.positions
            text = f"final: pass {self._passes}  step {self._last.step}"
        else:
            path = self.global_path
            text = "final"
        pygame.draw.lines(surf, MASS, False, [_ipt(p) for p in self.to_pixels(path)], 3)
        self._endpoints(surf)
        self._text(surf, text)
        self._key(surf, FINAL_KEY)
        self._save(surf)
        log.info("wrote %d frames to %s", len(self._paths), self.frames_dir)
        return list(self._paths)

    @property
    def frames(self) -> list[Path]:
        """The frame files written so far, in order."""
        return list(self._paths)


def _ipt(p: Any) -> tuple[int, int]:
    """A pixel position as integers (rounded), so that drawing is exact and repeatable."""
    return (math.floor(float(p[0]) + 0.5), math.floor(float(p[1]) + 0.5))


def _scale_length(most: float) -> float:
    """The longest of 1, 2, 5 times a power of ten metres not above ``most`` [m].

    >>> _scale_length(0.8), _scale_length(3.0), _scale_length(73.0)
    (0.5, 2.0, 50.0)
    """
    p = 10.0 ** math.floor(math.log10(most))
    return max(k * p for k in (1.0, 2.0, 5.0) if k * p <= most * (1 + 1e-12))


def _swatch(surf: pygame.Surface, kind: str, colour: Colour, at: tuple[int, int]) -> None:
    x, y = at
    if kind == "dot":
        pygame.draw.circle(surf, colour, at, 5)
    elif kind == "square":
        pygame.draw.rect(surf, colour, pygame.Rect(x - 3, y - 3, 7, 7))
    elif kind == "circle":
        pygame.draw.circle(surf, colour, at, 7, 1)
    elif kind == "star":
        pygame.draw.polygon(surf, colour, _star(np.array([x, y], float), 8.0, 3.2))
    elif kind == "dashed":
        for a in (x - 8, x + 2):
            pygame.draw.line(surf, colour, (a, y), (a + 5, y), 2)
    else:  # line, thin
        pygame.draw.line(surf, colour, (x - 8, y), (x + 8, y), 1 if kind == "thin" else 3)


def _star(centre: FloatArray, outer: float, inner: float) -> list[tuple[int, int]]:
    ang = -0.5 * math.pi + np.arange(10) * math.pi / 5
    rad = np.where(np.arange(10) % 2 == 0, outer, inner)
    return [_ipt((centre[0] + r * math.cos(t), centre[1] + r * math.sin(t)))
            for r, t in zip(rad, ang, strict=True)]


def _dashed(
    surf: pygame.Surface, colour: Colour, pts: FloatArray, *, dash: float = 10.0,
    gap: float = 7.0, width: int = 2,
) -> None:
    """A dashed polyline through the pixel points ``pts``; the pattern runs on across
    vertices."""
    period = dash + gap
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    s0 = np.concatenate(([0.0], np.cumsum(lengths)))
    total = float(s0[-1])
    if total <= 0:
        return
    starts = np.arange(0.0, total, period)
    for a in starts:
        b = min(a + dash, total)
        # the dash from arc length a to b, through any vertices in between
        inner = [k for k in range(1, len(pts) - 1) if a < s0[k] < b]
        piece = [_along(pts, s0, a), *(pts[k] for k in inner), _along(pts, s0, b)]
        pygame.draw.lines(surf, colour, False, [_ipt(p) for p in piece], width)


def _along(pts: FloatArray, s0: FloatArray, s: float) -> FloatArray:
    return np.array([np.interp(s, s0, pts[:, 0]), np.interp(s, s0, pts[:, 1])])


# ---------------------------------------------------------------------------------------
def _require_ffmpeg() -> Any:
    """The ``imageio_ffmpeg`` module, or a clear ``RuntimeError``."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise RuntimeError(
            "MP4 output needs the optional package imageio-ffmpeg "
            "(pip install imageio-ffmpeg); the GIF needs nothing more than Pillow"
        ) from None
    return imageio_ffmpeg


def write_mp4(
    frames: Sequence[str | os.PathLike[str]],
    mp4_path: str | os.PathLike[str],
    *,
    fps: float = 20.0,
) -> Path:
    """Encode PNG frames as an H.264 MP4 with imageio-ffmpeg, written atomically.

    Raises
    ------
    RuntimeError
        When ``imageio_ffmpeg`` is not installed (it is an optional extra, not a
        dependency; :func:`write_gif` needs nothing more than Pillow).
    """
    imageio_ffmpeg = _require_ffmpeg()
    from PIL import Image

    if not frames:
        raise ValueError("write_mp4: no frames")
    with Image.open(frames[0]) as im:
        w, h = im.size
    w2, h2 = w + (w % 2), h + (h % 2)  # yuv420p needs even sizes
    out = Path(mp4_path)
    with atomic_path(out) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (w2, h2), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
            macro_block_size=1, ffmpeg_log_level="error",
        )
        writer.send(None)
        try:
            for f in frames:
                with Image.open(f) as im:
                    canvas = Image.new("RGB", (w2, h2), BACKGROUND)
                    canvas.paste(im.convert("RGB"), (0, 0))
                writer.send(np.ascontiguousarray(np.asarray(canvas, dtype=np.uint8)))
        finally:
            writer.close()
    log.info("wrote %s (%d frames)", out, len(frames))
    return out


def animate(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    params: Params | None,
    out_dir: str | os.PathLike[str],
    *,
    every: int = 5,
    fps: float = 20.0,
    progress: Callable[[int], None] | None = None,
    mp4: bool = False,
) -> tuple[Result, list[Path], Path]:
    """Plan with a :class:`FrameRecorder` attached, then write ``out_dir/animation.gif``
    (and ``out_dir/animation.mp4`` with ``mp4=True``).

    Parameters
    ----------
    global_path, grid, params
        As for :func:`~rvp_pymunk.plan`.
    out_dir : path-like
        Frames go to ``out_dir/frames/``, the GIF to ``out_dir/animation.gif``.
    every : int
        Keep every ``every``-th integration step (see :class:`FrameRecorder`).
    fps : float
        Frames per second of the GIF.
    progress : callable, optional
        Called after every integration step with the step number of the current pass
        (``1 .. params.max_steps``; it starts again at 1 with each pass), e.g. a progress
        bar's ``update``.
    mp4 : bool
        Also write ``out_dir/animation.mp4`` with :func:`write_mp4` (needs imageio-ffmpeg;
        ``RuntimeError`` without it, raised before planning).

    Returns
    -------
    (Result, list of Path, Path)
        The plan's result, the frame files in order, and the GIF.
    """
    if mp4:
        _require_ffmpeg()
    out = Path(out_dir)
    margin = (params if params is not None else Params()).safety_margin
    recorder = FrameRecorder(grid, global_path, out, every=every, safety_margin=margin)

    def observer(frame: Frame) -> None:
        recorder(frame)
        if progress is not None:
            progress(frame.step)

    result = plan(global_path, grid, params, observer=observer)
    log.info("planned: %s, %d iteration(s), %d steps", result.status.value,
             result.iterations, result.steps)
    frames = recorder.finish(result)
    gif = write_gif(frames, out / "animation.gif", fps=fps)
    if mp4:
        write_mp4(frames, out / "animation.mp4", fps=fps)
    return result, frames, gif


class DriveRecorder(FrameRecorder):
    """Frames of an ``rvp drive`` run: the vehicle, its sensor range, what it has seen,
    its local path and the trajectory so far; one frame every ``every`` cycles.

    Use it as ``drive(..., on_cycle=recorder)``, then :meth:`finish` with the trajectory;
    it writes ``out_dir/frames/frame_*.png`` and ``out_dir/drive.gif``.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        global_path: ArrayLike,
        out_dir: str | os.PathLike[str],
        *,
        sensor_range: float,
        every: int = 2,
        fps: int = 10,
        size: tuple[int, int] = (960, 720),
        prior: OccupancyGrid | None = None,
        safety_margin: float | None = None,
        stale: OccupancyGrid | None = None,
    ) -> None:
        super().__init__(grid, global_path, out_dir, every=every, size=size,
                         safety_margin=safety_margin, stale=stale)
        self.out_dir = Path(out_dir)
        self.sensor_range = float(sensor_range)
        self._prior_points = None if prior is None else len(prior.cell_points)
        """With the drive's stale map ``prior``, the sensed points after its cells and the
        scan's returns are the tracker's predictions, drawn in :data:`PREDICTED`."""
        self.fps = fps
        self._trail: list[FloatArray] = []
        self.keys: list[list[str]] = []
        """The labels of each cycle frame's key: only the layers the frame draws."""
        self._scan: FloatArray | None = None
        self._movers: list[tuple[FloatArray, float]] = []

    def on_scan(self, cycle: int, scan: Scan, moving: list[tuple[FloatArray, float]]) -> None:
        """Keep the current scan's returns and the moving obstacles (centre, radius) for the
        next frame (``drive(..., on_scan=recorder.on_scan)``)."""
        self._scan = scan.points()
        self._movers = [(np.asarray(c, dtype=np.float64), float(r)) for c, r in moving]

    def __call__(  # type: ignore[override]
        self, cycle: int, pose: FloatArray, result: Result, seen: OccupancyGrid
    ) -> None:
        self._trail.append(np.array(pose, dtype=np.float64))
        if cycle != 1 and cycle % self.every:
            return
        surf = self._background.copy()
        c = self.to_pixels(np.asarray(pose)[None])[0]
        pygame.draw.circle(surf, ANCHOR_SPRING, _ipt(c), max(2, round(self.sensor_range * self._scale)), 1)
        for centre, radius in self._movers:
            pygame.draw.circle(surf, MOVING, _ipt(self.to_pixels(centre[None])[0]),
                               max(2, round(radius * self._scale)))
        if self._scan is not None and len(self._scan):
            for q in self.to_pixels(self._scan):
                pygame.draw.circle(surf, LASER, _ipt(q), 1)
        n_seen = (self._prior_points or 0) + (0 if self._scan is None else len(self._scan))
        if self._prior_points is not None and len(seen.points) > n_seen:
            for q in self.to_pixels(seen.points[n_seen:]):  # where what moves will be
                pygame.draw.circle(surf, PREDICTED, _ipt(q), 1)
        if len(self._trail) > 1:
            trail = self.to_pixels(np.array(self._trail))
            pygame.draw.lines(surf, SPRING, False, [_ipt(p) for p in trail], 2)
        pygame.draw.lines(surf, MASS, False, [_ipt(p) for p in self.to_pixels(np.asarray(result.path))], 2)
        pygame.draw.circle(surf, TEXT, _ipt(c), 6)
        self._endpoints(surf)
        # the plan's steps, not its wall time: the same frames on every run and machine
        self._text(surf, f"cycle {cycle}  {result.status.value}  {result.steps} steps")
        shown = {"vehicle", "local path", "sensor range", "global path", "goal"}
        shown |= {"trail"} if len(self._trail) > 1 else set()
        shown |= {"moving"} if self._movers else set()
        shown |= {"scan"} if self._scan is not None and len(self._scan) else set()
        shown |= ({"predicted"} if self._prior_points is not None
                  and len(seen.points) > n_seen else set())
        self.keys.append(self._key(surf, [e for e in DRIVE_KEY if e[2] in shown]))
        self._save(surf)

    def finish(self, result: Result | FloatArray | None = None, *,
               text: str = "driven trajectory") -> list[Path]:
        """Last frame with the whole driven trajectory and ``text`` (e.g. the outcome) at the
        top; also writes ``drive.gif``."""
        surf = self._background.copy()
        traj = np.asarray(result if result is not None and not isinstance(result, Result)
                          else np.array(self._trail) if self._trail else self.global_path[:1])
        if len(traj) > 1:
            pygame.draw.lines(surf, MASS, False, [_ipt(p) for p in self.to_pixels(traj)], 3)
        self._endpoints(surf)
        self._text(surf, text)
        self._key(surf, DRIVE_FINAL_KEY)
        self._save(surf)
        frames = list(self._paths)
        write_gif(frames, self.out_dir / "drive.gif", fps=self.fps)
        return frames
