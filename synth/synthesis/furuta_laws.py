"""The nonlinear laws of seed 000 for the Furuta pendulum as designs: partial feedback
linearization (chapter 4) and SIDA-PBC (chapter 5).  Their gains are given; "synthesis"
validates them against the conditions they claim and records where those conditions hold."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from synth.errors import SpecError
from synth.linear import LinearModel
from synth.synthesis.result import OPTIMAL, Design


def furuta_law(plant, model: LinearModel, params: dict[str, Any], *, cutoff: float | None,
               x0: np.ndarray | None = None) -> Design:
    """Build a ``pfl`` or ``sida-pbc`` controller (:mod:`synth.controllers.furuta`).

    Raises
    ------
    SpecError
        If the plant is not the Furuta pendulum, or the gains violate the
        sign conditions (5.33)-(5.38) at upright (the message names the
        inequality), or the non-collocated law is undefined on the range.
    """
    from synth.controllers.furuta import (
        PFLGains,
        SidaGains,
        check_sida_gains,
        controller_from_design,
        sida_conditions,
    )
    from synth.plants import Furuta

    if not isinstance(plant, Furuta):
        raise SpecError(f"method {params['method']!r} is the Furuta pendulum's law of seed 000; "
                        "use plant model = \"furuta\"", key="plant.model")
    controller_from_design(plant, params, cutoff=cutoff)  # validates every gain and the range
    method = params["method"]
    law: dict[str, Any] = {"type": method, "filter_time": float(params.get("filter_time", 0.05))}
    certificates: dict[str, Any] = {}
    if method == "pfl":
        g = PFLGains.from_mapping(params)
        law.update(collocated=g.collocated, Kp=g.Kp, Kd=g.Kd,
                   structure="collocated (4.7)-(4.12): theta_a'' = v" if g.collocated
                   else "non-collocated (4.13)-(4.18): theta_u'' = w")
    else:
        g = SidaGains.from_mapping(params)
        check_sida_gains(plant, g)
        law.update(k_e=g.k_e, k_a=g.k_a, K_k=g.K_k, k_u=g.k_u, K_p=g.K_p, K_I=g.K_I,
                   structure="collocated linearization (4.9) + outer law (5.31) with a PI on the passive output")
        certificates["sida_conditions"] = sida_conditions(plant, g).as_dict()
    law["cutoff"] = None if cutoff is None else float(cutoff)
    return Design(method=method, status=OPTIMAL, model=model, design_model=model, controller=None,
                  solver="given gains", certificates=certificates, x0=x0, law=law)


def default_cutoff(spec) -> float | None:
    """The ``[simulation] cutoff``, else the rig's pi/4 for the Furuta laws."""
    if spec.simulation.cutoff is not None:
        return spec.simulation.cutoff
    return math.pi / 4 if spec.design.method in ("pfl", "sida-pbc") else None
