"""Linear-quadratic regulator, continuous or discrete from the model's time base.

Minimizes ``integral (x'Qx + u'Ru + 2x'Nu) dt`` (continuous) or
``sum_k [x_k; u_k]' W [x_k; u_k]`` (discrete) with ``u = -K x``; seed 000
eqs. (C.2)-(C.4) for the continuous case.  A sampled design passes the
exactly discretized cost of :func:`synth.sampling.discretize_cost`, so the
discrete optimum equals the continuous integral under a held input.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from synth.controllers.state_feedback import StateFeedback
from synth.errors import ArgumentError, DimensionError
from synth.linear import LinearModel, as_model, discounted
from synth.sampling import QuadraticCost, require_input_weight
from synth.synthesis.result import OPTIMAL, UNSTABLE, Design

#: Costs whose largest weight lies outside this range are solved scaled to a unit weight.
RICCATI_SCALE_RANGE = (1e-50, 1e50)


@dataclass(frozen=True, eq=False, kw_only=True)
class LQRDesign(Design):
    """An LQR design (:func:`lqr`).

    Attributes
    ----------
    cost : QuadraticCost
        The stage cost minimized, on ``design_model``'s time base (the exact sampled cost
        for a sampled design).
    continuous_cost : QuadraticCost
        The same cost in continuous time (before sampling); ``cost`` itself otherwise.
    P : ndarray
        The stabilizing Riccati solution; ``guaranteed = x0' P x0``.
    riccati_residual : float
        Relative residual of the Riccati equation at ``P`` (:func:`riccati_residual`).
    closed_loop_eigenvalues : ndarray of complex
        Eigenvalues of ``A - B K`` on the design time base.
    discount : float
        ``beta`` of the discounted cost ``sum_k beta^k [x_k; u_k]' W [x_k; u_k]`` (1: none); ``P`` is
        then the value function of the discounted problem, the Riccati solution of
        ``(sqrt(beta) A, sqrt(beta) B)``.
    """

    cost: QuadraticCost
    continuous_cost: QuadraticCost
    P: np.ndarray
    riccati_residual: float
    closed_loop_eigenvalues: np.ndarray
    discount: float = 1.0


def require_stabilizable(model: LinearModel, *, what: str = "plant") -> None:
    """Raise :class:`~synth.errors.ArgumentError` (argument ``model``) naming the unstable
    uncontrollable eigenvalues."""
    bad = model.uncontrollable_eigenvalues(unstable_only=True)
    if bad:
        region = "|z| >= 1" if model.is_discrete else "Re(s) >= 0"
        lam = ", ".join(format_complex(z) for z in bad)
        raise ArgumentError(
            f"the {what} is not stabilizable: eigenvalue {lam} ({region}) is uncontrollable "
            "(rank [A - lambda I, B] < n)",
            argument="model",
        )


def format_complex(z: complex) -> str:
    """``z`` in six significant digits, ``"1.5"`` or ``"-0.2+3j"``."""
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def riccati_residual(model: LinearModel, cost: QuadraticCost, P: np.ndarray) -> float:
    """Relative residual of the algebraic Riccati equation at ``P``.

    Continuous: ``A'P + PA - (PB + N) R^{-1} (B'P + N') + Q`` (seed 000 eq. (C.4)).
    Discrete: ``A'PA - P - (A'PB + N)(R + B'PB)^{-1}(B'PA + N') + Q``.
    Divided by the sum of the norms of the equation's terms, so that the figure measures the
    cancellation, whatever the scale of the plant or of the weights (a plant with entries of
    ``1e10`` has terms of ``1e10 ||P||`` that cancel to rounding).
    """
    A, B = model.A, model.B
    Q, R, N = cost.Q, cost.R, cost.N
    with np.errstate(all="ignore"):
        if model.is_discrete:
            G = R + B.T @ P @ B
            H = A.T @ P @ B + N
            quad = H @ np.linalg.solve(G, H.T)
            terms = (A.T @ P @ A, P, quad, Q)
            res = terms[0] - P - quad + Q
        else:
            H = P @ B + N
            quad = H @ np.linalg.solve(R, H.T)
            terms = (A.T @ P, P @ A, quad, Q)
            res = terms[0] + terms[1] - quad + Q
        scale = sum(float(np.linalg.norm(t, 2)) for t in terms)
        value = float(np.linalg.norm(res, 2) / max(scale, np.finfo(float).tiny))
    return value if np.isfinite(value) else float("inf")


def lqr_gain(model: LinearModel, cost: QuadraticCost, P: np.ndarray) -> np.ndarray:
    """Optimal gain for the Riccati solution ``P`` (``u = -K x``)."""
    A, B = model.A, model.B
    if model.is_discrete:
        return np.linalg.solve(cost.R + B.T @ P @ B, B.T @ P @ A + cost.N.T)
    return np.linalg.solve(cost.R, B.T @ P + cost.N.T)


def solve_riccati(model: LinearModel, cost: QuadraticCost) -> tuple[np.ndarray, np.ndarray]:
    """Stabilizing Riccati solution and gain, ``(P, K)``.

    Raises
    ------
    ArgumentError
        If the plant is not stabilizable (argument ``model``), ``R`` is not positive
        definite (``cost.R``), or the cost leaves an unstable mode unobservable (no
        stabilizing solution, ``cost.Q``).
    SolverError
        If scipy fails for another reason.
    """
    if cost.n != model.n or cost.m != model.m:
        raise DimensionError(
            f"expected a cost for n={model.n}, m={model.m} but found n={cost.n}, m={cost.m}", argument="cost"
        )
    require_input_weight(cost.R, cost.W, "cost.R")
    require_stabilizable(model)
    # The gain does not change when the whole cost is scaled; solving with the cost scaled to a
    # unit largest weight keeps weights near the floating-point range (or a sampled cost that
    # shrinks with the period) inside it.  P is scaled back.
    scale = float(np.abs(cost.W).max())
    unit = scale if not (RICCATI_SCALE_RANGE[0] <= scale <= RICCATI_SCALE_RANGE[1]) else 1.0
    Q, R, N = cost.Q / unit, cost.R / unit, cost.N / unit
    solver = scipy.linalg.solve_discrete_are if model.is_discrete else scipy.linalg.solve_continuous_are
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            P = solver(model.A, model.B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ArgumentError(
            "no stabilizing Riccati solution: an unstable mode of the plant is not penalized by Q "
            f"(the pair (Q - N R^-1 N', A - B R^-1 N') must be detectable); scipy said: {exc}",
            argument="cost.Q",
        ) from None
    P = 0.5 * (P + P.T)
    with np.errstate(all="ignore"):
        K = lqr_gain(model, QuadraticCost(cost.W / unit, cost.n), P)
        cl = np.linalg.eigvals(model.A - model.B @ K) if np.all(np.isfinite(K)) else np.array([np.inf])
        P = P * unit
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(K))):
        raise ArgumentError(f"the Riccati solution leaves the floating-point range (largest weight {scale:.3g}, "
                            f"plant norm {np.linalg.norm(model.A, 2):.3g}); rescale the weights or the plant's "
                            "units", argument="cost")
    if not all(model.is_stable_eigenvalue(lam, margin=0.0) for lam in cl):
        raise ArgumentError(
            "the Riccati solution does not stabilize the plant: an unstable mode is not penalized by Q "
            "(detectability fails)",
            argument="cost.Q",
        )
    return P, K


def check_discount(discount, model: LinearModel) -> float:
    """``beta`` in ``(0, 1]``, on a discrete-time model (a continuous one has no step to discount)."""
    if isinstance(discount, bool) or not isinstance(discount, (int, float)) or not 0.0 < float(discount) <= 1.0:
        raise ArgumentError(f"expected a discount factor in (0, 1] but found {discount!r}", argument="discount")
    if float(discount) != 1.0 and not model.is_discrete:
        raise ArgumentError("expected a discrete-time design for a discount factor (a sampling period, or a plant "
                            "given in discrete time) but found a continuous-time one", argument="discount")
    return float(discount)


def lqr(model: LinearModel, cost: QuadraticCost, *, x0: np.ndarray | None = None,
        continuous_model: LinearModel | None = None,
        continuous_cost: QuadraticCost | None = None, discount: float = 1.0) -> LQRDesign:
    """Linear-quadratic regulator ``u = -K x``.

    Parameters
    ----------
    model : LinearModel or control.StateSpace
        The design model; its ``period`` decides continuous or discrete (a python-control
        system: its ``dt``, :func:`synth.linear.as_model`).
    cost : QuadraticCost
        Stage cost on the same time base (for a sampled design, the exact
        sampled cost).
    x0 : ndarray, optional
        Initial state; the guaranteed (optimal) cost is ``x0' P x0``.
    continuous_model, continuous_cost : optional
        The continuous-time model and cost a sampled design came from
        (recorded in the result).
    discount : float
        ``beta`` in ``(0, 1]`` of the cost ``sum_k beta^k [x_k; u_k]' W [x_k; u_k]`` (discrete time
        only; QuantEcon's ``LQ(..., beta=...)``).  The design is the LQR of
        ``(sqrt(beta) A, sqrt(beta) B)`` (:func:`discounted`); its closed loop ``A - B K`` need
        only have spectral radius below ``1 / sqrt(beta)``, and the status is ``"unstable"`` when it
        is not below 1.

    Returns
    -------
    LQRDesign
        ``controller.K``, the Riccati solution ``P``, its residual and the closed-loop
        eigenvalues.

    Notes
    -----
    Preconditions: ``R > 0``, ``(A, B)`` stabilizable (checked, with the
    offending eigenvalue named), and the cost detecting every unstable mode.
    """
    model = as_model(model)
    continuous_model = None if continuous_model is None else as_model(continuous_model, "continuous_model")
    beta = check_discount(discount, model)
    scaled = discounted(model, beta)
    P, K = solve_riccati(scaled, cost)
    cl = np.linalg.eigvals(model.A - model.B @ K).astype(complex)
    guaranteed = None if x0 is None else float(x0 @ P @ x0)
    name = "scipy.linalg.solve_discrete_are" if model.is_discrete else "scipy.linalg.solve_continuous_are"
    if beta != 1.0:
        name += f" on (sqrt(beta) A, sqrt(beta) B), beta = {beta:g}"
    stable = beta == 1.0 or float(np.abs(cl).max()) < 1.0
    return LQRDesign(
        method="lqr",
        status=OPTIMAL if stable else UNSTABLE,
        model=continuous_model or model,
        design_model=model,
        controller=StateFeedback(K),
        x0=x0,
        guaranteed=guaranteed,
        solver=name,
        cost=cost,
        continuous_cost=continuous_cost or cost,
        P=P,
        riccati_residual=riccati_residual(scaled, cost, P),
        closed_loop_eigenvalues=cl,
        discount=beta,
    )
