"""The blocks on the loop's signals: the input saturation, the measurement noise, an input disturbance."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


class Saturation:
    """Every input entry clipped to ``[-limit, limit]`` around zero (absolute input, e.g. volts).

    Parameters
    ----------
    limit : float or None
        ``None``: no saturation.

    Attributes
    ----------
    clipped : bool
        Whether an input was clipped since this block was made.
    """

    def __init__(self, limit: float | None):
        self.limit = limit
        self.clipped = False

    def __call__(self, u: np.ndarray) -> np.ndarray:
        if self.limit is not None and np.any(np.abs(u) > self.limit):
            self.clipped = True
            return np.clip(u, -self.limit, self.limit)
        return u


class MeasurementNoise:
    """Gaussian noise added to each measured state, seeded.

    Parameters
    ----------
    std : float or ndarray or None
        Standard deviation per state (broadcast to ``n``); ``None`` or all zero: no noise.
    n : int
        Number of states.
    seed : int
    """

    def __init__(self, std: np.ndarray | float | None, n: int, seed: int = 0):
        on = std is not None and np.any(np.asarray(std) > 0)
        self.std = np.broadcast_to(np.asarray(std, float), (n,)) if on else None
        self.rng = np.random.default_rng(seed)

    @property
    def active(self) -> bool:
        return self.std is not None

    def measure(self, x: np.ndarray) -> np.ndarray:
        """``x`` as measured (``x`` itself without noise)."""
        if self.std is None:
            return x
        return x + self.std * self.rng.standard_normal(x.size)


class InputDisturbance:
    """``d(t)`` added to the (saturated) input inside the plant, e.g. a voltage pulse.

    Parameters
    ----------
    d : callable or None
        ``d(t) -> array``; ``None``: no disturbance.
    """

    def __init__(self, d: Callable[[float], np.ndarray] | None):
        self.d = d

    def __call__(self, u: np.ndarray, t: float) -> np.ndarray:
        """The input the plant receives when the controller applies ``u``."""
        if self.d is None:
            return u
        return u + np.asarray(self.d(t), float).ravel()


__all__ = ["InputDisturbance", "MeasurementNoise", "Saturation"]
