"""What every built-in plant provides.

A plant is a frozen dataclass of physical parameters (SI units, each cited to
its seed table or equation in the class docstring) with

* ``STATE_NAMES`` and ``INPUT_NAMES``: the state order, written out, and
  ``STATE_UNITS`` and ``INPUT_UNITS``: their SI units (:meth:`Plant.labels` joins them,
  ``"theta [rad]"``, for axes and tables);
* ``PARAM_SETS``: named parameter sets shipped from the seeds (``dict`` of
  field name to value), with ``DEFAULT_SET`` naming the one used by default;
* ``dynamics(x, u)``: the nonlinear vector field ``x' = f(x, u)``;
* ``equilibrium()``: the operating point ``(x_eq, u_eq)`` used for design
  (the upright pendulum);
* ``jacobians(x, u)``: the analytic ``(df/dx, df/du)`` at any point;
* ``linearize()``: the continuous-time :class:`~synth.linear.LinearModel` at
  the operating point (the analytic Jacobians there);
* ``printed_model()``: the linear model as printed in the seed, where the seed
  prints one (it may differ from ``linearize()``; ``docs/models.md`` says why),
  else ``None``.

The nonlinear dynamics and the linearization are plain functions of the
parameters; nothing here knows about controllers or solvers.
"""

from __future__ import annotations

import dataclasses
from typing import Any, ClassVar

import numpy as np

from synth.errors import ArgumentError
from synth.linear import LinearModel


@dataclasses.dataclass(frozen=True)
class Plant:
    """Base class of the built-in nonlinear plants (see the module docstring)."""

    NAME: ClassVar[str] = ""
    STATE_NAMES: ClassVar[tuple[str, ...]] = ()
    INPUT_NAMES: ClassVar[tuple[str, ...]] = ()
    STATE_UNITS: ClassVar[tuple[str, ...]] = ()
    INPUT_UNITS: ClassVar[tuple[str, ...]] = ()
    PARAM_SETS: ClassVar[dict[str, dict[str, float]]] = {}
    DEFAULT_SET: ClassVar[str] = ""
    #: Index of the angle states (measured from upright) used for "fell over" checks.
    ANGLE_STATES: ClassVar[tuple[int, ...]] = ()

    @classmethod
    def labels(cls) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """``(state labels, input labels)``: each name with its unit, ``"x_c [m]"``."""
        return labelled(cls.STATE_NAMES, cls.STATE_UNITS), labelled(cls.INPUT_NAMES, cls.INPUT_UNITS)

    @classmethod
    def from_params(cls, param_set: str | None = None, params: dict[str, Any] | None = None) -> Plant:
        """Build the plant from a named parameter set, overridden by ``params``.

        Raises
        ------
        ArgumentError
            On an unknown set name, an unknown parameter, or a value that is
            not a finite number.
        """
        name = param_set or cls.DEFAULT_SET
        if name not in cls.PARAM_SETS:
            known = ", ".join(sorted(cls.PARAM_SETS))
            raise ArgumentError(f"unknown parameter set {name!r} for model {cls.NAME!r}; known: {known}",
                            argument="param_set")
        values = dict(cls.PARAM_SETS[name])
        fields = {f.name for f in dataclasses.fields(cls)}
        for key, val in (params or {}).items():
            if key not in fields:
                raise ArgumentError(
                    f"unknown parameter {key!r} for model {cls.NAME!r}; known: {', '.join(sorted(fields))}",
                    argument=f"params.{key}",
                )
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not np.isfinite(val):
                raise ArgumentError(f"expected a finite number, found {val!r}", argument=f"params.{key}")
            values[key] = float(val)
        return cls(**values)

    # -- to be provided by each plant -------------------------------------------------
    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def equilibrium(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def jacobians(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        raise NotImplementedError

    def printed_model(self) -> LinearModel | None:
        """The seed's printed linear model, if it prints one."""
        return None

    # -- shared -------------------------------------------------------------------------
    def linearize(self) -> LinearModel:
        """Continuous-time linear model at :meth:`equilibrium` (analytic Jacobians)."""
        x, u = self.equilibrium()
        A, B = self.jacobians(x, u)
        return LinearModel(A, B, None, self.STATE_NAMES, self.INPUT_NAMES)

    def params(self) -> dict[str, float]:
        """The physical parameters as a plain dict (for the artifact)."""
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def numerical_jacobians(self, x: np.ndarray, u: np.ndarray, h: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """Central-difference Jacobians of :meth:`dynamics` (a check of the analytic ones)."""
        x = np.asarray(x, float)
        u = np.atleast_1d(np.asarray(u, float))
        n, m = x.size, u.size
        A = np.zeros((n, n))
        B = np.zeros((n, m))
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            A[:, j] = (self.dynamics(x + e, u) - self.dynamics(x - e, u)) / (2 * h)
        for j in range(m):
            e = np.zeros(m)
            e[j] = h
            B[:, j] = (self.dynamics(x, u + e) - self.dynamics(x, u - e)) / (2 * h)
        return A, B


def labelled(names, units=()) -> tuple[str, ...]:
    """``"name [unit]"`` for each name that has a unit, the bare name otherwise."""
    units = tuple(units)
    return tuple(f"{name} [{units[k]}]" if k < len(units) and units[k] else str(name)
                 for k, name in enumerate(names))


def scalar_input(u: np.ndarray | float) -> np.ndarray | float:
    """The single input as a scalar (or a row, for vectorized calls)."""
    u = np.asarray(u, dtype=float)
    return u if u.ndim == 0 else u[0]


def check_fields(plant: Plant, positive: tuple[str, ...], nonnegative: tuple[str, ...]) -> None:
    """Coerce every field to float; raise ArgumentError on a non-finite or out-of-range value."""
    for f in dataclasses.fields(plant):
        val = getattr(plant, f.name)
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not np.isfinite(val):
            raise ArgumentError(
                f"expected a finite number, found {val!r}", argument=f"params.{f.name}"
            )
        object.__setattr__(plant, f.name, float(val))
    for name in positive:
        if getattr(plant, name) <= 0:
            raise ArgumentError(
                f"expected {name} > 0, found {getattr(plant, name)}", argument=f"params.{name}"
            )
    for name in nonnegative:
        if getattr(plant, name) < 0:
            raise ArgumentError(
                f"expected {name} >= 0, found {getattr(plant, name)}", argument=f"params.{name}"
            )
