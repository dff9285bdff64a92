"""The controller's C cores (controller_fmu/native fuzzy, robot, dsc) against the Python cores, bit for bit.

Fuzzy memberships and outputs, channel and gain checks, DSC evaluations for both nominal models with and
without the fuzzy term, closed filter sequences over many evaluate/advance/step calls, the slave's
initialize/step logic and its messages; and the same workload under ASan and UBSan through a small C
driver. Floats are compared as packed bytes, so -0.0 against 0.0 and NaN payloads count as differences.
"""

from __future__ import annotations

import ctypes
import math
import random
import struct
import subprocess
from pathlib import Path
from types import SimpleNamespace

import pytest
from native_helpers import CFLAGS, ROOT, SANITIZE, compile_shared, load

from controller_fmu import fuzzy
from controller_fmu.dsc import DSCController, DSCGains, reference_to_joint_space
from controller_fmu.fuzzy import FuzzyChannel, channels_from_values, fuzzy_output, memberships
from controller_fmu.fuzzy_dsc_controller_fmu import FuzzyDSCController
from plant_fmu.parameters import ROBOT_FIELDS, PlatformParameters

SOURCES = [
    "controller_fmu/native/fuzzy.c",
    "controller_fmu/native/robot.c",
    "controller_fmu/native/dsc_core.c",
    "controller_fmu/native/dsc.c",
    "controller_fmu/native/observer_dsc.c",
    "fmu_support/native/common/fdsc_message.c",
    "fmu_support/native/fdsc_repr.c",
    "fmu_support/native/common/kinematics.c",
    "plant_fmu/native/dynamics_generated.c",
]
INCLUDES = ["controller_fmu/native", "plant_fmu/native", "fmu_support/native/common", "fmu_support/native"]
N_RANDOM = 1500
MESSAGE_SIZE = 1024

d = ctypes.c_double
c_double_p = ctypes.POINTER(ctypes.c_double)
GAIN_FIELDS = ("k1", "tau", "k2", "rho", "eps")
CHANNEL_FIELDS = ("delta", "N_offset", "N_slope", "Z_offset", "Z_slope", "P_offset", "P_slope")
FUZZY_NAMES = [name for name, _, _, _ in fuzzy.fuzzy_parameter_table()]


class Channel(ctypes.Structure):
    _fields_ = [(name, d) for name in CHANNEL_FIELDS]


class Gains(ctypes.Structure):
    _fields_ = [(name, d) for name in GAIN_FIELDS]


class Robot(ctypes.Structure):
    _fields_ = [(name, d) for name in ROBOT_FIELDS]


class Parameters(ctypes.Structure):
    _fields_ = [
        ("use_fuzzy", ctypes.c_int),
        ("gains", Gains),
        ("delta_l", d),
        ("delta_gamma", d),
        ("coefficients", d * 24),
        ("nominal_model", ctypes.c_int),
        ("robot", Robot),
        ("F_max", d),
        ("tau_max", d),
        ("control_law", ctypes.c_int),
        ("observer_bandwidth_l", d),
        ("observer_bandwidth_gamma", d),
    ]


class Controller(ctypes.Structure):
    _fields_ = [
        ("robot", Robot),
        ("gains", Gains),
        ("channels", Channel * 4),
        ("use_fuzzy", ctypes.c_int),
        ("nominal_model", ctypes.c_int),
        ("F_max", d),
        ("tau_max", d),
        ("M0", (d * 4) * 4),
        ("D0", d * 4),
        ("P", d * 16),
        ("control_law", ctypes.c_int),
        ("bandwidth", d * 4),
    ]


class State(ctypes.Structure):
    _fields_ = [
        ("initialized", ctypes.c_int),
        ("x2d", d * 4),
        ("xbar2", d * 4),
        ("observer", ctypes.c_int),
        ("z", d * 4),
        ("z_base", d * 4),
        ("z_rate", d * 4),
    ]


OUTPUT_VECTORS = ("u_unsaturated", "u", "e1", "e2", "F_ff", "xbar2", "x2d", "dx2d")


class Output(ctypes.Structure):
    _fields_ = [(name, d * 4) for name in OUTPUT_VECTORS] + [
        ("saturated", ctypes.c_int * 4),
        ("s", d * 4),
        ("d_hat", d * 4),
    ]


LAYOUT_SOURCE = r"""
#include <stddef.h>
#include "dsc.h"
#define F(type, field) offsetof(type, field)
static const size_t LAYOUT[] = {
    sizeof(FdscFuzzyChannel), sizeof(FdscDscGains), sizeof(FdscRobot), sizeof(FdscDscParameters),
    sizeof(FdscDscController), sizeof(FdscDscState), sizeof(FdscDscOutput),
    F(FdscDscParameters, gains), F(FdscDscParameters, coefficients), F(FdscDscParameters, nominal_model),
    F(FdscDscParameters, robot), F(FdscDscParameters, tau_max), F(FdscDscController, channels),
    F(FdscDscController, use_fuzzy), F(FdscDscController, M0), F(FdscDscController, P),
    F(FdscDscState, x2d), F(FdscDscState, xbar2), F(FdscDscOutput, dx2d), F(FdscDscOutput, saturated),
    F(FdscRobot, g), F(FdscFuzzyChannel, P_slope)};
size_t fdsc_test_layout(int i) { return i < (int)(sizeof LAYOUT / sizeof LAYOUT[0]) ? LAYOUT[i] : 0; }
"""

