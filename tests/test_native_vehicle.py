"""The vehicle's C core (vehicle_fmu/native) against vehicle_fmu's Python core, bit for bit.

Settings checks with every invalid value, the tyre, axle forces, derivative and head signals on random states,
the ISO 3888-1 course, path follower, braking and sine steer, the run-ahead simulation of every manoeuvre
(every output and preview value at every communication point, random step sizes and parameter sets, state
copies mid-run, refused steps), the vehicle table reader on the malformed cases of the Python tests and on
random garbage (same message text), files and file names; and a C driver under ASan and UBSan. Floats are
compared as packed bytes.
"""

from __future__ import annotations

import ctypes
import math
import os
import random
import struct
import subprocess
from dataclasses import astuple, fields, replace
from pathlib import Path

import pytest
from native_helpers import CFLAGS, ROOT, SANITIZE, compile_shared, load

from vehicle_fmu import manoeuvres as mv
from vehicle_fmu import single_track as st
from vehicle_fmu import table as vt
from vehicle_fmu.core import (
    MIN_INTERNAL_STEP,
    PREVIEW_HORIZON,
    PREVIEW_POINTS,
    SAMPLE_NAMES,
    IntegrationSettings,
    VehicleManoeuvreCore,
)
from vehicle_fmu.parameters import DriverSettings, ManoeuvreSettings, VehicleParameters

SOURCES = [
    "vehicle_fmu/native/vehicle_parameters.c",
    "vehicle_fmu/native/single_track.c",
    "vehicle_fmu/native/manoeuvres.c",
    "vehicle_fmu/native/signal_table.c",
    "vehicle_fmu/native/vehicle_core.c",
    "fmu_support/native/common/csv_table.c",
    "fmu_support/native/common/fdsc_message.c",
    "fmu_support/native/fdsc_repr.c",
]
INCLUDES = ["vehicle_fmu/native", "fmu_support/native/common", "fmu_support/native"]
MESSAGE_SIZE = 8192
HEADER = ",".join(vt.TABLE_HEADER)

d = ctypes.c_double
c_double_p = ctypes.POINTER(ctypes.c_double)
VEHICLE_FIELDS = [f.name for f in fields(VehicleParameters)]
DRIVER_FIELDS = [f.name for f in fields(DriverSettings)]
MANOEUVRE_REALS = [f.name for f in fields(ManoeuvreSettings) if f.type == "float"]


class Vehicle(ctypes.Structure):
    _fields_ = [(name, d) for name in VEHICLE_FIELDS]


class Driver(ctypes.Structure):
    _fields_ = [(name, d) for name in DRIVER_FIELDS]


class Manoeuvre(ctypes.Structure):
    _fields_ = (
        [("manoeuvre", ctypes.c_int)]
        + [(name, d) for name in MANOEUVRE_REALS]
        + [("sine_periods", ctypes.c_int)]
    )


class PyError(ctypes.Structure):
    _fields_ = [("text", ctypes.c_char_p)]


class Forces(ctypes.Structure):
    _fields_ = [(name, d) for name in ("F_yf", "F_yr", "a_x", "a_y", "alpha_f", "alpha_r")]


class Course(ctypes.Structure):
    _fields_ = [
        (name, d) for name in ("x_start", "width_1", "width_3", "width_5", "centre_3", "centre_5")
    ] + [
        ("bounds", d * 7),
        ("lanes", (d * 4) * 4),
    ]


class Table(ctypes.Structure):
    _fields_ = [("rows", ctypes.c_size_t), ("times", c_double_p), ("columns", c_double_p * 6)]


LAYOUT_SOURCE = r"""
#include <stddef.h>
#include "vehicle_core.h"
static const size_t LAYOUT[] = {sizeof(FdscVehicleParameters), sizeof(FdscDriverSettings),
    sizeof(FdscManoeuvreSettings), offsetof(FdscManoeuvreSettings, sine_periods), sizeof(FdscAxleForces),
    sizeof(FdscLaneChangeCourse), offsetof(FdscLaneChangeCourse, lanes), sizeof(FdscSignalTable),
    sizeof(FdscVehicleModel), sizeof(FdscVehicleState), FDSC_VEHICLE_PREVIEW_POINTS, FDSC_VEHICLE_SAMPLE_SIZE,
    FDSC_VEHICLE_BUFFER};
size_t fdsc_test_layout(int i) { return i < (int)(sizeof LAYOUT / sizeof LAYOUT[0]) ? LAYOUT[i] : 0; }
"""
CTYPES_LAYOUT = [
    ctypes.sizeof(Vehicle),
    ctypes.sizeof(Driver),
    ctypes.sizeof(Manoeuvre),
    Manoeuvre.sine_periods.offset,
    ctypes.sizeof(Forces),
    ctypes.sizeof(Course),
    Course.lanes.offset,
    ctypes.sizeof(Table),
]
LAYOUT_MODEL, LAYOUT_STATE, LAYOUT_PREVIEW_POINTS, LAYOUT_SAMPLE_SIZE, LAYOUT_BUFFER = 8, 9, 10, 11, 12


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("nvehicle")
    layout = out / "layout.c"
    layout.write_text(LAYOUT_SOURCE)
    library = load(compile_shared([*SOURCES, layout], "nvehicle", INCLUDES))
    s, sz, p, vp = ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER, ctypes.c_void_p
    err = p(PyError)
    table_pp = p(p(Table))
    signatures = {
        "fdsc_vehicle_parameters_defaults": (None, (p(Vehicle),)),
        "fdsc_driver_settings_defaults": (None, (p(Driver),)),
        "fdsc_manoeuvre_settings_defaults": (None, (p(Manoeuvre),)),
        "fdsc_integration_default_step": (d, ()),
        "fdsc_vehicle_parameters_validate": (ctypes.c_int, (p(Vehicle), s, sz)),
        "fdsc_driver_settings_validate": (ctypes.c_int, (p(Driver), s, sz)),
        "fdsc_manoeuvre_settings_validate": (ctypes.c_int, (p(Manoeuvre), s, s, sz)),
        "fdsc_integration_validate": (ctypes.c_int, (d, s, sz)),
        "fdsc_fiala_force": (d, (err, d, d, d)),
        "fdsc_axle_forces": (None, (err, p(Vehicle), c_double_p, d, p(Forces))),
        "fdsc_vehicle_derivative": (None, (err, p(Vehicle), c_double_p, d, d, d, c_double_p)),
        "fdsc_head_signals": (None, (err, p(Vehicle), c_double_p, c_double_p, d, d, c_double_p)),
        "fdsc_understeer_gradient": (d, (err, p(Vehicle))),
        "fdsc_lane_change_course": (None, (d, d, d, p(Course))),
        "fdsc_lane_change_path": (None, (p(Course), d, d, c_double_p)),
        "fdsc_path_point": (None, (err, p(Course), c_double_p, d, c_double_p)),
        "fdsc_centre_line": (d, (err, p(Course), d)),
        "fdsc_body_corners": (None, (err, p(Vehicle), d, d, d, c_double_p)),
        "fdsc_outside_lanes": (ctypes.c_int, (p(Course), c_double_p)),
        "fdsc_smoothstep": (d, (d,)),
        "fdsc_braking_demand": (ctypes.c_int, (err, p(Manoeuvre), d, c_double_p)),
        "fdsc_sine_steer": (d, (err, p(Manoeuvre), d)),
        "fdsc_manoeuvre_end_time": (d, (err, p(Manoeuvre), d)),
        "fdsc_path_steering": (d, (err, p(Vehicle), p(Driver), c_double_p, d, c_double_p, c_double_p)),
        "fdsc_signal_table_parse": (ctypes.c_int, (s, ctypes.c_char_p, sz, sz, table_pp, s, sz)),
        "fdsc_signal_table_load": (ctypes.c_int, (s, table_pp, s, sz)),
        "fdsc_signal_table_resolve_file": (ctypes.c_int, (s, s, s, sz)),
        "fdsc_signal_table_destroy": (None, (p(Table),)),
        "fdsc_signal_table_signals": (None, (p(Table), d, c_double_p)),
        "fdsc_vehicle_model_init": (
            ctypes.c_int,
            (vp, p(Vehicle), p(Driver), p(Manoeuvre), d, p(Table), s, sz),
        ),
        "fdsc_vehicle_reset": (ctypes.c_int, (vp, p(Table), vp, s, sz)),
        "fdsc_vehicle_advance": (ctypes.c_int, (vp, p(Table), vp, d, s, sz)),
        "fdsc_vehicle_signals": (ctypes.c_int, (vp, p(Table), vp, c_double_p, s, sz)),
        "fdsc_vehicle_preview": (ctypes.c_int, (vp, p(Table), vp, c_double_p, s, sz)),
        "fdsc_test_layout": (ctypes.c_size_t, (ctypes.c_int,)),
    }
    for name, (restype, argtypes) in signatures.items():
        function = getattr(library, name)
        function.restype = restype
        function.argtypes = argtypes
    return library


