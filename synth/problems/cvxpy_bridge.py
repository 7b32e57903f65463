"""The one place where synth reaches below cvxpy's modelling API: re-solving a compiled problem
at new parameter values without cvxpy's per-solve work.

A :class:`CompiledProblem` wraps a DPP :class:`cvxpy.Problem` whose parameters change
between solves (the Metzler matrix of a grid point).  Two paths solve it:

``"direct"`` (default)
    cvxpy compiles the problem once (:meth:`cvxpy.Problem.get_problem_data`, the documented
    route around its own overhead).  The compiled cone program's data ``(c, d, A, b)`` is
    affine in the parameter values; it is tabulated once, by evaluating the compiled
    program's parameter map at zero and at every unit parameter vector.  A solve evaluates
    that affine map (a few matrix-vector products), hands the data to the solving chain's own
    ``solve_via_data`` and maps the raw result back with the chain's own ``invert``: cvxpy's
    status map (``accept_unknown`` included), option parser and variable recovery, not
    copies of them.  Clarabel receives exactly what ``problem.solve(solver="CLARABEL")``
    passes (the same sparsity pattern with its explicit zeros, which decides Clarabel's
    chordal decomposition, the same cones), so the iterates are the same.

    The tabulation uses one private API: ``ParamConeProg.apply_parameters(id_to_param_value,
    keep_zeros=True)`` of the compiled program in ``data["param_prob"]``.
    ``tests/test_cvxpy_bridge.py`` pins it, on the oldest and the newest cvxpy that
    ``pyproject.toml`` allows.

``"cvxpy"``
    ``problem.solve(solver="CLARABEL")`` with the parameters set: the public route, about
    2 ms slower per solve.  It is the fallback when the private layout above is not what
    this module expects (another cvxpy version): the reason is kept in
    :attr:`CompiledProblem.fallback_reason`, announced once per process by a
    :class:`BridgeFallbackWarning`, and recorded by the callers in the artifact's solver
    entry, which ``synth verify`` prints.

Nothing here knows what the problem means.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from synth.errors import ArgumentError

#: The solver of every problem of synth; no silent fallback to another one.
SOLVER = "CLARABEL"
#: The two ways :meth:`CompiledProblem.solve` reaches Clarabel.
PATHS = ("direct", "cvxpy")
#: cvxpy statuses with a primal solution.
SOLUTION_PRESENT = (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
#: cvxpy statuses that certify infeasibility (or its dual, unboundedness), possibly inaccurately.
INFEASIBLE_STATUSES = (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE, cp.UNBOUNDED, cp.UNBOUNDED_INACCURATE)


class BridgeFallbackWarning(RuntimeWarning):
    """The direct path is unavailable with this cvxpy; solves go through ``problem.solve``."""


class LayoutError(RuntimeError):
    """The compiled program does not have the layout the direct path reads."""


@dataclass(frozen=True, eq=False)
class SolveOutcome:
    """One solve of a :class:`CompiledProblem`.

    Attributes
    ----------
    status : str
        cvxpy's status (``"optimal"``, ``"optimal_inaccurate"``, ``"infeasible"``,
        ``"solver_error"``, ...).
    value : float or None
        The optimal value when a solution is present.
    variables : tuple of ndarray
        Values of the variables asked for, in their shapes (empty unless ``extract``).
    solve_time : float
        Seconds inside the solver (its own report).
    wall_time : float
        Seconds of the whole call.
    detail : str
        The solver's raw status, or the error message of a failed solve.
    path : str
        ``"direct"`` or ``"cvxpy"``.
    """

    status: str
    value: float | None
    variables: tuple[np.ndarray, ...]
    solve_time: float
    wall_time: float
    detail: str
    path: str

    @property
    def has_solution(self) -> bool:
        return self.status in SOLUTION_PRESENT


_ANNOUNCED: set[str] = set()


class CompiledProblem:
    """A DPP problem compiled once and re-solved at new parameter values (module docstring).

    Parameters
    ----------
    problem : cvxpy.Problem
        DPP-compliant, a cone program for Clarabel.
    parameters : mapping of str to cvxpy.Parameter
        The parameters by name; :meth:`solve` takes their values by the same names.
    variables : sequence of cvxpy.Variable
        The variables :meth:`solve` returns with ``extract=True``.
    """

    def __init__(self, problem: cp.Problem, parameters: Mapping[str, cp.Parameter],
                 variables: Sequence[cp.Variable]):
        self.problem = problem
        self.parameters = dict(parameters)
        self.variables = tuple(variables)
        self._direct: _AffineData | None = None
        #: Why the direct path is not used (``None`` while it is, or before :meth:`prepare`).
        self.fallback_reason: str | None = None

    @property
    def path(self) -> str:
        """The path solves take (``"direct"`` or ``"cvxpy"``), after :meth:`prepare`."""
        return "direct" if self._direct is not None else "cvxpy"

    def prepare(self) -> None:
        """Compile now and tabulate the direct path's data (done by the first solve otherwise)."""
        if self._direct is not None or self.fallback_reason is not None:
            return
        for p in self.parameters.values():
            if p.value is None:
                p.value = np.zeros(p.shape)
        try:
            self._direct = _AffineData.of(self)
        except (LayoutError, AttributeError, KeyError, TypeError, IndexError) as exc:
            self.fallback_reason = f"{type(exc).__name__}: {exc}"
            if self.fallback_reason not in _ANNOUNCED:
                _ANNOUNCED.add(self.fallback_reason)
                warnings.warn(f"synth: the direct solve path is unavailable with cvxpy {cp.__version__} "
                              f"({self.fallback_reason}); solving through problem.solve (about 2 ms slower "
                              "per solve)", BridgeFallbackWarning, stacklevel=2)
            self.problem.get_problem_data(SOLVER)

    def solve(self, values: Mapping[str, np.ndarray], *, extract: bool = False, path: str = "direct",
              options: Mapping[str, Any] | None = None) -> SolveOutcome:
        """Solve at the parameter ``values`` (by name).

        Parameters
        ----------
        values : mapping of str to ndarray
        extract : bool
            Return the values of :attr:`variables`.
        path : {"direct", "cvxpy"}
            ``"direct"`` falls back to ``"cvxpy"`` when unavailable (:attr:`fallback_reason`).
        options : mapping, optional
            Clarabel settings (``tol_gap_rel=...``) and cvxpy's Clarabel options
            (``accept_unknown=True``); through ``"cvxpy"`` also cvxpy's own solve options.

        A solver that fails (Clarabel's ``NumericalError``, ``InsufficientProgress``) is a
        result with status ``"solver_error"`` and the message in ``detail``, not an exception.
        """
        if path not in PATHS:
            raise ArgumentError(f"expected one of {', '.join(PATHS)}, found {path!r}", argument="path")
        opts = dict(options or {})
        if path == "direct":
            self.prepare()
            if self._direct is not None:
                return self._direct.solve(self, values, extract, opts)
        return self._solve_cvxpy(values, extract, opts)

    def _solve_cvxpy(self, values: Mapping[str, np.ndarray], extract: bool, opts: dict) -> SolveOutcome:
        for name, v in values.items():
            self.parameters[name].value = v
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                # "Solution may be inaccurate": reported as the status instead.
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=SOLVER, **opts)
        except cp.error.SolverError as exc:
            return SolveOutcome(cp.SOLVER_ERROR, None, (), _stats_time(self.problem), time.perf_counter() - t0,
                                f"SolverError: {exc}", "cvxpy")
        wall = time.perf_counter() - t0
        status = str(self.problem.status)
        value = float(self.problem.value) if status in SOLUTION_PRESENT else None
        got = tuple(np.asarray(v.value, float) for v in self.variables) if extract and value is not None else ()
        return SolveOutcome(status, value, got, _stats_time(self.problem), wall, status, "cvxpy")