CTYPES_LAYOUT = [
    ctypes.sizeof(Channel),
    ctypes.sizeof(Gains),
    ctypes.sizeof(Robot),
    ctypes.sizeof(Parameters),
    ctypes.sizeof(Controller),
    ctypes.sizeof(State),
    ctypes.sizeof(Output),
    Parameters.gains.offset,
    Parameters.coefficients.offset,
    Parameters.nominal_model.offset,
    Parameters.robot.offset,
    Parameters.tau_max.offset,
    Controller.channels.offset,
    Controller.use_fuzzy.offset,
    Controller.M0.offset,
    Controller.P.offset,
    State.x2d.offset,
    State.xbar2.offset,
    Output.dx2d.offset,
    Output.saturated.offset,
    Robot.g.offset,
    Channel.P_slope.offset,
]


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("nctrl")
    layout = out / "layout.c"
    layout.write_text(LAYOUT_SOURCE)
    library = load(compile_shared([*SOURCES, layout], "nctrl", INCLUDES))
    s, sz = ctypes.c_char_p, ctypes.c_size_t
    signatures = {
        "fdsc_fuzzy_memberships": (ctypes.c_int, (d, d, c_double_p, s, sz)),
        "fdsc_fuzzy_output": (ctypes.c_int, (ctypes.POINTER(Channel), d, c_double_p, s, sz)),
        "fdsc_fuzzy_channel_validate": (ctypes.c_int, (ctypes.POINTER(Channel), s, sz)),
        "fdsc_fuzzy_channels_from_values": (ctypes.c_int, (c_double_p, d, d, ctypes.POINTER(Channel), s, sz)),
        "fdsc_fuzzy_default_channels": (ctypes.c_int, (d, d, ctypes.POINTER(Channel), s, sz)),
        "fdsc_fuzzy_default_coefficients": (None, (c_double_p,)),
        "fdsc_fuzzy_parameter_name": (ctypes.c_char_p, (ctypes.c_int,)),
        "fdsc_fuzzy_parameter_index": (ctypes.c_int, (s,)),
        "fdsc_fuzzy_check_parameter_name": (ctypes.c_int, (s, s, sz)),
        "fdsc_robot_validate": (ctypes.c_int, (ctypes.POINTER(Robot), s, sz)),
        "fdsc_robot_defaults": (None, (ctypes.POINTER(Robot),)),
        "fdsc_dsc_gains_validate": (ctypes.c_int, (ctypes.POINTER(Gains), s, sz)),
        "fdsc_dsc_k2_effective": (d, (ctypes.POINTER(Gains),)),
        "fdsc_dsc_parameters_defaults": (None, (ctypes.POINTER(Parameters),)),
        "fdsc_dsc_init": (ctypes.c_int, (ctypes.POINTER(Controller), ctypes.POINTER(Parameters), s, sz)),
        "fdsc_dsc_reset": (None, (ctypes.POINTER(State),)),
        "fdsc_dsc_evaluate": (
            ctypes.c_int,
            (
                ctypes.POINTER(Controller),
                ctypes.POINTER(State),
                c_double_p,
                c_double_p,
                c_double_p,
                c_double_p,
                ctypes.POINTER(Output),
                s,
                sz,
            ),
        ),
        "fdsc_dsc_evaluate_inputs": (
            ctypes.c_int,
            (ctypes.POINTER(Controller), ctypes.POINTER(State), c_double_p, ctypes.POINTER(Output), s, sz),
        ),
        "fdsc_dsc_reference_to_joint_space": (
            ctypes.c_int,
            (ctypes.POINTER(Robot), c_double_p, c_double_p, c_double_p, c_double_p, s, sz),
        ),
        "fdsc_dsc_output_values": (None, (ctypes.POINTER(Output), c_double_p)),
        "fdsc_dsc_advance": (ctypes.c_int, (ctypes.POINTER(Controller), ctypes.POINTER(State), d, s, sz)),
        "fdsc_dsc_step": (ctypes.c_int, (ctypes.POINTER(Controller), ctypes.POINTER(State), d, s, sz)),
        "fdsc_test_layout": (ctypes.c_size_t, (ctypes.c_int,)),
    }
    for name, (restype, argtypes) in signatures.items():
        function = getattr(library, name)
        function.restype = restype
        function.argtypes = argtypes
    return library


