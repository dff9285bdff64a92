"""The ``fdsc`` command line: a thin layer over the Python API (build, run, paper, plot, validate, info, sweep,
drive, animate).

Each command imports what it needs when it runs (the exporter for ``build``, matplotlib for figures, the
applications for ``paper``, ``sweep``, ``drive``, ``animate``), so ``fdsc --help`` and ``fdsc run`` load
neither matplotlib nor the exporter nor an application.

Errors fdsc raises on purpose (:class:`~cosim.errors.FdscError`) and ``OSError`` are printed as one line
with exit status 1 (``--debug`` shows the traceback); anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import stat
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cosim.errors import CommandError, FdscError, SweepError
from cosim.paths import BUILD_DIR, SWEEP_OUTPUT
from cosim.system import is_name
from fdsc_apps.choices import CUEINGS, MANOEUVRES

if TYPE_CHECKING:
    from cosim.system import System

log = logging.getLogger("fdsc")

EXAMPLE_OUTPUT = Path("results") / "sweep_driver_weight.csv"
EXAMPLE_PLOT = Path("results") / "sweep_driver_weight.png"
ROBUSTNESS_OUTPUT = Path("results") / "sweep_robustness.csv"
ROBUSTNESS_PLOT = Path("results") / "sweep_robustness.png"
ANIMATION_OPTIONS = ("fps", "start", "stop", "every", "instance", "dpi")
"""The options of ``fdsc animate`` that go to :func:`fdsc_apps.animate.animate` as they are."""


def _parse_assignment(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected instance.variable=value, got {text!r}")
    key, value = text.split("=", 1)
    if "." not in key:
        raise argparse.ArgumentTypeError(f"expected instance.variable=value, got {text!r}")
    return key.strip(), value.strip()


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}") from None
    if not 1 <= value <= 100_000:
        raise argparse.ArgumentTypeError(f"expected a whole number from 1 to 100000, got {text!r}")
    return value


def _check_text_file(path: Path | str, what: str = "results file") -> Path:
    """Refuse, with one line, a ``path`` that is not a regular UTF-8 text file (a binary CSV, a device,
    a FIFO), reading it in chunks and before any parser sees it."""
    import codecs

    path = Path(path)
    try:
        mode = path.stat().st_mode
    except OSError:
        raise CommandError(f"{what} {path} does not exist") from None
    if not stat.S_ISREG(mode):
        raise CommandError(f"{what} {path} is not a regular file (a folder, device or FIFO)")
    decoder = codecs.getincrementaldecoder("utf-8")()
    offset = 0
    with path.open("rb") as handle:
        while chunk := handle.read(1 << 20):
            nul = chunk.find(b"\0")
            if nul >= 0:
                raise CommandError(f"{what} {path} is binary (a NUL byte at {offset + nul}), not a CSV text")
            try:
                decoder.decode(chunk)
            except UnicodeDecodeError as exc:
                raise CommandError(
                    f"{what} {path} is not UTF-8 text (byte {offset + exc.start}), not a CSV"
                ) from None
            offset += len(chunk)
    return path


PLOT_LIMIT = 1e300
"""Largest magnitude fdsc plot draws (matplotlib cannot lay out the ticks of an infinite or 1e308 range)."""


def _check_plottable(path: Path | str, columns: Sequence[str], rows: Any) -> None:
    """Refuse, naming the line and column, a value that cannot be drawn: infinite, NaN is kept (a gap)."""
    import numpy as np

    bad = np.argwhere(np.isinf(rows) | (np.abs(np.nan_to_num(rows)) > PLOT_LIMIT))
    if len(bad):
        row, column = (int(i) for i in bad[0])
        raise CommandError(
            f"results file {path}, line {row + 2}, column {columns[column]!r}: {float(rows[row, column])!r} cannot be "
            f"plotted (values must be finite and at most {PLOT_LIMIT:g} in magnitude; {len(bad)} such values)"
        )


def _parse_axis(text: str) -> tuple[str, list[str]]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected instance.variable=v1,v2,..., got {text!r}")
    name, values = text.split("=", 1)
    name = name.strip()
    if not is_name(name):
        raise argparse.ArgumentTypeError(f"expected instance.variable=v1,v2,..., got {text!r}")
    points = [v.strip() for v in values.split(",")]
    if not points or any(not p for p in points):
        raise argparse.ArgumentTypeError(f"{text!r}: empty value in the list")
    return name, points


# ---------------------------------------------------------------------------------------------- commands
def cmd_build(args: argparse.Namespace) -> int:
    from fmu_export.build import build_all
    from fmu_export.native_build import HOST_PLATFORM, available_platforms

    found, left_out = available_platforms(args.platforms)
    for name, reason in left_out.items():
        print(f"note: the native FMUs carry no {name} binaries: {reason}", file=sys.stderr)
    chosen = tuple(dict.fromkeys((HOST_PLATFORM, *found)))
    for path in build_all(args.dest, container=args.container, tables=args.table or (), platforms=chosen):
        print(path)
    return 0


def cmd_crosscheck(args: argparse.Namespace) -> int:
    from fdsc_apps.crosscheck import write_report

    outcome = write_report(args.dest, tuple(args.platforms) if args.platforms else None)
    counts = {s: sum(1 for v in outcome.values() if v == s) for s in ("passed", "failed", "rejected")}
    print(f"{args.dest}: " + ", ".join(f"{n} {s}" for s, n in counts.items()))
    print((Path(args.dest) / "README.md").read_text())
    return 0


def _platform_list(text: str) -> list[str]:
    """``--platforms``: comma-separated platform names (FMI 3.0 tuples or FMI 2.0 folders), or ``all``."""
    from fmu_export.native_build import PLATFORM_NAMES, platform

    names = [n.strip() for n in text.split(",") if n.strip()]
    if names == ["all"]:
        return list(PLATFORM_NAMES)
    try:
        return [platform(n).name for n in names]
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def load_system(
    ssp: str | None,
    parameter_set: str | None,
    allow_external_files: bool = False,
    flavour: str | None = None,
) -> System:
    """The system to run: an SSP (given, or the built one of ``flavour``: native when built, else Python,
    :func:`fmu_export.flavours.built_system`) or, without a built SSP, the paper loop of the flavour's FMUs.
    Its ``metadata['flavour']`` names the flavour of its FMUs; ``metadata['flavour_note']`` says why the
    default flavour was not taken, when it was not."""
    from cosim.paths import require_fmus
    from cosim.ssp import load_ssp
    from fmu_export.flavours import built_system, flavour_of

    note = None
    if ssp:
        if flavour is not None:
            raise CommandError("--flavour picks the built SSP: give it without an SSP argument")
        system = load_ssp(Path(ssp), parameter_set=parameter_set, allow_external_files=allow_external_files)
    else:
        built = built_system("paper", flavour)
        note = built.note
        if built.ssp is not None:
            system = load_ssp(
                built.ssp, parameter_set=parameter_set, allow_external_files=allow_external_files
            )
        else:
            if parameter_set:
                raise CommandError(
                    "--parameter-set needs an SSP; run 'fdsc build' first or name the .ssp file"
                )
            from fdsc_apps.scenario import FMU_STEMS, paper_system

            require_fmus(built.fmu_dir, FMU_STEMS)
            system = paper_system(built.fmu_dir)
    system.metadata["flavour"] = flavour_of(system)
    if note:
        system.metadata["flavour_note"] = note
    return system


def _say_flavour(system: System, quiet: bool, where: str) -> None:
    """The fallback note on stderr, and unless ``quiet`` the flavour run on stdout."""
    note = system.metadata.get("flavour_note")
    if note:
        print(f"fdsc: note: {note}", file=sys.stderr)
    if not quiet:
        print(f"flavour: {system.metadata.get('flavour')} ({where})")


def _system_name(system: System) -> str:
    ssp = system.metadata.get("ssp")
    if ssp:
        return str(ssp)
    folders = sorted({str(Path(c.fmu).parent) for c in system.components.values()})
    return ", ".join(folders)


def _run_options(args: argparse.Namespace, system: System, output: Path | None) -> dict[str, Any]:
    experiment = system.metadata.get("default_experiment", {})
    return dict(
        start_time=args.start_time if args.start_time is not None else experiment.get("start", 0.0),
        stop_time=args.stop_time if args.stop_time is not None else experiment.get("stop", 10.0),
        step=args.step if args.step is not None else experiment.get("step", 1e-3),
        coupling=args.coupling,
        record=tuple(args.record or ("*",)),
        record_every=args.record_every,
        output=output,
        progress=False if args.quiet else None,
        real_time=args.real_time,
        speed=args.speed,
        checkpoint_every=args.checkpoint_every,
        checkpoint_file=Path(args.checkpoint_file) if args.checkpoint_file else None,
        resume=Path(args.resume) if args.resume else None,
        compiled=False if getattr(args, "no_compiled", False) else None,
    )


def _check_record_patterns(system: System, patterns: Sequence[str]) -> None:
    """Refuse a ``--record`` pattern that matches no output of the system (it would record nothing)."""
    from fnmatch import fnmatchcase

    from cosim.fmu_info import read_fmu_info

    names = [
        f"{name}.{variable}"
        for name, component in system.components.items()
        for variable in read_fmu_info(component.fmu, name).names("output")
    ]
    for pattern in patterns:
        if not any(fnmatchcase(name, pattern) for name in names):
            raise CommandError(
                f"--record {pattern!r} matches no output of the system (instance.variable globs, e.g. "
                f"{names[0] if names else 'plant.x'!r})"
            )


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name one file (resolved paths, then inodes: hard links too)."""
    try:
        if a.resolve() == b.resolve():
            return True
    except (OSError, RuntimeError):
        return False
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _refuse_outputs_over_inputs(
    args: argparse.Namespace, system: System, output: Path, options: dict[str, Any]
) -> None:
    """Refuse an output (CSV, sidecar, checkpoint) that is an input of the run (the SSP, a file a parameter
    names, the checkpoint resumed) or an existing special file (a device, a FIFO: no ``/dev/null.json``)."""
    inputs: list[tuple[str, Path]] = []
    source = system.metadata.get("ssp")
    if source is not None:
        inputs.append(("SSP", Path(source)))
    elif args.ssp:
        inputs.append(("SSP", Path(args.ssp)))
    if options.get("resume") is not None:
        inputs.append(("checkpoint resumed", Path(options["resume"])))
    for name, component in system.components.items():
        inputs.append((f"FMU of {name}", Path(component.fmu)))
        for variable, value in component.parameters.items():
            if isinstance(value, str) and value and "\x00" not in value:
                candidate = Path(value)
                try:
                    if candidate.is_file():
                        inputs.append((f"file of {name}.{variable}", candidate))
                except OSError:
                    pass
    checkpoint = options.get("checkpoint_file")
    if checkpoint is None and options.get("checkpoint_every") is not None:
        checkpoint = output.with_name(output.name + ".checkpoint.npz")
    outputs = [("--output", output), ("the sidecar", output.with_name(output.name + ".json"))]
    if checkpoint is not None:
        outputs.append(("--checkpoint-file", Path(checkpoint)))
    for what, path in outputs:
        try:
            mode = path.stat().st_mode
        except OSError:
            mode = None
        if mode is not None and not stat.S_ISREG(mode):
            raise CommandError(f"{what} {path} is not a regular file (a folder, device or FIFO); name a file")
        for kind, source_path in inputs:
            if _same_file(path, source_path):
                raise CommandError(
                    f"{what} {path} is the run's {kind} {source_path}: refusing to overwrite an input"
                )


