"""Lyapunov-Metzler switched H2 state feedback as cvxpy problems (seed 002, section 3).

Pure functions of matrices: no spec, no I/O.  The Metzler matrix ``Pi`` enters
as a cvxpy :class:`~cvxpy.Parameter`, so one compiled (DPP) problem is
re-solved at every point of a grid search.

Two formulations of the same feasible set in ``(S_i, Y_i)``:

``"printed"``
    The theorems as printed, with their slack variables.  Discrete time,
    Theorem 3, eqs. (73), (74), (76)::

        [[S_i, *, *], [A_i S_i + B_i Y_i, V_i, *], [E_i S_i + F_i Y_i, 0, I]] > 0,
        V_i = J_i + J_i' - sum_j pi_ji T_ij,                                  (73)
        [[T_ij, J_i'], [J_i, S_j]] > 0                                         (74)

    with ``S_j`` (not the ``S_i`` of the text) in (74): the proof needs
    ``T_ij >= J_i' S_j^{-1} J_i`` (see ``docs/references.md``).
    Continuous time, Theorem 1, eqs. (52), (53), (55)::

        [[He{A_i S_i + B_i Y_i} + sum_{j != i} pi_ji T_ij, *], [E_i S_i + F_i Y_i, -I]] < 0,   (52)
        [[T_ij + S_i, *], [S_i, S_j]] > 0,  j != i.                                           (53)

``"compact"``
    The slacks eliminated exactly (their optimal values are
    ``J_i = (sum_j pi_ji S_j^{-1})^{-1}``, ``T_ij = J_i' S_j^{-1} J_i`` in
    discrete time and ``T_ij = S_i S_j^{-1} S_i - S_i`` in continuous time).
    Discrete time::

        (A S_i + B Y_i)' (sum_j pi_ji S_j^{-1}) (A S_i + B Y_i)
            + (E_i S_i + F_i Y_i)' (E_i S_i + F_i Y_i) < S_i

    written by a Schur complement of the column ``sqrt(pi_ji) (A S_i + B Y_i)``,
    ``j = 1..N``, against ``blkdiag(S_1, ..., S_N)``; continuous time::

        He{A S_i + B Y_i} + pi_ii S_i + sum_{j != i} pi_ji S_i S_j^{-1} S_i
            + (E_i S_i + F_i Y_i)' (E_i S_i + F_i Y_i) < 0

    with the column ``sqrt(pi_ji) S_i``, ``j != i``, against ``S_j``.  The
    parameter is ``sqrt(Pi)`` (a parameter times an affine expression is DPP).

Both bound the H2 cost from ``x0`` by ``min_i x0' S_i^{-1} x0`` through (76)
(or (55)): ``[[q_i, x0'], [x0, S_i]] >= 0``.  The minimum over ``i`` of convex
problems is not convex, so :func:`build` makes one problem per objective mode
``k`` (minimize ``q_k``) and the guaranteed cost is the smallest of the ``N``
optimal values.

A plant without input (``m = 0``, every ``B_i`` with no column: a switched plant stabilized
by the switching rule alone, Geromel and Colaneri 2006) has no ``Y_i``: the same LMIs with
``A_i S_i`` in place of ``A_i S_i + B_i Y_i`` and ``E_i S_i`` for the output, and the returned
``Y_i`` are empty ``(0, n)`` matrices.

Strict inequalities
-------------------
An SDP solver returns points on the boundary of ``>= 0``, so the strict
inequalities are imposed with a margin.  An absolute ``eps I`` has no natural
scale here (``S_i`` spans many decades: about 1e-2 to 1e3 for IP02), so the
margin is *relative to the Lyapunov matrix itself*: the decrease condition is
imposed as ``X_i >= delta S_i``, where ``X_i`` is its Schur complement in
S-form.  By congruence with ``P_i = S_i^{-1}`` this is ``M_i >= delta P_i`` for
the P-form inequality ``M_i > 0`` that :mod:`synth.problems.lmi_check` re-checks,
i.e. the generalized eigenvalue ``lambda_min(M_i, P_i) >= delta``:

``delta = MARGIN * rate``, with ``rate`` the energy decay rate of the slowest
single-mode H2 closed loop (``1 - rho^2`` per step in discrete time,
``-2 max Re lambda`` per second in continuous time;
:func:`synth.problems.lmi_check.margin_rate`, given to :func:`lm_data`).  The
margin then costs a relative ``O(MARGIN)`` of the guaranteed cost whatever the
plant's time scales: the cost grows by about ``delta`` times the settling time
of ``x' P x``, i.e. ``delta / rate``.  Without a rate (``rate=None``) the rule of
the seed's implementation: ``delta = MARGIN`` (discrete, a fraction per step)
or ``MARGIN * max(1, max_i ||A_i||_2)`` (continuous, in units of the plant's
fastest rate); on a plant whose slowest closed-loop pole is much slower than
``||A||`` that margin acts as a decay rate comparable to the pole and the
switched guarantee at ``Pi = 0`` exceeds the single-mode optimum by ``1e-4`` and
more (docs/theory.md).

``MARGIN = 1e-6`` is ten times the a-posteriori tolerance
:data:`synth.tolerances.LMI_CHECK`.  The remaining blocks (``S_j``, the identity of the output channel) are
positive definite at every interior-point iterate and are re-checked a
posteriori (``P_i > 0``).

Coordinates
-----------
Each mode's variables may be expressed in their own coordinates
(``S_i = T_i S~_i T_i'``, see :func:`lm_data`, ``balance``, and
:meth:`LMData.working`): an exact change of variables and a congruence of
every inequality, chosen so that ``S~_i`` is close to ``I``.  It changes
nothing but the conditioning, which decides how many digits Clarabel returns.

Solving
-------
Each problem is compiled once and re-solved at every Metzler matrix through
:class:`synth.problems.cvxpy_bridge.CompiledProblem`, the only module that
reaches below cvxpy's modelling API (``path="direct"``: the compiled data as an
affine map of the parameters, handed to the solving chain; ``path="cvxpy"``:
``problem.solve``).  The path taken, and why, is :attr:`LMProblem.path` and
:attr:`LMProblem.fallback_reason`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from synth import tolerances
from synth.errors import ArgumentError, DimensionError
from synth.linear import DISCRETE_STEP, LinearModel, SwitchedModel, as_matrix, as_vector, mode_outputs, sym

if TYPE_CHECKING:
    import cvxpy as cp

# cvxpy (and through it scipy.stats, about 0.5 s) is imported by the functions that build or solve
# the SDPs, not here: LMData and the coupled Riccati evaluator, which most designs use alone, do
# not need it.
#: How solves reach Clarabel, as :data:`synth.problems.cvxpy_bridge.PATHS` (a test pins the two).
PATHS = ("direct", "cvxpy")

#: Relative margin of the strict Lyapunov-Metzler inequalities (see the module docstring).
MARGIN = tolerances.LM_MARGIN
#: The two formulations of the same feasible set, and the text's variant of (74) (see :func:`build`).
FORMULATIONS = ("compact", "printed", "text")
#: Point statuses, after cvxpy's vocabulary; "unresolved": the solver failed (a numerical
#: error, an iteration limit) without certifying anything.
OPTIMAL = "optimal"
OPTIMAL_INACCURATE = "optimal_inaccurate"
INFEASIBLE = "infeasible"
UNRESOLVED = "unresolved"
#: Relative floor added to a balancing matrix (bounds cond(T_i) by about 1/sqrt(BALANCE_FLOOR)).
BALANCE_FLOOR = 1e-4


@dataclass(frozen=True, eq=False)
class Working:
    """Matrices in the solver's coordinates (:meth:`LMData.working`); ``X[j][i]`` is ``X~_ji``."""

    A: list[list[np.ndarray]]
    B: list[list[np.ndarray]]
    E: list[np.ndarray]
    F: list[np.ndarray]
    R: list[list[np.ndarray]]
    x0: list[np.ndarray]


