"""The files of a sweep's system sent to the workers: a cluster needs no shared filesystem.

The client reads the system's files once (the SSP archive, or every file of an unpacked SSP folder, or the
FMUs a :class:`~cosim.sweep.worker.FolderSystem` needs) into a :class:`Bundle`: each file's relative path,
SHA-256 and bytes, and the SHA-256 of that manifest as the bundle's address.  The runner scatters the bundle
to every worker once (``client.scatter(bundle, broadcast=True)``) and passes the future to each run's task;
a worker writes the files into its cache (:func:`cache_root`, one folder per bundle address) the first time
it needs them and checks every file against its SHA-256 before each load of the FMUs, so a stale,
truncated or tampered copy is rewritten rather than run.  The tables an SSP carries travel inside the
archive (its ``resources/``).  The worker opens none of the client's paths.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import tempfile
import threading
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path, PurePosixPath
from typing import Any

from ..errors import SweepError

CACHE_ENV = "FDSC_CACHE_DIR"
"""Environment variable naming the workers' file cache (default: the Dask worker's local directory, else
``$XDG_CACHE_HOME/fdsc/sweep-files`` or ``~/.cache/fdsc/sweep-files``)."""
CACHE_SUBFOLDER = "fdsc-sweep-files"
"""The cache's folder inside a Dask worker's local directory."""


@dataclass(frozen=True)
class Bundle:
    """A system's files as content: ``files`` are (relative POSIX path, SHA-256 hex, bytes); ``root`` is the
    path the system is loaded from, relative to the bundle's folder ('' for the folder itself);
    ``digest`` is the SHA-256 of the manifest (root, paths and their hashes): the bundle's address."""

    digest: str
    root: str
    files: tuple[tuple[str, str, bytes], ...]

    @property
    def size(self) -> int:
        return sum(len(content) for _, _, content in self.files)


def _manifest_digest(root: str, entries: Iterable[tuple[str, str]]) -> str:
    text = "\n".join([f"root {root}", *(f"{sha} {name}" for name, sha in sorted(entries))])
    return hashlib.sha256(text.encode()).hexdigest()


def _safe_relative(name: str) -> PurePosixPath:
    path = PurePosixPath(name)
    if not name or path.is_absolute() or ".." in path.parts or "\\" in name:
        raise SweepError(f"a sweep's file bundle holds the unsafe path {name!r}")
    return path


def make_bundle(source: Any) -> Bundle:
    """The files ``source`` (a :class:`~cosim.sweep.worker.SystemSource`) loads its system from, read here
    (on the client)."""
    path = Path(source.path)
    files: list[tuple[str, bytes]] = []
    if source.kind == "ssp":
        if path.is_dir():
            for item in sorted(path.rglob("*")):
                if item.is_symlink():
                    raise SweepError(
                        f"{item}: the SSP folder holds a symbolic link, which a sweep cannot send to the "
                        "workers; sweep the .ssp archive instead"
                    )
                if item.is_file():
                    files.append((f"{path.name}/{item.relative_to(path).as_posix()}", item.read_bytes()))
            root = path.name
        else:
            files.append((path.name, path.read_bytes()))
            root = path.name
    elif source.folder_system is not None:
        files = [(f"{stem}.fmu", (path / f"{stem}.fmu").read_bytes()) for stem in source.folder_system.stems]
        root = ""
    else:
        raise SweepError(f"unknown system source kind {source.kind!r}")
    entries = [(name, hashlib.sha256(content).hexdigest(), content) for name, content in files]
    for name, _, _ in entries:
        _safe_relative(name)
    digest = _manifest_digest(root, ((name, sha) for name, sha, _ in entries))
    return Bundle(digest, root, tuple(entries))


# ============================================================================================ worker side
_VERIFIED: set[str] = set()
"""Bundles whose received bytes this process has checked against their hashes."""
_LOCK = threading.Lock()


