"""Parameter sweeps: run descriptions, metrics, failures, resume, serial against Dask, instance reuse, CLI."""

from __future__ import annotations

import argparse
import contextlib
import csv
import hashlib
import math

import numpy as np
import pytest

from cosim import sweep as sw
from cosim.master import simulate
from cosim.results import error_summary
from cosim.sweep import Sweep, SweepError, read_table, run_id, run_sweep
from fdsc.cli import add_sweep_parser, cmd_sweep
from fdsc_apps import paper
from fdsc_apps.paper import run_paper_sweep
from fdsc_apps.scenario import paper_system

STOP = 0.5  # s: short runs; the error window then covers the whole run (it starts at 2 s by default)


def _file_rows(path) -> list[dict[str, str]]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def _metrics(row: dict) -> dict:
    return {k: row[k] for k in (*paper.METRIC_COLUMNS, "driver_weight_N", "status", "run_id")}


# ------------------------------------------------------------------------------------------ descriptions
def test_grid_expansion_is_a_product_with_the_last_axis_fastest() -> None:
    s = Sweep.grid({"plant.m_h": [0.0, 50.0, 100.0], "controller.use_fuzzy": [True, False]})
    assert len(s) == 6
    assert s.runs[0] == {"plant.m_h": 0.0, "controller.use_fuzzy": True}
    assert s.runs[1] == {"plant.m_h": 0.0, "controller.use_fuzzy": False}
    assert s.runs[-1] == {"plant.m_h": 100.0, "controller.use_fuzzy": False}
    assert s.parameter_names == ["plant.m_h", "controller.use_fuzzy"]
    assert Sweep.grid(**{"controller.k2": 40.0}).runs == [{"controller.k2": 40.0}]  # scalar = one value
    crossed = s * Sweep.grid({"controller.k2": [40.0, 60.0]})
    assert len(crossed) == 12 and crossed.runs[1] == {
        "plant.m_h": 0.0,
        "controller.use_fuzzy": True,
        "controller.k2": 60.0,
    }
    assert len(s + Sweep.from_runs([{"plant.m_h": 1.0}])) == 7
    with pytest.raises(SweepError, match="no values"):
        Sweep.grid({"plant.m_h": []})
    with pytest.raises(SweepError, match="instance.variable"):
        Sweep.grid({"m_h": [1.0]})


def test_example_sweep_is_driver_weight_times_controller() -> None:
    s = Sweep.grid(paper.example_axes())
    assert len(s) == 12
    weights = sorted({round(r["plant.m_h"] * 9.8, 9) for r in s})
    assert weights == [0.0, 300.0, 600.0, 900.0, 1200.0, 1500.0]
    assert {r["controller.use_fuzzy"] for r in s} == {True, False}


def test_run_list_from_csv(tmp_path) -> None:
    path = tmp_path / "runs.csv"
    path.write_text("# driver weights\nplant.m_h,controller.use_fuzzy\n50,true\n\n60,\n")
    s = Sweep.from_csv(path)
    assert s.runs == [{"plant.m_h": "50", "controller.use_fuzzy": "true"}, {"plant.m_h": "60"}]
    assert s.origins == [f"{path}, line 3", f"{path}, line 5"]


@pytest.mark.parametrize(
    "text, message",
    [
        ("plant.m_h,m_p\n1,2\n", r"runs\.csv, line 1: column 2 'm_p' is not 'instance.variable'"),
        ("plant.m_h,plant.m_h\n1,2\n", r"runs\.csv, line 1: column 'plant.m_h' appears twice"),
        ("plant.m_h,plant.m_p\n1,2\n3\n", r"runs\.csv, line 3: 1 values for 2 columns"),
        ("plant.m_h\n", r"runs\.csv: no runs"),
    ],
)
def test_run_list_structure_errors_name_file_and_line(tmp_path, text, message) -> None:
    path = tmp_path / "runs.csv"
    path.write_text(text)
    with pytest.raises(SweepError, match=message):
        Sweep.from_csv(path)


