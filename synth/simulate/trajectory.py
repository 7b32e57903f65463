"""What a simulation returns: the :class:`Trajectory`, its status names, and the record it is built from."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from synth import tolerances

#: Simulation outcomes. "settled": at rest (x' ~ 0) at an equilibrium other than x_eq, as a
#: nonlinear plant with a static friction bias does; "timeout": stopped by the time budget.
CONVERGED, SETTLED, RUNNING, DIVERGED, FELL, TIMEOUT = "converged", "settled", "running", "diverged", "fell", "timeout"


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated closed loop.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Times of the recorded points (every sample, and intermediate points).
    x : ndarray, shape (K, n)
        States (absolute, not deviations).
    u : ndarray, shape (K, m)
        Input applied at ``t`` (the held value for a sampled controller).
    mode : ndarray of int, shape (K,)
        Active controller mode.
    cost : float
        ``integral_0^t_end z'z dt`` along the continuous plant.
    sampled_cost : float or None
        ``sum_k [dx_k; du_k]' W_d [dx_k; du_k]`` over the samples, if a
        sampled cost was given (equal to ``cost`` by seed 002 Theorem 2 for a
        linear plant without saturation).
    switches : int
        Number of mode changes.
    status : str
        ``"converged"`` (the state deviation fell below ``converge_tol`` times
        its peak), ``"settled"`` (at rest, ``|x'|`` below ``converge_tol``
        times its peak, but away from ``x_eq``), ``"running"`` (neither by
        ``t_final``), ``"diverged"`` or ``"fell"`` (an angle passed its limit).
    t_end : float
        Where the run stopped.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    mode: np.ndarray
    cost: float
    sampled_cost: float | None
    switches: int
    status: str
    t_end: float
    x_eq: np.ndarray = field(repr=False, default=None)
    saturated: bool = False

    @property
    def final_deviation(self) -> float:
        """``||x(t_end) - x_eq||`` relative to the peak deviation of the run."""
        d = np.linalg.norm(self.x - self.x_eq, axis=1)
        return float(d[-1] / d.max()) if d.max() > 0 else 0.0

    def switches_above(self, floor: float = tolerances.MODE_FLOOR) -> int:
        """Mode changes made while ``||x - x_eq||`` is above ``floor`` times its initial value: below
        it the quadratic forms of an argmin rule are rounding noise, and a change there is not the
        rule's decision (the IP02 design made 124 of its 167 switches in 30 s under 1e-10)."""
        if self.mode is None or len(self.mode) < 2:
            return 0
        d = np.linalg.norm(self.x - (0.0 if self.x_eq is None else self.x_eq), axis=1)
        above = d[:-1] > floor * d[0]
        return int(np.count_nonzero((np.diff(self.mode) != 0) & above))


class Recorder:
    """The recorded points of a run, block by block: times, states, and the input and mode held over them.

    Parameters
    ----------
    n, m : int
        Numbers of states and inputs.
    """

    def __init__(self, n: int, m: int):
        self.n, self.m = n, m
        self.blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []

    def add(self, t: np.ndarray, x: np.ndarray, u: np.ndarray, mode: int) -> None:
        """Points ``x[j]`` at ``t[j]`` (shape (k,) and (k, n)), all under the input ``u`` and ``mode``."""
        self.blocks.append((np.atleast_1d(t), np.reshape(x, (-1, self.n)), u, mode))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(t, x, u, mode)`` of every point, shapes (K,), (K, n), (K, m), (K,)."""
        if not self.blocks:
            return np.zeros(0), np.zeros((0, self.n)), np.zeros((0, self.m)), np.zeros(0, int)
        counts = [len(b[0]) for b in self.blocks]
        t = np.concatenate([b[0] for b in self.blocks]).astype(float)
        x = np.concatenate([b[1] for b in self.blocks])
        held = np.array([np.asarray(b[2], float).reshape(self.m) for b in self.blocks]).reshape(len(counts), self.m)
        modes = np.array([b[3] for b in self.blocks], int)
        return t, x, np.repeat(held, counts, axis=0), np.repeat(modes, counts)


__all__ = ["CONVERGED", "DIVERGED", "FELL", "RUNNING", "SETTLED", "TIMEOUT", "Recorder", "Trajectory"]
