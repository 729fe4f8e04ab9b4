"""What the paper's loop run to its end after a rescue costs, and what it changes.

    python tools/continuation_cost.py [--n 100] [--seed 2026] [--kinds tree,bush]

When Algorithm 2 stalls, ``rvp.plan`` hands over to the rescue early; if the rescued path is
returned, it also runs the paper's loop on to its end (``planner._paper_alone``: what
``rescue=False`` returns) and keeps that path if it is safe with less deviation. On the
bench's scenarios ``0 .. n - 1`` whose global path collides, this tool plans with the
defaults and reports the CPU time (``process_time``) of the plans and of that continuation,
how many plans ran it, how many of those it made safe, and how many answers it changed.
CPU shares are ratios measured in the same run; plans are deterministic.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

import rvp_pymunk as rvp
from rvp_pymunk.bench import dataset
from rvp_pymunk.core import planner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--kinds", default=None, help="obstacle kinds, e.g. tree,bush")
    a = ap.parse_args()
    cfg = dataset.ScenarioConfig() if a.kinds is None else dataset.ScenarioConfig(kinds=a.kinds)
    seen: dict[str, Any] = {}
    original = planner._paper_alone

    def timed(*args: Any, **kw: Any) -> Any:
        t = time.process_time()
        r = original(*args, **kw)
        seen["cpu"], seen["safe"] = time.process_time() - t, bool(r is not None and r.safe)
        return r

    planner._paper_alone = timed
    plans, cont, ran, safe, changed = [], 0.0, 0, 0, 0
    try:
        for i in range(a.n):
            sc = dataset.scenario(i, a.seed, cfg)
            if not sc.path_collides:
                continue
            seen.clear()
            t = time.process_time()
            r = rvp.plan(sc.global_path, sc.grid,
                         rvp.Params(safety_margin=sc.safety_margin, seed=sc.seed))
            plans.append(time.process_time() - t)
            if seen:
                ran += 1
                cont += seen["cpu"]
                safe += seen["safe"]
                changed += not r.rescued
    finally:
        planner._paper_alone = original
    total = float(np.sum(plans))
    print(f"{len(plans)} plans whose global path collides: CPU {total:.2f} s, median "
          f"{1e3 * np.median(plans):.1f} ms, p99 {1e3 * np.percentile(plans, 99):.1f} ms")
    print(f"continuation ran in {ran}, safe in {safe}, changed the answer in {changed}; "
          f"its share of the CPU time: {cont / max(total, 1e-12):.1%}")


if __name__ == "__main__":
    main()
