"""The reference's C core (controller_fmu/native/reference.c) against controller_fmu/reference.py, bit for bit.

Settings checks, the three profiles at many times (ramp_time 0, step timing edges), spline tables from
random CSVs, the CSV reader on every malformed case of test_reference.py and on random garbage (same
message text), files that are FIFOs, devices, too large or too long, resolve_table_file, the slave's
stroke bookkeeping, the message helpers (repr of floats and strings, :g); and the same workload under
ASan and UBSan through a small C driver. Floats are compared as packed bytes.
"""

from __future__ import annotations

import ctypes
import math
import os
import random
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import test_reference
from native_helpers import CFLAGS, ROOT, SANITIZE, compile_shared, load

from controller_fmu import reference
from controller_fmu.motion_reference_fmu import MotionReference
from controller_fmu.reference import ReferenceSettings, legs_outside_stroke, parse_table, reference_pose
from plant_fmu.parameters import ROBOT_FIELDS, PlatformParameters

SOURCES = [
    "controller_fmu/native/reference.c",
    "fmu_support/native/common/csv_table.c",
    "controller_fmu/native/robot.c",
    "fmu_support/native/common/fdsc_message.c",
    "fmu_support/native/fdsc_repr.c",
    "fmu_support/native/common/kinematics.c",
]
INCLUDES = ["controller_fmu/native", "fmu_support/native/common", "fmu_support/native"]
MESSAGE_SIZE = 8192
SETTING_FIELDS = (
    "pz_amplitude",
    "alpha_amplitude",
    "beta_amplitude",
    "gamma_amplitude",
    "pz_frequency",
    "alpha_frequency",
    "beta_frequency",
    "gamma_frequency",
    "ramp_time",
    "step_period",
    "step_transition",
)
HEADER = "time,pz,alpha,beta,gamma"

d = ctypes.c_double
c_double_p = ctypes.POINTER(ctypes.c_double)


class Settings(ctypes.Structure):
    _fields_ = [("profile", ctypes.c_int)] + [(name, d) for name in SETTING_FIELDS]


class Robot(ctypes.Structure):
    _fields_ = [(name, d) for name in ROBOT_FIELDS]


class Table(ctypes.Structure):
    _fields_ = [
        ("rows", ctypes.c_size_t),
        ("times", c_double_p),
        ("values", c_double_p * 4),
        ("curvatures", c_double_p * 4),
    ]


class State(ctypes.Structure):
    _fields_ = [("violations", ctypes.c_int), ("outside", ctypes.c_int)]


LAYOUT_SOURCE = r"""
#include <stddef.h>
#include "reference.h"
static const size_t LAYOUT[] = {sizeof(FdscReferenceSettings), offsetof(FdscReferenceSettings, pz_amplitude),
    offsetof(FdscReferenceSettings, step_transition), sizeof(FdscReferenceTable),
    offsetof(FdscReferenceTable, values), offsetof(FdscReferenceTable, curvatures), sizeof(FdscReferenceState)};
size_t fdsc_test_layout(int i) { return i < (int)(sizeof LAYOUT / sizeof LAYOUT[0]) ? LAYOUT[i] : 0; }
"""
CTYPES_LAYOUT = [
    ctypes.sizeof(Settings),
    Settings.pz_amplitude.offset,
    Settings.step_transition.offset,
    ctypes.sizeof(Table),
    Table.values.offset,
    Table.curvatures.offset,
    ctypes.sizeof(State),
]


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("nref")
    layout = out / "layout.c"
    layout.write_text(LAYOUT_SOURCE)
    library = load(compile_shared([*SOURCES, layout], "nref", INCLUDES))
    s, sz, p = ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER
    table_pp = p(p(Table))
    signatures = {
        "fdsc_reference_settings_defaults": (None, (p(Settings),)),
        "fdsc_reference_settings_validate": (ctypes.c_int, (p(Settings), s, s, sz)),
        "fdsc_reference_pose": (ctypes.c_int, (p(Settings), p(Table), d, c_double_p, s, sz)),
        "fdsc_reference_table_pose": (None, (p(Table), d, c_double_p)),
        "fdsc_reference_table_parse": (ctypes.c_int, (s, ctypes.c_char_p, sz, sz, table_pp, s, sz)),
        "fdsc_reference_table_load": (ctypes.c_int, (s, table_pp, s, sz)),
        "fdsc_reference_read_table_bytes": (
            ctypes.c_int,
            (s, sz, p(ctypes.c_void_p), p(ctypes.c_size_t), s, sz),
        ),
        "fdsc_reference_table_destroy": (None, (p(Table),)),
        "fdsc_reference_resolve_table_file": (ctypes.c_int, (s, s, s, sz)),
        "fdsc_reference_legs_outside_stroke": (ctypes.c_int, (p(Robot), c_double_p, p(ctypes.c_int), s, sz)),
        "fdsc_reference_state_reset": (None, (p(State),)),
        "fdsc_reference_sample": (
            ctypes.c_int,
            (p(Settings), p(Robot), p(Table), p(State), d, c_double_p, s, sz, s, sz),
        ),
        "fdsc_robot_defaults": (None, (p(Robot),)),
        "fdsc_message_repr_string": (ctypes.c_char_p, (s, s, sz)),
        "fdsc_message_g": (ctypes.c_char_p, (d, ctypes.c_int, s)),
        "fdsc_message_is_blank": (ctypes.c_int, (s,)),
        "fdsc_test_layout": (ctypes.c_size_t, (ctypes.c_int,)),
    }
    for name, (restype, argtypes) in signatures.items():
        function = getattr(library, name)
        function.restype = restype
        function.argtypes = argtypes
    library.free = ctypes.CDLL(None).free
    library.free.argtypes = (ctypes.c_void_p,)
    library.free.restype = None
    return library


