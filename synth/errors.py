"""The few exceptions of synth.

User errors (a bad spec, wrong sizes, an unstabilizable plant) are
:class:`SpecError` or :class:`DimensionError`; the command line maps them to
exit code 2 with their message on one line.  A solver that breaks is a
:class:`SolverError`.  An infeasible problem is not an exception: it is a
result with status ``"infeasible"``.
"""


class SynthError(Exception):
    """Base class of every error synth raises on purpose."""


class SpecError(SynthError, ValueError):
    """Invalid user input: a spec key, a value, a matrix property.

    The message names the file (when known), the key, what was expected and
    what was found.
    """

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None):
        self.source = source
        self.key = key
        self.detail = message
        parts = []
        if source:
            parts.append(str(source))
        if key:
            parts.append(key)
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)

    def located(self, source: str) -> "SpecError":
        """Return the same error, attributed to the file ``source``."""
        if self.source:
            return self
        err = type(self)(self.detail, source=source, key=self.key)
        return err


class DimensionError(SpecError):
    """A matrix of the wrong shape: says expected (r, c) and found (k, l)."""


class ArgumentError(SynthError, ValueError):
    """A Python argument of a library call is invalid; the message names the argument.

    The library (everything below the spec layer) raises this, never :class:`SpecError`:
    a Python user passed ``Pi`` or ``outputs[1]``, not a spec key.  The spec layer maps the
    argument to the spec key it came from.
    """

    def __init__(self, message: str, *, argument: str | None = None):
        self.argument = argument
        self.detail = message
        super().__init__(f"{argument}: {message}" if argument else message)


class SolverError(SynthError, RuntimeError):
    """A numerical solver failed (not: reported infeasibility)."""
