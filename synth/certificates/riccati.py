"""The Riccati equations of a state-feedback H2 (LQR) design, and its certificate.

Numpy and scipy only: synthesis solves with these functions and :class:`RiccatiCertificate`
re-checks what they produced (``synth verify``), without importing :mod:`synth.synthesis`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import scipy.linalg

from synth import tolerances
from synth.certificates.rows import Check, stored_matches
from synth.errors import ArgumentError, DimensionError, SolverError
from synth.linear import LinearModel, SwitchedModel, as_matrix, discounted
from synth.sampling import QuadraticCost, require_input_weight, scaled_eigvalsh

#: Costs whose largest weight lies outside this range are solved scaled to a unit weight.
RICCATI_SCALE_RANGE = (1e-50, 1e50)


def require_stabilizable(model: LinearModel, *, what: str = "plant") -> None:
    """Raise :class:`~synth.errors.ArgumentError` (argument ``model``) naming the unstable
    uncontrollable eigenvalues."""
    bad = model.uncontrollable_eigenvalues(unstable_only=True)
    if bad:
        region = "|z| >= 1" if model.is_discrete else "Re(s) >= 0"
        lam = ", ".join(format_complex(z) for z in bad)
        raise ArgumentError(
            f"the {what} is not stabilizable: eigenvalue {lam} ({region}) is uncontrollable "
            "(rank [A - lambda I, B] < n)",
            argument="model",
        )


def format_complex(z: complex) -> str:
    """``z`` in six significant digits, ``"1.5"`` or ``"-0.2+3j"``."""
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def riccati_residual(model: LinearModel, cost: QuadraticCost, P: np.ndarray) -> float:
    """Relative residual of the algebraic Riccati equation at ``P``.

    Continuous: ``A'P + PA - (PB + N) R^{-1} (B'P + N') + Q`` (seed 000 eq. (C.4)).
    Discrete: ``A'PA - P - (A'PB + N)(R + B'PB)^{-1}(B'PA + N') + Q``.
    Divided by the sum of the norms of the equation's terms, so that the figure measures the
    cancellation, whatever the scale of the plant or of the weights (a plant with entries of
    ``1e10`` has terms of ``1e10 ||P||`` that cancel to rounding).
    """
    A, B = model.A, model.B
    Q, R, N = cost.Q, cost.R, cost.N
    with np.errstate(all="ignore"):
        if model.is_discrete:
            G = R + B.T @ P @ B
            H = A.T @ P @ B + N
            quad = H @ np.linalg.solve(G, H.T)
            terms = (A.T @ P @ A, P, quad, Q)
            res = terms[0] - P - quad + Q
        else:
            H = P @ B + N
            quad = H @ np.linalg.solve(R, H.T)
            terms = (A.T @ P, P @ A, quad, Q)
            res = terms[0] + terms[1] - quad + Q
        scale = sum(float(np.linalg.norm(t, 2)) for t in terms)
        value = float(np.linalg.norm(res, 2) / max(scale, np.finfo(float).tiny))
    return value if np.isfinite(value) else float("inf")


def lqr_gain(model: LinearModel, cost: QuadraticCost, P: np.ndarray) -> np.ndarray:
    """Optimal gain for the Riccati solution ``P`` (``u = -K x``)."""
    A, B = model.A, model.B
    if model.is_discrete:
        return np.linalg.solve(cost.R + B.T @ P @ B, B.T @ P @ A + cost.N.T)
    return np.linalg.solve(cost.R, B.T @ P + cost.N.T)


def solve_riccati(model: LinearModel, cost: QuadraticCost) -> tuple[np.ndarray, np.ndarray]:
    """Stabilizing Riccati solution and gain, ``(P, K)``.

    Raises
    ------
    ArgumentError
        If the plant is not stabilizable (argument ``model``), ``R`` is not positive
        definite (``cost.R``), or the cost leaves an unstable mode unobservable (no
        stabilizing solution, ``cost.Q``).
    SolverError
        If scipy fails for another reason.
    """
    if cost.n != model.n or cost.m != model.m:
        raise DimensionError(
            f"expected a cost for n={model.n}, m={model.m} but found n={cost.n}, m={cost.m}", argument="cost"
        )
    require_input_weight(cost.R, cost.W, "cost.R")
    require_stabilizable(model)
    # The gain does not change when the whole cost is scaled; solving with the cost scaled to a
    # unit largest weight keeps weights near the floating-point range (or a sampled cost that
    # shrinks with the period) inside it.  P is scaled back.
    scale = float(np.abs(cost.W).max())
    unit = scale if not (RICCATI_SCALE_RANGE[0] <= scale <= RICCATI_SCALE_RANGE[1]) else 1.0
    Q, R, N = cost.Q / unit, cost.R / unit, cost.N / unit
    solver = scipy.linalg.solve_discrete_are if model.is_discrete else scipy.linalg.solve_continuous_are
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            P = solver(model.A, model.B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ArgumentError(
            "no stabilizing Riccati solution: an unstable mode of the plant is not penalized by Q "
            f"(the pair (Q - N R^-1 N', A - B R^-1 N') must be detectable); scipy said: {exc}",
            argument="cost.Q",
        ) from None
    P = 0.5 * (P + P.T)
    with np.errstate(all="ignore"):
        K = lqr_gain(model, QuadraticCost(cost.W / unit, cost.n), P)
        cl = np.linalg.eigvals(model.A - model.B @ K) if np.all(np.isfinite(K)) else np.array([np.inf])
        P = P * unit
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(K))):
        raise ArgumentError(f"the Riccati solution leaves the floating-point range (largest weight {scale:.3g}, "
                            f"plant norm {np.linalg.norm(model.A, 2):.3g}); rescale the weights or the plant's "
                            "units", argument="cost")
    if not all(model.is_stable_eigenvalue(lam, margin=0.0) for lam in cl):
        raise ArgumentError(
            "the Riccati solution does not stabilize the plant: an unstable mode is not penalized by Q "
            "(detectability fails)",
            argument="cost.Q",
        )
    return P, K


def single_mode_solution(model: LinearModel, cost: QuadraticCost) -> tuple[np.ndarray, np.ndarray] | None:
    """``(P, K)`` of the single-mode H2 (LQR) problem, or ``None`` without a stabilizing solution.

    :func:`solve_riccati`; when it refuses the plant (its controllability
    test is a rank decision in the given coordinates, which a plant scaled over several decades
    fails while being stabilizable), scipy's Riccati solver directly, accepted only if the gain
    it gives stabilizes the plant.
    """
    try:
        return solve_riccati(model, cost)
    except (ArgumentError, SolverError):
        pass
    solver = scipy.linalg.solve_discrete_are if model.is_discrete else scipy.linalg.solve_continuous_are
    try:
        with np.errstate(all="ignore"):
            P = solver(model.A, model.B, cost.Q, cost.R, s=cost.N)
            P = 0.5 * (P + P.T)
            if model.is_discrete:
                K = np.linalg.solve(cost.R + model.B.T @ P @ model.B, model.B.T @ P @ model.A + cost.N.T)
            else:
                K = np.linalg.solve(cost.R, model.B.T @ P + cost.N.T)
            ev = np.linalg.eigvals(model.A - model.B @ K)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(K))):
        return None
    stable = np.abs(ev).max() < 1.0 if model.is_discrete else ev.real.max() < 0.0
    return (P, K) if stable else None


def single_mode_solutions(model: LinearModel | SwitchedModel, costs: Sequence[QuadraticCost]) -> list:
    """``(P_i, K_i)`` of each mode's single-mode H2 problem on ``model`` (its design model), or ``None``.

    A common plant: :func:`single_mode_solution` for each cost.  A switched plant: mode ``i``
    with its own ``(A_i, B_i)``; without input (``m = 0``) a mode alone is its open loop,
    whose cost is the Lyapunov solution when ``A_i`` is stable (``K_i`` the empty ``(0, n)``
    gain) and ``None`` otherwise.
    """
    if isinstance(model, LinearModel):
        return [single_mode_solution(model, c) for c in costs]
    if model.m:
        return [single_mode_solution(model.mode(i), c) for i, c in enumerate(costs)]
    return [open_loop_solution(model.A[i], c.Q, discrete=model.is_discrete) for i, c in enumerate(costs)]


def open_loop_solution(A: np.ndarray, Q: np.ndarray, *, discrete: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """``(P, K)`` of a mode without input: ``P = A'PA + Q`` (discrete) or ``A'P + PA + Q = 0``
    (continuous) when ``A`` is stable, ``K`` the ``(0, n)`` gain; ``None`` when it is not stable
    (no finite cost from every ``x0``)."""
    A = np.asarray(A, float)
    n = A.shape[0]
    with np.errstate(all="ignore"):
        try:
            ev = np.linalg.eigvals(A)
        except np.linalg.LinAlgError:
            return None
        if not stable_alone(float(np.abs(ev).max()) if discrete else float(ev.real.max()), discrete=discrete):
            return None
        try:
            if discrete:
                P = scipy.linalg.solve_discrete_lyapunov(A.T, np.asarray(Q, float))
            else:
                P = scipy.linalg.solve_continuous_lyapunov(A.T, -np.asarray(Q, float))
        except (np.linalg.LinAlgError, ValueError):
            return None
    if not np.all(np.isfinite(P)):
        return None
    return 0.5 * (P + P.T), np.zeros((0, n))


def stable_alone(value: float, *, discrete: bool) -> bool:
    """Whether a figure of :func:`synth.certificates.lyapunov_metzler.mode_closed_loops` is inside the stability region
    (spectral radius ``< 1``, spectral abscissa ``< 0``)."""
    return bool(np.isfinite(value) and (value < 1.0 if discrete else value < 0.0))


def number_list(value, argument: str, *, kind=float, holes: bool = False) -> tuple:
    """A list of numbers (of bools for ``kind=bool``) of an entry, as a tuple; with ``holes``, ``None``
    entries stay (JSON writes a non-finite figure as null).  Raises :class:`~synth.errors.ArgumentError`
    naming ``argument`` on anything else."""
    def ok(v):
        if kind is bool:
            return isinstance(v, (bool, np.bool_))
        return (holes and v is None) or (isinstance(v, (int, float, np.integer, np.floating))
                                         and not isinstance(v, (bool, np.bool_)))

    if not (isinstance(value, (list, tuple)) and all(ok(v) for v in value)):
        what = "booleans" if kind is bool else "numbers"
        raise ArgumentError(f"expected a list of {what} but found {value!r:.80}", argument=argument)
    return tuple(None if v is None else kind(v) for v in value)


def _number(value, argument: str, *, allow_none: bool = True) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ArgumentError(f"expected a number but found {value!r:.80}", argument=argument)
    return float(value)


def complex_pairs(value, argument: str) -> np.ndarray | None:
    """``[[re, im], ...]`` as a complex array (``None`` when absent); :class:`~synth.errors.ArgumentError`
    naming ``argument`` when it is not such a list."""
    if value is None:
        return None
    ok = isinstance(value, (list, tuple)) and all(
        isinstance(z, (list, tuple)) and len(z) == 2
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in z) for z in value)
    if not ok:
        raise ArgumentError(f"expected a list of [re, im] pairs but found {value!r:.80}", argument=argument)
    return np.array([complex(re, im) for re, im in value], complex).reshape(-1)


def stability_row(model: LinearModel, K: np.ndarray) -> Check:
    """Every eigenvalue of the closed loop ``A - B K`` of ``model`` is inside the stability region
    (``|z| < 1`` on a discrete-time model, ``Re s < 0`` on a continuous-time one)."""
    with np.errstate(all="ignore"):
        M = model.A - model.B @ K
        cl = np.linalg.eigvals(M) if np.all(np.isfinite(M)) else np.array([np.inf])
    if model.is_discrete:
        v = float(np.max(np.abs(cl)))
        return Check("closed loop stable: max |z|", v, "< 1", v < 1.0)
    v = float(np.max(cl.real))
    return Check("closed loop stable: max Re(s)", v, "< 0", v < 0.0)


@dataclass(frozen=True, eq=False)
class RiccatiCertificate:
    """What an LQR design certifies: ``P`` solves the algebraic Riccati equation of its plant and
    cost (continuous, or discrete; of ``(sqrt(beta) A, sqrt(beta) B)`` for a discount ``beta``),
    ``P >= 0``, ``K`` is the optimal gain of ``P``, and the closed loop ``A - B K`` has the stored
    eigenvalues.

    Attributes
    ----------
    P : ndarray, (n, n)
        The stabilizing Riccati solution (the artifact's ``controller.lyapunov[0]``).
    K : ndarray, (m, n)
        The gain, ``u = -K x`` (``controller.gains[0]``).
    discrete : bool
        The discrete-time equation (a sampled design, or a plant given in discrete time).
    residual : float or None
        The relative Riccati residual at design time (:func:`riccati_residual`; ``None``: not stored).
    closed_loop_eigenvalues : ndarray of complex or None
        Eigenvalues of ``A - B K`` on the design time base (``None``: not stored).
    discount : float
        ``beta`` in ``(0, 1]`` (1: none).
    """

    #: The JSON Schema of the ``certificates`` entry :meth:`to_json` writes (its keys join the artifact
    #: schema's ``certificates`` through the methods that write it, :attr:`synth.methods.Method.schema_properties`).
    JSON_SCHEMA: ClassVar[dict[str, Any]] = {
        "title": "the certificates entry of a Riccati design (lqr): the residual and the closed loop's eigenvalues",
        "type": "object",
        "properties": {
            "riccati_residual": {
                "description": "relative residual of the Riccati equation at P",
                "type": "number",
                "minimum": 0,
            },
            "closed_loop_eigenvalues": {
                "description": "the closed loop's eigenvalues [re, im] (z-plane when sampled)",
                "$ref": "#/$defs/complex_list",
            },
        },
    }

    P: np.ndarray
    K: np.ndarray
    discrete: bool
    residual: float | None
    closed_loop_eigenvalues: np.ndarray | None
    discount: float = 1.0

    def __post_init__(self) -> None:
        P = as_matrix(self.P, "P")
        K = as_matrix(self.K, "K")
        if P.shape[0] != P.shape[1]:
            raise DimensionError(f"expected a square P but found shape {P.shape}", argument="P")
        if K.shape[1] != P.shape[0]:
            raise DimensionError(f"expected K with {P.shape[0]} columns but found shape {K.shape}", argument="K")
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "discrete", bool(self.discrete))
        object.__setattr__(self, "residual", _number(self.residual, "residual"))
        if self.closed_loop_eigenvalues is not None:
            ev = np.asarray(self.closed_loop_eigenvalues).astype(complex).reshape(-1)
            object.__setattr__(self, "closed_loop_eigenvalues", ev)
        beta = self.discount
        if isinstance(beta, bool) or not isinstance(beta, (int, float)) or not 0.0 < float(beta) <= 1.0:
            raise ArgumentError(f"expected a discount factor in (0, 1] but found {beta!r}", argument="discount")
        if float(beta) != 1.0 and not self.discrete:
            raise ArgumentError("expected a discrete-time certificate for a discount factor", argument="discount")
        object.__setattr__(self, "discount", float(beta))

    def to_json(self) -> dict[str, Any]:
        """The artifact's ``certificates`` entry: ``{"riccati_residual", "closed_loop_eigenvalues"}``
        (``[re, im]`` pairs); ``P`` and ``K`` are the controller's entry."""
        ev = self.closed_loop_eigenvalues
        return {"riccati_residual": self.residual,
                "closed_loop_eigenvalues": None if ev is None else [[float(z.real), float(z.imag)] for z in ev]}

    @classmethod
    def from_json(cls, entry: Mapping[str, Any], *, P, K, discrete: bool, discount: float = 1.0) -> RiccatiCertificate:
        """Read a ``certificates`` entry back, with what it does not hold (``P``, ``K``, the time base,
        the discount).  Absent figures are ``None`` (their rows then fail as missing).

        Raises
        ------
        ArgumentError
            Naming the field (``riccati_residual``, ``closed_loop_eigenvalues``) on bad content.
        """
        if not isinstance(entry, Mapping):
            raise ArgumentError(f"expected a mapping but found {type(entry).__name__}", argument="entry")
        return cls(P=P, K=K, discrete=discrete, discount=discount,
                   residual=_number(entry.get("riccati_residual"), "riccati_residual"),
                   closed_loop_eigenvalues=complex_pairs(entry.get("closed_loop_eigenvalues"),
                                                         "closed_loop_eigenvalues"))

    def __eq__(self, other) -> bool:
        if not isinstance(other, RiccatiCertificate):
            return NotImplemented
        ev_a, ev_b = self.closed_loop_eigenvalues, other.closed_loop_eigenvalues
        return (self.discrete == other.discrete and self.discount == other.discount
                and self.residual == other.residual and np.array_equal(self.P, other.P)
                and np.array_equal(self.K, other.K)
                and ((ev_a is None and ev_b is None)
                     or (ev_a is not None and ev_b is not None and np.array_equal(ev_a, ev_b))))

    __hash__ = None  # type: ignore[assignment]

    def recheck(self, model: LinearModel, cost: QuadraticCost) -> list[Check]:
        """The certificate against ``model`` (the plant on the design time base, undiscounted) and
        ``cost`` (the stage cost on that time base): the Riccati residual recomputed (and the stored
        one matching it), ``P >= 0``, ``K`` the optimal gain of ``P`` (both on the discounted model),
        the closed loop ``A - B K`` stable (:func:`stability_row`) with the stored eigenvalues.

        Raises
        ------
        DimensionError
            When ``model`` or ``cost`` does not fit ``P`` and ``K`` (argument ``model`` / ``cost``).
        ArgumentError
            When ``model``'s time base is not the certificate's (argument ``model``).
        """
        n, m = self.P.shape[0], self.K.shape[0]
        if (model.n, model.m) != (n, m):
            raise DimensionError(f"expected a model with n={n}, m={m} but found n={model.n}, m={model.m}",
                                 argument="model")
        if (cost.n, cost.m) != (n, m):
            raise DimensionError(f"expected a cost with n={n}, m={m} but found n={cost.n}, m={cost.m}",
                                 argument="cost")
        if model.is_discrete != self.discrete:
            raise ArgumentError(f"expected a {'discrete' if self.discrete else 'continuous'}-time model",
                                argument="model")
        P, K, beta = self.P, self.K, self.discount
        scaled = discounted(model, beta)
        res = riccati_residual(scaled, cost, P)
        stored = self.residual
        agrees = stored is not None and abs(stored - res) <= tolerances.RICCATI_RESIDUAL
        rows = [Check("Riccati residual", res, f"<= {tolerances.RICCATI_RESIDUAL:.3g}",
                      res <= tolerances.RICCATI_RESIDUAL and agrees,
                      ("discrete ARE" if self.discrete else "continuous ARE (C.4)")
                      + f"; stored {stored if stored is None else f'{stored:.3g}'}"
                      + ("" if agrees else " does not match the recomputed residual"))]
        # the stabilizing Riccati solution is positive semidefinite (definite when the cost observes
        # every mode); stability itself is checked on the closed-loop eigenvalues below
        lam, s = scaled_eigvalsh(P)
        rows.append(Check("P >= 0 (min eigenvalue)", float(lam.min() * s),
                          f">= -{tolerances.PSD_RANK:g} * max eigenvalue",
                          lam.min() >= -tolerances.PSD_RANK * abs(lam).max(),
                          f"largest eigenvalue {lam.max() * s:.4g}"))
        Kopt = lqr_gain(scaled, cost, P)
        rel = np.linalg.norm(K - Kopt) / max(np.linalg.norm(Kopt), 1e-300)
        rows.append(Check("K = optimal gain of P", rel, "<= 1e-08", rel <= 1e-8,
                          ("K = (R + B'PB)^-1 (B'PA + N')" if self.discrete else "K = R^-1 (B'P + N')")
                          + (f"; with sqrt(beta) A, sqrt(beta) B, beta = {beta:g} (discounted)"
                             if beta != 1.0 else "")))
        rows.append(stability_row(model, K))
        stored_ev = self.closed_loop_eigenvalues
        rows.append(stored_matches("stored closed-loop eigenvalues = recomputed",
                                   None if stored_ev is None else [[z.real, z.imag] for z in stored_ev],
                                   np.linalg.eigvals(model.A - model.B @ K), rtol=1e-8))
        return rows
