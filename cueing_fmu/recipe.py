"""The MotionCueing FMU for the exporter (registered in pyproject.toml, entry points ``fdsc.fmus``)."""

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
            "plant_fmu/native/kinematics.c",
            "controller_fmu/native/fdsc_message.c",
            "cueing_fmu/native/linear.c",
            "cueing_fmu/native/perception.c",
            "cueing_fmu/native/mpc.c",
            "cueing_fmu/native/washout.c",
            "cueing_fmu/native/cueing_model.c",
        ),
    ),
)
