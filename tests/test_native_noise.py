"""The plant's sensor noise in C (plant_fmu/native/noise.c and its hooks in platform.c) against Python.

The generator (splitmix64 seeding, xoshiro256**, uniforms, Box-Muller normals with the cached sample) for
many seeds and crafted states, the noise parameters and their messages, add_noise, and the simulator with
noise: setup in the slave's order, noisy closed-loop trajectories whose outputs are published as the slave
publishes them (pose first, then 8 draws) with every counter and the generator state compared per step,
state save and restore, the noise-free path drawing nothing; and the same under ASan/UBSan through a
driver executable. Floats are compared as packed bytes (so -0.0 against 0.0 counts as a difference).
"""

from __future__ import annotations

import ctypes
import dataclasses
import math
import os
import random
import struct
import subprocess
from pathlib import Path

import pytest
from native_helpers import CFLAGS, ROOT, SANITIZE, compile_shared, load
from test_native_plant import (
    INCLUDES,
    LAYOUT_SHIM,
    SOURCES,
    GaussianSource,
    MeasurementNoise,
    Params,
    Platform,
    Settings,
    State,
    _declare,
    c_params,
    c_settings,
    pd_forces,
    state_bytes,
)

from plant_fmu import noise as pynoise
from plant_fmu.noise import MASK64, add_noise, splitmix64
from plant_fmu.noise import GaussianSource as PyGaussianSource
from plant_fmu.noise import MeasurementNoise as PyMeasurementNoise
from plant_fmu.parameters import PlatformParameters
from plant_fmu.platform import IntegratorSettings, PlatformSimulator

MESSAGE_SIZE = 512
NOISE_FIELDS = ("noise_l", "noise_dl", "noise_gamma", "noise_dgamma")
d = ctypes.c_double
c_double_p = ctypes.POINTER(d)
u64 = ctypes.c_uint64


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    folder = tmp_path_factory.mktemp("nnoise")
    shim = folder / "layout_shim.c"
    shim.write_text(LAYOUT_SHIM + NOISE_LAYOUT, encoding="utf-8")
    library = load(compile_shared([*SOURCES, shim], "nnoise", INCLUDES))
    _declare(library)
    P = ctypes.POINTER
    text, size = ctypes.c_char_p, ctypes.c_size_t
    signatures = {
        "fdsc_splitmix64": (u64, (P(u64),)),
        "fdsc_gaussian_seed": (None, (P(GaussianSource), ctypes.c_longlong)),
        "fdsc_gaussian_next_u64": (u64, (P(GaussianSource),)),
        "fdsc_gaussian_uniform": (d, (P(GaussianSource),)),
        "fdsc_gaussian_normal": (d, (P(GaussianSource),)),
        "fdsc_gaussian_check_state": (ctypes.c_int, (P(GaussianSource), text, size)),
        "fdsc_measurement_noise_default": (None, (P(MeasurementNoise),)),
        "fdsc_measurement_noise_validate": (ctypes.c_int, (P(MeasurementNoise), text, size)),
        "fdsc_measurement_noise_deviations": (None, (P(MeasurementNoise), c_double_p)),
        "fdsc_measurement_noise_enabled": (ctypes.c_int, (P(MeasurementNoise),)),
        "fdsc_add_noise": (None, (P(GaussianSource), c_double_p, c_double_p, c_double_p, ctypes.c_int)),
        "fdsc_platform_initialize_with_noise": (
            ctypes.c_int,
            (P(Platform), P(Params), P(Settings), P(MeasurementNoise), c_double_p, c_double_p, d, text, size),
        ),
        "fdsc_platform_setup_with_noise": (
            ctypes.c_int,
            (P(Platform), P(Params), P(Settings), P(MeasurementNoise), c_double_p, c_double_p, d, text, size),
        ),
        "fdsc_platform_measure": (None, (P(Platform), c_double_p)),
        "fdsc_platform_publish": (ctypes.c_int, (P(Platform), c_double_p, text, size)),
        "noise_layout": (size, (ctypes.c_int,)),
    }
    for name, (restype, argtypes) in signatures.items():
        function = getattr(library, name)
        function.restype = restype
        function.argtypes = argtypes
    return library


NOISE_LAYOUT = """
#include "noise.h"
size_t noise_layout(int which) {
    switch (which) {
    case 0: return sizeof(FdscGaussianSource);
    case 1: return offsetof(FdscGaussianSource, has_spare);
    case 2: return offsetof(FdscGaussianSource, spare);
    case 3: return sizeof(FdscMeasurementNoise);
    case 4: return offsetof(FdscMeasurementNoise, noise_seed);
    case 5: return offsetof(FdscPlatformState, noise);
    case 6: return offsetof(FdscPlatform, noise);
    case 7: return offsetof(FdscPlatform, noise_enabled);
    default: return 0;
    }
}
"""


def _bytes(values) -> bytes:
    values = [float(v) for v in values]
    return struct.pack(f"<{len(values)}d", *values)


def _message() -> ctypes.Array:
    return ctypes.create_string_buffer(MESSAGE_SIZE)