def _bytes(values) -> bytes:
    """Packed doubles; every NaN packed as the same NaN (IEEE leaves the sign and payload of a NaN result
    unspecified, and the compiler may swap the operands of a commutative operation)."""
    values = [math.nan if v != v else float(v) for v in values]
    return struct.pack(f"<{len(values)}d", *values)


def _message() -> ctypes.Array:
    return ctypes.create_string_buffer(MESSAGE_SIZE)


def _python(function, *args) -> tuple[object, str | None]:
    try:
        return function(*args), None
    except (ValueError, ArithmeticError, TypeError) as exc:
        return None, str(exc)


def _c_error(error: PyError) -> str | None:
    return None if error.text is None else error.text.decode()


def c_vehicle(p: VehicleParameters | dict) -> Vehicle:
    values = p if isinstance(p, dict) else {n: getattr(p, n) for n in VEHICLE_FIELDS}
    return Vehicle(*(values[n] for n in VEHICLE_FIELDS))


def c_driver(p: DriverSettings | dict) -> Driver:
    values = p if isinstance(p, dict) else {n: getattr(p, n) for n in DRIVER_FIELDS}
    return Driver(*(values[n] for n in DRIVER_FIELDS))


def c_manoeuvre(p: ManoeuvreSettings | dict) -> Manoeuvre:
    values = p if isinstance(p, dict) else {f.name: getattr(p, f.name) for f in fields(ManoeuvreSettings)}
    return Manoeuvre(values["manoeuvre"], *(values[n] for n in MANOEUVRE_REALS), values["sine_periods"])


def test_struct_layout_and_sizes_match(lib: ctypes.CDLL) -> None:
    assert [lib.fdsc_test_layout(i) for i in range(len(CTYPES_LAYOUT))] == CTYPES_LAYOUT
    assert lib.fdsc_test_layout(LAYOUT_PREVIEW_POINTS) == PREVIEW_POINTS
    assert lib.fdsc_test_layout(LAYOUT_SAMPLE_SIZE) == len(SAMPLE_NAMES)
    # the ring holds the window the finest internal step needs (floor(horizon / h) + 5 samples)
    assert lib.fdsc_test_layout(LAYOUT_BUFFER) >= math.floor(PREVIEW_HORIZON / MIN_INTERNAL_STEP) + 5


def test_defaults_are_the_python_defaults(lib: ctypes.CDLL) -> None:
    vehicle, driver, manoeuvre = Vehicle(), Driver(), Manoeuvre()
    lib.fdsc_vehicle_parameters_defaults(ctypes.byref(vehicle))
    lib.fdsc_driver_settings_defaults(ctypes.byref(driver))
    lib.fdsc_manoeuvre_settings_defaults(ctypes.byref(manoeuvre))
    assert _bytes(getattr(vehicle, n) for n in VEHICLE_FIELDS) == _bytes(astuple(VehicleParameters()))
    assert _bytes(getattr(driver, n) for n in DRIVER_FIELDS) == _bytes(astuple(DriverSettings()))
    python = ManoeuvreSettings()
    assert (manoeuvre.manoeuvre, manoeuvre.sine_periods) == (python.manoeuvre, python.sine_periods)
    assert _bytes(getattr(manoeuvre, n) for n in MANOEUVRE_REALS) == _bytes(
        getattr(python, n) for n in MANOEUVRE_REALS
    )
    assert lib.fdsc_integration_default_step() == IntegrationSettings().internal_step


# ------------------------------------------------------------------------------------------ settings

BAD_REALS = [math.nan, math.inf, -math.inf, -1.0, -0.0, 0.0, -1e-300, 5e-324, 5.0, 5.000001, 1.0000001, 70.5]


def random_vehicle(rng: random.Random) -> dict:
    p = VehicleParameters()
    values = {n: getattr(p, n) * rng.uniform(0.7, 1.3) for n in VEHICLE_FIELDS}
    for name in ("head_x", "head_y", "head_z"):
        values[name] = rng.uniform(-1.0, 1.0)
    values["roll_damping"] = rng.uniform(0.2, 1.2)
    values["pitch_damping"] = rng.uniform(0.2, 1.2)
    return values


def random_driver(rng: random.Random) -> dict:
    p = DriverSettings()
    values = {n: getattr(p, n) * rng.uniform(0.5, 1.5) for n in DRIVER_FIELDS}
    values["lane_margin"] = rng.uniform(0.0, 0.3)
    return values


def random_manoeuvre(rng: random.Random, manoeuvre: int | None = None) -> dict:
    values = {
        "manoeuvre": rng.choice([0, 1, 2]) if manoeuvre is None else manoeuvre,
        "speed": rng.uniform(5.0, 30.0),
        "start_time": rng.choice([0.0, 0.5, rng.uniform(0.0, 3.0)]),
        "lane_offset": rng.uniform(2.5, 4.0),
        "brake_deceleration": rng.uniform(2.0, 9.0),
        "brake_ramp_time": rng.uniform(0.1, 0.8),
        "sine_amplitude": rng.uniform(0.0, 0.06),
        "sine_frequency": rng.uniform(0.2, 2.0),
        "sine_periods": rng.randrange(1, 4),
        "table_file": "",
    }
    return values


