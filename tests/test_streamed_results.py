"""Streamed results (issue 23 items 1, 2 and 4): rows reach the output while the run goes, through a
``.running`` file renamed over the output when the run ends; SIGINT, SIGTERM, a failing FMU and a crashing
one (a native FMU patched to segfault in fmi2DoStep, run out of process) and SIGKILL leave a readable file
with every row up to the last flush and a sidecar that says how the run ended; the HDF5 format holds the same
rows bit for bit; the recorder's memory is bounded; a paced run records its lateness distribution."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import h5py
import numpy as np
import pytest
from native_fmu_helpers import PITCH_FAILURE

import cosim.master
from cosim.errors import ResultsFileError
from cosim.master import MasterError, simulate
from cosim.recorder import CHUNK_ROWS
from cosim.results import read_csv, read_results, sidecar_path
from cosim.ssp import load_ssp
from cosim.streaming import running_path

NATIVE = "FuzzyDSCPlatformNative.ssp"


def _status(path: Path) -> str:
    return json.loads(sidecar_path(path).read_text())["metadata"]["status"]


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool((a.view(np.uint64) == b.view(np.uint64)).all())


def test_the_streamed_csv_is_the_text_write_csv_gives_and_the_hdf5_holds_the_same_rows(
    built, tmp_path
) -> None:
    system = load_ssp(built / NATIVE)
    result = simulate(system, stop_time=2.0, output=tmp_path / "r.csv")
    assert result.status == "finished" and result.metadata["components"]["plant"]["fmu"].endswith(
        "Platform4DOF.fmu"
    )
    assert (
        result.metadata["components"]["plant"]["fmu"] == "resources/Platform4DOF.fmu"
    )  # its place in the SSP
    result.write_csv(tmp_path / "whole.csv")
    assert (tmp_path / "r.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    assert not running_path(tmp_path / "r.csv").exists() and _status(tmp_path / "r.csv") == "finished"
    h5 = simulate(load_ssp(built / NATIVE), stop_time=2.0, output=tmp_path / "r.h5")
    back = read_results(tmp_path / "r.h5")
    assert _same(back.rows, result.rows) and _same(h5.rows, result.rows) and back.columns == result.columns
    assert back.status == "finished" and back.metadata["system"] == "FuzzyDSCPlatform"
    with h5py.File(tmp_path / "r.h5") as handle:  # what MATLAB's h5read and Octave see: one dataset a column
        assert handle["results/plant.l1"].compression == "gzip" and handle["results/plant.l1"].shuffle
        assert json.loads(handle.attrs["metadata"])["status"] == "finished"
        assert json.loads(handle.attrs["statistics"])["rows"] == 2001
        assert np.array_equal(handle["results/time"][:], result.time)


def test_a_failed_run_replaces_the_old_output_with_its_rows_marked_failed(built, tmp_path) -> None:
    (tmp_path / "r.csv").write_bytes(b"time,x\r\n0.0,1.0\r\n")  # an older run's file
    system = load_ssp(built / NATIVE)
    for name, value in PITCH_FAILURE.items():
        system.set(name, value)
    with pytest.raises(MasterError) as caught:
        simulate(system, stop_time=5.0, output=tmp_path / "r.csv")
    kept = read_csv(tmp_path / "r.csv")
    assert len(kept.rows) == 1456 and kept.status.startswith("failed at t = 1.455 s: plant: fmi2DoStep")
    assert kept.metadata["partial"] is True and not kept.finished
    assert _same(kept.rows, caught.value.result.rows)
    assert not running_path(tmp_path / "r.csv").exists()


def test_a_long_run_keeps_bounded_memory_and_streams_every_row(built, tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(cosim.master, "KEEP_ROWS_BYTES", 0)  # as a run too long to keep in memory
    sizes = []
    original = cosim.master.Recorder.flush

    def flush(self):
        sizes.append(len(self.rows))
        original(self)

    monkeypatch.setattr(cosim.master.Recorder, "flush", flush)
    result = simulate(
        load_ssp(built / NATIVE), stop_time=10.0, output=tmp_path / "r.h5", record=("plant.l1",)
    )
    assert result.rows.shape == (0, 2) and result.statistics["rows"] == 10001
    assert max(sizes) <= CHUNK_ROWS
    back = read_results(tmp_path / "r.h5")
    reference = simulate(load_ssp(built / NATIVE), stop_time=10.0, record=("plant.l1",))
    assert _same(back.rows, reference.rows)


def test_a_torn_last_line_is_dropped_on_read(tmp_path) -> None:
    (tmp_path / "r.csv").write_bytes(b"time,a\r\n0.0,1.5\r\n0.001,2.5\r\n0.002,3.")
    assert read_csv(tmp_path / "r.csv").rows.tolist() == [[0.0, 1.5], [0.001, 2.5]]


def test_a_paced_run_records_its_lateness_distribution(built, tmp_path) -> None:
    result = simulate(load_ssp(built / NATIVE), stop_time=0.2, real_time=True, output=tmp_path / "r.csv")
    stats = json.loads(sidecar_path(tmp_path / "r.csv").read_text())["statistics"]
    assert stats["paced_points"] == 200 == result.statistics["paced_points"]
    for key in ("lateness_median_s", "lateness_p99_s", "lateness_p999_s", "worst_lateness_s"):
        assert 0.0 <= stats[key] <= stats["worst_lateness_s"] + 1e-6 < 1.0
    assert stats["lateness_median_s"] <= stats["lateness_p99_s"] <= stats["lateness_p999_s"]


# ---------------------------------------------------------------------------------------------- out of process
def _start(ssp: Path, folder: Path, output: str, *args: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "fdsc", "run", str(ssp), "-o", output, "-q", *args]
    return subprocess.Popen(command, cwd=folder, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_rows(path: Path, rows: int, process: subprocess.Popen, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size > 0 and path.read_bytes().count(b"\n") > rows:
            return
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError(f"{path} did not reach {rows} rows")


@pytest.mark.parametrize(
    ("signum", "message"), [(signal.SIGINT, "fdsc: interrupted"), (signal.SIGTERM, "fdsc: terminated")]
)
def test_an_interrupted_run_keeps_its_rows_and_says_where_it_stopped(
    built, tmp_path, signum, message
) -> None:
    (tmp_path / "r.csv").write_bytes(b"time,x\r\n0.0,1.0\r\n")  # an older run's file: replaced by the new one
    process = _start(built / NATIVE, tmp_path, "r.csv", "--stop-time", "100", "--real-time")
    try:
        _wait_for_rows(tmp_path / "r.running.csv", 300, process)
        process.send_signal(signum)
        _, err = process.communicate(timeout=30)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == (130 if signum == signal.SIGINT else 128 + signal.SIGTERM)  # 143: SIGTERM
    kept = read_csv(tmp_path / "r.csv")
    assert kept.status.startswith("interrupted at t = ") and kept.metadata["partial"] is True
    t = float(kept.status.split("= ")[1].split(" s")[0])
    assert len(kept.rows) == round(t / 1e-3) + 1 >= 301  # every row up to where it stopped
    assert np.allclose(np.diff(kept.time), 1e-3)
    assert err.splitlines() == [
        f"fdsc run: {kept.status}; the {len(kept.rows)} rows so far are in r.csv",
        message,
    ]
    assert not running_path(tmp_path / "r.csv").exists()


def test_a_killed_run_leaves_its_running_file_readable_and_the_old_output_alone(built, tmp_path) -> None:
    (tmp_path / "r.h5").write_bytes(b"old")
    process = _start(built / NATIVE, tmp_path, "r.h5", "--stop-time", "100", "--real-time")
    partial = tmp_path / "r.running.h5"
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not _rows_in(partial, 300):
            assert process.poll() is None
            time.sleep(0.1)
        process.kill()  # SIGKILL: nothing runs after it
        process.wait(timeout=30)
    finally:
        process.kill()
        process.wait()
    kept = read_results(partial)
    assert kept.status == "running" and not kept.finished and _status(partial) == "running"
    assert len(kept.rows) > 300 and np.allclose(np.diff(kept.time), 1e-3)
    assert (tmp_path / "r.h5").read_bytes() == b"old"


def _rows_in(path: Path, rows: int) -> bool:
    """Whether the HDF5 file of a running run holds more than ``rows`` rows (a read may meet a write)."""
    try:
        return path.exists() and sidecar_path(path).exists() and len(read_results(path).rows) > rows
    except ResultsFileError:
        return False


def _crashing_ssp(built: Path, folder: Path, at: float) -> Path:
    """The native SSP whose MotionReference dereferences NULL in fmi2DoStep from t = ``at``."""
    work = folder / "crash"
    with zipfile.ZipFile(built / "fmus-native" / "MotionReference.fmu") as archive:
        archive.extractall(work)
    source = work / "sources" / "fmi2Functions.c"
    text = source.read_text()
    head = "    (void)noSetFMUStatePriorToCurrentPoint;\n"
    assert text.count(head) == 1
    crash = f"    if (currentCommunicationPoint >= {at!r}) {{ volatile int *null = 0; *null = 1; }}\n"
    source.write_text(text.replace(head, head + crash))
    library = work / "binaries" / "linux64" / "MotionReference.so"
    command = ["gcc", "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-fvisibility=hidden", "-shared"]
    sources = sorted(str(p) for p in (work / "sources").glob("*.c"))
    subprocess.run(
        [*command, f"-I{work / 'sources'}", "-o", str(library), *sources, "-lm"], check=True, timeout=120
    )
    fmu = folder / "MotionReference.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        for path in sorted(work.rglob("*")):
            if path.is_file():
                archive.write(path, path.relative_to(work).as_posix())
    ssp = folder / "crash.ssp"
    with zipfile.ZipFile(built / NATIVE) as original, zipfile.ZipFile(ssp, "w") as patched:
        for item in original.infolist():
            data = original.read(item)
            if item.filename.endswith("MotionReference.fmu"):
                data = fmu.read_bytes()
            patched.writestr(item, data)
    shutil.rmtree(work)
    return ssp


@pytest.mark.skipif(not shutil.which("gcc"), reason="needs gcc to build the crashing FMU")
def test_a_crashing_fmu_leaves_the_rows_up_to_the_last_flush_marked_running(built, tmp_path) -> None:
    ssp = _crashing_ssp(built, tmp_path, 2.5)
    (tmp_path / "r.csv").write_bytes(b"time,x\r\n0.0,1.0\r\n")
    process = _start(ssp, tmp_path, "r.csv", "--stop-time", "5", "--real-time")
    try:
        process.communicate(timeout=60)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == -signal.SIGSEGV
    kept = read_results(tmp_path / "r.running.csv")
    assert kept.status == "running" and not kept.finished  # the reader tells it never finished
    assert 800 <= len(kept.rows) <= 2501 and np.allclose(np.diff(kept.time), 1e-3)  # flushes every 0.9 s
    assert (tmp_path / "r.csv").read_bytes() == b"time,x\r\n0.0,1.0\r\n"
    assert os.path.getsize(tmp_path / "r.running.csv") > 0


def test_after_a_first_interrupt_a_second_one_ends_the_process_at_once() -> None:
    code = (
        "import signal, cosim.master as m; m._second_interrupt_stops_at_once(); "
        "assert signal.getsignal(signal.SIGINT) is signal.SIG_DFL; "
        "assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL; "
        "import os; os.kill(os.getpid(), signal.SIGINT); print('survived')"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == -signal.SIGINT and "survived" not in done.stdout, done.stderr


def test_plot_and_animate_read_an_hdf5_result(built, tmp_path, capsys) -> None:
    from fdsc.cli import main

    system = load_ssp(built / NATIVE)
    simulate(system, stop_time=0.2, output=tmp_path / "r.h5", record=("plant.*",))
    figure = tmp_path / "l1.png"
    assert main(["plot", str(tmp_path / "r.h5"), "--columns", "plant.l1", "-o", str(figure)]) == 0
    assert figure.stat().st_size > 0
    gif = tmp_path / "r.gif"
    assert main(["animate", str(tmp_path / "r.h5"), "-o", str(gif), "--every", "50", "--dpi", "20"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith(f"wrote {gif}: 5 frames")
    shutil.copy(tmp_path / "r.h5", tmp_path / "r.running.h5")  # as a crashed run left it, marked running
    shutil.copy(tmp_path / "r.h5.json", tmp_path / "r.running.h5.json")
    with h5py.File(tmp_path / "r.running.h5", "r+") as handle:
        handle.attrs["metadata"] = json.dumps({"status": "running"})
    assert main(["plot", str(tmp_path / "r.running.h5"), "--columns", "plant.l1", "-o", str(figure)]) == 0
    assert "the run did not finish (running)" in capsys.readouterr().err
