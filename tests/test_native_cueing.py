"""The cueing's C core (cueing_fmu/native) against cueing_fmu's Python core, bit for bit.

Settings checks with every invalid value; the linear algebra (products, the matrix exponential with its
overflow errors, the exact discretization, the power iteration) on random matrices; the vestibular models;
the MPC's axis model, planner, references and plans; the tilt tracker and the workspace guard; the cueing core
with every algorithm over every vehicle manoeuvre (every output and flag at every step), on random inputs,
settings and step sizes, with state copies mid-run and refused steps; and a C driver under ASan and UBSan.
Floats are compared as packed bytes (every NaN as one NaN).
"""

from __future__ import annotations

import ctypes
import math
import random
import struct
import subprocess
from dataclasses import fields
from pathlib import Path

import pytest
from native_helpers import CFLAGS, ROOT, SANITIZE, compile_shared, load

from cueing_fmu import linear, mpc, perception
from cueing_fmu import washout as wo
from cueing_fmu.washout import CueingCore, CueingSettings, TiltState
from vehicle_fmu import manoeuvres as mv
from vehicle_fmu.core import VehicleManoeuvreCore
from vehicle_fmu.parameters import DriverSettings, ManoeuvreSettings, VehicleParameters

SOURCES = [
    "cueing_fmu/native/linear.c",
    "cueing_fmu/native/perception.c",
    "cueing_fmu/native/mpc.c",
    "cueing_fmu/native/washout.c",
    "fmu_support/native/common/kinematics.c",
    "fmu_support/native/common/fdsc_message.c",
    "fmu_support/native/fdsc_repr.c",
]
INCLUDES = ["cueing_fmu/native", "fmu_support/native/common", "fmu_support/native"]
MESSAGE_SIZE = 1024
INTEGER_FIELDS = ("algorithm", "mpc_iterations", "use_preview")
REAL_FIELDS = [f.name for f in fields(CueingSettings) if f.name not in INTEGER_FIELDS]
N = 20
ROWS = 140

d = ctypes.c_double
c_double_p = ctypes.POINTER(ctypes.c_double)


class Settings(ctypes.Structure):
    _fields_ = [(name, ctypes.c_int) for name in (*INTEGER_FIELDS, "unused")] + [
        (name, d) for name in REAL_FIELDS
    ]


class PyError(ctypes.Structure):
    _fields_ = [("text", ctypes.c_char_p)]


class Tilt(ctypes.Structure):
    _fields_ = [
        ("angle", d),
        ("rate", d),
        ("rate_limited", ctypes.c_int32),
        ("acceleration_limited", ctypes.c_int32),
    ]


class StateSpace(ctypes.Structure):
    _fields_ = [("n", ctypes.c_int), ("A", d * 9), ("B", d * 3), ("C", d * 3)]


class Weights(ctypes.Structure):
    _fields_ = [
        ("period", d),
        ("iterations", ctypes.c_int),
        ("w_force", d),
        ("w_rate", d),
        ("w_angle", d),
        ("w_tilt_rate", d),
        ("w_smooth", d),
        ("w_acceleration", d),
        ("tilt_rate_max", d),
        ("rotation_acceleration_max", d),
    ]


class Planner(ctypes.Structure):
    _fields_ = [
        ("weights", Weights),
        ("Ad", d * 64),
        ("Bd", d * 16),
        ("oto_ad", d * 4),
        ("oto_bd", d * 2),
        ("canal_ad", d * 9),
        ("canal_bd", d * 3),
        ("oto_C", d * 2),
        ("canal_C", d * 3),
        ("E", d * (ROWS * 8)),
        ("Ft", d * (40 * ROWS)),
        ("H", d * 1600),
        ("L", d),
        ("root_force", d),
        ("root_rate", d),
        ("root_smooth", d),
        ("box", d * 40),
    ]


class State(ctypes.Structure):
    _fields_ = [
        ("heave", d * 3),
        ("rot", (d * 2) * 2),
        ("yaw", d * 2),
        ("lp", (d * 2) * 2),
        ("tilt", Tilt * 2),
        ("rotation", (d * 3) * 2),
        ("plan", (d * 40) * 2),
        ("sim_state", (d * 8) * 2),
        ("veh_oto", (d * 2) * 2),
        ("veh_canal", (d * 3) * 2),
        ("tilt_command", d * 2),
        ("time", d),
        ("next_plan", d),
        ("last_inputs", d * 6),
        ("scale", d),
        ("outputs", d * 12),
        ("flags", ctypes.c_int32 * 5),
        ("unused", ctypes.c_int32),
    ]