def test_settings_checks_give_the_python_messages(lib: ctypes.CDLL) -> None:
    """Every field with every kind of bad value, and random mixtures: the same verdict and message."""
    rng = random.Random(41)
    message = _message()
    refused = 0
    checked = 0
    cases: list[tuple[str, dict]] = []
    for name in VEHICLE_FIELDS:
        for bad in BAD_REALS:
            cases.append(("vehicle", dict(random_vehicle(rng), **{name: bad})))
    for name in DRIVER_FIELDS:
        for bad in BAD_REALS:
            cases.append(("driver", dict(random_driver(rng), **{name: bad})))
    for name in MANOEUVRE_REALS:
        for bad in BAD_REALS + [0.51, 0.5, 70.0]:
            for manoeuvre in (0, 1, 3):
                cases.append(("manoeuvre", dict(random_manoeuvre(rng, manoeuvre), **{name: bad})))
    for manoeuvre in (-1, 4, 7, 2**31 - 1, -(2**31)):
        cases.append(("manoeuvre", dict(random_manoeuvre(rng), manoeuvre=manoeuvre)))
    for periods in (0, 1, 1000, 1001, -5):
        cases.append(("manoeuvre", dict(random_manoeuvre(rng), sine_periods=periods)))
    for table_file in ("", " ", "\t\u3000\n", "x.csv", "\x85", "\u200b"):
        cases.append(("manoeuvre", dict(random_manoeuvre(rng, 3), table_file=table_file)))
    for _ in range(2000):
        kind = rng.choice(["vehicle", "driver", "manoeuvre"])
        values = {"vehicle": random_vehicle, "driver": random_driver, "manoeuvre": random_manoeuvre}[kind](
            rng
        )
        for _ in range(rng.randrange(0, 3)):
            name = rng.choice([n for n in values if n not in ("manoeuvre", "sine_periods", "table_file")])
            values[name] = rng.choice(BAD_REALS + [values[name] * 10.0])
        if kind == "manoeuvre" and rng.random() < 0.3 and values["brake_deceleration"] > 0.0:
            values["manoeuvre"] = 1  # a ramp about as long as the stop: both sides of the check
            values["brake_ramp_time"] = values["speed"] / values["brake_deceleration"] * rng.uniform(0.9, 1.1)
        cases.append((kind, values))
    for kind, values in cases:
        if kind == "vehicle":
            _, error = _python(lambda v: VehicleParameters(**v), values)
            status = lib.fdsc_vehicle_parameters_validate(
                ctypes.byref(c_vehicle(values)), message, MESSAGE_SIZE
            )
        elif kind == "driver":
            _, error = _python(lambda v: DriverSettings(**v), values)
            status = lib.fdsc_driver_settings_validate(ctypes.byref(c_driver(values)), message, MESSAGE_SIZE)
        else:
            _, error = _python(lambda v: ManoeuvreSettings(**v), values)
            status = lib.fdsc_manoeuvre_settings_validate(
                ctypes.byref(c_manoeuvre(values)), values["table_file"].encode(), message, MESSAGE_SIZE
            )
        assert (status, message.value.decode() if status else None) == (int(error is not None), error), values
        refused += error is not None
        checked += 1
    steps = [5e-4, 0.01, 1e-3, 4.9999e-4, 0.0100001, 1e-5, 0.0, -1e-3, math.nan, math.inf, -math.inf]
    steps += [rng.uniform(0.0, 0.02) for _ in range(200)]
    for h in steps:
        _, error = _python(IntegrationSettings, h)
        status = lib.fdsc_integration_validate(h, message, MESSAGE_SIZE)
        assert (status, message.value.decode() if status else None) == (int(error is not None), error), h
        refused += error is not None
        checked += 1
    assert checked > 2500 and refused > 1200


# ------------------------------------------------------------------------------------------ single track


def random_state(rng: random.Random) -> list[float]:
    y = [
        rng.uniform(-50.0, 300.0),
        rng.uniform(-5.0, 5.0),
        rng.uniform(-0.5, 0.5),
        rng.choice([rng.uniform(-1.0, 40.0), 0.0, -0.0, 0.3]),
        rng.choice([rng.uniform(-3.0, 3.0), 0.0]),
        rng.choice([rng.uniform(-1.0, 1.0), 0.0]),
        rng.uniform(-0.3, 0.3),
        rng.uniform(-0.1, 0.1),
        rng.uniform(-0.5, 0.5),
        rng.uniform(-0.05, 0.05),
        rng.uniform(-0.5, 0.5),
    ]
    if rng.random() < 0.05:
        y[rng.randrange(11)] = rng.choice([math.inf, -math.inf, math.nan, 1e200, -1e200])
    return y


def test_fiala_force_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(42)
    errors = 0
    for _ in range(5000):
        slip = rng.choice([rng.uniform(-1.6, 1.6), rng.uniform(-0.02, 0.02), 0.0, math.pi / 2])
        if rng.random() < 0.03:
            slip = rng.choice([math.inf, -math.inf, math.nan])
        stiffness = rng.choice([rng.uniform(1e3, 2e5), 5e-324, 1e300])
        limit = rng.choice([rng.uniform(-100.0, 1e4), 0.0, 1e-200, 1e-170, 1e300])
        expected, error = _python(st.fiala_force, slip, stiffness, limit)
        e = PyError()
        got = lib.fdsc_fiala_force(ctypes.byref(e), slip, stiffness, limit)
        assert _c_error(e) == error, (slip, stiffness, limit)
        if error is None:
            assert _bytes([got]) == _bytes([expected]), (slip, stiffness, limit)
        errors += error is not None
    assert errors > 20  # zero slip with a tiny limit: 27 limit^2 underflows, as Python raises


