"""The one immutable state-space type of synth: ``x' = A x + B u`` or
``x[k+1] = A x[k] + B u[k]``.

The time base is part of the value: ``period=None`` is continuous time, a
positive float is the sampling period of a discrete-time model.  Arrays are
copied and made read-only on construction, so a model cannot change after it
was validated.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from synth import tolerances
from synth.errors import ArgumentError, DimensionError


def as_matrix(value: Any, name: str, *, shape: tuple[int | None, int | None] | None = None) -> np.ndarray:
    """Convert ``value`` to a finite 2-D float array, or raise a named error.

    Parameters
    ----------
    value : array_like
        Nested lists or an array. A flat list is read as a row vector only if
        ``shape`` asks for one row; otherwise a 1-D input is an error.
    name : str
        Argument name used in messages (``"A"``, ``"outputs[1].F"``).
    shape : tuple of (int or None), optional
        Expected shape; ``None`` entries are free.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a matrix of numbers (nested lists), found {value!r:.60}",
                            argument=name) from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if shape is not None and shape[0] == 1:
            arr = arr.reshape(1, -1)
        elif shape is not None and shape[1] == 1:
            arr = arr.reshape(-1, 1)
        else:
            raise DimensionError(
                f"expected a matrix (a list of rows), found a flat list of {arr.size}", argument=name
            )
    if arr.ndim != 2:
        raise DimensionError(f"expected a 2-D matrix, found {arr.ndim} dimensions", argument=name)
    if arr.size and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ArgumentError(
            f"entries must be finite numbers, found {arr[tuple(bad)]} at row {bad[0]}, column {bad[1]}",
            argument=name,
        )
    if shape is not None:
        exp = tuple(arr.shape[i] if s is None else s for i, s in enumerate(shape))
        if arr.shape != exp:
            raise DimensionError(f"expected shape {exp} but found {arr.shape}", argument=name)
    return arr


