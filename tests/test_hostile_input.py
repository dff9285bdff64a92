"""Issue 24's hostile-input corpus (tests/hostile_corpus.py) run through ``fdsc``: each attack gives its exit
code and one error line naming the input and the rule, in bounded time, writes nothing besides its output
and leaves its temporary folder empty; no traceback, no signal."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hostile_corpus import ATTACKS, MARKER, NATIVE_SSP, Attack


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _environment(tmp: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["TMPDIR"] = str(tmp)
    return env


@pytest.mark.parametrize("attack", ATTACKS, ids=[a.name for a in ATTACKS])
def test_the_attack_is_refused_with_one_line(built, tmp_path, attack: Attack) -> None:
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    argv = attack.build(work, built / NATIVE_SSP)
    before = _tree(work)
    start = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "fdsc", *argv],
        cwd=work,
        env=_environment(tmp),
        capture_output=True,
        text=True,
        timeout=120,
    )
    elapsed = time.monotonic() - start
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == attack.code, done.stderr
    assert "Traceback" not in done.stderr
    if attack.report:
        assert not lines, done.stderr
        assert re.search(attack.message, done.stdout), done.stdout
    elif attack.code == 0:
        assert not lines, done.stderr
    elif attack.code == 2:
        assert re.search(attack.message, lines[-1]), lines
    else:
        if attack.rows_line:
            assert lines[1:] and re.match(
                r"fdsc run: the \d+ rows computed before the failure are in", lines[-1]
            )
            lines = lines[:-1]
        assert len(lines) == 1, lines
        assert re.match(rf"fdsc \w+: error: .*{attack.message}", lines[0]), lines[0]
    assert elapsed < attack.seconds
    assert not (work / MARKER).exists(), "the attacker's library was loaded"
    assert _tree(work) - before <= set(attack.outputs)
    assert not list(tmp.iterdir()), "temporary folders left behind"


def test_sigterm_removes_the_temporary_folders(built, tmp_path) -> None:
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    process = subprocess.Popen(
        [sys.executable, "-m", "fdsc", "run", str(built / NATIVE_SSP), "-o", "out.csv", "--stop-time", "1e4"],
        cwd=work,
        env=_environment(tmp),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and len(list(tmp.iterdir())) < 2:  # the SSP and the FMUs extracted
        time.sleep(0.05)
    time.sleep(0.3)
    assert list(tmp.iterdir())
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=30)
    assert process.returncode == 128 + signal.SIGTERM, err
    assert err.strip().splitlines()[-1] == "fdsc: terminated"
    assert not list(tmp.iterdir()), "temporary folders left behind after SIGTERM"


def test_the_corpus_covers_every_class() -> None:
    kinds = {attack.kind for attack in ATTACKS}
    assert kinds == {"code", "resources", "one line", "values", "resume", "outputs", "work"}
    assert len({attack.name for attack in ATTACKS}) == len(ATTACKS)


@pytest.mark.parametrize("fmu", ["VehicleManoeuvre", "Platform4DOF", "FuzzyDSCController", "MotionCueing"])
def test_a_huge_communication_step_is_refused_within_a_second(built, fmu) -> None:
    """VehicleManoeuvre's doStep(0, 1e4) took 29 s and 1e6 did not return: every flavour refuses a step
    above 10 s at once, with the same status and message (FMI 2.0 and 3.0 apart from the call's name)."""
    from cosim.instance import open_instance
    from cosim.master import MasterError

    messages: dict[float, set[str]] = {}
    for folder in ("fmus", "fmus-native", "fmus-fmi3"):
        path = built / folder / f"{fmu}.fmu"
        if not path.exists():
            continue
        instance = open_instance(path, "component")
        try:
            instance.begin(0.0)
            instance.enter_initialization(0.0, None)
            instance.exit_initialization(0.0)
            for step in (1e4, 1e6):
                start = time.monotonic()
                with pytest.raises(MasterError) as raised:
                    instance.do_step(0.0, step)
                assert time.monotonic() - start < 1.0
                text = str(raised.value).replace("fmi3DoStep", "fmi2DoStep")
                assert (
                    f"by {step!r} s failed: communication step size must be at most 10.0 s (the largest"
                    in text
                )
                messages.setdefault(step, set()).add(text)
        finally:
            instance.close()
    assert messages and all(len(texts) == 1 for texts in messages.values()), messages


def test_the_loop_cache_refuses_a_folder_others_can_write(tmp_path, monkeypatch) -> None:
    from cosim.native_loop import library

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(library, "BUILD_DIR", None)
    (tmp_path / "fdsc").mkdir(mode=0o700)
    (tmp_path / "fdsc").chmod(0o777)
    with pytest.raises(
        library.LoopBuildError, match=r"refusing the library cache .*fdsc: it is writable by others"
    ):
        library.build_library()
    (tmp_path / "fdsc").chmod(0o700)
    (tmp_path / "fdsc" / "native-loop").symlink_to(tmp_path)
    with pytest.raises(library.LoopBuildError, match=r"native-loop: it is not a folder \(a link\?\)"):
        library.build_library()


def test_a_library_whose_digest_differs_is_not_loaded(tmp_path) -> None:
    from cosim.native_loop import library

    target = tmp_path / "fdsc_loop-x.so"
    target.write_bytes(b"\x7fELF planted")
    assert not library.verified(target)
    (tmp_path / "fdsc_loop-x.so.sha256").write_text("0" * 64 + "\n")
    assert not library.verified(target)
    import hashlib

    (tmp_path / "fdsc_loop-x.so.sha256").write_text(hashlib.sha256(target.read_bytes()).hexdigest())
    assert library.verified(target)


def test_debug_still_shows_the_traceback(built, tmp_path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "fdsc", "--debug", "run", str(built / NATIVE_SSP), "--stop-time", "1e300"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert (
        done.returncode == 1 and "Traceback" in done.stderr and "more than the limit of 2^53" in done.stderr
    )
