"""The coordinator of several plants on one channel, as the simulator runs it.

At each sample the coordinator measures every member's state deviation, forms
the augmented state ``xi = [dx_1; ...; dx_M; v_1(k-1); ...; v_M(k-1)]`` of
:mod:`synth.network` from them and from the inputs the members hold, picks the
member ``i = argmin_i xi' P_i xi`` that receives the channel, sends it the fresh
input ``w = -K_i xi`` and lets the others hold theirs.  Its inputs are the
members' input deviations side by side (``[v_1(k); ...; v_M(k)]``), so it runs
on the members' plants placed side by side (one vector field, one state vector)
as any sampled controller with memory (:func:`synth.simulate.simulate`:
``reset`` once, ``step`` once per sample).  It knows nothing of how ``K_i`` and
``P_i`` were designed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from synth.controllers.state_feedback import read_matrices
from synth.errors import ArgumentError, DimensionError
from synth.linear import as_matrix, frozen_array

#: ``controller.switching`` of a network: the argmin rule on the augmented state.
ARGMIN_XI = "argmin_i xi' P_i xi"


class NetworkCoordinator:
    """``sigma(xi) = argmin_i xi' P_i xi``, member ``sigma`` gets ``w = -K_sigma xi``, the others hold.

    Parameters
    ----------
    gains : sequence of array_like, each (q, n_xi)
        ``K_i``: the fresh input of member ``i`` when it is served.
    lyapunov : sequence of array_like, each (n_xi, n_xi)
        ``P_i``.
    states, inputs : sequence of (int, int)
        ``(first, last + 1)`` of member ``m``'s state block in the members' state
        (= in ``xi``) and of its held input in ``xi``
        (:attr:`synth.network.NetworkModel.states`, ``inputs``).
    saturation : float, optional
        The inputs the members apply are clipped to ``[-saturation, saturation]``
        (absolute, around zero, as :func:`synth.simulate.simulate` clips them); the
        coordinator then remembers the clipped value as the held input.
    u_eq : array_like, optional
        The members' operating inputs side by side (``M q``), for the clipping.

    Attributes
    ----------
    served : list of int
        The member served at each sample since the last :meth:`reset`.
    saturated : bool
        Whether an input was clipped since the last :meth:`reset`.
    """

    TAG: ClassVar[str] = "network-coordinator"
    #: The JSON Schema of :meth:`to_json`'s entry (the artifact schema adds ``type``).
    JSON_SCHEMA: ClassVar[dict[str, Any]] = {
        "title": "the coordinator of several plants on one channel: member sigma(xi) = argmin_i xi' P_i xi is served",
        "type": "object",
        "required": ["gains", "lyapunov", "switching"],
        "properties": {
            "gains": {"description": "K_i (q x n_xi): the fresh input of member i when served, on the augmented "
                                     "state xi", "$ref": "#/$defs/gains", "minItems": 2},
            "lyapunov": {"description": "the Lyapunov matrices P_i (n_xi x n_xi)", "$ref": "#/$defs/matrices",
                         "minItems": 2},
            "switching": {"description": "the switching rule on the augmented state xi", "const": ARGMIN_XI},
        },
    }

    def __init__(self, gains: Sequence[np.ndarray], lyapunov: Sequence[np.ndarray],
                 states: Sequence[tuple[int, int]], inputs: Sequence[tuple[int, int]], *,
                 saturation: float | None = None, u_eq: np.ndarray | None = None):
        Ks = tuple(frozen_array(as_matrix(K, f"gains[{i}]")) for i, K in enumerate(gains))
        Ps = tuple(frozen_array(as_matrix(P, f"lyapunov[{i}]")) for i, P in enumerate(lyapunov))
        M = len(Ks)
        if M < 2 or len(Ps) != M or len(states) != M or len(inputs) != M:
            raise DimensionError(f"expected one gain, Lyapunov matrix, state block and input block per member "
                                 f"(at least 2) but found {M}, {len(Ps)}, {len(states)} and {len(inputs)}",
                                 argument="gains")
        self.states = tuple((int(a), int(b)) for a, b in states)
        self.inputs = tuple((int(a), int(b)) for a, b in inputs)
        self.q = self.inputs[0][1] - self.inputs[0][0]
        self.nx = self.states[-1][1]
        n = self.nx + M * self.q
        for i, (K, P) in enumerate(zip(Ks, Ps)):
            if K.shape != (self.q, n):
                raise DimensionError(f"expected shape {(self.q, n)} but found {K.shape}", argument=f"gains[{i}]")
            if P.shape != (n, n):
                raise DimensionError(f"expected shape {(n, n)} but found {P.shape}", argument=f"lyapunov[{i}]")
        self.gains, self.lyapunov = Ks, Ps
        self._stack = np.stack(Ps)
        self.saturation = None if saturation is None else float(saturation)
        self.u_eq = np.zeros(M * self.q) if u_eq is None else np.asarray(u_eq, float).ravel()
        self.served: list[int] = []
        self.saturated = False
        self._held = np.zeros(M * self.q)

    def to_json(self) -> dict[str, Any]:
        """The ``controller`` entry: ``{"type", "gains", "lyapunov", "switching"}`` (the blocks, the
        saturation and the operating point are the network's and the simulation's, not in it)."""
        return {"type": self.TAG, "gains": [np.asarray(K, float).tolist() for K in self.gains],
                "lyapunov": [np.asarray(P, float).tolist() for P in self.lyapunov], "switching": ARGMIN_XI}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any], *, states: Sequence[tuple[int, int]],
                  inputs: Sequence[tuple[int, int]], saturation: float | None = None,
                  u_eq: np.ndarray | None = None) -> NetworkCoordinator:
        """Read :meth:`to_json`'s entry for the members' blocks ``states``, ``inputs``
        (:attr:`synth.network.NetworkModel.states`, ``inputs``).

        Raises
        ------
        ArgumentError
            Naming the key below the entry (``gains[1]``, ``lyapunov``).
        """
        M = len(states)
        q = inputs[0][1] - inputs[0][0]
        n = states[-1][1] + M * q
        gains = entry.get("gains") if isinstance(entry, Mapping) else None
        if not isinstance(gains, Sequence) or isinstance(gains, str):
            raise ArgumentError(f"expected a list of gains, found {gains!r:.60}", argument="gains")
        Ks = [as_matrix(K, f"gains[{i}]", shape=(q, n)) for i, K in enumerate(gains)]
        Ps = read_matrices(entry, "lyapunov", n)
        if len(Ks) != M or len(Ps) != M:
            raise DimensionError(f"expected {M} gains and Lyapunov matrices (one per member), found {len(Ks)} "
                                 f"and {len(Ps)}", argument="gains")
        return cls(Ks, Ps, states, inputs, saturation=saturation, u_eq=u_eq)

    @property
    def n_modes(self) -> int:
        """Number of members (= modes)."""
        return len(self.gains)

    @property
    def n(self) -> int:
        """Dimension of ``xi``."""
        return self.nx + self.n_modes * self.q

    def values(self, xi: np.ndarray) -> np.ndarray:
        """``xi' P_i xi`` for every member."""
        xi = np.asarray(xi, float)
        return np.einsum("i,kij,j->k", xi, self._stack, xi)

    def mode(self, xi: np.ndarray) -> int:
        """The member served at ``xi`` (ties to the lowest index)."""
        return int(np.argmin(self.values(xi)))

    def xi(self, dx: np.ndarray, held: np.ndarray | None = None) -> np.ndarray:
        """``[dx; held]`` (the held inputs of the coordinator's memory by default)."""
        return np.concatenate([np.asarray(dx, float).ravel(), self._held if held is None else np.asarray(held, float)])

    def reset(self, dx0: np.ndarray) -> None:
        """Start a run: no input held yet (``v_m(-1) = 0``), nothing served."""
        self._held = np.zeros(self.n_modes * self.q)
        self.served = []
        self.saturated = False

    def step(self, dx: np.ndarray) -> np.ndarray:
        """One sample: serve ``argmin_i xi' P_i xi``, return every member's input deviation."""
        xi = self.xi(dx)
        i = self.mode(xi)
        w = -(self.gains[i] @ xi)
        a = self.inputs[i][0] - self.nx
        held = self._held.copy()
        held[a:a + self.q] = w
        if self.saturation is not None and np.any(np.abs(self.u_eq + held) > self.saturation):
            held = np.clip(self.u_eq + held, -self.saturation, self.saturation) - self.u_eq
            self.saturated = True
        self._held = held
        self.served.append(i)
        return held.copy()


__all__ = ["NetworkCoordinator"]
