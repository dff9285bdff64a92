"""Shared helpers of the benchmark scripts: arguments, timing with medians, result lines, FMU loading.

Every script prints lines ``name: value unit (target: ..., met|missed)`` and returns them from ``main()``.
The machine is small and noisy: figures are medians of repetitions, and speed targets are ratios against
baselines measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from fmpy import extract

from cosim.errors import MissingFileError
from cosim.paths import require_fmus
from fdsc_apps.scenario import FMU_STEMS
from fmu_export.paths import SSP_NAME

ROOT = Path(__file__).resolve().parent.parent
FMU_DIR = ROOT / "build" / "fmus"
"""The repository's build/fmus (the scripts run from anywhere; `make bench` builds into the repository)."""
SSP_PATH = ROOT / "build" / SSP_NAME
FMU_NAMES = FMU_STEMS
STEP = 1e-3


def parse_args(
    argv: Sequence[str] | None,
    description: str,
    extra: Callable[[argparse.ArgumentParser], None] | None = None,
) -> argparse.Namespace:
    """Common options: --quick (fewer repetitions) and --lines-file (JSON list of the result lines)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, shorter runs")
    parser.add_argument(
        "--lines-file",
        type=Path,
        default=None,
        help="also write the result lines as a JSON list to this file (used by run_all)",
    )
    if extra is not None:
        extra(parser)
    return parser.parse_args(list(argv) if argv is not None else None)


def finish(lines: list[str], args: argparse.Namespace) -> list[str]:
    """Write the lines to --lines-file if given and return them."""
    if args.lines_file is not None:
        args.lines_file.write_text(json.dumps(lines))
    return lines


def repetitions(args: argparse.Namespace, full: int = 7, quick: int = 3) -> int:
    """Number of repetitions: >= 5 in a full run."""
    return quick if args.quick else max(5, full)


def median(values: Sequence[float]) -> float:
    return float(statistics.median(values))


def time_per_call(fn: Callable[[], Any], number: int, repeat: int) -> float:
    """Median over ``repeat`` blocks of the mean time of one call of ``fn`` [s] (``number`` calls a block)."""
    blocks = []
    for _ in range(repeat):
        started = time.perf_counter()
        for _ in range(number):
            fn()
        blocks.append((time.perf_counter() - started) / number)
    return median(blocks)


def time_loop(body: Callable[[int], Any], number: int, repeat: int) -> float:
    """Like :func:`time_per_call` but ``body(i)`` gets the call index (for advancing time)."""
    blocks = []
    offset = 0
    for _ in range(repeat):
        started = time.perf_counter()
        for i in range(offset, offset + number):
            body(i)
        blocks.append((time.perf_counter() - started) / number)
        offset += number
    return median(blocks)


def verdict(value: float, target: str | None) -> str:
    """'met' / 'missed' for targets written as '<= x', '>= x', '[lo, hi]'; 'info' without a target."""
    if target is None:
        return "info"
    t = target.strip()
    try:
        if t.startswith("<="):
            return "met" if value <= float(t[2:].split()[0]) else "missed"
        if t.startswith(">="):
            return "met" if value >= float(t[2:].split()[0]) else "missed"
        if t.startswith("["):
            lo, hi = (float(x) for x in t.strip("[]").split("]")[0].split(","))
            return "met" if lo <= value <= hi else "missed"
    except ValueError:
        pass
    return "info"


def fmt(value: float, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "nan"
    if isinstance(value, int):
        return str(value)
    if value == 0.0:
        return "0"
    magnitude = abs(value)
    if 1e-3 <= magnitude < 1e5:
        return f"{value:.{digits}g}"
    return f"{value:.{max(1, digits - 1)}e}"


def line(
    name: str,
    value: float | str,
    unit: str = "",
    target: str | None = None,
    met: bool | None = None,
    digits: int = 4,
) -> str:
    """One result line ``name: value unit (target: ..., met|missed|info)``."""
    text = value if isinstance(value, str) else fmt(value, digits)
    if met is None:
        state = verdict(value, target) if not isinstance(value, str) else "info"
    else:
        state = "met" if met else "missed"
    unit_text = f" {unit}" if unit else ""
    return f"{name}: {text}{unit_text} (target: {target or 'none'}, {state})"


def emit(lines: list[str], text: str) -> None:
    """Append a line and print it at once (the scripts take a while)."""
    lines.append(text)
    print(text, flush=True)


def ensure_fmus() -> Path:
    """The FMU directory; builds the FMUs with ``fdsc build`` when one is missing."""
    try:
        require_fmus(FMU_DIR, FMU_NAMES)
    except MissingFileError as missing:
        fdsc = Path(sys.executable).with_name("fdsc")
        print(f"building the FMUs ({missing}) ...", file=sys.stderr, flush=True)
        subprocess.run([str(fdsc), "build"], check=True, cwd=ROOT)
    return FMU_DIR


def hover_forces() -> tuple[float, float, float, float]:
    """Actuator forces holding the platform at home with the default person seated [N, N, N, N*m]."""
    from plant_fmu.dynamics import pack_parameters
    from plant_fmu.dynamics_generated import model_terms
    from plant_fmu.parameters import PlatformParameters

    p = PlatformParameters()
    m = model_terms(pack_parameters(p), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    w = p.m_h * p.g
    return tuple(m[14 + i] + w * m[18 + i] for i in range(4))  # type: ignore[return-value]


class LoadedFmu:
    """One FMU extracted once; ``start()`` loads, instantiates and initializes a fresh instance of it (a thin
    user of :class:`cosim.instance.Fmi2Instance`, sharing the extraction folder)."""

    def __init__(self, path: Path, instance_name: str | None = None) -> None:
        from cosim.fmu_info import read_fmu_info

        self.path = Path(path)
        self.info = read_fmu_info(self.path)
        self.description = self.info.model_description
        self.unzip_dir = tempfile.mkdtemp(prefix="fdsc_bench_")
        extract(str(path), unzipdir=self.unzip_dir)
        self.instance_name = instance_name or str(self.info.model_identifier)
        self.vr = {v.name: v.value_reference for v in self.info.variables.values()}
        self.variables = list(self.description.modelVariables)
        self.instance: Any = None
        self.slave: Any = None

    def start(self, parameters: dict[str, float] | None = None, inputs: dict[str, float] | None = None):
        """Instantiate, set parameters, initialize; returns the fmpy slave in step mode at t = 0."""
        from cosim.instance import Fmi2Instance

        self.instance = Fmi2Instance(self.path, self.instance_name, info=self.info, extracted=self.unzip_dir)
        self.instance.instantiate(logging_on=False)
        slave = self.instance.slave
        for name, value in (parameters or {}).items():
            slave.setReal([self.vr[name]], [value])
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        for name, value in (inputs or {}).items():
            slave.setReal([self.vr[name]], [value])
        slave.exitInitializationMode()
        self.slave = slave
        return slave

    def stop(self) -> None:
        if self.instance is not None:
            self.instance.close()
            self.instance = self.slave = None

    def close(self) -> None:
        self.stop()
        shutil.rmtree(self.unzip_dir, ignore_errors=True)

    def reals(self, causality: str | None = None) -> list[int]:
        return [
            v.value_reference
            for v in self.info.variables.values()
            if v.type == "Real" and (causality is None or v.causality == causality)
        ]


def fmu_cores(class_name: str) -> list[Any]:
    """Python objects of class ``class_name`` alive in this interpreter (the FMUs' cores run in it too)."""
    import gc

    return [o for o in gc.get_objects() if type(o).__name__ == class_name]


def fit_line(
    x: Sequence[float], y: Sequence[float], relative: bool = False
) -> tuple[float, float, float, float]:
    """Least-squares y = a + b x (``relative``: weighted by 1/y, i.e. minimizing relative residuals, for data
    spanning decades with proportional noise); returns (a, b, R^2, max |residual| / y)."""
    import numpy as np

    x_arr = np.asarray(x, dtype=float)
    y_arr = np.asarray(y, dtype=float)
    b, a = np.polyfit(x_arr, y_arr, 1, w=1.0 / np.abs(y_arr) if relative else None)
    fitted = a + b * x_arr
    residual = y_arr - fitted
    total = float(np.sum((y_arr - y_arr.mean()) ** 2))
    r2 = 1.0 - float(np.sum(residual**2)) / total if total > 0 else 1.0
    return float(a), float(b), r2, float(np.max(np.abs(residual) / np.abs(y_arr)))


def short_path(filename: str) -> str:
    """Shorten profiler file names: the FMUs' extracted copies and the repository prefix."""
    if "/resources/" in filename:
        return "<fmu>/" + filename.split("/resources/", 1)[1]
    if filename.startswith(str(ROOT)):
        return filename[len(str(ROOT)) + 1 :]
    if "site-packages/" in filename:
        return filename.split("site-packages/", 1)[1]
    return filename


def profile_top(profile: Any, count: int = 10, key: str = "tottime") -> list[str]:
    """The ``count`` functions with the largest own time of a cProfile.Profile, as text lines."""
    import pstats

    stats = pstats.Stats(profile)
    total = stats.total_tt
    rows = []
    for (filename, lineno, name), (cc, nc, tt, ct, _) in stats.stats.items():  # type: ignore[attr-defined]
        rows.append((tt if key == "tottime" else ct, nc, tt, ct, f"{short_path(filename)}:{lineno}({name})"))
    rows.sort(reverse=True)
    out = [f"  {'own s':>7} {'own %':>6} {'cum s':>7} {'calls':>8}  function (profiled total {total:.2f} s)"]
    for _, nc, tt, ct, where in rows[:count]:
        out.append(f"  {tt:7.3f} {100 * tt / total:5.1f}% {ct:7.3f} {nc:8d}  {where}")
    return out
