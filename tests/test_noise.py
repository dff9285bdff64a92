"""Tests of the sensor noise (plant_fmu/noise.py, PlatformSimulator.measure, the Platform4DOF FMU)."""

from __future__ import annotations

import ctypes
import json
import math
import shutil
import struct

import numpy as np
import pytest
from fmi_helpers import Slave

from plant_fmu.noise import MASK64, GaussianSource, MeasurementNoise, add_noise, splitmix64
from plant_fmu.parameters import PlatformParameters
from plant_fmu.platform import PlatformSimulator

MEASURED = ("l1", "l2", "l3", "gamma", "dl1", "dl2", "dl3", "dgamma")
POSE = ("pz", "alpha", "beta")
NOISE = {"noise_l": 1e-5, "noise_dl": 1e-3, "noise_gamma": 2e-5, "noise_dgamma": 3e-3}
EMPTY = PlatformParameters(m_h=0.0)  # open loop: without the person the platform does not tip over
HOLD = (10.0 + 30.0 / 3.0) * 9.8  # gravity of the empty platform per leg [N]


@pytest.fixture(scope="module")
def plant_fmu(fmu_dir):
    return fmu_dir / "Platform4DOF.fmu"


# ------------------------------------------------------------------------------------------ generator


def test_splitmix64_reference_values() -> None:
    """The first outputs of splitmix64 from 0, as printed by the reference C code (prng.di.unimi.it)."""
    x, outputs = 0, []
    for _ in range(4):
        x, out = splitmix64(x)
        outputs.append(out)
    assert outputs == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F, 0xF88BB8A8724C81EC]


_C_REFERENCE = r"""
#include "fdsc_fp.h"
#include <math.h>
#include <stdint.h>

/* xoshiro256** 1.0 and splitmix64, as published by Blackman and Vigna (prng.di.unimi.it) */
static uint64_t rotl(const uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }

static uint64_t splitmix64_next(uint64_t *x) {
    uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static uint64_t next(uint64_t *s) {
    const uint64_t result = rotl(s[1] * 5, 7) * 9;
    const uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

static void seed(int64_t value, uint64_t *s) {
    uint64_t x = (uint64_t)value;
    int i;
    for (i = 0; i < 4; i++) s[i] = splitmix64_next(&x);
}

void fill_u64(int64_t value, uint64_t *out, int n) {
    uint64_t s[4];
    int i;
    seed(value, s);
    for (i = 0; i < n; i++) out[i] = next(s);
}

void fill_normal(int64_t value, double *out, int n) {
    const double two_pi = 2.0 * 3.141592653589793;
    const double inv_2_53 = 1.0 / 9007199254740992.0;
    uint64_t s[4];
    int i;
    seed(value, s);
    for (i = 0; i + 1 < n; i += 2) {
        double u1 = 1.0 - (double)(next(s) >> 11) * inv_2_53;
        double u2 = (double)(next(s) >> 11) * inv_2_53;
        double r = sqrt(-2.0 * log(u1));
        double theta = two_pi * u2;
        out[i] = r * cos(theta);
        out[i + 1] = r * sin(theta);
    }
}
"""


