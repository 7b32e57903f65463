"""Lyapunov-Metzler switched H2 state feedback (seed 002, section 3).

A plant ``x' = A x + B u`` with ``N`` conflicting outputs ``z_i = E_i x + F_i u``
is controlled by ``u = -K_sigma x`` with the switching rule
``sigma(x) = argmin_i x' P_i x`` (eqs. (54), (75)); the design guarantees the
H2 cost from ``x0`` below ``min_i x0' P_i x0``.

With a sampling period the plant and the costs are discretized exactly
(Theorem 2, eqs. (59)-(64), :mod:`synth.sampling`) and Theorem 3 is solved on
the factors ``(E_di, F_di)`` of the sampled costs; without one, Theorem 1 is
solved in continuous time.  The Metzler matrix is searched on a grid
(:mod:`synth.synthesis.metzler`, evaluated by :mod:`synth.synthesis.grid`) or by
the search of :mod:`synth.synthesis.search`.  Points are evaluated by the
coupled Riccati equations (default) or the SDPs; the chosen point is certified
by the a-posteriori P-form check with the design's margin (and, when asked,
cross-checked by the SDP of its objective mode: ``cross_check``).

A switched plant (:class:`~synth.linear.SwitchedModel`: ``x' = A_i x + B_i u`` in
mode ``i``) is designed the same way with each mode's own ``(A_i, B_i)``: its own
exact discretization and sampled cost, single-mode solution, balancing and
closed-loop rate.  A switched plant without input (``m = 0``) is stabilized by
the switching rule alone (Geromel and Colaneri 2006, ``docs/references.md``): the
conditions are the Lyapunov-Metzler inequalities without ``Y_i``, at a fixed
``Pi`` coupled Lyapunov equations, and the gains are empty ``(0, n)`` matrices.
"""

from __future__ import annotations

import builtins
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from synth import parallel, tolerances
from synth.certificates.lyapunov_metzler import (
    LyapunovMetzlerCertificate,
    design_margin_rate,
    mode_closed_loops,
    plant_matrices,
)
from synth.certificates.riccati import open_loop_solution as open_loop_solution
from synth.certificates.riccati import single_mode_solution, single_mode_solutions, stable_alone
from synth.controllers.state_feedback import BudgetedSwitchedFeedback, SwitchedStateFeedback
from synth.errors import ArgumentError, SolverError
from synth.linear import LinearModel, SwitchedModel, as_model, discounted, sym
from synth.problems import coupled_riccati as crmod
from synth.problems import lyapunov_metzler as lmp
from synth.problems.lmi_check import LMICheck, check_lm_h2_lmi, closed_loop_rate
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis import grid as gridmod
from synth.synthesis import search as searchmod
from synth.synthesis.lqr import check_discount
from synth.synthesis.metzler import metzler_grid
from synth.synthesis.result import INFEASIBLE, OPTIMAL, Design

#: What computed the switched design.
SOLVER_NAME = "cvxpy/CLARABEL"
#: What computed it with the Riccati evaluator (the SDP cross-checks the chosen point).
RICCATI_SOLVER_NAME = "coupled Riccati (numpy/scipy)"
#: ... appended when the chosen point is also solved by the SDP (``cross_check=True``).
CROSS_CHECK_NAME = ", cross-checked by cvxpy/CLARABEL"
#: Candidates (least cost first) tried for the final certified design, at most (each a Riccati
#: solve and the P-form check, about a millisecond; every feasible point of a grid is one).
FINAL_CANDIDATES = 100_000


