"""The interconnection that runs a closed loop: plant, controller, saturation, disturbance and cost
wired together, continuously (the controller inside the vector field) or through a sampler and a
zero-order hold.

The plant is integrated by ``solve_ivp``; in a sampled loop a held period goes instead, where it
can, through the plant's cheaper propagation (:mod:`synth.simulate.hold`), and a period whose
recorded points reach an event is integrated by ``solve_ivp``, which locates it (an excursion past
a limit and back between two recorded points would go unseen, as between two steps of the adaptive
solver).  The running cost is integrated along with the state, so a simulated cost is an integral.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp

from synth import tolerances
from synth.errors import SolverError
from synth.linear import LinearModel, SwitchedModel
from synth.sampling import QuadraticCost
from synth.simulate.controller import ControllerSystem, controller_system
from synth.simulate.cost import StageCost
from synth.simulate.events import Termination, final_status
from synth.simulate.hold import CheckedRK4, ExactHold, ZeroOrderHold
from synth.simulate.plant import ContinuousPlant, continuous_plant
from synth.simulate.signals import InputDisturbance, MeasurementNoise, Saturation
from synth.simulate.trajectory import RUNNING, TIMEOUT, Recorder, Trajectory

#: The ODE method of ``solve_ivp``.
ODE_METHOD = "DOP853"
#: Largest ODE step when a disturbance acts, so that short pulses are not stepped over.
DISTURBANCE_MAX_STEP = 1e-3


@dataclass(frozen=True)
class Integrator:
    """``solve_ivp`` with the run's tolerances and largest step."""

    rtol: float
    atol: float
    max_step: float = np.inf

    def solve(self, rhs, span: tuple[float, float], y0: np.ndarray, t_eval: np.ndarray, events: list):
        return solve_ivp(rhs, span, y0, method=ODE_METHOD, rtol=self.rtol, atol=self.atol, t_eval=t_eval,
                         events=events, max_step=self.max_step)


@dataclass(eq=False)
class Interconnection:
    """Plant and controller around the operating point ``(x_eq, u_eq)``, with the loop's other blocks.

    The controller sees the deviation ``x - x_eq`` and returns ``du``; the plant receives
    ``saturation(u_eq + du)`` plus the disturbance.  A subclass runs it in time.

    Parameters
    ----------
    plant : ContinuousPlant
    controller : ControllerSystem
    x_eq, u_eq : ndarray
        The operating point.
    saturation : Saturation
    disturbance : InputDisturbance
    cost, sampled_cost : StageCost or None
        The running cost (integrated with the state) and the cost summed at the samples.
    stop : Termination
    integrator : Integrator
    converge_tol : float
        Of :func:`synth.simulate.events.final_status`.
    """

    plant: ContinuousPlant
    controller: ControllerSystem
    x_eq: np.ndarray
    u_eq: np.ndarray
    saturation: Saturation
    disturbance: InputDisturbance
    cost: StageCost | None
    sampled_cost: StageCost | None
    stop: Termination
    integrator: Integrator
    converge_tol: float

    def plant_derivative(self, x: np.ndarray, u: np.ndarray, mode: int, t: float) -> np.ndarray:
        return self.plant.derivative(x, self.disturbance(u, t), mode)

    def applied(self, output: tuple[np.ndarray, int]) -> tuple[np.ndarray, int]:
        """The input applied for a controller output ``(du, mode)``, and the mode."""
        du, mode = output
        return self.saturation(self.u_eq + du), mode

    def trajectory(self, rec: Recorder, total: float, dsum: float | None, status: str, t_end: float,
                   stride: int) -> Trajectory:
        """The run's result; switches are counted every ``stride`` recorded points (at the samples)."""
        t, x, u, modes = rec.arrays()
        if status == RUNNING:
            status = final_status(x, u, modes, self.x_eq, self.converge_tol, self.plant)
        sample_modes = modes[::stride]
        switches = int(np.count_nonzero(np.diff(sample_modes))) if sample_modes.size > 1 else 0
        scale = 1.0 if self.cost is None else self.cost.scale
        return Trajectory(t=t, x=x, u=u, mode=modes, cost=total * scale, sampled_cost=dsum, switches=switches,
                          status=status, t_end=t_end, x_eq=self.x_eq, saturated=self.saturation.clipped)


