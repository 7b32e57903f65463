"""Lyapunov-Metzler switched H2 state feedback (seed 002, section 3).

A plant ``x' = A x + B u`` with ``N`` conflicting outputs ``z_i = E_i x + F_i u``
is controlled by ``u = -K_sigma x`` with the switching rule
``sigma(x) = argmin_i x' P_i x`` (eqs. (54), (75)); the design guarantees the
H2 cost from ``x0`` below ``min_i x0' P_i x0``.

With a sampling period the plant and the costs are discretized exactly
(Theorem 2, eqs. (59)-(64), :mod:`synth.sampling`) and Theorem 3 is solved on
the factors ``(E_di, F_di)`` of the sampled costs; without one, Theorem 1 is
solved in continuous time.  The Metzler matrix is searched on a grid
(:mod:`synth.synthesis.metzler`, evaluated by :mod:`synth.synthesis.grid`).
"""

from __future__ import annotations

import builtins
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synth.controllers.state_feedback import SwitchedStateFeedback
from synth.errors import ArgumentError, SolverError
from synth.linear import LinearModel
from synth.problems import lyapunov_metzler as lmp
from synth.problems.lmi_check import LMICheck, check_lm_h2_lmi
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis import grid as gridmod
from synth.synthesis.lqr import solve_riccati
from synth.synthesis.metzler import metzler_grid
from synth.synthesis.result import INFEASIBLE, OPTIMAL, Design

