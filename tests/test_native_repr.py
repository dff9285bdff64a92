"""fdsc_repr (fmu_support/native) writes doubles exactly as Python's repr(), for messages of the native flavour."""

from __future__ import annotations

import ctypes
import math
import random
import struct

import pytest
from native_helpers import compile_shared, load


@pytest.fixture(scope="module")
def fdsc_repr(tmp_path_factory: pytest.TempPathFactory):
    library = load(
        compile_shared(
            ["fmu_support/native/fdsc_repr.c"],
            "repr",
            ["fmu_support/native"],
        )
    )
    library.fdsc_repr.argtypes = (ctypes.c_double, ctypes.c_char_p)
    library.fdsc_repr.restype = ctypes.c_char_p
    buffer = ctypes.create_string_buffer(32)

    def call(x: float) -> str:
        return library.fdsc_repr(x, buffer).decode()

    return call


SPECIAL = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.1,
    0.5,
    1e-5,
    1.5e-5,
    1e-4,
    1e16,
    1e15,
    1.2e16,
    123456789012345678.0,
    9007199254740993.0,
    5e-324,
    2.2250738585072014e-308,
    1.7976931348623157e308,
    math.pi,
    2000.0,
    0.001,
    1e22,
    1e-7,
    100.0,
    0.3,
    2.0 / 3.0,
    math.inf,
    -math.inf,
    math.nan,
]


@pytest.mark.parametrize("x", SPECIAL)
def test_special_values(fdsc_repr, x: float) -> None:
    assert fdsc_repr(x) == repr(x)


def test_random_doubles(fdsc_repr) -> None:
    rng = random.Random(20261215)
    for _ in range(20000):
        x = struct.unpack("<d", rng.getrandbits(64).to_bytes(8, "little"))[0]
        if math.isfinite(x):
            assert fdsc_repr(x) == repr(x)
    for _ in range(20000):
        x = rng.uniform(-1, 1) * 10.0 ** rng.randint(-20, 20)
        assert fdsc_repr(x) == repr(x)


def test_decimal_comma_locale_gives_the_same_text(tmp_path) -> None:
    """A host that set a decimal-comma LC_NUMERIC still gets Python's text (a C driver sets the locale)."""
    import os
    import subprocess

    from native_helpers import ROOT

    locales = tmp_path / "locales"
    locales.mkdir()
    made = subprocess.run(
        ["localedef", "-i", "de_DE", "-f", "UTF-8", str(locales / "de_DE.UTF-8")],
        capture_output=True,
        text=True,
    )
    if not (locales / "de_DE.UTF-8").exists():
        pytest.skip(f"cannot build a de_DE locale here: {made.stderr.strip()[:200]}")
    driver = tmp_path / "driver.c"
    driver.write_text(
        '#include <locale.h>\n#include <stdio.h>\n#include "fdsc_repr.h"\n'
        "int main(void) { char b[32]; double xs[] = {0.5, 1.5e-5, 2000.0, 3.25};\n"
        '  if (!setlocale(LC_NUMERIC, "de_DE.UTF-8")) return 2;\n'
        '  printf("%.2f\\n", 0.5);\n'
        '  for (int i = 0; i < 4; i++) printf("%s\\n", fdsc_repr(xs[i], b)); return 0; }\n'
    )
    exe = tmp_path / "driver"
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            f"-I{ROOT / 'fmu_support/native'}",
            str(driver),
            str(ROOT / "fmu_support/native/fdsc_repr.c"),
            "-o",
            str(exe),
            "-lm",
        ],
        check=True,
    )
    run = subprocess.run(
        [str(exe)], capture_output=True, text=True, env={**os.environ, "LOCPATH": str(locales)}
    )
    assert run.returncode == 0, run.stderr
    out = run.stdout.split()
    assert out[0] == "0,50"  # the locale is really in effect
    assert out[1:] == [repr(0.5), repr(1.5e-5), repr(2000.0), repr(3.25)]