@dataclass(eq=False)
class ContinuousLoop(Interconnection):
    """The controller acts inside the vector field; its own states are integrated with the plant's."""

    def run(self, x0: np.ndarray, t_final: float, n_points: int) -> Trajectory:
        """Integrate from ``x0`` to ``t_final``, recording ``n_points`` evenly spaced points."""
        n, ctrl, x_eq = x0.size, self.controller, self.x_eq
        nc = ctrl.n_states

        def control(t, y):
            return self.applied(ctrl.output(t, y[:n] - x_eq, y[n:n + nc]))

        def rhs(t, y):
            x = y[:n]
            u, md = control(t, y)
            dy = np.empty(n + nc + 1)
            dy[:n] = self.plant_derivative(x, u, md, t)
            if nc:
                dy[n:n + nc] = ctrl.derivative(t, x - x_eq, y[n:n + nc])
            dy[-1] = 0.0 if self.cost is None else self.cost(x, u, md)
            return dy

        self.stop.start()
        y0 = np.concatenate([x0, ctrl.initial_state(x0 - x_eq), [0.0]])
        sol = self.integrator.solve(rhs, (0.0, t_final), y0, np.linspace(0.0, t_final, n_points), self.stop.events)
        if sol.status == -1:
            raise SolverError(f"ODE integration failed: {sol.message}")
        rec = Recorder(n, self.u_eq.size)
        for k, tk in enumerate(sol.t):
            rec.add(tk, sol.y[:n, k], *control(tk, sol.y[:, k]))
        total, t_end, status = float(sol.y[-1, -1]), float(sol.t[-1]), RUNNING
        if sol.status == 1:
            status, t_end, y_ev = self.stop.first_event(sol)
            total = float(y_ev[-1])
            rec.add(t_end, y_ev[:n], *control(t_end, y_ev))
        dsum = None if self.sampled_cost is None else 0.0
        return self.trajectory(rec, total, dsum, status, t_end, stride=1)


class Period(NamedTuple):
    """One held period: its recorded points, its cost, the next sample's state (None where an event
    stopped the run) and the event's status."""

    t: np.ndarray
    x: np.ndarray
    cost: float
    x_next: np.ndarray | None
    event: str | None = None


@dataclass(eq=False)
class SampledLoop(Interconnection):
    """The sampler measures at ``t_k = k T`` (with the noise), the controller's input is held until
    ``t_{k+1}``; each period is propagated by ``fast`` where it can, else by ``solve_ivp``."""

    hold: ZeroOrderHold
    noise: MeasurementNoise
    fast: ExactHold | CheckedRK4 | None

    def run(self, x0: np.ndarray, t_final: float) -> Trajectory:
        """Sample and hold from ``x0`` for ``round(t_final / T)`` periods (at least one)."""
        T, x, x_eq = self.hold.period, x0.copy(), self.x_eq
        steps = self.hold.steps(t_final)
        if self.controller.memory:
            self.controller.reset(self.noise.measure(x) - x_eq)
        self.stop.start()
        rec = Recorder(x.size, self.u_eq.size)
        total, dsum = 0.0, (None if self.sampled_cost is None else 0.0)
        status, t_end = RUNNING, t_final
        for k in range(steps):
            tk = k * T
            if self.stop.timed_out():
                status, t_end = TIMEOUT, tk
                break
            u, md = self.applied(self.controller.sample(self.noise.measure(x) - x_eq))
            if dsum is not None:
                dsum += self.sampled_cost(x, u, md)
            p = self.propagate(tk, x, u, md)
            rec.add(p.t, p.x, u, md)
            total += p.cost
            if p.event is not None:
                status, t_end = p.event, float(p.t[-1])
                break
            x = p.x_next
        else:
            if not self.controller.memory:  # (with memory: not advanced by an extra step; its last input holds)
                u, md = self.applied(self.controller.sample(x - x_eq))
            rec.add(steps * T, x, u, md)
            t_end = steps * T
        return self.trajectory(rec, total, dsum, status, t_end, stride=self.hold.points)

    def propagate(self, tk: float, x: np.ndarray, u: np.ndarray, mode: int) -> Period:
        """The period from ``x`` at ``tk`` under the held ``u``."""
        step = None if self.fast is None else self.fast.step(x, u, mode)
        if step is not None and not self.stop.crossed(step[0][1:]):
            X, c = step
            return Period(tk + self.hold.offsets[:-1], X[:-1], c, X[-1].copy())
        n, cost = x.size, self.cost

        def rhs(t, y):
            xx = y[:n]
            dy = np.empty(n + 1)
            dy[:n] = self.plant_derivative(xx, u, mode, t)
            dy[n] = 0.0 if cost is None else cost(xx, u, mode)
            return dy

        sol = self.integrator.solve(rhs, (tk, tk + self.hold.period), np.concatenate([x, [0.0]]),
                                    self.hold.times(tk), self.stop.events)
        if sol.status == 1:
            status, t_ev, y_ev = self.stop.first_event(sol)
            return Period(np.append(sol.t, t_ev), np.vstack([sol.y[:n].T, y_ev[:n]]), float(y_ev[n]), None, status)
        if sol.status != 0:
            raise SolverError(f"ODE integration failed at t = {tk:g} s: {sol.message}")
        return Period(sol.t[:-1], sol.y[:n, :-1].T, float(sol.y[n, -1]), sol.y[:n, -1].copy())


Costs = QuadraticCost | Sequence[QuadraticCost] | None


