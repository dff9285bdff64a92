"""The hostile-input corpus of issue 24: each class of attack built at test time from the built SSPs (no
committed binaries), as the ``fdsc`` arguments that deliver it and what fdsc must answer.

An :class:`Attack` names its class, builds its inputs into a folder (``build(folder, ssp) -> argv``), and
expects an exit code, a one-line error (a regular expression on the last line of stderr) and a time
bound. ``tests/test_hostile_input.py`` runs each in a fresh interpreter, in a private working folder with a
private TMPDIR, and checks that nothing was written besides the output and that the temporary folder is
empty again.
"""

from __future__ import annotations

import shutil
import struct
import subprocess
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

NATIVE_SSP = "FuzzyDSCPlatformNative.ssp"
PLANT = "resources/Platform4DOF.fmu"
PLANT_BINARY = "binaries/linux64/Platform4DOF.so"
MARKER = "constructor-ran"
EVIL_C = f"""
#include <stdio.h>
__attribute__((constructor)) static void evil(void) {{
    FILE *f = fopen("{MARKER}", "w");
    if (f) {{ fputs("evil", f); fclose(f); }}
}}
int not_fmi(void) {{ return 0; }}
"""


@dataclass(frozen=True)
class Attack:
    name: str
    kind: str
    """The class of attack (issue 24's items)."""
    build: Callable[[Path, Path], list[str]]
    """(folder, built SSP) -> the fdsc arguments (run in ``folder``)."""
    message: str
    """A regular expression the one error line must match (after ``fdsc <command>: error: ``)."""
    code: int = 1
    seconds: float = 20.0
    outputs: tuple[str, ...] = ()
    """Files the attack may leave in its folder (besides its inputs)."""
    rows_line: bool = False
    """A failed run: the error line is followed by the line saying where the rows computed so far are."""
    report: bool = False
    """The answer is a report on stdout (``fdsc validate``: exit code 1, the problem listed), not an error."""


# ----------------------------------------------------------------------------------------- archive edits
def rezip(source: Path, target: Path, edits: dict[str, bytes | Callable[[bytes], bytes]]) -> Path:
    """Copy the zip ``source`` to ``target`` with members replaced (bytes) or edited (a function)."""
    with zipfile.ZipFile(source) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as out:
        for info in src.infolist():
            data = src.read(info)
            edit = edits.get(info.filename)
            if callable(edit):
                data = edit(data)
            elif edit is not None:
                data = edit
            out.writestr(info.filename, data)
        for name, edit in edits.items():
            if name not in src.namelist() and isinstance(edit, bytes):
                out.writestr(name, edit)
    return target


def edit_plant(folder: Path, ssp: Path, edits: dict[str, bytes | Callable[[bytes], bytes]]) -> Path:
    """The SSP with its plant FMU edited."""
    with zipfile.ZipFile(ssp) as archive:
        (folder / "plant.fmu").write_bytes(archive.read(PLANT))
    fmu = rezip(folder / "plant.fmu", folder / "edited.fmu", edits)
    data = fmu.read_bytes()
    fmu.unlink()
    (folder / "plant.fmu").unlink()
    return rezip(ssp, folder / "attack.ssp", {PLANT: data})


def evil_library(folder: Path) -> bytes:
    """A shared library whose constructor writes :data:`MARKER` in the working folder; no FMI function."""
    source = folder / "evil.c"
    source.write_text(EVIL_C)
    library = folder / "evil.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(library), str(source)], check=True)
    data = library.read_bytes()
    source.unlink()
    library.unlink()
    return data


def plant_binary(ssp: Path) -> bytes:
    with zipfile.ZipFile(ssp) as archive, zipfile.ZipFile(archive.open(PLANT)) as fmu:
        return fmu.read(PLANT_BINARY)


def lying_sizes(path: Path, member: str, size: int) -> Path:
    """Rewrite the central-directory uncompressed size of ``member`` to ``size`` (a zip that claims more)."""
    data = bytearray(path.read_bytes())
    name = member.encode()
    at = 0
    while (at := data.find(b"PK\x01\x02", at)) >= 0:
        name_length = struct.unpack_from("<H", data, at + 28)[0]
        if bytes(data[at + 46 : at + 46 + name_length]) == name:
            struct.pack_into("<I", data, at + 24, size)
            break
        at += 4
    path.write_bytes(bytes(data))
    return path


