"""Closed-loop simulation of a continuous plant, linear or nonlinear.

The plant is integrated with scipy's ODE solvers.  A sampled controller
(``period`` given) measures the state at ``t_k = k T`` (optionally with
Gaussian measurement noise), computes its input and holds it until the next
sample; a continuous controller acts inside the vector field.  Without a
disturbance, a held period of a linear plant is propagated exactly (matrix
exponentials and the exact sampled cost, computed once per run), and one of a
nonlinear plant by fixed RK4 steps wherever their step-doubling error estimate
meets the ODE tolerances; ``solve_ivp`` integrates the rest, and every period
whose points reach an event (an angle limit, divergence), to locate it.  The input may
be saturated.  The running cost ``z'z = [dx; du]' W [dx; du]`` is integrated
along with the state, so a simulated cost is an integral, not a sum.  This
module knows nothing of how the controller was designed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from synth import tolerances
from synth.errors import ArgumentError, SolverError
from synth.linear import LinearModel, SwitchedModel
from synth.sampling import QuadraticCost, discretize, discretize_cost

#: Simulation outcomes. "settled": at rest (x' ~ 0) at an equilibrium other than x_eq, as a
#: nonlinear plant with a static friction bias does; "timeout": stopped by the time budget.
CONVERGED, SETTLED, RUNNING, DIVERGED, FELL, TIMEOUT = "converged", "settled", "running", "diverged", "fell", "timeout"
#: Controller kinds (:func:`controller_kind`).
STATIC, SAMPLED_MEMORY, DYNAMIC = "static", "sampled-memory", "dynamic"
#: Largest ODE step when a disturbance acts, so that short pulses are not stepped over.
DISTURBANCE_MAX_STEP = 1e-3
#: Largest run :func:`simulate_fast_hold` stores (steps x batch x states, about 400 MB).
FAST_HOLD_MAX_VALUES = 50_000_000
#: Most periods a sample-and-hold run of a nonlinear plant waits before trying fixed RK4 steps
#: again after their error estimate failed (the wait doubles on each failure, from one period).
RK4_MAX_SKIP = 8
#: A run stops as "diverged" when ``|x - x_eq|`` exceeds this many times ``max(1, |x0 - x_eq|)``.
DIVERGENCE_BOUND = 1e6


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated closed loop.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Times of the recorded points (every sample, and intermediate points).
    x : ndarray, shape (K, n)
        States (absolute, not deviations).
    u : ndarray, shape (K, m)
        Input applied at ``t`` (the held value for a sampled controller).
    mode : ndarray of int, shape (K,)
        Active controller mode.
    cost : float
        ``integral_0^t_end z'z dt`` along the continuous plant.
    sampled_cost : float or None
        ``sum_k [dx_k; du_k]' W_d [dx_k; du_k]`` over the samples, if a
        sampled cost was given (equal to ``cost`` by seed 002 Theorem 2 for a
        linear plant without saturation).
    switches : int
        Number of mode changes.
    status : str
        ``"converged"`` (the state deviation fell below ``converge_tol`` times
        its peak), ``"settled"`` (at rest, ``|x'|`` below ``converge_tol``
        times its peak, but away from ``x_eq``), ``"running"`` (neither by
        ``t_final``), ``"diverged"`` or ``"fell"`` (an angle passed its limit).
    t_end : float
        Where the run stopped.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    mode: np.ndarray
    cost: float
    sampled_cost: float | None
    switches: int
    status: str
    t_end: float
    x_eq: np.ndarray = field(repr=False, default=None)
    saturated: bool = False

    @property
    def final_deviation(self) -> float:
        """``||x(t_end) - x_eq||`` relative to the peak deviation of the run."""
        d = np.linalg.norm(self.x - self.x_eq, axis=1)
        return float(d[-1] / d.max()) if d.max() > 0 else 0.0

    def switches_above(self, floor: float = tolerances.MODE_FLOOR) -> int:
        """Mode changes made while ``||x - x_eq||`` is above ``floor`` times its initial value: below
        it the quadratic forms of an argmin rule are rounding noise, and a change there is not the
        rule's decision (the IP02 design made 124 of its 167 switches in 30 s under 1e-10)."""
        if self.mode is None or len(self.mode) < 2:
            return 0
        d = np.linalg.norm(self.x - (0.0 if self.x_eq is None else self.x_eq), axis=1)
        above = d[:-1] > floor * d[0]
        return int(np.count_nonzero((np.diff(self.mode) != 0) & above))


def linear_dynamics(model: LinearModel) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """``f(x, u) = A x + B u`` of a continuous-time model."""
    if model.is_discrete:
        raise ValueError("simulate the continuous-time plant; the discrete model is for design only")
    A, B = np.asarray(model.A), np.asarray(model.B)
    return lambda x, u: A @ x + B @ u


def switched_dynamics(model: SwitchedModel) -> Callable[[np.ndarray, np.ndarray, int], np.ndarray]:
    """``f(x, u, i) = A_i x + B_i u`` of a continuous-time switched model."""
    if model.is_discrete:
        raise ValueError("a discrete-time model is stepped by simulate_discrete")
    A, B = np.stack(model.A), np.stack(model.B)
    return lambda x, u, i: A[i] @ x + B[i] @ u


