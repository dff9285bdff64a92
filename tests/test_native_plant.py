"""The plant's C core (plant_fmu/native) against the Python core, bit for bit (glibc, no FP contraction).

Kinematics and the generated model terms on random states; the simulator (platform.c) on derivatives,
closed-loop trajectories with the integrator's counters, end stops, failures and parameter validation.
Floats are compared as packed bytes, so -0.0 against 0.0 and NaN payloads count as differences.
"""

from __future__ import annotations

import ctypes
import dataclasses
import locale
import math
import os
import random
import shutil
import struct
import subprocess
from pathlib import Path

import pytest
from native_helpers import CFLAGS, ROOT, SANITIZE, compile_shared, load

from fmu_support import kinematics
from plant_fmu import dynamics, dynamics_generated
from plant_fmu.dynamics import pack_parameters, pack_robot_parameters
from plant_fmu.integrator import IntegrationError
from plant_fmu.parameters import PlatformParameters
from plant_fmu.platform import IntegratorSettings, PlatformSimulator

NATIVE = "plant_fmu/native"
SOURCES = [
    "fmu_support/native/common/kinematics.c",
    f"{NATIVE}/dynamics_generated.c",
    f"{NATIVE}/platform.c",
    f"{NATIVE}/noise.c",
    "fmu_support/native/fdsc_repr.c",
]
INCLUDES = [NATIVE, "fmu_support/native/common", "fmu_support/native"]
N_RANDOM = 2000
MESSAGE_SIZE = 512

c_double_p = ctypes.POINTER(ctypes.c_double)
d = ctypes.c_double


class Params(ctypes.Structure):
    """FdscPlatformParameters: the fields of PlatformParameters, same order."""

    _fields_ = [(f.name, d) for f in dataclasses.fields(PlatformParameters)]


class Settings(ctypes.Structure):
    """FdscIntegratorSettings."""

    _fields_ = [("rtol", d), ("atol", d), ("integrator", ctypes.c_int), ("max_steps", ctypes.c_int)]


class GaussianSource(ctypes.Structure):
    """FdscGaussianSource (the sensor-noise generator; tests/test_native_noise.py)."""

    _fields_ = [("s", ctypes.c_uint64 * 4), ("has_spare", ctypes.c_int), ("spare", d)]


class MeasurementNoise(ctypes.Structure):
    """FdscMeasurementNoise."""

    _fields_ = [(name, d) for name in ("noise_l", "noise_dl", "noise_gamma", "noise_dgamma")] + [
        ("noise_seed", ctypes.c_longlong)
    ]


class State(ctypes.Structure):
    """FdscPlatformState."""

    _fields_ = [
        ("t", d),
        ("y", d * 8),
        ("h", d),
        ("end_stop_hits", ctypes.c_longlong),
        ("in_contact", ctypes.c_int * 3),
        ("force", d * 4),
        ("extra_weight", d),
        ("steps", ctypes.c_longlong),
        ("rejected", ctypes.c_longlong),
        ("model_evaluations", ctypes.c_longlong),
        ("noise", GaussianSource),
    ]


class Platform(ctypes.Structure):
    """FdscPlatform."""

    _fields_ = [
        ("params", Params),
        ("settings", Settings),
        ("packed", d * 16),
        ("state", State),
        ("terms_valid", ctypes.c_int),
        ("terms_key", d * 8),
        ("terms", d * 22),
        ("noise", MeasurementNoise),
        ("noise_deviations", d * 8),
        ("noise_enabled", ctypes.c_int),
    ]


LAYOUT_SHIM = """
#include <stddef.h>
#include "platform.h"
size_t nplant_layout(int which) {
    switch (which) {
    case 0: return sizeof(FdscPlatformParameters);
    case 1: return sizeof(FdscIntegratorSettings);
    case 2: return sizeof(FdscPlatformState);
    case 3: return sizeof(FdscPlatform);
    case 4: return offsetof(FdscPlatform, state);
    case 5: return offsetof(FdscPlatform, terms);
    case 6: return offsetof(FdscPlatformState, force);
    default: return 0;
    }
}
"""


def _bytes(values) -> bytes:
    """Packed bytes of a sequence of floats (bit-exact comparison)."""
    values = list(values)
    return struct.pack(f"<{len(values)}d", *values)


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    folder = tmp_path_factory.mktemp("nplant")
    shim = folder / "layout_shim.c"
    shim.write_text(LAYOUT_SHIM, encoding="utf-8")
    library = load(compile_shared([*SOURCES, shim], "nplant", INCLUDES))
    _declare(library)
    return library


def _declare(library: ctypes.CDLL) -> None:
    """argtypes and restype of every function of the native plant core."""
    P = ctypes.POINTER
    text = ctypes.c_char_p
    size = ctypes.c_size_t
    integer = ctypes.c_int
    library.nplant_layout.argtypes = (integer,)
    library.nplant_layout.restype = size
    for name, args in {
        "fdsc_platform_parameters_validate": (P(Params), text, size),
        "fdsc_integrator_settings_validate": (P(Settings), text, size),
        "fdsc_platform_initialize": (
            P(Platform),
            P(Params),
            P(Settings),
            c_double_p,
            c_double_p,
            d,
            text,
            size,
        ),
        "fdsc_platform_check_initial_stroke": (P(Params), c_double_p, text, size),
        "fdsc_platform_setup": (P(Platform), P(Params), P(Settings), c_double_p, c_double_p, d, text, size),
        "fdsc_platform_step": (P(Platform), d, text, size),
        "fdsc_platform_outputs": (P(Platform), c_double_p, text, size),
        "fdsc_platform_pose": (P(Platform), c_double_p, text, size),
        "fdsc_platform_pose_rates": (P(Platform), c_double_p, text, size),
        "fdsc_platform_kinetic_energy": (P(Platform), c_double_p, text, size),
        "fdsc_platform_terms": (P(Platform), c_double_p, c_double_p, text, size),
        "fdsc_platform_person_weight": (P(Platform), d, c_double_p, text, size),
        "fdsc_platform_derivative": (P(Platform), d, c_double_p, c_double_p, text, size),
        "fdsc_solve_spd4": (c_double_p, c_double_p, c_double_p, text, size),
    }.items():
        getattr(library, name).argtypes = args
        getattr(library, name).restype = integer
    for name, args in {
        "fdsc_platform_parameters_default": (P(Params),),
        "fdsc_integrator_settings_default": (P(Settings),),
        "fdsc_platform_pack_parameters": (P(Params), c_double_p),
        "fdsc_platform_set_inputs": (P(Platform), c_double_p, d),
        "fdsc_platform_get_state": (P(Platform), P(State)),
        "fdsc_platform_set_state": (P(Platform), P(State)),
        "fdsc_platform_end_stop_forces": (P(Platform), c_double_p, c_double_p),
    }.items():
        getattr(library, name).argtypes = args
        getattr(library, name).restype = None
    library.fdsc_saturate.argtypes = (d, d)
    library.fdsc_saturate.restype = d
    library.fdsc_platform_parameter_name.argtypes = (integer,)
    library.fdsc_platform_parameter_name.restype = text
    library.fdsc_platform_parameter.argtypes = (P(Params), integer)
    library.fdsc_platform_parameter.restype = c_double_p
    library.fdsc_model_terms.argtypes = (c_double_p, d, d, d, d, d, d, c_double_p)
    library.fdsc_model_terms.restype = None
    library.fdsc_inverse_kinematics.argtypes = (d, d, d, d, d, c_double_p)
    library.fdsc_inverse_kinematics.restype = None
    library.fdsc_inverse_rates.argtypes = (d, d, d, d, d, d, c_double_p)
    library.fdsc_inverse_rates.restype = None
    library.fdsc_forward_kinematics.argtypes = (d, d, d, d, d, c_double_p, ctypes.c_char_p, ctypes.c_size_t)
    library.fdsc_forward_kinematics.restype = ctypes.c_int
    library.fdsc_pose_jacobian.argtypes = (d, d, d, c_double_p)
    library.fdsc_pose_jacobian.restype = None
    library.fdsc_forward_rates.argtypes = (d, d, d, d, d, d, c_double_p)
    library.fdsc_forward_rates.restype = None
    library.fdsc_joint_positions.argtypes = (d, c_double_p)
    library.fdsc_joint_positions.restype = None


def _array(n: int, values=()) -> ctypes.Array:
    return (ctypes.c_double * n)(*values)


def random_parameters(rng: random.Random) -> PlatformParameters:
    """Valid random platform parameters around the defaults, person offsets and inertias included."""
    a = rng.uniform(0.3, 0.8)
    return PlatformParameters(
        a=a,
        m_p=rng.uniform(5.0, 80.0),
        m_2=rng.uniform(1.0, 20.0),
        m_dc=rng.choice([0.0, rng.uniform(0.0, 5.0)]),
        I_px=rng.uniform(0.5, 10.0),
        I_py=rng.uniform(0.5, 10.0),
        I_pz=rng.uniform(0.5, 15.0),
        I_gamma0=rng.uniform(5.0, 100.0),
        g=rng.choice([0.0, 9.8, rng.uniform(1.0, 20.0)]),
        m_h=rng.choice([0.0, rng.uniform(20.0, 150.0)]),
        x_h=rng.choice([0.0, rng.uniform(-a, a)]),
        y_h=rng.choice([0.0, rng.uniform(-a, a)]),
        h_h=rng.uniform(-0.5, 1.5),
        I_hx=rng.uniform(0.0, 12.0),
        I_hy=rng.uniform(0.0, 12.0),
        I_hz=rng.uniform(0.0, 6.0),
    )


