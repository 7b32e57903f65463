"""Coupled Riccati equations whose states split into independent blocks, solved block by block.

Pure numpy.  A network of plants on one channel (seed 002 section 4) has one block of states
per member: every ``A_i`` is block diagonal, mode ``i``'s input drives one member only, and the
cost of every mode is a sum of per-member terms.  Then the coupled Riccati equations of
:mod:`synth.problems.coupled_riccati` split exactly, for every Metzler matrix ``Pi``:

Let the states be partitioned into blocks ``c`` such that, in every mode ``i``,

* ``A_i[c, d] = 0`` for ``c != d``;
* ``Q_i = E_i'E_i`` has ``Q_i[c, d] = 0`` for ``c != d``;
* each input column ``u_j`` of mode ``i`` reaches one block only, through ``B_i[:, j]`` and
  ``S_i[:, j] = E_i'F_i[:, j]``, and two inputs coupled by ``R_i = F_i'F_i`` reach the same block.

If the ``P_j`` are block diagonal, so are ``X_i = sum_j pi_ji P_j``, ``A_i'X_i A_i + Q_i`` and
(each input seeing one block) the gain term ``H_i'G_i^+H_i`` of the Riccati operator ``R_i``: the
map keeps the block-diagonal ``N``-tuples, and on them it is the direct product of the Riccati
maps of the blocks, each with the rows ``A_i[c, c]``, ``B_i[c, cols_ic]`` (the inputs of mode
``i`` reaching ``c``; none: a Stein recursion), ``E_i[:, c]``, ``F_i[:, cols_ic]`` (the cross terms
between blocks of ``z_i'z_i`` vanish by the three conditions).  The same holds for the closed
loop ``L_K`` of gains with the same pattern, and therefore:

* the stabilizing solution is block diagonal with the blocks' stabilizing solutions as blocks,
  and the gains are the blocks' gains side by side (unique solution, built from the parts);
* ``rho(L_K) = max_c rho(L_K^c)``: on a cross block ``(c, d)`` the operator acts as
  ``X -> Acl^c' X Acl^d``, whose spectral radius is at most ``sqrt(rho_c rho_d)``; so the loop is
  certified stable when every block is (each block's certificate ``Y^c`` side by side is one
  for the whole), and a certificate of infeasibility of one block (a cone ``Z`` of that block),
  padded with zeros, is one for the whole (``L_K`` maps the padding to zero);
* ``x0' P_i x0 = sum_c x0_c' P_i^c x0_c`` and its gradient with respect to ``Pi`` is the sum of
  the blocks' gradients.

The work per Metzler point drops from that of one problem of ``n`` states to ``sum_c`` of
problems of ``n_c`` states: for ``M`` members of ``n_c`` states, ``N = M`` modes, the dense
Kronecker route of :mod:`synth.problems.stein` has ``N n_c (n_c + 1)/2`` unknowns per block
instead of ``N M n_c (M n_c + 1)/2``.

The partition is read off the data by exact zeros (a union-find over the states): it changes
nothing when the data do not split (one block), and an entry that is not exactly zero joins its
blocks, so the split never approximates.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from synth.errors import ArgumentError
from synth.linear import frozen_array
from synth.problems import coupled_riccati as crmod
from synth.problems.coupled_riccati.arguments import check_metzler, check_start, objective_index, vector
from synth.problems.coupled_riccati.outcome import require_feasible


def state_blocks(A: Sequence[np.ndarray], B: Sequence[np.ndarray], E: Sequence[np.ndarray],
                 F: Sequence[np.ndarray]) -> tuple[tuple[int, ...], ...]:
    """The finest partition of the states into blocks as in the module docstring (exact zeros).

    Parameters
    ----------
    A, B, E, F : sequences of ndarray
        Per mode, validated shapes (``n x n``, ``n x m_i``, ``p_i x n``, ``p_i x m_i``).

    Returns
    -------
    tuple of tuple of int
        The blocks, each sorted, ordered by their first state.
    """
    return weight_blocks(A, B, [Ei.T @ Ei for Ei in E], [Ei.T @ Fi for Ei, Fi in zip(E, F)],
                         [Fi.T @ Fi for Fi in F])


def weight_blocks(A: Sequence[np.ndarray], B: Sequence[np.ndarray], Q: Sequence[np.ndarray],
                  S: Sequence[np.ndarray], R: Sequence[np.ndarray]) -> tuple[tuple[int, ...], ...]:
    """:func:`state_blocks` of the stage weights ``[x; u]' [[Q_i, S_i], [S_i', R_i]] [x; u]``."""
    n = A[0].shape[0]
    parent = list(range(n))

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def join(idx) -> None:
        idx = [int(k) for k in idx]
        for k in idx[1:]:
            ra, rb = root(idx[0]), root(k)
            if ra != rb:
                parent[rb] = ra

    for Ai, Bi, Qi, Si, Ri in zip(A, B, Q, S, R):
        for r, c in zip(*np.nonzero(Ai)):
            join((r, c))
        for r, c in zip(*np.nonzero(Qi)):
            join((r, c))
        m = Bi.shape[1]
        if not m:
            continue
        reach = [np.flatnonzero((Bi[:, j] != 0) | (Si[:, j] != 0)) for j in range(m)]
        for j in range(m):
            join(reach[j])
        for j, j2 in zip(*np.nonzero(Ri)):
            if len(reach[j]) and len(reach[j2]):
                join((reach[j][0], reach[j2][0]))
    groups: dict[int, list[int]] = {}
    for k in range(n):
        groups.setdefault(root(k), []).append(k)
    return tuple(sorted((tuple(g) for g in groups.values()), key=lambda g: g[0]))


def reaching(B: np.ndarray, S: np.ndarray, block: Sequence[int]) -> tuple[int, ...]:
    """The input columns of ``B`` (with cross weight ``S``) that reach the states of ``block``."""
    ix = np.asarray(block)
    return tuple(j for j in range(B.shape[1]) if np.any(B[ix, j] != 0) or np.any(S[ix, j] != 0))


def coordinates_for(reference: np.ndarray) -> np.ndarray | None:
    """``T`` with ``T' P T = I`` for a symmetric positive definite ``P`` (eigenvalues floored at
    ``1e-12`` of the largest), or ``None`` when ``P`` has no positive scale."""
    lam, V = np.linalg.eigh(0.5 * (reference + reference.T))
    top = float(lam.max())
    if not (np.isfinite(top) and top > 0):
        return None
    return V / np.sqrt(np.maximum(lam, 1e-12 * top))


@dataclass(frozen=True, eq=False)
class BlockRiccatiProblem:
    """Coupled Riccati equations solved as independent blocks of states (module docstring).

    Build with :func:`riccati_problem`; same ``solve`` / ``necessary_condition`` as
    :class:`~synth.problems.coupled_riccati.CoupledRiccatiProblem`, results assembled in the
    full coordinates.

    Attributes
    ----------
    full : CoupledRiccatiProblem
        The validated data as given (no coordinates): sizes, and the reference of the blocks.
    blocks : tuple of tuple of int
        The states of each block.
    columns : tuple of tuple of tuple of int
        ``columns[c][i]``: the input columns of mode ``i`` that reach block ``c``.
    parts : tuple of CoupledRiccatiProblem
        One problem per block.
    """

    full: crmod.CoupledRiccatiProblem
    blocks: tuple[tuple[int, ...], ...]
    columns: tuple[tuple[tuple[int, ...], ...], ...]
    parts: tuple[crmod.CoupledRiccatiProblem, ...] = field(repr=False)

    @property
    def n(self) -> int:
        return self.full.n

    @property
    def modes(self) -> int:
        return self.full.modes

    @property
    def inputs(self) -> tuple[int, ...]:
        return self.full.inputs

    @property
    def discrete(self) -> bool:
        return self.full.discrete

    @property
    def margin(self) -> float:
        return self.full.margin

    @property
    def transformed(self) -> bool:
        """Whether some block is solved in other coordinates."""
        return any(p.transformed for p in self.parts)

    @property
    def common_plant(self) -> bool:
        return self.full.common_plant

    @property
    def unknowns(self) -> int:
        """Unknowns of the blocks' closed-loop solves, summed (the work of one solve of each)."""
        return sum(p.unknowns for p in self.parts)

    def _split_gains(self, K: Sequence[np.ndarray], c: int) -> list[np.ndarray]:
        idx = np.asarray(self.blocks[c])
        return [np.asarray(K[i], float)[np.ix_(np.asarray(cols, int), idx)] for i, cols in enumerate(self.columns[c])]

    def solve(self, Pi: np.ndarray, *, x0: np.ndarray | None = None, start: Sequence[np.ndarray] | None = None,
              starts: Sequence[Sequence[np.ndarray]] = (), tol: float = 1e-12, max_iter: int = 500,
              max_newton: int = 50) -> BlockRiccati:
        """Solve every block at ``Pi`` (see :func:`synth.problems.coupled_riccati.coupled_riccati`);
        stops at the first block certified infeasible."""
        t0 = time.perf_counter()
        Pi = check_metzler(Pi, self.modes, discrete=self.discrete)
        x = None if x0 is None else vector(x0, self.n, "x0")
        K0 = None if start is None else check_start(self.full, start)
        more = [check_start(self.full, s) for s in starts if s is not None]
        out: list[crmod.CoupledRiccati] = []
        for c, (idx, part) in enumerate(zip(self.blocks, self.parts)):
            xc = None if x is None else x[list(idx)]
            sc = None if K0 is None else self._split_gains(self._unpadded(K0), c)
            ss = [self._split_gains(self._unpadded(S), c) for S in more]
            r = part.solve(Pi, x0=xc, start=sc, starts=ss, tol=tol, max_iter=max_iter, max_newton=max_newton)
            out.append(r)
            if r.status == crmod.INFEASIBLE:
                break
        return _assemble(self, Pi, x, tuple(out), time.perf_counter() - t0)

    def _unpadded(self, K: np.ndarray) -> list[np.ndarray]:
        return [K[i, :self.inputs[i]] for i in range(self.modes)]

    def necessary_condition(self, Pi: np.ndarray) -> str | None:
        """The first block's reason ``Pi`` is infeasible (see
        :meth:`~synth.problems.coupled_riccati.CoupledRiccatiProblem.necessary_condition`), or ``None``."""
        for c, part in enumerate(self.parts):
            why = part.necessary_condition(Pi)
            if why is not None:
                return f"{self._label(c)}: {why}"
        return None

    def _label(self, c: int) -> str:
        idx = self.blocks[c]
        span = f"{idx[0] + 1}-{idx[-1] + 1}" if list(idx) == list(range(idx[0], idx[-1] + 1)) else \
            ", ".join(str(k + 1) for k in idx)
        return f"block {c + 1} of {len(self.blocks)} (states {span})"


