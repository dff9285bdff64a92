"""Shared FMI 2.0 glue for the fdsc slaves (bundled into every FMU); pure standard library."""