@dataclass(frozen=True, eq=False, kw_only=True)
class SwitchedH2Design(Design):
    """A Lyapunov-Metzler switched H2 design (:func:`lm_h2`).

    Attributes
    ----------
    costs : tuple of QuadraticCost
        Per mode, the stage cost on ``design_model``'s time base (the exact sampled cost
        of each output for a sampled design).
    continuous_costs : tuple of QuadraticCost
        The same costs in continuous time.
    factors : tuple of (ndarray, ndarray)
        The ``(E_i, F_i)`` the LMIs were written with (``(E_di, F_di)`` when sampled).
    per_mode : tuple of (float or None)
        Single-mode optimal H2 cost of each mode from ``x0`` (Riccati; ``None`` if the mode
        has no stabilizing solution).
    metzler : ndarray or None
        The chosen ``Pi`` (``None`` when infeasible).
    grid : GridResult or None
        The evaluated grid and its outcome (``None`` when searched).
    formulation : str
    margin : float
        The margin ``delta`` of the strict inequalities.
    search : SearchResult or None
        The search and its evaluations (``None`` when a grid was evaluated).
    evaluator : {"riccati", "sdp"}
        How points were evaluated.
    margin_rate : float or None
        The closed-loop rate the margin is relative to
        (:func:`synth.problems.lmi_check.margin_rate`).
    best_evaluator : {"riccati", "sdp"} or None
        What produced the chosen design's ``P_i, K_i``.
    cross_check : dict or None
        The SDP of the objective mode at the chosen point, when the design came from
        the Riccati equations: ``{"status", "cost", "relative_difference"}`` (the SDP's
        optimum over the Riccati infimum, minus 1).
    check : LMICheck or None
        The a-posteriori check of the chosen design.
    objective_mode : int or None
        The mode ``k`` whose problem attained the guaranteed cost.
    objective_value : float or None
        Its optimal value ``q_k``.
    S, Y : tuple of ndarray
        The solution ``S_i, Y_i`` at the chosen point.
    best_status : str or None
        Solver status of the final solve.
    best_refined : bool
        Whether it needed the re-solve in its own coordinates.
    solver_path : str
        How the solves reached Clarabel: ``"direct"``, or ``"cvxpy"`` with the reason
        (:mod:`synth.problems.cvxpy_bridge`).
    total_time : float
        Seconds of the whole design.
    closed_loop : tuple of float
        Per mode, the closed loop of the chosen gain alone on that mode's plant
        (:func:`mode_closed_loops`): the spectral radius ``max |eig(Ad_i - Bd_i K_i)|``
        on a discrete-time design model, the spectral abscissa
        ``max Re eig(A_i - B_i K_i)`` on a continuous-time one (empty when infeasible).
    discount : float
        ``beta`` of the discounted cost ``sum_k beta^k |z_k|^2`` (1: none).  The costs,
        ``per_mode``, ``check``, ``S``, ``Y`` and the guarantee are those of the scaled modes
        ``(sqrt(beta) A_i, sqrt(beta) B_i)`` (:func:`synth.synthesis.lqr.discounted`);
        ``model``, ``design_model`` and ``closed_loop`` are the plant's own.
    outputs : tuple of (ndarray, ndarray)
        The outputs ``(E_i, F_i)`` as given to :func:`lm_h2` (continuous time, or those of a plant
        given in discrete time; ``F_i`` with no columns without input), validated.
    given_metzler : ndarray or None
        The Metzler matrix given to :func:`lm_h2` (``metzler=``), kept when it is infeasible;
        ``None`` when a grid or a search chose it.
    certificate : LyapunovMetzlerCertificate or None
        What the design certifies (:mod:`synth.certificates.lyapunov_metzler`; ``None`` when
        infeasible): it writes the artifact's ``certificates`` entry and re-checks itself against a
        model and its cost factors.  It keeps the argmin law's ``P_i``, ``K_i`` whatever rule the
        controller runs them under.
    """

    costs: tuple[QuadraticCost, ...]
    continuous_costs: tuple[QuadraticCost, ...]
    factors: tuple[tuple[np.ndarray, np.ndarray], ...]
    per_mode: tuple[float | None, ...]
    metzler: np.ndarray | None
    grid: gridmod.GridResult | None
    formulation: str
    margin: float
    search: searchmod.SearchResult | None = None
    evaluator: str = "riccati"
    margin_rate: float | None = None
    best_evaluator: str | None = None
    cross_check: dict | None = None
    check: LMICheck | None = None
    objective_mode: int | None = None
    objective_value: float | None = None
    S: tuple[np.ndarray, ...] = ()
    Y: tuple[np.ndarray, ...] = ()
    best_status: str | None = None
    best_refined: bool = False
    solver_path: str = "direct"
    total_time: float = 0.0
    closed_loop: tuple[float, ...] = ()
    discount: float = 1.0
    outputs: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
    given_metzler: np.ndarray | None = None
    certificate: LyapunovMetzlerCertificate | None = None

    @property
    def stable_alone(self) -> tuple[bool, ...]:
        """Per mode: its gain alone stabilizes its plant (``closed_loop`` inside the stability region)."""
        return tuple(stable_alone(v, discrete=self.time.discrete) for v in self.closed_loop)


def _certificate(d: SwitchedH2Design, law: SwitchedStateFeedback) -> LyapunovMetzlerCertificate:
    """The certificate of a feasible design ``d`` whose argmin law (its ``P_i``, ``K_i``) is ``law``."""
    chk = d.check
    return LyapunovMetzlerCertificate(
        gains=law.gains, lyapunov=law.lyapunov, metzler=d.metzler, discrete=d.time.discrete, margin=d.margin,
        margin_rate=d.margin_rate, lmi_min_eig=chk.lmi_min_eig, lmi_margin=chk.lmi_margin,
        lyapunov_min_eig=chk.lyapunov_min_eig, passed=chk.passed, closed_loop=d.closed_loop,
        stable_alone=d.stable_alone, objective_mode=d.objective_mode, objective_value=d.objective_value,
        S=d.S, Y=d.Y, evaluator=d.best_evaluator, cross_check=d.cross_check)


