"""The certificate of a network's coordinator (``lm-h2`` on ``[plant] model = "network"``, seed 002
section 4): the Lyapunov-Metzler certificate of the augmented modes (one per member, discrete
time, Theorem 3) and the record of the lift that made its Riccati ``P_i`` positive definite.

In mode ``i`` the held input of member ``i`` is overwritten, so the tight (Riccati) ``P_i`` is
singular along it; the design lifts it (``synth.synthesis.schedules.lift_certificate``) and the
certificate is that of the lifted ``P_i``.  :class:`NetworkCertificate` holds the
:class:`~synth.certificates.lyapunov_metzler.LyapunovMetzlerCertificate` of the augmented modes
and the :class:`Lift`; it writes the network artifact's ``certificates`` entry and re-checks
itself against the network's modes (:meth:`NetworkCertificate.recheck`).

Numpy and scipy only: synthesis builds the certificate and ``synth verify`` re-checks it without
importing :mod:`synth.synthesis`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from synth import tolerances
from synth.certificates.lyapunov_metzler import LyapunovMetzlerCertificate, lmi_rows
from synth.certificates.rows import Check
from synth.errors import ArgumentError
from synth.problems.lmi_check import LMICheck, check_lm_h2_lmi

#: The lifts the design may record (``synth.synthesis.schedules.lift_certificate``).
LIFT_METHODS = ("projector", "lyapunov")


def cycle_rate(monodromy_radius: float | None, steps: int) -> float:
    """The energy decay rate per step of a periodic closed loop, ``1 - rho^(2 / L)`` with ``rho`` its
    monodromy radius over the ``L = steps`` steps of a cycle, clipped to ``[LM_RATE_FLOOR, 1]`` as
    :func:`synth.problems.lmi_check.margin_rate` clips the single-mode rate (``1`` without a
    stabilizing cycle, ``monodromy_radius=None``).

    The margin of a network's inequalities is relative to its best round robin's rate: no mode
    stabilizes alone (a member never served keeps its held input).
    """
    if monodromy_radius is None:
        return 1.0
    r = 1.0 - float(monodromy_radius) ** (2.0 / steps)
    return float(min(1.0, max(r, tolerances.LM_RATE_FLOOR)))


def _finite(value, argument: str, *, optional: bool) -> float | None:
    """A number of the lift record (``None`` or not finite: ``None`` where ``optional``)."""
    if value is None and optional:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ArgumentError(f"expected a number but found {value!r:.80}", argument=argument)
    v = float(value)
    if not math.isfinite(v):
        if optional:
            return None
        raise ArgumentError(f"expected a finite number but found {v}", argument=argument)
    return v


@dataclass(frozen=True)
class Lift:
    """How the singular Riccati ``P_i`` became the positive definite ones the certificate holds
    (``synth.synthesis.schedules.lift_certificate``): ``P_i + eps Pi_i`` on the overwritten held
    inputs (``"projector"``) or ``P_i + eps Z_i`` with ``Z`` a coupled Lyapunov solution
    (``"lyapunov"``).

    Attributes
    ----------
    method : {"projector", "lyapunov"}
    eps : float
        The lift.
    margin_before : float
        The smallest ``lambda_min(M_i, P_i)`` on the complement of the kernels, before the lift.
    bound_increase : float or None
        ``min_i xi0' P_i(eps) xi0 - min_i xi0' P_i xi0`` (``0`` for the projector lift: nothing is
        held at the start).
    unlifted_guaranteed : float or None
        ``min_i xi0' P_i xi0`` before the lift (the coupled Riccati infimum).
    """

    method: str
    eps: float
    margin_before: float
    bound_increase: float | None = None
    unlifted_guaranteed: float | None = None

    def __post_init__(self) -> None:
        if self.method not in LIFT_METHODS:
            raise ArgumentError(f"expected one of {LIFT_METHODS} but found {self.method!r:.80}", argument="method")
        object.__setattr__(self, "eps", _finite(self.eps, "eps", optional=False))
        object.__setattr__(self, "margin_before", _finite(self.margin_before, "margin_before", optional=False))
        for name in ("bound_increase", "unlifted_guaranteed"):
            object.__setattr__(self, name, _finite(getattr(self, name), name, optional=True))

    def to_json(self) -> dict[str, Any]:
        """``certificates.lift`` (a figure that is not finite is ``None``)."""
        return {"method": self.method, "eps": self.eps, "margin_before": self.margin_before,
                "bound_increase": self.bound_increase, "unlifted_guaranteed": self.unlifted_guaranteed}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any]) -> Lift:
        """Read ``certificates.lift`` back; :class:`~synth.errors.ArgumentError` naming the field
        (``method``, ``eps``, ...) on bad content."""
        if not isinstance(entry, Mapping):
            raise ArgumentError(f"expected a mapping but found {type(entry).__name__}", argument="entry")
        for key in ("method", "eps", "margin_before"):
            if key not in entry:
                raise ArgumentError("missing field", argument=key)
        return cls(method=entry["method"], eps=entry["eps"], margin_before=entry["margin_before"],
                   bound_increase=entry.get("bound_increase"), unlifted_guaranteed=entry.get("unlifted_guaranteed"))


@dataclass(frozen=True, eq=False)
class NetworkCertificate:
    """What a network's coordinator certifies (seed 002 Theorem 3 on the augmented modes): the lifted
    ``P_i > 0``, the gains ``K_i`` and ``Pi`` satisfy the discrete Lyapunov-Metzler inequalities with
    the margin ``delta`` (relative to the best round robin's rate, :func:`cycle_rate`), so that
    ``min_i xi0' P_i xi0`` bounds the coordinator's cost.

    A composition, not an optional part of
    :class:`~synth.certificates.lyapunov_metzler.LyapunovMetzlerCertificate`: the inequalities are
    that certificate's (on the network's modes, with no ``S_i``, ``Y_i`` and no stored closed loops:
    each mode's loop is ``network.modes``), the lift belongs to the network (its overwritten held
    inputs), and the entry's layout is the network's.

    Attributes
    ----------
    switching : LyapunovMetzlerCertificate
        ``K_i``, lifted ``P_i``, ``Pi`` (the controller's), the margin and its rate, the
        a-posteriori figures at design time, the objective mode and value, the evaluator, the
        cross-check record; ``discrete`` is true.
    lift : Lift or None
        ``None`` when the SDP produced ``P_i > 0`` (nothing lifted).
    """

    #: The JSON Schema of the ``certificates`` entry :meth:`to_json` writes: the Lyapunov-Metzler
    #: certificate's keys it holds and ``lift`` (joined to the artifact schema through the network
    #: method, :attr:`synth.methods.Method.schema_properties`).
    JSON_SCHEMA: ClassVar[dict[str, Any]] = {
        "title": "the certificates entry of a network's coordinator: the Lyapunov-Metzler figures of the augmented "
                 "modes and the lift",
        "type": "object",
        "properties": {
            **{key: LyapunovMetzlerCertificate.JSON_SCHEMA["properties"][key]
               for key in ("lmi_min_eig", "lmi_margin", "lyapunov_min_eig", "passed", "objective_mode",
                           "objective_value", "margin", "margin_rate", "evaluator", "cross_check")},
            "lift": {
                "description": "a network: how the singular Riccati P_i (zero along the input mode i overwrites) were "
                               "made positive definite (synth.synthesis.schedules.lift_certificate), and what it cost",
                "type": ["object", "null"],
                "required": ["method", "eps"],
                "properties": {
                    "method": {"description": "projector or lyapunov", "enum": ["projector", "lyapunov"]},
                    "eps": {"description": "the lift's step", "type": "number", "minimum": 0},
                    "margin_before": {"description": "the margin before the lift", "type": "number"},
                    "bound_increase": {"description": "what the lift added to the guarantee",
                                       "type": ["number", "null"]},
                    "unlifted_guaranteed": {"description": "the coupled Riccati infimum",
                                            "type": ["number", "null"]},
                },
            },
        },
    }

    switching: LyapunovMetzlerCertificate
    lift: Lift | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.switching, LyapunovMetzlerCertificate):
            raise ArgumentError(f"expected a LyapunovMetzlerCertificate but found {type(self.switching).__name__}",
                                argument="switching")
        if not self.switching.discrete:
            raise ArgumentError("expected the certificate of discrete-time modes (a network is sampled)",
                                argument="switching")
        if self.lift is not None and not isinstance(self.lift, Lift):
            raise ArgumentError(f"expected a Lift but found {type(self.lift).__name__}", argument="lift")

    @property
    def gains(self) -> tuple[np.ndarray, ...]:
        return self.switching.gains

    @property
    def lyapunov(self) -> tuple[np.ndarray, ...]:
        return self.switching.lyapunov

    @property
    def metzler(self) -> np.ndarray:
        return self.switching.metzler

    @property
    def modes(self) -> int:
        return self.switching.modes

    def to_json(self) -> dict[str, Any]:
        """The network artifact's ``certificates`` entry (``gains``, ``lyapunov`` and ``metzler`` are the
        controller's entry; ``cross_check`` is the record, or ``None`` when not run)."""
        s = self.switching
        return {"lmi_min_eig": list(s.lmi_min_eig), "lmi_margin": list(s.lmi_margin),
                "lyapunov_min_eig": list(s.lyapunov_min_eig), "passed": s.passed,
                "objective_mode": s.objective_mode, "objective_value": s.objective_value, "margin": s.margin,
                "margin_rate": s.margin_rate, "evaluator": s.evaluator,
                "cross_check": None if s.cross_check is None else dict(s.cross_check),
                "lift": None if self.lift is None else self.lift.to_json()}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any], *, gains, lyapunov, metzler) -> NetworkCertificate:
        """Read a network's ``certificates`` entry back, with what it does not hold (the coordinator's
        ``gains``, ``lyapunov`` and ``controller.metzler``).

        Raises
        ------
        ArgumentError
            Naming the field (``lmi_margin``, ``lift.method``, ``lift.eps``, ...) on bad content.
        """
        if not isinstance(entry, Mapping):
            raise ArgumentError(f"expected a mapping but found {type(entry).__name__}", argument="entry")
        for key in ("S", "Y"):
            if entry.get(key):
                raise ArgumentError("a network's certificate holds no S_i, Y_i", argument=key)
        switching = LyapunovMetzlerCertificate.from_json({k: v for k, v in entry.items() if k != "lift"},
                                                         gains=gains, lyapunov=lyapunov, metzler=metzler,
                                                         discrete=True)
        lift = entry.get("lift")
        try:
            lift = None if lift is None else Lift.from_json(lift)
        except ArgumentError as exc:
            raise ArgumentError(exc.detail, argument="lift" if exc.argument == "entry" else f"lift.{exc.argument}") \
                from None
        return cls(switching, lift)

    def __eq__(self, other) -> bool:
        if not isinstance(other, NetworkCertificate):
            return NotImplemented
        return self.switching == other.switching and self.lift == other.lift

    __hash__ = None  # type: ignore[assignment]

    def check(self, A: Sequence[np.ndarray], B: Sequence[np.ndarray],
              factors: Sequence[tuple[np.ndarray, np.ndarray]], *, margin: float,
              x0: np.ndarray | None = None) -> LMICheck:
        """The a-posteriori check (:func:`synth.problems.lmi_check.check_lm_h2_lmi`, Theorem 3) of the
        inequalities on the network's modes ``(A_i, B_i)`` with the cost factors ``(E_i, F_i)`` and the
        margin ``delta``."""
        return check_lm_h2_lmi(np.stack(A), np.stack(B), list(factors), self.gains, self.lyapunov, self.metzler,
                               discrete=True, x0=x0, margin=margin)

    def recheck(self, A: Sequence[np.ndarray], B: Sequence[np.ndarray],
                factors: Sequence[tuple[np.ndarray, np.ndarray]], *, margin_rate: float) -> list[Check]:
        """The certificate against the network's modes ``(A_i, B_i)`` and cost factors ``(E_i, F_i)``:
        one row per ``P_i > 0`` (saying how ``P_i`` was lifted), one per mode's inequality with the
        margin ``delta = LM_MARGIN * margin_rate`` (``margin_rate`` re-derived by the caller from the
        best round robin, :func:`cycle_rate`), one for the Metzler class
        (:func:`~synth.certificates.lyapunov_metzler.lmi_rows`)."""
        rows = []
        for c in lmi_rows(self.check(A, B, factors, margin=tolerances.LM_MARGIN * margin_rate)):
            if c.name.startswith("Lyapunov-Metzler inequality"):
                c = dataclasses.replace(c, detail=c.detail + f"; margin relative to the round robin's rate "
                                        f"{margin_rate:.4g} per step (no mode stabilizes alone)")
            elif c.name.startswith("P_") and self.lift is not None:
                c = dataclasses.replace(c, detail=c.detail + f"; P_i lifted along the overwritten input "
                                        f"({self.lift.method}, eps {self.lift.eps:.3g})")
            rows.append(c)
        return rows


__all__ = ["LIFT_METHODS", "Lift", "NetworkCertificate", "cycle_rate"]
