"""Linear-quadratic regulator, continuous or discrete from the model's time base.

Minimizes ``integral (x'Qx + u'Ru + 2x'Nu) dt`` (continuous) or
``sum_k [x_k; u_k]' W [x_k; u_k]`` (discrete) with ``u = -K x``; seed 000
eqs. (C.2)-(C.4) for the continuous case.  A sampled design passes the
exactly discretized cost of :func:`synth.sampling.discretize_cost`, so the
discrete optimum equals the continuous integral under a held input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the Riccati equations and their certificate live with the checks that re-check them (numpy only);
# their names stay importable from here
from synth.certificates.riccati import RiccatiCertificate, riccati_residual, solve_riccati
from synth.certificates.riccati import format_complex as format_complex
from synth.certificates.riccati import lqr_gain as lqr_gain
from synth.certificates.riccati import require_stabilizable as require_stabilizable
from synth.controllers.state_feedback import StateFeedback
from synth.errors import ArgumentError
from synth.linear import LinearModel, as_model, discounted
from synth.sampling import QuadraticCost
from synth.synthesis.result import OPTIMAL, UNSTABLE, Design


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

    @property
    def certificate(self) -> RiccatiCertificate:
        """What the design certifies (:class:`synth.certificates.riccati.RiccatiCertificate`): it writes
        the artifact's ``certificates`` entry and re-checks itself against a model and cost."""
        return RiccatiCertificate(P=self.P, K=self.controller.K, discrete=self.design_model.is_discrete,
                                  residual=self.riccati_residual,
                                  closed_loop_eigenvalues=self.closed_loop_eigenvalues, discount=self.discount)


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