def lm_h2(
    model: LinearModel | SwitchedModel,
    outputs: Sequence[tuple[np.ndarray, np.ndarray]],
    x0: np.ndarray,
    *,
    period: float | None,
    step: float | None = None,
    max: float | None = None,
    search: searchmod.SearchOptions | None = None,
    evaluator: str | None = None,
    formulation: str = "compact",
    cross_check: bool = False,
    metzler: np.ndarray | None = None,
    discount: float = 1.0,
    hysteresis: float | None = None,
    execution: parallel.Execution | None = None,
) -> SwitchedH2Design:
    """Switched H2 state feedback by the Lyapunov-Metzler inequalities.

    Implements seed 002 Theorem 3 (discrete time, eqs. (73), (74) with the
    erratum ``S_j``, (75), (76)) on the exactly sampled plant when ``period``
    is given, and Theorem 1 (continuous time, eqs. (52)-(55)) otherwise.  The
    Metzler matrix is taken from a grid (``step``) or a search (``search``);
    at the chosen point the design is certified by the a-posteriori P-form
    check with the margin.

    Parameters
    ----------
    model : LinearModel, SwitchedModel or control.StateSpace
        Continuous-time plant ``(A, B)``, or a switched plant with one
        ``(A_i, B_i)`` per mode (its modes are the design's modes; ``m = 0``: the
        switching rule alone).  A discrete-time model is accepted
        with ``period=None``: the outputs are then taken as discrete-time
        outputs and the design runs on it directly.
    outputs : sequence of (E, F)
        ``N >= 2`` continuous-time outputs ``z_i = E_i x + F_i u`` (one per
        mode; ``E_i`` is ``(p_i, n)``, ``F_i`` is ``(p_i, m)``; ``N`` equal to the
        modes of a switched plant).  Without input (``m = 0``) ``F_i`` is ``(p_i, 0)``
        or ``None``.
    x0 : array_like, shape (n,)
        The initial state ``H`` of the H2 problem, not all zero.
    period : float or None
        Sampling period ``T > 0`` (the input is held), or ``None`` for a
        continuous-time design.
    step : float, optional
        Grid step of the Metzler matrix entries (discrete: in ``(0, 1]``).
    max : float, optional
        Continuous time only (required there): the largest rate ``pi_ji``, of the
        grid or of the search.
    search : SearchOptions, optional
        Search the Metzler matrix (:mod:`synth.synthesis.search`) instead of a
        grid.  With neither ``step`` nor ``search``, three modes or more are
        searched with the default options.
    evaluator : {"riccati", "sdp"}, optional
        How each Metzler matrix is evaluated (:mod:`synth.synthesis.grid`):
        coupled Riccati equations with a per-point SDP fallback (the default), or the
        SDPs (the default for ``formulation="text"``, an SDP-only variant).
    formulation : {"compact", "printed", "text"}
        See :mod:`synth.problems.lyapunov_metzler`.  ``"compact"`` and
        ``"printed"`` give the same optimum; ``"text"`` is the seed's
        misprinted (74) (conservative; SDP evaluator only).
    cross_check : bool
        With the Riccati evaluator, also solve the SDP of the objective mode at the
        chosen point and record it against the Riccati value (``cross_check`` of the
        result; it imports and compiles cvxpy, which a Riccati design otherwise does
        not need).  The design is certified by the a-posteriori check either way.
    metzler : ndarray, shape (N, N), optional
        A given Metzler matrix (a Markov-jump system's transition matrix, ``pi_ji`` from mode
        ``i`` to ``j``: discrete time, entries >= 0 and columns summing to 1; continuous time,
        rates): no grid and no search, the design at that point (the coupled Riccati
        equations of a Markov-jump linear system, certified like a grid's best point);
        ``"infeasible"`` when the point has a certificate of infeasibility.
    discount : float
        ``beta`` in ``(0, 1]`` of the discounted cost ``sum_k beta^k |z_k|^2`` (a Markov-jump
        problem in QuantEcon's ``LQMarkov(..., beta=beta)`` form), for a model given in discrete time
        (``period=None``).  The design runs on the scaled modes ``(sqrt(beta) A_i, sqrt(beta) B_i)``,
        whose undiscounted cost is the discounted one; the gains and the rule are those of the plant
        (the argmin of ``x'P_i x`` is the same along ``x_k`` and ``beta^(k/2) x_k``), and the guarantee
        bounds the discounted cost.  The plant's own loop need not converge (a constant state).
    hysteresis : float, optional
        ``eta >= 0``: the controller is the budgeted rule with hysteresis
        (:class:`~synth.controllers.state_feedback.BudgetedSwitchedFeedback`, on the design's
        sampled outputs) instead of the argmin rule, with the same guarantee; a discrete-time
        design only (it acts at the samples).
    execution : synth.parallel.Execution, optional
        How the grid or the search runs (``None``: :func:`synth.parallel.current`, by default
        all cores for a big grid, in this process otherwise).

    Returns
    -------
    SwitchedH2Design
        ``method="lm-h2"``; ``status`` ``"optimal"`` or ``"infeasible"`` (no
        certified point).  ``controller`` is a
        :class:`~synth.controllers.state_feedback.SwitchedStateFeedback` with
        gains ``K_i`` (``u = -K_i x``) and ``P_i``; ``guaranteed = min_i x0' P_i x0``;
        ``per_mode[i]`` the single-mode optimal H2 cost from ``x0``; ``metzler``
        the chosen ``Pi``; ``grid`` or ``search``; ``check`` the a-posteriori
        check (:func:`synth.problems.lmi_check.check_lm_h2_lmi`) of the chosen
        design, with the design's margin.

    Raises
    ------
    ArgumentError
        Fewer than two outputs (or not one per mode of a switched plant), sizes that do
        not match the plant, ``x0`` of the wrong length or zero, a bad grid step / ``max``, neither or both of
        ``step`` and ``search`` (two modes), bad search options, or, in continuous
        time, a singular ``F_i'F_i`` (cheap control), naming the argument.

    Notes
    -----
    The margin of the strict inequalities is ``MARGIN`` times the energy decay
    rate of the slowest single-mode H2 closed loop
    (:func:`synth.problems.lmi_check.margin_rate`), so it costs a relative
    ``O(MARGIN)`` of the guaranteed cost on any plant.  With the Riccati
    evaluator the chosen design is the stabilizing solution ``P+`` at the chosen
    ``Pi`` (the infimum of every mode's cost at once; made strictly feasible
    with :meth:`~synth.problems.coupled_riccati.CoupledRiccati.strict_lyapunov`
    if it is too close to singular for the check); if it fails the check the SDP
    of its objective mode is solved there, and failing that the next best point
    is tried.  With the SDP evaluator only the Lyapunov matrix ``P_k`` of the
    mode ``k`` attaining the minimum is pinned by the cost; the other modes'
    ``S_j, Y_j`` are any feasible completion (the interior-point solver returns
    a central one).  Every point's cost is certified (module
    :mod:`synth.synthesis.grid`): narrow SDP misses are re-solved in their own
    coordinates, the others are unresolved points.  Each mode's SDP is solved in
    the coordinates of its single-mode Riccati solution
    (:func:`synth.problems.lyapunov_metzler.lm_data`, ``balance``), which changes
    only the conditioning.
    """
    t_start = time.perf_counter()
    model = as_model(model, switched=True)
    if evaluator is None:
        evaluator = "sdp" if formulation == "text" else "riccati"
    if evaluator not in gridmod.EVALUATORS:
        raise ArgumentError(f"expected one of {gridmod.EVALUATORS}, found {evaluator!r}", argument="evaluator")
    if evaluator == "riccati" and formulation == "text":
        raise ArgumentError("the 'text' variant of (74) is an SDP formulation: use evaluator='sdp'",
                            argument="formulation")
    outputs = list(outputs)
    N = len(outputs)
    if step is not None and search is not None:
        raise ArgumentError("expected a grid step or search options, not both", argument="search")
    if metzler is not None and (step is not None or search is not None):
        raise ArgumentError("a given Metzler matrix is the design's point: no grid step or search options",
                            argument="metzler")
    if hysteresis is not None:
        if isinstance(hysteresis, bool) or not isinstance(hysteresis, (int, float)) or not 0 <= hysteresis < np.inf:
            raise ArgumentError(f"expected a hysteresis >= 0, found {hysteresis!r}", argument="hysteresis")
        if period is None and not model.is_discrete:
            raise ArgumentError("the hysteresis rule acts at sampling instants (its budget loses each sample's "
                                "cost): give a period, or a model in discrete time", argument="hysteresis")
    beta = check_discount(discount, model)
    if beta != 1.0 and not model.is_discrete:
        raise ArgumentError("expected a plant given in discrete time for a discount factor (a sampled design "
                            "discounts per sample of a continuous plant: not supported)", argument="discount")
    plant, model = model, discounted(model, beta)
    pd = problem_data(model, outputs, x0, period=period)
    if metzler is not None:
        pass
    elif step is None and search is None:
        if N == 2:
            raise ArgumentError("expected a grid step or search options (two modes have no default)",
                                argument="step")
        search = searchmod.SearchOptions()
    if search is not None:
        searchmod.check_options(search)
    continuous, design_model, discrete = pd.model, pd.design_model, pd.data.discrete
    costs, ccosts, factors, per_mode, rate, data = pd.costs, pd.continuous_costs, pd.factors, pd.per_mode, \
        pd.rate, pd.data
    x0v = data.x0

    res = found = None
    if metzler is not None:
        # the Markov-jump design at a given transition matrix: one point, by the coupled Riccati
        # equations (or the SDPs), certified below as a grid's best point is
        try:
            Pi = np.array(metzler, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentError(f"expected a {N} x {N} matrix of numbers, found {metzler!r:.60}",
                                argument="metzler") from None
        if Pi.shape != (N, N):
            raise ArgumentError(f"expected a {N} x {N} Metzler matrix (one row and column per mode), found shape "
                                f"{Pi.shape}", argument="metzler")
        ev = gridmod.evaluate_point(data, formulation, evaluator, Pi)  # checks its class (argument Pi)
        if ev.status == gridmod.UNRESOLVED:
            raise SolverError(f"the given Metzler matrix could be neither certified nor refuted ({ev.detail})")
        candidates = [ev] if ev.status == gridmod.FEASIBLE else []
        solver_path = "direct"
    elif search is None:
        grid = metzler_grid(N, discrete=discrete, step=step, max=max)
        res = gridmod.solve_grid(data, grid, formulation=formulation, evaluator=evaluator, execution=execution)
        candidates = _grid_candidates(res)
        solver_path = res.solver_path
    else:
        found = searchmod.search_metzler(data, max=max, options=search, evaluator=evaluator,
                                         formulation=formulation, execution=execution)
        candidates = [found.evaluations[k] for k in found.ranked()]
        solver_path = found.solver_path
    if beta != 1.0:  # the design ran on the scaled modes; the artifact and the simulator see the plant
        continuous = design_model = plant
    common = {"method": "lm-h2", "model": continuous, "design_model": design_model, "costs": costs,
              "continuous_costs": ccosts, "factors": tuple((np.asarray(E), np.asarray(F)) for E, F in factors),
              "per_mode": per_mode, "grid": res, "search": found, "x0": x0v, "formulation": formulation,
              "margin": data.margin, "margin_rate": rate, "evaluator": evaluator, "discount": beta,
              "outputs": pd.outputs, "given_metzler": None if metzler is None else Pi.copy(),
              "solver": (RICCATI_SOLVER_NAME + (CROSS_CHECK_NAME if cross_check else "")
                         if evaluator == "riccati" else SOLVER_NAME)}
    final = None
    for ev in candidates[:FINAL_CANDIDATES]:
        final = _certified(data, formulation, ev, pd.design_model, factors, x0v, discrete,
                           cross=cross_check and evaluator == "riccati")
        if final is not None:
            break
    if final is None:
        if candidates:
            raise SolverError(f"no evaluated Metzler matrix could be certified again by the a-posteriori check "
                              f"(tried {'all ' if len(candidates) <= FINAL_CANDIDATES else 'the best '}"
                              f"{min(len(candidates), FINAL_CANDIDATES)})")
        return SwitchedH2Design(status=INFEASIBLE, controller=None, metzler=None,
                                solver_path=solver_path, total_time=time.perf_counter() - t_start, **common)
    loops = mode_closed_loops(design_model, final["controller"].gains)
    law = final["controller"]
    if hysteresis is not None:
        final["controller"] = BudgetedSwitchedFeedback(law.gains, law.lyapunov, common["factors"],
                                                       hysteresis=float(hysteresis))
    d = SwitchedH2Design(status=OPTIMAL, solver_path=solver_path, total_time=time.perf_counter() - t_start,
                         closed_loop=loops, **final, **common)
    return replace(d, certificate=_certificate(d, law))


@dataclass(frozen=True, eq=False)
class ProblemData:
    """What :func:`lm_h2` builds before it evaluates any Metzler matrix (:func:`problem_data`).

    Attributes
    ----------
    model, design_model : LinearModel or SwitchedModel
        The continuous-time plant and the model the design runs on (its exact discretization
        when sampled, mode by mode for a switched plant).
    costs, continuous_costs : tuple of QuadraticCost
        The stage costs on the design time base, and in continuous time.
    factors : list of (ndarray, ndarray)
        The ``(E_i, F_i)`` the conditions are written with (:func:`cost_factor` when sampled).
    singles : list of (P, K) or None
        The single-mode H2 solutions.
    per_mode : tuple of float or None
        ``x0' P_i x0`` of each.
    rate : float
        The closed-loop rate of the margin (:func:`synth.problems.lmi_check.margin_rate`).
    data : LMData
        The validated problem, balanced per mode, with that margin.
    outputs : tuple of (ndarray, ndarray)
        The outputs as given, validated (``F_i`` with no columns without input).
    """

    model: LinearModel | SwitchedModel
    design_model: LinearModel | SwitchedModel
    costs: tuple[QuadraticCost, ...]
    continuous_costs: tuple[QuadraticCost, ...]
    factors: list
    singles: list
    per_mode: tuple[float | None, ...]
    rate: float
    data: lmp.LMData
    outputs: tuple[tuple[np.ndarray, np.ndarray], ...] = ()


def problem_data(model: LinearModel | SwitchedModel, outputs: Sequence[tuple[np.ndarray, np.ndarray]],
                 x0: np.ndarray, *, period: float | None) -> ProblemData:
    """The sampled costs, their factors, the single-mode designs, the margin and the problem data of
    :func:`lm_h2` (same arguments), for evaluating Metzler matrices outside it (benchmarks, checks).

    Raises
    ------
    ArgumentError
        As :func:`lm_h2` for the plant, the outputs, ``x0`` and ``period``.
    """
    model = as_model(model, switched=True)
    outputs = _outputs(model, outputs)
    if model.is_discrete:
        if period is not None and abs(float(period) - model.period) > 1e-12 * model.period:
            raise ArgumentError(f"the model is already sampled with period {model.period:g}; "
                                f"found period {period}", argument="period")
        continuous, design_model, discrete = model, model, True
    else:
        continuous = model
        discrete = period is not None
        design_model = discretize(model, period) if discrete else model
    # Sizes, x0 and (continuous time) F_i'F_i > 0, checked on the given outputs.
    A, B = plant_matrices(continuous)
    checked = lmp.lm_data(A, B, outputs, x0, discrete=discrete or model.is_discrete)
    x0v = checked.x0
    ccosts = tuple(_output_cost(E, F, i) for i, (E, F) in enumerate(zip(checked.E, checked.F)))
    if discrete and not model.is_discrete:
        switched = isinstance(model, SwitchedModel)
        costs = tuple(discretize_cost(model, c, design_model.period, mode=i if switched else None)
                      for i, c in enumerate(ccosts))
        factors = [cost_factor(c) for c in costs]
    else:
        costs = ccosts
        factors = list(zip(checked.E, checked.F))
    singles = single_mode_solutions(design_model, costs)
    riccati = [None if sm is None else sm[0] for sm in singles]
    per_mode = tuple(None if P is None else float(x0v @ P @ x0v) for P in riccati)
    rate = design_margin_rate(design_model, singles)
    if discrete and not model.is_discrete:
        _check_period_resolves(design_model, singles, design_model.period)
    # Each mode is solved in the coordinates of its own Riccati solution (conditioning only).
    balance = riccati if any(P is not None for P in riccati) else None
    data = lmp.lm_data(design_model, None, factors, x0v, balance=balance, rate=rate)
    given = tuple((np.asarray(E, float), np.asarray(F, float)) for E, F in zip(checked.E, checked.F))
    return ProblemData(continuous, design_model, costs, ccosts, factors, singles, per_mode, rate, data, given)


def _outputs(model: LinearModel | SwitchedModel, outputs) -> list:
    """The outputs as a list; one per mode of a switched plant; ``(E, None)`` without input: ``F`` empty."""
    outputs = list(outputs)
    if isinstance(model, SwitchedModel) and len(outputs) != model.modes:
        raise ArgumentError(f"expected one output per mode of the switched plant ({model.modes}), found "
                            f"{len(outputs)}", argument="outputs")
    if model.m == 0:
        out = []
        for pair in outputs:
            try:
                E, F = pair
            except (TypeError, ValueError):
                out.append(pair)  # lm_data names the malformed entry
                continue
            if F is None:
                E = np.asarray(E, float)
                F = np.zeros((E.shape[0] if E.ndim == 2 else 1, 0))
            out.append((E, F))
        outputs = out
    return outputs


def _output_cost(E: np.ndarray, F: np.ndarray, i: int) -> QuadraticCost:
    """``QuadraticCost.from_output`` of output ``i``, its errors naming ``outputs[i].E`` / ``.F``."""
    try:
        return QuadraticCost.from_output(E, F)
    except ArgumentError as exc:
        raise ArgumentError(exc.detail, argument=f"outputs[{i}].{exc.argument or 'E'}") from None


def _check_period_resolves(model: LinearModel | SwitchedModel, singles: Sequence, period: float) -> None:
    """Refuse a sampling period so short that no mode's optimal loop decays measurably in a period
    (:func:`check_period_resolves` on the modes of ``model`` and their single-mode solutions)."""
    A, B = plant_matrices(model)
    N = len(singles)
    As = A if isinstance(A, list) else [A] * N
    Bs = B if isinstance(B, list) else [B] * N
    check_period_resolves([(Ai, Bi, None if s is None else s[1]) for Ai, Bi, s in zip(As, Bs, singles)], period)


def check_period_resolves(loops: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray | None]], period: float) -> None:
    """Refuse a sampling period so short that no loop decays measurably in a period.

    The strict inequalities ask ``x' P x`` to decay by the margin in every period; when the fastest
    of the given closed loops ``(Ad_i, Bd_i, K_i)`` (each mode's, or each network member's, optimal
    single-mode loop) decays by less than :data:`synth.tolerances.LM_STEP_RESOLUTION` of it per
    period (a period some seven decades below the closed loop's time constant), that decay is at the
    rounding level of the check and no point can be certified.  Loops without a gain (``K_i``
    ``None``: no stabilizing single-mode solution, a plant stabilized by switching alone) are not
    judged.

    Raises
    ------
    ArgumentError
        Naming ``period``, with the shortest period the fastest loop resolves.
    """
    rates = [closed_loop_rate(Ai, Bi, [K], discrete=True) for Ai, Bi, K in loops if K is not None]
    rates = [r for r in rates if r is not None]
    if not rates:
        return
    best = max(rates)
    if best < tolerances.LM_STEP_RESOLUTION:
        # the decay per period grows linearly with a short period: best / period per second
        shortest = tolerances.LM_STEP_RESOLUTION * period / best
        raise ArgumentError(
            f"the sampling period {period:g} s is too short for a sampled switched design: the fastest "
            f"single-mode closed loop loses only {best:.2g} of x'Px per period, below the "
            f"{tolerances.LM_STEP_RESOLUTION:g} the strict LMIs can resolve in double precision; use a "
            f"period of at least {shortest:.2g} s (this plant's closed loop), or design in continuous time",
            argument="period")