def cmd_run(args: argparse.Namespace) -> int:
    from cosim.master import simulate
    from cosim.results import pacing_line, statistics_line

    system = load_system(args.ssp, args.parameter_set, args.allow_external_files, args.flavour)
    for key, value in args.set or ():
        system.set(key, value)
    output = Path(args.output)
    _say_flavour(system, args.quiet, _system_name(system))
    options = _run_options(args, system, output)
    _check_record_patterns(system, options["record"])
    _refuse_outputs_over_inputs(args, system, output, options)
    try:  # SIGTERM arrives as an interrupt too (main installs the handler): the rows kept, said where
        result = simulate(system, **options)
    except KeyboardInterrupt as exc:
        kept = getattr(exc, "result", None)
        if kept is not None:
            print(
                f"fdsc run: {kept.status}; the {kept.statistics['rows']} rows so far are in {output}",
                file=sys.stderr,
            )
        raise
    if not args.quiet:
        print(statistics_line(result.statistics))
        if args.real_time:
            print(pacing_line(args.speed, result.statistics))
        print(f"wrote {output} ({result.statistics['rows']} rows) and {output}.json")
    return 0


def cmd_paper(args: argparse.Namespace) -> int:
    from fdsc_apps.paper import run_paper

    summary = run_paper(Path(args.output_dir), stop_time=args.stop_time, step=args.step, quiet=args.quiet)
    print(summary)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from cosim.results import read_results
    from fdsc_apps.plots import plot_columns, plot_errors, plot_pose  # matplotlib

    paths = [args.results, *(args.compare or ())]
    results = [read_results(_check_text_file(p) if Path(p).suffix.lower() == ".csv" else p) for p in paths]
    for path, result in zip(paths, results):
        _check_plottable(path, result.columns, result.rows)
        if not result.finished:
            print(f"fdsc plot: {path}: the run did not finish ({result.status})", file=sys.stderr)
    for path, result in zip(paths, results):
        result.metadata.setdefault("label", Path(path).stem)
    if args.columns:
        out = plot_columns(results, args.columns, args.output)
    elif args.kind == "pose":
        out = plot_pose(results, args.output)
    else:
        out = plot_errors(results, args.output)
    print(out)
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from cosim.validate import validate_paths

    # by default everything 'fdsc build' writes: every flavour's FMUs and every SSP
    paths = [Path(p) for p in args.paths] or sorted(BUILD_DIR.glob("fmus*/*.fmu")) + sorted(
        BUILD_DIR.glob("*.ssp")
    )
    if not paths:
        raise CommandError(f"nothing to validate: no FMUs in {BUILD_DIR}; run 'fdsc build' first")
    total = 0
    for path, problems in validate_paths(paths):
        total += len(problems)
        print(f"{path}: {len(problems)} problems")
        for problem in problems:
            print(f"  {problem}")
    return 1 if total else 0