def _array(n: int, values=()) -> ctypes.Array:
    return (d * n)(*values)


def c_source(lib, seed: int) -> GaussianSource:
    source = GaussianSource()
    lib.fdsc_gaussian_seed(ctypes.byref(source), seed)
    return source


def source_bytes(words, has_spare, spare) -> bytes:
    """The generator state packed: four words, the flag, the spare's bits."""
    return struct.pack("<4Q?d", *words, bool(has_spare), spare)


def c_source_bytes(source: GaussianSource) -> bytes:
    return source_bytes(list(source.s), source.has_spare, source.spare)


def py_source_bytes(source: PyGaussianSource) -> bytes:
    return source_bytes(source.s, source.has_spare, source.spare)


def test_struct_layout_matches_the_header(lib) -> None:
    expected = [
        ctypes.sizeof(GaussianSource),
        GaussianSource.has_spare.offset,
        GaussianSource.spare.offset,
        ctypes.sizeof(MeasurementNoise),
        MeasurementNoise.noise_seed.offset,
        State.noise.offset,
        Platform.noise.offset,
        Platform.noise_enabled.offset,
    ]
    assert [lib.noise_layout(i) for i in range(len(expected))] == expected
    assert lib.nplant_layout(2) == ctypes.sizeof(State) and lib.nplant_layout(3) == ctypes.sizeof(Platform)


# ------------------------------------------------------------------------------------------ generator

EDGE_SEEDS = [0, 1, -1, 2, pynoise.SEED_MIN, pynoise.SEED_MAX, -(2**63), 2**63 - 1, 12345, -12345]


def random_seeds(rng: random.Random, n: int) -> list[int]:
    seeds = list(EDGE_SEEDS)
    while len(seeds) < n:
        seeds.append(
            rng.choice([rng.randint(pynoise.SEED_MIN, pynoise.SEED_MAX), rng.randint(-(2**63), 2**63 - 1)])
        )
    return seeds


def test_splitmix64_steps_are_bit_identical(lib) -> None:
    rng = random.Random(1)
    counters = [0, 1, MASK64, MASK64 - 0x9E3779B97F4A7C15 + 1] + [rng.getrandbits(64) for _ in range(3000)]
    for x in counters:
        counter = u64(x)
        output = lib.fdsc_splitmix64(ctypes.byref(counter))
        assert (counter.value, output) == splitmix64(x), x


def test_seeding_outputs_and_uniforms_are_bit_identical_for_many_seeds(lib) -> None:
    """1500 seeds (the int32 range of noise_seed, its ends, and int64 values): words, 40 outputs, 40 uniforms."""
    rng = random.Random(2)
    for seed in random_seeds(rng, 1500):
        source = c_source(lib, seed)
        python = PyGaussianSource(seed)
        assert c_source_bytes(source) == py_source_bytes(python), seed
        outputs = [lib.fdsc_gaussian_next_u64(ctypes.byref(source)) for _ in range(40)]
        assert outputs == [python.next_u64() for _ in range(40)], seed
        uniforms = [lib.fdsc_gaussian_uniform(ctypes.byref(source)) for _ in range(40)]
        expected = [python.uniform() for _ in range(40)]
        assert _bytes(uniforms) == _bytes(expected), seed
        assert all(0.0 <= u < 1.0 for u in uniforms)
        assert c_source_bytes(source) == py_source_bytes(python)


def test_normals_with_the_cached_sample_are_bit_identical_for_many_seeds(lib) -> None:
    """1200 seeds x 101 normals (odd: a spare stays cached): every sample and the state after each call."""
    rng = random.Random(3)
    samples = 0
    for seed in random_seeds(rng, 1200):
        source = c_source(lib, seed)
        python = PyGaussianSource(seed)
        for k in range(101):
            got = lib.fdsc_gaussian_normal(ctypes.byref(source))
            assert _bytes([got]) == _bytes([python.normal()]), (seed, k)
            assert c_source_bytes(source) == py_source_bytes(python), (seed, k)
            samples += 1
        assert source.has_spare == 1
    assert samples > 100_000


def _state_before(result: int) -> list[int]:
    """Words s with s[1] such that the next xoshiro256** output is ``result`` (s[0], s[2], s[3] arbitrary)."""
    inverse9, inverse5 = pow(9, -1, 2**64), pow(5, -1, 2**64)
    rotated = (result * inverse9) & MASK64
    unrotated = ((rotated >> 7) | (rotated << 57)) & MASK64
    return [0x0123456789ABCDEF, (unrotated * inverse5) & MASK64, 0x0FEDCBA987654321, 0x5555AAAA5555AAAA]


