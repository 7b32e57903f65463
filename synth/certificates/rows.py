"""One row of a verification table, and the row comparing a stored figure with its value re-derived
now (numpy only: the certificates, the checks and the methods build them)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Check:
    """A verified property with its measured figure.

    Attributes
    ----------
    name : str
        What is checked (``"Riccati residual"``, ``"P > 0"``).
    value : float or str
        The measured figure.
    limit : str
        The acceptance rule, human-readable (``"<= 1e-08"``).
    passed : bool
    detail : str
        Context (which matrix, which mode, which initial state).
    data : dict
        The figures behind the row, by name (``{"simulated_cost": ..., "switches": ...}``),
        for programs that read the table; empty when ``value`` says it all.
    """

    name: str
    value: float | str
    limit: str
    passed: bool
    detail: str = ""
    data: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The row as JSON-ready values: a non-finite figure (an absurd artifact's ``inf``) becomes
        the string ``"inf"`` / ``"-inf"`` / ``"nan"`` (JSON has no such numbers)."""
        out = {"name": self.name, "value": _json_number(self.value), "limit": self.limit,
               "passed": bool(self.passed), "detail": self.detail}
        if self.data:
            out["data"] = _json_number(dict(self.data))
        return out


def _json_number(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else str(v)
    if isinstance(v, dict):
        return {k: _json_number(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_json_number(x) for x in v]
    return v


def stored_matches(name: str, stored, recomputed, *, rtol: float, detail: str = "") -> Check:
    """A row comparing a number (or array) the artifact stores with its value re-derived now.

    Complex arrays (eigenvalues) are compared as sorted sets; a missing stored value fails.
    """
    import numpy as np

    if stored is None:
        return Check(name, "missing", f"rel. diff <= {rtol:g}", False, "the artifact stores no value")
    a = np.asarray(stored)
    b = np.asarray(recomputed)
    if a.ndim == 2 and a.shape[1] == 2 and b.ndim == 1 and b.size == a.shape[0]:  # [re, im] pairs
        a = np.sort_complex(a[:, 0] + 1j * a[:, 1])
        b = np.sort_complex(b.astype(complex))
    a, b = a.astype(complex).ravel(), b.astype(complex).ravel()
    if a.size != b.size:
        return Check(name, f"{a.size} vs {b.size} values", f"rel. diff <= {rtol:g}", False, detail)
    with np.errstate(all="ignore"):
        scale = max(float(np.max(np.abs(b))) if b.size else 0.0, 1e-300)
        diff = float(np.max(np.abs(a - b)) / scale) if a.size else 0.0
    ok = bool(np.isfinite(diff) and diff <= rtol)
    shown = f"stored {_short(a)}, recomputed {_short(b)}"
    return Check(name, diff, f"<= {rtol:g} (relative)", ok, f"{shown}{'; ' + detail if detail else ''}")


def _short(v) -> str:
    import numpy as np

    v = np.asarray(v)
    if v.size == 1:
        z = complex(v.ravel()[0])
        return f"{z.real:.6g}" if z.imag == 0 else f"{z.real:.4g}{z.imag:+.4g}j"
    return f"{v.size} values"