def cmd_info(args: argparse.Namespace) -> int:
    from cosim.validate import describe

    print(describe(Path(args.path)))
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """``fdsc sweep``: build the sweep, run it, print a summary, plot."""
    from cosim.sweep import Sweep
    from fdsc_apps.paper import SWEEP_METRICS, example_axes, run_paper_sweep
    from fdsc_apps.robustness import ROBUSTNESS_METRICS, robustness_sweep

    parts: list[Sweep] = []
    metrics: Any = SWEEP_METRICS
    if args.example and args.robustness:
        raise SweepError("--example and --robustness are two different sweeps: give one")
    if args.example:
        parts.append(Sweep.grid(example_axes()))
    if args.robustness:
        parts.append(robustness_sweep())
        metrics = ROBUSTNESS_METRICS
    if args.runs:
        parts.append(Sweep.from_file(args.runs))
    if args.grid:
        names = [name for name, _ in args.grid]
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise SweepError(f"--grid {repeated[0]} is given twice")
        parts.append(Sweep.grid(dict(args.grid)))
    if not parts:
        raise SweepError("nothing to sweep: give --grid, --runs, --example or --robustness")
    sweep = parts[0]
    for part in parts[1:]:
        sweep = sweep * part
    example_output = ROBUSTNESS_OUTPUT if args.robustness else EXAMPLE_OUTPUT
    output = (
        Path(args.output)
        if args.output
        else (example_output if args.example or args.robustness else SWEEP_OUTPUT)
    )
    inputs = [("SSP", Path(args.ssp))] if args.ssp else []
    if args.runs:
        inputs.append(("run list", Path(args.runs)))
    for kind, source in inputs:
        for what, path in (("--output", output), ("--plot", Path(args.plot) if args.plot else None)):
            if path is not None and _same_file(path, source):
                raise CommandError(
                    f"{what} {path} is the sweep's {kind} {source}: refusing to overwrite an input"
                )
    # a failed run's error text goes into the table: no log lines for it too
    quiet_logs = [logging.getLogger(name) for name in ("cosim.master", "cosim.fmu")]
    levels = [logger.level for logger in quiet_logs]
    if not getattr(args, "debug", False):
        for logger in quiet_logs:
            logger.setLevel(logging.CRITICAL)
    ssp, fmu_dir, flavour, where = _sweep_system(args)
    if not args.quiet:
        print(f"flavour: {flavour} ({where})")
    started = time.perf_counter()
    try:
        rows = run_paper_sweep(
            sweep,
            ssp=ssp,
            fmu_dir=fmu_dir,
            stop_time=args.stop_time,
            step=args.step,
            output=output,
            scheduler=args.scheduler,
            workers=args.workers,
            serial=args.serial,
            retry_failed=args.retry_failed,
            progress=False if args.quiet else None,
            window_start=args.window_start,
            parameter_set=args.parameter_set,
            metrics=metrics,
        )
    finally:
        for logger, level in zip(quiet_logs, levels):
            logger.setLevel(level)
    wall = time.perf_counter() - started
    ran = [r for r in rows if not r["skipped"]]
    failed = [r for r in rows if r["status"] != "ok"]
    print(
        f"{len(rows)} runs: {len(ran)} run now, {len(rows) - len(ran)} skipped (already in {output}), "
        f"{len(failed)} failed; {wall:.1f} s wall"
    )
    for row in failed[:10]:
        print(f"  failed {row['run_id']}: {row.get('error')}")
    if len(failed) > 10:
        print(f"  ... and {len(failed) - 10} more (see the error column)")
    summary = metrics.summary(rows)
    if summary:
        print(summary)
    example_plot = ROBUSTNESS_PLOT if args.robustness else (EXAMPLE_PLOT if args.example else None)
    plot = Path(args.plot) if args.plot else example_plot
    if plot is not None:
        print(f"figure: {metrics.plot(rows, plot)}")
    print(f"results: {output}")
    return 1 if failed else 0  # every row is on file either way; a script or CI job sees the failures