#: What computed the switched design.
SOLVER_NAME = "cvxpy/CLARABEL"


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
    grid : GridResult
        The searched grid and its outcome.
    formulation : str
    margin : float
        The margin ``delta`` of the strict inequalities.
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
    """

    costs: tuple[QuadraticCost, ...]
    continuous_costs: tuple[QuadraticCost, ...]
    factors: tuple[tuple[np.ndarray, np.ndarray], ...]
    per_mode: tuple[float | None, ...]
    metzler: np.ndarray | None
    grid: gridmod.GridResult
    formulation: str
    margin: float
    check: LMICheck | None = None
    objective_mode: int | None = None
    objective_value: float | None = None
    S: tuple[np.ndarray, ...] = ()
    Y: tuple[np.ndarray, ...] = ()
    best_status: str | None = None
    best_refined: bool = False
    solver_path: str = "direct"
    total_time: float = 0.0


def lm_h2(
    model: LinearModel,
    outputs: Sequence[tuple[np.ndarray, np.ndarray]],
    x0: np.ndarray,
    *,
    period: float | None,
    step: float,
    max: float | None = None,
    formulation: str = "compact",
    jobs: int | None = None,
    backend: str = "loky",
    scheduler: str | None = None,
    progress: bool | None = None,
) -> SwitchedH2Design:
    """Switched H2 state feedback by the Lyapunov-Metzler inequalities.

    Implements seed 002 Theorem 3 (discrete time, eqs. (73), (74) with the
    erratum ``S_j``, (75), (76)) on the exactly sampled plant when ``period``
    is given, and Theorem 1 (continuous time, eqs. (52)-(55)) otherwise.  The
    Metzler matrix is searched on a grid; at the best point the problem of the
    mode attaining the minimum is solved once more for ``S_i, Y_i``.

    Parameters
    ----------
    model : LinearModel
        Continuous-time plant ``(A, B)``.  A discrete-time model is accepted
        with ``period=None``: the outputs are then taken as discrete-time
        outputs and the design runs on it directly.
    outputs : sequence of (E, F)
        ``N >= 2`` continuous-time outputs ``z_i = E_i x + F_i u`` (one per
        mode; ``E_i`` is ``(p_i, n)``, ``F_i`` is ``(p_i, m)``).
    x0 : array_like, shape (n,)
        The initial state ``H`` of the H2 problem, not all zero.
    period : float or None
        Sampling period ``T > 0`` (the input is held), or ``None`` for a
        continuous-time design.
    step : float
        Grid step of the Metzler matrix entries (discrete: in ``(0, 1]``).
    max : float, optional
        Continuous time only (required there): the largest rate ``pi_ji``.
    formulation : {"compact", "printed", "text"}
        See :mod:`synth.problems.lyapunov_metzler`.  ``"compact"`` and
        ``"printed"`` give the same optimum; ``"text"`` is the seed's
        misprinted (74) (conservative).
    jobs : int, optional
        Parallel workers of the grid (default all cores; 1 in-process).
    backend : {"loky", "multiprocessing", "threading", "dask"}
    scheduler : str, optional
        Dask scheduler address, with ``backend="dask"`` (``None``: a local
        cluster).
    progress : bool, optional
        Progress line on stderr (default: on a terminal, for long grids).

    Returns
    -------
    SwitchedH2Design
        ``method="lm-h2"``; ``status`` ``"optimal"`` or ``"infeasible"`` (no
        feasible grid point).  ``controller`` is a
        :class:`~synth.controllers.state_feedback.SwitchedStateFeedback` with
        ``K_i = -Y_i S_i^{-1}`` (so that ``u = -K_i x``) and ``P_i = S_i^{-1}``;
        ``guaranteed = min_i x0' P_i x0``; ``per_mode[i]`` the single-mode
        optimal H2 cost from ``x0``; ``metzler`` the best ``Pi``; ``grid`` the
        searched grid; ``check`` the a-posteriori check
        (:func:`synth.problems.lmi_check.check_lm_h2_lmi`) of the chosen design.

    Raises
    ------
    ArgumentError
        Fewer than two outputs, sizes that do not match the plant, ``x0``
        of the wrong length or zero, a bad grid step / ``max``, or, in
        continuous time, a singular ``F_i'F_i`` (cheap control), naming the argument.

    Notes
    -----
    Only the Lyapunov matrix ``P_k`` of the mode ``k`` attaining the minimum
    (and its gain) is pinned by the cost; the other modes' ``S_j, Y_j`` are
    any feasible completion (the interior-point solver returns a central
    one), so they are not unique and match the seed's (80), (82), (83) only
    roughly.  Every grid solution is re-checked a posteriori before its cost
    counts (:func:`synth.synthesis.grid.solve_point`): narrow misses are
    re-solved in their own coordinates (``grid.refined``),
    the others are infeasible points (``grid.rejected``), as are
    points where Clarabel fails (``grid.solver_errors``).  Points ending
    ``optimal_inaccurate`` that pass the check are kept and flagged
    (``grid.inaccurate``).  Each mode is solved in the coordinates of
    its single-mode Riccati solution (:func:`synth.problems.lyapunov_metzler.lm_data`,
    ``balance``), which changes only the conditioning.
    """
    t_start = time.perf_counter()
    if not isinstance(model, LinearModel):
        raise ArgumentError(f"expected a LinearModel, found {type(model).__name__}", argument="model")
    outputs = list(outputs)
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
    checked = lmp.lm_data(continuous.A, continuous.B, outputs, x0, discrete=discrete or model.is_discrete)
    x0v = checked.x0
    ccosts = tuple(QuadraticCost.from_output(E, F) for E, F in zip(checked.E, checked.F))
    if discrete and not model.is_discrete:
        costs = tuple(discretize_cost(model, c, design_model.period) for c in ccosts)
        factors = [c.factor() for c in costs]
    else:
        costs = ccosts
        factors = list(zip(checked.E, checked.F))
    N = len(factors)

    riccati = [single_mode_riccati(design_model, c) for c in costs]
    per_mode = tuple(None if P is None else float(x0v @ P @ x0v) for P in riccati)
    # Each mode is solved in the coordinates of its own Riccati solution (conditioning only).
    balance = riccati if any(P is not None for P in riccati) else None
    data = lmp.lm_data(design_model.A, design_model.B, factors, x0v, discrete=discrete, balance=balance)

    grid = metzler_grid(N, discrete=discrete, step=step, max=max)
    res = gridmod.solve_grid(data, grid, formulation=formulation, jobs=jobs, backend=backend,
                             scheduler=scheduler, progress=progress)
    common = {"method": "lm-h2", "model": continuous, "design_model": design_model, "costs": costs,
              "continuous_costs": ccosts, "factors": tuple((np.asarray(E), np.asarray(F)) for E, F in factors),
              "per_mode": per_mode, "solver": SOLVER_NAME, "grid": res, "x0": x0v, "formulation": formulation,
              "margin": data.margin}
    if res.best is None:
        return SwitchedH2Design(status=INFEASIBLE, controller=None, metzler=None,
                                solver_path=res.solver_path, total_time=time.perf_counter() - t_start, **common)

    Pi = grid.points[res.best]
    probs, _ = gridmod.compiled_problems(data, formulation)
    out = gridmod.solve_point(data, formulation, probs[res.best_mode], Pi)
    sol = out.solution
    if not out.accepted:
        # The grid certified this very problem at this point: a different outcome now is a fault.
        raise SolverError(f"Clarabel failed to re-solve the best grid point (objective mode "
                          f"{res.best_mode + 1}): {sol.detail}")
    lyap = [_inverse_spd(S) for S in sol.S]
    gains = [-(Y @ P) for Y, P in zip(sol.Y, lyap)]
    check = check_lm_h2_lmi(design_model.A, design_model.B, factors, gains, lyap, Pi, discrete=discrete,
                            x0=x0v)
    guaranteed = builtins.min(float(x0v @ P @ x0v) for P in lyap)
    return SwitchedH2Design(
        status=OPTIMAL, controller=SwitchedStateFeedback(tuple(gains), tuple(lyap)), guaranteed=guaranteed,
        metzler=Pi.copy(), check=check, objective_mode=int(res.best_mode), objective_value=float(sol.cost),
        S=tuple(sol.S), Y=tuple(sol.Y), best_status=sol.status, best_refined=out.refined,
        solver_path=res.solver_path, total_time=time.perf_counter() - t_start, **common)


def _inverse_spd(S: np.ndarray) -> np.ndarray:
    P = np.linalg.inv(S)
    return 0.5 * (P + P.T)


def single_mode_riccati(model: LinearModel, cost: QuadraticCost) -> np.ndarray | None:
    """Stabilizing Riccati solution of the single-mode H2 (LQR) problem, or ``None``.

    ``x0' P x0`` is the optimal H2 cost of the mode on its own (the seed's
    (78), (79)); a mode without a stabilizing solution has no single-mode cost.
    """
    try:
        return solve_riccati(model, cost)[0]
    except ArgumentError:
        return None
