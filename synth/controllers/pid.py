"""Discrete two-loop PID for the reaction-wheel pendulum (seed 003, eqs. (30)-(36)).

Seed 003 regulates the pendulum angle with ``C_1`` and the wheel speed with
``C_2``, two PIDs "independent and in parallel" sampled at ``T_s = 0.01 s``.
Implemented here, with the seed's typos corrected (``docs/pid.md``)::

    trapezoid (31)-(32):   Ti_i[k] = Ti_i[k-1] + Ki_i T_s / 2 (e_i[k] + e_i[k-1]) + aw[k]
    difference (33):       y_d[k]  = (u_d[k] - u_d[k-1]) / T_s
    filter (34):           y_f[k]  = (1 - l) y_f[k-1] + l y_d[k],    l = T_s / (T_f + T_s)
    loop (32):             C_i[k]  = Kp_i e_i[k] + Kd_i y_f,i[k] + Ti_i[k]
    output:                V[k]    = sat(C_1[k] + C_2[k])
    anti-windup (35)-(36): aw[k]   = k_b T_s (C_s[k-1] + C_s[k-2]),  C_s = sat(V) - V

Readings (the only stable one, ``/work/shared/REFERENCE.md``): both loops drive
the one motor voltage, ``V = C_1 + C_2``; the errors are measured minus
reference with reference 0, so ``e_1 = Theta`` and ``e_2 = dTheta_r``.  The
rig measured angles only: ``e_2`` is the wheel speed estimated from the
measured wheel angle by (33)-(34), and each loop's derivative term is the
filtered backward difference (33)-(34) of its own error (the seed: "the filter
smooths the derivative of the error in the PID controllers").  ``C_s`` is read
as the part of the controller signal removed by the saturation,
``sat(V) - V`` (zero while unsaturated), the back-calculation signal of
Astrom; with ``k_b >= 0`` it unwinds the integrators.  By (31) ``Ti_i = 0``
when ``Ki_i = 0``, so (36) acts only on loops with integral action.

The module also carries the seed's two tests (a 10 V, 0.1 s voltage pulse at
rest, a start 0.086 rad away) and the comparison with pole placement.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from synth.errors import SpecError
from synth.linear import LinearModel

#: Sampling period of seed 003 [s].
SEED_PERIOD = 0.01
#: Derivative filter time constant T_f of seed 003, below eq. (34) [s].
SEED_FILTER_TIME = 0.05
#: Settling band of :func:`pulse_test` / :func:`offset_test` [rad]: the seed's own
#: "maximum error of 0.0003 rad from 2.2 s" (section 5.1).
SETTLING_BAND = 3e-4

#: Table 3 of seed 003: gains as designed.
TABLE3_PENDULUM = (967.0, 6861.0, 33.89)
TABLE3_WHEEL = (1.321, 6.01, -1.52)
#: Table 3's pole-placement gains ``u = -K x`` (eq. (37)).
TABLE3_PLACEMENT_K = (-387.18, -80.93, 0.0, -1.513)
#: Table 4 of seed 003: gains as implemented on the rig.
TABLE4_PENDULUM = (1576.0, 5638.0, 41.58)
TABLE4_WHEEL = (0.5, 0.0, 0.0)
#: Table 4's pole-placement gains (implemented; not used for the comparison, the
#: seed gives no design for them).
TABLE4_PLACEMENT_K = (-2484.3, -262.1, 0.0, -0.1)
#: Dominant pair of seed 003 section 4 plus the two poles of ``plants/rwp-place.toml``.
PLACEMENT_POLES = (-6.72 + 12.9j, -6.72 - 12.9j, -10.0, -1.0)


def _finite(value: Any, key: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpecError(f"expected a number but found {value!r}", key=key) from None
    if isinstance(value, bool) or not math.isfinite(v):
        raise SpecError(f"expected a finite number but found {value!r}", key=key)
    return v


# ---------------------------------------------------------------------------------------------
# gains and design
# ---------------------------------------------------------------------------------------------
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
    SpecError
        If a gain is not a finite number (key ``"design.Kp"`` etc.).
    """

    Kp: float
    Ki: float
    Kd: float

    def __post_init__(self) -> None:
        for name in ("Kp", "Ki", "Kd"):
            object.__setattr__(self, name, _finite(getattr(self, name), f"design.{name}"))

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, key: str) -> PIDGains:
        """Read ``{Kp, Ki, Kd}`` from a spec table such as ``[design.pendulum]``.

        Parameters
        ----------
        table : mapping
            The TOML table.
        key : str
            Its dotted name, for error messages (``"design.pendulum"``).

        Raises
        ------
        SpecError
            On a missing, unknown or non-finite entry, naming ``key.Kp`` etc.
        """
        if not isinstance(table, Mapping):
            raise SpecError(f"expected a table with Kp, Ki, Kd but found {table!r}", key=key)
        unknown = sorted(set(table) - {"Kp", "Ki", "Kd"})
        if unknown:
            raise SpecError(f"unknown entries {unknown}; expected Kp, Ki, Kd", key=key)
        values = {}
        for name in ("Kp", "Ki", "Kd"):
            if name not in table:
                raise SpecError("missing gain", key=f"{key}.{name}")
            values[name] = _finite(table[name], f"{key}.{name}")
        return cls(**values)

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
    SpecError
        ``"sampling.period"``, ``"design.filter_time"``, ``"design.antiwindup"``,
        ``"design.saturation"``, ``"design.pendulum"``, ``"design.wheel"``.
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
                raise SpecError(f"expected PIDGains but found {g!r}", key=f"design.{name}")
        period = _finite(self.period, "sampling.period")
        if period <= 0:
            raise SpecError(f"expected a sampling period > 0 s but found {self.period!r}", key="sampling.period")
        tf = _finite(self.filter_time, "design.filter_time")
        if tf < 0:
            raise SpecError(f"expected a filter time >= 0 s but found {self.filter_time!r}",
                            key="design.filter_time")
        kb = _finite(self.antiwindup, "design.antiwindup")
        if kb < 0:
            raise SpecError(f"expected an anti-windup gain k_b >= 0 but found {self.antiwindup!r}",
                            key="design.antiwindup")
        sat = self.saturation
        if sat is not None:
            sat = _finite(sat, "design.saturation")
            if sat <= 0:
                raise SpecError(f"expected a saturation > 0 V but found {self.saturation!r}",
                                key="design.saturation")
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
    def from_spec(cls, design: Mapping[str, Any], *, period: float) -> ReactionWheelPID:
        """Build from a spec's ``[design]`` table (``method = "pid"``) and ``[sampling] period``.

        Keys: ``filter_time`` (default 0.05), ``antiwindup`` (0), ``saturation``
        (none), tables ``pendulum`` and ``wheel`` with ``Kp, Ki, Kd``; ``method``
        is ignored here.

        Raises
        ------
        SpecError
            Naming the offending key (``design.pendulum.Kd``, ...).
        """
        allowed = {"method", "filter_time", "antiwindup", "saturation", "pendulum", "wheel"}
        unknown = sorted(set(design) - allowed)
        if unknown:
            raise SpecError(f"unknown entries {unknown}; expected {sorted(allowed)}", key="design")
        for name in ("pendulum", "wheel"):
            if name not in design:
                raise SpecError("missing table", key=f"design.{name}")
        return cls(
            pendulum=PIDGains.from_mapping(design["pendulum"], key="design.pendulum"),
            wheel=PIDGains.from_mapping(design["wheel"], key="design.wheel"),
            period=period,
            filter_time=design.get("filter_time", SEED_FILTER_TIME),
            antiwindup=design.get("antiwindup", 0.0),
            saturation=design.get("saturation"),
        )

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


