"""Cart-motor identification from two step responses, seed 002 section 2.5.2.

With the pendulum removed the cart obeys eq. (32), ``M_eq x'' + B_eq x' = A_eq V_m``:
a first-order speed response (33)-(35), ``v(t) = kappa_0 nu_0 (1 - exp(-t / tau))``
with ``kappa_0 = A_eq / B_eq`` and ``tau = M_eq / B_eq`` (34).  The seed reads
``kappa_0 nu_0`` as the steady-state speed and ``tau`` as the time at which the
speed reaches 63 % of it.  A second step with a mass ``M_k`` added gives
``tau' = (M_eq + M_k) / B_eq`` (36), and then eq. (37)::

    B_eq = M_k / (tau' - tau),   M_eq = B_eq tau,   A_eq = B_eq kappa_0

``tau' - tau`` is small (about 0.035 s against 0.18 s), so eq. (37) amplifies a
relative error of ``tau`` about six times: the steady state must be read from a
settled record.  The IP02 track limits a 4 V step to about 1.2 s, after which the
speed is still 0.1-0.6 % below its final value; :func:`analyse_step` corrects the
tail average for that with the first-order model itself (on by default; off it
reproduces the seed's plain reading and its bias of about 4 % on ``B_eq``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from scipy.signal import savgol_filter

from synth.errors import DataError

#: Fraction of the steady state that defines tau (35): 1 - e^-1 (the seed's "63 %").
FRACTION_AT_TAU = 1.0 - math.exp(-1.0)


@dataclasses.dataclass(frozen=True)
class StepAnalysis:
    """What :func:`analyse_step` read from one step response.

    Attributes
    ----------
    tau : float
        Time constant [s]: time from the step to 63.2 % of the steady state, eq. (35).
    kappa0 : float
        Steady-state speed per volt [m/(V s)], eq. (34).
    steady_speed : float
        ``kappa_0 nu_0`` [m/s].
    tail_mean : float
        Mean speed over the settling window [m/s] (the uncorrected steady state).
    drift : float
        Relative change of the speed across the settling window (straight-line fit).
    correction : float
        Relative truncation correction applied to ``tail_mean`` (0 when off).
    """

    tau: float
    kappa0: float
    steady_speed: float
    tail_mean: float
    drift: float
    correction: float


def speed_from_position(t: np.ndarray, x: np.ndarray, *, window: float = 0.025,
                        source: str | None = None) -> np.ndarray:
    """Cart speed from encoder positions, as the rig's software would compute it.

    A Savitzky-Golay derivative (quadratic, ``window`` seconds wide, centred: no
    lag) of uniformly sampled positions; it averages the encoder's quantization
    steps that a plain finite difference would turn into spikes of one count per
    sample period.

    Parameters
    ----------
    t, x : ndarray
        Sample times [s] (uniform) and positions [m].
    window : float
        Filter width [s] (rounded to an odd number of samples, at least 5).
    source : str, optional
        File name for error messages.

    Returns
    -------
    ndarray
        Speed [m/s] at ``t``.

    Raises
    ------
    DataError
        Non-uniform sampling (steps differing by more than 1 %) or too few samples.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    steps = np.diff(t)
    if steps.size < 5:
        raise DataError(f"expected at least 6 samples, found {t.size}", source=source)
    dt = float(np.median(steps))
    if np.max(np.abs(steps - dt)) > 0.01 * dt:
        raise DataError(f"expected uniformly sampled time (steps of {dt:g} s), found steps from "
                        f"{steps.min():g} to {steps.max():g} s", source=source)
    n = max(5, round(window / dt) | 1)
    if n > t.size:
        raise DataError(f"the derivative window ({window:g} s) is longer than the record", source=source)
    return savgol_filter(x, n, 2, deriv=1, delta=dt)