@pytest.mark.parametrize(
    "first",
    [0, 1, (1 << 11) - 1, 1 << 11, MASK64, MASK64 - (1 << 11), 1 << 63, (1 << 63) - 1],
    ids=["zero", "one", "below-2^11", "2^11", "max", "max-2^11", "2^63", "2^63-1"],
)
def test_extreme_uniforms_give_the_same_normals(lib, first: int) -> None:
    """u1 = 1 (log 0, r = sqrt(-0.0) = -0.0), u1 = 2^-53 (largest r), u = 1/2; crafted through the words."""
    words = _state_before(first)
    python = PyGaussianSource(0)
    python.set_state({"s": words, "has_spare": False, "spare": 0.0})
    assert PyGaussianSource.next_u64(_copy(python)) == first
    source = GaussianSource((u64 * 4)(*words), 0, 0.0)
    for _ in range(6):
        assert _bytes([lib.fdsc_gaussian_normal(ctypes.byref(source))]) == _bytes([python.normal()])
        assert c_source_bytes(source) == py_source_bytes(python)
    if first >> 11 == 0:  # u1 = 1.0: r = sqrt(-2 log 1) = sqrt(-0.0) = -0.0 in both
        python.set_state({"s": words, "has_spare": False, "spare": 0.0})
        assert math.copysign(1.0, python.normal()) == -1.0


def _copy(source: PyGaussianSource) -> PyGaussianSource:
    other = PyGaussianSource(0)
    other.set_state(source.get_state())
    return other


@pytest.mark.parametrize(
    ("words", "has_spare", "spare"),
    [
        ([0, 0, 0, 0], False, 0.0),
        ([0, 0, 0, 0], True, math.nan),
        ([1, 0, 0, 0], False, 0.0),
        ([0, 0, 0, MASK64], True, -1.5),
        ([1, 2, 3, 4], True, math.nan),
        ([1, 2, 3, 4], False, math.inf),
        ([1, 2, 3, 4], True, -math.inf),
        ([1, 2, 3, 4], False, -0.0),
    ],
)
def test_state_checks_give_the_python_messages(lib, words, has_spare, spare) -> None:
    message = _message()
    try:
        PyGaussianSource(0).set_state({"s": list(words), "has_spare": has_spare, "spare": spare})
        expected = None
    except ValueError as exc:
        expected = str(exc)
    source = GaussianSource((u64 * 4)(*words), int(has_spare), spare)
    status = lib.fdsc_gaussian_check_state(ctypes.byref(source), message, MESSAGE_SIZE)
    assert (message.value.decode() if status else None) == expected


def test_state_check_names_a_flag_that_is_no_bool(lib) -> None:
    message = _message()
    source = GaussianSource((u64 * 4)(1, 2, 3, 4), 2, 0.5)
    assert lib.fdsc_gaussian_check_state(ctypes.byref(source), message, MESSAGE_SIZE) == 1
    assert message.value.decode() == "noise generator spare must be a bool and a finite float, got 2, 0.5"


# ------------------------------------------------------------------------------------------ parameters

BAD = [math.nan, math.inf, -math.inf, -1.0, -1e-300, -5e-324]
GOOD = [0.0, -0.0, 5e-324, 1e-5, 1e-3, 2.0, 1e300]


def random_noise(rng: random.Random, bad: float = 0.3) -> dict:
    values = {name: rng.choice(GOOD + [rng.uniform(0.0, 0.01)]) for name in NOISE_FIELDS}
    values["noise_seed"] = rng.randint(pynoise.SEED_MIN, pynoise.SEED_MAX)
    if rng.random() < bad:
        for _ in range(rng.randint(1, 3)):
            name = rng.choice([*NOISE_FIELDS, "noise_seed"])
            if name == "noise_seed":
                values[name] = rng.choice(
                    [pynoise.SEED_MIN - 1, pynoise.SEED_MAX + 1, 2**40, -(2**40), pynoise.SEED_MIN]
                )
            else:
                values[name] = rng.choice(BAD)
    return values


def c_noise(values: dict) -> MeasurementNoise:
    return MeasurementNoise(*(values[name] for name in NOISE_FIELDS), values["noise_seed"])


def _python(function, *args, **kwargs):
    try:
        return function(*args, **kwargs), None
    except ValueError as exc:
        return None, str(exc)


def test_noise_parameters_validation_deviations_and_enabled(lib) -> None:
    rng = random.Random(4)
    message = _message()
    refused = 0
    for _ in range(3000):
        values = random_noise(rng)
        expected, error = _python(PyMeasurementNoise, **values)
        noise = c_noise(values)
        status = lib.fdsc_measurement_noise_validate(ctypes.byref(noise), message, MESSAGE_SIZE)
        assert (message.value.decode() if status else None) == error, values
        if expected is None:
            refused += 1
            continue
        deviations = _array(8)
        lib.fdsc_measurement_noise_deviations(ctypes.byref(noise), deviations)
        assert _bytes(deviations) == _bytes(expected.deviations())
        assert bool(lib.fdsc_measurement_noise_enabled(ctypes.byref(noise))) == expected.enabled
    assert 500 < refused < 2500
    default = MeasurementNoise()
    lib.fdsc_measurement_noise_default(ctypes.byref(default))
    assert [getattr(default, f) for f in (*NOISE_FIELDS, "noise_seed")] == [
        getattr(PyMeasurementNoise(), f) for f in (*NOISE_FIELDS, "noise_seed")
    ]