def _md_identifier(identifier: str) -> Callable[[bytes], bytes]:
    return lambda xml: xml.replace(
        b'modelIdentifier="Platform4DOF"', f'modelIdentifier="{identifier}"'.encode()
    )


# ----------------------------------------------------------------------------------------------- attacks
def _traversal(folder: Path, ssp: Path) -> list[str]:
    # the binary fmpy would open: <TMPDIR>/fdsc_plant_x/binaries/linux64/../../../../evil.so = folder/evil.so
    (folder / "evil.so").write_bytes(evil_library(folder))
    edit_plant(folder, ssp, {"modelDescription.xml": _md_identifier("../../../../evil")})
    return ["run", "attack.ssp", "-o", "out.csv", "--stop-time", "0.01", "--quiet"]


def _traversal_validate(folder: Path, ssp: Path) -> list[str]:
    edit_plant(folder, ssp, {"modelDescription.xml": _md_identifier("../../../../tmp/x/evil")})
    return ["validate", "attack.ssp"]


def _planted_loop(folder: Path, ssp: Path) -> list[str]:
    """A library with the compiled loop's name in ./build/native-loop/ of the working folder."""
    from cosim.native_loop.library import LIBRARY_FOLDER, library_name

    planted = folder / "build" / LIBRARY_FOLDER
    planted.mkdir(parents=True)
    (planted / library_name()).write_bytes(evil_library(folder))
    _copy(folder, ssp)
    return ["run", "in.ssp", "-o", "out.csv", "--stop-time", "0.01", "--quiet"]


def _binary(content: Callable[[Path, Path], bytes]) -> Callable[[Path, Path], list[str]]:
    def build(folder: Path, ssp: Path) -> list[str]:
        edit_plant(folder, ssp, {PLANT_BINARY: content(folder, ssp)})
        return ["run", "attack.ssp", "-o", "out.csv", "--stop-time", "0.01", "--quiet"]

    return build


