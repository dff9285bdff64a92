"""Every FMU of the project: the recipes the FMU packages declare in their ``recipe.py``, in the order of
:data:`FMU_PACKAGES` (the order ``fdsc build`` builds and lists them in).

The one place a new FMU package is named is :data:`FMU_PACKAGES`. (An entry-point group in pyproject.toml
was the alternative; setuptools writes entry points sorted by name, which would reorder the build, and
their metadata is stale until the package is reinstalled and absent in a checkout that is not installed.)
"""

from __future__ import annotations

import importlib

from cosim.errors import FdscError
from fmu_support.recipe import FmuRecipe

FMU_PACKAGES = ("plant_fmu", "controller_fmu", "vehicle_fmu", "cueing_fmu")
"""The FMU packages; each holds ``recipe.py`` with ``RECIPES``, a tuple of FmuRecipe."""


def load_recipes(packages: tuple[str, ...] = FMU_PACKAGES) -> tuple[FmuRecipe, ...]:
    """The recipes of ``packages`` (``<package>.recipe:RECIPES``); an error when one is no FmuRecipe or a
    model name repeats."""
    recipes: list[FmuRecipe] = []
    for package in packages:
        declared = importlib.import_module(f"{package}.recipe").RECIPES
        bad = [r for r in declared if not isinstance(r, FmuRecipe)]
        if bad:
            raise FdscError(f"{package}.recipe.RECIPES holds something that is no FmuRecipe: {bad[0]!r}")
        recipes.extend(declared)
    names = [r.name for r in recipes]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise FdscError(f"FMUs declared twice: {twice}")
    return tuple(recipes)


RECIPES = load_recipes()
"""The project's FMUs: every flavour (pythonfmu, native FMI 2.0 and 3.0) is built from these."""
FMU_NAMES = tuple(r.name for r in RECIPES)
"""Their model identifiers, in build order."""
