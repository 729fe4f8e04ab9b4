"""The command line of ``rvp replay`` (:func:`rvp_pymunk.online.replay.register` adds it).

It checks its options first, in their own spelling, and the output folder before anything is
read or planned; the library's errors that name a keyword (``scan_topic``) name the option
(``--scan-topic``) instead.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .._shared.files import check_outputs, is_within
from .._shared.validate import integer_option, number_option
from ..core.budget import check_steps
from ..errors import InputError
from .replay import (
    _check_bag_target,
    _check_int,
    _check_max_range,
    _check_pos,
    load_log,
    load_log_and_plans,
    replay,
    write_replay,
)

__all__ = ["add_command"]


# -- command line -------------------------------------------------------------------------
def _bar(total: int, label: str) -> tuple[Callable[[int, int], None], Callable[[], None]]:
    """A tqdm bar on stderr (hidden when stderr is not a terminal)."""
    from tqdm import tqdm

    bar = tqdm(total=total, desc=label, file=sys.stderr, unit="scan", disable=None, leave=False)

    def update(done: int, _total: int) -> None:
        bar.update(done - bar.n)

    return update, bar.close


#: The keywords of the Python API that the command line spells as options.
_OPTIONS = {"scan_topic": "--scan-topic", "odom_topic": "--odom-topic",
            "laser_frame": "--laser-frame", "base_to_laser": "--base-to-laser",
            "max_range": "--max-range", "time_budget": "--time-budget",
            "step_budget": "--step-budget", "plan_topic": "--plan-topic",
            "path_topic": "--plan-topic"}
_OPTION_WORD = re.compile(r"(?<![\w/.\\-])(" + "|".join(_OPTIONS) + r")(?![\w/.\\-])")
#: Keywords that are also plain words ("the margin"): spelled as options only where a message
#: names them as its subject (``margin: ...``).
_SUBJECTS = ("margin", "resolution", "lookahead", "accumulate", "every")
_SUBJECT_WORD = re.compile(r"(?<![\w/.\\-])(" + "|".join(_SUBJECTS) + r")(?=: )")


def _option_terms(message: str) -> str:
    """``message`` with the API keywords it names spelled as the options of ``rvp replay``
    (a file name that contains one is left alone).

    >>> _option_terms("/b/scan_topic.bag: 2 topics, choose one with scan_topic: /a, /b")
    '/b/scan_topic.bag: 2 topics, choose one with --scan-topic: /a, /b'
    >>> _option_terms("margin: 1000 m makes the force reach far; lower the margin")
    '--margin: 1000 m makes the force reach far; lower the margin'
    """
    message = _SUBJECT_WORD.sub(lambda m: "--" + m.group(1), message)
    return _OPTION_WORD.sub(lambda m: _OPTIONS[m.group(1)], message)


def _base_to_laser(text: str | None) -> tuple[float, float, float] | None:
    """``--base-to-laser X,Y,YAW`` as three finite floats."""
    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise InputError(f"--base-to-laser: expected X,Y,YAW (metres, metres, radians), got {text!r}")
    return (vals[0], vals[1], vals[2])


def _check_out(out: Path, log: str, *, frames: bool = False, bag: bool = False) -> None:
    """That the folder ``out`` is, or can be made, a writable folder, and that no output path
    in it is taken by something the replay would not replace (nothing is created), and that
    it is not inside the bag folder replayed; with
    ``bag``, that an existing ``out/replay_bag`` is a bag the run may replace, not ``log``."""
    if Path(log).is_dir() and is_within(out, Path(log)):
        raise InputError(f"--out {out}: inside the bag folder replayed ({log}); the outputs "
                         "would become part of the bag: write them elsewhere")
    names = ["replay.jsonl", "summary.json", "replay.png"]
    names += ["frames/", "replay.gif"] if frames else []
    check_outputs(out, names + (["replay_bag/"] if bag else []))
    if bag:
        _check_bag_target(out / "replay_bag", log, writer="--bag", out="--out")


def _cmd_replay(args: argparse.Namespace) -> int:
    try:
        return _run_replay(args)
    except InputError as exc:  # the library's messages name its keywords: name the options
        raise InputError(_option_terms(str(exc))) from None


def _run_replay(args: argparse.Namespace) -> int:
    every = _check_int(args.every, "--every")
    _check_int(args.accumulate, "--accumulate")
    for name in ("lookahead", "margin", "resolution"):
        _check_pos(getattr(args, name), "--" + name)
    _check_max_range(args.max_range, "--max-range")
    if args.time_budget is not None:
        _check_pos(args.time_budget, "--time-budget")
    if args.step_budget is not None:
        check_steps(args.step_budget, "--step-budget")
    base_to_laser = _base_to_laser(args.base_to_laser)
    out = Path(args.out)
    _check_out(out, args.log, frames=bool(args.frames), bag=bool(args.bag))
    plans = None
    if args.plan_topic is None:
        lg = load_log(args.log, scan_topic=args.scan_topic, max_range=args.max_range,
                      odom_topic=args.odom_topic, laser_frame=args.laser_frame,
                      base_to_laser=base_to_laser)
    else:
        lg, plans = load_log_and_plans(args.log, args.plan_topic, scan_topic=args.scan_topic,
                                       odom_topic=args.odom_topic, laser_frame=args.laser_frame,
                                       base_to_laser=base_to_laser)
    update, close = _bar(len(range(0, len(lg.scans), every)), "replay")
    try:
        rep = replay(lg, every=every, lookahead=args.lookahead, margin=args.margin,
                     resolution=args.resolution, max_range=args.max_range,
                     accumulate=args.accumulate, progress=update,
                     time_budget=args.time_budget, step_budget=args.step_budget, plans=plans)
    finally:
        close()
    if args.plan_topic is not None:
        rep.summary["options"]["plan_topic"] = args.plan_topic
    fupdate, fclose = _bar(len(rep.records), "frames") if args.frames else (None, lambda: None)
    try:
        write_replay(rep, out, frames=args.frames, progress=fupdate, bag=args.bag)
    finally:
        fclose()
    s = rep.summary
    rate = s["success_rate"]
    med, p99 = s["median_time_s"], s["p99_time_s"]
    if s["skipped_messages"]:
        print(f"{s['log']}: messages not replayed (types not read, scans dropped): "
              + ", ".join(f"{k} {v}" for k, v in s["skipped_messages"].items()))
    echo = s["no_echo_suspect"]
    if echo is not None:
        at = (f"{echo['high']:.3f}" if echo["low"] == echo["high"]
              else f"{echo['low']:.3f}-{echo['high']:.3f}")
        print(f"{s['log']}: {echo['readings']} returns ({100 * echo['share']:.1f} %) at {at} m, "
              f"written again and again by many beams from everywhere, may be the laser's "
              f"no-echo value; they were planned against as returns (--max-range "
              f"{echo['max_range']:.2f} drops them)")
    if args.plan_topic is not None and any(s["skipped"].values()):
        print(f"{s['log']}: scans skipped: " + ", ".join(
            f"{k} {v}" for k, v in s["skipped"].items() if v))
    print(f"{s['log']}: {s['scans']} scans planned, {s['feasible']} feasible, success "
          f"{'-' if rate is None else f'{100 * rate:.1f} %'} over feasible, false safe "
          f"{s['false_safe']}, plan median {'-' if med is None else f'{med * 1e3:.1f}'} ms p99 "
          f"{'-' if p99 is None else f'{p99 * 1e3:.1f}'} ms -> {args.out}")
    return 0


def add_command(sub: Any) -> None:
    """Add ``rvp replay`` to an argparse subparsers object."""
    r = sub.add_parser("replay", help="replay a real laser log through the planner, scan by scan")
    r.add_argument("log", help="CARMEN log (.log, .log.gz) or ROS bag (folder, .bag, .mcap, .db3)")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--every", type=integer_option, default=1, help="plan at every K-th scan (default 1)")
    r.add_argument("--lookahead", type=number_option, default=8.0,
                   help="chord length along the recorded trajectory, or of the recorded plan "
                        "with --plan-topic [m] (default 8)")
    r.add_argument("--margin", type=number_option, default=0.3, help="safety margin [m] (default 0.3)")
    r.add_argument("--resolution", type=number_option, default=0.05, help="grid cell size [m] (default 0.05)")
    r.add_argument("--max-range", type=number_option, default=40.0,
                   help="ranges at or beyond are no return [m] (default 40)")
    r.add_argument("--accumulate", type=integer_option, default=1,
                   help="sense the union of the last N scans (default 1)")
    r.add_argument("--time-budget", type=number_option, default=None, metavar="S",
                   help="bound each plan's wall time [s]: the best path found by then is "
                        "returned, safe or not (default: none)")
    r.add_argument("--step-budget", type=integer_option, default=None, metavar="N",
                   help="bound each plan's work in integration steps, over all its passes: as "
                        "--time-budget, but the same paths on any machine (default: none)")
    r.add_argument("--frames", action="store_true", help="also write frames/ and replay.gif")
    r.add_argument("--bag", action="store_true",
                   help="also write replay_bag/: a ROS 2 bag of the scans, poses, stale plans "
                        "and local paths (RViz2, Foxglove)")
    r.add_argument("--scan-topic", default=None, metavar="TOPIC",
                   help="LaserScan topic of a ROS bag (bags only)")
    r.add_argument("--odom-topic", default=None, metavar="TOPIC",
                   help="take the poses from this nav_msgs/Odometry topic of a bag (bags only)")
    r.add_argument("--laser-frame", default=None, metavar="FRAME",
                   help="the laser's tf frame (default: the scans' frame_id; bags only)")
    r.add_argument("--base-to-laser", default=None, metavar="X,Y,YAW",
                   help="the laser's pose on the robot base [m, m, rad], when the poses are the "
                        "base's and tf does not give it (bags only)")
    r.add_argument("--plan-topic", default=None, metavar="TOPIC",
                   help="the stale plan of each scan is the last nav_msgs/Path of this topic "
                        "(stamped at or before the scan), --lookahead metres of it from the "
                        "pose, not the chord (bags only)")
    r.set_defaults(func=_cmd_replay)
