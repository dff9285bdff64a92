"""The observer DSC in C (controller_fmu/native/observer_dsc.c, control_law = 1) against the Python core.

Initialization in the slave's order with its messages (robot, gains, channels, bandwidths, control_law and
its contradiction with use_fuzzy, nominal model, limits), single evaluations for both nominal models with
saturation, clipping of d_hat and non-finite intermediate values, long random evaluate/advance/step/reset
sequences with every refusal, state round trips, closed loops of the C controller and the C plant (with
sensor noise and load steps) against the in-process Python slaves' logic; and the same under ASan/UBSan
through a driver executable. Floats are compared as packed bytes (-0.0 against 0.0 counts).
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import random
import struct
import subprocess
from pathlib import Path
from types import SimpleNamespace

import pytest
import test_native_plant as nplant
from native_helpers import CFLAGS, ROOT, SANITIZE, compile_shared, load
from test_native_controller import (
    FUZZY_NAMES,
    GAIN_FIELDS,
    Controller,
    Output,
    Parameters,
    State,
    _mutate,
    random_joint_state,
    random_parameters,
    random_pose,
)
from test_native_controller import SOURCES as CONTROLLER_SOURCES
from test_native_controller import c_parameters as paper_parameters

from controller_fmu.dsc import DSCGains, reference_to_joint_space
from controller_fmu.fuzzy import channels_from_values
from controller_fmu.fuzzy_dsc_controller_fmu import FuzzyDSCController
from controller_fmu.observer_dsc import ObserverDSCController, ObserverGains, make_controller
from controller_fmu.reference import ReferenceSettings, reference_pose
from plant_fmu.noise import MeasurementNoise as PyMeasurementNoise
from plant_fmu.parameters import ROBOT_FIELDS, PlatformParameters
from plant_fmu.platform import IntegratorSettings, PlatformSimulator

SOURCES = [*CONTROLLER_SOURCES, "plant_fmu/native/platform.c", "plant_fmu/native/noise.c"]
INCLUDES = ["controller_fmu/native", "plant_fmu/native", "fmu_support/native/common", "fmu_support/native"]
N_RANDOM = 1500
MESSAGE_SIZE = 1024

d = ctypes.c_double
c_double_p = ctypes.POINTER(d)
OUTPUT_VECTORS = ("u_unsaturated", "u", "e1", "e2", "F_ff", "xbar2", "x2d", "dx2d", "s", "d_hat")

LAYOUT_SOURCE = r"""
#include <stddef.h>
#include "dsc.h"
#include "observer_dsc.h"
#define F(type, field) offsetof(type, field)
static const size_t LAYOUT[] = {
    sizeof(FdscDscParameters), sizeof(FdscDscController), sizeof(FdscDscState), sizeof(FdscDscOutput),
    F(FdscDscParameters, control_law), F(FdscDscParameters, observer_bandwidth_l),
    F(FdscDscParameters, observer_bandwidth_gamma), F(FdscDscController, control_law),
    F(FdscDscController, bandwidth), F(FdscDscState, observer), F(FdscDscState, z), F(FdscDscState, z_base),
    F(FdscDscState, z_rate), F(FdscDscOutput, s), F(FdscDscOutput, d_hat)};
size_t law_test_layout(int i) { return i < (int)(sizeof LAYOUT / sizeof LAYOUT[0]) ? LAYOUT[i] : 0; }
"""

CTYPES_LAYOUT = [
    ctypes.sizeof(Parameters),
    ctypes.sizeof(Controller),
    ctypes.sizeof(State),
    ctypes.sizeof(Output),
    Parameters.control_law.offset,
    Parameters.observer_bandwidth_l.offset,
    Parameters.observer_bandwidth_gamma.offset,
    Controller.control_law.offset,
    Controller.bandwidth.offset,
    State.observer.offset,
    State.z.offset,
    State.z_base.offset,
    State.z_rate.offset,
    Output.s.offset,
    Output.d_hat.offset,
]


@pytest.fixture(scope="module")
def lib(tmp_path_factory: pytest.TempPathFactory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("nlaw")
    layout = out / "layout.c"
    layout.write_text(LAYOUT_SOURCE + nplant.LAYOUT_SHIM)
    library = load(compile_shared([*SOURCES, layout], "nlaw", INCLUDES))
    nplant._declare(library)
    P = ctypes.POINTER
    s, sz = ctypes.c_char_p, ctypes.c_size_t
    controller, state = P(Controller), P(State)
    signatures = {
        "fdsc_dsc_parameters_defaults": (None, (P(Parameters),)),
        "fdsc_dsc_init": (ctypes.c_int, (controller, P(Parameters), s, sz)),
        "fdsc_dsc_reset": (None, (state,)),
        "fdsc_observer_gains_validate": (ctypes.c_int, (d, d, s, sz)),
        "fdsc_dsc_evaluate": (
            ctypes.c_int,
            (controller, state, c_double_p, c_double_p, c_double_p, c_double_p, P(Output), s, sz),
        ),
        "fdsc_observer_dsc_evaluate": (
            ctypes.c_int,
            (controller, state, c_double_p, c_double_p, c_double_p, c_double_p, P(Output), s, sz),
        ),
        "fdsc_dsc_evaluate_inputs": (ctypes.c_int, (controller, state, c_double_p, P(Output), s, sz)),
        "fdsc_dsc_output_values": (None, (P(Output), c_double_p)),
        "fdsc_dsc_output_values_all": (None, (P(Output), c_double_p)),
        "fdsc_dsc_advance": (ctypes.c_int, (controller, state, d, s, sz)),
        "fdsc_observer_dsc_advance": (ctypes.c_int, (controller, state, d, s, sz)),
        "fdsc_dsc_step": (ctypes.c_int, (controller, state, d, s, sz)),
        "law_test_layout": (ctypes.c_size_t, (ctypes.c_int,)),
        "fdsc_platform_setup_with_noise": (
            ctypes.c_int,
            (
                P(nplant.Platform),
                P(nplant.Params),
                P(nplant.Settings),
                P(nplant.MeasurementNoise),
                c_double_p,
                c_double_p,
                d,
                s,
                sz,
            ),
        ),
        "fdsc_platform_publish": (ctypes.c_int, (P(nplant.Platform), c_double_p, s, sz)),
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


def _python_error(function, *args) -> tuple[object, str | None]:
    try:
        return function(*args), None
    except (ValueError, TypeError, OverflowError, ZeroDivisionError) as exc:
        return None, str(exc)


# ------------------------------------------------------------------------------------------ parameters


def random_law_parameters(rng: random.Random) -> dict:
    """random_parameters of the nctrl tests for the observer DSC: control_law 1, no fuzzy, random L."""
    p = random_parameters(rng)
    p["use_fuzzy"] = False
    p["control_law"] = 1
    p["observer_bandwidth_l"] = rng.choice([40.0, rng.uniform(1.0, 200.0)])
    p["observer_bandwidth_gamma"] = rng.choice([40.0, rng.uniform(1.0, 200.0)])
    return p


def c_parameters(p: dict) -> Parameters:
    out = paper_parameters(p)
    out.control_law = p.get("control_law", 0)
    out.observer_bandwidth_l = p.get("observer_bandwidth_l", 40.0)
    out.observer_bandwidth_gamma = p.get("observer_bandwidth_gamma", 40.0)
    return out


def python_controller(p: dict):
    """The slave's initialize_model on these values (make_controller; raises as it does)."""
    params = PlatformParameters(**p["robot"]).without_person()
    gains = DSCGains(**p["gains"])
    channels = channels_from_values(dict(zip(FUZZY_NAMES, p["coefficients"])), p["delta_l"], p["delta_gamma"])
    observer = ObserverGains(p.get("observer_bandwidth_l", 40.0), p.get("observer_bandwidth_gamma", 40.0))
    return make_controller(
        params,
        gains,
        channels,
        use_fuzzy=bool(p["use_fuzzy"]),
        nominal_model=int(p["nominal_model"]),
        F_max=p["F_max"],
        tau_max=p["tau_max"],
        control_law=int(p.get("control_law", 0)),
        observer=observer,
    )


