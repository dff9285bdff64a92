"""Observer DSC (control_law = 1): DSC on the unfiltered surface plus a nonlinear disturbance observer.

    e1 = q - q_d,  xbar2 = dq_d - k1 e1,  tau dx2d + x2d = xbar2 (x2d(0) = xbar2(0)),  dx2d = (xbar2 - x2d)/tau
    s  = dq - xbar2 = e2 + (x2d - xbar2)        (the DSC surface e2 corrected by the known filter error)
    d_hat = sat(z - L M_hat dq)                 (load estimate, bounded by F_max / tau_max)
    u  = h_hat + D_hat + M_hat [dx2d - (k2 + rho^2/(2 eps)) s] + d_hat,  then saturated
    dz/dt = L (u_applied - h_hat - D_hat - d_hat)

The filter keeps only one job, supplying dx2d, the derivative of the virtual control that DSC never
differentiates analytically; the surface uses xbar2 itself, so e1 obeys de1/dt = -k1 e1 + s exactly and
the filter lag (tau d xbar2/dt, the 5 mrad of yaw error) drops out of the position error. The observer is
Chen et al. (IEEE TIE 2000): with d = M_hat ddq + h_hat + D_hat - u the lumped load (the driver's weight
and inertia, model errors, F_dist), d/dt d_hat = L (d - d_hat) without measuring ddq. It is fed the command
after saturation (no wind-up) and its estimate is clipped, with z back-calculated (bounded state).
See docs/model.md section 9. Plain Python (no numpy, no float sum()): the C port mirrors it operation by
operation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

from fmu_support.checks import require_finite_number
from plant_fmu.parameters import PlatformParameters

from .dsc import NOMINAL_REDUCED, ControlOutput, DSCController, DSCGains, Vector4, _vector4
from .fuzzy import FuzzyChannel, is_finite_number

LAW_PAPER = 0
"""``control_law`` value: the paper's DSC, with the fuzzy feed-forward when ``use_fuzzy`` is true."""

LAW_OBSERVER = 1
"""``control_law`` value: observer DSC (this module); needs ``use_fuzzy`` false."""

CONTROL_LAWS = (LAW_PAPER, LAW_OBSERVER)

_OBSERVER_UNITS = {"observer_bandwidth_l": "1/s", "observer_bandwidth_gamma": "1/s"}


@dataclass(frozen=True)
class ObserverGains:
    """Bandwidths L of the disturbance observer: legs [1/s] and yaw [1/s]."""

    observer_bandwidth_l: float = 40.0
    observer_bandwidth_gamma: float = 40.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            require_finite_number(f.name, value)
            if value <= 0.0:
                raise ValueError(f"{f.name} must be > 0 {_OBSERVER_UNITS[f.name]}, got {value!r}")

    def bandwidths(self) -> Vector4:
        """L per channel (legs 1..3, yaw) [1/s]."""
        b = float(self.observer_bandwidth_l)
        return (b, b, b, float(self.observer_bandwidth_gamma))


@dataclass(frozen=True)
class ObserverOutput(ControlOutput):
    """ControlOutput plus the surface s [m/s, rad/s] and the load estimate d_hat [N, N, N, N.m]."""

    s: Vector4 = (0.0, 0.0, 0.0, 0.0)  # dq - xbar2 [m/s, m/s, m/s, rad/s]
    d_hat: Vector4 = (0.0, 0.0, 0.0, 0.0)  # load estimate after clipping [N, N, N, N.m]


def improved_parameters() -> dict[str, Any]:
    """FMU parameter values that select the observer DSC with its tuned gains (for SSP sets, benches)."""
    gains = ObserverGains()
    return {
        "control_law": LAW_OBSERVER,
        "use_fuzzy": False,
        "observer_bandwidth_l": gains.observer_bandwidth_l,
        "observer_bandwidth_gamma": gains.observer_bandwidth_gamma,
    }


def _clip(value: float, limit: float) -> float:
    """value clipped to [-limit, limit] (ternaries, as the C port writes it)."""
    return limit if value > limit else (-limit if value < -limit else value)


