"""Plots of a plan and the figures of the paper, with matplotlib (Agg, no display).

Conventions, as in the paper's figures: obstacles black (a soft weight ``0 < eps < 1`` is a
grey level, weights of 1 or more black), the desired global path ``x_dGP`` dashed blue, the
local path ``x_lP`` solid magenta, start a green circle, goal a red star, the zone closer than
the safety margin ``d_c`` to an obstacle light red; equal aspect, axes in metres.

matplotlib is imported inside the functions, and figures are made with
:class:`matplotlib.figure.Figure` on an Agg canvas, never through ``pyplot``: nothing here
opens a window or touches the global pyplot state. Every PNG is written atomically (a
temporary file in the same folder, then :func:`os.replace`).

The figure functions (``figure_*``) each plan a small scenario, write one PNG and return its
path; :func:`make_figures` makes them all.

Examples
--------
>>> import numpy as np, rvp_pymunk as rvp
>>> grid = rvp.OccupancyGrid(np.zeros((10, 20)), resolution=0.2)
>>> line = np.array([[0.5, 1.0], [3.5, 1.0]])
>>> ax = plot_result(rvp.plan(line, grid), grid, line)
>>> [t.get_text() for t in ax.get_legend().get_texts()]
['global path', 'local path', 'start', 'goal', 'within d_c = 0.3 m of an obstacle']
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._shared.files import atomic_path, staged_outputs
from .._shared.types import FloatArray
from ..core.environment import OccupancyGrid
from ..core.field import force_profile
from ..core.geometry import as_path
from ..core.metrics import max_curvature
from ..core.params import Params
from ..core.planner import IterationRecord, Result, plan, reshape
from ..core.reshape import Frame

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "figure_force_profile",
    "figure_iterations",
    "figure_random_scenario",
    "figure_reshaping_over_time",
    "figure_scenarios",
    "literal_title",
    "make_figures",
    "plot_result",
    "random_scenario",
    "save_drive_plot",
    "save_plot",
]

log = logging.getLogger(__name__)
Progress = Callable[[int], None]

GLOBAL_COLOUR = "blue"
"""Colour of the desired global path (dashed)."""
LOCAL_COLOUR = "magenta"
"""Colour of the local path (solid)."""
START_COLOUR = "green"
GOAL_COLOUR = "red"
SAFE_COLOUR = "#1a9850"
"""Evaluation points with clearance ``>= d_c``."""
UNSAFE_COLOUR = "#d73027"
"""Evaluation points with clearance ``< d_c``."""
MARGIN_COLOUR = "#f4a582"
"""The zone within the safety margin ``d_c`` of an obstacle (light red, translucent)."""
MARGIN_SAMPLES = 400_000
"""At most this many clearance samples for the margin zone of a plot."""
DPI = 110


# ---------------------------------------------------------------------------------------
# files
def _new_figure(figsize: tuple[float, float]) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save_figure(fig: Figure, out: str | os.PathLike[str]) -> Path:
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI, metadata={"Software": None})
    log.info("wrote %s", out)
    return Path(out)


# ---------------------------------------------------------------------------------------
# drawing pieces
def _draw_grid(ax: Axes, grid: OccupancyGrid) -> None:
    """Obstacles: white free space, grey levels for soft weights, black for weight >= 1."""
    vmax = max(1.0, float(grid.values.max()))
    ax.imshow(
        grid.values,
        cmap="gray_r",
        vmin=0.0,
        vmax=vmax,
        origin="lower",
        extent=grid.extent,
        interpolation="nearest",
        zorder=0,
    )


def _fit_limits(ax: Axes, grid: OccupancyGrid, *paths: FloatArray) -> None:
    """Axis limits: the grid extent and every path, with a small border."""
    x0, x1, y0, y1 = grid.extent
    for p in paths:
        if len(p):
            x0, x1 = min(x0, float(p[:, 0].min())), max(x1, float(p[:, 0].max()))
            y0, y1 = min(y0, float(p[:, 1].min())), max(y1, float(p[:, 1].max()))
    pad = 0.02 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _draw_endpoints(ax: Axes, path: FloatArray) -> None:
    ax.plot(path[0, 0], path[0, 1], marker="o", markersize=8, linestyle="none",
            color=START_COLOUR, markeredgecolor="black", label="start", zorder=5)
    ax.plot(path[-1, 0], path[-1, 1], marker="*", markersize=13, linestyle="none",
            color=GOAL_COLOUR, markeredgecolor="black", label="goal", zorder=5)


def _draw_global(ax: Axes, gp: FloatArray) -> None:
    # drawn over the local path: where the two coincide the dashes still show
    ax.plot(gp[:, 0], gp[:, 1], linestyle="--", color=GLOBAL_COLOUR, linewidth=1.5,
            label="global path", zorder=4)


def _draw_margin(ax: Axes, grid: OccupancyGrid, margin: float) -> None:
    """The zone closer than ``margin`` to an obstacle, light red over the grid: sampled
    on a raster (at most :data:`MARGIN_SAMPLES` points, at least every half cell) with the
    grid's own exact clearance, so it is the zone the planner keeps the path out of."""
    from matplotlib.colors import to_rgb

    x0, x1, y0, y1 = grid.extent
    if not margin > 0 or not len(grid.points):
        return
    step = max(0.5 * grid.resolution, math.sqrt((x1 - x0) * (y1 - y0) / MARGIN_SAMPLES))
    nx, ny = max(2, math.ceil((x1 - x0) / step)), max(2, math.ceil((y1 - y0) / step))
    xs = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    ys = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    gx, gy = np.meshgrid(xs, ys)
    near = grid.clearance(np.column_stack((gx.ravel(), gy.ravel()))).reshape(ny, nx) < margin
    # not over the obstacles themselves: they stay black (or their grey level)
    i = np.clip(np.floor((ys - y0) / grid.resolution).astype(np.intp), 0, grid.shape[0] - 1)
    j = np.clip(np.floor((xs - x0) / grid.resolution).astype(np.intp), 0, grid.shape[1] - 1)
    near &= grid.values[i[:, None], j[None, :]] <= 0
    rgba = np.zeros((ny, nx, 4))
    rgba[..., :3] = to_rgb(MARGIN_COLOUR)
    rgba[..., 3] = np.where(near, 0.45, 0.0)
    ax.imshow(rgba, origin="lower", extent=grid.extent, interpolation="nearest", zorder=0.5)


