"""Several sampled plants sharing one network channel, as one switched linear system.

Seed 002 closes with this setting (after G. S. Deaecto, M. Souza, J. C.
Geromel, "Discrete-time switched linear systems state feedback design with
application to networked control", IEEE TAC 60(3), 2015): ``M`` plants share
one channel; at each sampling instant the coordinator ``sigma`` picks the one
plant that receives a fresh input, the others keep the input they last
received (zero-order hold across periods).

Model
-----
Member ``m`` is a continuous plant ``x_m' = A_m x_m + B_m u_m`` with output
``z_m = E_m x_m + F_m u_m`` and initial state ``x0_m``; every member has the
same number of inputs ``q`` (states and inputs are deviations from the member's
operating point).  Sampled exactly with period ``T`` (seed 002,
Theorem 2, :mod:`synth.sampling`): ``x_m(k+1) = Ad_m x_m(k) + Bd_m v_m(k)`` and
``integral_{kT}^{(k+1)T} |z_m|^2 dt = [x_m(k); v_m(k)]' Wd_m [x_m(k); v_m(k)]``
for the input ``v_m(k)`` held on ``[kT, (k+1)T)``.  The augmented state is

    xi_k = [x_1(k); ...; x_M(k); v_1(k-1); ...; v_M(k-1)],   v_m(-1) = 0,

and mode ``i`` ("member ``i`` gets the channel") is

    v_i(k) = w_k,   v_m(k) = v_m(k-1)  (m != i),
    xi_{k+1} = A_i xi_k + B_i w_k.

Per-mode cost
-------------
Let ``C_m^i`` be the 0/1 matrix that picks ``[x_m(k); v_m(k)]`` out of
``[xi_k; w_k]`` in mode ``i`` (``v_m(k)`` is the held block of ``xi_k`` for
``m != i``, ``w_k`` for ``m = i``).  The members' integrals add, so over one
period

    sum_m integral |z_m|^2 dt = [xi; w]' W_i [xi; w],   W_i = sum_m C_m^i' Wd_m C_m^i,

a :class:`~synth.sampling.QuadraticCost` on ``(xi, w)``, and the continuous
cost of the whole network is ``sum_k`` of the stage costs of the modes used
(exactly, no quadrature).  Its factor ``(E_i, F_i)`` stacks the members'
rank-trimmed factors ``[Ed_m Fd_m]`` of ``Wd_m`` (:meth:`QuadraticCost.factor`)
placed on the columns that ``C_m^i`` picks: ``[E_i F_i]'[E_i F_i] = W_i`` to
rounding, of rank ``sum_m rank Wd_m`` (the members' variables are disjoint),
and with exact zero columns on ``v_i(k-1)``.

The overwritten input
---------------------
In mode ``i`` the block ``v_i(k-1)`` of ``xi_k`` is overwritten: ``A_i`` and
``E_i`` have zero columns there, so every cost-to-go of mode ``i``, and every
Lyapunov matrix ``P_i`` of a Lyapunov-Metzler certificate that is tight, is
singular along it (:meth:`NetworkModel.overwritten`).  See
:func:`synth.synthesis.schedules.lift_certificate` for how a certificate with
``P_i > 0`` is obtained from such ``P_i``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from synth import tolerances
from synth.errors import ArgumentError
from synth.linear import LinearModel, SwitchedModel, as_model
from synth.sampling import QuadraticCost, discretize, discretize_cost

if TYPE_CHECKING:
    from synth.plants.base import Plant

__all__ = ["Member", "NetworkModel", "NetworkState", "network_model"]


def _matrix(value: object, argument: str, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a matrix of numbers but found {value!r:.60}", argument=argument) from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2:
        raise ArgumentError(f"expected a 2-D matrix but found {arr.ndim} dimensions", argument=argument)
    if not np.all(np.isfinite(arr)):
        raise ArgumentError("expected finite entries but found NaN or infinity", argument=argument)
    want = (arr.shape[0] if rows is None else rows, arr.shape[1] if cols is None else cols)
    if arr.shape != want:
        raise ArgumentError(f"expected shape {want} but found {arr.shape}", argument=argument)
    return arr


def _vector(value: object, argument: str, length: int) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a list of numbers but found {value!r:.60}", argument=argument) from None
    if arr.size != length:
        raise ArgumentError(f"expected {length} entries but found {arr.size}", argument=argument)
    if not np.all(np.isfinite(arr)):
        raise ArgumentError("expected finite entries but found NaN or infinity", argument=argument)
    return arr


def _frozen(arr: np.ndarray) -> np.ndarray:
    out = np.array(arr, dtype=float, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Member:
    """One plant on the shared channel: the one type of a network member, from the spec's
    ``[[plant.members]]`` (:func:`synth.spec.plant_model`), from Python, and rebuilt from an
    artifact (:func:`synth.checks.network.rebuild_network`).  Its sizes are checked here, once.

    Parameters
    ----------
    model : LinearModel or control.StateSpace
        Continuous-time plant ``(A_m, B_m)`` (of a built-in plant: its linearization at ``x_eq``, ``u_eq``).
    E, F : array_like, shapes (p, n_m) and (p, q)
        Continuous cost output ``z_m = E_m x_m + F_m u_m`` (``x_m``, ``u_m``: deviations from the
        operating point).
    x0 : array_like, shape (n_m,)
        Initial state, absolute (the plant's own state, as ``[[plant.members]] x0`` and the
        artifact's ``network.members[i].x0`` give it); :attr:`deviation` is ``x0 - x_eq``.
    name : str
        Label used in reports.
    plant : Plant or None
        The built-in nonlinear plant the model linearizes (``None``: a plant given by its matrices).
    x_eq, u_eq : array_like or None
        Operating point, shapes ``(n_m,)`` and ``(q,)`` (``None``: zeros).

    Raises
    ------
    ArgumentError
        A discrete-time ``model``, or a size that does not match it (naming ``E``, ``F``,
        ``x0``, ``x_eq``, ``u_eq``).
    """

    model: LinearModel
    E: np.ndarray
    F: np.ndarray
    x0: np.ndarray
    name: str = ""
    plant: Plant | None = None
    x_eq: np.ndarray | None = None
    u_eq: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", as_model(self.model))
        if self.model.is_discrete:
            raise ArgumentError(f"expected a continuous-time model but found one sampled with period "
                                f"{self.model.period:g} (the network samples every member itself)",
                                argument="model")
        n, q = self.model.n, self.model.m
        E = _matrix(self.E, "E", cols=n)
        F = _matrix(self.F, "F", rows=E.shape[0], cols=q)
        object.__setattr__(self, "E", _frozen(E))
        object.__setattr__(self, "F", _frozen(F))
        object.__setattr__(self, "x0", _frozen(_vector(self.x0, "x0", n)))
        object.__setattr__(self, "x_eq", _frozen(np.zeros(n) if self.x_eq is None else _vector(self.x_eq, "x_eq", n)))
        object.__setattr__(self, "u_eq", _frozen(np.zeros(q) if self.u_eq is None else _vector(self.u_eq, "u_eq", q)))

    @property
    def n(self) -> int:
        """Number of states."""
        return self.model.n

    @property
    def q(self) -> int:
        """Number of inputs."""
        return self.model.m

    @property
    def deviation(self) -> np.ndarray:
        """``x0 - x_eq``: the initial state of the linear model (the member's block of ``xi_0``)."""
        return self.x0 - self.x_eq


@dataclass(frozen=True, eq=False)
class NetworkState:
    """An augmented state split by member (:meth:`NetworkModel.split`)."""

    states: tuple[np.ndarray, ...]
    held: tuple[np.ndarray, ...]


@dataclass(frozen=True, eq=False)
class NetworkModel:
    """The members on one channel as a switched system with ``M`` modes (module docstring).

    Build it with :func:`network_model`.

    Attributes
    ----------
    members : tuple of Member
    switched : SwitchedModel
        The modes: ``A_i`` (``(n, n)``) and ``B_i`` (``(n, q)``) of mode ``i`` (member ``i``
        served), discrete with step ``T``, and their outputs ``(E_i, F_i)`` with
        ``[E_i F_i]'[E_i F_i] = W_i``; :attr:`A`, :attr:`B`, :attr:`period` and
        :attr:`factors` read it.
    costs : tuple of QuadraticCost
        ``W_i`` on ``(xi, w)``: the exact cost of the period in mode ``i``.
    x0 : ndarray
        ``xi_0 = [x0_1 - x_eq_1; ...; x0_M - x_eq_M; 0; ...; 0]`` (:attr:`Member.deviation`).
    states, inputs : tuple of (int, int)
        ``(first, last + 1)`` of member ``m``'s state block and held-input
        block in ``xi``.
    sampled : tuple of LinearModel
        ``(Ad_m, Bd_m)`` per member.
    member_costs : tuple of QuadraticCost
        ``Wd_m`` per member (on ``(x_m, v_m)``).
    """

    members: tuple[Member, ...]
    switched: SwitchedModel
    costs: tuple[QuadraticCost, ...]
    x0: np.ndarray
    states: tuple[tuple[int, int], ...]
    inputs: tuple[tuple[int, int], ...]
    sampled: tuple[LinearModel, ...] = field(repr=False)
    member_costs: tuple[QuadraticCost, ...] = field(repr=False)

    @property
    def modes(self) -> int:
        """Number of modes (= members)."""
        return len(self.members)

    @property
    def A(self) -> tuple[np.ndarray, ...]:
        """``A_i`` of mode ``i`` (``switched.A``)."""
        return self.switched.A

    @property
    def B(self) -> tuple[np.ndarray, ...]:
        """``B_i`` of mode ``i`` (``switched.B``)."""
        return self.switched.B

    @property
    def factors(self) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        """``(E_i, F_i)`` of mode ``i``, ``[E_i F_i]'[E_i F_i] = W_i`` (``switched.outputs``)."""
        return self.switched.outputs

    @property
    def period(self) -> float:
        """Sampling period ``T`` in seconds (``switched.period``)."""
        return self.switched.period

    @property
    def n(self) -> int:
        """Dimension of the augmented state ``xi``."""
        return self.switched.n

    @property
    def q(self) -> int:
        """Dimension of the fresh input ``w``."""
        return self.switched.m

    def _xi(self, xi: np.ndarray) -> np.ndarray:
        return _vector(xi, "xi", self.n)

    def split(self, xi: np.ndarray) -> NetworkState:
        """Member states ``x_m`` and held inputs ``v_m(k-1)`` of the augmented state ``xi``."""
        x = self._xi(xi)
        return NetworkState(tuple(x[a:b].copy() for a, b in self.states),
                            tuple(x[a:b].copy() for a, b in self.inputs))

    def member_state(self, xi: np.ndarray, member: int) -> np.ndarray:
        """``x_m`` out of ``xi``."""
        a, b = self.states[self._member(member)]
        return self._xi(xi)[a:b].copy()

    def held_input(self, xi: np.ndarray, member: int) -> np.ndarray:
        """``v_m(k-1)`` out of ``xi``: the input member ``m`` applies unless it is served."""
        a, b = self.inputs[self._member(member)]
        return self._xi(xi)[a:b].copy()

    def augment(self, states: Sequence[np.ndarray], held: Sequence[np.ndarray] | None = None) -> np.ndarray:
        """``xi`` from member states and held inputs (zero held inputs by default)."""
        if len(states) != self.modes:
            raise ArgumentError(f"expected {self.modes} member states but found {len(states)}",
                                argument="states")
        xi = np.zeros(self.n)
        for m, (a, b) in enumerate(self.states):
            xi[a:b] = _vector(states[m], f"states[{m}]", b - a)
        if held is not None:
            if len(held) != self.modes:
                raise ArgumentError(f"expected {self.modes} held inputs but found {len(held)}",
                                    argument="held")
            for m, (a, b) in enumerate(self.inputs):
                xi[a:b] = _vector(held[m], f"held[{m}]", b - a)
        return xi

    def overwritten(self, mode: int) -> np.ndarray:
        """Orthonormal basis ``(n, q)`` of the block ``v_i(k-1)`` that mode ``i`` overwrites.

        ``A_i`` and ``E_i`` vanish on it, so mode ``i``'s cost-to-go does not
        depend on it (module docstring).
        """
        a, b = self.inputs[self._member(mode, "mode")]
        V = np.zeros((self.n, b - a))
        V[a:b, :] = np.eye(b - a)
        return V

    def step(self, xi: np.ndarray, w: np.ndarray, mode: int) -> np.ndarray:
        """``A_i xi + B_i w``."""
        i = self._member(mode, "mode")
        return self.A[i] @ self._xi(xi) + self.B[i] @ _vector(w, "w", self.q)

    def stage_cost(self, xi: np.ndarray, w: np.ndarray, mode: int) -> float:
        """``[xi; w]' W_i [xi; w]``: the exact integral of ``sum_m |z_m|^2`` over the period."""
        i = self._member(mode, "mode")
        return self.costs[i].stage(self._xi(xi), _vector(w, "w", self.q))

    def _member(self, m: int, argument: str = "member") -> int:
        if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 0 <= m < self.modes:
            raise ArgumentError(f"expected an index in 0..{self.modes - 1} but found {m!r}", argument=argument)
        return int(m)




def network_model(members: Sequence[Member], period: float) -> NetworkModel:
    """Augmented switched model of members sharing one channel (module docstring).

    Implements the hold-until-served networked model of Deaecto, Souza and
    Geromel (IEEE TAC 60(3), 2015, section V) with each member sampled and its
    cost integrated exactly by seed 002 Theorem 2 (eqs. (59)-(64)).

    Parameters
    ----------
    members : sequence of Member
        At least two, all with the same number of inputs.
    period : float
        Sampling period ``T > 0`` in seconds.

    Returns
    -------
    NetworkModel

    Raises
    ------
    ArgumentError
        Fewer than two members, an entry that is not a :class:`Member`,
        members with different numbers of inputs, a bad period.
    """
    members = tuple(members)
    if len(members) < 2:
        raise ArgumentError(f"expected at least 2 members sharing the channel but found {len(members)}",
                            argument="members")
    for m, mem in enumerate(members):
        if not isinstance(mem, Member):
            raise ArgumentError(f"expected a Member but found {type(mem).__name__}", argument=f"members[{m}]")
    q = members[0].q
    for m, mem in enumerate(members[1:], start=1):
        if mem.q != q:
            raise ArgumentError(
                f"expected the same number of inputs in every member (the coordinator sends one input "
                f"vector at a time) but found {q} in members[0] and {mem.q} in members[{m}]",
                argument=f"members[{m}].model")
    try:
        T = float(period)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a number of seconds but found {period!r}", argument="period") from None
    if not np.isfinite(T) or T <= 0:
        raise ArgumentError(f"expected a sampling period > 0 seconds but found {period!r}", argument="period")

    M = len(members)
    sizes = [mem.n for mem in members]
    nx = sum(sizes)
    n = nx + M * q
    states, inputs = [], []
    a = 0
    for s in sizes:
        states.append((a, a + s))
        a += s
    for m in range(M):
        inputs.append((nx + m * q, nx + (m + 1) * q))

    sampled, mcosts, mfactors = [], [], []
    for m, mem in enumerate(members):
        sampled.append(discretize(mem.model, T))
        c = discretize_cost(mem.model, QuadraticCost.from_output(mem.E, mem.F), T)
        # Every reference and design needs the held input weighed (R > 0): an F of zero, or of entries so
        # small that F'F underflows, leaves the member's Riccati equations without a solution.
        lam = np.linalg.eigvalsh(c.R)
        scale = max(float(np.abs(c.W).max()), 1e-300)
        if not (np.all(np.isfinite(lam)) and lam.min() > tolerances.INPUT_WEIGHT * scale):
            label = f"member {m + 1}" + (f" ('{mem.name}')" if mem.name else "")
            raise ArgumentError(f"expected the sampled cost of {label} to weigh its input (R > 0) but found smallest "
                                f"eigenvalue {lam.min():.3g} of R (largest weight {float(np.abs(c.W).max()):.3g}): F "
                                "must weigh every input, with entries well inside the floating-point range",
                                argument="members")
        mcosts.append(c)
        mfactors.append(c.factor())

    A_modes, B_modes, costs, factors = [], [], [], []
    for i in range(M):
        A = np.zeros((n, n))
        B = np.zeros((n, q))
        erows, frows = [], []
        W = np.zeros((n + q, n + q))
        for m in range(M):
            xs = slice(*states[m])
            Ad, Bd = sampled[m].A, sampled[m].B
            A[xs, xs] = Ad
            # Columns of [xi; w] holding v_m(k): w when m is served, its held block otherwise.
            vcols = np.arange(n, n + q) if m == i else np.arange(*inputs[m])
            if m == i:
                B[xs, :] = Bd
            else:
                A[xs, slice(*inputs[m])] = Bd
                A[slice(*inputs[m]), slice(*inputs[m])] = np.eye(q)
            cols = np.concatenate([np.arange(*states[m]), vcols])
            W[np.ix_(cols, cols)] += mcosts[m].W
            Ed, Fd = mfactors[m]
            row = np.zeros((Ed.shape[0], n + q))
            row[:, np.arange(*states[m])] = Ed
            row[:, vcols] = Fd
            erows.append(row[:, :n])
            frows.append(row[:, n:])
        B[slice(*inputs[i]), :] = np.eye(q)
        A_modes.append(A)
        B_modes.append(B)
        costs.append(QuadraticCost(W, n))
        factors.append((np.vstack(erows), np.vstack(frows)))

    x0 = np.zeros(n)
    for m, mem in enumerate(members):
        x0[slice(*states[m])] = mem.deviation
    switched = SwitchedModel(tuple(A_modes), tuple(B_modes), T, outputs=tuple(factors))
    return NetworkModel(members, switched, tuple(costs), _frozen(x0), tuple(states), tuple(inputs), tuple(sampled),
                        tuple(mcosts))
