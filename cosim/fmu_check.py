"""What an FMU must be before fdsc loads any of its code: names that stay plain identifiers, and a binary
that is a shared library of this machine, complete, and exporting the FMI functions.

FMI 2.0 and 3.0 require ``modelIdentifier`` to be a C identifier (it names the binary
``binaries/<platform>/<modelIdentifier><ext>`` and prefixes its functions); fdsc refuses any other, so an
FMU cannot make the loader open a file outside its own folder (``../../tmp/x/evil``). The binary is read
in Python and checked before ``dlopen``: the ELF magic, 64-bit/byte order/machine of this process, every
loaded segment and the section table inside the file (a truncated library is mapped past its end and
dies of SIGBUS in the loader otherwise), and the FMI functions in its dynamic symbol table. No new
dependency: the ELF structures are parsed with :mod:`struct`.
"""

from __future__ import annotations

import platform
import re
import struct
import sys
import zipfile
from pathlib import Path

import fmpy

from .errors import SystemDefinitionError
from .paths import regular_file_problem

IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
MAX_IDENTIFIER_LENGTH = 200
"""Longest ``modelIdentifier`` accepted (it becomes a file name)."""
MAX_BINARY_BYTES = 256 << 20
"""Largest FMU binary fdsc reads and loads [bytes]."""

REQUIRED_SYMBOLS = {
    "2": (
        "fmi2GetVersion",
        "fmi2Instantiate",
        "fmi2FreeInstance",
        "fmi2SetupExperiment",
        "fmi2EnterInitializationMode",
        "fmi2ExitInitializationMode",
        "fmi2Terminate",
        "fmi2DoStep",
        "fmi2GetReal",
        "fmi2SetReal",
    ),
    "3": (
        "fmi3GetVersion",
        "fmi3InstantiateCoSimulation",
        "fmi3FreeInstance",
        "fmi3EnterInitializationMode",
        "fmi3ExitInitializationMode",
        "fmi3Terminate",
        "fmi3DoStep",
        "fmi3GetFloat64",
        "fmi3SetFloat64",
    ),
}
"""The FMI functions a co-simulation binary must export (per major FMI version)."""

ELF_MACHINES = {
    "x86_64": 62,
    "amd64": 62,
    "aarch64": 183,
    "arm64": 183,
    "i386": 3,
    "i686": 3,
    "armv7l": 40,
    "riscv64": 243,
    "ppc64le": 21,
    "s390x": 22,
}
MACHINE_NAMES = {
    62: "x86-64",
    183: "AArch64",
    3: "i386",
    40: "ARM",
    243: "RISC-V",
    21: "PowerPC64",
    22: "s390x",
}


class BinaryError(SystemDefinitionError):
    """An FMU's binary is not a loadable shared library of this machine with the FMI functions."""


def identifier_problem(name: object) -> str | None:
    """Why ``name`` is not a plain identifier (None when it is one)."""
    if not isinstance(name, str) or not name:
        return "it is empty"
    if len(name) > MAX_IDENTIFIER_LENGTH:
        return f"it is {len(name)} characters long, more than the limit of {MAX_IDENTIFIER_LENGTH}"
    if not IDENTIFIER.match(name):
        return "it is not a plain identifier (letters, digits, '_', not starting with a digit; no path)"
    return None


def check_model_identifier(name: object, where: str) -> str:
    """``name`` when it is a valid ``modelIdentifier``, else :class:`SystemDefinitionError` naming ``where``."""
    problem = identifier_problem(name)
    if problem is not None:
        raise SystemDefinitionError(f"{where}: modelIdentifier {name!r} is refused: {problem}")
    assert isinstance(name, str)
    return name


def binary_member(fmi_version: str, model_identifier: str) -> str:
    """The archive member of this platform's binary (FMI 2.0: ``binaries/linux64/``, FMI 3.0:
    ``binaries/x86_64-linux/``)."""
    folder = fmpy.platform_tuple if fmi_version.startswith("3") else fmpy.platform
    return f"binaries/{folder}/{model_identifier}{fmpy.sharedLibraryExtension}"


def _machine() -> int | None:
    return ELF_MACHINES.get(platform.machine().lower())


