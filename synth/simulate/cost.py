"""The cost of a closed loop: ``z'z = [dx; du]' W [dx; du]``, integrated along the plant or summed
over the samples, with one weight or one per controller mode (the switched H2 cost of seed 002
weighs ``z_sigma``, the output of the active mode)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from synth.sampling import QuadraticCost


class StageCost:
    """``[x - x_eq; u - u_eq]' W_i [x - x_eq; u - u_eq]`` with the weight of mode ``i``.

    Use :meth:`running` for the integrand of the continuous cost (weights on a unit scale) and
    :meth:`sampled` for the per-sample sum.

    Parameters
    ----------
    weights : list of ndarray
        One weight, or one per controller mode, divided by ``scale``.
    x_eq, u_eq : ndarray
    scale : float
        What a value of this cost is multiplied by to give the cost.
    """

    def __init__(self, weights: list[np.ndarray], x_eq: np.ndarray, u_eq: np.ndarray, scale: float = 1.0):
        self.weights, self.x_eq, self.u_eq, self.scale = weights, x_eq, u_eq, scale

    @classmethod
    def sampled(cls, cost: QuadraticCost | Sequence[QuadraticCost] | None, x_eq: np.ndarray,
                u_eq: np.ndarray) -> StageCost | None:
        """The stage of a sum over samples, or None without a cost."""
        if cost is None:
            return None
        return cls(_weights(cost), x_eq, u_eq)

    @classmethod
    def running(cls, cost: QuadraticCost | Sequence[QuadraticCost] | None, x_eq: np.ndarray,
                u_eq: np.ndarray) -> StageCost | None:
        """The integrand of the continuous cost, on a unit scale: weights of 1e300 would defeat the
        ODE tolerances, so they are divided by their largest entry and the integral multiplied back."""
        if cost is None:
            return None
        W = _weights(cost)
        scale = max((float(np.abs(M).max()) for M in W), default=1.0)
        scale = scale if scale > 0 and np.isfinite(scale) else 1.0
        return cls([M / scale for M in W], x_eq, u_eq, scale)

    def index(self, mode: int) -> int:
        """Which weight mode ``mode`` uses."""
        return mode if len(self.weights) > 1 else 0

    def weight(self, mode: int) -> np.ndarray:
        """The (scaled) weight of mode ``mode``."""
        return self.weights[self.index(mode)]

    def __call__(self, x: np.ndarray, u: np.ndarray, mode: int) -> float:
        xu = np.concatenate([x - self.x_eq, u - self.u_eq])
        return float(xu @ self.weight(mode) @ xu)


def _weights(cost: QuadraticCost | Sequence[QuadraticCost]) -> list[np.ndarray]:
    if isinstance(cost, QuadraticCost):
        return [np.asarray(cost.W)]
    return [np.asarray(c.W) for c in cost]


__all__ = ["StageCost"]
