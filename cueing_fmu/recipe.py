"""The MotionCueing FMU for the exporter (registered in fmu_export/recipes.py)."""

from __future__ import annotations

from pathlib import Path

from fmu_support.recipe import FmuRecipe

HERE = Path(__file__).resolve().parent

RECIPES = (
    FmuRecipe(
        "MotionCueing",
        script=HERE / "motion_cueing_fmu.py",
        packages=("cueing_fmu", "plant_fmu", "fmu_support"),
        table="cueing_fmu.variables:MOTION_CUEING",
        sources=(
            "fmu_support/native/common/kinematics.c",
            "fmu_support/native/common/fdsc_message.c",
            "cueing_fmu/native/linear.c",
            "cueing_fmu/native/perception.c",
            "cueing_fmu/native/mpc.c",
            "cueing_fmu/native/washout.c",
            "cueing_fmu/native/cueing_model.c",
        ),
    ),
)
