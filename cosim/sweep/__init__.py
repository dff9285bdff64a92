"""Parameter sweeps: many runs of one system (an SSP, or an application's loop built from a folder of FMUs,
:class:`FolderSystem`), serial or on Dask distributed.

:mod:`~cosim.sweep.spec` (what to run, run ids, the metrics plug-in interface), :mod:`~cosim.sweep.journal`
(the results file), :mod:`~cosim.sweep.worker` (one run in a worker process, the instance pool),
:mod:`~cosim.sweep.runner` (resume, serial or Dask execution). What is measured per run comes from a metrics
plug-in the caller passes; the paper loop's (errors, forces, driver weight, its table and figure) is
:data:`fdsc_apps.paper.SWEEP_METRICS`, and :func:`fdsc_apps.paper.run_paper_sweep` is the runner with the
paper's metrics and loop. The command ``fdsc sweep`` is in :mod:`fdsc.cli`.
"""

from ..errors import SweepError
from .journal import HEAD_COLUMNS, TAIL_COLUMNS, read_table, table_columns
from .runner import DEFAULT_OUTPUT, QUIET_CLUSTER, default_workers, local_cluster, run_sweep
from .spec import Sweep, SweepMetrics, prepare_runs, run_id
from .worker import (
    FolderSystem,
    SystemSource,
    execute_run,
    release_simulations,
    reset_worker_state,
    resolve_source,
    worker_state,
)

__all__ = [
    "DEFAULT_OUTPUT",
    "FolderSystem",
    "HEAD_COLUMNS",
    "QUIET_CLUSTER",
    "TAIL_COLUMNS",
    "Sweep",
    "SweepError",
    "SweepMetrics",
    "SystemSource",
    "default_workers",
    "execute_run",
    "local_cluster",
    "prepare_runs",
    "read_table",
    "release_simulations",
    "reset_worker_state",
    "resolve_source",
    "run_id",
    "run_sweep",
    "table_columns",
    "worker_state",
]
