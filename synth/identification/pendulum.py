"""Pendulum identification by the logarithmic decrement, seed 002 section 2.5.3.

With the cart locked, the free decay from rest at ``alpha_0`` obeys eq. (38),
``alpha'' + 2 xi omega_n alpha' + omega_n^2 alpha = 0``, whose solution (40) has
its extrema at ``omega_d t_i = i pi`` (42) with ``|alpha(t_i)|`` decaying
geometrically (44)-(45).  From ``m`` extrema:

* eq. (43): ``omega_d = (m - 1) pi / sum(t_{i+1} - t_i)``;
* eq. (46): ``tan(phi) = (m - 1) pi / sum(ln|alpha(t_i)| - ln|alpha(t_{i+1})|)``;
* eq. (41): ``tan(phi) = sqrt(xi^-2 - 1)``, so ``xi = 1 / sqrt(1 + tan(phi)^2)``;
* ``omega_n = omega_d / sqrt(1 - xi^2)``;
* eq. (39): ``J_p = M_p l_p g / omega_n^2 - M_p l_p^2`` and
  ``B_p = 2 xi omega_n (M_p l_p^2 + J_p)``.

The real pendulum is not linear: its period grows with the amplitude (by about
1 % at 0.39 rad), and ``J_p`` is the small difference of two large terms (it
amplifies a relative error of ``omega_n`` about 9 times).  :func:`free_decay`
therefore offers the exact large-amplitude correction of each half period
(``omega_0 = 2 K(k) / half_period``, ``k = sin(A / 2)``, ``K`` the complete
elliptic integral of the first kind), on by default; with it off, eq. (43) is
applied as printed.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from scipy.special import ellipk

from synth.errors import DataError

#: Fewest extrema the decrement method accepts (two intervals).
MIN_EXTREMA = 3


@dataclasses.dataclass(frozen=True)
class FreeDecay:
    """What :func:`free_decay` found in one record.

    Attributes
    ----------
    omega_d : float
        Damped natural frequency [rad/s], eq. (43) (amplitude-corrected if asked).
    omega_d_small_angle : float
        Eq. (43) exactly as printed (no amplitude correction) [rad/s].
    tan_phi : float
        Eq. (46) [-].
    xi : float
        Damping ratio from eq. (41) [-].
    omega_n : float
        Undamped natural frequency ``omega_d / sqrt(1 - xi^2)`` [rad/s].
    times, values : ndarray
        The ``m`` extrema used: times [s] and signed angles [rad].
    amplitude_correction : bool
        Whether the large-amplitude correction was applied.
    offset : float
        Zero offset of the angle found from the extrema [rad] (subtracted from
        ``values`` before eqs. (43)-(46)): the mean of
        ``(alpha_i + 2 alpha_{i+1} + alpha_{i+2}) / 4``, in which the alternating,
        slowly decaying oscillation cancels.
    """

    omega_d: float
    omega_d_small_angle: float
    tan_phi: float
    xi: float
    omega_n: float
    times: np.ndarray
    values: np.ndarray
    amplitude_correction: bool
    offset: float = 0.0

    @property
    def m(self) -> int:
        """Number of extrema used (the ``m`` of eqs. (43) and (46))."""
        return int(self.times.size)


def find_extrema(
    t: np.ndarray,
    alpha: np.ndarray,
    *,
    hysteresis: float | None = None,
    window: float = 0.12,
    source: str | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Sign-alternating extrema of a decaying oscillation, robust to quantization and noise.

    The record is cut into half cycles where the angle crosses from above
    ``+hysteresis`` to below ``-hysteresis`` (or back); the first half cycle (it holds
    the release) and the last (cut by the end of the record) are dropped.  In each
    complete half cycle a parabola is fitted by least squares to the samples within
    ``window`` times the half cycle's length on each side of the largest ``|alpha|``,
    twice (the second time centred on the first vertex); its vertex gives the
    extremum's time and value, between quantization steps.

    Parameters
    ----------
    t, alpha : ndarray
        Sample times [s] (strictly increasing) and angle [rad] from the rest position.
    hysteresis : float, optional
        Dead band around zero [rad]; default 5 % of ``max |alpha|``.
    window : float
        Half-width of the fitting window as a fraction of the half-cycle length.
    source : str, optional
        File name for error messages.

    Returns
    -------
    times, values : ndarray
        Times [s] and signed values [rad] of the extrema, alternating in sign.
    """
    t = np.asarray(t, float)
    a = np.asarray(alpha, float)
    peak = float(np.max(np.abs(a))) if a.size else 0.0
    h = 0.05 * peak if hysteresis is None else float(hysteresis)
    state = np.zeros(a.size, int)
    state[a > h] = 1
    state[a < -h] = -1
    idx = np.flatnonzero(state)
    times: list[float] = []
    values: list[float] = []
    if idx.size:
        s = state[idx]
        change = np.flatnonzero(np.diff(s) != 0) + 1  # positions in idx where the sign flips
        bounds = idx[change]  # first sample of each new half cycle
        for lo, hi in itertools.pairwise(bounds):
            seg = slice(lo, hi)
            sign = state[lo]
            k = lo + int(np.argmax(sign * a[seg]))
            width = window * (t[hi] - t[lo])
            centre = t[k]
            vertex = None
            for _ in range(2):
                sel = (t >= centre - width) & (t <= centre + width)
                if np.count_nonzero(sel) < 5:
                    vertex = None
                    break
                tc = t[sel] - centre
                c2, c1, c0 = np.polyfit(tc, a[sel], 2)
                if c2 == 0 or np.sign(c2) == sign:  # not a maximum of |alpha|
                    vertex = None
                    break
                dt = -c1 / (2 * c2)
                if abs(dt) > width:
                    vertex = None
                    break
                vertex = (centre + dt, c0 - c1**2 / (4 * c2))
                centre = vertex[0]
            if vertex is None:
                vertex = (float(t[k]), float(a[k]))
            times.append(float(vertex[0]))
            values.append(float(vertex[1]))
    return np.array(times), np.array(values)