def _margin_patch(margin: float) -> object:
    from matplotlib.patches import Patch

    return Patch(facecolor=MARGIN_COLOUR, alpha=0.45, label=f"within d_c = {margin:g} m of "
                 "an obstacle")


def _summary(result: Result) -> str:
    clr = "inf" if math.isinf(result.min_clearance) else f"{result.min_clearance:.2f} m"
    rescue = " (rescue route)" if result.rescued else ""
    limit = result.params.max_curvature
    kappa = ("" if limit is None else
             f", max curvature {max_curvature(result.path):.2f} 1/m (limit {limit:g})")
    return (f"{result.status.value}{rescue}: {result.iterations} iteration(s), "
            f"{result.steps} steps, min clearance {clr}{kappa}")


def plot_result(
    result: Result,
    grid: OccupancyGrid,
    global_path: ArrayLike,
    *,
    ax: Axes | None = None,
    title: str | None = None,
    legend: bool = True,
) -> Axes:
    """Draw a plan in the paper's style: obstacles, the zone within the safety margin of
    them, global path, local path, endpoints.

    Parameters
    ----------
    result : Result
        What :func:`~rvp_pymunk.plan` (or :func:`~rvp_pymunk.reshape`) returned.
    grid : OccupancyGrid
        The sensed environment it was planned in.
    global_path : array_like, shape (N, 2)
        The desired global path ``x_dGP`` [m].
    ax : matplotlib Axes, optional
        Where to draw; by default a new figure (Agg canvas, no window) is made.
    title : str, optional
        Axes title; by default a summary of the result (status, iterations, clearance).
        Pass ``""`` for none.
    legend : bool
        Draw the legend, below the axes (outside the map, so that it hides nothing).

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on; ``ax.figure`` is its figure. The global path is the line
        labelled ``"global path"`` (dashed blue), the local path ``"local path"`` (solid
        magenta); the zone closer than ``result.params.safety_margin`` to an obstacle is
        shaded light red (:data:`MARGIN_COLOUR`).
    """
    gp = as_path(global_path, name="global_path")
    path = np.asarray(result.path, dtype=np.float64)
    if ax is None:
        ax = _new_figure((8.0, 8.0 * _aspect(grid, gp, path) + 1.2)).add_subplot()
    margin = float(result.params.safety_margin)
    _draw_grid(ax, grid)
    _draw_margin(ax, grid, margin)
    _draw_global(ax, gp)
    ax.plot(path[:, 0], path[:, 1], linestyle="-", color=LOCAL_COLOUR, linewidth=2.5,
            label="local path", zorder=3)
    _draw_endpoints(ax, gp)
    _fit_limits(ax, grid, gp, path)
    if title is None:
        ax.set_title(_summary(result), fontsize=10)
    else:
        literal_title(ax, title)
    if legend:
        handles, _ = ax.get_legend_handles_labels()
        ax.legend(handles=[*handles, _margin_patch(margin)], loc="upper center",
                  bbox_to_anchor=(0.5, -0.1), ncol=5, fontsize=8, frameon=False)
    return ax


