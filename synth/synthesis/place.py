"""Pole placement ``u = -K x`` with the closed-loop eigenvalues asked for.

Poles are given in the s-plane.  For a sampled design they are mapped to
``z = exp(s T)``, the eigenvalues the sampled loop needs to match the
continuous ones at the sampling instants.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.signal
from scipy.optimize import linear_sum_assignment

from synth import tolerances
from synth.controllers.state_feedback import StateFeedback
from synth.errors import ArgumentError
from synth.linear import LinearModel, as_model
from synth.synthesis.lqr import format_complex
from synth.synthesis.result import OPTIMAL, UNSTABLE, Design


@dataclass(frozen=True, eq=False, kw_only=True)
class PlaceDesign(Design):
    """A pole-placement design (:func:`place`).

    Attributes
    ----------
    requested_s_poles : ndarray of complex or None
        The poles asked for, in the s-plane (``None``: asked for in the z-plane, for a
        plant given in discrete time).
    requested_poles : ndarray of complex
        The eigenvalues ``A - B K`` must have on the design time base (``exp(s T)`` when
        sampled).
    closed_loop_eigenvalues : ndarray of complex
        What ``A - B K`` has.
    robustness_converged : bool
        Whether scipy's robustness iteration converged (the poles are placed either way).
    controllability_condition : float or None
        ``cond([B, AB, ...])`` when the gain came from Ackermann's formula (one input,
        repeated poles): a large value means a gain sensitive to the plant's data.
    """

    requested_s_poles: np.ndarray | None
    requested_poles: np.ndarray
    closed_loop_eigenvalues: np.ndarray
    robustness_converged: bool
    controllability_condition: float | None = None


def check_poles(poles: np.ndarray, n: int) -> np.ndarray:
    """Validate a requested pole set: ``n`` finite values, complex ones in conjugate pairs."""
    poles = np.asarray(poles, dtype=complex).ravel()
    if poles.size != n:
        raise ArgumentError(f"expected {n} poles (one per state) but found {poles.size}", argument="poles")
    if not np.all(np.isfinite(poles)):
        raise ArgumentError("poles must be finite", argument="poles")
    remaining = list(poles)
    while remaining:
        p = remaining.pop(0)
        if abs(p.imag) <= 1e-12 * max(1.0, abs(p)):
            continue
        match = [i for i, q in enumerate(remaining) if abs(q - np.conj(p)) <= 1e-9 * max(1.0, abs(p))]
        if not match:
            raise ArgumentError(f"pole {format_complex(p)} has no conjugate {format_complex(np.conj(p))} in the list",
                            argument="poles")
        remaining.pop(match[0])
    return poles


def _pole_distance(target: np.ndarray, got: np.ndarray) -> float:
    """Largest relative distance between matched requested and obtained poles."""
    C = np.abs(target[:, None] - got[None, :])
    r, c = linear_sum_assignment(C)
    return float(np.max(C[r, c] / np.maximum(1.0, np.abs(target[r]))))


def place(model: LinearModel, poles, *, continuous_model: LinearModel | None = None,
          x0: np.ndarray | None = None, plane: str = "s") -> PlaceDesign:
    """Place the closed-loop eigenvalues of ``A - B K`` at ``poles``.

    Parameters
    ----------
    model : LinearModel or control.StateSpace
        Design model; for a discrete one the s-plane ``poles`` are mapped
        by ``z = exp(s T)``.
    poles : array_like of complex
        ``n`` poles, complex ones in conjugate pairs.
    plane : {"s", "z"}
        ``"s"``: s-plane poles (mapped for a discrete model); ``"z"``: the
        eigenvalues of a discrete-time model themselves (a plant given in
        discrete time).

    Raises
    ------
    ArgumentError
        If the pole list is malformed (argument ``poles``), the plant has an
        uncontrollable mode (named; argument ``model``), or a pole's multiplicity exceeds
        ``rank B``.
    """
    model = as_model(model)
    continuous_model = None if continuous_model is None else as_model(continuous_model, "continuous_model")
    if plane not in ("s", "z"):
        raise ArgumentError(f"expected 's' or 'z', found {plane!r}", argument="plane")
    if plane == "z" and not model.is_discrete:
        raise ArgumentError("z-plane poles need a discrete-time model", argument="plane")
    s_poles = check_poles(poles, model.n)
    bad = model.uncontrollable_eigenvalues()
    if bad:
        raise ArgumentError(
            "the plant is not controllable, so its poles cannot all be placed: eigenvalue "
            f"{', '.join(format_complex(z) for z in bad)} is uncontrollable (rank [A - lambda I, B] < n)",
            argument="model",
        )
    target = np.exp(s_poles * model.period) if model.is_discrete and plane == "s" else s_poles
    if plane == "z":
        s_poles = None
    rank_b = np.linalg.matrix_rank(model.B)
    repeated = False
    for p in target:
        mult = int(np.sum(np.abs(target - p) <= 1e-9 * max(1.0, abs(p))))
        repeated |= mult > 1
        if mult > rank_b and model.m > 1:
            raise ArgumentError(
                f"pole {format_complex(p)} is repeated {mult} times but the plant has rank B = {rank_b} "
                "inputs; with several inputs a pole cannot be placed more often than rank B (a single "
                "input places any multiplicity: its gain is unique)",
                argument="poles",
            )
    if model.m == 1 and repeated:
        K, cond = ackermann(model, target)
        return _design(model, K, "Ackermann's formula (one input, repeated poles)", s_poles, target, True,
                       continuous_model, x0, cond)
    best = None
    for method in ("YT", "KNV0"):
        try:
            with warnings.catch_warnings(record=True) as caught:
                # both methods place the poles; their iterations only improve robustness, and a
                # non-converged iteration is reported in the certificates rather than warned about
                warnings.simplefilter("always")
                res = scipy.signal.place_poles(model.A, model.B, target, method=method, maxiter=100)
        except ValueError as exc:
            if best is not None:  # KNV0 does not take complex poles: keep YT's gain
                break
            raise ArgumentError(f"pole placement failed: {exc}", argument="poles") from None
        K = np.asarray(np.real(res.gain_matrix), float)
        err = _pole_distance(target, np.linalg.eigvals(model.A - model.B @ K))
        converged = not any("Convergence was not reached" in str(w.message) for w in caught)
        if best is None or err < best[1]:
            best = (K, err, method, converged)
        # YT is the more robust method; fall back to KNV0 only when YT misplaces a pole
        if err <= tolerances.POLE_MATCH * 1e-3:
            break
    K, _, method, robust_converged = best
    return _design(model, K, f"scipy.signal.place_poles ({method})", s_poles, target, robust_converged,
                   continuous_model, x0, None)


def ackermann(model: LinearModel, poles: np.ndarray) -> tuple[np.ndarray, float]:
    """The gain of a single-input plant placing ``poles`` (any multiplicity), by Ackermann's
    formula ``K = e_n' C^{-1} phi(A)``, ``C = [B, AB, ..., A^{n-1} B]``, ``phi`` the desired
    characteristic polynomial; and the condition number of ``C``.

    For one input the gain that places a set of poles is unique (K. Ogata, *Modern Control
    Engineering*, section 10-2); the formula solves with ``C``, so its accuracy follows
    ``cond(C)``.
    """
    n = model.n
    A, b = np.asarray(model.A), np.asarray(model.B)[:, :1]
    C = np.hstack([np.linalg.matrix_power(A, k) @ b for k in range(n)])
    coeffs = np.real(np.poly(poles))
    phi = sum(c * np.linalg.matrix_power(A, n - k) for k, c in enumerate(coeffs))
    e = np.zeros((1, n))
    e[0, -1] = 1.0
    K = e @ np.linalg.solve(C, phi)
    return np.asarray(K, float), float(np.linalg.cond(C))


def _design(model, K, solver, s_poles, target, robust_converged, continuous_model, x0, cond) -> PlaceDesign:
    cl = np.linalg.eigvals(model.A - model.B @ K).astype(complex)
    # Poles asked for outside the stability region are placed as asked, and the design says what
    # the loop then is: "unstable" (exit 1, as synth verify's simulation will find), not "optimal".
    stable = bool(np.all(np.abs(cl) < 1.0) if model.is_discrete else np.all(cl.real < 0.0))
    return PlaceDesign(
        method="place",
        status=OPTIMAL if stable else UNSTABLE,
        model=continuous_model or model,
        design_model=model,
        controller=StateFeedback(K),
        solver=solver,
        x0=x0,
        requested_s_poles=s_poles,
        requested_poles=np.asarray(target, complex),
        closed_loop_eigenvalues=cl,
        robustness_converged=robust_converged,
        controllability_condition=cond,
    )