def as_vector(value: Any, name: str, *, length: int | None = None) -> np.ndarray:
    """Convert ``value`` to a finite 1-D float array of the given length."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a list of numbers, found {value!r:.60}", argument=name) from None
    if arr.ndim == 2 and 1 in arr.shape:
        arr = arr.ravel()
    if arr.ndim != 1:
        raise DimensionError(f"expected a flat list of numbers, found shape {arr.shape}", argument=name)
    if not np.all(np.isfinite(arr)):
        raise ArgumentError("entries must be finite numbers, found NaN or infinity", argument=name)
    if length is not None and arr.size != length:
        raise DimensionError(f"expected length {length} but found {arr.size}", argument=name)
    return arr


def frozen_array(arr: np.ndarray) -> np.ndarray:
    """A read-only float copy of ``arr`` (what every immutable type of synth stores)."""
    out = np.array(arr, dtype=float, copy=True)
    out.setflags(write=False)
    return out


def sym(M: Any) -> np.ndarray:
    """``(M + M')/2`` over the last two axes: the symmetric part of a matrix, or of each matrix of a stack."""
    M = np.asarray(M, dtype=float)
    return 0.5 * (M + np.swapaxes(M, -1, -2))


@dataclass(frozen=True, eq=False)
class LinearModel:
    """A linear time-invariant state-space model without outputs.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    period : float or None
        ``None`` for continuous time; the sampling period in seconds (> 0)
        for a discrete-time model.
    state_names, input_names : tuple of str, optional
        Labels used in tables and plots.

    Raises
    ------
    DimensionError
        If ``A`` is not square or ``B`` has a different number of rows.
    ArgumentError
        If an entry is not finite or ``period`` is not positive.
    """

    A: np.ndarray
    B: np.ndarray
    period: float | None = None
    state_names: tuple[str, ...] = field(default=())
    input_names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        A = as_matrix(self.A, "A")
        if A.shape[0] != A.shape[1]:
            raise DimensionError(f"expected a square matrix but found shape {A.shape}", argument="A")
        n = A.shape[0]
        if n == 0:
            raise DimensionError("the plant has no states", argument="A")
        B = as_matrix(self.B, "B", shape=(n, None))
        if B.shape[1] == 0:
            raise DimensionError("the plant has no inputs", argument="B")
        if self.period is not None:
            p = float(self.period)
            if not np.isfinite(p) or p <= 0:
                raise ArgumentError(f"expected a sampling period > 0 seconds, found {self.period}", argument="period")
            object.__setattr__(self, "period", p)
        object.__setattr__(self, "A", frozen_array(A))
        object.__setattr__(self, "B", frozen_array(B))
        sn = tuple(self.state_names) or tuple(f"x{i + 1}" for i in range(n))
        un = tuple(self.input_names) or tuple(f"u{i + 1}" for i in range(B.shape[1]))
        if len(sn) != n:
            raise DimensionError(f"expected {n} state names but found {len(sn)}", argument="state_names")
        if len(un) != B.shape[1]:
            raise DimensionError(f"expected {B.shape[1]} input names but found {len(un)}", argument="input_names")
        object.__setattr__(self, "state_names", sn)
        object.__setattr__(self, "input_names", un)

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.B.shape[1]

    @property
    def is_discrete(self) -> bool:
        """True for a sampled (discrete-time) model."""
        return self.period is not None

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A``."""
        return np.linalg.eigvals(self.A)

    def is_stable_eigenvalue(self, lam: complex, margin: float = tolerances.STABILITY_MARGIN) -> bool:
        """Whether ``lam`` lies strictly inside this time base's stability region."""
        if self.is_discrete:
            return abs(lam) < 1.0 - margin
        return lam.real < -margin

    def closed_loop(self, K: np.ndarray) -> np.ndarray:
        """``A - B K`` for the feedback ``u = -K x``."""
        K = as_matrix(K, "K", shape=(self.m, self.n))
        return self.A - self.B @ K

    def uncontrollable_eigenvalues(self, *, unstable_only: bool = False, rtol: float = 1e-9) -> list[complex]:
        """Eigenvalues ``lam`` of ``A`` with ``rank [A - lam I, B] < n`` (PBH test).

        Parameters
        ----------
        unstable_only : bool
            Only report eigenvalues outside the open stability region: the
            plant is stabilizable exactly when this list is empty.
        rtol : float
            A singular value of ``[A - lam I, B]`` below ``rtol`` times the scale of the
            (balanced) pair counts as zero.

        Notes
        -----
        The test runs on the pair balanced by a diagonal similarity (LAPACK's ``gebal``,
        :func:`scipy.linalg.matrix_balance`), which leaves the controllability of every
        eigenvalue unchanged: a plant with entries over many decades (say ``1e10`` next to
        ``2``) is then judged on the scale of its dynamics, not of its largest entry.
        """
        from scipy.linalg import matrix_balance

        _, (scaling, _) = matrix_balance(np.asarray(self.A), permute=False, separate=True)
        A = self.A / scaling[:, None] * scaling[None, :]
        B = self.B / scaling[:, None]
        scale = max(np.linalg.norm(A, 2), np.linalg.norm(B, 2)) or 1.0
        out = []
        for lam in np.linalg.eigvals(A):
            if unstable_only and self.is_stable_eigenvalue(lam, margin=0.0):
                continue
            M = np.hstack([A - lam * np.eye(self.n), B])
            s = np.linalg.svd(M, compute_uv=False)
            if s[-1] <= rtol * scale and not any(abs(lam - o) <= 1e-8 * scale for o in out):
                out.append(complex(lam))
        return out

    def to_control(self):
        """The model as a :class:`control.StateSpace` with ``C = I``, ``D = 0``."""
        import control

        dt = 0 if self.period is None else self.period
        return control.ss(self.A, self.B, np.eye(self.n), np.zeros((self.n, self.m)), dt)

    @classmethod
    def from_control(cls, sys, *, argument: str = "sys") -> LinearModel:
        """Build from a :class:`control.StateSpace` (its ``C``, ``D`` are ignored).

        ``dt = 0`` (and ``None``, python-control's unspecified time base) is continuous time,
        a number ``dt > 0`` the period of a discrete-time model; ``dt = True`` (discrete, period
        unspecified) is rejected, because an exact discretization and a simulation need the
        period.  State and input labels the user gave (not python-control's ``x[0]``, ``u[0]``)
        become the names.

        Raises
        ------
        ArgumentError
            ``dt = True``, or entries that are not finite (naming ``argument``).
        """
        dt = sys.dt
        if dt is True:
            raise ArgumentError("expected a discrete-time system with a numeric sampling period (control.ss(..., "
                                "dt=0.1)) but found dt=True (period unspecified)", argument=argument)
        period = None if (dt is None or dt == 0) else float(dt)
        names = {}
        for key, labels, generic in (("state_names", "state_labels", "x"), ("input_names", "input_labels", "u")):
            given = tuple(str(v) for v in getattr(sys, labels, ()) or ())
            if given and not all(re.fullmatch(rf"{generic}\[\d+\]", v) for v in given):
                names[key] = given
        try:
            return cls(np.asarray(sys.A), np.asarray(sys.B), period, **names)
        except ArgumentError as exc:
            raise ArgumentError(f"{exc.argument}: {exc.detail}" if exc.argument else exc.detail,
                                argument=argument) from None

    def __repr__(self) -> str:
        base = "continuous" if self.period is None else f"period={self.period:g}"
        return f"LinearModel(n={self.n}, m={self.m}, {base})"


#: The time step of a plant given in discrete time without a period: one step is one time unit.
DISCRETE_STEP = 1.0

_TIME_FORMS = ("continuous", "sampled", "given")


@dataclass(frozen=True)
class TimeBase:
    """The time base of a design: continuous, or discrete with a step, as a type.

    A discrete time base is either a continuous plant **sampled** with a period ``T`` (seconds;
    the artifact's ``sampling_period``), or a plant **given** in discrete time, whose step is
    :data:`DISCRETE_STEP` (one time unit: horizons count steps; a ``control.StateSpace`` given in
    discrete time in Python keeps its own ``dt``).  A model alone holds only its
    step (``LinearModel.period``, python-control's ``dt``), which cannot tell the two apart; a
    design's two models can (:meth:`of`).

    Build one with :meth:`continuous`, :meth:`sampled` or :meth:`given`.

    Attributes
    ----------
    form : {"continuous", "sampled", "given"}
    step : float or None
        The discrete model's step: ``T`` when sampled, :data:`DISCRETE_STEP` (or the given
        model's ``dt``) when given, ``None`` in continuous time (the ``period`` of the design model).
    """

    form: str = "continuous"
    step: float | None = None

    def __post_init__(self) -> None:
        if self.form not in _TIME_FORMS:
            raise ArgumentError(f"expected one of {', '.join(_TIME_FORMS)} but found {self.form!r}", argument="form")
        if self.form == "continuous":
            if self.step is not None:
                raise ArgumentError(f"expected no step in continuous time but found {self.step!r}", argument="step")
        else:
            given = self.form == "given"
            step = DISCRETE_STEP if given and self.step is None else self.step
            argument, what = ("step", "a step > 0") if given else ("period", "a sampling period > 0 seconds")
            if isinstance(step, bool) or not isinstance(step, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(step) or step <= 0:
                raise ArgumentError(f"expected {what}, found {step!r}", argument=argument)
            object.__setattr__(self, "step", float(step))

    @classmethod
    def continuous(cls) -> TimeBase:
        """Continuous time."""
        return cls("continuous")

    @classmethod
    def sampled(cls, period: float) -> TimeBase:
        """A continuous plant sampled every ``period`` seconds (``ArgumentError`` naming ``period``)."""
        return cls("sampled", period)

    @classmethod
    def given(cls, step: float = DISCRETE_STEP) -> TimeBase:
        """A plant given in discrete time: step :data:`DISCRETE_STEP` unless it has its own
        (``ArgumentError`` naming ``step``)."""
        return cls("given", step)

    @classmethod
    def of(cls, model: LinearModel | SwitchedModel, design_model: LinearModel | SwitchedModel | None = None
           ) -> TimeBase:
        """The time base of a plant ``model`` (continuous, or given in discrete time) and the model a
        design ran on (``model`` itself, or its discretization)."""
        if model.is_discrete:
            return cls.given(model.period)
        if design_model is not None and design_model.is_discrete:
            return cls.sampled(design_model.period)
        return cls.continuous()

    @property
    def discrete(self) -> bool:
        """Discrete time: sampled, or given so."""
        return self.step is not None

    @property
    def is_sampled(self) -> bool:
        """A continuous plant sampled with :attr:`period`."""
        return self.form == "sampled"

    @property
    def is_given(self) -> bool:
        """A plant given in discrete time (nothing was sampled)."""
        return self.form == "given"

    @property
    def period(self) -> float | None:
        """The sampling period ``T`` in seconds (the artifact's ``sampling_period``): ``None`` unless sampled."""
        return self.step if self.form == "sampled" else None

    @property
    def unit(self) -> str:
        """What a horizon counts: ``"steps"`` for a plant given in discrete time, else ``"s"``."""
        return "steps" if self.form == "given" else "s"

    def steps(self, t_final: float) -> int:
        """The discrete steps in ``t_final`` (at least one); ``ArgumentError`` in continuous time."""
        if self.step is None:
            raise ArgumentError("continuous time has no steps", argument="t_final")
        return max(1, round(t_final / self.step))

    def span(self, t_final: float) -> str:
        """``t_final`` as a report says it: ``"40 steps"`` (given in discrete time) or ``"4 s"``."""
        return f"{self.steps(t_final)} steps" if self.form == "given" else f"{t_final:g} s"

    def __str__(self) -> str:
        if self.form == "sampled":
            return f"sampled every {self.step:g} s"
        return "continuous time" if self.form == "continuous" else "given in discrete time"


@dataclass(frozen=True, eq=False)
class SwitchedModel:
    """A switched linear plant: ``x' = A_i x + B_i u`` in mode ``i`` (or
    ``x[k+1] = A_i x[k] + B_i u[k]``), the mode chosen by a switching rule.

    Parameters
    ----------
    A : sequence of array_like, each (n, n)
        One state matrix per mode, at least two.
    B : sequence of array_like or None
        One input matrix per mode, all ``(n, m)``; ``None`` (or an empty
        sequence) for a plant without input, switched by the rule alone
        (``m = 0``).
    period : float or None
        As :class:`LinearModel`: ``None`` continuous time, else the step of a
        discrete-time model.
    state_names, input_names : tuple of str, optional
    outputs : sequence of (E, F), optional
        One output ``z_i = E_i x + F_i u`` per mode (``E_i`` is ``(p_i, n)``, ``F_i`` is
        ``(p_i, m)``), in this model's time base (a sampled cost's factors on a discrete model),
        or none (the default).  :func:`discounted` keeps them; a discretization, which has
        outputs of its own (the factors of the sampled cost), does not.

    Raises
    ------
    DimensionError
        Fewer than two modes, modes of different sizes, ``B`` for some modes only, outputs for
        some modes only or of the wrong size.
    ArgumentError
        A non-finite entry, a bad period, an output that is not a pair.
    """

    A: tuple[np.ndarray, ...]
    B: tuple[np.ndarray, ...] | None = None
    period: float | None = None
    state_names: tuple[str, ...] = field(default=())
    input_names: tuple[str, ...] = field(default=())
    outputs: tuple[tuple[np.ndarray, np.ndarray], ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        As = list(self.A)
        if len(As) < 2:
            raise DimensionError(f"expected at least 2 modes but found {len(As)}", argument="A")
        A = []
        for i, Ai in enumerate(As):
            M = as_matrix(Ai, f"A[{i}]")
            if M.shape[0] != M.shape[1]:
                raise DimensionError(f"expected a square matrix but found shape {M.shape}", argument=f"A[{i}]")
            if A and M.shape != A[0].shape:
                raise DimensionError(f"expected shape {A[0].shape} (as mode 1) but found {M.shape}",
                                     argument=f"A[{i}]")
            A.append(M)
        n = A[0].shape[0]
        if n == 0:
            raise DimensionError("the plant has no states", argument="A")
        Bs = [] if self.B is None else list(self.B)
        if Bs and len(Bs) != len(A):
            raise DimensionError(f"expected an input matrix for each of the {len(A)} modes (or for none: "
                                 f"switching only) but found {len(Bs)}", argument="B")
        B = []
        for i, Bi in enumerate(Bs):
            M = as_matrix(Bi, f"B[{i}]", shape=(n, None))
            if B and M.shape != B[0].shape:
                raise DimensionError(f"expected shape {B[0].shape} (as mode 1) but found {M.shape}",
                                     argument=f"B[{i}]")
            B.append(M)
        m = B[0].shape[1] if B else 0
        if not B:
            B = [np.zeros((n, 0)) for _ in A]
        if self.period is not None:
            p = float(self.period)
            if not np.isfinite(p) or p <= 0:
                raise ArgumentError(f"expected a sampling period > 0 seconds, found {self.period}", argument="period")
            object.__setattr__(self, "period", p)
        object.__setattr__(self, "A", tuple(frozen_array(M) for M in A))
        object.__setattr__(self, "B", tuple(frozen_array(M) for M in B))
        object.__setattr__(self, "outputs", mode_outputs(self.outputs, len(A), n, m))
        sn = tuple(self.state_names) or tuple(f"x{i + 1}" for i in range(n))
        un = tuple(self.input_names) or tuple(f"u{i + 1}" for i in range(m))
        if len(sn) != n:
            raise DimensionError(f"expected {n} state names but found {len(sn)}", argument="state_names")
        if len(un) != m:
            raise DimensionError(f"expected {m} input names but found {len(un)}", argument="input_names")
        object.__setattr__(self, "state_names", sn)
        object.__setattr__(self, "input_names", un)

    @property
    def modes(self) -> int:
        """Number of modes ``N``."""
        return len(self.A)

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A[0].shape[0]

    @property
    def m(self) -> int:
        """Number of inputs (0: switched by the rule alone)."""
        return self.B[0].shape[1]

    @property
    def is_discrete(self) -> bool:
        """True for a discrete-time model."""
        return self.period is not None

    def mode(self, i: int) -> LinearModel:
        """Mode ``i`` as a :class:`LinearModel` (a plant with inputs only)."""
        if self.m == 0:
            raise ArgumentError("a plant switched by the rule alone has no input: its modes are not "
                                "LinearModels", argument="mode")
        return LinearModel(self.A[i], self.B[i], self.period, self.state_names, self.input_names)

    def is_stable_eigenvalue(self, lam: complex, margin: float = tolerances.STABILITY_MARGIN) -> bool:
        """Whether ``lam`` lies strictly inside this time base's stability region."""
        if self.is_discrete:
            return abs(lam) < 1.0 - margin
        return lam.real < -margin

    def __repr__(self) -> str:
        base = "continuous" if self.period is None else f"period={self.period:g}"
        return f"SwitchedModel(N={self.modes}, n={self.n}, m={self.m}, {base})"


def mode_outputs(outputs: Any, N: int, n: int, m: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """``outputs`` as ``N`` validated, read-only pairs ``(E_i, F_i)``, or ``()`` for none."""
    outs = tuple(outputs or ())
    if outs and len(outs) != N:
        raise DimensionError(f"expected an output for each of the {N} modes (or none) but found {len(outs)}",
                             argument="outputs")
    pairs = []
    for i, pair in enumerate(outs):
        try:
            E, F = pair
        except (TypeError, ValueError):
            raise ArgumentError("expected a pair (E, F)", argument=f"outputs[{i}]") from None
        E = as_matrix(E, f"outputs[{i}].E", shape=(None, n))
        F = as_matrix(F, f"outputs[{i}].F", shape=(E.shape[0], m))
        pairs.append((frozen_array(E), frozen_array(F)))
    return tuple(pairs)


def as_model(value: Any, argument: str = "model", *, switched: bool = False) -> LinearModel | SwitchedModel:
    """The plant ``value`` as synth's state-space type: where the library takes a linear plant.

    A :class:`LinearModel` (and, with ``switched=True``, a :class:`SwitchedModel`) is returned
    as it is; a :class:`control.StateSpace` (python-control) becomes a :class:`LinearModel` by
    :meth:`LinearModel.from_control` (a discrete one: a discrete-time model of its ``dt``).
    python-control is not imported here: a value can only be one of its systems if the caller
    imported it.

    Raises
    ------
    ArgumentError
        Naming ``argument``: another type (a transfer function: convert it with ``control.ss``
        first), or a StateSpace with ``dt=True``.
    """
    kinds = (LinearModel, SwitchedModel) if switched else (LinearModel,)
    if isinstance(value, kinds):
        return value
    control = sys.modules.get("control")
    if control is not None and isinstance(value, control.StateSpace):
        return LinearModel.from_control(value, argument=argument)
    if control is not None and isinstance(value, getattr(control, "LTI", ())):
        raise ArgumentError(f"expected a state-space model but found a {type(value).__name__}; convert it with "
                            "control.ss(sys) first", argument=argument)
    expected = "a LinearModel" + (", a SwitchedModel" if switched else "") + " or a control.StateSpace"
    raise ArgumentError(f"expected {expected} but found {type(value).__name__}", argument=argument)


def discounted(model: LinearModel | SwitchedModel, discount: float) -> LinearModel | SwitchedModel:
    """``(sqrt(beta) A, sqrt(beta) B)``: the model whose undiscounted cost is ``model``'s discounted one
    (``beta^k |z_k|^2`` along ``x_{k+1} = A x_k + B u_k`` is ``|z~_k|^2`` along the scaled model, with
    ``x~_k = beta^(k/2) x_k``).  A :class:`SwitchedModel` has every mode scaled: a rule
    that picks the mode from ``x`` by a homogeneous criterion (``argmin_i x'P_i x``) picks the same
    modes along both."""
    if discount == 1.0:
        return model
    r = float(np.sqrt(discount))
    if isinstance(model, SwitchedModel):
        return SwitchedModel(tuple(r * A for A in model.A), tuple(r * B for B in model.B), model.period,
                             state_names=model.state_names, input_names=model.input_names, outputs=model.outputs)
    return LinearModel(r * model.A, r * model.B, model.period, state_names=model.state_names,
                       input_names=model.input_names)