def slave_values(p: dict) -> dict:
    """The FuzzyDSCController variable values that stand for the parameter set p."""
    values = {name: p["gains"][name] for name in GAIN_FIELDS}
    values.update({name: p["robot"][name] for name in ROBOT_FIELDS})
    values.update(dict(zip(FUZZY_NAMES, p["coefficients"])))
    for name in ("delta_l", "delta_gamma", "nominal_model", "F_max", "tau_max"):
        values[name] = p[name]
    values["use_fuzzy"] = bool(p["use_fuzzy"])
    for name, default in (
        ("control_law", 0),
        ("observer_bandwidth_l", 40.0),
        ("observer_bandwidth_gamma", 40.0),
    ):
        values[name] = p.get(name, default)
    return values


def new_slave(p: dict) -> FuzzyDSCController:
    slave = FuzzyDSCController(instance_name="native-law-test", resources=".", visible=False)
    for name, value in slave_values(p).items():
        slave.set_value(name, value)
    return slave


def slave_message(p: dict) -> str | None:
    """str(exception) of the slave's initialize_model for these values, or None."""
    try:
        new_slave(p).initialize_model()
    except (ValueError, TypeError) as exc:
        return str(exc)
    return None


def c_controller(lib: ctypes.CDLL, p: dict) -> Controller:
    controller = Controller()
    message = _message()
    status = lib.fdsc_dsc_init(ctypes.byref(controller), ctypes.byref(c_parameters(p)), message, MESSAGE_SIZE)
    assert status == 0, message.value
    return controller


def test_struct_layout_matches_the_header(lib) -> None:
    assert [lib.law_test_layout(i) for i in range(len(CTYPES_LAYOUT))] == CTYPES_LAYOUT


def test_defaults_are_the_variable_table_start_values(lib) -> None:
    defaults = Parameters()
    lib.fdsc_dsc_parameters_defaults(ctypes.byref(defaults))
    table = {v.name: v.start for v in FuzzyDSCController.table.variables}
    for name in ("control_law", "observer_bandwidth_l", "observer_bandwidth_gamma", "use_fuzzy"):
        assert getattr(defaults, name) == table[name], name
    gains = ObserverGains()
    assert (defaults.observer_bandwidth_l, defaults.observer_bandwidth_gamma) == (
        gains.observer_bandwidth_l,
        gains.observer_bandwidth_gamma,
    )


BANDWIDTHS = [40.0, 1e-300, 5e-324, 1e300, 0.0, -0.0, -1.0, math.nan, math.inf, -math.inf]


def test_observer_gains_messages(lib) -> None:
    message = _message()
    for l_value in BANDWIDTHS:
        for gamma_value in BANDWIDTHS:
            _, error = _python_error(ObserverGains, l_value, gamma_value)
            status = lib.fdsc_observer_gains_validate(l_value, gamma_value, message, MESSAGE_SIZE)
            assert (message.value.decode() if status else None) == error, (l_value, gamma_value)


def _mutate_law(rng: random.Random, p: dict) -> dict:
    """p with the law's parameters made contradictory or invalid (or another parameter, as nctrl does)."""
    p = dict(p)
    where = rng.random()
    if where < 0.2:
        p["control_law"] = rng.choice([-1, 2, 7, -(2**31), 2**31 - 1])
    elif where < 0.4:
        p["control_law"], p["use_fuzzy"] = 1, True
    elif where < 0.6:
        p[rng.choice(["observer_bandwidth_l", "observer_bandwidth_gamma"])] = rng.choice(BANDWIDTHS[3:])
    elif where < 0.7:
        p["control_law"] = 0
        p["use_fuzzy"] = rng.random() < 0.5
        p[rng.choice(["observer_bandwidth_l", "observer_bandwidth_gamma"])] = rng.choice(BANDWIDTHS)
    else:
        p = _mutate(rng, p)
        for name in ("control_law", "observer_bandwidth_l", "observer_bandwidth_gamma"):
            p.setdefault(name, 1 if name == "control_law" else 40.0)
    if rng.random() < 0.2:  # two faults: the first in the slave's order wins
        p = _mutate(rng, p)
    return p


