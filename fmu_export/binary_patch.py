"""Repair the exit-time use-after-free in pythonfmu 0.7.0's Linux FMU binary.

Every process that loads a pythonfmu 0.7.0 FMU on Linux writes into freed heap memory when it exits:

* the library holds its ``PyState`` in a namespace-scope ``std::shared_ptr`` whose destructor is
  registered with ``__cxa_atexit`` when the library is loaded;
* it also has a destructor function, ``onLibraryUnload``, that resets the same ``shared_ptr`` again;
* std::regex gives the library ``STB_GNU_UNIQUE`` symbols, so glibc never unloads it on ``dlclose``
  (fmpy's ``freeInstance`` does not help): it stays until ``exit``, where the ``__cxa_atexit`` handlers run
  first (the control block is freed) and ``_dl_fini`` then runs ``onLibraryUnload``, which decrements a
  reference count inside the freed block.

Whether that corrupts glibc's heap depends on its layout: most runs exit cleanly, some abort with
"corrupted double-linked list" (exit status -6) after all results are written. valgrind shows it on every
run ("Invalid read of size 4 at finalizePythonInterpreter ... inside a block free'd by
__run_exit_handlers"). pythonfmu3 0.3.4 (FMI 3.0) ships the same defect (measured: the same two invalid
accesses in ``finalizePythonInterpreter``, fixed by the same one-byte repair at 0x16b80 of its binary; see
docs/fmi3.md); pythonfmu 0.7.0 is the newest release for FMI 2, and its sdist carries no C++ sources to
rebuild the library from.

The repair: ``onLibraryUnload`` becomes a plain ``ret``. Because the library is never unloaded before
``exit``, its only call ever happens after the ``shared_ptr`` destructor has released the state, so
dropping it removes the bad write and nothing else: the state is still released exactly once, by the
destructor (which, in a host without Python, also finalizes the interpreter the library started). The
patch applies only to binaries whose SHA-256 is listed in :data:`DEFECTIVE`, after checking the bytes it
replaces; any other binary is left as it is.
"""

from __future__ import annotations

import hashlib
import logging
import shutil
import struct
import tempfile
import zipfile
from pathlib import Path

from cosim.errors import BinaryPatchError

log = logging.getLogger(__name__)

#: SHA-256 of the defective binaries this module knows how to repair -> where they come from.
DEFECTIVE: dict[str, str] = {
    "4be156a552c16f30eb4395805c59855d8d4086056d0f165442565f6c5fbac0c9": "pythonfmu 0.7.0 binaries/linux64/libpythonfmu-export.so",
}
#: the library's destructor function (anonymous namespace, hence the mangled name)
EXIT_HOOK = "_ZN12_GLOBAL__N_115onLibraryUnloadEv"
#: ``endbr64`` then ``jmp rel32`` (to finalizePythonInterpreter@plt): what the hook holds before the repair
_HOOK_BYTES = bytes.fromhex("f30f1efae9")
_RET = 0xC3
#: where the FMU keeps the Linux binary
LINUX_BINARY_DIR = "binaries/linux64/"


def elf_symbol_offset(data: bytes, name: str) -> int:
    """File offset of symbol ``name`` in a 64-bit little-endian ELF image (from its ``.symtab``)."""
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise BinaryPatchError("not a 64-bit little-endian ELF file")
    (shoff,) = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]
    for sh_name, sh_type, _f, _a, sym_offset, sym_size, sh_link, _i, _al, entsize in sections:
        if sh_type != 2:  # SHT_SYMTAB
            continue
        strtab_offset = sections[sh_link][4]
        for k in range(sym_size // entsize):
            st_name, _info, _other, shndx, value, _size = struct.unpack_from(
                "<IBBHQQ", data, sym_offset + k * entsize
            )
            end = data.index(b"\0", strtab_offset + st_name)
            if data[strtab_offset + st_name : end].decode("ascii", "replace") == name:
                section = sections[shndx]
                return value - section[3] + section[4]  # sh_addr -> sh_offset
    raise BinaryPatchError(f"symbol {name} not found in the ELF symbol table")


def repair_library(data: bytes) -> bytes | None:
    """The repaired image of a defective pythonfmu library, or None when ``data`` is not one we know."""
    digest = hashlib.sha256(data).hexdigest()
    if digest not in DEFECTIVE:
        return None
    offset = elf_symbol_offset(data, EXIT_HOOK)
    if data[offset : offset + len(_HOOK_BYTES)] != _HOOK_BYTES:
        raise BinaryPatchError(
            f"{EXIT_HOOK} at offset {offset:#x} of {DEFECTIVE[digest]} holds "
            f"{data[offset : offset + 5].hex()}, expected {_HOOK_BYTES.hex()}"
        )
    patched = bytearray(data)
    patched[offset + 4] = _RET  # keep endbr64 (the hook is called indirectly by _dl_fini), then return
    return bytes(patched)


def repair_fmu(path: Path | str) -> list[str]:
    """Repair the defective Linux binaries inside the FMU archive ``path`` in place; return the members fixed."""
    path = Path(path)
    with zipfile.ZipFile(path) as archive:
        members = [(info, archive.read(info)) for info in archive.infolist()]
    fixed: list[str] = []
    rewritten = []
    for info, content in members:
        repaired = repair_library(content) if info.filename.startswith(LINUX_BINARY_DIR) else None
        if repaired is not None:
            fixed.append(info.filename)
            content = repaired
        rewritten.append((info, content))
    if not fixed:
        return fixed
    handle, temporary = tempfile.mkstemp(prefix=f".{path.stem}_", suffix=".fmu", dir=path.parent)
    try:
        with open(handle, "wb") as stream, zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED) as out:
            for info, content in rewritten:
                out.writestr(info, content)
        shutil.move(temporary, path)
    finally:
        Path(temporary).unlink(missing_ok=True)
    log.info("%s: repaired pythonfmu's exit-time use-after-free in %s", path.name, ", ".join(fixed))
    return fixed
