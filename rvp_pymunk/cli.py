"""The ``rvp`` command line.

Exit codes: 0 the path is safe (or the job succeeded), 1 the planner finished but the path
is unsafe, 2 bad input (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from ._shared.files import (
    FRAMES_OWN,
    check_out_name,
    check_outputs,
    left_from_before,
    staged_outputs,
    write_csv,
    write_json,
)
from ._shared.progress import Progress
from ._shared.validate import integer_option
from .core.metrics import max_curvature, path_length
from .core.planner import Result, Status, plan
from .errors import RVPError
from .io.scenes import Scene, load_scene

log = logging.getLogger("rvp_pymunk")


class _Fail(Exception):
    """A user's mistake: printed as one line, exit 2."""


def _result_json(scene: Scene, result: Result, seconds: float) -> dict[str, Any]:
    return {
        "scene": scene.name,
        "status": result.status.value,
        "safe": result.safe,
        "iterations": result.iterations,
        "steps": result.steps,
        "deviation": result.deviation,
        "min_clearance": result.min_clearance if np.isfinite(result.min_clearance) else None,
        "planning_time_s": seconds,
        "rescued": result.rescued,
        "path_points": len(result.path),
        "path_length": path_length(result.path),
        "global_path_length": path_length(scene.global_path),
        "max_curvature": max_curvature(result.path),
        "max_abs_curvature": float(np.abs(result.curvature).max()) if len(result.curvature) else 0.0,
        "params": result.params.as_dict(),
    }


RUN_OUTPUTS = ("path.csv", "plot.png", "result.json")
"""What ``rvp run`` writes into its output folder."""


def _static_only(scene: Scene, command: str) -> None:
    """Warn that ``command`` plans on the static map: the scene's movers are not in it."""
    if scene.moving:
        log.warning("%s: rvp %s plans against the static map only and ignores its %d moving "
                    "obstacle(s) ([[drive.moving]]); rvp drive runs them", scene.source,
                    command, len(scene.moving))


def _cmd_run(args: argparse.Namespace) -> int:
    scene = load_scene(args.scene)
    _static_only(scene, "run")
    out = Path(args.out)
    check_outputs(out, RUN_OUTPUTS, inputs=scene.inputs)  # before planning: costs nothing
    t0 = time.perf_counter()
    result = plan(scene.global_path, scene.grid, scene.params)
    seconds = time.perf_counter() - t0
    from .viz.plots import save_plot

    # all three outputs or none: a failure leaves the folder's older set as it was
    with staged_outputs(out) as stage:
        write_csv(stage / "path.csv", result.path)
        save_plot(result, scene.grid, scene.global_path, stage / "plot.png", name=scene.name)
        write_json(stage / "result.json", _result_json(scene, result, seconds))
    print(
        f"{scene.name}: {result.status.value}, {result.iterations} iterations, "
        f"{result.steps} steps, {seconds * 1e3:.0f} ms, min clearance "
        f"{result.min_clearance:.3f} m, deviation {result.deviation:.3f} m^2 -> {out}"
    )
    return _exit_code(result)


def _exit_code(result: Result) -> int:
    """0 when the status is ``safe`` (the path keeps the margin and any curvature limit),
    else 1: unsafe, or safe but over ``max_curvature`` (``curvature``), or cut short."""
    return 0 if result.status is Status.SAFE else 1


def _cmd_animate(args: argparse.Namespace) -> int:
    if args.every < 1:
        raise _Fail("--every: must be >= 1")
    if args.fps < 1:
        raise _Fail("--fps: must be >= 1")
    scene = load_scene(args.scene)
    _static_only(scene, "animate")
    from .viz.frames import _require_ffmpeg, animate

    if args.mp4:
        try:
            _require_ffmpeg()
        except RuntimeError as exc:
            raise _Fail(f"--mp4: {exc}") from None

    out = Path(args.out)
    check_outputs(out, ("frames/", "animation.gif", *(("animation.mp4",) if args.mp4 else ())),
                  inputs=scene.inputs)
    prog = Progress(scene.params.max_steps, "animate")
    with staged_outputs(out, own=FRAMES_OWN) as stage:
        result, frames, gif = animate(
            scene.global_path, scene.grid, scene.params, stage, every=args.every,
            fps=args.fps, progress=prog.update, mp4=args.mp4,
        )
    prog.close()
    print(f"{scene.name}: {result.status.value}, {len(frames)} frames -> {out / gif.name}")
    if not args.mp4 and left_from_before(out, ("animation.mp4",)):
        print(f"{out}: animation.mp4 is an earlier run's (this one wrote none)")
    return _exit_code(result)


def _cmd_figures(args: argparse.Namespace) -> int:
    from .viz.plots import FIGURES, make_figures

    check_outputs(Path(args.out), [name for name, _ in FIGURES])  # before drawing
    paths = make_figures(Path(args.out))
    for p in paths:
        print(p)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rvp",
        description="Reshaping Viscoelastic-String Path-Planner (RVP) on pymunk.",
    )
    p.add_argument("--version", action="version", version=f"rvp {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log what the planner does")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    r = sub.add_parser(
        "run", help="plan one scene; write result.json, path.csv, plot.png",
        description="Plan one scene; write result.json, path.csv and plot.png to the output "
                    "folder, all three or none.",
        epilog="exit codes: 0 status safe, 1 the planner finished but the path is unsafe, "
               "or safe but over the scene's max_curvature (status curvature), 2 bad input "
               "(one line on stderr)",
    )
    r.add_argument("scene", help="scene file (TOML)")
    r.add_argument("--out", default="out", help="output folder (default: out)")
    r.set_defaults(func=_cmd_run)

    a = sub.add_parser("animate", help="headless frame dump of the string while it reshapes")
    a.add_argument("scene", help="scene file (TOML)")
    a.add_argument("--out", required=True, help="output folder")
    a.add_argument("--every", type=integer_option, default=5, help="keep every K-th step (default 5)")
    a.add_argument("--fps", type=integer_option, default=20, help="GIF frame rate (default 20)")
    a.add_argument("--mp4", action="store_true",
                   help="also write animation.mp4 (pip install rvp-pymunk[video])")
    a.set_defaults(func=_cmd_animate)

    f = sub.add_parser("figures", help="regenerate the paper's figures")
    f.add_argument("--out", required=True, help="output folder")
    f.set_defaults(func=_cmd_figures)

    _extra_commands(sub)
    return p


def _extra_commands(sub: Any) -> None:
    """Commands of the other layers (``dataset``, ``bench``, ``drive``) register here. A
    module that fails to import is an error, not a command silently missing."""
    from .bench import commands
    from .io import rosbag_write
    from .online import drive, replay

    for m in (commands, drive, replay, rosbag_write):
        m.register(sub)


def _check_out(args: argparse.Namespace) -> None:
    """Refuse an empty output folder or file (``--out ""``, or the ``OUT`` a command names
    in ``out_option``) before any command does any work: it would be the current folder."""
    out = getattr(args, "out", None)
    if isinstance(out, str):
        check_out_name(out, getattr(args, "out_option", "--out"))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: ``rvp COMMAND ...``; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        _check_out(args)
        return int(args.func(args))
    except (RVPError, _Fail) as exc:
        print(f"rvp: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"rvp: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("rvp: error: out of memory (a grid or path too large for this machine)",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rvp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