def test_axle_forces_derivative_and_head_signals_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(43)
    errors = 0
    for case in range(3000):
        values = (
            random_vehicle(rng) if case % 5 else {n: getattr(VehicleParameters(), n) for n in VEHICLE_FIELDS}
        )
        if rng.random() < 0.03:
            values["mu"] = 1e-300
        p = VehicleParameters(**values)
        cp = c_vehicle(values)
        y = random_state(rng)
        demand = rng.choice([rng.uniform(-9.0, 3.0), 0.0])
        command = rng.uniform(-0.5, 0.5)
        lag = rng.choice([0.1, rng.uniform(0.01, 0.5)])
        expected, error = _python(st.axle_forces, p, y, demand)
        e = PyError()
        forces = Forces()
        lib.fdsc_axle_forces(ctypes.byref(e), ctypes.byref(cp), (d * 11)(*y), demand, ctypes.byref(forces))
        assert _c_error(e) == error, (values, y, demand)
        if error is None:
            assert _bytes(
                getattr(forces, n) for n in ("F_yf", "F_yr", "a_x", "a_y", "alpha_f", "alpha_r")
            ) == _bytes(astuple(expected))
        errors += error is not None
        expected, error = _python(st.derivative, p, y, command, demand, lag)
        e = PyError()
        dy = (d * 11)()
        lib.fdsc_vehicle_derivative(ctypes.byref(e), ctypes.byref(cp), (d * 11)(*y), command, demand, lag, dy)
        assert _c_error(e) == error
        if error is None:
            assert _bytes(dy) == _bytes(expected), (values, y)
            a_x, a_y = rng.uniform(-9.0, 9.0), rng.uniform(-9.0, 9.0)
            head, herror = _python(st.head_signals, p, y, expected, a_x, a_y)
            e = PyError()
            out = (d * 6)()
            lib.fdsc_head_signals(ctypes.byref(e), ctypes.byref(cp), (d * 11)(*y), dy, a_x, a_y, out)
            assert _c_error(e) == herror
            if herror is None:
                assert _bytes(out) == _bytes(head)
        e = PyError()
        assert _bytes([lib.fdsc_understeer_gradient(ctypes.byref(e), ctypes.byref(cp))]) == _bytes(
            [st.understeer_gradient(p)]
        )
    assert errors > 10


# ------------------------------------------------------------------------------------------ manoeuvres


def c_course(lib: ctypes.CDLL, width: float, x_start: float, offset: float) -> Course:
    course = Course()
    lib.fdsc_lane_change_course(width, x_start, offset, ctypes.byref(course))
    return course


def test_course_path_and_cones_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(44)
    outside_seen = set()
    for _ in range(400):
        width = rng.uniform(1.2, 2.2)
        x_start = rng.choice([rng.uniform(0.0, 200.0), 0.0, 1e300])
        offset = rng.uniform(0.0, 5.0)
        margin = rng.uniform(0.0, 1.0)
        course = mv.lane_change_course(width, x_start, offset)
        cc = c_course(lib, width, x_start, offset)
        assert _bytes(
            getattr(cc, n) for n in ("x_start", "width_1", "width_3", "width_5", "centre_3", "centre_5")
        ) == _bytes(astuple(course))
        assert _bytes(cc.bounds) == _bytes(course.section_bounds())
        assert _bytes(v for lane in cc.lanes for v in lane) == _bytes(
            v for lane in course.lanes() for v in lane
        )
        targets = mv.lane_change_path(course, width, margin)
        ct = (d * 3)()
        lib.fdsc_lane_change_path(ctypes.byref(cc), width, margin, ct)
        assert _bytes(ct) == _bytes(targets)
        bounds = course.section_bounds()
        xs = [rng.uniform(x_start - 60.0, x_start + 150.0) for _ in range(20)] + list(bounds)
        xs += [bounds[0] - 20.0, bounds[0] - 40.0, math.inf, -math.inf, math.nan, 1e308]
        for x in xs:
            expected, error = _python(mv.path_point, course, targets, x)
            e = PyError()
            out = (d * 3)()
            lib.fdsc_path_point(ctypes.byref(e), ctypes.byref(cc), ct, x, out)
            assert _c_error(e) == error, x
            if error is None:
                assert _bytes(out) == _bytes(expected), x
            expected, error = _python(mv.centre_line, course, x)
            e = PyError()
            got = lib.fdsc_centre_line(ctypes.byref(e), ctypes.byref(cc), x)
            assert _c_error(e) == error
            if error is None:
                assert _bytes([got]) == _bytes([expected])
        p = VehicleParameters(**dict(random_vehicle(rng), width=width))
        for _ in range(10):
            X, Y, psi = (
                rng.uniform(x_start - 5.0, x_start + 130.0),
                rng.uniform(-3.0, 6.0),
                rng.uniform(-0.5, 0.5),
            )
            corners = mv.body_corners(p, X, Y, psi)
            e = PyError()
            cc_corners = (d * 8)()
            lib.fdsc_body_corners(ctypes.byref(e), ctypes.byref(c_vehicle(p)), X, Y, psi, cc_corners)
            assert _bytes(cc_corners) == _bytes(v for corner in corners for v in corner)
            outside = mv.outside_lanes(course, corners)
            assert bool(lib.fdsc_outside_lanes(ctypes.byref(cc), cc_corners)) == outside
            outside_seen.add(outside)
    assert outside_seen == {True, False}


def test_braking_sine_steer_and_steering_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(45)
    for u in [rng.uniform(-0.5, 1.5) for _ in range(2000)] + [0.0, 1.0, -0.0, math.nan, math.inf]:
        assert _bytes([lib.fdsc_smoothstep(u)]) == _bytes([mv.smoothstep(u)])
    for _ in range(300):
        values = random_manoeuvre(rng, rng.choice([0, 1, 2]))
        values["brake_ramp_time"] = min(
            values["brake_ramp_time"], values["speed"] / values["brake_deceleration"]
        )
        settings = ManoeuvreSettings(**values)
        cm = c_manoeuvre(values)
        e = PyError()
        table_end = rng.uniform(0.0, 50.0)
        assert _bytes([lib.fdsc_manoeuvre_end_time(ctypes.byref(e), ctypes.byref(cm), table_end)]) == _bytes(
            [mv.manoeuvre_end_time(settings, table_end)]
        )
        t0 = settings.start_time
        t1 = t0 + settings.brake_ramp_time + mv.braking_plateau_time(settings)
        times = [rng.uniform(-1.0, 20.0) for _ in range(20)]
        times += [t0, t0 + settings.brake_ramp_time, t1, t1 + settings.brake_ramp_time]
        times += [t0 + settings.sine_periods / settings.sine_frequency, math.nextafter(t0, -math.inf)]
        for t in times:
            demand = d()
            e = PyError()
            has = lib.fdsc_braking_demand(ctypes.byref(e), ctypes.byref(cm), t, ctypes.byref(demand))
            expected = mv.braking_demand(settings, t)
            assert (bool(has), _bytes([demand.value]) if has else None) == (
                expected is not None,
                _bytes([expected]) if expected is not None else None,
            )
            assert _bytes([lib.fdsc_sine_steer(ctypes.byref(e), ctypes.byref(cm), t)]) == _bytes(
                [mv.sine_steer(settings, t)]
            )
            assert e.text is None
    errors = 0
    for _ in range(3000):
        p = VehicleParameters(**random_vehicle(rng))
        driver = DriverSettings(**random_driver(rng))
        y = random_state(rng)
        ahead = (rng.uniform(-4.0, 4.0), rng.uniform(-0.3, 0.3), rng.uniform(-0.02, 0.02))
        here = (rng.uniform(-4.0, 4.0), rng.choice([rng.uniform(-0.3, 0.3), math.inf]), 0.0)
        if rng.random() < 0.02:
            ahead = (0.0, rng.choice([math.inf, math.nan, 1e300]), 1.0)
        if rng.random() < 0.01:
            y[2] = rng.choice([math.inf, -math.inf])  # sin of an infinite heading error: math domain error
        understeer = st.understeer_gradient(p)
        expected, error = _python(mv.path_steering, p, driver, y, understeer, ahead, here)
        e = PyError()
        got = lib.fdsc_path_steering(
            ctypes.byref(e),
            ctypes.byref(c_vehicle(p)),
            ctypes.byref(c_driver(driver)),
            (d * 11)(*y),
            understeer,
            (d * 3)(*ahead),
            (d * 3)(*here),
        )
        assert _c_error(e) == error
        if error is None:
            assert _bytes([got]) == _bytes([expected]), (y, ahead, here)
        errors += error is not None
    assert errors > 10


