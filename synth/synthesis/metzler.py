"""The grid of Metzler matrices of the Lyapunov-Metzler H2 design (seed 002, section 3.3).

The conditions of Theorems 1 and 3 are LMIs once the Metzler matrix ``Pi`` is fixed; the
seed searches ``Pi`` on a grid ("busca exaustiva", feasible because the system has only two
subsystems).  This module builds that grid; :mod:`synth.synthesis.grid` evaluates it.

Two modes (eq. (77)): ``Pi = [[p, 1-q], [1-p, q]]`` in discrete time with
``p, q`` in ``{0, h, 2h, ...} U {1}``; ``Pi = [[-p, q], [p, -q]]`` in continuous
time with ``p, q`` in ``{0, h, 2h, ...} U {max}``.  Points are ordered with
``p`` major: point ``a * len(q) + b`` is ``(p[a], q[b])``.

``N > 2`` modes: each column of ``Pi`` independently.  Discrete time: the
column lies on the probability simplex with step ``h = 1/k`` (``C(k + N - 1,
N - 1)`` columns, so ``C(k + N - 1, N - 1)^N`` points); continuous time: its
``N - 1`` off-diagonal entries on ``{0, h, ..., max}`` and the diagonal their
negated sum (``(len(values))^((N - 1) N)`` points).  Both grids contain
``Pi = I`` (discrete) and ``Pi = 0`` (continuous), where the conditions
decouple into the single-mode H2 problems, so the switched guaranteed cost is
never above the best single-mode cost.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from synth import tolerances
from synth.errors import ArgumentError

#: Largest grid accepted (a guard against an accidental C(k + N - 1, N - 1)^N explosion).
MAX_GRID_POINTS = 200_000


@dataclass(frozen=True, eq=False)
class MetzlerGrid:
    """The Metzler matrices to search.

    Attributes
    ----------
    discrete : bool
        Class ``M_d`` (eq. (72)) or ``M_c`` (eq. (51)).
    modes : int
        ``N``.
    step, max : float
        Grid step; upper bound of the rates in continuous time (``None`` in
        discrete time).
    points : ndarray, shape (P, N, N)
        The matrices, ``points[k][j, i] = pi_ji``.
    p, q : ndarray or None
        For two modes, the axes of eq. (77); ``points`` is ``p``-major.
    """

    discrete: bool
    modes: int
    step: float
    max: float | None
    points: np.ndarray
    p: np.ndarray | None = None
    q: np.ndarray | None = None

    def __len__(self) -> int:
        return self.points.shape[0]


def pi_matrix(p: float, q: float, *, discrete: bool) -> np.ndarray:
    """The two-mode Metzler matrix of eq. (77) (discrete) or its ``M_c`` analogue.

    Discrete: ``[[p, 1 - q], [1 - p, q]]``; continuous: ``[[-p, q], [p, -q]]``.
    """
    if discrete:
        return np.array([[p, 1.0 - q], [1.0 - p, q]]) + 0.0
    return np.array([[-p, q], [p, -q]]) + 0.0  # + 0.0: no negative zeros in the artifact


def _axis(step: float, top: float) -> np.ndarray:
    """``0, step, 2 step, ...`` up to ``top`` (and ``top``), each multiple snapped to 12 significant
    digits: ``3 * 0.3`` is 0.9, not 0.8999999999999999, in the grid and the artifact."""
    k = math.floor(top / step + tolerances.GRID_AXIS)
    vals = [min(float(f"{i * step:.12g}"), top) for i in range(k + 1)]
    if top - vals[-1] > tolerances.GRID_AXIS * step:
        vals.append(top)
    return np.array(vals)


def _compositions(total: int, parts: int) -> Iterator[tuple[int, ...]]:
    """All ``parts``-tuples of nonnegative integers summing to ``total``."""
    for bars in itertools.combinations(range(total + parts - 1), parts - 1):
        prev = -1
        out = []
        for b in bars:
            out.append(b - prev - 1)
            prev = b
        out.append(total + parts - 2 - prev)
        yield tuple(out)


def _axis_length(step: float, top: float) -> int:
    """``len(_axis(step, top))`` by arithmetic (a step of 1e-3 up to 1e6 is 1e9 values: never listed
    to be counted)."""
    k = math.floor(top / step + tolerances.GRID_AXIS)
    last = min(float(f"{k * step:.12g}"), top)
    return k + 1 + (1 if top - last > tolerances.GRID_AXIS * step else 0)


def grid_size(modes: int, *, discrete: bool, step: float, max: float | None = None) -> int:
    """Number of points of :func:`metzler_grid` without building it."""
    if modes == 2:
        top = 1.0 if discrete else float(max)
        return _axis_length(step, top) ** 2
    if discrete:
        k = round(1.0 / step)
        return math.comb(k + modes - 1, modes - 1) ** modes
    return _axis_length(step, float(max)) ** ((modes - 1) * modes)


def metzler_grid(modes: int, *, discrete: bool, step: float, max: float | None = None) -> MetzlerGrid:
    """Build the grid of Metzler matrices searched by the design (module docstring).

    Parameters
    ----------
    modes : int
        ``N >= 2``.
    discrete : bool
    step : float
        Discrete time: in ``(0, 1]``, and ``1/step`` an integer when ``N > 2``.
        Continuous time: ``> 0``.
    max : float, optional
        Continuous time only, required: the largest rate ``pi_ji``, ``> 0``.

    Raises
    ------
    ArgumentError
        On a step or bound out of range (argument ``step`` / ``max``), or a grid of
        more than :data:`MAX_GRID_POINTS` points (``step``).
    """
    if modes < 2:
        raise ArgumentError(f"expected at least 2 modes, found {modes}", argument="modes")
    step = _positive(step, "step")
    if discrete:
        if step > 1.0:
            raise ArgumentError(f"expected a step in (0, 1] (p, q are probabilities), found {step:g}",
                            argument="step")
        if max is not None:
            raise ArgumentError("max applies to continuous-time designs only (discrete: p, q in [0, 1])",
                            argument="max")
        if modes > 2 and abs(1.0 / step - round(1.0 / step)) > 1e-9 * (1.0 / step):
            raise ArgumentError(f"with {modes} modes each column lies on a simplex: expected a step 1/k, "
                            f"found {step:g}", argument="step")
    else:
        if max is None:
            raise ArgumentError("a continuous-time grid needs max (the largest rate pi_ji)",
                            argument="max")
        max = _positive(max, "max")
    size = grid_size(modes, discrete=discrete, step=step, max=max)
    if size > MAX_GRID_POINTS:
        raise ArgumentError(f"the grid has {size} points (more than {MAX_GRID_POINTS}); use a larger step",
                        argument="step")
    if modes == 2:
        axis = _axis(step, 1.0 if discrete else max)
        pts = np.array([pi_matrix(p, q, discrete=discrete) for p in axis for q in axis])
        return MetzlerGrid(discrete, 2, step, max, pts, axis.copy(), axis.copy())
    if discrete:
        k = round(1.0 / step)
        columns = [np.array(c, float) / k for c in _compositions(k, modes)]
    else:
        vals = _axis(step, max)
        columns = []
        for off in itertools.product(vals, repeat=modes - 1):
            columns.append(np.array(off))
    mats = []
    for combo in itertools.product(range(len(columns)), repeat=modes):
        Pi = np.empty((modes, modes))
        for i, c in enumerate(combo):
            col = columns[c]
            if discrete:
                Pi[:, i] = col
            else:
                Pi[np.arange(modes) != i, i] = col
                Pi[i, i] = 0.0 - col.sum()
        mats.append(Pi)
    return MetzlerGrid(discrete, modes, step, max, np.array(mats))


def _positive(value: Any, argument: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a number, found {value!r}", argument=argument) from None
    if not math.isfinite(v) or v <= 0:
        raise ArgumentError(f"expected a number > 0, found {value}", argument=argument)
    return v
