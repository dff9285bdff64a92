"""The SSP package: sources against the SSP 1.0 schemas, build, load_ssp (bindings, parameter sets, linear
transformations, unconnected inputs), clear errors for malformed files and refusal of hostile archives."""

from __future__ import annotations

import copy
import gc
import io
import json
import os
import pickle
import shutil
import stat
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from lxml import etree

from cosim import ssp as ssp_module
from cosim.master import simulate
from cosim.ssp import SspError, describe_ssp, load_ssp, validate_ssp
from cosim.ssp import archive as ssp_archive
from fdsc.cli import main as cli_main
from fdsc_apps.scenario import CONNECTIONS, paper_system
from fmu_export.build import build_ssp
from fmu_export.paths import ssp_source_dir

SCHEMA_DIR = Path(fmpy.__file__).parent / "ssp" / "schema"
SOURCES = ssp_source_dir()
SETS = (
    "paper_driver_900N",
    "empty_platform",
    "heavy_driver_1500N",
    "dsc_only",
    "person_off_centre",
    "improved_controller",
    "recorded_profile",
)
"""The parameter sets by name; the default paper_driver_900N spans three files (one per component)."""
FILES = (*SETS, "paper_driver_900N_controller", "paper_driver_900N_reference")
"""The .ssv files by stem."""
CONTROLLER_DEFAULTS = {
    "use_fuzzy": True,
    "control_law": 0,
    "observer_bandwidth_l": 40.0,
    "observer_bandwidth_gamma": 40.0,
}
LEGS = ("plant.l1", "plant.l2", "plant.l3", "plant.gamma")


@pytest.fixture(scope="module")
def archive(fmu_dir, tmp_path_factory) -> Path:
    return build_ssp(tmp_path_factory.mktemp("ssp") / "FuzzyDSCPlatform.ssp", fmu_dir)


@pytest.fixture(scope="module")
def unpacked(archive, tmp_path_factory) -> Path:
    dest = tmp_path_factory.mktemp("unpacked")
    with zipfile.ZipFile(archive) as zf:
        zf.extractall(dest)
    return dest


@pytest.fixture
def variant(unpacked, tmp_path):
    """A copy of the unpacked SSP whose SSD is edited with (old, new) text replacements."""

    def make(*replacements: tuple[str, str], ssd: str | None = None) -> Path:
        dest = tmp_path / "variant"
        if not dest.exists():
            shutil.copytree(unpacked, dest)
        text = (dest / "SystemStructure.ssd").read_text() if ssd is None else ssd
        for old, new in replacements:
            assert old in text, old
            text = text.replace(old, new)
        (dest / "SystemStructure.ssd").write_text(text)
        return dest

    return make


def schema(name: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(SCHEMA_DIR / name)))


def effective(system, component: str, variable: str):
    """A variable's value in a System: its parameter, else the FMU's start value."""
    if variable in system.components[component].parameters:
        return system.components[component].parameters[variable]
    md = fmpy.read_model_description(str(system.components[component].fmu), validate=False)
    v = next(v for v in md.modelVariables if v.name == variable)
    return {"true": True, "false": False}.get(v.start, v.start) if v.type == "Boolean" else float(v.start)


# ------------------------------------------------------------------------------------------ sources, build
def test_sources_validate_against_the_ssp_1_0_schemas() -> None:
    ssd = schema("SystemStructureDescription.xsd")
    assert ssd.validate(etree.parse(str(SOURCES / "SystemStructure.ssd"))), ssd.error_log
    ssv = schema("SystemStructureParameterValues.xsd")
    files = sorted(SOURCES.glob("*.ssv"))
    assert {f.stem for f in files} == set(FILES)
    for path in files:
        assert ssv.validate(etree.parse(str(path))), (path, ssv.error_log)