# ------------------------------------------------------------------------------------------ the simulation


class CCore:
    """The C core with its model and state in ctypes buffers."""

    def __init__(self, lib: ctypes.CDLL, vehicle, driver, settings, h: float, table=None) -> None:
        self.lib = lib
        self.model = ctypes.create_string_buffer(lib.fdsc_test_layout(LAYOUT_MODEL))
        self.state = ctypes.create_string_buffer(lib.fdsc_test_layout(LAYOUT_STATE))
        self.table = table
        message = _message()
        self.error = None
        if lib.fdsc_vehicle_model_init(
            self.model,
            ctypes.byref(c_vehicle(vehicle)),
            ctypes.byref(c_driver(driver)),
            ctypes.byref(c_manoeuvre(settings)),
            h,
            table,
            message,
            MESSAGE_SIZE,
        ) or lib.fdsc_vehicle_reset(self.model, table, self.state, message, MESSAGE_SIZE):
            self.error = message.value.decode()

    def advance(self, t: float) -> str | None:
        message = _message()
        if self.lib.fdsc_vehicle_advance(self.model, self.table, self.state, t, message, MESSAGE_SIZE):
            return message.value.decode()
        return None

    def outputs(self) -> tuple[list[float], list[float]]:
        sample = (d * 20)()
        preview = (d * 40)()
        message = _message()
        assert (
            self.lib.fdsc_vehicle_signals(self.model, self.table, self.state, sample, message, MESSAGE_SIZE)
            == 0
        ), message.value
        assert (
            self.lib.fdsc_vehicle_preview(self.model, self.table, self.state, preview, message, MESSAGE_SIZE)
            == 0
        ), message.value
        return list(sample), list(preview)

    def save(self) -> bytes:
        return self.state.raw

    def restore(self, blob: bytes) -> None:
        ctypes.memmove(self.state, blob, len(blob))


def python_core(vehicle, driver, settings, h: float, table=None):
    """(core, None) or (None, message), like the slave builds it."""
    return _python(VehicleManoeuvreCore, vehicle, driver, settings, IntegrationSettings(h), table)


def compare_run(
    lib, vehicle, driver, settings, h, times, table=None, ctable=None, refusals: bool = True
) -> int:
    """Step both cores through times, every output compared at every point; refused steps restore the
    state as the slave does (refusals=False: none expected). Returns the number of compared points."""
    core, error = python_core(vehicle, driver, settings, h, table)
    c = CCore(lib, vehicle, driver, settings, h, ctable)
    assert c.error == error
    if error is not None:
        return 0
    compared = 0
    for t in times:
        before = core.get_state() if refusals else None
        _, error = _python(core.advance, t)
        state = c.save()
        message = c.advance(t)
        assert message == error, t
        if error is not None:  # the slave restores the state and refuses the step
            assert refusals, error
            core.set_state(before)
            c.restore(state)
            continue
        sample, preview = c.outputs()
        assert _bytes(sample) == _bytes(core.signals()), t
        assert _bytes(preview) == _bytes(core.preview()), t
        compared += 1
    return compared


def settings_of(values: dict) -> ManoeuvreSettings:
    return ManoeuvreSettings(**values)


@pytest.mark.parametrize("manoeuvre", [0, 1, 2])
def test_full_manoeuvres_bit_identical(lib: ctypes.CDLL, manoeuvre: int) -> None:
    """The default car through each manoeuvre at 1 ms, every output at every step, to 4 s after its end."""
    settings = ManoeuvreSettings(manoeuvre=manoeuvre)
    end = mv.manoeuvre_end_time(settings) + 4.0
    times = [(k + 1) * 1e-3 for k in range(int(round(end / 1e-3)))]
    compared = compare_run(lib, VehicleParameters(), DriverSettings(), settings, 1e-3, times, refusals=False)
    assert compared == len(times) > 7000


@pytest.mark.slow
def test_random_parameter_sets_and_step_sizes(lib: ctypes.CDLL) -> None:
    rng = random.Random(46)
    compared = 0
    for case in range(150):
        vehicle = VehicleParameters(**random_vehicle(rng))
        driver = DriverSettings(**random_driver(rng))
        values = random_manoeuvre(rng)
        values["brake_ramp_time"] = min(
            values["brake_ramp_time"], 0.9 * values["speed"] / values["brake_deceleration"]
        )
        settings = ManoeuvreSettings(**values)
        h = rng.choice([0.01, 0.005, rng.uniform(5e-4, 0.01), 1e-3])
        dt = rng.choice([h, 1e-3, 0.0123, 0.05, 0.2, 0.5, rng.uniform(1e-3, 0.3)])
        t = 0.0
        times = []
        end = rng.uniform(1.0, 7.0)
        while t < end:
            t = t + rng.choice([dt, dt, dt, rng.uniform(0.0, 0.3), 0.0, 2.5])
            times.append(t)
        compared += compare_run(lib, vehicle, driver, settings, h, times)
    assert compared > 1100


def test_finest_grid_and_long_steps(lib: ctypes.CDLL) -> None:
    """internal_step at its lower bound (the ring almost full) and steps longer than the preview horizon
    (samples dropped while the lead runs ahead): still every output as Python's."""
    settings = ManoeuvreSettings(manoeuvre=0, start_time=0.5)
    times = [1e-3, 0.0101, 3.0, 3.0, 3.0004, 3.25, 6.5, 6.5 + 5e-4, 9.0] + [
        9.0 + k * 0.0173 for k in range(1, 40)
    ]
    assert compare_run(lib, VehicleParameters(), DriverSettings(), settings, MIN_INTERNAL_STEP, times) == len(
        times
    )
    assert compare_run(lib, VehicleParameters(), DriverSettings(), settings, 0.01, times) == len(times)


