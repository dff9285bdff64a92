"""Run every benchmark script's main() and write its dated section (the latest result) into bench/RESULTS.md.

Each script runs in a fresh interpreter (``python bench/<name>.py [--quick] --lines-file ...``): the FMUs
share one interpreter with their host, so a fresh process per script keeps them from measuring each other's
leftovers (loaded modules, leaked instances, heap growth). ``--in-process`` calls the main() functions in
this process instead.

Run: ``.venv/bin/python bench/run_all.py [--quick] [--only NAME ...] [--no-write]``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
SCRIPTS = (
    "plant_step",
    "fmi_call_cost",
    "paper_reproduction",
    "cosim_speed",
    "scaling",
    "memory",
    "instance_churn",
    "sweep_scaling",
    "native_speed",
    "controller_robustness",
    "driving_cueing",
    "whole_process",
    "long_results",
    "realtime_pacing",
)
"""bench/long_run.py (1 hour of simulated time, ~11 min) runs on its own; realtime_pacing takes 2 minutes of
real time."""
RESULTS = BENCH / "RESULTS.md"


def machine() -> dict[str, str]:
    """Date, kernel/machine, CPU model, cores, Python, fmpy and pythonfmu versions, commit."""
    from importlib.metadata import PackageNotFoundError, version

    def command(*argv: str) -> str:
        try:
            return subprocess.run(argv, capture_output=True, text=True, check=True, cwd=ROOT).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    cpu = "unknown"
    try:
        for text in Path("/proc/cpuinfo").read_text().splitlines():
            if text.startswith("model name"):
                cpu = text.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for package in ("fmpy", "pythonfmu", "libcosimpy", "numpy", "scipy"):
        try:
            versions[package] = version(package)
        except PackageNotFoundError:
            versions[package] = "not installed"
    return {
        "date": command("date"),
        "machine": command("uname", "-srm"),
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "versions": ", ".join(f"{k} {v}" for k, v in versions.items()),
        "commit": command("git", "rev-parse", "--short", "HEAD"),
        "load": " ".join(f"{v:.2f}" for v in os.getloadavg()),
    }


def run_script(name: str, quick: bool, in_process: bool) -> tuple[list[str], float, str]:
    """The script's result lines, its duration [s] and a note (exit code, failure)."""
    started = time.perf_counter()
    argv = ["--quick"] if quick else []
    if in_process:
        if str(BENCH) not in sys.path:
            sys.path.insert(0, str(BENCH))
        try:
            lines = importlib.import_module(name).main(argv)
            return lines, time.perf_counter() - started, ""
        except Exception as exc:  # noqa: BLE001 - report and go on with the next script
            return [], time.perf_counter() - started, f"failed: {type(exc).__name__}: {exc}"
    with tempfile.TemporaryDirectory(prefix="fdsc_bench_") as tmp:
        lines_file = Path(tmp) / "lines.json"
        proc = subprocess.run(
            [sys.executable, str(BENCH / f"{name}.py"), *argv, "--lines-file", str(lines_file)],
            cwd=ROOT,
            capture_output=True,
            text=True,
        )
        duration = time.perf_counter() - started
        note = ""
        if lines_file.exists():
            lines = json.loads(lines_file.read_text())
            if proc.returncode != 0:
                tail = (proc.stderr.strip().splitlines() or [""])[-1]
                note = f"exit code {proc.returncode} after writing its results ({tail[:160]})"
        else:
            lines = []
            tail = "\n".join(proc.stderr.strip().splitlines()[-5:])
            note = f"failed with exit code {proc.returncode}: {tail}"
        return lines, duration, note


HEADER = (
    "# Benchmark results\n\n"
    "The latest result of each script in `bench/`, one section per script (the history is git's: "
    "`git log -p bench/RESULTS.md`). `bench/run_all.py` replaces the section of every script it runs. "
    "Lines read `name: value unit (target: ..., met|missed|info)`.\n"
)


