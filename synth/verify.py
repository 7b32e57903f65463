"""``synth verify``: re-check an artifact's certificates and re-simulate its closed loop.

:func:`verify_artifact` returns one :class:`~synth.checks.rows.Check` per
property with its measured figure; the command line prints them as a table
and exits 0 when all pass, 1 otherwise.  The rows of each method come from its
module (:meth:`synth.methods.base.Method.verify`); the rows they share are in
:mod:`synth.checks.simulation`, :mod:`synth.checks.lmi` and :mod:`synth.checks.switched`.
"""

from __future__ import annotations

from typing import Any

from synth import methods
from synth.checks.rebuild import Rebuilt, rebuild
from synth.checks.rows import Check
from synth.errors import ArgumentError, ArtifactError, SpecError


def verify_artifact(art: dict[str, Any], *, jobs: int | None = None) -> list[Check]:
    """Every check that applies to the artifact's method.

    Raises
    ------
    ArtifactError
        If the artifact is malformed (missing keys, wrong shapes), naming the key.
    """
    rb = rebuild(art)
    try:
        method = methods.get(art["method"])
    except SpecError:
        raise ArtifactError(f"no verifier for method {art['method']!r}", key="method") from None
    if art["status"] == "infeasible" or (rb.controller is None and "gains" in (art.get("controller") or {})):
        return [Check("design status", art["status"], "optimal", False, "nothing to verify")]
    try:
        return method.verify(rb, jobs=jobs)
    except ArgumentError as exc:
        raise ArtifactError(exc.detail, key=exc.argument) from None


__all__ = ["Check", "Rebuilt", "rebuild", "verify_artifact"]
