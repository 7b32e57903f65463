"""Parameter identification of the IP02 cart-pole from recorded experiments (seed 002, section 2.5).

Pure functions, one per step of the seed's procedure:

* :func:`read_csv`: validated CSV records;
* :func:`speed_from_position`, :func:`step_response` / :func:`analyse_step`:
  ``tau`` and ``kappa_0`` of a cart step (eqs. (33)-(35));
* :func:`cart_parameters`: ``A_eq``, ``B_eq``, ``M_eq`` by eq. (37);
* :func:`free_decay`: ``omega_d`` (43), ``tan(phi)`` (46), ``xi`` (41), ``omega_n``;
* :func:`pendulum_parameters`: ``J_p``, ``B_p`` by eq. (39);
* :func:`theil`, :func:`theil_verdict`: seed 003 eq. (29) and its thresholds;
* :func:`simulate_cart_step`, :func:`simulate_pendulum_decay`: the experiment models;
* :func:`run_identification`: the spec-driven procedure of ``synth identify``.

See ``docs/identification.md``.
"""

from synth.identification.cart import (
    StepAnalysis,
    analyse_step,
    cart_parameters,
    speed_from_position,
    step_response,
)
from synth.identification.data import read_csv
from synth.identification.models import simulate_cart_step, simulate_pendulum_decay
from synth.identification.pendulum import FreeDecay, find_extrema, free_decay, pendulum_parameters
from synth.identification.run import (
    IdentificationSpec,
    format_summary,
    load_identification_spec,
    run_identification,
)
from synth.identification.theil import theil, theil_verdict

__all__ = [
    "FreeDecay",
    "IdentificationSpec",
    "StepAnalysis",
    "analyse_step",
    "cart_parameters",
    "find_extrema",
    "format_summary",
    "free_decay",
    "load_identification_spec",
    "pendulum_parameters",
    "read_csv",
    "run_identification",
    "simulate_cart_step",
    "simulate_pendulum_decay",
    "speed_from_position",
    "step_response",
    "theil",
    "theil_verdict",
]
