"""The switching rule as coordinator of several plants on one channel (seed 002 section 4).

``M`` plants share one network channel (:mod:`synth.network`): at each sample the
coordinator picks the member that receives a fresh input, the others hold the
input they received last.  The augmented state ``xi = [x_1; ...; x_M; v_1(k-1); ...;
v_M(k-1)]`` makes this a discrete-time switched linear system with one mode per
member, ``xi_{k+1} = A_i xi_k + B_i w_k`` with the exact sampled cost of the period
``[xi; w]' W_i [xi; w]`` (factor ``(E_i, F_i)``), and seed 002 Theorem 3 applies to it
as it stands (G. S. Deaecto, M. Souza, J. C. Geromel, IEEE TAC 60(3), 2015): gains
``K_i`` and Lyapunov matrices ``P_i`` with a Metzler matrix ``Pi`` such that

    P_i > Acl_i' (sum_j pi_ji P_j) Acl_i + Ecl_i' Ecl_i,   Acl_i = A_i - B_i K_i,  Ecl_i = E_i - F_i K_i,

make the rule ``sigma(xi) = argmin_i xi' P_i xi``, ``w = -K_sigma xi``, stabilizing with
the cost from ``xi_0`` below ``min_i xi_0' P_i xi_0``.  :func:`network_h2` runs the
engine of :func:`synth.synthesis.lm_h2.lm_h2` on these per-mode data (the grid of
:mod:`synth.synthesis.grid` for two members, the search of
:mod:`synth.synthesis.search` for three or more, each point by coupled Riccati
equations with the SDP fallback) with the numerics the network needs:

* **The margin.**  No mode stabilizes alone (a member never served keeps its held
  input: an eigenvalue 1 no input reaches), so there is no single-mode closed loop
  to take the rate of the margin from (:func:`synth.problems.lmi_check.margin_rate`).
  The rate is the energy decay rate per step of the best round robin's closed
  loop, ``1 - rho(monodromy)^(2 / M)`` (:func:`margin_rate`), clipped like the
  single-plant rate; the margin ``delta = LM_MARGIN * rate`` then costs about
  ``1e-6`` relative of the guarantee, as on one plant.
* **The balancing.**  Each mode's SDP is solved in the coordinates of the round
  robin's cost-to-go at the phase where that member is served (:func:`balance`),
  the network's analogue of the single-mode Riccati solutions.
* **The singular P_i.**  In mode ``i`` the held input ``v_i(k-1)`` is overwritten:
  ``A_i`` and ``E_i`` vanish on it, so the tight (Riccati) ``P_i`` is singular along
  it and fails the check ``P_i > 0`` although every inequality holds.  The
  certificate is lifted (:func:`synth.synthesis.schedules.lift_certificate`, the
  kernels :meth:`~synth.network.NetworkModel.overwritten`): ``P_i + eps Z_i > 0``
  with the inequalities kept at half the margin, re-checkable by
  :func:`synth.problems.lmi_check.check_lm_h2_lmi` with the design's margin; the
  guarantee grows by ``eps xi_0' Z_i xi_0`` (recorded).

Alongside, the exact references of the same cost (:mod:`synth.synthesis.schedules`,
:func:`network_references`): every member on its own channel (a lower bound of any
shared-channel policy), the best round robin (every cyclic order up to
``ROUND_ROBIN_EXACT`` members, a budgeted local search above), the best periodic
schedule found (a budgeted enumeration by period, then the relaxed-DP sequence's
prefixes repeated; periodic Riccati, best start), the relaxed-DP coordinator (Zhang,
Hu, Abate 2009) with its own certified bound where it stays small, and the rollout
coordinator on the best periodic schedule (Antunes, Heemels 2014), certified at most
that schedule's cost from every state.  At ``Pi`` the cyclic permutation of the best
round robin the coupled Riccati equations are the periodic ones, and the design
evaluates that point (:func:`cyclic_metzler`, with a quarter of the margin) besides
the grid's or the search's best and keeps the better, so the guarantee never ends
above the round robin (up to the margin) whatever the search settled on; with one
mode per member the Metzler matrices at vertices are deterministic successor maps,
and a schedule in which a member is served twice per cycle (as the best periodic one
often is) is out of their reach: the guarantee is then the round robin's, and the
relaxed DP's virtual modes and the rollout's are what reach below.
"""

from __future__ import annotations

import builtins
import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from synth import parallel
from synth.certificates.lyapunov_metzler import LyapunovMetzlerCertificate, cyclic_metzler
from synth.certificates.network import Lift, NetworkCertificate, cycle_rate
from synth.certificates.riccati import single_mode_solution
from synth.controllers.network import NetworkCoordinator
from synth.errors import ArgumentError, SolverError
from synth.linear import LinearModel, sym
from synth.network import NetworkModel
from synth.problems import coupled_riccati as crmod
from synth.problems import lyapunov_metzler as lmp
from synth.problems.lmi_check import LMICheck, check_lm_h2_lmi
from synth.sampling import discretize
from synth.synthesis import grid as gridmod
from synth.synthesis import schedules as sc
from synth.synthesis import search as searchmod
from synth.synthesis.lm_h2 import check_period_resolves
from synth.synthesis.metzler import metzler_grid
from synth.synthesis.result import INFEASIBLE, OPTIMAL, Design