def test_state_copies_mid_run_continue_identically(lib: ctypes.CDLL) -> None:
    for manoeuvre in (0, 1, 2):
        settings = ManoeuvreSettings(manoeuvre=manoeuvre)
        c = CCore(lib, VehicleParameters(), DriverSettings(), settings, 1e-3)
        core = VehicleManoeuvreCore(VehicleParameters(), DriverSettings(), settings)
        for k in range(3000):
            c.advance((k + 1) * 1e-3)
            core.advance((k + 1) * 1e-3)
        blob = c.save()
        python_state = core.get_state()
        first = []
        for k in range(1500):
            t = 3.0 + (k + 1) * 2e-3
            assert c.advance(t) is None
            core.advance(t)
            first.append(c.outputs())
            assert _bytes(first[-1][0]) == _bytes(core.signals()) and _bytes(first[-1][1]) == _bytes(
                core.preview()
            )
        copy = CCore(lib, VehicleParameters(), DriverSettings(), settings, 1e-3)
        copy.restore(blob)  # another instance takes the saved state
        core.set_state(python_state)
        for k in range(1500):
            t = 3.0 + (k + 1) * 2e-3
            assert copy.advance(t) is None
            core.advance(t)
            assert copy.outputs() == first[k]
            assert _bytes(first[k][0]) == _bytes(core.signals())


def test_refusals_give_the_python_messages(lib: ctypes.CDLL) -> None:
    """Time going back, NaN and infinite times, a state that blows up, a division by zero at start."""
    v, drv, s = VehicleParameters(), DriverSettings(), ManoeuvreSettings()
    compare_run(lib, v, drv, s, 1e-3, [0.5, 0.2, math.nan, 0.7, -math.inf, 0.9, 0.9])
    c = CCore(lib, v, drv, s, 1e-3)
    assert c.advance(math.inf) == "cannot convert float infinity to integer"  # Python would loop forever
    # a steering lag of 1e-300 s: an RK4 stage takes the tangent of an infinite wheel angle at the start
    lag = replace(drv, steering_lag=1e-300)
    _, error = python_core(v, lag, ManoeuvreSettings(manoeuvre=2, start_time=0.5), 1e-3)
    assert error == "math domain error"
    assert CCore(lib, v, lag, ManoeuvreSettings(manoeuvre=2, start_time=0.5), 1e-3).error == error
    # a roll mode of 1e200 Hz: w^2 overflows, inf * 0 is NaN at the first step
    stiff = replace(v, roll_frequency=1e200)
    _, error = python_core(stiff, drv, s, 1e-3)
    assert error == "the vehicle state became nan at t = 0 s"
    assert CCore(lib, stiff, drv, s, 1e-3).error == error
    # ... or later, when the preview reaches the start of the sine steer: those steps are refused, the state
    # kept (and steps that stay short of it still go)
    messages = []
    for vehicle, driver in ((replace(v, roll_frequency=1e150), drv), (v, lag)):
        settings = ManoeuvreSettings(manoeuvre=2, start_time=3.0)
        core, _ = python_core(vehicle, driver, settings, 1e-3)
        times = [0.5, 1.0, 1.5, 1.0005, 0.9, 1.0, 1.2]
        assert compare_run(lib, vehicle, driver, settings, 1e-3, times) == 3
        for t in times[:3]:
            messages.append(_python(core.advance, t)[1])
    assert messages[2] == "the vehicle state became -inf at t = 3 s"
    assert messages[5] == "math domain error"
    # friction so small that 27 limit^2 underflows: Python's ZeroDivisionError at the first sample
    tiny = replace(v, mu=1e-300)
    _, error = python_core(tiny, drv, s, 1e-3)
    assert error == "float division by zero"
    assert CCore(lib, tiny, drv, s, 1e-3).error == error
    c = CCore(lib, v, drv, ManoeuvreSettings(manoeuvre=3, table_file="x.csv"), 1e-3)
    assert c.error == "manoeuvre 3 needs the loaded vehicle table"


# ------------------------------------------------------------------------------------------ tables


class CTable:
    """A table parsed by the C reader (freed on close)."""

    def __init__(self, lib: ctypes.CDLL, pointer) -> None:
        self.lib = lib
        self.pointer = pointer

    def arrays(self) -> tuple[list[float], list[list[float]]]:
        t = self.pointer.contents
        return t.times[: t.rows], [t.columns[c][: t.rows] for c in range(6)]

    def close(self) -> None:
        self.lib.fdsc_signal_table_destroy(self.pointer)


def c_parse(lib: ctypes.CDLL, path: str, data: bytes, max_rows: int = vt.MAX_TABLE_ROWS):
    table = ctypes.POINTER(Table)()
    message = _message()
    if lib.fdsc_signal_table_parse(
        path.encode(), data, len(data), max_rows, ctypes.byref(table), message, MESSAGE_SIZE
    ):
        return None, message.value.decode()
    return CTable(lib, table), None


def c_load(lib: ctypes.CDLL, path: str):
    table = ctypes.POINTER(Table)()
    message = _message()
    if lib.fdsc_signal_table_load(path.encode(), ctypes.byref(table), message, MESSAGE_SIZE):
        return None, message.value.decode()
    return CTable(lib, table), None


def assert_same_table(ctable: CTable, table: vt.SignalTable) -> None:
    times, columns = ctable.arrays()
    assert _bytes(times) == _bytes(table.times)
    for c in range(6):
        assert _bytes(columns[c]) == _bytes(table.columns[c])


def number_text(rng: random.Random, value: float) -> str:
    form = rng.randrange(5)
    if form == 0:
        return repr(value)
    if form == 1:
        return f"{value:.3e}".replace("e", rng.choice("eE"))
    if form == 2:
        return f"{value:.6f}"
    if form == 3:
        return ("+" if value >= 0 else "") + f"{value:.17g}"
    text = f"{abs(value):.5f}".lstrip("0")
    return ("-" if value < 0 else "") + (text if text.startswith(".") else "0" + text)


def random_csv(rng: random.Random, rows: int) -> bytes:
    lines = [rng.choice([HEADER, " time , f_x,f_y,f_z,omega_x,\tomega_y,omega_z", HEADER + " \r"])]
    t = rng.uniform(-2.0, 2.0)
    for _ in range(rows):
        t += rng.choice([rng.uniform(1e-3, 1.0), 1e-9, rng.uniform(0.0, 5.0) + 1e-6])
        cells = [rng.choice([repr(t), f"{t:+.17g}", f"{t:.16E}"])]
        cells += [number_text(rng, rng.uniform(-3.0, 3.0)) for _ in range(2)]
        cells += [number_text(rng, 9.81 + rng.uniform(-1.0, 1.0))]
        cells += [number_text(rng, rng.uniform(-0.3, 0.3)) for _ in range(3)]
        lines.append(",".join(rng.choice(["", " ", "\t"]) + c + rng.choice(["", " "]) for c in cells))
        if rng.random() < 0.05:
            lines.append(rng.choice(["", " ", "\t \r"]))
    end = rng.choice(["\n", "\r\n"])
    text = end.join(lines) + rng.choice([end, ""])
    return (b"\xef\xbb\xbf" if rng.random() < 0.2 else b"") + text.encode()