@dataclass(frozen=True, eq=False)
class LMData:
    """Validated matrices of a Lyapunov-Metzler H2 problem.

    Build it with :func:`lm_data`.

    Attributes
    ----------
    plant : SwitchedModel
        One plant ``(A_i, B_i)`` per mode (repeated for a common plant) with its output
        ``z = E_i x + F_i u`` (``plant.outputs``), in the problem's time base: :attr:`A`,
        :attr:`B`, :attr:`E`, :attr:`F` and :attr:`discrete` (Theorem 3 in discrete time,
        Theorem 1 in continuous time) read it.  In discrete time the outputs are the factors
        ``(E_di, F_di)`` of the sampled cost (eq. (62)).
    x0 : ndarray
        Initial state ``H`` of the cost (eqs. (55), (76)).
    coordinates : tuple of ndarray
        Invertible ``T_i``, one per mode: the solver's variables are
        ``S~_i = T_i^{-1} S_i T_i^{-T}`` and ``Y~_i = Y_i T_i^{-T}`` (see
        :func:`lm_data`, ``balance``).  Results are always returned in the
        original coordinates.
    """

    plant: SwitchedModel
    x0: np.ndarray
    coordinates: tuple[np.ndarray, ...]
    rate: float | None = None

    @property
    def A(self) -> tuple[np.ndarray, ...]:
        """``A_i`` per mode (``plant.A``)."""
        return self.plant.A

    @property
    def B(self) -> tuple[np.ndarray, ...]:
        """``B_i`` per mode (``plant.B``)."""
        return self.plant.B

    @property
    def E(self) -> tuple[np.ndarray, ...]:
        """``E_i`` of each mode's output (``plant.outputs``)."""
        return tuple(E for E, _ in self.plant.outputs)

    @property
    def F(self) -> tuple[np.ndarray, ...]:
        """``F_i`` of each mode's output (``plant.outputs``)."""
        return tuple(F for _, F in self.plant.outputs)

    @property
    def discrete(self) -> bool:
        """Theorem 3 (discrete time) or Theorem 1 (continuous time): the plant's time base."""
        return self.plant.is_discrete

    @property
    def modes(self) -> int:
        """Number of modes ``N``."""
        return self.plant.modes

    @property
    def n(self) -> int:
        """Number of states."""
        return self.plant.n

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.plant.m

    @property
    def margin(self) -> float:
        """The margin ``delta`` of the strict inequalities (module docstring)."""
        if self.rate is not None:
            return MARGIN * self.rate
        if self.discrete:
            return MARGIN
        rate = max(float(np.linalg.norm(A, 2)) for A in self.A)
        return MARGIN * max(1.0, rate)

    def working(self) -> Working:
        """The data seen by the solver, in the per-mode coordinates ``T_i``.

        Every inequality is multiplied on both sides by the block diagonal of
        the ``T_j^{-1}`` (a congruence) and written in ``S~_i, Y~_i``:
        ``T_j^{-1} (A_i S_i + B_i Y_i) T_i^{-T} = A~_ji S~_i + B~_ji Y~_i`` with
        ``A~_ji = T_j^{-1} A_i T_i``, ``B~_ji = T_j^{-1} B_i``;
        ``(E_i S_i + F_i Y_i) T_i^{-T} = E~_i S~_i + F_i Y~_i`` with
        ``E~_i = E_i T_i``; ``T_j^{-1} S_i T_i^{-T} = R_ji S~_i`` with
        ``R_ji = T_j^{-1} T_i``.  The margin, relative to ``S_i``, is
        congruence-invariant, so only the conditioning changes.
        """
        T = self.coordinates
        Ti = [np.linalg.inv(t) for t in T]
        N = self.modes
        return Working(
            A=[[Ti[j] @ self.A[i] @ T[i] for i in range(N)] for j in range(N)],
            B=[[Ti[j] @ self.B[i] for i in range(N)] for j in range(N)],
            E=[self.E[i] @ T[i] for i in range(N)],
            F=list(self.F),
            R=[[Ti[j] @ T[i] for i in range(N)] for j in range(N)],
            x0=[Ti[i] @ self.x0 for i in range(N)],
        )

    def key(self) -> bytes:
        """Bytes identifying the data (used to cache compiled problems)."""
        parts = [np.array([self.discrete, self.modes, self.n, self.m, np.nan if self.rate is None else self.rate],
                          float).tobytes()]
        for M in (*self.A, *self.B, *self.E, *self.F, self.x0, *self.coordinates):
            parts.append(np.array(M.shape, float).tobytes())
            parts.append(np.ascontiguousarray(M).tobytes())
        return b"".join(parts)


