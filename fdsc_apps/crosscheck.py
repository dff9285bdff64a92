"""The compatibility report of the native FMUs in the layout of the FMI cross-check (fmi-cross-check).

``fdsc crosscheck --dest DIR`` writes, for every native FMU, FMI version (2.0, 3.0) and platform its FMUs
carry a binary for::

    fmus/<2.0|3.0>/cs/<platform>/fdsc/<version>/<Model>/<Model>.fmu, _ref.csv (at most ten variables),
        _in.csv (where the FMU has inputs), _ref.opt, README.md
    results/<2.0|3.0>/cs/<platform>/<importer>/<importer version>/fdsc/<version>/<Model>/
        passed (with <Model>_out.csv) | failed | rejected (each with a README.md saying why)

then imports each FMU with the importers available here: fmpy (``fmpy.simulate_fmu`` with the input file),
the C hosts of ``tests/c_host`` built for each platform (``host.c`` FMI 2.0; ``native_host3.c`` FMI 3.0,
which feeds no inputs: FMUs without inputs only), run natively, under ``qemu-aarch64`` and under wine; and,
for the FMUs without inputs, our master (``cosim.master``), OSP libcosim (libcosimpy, FMI 2.0) and Ecos
(ecospy). A result passes when fmpy's cross-check validator (``fmpy.cross_check.validate_result``) finds no
problem against the reference; the reference is fmpy's run on x86_64-linux.

The signals: 2 s at 1 ms; the inputs of the controller and the plant are the closed paper loop's (our
master on the native FMUs), those of the motion cueing the vehicle manoeuvre's outputs; ``_in.csv`` holds
them every 10 ms (importers interpolate linearly), ``_ref.csv`` and ``_out.csv`` every 1 ms.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Callable
from importlib.metadata import version
from pathlib import Path

import fmpy
import numpy as np
from fmpy.cross_check import validate_result

from cosim.master import System, simulate
from fmu_export.native_build import HOST_PLATFORM, PLATFORMS, Platform, build_native_fmus, missing_reason
from fmu_export.recipes import FMU_NAMES
from fmu_support.recipe import ROOT

from .scenario import CONNECTIONS, paper_system

STOP_TIME = 2.0
STEP = 1e-3
INPUT_INTERVAL = 1e-2
MAX_VARIABLES = 10
HOSTS = ROOT / "tests" / "c_host"
FOLDERS = {"2.0": {p.name: p.fmi2_folder for p in PLATFORMS}, "3.0": {p.name: p.name for p in PLATFORMS}}


def _fdsc_version() -> str:
    try:
        return version("fdsc")
    except Exception:  # noqa: BLE001 - a checkout that is not installed
        return "0"


def _write_csv(path: Path, names: list[str], rows: np.ndarray) -> None:
    lines = [",".join(["time", *(f'"{n}"' if "," in n else n for n in names)])]
    lines += [",".join(repr(float(x)) for x in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def _variables(fmu: Path) -> tuple[list[str], list[str]]:
    """The Real (Float64) inputs and the first :data:`MAX_VARIABLES` Real outputs of an FMU."""
    description = fmpy.read_model_description(str(fmu))
    real = ("Real", "Float64")
    inputs = [v.name for v in description.modelVariables if v.causality == "input" and v.type in real]
    outputs = [v.name for v in description.modelVariables if v.causality == "output" and v.type in real]
    return inputs, outputs[:MAX_VARIABLES]


def _input_signals(fmu_dir: Path) -> dict[str, np.ndarray]:
    """name -> structured input array (time every :data:`INPUT_INTERVAL`) for the FMUs with inputs."""
    loop = simulate(paper_system(fmu_dir), stop_time=STOP_TIME, step=STEP)
    times = np.arange(0, round(STOP_TIME / INPUT_INTERVAL) + 1) * INPUT_INTERVAL
    sources = {target: source for source, target in CONNECTIONS}
    instances = {"controller": "FuzzyDSCController", "plant": "Platform4DOF"}
    vehicle = fmpy.simulate_fmu(
        str(fmu_dir / "VehicleManoeuvre.fmu"), stop_time=STOP_TIME, step_size=STEP, output_interval=STEP
    )
    signals = {}
    for instance, model in instances.items():
        inputs, _ = _variables(fmu_dir / f"{model}.fmu")
        starts = {
            v.name: v.start for v in fmpy.read_model_description(str(fmu_dir / f"{model}.fmu")).modelVariables
        }
        columns = {}
        for n in inputs:  # a connected input from its source, an unconnected one at its start value
            source = sources.get(f"{instance}.{n}", f"{instance}.{n}")
            if source in loop.columns:
                columns[n] = np.interp(times, loop.time, loop[source])
            else:
                columns[n] = np.full(len(times), float(starts[n] or 0.0))
        signals[model] = _structured(times, columns)
    inputs, _ = _variables(fmu_dir / "MotionCueing.fmu")
    columns = {n: np.interp(times, vehicle["time"], vehicle[n]) for n in inputs}
    signals["MotionCueing"] = _structured(times, columns)
    return signals


def _structured(times: np.ndarray, columns: dict[str, np.ndarray]) -> np.ndarray:
    array = np.zeros(len(times), dtype=[("time", np.float64), *((n, np.float64) for n in columns)])
    array["time"] = times
    for name, values in columns.items():
        array[name] = values
    return array


def _as_rows(array: np.ndarray, names: list[str]) -> np.ndarray:
    return np.column_stack([array["time"], *(array[n] for n in names)])


# ---------------------------------------------------------------------------------------------- importers
class Rejected(Exception):
    """The importer refuses this FMU (an FMI version it does not support): a ``rejected`` result."""


class NotRun(Exception):
    """The importer does not run here on this platform, or cannot feed this FMU's inputs: no result."""


