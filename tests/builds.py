"""The FMU sets the tests run, each built once and shared by every test, pytest-xdist worker and later run.

A set is cached under ``build/test-cache/<kind>-<key>/`` (``$FDSC_TEST_CACHE`` overrides the folder), where
``key`` hashes everything the build reads: the source files of the project's packages and the SSP sources,
the compiler flags, and the versions of Python, pythonfmu, fmpy and the C compiler. A set is built behind a
file lock (one builder; the other workers wait and reuse it), into a temporary folder renamed into place
when complete, so a killed build leaves nothing half-made. Each set records a manifest of its files; a set
whose files changed since (a test that wrote into it) is rebuilt, and :func:`check_unchanged` fails the run
that changed it. Tests treat a set as read-only: copy it into ``tmp_path`` to modify it.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from importlib.metadata import version
from pathlib import Path

from filelock import FileLock

ROOT = Path(__file__).resolve().parent.parent
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=undefined", "-fno-omit-frame-pointer")
"""The sanitizer flags of the sanitized native sets (and of the ctypes test libraries)."""
KEEP = 3
"""How many sets of one kind the cache keeps (the newest by use); older ones are removed."""
_MANIFEST = ".manifest.json"
_handed_out: dict[Path, dict[str, str]] = {}


def cache_root() -> Path:
    """The folder of the cached sets."""
    return Path(os.environ.get("FDSC_TEST_CACHE") or ROOT / "build" / "test-cache")


def _source_files() -> list[Path]:
    """Every file a build reads: the project's packages (folders with ``__init__.py`` but tests and bench)
    and the SSP sources, without caches."""
    roots = {p for p in ROOT.iterdir() if (p / "__init__.py").is_file() and p.name not in ("tests", "bench")}
    files = [
        path
        for root in sorted(roots | {ROOT / "ssp"})
        for path in sorted(root.rglob("*"))
        if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".pyc", ".so")
    ]
    return files


@functools.lru_cache(maxsize=1)
def source_digest() -> str:
    """sha256 of the build inputs (file names and contents) and the tool versions."""
    digest = hashlib.sha256()
    for path in _source_files():
        digest.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    compiler = os.environ.get("CC", "gcc")
    try:
        cc = subprocess.run([compiler, "-dumpfullversion"], capture_output=True, text=True).stdout.strip()
    except OSError:
        cc = "none"
    tools = [sys.version, platform.machine(), version("pythonfmu"), version("fmpy"), compiler, cc]
    digest.update("\0".join(tools).encode())
    return digest.hexdigest()


def _manifest(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file of a set (the manifest itself left out)."""
    return {
        path.relative_to(folder).as_posix(): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(folder.rglob("*"))
        if path.is_file() and path.name != _MANIFEST
    }


def _prune(root: Path, kind: str, keep: Path) -> None:
    """Remove all but the newest :data:`KEEP` sets of ``kind`` (by last use); ``keep`` always stays."""
    others = sorted(
        (p for p in root.glob(f"{kind}-*") if p.is_dir() and p != keep and not p.name.endswith(".tmp")),
        key=lambda p: p.stat().st_mtime,
        reverse=True,
    )
    for old in others[KEEP - 1 :]:
        shutil.rmtree(old, ignore_errors=True)


def cached_set(kind: str, build: Callable[[Path], object], extra: tuple[str, ...] = ()) -> Path:
    """The folder of the set ``kind`` (built by ``build(folder)`` when missing or changed); ``extra``
    (e.g. compiler flags) is part of the key."""
    key = hashlib.sha256("\0".join([source_digest(), kind, *extra]).encode()).hexdigest()[:16]
    root = cache_root()
    root.mkdir(parents=True, exist_ok=True)
    folder = root / f"{kind}-{key}"
    with FileLock(str(folder) + ".lock"):
        manifest = folder / _MANIFEST
        if folder.is_dir():
            try:
                recorded = json.loads(manifest.read_text())
            except (OSError, ValueError):
                recorded = None
            if recorded is not None and recorded == _manifest(folder):
                os.utime(folder)
                _handed_out[folder] = recorded
                return folder
            shutil.rmtree(folder)  # incomplete or changed by a test: build it again
        partial = Path(tempfile.mkdtemp(prefix=f"{kind}-{key}.", suffix=".tmp", dir=root))
        try:
            started = time.perf_counter()
            build(partial)
            recorded = _manifest(partial)
            (partial / _MANIFEST).write_text(json.dumps(recorded, indent=0, sort_keys=True))
            os.replace(partial, folder)
            print(f"\nbuilt test set {folder.name} in {time.perf_counter() - started:.1f} s", file=sys.stderr)
        finally:
            shutil.rmtree(partial, ignore_errors=True)
        _prune(root, kind, folder)
    _handed_out[folder] = recorded
    return folder


def check_unchanged() -> list[str]:
    """The sets handed out in this process whose files a test changed (added, removed or rewritten)."""
    return [str(folder) for folder, recorded in _handed_out.items() if _manifest(folder) != recorded]


# ---------------------------------------------------------------------------------------------- the sets
def python_fmus() -> Path:
    """The pythonfmu FMUs (``fdsc build``'s fmus/ without the embedded tables)."""
    from fmu_export.build import build_fmus

    return cached_set("python", build_fmus)


def native_fmus(extra_flags: tuple[str, ...] = (), fmi_version: str = "2.0") -> Path:
    """The native FMUs of an FMI version, compiled with ``extra_flags`` (no embedded tables)."""
    from fmu_export.native_build import build_native_fmus

    kind = "native" if fmi_version == "2.0" else "fmi3"
    if extra_flags == SANITIZE:
        kind += "-sanitized"
    elif extra_flags:
        kind += "-flags"
    return cached_set(
        kind, lambda dest: build_native_fmus(dest, extra_flags, fmi_version=fmi_version), extra_flags
    )


def cross_compiler_versions() -> tuple[str, ...]:
    """The versions of the cross compilers found (part of the key of the platform sets)."""
    from fmu_export.native_build import PLATFORMS, missing_reason

    versions = []
    for target in PLATFORMS[1:]:
        if missing_reason(target) is None:
            done = subprocess.run([target.compiler, "-dumpfullversion"], capture_output=True, text=True)
            versions.append(f"{target.name} {done.stdout.strip()}")
    return tuple(versions)


def platform_fmus(fmi_version: str = "2.0") -> Path:
    """The native FMUs of an FMI version with a binary for every platform whose compiler is found, compiled
    with ``-Werror`` (no warning on any platform; the flag changes no code: x86_64-linux equals
    :func:`native_fmus` byte for byte)."""
    from fmu_export.native_build import HOST_PLATFORM, available_platforms, build_native_fmus

    found, _ = available_platforms()
    chosen = tuple(dict.fromkeys((HOST_PLATFORM, *found)))
    kind = "platforms" if fmi_version == "2.0" else "platforms-fmi3"
    return cached_set(
        kind,
        lambda dest: build_native_fmus(dest, ("-Werror",), fmi_version=fmi_version, platforms=chosen),
        (*chosen, *cross_compiler_versions()),
    )


def build_tree() -> Path:
    """What ``fdsc build`` writes: every flavour's FMUs (tables embedded), the SSPs, the compiled loop; the
    native FMUs with their x86_64-linux binaries only (the other platforms: :func:`platform_fmus`)."""
    from fmu_export.build import build_all
    from fmu_export.native_build import HOST_PLATFORM

    return cached_set("tree", lambda dest: build_all(dest, platforms=(HOST_PLATFORM,)))