def lm_data(
    A: np.ndarray | Sequence[np.ndarray] | LinearModel | SwitchedModel,
    B: np.ndarray | Sequence[np.ndarray] | None,
    outputs: Sequence[tuple[np.ndarray, np.ndarray]],
    x0: np.ndarray,
    *,
    discrete: bool | None = None,
    balance: np.ndarray | Sequence[np.ndarray | None] | None = None,
    rate: float | None = None,
) -> LMData:
    """Validate the matrices of a Lyapunov-Metzler problem.

    Parameters
    ----------
    A, B : array_like or sequence of array_like, or a model and None
        A common plant ``(A, B)``, or one per mode (``N`` of each, same sizes); or the plant
        itself as ``A`` with ``B=None``: a :class:`~synth.linear.SwitchedModel` (its modes) or a
        :class:`~synth.linear.LinearModel` (common to every mode), whose time base is the
        problem's.
    outputs : sequence of (E, F)
        ``N >= 2`` outputs ``z_i = E_i x + F_i u``; ``E_i`` is ``(p_i, n)``,
        ``F_i`` is ``(p_i, m)``.
    x0 : array_like, shape (n,)
        Initial state, not all zero.
    discrete : bool
        Time base of ``A, B`` and of the outputs; required with matrices (they are then held as a
        :class:`~synth.linear.SwitchedModel` of step :data:`~synth.linear.DISCRETE_STEP`: the
        inequalities do not depend on the step), and, with a model, its time base if given.
    balance : ndarray or sequence of (ndarray or None), optional
        Positive semidefinite matrices of the scale of the expected ``P_i``
        (e.g. the single-mode Riccati solutions): one for all modes or one per
        mode (``None`` entries take the mean of the others).  Mode ``i`` is
        then solved in the coordinates where ``P_ref,i`` is close to ``I``:
        ``T_i = L_i^{-T}`` with ``L_i L_i' = P_ref,i + BALANCE_FLOOR
        lambda_max(P_ref,i) I`` (the floor bounds the condition number of
        ``T_i`` when a mode barely observes a direction).  The Lyapunov
        matrices of IP02 span five decades: in the original coordinates
        Clarabel needs about twice the iterations and loses three digits.
        ``None``: no change of coordinates.
    rate : float, optional
        The closed-loop rate the margin is relative to (module docstring,
        :func:`synth.problems.lmi_check.margin_rate`); ``None``: the plant-scale rule.

    Raises
    ------
    ArgumentError
        Naming the argument (``outputs[1].F``, ``x0``, ``A[0]``): fewer than two outputs; ``x0``
        all zero; in continuous time a singular ``F_i'F_i`` (a cheap-control problem, whose H2
        optimum is not attained).
    DimensionError
        A matrix whose size does not match the plant.
    """
    if len(outputs) < 2:
        raise ArgumentError(
            f"a switched design needs at least 2 outputs (one per mode), found {len(outputs)}",
            argument="outputs",
        )
    N = len(outputs)
    if isinstance(A, (LinearModel, SwitchedModel)):
        model = A
        if B is not None:
            raise ArgumentError("expected B=None with a model (its modes hold B)", argument="B")
        if discrete is not None and bool(discrete) != model.is_discrete:
            raise ArgumentError(f"expected discrete={model.is_discrete} (the model's time base) but found "
                                f"{discrete}", argument="discrete")
        discrete, period = model.is_discrete, model.period
        if isinstance(model, SwitchedModel) and model.modes != N:
            raise DimensionError(f"expected one mode per output ({N}) but found {model.modes}", argument="A")
        As = list(model.A) if isinstance(model, SwitchedModel) else [model.A] * N
        Bs = list(model.B) if isinstance(model, SwitchedModel) else [model.B] * N
    else:
        if discrete is None:
            raise ArgumentError("expected the time base (discrete=True or False) of the matrices",
                                argument="discrete")
        period = DISCRETE_STEP if discrete else None
        As, Bs = _per_mode(A, N, "A"), _per_mode(B, N, "B")
    n = As[0].shape[0]
    for i, Ai in enumerate(As):
        if Ai.shape != (n, n):
            raise DimensionError(f"expected shape {(n, n)} but found {Ai.shape}", argument=f"A[{i}]")
    m = Bs[0].shape[1]
    for i, Bi in enumerate(Bs):
        if Bi.shape != (n, m):
            raise DimensionError(f"expected shape {(n, m)} but found {Bi.shape}", argument=f"B[{i}]")
    Es, Fs = [], []
    for i, (E, F) in enumerate(mode_outputs(outputs, N, n, m)):   # validated as a switched model's outputs
        if not discrete and m:  # a plant without input (m = 0) has no control weight to check
            FtF = F.T @ F
            lam = np.linalg.eigvalsh(FtF)
            if lam.min() <= tolerances.CHEAP_CONTROL * max(1.0, float(np.abs(lam).max())):
                raise ArgumentError(
                    f"mode {i + 1}: F_{i + 1}'F_{i + 1} is singular, a cheap-control problem "
                    "(the continuous-time H2 optimum needs F_i'F_i > 0; penalize the input or "
                    "design on the sampled plant)",
                    argument=f"outputs[{i}].F",
                )
        Es.append(E)
        Fs.append(F)
    x = as_vector(x0, "x0", length=n)
    if not np.any(x):
        raise ArgumentError("the initial state x0 is all zero: the H2 cost from it is 0", argument="x0")
    coords = tuple(np.eye(n) for _ in range(N))
    if balance is not None:
        coords = _coordinates(balance, N, n)
    if rate is not None:
        try:
            rate = float(rate)
        except (TypeError, ValueError):
            raise ArgumentError(f"expected a positive number, found {rate!r}", argument="rate") from None
        if not (np.isfinite(rate) and rate > 0):
            raise ArgumentError(f"expected a positive number, found {rate!r}", argument="rate")
    plant = SwitchedModel(tuple(As), tuple(Bs), period, outputs=tuple(zip(Es, Fs)))
    return LMData(plant, x, coords, rate)