def test_bad_values_and_names_are_reported_with_file_and_line_before_running(tmp_path, fmu_dir) -> None:
    path = tmp_path / "runs.csv"
    path.write_text("plant.m_h,controller.use_fuzzy\n50,true\nheavy,false\n")
    with pytest.raises(SweepError, match=r"runs\.csv, line 3: plant\.m_h: 'heavy' is not a valid Real"):
        run_paper_sweep(
            Sweep.from_csv(path), fmu_dir=fmu_dir, stop_time=STOP, output=tmp_path / "o.csv", serial=True
        )
    path.write_text("plant.m_h,controller.use_fuzzy\n50,maybe\n")
    with pytest.raises(SweepError, match=r"line 2: controller\.use_fuzzy: 'maybe' is not a valid Boolean"):
        run_paper_sweep(
            Sweep.from_csv(path), fmu_dir=fmu_dir, stop_time=STOP, output=tmp_path / "o.csv", serial=True
        )
    path.write_text("plant.m_hh\n50\n")
    with pytest.raises(
        SweepError, match=r"line 2: component 'plant' \(Platform4DOF\) has no variable 'm_hh'; did you mean"
    ):
        run_paper_sweep(
            Sweep.from_csv(path), fmu_dir=fmu_dir, stop_time=STOP, output=tmp_path / "o.csv", serial=True
        )
    with pytest.raises(SweepError, match="cannot be set"):
        run_paper_sweep(
            [{"controller.F1": 1.0}], fmu_dir=fmu_dir, stop_time=STOP, output=tmp_path / "o.csv", serial=True
        )
    assert not (tmp_path / "o.csv").exists()  # nothing ran


def test_yaml_run_list(tmp_path) -> None:
    pytest.importorskip("yaml")
    path = tmp_path / "runs.yaml"
    path.write_text("grid:\n  plant.m_h: [50, 60]\n  controller.use_fuzzy: [true, false]\n")
    assert len(Sweep.from_file(path)) == 4
    path.write_text("- {plant.m_h: 50}\n- {plant.m_h: 60, controller.k2: 40}\n")
    assert Sweep.from_file(path).runs[1] == {"plant.m_h": 60, "controller.k2": 40}
    path.write_text("plant.m_h: 50\n")
    with pytest.raises(SweepError, match="runs.yaml"):
        Sweep.from_file(path)


def test_run_ids_are_stable_and_independent_of_spelling(fmu_dir) -> None:
    system = paper_system(fmu_dir)
    a = sw.prepare_runs(Sweep.from_runs([{"plant.m_h": "50", "controller.use_fuzzy": "TRUE"}]), system)
    b = sw.prepare_runs(Sweep.from_runs([{"controller.use_fuzzy": True, "plant.m_h": 50}]), system)
    assert a[0][0] == b[0][0] == run_id({"plant.m_h": 50.0, "controller.use_fuzzy": True})
    assert a[0][1] == {"plant.m_h": 50.0, "controller.use_fuzzy": True}
    # documented format: SHA-256 of the sorted (name, value) pairs as compact JSON, 12 hex digits
    assert run_id({"plant.m_h": 50.0}) == hashlib.sha256(b'[["plant.m_h",50.0]]').hexdigest()[:12]
    assert run_id({"plant.m_h": 50.0}) != run_id({"plant.m_h": 50.5})
    # a repeated run is run once
    assert len(sw.prepare_runs(Sweep.from_runs([{"plant.m_h": 50}, {"plant.m_h": "50.0"}]), system)) == 1


# ------------------------------------------------------------------------------------------ metrics, failures
def test_metrics_equal_a_direct_simulation(tmp_path, fmu_dir) -> None:
    out = tmp_path / "sweep.csv"
    rows = run_paper_sweep(
        [{"plant.m_h": 60.0, "controller.use_fuzzy": False}],
        fmu_dir=fmu_dir,
        stop_time=1.0,
        window_start=0.5,
        output=out,
        serial=True,
        progress=False,
    )
    (row,) = rows
    assert row["status"] == "ok" and row["skipped"] is False and row["error"] is None
    system = paper_system(fmu_dir, use_fuzzy=False, parameters={"plant.m_h": 60.0})
    reference = simulate(system, stop_time=1.0, step=1e-3, progress=False)
    columns = [f"controller.{c}" for c in paper.ERROR_CHANNELS]
    stats = error_summary(reference, columns, 0.5, 1.0)
    for c in paper.ERROR_CHANNELS:
        assert row[f"{c}_max"] == stats[f"controller.{c}"]["max"]
        assert row[f"{c}_rms"] == stats[f"controller.{c}"]["rms"]
    for c in paper.FORCE_CHANNELS:
        assert row[f"{c}_peak"] == float(np.max(np.abs(reference[f"controller.{c}"])))
    assert row["e_l_max"] == max(stats[f"controller.e_l{i}"]["max"] for i in (1, 2, 3))
    assert row["driver_weight_N"] == pytest.approx(588.0)
    assert row["window_start_s"] == 0.5 and row["stop_time_s"] == 1.0 and row["step_s"] == 1e-3
    assert row["system"] == f"paper:{fmu_dir.resolve()}"
    assert 0 < row["cpu_time_s"] <= row["wall_time_s"] * 1.05
    # the file holds the same numbers at full precision
    (back,) = read_table(out)
    assert _metrics(back) == _metrics(row)
    assert back["plant.m_h"] == 60.0 and back["controller.use_fuzzy"] is False