def _sweep_system(args: argparse.Namespace) -> tuple[str | None, str | None, str, str]:
    """(ssp, fmu_dir, flavour, where) of a sweep: the ones given, else the built ones of ``--flavour``."""
    from fdsc_apps.scenario import FMU_STEMS
    from fmu_export.flavours import archive_flavour, built_system, folder_flavour

    if args.ssp is not None or args.fmu_dir is not None:
        if args.flavour is not None:
            raise SweepError("--flavour picks the built SSP: give it without --ssp and --fmu-dir")
        if args.ssp is not None:
            return args.ssp, None, archive_flavour(Path(args.ssp)), str(args.ssp)
        return None, args.fmu_dir, folder_flavour(Path(args.fmu_dir), FMU_STEMS), str(args.fmu_dir)
    built = built_system("paper", args.flavour, FMU_STEMS)
    if built.note:
        print(f"fdsc: note: {built.note}", file=sys.stderr)
    if built.ssp is not None:
        return str(built.ssp), None, built.flavour, str(built.ssp)
    return None, str(built.fmu_dir), built.flavour, str(built.fmu_dir)


# ---------------------------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fdsc",
        description="Fuzzy-DSC driving-simulator platform as FMI "
        "co-simulation components: build the FMUs and the SSP, run, plot.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logging")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_build(sub)
    _add_run(sub)
    _add_paper(sub)
    _add_plot(sub)
    p = sub.add_parser("validate", help="validate FMUs and SSPs (default: everything in build/)")
    p.add_argument("paths", nargs="*", help="FMU or SSP files")
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("info", help="describe an FMU or an SSP")
    p.add_argument("path", help="FMU or SSP file")
    p.set_defaults(func=cmd_info)
    add_sweep_parser(sub)
    _add_drive(sub)
    _add_animate(sub)
    return parser