@dataclass(frozen=True, eq=False)
class BlockRiccati(crmod.RiccatiOutcome):
    """Outcome of :meth:`BlockRiccatiProblem.solve`: the attributes of
    :class:`~synth.problems.coupled_riccati.CoupledRiccati`, in the full coordinates (``problem`` is the
    :class:`BlockRiccatiProblem`), and ``parts`` (one result per block solved; fewer than the blocks when
    one was certified infeasible)."""

    parts: tuple[crmod.CoupledRiccati, ...] = field(default=(), repr=False)

    @property
    def spectral_radius(self) -> float | None:
        """The largest of the blocks' (module docstring); ``None`` when not feasible."""
        if not self.feasible:
            return None
        radii = [p.spectral_radius for p in self.parts]
        return None if any(r is None for r in radii) else max(radii)

    def gradient(self, x0: np.ndarray, *, mode: int | None = None) -> crmod.CostGradient:
        """Gradient of ``x0' P_k x0`` with respect to ``Pi``: the sum of the blocks' gradients
        (:func:`~synth.problems.coupled_riccati.coupled_riccati_gradient`, same parameters)."""
        require_feasible(self, BlockRiccati)
        prob = self.problem
        x = vector(x0, prob.n, "x0")
        costs = [float(x @ P @ x) for P in self.P]
        k = objective_index(mode, costs)
        grad = np.zeros((prob.modes, prob.modes))
        for idx, part in zip(prob.blocks, self.parts):
            xc = x[list(idx)]
            if not np.any(xc):
                continue  # this block's cost is 0 at every Pi near here: no gradient
            grad += crmod.coupled_riccati_gradient(part, xc, mode=k).gradient
        return crmod.CostGradient(grad, costs[k], k)

    def gradients(self, x0: np.ndarray) -> np.ndarray:
        """Every mode's gradient, ``(N, N, N)``: the sum of the blocks'
        (:func:`~synth.problems.coupled_riccati.coupled_riccati_gradients`)."""
        require_feasible(self, BlockRiccati)
        prob = self.problem
        x = vector(x0, prob.n, "x0")
        grad = np.zeros((prob.modes, prob.modes, prob.modes))
        for idx, part in zip(prob.blocks, self.parts):
            xc = x[list(idx)]
            if np.any(xc):
                grad += crmod.coupled_riccati_gradients(part, xc)
        return grad

    def strict_lyapunov(self, eps: float = 1e-9) -> tuple[np.ndarray, ...]:
        """Each block's :meth:`~synth.problems.coupled_riccati.CoupledRiccati.strict_lyapunov` (slack
        ``eps`` times that block's own scale), side by side."""
        require_feasible(self, BlockRiccati)
        prob = self.problem
        out = [np.zeros((prob.n, prob.n)) for _ in range(prob.modes)]
        for idx, part in zip(prob.blocks, self.parts):
            for i, Pc in enumerate(part.strict_lyapunov(eps)):
                out[i][np.ix_(idx, idx)] = Pc
        return tuple(frozen_array(P) for P in out)