def literal_title(ax: Axes, text: str, fontsize: float = 10) -> None:
    """Set ``text`` (a user's words: a scene name, a title) as the title of ``ax``, drawn
    literally: no mathtext (``$...$``) and no TeX, so any string draws."""
    ax.set_title(text, fontsize=fontsize, parse_math=False, usetex=False)


def save_drive_plot(
    grid: OccupancyGrid,
    stale_grid: OccupancyGrid | None,
    global_path: ArrayLike,
    trajectory: ArrayLike,
    title: str,
    out: str | os.PathLike[str],
    **kwargs: Any,
) -> Path:
    """The plot of ``rvp drive``: :func:`rvp_pymunk.viz.drive_plot.save_drive_plot` (the
    moving obstacles' tracks and the margin zone are keyword options there)."""
    from .drive_plot import save_drive_plot as save

    return save(grid, stale_grid, global_path, trajectory, title, out, **kwargs)


def _aspect(grid: OccupancyGrid, *paths: FloatArray) -> float:
    x0, x1, y0, y1 = grid.extent
    for p in paths:
        x0, x1 = min(x0, float(p[:, 0].min())), max(x1, float(p[:, 0].max()))
        y0, y1 = min(y0, float(p[:, 1].min())), max(y1, float(p[:, 1].max()))
    return float(np.clip((y1 - y0) / max(x1 - x0, 1e-12), 0.2, 2.0))


def save_plot(
    result: Result,
    grid: OccupancyGrid,
    global_path: ArrayLike,
    path_png: str | os.PathLike[str],
    *,
    name: str | None = None,
) -> Path:
    """:func:`plot_result` written to a PNG file, atomically; returns its path. With
    ``name`` (a scene's), the title is the name (drawn literally) over the summary.

    Examples
    --------
    >>> import pathlib, tempfile, numpy as np, rvp_pymunk as rvp
    >>> grid = rvp.OccupancyGrid(np.zeros((10, 20)), resolution=0.2)
    >>> line = [[0.5, 1.0], [3.5, 1.0]]
    >>> with tempfile.TemporaryDirectory() as d:
    ...     out = save_plot(rvp.plan(line, grid), grid, line, pathlib.Path(d) / "plan.png")
    ...     out.read_bytes()[:4] == b"\\x89PNG"
    True
    """
    title = None if name is None else f"{name}\n{_summary(result)}"
    ax = plot_result(result, grid, global_path, title=title)
    return _save_figure(ax.figure, path_png)  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------
