"""When a run stops and how it ended: an angle past its limit ("fell"), the state past the divergence
bound ("diverged"), the time budget spent ("timeout"); at the horizon "converged", "settled" or
"running"."""

from __future__ import annotations

import time

import numpy as np

from synth.simulate.plant import ContinuousPlant
from synth.simulate.trajectory import CONVERGED, DIVERGED, FELL, RUNNING, SETTLED, TIMEOUT

#: A run stops as "diverged" when ``|x - x_eq|`` exceeds this many times ``max(1, |x0 - x_eq|)``.
DIVERGENCE_BOUND = 1e6


class Termination:
    """The events that end a run early.

    Parameters
    ----------
    x0, x_eq : ndarray
        Initial state and equilibrium (absolute); the divergence bound is
        :data:`DIVERGENCE_BOUND` times ``max(1, |x0 - x_eq|)``.
    angle_limits : dict or None
        ``{state index: limit}``: the run "fell" when ``|x_i - x_eq_i|`` exceeds the limit.
    time_budget : float or None
        Seconds of computation after :meth:`start` before the run stops as "timeout".
    """

    def __init__(self, x0: np.ndarray, x_eq: np.ndarray, angle_limits: dict[int, float] | None,
                 time_budget: float | None):
        self.x_eq, self.n = x_eq, x0.size
        self.limits = angle_limits or {}
        self.blowup = DIVERGENCE_BOUND * max(1.0, np.linalg.norm(x0 - x_eq))
        self.budget = time_budget
        self.started = time.perf_counter()
        self.events = self._ode_events()

    def start(self) -> None:
        """Start the clock of the time budget."""
        self.started = time.perf_counter()

    def timed_out(self) -> bool:
        return self.budget is not None and time.perf_counter() - self.started > self.budget

    def _ode_events(self) -> list:
        """Terminal event functions of ``solve_ivp`` on ``y[:n] = x``: the limits, the bound, the budget."""
        evs = []
        for i, lim in self.limits.items():
            def ev(t, y, i=i, lim=lim):
                return lim - abs(y[i] - self.x_eq[i])
            ev.terminal = True
            evs.append(ev)

        def big(t, y):
            return self.blowup - np.linalg.norm(y[:self.n] - self.x_eq)
        big.terminal = True
        evs.append(big)
        if self.budget is not None:
            def late(t, y):
                return self.budget - (time.perf_counter() - self.started)
            late.terminal = True
            evs.append(late)
        return evs

    def first_event(self, sol) -> tuple[str, float, np.ndarray]:
        """``(status, t, y)`` of the event that stopped a ``solve_ivp`` solution."""
        which = next(i for i, e in enumerate(sol.t_events) if len(e))
        status = FELL if which < len(self.limits) else (DIVERGED if which == len(self.limits) else TIMEOUT)
        return status, float(sol.t_events[which][0]), sol.y_events[which][0]

    def crossed(self, X: np.ndarray) -> bool:
        """Whether an event function reaches zero at a point of ``X`` (or a point is NaN)."""
        D = X - self.x_eq
        if not np.abs(D).max() < self.blowup / np.sqrt(self.n):  # then the norm may reach the bound (or NaN)
            if not np.all(np.isfinite(D)) or np.linalg.norm(D, axis=1).max() >= self.blowup:
                return True
        return any(np.abs(D[:, i]).max() >= lim for i, lim in self.limits.items())

    def escaped(self, x: np.ndarray) -> bool:
        """Whether the state ``x`` of a stepped plant is past the bound (or not finite)."""
        return not np.all(np.isfinite(x)) or np.linalg.norm(x - self.x_eq) > self.blowup


def final_status(x: np.ndarray, u: np.ndarray, modes: np.ndarray, x_eq: np.ndarray, converge_tol: float,
                 plant: ContinuousPlant | None = None) -> str:
    """How a run that reached its horizon ended.

    ``"converged"`` when ``|x - x_eq|`` at the end is at most ``converge_tol`` times its peak;
    else ``"settled"`` when the same holds of the plant's rate ``|x'|`` (not asked without a
    plant); else ``"running"``.
    """
    dev = np.linalg.norm(x - x_eq, axis=1)
    if dev.max() == 0 or dev[-1] <= converge_tol * dev.max():
        return CONVERGED
    if plant is not None:
        rate = plant.rates(x, u, modes)
        if rate[-1] <= converge_tol * rate.max():
            return SETTLED
    return RUNNING


__all__ = ["DIVERGENCE_BOUND", "Termination", "final_status"]