def test_failed_runs_are_recorded_and_do_not_stop_the_sweep(tmp_path, fmu_dir) -> None:
    out = tmp_path / "sweep.csv"
    runs = [{"plant.m_h": 50.0}, {"plant.m_p": -3.0}, {"controller.tau": 0.0}, {"plant.m_h": 60.0}]
    rows = run_paper_sweep(runs, fmu_dir=fmu_dir, stop_time=STOP, output=out, serial=True, progress=False)
    assert [r["status"] for r in rows] == ["ok", "failed", "failed", "ok"]
    assert "m_p must be > 0 kg, got -3.0" in rows[1]["error"] and rows[1]["failed_at_s"] == 0.0
    assert "tau must be > 0 s" in rows[2]["error"]
    assert rows[1]["e_l_max"] is None
    assert rows[3]["e_l_max"] > 0  # the run after a failure loads fresh instances and works
    on_file = _file_rows(out)
    assert [r["status"] for r in on_file] == ["ok", "failed", "failed", "ok"]
    assert "m_p must be > 0" in on_file[1]["error"]


# ------------------------------------------------------------------------------------------ resume
def test_resume_skips_runs_already_in_the_file(tmp_path, fmu_dir) -> None:
    out = tmp_path / "sweep.csv"
    first = run_paper_sweep(
        [{"plant.m_h": 50.0}, {"plant.m_p": -3.0}],
        fmu_dir=fmu_dir,
        stop_time=STOP,
        output=out,
        serial=True,
        progress=False,
    )
    sw.reset_worker_state()
    again = run_paper_sweep(
        [{"plant.m_h": 50.0}, {"plant.m_p": -3.0}, {"plant.m_h": 70.0}],
        fmu_dir=fmu_dir,
        stop_time=STOP,
        output=out,
        serial=True,
        progress=False,
    )
    assert [r["skipped"] for r in again] == [True, True, False]
    assert sw.worker_state()["runs"] == 1  # only the new run ran
    assert _metrics(again[0]) == _metrics(first[0])
    assert again[1]["status"] == "failed" and "m_p" in again[1]["error"]
    assert len(_file_rows(out)) == 3
    # failed runs are retried only on request; the retried row replaces the old one
    sw.reset_worker_state()
    retried = run_paper_sweep(
        [{"plant.m_h": 50.0}, {"plant.m_p": -3.0}],
        fmu_dir=fmu_dir,
        stop_time=STOP,
        output=out,
        serial=True,
        progress=False,
        retry_failed=True,
    )
    assert [r["skipped"] for r in retried] == [True, False] and sw.worker_state()["runs"] == 1
    assert len(read_table(out)) == 3
    # a sweep killed while writing leaves a partial line: it is dropped and that run computed again
    with out.open("a") as handle:
        handle.write("deadbeef0000,ok,1")
    rows = run_paper_sweep(
        [{"plant.m_h": 70.0}], fmu_dir=fmu_dir, stop_time=STOP, output=out, serial=True, progress=False
    )
    assert rows[0]["skipped"] is True
    assert [r["run_id"] for r in _file_rows(out)].count("deadbeef0000") == 0
    # other settings for the same runs are refused rather than mixed
    with pytest.raises(SweepError, match="stop time 0.5 s.*this sweep uses 1.0 s"):
        run_paper_sweep([{"plant.m_h": 50.0}], fmu_dir=fmu_dir, stop_time=1.0, output=out, serial=True)
    with pytest.raises(SweepError, match="error window from 0.0 s.*0.25 s"):
        run_paper_sweep(
            [{"plant.m_h": 50.0}], fmu_dir=fmu_dir, stop_time=STOP, window_start=0.25, output=out, serial=True
        )