# scenarios of the figures (small grids, so that every figure plans in well under a second)
class _Canvas:
    """A zero grid with painting helpers: discs and boxes of weight ``w`` (max-combined)."""

    def __init__(self, width: float, height: float, res: float = 0.2) -> None:
        self.res = res
        self.values = np.zeros((round(height / res), round(width / res)))
        xs = (np.arange(self.values.shape[1]) + 0.5) * res
        ys = (np.arange(self.values.shape[0]) + 0.5) * res
        self.x, self.y = np.meshgrid(xs, ys)

    def paint(self, mask: NDArray[np.bool_], w: float) -> _Canvas:
        self.values[mask] = np.maximum(self.values[mask], w)
        return self

    def disc(self, cx: float, cy: float, r: float, w: float = 1.0) -> _Canvas:
        return self.paint((self.x - cx) ** 2 + (self.y - cy) ** 2 <= r * r, w)

    def box(self, x0: float, x1: float, y0: float, y1: float, w: float = 1.0) -> _Canvas:
        m = (self.x >= x0) & (self.x <= x1) & (self.y >= y0) & (self.y <= y1)
        return self.paint(m, w)

    def clear_disc(self, cx: float, cy: float, r: float) -> _Canvas:
        self.values[(self.x - cx) ** 2 + (self.y - cy) ** 2 <= r * r] = 0.0
        return self

    def grid(self) -> OccupancyGrid:
        return OccupancyGrid(self.values.copy(), resolution=self.res)


_STRAIGHT = np.array([[1.0, 4.0], [19.0, 4.0]])
_MARGIN = 0.3


def _scenarios() -> list[tuple[str, OccupancyGrid, FloatArray]]:
    """The four cases of the scenario figure, on a 20 m x 8 m grid at 0.2 m."""
    none = _Canvas(20, 8).box(8.0, 11.0, 6.5, 7.5).disc(15.0, 1.0, 0.6)
    one = _Canvas(20, 8).disc(10.0, 4.2, 0.8)
    several = (_Canvas(20, 8).disc(8.0, 3.6, 0.7).disc(9.0, 4.5, 0.6)
               .box(9.5, 11.0, 3.0, 4.2).disc(12.0, 4.3, 0.5, w=0.6))
    odd = (_Canvas(20, 8).box(9.0, 12.0, 2.5, 3.0).box(11.5, 12.0, 2.5, 5.5)
           .box(9.0, 12.0, 5.0, 5.5))
    return [
        ("(a) no obstacle near the path", none.grid(), _STRAIGHT),
        ("(b) one obstacle on the path", one.grid(), _STRAIGHT),
        ("(c) several overlapping obstacles (one soft, eps = 0.6)", several.grid(), _STRAIGHT),
        ("(d) an oddly shaped (U-shaped) obstacle", odd.grid(), _STRAIGHT),
    ]