# ---------------------------------------------------------------------------------------------
# linear certificate
# ---------------------------------------------------------------------------------------------
def closed_loop_matrix(model: LinearModel, pid: ReactionWheelPID, *, angle_index: int = 0,
                       wheel_index: int = 2) -> np.ndarray:
    """The sampled linear closed loop ``xi[k+1] = M xi[k]`` (no saturation).

    The plant is discretized with zero-order hold at ``T_s``; the controller
    states are ``Theta[k-1]``, the pendulum derivative filter (when
    ``Kd_1 != 0``), the wheel angle ``Theta_r[k-1]``, the wheel-speed estimate
    ``e_2[k-1]``, the wheel derivative filter (when ``Kd_2 != 0``) and one
    integrator ``Ti_1 + Ti_2`` (when either ``Ki`` is nonzero: ``V`` depends on
    their sum only, so two integrator states would add a spurious
    uncontrollable eigenvalue at ``z = 1``).

    Parameters
    ----------
    model : LinearModel
        Continuous plant (e.g. ``ReactionWheel.linearize()``), or one already
        discretized with period ``T_s``.
    pid : ReactionWheelPID
    angle_index, wheel_index : int
        Plant states measured as ``e_1`` and differentiated into ``e_2``.

    Returns
    -------
    ndarray, shape (n + n_c, n + n_c)
        State order: plant, then the controller states above.
    """
    from synth.sampling import discretize

    Ts = pid.period
    if model.is_discrete:
        if abs(model.period - Ts) > 1e-12 * Ts:
            raise SpecError(f"expected a model sampled at T_s = {Ts:g} s but found {model.period:g} s",
                            key="sampling.period")
        d = model
    else:
        d = discretize(model, Ts)
    Ad, Bd = np.asarray(d.A, float), np.asarray(d.B, float)
    n = Ad.shape[0]
    if Bd.shape[1] != 1:
        raise SpecError(f"expected one input (the motor voltage) but found {Bd.shape[1]}", key="plant")
    l = pid.filter_weight
    g1, g2 = pid.pendulum, pid.wheel
    names = ["e1_prev"] + (["f1"] if g1.Kd else []) + ["r_prev", "e2"] + (["f2"] if g2.Kd else []) \
        + (["I"] if (g1.Ki or g2.Ki) else [])
    idx = {s: n + i for i, s in enumerate(names)}
    N = n + len(names)
    # Each new value is a row over xi[k] = [x[k]; controller states at k-1] (y = C x[k]).
    th = np.zeros(N); th[angle_index] = 1.0
    r = np.zeros(N); r[wheel_index] = 1.0

    def state(s: str) -> np.ndarray:
        v = np.zeros(N); v[idx[s]] = 1.0
        return v

    new: dict[str, np.ndarray] = {"e1_prev": th}
    d1 = (th - state("e1_prev")) / Ts
    f1 = ((1 - l) * state("f1") + l * d1) if g1.Kd else np.zeros(N)
    if g1.Kd:
        new["f1"] = f1
    new["r_prev"] = r
    e2 = (1 - l) * state("e2") + l * (r - state("r_prev")) / Ts
    new["e2"] = e2
    f2 = ((1 - l) * state("f2") + l * (e2 - state("e2")) / Ts) if g2.Kd else np.zeros(N)
    if g2.Kd:
        new["f2"] = f2
    integ = np.zeros(N)
    if "I" in idx:
        integ = state("I") + g1.Ki * Ts / 2 * (th + state("e1_prev")) + g2.Ki * Ts / 2 * (e2 + state("e2"))
        new["I"] = integ
    v = g1.Kp * th + g1.Kd * f1 + g2.Kp * e2 + g2.Kd * f2 + integ      # V[k] as a row over xi[k]
    M = np.zeros((N, N))
    M[:n, :n] = Ad
    M[:n] += Bd[:, :1] @ v[None, :]
    for s in names:
        M[idx[s]] = new[s]
    return M