def _fmpy(fmu: Path, inputs: np.ndarray | None, outputs: list[str], platform_name: str) -> np.ndarray:
    if platform_name != HOST_PLATFORM:
        raise NotRun(f"fmpy runs on {HOST_PLATFORM} here")
    result = fmpy.simulate_fmu(
        str(fmu), stop_time=STOP_TIME, step_size=STEP, output_interval=STEP, input=inputs, output=outputs
    )
    return _as_rows(result, outputs)


def _master(fmu: Path, inputs: np.ndarray | None, outputs: list[str], platform_name: str) -> np.ndarray:
    if platform_name != HOST_PLATFORM:
        raise NotRun(f"the master runs on {HOST_PLATFORM} here")
    if inputs is not None:
        raise NotRun("the master reads no input files (it connects FMUs)")
    system = System("crosscheck")
    system.add("m", fmu)
    result = simulate(system, stop_time=STOP_TIME, step=STEP)
    return np.column_stack([result.time, *(result[f"m.{n}"] for n in outputs)])


def _libcosim(fmu: Path, inputs: np.ndarray | None, outputs: list[str], platform_name: str) -> np.ndarray:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    if platform_name != HOST_PLATFORM:
        raise NotRun(f"libcosim runs on {HOST_PLATFORM} here")
    if fmpy.read_model_description(str(fmu)).fmiVersion != "2.0":
        raise Rejected("libcosim 0.11 imports FMI 1.0 and 2.0 only")
    if inputs is not None:
        raise NotRun("libcosimpy reads no input files")
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(step_size=int(round(STEP * 1e9)))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu), instance_name="m"))
    observer = CosimObserver.create_time_series(
        buffer_size=round(STOP_TIME / STEP) + 10
    )  # samples from t = 0
    execution.add_observer(observer)
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    for name in outputs:
        observer.start_time_series(index, value_reference=refs[name], variable_type=CosimVariableType.REAL)
    steps = round(STOP_TIME / STEP)
    execution.step(steps + 1)  # the sample at the stop time is recorded when the next step starts
    columns = []
    for name in outputs:
        times, _, values = observer.time_series_real_samples(
            index, refs[name], from_step=0, sample_count=steps + 2
        )  # libcosimpy 0.0.6 returns one sample fewer than asked for
        columns.append(values)
    return np.column_stack([np.array(times) * 1e-9, *columns])


def _ecos(fmu: Path, inputs: np.ndarray | None, outputs: list[str], platform_name: str) -> np.ndarray:
    from ecospy import EcosSimulation
    from ecospy.EcosSimulationStructure import EcosSimulationStructure

    if platform_name != HOST_PLATFORM:
        raise NotRun(f"Ecos runs on {HOST_PLATFORM} here")
    if inputs is not None:
        raise NotRun("ecospy reads no input files")
    structure = EcosSimulationStructure()
    structure.add_model("m", str(fmu))
    sim = EcosSimulation(structure=structure, step_size=STEP)
    sim.init()
    rows = [[0.0, *(sim.get_real(f"m::{n}") for n in outputs)]]
    for k in range(round(STOP_TIME / STEP)):
        sim.step(1)
        rows.append([(k + 1) * STEP, *(sim.get_real(f"m::{n}") for n in outputs)])
    sim.terminate()
    return np.array(rows)