def _assemble(prob: BlockRiccatiProblem, Pi: np.ndarray, x: np.ndarray | None,
              parts: tuple[crmod.CoupledRiccati, ...], seconds: float) -> BlockRiccati:
    N, n = prob.modes, prob.n
    iters = sum(p.iterations for p in parts)
    newton = sum(p.newton_iterations for p in parts)
    common = {"iterations": iters, "newton_iterations": newton, "seconds": seconds, "discrete": prob.discrete,
                  "margin": prob.margin, "Pi": frozen_array(Pi), "problem": prob, "parts": parts}
    bad = [(c, p) for c, p in enumerate(parts) if p.status != crmod.FEASIBLE]
    if bad:
        c, p = next(((c, p) for c, p in bad if p.status == crmod.INFEASIBLE), bad[0])
        cert: tuple[np.ndarray, ...] = ()
        if p.status == crmod.INFEASIBLE and p.certificate:
            idx = prob.blocks[c]
            Z = [np.zeros((n, n)) for _ in range(N)]
            for i, Zc in enumerate(p.certificate):
                Z[i][np.ix_(idx, idx)] = Zc
            cert = tuple(frozen_array(z) for z in Z)
        return BlockRiccati(p.status, (), (), None, None, None, residual=math.nan,
                            reason=f"{prob._label(c)}: {p.reason}", certificate=cert, **common)
    P = [np.zeros((n, n)) for _ in range(N)]
    K = [np.zeros((prob.inputs[i], n)) for i in range(N)]
    for c, (idx, part) in enumerate(zip(prob.blocks, parts)):
        ix = np.ix_(idx, idx)
        for i in range(N):
            P[i][ix] = part.P[i]
            cols = prob.columns[c][i]
            if cols:
                K[i][np.ix_(cols, idx)] = part.K[i]
    costs = guaranteed = mode = None
    if x is not None:
        costs = tuple(float(sum(part.costs[i] for part in parts)) for i in range(N))
        mode = int(np.argmin(costs))
        guaranteed = costs[mode]
    notes = sorted({p.reason for p in parts} - {"converged"})
    reason = f"converged ({len(parts)} independent blocks of states" + (f"; {'; '.join(notes)})" if notes else ")")
    return BlockRiccati(crmod.FEASIBLE, tuple(frozen_array(M) for M in P), tuple(frozen_array(M) for M in K),
                        costs, guaranteed, mode, residual=max(p.residual for p in parts), reason=reason, **common)


