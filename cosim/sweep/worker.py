"""The worker side of a sweep: build the system from plain data, run one parameter set, return plain data.

Every process keeps a pool of loaded :class:`~cosim.master.CoSimulation` objects (``reuse=True``) per
(system, stop time, step, recorded outputs): the FMUs are extracted and loaded once per worker and
fmi2Reset between runs. After a failed run its instances are freed and the next run loads fresh ones.
Only plain data (strings, numbers, dicts, the picklable metrics plug-in) crosses process boundaries.
"""

from __future__ import annotations

import atexit
import importlib
import logging
import os
import socket
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import MasterError, SweepError
from ..master import CoSimulation, RunOptions
from ..paths import require_fmus
from ..ssp import load_ssp
from ..system import System
from .spec import SweepMetrics
from .transfer import Bundle, localize, materialize

log = logging.getLogger(__name__)

MAX_ERROR_TEXT = 2000
"""Longest error text kept in a row [characters]."""


@dataclass(frozen=True)
class FolderSystem:
    """How a sweep builds its system from a folder of FMUs (the application's loop, named so that it travels
    to the workers as plain data): ``kind`` labels it in the results file (``kind:folder``), ``factory`` is
    ``module:function`` called with the folder, ``stems`` the FMUs it needs and ``default_folder`` where
    they are when no folder is given."""

    kind: str
    factory: str
    stems: tuple[str, ...]
    default_folder: str | None = None

    def build(self, folder: Path) -> System:
        module, function = self.factory.split(":")
        return getattr(importlib.import_module(module), function)(folder)


@dataclass(frozen=True)
class SystemSource:
    """How a process builds the sweep's system: ``kind`` 'ssp' (``path`` = the .ssp, ``parameter_set``) or
    the ``kind`` of a :class:`FolderSystem` (``path`` = its FMU folder).  Plain, picklable data."""

    kind: str
    path: str
    parameter_set: str | None = None
    folder_system: FolderSystem | None = None

    def load(self) -> System:
        if self.kind == "ssp":
            return load_ssp(self.path, parameter_set=self.parameter_set)
        if self.folder_system is not None and self.kind == self.folder_system.kind:
            return self.folder_system.build(Path(self.path))
        raise SweepError(f"unknown system source kind {self.kind!r}")

    def describe(self) -> str:
        text = f"{self.kind}:{self.path}"
        return f"{text}#{self.parameter_set}" if self.parameter_set else text


def resolve_source(
    ssp: Path | str | None = None,
    fmu_dir: Path | str | None = None,
    parameter_set: str | None = None,
    default_ssp: Path | str | None = None,
    folder_system: FolderSystem | None = None,
) -> SystemSource:
    """The system to sweep: ``ssp`` if given; else the ``folder_system`` of ``fmu_dir`` if given; else
    ``default_ssp`` when it exists; else the ``folder_system`` of its default folder."""
    if ssp is not None and fmu_dir is not None:
        raise SweepError("give either an SSP or an FMU folder, not both")
    if ssp is not None:
        path = Path(ssp)
        if not path.exists():
            raise SweepError(f"SSP {path} does not exist")
        return SystemSource("ssp", str(path.resolve()), parameter_set)
    if fmu_dir is None and default_ssp is not None and Path(default_ssp).exists():
        return SystemSource("ssp", str(Path(default_ssp).resolve()), parameter_set)
    if parameter_set is not None:
        raise SweepError("a parameter set needs an SSP; run 'fdsc build' first or name the .ssp file")
    if folder_system is None:
        raise SweepError("name the .ssp file to sweep: this sweep builds no system from a folder of FMUs")
    if fmu_dir is None and folder_system.default_folder is None:
        raise SweepError("name the .ssp file or the FMU folder to sweep")
    folder = Path(fmu_dir) if fmu_dir is not None else Path(str(folder_system.default_folder))
    require_fmus(folder, folder_system.stems, error=SweepError)
    return SystemSource(folder_system.kind, str(folder.resolve()), folder_system=folder_system)


# ============================================================================================ the pool
_POOL: dict[tuple, list[CoSimulation]] = {}
_POOL_LOCK = threading.Lock()
_STATE = {"constructions": 0, "runs": 0, "failed": 0}
_ATEXIT_REGISTERED = False


def worker_state() -> dict[str, Any]:
    """This process's counters: CoSimulation constructions (FMU loads), runs, failed runs, pooled objects."""
    with _POOL_LOCK:
        pooled = sum(len(v) for v in _POOL.values())
        return {"pid": os.getpid(), "host": socket.gethostname(), **_STATE, "pooled": pooled}


