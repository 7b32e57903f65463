"""The nonlinear laws of seed 000 for the Furuta pendulum as designs: partial feedback
linearization (chapter 4) and SIDA-PBC (chapter 5).  Their gains are given; "synthesis"
validates them against the conditions they claim and records where those conditions hold."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from synth.controllers.furuta import (
    PFLGains,
    SidaConditions,
    SidaGains,
    check_sida_gains,
    pfl_controller,
    sida_conditions,
    sida_pbc_controller,
)
from synth.errors import ArgumentError
from synth.linear import LinearModel, as_model
from synth.plants.furuta import Furuta
from synth.synthesis.result import OPTIMAL, Design

#: The laws of this module, by method name.
LAWS = ("pfl", "sida-pbc")


@dataclass(frozen=True, eq=False, kw_only=True)
class FurutaLawDesign(Design):
    """A validated Furuta law (:func:`furuta_law`); ``controller`` is the law itself (a static
    map with exact velocities, a dynamic controller with the dirty-derivative filter).

    Attributes
    ----------
    plant : Furuta
    gains : PFLGains or SidaGains
    filter_time : float
        Dirty-derivative time constant ``T`` of ``s / (T s + 1)`` (0: exact velocities).
    cutoff : float or None
        The safety cut-off ``|theta_u|`` [rad] of the runs (the range the law must cover).
    conditions : SidaConditions or None
        Where (5.33)-(5.38) hold (SIDA-PBC).
    """

    plant: Furuta
    gains: PFLGains | SidaGains
    filter_time: float
    cutoff: float | None
    conditions: SidaConditions | None = None


def furuta_law(plant: Furuta, model: LinearModel, law: str, gains: PFLGains | SidaGains, *,
               filter_time: float = 0.05, cutoff: float | None = math.pi / 4,
               x0: np.ndarray | None = None) -> FurutaLawDesign:
    """Build and validate a ``pfl`` or ``sida-pbc`` controller (:mod:`synth.controllers.furuta`).

    Parameters
    ----------
    plant : Furuta
    model : LinearModel
        Its linearization (recorded in the design).
    law : {"pfl", "sida-pbc"}
    gains : PFLGains or SidaGains
    filter_time : float
        0 for exact velocities.
    cutoff : float or None
        The range ``|theta_u| <= cutoff`` the law must be defined on (``None``: all angles).

    Raises
    ------
    ArgumentError
        If the plant is not the Furuta pendulum (argument ``plant``), the gains violate the
        sign conditions (5.33)-(5.38) at upright (the message names the inequality and the
        gain), or the non-collocated law is undefined on the range (``collocated``).
    """
    model = as_model(model)
    if not isinstance(plant, Furuta):
        raise ArgumentError(f"the {law} law of seed 000 is the Furuta pendulum's; found "
                            f"{type(plant).__name__}", argument="plant")
    if law not in LAWS:
        raise ArgumentError(f"expected one of {', '.join(LAWS)}, found {law!r}", argument="law")
    velocity = "exact" if filter_time == 0 else "filtered"
    conditions = None
    if law == "pfl":
        if not isinstance(gains, PFLGains):
            raise ArgumentError(f"expected PFLGains, found {type(gains).__name__}", argument="gains")
        ctrl = pfl_controller(plant, collocated=gains.collocated, Kp=gains.Kp, Kd=gains.Kd,
                              filter_time=filter_time, velocity=velocity, theta_u_max=cutoff)
    else:
        if not isinstance(gains, SidaGains):
            raise ArgumentError(f"expected SidaGains, found {type(gains).__name__}", argument="gains")
        check_sida_gains(plant, gains)
        ctrl = sida_pbc_controller(plant, gains, filter_time=filter_time, velocity=velocity)
        conditions = sida_conditions(plant, gains)
    return FurutaLawDesign(method=law, status=OPTIMAL, model=model, design_model=model, controller=ctrl,
                           solver="given gains", x0=x0, plant=plant, gains=gains, filter_time=float(filter_time),
                           cutoff=None if cutoff is None else float(cutoff), conditions=conditions)