__all__ = ["NetworkH2Design", "NetworkReferences", "RolloutStarts", "balance", "block_model", "cyclic_metzler",
           "margin_rate", "network_h2", "network_references", "periodic_length", "random_starts", "rollout_starts",
           "sequence_seeds", "simulation_steps"]

#: What computed the design (Riccati evaluator / SDP evaluator).
RICCATI_SOLVER_NAME = ("coupled Riccati (numpy/scipy) on the networked model, lifted certificate{}; "
                       "references by periodic Riccati and relaxed DP")
SOLVER_NAME = "cvxpy/CLARABEL on the networked model; references by periodic Riccati and relaxed DP"
#: Candidates (least cost first) tried for the final certified design before giving up.
FINAL_CANDIDATES = 5
#: The best-periodic enumeration may reach periods up to this many times the number of members
#: (capped at synth.synthesis.schedules.MAX_PERIOD) ...
PERIODIC_LENGTH_FACTOR = 4
#: ... within this many schedules solved (its count budget; every schedule up to the period it
#: completes is considered, the seeds come on top).
PERIODIC_BUDGET = 300
#: Longest prefix of the relaxed-DP coordinator's sequence tried as a periodic schedule (:func:`sequence_seeds`).
SEED_PERIOD = 48
#: Rounds of rollout seeding (rollout on the best schedule so far, its sequence's prefixes as seeds)
#: when there is no relaxed-DP coordinator to take the seeds from.
SEED_ROUNDS = 3
#: Share of the design's margin the best order's cyclic permutation is solved with (checked with the
#: whole margin, of which the check asks a tenth; the lift keeps half: 1/8 > 1/10).
ORDER_MARGIN_SHARE = 0.25
#: Random initial states of the rollout's statistics, and their seed.
ROLLOUT_STARTS = 200
ROLLOUT_SEED = 20261221
#: Most random starts accepted.
MAX_STARTS = 100000
#: The lift keeps the inequalities at this share of the design's margin (the check asks for a tenth).
LIFT_SHARE = 0.5
#: Lifts tried in turn (:func:`synth.synthesis.schedules.lift_certificate`); the first whose ``P_i``
#: pass the check is kept.  The projector lift adds ``eps`` on the overwritten held inputs only, so
#: it leaves ``xi_0' P_i xi_0`` (no input held at the start) unchanged; the check's ``P_i > 0`` test
#: is Jacobi-scaled, so its small ``eps`` is enough there.  The Lyapunov lift (``auto``) is the
#: fallback; it adds ``eps xi_0' Z_i xi_0`` (IP02 next to a reaction wheel: 0.1 %).
LIFTS = ("projector", "auto")
#: Steps of the simulated coordinators (:func:`simulation_steps`): at least this many.
MIN_SIMULATION_STEPS = 200
#: ... and at most this many.
MAX_SIMULATION_STEPS = 20000


# --------------------------------------------------------------------------------------------
# References
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class RolloutStarts:
    """The rollout coordinator from random initial states (:func:`network_references`).

    Member states drawn from ``numpy.random.default_rng(seed)`` (standard normal, nothing
    held, ``|xi|`` scaled to ``|xi_0|``), run by :func:`synth.synthesis.schedules.simulate_rollout`.

    Attributes
    ----------
    count, seed : int
    worst_vs_base : float
        ``max`` over the starts of rollout cost / base schedule's cost (best phase) from the start:
        at most 1 (the certificate).
    median_vs_base : float
    below_base : int
        Starts where the rollout is strictly cheaper (``< 1 - 1e-9`` of the base).
    worst_vs_bound : float
        ``max`` of rollout cost / its certified bound ``Q(x)``: at most 1.
    max_tail : float
        Largest certified remainder ``Q(x_end)`` relative to a run's cost (the runs stop below
        :data:`synth.tolerances.ROLLOUT_TAIL`).
    """

    count: int
    seed: int
    worst_vs_base: float
    median_vs_base: float
    below_base: int
    worst_vs_bound: float
    max_tail: float


