"""The platform as a simulated system: exact dynamics, actuator saturation, end stops and integration.

:class:`PlatformSimulator` is the FMI-free core of the ``Platform4DOF`` FMU; the in-process loop and
the tests drive it directly. Inputs are held constant over each call of :meth:`PlatformSimulator.step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fmu_support.kinematics import forward_kinematics, forward_rates

from . import dynamics_generated
from .dynamics import pack_parameters, solve_spd4
from .integrator import TABLEAUS, IntegrationError, IntegratorStats, integrate
from .noise import GaussianSource, MeasurementNoise, add_noise
from .parameters import PlatformParameters

TWO_PI = 2.0 * math.pi
STOP_RAMP = 1e-3
"""Penetration over which the end-stop damping fades in [m]."""


@dataclass(frozen=True)
class IntegratorSettings:
    """Error control of the plant's embedded Runge-Kutta integrator [-, SI state units]."""

    rtol: float = 1e-6
    atol: float = 1e-9
    integrator: int = 0  # 0 Bogacki-Shampine 3(2), 1 Dormand-Prince 5(4)
    max_steps: int = 20000  # per communication step; bounds the work (and the time) of one doStep

    def __post_init__(self) -> None:
        for name in ("rtol", "atol"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be > 0 and finite, got {value!r}")
        if self.rtol >= 1.0:
            raise ValueError(f"rtol must be < 1, got {self.rtol!r}")
        if self.integrator not in TABLEAUS:
            raise ValueError(f"integrator must be one of {sorted(TABLEAUS)}, got {self.integrator!r}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps!r}")


def saturate(value: float, limit: float) -> float:
    """Clip ``value`` to [-limit, limit]."""
    return limit if value > limit else (-limit if value < -limit else value)


class PlatformSimulator:
    """State q = (l1, l2, l3, gamma), dq and the contact bookkeeping of the platform, advanced in time."""

    def __init__(
        self,
        params: PlatformParameters,
        settings: IntegratorSettings | None = None,
        q0: tuple[float, ...] | None = None,
        dq0: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0),
        t0: float = 0.0,
        noise: MeasurementNoise | None = None,
    ) -> None:
        self.params = params
        self.settings = settings or IntegratorSettings()
        self.noise = MeasurementNoise() if noise is None else noise
        if not isinstance(self.noise, MeasurementNoise):
            raise TypeError(f"noise must be a MeasurementNoise, got {type(self.noise).__name__}")
        self._noise_deviations = self.noise.deviations()
        self.noise_source = GaussianSource(self.noise.noise_seed)
        self._packed = pack_parameters(params)
        self._tableau = TABLEAUS[self.settings.integrator]
        if q0 is None:
            q0 = (params.l0, params.l0, params.l0, 0.0)
        state = [float(v) for v in (*q0, *dq0)]
        if len(state) != 8 or not all(math.isfinite(v) for v in state):
            raise ValueError(f"initial state must be 4 finite positions and 4 finite rates, got {state!r}")
        forward_kinematics(params.a, params.l0, state[0], state[1], state[2])  # raises for impossible legs
        self.t = float(t0)
        self.y = state
        self.h = 1e-3  # integrator trial step carried between calls [s]
        self.end_stop_hits = 0
        self.in_contact = [self._contact(i, state[i]) for i in range(3)]
        self.applied = (0.0, 0.0, 0.0, 0.0)
        self.stats = IntegratorStats()
        self.model_evaluations = 0
        self._terms_key: tuple | None = None
        self._terms: tuple = ()
        self._force = (0.0, 0.0, 0.0, 0.0)
        self._extra_weight = 0.0

    # ------------------------------------------------------------------ model
    def _contact(self, i: int, length: float) -> bool:
        return length < self.params.l_min or length > self.params.l_max

    def terms(self, y: list) -> tuple:
        """Model terms (M, h, D_robot, Z) at the state ``y``, cached for the last state evaluated."""
        key = tuple(y)
        if key == self._terms_key:
            return self._terms
        p = self.params
        _, alpha, beta = forward_kinematics(p.a, p.l0, y[0], y[1], y[2])
        self._terms = dynamics_generated.model_terms(self._packed, alpha, beta, y[4], y[5], y[6], y[7])
        self._terms_key = key
        self.model_evaluations += 1
        return self._terms

    def person_weight(self, t: float) -> float:
        """Vertical load at the person's centre of mass [N]: m_h g + sinusoidal variation + F_dist."""
        p = self.params
        w = p.m_h * p.g + self._extra_weight
        if p.weight_amplitude != 0.0:
            w += p.weight_amplitude * math.sin(TWO_PI * p.weight_frequency * t)
        return w

    def end_stop_forces(self, y: list) -> tuple[float, float, float]:
        """Unilateral spring-damper forces of the stroke end stops on the three legs [N].

        The damping fades in over the first STOP_RAMP of penetration, so that the force is continuous when
        contact begins (a jump there would make the error control collapse the step size); it never pulls.
        """
        p = self.params
        out = [0.0, 0.0, 0.0]
        for i in range(3):
            length = y[i]
            rate = y[4 + i]
            if length < p.l_min:
                depth = p.l_min - length
                out[i] = max(0.0, p.k_stop * depth - p.c_stop * rate * min(1.0, depth / STOP_RAMP))
            elif length > p.l_max:
                depth = length - p.l_max
                out[i] = min(0.0, -p.k_stop * depth - p.c_stop * rate * min(1.0, depth / STOP_RAMP))
        return out[0], out[1], out[2]

    def derivative(self, t: float, y: list) -> list:
        """State derivative [dq, ddq] under the held actuator forces [SI]."""
        m = self.terms(y)
        weight = self.person_weight(t)
        stop = self.end_stop_forces(y)
        f = self._force
        rhs = (
            f[0] + stop[0] - m[10] - m[14] - weight * m[18],
            f[1] + stop[1] - m[11] - m[15] - weight * m[19],
            f[2] + stop[2] - m[12] - m[16] - weight * m[20],
            f[3] - m[13] - m[17] - weight * m[21],
        )
        ddq = solve_spd4(m[:10], rhs)
        return [y[4], y[5], y[6], y[7], ddq[0], ddq[1], ddq[2], ddq[3]]

    # ------------------------------------------------------------------ stepping
    def set_inputs(self, forces: tuple[float, float, float, float], F_dist: float = 0.0) -> None:
        """Hold the commanded forces (F1, F2, F3 [N], tau_gamma [N*m]) and F_dist [N], saturated."""
        p = self.params
        self._force = (
            saturate(forces[0], p.F_max),
            saturate(forces[1], p.F_max),
            saturate(forces[2], p.F_max),
            saturate(forces[3], p.tau_max),
        )
        self._extra_weight = F_dist
        self.applied = self._force

    def _count_contacts(self, t: float, y: list) -> None:
        for i in range(3):
            now = self._contact(i, y[i])
            if now and not self.in_contact[i]:
                self.end_stop_hits += 1
            self.in_contact[i] = now

    def step(self, dt: float) -> None:
        """Advance by ``dt`` [s] with the held inputs; the state is unchanged when it raises."""
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"step size must be > 0 s and finite, got {dt!r}")
        s = self.settings
        contacts = list(self.in_contact)
        hits = self.end_stop_hits
        try:
            k0 = self.derivative(self.t, self.y)
            y, _, h = integrate(
                self.derivative,
                self.t,
                self.y,
                k0,
                self.t + dt,
                self.h,
                s.rtol,
                s.atol,
                self._tableau,
                self.stats,
                s.max_steps,
                self._count_contacts,
            )
        except (ValueError, ZeroDivisionError, OverflowError, IntegrationError) as exc:
            self.in_contact = contacts
            self.end_stop_hits = hits
            raise IntegrationError(f"plant integration failed at t = {self.t!r} s: {exc}") from exc
        if not all(math.isfinite(v) for v in y):
            self.in_contact = contacts
            self.end_stop_hits = hits
            raise IntegrationError(f"plant state is not finite after t = {self.t!r} s")
        self.y = y
        self.h = h
        self.t += dt

    # ------------------------------------------------------------------ outputs
    def measure(self) -> list[float]:
        """Measured l1, l2, l3, gamma, dl1, dl2, dl3, dgamma [m, rad, m/s, rad/s]: the state plus sensor noise.

        Draws 8 new normal samples when any noise deviation is > 0 (call it once per communication step,
        when the outputs are published); without noise it returns the state itself, bit for bit.
        """
        if not self.noise.enabled:
            return list(self.y)
        return add_noise(self.noise_source, self._noise_deviations, self.y)

    def pose(self) -> tuple[float, float, float]:
        """Panel pose (p_z [m], alpha [rad], beta [rad]) by forward kinematics."""
        return forward_kinematics(self.params.a, self.params.l0, self.y[0], self.y[1], self.y[2])

    def pose_rates(self) -> tuple[float, float, float]:
        """Panel pose rates (dp_z [m/s], dalpha, dbeta [rad/s])."""
        _, alpha, beta = self.pose()
        return forward_rates(self.params.a, alpha, beta, self.y[4], self.y[5], self.y[6])

    def kinetic_energy(self) -> float:
        """Kinetic energy 1/2 dq^T M dq of robot and person [J]."""
        m = self.terms(self.y)
        d = self.y[4:]
        full = (
            (m[0], m[1], m[2], m[3]),
            (m[1], m[4], m[5], m[6]),
            (m[2], m[5], m[7], m[8]),
            (m[3], m[6], m[8], m[9]),
        )
        total = 0.0  # added left to right, as Python 3.11's sum() (3.12+ compensates float sums)
        for i in range(4):
            for j in range(4):
                total += d[i] * full[i][j] * d[j]
        return 0.5 * total

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        """Everything needed to continue bit-identically, as JSON-serialisable values."""
        return {
            "t": self.t,
            "y": list(self.y),
            "h": self.h,
            "hits": self.end_stop_hits,
            "contact": list(self.in_contact),
            "force": list(self._force),
            "extra_weight": self._extra_weight,
            "steps": self.stats.steps,
            "rejected": self.stats.rejected,
            "evaluations": self.model_evaluations,
            "noise": self.noise_source.get_state(),
        }

    def set_state(self, state: dict) -> None:
        """Restore what :meth:`get_state` returned."""
        self.t = float(state["t"])
        self.y = [float(v) for v in state["y"]]
        self.h = float(state["h"])
        self.end_stop_hits = int(state["hits"])
        self.in_contact = [bool(v) for v in state["contact"]]
        self._force = tuple(float(v) for v in state["force"])
        self.applied = self._force
        self._extra_weight = float(state["extra_weight"])
        self.stats = IntegratorStats(int(state["steps"]), int(state["rejected"]))
        self.model_evaluations = int(state["evaluations"])
        self.noise_source.set_state(state["noise"])
        self._terms_key = None
