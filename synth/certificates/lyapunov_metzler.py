"""The Lyapunov-Metzler certificate of a switched H2 design (``lm-h2``, seed 002 section 3), and
what it is checked with: each mode's plant and closed loop alone, the margin of the strict
inequalities, the cyclic Metzler matrix of an order, the rows of the a-posteriori check.

Numpy and scipy only: synthesis builds the certificate and ``synth verify`` re-checks it
(:meth:`LyapunovMetzlerCertificate.recheck`), without importing :mod:`synth.synthesis`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from synth import tolerances
from synth.certificates.riccati import number_list, stable_alone
from synth.certificates.rows import Check
from synth.errors import ArgumentError, DimensionError
from synth.linear import LinearModel, SwitchedModel, as_matrix
from synth.problems.lmi_check import LMICheck, check_lm_h2_lmi, closed_loop_rate, margin_rate


def plant_matrices(model: LinearModel | SwitchedModel) -> tuple:
    """``(A, B)`` as :func:`synth.problems.lyapunov_metzler.lm_data` takes them: one common pair for a
    :class:`~synth.linear.LinearModel`, the lists ``[A_i]``, ``[B_i]`` for a switched model."""
    if isinstance(model, SwitchedModel):
        return list(model.A), list(model.B)
    return model.A, model.B


def mode_closed_loops(model: LinearModel | SwitchedModel, gains: Sequence[np.ndarray]) -> tuple[float, ...]:
    """Per mode, the closed loop of gain ``K_i`` alone on mode ``i``'s plant: the spectral radius
    ``max |eig(A_i - B_i K_i)|`` on a discrete-time model, the spectral abscissa
    ``max Re eig(A_i - B_i K_i)`` on a continuous-time one (``inf`` where not computable).

    A switched loop may be stable with every mode unstable alone (the switching rule stabilizes
    it); :func:`synth.certificates.riccati.stable_alone` says which are.
    """
    A, B = plant_matrices(model)
    N = len(gains)
    As = A if isinstance(A, list) else [A] * N
    Bs = B if isinstance(B, list) else [B] * N
    out = []
    for Ai, Bi, K in zip(As, Bs, gains):
        with np.errstate(all="ignore"):
            M = np.asarray(Ai, float) - np.asarray(Bi, float) @ np.asarray(K, float)
            try:
                ev = np.linalg.eigvals(M) if np.all(np.isfinite(M)) else None
            except np.linalg.LinAlgError:
                ev = None
        if ev is None:
            out.append(float("inf"))
        else:
            out.append(float(np.abs(ev).max()) if model.is_discrete else float(ev.real.max()))
    return tuple(out)


def design_margin_rate(model: LinearModel | SwitchedModel, singles: Sequence) -> float:
    """The closed-loop rate of the margin (:func:`synth.problems.lmi_check.margin_rate`) on the design
    model, from the single-mode solutions ``singles`` (``(P, K)`` or ``None`` per mode).

    A switched plant: each single-mode gain on its own mode's plant
    (:func:`synth.problems.lmi_check.closed_loop_rate` per mode), the slowest of them, clipped
    to ``[LM_RATE_FLOOR, 1] * scale`` with ``scale = 1`` (discrete) or ``max(1, max_i ||A_i||_2)``
    (continuous), as :func:`~synth.problems.lmi_check.margin_rate` does for one plant.  When no
    mode is stable alone (a plant stabilized by the switching rule alone), ``scale``.
    """
    gains = [None if s is None else s[1] for s in singles]
    discrete = model.is_discrete
    if isinstance(model, LinearModel):
        return margin_rate(model.A, model.B, gains, discrete=discrete)
    with np.errstate(all="ignore"):
        norms = [float(np.linalg.norm(A, 2)) if np.all(np.isfinite(A)) else float("inf") for A in model.A]
    scale = 1.0 if discrete else max(1.0, *norms)
    rates = [closed_loop_rate(A, B, [K], discrete=discrete) for A, B, K in zip(model.A, model.B, gains)
             if K is not None]
    rates = [r for r in rates if r is not None]
    if not rates:
        return scale
    return float(min(scale, max(min(rates), tolerances.LM_RATE_FLOOR * scale)))


def cyclic_metzler(order, members: int) -> np.ndarray | None:
    """The cyclic permutation ``Pi`` of a cyclic order: ``pi_gh = 1`` for ``g`` the member served after ``h``
    (``None`` for no order).  At this ``Pi`` the coupled Riccati equations of the design are the periodic
    Riccati equations of the order (module docstring)."""
    if order is None:
        return None
    o = [int(i) for i in order]
    if sorted(o) != list(range(members)):
        raise ArgumentError(f"expected an order of the {members} members but found {o}", argument="order")
    Pi = np.zeros((members, members))
    for ph, h in enumerate(o):
        Pi[o[(ph + 1) % members], h] = 1.0
    return Pi


def lmi_rows(check: LMICheck) -> list[Check]:
    """One row per ``P_i > 0``, one per mode's inequality (its margin), one for the Metzler class."""
    rows: list[Check] = []
    scaled = check.lyapunov_scaled_min_eig or (None,) * len(check.lyapunov_positive)
    for i, (lo, hi, ok, sc) in enumerate(zip(check.lyapunov_min_eig, check.lyapunov_max_eig, check.lyapunov_positive,
                                             scaled)):
        value = lo if sc is None else sc
        rows.append(Check(f"P_{i + 1} > 0", value,
                          f"> {tolerances.PSD_RANK:g} * lambda_max (Jacobi-scaled, diag = 1)", ok,
                          f"eigenvalues of P_{i + 1} in [{lo:.6g}, {hi:.6g}]"))
    what = "P-form, Theorem 3" if check.discrete else "P-form, eq. (56)"
    for i, (rel, need, ev, ok) in enumerate(zip(check.lmi_margin, check.lmi_required, check.lmi_min_eig,
                                                 check.lmi_passed)):
        rows.append(Check(f"Lyapunov-Metzler inequality, mode {i + 1}", rel,
                          f">= {need:.3g} (lambda_min(M_{i + 1}, P_{i + 1}))", ok,
                          f"{what}; lambda_min(M_{i + 1}) = {ev:.4g}"))
    rows.append(Check("Metzler matrix class", check.metzler_violation, f"<= {tolerances.METZLER_STRUCTURE:g}",
                      check.metzler_passed,
                      "entries >= 0, columns sum to 1" if check.discrete else "off-diagonal >= 0, columns sum to 0"))
    return rows


