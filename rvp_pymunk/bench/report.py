"""The summary (``summary.json``) and the report (``report.md`` and its plots) of a
benchmark run, recomputed from ``results.jsonl`` alone.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .._shared.files import atomic_write, write_json
from .._shared.types import FloatArray
from ..core.planner import plan
from .dataset import ScenarioConfig, scenario
from .planners import PLANNERS, rvp_params
from .records import REPORT, RUN_JSON, SUMMARY, load_records, read_run, unique_records

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["PAPER_SUCCESS", "summarize", "summary_table", "write_report"]

PAPER_SUCCESS = 0.943
"""The success rate RVP reaches in the paper (10,000 random scenarios)."""


def _median(xs: Iterable[Any]) -> float | None:
    v = [float(x) for x in xs if x is not None]
    return float(np.median(v)) if v else None


def _percentile(xs: Iterable[Any], q: float) -> float | None:
    v = [float(x) for x in xs if x is not None]
    return float(np.percentile(v, q)) if v else None


def _rate(k: int, n: int) -> float | None:
    return k / n if n else None


def _success(r: dict[str, Any]) -> bool:
    """The paper's success: a collision-free path (``verified``) from the start to the goal
    (``endpoints_ok``; records older than that field count on ``verified`` alone)."""
    return bool(r.get("verified")) and r.get("endpoints_ok") is not False


REFERENCE = "lattice"
"""The planner the deviation ratios are taken to (the minimum-deviation Frenet lattice)."""


def _deviation_ratios(recs: list[dict[str, Any]],
                      reference: dict[int, dict[str, Any]] | None) -> dict[str, Any]:
    """``msd(planner) / msd(lattice)`` over the scenarios where the global path collides and
    both paths are verified; ``None`` without a reference (``lattice`` not in the run)."""
    if reference is None:
        return {"median_deviation_ratio": None, "p90_deviation_ratio": None,
                "n_deviation_ratio": 0, "n_deviation_ratio_zero_reference": 0}
    ratios: list[float] = []
    zero = 0
    for r in recs:
        ref = reference.get(int(r["id"]))
        if (ref is None or not r.get("path_collides") or not _success(r)
                or not _success(ref) or r.get("msd") is None or ref.get("msd") is None):
            continue
        if float(ref["msd"]) <= 0.0:
            zero += 1
            continue
        ratios.append(float(r["msd"]) / float(ref["msd"]))
    return {"median_deviation_ratio": _median(ratios),
            "p90_deviation_ratio": _percentile(ratios, 90),
            "n_deviation_ratio": len(ratios), "n_deviation_ratio_zero_reference": zero}


def _planner_stats(recs: list[dict[str, Any]],
                   reference: dict[int, dict[str, Any]] | None = None) -> dict[str, Any]:
    ok = [r for r in recs if r.get("error") is None]
    feas = [r for r in recs if r.get("feasible")]
    coll = [r for r in recs if r.get("path_collides")]
    wins = sum(_success(r) for r in recs)
    statuses: dict[str, int] = {}
    for r in recs:
        statuses[str(r.get("status"))] = statuses.get(str(r.get("status")), 0) + 1
    disagree = sum(
        r.get("clearance_exact") is not None and r.get("safety_margin") is not None
        and bool(r["verified"]) != (r["clearance_exact"] >= r["safety_margin"] - 1e-9)
        for r in ok
    )
    return {
        "n": len(recs),
        "success": wins,
        "success_rate": _rate(wins, len(recs)),
        "feasible_n": len(feas),
        "feasible_success_rate": _rate(sum(_success(r) for r in feas), len(feas)),
        "colliding_n": len(coll),
        "colliding_success_rate": _rate(sum(_success(r) for r in coll), len(coll)),
        "safe_claimed": sum(bool(r.get("safe")) for r in recs),
        "false_safe": sum(bool(r.get("false_safe")) for r in recs),
        "errors": sum(r.get("error") is not None for r in recs),
        "endpoint_failures": sum(r.get("endpoints_ok") is False for r in ok),
        "left_grid": sum(r.get("in_grid") is False for r in ok),
        "exact_disagreements": int(disagree),
        "median_time_s": _median(r.get("time_s") for r in recs),
        "p99_time_s": _percentile((r.get("time_s") for r in recs), 99),
        "median_deviation": _median(r.get("deviation") for r in ok),
        "median_mse_cross_track": _median(r.get("mse_cross_track") for r in ok),
        "median_length_ratio": _median(r.get("length_ratio") for r in ok),
        "median_msd": _median(r.get("msd") for r in ok),
        **_deviation_ratios(recs, reference),
        "median_max_curvature": _median(r.get("max_curvature") for r in ok),
        "p95_max_curvature": _percentile((r.get("max_curvature") for r in ok), 95),
        "statuses": dict(sorted(statuses.items())),
    }


def _scenarios(records: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    """Difficulty fields of each scenario id (from its first record that has them)."""
    out: dict[int, dict[str, Any]] = {}
    for r in records:
        if r.get("feasible") is not None and int(r["id"]) not in out:
            out[int(r["id"])] = r
    return out


def _records_in_run(d: Path) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """The unique records of ``d/results.jsonl`` (the first of each ``(id, planner)``) whose
    scenario id is below the ``n`` of ``d/run.json`` (all of them without one), and that
    ``run.json`` (``None`` without one), read once for both."""
    records = unique_records(load_records(d))
    run = read_run(d / RUN_JSON) if (d / RUN_JSON).exists() else None
    if run is not None:
        n = int(run["n"])
        records = [r for r in records if int(r["id"]) < n]
    return records, run


def _completeness(run: dict[str, Any] | None, records: list[dict[str, Any]]) -> dict[str, Any]:
    """``tasks``, the ``n x planners`` of the folder's ``run``, and ``missing_tasks``, those
    without a record (a run ended by Ctrl-C or an error); both ``None`` without a
    ``run.json``."""
    if run is None:
        return {"tasks": None, "missing_tasks": None}
    want = {(i, str(p)) for i in range(int(run["n"])) for p in run["planners"]}
    have = {(int(r["id"]), str(r.get("planner"))) for r in records}
    return {"tasks": len(want), "missing_tasks": len(want - have)}


def summarize(directory: str | os.PathLike[str], *, write: bool = True) -> dict[str, Any]:
    """Statistics per planner from ``directory/results.jsonl`` alone; ``summary.json``.

    Success is the paper's: the returned path is verified collision-free (``verified``) and
    runs from the start to the goal (``endpoints_ok``).
    Only unique records count (the first of each ``(id, planner)``) and, with a
    ``run.json``, only the ids below its ``n``. The deviation ratios are ``msd`` over
    ``lattice``'s ``msd`` per scenario whose global path collides and where both are
    verified (``None`` without ``lattice`` in the run; see ``docs/benchmark.md``).

    Parameters
    ----------
    directory : path
        A benchmark folder.
    write : bool
        Write ``directory/summary.json`` (atomically).

    Returns
    -------
    dict
        ``{"planners": {name: {"n", "success_rate", "feasible_success_rate", "false_safe",
        "median_time_s", "p99_time_s", "median_deviation", "median_deviation_ratio",
        "p90_deviation_ratio", "n_deviation_ratio", "median_max_curvature",
        "p95_max_curvature", "errors", ...}}, "n_scenarios", "feasible", "path_collides",
        "records", "seeds", "deviation_reference", "tasks", "missing_tasks"}`` (rates are
        ``None`` over no scenario; ``missing_tasks`` > 0: an interrupted run, resume it).
    """
    d = Path(directory)
    summary = _summary(*_records_in_run(d))
    if write:
        write_json(d / SUMMARY, summary)
    return summary


def _summary(records: list[dict[str, Any]], run: dict[str, Any] | None) -> dict[str, Any]:
    """:func:`summarize` of the records and ``run.json`` of :func:`_records_in_run`."""
    by_planner: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        by_planner.setdefault(str(r.get("planner")), []).append(r)
    order = {name: k for k, name in enumerate(PLANNERS)}  # registry order, then by name
    names = sorted(by_planner, key=lambda p: (order.get(p, len(order)), p))
    scen = _scenarios(records)
    reference = ({int(r["id"]): r for r in by_planner[REFERENCE]}
                 if REFERENCE in by_planner else None)
    summary = {
        "planners": {p: _planner_stats(by_planner[p], reference) for p in names},
        "n_scenarios": len({int(r["id"]) for r in records}),
        "feasible": sum(bool(s.get("feasible")) for s in scen.values()),
        "path_collides": sum(bool(s.get("path_collides")) for s in scen.values()),
        "records": len(records),
        "seeds": sorted({int(r["seed"]) for r in records}),
        "deviation_reference": REFERENCE if reference is not None else None,
        **_completeness(run, records),
    }
    return summary


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{1e3 * x:.1f}"


def _num(x: float | None, fmt: str = ".3g") -> str:
    return "-" if x is None else format(x, fmt)


def summary_table(summary: dict[str, Any]) -> str:
    """The per-planner table of a summary, as Markdown."""
    cols = ("planner", "n", "success", "feasible", "global path collides", "false safe",
            "errors", "left grid", "median dP [m²]", "median MSE [m²]", "median length ratio",
            "msd / lattice median", "msd / lattice p90", "max curvature median [1/m]",
            "max curvature p95 [1/m]", "median time [ms]", "p99 time [ms]")
    head = "| " + " | ".join(cols) + " |\n" + "|---" * len(cols) + "|\n"
    rows = []
    for name, s in summary["planners"].items():
        cells = (
            name, str(s["n"]), _pct(s["success_rate"]), _pct(s["feasible_success_rate"]),
            _pct(s["colliding_success_rate"]), str(s["false_safe"]), str(s["errors"]),
            str(s["left_grid"]), _num(s["median_deviation"]), _num(s["median_mse_cross_track"]),
            _num(s["median_length_ratio"], ".4f"),
            _num(s.get("median_deviation_ratio")), _num(s.get("p90_deviation_ratio")),
            _num(s.get("median_max_curvature")), _num(s.get("p95_max_curvature")),
            _ms(s["median_time_s"]), _ms(s["p99_time_s"]),
        )
        rows.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(rows) + "\n"


def _ratio_note(summary: dict[str, Any]) -> str:
    """The sentence under the table that says what the deviation ratios are over."""
    if summary.get("deviation_reference") is None:
        return (f"*msd / lattice*: not computed, `{REFERENCE}` is not among this run's "
                f"planners (add it with `--planners ...,{REFERENCE}`).")
    counts = ", ".join(f"{p} {s['n_deviation_ratio']}" for p, s in summary["planners"].items())
    zero = sum(s["n_deviation_ratio_zero_reference"] for s in summary["planners"].values())
    return ("*msd / lattice*: per scenario whose global path collides and where both this "
            f"planner's and `{REFERENCE}`'s paths succeed, the mean squared deviation "
            f"(`msd`, sampling-independent) of this planner over `{REFERENCE}`'s; scenarios: "
            f"{counts}" + (f" ({zero} left out: `{REFERENCE}` msd 0)" if zero else "")
            + ". *max curvature*: over the planner's error-free records, the largest "
            "turning angle / mean adjacent segment length of the returned polyline.")


def _figure(size: tuple[float, float]) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Any, target: Path) -> Path:
    def write(p: Path) -> None:
        fig.savefig(p, format="png", dpi=100, bbox_inches="tight")

    return atomic_write(target, write)


def _bins(values: FloatArray, k: int) -> FloatArray:
    edges = np.unique(np.quantile(values, np.linspace(0.0, 1.0, k + 1)))
    if len(edges) < 2:
        edges = np.array([values.min(), values.min() + 1.0])
    return np.asarray(edges, dtype=np.float64)


def _plot_difficulty(records: list[dict[str, Any]], planners: list[str], target: Path) -> Path:
    fig = _figure((11.0, 4.2))
    axes = fig.subplots(1, 2)
    for ax, key, label in ((axes[0], "n_objects", "objects in the scenario"),
                           (axes[1], "collision_fraction", "share of the global path in collision")):
        vals = np.array([float(r[key]) for r in records if r.get(key) is not None])
        if len(vals) == 0:
            continue
        edges = _bins(vals, 6)
        for p in planners:
            rs = [r for r in records if r["planner"] == p and r.get(key) is not None]
            x = np.array([float(r[key]) for r in rs])
            ok = np.array([_success(r) for r in rs])
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
            centres, rates = [], []
            for b in range(len(edges) - 1):
                sel = idx == b
                if sel.any():
                    centres.append(0.5 * (edges[b] + edges[b + 1]))
                    rates.append(100.0 * ok[sel].mean())
            ax.plot(centres, rates, "o-", label=p)
        ax.set_xlabel(label + " (quantile bins)")
        ax.set_ylabel("success (verified, start to goal) [%]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Success by difficulty")
    return _save(fig, target)


def _plot_ecdf(records: list[dict[str, Any]], planners: list[str], key: str, xlabel: str,
               target: Path, linthresh: float) -> Path:
    fig = _figure((7.0, 4.5))
    ax: Axes = fig.subplots()
    for p in planners:
        v = np.sort([float(r[key]) for r in records if r["planner"] == p and r.get(key) is not None])
        if len(v):
            ax.step(v, np.arange(1, len(v) + 1) / len(v), where="post", label=p)
    ax.set_xscale("symlog", linthresh=linthresh)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of scenarios")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, target)


def _worst(records: list[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """The ``k`` worst records: errors, then unverified by clearance, then by deviation."""

    def key(r: dict[str, Any]) -> tuple[int, float]:
        if r.get("error") is not None:
            return (0, 0.0)
        if not _success(r):
            return (1, float(r.get("clearance_exact") or 0.0))
        return (2, -float(r.get("mse_cross_track") or 0.0))

    return sorted(records, key=lambda r: (*key(r), int(r["id"])))[:k]


def _plot_gallery(worst: list[dict[str, Any]], config: ScenarioConfig, target: Path) -> Path:
    from ..viz.plots import plot_result

    cols = min(3, len(worst))
    rows = math.ceil(len(worst) / cols)
    fig = _figure((5.0 * cols, 5.0 * rows))
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax, r in zip(axes, worst, strict=False):
        s = scenario(int(r["id"]), int(r["seed"]), config)
        head = f"#{s.id}: {r['status']}, verified={r['verified']}"
        try:
            res = plan(s.global_path, s.grid, rvp_params(s))
            plot_result(res, s.grid, s.global_path, ax=ax,
                        title=f"{head}\nclearance {res.min_clearance:.3f} m "
                              f"(d_c {s.safety_margin:g}), dP {res.deviation:.3g} m²")
        except Exception as exc:
            ax.set_title(f"{head}\n{type(exc).__name__}: {exc}", fontsize=9)
    for ax in axes[len(worst):]:
        ax.set_axis_off()
    fig.suptitle("rvp: the worst cases (rerun from the scenario seed)")
    return _save(fig, target)


def write_report(directory: str | os.PathLike[str], *, plots: bool = True) -> Path:
    """``report.md`` and its plots from ``results.jsonl`` (and ``run.json`` for the gallery).

    Plots: ``success_by_difficulty.png``, ``deviation.png`` and ``time.png`` (distributions
    per planner), ``worst_rvp.png`` (at most 6 worst cases of ``rvp``, each rerun from its
    scenario seed). Every file is written atomically. Returns the path of ``report.md``.
    An interrupt (Ctrl-C) while the plots are drawn still writes ``report.md``, without the
    plots not drawn yet, and is raised again; ``plots=False`` writes only ``report.md``.
    """
    d = Path(directory)
    records, run = _records_in_run(d)
    return _report(d, records, run, _summary(records, run), plots)


def summarize_and_report(directory: str | os.PathLike[str], *, report: bool = True
                         ) -> dict[str, Any]:
    """:func:`summarize` (``summary.json`` written) and, with ``report``, :func:`write_report`,
    from one reading of ``results.jsonl``; the summary."""
    d = Path(directory)
    records, run = _records_in_run(d)
    summary = _summary(records, run)
    write_json(d / SUMMARY, summary)
    if report:
        _report(d, records, run, summary, True)
    return summary


def _report(d: Path, records: list[dict[str, Any]], run: dict[str, Any] | None,
            summary: dict[str, Any], plots: bool) -> Path:
    """:func:`write_report` of the records, ``run.json`` and summary of ``d``."""
    planners = list(summary["planners"])
    rvp_recs = [r for r in records if r["planner"] == "rvp"]
    todo: list[tuple[str, Callable[[], Path]]] = [
        ("Success by difficulty",
         lambda: _plot_difficulty(records, planners, d / "success_by_difficulty.png")),
        ("Mean squared cross-track error (distribution)",
         lambda: _plot_ecdf(records, planners, "mse_cross_track",
                            "mean squared cross-track error [m²]", d / "deviation.png", 1e-4)),
        ("Planning time (distribution)",
         lambda: _plot_ecdf(records, planners, "time_s", "planning time [s]", d / "time.png",
                            1e-3)),
    ]
    if rvp_recs and run is not None:
        cfg = ScenarioConfig.from_dict(run["config"])
        todo.append(("rvp: worst cases",
                     lambda: _plot_gallery(_worst(rvp_recs, 6), cfg, d / "worst_rvp.png")))
    drawn: list[tuple[str, Path]] = []
    interrupted: KeyboardInterrupt | None = None
    for title, draw in todo if plots else []:
        try:
            drawn.append((title, draw()))
        except KeyboardInterrupt as exc:
            interrupted = exc
            break
    path = _write_report_text(d, summary, run, drawn)
    if interrupted is not None:
        raise interrupted
    return path


def _incomplete_note(summary: dict[str, Any]) -> list[str]:
    """The warning lines of a report of a run with tasks still to compute (none otherwise)."""
    missing, tasks = summary.get("missing_tasks"), summary.get("tasks")
    if not missing:
        return []
    return [f"**This run is incomplete: {tasks - missing} of {tasks} tasks recorded** "
            "(interrupted, or ended by an error); the planners' figures may be over different "
            "scenarios. Run the same `rvp bench` command again to finish it.", ""]


def _write_report_text(d: Path, summary: dict[str, Any], run: dict[str, Any] | None,
                       plots: list[tuple[str, Path]]) -> Path:
    """``report.md`` itself, linking the ``plots`` drawn."""
    lines = [
        "# RVP benchmark report",
        "",
        f"{summary['records']} records, {summary['n_scenarios']} scenarios "
        f"(seed {', '.join(map(str, summary['seeds']))}), {summary['feasible']} certified "
        f"feasible, {summary['path_collides']} whose global path collides.",
        "",
        "Success = the returned path is verified collision-free by the benchmark's own exact "
        "check (the paper's !delta_c) and runs from the start to the goal. *feasible*: over "
        "the certified-feasible scenarios; "
        "*global path collides*: over the scenarios where the input path is in collision. "
        "*left grid*: paths that leave the sensed grid (nothing is known there, so the check "
        "sees no obstacle). dP sums over the returned points and so depends on how densely a "
        "planner samples its path; the MSE (mean over the path densified to res/10) does not. "
        f"The paper reports {100 * PAPER_SUCCESS:.1f} % for RVP over 10,000 scenarios.",
        "",
        *_incomplete_note(summary),
        summary_table(summary),
        "",
        _ratio_note(summary),
    ]
    if run is not None:
        lines += ["", "Scenario configuration: `" + json.dumps(run["config"], sort_keys=True)
                  + "`", ""]
    for title, p in plots:
        lines += [f"## {title}", "", f"![{title}]({p.name})", ""]
    text = "\n".join(lines)

    def write(p: Path) -> None:
        p.write_text(text, encoding="utf-8")

    return atomic_write(d / REPORT, write)