def random_scenario(seed: int = 0) -> tuple[OccupancyGrid, FloatArray]:
    """A random cluttered scene: discs and boxes, and a random curved global path.

    The grid is 24 m x 14 m at 0.2 m; everything comes from
    ``numpy.random.default_rng(seed)``. The start and goal are kept clear of obstacles.

    Examples
    --------
    >>> grid, gp = random_scenario(3)
    >>> grid.shape, gp.shape
    ((70, 120), (60, 2))
    >>> g2, gp2 = random_scenario(3)
    >>> bool((grid.values == g2.values).all() and (gp == gp2).all())
    True
    """
    rng = np.random.default_rng(seed)
    width, height = 24.0, 14.0
    canvas = _Canvas(width, height)
    for _ in range(int(rng.integers(6, 10))):
        canvas.disc(float(rng.uniform(3, width - 3)), float(rng.uniform(1, height - 1)),
                    float(rng.uniform(0.4, 1.1)))
    for _ in range(int(rng.integers(4, 7))):
        cx, cy = float(rng.uniform(3, width - 3)), float(rng.uniform(1, height - 1))
        hw, hh = rng.uniform(0.25, 1.0, size=2)
        canvas.box(cx - hw, cx + hw, cy - hh, cy + hh, w=float(rng.choice([1.0, 1.0, 0.7])))
    y0, y1 = rng.uniform(4.0, height - 4.0, size=2)
    amp = rng.uniform(-2.5, 2.5, size=2)
    t = np.linspace(0.0, 1.0, 60)
    gp = np.column_stack((
        1.0 + (width - 2.0) * t,
        y0 + (y1 - y0) * t + amp[0] * np.sin(np.pi * t) + amp[1] * np.sin(2 * np.pi * t),
    ))
    gp[:, 1] = np.clip(gp[:, 1], 0.5, height - 0.5)
    for p in (gp[0], gp[-1]):
        canvas.clear_disc(float(p[0]), float(p[1]), 1.0)
    return canvas.grid(), gp


# ---------------------------------------------------------------------------------------
# the figures
def figure_force_profile(
    params: Params, out: str | os.PathLike[str], *, resolution: float = 0.2
) -> Path:
    """The obstacle force ``f(r)`` over the distance ``r`` (paper Fig. 2 and eq. obj_force).

    Left: linear scale, ``r`` from 0 to the cutoff ``r_c``, with the full-strength zone
    ``r <= a1`` shaded; right: log scale, showing the exponential tail down to the cutoff.

    Parameters
    ----------
    params : Params
        Its derived fields (``a1``, ``a3``, ``r_c``) are resolved for ``resolution``.
    out : path-like
        The PNG to write.
    resolution : float
        Grid resolution [m] used to resolve ``params``.
    """
    p = params.resolve(resolution)
    a1, a2, a3, n, rc = (p.obstacle_radius, p.obstacle_gain, p.obstacle_decay,
                         p.obstacle_exponent, p.field_cutoff)
    r = np.linspace(rc * 1e-3, rc, 1000)
    f = force_profile(r, a1=a1, a2=a2, a3=a3, n=n, cutoff=rc)
    f_a1 = float(force_profile([a1], a1=a1, a2=a2, a3=a3, n=n)[0])
    fig = _new_figure((10.0, 4.0))
    left, right = fig.subplots(1, 2)
    for ax, logy in ((left, False), (right, True)):
        ax.axvspan(0.0, a1, color="0.9", zorder=0, label=r"$r \leq a_1$ (full strength)")
        ax.plot(r, f, color="black", linewidth=2.0, label=r"$f(r)$")
        ax.axvline(a1, color="tab:red", linestyle="--", linewidth=1.2, label=f"$a_1$ = {a1:.2f} m")
        ax.axvline(rc, color="tab:gray", linestyle=":", linewidth=1.2,
                   label=f"cutoff $r_c$ = {rc:.2f} m")
        ax.plot([a1], [f_a1], marker="o", color="tab:red", zorder=5)
        ax.set_xlim(0.0, rc * 1.03)
        ax.set_xlabel("distance to the sensed point r [m]")
        ax.set_ylabel("force per unit weight [N]")
        if logy:
            ax.set_yscale("log")
            ax.set_ylim(f_a1 * 5e-4, f_a1 * 20)
            ax.axhline(1e-3 * f_a1, color="tab:gray", linewidth=0.8,
                       label=r"$10^{-3} f(a_1)$: the tail's end")
            ax.set_title("log scale: exponential tail, decay length "
                         f"$a_3$ = {a3:.2f} m", fontsize=10)
        else:
            ax.set_ylim(0.0, f_a1 * 4.0)
            ax.annotate(f"$f(a_1) = a_2 / a_1^n$ = {f_a1:.2f} N", xy=(a1, f_a1),
                        xytext=(a1 + 0.1 * rc, f_a1 * 1.8),
                        arrowprops={"arrowstyle": "->", "color": "tab:red"}, fontsize=9)
            ax.set_title(f"obstacle force: $a_2$ = {a2:g}, n = {n:g} "
                         r"($a_2 / r^n$, then $\times e^{-(r-a_1)/a_3}$)", fontsize=10)
        ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"the parameters resolved for d_c = {p.safety_margin:g} m on "
                 f"{resolution:g} m cells (h = {p.spacing:g} m)", fontsize=9)
    return _save_figure(fig, out)