def _bytes(values) -> bytes:
    values = [float(v) for v in values]
    return struct.pack(f"<{len(values)}d", *values)


def _message() -> ctypes.Array:
    return ctypes.create_string_buffer(MESSAGE_SIZE)


def _python_error(function, *args) -> tuple[object, str | None]:
    try:
        return function(*args), None
    except (ValueError, TypeError, OverflowError, ZeroDivisionError) as exc:
        return None, str(exc)


def c_settings(values: dict) -> Settings:
    return Settings(values["profile"], *(values[name] for name in SETTING_FIELDS))


def c_robot(robot: dict) -> Robot:
    return Robot(*(robot[name] for name in ROBOT_FIELDS))


class CTable:
    """A table parsed by the C reader (freed on close)."""

    def __init__(self, lib: ctypes.CDLL, pointer) -> None:
        self.lib = lib
        self.pointer = pointer

    def arrays(self) -> tuple[list[float], list[list[float]], list[list[float]]]:
        t = self.pointer.contents
        n = t.rows
        return (
            t.times[:n],
            [t.values[c][:n] for c in range(4)],
            [t.curvatures[c][:n] for c in range(4)],
        )

    def close(self) -> None:
        self.lib.fdsc_reference_table_destroy(self.pointer)


def c_parse(lib: ctypes.CDLL, path: str, data: bytes, max_rows: int = reference.MAX_TABLE_ROWS):
    """(CTable, None) or (None, message) from the C parser."""
    table = ctypes.POINTER(Table)()
    message = _message()
    status = lib.fdsc_reference_table_parse(
        path.encode(), data, len(data), max_rows, ctypes.byref(table), message, MESSAGE_SIZE
    )
    if status:
        return None, message.value.decode()
    return CTable(lib, table), None


def c_load(lib: ctypes.CDLL, path: str):
    table = ctypes.POINTER(Table)()
    message = _message()
    if lib.fdsc_reference_table_load(path.encode(), ctypes.byref(table), message, MESSAGE_SIZE):
        return None, message.value.decode()
    return CTable(lib, table), None


def python_parse(path: str, data: bytes):
    return _python_error(parse_table, path, data)


def assert_same_table(ctable: CTable, table: reference.ReferenceTable) -> None:
    times, values, curvatures = ctable.arrays()
    assert _bytes(times) == _bytes(table.times)
    for c in range(4):
        assert _bytes(values[c]) == _bytes(table.values[c])
        assert _bytes(curvatures[c]) == _bytes(table.second_derivatives[c])


# ------------------------------------------------------------------------------------------ helpers


def test_struct_layout_matches_the_header(lib: ctypes.CDLL) -> None:
    assert [lib.fdsc_test_layout(i) for i in range(len(CTYPES_LAYOUT))] == CTYPES_LAYOUT


def random_text(rng: random.Random) -> str:
    alphabet = (
        "ab 'x\"\\/.~_-\t\n\r\x01\x7f\x85\xa0\xad\xe9\u200b\u2028\u3000\ufeff\ue000\U0001f600\U000f0000\u0378"
    )
    return "".join(rng.choice(alphabet) for _ in range(rng.randrange(0, 12)))


def test_string_repr_and_blank_like_python(lib: ctypes.CDLL) -> None:
    rng = random.Random(21)
    out = ctypes.create_string_buffer(512)
    assigned = 0
    for _ in range(5000):
        text = random_text(rng)
        got = lib.fdsc_message_repr_string(text.encode(), out, 512).decode()
        if "\u0378" in text:  # unassigned: Python escapes it, the C copies it (the documented difference)
            assert got == repr(text).replace("\\u0378", "\u0378")
        else:
            assert got == repr(text), text
            assigned += 1
        assert lib.fdsc_message_is_blank(text.encode()) == (not text.strip()), text
    assert assigned > 3000
    # bytes that are not UTF-8 read as Python shows a surrogateescape'd name
    raw = b"a\xff\xc3(b\xed\xa0\x80"
    assert lib.fdsc_message_repr_string(raw, out, 512).decode() == repr(
        raw.decode("utf-8", "surrogateescape")
    )
    assert lib.fdsc_message_repr_string(b"x" * 100, out, 20).decode() == "'" + "x" * 18  # truncated


