"""The generic co-simulation master of fdsc: system model, FMU instances, couplings, recorder, pacing,
checkpoints, the compiled loop, SSP support and the sweep runner. It knows FMUs only through fmpy and the
files they come in: it imports no FMU package, no exporter and no application.

Start at :func:`cosim.master.simulate` with a :class:`cosim.system.System` (by hand, read from an SSP with
:func:`cosim.ssp.load_ssp`, or the paper loop :func:`fdsc_apps.scenario.paper_system`); docs/architecture.md
maps the modules.
"""
