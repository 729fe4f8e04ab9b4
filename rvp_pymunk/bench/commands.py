"""The benchmark as commands: ``rvp dataset`` and ``rvp bench``.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._shared.files import check_outputs
from .._shared.progress import Progress
from .._shared.validate import integer, integer_option, number_option
from .._shared.validate import seed as valid_seed
from ..errors import InputError
from .dataset import Scenario, ScenarioConfig, save, scenario
from .planners import PLANNERS
from .records import REPORT, RUN_FILES, SUMMARY, config_diff
from .report import summarize_and_report, summary_table
from .runner import run_bench
from .scenario import ALL_KINDS, MAX_SCENARIOS
from .scenario_files import held

__all__ = ["register"]


def _config(args: argparse.Namespace) -> ScenarioConfig:
    kw: dict[str, Any] = {}
    if args.resolution is not None:
        kw["resolution"] = args.resolution
    if args.map_size is not None:
        kw["map_size"] = tuple(args.map_size)
    if args.clutter is not None:
        kw["clutter"] = tuple(args.clutter)
    if args.curvature is not None:
        kw["curvature"] = tuple(args.curvature)
    if args.kinds is not None:
        kw["kinds"] = args.kinds
    return ScenarioConfig(**kw)


def _cmd_dataset(args: argparse.Namespace) -> int:
    integer(args.n, "--n", low=1, high=MAX_SCENARIOS)
    valid_seed(args.seed, "--seed")
    cfg = _config(args)  # all validated before save() creates the folder
    out = Path(args.out)
    check_outputs(out, ("index.json",))  # written last: a folder there fails now
    _check_dataset_folder(out, args.seed, cfg)
    prog = Progress(args.n, "dataset")
    stats = {"feasible": 0, "collides": 0}

    def scenarios() -> Iterator[Scenario]:
        for i in range(args.n):
            s = scenario(i, args.seed, cfg)
            stats["feasible"] += s.feasible
            stats["collides"] += s.path_collides
            prog.update(i + 1)
            yield s

    index = save(scenarios(), out)
    prog.close()
    total = len(list(out.glob("scenario_*.npz")))  # all of this seed and configuration
    held_note = f" (the folder holds {total})" if total > args.n else ""
    print(f"{args.n} scenarios (seed {args.seed}) -> {index.parent}{held_note}: "
          f"feasible {100 * stats['feasible'] / args.n:.1f} %, "
          f"global path collides {100 * stats['collides'] / args.n:.1f} %")
    return 0


def _check_dataset_folder(out: Path, seed: int, cfg: ScenarioConfig) -> None:
    """Refuse a folder that holds scenarios of another seed or configuration, as
    ``rvp bench`` refuses to resume one (scenario ``i`` depends only on ``(seed, i,
    config)``, so the same seed and configuration may add or rewrite ids; anything else
    would mix two benchmarks in one folder)."""
    have = held(out)
    want = cfg.to_dict()
    for old_seed, old_cfg in sorted(have):
        if old_seed != seed:
            raise InputError(f"{out}: this folder holds scenarios of seed {old_seed}, not "
                             f"{seed}; use another --out")
        if json.loads(old_cfg) != want:
            raise InputError(f"{out}: this folder holds scenarios of another configuration "
                             f"(differs in {config_diff(json.loads(old_cfg), want)}); "
                             "use another --out")


_RUN_OPTIONS = {"--n": "n", "--seed": "seed", "--planners": "planners", "--workers": "workers",
                "--dask": "dask", "--restart": "restart", "--resolution": "resolution",
                "--map-size": "map_size", "--clutter": "clutter", "--curvature": "curvature",
                "--kinds": "kinds"}
"""The options of a run (flag: attribute), which ``--report-only`` does not take."""


def _cmd_bench(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if args.report_only:
        given = [flag for flag, value in _RUN_OPTIONS.items()  # (0 == False: not `in`)
                 if getattr(args, value) is not None and getattr(args, value) is not False]
        if given:
            raise InputError(f"--report-only takes only --out (it summarises the run as the "
                             f"folder's run.json says), not {', '.join(given)}")
        summary = summarize_and_report(out)
        print(summary_table(summary), end="")
        if summary["missing_tasks"]:
            print(f"incomplete: {summary['missing_tasks']} of {summary['tasks']} tasks not "
                  "recorded yet (rerun the bench command to finish)")
        print(f"-> {out / SUMMARY}, {out / REPORT}")
        return 0
    if args.n is None or args.seed is None:
        raise InputError("--n and --seed are required (unless --report-only)")
    integer(args.n, "--n", low=1, high=MAX_SCENARIOS)
    if args.dask is not None and args.workers is not None:
        raise InputError("--workers and --dask exclude each other")
    # a folder where an output file goes fails now, not after every task has run
    check_outputs(out, (".lock",) if args.restart else (".lock", *RUN_FILES))
    t0 = time.perf_counter()
    summary = run_bench(out, n=args.n, seed=args.seed, planners=args.planners,
                        config=_config(args), dask=args.dask, restart=args.restart,
                        workers=1 if args.workers is None else args.workers)
    wall = time.perf_counter() - t0
    print(summary_table(summary), end="")
    print(f"{summary['records']} records, {summary['n_scenarios']} scenarios "
          f"({summary['feasible']} feasible) in {wall:.1f} s -> {out / SUMMARY}, {out / REPORT}")
    return 0


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--resolution", type=number_option, default=None, metavar="R",
                   help="grid cell size [m] (default 0.2)")
    p.add_argument("--map-size", type=number_option, nargs=2, default=None, metavar=("W", "H"),
                   help="map width and height [m] (default 20 20)")
    p.add_argument("--clutter", type=integer_option, nargs=2, default=None, metavar=("LO", "HI"),
                   help="number of objects, a range (default 5 25)")
    p.add_argument("--curvature", type=number_option, nargs=2, default=None, metavar=("LO", "HI"),
                   help="curvature level of the global path, within [0, 1] (default 0 1)")
    p.add_argument("--kinds", default=None, metavar="K1,K2",
                   help=f"obstacle kinds drawn, comma-separated, of {','.join(ALL_KINDS)} "
                        "(default all; tree,bush is the paper-like family)")


def register(sub: Any) -> None:
    """Add the ``dataset`` and ``bench`` commands to the ``rvp`` subparsers ``sub``."""
    d = sub.add_parser(
        "dataset", help="write seeded benchmark scenarios (.npz) to a folder",
        epilog="A folder that already holds scenarios must hold them of the same --seed and "
               "generator knobs (else exit 2, nothing written): ids 0 .. N-1 are rewritten "
               "(with the same bits) and the others kept. For another seed or configuration "
               "use another --out.")
    d.add_argument("--n", type=integer_option, required=True, help="number of scenarios")
    d.add_argument("--seed", type=integer_option, required=True,
                   help="benchmark seed, an integer in [0, 2**63 - 1]")
    d.add_argument("--out", required=True, help="output folder")
    _add_config_args(d)
    d.set_defaults(func=_cmd_dataset)

    b = sub.add_parser(
        "bench", help="run the planners on seeded scenarios (resumable)",
        epilog="A folder that holds a run is resumed: --seed, the generator knobs, --kinds "
               "and the package version must be the same (else exit 2), planners may be "
               "added, --n may grow or shrink (a smaller --n summarises ids < N only and "
               "keeps the other records). To start over with other arguments use --restart "
               "(the old files move to "
               "DIR/previous-K/) or another --out. summary.json and report.md are rewritten "
               "whenever a run ends, also by an error or Ctrl-C. Exit codes: 0 done, 2 bad "
               "input, 130 Ctrl-C.")
    b.add_argument("--n", type=integer_option, default=None,
                   help="number of scenarios; on a resumed folder it may grow, or shrink "
                        "(records of ids >= N are kept but left out of the summary)")
    b.add_argument("--seed", type=integer_option, default=None,
                   help="benchmark seed, an integer in [0, 2**63 - 1]")
    b.add_argument("--planners", default=None,
                   help=f"comma-separated planners (default all: {','.join(PLANNERS)})")
    b.add_argument("--workers", type=integer_option, default=None,
                   help="local worker processes (default 1, at most 4 per core)")
    b.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run on a Dask scheduler, e.g. tcp://host:8786")
    b.add_argument("--out", required=True, help="output folder (resumed if it holds a run)")
    b.add_argument("--report-only", action="store_true",
                   help="only recompute summary.json and report.md from results.jsonl "
                        "(with --out alone)")
    b.add_argument("--restart", action="store_true",
                   help="start the folder afresh: its previous run files (run.json, "
                        "results.jsonl, summary, report) move to DIR/previous-K/, nothing is "
                        "deleted; then any --n, --seed, --planners and generator knobs go")
    _add_config_args(b)
    b.set_defaults(func=_cmd_bench)