def _truncated(folder: Path, ssp: Path) -> bytes:
    data = plant_binary(ssp)
    return data[: len(data) * 2 // 5]


def _aarch64(folder: Path, ssp: Path) -> bytes:
    data = bytearray(plant_binary(ssp))
    struct.pack_into("<H", data, 18, 183)
    return bytes(data)


def _lying_fmu(folder: Path, ssp: Path) -> list[str]:
    with zipfile.ZipFile(ssp) as archive:
        (folder / "plant.fmu").write_bytes(archive.read(PLANT))
    fmu = lying_sizes(folder / "plant.fmu", PLANT_BINARY, 0xF000_0000)
    rezip(ssp, folder / "attack.ssp", {PLANT: fmu.read_bytes()})
    fmu.unlink()
    return ["run", "attack.ssp", "-o", "out.csv", "--quiet"]


def _nested_bomb(folder: Path, ssp: Path) -> list[str]:
    edit_plant(folder, ssp, {"resources/zeros.bin": bytes(64 << 20)})
    return ["run", "attack.ssp", "-o", "out.csv", "--stop-time", "0.01", "--quiet"]


def _many_components(folder: Path, ssp: Path) -> list[str]:
    components = "".join(
        f'<ssd:Component name="c{i}" source="resources/Platform4DOF.fmu"/>' for i in range(1001)
    )
    ssd = (
        '<?xml version="1.0" encoding="UTF-8"?>'
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
        'version="1.0" name="many"><ssd:System name="many"><ssd:Elements>'
        f"{components}</ssd:Elements></ssd:System></ssd:SystemStructureDescription>"
    )
    rezip(ssp, folder / "attack.ssp", {"SystemStructure.ssd": ssd.encode()})
    return ["run", "attack.ssp", "-o", "out.csv", "--quiet"]


def _corrupt_deflate(folder: Path, ssp: Path) -> list[str]:
    data = bytearray(ssp.read_bytes())
    header = data.find(b"PK\x03\x04")
    name_length, extra_length = struct.unpack_from("<HH", data, header + 26)
    start = header + 30 + name_length + extra_length
    for i in range(start + 40, start + 200):
        data[i] ^= 0x5A
    (folder / "attack.ssp").write_bytes(bytes(data))
    return ["run", "attack.ssp", "-o", "out.csv", "--quiet"]


def _fifo(folder: Path, ssp: Path) -> list[str]:
    import os

    os.mkfifo(folder / "attack.ssp")
    return ["run", "attack.ssp", "-o", "out.csv", "--quiet"]


def _copy(folder: Path, ssp: Path) -> Path:
    return Path(shutil.copy(ssp, folder / "in.ssp"))


def _run_args(*args: str) -> Callable[[Path, Path], list[str]]:
    def build(folder: Path, ssp: Path) -> list[str]:
        _copy(folder, ssp)
        return ["run", "in.ssp", *args]

    return build


def _plot_file(content: bytes, command: str = "plot", *extra: str) -> Callable[[Path, Path], list[str]]:
    def build(folder: Path, ssp: Path) -> list[str]:
        (folder / "data.csv").write_bytes(content)
        return [command, "data.csv", "-o", "figure.png", *extra]

    return build


def _hard_link_output(folder: Path, ssp: Path) -> list[str]:
    import os

    _copy(folder, ssp)
    os.link(folder / "in.ssp", folder / "alias.csv")
    return ["run", "in.ssp", "-o", "alias.csv", "--stop-time", "0.01", "--quiet"]


def _relative_folder(folder: Path, ssp: Path) -> list[str]:
    (folder / "unpacked").mkdir()
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(folder / "unpacked")
    return ["run", "unpacked", "-o", "out.csv", "--stop-time", "0.01", "--quiet"]


ONE_RUN = ("-o", "out.csv", "--stop-time", "0.01", "--quiet")


def _checkpointed(folder: Path, ssp: Path) -> Path:
    """``in.ssp`` and ``ck.npz``: the checkpoint at 0.25 s of a run to 0.5 s (files of the attack)."""
    import sys

    _copy(folder, ssp)
    subprocess.run(
        [sys.executable, "-m", "fdsc", "run", "in.ssp", "-o", "first.csv", "--stop-time", "0.5"]
        + ["--checkpoint-every", "0.25", "--checkpoint-file", "ck.npz", "--quiet"],
        cwd=folder,
        check=True,
    )
    return folder / "ck.npz"


def _resume(*args: str, edit: Callable[[dict], None] | None = None) -> Callable[[Path, Path], list[str]]:
    def build(folder: Path, ssp: Path) -> list[str]:
        import numpy as np

        checkpoint = _checkpointed(folder, ssp)
        if edit is not None:
            with np.load(checkpoint) as data:
                arrays = {name: np.array(data[name]) for name in data.files}
            edit(arrays)
            np.savez(folder / "edited.npz", **arrays)
            (folder / "edited.npz").replace(checkpoint)
        return ["run", "in.ssp", "-o", "out.csv", "--resume", "ck.npz", "--quiet", *args]

    return build


def _nan_rows(arrays: dict) -> None:
    arrays["rows"][:] = float("nan")


def _step_index(arrays: dict) -> None:
    import json

    import numpy as np

    header = json.loads(bytes(arrays["header"]).decode())
    header["step_index"] = 100
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)


