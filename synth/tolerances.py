"""Every numerical tolerance of synth, in one place.

Tight for closed forms (matrix exponentials, Riccati equations), looser for
interior-point SDP solutions.  A tolerance bounds a numerical error or says when
two computed numbers are the same; iteration counts, size caps and work budgets
are limits and stay with the code they limit.
"""

#: Relative residual accepted for an algebraic Riccati equation (single-mode, and the coupled
#: equations at a Metzler matrix before ``"feasible"``).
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
#: ODE integration tolerances of the simulator (and of the identification's model runs).
ODE_RTOL = 1e-10
ODE_ATOL = 1e-12
#: Relative slack between an SDP's optimal cost and a closed-form (Riccati) cost of the same
#: problem: the margin of the strict LMIs costs about MARGIN times the settling time in steps.
SDP_COST = 1e-4

# --- weights, Metzler matrices, conditioning ---------------------------------------------------

#: Smallest eigenvalue of a network member's sampled input weight R, relative to its largest weight, accepted.
INPUT_WEIGHT = 1e-12
#: Continuous time: relative floor on ``F_i'F_i`` for a mode with input (cheap control below it).
CHEAP_CONTROL = 1e-10
#: Signs and column sums of a Metzler matrix ``Pi`` accepted off their class by this much.
METZLER_STRUCTURE = 1e-9
#: Grid values of a Metzler grid closer than this (relative to the step) are merged when building the axes.
GRID_AXIS = 1e-9
#: Above this condition number of the controllability matrix the summary of a pole placement warns (Ackermann).
ILL_CONDITIONED = 1e8

# --- Lyapunov-Metzler certificates -------------------------------------------------------------

#: A grid solution failing the a-posteriori check by less than this relative margin is refined.
REFINE_WINDOW = 1e-2
#: Largest relative cost growth allowed to the strict version of the Riccati ``P_i``
#: (:meth:`~synth.problems.coupled_riccati.CoupledRiccati.strict_lyapunov`), used when the
#: ``P_i`` (which meet the margin with equality) fail the check.
STRICT_LYAPUNOV = 1e-8
#: Margin required of a switching certificate after lifting (the tolerance of ``check_lm_h2_lmi``, twice).
LIFT_TARGET = 2 * LMI_CHECK
#: Smallest eigenvalue sought of a lifted ``P``, relative to ``||P||`` (three times the check's ``PSD_RANK``).
LIFT_FLOOR = 3 * PSD_RANK

# --- coupled Riccati equations and their linear solves -----------------------------------------

#: Eigenvalues of ``G_i = B_i'X B_i + F_i'F_i`` below this times ``||B_i||^2 ||X|| + ||F_i'F_i||``
#: are dropped from its inverse (rounding noise of the sum).
GAIN_RCOND = 1e-12
#: Relative rank tolerance of the controllability decomposition (singular values of Krylov blocks).
CONTROLLABILITY_RANK = 1e-10
#: Relative floor under which a computed eigenvalue of an infeasibility certificate counts as zero (rounding).
CERTIFICATE_EIGENVALUE = 1e-12
#: Relative residual BiCGSTAB iterates to (of ``||Q||_2``, the full space).
KRYLOV_RTOL = 1e-13
#: Largest true relative residual ``||Q - T(P)|| / ||Q||`` (Frobenius) at which a Krylov
#: solution is accepted (the error is at most the condition number of ``T`` times this).
KRYLOV_ACCEPT = 1e-11
#: Relative accuracy of the ARPACK eigenvalues (the radius is reported, the certificate is ``Y``).
ARPACK = 1e-10

# --- schedules and switching sequences ---------------------------------------------------------

#: Relative change of the cost-to-go per cycle at which the periodic value iteration stops.
PERIODIC_RICCATI = 1e-13
#: Relative change of the gains at which the policy iteration of a periodic Riccati solve stops
#: (rounding: it also stops as soon as the change no longer decreases).
POLICY_ITERATION = 1e-14
#: The lifted DARE's P_0 is kept unpolished when one Riccati sweep around the cycle returns it to this
#: relative accuracy (max entry).
LIFTED_CLOSURE = 1e-12
#: Relative definiteness floor of the dominance tests of relaxed dynamic programming.
DOMINANCE = 1e-12
#: A rollout run stops when the certified cost of the rest is below this share of the cost so far.
ROLLOUT_TAIL = 1e-12
#: Search steps (and segments) shorter than this, relative to the scale, are not taken.
SEARCH_STEP = 1e-4
#: Search points closer than this (max-norm, relative to the scale) are the same point (not evaluated twice).
SAME_POINT = 1e-9

# --- simulation and export ---------------------------------------------------------------------

#: Deviation ``|x - x_eq|``, relative to its initial size, below which the quadratic forms of an
#: argmin rule are rounding noise: switches are not counted and exported modes not compared there.
MODE_FLOOR = 1e-9

# --- verification: a simulated or stored number against its value again -------------------------

#: Simulated cost of an unsaturated linear LQR loop must equal x0' P x0 to this relative error.
SIMULATED_COST = 1e-6
#: Integral of z'z along the continuous plant(s) versus the discrete sum (ODE accuracy bound).
SAMPLED_COST = 1e-7
#: Relative slack of the cost bound for a continuous-time rule simulated with a fast hold.
CONTINUOUS_BOUND = 2e-2
#: A cost stored in an artifact (single-mode, Riccati-evaluated point, network reference) against the
#: same cost re-derived now (the stored factor of a sampled cost is rank-trimmed, so not bit-identical).
REDERIVED_COST = 1e-6
#: Stored closed-loop spectral radius / abscissa of each mode alone against the eigenvalues again.
CLOSED_LOOP_EIGENVALUES = 1e-9
#: The stored augmented network model against the one re-derived from the members.
NETWORK_MODEL = 1e-10
#: The certified extent [deg] of the Furuta law's region of attraction must be recomputed to this (the
#: sample is seeded: it is the same).
ROA_EXTENT_DEG = 1e-6
#: (5.32) of the Furuta law re-derived: dH_d/dt + K_p z^2 on the reduced dynamics, relative to K_p z^2.
PASSIVITY = 1e-8
#: A gain entry below this times the largest entry of its gain prints as 0 (rounding of the solve).
ZERO_PRINT = 1e-9
