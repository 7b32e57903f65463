"""Figures of merit of a state-feedback loop's response from its initial state, as python-control's
``step_info`` computes them.

A regulator ``u = -K x`` has no reference to step; what a designer reads is how the loop brings
a displaced state back. For every state ``i`` that starts away from zero, the return from
``x_i(0)`` to 0 is read as a unit step, ``y(t) = 1 - x_i(t) / x_i(0)`` (for a second-order loop
from rest this *is* the step response of ``w^2 / (s^2 + 2 zeta w s + w^2)``), and
``control.step_info(y, T, yfinal=1)`` gives its settling time (2 % band), rise time (10 to
90 % of the way) and overshoot (how far ``x_i`` swings past 0, in per cent of ``x_i(0)``). The
peak input is ``max |K x(t)|`` along the same run. The linear closed loop is simulated by
``control.initial_response``: in continuous time, or at the samples of a sampled design (the
response between samples is not seen; a period far below the loop's time constants is read at
every k-th sample, at most :data:`MAX_SAMPLES` of them).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.errors import ArgumentError

#: The settling band of :func:`initial_response_info` (``step_info``'s default).
SETTLING_THRESHOLD = 0.02
#: The run lasts until the slowest closed-loop mode has decayed by ``e^-HORIZON_DECAY``.
HORIZON_DECAY = 12.0
#: Points of a continuous-time run.
CONTINUOUS_POINTS = 4001
#: Most samples of a discrete run: beyond, every k-th sample is taken (its figures to k periods).
MAX_SAMPLES = 20_000


@dataclass(frozen=True)
class ResponseInfo:
    """One displaced state's return to 0 (module docstring).

    Attributes
    ----------
    state : int
        Index of the state.
    x0 : float
        Its initial deviation.
    settling_time, rise_time : float
        Seconds (``nan`` when the run does not settle).
    overshoot : float
        Per cent of ``|x0|`` by which the state passes 0.
    peak_input : float
        ``max_t |K x(t)|`` (largest input component).
    peak_input_time : float
    t_final : float
        The length of the run.
    """

    state: int
    x0: float
    settling_time: float
    rise_time: float
    overshoot: float
    peak_input: float
    peak_input_time: float
    t_final: float


def response_horizon(Acl: np.ndarray, dt: float | None) -> float | None:
    """Time in which the slowest closed-loop mode decays by ``e^-HORIZON_DECAY``; ``None`` when the
    loop is not asymptotically stable."""
    lam = np.linalg.eigvals(Acl)
    if dt:
        r = float(np.max(np.abs(lam)))
        if not 0 <= r < 1:
            return None
        rate = -np.log(max(r, 1e-300)) / dt
    else:
        a = float(np.max(lam.real))
        if a >= 0:
            return None
        rate = -a
    return float(HORIZON_DECAY / rate)


def initial_response_info(A, B, K, x0, *, dt: float | None = None, t_final: float | None = None,
                          threshold: float = SETTLING_THRESHOLD) -> list[ResponseInfo]:
    """Settling time, rise time, overshoot and peak input of ``x' = (A - B K) x`` (or
    ``x[k+1] = (A - B K) x[k]`` with ``dt``) from ``x0``, per displaced state (module docstring).

    Parameters
    ----------
    A, B, K : array_like
        The model the design used (discrete with ``dt``) and the gain of ``u = -K x``.
    x0 : array_like
        The initial deviation.
    dt : float, optional
        The sampling period of a discrete model.
    t_final : float, optional
        Length of the run; default :func:`response_horizon` (at least 10 samples).

    Returns
    -------
    list of ResponseInfo
        One per state with ``|x0_i| > 1e-12 |x0|``; empty for an unstable loop or ``x0 = 0``.
    """
    import control

    A, B, K = (np.atleast_2d(np.asarray(v, float)) for v in (A, B, K))
    x0 = np.asarray(x0, float).ravel()
    n = A.shape[0]
    if x0.size != n or B.shape[0] != n or K.shape != (B.shape[1], n):
        raise ArgumentError(f"expected A (n x n), B (n x m), K (m x n) and x0 (n) with n = {n}", argument="K")
    Acl = A - B @ K
    if t_final is None:
        t_final = response_horizon(Acl, dt)
        if t_final is None or not np.any(x0):
            return []
        if dt:
            t_final = max(t_final, 10 * dt)
    if dt:
        # a period far below the loop's time constants: every stride-th sample (its power of Acl)
        steps = int(np.ceil(t_final / dt))
        stride = max(1, -(-steps // MAX_SAMPLES))
        sys = control.ss(np.linalg.matrix_power(Acl, stride), np.zeros((n, 1)), np.eye(n), np.zeros((n, 1)),
                         dt * stride)
        T = dt * stride * np.arange(-(-steps // stride) + 1)
    else:
        sys = control.ss(Acl, np.zeros((n, 1)), np.eye(n), np.zeros((n, 1)), 0)
        T = np.linspace(0.0, t_final, CONTINUOUS_POINTS)
    resp = control.initial_response(sys, T, X0=x0)
    X = np.atleast_2d(np.asarray(resp.outputs, float))
    time = np.asarray(resp.time, float)
    U = np.abs(K @ X)
    k_peak = int(np.argmax(U.max(axis=0)))
    out = []
    for i in np.nonzero(np.abs(x0) > 1e-12 * np.linalg.norm(x0))[0]:
        y = 1.0 - X[i] / x0[i]
        info = control.step_info(y, T=time, yfinal=1.0, SettlingTimeThreshold=threshold)
        out.append(ResponseInfo(state=int(i), x0=float(x0[i]), settling_time=float(info["SettlingTime"]),
                                rise_time=float(info["RiseTime"]), overshoot=float(info["Overshoot"]),
                                peak_input=float(U[:, k_peak].max()), peak_input_time=float(time[k_peak]),
                                t_final=float(time[-1])))
    return out


__all__ = ["CONTINUOUS_POINTS", "HORIZON_DECAY", "MAX_SAMPLES", "SETTLING_THRESHOLD", "ResponseInfo",
           "initial_response_info", "response_horizon"]
