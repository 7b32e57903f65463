"""The plant a design is made for: its nonlinear model (when built in) and its linear design model."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from synth.linear import LinearModel, SwitchedModel
from synth.plants.base import Plant

if TYPE_CHECKING:
    from synth.network import Member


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
    members : tuple of synth.network.Member
        A network's plants, in order, each with its own plant, model, operating point, cost
        output and absolute initial state (empty otherwise).
    """

    plant: Plant | None
    model: LinearModel | SwitchedModel
    x_eq: np.ndarray
    u_eq: np.ndarray
    members: tuple[Member, ...] = ()