def test_add_noise_is_bit_identical(lib) -> None:
    """Random deviations (zeros and -0.0 among them keep the value exactly) and values, odd and even counts."""
    rng = random.Random(5)
    for _ in range(1500):
        seed = rng.randint(pynoise.SEED_MIN, pynoise.SEED_MAX)
        n = rng.randint(1, 11)
        deviations = [rng.choice([0.0, -0.0, 1e-5, 1e-3, rng.uniform(0.0, 1.0)]) for _ in range(n)]
        values = [rng.choice([0.0, -0.0, rng.uniform(-2.0, 2.0), 1e300]) for _ in range(n)]
        source, python = c_source(lib, seed), PyGaussianSource(seed)
        for _ in range(rng.randint(0, 3)):  # start from a state with or without a cached sample
            lib.fdsc_gaussian_normal(ctypes.byref(source))
            python.normal()
        out = _array(n)
        lib.fdsc_add_noise(ctypes.byref(source), _array(n, deviations), _array(n, values), out, n)
        assert _bytes(out) == _bytes(add_noise(python, tuple(deviations), values))
        assert c_source_bytes(source) == py_source_bytes(python)


# ------------------------------------------------------------------------------------------ the simulator


class NoisyPlant:
    """An FdscPlatform with noise, driven like the Platform4DOF slave drives its PlatformSimulator."""

    def __init__(self, lib, params, settings, noise: dict, q0=None, dq0=(0.0,) * 4, setup=False) -> None:
        self.lib = lib
        self.platform = Platform()
        message = _message()
        function = lib.fdsc_platform_setup_with_noise if setup else lib.fdsc_platform_initialize_with_noise
        if function(
            self.platform,
            c_params(params),
            c_settings(settings),
            c_noise(noise),
            _array(4, q0) if q0 is not None else None,
            _array(4, dq0),
            0.0,
            message,
            MESSAGE_SIZE,
        ):
            raise ValueError(message.value.decode())

    def publish(self) -> tuple[float, ...]:
        out, message = _array(15), _message()
        if self.lib.fdsc_platform_publish(self.platform, out, message, MESSAGE_SIZE):
            raise ValueError(message.value.decode())
        return tuple(out)

    def step(self, forces, F_dist: float, dt: float) -> str | None:
        message = _message()
        self.lib.fdsc_platform_set_inputs(self.platform, _array(4, forces), F_dist)
        if self.lib.fdsc_platform_step(self.platform, dt, message, MESSAGE_SIZE):
            return message.value.decode()
        return None

    def summary(self) -> bytes:
        s = self.platform.state
        counters = state_bytes(
            s.t, s.y, s.h, s.end_stop_hits, s.in_contact, s.force, s.extra_weight, s.steps, s.rejected,
            s.model_evaluations,
        )  # fmt: skip
        return counters + c_source_bytes(s.noise)


def python_publish(sim: PlatformSimulator) -> tuple[float, ...]:
    """Platform4DOF._publish's values: the pose first, then the measured (noisy) outputs."""
    pz, alpha, beta = sim.pose()
    return (*sim.measure(), pz, alpha, beta, *sim.applied)


def python_summary(sim: PlatformSimulator) -> bytes:
    counters = state_bytes(
        sim.t, sim.y, sim.h, sim.end_stop_hits, sim.in_contact, sim._force, sim._extra_weight,
        sim.stats.steps, sim.stats.rejected, sim.model_evaluations,
    )  # fmt: skip
    return counters + py_source_bytes(sim.noise_source)


def python_step(sim: PlatformSimulator, forces, F_dist: float, dt: float) -> str | None:
    sim.set_inputs(tuple(forces), F_dist)
    try:
        sim.step(dt)
    except (ValueError, ArithmeticError) as exc:
        return str(exc)
    return None


def noisy_run(lib, params, settings, noise: dict, steps: int, dt: float = 1e-3, load=None, q0=None):
    """A PD loop closed through the noisy measurement, in both cores; compares outputs and state each step.

    Returns the Python simulator and the largest |measured - true| per channel (the noise really acts).
    """
    sim = PlatformSimulator(params, settings, q0, noise=PyMeasurementNoise(**noise))
    plant = NoisyPlant(lib, params, settings, noise, q0)
    largest = [0.0] * 8
    measured = python_publish(sim)
    assert _bytes(plant.publish()) == _bytes(measured)
    for k in range(steps):
        forces = pd_forces(sim.t, measured[:8])
        F_dist = load(sim.t) if load is not None else 0.0
        error = python_step(sim, forces, F_dist, dt)
        assert plant.step(forces, F_dist, dt) == error, k
        measured = python_publish(sim)
        assert _bytes(plant.publish()) == _bytes(measured), k
        assert plant.summary() == python_summary(sim), k
        largest = [max(a, abs(m - y)) for a, m, y in zip(largest, measured, sim.y)]
    return sim, largest