def test_initialization_checks_and_messages_equal_the_slave(lib) -> None:
    """2000 parameter sets, most of them refused: fdsc_dsc_init says what initialize_model says."""
    rng = random.Random(21)
    message = _message()
    refused = 0
    for _ in range(2000):
        p = _mutate_law(rng, random_law_parameters(rng))
        error = slave_message(p)
        controller = Controller()
        status = lib.fdsc_dsc_init(
            ctypes.byref(controller), ctypes.byref(c_parameters(p)), message, MESSAGE_SIZE
        )
        assert (message.value.decode() if status else None) == error, p
        if error is not None:
            refused += 1
            continue
        core = python_controller(p)
        assert controller.control_law == p["control_law"]
        assert isinstance(core, ObserverDSCController) == (p["control_law"] == 1)
        if isinstance(core, ObserverDSCController):
            assert _bytes(controller.bandwidth) == _bytes(core._bandwidth)
            assert controller.use_fuzzy == 0
    assert 1000 < refused < 1900


def test_the_contradiction_is_refused_with_the_documented_words(lib) -> None:
    p = random_law_parameters(random.Random(22)) | {"use_fuzzy": True}
    message = _message()
    assert (
        lib.fdsc_dsc_init(ctypes.byref(Controller()), ctypes.byref(c_parameters(p)), message, MESSAGE_SIZE)
        == 1
    )
    assert message.value.decode() == (
        "control_law = 1 (observer DSC) needs use_fuzzy = false, got use_fuzzy = True: "
        "the fuzzy feed-forward and the observer would both carry the load"
    )
    assert message.value.decode() == slave_message(p)


# ------------------------------------------------------------------------------------------ evaluate


def compare_output(out: Output, expected) -> None:
    for name in OUTPUT_VECTORS:
        assert _bytes(getattr(out, name)) == _bytes(getattr(expected, name, (0.0,) * 4)), (
            name
        )  # paper: s, d_hat 0
    assert [bool(v) for v in out.saturated] == list(expected.saturated)


def compare_state(state: State, core) -> None:
    """The C state against get_state() of the Python core (observer entries only where it has them)."""
    py = core.get_state()
    assert bool(state.initialized) == py["initialized"]
    if py["initialized"]:
        assert _bytes([*state.x2d, *state.xbar2]) == _bytes([*py["x2d"], *py["xbar2"]])
    observed = py.get("observer", False)
    assert bool(state.initialized and state.observer) == observed
    if observed:
        assert _bytes([*state.z, *state.z_base, *state.z_rate]) == _bytes(
            [*py["z"], *py["z_base"], *py["z_rate"]]
        )


