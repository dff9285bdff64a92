"""Files named by parameters (issue 15): tables that travel with the system, resolved safely, never echoed.

* ``fdsc build --table`` puts a profile into the MotionReference FMU's resources/ of both flavours, where a
  bare ``table_file`` name is found through the FMU's resource location (any working directory);
* our SSP reader resolves a ``table_file`` of an SSV relative to the SSP's resources/, else (a bare name) in
  the FMU's resources/, and refuses anything outside the package, before any FMU is loaded, unless
  ``--allow-external-files``; then the file is read but its content never shows in a message;
* the reader's messages, limits and refusals (FIFO, device, directory, size) are the same in both flavours,
  end to end through the FMUs and the master.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import zipfile
from pathlib import Path

import builds
import numpy as np
import pytest

from controller_fmu.reference import MAX_LINE_LENGTH, MAX_TABLE_BYTES
from cosim import instance as instance_module
from cosim.errors import FdscError, MasterError
from cosim.master import System, simulate
from cosim.ssp import SspError, load_ssp
from fdsc.cli import main as fdsc
from fmu_export.build import embed_tables, reference_tables
from fmu_export.paths import ssp_source_dir

FLAVOURS = ("fmus", "fmus-native", "fmus-fmi3")
SSPS = {
    "fmus": "FuzzyDSCPlatform.ssp",
    "fmus-native": "FuzzyDSCPlatformNative.ssp",
    "fmus-fmi3": "FuzzyDSCPlatformFMI3.ssp",
}
POSE = ("reference.pz_ref", "reference.alpha_ref", "reference.beta_ref", "reference.gamma_ref")
SECRET = "s3cr3t-content-of-the-file"
"""Planted in every bad table: it must never appear in a message."""


def profile_text(scale: float = 1.0) -> str:
    rows = ["time,pz,alpha,beta,gamma"]
    for k in range(11):
        t = 0.1 * k
        rows.append(f"{t:.1f},{0.01 * scale * k:.6f},{0.002 * k:.6f},{-0.001 * k:.6f},{0.003 * k:.6f}")
    return "\n".join(rows) + "\n"


@pytest.fixture(scope="module")
def extra_table(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("tables") / "my_profile.csv"
    path.write_text(profile_text())
    return path


@pytest.fixture(scope="module")
def built(extra_table) -> Path:
    """``fdsc build --table my_profile.csv``: both flavours and both SSPs, a shared read-only set of
    tests/builds.py (keyed by the table's content as well)."""
    # x86_64-linux only: the tables are the same in every platform's FMU (tests/test_platforms.py builds those)
    platforms = ["--platforms", "x86_64-linux"]

    def build(dest: Path) -> None:
        assert fdsc(["build", "--dest", str(dest), "--table", str(extra_table), *platforms]) == 0

    digest = hashlib.sha256(extra_table.read_bytes()).hexdigest()
    return builds.cached_set("tree-table", build, (extra_table.name, digest))


def reference_system(fmu: Path, table_file: str) -> System:
    system = System("reference_only")
    system.add("reference", fmu, {"profile": 2, "table_file": table_file})
    return system


def run_reference(fmu: Path, table_file: str, stop: float = 1.2) -> np.ndarray:
    result = simulate(reference_system(fmu, table_file), stop_time=stop, step=1e-2, progress=False)
    return np.column_stack([result[c] for c in POSE])


def reference_error(fmu: Path, table_file: str) -> str:
    """The reader's message as the master reports it (from 'reference table' on: the FMI wrapper differs)."""
    with pytest.raises(MasterError) as info:
        simulate(reference_system(fmu, table_file), stop_time=0.1, step=1e-2, progress=False)
    text = str(info.value)
    assert "reference table" in text, text
    return text[text.index("reference table") :]


# ---------------------------------------------------------------------------------------------- fdsc build
def test_build_puts_the_tables_into_both_flavours(built, extra_table) -> None:
    shipped = (ssp_source_dir() / "recorded_profile.csv").read_bytes()
    for flavour in FLAVOURS:
        with zipfile.ZipFile(built / flavour / "MotionReference.fmu") as fmu:
            assert fmu.read("resources/my_profile.csv") == extra_table.read_bytes()
            assert fmu.read("resources/recorded_profile.csv") == shipped
        with zipfile.ZipFile(built / SSPS[flavour]) as ssp:
            assert ssp.read("resources/recorded_profile.csv") == shipped
            # the SSP carries the FMU as built, tables included
            assert (
                ssp.read("resources/MotionReference.fmu")
                == (built / flavour / "MotionReference.fmu").read_bytes()
            )
        with zipfile.ZipFile(built / flavour / "Platform4DOF.fmu") as other:
            assert not [n for n in other.namelist() if n.endswith(".csv") and "/pythonfmu/" not in n]


def test_build_refuses_a_bad_table_naming_file_and_line(tmp_path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text(f"time,pz,alpha,beta,gamma\n0,0,0,0,0\n1,{SECRET},0,0,0\n")
    with pytest.raises(
        FdscError, match=r"--table .*bad.csv: reference table .*bad.csv', line 3: pz \(column 2\)"
    ) as info:
        reference_tables([bad])
    assert SECRET not in str(info.value)
    with pytest.raises(FdscError, match=r"must be a .csv file"):
        reference_tables([tmp_path / "profile.txt"])
    with pytest.raises(FileNotFoundError, match=r"no such file"):
        reference_tables([tmp_path / "missing.csv"])
    clash = tmp_path / "recorded_profile.csv"
    clash.write_text(profile_text(2.0))
    with pytest.raises(FdscError, match=r"another table of the same name"):
        reference_tables([clash])
    assert fdsc(["build", "--dest", str(tmp_path / "b"), "--table", str(bad)]) == 1
    assert not (tmp_path / "b").exists()  # refused before anything is built


def test_embed_tables_refuses_a_member_with_other_content(built, tmp_path) -> None:
    fmu = tmp_path / "MotionReference.fmu"
    shutil.copyfile(built / "fmus-native" / "MotionReference.fmu", fmu)
    same = tmp_path / "recorded_profile.csv"
    same.write_bytes((ssp_source_dir() / "recorded_profile.csv").read_bytes())
    before = fmu.read_bytes()
    embed_tables(fmu, [same])  # already there with this content: nothing changes
    assert fmu.read_bytes() == before
    same.write_text(profile_text(3.0))
    with pytest.raises(FdscError, match=r"resources/recorded_profile.csv exists with other content"):
        embed_tables(fmu, [same])
    assert fmu.read_bytes() == before


@pytest.mark.parametrize("flavour", FLAVOURS)
def test_a_bare_name_is_found_in_the_fmu_resources_from_any_working_directory(
    built, extra_table, flavour, tmp_path, monkeypatch
) -> None:
    """Python flavour: pythonfmu hands the slave its resources folder; native: fmuResourceLocation."""
    fmu = built / flavour / "MotionReference.fmu"
    monkeypatch.chdir(tmp_path)  # no my_profile.csv here
    bare = run_reference(fmu, "my_profile.csv")
    assert np.array_equal(bare, run_reference(fmu, str(extra_table)))  # the same table
    assert np.ptp(bare[:, 0]) > 0.05
    # a bare name the FMU does not carry is taken from the working directory (the user's own file)
    (tmp_path / "local.csv").write_text(profile_text(2.0))
    assert np.allclose(run_reference(fmu, "local.csv")[:, 0], 2.0 * bare[:, 0], rtol=1e-12, atol=1e-15)


def test_both_flavours_read_the_embedded_table_bit_for_bit(built) -> None:
    runs = [
        run_reference(built / f / "MotionReference.fmu", "recorded_profile.csv", stop=10.0) for f in FLAVOURS
    ]
    assert all(np.array_equal(runs[0], run) for run in runs[1:])
    assert np.max(np.abs(runs[0][:, 3])) > 0.1  # the recorded yaw


# ---------------------------------------------------------------------------------------------- the reader
def test_recorded_profile_resolves_in_the_ssp_resources(built) -> None:
    system = load_ssp(built / SSPS["fmus"], "recorded_profile")
    package = system.metadata["ssp_package"]
    table = system.components["reference"].parameters["table_file"]
    assert Path(table) == (package.root / "resources" / "recorded_profile.csv").resolve()
    assert system.components["reference"].parameters["profile"] == 2
    assert load_ssp(built / SSPS["fmus"]).components["reference"].parameters == {
        "profile": 0,
        "table_file": "",
    }


def unpack(archive: Path, dest: Path) -> Path:
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(dest)
    return dest


def test_each_placement_alone_gives_the_same_run(built, tmp_path) -> None:
    """SSP resources/ (our reader) or the FMU's resources/ (every host): the same table, the same run."""
    record = (*POSE, "plant.l1", "controller.F1")
    both = simulate(load_ssp(built / SSPS["fmus"], "recorded_profile"), stop_time=2.0, record=record)
    # only the FMU's copy: the reader hands the bare name on, the FMU finds it
    fmu_only = unpack(built / SSPS["fmus"], tmp_path / "fmu_only")
    (fmu_only / "resources" / "recorded_profile.csv").unlink()
    system = load_ssp(fmu_only, "recorded_profile")
    assert system.components["reference"].parameters["table_file"] == "recorded_profile.csv"
    assert np.array_equal(simulate(system, stop_time=2.0, record=record).rows, both.rows)
    # only the SSP's copy: an FMU without tables (built with build_fmus, no fdsc build)
    ssp_only = unpack(built / SSPS["fmus"], tmp_path / "ssp_only")
    plain = ssp_only / "resources" / "MotionReference.fmu"
    with zipfile.ZipFile(plain) as source, zipfile.ZipFile(tmp_path / "plain.fmu", "w") as out:
        for info in source.infolist():
            if not info.filename.endswith(".csv") or "/pythonfmu/" in info.filename:
                out.writestr(info, source.read(info.filename))
    shutil.move(tmp_path / "plain.fmu", plain)
    assert np.array_equal(
        simulate(load_ssp(ssp_only, "recorded_profile"), stop_time=2.0, record=record).rows, both.rows
    )
    # neither: refused, since the FMU would look in the working directory
    (ssp_only / "resources" / "recorded_profile.csv").unlink()
    with pytest.raises(SspError, match=r"the package has no resources/recorded_profile.csv and the FMU "):
        load_ssp(ssp_only, "recorded_profile")


def hostile(built: Path, dest: Path, table_file: str, flavour: str = "fmus") -> Path:
    """An unpacked SSP with a set 'hostile' (bound to the reference) whose table_file is ``table_file``."""
    root = unpack(built / SSPS[flavour], dest)
    ssv = (root / "resources" / "recorded_profile.ssv").read_text()
    ssv = ssv.replace('name="recorded_profile"', 'name="hostile"').replace(
        'value="recorded_profile.csv"', f'value="{table_file}"'
    )
    (root / "resources" / "hostile.ssv").write_text(ssv)
    ssd = root / "SystemStructure.ssd"
    ssd.write_text(
        ssd.read_text().replace(
            '<ssd:ParameterBinding source="resources/recorded_profile.ssv"/>',
            '<ssd:ParameterBinding source="resources/recorded_profile.ssv"/>\n'
            '          <ssd:ParameterBinding source="resources/hostile.ssv"/>',
        )
    )
    return root


def line_of(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), start=1) if text in line)


