"""The two-loop discrete PID of seed 003 for the reaction-wheel pendulum (eqs. (30)-(36)): the law.

Seed 003 regulates the pendulum angle with ``C_1`` and the wheel speed with
``C_2``, two PIDs "independent and in parallel" sampled at ``T_s = 0.01 s``.
Implemented here, with the seed's typos corrected (``docs/pid.md``)::

    trapezoid (31)-(32):   Ti_i[k] = Ti_i[k-1] + Ki_i T_s / 2 (e_i[k] + e_i[k-1]) + aw[k]
    difference (33):       y_d[k]  = (u_d[k] - u_d[k-1]) / T_s
    filter (34):           y_f[k]  = (1 - l) y_f[k-1] + l y_d[k],    l = T_s / (T_f + T_s)
    loop (32):             C_i[k]  = Kp_i e_i[k] + Kd_i y_f,i[k] + Ti_i[k]
    output:                V[k]    = sat(C_1[k] + C_2[k])
    anti-windup (35)-(36): aw[k]   = k_b T_s (C_s[k-1] + C_s[k-2]),  C_s = sat(V) - V

Readings (the only stable one, see ``docs/references.md``, corrections of seed 003): both
loops drive the one motor voltage, ``V = C_1 + C_2``; the errors are measured minus
reference with reference 0, so ``e_1 = Theta`` and ``e_2 = dTheta_r``.  The
rig measured angles only: ``e_2`` is the wheel speed estimated from the
measured wheel angle by (33)-(34), and each loop's derivative term is the
filtered backward difference (33)-(34) of its own error (the seed: "the filter
smooths the derivative of the error in the PID controllers").  ``C_s`` is read
as the part of the controller signal removed by the saturation,
``sat(V) - V`` (zero while unsaturated), the back-calculation signal of
Astrom; with ``k_b >= 0`` it unwinds the integrators.  By (31) ``Ti_i = 0``
when ``Ki_i = 0``, so (36) acts only on loops with integral action.

The sampled linear closed loop that certifies a design is in :mod:`synth.synthesis.pid`;
the seed's pulse and offset experiments in :mod:`synth.analysis.reaction_wheel`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from synth.errors import ArgumentError

#: Sampling period of seed 003 [s].
SEED_PERIOD = 0.01
#: Derivative filter time constant T_f of seed 003, below eq. (34) [s].
SEED_FILTER_TIME = 0.05
#: Settling band of :func:`pulse_test` / :func:`offset_test` [rad]: the seed's own

#: Table 3 of seed 003: gains as designed.
TABLE3_PENDULUM = (967.0, 6861.0, 33.89)
TABLE3_WHEEL = (1.321, 6.01, -1.52)
#: Table 4 of seed 003: gains as implemented on the rig.
TABLE4_PENDULUM = (1576.0, 5638.0, 41.58)
TABLE4_WHEEL = (0.5, 0.0, 0.0)


def _finite(value: Any, argument: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a number but found {value!r}", argument=argument) from None
    if isinstance(value, bool) or not math.isfinite(v):
        raise ArgumentError(f"expected a finite number but found {value!r}", argument=argument)
    return v


@dataclass(frozen=True)
class PIDGains:
    """Gains of one loop of eq. (32): ``C = Kp e + Kd de/dt + Ki int e``.

    Parameters
    ----------
    Kp, Ki, Kd : float
        Proportional [V / unit], integral [V / (unit s)] and derivative
        [V s / unit] gains, finite; the unit is rad for the pendulum loop and
        rad / s for the wheel-speed loop.

    Raises
    ------
    ArgumentError
        If a gain is not a finite number (argument ``"Kp"`` etc.).
    """

    Kp: float
    Ki: float
    Kd: float

    def __post_init__(self) -> None:
        for name in ("Kp", "Ki", "Kd"):
            object.__setattr__(self, name, _finite(getattr(self, name), name))

    def as_tuple(self) -> tuple[float, float, float]:
        """``(Kp, Ki, Kd)``."""
        return (self.Kp, self.Ki, self.Kd)



@dataclass(frozen=True)
class ReactionWheelPID:
    """The two-loop discrete PID of seed 003, eqs. (30)-(36).

    Parameters
    ----------
    pendulum : PIDGains
        ``C_1``, acting on the pendulum angle error ``e_1 = Theta`` (state 0).
    wheel : PIDGains
        ``C_2``, acting on the wheel speed error ``e_2 = dTheta_r``, estimated
        from the measured wheel angle (state 2) by (33)-(34).
    period : float
        Sampling period ``T_s`` [s], > 0 (seed: 0.01).
    filter_time : float
        ``T_f`` of the derivative filter (34) [s], >= 0 (seed: 0.05); 0 is the
        unfiltered backward difference.
    antiwindup : float
        ``k_b`` of (35)-(36) [1 / s], >= 0 (seed: not stated; 0 disables it).
    saturation : float or None
        Voltage limit ``|V| <= saturation`` [V] applied by the controller
        (needed for ``C_s`` of (35)); ``None``: none (seed: not stated).

    Raises
    ------
    ArgumentError
        Naming ``period``, ``filter_time``, ``antiwindup``, ``saturation``, ``pendulum``
        or ``wheel``.
    """

    pendulum: PIDGains
    wheel: PIDGains
    period: float = SEED_PERIOD
    filter_time: float = SEED_FILTER_TIME
    antiwindup: float = 0.0
    saturation: float | None = None

    def __post_init__(self) -> None:
        for name in ("pendulum", "wheel"):
            g = getattr(self, name)
            if not isinstance(g, PIDGains):
                raise ArgumentError(f"expected PIDGains but found {g!r}", argument=name)
        period = _finite(self.period, "period")
        if period <= 0:
            raise ArgumentError(f"expected a sampling period > 0 s but found {self.period!r}", argument="period")
        tf = _finite(self.filter_time, "filter_time")
        if tf < 0:
            raise ArgumentError(f"expected a filter time >= 0 s but found {self.filter_time!r}",
                            argument="filter_time")
        kb = _finite(self.antiwindup, "antiwindup")
        if kb < 0:
            raise ArgumentError(f"expected an anti-windup gain k_b >= 0 but found {self.antiwindup!r}",
                            argument="antiwindup")
        sat = self.saturation
        if sat is not None:
            sat = _finite(sat, "saturation")
            if sat <= 0:
                raise ArgumentError(f"expected a saturation > 0 V but found {self.saturation!r}",
                                argument="saturation")
        object.__setattr__(self, "period", period)
        object.__setattr__(self, "filter_time", tf)
        object.__setattr__(self, "antiwindup", kb)
        object.__setattr__(self, "saturation", sat)

    @property
    def filter_weight(self) -> float:
        """``l = T_s / (T_f + T_s)`` of the corrected eq. (34)."""
        return self.period / (self.filter_time + self.period)

    @classmethod
    def from_tables(cls, pendulum: Sequence[float], wheel: Sequence[float], **kw: Any) -> ReactionWheelPID:
        """Build from ``(Kp, Ki, Kd)`` triples, e.g. :data:`TABLE4_PENDULUM`, :data:`TABLE4_WHEEL`."""
        return cls(PIDGains(*pendulum), PIDGains(*wheel), **kw)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, period: float) -> ReactionWheelPID:
        """Build from ``{"pendulum": {"Kp", "Ki", "Kd"}, "wheel": {...}, "filter_time",
        "antiwindup", "saturation"}`` (the last three optional, defaults as the constructor's):
        the form of :meth:`as_dict` and of the artifact's ``controller`` entry.

        Raises
        ------
        ArgumentError
            Naming the entry (``pendulum.Kd``, ``wheel``, ``filter_time``).
        """
        loops = {}
        for name in ("pendulum", "wheel"):
            g = d.get(name)
            if not isinstance(g, Mapping):
                raise ArgumentError(f"expected a mapping with Kp, Ki, Kd but found {g!r:.40}", argument=name)
            missing = [k for k in ("Kp", "Ki", "Kd") if k not in g]
            if missing:
                raise ArgumentError("missing gain", argument=f"{name}.{missing[0]}")
            loops[name] = PIDGains(*(_finite(g[k], f"{name}.{k}") for k in ("Kp", "Ki", "Kd")))
        opt = {k: d[k] for k in ("filter_time", "antiwindup", "saturation") if d.get(k) is not None}
        return cls(loops["pendulum"], loops["wheel"], period=period, **opt)

    #: The artifact's ``controller.type`` of this law.
    TAG: ClassVar[str] = "pid"
    #: The JSON Schema of :meth:`to_json`'s entry (the artifact schema adds ``type``).
    JSON_SCHEMA: ClassVar[dict[str, Any]] = {
        "title": "the two-loop discrete PID of seed 003",
        "type": "object",
        "required": ["pendulum", "wheel", "period", "filter_time", "antiwindup", "saturation"],
        "properties": {
            **{loop: {"description": f"the {what} loop's PID gains", "type": "object", "required": ["Kp", "Ki", "Kd"],
                      "properties": {"Kp": {"description": "proportional gain", "type": "number"},
                                     "Ki": {"description": "integral gain", "type": "number"},
                                     "Kd": {"description": "derivative gain", "type": "number"}}}
               for loop, what in (("pendulum", "pendulum-angle"), ("wheel", "wheel-speed"))},
            "period": {"description": "sample time [s]", "type": "number", "exclusiveMinimum": 0},
            "filter_time": {"description": "the velocity filter's time constant [s] (0: exact velocities)",
                            "type": "number", "minimum": 0},
            "antiwindup": {"description": "anti-windup gain", "type": "number", "minimum": 0},
            "saturation": {"description": "the input limit [V] (null: none)", "type": ["number", "null"],
                           "exclusiveMinimum": 0},
        },
    }

    def to_json(self) -> dict[str, Any]:
        """The ``controller`` entry: ``{"type": "pid"}`` and :meth:`as_dict`."""
        return {"type": self.TAG, **self.as_dict()}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any], *, period: float) -> ReactionWheelPID:
        """Read :meth:`to_json`'s entry (:meth:`from_dict`; ``period`` is the design's)."""
        return cls.from_dict(entry, period=period)

    def as_dict(self) -> dict[str, Any]:
        """The gains and settings as plain numbers (:meth:`from_dict` reads them back)."""
        return {"pendulum": dict(zip(("Kp", "Ki", "Kd"), self.pendulum.as_tuple())),
                "wheel": dict(zip(("Kp", "Ki", "Kd"), self.wheel.as_tuple())),
                "period": self.period, "filter_time": self.filter_time, "antiwindup": self.antiwindup,
                "saturation": self.saturation}

    def with_saturation(self, saturation: float | None) -> ReactionWheelPID:
        """The same gains with another voltage limit."""
        return dataclasses.replace(self, saturation=saturation)

    def controller(self) -> ReactionWheelPIDController:
        """A fresh stateful sampled controller (``reset(dx0)``, ``step(dx) -> V``)."""
        return ReactionWheelPIDController(self)

    __call__ = controller


# ---------------------------------------------------------------------------------------------
# difference equations
# ---------------------------------------------------------------------------------------------
class FilteredDifference:
    """Backward difference (33) followed by the first-order filter (34), corrected.

    ``y_d[k] = (u[k] - u[k-1]) / T_s``, ``y_f[k] = (1 - l) y_f[k-1] + l y_d[k]``,
    ``l = T_s / (T_f + T_s)``.  The printed (34) lacks the parentheses around
    ``1 - l``.

    Parameters
    ----------
    period : float
        ``T_s`` [s].
    filter_time : float
        ``T_f`` [s]; 0 gives ``y_f = y_d``.
    """

    def __init__(self, period: float, filter_time: float) -> None:
        self.period = float(period)
        self.weight = self.period / (float(filter_time) + self.period)
        self.previous = 0.0
        self.value = 0.0

    def reset(self, u0: float) -> None:
        """Start at rest: ``u[-1] = u0`` (no derivative kick on the first sample), ``y_f[-1] = 0``."""
        self.previous = float(u0)
        self.value = 0.0

    def step(self, u: float) -> float:
        """Advance one sample with the new input ``u[k]``; return ``y_f[k]``."""
        y_d = (float(u) - self.previous) / self.period
        self.value = (1.0 - self.weight) * self.value + self.weight * y_d
        self.previous = float(u)
        return self.value


class PIDLoop:
    """One loop ``C_i`` of eqs. (31)-(32) and (36).

    ``Ti[k] = Ti[k-1] + Ki T_s / 2 (e[k] + e[k-1]) + aw[k]`` (trapezoid, (31)
    and (36)), ``C[k] = Kp e[k] + Kd y_f[k] + Ti[k]`` with ``y_f`` the filtered
    backward difference of ``e`` (:class:`FilteredDifference`).

    Parameters
    ----------
    gains : PIDGains
    period, filter_time : float
        ``T_s`` and ``T_f`` [s].
    """

    def __init__(self, gains: PIDGains, period: float, filter_time: float) -> None:
        self.gains = gains
        self.period = float(period)
        self.derivative = FilteredDifference(period, filter_time)
        self.previous_error = 0.0
        self.integral = 0.0

    @property
    def has_integral(self) -> bool:
        """``Ki != 0``: by (31) ``Ti = 0`` otherwise, and (36) does not apply."""
        return self.gains.Ki != 0.0

    def reset(self, e0: float) -> None:
        """``e[-1] = e0``, ``Ti[-1] = 0``, derivative filter at rest."""
        self.previous_error = float(e0)
        self.integral = 0.0
        self.derivative.reset(e0)

    def step(self, e: float, windup_correction: float = 0.0) -> float:
        """Advance one sample with the error ``e[k]``; return ``C[k]``.

        Parameters
        ----------
        e : float
            ``e[k]``.
        windup_correction : float
            ``k_b T_s (C_s[k-1] + C_s[k-2])`` of (35), added to ``Ti`` by (36)
            when the loop has integral action.
        """
        e = float(e)
        g = self.gains
        if self.has_integral:
            self.integral += g.Ki * self.period / 2.0 * (e + self.previous_error) + windup_correction
        d = self.derivative.step(e)
        self.previous_error = e
        return g.Kp * e + g.Kd * d + self.integral


class ReactionWheelPIDController:
    """The stateful sampled controller of :class:`ReactionWheelPID` (simulator protocol).

    :meth:`reset` once with the initial measured deviation, then :meth:`step`
    exactly once per sample with the measured deviation
    ``dx = [Theta, dTheta, Theta_r, dTheta_r] - x_eq``; only the angles
    (entries 0 and 2) are used, as on the rig.  Returns ``[V]`` (volts,
    saturated when the design has a limit).

    Attributes
    ----------
    pendulum, wheel : PIDLoop
        ``C_1`` and ``C_2``.
    wheel_speed : FilteredDifference
        The estimator (33)-(34) of ``e_2 = dTheta_r``.
    last_unsaturated : float
        ``C_1 + C_2`` of the last sample, before saturation.
    """

    def __init__(self, design: ReactionWheelPID) -> None:
        self.design = design
        self.pendulum = PIDLoop(design.pendulum, design.period, design.filter_time)
        self.wheel = PIDLoop(design.wheel, design.period, design.filter_time)
        self.wheel_speed = FilteredDifference(design.period, design.filter_time)
        self._cs = [0.0, 0.0]          # C_s[k-1], C_s[k-2]
        self.last_unsaturated = 0.0
        self.reset(np.zeros(4))

    def reset(self, dx0: np.ndarray) -> None:
        """Start from the measured deviation ``dx0``: memories ``e[-1]`` equal to the first
        measurement (no derivative kick), integrators and filters at zero."""
        dx0 = np.asarray(dx0, float).ravel()
        self.pendulum.reset(dx0[0])
        self.wheel_speed.reset(dx0[2])
        self.wheel.reset(0.0)
        self._cs = [0.0, 0.0]
        self.last_unsaturated = 0.0

    def step(self, dx: np.ndarray) -> np.ndarray:
        """One sample: errors, (32) for both loops, ``V = C_1 + C_2``, saturation, (35)."""
        dx = np.asarray(dx, float).ravel()
        d = self.design
        aw = d.antiwindup * d.period * (self._cs[0] + self._cs[1])
        e1 = dx[0]
        e2 = self.wheel_speed.step(dx[2])
        v = self.pendulum.step(e1, aw) + self.wheel.step(e2, aw)
        self.last_unsaturated = v
        vs = v if d.saturation is None else min(max(v, -d.saturation), d.saturation)
        self._cs = [vs - v, self._cs[0]]
        return np.array([vs])