def random_rate(rng: random.Random, scale: float) -> float:
    """A rate that is sometimes exactly zero (signed), usually a random value of the given scale."""
    return rng.choice([0.0, -0.0, rng.uniform(-scale, scale), rng.uniform(-scale, scale)])


# ---------------------------------------------------------------------------------------------------
# generated model terms


def test_model_terms_are_bit_identical_on_random_states(lib) -> None:
    rng = random.Random(11)
    out = _array(22)
    for k in range(N_RANDOM):
        params = random_parameters(rng) if k % 4 else PlatformParameters()
        packed = pack_robot_parameters(params) if k % 7 == 0 else pack_parameters(params)
        tilt = rng.choice([0.3, 1.0, 1.5])
        alpha, beta = rng.uniform(-tilt, tilt), rng.uniform(-tilt, tilt)
        rates = [random_rate(rng, 2.0) for _ in range(3)] + [random_rate(rng, 5.0)]
        expected = dynamics_generated.model_terms(packed, alpha, beta, *rates)
        lib.fdsc_model_terms(_array(16, packed), alpha, beta, *rates, out)
        assert _bytes(out) == _bytes(expected), (packed, alpha, beta, rates)


def test_model_terms_at_home_and_at_extreme_tilt(lib) -> None:
    out = _array(22)
    packed = pack_parameters(PlatformParameters(x_h=0.03, y_h=-0.02))
    for alpha, beta in ((0.0, 0.0), (-0.0, 0.0), (1.5707, -1.5707), (1e-300, -1e-300), (1.0, 0.0)):
        for rates in ((0.0, 0.0, 0.0, 0.0), (-0.0, 0.0, -0.0, 0.0), (1e3, -1e3, 5e2, 1e2)):
            lib.fdsc_model_terms(_array(16, packed), alpha, beta, *rates, out)
            assert _bytes(out) == _bytes(dynamics_generated.model_terms(packed, alpha, beta, *rates))


# ---------------------------------------------------------------------------------------------------
# kinematics


def test_joint_positions_are_bit_identical(lib) -> None:
    out = _array(6)
    for a in (0.5, 0.35, 0.123456789, 1e-3):
        lib.fdsc_joint_positions(a, out)
        assert _bytes(out) == _bytes(v for joint in kinematics.joint_positions(a) for v in joint)


def test_inverse_kinematics_and_rates_are_bit_identical(lib) -> None:
    rng = random.Random(12)
    legs, rates = _array(3), _array(3)
    for _ in range(N_RANDOM):
        a, l0 = rng.uniform(0.2, 1.0), rng.uniform(0.0, 1.0)
        pz, alpha, beta = rng.uniform(-0.3, 0.3), rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2)
        dpz, dalpha, dbeta = (random_rate(rng, 1.0) for _ in range(3))
        lib.fdsc_inverse_kinematics(a, l0, pz, alpha, beta, legs)
        assert _bytes(legs) == _bytes(kinematics.inverse_kinematics(a, l0, pz, alpha, beta))
        lib.fdsc_inverse_rates(a, alpha, beta, dpz, dalpha, dbeta, rates)
        assert _bytes(rates) == _bytes(kinematics.inverse_rates(a, alpha, beta, dpz, dalpha, dbeta))


def _native_forward_kinematics(lib, a: float, l0: float, l1: float, l2: float, l3: float):
    """(pose, None) or (None, message) from the C forward kinematics."""
    pose = _array(3)
    message = ctypes.create_string_buffer(256)
    if lib.fdsc_forward_kinematics(a, l0, l1, l2, l3, pose, message, len(message)):
        return None, message.value.decode()
    return tuple(pose), None


def test_forward_kinematics_pose_jacobian_and_rates_are_bit_identical(lib) -> None:
    rng = random.Random(13)
    rows, rates = _array(12), _array(3)
    checked = 0
    for _ in range(N_RANDOM):
        a, l0 = rng.uniform(0.2, 1.0), rng.uniform(0.0, 1.0)
        legs = [l0 + rng.uniform(-0.6, 0.6) * a for _ in range(3)]
        pose, message = _native_forward_kinematics(lib, a, l0, *legs)
        try:
            expected = kinematics.forward_kinematics(a, l0, *legs)
        except ValueError as exc:
            assert message == str(exc)
            continue
        assert message is None and _bytes(pose) == _bytes(expected)
        _, alpha, beta = expected
        lib.fdsc_pose_jacobian(a, alpha, beta, rows)
        assert _bytes(rows) == _bytes(v for row in kinematics.pose_jacobian(a, alpha, beta) for v in row)
        dl = [random_rate(rng, 1.0) for _ in range(3)]
        lib.fdsc_forward_rates(a, alpha, beta, *dl, rates)
        assert _bytes(rates) == _bytes(kinematics.forward_rates(a, alpha, beta, *dl))
        checked += 1
    assert checked > N_RANDOM // 2


@pytest.mark.parametrize(
    "legs",
    [
        (0.5, 0.5 + 1.8, 0.5),  # no roll angle
        (0.5, 0.5, 0.5 - 1.8),
        (2.0, 0.5, 0.5),  # no pitch angle
        (-1.0, 0.5, 0.5),
        (math.nan, 0.5, 0.5),
        (0.5, math.nan, 0.5),
        (0.5, 0.5, math.inf),
        (1e300, -1e300, 0.1),
    ],
)
def test_forward_kinematics_refuses_impossible_legs_with_the_python_message(lib, legs) -> None:
    with pytest.raises(ValueError) as info:
        kinematics.forward_kinematics(0.5, 0.5, *legs)
    pose, message = _native_forward_kinematics(lib, 0.5, 0.5, *legs)
    assert pose is None and message == str(info.value)


def test_forward_rates_keep_the_sign_of_zero_as_python(lib) -> None:
    rates = _array(3)
    for dl in ((-0.0, -0.0, -0.0), (0.0, -0.0, 0.0), (-0.0, 0.0, -0.0), (0.0, 0.0, 0.0)):
        for alpha, beta in ((0.0, 0.0), (0.1, -0.2), (-0.0, -0.0)):
            lib.fdsc_forward_rates(0.5, alpha, beta, *dl, rates)
            assert _bytes(rates) == _bytes(kinematics.forward_rates(0.5, alpha, beta, *dl))


# ---------------------------------------------------------------------------------------------------
# the C printer of the generator


@pytest.mark.skipif(
    __import__("importlib").util.find_spec("sympy") is None, reason="sympy is needed by the generator"
)
def test_c_printer_keeps_the_python_evaluation_tree() -> None:
    from plant_fmu.generate_dynamics import c_expression

    assert c_expression("-1/9*x21*x9 + x22") == "(-1.0/9.0)*x21*x9 + x22"
    assert c_expression("(1/3)*x29 - 1/3*x32") == "(1.0/3.0)*x29 - (1.0/3.0)*x32"
    assert c_expression("a - (b - c) + (d + e)") == "a - (b - c) + (d + e)"
    assert c_expression("a/(b*c) - -d") == "a/(b*c) - -d"
    assert c_expression("-(-x)*2") == "-(-x)*2.0"
    assert c_expression("math.sqrt(x + 1)") == "sqrt(x + 1.0)"
    assert c_expression("(1/3)/(ca*ca*ca)") == "(1.0/3.0)/(ca*ca*ca)"
    for unsupported in ("x**2.5", "abs(x)", "x % 2", "2**60*x"):
        with pytest.raises(ValueError):
            c_expression(unsupported)


# ---------------------------------------------------------------------------------------------------
# the simulator (platform.c): helpers


def _message() -> ctypes.Array:
    return ctypes.create_string_buffer(MESSAGE_SIZE)


def c_params(params: PlatformParameters) -> Params:
    return Params(*(float(getattr(params, f.name)) for f in dataclasses.fields(PlatformParameters)))


def c_settings(settings: IntegratorSettings) -> Settings:
    return Settings(settings.rtol, settings.atol, settings.integrator, settings.max_steps)


