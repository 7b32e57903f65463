"""Regions of attraction of the Furuta pendulum's closed loops, by simulation and by certificate.

Two estimates, for SIDA-PBC (seed 000 chapter 5) and the LQR of appendix C side by side:

* **Simulation sweep** (:func:`sweep_theta_u`, :func:`sweep_slice`): the nonlinear model
  (:class:`synth.plants.furuta.Furuta`) in closed loop with the controller, simulated with
  :func:`synth.simulate.simulate` (input saturated at +-12 V, the rig's cut-off
  ``|theta_u| > pi/4`` ends a run as ``"fell"``) from a grid of initial conditions, in parallel
  through :mod:`synth.parallel` (chunks of initial conditions per task, worker
  :func:`_run_chunk` at module level).

  **Convergence criterion** (:data:`CRITERION`): a run *converges* when it was not cut off and
  did not diverge, and over the last second of the horizon ``|theta_u| < 0.01`` rad and
  ``|theta_u'| < 0.05`` rad/s at every recorded point (200 points per second).  The arm is not
  required to be back at 0 (SIDA-PBC's integral term brings it back slowly).  Outcomes:
  ``"converged"``, ``"fell"`` (cut-off), ``"diverged"``, ``"running"`` (neither by
  ``t_final``).  ``theta_u_deg`` is the largest angle ``A`` on the grid such that every start
  ``theta_u(0)`` in ``[-A, A]`` from rest converges (the contiguous interval around 0 on both
  signs).

* **Sublevel-set certificate** (:func:`lqr_certificate`, :func:`sida_certificate`): the largest
  ``c`` such that the Lyapunov derivative along the nonlinear closed loop (exact velocities) is
  negative at every sample point of ``{V < c}`` (rays from the origin, log-spaced radii), and
  the extent of that set in ``theta_u``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from synth import parallel
from synth.controllers.furuta import (
    SidaGains,
    collocated_voltage,
    hamiltonian_d,
    reduced_dynamics,
    sida_outer,
    sign_change_angle,
)
from synth.errors import ArgumentError
from synth.plants.furuta import Furuta
from synth.simulate import CONVERGED, DIVERGED, FELL, RUNNING, TIMEOUT, simulate

#: The convergence criterion of the sweeps (documented in the module docstring).
CRITERION: dict[str, float] = {
    "theta_u_tol_rad": 0.01,
    "dtheta_u_tol_rad_s": 0.05,
    "window_s": 1.0,
}

#: Appendix C of seed 000: Q (C.9), R (C.10) and the gain (C.11).
APPENDIX_C_Q = np.diag([3.6, 0.0, 14.6, 0.25])
APPENDIX_C_R = np.array([[5.0]])
APPENDIX_C_K = np.array([[-0.8485, -1.4512, 17.3252, 2.2973]])


# -- simulation sweeps ---------------------------------------------------------------------------
def outcome(plant: Furuta, controller: Any, x0: np.ndarray, t_final: float, saturation: float | None,
            cutoff: float | None, rtol: float = 1e-7, atol: float = 1e-9, time_budget: float | None = None) -> str:
    """The outcome of one run of a sweep (:data:`CRITERION`): ``"converged"``, ``"fell"``,
    ``"diverged"`` or ``"running"`` (``"timeout"`` past ``time_budget`` seconds)."""
    n_points = int(round(200 * t_final)) + 1
    tr = simulate(plant.dynamics, controller, x0, t_final=t_final, saturation=saturation,
                  angle_limits=None if cutoff is None else {2: cutoff}, rtol=rtol, atol=atol,
                  n_points=n_points, time_budget=time_budget)
    if tr.status in (FELL, DIVERGED, TIMEOUT):
        return tr.status
    last = tr.t >= t_final - CRITERION["window_s"] - 1e-12
    ok = (np.all(np.abs(tr.x[last, 2]) < CRITERION["theta_u_tol_rad"])
          and np.all(np.abs(tr.x[last, 3]) < CRITERION["dtheta_u_tol_rad_s"]))
    return CONVERGED if ok else RUNNING


def _run_chunk(plant: Furuta, controller: Any, x0s: np.ndarray, t_final: float, saturation: float | None,
               cutoff: float | None, rtol: float, atol: float) -> list[str]:
    """Worker: outcomes of the runs from the rows of ``x0s`` (module level, so joblib can pickle it)."""
    return [outcome(plant, controller, x0, t_final, saturation, cutoff, rtol, atol) for x0 in x0s]


def _sweep(plant: Furuta, controller: Any, X0: np.ndarray, *, t_final: float, saturation: float | None,
           cutoff: float | None, execution: parallel.Execution, chunk: int | None, rtol: float, atol: float,
           progress: parallel.Progress | None = None) -> list[str]:
    n_jobs = execution.workers(tasks=len(X0))
    if chunk:
        chunks = [np.arange(i, min(i + chunk, len(X0))) for i in range(0, len(X0), chunk)]
    else:
        chunks = parallel.split(len(X0), n_jobs)
    tasks = [(plant, controller, X0[idx], t_final, saturation, cutoff, rtol, atol) for idx in chunks]
    report = None if progress is None else (lambda k, r: progress.advance(len(r)))
    parts = parallel.run_tasks(_run_chunk, tasks, jobs=n_jobs, backend=execution.backend,
                               scheduler=execution.scheduler, on_result=report)
    return [o for p in parts for o in p]


def _contiguous(grid_deg: np.ndarray, ok: np.ndarray) -> tuple[float, float]:
    """Largest A+ (A-) with every grid point in [0, A+] ([-A-, 0]) converged; 0 if 0 fails."""
    order = np.argsort(grid_deg)
    g, k = grid_deg[order], ok[order]
    i0 = int(np.argmin(np.abs(g)))
    if not k[i0]:
        return 0.0, 0.0
    hi = i0
    while hi + 1 < len(g) and k[hi + 1]:
        hi += 1
    lo = i0
    while lo > 0 and k[lo - 1]:
        lo -= 1
    return float(g[hi]), float(-g[lo])


@dataclasses.dataclass(frozen=True, eq=False)
class RegionOfAttraction:
    """1-D sweep over ``theta_u(0)`` from rest (other states 0).

    Attributes
    ----------
    label : str
    grid_deg : ndarray
        Signed initial angles [deg].
    outcomes : tuple of str
        One per grid point (see :data:`CRITERION`).
    theta_u_deg : float
        ``min(positive_deg, negative_deg)``: every ``|theta_u(0)| <= theta_u_deg`` converges.
    positive_deg, negative_deg : float
        The contiguous converged extent on each side of 0.
    islands : int
        Converged grid points outside the contiguous interval (0 for a monotone sweep).
    settings : dict
        ``t_final``, ``saturation``, ``cutoff`` and the criterion.
    """

    label: str
    grid_deg: np.ndarray
    outcomes: tuple[str, ...]
    theta_u_deg: float
    positive_deg: float
    negative_deg: float
    islands: int
    settings: dict[str, Any]

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (lists and plain floats)."""
        return {
            "label": self.label, "theta_u_deg": self.theta_u_deg, "positive_deg": self.positive_deg,
            "negative_deg": self.negative_deg, "islands": self.islands,
            "grid_deg": [float(v) for v in self.grid_deg], "outcomes": list(self.outcomes),
            "settings": dict(self.settings),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RegionOfAttraction:
        """Inverse of :meth:`as_dict` (an artifact's ``analysis.region_of_attraction``)."""
        return cls(d["label"], np.asarray(d["grid_deg"], float), tuple(d["outcomes"]), float(d["theta_u_deg"]),
                   float(d["positive_deg"]), float(d["negative_deg"]), int(d["islands"]), dict(d["settings"]))


@dataclasses.dataclass(frozen=True, eq=False)
class BasinSlice:
    """2-D sweep over ``(theta_u(0), theta_u'(0))``, arm at rest.

    Attributes
    ----------
    label : str
    theta_u_deg : ndarray, shape (a,)
    dtheta_u : ndarray, shape (b,)
        [rad/s].
    outcomes : ndarray of str, shape (b, a)
    settings : dict
    """

    label: str
    theta_u_deg: np.ndarray
    dtheta_u: np.ndarray
    outcomes: np.ndarray
    settings: dict[str, Any]

    @property
    def converged(self) -> np.ndarray:
        return self.outcomes == CONVERGED

    @property
    def fraction(self) -> float:
        """Fraction of the slice's grid that converges."""
        return float(np.mean(self.converged))

    def theta_u_extent_deg(self, dtheta_u: float = 0.0) -> float:
        """Contiguous converged ``|theta_u(0)|`` extent on the row nearest ``dtheta_u``."""
        j = int(np.argmin(np.abs(self.dtheta_u - dtheta_u)))
        return min(_contiguous(self.theta_u_deg, self.converged[j]))

    def as_dict(self) -> dict[str, Any]:
        return {
            "label": self.label, "theta_u_deg": [float(v) for v in self.theta_u_deg],
            "dtheta_u": [float(v) for v in self.dtheta_u], "outcomes": self.outcomes.tolist(),
            "converged_fraction": self.fraction, "settings": dict(self.settings),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BasinSlice:
        """Inverse of :meth:`as_dict`."""
        return cls(d["label"], np.asarray(d["theta_u_deg"], float), np.asarray(d["dtheta_u"], float),
                   np.asarray(d["outcomes"], dtype=str), dict(d["settings"]))


def require_furuta(plant: Any) -> Furuta:
    """``plant`` itself when it is the Furuta pendulum, the plant these sweeps are defined for
    (they start from ``theta_u(0)``).

    Raises
    ------
    ArgumentError
        Naming ``plant`` otherwise.
    """
    if not isinstance(plant, Furuta):
        raise ArgumentError("the region-of-attraction sweep is defined for the Furuta pendulum (theta_u)",
                            argument="plant")
    return plant


def sweep_theta_u(
    plant: Furuta,
    controller: Any,
    *,
    label: str = "",
    theta_u_max_deg: float = 44.0,
    step_deg: float = 1.0,
    t_final: float = 10.0,
    saturation: float | None = 12.0,
    cutoff: float | None = math.pi / 4,
    chunk: int | None = None,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    execution: parallel.Execution | None = None,
) -> RegionOfAttraction:
    """1-D region of attraction: runs from ``[0, 0, theta_u(0), 0]`` on a symmetric grid.

    Parameters
    ----------
    plant : Furuta
    controller : any controller object of :func:`synth.simulate.simulate`
        (picklable: the Furuta laws and :class:`synth.controllers.state_feedback.StateFeedback` are).
    theta_u_max_deg, step_deg : float
        Grid ``-max, ..., -step, 0, step, ..., max`` [deg].
    t_final : float
        Horizon [s] (the criterion looks at its last second).
    saturation : float or None
        Input limit [V] (12 on the rig).
    cutoff : float or None
        Safety cut-off on ``|theta_u|`` [rad] (pi/4 on the rig, appendix B).
    chunk : int, optional
        Initial conditions per task (default: about four tasks per worker).
    execution : synth.parallel.Execution, optional
        How the simulations run (``None``: :func:`synth.parallel.current`; by default on all cores,
        with a progress line: a sweep takes seconds to minutes).
    """
    require_furuta(plant)
    n = int(round(theta_u_max_deg / step_deg))
    grid = step_deg * np.arange(-n, n + 1, dtype=float)
    X0 = np.zeros((grid.size, 4))
    X0[:, 2] = np.radians(grid)
    ex = parallel.current(execution)
    bar = parallel.Progress(len(X0), ex.shows_progress(long=True),
                            label=f"{label or 'furuta'}: region of attraction", unit="runs")
    try:
        out = _sweep(plant, controller, X0, t_final=t_final, saturation=saturation, cutoff=cutoff, execution=ex,
                     chunk=chunk, rtol=rtol, atol=atol, progress=bar)
    finally:
        bar.close()
    theta, pos, neg, islands = extent(grid, out)
    settings = {"t_final": t_final, "saturation": saturation, "cutoff": cutoff, "step_deg": step_deg,
                "criterion": dict(CRITERION)}
    return RegionOfAttraction(label, grid, tuple(out), theta, pos, neg, islands, settings)


def extent(grid_deg: np.ndarray, outcomes: Sequence[str]) -> tuple[float, float, float, int]:
    """``(theta_u_deg, positive_deg, negative_deg, islands)`` of a sweep's outcomes
    (:class:`RegionOfAttraction`): the contiguous converged extent on each side of 0, its smaller
    side, and the converged points outside it."""
    grid = np.asarray(grid_deg, float)
    ok = np.array([o == CONVERGED for o in outcomes], dtype=bool)
    pos, neg = _contiguous(grid, ok)
    inside = (grid <= pos) & (grid >= -neg)
    return min(pos, neg), pos, neg, int(np.count_nonzero(ok & ~inside))


def sweep_slice(
    plant: Furuta,
    controller: Any,
    *,
    label: str = "",
    theta_u_deg: Sequence[float] | np.ndarray | None = None,
    dtheta_u: Sequence[float] | np.ndarray | None = None,
    t_final: float = 10.0,
    saturation: float | None = 12.0,
    cutoff: float | None = math.pi / 4,
    chunk: int | None = None,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    execution: parallel.Execution | None = None,
) -> BasinSlice:
    """2-D slice of the basin: runs from ``[0, 0, theta_u(0), theta_u'(0)]`` on a grid.

    ``theta_u_deg`` [deg] defaults to -40:2:40, ``dtheta_u`` [rad/s] to -3:0.25:3; the other
    options are those of :func:`sweep_theta_u`.
    """
    th = np.arange(-40.0, 40.1, 2.0) if theta_u_deg is None else np.asarray(theta_u_deg, float)
    om = np.arange(-3.0, 3.01, 0.25) if dtheta_u is None else np.asarray(dtheta_u, float)
    TH, OM = np.meshgrid(th, om)
    X0 = np.zeros((TH.size, 4))
    X0[:, 2] = np.radians(TH.ravel())
    X0[:, 3] = OM.ravel()
    ex = parallel.current(execution)
    bar = parallel.Progress(len(X0), ex.shows_progress(long=True),
                            label=f"{label or 'furuta'}: basin slice", unit="runs")
    try:
        out = _sweep(plant, controller, X0, t_final=t_final, saturation=saturation, cutoff=cutoff, execution=ex,
                     chunk=chunk, rtol=rtol, atol=atol, progress=bar)
    finally:
        bar.close()
    settings = {"t_final": t_final, "saturation": saturation, "cutoff": cutoff, "criterion": dict(CRITERION)}
    return BasinSlice(label, th, om, np.array(out, dtype=object).reshape(TH.shape).astype(str), settings)


# -- certificates -------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class Certificate:
    """Largest sublevel set ``{V < c}`` on whose sample ``dV/dt < 0`` (or ``<= 0``).

    Attributes
    ----------
    label : str
    level : float
        ``c`` (0 when no sublevel set is certified).
    theta_u_deg : float
        Largest ``|theta_u|`` [deg] over the certified set.
    n_samples : int
    limiting : str
        What bounds ``c``: ``"dV/dt >= 0 at a sample"``, ``"domain boundary ..."``.
    details : dict
    """

    label: str
    level: float
    theta_u_deg: float
    n_samples: int
    limiting: str
    details: dict[str, Any]

    def as_dict(self) -> dict[str, Any]:
        return {"label": self.label, "level": self.level, "theta_u_deg": self.theta_u_deg,
                "n_samples": self.n_samples, "limiting": self.limiting, "details": dict(self.details)}


def appendix_c_lyapunov(plant: Furuta, *, on: str = "printed") -> tuple[np.ndarray, np.ndarray]:
    """``(P, K)`` of the appendix-C LQR.

    Parameters
    ----------
    on : {"printed", "derived"}
        ``"printed"``: ``P`` of the continuous Riccati equation with (C.5)-(C.6), (C.9),
        (C.10) (then ``K = R^{-1} B' P`` is (C.11)).  ``"derived"``: ``P`` of the Lyapunov
        equation ``A_cl' P + P A_cl = -(Q + K' R K)`` of the printed gain on the model's own
        linearization ``A_cl = A - B K``.
    """
    if on == "printed":
        lm = plant.printed_model()
        A, B = np.asarray(lm.A), np.asarray(lm.B)
        P = solve_continuous_are(A, B, APPENDIX_C_Q, APPENDIX_C_R)
        K = np.linalg.solve(APPENDIX_C_R, B.T @ P)
        return 0.5 * (P + P.T), K
    if on == "derived":
        A, B = plant.jacobians(np.zeros(4), 0.0)
        K = APPENDIX_C_K
        Acl = A - B @ K
        P = solve_continuous_lyapunov(Acl.T, -(APPENDIX_C_Q + K.T @ APPENDIX_C_R @ K))
        return 0.5 * (P + P.T), K
    raise ValueError(f'on must be "printed" or "derived", not {on!r}')


def _sphere(n_dir: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((4, n_dir))
    return d / np.linalg.norm(d, axis=0)


def gain_lyapunov(A: np.ndarray, B: np.ndarray, K: np.ndarray, Q: np.ndarray, R: np.ndarray,
                  N: np.ndarray | None = None) -> np.ndarray:
    """``P`` of ``A_cl' P + P A_cl = -(Q - N K - K' N' + K' R K)``, ``A_cl = A - B K``: the cost
    ``integral x'Qx + u'Ru + 2 x'N u`` of ``u = -K x`` from ``x0`` is ``x0' P x0``."""
    K = np.atleast_2d(np.asarray(K, float))
    N = np.zeros((A.shape[0], K.shape[0])) if N is None else np.asarray(N, float)
    W = Q - N @ K - K.T @ N.T + K.T @ R @ K
    P = solve_continuous_lyapunov((A - B @ K).T, -(0.5 * (W + W.T)))
    return 0.5 * (P + P.T)


def quadratic_certificate(
    plant: Furuta,
    K: np.ndarray,
    P: np.ndarray,
    *,
    label: str,
    saturation: float | None = 12.0,
    n_directions: int = 4000,
    n_radii: int = 400,
    seed: int = 0,
    details: dict[str, Any] | None = None,
) -> Certificate:
    """Sublevel-set certificate of ``V = x' P x`` for ``u = sat(-K x)`` on the nonlinear model.

    Samples rays ``x = r P^{-1/2} d`` (``V = r^2``) with ``r`` log-spaced in ``[1e-3, 3]``;
    ``dV/dt = 2 x' P f(x, sat(-K x))``.  ``c`` is the smallest ``V`` at a sample with
    ``dV/dt >= 0``; the extent in ``theta_u`` of ``{x' P x < c}`` is ``sqrt(c (P^{-1})_{33})``.
    """
    K = np.atleast_2d(np.asarray(K, float))
    w, U = np.linalg.eigh(P)
    Pmh = U @ np.diag(w**-0.5) @ U.T
    D = Pmh @ _sphere(n_directions, seed)
    radii = np.geomspace(1e-3, 3.0, n_radii)
    c_star = np.inf
    for r in radii:
        X = r * D
        u = -(K @ X)
        if saturation is not None:
            u = np.clip(u, -saturation, saturation)
        F = plant.dynamics(X, u)
        Vd = 2.0 * np.einsum("ik,ij,jk->k", X, P, F)
        bad = Vd >= 0
        if np.any(bad):
            c_star = r**2
            break
    level = float(c_star) if np.isfinite(c_star) else float(radii[-1] ** 2)
    ext = math.degrees(math.sqrt(level * np.linalg.inv(P)[2, 2]))
    limiting = "dV/dt >= 0 at a sample" if np.isfinite(c_star) else "sample range"
    return Certificate(label, level, ext, n_directions * n_radii, limiting,
                       {"P": P.tolist(), "K": K.ravel().tolist(), "saturation": saturation,
                        "lyapunov_of_linearization_negative": bool(np.all(np.linalg.eigvalsh(
                            _lin_lyap(plant, P, K)) < 0)), **(details or {})})


def gain_certificate(plant: Furuta, K: np.ndarray, Q: np.ndarray, R: np.ndarray, N: np.ndarray | None = None, *,
                     saturation: float | None = 12.0, **options: Any) -> Certificate | None:
    """:func:`quadratic_certificate` of a state-feedback gain with a quadratic cost: ``P`` from
    :func:`gain_lyapunov` on the plant's own (derived) linearization (``None`` unless ``P > 0``)."""
    A, B = plant.jacobians(np.zeros(4), np.zeros(1))
    P = gain_lyapunov(np.asarray(A), np.asarray(B), K, Q, R, N)
    if np.linalg.eigvalsh(P).min() <= 0:
        return None
    return quadratic_certificate(plant, K, P, label="lqr (P on the derived model)", saturation=saturation, **options)


def lqr_certificate(
    plant: Furuta,
    *,
    on: str = "printed",
    saturation: float | None = 12.0,
    n_directions: int = 4000,
    n_radii: int = 400,
    seed: int = 0,
) -> Certificate:
    """:func:`quadratic_certificate` of the appendix-C LQR, ``P`` from :func:`appendix_c_lyapunov`."""
    P, K = appendix_c_lyapunov(plant, on=on)
    return quadratic_certificate(plant, K, P, label=f"lqr-appendix-c (P on {on} model)", saturation=saturation,
                                 n_directions=n_directions, n_radii=n_radii, seed=seed)


def _lin_lyap(plant: Furuta, P: np.ndarray, K: np.ndarray) -> np.ndarray:
    A, B = plant.jacobians(np.zeros(4), 0.0)
    Acl = A - B @ K
    return Acl.T @ P + P @ Acl


def _sida_field(plant: Furuta, gains: SidaGains, X: np.ndarray, model: str, saturation: float | None) -> np.ndarray:
    if model == "reduced":
        return reduced_dynamics(plant, X, sida_outer(plant, gains, X))
    u = collocated_voltage(plant, X, sida_outer(plant, gains, X))
    if saturation is not None:
        u = np.clip(u, -saturation, saturation)
    return plant.dynamics(X, np.reshape(u, (1, -1)))


def _hamiltonian_rate_terms(plant: Furuta, gains: SidaGains, X: np.ndarray, F: np.ndarray) -> np.ndarray:
    """The four products ``(dH_d/dx_i) F_i`` with the analytic gradient of (5.26), shape (4, k)."""
    g = gains
    a, J = plant.coupling, plant.pendulum_inertia
    mrg = plant.m_2 * plant.r_2 * plant.g
    ta, dta, tu, dtu = X
    s, c = np.sin(tu), np.cos(tu)
    z = g.k_a * dta + g.k_u * a * c * dtu
    w = g.k_a * ta + g.k_u * a * s
    grad = np.stack([
        g.K_I * w * g.k_a,
        g.k_e * g.k_a * dta + g.K_k * z * g.k_a,
        -g.K_k * z * g.k_u * a * s * dtu - g.k_e * g.k_u * mrg * s + g.K_I * w * g.k_u * a * c,
        g.k_e * g.k_u * J * dtu + g.K_k * z * g.k_u * a * c,
    ])
    return grad * F


def hamiltonian_rate(plant: Furuta, gains: SidaGains, X: np.ndarray, *, model: str = "reduced",
                     saturation: float | None = None) -> np.ndarray:
    """``dH_d/dt = grad H_d . x'`` along the closed loop with exact velocities (analytic gradient).

    Parameters
    ----------
    X : ndarray, shape (4, k)
    model : {"reduced", "full"}
        ``"reduced"``: the dynamics (5.15) under (5.31), where ``dH_d/dt = -K_p z^2`` (5.32);
        ``"full"``: the nonlinear plant under (4.9) + (5.31) (``saturation`` applies).
    """
    X = np.asarray(X, float).reshape(4, -1)
    F = _sida_field(plant, gains, X, model, saturation)
    return _hamiltonian_rate_terms(plant, gains, X, F).sum(axis=0)


def sida_certificate(
    plant: Furuta,
    gains: SidaGains | None = None,
    *,
    model: str = "reduced",
    saturation: float | None = 12.0,
    n_directions: int = 4000,
    n_radii: int = 300,
    seed: int = 0,
    scale: Sequence[float] = (1.0, 5.0, 0.2, 2.0),
) -> Certificate:
    """Sublevel-set certificate of ``H_d`` (5.26) for SIDA-PBC with exact velocities.

    The domain is ``D = {|theta_u| < theta_K}`` where ``K(theta_u) < 0``, i.e. ``M_d > 0``
    (outside it ``H_d`` is indefinite and the law (5.31) is singular on its boundary).  On
    ``dD``, ``H_d - H_d(0) >= k_e k_u m_2 r_2 g (cos theta_K - 1)`` (kinetic part >= 0, integral
    term >= 0), so ``c <= c_D`` keeps the origin's component of ``{H_d < c}`` inside ``D``.
    Inside, ``c`` is lowered to the smallest ``H_d`` at a ray sample (``x = r (scale * d)``,
    ``r`` log-spaced in ``[1e-4, 1]``) where ``dH_d/dt > 0`` beyond roundoff
    (``1e-9`` times the sum of the magnitudes of the four terms of ``grad H_d . x'``).  On the
    ``"reduced"`` model ``dH_d/dt = -K_p z^2 <= 0`` and the certificate reaches ``theta_K``; on
    the ``"full"`` model the pendulum friction (weighted by ``k_e k_u < 0`` in ``H_d``) and the
    centrifugal term make ``dH_d/dt > 0`` at points arbitrarily near the origin on ``z = 0``, so
    no sublevel set is certified (``c = 0``).
    """
    gains = SidaGains() if gains is None else gains
    thK = sign_change_angle(plant, gains)
    thK = math.pi / 2 if thK is None else thK
    mrg = plant.m_2 * plant.r_2 * plant.g
    c_D = float(gains.k_e * gains.k_u * mrg * (math.cos(thK) - 1.0))
    D = np.asarray(scale, float)[:, None] * _sphere(n_directions, seed)
    radii = np.geomspace(1e-4, 1.0, n_radii)
    c_bad = np.inf
    Hs, TH = [], []
    for r in radii:
        X = r * D
        inside = np.abs(X[2]) < thK
        if not np.any(inside):
            break
        Xi = X[:, inside]
        H = hamiltonian_d(plant, gains, Xi)
        terms = _hamiltonian_rate_terms(plant, gains, Xi, _sida_field(plant, gains, Xi, model, saturation))
        Hd = terms.sum(axis=0)
        bad = Hd > 1e-9 * np.abs(terms).sum(axis=0)
        if np.any(bad):
            c_bad = min(c_bad, float(H[bad].min()))
        Hs.append(H)
        TH.append(Xi[2])
    level = max(0.0, min(c_D, c_bad))
    Hs_all, TH_all = np.concatenate(Hs), np.concatenate(TH)
    sel = Hs_all < level
    ext = float(np.degrees(np.abs(TH_all[sel]).max())) if np.any(sel) else 0.0
    limiting = ("domain boundary |theta_u| = theta_K (K = 0, M_d singular)" if c_D <= c_bad
                else "dH_d/dt > 0 at a sample")
    return Certificate(f"sida-pbc H_d ({model} dynamics)", level, ext, int(Hs_all.size), limiting,
                       {"theta_K_deg": math.degrees(thK), "c_domain": c_D,
                        "c_bad": None if not np.isfinite(c_bad) else c_bad, "model": model,
                        "saturation": saturation if model == "full" else None})


def hamiltonian_rate_hessian(plant: Furuta, gains: SidaGains, *, model: str = "full", h: float = 1e-3) -> np.ndarray:
    """Hessian at the origin of ``dH_d/dt`` (a quadratic form near upright), by central differences.

    A positive eigenvalue means ``dH_d/dt > 0`` at points arbitrarily close to the origin.
    """
    def f(x: np.ndarray) -> float:
        return float(hamiltonian_rate(plant, gains, x[:, None], model=model, saturation=None)[0])

    Hs = np.zeros((4, 4))
    E = np.eye(4) * h
    for i in range(4):
        for j in range(4):
            Hs[i, j] = (f(E[i] + E[j]) - f(E[i] - E[j]) - f(-E[i] + E[j]) + f(-E[i] - E[j])) / (4 * h * h)
    return 0.5 * (Hs + Hs.T)


__all__ = [
    "APPENDIX_C_K",
    "APPENDIX_C_Q",
    "APPENDIX_C_R",
    "CRITERION",
    "BasinSlice",
    "Certificate",
    "RegionOfAttraction",
    "appendix_c_lyapunov",
    "gain_certificate",
    "gain_lyapunov",
    "hamiltonian_rate",
    "hamiltonian_rate_hessian",
    "lqr_certificate",
    "outcome",
    "quadratic_certificate",
    "require_furuta",
    "sida_certificate",
    "sweep_slice",
    "sweep_theta_u",
]