def linear_closed_loop(model: LinearModel, pid: ReactionWheelPID, *, include_wheel_angle: bool = True,
                       angle_index: int = 0, wheel_index: int = 2) -> np.ndarray:
    """Eigenvalues of the sampled linear closed loop (:func:`closed_loop_matrix`), largest ``|z|`` first.

    The stability certificate (no saturation): the loop is asymptotically
    stable iff every returned ``|z| < 1``.

    Parameters
    ----------
    model : LinearModel
        Continuous plant, discretized here with ZOH at ``T_s``.
    pid : ReactionWheelPID
    include_wheel_angle : bool
        The controller sees only differences of the wheel angle (33), so a
        common shift of ``Theta_r`` and ``Theta_r[k-1]`` changes nothing: the
        closed loop always has the eigenvalue ``z = 1`` with that eigenvector
        (the wheel angle is not regulated, by design: the seed regulates the
        wheel speed).  ``False`` removes it by deflation (the eigenvalues of
        the map on the quotient by that invariant line), leaving those that
        decide whether the pendulum angle, the rates and the controller states
        decay.

    Returns
    -------
    ndarray of complex
    """
    M = closed_loop_matrix(model, pid, angle_index=angle_index, wheel_index=wheel_index)
    if not include_wheel_angle:
        n = model.n
        v = np.zeros(M.shape[0])
        v[wheel_index] = 1.0
        v[n + (2 if pid.pendulum.Kd else 1)] = 1.0          # r_prev
        v /= np.linalg.norm(v)
        if np.linalg.norm(M @ v - v) > 1e-9:
            raise AssertionError("the wheel-angle shift is not an eigenvector at z = 1")
        Q = np.linalg.svd(np.eye(M.shape[0]) - np.outer(v, v))[0][:, : M.shape[0] - 1]
        M = Q.T @ M @ Q
    z = np.linalg.eigvals(M).astype(complex)
    return z[np.argsort(-np.abs(z), kind="stable")]


