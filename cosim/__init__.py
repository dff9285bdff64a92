"""Co-simulation master, SSP support, command line, results, plots and sweeps for fdsc."""