@pytest.fixture(scope="module")
def c_reference(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    from native_helpers import compile_shared, load

    folder = tmp_path_factory.mktemp("noise_c")
    source = folder / "noise_reference.c"
    source.write_text(_C_REFERENCE)
    lib = load(compile_shared([source], "noise_reference", include_dirs=["fmu_support/native"]))
    lib.fill_u64.argtypes = (ctypes.c_int64, ctypes.POINTER(ctypes.c_uint64), ctypes.c_int)
    lib.fill_normal.argtypes = (ctypes.c_int64, ctypes.POINTER(ctypes.c_double), ctypes.c_int)
    return lib


@pytest.mark.parametrize("seed", [0, 1, 42, -1, -(2**31), 2**31 - 1])
def test_generator_and_normals_equal_the_c_reference_bit_for_bit(c_reference, seed: int) -> None:
    n = 20000
    words = (ctypes.c_uint64 * n)()
    c_reference.fill_u64(seed, words, n)
    source = GaussianSource(seed)
    assert [source.next_u64() for _ in range(n)] == list(words)
    normals = (ctypes.c_double * n)()
    c_reference.fill_normal(seed, normals, n)
    source = GaussianSource(seed)
    python = struct.pack(f"<{n}d", *(source.normal() for _ in range(n)))
    assert python == struct.pack(f"<{n}d", *normals)


def test_normal_statistics() -> None:
    """Moments, tail fractions and independence of 200 000 samples (each bound fails a wrong method)."""
    source = GaussianSource(2024)
    n = 200_000
    x = np.array([source.normal() for _ in range(n)])
    assert abs(x.mean()) < 4.0 / math.sqrt(n)  # 0.009: a shifted or one-sided method fails
    assert x.std() == pytest.approx(1.0, abs=0.01)  # 4.5 standard errors; sqrt(2) or 1/sqrt(2) fails
    assert np.mean(x**4) == pytest.approx(3.0, abs=0.08)  # Gaussian kurtosis: a uniform (1.8) fails
    assert np.mean(x**3) == pytest.approx(0.0, abs=0.05)
    assert np.mean(np.abs(x) < 1.0) == pytest.approx(0.682689, abs=0.005)
    assert np.mean(np.abs(x) > 3.0) == pytest.approx(0.0026998, abs=0.0006)
    # the cos and sin branches of one pair, and successive pairs, are uncorrelated
    assert abs(np.corrcoef(x[0::2], x[1::2])[0, 1]) < 0.01
    assert abs(np.corrcoef(x[:-2], x[2:])[0, 1]) < 0.01
    # and r^2 = -2 ln u1 is exponential with mean 2: the pair's squared radius
    assert np.mean(x[0::2] ** 2 + x[1::2] ** 2) == pytest.approx(2.0, abs=0.03)


def test_uniform_statistics_and_range() -> None:
    source = GaussianSource(5)
    u = np.array([source.uniform() for _ in range(100_000)])
    assert u.min() >= 0.0 and u.max() < 1.0
    assert u.mean() == pytest.approx(0.5, abs=0.004)
    assert u.var() == pytest.approx(1.0 / 12.0, abs=0.002)
    counts, _ = np.histogram(u, bins=10, range=(0.0, 1.0))
    assert counts.min() > 9500 and counts.max() < 10500


def test_seeds_are_deterministic_and_different_seeds_differ() -> None:
    a = [GaussianSource(7).normal() for _ in range(3)]
    first, second = GaussianSource(7), GaussianSource(7)
    assert [first.normal() for _ in range(1000)] == [second.normal() for _ in range(1000)]
    assert a[0] == GaussianSource(7).normal()
    streams = {}
    for seed in (0, 1, 2, -1, 123456):
        source = GaussianSource(seed)
        streams[seed] = tuple(source.normal() for _ in range(50))
    assert len(set(streams.values())) == len(streams)
    # different seeds give uncorrelated streams, not shifted copies
    s0 = GaussianSource(0)
    s1 = GaussianSource(1)
    x0 = np.array([s0.normal() for _ in range(20000)])
    x1 = np.array([s1.normal() for _ in range(20000)])
    assert abs(np.corrcoef(x0, x1)[0, 1]) < 0.03


def test_generator_state_restores_the_sequence_exactly_and_survives_json() -> None:
    source = GaussianSource(99)
    source.normal()  # leave a cached spare in the state
    state = json.loads(json.dumps(source.get_state(), allow_nan=False))
    assert state["has_spare"] is True
    first = [source.normal() for _ in range(101)]
    other = GaussianSource(0)
    other.set_state(state)
    assert [other.normal() for _ in range(101)] == first
    assert all(0 <= w <= MASK64 for w in other.s)


@pytest.mark.parametrize(
    ("state", "message"),
    [
        ({"s": [1, 2, 3], "has_spare": False, "spare": 0.0}, "needs 4 words"),
        ({"s": [1, 2, 3, -4], "has_spare": False, "spare": 0.0}, r"integers in \[0, 2\^64\), got -4"),
        ({"s": [1, 2, 3, 2**64], "has_spare": False, "spare": 0.0}, "got 18446744073709551616"),
        ({"s": [0, 0, 0, 0], "has_spare": False, "spare": 0.0}, "must not be all zero"),
        ({"s": [1, 2, 3, 4], "has_spare": 1, "spare": 0.0}, "spare must be a bool"),
        ({"s": [1, 2, 3, 4], "has_spare": True, "spare": math.nan}, "nan"),
    ],
)
def test_malformed_generator_state_is_refused(state: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        GaussianSource().set_state(state)


# ------------------------------------------------------------------------------------------ settings


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"noise_l": -1e-5}, "noise_l must be >= 0 m, got -1e-05"),
        ({"noise_dl": -0.001}, "noise_dl must be >= 0 m/s, got -0.001"),
        ({"noise_gamma": -2.0}, "noise_gamma must be >= 0 rad, got -2.0"),
        ({"noise_dgamma": -3.0}, "noise_dgamma must be >= 0 rad/s, got -3.0"),
        ({"noise_l": math.nan}, "noise_l must be a finite number, got nan"),
        ({"noise_dgamma": math.inf}, "noise_dgamma must be a finite number, got inf"),
        ({"noise_dl": True}, "noise_dl must be a finite number, got True"),
        ({"noise_seed": 1.5}, r"noise_seed must be an integer in \[-2147483648, 2147483647\], got 1.5"),
        ({"noise_seed": 2**31}, "got 2147483648"),
        ({"noise_seed": True}, "got True"),
    ],
)
def test_invalid_noise_settings_name_the_value(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        MeasurementNoise(**kwargs)


def test_noise_is_off_by_default() -> None:
    noise = MeasurementNoise()
    assert not noise.enabled
    assert noise.deviations() == (0.0,) * 8
    assert MeasurementNoise(noise_dgamma=1e-9).enabled


def test_a_channel_with_zero_deviation_keeps_its_value_and_the_others_their_samples() -> None:
    values = [0.5, -0.0, 1.25, 0.0]
    out = add_noise(GaussianSource(3), (1.0, 0.0, 0.0, 1.0), values)
    reference = GaussianSource(3)
    samples = [reference.normal() for _ in range(4)]
    assert out[0] == 0.5 + samples[0] and out[3] == 0.0 + samples[3]
    assert struct.pack("<2d", *out[1:3]) == struct.pack("<2d", -0.0, 1.25)  # even the sign of zero


# ------------------------------------------------------------------------------------------ the simulator


def _deviations() -> np.ndarray:
    n = MeasurementNoise(**NOISE)
    return np.array(n.deviations())


def test_measured_outputs_have_the_requested_statistics_per_channel() -> None:
    simulator = PlatformSimulator(EMPTY, noise=MeasurementNoise(**NOISE, noise_seed=11))
    true = np.array(simulator.y)
    samples = np.array([simulator.measure() for _ in range(20000)]) - true
    scaled = samples / _deviations()
    assert np.all(np.abs(scaled.mean(axis=0)) < 0.03)  # 4.2 standard errors of 20 000 samples
    assert scaled.std(axis=0) == pytest.approx(np.ones(8), abs=0.025)
    correlation = np.corrcoef(scaled.T) - np.eye(8)
    assert np.max(np.abs(correlation)) < 0.035  # channels independent


def test_zero_noise_returns_the_state_bit_for_bit_and_draws_nothing() -> None:
    simulator = PlatformSimulator(EMPTY, noise=MeasurementNoise(noise_seed=4))
    simulator.set_inputs((HOLD + 5.0, HOLD, HOLD - 3.0, 1.0))
    words = list(simulator.noise_source.s)
    for _ in range(20):
        simulator.step(1e-3)
        measured = simulator.measure()
        assert struct.pack("<8d", *measured) == struct.pack("<8d", *simulator.y)
    assert simulator.noise_source.s == words


def test_noise_does_not_touch_the_true_state_or_pose() -> None:
    forces = (HOLD + 5.0, HOLD - 2.0, HOLD + 1.0, 2.0)
    clean = PlatformSimulator(EMPTY)
    noisy = PlatformSimulator(EMPTY, noise=MeasurementNoise(**NOISE, noise_seed=1))
    for sim in (clean, noisy):
        sim.set_inputs(forces)
    for _ in range(50):
        clean.step(1e-3)
        noisy.step(1e-3)
        measured = noisy.measure()
        assert noisy.y == clean.y
        assert noisy.pose() == clean.pose()
        assert all(m != y for m, y in zip(measured, noisy.y))


def test_simulator_state_restore_reproduces_the_noise_sequence() -> None:
    simulator = PlatformSimulator(EMPTY, noise=MeasurementNoise(**NOISE, noise_seed=8))
    simulator.set_inputs((HOLD, HOLD, HOLD, 0.0))
    for _ in range(3):
        simulator.step(1e-3)
        simulator.measure()
    state = json.loads(json.dumps(simulator.get_state()))
    first = []
    for _ in range(10):
        simulator.step(1e-3)
        first.append(simulator.measure())
    simulator.set_state(state)
    again = []
    for _ in range(10):
        simulator.step(1e-3)
        again.append(simulator.measure())
    assert again == first


# ------------------------------------------------------------------------------------------ the FMU


def _run_open_loop(slave: Slave, steps: int) -> tuple[np.ndarray, np.ndarray]:
    measured, pose = [], []
    slave.set(F1=HOLD + 2.0, F2=HOLD - 1.0, F3=HOLD, tau_gamma=0.5)
    for _ in range(steps):
        assert slave.step(1e-3) == 0, slave.errors()
        measured.append(slave.get(*MEASURED))
        pose.append(slave.get(*POSE))
    return np.array(measured), np.array(pose)


def test_fmu_declares_the_noise_parameters(plant_fmu) -> None:
    from fmpy import read_model_description

    md = read_model_description(str(plant_fmu))
    variables = {v.name: v for v in md.modelVariables}
    units = {"noise_l": "m", "noise_dl": "m/s", "noise_gamma": "rad", "noise_dgamma": "rad/s"}
    for name, unit in units.items():
        assert variables[name].causality == "parameter"
        assert variables[name].unit == unit
        assert float(variables[name].start) == 0.0
    assert variables["noise_seed"].type == "Integer"
    # appended: the value references of the existing variables did not move
    assert variables["F1"].valueReference == 0 and variables["l1"].valueReference == 5
    assert max(v.valueReference for v in md.modelVariables) == variables["noise_seed"].valueReference


def test_fmu_noise_statistics_true_pose_and_zero_noise_identity(plant_fmu) -> None:
    steps = 3000
    with Slave(plant_fmu, start={"m_h": 0.0}) as s:
        clean, clean_pose = _run_open_loop(s, steps)
    with Slave(plant_fmu, name="zero", start={"m_h": 0.0, "noise_seed": 5, **dict.fromkeys(NOISE, 0.0)}) as s:
        zero, zero_pose = _run_open_loop(s, steps)
    with Slave(plant_fmu, name="noisy", start={"m_h": 0.0, "noise_seed": 5, **NOISE}) as s:
        noisy, noisy_pose = _run_open_loop(s, steps)
    assert zero.tobytes() == clean.tobytes() and zero_pose.tobytes() == clean_pose.tobytes()
    # the true pose is the forward kinematics of the true state: identical with and without noise
    assert noisy_pose.tobytes() == clean_pose.tobytes()
    # the same open loop reproduced on the core: the noise-free outputs are the state itself
    core = PlatformSimulator(EMPTY)
    core.set_inputs((HOLD + 2.0, HOLD - 1.0, HOLD, 0.5))
    for k in range(5):
        core.step(1e-3)
        assert list(clean[k]) == core.y
    scaled = (noisy - clean) / _deviations()
    assert np.all(np.abs(scaled.mean(axis=0)) < 0.08)  # 4.4 standard errors of 3000 samples
    assert scaled.std(axis=0) == pytest.approx(np.ones(8), abs=0.06)


def test_fmu_seed_determinism_and_state_restore(plant_fmu) -> None:
    start = {"m_h": 0.0, "noise_seed": 77, **NOISE}
    with Slave(plant_fmu, start=start) as a, Slave(plant_fmu, name="b", start=start) as b:
        assert np.array_equal(_run_open_loop(a, 200)[0], _run_open_loop(b, 200)[0])
    with (
        Slave(plant_fmu, start={**start, "noise_seed": 78}) as c,
        Slave(plant_fmu, name="d", start=start) as d,
    ):
        assert not np.any(_run_open_loop(c, 50)[0] == _run_open_loop(d, 50)[0])
    with Slave(plant_fmu, start=start) as s:
        _run_open_loop(s, 100)
        state = s.fmu.getFMUstate()
        blob = s.fmu.serializeFMUstate(state)
        t_saved = s.t
        first = _run_open_loop(s, 100)[0]
        s.fmu.setFMUstate(state)
        s.t = t_saved
        again = _run_open_loop(s, 100)[0]
        s.fmu.freeFMUstate(state)
    assert again.tobytes() == first.tobytes()
    with Slave(plant_fmu, name="other", start=start) as s:
        s.fmu.setFMUstate(s.fmu.deSerializeFMUstate(blob))
        s.t = t_saved
        assert _run_open_loop(s, 100)[0].tobytes() == first.tobytes()


def test_fmu_refuses_invalid_noise_parameters(plant_fmu) -> None:
    with Slave(plant_fmu, start={"noise_dl": -0.001}) as s:
        assert "noise_dl must be >= 0 m/s, got -0.001" in s.errors()
        assert s.step() == 2
