"""Dynamic surface control (DSC) law with the optional fuzzy feed-forward (MODEL.md section 5, corrected).

    e1 = q - q_d,  xbar2 = dq_d - k1 e1,  tau dx2d + x2d = xbar2 with x2d(0) = xbar2(0),  e2 = dq - x2d
    u = h_hat + D_hat + M_hat [dx2d - (k2 + rho^2/(2 eps)) e2] + F_fuzzy(e1),  then saturated

The controller's nominal model knows the robot only, never the person (that is the disturbance):
``nominal_model=0`` the reduced model (constant M0, h = 0, D0), ``nominal_model=1`` the exact robot model
evaluated at the measured q, dq. The law is evaluated from the current inputs (direct feedthrough); the
filter state x2d advances once per communication step (explicit Euler). Plain Python (no numpy).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from fmu_support.checks import check_finite_fields, check_signs
from fmu_support.kinematics import inverse_kinematics, inverse_rates
from plant_fmu.parameters import PlatformParameters
from plant_fmu.reduced_model import reduced_gravity, reduced_mass_matrix

from .fuzzy import FuzzyChannel, default_channels, fuzzy_output, is_finite_number

Vector4 = tuple[float, float, float, float]

NOMINAL_REDUCED = 0
"""``nominal_model`` value: reduced small-angle model M0, h = 0, D0 (MODEL.md 4.1)."""

NOMINAL_EXACT = 1
"""``nominal_model`` value: exact robot model without the person (plant_fmu.dynamics)."""

_GAIN_UNITS = {"k1": "1/s", "tau": "s", "k2": "1/s", "rho": "(robust bound)", "eps": "(Young's constant)"}


@dataclass(frozen=True)
class DSCGains:
    """DSC gains: k1 [1/s], filter time constant tau [s], k2 [1/s], robust bound rho and its constant eps."""

    k1: float = 4.0
    tau: float = 0.09
    k2: float = 50.0
    rho: float = 7.0
    eps: float = 0.5

    def __post_init__(self) -> None:
        check_finite_fields(self)
        check_signs(self, ("k1", "tau", "eps"), ("k2", "rho"), _GAIN_UNITS)

    @property
    def k2_effective(self) -> float:
        """Gain on e2 that the law actually uses, K2eff = k2 + rho^2/(2 eps) [1/s]."""
        return self.k2 + self.rho * self.rho / (2.0 * self.eps)


@dataclass(frozen=True)
class ControlOutput:
    """One evaluation of the law: commands [N, N, N, N.m], errors [m, rad], filter signals [m/s, m/s^2]."""

    u_unsaturated: Vector4  # command before saturation [N, N, N, N.m]
    u: Vector4  # command after saturation to +-F_max (legs) and +-tau_max (yaw) [N, N, N, N.m]
    e1: Vector4  # q - q_ref [m, m, m, rad]
    e2: Vector4  # dq - x2d [m/s, m/s, m/s, rad/s]
    F_ff: Vector4  # fuzzy feed-forward (zeros when use_fuzzy is off) [N, N, N, N.m]
    xbar2: Vector4  # virtual control dq_ref - k1 e1 [m/s, rad/s]
    x2d: Vector4  # filter state used by this evaluation [m/s, rad/s]
    dx2d: Vector4  # filter derivative (xbar2 - x2d)/tau [m/s^2, rad/s^2]
    saturated: tuple[bool, bool, bool, bool]  # channel whose command was clipped


def _vector4(name: str, values: Sequence[float]) -> Vector4:
    """Validate a 4-vector of finite numbers and return it as a tuple of floats."""
    if len(values) != 4:
        raise ValueError(f"{name} must have 4 entries, got {len(values)}")
    out = tuple(float(v) for v in values)
    for i, v in enumerate(out):
        if not math.isfinite(v):
            raise ValueError(f"{name}[{i + 1}] must be finite, got {v!r}")
    return out  # type: ignore[return-value]


def _tuple4(values: Sequence[float]) -> Vector4:
    """The 4 entries of values as a Vector4."""
    return values[0], values[1], values[2], values[3]


def _mat_vec(m: Sequence[Sequence[float]], v: Sequence[float]) -> Vector4:
    """Product of a 4x4 matrix and a 4-vector, added left to right from 0.0 (Python 3.11's float sum()).

    Written out because Python 3.12+ makes sum() of floats compensated; the native core mirrors this order.
    """
    out = [0.0 + m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] + m[i][3] * v[3] for i in range(4)]
    return out[0], out[1], out[2], out[3]


def _clip(value: float, limit: float) -> float:
    """value clipped to [-limit, limit]."""
    return max(-limit, min(limit, value))


class DSCController:
    """Stateful DSC (+ fuzzy) law; the only state is the filter x2d and the last virtual control xbar2."""

    def __init__(
        self,
        params: PlatformParameters,
        gains: DSCGains | None = None,
        channels: Sequence[FuzzyChannel] | None = None,
        use_fuzzy: bool = True,
        nominal_model: int = NOMINAL_REDUCED,
        F_max: float = 2000.0,
        tau_max: float = 300.0,
    ) -> None:
        if not isinstance(params, PlatformParameters):
            raise TypeError(f"params must be a PlatformParameters, got {type(params).__name__}")
        self.params = params
        self.gains = DSCGains() if gains is None else gains
        if not isinstance(self.gains, DSCGains):
            raise TypeError(f"gains must be a DSCGains, got {type(self.gains).__name__}")
        self.channels = tuple(default_channels() if channels is None else channels)
        if len(self.channels) != 4 or not all(isinstance(c, FuzzyChannel) for c in self.channels):
            raise ValueError(f"channels must be 4 FuzzyChannel, got {channels!r}")
        if not isinstance(use_fuzzy, bool):
            raise TypeError(f"use_fuzzy must be a bool, got {use_fuzzy!r}")
        self.use_fuzzy = use_fuzzy
        if isinstance(nominal_model, bool) or nominal_model not in (NOMINAL_REDUCED, NOMINAL_EXACT):
            raise ValueError(f"nominal_model must be 0 (reduced) or 1 (exact), got {nominal_model!r}")
        self.nominal_model = nominal_model
        for name, value, unit in (("F_max", F_max, "N"), ("tau_max", tau_max, "N.m")):
            if not is_finite_number(value) or value <= 0.0:
                raise ValueError(f"{name} must be > 0 {unit}, got {value!r}")
        self.F_max = float(F_max)
        self.tau_max = float(tau_max)
        self._robot = params.without_person()
        self._M0 = reduced_mass_matrix(self._robot)
        self._D0 = reduced_gravity(self._robot)
        self._dynamics: Any = None
        if nominal_model == NOMINAL_EXACT:
            from plant_fmu import dynamics  # lazy: only the exact nominal model needs it

            self._dynamics = dynamics
        self._x2d: list[float] | None = None
        self._xbar2: list[float] | None = None

    def reset(self) -> None:
        """Forget the filter state; the next evaluate starts it at x2d = xbar2 (x2d(0) = xbar2(0))."""
        self._x2d = None
        self._xbar2 = None

    def _nominal(
        self, q: Vector4, dq: Vector4
    ) -> tuple[Sequence[Sequence[float]], Sequence[float], Sequence[float]]:
        """Nominal M_hat [kg, kg.m, kg.m^2], h_hat = C dq [N, N.m] and D_hat [N, N.m] at the measured state."""
        if self._dynamics is None:
            return self._M0, (0.0, 0.0, 0.0, 0.0), self._D0
        return self._dynamics.model(self._robot, q, dq)

    def _surfaces(
        self, q_ref: Sequence[float], dq_ref: Sequence[float], q: Sequence[float], dq: Sequence[float]
    ) -> tuple[Vector4, Vector4, Vector4, Vector4, Vector4, Vector4, Vector4]:
        """The start both laws share: the checked q, dq and e1, xbar2, x2d, dx2d, e2 [m, rad, m/s, m/s^2].

        Starts the filter on the first call after reset (x2d = xbar2) and keeps xbar2 for :meth:`advance`.
        """
        q_ref = _vector4("q_ref", q_ref)
        dq_ref = _vector4("dq_ref", dq_ref)
        q4 = _vector4("q", q)
        dq4 = _vector4("dq", dq)
        k1 = self.gains.k1
        tau = self.gains.tau
        e1 = _tuple4([q4[i] - q_ref[i] for i in range(4)])
        xbar2 = _tuple4([dq_ref[i] - k1 * e1[i] for i in range(4)])
        if self._x2d is None:
            self._x2d = list(xbar2)
        x2d = _tuple4(self._x2d)
        self._xbar2 = list(xbar2)
        dx2d = _tuple4([(xbar2[i] - x2d[i]) / tau for i in range(4)])
        e2 = _tuple4([dq4[i] - x2d[i] for i in range(4)])
        return q4, dq4, e1, xbar2, x2d, dx2d, e2

    def evaluate(
        self, q_ref: Sequence[float], dq_ref: Sequence[float], q: Sequence[float], dq: Sequence[float]
    ) -> ControlOutput:
        """Control law from the joint reference and measurement [m, rad, m/s, rad/s]; see the module doc.

        Changes no state except on the first call after reset, which sets x2d = xbar2.
        """
        q, dq, e1, xbar2, x2d, dx2d, e2 = self._surfaces(q_ref, dq_ref, q, dq)
        k2_eff = self.gains.k2_effective
        m_hat, h_hat, d_hat = self._nominal(q, dq)
        bracket = tuple(dx2d[i] - k2_eff * e2[i] for i in range(4))
        m_term = _mat_vec(m_hat, bracket)
        if self.use_fuzzy:
            f_ff = tuple(fuzzy_output(self.channels[i], e1[i]) for i in range(4))
        else:
            f_ff = (0.0, 0.0, 0.0, 0.0)
        u_raw = tuple(h_hat[i] + d_hat[i] + m_term[i] + f_ff[i] for i in range(4))
        limits = (self.F_max, self.F_max, self.F_max, self.tau_max)
        u = tuple(_clip(u_raw[i], limits[i]) for i in range(4))
        saturated = tuple(u[i] != u_raw[i] for i in range(4))
        return ControlOutput(
            u_unsaturated=u_raw,
            u=u,
            e1=e1,
            e2=e2,
            F_ff=f_ff,  # type: ignore[arg-type]
            xbar2=xbar2,
            x2d=x2d,
            dx2d=dx2d,
            saturated=saturated,
        )

    def advance(self, dt: float) -> None:
        """Advance the filter one communication step dt [s]: x2d += dt (xbar2 - x2d)/tau (explicit Euler).

        Refuses dt >= 2 tau, where that scheme is unstable, instead of returning a diverging filter state.
        """
        if not is_finite_number(dt) or dt <= 0.0:
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        if self._x2d is None or self._xbar2 is None:
            raise ValueError("advance called before any evaluate: the filter state x2d is not initialized")
        tau = self.gains.tau
        if dt >= 2.0 * tau:  # |1 - dt/tau| >= 1: the explicit-Euler filter would grow without bound
            raise ValueError(
                f"communication step dt = {dt!r} s is too long for the DSC filter (explicit Euler "
                f"with tau = {tau!r} s is stable only for dt < 2 tau = {2.0 * tau!r} s)"
            )
        x2d = self._x2d
        xbar2 = self._xbar2
        self._x2d = [x2d[i] + dt * (xbar2[i] - x2d[i]) / tau for i in range(4)]

    STATE_ATTRIBUTES: tuple[str, ...] = ("_x2d", "_xbar2")
    """The attributes that hold the law's state (lists of floats, or None before the first evaluation)."""

    def snapshot(self) -> tuple[list[float] | None, ...]:
        """The state as it is, finite or not (no checks), so that a refused step can put it back."""
        return tuple(
            None if value is None else list(value)
            for value in map(self.__getattribute__, self.STATE_ATTRIBUTES)
        )

    def restore(self, snapshot: tuple[list[float] | None, ...]) -> None:
        """Put back what :meth:`snapshot` returned."""
        for name, value in zip(self.STATE_ATTRIBUTES, snapshot):
            setattr(self, name, None if value is None else list(value))

    def get_state(self) -> dict[str, Any]:
        """Filter state as a JSON-serialisable dict (floats and bools) for FMU get/set/serialize state."""
        initialized = self._x2d is not None and self._xbar2 is not None
        return {
            "initialized": initialized,
            "x2d": list(self._x2d) if initialized else [0.0, 0.0, 0.0, 0.0],  # type: ignore[arg-type]
            "xbar2": list(self._xbar2) if initialized else [0.0, 0.0, 0.0, 0.0],  # type: ignore[arg-type]
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state` exactly; raises ``ValueError`` on a malformed state."""
        if not isinstance(state, dict):
            raise TypeError(f"state must be a dict, got {type(state).__name__}")
        for key in ("initialized", "x2d", "xbar2"):
            if key not in state:
                raise ValueError(f"state lacks the entry {key!r}")
        initialized = state["initialized"]
        if initialized not in (True, False):
            raise ValueError(f"state['initialized'] must be a bool, got {initialized!r}")
        x2d = _vector4("state['x2d']", state["x2d"])
        xbar2 = _vector4("state['xbar2']", state["xbar2"])
        if initialized:
            self._x2d = list(x2d)
            self._xbar2 = list(xbar2)
        else:
            self.reset()


def reference_to_joint_space(
    params: PlatformParameters, pose_ref: Sequence[float], dpose_ref: Sequence[float]
) -> tuple[Vector4, Vector4]:
    """Joint reference (q_ref [m, m, m, rad], dq_ref [m/s, rad/s]) from (pz, alpha, beta, gamma) and rates."""
    pz, alpha, beta, gamma = _vector4("pose_ref", pose_ref)
    dpz, dalpha, dbeta, dgamma = _vector4("dpose_ref", dpose_ref)
    l1, l2, l3 = inverse_kinematics(params.a, params.l0, pz, alpha, beta)
    dl1, dl2, dl3 = inverse_rates(params.a, alpha, beta, dpz, dalpha, dbeta)
    return (l1, l2, l3, gamma), (dl1, dl2, dl3, dgamma)
