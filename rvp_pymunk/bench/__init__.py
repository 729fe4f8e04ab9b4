"""The paper's benchmark: seeded scenarios (``dataset``), the planners compared with RVP
(``baselines`` and ``planners``), the resumable runner on local processes or Dask
(``runner``, writing the files of ``records``), its independent collision check (``verify``),
the summary and report (``report``) and the ``rvp dataset`` / ``rvp bench`` commands
(``commands``).

The runner's public names are re-exported here, so ``from rvp_pymunk.bench import
run_bench`` works as before the package had subpackages.
"""

from .commands import register
from .planners import PLANNERS, PlanLike, rvp_params
from .records import RECORD_FIELDS, load_records
from .report import summarize, summary_table, write_report
from .runner import run_bench, run_task
from .verify import verify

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
