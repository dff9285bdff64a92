"""Compile C sources of the native flavour into shared libraries for ctypes tests (gcc, as the build does)."""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import threading
from collections.abc import Sequence
from pathlib import Path

from builds import SANITIZE as SANITIZE  # one home: the sanitized FMU sets use the same flags
from builds import cache_root

ROOT = Path(__file__).resolve().parent.parent

CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-Wall", "-Wextra", "-Werror", "-pedantic")


def compile_shared(
    sources: Sequence[Path | str],
    name: str,
    include_dirs: Sequence[Path | str] = (),
    extra_flags: Sequence[str] = (),
) -> Path:
    """Compile ``sources`` into ``lib<name>-<hash>.so`` in the shared test cache (named by the compile
    command and the content of the sources and the include folders' headers, so every pytest-xdist worker
    and later run reuses it; compiled into a temporary name and renamed, so a half-written library is never
    loaded); return its path."""
    sources = [Path(s) if Path(s).is_absolute() else ROOT / s for s in sources]
    includes = [f"-I{Path(d) if Path(d).is_absolute() else ROOT / d}" for d in include_dirs]
    command = ["gcc", *CFLAGS, *extra_flags, *includes, "-shared", "-o"]
    digest = hashlib.sha256(" ".join(command).encode())
    for source in sources:
        digest.update(source.read_bytes())
    for directory in include_dirs:
        for header in sorted(
            (Path(directory) if Path(directory).is_absolute() else ROOT / directory).glob("*.h")
        ):
            digest.update(header.read_bytes())
    target = cache_root() / "ctypes" / f"lib{name}-{digest.hexdigest()[:12]}.so"
    if not target.exists():
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(f"{target.name}.{os.getpid()}.{threading.get_ident()}.partial")
        try:
            subprocess.run(
                [*command, str(partial), *map(str, sources), "-lm"],
                check=True,
                capture_output=True,
                text=True,
            )
            os.replace(partial, target)
        finally:
            partial.unlink(missing_ok=True)
    return target


def load(path: Path) -> ctypes.CDLL:
    """Load a compiled test library."""
    return ctypes.CDLL(str(path))