LAYOUT_SOURCE = r"""
#include <stddef.h>
#include "washout.h"
static const size_t LAYOUT[] = {sizeof(FdscCueingSettings), offsetof(FdscCueingSettings, g),
    offsetof(FdscCueingSettings, gamma_max), sizeof(FdscTiltState), sizeof(FdscStateSpace), sizeof(FdscMpcWeights),
    sizeof(FdscAxisPlanner), offsetof(FdscAxisPlanner, L), sizeof(FdscCueingState), offsetof(FdscCueingState, flags),
    sizeof(FdscCueing)};
size_t fdsc_test_layout(int i) { return i < (int)(sizeof LAYOUT / sizeof LAYOUT[0]) ? LAYOUT[i] : 0; }
"""
CTYPES_LAYOUT = [
    ctypes.sizeof(Settings),
    Settings.g.offset,
    Settings.gamma_max.offset,
    ctypes.sizeof(Tilt),
    ctypes.sizeof(StateSpace),
    ctypes.sizeof(Weights),
    ctypes.sizeof(Planner),
    Planner.L.offset,
    ctypes.sizeof(State),
    State.flags.offset,
]
LAYOUT_CORE = 10


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("ncueing")
    layout = out / "layout.c"
    layout.write_text(LAYOUT_SOURCE)
    library = load(compile_shared([*SOURCES, layout], "ncueing", INCLUDES))
    s, sz, p, vp = ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER, ctypes.c_void_p
    err = p(PyError)
    i = ctypes.c_int
    signatures = {
        "fdsc_cueing_settings_defaults": (None, (p(Settings),)),
        "fdsc_cueing_settings_validate": (i, (p(Settings), s, sz)),
        "fdsc_mat_mul": (None, (c_double_p, i, i, c_double_p, i, c_double_p)),
        "fdsc_mat_vec": (None, (c_double_p, i, i, c_double_p, c_double_p)),
        "fdsc_transpose": (None, (c_double_p, i, i, c_double_p)),
        "fdsc_expm": (None, (err, c_double_p, i, c_double_p)),
        "fdsc_discretize": (None, (err, c_double_p, c_double_p, i, i, d, c_double_p, c_double_p)),
        "fdsc_largest_eigenvalue": (d, (err, c_double_p, i, i)),
        "fdsc_otolith_model": (None, (p(StateSpace),)),
        "fdsc_canal_model": (None, (p(StateSpace),)),
        "fdsc_mpc_weights_defaults": (None, (p(Weights),)),
        "fdsc_axis_model": (None, (d, d, c_double_p, c_double_p)),
        "fdsc_axis_planner_init": (None, (err, p(Planner), p(Weights), d, d)),
        "fdsc_axis_planner_references": (
            None,
            (p(Planner), c_double_p, c_double_p, c_double_p, c_double_p, c_double_p, c_double_p),
        ),
        "fdsc_axis_planner_plan": (
            None,
            (err, p(Planner), c_double_p, c_double_p, c_double_p, d, c_double_p, c_double_p),
        ),
        "fdsc_tilt_step": (None, (err, p(Tilt), d, d, p(Settings))),
        "fdsc_tilt_rate_command": (d, (err, p(Tilt), d, p(Settings))),
        "fdsc_legs_within": (i, (err, p(Settings), d, d, d)),
        "fdsc_guard_scale": (d, (err, p(Settings), d, d, d)),
        "fdsc_cueing_init": (i, (vp, p(Settings), s, sz)),
        "fdsc_cueing_reset": (None, (p(State),)),
        "fdsc_cueing_step": (i, (vp, p(State), c_double_p, c_double_p, d, s, sz)),
        "fdsc_test_layout": (ctypes.c_size_t, (i,)),
    }
    for name, (restype, argtypes) in signatures.items():
        function = getattr(library, name)
        function.restype = restype
        function.argtypes = argtypes
    return library


def _bytes(values) -> bytes:
    """Packed doubles; every NaN packed as the same NaN (IEEE leaves a NaN result's sign and payload open)."""
    values = [math.nan if v != v else float(v) for v in values]
    return struct.pack(f"<{len(values)}d", *values)


def _flat(matrix) -> list[float]:
    return [v for row in matrix for v in row]


def _python(function, *args) -> tuple[object, str | None]:
    try:
        return function(*args), None
    except (ValueError, ArithmeticError) as exc:
        return None, str(exc)


def _error(e: PyError) -> str | None:
    return None if e.text is None else e.text.decode()


