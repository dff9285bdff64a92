"""SSP archives opened safely: hostile members refused, extraction into a private folder that lives as long
as the :class:`SspPackage` (removed when it is garbage-collected, or at interpreter exit at the latest).

Refused: members with absolute paths, ``..``, backslashes or NUL characters, symbolic links and other
non-regular files, encrypted members, archives of more than :data:`MAX_MEMBERS` members or that expand
beyond :data:`MAX_UNCOMPRESSED_BYTES`, and members with a compression ratio above
:data:`MAX_COMPRESSION_RATIO` (a zip bomb); a member that expands beyond its declared size is stopped.
"""

from __future__ import annotations

import shutil
import stat
import tempfile
import weakref
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from ..errors import SspError
from ..paths import SSD_NAME

MAX_UNCOMPRESSED_BYTES = 1 << 30
"""Largest total size an archive may expand to [bytes]."""
MAX_COMPRESSION_RATIO = 100
"""Largest uncompressed/compressed ratio of a member larger than :data:`RATIO_CHECK_BYTES`."""
RATIO_CHECK_BYTES = 1 << 20
MAX_MEMBERS = 10_000
"""Most members of one archive."""
MAX_TOTAL_BYTES = 2 << 30
"""Largest total an SSP may make fdsc extract [bytes]: the SSP itself and, for each component, its FMU
(each instance extracts its own copy), checked on the declared sizes before anything is extracted (an
archive member that expands beyond its declared size is stopped)."""
MAX_TOTAL_FILES = 100_000
"""Most files an SSP may make fdsc extract: the SSP's members and each component's FMU's."""
MAX_COMPONENTS = 1_000
"""Most components of one SSP."""
MAX_CONNECTIONS = 100_000
"""Most connections of one SSP."""


class SspPackage:
    """An SSP opened for reading: the archive extracted into a private temporary folder, or an unpacked folder.

    ``root`` holds ``SystemStructure.ssd`` and ``resources/``.  An extracted folder is removed when this object
    is garbage-collected or :meth:`cleanup` is called, and at interpreter exit at the latest; copies (copy,
    deepcopy) share this object, and a pickled copy does not own (and so never removes) the folder.
    """

    transient = True
    """A handle kept in memory only: result sidecars record the SSP's path (``metadata["ssp"]``) instead."""

    def __init__(self, source: Path, root: Path, owned: bool = False, ssd_name: str = SSD_NAME) -> None:
        self.source = Path(source)
        self.root = Path(root)
        self.ssd_name = ssd_name
        self.owned = owned
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(root), True) if owned else None

    @property
    def ssd_path(self) -> Path:
        return self.root / self.ssd_name

    @property
    def alive(self) -> bool:
        """False once an owned extraction folder has been removed."""
        return self._finalizer is None or self._finalizer.alive

    def cleanup(self) -> None:
        """Remove the extracted folder now (no-op for an unpacked folder given by the user)."""
        if self._finalizer is not None:
            self._finalizer()

    def display(self, path: Path | str | None = None) -> str:
        """``<source>: <member>`` for messages."""
        if path is None:
            return str(self.source)
        try:
            member = Path(path).relative_to(self.root).as_posix()
        except ValueError:
            member = str(path)
        return f"{self.source}: {member}"

    def __enter__(self) -> SspPackage:
        return self

    def __exit__(self, *exc: object) -> None:
        self.cleanup()

    def __copy__(self) -> SspPackage:
        return self

    def __deepcopy__(self, memo: dict) -> SspPackage:
        return self

    def __reduce__(self) -> tuple:
        return (SspPackage, (self.source, self.root, False, self.ssd_name))

    def __str__(self) -> str:
        return str(self.root)

    def __repr__(self) -> str:
        kind = "extracted to" if self.owned else "unpacked at"
        return f"SspPackage({str(self.source)!r}, {kind} {str(self.root)!r})"


def check_member_name(archive: Path, name: str) -> PurePosixPath:
    problem = None
    if not name or "\x00" in name:
        problem = "an empty name or a NUL character"
    elif "\\" in name:
        problem = "a backslash in its path"
    elif name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        problem = "an absolute path"
    elif ".." in name.split("/"):
        problem = "'..' in its path (path traversal)"
    if problem:
        raise SspError(f"{archive}: refusing archive member {name!r} with {problem}")
    return PurePosixPath(*[p for p in name.split("/") if p not in ("", ".")])


def check_regular_file(path: Path | str, what: str) -> None:
    """Refuse, without opening it (no blocking on a FIFO, no endless read of a device), a ``path`` that is
    not a regular file: :class:`SspError` naming ``what``."""
    try:
        mode = Path(path).stat().st_mode
    except OSError:
        raise FileNotFoundError(f"{what} {path} does not exist") from None
    if not stat.S_ISREG(mode):
        kind = (
            "a FIFO"
            if stat.S_ISFIFO(mode)
            else "a device"
            if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
            else ("a socket" if stat.S_ISSOCK(mode) else "not a regular file")
        )
        raise SspError(f"{what} {path} is {kind}; only regular files are read")