# ---------------------------------------------------------------------------------------------
# the seed's tests
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TestResult:
    """Outcome of :func:`pulse_test` or :func:`offset_test` (angles in rad, relative to upright).

    Attributes
    ----------
    test : str
        ``"pulse"`` or ``"offset"``.
    peak_error : float
        Signed pendulum angle of largest magnitude in the window (the whole run
        if it fell earlier).
    first_peak : float
        The first extremum of ``Theta`` once it left the band around its start
        (the pulse test's first excursion, the seed's "excursao maxima"; for the
        offset test the undershoot or, without one, the start).
    settling_time : float or None
        Within the window of ``window`` = 5 s from the test start (the seed's
        convergence criterion ``t_c <= 5 s``): the first time after which
        ``|Theta - Theta_w|`` stays within :data:`SETTLING_BAND`, ``Theta_w``
        the angle at the end of the window (the closed-loop rest angle, shifted
        from 0 by the friction bias of eq. (12) for a controller without
        integral action); measured from the test start; ``None`` if it fell in
        the window or never settled.
    final_error : float
        ``Theta`` at the end of the window (the seed's "error" is the angle
        from upright); the last angle if it fell earlier.
    late_error : float
        ``max |Theta|`` over ``t >= late_from`` (the seed's "maximum error from
        2.2 s" / "after 5 s"); ``nan`` if the run stopped earlier.
    late_from : float
        [s].
    fell : bool
        ``|Theta|`` passed pi / 2 (or the run diverged).
    wheel_speed_end : float
        ``dTheta_r`` where the run stopped [rad / s] (the drift of the Table 4 PID).
    t_end : float
        Where the run stopped [s].
    max_voltage : float
        ``max |V|`` applied by the controller [V] (disturbance excluded).
    saturation : float or None
        Voltage limit of the run [V].
    status : str
        Simulator status.
    """

    __test__ = False  # not a pytest class

    test: str
    peak_error: float
    first_peak: float
    settling_time: float | None
    final_error: float
    late_error: float
    late_from: float
    fell: bool
    wheel_speed_end: float
    t_end: float
    max_voltage: float
    saturation: float | None
    status: str


ControllerFactory = Callable[[], Any]


def _fresh(controller_factory: ControllerFactory | Any) -> Any:
    """A new controller: call a factory (or a :class:`ReactionWheelPID`); pass a controller object
    (``reset``/``step``, ``StateFeedback``, ``SwitchedStateFeedback``) through; wrap a bare static
    map ``f`` as ``lambda: f``."""
    if isinstance(controller_factory, ReactionWheelPID):
        return controller_factory.controller()
    if any(hasattr(controller_factory, a) for a in ("reset", "K", "gains")):
        return controller_factory
    return controller_factory()


