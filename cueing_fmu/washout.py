"""Motion cueing for the 4-DOF platform: classical washout, predictive (MPC) tilt/roll cueing, or none.

Inputs are the vehicle's specific force f [m/s2] and angular velocity omega [rad/s] at the driver's head
(ISO 8855 body axes); outputs are the platform references (p_z, alpha, beta, gamma and their rates).

Classical (Reid & Nahon, "Flight simulation motion-base drive algorithms", UTIAS Reports 296/297/319,
1985-86; Nahon & Reid, "Simulator motion-drive algorithms: a designer's perspective", J. Guidance 13(2),
1990), adapted to a platform with no surge or sway:

* scaling and limiting of every input;
* heave: third-order high-pass on the vertical acceleration f_z - g, double integrated
  (p_z = s / ((s^2 + 2 zeta w s + w^2)(s + w_b)) a_z), so a sustained input returns to neutral;
* roll and pitch rates, and yaw rate (turntable): second-order high-pass on the rate, integrated
  (angle = s / (s^2 + 2 zeta w s + w^2) omega): a sustained rate returns the angle to neutral;
* tilt coordination: f_x, f_y low-passed (second order) give the sustained cue as a tilt
  asin(f/g), followed through a tracker whose rate is limited to 3 deg/s (below the canal threshold) and
  whose acceleration is limited so that the head, h above the rotation centre, feels at most h * limit
  of tangential acceleration (0.2 rad/s2 x 0.8 m = 0.16 m/s2, below the 0.17 m/s2 otolith threshold);
* a workspace guard: the pose is scaled towards neutral until every leg keeps ``stroke_reserve`` of the
  stroke at both ends, and the yaw is clipped to +-gamma_max.

Improved (algorithm 1): the same heave and yaw channels, and for roll and pitch the predictive plan of
:mod:`cueing_fmu.mpc` (perception-error MPC with the vehicle's 2 s preview) followed through the same
tilt tracker and the same workspace guard. None (algorithm 2): the platform stays at neutral.
All filters are state space, discretized exactly for inputs held over each communication step.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from fmu_support.checks import check_finite_fields, check_signs
from fmu_support.kinematics import inverse_kinematics
from fmu_support.preview import PREVIEW_POINTS, PREVIEW_SPACING

from .linear import Matrix, discretize, mat_vec
from .mpc import STATE_SIZE, AxisPlanner, MpcWeights
from .perception import canal_model, otolith_model

ALGORITHM_CLASSICAL = 0
ALGORITHM_IMPROVED = 1
ALGORITHM_NONE = 2
ALGORITHM_NAMES = {0: "classical washout", 1: "predictive (MPC with preview)", 2: "none"}


@dataclass(frozen=True)
class CueingSettings:
    """Algorithm choice, scaling, filters, tilt limits, MPC weights and workspace [SI units]."""

    algorithm: int = ALGORITHM_CLASSICAL
    g: float = 9.81  # gravity [m/s2]
    head_height: float = 0.8  # driver's head above the panel centre (rotation centre) [m]
    scale_force: float = 1.0  # scaling of f_x, f_y (tilt channels)
    force_limit: float = 9.0  # limit of the scaled f_x, f_y [m/s2]
    scale_heave: float = 0.5  # scaling of f_z - g
    heave_limit: float = 3.0  # limit of the scaled f_z - g [m/s2]
    scale_rate: float = 1.0  # scaling of omega_x, omega_y, omega_z
    rate_limit: float = 1.0  # limit of the scaled angular rates [rad/s]
    heave_frequency: float = 2.0  # second-order break frequency of the heave high-pass [1/s]
    heave_damping: float = 1.0  # damping ratio of the heave high-pass
    heave_break: float = 0.5  # first-order break frequency of the heave high-pass [1/s]
    rotation_frequency: float = 1.0  # roll/pitch rate high-pass break frequency [1/s]
    rotation_damping: float = 1.0  # roll/pitch rate high-pass damping ratio
    yaw_frequency: float = 0.5  # yaw rate high-pass break frequency [1/s]
    yaw_damping: float = 1.0  # yaw rate high-pass damping ratio
    tilt_frequency: float = 5.0  # tilt-coordination low-pass break frequency [1/s]
    tilt_damping: float = 1.0  # tilt-coordination low-pass damping ratio
    tilt_max: float = 0.1  # largest tilt angle [rad]
    tilt_rate_max: float = math.radians(3.0)  # tilt rate limit [rad/s]
    tilt_acceleration_max: float = 0.2  # tilt acceleration limit [rad/s2]
    tilt_gain: float = 4.0  # tilt tracker: rate command = gain * angle error (before the limits) [1/s]
    mpc_iterations: int = 40  # FISTA iterations per plan (algorithm 1)
    mpc_w_force: float = 1.0  # weight of the perceived specific-force error (algorithm 1)
    mpc_w_rate: float = 3.0  # weight of the perceived angular-rate error (algorithm 1)
    mpc_w_angle: float = 300.0  # weight of the platform angles (algorithm 1)
    rotation_acceleration_max: float = 3.0  # bound of the planned rotation accelerations [rad/s2]
    use_preview: bool = True  # algorithm 1: use the preview inputs (false: hold the present inputs)
    a: float = 0.5  # inradius of the joint triangle [m]
    l0: float = 0.5  # piston length at home [m]
    l_min: float = 0.25  # lower stroke limit [m]
    l_max: float = 0.75  # upper stroke limit [m]
    stroke_reserve: float = 0.12  # share of the stroke the guard keeps free at both ends
    gamma_max: float = 0.6  # largest turntable yaw [rad]

    def __post_init__(self) -> None:
        if isinstance(self.algorithm, bool) or self.algorithm not in ALGORITHM_NAMES:
            raise ValueError(
                f"algorithm must be 0 (classical washout), 1 (improved) or 2 (none), got {self.algorithm!r}"
            )
        if (
            isinstance(self.mpc_iterations, bool)
            or not isinstance(self.mpc_iterations, int)
            or not (1 <= self.mpc_iterations <= 1000)
        ):
            raise ValueError(f"mpc_iterations must be an integer in [1, 1000], got {self.mpc_iterations!r}")
        check_finite_fields(self, skip=("algorithm", "mpc_iterations", "use_preview"))
        check_signs(self, _POSITIVE, _NON_NEGATIVE, UNITS)
        if self.l_min >= self.l_max:
            raise ValueError(f"l_min must be < l_max, got l_min={self.l_min!r} m, l_max={self.l_max!r} m")
        if not self.l_min < self.l0 < self.l_max:
            raise ValueError(f"l0 must lie in ({self.l_min!r}, {self.l_max!r}) m, got {self.l0!r}")
        if self.stroke_reserve >= 0.5:
            raise ValueError(f"stroke_reserve must be < 0.5, got {self.stroke_reserve!r}")
        if self.tilt_max >= 0.5 * math.pi:
            raise ValueError(f"tilt_max must be < pi/2 rad, got {self.tilt_max!r}")


UNITS = {
    "g": "m/s2", "head_height": "m", "scale_force": "1", "force_limit": "m/s2", "scale_heave": "1",
    "heave_limit": "m/s2", "scale_rate": "1", "rate_limit": "rad/s", "heave_frequency": "1/s",
    "heave_damping": "1", "heave_break": "1/s", "rotation_frequency": "1/s", "rotation_damping": "1",
    "yaw_frequency": "1/s", "yaw_damping": "1", "tilt_frequency": "1/s", "tilt_damping": "1",
    "tilt_max": "rad", "tilt_rate_max": "rad/s", "tilt_acceleration_max": "rad/s2", "tilt_gain": "1/s",
    "mpc_w_force": "1", "mpc_w_rate": "1", "mpc_w_angle": "1", "rotation_acceleration_max": "rad/s2",
    "a": "m", "l0": "m", "l_min": "m", "l_max": "m", "stroke_reserve": "1", "gamma_max": "rad",
}  # fmt: skip
"""SI unit of every Real setting."""

_POSITIVE = (
    "g", "force_limit", "heave_limit", "rate_limit", "heave_frequency", "heave_damping", "heave_break",
    "rotation_frequency", "rotation_damping", "yaw_frequency", "yaw_damping", "tilt_frequency",
    "tilt_damping", "tilt_max", "tilt_rate_max", "tilt_acceleration_max", "tilt_gain", "a", "gamma_max",
    "rotation_acceleration_max",
)  # fmt: skip
_NON_NEGATIVE = (
    "head_height", "scale_force", "scale_heave", "scale_rate", "mpc_w_force", "mpc_w_rate", "mpc_w_angle",
    "l_min", "stroke_reserve",
)  # fmt: skip


def _clip(value: float, limit: float) -> float:
    return limit if value > limit else (-limit if value < -limit else value)


def heave_filter(s: CueingSettings) -> tuple[Matrix, Matrix]:
    """(A, B) with states [q, p_z, dp_z]: p_z = s / ((s^2 + 2 zeta w s + w^2)(s + w_b)) a_z."""
    w = s.heave_frequency
    z = s.heave_damping
    wb = s.heave_break
    c2 = 2.0 * z * w + wb
    c1 = w * w + 2.0 * z * w * wb
    c0 = w * w * wb
    return [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-c0, -c1, -c2]], [[0.0], [0.0], [1.0]]


def rate_filter(frequency: float, damping: float) -> tuple[Matrix, Matrix]:
    """(A, B) with states [q, angle]: angle = s / (s^2 + 2 zeta w s + w^2) omega (high-passed rate, integrated)."""
    return [[0.0, 1.0], [-frequency * frequency, -2.0 * damping * frequency]], [[0.0], [1.0]]


def low_pass(frequency: float, damping: float) -> tuple[Matrix, Matrix]:
    """(A, B) with states [y, dy]: y = w^2 / (s^2 + 2 zeta w s + w^2) u."""
    w2 = frequency * frequency
    return [[0.0, 1.0], [-w2, -2.0 * damping * frequency]], [[0.0], [w2]]


def filter_step(discrete: tuple[Matrix, Matrix], x: list[float], u: float) -> list[float]:
    ad, bd = discrete
    out = mat_vec(ad, x)
    return [v + bd[i][0] * u for i, v in enumerate(out)]


@dataclass
class TiltState:
    """Angle [rad] and rate [rad/s] of one tilt channel, and whether a limit acted in the last step."""

    angle: float = 0.0
    rate: float = 0.0
    rate_limited: bool = False
    acceleration_limited: bool = False


def tilt_step(state: TiltState, rate_command: float, dt: float, s: CueingSettings) -> None:
    """Follow a rate command [rad/s] within the rate and acceleration limits for dt [s] (exact for the
    constant acceleration of the step); the rate never leaves +-tilt_rate_max."""
    limit = s.tilt_rate_max
    command = _clip(rate_command, limit)
    state.rate_limited = command != rate_command
    acceleration = (command - state.rate) / dt
    bounded = _clip(acceleration, s.tilt_acceleration_max)
    state.acceleration_limited = bounded != acceleration
    new_rate = _clip(state.rate + bounded * dt, limit)
    state.angle = state.angle + 0.5 * (state.rate + new_rate) * dt
    state.rate = new_rate


def tilt_rate_command(state: TiltState, target: float, s: CueingSettings) -> float:
    """Rate command towards a target angle: gain * error, slowed so that the acceleration limit can stop it."""
    error = target - state.angle
    magnitude = s.tilt_gain * abs(error)
    stopping = math.sqrt(2.0 * s.tilt_acceleration_max * abs(error))
    if stopping < magnitude:
        magnitude = stopping
    return magnitude if error >= 0.0 else -magnitude


def legs_within(s: CueingSettings, pz: float, alpha: float, beta: float) -> bool:
    """True when every leg keeps ``stroke_reserve`` of the stroke free at both ends."""
    reserve = s.stroke_reserve * (s.l_max - s.l_min)
    low = s.l_min + reserve
    high = s.l_max - reserve
    for length in inverse_kinematics(s.a, s.l0, pz, alpha, beta):
        if length < low or length > high:
            return False
    return True


def guard_scale(s: CueingSettings, pz: float, alpha: float, beta: float) -> float:
    """Largest lambda in [0, 1] with lambda * (p_z, alpha, beta) inside the guarded workspace (bisection)."""
    if legs_within(s, pz, alpha, beta):
        return 1.0
    low = 0.0
    high = 1.0
    for _ in range(40):
        middle = 0.5 * (low + high)
        if legs_within(s, middle * pz, middle * alpha, middle * beta):
            low = middle
        else:
            high = middle
    return low


OUTPUT_NAMES = (
    "pz_ref", "alpha_ref", "beta_ref", "gamma_ref", "dpz_ref", "dalpha_ref", "dbeta_ref", "dgamma_ref",
    "theta_tilt", "phi_tilt", "theta_tilt_rate", "phi_tilt_rate",
)  # fmt: skip
FLAG_NAMES = (
    "input_limited",
    "tilt_rate_limited",
    "tilt_acceleration_limited",
    "workspace_limited",
    "yaw_limited",
)


class CueingCore:
    """The cueing state machine: ``step(inputs, preview, dt)``, then ``outputs()`` and ``flags()``."""

    def __init__(self, settings: CueingSettings) -> None:
        self.s = settings
        self._discrete: dict[float, dict[str, tuple[Matrix, Matrix]]] = {}
        self.planner: AxisPlanner | None = None
        if settings.algorithm == ALGORITHM_IMPROVED:
            self.weights = MpcWeights(
                iterations=settings.mpc_iterations,
                w_force=settings.mpc_w_force,
                w_rate=settings.mpc_w_rate,
                w_angle=settings.mpc_w_angle,
                tilt_rate_max=settings.tilt_rate_max,
                rotation_acceleration_max=settings.rotation_acceleration_max,
            )
            self.planner = AxisPlanner(self.weights, settings.g, settings.head_height)
        self.reset()

    def reset(self) -> None:
        self.heave = [0.0, 0.0, 0.0]
        self.rot = [[0.0, 0.0], [0.0, 0.0]]  # classical roll/pitch rate filters (in the phi coordinate)
        self.yaw = [0.0, 0.0]
        self.lp = [[0.0, 0.0], [0.0, 0.0]]  # tilt low-pass per axis (0: longitudinal, 1: lateral)
        self.tilt = [TiltState(), TiltState()]
        # improved: per axis the rotation (angle, rate, acceleration), the plan, the simulator's and the
        # vehicle's vestibular states, the command held until the next plan
        self.rotation = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        self.plan = [[0.0] * 40, [0.0] * 40]
        self.sim_state = [[0.0] * STATE_SIZE, [0.0] * STATE_SIZE]
        self.veh_oto = [[0.0, 0.0], [0.0, 0.0]]
        self.veh_canal = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
        self.tilt_command = [0.0, 0.0]
        self.time = 0.0
        self.next_plan = 0.0
        self.last_inputs = [0.0] * 6
        self.scale = 1.0
        self.previous_raw = [0.0, 0.0, 0.0]
        self._outputs = [0.0] * len(OUTPUT_NAMES)
        self._flags = [False] * len(FLAG_NAMES)

    # ---------------------------------------------------------------- discretization cache
    def _matrices(self, dt: float) -> dict[str, tuple[Matrix, Matrix]]:
        cached = self._discrete.get(dt)
        if cached is None:
            s = self.s
            cached = {
                "heave": discretize(*heave_filter(s), dt),
                "rot": discretize(*rate_filter(s.rotation_frequency, s.rotation_damping), dt),
                "yaw": discretize(*rate_filter(s.yaw_frequency, s.yaw_damping), dt),
                "lp": discretize(*low_pass(s.tilt_frequency, s.tilt_damping), dt),
                "oto": discretize(otolith_model().A, otolith_model().B, dt),
                "canal": discretize(canal_model().A, canal_model().B, dt),
            }
            if self.planner is not None:
                from .mpc import axis_model

                cached["axis"] = discretize(*axis_model(s.g, s.head_height), dt)
            if len(self._discrete) > 8:
                self._discrete.clear()
            self._discrete[dt] = cached
        return cached

    # ---------------------------------------------------------------- step
    def scaled_inputs(self, inputs: list[float]) -> tuple[list[float], bool]:
        """(scaled and limited [f_x, f_y, a_z, w_x, w_y, w_z], whether a limit acted); a_z = f_z - g."""
        s = self.s
        raw = [
            s.scale_force * inputs[0],
            s.scale_force * inputs[1],
            s.scale_heave * (inputs[2] - s.g),
            s.scale_rate * inputs[3],
            s.scale_rate * inputs[4],
            s.scale_rate * inputs[5],
        ]
        limits = (s.force_limit, s.force_limit, s.heave_limit, s.rate_limit, s.rate_limit, s.rate_limit)
        out = [_clip(v, m) for v, m in zip(raw, limits)]
        return out, out != raw

    def step(self, inputs: list[float], preview: list[float], dt: float) -> None:
        """Advance by dt [s] with the six inputs held; preview: f_x, f_y, omega_x, omega_y at the preview
        points (PREVIEW_POINTS each, t + k PREVIEW_SPACING), used by the improved algorithm."""
        s = self.s
        if s.algorithm == ALGORITHM_NONE:
            self.time = self.time + dt
            return
        m = self._matrices(dt)
        u, limited = self.scaled_inputs(inputs)
        self.heave = filter_step(m["heave"], self.heave, u[2])
        self.yaw = filter_step(m["yaw"], self.yaw, u[5])
        # axis 0: longitudinal (phi = -beta, f_x, canal on -omega_y); axis 1: lateral (phi = alpha, f_y, omega_x)
        forces = (u[0], u[1])
        rates = (-u[4], u[3])
        if s.algorithm == ALGORITHM_CLASSICAL:
            for axis in (0, 1):
                self.rot[axis] = filter_step(m["rot"], self.rot[axis], rates[axis])
                self.lp[axis] = filter_step(m["lp"], self.lp[axis], forces[axis])
                ratio = _clip(self.lp[axis][0] / s.g, math.sin(s.tilt_max))
                target = math.asin(ratio)
                tilt_step(self.tilt[axis], tilt_rate_command(self.tilt[axis], target, s), dt, s)
        else:
            if self.time >= self.next_plan - 1e-9 * max(1.0, self.time):
                self._replan(forces, rates, preview)
                self.next_plan = self.next_plan + self.weights.period
            for axis in (0, 1):
                self._advance_axis(axis, m, forces[axis], rates[axis], dt)
        self.last_inputs = list(u)
        self.time = self.time + dt
        self._compose(dt, limited)

    def _replan(self, forces: tuple[float, float], rates: tuple[float, float], preview: list[float]) -> None:
        """A new plan per axis from the vestibular states and the preview (or the present inputs held)."""
        s = self.s
        n = self.weights.steps
        period = self.weights.period
        for axis in (0, 1):
            force_points = [forces[axis]]
            rate_points = [rates[axis]]
            for k in range(PREVIEW_POINTS):
                if s.use_preview:
                    f = s.scale_force * preview[(0 if axis == 0 else 1) * PREVIEW_POINTS + k]
                    w = s.scale_rate * preview[(3 if axis == 0 else 2) * PREVIEW_POINTS + k]
                    force_points.append(_clip(f, s.force_limit))
                    rate_points.append(_clip(-w if axis == 0 else w, s.rate_limit))
                else:
                    force_points.append(forces[axis])
                    rate_points.append(rates[axis])
            held_f = []
            held_w = []
            for k in range(n):
                position = (k + 0.5) * period / PREVIEW_SPACING
                i = int(position)
                if i >= PREVIEW_POINTS:
                    held_f.append(force_points[-1])
                    held_w.append(rate_points[-1])
                    continue
                w8 = position - i
                held_f.append(force_points[i] + (force_points[i + 1] - force_points[i]) * w8)
                held_w.append(rate_points[i] + (rate_points[i + 1] - rate_points[i]) * w8)
            assert self.planner is not None
            ref_f, ref_w = self.planner.references(self.veh_oto[axis], self.veh_canal[axis], held_f, held_w)
            # the plan shapes only the errors still to come: the simulator's vestibular states start equal
            # to the vehicle's, so the slow after-effects of past errors are not chased (the platform
            # returns to neutral after a sustained cue instead of mimicking the otolith's adaptation)
            x0 = [0.0] * STATE_SIZE
            x0[3], x0[4] = self.veh_oto[axis]
            x0[5], x0[6], x0[7] = self.veh_canal[axis]
            x0[0] = self.tilt[axis].angle
            x0[1] = self.rotation[axis][0]
            x0[2] = self.rotation[axis][1]
            warm = self.plan[axis][2:] + self.plan[axis][-2:]
            plan = self.planner.plan(x0, ref_f, ref_w, self.tilt_command[axis], warm)
            self.plan[axis] = plan
            self.tilt_command[axis] = plan[0]
            self.rotation[axis][2] = plan[1]

    def _advance_axis(self, axis: int, m: dict, force: float, rate: float, dt: float) -> None:
        s = self.s
        tilt = self.tilt[axis]
        before = tilt.angle
        tilt_step(tilt, self.tilt_command[axis], dt, s)
        applied_rate = (tilt.angle - before) / dt
        angle, velocity, acceleration = self.rotation[axis]
        limit = 2.0 * s.tilt_max
        new_velocity = velocity + acceleration * dt
        new_angle = angle + 0.5 * (velocity + new_velocity) * dt
        if abs(new_angle) > limit:  # the rotation part never exceeds twice the tilt limit
            new_angle = _clip(new_angle, limit)
            new_velocity = 0.0
        self.rotation[axis] = [new_angle, new_velocity, acceleration]
        x = filter_step_2(m["axis"], self.sim_state[axis], applied_rate, acceleration)
        x[0] = tilt.angle
        x[1] = new_angle
        x[2] = new_velocity
        self.sim_state[axis] = x
        self.veh_oto[axis] = filter_step(m["oto"], self.veh_oto[axis], force)
        self.veh_canal[axis] = filter_step(m["canal"], self.veh_canal[axis], rate)

    def _compose(self, dt: float, limited: bool) -> None:
        """Sum the channels, apply the workspace guard, publish outputs and flags."""
        s = self.s
        if s.algorithm == ALGORITHM_CLASSICAL:
            rot_angle = (self.rot[0][1], self.rot[1][1])
            # angle rate of s/(s^2+2zw s+w^2): q'' = u - 2 z w q' - w^2 q with the input of the last step
            w = s.rotation_frequency
            z = s.rotation_damping
            rates_in = (-self.last_inputs[4], self.last_inputs[3])
            rot_rate = tuple(
                rates_in[i] - 2.0 * z * w * self.rot[i][1] - w * w * self.rot[i][0] for i in (0, 1)
            )
        else:
            rot_angle = (self.rotation[0][0], self.rotation[1][0])
            rot_rate = (self.rotation[0][1], self.rotation[1][1])
        phi = [self.tilt[i].angle + rot_angle[i] for i in (0, 1)]
        dphi = [self.tilt[i].rate + rot_rate[i] for i in (0, 1)]
        pz = self.heave[1]
        dpz = self.heave[2]
        alpha = phi[1]
        beta = -phi[0]
        dalpha = dphi[1]
        dbeta = -dphi[0]
        scale = guard_scale(s, pz, alpha, beta)
        scale_rate = (scale - self.scale) / dt
        self.scale = scale
        raw = (pz, alpha, beta)
        pz_ref = scale * pz
        alpha_ref = scale * alpha
        beta_ref = scale * beta
        dpz_ref = scale * dpz + scale_rate * raw[0]
        dalpha_ref = scale * dalpha + scale_rate * raw[1]
        dbeta_ref = scale * dbeta + scale_rate * raw[2]
        gamma = self.yaw[1]
        w = s.yaw_frequency
        dgamma = self.last_inputs[5] - 2.0 * s.yaw_damping * w * self.yaw[1] - w * w * self.yaw[0]
        yaw_limited = abs(gamma) > s.gamma_max
        if yaw_limited:
            gamma = _clip(gamma, s.gamma_max)
            dgamma = 0.0
        self._outputs = [
            pz_ref, alpha_ref, beta_ref, gamma, dpz_ref, dalpha_ref, dbeta_ref, dgamma,
            -self.tilt[0].angle, self.tilt[1].angle, -self.tilt[0].rate, self.tilt[1].rate,
        ]  # fmt: skip
        self._flags = [
            limited,
            self.tilt[0].rate_limited or self.tilt[1].rate_limited,
            self.tilt[0].acceleration_limited or self.tilt[1].acceleration_limited,
            scale < 1.0,
            yaw_limited,
        ]

    def outputs(self) -> list[float]:
        """Values of OUTPUT_NAMES."""
        return list(self._outputs)

    def flags(self) -> list[bool]:
        """Values of FLAG_NAMES (whether each limit acted in the last step)."""
        return list(self._flags)

    # ---------------------------------------------------------------- state
    def get_state(self) -> dict:
        return {
            "heave": list(self.heave),
            "rot": [list(v) for v in self.rot],
            "yaw": list(self.yaw),
            "lp": [list(v) for v in self.lp],
            "tilt": [asdict(t) for t in self.tilt],
            "rotation": [list(v) for v in self.rotation],
            "plan": [list(v) for v in self.plan],
            "sim_state": [list(v) for v in self.sim_state],
            "veh_oto": [list(v) for v in self.veh_oto],
            "veh_canal": [list(v) for v in self.veh_canal],
            "tilt_command": list(self.tilt_command),
            "time": self.time,
            "next_plan": self.next_plan,
            "last_inputs": list(self.last_inputs),
            "scale": self.scale,
            "outputs": list(self._outputs),
            "flags": list(self._flags),
        }

    def set_state(self, state: dict) -> None:
        self.heave = [float(v) for v in state["heave"]]
        self.rot = [[float(v) for v in r] for r in state["rot"]]
        self.yaw = [float(v) for v in state["yaw"]]
        self.lp = [[float(v) for v in r] for r in state["lp"]]
        self.tilt = [TiltState(**t) for t in state["tilt"]]
        self.rotation = [[float(v) for v in r] for r in state["rotation"]]
        self.plan = [[float(v) for v in r] for r in state["plan"]]
        self.sim_state = [[float(v) for v in r] for r in state["sim_state"]]
        self.veh_oto = [[float(v) for v in r] for r in state["veh_oto"]]
        self.veh_canal = [[float(v) for v in r] for r in state["veh_canal"]]
        self.tilt_command = [float(v) for v in state["tilt_command"]]
        self.time = float(state["time"])
        self.next_plan = float(state["next_plan"])
        self.last_inputs = [float(v) for v in state["last_inputs"]]
        self.scale = float(state["scale"])
        self._outputs = [float(v) for v in state["outputs"]]
        self._flags = [bool(v) for v in state["flags"]]


def filter_step_2(discrete: tuple[Matrix, Matrix], x: list[float], u0: float, u1: float) -> list[float]:
    """One exact ZOH step of a two-input model."""
    ad, bd = discrete
    out = mat_vec(ad, x)
    return [v + bd[i][0] * u0 + bd[i][1] * u1 for i, v in enumerate(out)]
