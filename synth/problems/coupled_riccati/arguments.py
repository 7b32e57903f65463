"""Argument checking of the coupled Riccati equations.

Per-mode matrices (a sequence or one matrix common to the modes), Metzler matrices, start
gains, initial states and objective modes; every error names its Python argument.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from synth import tolerances
from synth.errors import ArgumentError

if TYPE_CHECKING:
    from synth.problems.coupled_riccati.problem import CoupledRiccatiProblem


def mode_counts(**mats: Any) -> set[int]:
    """Lengths of the arguments given per mode (a sequence of matrices or a 3-D array)."""
    counts = set()
    for M in mats.values():
        if M is None:
            continue
        if isinstance(M, np.ndarray):
            if M.ndim == 3:
                counts.add(M.shape[0])
        elif isinstance(M, (list, tuple)) and len(M) and (M[0] is None or np.ndim(M[0]) == 2):
            counts.add(len(M))
    return counts


def count_modes(modes: int | None, **mats: Any) -> int:
    counts = mode_counts(**mats)
    if modes is not None:
        counts.add(int(modes))
    if len(counts) > 1:
        raise ArgumentError(f"expected one number of modes but found {sorted(counts)} among A, B, E, F "
                            "and modes", argument="E")
    if not counts:
        raise ArgumentError("expected per-mode matrices (a sequence) or the number of modes but found only "
                            "common matrices", argument="modes")
    N = counts.pop()
    if N < 1:
        raise ArgumentError(f"expected at least 1 mode but found {N}", argument="E")
    return N


def per_mode(M: Any, N: int, name: str, *, rows: int | None = None, allow_none: bool = False) -> list:
    def one(v: Any, label: str) -> np.ndarray:
        if v is None:
            if not allow_none:
                raise ArgumentError("expected a matrix but found None", argument=label)
            return np.zeros((rows if rows is not None else 0, 0))
        try:
            a = np.array(v, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentError(f"expected a matrix of numbers but found {v!r:.60}",
                                argument=label) from None
        if a.ndim != 2:
            raise ArgumentError(f"expected a 2-D matrix but found {a.ndim} dimensions", argument=label)
        if a.size and not np.all(np.isfinite(a)):
            raise ArgumentError("expected finite entries but found inf or nan", argument=label)
        return a

    if M is None:
        return [one(None, name) for _ in range(N)]
    if isinstance(M, np.ndarray) and M.ndim == 3 or isinstance(M, (list, tuple)) and len(M) and (
            M[0] is None or np.ndim(M[0]) == 2):
        if len(M) != N:
            raise ArgumentError(f"expected {N} matrices (one per mode) but found {len(M)}", argument=name)
        return [one(v, f"{name}[{i}]") for i, v in enumerate(M)]
    a = one(M, name)
    return [a] * N


def check_metzler(Pi: Any, N: int, *, discrete: bool) -> np.ndarray:
    try:
        P = np.array(Pi, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a {N} x {N} matrix of numbers but found {Pi!r:.60}",
                            argument="Pi") from None
    if P.shape != (N, N):
        raise ArgumentError(f"expected a {N} x {N} Metzler matrix but found shape {P.shape}", argument="Pi")
    if not np.all(np.isfinite(P)):
        raise ArgumentError("expected finite entries but found inf or nan", argument="Pi")
    off = P[~np.eye(N, dtype=bool)]
    low = float(P.min()) if discrete else (float(off.min()) if off.size else 0.0)
    if low < -tolerances.METZLER_STRUCTURE:
        raise ArgumentError(f"expected nonnegative {'entries' if discrete else 'off-diagonal entries'} but "
                            f"found {low:.6g}", argument="Pi")
    target = 1.0 if discrete else 0.0
    dev = float(np.abs(P.sum(axis=0) - target).max())
    if dev > tolerances.METZLER_STRUCTURE:
        raise ArgumentError(f"expected columns summing to {target:g} but found a deviation of {dev:.3g}",
                            argument="Pi")
    if discrete:
        P = np.clip(P, 0.0, None)
    else:
        P = np.where(np.eye(N, dtype=bool), P, np.clip(P, 0.0, None))
    return P + 0.0


def check_start(prob: CoupledRiccatiProblem, start: Any) -> np.ndarray:
    if not isinstance(start, (list, tuple)) or len(start) != prob.modes:
        raise ArgumentError(f"expected {prob.modes} gains (one per mode) but found {start!r:.60}",
                            argument="start")
    K = np.zeros((prob.modes, prob._B.shape[2], prob.n))
    for i, Ki in enumerate(start):
        mi = prob.inputs[i]
        a = np.zeros((0, prob.n)) if Ki is None else np.array(Ki, dtype=float)
        if a.size == 0 and mi == 0:
            continue
        if a.shape != (mi, prob.n) or not np.all(np.isfinite(a)):
            raise ArgumentError(f"expected a finite {mi} x {prob.n} gain for mode {i + 1} but found shape "
                                f"{a.shape}", argument="start")
        K[i, :mi] = a
    return prob._K_in(K)


def vector(x: Any, n: int, name: str) -> np.ndarray:
    try:
        v = np.array(x, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ArgumentError(f"expected {n} numbers but found {x!r:.60}", argument=name) from None
    if v.size != n or not np.all(np.isfinite(v)):
        raise ArgumentError(f"expected {n} finite numbers but found {v.size}", argument=name)
    return v


def objective_index(mode: Any, costs: Sequence[float]) -> int:
    """The objective mode: ``mode`` checked against the ``N = len(costs)`` modes, or the cheapest."""
    N = len(costs)
    if mode is None:
        return int(np.argmin(costs))
    if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)) or not 0 <= mode < N:
        raise ArgumentError(f"expected a mode in 0..{N - 1} but found {mode!r}", argument="mode")
    return int(mode)