def _run(plant: Any, controller_factory: ControllerFactory | Any, x0: np.ndarray, *, t_final: float,
         period: float, saturation: float | None, disturbance: Callable[[float], np.ndarray] | None,
         test: str, late_from: float, t0: float = 0.0, window: float = 5.0) -> TestResult:
    """Simulate on ``plant.dynamics`` and measure :class:`TestResult` in ``[t0, t0 + window]``."""
    from synth.simulate import DIVERGED, FELL, simulate

    ctrl = _fresh(controller_factory)
    n = x0.size
    traj = simulate(plant.dynamics, ctrl, x0, t_final=t_final, period=period, saturation=saturation,
                    disturbance=disturbance, angle_limits={0: math.pi / 2}, n_inputs=1,
                    x_eq=np.zeros(n), u_eq=np.zeros(1))
    t, th = traj.t, traj.x[:, 0]
    fell = traj.status in (FELL, DIVERGED)
    t_win = t0 + window
    in_win = (t >= t0) & (t <= t_win + 1e-9)
    held = traj.t_end >= t_win - 1e-9          # still up at the end of the window
    w_t, w_th = t[in_win], th[in_win]
    peak = float(w_th[np.argmax(np.abs(w_th))]) if held else float(th[np.argmax(np.abs(th))])
    first = _first_extremum(w_th if held else th)
    settle = None
    if held:
        off = np.abs(w_th - w_th[-1]) > SETTLING_BAND
        if not off.any():
            settle = 0.0
        else:
            last = int(np.nonzero(off)[0][-1])
            if last + 1 < w_t.size:
                settle = float(w_t[last + 1]) - t0
    late = w_th[w_t >= late_from]
    late_err = float(np.max(np.abs(late))) if (late.size and held) else float("nan")
    final = float(w_th[-1]) if held else float(th[-1])
    return TestResult(test=test, peak_error=peak, first_peak=first, settling_time=settle, final_error=final,
                      late_error=late_err, late_from=late_from, fell=fell,
                      wheel_speed_end=float(traj.x[-1, 3]), t_end=float(traj.t_end),
                      max_voltage=float(np.max(np.abs(traj.u))), saturation=saturation, status=traj.status)


def _first_extremum(th: np.ndarray) -> float:
    """The first local extremum of ``th`` once it has left :data:`SETTLING_BAND` around ``th[0]``."""
    dev = th - th[0]
    out = np.nonzero(np.abs(dev) > SETTLING_BAND)[0]
    if out.size == 0:
        return float(th[np.argmax(np.abs(dev))])
    i = int(out[0])
    direction = np.sign(dev[i])
    while i + 1 < th.size and direction * (th[i + 1] - th[i]) >= 0:
        i += 1
    return float(th[i])


def pulse(amplitude: float = 10.0, duration: float = 0.1, start: float = 0.0) -> Callable[[float], np.ndarray]:
    """The seed's disturbance: ``amplitude`` volts on the motor for ``start <= t < start + duration``."""
    def d(t: float) -> np.ndarray:
        return np.array([amplitude if start <= t < start + duration else 0.0])
    return d


def pulse_test(plant: Any, controller_factory: ControllerFactory | Any, *, amplitude: float = 10.0,
               duration: float = 0.1, start: float = 0.0, t_final: float = 10.0,
               period: float = SEED_PERIOD, saturation: float | None = 12.0,
               late_from: float = 2.2, x0: np.ndarray | None = None) -> TestResult:
    """Disturbance rejection (seed 003 section 5.1): a voltage pulse at rest upright.

    The plant starts at the design point ``x = 0`` (the reference of both
    loops), the controller running; ``amplitude`` volts are added to the motor
    input (after the saturation) from ``start`` for ``duration`` seconds.

    Parameters
    ----------
    plant : Plant
        With ``dynamics(x, u)``, e.g. ``ReactionWheel.from_params("table2")``.
    controller_factory : callable or controller
        A zero-argument factory of a fresh controller (``ReactionWheelPID``
        itself, ``design.controller``), or a static controller such as
        :class:`synth.controller.StateFeedback` (used as is).
    saturation : float or None
        Voltage limit of the simulation [V] (the seed states none; 12 V default).
    late_from : float
        Start of the window of :attr:`TestResult.late_error` (seed: 2.2 s for
        the PID, 1.8 s for placement).
    """
    x0 = np.zeros(4) if x0 is None else np.asarray(x0, float)
    return _run(plant, controller_factory, x0, t_final=t_final, period=period, saturation=saturation,
                disturbance=pulse(amplitude, duration, start), test="pulse", late_from=late_from, t0=start)