ROW = "0,0,0,9.81,0,0,0"
MALFORMED = [
    # the cases of tests/test_vehicle.py::test_table_reader_errors_name_file_and_line
    HEADER + "\n0,0,0,9.81,0,0,0\n1,0,x,9.81,0,0,0\n",
    HEADER + "\n0,0,0,9.81,0,0,0\n0,0,0,9.81,0,0,0\n",
    "time,f_x\n",
    HEADER + "\n0,0,0,9.81,0,0,0\n1,-2,1,9.81,0,inf,0\n",  # test_vehicle_fmu's table error
    HEADER + "\n0,0,0,9.81,0,0,0\n2,1,-2,9.81,0,0,0.2\n",  # and the good table
    # the reader's rules, one case each (as tests/test_native_reference.py does for the reference)
    "",
    "\n",
    "\r\n",
    "\xef\xbb\xbf",
    HEADER,
    HEADER + "\n" + ROW,
    HEADER + "\n" + ROW + "\n",
    HEADER + "\n" + ROW + "\n1,0,0,0,0,0,0,\n",
    HEADER + "\n" + ROW + "\n1,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,+-1,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,.,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,1e+,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,1e-400,-1e-400,5e-324,1e308,0,0\n",
    HEADER + "\n" + ROW + "\n1,-NaN,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,+inFinity,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,0,0,0,0,0,-inf\n",
    HEADER + "\n" + ROW + "\n1,infinit,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,-,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,0\x00,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,0\v,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,0,0,é,0,0,0\n",
    HEADER + "\n" + ROW + "\n1e999,0,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n-0,0,0,0,0,0,0\n",
    HEADER + "\n" + ROW + "\n1,1,1,1,1,1,1\r\r\n",
    HEADER + "\n" + ROW + "\n\n  \n\t\r\n2,0,0,0,0,0,0\n",
    HEADER + "\n" + "0,0,0,0,0,0," + "0" * 1012 + "\r\n1,0,0,0,0,0,0\n",
    HEADER + "\n" + "0,0,0,0,0,0," + "0" * 1013 + "\n1,0,0,0,0,0,0\n",
    HEADER + "\n" + "0,0,0,0,0,0," + "0" * 1012 + "\n1,0,0,0,0,0,0\n",
    "TIME,f_x,f_y,f_z,omega_x,omega_y,omega_z\n" + ROW + "\n1,0,0,0,0,0,0\n",
    "time,f_x,f_y,f_z,omega_x,omega_y\n" + ROW + "\n",
    "time,pz,alpha,beta,gamma\n0,0,0,0,0\n1,0,0,0,0\n",  # a reference table is not a vehicle table
    HEADER + ",\n" + ROW + "\n1,0,0,0,0,0,0\n",
    "\ufeff" + HEADER + "\n" + ROW + "\n1,0,0,0,0,0,0\n",
    "\ufeff\ufeff" + HEADER + "\n" + ROW + "\n1,0,0,0,0,0,0\n",
]


@pytest.mark.parametrize("text", MALFORMED)
@pytest.mark.parametrize("path", ["bad.csv", "it's.csv", 'say "x".csv', "données/ü.csv", "tab\there\u200b"])
def test_malformed_tables_give_the_python_message(lib: ctypes.CDLL, text: str, path: str) -> None:
    data = text.encode("utf-8")
    table, error = _python(vt.parse_table, path, data)
    ctable, message = c_parse(lib, path, data)
    assert message == error
    if table is not None:
        assert_same_table(ctable, table)
        ctable.close()


def test_random_tables_and_garbage_give_the_python_result(lib: ctypes.CDLL) -> None:
    rng = random.Random(47)
    alphabet = b"0123456789+-.eE, \t\r\nnaifINFty\x00\xe9\xff"
    outcomes: dict[str, int] = {}
    for case in range(3000):
        data = bytearray(random_csv(rng, rng.randrange(1, 8)))
        if case % 3:
            for _ in range(rng.randrange(1, 4)):
                position = rng.randrange(len(data) + 1)
                choice = rng.random()
                if choice < 0.4 and position < len(data):
                    data[position] = rng.choice(alphabet)
                elif choice < 0.7:
                    data[position:position] = bytes([rng.choice(alphabet)])
                elif position < len(data):
                    del data[position]
        table, error = _python(vt.parse_table, "fuzz.csv", bytes(data))
        ctable, message = c_parse(lib, "fuzz.csv", bytes(data))
        assert message == error, bytes(data)
        if table is not None:
            assert_same_table(ctable, table)
            times = list(table.times) + [table.times[0] - 1.0, table.times[-1] + 1.0]
            times += [rng.uniform(table.times[0], table.times[-1]) for _ in range(10)]
            for t in times:
                out = (d * 6)()
                lib.fdsc_signal_table_signals(ctable.pointer, t, out)
                assert _bytes(out) == _bytes(vt.table_signals(table, t))
            ctable.close()
        key = "ok" if error is None else error.split(": ", 1)[1].split(" ")[0]
        outcomes[key] = outcomes.get(key, 0) + 1
    assert outcomes.get("ok", 0) > 800 and len(outcomes) > 6, outcomes


def test_row_limit(lib: ctypes.CDLL, monkeypatch: pytest.MonkeyPatch) -> None:
    data = (HEADER + "\n" + "".join(f"{i},0,0,9.81,0,0,0\n" for i in range(4))).encode()
    monkeypatch.setattr(vt, "MAX_TABLE_ROWS", 3)
    _, error = _python(vt.parse_table, "rows.csv", data)
    assert error is not None and c_parse(lib, "rows.csv", data, max_rows=3)[1] == error


def test_files_and_file_names_like_python(
    lib: ctypes.CDLL, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)  # nobody writes to it: a plain open() would block forever
    good = tmp_path / "good.csv"
    good.write_text(HEADER + "\n0,0,0,9.81,0,0,0\n2,1,-2,9.81,0,0,0.2\n")
    big = tmp_path / "big.csv"
    with big.open("wb") as handle:
        handle.truncate(vt.MAX_TABLE_BYTES + 1)
    (tmp_path / "directory.csv").mkdir()
    paths = [fifo, good, big, tmp_path / "directory.csv", tmp_path / "nowhere.csv", "/dev/null", ""]
    for path in map(str, paths):
        table, error = _python(vt.load_table, path)
        ctable, message = c_load(lib, path)
        assert message == error, path
        if table is not None:
            assert_same_table(ctable, table)
            ctable.close()
    resources = tmp_path / "resources"
    resources.mkdir()
    (resources / "drive.csv").write_text("x")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOME", "/home/someone")
    out = ctypes.create_string_buffer(4096)
    for folder in (str(resources), str(resources) + "/", "", None):
        for name in ("drive.csv", "other.csv", "./drive.csv", "", ".", "..", "~/x.csv", "~", "a/b.csv"):
            expected = vt.resolve_table_file(name, folder)
            status = lib.fdsc_signal_table_resolve_file(
                name.encode(), None if folder is None else folder.encode(), out, 4096
            )
            assert status == 0 and out.value.decode() == expected, (folder, name)


