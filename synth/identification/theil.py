"""Theil's inequality coefficient, seed 003 section 3.4, eq. (29).

::

    H = sqrt(mean((rho - rho_hat)^2)) / (sqrt(mean(rho^2)) + sqrt(mean(rho_hat^2)))

``H = 0`` for a perfect match and ``H <= 1`` always.  The seed's verdicts:
``H < 0.4`` acceptable, ``0.4 <= H <= 0.7`` reasonably acceptable, ``H > 0.7``
rejected.
"""

from __future__ import annotations

import math

import numpy as np

from synth.errors import ArgumentError

#: Upper bounds of "acceptable" and "reasonably acceptable" (seed 003, section 3.4).
ACCEPTABLE, REASONABLE = 0.4, 0.7


def theil(measured: np.ndarray, model: np.ndarray) -> float:
    """Theil's inequality coefficient between a measured and a model signal, eq. (29).

    Parameters
    ----------
    measured, model : array_like
        The same samples of the measured output ``rho`` and the model's ``rho_hat``.

    Returns
    -------
    float
        ``H`` in [0, 1]; 0 when both signals are identical (also when both are zero).

    Raises
    ------
    SpecError
        Different lengths, no samples, or non-finite values.
    """
    r = np.asarray(measured, float).ravel()
    rh = np.asarray(model, float).ravel()
    if r.size != rh.size or r.size == 0:
        raise ArgumentError(f"expected two signals of the same nonzero length, found {r.size} and {rh.size}")
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(rh))):
        raise ArgumentError("expected finite signals for Theil's coefficient")
    num = math.sqrt(float(np.mean((r - rh) ** 2)))
    den = math.sqrt(float(np.mean(r**2))) + math.sqrt(float(np.mean(rh**2)))
    if den == 0:
        return 0.0
    return num / den


def theil_verdict(H: float) -> str:
    """The seed's reading of ``H``: "acceptable", "reasonably acceptable" or "rejected".

    Parameters
    ----------
    H : float
        Theil's coefficient.

    Returns
    -------
    str
        ``"acceptable"`` if ``H < 0.4``, ``"reasonably acceptable"`` if
        ``0.4 <= H <= 0.7``, ``"rejected"`` if ``H > 0.7``.
    """
    if H < ACCEPTABLE:
        return "acceptable"
    if H <= REASONABLE:
        return "reasonably acceptable"
    return "rejected"