def _bytes(values) -> bytes:
    values = [float(v) for v in values]
    return struct.pack(f"<{len(values)}d", *values)


def _vec(values) -> ctypes.Array:
    return (d * len(values))(*values)


def _message() -> ctypes.Array:
    return ctypes.create_string_buffer(MESSAGE_SIZE)


def evaluate_inputs(core: DSCController, pose, rates, q, dq):
    """The slave's refresh_outputs: reference to joint space, then the law."""
    return core.evaluate(*reference_to_joint_space(core.params, pose, rates), q, dq)


def _python_error(function, *args) -> tuple[object, str | None]:
    """(result, None) or (None, str(exception)) of function(*args)."""
    try:
        return function(*args), None
    except (ValueError, TypeError, OverflowError, ZeroDivisionError) as exc:
        return None, str(exc)


# ------------------------------------------------------------------------------------------ random values

SPECIAL = [0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 5e-324, 1e300, -1e300, math.inf, -math.inf, math.nan]


def rough(rng: random.Random, scale: float = 1.0, special: float = 0.05) -> float:
    """A number around scale, sometimes an edge value (zero, subnormal, huge, inf, nan)."""
    if rng.random() < special:
        return rng.choice(SPECIAL)
    return rng.choice([1.0, -1.0]) * scale * 10.0 ** rng.uniform(-3.0, 1.0)


def random_robot(rng: random.Random) -> dict[str, float]:
    a = rng.uniform(0.3, 0.8)
    l_min = rng.uniform(0.1, 0.3)
    l_max = l_min + rng.uniform(0.3, 0.6)
    return {
        "a": a,
        "l0": rng.uniform(l_min, l_max),
        "l_min": l_min,
        "l_max": l_max,
        "m_p": rng.uniform(5.0, 80.0),
        "m_2": rng.uniform(1.0, 20.0),
        "m_dc": rng.choice([0.0, rng.uniform(0.0, 5.0)]),
        "I_px": rng.uniform(0.5, 10.0),
        "I_py": rng.uniform(0.5, 10.0),
        "I_pz": rng.uniform(0.5, 15.0),
        "I_gamma0": rng.uniform(5.0, 100.0),
        "g": rng.choice([0.0, 9.8, rng.uniform(1.0, 20.0)]),
    }


def random_gains(rng: random.Random) -> dict[str, float]:
    return {
        "k1": rng.uniform(0.5, 10.0),
        "tau": rng.uniform(0.005, 0.2),
        "k2": rng.choice([0.0, rng.uniform(0.0, 100.0)]),
        "rho": rng.choice([0.0, rng.uniform(0.0, 10.0)]),
        "eps": rng.uniform(0.05, 2.0),
    }


def random_coefficients(rng: random.Random) -> list[float]:
    defaults = [default for _, default, _, _ in fuzzy.fuzzy_parameter_table()]
    return [v if rng.random() < 0.5 else rng.uniform(-3000.0, 3000.0) for v in defaults]


def random_parameters(rng: random.Random) -> dict:
    return {
        "use_fuzzy": rng.random() < 0.6,
        "gains": random_gains(rng),
        "delta_l": rng.uniform(0.001, 0.05),
        "delta_gamma": rng.uniform(0.002, 0.1),
        "coefficients": random_coefficients(rng),
        "nominal_model": rng.choice([0, 1]),
        "robot": random_robot(rng),
        "F_max": rng.choice([2000.0, rng.uniform(50.0, 5000.0)]),
        "tau_max": rng.choice([300.0, rng.uniform(10.0, 1000.0)]),
    }


def c_parameters(p: dict) -> Parameters:
    out = Parameters()
    out.use_fuzzy = int(p["use_fuzzy"])
    for name in GAIN_FIELDS:
        setattr(out.gains, name, p["gains"][name])
    out.delta_l = p["delta_l"]
    out.delta_gamma = p["delta_gamma"]
    out.coefficients[:] = p["coefficients"]
    out.nominal_model = p["nominal_model"]
    for name in ROBOT_FIELDS:
        setattr(out.robot, name, p["robot"][name])
    out.F_max = p["F_max"]
    out.tau_max = p["tau_max"]
    out.control_law = 0  # the paper law (the observer DSC: tests/test_native_law.py)
    out.observer_bandwidth_l = out.observer_bandwidth_gamma = 40.0
    return out


def python_controller(p: dict) -> DSCController:
    """The slave's initialize_model on the same values (raises as it does)."""
    params = PlatformParameters(**p["robot"]).without_person()
    gains = DSCGains(**p["gains"])
    channels = channels_from_values(dict(zip(FUZZY_NAMES, p["coefficients"])), p["delta_l"], p["delta_gamma"])
    return DSCController(
        params,
        gains,
        channels,
        use_fuzzy=bool(p["use_fuzzy"]),
        nominal_model=int(p["nominal_model"]),
        F_max=p["F_max"],
        tau_max=p["tau_max"],
    )