def _array(values) -> ctypes.Array:
    values = list(values)
    return (d * len(values))(*values)


def c_settings(values: dict | CueingSettings) -> Settings:
    if isinstance(values, CueingSettings):
        values = {f.name: getattr(values, f.name) for f in fields(CueingSettings)}
    return Settings(*(int(values[n]) for n in INTEGER_FIELDS), 0, *(values[n] for n in REAL_FIELDS))


def test_struct_layout_matches_the_header(lib: ctypes.CDLL) -> None:
    assert [lib.fdsc_test_layout(i) for i in range(len(CTYPES_LAYOUT))] == CTYPES_LAYOUT


def test_defaults_are_the_python_defaults(lib: ctypes.CDLL) -> None:
    settings = Settings()
    lib.fdsc_cueing_settings_defaults(ctypes.byref(settings))
    python = CueingSettings()
    assert [getattr(settings, n) for n in INTEGER_FIELDS] == [int(getattr(python, n)) for n in INTEGER_FIELDS]
    assert _bytes(getattr(settings, n) for n in REAL_FIELDS) == _bytes(
        getattr(python, n) for n in REAL_FIELDS
    )
    weights = Weights()
    lib.fdsc_mpc_weights_defaults(ctypes.byref(weights))
    defaults = mpc.MpcWeights()
    assert defaults.steps == N and weights.iterations == defaults.iterations
    names = [name for name, _ in Weights._fields_ if name != "iterations"]
    assert _bytes(getattr(weights, n) for n in names) == _bytes(getattr(defaults, n) for n in names)


# ------------------------------------------------------------------------------------------ settings

BAD_REALS = [math.nan, math.inf, -math.inf, -1.0, -0.0, 0.0, 5e-324, 0.5, 0.49, 1.5707963267948966, 2.0]


def random_settings(rng: random.Random, algorithm: int | None = None) -> dict:
    """Valid settings around the defaults (the limits and filters varied, the geometry kept consistent)."""
    base = CueingSettings()
    values = {f.name: getattr(base, f.name) for f in fields(CueingSettings)}
    for name in REAL_FIELDS:
        if name not in ("g", "a", "l0", "l_min", "l_max", "stroke_reserve", "tilt_max"):
            values[name] = values[name] * rng.uniform(0.5, 2.0)
    values["tilt_max"] = rng.uniform(0.03, 0.2)
    values["stroke_reserve"] = rng.uniform(0.0, 0.2)
    values["algorithm"] = rng.choice([0, 1, 2]) if algorithm is None else algorithm
    values["mpc_iterations"] = rng.choice([40, 40, rng.randrange(1, 80)])
    values["use_preview"] = rng.random() < 0.8
    return values


def test_settings_checks_give_the_python_messages(lib: ctypes.CDLL) -> None:
    rng = random.Random(61)
    message = ctypes.create_string_buffer(MESSAGE_SIZE)
    cases = []
    for name in REAL_FIELDS:
        for bad in BAD_REALS:
            cases.append(dict(random_settings(rng), **{name: bad}))
    for algorithm in (-1, 3, 7, 2**31 - 1):
        cases.append(dict(random_settings(rng), algorithm=algorithm))
    for iterations in (0, 1, 1000, 1001, -3):
        cases.append(dict(random_settings(rng), mpc_iterations=iterations))
    for l_min, l0, l_max in ((0.8, 0.5, 0.75), (0.75, 0.5, 0.75), (0.25, 0.25, 0.75), (0.25, 0.75, 0.75)):
        cases.append(dict(random_settings(rng), l_min=l_min, l0=l0, l_max=l_max))
    for _ in range(1500):
        values = random_settings(rng)
        for _ in range(rng.randrange(0, 3)):
            name = rng.choice(REAL_FIELDS)
            values[name] = rng.choice(BAD_REALS + [values[name] * 10.0, -values[name]])
        cases.append(values)
    refused = 0
    for values in cases:
        _, error = _python(lambda v: CueingSettings(**v), values)
        status = lib.fdsc_cueing_settings_validate(ctypes.byref(c_settings(values)), message, MESSAGE_SIZE)
        assert (status, message.value.decode() if status else None) == (int(error is not None), error), values
        refused += error is not None
    assert len(cases) > 1800 and refused > 700


# ------------------------------------------------------------------------------------------ linear algebra


def random_matrix(rng: random.Random, rows: int, cols: int, scale: float = 1.0) -> list[list[float]]:
    return [[rng.choice([rng.uniform(-scale, scale), 0.0, -0.0]) for _ in range(cols)] for _ in range(rows)]