def test_g_format_like_python(lib: ctypes.CDLL) -> None:
    rng = random.Random(22)
    out = ctypes.create_string_buffer(64)
    values = [0.0, -0.0, math.inf, -math.inf, math.nan, -math.nan, 0.5, 1e16, 123456.5, 1234565.0, 9.9999995]
    for _ in range(20000):
        bits = rng.getrandbits(64)
        values.append(struct.unpack("<d", bits.to_bytes(8, "little"))[0])
        values.append(round(rng.uniform(-1e7, 1e7), rng.randrange(0, 8)))
    for x in values:
        for precision in (4, 6):
            assert lib.fdsc_message_g(x, precision, out).decode() == format(x, f".{precision}g"), x


# ------------------------------------------------------------------------------------------ settings


def random_settings(rng: random.Random, profile: int | None = None) -> dict:
    period = rng.choice([4.0, rng.uniform(0.05, 10.0)])
    values = {
        "profile": rng.choice([0, 1]) if profile is None else profile,
        "pz_amplitude": rng.uniform(-0.1, 0.1),
        "alpha_amplitude": rng.uniform(-0.2, 0.2),
        "beta_amplitude": rng.uniform(-0.2, 0.2),
        "gamma_amplitude": rng.choice([0.0, rng.uniform(-1.0, 1.0)]),
        "pz_frequency": rng.choice([0.0, rng.uniform(0.0, 3.0)]),
        "alpha_frequency": rng.uniform(0.0, 3.0),
        "beta_frequency": rng.uniform(0.0, 3.0),
        "gamma_frequency": rng.uniform(0.0, 3.0),
        "ramp_time": rng.choice([0.0, 1.0, rng.uniform(0.0, 3.0)]),
        "step_period": period,
        "step_transition": rng.choice([period, period * rng.uniform(0.01, 1.0)]),
    }
    return values


def python_settings(values: dict, table_file: str = "") -> ReferenceSettings:
    return ReferenceSettings(**values, table_file=table_file)


def test_settings_checks_and_defaults(lib: ctypes.CDLL) -> None:
    rng = random.Random(23)
    message = _message()
    defaults = Settings()
    lib.fdsc_reference_settings_defaults(ctypes.byref(defaults))
    python_defaults = ReferenceSettings()
    assert defaults.profile == python_defaults.profile
    assert _bytes(getattr(defaults, n) for n in SETTING_FIELDS) == _bytes(
        getattr(python_defaults, n) for n in SETTING_FIELDS
    )
    failures = 0
    for _ in range(3000):
        values = random_settings(rng, profile=rng.choice([0, 1, 2, 2, -1, 3]))
        for _ in range(rng.randrange(0, 3)):
            name = rng.choice(SETTING_FIELDS)
            values[name] = rng.choice([math.nan, math.inf, -math.inf, -1.0, -0.0, 0.0, -1e-300, 5e-324])
        table_file = rng.choice(["", " ", "\t\u3000\n", "x.csv", " a ", "\x85", "\u200b"])
        _, error = _python_error(python_settings, values, table_file)
        status = lib.fdsc_reference_settings_validate(
            ctypes.byref(c_settings(values)), table_file.encode(), message, MESSAGE_SIZE
        )
        assert (status, message.value.decode() if status else None) == (int(error is not None), error), values
        failures += error is not None
    assert failures > 1000


# ------------------------------------------------------------------------------------------ profiles


def compare_pose(lib: ctypes.CDLL, values: dict, t: float, ctable=None, table=None) -> bool:
    """Pose at t from both cores; True when both succeeded (and agree)."""
    pose = (d * 8)()
    message = _message()
    settings = python_settings(values, "x.csv" if values["profile"] == 2 else "")
    expected, error = _python_error(reference_pose, settings, t, table)
    status = lib.fdsc_reference_pose(
        ctypes.byref(c_settings(values)),
        ctable.pointer if ctable is not None else None,
        t,
        pose,
        message,
        MESSAGE_SIZE,
    )
    if error is None:
        assert status == 0, message.value
        assert _bytes(pose) == _bytes(expected), (values, t)
        return True
    assert status == 1 and message.value.decode() == error, (values, t)
    return False


@pytest.mark.parametrize("profile", [0, 1])
def test_profiles_bit_identical(lib: ctypes.CDLL, profile: int) -> None:
    rng = random.Random(24 + profile)
    good = 0
    for _ in range(300):
        values = random_settings(rng, profile)
        period, transition = values["step_period"], values["step_transition"]
        times = [rng.uniform(-5.0, 40.0) for _ in range(10)] + [0.0, -0.0, 1e-9, values["ramp_time"]]
        for k in (1, 2, 3, 4, 5, 7, 1000):  # step timing edges: exactly at a step, at the end of its blend
            times += [k * period, k * period + transition, math.nextafter(k * period, 0.0)]
            times += [math.nextafter(k * period + transition, math.inf)]
        good += sum(compare_pose(lib, values, t) for t in times)
    assert good > 5000