def riccati_problem(
    A: np.ndarray | Sequence[np.ndarray],
    B: np.ndarray | Sequence[np.ndarray | None] | None,
    E: np.ndarray | Sequence[np.ndarray],
    F: np.ndarray | Sequence[np.ndarray | None] | None,
    *,
    modes: int | None = None,
    discrete: bool,
    margin: float = 0.0,
    reference: np.ndarray | None = None,
    dense_unknowns: int | None = None,
    split: bool = True,
) -> crmod.CoupledRiccatiProblem | BlockRiccatiProblem:
    """The coupled Riccati equations of the data, split into independent blocks of states when they
    split (module docstring), else one :class:`~synth.problems.coupled_riccati.CoupledRiccatiProblem`.

    Parameters
    ----------
    A, B, E, F, modes, discrete, margin, dense_unknowns
        As :func:`~synth.problems.coupled_riccati.coupled_riccati_problem`.
    reference : array_like, shape (n, n), optional
        A symmetric positive definite matrix of the scale of the expected ``P_i``: each block (or the
        whole) is solved in the coordinates where its part of ``reference`` is ``I``
        (:func:`coordinates_for`; ``coordinates`` of ``coupled_riccati_problem``).
    split : bool
        ``False``: one problem whatever the data (the reference route of a test or a cross-check).

    Raises
    ------
    ArgumentError
        As ``coupled_riccati_problem``; a ``reference`` of the wrong size.
    """
    ref = None
    if reference is not None:
        ref = np.asarray(reference, float)
        if ref.ndim != 2 or ref.shape[0] != ref.shape[1] or not np.all(np.isfinite(ref)):
            raise ArgumentError(f"expected a finite square matrix but found shape {ref.shape}", argument="reference")
    # the whole in the reference's coordinates (its given data, A etc., are what the blocks are read from)
    full = _problem(A, B, E, F, modes, discrete, margin, None if ref is None else coordinates_for(ref),
                    dense_unknowns)
    n = full.n
    if ref is not None and ref.shape != (n, n):
        raise ArgumentError(f"expected a finite {n} x {n} matrix but found shape {ref.shape}", argument="reference")
    blocks = state_blocks(full.A, full.B, full.E, full.F) if split else (tuple(range(n)),)
    if len(blocks) == 1:
        return full
    columns = []
    parts = []
    for idx in blocks:
        ix = np.asarray(idx)
        cols = [reaching(full.B[i], full.E[i].T @ full.F[i], idx) for i in range(full.modes)]
        columns.append(tuple(cols))
        Ac = [Ai[np.ix_(ix, ix)] for Ai in full.A]
        Bc = [full.B[i][np.ix_(ix, np.asarray(cols[i], int))] for i in range(full.modes)]
        Ec, Fc = [], []
        for i in range(full.modes):
            e = full.E[i][:, ix]
            f = full.F[i][:, np.asarray(cols[i], int)]
            rows = np.flatnonzero(np.any(e != 0, axis=1) | np.any(f != 0, axis=1))
            if not len(rows):
                rows = np.arange(1)  # an output that sees nothing of this block: one zero row
            Ec.append(e[rows])
            Fc.append(f[rows])
        T = None if ref is None else coordinates_for(ref[np.ix_(ix, ix)])
        parts.append(_problem(Ac, Bc, Ec, Fc, full.modes, discrete, margin, T, dense_unknowns))
    return BlockRiccatiProblem(full, blocks, tuple(columns), tuple(parts))


def _problem(A, B, E, F, modes, discrete, margin, T, dense_unknowns) -> crmod.CoupledRiccatiProblem:
    """``coupled_riccati_problem`` in the coordinates ``T``, or as given when ``T`` is refused (too badly
    conditioned a congruence: the coordinates only help Newton, they never change the answer)."""
    try:
        return crmod.coupled_riccati_problem(A, B, E, F, modes=modes, discrete=discrete, margin=margin,
                                             coordinates=T, dense_unknowns=dense_unknowns)
    except ArgumentError as exc:
        if T is None or exc.argument != "coordinates":
            raise
    return crmod.coupled_riccati_problem(A, B, E, F, modes=modes, discrete=discrete, margin=margin,
                                         dense_unknowns=dense_unknowns)


__all__ = ["BlockRiccati", "BlockRiccatiProblem", "coordinates_for", "reaching", "riccati_problem", "state_blocks",
           "weight_blocks"]