def test_ssd_is_written_for_libcosim_and_fmpy() -> None:
    text = (SOURCES / "SystemStructure.ssd").read_text()
    root = etree.parse(str(SOURCES / "SystemStructure.ssd")).getroot()
    assert root.prefix == "ssd" and "<ssd:System " in text and "<ssc:Real " in text
    ns = ssp_module.NS
    connectors = root.findall(".//ssd:Connector", ns)
    assert connectors and all(len(c) == 1 and c[0].prefix == "ssc" for c in connectors)
    assert all(c.find("ssc:Real", ns) is None or c.find("ssc:Real", ns).get("unit") for c in connectors)
    fixed = root.find(
        "ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm/osp:FixedStepAlgorithm", ns
    )
    assert fixed.get("baseStepSize") == "0.001"
    assert not fixed.getparent().attrib and fixed.getparent().nsmap == root.nsmap
    pairs = [
        (
            f"{c.get('startElement')}.{c.get('startConnector')}",
            f"{c.get('endElement')}.{c.get('endConnector')}",
        )
        for c in root.findall(".//ssd:Connection", ns)
    ]
    assert pairs == list(CONNECTIONS)


def test_build_writes_the_archive(archive) -> None:
    with zipfile.ZipFile(archive) as zf:
        names = zf.namelist()
    assert names[0] == "SystemStructure.ssd"
    assert sorted(names[1:]) == sorted(
        [f"resources/{s}.ssv" for s in FILES]
        + ["resources/recorded_profile.csv"]
        + ["resources/FuzzyDSCController.fmu", "resources/MotionReference.fmu", "resources/Platform4DOF.fmu"]
    )


def test_build_refuses_missing_fmus(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="MotionReference.fmu"):
        build_ssp(tmp_path / "x.ssp", tmp_path)
    assert not (tmp_path / "x.ssp").exists()


def test_validate_ssp_is_clean(archive, unpacked) -> None:
    assert validate_ssp(archive) == []
    assert validate_ssp(unpacked) == []


def test_validate_ssp_reports_problems(variant) -> None:
    path = variant(
        (
            '<ssd:Connector name="F_ff4" kind="output"><ssc:Real unit="N.m"/></ssd:Connector>',
            '<ssd:Connector name="F_ff4" kind="output"/>',
        ),
        ('name="FuzzyDSCPlatform" description="reference', 'description="reference'),
    )
    problems = validate_ssp(path)
    assert any("attribute 'name' is required" in p and "SystemStructure.ssd, line" in p for p in problems)
    assert any("F_ff4" in p and "libcosim needs one" in p for p in problems)


def test_validate_ssp_reports_prefixes_libcosim_cannot_read(variant, unpacked) -> None:
    ssv = (
        (unpacked / "resources" / "dsc_only.ssv")
        .read_text()
        .replace("ssv:", "v:")
        .replace("xmlns:ssv", "xmlns:v")
    )
    path = variant()
    (path / "resources" / "dsc_only.ssv").write_text(ssv)
    problems = validate_ssp(path)
    assert problems and all("dsc_only.ssv" in p and "literal prefix 'ssv:'" in p for p in problems)
    # cosim's own reader is namespace-aware and reads it anyway
    assert load_ssp(path, "dsc_only").components["controller"].parameters == {
        **CONTROLLER_DEFAULTS,
        "use_fuzzy": False,
    }


# ------------------------------------------------------------------------------------------ load_ssp
@pytest.mark.parametrize("source", ["archive", "unpacked"])
def test_load_gives_the_paper_system(source, request, fmu_dir) -> None:
    system = load_ssp(request.getfixturevalue(source))
    paper = paper_system(fmu_dir)
    assert system.name == paper.name == "FuzzyDSCPlatform"
    assert list(system.components) == list(paper.components)
    for name, component in system.components.items():
        assert component.fmu.name == paper.components[name].fmu.name and component.fmu.is_file()
        assert component.step_multiple == 1
    assert system.connections == paper.connections
    for component, variable in (("controller", "use_fuzzy"), ("plant", "m_h"), ("plant", "x_h")):
        assert effective(system, component, variable) == effective(paper, component, variable)
    assert system.components["plant"].parameters == {"m_h": 900 / 9.8, "x_h": 0.0, "y_h": 0.0}
    assert system.metadata["default_experiment"] == {"start": 0.0, "stop": 10.0, "step": 0.001}
    assert system.metadata["parameter_set"] == "paper_driver_900N"
    assert system.metadata["parameter_sets"] == sorted(SETS)
    assert system.metadata["unconnected_inputs"] == ["plant.F_dist"]


