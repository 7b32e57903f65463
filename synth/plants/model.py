"""The plant a design is made for: its nonlinear model (when built in) and its linear design model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.linear import LinearModel, SwitchedModel
from synth.plants.base import Plant


@dataclass(frozen=True, eq=False)
class PlantModel:
    """A plant and its design model.

    Attributes
    ----------
    plant : Plant or None
        Built-in nonlinear plant, ``None`` for a plant given by its matrices (and for a
        network: its members hold their own).
    model : LinearModel or SwitchedModel
        The linear model the design uses (the linearization, the seed's printed model,
        the given ``(A, B)``, one ``(A_i, B_i)`` per mode of a switched plant; for a
        network, the members' continuous models side by side, block-diagonal).
    x_eq, u_eq : ndarray
        Operating point (zeros for a linear plant).
    members : tuple of MemberModel
        A network's plants, in order (empty otherwise).
    """

    plant: Plant | None
    model: LinearModel | SwitchedModel
    x_eq: np.ndarray
    u_eq: np.ndarray
    members: tuple[MemberModel, ...] = ()


@dataclass(frozen=True, eq=False)
class MemberModel:
    """One plant of a network: its own :class:`PlantModel`, its continuous cost output
    ``z = E x + F u`` and its initial state (absolute, as the plant's state)."""

    name: str
    plant: PlantModel
    E: np.ndarray
    F: np.ndarray
    x0: np.ndarray
