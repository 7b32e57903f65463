"""Controllers as the simulator sees them: state feedback ``u = -K x``, and
switched state feedback with the rule ``sigma(x) = argmin_i x' P_i x``.

A controller knows nothing of how it was designed; it maps a state to an
input (and, when switched, to the active mode).  Each writes itself as the artifact's
``controller`` entry (``to_json``, tagged by its ``TAG`` in ``type``) and reads itself back
(``from_json``); :mod:`synth.controllers.codec` dispatches on the tag.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from synth.errors import ArgumentError, DimensionError
from synth.linear import as_matrix, frozen_array

#: ``controller.switching``: the rule every switched law of synth runs (or, with a rule with memory, falls back on).
ARGMIN = "argmin_i x' P_i x"


def _mat(M: np.ndarray) -> list:
    return np.asarray(M, float).tolist()


def read_gains(entry: Mapping[str, Any], n: int, m: int) -> list[np.ndarray]:
    """``entry["gains"]``: at least one ``K_i`` of shape ``(m, n)``; a plant without input (``m = 0``)
    has the gain ``[]`` (no rows).

    Raises
    ------
    ArgumentError
        Naming the key below the entry (``gains``, ``gains[1]``).
    """
    gains = _key(entry, "gains")
    if not isinstance(gains, Sequence) or isinstance(gains, str):
        raise ArgumentError(f"expected a list of gains, found {gains!r:.60}", argument="gains")
    out = [np.zeros((0, n)) if m == 0 and isinstance(K, list) and not K else as_matrix(K, f"gains[{i}]", shape=(m, n))
           for i, K in enumerate(gains)]
    if not out:
        raise ArgumentError("expected at least one gain", argument="gains")
    return out


def read_matrices(entry: Mapping[str, Any], key: str, n: int) -> list[np.ndarray]:
    """``entry[key]``: a list of ``(n, n)`` matrices (the Lyapunov matrices ``P_i``)."""
    values = _key(entry, key)
    if not isinstance(values, Sequence) or isinstance(values, str):
        raise ArgumentError(f"expected a list of matrices, found {values!r:.60}", argument=key)
    return [as_matrix(P, f"{key}[{i}]", shape=(n, n)) for i, P in enumerate(values)]


def _key(entry: Mapping[str, Any], key: str) -> Any:
    if not isinstance(entry, Mapping) or key not in entry:
        raise ArgumentError("missing key in the artifact", argument=key)
    return entry[key]


@dataclass(frozen=True, eq=False)
class StateFeedback:
    """``u = -K x`` (python-control and MATLAB sign convention).

    Parameters
    ----------
    K : array_like, shape (m, n)
    """

    K: np.ndarray
    TAG: ClassVar[str] = "state-feedback"
    #: The JSON Schema of :meth:`to_json`'s entry (the artifact schema adds ``type``, the tag:
    #: :func:`synth.schema.assemble`).
    JSON_SCHEMA: ClassVar[dict[str, Any]] = {
        "title": "state feedback u = -K x",
        "type": "object",
        "required": ["gains"],
        "properties": {"gains": {"description": "the gain K (m x n), u = -K x", "$ref": "#/$defs/gains",
                                 "maxItems": 1}},
    }

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", frozen_array(as_matrix(self.K, "K")))

    def to_json(self) -> dict[str, Any]:
        """The ``controller`` entry: ``{"type", "gains": [K]}``."""
        return {"type": self.TAG, "gains": [_mat(self.K)]}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any], *, n: int, m: int) -> StateFeedback:
        """Read :meth:`to_json`'s entry for a plant of ``n`` states and ``m`` inputs.

        Raises
        ------
        ArgumentError
            Naming the key below the entry (``gains[0]``).
        """
        gains = read_gains(entry, n, m)
        if len(gains) != 1:
            raise DimensionError(f"expected one gain (u = -K x) but found {len(gains)}", argument="gains")
        return cls(gains[0])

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
    TAG: ClassVar[str] = "switched-state-feedback"
    #: The JSON Schema of :meth:`to_json`'s entry (the artifact schema adds ``type``).
    JSON_SCHEMA: ClassVar[dict[str, Any]] = {
        "title": "switched state feedback u = -K_sigma x, sigma(x) = argmin_i x' P_i x",
        "type": "object",
        "required": ["gains", "lyapunov", "switching"],
        "properties": {
            "gains": {"description": "the gains K_i (m x n), u = -K_i x", "$ref": "#/$defs/gains"},
            "lyapunov": {"description": "the Lyapunov matrices P_i (n x n)", "$ref": "#/$defs/matrices"},
            "switching": {"description": "the switching rule sigma(x) = argmin_i x' P_i x", "const": ARGMIN},
        },
    }

    def to_json(self) -> dict[str, Any]:
        """The ``controller`` entry: ``{"type", "gains", "lyapunov", "switching"}``."""
        return {"type": self.TAG, "gains": [_mat(K) for K in self.gains],
                "lyapunov": [_mat(P) for P in self.lyapunov], "switching": ARGMIN}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any], *, n: int, m: int) -> SwitchedStateFeedback:
        """Read :meth:`to_json`'s entry (``m = 0``: gains ``[]``, a plant without input).

        Raises
        ------
        ArgumentError
            Naming the key below the entry (``gains[1]``, ``lyapunov[0]``).
        """
        return cls(tuple(read_gains(entry, n, m)), tuple(read_matrices(entry, "lyapunov", n)))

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


class BudgetedSwitchedFeedback:
    """The switching rule with memory that does not chatter: hysteresis on the argmin, under a budget.

    At each sample, with ``V_i = x' P_i x``, the previous mode ``sigma`` is kept while
    ``V_sigma <= (1 + eta) min_i V_i`` and ``V_sigma <= b``; otherwise the mode becomes
    ``argmin_i V_i`` (ties to the lowest index).  The budget starts at ``b_0 = min_i x_0' P_i x_0``
    (the guarantee) and loses each sample's cost, ``b <- b - z'z`` with ``z = E_sigma x + F_sigma u``
    (the sampled cost's factor of the mode used).

    Guarantee (docs/theory.md, "A switching rule that does not chatter"): the cost of the switched
    loop from ``x_0`` is at most ``min_i x_0' P_i x_0``, the argmin rule's guarantee, for every
    ``eta >= 0``.  The Lyapunov-Metzler inequality of seed 002 Theorem 3 gives, for *any* state ``x``
    and *any* mode ``i``, ``min_j x+' P_j x+ <= x' P_i x - z'z``; so if the mode used has
    ``V_sigma <= b`` then ``min_j V_j(x+) <= b - z'z``, the next budget, which by induction bounds
    ``min_j V_j`` at every sample, keeps ``argmin`` within it, and sums the cost:
    ``sum z'z = b_0 - b_K <= b_0``.

    A sampled controller with memory (:func:`synth.simulate.simulate`: ``reset`` once, ``step`` once
    per sample); ``last_mode`` is the mode of the last step.

    Parameters
    ----------
    gains, lyapunov : sequence of array_like
        As :class:`SwitchedStateFeedback`.
    outputs : sequence of (E_i, F_i)
        The per-sample cost of each mode, ``z = E_i x + F_i u``.
    hysteresis : float
        ``eta >= 0``: how much larger than the smallest the current mode's ``V`` may be.
    """

    TAG: ClassVar[str] = "budgeted-switched-feedback"
    #: The JSON Schema of :meth:`to_json`'s entry: the argmin law's and the ``rule`` (the schema adds ``type``).
    JSON_SCHEMA: ClassVar[dict[str, Any]] = {
        "title": "the argmin law's gains under the budgeted hysteresis rule (a rule with memory, same guarantee)",
        "type": "object",
        "required": [*SwitchedStateFeedback.JSON_SCHEMA["required"], "rule"],
        "properties": {
            **SwitchedStateFeedback.JSON_SCHEMA["properties"],
            "rule": {
                "description": "lm-h2 with switching = \"hysteresis\": the rule with memory that replaces the "
                               "argmin at run time (same guarantee)",
                "type": "object",
                "required": ["kind", "hysteresis"],
                "properties": {
                    "kind": {"description": "the rule", "const": "hysteresis"},
                    "hysteresis": {"description": "eta: the mode is kept while x'P_sigma x <= (1 + eta) min_i x'P_i x "
                                                  "and within the budget", "type": "number", "minimum": 0},
                    "text": {"description": "the rule in words", "type": "string"},
                },
            },
        },
    }

    def __init__(self, gains, lyapunov, outputs, *, hysteresis: float):
        self.law = SwitchedStateFeedback(tuple(gains), tuple(lyapunov))
        eta = float(hysteresis)
        if not (eta >= 0.0 and np.isfinite(eta)):
            raise ArgumentError(f"expected a hysteresis >= 0, found {hysteresis!r}", argument="hysteresis")
        N = self.law.n_modes
        outs = [(as_matrix(E, f"outputs[{i}].E"), as_matrix(F, f"outputs[{i}].F")) for i, (E, F) in enumerate(outputs)]
        if len(outs) != N:
            raise DimensionError(f"expected one output per mode ({N}), found {len(outs)}", argument="outputs")
        self.outputs = tuple((frozen_array(E), frozen_array(F)) for E, F in outs)
        self.hysteresis = eta
        self.budget = 0.0
        self.last_mode: int | None = None

    def to_json(self) -> dict[str, Any]:
        """The ``controller`` entry: the argmin law's (``switching`` stays the argmin rule: a reader
        that ignores ``rule`` runs a law with the same guarantee) and the ``rule`` with memory.
        The outputs are not in it: they are the design's sampled costs (``discretization.outputs``)."""
        eta = self.hysteresis
        text = (f"sigma_k = sigma_(k-1) while x' P_sigma x <= min((1 + {eta:g}) min_i x' P_i x, b_k), else "
                "argmin_i x' P_i x; b_0 = min_i x0' P_i x0, b_(k+1) = b_k - z_k' z_k")
        return {**self.law.to_json(), "type": self.TAG, "rule": {"kind": "hysteresis", "hysteresis": eta, "text": text}}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any], *, n: int, m: int,
                  outputs: Sequence[tuple[np.ndarray, np.ndarray]]) -> BudgetedSwitchedFeedback:
        """Read :meth:`to_json`'s entry; ``outputs`` are the per-sample costs ``(E_i, F_i)`` of the modes.

        Raises
        ------
        ArgumentError
            Naming the key below the entry (``rule.hysteresis``, ``gains[0]``), or ``outputs``.
        """
        law = SwitchedStateFeedback.from_json(entry, n=n, m=m)
        rule = _key(entry, "rule")
        if not isinstance(rule, Mapping) or rule.get("kind") != "hysteresis":
            raise ArgumentError(f"expected a rule of kind 'hysteresis', found {rule!r:.60}", argument="rule")
        eta = rule.get("hysteresis")
        if isinstance(eta, bool) or not isinstance(eta, (int, float)) or not eta >= 0:
            raise ArgumentError(f"expected a number >= 0, found {eta!r}", argument="rule.hysteresis")
        return cls(law.gains, law.lyapunov, outputs, hysteresis=float(eta))

    @property
    def gains(self) -> tuple[np.ndarray, ...]:
        return self.law.gains

    @property
    def lyapunov(self) -> tuple[np.ndarray, ...]:
        return self.law.lyapunov

    @property
    def n_modes(self) -> int:
        return self.law.n_modes

    def values(self, x: np.ndarray) -> np.ndarray:
        return self.law.values(x)

    def reset(self, dx0: np.ndarray) -> None:
        """Start a run at ``dx0``: no mode yet, the budget the guarantee from there."""
        self.budget = float(np.min(self.law.values(dx0)))
        self.last_mode = None

    def choose(self, x: np.ndarray) -> int:
        """The mode the rule uses at ``x`` (without stepping)."""
        V = self.law.values(x)
        best = int(np.argmin(V))
        s = self.last_mode
        if s is not None and V[s] <= (1.0 + self.hysteresis) * V[best] and V[s] <= self.budget:
            return s
        return best

    def step(self, dx: np.ndarray) -> np.ndarray:
        """One sample: the mode (:meth:`choose`), its input, and the budget less this sample's cost."""
        x = np.asarray(dx, float)
        i = self.choose(x)
        u = -(self.law.gains[i] @ x)
        E, F = self.outputs[i]
        z = E @ x + (F @ u if F.size else 0.0)
        self.budget -= float(z @ z)
        self.last_mode = i
        return u


Controller = StateFeedback | SwitchedStateFeedback | BudgetedSwitchedFeedback