def _add_flavour(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--flavour",
        choices=("native", "python"),
        help=f"without an SSP: {what} of this flavour (default: native when built, else python, with a note)",
    )


def _add_build(sub: Any) -> None:
    p = sub.add_parser("build", help="build the FMUs (and the SSP archive) into build/")
    p.add_argument("--dest", type=Path, default=BUILD_DIR, help="output folder (default: build/)")
    p.add_argument(
        "--container",
        action="store_true",
        help="also build the container FMU FuzzyDSCPlatformSystem.fmu (fmpy.container_fmu)",
    )
    p.add_argument(
        "--table",
        action="append",
        type=Path,
        metavar="FILE.csv",
        help="put this reference table into the MotionReference FMU's resources/ of every flavour, where "
        "reference.table_file=FILE.csv (a bare name) finds it in any host (repeatable)",
    )
    p.add_argument(
        "--platforms",
        type=_platform_list,
        default=None,
        metavar="LIST",
        help="the platforms the native FMUs carry binaries for, comma-separated: x86_64-linux, "
        "aarch64-linux, x86_64-windows, or all (default: every one whose cross compiler is found; "
        "x86_64-linux is always built)",
    )
    p.set_defaults(func=cmd_build)
    p = sub.add_parser(
        "crosscheck",
        help="write the fmi-cross-check tree of the native FMUs (every platform) and import each FMU with "
        "the importers available here (fmpy, the master, the C hosts under qemu and wine, libcosim, Ecos)",
    )
    p.add_argument("--dest", type=Path, required=True, help="the vendor folder to write (fmus/, results/)")
    p.add_argument("--platforms", type=_platform_list, default=None, metavar="LIST", help="as for build")
    p.set_defaults(func=cmd_crosscheck)