NOISES = [
    {"noise_l": 1e-5, "noise_dl": 1e-3, "noise_gamma": 1e-5, "noise_dgamma": 1e-3, "noise_seed": 0},
    {"noise_l": 2e-4, "noise_dl": 0.0, "noise_gamma": 0.0, "noise_dgamma": 5e-3, "noise_seed": -7},
    {"noise_l": 0.0, "noise_dl": 1e-2, "noise_gamma": 3e-4, "noise_dgamma": 0.0, "noise_seed": 2**31 - 1},
    {"noise_l": 1e-3, "noise_dl": 1e-1, "noise_gamma": 1e-3, "noise_dgamma": 1e-1, "noise_seed": -(2**31)},
]


@pytest.mark.parametrize("integrator", [0, 1])
@pytest.mark.parametrize("case", range(len(NOISES)))
def test_noisy_closed_loops_are_bit_identical(lib, integrator: int, case: int) -> None:
    """1.5 s at 1 ms with a load step (F_dist 0 -> 200 N): outputs, state, counters and generator equal."""
    params = PlatformParameters(weight_amplitude=45.0, x_h=0.03)
    noise = NOISES[case]
    sim, largest = noisy_run(
        lib, params, IntegratorSettings(integrator=integrator), noise, 1500, load=lambda t: 200.0 * (t > 0.7)
    )
    deviations = PyMeasurementNoise(**noise).deviations()
    for deviation, worst in zip(deviations, largest):
        assert (worst > 0.0) == (deviation > 0.0)  # a zero deviation keeps the exact value
        assert worst < 6.0 * deviation or deviation == 0.0
    assert sim.stats.steps >= 1500


def test_random_noisy_loops_with_tight_tolerances_and_end_stops(lib) -> None:
    """Random parameters, tolerances, seeds and deviations, 20 ms steps that reject: 10 loops of 150 steps."""
    rng = random.Random(6)
    from test_native_plant import full_random_parameters

    for _ in range(10):
        params = dataclasses.replace(full_random_parameters(rng), l0=0.5)
        settings = IntegratorSettings(
            rtol=rng.choice([1e-5, 1e-8, 1e-10]),
            atol=rng.choice([1e-9, 1e-12]),
            integrator=rng.choice([0, 1]),
        )
        noise = random_noise(rng, bad=0.0)
        noise.update({name: rng.choice([0.0, 1e-4, 1e-2]) for name in NOISE_FIELDS})
        noisy_run(lib, params, settings, noise, 150, dt=rng.choice([1e-3, 2e-2]))


def test_without_noise_nothing_is_drawn_and_outputs_are_the_state(lib) -> None:
    """All deviations 0 (any seed): publish = the noise-free outputs = Python's, the generator never moves."""
    params = PlatformParameters()
    noise = {"noise_l": 0.0, "noise_dl": -0.0, "noise_gamma": 0.0, "noise_dgamma": 0.0, "noise_seed": 99}
    plant = NoisyPlant(lib, params, IntegratorSettings(), noise)
    sim = PlatformSimulator(params, noise=PyMeasurementNoise(**noise))
    seeded = c_source_bytes(plant.platform.state.noise)
    assert seeded == py_source_bytes(PyGaussianSource(99))
    assert plant.platform.noise_enabled == 0
    for k in range(300):
        forces = pd_forces(sim.t, sim.y)
        assert plant.step(forces, 0.0, 1e-3) == python_step(sim, forces, 0.0, 1e-3)
        published = plant.publish()
        outputs, message = _array(15), _message()
        assert lib.fdsc_platform_outputs(plant.platform, outputs, message, MESSAGE_SIZE) == 0
        assert (
            _bytes(published)
            == _bytes(outputs)
            == _bytes(python_publish(sim))
            == _bytes([*sim.y, *sim.pose(), *sim.applied])
        )
        assert c_source_bytes(plant.platform.state.noise) == seeded, k
    # the core without noise parameters (fdsc_platform_initialize) is the same simulator, seeded with 0
    bare = Platform()
    assert (
        lib.fdsc_platform_initialize(
            bare, c_params(params), c_settings(IntegratorSettings()), None, None, 0.0, None, 0
        )
        == 0
    )
    assert c_source_bytes(bare.state.noise) == py_source_bytes(PlatformSimulator(params).noise_source)
    assert bare.noise_enabled == 0


def test_measure_draws_eight_samples_in_channel_order(lib) -> None:
    """measure = y + deviation * the next 8 normals (l1, l2, l3, gamma, dl1, dl2, dl3, dgamma)."""
    noise = {"noise_l": 1e-3, "noise_dl": 2e-3, "noise_gamma": 3e-3, "noise_dgamma": 4e-3, "noise_seed": 5}
    plant = NoisyPlant(lib, PlatformParameters(), IntegratorSettings(), noise)
    reference = PyGaussianSource(5)
    deviations = PyMeasurementNoise(**noise).deviations()
    y = list(plant.platform.state.y)
    for _ in range(5):
        measured = _array(8)
        lib.fdsc_platform_measure(plant.platform, measured)
        expected = [v + s * reference.normal() for v, s in zip(y, deviations)]
        assert _bytes(measured) == _bytes(expected)