def _stats_time(problem: cp.Problem) -> float:
    stats = problem.solver_stats
    t = None if stats is None else stats.solve_time
    return float(t) if t is not None else 0.0


@dataclass(eq=False)
class _AffineData:
    """The compiled program's ``(c, d, A, b)`` as affine maps of the stacked parameter vector."""

    names: list[str]
    sizes: list[int]
    c0: np.ndarray
    c1: np.ndarray
    d0: float
    d1: np.ndarray
    d_ref: float
    a0: np.ndarray
    a1: np.ndarray
    b0: np.ndarray
    b1: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    shape: tuple[int, int]
    data: dict
    chain: Any
    inverse: Any
    by_options: dict

    def compiled_for(self, prob: cp.Problem, opts: dict) -> tuple[dict, Any, Any]:
        """``get_problem_data`` for these solver options (its inverse data carries them, e.g.
        ``accept_unknown``); a cache hit of the same compiled problem, once per options."""
        key = repr(sorted(opts.items()))
        got = self.by_options.get(key)
        if got is None:
            data, chain, inverse = prob.get_problem_data(SOLVER, solver_opts=dict(opts))
            got = self.by_options[key] = (data, chain, inverse)
        return got

    @classmethod
    def of(cls, cpb: CompiledProblem) -> _AffineData:
        from cvxpy.reductions.solvers.conic_solvers.conic_solver import ConicSolver

        prob = cpb.problem
        if not prob.is_dcp(dpp=True):
            raise LayoutError("the problem is not DPP")
        data, chain, inverse = prob.get_problem_data(SOLVER)
        if data.get(cp.settings.P) is not None and getattr(data[cp.settings.P], "nnz", 1):
            raise LayoutError("expected a cone program without a quadratic objective")
        if ConicSolver.DIMS not in data:
            raise LayoutError("the compiled data has no cone dimensions")
        pprog = data["param_prob"]  # private: the compiled ParamConeProg
        params = [pprog.id_to_param[pid] for pid in sorted(pprog.id_to_param)]
        by_id = {p.id: name for name, p in cpb.parameters.items()}
        if set(by_id) != {p.id for p in params}:
            raise LayoutError("the compiled problem's parameters are not the ones given")
        sizes = [int(np.prod(p.shape, dtype=int)) for p in params]
        total = sum(sizes)

        def at(theta: np.ndarray):
            vals, k = {}, 0
            for p, sz in zip(params, sizes):
                vals[p.id] = theta[k:k + sz].reshape(p.shape, order="F")
                k += sz
            c, d, A, b = pprog.apply_parameters(id_to_param_value=vals, keep_zeros=True)
            A = sp.csc_array(A, copy=True)
            A.sort_indices()
            return np.asarray(c, float).ravel(), float(d), A, np.asarray(b, float).ravel()

        c0, d0, A0, b0 = at(np.zeros(total))
        if A0.shape != data[cp.settings.A].shape or c0.shape != np.shape(data[cp.settings.C]):
            raise LayoutError("the parameter map's data does not match the compiled data's shapes")
        cs, ds, As, bs = [], [], [], []
        for k in range(total):
            e = np.zeros(total)
            e[k] = 1.0
            c, d, A, b = at(e)
            if not (np.array_equal(A.indices, A0.indices) and np.array_equal(A.indptr, A0.indptr)):
                raise LayoutError("the keep_zeros sparsity pattern of A changed with the parameters")
            cs.append(c - c0)
            ds.append(d - d0)
            As.append(A.data - A0.data)
            bs.append(b - b0)

        def mat(cols, rows):
            return np.array(cols, float).T if cols else np.zeros((rows, 0))

        # Compiled again (a cache hit): its data now carries the kept zeros of the tabulation.
        data, chain, inverse = prob.get_problem_data(SOLVER, solver_opts={})
        theta_ref = np.concatenate([np.asarray(p.value, float).ravel(order="F") for p in params]) \
            if params else np.zeros(0)
        d1 = np.array(ds, float)
        # The solving chain negates A for Clarabel's "A x + s = b" (ConicSolver.format_constraints).
        sign = _sign(data[cp.settings.A], A0, mat(As, A0.nnz), theta_ref)
        return cls(
            names=[by_id[p.id] for p in params], sizes=sizes, c0=c0, c1=mat(cs, c0.size), d0=d0, d1=d1,
            d_ref=d0 + float(d1 @ theta_ref) if d1.size else d0,
            a0=sign * A0.data, a1=sign * mat(As, A0.nnz), b0=b0, b1=mat(bs, b0.size),
            indices=A0.indices.copy(), indptr=A0.indptr.copy(), shape=A0.shape,
            data=data, chain=chain, inverse=inverse, by_options={repr([]): (data, chain, inverse)},
        )

    def solve(self, cpb: CompiledProblem, values: Mapping[str, np.ndarray], extract: bool,
              opts: dict) -> SolveOutcome:
        t0 = time.perf_counter()
        theta = (np.concatenate([np.asarray(values[name], float).ravel(order="F") for name in self.names])
                 if self.names else np.zeros(0))
        base, chain, inverse = self.compiled_for(cpb.problem, opts)
        data = dict(base)
        data[cp.settings.A] = sp.csc_array((self.a0 + self.a1 @ theta, self.indices, self.indptr),
                                           shape=self.shape)
        data[cp.settings.C] = self.c0 + self.c1 @ theta
        data[cp.settings.B] = self.b0 + self.b1 @ theta
        try:
            raw = chain.solve_via_data(cpb.problem, data, False, False, opts)
        except cp.error.SolverError as exc:
            return SolveOutcome(cp.SOLVER_ERROR, None, (), 0.0, time.perf_counter() - t0, f"SolverError: {exc}",
                                "direct")
        solution = chain.invert(raw, inverse)
        stime = float(solution.attr.get(cp.settings.SOLVE_TIME) or 0.0)
        status = str(solution.status)
        if status not in SOLUTION_PRESENT:
            return SolveOutcome(status, None, (), stime, time.perf_counter() - t0, str(getattr(raw, "status", status)),
                                "direct")
        value = float(solution.opt_val) + (self.d0 + float(self.d1 @ theta) - self.d_ref if self.d1.size else 0.0)
        got: tuple[np.ndarray, ...] = ()
        if extract:
            got = tuple(np.asarray(solution.primal_vars[v.id], float).reshape(v.shape) for v in cpb.variables)
        return SolveOutcome(status, value, got, stime, time.perf_counter() - t0, str(getattr(raw, "status", status)),
                            "direct")


def _sign(A_solver, A_param: sp.csc_array, A_lin: np.ndarray, theta_ref: np.ndarray) -> float:
    """+1 or -1: how the chain's formatted ``A`` relates to the parameter map's at the compile values."""
    A_solver = sp.csc_array(A_solver, copy=True)
    A_solver.sort_indices()
    ref = A_param.data + (A_lin @ theta_ref if A_lin.size else 0.0)
    if A_solver.nnz != ref.size or not np.array_equal(A_solver.indices, A_param.indices):
        raise LayoutError("the compiled A does not have the parameter map's sparsity pattern")
    scale = max(1.0, float(np.abs(ref).max(initial=0.0)))
    for sign in (-1.0, 1.0):
        if np.allclose(A_solver.data, sign * ref, rtol=1e-12, atol=1e-12 * scale):
            return sign
    raise LayoutError("the compiled A is neither the parameter map's A nor its negative")


__all__ = ["PATHS", "SOLVER", "BridgeFallbackWarning", "CompiledProblem", "LayoutError", "SolveOutcome"]
