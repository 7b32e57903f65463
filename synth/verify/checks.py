"""One row of a verification table."""

from __future__ import annotations

from dataclasses import dataclass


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
    """

    name: str
    value: float | str
    limit: str
    passed: bool
    detail: str = ""

    def as_dict(self) -> dict:
        v = self.value
        if isinstance(v, float):
            v = float(v)
        return {"name": self.name, "value": v, "limit": self.limit, "passed": bool(self.passed),
                "detail": self.detail}
