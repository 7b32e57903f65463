"""The default horizon of a simulation: long enough for the slowest closed-loop mode to decay."""

from __future__ import annotations

import numpy as np

#: The default horizon ends at most this many samples (sampled and discrete loops) or this many of
#: the fastest closed-loop time constants (continuous loops, what an adaptive solver must resolve).
HORIZON_MAX_STEPS = 100_000


def default_horizon(eigenvalues: np.ndarray, period: float | None, *, lo: float = 2.0,
                    hi: float | None = None) -> float:
    """A horizon long enough for the slowest closed-loop mode to decay by about ``e^-12``.

    It follows the decay rate: a discounted LQ loop at ``0.9487 I`` needs 228 samples, a slow
    chain thousands of seconds.  It is capped at :data:`HORIZON_MAX_STEPS` samples (or fastest
    time constants, in continuous time) so that a simulation stays bounded; ``hi`` caps it further.

    Parameters
    ----------
    eigenvalues : ndarray
        Closed-loop eigenvalues (s-plane, or z-plane when ``period`` is given).
    period : float or None
        The sample period (``None``: continuous time).
    lo, hi : float
        Shortest horizon, and an optional longest one [s].
    """
    ev = np.asarray(eigenvalues, complex)
    if period is None:
        rate = -np.max(ev.real)
        fastest = float(np.max(np.abs(ev))) if ev.size else 0.0
        cap = HORIZON_MAX_STEPS / fastest if np.isfinite(fastest) and fastest > 0 else 120.0
    else:
        mags = np.abs(ev)
        rate = -np.log(np.max(mags)) / period if np.max(mags) > 0 else np.inf
        cap = HORIZON_MAX_STEPS * period
    cap = max(lo, cap if hi is None else min(cap, hi))
    if not np.isfinite(rate):
        return lo
    if rate <= 0:
        return min(cap, 120.0) if hi is None else cap
    T = 12.0 / rate
    if period is not None:
        T = np.ceil(T / period) * period
    return float(np.clip(T, lo, cap))


__all__ = ["HORIZON_MAX_STEPS", "default_horizon"]