def test_profile_failures_mirror_python(lib: ctypes.CDLL) -> None:
    sinusoids = random_settings(random.Random(1), 0)
    steps = random_settings(random.Random(2), 1)
    for t in (math.nan, math.inf, -math.inf):
        assert not compare_pose(lib, sinusoids, t)
    huge = dict(sinusoids, alpha_frequency=1e308)
    assert not compare_pose(lib, huge, 1e10)  # sin(inf): math domain error
    assert compare_pose(lib, huge, 0.0)  # sin(0 * inf = nan) is nan, not an error
    tiny = dict(steps, step_period=1e-300, step_transition=1e-300)
    assert not compare_pose(lib, tiny, 1e300)  # floor(inf): cannot convert float infinity to integer
    assert compare_pose(lib, tiny, 1e-290)
    assert compare_pose(lib, dict(steps, step_period=1.0, step_transition=1.0), 2.0**60 + 3.0 * 2.0**8)


# ------------------------------------------------------------------------------------------ tables


def number_text(rng: random.Random, value: float) -> str:
    """value written in one of the forms the grammar accepts."""
    form = rng.randrange(6)
    if form == 0:
        return repr(value)
    if form == 1:
        return f"{value:.3e}".replace("e", rng.choice("eE"))
    if form == 2:
        text = f"{value:.6f}"
        return text.rstrip("0") if rng.random() < 0.5 else text
    if form == 3:
        return ("+" if value >= 0 else "") + f"{value:.17g}"
    if form == 4:
        return f"{value:.0f}." if abs(value) < 1e6 else repr(value)
    text = f"{abs(value):.5f}".lstrip("0")
    return ("-" if value < 0 else rng.choice(["", "+"])) + (text if text.startswith(".") else "0" + text)


def random_csv(rng: random.Random, rows: int) -> bytes:
    lines = [rng.choice([HEADER, "time, pz ,alpha,\tbeta,gamma", " time,pz,alpha,beta,gamma \r"])]
    t = rng.uniform(-5.0, 5.0)
    for _ in range(rows):
        t += rng.choice([rng.uniform(1e-3, 2.0), 1e-9, rng.uniform(0.0, 10.0) + 1e-6])
        cells = [rng.choice([repr(t), f"{t:+.17g}", f"{t:.16E}"])]  # exact: the times must increase
        cells += [number_text(rng, rng.uniform(-0.2, 0.2) * rng.choice([1.0, 1e-5, 10.0])) for _ in range(4)]
        lines.append(",".join(rng.choice(["", " ", "\t"]) + c + rng.choice(["", " "]) for c in cells))
        if rng.random() < 0.05:
            lines.append(rng.choice(["", " ", "\t \r"]))
    end = rng.choice(["\n", "\r\n"])
    text = end.join(lines) + rng.choice([end, ""])
    return (b"\xef\xbb\xbf" if rng.random() < 0.2 else b"") + text.encode()


def test_spline_tables_from_random_csvs(lib: ctypes.CDLL) -> None:
    rng = random.Random(25)
    parsed = 0
    for case in range(300):
        data = random_csv(rng, rng.choice([2, 3, 4, rng.randrange(5, 60)]))
        table, error = python_parse("random.csv", data)
        ctable, message = c_parse(lib, "random.csv", data)
        assert message == error
        if table is None:
            continue
        parsed += 1
        assert_same_table(ctable, table)
        values = dict(random_settings(rng, 0), profile=2)
        times = list(table.times) + [table.times[0] - 1.0, table.times[-1] + 1.0, 0.0]
        times += [rng.uniform(table.times[0], table.times[-1]) for _ in range(30)]
        times += [math.nextafter(t, math.inf) for t in table.times] + [
            math.nextafter(t, -math.inf) for t in table.times
        ]
        for t in times:
            assert compare_pose(lib, values, t, ctable, table)
        ctable.close()
    assert parsed > 250


MALFORMED = test_reference.test_malformed_table_names_file_and_line.pytestmark[0].args[1]
EXTRA_MALFORMED = [
    "",
    "\n",
    "\r\n",
    "\xef\xbb\xbf",
    HEADER,
    HEADER + "\n0,0,0,0,0",
    HEADER + "\n0,0,0,0,0\n1,0,0,0,0,\n",
    HEADER + "\n0,0,0,0,0\n1,+-1,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,.,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,1e+,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,1e-400,-1e-400,5e-324,1e308\n",
    HEADER + "\n0,0,0,0,0\n1,-NaN,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,+inFinity,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,infinit,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,-,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,0\x00,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,0\v,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1e999,0,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n-0,0,0,0,0\n",
    HEADER + "\n0,0,0,0,0\n1,1,1,1,1\r\r\n",
    HEADER + "\n" + "0,0,0,0," + "0" * 1020 + "\r\n1,0,0,0,0\n",
    HEADER + "\n" + "0,0,0,0," + "0" * 1016 + "\n1,0,0,0,0\n",
    HEADER + "\n" + "0,0,0,0," + "0" * 1017 + "\n1,0,0,0,0\n",
    "TIME,pz,alpha,beta,gamma\n0,0,0,0,0\n1,0,0,0,0\n",
    "time,pz,alpha,beta,gamma,\n0,0,0,0,0\n1,0,0,0,0\n",
    "\ufefftime,pz,alpha,beta,gamma\n0,0,0,0,0\n1,0,0,0,0\n",
]


