"""The master's generic file conventions: the working build folder, the SSD's name, the FMUs-exist check.

``build/`` is relative to the working directory, so a run finds ``./build/`` wherever it runs; nothing is
loaded from there (the compiled loop lives in the per-user cache, :func:`user_cache_dir`). What the project's build writes there (which FMUs, which SSPs) is the
exporter's knowledge (:mod:`fmu_export.paths`), not the master's.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterable
from pathlib import Path

from .errors import MissingFileError

BUILD_DIR = Path("build").absolute()
"""Default build folder: ``build/`` in the working directory (as it is when cosim is imported)."""
SSD_NAME = "SystemStructure.ssd"
"""The system structure's file name in an SSP (SSP 1.0)."""
SWEEP_OUTPUT = Path("results") / "sweep.csv"
"""Default results file of a sweep (relative to the working directory); here so the CLI names it without
importing the sweep runner."""


def require_fmus(
    folder: Path | str, stems: Iterable[str], error: type[Exception] = MissingFileError
) -> dict[str, Path]:
    """``{stem: folder/stem.fmu}``, or ``error`` naming the first FMU that is missing (build them first)."""
    folder = Path(folder)
    paths = {stem: folder / f"{stem}.fmu" for stem in stems}
    for path in paths.values():
        if not path.is_file():
            raise error(f"{path} is missing: run 'fdsc build' first")
    return paths


def user_cache_dir() -> Path:
    """fdsc's per-user cache folder: ``$XDG_CACHE_HOME/fdsc`` (an absolute XDG_CACHE_HOME), else
    ``~/.cache/fdsc``. Never the working directory."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    root = Path(base) if base and Path(base).is_absolute() else Path.home() / ".cache"
    return root / "fdsc"


def private_folder_problem(folder: Path) -> str | None:
    """``folder`` created 0700 when missing; why it is not private (None: it is): a link or not a folder,
    owned by another user, writable by group or others."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = folder.lstat()
    except OSError as exc:
        return f"it cannot be created: {exc}"
    if stat.S_ISLNK(info.st_mode) or not stat.S_ISDIR(info.st_mode):
        return "it is not a folder (a link?)"
    if hasattr(os, "geteuid") and info.st_uid != os.geteuid():
        return f"it is owned by user {info.st_uid}, not by this user"
    if info.st_mode & 0o022:
        return f"it is writable by others (mode {stat.S_IMODE(info.st_mode):o})"
    return None


def regular_file_problem(path: Path, limit: int, link: bool = False) -> str | None:
    """What keeps ``path`` from being read as an input of at most ``limit`` bytes: ``'missing'``, ``'not a
    regular file'``, or its size in words; None when it may be read. ``link``: judge a link itself (lstat),
    not what it points to. Checked before any read, so a FIFO or a device never blocks."""
    try:
        info = os.lstat(path) if link else os.stat(path)
    except OSError:
        return "missing"
    if not stat.S_ISREG(info.st_mode):
        return "not a regular file"
    if info.st_size > limit:
        return f"{info.st_size} bytes, more than the limit of {limit}"
    return None
