"""The paper's claim reproduced by the co-simulation of the three FMUs (docs/model.md section 8, gain set G2)."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.results import error_summary
from fdsc_apps.inprocess import COLUMNS, run_in_process
from fdsc_apps.paper import run_controllers, summary_table
from fdsc_apps.scenario import ERROR_COLUMNS

pytestmark = pytest.mark.slow  # two 10 s runs through the FMUs

LEGS = ERROR_COLUMNS[:3]


@pytest.fixture(scope="module")
def results(fmu_dir):
    return run_controllers(fmu_dir, stop_time=10.0, step=1e-3)


def test_dsc_error_stays_above_two_centimetres(results) -> None:
    stats = error_summary(results["DSC"], list(ERROR_COLUMNS), 2.0, 10.0)
    worst = max(stats[c]["max"] for c in LEGS)
    assert 0.02 <= worst <= 0.06
    assert all(0.040 <= stats[c]["max"] <= 0.044 for c in LEGS)  # docs/model.md section 8 table, G2
    assert all(stats[c]["min"] >= 0.02 for c in LEGS)  # the paper's "always greater than 0.02"


def test_fuzzy_dsc_error_is_five_times_smaller(results) -> None:
    dsc = error_summary(results["DSC"], list(ERROR_COLUMNS), 2.0, 10.0)
    fuzzy = error_summary(results["Fuzzy-DSC"], list(ERROR_COLUMNS), 2.0, 10.0)
    worst = max(fuzzy[c]["max"] for c in LEGS)
    assert worst <= 0.0065
    assert all(0.005 <= fuzzy[c]["max"] <= 0.0065 for c in LEGS)  # docs/model.md section 8: 0.0054-0.0062
    assert max(dsc[c]["max"] for c in LEGS) >= 5.0 * worst
    for stats in (dsc, fuzzy):  # yaw about 0.005 rad for both: F4 is too small to matter
        assert 0.004 <= stats["controller.e_gamma"]["max"] <= 0.006
    table = summary_table(results)
    assert "Fuzzy-DSC" in table and "gamma" in table


@pytest.mark.parametrize("label,use_fuzzy", [("DSC", False), ("Fuzzy-DSC", True)])
def test_cosimulation_equals_in_process_loop(results, label, use_fuzzy) -> None:
    reference = run_in_process(use_fuzzy=use_fuzzy, stop_time=10.0)
    worst = max(float(np.max(np.abs(results[label][c] - reference[c]))) for c in COLUMNS)
    assert worst <= 1e-9