def simulate(
    plant: LinearModel | Callable[[np.ndarray, np.ndarray], np.ndarray],
    controller,
    x0: np.ndarray,
    *,
    t_final: float,
    period: float | None = None,
    disturbance: Callable[[float], np.ndarray] | None = None,
    n_inputs: int | None = None,
    x_eq: np.ndarray | None = None,
    u_eq: np.ndarray | None = None,
    cost: QuadraticCost | Sequence[QuadraticCost] | None = None,
    sampled_cost: QuadraticCost | Sequence[QuadraticCost] | None = None,
    saturation: float | None = None,
    noise_std: np.ndarray | float | None = None,
    seed: int = 0,
    angle_limits: dict[int, float] | None = None,
    converge_tol: float = 1e-3,
    rtol: float = tolerances.ODE_RTOL,
    atol: float = tolerances.ODE_ATOL,
    points_per_period: int = 4,
    n_points: int = 600,
    method: str = "DOP853",
    time_budget: float | None = None,
) -> Trajectory:
    """Simulate ``x' = f(x, u)`` under ``u = u_eq + controller(x - x_eq)``.

    Parameters
    ----------
    plant : LinearModel, SwitchedModel or callable
        Continuous-time linear model, switched model (mode ``i`` follows the
        controller's ``mode``) or nonlinear vector field ``f(x, u)``.
    controller : callable or controller object
        One of three kinds, recognized by their methods:

        * static: ``controller(dx) -> du``, a map of the state deviation
          ``dx = x - x_eq`` to an input deviation (e.g.
          :class:`synth.controllers.state_feedback.StateFeedback`); if it has ``mode(dx)`` the
          active mode is recorded;
        * sampled with memory (needs ``period``): ``reset(dy0)`` once, then
          ``step(dy) -> du`` exactly once per sample with the measured
          deviation (a discrete PID);
        * continuous dynamic (``period=None``): ``n_states``,
          ``initial_state(dy0)``, ``output(xc, dy, t) -> du`` and
          ``derivative(xc, dy, t) -> dxc``; its states are integrated with the
          plant (a dirty-derivative filter, a PI).
    x0 : ndarray
        Initial state (absolute).
    t_final : float
        Horizon in seconds.
    period : float, optional
        Sample-and-hold period of the controller; ``None`` for continuous
        feedback.
    disturbance : callable, optional
        ``d(t)``, added to the (saturated) input inside the plant, e.g. a
        voltage pulse; the cost weighs the controller's input only.
    n_inputs : int, optional
        Number of inputs, when neither the plant nor ``u_eq`` tells it.
    cost, sampled_cost : QuadraticCost or sequence of QuadraticCost, optional
        Continuous running cost integrated along the plant; sampled cost
        summed over the samples.  A sequence holds one cost per controller
        mode: the switched H2 cost of seed 002 weighs ``z_sigma``, the output
        of the active mode.
    saturation : float, optional
        Input limit: every input entry is clipped to ``[-s, s]`` around zero
        (absolute input, e.g. volts).
    noise_std : float or ndarray, optional
        Standard deviation of Gaussian noise added to each measured state
        (sampled controllers only).
    angle_limits : dict, optional
        ``{state index: limit}``: the run stops with status ``"fell"`` when
        ``|x_i - x_eq_i|`` exceeds the limit.
    converge_tol : float
        ``"converged"`` when ``||x - x_eq||`` at the end is at most
        ``converge_tol`` times its peak over the run; ``"settled"`` when the
        same holds of ``||f(x, u)||`` instead.
    time_budget : float, optional
        Seconds of computation after which the run stops with status ``"timeout"`` (a loop
        too stiff for the integrator, say absurd gains); ``None``: no limit.

    Notes
    -----
    Sample and hold without a disturbance is not integrated by ``solve_ivp`` period by period
    (a millisecond of overhead each, minutes for a horizon of 1e5 short periods) where a
    cheaper path is as accurate: a ``LinearModel`` or ``SwitchedModel`` plant is stepped by
    the exact discretization (:func:`synth.sampling.discretize` of the sub-step
    ``T / points_per_period`` for the recorded points, :func:`synth.sampling.discretize_cost`
    of ``T`` for the cost: the integral of ``z'z`` over a held period equals the sampled cost);
    a nonlinear plant by RK4 steps of ``T/2`` whose step-doubling estimate meets ``rtol`` and
    ``atol`` (:class:`_RK4Hold`; where it does not, that period and up to
    :data:`RK4_MAX_SKIP` after it go to ``solve_ivp``).  An event is looked for at the
    recorded points of such a period; where one is reached the period is integrated again by
    ``solve_ivp``, which locates it (an excursion past a limit and back between two recorded
    points would go unseen, as between two steps of the adaptive solver).
    """
    if isinstance(plant, SwitchedModel):
        fs = switched_dynamics(plant)
    else:
        f1 = linear_dynamics(plant) if isinstance(plant, LinearModel) else plant

        def fs(x, u, i):
            return f1(x, u)

    def f0(x, u, i=0):
        return fs(x, u, i)

    if disturbance is None:
        def f(x, u, i=0, t=0.0):
            return fs(x, u, i)
    else:
        def f(x, u, i=0, t=0.0):
            return fs(x, u + np.asarray(disturbance(t), float).ravel(), i)
    x0 = np.asarray(x0, float)
    n = x0.size
    x_eq = np.zeros(n) if x_eq is None else np.asarray(x_eq, float)
    kind = controller_kind(controller)
    if kind == SAMPLED_MEMORY and period is None:
        raise ValueError("a controller with reset/step is a sampled controller: give a period")
    if kind == DYNAMIC and period is not None:
        raise ValueError("a continuous dynamic controller cannot be sampled here: give period=None")
    if n_inputs is not None:
        m = int(n_inputs)
    elif isinstance(plant, (LinearModel, SwitchedModel)):
        m = plant.m
    elif u_eq is not None:
        m = np.atleast_1d(u_eq).size
    elif kind == STATIC:
        m = np.asarray(controller(np.zeros(n)), float).size
    else:
        m = 1
    u_eq = np.zeros(m) if u_eq is None else np.atleast_1d(np.asarray(u_eq, float))
    W = _per_mode_weights(cost)
    Wd = _per_mode_weights(sampled_cost)
    # the running cost is integrated on a unit scale (weights of 1e300 would defeat the ODE
    # tolerances) and scaled back at the end
    w_scale = max((float(np.abs(M).max()) for M in W), default=1.0) if W is not None else 1.0
    w_scale = w_scale if w_scale > 0 and np.isfinite(w_scale) else 1.0
    if W is not None:
        W = [M / w_scale for M in W]
    mode_of = getattr(controller, "mode", None)
    limits = angle_limits or {}
    noise = None
    if noise_std is not None and np.any(np.asarray(noise_std) > 0):
        if period is None:
            raise ValueError("measurement noise needs a sampled controller (give a period)")
        noise = np.broadcast_to(np.asarray(noise_std, float), (n,))
    rng = np.random.default_rng(seed)
    blowup = DIVERGENCE_BOUND * max(1.0, np.linalg.norm(x0 - x_eq))

    clipped = [False]

    def saturate(u: np.ndarray) -> np.ndarray:
        if saturation is not None and np.any(np.abs(u) > saturation):
            clipped[0] = True
            return np.clip(u, -saturation, saturation)
        return u

    def u_of(x_meas: np.ndarray) -> tuple[np.ndarray, int]:
        dx = x_meas - x_eq
        if kind == SAMPLED_MEMORY:
            u = saturate(u_eq + np.asarray(controller.step(dx), float).ravel())
            return u, int(getattr(controller, "last_mode", None) or 0)  # a switching rule with memory
        u = saturate(u_eq + np.asarray(controller(dx), float).ravel())
        return u, (0 if mode_of is None else int(mode_of(dx)))

    def stage(x: np.ndarray, u: np.ndarray, M: np.ndarray) -> float:
        xu = np.concatenate([x - x_eq, u - u_eq])
        return float(xu @ M @ xu)

    def events():
        evs = []
        for i, lim in limits.items():
            def ev(t, y, i=i, lim=lim):
                return lim - abs(y[i] - x_eq[i])
            ev.terminal = True
            evs.append(ev)

        def big(t, y):
            return blowup - np.linalg.norm(y[:n] - x_eq)
        big.terminal = True
        evs.append(big)
        if time_budget is not None:
            def late(t, y):
                return time_budget - (time.perf_counter() - started)
            late.terminal = True
            evs.append(late)
        return evs

    started = time.perf_counter()
    ts, xs, us, modes = [], [], [], []
    blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]] = []  # sampled: (t, x, held u, mode)
    total = 0.0
    dsum = 0.0 if Wd is not None else None
    status = RUNNING
    t_end = t_final

    if period is None:
        nc = int(controller.n_states) if kind == DYNAMIC else 0
        xc0 = (np.asarray(controller.initial_state(x0 - x_eq), float).ravel() if kind == DYNAMIC
               else np.zeros(0))

        def control(t, x, xc):
            if kind == DYNAMIC:
                return saturate(u_eq + np.asarray(controller.output(xc, x - x_eq, t), float).ravel()), 0
            return u_of(x)

        def rhs(t, y):
            x, xc = y[:n], y[n:n + nc]
            u, md = control(t, x, xc)
            dy = np.empty(n + nc + 1)
            dy[:n] = f(x, u, md, t)
            if nc:
                dy[n:n + nc] = controller.derivative(xc, x - x_eq, t)
            dy[-1] = 0.0 if W is None else stage(x, u, W[md if len(W) > 1 else 0])
            return dy

        t_eval = np.linspace(0.0, t_final, n_points)
        max_step = np.inf if disturbance is None else DISTURBANCE_MAX_STEP
        sol = solve_ivp(rhs, (0.0, t_final), np.concatenate([x0, xc0, [0.0]]), method=method, rtol=rtol,
                        atol=atol, t_eval=t_eval, events=events(), max_step=max_step)
        if sol.status == -1:
            raise SolverError(f"ODE integration failed: {sol.message}")
        for k, tk in enumerate(sol.t):
            u, md = control(tk, sol.y[:n, k], sol.y[n:n + nc, k])
            ts.append(tk)
            xs.append(sol.y[:n, k])
            us.append(u)
            modes.append(md)
        total = float(sol.y[-1, -1])
        t_end = float(sol.t[-1])
        if sol.status == 1:
            which = next(i for i, e in enumerate(sol.t_events) if len(e))
            y_ev = sol.y_events[which][0]
            total = float(y_ev[-1])
            t_end = float(sol.t_events[which][0])
            u, md = control(t_end, y_ev[:n], y_ev[n:n + nc])
            ts.append(t_end)
            xs.append(y_ev[:n])
            us.append(u)
            modes.append(md)
            status = FELL if which < len(limits) else (DIVERGED if which == len(limits) else TIMEOUT)
    else:
        steps = int(round(t_final / period))
        steps = max(steps, 1)
        x = x0.copy()
        if kind == SAMPLED_MEMORY:
            meas0 = x if noise is None else x + noise * rng.standard_normal(n)
            controller.reset(meas0 - x_eq)
        max_step = np.inf if disturbance is None else DISTURBANCE_MAX_STEP
        offsets = np.linspace(0.0, period, points_per_period + 1)
        # a linear plant is propagated exactly over each held period; a nonlinear one by fixed-step
        # RK4 where its error estimate meets the ODE tolerances; solve_ivp otherwise, and for a
        # period in which an event (angle limit, divergence) may occur, to locate it
        held = None
        if disturbance is None and isinstance(plant, (LinearModel, SwitchedModel)):
            held = _HeldLinear(plant, period, points_per_period, W, x_eq, u_eq)
        fixed = disturbance is None and held is None
        rk4 = _RK4Hold(period, points_per_period, rtol, atol) if fixed else None
        rk_wait, rk_skip = 0, 0

        def crossed(X: np.ndarray) -> bool:
            """Whether an event function of :func:`events` reaches zero at a point of ``X`` (or NaN)."""
            D = X - x_eq
            if not np.abs(D).max() < blowup / np.sqrt(n):  # then the norm may reach the bound (or NaN)
                if not np.all(np.isfinite(D)) or np.linalg.norm(D, axis=1).max() >= blowup:
                    return True
            return any(np.abs(D[:, i]).max() >= lim for i, lim in limits.items())

        for k in range(steps):
            tk = k * period
            if time_budget is not None and time.perf_counter() - started > time_budget:
                status, t_end = TIMEOUT, tk
                break
            meas = x if noise is None else x + noise * rng.standard_normal(n)
            u, md = u_of(meas)
            if Wd is not None:
                dsum += stage(x, u, Wd[md if len(Wd) > 1 else 0])
            w_index = None if W is None else (md if len(W) > 1 else 0)
            Wk = None if W is None else W[w_index]
            step = None
            if held is not None:
                step = held.step(x, u, md, w_index)
            elif fixed and rk_wait == 0:
                step = rk4.step(lambda xx, u=u, md=md: np.asarray(fs(xx, u, md), float), x, u - u_eq, x_eq, Wk)
                if step is None:  # the estimate failed: the period is too long for fixed steps here
                    rk_skip = min(2 * rk_skip + 1, RK4_MAX_SKIP)
                    rk_wait = rk_skip
                else:
                    rk_skip = 0
            elif fixed:
                rk_wait -= 1
            if step is not None and not crossed(step[0][1:]):
                Xs, c = step
                blocks.append((tk + offsets[:-1], Xs[:-1], u, md))
                total += c
                x = Xs[-1].copy()
                continue

            def rhs(t, y, u=u, Wk=Wk, md=md):
                xx = y[:n]
                dy = np.empty(n + 1)
                dy[:n] = f(xx, u, md, t)
                dy[n] = 0.0 if Wk is None else stage(xx, u, Wk)
                return dy

            sub = np.linspace(tk, tk + period, points_per_period + 1)
            sol = solve_ivp(rhs, (tk, tk + period), np.concatenate([x, [0.0]]), method=method, rtol=rtol,
                            atol=atol, t_eval=sub, events=events(), max_step=max_step)
            if sol.status == 1:
                which = next(i for i, e in enumerate(sol.t_events) if len(e))
                y_ev = sol.y_events[which][0]
                t_ev = float(sol.t_events[which][0])
                blocks.append((np.append(sol.t, t_ev), np.vstack([sol.y[:n].T, y_ev[:n]]), u, md))
                total += float(y_ev[n])
                t_end = t_ev
                status = FELL if which < len(limits) else (DIVERGED if which == len(limits) else TIMEOUT)
                break
            if sol.status != 0:
                raise SolverError(f"ODE integration failed at t = {tk:g} s: {sol.message}")
            blocks.append((sol.t[:-1], sol.y[:n, :-1].T, u, md))
            total += float(sol.y[n, -1])
            x = sol.y[:n, -1].copy()
        else:
            if kind == SAMPLED_MEMORY:  # no extra step: the controller's memory is not advanced
                md = 0
            else:
                u, md = u_of(x)
            blocks.append((np.array([steps * period]), x[None], u, md))
            t_end = steps * period
    if blocks:
        counts = [len(b[0]) for b in blocks]
        ts = np.concatenate([b[0] for b in blocks])
        xs = np.concatenate([b[1] for b in blocks])
        us = np.repeat(np.array([np.asarray(b[2], float).reshape(m) for b in blocks]).reshape(len(blocks), m),
                       counts, axis=0)
        modes = np.repeat(np.array([b[3] for b in blocks], int), counts)
    X = np.array(xs).reshape(len(xs), n)
    mode_arr = np.array(modes, int)
    U = np.array(us).reshape(len(us), m)
    if status == RUNNING:
        dev = np.linalg.norm(X - x_eq, axis=1)
        if dev.max() == 0 or dev[-1] <= converge_tol * dev.max():
            status = CONVERGED
        else:
            if isinstance(plant, (LinearModel, SwitchedModel)):  # x' = A_i x + B_i u, mode by mode
                As, Bs = _mode_matrices(plant)
                which = mode_arr if len(As) > 1 else np.zeros(len(X), int)
                rate = np.empty(len(X))
                for i in np.unique(which):
                    on = which == i
                    rate[on] = np.linalg.norm(X[on] @ As[i].T + U[on] @ Bs[i].T, axis=1)
            else:
                rate = np.array([np.linalg.norm(f0(X[k], U[k], mode_arr[k])) for k in range(len(X))])
            if rate[-1] <= converge_tol * rate.max():
                status = SETTLED
    sample_modes = mode_arr if period is None else mode_arr[:: points_per_period]
    switches = int(np.count_nonzero(np.diff(sample_modes))) if sample_modes.size > 1 else 0
    return Trajectory(
        t=np.asarray(ts, float), x=X, u=U, mode=mode_arr, cost=total * w_scale,
        sampled_cost=dsum, switches=switches, status=status, t_end=t_end, x_eq=x_eq, saturated=clipped[0],
    )


