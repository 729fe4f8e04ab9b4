"""A Frenet-lattice minimum-deviation planner: the yardstick of path quality.

:func:`lattice` answers "how close to the global path can a safe path be?" on the same
input and with the same interface as the baselines of :mod:`rvp_pymunk.baselines`, so RVP's
deviation can be put over the best deviation a lattice path reaches. The ratio is >= 1 up
to the lattice's discretisation, except where its structure leaves a better path out: a
lattice path visits the stations of the global path in order, so it cannot cut across the
mouth of a hairpin as a string can (see :func:`lattice`).
:func:`mean_squared_deviation` is the deviation measure to do it with: the mean squared
distance to the global path over points spaced evenly along a path, so that paths sampled
differently compare.

Both are pure numpy/scipy and deterministic.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .._shared.types import BoolArray, FloatArray
from ..core.environment import OccupancyGrid
from ..core.geometry import arc_length, as_path, densify, point_segment_distance, resample
from ..errors import InputError
from .baselines import BaselineResult

__all__ = ["lattice", "mean_squared_deviation"]

logger = logging.getLogger(__name__)

IntArray = NDArray[np.intp]

_TIGHT = 1e-9
"""Extra clearance [m] the lattice asks of its nodes and edges, so that the exact check of
the returned polyline (a different summation of the same distances) cannot disagree."""


# =========================================================================================
# the dynamic programme
# =========================================================================================
def _dp(
    cost: FloatArray,
    admissible: BoolArray,
    max_jump: int,
    smooth: float | FloatArray,
    edges: BoolArray | None = None,
    edge_cost: FloatArray | None = None,
) -> tuple[IntArray, float] | None:
    """Minimum-cost sequence of one node per station, lateral jumps bounded.

    Minimises ``sum_k cost[k, i_k] + sum_k smooth[k] (i_{k+1} - i_k)^2`` (plus, with
    ``edge_cost``, the cost of each edge used, indexed like ``edges``) over index
    sequences ``i_0 .. i_{S-1}`` with ``admissible[k, i_k]``, ``|i_{k+1} - i_k| <= max_jump``
    and, with ``edges``, ``edges[k, i_{k+1}, i_k - i_{k+1} + max_jump]`` (the edge from node
    ``j + m - max_jump`` of station ``k`` to node ``j`` of station ``k + 1`` is ``edges[k, j,
    m]``). Ties go to the smaller index of the earlier station.

    Parameters
    ----------
    cost : ndarray, shape (S, O)
        Node costs.
    admissible : ndarray of bool, shape (S, O)
        Usable nodes.
    max_jump : int
        Largest index change between consecutive stations, ``>= 0``.
    smooth : float or ndarray, shape (S - 1,)
        Weight of the squared index change of each station pair.
    edges : ndarray of bool, shape (S - 1, O, 2 max_jump + 1), optional
        Usable edges (all within ``max_jump`` if omitted).
    edge_cost : ndarray, shape (S - 1, O, 2 max_jump + 1), optional
        Cost of each edge.

    Returns
    -------
    (indices, total) or None
        The optimal indices, shape ``(S,)``, and their cost; ``None`` when no sequence is
        admissible.

    Examples
    --------
    >>> cost = np.array([[0.0, 0.0, 0.0], [4.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    >>> ok = np.array([[False, True, False], [True, False, True], [False, True, False]])
    >>> idx, total = _dp(cost, ok, 1, 0.5)
    >>> idx.tolist(), total
    ([1, 2, 1], 1.0)
    """
    n_st, n_off = cost.shape
    jump = int(max_jump)
    width = 2 * jump + 1
    sm = np.broadcast_to(np.asarray(smooth, dtype=np.float64), (n_st - 1,))
    d2 = (np.arange(width) - jump).astype(np.float64) ** 2
    v = np.where(admissible[0], cost[0], np.inf)
    back = np.empty((max(n_st - 1, 0), n_off), dtype=np.intp)
    pad = np.full(n_off + 2 * jump, np.inf)
    view = sliding_window_view(pad, width)  # view[j, m] = pad[j + m]: from node j + m - jump
    rows = np.arange(n_off)
    for k in range(n_st - 1):
        pad[jump : jump + n_off] = v
        tot = view + sm[k] * d2
        if edge_cost is not None:
            tot = tot + edge_cost[k]
        if edges is not None:
            tot = np.where(edges[k], tot, np.inf)
        m = np.argmin(tot, axis=1)
        back[k] = m
        v = np.where(admissible[k + 1], tot[rows, m] + cost[k + 1], np.inf)
    j = int(np.argmin(v))
    total = float(v[j])
    if not math.isfinite(total):
        return None
    idx = np.empty(n_st, dtype=np.intp)
    idx[-1] = j
    for k in range(n_st - 2, -1, -1):
        idx[k] = idx[k + 1] + back[k, idx[k + 1]] - jump
    return idx, total


# =========================================================================================
# exact geometry
# =========================================================================================
class _Obstacles:
    """The sensed points in a KD-tree, with exact clearance tests of segments."""

    def __init__(self, grid: OccupancyGrid) -> None:
        self.points = np.asarray(grid.points, dtype=np.float64)
        self.tree = cKDTree(self.points) if len(self.points) else None

    def clearance(self, p: FloatArray) -> FloatArray:
        if self.tree is None:
            return np.full(len(p), np.inf)
        d, _ = self.tree.query(p)
        return np.asarray(d, dtype=np.float64)

    def segments_clear(
        self, a: FloatArray, b: FloatArray, ca: FloatArray, cb: FloatArray, margin: float
    ) -> BoolArray:
        """Exact: does every point of segment ``a[i]-b[i]`` keep ``>= margin`` from every
        sensed point? ``ca``, ``cb`` are the clearances of the ends.

        Decided by bounds where they can (clearance is 1-Lipschitz, so along a segment of
        half-length ``h`` it is at least ``max(min(ca, cb), c_mid) - h``; below the margin
        at an end or at the midpoint it fails), else by the exact point-to-segment distance
        to every sensed point within ``margin + h`` of the midpoint (any point closer than
        ``margin`` to the segment is among them).
        """
        out = np.ones(len(a), dtype=bool)
        if self.tree is None or len(a) == 0:
            return out
        half = 0.5 * np.hypot(*(b - a).T)
        low = np.minimum(ca, cb)
        out &= low >= margin
        todo = np.flatnonzero(out & (low - half < margin))
        if len(todo) == 0:
            return out
        mid = 0.5 * (a[todo] + b[todo])
        cm = self.clearance(mid)
        h = half[todo]
        bad = cm < margin
        out[todo[bad]] = False
        sure = np.maximum(low[todo], cm) - h >= margin
        rest = ~bad & ~sure
        if not np.any(rest):
            return out
        sel = todo[rest]
        cand = self.tree.query_ball_point(mid[rest], margin + h[rest])
        lengths = np.fromiter((len(c) for c in cand), dtype=np.intp, count=len(cand))
        if lengths.sum() == 0:
            return out
        seg = np.repeat(np.arange(len(sel)), lengths)
        idx = np.fromiter((i for c in cand for i in c), dtype=np.intp, count=int(lengths.sum()))
        d = point_segment_distance(self.points[idx], a[sel][seg], b[sel][seg])
        dmin = np.full(len(sel), np.inf)
        np.minimum.at(dmin, seg, d)
        out[sel] = dmin >= margin
        return out


def _frame(path: FloatArray, spacing: float, window: float) -> tuple[FloatArray, FloatArray]:
    """Stations (the vertices of ``path`` plus evenly interpolated points, at most
    ``spacing`` apart) and unit normals from tangents smoothed over ``+-window`` of arc
    length."""
    st = densify(path, spacing)
    s_path = arc_length(path)
    s = arc_length(st)
    total = s[-1]

    def at(t: FloatArray) -> FloatArray:
        return np.column_stack((np.interp(t, s_path, path[:, 0]), np.interp(t, s_path, path[:, 1])))

    tan = at(np.minimum(s + window, total)) - at(np.maximum(s - window, 0.0))
    norm = np.hypot(*tan.T)
    local = np.gradient(st, axis=0)  # a fold back onto itself: the local direction
    tan = np.where((norm > 1e-9 * max(window, 1e-300))[:, None], tan, local)
    tan /= np.hypot(*tan.T)[:, None]
    return st, np.column_stack((-tan[:, 1], tan[:, 0]))


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool | str | bytes):
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise InputError(f"{name}: must be a positive finite number, got {value!r}")
    return v


def _result(
    path: FloatArray, grid: OccupancyGrid, d_c: float, iterations: int, steps: int, status: str | None
) -> BaselineResult:
    out = np.array(path, dtype=np.float64)
    out.setflags(write=False)
    clr = float(grid.polyline_clearance(out))
    safe = clr >= d_c
    if status is None:
        status = "safe" if safe else "unsafe"
    return BaselineResult(out, bool(safe), status, iterations, steps, clr)


# =========================================================================================
# the planner
# =========================================================================================
def _options(path: FloatArray, grid: OccupancyGrid, safety_margin: float, seed: int,
             station_spacing: float | None, offset_step: float | None, half_width: float,
             max_half_width: float | None, max_slope: float, smoothness: float,
             normal_window: float | None) -> tuple[float, ...]:
    """Validated options of :func:`lattice`: ``d_c, ds, step, W, max_slope, W_max, w,
    lambda``."""
    if not isinstance(grid, OccupancyGrid):
        raise InputError(f"grid: expected an OccupancyGrid, got {type(grid).__name__}")
    d_c = _positive(safety_margin, "safety_margin")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"seed: expected an integer >= 0, got {seed!r}")
    res = float(grid.resolution)
    ds = _positive(station_spacing, "station_spacing") if station_spacing is not None else max(res, 0.5 * d_c)
    step = _positive(offset_step, "offset_step") if offset_step is not None else 0.5 * res
    width = _positive(half_width, "half_width")
    x0, x1, y0, y1 = grid.extent
    slope = _positive(max_slope, "max_slope")
    wmax = (
        _positive(max_half_width, "max_half_width")
        if max_half_width is not None
        else min(math.hypot(x1 - x0, y1 - y0), 0.5 * slope * float(arc_length(path)[-1]))
    )
    wmax = max(wmax, width)
    window = _positive(normal_window, "normal_window") if normal_window is not None else 10.0 * ds
    if isinstance(smoothness, bool) or not (math.isfinite(float(smoothness)) and smoothness >= 0):
        raise InputError(f"smoothness: must be a finite number >= 0, got {smoothness!r}")
    return d_c, ds, step, width, slope, wmax, window, float(smoothness)


def _edges(nodes: FloatArray, off: FloatArray, ok: BoolArray, e2: FloatArray, st: FloatArray,
           nrm: FloatArray, jumps: IntArray, jump: int, progress: bool
           ) -> tuple[IntArray, BoolArray, FloatArray]:
    """The lattice's edges between consecutive stations: ``src[j, m]`` the node of station
    ``k`` that edge ``m`` into node ``j`` of station ``k + 1`` leaves (clipped), whether the
    edge exists (``edges[k, j, m]``: within the jump bound, between admissible nodes, making
    progress if asked), and its cost, the trapezoid rule of ``e^2`` along it."""
    n_off = len(off)
    chord = np.diff(st, axis=0)
    # edges[k, j, m]: from node j + m - jump of station k to node j of station k + 1
    mm = np.arange(2 * jump + 1)
    src = np.arange(n_off)[:, None] + mm[None, :] - jump  # (O, W)
    inside = (src >= 0) & (src < n_off)
    src_c = np.clip(src, 0, n_off - 1)
    edges = inside[None] & (np.abs(mm - jump)[None, None, :] <= jumps[:, None, None])
    # progress along the chord: (x1 - x0 + o_j n1 - o_i n0) . c
    c0 = np.einsum("ki,ki->k", chord, chord)
    a1 = np.einsum("ki,ki->k", nrm[1:], chord)
    a0 = np.einsum("ki,ki->k", nrm[:-1], chord)
    prog = (c0[:, None, None] + off[None, :, None] * a1[:, None, None]
            - off[src_c][None] * a0[:, None, None])
    if progress:
        edges &= prog > 0
    edges &= ok[1:, :, None] & ok[:-1][:, src_c]
    seg = nodes[1:, :, None, :] - nodes[:-1][:, src_c]
    ecost = 0.5 * (e2[1:, :, None] + e2[:-1][:, src_c]) * np.hypot(seg[..., 0], seg[..., 1])
    return src_c, edges, np.where(edges, ecost, 0.0)


def _answered(path: FloatArray, grid: OccupancyGrid, d_c: float, ends: FloatArray
              ) -> BaselineResult | None:
    """The answer when there is nothing to plan: an end too close, or the global path safe."""
    if ends[0] < d_c:
        return _result(path, grid, d_c, 0, 0, "invalid_start")
    if ends[1] < d_c:
        return _result(path, grid, d_c, 0, 0, "invalid_goal")
    if grid.polyline_clearance(path) >= d_c:
        return _result(path, grid, d_c, 0, 0, None)
    return None


def lattice(
    global_path: ArrayLike,
    grid: OccupancyGrid,
    *,
    safety_margin: float,
    seed: int = 0,
    station_spacing: float | None = None,
    offset_step: float | None = None,
    half_width: float = 4.0,
    max_half_width: float | None = None,
    max_slope: float = 2.0,
    smoothness: float = 0.1,
    normal_window: float | None = None,
    progress: bool = True,
    within_grid: bool = True,
    deviation: str = "offset",
) -> BaselineResult:
    r"""Frenet-lattice minimum-deviation path: the best safe path near the global path.

    **Lattice.** Stations ``x_k`` on the global path: its vertices plus evenly
    interpolated points, no two more than ``ds = station_spacing`` (auto
    ``max(res, d_c / 2)``) of arc length apart. At each station a unit normal ``n_k``, the
    tangent (``x(s_k + w) - x(s_k - w)``, ``w = normal_window``, auto ``10 ds``, clipped to
    the path) rotated by +90 degrees: smoothed, so the normals turn gradually through a
    sharp corner and the offset lines of a wiggly global path fold less. Nodes
    ``q_{k,i} = x_k + o_i n_k`` at offsets ``o_i = i * step``, ``|o_i| <= W`` (``step =
    offset_step``, auto ``res / 2``; ``W = half_width``).

    **Problem.** Choose one offset per station, ``o_0 = o_{S-1} = 0`` (exact start and
    goal), minimising

    .. math::

        J = \sum_k \frac{e_k^2 + e_{k+1}^2}{2} \, |q_{k+1} - q_k|
            + \lambda \sum_k \frac{(o_{k+1} - o_k)^2}{s_{k+1} - s_k}

    the trapezoid rule of ``\int e^2 ds`` along the lattice path plus ``lambda =
    smoothness`` [m^2] times the integral of the squared slope ``(do/ds)^2`` (0 is
    minimum deviation alone, with a corner at each obstacle). ``e`` is a node's offset
    ``|o|`` (``deviation="offset"``, the classic Frenet cost) or its distance to the global
    polyline (``deviation="distance"``, the quantity :func:`mean_squared_deviation`
    averages, to the nearest point of the global path densified every ``step / 4``: an
    upper bound within ``step / 8``). They differ where the path bends, most at a hairpin
    whose other leg a node may be close to. On the first 200 benchmark scenarios (189
    solved) both gave the same mean squared deviation in 166, the offset cost a smaller one
    in 22 and a larger one in 1, in two thirds of the time: it is the default. Subject to

    * every node used keeps ``>= d_c`` from every sensed point (``>= d_c + 1e-9``; the
      clearances of all nodes the jump bound can reach from both ends, from one KD-tree
      query);
    * every edge used keeps ``>= d_c`` along its whole segment (exact point-to-segment
      distance, see below);
    * ``|o_{k+1} - o_k| <= max_slope (s_{k+1} - s_k)`` (rounded down to whole steps, at
      least one step);
    * with ``progress``, every edge makes progress: ``(q_{k+1} - q_k) . (x_{k+1} - x_k) >
      0``; on the inside of a turn tighter than the offset the nodes fold back, and such
      edges are refused (without it more scenarios are solved, but the paths step
      backwards and retrace themselves in spurs: not paths to measure others against);
    * with ``within_grid``, nodes stay inside the grid's extent (outside it the grid sees
      no obstacle, so a path there would be "safe" for nothing); the forced start and goal
      are exempt.

    Nodes at offset 0 are points of the global polyline and the stations include its
    vertices, so a run of zero offsets *is* the global path there.

    **Solution.** Dynamic programming over the stations, vectorised over the offsets
    (:func:`_dp`). Edges are checked lazily and exactly: the optimum's edges are checked;
    for each station pair with an edge that cuts a corner, every edge of that pair and its
    two neighbours on either side is checked, the failing ones removed, and the programme
    solved again, until the optimum's edges all pass (each round checks at least one new
    pair, so it ends). If no path exists, or the optimum uses the band's outermost offset
    (a wider band might do better), ``W`` is doubled, up to ``max_half_width`` (auto the
    smaller of the grid's diagonal and ``max_slope L / 2``, beyond which no offset is
    reachable from both ends of a global path of length ``L``). A global path that already
    keeps the margin is returned as it is.

    The result is optimal over the lattice. It is not the continuous optimum: offsets are
    quantised to ``step`` and stations to ``ds``, slopes are bounded, and a lattice path
    visits every station in order, so it cannot skip a stretch of the global path (a path
    across the mouth of a hairpin can have a smaller mean deviation than any lattice path).
    The returned path's ``safe`` and ``min_clearance`` are the exact polyline clearance
    (:meth:`OccupancyGrid.polyline_clearance`). The progress test is local: at a hairpin
    tighter than the offsets, distant parts of the path may still cross each other (the
    crossing path is still checked exactly for collision).

    Parameters
    ----------
    global_path : array_like, shape (N, 2)
        The desired global path [m].
    grid : OccupancyGrid
        The sensed environment.
    safety_margin : float
        ``d_c`` [m].
    seed : int
        Breaks exact ties between the two sides of an obstacle (which side is tried first).
    station_spacing, offset_step : float, optional
        ``ds`` and ``step`` [m]; auto ``max(res, d_c / 2)`` and ``res / 2``.
    half_width : float
        Initial half-width ``W`` of the offset band [m].
    max_half_width : float, optional
        Largest ``W`` [m]; auto ``min(diagonal, max_slope L / 2)`` (at least ``half_width``).
    max_slope : float
        Largest ``|do/ds|``.
    smoothness : float
        ``lambda`` [m^2].
    normal_window : float, optional
        Half-window ``w`` of the tangent smoothing [m]; auto ``10 ds``.
    progress : bool
        Refuse edges that step backwards along the global path.
    within_grid : bool
        Keep the nodes inside the grid's extent.
    deviation : {"offset", "distance"}
        The ``e`` of the cost: offset along the normal, or distance to the global path.

    Returns
    -------
    BaselineResult
        ``path`` (float64 ``(M, 2)``, exact start and goal), ``safe`` (exact), ``status``
        (``"safe"``; ``"unsafe"`` with the global path when no lateral corridor was found;
        ``"invalid_start"`` / ``"invalid_goal"`` with the global path when an end is closer
        than ``d_c`` to an obstacle), ``iterations`` (programmes solved), ``steps`` (nodes
        evaluated plus edges checked exactly), ``min_clearance``.

    Raises
    ------
    InputError
        For a malformed path, grid or parameter.

    Examples
    --------
    >>> v = np.zeros((40, 60)); v[18:22, 28:32] = 1   # a 0.8 m block on the path
    >>> g = OccupancyGrid(v, resolution=0.2)
    >>> r = lattice([[1.0, 4.0], [11.0, 4.0]], g, safety_margin=0.3)
    >>> r.status, r.safe, r.path[0].tolist(), r.path[-1].tolist()
    ('safe', True, [1.0, 4.0], [11.0, 4.0])
    >>> bool(r.min_clearance >= 0.3), round(float(np.abs(r.path[:, 1] - 4.0).max()), 2)
    (True, 0.7)
    """
    path = as_path(global_path, name="global_path")
    d_c, ds, step, width, slope, wmax, window, lam = _options(
        path, grid, safety_margin, seed, station_spacing, offset_step, half_width,
        max_half_width, max_slope, smoothness, normal_window)
    x0, x1, y0, y1 = grid.extent

    obs = _Obstacles(grid)
    ends = obs.clearance(path[[0, -1]])
    done = _answered(path, grid, d_c, ends)
    if done is not None:
        return done

    st, nrm = _frame(path, ds, window)
    n_st = len(st)
    piece = np.hypot(*np.diff(st, axis=0).T)
    if deviation not in ("distance", "offset"):
        raise InputError(f"deviation: expected 'distance' or 'offset', got {deviation!r}")
    fine_tree = cKDTree(densify(path, 0.25 * step))
    jumps = np.maximum(1, np.floor(slope * piece / step + 1e-9)).astype(np.intp)
    jump = int(jumps.max())
    smooth = lam * step**2 / piece
    reach = np.minimum(np.concatenate(([0], np.cumsum(jumps))),
                       np.concatenate((np.cumsum(jumps[::-1])[::-1], [0])))
    # ties between the sides: the programme prefers smaller indices; flip the offsets' order
    side = -1.0 if np.random.default_rng(int(seed)).random() < 0.5 else 1.0
    margin = d_c + _TIGHT
    iterations = steps = 0
    best: FloatArray | None = None
    while True:
        k_max = int(math.floor(width / step + 1e-9))
        off = side * step * np.arange(-k_max, k_max + 1, dtype=np.float64)
        n_off = len(off)
        zero = k_max
        nodes = st[:, None, :] + off[None, :, None] * nrm[:, None, :]  # (S, O, 2)
        # nodes the jump bound lets a path reach from both ends, inside the grid
        ok = np.abs(np.arange(n_off) - zero)[None, :] <= reach[:, None]
        if within_grid:
            ok &= (nodes[..., 0] >= x0) & (nodes[..., 0] <= x1)
            ok &= (nodes[..., 1] >= y0) & (nodes[..., 1] <= y1)
        clr = np.full((n_st, n_off), -np.inf)
        clr[ok] = obs.clearance(nodes[ok])
        steps += int(ok.sum())
        ok &= clr >= margin
        ok[0] = ok[-1] = False
        ok[0, zero] = ok[-1, zero] = True
        clr[0, zero], clr[-1, zero] = ends
        if deviation == "offset":
            e2 = np.broadcast_to(off[None, :] ** 2, (n_st, n_off))
        else:
            e2 = np.zeros((n_st, n_off))  # only admissible nodes are used
            e2[ok] = np.asarray(fine_tree.query(nodes[ok])[0], dtype=np.float64) ** 2
            e2[:, zero] = 0.0
        cost = np.zeros((n_st, n_off))
        src_c, edges, ecost = _edges(nodes, off, ok, e2, st, nrm, jumps, jump, progress)
        checked = np.zeros(n_st - 1, dtype=bool)
        sol: tuple[IntArray, float] | None = None
        while True:
            iterations += 1
            sol = _dp(cost, ok, jump, smooth, edges, ecost)
            if sol is None:
                break
            idx = sol[0]
            a = nodes[np.arange(n_st - 1), idx[:-1]]
            b = nodes[np.arange(1, n_st), idx[1:]]
            good = obs.segments_clear(a, b, clr[np.arange(n_st - 1), idx[:-1]],
                                      clr[np.arange(1, n_st), idx[1:]], margin)
            steps += n_st - 1
            if np.all(good):
                break
            fail = np.flatnonzero(~good)
            near = np.unique(np.clip(fail[:, None] + np.arange(-2, 3)[None], 0, n_st - 2))
            near = near[~checked[near]]
            if len(near) == 0:  # pragma: no cover - every failing pair was checked already
                raise AssertionError("lattice: a fully checked edge failed its check")
            checked[near] = True
            kk, jj, mm_ = np.nonzero(edges[near])
            kk = near[kk]
            ii = src_c[jj, mm_]  # edges exist only where src is inside: src_c == src
            passed = obs.segments_clear(nodes[kk, ii], nodes[kk + 1, jj], clr[kk, ii],
                                        clr[kk + 1, jj], margin)
            steps += len(kk)
            edges[kk[~passed], jj[~passed], mm_[~passed]] = False
        if sol is not None:
            idx = sol[0]
            best = nodes[np.arange(n_st), idx]
            if int(np.abs(idx - zero).max()) < k_max:
                break
        if width >= wmax:
            break
        width = min(2.0 * width, wmax)
        logger.debug("lattice: widening the band to %g m", width)
    if best is None:
        return _result(path, grid, d_c, iterations, steps, "unsafe")
    best[0], best[-1] = path[0], path[-1]
    out = as_path(best, name="lattice path")
    return _result(out, grid, d_c, iterations, steps, None)


# =========================================================================================
# the deviation measure
# =========================================================================================
def _polyline_distance(points: FloatArray, polyline: FloatArray) -> FloatArray:
    """Exact distance from each point to the polyline, in about ``O((N + M) log M)``.

    The polyline is densified to pieces of at most ``h`` (a fraction of its length); a
    KD-tree of the piece ends gives, for each point, the nearest end at ``d0``. The nearest
    point ``q`` of the polyline is at ``d <= d0`` and has a piece end within ``h / 2``, so
    the pieces beside the ends within ``d0 + h / 2`` of the point contain ``q``: the exact
    distance is the minimum over those candidates.
    """
    if len(polyline) == 1:
        return np.asarray(np.hypot(*(points - polyline[0]).T), dtype=np.float64)
    total = float(arc_length(polyline)[-1])
    h = max(total / 2000.0, 1e-12)
    fine = densify(polyline, h)
    half = 0.5 * float(np.hypot(*np.diff(fine, axis=0).T).max())
    tree = cKDTree(fine)
    d0, _ = tree.query(points)
    cand = tree.query_ball_point(points, np.asarray(d0) + half + 1e-12)
    lengths = np.fromiter((len(c) for c in cand), dtype=np.intp, count=len(cand))
    who = np.repeat(np.arange(len(points)), lengths)
    v = np.fromiter((i for c in cand for i in c), dtype=np.intp, count=int(lengths.sum()))
    # the pieces on both sides of each candidate end
    seg = np.concatenate((np.maximum(v - 1, 0), np.minimum(v, len(fine) - 2)))
    who2 = np.concatenate((who, who))
    d = point_segment_distance(points[who2], fine[seg], fine[seg + 1])
    best = np.full(len(points), np.inf)
    np.minimum.at(best, who2, d)
    return best


def mean_squared_deviation(path: ArrayLike, global_path: ArrayLike, spacing: float | None = None) -> float:
    """Mean squared distance to the global path over points spaced evenly along ``path``.

    ``path`` is resampled by arc length at ``n = ceil(L / spacing) + 1`` evenly spaced
    points (``L`` its length, ``spacing`` auto 0.05 m; both ends included), and the mean of
    the squared exact distance ``e`` from those points to the polyline ``global_path`` is
    taken [m^2], the two end points weighted half (the trapezoid rule, so that the mean of
    ``n`` points is the integral mean without an ``O(1 / n)`` bias). Unlike the sum over a
    path's own vertices (``metrics.path_deviation``), it does not depend on how the path
    was sampled, so paths of different planners compare: it is
    ``(1 / L) * integral of e(s)^2 ds`` up to the sampling (``O(spacing^2)``).

    Parameters
    ----------
    path : array_like, shape (M, 2)
        The path to measure [m].
    global_path : array_like, shape (N, 2)
        The reference polyline [m].
    spacing : float, optional
        Largest spacing of the evaluation points [m]; default 0.05.

    Returns
    -------
    float
        The mean squared deviation [m^2].

    Examples
    --------
    >>> mean_squared_deviation([[0, 1], [2, 1]], [[0, 0], [2, 0]])
    1.0
    >>> round(mean_squared_deviation([[0, 0], [1, 1], [2, 0]], [[0, 0], [2, 0]], 0.001), 4)
    0.3333
    """
    p = as_path(path)
    g = as_path(global_path, name="global_path")
    h = 0.05 if spacing is None else _positive(spacing, "spacing")
    total = float(arc_length(p)[-1])
    n = max(2, math.ceil(total / h) + 1)
    pts = resample(p, n)
    e2 = _polyline_distance(pts, g) ** 2
    # the trapezoid mean: the end points count half, so a path's mean does not lean toward
    # its ends by 1 / n (the plain mean would be (n - 1) / n of the integral mean)
    return float((e2.sum() - 0.5 * (e2[0] + e2[-1])) / (n - 1))