@pytest.mark.parametrize("text", [case[0] for case in MALFORMED] + EXTRA_MALFORMED)
@pytest.mark.parametrize(
    "path", ["bad table.csv", "it's.csv", 'say "x".csv', "données/ü.csv", "tab\there\u200b"]
)
def test_malformed_tables_give_the_python_message(lib: ctypes.CDLL, text: str, path: str) -> None:
    data = text.encode("utf-8")
    table, error = python_parse(path, data)
    ctable, message = c_parse(lib, path, data)
    assert message == error
    if table is not None:
        assert_same_table(ctable, table)
        ctable.close()


def test_random_garbage_gives_the_python_message(lib: ctypes.CDLL) -> None:
    """Lines mutated byte by byte: every outcome (table or message) is the Python one."""
    rng = random.Random(26)
    alphabet = b"0123456789+-.eE, \t\r\nnaifINFty\x00\xe9\xff"
    outcomes: dict[str, int] = {}
    for _ in range(3000):
        data = bytearray(random_csv(rng, rng.randrange(1, 6)))
        for _ in range(rng.randrange(1, 4)):
            position = rng.randrange(len(data) + 1)
            choice = rng.random()
            if choice < 0.4 and position < len(data):
                data[position] = rng.choice(alphabet)
            elif choice < 0.7:
                data[position:position] = bytes([rng.choice(alphabet)])
            elif position < len(data):
                del data[position]
        table, error = python_parse("fuzz.csv", bytes(data))
        ctable, message = c_parse(lib, "fuzz.csv", bytes(data))
        assert message == error, bytes(data)
        if table is not None:
            assert_same_table(ctable, table)
            ctable.close()
        key = "ok" if error is None else error.split(": ", 1)[1].split(" ")[0]
        outcomes[key] = outcomes.get(key, 0) + 1
    assert outcomes.get("ok", 0) > 100 and len(outcomes) > 6, outcomes


def test_row_limit(lib: ctypes.CDLL, monkeypatch: pytest.MonkeyPatch) -> None:
    data = (HEADER + "\n" + "".join(f"{i},0,0,0,0\n" for i in range(4))).encode()
    monkeypatch.setattr(reference, "MAX_TABLE_ROWS", 3)
    _, error = python_parse("rows.csv", data)
    assert c_parse(lib, "rows.csv", data, max_rows=3)[1] == error
    monkeypatch.undo()
    # the real limit, on the C side only (Python takes seconds to get there); the text from Python's builder
    rows = reference.MAX_TABLE_ROWS
    data = (HEADER + "\n").encode() + b"".join(b"%d,0,0,0,0\n" % i for i in range(rows + 1))
    expected = str(reference.REFERENCE_TABLE.line_error("rows.csv", rows + 2, f"more than {rows} data rows"))
    assert c_parse(lib, "rows.csv", data)[1] == expected
    ok, message = c_parse(lib, "rows.csv", data[: data.rindex(b"\n", 0, len(data) - 1) + 1])
    assert message is None and ok.pointer.contents.rows == rows
    ok.close()


# ------------------------------------------------------------------------------------------ files


def python_load(path: str):
    return _python_error(reference.load_table, path)


def test_files_like_python(lib: ctypes.CDLL, tmp_path: Path) -> None:
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)  # nobody writes to it: a plain open() would block forever
    good = tmp_path / "good.csv"
    good.write_text(test_reference.TABLE_TEXT)
    long_line = tmp_path / "long.csv"
    long_line.write_text(HEADER + "\n0,0,0,0," + "0" * 2000 + "\n")
    big = tmp_path / "big.csv"
    with big.open("wb") as handle:
        handle.truncate(reference.MAX_TABLE_BYTES + 1)  # sparse: no disk used
    limit = tmp_path / "limit.csv"
    with limit.open("wb") as handle:
        handle.truncate(reference.MAX_TABLE_BYTES)  # at the limit: read, then refused for its content
    (tmp_path / "directory.csv").mkdir()
    link = tmp_path / "link.csv"
    link.symlink_to(good)
    paths = [fifo, good, long_line, big, limit, tmp_path / "directory.csv", link, tmp_path / "nowhere.csv"]
    paths += ["/dev/null", "/dev/zero", str(tmp_path / "good.csv" / "x"), "", "/proc/self/status"]
    for path in map(str, paths):
        table, error = python_load(path)
        ctable, message = c_load(lib, path)
        assert message == error, path
        if table is not None:
            assert_same_table(ctable, table)
            ctable.close()
    assert "is not a regular file" in c_load(lib, str(fifo))[1]
    assert "more than the limit of" in c_load(lib, str(big))[1]