def rebalanced(data: LMData, balance: Sequence[np.ndarray]) -> LMData:
    """The same problem in other per-mode coordinates (see :func:`lm_data`, ``balance``)."""
    return replace(data, coordinates=_coordinates(list(balance), data.modes, data.n))


def _coordinates(balance, N: int, n: int) -> tuple[np.ndarray, ...]:
    arr = balance if isinstance(balance, (list, tuple)) else [balance] * N
    if len(arr) != N:
        raise DimensionError(f"expected one balancing matrix per mode ({N}), found {len(arr)}", argument="balance")
    given = [None if b is None else sym(as_matrix(b, "balance", shape=(n, n))) for b in arr]
    known = [b for b in given if b is not None]
    fill = sum(known) / len(known) if known else np.eye(n)
    out = []
    for b in given:
        Pref = fill if b is None else b
        lam_max = float(np.linalg.eigvalsh(Pref).max())
        if not np.isfinite(lam_max) or lam_max <= 0:
            raise ArgumentError("expected a positive semidefinite, nonzero matrix", argument="balance")
        try:
            L = np.linalg.cholesky(Pref + BALANCE_FLOOR * lam_max * np.eye(n))
        except np.linalg.LinAlgError:
            raise ArgumentError("expected a positive semidefinite matrix", argument="balance") from None
        out.append(np.linalg.inv(L.T))
    return tuple(out)


