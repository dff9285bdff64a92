"""The cueing core: filters against analytic step responses, return to neutral, tilt limits, workspace
guard on a hard manoeuvre, no motion, state round trip and invalid settings."""

from __future__ import annotations

import math
import random

import pytest

from cueing_fmu.linear import discretize, expm, mat_mul
from cueing_fmu.washout import (
    CueingCore,
    CueingSettings,
    filter_step,
    heave_filter,
    legs_within,
    low_pass,
    rate_filter,
)
from fmu_support.kinematics import inverse_kinematics

PREVIEW = [0.0] * 40
DT = 1e-3


def _response(model, u: float, seconds: float, index: int) -> list[float]:
    d = discretize(*model, DT)
    x = [0.0] * len(model[0])
    out = []
    for _ in range(int(round(seconds / DT))):
        x = filter_step(d, x, u)
        out.append(x[index])
    return out


def test_expm_matches_a_rotation() -> None:
    e = expm([[0.0, -2.0], [2.0, 0.0]])
    assert e[0][0] == pytest.approx(math.cos(2.0), abs=1e-14) and e[1][0] == pytest.approx(
        math.sin(2.0), abs=1e-14
    )
    assert mat_mul(e, [[1.0, 0.0], [0.0, 1.0]]) == e


def test_low_pass_step_is_analytic() -> None:
    w = 5.0
    y = _response(low_pass(w, 1.0), 1.0, 2.0, 0)
    for k in (10, 200, 1999):
        t = (k + 1) * DT
        assert y[k] == pytest.approx(1.0 - (1.0 + w * t) * math.exp(-w * t), abs=1e-12)


def test_rate_high_pass_returns_a_held_rate_to_zero_angle() -> None:
    w = 0.5
    angle = _response(rate_filter(w, 1.0), 0.3, 30.0, 1)  # angle = s/(s+w)^2 * 0.3/s
    for k in (99, 4000, 29999):
        t = (k + 1) * DT
        assert angle[k] == pytest.approx(0.3 * t * math.exp(-w * t), abs=1e-12)
    assert abs(angle[-1]) < 1e-4


def test_heave_third_order_high_pass_returns_to_neutral() -> None:
    s = CueingSettings()
    w, b = s.heave_frequency, s.heave_break
    pz = _response(heave_filter(s), 2.0, 20.0, 1)  # pz = 2 / ((s + w)^2 (s + b)) for a held a_z = 2
    for k in (99, 1999, 19999):
        t = (k + 1) * DT
        exact = 2.0 * ((math.exp(-b * t) - math.exp(-w * t)) / (w - b) ** 2 - t * math.exp(-w * t) / (w - b))
        assert pz[k] == pytest.approx(exact, abs=1e-12)
    assert abs(pz[-1]) < 1e-4


def _drive(core: CueingCore, inputs, seconds: float) -> list[list[float]]:
    out = []
    for _ in range(int(round(seconds / DT))):
        core.step(list(inputs), PREVIEW, DT)
        out.append(core.outputs())
    return out


@pytest.mark.parametrize("algorithm", [0, 1])
def test_washout_returns_to_neutral_after_a_sustained_input(algorithm) -> None:
    s = CueingSettings(algorithm=algorithm, use_preview=False)
    core = CueingCore(s)
    held = _drive(core, (-6.0, 3.0, 9.81 + 1.0, 0.05, -0.05, 0.2), 25.0)
    last = held[-1]
    assert abs(last[0]) < 1e-3 and abs(last[3]) < math.radians(
        0.1
    )  # heave and yaw washed out under the input
    if algorithm == 0:  # the tilt carries the sustained f_x, f_y: at its limit
        assert last[8] == pytest.approx(s.tilt_max, rel=1e-6) and last[9] == pytest.approx(
            s.tilt_max, rel=1e-6
        )
    after = _drive(core, (0.0, 0.0, 9.81, 0.0, 0.0, 0.0), 15.0)
    for value in after[-1][:8]:
        assert abs(value) < 1e-3 * (1.0 if value is after[-1][0] else math.radians(0.1) / 1e-3)
    assert max(abs(v) for v in after[-1][:4]) < math.radians(0.1)