def _host_path(path: Path, platform_name: str) -> str:
    return "Z:" + str(path).replace("/", "\\") if platform_name == "x86_64-windows" else str(path)


class CHosts:
    """tests/c_host's hosts built for every platform, and how to run them (qemu, a private wine prefix)."""

    def __init__(self, folder: Path, wine_env: dict[str, str] | None = None) -> None:
        self.folder = folder
        self.binaries: dict[tuple[str, str], Path] = {}
        self.env: dict[str, str] = {"PATH": os.environ.get("PATH", "/usr/bin:/bin")}
        headers = Path(fmpy.__file__).parent / "c-code"
        for target in PLATFORMS:
            if missing_reason(target) is not None or not HOSTS.is_dir():
                continue
            for source in ("host.c", "native_host3.c"):
                name = Path(source).stem + (".exe" if target.suffix == ".dll" else "")
                binary = folder / target.name / name
                binary.parent.mkdir(parents=True, exist_ok=True)
                command = [target.compiler_command(), "-std=c99", "-O2", f"-I{headers}", str(HOSTS / source)]
                if target.suffix == ".dll":
                    command += ["-D__USE_MINGW_ANSI_STDIO=1", "-o", str(binary)]
                else:
                    command += ["-o", str(binary), "-ldl"]
                if subprocess.run(command, capture_output=True).returncode == 0:
                    self.binaries[(target.name, source)] = binary
        if wine_env is not None:  # a wine prefix made already (the tests': one per session)
            self.env = dict(wine_env)
        elif shutil.which("wine"):
            self.env.update({"HOME": str(folder), "WINEPREFIX": str(folder / "wine"), "WINEDEBUG": "-all"})

    def command(self, platform_name: str, binary: Path, arguments: list[str]) -> list[str]:
        if platform_name == "aarch64-linux":
            if shutil.which("qemu-aarch64") is None:
                raise NotRun("qemu-aarch64 is not on PATH")
            return ["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu", str(binary), *arguments]
        if platform_name == "x86_64-windows":
            if shutil.which("wine") is None:
                raise NotRun("wine is not on PATH")
            return ["wine", str(binary), *arguments]
        return [str(binary), *arguments]

    def run(self, fmu: Path, inputs: np.ndarray | None, outputs: list[str], platform_name: str) -> np.ndarray:
        description = fmpy.read_model_description(str(fmu))
        target = next(p for p in PLATFORMS if p.name == platform_name)
        three = description.fmiVersion == "3.0"
        source = "native_host3.c" if three else "host.c"
        binary = self.binaries.get((platform_name, source))
        if binary is None:
            raise NotRun(f"no C host for {platform_name} (compiler or tests/c_host missing)")
        if three and inputs is not None:
            raise NotRun("native_host3 feeds no inputs from a file")
        with tempfile.TemporaryDirectory(prefix="fdsc_xc_", dir=self.folder) as name:
            unzipped = Path(name)
            with zipfile.ZipFile(fmu) as archive:
                archive.extractall(unzipped)
            identifier = fmu.stem
            library = unzipped / "binaries" / FOLDERS[description.fmiVersion][platform_name]
            library = library / f"{identifier}{target.suffix}"
            variables = {v.name: v.valueReference for v in description.modelVariables}
            resources = _host_path(unzipped / "resources", platform_name)
            steps = round(STOP_TIME / STEP)
            if three:
                slash = "\\" if platform_name == "x86_64-windows" else "/"
                plan = unzipped / "plan.txt"
                lines = [f"fmu {_host_path(library, platform_name)} {resources}{slash} {description.guid} m"]
                lines += [f"record 0 {variables[n]}" for n in outputs]
                lines.append(f"run {steps} {STEP!r}")
                plan.write_text("\n".join(lines) + "\n")
                arguments = [_host_path(plan, platform_name)]
            else:
                uri = "file:///" + resources.lstrip("/").replace("\\", "/")
                input_names = list(inputs.dtype.names or ())[1:] if inputs is not None else []
                arguments = [
                    _host_path(library, platform_name),
                    uri,
                    description.guid,
                    str(steps),
                    repr(STEP),
                ]
                arguments += [",".join(str(variables[n]) for n in input_names) or "-"]
                arguments += [",".join(str(variables[n]) for n in outputs)]
                if inputs is not None:
                    times = np.arange(steps) * STEP
                    per_step = np.column_stack(
                        [np.interp(times, inputs["time"], inputs[n]) for n in input_names]
                    )
                    input_file = unzipped / "inputs.txt"
                    input_file.write_text(
                        "\n".join(" ".join(repr(float(x)) for x in row) for row in per_step)
                    )
                    arguments.append(_host_path(input_file, platform_name))
            if (
                platform_name == "x86_64-windows"
                and not Path(self.env.get("WINEPREFIX", self.folder / "wine")).is_dir()
            ):
                subprocess.run(["wine", "wineboot", "-i"], capture_output=True, timeout=180, env=self.env)
            done = subprocess.run(
                self.command(platform_name, binary, arguments),
                capture_output=True,
                text=True,
                timeout=300,
                env=self.env if platform_name == "x86_64-windows" else {},
            )
            if done.returncode != 0:
                raise RuntimeError(f"the C host failed (exit {done.returncode}): {done.stderr[-500:]}")
            lines = done.stdout.strip().splitlines()[1:]
            return np.array([[float(x) for x in line.split(",")] for line in lines])


