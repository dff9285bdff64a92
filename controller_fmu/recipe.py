"""The FuzzyDSCController and MotionReference FMUs for the exporter (registered in fmu_export/recipes.py)."""

from __future__ import annotations

from pathlib import Path

from fmu_support.recipe import FmuRecipe

HERE = Path(__file__).resolve().parent

RECIPES = (
    FmuRecipe(
        "FuzzyDSCController",
        script=HERE / "fuzzy_dsc_controller_fmu.py",
        packages=("controller_fmu", "plant_fmu", "fmu_support"),
        table="controller_fmu.variables:CONTROLLER",
        sources=(
            "plant_fmu/native/dynamics_generated.c",
            "fmu_support/native/common/kinematics.c",
            "fmu_support/native/common/fdsc_message.c",
            "controller_fmu/native/robot.c",
            "controller_fmu/native/fuzzy.c",
            "controller_fmu/native/dsc_core.c",
            "controller_fmu/native/dsc.c",
            "controller_fmu/native/observer_dsc.c",
            "controller_fmu/native/controller_model.c",
        ),
    ),
    FmuRecipe(
        "MotionReference",
        script=HERE / "motion_reference_fmu.py",
        packages=("controller_fmu", "plant_fmu", "fmu_support"),
        table="controller_fmu.variables:REFERENCE",
        sources=(
            "fmu_support/native/common/kinematics.c",
            "fmu_support/native/common/fdsc_message.c",
            "controller_fmu/native/robot.c",
            "fmu_support/native/common/csv_table.c",
            "controller_fmu/native/reference.c",
            "controller_fmu/native/reference_model.c",
        ),
        carries_tables=True,
    ),
)
