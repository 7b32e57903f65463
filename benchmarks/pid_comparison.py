"""Seed 003's four controllers of the reaction-wheel pendulum on its two tests, as a table.

The report part of the seed's PID study (section 5.1): Table 3's PID, Table 4's PID, pole
placement and Table 3's printed placement gains, each through the 10 V pulse at rest and the
0.086 rad start (:mod:`synth.analysis.reaction_wheel`).  Used by ``python -m benchmarks`` and
by ``docs/pid.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from synth.analysis.reaction_wheel import offset_test, pulse_test
from synth.controllers.reaction_wheel_pid import (
    SEED_PERIOD,
    TABLE3_PENDULUM,
    TABLE3_WHEEL,
    TABLE4_PENDULUM,
    TABLE4_WHEEL,
    ReactionWheelPID,
)
from synth.controllers.state_feedback import StateFeedback
from synth.sampling import discretize
from synth.synthesis.place import place

#: Table 3's pole-placement gains ``u = -K x`` (eq. (37)).
TABLE3_PLACEMENT_K = (-387.18, -80.93, 0.0, -1.513)
#: Table 4's pole-placement gains (implemented; not used for the comparison, the
#: seed gives no design for them).
TABLE4_PLACEMENT_K = (-2484.3, -262.1, 0.0, -0.1)
#: Dominant pair of seed 003 section 4 plus the two poles of ``plants/rwp-place.toml``.
PLACEMENT_POLES = (-6.72 + 12.9j, -6.72 - 12.9j, -10.0, -1.0)


def placement_design(plant: Any, poles: Sequence[complex] = PLACEMENT_POLES, period: float = SEED_PERIOD):
    """Pole placement (37) on ``discretize(plant.linearize(), T_s)`` with s-plane ``poles``.

    Returns
    -------
    StateFeedback
        ``u = -K x``.
    """
    return place(discretize(plant.linearize(), period), list(poles)).controller


#: Seed 003 section 5.1 figures, by (row, test).
SEED_FIGURES: dict[tuple[str, str], str] = {
    ("Table 4 PID", "pulse"): "peak -0.0069 rad; |error| <= 0.0003 rad from 2.2 s",
    ("Table 4 PID", "offset"): "error 0.0016 rad after 5 s",
    ("placement", "pulse"): "peak 0.0035 rad; |error| <= 0.0003 rad from 1.8 s",
    ("placement", "offset"): "error 0.0006 rad after 5 s",
}


def comparison_table(plant: Any, *, saturation: float | None = 12.0, offset_saturation: float | None = 60.0,
                     t_final: float = 10.0) -> list[dict[str, Any]]:
    """Rows for the four controllers of seed 003 on the seed's two tests.

    Controllers: Table 3 PID, Table 4 PID, placement with
    :data:`PLACEMENT_POLES`, Table 3's printed placement gains.  Tests: the
    pulse at ``saturation``, the 0.086 rad start at ``saturation`` and at
    ``offset_saturation`` (12 V cannot hold that start: the stall torque
    ``eta k_t / R_a * 12 V = 1.16 N m`` barely equals the gravity torque at
    0.086 rad).

    Returns
    -------
    list of dict
        Keys ``controller, test, saturation, peak_error, first_peak,
        settling_time, final_error, late_error, late_from, fell, t_end,
        wheel_speed_end, max_voltage, seed`` (see :class:`TestResult`).
    """
    rows_def: list[tuple[str, Any, float]] = [
        ("Table 3 PID", ReactionWheelPID.from_tables(TABLE3_PENDULUM, TABLE3_WHEEL), 2.2),
        ("Table 4 PID", ReactionWheelPID.from_tables(TABLE4_PENDULUM, TABLE4_WHEEL), 2.2),
        ("placement", placement_design(plant), 1.8),
        ("Table 3 placement K", StateFeedback(np.array([TABLE3_PLACEMENT_K])), 1.8),
    ]
    out: list[dict[str, Any]] = []
    for name, ctrl, late in rows_def:
        runs = [pulse_test(plant, _sat(ctrl, saturation), saturation=saturation, t_final=t_final, late_from=late)]
        for s in (saturation, offset_saturation):
            runs.append(offset_test(plant, _sat(ctrl, s), saturation=s, t_final=t_final))
        for r in runs:
            out.append({
                "controller": name, "test": r.test, "saturation": r.saturation,
                "peak_error": r.peak_error, "first_peak": r.first_peak, "settling_time": r.settling_time,
                "final_error": r.final_error, "late_error": r.late_error, "late_from": r.late_from, "fell": r.fell,
                "t_end": r.t_end, "wheel_speed_end": r.wheel_speed_end,
                "max_voltage": r.max_voltage, "seed": SEED_FIGURES.get((name, r.test), ""),
            })
    return out


def _sat(ctrl: Any, saturation: float | None) -> Any:
    """The PID computes ``C_s`` from its own limit: give it the simulation's."""
    return ctrl.with_saturation(saturation) if isinstance(ctrl, ReactionWheelPID) else ctrl


def render_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows of :func:`comparison_table` as a Markdown table."""
    def f(v: Any, spec: str = ".4f") -> str:
        if v is None:
            return "-"
        if isinstance(v, float) and math.isnan(v):
            return "-"
        return format(v, spec)

    head = ("| controller | test | limit [V] | first peak [rad] | largest [rad] | settling [s] | error at 5 s [rad] "
            "| max error late [rad] | fell? (at) | max V | seed |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        sat = "none" if r["saturation"] is None else f"{r['saturation']:g}"
        fell = f"yes ({r['t_end']:.2f} s)" if r["fell"] else "no"
        late = f"{f(r['late_error'])} (t >= {r['late_from']:g} s)"
        lines.append(f"| {r['controller']} | {r['test']} | {sat} | {f(r['first_peak'])} | {f(r['peak_error'])} | "
                     f"{f(r['settling_time'], '.2f')} | {f(r['final_error'])} | {late} | {fell} | "
                     f"{r['max_voltage']:.1f} | {str(r['seed']).replace('|', chr(92) + '|')} |")
    return "\n".join(lines)
