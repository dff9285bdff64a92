"""What the build puts into each FMU: the slave script, pythonfmu, and only the modules the slaves import;
and the closed loop runs on those modules alone."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import PurePosixPath

import pytest

from fmu_export.build import ROOT, bundled_modules, runtime_modules
from fmu_export.recipes import RECIPES

DEVELOPMENT_FILES = ("generate_dynamics.py", "generate_parameters.py", "reference_result.py")
"""Modules of the FMU packages that only the repository uses."""


def members(fmu_dir, name: str) -> list[str]:
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as archive:
        return archive.namelist()


@pytest.mark.parametrize("recipe", RECIPES, ids=[r.name for r in RECIPES])
def test_fmus_carry_only_what_runs_inside_them(fmu_dir, recipe) -> None:
    names = members(fmu_dir, recipe.name)
    assert "modelDescription.xml" in names
    assert f"binaries/linux64/{recipe.name}.so" in names
    assert f"resources/{recipe.script.name}" in names  # the slave script, at the top of resources/
    bundled = [PurePosixPath(n).relative_to("resources") for n in names if n.startswith("resources/")]
    ours = [p for p in bundled if p.parts[0] in recipe.packages]
    # only Python modules: no CSV, PNG, README, C sources (native/), tests or caches
    assert all(p.suffix == ".py" for p in ours), [str(p) for p in ours if p.suffix != ".py"]
    assert not [p for p in ours if set(p.parts) & {"native", "tests", "__pycache__"}]
    assert not [p for p in ours if p.name in DEVELOPMENT_FILES]
    assert not [p for p in ours if p.name == recipe.script.name]  # not twice
    # exactly the modules the slaves import from these packages, directly or through each other
    expected = {
        PurePosixPath(path.relative_to(ROOT).as_posix())
        for files in bundled_modules(recipe).values()
        for path in files
    }
    assert set(ours) == expected
    own = runtime_modules(recipe.script, recipe.packages)
    assert {PurePosixPath(p.relative_to(ROOT).as_posix()) for f in own.values() for p in f} <= expected
    for package in {p.parts[0] for p in ours}:
        assert PurePosixPath(package, "__init__.py") in ours
    extra = [p for p in bundled if p.parts[0] not in recipe.packages]
    assert {p.parts[0] for p in extra} <= {"pythonfmu", recipe.script.name, "slavemodule.txt"}


def test_the_import_closure_follows_the_slaves_imports() -> None:
    closure = {r.name: runtime_modules(r.script, r.packages) for r in RECIPES}
    plant, controller, reference = (
        closure[n] for n in ("Platform4DOF", "FuzzyDSCController", "MotionReference")
    )
    names = {package: {p.name for p in files} for package, files in plant.items()}
    assert set(plant) == {"plant_fmu", "fmu_support"}  # the plant needs nothing of the controller
    assert {"platform.py", "dynamics.py", "dynamics_generated.py", "integrator.py", "variables.py"} <= names[
        "plant_fmu"
    ]
    assert not set(DEVELOPMENT_FILES) & names["plant_fmu"]
    assert {"slave.py", "variables.py", "kinematics.py", "__init__.py"} == {
        p.name for p in plant["fmu_support"]
    }
    assert {"dsc.py", "fuzzy.py", "reference.py"} <= {p.name for p in controller["controller_fmu"]}
    assert "fuzzy_dsc_controller_fmu.py" not in {p.name for p in reference["controller_fmu"]}


def test_a_bundled_package_serves_every_fmu_of_the_loop() -> None:
    """In a Python host the FMUs share sys.modules: whichever FMU is instantiated first provides plant_fmu
    to the others, so each copy holds what every slave needs from it."""
    bundles = {r.name: bundled_modules(r) for r in RECIPES}
    copies = [bundle["plant_fmu"] for bundle in bundles.values() if "plant_fmu" in bundle]
    assert len(copies) >= 3 and all(copy == copies[0] for copy in copies)
    reference = bundles["MotionReference"]
    assert "platform.py" in {p.name for p in reference["plant_fmu"]}  # the plant's, in the reference FMU


LOOP_ON_BUNDLED_MODULES = """
import sys
from cosim.master import simulate
from fdsc_apps.scenario import paper_system
# forget the installed FMU packages: the FMUs must run on the modules they bundle
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
sys.path[:] = [p for p in sys.path if p not in ("", ".", sys.argv[2])]
for name in [m for m in sys.modules if m.split(".")[0] in ("plant_fmu", "controller_fmu", "fmu_support")]:
    del sys.modules[name]
result = simulate(paper_system(sys.argv[1]), stop_time=0.05)
import plant_fmu
assert "/resources/" in plant_fmu.__file__, plant_fmu.__file__
print(len(result.rows), plant_fmu.__file__)
"""


def test_the_loop_runs_on_the_bundled_modules_alone(fmu_dir, tmp_path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", LOOP_ON_BUNDLED_MODULES, str(fmu_dir), str(ROOT)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split()[0] == "51"
