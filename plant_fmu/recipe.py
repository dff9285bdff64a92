"""The Platform4DOF FMU for the exporter (registered in fmu_export/recipes.py)."""

from __future__ import annotations

from pathlib import Path

from fmu_support.recipe import FmuRecipe

HERE = Path(__file__).resolve().parent

RECIPES = (
    FmuRecipe(
        "Platform4DOF",
        script=HERE / "platform4dof_fmu.py",
        packages=("plant_fmu", "fmu_support"),
        table="plant_fmu.variables:PLATFORM",
        sources=(
            "plant_fmu/native/dynamics_generated.c",
            "fmu_support/native/common/kinematics.c",
            "plant_fmu/native/platform.c",
            "plant_fmu/native/noise.c",
            "plant_fmu/native/model.c",
        ),
    ),
)