def simulate_discrete(
    model: LinearModel | SwitchedModel,
    controller,
    x0: np.ndarray,
    *,
    steps: int,
    cost: QuadraticCost | Sequence[QuadraticCost] | None = None,
    saturation: float | None = None,
    noise_std: np.ndarray | float | None = None,
    seed: int = 0,
    converge_tol: float = 1e-3,
    time_budget: float | None = None,
) -> Trajectory:
    """Step a discrete-time plant ``x[k+1] = A_i x[k] + B_i u[k]`` under state feedback.

    For a plant given in discrete time (no continuous model behind it).  The mode ``i`` of
    a switched model is the controller's ``mode(x[k])`` (0 for one plant); ``cost`` (one per
    mode, or one) is summed over the steps, so ``Trajectory.cost`` and
    ``Trajectory.sampled_cost`` are that sum.  Times are ``k`` times the model's step.

    Parameters
    ----------
    model : LinearModel or SwitchedModel
        Discrete-time.
    controller : controller object
        ``controller(x) -> u`` (and ``mode(x)`` when switched), or one with memory: ``reset(x0)``
        once, ``step(x) -> u`` per step (its ``last_mode`` is the mode).
    steps : int
        Number of steps.
    saturation, noise_std, seed, converge_tol, time_budget
        As :func:`simulate`.
    """
    if not model.is_discrete:
        raise ArgumentError("expected a discrete-time model (simulate a continuous one with simulate)",
                            argument="model")
    if isinstance(model, SwitchedModel):
        As, Bs = np.stack(model.A), np.stack(model.B)
    else:
        As, Bs = np.asarray(model.A)[None], np.asarray(model.B)[None]
    n, m = As.shape[1], Bs.shape[2]
    x = np.asarray(x0, float).copy()
    Wd = _per_mode_weights(cost)
    memory = controller_kind(controller) == SAMPLED_MEMORY
    mode_of = getattr(controller, "mode", None)
    if memory:
        controller.reset(x)
    rng = np.random.default_rng(seed)
    noise = None
    if noise_std is not None and np.any(np.asarray(noise_std) > 0):
        noise = np.broadcast_to(np.asarray(noise_std, float), (n,))
    blowup = DIVERGENCE_BOUND * max(1.0, np.linalg.norm(x))
    started = time.perf_counter()
    xs, us, modes = [], [], []
    total = 0.0
    clipped = False
    status = RUNNING
    k = 0
    for k in range(int(steps)):
        if time_budget is not None and time.perf_counter() - started > time_budget:
            status = TIMEOUT
            break
        meas = x if noise is None else x + noise * rng.standard_normal(n)
        u = np.asarray(controller.step(meas) if memory else controller(meas), float).ravel()
        if saturation is not None and np.any(np.abs(u) > saturation):
            clipped = True
            u = np.clip(u, -saturation, saturation)
        if memory:
            i = int(getattr(controller, "last_mode", None) or 0)
        else:
            i = 0 if mode_of is None else int(mode_of(meas))
        if Wd is not None:
            xu = np.concatenate([x, u])
            total += float(xu @ Wd[i if len(Wd) > 1 else 0] @ xu)
        xs.append(x)
        us.append(u)
        modes.append(i)
        x = As[i if len(As) > 1 else 0] @ x + Bs[i if len(Bs) > 1 else 0] @ u
        if not np.all(np.isfinite(x)) or np.linalg.norm(x) > blowup:
            status = DIVERGED
            break
    xs.append(x if np.all(np.isfinite(x)) else xs[-1])
    us.append(us[-1] if us else np.zeros(m))
    modes.append(modes[-1] if modes else 0)
    X = np.array(xs)
    dt = model.period
    if status == RUNNING:
        dev = np.linalg.norm(X, axis=1)
        status = CONVERGED if dev.max() == 0 or dev[-1] <= converge_tol * dev.max() else RUNNING
    mode_arr = np.array(modes, int)
    return Trajectory(t=dt * np.arange(len(X)), x=X, u=np.array(us).reshape(len(us), m), mode=mode_arr,
                      cost=total, sampled_cost=total if Wd is not None else None,
                      switches=int(np.count_nonzero(np.diff(mode_arr[:-1]))) if len(mode_arr) > 2 else 0,
                      status=status, t_end=dt * (len(X) - 1), x_eq=np.zeros(n), saturated=clipped)


