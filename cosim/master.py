"""Fixed-step co-simulation master: load a :class:`~cosim.system.System`, initialize it, run the loop.

The loop (:meth:`CoSimulation.run`) knows nothing of how the FMUs are coupled: it initializes them, asks
the coupling strategy (:mod:`cosim.couplings`) to advance chunk by chunk, and in between writes
checkpoints (:mod:`cosim.checkpoints`), paces to the wall clock (:mod:`cosim.pacing`) and moves the
progress bar; the :class:`~cosim.recorder.Recorder` keeps the rows. FMUs are driven through
:mod:`cosim.instance` (fmpy's low-level API, raw ctypes calls with preallocated buffers).

``System``, ``Component``, ``Connection``, the errors and ``convert_value`` are re-exported here, where the
README's Python API has always found them.
"""

from __future__ import annotations

import functools
import gc
import logging
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from .checkpoints import file_digest, read_checkpoint, write_checkpoint
from .couplings import COUPLINGS, Coupling
from .errors import AlgebraicLoopError, MasterError, OptionsError, SystemDefinitionError
from .fmu_info import convert_value
from .graph import feedthrough_order
from .instance import STATUS_NAMES, FmuInstance, open_instance
from .native_loop import select_coupling
from .pacing import RealTimePacer
from .recorder import Recorder
from .results import SimulationResult
from .streaming import BackgroundWriter, open_writer
from .system import Component, Connection, System, split_name
from .wiring import Wiring

__all__ = [
    "COUPLINGS",
    "STATUS_NAMES",
    "AlgebraicLoopError",
    "CoSimulation",
    "Component",
    "Connection",
    "MasterError",
    "RunOptions",
    "System",
    "SystemDefinitionError",
    "convert_value",
    "simulate",
    "split_name",
]

log = logging.getLogger(__name__)

PROGRESS_EVERY = 100
"""Communication steps between two updates of the progress bar."""
FLUSH_EVERY_S = 0.9
"""Wall time between two flushes of the rows to the output file (and the disk) [s]; the writing itself is
done by the writer's own thread (:class:`cosim.streaming.BackgroundWriter`)."""
PACED_SWITCH_INTERVAL_S = 1e-4
"""The interpreter's thread switch interval during a paced run [s] (Python's default is 5 ms, which a paced
step would wait when the results thread holds the interpreter)."""
KEEP_ROWS_BYTES = 1 << 28
"""A run with an output keeps its rows in memory for its result up to this size [bytes]; a longer one
only streams them to the file (its result's ``rows`` are empty: read the file back)."""


MAX_STEPS = 2**53
"""Most communication steps of one run: beyond 2^53 the step index (a double in the loop) is not exact."""
RESOLVABLE_STEPS = 1 << 20
"""The step must be at least this many times the spacing of doubles at the largest time of the run, so that
``start + k * step`` advances by (nearly) one step each time (a 1 ms step at t = 1e16 s does not)."""