def test_loaded_system_runs_like_the_paper_system(archive, fmu_dir) -> None:
    ours = simulate(load_ssp(archive), stop_time=0.3, step=1e-3, record=LEGS)
    theirs = simulate(paper_system(fmu_dir), stop_time=0.3, step=1e-3, record=LEGS)
    np.testing.assert_array_equal(ours.rows, theirs.rows)
    assert ours.metadata["parameter_set"] == "paper_driver_900N"
    assert ours.metadata["unconnected_inputs"] == ["plant.F_dist"]


@pytest.mark.parametrize(
    "name, component, expected",
    [
        ("paper_driver_900N", "plant", {"m_h": 900 / 9.8, "x_h": 0.0, "y_h": 0.0}),
        ("empty_platform", "plant", {"m_h": 0.0, "x_h": 0.0, "y_h": 0.0}),
        ("heavy_driver_1500N", "plant", {"m_h": 1500 / 9.8, "x_h": 0.0, "y_h": 0.0}),
        ("person_off_centre", "plant", {"m_h": 900 / 9.8, "x_h": 0.03, "y_h": 0.0}),
        ("dsc_only", "controller", {**CONTROLLER_DEFAULTS, "use_fuzzy": False}),
        (
            "improved_controller",
            "controller",
            {**CONTROLLER_DEFAULTS, "control_law": 1, "use_fuzzy": False},
        ),
    ],
)
def test_each_parameter_set_applies_after_the_defaults(archive, name, component, expected) -> None:
    system = load_ssp(archive, parameter_set=name)
    assert system.components[component].parameters == expected
    assert system.metadata["parameter_set"] == name
    if component == "controller":
        assert system.components["plant"].parameters["m_h"] == 900 / 9.8


def test_parameter_set_by_file_stem_or_set_name(variant) -> None:
    path = variant(("resources/empty_platform.ssv", "resources/nobody.ssv"))
    (path / "resources" / "empty_platform.ssv").rename(path / "resources" / "nobody.ssv")
    for name in ("nobody", "empty_platform"):
        system = load_ssp(path, parameter_set=name)
        assert system.components["plant"].parameters["m_h"] == 0.0
        assert system.metadata["parameter_set"] == name
    # a set spanning components is picked whole by its name, one part by its file stem
    both = load_ssp(path, "paper_driver_900N")
    assert both.components["controller"].parameters == CONTROLLER_DEFAULTS
    assert both.components["reference"].parameters == {"profile": 0, "table_file": ""}
    part = load_ssp(path, "paper_driver_900N_controller")
    assert part.components == both.components
    with pytest.raises(SspError, match=r"no parameter set named 'nobody_else'; the sets are dsc_only, "):
        load_ssp(path, parameter_set="nobody_else")
    # an unbound .ssv file is picked by name at the system level (names start with the component)
    (path / "resources" / "light.ssv").write_text(
        (path / "resources" / "nobody.ssv")
        .read_text()
        .replace('name="empty_platform"', 'name="light"')
        .replace('name="m_h"><ssv:Real value="0"', 'name="plant.m_h"><ssv:Real value="50"')
    )
    assert load_ssp(path, "light").components["plant"].parameters["m_h"] == 50.0
    assert load_ssp(path).components["plant"].parameters["m_h"] == 900 / 9.8