@dataclass(frozen=True, eq=False)
class NetworkReferences:
    """The exact reference costs of a network from ``xi_0`` (:func:`network_references`).

    Attributes
    ----------
    dedicated : DedicatedChannels
        Every member on its own channel: a lower bound of every shared-channel cost.
    round_robin : ScheduleSearch
        The best cyclic schedule (every member once per cycle), best start: every cyclic
        order up to :data:`synth.synthesis.schedules.ROUND_ROBIN_EXACT` members, a local
        search above (``method``, ``evaluated``).
    best_periodic : ScheduleSearch
        The best periodic schedule found: the enumeration by increasing period up to
        ``max_length`` within ``budget`` solves, then the seeds (the prefixes of the relaxed-DP
        coordinator's sequence from ``xi_0`` repeated, :func:`sequence_seeds`).
    max_length : int
        The longest period the enumeration may reach (:func:`periodic_length`).
    relaxed_dp : RelaxedDP
        The relaxed-DP coordinator and its certified bound (``relaxed_dp.bound``).
    relaxed_dp_simulated : SimulatedCoordinator or None
        Its closed loop from ``xi_0`` on the sampled model (exact sum of the costs).
    steps : int
        Steps of the runs from ``xi_0``.
    seconds : float
    budget : int
        The enumeration's count budget (schedules solved, :data:`PERIODIC_BUDGET`).
    rollout : Rollout or None
        The rollout coordinator on ``best_periodic`` (:func:`synth.synthesis.schedules.rollout`):
        certified by the base schedule's value function, ``rollout.bound <= best_periodic.cost``.
    rollout_simulated : SimulatedCoordinator or None
        Its closed loop from ``xi_0``, ``steps`` steps (exact sum).
    rollout_starts : RolloutStarts or None
    timings : dict
        Seconds per part (``round_robin``, ``best_periodic``, ``relaxed_dp``, ``rollout``).
    seed_source : {"relaxed DP", "rollout", "none"}
        Whose closed-loop sequence from ``xi_0`` gave the seeds of ``best_periodic``: the relaxed-DP
        coordinator's, or (when it stopped at a cap, uncertified) the rollout on the enumeration's best.
    """

    dedicated: sc.DedicatedChannels
    round_robin: sc.ScheduleSearch
    best_periodic: sc.ScheduleSearch
    max_length: int
    relaxed_dp: sc.RelaxedDP
    relaxed_dp_simulated: sc.SimulatedCoordinator | None
    steps: int
    seconds: float
    budget: int = 0
    rollout: sc.Rollout | None = None
    rollout_simulated: sc.SimulatedCoordinator | None = None
    rollout_starts: RolloutStarts | None = None
    timings: dict | None = None
    seed_source: str = "none"


def periodic_length(members: int, max_length: int | None = None) -> int:
    """The longest period of the best-periodic enumeration: ``max_length`` (``1..MAX_PERIOD``), or
    :data:`PERIODIC_LENGTH_FACTOR` ``M`` capped at :data:`synth.synthesis.schedules.MAX_PERIOD`
    (the count budget :data:`PERIODIC_BUDGET` usually stops the enumeration first)."""
    if max_length is not None:
        if (isinstance(max_length, bool) or not isinstance(max_length, (int, np.integer))
                or not 1 <= max_length <= sc.MAX_PERIOD):
            raise ArgumentError(f"expected an integer in 1..{sc.MAX_PERIOD} but found {max_length!r}",
                                argument="max_length")
        return int(max_length)
    return min(PERIODIC_LENGTH_FACTOR * members, sc.MAX_PERIOD)


def simulation_steps(round_robin: sc.ScheduleSearch) -> int:
    """Steps for a simulated coordinator: four times those in which the round robin's closed loop
    decays by ``1e-10``, within [:data:`MIN_SIMULATION_STEPS`, :data:`MAX_SIMULATION_STEPS`]."""
    sol = round_robin.solution
    if sol is None or not 0 < sol.monodromy_radius < 1:
        return MIN_SIMULATION_STEPS
    per_cycle = math.log(1e-10) / math.log(sol.monodromy_radius)
    steps = 4 * math.ceil(per_cycle * len(sol.schedule))
    return int(min(MAX_SIMULATION_STEPS, max(MIN_SIMULATION_STEPS, steps)))


def sequence_seeds(modes, members: int) -> list[tuple[int, ...]]:
    """Periodic schedules from a coordinator's closed-loop sequence: its first ``p`` slots repeated, for
    ``p = M .. SEED_PERIOD`` (the relaxed-DP coordinator's transient holds the schedules that serve a
    member twice in a row or skip one: on the IP02 trio its first 45 slots repeated cost 0.4012121,
    below every schedule of period <= 6 and the relaxed DP's own bound)."""
    seq = [int(i) for i in modes]
    return [tuple(seq[:p]) for p in range(members, min(SEED_PERIOD, len(seq)) + 1)]


def random_starts(net: NetworkModel, count: int, seed: int) -> np.ndarray:
    """``count`` augmented states: member states from ``default_rng(seed)`` (standard normal), nothing held,
    each scaled to ``|xi_0|`` (as verify's random-start row draws them)."""
    rng = np.random.default_rng(seed)
    scale = float(np.linalg.norm(net.x0)) or 1.0
    out = []
    for _ in range(count):
        x = net.augment([rng.standard_normal(m.n) for m in net.members])
        out.append(x * scale / np.linalg.norm(x))
    return np.array(out).reshape(count, net.n)


def rollout_starts(net: NetworkModel, ro: sc.Rollout, steps: int, count: int = 200,
                   seed: int = 0) -> RolloutStarts:
    """The rollout from ``count`` random starts (:func:`random_starts`), against its base and its bound."""
    X = random_starts(net, count, seed)
    runs = sc.simulate_rollout(net.A, net.B, net.costs, ro, X, max_steps=max(steps, MAX_SIMULATION_STEPS))
    vs_base = runs.costs / runs.base
    return RolloutStarts(count, seed, float(vs_base.max()), float(np.median(vs_base)),
                         int(np.sum(vs_base < 1 - 1e-9)), float((runs.costs / runs.bounds).max()),
                         float((runs.tails / np.maximum(runs.costs, 1e-300)).max()))


