"""The per-mode data of a switched system and the Riccati step every reference is built of.

:class:`ModeData` holds the validated modes ``(A_i, B_i)`` as one model and the costs ``W_i``;
the checks of schedules, initial states and counts name their argument.  :func:`riccati_step` is
the step ``rho_i(P)``, ``K_i(P)`` of :mod:`synth.synthesis.schedules` (:func:`riccati_batch` on a
stack of ``P``), and :func:`stage_weight` the stage cost of a gain as a form in ``x``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from synth.errors import ArgumentError
from synth.linear import DISCRETE_STEP, LinearModel, SwitchedModel, sym
from synth.sampling import QuadraticCost

#: Statuses, after :mod:`synth.synthesis.result`.
OPTIMAL = "optimal"
INFEASIBLE = "infeasible"


@dataclass(frozen=True, eq=False)
class ModeData:
    """The validated per-mode data of a switched system (:func:`mode_data`): its discrete modes
    ``(A_i, B_i)`` as one model and the stage costs ``W_i``.

    Attributes
    ----------
    plant : SwitchedModel or LinearModel
        The modes: a :class:`~synth.linear.SwitchedModel`, or for one mode (a schedule of one
        plant) the :class:`~synth.linear.LinearModel` it is; :attr:`A` and :attr:`B` read it.
    W : tuple of QuadraticCost
        ``W_i`` on ``(x, u)``: the stage cost of mode ``i``.
    """

    plant: SwitchedModel | LinearModel
    W: tuple[QuadraticCost, ...]
    A: tuple[np.ndarray, ...] = field(init=False, repr=False)
    B: tuple[np.ndarray, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        switched = isinstance(self.plant, SwitchedModel)
        # The plant's own arrays (read-only), as a tuple per mode: read in the schedules' inner loops.
        object.__setattr__(self, "A", self.plant.A if switched else (self.plant.A,))
        object.__setattr__(self, "B", self.plant.B if switched else (self.plant.B,))

    @property
    def N(self) -> int:
        return len(self.A)

    @property
    def n(self) -> int:
        return self.plant.n

    @property
    def m(self) -> int:
        return self.plant.m


def modes_plant(A: Sequence[np.ndarray], B: Sequence[np.ndarray], period: float | None = None
                ) -> SwitchedModel | LinearModel:
    """Discrete modes ``(A_i, B_i)`` (one or more, validated) as the model :class:`ModeData` holds:
    a :class:`~synth.linear.SwitchedModel` of ``period`` (:data:`~synth.linear.DISCRETE_STEP` when
    not known: the schedules do not depend on the step), the :class:`~synth.linear.LinearModel` of
    the one mode."""
    step = DISCRETE_STEP if period is None else period
    if len(A) == 1:
        return LinearModel(A[0], B[0], step)
    return SwitchedModel(tuple(A), tuple(B), step)


def mode_data(A: Sequence[np.ndarray] | SwitchedModel | LinearModel, B: Sequence[np.ndarray] | None,
              costs: Sequence[QuadraticCost]) -> ModeData:
    """The modes ``(A_i, B_i)`` and their costs, validated (``ArgumentError`` naming ``A[i]``,
    ``B[i]``, ``costs[i]``).  ``A`` may be the discrete model itself with ``B=None`` (a network's
    :attr:`~synth.network.NetworkModel.switched`)."""
    period = None
    if isinstance(A, (SwitchedModel, LinearModel)):
        if B is not None:
            raise ArgumentError("expected B=None with a model (its modes hold B)", argument="B")
        if not A.is_discrete:
            raise ArgumentError("expected the discrete-time modes (a sampled model) but found a "
                                "continuous-time one", argument="A")
        period = A.period
        A, B = (A.A, A.B) if isinstance(A, SwitchedModel) else ([A.A], [A.B])
    A, B, costs = list(A), list(B), list(costs)
    if not A:
        raise ArgumentError("expected at least one mode but found none", argument="A")
    if not len(A) == len(B) == len(costs):
        raise ArgumentError(f"expected one A, B and cost per mode but found {len(A)}, {len(B)} and "
                            f"{len(costs)}", argument="costs")
    As, Bs = [], []
    for i, (a, b, c) in enumerate(zip(A, B, costs)):
        a = np.asarray(a, float)
        b = np.asarray(b, float)
        if a.ndim != 2 or a.shape[0] != a.shape[1]:
            raise ArgumentError(f"expected a square matrix but found shape {a.shape}", argument=f"A[{i}]")
        if a.shape != np.shape(As[0] if As else a):
            raise ArgumentError(f"expected shape {As[0].shape} (as A[0]) but found {a.shape}",
                                argument=f"A[{i}]")
        if b.ndim != 2 or b.shape[0] != a.shape[0] or (Bs and b.shape != Bs[0].shape):
            want = (a.shape[0], Bs[0].shape[1] if Bs else "m")
            raise ArgumentError(f"expected shape {want} but found {b.shape}", argument=f"B[{i}]")
        if not isinstance(c, QuadraticCost):
            raise ArgumentError(f"expected a QuadraticCost but found {type(c).__name__}",
                                argument=f"costs[{i}]")
        if c.n != a.shape[0] or c.m != b.shape[1]:
            raise ArgumentError(f"expected a cost on n={a.shape[0]}, m={b.shape[1]} but found "
                                f"n={c.n}, m={c.m}", argument=f"costs[{i}]")
        ev = np.linalg.eigvalsh(c.R)
        if ev.min() <= 1e-12 * max(1.0, float(np.abs(ev).max())):
            raise ArgumentError(f"expected an input weight R_{i} > 0 but found smallest eigenvalue "
                                f"{ev.min():.3g}", argument=f"costs[{i}]")
        As.append(a)
        Bs.append(b)
    return ModeData(modes_plant(As, Bs, period), tuple(costs))


def check_schedule(schedule: Sequence[int], N: int, argument: str = "schedule") -> tuple[int, ...]:
    """``schedule`` as a tuple of mode indices in ``0..N-1`` (not empty), or ``ArgumentError`` naming ``argument``."""
    s = tuple(schedule)
    if not s:
        raise ArgumentError("expected at least one mode but found an empty schedule", argument=argument)
    for k, i in enumerate(s):
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < N:
            raise ArgumentError(f"expected mode indices in 0..{N - 1} but found {i!r} at position {k}",
                                argument=argument)
    return tuple(int(i) for i in s)


def check_x0(x0: np.ndarray, n: int) -> np.ndarray:
    """``x0`` as ``n`` finite floats, or ``ArgumentError`` naming ``x0``."""
    x = np.asarray(x0, float).ravel()
    if x.size != n or not np.all(np.isfinite(x)):
        raise ArgumentError(f"expected {n} finite entries but found {x.size}", argument="x0")
    return x


def check_count(value, argument: str, limit: int, low: int = 1) -> int:
    """``value`` as an integer in ``low..limit``, or ``ArgumentError`` naming ``argument``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not low <= value <= limit:
        raise ArgumentError(f"expected an integer in {low}..{limit} but found {value!r}", argument=argument)
    return int(value)