def offset_test(plant: Any, controller_factory: ControllerFactory | Any, *, theta0: float = 0.086,
                t_final: float = 10.0, period: float = SEED_PERIOD, saturation: float | None = 12.0,
                late_from: float = 5.0) -> TestResult:
    """Initial-condition test (seed 003 section 5.1): start ``theta0`` rad from upright, at rest.

    ``peak_error`` is the signed extreme of ``Theta`` after the start (the
    overshoot beyond zero when there is one is not separated); the seed's
    figure is ``late_error`` after ``late_from = 5`` s.
    """
    x0 = np.array([theta0, 0.0, 0.0, 0.0])
    return _run(plant, controller_factory, x0, t_final=t_final, period=period, saturation=saturation,
                disturbance=None, test="offset", late_from=late_from)


def offset_voltage_bound(plant: Any, theta0: float = 0.086, *, friction: bool = False) -> float:
    """Least voltage limit with which any controller could bring the pendulum back from ``theta0``.

    A necessary condition on the pendulum of (11) linearized in ``Theta``
    (``sin(0.086) / 0.086 = 0.9988``).  With ``J Theta'' + B_p Theta' - m g l Theta = -tau``
    and roots ``lambda > 0 > mu`` of ``J s^2 + B_p s - m g l``, the unstable
    coordinate ``a = Theta' - mu Theta`` obeys ``a' = lambda a - tau / J``, so
    returning needs ``int_0^inf e^(-lambda t) tau dt = J a(0) = -J mu theta0``.
    The wheel torque is ``tau = J_eq dTheta_r'`` and, from rest, the wheel speed
    stays within ``w_max = (eta k_t / R_a) V_max / (B_eq + eta^2 k_t k_e / R_a)``
    (eq. (24)), so the integral is at most ``J_eq w_max`` (integrate by parts).
    With ``friction=True`` the Coulomb torque of eq. (12) is counted as help of
    at most ``max(alpha1, alpha2) / lambda``.

    Returns
    -------
    float
        ``V_max`` [V] below which the start cannot be held (25.0 V without, 20.2 V
        with friction, Table 2).
    """
    mgl = plant.m * plant.g * plant.l
    J, B = plant.J, plant.B_p
    lam = (-B + math.sqrt(B * B + 4 * J * mgl)) / (2 * J)
    mu = (-B - math.sqrt(B * B + 4 * J * mgl)) / (2 * J)
    need = -J * mu * abs(theta0)
    if friction:
        need -= max(plant.alpha1, plant.alpha2) / lam
    w_max = max(need, 0.0) / plant.J_eq
    return w_max * plant.wheel_damping / plant.voltage_gain


# ---------------------------------------------------------------------------------------------
# comparison
# ---------------------------------------------------------------------------------------------
def placement_design(plant: Any, poles: Sequence[complex] = PLACEMENT_POLES, period: float = SEED_PERIOD):
    """Pole placement (37) on ``discretize(plant.linearize(), T_s)`` with s-plane ``poles``.

    Returns
    -------
    StateFeedback
        ``u = -K x``.
    """
    from synth.sampling import discretize
    from synth.synthesis.place import place

    return place(discretize(plant.linearize(), period), list(poles)).controller