def network_references(net: NetworkModel, *, max_length: int | None = None, budget: int | None = None,
                       starts: int | None = None) -> NetworkReferences:
    """Dedicated channels, best round robin, best periodic schedule, relaxed DP and rollout of ``net``
    from ``net.x0``.

    One :class:`~synth.synthesis.schedules.SolutionCache` serves every search (each schedule is
    solved once).  Order: the round robin; the enumeration of periodic schedules (``max_length``,
    ``budget``); the relaxed DP guided by its best; the best periodic schedule again with the
    relaxed-DP sequence's prefixes as seeds (:func:`sequence_seeds`); the rollout on that schedule,
    simulated from ``xi_0`` and from ``starts`` random states (:func:`rollout_starts`).

    Parameters
    ----------
    net : NetworkModel
    max_length : int, optional
        Longest period of the enumeration (default :func:`periodic_length`).
    budget : int, optional
        Schedules the enumeration may solve (default :data:`PERIODIC_BUDGET`).
    starts : int, optional
        Random starts of the rollout (default :data:`ROLLOUT_STARTS`; 0: none).

    Raises
    ------
    ArgumentError
        A member without a stabilizing sampled LQR solution (the dedicated-channel bound),
        a bad ``max_length``, ``budget`` or ``starts``.
    """
    t0 = time.perf_counter()
    if not isinstance(net, NetworkModel):
        raise ArgumentError(f"expected a NetworkModel but found {type(net).__name__}", argument="network")
    L = periodic_length(net.modes, max_length)
    budget = PERIODIC_BUDGET if budget is None else budget
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or not 1 <= budget <= sc.MAX_BUDGET:
        raise ArgumentError(f"expected an integer in 1..{sc.MAX_BUDGET} but found {budget!r}", argument="budget")
    starts = ROLLOUT_STARTS if starts is None else starts
    if isinstance(starts, bool) or not isinstance(starts, (int, np.integer)) or not 0 <= starts <= MAX_STARTS:
        raise ArgumentError(f"expected an integer in 0..{MAX_STARTS} but found {starts!r}", argument="starts")
    timings: dict[str, float] = {}
    ded = sc.dedicated_channels(net.sampled, net.member_costs, [m.deviation for m in net.members])
    cache = sc.SolutionCache(net.A, net.B, net.costs)
    t = time.perf_counter()
    rr = sc.best_round_robin(net.A, net.B, net.costs, net.x0, cache=cache)
    timings["round_robin"] = time.perf_counter() - t
    t = time.perf_counter()
    req = sc.required_members(net.sampled, net.member_costs)
    enum = sc.best_periodic(net.A, net.B, net.costs, net.x0, max_length=L, budget=int(budget), required=req,
                            cache=cache)
    timings["best_periodic"] = time.perf_counter() - t
    t = time.perf_counter()
    guides = () if enum.schedule is None else (enum.schedule,)
    dp = sc.relaxed_dp(net.A, net.B, net.costs, net.x0, guides=guides)
    steps = simulation_steps(rr)
    sim = None
    cert = dp.certificate
    if cert is not None and cert.lyapunov:
        sim = sc.simulate_coordinator(net.A, net.B, net.costs, cert.lyapunov, cert.modes, cert.gains, net.x0,
                                      steps=steps)
    timings["relaxed_dp"] = time.perf_counter() - t
    t = time.perf_counter()
    seeds, source = [], "none"
    if sim is not None:
        seeds, source = sequence_seeds(sim.modes, net.modes), "relaxed DP"
    elif enum.solution is not None or rr.solution is not None:
        # no relaxed-DP coordinator (it stopped at a cap): the rollout on the better of the enumeration's
        # best and the round robin instead
        base = enum.solution if enum.solution is not None and enum.cost <= rr.cost else rr.solution
        first = sc.rollout(net.A, net.B, net.costs, base, net.x0)
        run = sc.simulate_coordinator(net.A, net.B, net.costs, first.lyapunov, first.modes, first.gains, net.x0,
                                      steps=min(steps, SEED_PERIOD))
        seeds, source = sequence_seeds(run.modes, net.modes), "rollout"
    # the round robin is a seed too: the best periodic schedule found is never above it
    seeds = ([] if rr.schedule is None else [rr.schedule]) + seeds
    bp = sc.best_periodic(net.A, net.B, net.costs, net.x0, max_length=L, budget=int(budget), required=req,
                          seeds=seeds, cache=cache)
    for _ in range(SEED_ROUNDS if source == "rollout" else 0):
        # the rollout on the improved schedule, and its sequence's prefixes, while that improves it
        first = sc.rollout(net.A, net.B, net.costs, bp.solution, net.x0)
        run = sc.simulate_coordinator(net.A, net.B, net.costs, first.lyapunov, first.modes, first.gains, net.x0,
                                      steps=min(steps, SEED_PERIOD))
        seeds = seeds + [s for s in sequence_seeds(run.modes, net.modes) if s not in seeds]
        again = sc.best_periodic(net.A, net.B, net.costs, net.x0, max_length=L, budget=int(budget), required=req,
                                 seeds=seeds, cache=cache)
        improved = again.cost < bp.cost * (1 - 1e-12)
        bp = again
        if not improved:
            break
    timings["best_periodic"] += time.perf_counter() - t
    t = time.perf_counter()
    ro = ro_sim = ro_starts = None
    if bp.solution is not None:
        ro = sc.rollout(net.A, net.B, net.costs, bp.solution, net.x0)
        ro_sim = sc.simulate_coordinator(net.A, net.B, net.costs, ro.lyapunov, ro.modes, ro.gains, net.x0,
                                         steps=steps)
        if starts:
            ro_starts = rollout_starts(net, ro, steps, int(starts), ROLLOUT_SEED)
    timings["rollout"] = time.perf_counter() - t
    return NetworkReferences(ded, rr, bp, L, dp, sim, steps, time.perf_counter() - t0, int(budget), ro, ro_sim,
                             ro_starts, timings, source)


