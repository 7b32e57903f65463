"""The few exceptions of synth, one per layer that raises them.

* The library (models, sampling, synthesis, simulation, verification) raises
  :class:`ArgumentError` (and its :class:`DimensionError`) naming the *Python
  argument* that is wrong (``Pi``, ``outputs[1].F``, ``period``), and
  :class:`SolverError` when a numerical solver breaks.  An infeasible problem
  is not an exception: it is a result with status ``"infeasible"``.
* The spec layer (:mod:`synth.spec`, :mod:`synth.pipeline`, the method
  modules of :mod:`synth.methods`) raises :class:`SpecError` naming the spec
  *key* (``design.outputs[1].F``); it maps library errors to keys once
  (:func:`synth.spec_fields.spec_keys`).
* Reading an artifact raises :class:`ArtifactError` naming the JSON path; a recorded data
  file that cannot be used raises :class:`DataError` naming the file.

Only the command line knows flags (``--out``); it maps ``SpecError`` and
``ArtifactError`` to exit code 2 with their message on one line.
"""

from __future__ import annotations


class SynthError(Exception):
    """Base class of every error synth raises on purpose."""


class ArgumentError(SynthError, ValueError):
    """A Python argument of a library call is invalid; the message names the argument.

    The library (everything below the spec layer) raises this, never :class:`SpecError`:
    a Python user passed ``Pi`` or ``outputs[1]``, not a spec key.  The spec layer maps the
    argument to the spec key it came from.

    Attributes
    ----------
    argument : str or None
        The argument's name as the caller wrote it (``"Q"``, ``"outputs[1].F"``).
    detail : str
        The message without the argument's name.
    """

    def __init__(self, message: str, *, argument: str | None = None):
        self.argument = argument
        self.detail = message
        super().__init__(f"{argument}: {message}" if argument else message)


class DimensionError(ArgumentError):
    """A matrix of the wrong shape: says "expected (r, c) but found (k, l)"."""


class SolverError(SynthError, RuntimeError):
    """A numerical solver failed (not: reported infeasibility)."""


class MissingDependencyError(SynthError, ImportError):
    """An optional extra (``synth[plot]``, ``synth[distributed]``) is not installed."""


class _Located(SynthError, ValueError):
    """An error in a file: the message starts with the file and the key."""

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None):
        self.source = source
        self.key = key
        self.detail = message
        prefix = ": ".join(str(p) for p in (source, key) if p)
        super().__init__(f"{prefix}: {message}" if prefix else message)

    def located(self, source: str):
        """The same error, attributed to the file ``source`` (unchanged if it has one)."""
        if self.source:
            return self
        return type(self)(self.detail, source=source, key=self.key)


class SpecError(_Located):
    """Invalid spec input: a key, a value, a matrix property.

    The message names the file (when known), the key, what was expected and
    what was found.
    """


class DataError(_Located):
    """A recorded data file (a CSV experiment of :mod:`synth.identification`) that cannot be
    used: unreadable, malformed, or a record the procedure cannot analyse (``source`` the file,
    ``key`` the column or the experiment's setting)."""


class ArtifactError(_Located):
    """An artifact that cannot be read: unreadable, not JSON, another schema, or a key that
    violates the format (``key`` is its JSON path, ``controller.gains[0]``)."""


__all__ = ["ArgumentError", "ArtifactError", "DataError", "DimensionError", "MissingDependencyError", "SolverError",
           "SpecError", "SynthError"]