def figure_scenarios(out: str | os.PathLike[str]) -> Path:
    """Four panels: no obstacle near the path, one on it, several overlapping it, and an
    oddly shaped one (paper Fig. 4-style results), each planned with :func:`plan`."""
    cases = _scenarios()
    fig = _new_figure((12.0, 6.8))
    axes = fig.subplots(2, 2).ravel()
    params = Params(safety_margin=_MARGIN)
    for ax, (name, grid, gp) in zip(axes, cases, strict=True):
        result = plan(gp, grid, params)
        log.info("scenario %s: %s", name, _summary(result))
        plot_result(result, grid, gp, ax=ax, title=f"{name}\n{_summary(result)}",
                    legend=False)
    handles, _ = axes[0].get_legend_handles_labels()
    fig.legend(handles=[*handles, _margin_patch(_MARGIN)], loc="outside lower center", ncol=5,
               fontsize=9, frameon=False)
    return _save_figure(fig, out)


def _reshape_case() -> tuple[OccupancyGrid, FloatArray]:
    return _Canvas(20, 8).disc(10.0, 4.3, 1.0).grid(), _STRAIGHT


def figure_reshaping_over_time(
    out: str | os.PathLike[str], *, steps: tuple[int, ...] = (1, 5, 10, 20, 40)
) -> Path:
    """The string during one reshaping pass (Algorithm 1), drawn at several integration
    steps in a colour ramp (paper Fig. 4 style), with the final spline path.

    Parameters
    ----------
    out : path-like
        The PNG to write.
    steps : tuple of int
        Integration steps to draw (those beyond the end of the pass are skipped); the
        final step is always drawn.
    """
    from matplotlib import colormaps

    grid, gp = _reshape_case()
    frames: list[Frame] = []
    result = reshape(gp, grid, Params(safety_margin=_MARGIN), observer=frames.append)
    if not frames:
        raise RuntimeError("the reshaping pass made no integration step")
    last = frames[-1].step
    wanted = sorted({s for s in steps if 1 <= s < last} | {last})
    by_step = {f.step: f for f in frames}
    fig = _new_figure((11.0, 4.2))
    ax = fig.add_subplot()
    _draw_grid(ax, grid)
    _draw_margin(ax, grid, _MARGIN)
    _draw_global(ax, gp)
    ramp = colormaps["viridis"]
    for k, s in enumerate(wanted):
        fr = by_step[s]
        colour = ramp(k / max(len(wanted) - 1, 1) * 0.9)
        label = f"masses, step {s}" + (" (settled)" if s == last else "")
        ax.plot(fr.positions[:, 0], fr.positions[:, 1], "-o", color=colour, markersize=3,
                linewidth=1.0, label=label, zorder=3)
    final = frames[-1]
    # hollow and above the masses: on a straight global path the anchors lie under the
    # masses of step 1
    ax.plot(final.anchors[:, 0], final.anchors[:, 1], linestyle="none", marker="s",
            markersize=5, markerfacecolor="none", markeredgecolor="tab:orange",
            markeredgewidth=1.2, label="anchors", zorder=3.6)
    ax.plot(result.path[:, 0], result.path[:, 1], color=LOCAL_COLOUR, linewidth=2.0,
            label="local path (spline)", zorder=3.5)
    _draw_endpoints(ax, gp)
    _fit_limits(ax, grid, gp, result.path)
    ax.set_ylim(1.0, 7.0)
    ax.set_title(f"one reshaping pass (Algorithm 1): {last} steps, {result.status.value}, "
                 f"min clearance {result.min_clearance:.2f} m", fontsize=10)
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=[*handles, _margin_patch(_MARGIN)], fontsize=8, loc="upper left", ncol=2)
    return _save_figure(fig, out)