def _per_mode(M, N: int, name: str) -> list[np.ndarray]:
    try:
        arr = np.asarray(M, dtype=float)
    except (TypeError, ValueError):
        raise DimensionError(f"expected {name} as one matrix or {N} matrices of one size",
                             argument=name) from None
    if arr.ndim == 3:
        if arr.shape[0] != N:
            raise DimensionError(f"expected one {name} per mode ({N}) but found {arr.shape[0]}", argument=name)
        return [as_matrix(a, f"{name}[{i}]") for i, a in enumerate(arr)]
    return [as_matrix(arr, name)] * N


def check_metzler(Pi: np.ndarray, *, discrete: bool, tol: float = tolerances.METZLER_STRUCTURE) -> np.ndarray:
    """Validate a Metzler matrix of the class ``M_d`` (eq. (72)) or ``M_c`` (eq. (51)).

    ``M_d``: entries ``>= 0``, columns sum to 1.  ``M_c``: off-diagonal entries
    ``>= 0``, columns sum to 0.

    Raises
    ------
    ArgumentError
        If ``Pi`` is not square or violates the class by more than ``tol`` (argument
        ``metzler``).
    """
    Pi = np.asarray(Pi, dtype=float)
    if Pi.ndim != 2 or Pi.shape[0] != Pi.shape[1]:
        raise DimensionError(f"expected a square Metzler matrix, found shape {Pi.shape}", argument="metzler")
    N = Pi.shape[0]
    off = Pi[~np.eye(N, dtype=bool)]
    target = 1.0 if discrete else 0.0
    if (off.size and off.min() < -tol) or (discrete and np.diag(Pi).min() < -tol):
        raise ArgumentError(f"expected nonnegative {'entries' if discrete else 'off-diagonal entries'}, "
                        f"found {Pi.min():.3g}", argument="metzler")
    dev = np.abs(Pi.sum(axis=0) - target).max()
    if dev > tol:
        raise ArgumentError(f"expected columns summing to {target:g}, found a deviation {dev:.3g}", argument="metzler")
    return Pi


@dataclass(frozen=True, eq=False)
class PointSolution:
    """Outcome of one solve at one Metzler matrix for one objective mode.

    Attributes
    ----------
    status : str
        ``"optimal"``, ``"optimal_inaccurate"`` (a warning: kept, flagged),
        ``"infeasible"`` (the solver certified it) or ``"unresolved"`` (the solver
        failed without a certificate: a numerical error, an iteration limit).
    cost : float or None
        Optimal ``q_k`` (an upper bound of ``x0' S_k^{-1} x0``), ``None`` unless feasible.
    detail : str
        The solver's raw status, or its error message.
    solve_time : float
        Seconds inside Clarabel.
    wall_time : float
        Seconds of the whole solve.
    S, Y : tuple of ndarray
        ``S_i`` and ``Y_i`` of every mode, when asked for and feasible.
    path : str
        How Clarabel was reached (:data:`synth.problems.cvxpy_bridge.PATHS`).
    """

    status: str
    cost: float | None
    detail: str
    solve_time: float
    wall_time: float
    S: tuple[np.ndarray, ...] = ()
    Y: tuple[np.ndarray, ...] = ()
    path: str = "direct"

    @property
    def feasible(self) -> bool:
        return self.status in (OPTIMAL, OPTIMAL_INACCURATE)