def reset_worker_state() -> None:
    """Zero this process's counters (tests)."""
    with _POOL_LOCK:
        for key in _STATE:
            _STATE[key] = 0


def release_simulations(key: tuple | None = None) -> int:
    """Free the pooled simulations of ``key`` (all when None) in this process; returns how many."""
    with _POOL_LOCK:
        keys = list(_POOL) if key is None else [key]
        simulations = [sim for k in keys for sim in _POOL.pop(k, [])]
    for sim in simulations:
        try:
            sim.close()
        except Exception as exc:  # noqa: BLE001 - best effort
            log.warning("closing a pooled simulation failed: %s", exc)
    return len(simulations)


def pool_key(source: SystemSource, settings: Mapping[str, float], metrics: SweepMetrics) -> tuple:
    """The pool entry of a sweep: runs with the same key reuse each other's loaded instances."""
    return (source, float(settings["stop_time"]), float(settings["step"]), tuple(metrics.record))


def _acquire(
    source: SystemSource, settings: Mapping[str, float], metrics: SweepMetrics, bundle: Bundle | None = None
) -> CoSimulation:
    global _ATEXIT_REGISTERED
    key = pool_key(source, settings, metrics)
    with _POOL_LOCK:
        idle = _POOL.get(key)
        if idle:
            return idle.pop()
    if bundle is not None:  # the files sent by the client: written or checked by content before each load
        materialize(bundle)
    options = RunOptions(
        stop_time=float(settings["stop_time"]),
        step=float(settings["step"]),
        record=tuple(metrics.record),
        progress=False,
    )
    sim = CoSimulation(source.load(), options, reuse=True)
    with _POOL_LOCK:
        _STATE["constructions"] += 1
        if not _ATEXIT_REGISTERED:
            atexit.register(release_simulations)
            _ATEXIT_REGISTERED = True
    return sim


def _release(
    source: SystemSource, settings: Mapping[str, float], metrics: SweepMetrics, sim: CoSimulation
) -> None:
    with _POOL_LOCK:
        _POOL.setdefault(pool_key(source, settings, metrics), []).append(sim)


def effective_window_start(start: float, stop_time: float) -> float:
    """Where the error statistics start [s]: ``start``, or 0 for a run that ends before it."""
    return start if stop_time > start else 0.0


def execute_run(
    source: SystemSource,
    settings: Mapping[str, float],
    parameters: Mapping[str, Any],
    metrics: SweepMetrics,
    bundle: Bundle | None = None,
) -> dict:
    """Run one parameter set with this process's pooled simulation; never raises for a failed run.

    Returns status, metrics, wall time, worker and, on failure, the error text and its time.  This is the
    function the Dask workers execute: arguments and result are plain data.  With ``bundle`` (the system's
    files sent by the client, :mod:`~cosim.sweep.transfer`) the system is loaded from this process's copy
    of them and ``source.path`` is never opened.
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    started = time.perf_counter()
    cpu_started = time.thread_time()  # the FMUs run in the calling thread
    sim = None
    try:
        if bundle is not None:
            source = localize(source, bundle)
        sim = _acquire(source, settings, metrics, bundle)
        result = sim.run(parameters=dict(parameters))
        stop = float(settings["stop_time"])
        values = metrics.compute(result, effective_window_start(float(settings["window_start"]), stop), stop)
        _release(source, settings, metrics, sim)
        sim = None
        with _POOL_LOCK:
            _STATE["runs"] += 1
        return {
            "status": "ok",
            **values,
            "wall_time_s": time.perf_counter() - started,
            "cpu_time_s": time.thread_time() - cpu_started,
            "worker": worker,
        }
    except Exception as exc:  # noqa: BLE001 - a failed run is a row, not the end of the sweep
        failed_at = exc.time if isinstance(exc, MasterError) else None
        text = str(exc) if isinstance(exc, MasterError) else f"{type(exc).__name__}: {exc}"
        if sim is not None:  # its instances may be in any state: free them, the next run loads fresh ones
            try:
                sim.close()
            except Exception:  # noqa: BLE001
                pass
        with _POOL_LOCK:
            _STATE["runs"] += 1
            _STATE["failed"] += 1
        return {
            "status": "failed",
            "error": text[:MAX_ERROR_TEXT],
            "failed_at_s": failed_at,
            "wall_time_s": time.perf_counter() - started,
            "cpu_time_s": time.thread_time() - cpu_started,
            "worker": worker,
        }