class NativePlant:
    """An FdscPlatform driven like a PlatformSimulator (ctypes)."""

    def __init__(self, lib, params, settings=None, q0=None, dq0=(0.0, 0.0, 0.0, 0.0), t0=0.0) -> None:
        self.lib = lib
        self.platform = Platform()
        settings = settings or IntegratorSettings()
        message = _message()
        q = _array(4, q0) if q0 is not None else None
        if lib.fdsc_platform_initialize(
            self.platform,
            c_params(params),
            c_settings(settings),
            q,
            _array(4, dq0),
            t0,
            message,
            MESSAGE_SIZE,
        ):
            raise ValueError(message.value.decode())

    def set_inputs(self, forces, F_dist=0.0) -> None:
        self.lib.fdsc_platform_set_inputs(self.platform, _array(4, forces), F_dist)

    def step(self, dt: float) -> None:
        message = _message()
        if self.lib.fdsc_platform_step(self.platform, dt, message, MESSAGE_SIZE):
            raise RuntimeError(message.value.decode())

    def derivative(self, t: float, y) -> tuple[float, ...]:
        out, message = _array(8), _message()
        if self.lib.fdsc_platform_derivative(self.platform, t, _array(8, y), out, message, MESSAGE_SIZE):
            raise ValueError(message.value.decode())
        return tuple(out)

    def _call3(self, function) -> tuple[float, ...]:
        out, message = _array(3), _message()
        if function(self.platform, out, message, MESSAGE_SIZE):
            raise ValueError(message.value.decode())
        return tuple(out)

    def pose(self) -> tuple[float, ...]:
        return self._call3(self.lib.fdsc_platform_pose)

    def pose_rates(self) -> tuple[float, ...]:
        return self._call3(self.lib.fdsc_platform_pose_rates)

    def kinetic_energy(self) -> float:
        out, message = ctypes.c_double(), _message()
        if self.lib.fdsc_platform_kinetic_energy(self.platform, ctypes.byref(out), message, MESSAGE_SIZE):
            raise ValueError(message.value.decode())
        return out.value

    def outputs(self) -> tuple[float, ...]:
        out, message = _array(15), _message()
        assert self.lib.fdsc_platform_outputs(self.platform, out, message, MESSAGE_SIZE) == 0
        return tuple(out)

    def summary(self) -> bytes:
        """Every number of the state, packed (floats bit for bit, counters and flags as integers)."""
        s = self.platform.state
        return state_bytes(
            s.t,
            s.y,
            s.h,
            s.end_stop_hits,
            s.in_contact,
            s.force,
            s.extra_weight,
            s.steps,
            s.rejected,
            s.model_evaluations,
        )


def state_bytes(t, y, h, hits, contact, force, extra_weight, steps, rejected, evaluations) -> bytes:
    floats = _bytes([t, *y, h, *force, extra_weight])
    return floats + struct.pack("<q3b3q", hits, *(bool(c) for c in contact), steps, rejected, evaluations)


def python_summary(sim: PlatformSimulator) -> bytes:
    return state_bytes(
        sim.t,
        sim.y,
        sim.h,
        sim.end_stop_hits,
        sim.in_contact,
        sim._force,
        sim._extra_weight,
        sim.stats.steps,
        sim.stats.rejected,
        sim.model_evaluations,
    )


HOLD = (10.0 + 30.0 / 3.0) * 9.8 + 900.0 / 3.0  # robot gravity plus a third of the person per leg [N]


def pd_forces(t: float, y) -> list[float]:
    """The stabilising PD law of the accuracy test in tests/test_plant_fmu.py (slow sinusoid on the legs)."""
    ref = 0.5 + 0.03 * math.sin(2.0 * math.pi * 0.3 * t)
    forces = [HOLD + 20000.0 * (ref - y[i]) - 2000.0 * y[4 + i] for i in range(3)]
    forces[1] += 300.0 * math.sin(2.0 * math.pi * 0.5 * t)
    forces.append(400.0 * (0.2 * math.sin(2.0 * math.pi * 0.2 * t) - y[3]) - 200.0 * y[7])
    return forces


def full_random_parameters(rng: random.Random) -> PlatformParameters:
    """random_parameters plus random stroke, actuator limits, end stops and weight variation."""
    p = random_parameters(rng)
    amplitude = rng.choice([0.0, rng.uniform(0.0, p.m_h * p.g)]) if p.m_h > 0.0 else 0.0
    return dataclasses.replace(
        p,
        l_min=rng.uniform(0.2, 0.3),
        l_max=rng.uniform(0.7, 0.8),
        F_max=rng.uniform(500.0, 3000.0),
        tau_max=rng.uniform(50.0, 500.0),
        k_stop=rng.uniform(1e4, 1e7),
        c_stop=rng.choice([0.0, rng.uniform(0.0, 1e5)]),
        weight_amplitude=amplitude,
        weight_frequency=rng.uniform(0.0, 5.0),
    )


# ---------------------------------------------------------------------------------------------------
# the simulator: layout, parameters, pieces


def test_struct_layout_matches_the_header(lib) -> None:
    expected = [Params, Settings, State, Platform]
    for which, structure in enumerate(expected):
        assert lib.nplant_layout(which) == ctypes.sizeof(structure)
    assert lib.nplant_layout(4) == Platform.state.offset
    assert lib.nplant_layout(5) == Platform.terms.offset
    assert lib.nplant_layout(6) == State.force.offset


def test_defaults_names_and_packing_follow_the_python_core(lib) -> None:
    params, settings = Params(), Settings()
    lib.fdsc_platform_parameters_default(params)
    lib.fdsc_integrator_settings_default(settings)
    defaults = PlatformParameters()
    assert _bytes(getattr(params, f.name) for f in dataclasses.fields(defaults)) == _bytes(
        float(getattr(defaults, f.name)) for f in dataclasses.fields(defaults)
    )
    python_settings = IntegratorSettings()
    assert (settings.rtol, settings.atol, settings.integrator, settings.max_steps) == (
        python_settings.rtol,
        python_settings.atol,
        python_settings.integrator,
        python_settings.max_steps,
    )
    for index, f in enumerate(dataclasses.fields(defaults)):
        assert lib.fdsc_platform_parameter_name(index).decode() == f.name
        pointer = lib.fdsc_platform_parameter(params, index)
        pointer[0] = 100.0 + index
        assert getattr(params, f.name) == 100.0 + index
    assert lib.fdsc_platform_parameter_name(25) is None and lib.fdsc_platform_parameter_name(-1) is None
    assert not lib.fdsc_platform_parameter(params, 25)
    rng = random.Random(21)
    packed = _array(16)
    for _ in range(50):
        p = full_random_parameters(rng)
        lib.fdsc_platform_pack_parameters(c_params(p), packed)
        assert _bytes(packed) == _bytes(pack_parameters(p))


def test_saturation_end_stops_and_person_weight_are_bit_identical(lib) -> None:
    rng = random.Random(22)
    for value in (0.0, -0.0, 1999.0, 2000.0, 2001.0, -2001.0, math.inf, -math.inf, 1e300):
        for limit in (2000.0, 300.0, 1e-3):
            assert _bytes([lib.fdsc_saturate(value, limit)]) == _bytes([min(max(value, -limit), limit)])
    forces, weight, message = _array(3), ctypes.c_double(), _message()
    for _ in range(200):
        params = full_random_parameters(rng)
        sim, plant = PlatformSimulator(params), NativePlant(lib, params)
        extra = rng.uniform(-500.0, 500.0)
        sim.set_inputs((0.0, 0.0, 0.0, 0.0), extra)
        plant.set_inputs((0.0, 0.0, 0.0, 0.0), extra)
        for _ in range(10):
            y = [rng.uniform(params.l_min - 0.003, params.l_max + 0.003) for _ in range(3)]
            y += [0.0] + [random_rate(rng, 2.0) for _ in range(4)]
            if rng.random() < 0.2:
                y[0] = rng.choice([params.l_min, params.l_max, params.l_min - 1e-3, params.l_max + 1e-3])
            lib.fdsc_platform_end_stop_forces(plant.platform, _array(8, y), forces)
            assert _bytes(forces) == _bytes(sim.end_stop_forces(y)), (params, y)
            t = rng.uniform(0.0, 100.0)
            assert lib.fdsc_platform_person_weight(plant.platform, t, ctypes.byref(weight), message, 512) == 0
            assert _bytes([weight.value]) == _bytes([sim.person_weight(t)])


def test_person_weight_fails_where_math_sin_does(lib) -> None:
    params = PlatformParameters(weight_amplitude=10.0, weight_frequency=1e308)
    sim, plant = PlatformSimulator(params), NativePlant(lib, params)
    weight, message = ctypes.c_double(), _message()
    with pytest.raises(ValueError) as info:
        sim.person_weight(1.0)
    assert lib.fdsc_platform_person_weight(plant.platform, 1.0, ctypes.byref(weight), message, 512) == 1
    assert message.value.decode() == str(info.value) == "math domain error"
    assert lib.fdsc_platform_person_weight(plant.platform, 0.0, ctypes.byref(weight), message, 512) == 0
    assert math.isnan(weight.value) and math.isnan(sim.person_weight(0.0))


def _spd_entries(rng: random.Random) -> list[float]:
    """Upper triangle of a random 4x4 matrix that is usually, not always, positive definite."""
    a = [[rng.uniform(-1.0, 1.0) for _ in range(4)] for _ in range(4)]
    m = [[sum(a[k][i] * a[k][j] for k in range(4)) for j in range(4)] for i in range(4)]
    shift = rng.choice([0.0, 0.0, 1e-3, 1.0, -0.5])
    for i in range(4):
        m[i][i] += shift
    if rng.random() < 0.05:
        m[rng.randrange(4)][rng.randrange(4)] = rng.choice([math.inf, math.nan, 0.0])
    return [
        m[i][j] for i, j in ((0, 0), (0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3), (2, 2), (2, 3), (3, 3))
    ]


