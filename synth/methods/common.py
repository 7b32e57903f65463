"""Pieces the method modules share: JSON forms of matrices and complex numbers, the initial
state of a design, the sampled outputs of the artifact, the summary lines of gains, and the schemas
of the artifact keys several methods write (one schema per key: :attr:`Method.schema_properties`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth.certificates import RiccatiCertificate
from synth.errors import SpecError
from synth.synthesis import grid as gridmod

#: ``design.discount`` (lqr, lm-h2).
DISCOUNT_SCHEMA = {
    "description": "lqr, lm-h2: discount factor beta of sum_k beta^k stage_k (discrete time; lm-h2: a plant given "
                   "in discrete time; absent: 1)",
    "type": "number",
    "exclusiveMinimum": 0,
    "maximum": 1,
}
#: ``design.filter_time`` (pid, pfl, sida-pbc).
FILTER_TIME_SCHEMA = {
    "description": "the velocity filter's time constant [s] (0: exact velocities)",
    "type": "number",
    "minimum": 0,
}
#: ``costs.per_mode`` (lqr, lm-h2).
PER_MODE_SCHEMA = {
    "description": "each mode's optimal H2 cost on its own (null: no stabilizing solution); [guaranteed] for lqr",
    "type": "array",
    "minItems": 1,
    "items": {"$ref": "#/$defs/cost"},
}
#: ``certificates.closed_loop_eigenvalues`` (lqr, place, pid): as the Riccati certificate writes it.
CLOSED_LOOP_EIGENVALUES_SCHEMA = RiccatiCertificate.JSON_SCHEMA["properties"]["closed_loop_eigenvalues"]


def mat(M) -> list:
    """A matrix (or vector) as nested lists of floats."""
    return np.asarray(M, float).tolist()


def cplx(values) -> list[list[float]]:
    """Complex numbers as ``[re, im]`` pairs."""
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(values, complex).ravel()]


def design_x0(x0: np.ndarray | None, n: int, *, required: bool = False, nonzero: bool = False) -> np.ndarray | None:
    """``[design] x0`` checked against the plant's ``n`` states."""
    if x0 is None:
        if required:
            raise SpecError("missing key: the initial state x0 of the cost", key="design.x0")
        return None
    x = sf.initial_state(x0, "design.x0", length=n)
    if nonzero and not np.any(x):
        raise SpecError("x0 must not be all zero: the H2 cost from the origin is zero for every design",
                        key="design.x0")
    return x


def discount_factor(table: dict[str, Any]) -> float:
    """``[design] discount``: in (0, 1], default 1 (the time base is the library's to check)."""
    if "discount" not in table:
        return 1.0
    beta = sf.number(table["discount"], "design.discount", positive=True)
    if beta > 1.0:
        raise SpecError(f"expected a discount factor in (0, 1] but found {beta:g}", key="design.discount")
    return beta


def sampled_outputs(costs: Sequence[Any]) -> list[dict[str, list]]:
    """``discretization.outputs``: the rank-trimmed factor ``{Ed, Fd}`` of each sampled cost."""
    out = []
    for c in costs:
        Ed, Fd = c.factor()
        out.append({"Ed": mat(Ed), "Fd": mat(Fd)})
    return out


def matrix_str(M) -> str:
    """A matrix on one line, rows in brackets: ``[[1, 0.5], [0, 2]]``."""
    M = np.atleast_2d(np.asarray(M, float))
    return "[" + ", ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]" for row in M) + "]"


def complex_str(z) -> str:
    """``[re, im]`` as ``-0.5`` or ``-0.5+2j``."""
    re, im = z
    return f"{re:.4g}" if abs(im) < 1e-12 else f"{re:.4g}{im:+.4g}j"


def gain_lines(controller: dict[str, Any]) -> list[str]:
    """``K = [[...]]   (u = -K x)``, one line per gain."""
    gains = controller["gains"]
    return [f"K{'' if len(gains) == 1 else f'_{i + 1}'} = {matrix_str(K)}   (u = -K x)" for i, K in enumerate(gains)]


def eigenvalue_line(certificates: dict[str, Any]) -> list[str]:
    """``closed-loop eigenvalues: ...`` when the certificates hold them."""
    ev = certificates.get("closed_loop_eigenvalues")
    return [f"closed-loop eigenvalues: {', '.join(complex_str(z) for z in ev)}"] if ev else []


def cross_check_entry(record: dict | None) -> dict:
    """``certificates.cross_check``: the SDP at the chosen point, or why it was not run."""
    if record is not None:
        return record
    return {"status": "not run", "cost": None, "relative_difference": None, "solves": 0,
            "reason": "not asked for ([design] cross_check = true solves the SDP of the objective mode at the "
                      "chosen point; the design is certified by the a-posteriori check without it)"}


def search_lines(art: dict[str, Any]) -> list[str]:
    """What the Metzler search or grid of an artifact did: evaluations, why it stopped, and the points
    it could neither certify nor refute (they are not used; the guarantee does not rest on them)."""
    lines = []
    found = art.get("search")
    if found:
        evs = found["evaluations"]
        line = (f"search: {len(evs)} Metzler matrices evaluated (budget {found['budget']}), "
                f"{found['solves']} SDP solves, stopped: {found['stopped']}")
        if found.get("on_lattice") is False:
            line += (f"; the chosen Pi is off the step-{found['reference_step']:g} grid (the search is not "
                     "limited to a lattice)")
        lines.append(line)
        unresolved = sum(e.get("status") == "unresolved" for e in evs)
        if unresolved:
            lyap = (art.get("controller") or {}).get("lyapunov") or [[]]
            n, N = len(lyap[0]), len(lyap)
            by = (f"the Riccati iteration; no SDP fallback above {gridmod.SDP_FALLBACK_UNKNOWNS} unknowns, "
                  f"here {N * n * (n + 1) // 2}" if N * n * (n + 1) // 2 > gridmod.SDP_FALLBACK_UNKNOWNS
                  else "the Riccati iteration or the SDP fallback")
            lines.append(f"search: {unresolved} of {len(evs)} evaluations unresolved (neither certified nor "
                         f"refuted by {by}; not used)")
    grid = art.get("grid")
    if grid and grid.get("status") is not None:
        flat = grid["status"] if "points" in grid else [s for row in grid["status"] for s in row]
        unresolved = sum(s == "unresolved" for s in flat)
        if unresolved:
            lines.append(f"grid: {unresolved} of {len(flat)} points unresolved (neither certified nor refuted)")
    return lines + edge_lines(art)


def edge_lines(art: dict[str, Any]) -> list[str]:
    """A continuous-time design whose chosen rates reach the box's ``max``: the guarantee may fall
    with a larger box (the IP02 continuous design is on its edge: q = 20 gives 1.1 % less)."""
    vmax = (art.get("grid") or {}).get("max") or (art.get("search") or {}).get("max")
    Pi = (art.get("controller") or {}).get("metzler")
    if not vmax or Pi is None or art.get("sampling_period") is not None:
        return []
    P = np.asarray(Pi, float)
    off = P[~np.eye(len(P), dtype=bool)]
    if off.size and float(off.max()) >= float(vmax) * (1 - 1e-9):
        where = "[design.grid] max" if art.get("grid") else "[design.search] max"
        return [f"note: the chosen Metzler matrix has a rate at the box's edge ({float(off.max()):g} = max): the "
                f"guarantee may fall with a larger {where}"]
    return []