def read_sections(text: str) -> dict[str, str]:
    """The sections of RESULTS.md by script name (``## <name>`` up to the next one), in file order."""
    sections: dict[str, str] = {}
    name = None
    for line in text.splitlines(keepends=True):
        if line.startswith("## "):
            name = line[3:].strip()
            sections[name] = line
        elif name is not None:
            sections[name] += line
    return sections


def section(
    name: str, info: dict[str, str], lines: list[str], duration: float, note: str, quick: bool
) -> str:
    """One script's section: when, where and what it measured."""
    out = [
        f"## {name}",
        "",
        f"- run: {info['date']}{' (--quick)' if quick else ''}; {duration:.0f} s{'; ' + note if note else ''}",
        f"- machine: {info['machine']}; CPU: {info['cpu']}; cores: {info['cores']}",
        f"- Python {info['python']}; {info['versions']}; commit {info['commit']}",
        f"- load average at start (1, 5, 15 min): {info['load']}; at end: "
        + " ".join(f"{v:.2f}" for v in os.getloadavg()),
        "",
        "```",
        *lines,
        "```",
        "",
    ]
    return "\n".join(out) + "\n"


def write_results(
    info: dict[str, str], sections: list[tuple[str, list[str], float, str]], quick: bool
) -> None:
    """Replace the sections of the scripts that ran (new ones in :data:`SCRIPTS` order), keep the others."""
    kept = read_sections(RESULTS.read_text()) if RESULTS.exists() else {}
    for name, lines, duration, note in sections:
        kept[name] = section(name, info, lines, duration, note, quick)
    order = [n for n in SCRIPTS if n in kept] + [n for n in kept if n not in SCRIPTS]
    RESULTS.write_text(HEADER + "\n" + "".join(kept[n] for n in order))


def main(argv: Sequence[str] | None = None) -> list[str]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="pass --quick to every script")
    parser.add_argument("--only", nargs="+", choices=SCRIPTS, help="run only these scripts")
    parser.add_argument("--in-process", action="store_true", help="call the main() functions in this process")
    parser.add_argument("--no-write", action="store_true", help="do not write bench/RESULTS.md")
    parser.add_argument("--no-build", action="store_true", help="do not run `fdsc build` first")
    args = parser.parse_args(list(argv) if argv is not None else None)
    info = machine()
    print(
        f"fdsc benchmarks, {info['date']}: {info['machine']}, {info['cpu']}, {info['cores']} cores, "
        f"Python {info['python']}, {info['versions']}; load average {info['load']}",
        flush=True,
    )
    if not args.no_build:
        fdsc = Path(sys.executable).with_name("fdsc")
        proc = subprocess.run([str(fdsc), "build"], cwd=ROOT, capture_output=True, text=True)
        print(f"fdsc build: exit code {proc.returncode}", flush=True)
        if proc.returncode != 0:
            print(proc.stderr[-2000:], file=sys.stderr)
    sections = []
    all_lines: list[str] = []
    for name in args.only or SCRIPTS:
        print(f"\n== {name} ==", flush=True)
        lines, duration, note = run_script(name, args.quick, args.in_process)
        for text in lines:
            print(text)
        print(f"-- {name}: {duration:.0f} s{'; ' + note if note else ''}", flush=True)
        sections.append((name, lines, duration, note))
        all_lines.extend(lines)
    missed = [t for t in all_lines if t.endswith(", missed)")]
    met = sum(1 for t in all_lines if t.endswith(", met)"))
    print(f"\ntargets: {met} met, {len(missed)} missed")
    for text in missed:
        print(f"  missed: {text}")
    if not args.no_write:
        write_results(info, sections, args.quick)
        print(f"wrote {', '.join(name for name, *_ in sections)} into {RESULTS.relative_to(ROOT)}")
    return all_lines


if __name__ == "__main__":
    main()