class _HeldLinear:
    """Exact propagation of a continuous linear plant over one held period.

    With ``dx = x - x_eq`` and ``du = u - u_eq`` the plant is ``dx' = A dx + B du + c``,
    ``c = A x_eq + B u_eq`` (zero at an equilibrium); the constant is held like an extra input,
    so ``expm`` of the augmented matrix of :func:`synth.sampling.discretize` with period
    ``h = T / points_per_period`` gives the recorded points, and the exact sampled cost
    (:func:`synth.sampling.discretize_cost`) of period ``T`` the integral of ``z'z`` over the
    period.  The matrices are computed once per plant mode (and cost), on first use.

    Parameters
    ----------
    plant : LinearModel or SwitchedModel
        Continuous-time; the mode of a switched plant is the controller's.
    period : float
    points_per_period : int
    W : list of ndarray or None
        Running cost weights (one, or one per controller mode), already scaled.
    x_eq, u_eq : ndarray
    """

    def __init__(self, plant, period, points_per_period, W, x_eq, u_eq):
        switched = isinstance(plant, SwitchedModel)
        self.A = [np.asarray(A) for A in plant.A] if switched else [np.asarray(plant.A)]
        self.B = [np.asarray(B) for B in plant.B] if switched else [np.asarray(plant.B)]
        self.switched = switched
        self.period, self.points = float(period), int(points_per_period)
        self.W, self.x_eq, self.u_eq = W, x_eq, u_eq
        self.n = x_eq.size
        self.maps: dict[int, np.ndarray | None] = {}
        self.costs: dict[tuple[int, int], np.ndarray | None] = {}

    def _model(self, i: int) -> LinearModel:
        A, B = self.A[i], self.B[i]
        c = A @ self.x_eq + (B @ self.u_eq if B.shape[1] else 0.0)
        return LinearModel(A, np.hstack([B, c[:, None]]))

    def _map(self, i: int) -> np.ndarray | None:
        """``S`` with ``S[j] @ [dx; du; 1] = dx(j h)``, j = 0..points, or None if ``expm`` overflows."""
        if i not in self.maps:
            try:
                d = discretize(self._model(i), self.period / self.points)
            except ArgumentError:
                self.maps[i] = None
                return None
            n, k = self.n, d.B.shape[1]
            Phi = np.eye(n + k)
            Phi[:n, :n], Phi[:n, n:] = d.A, d.B
            S = np.empty((self.points + 1, n, n + k))
            P = np.eye(n + k)
            for j in range(self.points + 1):
                S[j] = P[:n]
                P = Phi @ P
            self.maps[i] = S.reshape((self.points + 1) * n, n + k)
        return self.maps[i]

    def _cost(self, i: int, w: int) -> np.ndarray | None:
        """The exact sampled cost of the period on ``[dx; du; 1]``."""
        if (i, w) not in self.costs:
            M = np.asarray(self.W[w])
            pad = np.zeros((M.shape[0] + 1, M.shape[0] + 1))
            pad[:-1, :-1] = M
            try:
                Wd = discretize_cost(self._model(i), QuadraticCost(pad, self.n), self.period).W
            except ArgumentError:
                Wd = None
            self.costs[(i, w)] = None if Wd is None else np.asarray(Wd)
        return self.costs[(i, w)]

    def step(self, x: np.ndarray, u: np.ndarray, mode: int, w: int | None):
        """``(X, cost)``: the points ``x(t_k + j h)``, j = 0..points, and the period's cost; or None."""
        i = mode if self.switched else 0
        S = self._map(i)
        Wd = None if w is None else self._cost(i, w)
        if S is None or (w is not None and Wd is None):
            return None
        v = np.concatenate([x - self.x_eq, u - self.u_eq, [1.0]])
        X = (S @ v).reshape(self.points + 1, self.n) + self.x_eq
        return X, (0.0 if w is None else float(v @ Wd @ v))