def test_read_bytes_returns_the_file(lib: ctypes.CDLL, tmp_path: Path) -> None:
    data = random.Random(27).randbytes(3 * (1 << 20) + 17)
    path = tmp_path / "bytes.bin"
    path.write_bytes(data)
    buffer = ctypes.c_void_p()
    size = ctypes.c_size_t()
    message = _message()
    assert (
        lib.fdsc_reference_read_table_bytes(
            str(path).encode(), len(data), ctypes.byref(buffer), ctypes.byref(size), message, MESSAGE_SIZE
        )
        == 0
    )
    assert ctypes.string_at(buffer, size.value) == data == reference.read_table_bytes(str(path))
    assert ctypes.string_at(buffer.value + size.value, 1) == b"\x00"
    lib.free(buffer)
    _, error = _python_error(reference.read_table_bytes, str(path), len(data) - 1)
    assert lib.fdsc_reference_read_table_bytes(
        str(path).encode(), len(data) - 1, ctypes.byref(buffer), ctypes.byref(size), message, MESSAGE_SIZE
    )
    assert message.value.decode() == error


def test_resolve_table_file_like_python(
    lib: ctypes.CDLL, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    resources = tmp_path / "resources"
    resources.mkdir()
    (resources / "profile.csv").write_text("x")
    (resources / "folder.csv").mkdir()
    (resources / "link.csv").symlink_to(resources / "profile.csv")
    (resources / "dangling.csv").symlink_to(resources / "missing.csv")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    names = [
        "profile.csv",
        "other.csv",
        "folder.csv",
        "link.csv",
        "dangling.csv",
        "./profile.csv",
        "",
        ".",
        "..",
    ]
    names += [
        "~",
        "~/",
        "~/x.csv",
        "~//x.csv",
        "~root/x.csv",
        "~root",
        "~nobody_here_fdsc/x.csv",
        "a/~/b",
        " ~/x",
    ]
    homes = [None, "/home/someone", "/home/someone/", "", "/", "relative/home"]
    out = ctypes.create_string_buffer(4096)
    checked = 0
    for home in homes:
        if home is None:
            monkeypatch.delenv("HOME", raising=False)
        else:
            monkeypatch.setenv("HOME", home)
        for folder in (str(resources), str(resources) + "/", "", None):
            for name in names:
                expected = reference.resolve_table_file(name, folder)
                status = lib.fdsc_reference_resolve_table_file(
                    name.encode(), None if folder is None else folder.encode(), out, 4096
                )
                assert status == 0 and out.value.decode() == expected, (home, folder, name)
                checked += 1
    assert checked > 400
    assert lib.fdsc_reference_resolve_table_file(b"profile.csv", str(resources).encode(), out, 5) == 1
    assert out.value == b""


# ------------------------------------------------------------------------------------------ stroke, slave


def random_geometry(rng: random.Random) -> dict:
    lib_defaults = {name: getattr(PlatformParameters(), name) for name in ROBOT_FIELDS}
    l_min = rng.uniform(0.1, 0.3)
    l_max = l_min + rng.uniform(0.3, 0.6)
    return dict(lib_defaults, a=rng.uniform(0.3, 0.8), l0=rng.uniform(l_min, l_max), l_min=l_min, l_max=l_max)


def test_legs_outside_stroke_like_python(lib: ctypes.CDLL) -> None:
    rng = random.Random(28)
    message = _message()
    outside = ctypes.c_int()
    seen = set()
    for _ in range(4000):
        geometry = random_geometry(rng)
        params = PlatformParameters(**geometry)
        pose = [rng.uniform(-0.4, 0.4), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)]
        if rng.random() < 0.05:
            pose[rng.randrange(3)] = rng.choice([math.nan, math.inf, -math.inf])
        if rng.random() < 0.05:  # exactly at a limit
            pose = [geometry[rng.choice(["l_min", "l_max"])] - geometry["l0"], 0.0, 0.0]
        expected, error = _python_error(legs_outside_stroke, params, pose)
        status = lib.fdsc_reference_legs_outside_stroke(
            ctypes.byref(c_robot(geometry)), (d * 3)(*pose), ctypes.byref(outside), message, MESSAGE_SIZE
        )
        if error is None:
            assert status == 0 and bool(outside.value) == expected
            seen.add(expected)
        else:
            assert status == 1 and message.value.decode() == error
    assert seen == {True, False}