def cache_root() -> Path:
    """Where this process keeps received bundles: ``$FDSC_CACHE_DIR``, else the Dask worker's local
    directory, else the per-user cache folder; created private (0700) and refused when another user owns it
    or others may write to it."""
    configured = os.environ.get(CACHE_ENV)
    local = None if configured else _worker_local_directory()
    if configured:
        folder = Path(configured)
    elif local is not None:
        folder = local
    else:
        folder = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fdsc" / "sweep-files"
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    info = folder.lstat()
    if stat.S_ISLNK(info.st_mode) or not stat.S_ISDIR(info.st_mode):
        raise SweepError(f"the sweep's file cache {folder} is not a folder")
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        raise SweepError(f"the sweep's file cache {folder} belongs to another user")
    if info.st_mode & 0o077:
        os.chmod(folder, 0o700)
    return folder


def _worker_local_directory() -> Path | None:
    try:
        from dask.distributed import get_worker  # optional: only inside a Dask worker
    except ImportError:
        return None
    try:
        return Path(get_worker().local_directory) / CACHE_SUBFOLDER
    except ValueError:  # not in a worker
        return None


def bundle_folder(bundle: Bundle) -> Path:
    return cache_root() / bundle.digest


def localize(source: Any, bundle: Bundle) -> Any:
    """``source`` pointing at the bundle's copy in this process's cache (nothing written yet)."""
    folder = bundle_folder(bundle)
    return replace(source, path=str(folder / bundle.root) if bundle.root else str(folder))


def _check_received(bundle: Bundle) -> None:
    with _LOCK:
        if bundle.digest in _VERIFIED:
            return
    for name, sha, content in bundle.files:
        _safe_relative(name)
        if hashlib.sha256(content).hexdigest() != sha:
            raise SweepError(f"the sweep's file {name} arrived damaged (SHA-256 differs)")
    if _manifest_digest(bundle.root, ((n, s) for n, s, _ in bundle.files)) != bundle.digest:
        raise SweepError("the sweep's file bundle arrived damaged (its manifest's SHA-256 differs)")
    with _LOCK:
        _VERIFIED.add(bundle.digest)


def _intact(folder: Path, bundle: Bundle) -> bool:
    """Whether ``folder`` holds exactly the bundle's files with their hashes (regular files, no links)."""
    for name, sha, _ in bundle.files:
        path = folder / name
        try:
            info = path.lstat()
        except OSError:
            return False
        if not stat.S_ISREG(info.st_mode):
            return False
        digest = hashlib.sha256()
        with path.open("rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
        if digest.hexdigest() != sha:
            return False
    return True


def materialize(bundle: Bundle) -> Path:
    """The bundle's files in this process's cache, written if missing and verified by content: the folder."""
    _check_received(bundle)
    root = cache_root()
    folder = root / bundle.digest
    with _LOCK:
        if folder.is_dir() and not folder.is_symlink() and _intact(folder, bundle):
            return folder
        if folder.exists() or folder.is_symlink():  # damaged or stale: replace it
            if folder.is_dir() and not folder.is_symlink():
                shutil.rmtree(folder, ignore_errors=True)
            else:
                folder.unlink()
        staging = Path(tempfile.mkdtemp(prefix=f".{bundle.digest[:12]}-", dir=root))
        try:
            for name, _, content in bundle.files:
                target = staging / _safe_relative(name)
                target.parent.mkdir(parents=True, exist_ok=True)
                with open(target, "xb") as handle:
                    handle.write(content)
            try:
                os.rename(staging, folder)
            except OSError:  # another process of this cache wrote it meanwhile
                if not (folder.is_dir() and _intact(folder, bundle)):
                    raise
        finally:
            if staging.exists():
                shutil.rmtree(staging, ignore_errors=True)
        if not _intact(folder, bundle):
            raise SweepError(f"the sweep's files in {folder} do not match their SHA-256 after writing")
    return folder