@dataclass(eq=False)
class LMProblem:
    """One compiled Lyapunov-Metzler problem: minimize ``q_k`` for a fixed mode ``k``.

    Build it with :func:`build`; solve it at any ``Pi`` with :meth:`solve`.  Only the
    parameters change between solves, so cvxpy compiles it once.
    """

    problem: cp.Problem
    data: LMData
    formulation: str
    objective_mode: int
    S: tuple[cp.Variable, ...]
    Y: tuple[cp.Variable, ...]
    q: cp.Variable
    parameters: dict[str, cp.Parameter]

    def __post_init__(self) -> None:
        from synth.problems.cvxpy_bridge import CompiledProblem

        self.compiled = CompiledProblem(self.problem, self.parameters, (*self.S, *self.Y))

    @property
    def path(self) -> str:
        """``"direct"`` or ``"cvxpy"``: how solves reach Clarabel (after :meth:`prepare`)."""
        return self.compiled.path

    @property
    def fallback_reason(self) -> str | None:
        """Why solves go through ``problem.solve`` instead of the direct path, if they do."""
        return self.compiled.fallback_reason

    def parameter_values(self, Pi: np.ndarray) -> dict[str, np.ndarray]:
        """The parameter values at ``Pi`` (``pi_ji`` = row ``j``, column ``i``), by name."""
        Pi = np.asarray(Pi, dtype=float)
        N = self.data.modes
        if Pi.shape != (N, N):
            raise DimensionError(f"expected a {N} x {N} Metzler matrix, found {Pi.shape}", argument="metzler")
        off = ~np.eye(N, dtype=bool)
        if self.data.discrete:
            P = np.clip(Pi, 0.0, None)
        else:
            P = np.where(off, np.clip(Pi, 0.0, None), 0.0)
        values = {}
        if "sqrt_pi" in self.parameters:
            values["sqrt_pi"] = np.sqrt(P)
        if "pi" in self.parameters:
            values["pi"] = P
        if "pi_diag" in self.parameters:
            values["pi_diag"] = np.minimum(np.diag(Pi), 0.0)
        return values

    def prepare(self) -> None:
        """Compile now, and tabulate the direct path (done by the first solve otherwise)."""
        if self.compiled.fallback_reason is None and self.compiled.path != "direct":
            for name, value in self.parameter_values(np.eye(self.data.modes) if self.data.discrete
                                                     else np.zeros((self.data.modes,) * 2)).items():
                self.parameters[name].value = value
        self.compiled.prepare()

    def solve(self, Pi: np.ndarray, *, extract: bool = False, path: str = "direct",
              **solver_options) -> PointSolution:
        """Solve at ``Pi`` with Clarabel.

        Clarabel fails (status ``NumericalError`` / ``InsufficientProgress``) at some
        points instead of returning a solution or an infeasibility certificate; such a
        point is ``"unresolved"``, with the message in ``detail``.  Another solver is never
        tried.

        Parameters
        ----------
        Pi : ndarray, shape (N, N)
        extract : bool
            Also return ``S_i`` and ``Y_i`` (in the original coordinates).
        path : {"direct", "cvxpy"}
            See :mod:`synth.problems.cvxpy_bridge`.
        **solver_options
            Clarabel settings (``tol_gap_rel=...``) and cvxpy's Clarabel options
            (``accept_unknown=True``).
        """
        import cvxpy as cp

        from synth.problems.cvxpy_bridge import INFEASIBLE_STATUSES

        if path not in PATHS:
            raise ArgumentError(f"expected one of {', '.join(PATHS)}, found {path!r}", argument="path")
        values = self.parameter_values(Pi)
        if path == "direct":
            self.prepare()
        out = self.compiled.solve(values, extract=extract, path=path, options=solver_options)
        if not out.has_solution:
            status = INFEASIBLE if out.status in INFEASIBLE_STATUSES else UNRESOLVED
            return PointSolution(status, None, out.detail, out.solve_time, out.wall_time, path=out.path)
        status = OPTIMAL if out.status == cp.OPTIMAL else OPTIMAL_INACCURATE
        S: tuple[np.ndarray, ...] = ()
        Y: tuple[np.ndarray, ...] = ()
        if extract:
            N = self.data.modes
            S, Y = self._original(out.variables[:N], out.variables[N:])
        return PointSolution(status, out.value, out.detail, out.solve_time, out.wall_time, S, Y, out.path)

    def _original(self, S_w, Y_w) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        """``S_i, Y_i`` in the original coordinates from the working ones."""
        T = self.data.coordinates
        S = tuple(sym(T[i] @ sym(v) @ T[i].T) for i, v in enumerate(S_w))
        if not self.data.m:  # no input: Y_i is the empty (0, n) matrix
            return S, tuple(np.zeros((0, self.data.n)) for _ in S)
        Y = tuple(np.array(v, dtype=float) @ T[i].T for i, v in enumerate(Y_w))
        return S, Y


