"""Running a sweep: settings, resume from the journal, serial or Dask distributed execution, the rows.

``serial=True`` runs in this process.  Otherwise the runs go to Dask distributed: an existing cluster
(``scheduler='tcp://host:port'``; the workers need fdsc installed and nothing else) or a ``LocalCluster``
started for the sweep with one single-threaded worker process per core (the FMUs run Python under the GIL,
so threads would not help).  On either, the system's files (the SSP, or the FMUs of a folder) are read
here once, scattered to every worker and cached there by their SHA-256 (:mod:`~cosim.sweep.transfer`): the
workers need no shared filesystem.  A worker that dies mid-sweep loses no finished run (each is on file as
it ends); the scheduler gives its runs to the other workers.  A failed run never stops the sweep; its row holds the
error.  Re-running a sweep into the same file skips every run id already there (failed ones too, unless
``retry_failed``); a file whose rows for the same ids were computed with another stop time, step, error
window or system is refused rather than mixed.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import OptionsError, SweepError
from ..master import RunOptions
from ..paths import SWEEP_OUTPUT
from ..results import format_cell
from .journal import append_rows, parse_cell, read_journal, table_columns, write_journal, write_parquet
from .spec import Sweep, SweepMetrics, prepare_runs
from .transfer import make_bundle
from .worker import (
    MAX_ERROR_TEXT,
    FolderSystem,
    SystemSource,
    effective_window_start,
    execute_run,
    pool_key,
    release_simulations,
    resolve_source,
)

log = logging.getLogger(__name__)

DEFAULT_OUTPUT = SWEEP_OUTPUT

Outcome = tuple[str, dict[str, Any], Mapping[str, Any]]
"""(run id, parameters, outcome of :func:`~cosim.sweep.worker.execute_run`) of a finished run."""
OnRows = Callable[[list[Outcome]], None]
"""Called with the runs that finished since the last call (one per call in a serial sweep)."""


@dataclass(frozen=True)
class Job:
    """What every run of one sweep shares: the system, the settings and the metrics plug-in."""

    source: SystemSource
    settings: dict[str, float]
    metrics: SweepMetrics


def run_sweep(
    runs: Sweep | Iterable[Mapping[str, Any]],
    ssp: Path | str | None = None,
    fmu_dir: Path | str | None = None,
    stop_time: float | None = 10.0,
    step: float | None = 1e-3,
    output: Path | str = DEFAULT_OUTPUT,
    scheduler: str | None = None,
    workers: int | None = None,
    serial: bool = False,
    retry_failed: bool = False,
    progress: bool | None = None,
    window_start: float = 2.0,
    parameter_set: str | None = None,
    metrics: SweepMetrics | None = None,
    default_ssp: Path | str | None = None,
    folder_system: FolderSystem | None = None,
) -> list[dict[str, Any]]:
    """Run every parameter set of ``runs`` and return one row per distinct run, in the sweep's order.

    ``runs``: a :class:`Sweep` or a list of {'instance.variable': value}.  System: ``ssp`` (with
    ``parameter_set``), else the ``folder_system`` of ``fmu_dir``, else ``default_ssp`` when it exists, else
    the ``folder_system``'s default folder (:func:`resolve_source`).
    ``stop_time``/``step`` None: the SSP's DefaultExperiment, else 10 s / 1 ms.  ``output``: the results CSV,
    appended to run by run; runs whose id it already holds are skipped (``retry_failed`` re-runs failed
    ones) and returned from the file with ``skipped=True``; a ``.parquet`` name writes the CSV beside it and a
    Parquet copy at the end (needs pyarrow).  ``serial`` runs here; otherwise on the cluster at ``scheduler``
    or on a LocalCluster of ``workers`` (default: one per core) single-threaded worker processes.
    ``metrics``: what each run records and computes (required; the paper's is
    :data:`fdsc_apps.paper.SWEEP_METRICS`, and :func:`fdsc_apps.paper.run_paper_sweep` passes it and the
    paper loop's system).
    """
    sweep = runs if isinstance(runs, Sweep) else Sweep.from_runs(runs)
    if not len(sweep):
        raise SweepError("the sweep has no runs")
    _check_execution(scheduler, workers, serial)
    output = Path(output)
    parquet = output if output.suffix.lower() == ".parquet" else None
    journal = output.with_suffix(".csv") if parquet is not None else output
    if parquet is not None:
        try:
            import pyarrow  # noqa: F401 - optional: fdsc does not depend on it
        except ImportError:
            raise SweepError(
                f"writing {output} needs pyarrow, which is not installed (fdsc does not depend "
                "on it); use a .csv output"
            ) from None
    if metrics is None:
        raise SweepError("run_sweep needs the metrics plug-in (metrics=...) that says what each run measures")
    source = resolve_source(ssp, fmu_dir, parameter_set, default_ssp, folder_system)
    system = source.load()
    experiment = system.metadata.get("default_experiment", {}) or {}
    stop = float(stop_time if stop_time is not None else experiment.get("stop", 10.0))
    dt = float(step if step is not None else experiment.get("step", 1e-3))
    try:
        RunOptions(stop_time=stop, step=dt)
    except OptionsError as exc:
        raise SweepError(str(exc)) from None
    if stop <= 0.0:
        raise SweepError(f"stop_time must be > 0 s, got {stop!r}")
    prepared = prepare_runs(sweep, system)
    del system
    job = Job(source, {"stop_time": stop, "step": dt, "window_start": float(window_start)}, metrics)
    window = _window(job)
    description = source.describe()

    # resume: what the file already holds
    header, existing, dirty = read_journal(journal)
    old_parameters = [c for c in header if "." in c]
    columns = table_columns(
        [*old_parameters, *sweep.parameter_names], [*metrics.parameter_columns, *metrics.columns]
    )
    ours = (format_cell(stop), format_cell(dt), format_cell(window), description)
    for rid, _, origin in prepared:
        old = existing.get(rid)
        if old is None:
            continue
        theirs = tuple(old.get(c, "") for c in ("stop_time_s", "step_s", "window_start_s", "system"))
        if theirs != ours:
            raise SweepError(
                f"{journal} already holds run {rid} ({origin}) computed with stop time "
                f"{theirs[0]} s, step {theirs[1]} s, error window from {theirs[2]} s, system "
                f"{theirs[3]}; this sweep uses {ours[0]} s, {ours[1]} s, {ours[2]} s, "
                f"{ours[3]}: choose another output or delete the file"
            )
    if not header or dirty or header != columns:
        write_journal(journal, columns, existing.values())

    table: dict[str, dict[str, Any]] = {}
    todo: list[tuple[str, dict[str, Any]]] = []
    for rid, parameters, _ in prepared:
        old = existing.get(rid)
        if old is not None and (old["status"] == "ok" or not retry_failed):
            row = {k: parse_cell(k, v) for k, v in old.items()}
            row.update(parameters)
            row["skipped"] = True
            table[rid] = row
        else:
            todo.append((rid, parameters))

    def finished(batch: list[Outcome]) -> None:
        made = [
            {
                "run_id": rid,
                **parameters,
                **metrics.derive(parameters),
                **{m: None for m in metrics.columns},
                "stop_time_s": stop,
                "step_s": dt,
                "window_start_s": window,
                "system": description,
                "failed_at_s": None,
                "error": None,
                **outcome,
            }
            for rid, parameters, outcome in batch
        ]
        append_rows(journal, columns, made)
        for row in made:
            row["skipped"] = False
            table[row["run_id"]] = row

    if todo:
        _execute(todo, job, serial, scheduler, workers, progress, finished)
    rows = [table[rid] for rid, _, _ in prepared if rid in table]
    if parquet is not None:
        _, everything, _ = read_journal(journal)
        write_parquet(parquet, columns, list(everything.values()))
    return rows


def _check_execution(scheduler: str | None, workers: int | None, serial: bool) -> None:
    if scheduler is not None and (serial or workers is not None):
        raise SweepError(
            "--scheduler uses the cluster's workers: it does not combine with --serial or --workers"
        )
    if serial and workers is not None:
        raise SweepError("--workers sizes the local cluster; --serial runs in this process: give one of them")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise SweepError(f"workers must be an integer >= 1, got {workers!r}")


def _window(job: Job) -> float:
    return effective_window_start(job.settings["window_start"], job.settings["stop_time"])


def _execute(
    todo: list[tuple[str, dict[str, Any]]],
    job: Job,
    serial: bool,
    scheduler: str | None,
    workers: int | None,
    progress: bool | None,
    finished: OnRows,
) -> None:
    """Run ``todo`` with a progress bar (on a terminal, or when ``progress``)."""
    from tqdm import tqdm  # optional at run time: the bar

    show = sys.stderr.isatty() if progress is None else bool(progress)
    bar = tqdm(total=len(todo), unit="run", desc="sweep", disable=not show, dynamic_ncols=True)
    failed = 0

    def on_rows(batch: list[Outcome]) -> None:
        nonlocal failed
        finished(batch)
        failed += sum(outcome.get("status") != "ok" for _, _, outcome in batch)
        bar.update(len(batch))
        if failed:
            bar.set_postfix(failed=failed)

    try:
        if serial:
            _run_serial(todo, job, on_rows)
        else:
            _run_distributed(todo, job, scheduler, workers, on_rows)
    finally:
        bar.close()


def _run_serial(todo: list[tuple[str, dict[str, Any]]], job: Job, on_rows: OnRows) -> None:
    try:
        for rid, parameters in todo:
            outcome = execute_run(job.source, job.settings, parameters, job.metrics)
            on_rows([(rid, parameters, outcome)])
    finally:
        release_simulations(pool_key(job.source, job.settings, job.metrics))


def default_workers() -> int:
    """One worker per core available to this process."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


QUIET_CLUSTER = {
    "distributed.worker.profile.enabled": False,  # samples the task thread's stack every 10 ms
    "distributed.admin.tick.interval": "1s",  # event-loop latency probe, every 20 ms by default
    "distributed.admin.system-monitor.interval": "2s",  # psutil CPU/memory/network samples, 500 ms
    "distributed.worker.memory.monitor-interval": "1s",  # the nanny's RSS check of its worker, 100 ms
}
"""Dask settings of :func:`local_cluster`; a remote cluster's workers can take the same from their config or
environment (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False`` ...)."""


def local_cluster(workers: int | None = None) -> Any:
    """The LocalCluster of a sweep: ``workers`` (default: one per core) single-threaded worker processes.

    Processes, because the FMUs run Python under the GIL.  Each worker process's event loop thread competes
    for that GIL with the simulating thread, so the periodic work the sweep does not need is turned off or
    slowed down (:data:`QUIET_CLUSTER`: about 5% per run on 2 cores).  ':0' puts the scheduler's HTTP endpoint
    (and dashboard, with bokeh) on a free port instead of 8787.
    """
    import dask  # optional: the sweep extra
    from dask.distributed import LocalCluster

    with dask.config.set(QUIET_CLUSTER):
        return LocalCluster(
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        )


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask logs every worker and connection at INFO: keep its logger at ERROR unless we debug."""
    distributed_log = logging.getLogger("distributed")
    level = distributed_log.level
    if not log.isEnabledFor(logging.DEBUG):
        distributed_log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        distributed_log.setLevel(level)


def _run_distributed(
    todo: list[tuple[str, dict[str, Any]]],
    job: Job,
    scheduler: str | None,
    workers: int | None,
    on_rows: OnRows,
) -> None:
    """Submit every run to the cluster at ``scheduler`` (or a local one); hand the outcomes to ``on_rows`` in
    the batches they finish in.

    One ``client.map`` call submits the runs (one graph, one message to the scheduler, the runs in the
    sweep's order), and ``as_completed(..., with_results=True).batches()`` collects the results in the
    client's event loop and yields whatever finished while the journal wrote the previous batch, so the
    client neither waits on a round trip per run nor fsyncs per run.
    """
    try:
        from dask.distributed import as_completed  # optional: the sweep extra
    except ImportError:
        raise SweepError(
            "distributed sweeps need dask[distributed] (pip install 'fdsc[sweep]'); or run with --serial"
        ) from None
    token = uuid.uuid4().hex[:8]
    try:
        bundle = make_bundle(job.source)
    except OSError as exc:
        raise SweepError(f"cannot read the sweep's system files: {exc}") from None
    with _quiet_dask(), _client(scheduler, workers) as client:
        # the system's files, once to every worker (a worker that joins later fetches them from a peer)
        files = client.scatter(bundle, broadcast=True, hash=False)
        futures = client.map(
            execute_run,
            [job.source] * len(todo),
            [job.settings] * len(todo),
            [parameters for _, parameters in todo],
            [job.metrics] * len(todo),
            bundle=files,
            key=[f"fdsc-sweep-{token}-{rid}" for rid, _ in todo],
            pure=False,
        )
        runs = {future.key: run for future, run in zip(futures, todo)}
        try:
            for batch in as_completed(futures, with_results=True, raise_errors=False).batches():
                outcomes = []
                for future, result in batch:
                    rid, parameters = runs[future.key]
                    if future.status == "finished":
                        outcome = result
                    else:  # e.g. the run's task failed on every worker it was given (crashing FMU)
                        error = result[1] if isinstance(result, tuple) else result
                        outcome = {
                            "status": "failed",
                            "error": f"the worker failed: {type(error).__name__}: {error}"[:MAX_ERROR_TEXT],
                            "wall_time_s": None,
                            "cpu_time_s": None,
                            "worker": None,
                        }
                    outcomes.append((rid, parameters, outcome))
                on_rows(outcomes)
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                client.cancel(pending)
            files.release()


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A Dask client of the cluster at ``scheduler``, or of a :func:`local_cluster` closed afterwards."""
    from dask.distributed import Client  # optional: the sweep extra

    cluster = None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except OSError as exc:
            raise SweepError(f"cannot connect to the Dask scheduler {scheduler}: {exc}") from None
    else:
        cluster = local_cluster(workers)
        try:
            client = Client(cluster)
        except BaseException:
            cluster.close()
            raise
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