def simulate(plant: LinearModel | SwitchedModel | Callable[[np.ndarray, np.ndarray], np.ndarray], controller,
             x0: np.ndarray, *, t_final: float, period: float | None = None,
             disturbance: Callable[[float], np.ndarray] | None = None, n_inputs: int | None = None,
             x_eq: np.ndarray | None = None, u_eq: np.ndarray | None = None, cost: Costs = None,
             sampled_cost: Costs = None, saturation: float | None = None, noise_std: np.ndarray | float | None = None,
             seed: int = 0, angle_limits: dict[int, float] | None = None, converge_tol: float = 1e-3,
             rtol: float = tolerances.ODE_RTOL, atol: float = tolerances.ODE_ATOL, points_per_period: int = 4,
             n_points: int = 600, time_budget: float | None = None) -> Trajectory:
    """Simulate ``x' = f(x, u)`` under ``u = u_eq + controller(x - x_eq)``: the interconnection of the
    arguments' system objects, run continuously or sampled.

    Parameters
    ----------
    plant : LinearModel, SwitchedModel or callable
        Continuous-time linear model, switched model (mode ``i`` follows the controller's mode) or
        nonlinear vector field ``f(x, u)`` (:func:`synth.simulate.plant.continuous_plant`).
    controller : controller object or callable
        Run by the system object of its type (:mod:`synth.simulate.controller`): a static map
        ``du = c(dx)`` of ``dx = x - x_eq``, (switched) state feedback, a sampled controller with
        memory (``reset(dx0)`` once, ``step(dx)`` per sample; needs ``period``) or a continuous
        dynamic one (``period=None``).
    x0 : ndarray
        Initial state (absolute).
    t_final : float
        Horizon [s].
    period : float, optional
        Sample-and-hold period; ``None``: continuous feedback.
    disturbance : callable, optional
        ``d(t)``, added to the (saturated) input inside the plant; the cost weighs the controller's input.
    n_inputs : int, optional
        Number of inputs, when neither the plant, ``u_eq`` nor the controller tells it.
    x_eq, u_eq : ndarray, optional
        The operating point (default zero).
    cost, sampled_cost : QuadraticCost or sequence of QuadraticCost, optional
        Running cost integrated along the plant; cost summed over the samples.  A sequence holds
        one per controller mode.
    saturation : float, optional
        Every input entry is clipped to ``[-s, s]`` around zero (absolute input, e.g. volts).
    noise_std : float or ndarray, optional
        Standard deviation of Gaussian noise on each measured state (sampled loops), drawn from ``seed``.
    seed : int
    angle_limits : dict, optional
        ``{state index: limit}``: the run stops as ``"fell"`` when ``|x_i - x_eq_i|`` exceeds it.
    converge_tol : float
        ``"converged"`` when ``|x - x_eq|`` at the end is at most this times its peak; ``"settled"``
        when ``|f(x, u)|`` is.
    rtol, atol : float
        ODE tolerances (and those of the checked RK4 steps of a held nonlinear plant).
    points_per_period, n_points : int
        Recorded points per held period; of a continuous run.
    time_budget : float, optional
        Seconds of computation after which the run stops as ``"timeout"``; ``None``: no limit.
    """
    system, ctrl = continuous_plant(plant), controller_system(controller)
    ctrl.check(period)
    x0 = np.asarray(x0, float)
    x_eq = np.zeros(x0.size) if x_eq is None else np.asarray(x_eq, float)
    m = _n_inputs(n_inputs, system, u_eq, ctrl, x0.size)
    u_eq = np.zeros(m) if u_eq is None else np.atleast_1d(np.asarray(u_eq, float))
    noise = MeasurementNoise(noise_std, x0.size, seed)
    if noise.active and period is None:
        raise ValueError("measurement noise needs a sampled controller (give a period)")
    running = StageCost.running(cost, x_eq, u_eq)
    parts = dict(plant=system, controller=ctrl, x_eq=x_eq, u_eq=u_eq, saturation=Saturation(saturation),
                 disturbance=InputDisturbance(disturbance), cost=running,
                 sampled_cost=StageCost.sampled(sampled_cost, x_eq, u_eq),
                 stop=Termination(x0, x_eq, angle_limits, time_budget), converge_tol=converge_tol,
                 integrator=Integrator(rtol, atol, np.inf if disturbance is None else DISTURBANCE_MAX_STEP))
    if period is None:
        return ContinuousLoop(**parts).run(x0, t_final, n_points)
    hold = ZeroOrderHold(period, points_per_period)
    fast = None if disturbance is not None else system.held(hold, running, x_eq, u_eq, rtol=rtol, atol=atol)
    return SampledLoop(**parts, hold=hold, noise=noise, fast=fast).run(x0, t_final)


def _n_inputs(n_inputs: int | None, plant: ContinuousPlant, u_eq, ctrl: ControllerSystem, n: int) -> int:
    """The number of inputs: given, or the plant's, ``u_eq``'s, the controller's (in that order), else 1."""
    if n_inputs is not None:
        return int(n_inputs)
    if plant.n_inputs is not None:
        return plant.n_inputs
    if u_eq is not None:
        return np.atleast_1d(u_eq).size
    m = ctrl.n_inputs(n)
    return 1 if m is None else m


__all__ = ["DISTURBANCE_MAX_STEP", "ODE_METHOD", "ContinuousLoop", "Integrator", "Interconnection", "Period",
           "SampledLoop", "simulate"]