def test_products_and_transpose_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(62)
    for _ in range(1500):
        n, inner, m = rng.randrange(1, 11), rng.randrange(1, 11), rng.randrange(1, 11)
        a = random_matrix(rng, n, inner, rng.choice([1.0, 1e-3, 1e200]))
        b = random_matrix(rng, inner, m, rng.choice([1.0, 1e150]))
        out = (d * (n * m))()
        lib.fdsc_mat_mul(_array(_flat(a)), n, inner, _array(_flat(b)), m, out)
        assert _bytes(out) == _bytes(_flat(linear.mat_mul(a, b)))
        x = [rng.uniform(-2.0, 2.0) for _ in range(inner)]
        out = (d * n)()
        lib.fdsc_mat_vec(_array(_flat(a)), n, inner, _array(x), out)
        assert _bytes(out) == _bytes(linear.mat_vec(a, x))
        out = (d * (n * inner))()
        lib.fdsc_transpose(_array(_flat(a)), n, inner, out)
        assert _bytes(out) == _bytes(_flat(linear.transpose(a)))


@pytest.mark.slow
def test_expm_and_discretize_bit_identical(lib: ctypes.CDLL) -> None:
    """Random matrices of every norm, up to those whose scaling overflows (Python's two errors)."""
    rng = random.Random(63)
    errors = set()
    cases = [[[6e307]], [[3e307, 3e307], [0.0, 1.0]], [[4e307]], [[1e308]], [[math.inf]], [[math.nan]]]
    for _ in range(1000):
        n = rng.randrange(1, 11)
        scale = rng.choice([0.1, 1.0, 10.0, 1e3, 1e30, 1e300, 1.7e308])
        if scale > 1e3:  # hundreds of squarings: small matrices keep the Python side quick
            n = rng.randrange(1, 4)
        a = random_matrix(rng, n, n, scale)
        if rng.random() < 0.02:
            a[rng.randrange(n)][rng.randrange(n)] = rng.choice([math.inf, math.nan])
        cases.append(a)
    for a in cases:
        n = len(a)
        expected, error = _python(linear.expm, a)
        e = PyError()
        out = (d * (n * n))()
        lib.fdsc_expm(ctypes.byref(e), _array(_flat(a)), n, out)
        assert _error(e) == error, a
        if error is None:
            assert _bytes(out) == _bytes(_flat(expected)), a
        errors.add(error)
    assert {
        None,
        "cannot convert float infinity to integer",
        "(34, 'Numerical result out of range')",
    } <= errors
    for _ in range(1000):
        n = rng.randrange(1, 9)
        m = rng.randrange(1, 11 - n) if n < 10 else 0
        a = random_matrix(rng, n, n, rng.choice([1.0, 10.0, 300.0]))
        b = random_matrix(rng, n, m, 1.0)
        dt = rng.choice([1e-3, 0.01, 0.1, rng.uniform(1e-4, 0.5), 1e300])
        expected, error = _python(linear.discretize, a, b, dt)
        e = PyError()
        ad, bd = (d * (n * n))(), (d * (n * m))()
        lib.fdsc_discretize(ctypes.byref(e), _array(_flat(a)), _array(_flat(b)), n, m, dt, ad, bd)
        assert _error(e) == error
        if error is None:
            assert _bytes(ad) == _bytes(_flat(expected[0])) and _bytes(bd) == _bytes(_flat(expected[1]))


def test_largest_eigenvalue_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(64)
    for _ in range(300):
        n = rng.randrange(1, 41)
        f = random_matrix(rng, rng.randrange(1, 50), n, rng.choice([1.0, 30.0]))
        h = linear.mat_mul(linear.transpose(f), f)
        if rng.random() < 0.05:
            h = [[0.0] * n for _ in range(n)]
        iterations = rng.choice([1, 5, 200])
        e = PyError()
        got = lib.fdsc_largest_eigenvalue(ctypes.byref(e), _array(_flat(h)), n, iterations)
        assert e.text is None
        assert _bytes([got]) == _bytes([linear.largest_eigenvalue(h, iterations)])


def test_vestibular_models_bit_identical(lib: ctypes.CDLL) -> None:
    for function, python in (
        (lib.fdsc_otolith_model, perception.otolith_model()),
        (lib.fdsc_canal_model, perception.canal_model()),
    ):
        model = StateSpace()
        function(ctypes.byref(model))
        n = len(python.A)
        assert model.n == n
        assert _bytes(model.A[: n * n]) == _bytes(_flat(python.A))
        assert _bytes(model.B[:n]) == _bytes(_flat(python.B))
        assert _bytes(model.C[:n]) == _bytes(python.C)


