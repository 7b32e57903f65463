"""The plant a design is made for: its nonlinear model (when built in) and its linear design model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.linear import LinearModel
from synth.plants.base import Plant


@dataclass(frozen=True, eq=False)
class PlantModel:
    """A plant and its design model.

    Attributes
    ----------
    plant : Plant or None
        Built-in nonlinear plant, ``None`` for a linear plant given by its matrices.
    model : LinearModel
        The linear model the design uses (the linearization, the seed's printed model,
        or the given ``(A, B)``).
    x_eq, u_eq : ndarray
        Operating point (zeros for a linear plant).
    """

    plant: Plant | None
    model: LinearModel
    x_eq: np.ndarray
    u_eq: np.ndarray