def binary_problem(data: bytes, fmi_version: str) -> str | None:
    """Why ``data`` is not a shared library this process can load with the FMI functions (None: it is)."""
    if not sys.platform.startswith("linux"):
        return None  # the checks below are those of ELF; other systems load with their own checks
    size = len(data)
    if data[:2] == b"MZ":
        return "it is a Windows (PE) binary, not an ELF shared library of this machine"
    if data[:4] in (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe", b"\xca\xfe\xba\xbe"):
        return "it is a macOS (Mach-O) binary, not an ELF shared library of this machine"
    if size < 64 or data[:4] != b"\x7fELF":
        return f"it is not an ELF shared library ({size} bytes, no ELF header)"
    bits = struct.calcsize("P") * 8
    elf_class, elf_data = data[4], data[5]
    if elf_class != (2 if bits == 64 else 1):
        return f"it is a {64 if elf_class == 2 else 32}-bit library, this process is {bits}-bit"
    little = sys.byteorder == "little"
    if elf_data != (1 if little else 2):
        return "its byte order is not this machine's"
    e = "<" if little else ">"
    if bits == 64:
        header = struct.unpack_from(e + "HHIQQQIHHHHHH", data, 16)
    else:
        header = struct.unpack_from(e + "HHIIIIIHHHHHH", data, 16)
    e_type, e_machine, _, _, e_phoff, e_shoff, _, _, e_phentsize, e_phnum, e_shentsize, e_shnum, _ = header
    if e_type != 3:
        return f"it is not a shared library (ELF type {e_type})"
    expected = _machine()
    if expected is not None and e_machine != expected:
        return (
            f"it is built for {MACHINE_NAMES.get(e_machine, f'machine {e_machine}')}, this machine is "
            f"{MACHINE_NAMES.get(expected, platform.machine())}"
        )
    if e_phoff + e_phnum * e_phentsize > size or e_phnum == 0:
        return f"it is truncated ({size} bytes): its program headers end beyond the file"
    for i in range(e_phnum):
        offset = e_phoff + i * e_phentsize
        if bits == 64:
            p_type, _, p_offset, _, _, p_filesz, _, _ = struct.unpack_from(e + "IIQQQQQQ", data, offset)
        else:
            p_type, p_offset, _, _, p_filesz, _, _, _ = struct.unpack_from(e + "IIIIIIII", data, offset)
        if p_type == 1 and p_offset + p_filesz > size:
            return f"it is truncated ({size} bytes): a loaded segment ends at byte {p_offset + p_filesz}"
    if e_shoff == 0 or e_shnum == 0 or e_shoff + e_shnum * e_shentsize > size:
        return f"it is truncated or stripped ({size} bytes): no complete section table"
    sections = []
    for i in range(e_shnum):
        offset = e_shoff + i * e_shentsize
        if bits == 64:
            _, sh_type, _, _, sh_offset, sh_size, sh_link, _, _, sh_entsize = struct.unpack_from(
                e + "IIQQQQIIQQ", data, offset
            )
        else:
            _, sh_type, _, _, sh_offset, sh_size, sh_link, _, _, sh_entsize = struct.unpack_from(
                e + "IIIIIIIIII", data, offset
            )
        sections.append((sh_type, sh_offset, sh_size, sh_link, sh_entsize))
    exported: set[str] = set()
    for sh_type, sh_offset, sh_size, sh_link, sh_entsize in sections:
        if sh_type != 11:  # SHT_DYNSYM
            continue
        if sh_offset + sh_size > size or sh_link >= len(sections) or sh_entsize == 0:
            return f"it is truncated ({size} bytes): its dynamic symbol table ends beyond the file"
        _, str_offset, str_size, _, _ = sections[sh_link]
        if str_offset + str_size > size:
            return f"it is truncated ({size} bytes): its dynamic string table ends beyond the file"
        strings = data[str_offset : str_offset + str_size]
        for k in range(sh_size // sh_entsize):
            offset = sh_offset + k * sh_entsize
            if bits == 64:
                st_name, st_info, st_other, st_shndx = struct.unpack_from(e + "IBBH", data, offset)
            else:
                st_name, _, _, st_info, st_other, st_shndx = struct.unpack_from(e + "IIIBBH", data, offset)
            if st_shndx == 0 or (st_info >> 4) not in (1, 2) or (st_other & 3) not in (0, 3):
                continue
            end = strings.find(b"\0", st_name)
            if st_name < len(strings) and end > st_name:
                exported.add(strings[st_name:end].decode("latin-1"))
    required = REQUIRED_SYMBOLS.get(fmi_version[:1], ())
    missing = [name for name in required if name not in exported]
    if missing:
        return f"it does not export the FMI functions {', '.join(missing)}"
    return None


def check_binary_file(path: Path | str, fmi_version: str, where: str) -> None:
    """Refuse (:class:`BinaryError`, one line naming ``where``) the extracted binary ``path`` unless it is
    a regular file, at most :data:`MAX_BINARY_BYTES`, and passes :func:`binary_problem`."""
    path = Path(path)
    problem = regular_file_problem(path, MAX_BINARY_BYTES, link=True)
    if problem == "missing":
        raise BinaryError(f"{where}: no binary {path.name} for this platform in the FMU")
    if problem is not None:
        raise BinaryError(f"{where}: binary {path.name} is {problem}")
    problem = binary_problem(path.read_bytes(), fmi_version)
    if problem is not None:
        raise BinaryError(f"{where}: binary {path.name} is refused: {problem}")


def archive_problems(path: Path | str, fmi_version: str, model_identifier: object) -> list[str]:
    """The problems :func:`check_model_identifier` and :func:`binary_problem` find in the FMU archive
    ``path`` (its binary for this platform read from the archive, not extracted); empty when none."""
    problem = identifier_problem(model_identifier)
    if problem is not None:
        return [f"{path}: modelIdentifier {model_identifier!r} is refused: {problem}"]
    assert isinstance(model_identifier, str)
    member = binary_member(fmi_version, model_identifier)
    try:
        with zipfile.ZipFile(path) as archive:
            try:
                info = archive.getinfo(member)
            except KeyError:
                return []  # no binary for this platform: fmpy's validation and the loader say so
            if info.file_size > MAX_BINARY_BYTES:
                return [
                    f"{path}: {member} is {info.file_size} bytes, more than the limit of {MAX_BINARY_BYTES}"
                ]
            data = archive.read(info)
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, zipfile.LargeZipFile) as exc:
        return [f"{path}: cannot read the FMU archive: {exc}"]
    except Exception as exc:  # noqa: BLE001 - zlib errors of a corrupt deflate stream
        return [f"{path}: cannot read {member}: {exc}"]
    problem = binary_problem(data, fmi_version)
    return [] if problem is None else [f"{path}: {member} is refused: {problem}"]