# ---------------------------------------------------------------------------------------------- the report
def _importers(hosts: CHosts) -> dict[str, tuple[str, Callable[..., np.ndarray]]]:
    """importer name -> (its version, run(fmu, inputs, outputs, platform)) for the importers installed here."""
    importers: dict[str, tuple[str, Callable[..., np.ndarray]]] = {
        "FMPy": (fmpy.__version__, _fmpy),
        "fdsc": (_fdsc_version(), _master),
        "fdsc-c-host": (_fdsc_version(), hosts.run),
    }
    for module, name, run in (("libcosimpy", "libcosim", _libcosim), ("ecospy", "Ecos", _ecos)):
        try:
            importers[name] = (version(module), run)
            __import__(module)
        except Exception:  # noqa: BLE001 - not installed or its library cannot load (Ecos needs libtbb12)
            importers.pop(name, None)
    return importers


def _structured_rows(rows: np.ndarray, names: list[str]) -> np.ndarray:
    return _structured(rows[:, 0], {n: rows[:, i + 1] for i, n in enumerate(names)})


def _verdict(result: np.ndarray, reference: np.ndarray) -> str | None:

    return validate_result(result=result, reference=reference, t_start=0.0, t_stop=STOP_TIME)


def write_report(
    dest: Path | str,
    platforms: tuple[str, ...] | None = None,
    fmu_dirs: dict[str, Path] | None = None,
    wine_env: dict[str, str] | None = None,
) -> dict[tuple[str, ...], str]:
    """Build the native FMUs for ``platforms`` (default: every platform whose compiler is found; or take
    them from ``fmu_dirs``, {fmi version: folder}), write the cross-check tree into ``dest`` and import
    every FMU with every importer; return {(fmi version, platform, importer, model): 'passed' | 'failed' |
    'rejected'}. ``wine_env``: the environment of a wine prefix made already (default: a new one)."""
    dest = Path(dest)
    chosen = platforms or tuple(p.name for p in PLATFORMS if missing_reason(p) is None)
    chosen = tuple(dict.fromkeys((HOST_PLATFORM, *chosen)))
    tool_version = _fdsc_version()
    outcome: dict[tuple[str, ...], str] = {}
    with tempfile.TemporaryDirectory(prefix="fdsc_crosscheck_") as name:
        work = Path(name)
        built = dict(fmu_dirs) if fmu_dirs else {v: work / v for v in ("2.0", "3.0")}
        for fmi_version, folder in built.items():
            if not fmu_dirs:
                build_native_fmus(folder, fmi_version=fmi_version, platforms=chosen)
        signals = _input_signals(built["2.0"])
        hosts = CHosts(work / "hosts", wine_env)
        importers = _importers(hosts)
        for fmi_version, folder in built.items():
            for model in FMU_NAMES:
                fmu = folder / f"{model}.fmu"
                inputs = signals.get(model)
                input_names, outputs = _variables(fmu)
                reference = _fmpy(fmu, inputs, outputs, HOST_PLATFORM)
                for platform_name in chosen:
                    plat = FOLDERS[fmi_version][platform_name]
                    model_dir = dest / "fmus" / fmi_version / "cs" / plat / "fdsc" / tool_version / model
                    model_dir.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(fmu, model_dir / f"{model}.fmu")
                    _write_csv(model_dir / f"{model}_ref.csv", outputs, reference)
                    if inputs is not None:
                        _write_csv(model_dir / f"{model}_in.csv", input_names, _as_rows(inputs, input_names))
                    (model_dir / f"{model}_ref.opt").write_text(
                        f"StepSize,{STEP!r}\nStartTime,0.0\nStopTime,{STOP_TIME!r}\nRelTol,1e-06\n"
                        f"OutputInterval,{STEP!r}\n"
                    )
                    (model_dir / "README.md").write_text(
                        _model_readme(model, fmi_version, platform_name, inputs)
                    )
                    ref = _structured_rows(reference, outputs)
                    for importer, (importer_version, run) in importers.items():
                        result_dir = (
                            dest / "results" / fmi_version / "cs" / plat / importer / importer_version
                        )
                        result_dir = result_dir / "fdsc" / tool_version / model
                        try:
                            rows = run(fmu, inputs, outputs, platform_name)
                        except NotRun:
                            continue
                        except Rejected as why:
                            outcome[(fmi_version, platform_name, importer, model)] = "rejected"
                            _result(result_dir, "rejected", str(why))
                            continue
                        except Exception as error:  # noqa: BLE001 - the importer failed on this FMU
                            outcome[(fmi_version, platform_name, importer, model)] = "failed"
                            _result(result_dir, "failed", f"{type(error).__name__}: {error}")
                            continue
                        problem = _verdict(_structured_rows(rows, outputs), ref)
                        status = "passed" if problem is None else "failed"
                        outcome[(fmi_version, platform_name, importer, model)] = status
                        _result(
                            result_dir, status, problem or "within the cross-check's band of the reference"
                        )
                        if status == "passed":
                            _write_csv(result_dir / f"{model}_out.csv", outputs, rows)
    (dest / "README.md").write_text(_readme(outcome))
    return outcome