def test_state_save_and_restore_reproduce_the_noise_sequence(lib) -> None:
    """The generator is in FdscPlatformState: a restored state (in place or in a fresh simulator) repeats
    the same measured outputs, as Python's get_state/set_state does."""
    params = PlatformParameters(weight_amplitude=45.0)
    noise = NOISES[0] | {"noise_seed": 4242}
    sim = PlatformSimulator(params, noise=PyMeasurementNoise(**noise))
    plant = NoisyPlant(lib, params, IntegratorSettings(), noise)

    def advance(native: NoisyPlant, n: int) -> list[bytes]:
        rows = []
        for _ in range(n):
            forces = pd_forces(sim.t, sim.y)
            assert native.step(forces, 30.0, 1e-3) == python_step(sim, forces, 30.0, 1e-3)
            published = native.publish()
            assert _bytes(published) == _bytes(python_publish(sim))
            rows.append(_bytes(published) + c_source_bytes(native.platform.state.noise))
        return rows

    advance(plant, 250)
    plant.publish()  # an odd number of extra draws in between leaves a cached sample to restore
    python_publish(sim)
    saved_python = sim.get_state()
    saved_native = State()
    lib.fdsc_platform_get_state(plant.platform, saved_native)
    assert saved_native.noise.has_spare == int(saved_python["noise"]["has_spare"])
    first = advance(plant, 200)
    sim.set_state(saved_python)
    lib.fdsc_platform_set_state(plant.platform, saved_native)
    assert advance(plant, 200) == first
    other = NoisyPlant(lib, params, IntegratorSettings(), noise | {"noise_seed": 1})
    lib.fdsc_platform_set_state(other.platform, State.from_buffer_copy(bytes(saved_native)))
    sim.set_state(saved_python)
    assert advance(other, 200) == first
    assert len(set(first)) == 200  # the samples differ from step to step


# ------------------------------------------------------------------------------------------ set-up messages


def _python_slave_message(values: dict, noise: dict, q0, dq0) -> str | None:
    """str(exception) of the Platform4DOF slave's initialize_model (in process) with these start values."""
    from plant_fmu.platform4dof_fmu import Platform4DOF

    slave = Platform4DOF(instance_name="native-noise-test", resources=".", visible=False)
    for name, value in (*values.items(), *noise.items()):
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


def _python_core_message(values: dict, noise: dict, q0, dq0) -> str | None:
    settings = {k: v for k, v in values.items() if k in ("rtol", "atol", "integrator")}
    params = {k: v for k, v in values.items() if k not in settings}
    try:
        PlatformSimulator(
            PlatformParameters(**params),
            IntegratorSettings(**settings),
            q0,
            dq0 or (0.0,) * 4,
            noise=PyMeasurementNoise(**noise),
        )
    except ValueError as exc:
        return str(exc)
    return None


SETUP_CASES = [
    # (parameter and settings values, noise values, q0, dq0): the noise is checked after the parameters,
    # the settings and the stroke, before the initial state
    ({}, {"noise_l": -1.0}, None, None),
    ({}, {"noise_dl": math.nan}, None, None),
    ({}, {"noise_gamma": -math.inf}, None, None),
    ({}, {"noise_dgamma": -5e-324}, None, None),
    ({}, {"noise_l": -1.0, "noise_dl": math.nan}, None, None),
    ({"m_p": -1.0}, {"noise_l": -1.0}, None, None),
    ({"rtol": 0.0}, {"noise_l": -1.0}, None, None),
    ({}, {"noise_l": -1.0}, (0.9, 0.5, 0.5, 0.0), None),
    ({}, {"noise_l": -1.0}, (0.5, 0.5, 0.5, math.nan), None),
    ({}, {"noise_l": -1.0}, None, (0.0, math.inf, 0.0, 0.0)),
    ({}, {"noise_l": 1e-5}, (0.5, 0.5, 0.5, math.nan), None),
    ({}, {"noise_l": 1e-5, "noise_seed": -3}, None, None),
    ({}, {"noise_l": -0.0, "noise_dgamma": 5e-324}, None, None),
]


@pytest.mark.parametrize("case", range(len(SETUP_CASES)))
def test_setup_with_noise_gives_the_slave_and_core_messages(lib, case: int) -> None:
    values, noise_values, q0, dq0 = SETUP_CASES[case]
    noise = {name: 0.0 for name in NOISE_FIELDS} | {"noise_seed": 0} | noise_values
    params, settings = Params(), Settings()
    lib.fdsc_platform_parameters_default(params)
    lib.fdsc_integrator_settings_default(settings)
    for name, value in values.items():
        setattr(settings if name in ("rtol", "atol", "integrator") else params, name, value)
    message = _message()
    q = _array(4, q0) if q0 is not None else None
    dq = _array(4, dq0) if dq0 is not None else None
    for function, expected in (
        (lib.fdsc_platform_setup_with_noise, _python_slave_message(values, noise, q0, dq0)),
        (lib.fdsc_platform_initialize_with_noise, _python_core_message(values, noise, q0, dq0)),
    ):
        plant = Platform()
        status = function(plant, params, settings, c_noise(noise), q, dq, 0.0, message, MESSAGE_SIZE)
        assert (message.value.decode() if status else None) == expected
        if not status:
            assert c_source_bytes(plant.state.noise) == py_source_bytes(PyGaussianSource(noise["noise_seed"]))