def _grid_candidates(res: gridmod.GridResult) -> list[gridmod.PointEvaluation]:
    """The grid's feasible points as evaluations, least cost first."""
    order = [int(k) for k in np.argsort(np.where(np.isfinite(res.costs), res.costs, np.inf), kind="stable")
             if np.isfinite(res.costs[k])]
    out = []
    for k in order:
        st = res.status[k] if res.status is not None else gridmod.FEASIBLE
        by = res.evaluated_by[k] if res.evaluated_by is not None else "sdp"
        out.append(gridmod.PointEvaluation(res.grid.points[k], res.mode_costs[k], st, by))
    return out


def _certified(data: lmp.LMData, formulation: str, ev: gridmod.PointEvaluation,
               design_model: LinearModel | SwitchedModel,
               factors, x0v: np.ndarray, discrete: bool, *, cross: bool) -> dict | None:
    """The design at one evaluated point, certified by the P-form check (see :func:`lm_h2`), or ``None``."""
    Pi = np.asarray(ev.metzler, float)
    k = ev.objective_mode

    def check(gains, lyap):
        return check_lm_h2_lmi(np.array(data.A), np.array(data.B), factors, gains, lyap, Pi, discrete=discrete,
                               x0=x0v, margin=data.margin)

    if ev.evaluator == "riccati":
        r = gridmod.riccati_problem(data).solve(Pi, x0=x0v, start=ev.gains or None)
        if r.status == crmod.FEASIBLE:
            lyap = [sym(P) for P in r.P]
            gains = [np.asarray(K, float) for K in r.K]
            chk = check(gains, lyap)
            if not chk.passed:
                lyap = _strict(r, x0v)
                chk = check(gains, lyap) if lyap is not None else None
            if discrete and (chk is None or not chk.passed):
                # A mode whose cost does not see some directions (a rank-one loss next to an
                # uncontrollable constant state) has a Riccati P_i singular there, and the small strict
                # lift may stay below the check's P > 0 floor: the Lyapunov lift of a network's
                # held input raises every P_i to the floor at a cost of order the floor.
                lifted = _lifted(data, factors, gains, [sym(P) for P in r.P], Pi, x0v)
                if lifted is not None:
                    lyap, chk = lifted, check(gains, lifted)
            if chk is not None and chk.passed:
                k = int(r.objective_mode)
                S = tuple(np.linalg.inv(P) for P in lyap)
                Y = tuple(-(K @ Sk) for K, Sk in zip(gains, S))
                out = {"controller": SwitchedStateFeedback(tuple(gains), tuple(lyap)),
                       "guaranteed": builtins.min(float(x0v @ P @ x0v) for P in lyap), "metzler": Pi.copy(),
                       "check": chk, "objective_mode": k, "objective_value": float(r.costs[k]), "S": S, "Y": Y,
                       "best_status": "converged", "best_refined": False, "best_evaluator": "riccati"}
                if cross:
                    out["cross_check"] = gridmod.sdp_cross_check(data, formulation, Pi, k, float(r.costs[k]))
                return out
    if k is None:
        return None
    found = gridmod.sdp_design(data, formulation, Pi, k, check)
    if found is None:
        return None
    outc, gains, lyap, chk = found
    sol = outc.solution
    return {"controller": SwitchedStateFeedback(tuple(gains), tuple(lyap)),
            "guaranteed": builtins.min(float(x0v @ P @ x0v) for P in lyap), "metzler": Pi.copy(), "check": chk,
            "objective_mode": int(k), "objective_value": float(sol.cost), "S": tuple(sol.S), "Y": tuple(sol.Y),
            "best_status": sol.status, "best_refined": outc.refined, "best_evaluator": "sdp"}