def c_controller(lib: ctypes.CDLL, p: dict) -> Controller:
    controller = Controller()
    message = _message()
    assert (
        lib.fdsc_dsc_init(ctypes.byref(controller), ctypes.byref(c_parameters(p)), message, MESSAGE_SIZE) == 0
    ), message.value
    return controller


def random_joint_state(
    rng: random.Random, robot: dict, wild: float = 0.03
) -> tuple[list[float], list[float]]:
    """q inside (mostly) the stroke, dq of a few m/s; sometimes legs that describe no pose or odd values."""
    if rng.random() < wild:
        q = [rough(rng, 0.5) for _ in range(4)]
    else:
        q = [rng.uniform(robot["l_min"], robot["l_max"]) for _ in range(3)] + [rng.uniform(-3.0, 3.0)]
    dq = [rng.uniform(-2.0, 2.0) if rng.random() > wild else rough(rng, 1.0) for _ in range(4)]
    return q, dq


def random_pose(rng: random.Random, wild: float = 0.03) -> tuple[list[float], list[float]]:
    pose = [rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(-1.0, 1.0)]
    rates = [rng.uniform(-0.5, 0.5) for _ in range(4)]
    if rng.random() < wild:
        pose[rng.randrange(4)] = rough(rng, 0.1, special=0.5)
    if rng.random() < wild:
        rates[rng.randrange(4)] = rough(rng, 0.1, special=0.5)
    return pose, rates


# ------------------------------------------------------------------------------------------ layout, fuzzy


def test_struct_layout_matches_the_header(lib: ctypes.CDLL) -> None:
    assert [lib.fdsc_test_layout(i) for i in range(len(CTYPES_LAYOUT))] == CTYPES_LAYOUT


def test_memberships_and_outputs_bit_identical(lib: ctypes.CDLL) -> None:
    rng = random.Random(11)
    mu = _vec([0.0] * 3)
    out = _vec([0.0])
    message = _message()
    count = 0
    for _ in range(4000):
        delta = rng.choice([rng.uniform(1e-4, 0.1), rough(rng, 0.01, special=0.1)])
        x = rng.choice(
            [rng.uniform(-2.0, 2.0) * delta, delta, -delta, 0.0, -0.0, rough(rng, 0.01, special=0.2)]
        )
        expected, error = _python_error(memberships, x, delta)
        status = lib.fdsc_fuzzy_memberships(x, delta, mu, message, MESSAGE_SIZE)
        if error is None:
            assert status == 0 and _bytes(mu) == _bytes(expected), (x, delta)
            count += 1
        else:
            assert status == 1 and message.value.decode() == error
        coefficients = [rough(rng, 1000.0, special=0.02) for _ in range(6)]
        values = [delta, *coefficients]
        channel = Channel(*values)
        python_channel, channel_error = _python_error(FuzzyChannel, *values)
        status = lib.fdsc_fuzzy_channel_validate(ctypes.byref(channel), message, MESSAGE_SIZE)
        assert (status, message.value.decode() if status else None) == (
            int(channel_error is not None),
            channel_error,
        )
        if python_channel is None:
            python_channel = SimpleNamespace(**dict(zip(CHANNEL_FIELDS, values)))
        expected, error = _python_error(fuzzy_output, python_channel, x)
        status = lib.fdsc_fuzzy_output(ctypes.byref(channel), x, out, message, MESSAGE_SIZE)
        if error is None:
            assert status == 0 and _bytes(out) == _bytes([expected]), (values, x)
        else:
            assert status == 1 and message.value.decode() == error
    assert count > 1000


def test_channels_from_values_and_defaults(lib: ctypes.CDLL) -> None:
    rng = random.Random(12)
    channels = (Channel * 4)()
    message = _message()
    defaults = _vec([0.0] * 24)
    lib.fdsc_fuzzy_default_coefficients(defaults)
    assert list(defaults) == [default for _, default, _, _ in fuzzy.fuzzy_parameter_table()]
    assert [lib.fdsc_fuzzy_parameter_name(i).decode() for i in range(24)] == FUZZY_NAMES
    assert lib.fdsc_fuzzy_parameter_name(24) is None and lib.fdsc_fuzzy_parameter_name(-1) is None
    for i, name in enumerate(FUZZY_NAMES):
        assert lib.fdsc_fuzzy_parameter_index(name.encode()) == i
    failures = 0
    for _ in range(1500):
        coefficients = random_coefficients(rng)
        if rng.random() < 0.3:
            coefficients[rng.randrange(24)] = rng.choice([math.nan, math.inf, -math.inf])
        delta_l = rng.choice([0.01, rng.uniform(1e-4, 0.1), 0.0, -0.01, math.nan, math.inf])
        delta_gamma = rng.choice([0.02, rng.uniform(1e-4, 0.1), 0.0, -1.0, math.nan])
        expected, error = _python_error(
            channels_from_values, dict(zip(FUZZY_NAMES, coefficients)), delta_l, delta_gamma
        )
        status = lib.fdsc_fuzzy_channels_from_values(
            _vec(coefficients), delta_l, delta_gamma, channels, message, MESSAGE_SIZE
        )
        if error is None:
            assert status == 0
            for c, py in zip(channels, expected):
                assert _bytes(getattr(c, f) for f in CHANNEL_FIELDS) == _bytes(
                    getattr(py, f) for f in CHANNEL_FIELDS
                )
        else:
            failures += 1
            assert status == 1 and message.value.decode() == error
        expected, error = _python_error(fuzzy.default_channels, delta_l, delta_gamma)
        status = lib.fdsc_fuzzy_default_channels(delta_l, delta_gamma, channels, message, MESSAGE_SIZE)
        if error is None:
            assert status == 0
            assert [tuple(getattr(c, f) for f in CHANNEL_FIELDS) for c in channels] == [
                tuple(getattr(py, f) for f in CHANNEL_FIELDS) for py in expected
            ]
        else:
            assert status == 1 and message.value.decode() == error
    assert failures > 300