def test_resume_with_new_parameter_columns_rewrites_the_header(tmp_path, fmu_dir) -> None:
    out = tmp_path / "sweep.csv"
    run_paper_sweep(
        [{"plant.m_h": 50.0}], fmu_dir=fmu_dir, stop_time=STOP, output=out, serial=True, progress=False
    )
    rows = run_paper_sweep(
        Sweep.grid({"plant.m_h": [50.0], "controller.k2": [40.0]}) + Sweep.from_runs([{"plant.m_h": 50.0}]),
        fmu_dir=fmu_dir,
        stop_time=STOP,
        output=out,
        serial=True,
        progress=False,
    )
    assert [r["skipped"] for r in rows] == [False, True]
    on_file = _file_rows(out)
    assert list(on_file[0])[:4] == ["run_id", "status", "plant.m_h", "controller.k2"]
    assert [r["controller.k2"] for r in on_file] == ["", "40.0"]


# ------------------------------------------------------------------------------------------ reuse, Dask
def test_serial_sweep_loads_the_fmus_once(tmp_path, fmu_dir) -> None:
    sw.reset_worker_state()
    rows = run_paper_sweep(
        Sweep.grid({"plant.m_h": [40.0, 50.0, 60.0]}),
        fmu_dir=fmu_dir,
        stop_time=STOP,
        output=tmp_path / "s.csv",
        serial=True,
        progress=False,
    )
    assert all(r["status"] == "ok" for r in rows)
    state = sw.worker_state()
    assert state["constructions"] == 1 and state["runs"] == 3
    assert state["pooled"] == 0  # released at the end of a serial sweep


def _pid() -> int:
    import os

    return os.getpid()


def _settings() -> tuple:
    import dask

    return tuple(str(dask.config.get(k)) for k in sw.QUIET_CLUSTER)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("dask.distributed")
    local = sw.local_cluster(2)  # LocalCluster(n_workers=2, threads_per_worker=1, processes=True, ...)
    client = distributed.Client(local)
    yield local, client
    client.close()
    local.close()


@pytest.mark.slow  # a Dask LocalCluster
def test_distributed_equals_serial_and_reuses_instances_per_worker(tmp_path, fmu_dir, cluster) -> None:
    local, client = cluster
    info = client.scheduler_info()["workers"]
    assert len(info) == 2 and all(w["nthreads"] == 1 for w in info.values())
    assert len(set(client.run(_pid).values())) == 2  # two processes
    assert set(client.run(_settings).values()) == {tuple(str(v) for v in sw.QUIET_CLUSTER.values())}
    runs = Sweep.grid({"plant.m_h": [40.0, 80.0], "controller.use_fuzzy": [True, False]})
    client.run(sw.reset_worker_state)
    distributed = run_paper_sweep(
        runs,
        fmu_dir=fmu_dir,
        stop_time=STOP,
        output=tmp_path / "d.csv",
        scheduler=local.scheduler_address,
        progress=False,
    )
    states = client.run(sw.worker_state)
    assert sum(s["runs"] for s in states.values()) == 4
    assert all(s["constructions"] <= 1 for s in states.values())  # each worker loaded the FMUs at most once
    assert sum(s["constructions"] for s in states.values()) == len({r["worker"] for r in distributed})
    serial = run_paper_sweep(
        runs, fmu_dir=fmu_dir, stop_time=STOP, output=tmp_path / "s.csv", serial=True, progress=False
    )
    assert [_metrics(r) for r in distributed] == [_metrics(r) for r in serial]
    assert all(r["status"] == "ok" for r in serial)
    # a second sweep on the same cluster reuses the loaded instances
    run_paper_sweep(
        Sweep.grid({"plant.m_h": [41.0, 81.0]}),
        fmu_dir=fmu_dir,
        stop_time=STOP,
        output=tmp_path / "d2.csv",
        scheduler=local.scheduler_address,
        progress=False,
    )
    states = client.run(sw.worker_state)
    assert sum(s["runs"] for s in states.values()) == 6
    assert all(s["constructions"] <= 1 for s in states.values())
    client.run(sw.release_simulations)