def margin_rate(round_robin: sc.ScheduleSearch) -> float:
    """Energy decay rate per step of the best round robin's closed loop, ``1 - rho^(2/L)`` with
    ``rho`` its monodromy radius over the ``L`` steps of a cycle, clipped to
    ``[LM_RATE_FLOOR, 1]`` as :func:`synth.problems.lmi_check.margin_rate` clips the
    single-mode rate (``1`` when no round robin stabilizes)."""
    sol = round_robin.solution
    if sol is None:
        return 1.0
    return cycle_rate(sol.monodromy_radius, len(sol.schedule))


def balance(net: NetworkModel, round_robin: sc.ScheduleSearch) -> list[np.ndarray] | None:
    """Per mode ``i``, the best round robin's cost-to-go at the phase that serves member ``i``
    (the coordinates each mode's SDP is solved in; ``None`` when no round robin stabilizes)."""
    sol = round_robin.solution
    if sol is None:
        return None
    out: list[np.ndarray] = [np.zeros((net.n, net.n))] * net.modes
    for ph, i in enumerate(sol.schedule):
        out[i] = sol.P[ph]
    return out


def block_model(net: NetworkModel) -> LinearModel:
    """The members' continuous models side by side (block-diagonal ``A``, ``B``), states and inputs
    named ``"<member>: <name>"``."""
    import scipy.linalg

    names, inputs = [], []
    for m, mem in enumerate(net.members):
        label = mem.name or f"member {m + 1}"
        names += [f"{label}: {s}" for s in (mem.model.state_names or [f"x{k + 1}" for k in range(mem.n)])]
        inputs += [f"{label}: {s}" for s in (mem.model.input_names or [f"u{k + 1}" for k in range(mem.q)])]
    return LinearModel(scipy.linalg.block_diag(*[m.model.A for m in net.members]),
                       scipy.linalg.block_diag(*[m.model.B for m in net.members]), None, tuple(names), tuple(inputs))


# --------------------------------------------------------------------------------------------
# The design
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False, kw_only=True)
class NetworkH2Design(Design):
    """A Lyapunov-Metzler coordinator of a network (:func:`network_h2`).

    ``model`` is the members' continuous models side by side (:func:`block_model`),
    ``design_model`` its exact discretization (every member on its own channel); the
    design itself runs on ``network`` (one mode per member).  ``x0`` is ``xi_0``.

    Attributes
    ----------
    network : NetworkModel
    references : NetworkReferences
    per_mode : tuple of (float or None)
        Single-mode H2 cost of each mode (one member served for ever): ``None`` (no
        stabilizing solution) unless every other member is stable and unweighted.
    metzler : ndarray or None
        The chosen ``Pi``.
    grid, search
        The evaluated grid or search (one of them).
    formulation, evaluator : str
    margin, margin_rate : float
        ``delta`` and the round robin's rate it is relative to (:func:`margin_rate`).
    check : LMICheck or None
        The a-posteriori check of the chosen (lifted) ``P_i``, ``K_i`` with the margin.
    lift : LiftedCertificate or None
        The lift of the Riccati ``P_i`` (``None`` when the SDP produced ``P_i > 0``).
    unlifted_guaranteed : float or None
        ``min_i xi_0' P_i xi_0`` before the lift (the coupled Riccati infimum).
    best_evaluator : {"riccati", "sdp"} or None
    cross_check : dict or None
        The SDP of the objective mode at the chosen point (recorded, not used).
    objective_mode, objective_value
    mode_radius : tuple of float
        Spectral radius of each mode's closed loop ``A_i - B_i K_i`` (``>= 1``: no mode
        stabilizes alone).
    simulated : SimulatedCoordinator or None
        The coordinator's closed loop from ``xi_0`` on the sampled model, ``steps`` steps.
    steps : int
    solver_path : str
    total_time : float
    chosen : {"grid", "search", "round robin order"}
        Where the chosen ``Pi`` came from: the grid's or the search's best certified point, or
        the cyclic permutation of the best round robin's order (:func:`cyclic_metzler`), which
        is evaluated in every design and kept when its guarantee is lower.
    order_guaranteed : float or None
        The certified guarantee at that cyclic permutation (``None``: not certified).
    certificate : NetworkCertificate or None
        What the design certifies (:mod:`synth.certificates.network`; ``None`` when infeasible): the
        Lyapunov-Metzler certificate of the lifted ``P_i`` and the lift's record; it writes the
        artifact's ``certificates`` entry and re-checks itself against the network's modes.
    """

    network: NetworkModel
    references: NetworkReferences
    per_mode: tuple[float | None, ...]
    metzler: np.ndarray | None
    grid: gridmod.GridResult | None
    search: searchmod.SearchResult | None
    formulation: str
    evaluator: str
    margin: float
    margin_rate: float
    check: LMICheck | None = None
    lift: sc.LiftedCertificate | None = None
    unlifted_guaranteed: float | None = None
    best_evaluator: str | None = None
    cross_check: dict | None = None
    objective_mode: int | None = None
    objective_value: float | None = None
    mode_radius: tuple[float, ...] = ()
    simulated: sc.SimulatedCoordinator | None = None
    steps: int = 0
    solver_path: str = "direct"
    total_time: float = 0.0
    chosen: str = ""
    order_guaranteed: float | None = None
    certificate: NetworkCertificate | None = None