# ------------------------------------------------------------------------------------------ MPC


def random_weights(rng: random.Random) -> mpc.MpcWeights:
    return mpc.MpcWeights(
        iterations=rng.choice([40, rng.randrange(1, 100)]),
        w_force=rng.choice([1.0, rng.uniform(0.0, 5.0), 0.0]),
        w_rate=rng.choice([3.0, rng.uniform(0.0, 10.0)]),
        w_angle=rng.choice([300.0, rng.uniform(0.0, 1000.0)]),
        tilt_rate_max=rng.uniform(0.01, 0.2),
        rotation_acceleration_max=rng.uniform(0.5, 6.0),
    )


def c_weights(w: mpc.MpcWeights) -> Weights:
    return Weights(
        w.period,
        w.iterations,
        w.w_force,
        w.w_rate,
        w.w_angle,
        w.w_tilt_rate,
        w.w_smooth,
        w.w_acceleration,
        w.tilt_rate_max,
        w.rotation_acceleration_max,
    )


@pytest.mark.slow
def test_planner_references_and_plans_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(65)
    plans = 0
    for case in range(25):
        weights = mpc.MpcWeights() if case == 0 else random_weights(rng)
        g, head = (9.81, 0.8) if case == 0 else (rng.uniform(9.0, 10.0), rng.uniform(0.0, 1.5))
        a, b = mpc.axis_model(g, head)
        ca, cb = (d * 64)(), (d * 16)()
        lib.fdsc_axis_model(g, head, ca, cb)
        assert _bytes(ca) == _bytes(_flat(a)) and _bytes(cb) == _bytes(_flat(b))
        python = mpc.AxisPlanner(weights, g, head)
        planner = Planner()
        e = PyError()
        lib.fdsc_axis_planner_init(
            ctypes.byref(e), ctypes.byref(planner), ctypes.byref(c_weights(weights)), g, head
        )
        assert e.text is None
        assert _bytes(planner.Ad) == _bytes(_flat(python.Ad)) and _bytes(planner.Bd) == _bytes(
            _flat(python.Bd)
        )
        assert _bytes(planner.oto_ad) == _bytes(_flat(python.oto_d[0]))
        assert _bytes(planner.canal_bd) == _bytes(_flat(python.canal_d[1]))
        assert _bytes(planner.E) == _bytes(_flat(python.E))
        assert _bytes(planner.Ft) == _bytes(_flat(python.Ft))
        assert _bytes(planner.H) == _bytes(_flat(python.H))
        assert _bytes([planner.L, planner.root_force, planner.root_rate, planner.root_smooth]) == _bytes(
            [python.L, python.root_force, python.root_rate, python.root_smooth]
        )
        assert _bytes(planner.box) == _bytes(python.box)
        for _ in range(60):
            oto = [rng.uniform(-5.0, 5.0) for _ in range(2)]
            canal = [rng.uniform(-1.0, 1.0) for _ in range(3)]
            forces = [rng.uniform(-8.0, 8.0) for _ in range(N)]
            rates = [rng.uniform(-0.5, 0.5) for _ in range(N)]
            ref_f, ref_w = python.references(oto, canal, forces, rates)
            out_f, out_w = (d * N)(), (d * N)()
            lib.fdsc_axis_planner_references(
                ctypes.byref(planner), _array(oto), _array(canal), _array(forces), _array(rates), out_f, out_w
            )
            assert _bytes(out_f) == _bytes(ref_f) and _bytes(out_w) == _bytes(ref_w)
            x0 = [rng.uniform(-0.1, 0.1) for _ in range(3)] + oto + canal
            warm = [rng.uniform(-0.5, 0.5) * rng.choice([0.1, 1.0, 10.0]) for _ in range(2 * N)]
            previous = rng.uniform(-0.1, 0.1)
            expected = python.plan(x0, ref_f, ref_w, previous, warm)
            u = (d * (2 * N))()
            lib.fdsc_axis_planner_plan(
                ctypes.byref(e), ctypes.byref(planner), _array(x0), out_f, out_w, previous, _array(warm), u
            )
            assert e.text is None and _bytes(u) == _bytes(expected)
            plans += 1
    assert plans >= 1500


# ------------------------------------------------------------------------------------------ blocks


