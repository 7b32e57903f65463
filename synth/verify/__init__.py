"""``synth verify``: re-check an artifact's certificates and re-simulate its closed loop.

:func:`verify_artifact` returns one :class:`~synth.verify.checks.Check` per
property with its measured figure; the command line prints them as a table
and exits 0 when all pass, 1 otherwise.
"""

from __future__ import annotations

from typing import Any

from synth.errors import SpecError
from synth.verify.checks import Check
from synth.verify.rebuild import Rebuilt, rebuild


def verify_artifact(art: dict[str, Any], *, jobs: int | None = None) -> list[Check]:
    """Every check that applies to the artifact's method.

    Raises
    ------
    SpecError
        If the artifact is malformed (missing keys, wrong shapes).
    """
    from synth.verify import state_feedback as sf

    rb = rebuild(art)
    method = art["method"]
    if method == "pid":
        from synth.verify.pid import pid_checks

        rows = pid_checks(rb)
        if art["status"] != "optimal":
            rows.insert(0, Check("design status", art["status"], "optimal", False,
                                 "the given gains do not stabilize the linear closed loop"))
        return rows
    if method in ("pfl", "sida-pbc"):
        from synth.verify.furuta_laws import furuta_law_checks

        return furuta_law_checks(rb)
    if art["status"] != "optimal" or rb.controller is None:
        return [Check("design status", art["status"], "optimal", False, "nothing to verify")]
    if method == "lqr":
        rows = sf.lqr_checks(rb)
        rows.append(sf.stability_check(rb))
        rows += sf.simulation_checks(rb, guaranteed=_x0_cost(rb))
        return rows
    if method == "place":
        rows = sf.place_checks(rb)
        rows.append(sf.stability_check(rb))
        rows += sf.simulation_checks(rb, guaranteed=None, cost_index=None)
        return rows
    if method == "lm-h2":
        from synth.verify.lm_h2 import lm_h2_checks

        return lm_h2_checks(rb, jobs=jobs)
    raise SpecError(f"no verifier for method {method!r}", key="method")


def _x0_cost(rb: Rebuilt) -> float:
    """``x0' P x0`` for the simulation's initial state (it may differ from the design's x0)."""
    import numpy as np

    P = np.asarray(rb.art["controller"]["lyapunov"][0], float)
    dx = rb.x0 - rb.x_eq
    return float(dx @ P @ dx)


__all__ = ["Check", "verify_artifact"]
