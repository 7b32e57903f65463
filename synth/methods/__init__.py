"""The design methods of synth, one module each, and their registry.

================  ====================================  ==========================================
``method``        module                                what
================  ====================================  ==========================================
``lqr``           :mod:`synth.methods.lqr`              linear-quadratic regulator
``place``         :mod:`synth.methods.place`            pole placement
``lm-h2``         :mod:`synth.methods.lm_h2`            Lyapunov-Metzler switched H2 (seed 002)
``lm-h2``         :mod:`synth.methods.network`          the same on a network: plants on one channel
``pid``           :mod:`synth.methods.pid`              reaction-wheel PID (seed 003)
``pfl``           :mod:`synth.methods.furuta`           partial feedback linearization (seed 000)
``sida-pbc``      :mod:`synth.methods.furuta`           SIDA-PBC (seed 000)
================  ====================================  ==========================================

Each is a :class:`~synth.methods.base.Method` that its module registers at import
(:func:`register`, as a method of one's own would be); this package only imports them.  The spec,
pipeline, artifact, verify and command-line layers find a method through the registry
(:mod:`synth.methods.registry`: by the spec's ``method`` and plant kind, or by an artifact's
``method_tag``) and know no method otherwise (``docs/architecture.md``).
"""

from __future__ import annotations

from synth.methods.base import Entries, Method, RegionSweep, Run, SpecContext, SwitchingPlots, plant_kind
from synth.methods.registry import (
    METHODS,
    TAG_KEY,
    artifact_tag,
    for_artifact,
    for_design,
    get,
    named,
    names,
    rebuild_artifact,
    register,
    resolve,
)

# isort: off
# the built-in methods, in the order the docs list them (and the registry keeps): each registers itself
from synth.methods import lqr, place, lm_h2, network, pid, furuta  # noqa: F401
# isort: on

__all__ = ["METHODS", "TAG_KEY", "Entries", "Method", "RegionSweep", "Run", "SpecContext", "SwitchingPlots",
           "artifact_tag", "for_artifact", "for_design", "get", "named", "names", "plant_kind", "rebuild_artifact",
           "register", "resolve"]