def analyse_step(
    t: np.ndarray,
    v: np.ndarray,
    voltage: float,
    *,
    t_step: float = 0.0,
    settle_window: float = 0.2,
    settle_tolerance: float = 0.02,
    truncation_correction: bool = True,
    source: str | None = None,
) -> StepAnalysis:
    """Time constant and gain of a first-order step response, eqs. (33)-(35).

    Settling criterion: a straight line fitted by least squares to the speed over
    the last ``settle_window`` seconds must change by less than
    ``settle_tolerance`` times its mean across that window; the record must also
    extend at least two windows past the step.  The steady state is the mean over
    that window, divided (if ``truncation_correction``) by
    ``1 - mean(exp(-(t - t_step) / tau))`` over the window, with ``tau`` and the
    steady state iterated to a fixed point: exact for the first-order model (35),
    it removes the bias of a record cut short by the track.

    Parameters
    ----------
    t, v : ndarray
        Sample times [s] and cart speed [m/s].
    voltage : float
        Step amplitude ``nu_0`` [V] (nonzero).
    t_step : float
        Time of the step [s].
    settle_window, settle_tolerance : float
        Settling test (see above) [s] and [-].
    truncation_correction : bool
        Correct the tail mean for the part of the exponential still to come.
    source : str, optional
        File name for error messages.

    Returns
    -------
    StepAnalysis

    Raises
    ------
    DataError
        The response never settles, does not move, or never reaches 63 %.
    """
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    if voltage == 0:
        raise DataError("expected a nonzero step voltage", source=source, key="voltage")
    t_end = float(t[-1])
    if t_end - t_step < 2 * settle_window:
        raise DataError(f"the step response never settles: the record ends {t_end - t_step:.3g} s after the "
                        f"step, expected at least two settling windows ({2 * settle_window:g} s)",
                        source=source)
    tail = t >= t_end - settle_window
    tt, vt = t[tail], v[tail]
    slope, level = np.polyfit(tt - tt.mean(), vt, 1)
    mean = float(vt.mean())
    if not abs(mean) > 0 or abs(mean) < 20 * float(np.std(vt - (level + slope * (tt - tt.mean())))):
        raise DataError(f"the cart does not move: mean speed {mean:.3g} m/s over the last {settle_window:g} s",
                        source=source)
    drift = abs(float(slope)) * settle_window / abs(mean)
    if drift > settle_tolerance:
        raise DataError(
            f"the step response never settles: the speed changes by {100 * drift:.2g} % across the last "
            f"{settle_window:g} s, expected under {100 * settle_tolerance:g} % (settle_tolerance); record a "
            "longer step or lower the voltage", source=source)
    after = t >= t_step

    def time_constant(steady: float) -> float:
        target = FRACTION_AT_TAU * steady
        ta, va = t[after], v[after] * math.copysign(1.0, steady)
        target = abs(target)
        above = np.flatnonzero(va >= target)
        if above.size == 0 or above[0] == 0:
            raise DataError("the step response never reaches 63 % of its steady state after the step",
                            source=source)
        k = int(above[0])
        frac = (target - va[k - 1]) / (va[k] - va[k - 1])
        t63 = float(ta[k - 1] + frac * (ta[k] - ta[k - 1]))
        # Refine on a parabola fitted around the first crossing: a noisy sample that
        # crosses early would otherwise bias tau low (a straight line would bias it
        # high, the response being concave).
        half = 0.15 * (t63 - t_step)
        for _ in range(3):
            near = (ta >= t63 - half) & (ta <= t63 + half)
            if np.count_nonzero(near) < 7:
                break
            a2, b, c = np.polyfit(ta[near] - t63, va[near] - target, 2)
            if not b > 0:
                break
            disc = b * b - 4 * a2 * c
            step = -c / b if a2 == 0 or disc < 0 else 2 * (-c) / (b + math.sqrt(disc))
            if abs(step) > half:
                break
            t63 = t63 + step
        return float(t63 - t_step)

    steady = mean
    tau = time_constant(steady)
    correction = 0.0
    if truncation_correction:
        for _ in range(50):
            remaining = float(np.mean(np.exp(-(tt - t_step) / tau)))
            new_steady = mean / (1.0 - remaining)
            new_tau = time_constant(new_steady)
            done = abs(new_tau - tau) < 1e-12 * max(tau, 1.0)
            steady, tau = new_steady, new_tau
            if done:
                break
        correction = steady / mean - 1.0
    if not tau > 0:
        raise DataError(f"expected a positive time constant, found {tau:.3g} s", source=source)
    return StepAnalysis(tau=tau, kappa0=steady / voltage, steady_speed=steady, tail_mean=mean,
                        drift=drift, correction=correction)


def step_response(t: np.ndarray, v: np.ndarray, voltage: float, **options: Any) -> tuple[float, float]:
    """``(tau, kappa0)`` of a step response; see :func:`analyse_step` for the options.

    Parameters
    ----------
    t, v : ndarray
        Sample times [s] and speed [m/s].
    voltage : float
        Step amplitude [V].
    **options
        Passed to :func:`analyse_step` (``t_step``, ``settle_window``, ...).

    Returns
    -------
    tau : float
        Time constant [s], eq. (35).
    kappa0 : float
        Steady-state speed per volt [m/(V s)], eq. (34).
    """
    a = analyse_step(t, v, voltage, **options)
    return a.tau, a.kappa0


def cart_parameters(
    step: tuple[float, float], step_with_mass: tuple[float, float], added_mass: float
) -> tuple[float, float, float]:
    """``A_eq``, ``B_eq``, ``M_eq`` from two step responses, eq. (37).

    Parameters
    ----------
    step : (tau, kappa0)
        Time constant [s] and gain [m/(V s)] of the cart alone.
    step_with_mass : (tau', kappa0')
        The same with the mass ``M_k`` added (``kappa0'`` is only a check).
    added_mass : float
        ``M_k`` [kg].

    Returns
    -------
    A_eq : float
        ``B_eq kappa_0`` [N/V].
    B_eq : float
        ``M_k / (tau' - tau)`` [N s/m].
    M_eq : float
        ``B_eq tau`` [kg].

    Raises
    ------
    DataError
        If ``tau' <= tau`` (the added mass must slow the cart) or ``M_k <= 0``.

    Examples
    --------
    Table 2 of seed 002:

    >>> [round(p, 3) for p in cart_parameters((0.1765, 0.1791), (0.2111, 0.1748), 0.25)]
    [1.294, 7.225, 1.275]
    """
    tau, kappa0 = float(step[0]), float(step[1])
    tau_m = float(step_with_mass[0])
    if not added_mass > 0:
        raise DataError(f"expected an added mass > 0, found {added_mass}", key="added_mass")
    if not tau_m > tau:
        raise DataError(f"the step with the added mass must be slower: found tau' = {tau_m:.4g} s <= "
                        f"tau = {tau:.4g} s; check which file is which", key="with_mass")
    B_eq = added_mass / (tau_m - tau)
    return B_eq * kappa0, B_eq, B_eq * tau
