"""The import graph of fdsc's packages: acyclic (module- and function-level imports alike), layered (FMU
packages <- cosim <- fmu_export <- fdsc_apps <- fdsc, each importing only downwards), and imports at module
level except the optional heavy ones (the command line imports each command's needs when it runs)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fmu_export.build import module_imports
from fmu_export.recipes import FMU_PACKAGES

ROOT = Path(__file__).resolve().parent.parent
SUPPORT = "fmu_support"
MASTER, EXPORTER, APPLICATIONS, COMMAND_LINE = "cosim", "fmu_export", "fdsc_apps", "fdsc"
PACKAGES = (*FMU_PACKAGES, SUPPORT, MASTER, EXPORTER, APPLICATIONS, COMMAND_LINE)
LAZY_ALLOWED = {
    "matplotlib",
    "mpl_toolkits",
    "fdsc_apps.plots",
    "tqdm",
    "dask",
    "pyarrow",
    "yaml",
    "libcosimpy",
    "ecospy",
    "h5py",
}
"""What the library packages may import inside a function (project modules by name, others by top-level
package): optional or heavy modules that only one command needs (fdsc_apps.plots is matplotlib;
mpl_toolkits is its 3D toolkit; libcosimpy and ecospy are the other tools ``fdsc crosscheck`` imports, when
they are installed)."""
MAY_IMPORT = {
    SUPPORT: set(),
    **{package: {SUPPORT} for package in FMU_PACKAGES},
    MASTER: set(),
    EXPORTER: {MASTER, SUPPORT, *FMU_PACKAGES},
    APPLICATIONS: {MASTER, EXPORTER, SUPPORT, *FMU_PACKAGES},
    COMMAND_LINE: {MASTER, EXPORTER, APPLICATIONS},
}
"""Which of the project's packages each package may import (beside itself), function-level imports included."""
SHARED_CORES = {"controller_fmu": {"plant_fmu"}, "cueing_fmu": {"plant_fmu"}}
"""The sibling imports still allowed: the controller and the cueing use the platform's model (parameters,
kinematics, reduced model) from plant_fmu; moving it below them (into fmu_support or a package of its own)
would end these two exceptions."""


def _modules() -> dict[str, Path]:
    modules = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


MODULES = _modules()


def _imports(name: str, path: Path) -> list[tuple[str, bool]]:
    """(imported module, inside a function) for every import of the module ``name`` that names a module
    (``from a import b`` gives ``a``, and ``a.b`` only when b is a module)."""
    return [
        (target, inside)
        for target, inside in module_imports(path, name)
        if target in MODULES or target.split(".")[0] not in PACKAGES
    ]


def _graph() -> dict[str, set[str]]:
    """Module -> the project modules importing it runs: the module itself and its packages' __init__
    (except the importer's own packages, which are already being imported when it runs)."""
    graph: dict[str, set[str]] = {name: set() for name in MODULES}
    for name, path in MODULES.items():
        own = {".".join(name.split(".")[:depth]) for depth in range(1, name.count(".") + 1)}
        for target, _ in _imports(name, path):
            parts = target.split(".")
            for depth in range(1, len(parts) + 1):
                prefix = ".".join(parts[:depth])
                if prefix in MODULES and prefix not in own and prefix != name:
                    graph[name].add(prefix)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    for start in sorted(graph):
        if state.get(start):
            continue
        path = [start]
        stack = [iter(sorted(graph[start]))]
        state[start] = 1
        while stack:
            child = next(stack[-1], None)
            if child is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(child) == 1:
                return path[path.index(child) :] + [child]
            elif not state.get(child):
                state[child] = 1
                path.append(child)
                stack.append(iter(sorted(graph[child])))
    return None


def test_the_graph_sees_every_kind_of_import() -> None:
    graph = _graph()
    assert "cosim.errors" in graph["cosim.master"]  # relative, module level
    assert "fdsc_apps.plots" in graph["fdsc_apps.paper"]  # relative, inside a function
    assert "fdsc_apps.drive" in graph["fdsc.cli"]  # absolute, inside a function
    assert "cosim.ssp" in graph["cosim.sweep.worker"]  # two levels up: the package __init__ runs
    assert "cosim.sweep" not in graph["cosim.sweep.runner"]  # its own package is already being imported
    assert "fmu_support.variables" in graph["plant_fmu.variables"]  # absolute
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_no_import_cycles() -> None:
    cycle = _cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_every_package_imports_only_the_layers_below_it() -> None:
    """cosim imports no FMU package, no exporter, no application; the exporter no application; an FMU
    package neither cosim nor the exporter nor an application, and no sibling FMU package (what two share
    is in fmu_support, except :data:`SHARED_CORES`); module- and function-level imports alike."""
    assert set(MAY_IMPORT) == set(PACKAGES)
    wrong = []
    for name, path in MODULES.items():
        package = name.split(".")[0]
        allowed = {package} | MAY_IMPORT[package] | SHARED_CORES.get(package, set())
        for target, _ in _imports(name, path):
            if target.split(".")[0] in PACKAGES and target.split(".")[0] not in allowed:
                wrong.append(f"{name} imports {target}")
    assert not wrong, "imports against the layering:\n" + "\n".join(sorted(set(wrong)))


def test_the_layer_check_sees_a_wrong_import(tmp_path) -> None:
    """The check above reads the same imports the graph does: a cosim module importing an FMU package or the
    exporter inside a function is seen."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from plant_fmu import parameters\n    import fmu_export.build\n")
    found = {target for target, inside in module_imports(bad, "cosim.bad") if inside}
    assert {"plant_fmu", "fmu_export.build"} <= found


@pytest.mark.parametrize(
    "name", sorted(n for n in MODULES if n.split(".")[0] in (MASTER, EXPORTER, APPLICATIONS))
)
def test_the_library_packages_import_at_module_level(name) -> None:
    lazy = {
        target if target in MODULES else target.split(".")[0]
        for target, inside in _imports(name, MODULES[name])
        if inside
    }
    assert lazy <= LAZY_ALLOWED, f"{name} imports inside functions: {sorted(lazy - LAZY_ALLOWED)}"


@pytest.mark.parametrize(
    "argv", [["--help"], ["run", "--help"], ["run", "no_such.ssp", "-q", "-o", "never.csv"]]
)
def test_fdsc_help_and_run_import_no_matplotlib_exporter_or_application(argv, tmp_path) -> None:
    """``fdsc --help`` and ``fdsc run`` (up to its error on a missing SSP) load neither matplotlib nor the
    exporter nor the drive, paper, robustness or animation applications: each command imports its own."""
    heavy = (
        "matplotlib",
        "fmu_export.build",
        "fmu_export.native_build",
        "pythonfmu",
        *(f"fdsc_apps.{name}" for name in ("drive", "paper", "robustness", "animate", "plots", "scenario")),
    )
    script = (
        "import sys\n"
        "from fdsc.cli import main\n"
        "try:\n"
        f"    main({argv!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r} or m in {heavy!r}))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]"
