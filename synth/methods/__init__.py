"""The design methods of synth, one module each, and their registry.

================  ====================================  =========================================
``method``        module                                what
================  ====================================  =========================================
``lqr``           :mod:`synth.methods.lqr`              linear-quadratic regulator
``place``         :mod:`synth.methods.place`            pole placement
``lm-h2``         :mod:`synth.methods.lm_h2`            Lyapunov-Metzler switched H2 (seed 002)
``pid``           :mod:`synth.methods.pid`              reaction-wheel PID (seed 003)
``pfl``           :mod:`synth.methods.furuta`           partial feedback linearization (seed 000)
``sida-pbc``      :mod:`synth.methods.furuta`           SIDA-PBC (seed 000)
================  ====================================  =========================================

Each is a :class:`~synth.methods.base.Method`; the spec, pipeline, artifact, verify and
command-line layers find it here by name and know no method otherwise.  A new method is one
module and its :func:`register` call (``docs/architecture.md``).
"""

from __future__ import annotations

from synth.errors import ArgumentError, SpecError
from synth.methods import furuta, lm_h2, lqr, pid, place
from synth.methods.base import Entries, Method, SpecContext

#: Every method by its ``[design] method`` name, in the order the docs list them.
METHODS: dict[str, Method] = {m.name: m for m in (lqr.METHOD, place.METHOD, lm_h2.METHOD, pid.METHOD,
                                                  furuta.PFL, furuta.SIDA_PBC)}


def register(method: Method) -> Method:
    """Add a method to the registry (``docs/architecture.md``, "How to add a method").

    Raises
    ------
    ArgumentError
        If the name is empty or already taken.
    """
    if not method.name or method.name in METHODS:
        raise ArgumentError(f"expected a new method name, found {method.name!r} (taken: "
                            f"{', '.join(METHODS)})", argument="method.name")
    METHODS[method.name] = method
    return method


def get(name: str) -> Method:
    """The method called ``name``.

    Raises
    ------
    SpecError
        Naming ``design.method`` when there is none of that name.
    """
    try:
        return METHODS[name]
    except KeyError:
        raise SpecError(f"unknown method {name!r}; expected one of: {', '.join(METHODS)}",
                        key="design.method") from None


__all__ = ["METHODS", "Entries", "Method", "SpecContext", "get", "register"]