def network_h2(
    net: NetworkModel,
    *,
    step: float | None = None,
    search: searchmod.SearchOptions | None = None,
    evaluator: str | None = None,
    formulation: str = "compact",
    max_length: int | None = None,
    periodic_budget: int | None = None,
    cross_check: bool = False,
    execution: parallel.Execution | None = None,
) -> NetworkH2Design:
    """The Lyapunov-Metzler coordinator of a network, with its references (module docstring).

    Implements seed 002 Theorem 3 (eqs. (73)-(76)) on the networked model of
    :func:`synth.network.network_model` (Deaecto, Souza, Geromel 2015, section V),
    one mode per member, the Metzler matrix from a grid (``step``; two members) or a
    search (``search``; the default for three members or more).

    Parameters
    ----------
    net : NetworkModel
        From :func:`synth.network.network_model`; ``net.x0`` is ``xi_0``.
    step : float, optional
        Grid step of the Metzler matrix entries, in ``(0, 1]``.
    search : SearchOptions, optional
    evaluator : {"riccati", "sdp"}, optional
        As :func:`synth.synthesis.lm_h2.lm_h2` (default ``"riccati"``).
    formulation : {"compact", "printed"}
        Of the SDPs.
    max_length : int, optional
        Longest period of the best-periodic reference (:func:`periodic_length`).
    periodic_budget : int, optional
        Schedules its enumeration may solve (default :data:`PERIODIC_BUDGET`).
    cross_check, execution
        As :func:`synth.synthesis.lm_h2.lm_h2`.

    Returns
    -------
    NetworkH2Design
        ``method="lm-h2"``; ``controller`` a :class:`~synth.controllers.network.NetworkCoordinator`;
        ``guaranteed = min_i xi_0' P_i xi_0`` of the lifted ``P_i``.

    Raises
    ------
    ArgumentError
        Not a network, both or (two members) neither of ``step`` and ``search``, bad
        options, a member without a stabilizing sampled LQR solution.
    SolverError
        Evaluated points exist but none could be certified again.
    """
    t_start = time.perf_counter()
    if not isinstance(net, NetworkModel):
        raise ArgumentError(f"expected a NetworkModel but found {type(net).__name__}", argument="network")
    if evaluator is None:
        evaluator = "riccati"
    if evaluator not in gridmod.EVALUATORS:
        raise ArgumentError(f"expected one of {gridmod.EVALUATORS}, found {evaluator!r}", argument="evaluator")
    if formulation not in ("compact", "printed"):
        raise ArgumentError(f"expected 'compact' or 'printed', found {formulation!r}", argument="formulation")
    N = net.modes
    if step is not None and search is not None:
        raise ArgumentError("expected a grid step or search options, not both", argument="search")
    if step is None and search is None:
        if N == 2:
            raise ArgumentError("expected a grid step or search options (two members have no default)",
                                argument="step")
        search = searchmod.SearchOptions()
    if search is not None:
        searchmod.check_options(search)
    # the grid (and its size cap) before the references, which take seconds to minutes on many members
    grid = metzler_grid(N, discrete=True, step=step) if search is None else None
    # a period no member's own sampled LQR loop resolves (as for one plant): refused before any work
    own = [single_mode_solution(Ad, c) for Ad, c in zip(net.sampled, net.member_costs)]
    check_period_resolves([(Ad.A, Ad.B, None if s is None else s[1]) for Ad, s in zip(net.sampled, own)],
                          net.period)
    refs = network_references(net, max_length=max_length, budget=periodic_budget)
    rate = margin_rate(refs.round_robin)
    data = lmp.lm_data(net.switched, None, list(net.factors), net.x0,
                       balance=balance(net, refs.round_robin), rate=rate)
    res = found = None
    if search is None:
        res = gridmod.solve_grid(data, grid, formulation=formulation, evaluator=evaluator, execution=execution)
        candidates = _grid_candidates(res)
        solver_path = res.solver_path
    else:
        found = searchmod.search_metzler(data, options=search, evaluator=evaluator, formulation=formulation,
                                         execution=execution)
        candidates = [found.evaluations[k] for k in found.ranked()]
        solver_path = found.solver_path
    model = block_model(net)
    per_mode = tuple(_single_mode(net, i) for i in range(N))
    steps = simulation_steps(refs.round_robin)
    common = {"method": "lm-h2", "model": model, "design_model": discretize(model, net.period), "x0": net.x0.copy(),
              "network": net, "references": refs, "per_mode": per_mode, "grid": res, "search": found,
              "formulation": formulation, "evaluator": evaluator, "margin": data.margin, "margin_rate": rate,
              "steps": steps,
              "solver": (RICCATI_SOLVER_NAME.format(", cross-checked by cvxpy/CLARABEL" if cross_check else "")
                         if evaluator == "riccati" else SOLVER_NAME)}
    final = None
    for ev in candidates[:FINAL_CANDIDATES]:
        final = _certified(net, data, formulation, ev, cross=cross_check and evaluator == "riccati")
        if final is not None:
            break
    # The best cyclic order is a candidate of every design: its cyclic permutation Pi makes the coupled
    # Riccati equations the periodic ones, so the guarantee there is the round robin's up to the margin
    # (a search may settle on a worse cyclic order: 4 carts at T = 0.05 s, 0.664438 against 0.663172).
    order_point = None
    Pi_rr = cyclic_metzler(refs.round_robin.schedule, N)
    # The point is solved with a share of the margin (ORDER_MARGIN_SHARE) and checked with the whole one:
    # the check asks for a tenth of it, and the guarantee there stays within 1e-6 of the round robin
    # (with the whole margin, 4 carts at T = 0.02 s: 1.015e-6 above it).
    # A share of the margin gives a smaller projector lift too, whose margin a badly conditioned network
    # resolves only to about 1e-8 (8 carts at T = 0.1 s: one mode's lifted margin came out 4e-9 against the
    # check's 1.9e-8, and the Lyapunov lift then cost 0.1 %): half and the whole margin are tried as well,
    # and the best certified guarantee kept (there: +1.5e-6 above the round robin at half the margin).
    for share in (ORDER_MARGIN_SHARE, 0.5, 1.0):
        if Pi_rr is None or data.rate is None:
            break
        data_o = dataclasses.replace(data, rate=share * data.rate)
        ev = gridmod.evaluate_point(data_o, formulation, evaluator, Pi_rr, start=_order_gains(refs.round_robin, N))
        if ev.status != gridmod.FEASIBLE:
            continue
        at = _certified(net, data_o, formulation, ev, cross=cross_check and evaluator == "riccati",
                        check_margin=data.margin)
        if at is None:
            continue
        if order_point is None or at["guaranteed"] < order_point:
            order_point = at["guaranteed"]
        if final is None or at["guaranteed"] < final["guaranteed"]:
            final = dict(at, chosen="round robin order")
        if at["lift"] is None or at["lift"].method == "projector":
            break  # the projector lift adds nothing at xi_0: the whole margin cannot do better
    if final is not None:
        final.setdefault("chosen", "grid" if search is None else "search")
        final["order_guaranteed"] = order_point
    if final is None:
        if candidates:
            raise SolverError(f"no evaluated Metzler matrix could be certified again by the a-posteriori check "
                              f"(tried the {min(len(candidates), FINAL_CANDIDATES)} best)")
        return NetworkH2Design(status=INFEASIBLE, controller=None, metzler=None, solver_path=solver_path,
                               total_time=time.perf_counter() - t_start, **common)
    ctrl = final.pop("controller")
    simulated = sc.simulate_coordinator(net.A, net.B, net.costs, ctrl.lyapunov, list(range(N)), ctrl.gains,
                                        net.x0, steps=steps)
    radius = tuple(float(np.abs(np.linalg.eigvals(net.A[i] - net.B[i] @ ctrl.gains[i])).max()) for i in range(N))
    return NetworkH2Design(status=OPTIMAL, controller=ctrl, mode_radius=radius, simulated=simulated,
                           solver_path=solver_path, total_time=time.perf_counter() - t_start,
                           certificate=_certificate(ctrl, final, margin=data.margin, margin_rate=rate),
                           **final, **common)