def closed_loop_key(discrete: bool) -> str:
    """The certificate of each mode's closed loop alone: ``closed_loop_spectral_radius`` (max |z| of
    ``Ad_i - Bd_i K_i``) on a discrete-time design model, ``closed_loop_spectral_abscissa`` (max Re s of
    ``A_i - B_i K_i``) on a continuous-time one."""
    return "closed_loop_spectral_radius" if discrete else "closed_loop_spectral_abscissa"


def _matrices(value, argument: str, columns: int) -> tuple[np.ndarray, ...]:
    """Matrices of an entry; an empty one (``[]``, JSON's form of a ``(0, n)`` matrix: ``Y_i`` without
    input) has ``columns`` columns."""
    if not isinstance(value, (list, tuple)):
        raise ArgumentError(f"expected a list of matrices but found {value!r:.80}", argument=argument)
    return tuple(np.zeros((0, columns)) if isinstance(M, (list, tuple)) and len(M) == 0
                 else as_matrix(M, f"{argument}[{i}]") for i, M in enumerate(value))


@dataclass(frozen=True, eq=False)
class LyapunovMetzlerCertificate:
    """What a Lyapunov-Metzler switched H2 design certifies (seed 002 eq. (56), Theorem 3): the
    ``P_i > 0``, the gains ``K_i`` and the Metzler matrix ``Pi`` satisfy the strict inequalities with
    the margin ``delta``, so that ``min_i x0' P_i x0`` bounds the cost of the argmin rule; and, per
    mode, the closed loop of ``K_i`` alone on mode ``i``'s plant.

    Attributes
    ----------
    gains, lyapunov : tuple of ndarray
        ``K_i`` (``(m, n)``) and ``P_i`` (``(n, n)``): the artifact's ``controller.gains`` and
        ``controller.lyapunov``.
    metzler : ndarray, (N, N)
        ``Pi`` (``controller.metzler``).
    discrete : bool
        Theorem 3 (a discrete-time design model) or eq. (56) (continuous time).
    margin, margin_rate : float or None
        The margin ``delta`` of the strict inequalities at design time, and the closed-loop rate it
        is relative to.
    lmi_min_eig, lmi_margin, lyapunov_min_eig : tuple of (float or None)
        The a-posteriori check at design time (:class:`synth.problems.lmi_check.LMICheck`).
    passed : bool or None
        That check's verdict.
    closed_loop : tuple of (float or None) or None
        Per mode, the spectral radius (discrete) or abscissa (continuous) of ``A_i - B_i K_i``
        (``None``: not stored, an artifact written before it).
    stable_alone : tuple of bool or None
        Per mode, ``closed_loop`` inside the stability region.
    objective_mode, objective_value, S, Y, evaluator, cross_check
        The solution the design came from: the mode whose problem attained the cost and its value,
        ``S_i``, ``Y_i``, what produced ``P_i, K_i`` (``"riccati"``, ``"sdp"``), the SDP cross-check
        record (``None``: not run).
    """

    #: The JSON Schema of the ``certificates`` entry :meth:`to_json` writes (its keys join the artifact
    #: schema's ``certificates`` through the methods that write it, :attr:`synth.methods.Method.schema_properties`).
    JSON_SCHEMA: ClassVar[dict[str, Any]] = {
        "title": "the certificates entry of a Lyapunov-Metzler design (lm-h2): the a-posteriori figures, each "
                 "mode's closed loop alone and the solution it came from",
        "type": "object",
        "properties": {
            "lmi_min_eig": {
                "description": "lambda_min(M_i) of each mode's inequality in P-form (no scale)",
                "$ref": "#/$defs/vector",
            },
            "lmi_margin": {
                "description": "lambda_min(M_i, P_i): the margin of each mode's inequality (the pass rule)",
                "$ref": "#/$defs/vector",
            },
            "lyapunov_min_eig": {"description": "lambda_min(P_i) of each mode", "$ref": "#/$defs/vector"},
            "passed": {
                "description": "the a-posteriori check at solve time: P_i > 0, the inequalities with their margin, "
                               "the Metzler class",
                "type": "boolean",
            },
            "objective_mode": {
                "description": "index (from 0) of the mode whose x0' P_k x0 is the guarantee",
                "type": "integer",
                "minimum": 0,
            },
            "objective_value": {"description": "that mode's x0' P_k x0", "type": "number"},
            "S": {"description": "the LMI variables S_i (P_i = S_i^-1)", "$ref": "#/$defs/matrices"},
            "Y": {"description": "the LMI variables Y_i (K_i = -Y_i S_i^-1)", "$ref": "#/$defs/gains"},
            "closed_loop_spectral_radius": {
                "title": "lm-h2 on a discrete-time design model: max |eig(Ad_i - Bd_i K_i)| of each mode alone",
                "$ref": "#/$defs/vector",
            },
            "closed_loop_spectral_abscissa": {
                "title": "lm-h2 in continuous time: max Re eig(A_i - B_i K_i) of each mode alone",
                "$ref": "#/$defs/vector",
            },
            "stable_alone": {
                "title": "lm-h2: whether each mode's gain alone stabilizes its plant",
                "type": "array",
                "items": {"type": "boolean"},
            },
            "margin": {"description": "the margin delta of the strict inequalities"},
            "margin_rate": {"description": "the closed-loop rate (per step or per second) the margin is relative to"},
            "evaluator": {"description": "riccati or sdp: what produced P_i, K_i"},
            "cross_check": {
                "description": "the SDP of the objective mode at the chosen point, or why it was not run",
                "properties": {
                    "status": {"description": "the SDP's status, or \"not run\""},
                    "cost": {"description": "the SDP's cost (null: not run)"},
                    "relative_difference": {"description": "its relative difference to the Riccati value"},
                    "solves": {"description": "SDP solves"},
                    "reason": {"description": "why it was not run"},
                },
            },
        },
    }

    gains: tuple[np.ndarray, ...]
    lyapunov: tuple[np.ndarray, ...]
    metzler: np.ndarray
    discrete: bool
    margin: float | None = None
    margin_rate: float | None = None
    lmi_min_eig: tuple[float | None, ...] = ()
    lmi_margin: tuple[float | None, ...] = ()
    lyapunov_min_eig: tuple[float | None, ...] = ()
    passed: bool | None = None
    closed_loop: tuple[float | None, ...] | None = None
    stable_alone: tuple[bool, ...] | None = None
    objective_mode: int | None = None
    objective_value: float | None = None
    S: tuple[np.ndarray, ...] = ()
    Y: tuple[np.ndarray, ...] = ()
    evaluator: str | None = None
    cross_check: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        gains = tuple(as_matrix(K, f"gains[{i}]") for i, K in enumerate(self.gains))
        lyap = tuple(as_matrix(P, f"lyapunov[{i}]") for i, P in enumerate(self.lyapunov))
        N = len(lyap)
        if len(gains) != N or N == 0:
            raise DimensionError(f"expected as many gains as Lyapunov matrices (at least one) but found "
                                 f"{len(gains)} and {N}", argument="gains")
        Pi = as_matrix(self.metzler, "metzler", shape=(N, N))
        for name, value in (("margin", self.margin), ("margin_rate", self.margin_rate),
                            ("objective_value", self.objective_value)):
            object.__setattr__(self, name, number_list([value], name, holes=True)[0])
        for name in ("lmi_min_eig", "lmi_margin", "lyapunov_min_eig"):
            object.__setattr__(self, name, number_list(getattr(self, name), name, holes=True))
        if self.closed_loop is not None:
            object.__setattr__(self, "closed_loop", number_list(self.closed_loop, "closed_loop", holes=True))
        if self.stable_alone is not None:
            object.__setattr__(self, "stable_alone", number_list(self.stable_alone, "stable_alone", kind=bool))
        if self.passed is not None and not isinstance(self.passed, (bool, np.bool_)):
            raise ArgumentError(f"expected a boolean but found {self.passed!r:.80}", argument="passed")
        k = self.objective_mode
        if k is not None and (isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k < N):
            raise ArgumentError(f"expected a mode index in 0..{N - 1} but found {k!r:.80}", argument="objective_mode")
        if self.evaluator is not None and not isinstance(self.evaluator, str):
            raise ArgumentError(f"expected a string but found {self.evaluator!r:.80}", argument="evaluator")
        if self.cross_check is not None and not isinstance(self.cross_check, Mapping):
            raise ArgumentError(f"expected a mapping but found {self.cross_check!r:.80}", argument="cross_check")
        object.__setattr__(self, "gains", gains)
        object.__setattr__(self, "lyapunov", lyap)
        object.__setattr__(self, "metzler", Pi)
        object.__setattr__(self, "discrete", bool(self.discrete))
        object.__setattr__(self, "passed", None if self.passed is None else bool(self.passed))
        object.__setattr__(self, "objective_mode", None if k is None else int(k))
        n = lyap[0].shape[0]
        object.__setattr__(self, "S", _matrices(self.S, "S", n))
        object.__setattr__(self, "Y", _matrices(self.Y, "Y", n))

    @property
    def modes(self) -> int:
        return len(self.lyapunov)

    def to_json(self) -> dict[str, Any]:
        """The artifact's ``certificates`` entry (``gains``, ``lyapunov`` and ``metzler`` are the
        controller's entry).  ``cross_check`` is the record, or ``None`` when not run."""
        out: dict[str, Any] = {
            "lmi_min_eig": list(self.lmi_min_eig), "lmi_margin": list(self.lmi_margin),
            "lyapunov_min_eig": list(self.lyapunov_min_eig), "passed": self.passed,
            "objective_mode": self.objective_mode, "objective_value": self.objective_value,
            "S": [np.asarray(S, float).tolist() for S in self.S], "Y": [np.asarray(Y, float).tolist() for Y in self.Y],
            "margin": self.margin, "margin_rate": self.margin_rate, "evaluator": self.evaluator,
            "cross_check": None if self.cross_check is None else dict(self.cross_check),
        }
        if self.closed_loop is not None:
            # each mode's gain alone on its own plant: a switched loop may be stable with none stable alone
            out[closed_loop_key(self.discrete)] = list(self.closed_loop)
        if self.stable_alone is not None:
            out["stable_alone"] = list(self.stable_alone)
        return out

    @classmethod
    def from_json(cls, entry: Mapping[str, Any], *, gains, lyapunov, metzler,
                  discrete: bool) -> LyapunovMetzlerCertificate:
        """Read a ``certificates`` entry back, with what it does not hold (the controller's ``gains``,
        ``lyapunov``, ``metzler`` and the time base).  Absent figures are empty or ``None`` (an
        artifact written before them); the closed loops are read under the time base's key.

        Raises
        ------
        ArgumentError
            Naming the field (``lmi_margin``, ``stable_alone``, ``S[1]``, ...) on bad content.
        """
        if not isinstance(entry, Mapping):
            raise ArgumentError(f"expected a mapping but found {type(entry).__name__}", argument="entry")
        key = closed_loop_key(discrete)
        loops = entry.get(key)
        try:
            return cls(gains=tuple(gains), lyapunov=tuple(lyapunov), metzler=metzler, discrete=discrete,
                       margin=entry.get("margin"), margin_rate=entry.get("margin_rate"),
                       lmi_min_eig=entry.get("lmi_min_eig") or (), lmi_margin=entry.get("lmi_margin") or (),
                       lyapunov_min_eig=entry.get("lyapunov_min_eig") or (), passed=entry.get("passed"),
                       closed_loop=loops, stable_alone=entry.get("stable_alone"),
                       objective_mode=entry.get("objective_mode"), objective_value=entry.get("objective_value"),
                       S=entry.get("S") or (), Y=entry.get("Y") or (), evaluator=entry.get("evaluator"),
                       cross_check=entry.get("cross_check"))
        except ArgumentError as exc:
            if exc.argument == "closed_loop":
                raise ArgumentError(exc.detail, argument=key) from None
            raise

    def __eq__(self, other) -> bool:
        if not isinstance(other, LyapunovMetzlerCertificate):
            return NotImplemented
        same = all(len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b)) for a, b in
                   ((self.gains, other.gains), (self.lyapunov, other.lyapunov), (self.S, other.S), (self.Y, other.Y)))
        return same and np.array_equal(self.metzler, other.metzler) and all(
            getattr(self, f) == getattr(other, f) for f in
            ("discrete", "margin", "margin_rate", "lmi_min_eig", "lmi_margin", "lyapunov_min_eig", "passed",
             "closed_loop", "stable_alone", "objective_mode", "objective_value", "evaluator"))  \
            and (None if self.cross_check is None else dict(self.cross_check)) == \
            (None if other.cross_check is None else dict(other.cross_check))

    __hash__ = None  # type: ignore[assignment]

    def check(self, model: LinearModel | SwitchedModel, factors: Sequence[tuple[np.ndarray, np.ndarray]], *,
              margin: float, x0: np.ndarray | None = None) -> LMICheck:
        """The a-posteriori check (:func:`synth.problems.lmi_check.check_lm_h2_lmi`) of the
        inequalities on ``model`` (the design model: ``(Ad_i, Bd_i)`` when sampled) with the cost
        factors ``(E_i, F_i)`` and the margin ``delta``."""
        if len(factors) != self.modes:
            raise DimensionError(f"expected {self.modes} cost factors but found {len(factors)}", argument="factors")
        if model.is_discrete != self.discrete:
            raise ArgumentError(f"expected a {'discrete' if self.discrete else 'continuous'}-time model",
                                argument="model")
        A, B = plant_matrices(model)
        return check_lm_h2_lmi(A, B, factors, self.gains, self.lyapunov, self.metzler, discrete=self.discrete,
                               x0=x0, margin=margin)

    def recheck(self, model: LinearModel | SwitchedModel, factors: Sequence[tuple[np.ndarray, np.ndarray]], *,
                margin: float, loop_model: LinearModel | SwitchedModel | None = None) -> list[Check]:
        """The certificate against ``model`` and the cost ``factors``: one row per ``P_i > 0``, one per
        mode's inequality with the margin ``delta`` (``margin``, re-derived by the caller from the
        single-mode designs), one for the Metzler class (:func:`lmi_rows`); then the stored closed loop
        of each mode alone against ``loop_model`` (:meth:`closed_loop_rows`; default ``model``: a
        discounted design checks its inequalities on the scaled modes and its loops on the plant's own).
        """
        rows = lmi_rows(self.check(model, factors, margin=margin))
        return rows + self.closed_loop_rows(model if loop_model is None else loop_model)

    def closed_loop_rows(self, model: LinearModel | SwitchedModel) -> list[Check]:
        """Each mode's gain alone on its own plant of ``model``: the stored spectral radius (discrete) or
        abscissa (continuous) and ``stable_alone`` against the eigenvalues of ``A_i - B_i K_i`` again.
        A certificate written before these figures has no row."""
        stored = self.closed_loop
        if stored is None:
            return []
        discrete = self.discrete
        what = "spectral radius" if discrete else "spectral abscissa"
        again = mode_closed_loops(model, self.gains)
        alone = self.stable_alone or ()
        eq = "(75)" if discrete else "(54)"
        rows = []
        plant = "Ad_{i} - Bd_{i} K_{i}" if discrete else "A_{i} - B_{i} K_{i}"
        for i, v in enumerate(again):
            ok_alone = stable_alone(v, discrete=discrete)
            s_v = stored[i] if i < len(stored) else None
            s_alone = alone[i] if i < len(alone) else None
            rel = (abs(s_v - v) / max(1.0, abs(v)) if isinstance(s_v, (int, float)) and np.isfinite(v) else np.inf)
            ok = rel <= tolerances.CLOSED_LOOP_EIGENVALUES and s_alone is ok_alone and len(stored) == len(again)
            rows.append(Check(f"mode {i + 1} alone: closed-loop {what} as stored, "
                              f"{'stable' if ok_alone else 'unstable'} [K_{i + 1} of {eq}]",
                              float(v) if np.isfinite(v) else str(v),
                              f"= stored {s_v} (to {tolerances.CLOSED_LOOP_EIGENVALUES:g})", ok,
                              f"{'max |z|' if discrete else 'max Re s'} of the eigenvalues of {plant.format(i=i + 1)}; "
                              f"stored stable_alone = {s_alone}"
                              + ("" if ok_alone else "; the switching rule, not the gain, stabilizes it")))
        return rows