def test_solve_spd4_is_bit_identical_with_the_same_pivot_messages(lib) -> None:
    rng = random.Random(23)
    out, message = _array(4), _message()
    failures = 0
    for _ in range(N_RANDOM):
        m = _spd_entries(rng)
        rhs = [rng.uniform(-1e3, 1e3) for _ in range(4)]
        rc = lib.fdsc_solve_spd4(_array(10, m), _array(4, rhs), out, message, MESSAGE_SIZE)
        try:
            expected = dynamics.solve_spd4(m, rhs)
        except ValueError as exc:
            assert rc == 1 and message.value.decode() == str(exc)
            failures += 1
            continue
        assert rc == 0 and _bytes(out) == _bytes(expected)
    assert 50 < failures < N_RANDOM // 2


def test_derivatives_are_bit_identical_on_random_states(lib) -> None:
    """Random parameters, inputs and states (inside the stroke and in the end stops), with the cache."""
    rng = random.Random(24)
    compared = failed = 0
    for _ in range(N_RANDOM // 10):
        params = full_random_parameters(rng)
        sim, plant = PlatformSimulator(params), NativePlant(lib, params)
        forces = [rng.uniform(-4000.0, 4000.0) for _ in range(3)] + [rng.uniform(-600.0, 600.0)]
        extra = rng.choice([0.0, rng.uniform(-300.0, 300.0)])
        sim.set_inputs(forces, extra)
        plant.set_inputs(forces, extra)
        for _ in range(10):
            spread = rng.choice([0.05, 0.3, 1.5, 2.5])
            y = [params.l0 + rng.uniform(-spread, spread) * params.a for _ in range(3)]
            y += (
                [rng.uniform(-3.0, 3.0)] + [random_rate(rng, 1.0) for _ in range(3)] + [random_rate(rng, 3.0)]
            )
            t = rng.uniform(0.0, 20.0)
            for _ in range(rng.choice([1, 2])):  # a second call at the same state hits the cache
                try:
                    expected = sim.derivative(t, y)
                except ValueError as exc:
                    with pytest.raises(ValueError) as info:
                        plant.derivative(t, y)
                    assert str(info.value) == str(exc)
                    failed += 1
                    continue
                assert _bytes(plant.derivative(t, y)) == _bytes(expected), (params, y, t)
                compared += 1
        assert plant.platform.state.model_evaluations == sim.model_evaluations
        energy = plant.kinetic_energy() if plant.platform.terms_valid else None
        if energy is not None:
            assert _bytes([energy]) == _bytes([sim.kinetic_energy()])
            assert plant.platform.state.model_evaluations == sim.model_evaluations
    assert compared >= 1000 and failed > 10


# ---------------------------------------------------------------------------------------------------
# the simulator: trajectories


def _compare_outputs(sim: PlatformSimulator, plant: NativePlant) -> None:
    """Pose, pose rates, outputs and the kinetic energy (which goes through the terms cache) agree."""
    assert _bytes(plant.pose()) == _bytes(sim.pose())
    assert _bytes(plant.pose_rates()) == _bytes(sim.pose_rates())
    assert _bytes(plant.outputs()) == _bytes([*sim.y, *sim.pose(), *sim.applied])
    assert _bytes([plant.kinetic_energy()]) == _bytes([sim.kinetic_energy()])


def run_both(lib, params, settings, drive, steps: int, dt: float = 1e-3, q0=None, dq0=(0.0,) * 4, every=100):
    """Step a PlatformSimulator and an FdscPlatform with the same inputs; compare the whole state each step.

    drive(t, y) -> (forces, F_dist) from the Python state (equal to the native one while they agree).
    Returns the simulator, the recorded inputs and the largest leg travel from l0 [m].
    """
    sim = PlatformSimulator(params, settings, q0, dq0)
    plant = NativePlant(lib, params, settings, q0, dq0)
    assert plant.summary() == python_summary(sim)
    inputs = []
    travel = 0.0
    for k in range(steps):
        forces, F_dist = drive(sim.t, sim.y)
        inputs.append((*forces, F_dist))
        sim.set_inputs(tuple(forces), F_dist)
        plant.set_inputs(forces, F_dist)
        sim.step(dt)
        plant.step(dt)
        assert plant.summary() == python_summary(sim), f"step {k}, t = {sim.t}"
        travel = max(travel, *(abs(v - params.l0) for v in sim.y[:3]))
        if k % every == 0:
            _compare_outputs(sim, plant)
    _compare_outputs(sim, plant)
    return sim, inputs, travel


@pytest.mark.parametrize("integrator", [0, 1])
def test_closed_loop_trajectory_of_10_s_is_bit_identical(lib, integrator) -> None:
    """10 000 steps of 1 ms under the PD law with a varying weight and F_dist: states, h, counters equal."""
    params = PlatformParameters(weight_amplitude=45.0, x_h=0.03)
    settings = IntegratorSettings(integrator=integrator)
    sim, _, travel = run_both(
        lib, params, settings, lambda t, y: (pd_forces(t, y), 50.0 * math.sin(t)), 10000
    )
    assert sim.stats.steps >= 10000 and sim.model_evaluations > 3 * 10000
    assert travel > 0.02  # it moved


@pytest.mark.parametrize("integrator", [0, 1])
def test_tight_tolerances_and_long_steps_reject_steps_identically(lib, integrator) -> None:
    """Communication steps of 20 ms at rtol 1e-10: many integrator steps per call, rejections, carry-over."""
    params = PlatformParameters(weight_amplitude=100.0, weight_frequency=3.0)
    settings = IntegratorSettings(rtol=1e-10, atol=1e-12, integrator=integrator)
    sim, _, _ = run_both(lib, params, settings, lambda t, y: (pd_forces(t, y), 0.0), 250, dt=0.02, every=10)
    assert sim.stats.rejected > 0 and sim.stats.steps > 2 * 250


@pytest.mark.parametrize("integrator", [0, 1])
def test_end_stop_entry_and_rebound_are_bit_identical(lib, integrator) -> None:
    """Full force up into the upper stops, then down into the lower ones, then release: hits and rebounds."""

    def drive(t, y):
        if t < 0.4:
            return [5000.0, 5000.0, 5000.0, -1000.0], 0.0
        if t < 0.9:
            return [-5000.0, -3000.0, -5000.0, 1000.0], 0.0
        return [HOLD, HOLD, HOLD, 0.0], 200.0

    params = PlatformParameters()
    sim, _, _ = run_both(lib, params, IntegratorSettings(integrator=integrator), drive, 1500, every=10)
    assert sim.end_stop_hits >= 6
    assert sim.applied == (HOLD, HOLD, HOLD, 0.0)


def test_random_closed_loops_are_bit_identical(lib) -> None:
    """Random parameters and gains, BS32 and DP54, 1 s each, starting off home and moving."""
    rng = random.Random(25)
    for _ in range(6):
        params = dataclasses.replace(full_random_parameters(rng), l0=0.5)
        settings = IntegratorSettings(
            rtol=rng.choice([1e-4, 1e-6, 1e-8]), atol=rng.choice([1e-7, 1e-9]), integrator=rng.choice([0, 1])
        )
        hold = (params.m_2 + params.m_p / 3.0) * params.g + params.m_h * params.g / 3.0
        gain = rng.uniform(5e3, 5e4)

        def drive(t, y, hold=hold, gain=gain):
            forces = [
                hold + gain * (0.5 + 0.05 * math.sin(3.0 * t + i) - y[i]) - 0.1 * gain * y[4 + i]
                for i in range(3)
            ]
            return forces + [100.0 * math.sin(t) - 50.0 * y[7]], 20.0 * math.cos(5.0 * t)

        q0 = [0.5 + rng.uniform(-0.03, 0.03) for _ in range(3)] + [rng.uniform(-1.0, 1.0)]
        dq0 = [rng.uniform(-0.1, 0.1) for _ in range(4)]
        run_both(lib, params, settings, drive, 1000, q0=q0, dq0=dq0)


def test_state_save_and_restore_continue_bit_identically(lib) -> None:
    """get_state/set_state against Python's: the same continuation, in place and in a fresh instance.

    set_state drops the terms cache in both cores, so the first step after a restore evaluates the model
    once more than the uninterrupted run did: model_evaluations follows Python there too.
    """
    params = PlatformParameters(weight_amplitude=45.0)
    sim = PlatformSimulator(params)
    plant = NativePlant(lib, params)

    def advance(native: NativePlant, n: int) -> list[bytes]:
        rows = []
        for _ in range(n):
            forces = pd_forces(sim.t, sim.y)
            for core in (sim, native):
                core.set_inputs(forces, 30.0)
                core.step(1e-3)
            assert native.summary() == python_summary(sim)
            rows.append(native.summary()[:-8])  # all but model_evaluations
        return rows

    advance(plant, 300)
    saved_python = sim.get_state()
    saved_native = State()
    lib.fdsc_platform_get_state(plant.platform, saved_native)
    evaluations = sim.model_evaluations
    first = advance(plant, 200)
    assert sim.model_evaluations - evaluations == 3 * 200  # the cache saved one evaluation per step
    sim.set_state(saved_python)
    lib.fdsc_platform_set_state(plant.platform, saved_native)
    assert plant.platform.terms_valid == 0
    assert advance(plant, 200) == first
    assert sim.model_evaluations == evaluations + 3 * 200 + 1  # the counter is part of the state
    other = NativePlant(lib, PlatformParameters(weight_amplitude=45.0))
    lib.fdsc_platform_set_state(other.platform, State.from_buffer_copy(bytes(saved_native)))
    sim.set_state(saved_python)
    assert advance(other, 200) == first


# ---------------------------------------------------------------------------------------------------
# the simulator: failures leave the state unchanged, with the Python messages

BLOWN_UP = dict(rtol=1e-16, atol=1e-300, max_steps=1000000)  # tolerances the error control cannot meet
FAILURES = [
    # (parameters, settings, q0, dq0, t0, forces, F_dist, dt)
    ({}, {}, None, (0.0,) * 4, 0.0, (HOLD,) * 3 + (0.0,), 0.0, 0.0),
    ({}, {}, None, (0.0,) * 4, 0.0, (HOLD,) * 3 + (0.0,), 0.0, -1e-3),
    ({}, {}, None, (0.0,) * 4, 0.0, (HOLD,) * 3 + (0.0,), 0.0, -0.0),
    ({}, {}, None, (0.0,) * 4, 0.0, (HOLD,) * 3 + (0.0,), 0.0, math.nan),
    ({}, {}, None, (0.0,) * 4, 0.0, (HOLD,) * 3 + (0.0,), 0.0, math.inf),
    ({}, {}, None, (0.0,) * 4, 0.0, (HOLD,) * 3 + (0.0,), math.inf, 1e-3),  # non-finite load
    ({}, {"integrator": 1}, None, (0.0,) * 4, 0.5, (math.nan, HOLD, HOLD, 0.0), 0.0, 1e-3),  # NaN force
    ({}, {"max_steps": 3}, None, (0.0,) * 4, 0.0, (HOLD,) * 3 + (0.0,), 0.0, 0.1),  # too many steps
    ({}, {"max_steps": 3, "integrator": 1}, None, (0.0,) * 4, 0.0, (3000.0,) * 4, 0.0, 0.5),
    ({}, {}, (0.5, 1.36, -0.36, 0.0), (0.0, 100.0, -100.0, 0.0), 0.0, (0.0,) * 4, 0.0, 1e-3),  # no roll
    ({"k_stop": 1e8}, {**BLOWN_UP}, (0.7501, 0.75, 0.75, 0.0), (0.0,) * 4, 0.0, (0.0,) * 4, 0.0, 1e-3),
    ({"k_stop": 1e8}, {**BLOWN_UP}, (0.751, 0.75, 0.75, 0.0), (0.0,) * 4, 0.0, (0.0,) * 4, 0.0, 1e-3),
    (
        {"k_stop": 1e8},
        {**BLOWN_UP, "integrator": 1},
        (0.7501, 0.75, 0.75, 0.0),
        (0.0,) * 4,
        0,
        (0.0,) * 4,
        0,
        1e-3,
    ),
    (
        {"k_stop": 1e10},
        {**BLOWN_UP, "integrator": 1},
        (0.751, 0.75, 0.75, 0.0),
        (0.0,) * 4,
        0,
        (0.0,) * 4,
        0,
        1e-3,
    ),
    ({"k_stop": 1e11}, {**BLOWN_UP}, (0.7501, 0.75, 0.75, 0.0), (0.0,) * 4, 2.0, (0.0,) * 4, 0.0, 1e-3),
    ({"k_stop": 1e30}, {}, (0.7505, 0.75, 0.75, 0.0), (0.0,) * 4, 0.0, (0.0,) * 4, 0.0, 1e-3),
    ({"weight_amplitude": 10.0, "weight_frequency": 1e308}, {}, None, (0.0,) * 4, 1.0, (0.0,) * 4, 0.0, 1e-3),
]


@pytest.mark.parametrize("case", range(len(FAILURES)))
def test_failed_steps_leave_the_state_unchanged_with_the_python_message(lib, case) -> None:
    overrides, settings_overrides, q0, dq0, t0, forces, F_dist, dt = FAILURES[case]
    params = PlatformParameters(**overrides)
    settings = IntegratorSettings(**settings_overrides)
    sim = PlatformSimulator(params, settings, q0, dq0, t0)
    plant = NativePlant(lib, params, settings, q0, dq0, t0)
    if case == 0:  # one good step first, so that the state and the counters are not the initial ones
        for core in (sim, plant):
            core.set_inputs(forces, F_dist)
            core.step(1e-3)
    before = python_summary(sim)
    sim.set_inputs(forces, F_dist)
    plant.set_inputs(forces, F_dist)
    for _ in range(2):  # the second attempt fails the same way: nothing was kept from the first
        with pytest.raises((ValueError, IntegrationError)) as info:
            sim.step(dt)
        with pytest.raises(RuntimeError) as native:
            plant.step(dt)
        assert str(native.value) == str(info.value)
        assert plant.summary() == python_summary(sim)
        assert plant.summary()[:80] == before[:80]  # t, y, h
        assert plant.summary()[120:131] == before[120:131]  # end_stop_hits, in_contact
        s = plant.platform.state
        assert (s.t, list(s.y), s.h) == (sim.t, sim.y, sim.h)


def test_failure_messages_name_every_kind_of_failure(lib) -> None:
    """The scenarios above cover each message of the Python core's step (checked against Python there)."""
    seen = set()
    for overrides, settings_overrides, q0, dq0, t0, forces, F_dist, dt in FAILURES:
        sim = PlatformSimulator(
            PlatformParameters(**overrides), IntegratorSettings(**settings_overrides), q0, dq0, t0
        )
        sim.set_inputs(forces, F_dist)
        with pytest.raises((ValueError, IntegrationError)) as info:
            sim.step(dt)
        text = str(info.value)
        for kind in (
            "step size must be > 0 s and finite",
            "the state stopped being finite",
            "integrator steps in",
            "describe no roll angle",
            "describe no pitch angle",
            "step size fell below 1e-12 s",
            "math domain error",
        ):
            if kind in text:
                seen.add(kind)
    assert len(seen) == 7


def test_restored_impossible_state_fails_at_the_first_derivative(lib) -> None:
    params = PlatformParameters()
    sim, plant = PlatformSimulator(params), NativePlant(lib, params)
    state = sim.get_state()
    state["y"] = [0.5, 2.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0]
    state["t"] = 0.25
    sim.set_state(state)
    native = State()
    lib.fdsc_platform_get_state(plant.platform, native)
    native.y[1], native.y[2], native.t = 2.0, 0.1, 0.25
    lib.fdsc_platform_set_state(plant.platform, native)
    with pytest.raises(IntegrationError) as info:
        sim.step(1e-3)
    with pytest.raises(RuntimeError) as native_info:
        plant.step(1e-3)
    assert str(native_info.value) == str(info.value)
    assert "plant integration failed at t = 0.25 s: legs l2=2.0 m, l3=0.1 m describe no roll angle" in str(
        info.value
    )
    assert plant.summary() == python_summary(sim)
    for method in ("pose", "pose_rates", "kinetic_energy"):
        with pytest.raises(ValueError) as python_error:
            getattr(sim, method)()
        with pytest.raises(ValueError) as native_error:
            getattr(plant, method)()
        assert str(native_error.value) == str(python_error.value)


# ---------------------------------------------------------------------------------------------------
# validation: PlatformParameters, IntegratorSettings, the initial state, the slave's stroke check

FIELDS = [f.name for f in dataclasses.fields(PlatformParameters)]
POSITIVE = ("a", "m_p", "m_2", "I_px", "I_py", "I_pz", "I_gamma0", "F_max", "tau_max", "k_stop", "l_max")
NON_NEGATIVE = ("m_dc", "g", "m_h", "I_hx", "I_hy", "I_hz", "c_stop", "weight_amplitude", "weight_frequency")
SETTINGS_FIELDS = ("rtol", "atol", "integrator", "max_steps")

# (values, q0, dq0): values override parameter and settings defaults; the first lines are
# tests/test_reliability.py's PLANT_INVALID
INVALID = [
    ({"m_p": 0.0}, None, None),
    ({"m_2": -1.0}, None, None),
    ({"I_px": 0.0}, None, None),
    ({"I_gamma0": -5.0}, None, None),
    ({"a": 0.0}, None, None),
    ({"a": 0.05}, None, None),
    ({"l_min": 0.9}, None, None),
    ({"m_h": -1.0}, None, None),
    ({"I_hx": -1.0}, None, None),
    ({"rtol": 0.0}, None, None),
    ({"atol": -1e-9}, None, None),
    ({"F_max": 0.0}, None, None),
    ({"integrator": 7}, None, None),
    *(({name: value}, None, None) for name in FIELDS for value in (math.nan, math.inf, -math.inf)),
    *(({name: value}, None, None) for name in POSITIVE for value in (0.0, -0.0, -1.5, -1e-300)),
    *(({name: value}, None, None) for name in NON_NEGATIVE for value in (-1e-300, -2.0)),
    ({"l_min": -0.1}, None, None),
    ({"l0": -0.1}, None, None),
    ({"l_min": 0.75}, None, None),
    ({"l0": 0.1}, None, None),
    ({"l0": 0.8}, None, None),
    ({"l_min": 0.5, "l_max": 0.4, "l0": 0.45}, None, None),
    ({"a": 0.144}, None, None),
    ({"a": 0.1443375672974065, "l_min": 0.0, "l_max": 0.5}, None, None),
    ({"h_h": -1.5}, None, None),
    ({"h_h": 3.25}, None, None),
    ({"x_h": 1.6}, None, None),
    ({"y_h": -1.6}, None, None),
    ({"x_h": 0.1, "y_h": 0.2, "h_h": 3.1}, None, None),
    ({"weight_amplitude": 900.5}, None, None),
    ({"weight_amplitude": 2000.0, "m_h": 0.0}, None, None),  # allowed: no person
    ({"m_h": 10.0, "g": 3.7, "weight_amplitude": 37.5}, None, None),
    ({"rtol": math.nan}, None, None),
    ({"rtol": math.inf}, None, None),
    ({"rtol": 1.0}, None, None),
    ({"rtol": 2.5}, None, None),
    ({"atol": math.nan}, None, None),
    ({"atol": math.inf}, None, None),
    ({"atol": 0.0}, None, None),
    ({"integrator": -1}, None, None),
    ({"integrator": 2}, None, None),
    ({"max_steps": 0}, None, None),
    ({"max_steps": -5}, None, None),
    ({"m_p": -1.0, "rtol": 0.0}, None, None),  # the parameters are checked first
    ({"rtol": 0.0, "integrator": 9}, None, None),
    ({}, (0.9, 0.5, 0.5, 0.0), None),
    ({}, (0.5, 0.2, 0.5, 0.0), None),
    ({}, (0.5, 0.5, math.nan, 0.0), None),
    ({}, (0.5, 0.5, 0.5, math.inf), None),
    ({}, None, (0.0, 0.0, -math.inf, 0.0)),
    ({}, None, (0.0, 0.0, 0.0, math.nan)),
    ({"rtol": 0.0}, (0.9, 0.5, 0.5, 0.0), None),
    ({}, (0.5, 0.5, 0.5, 1e300), (1e300, -1e300, 0.0, 1e-300)),  # valid
    ({}, None, None),  # valid
]


def _split(values: dict) -> tuple[dict, dict]:
    params = {k: v for k, v in values.items() if k not in SETTINGS_FIELDS}
    settings = {k: v for k, v in values.items() if k in SETTINGS_FIELDS}
    return params, settings


def _native_structs(lib, values: dict) -> tuple[Params, Settings]:
    """The C structs with the defaults overridden by values, whatever their validity."""
    params, settings = Params(), Settings()
    lib.fdsc_platform_parameters_default(params)
    lib.fdsc_integrator_settings_default(settings)
    for name, value in values.items():
        setattr(settings if name in SETTINGS_FIELDS else params, name, value)
    return params, settings


def _python_core_message(values: dict, q0, dq0) -> str | None:
    """str(exception) of PlatformParameters, IntegratorSettings and PlatformSimulator, in that order."""
    params, settings = _split(values)
    try:
        PlatformSimulator(PlatformParameters(**params), IntegratorSettings(**settings), q0, dq0 or (0.0,) * 4)
    except ValueError as exc:
        return str(exc)
    return None


def _python_slave_message(values: dict, q0, dq0) -> str | None:
    """str(exception) of the Platform4DOF slave's initialize_model (in process) for these start values."""
    from plant_fmu.platform4dof_fmu import Platform4DOF

    slave = Platform4DOF(instance_name="native-test", resources=".", visible=False)
    for name, value in values.items():
        slave.set_value(name, value)
    for names, vector in (
        (("l1_0", "l2_0", "l3_0", "gamma_0"), q0),
        (("dl1_0", "dl2_0", "dl3_0", "dgamma_0"), dq0),
    ):
        for name, value in zip(names, vector or ()):
            slave.set_value(name, value)
    try:
        slave.initialize_model()
    except ValueError as exc:
        return str(exc)
    return None


@pytest.mark.parametrize("case", range(len(INVALID)))
def test_validation_messages_equal_the_python_core(lib, case) -> None:
    values, q0, dq0 = INVALID[case]
    params, settings = _native_structs(lib, values)
    expected = _python_core_message(values, q0, dq0)
    message = _message()
    plant = Platform()
    q = _array(4, q0) if q0 is not None else None
    dq = _array(4, dq0) if dq0 is not None else None
    rc = lib.fdsc_platform_initialize(plant, params, settings, q, dq, 0.0, message, MESSAGE_SIZE)
    assert (rc != 0, message.value.decode() if rc else None) == (expected is not None, expected)
    # the pieces alone
    python_params, python_settings = _split(values)
    try:
        PlatformParameters(**python_params)
        params_message = None
    except ValueError as exc:
        params_message = str(exc)
    rc = lib.fdsc_platform_parameters_validate(params, message, MESSAGE_SIZE)
    assert (message.value.decode() if rc else None) == params_message
    try:
        IntegratorSettings(**python_settings)
        settings_message = None
    except ValueError as exc:
        settings_message = str(exc)
    rc = lib.fdsc_integrator_settings_validate(settings, message, MESSAGE_SIZE)
    assert (message.value.decode() if rc else None) == settings_message


SLAVE_CASES = [case for case in INVALID if "max_steps" not in case[0]]  # max_steps is no FMU variable


@pytest.mark.parametrize("case", range(len(SLAVE_CASES)))
def test_setup_messages_equal_the_slave(lib, case) -> None:
    """fdsc_platform_setup runs the checks of the slave's initialize_model, in its order, with its words."""
    values, q0, dq0 = SLAVE_CASES[case]
    params, settings = _native_structs(lib, values)
    expected = _python_slave_message(values, q0, dq0)
    message = _message()
    plant = Platform()
    q = _array(4, q0) if q0 is not None else None
    dq = _array(4, dq0) if dq0 is not None else None
    rc = lib.fdsc_platform_setup(plant, params, settings, q, dq, 0.0, message, MESSAGE_SIZE)
    assert (message.value.decode() if rc else None) == expected


def test_messages_are_truncated_safely(lib) -> None:
    params, settings = _native_structs(lib, {"m_p": -3.0})
    small = ctypes.create_string_buffer(8)
    assert lib.fdsc_platform_parameters_validate(params, small, 8) == 1
    assert small.value == b"m_p mus"
    assert lib.fdsc_platform_parameters_validate(params, None, 0) == 1


@pytest.fixture
def decimal_comma_locale(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """The process's C locale switched to de_DE (decimal comma), as a host's setlocale(LC_ALL, "") may do."""
    if shutil.which("localedef") is None or not Path("/usr/share/i18n/locales/de_DE").exists():
        pytest.skip("localedef or the de_DE locale source is missing")
    subprocess.run(
        ["localedef", "-i", "de_DE", "-f", "UTF-8", str(tmp_path / "de_DE.UTF-8")], capture_output=True
    )
    monkeypatch.setenv("LOCPATH", str(tmp_path))
    previous = locale.setlocale(locale.LC_ALL)
    try:
        locale.setlocale(locale.LC_ALL, "de_DE.UTF-8")
    except locale.Error:
        pytest.skip("the de_DE locale could not be built")
    try:
        yield
    finally:
        locale.setlocale(locale.LC_ALL, previous)


def test_messages_keep_the_decimal_point_in_a_decimal_comma_locale(lib, decimal_comma_locale) -> None:
    assert locale.format_string("%.3g", 1.5e-12) == "1,5e-12"  # the C library now writes commas
    pose, message = _native_forward_kinematics(lib, 0.5, 0.5, 0.25, 1.75, 0.1)
    with pytest.raises(ValueError) as info:
        kinematics.forward_kinematics(0.5, 0.5, 0.25, 1.75, 0.1)
    assert message == str(info.value)
    for values in ({"weight_amplitude": 900.5, "h_h": 0.25}, {"l0": 0.8125}):
        params, settings = _native_structs(lib, values)
        buffer = _message()
        assert lib.fdsc_platform_parameters_validate(params, buffer, MESSAGE_SIZE) == 1
        assert buffer.value.decode() == _python_core_message(values, None, None)
    for case in (7, 11):  # "more than 3 integrator steps in [0.0, 0.1] s", "step size fell below 1e-12 s"
        overrides, settings_overrides, q0, dq0, t0, forces, F_dist, dt = FAILURES[case]
        params, settings = PlatformParameters(**overrides), IntegratorSettings(**settings_overrides)
        sim, plant = (
            PlatformSimulator(params, settings, q0, dq0, t0),
            NativePlant(lib, params, settings, q0, dq0, t0),
        )
        sim.set_inputs(forces, F_dist)
        plant.set_inputs(forces, F_dist)
        with pytest.raises(RuntimeError) as native:
            plant.step(dt)
        assert str(native.value) == _step_error(sim, dt) and "." in str(native.value)
    with pytest.raises(ValueError) as native_init:
        NativePlant(lib, PlatformParameters(), dq0=(0.25, math.nan, 0.0, 0.0))
    assert str(native_init.value) == _python_core_message({}, None, (0.25, math.nan, 0.0, 0.0))


# ---------------------------------------------------------------------------------------------------
# the same checks under AddressSanitizer and UBSan: a small driver executable (no ctypes, no LD_PRELOAD)

DRIVER_SOURCE = """/* Test driver of the native plant core for the sanitizer run (tests/test_native_plant.py): reads requests
 * from stdin, answers on stdout, little-endian binary. No ctypes, so no LD_PRELOAD of the sanitizer runtime. */
#include "fdsc_fp.h"

#include "dynamics_generated.h"
#include "kinematics.h"
#include "platform.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MESSAGE 512

static void read_exact(void *buffer, size_t size) {
    if (size > 0 && fread(buffer, 1, size, stdin) != size) {
        exit(3);
    }
}

static void write_exact(const void *buffer, size_t size) {
    if (size > 0 && fwrite(buffer, 1, size, stdout) != size) {
        exit(4);
    }
}

static double read_double(void) {
    double x;
    read_exact(&x, sizeof x);
    return x;
}

static int32_t read_int(void) {
    int32_t x;
    read_exact(&x, sizeof x);
    return x;
}

static void read_doubles(double *x, int n) {
    read_exact(x, sizeof *x * (size_t)n);
}

static void write_doubles(const double *x, int n) {
    write_exact(x, sizeof *x * (size_t)n);
}

static void write_int(int32_t x) {
    write_exact(&x, sizeof x);
}

static void write_long(long long value) {
    int64_t x = (int64_t)value;
    write_exact(&x, sizeof x);
}

/* rc, then the message (MESSAGE bytes, zero-padded) */
static void write_result(int rc, const char *message) {
    char padded[MESSAGE];
    memset(padded, 0, sizeof padded);
    if (rc) {
        snprintf(padded, sizeof padded, "%s", message);
    }
    write_int(rc);
    write_exact(padded, sizeof padded);
}

static void read_setup(FdscPlatformParameters *params, FdscIntegratorSettings *settings) {
    int i;
    for (i = 0; i < FDSC_PLATFORM_PARAMETER_COUNT; i++) {
        *fdsc_platform_parameter(params, i) = read_double();
    }
    settings->rtol = read_double();
    settings->atol = read_double();
    settings->integrator = read_int();
    settings->max_steps = read_int();
}

static void write_state(const FdscPlatformState *s) {
    int i;
    write_doubles(&s->t, 1);
    write_doubles(s->y, 8);
    write_doubles(&s->h, 1);
    write_long(s->end_stop_hits);
    for (i = 0; i < 3; i++) {
        write_int(s->in_contact[i]);
    }
    write_doubles(s->force, 4);
    write_doubles(&s->extra_weight, 1);
    write_long(s->steps);
    write_long(s->rejected);
    write_long(s->model_evaluations);
}

static void model_terms(void) {
    double P[FDSC_MODEL_PARAMETER_COUNT], v[6], out[FDSC_MODEL_TERM_COUNT];
    read_doubles(P, FDSC_MODEL_PARAMETER_COUNT);
    read_doubles(v, 6);
    fdsc_model_terms(P, v[0], v[1], v[2], v[3], v[4], v[5], out);
    write_doubles(out, FDSC_MODEL_TERM_COUNT);
}

static void kinematics(void) {
    /* a, l0, l1, l2, l3, dl1, dl2, dl3, pz, alpha, beta, dpz, dalpha, dbeta */
    double v[14], legs[3], rates[3], pose[3] = {0.0, 0.0, 0.0}, rows[3][4], forward[3];
    char message[MESSAGE];
    int rc;
    read_doubles(v, 14);
    fdsc_inverse_kinematics(v[0], v[1], v[8], v[9], v[10], legs);
    fdsc_inverse_rates(v[0], v[9], v[10], v[11], v[12], v[13], rates);
    rc = fdsc_forward_kinematics(v[0], v[1], v[2], v[3], v[4], pose, message, sizeof message);
    fdsc_pose_jacobian(v[0], pose[1], pose[2], rows);
    fdsc_forward_rates(v[0], pose[1], pose[2], v[5], v[6], v[7], forward);
    write_doubles(legs, 3);
    write_doubles(rates, 3);
    write_doubles(pose, 3);
    write_doubles(&rows[0][0], 12);
    write_doubles(forward, 3);
    write_result(rc, message);
}

static void solve(void) {
    double m[10], rhs[4], x[4] = {0.0, 0.0, 0.0, 0.0};
    char message[MESSAGE];
    int rc;
    read_doubles(m, 10);
    read_doubles(rhs, 4);
    rc = fdsc_solve_spd4(m, rhs, x, message, sizeof message);
    write_doubles(x, 4);
    write_result(rc, message);
}

static void derivative(void) {
    /* setup, forces[4], F_dist, t, y[8]: initialize at home, then the derivative */
    FdscPlatformParameters params;
    FdscIntegratorSettings settings;
    FdscPlatform *plant = malloc(sizeof *plant); /* on the heap: ASan checks its bounds */
    double forces[4], t, F_dist, y[8], dy[8] = {0.0}, energy = 0.0;
    char message[MESSAGE];
    int rc;
    read_setup(&params, &settings);
    read_doubles(forces, 4);
    F_dist = read_double();
    t = read_double();
    read_doubles(y, 8);
    rc = fdsc_platform_initialize(plant, &params, &settings, NULL, NULL, 0.0, message, sizeof message);
    if (rc == 0) {
        fdsc_platform_set_inputs(plant, forces, F_dist);
        rc = fdsc_platform_derivative(plant, t, y, dy, message, sizeof message);
        if (rc == 0 && fdsc_platform_kinetic_energy(plant, &energy, message, sizeof message)) {
            rc = 5;
        }
    }
    write_doubles(dy, 8);
    write_doubles(&energy, 1);
    write_long(plant->state.model_evaluations);
    write_result(rc, message);
    free(plant);
}

static void trajectory(void) {
    /* setup, q0[4], dq0[4], t0, dt, n, then n x (forces[4], F_dist); per step: result, state, outputs and
     * the kinetic energy */
    FdscPlatformParameters params;
    FdscIntegratorSettings settings;
    FdscPlatform *plant = malloc(sizeof *plant);
    FdscPlatformState saved;
    double q0[4], dq0[4], t0, dt, input[5];
    char message[MESSAGE];
    int32_t n, k;
    int rc;
    read_setup(&params, &settings);
    read_doubles(q0, 4);
    read_doubles(dq0, 4);
    t0 = read_double();
    dt = read_double();
    n = read_int();
    rc = fdsc_platform_initialize(plant, &params, &settings, q0, dq0, t0, message, sizeof message);
    write_result(rc, message);
    for (k = 0; k < n; k++) {
        double outputs[16] = {0.0};
        read_doubles(input, 5);
        if (rc != 0) {
            continue;
        }
        fdsc_platform_set_inputs(plant, input, input[4]);
        fdsc_platform_get_state(plant, &saved);
        write_result(fdsc_platform_step(plant, dt, message, sizeof message), message);
        if (fdsc_platform_outputs(plant, outputs, message, sizeof message) == 0) {
            fdsc_platform_kinetic_energy(plant, &outputs[15], message, sizeof message);
        }
        write_state(&plant->state);
        write_doubles(outputs, 16);
    }
    free(plant);
}

static void validate(void) {
    /* setup, has_q0, q0[4], has_dq0, dq0[4]: initialize's result, then setup's */
    FdscPlatformParameters params;
    FdscIntegratorSettings settings;
    FdscPlatform *plant = malloc(sizeof *plant);
    double q0[4], dq0[4];
    char message[MESSAGE];
    int has_q0, has_dq0;
    read_setup(&params, &settings);
    has_q0 = read_int();
    read_doubles(q0, 4);
    has_dq0 = read_int();
    read_doubles(dq0, 4);
    write_result(fdsc_platform_initialize(plant, &params, &settings, has_q0 ? q0 : NULL, has_dq0 ? dq0 : NULL,
                                          0.0, message, sizeof message),
                 message);
    write_result(fdsc_platform_setup(plant, &params, &settings, has_q0 ? q0 : NULL, has_dq0 ? dq0 : NULL, 0.0,
                                     message, sizeof message),
                 message);
    free(plant);
}

int main(void) {
    int command;
    while ((command = getchar()) != EOF) {
        switch (command) {
        case 'M': model_terms(); break;
        case 'K': kinematics(); break;
        case 'S': solve(); break;
        case 'D': derivative(); break;
        case 'T': trajectory(); break;
        case 'V': validate(); break;
        case 'Q': return 0;
        default: return 2;
        }
        fflush(stdout);
    }
    return 0;
}
"""

RESULT = struct.Struct("<i512s")
STATE = struct.Struct("<d8ddq3i4dd3q")


def _setup_bytes(params: dict | PlatformParameters, settings: dict | IntegratorSettings) -> bytes:
    """Parameters (25 doubles, declaration order) and settings (rtol, atol, integrator, max_steps)."""
    if isinstance(params, PlatformParameters):
        params = {name: getattr(params, name) for name in FIELDS}
    if isinstance(settings, IntegratorSettings):
        settings = {name: getattr(settings, name) for name in SETTINGS_FIELDS}
    defaults, default_settings = PlatformParameters(), IntegratorSettings()
    values = [float(params.get(name, getattr(defaults, name))) for name in FIELDS]
    rest = [settings.get(name, getattr(default_settings, name)) for name in SETTINGS_FIELDS]
    return struct.pack("<25d2d2i", *values, *rest)


class Answers:
    """The driver's output, read in order."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.at = 0

    def take(self, fmt: str) -> tuple:
        size = struct.calcsize(fmt)
        values = struct.unpack_from(fmt, self.data, self.at)
        self.at += size
        return values

    def raw(self, size: int) -> bytes:
        out = self.data[self.at : self.at + size]
        self.at += size
        return out

    def result(self) -> str | None:
        rc, message = self.take(RESULT.format)
        return message.rstrip(b"\0").decode() if rc else None


def _step_error(sim: PlatformSimulator, dt: float) -> str | None:
    """str(exception) of sim.step(dt), or None when the step succeeds."""
    try:
        sim.step(dt)
    except (ValueError, IntegrationError) as exc:
        return str(exc)
    return None


@pytest.fixture(scope="module")
def sanitized_driver(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("nplant-sanitized")
    source = folder / "native_plant_driver.c"
    source.write_text(DRIVER_SOURCE, encoding="utf-8")
    executable = folder / "native_plant_driver"
    includes = [f"-I{ROOT / directory}" for directory in INCLUDES]
    sources = [str(ROOT / s) for s in SOURCES]
    command = ["gcc", *CFLAGS, *SANITIZE, *includes, "-o", str(executable), str(source), *sources, "-lm"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return executable


def test_random_states_trajectories_and_failures_under_sanitizers(sanitized_driver) -> None:
    """The random-state checks (model terms, kinematics, LDL^T, derivatives), trajectories with recorded
    inputs, failures and validation, run by the ASan/UBSan build: same numbers, and no finding."""
    rng = random.Random(31)
    requests: list[bytes] = []
    checks = []  # functions of Answers, in request order

    for _ in range(N_RANDOM):  # model terms
        packed = pack_parameters(random_parameters(rng))
        args = (rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), *(random_rate(rng, 3.0) for _ in range(4)))
        requests.append(b"M" + struct.pack("<22d", *packed, *args))
        expected = _bytes(dynamics_generated.model_terms(packed, *args))
        checks.append(lambda a, e=expected: a.raw(22 * 8) == e)

    for _ in range(N_RANDOM):  # kinematics
        a_, l0 = rng.uniform(0.2, 1.0), rng.uniform(0.0, 1.0)
        legs = [l0 + rng.uniform(-0.6, 0.6) * a_ for _ in range(3)]
        dl = [random_rate(rng, 1.0) for _ in range(3)]
        pose = (rng.uniform(-0.3, 0.3), rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2))
        dpose = [random_rate(rng, 1.0) for _ in range(3)]
        requests.append(b"K" + struct.pack("<14d", a_, l0, *legs, *dl, *pose, *dpose))
        ik = _bytes(kinematics.inverse_kinematics(a_, l0, *pose))
        ir = _bytes(kinematics.inverse_rates(a_, pose[1], pose[2], *dpose))
        try:
            fk = kinematics.forward_kinematics(a_, l0, *legs)
            message = None
        except ValueError as exc:
            fk, message = (0.0, 0.0, 0.0), str(exc)
        rows = [v for row in kinematics.pose_jacobian(a_, fk[1], fk[2]) for v in row]
        rates = kinematics.forward_rates(a_, fk[1], fk[2], *dl)
        expected = ik + ir + _bytes(fk) + _bytes(rows) + _bytes(rates)
        checks.append(lambda a, e=expected, m=message: a.raw(24 * 8) == e and a.result() == m)

    for _ in range(N_RANDOM // 2):  # LDL^T
        m, rhs = _spd_entries(rng), [rng.uniform(-1e3, 1e3) for _ in range(4)]
        requests.append(b"S" + struct.pack("<14d", *m, *rhs))
        try:
            x, message = dynamics.solve_spd4(m, rhs), None
        except ValueError as exc:
            x, message = (0.0,) * 4, str(exc)
        expected = _bytes(x)
        checks.append(lambda a, e=expected, m=message: a.raw(32) == e and a.result() == m)

    for _ in range(N_RANDOM):  # derivatives and the kinetic energy at home
        params = full_random_parameters(rng)
        forces = [rng.uniform(-4000.0, 4000.0) for _ in range(3)] + [rng.uniform(-600.0, 600.0)]
        extra, t = rng.uniform(-300.0, 300.0), rng.uniform(0.0, 20.0)
        y = [params.l0 + rng.uniform(-2.5, 2.5) * params.a for _ in range(3)]
        y += [rng.uniform(-3.0, 3.0)] + [random_rate(rng, 1.0) for _ in range(4)]
        requests.append(
            b"D" + _setup_bytes(params, IntegratorSettings()) + struct.pack("<4dd d8d", *forces, extra, t, *y)
        )
        sim = PlatformSimulator(params)
        sim.set_inputs(forces, extra)
        try:
            dy, energy, message = sim.derivative(t, y), None, None
            energy = sim.kinetic_energy()
        except ValueError as exc:
            dy, energy, message = (0.0,) * 8, 0.0, str(exc)
        expected = _bytes([*dy, energy]) + struct.pack("<q", sim.model_evaluations)
        checks.append(lambda a, e=expected, m=message: a.raw(80) == e and a.result() == m)

    scenarios = (
        [
            (
                PlatformParameters(weight_amplitude=45.0, x_h=0.03),
                IntegratorSettings(integrator=i),
                None,
                (0.0,) * 4,
                0.0,
                1e-3,
                2000,
                lambda t, y: (pd_forces(t, y), 50.0 * math.sin(t)),
            )
            for i in (0, 1)
        ]
        + [
            (
                PlatformParameters(),
                IntegratorSettings(integrator=i),
                None,
                (0.0,) * 4,
                0.0,
                1e-3,
                800,
                lambda t, y: (
                    ([5000.0] * 3 + [-1000.0], 0.0) if t < 0.4 else ([-5000.0, -3000.0, -5000.0, 1000.0], 0.0)
                ),
            )
            for i in (0, 1)
        ]
        + [
            (
                PlatformParameters(**o),
                IntegratorSettings(**so),
                q0,
                dq0,
                t0,
                dt,
                2,
                lambda t, y, f=f, w=w: (f, w),
            )
            for o, so, q0, dq0, t0, f, w, dt in FAILURES
        ]
    )
    for params, settings, q0, dq0, t0, dt, n, drive in scenarios:
        sim = PlatformSimulator(params, settings, q0, dq0, t0)
        start = q0 if q0 is not None else (params.l0, params.l0, params.l0, 0.0)
        inputs, expected = [], []
        for _ in range(n):
            forces, F_dist = drive(sim.t, sim.y)
            inputs.append((*forces, F_dist))
            sim.set_inputs(tuple(forces), F_dist)
            message = _step_error(sim, dt)
            outputs = [*sim.y, *sim.pose(), *sim.applied, sim.kinetic_energy()]
            state = STATE.pack(
                sim.t,
                *sim.y,
                sim.h,
                sim.end_stop_hits,
                *sim.in_contact,
                *sim._force,
                sim._extra_weight,
                sim.stats.steps,
                sim.stats.rejected,
                sim.model_evaluations,
            )
            expected.append((message, state + _bytes(outputs)))
        requests.append(
            b"T"
            + _setup_bytes(params, settings)
            + struct.pack("<4d4dddi", *start, *dq0, t0, dt, n)
            + b"".join(struct.pack("<5d", *row) for row in inputs)
        )

        def check(a, expected=expected) -> bool:
            if a.result() is not None:
                return False
            return all(a.result() == m and a.raw(STATE.size + 16 * 8) == e for m, e in expected)

        checks.append(check)

    for values, q0, dq0 in INVALID:  # validation: initialize (the core) and setup (the slave's sequence)
        params, settings = _split(values)
        requests.append(
            b"V"
            + _setup_bytes(params, settings)
            + struct.pack(
                "<i4di4d", q0 is not None, *(q0 or (0.0,) * 4), dq0 is not None, *(dq0 or (0.0,) * 4)
            )
        )
        core = _python_core_message(values, q0, dq0)
        slave = _python_slave_message(values, q0, dq0) if "max_steps" not in values else None

        def check(a, core=core, slave=slave, skip_slave="max_steps" in values) -> bool:
            first, second = a.result(), a.result()
            return first == core and (skip_slave or second == slave)

        checks.append(check)

    environment = dict(
        os.environ, ASAN_OPTIONS="detect_leaks=1:abort_on_error=0", UBSAN_OPTIONS="print_stacktrace=1"
    )
    proc = subprocess.run(
        [str(sanitized_driver)],
        input=b"".join(requests) + b"Q",
        capture_output=True,
        env=environment,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")[-4000:]
    assert b"runtime error" not in proc.stderr and b"Sanitizer" not in proc.stderr, proc.stderr.decode()[
        -4000:
    ]
    answers = Answers(proc.stdout)
    failed = [k for k, check in enumerate(checks) if not check(answers)]
    assert failed == [] and answers.at == len(proc.stdout), (
        f"{len(failed)} of {len(checks)} disagree: {failed[:10]}"
    )
    assert len(checks) >= 3.5 * N_RANDOM + len(scenarios) + len(INVALID)
