"""The co-simulation master: Gauss-Seidel against the in-process loop, Jacobi, wiring checks, failures."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from cosim.master import AlgebraicLoopError, MasterError, System, SystemDefinitionError, simulate
from cosim.results import read_csv
from fdsc_apps.inprocess import COLUMNS, run_in_process
from fdsc_apps.scenario import paper_system


@pytest.fixture(scope="module")
def gauss_seidel(fmu_dir):
    return simulate(paper_system(fmu_dir, use_fuzzy=True), stop_time=3.0, step=1e-3)


def test_gauss_seidel_matches_the_in_process_loop(gauss_seidel) -> None:
    reference = run_in_process(use_fuzzy=True, stop_time=3.0)
    assert gauss_seidel.time.tolist() == reference.time.tolist()
    worst = max(float(np.max(np.abs(gauss_seidel[c] - reference[c]))) for c in COLUMNS)
    assert worst <= 1e-9
    assert gauss_seidel.metadata["coupling"] == "gauss-seidel"
    # outputs are read in feedthrough order; the plant (no feedthrough) gets its forces after the controller
    assert gauss_seidel.metadata["order"] == ["reference", "plant", "controller"]


def test_jacobi_lags_one_step(fmu_dir, gauss_seidel) -> None:
    jacobi = simulate(paper_system(fmu_dir, use_fuzzy=True), stop_time=3.0, step=1e-3, coupling="jacobi")
    assert jacobi.metadata["coupling"] == "jacobi"
    # the first force row is the same (consistent initialization), later ones differ by the delay
    assert jacobi["controller.F1"][0] == gauss_seidel["controller.F1"][0]
    assert 1e-6 < np.max(np.abs(jacobi["plant.l1"] - gauss_seidel["plant.l1"])) < 1e-3


def test_results_csv_and_sidecar(fmu_dir, tmp_path) -> None:
    out = tmp_path / "run.csv"
    result = simulate(
        paper_system(fmu_dir), stop_time=0.05, step=1e-3, output=out, record=("plant.l*",), record_every=10
    )
    assert result.columns == ["time", "plant.l1", "plant.l2", "plant.l3"]
    assert result.time.tolist() == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    back = read_csv(out)
    assert back.columns == result.columns
    np.testing.assert_array_equal(back.rows, result.rows)
    meta = json.loads(out.with_name("run.csv.json").read_text())["metadata"]
    assert meta["coupling"] == "gauss-seidel" and meta["step_s"] == 1e-3
    assert set(meta["versions"]) >= {"fdsc", "fmpy", "pythonfmu"}
    assert result.structured()["plant.l1"][0] == 0.5
    assert result.statistics["real_time_factor"] > 0


def test_multi_rate_reference(fmu_dir) -> None:
    system = paper_system(fmu_dir)
    system.components["reference"].step_multiple = 5
    result = simulate(system, stop_time=0.02, step=1e-3)
    pz = result["reference.pz_ref"]
    assert pz[1] == pz[4] == pz[0] and pz[5] != pz[4]  # held between its own 5 ms steps


def test_wiring_errors_name_the_variable(fmu_dir) -> None:
    system = paper_system(fmu_dir)
    system.connect("plant.l1", "controller.nonexistent")
    with pytest.raises(SystemDefinitionError, match="has no variable 'nonexistent'"):
        simulate(system, stop_time=0.01)
    system = paper_system(fmu_dir)
    system.connect("plant.pz", "controller.l1")
    with pytest.raises(SystemDefinitionError, match="controller.l1 is connected twice"):
        simulate(system, stop_time=0.01)
    system = paper_system(fmu_dir)
    system.connections.append(type(system.connections[0])("plant.alpha", "plant.F_dist"))
    with pytest.raises(SystemDefinitionError, match="unit rad does not match N"):
        simulate(system, stop_time=0.01)
    with pytest.raises(ValueError, match="step must be > 0 s"):
        simulate(paper_system(fmu_dir), stop_time=0.01, step=-1.0)
    with pytest.raises(SystemDefinitionError, match="not a valid Real value"):
        simulate(paper_system(fmu_dir, parameters={"plant.m_h": "heavy"}), stop_time=0.01)


def test_algebraic_loop_is_reported_by_name(fmu_dir) -> None:
    system = System("loop")
    system.add("a", fmu_dir / "FuzzyDSCController.fmu")
    system.add("b", fmu_dir / "FuzzyDSCController.fmu")
    system.connect("a.e_l1", "b.l1")
    system.connect("b.e_l1", "a.l1")
    with pytest.raises(
        AlgebraicLoopError, match=r"a\.e_l1 -> b\.e_l1 -> a\.e_l1|b\.e_l1 -> a\.e_l1 -> b\.e_l1"
    ):
        simulate(system, stop_time=0.01)


def test_failure_keeps_the_rows_and_names_instance_call_time(fmu_dir, tmp_path, monkeypatch) -> None:
    """Soft end stops and a 1 rad roll/pitch reference: the legs leave any pose, the plant fails mid-run."""
    import tempfile

    private = tmp_path / "tmp"  # a temp folder of its own: other processes' fdsc_* folders don't count
    private.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(private))
    before = {p for p in os.listdir(tempfile.gettempdir()) if p.startswith("fdsc_")}
    out = tmp_path / "failed.csv"
    system = paper_system(
        fmu_dir,
        parameters={
            "plant.k_stop": 1.0,
            "plant.c_stop": 0.0,
            "reference.alpha_amplitude": 1.0,
            "reference.beta_amplitude": 1.0,
            "reference.ramp_time": 0.0,
        },
    )
    with pytest.raises(MasterError) as info:
        simulate(system, stop_time=5.0, step=1e-3, output=out)
    error = info.value
    assert error.instance == "plant" and error.call == "fmi2DoStep"
    assert 0.0 < error.time < 5.0
    assert "describe no" in error.log_text
    rows = read_csv(out)
    assert len(rows.rows) == round(error.time / 1e-3) + 1
    assert rows.time[-1] == pytest.approx(error.time)
    assert np.all(np.isfinite(rows.rows))
    assert "error" in json.loads(out.with_name("failed.csv.json").read_text())["metadata"]
    after = {p for p in os.listdir(tempfile.gettempdir()) if p.startswith("fdsc_")}
    assert not (after - before)  # the extracted FMUs were removed


def test_cli_run_reports_failure_as_one_line(fmu_dir, tmp_path) -> None:
    env = dict(os.environ)
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "fmus").symlink_to(fmu_dir)  # fdsc run: no SSP in ./build, so the paper loop
    cmd = [
        sys.executable,
        "-m",
        "fdsc.cli",
        "run",
        "--flavour",
        "python",
        "--stop-time",
        "0.01",
        "--set",
        "plant.m_p=-3",
        "--output",
        str(tmp_path / "x.csv"),
        "--quiet",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 1
    assert "m_p must be > 0 kg, got -3.0" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_reused_instances_give_the_same_results_as_fresh_ones(fmu_dir) -> None:
    from cosim.master import CoSimulation, RunOptions

    cosim = CoSimulation(paper_system(fmu_dir), RunOptions(stop_time=0.5), reuse=True)
    try:
        heavy = cosim.run({"plant.m_h": 1500 / 9.8})
        default = cosim.run()
        dsc = cosim.run({"controller.use_fuzzy": False})
    finally:
        cosim.close()
    fresh = simulate(paper_system(fmu_dir, parameters={"plant.m_h": 1500 / 9.8}), stop_time=0.5)
    np.testing.assert_array_equal(heavy.rows, fresh.rows)
    np.testing.assert_array_equal(default.rows, simulate(paper_system(fmu_dir), stop_time=0.5).rows)
    np.testing.assert_array_equal(
        dsc.rows, simulate(paper_system(fmu_dir, use_fuzzy=False), stop_time=0.5).rows
    )
    assert np.max(np.abs(heavy["plant.l1"] - default["plant.l1"])) > 1e-4


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_checkpoint_and_resume_give_the_uninterrupted_result(fmu_dir, tmp_path, coupling) -> None:
    whole = simulate(paper_system(fmu_dir), stop_time=1.0, coupling=coupling)
    checkpoint = tmp_path / "run.ckpt.npz"
    # an interrupted run (it stops at 0.7 s) leaves checkpoints every 0.3 s; the last one is at t = 0.6 s
    simulate(
        paper_system(fmu_dir),
        stop_time=0.7,
        coupling=coupling,
        checkpoint_every=0.3,
        checkpoint_file=checkpoint,
    )
    resumed = simulate(paper_system(fmu_dir), stop_time=1.0, coupling=coupling, resume=checkpoint)
    np.testing.assert_array_equal(resumed.rows, whole.rows)
    # a checkpoint of another run is refused with the reason
    with pytest.raises(SystemDefinitionError, match="its step is 0.001"):
        simulate(paper_system(fmu_dir), stop_time=1.0, step=2e-3, coupling=coupling, resume=checkpoint)


def test_cli_plot_validate_and_info(fmu_dir, tmp_path, capsys) -> None:
    from fdsc.cli import main

    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    simulate(paper_system(fmu_dir), stop_time=0.2, output=a)
    simulate(paper_system(fmu_dir, use_fuzzy=False), stop_time=0.2, output=b)
    for kind in ("errors", "pose"):
        assert (
            main(["plot", str(a), "--compare", str(b), "--kind", kind, "-o", str(tmp_path / f"{kind}.png")])
            == 0
        )
        assert (tmp_path / f"{kind}.png").stat().st_size > 10_000
    assert (
        main(["plot", str(a), "--columns", "plant.l1", "controller.F1", "-o", str(tmp_path / "c.png")]) == 0
    )
    assert main(["validate", str(fmu_dir / "Platform4DOF.fmu")]) == 0
    assert "Platform4DOF.fmu: 0 problems" in capsys.readouterr().out
    assert main(["info", str(fmu_dir / "FuzzyDSCController.fmu")]) == 0
    assert "use_fuzzy" in capsys.readouterr().out
    assert main(["plot", str(tmp_path / "missing.csv"), "-o", str(tmp_path / "x.png")]) == 1
    assert "missing.csv does not exist" in capsys.readouterr().err


def test_a_new_coupling_plugs_in_without_touching_the_run_loop(
    fmu_dir, gauss_seidel, monkeypatch, tmp_path
) -> None:
    """The loop calls a registered strategy by interface only; without pacing, progress bar or checkpoints
    the whole run is one advance() call (what a compiled stepping path would take over)."""
    from cosim.couplings import COUPLINGS, GaussSeidel

    chunks: list[tuple[int, int]] = []

    class Counting(GaussSeidel):
        name = "counting"

        def advance(self, k, count, recorder):
            chunks.append((k, count))
            super().advance(k, count, recorder)

    monkeypatch.setitem(COUPLINGS, "counting", Counting)
    result = simulate(paper_system(fmu_dir, use_fuzzy=True), stop_time=3.0, coupling="counting")
    assert chunks == [(0, 3000)]
    np.testing.assert_array_equal(result.rows, gauss_seidel.rows)
    chunks.clear()
    simulate(
        paper_system(fmu_dir),
        stop_time=0.5,
        coupling="counting",
        checkpoint_every=0.2,
        output=None,
        checkpoint_file=tmp_path / "counting.ckpt.npz",
    )
    assert chunks == [(0, 200), (200, 200), (400, 100)]