def archive_totals(archive: Path, kind: str = "FMU") -> tuple[int, int]:
    """(declared uncompressed bytes, members) of the zip ``archive``, from its central directory only;
    :class:`SspError` when it is not a readable zip."""
    check_regular_file(archive, kind)
    try:
        with zipfile.ZipFile(archive) as zf:
            infos = zf.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise SspError(f"{archive}: not a readable {kind} (zip) archive: {exc}") from None
    return sum(info.file_size for info in infos), len(infos)


def extract_archive(archive: Path, dest: Path, kind: str = "SSP") -> None:
    """Extract ``archive`` into the empty folder ``dest``, refusing hostile members (see module docstring)."""
    check_regular_file(archive, kind)
    try:
        zf = zipfile.ZipFile(archive)
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise SspError(f"{archive}: not a readable {kind} (zip) archive: {exc}") from None
    with zf:
        infos = zf.infolist()
        if len(infos) > MAX_MEMBERS:
            raise SspError(f"{archive}: {len(infos)} archive members, more than the limit of {MAX_MEMBERS}")
        declared = 0
        for info in infos:
            check_member_name(archive, info.filename)
            mode = info.external_attr >> 16
            if stat.S_ISLNK(mode):
                raise SspError(f"{archive}: refusing archive member {info.filename!r}: it is a symbolic link")
            if stat.S_IFMT(mode) not in (0, stat.S_IFREG, stat.S_IFDIR):
                raise SspError(f"{archive}: refusing archive member {info.filename!r}: not a regular file")
            if info.flag_bits & 0x1:
                raise SspError(f"{archive}: refusing archive member {info.filename!r}: it is encrypted")
            declared += info.file_size
            if info.file_size > RATIO_CHECK_BYTES and info.file_size > MAX_COMPRESSION_RATIO * max(
                1, info.compress_size
            ):
                raise SspError(
                    f"{archive}: refusing archive member {info.filename!r}: {info.file_size} bytes "
                    f"compressed to {info.compress_size} (ratio above {MAX_COMPRESSION_RATIO}, "
                    "a zip bomb?)"
                )
        if declared > MAX_UNCOMPRESSED_BYTES:
            raise SspError(
                f"{archive}: the archive expands to {declared} bytes, more than the limit of "
                f"{MAX_UNCOMPRESSED_BYTES} (a zip bomb?)"
            )
        root = dest.resolve()
        written = 0
        for info in infos:
            relative = check_member_name(archive, info.filename)
            if not relative.parts:
                continue
            target = root.joinpath(*relative.parts)
            if not target.resolve().is_relative_to(root):
                raise SspError(f"{archive}: refusing archive member {info.filename!r}: it leaves the folder")
            if info.is_dir():
                target.mkdir(parents=True, exist_ok=True)
                continue
            target.parent.mkdir(parents=True, exist_ok=True)
            member_bytes = 0
            try:
                with zf.open(info) as src, open(target, "xb") as out:
                    while True:
                        chunk = src.read(1 << 20)
                        if not chunk:
                            break
                        member_bytes += len(chunk)
                        written += len(chunk)
                        if member_bytes > info.file_size or written > MAX_UNCOMPRESSED_BYTES:
                            raise SspError(
                                f"{archive}: archive member {info.filename!r} expands beyond its "
                                "declared size or the archive beyond the size limit (a zip bomb?)"
                            )
                        out.write(chunk)
            except FileExistsError:
                raise SspError(f"{archive}: archive member {info.filename!r} appears twice") from None
            except (
                zipfile.BadZipFile,
                zipfile.LargeZipFile,
                OSError,
                EOFError,
                ValueError,
                zlib.error,
            ) as exc:
                raise SspError(f"{archive}: cannot extract archive member {info.filename!r}: {exc}") from None


def open_package(path: Path | str) -> SspPackage:
    """Open an ``.ssp`` archive (extracted to a temporary folder), an unpacked SSP folder or an ``.ssd`` file."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"SSP {path} does not exist")
    if not path.is_dir():
        check_regular_file(path, "SSP")
    if path.is_dir():
        if not (path / SSD_NAME).is_file():
            raise SspError(f"{path}: no {SSD_NAME} in this folder, so it is not an unpacked SSP")
        return SspPackage(path, path.absolute())
    if path.suffix.lower() == ".ssd":
        return SspPackage(path.parent, path.parent.absolute(), ssd_name=path.name)
    dest = Path(tempfile.mkdtemp(prefix="fdsc_ssp_"))
    try:
        extract_archive(path, dest)
        if not (dest / SSD_NAME).is_file():
            raise SspError(f"{path}: the archive has no {SSD_NAME} at its top level")
    except BaseException:
        shutil.rmtree(dest, ignore_errors=True)
        raise
    return SspPackage(path, dest, owned=True)