@pytest.mark.slow
def test_table_manoeuvre_bit_identical(lib: ctypes.CDLL, tmp_path: Path) -> None:
    rng = random.Random(48)
    compared = 0
    for case in range(12):
        data = random_csv(rng, rng.choice([2, 5, 40]))
        table = vt.parse_table("drive.csv", data)
        ctable, _ = c_parse(lib, "drive.csv", data)
        settings = ManoeuvreSettings(manoeuvre=3, table_file="drive.csv", start_time=rng.uniform(0.0, 2.0))
        h = rng.choice([1e-3, 0.01, 0.0037])
        dt = rng.choice([1e-3, 0.01, 0.2, 0.0173])
        times = [(k + 1) * dt for k in range(int(min(table.times[-1] + 3.0, 12.0) / dt))]
        compared += compare_run(
            lib, VehicleParameters(), DriverSettings(), settings, h, times, table, ctable.pointer
        )
        ctable.close()
    assert compared > 3000


# ------------------------------------------------------------------------------------------ sanitizers

DRIVER_SOURCE = r"""
/* Runs manoeuvres as told on stdin; prints hex doubles and messages (ASan/UBSan run). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "vehicle_core.h"

int main(void) {
    char command[16];
    char path[4096];
    char message[FDSC_VEHICLE_MESSAGE_SIZE];
    FdscVehicleParameters vehicle;
    FdscDriverSettings driver;
    FdscManoeuvreSettings settings;
    FdscSignalTable *table = NULL;
    FdscVehicleModel model;
    FdscVehicleState *state = (FdscVehicleState *)malloc(sizeof *state);
    FdscVehicleState *saved = (FdscVehicleState *)malloc(sizeof *saved);
    double h;
    double sample[FDSC_VEHICLE_SAMPLE_SIZE];
    double preview[FDSC_VEHICLE_PREVIEW_SIZE];
    int i;
    int ready = 0;
    if (state == NULL || saved == NULL) return 4;
    fdsc_vehicle_parameters_defaults(&vehicle);
    fdsc_driver_settings_defaults(&driver);
    while (scanf("%15s", command) == 1) {
        if (strcmp(command, "load") == 0) {
            if (scanf("%4095s", path) != 1) return 2;
            fdsc_signal_table_destroy(table);
            table = NULL;
            if (fdsc_signal_table_load(path, &table, message, sizeof message) != 0) printf("1 %s\n", message);
            else printf("0 %lu\n", (unsigned long)table->rows);
        } else if (strcmp(command, "run") == 0) {
            fdsc_manoeuvre_settings_defaults(&settings);
            if (scanf("%d %la %la", &settings.manoeuvre, &settings.start_time, &h) != 3) return 2;
            ready = 0;
            if (fdsc_manoeuvre_settings_validate(&settings, "t.csv", message, sizeof message) != 0
                || fdsc_integration_validate(h, message, sizeof message) != 0
                || fdsc_vehicle_model_init(&model, &vehicle, &driver, &settings, h, table, message, sizeof message) != 0
                || fdsc_vehicle_reset(&model, table, state, message, sizeof message) != 0) {
                printf("1 %s\n", message);
            } else {
                printf("0\n");
                ready = 1;
            }
        } else if (strcmp(command, "to") == 0) {
            double t;
            if (scanf("%la", &t) != 1) return 2;
            if (!ready) return 5;
            memcpy(saved, state, sizeof *state);
            if (fdsc_vehicle_advance(&model, table, state, t, message, sizeof message) != 0
                || fdsc_vehicle_signals(&model, table, state, sample, message, sizeof message) != 0
                || fdsc_vehicle_preview(&model, table, state, preview, message, sizeof message) != 0) {
                memcpy(state, saved, sizeof *state);
                printf("1 %s\n", message);
            } else {
                printf("0");
                for (i = 0; i < FDSC_VEHICLE_SAMPLE_SIZE; i++) printf(" %a", sample[i]);
                for (i = 0; i < FDSC_VEHICLE_PREVIEW_SIZE; i++) printf(" %a", preview[i]);
                printf("\n");
            }
        } else {
            return 3;
        }
    }
    fdsc_signal_table_destroy(table);
    free(state);
    free(saved);
    return 0;
}
"""


@pytest.mark.slow
def test_sanitizers_on_manoeuvres_and_tables(tmp_path: Path) -> None:
    """Every manoeuvre and random tables under -fsanitize=address,undefined: 0 findings, the Python results."""
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER_SOURCE)
    executable = tmp_path / "driver"
    includes = [f"-I{ROOT / i}" for i in INCLUDES]
    command = ["gcc", *CFLAGS, *SANITIZE, *includes, "-o", str(executable), str(driver)]
    subprocess.run(
        [*command, *(str(ROOT / s) for s in SOURCES), "-lm"], check=True, capture_output=True, text=True
    )
    rng = random.Random(49)
    commands: list[str] = []
    expected: list[str] = []
    steps = 0

    def run(manoeuvre: int, start: float, h: float, times: list[float], table=None) -> None:
        nonlocal steps
        commands.append(f"run {manoeuvre} {float.hex(start)} {float.hex(h)}")
        settings = ManoeuvreSettings(manoeuvre=manoeuvre, start_time=start, table_file="t.csv")
        core, error = python_core(VehicleParameters(), DriverSettings(), settings, h, table)
        expected.append(f"1 {error}" if error else "0")
        if core is None:
            return
        for t in times:
            commands.append(f"to {float.hex(t)}")
            before = core.get_state()
            _, error = _python(core.advance, t)
            if error:
                core.set_state(before)
                expected.append(f"1 {error}")
                continue
            steps += 1
            values = [*core.signals(), *core.preview()]
            expected.append("0 " + " ".join(float.hex(float(v)) for v in values))

    for manoeuvre in (0, 1, 2):
        end = mv.manoeuvre_end_time(ManoeuvreSettings(manoeuvre=manoeuvre, start_time=1.0)) + 1.0
        times = [k * 0.01 for k in range(1, int(end / 0.01))]
        run(manoeuvre, 1.0, rng.choice([1e-3, 0.002]), times + [times[-1] - 1.0, math.nan, times[-1] + 0.5])
    for case in range(20):
        data = bytearray(random_csv(rng, rng.randrange(2, 30)))
        if case % 2:
            data[rng.randrange(len(data))] = rng.choice(b"0123456789+-.e, \n\xe9")
        path = tmp_path / f"table{case}.csv"
        path.write_bytes(bytes(data))
        commands.append(f"load {path}")
        table, error = _python(vt.load_table, str(path))
        expected.append(f"1 {error}" if error else f"0 {len(table.times)}")
        if table is not None:
            run(3, 0.5, 0.005, [k * 0.05 for k in range(1, 80)], table)
    result = subprocess.run(
        [str(executable)], input="\n".join(commands) + "\n", capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    assert len(lines) == len(expected)
    for got, want in zip(lines, expected):
        assert _same_numbers(got, want), (got[:200], want[:200])
    assert steps > 2000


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