class FakeSlave:
    """What MotionReference._publish touches, so that the slave's own code runs on the Python side."""

    def __init__(self, settings: ReferenceSettings, geometry: PlatformParameters, table) -> None:
        self.settings = settings
        self.geometry = geometry
        self.profile_table = table
        self.violations = 0
        self._outside = False
        self._output_vrs = list(range(8))
        self.published: list[float] = []
        self.logged: list[str] = []
        self.values: dict[str, int] = {}

    def publish(self, vrs, values) -> None:
        self.published = list(values)

    def log(self, message: str, status) -> None:
        self.logged.append(message)

    def set_value(self, name: str, value: int) -> None:
        self.values[name] = value


def test_sample_bookkeeping_like_the_slave(lib: ctypes.CDLL) -> None:
    rng = random.Random(29)
    message = _message()
    warning = _message()
    pose = (d * 8)()
    warnings = 0
    table_data = random_csv(rng, 20)
    table = parse_table("t.csv", table_data)
    ctable, _ = c_parse(lib, "t.csv", table_data)
    for _ in range(40):
        values = random_settings(rng, rng.choice([0, 1, 2]))
        for name in ("pz_amplitude", "alpha_amplitude", "beta_amplitude"):
            values[name] *= rng.choice([1.0, 3.0, 5.0])  # some runs leave the stroke now and then
        geometry = random_geometry(rng)
        slave = FakeSlave(python_settings(values, "t.csv"), PlatformParameters(**geometry), table)
        state = State()
        lib.fdsc_reference_state_reset(ctypes.byref(state))
        t = rng.uniform(-1.0, 1.0)
        for _ in range(200):
            t += rng.choice([1e-3, 0.05, 0.3])
            slave.logged.clear()
            _, error = _python_error(MotionReference._publish, slave, t)
            status = lib.fdsc_reference_sample(
                ctypes.byref(c_settings(values)),
                ctypes.byref(c_robot(geometry)),
                ctable.pointer,
                ctypes.byref(state),
                t,
                pose,
                warning,
                MESSAGE_SIZE,
                message,
                MESSAGE_SIZE,
            )
            assert (status, message.value.decode() if status else None) == (int(error is not None), error)
            assert _bytes(pose) == _bytes(slave.published)
            assert (state.violations, bool(state.outside)) == (slave.violations, slave._outside)
            assert warning.value.decode() == (slave.logged[0] if slave.logged else "")
            warnings += len(slave.logged)
    ctable.close()
    assert warnings > 20


# ------------------------------------------------------------------------------------------ sanitizers

DRIVER_SOURCE = r"""
/* Loads tables and samples poses as told on stdin; prints hex doubles and messages (ASan/UBSan run). */
#include <stdio.h>
#include <string.h>
#include "reference.h"

int main(void) {
    char command[16];
    char path[4096];
    char message[FDSC_REFERENCE_MESSAGE_SIZE];
    char warning[FDSC_REFERENCE_MESSAGE_SIZE];
    FdscReferenceSettings settings;
    FdscReferenceTable *table = NULL;
    FdscReferenceState state;
    FdscRobot geometry;
    double pose[8];
    int i;
    fdsc_robot_defaults(&geometry);
    fdsc_reference_state_reset(&state);
    while (scanf("%15s", command) == 1) {
        if (strcmp(command, "load") == 0) {
            if (scanf("%4095s", path) != 1) return 2;
            fdsc_reference_table_destroy(table);
            table = NULL;
            if (fdsc_reference_table_load(path, &table, message, sizeof message) != 0) {
                printf("1 %s\n", message);
            } else {
                printf("0 %lu\n", (unsigned long)table->rows);
            }
        } else if (strcmp(command, "settings") == 0) {
            if (scanf("%d", &settings.profile) != 1) return 2;
            for (i = 0; i < FDSC_REFERENCE_REAL_SETTINGS; i++) {
                if (scanf("%la", fdsc_reference_setting(&settings, i)) != 1) return 2;
            }
            fdsc_reference_state_reset(&state);
        } else if (strcmp(command, "sample") == 0) {
            double t;
            if (scanf("%la", &t) != 1) return 2;
            if (fdsc_reference_sample(&settings, &geometry, table, &state, t, pose, warning, sizeof warning,
                                      message, sizeof message) != 0) {
                printf("1 %s\n", message);
            } else {
                printf("0 %d", state.violations);
                for (i = 0; i < 8; i++) printf(" %a", pose[i]);
                printf("\n");
            }
        } else {
            return 3;
        }
    }
    fdsc_reference_table_destroy(table);
    return 0;
}
"""


def _same_numbers(got: str, want: str) -> bool:
    a, b = got.rstrip().split(" "), want.rstrip().split(" ")
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x == y:
            continue
        try:
            fx, fy = float.fromhex(x), float.fromhex(y)
        except ValueError:
            return False
        if struct.pack("<d", fx) != struct.pack("<d", fy):
            return False
    return True


