"""What a sweep runs and measures: the list of runs (:class:`Sweep`), their ids, their typed values, and the
metrics plug-in interface (:class:`SweepMetrics`).

A :class:`Sweep` is a list of runs, each a dict ``{'instance.variable': value}`` of overrides on top of the
system's own values. Build one with :meth:`Sweep.grid` (cartesian product of axes), :meth:`Sweep.from_csv`
(one run per line, the header names the variables, an empty cell keeps the system's value) or
:meth:`Sweep.from_yaml` (only when PyYAML is importable; CSV covers everything otherwise).

A run's id is a hash of its sorted, typed parameters (:func:`run_id`): the same run spelled differently
("50" or 50.0) has the same id, which is what resuming a sweep relies on.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import logging
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from ..errors import SweepError, SystemDefinitionError
from ..fmu_info import convert_value, read_fmu_info, setting_problem
from ..paths import regular_file_problem
from ..results import SimulationResult, format_cell
from ..system import System, is_name, split_name

log = logging.getLogger(__name__)


MAX_RUN_LIST_BYTES = 64 << 20
"""Largest run list (CSV or YAML) read [bytes]."""


def _check_run_list(path: Path) -> None:
    problem = regular_file_problem(path, MAX_RUN_LIST_BYTES)
    if problem == "missing":
        raise SweepError(f"run list {path} does not exist")
    if problem == "not a regular file":
        raise SweepError(f"run list {path} is not a regular file (a folder, device or FIFO)")
    if problem is not None:
        raise SweepError(f"run list {path} is {problem}")
    data = path.read_bytes()
    if b"\0" in data:
        raise SweepError(f"run list {path} is binary (a NUL byte), not CSV or YAML text")
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SweepError(f"run list {path} is not UTF-8 text (byte {exc.start})") from None


class SweepMetrics(Protocol):
    """What a sweep records and computes per run (the paper's: :data:`fdsc_apps.paper.SWEEP_METRICS`).

    The object is sent to the worker processes, so it must be picklable (a module-level instance).
    """

    @property
    def record(self) -> tuple[str, ...]:
        """The outputs each run records (glob patterns of ``instance.variable``)."""

    @property
    def parameter_columns(self) -> tuple[str, ...]:
        """Columns derived from a run's parameters alone (:meth:`derive`)."""

    @property
    def columns(self) -> tuple[str, ...]:
        """Columns computed from a run's result (:meth:`compute`)."""

    def derive(self, parameters: Mapping[str, Any]) -> dict[str, Any]:
        """The :attr:`parameter_columns` of a run."""

    def compute(self, result: SimulationResult, t_from: float, t_to: float) -> dict[str, float]:
        """The :attr:`columns` of a successful run; statistics over t in [t_from, t_to] [s]."""

    def summary(self, rows: Sequence[Mapping[str, Any]]) -> str | None:
        """A text table of the sweep's rows for ``fdsc sweep`` (None: nothing to show)."""

    def plot(self, rows: Sequence[Mapping[str, Any]], path: Path | str) -> Path:
        """Draw the sweep's rows into the figure ``path``."""


@dataclass
class Sweep:
    """Runs of a sweep: ``runs[i]`` = {'instance.variable': value}; ``origins[i]`` says where run i came from
    (file and line, grid point) for error messages."""

    runs: list[dict[str, Any]] = field(default_factory=list)
    origins: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.runs = [dict(r) for r in self.runs]
        if not self.origins:
            self.origins = [f"run {i + 1}" for i in range(len(self.runs))]
        if len(self.origins) != len(self.runs):
            raise SweepError(f"{len(self.origins)} origins for {len(self.runs)} runs")
        for run, origin in zip(self.runs, self.origins):
            for name in run:
                check_name(name, origin)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def grid(cls, axes: Mapping[str, Any] | None = None, /, **more: Any) -> Sweep:
        """Cartesian product of the axes, the last axis varying fastest.

        ``Sweep.grid({"plant.m_h": [0, 50], "controller.use_fuzzy": [True, False]})`` (or the same as keywords
        with ``**{...}``, since the names hold a dot) gives 4 runs.  A scalar or string is a one-value axis.
        """
        all_axes = {**(axes or {}), **more}
        if not all_axes:
            raise SweepError("a grid needs at least one axis")
        names, values = [], []
        for name, axis in all_axes.items():
            check_name(name, "grid")
            scalar = isinstance(axis, (str, bytes)) or not isinstance(axis, Iterable)
            points = [axis] if scalar else list(axis)
            if not points:
                raise SweepError(f"grid axis {name!r} has no values")
            names.append(name)
            values.append(points)
        runs = [dict(zip(names, combination)) for combination in itertools.product(*values)]
        return cls(runs, [f"grid point {i + 1} ({describe_run(r)})" for i, r in enumerate(runs)])

    @classmethod
    def from_runs(cls, runs: Iterable[Mapping[str, Any]], origin: str = "run") -> Sweep:
        """An explicit list of runs."""
        listed = [dict(r) for r in runs]
        return cls(listed, [f"{origin} {i + 1}" for i in range(len(listed))])

    @classmethod
    def from_csv(cls, path: Path | str) -> Sweep:
        """One run per line; the header names the variables (``instance.variable``), an empty cell keeps the
        system's value, blank lines and lines starting with ``#`` are skipped.  Values stay text here and are
        converted to the variable's type by :func:`prepare_runs`, whose errors name the file and line."""
        path = Path(path)
        if not path.exists():
            raise SweepError(f"run list {path} does not exist")
        runs, origins = [], []
        header: list[str] | None = None
        with path.open(newline="") as handle:
            for line_no, row in enumerate(csv.reader(handle), start=1):
                if not row or all(not cell.strip() for cell in row) or row[0].lstrip().startswith("#"):
                    continue
                cells = [cell.strip() for cell in row]
                if header is None:
                    header = cells
                    _check_header(path, line_no, header)
                    continue
                if len(cells) != len(header):
                    raise SweepError(
                        f"{path}, line {line_no}: {len(cells)} values for {len(header)} columns "
                        f"({', '.join(header)})"
                    )
                runs.append({name: cell for name, cell in zip(header, cells) if cell != ""})
                origins.append(f"{path}, line {line_no}")
        if header is None:
            raise SweepError(f"{path}: no header line (instance.variable names)")
        if not runs:
            raise SweepError(f"{path}: no runs below the header")
        return cls(runs, origins)

    @classmethod
    def from_yaml(cls, path: Path | str) -> Sweep:
        """A YAML list of runs (mappings), or a mapping with ``grid:`` (axes) and/or ``runs:`` (their product
        when both).  Needs PyYAML, which fdsc does not depend on: use :meth:`from_csv` without it."""
        try:
            import yaml  # optional: fdsc does not depend on PyYAML
        except ImportError:
            raise SweepError(
                f"{path}: reading YAML needs PyYAML, which is not installed; write the runs as "
                "CSV (header = instance.variable names) instead"
            ) from None
        path = Path(path)
        if not path.exists():
            raise SweepError(f"run list {path} does not exist")
        try:
            content = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise SweepError(f"{path}: not valid YAML: {exc}") from None

        def runs_of(items: Any) -> Sweep:
            if not isinstance(items, list) or not all(isinstance(i, dict) for i in items):
                raise SweepError(f"{path}: 'runs' must be a list of mappings instance.variable: value")
            return cls([dict(i) for i in items], [f"{path}, run {k + 1}" for k in range(len(items))])

        if isinstance(content, list):
            return runs_of(content)
        if isinstance(content, dict) and set(content) <= {"grid", "runs"} and content:
            parts = []
            if "runs" in content:
                parts.append(runs_of(content["runs"]))
            if "grid" in content:
                if not isinstance(content["grid"], dict):
                    raise SweepError(f"{path}: 'grid' must map instance.variable to a list of values")
                grid = cls.grid(content["grid"])
                grid.origins = [f"{path}, {o}" for o in grid.origins]
                parts.append(grid)
            return parts[0] if len(parts) == 1 else parts[0] * parts[1]
        raise SweepError(f"{path}: expected a list of runs or a mapping with 'grid' and/or 'runs'")

    @classmethod
    def from_file(cls, path: Path | str) -> Sweep:
        """:meth:`from_yaml` for ``.yaml``/``.yml``, :meth:`from_csv` otherwise; a run list that is not a
        regular UTF-8 text file of at most :data:`MAX_RUN_LIST_BYTES` is refused first (a FIFO or a device
        without opening it)."""
        _check_run_list(Path(path))
        suffix = Path(path).suffix.lower()
        return cls.from_yaml(path) if suffix in (".yaml", ".yml") else cls.from_csv(path)

    # ------------------------------------------------------------------ combination
    def __len__(self) -> int:
        return len(self.runs)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.runs)

    def __add__(self, other: Sweep) -> Sweep:
        """Both lists of runs, one after the other."""
        return Sweep(self.runs + other.runs, self.origins + other.origins)

    def __mul__(self, other: Sweep) -> Sweep:
        """Every run of ``self`` combined with every run of ``other`` (``other``'s values win on a clash)."""
        runs, origins = [], []
        pairs = itertools.product(zip(self.runs, self.origins), zip(other.runs, other.origins))
        for (first, first_origin), (second, second_origin) in pairs:
            runs.append({**first, **second})
            origins.append(f"{first_origin} x {second_origin}")
        return Sweep(runs, origins)

    @property
    def parameter_names(self) -> list[str]:
        """Every swept name, in order of first appearance."""
        return list(dict.fromkeys(name for run in self.runs for name in run))


