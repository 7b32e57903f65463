"""synth: controller synthesis by convex optimization, with certificates.

The package's folders follow the pipeline::

    spec -> plants -> linear -> sampling -> problems -> synthesis
         -> methods -> artifact -> simulate -> verify

The names most users need are here (``synth.lqr``, ``synth.LinearModel``,
``synth.solve_spec``, ...), imported on first use so that ``import synth`` stays light;
everything the ``synth`` command line does is available from Python: from a spec
(:func:`synth.pipeline.solve_spec` is the one-call entry point), or object first, without one::

    design = synth.lqr(model, cost)          # model: a LinearModel or a control.StateSpace
    checks = synth.verify(design)            # synth verify's rows, from the artifact built in memory
    synth.write(design, "design.json")       # the artifact synth verify reads

How batches run (workers, backend, progress) is one :class:`synth.Execution`, given as
``execution=`` or by an enclosing ``with synth.parallel.execution(...)`` block
(:mod:`synth.parallel`).

``docs/architecture.md`` describes the layers.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("synth")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+source"

from synth.errors import (
    ArgumentError,
    ArtifactError,
    DataError,
    DimensionError,
    MissingDependencyError,
    SolverError,
    SpecError,
    SynthError,
)

#: Public names and the module that defines each (PEP 562 lazy attributes).
_LAZY = {
    "LinearModel": "synth.linear",
    "SwitchedModel": "synth.linear",
    "TimeBase": "synth.linear",
    "QuadraticCost": "synth.sampling",
    "discretize": "synth.sampling",
    "discretize_cost": "synth.sampling",
    "StateFeedback": "synth.controllers.state_feedback",
    "SwitchedStateFeedback": "synth.controllers.state_feedback",
    "lqr": "synth.synthesis.lqr",
    "place": "synth.synthesis.place",
    "lm_h2": "synth.synthesis.lm_h2",
    "SearchOptions": "synth.synthesis.search",
    "metzler_grid": "synth.synthesis.metzler",
    "Member": "synth.network",
    "NetworkModel": "synth.network",
    "network_model": "synth.network",
    "network_h2": "synth.synthesis.network_h2",
    "check_lm_h2_lmi": "synth.problems.lmi_check",
    "simulate": "synth.simulate",
    "build_plant": "synth.plants",
    "load_spec": "synth.spec",
    "parse_spec": "synth.spec",
    "solve_spec": "synth.pipeline",
    "build_artifact": "synth.artifact",
    "to_artifact": "synth.artifact",
    "write": "synth.artifact",
    "write_artifact": "synth.artifact",
    "load_artifact": "synth.artifact",
    "verify": "synth.verify",
    "verify_artifact": "synth.verify",
    "Execution": "synth.parallel",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'synth' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = [  # noqa: PLE0604 - the lazy names are strings too
    "ArgumentError", "ArtifactError", "DataError", "DimensionError", "MissingDependencyError", "SolverError",
    "SpecError", "SynthError", "__version__", *_LAZY,
]
