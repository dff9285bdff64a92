"""The FuzzyDSCController and MotionReference FMUs for the exporter (registered in pyproject.toml, entry
points ``fdsc.fmus``)."""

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
            "plant_fmu/native/kinematics.c",
            "controller_fmu/native/fdsc_message.c",
            "controller_fmu/native/robot.c",
            "controller_fmu/native/fuzzy.c",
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
            "plant_fmu/native/kinematics.c",
            "controller_fmu/native/fdsc_message.c",
            "controller_fmu/native/robot.c",
            "controller_fmu/native/csv_table.c",
            "controller_fmu/native/reference.c",
            "controller_fmu/native/reference_model.c",
        ),
        carries_tables=True,
    ),
)
