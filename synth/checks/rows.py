"""One row of a verification table."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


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
        v = self.value
        if isinstance(v, float):
            v = float(v)
        out = {"name": self.name, "value": v, "limit": self.limit, "passed": bool(self.passed),
               "detail": self.detail}
        if self.data:
            out["data"] = dict(self.data)
        return out