@dataclass
class RunOptions:
    """How to run a system: time span, step, coupling, what to record and where to write it."""

    start_time: float = 0.0
    stop_time: float = 10.0
    step: float = 1e-3
    coupling: str = "gauss-seidel"
    record: tuple[str, ...] = ("*",)
    record_every: int = 1
    output: Path | None = None
    progress: bool | None = None  # None: only on a terminal and for runs expected to last > 1 s
    real_time: bool = False
    speed: float = 1.0
    checkpoint_every: float | None = None  # simulated seconds between checkpoints
    checkpoint_file: Path | None = None  # default: <output>.checkpoint.npz
    resume: Path | None = None  # continue from this checkpoint
    compiled: bool | None = None  # the C stepping loop: None when every FMU is native, False never, True must

    def __post_init__(self) -> None:
        for name in ("start_time", "stop_time", "step", "speed"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise OptionsError(f"{name} must be a finite number, got {value!r}")
        if self.step <= 0.0:
            raise OptionsError(f"step must be > 0 s, got {self.step!r}")
        if self.stop_time < self.start_time:
            raise OptionsError(
                f"stop_time must be >= start_time = {self.start_time!r} s, got {self.stop_time!r}"
            )
        if self.coupling not in COUPLINGS:
            raise OptionsError(f"coupling must be one of {', '.join(COUPLINGS)}, got {self.coupling!r}")
        if not isinstance(self.record_every, int) or self.record_every < 1:
            raise OptionsError(f"record_every must be an integer >= 1, got {self.record_every!r}")
        if self.compiled not in (None, True, False):
            raise OptionsError(f"compiled must be True, False or None, got {self.compiled!r}")
        if self.speed <= 0.0:
            raise OptionsError(f"speed must be > 0, got {self.speed!r}")
        if self.checkpoint_every is not None:
            if not math.isfinite(self.checkpoint_every) or self.checkpoint_every < self.step:
                raise OptionsError(
                    f"checkpoint_every must be >= the step {self.step!r} s, got {self.checkpoint_every!r}"
                )
            if self.checkpoint_file is None and self.output is None:
                raise OptionsError("checkpoint_every needs checkpoint_file or output to name the checkpoint")
        steps = (self.stop_time - self.start_time) / self.step
        if not math.isfinite(steps) or steps > MAX_STEPS:
            raise OptionsError(
                f"({self.stop_time!r} - {self.start_time!r}) s / step {self.step!r} s is {steps:.6g} steps, "
                f"more than the limit of 2^53 = {MAX_STEPS} (the step index is no longer exact)"
            )
        horizon = max(abs(self.start_time), abs(self.stop_time))
        if self.step < RESOLVABLE_STEPS * math.ulp(horizon) or self.step < sys.float_info.min:
            raise OptionsError(
                f"step {self.step!r} s cannot be represented at t = {horizon!r} s: the time resolution there "
                f"is {math.ulp(horizon):.3g} s, and the step must be at least {RESOLVABLE_STEPS} times it "
                f"(and a normal number, >= {sys.float_info.min:.3g})"
            )
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps):
            raise OptionsError(
                f"stop_time - start_time = {self.stop_time - self.start_time!r} s is not a whole "
                f"number of steps of {self.step!r} s"
            )

    @property
    def n_steps(self) -> int:
        """Communication steps from start to stop."""
        return int(round((self.stop_time - self.start_time) / self.step))


def _versions() -> dict[str, str]:
    """The versions in a result's metadata (a copy: the caller may change it)."""
    return dict(_installed_versions())


