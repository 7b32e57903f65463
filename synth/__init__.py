"""synth: controller synthesis by convex optimization, with certificates.

The pipeline reads off the module names::

    spec -> plants -> linear -> sampling -> problems -> synthesis
         -> controller -> artifact -> simulate -> verify

Everything the ``synth`` command line does is available from Python; see
:func:`synth.pipeline.solve_spec` for the one-call entry point.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("synth")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+source"

from synth.errors import DimensionError, SolverError, SpecError, SynthError
from synth.linear import LinearModel

__all__ = ["DimensionError", "LinearModel", "SolverError", "SpecError", "SynthError", "__version__"]
