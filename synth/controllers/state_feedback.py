"""Controllers as the simulator sees them: state feedback ``u = -K x``, and
switched state feedback with the rule ``sigma(x) = argmin_i x' P_i x``.

A controller knows nothing of how it was designed; it maps a state to an
input (and, when switched, to the active mode).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.errors import DimensionError
from synth.linear import as_matrix, frozen_array


@dataclass(frozen=True, eq=False)
class StateFeedback:
    """``u = -K x`` (python-control and MATLAB sign convention).

    Parameters
    ----------
    K : array_like, shape (m, n)
    """

    K: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", frozen_array(as_matrix(self.K, "K")))

    @property
    def gains(self) -> tuple[np.ndarray, ...]:
        return (self.K,)

    @property
    def n_modes(self) -> int:
        return 1

    def mode(self, x: np.ndarray) -> int:
        return 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return -self.K @ np.asarray(x, float)


@dataclass(frozen=True, eq=False)
class SwitchedStateFeedback:
    """``u = -K_sigma x`` with ``sigma(x) = argmin_i x' P_i x`` (seed 002 eqs. (54), (75)).

    Ties go to the lowest index, so the rule is deterministic.

    Parameters
    ----------
    gains : sequence of array_like, each (m, n)
    lyapunov : sequence of array_like, each (n, n), symmetric positive definite
    """

    gains: tuple[np.ndarray, ...]
    lyapunov: tuple[np.ndarray, ...]

    def __post_init__(self) -> None:
        Ks = tuple(frozen_array(as_matrix(K, f"gains[{i}]")) for i, K in enumerate(self.gains))
        Ps = tuple(frozen_array(as_matrix(P, f"lyapunov[{i}]")) for i, P in enumerate(self.lyapunov))
        if len(Ks) != len(Ps) or not Ks:
            raise DimensionError(f"expected as many gains as Lyapunov matrices, found {len(Ks)} and {len(Ps)}",
                                 argument="gains")
        n = Ks[0].shape[1]
        for i, (K, P) in enumerate(zip(Ks, Ps)):
            if K.shape != Ks[0].shape:
                raise DimensionError(f"expected shape {Ks[0].shape} but found {K.shape}", argument=f"gains[{i}]")
            if P.shape != (n, n):
                raise DimensionError(f"expected shape {(n, n)} but found {P.shape}", argument=f"lyapunov[{i}]")
        object.__setattr__(self, "gains", Ks)
        object.__setattr__(self, "lyapunov", Ps)
        object.__setattr__(self, "_stack", np.stack(Ps))

    @property
    def n_modes(self) -> int:
        return len(self.gains)

    def values(self, x: np.ndarray) -> np.ndarray:
        """``x' P_i x`` for every mode."""
        x = np.asarray(x, float)
        return np.einsum("i,kij,j->k", x, self._stack, x)

    def mode(self, x: np.ndarray) -> int:
        return int(np.argmin(self.values(x)))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return -self.gains[self.mode(x)] @ np.asarray(x, float)


Controller = StateFeedback | SwitchedStateFeedback
