"""Writing an SSP archive from its sources (an SSD, parameter sets, tables) and the built FMUs."""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path, PurePosixPath

from ..errors import MissingFileError, SspError
from ..paths import SSD_NAME, require_fmus
from .validation import validate_ssp
from .xmlsafety import NS, parse_xml, where


def build_ssp(target: Path | str, fmu_dir: Path | str, source_dir: Path | str) -> Path:
    """Zip ``source_dir``'s SystemStructure.ssd, *.ssv and tables *.csv with the FMUs of ``fmu_dir`` into
    ``target``.

    (The project's sources are :func:`fmu_export.paths.ssp_source_dir`, :func:`fmu_export.build.build_ssp`
    their default.) The archive
    holds ``SystemStructure.ssd``, ``resources/<name>.ssv``, ``resources/<name>.csv`` (files that parameter
    sets name, resolved there by :mod:`cosim.ssp.files`) and ``resources/<name>.fmu`` for every FMU the SSD
    references; it is validated (:func:`validate_ssp`) before it replaces ``target``.
    """
    target, fmu_dir = Path(target), Path(fmu_dir)
    source_dir = Path(source_dir)
    ssd_source = source_dir / SSD_NAME
    if not ssd_source.is_file():
        raise MissingFileError(f"{ssd_source} is missing")
    with tempfile.TemporaryDirectory(prefix="fdsc_ssp_build_") as stage_name:
        stage = Path(stage_name)
        (stage / "resources").mkdir()
        shutil.copyfile(ssd_source, stage / SSD_NAME)
        for resource in sorted(source_dir.glob("*.ssv")) + sorted(source_dir.glob("*.csv")):
            shutil.copyfile(resource, stage / "resources" / resource.name)
        root = parse_xml(ssd_source, str(ssd_source))
        for component in root.iterfind(".//ssd:Component", NS):
            source = component.get("source", "")
            member = PurePosixPath(source)
            if member.parent != PurePosixPath("resources") or member.suffix != ".fmu":
                raise SspError(
                    f"{where(str(ssd_source), component)}: build_ssp expects sources 'resources/<name>.fmu'"
                )
            fmu = require_fmus(fmu_dir, [member.stem])[member.stem]
            shutil.copyfile(fmu, stage / "resources" / member.name)
        problems = validate_ssp(stage)
        if problems:
            more = f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""
            raise SspError(f"cannot build {target}: " + "; ".join(problems[:3]) + more)
        target.parent.mkdir(parents=True, exist_ok=True)
        partial = target.with_name(target.name + ".partial")
        members = (
            [stage / SSD_NAME]
            + sorted((stage / "resources").glob("*.ssv"))
            + sorted((stage / "resources").glob("*.csv"))
            + sorted((stage / "resources").glob("*.fmu"))
        )
        try:
            with zipfile.ZipFile(partial, "w") as archive:
                for path in members:
                    info = zipfile.ZipInfo(
                        path.relative_to(stage).as_posix(), date_time=(2020, 1, 1, 0, 0, 0)
                    )
                    info.external_attr = (stat.S_IFREG | 0o644) << 16
                    info.compress_type = zipfile.ZIP_STORED if path.suffix == ".fmu" else zipfile.ZIP_DEFLATED
                    archive.writestr(info, path.read_bytes())
            os.replace(partial, target)
        finally:
            partial.unlink(missing_ok=True)
    return target