def _certificate(ctrl: NetworkCoordinator, final: dict, *, margin: float, margin_rate: float) -> NetworkCertificate:
    """The certificate of the chosen point ``final`` (:func:`_certified`) whose coordinator is ``ctrl``."""
    chk, lift = final["check"], final["lift"]
    switching = LyapunovMetzlerCertificate(
        gains=ctrl.gains, lyapunov=ctrl.lyapunov, metzler=final["metzler"], discrete=True, margin=margin,
        margin_rate=margin_rate, lmi_min_eig=chk.lmi_min_eig, lmi_margin=chk.lmi_margin,
        lyapunov_min_eig=chk.lyapunov_min_eig, passed=bool(chk.passed), objective_mode=final["objective_mode"],
        objective_value=final["objective_value"], evaluator=final["best_evaluator"],
        cross_check=final.get("cross_check"))
    return NetworkCertificate(switching, None if lift is None else Lift(
        method=lift.method, eps=lift.eps, margin_before=lift.margin_before, bound_increase=lift.bound_increase,
        unlifted_guaranteed=final["unlifted_guaranteed"]))


def _order_gains(rr: sc.ScheduleSearch, members: int) -> tuple[np.ndarray, ...] | None:
    """The round robin's optimal gain of each member's slot (Newton's start at its permutation)."""
    sol = rr.solution
    if sol is None:
        return None
    out: list[np.ndarray] = [None] * members  # type: ignore[list-item]
    for ph, i in enumerate(sol.schedule):
        out[i] = sol.K[ph]
    return tuple(out)


