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


@dataclass(frozen=True, eq=False, kw_only=True)
class FurutaLawDesign(Design):
    """A validated Furuta law (:func:`pfl_law`, :func:`sida_pbc_law`); ``controller`` is the law itself (a static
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


def pfl_law(plant: Furuta, model: LinearModel, gains: PFLGains, *, filter_time: float = 0.05,
            cutoff: float | None = math.pi / 4, x0: np.ndarray | None = None) -> FurutaLawDesign:
    """Build and validate the partial feedback linearization of seed 000, chapter 4
    (:func:`synth.controllers.furuta.pfl_controller`): ``method="pfl"``.

    Parameters
    ----------
    plant : Furuta
    model : LinearModel
        Its linearization (recorded in the design).
    gains : PFLGains
    filter_time : float
        0 for exact velocities.
    cutoff : float or None
        The range ``|theta_u| <= cutoff`` the law must be defined on (``None``: all angles).
    x0 : ndarray, optional
        The design's initial state (recorded).

    Raises
    ------
    ArgumentError
        If the plant is not the Furuta pendulum (argument ``plant``), the gains are not
        :class:`PFLGains`, or the non-collocated law is undefined on the range (``collocated``).
    """
    model = as_model(model)
    _check(plant, gains, PFLGains, "pfl")
    ctrl = pfl_controller(plant, collocated=gains.collocated, Kp=gains.Kp, Kd=gains.Kd, filter_time=filter_time,
                          velocity=_velocity(filter_time), theta_u_max=cutoff)
    return _design("pfl", plant, model, gains, ctrl, filter_time, cutoff, x0)


def sida_pbc_law(plant: Furuta, model: LinearModel, gains: SidaGains, *, filter_time: float = 0.05,
                 cutoff: float | None = math.pi / 4, x0: np.ndarray | None = None) -> FurutaLawDesign:
    """Build and validate the SIDA-PBC law of seed 000, chapter 5
    (:func:`synth.controllers.furuta.sida_pbc_controller`): ``method="sida-pbc"``, with where the
    conditions (5.33)-(5.38) hold.

    Parameters are those of :func:`pfl_law`, with ``gains`` a :class:`SidaGains`.

    Raises
    ------
    ArgumentError
        If the plant is not the Furuta pendulum (argument ``plant``), the gains are not
        :class:`SidaGains`, or they violate the sign conditions (5.33)-(5.38) at upright (the
        message names the inequality and the gain).
    """
    model = as_model(model)
    _check(plant, gains, SidaGains, "sida-pbc")
    check_sida_gains(plant, gains)
    ctrl = sida_pbc_controller(plant, gains, filter_time=filter_time, velocity=_velocity(filter_time))
    return _design("sida-pbc", plant, model, gains, ctrl, filter_time, cutoff, x0,
                   conditions=sida_conditions(plant, gains))


def _check(plant, gains, cls: type, law: str) -> None:
    if not isinstance(plant, Furuta):
        raise ArgumentError(f"the {law} law of seed 000 is the Furuta pendulum's; found "
                            f"{type(plant).__name__}", argument="plant")
    if not isinstance(gains, cls):
        raise ArgumentError(f"expected {cls.__name__}, found {type(gains).__name__}", argument="gains")


def _velocity(filter_time: float) -> str:
    return "exact" if filter_time == 0 else "filtered"


def _design(law: str, plant, model, gains, ctrl, filter_time, cutoff, x0, conditions=None) -> FurutaLawDesign:
    return FurutaLawDesign(method=law, status=OPTIMAL, model=model, design_model=model, controller=ctrl,
                           solver="given gains", x0=x0, plant=plant, gains=gains, filter_time=float(filter_time),
                           cutoff=None if cutoff is None else float(cutoff), conditions=conditions)