@pytest.mark.parametrize(
    "table_file, rule",
    [
        ("/etc/passwd", "it is an absolute path"),
        ("~/.bashrc", "it is an absolute path"),
        ("file:///etc/passwd", "it is an absolute path"),
        ("../../../../../../etc/passwd", "its '..' leaves the package"),
        ("../resources/../../outside.csv", "its '..' leaves the package"),
        ("missing.csv", "the package has no resources/missing.csv and the FMU MotionReference.fmu no"),
        ("profiles/missing.csv", "the package has no resources/profiles/missing.csv, so the FMU would"),
    ],
)
def test_a_hostile_ssp_is_refused_naming_parameter_source_and_rule(built, tmp_path, table_file, rule) -> None:
    root = hostile(built, tmp_path / "hostile", table_file)
    line = line_of(root / "resources" / "hostile.ssv", "table_file")
    with pytest.raises(SspError) as info:
        load_ssp(root)  # every binding is resolved, so even the default run refuses it
    message = str(info.value)
    assert message.startswith(
        f'{root}: resources/hostile.ssv, line {line}, <ssv:Parameter name="table_file">: '
    )
    assert f"reference.table_file = {table_file!r} is refused: {rule}" in message
    assert (
        "a file named in an SSP must be inside the package" in message and "--allow-external-files" in message
    )
    assert "root:" not in message and len(message.splitlines()) == 1