@pytest.mark.slow  # a Dask LocalCluster
def test_default_local_cluster_records_failures(tmp_path, fmu_dir) -> None:
    pytest.importorskip("dask.distributed")
    out = tmp_path / "sweep.csv"
    rows = run_paper_sweep(
        [{"plant.m_h": 50.0}, {"plant.m_p": -3.0}, {"plant.m_h": 60.0}],
        fmu_dir=fmu_dir,
        stop_time=STOP,
        output=out,
        workers=2,
        progress=False,
    )
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "m_p must be > 0" in rows[1]["error"]
    assert all(r["worker"] for r in rows)
    assert len(_file_rows(out)) == 3


def test_bad_settings(tmp_path, fmu_dir) -> None:
    with pytest.raises(SweepError, match="whole number of steps"):
        run_paper_sweep(
            [{"plant.m_h": 1.0}],
            fmu_dir=fmu_dir,
            stop_time=0.5005,
            step=1e-3,
            output=tmp_path / "o.csv",
            serial=True,
        )
    with pytest.raises(SweepError, match="give one of them"):
        run_paper_sweep(
            [{"plant.m_h": 1.0}], fmu_dir=fmu_dir, output=tmp_path / "o.csv", serial=True, workers=2
        )
    with pytest.raises(SweepError, match="does not combine"):
        run_paper_sweep(
            [{"plant.m_h": 1.0}], fmu_dir=fmu_dir, output=tmp_path / "o.csv", scheduler="tcp://x:1", workers=2
        )
    with pytest.raises(SweepError, match="missing"):
        run_paper_sweep([{"plant.m_h": 1.0}], fmu_dir=tmp_path, output=tmp_path / "o.csv", serial=True)
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        with pytest.raises(SweepError, match="pyarrow"):
            run_paper_sweep([{"plant.m_h": 1.0}], fmu_dir=fmu_dir, output=tmp_path / "o.parquet", serial=True)


def test_sweep_over_an_ssp(tmp_path, fmu_dir) -> None:
    from fmu_export.build import build_ssp

    archive = build_ssp(tmp_path / "FuzzyDSCPlatform.ssp", fmu_dir)
    rows = run_paper_sweep(
        Sweep.grid({"plant.m_h": [50.0], "controller.use_fuzzy": [True, False]}),
        ssp=archive,
        stop_time=STOP,
        output=tmp_path / "s.csv",
        serial=True,
        progress=False,
    )
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[0]["system"].startswith("ssp:") and rows[0]["e_l_max"] < rows[1]["e_l_max"]


# ------------------------------------------------------------------------------------------ report, CLI
def test_plot_and_weight_table(tmp_path) -> None:
    rows = [
        {
            "status": "ok",
            "plant.m_h": w / 9.8,
            "controller.use_fuzzy": f,
            "driver_weight_N": w,
            "e_l_max": (0.04 if not f else 0.005) * (1 + w / 1500),
            "window_start_s": 2.0,
            "stop_time_s": 10.0,
        }
        for w in (0.0, 750.0, 1500.0)
        for f in (False, True)
    ]
    rows.append(
        {
            "status": "failed",
            "plant.m_h": 1.0,
            "controller.use_fuzzy": True,
            "driver_weight_N": 9.8,
            "e_l_max": None,
        }
    )
    path = paper.plot_sweep(rows, tmp_path / "fig.png")
    assert path.stat().st_size > 5000
    table = paper.weight_table(rows).splitlines()
    assert "DSC max|e_l| [m]" in table[0] and "Fuzzy-DSC max|e_l| [m]" in table[0]
    assert table[2].split() == ["0", "0.04000", "0.00500", "8.00"]
    assert len(table) == 5


def _cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="fdsc")
    add = parser.add_subparsers(dest="command", required=True)
    add_sweep_parser(add)
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_grid_serial_resume_and_plot(tmp_path, fmu_dir, capsys) -> None:
    out, fig = tmp_path / "sweep.csv", tmp_path / "fig.png"
    argv = [
        "sweep",
        "--grid",
        "plant.m_h=50,60",
        "--grid",
        "controller.use_fuzzy=false,true",
        "--serial",
        "--stop-time",
        str(STOP),
        "--fmu-dir",
        str(fmu_dir),
        "--output",
        str(out),
        "--plot",
        str(fig),
        "-q",
    ]
    assert _cli(argv) == 0
    text = capsys.readouterr().out
    assert "4 runs: 4 run now, 0 skipped" in text and "0 failed" in text
    assert "DSC / Fuzzy-DSC" in text and fig.exists()
    assert len(_file_rows(out)) == 4
    assert _cli(argv) == 0
    assert "4 runs: 0 run now, 4 skipped" in capsys.readouterr().out
    runs = tmp_path / "runs.csv"
    runs.write_text("plant.m_p\n-3\n")
    assert (
        _cli(
            [
                "sweep",
                "--runs",
                str(runs),
                "--serial",
                "--stop-time",
                str(STOP),
                "--fmu-dir",
                str(fmu_dir),
                "--output",
                str(tmp_path / "f.csv"),
                "-q",
            ]
        )
        == 1
    )
    assert "1 failed" in capsys.readouterr().out
    assert [r["status"] for r in _file_rows(tmp_path / "f.csv")] == ["failed"]
    with pytest.raises(SweepError, match="nothing to sweep"):
        _cli(["sweep", "--serial"])
    with pytest.raises(SystemExit):
        _cli(["sweep", "--grid", "m_h=1,2"])