def _result(folder: Path, status: str, why: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for other in ("passed", "failed", "rejected"):
        (folder / other).unlink(missing_ok=True)
    (folder / status).write_text("")
    (folder / "README.md").write_text(f"{status}: {why}\n")


def _model_readme(model: str, fmi_version: str, platform_name: str, inputs: np.ndarray | None) -> str:
    source = "" if inputs is None else " Its inputs (`_in.csv`, every 10 ms, linearly interpolated) come"
    if inputs is not None:
        source += (
            " from the closed paper loop." if model != "MotionCueing" else " from the vehicle manoeuvre."
        )
    return (
        f"# {model} (fdsc, native C, FMI {fmi_version} co-simulation, {platform_name})\n\n"
        f"Exported by `fdsc crosscheck`. Reference: fmpy {fmpy.__version__} on x86_64-linux, 0-{STOP_TIME} s "
        f"at a {STEP} s communication step, default parameters.{source}\n"
    )


def _readme(outcome: dict[tuple[str, ...], str]) -> str:
    lines = [
        "# fdsc cross-check results",
        "",
        "Written by `fdsc crosscheck` (fdsc_apps/crosscheck.py). One row per importer and platform, one column",
        "per FMU; P passed, F failed, R rejected (the importer refuses the FMU), - not run (the importer does not",
        "run on that platform here, or cannot feed the FMU's inputs from _in.csv); each result's README.md says why.",
        "",
    ]
    for fmi_version in ("2.0", "3.0"):
        keys = [k for k in outcome if k[0] == fmi_version]
        models = list(dict.fromkeys(k[3] for k in keys))
        lines += [f"## FMI {fmi_version}", "", "| importer | platform | " + " | ".join(models) + " |"]
        lines.append("|---|---|" + "---|" * len(models))
        for importer, platform_name in dict.fromkeys((k[2], k[1]) for k in keys):
            cells = [outcome.get((fmi_version, platform_name, importer, m), "-")[0].upper() for m in models]
            lines.append(f"| {importer} | {platform_name} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


__all__ = ["Platform", "write_report"]