def test_symbolic_links_out_of_the_package_are_refused(built, tmp_path) -> None:
    root = hostile(built, tmp_path / "links", "evil.csv")
    (root / "resources" / "evil.csv").symlink_to("/etc/passwd")
    with pytest.raises(SspError, match=r"'evil.csv' is refused: it is a symbolic link to a file outside"):
        load_ssp(root)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "p.csv").write_text(profile_text())
    (root / "resources" / "evil.csv").unlink()
    (root / "resources" / "dir").symlink_to(outside, target_is_directory=True)
    ssv = root / "resources" / "hostile.ssv"
    ssv.write_text(ssv.read_text().replace('value="evil.csv"', 'value="dir/p.csv"'))
    with pytest.raises(SspError, match=r"'dir/p.csv' is refused: it is a symbolic link to a file outside"):
        load_ssp(root)
    # a link that stays inside the package is fine: the FMU gets the file it points to
    (root / "resources" / "dir").unlink()
    (root / "resources" / "dir").mkdir()
    (root / "resources" / "dir" / "p.csv").symlink_to(root / "resources" / "recorded_profile.csv")
    table = load_ssp(root).components["reference"].parameters
    assert table == {"profile": 0, "table_file": ""}  # the default, applied last
    picked = load_ssp(root, "hostile").components["reference"].parameters["table_file"]
    assert picked == str((root / "resources" / "recorded_profile.csv").resolve())