def test_publish_fails_with_the_pose_message_and_draws_nothing(lib) -> None:
    """A restored state whose legs describe no pose: publish fails as core.pose() does, before any draw."""
    params = PlatformParameters()
    noise = NOISES[0]
    plant = NoisyPlant(lib, params, IntegratorSettings(), noise)
    sim = PlatformSimulator(params, noise=PyMeasurementNoise(**noise))
    state = State.from_buffer_copy(bytes(plant.platform.state))
    state.y[0], state.y[1], state.y[2] = 0.0, 2.0, 0.0
    lib.fdsc_platform_set_state(plant.platform, state)
    sim.y[:3] = [0.0, 2.0, 0.0]
    before = c_source_bytes(plant.platform.state.noise)
    _, error = _python(python_publish, sim)
    assert error is not None
    with pytest.raises(ValueError) as raised:
        plant.publish()
    assert str(raised.value) == error
    assert c_source_bytes(plant.platform.state.noise) == before == py_source_bytes(sim.noise_source)


# ------------------------------------------------------------------------------------------ sanitizers

DRIVER_SOURCE = r"""
/* Reads requests from stdin, prints every result as hex (ASan/UBSan run of noise.c and platform.c). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "platform.h"

static int read_doubles(double *v, int n) {
    int i;
    for (i = 0; i < n; i++) {
        if (scanf("%la", &v[i]) != 1) return 0;
    }
    return 1;
}

static void print_source(const FdscGaussianSource *g) {
    printf(" %llx %llx %llx %llx %d %a", (unsigned long long)g->s[0], (unsigned long long)g->s[1],
           (unsigned long long)g->s[2], (unsigned long long)g->s[3], g->has_spare, g->spare);
}

int main(void) {
    char command[16];
    char message[FDSC_PLATFORM_MESSAGE_SIZE];
    FdscPlatform *plant = malloc(sizeof *plant); /* on the heap: ASan checks its bounds */
    int i;
    if (plant == NULL) return 5;
    while (scanf("%15s", command) == 1) {
        if (strcmp(command, "normals") == 0) {
            FdscGaussianSource g;
            long long seed;
            int n;
            if (scanf("%lld %d", &seed, &n) != 2) return 2;
            fdsc_gaussian_seed(&g, seed);
            printf("%llx", (unsigned long long)fdsc_gaussian_next_u64(&g));
            printf(" %a", fdsc_gaussian_uniform(&g));
            for (i = 0; i < n; i++) printf(" %a", fdsc_gaussian_normal(&g));
            print_source(&g);
            printf("\n");
        } else if (strcmp(command, "setup") == 0) {
            /* 25 parameters, rtol, atol, integrator, 4 deviations, seed, q0[4], dq0[4] */
            FdscPlatformParameters params;
            FdscIntegratorSettings settings;
            FdscMeasurementNoise noise;
            double v[25 + 2 + 4 + 8];
            int status;
            fdsc_integrator_settings_default(&settings);
            if (!read_doubles(v, 27) || scanf("%d", &settings.integrator) != 1 || !read_doubles(v + 27, 4)
                || scanf("%lld", &noise.noise_seed) != 1 || !read_doubles(v + 31, 8))
                return 2;
            for (i = 0; i < 25; i++) *fdsc_platform_parameter(&params, i) = v[i];
            settings.rtol = v[25];
            settings.atol = v[26];
            noise.noise_l = v[27];
            noise.noise_dl = v[28];
            noise.noise_gamma = v[29];
            noise.noise_dgamma = v[30];
            status = fdsc_platform_setup_with_noise(plant, &params, &settings, &noise, v + 31, v + 35, 0.0,
                                                    message, sizeof message);
            if (status) {
                printf("1 %s\n", message);
            } else {
                double outputs[15];
                status = fdsc_platform_publish(plant, outputs, message, sizeof message);
                printf("%d", status);
                for (i = 0; i < 15; i++) printf(" %a", status ? 0.0 : outputs[i]);
                printf("\n");
            }
        } else if (strcmp(command, "step") == 0) {
            /* forces[4], F_dist, dt: step, publish, print outputs, counters and the generator */
            double v[6], outputs[15];
            int status;
            if (!read_doubles(v, 6)) return 2;
            fdsc_platform_set_inputs(plant, v, v[4]);
            status = fdsc_platform_step(plant, v[5], message, sizeof message);
            if (status) {
                printf("1 %s\n", message);
                continue;
            }
            if (fdsc_platform_publish(plant, outputs, message, sizeof message)) {
                printf("2 %s\n", message);
                continue;
            }
            printf("0");
            for (i = 0; i < 15; i++) printf(" %a", outputs[i]);
            printf(" %a %lld %lld %lld %lld", plant->state.h, plant->state.steps, plant->state.rejected,
                   plant->state.model_evaluations, plant->state.end_stop_hits);
            print_source(&plant->state.noise);
            printf("\n");
        } else {
            return 3;
        }
    }
    free(plant);
    return 0;
}
"""