def test_fdsc_cli_knows_the_sweep_command() -> None:
    from fdsc.cli import build_parser

    args = build_parser().parse_args(["sweep", "--example", "--workers", "2"])
    assert args.func is cmd_sweep and args.example and args.workers == 2
    assert math.isclose(Sweep.grid(paper.example_axes()).runs[-1]["plant.m_h"], 1500 / 9.8)


def test_the_generic_runner_is_given_its_metrics_and_its_system(tmp_path, fmu_dir) -> None:
    """cosim.sweep knows no application: the metrics and how to build a system from a folder of FMUs are
    arguments (fdsc_apps.paper.run_paper_sweep passes the paper's)."""
    with pytest.raises(SweepError, match="metrics"):
        run_sweep([{"plant.m_h": 1.0}], fmu_dir=fmu_dir, output=tmp_path / "o.csv", serial=True)
    with pytest.raises(SweepError, match="no system from a folder"):
        run_sweep(
            [{"plant.m_h": 1.0}],
            fmu_dir=fmu_dir,
            output=tmp_path / "o.csv",
            serial=True,
            metrics=paper.SWEEP_METRICS,
        )
    assert not (tmp_path / "o.csv").exists()


# ------------------------------------------------------------------------------------------ a remote cluster
AUDIT_PRELOAD = '''
"""Preloaded into the test's Dask workers: refuse and log every open of a path in the client's folder."""
import os
import sys

FORBIDDEN = os.environ["FDSC_TEST_CLIENT_FOLDER"]
LOG = os.environ["FDSC_TEST_OPEN_LOG"]


def _hook(event, args):
    if event not in ("open", "os.listdir", "os.scandir") or not args:
        return
    path = args[0]
    if isinstance(path, (str, bytes)) and os.fsdecode(path).startswith(FORBIDDEN):
        descriptor = os.open(LOG, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o600)
        os.write(descriptor, (os.fsdecode(path) + "\\n").encode())
        os.close(descriptor)
        raise PermissionError(f"the test forbids this worker to open {os.fsdecode(path)}")


sys.addaudithook(_hook)
'''


def _wait_for(predicate, timeout: float, what: str) -> None:
    import time

    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(0.05)