def free_decay(
    t: np.ndarray,
    alpha: np.ndarray,
    *,
    max_extrema: int | None = None,
    amplitude_correction: bool = True,
    source: str | None = None,
) -> FreeDecay:
    """Damped and undamped natural frequencies and damping ratio of a free decay.

    Implements eqs. (43), (46) and (41) of seed 002 on the extrema found by
    :func:`find_extrema`, then ``omega_n = omega_d / sqrt(1 - xi^2)``.

    Parameters
    ----------
    t, alpha : ndarray
        Sample times [s] and angle from the downward rest position [rad] (a small
        zero offset of the encoder is estimated and removed, see :class:`FreeDecay`).
    max_extrema : int, optional
        Use only the first ``m`` extrema (the seed used ``m = 58``); default all.
    amplitude_correction : bool
        Multiply each half period's ``pi`` by ``2 K(k) / pi`` with ``k = sin(A/2)``,
        ``A`` the geometric mean of the two extrema's magnitudes, so that the
        nonlinear pendulum's amplitude-dependent period does not bias ``omega_d``
        (off: eq. (43) as printed).
    source : str, optional
        File name for error messages.

    Returns
    -------
    FreeDecay

    Raises
    ------
    DataError
        Fewer than three extrema (two intervals) in the record, or a decay that
        does not decay (``tan(phi)`` not positive).
    """
    times, values = find_extrema(t, alpha, source=source)
    if max_extrema is not None:
        times, values = times[:max_extrema], values[:max_extrema]
    if times.size < MIN_EXTREMA:
        raise DataError(
            f"too few oscillation peaks for the decrement method: found {times.size} complete "
            f"sign-alternating extrema, expected at least {MIN_EXTREMA} (eqs. (43), (46)); record a longer "
            "free decay, or check the angle column and its zero", source=source, key="pendulum")
    m = times.size
    offset = float(np.mean((values[:-2] + 2 * values[1:-1] + values[2:]) / 4.0))
    values = values - offset
    intervals = np.diff(times)
    mags = np.abs(values)
    omega_d_raw = (m - 1) * math.pi / float(intervals.sum())
    if amplitude_correction:
        amp = np.sqrt(mags[:-1] * mags[1:])
        factor = 2.0 * ellipk(np.sin(amp / 2.0) ** 2) / math.pi
        omega_d = math.pi * float(factor.sum()) / float(intervals.sum())
    else:
        omega_d = omega_d_raw
    decrements = np.log(mags[:-1]) - np.log(mags[1:])
    total = float(decrements.sum())
    if not total > 0:
        raise DataError(f"the oscillation does not decay (sum of log decrements {total:.3g} <= 0); "
                        "eq. (46) needs a damped record", source=source, key="pendulum")
    tan_phi = (m - 1) * math.pi / total
    xi = 1.0 / math.sqrt(1.0 + tan_phi**2)
    omega_n = omega_d / math.sqrt(1.0 - xi**2)
    return FreeDecay(omega_d=omega_d, omega_d_small_angle=omega_d_raw, tan_phi=tan_phi, xi=xi,
                     omega_n=omega_n, times=times, values=values,
                     amplitude_correction=amplitude_correction, offset=offset)


def pendulum_parameters(
    xi: float, omega_n: float, *, M_p: float, l_p: float, g: float
) -> tuple[float, float]:
    """Pendulum inertia and viscous friction from ``xi`` and ``omega_n``, eq. (39).

    ``omega_n^2 = M_p l_p g / (M_p l_p^2 + J_p)`` and
    ``2 xi omega_n = B_p / (M_p l_p^2 + J_p)``.

    Parameters
    ----------
    xi : float
        Damping ratio [-].
    omega_n : float
        Undamped natural frequency [rad/s].
    M_p, l_p, g : float
        Pendulum mass [kg], pivot to centre of mass [m], gravity [m/s^2].

    Returns
    -------
    J_p : float
        Inertia about the centre of mass [kg m^2].
    B_p : float
        Viscous friction [N m s / rad].

    Examples
    --------
    Table 3 of seed 002 (``xi = 0.0029``, ``omega_n = 4.7726``):

    >>> J_p, B_p = pendulum_parameters(0.0029, 4.7726, M_p=0.209, l_p=0.3302, g=9.81)
    >>> round(J_p, 6), round(B_p, 5)
    (0.006935, 0.00082)
    """
    inertia = M_p * l_p * g / omega_n**2
    J_p = inertia - M_p * l_p**2
    B_p = 2.0 * xi * omega_n * inertia
    return float(J_p), float(B_p)
