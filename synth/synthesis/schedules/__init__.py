"""Reference costs of a discrete-time switched linear system by Riccati recursions, no LMI.

The system is ``x_{k+1} = A_i x_k + B_i u_k`` with ``N`` modes ``i`` and the
stage cost ``[x; u]' W_i [x; u]`` of the mode used (a
:class:`~synth.sampling.QuadraticCost` per mode, its factor ``(E_i, F_i)``
with ``[E_i F_i]'[E_i F_i] = W_i``); gains follow ``u = -K x``.  Everything
works on these per-mode data, so it applies to any switched system; the
networked model of :mod:`synth.network` is the case at hand (``net.A``,
``net.B``, ``net.costs``, ``net.x0``).

* :func:`periodic_riccati`: the optimal gains and cost of a fixed periodic
  schedule (periodic Riccati equation);
* :func:`schedule_cost`: a finite prefix followed by a periodic schedule;
* :func:`best_round_robin`, :func:`best_periodic`: searches over schedules;
* :func:`dedicated_channels`: every member on its own channel, a lower bound;
* :func:`relaxed_dp`: the value function of the optimal switching sequence as a
  minimum of quadratic forms (relaxed dynamic programming), its state-feedback
  coordinator and a Lyapunov-Metzler certificate of its cost;
* :func:`certify_switching`, :func:`lift_certificate`: the certificate itself.
* :func:`rollout`, :func:`simulate_rollout`: the rollout coordinator of a periodic
  schedule, certified by the schedule's value function.

The Riccati step of mode ``i`` (cost-to-go ``P`` after the step)::

    rho_i(P) = Q_i + A_i'PA_i - (A_i'PB_i + N_i)(R_i + B_i'PB_i)^{-1}(B_i'PA_i + N_i'),
    K_i(P)   = (R_i + B_i'PB_i)^{-1}(B_i'PA_i + N_i'),
    rho_i(P) = (A_i - B_i K)' P (A_i - B_i K) + (E_i - F_i K)'(E_i - F_i K)  at K = K_i(P).

Every function needs ``R_i + B_i'PB_i > 0``, guaranteed by ``R_i > 0``.

The modules
-----------
* :mod:`~synth.synthesis.schedules.modes`: the per-mode data and the Riccati step;
* :mod:`~synth.synthesis.schedules.periodic`: :func:`periodic_riccati`, :func:`schedule_cost`;
* :mod:`~synth.synthesis.schedules.search`: :func:`best_round_robin`, :func:`best_periodic`, Lyndon words;
* :mod:`~synth.synthesis.schedules.dedicated`: :func:`dedicated_channels`;
* :mod:`~synth.synthesis.schedules.relaxed_dp`: :func:`relaxed_dp` and its coordinator;
* :mod:`~synth.synthesis.schedules.certificate`: :func:`certify_switching`, :func:`lift_certificate`;
* :mod:`~synth.synthesis.schedules.rollout`: :func:`rollout`, :func:`simulate_rollout`.

The public names are importable from this package.
"""

from synth.synthesis.schedules.certificate import Certificate, LiftedCertificate, certify_switching, lift_certificate
from synth.synthesis.schedules.dedicated import DedicatedChannels, dedicated_channels
from synth.synthesis.schedules.modes import INFEASIBLE, OPTIMAL, RiccatiStep, riccati_step
from synth.synthesis.schedules.periodic import (
    DIVERGENCE,
    PeriodicSolution,
    ScheduleCost,
    periodic_riccati,
    schedule_cost,
)
from synth.synthesis.schedules.relaxed_dp import (
    MAX_DP_STEP_WORK,
    MAX_DP_WORK,
    MAX_QUADRATICS,
    Decision,
    RelaxedDP,
    SimulatedCoordinator,
    relaxed_dp,
    simulate_coordinator,
)
from synth.synthesis.schedules.rollout import Rollout, RolloutRuns, rollout, simulate_rollout
from synth.synthesis.schedules.search import (
    MAX_BUDGET,
    MAX_LYNDON_LIST,
    MAX_MODES,
    MAX_PERIOD,
    ROUND_ROBIN_BUDGET,
    ROUND_ROBIN_EXACT,
    ROUND_ROBIN_EXACT_LIMIT,
    ROUND_ROBIN_SEED,
    WORDS_PER_SOLVE,
    ScheduleSearch,
    SolutionCache,
    best_periodic,
    best_round_robin,
    canonical_rotation,
    iter_lyndon_words,
    lyndon_count,
    lyndon_words,
    required_members,
    sequence_cycle,
)

__all__ = [
    "DIVERGENCE",
    "INFEASIBLE",
    "MAX_BUDGET",
    "MAX_DP_STEP_WORK",
    "MAX_DP_WORK",
    "MAX_LYNDON_LIST",
    "MAX_MODES",
    "MAX_PERIOD",
    "MAX_QUADRATICS",
    "OPTIMAL",
    "ROUND_ROBIN_BUDGET",
    "ROUND_ROBIN_EXACT",
    "ROUND_ROBIN_EXACT_LIMIT",
    "ROUND_ROBIN_SEED",
    "WORDS_PER_SOLVE",
    "Certificate",
    "Decision",
    "DedicatedChannels",
    "LiftedCertificate",
    "PeriodicSolution",
    "RelaxedDP",
    "RiccatiStep",
    "Rollout",
    "RolloutRuns",
    "ScheduleCost",
    "ScheduleSearch",
    "SimulatedCoordinator",
    "SolutionCache",
    "best_periodic",
    "best_round_robin",
    "canonical_rotation",
    "certify_switching",
    "dedicated_channels",
    "iter_lyndon_words",
    "lift_certificate",
    "lyndon_count",
    "lyndon_words",
    "periodic_riccati",
    "relaxed_dp",
    "required_members",
    "riccati_step",
    "rollout",
    "schedule_cost",
    "sequence_cycle",
    "simulate_coordinator",
    "simulate_rollout",
]