def test_tilt_tracker_and_guard_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(66)
    seen = set()
    for _ in range(3000):
        values = random_settings(rng)
        s = CueingSettings(**values)
        cs = c_settings(values)
        state = TiltState(rng.uniform(-0.2, 0.2), rng.uniform(-0.1, 0.1))
        ctilt = Tilt(state.angle, state.rate, 0, 0)
        target = rng.choice([rng.uniform(-0.2, 0.2), state.angle, math.nan])
        e = PyError()
        command, error = _python(wo.tilt_rate_command, state, target, s)
        got = lib.fdsc_tilt_rate_command(ctypes.byref(e), ctypes.byref(ctilt), target, ctypes.byref(cs))
        assert _error(e) == error and _bytes([got]) == _bytes([command])
        dt = rng.choice([1e-3, 0.01, rng.uniform(1e-4, 0.2), 0.0])
        rate_command = rng.choice([command, rng.uniform(-0.2, 0.2), math.inf])
        _, error = _python(wo.tilt_step, state, rate_command, dt, s)
        e = PyError()
        lib.fdsc_tilt_step(ctypes.byref(e), ctypes.byref(ctilt), rate_command, dt, ctypes.byref(cs))
        assert _error(e) == error
        if error is None:
            assert _bytes([ctilt.angle, ctilt.rate]) == _bytes([state.angle, state.rate])
            assert (bool(ctilt.rate_limited), bool(ctilt.acceleration_limited)) == (
                state.rate_limited,
                state.acceleration_limited,
            )
        pose = [rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4)]
        if rng.random() < 0.03:
            pose[rng.randrange(3)] = rng.choice([math.inf, -math.inf, math.nan])
        within, error = _python(wo.legs_within, s, *pose)
        e = PyError()
        got = lib.fdsc_legs_within(ctypes.byref(e), ctypes.byref(cs), *pose)
        assert _error(e) == error
        if error is None:
            assert bool(got) == within
            seen.add(within)
        scale, error = _python(wo.guard_scale, s, *pose)
        e = PyError()
        got = lib.fdsc_guard_scale(ctypes.byref(e), ctypes.byref(cs), *pose)
        assert _error(e) == error
        if error is None:
            assert _bytes([got]) == _bytes([scale])
    assert seen == {True, False}


# ------------------------------------------------------------------------------------------ the core


class CCore:
    """The C cueing core (its fixed part and its state in ctypes buffers)."""

    def __init__(self, lib: ctypes.CDLL, settings: CueingSettings) -> None:
        self.lib = lib
        self.core = ctypes.create_string_buffer(lib.fdsc_test_layout(LAYOUT_CORE))
        self.state = State()
        message = ctypes.create_string_buffer(MESSAGE_SIZE)
        assert lib.fdsc_cueing_init(self.core, ctypes.byref(c_settings(settings)), message, MESSAGE_SIZE) == 0
        lib.fdsc_cueing_reset(ctypes.byref(self.state))

    def step(self, inputs, preview, dt: float) -> str | None:
        message = ctypes.create_string_buffer(MESSAGE_SIZE)
        if self.lib.fdsc_cueing_step(
            self.core, ctypes.byref(self.state), _array(inputs), _array(preview), dt, message, MESSAGE_SIZE
        ):
            return message.value.decode()
        return None

    def outputs(self) -> list[float]:
        return list(self.state.outputs)

    def flags(self) -> list[bool]:
        return [bool(v) for v in self.state.flags]

    def save(self) -> bytes:
        return bytes(self.state)

    def restore(self, blob: bytes) -> None:
        ctypes.memmove(ctypes.byref(self.state), blob, len(blob))


def drive_both(lib, settings: CueingSettings, steps, refusals: bool = True) -> int:
    """Feed (inputs, preview, dt) to both cores; outputs and flags compared after every step, refused steps
    restored as the slave does. Returns the number of compared steps."""
    python = CueingCore(settings)
    native = CCore(lib, settings)
    assert _bytes(native.outputs()) == _bytes(python.outputs()) and native.flags() == python.flags()
    compared = 0
    for inputs, preview, dt in steps:
        before = python.get_state() if refusals else None
        _, error = _python(python.step, list(inputs), list(preview), dt)
        blob = native.save()
        message = native.step(inputs, preview, dt)
        assert message == error, (inputs, dt)
        if error is not None:
            assert refusals, error
            python.set_state(before)
            native.restore(blob)
            continue
        assert _bytes(native.outputs()) == _bytes(python.outputs()), (inputs, dt)
        assert native.flags() == python.flags()
        compared += 1
    return compared


_VEHICLE_RUNS: dict[int, list] = {}


