"""Every member of a network on its own channel: the sum of the sampled LQR costs, a lower bound.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from synth.errors import ArgumentError
from synth.linear import LinearModel, sym
from synth.sampling import QuadraticCost


@dataclass(frozen=True, eq=False)
class DedicatedChannels:
    """Every member on its own channel (:func:`dedicated_channels`).

    Attributes
    ----------
    P, K : tuple of ndarray
        Sampled LQR solution and gain per member.
    costs : tuple of float
        ``x0_m' P_m x0_m``.
    total : float
        Their sum: a lower bound of the cost of any shared-channel policy.
    """

    P: tuple[np.ndarray, ...]
    K: tuple[np.ndarray, ...]
    costs: tuple[float, ...]
    total: float


def dedicated_channels(
    sampled: Sequence[LinearModel],
    costs: Sequence[QuadraticCost],
    x0: Sequence[np.ndarray],
) -> DedicatedChannels:
    """Sum of the members' sampled LQR costs: the cost with one channel per member.

    Member ``m`` alone, its input held over each period: the discrete LQR of
    ``(Ad_m, Bd_m)`` with the exact sampled cost ``Wd_m`` (seed 002 Theorem 2),
    ``scipy.linalg.solve_discrete_are`` with the cross term.

    Why it is a lower bound: on the shared channel, member ``m`` still applies a
    piecewise-constant input ``v_m(k)`` on the sampling grid (refreshed only in
    its slots, held otherwise), and its cost ``sum_k [x_m; v_m]' Wd_m [x_m; v_m]``
    depends on its own input sequence only.  Whatever the coordinator and the
    inputs, this sequence is one of the sequences the dedicated LQR minimizes
    over (all sequences on the grid, the held ones included), so member ``m``'s
    cost is at least ``x0_m' P_m x0_m``; the network cost is the sum over the
    members.  Equality needs every member to receive its LQR input at every
    step, which one channel cannot do unless ``M = 1``.

    Parameters
    ----------
    sampled : sequence of LinearModel
        ``(Ad_m, Bd_m)`` (``NetworkModel.sampled``).
    costs : sequence of QuadraticCost
        ``Wd_m`` (``NetworkModel.member_costs``).
    x0 : sequence of array_like
        ``x0_m``.

    Raises
    ------
    ArgumentError
        Mismatched lengths or sizes, or a member without a stabilizing solution.
    """
    if not len(sampled) == len(costs) == len(x0):
        raise ArgumentError(f"expected one model, cost and x0 per member but found {len(sampled)}, "
                            f"{len(costs)} and {len(x0)}", argument="x0")
    Ps, Ks, cs = [], [], []
    for m, (mod, c, x) in enumerate(zip(sampled, costs, x0)):
        if c.n != mod.n or c.m != mod.m:
            raise ArgumentError(f"expected a cost on n={mod.n}, m={mod.m} but found n={c.n}, m={c.m}",
                                argument=f"costs[{m}]")
        xv = np.asarray(x, float).ravel()
        if xv.size != mod.n:
            raise ArgumentError(f"expected {mod.n} entries but found {xv.size}", argument=f"x0[{m}]")
        try:
            P = scipy.linalg.solve_discrete_are(mod.A, mod.B, c.Q, c.R, s=c.N)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ArgumentError(f"expected a stabilizable, detectable member but the Riccati equation has "
                                f"no stabilizing solution ({exc})", argument=f"sampled[{m}]") from None
        P = sym(P)
        K = np.linalg.solve(c.R + mod.B.T @ P @ mod.B, mod.B.T @ P @ mod.A + c.N.T)
        Ps.append(P)
        Ks.append(K)
        cs.append(float(xv @ P @ xv))
    return DedicatedChannels(tuple(Ps), tuple(Ks), tuple(cs), float(sum(cs)))