def test_inline_sets_prefix_and_precedence(variant) -> None:
    """Inline ParameterValues; a system-level binding with prefix wins over the component level."""
    last = '          <ssd:ParameterBinding source="resources/paper_driver_900N_controller.ssv"/>\n        </ssd:ParameterBindings>'
    path = variant(
        (
            last,
            last.replace("</ssd:ParameterBindings>", "") + "  <ssd:ParameterBinding><ssd:ParameterValues>"
            '<ssv:ParameterSet version="1.0" name="inline_dsc"><ssv:Parameters><ssv:Parameter name="use_fuzzy">'
            '<ssv:Boolean value="0"/></ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
            "</ssd:ParameterBinding>\n        </ssd:ParameterBindings>",
        ),
        (
            'one flat system">\n',
            'one flat system">\n    <ssd:ParameterBindings><ssd:ParameterBinding '
            'source="resources/light.ssv" prefix="plant."/></ssd:ParameterBindings>\n',
        ),
    )
    light = (path / "resources" / "paper_driver_900N.ssv").read_text()
    light = light.replace('name="paper_driver_900N"', 'name="light"').replace('"91.83673469387755"', '"50"')
    (path / "resources" / "light.ssv").write_text(light)
    assert validate_ssp(path) == []
    for source in (path, path / "SystemStructure.ssd"):
        system = load_ssp(source)
        assert system.components["controller"].parameters == {**CONTROLLER_DEFAULTS, "use_fuzzy": False}
        assert system.components["plant"].parameters == {"m_h": 50.0, "x_h": 0.0, "y_h": 0.0}
        assert system.metadata["parameter_set"] == "paper_driver_900N+light"
    # picking a set re-applies it as bound, after everything else
    assert load_ssp(path, "paper_driver_900N").components["plant"].parameters["m_h"] == 900 / 9.8
    assert load_ssp(path, "paper_driver_900N").components["controller"].parameters["use_fuzzy"] is True
    assert load_ssp(path, "inline_dsc").metadata["parameter_set"] == "inline_dsc"