def _lifted(data: lmp.LMData, factors, gains, lyap, Pi: np.ndarray, x0v: np.ndarray) -> list[np.ndarray] | None:
    """The Lyapunov lift (:func:`synth.synthesis.schedules.lift_certificate`) of singular discrete
    ``P_i``, or ``None`` when it does not pass its own targets."""
    from synth.synthesis import schedules as sc

    try:
        lift = sc.lift_certificate(np.array(data.A), np.array(data.B), factors, gains, lyap, Pi,
                                   method="lyapunov", x0=x0v)
    except (ArgumentError, SolverError, np.linalg.LinAlgError):
        return None
    return list(lift.lyapunov) if lift.passed else None


def _strict(r: crmod.CoupledRiccati, x0v: np.ndarray) -> list[np.ndarray] | None:
    """``P + c (strict_lyapunov(1) - P)``: strictly feasible, ``c`` raising no cost by more than
    :data:`synth.tolerances.STRICT_LYAPUNOV` relative (the Riccati ``P`` meet the margin with equality)."""
    try:
        one = r.strict_lyapunov(1.0)
    except (ArgumentError, SolverError):
        return None
    add = [sym(S1) - sym(P) for S1, P in zip(one, r.P)]
    grow = max(float(x0v @ A @ x0v) for A in add)
    if not (np.isfinite(grow) and grow > 0):
        return None
    c = tolerances.STRICT_LYAPUNOV * float(r.guaranteed) / grow
    return [sym(P) + c * A for P, A in zip(r.P, add)]


