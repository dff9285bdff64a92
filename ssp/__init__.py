"""The SSP sources (SystemStructure.ssd, the parameter sets *.ssv): installed as the package data fmu_export.ssp_sources."""