def _mat_vec(m: Sequence[Sequence[float]], v: Sequence[float]) -> list[float]:
    """4x4 matrix times 4-vector, each row summed left to right (no float sum())."""
    out = []
    for i in range(4):
        row = m[i]
        out.append(row[0] * v[0] + row[1] * v[1] + row[2] * v[2] + row[3] * v[3])
    return out


class ObserverDSCController(DSCController):
    """DSC law with the compensated surface s = dq - xbar2 and a disturbance observer (control_law = 1).

    State: the DSC filter (x2d, xbar2) plus the observer's z and its pending update (z_base, z_rate) from
    the last evaluation; :meth:`advance` commits them, so the law stays a pure function of the inputs.
    """

    def __init__(
        self,
        params: PlatformParameters,
        gains: DSCGains | None = None,
        observer: ObserverGains | None = None,
        channels: Sequence[FuzzyChannel] | None = None,
        use_fuzzy: bool = False,
        nominal_model: int = NOMINAL_REDUCED,
        F_max: float = 2000.0,
        tau_max: float = 300.0,
    ) -> None:
        if use_fuzzy is not False:
            raise ValueError(
                f"control_law = {LAW_OBSERVER} (observer DSC) needs use_fuzzy = false, got use_fuzzy = "
                f"{use_fuzzy!r}: the fuzzy feed-forward and the observer would both carry the load"
            )
        super().__init__(params, gains, channels, False, nominal_model, F_max, tau_max)
        self.observer = ObserverGains() if observer is None else observer
        if not isinstance(self.observer, ObserverGains):
            raise TypeError(f"observer must be an ObserverGains, got {type(self.observer).__name__}")
        self._bandwidth = self.observer.bandwidths()
        self._limits = (self.F_max, self.F_max, self.F_max, self.tau_max)
        self._z: list[float] | None = None
        self._z_base: list[float] | None = None
        self._z_rate: list[float] | None = None

    STATE_ATTRIBUTES = (*DSCController.STATE_ATTRIBUTES, "_z", "_z_base", "_z_rate")

    def reset(self) -> None:
        """Forget filter and observer; the next evaluate starts x2d = xbar2 and d_hat = 0."""
        super().reset()
        self._z = None
        self._z_base = None
        self._z_rate = None

    def evaluate(
        self, q_ref: Sequence[float], dq_ref: Sequence[float], q: Sequence[float], dq: Sequence[float]
    ) -> ObserverOutput:
        """Observer DSC from the joint reference and measurement [m, rad, m/s, rad/s]; see the module doc.

        Changes no committed state except on the first call after reset (x2d = xbar2, z = L M_hat dq).
        """
        q, dq, e1, xbar2, x2d, dx2d, e2 = self._surfaces(q_ref, dq_ref, q, dq)
        k2_eff = self.gains.k2_effective
        bandwidth = self._bandwidth
        limits = self._limits
        s = tuple(dq[i] - xbar2[i] for i in range(4))
        m_hat, h_hat, d_nominal = self._nominal(q, dq)
        momentum = _mat_vec(m_hat, dq)
        p = [bandwidth[i] * momentum[i] for i in range(4)]
        if self._z is None:
            self._z = list(p)  # d_hat(0) = 0
        z = self._z
        z_base = list(z)
        d_hat = [0.0, 0.0, 0.0, 0.0]
        for i in range(4):
            raw = z[i] - p[i]
            d_hat[i] = _clip(raw, limits[i])
            if d_hat[i] != raw:  # back-calculation: the state follows the clipped estimate
                z_base[i] = d_hat[i] + p[i]
        bracket = [dx2d[i] - k2_eff * s[i] for i in range(4)]
        m_term = _mat_vec(m_hat, bracket)
        u_raw = tuple(h_hat[i] + d_nominal[i] + m_term[i] + d_hat[i] for i in range(4))
        u = tuple(_clip(u_raw[i], limits[i]) for i in range(4))
        saturated = tuple(u[i] != u_raw[i] for i in range(4))
        # observer input: the command the actuators receive (after saturation), so nothing winds up
        self._z_base = z_base
        self._z_rate = [bandwidth[i] * (u[i] - h_hat[i] - d_nominal[i] - d_hat[i]) for i in range(4)]
        return ObserverOutput(
            u_unsaturated=u_raw,
            u=u,
            e1=e1,
            e2=e2,
            F_ff=(0.0, 0.0, 0.0, 0.0),
            xbar2=xbar2,
            x2d=x2d,
            dx2d=dx2d,
            saturated=saturated,  # type: ignore[arg-type]
            s=s,
            d_hat=tuple(d_hat),  # type: ignore[arg-type]
        )

    def advance(self, dt: float) -> None:
        """Advance filter and observer one communication step dt [s] (explicit Euler on both).

        Refuses dt >= 2 tau (filter) and dt >= 2/L (observer), where explicit Euler is unstable.
        """
        if is_finite_number(dt) and dt > 0.0:
            for name, value in zip(_OBSERVER_UNITS, (self._bandwidth[0], self._bandwidth[3])):
                if dt * value >= 2.0:
                    raise ValueError(
                        f"communication step dt = {dt!r} s is too long for the disturbance observer "
                        f"(explicit Euler with {name} = {value!r} 1/s is stable only for "
                        f"dt < 2/{name} = {2.0 / value!r} s)"
                    )
        if self._x2d is not None and (self._z_base is None or self._z_rate is None):
            raise ValueError("advance called before any evaluate: the observer state z is not initialized")
        super().advance(dt)
        z_base = self._z_base
        z_rate = self._z_rate
        self._z = [z_base[i] + dt * z_rate[i] for i in range(4)]  # type: ignore[index]

    def get_state(self) -> dict[str, Any]:
        """Filter and observer state as a JSON-serialisable dict (floats and bools), restored bit-exactly."""
        state = super().get_state()
        observed = state["initialized"] and self._z is not None
        zero = [0.0, 0.0, 0.0, 0.0]
        state["observer"] = observed
        state["z"] = list(self._z) if observed else zero  # type: ignore[arg-type]
        state["z_base"] = list(self._z_base) if observed and self._z_base is not None else list(zero)
        state["z_rate"] = list(self._z_rate) if observed and self._z_rate is not None else list(zero)
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state` exactly; raises ``ValueError`` on a malformed state."""
        if not isinstance(state, dict):
            raise TypeError(f"state must be a dict, got {type(state).__name__}")
        for key in ("observer", "z", "z_base", "z_rate"):
            if key not in state:
                raise ValueError(f"state lacks the entry {key!r}")
        observed = state["observer"]
        if not isinstance(observed, bool):
            raise ValueError(f"state['observer'] must be a bool, got {observed!r}")
        z = _vector4("state['z']", state["z"])
        z_base = _vector4("state['z_base']", state["z_base"])
        z_rate = _vector4("state['z_rate']", state["z_rate"])
        super().set_state(state)
        if observed and self._x2d is not None:
            self._z = list(z)
            self._z_base = list(z_base)
            self._z_rate = list(z_rate)
        else:
            self._z = None
            self._z_base = None
            self._z_rate = None


def make_controller(
    params: PlatformParameters,
    gains: DSCGains | None = None,
    channels: Sequence[FuzzyChannel] | None = None,
    use_fuzzy: bool = True,
    *,
    control_law: int = LAW_PAPER,
    observer: ObserverGains | None = None,
    **limits: Any,
) -> DSCController:
    """The controller core for ``control_law``: 0 the paper's (Fuzzy-)DSC, 1 observer DSC; ``limits``
    (``nominal_model``, ``F_max``, ``tau_max``) go to the law as keywords, with the law's defaults.

    Refuses a contradictory combination (control_law = 1 with use_fuzzy true) naming both values.
    """
    if isinstance(control_law, bool) or not isinstance(control_law, int) or control_law not in CONTROL_LAWS:
        raise ValueError(
            f"control_law must be 0 (paper DSC / Fuzzy-DSC) or 1 (observer DSC), got {control_law!r}"
        )
    if control_law == LAW_PAPER:
        return DSCController(params, gains, channels, use_fuzzy, **limits)
    return ObserverDSCController(params, gains, observer, channels, use_fuzzy, **limits)