def cost_factor(cost: QuadraticCost) -> tuple[np.ndarray, np.ndarray]:
    """A factor ``(E_d, F_d)`` of a sampled cost with ``[E_d F_d]'[E_d F_d] = W`` that loses no direction
    the cost weighs (seed 002 eq. (70)).

    :meth:`~synth.sampling.QuadraticCost.factor` trims the eigenvalues of ``W``
    below ``PSD_RANK`` times the largest; on a plant in badly scaled coordinates
    (states of 1e3 next to states of 1e-3) that drops directions the cost does
    weigh, and the design then bounds a different, smaller cost.  When the plain
    factor misses ``W`` by more than ``PSD_RANK`` in the Jacobi-scaled metric
    (``W_ij / sqrt(W_ii W_jj)``), the factor is taken in those coordinates instead
    (trimming there is invariant to a diagonal scaling of the states).  The IP02 cost
    keeps its plain factor (seed 002 eqs. (68)-(69)).
    """
    E, F = cost.factor()
    W = cost.W
    s = np.sqrt(np.clip(np.diag(W), 0.0, None))
    s = np.where(s > 0, s, 1.0)
    L = np.hstack([E, F])
    miss = np.abs((W - L.T @ L) / s[:, None] / s[None, :]).max()
    if miss <= tolerances.PSD_RANK:
        return E, F
    Ws = W / s[:, None] / s[None, :]
    lam, V = np.linalg.eigh(0.5 * (Ws + Ws.T))
    order = np.argsort(lam)[::-1]
    lam, V = lam[order], V[:, order]
    keep = lam > tolerances.PSD_RANK * max(lam[0], 0.0)
    if not keep.any():
        keep[0] = True
    L = (np.sqrt(np.clip(lam[keep], 0.0, None))[:, None] * V[:, keep].T) * s[None, :]
    return L[:, :cost.n], L[:, cost.n:]


def single_mode_riccati(model: LinearModel, cost: QuadraticCost) -> np.ndarray | None:
    """Stabilizing Riccati solution of the single-mode H2 (LQR) problem, or ``None``.

    ``x0' P x0`` is the optimal H2 cost of the mode on its own (the seed's
    (78), (79)); a mode without a stabilizing solution has no single-mode cost.
    """
    sol = single_mode_solution(model, cost)
    return None if sol is None else sol[0]