def quadratic_forms(X: np.ndarray, Ps: np.ndarray) -> np.ndarray:
    """``x_s' P_h x_s`` for states ``X`` (``(S, n)``) and matrices ``Ps`` (``(H, n, n)``): shape ``(S, H)``.

    One matrix product of the states' outer products ``x_s x_s'`` (flattened) with the flattened
    ``P_h`` (``np.einsum`` without a contraction path loops in C over all four indices: relaxed DP
    spent half its time there; a batched ``X @ P_h`` is three times slower than this product).
    """
    S = X.shape[0]
    XX = (X[:, :, None] * X[:, None, :]).reshape(S, -1)
    return XX @ Ps.reshape(Ps.shape[0], -1).T


def quadratic_form(x: np.ndarray, Ps: np.ndarray) -> np.ndarray:
    """``x' P_h x`` for one state ``x`` and a stack ``Ps`` (``(H, n, n)``): shape ``(H,)``."""
    return (Ps @ x) @ x


@dataclass(frozen=True, eq=False)
class RiccatiStep:
    """``rho(P)`` and its gain ``K(P)`` (:func:`riccati_step`)."""

    P: np.ndarray
    K: np.ndarray


def riccati_step(A: np.ndarray, B: np.ndarray, cost: QuadraticCost, P: np.ndarray) -> RiccatiStep:
    """One step of the discrete Riccati recursion, ``rho(P)`` and ``K(P)`` (module docstring).

    The cost-to-go of one step of ``(A, B)`` with stage cost ``cost`` followed
    by ``x'Px``, minimized over the input, and its minimizing gain
    (``u = -K x``): the dynamic-programming step of LQR.
    """
    Pn, K = riccati_pair(np.asarray(A, float), np.asarray(B, float), cost, np.asarray(P, float))
    return RiccatiStep(Pn, K)


def riccati_pair(A: np.ndarray, B: np.ndarray, cost: QuadraticCost, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(rho(P), K(P))`` of validated float arrays (:func:`riccati_step` without the conversions)."""
    PB = P @ B
    G = cost.R + B.T @ PB
    H = A.T @ PB + cost.N
    K = np.linalg.solve(G, H.T)
    return sym(cost.Q + A.T @ P @ A - H @ K), K


def riccati_batch(A: np.ndarray, B: np.ndarray, cost: QuadraticCost, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`riccati_step` on a stack of matrices ``P`` (shape ``(H, n, n)``)."""
    PB = P @ B
    G = cost.R[None] + B.T[None] @ PB
    Hm = A.T[None] @ PB + cost.N[None]
    K = np.linalg.solve(G, np.transpose(Hm, (0, 2, 1)))
    Pn = cost.Q[None] + A.T[None] @ P @ A[None] - Hm @ K
    return sym(Pn), K


def stage_weight(cost: QuadraticCost, K: np.ndarray) -> np.ndarray:
    """``[I; -K]' W [I; -K]``: the stage cost of ``u = -K x`` as a form in ``x``."""
    T = np.vstack([np.eye(cost.n), -K])
    return sym(T.T @ cost.W @ T)