def vehicle_steps(manoeuvre: int, dt: float = 1e-3) -> list:
    """The vehicle's head signals and preview at every step of a manoeuvre (to 4 s after it), cached."""
    if manoeuvre not in _VEHICLE_RUNS:
        settings = ManoeuvreSettings(manoeuvre=manoeuvre)
        core = VehicleManoeuvreCore(VehicleParameters(), DriverSettings(), settings)
        end = mv.manoeuvre_end_time(settings) + 4.0
        steps = []
        for k in range(int(round(end / dt))):
            steps.append((core.signals()[:6], core.preview(), dt))
            core.advance((k + 1) * dt)
        _VEHICLE_RUNS[manoeuvre] = steps
    return _VEHICLE_RUNS[manoeuvre]


@pytest.mark.parametrize("algorithm", [0, 1, 2])
@pytest.mark.parametrize("manoeuvre", [0, 1, 2])
def test_every_manoeuvre_and_algorithm_bit_identical(
    lib: ctypes.CDLL, manoeuvre: int, algorithm: int
) -> None:
    """The default cueing on each vehicle manoeuvre at 1 ms: every output and flag at every step."""
    steps = vehicle_steps(manoeuvre)
    assert drive_both(lib, CueingSettings(algorithm=algorithm), steps, refusals=False) == len(steps) > 7000


def random_inputs(rng: random.Random, scale: float) -> tuple[list[float], list[float]]:
    inputs = [
        rng.uniform(-10.0, 10.0) * scale,
        rng.uniform(-10.0, 10.0) * scale,
        9.81 + rng.uniform(-8.0, 8.0) * scale,
        rng.uniform(-1.5, 1.5) * scale,
        rng.uniform(-1.5, 1.5) * scale,
        rng.uniform(-1.5, 1.5) * scale,
    ]
    preview = [rng.uniform(-12.0, 12.0) * scale for _ in range(20)] + [
        rng.uniform(-2.0, 2.0) * scale for _ in range(20)
    ]
    return inputs, preview


@pytest.mark.slow
def test_random_inputs_settings_and_step_sizes(lib: ctypes.CDLL) -> None:
    """Random settings, inputs of every size (limits acting or not) held over random steps, changing step
    sizes (the discretization cache), and a few steps Python refuses."""
    rng = random.Random(67)
    compared = 0
    for case in range(90):
        algorithm = case % 3
        settings = CueingSettings(**random_settings(rng, algorithm))
        steps = []
        dt = rng.choice([1e-3, 0.01, 0.02, rng.uniform(1e-4, 0.05)])
        inputs, preview = random_inputs(rng, 0.3)
        for _ in range(rng.randrange(50, 400 if algorithm != 1 else 150)):
            if rng.random() < 0.1:
                inputs, preview = random_inputs(rng, rng.choice([0.0, 0.1, 0.5, 1.0, 3.0]))
            if rng.random() < 0.05:
                dt = rng.choice([1e-3, 0.01, 0.05, 0.1, 0.3, rng.uniform(1e-4, 0.2)])
            step = dt
            if rng.random() < 0.01:
                step = rng.choice([1e300, 1.7e307])  # the discretization overflows: refused
            steps.append((inputs, preview, step))
        compared += drive_both(lib, settings, steps)
    assert compared > 10000


def test_state_copies_mid_run_continue_identically(lib: ctypes.CDLL) -> None:
    steps = vehicle_steps(0)
    for algorithm in (0, 1):
        settings = CueingSettings(algorithm=algorithm)
        python = CueingCore(settings)
        native = CCore(lib, settings)
        for inputs, preview, dt in steps[:3500]:
            python.step(list(inputs), list(preview), dt)
            native.step(inputs, preview, dt)
        blob = native.save()
        saved = python.get_state()
        first = []
        for inputs, preview, dt in steps[3500:5000]:
            python.step(list(inputs), list(preview), dt)
            assert native.step(inputs, preview, dt) is None
            first.append((native.outputs(), native.flags()))
            assert _bytes(first[-1][0]) == _bytes(python.outputs())
        copy = CCore(lib, settings)  # another instance takes the saved state
        copy.restore(blob)
        python.set_state(saved)
        for k, (inputs, preview, dt) in enumerate(steps[3500:5000]):
            python.step(list(inputs), list(preview), dt)
            assert copy.step(inputs, preview, dt) is None
            assert (copy.outputs(), copy.flags()) == first[k]
            assert _bytes(copy.outputs()) == _bytes(python.outputs())


# ------------------------------------------------------------------------------------------ sanitizers