def _add_run(sub: Any) -> None:
    p = sub.add_parser(
        "run",
        help="run a co-simulation of an SSP (default: build/FuzzyDSCPlatformNative.ssp when built, else "
        "build/FuzzyDSCPlatform.ssp)",
    )
    p.add_argument("ssp", nargs="?", help="SSP archive or unpacked SSP folder")
    _add_flavour(p, "the built FuzzyDSCPlatform SSP (native: FuzzyDSCPlatformNative.ssp)")
    p.add_argument("--parameter-set", help="name of a parameter set (.ssv) of the SSP")
    p.add_argument(
        "--allow-external-files",
        action="store_true",
        help="let the SSP's parameter sets name files outside the package (absolute paths, '..', symbolic "
        "links out of it); by default they are refused",
    )
    p.add_argument("--start-time", type=float, help="start time [s] (default: the SSP's DefaultExperiment)")
    p.add_argument("--stop-time", type=float, help="stop time [s] (default: the SSP's DefaultExperiment)")
    p.add_argument("--step", type=float, help="communication step [s] (default 0.001)")
    p.add_argument("--coupling", choices=("gauss-seidel", "jacobi", "fmpy-ssp"), default="gauss-seidel")
    p.add_argument(
        "--set",
        action="append",
        type=_parse_assignment,
        metavar="INSTANCE.VAR=VALUE",
        help="override a parameter or start value (repeatable)",
    )
    p.add_argument(
        "--record",
        action="append",
        metavar="GLOB",
        help="record only outputs matching instance.variable globs (repeatable)",
    )
    p.add_argument("--record-every", type=int, default=1, help="record every n-th communication point")
    p.add_argument(
        "--output",
        "-o",
        default="results/results.csv",
        help="results file: .csv, or .h5 for HDF5 (sidecar .json beside; streamed through <stem>.running<suffix>)",
    )
    p.add_argument("--real-time", action="store_true", help="pace the run to wall-clock time")
    p.add_argument(
        "--speed", type=float, default=1.0, help="simulated seconds per wall second with --real-time"
    )
    p.add_argument(
        "--checkpoint-every",
        type=float,
        metavar="SECONDS",
        help="save FMU states and rows every so many simulated seconds",
    )
    p.add_argument("--checkpoint-file", help="checkpoint file (default: <output>.checkpoint.npz)")
    p.add_argument("--resume", metavar="FILE", help="continue a run from a checkpoint file")
    p.add_argument(
        "--no-compiled",
        action="store_true",
        help="step in Python even when every FMU is native (default: the compiled loop then)",
    )
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar, no summary")
    p.set_defaults(func=cmd_run)


def _add_paper(sub: Any) -> None:
    p = sub.add_parser(
        "paper", help="the paper scenario, DSC and Fuzzy-DSC: results, plots and summary table"
    )
    p.add_argument("--output-dir", default="results", help="folder for CSVs and figures (default results/)")
    p.add_argument("--stop-time", type=float, default=10.0, help="stop time [s]")
    p.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper)


def _add_plot(sub: Any) -> None:
    p = sub.add_parser("plot", help="plot a results file, CSV or HDF5 (optionally against others)")
    p.add_argument("results", help="results file (.csv or .h5)")
    p.add_argument("--compare", action="append", help="another results CSV on the same axes (repeatable)")
    p.add_argument("--kind", choices=("errors", "pose"), default="errors", help="figure type")
    p.add_argument("--columns", nargs="+", help="plot these columns instead")
    p.add_argument("--output", "-o", required=True, help="figure file (.png, .pdf, .svg)")
    p.set_defaults(func=cmd_plot)