@pytest.mark.parametrize(
    "name",
    ["ff5_N_offset", "ff1_N_offsets", "ff1_X_slope", "ff0", "ff9_'q", "ffx", "ff", "ff1_N_offset", "k1"],
)
def test_unknown_fuzzy_parameter_names(lib: ctypes.CDLL, name: str) -> None:
    message = _message()
    _, error = _python_error(channels_from_values, {name: 1.0})
    status = lib.fdsc_fuzzy_check_parameter_name(name.encode(), message, MESSAGE_SIZE)
    assert (status, message.value.decode() if status else None) == (int(error is not None), error)


# ------------------------------------------------------------------------------------------ parameters


def _mutate(rng: random.Random, p: dict) -> dict:
    """p with one value made invalid (or odd but valid)."""
    bad = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e308, 5e-324]
    p = {k: (dict(v) if isinstance(v, dict) else list(v) if isinstance(v, list) else v) for k, v in p.items()}
    where = rng.choice(["robot", "robot", "gains", "coefficients", "delta", "nominal", "limits", "stroke"])
    if where == "robot":
        p["robot"][rng.choice(ROBOT_FIELDS)] = rng.choice(bad)
    elif where == "gains":
        p["gains"][rng.choice(GAIN_FIELDS)] = rng.choice(bad)
    elif where == "coefficients":
        p["coefficients"][rng.randrange(24)] = rng.choice(bad)
    elif where == "delta":
        p[rng.choice(["delta_l", "delta_gamma"])] = rng.choice(bad)
    elif where == "nominal":
        p["nominal_model"] = rng.choice([-1, 2, 7, 1, 0])
    elif where == "limits":
        p[rng.choice(["F_max", "tau_max"])] = rng.choice(bad)
    else:
        robot = p["robot"]
        choice = rng.randrange(3)
        if choice == 0:
            robot["l_min"], robot["l_max"] = robot["l_max"], robot["l_min"]
        elif choice == 1:
            robot["l0"] = robot["l_max"] + rng.choice([1e-9, 0.1])
        else:
            robot["a"] = (robot["l_max"] - robot["l_min"]) / (2.0 * math.sqrt(3.0)) * rng.choice([0.5, 1.0])
    return p


def test_initialization_checks_and_messages(lib: ctypes.CDLL) -> None:
    rng = random.Random(13)
    message = _message()
    failures = 0
    for _ in range(2000):
        p = _mutate(rng, random_parameters(rng))
        expected, error = _python_error(python_controller, p)
        controller = Controller()
        status = lib.fdsc_dsc_init(
            ctypes.byref(controller), ctypes.byref(c_parameters(p)), message, MESSAGE_SIZE
        )
        if error is None:
            assert status == 0, message.value
            assert _bytes(v for row in controller.M0 for v in row) == _bytes(
                v for row in expected._M0 for v in row
            )
            assert _bytes(controller.D0) == _bytes(expected._D0)
            assert lib.fdsc_dsc_k2_effective(ctypes.byref(controller.gains)) == expected.gains.k2_effective
        else:
            failures += 1
            assert status == 1 and message.value.decode() == error, p
    assert failures > 800
    defaults = Parameters()
    lib.fdsc_dsc_parameters_defaults(ctypes.byref(defaults))
    python_defaults = FuzzyDSCController.table
    for variable in python_defaults.variables:
        if variable.causality != "parameter":
            continue
        name = variable.name
        if name in GAIN_FIELDS:
            value = getattr(defaults.gains, name)
        elif name in ROBOT_FIELDS:
            value = getattr(defaults.robot, name)
        elif name in FUZZY_NAMES:
            value = defaults.coefficients[FUZZY_NAMES.index(name)]
        else:
            value = getattr(defaults, name)
        assert value == variable.start, name


# ------------------------------------------------------------------------------------------ evaluate