def _psd(M: cp.Expression) -> cp.Constraint:
    # The block matrices are symmetric by construction; symmetrizing makes
    # that explicit to cvxpy (its PSD constraint wants a symmetric argument).
    return 0.5 * (M + M.T) >> 0


def build(data: LMData, *, objective_mode: int, formulation: str = "compact") -> LMProblem:
    """The Lyapunov-Metzler problem minimizing ``q_k``, ``k = objective_mode``.

    Discrete time: Theorem 3 (eqs. (73), (74) with ``S_j``, (76)); continuous
    time: Theorem 1 (eqs. (52), (53), (55)); see the module docstring for the
    two formulations and the margin of the strict inequalities.

    Parameters
    ----------
    data : LMData
    objective_mode : int
        ``k`` in ``0..N-1``.
    formulation : {"compact", "printed", "text"}
        ``"text"`` is Theorem 3 exactly as the seed prints it, with ``S_i`` in
        (74): then ``sum_j pi_ji T_ij >= J_i' S_i^{-1} J_i`` and the conditions
        collapse to one single-mode H2 inequality per mode (a valid but
        conservative certificate: IP02 gives 0.0802 on the whole grid).  It is
        kept to document the erratum; discrete time only.

    Returns
    -------
    LMProblem
        Parametrized by ``Pi``; call :meth:`LMProblem.solve`.
    """
    if formulation not in FORMULATIONS:
        raise ArgumentError(f"expected one of {FORMULATIONS}, found {formulation!r}", argument="formulation")
    if not 0 <= objective_mode < data.modes:
        raise ArgumentError(f"expected a mode in 0..{data.modes - 1}, found {objective_mode}",
                            argument="objective_mode")
    if data.discrete:
        return _build_discrete(data, objective_mode, formulation)
    if formulation == "text":
        raise ArgumentError("the 'text' variant exists for Theorem 3 (discrete time) only",
                            argument="formulation")
    return _build_continuous(data, objective_mode, formulation)


def _affine(M: np.ndarray, S: cp.Expression, N: np.ndarray, Y: tuple, i: int) -> cp.Expression:
    """``M S_i + N Y_i``; ``M S_i`` for a plant without input (no ``Y``)."""
    return M @ S + N @ Y[i] if Y else M @ S


def _common(data: LMData, k: int, w: Working):
    import cvxpy as cp

    n, m, N = data.n, data.m, data.modes
    S = tuple(cp.Variable((n, n), symmetric=True, name=f"S{i + 1}") for i in range(N))
    # a plant switched by the rule alone (m = 0) has no gain: no Y (Geromel and Colaneri 2006)
    Y = tuple(cp.Variable((m, n), name=f"Y{i + 1}") for i in range(N)) if m else ()
    q = cp.Variable(name=f"q{k + 1}")
    x0 = w.x0[k].reshape(-1, 1)
    cost = cp.bmat([[cp.reshape(q, (1, 1), order="F"), x0.T], [x0, S[k]]])
    return S, Y, q, [_psd(cost)]