def add_sweep_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``fdsc sweep`` on the CLI's subparsers."""
    p = sub.add_parser(
        "sweep",
        help="run a parameter sweep (grid or run list) serially or on Dask distributed",
        description="Run many parameter sets of the SSP (default build/FuzzyDSCPlatformNative.ssp when the "
        "native FMUs are built, else build/FuzzyDSCPlatform.ssp, else the paper loop of build/fmus-native or "
        "build/fmus; --flavour python picks the Python FMUs) and collect one row per run (parameters, "
        "max/RMS errors, peak forces, wall time) in a CSV. Re-running into the same file skips the runs it already "
        "holds. The exit status is 1 when any run failed (its row, with the error, is on file).",
    )
    p.add_argument(
        "--grid",
        action="append",
        type=_parse_axis,
        metavar="INSTANCE.VAR=V1,V2,...",
        help="a grid axis (repeatable; the runs are the product of the axes)",
    )
    p.add_argument(
        "--runs",
        metavar="FILE",
        help="run list: CSV with instance.variable columns (or YAML, "
        "with PyYAML installed); crossed with --grid axes if both are given",
    )
    p.add_argument(
        "--example",
        action="store_true",
        help="the example sweep: driver weight 0-1500 N in steps of 300 x DSC/Fuzzy-DSC, plotted",
    )
    p.add_argument(
        "--robustness",
        action="store_true",
        help="the robustness sweep of issue 13: Fuzzy-DSC and observer DSC x drivers 0-1500 N x CoM offsets "
        "+-5 cm x plant masses/inertias x0.8-1.2 x F_dist -200..200 N (360 runs), true-pose errors, plotted",
    )
    p.add_argument(
        "--ssp",
        help="SSP archive or folder (default: the built SSP of --flavour: native when built, else python)",
    )
    _add_flavour(p, "the built FuzzyDSCPlatform SSP or FMUs")
    p.add_argument("--parameter-set", help="parameter set (.ssv) of the SSP, applied before the sweep")
    p.add_argument("--fmu-dir", help="sweep the paper loop of the FMUs in this folder instead of an SSP")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this Dask cluster")
    p.add_argument("--workers", type=int, help="workers of the local cluster (default: one per core)")
    p.add_argument("--serial", action="store_true", help="run in this process, no cluster")
    p.add_argument("--stop-time", type=float, help="stop time [s] (default: the SSP's, else 10)")
    p.add_argument("--step", type=float, help="communication step [s] (default: the SSP's, else 0.001)")
    p.add_argument(
        "--window-start",
        type=float,
        default=2.0,
        help="error statistics over t in [this, stop] [s] (default 2)",
    )
    p.add_argument(
        "--output",
        "-o",
        help=f"results CSV, or .parquet with pyarrow (default {SWEEP_OUTPUT}, {EXAMPLE_OUTPUT} with --example)",
    )
    p.add_argument(
        "--plot",
        metavar="FIGURE",
        help=f"plot max |e_l| against driver weight (default with --example: {EXAMPLE_PLOT})",
    )
    p.add_argument("--retry-failed", action="store_true", help="re-run the failed runs the output holds")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_drive(args: argparse.Namespace) -> int:
    """``fdsc drive``: one manoeuvre through the driving simulator; results, metrics and figures."""
    from fdsc_apps.drive import load_driving, resolve_manoeuvre, run_drive
    from fdsc_apps.drive import summary as drive_summary

    manoeuvre = resolve_manoeuvre(args.manoeuvre)
    system = load_driving(args.ssp, args.fmu_dir, args.flavour)
    output_dir = Path(args.output_dir)
    _say_flavour(system, args.quiet, _system_name(system))
    args.output = str(output_dir / "drive.csv")  # main() names it when the run fails
    run = run_drive(
        manoeuvre,
        args.cueing,
        output_dir,
        system=system,
        stop_time=args.stop_time,
        step=args.step,
        overrides=args.set or (),
        progress=False if args.quiet else None,
        plots=not args.no_plots,
    )
    print(drive_summary(run))
    for path in run.files.values():
        print(f"wrote {path}")
    return 0


def _add_drive(sub: Any) -> None:
    p = sub.add_parser(
        "drive",
        help="drive a manoeuvre on the simulator: vehicle -> cueing -> controller -> plant; metrics, plots",
        description="Run build/DrivingSimulatorNative.ssp (when built; else build/DrivingSimulator.ssp, or the "
        "FMUs of build/fmus-native or build/fmus; --flavour python: the Python FMUs) for one manoeuvre and one "
        "cueing algorithm and write DIR/drive.csv, DIR/metrics.json (per channel RMSE, correlation, delay "
        "and false-cue fraction of the perceived motion), DIR/figures.json (end stops, stroke reserve, "
        "tilt rate, return to neutral) and the figures DIR/cues.png, DIR/pose.png, DIR/legs.png.",
    )
    p.add_argument(
        "--manoeuvre",
        default="iso3888",
        metavar="|".join(MANOEUVRES) + "|FILE.csv",
        help="the ISO 3888-1 lane change (default), braking, sine steer, or a CSV of recorded vehicle "
        "signals time,f_x,f_y,f_z,omega_x,omega_y,omega_z",
    )
    p.add_argument("--cueing", choices=tuple(CUEINGS), default="classical", help="motion cueing algorithm")
    p.add_argument(
        "--output-dir", default="results/drive", help="folder for the results (default results/drive)"
    )
    p.add_argument(
        "--ssp",
        help="the SSP to run (default build/DrivingSimulatorNative.ssp when built, else "
        "build/DrivingSimulator.ssp, else the FMUs of build/fmus-native or build/fmus)",
    )
    _add_flavour(p, "the built driving simulator")
    p.add_argument(
        "--fmu-dir", help="run the FMUs of this folder, connected as in the SSP, instead of an SSP"
    )
    p.add_argument(
        "--stop-time", type=float, help="stop time [s] (default: manoeuvre end + 10 s, whole seconds)"
    )
    p.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 0.001)")
    p.add_argument(
        "--set",
        action="append",
        type=_parse_assignment,
        metavar="INSTANCE.VAR=VALUE",
        help="override a parameter (repeatable), e.g. cueing.tilt_rate_max=0.04",
    )
    p.add_argument("--no-plots", action="store_true", help="write the results and the metrics only")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_drive)


