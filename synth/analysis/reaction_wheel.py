"""The seed-003 experiments on the reaction-wheel pendulum (section 5.1): a 10 V, 0.1 s voltage
pulse at rest upright, and a start 0.086 rad away, simulated on the nonlinear plant with any
sampled controller; and the voltage below which no controller can hold that start.

``synth verify`` runs them on ``pid`` artifacts; ``benchmarks/pid_comparison.py`` tabulates them
for the seed's four controllers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from synth.controllers.reaction_wheel_pid import SEED_PERIOD, ReactionWheelPID
from synth.simulate import DIVERGED, FELL, simulate

#: Settling band of :func:`pulse_test` / :func:`offset_test` [rad]: the seed's own
#: "maximum error of 0.0003 rad from 2.2 s" (section 5.1).
SETTLING_BAND = 3e-4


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
    first = first_extremum(w_th if held else th)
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


def first_extremum(th: np.ndarray) -> float:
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
        :class:`synth.controllers.state_feedback.StateFeedback` (used as is).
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