def test_cli_run_with_a_parameter_set(archive, tmp_path, capsys) -> None:
    out = tmp_path / "run.csv"
    code = cli_main(
        [
            "run",
            str(archive),
            "--parameter-set",
            "empty_platform",
            "--stop-time",
            "0.02",
            "-q",
            "--record",
            "plant.l1",
            "-o",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    meta = json.loads(out.with_name("run.csv.json").read_text())["metadata"]
    assert meta["parameter_set"] == "empty_platform"
    assert meta["components"]["plant"]["parameters"]["m_h"] == 0.0
    assert meta["step_s"] == 0.001 and meta["stop_time_s"] == 0.02
    assert meta["ssp"] == str(archive)  # the archive, not its extraction folder (deleted by then)
    assert "ssp_package" not in meta
    assert cli_main(["run", str(archive), "--parameter-set", "nope", "-q", "-o", str(out)]) == 1
    assert "no parameter set named 'nope'" in capsys.readouterr().err


def test_cli_info_describes_the_ssp(archive, capsys) -> None:
    assert cli_main(["info", str(archive)]) == 0
    text = capsys.readouterr().out
    assert text == describe_ssp(archive) + "\n"
    for part in (
        "default experiment: 0 .. 10 s, step 0.001 s",
        "plant: resources/Platform4DOF.fmu",
        "connections (20):",
        "controller.F1 -> plant.F1",
        "paper_driver_900N",
        "default, bound to plant",
        "dsc_only (resources/dsc_only.ssv; bound to controller): use_fuzzy = false",
        "recorded_profile (resources/recorded_profile.ssv; bound to reference): profile = 2, "
        "table_file = 'recorded_profile.csv'",
        "unconnected inputs (start values used): plant.F_dist = 0",
    ):
        assert part in text


def test_linear_transformation(variant, archive) -> None:
    line = (
        '<ssd:Connection startElement="controller" startConnector="F1" endElement="plant" endConnector="F1"/>'
    )
    path = variant(
        (line, line[:-2] + '><ssc:LinearTransformation factor="0.5" offset="10"/></ssd:Connection>')
    )
    system = load_ssp(path)
    scaled = [c for c in system.connections if c.target == "plant.F1"]
    assert [(c.factor, c.offset) for c in scaled] == [(0.5, 10.0)]
    assert all((c.factor, c.offset) == (1.0, 0.0) for c in system.connections if c.target != "plant.F1")
    record = ("controller.F1", "plant.F1_applied", "plant.F2_applied", "controller.F2")
    ours = simulate(system, stop_time=0.1, step=1e-3, record=record)
    plain = simulate(load_ssp(archive), stop_time=0.1, step=1e-3, record=record)
    # the plant reports the force applied in the step just taken: the transformed controller output before it
    np.testing.assert_allclose(
        ours["plant.F1_applied"][1:], 0.5 * ours["controller.F1"][:-1] + 10.0, rtol=1e-12
    )
    np.testing.assert_allclose(ours["plant.F2_applied"][1:], ours["controller.F2"][:-1], rtol=1e-12)
    assert np.max(np.abs(ours["plant.F1_applied"] - plain["plant.F1_applied"])) > 10.0


def test_unit_mismatch_needs_a_linear_transformation(variant) -> None:
    path = variant(
        (
            '<ssd:Connector name="l1" kind="input"><ssc:Real unit="m"/>',
            '<ssd:Connector name="l1" kind="input"><ssc:Real unit="rad"/>',
        )
    )
    with pytest.raises(
        SspError,
        match=r"SystemStructure.ssd, line \d+, <ssd:Connector name=\"l1\">: connector unit "
        r"'rad' but resources/FuzzyDSCController.fmu declares l1 in 'm'",
    ):
        load_ssp(path)


def test_unconnected_inputs_are_recorded(variant) -> None:
    line = (
        '<ssd:Connection startElement="controller" startConnector="F3" endElement="plant" endConnector="F3"/>'
    )
    system = load_ssp(variant((line, "")))
    assert system.metadata["unconnected_inputs"] == ["plant.F3", "plant.F_dist"]


def test_unconnected_input_without_start_value_is_an_error(variant) -> None:
    path = variant()
    fmu = path / "resources" / "Platform4DOF.fmu"
    original = fmu.read_bytes()
    fmu.unlink()
    with zipfile.ZipFile(io.BytesIO(original)) as src, zipfile.ZipFile(fmu, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                root = etree.fromstring(data)
                real = root.find("ModelVariables/ScalarVariable[@name='F_dist']/Real")
                del real.attrib["start"]
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            dst.writestr(info, data)
    with pytest.raises(
        SspError,
        match=r"<ssd:Component name=\"plant\" source=\"resources/Platform4DOF.fmu\">: "
        r"input plant.F_dist is not connected and has no start value",
    ):
        load_ssp(path)


# ------------------------------------------------------------------------------------------ malformed files
def test_missing_attribute(variant) -> None:
    path = variant(
        ('<ssd:Component name="plant" source="resources/Platform4DOF.fmu"', '<ssd:Component name="plant"')
    )
    with pytest.raises(SspError) as info:
        load_ssp(path)
    message = str(info.value)
    assert "SystemStructure.ssd, line" in message and "ssd:Component" in message
    assert "The attribute 'source' is required but missing" in message


def test_wrong_namespace(variant) -> None:
    path = variant(
        (
            'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"',
            'xmlns:ssd="http://ssp-standard.org/SSP2/SystemStructureDescription"',
        )
    )
    with pytest.raises(
        SspError,
        match=r"SystemStructure.ssd, line \d+, <\{http://ssp-standard.org/SSP2/"
        r"SystemStructureDescription\}SystemStructureDescription.*expected the root "
        r"element ssd:SystemStructureDescription",
    ):
        load_ssp(path)


def test_unknown_component_source(variant) -> None:
    path = variant(('source="resources/Platform4DOF.fmu"', 'source="resources/Platform5DOF.fmu"'))
    with pytest.raises(
        SspError,
        match=r"SystemStructure.ssd, line \d+, <ssd:Component name=\"plant\" "
        r"source=\"resources/Platform5DOF.fmu\">: component source "
        r"'resources/Platform5DOF.fmu' does not exist in the package",
    ):
        load_ssp(path)
    outside = variant(
        ('source="resources/Platform5DOF.fmu"', 'source="../unpacked/resources/Platform4DOF.fmu"')
    )
    with pytest.raises(SspError, match="points outside the package"):
        load_ssp(outside)


def test_unknown_connector_and_bad_parameter_name(variant) -> None:
    path = variant(
        (
            'startConnector="F3" endElement="plant" endConnector="F3"',
            'startConnector="F4" endElement="plant" endConnector="F3"',
        )
    )
    with pytest.raises(
        SspError,
        match=r"<ssd:Connection startElement=\"controller\" startConnector=\"F4\" "
        r"endElement=\"plant\" endConnector=\"F3\">: component 'controller' has no "
        r"connector 'F4'",
    ):
        load_ssp(path)
    path = variant(('startConnector="F4"', 'startConnector="F3"'))
    ssv = path / "resources" / "heavy_driver_1500N.ssv"
    ssv.write_text(ssv.read_text().replace('"m_h"', '"m_hh"'))
    with pytest.raises(
        SspError,
        match=r"heavy_driver_1500N.ssv, line \d+, <ssv:Parameter name=\"m_hh\">: "
        r"component 'plant' \(Platform4DOF\) has no variable 'm_hh'.*did you mean m_h",
    ):
        load_ssp(path, "heavy_driver_1500N")
    ssv.write_text(ssv.read_text().replace('"m_hh"', '"m_h"'))
    bound = path / "resources" / "paper_driver_900N.ssv"
    bound.write_text(bound.read_text().replace('"m_h"', '"plant.m_h"'))
    with pytest.raises(
        SspError,
        match=r"paper_driver_900N.ssv, line \d+.*no variable 'plant.m_h' \(applied as "
        r"bound to 'plant'",
    ):
        load_ssp(path)


def test_not_well_formed_and_bad_value(variant) -> None:
    path = variant(("</ssd:Connections>", "</ssd:Connection>"))
    with pytest.raises(SspError, match=r"SystemStructure.ssd: not well-formed XML"):
        load_ssp(path)
    path = variant(("</ssd:Connection>", "</ssd:Connections>"), ('baseStepSize="0.001"', 'baseStepSize="0"'))
    with pytest.raises(SspError, match=r"<osp:FixedStepAlgorithm>: baseStepSize must be a number > 0"):
        load_ssp(path)


def test_missing_package(tmp_path) -> None:
    with pytest.raises(FileNotFoundError):
        load_ssp(tmp_path / "nope.ssp")
    (tmp_path / "empty").mkdir()
    with pytest.raises(SspError, match="no SystemStructure.ssd in this folder"):
        load_ssp(tmp_path / "empty")
    (tmp_path / "text.ssp").write_text("not a zip")
    with pytest.raises(SspError, match="not a readable SSP"):
        load_ssp(tmp_path / "text.ssp")


# ------------------------------------------------------------------------------------------ lifetime
def test_extracted_folder_lives_with_the_system(archive) -> None:
    system = load_ssp(archive)
    package = system.metadata["ssp_package"]
    root = package.root
    assert package.owned and root.is_dir() and system.components["plant"].fmu.is_relative_to(root)
    assert copy.deepcopy(system).metadata["ssp_package"] is package
    clone = pickle.loads(pickle.dumps(system))
    assert clone.metadata["ssp_package"].root == root and not clone.metadata["ssp_package"].owned
    del clone
    gc.collect()
    assert root.is_dir()  # an unpickled copy never removes the folder
    result = simulate(system, stop_time=0.002, step=1e-3, record=("plant.l1",))
    assert result.metadata["ssp_package"] is package
    del system, package, result
    gc.collect()
    assert not root.exists()


def test_extracted_folder_is_removed_at_exit(archive) -> None:
    code = (
        "import sys; from cosim.ssp import load_ssp; s = load_ssp(sys.argv[1]); "
        "print(s.metadata['ssp_package'].root); sys.modules['__main__'].keep = s"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(archive)], capture_output=True, text=True, timeout=120, check=True
    )
    root = Path(out.stdout.strip().splitlines()[-1])
    assert root.name.startswith("fdsc_ssp_") and not root.exists()


def test_unpacked_folder_is_used_in_place(unpacked) -> None:
    system = load_ssp(unpacked)
    assert system.components["plant"].fmu == (unpacked / "resources" / "Platform4DOF.fmu").resolve()
    system.metadata["ssp_package"].cleanup()
    assert unpacked.is_dir()


# ------------------------------------------------------------------------------------------ hostile input
@pytest.fixture
def private_tmp(tmp_path, monkeypatch) -> Path:
    """Extraction folders go to tmp_path/tmp, so a test can see that nothing is left or written elsewhere."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


def hostile(path: Path, members: list[tuple[zipfile.ZipInfo | str, bytes]], base: Path | None = None) -> Path:
    """An archive with the clean SSP's files (when ``base`` is given) plus ``members``."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        if base is not None:
            for file in sorted(base.rglob("*")):
                if file.is_file():
                    zf.write(file, file.relative_to(base).as_posix())
        for info, data in members:
            zf.writestr(info, data)
    return path


def files_under(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*")}


@pytest.mark.parametrize(
    "member, problem",
    [
        ("../evil.txt", "'..' in its path"),
        ("resources/../../evil.txt", "'..' in its path"),
        ("..\\evil.txt", "a backslash"),
        ("ABSOLUTE", "an absolute path"),
        ("C:/evil.txt", "an absolute path"),
    ],
)
def test_path_traversal_is_refused(tmp_path, private_tmp, unpacked, member, problem) -> None:
    if member == "ABSOLUTE":
        member = str(tmp_path / "evil.txt")
    path = hostile(tmp_path / "bad.ssp", [(member, b"pwned")], base=unpacked)
    before = files_under(tmp_path)
    with pytest.raises(SspError, match=rf"bad.ssp: refusing archive member .* with {problem}"):
        load_ssp(path)
    assert files_under(tmp_path) == before and not list(private_tmp.iterdir())
    assert validate_ssp(path)[0].startswith(f"{path}: refusing archive member")


def test_symlink_member_is_refused(tmp_path, private_tmp, unpacked) -> None:
    link = zipfile.ZipInfo("resources/link.fmu")
    link.external_attr = (stat.S_IFLNK | 0o777) << 16
    path = hostile(tmp_path / "bad.ssp", [(link, str(tmp_path / "target").encode())], base=unpacked)
    with pytest.raises(
        SspError, match=r"refusing archive member 'resources/link.fmu': it is a symbolic link"
    ):
        load_ssp(path)
    assert not list(private_tmp.iterdir())


def test_zip_bomb_is_refused(tmp_path, private_tmp, unpacked, monkeypatch) -> None:
    path = hostile(tmp_path / "bomb.ssp", [("resources/zeros.bin", bytes(20 << 20))], base=unpacked)
    assert path.stat().st_size < 3 << 20
    with pytest.raises(
        SspError,
        match=r"'resources/zeros.bin': 20971520 bytes compressed to \d+ \(ratio above "
        r"100, a zip bomb\?\)",
    ):
        load_ssp(path)
    assert not list(private_tmp.iterdir())
    # the total size is bounded too, whatever the ratio
    monkeypatch.setattr(ssp_archive, "MAX_UNCOMPRESSED_BYTES", 1 << 20)
    path = hostile(tmp_path / "big.ssp", [("resources/noise.bin", os.urandom(2 << 20))])
    with pytest.raises(
        SspError,
        match=r"big.ssp: the archive expands to 2097152 bytes, more than the limit of "
        r"1048576 \(a zip bomb\?\)",
    ):
        load_ssp(path)
    assert not list(private_tmp.iterdir())


def test_member_larger_than_declared_is_refused(tmp_path, private_tmp) -> None:
    path = hostile(tmp_path / "liar.ssp", [("SystemStructure.ssd", b"x" * 4096)])
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("SystemStructure.ssd")
    # shrink the declared size in the local header and the central directory: 4096 -> 16 bytes
    for offset in (info.header_offset + 22, data.rfind(b"PK\x01\x02") + 24):
        assert int.from_bytes(data[offset : offset + 4], "little") == 4096
        data[offset : offset + 4] = (16).to_bytes(4, "little")
    path.write_bytes(bytes(data))
    with pytest.raises(
        SspError,
        match="liar.ssp: (archive member 'SystemStructure.ssd' expands beyond its declared "
        "size|cannot extract archive member 'SystemStructure.ssd')",
    ):
        load_ssp(path)
    assert not list(private_tmp.iterdir())


XXE = """<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE ssd:SystemStructureDescription [<!ENTITY secret SYSTEM "file://{secret}">]>
"""
LAUGHS = """<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY l1 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
<!ENTITY l2 "&l1;&l1;&l1;&l1;&l1;&l1;&l1;&l1;&l1;&l1;"><!ENTITY l3 "&l2;&l2;&l2;&l2;&l2;&l2;&l2;&l2;&l2;&l2;">
<!ENTITY l4 "&l3;&l3;&l3;&l3;&l3;&l3;&l3;&l3;&l3;&l3;"><!ENTITY l5 "&l4;&l4;&l4;&l4;&l4;&l4;&l4;&l4;&l4;&l4;">
<!ENTITY l6 "&l5;&l5;&l5;&l5;&l5;&l5;&l5;&l5;&l5;&l5;"><!ENTITY l7 "&l6;&l6;&l6;&l6;&l6;&l6;&l6;&l6;&l6;&l6;">
<!ENTITY l8 "&l7;&l7;&l7;&l7;&l7;&l7;&l7;&l7;&l7;&l7;"><!ENTITY l9 "&l8;&l8;&l8;&l8;&l8;&l8;&l8;&l8;&l8;&l8;">]>
"""


def test_external_entity_is_refused(tmp_path, private_tmp, unpacked) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_text("top secret")
    text = (unpacked / "SystemStructure.ssd").read_text().split("\n", 1)[1]
    text = XXE.format(secret=secret) + text.replace(
        'description="reference', 'description="&secret; reference'
    )
    folder = tmp_path / "xxe"
    shutil.copytree(unpacked, folder)
    (folder / "SystemStructure.ssd").write_text(text)
    path = hostile(tmp_path / "xxe.ssp", [], base=folder)
    for source in (path, folder):
        with pytest.raises(SspError, match=r"SystemStructure.ssd: refusing XML with a DTD") as info:
            load_ssp(source)
        assert "top secret" not in str(info.value)
        assert validate_ssp(source) == [str(info.value)]
    assert not list(private_tmp.iterdir())


def test_billion_laughs_is_refused(tmp_path, private_tmp, unpacked) -> None:
    folder = tmp_path / "laughs"
    shutil.copytree(unpacked, folder)
    ssv = folder / "resources" / "paper_driver_900N.ssv"
    body = ssv.read_text().split("\n", 1)[1].replace('description="', 'description="&l9;')
    ssv.write_text(LAUGHS + body)
    path = hostile(tmp_path / "laughs.ssp", [], base=folder)
    with pytest.raises(
        SspError, match=r"laughs.ssp: resources/paper_driver_900N.ssv: refusing XML with a DTD"
    ):
        load_ssp(path)
    assert not list(private_tmp.iterdir())