def cmd_animate(args: argparse.Namespace) -> int:
    """``fdsc animate``: the platform moving, from a results CSV with the plant's outputs."""
    from fdsc_apps.animate import animate

    if Path(args.results).suffix.lower() == ".csv":  # a CSV must be text; an HDF5 file is read by h5py
        _check_text_file(args.results)
    out = animate(args.results, args.output, **{name: getattr(args, name) for name in ANIMATION_OPTIONS})
    print(
        f"wrote {out.path}: {out.frames} frames at {out.fps:g} fps, t = {out.start:g} .. {out.stop:g} s "
        f"(every {out.every} rows)"
    )
    return 0


def _add_animate(sub: Any) -> None:
    p = sub.add_parser(
        "animate",
        help="a 3D animation of the platform (turntable, pistons, panel) from a results CSV",
        description="Draw the turntable, the pistons and the panel from the plant's outputs l1, l2, l3, gamma "
        "of any results CSV (fdsc run, paper, drive), with the time and the main cues on each frame.",
    )
    p.add_argument(
        "results",
        help="results file (.csv or .h5) with the columns plant.l1, plant.l2, plant.l3, plant.gamma",
    )
    p.add_argument(
        "--output", "-o", required=True, help="animation file: .gif, or .mp4 when ffmpeg is on PATH"
    )
    p.add_argument("--fps", type=_positive_int, default=20, help="frames per second (default 20)")
    p.add_argument("--start", type=float, help="first time shown [s] (default: the first row)")
    p.add_argument("--stop", type=float, help="last time shown [s] (default: the last row)")
    p.add_argument(
        "--every",
        type=_positive_int,
        help="use every n-th row (default: the stride that plays the run in real time at --fps)",
    )
    p.add_argument("--instance", default="plant", help="instance name of the platform (default plant)")
    p.add_argument("--dpi", type=_positive_int, default=80, help="resolution (default 80: 512 x 448 pixels)")
    p.set_defaults(func=cmd_animate)


class _ReportedInTheError(logging.Filter):
    """Drops an FMU's error messages from the log output: the master raises on every FMU error and its
    error line, which the command prints, carries the FMU's message; printed as it comes too, one mistake
    would read twice. Warnings and ``--debug`` output stay."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not (record.name == "cosim.fmu" and record.levelno >= logging.ERROR)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.debug else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    if not args.debug:
        for handler in logging.getLogger().handlers:
            if not any(isinstance(f, _ReportedInTheError) for f in handler.filters):
                handler.addFilter(_ReportedInTheError())
    previous = _terminate_as_interrupt()
    try:
        return int(args.func(args))
    except _Terminated:
        print("fdsc: terminated", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print("fdsc: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        if args.debug:
            raise
        print(f"fdsc {args.command}: error: out of memory (the run or input is too large)", file=sys.stderr)
        return 1
    except (FdscError, OSError) as exc:
        if args.debug:
            raise
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"fdsc {args.command}: error: {message}", file=sys.stderr)
        result = getattr(exc, "result", None)
        if result is not None and getattr(args, "output", None):
            print(
                f"fdsc {args.command}: the {result.statistics.get('rows', len(result.rows))} rows computed "
                "before the failure are in "
                f"{args.output}",
                file=sys.stderr,
            )
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C, so that every ``finally`` and clean-up runs (the
    extracted SSP and FMU folders are removed) before the process exits with status 143."""


def _raise_terminated(signum: int, frame: Any) -> None:
    raise _Terminated()


def _terminate_as_interrupt() -> Any:
    """Install the SIGTERM handler (main thread only); return the previous one (None: not installed)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    try:
        return signal.signal(signal.SIGTERM, _raise_terminated)
    except (ValueError, OSError):
        return None


if __name__ == "__main__":
    sys.exit(main())