def _iterations_case() -> tuple[OccupancyGrid, FloatArray, Params]:
    """A 6 m x 2.2 m block across the path: the paper's loop pushes the string out, but
    not far enough in one pass; with the violating points inserted, the second is safe. The
    rescue and the tightening are off: the figure shows Algorithm 2 as in the paper."""
    values = np.zeros((40, 100))
    values[15:26, 35:65] = 1.0  # x 7-13 m, y 3.0-5.2 m
    return (OccupancyGrid(values, resolution=0.2), np.array([[1.0, 4.1], [19.0, 4.1]]),
            Params(safety_margin=0.4, rescue=False, tighten=False))


def _pass_title(rec: IterationRecord, n_bad: int, last: bool) -> str:
    """What a pass of ``Result.history`` was, and its check: an iteration of Algorithm 2
    (its red points go into the next string, unless it is the last) or a tightening
    settling (``outcome == "tighten"``)."""
    kind = (f"tightening settling (pass {rec.iteration})" if rec.outcome == "tighten"
            else f"iteration {rec.iteration}")
    bad = f"{n_bad} evaluation points closer than d_c = {rec.check.margin:g} m"
    if n_bad and not last and rec.outcome != "tighten":
        bad += " (inserted into the next string)"
    return f"{kind}: {bad}, min clearance {rec.check.min_clearance:.2f} m, {rec.steps} steps"


def figure_iterations(out: str | os.PathLike[str]) -> Path:
    """Algorithm 2 over its iterations: one panel per pass with its path and the
    evaluation points of its collision check, green where the clearance is at least the
    margin ``d_c`` and red where it is less (those are inserted into the next string), and
    the masses at the end of the pass; one legend for all, below them."""
    grid, gp, params = _iterations_case()
    result = plan(gp, grid, params)
    recs = result.history
    if not recs:
        raise RuntimeError("the iterations case needed no iteration")
    fig = _new_figure((10.0, 2.6 * len(recs) + 1.2))
    axes = np.atleast_1d(fig.subplots(len(recs), 1, sharex=True, squeeze=False).ravel())
    for k, (ax, rec) in enumerate(zip(axes, recs, strict=True)):
        chk = rec.check
        ok = chk.clearance >= chk.margin
        _draw_grid(ax, grid)
        _draw_margin(ax, grid, chk.margin)
        ax.plot(gp[:, 0], gp[:, 1], linestyle="--", color=GLOBAL_COLOUR, linewidth=1.0,
                alpha=0.6, label="global path", zorder=2)
        ax.plot(rec.path[:, 0], rec.path[:, 1], color=LOCAL_COLOUR, linewidth=3.0,
                label="path of the iteration", zorder=3)
        ax.scatter(rec.masses[:, 0], rec.masses[:, 1], s=22, facecolors="none",
                   edgecolors="black", linewidths=0.7, zorder=4, label="masses at the end")
        ax.scatter(chk.points[ok, 0], chk.points[ok, 1], s=3, color=SAFE_COLOUR, zorder=5,
                   label=r"evaluation point, clearance $\geq d_c$")
        ax.scatter(chk.points[~ok, 0], chk.points[~ok, 1], s=6, color=UNSAFE_COLOUR,
                   zorder=5, label=r"evaluation point, clearance $< d_c$")
        _draw_endpoints(ax, gp)
        _fit_limits(ax, grid, gp, rec.path)
        ax.set_ylim(1.0, 7.2)
        ax.set_title(_pass_title(rec, int((~ok).sum()), k == len(recs) - 1), fontsize=10)
    for ax in axes[:-1]:
        ax.set_xlabel("")
    handles, _ = axes[0].get_legend_handles_labels()
    fig.legend(handles=[*handles, _margin_patch(params.safety_margin)],
               loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"Algorithm 2 (rescue and tightening off): {result.status.value} after "
                 f"{result.iterations} iteration(s), min clearance "
                 f"{result.min_clearance:.2f} m", fontsize=11)
    return _save_figure(fig, out)