def _hex(x: float) -> str:
    return float.hex(float(x))


def _source_text(source: PyGaussianSource) -> str:
    return " ".join(f"{w:x}" for w in source.s) + f" {int(source.has_spare)} {_hex(source.spare)}"


def _same_fields(got: str, want: str) -> bool:
    """Lines equal field by field; hex floats compared by their bits (C's %a and float.hex differ in form)."""
    a, b = got.rstrip().split(" "), want.rstrip().split(" ")
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x == y:
            continue
        if not (x.startswith(("0x", "-0x")) and y.startswith(("0x", "-0x"))):
            return False
        if struct.pack("<d", float.fromhex(x)) != struct.pack("<d", float.fromhex(y)):
            return False
    return True


def test_sanitizers_on_generator_and_noisy_trajectories(tmp_path: Path) -> None:
    """noise.c and platform.c under -fsanitize=address,undefined: 0 findings, and Python's numbers."""
    driver = tmp_path / "noise_driver.c"
    driver.write_text(DRIVER_SOURCE)
    executable = tmp_path / "noise_driver"
    includes = [f"-I{ROOT / i}" for i in INCLUDES]
    subprocess.run(
        ["gcc", *CFLAGS, *SANITIZE, *includes, "-o", str(executable), str(driver)]
        + [str(ROOT / s) for s in SOURCES]
        + ["-lm"],
        check=True,
        capture_output=True,
        text=True,
    )
    rng = random.Random(7)
    commands: list[str] = []
    expected: list[str] = []
    for seed in random_seeds(rng, 1000):
        n = rng.randint(0, 9)
        python = PyGaussianSource(seed)
        first = python.next_u64()
        uniform = python.uniform()
        normals = [python.normal() for _ in range(n)]
        commands.append(f"normals {seed} {n}")
        expected.append(
            f"{first:x} {_hex(uniform)} " + "".join(f"{_hex(v)} " for v in normals) + _source_text(python)
        )
    fields = [f.name for f in dataclasses.fields(PlatformParameters)]
    steps = 0
    for run in range(24):
        params = PlatformParameters(weight_amplitude=rng.choice([0.0, 45.0]), x_h=rng.uniform(-0.05, 0.05))
        noise = random_noise(rng, bad=0.15 if run % 4 == 3 else 0.0)
        integrator = rng.choice([0, 1])
        settings = IntegratorSettings(integrator=integrator)
        q0 = [params.l0 + rng.uniform(-0.02, 0.02) for _ in range(3)] + [rng.uniform(-0.5, 0.5)]
        dq0 = [rng.uniform(-0.1, 0.1) for _ in range(4)]
        if run % 8 == 5:
            dq0[2] = math.nan  # an initial state the simulator refuses (after the noise check)
        values = [getattr(params, f) for f in fields] + [settings.rtol, settings.atol]
        commands.append(
            "setup "
            + " ".join(map(_hex, values))
            + f" {integrator} "
            + " ".join(_hex(noise[f]) for f in NOISE_FIELDS)
            + f" {noise['noise_seed']} "
            + " ".join(map(_hex, [*q0, *dq0]))
        )
        message = _python_slave_message(
            {"weight_amplitude": params.weight_amplitude, "x_h": params.x_h, "integrator": integrator},
            noise,
            q0,
            dq0,
        )
        if message is not None:
            expected.append(f"1 {message}")
            continue
        sim = PlatformSimulator(params, settings, tuple(q0), tuple(dq0), noise=PyMeasurementNoise(**noise))
        measured = python_publish(sim)
        expected.append("0 " + " ".join(map(_hex, measured)))
        for k in range(150):
            forces = pd_forces(sim.t, measured[:8])
            F_dist = 150.0 if k > 70 else 0.0
            dt = rng.choice([1e-3, 1e-3, 5e-3]) if k != 100 else -1.0
            commands.append("step " + " ".join(map(_hex, [*forces, F_dist, dt])))
            error = python_step(sim, forces, F_dist, dt)
            if error is not None:
                expected.append(f"1 {error}")
                continue
            measured = python_publish(sim)
            counters = [sim.stats.steps, sim.stats.rejected, sim.model_evaluations, sim.end_stop_hits]
            expected.append(
                "0 "
                + " ".join(map(_hex, measured))
                + f" {_hex(sim.h)} "
                + " ".join(map(str, counters))
                + " "
                + _source_text(sim.noise_source)
            )
            steps += 1
    environment = dict(os.environ, ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="print_stacktrace=1")
    result = subprocess.run(
        [str(executable)],
        input="\n".join(commands) + "\n",
        capture_output=True,
        text=True,
        timeout=600,
        env=environment,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stderr == ""
    lines = result.stdout.splitlines()
    assert len(lines) == len(expected)
    wrong = [k for k, (got, want) in enumerate(zip(lines, expected)) if not _same_fields(got, want)]
    assert wrong == [], (lines[wrong[0]], expected[wrong[0]]) if wrong else None
    assert steps > 2000