def test_sanitizers_on_tables_and_profiles(tmp_path: Path) -> None:
    """The reader and the profiles under -fsanitize=address,undefined: 0 findings, the Python results."""
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER_SOURCE)
    executable = tmp_path / "driver"
    includes = [f"-I{ROOT / i}" for i in INCLUDES]
    sources = [str(ROOT / s) for s in SOURCES]
    command = ["gcc", *CFLAGS, *SANITIZE, *includes, "-o", str(executable), str(driver), *sources, "-lm"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    rng = random.Random(30)
    geometry = PlatformParameters()
    commands: list[str] = []
    expected: list[str] = []
    samples = 0
    for case in range(150):
        data = bytearray(random_csv(rng, rng.randrange(2, 40)))
        if case % 2:
            for _ in range(rng.randrange(1, 3)):
                data[rng.randrange(len(data))] = rng.choice(b"0123456789+-.e, \n\xe9")
        path = tmp_path / f"table{case}.csv"
        path.write_bytes(bytes(data))
        commands.append(f"load {path}")
        table, error = python_load(str(path))
        expected.append(f"1 {error}" if error else f"0 {len(table.times)}")
        values = random_settings(rng, 2 if table is not None and rng.random() < 0.5 else rng.choice([0, 1]))
        values["pz_amplitude"] *= rng.choice([1.0, 4.0])
        commands.append(
            f"settings {values['profile']} " + " ".join(float.hex(values[n]) for n in SETTING_FIELDS)
        )
        slave = FakeSlave(python_settings(values, "x.csv"), geometry, table)
        for _ in range(30):
            t = rng.choice([rng.uniform(-2.0, 30.0), float(rng.randrange(0, 20)), math.nan])
            commands.append(f"sample {float.hex(t)}")
            _, error = _python_error(MotionReference._publish, slave, t)
            if error:
                expected.append(f"1 {error}")
            else:
                samples += 1
                expected.append(f"0 {slave.violations} " + " ".join(float.hex(v) for v in slave.published))
    result = subprocess.run(
        [str(executable)], input="\n".join(commands) + "\n", capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    assert len(lines) == len(expected)
    for got, want in zip(lines, expected):
        assert _same_numbers(got, want), (got, want)
    assert samples > 2000


LOCALE_SCRIPT = r"""
import ctypes, sys
libc = ctypes.CDLL(None)
libc.setlocale.restype = ctypes.c_char_p
libc.setlocale.argtypes = (ctypes.c_int, ctypes.c_char_p)
libc.strtod.restype = ctypes.c_double
libc.strtod.argtypes = (ctypes.c_char_p, ctypes.c_void_p)
LC_ALL = 6
assert libc.setlocale(LC_ALL, b"de_DE.UTF-8") is not None, "locale not set"
assert libc.strtod(b"1.5", None) == 1.0  # the C library now reads a decimal comma
lib = ctypes.CDLL(sys.argv[1])
lib.fdsc_reference_table_parse.argtypes = (
    ctypes.c_char_p, ctypes.c_char_p, ctypes.c_size_t, ctypes.c_size_t, ctypes.POINTER(ctypes.c_void_p),
    ctypes.c_char_p, ctypes.c_size_t,
)
table = ctypes.c_void_p()
message = ctypes.create_string_buffer(512)
good = b"time,pz,alpha,beta,gamma\n0,0,0,0,0\n1.5,0.25,0,0,0\n"
assert lib.fdsc_reference_table_parse(b"t.csv", good, len(good), 10, ctypes.byref(table), message, 512) == 0
times = ctypes.cast(ctypes.cast(table, ctypes.POINTER(ctypes.c_void_p))[1], ctypes.POINTER(ctypes.c_double))
print(times[0], times[1])
bad = b"time,pz,alpha,beta,gamma\n2.5,0,0,0,0\n1.5,0,0,0,0\n"
assert lib.fdsc_reference_table_parse(b"t.csv", bad, len(bad), 10, ctypes.byref(table), message, 512) == 1
print(message.value.decode())
"""


def test_numbers_ignore_the_host_locale(lib: ctypes.CDLL, tmp_path: Path) -> None:
    """A host with a decimal-comma locale (setlocale(LC_ALL, "")) still reads and writes "1.5"."""
    locales = tmp_path / "locales"
    locales.mkdir()
    made = subprocess.run(
        ["localedef", "-i", "de_DE", "-f", "UTF-8", str(locales / "de_DE.UTF-8")],
        capture_output=True,
        text=True,
    )
    if made.returncode != 0 or not (locales / "de_DE.UTF-8").exists():
        pytest.skip(f"cannot build a de_DE locale here: {made.stderr.strip()[:200]}")
    library = compile_shared(SOURCES, "nref_locale", INCLUDES)
    script = tmp_path / "locale_check.py"
    script.write_text(LOCALE_SCRIPT)
    result = subprocess.run(
        [sys.executable, str(script), str(library)],
        capture_output=True,
        text=True,
        env={**os.environ, "LOCPATH": str(locales)},
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        "0.0 1.5",
        "reference table 't.csv', line 3: time 1.5 s does not increase (previous 2.5 s)",
    ]
