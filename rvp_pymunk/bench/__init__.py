"""The paper's benchmark: seeded scenarios (``dataset``), the planners compared with RVP
(``baselines``), the resumable runner on local processes or Dask (``runner``) and its report.

The runner's public names are re-exported here, so ``from rvp_pymunk.bench import
run_bench`` works as before the package had subpackages.
"""

from .runner import (
    PLANNERS,
    RECORD_FIELDS,
    PlanLike,
    load_records,
    register,
    run_bench,
    run_task,
    rvp_params,
    summarize,
    summary_table,
    verify,
    write_report,
)

__all__ = [
    "PLANNERS",
    "RECORD_FIELDS",
    "PlanLike",
    "load_records",
    "register",
    "run_bench",
    "run_task",
    "rvp_params",
    "summarize",
    "summary_table",
    "verify",
    "write_report",
]
