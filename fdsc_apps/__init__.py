"""The applications of fdsc, on the master (:mod:`cosim`) and the exporter (:mod:`fmu_export`): the paper
scenario and its sweeps (:mod:`~fdsc_apps.paper`, :mod:`~fdsc_apps.robustness`, the loop
:mod:`~fdsc_apps.scenario`), the driving simulator (:mod:`~fdsc_apps.drive`, the in-process chain
:mod:`~fdsc_apps.chain`), the loop without FMI (:mod:`~fdsc_apps.inprocess`), figures and animation.
"""
