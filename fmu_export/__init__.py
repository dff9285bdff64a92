"""The exporter: builds every flavour of the project's FMUs (pythonfmu, native FMI 2.0 and 3.0), the SSP
archives and the container FMU from the recipes the FMU packages register (:mod:`fmu_export.recipes`).

Stands on :mod:`cosim` (errors, the SSP writer, the compiled loop) and the FMU packages; imports no
application. Start at :func:`fmu_export.build.build_all`.
"""