@functools.lru_cache(maxsize=1)
def _installed_versions() -> dict[str, str]:
    """Read once per process: importlib.metadata parses each package's METADATA file on every call (0.4 ms
    of a 0.9 ms sweep run's set-up with the native FMUs)."""
    out = {}
    for package in ("fdsc", "fmpy", "pythonfmu"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = "unknown"
    out["python"] = sys.version.split()[0]
    return out


class CoSimulation:
    """A loaded system, ready to initialize and step; use :func:`simulate` for the common case.

    ``reuse``: keep the instances after a run and fmi2Reset them for the next (sweeps).
    """

    def __init__(self, system: System, options: RunOptions, reuse: bool = False) -> None:
        self.system = system
        self.options = options
        self.reuse = reuse
        self.instances: dict[str, FmuInstance] = {}
        self._fmu_digests: dict[str, str] | None = None
        self._parameters: dict[str, Any] = {}
        try:
            for name, component in system.components.items():
                self.instances[name] = open_instance(component.fmu, name)
            self.wiring = Wiring(self.instances, system.connections, options.record)
            links = [
                ((link.source, link.source_name), (link.target, link.target_name))
                for link in self.wiring.links
            ]
            infos = {name: instance.info for name, instance in self.instances.items()}
            self.order = feedthrough_order(infos, links)
        except Exception:
            self.close()
            raise
        multiples = {name: c.step_multiple for name, c in system.components.items()}
        try:
            coupling = select_coupling(COUPLINGS[options.coupling], self.instances, options.compiled)
            self.coupling: Coupling = coupling(
                self.wiring, self.order, multiples, options.start_time, options.step
            )
        except Exception:
            self.close()
            raise
        recorded = self.wiring.record_columns
        self.columns = ["time"] + [f"{instance}.{variable}" for instance, variable in recorded]
        self._slots = [self.wiring.output_slot(instance, variable) for instance, variable in recorded]

    # ------------------------------------------------------------------ run
    def initialize(self, overrides: dict[str, Any] | None = None) -> None:
        """Instantiate (or fmi2Reset a kept instance), set parameters, initialization mode with propagated
        initial outputs. ``overrides``: {'instance.variable': value} on top of the components' values."""
        options = self.options
        extra: dict[str, dict[str, Any]] = {}
        for key, value in (overrides or {}).items():
            owner, variable = split_name(key)
            if owner not in self.instances:
                raise SystemDefinitionError(f"unknown component {owner!r} in {key!r}")
            extra.setdefault(owner, {})[variable] = value
        self._parameters = {
            f"{name}.{variable}": _canonical(value)
            for name in self.order
            for variable, value in {**self.system.components[name].parameters, **extra.get(name, {})}.items()
        }
        for name in self.order:
            instance = self.instances[name]
            instance.begin(options.start_time)
            instance.set_values(
                {**self.system.components[name].parameters, **extra.get(name, {})}, options.start_time
            )
            instance.enter_initialization(options.start_time, options.stop_time)
        self.coupling.initialization_exchange(options.start_time)
        for name in self.order:
            self.instances[name].exit_initialization(options.start_time)

    def run(self, parameters: dict[str, Any] | None = None) -> SimulationResult:
        """Initialize, step to the stop time, record; on failure the rows so far are kept and written.

        ``parameters`` ({'instance.variable': value}) override the system's values for this run only.
        """
        options = self.options
        n_steps = options.n_steps
        coupling = self.coupling
        coupling.position = 0
        due = coupling.record_points(n_steps, options.record_every)
        keep = (
            options.output is None
            or options.checkpoint_every is not None
            or due.count(1) * len(self.columns) * 8 <= KEEP_ROWS_BYTES
        )
        recorder = Recorder(self.columns, self._slots, due, keep=keep)
        writer: BackgroundWriter | None = None
        if options.output is not None:
            writer = BackgroundWriter(
                open_writer(Path(options.output), self.columns, self._metadata(parameters))
            )
            recorder.sinks.append(writer.write)
        interrupted: BaseException | None = None
        switch_interval = sys.getswitchinterval()
        if options.real_time:  # the results thread gives the interpreter back within 0.1 ms, not 5 ms
            sys.setswitchinterval(PACED_SWITCH_INTERVAL_S)
        wall_start = time.perf_counter()
        last_flush = wall_start
        pacer = RealTimePacer(options.speed, wall_start, options.start_time) if options.real_time else None
        checkpoint_steps = 0
        if options.checkpoint_every is not None:
            checkpoint_steps = max(1, round(options.checkpoint_every / options.step))
        error: MasterError | None = None
        bar = None
        try:
            self.initialize(parameters)
            bar = self._progress_bar(n_steps)
            k, resumed = 0, False
            if options.resume is not None:
                k = self._resume(Path(options.resume), recorder)
                resumed = True
                if bar is not None:
                    bar.update(k)
            resumed_at = k if resumed else -1
            coupling.start(k, options.start_time + k * options.step, resumed)
            if recorder.due[k] and not resumed:
                recorder.record(options.start_time + k * options.step)
            while k < n_steps:
                if checkpoint_steps and k % checkpoint_steps == 0 and k != resumed_at:
                    self._checkpoint(k, recorder)
                    self._flush(recorder, writer)
                if not recorder.space():
                    recorder.flush()
                end = min(n_steps, k + recorder.space())  # a step records one row at most
                if checkpoint_steps:
                    end = min(end, (k // checkpoint_steps + 1) * checkpoint_steps)
                if bar is not None:
                    end = min(end, (k // PROGRESS_EVERY + 1) * PROGRESS_EVERY)
                if pacer is not None:
                    end = k + 1
                coupling.advance(k, end - k, recorder)
                k = end
                if pacer is not None:
                    pacer.wait(options.start_time + k * options.step)
                if bar is not None and k % PROGRESS_EVERY == 0:
                    bar.update(PROGRESS_EVERY)
                now = time.perf_counter()
                if now - last_flush >= FLUSH_EVERY_S:
                    self._flush(recorder, writer)
                    last_flush = now
        except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM through the command line's handler
            _second_interrupt_stops_at_once()
            interrupted = exc
        except MasterError as exc:
            error = exc
        except SystemDefinitionError:
            if writer is not None:  # a mistake found before the first step: no rows, the old output stays
                writer.discard()
            raise
        except Exception as exc:  # noqa: BLE001 - keep the rows, report one clear error
            t = options.start_time + coupling.position * options.step
            error = MasterError(f"co-simulation failed at t = {t:.9g} s: {exc}", time=t)
            error.__cause__ = exc
        finally:
            sys.setswitchinterval(switch_interval)
            if bar is not None:
                bar.close()
            if self.reuse and not any(instance.fatal for instance in self.instances.values()):
                self._terminate_all()
            else:
                self.close()
        t_end = options.start_time + coupling.position * options.step
        if interrupted is not None:
            status = f"interrupted at t = {t_end:.9g} s"
        elif error is not None:
            t_error = error.time if error.time is not None else t_end
            status = f"failed at t = {t_error:.9g} s: {str(error).splitlines()[0] if str(error) else error}"
        else:
            status = "finished"
        result = self._finish(writer, recorder, wall_start, pacer, parameters, error, status)
        if interrupted is not None:
            interrupted.result = result  # type: ignore[attr-defined]
            raise interrupted
        if error is not None:
            error.result = result
            raise error
        return result

    def _flush(self, recorder: Recorder, writer: BackgroundWriter | None) -> None:
        """Hand the buffered rows to the output file and push them to the disk."""
        recorder.flush()
        if writer is not None:
            writer.sync()

    def _finish(
        self,
        writer: BackgroundWriter | None,
        recorder: Recorder,
        wall_start: float,
        pacer: RealTimePacer | None,
        parameters: dict[str, Any] | None,
        error: MasterError | None,
        status: str,
    ) -> SimulationResult:
        """The run's result; with an output, the last rows flushed and the file closed with ``status``."""
        if writer is not None:
            recorder.flush()
        result = self._result(recorder, wall_start, pacer, parameters, error)
        result.metadata["status"] = status
        if writer is not None:
            writer.finish(status, result.metadata, result.statistics)
        return result

    def _result(
        self,
        recorder: Recorder,
        wall_start: float,
        pacer: RealTimePacer | None,
        parameters: dict[str, Any] | None,
        error: MasterError | None,
    ) -> SimulationResult:
        """The recorded rows with the run's metadata and statistics."""
        options = self.options
        wall = time.perf_counter() - wall_start
        steps = self.coupling.position
        simulated = options.start_time + steps * options.step - options.start_time
        statistics: dict[str, Any] = {
            "wall_time_s": wall,
            "simulated_time_s": simulated,
            "real_time_factor": simulated / wall if wall > 0 else math.inf,
            "steps": steps,
            "rows": recorder.total,
            "compiled": self.coupling.compiled,
            "per_fmu": {
                name: {"do_step_s": instance.step_time, "get_set_s": instance.io_time}
                for name, instance in self.instances.items()
            },
        }
        if pacer is not None:
            statistics.update(pacer.statistics())
        metadata = self._metadata(parameters)
        if error is not None:
            metadata["error"] = str(error)
        rows = recorder.recorded() if recorder.keep else np.empty((0, len(self.columns)))
        return SimulationResult(self.columns, rows, metadata, statistics)

    def _metadata(self, parameters: dict[str, Any] | None) -> dict[str, Any]:
        """What the run is: system, options, versions, components (by their place in the SSP), wiring."""
        options = self.options
        # an SSP's FMU by its place in the package (its extraction folder is gone after the run)
        sources = self.system.metadata.get("component_sources", {})
        metadata = {
            "system": self.system.name,
            "coupling": options.coupling,
            "step_s": options.step,
            "start_time_s": options.start_time,
            "stop_time_s": options.stop_time,
            "record_every": options.record_every,
            "order": self.order,
            "versions": _versions(),
            "components": {
                name: {
                    "fmu": sources.get(name, str(c.fmu)),
                    "parameters": c.parameters,
                    "step_multiple": c.step_multiple,
                }
                for name, c in self.system.components.items()
            },
            "connections": [[c.source, c.target, c.factor, c.offset] for c in self.system.connections],
            "unconnected_inputs": self.wiring.unconnected_inputs,
            **{key: value for key, value in self.system.metadata.items() if key != "component_sources"},
        }
        if parameters:
            metadata["overrides"] = dict(parameters)
        return metadata

    def _progress_bar(self, n_steps: int) -> Any:
        show = self.options.progress
        if show is None:
            show = sys.stderr.isatty() and n_steps > 2000
        if not show:
            return None
        from tqdm import tqdm  # optional at run time: only on a terminal

        return tqdm(total=n_steps, unit="step", desc=self.system.name, leave=False)

    # ------------------------------------------------------------------ checkpoints
    def checkpoint_path(self) -> Path:
        """Where checkpoints are written: ``checkpoint_file`` or ``<output>.checkpoint.npz``."""
        options = self.options
        if options.checkpoint_file is not None:
            return Path(options.checkpoint_file)
        if options.output is None:
            raise OptionsError("checkpoints need checkpoint_file or output to name the file")
        out = Path(options.output)
        return out.with_name(out.name + ".checkpoint.npz")

    def _checkpoint_header(self) -> dict[str, Any]:
        """What binds a checkpoint to its run (compared entry by entry at resume, in this order)."""
        if self._fmu_digests is None:
            self._fmu_digests = {
                name: file_digest(self.system.components[name].fmu) for name in self.system.components
            }
        return {
            "columns": self.columns,
            "step": self.options.step,
            "start_time": self.options.start_time,
            "coupling": self.options.coupling,
            "record_every": self.options.record_every,
            "system": self.system.name,
            "fmus": self._fmu_digests,
            "connections": [[c.source, c.target, c.factor, c.offset] for c in self.system.connections],
            "parameters": self._parameters,
        }

    def _checkpoint(self, k: int, recorder: Recorder) -> None:
        """Save the FMU states, the step index and the rows so far."""
        header = {"step_index": k, "system": self.system.name, **self._checkpoint_header()}
        t = self.options.start_time + k * self.options.step
        write_checkpoint(self.checkpoint_path(), self.instances, header, recorder.recorded(), t)

    def _resume(self, path: Path, recorder: Recorder) -> int:
        """Restore the FMU states and rows of a checkpoint; return its step index."""
        expected = {**self._checkpoint_header(), "instances": list(self.instances)}
        header, rows, states = read_checkpoint(path, expected)
        k = header.get("step_index")
        options = self.options
        if not isinstance(k, int) or isinstance(k, bool) or k < 0:
            raise SystemDefinitionError(f"checkpoint {path} is refused: its step index {k!r} is not a step")
        t = options.start_time + k * options.step
        if k > options.n_steps:
            raise SystemDefinitionError(
                f"checkpoint {path} is at t = {t:.9g} s, after this run's stop time {options.stop_time!r} s"
            )
        due = [i for i in range(k + 1) if recorder.due[i]]
        times = options.start_time + np.asarray(due, dtype=float) * options.step
        if (
            rows.shape != (len(due), len(self.columns))
            or not np.all(np.isfinite(rows))
            or not np.allclose(rows[:, 0], times, rtol=1e-12, atol=1e-9 * options.step)
        ):
            raise SystemDefinitionError(
                f"checkpoint {path} is refused: its rows (shape {rows.shape}) are not the {len(due)} rows of "
                f"{len(self.columns)} finite values this run records up to t = {t:.9g} s"
            )
        if set(states) != set(self.instances):
            raise SystemDefinitionError(
                f"checkpoint {path} is refused: its states are not those of {list(self.instances)}"
            )
        for name, blob in states.items():
            self.instances[name].restore_state(blob, t)
        recorder.restore(rows)
        return k

    # ------------------------------------------------------------------ clean-up
    def _terminate_all(self) -> None:
        """Terminate every instance but keep it loaded for an fmi2Reset (reuse across runs).

        fmi2Reset makes pythonfmu build a new slave object; the old one is freed only by the cyclic garbage
        collector, so collect now: a long sweep then keeps a flat RSS (bench/instance_churn.py). Native FMUs
        leave no Python objects behind: without a Python FMU the collection (~10 ms a run) is skipped.
        """
        for instance in self.instances.values():
            instance.terminate()
        if any(_needs_execution_tool(instance) for instance in self.instances.values()):
            gc.collect()

    def close(self) -> None:
        """Free every instance and remove its extracted files."""
        for instance in self.instances.values():
            try:
                instance.close()
            except Exception as exc:  # noqa: BLE001
                log.warning("closing %s failed: %s", instance.name, exc)


def _canonical(value: Any) -> Any:
    """A parameter value as a checkpoint records it: numbers (and text that is one) as floats' repr, so
    ``--set m_h=80`` and an SSV's 80.0 bind the same; anything else as its text."""
    if isinstance(value, (bool, np.bool_)):
        return repr(bool(value))
    try:
        return repr(float(value))
    except (TypeError, ValueError, OverflowError):
        return str(value)


def _second_interrupt_stops_at_once() -> None:
    """After a first SIGINT or SIGTERM, the run writes what it has; a second one ends the process at once."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _needs_execution_tool(instance: FmuInstance) -> bool:
    """Whether the FMU runs in a tool (a pythonfmu FMU runs Python in this interpreter)."""
    return bool(getattr(instance.info.model_description.coSimulation, "needsExecutionTool", False))


def simulate(system: System, **options: Any) -> SimulationResult:
    """Run ``system`` with :class:`RunOptions` given as keywords; raises :class:`MasterError` on failure."""
    return CoSimulation(system, RunOptions(**options)).run()