def _build_discrete(data: LMData, k: int, formulation: str) -> LMProblem:
    import cvxpy as cp

    n, N = data.n, data.modes
    w = data.working()
    S, Y, q, cons = _common(data, k, w)
    delta = data.margin
    params: dict[str, cp.Parameter] = {}

    def G(j: int, i: int) -> cp.Expression:
        # T_j^{-1} (A_i S_i + B_i Y_i) T_i^{-T}
        return _affine(w.A[j][i], S[i], w.B[j][i], Y, i)

    if formulation == "compact":
        r = cp.Parameter((N, N), nonneg=True, name="sqrt_pi")
        params["sqrt_pi"] = r
        for i in range(N):
            H = _affine(w.E[i], S[i], w.F[i], Y, i)
            p = H.shape[0]
            Gs = [G(j, i) for j in range(N)]
            rows = [[(1.0 - delta) * S[i]] + [r[j, i] * Gs[j].T for j in range(N)] + [H.T]]
            for j in range(N):
                rows.append([r[j, i] * Gs[j]] + [S[j] if col == j else np.zeros((n, n)) for col in range(N)]
                            + [np.zeros((n, p))])
            rows.append([H] + [np.zeros((p, n))] * N + [np.eye(p)])
            cons.append(_psd(cp.bmat(rows)))
    else:
        pi = cp.Parameter((N, N), nonneg=True, name="pi")
        params["pi"] = pi
        # J_i, T_ij in the coordinates of mode i (congruence with T_i^{-1}).
        J = tuple(cp.Variable((n, n), name=f"J{i + 1}") for i in range(N))
        T = {(i, j): cp.Variable((n, n), symmetric=True, name=f"T{i + 1}{j + 1}")
             for i in range(N) for j in range(N)}
        for i in range(N):
            H = _affine(w.E[i], S[i], w.F[i], Y, i)
            p = H.shape[0]
            V = J[i] + J[i].T - sum(pi[j, i] * T[i, j] for j in range(N))
            Gi = G(i, i)
            cons.append(_psd(cp.bmat([
                [(1.0 - delta) * S[i], Gi.T, H.T],
                [Gi, V, np.zeros((n, p))],
                [H, np.zeros((p, n)), np.eye(p)],
            ])))
            for j in range(N):
                # T_j^{-1} J_i T_i^{-T} = R_ji J~_i (text variant: S_i in place of S_j).
                h = i if formulation == "text" else j
                Jij = w.R[h][i] @ J[i]
                cons.append(_psd(cp.bmat([[T[i, j], Jij.T], [Jij, S[h]]])))
    problem = cp.Problem(cp.Minimize(q), cons)
    return LMProblem(problem, data, formulation, k, S, Y, q, params)


def _build_continuous(data: LMData, k: int, formulation: str) -> LMProblem:
    import cvxpy as cp

    n, N = data.n, data.modes
    w = data.working()
    S, Y, q, cons = _common(data, k, w)
    delta = data.margin
    params: dict[str, cp.Parameter] = {}
    if formulation == "compact":
        r = cp.Parameter((N, N), nonneg=True, name="sqrt_pi")
        d = cp.Parameter(N, nonpos=True, name="pi_diag")
        params["sqrt_pi"] = r
        params["pi_diag"] = d
        for i in range(N):
            G = _affine(w.A[i][i], S[i], w.B[i][i], Y, i)
            H = _affine(w.E[i], S[i], w.F[i], Y, i)
            p = H.shape[0]
            others = [j for j in range(N) if j != i]
            top = -(G + G.T) - d[i] * S[i] - delta * S[i]
            Rs = {j: w.R[j][i] @ S[i] for j in others}
            rows = [[top] + [r[j, i] * Rs[j].T for j in others] + [H.T]]
            for a, j in enumerate(others):
                rows.append([r[j, i] * Rs[j]] + [S[j] if b == a else np.zeros((n, n))
                                                 for b in range(len(others))] + [np.zeros((n, p))])
            rows.append([H] + [np.zeros((p, n))] * len(others) + [np.eye(p)])
            cons.append(_psd(cp.bmat(rows)))
    else:
        pi = cp.Parameter((N, N), nonneg=True, name="pi")
        params["pi"] = pi
        T = {(i, j): cp.Variable((n, n), symmetric=True, name=f"T{i + 1}{j + 1}")
             for i in range(N) for j in range(N) if i != j}
        for i in range(N):
            G = _affine(w.A[i][i], S[i], w.B[i][i], Y, i)
            H = _affine(w.E[i], S[i], w.F[i], Y, i)
            p = H.shape[0]
            L = G + G.T + sum(pi[j, i] * T[i, j] for j in range(N) if j != i) + delta * S[i]
            cons.append(_psd(-cp.bmat([[L, H.T], [H, -np.eye(p)]])))
            for j in range(N):
                if j != i:
                    Rij = w.R[j][i] @ S[i]
                    cons.append(_psd(cp.bmat([[T[i, j] + S[i], Rij.T], [Rij, S[j]]])))
    problem = cp.Problem(cp.Minimize(q), cons)
    return LMProblem(problem, data, formulation, k, S, Y, q, params)


def build_all(data: LMData, *, formulation: str = "compact") -> tuple[LMProblem, ...]:
    """One problem per objective mode ``k = 0..N-1`` (see :func:`build`)."""
    return tuple(build(data, objective_mode=k, formulation=formulation) for k in range(data.modes))