@pytest.mark.parametrize("target", ["/etc/passwd", "link"])
def test_refused_before_any_fmu_is_loaded(built, tmp_path, monkeypatch, capsys, target) -> None:
    root = hostile(built, tmp_path / "early", "evil.csv" if target == "link" else target)
    if target == "link":
        (root / "resources" / "evil.csv").symlink_to("/etc/passwd")

    def no_fmu(*args, **kwargs):
        raise AssertionError("an FMU was loaded")

    monkeypatch.setattr(instance_module.Fmi2Instance, "__init__", no_fmu)
    assert fdsc(["run", str(root), "--parameter-set", "hostile", "-q", "-o", str(tmp_path / "r.csv")]) == 1
    err = capsys.readouterr().err
    assert "fdsc run: error: " in err and "reference.table_file" in err and "is refused" in err
    assert "hostile.ssv, line" in err and "root:" not in err and "an FMU was loaded" not in err


@pytest.mark.parametrize("target", ["/etc/passwd", "link"])
def test_with_the_opt_in_the_file_is_read_but_never_echoed(built, tmp_path, capsys, target) -> None:
    messages = []
    for flavour in FLAVOURS:
        root = hostile(built, tmp_path / flavour, "evil.csv" if target == "link" else target, flavour)
        if target == "link":
            (root / "resources" / "evil.csv").symlink_to("/etc/passwd")
        system = load_ssp(root, "hostile", allow_external_files=True)
        assert system.components["reference"].parameters["table_file"] == "/etc/passwd"
        code = fdsc(
            [
                "run",
                str(root),
                "--parameter-set",
                "hostile",
                "--allow-external-files",
                "-q",
                "-o",
                str(tmp_path / "r.csv"),
            ]
        )
        assert code == 1
        err = capsys.readouterr().err
        assert "root:" not in err and "/bin/" not in err and "nologin" not in err
        first = next(line for line in err.splitlines() if line.startswith("fdsc run: error: "))
        messages.append(first[first.index("reference table") :])
    assert messages[0] == messages[1]
    assert messages[0].startswith(
        "reference table '/etc/passwd', line 1: header must be time,pz,alpha,beta,gamma"
    )