def _compare_output(out: Output, expected) -> None:
    for name in OUTPUT_VECTORS:
        assert _bytes(getattr(out, name)) == _bytes(getattr(expected, name)), name
    assert [bool(s) for s in out.saturated] == list(expected.saturated)


def _compare_state(state: State, core: DSCController) -> None:
    py = core.get_state()
    assert bool(state.initialized) == py["initialized"]
    if py["initialized"]:
        assert _bytes(state.x2d) == _bytes(py["x2d"])
        assert _bytes(state.xbar2) == _bytes(py["xbar2"])


@pytest.mark.parametrize(("nominal_model", "use_fuzzy"), [(0, True), (0, False), (1, True), (1, False)])
def test_evaluate_bit_identical(lib: ctypes.CDLL, nominal_model: int, use_fuzzy: bool) -> None:
    rng = random.Random(100 + 2 * nominal_model + use_fuzzy)
    message = _message()
    out = Output()
    evaluated = 0
    for case in range(N_RANDOM):
        p = random_parameters(rng)
        p["nominal_model"], p["use_fuzzy"] = nominal_model, use_fuzzy
        if case % 3 == 0:  # small limits: saturation in both directions
            p["F_max"], p["tau_max"] = rng.uniform(1.0, 100.0), rng.uniform(0.1, 10.0)
        core = python_controller(p)
        controller = c_controller(lib, p)
        state = State()
        lib.fdsc_dsc_reset(ctypes.byref(state))
        for _ in range(2):  # first call starts the filter, second uses it
            q, dq = random_joint_state(rng, p["robot"])
            q_ref, dq_ref = random_joint_state(rng, p["robot"], wild=0.0)
            if rng.random() < 0.02:
                rng.choice([q_ref, dq_ref, q, dq])[rng.randrange(4)] = rng.choice([math.nan, math.inf])
            expected, error = _python_error(core.evaluate, q_ref, dq_ref, q, dq)
            status = lib.fdsc_dsc_evaluate(
                ctypes.byref(controller),
                ctypes.byref(state),
                _vec(q_ref),
                _vec(dq_ref),
                _vec(q),
                _vec(dq),
                ctypes.byref(out),
                message,
                MESSAGE_SIZE,
            )
            if error is None:
                assert status == 0, message.value
                _compare_output(out, expected)
                evaluated += 1
            else:
                assert status == 1 and message.value.decode() == error
            _compare_state(state, core)
    assert evaluated > 2 * N_RANDOM * 0.9


def test_saturation_mirrors_python_min_max(lib: ctypes.CDLL) -> None:
    """Commands far beyond the limits, exactly at them, and NaN (inf - inf) are clipped as Python clips."""
    message = _message()
    out = Output()
    p = random_parameters(random.Random(5))
    p.update(nominal_model=0, use_fuzzy=False, gains=DSCGains().__dict__)
    core = python_controller(p)
    controller = c_controller(lib, p)
    q_ref = [p["robot"]["l0"]] * 3 + [0.0]
    seen_nan = False
    for dq in ([1e308, -1e308, 0.0, 1e308], [1e3, -1e3, 1e-3, -1e3], [0.0, 0.0, 0.0, 0.0]):
        state = State()
        core.reset()
        expected = core.evaluate(q_ref, [0.0] * 4, q_ref, dq)
        assert (
            lib.fdsc_dsc_evaluate(
                ctypes.byref(controller),
                ctypes.byref(state),
                _vec(q_ref),
                _vec([0.0] * 4),
                _vec(q_ref),
                _vec(dq),
                ctypes.byref(out),
                message,
                MESSAGE_SIZE,
            )
            == 0
        )
        _compare_output(out, expected)
        seen_nan = seen_nan or any(math.isnan(v) for v in expected.u_unsaturated)
    assert seen_nan  # inf - inf in M bracket: Python's min/max give the limit, and so does the C