def _check_header(path: Path, line_no: int, header: list[str]) -> None:
    for column, name in enumerate(header, start=1):
        if not is_name(name):
            raise SweepError(f"{path}, line {line_no}: column {column} {name!r} is not 'instance.variable'")
    repeated = sorted({n for n in header if header.count(n) > 1})
    if repeated:
        raise SweepError(f"{path}, line {line_no}: column {repeated[0]!r} appears twice")


def check_name(name: Any, origin: str) -> None:
    if not is_name(name):
        raise SweepError(f"{origin}: {name!r} is not 'instance.variable'")


def describe_run(run: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={format_cell(v)}" for k, v in run.items()) or "no overrides"


def run_id(parameters: Mapping[str, Any]) -> str:
    """Stable id of a run: the first 12 hex digits of SHA-256 over its sorted parameters (typed values, as
    :func:`prepare_runs` converts them: Real -> float, Integer -> int, Boolean -> bool)."""
    canonical = json.dumps(
        sorted((str(k), v) for k, v in parameters.items()), separators=(",", ":"), allow_nan=False
    )
    return hashlib.sha256(canonical.encode()).hexdigest()[:12]


def prepare_runs(sweep: Sweep, system: System) -> list[tuple[str, dict[str, Any], str]]:
    """(id, typed parameters, origin) of every distinct run; raises :class:`SweepError` naming the origin of
    an unknown component or variable, a variable that cannot be set, or a value of the wrong type."""
    try:
        infos = {name: read_fmu_info(component.fmu, name) for name, component in system.components.items()}
    except SystemDefinitionError as exc:
        raise SweepError(str(exc)) from None
    out: list[tuple[str, dict[str, Any], str]] = []
    seen: dict[str, str] = {}
    for run, origin in zip(sweep.runs, sweep.origins):
        typed = {}
        for name, value in run.items():
            instance, variable_name = split_name(name)
            if instance not in infos:
                raise SweepError(
                    f"{origin}: unknown component {instance!r} in {name!r}; components: {', '.join(infos)}"
                )
            try:
                variable = infos[instance].variable(variable_name, instance)
                problem = setting_problem(variable, name)
                if problem is not None:
                    raise SweepError(f"{origin}: {problem}")
                typed[name] = convert_value(value, variable.type, name)
            except SystemDefinitionError as exc:
                raise SweepError(f"{origin}: {exc}") from None
        rid = run_id(typed)
        if rid in seen:
            log.warning("%s repeats %s (%s): run once", origin, seen[rid], describe_run(typed))
            continue
        seen[rid] = origin
        out.append((rid, typed, origin))
    return out