@pytest.fixture
def remote_cluster(tmp_path):
    """A scheduler and two workers as separate `dask` processes on 127.0.0.1, their working directory and
    local directory a fresh folder beside the client's, the client's folder forbidden to them (an audit
    hook preloaded into each worker refuses and logs every open of a path in it); all killed at the end."""
    pytest.importorskip("dask.distributed")
    import json
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    dask = Path(sys.executable).with_name("dask")
    if not dask.is_file():
        pytest.skip(f"{dask} is not installed (the sweep extra)")
    client_folder = tmp_path / "client"
    worker_folder = tmp_path / "workers"
    client_folder.mkdir()
    worker_folder.mkdir()
    preload = worker_folder / "forbid_client_folder.py"
    preload.write_text(AUDIT_PRELOAD)
    open_log = worker_folder / "forbidden_opens.log"
    environment = {
        **os.environ,
        **{
            f"DASK_{k.upper().replace('.', '__').replace('-', '_')}": str(v)
            for k, v in sw.QUIET_CLUSTER.items()
        },
        "FDSC_TEST_CLIENT_FOLDER": str(client_folder),
        "FDSC_TEST_OPEN_LOG": str(open_log),
    }
    environment.pop("FDSC_CACHE_DIR", None)
    scheduler_file = worker_folder / "scheduler.json"
    processes: list[subprocess.Popen] = []

    def start(*arguments: str, log_name: str) -> subprocess.Popen:
        handle = open(worker_folder / log_name, "wb")
        process = subprocess.Popen(
            [str(dask), *arguments],
            cwd=worker_folder,
            env=environment,
            stdout=handle,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        handle.close()
        processes.append(process)
        return process

    try:
        start(
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(scheduler_file),
            log_name="scheduler.log",
        )
        _wait_for(lambda: scheduler_file.is_file() and scheduler_file.stat().st_size > 0, 60, "the scheduler")
        _wait_for(lambda: "address" in json.loads(scheduler_file.read_text() or "{}"), 10, "its address")
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        workers = []
        for name in ("w1", "w2"):
            local = worker_folder / name
            local.mkdir()
            workers.append(
                start(
                    "worker",
                    address,
                    "--name",
                    name,
                    "--host",
                    "127.0.0.1",
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--local-directory",
                    str(local),
                    "--preload",
                    str(preload),
                    "--death-timeout",
                    "60",
                    log_name=f"{name}.log",
                )
            )
        yield address, workers, client_folder, worker_folder, open_log
    finally:
        for process in reversed(processes):
            if process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
        for process in processes:
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(timeout=10)


@pytest.mark.slow  # a scheduler and two worker processes
def test_remote_cluster_without_shared_files_survives_a_dead_worker(
    tmp_path, built, native_dir, remote_cluster
):
    """The client's SSP and FMU folder exist only in its own folder, which the workers may not open: the
    sweep sends the files to them (content-addressed, cached in their local directory); a worker killed
    mid-sweep loses no finished run and the sweep completes on the other, every run on file once."""
    import os
    import shutil
    import signal
    import threading

    from dask.distributed import Client

    address, workers, client_folder, worker_folder, open_log = remote_cluster
    ssp = client_folder / "only-here" / "Platform.ssp"
    ssp.parent.mkdir()
    shutil.copy(built / "FuzzyDSCPlatformNative.ssp", ssp)
    fmus = client_folder / "fmus"
    shutil.copytree(native_dir, fmus)
    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
        assert {w["host"] for w in client.scheduler_info()["workers"].values()} == {"127.0.0.1"}

    # --fmu-dir: the FMUs of the client's folder, equal to a serial sweep of the same files
    runs = Sweep.grid({"plant.m_h": [40.0, 80.0], "controller.use_fuzzy": [True, False]})
    remote = run_paper_sweep(
        runs,
        fmu_dir=fmus,
        stop_time=STOP,
        output=client_folder / "fmus.csv",
        scheduler=address,
        progress=False,
    )
    serial = run_paper_sweep(
        runs, fmu_dir=fmus, stop_time=STOP, output=client_folder / "serial.csv", serial=True, progress=False
    )
    assert all(r["status"] == "ok" for r in remote)
    assert [_metrics(r) for r in remote] == [_metrics(r) for r in serial]
    assert {r["system"] for r in remote} == {f"paper:{fmus.resolve()}"}  # the client's name of the system

    # the SSP; worker w1 killed once 20 runs are on file
    out = client_folder / "ssp.csv"
    masses = [i * 1.5 for i in range(100)]
    sweep = Sweep.grid({"plant.m_h": masses, "controller.use_fuzzy": [False, True]})
    stop = threading.Event()
    killed: list[int] = []

    def kill_when_running() -> None:
        while not stop.is_set():
            if out.is_file() and len(out.read_text().splitlines()) > 20:
                os.kill(workers[0].pid, signal.SIGKILL)
                killed.append(len(_file_rows(out)))
                return
            stop.wait(0.01)

    killer = threading.Thread(target=kill_when_running, daemon=True)
    killer.start()
    try:
        rows = run_paper_sweep(sweep, ssp=ssp, stop_time=10.0, output=out, scheduler=address, progress=False)
    finally:
        stop.set()
        killer.join(timeout=10)
    assert killed and killed[0] < len(sweep), "the worker was not killed mid-sweep"
    assert workers[0].wait(timeout=10) == -signal.SIGKILL
    assert len(rows) == len(sweep) and all(r["status"] == "ok" for r in rows), [
        r["error"] for r in rows if r["status"] != "ok"
    ][:3]
    on_file = [r["run_id"] for r in _file_rows(out)]
    assert sorted(on_file) == sorted(r["run_id"] for r in rows)  # every run once: none lost, none twice
    assert len({r["worker"] for r in rows}) == 2  # both workers ran some before w1 died
    resumed = run_paper_sweep(sweep, ssp=ssp, stop_time=10.0, output=out, scheduler=address, progress=False)
    assert all(r["skipped"] for r in resumed)

    # the workers opened nothing of the client's folder; their cached copies are the client's files
    assert not open_log.exists(), open_log.read_text()
    cached = sorted(worker_folder.glob("w*/**/fdsc-sweep-files/*/Platform.ssp"))
    assert cached and all(p.read_bytes() == ssp.read_bytes() for p in cached)
    assert all(oct(p.parent.parent.stat().st_mode & 0o777) == "0o700" for p in cached)
    cached_fmus = sorted(worker_folder.glob("w*/**/fdsc-sweep-files/*/Platform4DOF.fmu"))
    assert cached_fmus and all(
        p.read_bytes() == (fmus / "Platform4DOF.fmu").read_bytes() for p in cached_fmus
    )


def test_the_file_bundle_is_content_addressed_and_checked_before_use(
    tmp_path, native_dir, monkeypatch
) -> None:
    """What a sweep sends its workers: the files by SHA-256; a worker's cached copy is written once, private,
    and rewritten when it no longer matches; a damaged bundle or an unsafe name is refused."""
    import dataclasses
    import os

    from cosim.sweep import transfer

    fmus = tmp_path / "client" / "fmus"
    fmus.mkdir(parents=True)
    from fdsc_apps.scenario import PAPER_FOLDER

    for stem in PAPER_FOLDER.stems:
        (fmus / f"{stem}.fmu").write_bytes((native_dir / f"{stem}.fmu").read_bytes())
    source = sw.resolve_source(fmu_dir=fmus, folder_system=PAPER_FOLDER)
    bundle = transfer.make_bundle(source)
    assert bundle == transfer.make_bundle(source)  # the same files, the same address
    assert {name for name, _, _ in bundle.files} == {f"{stem}.fmu" for stem in PAPER_FOLDER.stems}
    assert all(sha == hashlib.sha256(content).hexdigest() for _, sha, content in bundle.files)
    cache = tmp_path / "worker-cache"
    monkeypatch.setenv(transfer.CACHE_ENV, str(cache))
    folder = transfer.materialize(bundle)
    assert folder == cache / bundle.digest and oct(cache.stat().st_mode & 0o777) == "0o700"
    local = transfer.localize(source, bundle)
    assert local.path == str(folder) and local.kind == source.kind
    assert (folder / "Platform4DOF.fmu").read_bytes() == (fmus / "Platform4DOF.fmu").read_bytes()
    (folder / "Platform4DOF.fmu").write_bytes(b"tampered")  # a damaged copy is rewritten before use
    assert transfer.materialize(bundle) == folder
    assert (folder / "Platform4DOF.fmu").read_bytes() == (fmus / "Platform4DOF.fmu").read_bytes()
    rows = [
        sw.execute_run(
            source, {"stop_time": STOP, "step": 1e-3, "window_start": 2.0}, {}, paper.SWEEP_METRICS
        ),
        sw.execute_run(
            local, {"stop_time": STOP, "step": 1e-3, "window_start": 2.0}, {}, paper.SWEEP_METRICS, bundle
        ),
    ]
    sw.release_simulations()
    assert rows[0]["status"] == rows[1]["status"] == "ok"
    assert [rows[0][m] for m in paper.METRIC_COLUMNS] == [rows[1][m] for m in paper.METRIC_COLUMNS]
    other = transfer.make_bundle(sw.resolve_source(fmu_dir=native_dir, folder_system=PAPER_FOLDER))
    assert other.digest == bundle.digest  # content, not the client's path, is the address
    name, sha, content = bundle.files[0]
    damaged = dataclasses.replace(bundle, files=((name, sha, content + b"x"), *bundle.files[1:]))
    transfer._VERIFIED.clear()
    with pytest.raises(SweepError, match="arrived damaged"):
        transfer.materialize(damaged)
    unsafe = dataclasses.replace(bundle, files=(("../escape.fmu", sha, content),))
    with pytest.raises(SweepError, match="unsafe path"):
        transfer.materialize(unsafe)
    assert not (cache.parent / "escape.fmu").exists()
    assert os.listdir(cache) == [bundle.digest]  # no staging folder left behind