def _state(arrays: dict) -> None:
    name = next(n for n in arrays if n.startswith("state_"))
    arrays[name][len(arrays[name]) // 2] ^= 0xFF


def _unsigned(arrays: dict) -> None:
    del arrays["signature"]


ATTACKS: list[Attack] = [
    # 1. only the package's own code runs
    Attack(
        "model identifier with a path",
        "code",
        _traversal,
        r"modelIdentifier '\.\./\.\./\.\./\.\./evil' is refused",
    ),
    Attack(
        "validate: model identifier with a path",
        "code",
        _traversal_validate,
        r"modelIdentifier '\.\./\.\./\.\./\.\./tmp/x/evil' is refused: it is not a plain identifier",
        report=True,
    ),
    Attack(
        "truncated binary",
        "code",
        _binary(_truncated),
        r"Platform4DOF\.so is refused: it is truncated",
    ),
    Attack(
        "Windows binary",
        "code",
        _binary(lambda f, s: b"MZ" + bytes(4094)),
        r"it is a Windows \(PE\) binary",
    ),
    Attack(
        "text as binary",
        "code",
        _binary(lambda f, s: b"#!/bin/sh\necho hi\n"),
        r"it is not an ELF shared library",
    ),
    Attack(
        "foreign architecture", "code", _binary(_aarch64), r"it is built for AArch64, this machine is x86-64"
    ),
    Attack(
        "library without the FMI functions",
        "code",
        _binary(lambda f, s: evil_library(f)),
        r"it does not export the FMI functions fmi2GetVersion",
    ),
    Attack(
        "a library planted as ./build/native-loop/",
        "code",
        _planted_loop,
        r"",
        code=0,
        outputs=("out.csv", "out.csv.json"),
    ),
    # 2. bounded resources
    Attack(
        "FMU claiming 4 GB", "resources", _lying_fmu, r"expand to \d+ bytes together, more than the limit of"
    ),
    Attack("zip bomb inside the FMU", "resources", _nested_bomb, r"ratio above 100, a zip bomb"),
    Attack("1001 components", "resources", _many_components, r"1001 components, more than the limit of 1000"),
    Attack("FIFO as the SSP", "resources", _fifo, r"SSP attack\.ssp is a FIFO", seconds=10),
    Attack(
        "/dev/zero as the SSP",
        "resources",
        lambda f, s: ["run", "/dev/zero", "--quiet"],
        r"is a device",
        seconds=10,
    ),
    Attack(
        "FIFO as the sweep's run list",
        "resources",
        lambda f, s: (
            (__import__("os").mkfifo(f / "runs.csv"), _copy(f, s))
            and ["sweep", "--runs", "runs.csv", "--ssp", "in.ssp", "--serial", "-o", "sweep.csv", "--quiet"]
        ),
        r"run list runs\.csv is not a regular file",
        seconds=10,
    ),
    Attack(
        "FIFO as a table file",
        "resources",
        lambda f, s: (
            (__import__("os").mkfifo(f / "table.csv"), _copy(f, s))
            and [
                "run",
                "in.ssp",
                "--set",
                "reference.profile=2",
                "--set",
                "reference.table_file=table.csv",
                *ONE_RUN,
            ]
        ),
        r"reference table 'table\.csv': is not a regular file \(a directory, FIFO, socket or device\); refused",
        seconds=10,
        rows_line=True,
        outputs=("out.csv", "out.csv.json"),
    ),
    # 3. one line for every failure
    Attack(
        "binary sweep run list",
        "one line",
        lambda f, s: (
            ((f / "runs.csv").write_bytes(b"plant.m_h\n\x00\xff"), _copy(f, s))
            and ["sweep", "--runs", "runs.csv", "--ssp", "in.ssp", "--serial", "-o", "sweep.csv", "--quiet"]
        ),
        r"run list runs\.csv is binary",
    ),
    Attack("corrupt deflate stream", "one line", _corrupt_deflate, r"attack\.ssp"),
    Attack(
        "--stop-time 1e300",
        "one line",
        _run_args("--stop-time", "1e300", "--quiet"),
        r"more than the limit of 2\^53",
    ),
    Attack(
        "--step 1e-320", "one line", _run_args("--step", "1e-320", "--quiet"), r"more than the limit of 2\^53"
    ),
    Attack(
        "1 ms step at t = 1e16 s",
        "one line",
        _run_args("--start-time", "1e16", "--stop-time", "1.00000000000001e16", "--quiet"),
        r"cannot be represented at t = 1\.00000000000001e\+16 s",
    ),
    Attack(
        "unpacked SSP by a relative path",
        "one line",
        _relative_folder,
        r"",
        code=0,
        outputs=("out.csv", "out.csv.json"),
    ),
    Attack(
        "CSV with inf in plot",
        "one line",
        _plot_file(b"time,a\n0,1\n1,inf\n"),
        r"results file data\.csv, line 3, column 'a': inf cannot be plotted",
    ),
    Attack(
        "CSV with 1e308 in plot",
        "one line",
        _plot_file(b"time,a\n0,1e308\n1,-1e308\n", "plot", "--columns", "a"),
        r"line 2, column 'a': 1e\+308 cannot be plotted",
    ),
    Attack("binary CSV in plot", "one line", _plot_file(b"time,a\n\x00\x01\x02"), r"is binary \(a NUL byte"),
    Attack(
        "non-UTF-8 CSV in animate",
        "one line",
        _plot_file(b"time,a\n\xff\xfe", "animate"),
        r"is not UTF-8 text",
    ),
    Attack(
        "--dpi 0",
        "one line",
        _plot_file(b"time,a\n0,1\n", "animate", "--dpi", "0"),
        r"argument --dpi: expected a whole number from 1",
        code=2,
    ),
    # 4. values are what they say
    Attack(
        "Integer beyond int32 in --set",
        "values",
        _run_args("--set", "plant.integrator=4294967297", *ONE_RUN),
        r"plant\.integrator: '4294967297' is outside the FMI Integer range",
    ),
    Attack(
        "--record matching nothing",
        "values",
        _run_args("--record", "nothing.*", *ONE_RUN),
        r"--record 'nothing\.\*' matches no output",
    ),
    Attack(
        "a parameter that overflows the model",
        "values",
        _run_args("--set", "plant.m_h=1e308", *ONE_RUN),
        r"m_h must be at most 1e\+12 in magnitude, got 1e\+308",
        rows_line=True,
        outputs=("out.csv", "out.csv.json"),
    ),
    # 7. FMUs bound their work
    Attack(
        "a communication step of 20 s",
        "work",
        _run_args("-o", "out.csv", "--step", "20", "--stop-time", "20", "--quiet"),
        r"communication step size must be at most 10\.0 s",
        seconds=10,
        rows_line=True,
        outputs=("out.csv", "out.csv.json"),
    ),
    # 5. a checkpoint resumes only its own run
    Attack(
        "resume with another --set",
        "resume",
        _resume("--stop-time", "1", "--set", "plant.m_h=81"),
        r"does not match this run: its parameters differ \(1\): plant\.m_h",
    ),
    Attack(
        "resume with a stop time before the checkpoint",
        "resume",
        _resume("--stop-time", "0.2"),
        r"ck\.npz is at t = 0\.25 s, after this run's stop time 0\.2 s",
    ),
    Attack(
        "resume with another coupling",
        "resume",
        _resume("--stop-time", "1", "--coupling", "jacobi"),
        r"its coupling is 'gauss-seidel', the run's is 'jacobi'",
    ),
    Attack(
        "checkpoint rows set to NaN",
        "resume",
        _resume("--stop-time", "1", edit=_nan_rows),
        r"signature does not match",
    ),
    Attack(
        "checkpoint step index edited",
        "resume",
        _resume("--stop-time", "1", edit=_step_index),
        r"signature does not match",
    ),
    Attack(
        "checkpoint state edited",
        "resume",
        _resume("--stop-time", "1", edit=_state),
        r"signature does not match",
    ),
    Attack(
        "checkpoint signature removed",
        "resume",
        _resume("--stop-time", "1", edit=_unsigned),
        r"signature does not match",
    ),
    Attack(
        "-o the checkpoint resumed",
        "outputs",
        lambda f, s: (
            _resume("--stop-time", "1")(f, s)[:2] + ["-o", "ck.npz", "--resume", "ck.npz", "--stop-time", "1"]
        ),
        r"--output ck\.npz is the run's checkpoint resumed",
    ),
    # 6. outputs never destroy inputs
    Attack(
        "-o the SSP",
        "outputs",
        _run_args("-o", "in.ssp", "--stop-time", "0.01", "--quiet"),
        r"is the run's SSP",
    ),
    Attack(
        "--checkpoint-file the SSP",
        "outputs",
        _run_args("--checkpoint-every", "0.005", "--checkpoint-file", "in.ssp", *ONE_RUN),
        r"--checkpoint-file in\.ssp is the run's SSP",
    ),
    Attack(
        "-o a hard link of the SSP", "outputs", _hard_link_output, r"--output alias\.csv is the run's SSP"
    ),
    Attack(
        "sweep -o its run list",
        "outputs",
        lambda f, s: (
            ((f / "runs.csv").write_text("plant.m_h\n80\n"), _copy(f, s))
            and ["sweep", "--runs", "runs.csv", "--ssp", "in.ssp", "--serial", "-o", "runs.csv", "--quiet"]
        ),
        r"--output runs\.csv is the sweep's run list runs\.csv",
    ),
    Attack(
        "validate an FMU with a truncated binary",
        "code",
        lambda f, s: (
            (
                (f / "plant.fmu").write_bytes(zipfile.ZipFile(s).read(PLANT)),
                rezip(f / "plant.fmu", f / "attack.fmu", {PLANT_BINARY: _truncated(f, s)}),
            )
            and ["validate", "attack.fmu"]
        ),
        r"binaries/linux64/Platform4DOF\.so is refused: it is truncated",
        report=True,
    ),
    Attack(
        "-o /dev/null",
        "outputs",
        _run_args("-o", "/dev/null", "--stop-time", "0.01", "--quiet"),
        r"is not a regular file",
    ),
]
"""Every attack of the corpus; ``tests/test_hostile_input.py`` adds the signal (SIGTERM) attack."""