def c_evaluate(lib, controller, state, q_ref, dq_ref, q, dq, out, message) -> int:
    return lib.fdsc_dsc_evaluate(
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


@pytest.mark.parametrize("nominal_model", [0, 1])
def test_evaluations_are_bit_identical(lib, nominal_model: int) -> None:
    """1500 controllers x (evaluate, advance) x 3: saturation (small limits), clipping, refused inputs."""
    rng = random.Random(30 + nominal_model)
    message = _message()
    out = Output()
    evaluated = clipped = saturated = 0
    for case in range(N_RANDOM):
        p = random_law_parameters(rng)
        p["nominal_model"] = nominal_model
        if case % 3 == 0:  # small limits: the command saturates and the estimate clips
            p["F_max"], p["tau_max"] = rng.uniform(1.0, 200.0), rng.uniform(0.1, 20.0)
        core = python_controller(p)
        controller = c_controller(lib, p)
        state = State()
        lib.fdsc_dsc_reset(ctypes.byref(state))
        for _ in range(3):
            q, dq = random_joint_state(rng, p["robot"])
            q_ref, dq_ref = random_joint_state(rng, p["robot"], wild=0.0)
            if rng.random() < 0.02:
                rng.choice([q_ref, dq_ref, q, dq])[rng.randrange(4)] = rng.choice([math.nan, math.inf])
            expected, error = _python_error(core.evaluate, q_ref, dq_ref, q, dq)
            status = c_evaluate(lib, controller, state, q_ref, dq_ref, q, dq, out, message)
            if error is None:
                assert status == 0, message.value
                compare_output(out, expected)
                evaluated += 1
                clipped += any(abs(v) == limit for v, limit in zip(expected.d_hat, core._limits))
                saturated += any(expected.saturated)
            else:
                assert status == 1 and message.value.decode() == error
            compare_state(state, core)
            dt = rng.choice([1e-3, rng.uniform(1e-4, 0.01)])
            _, error = _python_error(core.advance, dt)
            status = lib.fdsc_dsc_advance(
                ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE
            )
            assert (message.value.decode() if status else None) == error
            compare_state(state, core)
    assert evaluated > 3 * N_RANDOM * 0.9
    assert clipped > 200 and saturated > 500


@pytest.mark.parametrize("nominal_model", [0, 1])
def test_signed_zeros_propagate_as_in_python(lib, nominal_model: int) -> None:
    """Rates and references made of +0.0 and -0.0 (with the legs at l0): the sign of every zero of the
    outputs and of z, z_base, z_rate is Python's (the observer's row sums start at the first product)."""
    rng = random.Random(32 + nominal_model)
    message = _message()
    out = Output()
    negative_zeros = 0
    for _ in range(400):
        p = random_law_parameters(rng) | {"nominal_model": nominal_model}
        core = python_controller(p)
        controller = c_controller(lib, p)
        state = State()
        q = [p["robot"]["l0"]] * 3 + [rng.choice([0.0, -0.0])]
        for _ in range(3):
            dq = [rng.choice([0.0, -0.0]) for _ in range(4)]
            dq_ref = [rng.choice([0.0, -0.0]) for _ in range(4)]
            expected = core.evaluate(q, dq_ref, q, dq)
            assert c_evaluate(lib, controller, state, q, dq_ref, q, dq, out, message) == 0, message.value
            compare_output(out, expected)
            compare_state(state, core)
            negative_zeros += sum(math.copysign(1.0, v) < 0 for v in (*state.z, *state.z_base, *expected.s))
            core.advance(1e-3)
            assert (
                lib.fdsc_dsc_advance(
                    ctypes.byref(controller), ctypes.byref(state), 1e-3, message, MESSAGE_SIZE
                )
                == 0
            )
            compare_state(state, core)
    assert negative_zeros > 100


def test_huge_rates_give_the_same_infinities_and_nans(lib) -> None:
    """|dq| near 1e308: the momentum overflows, z - p is inf - inf = NaN, which the observer's clip passes
    (unlike DSC's min/max) into d_hat, z_base, u and z_rate; every bit equals Python's."""
    p = random_law_parameters(random.Random(23)) | {"nominal_model": 0, "gains": DSCGains().__dict__}
    message = _message()
    out = Output()
    q = [p["robot"]["l0"]] * 3 + [0.0]
    nan_seen = inf_seen = 0
    for dq in ([1e308, -1e308, 0.0, 1e308], [1e306, 1e306, -1e306, -1e306], [1e3, -1e3, 1e-3, -1e3]):
        core = python_controller(p)
        controller = c_controller(lib, p)
        state = State()
        for rates in (dq, [0.0] * 4, dq):
            expected = core.evaluate(q, [0.0] * 4, q, rates)
            assert c_evaluate(lib, controller, state, q, [0.0] * 4, q, rates, out, message) == 0
            compare_output(out, expected)
            compare_state(state, core)
            nan_seen += any(math.isnan(v) for v in expected.d_hat)
            inf_seen += any(math.isinf(v) for v in state.z)
            core.advance(1e-3)
            assert (
                lib.fdsc_dsc_advance(
                    ctypes.byref(controller), ctypes.byref(state), 1e-3, message, MESSAGE_SIZE
                )
                == 0
            )
            compare_state(state, core)
    assert nan_seen and inf_seen


def test_paper_law_leaves_s_and_d_hat_zero_and_publishes_them(lib) -> None:
    """control_law 0 through the same entry points: s, d_hat zeros, the 20 published values as the slave's."""
    rng = random.Random(24)
    message = _message()
    out = Output()
    for _ in range(300):
        p = random_law_parameters(rng) | {"control_law": 0, "use_fuzzy": rng.random() < 0.5}
        slave = new_slave(p)
        slave.initialize_model()
        controller = c_controller(lib, p)
        state = State()
        for _ in range(3):
            q, dq = random_joint_state(rng, p["robot"], wild=0.0)
            pose, rates = random_pose(rng, wild=0.0)
            compare_slave_outputs(lib, slave, controller, state, [*pose, *rates, *q, *dq], out, message)
            assert _bytes([*out.s, *out.d_hat]) == _bytes([0.0] * 8)


def compare_slave_outputs(lib, slave, controller, state, inputs, out, message) -> str | None:
    """refresh_outputs of the slave and fdsc_dsc_evaluate_inputs + fdsc_dsc_output_values_all: same values,
    or the same refusal; returns the refusal."""
    for name, value in zip(INPUT_NAMES, inputs):
        slave.set_value(name, value)
    _, error = _python_error(slave.refresh_outputs)
    status = lib.fdsc_dsc_evaluate_inputs(
        ctypes.byref(controller), ctypes.byref(state), _vec(inputs), ctypes.byref(out), message, MESSAGE_SIZE
    )
    if error is not None and not error.startswith("output "):
        assert status == 1 and message.value.decode() == error
        return error
    assert status == 0, message.value
    values = _vec([0.0] * 20)
    lib.fdsc_dsc_output_values_all(ctypes.byref(out), values)
    if error is None:
        assert _bytes(values) == _bytes(slave.value(n) for n in OUTPUT_NAMES)
    else:  # the slave's publish refuses a non-finite output: the values are not finite in C either
        assert not all(math.isfinite(v) for v in values)
    first = _vec([0.0] * 16)
    lib.fdsc_dsc_output_values(ctypes.byref(out), first)
    assert _bytes(first) == _bytes(values[:16])
    return error


INPUT_NAMES = [v.name for v in FuzzyDSCController.table.variables if v.causality == "input"]
OUTPUT_NAMES = [v.name for v in FuzzyDSCController.table.variables if v.causality == "output"]


# ------------------------------------------------------------------------------------------ sequences


def test_long_random_sequences_with_every_refusal(lib) -> None:
    """120 controllers x 150 calls of evaluate (the slave's refresh_outputs), advance, the slave's
    step_model (dt near 2 tau and 2/L, 0, negative, NaN) and reset: outputs, states, messages equal."""
    rng = random.Random(25)
    message = _message()
    out = Output()
    steps = refusals = 0
    seen = set()
    for case in range(120):
        p = random_law_parameters(rng)
        if case % 4 == 0:
            p["F_max"], p["tau_max"] = rng.uniform(5.0, 100.0), rng.uniform(1.0, 10.0)
        slave = new_slave(p)
        slave.initialize_model()
        core = slave.core
        controller = c_controller(lib, p)
        state = State()
        q, dq = random_joint_state(rng, p["robot"], wild=0.0)
        bandwidths = (p["observer_bandwidth_l"], p["observer_bandwidth_gamma"])
        for _ in range(150):
            action = rng.random()
            if action < 0.03:
                core.reset()
                lib.fdsc_dsc_reset(ctypes.byref(state))
            elif action < 0.55:
                q = [v + rng.uniform(-0.003, 0.003) for v in q]
                dq = [v + rng.uniform(-0.1, 0.1) for v in dq]
                pose, rates = random_pose(rng, wild=0.01)
                if rng.random() < 0.05:  # a jump: the estimate clips
                    dq = [v * rng.uniform(5.0, 50.0) for v in dq]
                error = compare_slave_outputs(
                    lib, slave, controller, state, [*pose, *rates, *q, *dq], out, message
                )
                if error is not None:
                    seen.add(error.split(" ")[0])
            else:
                tau = p["gains"]["tau"]
                limit = 2.0 / min(bandwidths)
                dt = rng.choice(
                    [
                        1e-3,
                        rng.uniform(1e-4, 0.01),
                        2.0 * tau,
                        limit,
                        limit * (1 - 1e-16),
                        0.0,
                        -1e-3,
                        math.nan,
                    ]
                )
                if rng.random() < 0.5:
                    _, error = _python_error(core.advance, dt)
                    status = lib.fdsc_dsc_advance(
                        ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE
                    )
                else:
                    stepper = SimpleNamespace(core=core, _inputs_changed=False)
                    _, error = _python_error(FuzzyDSCController.step_model, stepper, 0.0, dt)
                    status = lib.fdsc_dsc_step(
                        ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE
                    )
                assert (message.value.decode() if status else None) == error
                steps += error is None
                if error is not None:
                    refusals += 1
                    seen.add(error[:60])
            compare_state(state, core)
    assert steps > 1500 and refusals > 1500
    assert any("disturbance observer" in s or s.startswith("communication step") for s in seen)
    assert any(s.startswith("advance called before any evaluate: the f") for s in seen)
    assert any(s.startswith("dt must be finite") for s in seen)


def test_advance_refuses_a_step_too_long_for_either_bandwidth(lib) -> None:
    """dt L >= 2 names the bandwidth (legs checked first), both values and 2/L, whatever the filter state."""
    message = _message()
    p = random_law_parameters(random.Random(26)) | {"gains": DSCGains(tau=1.0).__dict__}
    for l_value, gamma_value, dt in (
        (40.0, 40.0, 0.05),
        (10.0, 80.0, 0.025),
        (80.0, 10.0, 0.025),
        (3.0, 7.0, 0.3),
    ):
        p |= {"observer_bandwidth_l": l_value, "observer_bandwidth_gamma": gamma_value}
        core = python_controller(p)
        controller = c_controller(lib, p)
        for evaluated in (False, True):
            state = State()
            if evaluated:
                q = [p["robot"]["l0"]] * 3 + [0.0]
                core.evaluate(q, [0.0] * 4, q, [0.0] * 4)
                assert c_evaluate(lib, controller, state, q, [0.0] * 4, q, [0.0] * 4, Output(), message) == 0
            before = bytes(state)
            _, error = _python_error(core.advance, dt)
            assert error is not None and "disturbance observer" in error
            assert (
                lib.fdsc_observer_dsc_advance(
                    ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE
                )
                == 1
            )
            assert message.value.decode() == error and bytes(state) == before
    assert message.value.decode() == (
        "communication step dt = 0.3 s is too long for the disturbance observer (explicit Euler with "
        "observer_bandwidth_gamma = 7.0 1/s is stable only for dt < 2/observer_bandwidth_gamma = "
        "0.2857142857142857 s)"
    )


def test_filter_started_without_observer_refuses_to_advance(lib) -> None:
    """Exact nominal model, legs that describe no pose: the first evaluation fails after starting the filter
    but before the observer, as in Python; advance then names the observer state."""
    message = _message()
    p = random_law_parameters(random.Random(27)) | {"nominal_model": 1}
    p["robot"] |= {"a": 0.5, "l0": 0.5, "l_min": 0.25, "l_max": 0.75}
    core = python_controller(p)
    controller = c_controller(lib, p)
    state = State()
    q, q_ref = [0.0, 2.0, 0.0, 0.0], [0.5, 0.5, 0.5, 0.0]
    _, error = _python_error(core.evaluate, q_ref, [0.0] * 4, q, [0.0] * 4)
    assert error is not None and "describe no" in error
    assert c_evaluate(lib, controller, state, q_ref, [0.0] * 4, q, [0.0] * 4, Output(), message) == 1
    assert message.value.decode() == error
    compare_state(state, core)
    assert state.initialized == 1 and state.observer == 0
    for dt in (1e-3, 0.0, math.nan):
        _, error = _python_error(core.advance, dt)
        assert error == "advance called before any evaluate: the observer state z is not initialized"
        assert (
            lib.fdsc_dsc_step(ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE) == 1
        )
        assert message.value.decode() == error


def _extreme_controller(lib, bandwidth: float):
    p = random_law_parameters(random.Random(28)) | {"nominal_model": 0, "F_max": 1e308, "tau_max": 1e308}
    p |= {
        "observer_bandwidth_l": bandwidth,
        "observer_bandwidth_gamma": bandwidth,
        "gains": DSCGains().__dict__,
    }
    p |= {"robot": {name: getattr(PlatformParameters(), name) for name in ROBOT_FIELDS}}
    slave = new_slave(p)
    slave.initialize_model()
    return p, slave.core, c_controller(lib, p)


def _step_both(lib, core, controller, state, dt: float) -> str:
    message = _message()
    stepper = SimpleNamespace(core=core, _inputs_changed=False)
    snapshot = core.snapshot()  # what the slave's do_step puts back when the step is refused
    _, error = _python_error(FuzzyDSCController.step_model, stepper, 0.0, dt)
    assert error is not None
    core.restore(snapshot)
    assert lib.fdsc_dsc_step(ctypes.byref(controller), ctypes.byref(state), dt, message, MESSAGE_SIZE) == 1
    assert message.value.decode() == error
    compare_state(state, core)
    return error


def test_step_refuses_an_observer_state_that_is_not_finite(lib) -> None:
    """z = z_base + dt z_rate overflows (z starts at L M dq = 1.66e308, the yaw command at 0.9e308): the
    slave's refusal names z and both restore the state."""
    p, core, controller = _extreme_controller(lib, 1.0)
    state, out, message = State(), Output(), _message()
    rows = [sum(row) for row in core._M0]
    rate = 1.66e308 / rows[3]
    offset = 0.9e308 / (core.gains.k2_effective * rows[3])  # s = -offset: a large positive yaw command
    q, dq, dq_ref = [p["robot"]["l0"]] * 3 + [0.0], [0.0, 0.0, 0.0, rate], [0.0, 0.0, 0.0, rate + offset]
    compare_output_of(lib, core, controller, state, q, dq_ref, q, dq, out, message)
    before = bytes(state)
    error = _step_both(lib, core, controller, state, 0.17)
    assert error == "the controller state z would be [0.0, 0.0, 0.0, inf]; the step is refused"
    assert bytes(state) == before


def test_step_whose_saved_state_is_not_finite_is_restored_as_it_was(lib) -> None:
    """L M dq overflows, so z_base = -F_max + inf: the advance makes z NaN; the refused step puts the
    saved state back as it was (non-finite pending update included), in both."""
    p, core, controller = _extreme_controller(lib, 199.0)
    state, out, message = State(), Output(), _message()
    q = [p["robot"]["l0"]] * 3 + [0.0]
    for dq in ([0.0] * 4, [1e307] * 4):
        compare_output_of(lib, core, controller, state, q, [0.0] * 4, q, dq, out, message)
        if dq[0] == 0.0:
            core.advance(1e-3)
            assert (
                lib.fdsc_dsc_advance(
                    ctypes.byref(controller), ctypes.byref(state), 1e-3, message, MESSAGE_SIZE
                )
                == 0
            )
    before = bytes(state)
    error = _step_both(lib, core, controller, state, 1e-3)
    assert error.startswith("the controller state z would be [nan, ")
    assert bytes(state) == before and math.isinf(state.z_base[1])


def test_paper_step_whose_saved_state_is_not_finite_is_restored_as_it_was(lib) -> None:
    """The paper law: an infinite xbar2 (k1 e1 overflows) makes x2d infinite; the step is refused and the
    saved state (with its infinite xbar2) put back."""
    p = random_law_parameters(random.Random(29)) | {"control_law": 0, "nominal_model": 0}
    slave = new_slave(p)
    slave.initialize_model()
    core, controller = slave.core, c_controller(lib, p)
    state, out, message = State(), Output(), _message()
    q = [p["robot"]["l0"]] * 3 + [0.0]
    compare_output_of(lib, core, controller, state, q, [0.0] * 4, q, [0.0] * 4, out, message)
    far = [1.7e308, 0.0, 0.0, 0.0]
    compare_output_of(lib, core, controller, state, far, [0.0] * 4, [0.0] * 4, [0.0] * 4, out, message)
    before = bytes(state)
    error = _step_both(lib, core, controller, state, 1e-3)
    assert error.startswith("the controller state x2d would be [")
    assert bytes(state) == before and math.isinf(state.xbar2[0])


def compare_output_of(lib, core, controller, state, q_ref, dq_ref, q, dq, out, message) -> None:
    expected = core.evaluate(q_ref, dq_ref, q, dq)
    assert c_evaluate(lib, controller, state, q_ref, dq_ref, q, dq, out, message) == 0
    compare_output(out, expected)
    compare_state(state, core)


def _run_from(lib, core, controller, state, q_ref, moves) -> list[bytes]:
    """Evaluate at each (q, dq) of moves and step 1 ms, in both cores; the C outputs and states, as bytes."""
    message, out, rows = _message(), Output(), []
    for q, dq in moves:
        expected = core.evaluate(q_ref, [0.0] * 4, q, dq)
        assert c_evaluate(lib, controller, state, q_ref, [0.0] * 4, q, dq, out, message) == 0
        compare_output(out, expected)
        core.advance(1e-3)
        status = lib.fdsc_dsc_step(ctypes.byref(controller), ctypes.byref(state), 1e-3, message, MESSAGE_SIZE)
        assert status == 0, message.value
        compare_state(state, core)
        rows.append(bytes(out) + bytes(state))
    return rows


def test_state_round_trips_continue_bit_identically(lib) -> None:
    """A saved FdscDscState (bytes) restored in place and into a fresh controller continues exactly as the
    Python core does after get_state/set_state (through JSON), for 60 random controllers."""
    rng = random.Random(29)
    for _ in range(60):
        p = random_law_parameters(rng)
        core = python_controller(p)
        controller = c_controller(lib, p)
        state = State()
        q_ref, _ = random_joint_state(rng, p["robot"], wild=0.0)
        moves = [random_joint_state(rng, p["robot"], wild=0.0) for _ in range(30)]
        _run_from(lib, core, controller, state, q_ref, moves[:10])
        saved_python = json.loads(json.dumps(core.get_state()))
        saved = bytes(state)
        first = _run_from(lib, core, controller, state, q_ref, moves[10:])
        assert len(set(first)) == len(first)
        core.set_state(saved_python)
        assert _run_from(lib, core, controller, State.from_buffer_copy(saved), q_ref, moves[10:]) == first
        core.set_state(saved_python)
        fresh = c_controller(lib, p)
        assert _run_from(lib, core, fresh, State.from_buffer_copy(saved), q_ref, moves[10:]) == first


# ------------------------------------------------------------------------------------------ closed loops


class NativeLoop:
    """The C controller and the C plant, coupled as the three FMUs are (reference -> controller -> plant)."""

    def __init__(self, lib, controller_p: dict, plant_params: PlatformParameters, noise: dict) -> None:
        self.lib = lib
        self.controller = c_controller(lib, controller_p)
        self.state = State()
        self.plant = nplant.Platform()
        message = _message()
        noise_struct = nplant.MeasurementNoise(
            *(noise[n] for n in ("noise_l", "noise_dl", "noise_gamma", "noise_dgamma")), noise["noise_seed"]
        )
        assert (
            lib.fdsc_platform_setup_with_noise(
                self.plant,
                nplant.c_params(plant_params),
                nplant.c_settings(IntegratorSettings()),
                noise_struct,
                None,
                None,
                0.0,
                message,
                MESSAGE_SIZE,
            )
            == 0
        ), message.value
        self.measured = self.publish()

    def publish(self) -> list[float]:
        outputs, message = _vec([0.0] * 15), _message()
        assert self.lib.fdsc_platform_publish(self.plant, outputs, message, MESSAGE_SIZE) == 0, message.value
        return list(outputs)

    def step(self, reference8, F_dist: float, dt: float) -> tuple[list[float], list[float]]:
        out, message = Output(), _message()
        inputs = [*reference8, *self.measured[:8]]
        assert (
            self.lib.fdsc_dsc_evaluate_inputs(
                ctypes.byref(self.controller),
                ctypes.byref(self.state),
                _vec(inputs),
                ctypes.byref(out),
                message,
                MESSAGE_SIZE,
            )
            == 0
        ), message.value
        commands = _vec([0.0] * 20)
        self.lib.fdsc_dsc_output_values_all(ctypes.byref(out), commands)
        assert (
            self.lib.fdsc_dsc_step(
                ctypes.byref(self.controller), ctypes.byref(self.state), dt, message, MESSAGE_SIZE
            )
            == 0
        )
        self.lib.fdsc_platform_set_inputs(self.plant, _vec(list(commands)[:4]), F_dist)
        assert self.lib.fdsc_platform_step(self.plant, dt, message, MESSAGE_SIZE) == 0, message.value
        self.measured = self.publish()
        return list(commands), self.measured


def python_loop_step(slave, sim, measured, reference8, F_dist: float, dt: float):
    """The Python slaves' logic: refresh_outputs, step_model (the controller), set_inputs, step, _publish."""
    for name, value in zip(INPUT_NAMES, [*reference8, *measured[:8]]):
        slave.set_value(name, value)
    slave.refresh_outputs()
    commands = [slave.value(n) for n in OUTPUT_NAMES]
    slave._inputs_changed = False
    slave.step_model(sim.t, dt)
    sim.set_inputs(tuple(commands[:4]), F_dist)
    sim.step(dt)
    pz, alpha, beta = sim.pose()
    return commands, [*sim.measure(), pz, alpha, beta, *sim.applied]


LOOPS = [
    # (controller overrides, plant parameters, noise, F_dist(t))
    ({}, {}, {}, lambda t: 0.0),
    ({"nominal_model": 1}, {"x_h": 0.05, "y_h": -0.05}, {}, lambda t: 200.0 * (t > 0.8) - 400.0 * (t > 1.6)),
    (
        {},
        {"m_h": 1500.0 / 9.8, "weight_amplitude": 100.0},
        {"noise_l": 1e-5, "noise_dl": 1e-3, "noise_gamma": 1e-5, "noise_dgamma": 1e-3, "noise_seed": 3},
        lambda t: 200.0 * (t > 1.0),
    ),
    (  # small limits: saturation of the command and clipping of the estimate during the start-up
        {"F_max": 450.0, "tau_max": 40.0, "observer_bandwidth_l": 80.0, "observer_bandwidth_gamma": 20.0},
        {},
        {"noise_l": 1e-4, "noise_dl": 1e-2, "noise_gamma": 0.0, "noise_dgamma": 1e-2, "noise_seed": -11},
        lambda t: 150.0 * (t > 0.5),
    ),
]


@pytest.mark.parametrize("case", range(len(LOOPS)))
def test_closed_loops_of_controller_and_plant_are_bit_identical(lib, case: int) -> None:
    """2 s at 1 ms of reference -> observer DSC -> plant (with person, load steps and noise) in C and in
    Python: every controller output (d_hat included), the controller state, every plant output, the plant
    state with its counters and the noise generator, at every step; the estimate carries the load."""
    overrides, plant_overrides, noise_values, load = LOOPS[case]
    p = random_law_parameters(random.Random(40 + case))
    p |= {"robot": {name: getattr(PlatformParameters(), name) for name in ROBOT_FIELDS}}
    p |= {"gains": DSCGains().__dict__, "observer_bandwidth_l": 40.0, "observer_bandwidth_gamma": 40.0}
    p |= {"nominal_model": 0, "F_max": 2000.0, "tau_max": 300.0} | overrides
    noise = {"noise_l": 0.0, "noise_dl": 0.0, "noise_gamma": 0.0, "noise_dgamma": 0.0, "noise_seed": 0}
    noise |= noise_values
    plant_params = PlatformParameters(**plant_overrides)
    slave = new_slave(p)
    slave.initialize_model()
    sim = PlatformSimulator(plant_params, noise=PyMeasurementNoise(**noise))
    pz, alpha, beta = sim.pose()
    measured = [*sim.measure(), pz, alpha, beta, *sim.applied]
    loop = NativeLoop(lib, p, plant_params, noise)
    assert _bytes(loop.measured) == _bytes(measured)
    settings = ReferenceSettings()
    dt = 1e-3
    saturated = clipped = 0
    for k in range(2000):
        reference8 = reference_pose(settings, k * dt)
        F_dist = load(k * dt)
        commands, measured = python_loop_step(slave, sim, measured, reference8, F_dist, dt)
        native_commands, native_measured = loop.step(reference8, F_dist, dt)
        assert _bytes(native_commands) == _bytes(commands), k
        assert _bytes(native_measured) == _bytes(measured), k
        compare_state(loop.state, slave.core)
        summary = nplant.state_bytes(
            sim.t, sim.y, sim.h, sim.end_stop_hits, sim.in_contact, sim._force, sim._extra_weight,
            sim.stats.steps, sim.stats.rejected, sim.model_evaluations,
        )  # fmt: skip
        s = loop.plant.state
        assert nplant.state_bytes(
            s.t, s.y, s.h, s.end_stop_hits, s.in_contact, s.force, s.extra_weight, s.steps, s.rejected,
            s.model_evaluations,
        ) == summary, k  # fmt: skip
        words = sim.noise_source
        assert (list(s.noise.s), s.noise.has_spare, _bytes([s.noise.spare])) == (
            words.s,
            int(words.has_spare),
            _bytes([words.spare]),
        )
        saturated += any(
            abs(commands[i]) == limit for i, limit in enumerate([p["F_max"]] * 3 + [p["tau_max"]])
        )
        clipped += any(
            abs(commands[16 + i]) == limit for i, limit in enumerate([p["F_max"]] * 3 + [p["tau_max"]])
        )
    # the observer carries the person: d_hat1 + d_hat2 + d_hat3 near his weight plus F_dist at the end
    carried = sum(commands[16:19])
    load_now = plant_params.m_h * plant_params.g + load(2.0)
    if case != 3:
        assert abs(carried - load_now) < 0.1 * load_now
    else:
        assert saturated > 0 and clipped > 0


# ------------------------------------------------------------------------------------------ sanitizers

DRIVER_SOURCE = r"""
/* Reads parameter sets and calls from stdin, prints every result as hex doubles (ASan/UBSan run). */
#include <stdio.h>
#include <string.h>
#include "dsc.h"
#include "observer_dsc.h"

static int read_doubles(double *v, int n) {
    int i;
    for (i = 0; i < n; i++) {
        if (scanf("%la", &v[i]) != 1) return 0;
    }
    return 1;
}

static void print_observer(const FdscDscState *state) {
    int i;
    printf(" %d %d", state->initialized, state->observer);
    for (i = 0; i < 4; i++) printf(" %a", state->x2d[i]);
    for (i = 0; i < 4; i++) printf(" %a", state->observer ? state->z[i] : 0.0);
    for (i = 0; i < 4; i++) printf(" %a", state->observer ? state->z_rate[i] : 0.0);
}

int main(void) {
    char command[16];
    char message[512];
    FdscDscParameters p;
    FdscDscController controller;
    FdscDscState state;
    FdscDscOutput out;
    double values[FDSC_DSC_OUTPUT_COUNT];
    int i;
    while (scanf("%15s", command) == 1) {
        int status;
        if (strcmp(command, "init") == 0) {
            double v[5 + 2 + 24 + 12 + 2 + 2];
            fdsc_dsc_parameters_defaults(&p);
            if (scanf("%d %d %d", &p.use_fuzzy, &p.nominal_model, &p.control_law) != 3
                || !read_doubles(v, 5 + 2 + 24 + 12 + 2 + 2))
                return 2;
            p.gains.k1 = v[0]; p.gains.tau = v[1]; p.gains.k2 = v[2]; p.gains.rho = v[3]; p.gains.eps = v[4];
            p.delta_l = v[5]; p.delta_gamma = v[6];
            memcpy(p.coefficients, v + 7, sizeof p.coefficients);
            for (i = 0; i < FDSC_ROBOT_FIELDS; i++) *fdsc_robot_field(&p.robot, i) = v[31 + i];
            p.F_max = v[43]; p.tau_max = v[44];
            p.observer_bandwidth_l = v[45]; p.observer_bandwidth_gamma = v[46];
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
                fdsc_dsc_output_values_all(&out, values);
                printf("0");
                for (i = 0; i < FDSC_DSC_OUTPUT_COUNT; i++) printf(" %a", values[i]);
                print_observer(&state);
                printf("\n");
            }
        } else if (strcmp(command, "step") == 0) {
            double dt;
            if (!read_doubles(&dt, 1)) return 2;
            status = fdsc_dsc_step(&controller, &state, dt, message, sizeof message);
            printf("%d", status);
            print_observer(&state);
            printf(" %s\n", status ? message : "");
        } else if (strcmp(command, "reset") == 0) {
            fdsc_dsc_reset(&state);
            printf("reset\n");
        } else {
            return 3;
        }
    }
    return 0;
}
"""


def _hex(x: float) -> str:
    return float.hex(float(x))


def _observer_text(core) -> str:
    state = core.get_state()
    observed = state.get("observer", False)
    zero = [0.0] * 4
    values = [*state["x2d"], *(state["z"] if observed else zero), *(state["z_rate"] if observed else zero)]
    return f"{int(state['initialized'])} {int(observed)} " + " ".join(map(_hex, values))


def _same_fields(got: str, want: str) -> bool:
    """Lines equal field by field, hex floats compared by their bits (C's %a and float.hex differ in form)."""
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


def test_sanitizers_on_random_sequences(tmp_path: Path) -> None:
    """The observer DSC under -fsanitize=address,undefined: 0 findings, and the slave's numbers and words."""
    driver = tmp_path / "driver.c"
    driver.write_text(DRIVER_SOURCE)
    executable = tmp_path / "driver"
    includes = [f"-I{ROOT / i}" for i in INCLUDES]
    subprocess.run(
        ["gcc", *CFLAGS, *SANITIZE, *includes, "-o", str(executable), str(driver)]
        + [str(ROOT / s) for s in CONTROLLER_SOURCES]
        + ["-lm"],
        check=True,
        capture_output=True,
        text=True,
    )
    rng = random.Random(31)
    commands: list[str] = []
    expected: list[str] = []
    cases = 0
    for k in range(150):
        p = random_law_parameters(rng)
        if k % 5 == 4:
            p = _mutate_law(rng, p)
        if k % 3 == 0:
            p["F_max"], p["tau_max"] = rng.uniform(5.0, 200.0), rng.uniform(1.0, 20.0)
        flat = [*(p["gains"][n] for n in GAIN_FIELDS), p["delta_l"], p["delta_gamma"], *p["coefficients"]]
        flat += [p["robot"][n] for n in ROBOT_FIELDS] + [p["F_max"], p["tau_max"]]
        flat += [p["observer_bandwidth_l"], p["observer_bandwidth_gamma"]]
        law = p["control_law"]
        commands.append(f"init {int(p['use_fuzzy'])} {p['nominal_model']} {law} " + " ".join(map(_hex, flat)))
        error = slave_message(p)
        expected.append(f"1 {error}" if error else "0 ")
        if error:
            continue
        slave = new_slave(p)
        slave.initialize_model()
        core = slave.core
        q, dq = random_joint_state(rng, p["robot"], wild=0.0)
        stepper = SimpleNamespace(core=core, _inputs_changed=False)
        for _ in range(40):
            if rng.random() < 0.03:
                commands.append("reset")
                expected.append("reset")
                core.reset()
            q = [v + rng.uniform(-0.003, 0.003) for v in q]
            dq = [v + rng.uniform(-0.1, 0.1) for v in dq]
            pose, rates = random_pose(rng, wild=0.02)
            inputs = [*pose, *rates, *q, *dq]
            commands.append("eval " + " ".join(map(_hex, inputs)))
            out, error = _python_error(
                lambda: core.evaluate(*reference_to_joint_space(core.params, pose, rates), q, dq)  # noqa: B023
            )
            if error:
                expected.append(f"1 {error}")
            else:
                cases += 1
                d_hat = getattr(out, "d_hat", (0.0,) * 4)
                values = [*out.u, *out.u_unsaturated, *out.e1, *out.F_ff, *d_hat]
                expected.append("0 " + " ".join(map(_hex, values)) + " " + _observer_text(core))
            limit = 2.0 / max(p["observer_bandwidth_l"], p["observer_bandwidth_gamma"])
            dt = rng.choice([1e-3, 5e-3, limit, 2.0 * p["gains"]["tau"], 0.0])
            commands.append(f"step {_hex(dt)}")
            _, error = _python_error(FuzzyDSCController.step_model, stepper, 0.0, dt)
            expected.append(f"{int(error is not None)} {_observer_text(core)} {error or ''}")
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
    assert cases > 2500