DRIVER_SOURCE = r"""
/* Runs the cueing as told on stdin; prints hex doubles, flags and messages (ASan/UBSan run). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "washout.h"

int main(void) {
    char command[16];
    char message[FDSC_CUEING_MESSAGE_SIZE];
    FdscCueingSettings settings;
    FdscCueing *core = (FdscCueing *)malloc(sizeof *core);
    FdscCueingState state;
    FdscCueingState saved;
    double inputs[6];
    double preview[FDSC_CUEING_PREVIEW_SIZE];
    double dt;
    int i;
    if (core == NULL) return 4;
    while (scanf("%15s", command) == 1) {
        if (strcmp(command, "settings") == 0) {
            fdsc_cueing_settings_defaults(&settings);
            if (scanf("%d %d %d", &settings.algorithm, &settings.mpc_iterations, &settings.use_preview) != 3) return 2;
            for (i = 0; i < FDSC_CUEING_REAL_SETTINGS; i++) {
                if (scanf("%la", fdsc_cueing_setting(&settings, i)) != 1) return 2;
            }
            if (fdsc_cueing_settings_validate(&settings, message, sizeof message) != 0
                || fdsc_cueing_init(core, &settings, message, sizeof message) != 0) {
                printf("1 %s\n", message);
            } else {
                fdsc_cueing_reset(&state);
                printf("0\n");
            }
        } else if (strcmp(command, "step") == 0) {
            for (i = 0; i < 6; i++) if (scanf("%la", &inputs[i]) != 1) return 2;
            for (i = 0; i < FDSC_CUEING_PREVIEW_SIZE; i++) if (scanf("%la", &preview[i]) != 1) return 2;
            if (scanf("%la", &dt) != 1) return 2;
            saved = state;
            if (fdsc_cueing_step(core, &state, inputs, preview, dt, message, sizeof message) != 0) {
                state = saved;
                printf("1 %s\n", message);
            } else {
                printf("0");
                for (i = 0; i < FDSC_CUEING_OUTPUTS; i++) printf(" %a", state.outputs[i]);
                for (i = 0; i < FDSC_CUEING_FLAGS; i++) printf(" %d", state.flags[i]);
                printf("\n");
            }
        } else {
            return 3;
        }
    }
    free(core);
    return 0;
}
"""


def test_sanitizers_on_the_cueing(tmp_path: Path) -> None:
    """Every algorithm on a lane change and on random inputs under -fsanitize=address,undefined."""
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER_SOURCE)
    executable = tmp_path / "driver"
    includes = [f"-I{ROOT / i}" for i in INCLUDES]
    command = ["gcc", *CFLAGS, *SANITIZE, *includes, "-o", str(executable), str(driver)]
    subprocess.run(
        [*command, *(str(ROOT / s) for s in SOURCES), "-lm"], check=True, capture_output=True, text=True
    )
    rng = random.Random(68)
    commands: list[str] = []
    expected: list[str] = []
    steps_done = 0
    runs = [(CueingSettings(algorithm=a), vehicle_steps(0)[::10][:600]) for a in (0, 1, 2)]
    for algorithm in (0, 1, 0, 1, 2):
        settings = CueingSettings(**random_settings(rng, algorithm))
        steps = []
        for _ in range(150):
            inputs, preview = random_inputs(rng, rng.choice([0.2, 1.0, 3.0]))
            steps.append((inputs, preview, rng.choice([0.01, 0.02, 1e300])))
        runs.append((settings, steps))
    for settings, steps in runs:
        commands.append(
            f"settings {settings.algorithm} {settings.mpc_iterations} {int(settings.use_preview)} "
            + " ".join(float.hex(float(getattr(settings, n))) for n in REAL_FIELDS)
        )
        expected.append("0")
        python = CueingCore(settings)
        for inputs, preview, dt in steps:
            commands.append("step " + " ".join(float.hex(float(v)) for v in [*inputs, *preview, dt]))
            before = python.get_state()
            _, error = _python(python.step, list(inputs), list(preview), dt)
            if error:
                python.set_state(before)
                expected.append(f"1 {error}")
                continue
            steps_done += 1
            expected.append(
                "0 "
                + " ".join(float.hex(v) for v in python.outputs())
                + " "
                + " ".join(str(int(f)) for f in python.flags())
            )
    result = subprocess.run(
        [str(executable)], input="\n".join(commands) + "\n", capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    assert len(lines) == len(expected)
    for got, want in zip(lines, expected):
        assert _same_numbers(got, want), (got[:200], want[:200])
    assert steps_done > 2000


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
        if _bytes([fx]) != _bytes([fy]):
            return False
    return True
