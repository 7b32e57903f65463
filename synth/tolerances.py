"""Every numerical tolerance of synth, in one place.

Tight for closed forms (matrix exponentials, Riccati equations), looser for
interior-point SDP solutions.
"""

#: Relative residual accepted for an algebraic Riccati equation.
RICCATI_RESIDUAL = 1e-8
#: Symmetric matrices: relative asymmetry tolerated before symmetrizing.
SYMMETRY = 1e-9
#: Relative eigenvalue floor below which a PSD matrix is called singular.
PSD_RANK = 1e-10
#: Absolute floor of eigenvalues when testing definiteness of weights.
DEFINITENESS = 1e-12
#: Tolerance for an eigenvalue being on the stability boundary.
STABILITY_MARGIN = 1e-9
#: Placed poles must come back to this relative distance.
POLE_MATCH = 1e-6
#: Margin (relative to the matrix norm) required of an LMI re-checked a posteriori.
LMI_CHECK = 1e-7
#: Relative margin of the strict Lyapunov-Metzler inequalities (``M_i >= delta P_i`` with
#: ``delta = LM_MARGIN * rate``, :func:`synth.problems.lmi_check.strict_margin`); the a-posteriori
#: check asks for ``LMI_CHECK / LM_MARGIN`` of it.
LM_MARGIN = 1e-6
#: Floor of the closed-loop rate the Lyapunov-Metzler margin is relative to, as a fraction of the
#: plant's scale (1 per step in discrete time; in continuous time the largest eigenvalue modulus of
#: the open and single-mode closed loops, at least 1): keeps the required margin above the rounding
#: level of the check on plants with very slow modes.
LM_RATE_FLOOR = 1e-4
#: Smallest per-period energy decay ``1 - rho(Ad - Bd K)^2`` of the fastest single-mode loop a
#: sampled Lyapunov-Metzler design accepts (below it the period is refused, naming it): the IP02
#: cart-pole solves and verifies at T = 1e-7 s (decay 4e-7 per period) and cannot be certified at
#: 1e-8 s (4e-8).
LM_STEP_RESOLUTION = 1e-7
#: Relative slack allowed between a simulated cost and a guaranteed bound.
COST_BOUND = 1e-6
#: ODE integration tolerances of the simulator.
ODE_RTOL = 1e-10
ODE_ATOL = 1e-12
#: Relative slack between an SDP's optimal cost and a closed-form (Riccati) cost of the same
#: problem: the margin of the strict LMIs costs about MARGIN times the settling time in steps.
SDP_COST = 1e-4