RANDOM_STEP_BUDGET = 20_000
"""The integration steps the random scenario's plan may take (a bound, deterministic)."""


def figure_random_scenario(out: str | os.PathLike[str], seed: int = 0) -> Path:
    """A random cluttered scenario (:func:`random_scenario`) planned and plotted."""
    grid, gp = random_scenario(seed)
    # a step budget, not a time budget: the same figure on every machine and run
    result = plan(gp, grid, Params(safety_margin=_MARGIN, step_budget=RANDOM_STEP_BUDGET))
    ax = plot_result(result, grid, gp,
                     title=f"random scenario, seed {seed}: {_summary(result)}")
    return _save_figure(ax.figure, out)  # type: ignore[arg-type]


FIGURES: tuple[tuple[str, Callable[[Path], Path]], ...] = (
    ("force_profile.png", lambda p: figure_force_profile(Params(), p)),
    ("scenarios.png", figure_scenarios),
    ("reshaping_over_time.png", figure_reshaping_over_time),
    ("iterations.png", figure_iterations),
    ("random_scenario.png", figure_random_scenario),
)
"""``(file name, maker)`` of each figure that :func:`make_figures` writes."""


def make_figures(
    out_dir: str | os.PathLike[str], *, progress: Progress | None = None
) -> list[Path]:
    """Write every figure into ``out_dir`` (created if needed); returns their paths.

    All of them or none: they are drawn into a staging folder inside ``out_dir`` and moved
    into place together at the end, so an error or Ctrl-C leaves the earlier figures there
    untouched (see :func:`~rvp_pymunk._shared.files.staged_outputs`).

    Parameters
    ----------
    out_dir : path-like
        Folder for the PNGs (file names in :data:`FIGURES`).
    progress : callable, optional
        Called with the number of figures done (``1 .. len(FIGURES)``) after each, e.g. a
        progress bar's ``update``.
    """
    out = Path(out_dir)
    # all of them or none: they are drawn in a staging folder and moved in at the end, so
    # an error or Ctrl-C leaves the folder's earlier figures as they were
    with staged_outputs(out) as stage, _interrupts_kept() as check:
        for k, (name, make) in enumerate(FIGURES, start=1):
            log.info("figure %d/%d: %s", k, len(FIGURES), name)
            make(stage / name)
            check()
            if progress is not None:
                progress(k)
    return [out / name for name, _ in FIGURES]


@contextlib.contextmanager
def _interrupts_kept() -> Iterator[Callable[[], None]]:
    """While inside, Ctrl-C (SIGINT) raises ``KeyboardInterrupt`` as Python's default
    handler does, and is remembered: one that Python swallowed (raised inside a finaliser or
    a weak reference's callback, as matplotlib's under garbage collection, which only prints
    "Exception ignored in ...") is raised again by the yielded check and when the block
    ends. Outside the main thread, or with another handler installed, nothing changes."""
    hit: list[bool] = []

    def check() -> None:
        if hit:
            raise KeyboardInterrupt

    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield check
        return

    def handler(_sig: int, _frame: object) -> None:
        hit.append(True)
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield check
    finally:
        signal.signal(signal.SIGINT, old)
    check()