def test_set_and_the_python_api_are_the_users_own(built, extra_table, tmp_path, monkeypatch) -> None:
    """--set and System.set are not checked against the package: relative to the working directory."""
    monkeypatch.chdir(extra_table.parent)
    out = tmp_path / "r.csv"
    args = ["run", str(built / SSPS["fmus"]), "--stop-time", "0.5", "-q", "-o", str(out)]
    assert fdsc([*args, "--set", "reference.profile=2", "--set", f"reference.table_file={extra_table}"]) == 0
    system = load_ssp(built / SSPS["fmus"])
    system.set("reference.profile", 2)
    system.set("reference.table_file", "my_profile.csv")  # the FMU's resources (fdsc build --table)
    simulate(system, stop_time=0.5)


# ---------------------------------------------------------------------------------------------- both flavours
def bad_tables(folder: Path) -> dict[str, tuple[str, str]]:
    """name -> (path, the message tail both flavours give)."""
    header = "time,pz,alpha,beta,gamma"
    cases = {
        "bad_header.csv": (f"{SECRET},pz,alpha,beta,gamma\n0,0,0,0,0\n1,0,0,0,0\n", "line 1: header must be"),
        "fields.csv": (f"{header}\n0,0,0,0,0\n1,0,{SECRET}\n", "line 3: expected 5 cells, got 3"),
        "number.csv": (
            f"{header}\n0,0,0,0,0\n1,0,{SECRET},0,0\n",
            "line 3: alpha (column 3) is not a number",
        ),
        "nan.csv": (f"{header}\n0,0,0,0,0\n1,0,0,nan,0\n", "line 3: beta (column 4) = nan is not finite"),
        "inf.csv": (
            f"{header}\n0,0,0,0,0\n1,0,0,0,-Infinity\n",
            "line 3: gamma (column 5) = -inf is not finite",
        ),
        "order.csv": (f"{header}\n0,0,0,0,0\n1,0,0,0,0\n1,0,0,0,0\n", "line 4: time 1 s does not increase"),
        "one_row.csv": (f"{header}\n0,0,0,0,0\n", "line 2: at least 2 data rows are needed, got 1"),
        "ascii.csv": (
            f"{header}\n0,0,0,0,0\n1,0,0,0,0 # é {SECRET}\n",
            "line 3: holds a byte that is not ASCII",
        ),
        "long.csv": (
            f"{header}\n0,0,0,0,{'0' * MAX_LINE_LENGTH}\n",
            f"line 2: is longer than {MAX_LINE_LENGTH}",
        ),
        "empty.csv": ("", "is empty; the header time,pz,alpha,beta,gamma is expected"),
    }
    out = {}
    for name, (text, expected) in cases.items():
        path = folder / name
        path.write_bytes(text.encode("utf-8"))
        out[name] = (str(path), expected)
    big = folder / "big.csv"
    with open(big, "wb") as f:
        f.write(f"{header}\n{SECRET}\n".encode())
        f.truncate(MAX_TABLE_BYTES + 1)  # sparse: refused by its size before it is read
    out["big.csv"] = (
        str(big),
        f"has {MAX_TABLE_BYTES + 1} bytes, more than the limit of {MAX_TABLE_BYTES} bytes",
    )
    fifo = folder / "fifo.csv"
    os.mkfifo(fifo)  # nobody writes: a blocking open would hang
    out["fifo.csv"] = (str(fifo), "is not a regular file")
    (folder / "folder.csv").mkdir()
    out["folder.csv"] = (str(folder / "folder.csv"), "is not a regular file")
    out["device"] = ("/dev/zero", "is not a regular file")
    out["missing.csv"] = (str(folder / "missing.csv"), "cannot read the file (No such file or directory)")
    return out


def test_the_reader_rules_give_the_same_messages_in_both_flavours(built, tmp_path) -> None:
    for name, (path, expected) in bad_tables(tmp_path).items():
        messages = [reference_error(built / flavour / "MotionReference.fmu", path) for flavour in FLAVOURS]
        assert messages[1:] == messages[:1] * (len(FLAVOURS) - 1), name
        assert messages[0].startswith(f"reference table {path!r}") and expected in messages[0], (
            name,
            messages,
        )
        assert SECRET not in messages[0] and "é" not in messages[0], name