class _RK4Hold:
    """One held period of a nonlinear plant ``x' = F(x)`` by classical RK4, or ``None``.

    Two steps of ``T/2`` give the end point; one step of ``T`` from the same start is compared
    with them (step doubling), and the period is accepted only if the estimated error of the two
    half steps, ``|y_half - y_full| / 15``, is within ``atol + rtol |x|`` in every state and in
    the cost.  The recorded points between the samples come from the
    quintic Hermite interpolant of the three nodes (states and slopes at ``0, T/2, T``), accepted
    only if it agrees to the same tolerance with the quartic one that leaves out the slope at
    ``T/2`` (an estimate of the error of the quartic).  The running
    cost ``[dx; du]' W [dx; du]`` is integrated with the stages of the same steps.  Twelve
    evaluations of ``F`` per period; ``solve_ivp`` (DOP853 with dense output) takes about as many
    and a millisecond of overhead.

    Parameters
    ----------
    period : float
    points : int
        Recorded points per period (``x(t_k + j T / points)``, j = 0..points).
    rtol, atol : float
        The tolerances of the adaptive path.
    """

    def __init__(self, period: float, points: int, rtol: float, atol: float):
        self.T, self.points, self.rtol, self.atol = float(period), int(points), rtol, atol
        s = np.arange(1, self.points) / self.points         # interior points, in units of T
        nodes = np.array([0.0, 0.5, 1.0])
        # value of an interpolant = Wy @ [y0, y1, y2] + Wf @ [f0, f1, f2] (slopes times T)
        self.Wy5, self.Wf5 = self._hermite(nodes, nodes, s)
        self.Wy4, self.Wf4 = self._hermite(nodes, nodes[[0, 2]], s)
        self.Wf4 = np.insert(self.Wf4, 1, 0.0, axis=1)
        self.W5 = np.hstack([self.Wy5, self.T * self.Wf5])   # on the rows [y0, y1, y2, f0, f1, f2]
        self.W4 = np.hstack([self.Wy4, self.T * self.Wf4])
        # per-step cost weights of the stages: rows (half step 1, half step 2, whole step)
        self.WEIGHTS = np.kron(np.eye(3), np.array([[1.0], [2.0], [2.0], [1.0]]) / 6.0)

    @staticmethod
    def _hermite(values: np.ndarray, slopes: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Weights of the values at ``values`` and the slopes at ``slopes`` in the polynomial
        interpolant of them all, evaluated at ``s``."""
        k = values.size + slopes.size
        p = np.arange(k)
        V = np.vstack([values[:, None] ** p, p * slopes[:, None] ** np.maximum(p - 1, 0)])
        Wt = np.linalg.solve(V.T, (s[:, None] ** p).T).T    # (s ** p) @ inv(V)
        return Wt[:, : values.size], Wt[:, values.size:]

    def step(self, F, x: np.ndarray, du: np.ndarray, x_eq: np.ndarray, W: np.ndarray | None):
        """``(X, cost)``: the points ``x(t_k + j T / points)``, j = 0..points, and the cost; or None."""
        T, H = self.T, 0.5 * self.T
        n = x.size
        # rows: the stages of the two half steps and of the whole one (for the cost), then the
        # nodes x, y1, y2 and their slopes (for the interpolants)
        S = np.empty((12, n))
        N = np.empty((6, n))
        with np.errstate(all="ignore"):
            f0 = F(x)
            y1 = self._rk4(F, x, H, f0, S[0:4])
            f1 = F(y1)
            y2 = self._rk4(F, y1, H, f1, S[4:8])
            f2 = F(y2)
            yc = self._rk4(F, x, T, f0, S[8:12])
            N[0], N[1], N[2], N[3], N[4], N[5] = x, y1, y2, f0, f1, f2
            X5 = self.W5 @ N
            if W is None:
                cost = cost_c = 0.0
            else:
                Z = np.empty((12, n + du.size))
                Z[:, :n] = S - x_eq
                Z[:, n:] = du
                g = np.einsum("ki,ij,kj->k", Z, W, Z) @ self.WEIGHTS  # (half, half, whole)
                cost, cost_c = float(H * (g[0] + g[1])), float(T * g[2])
            # step doubling: the error of the two half steps is about (y2 - yc) / (2^4 - 1)
            tol = 15.0 * (self.atol + self.rtol * np.maximum(np.abs(x), np.abs(y2)))
            if not (np.all(np.abs(y2 - yc) <= tol) and abs(cost - cost_c) <= 15.0 * (self.atol + self.rtol * abs(cost))
                    and np.all(np.abs(X5 - self.W4 @ N) <= self.atol + self.rtol * np.abs(X5))
                    and np.isfinite(cost) and np.all(np.isfinite(y2))):
                return None  # (NaN fails the comparisons; infinity the last two tests)
        X = np.empty((self.points + 1, n))
        X[0], X[1:-1], X[-1] = x, X5, y2
        return X, cost

    @staticmethod
    def _rk4(F, x0, H, k1, stages):
        """One RK4 step of ``H`` from ``x0`` (slope ``k1`` there); the stage states go to ``stages``."""
        stages[0] = x0
        stages[1] = s = x0 + (0.5 * H) * k1
        k2 = F(s)
        stages[2] = s = x0 + (0.5 * H) * k2
        k3 = F(s)
        stages[3] = s = x0 + H * k3
        k4 = F(s)
        return x0 + (H / 6.0) * (k1 + k4 + 2.0 * (k2 + k3))


def _mode_matrices(plant: LinearModel | SwitchedModel) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` stacked by mode, shapes (N, n, n) and (N, n, m); N = 1 for a single plant."""
    if isinstance(plant, SwitchedModel):
        return np.stack(plant.A), np.stack(plant.B)
    return np.asarray(plant.A)[None], np.asarray(plant.B)[None]


def controller_kind(controller) -> str:
    """``"static"``, ``"sampled-memory"`` or ``"dynamic"`` (see :func:`simulate`)."""
    if all(hasattr(controller, a) for a in ("n_states", "initial_state", "output", "derivative")):
        return DYNAMIC
    if hasattr(controller, "reset") and hasattr(controller, "step"):
        return SAMPLED_MEMORY
    return STATIC


def _per_mode_weights(cost) -> list[np.ndarray] | None:
    if cost is None:
        return None
    if isinstance(cost, QuadraticCost):
        return [np.asarray(cost.W)]
    return [np.asarray(c.W) for c in cost]


#: The default horizon ends at most this many samples (sampled and discrete loops) or this many of
#: the fastest closed-loop time constants (continuous loops, what an adaptive solver must resolve).
HORIZON_MAX_STEPS = 100_000


def default_horizon(eigenvalues: np.ndarray, period: float | None, *, lo: float = 2.0,
                    hi: float | None = None) -> float:
    """A horizon long enough for the slowest closed-loop mode to decay by about ``e^-12``.

    It follows the decay rate: a discounted LQ loop at ``0.9487 I`` needs 228 samples, a slow
    chain thousands of seconds.  It is capped at :data:`HORIZON_MAX_STEPS` samples (or fastest
    time constants, in continuous time) so that a simulation stays bounded; ``hi`` caps it further.

    Parameters
    ----------
    eigenvalues : ndarray
        Closed-loop eigenvalues (s-plane, or z-plane when ``period`` is given).
    period : float or None
        The sample period (``None``: continuous time).
    lo, hi : float
        Shortest horizon, and an optional longest one [s].
    """
    ev = np.asarray(eigenvalues, complex)
    if period is None:
        rate = -np.max(ev.real)
        fastest = float(np.max(np.abs(ev))) if ev.size else 0.0
        cap = HORIZON_MAX_STEPS / fastest if np.isfinite(fastest) and fastest > 0 else 120.0
    else:
        mags = np.abs(ev)
        rate = -np.log(np.max(mags)) / period if np.max(mags) > 0 else np.inf
        cap = HORIZON_MAX_STEPS * period
    cap = max(lo, cap if hi is None else min(cap, hi))
    if not np.isfinite(rate):
        return lo
    if rate <= 0:
        return min(cap, 120.0) if hi is None else cap
    T = 12.0 / rate
    if period is not None:
        T = np.ceil(T / period) * period
    return float(np.clip(T, lo, cap))


def simulate_fast_hold(
    model: LinearModel | SwitchedModel,
    controller,
    x0: np.ndarray,
    *,
    t_final: float,
    hold: float,
    cost: QuadraticCost | Sequence[QuadraticCost] | None = None,
    converge_tol: float = 1e-3,
) -> Trajectory | list[Trajectory]:
    """A continuous-time state feedback on a linear plant, applied through a fast hold.

    The plant is propagated exactly over each hold interval (zero-order-hold
    matrices and the exact interval cost of :mod:`synth.sampling`), so the only
    approximation is the hold itself, of order ``hold``.  This is how a
    continuous switching rule ``argmin_i x' P_i x`` is simulated: the rule
    chatters (sliding modes), which an adaptive ODE solver resolves only with
    very small steps.

    Parameters
    ----------
    model : LinearModel or SwitchedModel
        Continuous-time; a switched plant follows the controller's mode (mode ``i`` of the
        rule drives the plant with ``(A_i, B_i)`` over the interval).
    controller : StateFeedback or SwitchedStateFeedback
    x0 : ndarray, shape (n,) or (b, n)
        One initial state, or a batch of ``b`` simulated together (then a
        list of trajectories is returned).
    """
    from synth.sampling import discretize, discretize_cost

    X0 = np.atleast_2d(np.asarray(x0, float))
    b, n = X0.shape
    d = discretize(model, hold)
    Ks = np.stack([np.asarray(K) for K in controller.gains])          # (N, m, n)
    N = Ks.shape[0]
    switched = isinstance(model, SwitchedModel)
    if switched:
        if model.modes != N:
            raise ArgumentError(f"expected a controller with one gain per mode ({model.modes}), found {N}",
                                argument="controller")
        Phi = np.stack(d.A) - np.einsum("kij,kjl->kil", np.stack(d.B), Ks)  # (N, n, n), mode k's own plant
    else:
        Phi = np.asarray(d.A)[None] - np.einsum("ij,kjl->kil", np.asarray(d.B), Ks)  # (N, n, n)
    Ps = (np.stack([np.asarray(P) for P in controller.lyapunov])
          if getattr(controller, "lyapunov", None) is not None else None)
    Ms = None
    if cost is not None:
        costs = [cost] if isinstance(cost, QuadraticCost) else list(cost)
        Ms = []
        for i in range(N):
            W = np.asarray(discretize_cost(model, costs[i if len(costs) > 1 else 0], hold,
                                           mode=i if switched else None).W)
            L = np.vstack([np.eye(n), -Ks[i]])
            Ms.append(L.T @ W @ L)
        Ms = np.stack(Ms)
    steps = max(int(round(t_final / hold)), 1)
    if steps * b * n > FAST_HOLD_MAX_VALUES:
        raise ArgumentError(f"expected a hold that keeps the run below {FAST_HOLD_MAX_VALUES:.0e} values, found "
                            f"{steps} steps of {hold:.3g} s for t_final = {t_final:g} s", argument="hold")
    X = np.zeros((steps + 1, b, n))
    modes = np.zeros((steps + 1, b), int)
    totals = np.zeros(b)
    x = X0.copy()
    # a run stops where its state leaves this bound (as simulate's "diverged"); the others go on
    bound = DIVERGENCE_BOUND * np.maximum(1.0, np.linalg.norm(X0, axis=1))
    last = np.full(b, steps)
    alive = np.ones(b, bool)
    bound2 = bound**2
    zero = np.zeros(b, int)
    everyone = True  # no run has stopped yet (the common case: plain updates, no masking)
    # One Python iteration per hold interval: the loop body is kept to a few numpy calls (the
    # error state is set once, the bound is tested on |x|^2, which is False for NaN and inf).
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(steps + 1):
            md = np.argmin(np.einsum("bi,kij,bj->bk", x, Ps, x), axis=1) if Ps is not None else zero
            X[k], modes[k] = x, md
            if k == steps:
                break
            if Ms is not None:
                inc = np.einsum("bi,bij,bj->b", x, Ms[md], x)
                totals += inc if everyone else np.where(alive, inc, 0.0)
            nxt = np.einsum("bij,bj->bi", Phi[md], x)
            blown = ~(np.einsum("bi,bi->b", nxt, nxt) <= bound2)
            if everyone and not blown.any():
                x = nxt
                continue
            blown &= alive
            last[blown] = k
            alive &= ~blown
            everyone = False
            x = np.where(alive[:, None], nxt, x)
            if not alive.any():
                break
    U = -np.einsum("tbij,tbj->tbi", Ks[modes], X)
    t = hold * np.arange(steps + 1)
    out = []
    for j in range(b):
        e = last[j] + 1
        dev = np.linalg.norm(X[:e, j], axis=1)
        if not alive[j]:
            status = DIVERGED
        elif dev.max() == 0 or dev[-1] <= converge_tol * dev.max():
            status = CONVERGED
        else:
            status = RUNNING
        out.append(Trajectory(t=t[:e], x=X[:e, j], u=U[:e, j], mode=modes[:e, j], cost=float(totals[j]),
                              sampled_cost=None, switches=int(np.count_nonzero(np.diff(modes[:e, j]))),
                              status=status, t_end=float(t[e - 1]), x_eq=np.zeros(n)))
    return out if np.ndim(x0) == 2 else out[0]