def _single_mode(net: NetworkModel, i: int) -> float | None:
    """``xi_0' P xi_0`` of mode ``i`` alone (member ``i`` served for ever), ``None`` without a
    stabilizing solution (the usual case: the others' held inputs stay where they are)."""
    with np.errstate(all="ignore"):
        sol = single_mode_solution(net.switched.mode(i), net.costs[i])
    return None if sol is None else float(net.x0 @ sol[0] @ net.x0)


def _grid_candidates(res: gridmod.GridResult) -> list[gridmod.PointEvaluation]:
    """The grid's certified points as evaluations, least cost first."""
    order = [int(k) for k in np.argsort(np.where(np.isfinite(res.costs), res.costs, np.inf), kind="stable")
             if np.isfinite(res.costs[k])]
    return [gridmod.PointEvaluation(res.grid.points[k], res.mode_costs[k],
                                    res.status[k] if res.status is not None else gridmod.FEASIBLE,
                                    res.evaluated_by[k] if res.evaluated_by is not None else "sdp")
            for k in order]


def _certified(net: NetworkModel, data: lmp.LMData, formulation: str, ev: gridmod.PointEvaluation, *,
               cross: bool, check_margin: float | None = None) -> dict | None:
    """The design at one evaluated point, lifted where singular and certified by the P-form check with
    the design's margin (``check_margin``, default ``data.margin``), or ``None`` (module docstring)."""
    Pi = np.asarray(ev.metzler, float)
    N = net.modes
    A, B = np.stack(net.A), np.stack(net.B)
    factors = [(np.asarray(E, float), np.asarray(F, float)) for E, F in net.factors]
    x0 = data.x0

    def check(gains, lyap) -> LMICheck:
        return check_lm_h2_lmi(A, B, factors, gains, lyap, Pi, discrete=True, x0=x0,
                               margin=data.margin if check_margin is None else check_margin)

    if ev.evaluator == "riccati":
        r = gridmod.riccati_problem(data).solve(Pi, x0=x0, start=ev.gains or None)
        if r.status == crmod.FEASIBLE:
            P = [sym(X) for X in r.P]
            K = [np.asarray(G, float) for G in r.K]
            kernels = [net.overwritten(i) for i in range(N)]
            for method in LIFTS:
                try:
                    lifted = sc.lift_certificate(A, B, factors, K, P, Pi, kernels=kernels, method=method,
                                                 target=LIFT_SHARE * data.margin, x0=x0)
                except ArgumentError:
                    continue
                chk = check(K, lifted.lyapunov)
                if chk.passed:
                    k = int(r.objective_mode)
                    out = {"controller": NetworkCoordinator(K, lifted.lyapunov, net.states, net.inputs),
                           "guaranteed": builtins.min(float(x0 @ X @ x0) for X in lifted.lyapunov),
                           "metzler": Pi.copy(), "check": chk, "lift": lifted,
                           "unlifted_guaranteed": float(r.guaranteed), "objective_mode": k,
                           "objective_value": float(r.costs[k]), "best_evaluator": "riccati"}
                    if cross:
                        out["cross_check"] = gridmod.sdp_cross_check(data, formulation, Pi, k,
                                                                     float(r.costs[k]))
                    return out
    k = ev.objective_mode
    if k is None:
        return None
    found = gridmod.sdp_design(data, formulation, Pi, k, check)
    if found is None:
        return None
    outc, gains, lyap, chk = found
    sol = outc.solution
    g = builtins.min(float(x0 @ X @ x0) for X in lyap)
    return {"controller": NetworkCoordinator(gains, lyap, net.states, net.inputs), "guaranteed": g,
            "metzler": Pi.copy(), "check": chk, "lift": None, "unlifted_guaranteed": g, "objective_mode": int(k),
            "objective_value": float(sol.cost), "best_evaluator": "sdp"}
