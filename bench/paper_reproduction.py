"""The paper scenario through the three FMUs (10 s, 1 ms, Gauss-Seidel): the figures against docs/model.md section 8.

Targets (docs/model.md section 8 and the issue), statistics over t in [2, 10] s:
* pure DSC: max |e_l| in [0.02, 0.06] m and min |e_l| >= 0.02 m ("always greater than 0.02");
* Fuzzy-DSC: max |e_l| <= 0.0065 m and at least 5x smaller than DSC's;
* yaw: max |e_gamma| about 0.005 rad for both, within [0.004, 0.006] rad;
* the co-simulation equals fdsc_apps.inprocess.run_in_process (same cores, no FMI) within 1e-9.

Run: ``.venv/bin/python bench/paper_reproduction.py [--quick]`` (--quick runs the same, it has no repetitions).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from _common import emit, ensure_fmus, finish, line, parse_args

LEGS = ("controller.e_l1", "controller.e_l2", "controller.e_l3")
YAW = "controller.e_gamma"


def max_difference(cosim, inprocess) -> tuple[float, str]:
    """Largest |cosim - in-process| over the columns both results have, and the column where it occurs."""
    worst, where, compared = 0.0, "", 0
    if len(cosim.time) != len(inprocess.time) or np.max(np.abs(cosim.time - inprocess.time)) > 1e-12:
        return float("inf"), "time"
    for column in inprocess.columns[1:]:
        if column not in cosim.columns:
            continue
        compared += 1
        d = float(np.max(np.abs(cosim[column] - inprocess[column])))
        if d > worst:
            worst, where = d, f"worst column {column}"
    return worst, where or f"all {compared} common columns identical"


def main(argv: Sequence[str] | None = None) -> list[str]:
    args = parse_args(argv, __doc__.splitlines()[0])
    fmu_dir = ensure_fmus()
    from cosim.results import error_summary
    from fdsc_apps.inprocess import run_in_process
    from fdsc_apps.paper import WINDOW, run_controllers, summary_table

    lines: list[str] = []
    started = time.perf_counter()
    results = run_controllers(fmu_dir, stop_time=10.0, step=1e-3)
    wall = time.perf_counter() - started
    stats = {label: error_summary(result, [*LEGS, YAW], *WINDOW) for label, result in results.items()}
    dsc, fuzzy = stats["DSC"], stats["Fuzzy-DSC"]
    dsc_max = max(dsc[c]["max"] for c in LEGS)
    dsc_min = min(dsc[c]["min"] for c in LEGS)
    fuzzy_max = max(fuzzy[c]["max"] for c in LEGS)
    window = f"t in [{WINDOW[0]:g}, {WINDOW[1]:g}] s"
    emit(lines, line(f"paper.DSC max |e_l| ({window})", dsc_max, "m", "[0.02, 0.06]"))
    emit(lines, line(f"paper.DSC min |e_l| ({window}; 'always greater than 0.02')", dsc_min, "m", ">= 0.02"))
    emit(lines, line(f"paper.Fuzzy-DSC max |e_l| ({window})", fuzzy_max, "m", "<= 0.0065"))
    emit(lines, line("paper.DSC / Fuzzy-DSC max |e_l|", dsc_max / fuzzy_max, "x", ">= 5"))
    for label in ("DSC", "Fuzzy-DSC"):
        emit(
            lines,
            line(
                f"paper.{label} max |e_gamma| ({window}; about 0.005)",
                stats[label][YAW]["max"],
                "rad",
                "[0.004, 0.006]",
            ),
        )
    for text in summary_table(results).splitlines():
        emit(lines, "  " + text)
    for label, use_fuzzy, law in (("DSC", False, 0), ("Fuzzy-DSC", True, 0), ("Obs-DSC", False, 1)):
        reference = run_in_process(use_fuzzy=use_fuzzy, control_law=law, stop_time=10.0, step=1e-3)
        difference, column = max_difference(results[label], reference)
        emit(
            lines,
            line(f"paper.{label} max |co-simulation - in-process| ({column})", difference, "", "<= 1e-9"),
        )
    emit(lines, line("paper.run_controllers wall time (three controllers, 3 x 10 s)", wall, "s"))
    return finish(lines, args)


if __name__ == "__main__":
    main()