def test_closed_filter_sequences(lib: ctypes.CDLL) -> None:
    """Many evaluate/advance/step/reset calls in a row: outputs, states and refusals stay identical."""
    rng = random.Random(14)
    message = _message()
    out = Output()
    steps = 0
    for _ in range(90):
        p = random_parameters(rng)
        core = python_controller(p)
        controller = c_controller(lib, p)
        state = State()
        q, dq = random_joint_state(rng, p["robot"], wild=0.0)
        for _ in range(150):
            action = rng.random()
            if action < 0.02:
                core.reset()
                lib.fdsc_dsc_reset(ctypes.byref(state))
            elif action < 0.55:
                q = [v + rng.uniform(-0.002, 0.002) for v in q]
                dq = [v + rng.uniform(-0.05, 0.05) for v in dq]
                pose, rates = random_pose(rng, wild=0.01)
                inputs = [*pose, *rates, *q, *dq]
                expected, error = _python_error(evaluate_inputs, core, pose, rates, q, dq)
                status = lib.fdsc_dsc_evaluate_inputs(
                    ctypes.byref(controller),
                    ctypes.byref(state),
                    _vec(inputs),
                    ctypes.byref(out),
                    message,
                    MESSAGE_SIZE,
                )
                if error is None:
                    assert status == 0, message.value
                    _compare_output(out, expected)
                    values = _vec([0.0] * 16)
                    lib.fdsc_dsc_output_values(ctypes.byref(out), values)
                    assert _bytes(values) == _bytes(
                        [*expected.u, *expected.u_unsaturated, *expected.e1, *expected.F_ff]
                    )
                else:
                    assert status == 1 and message.value.decode() == error
            else:
                tau = p["gains"]["tau"]
                dt = rng.choice(
                    [1e-3, rng.uniform(1e-4, 0.05), 2.0 * tau, 2.0 * tau * (1 - 1e-16), 0.0, -1e-3, math.nan]
                )
                if rng.random() < 0.5:
                    _, error = _python_error(core.advance, dt)
                    status = lib.fdsc_dsc_advance(
                        ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE
                    )
                else:
                    slave = SimpleNamespace(core=core, _inputs_changed=False)
                    _, error = _python_error(FuzzyDSCController.step_model, slave, 0.0, dt)
                    status = lib.fdsc_dsc_step(
                        ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE
                    )
                assert (status, message.value.decode() if status else None) == (int(error is not None), error)
                steps += error is None
            _compare_state(state, core)
    assert steps > 2000


def test_step_refuses_a_filter_state_that_is_not_finite(lib: ctypes.CDLL) -> None:
    message = _message()
    out = Output()
    p = random_parameters(random.Random(6))
    p.update(nominal_model=0)
    core = python_controller(p)
    controller = c_controller(lib, p)
    state = State()
    q = [p["robot"]["l0"]] * 3 + [0.0]
    for dq_ref in ([0.0] * 4, [1e308, -1e308, 0.0, 1.7e308]):
        core.evaluate(q, dq_ref, q, [0.0] * 4)
        assert (
            lib.fdsc_dsc_evaluate(
                ctypes.byref(controller),
                ctypes.byref(state),
                _vec(q),
                _vec(dq_ref),
                _vec(q),
                _vec([0.0] * 4),
                ctypes.byref(out),
                message,
                MESSAGE_SIZE,
            )
            == 0
        )
    # x2d starts at 0, xbar2 near 1e308: dt (xbar2 - x2d)/tau overflows
    slave = SimpleNamespace(core=core, _inputs_changed=False)
    dt = 1.9 * p["gains"]["tau"]
    snapshot = core.snapshot()  # the slave's do_step puts it back when the step is refused
    _, error = _python_error(FuzzyDSCController.step_model, slave, 0.0, dt)
    assert error is not None and error.startswith("the controller state x2d would be [")
    core.restore(snapshot)
    assert lib.fdsc_dsc_step(ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE) == 1
    assert message.value.decode() == error
    _compare_state(state, core)


def test_reference_to_joint_space(lib: ctypes.CDLL) -> None:
    rng = random.Random(15)
    message = _message()
    q_ref, dq_ref = _vec([0.0] * 4), _vec([0.0] * 4)
    for _ in range(2000):
        robot = random_robot(rng)
        pose, rates = random_pose(rng, wild=0.1)
        params = PlatformParameters(**robot).without_person()
        expected, error = _python_error(reference_to_joint_space, params, pose, rates)
        status = lib.fdsc_dsc_reference_to_joint_space(
            ctypes.byref(Robot(*[robot[n] for n in ROBOT_FIELDS])),
            _vec(pose),
            _vec(rates),
            q_ref,
            dq_ref,
            message,
            MESSAGE_SIZE,
        )
        if error is None:
            assert status == 0 and _bytes([*q_ref, *dq_ref]) == _bytes([*expected[0], *expected[1]])
        else:
            assert status == 1 and message.value.decode() == error


# ------------------------------------------------------------------------------------------ sanitizers