#: Seed 003 section 5.1 figures, by (row, test).
SEED_FIGURES: dict[tuple[str, str], str] = {
    ("Table 4 PID", "pulse"): "peak -0.0069 rad; |error| <= 0.0003 rad from 2.2 s",
    ("Table 4 PID", "offset"): "error 0.0016 rad after 5 s",
    ("placement", "pulse"): "peak 0.0035 rad; |error| <= 0.0003 rad from 1.8 s",
    ("placement", "offset"): "error 0.0006 rad after 5 s",
}


def comparison_table(plant: Any, *, saturation: float | None = 12.0, offset_saturation: float | None = 60.0,
                     t_final: float = 10.0) -> list[dict[str, Any]]:
    """Rows for the four controllers of seed 003 on the seed's two tests.

    Controllers: Table 3 PID, Table 4 PID, placement with
    :data:`PLACEMENT_POLES`, Table 3's printed placement gains.  Tests: the
    pulse at ``saturation``, the 0.086 rad start at ``saturation`` and at
    ``offset_saturation`` (12 V cannot hold that start: the stall torque
    ``eta k_t / R_a * 12 V = 1.16 N m`` barely equals the gravity torque at
    0.086 rad).

    Returns
    -------
    list of dict
        Keys ``controller, test, saturation, peak_error, first_peak,
        settling_time, final_error, late_error, late_from, fell, t_end,
        wheel_speed_end, max_voltage, seed`` (see :class:`TestResult`).
    """
    from synth.controller import StateFeedback

    rows_def: list[tuple[str, Any, float]] = [
        ("Table 3 PID", ReactionWheelPID.from_tables(TABLE3_PENDULUM, TABLE3_WHEEL), 2.2),
        ("Table 4 PID", ReactionWheelPID.from_tables(TABLE4_PENDULUM, TABLE4_WHEEL), 2.2),
        ("placement", placement_design(plant), 1.8),
        ("Table 3 placement K", StateFeedback(np.array([TABLE3_PLACEMENT_K])), 1.8),
    ]
    out: list[dict[str, Any]] = []
    for name, ctrl, late in rows_def:
        runs = [pulse_test(plant, _sat(ctrl, saturation), saturation=saturation, t_final=t_final, late_from=late)]
        for s in (saturation, offset_saturation):
            runs.append(offset_test(plant, _sat(ctrl, s), saturation=s, t_final=t_final))
        for r in runs:
            out.append({
                "controller": name, "test": r.test, "saturation": r.saturation,
                "peak_error": r.peak_error, "first_peak": r.first_peak, "settling_time": r.settling_time, "final_error": r.final_error,
                "late_error": r.late_error, "late_from": r.late_from, "fell": r.fell, "t_end": r.t_end, "wheel_speed_end": r.wheel_speed_end,
                "max_voltage": r.max_voltage, "seed": SEED_FIGURES.get((name, r.test), ""),
            })
    return out


def _sat(ctrl: Any, saturation: float | None) -> Any:
    """The PID computes ``C_s`` from its own limit: give it the simulation's."""
    return ctrl.with_saturation(saturation) if isinstance(ctrl, ReactionWheelPID) else ctrl


def render_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows of :func:`comparison_table` as a Markdown table."""
    def f(v: Any, spec: str = ".4f") -> str:
        if v is None:
            return "-"
        if isinstance(v, float) and math.isnan(v):
            return "-"
        return format(v, spec)

    head = ("| controller | test | limit [V] | first peak [rad] | largest [rad] | settling [s] | error at 5 s [rad] "
            "| max error late [rad] | fell? (at) | max V | seed |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        sat = "none" if r["saturation"] is None else f"{r['saturation']:g}"
        fell = f"yes ({r['t_end']:.2f} s)" if r["fell"] else "no"
        late = f"{f(r['late_error'])} (t >= {r['late_from']:g} s)"
        lines.append(f"| {r['controller']} | {r['test']} | {sat} | {f(r['first_peak'])} | {f(r['peak_error'])} | "
                     f"{f(r['settling_time'], '.2f')} | {f(r['final_error'])} | {late} | {fell} | "
                     f"{r['max_voltage']:.1f} | {str(r['seed']).replace('|', chr(92) + '|')} |")
    return "\n".join(lines)