@pytest.mark.parametrize("algorithm", [0, 1])
def test_tilt_rate_and_acceleration_limits_hold(algorithm) -> None:
    s = CueingSettings(algorithm=algorithm)
    core = CueingCore(s)
    rng = random.Random(14)
    previous = [0.0, 0.0]
    worst_rate = worst_acceleration = 0.0
    for k in range(20000):
        if k % 700 == 0:
            inputs = [rng.uniform(-9, 9), rng.uniform(-9, 9), 9.81 + rng.uniform(-3, 3)] + [
                rng.uniform(-1, 1) for _ in range(3)
            ]
            preview = [rng.uniform(-9, 9) for _ in range(20)] + [rng.uniform(-1, 1) for _ in range(20)]
        core.step(inputs, preview, DT)
        rates = core.outputs()[10:12]
        worst_rate = max(worst_rate, abs(rates[0]), abs(rates[1]))
        for i in (0, 1):
            worst_acceleration = max(worst_acceleration, abs(rates[i] - previous[i]) / DT)
        previous = rates
    assert worst_rate <= s.tilt_rate_max  # exactly: the tracker clips the rate
    assert worst_rate == pytest.approx(s.tilt_rate_max)  # and the limit was reached
    assert worst_acceleration <= s.tilt_acceleration_max * (1 + 1e-9)


@pytest.mark.parametrize("algorithm", [0, 1])
def test_workspace_guard_holds_on_a_hard_manoeuvre(algorithm) -> None:
    s = CueingSettings(algorithm=algorithm, scale_heave=2.0, scale_rate=3.0, rotation_frequency=0.1)
    core = CueingCore(s)
    reserve = s.stroke_reserve * (s.l_max - s.l_min)
    limited = 0
    for k in range(15000):
        t = k * DT
        square = 1.0 if math.sin(2 * math.pi * 0.3 * t) > 0 else -1.0
        inputs = [8.0 * square, -8.0 * square, 9.81 + 3.0 * square, 1.0 * square, 1.0 * square, 0.8 * square]
        core.step(inputs, [inputs[0]] * 10 + [inputs[1]] * 10 + [inputs[3]] * 10 + [inputs[4]] * 10, DT)
        out = core.outputs()
        legs = inverse_kinematics(s.a, s.l0, out[0], out[1], out[2])
        assert min(legs) >= s.l_min + reserve - 1e-12 and max(legs) <= s.l_max - reserve + 1e-12
        assert abs(out[3]) <= s.gamma_max
        limited += core.flags()[3]
    assert limited > 0  # the guard did act
    assert legs_within(s, 0.0, 0.0, 0.0) and not legs_within(s, 0.3, 0.0, 0.0)


def test_no_motion_holds_neutral() -> None:
    core = CueingCore(CueingSettings(algorithm=2))
    out = _drive(core, (-6.0, 5.0, 12.0, 1.0, 1.0, 1.0), 1.0)
    assert out[-1] == [0.0] * 12


def test_state_round_trip_is_bit_exact() -> None:
    for algorithm in (0, 1):
        core = CueingCore(CueingSettings(algorithm=algorithm))
        _drive(core, (-2.0, 1.0, 10.0, 0.1, 0.0, 0.2), 0.35)
        state = core.get_state()
        first = _drive(core, (1.0, -2.0, 9.0, 0.0, 0.1, -0.1), 0.3)
        core.set_state(state)
        assert _drive(core, (1.0, -2.0, 9.0, 0.0, 0.1, -0.1), 0.3) == first


def test_invalid_settings_name_the_value() -> None:
    with pytest.raises(ValueError, match="algorithm must be 0 .* got 3"):
        CueingSettings(algorithm=3)
    with pytest.raises(ValueError, match="tilt_rate_max must be > 0 rad/s, got -1.0"):
        CueingSettings(tilt_rate_max=-1.0)
    with pytest.raises(ValueError, match="l_min must be < l_max"):
        CueingSettings(l_min=0.8)
    with pytest.raises(ValueError, match="head_height must be a finite number, got nan"):
        CueingSettings(head_height=math.nan)


def test_in_process_chain_and_assessment() -> None:
    from cueing_fmu.assessment import assess
    from fdsc_apps.chain import run_chain
    from vehicle_fmu.parameters import ManoeuvreSettings

    table = run_chain(ManoeuvreSettings(manoeuvre=1, start_time=0.5), CueingSettings(), 3.0)
    figures = assess(table, settle=0.0)
    assert figures["end_stop_hits"] == 0 and figures["stroke_reserve"] > 0.1
    assert figures["tilt_rate_max_rad_s"] == pytest.approx(
        math.radians(3.0)
    )  # braking drives the tilt to its limit
    assert max(table["cueing.beta_ref"]) > 0.05  # nose down for the braking cue
    f_x = figures["metrics"]["f_x"]
    assert f_x["rmse"] < f_x["rmse_no_motion"] and f_x["npc"] > 0.5