DRIVER_SOURCE = r"""
/* Reads parameter sets and calls from stdin, prints every result as hex doubles (ASan/UBSan run). */
#include <stdio.h>
#include <string.h>
#include "dsc.h"

static int read_doubles(double *v, int n) {
    int i;
    for (i = 0; i < n; i++) {
        if (scanf("%la", &v[i]) != 1) return 0;
    }
    return 1;
}

int main(void) {
    char command[16];
    char message[512];
    FdscDscParameters p;
    FdscDscController controller;
    FdscDscState state;
    FdscDscOutput out;
    double values[16];
    int i;
    while (scanf("%15s", command) == 1) {
        int status;
        if (strcmp(command, "init") == 0) {
            double v[FDSC_FUZZY_COEFFICIENTS + 24];
            fdsc_dsc_parameters_defaults(&p);
            if (scanf("%d %d", &p.use_fuzzy, &p.nominal_model) != 2 || !read_doubles(v, 5 + 2 + 24 + 12 + 2))
                return 2;
            p.gains.k1 = v[0]; p.gains.tau = v[1]; p.gains.k2 = v[2]; p.gains.rho = v[3]; p.gains.eps = v[4];
            p.delta_l = v[5]; p.delta_gamma = v[6];
            memcpy(p.coefficients, v + 7, sizeof p.coefficients);
            for (i = 0; i < FDSC_ROBOT_FIELDS; i++) *fdsc_robot_field(&p.robot, i) = v[31 + i];
            p.F_max = v[43]; p.tau_max = v[44];
            status = fdsc_dsc_init(&controller, &p, message, sizeof message);
            fdsc_dsc_reset(&state);
            printf("%d %s\n", status, status ? message : "");
        } else if (strcmp(command, "eval") == 0) {
            double inputs[16];
            if (!read_doubles(inputs, 16)) return 2;
            status = fdsc_dsc_evaluate_inputs(&controller, &state, inputs, &out, message, sizeof message);
            if (status) {
                printf("1 %s\n", message);
            } else {
                fdsc_dsc_output_values(&out, values);
                printf("0");
                for (i = 0; i < 16; i++) printf(" %a", values[i]);
                printf("\n");
            }
        } else if (strcmp(command, "step") == 0) {
            double dt;
            if (!read_doubles(&dt, 1)) return 2;
            status = fdsc_dsc_step(&controller, &state, dt, message, sizeof message);
            printf("%d", status);
            for (i = 0; i < 4; i++) printf(" %a", state.x2d[i]);
            printf(" %s\n", status ? message : "");
        } else {
            return 3;
        }
    }
    return 0;
}
"""


def _hex(x: float) -> str:
    return float.hex(x)


def test_sanitizers_on_random_sequences(tmp_path: Path) -> None:
    """The cores under -fsanitize=address,undefined: 0 findings, and the same numbers as Python."""
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER_SOURCE)
    executable = tmp_path / "driver"
    includes = [f"-I{ROOT / i}" for i in INCLUDES]
    subprocess.run(
        [
            "gcc",
            *CFLAGS,
            *SANITIZE,
            *includes,
            "-o",
            str(executable),
            str(driver),
            *(str(ROOT / s) for s in SOURCES),
            "-lm",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    rng = random.Random(16)
    commands: list[str] = []
    expected: list[str] = []
    cases = 0
    for _ in range(120):
        p = random_parameters(rng)
        if rng.random() < 0.2:
            p = _mutate(rng, p)
        flat = [*(p["gains"][n] for n in GAIN_FIELDS), p["delta_l"], p["delta_gamma"], *p["coefficients"]]
        flat += [p["robot"][n] for n in ROBOT_FIELDS] + [p["F_max"], p["tau_max"]]
        commands.append(f"init {int(p['use_fuzzy'])} {p['nominal_model']} " + " ".join(map(_hex, flat)))
        core, error = _python_error(python_controller, p)
        expected.append(f"1 {error}" if error else "0 ")
        if core is None:
            continue
        q, dq = random_joint_state(rng, p["robot"], wild=0.0)
        slave = SimpleNamespace(core=core, _inputs_changed=False)
        for _ in range(40):
            pose, rates = random_pose(rng, wild=0.02)
            inputs = [*pose, *rates, *q, *dq]
            commands.append("eval " + " ".join(map(_hex, inputs)))
            out, error = _python_error(evaluate_inputs, core, pose, rates, q, dq)
            if error:
                expected.append(f"1 {error}")
            else:
                cases += 1
                values = [*out.u, *out.u_unsaturated, *out.e1, *out.F_ff]
                expected.append("0 " + " ".join(_hex(v) for v in values))
            dt = rng.choice([1e-3, 5e-3, 2.0 * p["gains"]["tau"], 0.0])
            commands.append(f"step {_hex(dt)}")
            _, error = _python_error(FuzzyDSCController.step_model, slave, 0.0, dt)
            state = core.get_state()["x2d"]
            expected.append(
                f"{int(error is not None)} " + " ".join(_hex(v) for v in state) + f" {error or ''}"
            )
    result = subprocess.run(
        [str(executable)], input="\n".join(commands) + "\n", capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    assert len(lines) == len(expected)
    for got, want in zip(lines, expected):
        assert _same_numbers(got, want), (got, want)
    assert cases > 2000


def _same_numbers(got: str, want: str) -> bool:
    """Lines equal field by field, hex floats compared by value bits (C's %a and float.hex differ in form)."""
    a, b = got.rstrip().split(" "), want.rstrip().split(" ")
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x == y:
            continue
        try:
            fx = float.fromhex(x) if "0x" in x else float(x)
            fy = float.fromhex(y) if "0x" in y else float(y)
        except ValueError:
            return False
        if struct.pack("<d", fx) != struct.pack("<d", fy) and not (math.isnan(fx) and math.isnan(fy)):
            return False
    return True
