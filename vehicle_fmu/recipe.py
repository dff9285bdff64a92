"""The VehicleManoeuvre FMU for the exporter (registered in fmu_export/recipes.py)."""

from __future__ import annotations

from pathlib import Path

from fmu_support.recipe import FmuRecipe

HERE = Path(__file__).resolve().parent

RECIPES = (
    FmuRecipe(
        "VehicleManoeuvre",
        script=HERE / "vehicle_manoeuvre_fmu.py",
        packages=("vehicle_fmu", "fmu_support"),
        table="vehicle_fmu.variables:VEHICLE_MANOEUVRE",
        sources=(
            "fmu_support/native/common/fdsc_message.c",
            "fmu_support/native/common/csv_table.c",
            "vehicle_fmu/native/vehicle_parameters.c",
            "vehicle_fmu/native/single_track.c",
            "vehicle_fmu/native/manoeuvres.c",
            "vehicle_fmu/native/signal_table.c",
            "vehicle_fmu/native/vehicle_core.c",
            "vehicle_fmu/native/vehicle_model.c",
        ),
    ),
)
