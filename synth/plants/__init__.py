"""Built-in plants from the seed documents, and the registry the spec uses.

=================  ===========================================  ==========================
``model``          plant                                        source
=================  ===========================================  ==========================
``cartpole``       Quanser IP02 cart-pole with DC motor         seed 002, eqs. (6)-(16)
``furuta``         Quanser rotary (Furuta) pendulum, DC motor   seed 000, eqs. (3.26)-(3.62)
``reaction_wheel`` reaction-wheel pendulum with DC motor        seed 003, eqs. (9)-(24)
``linear``         any ``(A, B)`` given in the spec             --
=================  ===========================================  ==========================
"""

from __future__ import annotations

from typing import Any

from synth.errors import ArgumentError
from synth.plants.base import Plant
from synth.plants.cartpole import CartPole
from synth.plants.furuta import Furuta
from synth.plants.model import PlantModel
from synth.plants.reaction_wheel import ReactionWheel

PLANTS: dict[str, type[Plant]] = {
    CartPole.NAME: CartPole,
    Furuta.NAME: Furuta,
    ReactionWheel.NAME: ReactionWheel,
}


def build_plant(model: str, param_set: str | None = None, params: dict[str, Any] | None = None) -> Plant:
    """Instantiate a built-in plant by its spec name.

    Raises
    ------
    ArgumentError
        If ``model`` is not a built-in plant (``"linear"`` is handled by the
        spec layer, it has no nonlinear model).
    """
    try:
        cls = PLANTS[model]
    except KeyError:
        known = ", ".join(["linear", *sorted(PLANTS)])
        raise ArgumentError(f"unknown model {model!r}; known: {known}", argument="model") from None
    return cls.from_params(param_set, params)


__all__ = ["PLANTS", "CartPole", "Furuta", "Plant", "PlantModel", "ReactionWheel", "build_plant"]
