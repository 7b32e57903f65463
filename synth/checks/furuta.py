"""Re-checks of a region-of-attraction analysis (``analysis`` of a Furuta artifact): the sweep's
boundary re-simulated and the sublevel-set certificate recomputed, from the artifact alone."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from synth import tolerances
from synth.checks.rebuild import Rebuilt
from synth.checks.rows import Check
from synth.checks.simulation import SIMULATION_BUDGET, stiffness_check


def analysis_rows(rb: Rebuilt, controller_for: Callable[[float | None], Any],
                  certificate: Callable[[], Any] | None = None) -> list[Check]:
    """Rows for ``analysis.region_of_attraction`` and ``analysis.sublevel_certificate``.

    Parameters
    ----------
    controller_for : callable
        ``filter_time -> controller``: the controller the sweep ran (velocities from the dirty
        derivative with that time constant, exact with ``None`` or 0).
    certificate : callable, optional
        ``() -> Certificate or None``: the certificate recomputed.

    The boundary of the sweep is re-simulated: the starts at ``+-theta_u_deg`` (stored as
    converged) and the next grid points beyond them (stored as not converged, when swept); every
    other run of the sweep, and the 2-D slice, are listed as not re-checked.
    """
    from synth.analysis.furuta_roa import extent, outcome

    a = rb.art.get("analysis") or {}
    rows: list[Check] = []
    if rb.controller is not None and getattr(rb.controller, "gains", None) is not None and \
            stiffness_check(rb, float(((a.get("region_of_attraction") or {}).get("settings") or {}).get(
                "t_final", 10.0))) is not None:
        return [Check("analysis re-checked", "skipped", "a simulable closed loop", False,
                      "the closed loop is too stiff to re-simulate (see the row above)")]
    roa = a.get("region_of_attraction")
    if roa and rb.plant is not None:
        s = roa.get("settings") or {}
        ctrl = controller_for(s.get("filter_time"))
        grid = np.asarray(roa["grid_deg"], float)
        outcomes = list(roa["outcomes"])
        edge = float(roa["theta_u_deg"])
        rows.append(_extent_row(roa, extent(grid, outcomes) if len(outcomes) == grid.size else None))
        step = float(s.get("step_deg") or (np.min(np.diff(np.sort(grid))) if grid.size > 1 else 1.0))
        picks = [g for g in (edge, -edge, edge + step, -edge - step) if np.any(np.isclose(grid, g))]
        wrong = [] if np.any(np.isclose(grid, edge)) else [f"theta_u_deg {edge:g} is not a point of the sweep"]
        for g in dict.fromkeys(picks):
            k = int(np.argmin(np.abs(grid - g)))
            x0 = np.array([0.0, 0.0, math.radians(g), 0.0])
            got = outcome(rb.plant, ctrl, x0, float(s.get("t_final", 10.0)), s.get("saturation"), s.get("cutoff"),
                          time_budget=SIMULATION_BUDGET)
            if got != outcomes[k]:
                wrong.append(f"{g:g} deg: stored {outcomes[k]}, now {got}")
        rows.append(Check("region of attraction: its boundary re-simulated", len(wrong), "0 mismatches",
                          not wrong, "; ".join(wrong) or f"|theta_u(0)| = {edge:g} deg converges, "
                          f"{edge + step:g} deg does not, as stored ({len(picks)} runs)"))
    stored = a.get("sublevel_certificate")
    if stored and certificate is not None and rb.plant is not None:
        cert = certificate()
        now = None if cert is None else float(cert.theta_u_deg)
        ok = now is not None and abs(now - float(stored["theta_u_deg"])) <= tolerances.ROA_EXTENT_DEG
        rows.append(Check("certified sublevel set recomputed", now if now is not None else "none",
                          f"= {float(stored['theta_u_deg']):.6g} deg (stored)", ok,
                          f"{stored.get('label', '')}: bounded by {getattr(cert, 'limiting', '-')}"))
    return rows


def _extent_row(roa: dict, again: tuple[float, float, float, int] | None) -> Check:
    """``theta_u_deg``, ``positive_deg``, ``negative_deg`` and ``islands`` of the sweep re-derived from its
    stored outcomes (the boundary runs above then check the outcomes themselves)."""
    keys = ("theta_u_deg", "positive_deg", "negative_deg", "islands")
    if again is None:
        return Check("region of attraction: extent re-derived from the sweep's outcomes", "malformed",
                     "one outcome per grid point", False, "analysis.region_of_attraction.outcomes")
    bad = [f"{k} stored {roa.get(k)!r}, re-derived {v:g}" for k, v in zip(keys, again)
           if not isinstance(roa.get(k), (int, float)) or isinstance(roa.get(k), bool) or abs(roa[k] - v) > 1e-9]
    return Check("region of attraction: extent re-derived from the sweep's outcomes", len(bad), "0 mismatches",
                 not bad, "; ".join(bad) or f"{again[0]:g} deg (+{again[1]:g} / -{again[2]:g}), "
                 f"{again[3]} converged points outside it")
