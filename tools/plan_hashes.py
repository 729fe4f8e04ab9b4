"""Fingerprint the planners' output, to prove a refactoring changed no plan.

Runs every planner of ``rvp bench`` on the first ``--n`` scenarios of ``--seed`` (and the
callback injection, ``reshape`` and the replanner on a few), hashes the bytes of each returned
path with its status, iterations and steps, and writes one JSON object ``{key: sha256}``.
Run it before and after a change and compare the two files::

    python tools/plan_hashes.py --n 300 --out before.json
    ... change ...
    python tools/plan_hashes.py --n 300 --out after.json --compare before.json

Exit status 1 when ``--compare`` finds a difference.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np


def _digest(path: object, *extra: object) -> str:
    h = hashlib.sha256(np.ascontiguousarray(np.asarray(path, dtype=np.float64)).tobytes())
    h.update(repr(extra).encode())
    return h.hexdigest()


def _status(res: object) -> str:
    s = getattr(res, "status", None)
    return str(getattr(s, "value", s))


def differences(ref: dict[str, str], out: dict[str, str]) -> list[str]:
    """The keys whose hash differs, or that only one of the two files has (a run with
    another ``--n`` or ``--others`` differs in those), sorted.

    >>> differences({"a": "1", "b": "2"}, {"a": "1", "b": "3", "c": "4"})
    ['b', 'c']
    """
    return sorted(k for k in set(ref) | set(out) if ref.get(k) != out.get(k))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--others", type=int, default=40, help="scenarios for the slower planners")
    ap.add_argument("--out", required=True)
    ap.add_argument("--compare", default=None)
    a = ap.parse_args(argv)

    import rvp_pymunk as rvp
    from rvp_pymunk.bench import PLANNERS, rvp_params
    from rvp_pymunk.dataset import scenario
    from rvp_pymunk.replan import Replanner

    out: dict[str, str] = {}
    for i in range(a.n):
        s = scenario(i, a.seed)
        for name, fn in PLANNERS.items():
            if name != "rvp" and i >= a.others:
                continue
            r = fn(s)
            out[f"{name}/{i}"] = _digest(r.path, _status(r), r.iterations, r.steps)
        if i < a.others // 2:
            p = rvp_params(s)
            r = rvp.plan(s.global_path, s.grid, p, injection="callback")
            out[f"callback/{i}"] = _digest(r.path, _status(r), r.iterations, r.steps)
            r1 = rvp.reshape(s.global_path, s.grid, p)
            out[f"reshape/{i}"] = _digest(r1.path, _status(r1), r1.iterations, r1.steps)
            rp = Replanner(s.global_path, p, lookahead=8.0)
            paths = []
            for pose in s.global_path[:-2][:: max(1, len(s.global_path) // 4)]:
                rr = rp.update(pose, s.grid)
                paths.append(_digest(rr.path, _status(rr)))
            out[f"replan/{i}"] = _digest([], *paths)
    with open(a.out, "w") as f:
        json.dump(out, f, indent=0, sort_keys=True)
    print(f"{len(out)} hashes -> {a.out}")
    if a.compare:
        with open(a.compare) as f:
            ref = json.load(f)
        diff = differences(ref, out)
        only = [k for k in diff if (k in ref) != (k in out)]  # another --n or --others
        print(f"{len(diff)} differ of {len(set(ref) | set(out))} ({len(diff) - len(only)} "
              f"changed, {len(only)} in one file only)" + (f": {diff[:20]}" if diff else ""))
        return 1 if diff else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
