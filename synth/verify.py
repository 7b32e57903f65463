"""``synth verify``: re-check an artifact's certificates and re-simulate its closed loop.

:func:`verify_artifact` returns one :class:`~synth.checks.rows.Check` per
property with its measured figure; the command line prints them as a table
and exits 0 when all pass, 1 otherwise.  :func:`verify` does the same for a design made in
Python: its artifact is built in memory (:func:`synth.artifact.to_artifact`, no file) and
checked by the same code.  The rows of each method come from its
module (:meth:`synth.methods.base.Method.verify`); the rows they share are in
:mod:`synth.checks.simulation` and :mod:`synth.checks.switched`, the certificates' own in
:mod:`synth.certificates`.
"""

from __future__ import annotations

import sys
import types
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from synth import methods, parallel
from synth.artifact import check_schema, migrate, to_artifact
from synth.checks.rebuild import Rebuilt, rebuild
from synth.checks.rows import Check
from synth.errors import ArgumentError, SolverError

if TYPE_CHECKING:
    from synth.plants import Plant
    from synth.synthesis.result import Design


def verify_artifact(art: dict[str, Any], *, execution: parallel.Execution | None = None) -> list[Check]:
    """Every check that applies to the artifact's method (the one its tag names,
    :func:`synth.methods.for_artifact`), on the artifact as that method rebuilds it; the
    method's checks run inside a :func:`synth.parallel.execution` block of ``execution``
    (``None``: :func:`synth.parallel.current`).

    Raises
    ------
    ArtifactError
        If the artifact is malformed (missing keys, wrong shapes), naming the key, or its method
        is not registered.
    ArgumentError
        ``execution`` is not an :class:`~synth.parallel.Execution`.
    """
    ex = parallel.current(execution)
    method = methods.for_artifact(art)
    rb = method.rebuild(art)
    if art["status"] == "infeasible":
        return [Check("design status", art["status"], "optimal", False, "nothing to verify")]
    try:
        with parallel.execution(ex):
            rows = method.verify(rb)
        return rows + _passed_claim(art) + not_rechecked(art, method.rechecked | {"certificates.passed"})
    except (ArgumentError, SolverError, ArithmeticError, np.linalg.LinAlgError, MemoryError) as exc:
        # numbers the checks cannot even compute with (gains scaled by 1e300, say): a failing
        # row, at once, rather than a traceback or a run of minutes
        return [Check("verification could run", type(exc).__name__, "no numerical failure", False,
                      f"stopped: {exc}; the artifact's numbers are out of any usable range")]


def verify(design: Design | Mapping[str, Any], *, execution: parallel.Execution | None = None, name: str = "unnamed",
           plant: Plant | None = None, simulation: Mapping[str, Any] | None = None) -> list[Check]:
    """Every check of a design, or of an artifact dict, as ``synth verify`` runs them.

    Parameters
    ----------
    design : Design or dict
        What a synthesis function returned (:func:`synth.lqr`, :func:`synth.lm_h2`, ...), or an
        artifact dict (:func:`synth.artifact.load_artifact`; one of an earlier ``schema_revision`` is
        migrated first, :func:`synth.artifact.migrate`).  A design becomes its artifact in
        memory (:func:`synth.artifact.to_artifact` with ``name``, ``plant``, ``simulation``),
        checked against the schema as a file would be, then verified from it alone.
    execution : synth.parallel.Execution, optional
        As :func:`verify_artifact`.
    name, plant, simulation
        As :func:`synth.artifact.to_artifact` (for a design only).

    Returns
    -------
    list of Check
        ``all(c.passed for c in checks)`` is what ``synth verify``'s exit code 0 says.

    Raises
    ------
    ArgumentError
        As :func:`synth.artifact.to_artifact`.
    ArtifactError
        A malformed artifact dict, naming the key.
    """
    if isinstance(design, Mapping):
        return verify_artifact(migrate(dict(design)), execution=execution)
    art = to_artifact(design, name=name, plant=plant, simulation=simulation)
    check_schema(art)
    return verify_artifact(art, execution=execution)


class _CallableModule(types.ModuleType):
    """This module calls as its function :func:`verify` does.  ``synth.verify`` is the function
    (``synth.__getattr__``), but Python makes a package's attribute its submodule when that is
    imported first (``from synth.verify import verify_artifact`` before any ``synth.verify``):
    ``synth.verify(design)`` then still runs :func:`verify`."""

    def __call__(self, *args: Any, **kwargs: Any) -> list[Check]:
        return verify(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule


__all__ = ["Check", "Rebuilt", "rebuild", "verify", "verify_artifact"]


#: The artifact's entries of results (as opposed to inputs, which verify rebuilds from).
RESULT_ENTRIES = ("costs", "certificates", "grid", "search", "analysis", "extra", "network")


def _passed_claim(art: dict[str, Any]) -> list[Check]:
    """``certificates.passed`` of a design that says it is optimal must be ``true``: the rows above
    re-derive the certificate itself; an edited or inconsistent flag fails here."""
    cert = art.get("certificates") or {}
    if "passed" not in cert:
        return []
    ok = cert["passed"] is True or art.get("status") != "optimal"
    return [Check("certificates.passed agrees with the status", str(cert["passed"]).lower(),
                  "true for an optimal design", ok, f"status {art.get('status')}")]


def not_rechecked(art: dict[str, Any], rechecked: frozenset[str]) -> list[Check]:
    """A row listing the stored values of the result entries that the method's checks do not
    re-derive (timings, counts, a sweep's outcomes, flags and statuses): said, not silently trusted."""
    left: dict[str, int] = {}

    def walk(value: Any, path: str) -> None:
        if any(path == r or path.startswith(r + ".") for r in rechecked):
            return
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{path}.{k}")
        elif isinstance(value, list):
            n = sum(1 for _ in _numbers(value))
            if n:
                left[path] = left.get(path, 0) + n
        elif isinstance(value, (int, float, str)):  # flags and statuses are claims too
            left[path] = left.get(path, 0) + 1

    for key in RESULT_ENTRIES:
        if key in art:
            walk(art[key], key)
    if not left:
        return []
    groups: dict[str, dict[str, int]] = {}
    for path, n in left.items():
        head, _, rest = path.partition(".")
        sub = rest.split(".")[0] or head
        groups.setdefault(head, {})[sub] = groups.get(head, {}).get(sub, 0) + n
    listed = "; ".join(f"{head}: {', '.join(sorted(subs))} ({sum(subs.values())} values)"
                       for head, subs in sorted(groups.items()))
    total = sum(sum(subs.values()) for subs in groups.values())
    return [Check("not re-checked (stored as computed)", total, "listed", True, listed)]


def _numbers(value: Any):
    if isinstance(value, list):
        for v in value:
            yield from _numbers(v)
    elif isinstance(value, dict):
        for v in value.values():
            yield from _numbers(v)
    elif isinstance(value, (int, float, str)):
        yield value
