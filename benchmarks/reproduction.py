"""The reproduction report: every quantitative claim of the three seeds next to what synth computes.

``run(out, ...)`` writes ``reproduction.md`` (one table per seed and a count by status),
``reproduction.csv`` and ``reproduction.json`` (the same rows).  Paper values are constants
of this module, each with its document and equation or table; every synth value is computed
at run time from the shipped specs (:func:`benchmarks.common.solved`, the public pipeline)
and the shipped identification records (:func:`benchmarks.common.identified`).

Each row has an explicit tolerance.  Where the paper prints a number, the status is computed
from the difference: ``"reproduced"`` when the synth value is within the tolerance, otherwise
the status given for that row (``"differs, explained"`` or ``"not reproducible, explained"``)
with its explanation, which cites ``docs/references.md`` or ``docs/``.  A difference that has
no explanation recorded gets the status ``"unexplained difference"``, which the test rejects.

Seeds: 000 = Furuta thesis ([000] of docs/references.md), 002 = IP02 networked switched H2
report ([002] of docs/references.md), 003 = reaction-wheel pendulum paper
([003] of docs/references.md).
"""

from __future__ import annotations

import csv
import datetime
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import identified, machine, progress, solved
from synth.parallel import Execution

REPRODUCED = "reproduced"
DIFFERS = "differs, explained"
NOT_REPRODUCIBLE = "not reproducible, explained"
UNEXPLAINED = "unexplained difference"
STATUSES = (REPRODUCED, DIFFERS, NOT_REPRODUCIBLE)

SEEDS = {
    "002": "Seed 002: Quanser IP02 cart-pole, identification and networked switched H2 ([002] of docs/references.md)",
    "000": "Seed 000: Furuta (rotary) pendulum, LQR, PFL and SIDA-PBC ([000] of docs/references.md)",
    "003": "Seed 003: reaction-wheel pendulum, PID and pole placement ([003] of docs/references.md)",
}

#: Half a unit of the fourth decimal: a value printed to 4 decimals.
DEC4 = 0.5e-4
#: Identification from the shipped records (simulated from Table 4, quantized, noisy) recovers
#: Table 4 to under 1 % (docs/references.md; docs/identification.md section 5: worst 1.0-1.1 % over
#: 20 regenerated data sets).
IDENT_RTOL = 0.01

# ---------------------------------------------------------------------------------------------
# Paper values, seed 002
# ---------------------------------------------------------------------------------------------
#: Eq. (47), the identified linear IP02 model (state [x_c, theta, dx_c, dtheta], input V_m).
P47_A = [[0, 0, 1, 0], [0, 0, 0, 1], [0, 1.2139, -5.4713, -0.0015], [0, 25.5963, -12.7038, -0.0311]]
P47_B = [[0], [0], [0.9794], [2.2759]]
#: Eq. (67), T = 0.1 s; the printed first row lost its leading 1 (docs/references.md), restored here.
P67_AD = [[1, 0.0052, 0.0770, 0.0002], [0, 1.1283, -0.0545, 0.1041],
          [0, 0.0979, 0.5767, 0.0051], [0, 2.5985, -1.0242, 1.1251]]
P67_BD = [[0.0041], [0.0098], [0.0758], [0.1835]]
#: Eq. (68) as [E_d1 F_d1]: its first two rows were printed above the equation number.
P68_EF = [[-3.1621, 1.9731, -0.1695, 0.0973, 0.0019], [-0.0348, -0.0445, 0.0982, -0.0555, -0.0017],
          [0, -0.0001, 0.0004, -0.0002, 0.0316], [0.0055, 0.0094, 0.0045, -0.0030, -0.0001],
          [0, 0, 0.0001, 0.0001, 0]]
#: Eq. (69) as [E_d2 F_d2].
P69_EF = [[-3.1621, 1.9731, -0.1698, 0.0973, 0.0019], [-0.0161, -0.0020, 0.2651, -0.0213, 0.0102],
          [-0.0316, -0.0487, 0.0061, -0.0506, -0.0070], [0.0034, 0.0058, -0.0007, -0.0084, -0.0059],
          [-0.0012, -0.0021, -0.0001, 0.0020, 0.0056]]
#: Eqs. (78), (79): single-mode H2 gains, u = K x in the seed.
P78_K1 = [[45.8496, -81.0764, 25.1025, -15.7083]]
P79_K2 = [[82.1883, -124.9026, 38.9166, -23.7426]]
#: Section 3.3: single-mode costs (the text attaches 0.0802 to (78) and 0.1074 to (79)).
P_COST_MODE1, P_COST_MODE2 = 0.1074, 0.0802
#: Section 3.3: switched guaranteed cost, its (p, q) and its Metzler matrix (77).
P_GUARANTEED = 0.0619
P_BEST_PQ = [0.0, 0.0]
P77_PI = [[0.0, 1.0], [1.0, 0.0]]
#: Section 3.3: "a guaranteed performance gain of 23 %" and "the real gain was 51 %".
P_GAIN_GUARANTEED_PCT, P_GAIN_TRUE_PCT = 23.0, 51.0
#: Eqs. (80)-(83).
P80_S1INV = [[36.2792, -26.0066, 6.6809, -3.4220], [-26.0066, 22.5134, -6.4969, 3.4275],
             [6.6809, -6.4969, 2.1862, -1.1447], [-3.4220, 3.4275, -1.1447, 0.6049]]
P81_S2INV = [[31.5147, -18.8330, 4.4922, -2.0584], [-18.8330, 12.7061, -3.5005, 1.5996],
             [4.4922, -3.5005, 1.3164, -0.5859], [-2.0584, 1.5996, -0.5859, 0.2655]]
P82_K1 = [[58.6348, -69.3645, 22.1655, -12.5250]]
P83_K2 = [[63.5859, -106.8128, 32.7673, -20.5192]]
#: Section 3.3: "true cost obtained from numerical simulation J_2(sigma) = 0.0394 < 0.0619".
P_TRUE_COST = 0.0394
#: Table 2 (tau [s], kappa_0 [m/(V s)], first and second test, M_k = 0.25 kg at 4 V).
P_TAU, P_KAPPA0, P_TAU_M, P_KAPPA0_M, P_MK = 0.1765, 0.1791, 0.2111, 0.1748, 0.25
#: Text after Table 2: A_eq, B_eq, M_eq from eq. (37).
P37_TEXT = {"A_eq": 1.2923, "B_eq": 7.2174, "M_eq": 1.2739}
#: Table 3: xi, omega_n [rad/s], B_p, J_p; m = 58 extrema.
P_XI, P_OMEGA_N, P_EXTREMA = 0.0029, 4.7726, 58
P39_TABLE3 = {"B_p": 0.00084, "J_p": 0.0066}
#: Table 4, "Identificado" column; B_p of the "Fornecido" column.
P_TABLE4 = {"A_eq": 1.2923, "B_eq": 7.22, "M_eq": 1.2739, "B_p": 0.00084, "J_p": 0.0066}
P_TABLE4_UNITS = {"A_eq": "N/V", "B_eq": "N s/m", "M_eq": "kg", "B_p": "N m s/rad", "J_p": "kg m^2"}
P_BP_SUPPLIED = 0.0024
#: Section 2.5.4: "B_p, which is 65 % lower than the value supplied by the manufacturer".
P_BP_LOWER_PCT = 65.0
#: Table 1 / section 2.5.3 (measured): pendulum mass [kg], pivot to centre of mass [m], g.
M_P, L_P, G = 0.209, 0.3302, 9.81

# ---------------------------------------------------------------------------------------------
# Paper values, seed 000
# ---------------------------------------------------------------------------------------------
#: (C.5)-(C.6), the printed linear model, state [theta_a, dtheta_a, theta_u, dtheta_u].
PC5_A = [[0, 1, 0, 0], [0, -18.92, 33.92, -0.68], [0, 0, 0, 1], [0, -15.73, 71.78, -1.43]]
PC6_B = [[0], [33.71], [0], [28.03]]
#: (C.11), u = -K x.
PC11_K = [[-0.85, -1.45, 17.33, 2.29]]
#: (4.20): PD K_p = 10, K_d = 4, poles -2 +- sqrt(6) i; step response "rise time of the order
#: of 0.5 s, settling time of the order of 3 s, overshoot of the order of 10 %".
P420_POLES = [complex(-2, math.sqrt(6)), complex(-2, -math.sqrt(6))]
P420_RISE, P420_SETTLING, P420_OVERSHOOT = 0.5, 3.0, 10.0
#: (5.40)-(5.41): the design number m_au^2 / m_uu and the bound on k_u it gives.
P540_RATIO, P541_KU = 0.004, -833.33
#: Section 5.2.1: region of attraction |theta_u(0)| < pi/6; starts at -pi/12 and pi/6 converge,
#: pi/5 and pi/4 fail; the conditions can hold on (-pi/2, pi/2).
P_ROA_DEG = 30.0
P_CONDITIONS_DEG = 90.0

# ---------------------------------------------------------------------------------------------
# Paper values, seed 003
# ---------------------------------------------------------------------------------------------
#: Open-loop poles of (28)'s A on Table 2 (the A of (28) is right; docs/references.md).
P28_POLES = [4.64, -4.71, 0.0, -9.78]
#: (26), x_4 row as printed, on Table 2: A_44 = -(eta^2 k_t k_e - R_a B_eq)/(J_eq R_a).
P26_A44 = 8.355
#: (28), B entry 2 as printed: -eta k_t with Table 2's k_t.
P28_B2 = -0.0897
#: Section 4: dominant pair of the placement design; Table 3's gains (u = -K x, (37)).
P_PLACE_PAIR = complex(-6.72, 12.9)
#: Section 5.1, pulse test (10 V, 0.1 s): PID excursion -0.0069 rad, error <= 0.0003 rad from
#: 2.2 s; placement excursion 0.0035 rad, error 0.0003 rad from 1.8 s; t_c <= 5 s.
P_PID_EXCURSION, P_PID_LATE, P_TC = -0.0069, 0.0003, 5.0
P_AAP_EXCURSION, P_AAP_LATE = 0.0035, 0.0003
#: Section 5.1, start 0.086 rad away: PID error 0.0016 rad after 5 s, placement 0.0006 rad.
P_OFFSET0, P_PID_OFFSET, P_AAP_OFFSET = 0.086, 0.0016, 0.0006
#: Section 5.1: linear and nonlinear responses differ by 0.0009 rad (static friction).
P_LIN_NONLIN = 0.0009
#: Section 3.4: Theil's H, thresholds and the three values on the rig's records.
P_THEIL_THRESHOLDS = [0.4, 0.7]
P_THEIL_RIG = {"linear pendulum model": 0.208, "nonlinear pendulum model": 0.091, "wheel model": 0.0125}


# ---------------------------------------------------------------------------------------------
# rows
# ---------------------------------------------------------------------------------------------
@dataclass
class Row:
    """One claim: the paper's value, synth's, their difference, the tolerance and the verdict."""

    seed: str
    quantity: str
    source: str
    paper: Any
    synth: Any
    relative_difference: float | None
    tolerance: str
    status: str
    explanation: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "seed": self.seed, "quantity": self.quantity, "source": self.source,
            "paper": _jsonable(self.paper), "paper_text": render(self.paper),
            "synth": _jsonable(self.synth), "synth_text": render(self.synth),
            "relative_difference": _jsonable(self.relative_difference), "tolerance": self.tolerance,
            "status": self.status, "explanation": self.explanation,
        }


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, complex):
        return [v.real, v.imag]
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def _num(x: float) -> str:
    if isinstance(x, complex):
        if abs(x.imag) < 1e-12:
            return _num(x.real)
        return f"{_num(x.real)} {'+' if x.imag >= 0 else '-'} {_num(abs(x.imag))}j"
    x = float(x)
    if x == 0:
        return "0"
    if not math.isfinite(x):
        return str(x)
    a = abs(x)
    if a >= 1e4 or a < 1e-4:
        return f"{x:.4g}"
    digits = max(0, 5 - math.floor(math.log10(a)) - 1)
    s = f"{x:.{min(digits, 7)}f}"
    return s.rstrip("0").rstrip(".") if "." in s else s


def render(v: Any) -> str:
    """A compact string of a value: numbers to 5 significant digits, matrices row by row."""
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, float, complex, np.floating, np.integer, np.complexfloating)):
        return _num(complex(v) if isinstance(v, (complex, np.complexfloating)) else float(v))
    a = np.asarray(v)
    if a.ndim == 1:
        return "[" + ", ".join(_num(x) for x in a) + "]"
    if a.ndim == 2:
        return "[" + "; ".join(", ".join(_num(x) for x in r) for r in a) + "]"
    return str(v)


class Report:
    """Collects rows; each adder computes the status from the values and the tolerance."""

    def __init__(self) -> None:
        self.rows: list[Row] = []
        self.seed = "002"

    def _add(self, quantity: str, source: str, paper: Any, synth: Any, rel: float | None, tolerance: str,
             ok: bool, otherwise: str, explanation: str) -> Row:
        status = REPRODUCED if ok else otherwise
        if status != REPRODUCED and not explanation.strip():
            status = UNEXPLAINED
        row = Row(self.seed, quantity, source, paper, synth, rel, tolerance, status, explanation.strip())
        self.rows.append(row)
        return row

    def scalar(self, quantity: str, source: str, paper: float, synth: float, *, atol: float | None = None,
               rtol: float | None = None, tolerance: str | None = None, otherwise: str = DIFFERS,
               explanation: str = "") -> Row:
        """Reproduced when ``|synth - paper| <= atol`` (or ``<= rtol |paper|``)."""
        paper, synth = float(paper), float(synth)
        diff = abs(synth - paper)
        rel = (synth - paper) / abs(paper) if paper != 0 else None
        if atol is not None:
            ok = diff <= atol * (1 + 1e-9)
            tol = tolerance or f"|diff| <= {atol:g}"
        else:
            assert rtol is not None
            ok = diff <= rtol * abs(paper) * (1 + 1e-9)
            tol = tolerance or f"relative <= {rtol:g}"
        return self._add(quantity, source, paper, synth, rel, tol, ok, otherwise, explanation)

    def matrix(self, quantity: str, source: str, paper: Any, synth: Any, *, atol: float | None = None,
               rtol: float | None = None, up_to_row_sign: bool = False, magnitudes: bool = False,
               tolerance: str | None = None, otherwise: str = DIFFERS, explanation: str = "") -> Row:
        """Max abs entry difference against ``atol`` (or ``rtol`` times the paper's largest entry);
        the relative difference is ``max |diff| / max |paper|``.  ``up_to_row_sign`` flips each
        synth row to the sign of the paper's; ``magnitudes`` compares ``|entries|`` (signs lost)."""
        P, S = np.asarray(paper, float), np.asarray(synth, float)
        if P.shape != S.shape:
            return self._add(quantity, source, P.tolist(), S.tolist(), None, "same shape", False, otherwise,
                             explanation + f" (shapes {P.shape} and {S.shape})")
        if up_to_row_sign:
            flip = np.where(np.sum(P * S, axis=tuple(range(1, P.ndim))) < 0, -1.0, 1.0)
            S = S * flip.reshape((-1,) + (1,) * (P.ndim - 1))
        diff = float(np.abs(np.abs(S) - np.abs(P)).max() if magnitudes else np.abs(S - P).max())
        scale = float(np.abs(P).max())
        rel = diff / scale if scale > 0 else None
        if atol is not None:
            ok = diff <= atol * (1 + 1e-9)
            tol = tolerance or f"max |diff| <= {atol:g}"
        else:
            assert rtol is not None
            ok = diff <= rtol * scale * (1 + 1e-9)
            tol = tolerance or f"max |diff| <= {rtol:g} max |paper|"
        return self._add(quantity, source, P.tolist(), S.tolist(), rel, tol, ok, otherwise, explanation)

    def claim(self, quantity: str, source: str, paper: Any, synth: Any, holds: bool, *, tolerance: str,
              rel: float | None = None, otherwise: str = DIFFERS, explanation: str = "") -> Row:
        """A claim checked by a predicate computed by the caller (a bound, a sign, a verdict)."""
        return self._add(quantity, source, paper, synth, rel, tolerance, bool(holds), otherwise, explanation)

    def missing(self, quantity: str, source: str, paper: Any, synth: Any, *, explanation: str,
                tolerance: str = "-") -> Row:
        """No comparison is possible (no data, or the paper reports no number)."""
        return self._add(quantity, source, paper, synth, None, tolerance, False, NOT_REPRODUCIBLE, explanation)


def _max_rel(paper: Any, synth: Any) -> float:
    """Largest entrywise relative difference."""
    P, S = np.asarray(paper, float), np.asarray(synth, float)
    return float(np.max(np.abs(S - P) / np.abs(P)))


def _pole_distance(target: list[complex], got: np.ndarray) -> float:
    """Largest distance from a target pole to the nearest pole of ``got`` (greedy matching)."""
    rest = list(np.asarray(got, complex))
    worst = 0.0
    for p in target:
        j = int(np.argmin([abs(p - g) for g in rest]))
        worst = max(worst, abs(p - rest.pop(j)))
    return worst


def _sorted_poles(ev: np.ndarray) -> list[complex]:
    ev = np.asarray(ev, complex)
    ev = np.where(np.abs(ev.imag) < 1e-9, ev.real + 0j, ev)
    return sorted((complex(z) for z in ev), key=lambda z: (-z.real, -z.imag))


# ---------------------------------------------------------------------------------------------
# seed 002
# ---------------------------------------------------------------------------------------------
def _seed002_ip02(rep: Report, *, jobs: int, quick: bool) -> None:
    from synth.checks.rebuild import rebuild
    from synth.checks.switched import single_mode_designs_of
    from synth.controllers.state_feedback import SwitchedStateFeedback
    from synth.linear import LinearModel
    from synth.sampling import QuadraticCost
    from synth.simulate import simulate
    from synth.synthesis.lm_h2 import lm_h2
    from synth.verify import verify_artifact

    rep.seed = "002"
    progress("[reproduction] seed 002: ip02-networked-h2, cartpole-lqr ...")
    net = solved("ip02-networked-h2", jobs)
    art = net.artifact
    derived = solved("cartpole-lqr", jobs).artifact["model"]
    why47 = ("Building (19)-(20) from Table 4 (plants/cartpole-lqr.toml, linearization = \"derived\") gives "
             "(47) only to about 1.3 % (1.04 % entrywise in A_42, A_43, 3.2 % = 1e-3 absolute in A_44): the "
             "report rounded its parameters, and a least-squares fit of the five parameters to (47) still leaves "
             "0.5 %. The reproduction uses (47) as printed (docs/references.md; docs/models.md section 1).")
    rep.matrix("A of eq. (47) vs (19)-(20) on Table 4", "002 eq. (47), (19)-(20), Table 4", P47_A, derived["A"],
               atol=DEC4, tolerance="printed 4 decimals (|diff| <= 5e-5)", explanation=why47)
    rep.matrix("B of eq. (47) vs (19)-(20) on Table 4", "002 eq. (47), (19)-(20), Table 4", P47_B, derived["B"],
               atol=DEC4, tolerance="printed 4 decimals (|diff| <= 5e-5)", explanation=why47)

    disc = art["discretization"]
    rep.matrix("A_d, exact ZOH of (47), T = 0.1 s", "002 eq. (67)", P67_AD, disc["Ad"], atol=DEC4,
               tolerance="printed 4 decimals (|diff| <= 5e-5)",
               explanation="The printed A_d lost the leading 1 of its first row (PDF conversion); it is restored "
                           "in the paper value (docs/references.md).")
    rep.matrix("B_d, exact ZOH of (47), T = 0.1 s", "002 eq. (67)", P67_BD, disc["Bd"], atol=DEC4,
               tolerance="printed 4 decimals (|diff| <= 5e-5)")
    note_ef = ("The factor of the sampled cost (62) is unique up to the sign of each row (distinct eigenvalues) "
               "and the PDF lost some signs, so the synth rows are aligned in sign with the printed ones and the "
               "magnitudes compared, as in tests/test_sampling.py. The outputs (65)-(66) and H are missing from the "
               "text; they were recovered by inverting Theorem 2 on (68)-(69) (docs/references.md).")
    for k, (eq, printed) in enumerate((("(68)", P68_EF), ("(69)", P69_EF))):
        o = disc["outputs"][k]
        P = np.asarray(printed, float)
        EF = np.hstack([o["Ed"], o["Fd"]])
        EF = EF * np.where(np.sum(P * EF, axis=1) < 0, -1.0, 1.0)[:, None]
        lost = int(np.sum((np.sign(EF) != np.sign(P)) & (np.abs(P) > DEC4)))
        rep.matrix(f"[E_d{k + 1} F_d{k + 1}], sampled output of mode {k + 1}", f"002 eq. {eq}", printed, EF,
                   atol=DEC4, magnitudes=True, tolerance="printed 4 decimals in magnitude (signs: see explanation)",
                   explanation=note_ef + f" After aligning the rows, {lost} printed entr"
                               f"{'y has' if lost == 1 else 'ies have'} the opposite sign of ours.")

    rb = rebuild(art)
    single = single_mode_designs_of(rb)
    conv = "The seed writes u = K x, synth u = -K x: the synth value is -K."
    rep.matrix("K_1, single-mode H2 gain of mode 1", "002 eq. (78)", P78_K1, -single[0].controller.K, atol=DEC4,
               tolerance="printed 4 decimals (|diff| <= 5e-5)", explanation=conv)
    rep.matrix("K_2, single-mode H2 gain of mode 2", "002 eq. (79)", P79_K2, -single[1].controller.K, atol=DEC4,
               tolerance="printed 4 decimals (|diff| <= 5e-5)",
               explanation=conv + " Ours is the stabilizing Riccati solution of the sampled problem and agrees "
                                  f"with (79) to {_max_rel(P79_K2, -single[1].controller.K):.2%} (entrywise) while "
                                  "its cost agrees to all printed digits; a gain from an SDP solver carries its "
                                  "tolerances (docs/references.md: 'mode 2 gives eq. (79) to 0.03 %').")
    per_mode = art["costs"]["per_mode"]
    swap = ("The report's text attaches 0.0802 to (78) and 0.1074 to (79); the two labels are swapped: mode 1 "
            "costs 0.1074, mode 2 costs 0.0802, and the minimum 0.0802 (Figure 8's plane) is right "
            "(docs/references.md).")
    rep.scalar("single-mode H2 cost x0'P x0, mode 1", "002 section 3.3, (78)", P_COST_MODE1, per_mode[0],
               atol=DEC4, tolerance="printed 4 decimals", explanation=swap)
    rep.scalar("single-mode H2 cost x0'P x0, mode 2", "002 section 3.3, (79), Figure 8", P_COST_MODE2, per_mode[1],
               atol=DEC4, tolerance="printed 4 decimals", explanation=swap)
    guaranteed = art["costs"]["guaranteed"]
    rep.scalar("switched guaranteed H2 cost, grid step 0.1", "002 section 3.3, Theorem 3, Figure 8", P_GUARANTEED,
               guaranteed, atol=DEC4, tolerance="printed 4 decimals",
               explanation="With S_j in the second LMI of Theorem 3 (the proof needs it; see the row 'Theorem 3 "
                           "as printed').")
    best = art["grid"]["best"]
    rep.matrix("(p, q) of the best grid point", "002 section 3.3", P_BEST_PQ, [best["p"], best["q"]], atol=0.0,
               tolerance="exact (grid step 0.1)")
    rep.matrix("Metzler matrix Pi at the optimum", "002 eq. (77) at (p, q) = (0, 0)", P77_PI,
               art["controller"]["metzler"], atol=0.0, tolerance="exact")
    best_single = min(c for c in per_mode if c is not None)
    gain = 100 * (1 - guaranteed / best_single)
    rep.scalar("guaranteed gain over the best single mode [%]", "002 section 3.3", P_GAIN_GUARANTEED_PCT, gain,
               atol=0.5, tolerance="printed integer percent (|diff| <= 0.5)")

    P1, P2 = art["controller"]["lyapunov"]
    K1, K2 = art["controller"]["gains"]
    nonunique = ("Only the Lyapunov matrix of the mode attaining min_i x0'P_i x0 (mode 2) and, through it, the "
                 "cost are pinned by Theorem 3; the other mode's S_1 and both gains are any feasible completion "
                 "(the interior-point solver returns a central one), so (80), (82), (83) match only roughly "
                 "(docs/references.md; docstring of synth.synthesis.lm_h2). ")
    rep.matrix("S_1^-1 = P_1 (mode not attaining the minimum)", "002 eq. (80)", P80_S1INV, P1, rtol=1e-3,
               tolerance="3 digits: max |diff| <= 1e-3 max |paper|", explanation=nonunique)
    rep.matrix("S_2^-1 = P_2 (mode attaining the minimum)", "002 eq. (81)", P81_S2INV, P2, rtol=1e-3,
               tolerance="3 digits: max |diff| <= 1e-3 max |paper|",
               explanation="Pinned by the cost: equal to 3-4 digits (docs/references.md).")
    rep.matrix("K_1 of the switched design", "002 eq. (82)", P82_K1, -np.asarray(K1), atol=DEC4,
               tolerance="printed 4 decimals", explanation=nonunique + conv)
    rep.matrix("K_2 of the switched design", "002 eq. (83)", P83_K2, -np.asarray(K2), atol=DEC4,
               tolerance="printed 4 decimals",
               explanation=nonunique + conv + " K_2 belongs to the pinned mode and agrees to "
                                              f"{_max_rel(P83_K2, -np.asarray(K2)):.2%} (entrywise).")

    progress("[reproduction] seed 002: verify and simulate the switched loops ...")
    checks = {c.name: c for c in verify_artifact(art, execution=Execution(jobs=jobs))}
    lin_chk = checks["linear plant: simulated cost <= guarantee"]
    nl_name = next(n for n in checks if n.startswith("nonlinear") and "cost" in n)
    lin_cost = lin_chk.data["simulated_cost"]
    nl_cost = checks[nl_name].data["simulated_cost"]
    lin_run = checks["linear plant: state converges"].data
    switches = f"{lin_run['switches']} switches in {lin_run['t_final']:g} s"

    # the printed design (80)-(83) itself, on the same terms
    printed = SwitchedStateFeedback((-np.asarray(P82_K1), -np.asarray(P83_K2)),
                                    (np.asarray(P80_S1INV), np.asarray(P81_S2INV)))
    cont = [QuadraticCost.from_output(o["E"], o["F"]) for o in art["design"]["outputs"]]
    t_final = float(art["simulation"]["t_final"])
    x0 = rb.x0 - rb.x_eq
    pr_lin = simulate(rb.model, printed, x0, t_final=t_final, period=rb.time.step, cost=cont)
    pr_nl = simulate(rb.plant.dynamics, printed, rb.x0, t_final=t_final, period=rb.time.step, x_eq=rb.x_eq,
                     u_eq=rb.u_eq, cost=cont, angle_limits={1: np.pi / 2}, converge_tol=1e-2)
    why_true = ("Not reproducible from the printed design: simulating (80)-(83) themselves gives "
                f"{pr_lin.cost:.4f} on the sampled linear model and {pr_nl.cost:.4f} on the nonlinear model "
                f"(15)-(16) with Table 4, like synth's own design ({lin_cost:.4f} / {nl_cost:.4f}); all are below "
                "the bound 0.0619, as the report says, but none is near 0.0394. The Simulink set-up behind 0.0394 "
                "(horizon, initial state, cost sampling) is not given. The switching rule chatters "
                f"({pr_lin.switches} switches in {t_final:g} s for the printed design; synth's: {switches}) "
                "(docs/references.md).")
    rep.scalar("'true' simulated cost J_2(sigma), sampled linear model (synth design)", "002 section 3.3",
               P_TRUE_COST, lin_cost, atol=DEC4, tolerance="printed 4 decimals", otherwise=NOT_REPRODUCIBLE,
               explanation=why_true)
    rep.scalar("'true' simulated cost J_2(sigma), nonlinear (15)-(16) (synth design)", "002 section 3.3",
               P_TRUE_COST, nl_cost, atol=DEC4, tolerance="printed 4 decimals", otherwise=NOT_REPRODUCIBLE,
               explanation=why_true)
    rep.scalar("'true' simulated cost, printed design (80)-(83), sampled linear model", "002 section 3.3",
               P_TRUE_COST, pr_lin.cost, atol=DEC4, tolerance="printed 4 decimals", otherwise=NOT_REPRODUCIBLE,
               explanation=why_true)
    rep.claim("simulated cost below the guarantee", "002 section 3.3 ('0.0394 < 0.0619')",
              "0.0394 < 0.0619", f"{lin_cost:.4f} < {guaranteed:.4f} (nonlinear {nl_cost:.4f})",
              lin_cost < guaranteed and nl_cost < guaranteed, tolerance="simulated <= guaranteed",
              explanation="The claim holds; the simulated value itself differs (rows above).")
    rep.scalar("'real' performance gain over the best single mode [%]", "002 section 3.3", P_GAIN_TRUE_PCT,
               100 * (1 - lin_cost / best_single), atol=0.5, tolerance="printed integer percent",
               otherwise=NOT_REPRODUCIBLE,
               explanation="Follows from the 'true' cost 0.0394, which is not reproducible (rows above).")
    th2 = checks["integral of z'z equals the discrete sum [seed 002 Theorem 2]"]
    rep.claim("Theorem 2: integral of z'z along the plant = sampled sum", "002 Theorem 2, eq. (62)",
              "equal (exact)", float(th2.value), float(th2.value) <= 1e-7, rel=float(th2.value),
              tolerance="relative <= 1e-7 (ODE tolerance)")

    progress("[reproduction] seed 002: Theorem 3 with the LMI as printed ...")
    step = 0.5 if quick else 0.1
    model = LinearModel(art["model"]["A"], art["model"]["B"])
    outs = [(np.asarray(o["E"], float), np.asarray(o["F"], float)) for o in art["design"]["outputs"]]
    text = lm_h2(model, outs, np.asarray(art["x0"], float), period=art["sampling_period"], step=step,
                 formulation="text", execution=Execution(jobs=jobs))
    text_best = text.guaranteed if text.guaranteed is not None else float("nan")
    rep.scalar(f"guaranteed cost with Theorem 3's second LMI as printed ([T_ij, *; J_i, S_i], grid step {step:g})",
               "002 Theorem 3, eq. (73)", P_GUARANTEED, text_best, atol=DEC4, tolerance="printed 4 decimals",
               explanation="As printed the second LMI has S_i where the proof needs S_j ([T_ij, J_i'; J_i, S_j] > 0 "
                           "so that T_ij >= J_i' S_j^-1 J_i); as printed the whole grid gives the best single-mode "
                           "cost 0.0802, no gain. With S_j the grid gives 0.0619 (row above) (docs/references.md).")


def _seed002_identification(rep: Report) -> None:
    from synth.identification.cart import cart_parameters
    from synth.identification.pendulum import pendulum_parameters

    rep.seed = "002"
    progress("[reproduction] seed 002: identification ...")
    res = identified()
    par = res["parameters"]
    synthetic = ("The shipped records are simulated from Table 4's values with the seed's procedures "
                 "(benchmarks/make_identification_data.py: quantized encoders, 0.5-count noise, the 1.2 s "
                 "track-limited cart step); the row checks the procedure, not the rig. ")
    for key, paper in P_TABLE4.items():
        expl = synthetic
        if key == "B_eq":
            expl += "The text of section 2.5.2 prints 7.2174, Table 4 7.22. "
        if key == "B_p":
            expl += "B_p comes out about 0.8 % high: the decrement of the nonlinear pendulum is slightly larger "
            expl += "than the linear one (docs/identification.md section 2). "
        rep.scalar(f"identified {key} [{P_TABLE4_UNITS[key]}]", "002 Table 4 (identified), eqs. (32)-(46)",
                   paper, par[key], rtol=IDENT_RTOL,
                   tolerance="relative <= 1 % (the procedure's accuracy on records of this noise)",
                   explanation=expl + "Truncation and large-amplitude corrections on (docs/identification.md).")
    # eq. (37) on Table 2 and eq. (39) on Table 3, computed with synth's functions from the printed tables
    A37, B37, M37 = cart_parameters((P_TAU, P_KAPPA0), (P_TAU_M, P_KAPPA0_M), P_MK)
    why37 = ("Eq. (37) on the printed Table 2 gives B_eq 7.225, M_eq 1.275, A_eq 1.294: tau and tau' were "
             "rounded; their difference 0.0346 s keeps 3 significant digits, and B_eq = M_k / (tau' - tau) "
             "inherits up to 0.3 % from that rounding (docs/references.md; docs/identification.md section 8).")
    for key, val in (("A_eq", A37), ("B_eq", B37), ("M_eq", M37)):
        rep.scalar(f"{key} from eq. (37) on Table 2", "002 eq. (37), Table 2 vs text of section 2.5.2",
                   P37_TEXT[key], val, atol=DEC4, tolerance="printed 4 decimals", explanation=why37)
    J39, B39 = pendulum_parameters(P_XI, P_OMEGA_N, M_p=M_P, l_p=L_P, g=G)
    rep.scalar("J_p from eq. (39) on Table 3 (xi, omega_n)", "002 eq. (39), Table 3", P39_TABLE3["J_p"], J39,
               atol=0.5e-4, tolerance="printed digits (|diff| <= 5e-5)",
               explanation="Eq. (39) on Table 3 gives J_p = 0.00693, 5 % above the printed 0.0066: not a rounding "
                           "effect (J_p is the small difference of M_p l_p g / omega_n^2 and M_p l_p^2). The "
                           "uncorrected large-amplitude period moves omega_n toward the printed 4.7726 "
                           "(a hypothesis, docs/identification.md section 2) (docs/references.md).")
    rep.scalar("B_p from eq. (39) on Table 3 (xi, omega_n)", "002 eq. (39), Table 3", P39_TABLE3["B_p"], B39,
               atol=0.5e-5, tolerance="printed digits (|diff| <= 5e-6)",
               explanation="xi is printed with 2 digits (0.0029, +-1.7 %): (39) gives 0.00082 against 0.00084 "
                           "(docs/references.md).")
    cart = res["cart"]
    for q, paper, val in (("tau [s]", P_TAU, cart["tau"]), ("tau' with M_k [s]", P_TAU_M, cart["tau_prime"]),
                          ("kappa_0 [m/(V s)]", P_KAPPA0, cart["kappa0"])):
        rep.scalar(f"identified {q}", "002 Table 2, eqs. (33)-(36)", paper, val, rtol=IDENT_RTOL,
                   tolerance="relative <= 1 %", explanation=synthetic)
    rep.scalar("identified kappa_0' with M_k [m/(V s)]", "002 Table 2", P_KAPPA0_M, cart["kappa0_prime"],
               rtol=IDENT_RTOL, tolerance="relative <= 1 %",
               explanation=synthetic + "By (33)-(36) kappa_0' = kappa_0; the rig's 2.4 % lower kappa_0' comes from "
                                       "what the simulated records do not contain (Coulomb friction, encoder cable "
                                       "drag; the seed's Figure 5).")
    rep.scalar("kappa_0 - kappa_0' discrepancy [%]", "002 section 2.5.2 ('a little more than 2 %')",
               100 * (1 - P_KAPPA0_M / P_KAPPA0), -100 * cart["kappa0_discrepancy"], atol=0.5,
               tolerance="|diff| <= 0.5 percentage point", otherwise=NOT_REPRODUCIBLE,
               explanation="A property of the rig (friction, cable), absent from the simulated records, where "
                           "kappa_0' = kappa_0 by construction; no rig data are available.")
    pend = res["pendulum"]
    rep.scalar("identified xi", "002 Table 3, eqs. (41), (46)", P_XI, pend["xi"], atol=0.5e-4,
               tolerance="printed 2 digits (|diff| <= 5e-5)",
               explanation=synthetic + "Table 4's B_p and J_p give xi = 0.00298 by (39), so the printed 0.0029 "
                                       "is not consistent with Table 4 either; synth's +0.8 % over 0.00298 is the "
                                       "B_p bias of the nonlinear decay.")
    rep.scalar("identified omega_n [rad/s]", "002 Table 3, eqs. (43), (41)", P_OMEGA_N, pend["omega_n"],
               rtol=IDENT_RTOL, tolerance="relative <= 1 %",
               explanation=synthetic + "Table 4's J_p gives omega_n = 4.7997 by (39); the printed 4.7726 is what "
                                       "the uncorrected method gives on the 0.39 rad decay (docs/identification.md).")
    ms = [r["m"] for r in pend.get("records", [])] or [None]
    rep.claim("extrema used per decay, m", "002 section 2.5.3", P_EXTREMA, ms,
              all(m == P_EXTREMA for m in ms), tolerance="exact")
    rep.scalar("B_p lower than the manufacturer's [%]", "002 section 2.5.4, Table 4 ('65 % lower')",
               P_BP_LOWER_PCT, 100 * (1 - par["B_p"] / P_BP_SUPPLIED), atol=0.5,
               tolerance="printed integer percent", explanation=synthetic)
    for rec in res["theil"]["records"]:
        name = f"{rec['experiment']} ({Path(rec['file']).name})"
        rep.claim(f"Theil H of the identified model, {name}", "002 section 2.5 records, 003 eq. (29) criterion",
                  "acceptable (H < 0.4)", float(rec["H"]), float(rec["H"]) < P_THEIL_THRESHOLDS[0],
                  tolerance="H < 0.4",
                  explanation="Seed 002 validates its model by plots (Figures 5-7); seed 003's statistic is "
                              "applied here. With the uncorrected procedures (+3.7 % J_p) the decays give "
                              "H = 0.19, still 'acceptable' (docs/identification.md section 5).")


# ---------------------------------------------------------------------------------------------
# seed 000
# ---------------------------------------------------------------------------------------------
def _seed000(rep: Report, *, jobs: int) -> None:
    import control

    from synth.plants import build_plant

    rep.seed = "000"
    progress("[reproduction] seed 000: furuta-lqr-appendix-c, furuta-lqr, furuta-pfl, furuta-sida-pbc ...")
    appc = solved("furuta-lqr-appendix-c", jobs).artifact
    rep.matrix("LQR gain on (C.5)-(C.6), Q = diag(3.6, 0, 14.6, 0.25), R = 5", "000 (C.9)-(C.11)", PC11_K,
               appc["controller"]["gains"][0], atol=0.01 * (1 + 1e-6),
               tolerance="one unit of the last printed digit (|diff| <= 0.01)",
               explanation="synth gives [-0.8485, -1.4512, 17.3252, 2.2973] (docs/references.md). The printed "
                           "2.29 is 2.2973 truncated, -0.85 is -0.8485 rounded, hence the tolerance of one unit.")
    derived = solved("furuta-lqr", jobs).artifact["model"]
    A_p, B_p = np.asarray(PC5_A, float), np.asarray(PC6_B, float).ravel()
    A_d, B_d = np.asarray(derived["A"], float), np.asarray(derived["B"], float).ravel()

    def invariant(A, B):
        return B[3] / (B[1] * A[3, 2] - B[3] * A[1, 2])

    plant = build_plant("furuta", "quanser")
    rep.scalar("B_4 / (B_2 A_43 - B_4 A_23) [s^2] (= l_1 / g in this model structure)", "000 (C.5)-(C.6), "
               "Tables 3.1-3.2", invariant(A_p, B_p), invariant(A_d, B_d), atol=0.5e-4,
               tolerance="printed digits of (C.5)-(C.6) (|diff| <= 5e-5)",
               explanation="Whatever the other parameters, this combination equals l_1 / g = "
                           f"{plant.l_1 / plant.g:.5f} s^2 (Table 3.1); the printed matrices give 0.0191 s^2, "
                           "which would need l_1 = 0.187 m: (C.5)-(C.6) follow from no reading of Tables 3.1-3.2. "
                           "The LQR of appendix C is reproduced on the printed matrices as their own case "
                           "(docs/references.md; docs/models.md section 2).")
    rep.scalar("damping ratio A_22 / B_2 = -(k_d + f_1) / k_v", "000 (C.5)-(C.6), (3.56)-(3.62)",
               A_p[1, 1] / B_p[1], A_d[1, 1] / B_d[1], atol=5e-4, tolerance="|diff| <= 5e-4 (2-decimal entries)",
               explanation="(C.5) puts the back-EMF damping on the arm only, unlike (3.61) (docs/models.md).")
    pol_p = max(np.linalg.eigvals(A_p).real)
    pol_d = max(np.linalg.eigvals(A_d).real)
    rep.scalar("unstable open-loop pole [1/s]", "000 (C.5), Figure C.1", pol_p, pol_d, atol=0.005,
               tolerance="2 decimals", explanation="The printed (C.5) is not the linearization of the model of "
                                                   "Tables 3.1-3.2 (row above); the poles differ by 3.5 %.")

    pfl = solved("furuta-pfl", jobs).artifact
    Kp, Kd = float(pfl["controller"]["Kp"]), float(pfl["controller"]["Kd"])
    roots = np.roots([1.0, Kd, Kp])
    rep.claim("PD on the linearized arm: poles of s^2 + K_d s + K_p", "000 (4.20), K_p = 10, K_d = 4",
              P420_POLES, _sorted_poles(roots), _pole_distance(P420_POLES, roots) <= 1e-9,
              tolerance="|diff| <= 1e-9")
    info = control.step_info(control.tf([Kp], [1.0, Kd, Kp]))
    order = "the seed says 'of the order of': within a factor of 2"
    for q, paper, val in (("rise time [s]", P420_RISE, info["RiseTime"]),
                          ("settling time (2 %) [s]", P420_SETTLING, info["SettlingTime"]),
                          ("overshoot [%]", P420_OVERSHOOT, info["Overshoot"])):
        rep.claim(f"step response of (4.20): {q}", "000 section 4.3, Figure 4.3", paper, float(val),
                  abs(math.log2(float(val) / paper)) <= 1.0, rel=float(val) / paper - 1, tolerance=order,
                  explanation="An order-of-magnitude figure read off a plot.")
    from synth.verify import verify_artifact

    pfl_chk = next(c for c in verify_artifact(pfl) if "theta_a" in c.name)
    rep.claim("collocated PFL from (4.21): |theta_a(10 s)| / peak", "000 section 4.3.1, (4.21), Figure 4.4",
              "theta_a -> 0 (pendulum uncontrolled)", float(pfl_chk.value), bool(pfl_chk.passed),
              tolerance="<= 1e-2 of the peak", explanation="")

    sida = solved("furuta-sida-pbc", jobs).artifact
    cond = sida["certificates"]["sida_conditions"]
    gains = sida["controller"]
    ratio = plant.coupling**2 / plant.pendulum_inertia
    k0_seed = gains["k_e"] + gains["k_a"] * gains["K_k"] + gains["k_u"] * gains["K_k"] * P540_RATIO
    rep.claim("K(0) of (5.38) with (5.42)-(5.45)", "000 (5.38)-(5.45) ('K(theta_u) negative')", "< 0",
              float(cond["K_at_0"]), cond["K_at_0"] < 0, tolerance="sign",
              explanation=f"The sign holds with Tables 3.1-3.2 (a^2/J_u = {ratio:.6f}), but only by the margin "
                          f"of rounding: with the seed's own design number 0.004, k_u = -800 gives K(0) = "
                          f"{k0_seed:+.2f} > 0, where M_d is not positive definite (docs/furuta-control.md "
                          "section 2).")
    rep.scalar("design number m_au^2 / m_uu", "000 (5.40)", P540_RATIO, ratio, atol=0.5e-3,
               tolerance="printed digits (|diff| <= 5e-4)",
               explanation="Within the printed digit, but the rounding decides the sign of K(0) (row above).")
    ku_bound = -(gains["k_e"] + gains["k_a"] * gains["K_k"]) / (gains["K_k"] * ratio)
    rep.scalar("bound on k_u for K(0) < 0", "000 (5.40)-(5.41)", P541_KU, ku_bound, atol=0.005,
               tolerance="printed 2 decimals",
               explanation="With the model's a^2/J_u = 0.004275, K(0) < 0 needs k_u < -779.7; the seed's "
                           "convention 'k_u > -833.33' is the side with K > 0 for its own 0.004. k_u = -800 works "
                           "on the model by the margin the rounding leaves (docs/furuta-control.md section 2).")
    rep.scalar("|theta_u| where (5.34) det M_d > 0 and (5.38) K != 0 hold [deg]",
               "000 section 5.2 ('possible only for theta_u in (-pi/2, pi/2)'), (5.34), (5.38)",
               P_CONDITIONS_DEG, cond["sign_change_deg"], atol=0.5, tolerance="|diff| <= 0.5 deg",
               explanation="K(theta_u) = k_e + k_a K_k + k_u K_k a^2 cos^2(theta_u) / J_u changes sign at 9.17 deg, "
                           "where (5.31) is singular; det M_d = k_e k_a k_u m_uu K, so M_d > 0 exactly where K < 0. "
                           "At +-pi/2 the curvature of (5.36) also vanishes "
                           "(docs/references.md; docs/furuta-control.md).")
    roa = sida["analysis"]["region_of_attraction"]
    why_roa = ("Simulated on the nonlinear model from rest, +-12 V, cut-off pi/4, dirty-derivative velocities, "
               "1 deg grid. The region is bounded by the sign change of K(theta_u) at 9.17 deg, where (5.31) is "
               "singular, not by the saturation (exact velocities give the same 9 deg); no consistent reading of "
               "the thesis gives 30 deg (docs/references.md; docs/furuta-control.md section 3).")
    rep.scalar("SIDA-PBC region of attraction |theta_u(0)| from rest [deg]", "000 section 5.2.1, Figures 5.2-5.5",
               P_ROA_DEG, roa["theta_u_deg"], atol=0.5 + float(roa["settings"]["step_deg"]),
               tolerance="grid step + 0.5 deg", explanation=why_roa)
    outcome = dict(zip([round(v, 6) for v in roa["grid_deg"]], roa["outcomes"]))
    for deg, paper in ((-15.0, "converged"), (36.0, "fell")):
        got = outcome.get(deg, "not on the grid")
        rep.claim(f"SIDA-PBC from rest at theta_u(0) = {deg:g} deg", "000 section 5.2.1, Figures 5.2, 5.5",
                  paper, got, got == paper, tolerance="same outcome",
                  explanation=why_roa if got != paper else "Beyond 9.17 deg every start falls within about 0.1 s.")
    cert = sida["analysis"]["sublevel_certificate"]
    rep.scalar("SIDA-PBC certified sublevel set of H_d (reduced dynamics (5.15)) [deg]", "000 (5.26)-(5.32)",
               P_ROA_DEG, cert["theta_u_deg"], atol=0.5, tolerance="|diff| <= 0.5 deg",
               explanation="dH_d/dt = -K_p z^2 holds on (5.15) (the garbled (5.27) re-derived), but H_d is a "
                           "Lyapunov function only where M_d > 0, |theta_u| < 9.17 deg; on the full model (friction, "
                           "centrifugal term) no sublevel set is certified (docs/furuta-control.md section 4).")
    lqr_roa = appc["analysis"]["region_of_attraction"]["theta_u_deg"]
    rep.missing("appendix-C LQR region of attraction, same terms as SIDA-PBC [deg]",
                "000 section 5.2.2 (LQR comparison on the rig), appendix C", "not reported", float(lqr_roa),
                explanation="The thesis compares with the LQR only on the rig ('both satisfactory'), without a "
                            "region; on the same terms as the SIDA-PBC sweep the appendix-C gain holds 39 deg, "
                            "bounded by the saturation (docs/furuta-control.md section 3).")
    lqr_cert = appc["analysis"]["sublevel_certificate"]["theta_u_deg"]
    rep.missing("appendix-C LQR certified sublevel set of x'Px [deg]", "000 appendix C", "not reported",
                float(lqr_cert),
                explanation="P from the Lyapunov equation of the printed gain on the derived linearization; the "
                            "Riccati P of the printed model certifies nothing on this model "
                            "(docs/furuta-control.md section 4).")


# ---------------------------------------------------------------------------------------------
# seed 003
# ---------------------------------------------------------------------------------------------
def _seed003(rep: Report, *, jobs: int) -> None:
    from benchmarks.pid_comparison import TABLE3_PLACEMENT_K, TABLE4_PLACEMENT_K
    from synth.analysis.reaction_wheel import offset_test, offset_voltage_bound, pulse_test
    from synth.controllers.reaction_wheel_pid import ReactionWheelPID
    from synth.controllers.state_feedback import StateFeedback
    from synth.identification.theil import theil
    from synth.plants import build_plant
    from synth.synthesis.pid import linear_closed_loop

    rep.seed = "003"
    progress("[reproduction] seed 003: rwp-place, rwp-pid-designed, rwp-pid-implemented ...")
    place = solved("rwp-place", jobs)
    art = place.artifact
    pl = art["plant"]
    plant = build_plant(pl["model"], pl.get("param_set"), pl.get("params") or {})
    A = np.asarray(art["model"]["A"], float)
    B = np.asarray(art["model"]["B"], float)
    ol = np.linalg.eigvals(A)
    rep.claim("open-loop poles of the linear model [1/s]", "003 (9)-(24), (28) (A as printed), Table 2",
              P28_POLES, _sorted_poles(ol), _pole_distance([complex(p) for p in P28_POLES], ol) <= 0.005,
              tolerance="2 decimals (|diff| <= 0.005)",
              explanation="Derived from (9)-(10), (14)-(24) with static friction neglected, as in section 3; "
                          "(26) and (28) are inconsistent in signs (rows below) (docs/references.md; docs/models.md).")
    rep.scalar("wheel pole A_44 of (26) as printed vs derived [1/s]", "003 (26), x_4 row", P26_A44, A[3, 3],
               atol=0.005, tolerance="2 decimals",
               explanation="(26) reads -(eta^2 k_t k_e - R_a B_eq)/(J_eq R_a); the correct term has + R_a B_eq "
                           "(as in (28)), so the printed wheel pole +8.36 is unstable (docs/references.md).")
    rep.scalar("B_2 of (28) as printed vs derived [rad/(V s^2)]", "003 (28)", P28_B2, B[1, 0], atol=0.5e-4,
               tolerance="printed 4 decimals",
               explanation="(28) prints -eta k_t; the correct entry is -eta k_t / (J R_a) (as in (26)) "
                           "(docs/references.md; docs/models.md section 3).")
    K3 = np.array([TABLE3_PLACEMENT_K])
    ev3 = np.linalg.eigvals(A - B @ K3)
    dom3 = max(ev3, key=lambda z: z.imag)
    rep.claim("closed-loop pair of Table 3's placement gains [1/s]", "003 section 4, (37), Table 3",
              P_PLACE_PAIR, complex(dom3), _pole_distance([P_PLACE_PAIR, P_PLACE_PAIR.conjugate()], ev3) <= 0.005,
              tolerance="2 decimals", otherwise=NOT_REPRODUCIBLE,
              explanation=f"K = {list(TABLE3_PLACEMENT_K)} gives eig(A - B K) = "
                          f"{render(_sorted_poles(ev3))}: unstable and nowhere near -6.72 +- 12.9j, on this model "
                          "and on every sign variant tried (docs/references.md; docs/pid.md section 2).")
    K4 = np.array([TABLE4_PLACEMENT_K])
    ev4 = np.linalg.eigvals(A - B @ K4)
    rep.claim("Table 4 placement gains stabilize the linear model (max Re s)", "003 Table 4, section 5.1",
              "stable (max Re s < 0)", float(ev4.real.max()), ev4.real.max() < 0, tolerance="max Re s < 0",
              otherwise=NOT_REPRODUCIBLE,
              explanation=f"eig(A - B K) = {render(_sorted_poles(ev4))}: unstable on the model (docs/pid.md). "
                          "The seed retuned its gains on the rig; they hold the rig, not this model.")
    T = float(art["sampling_period"])
    zc = np.array([complex(*z) for z in art["certificates"]["closed_loop_eigenvalues"]])
    sc = np.log(zc) / T
    rep.claim("our placement on the exact ZOH model: dominant pair [1/s]", "003 section 4 (plants/rwp-place.toml)",
              P_PLACE_PAIR, complex(max(sc, key=lambda z: z.imag)),
              _pole_distance([P_PLACE_PAIR, P_PLACE_PAIR.conjugate()], sc) <= 1e-6, tolerance="|diff| <= 1e-6",
              explanation="The other two poles are ours (-10 and a slow -1 for the wheel angle, or the 10 V pulse "
                          "saturates the motor).")

    pid_specs = {}
    for name in ("rwp-pid-designed", "rwp-pid-implemented"):
        s = solved(name, jobs)
        raw = s.spec.raw
        pid_specs[name] = (s.artifact, ReactionWheelPID.from_dict(raw["design"], period=raw["sampling"]["period"]))
    _a3, pid3 = pid_specs["rwp-pid-designed"]
    z3 = linear_closed_loop(plant.linearize(), pid3, include_wheel_angle=False)
    outer = z3[np.argmax(np.abs(z3))]
    rep.claim("Table 3 PID: largest |z| of the sampled linear closed loop", "003 sections 4-5, Table 3",
              "stable (|z| < 1, t_c <= 5 s)", float(abs(outer)), abs(outer) < 1, tolerance="|z| < 1",
              otherwise=NOT_REPRODUCIBLE,
              explanation=f"The pair z = {_num(complex(outer.real, abs(outer.imag)))} (conjugate) lies outside "
                          "the unit circle (s = 2.88 +- 2.46j), in the only stable reading of the two loops "
                          "(V = C1 + C2, errors measured minus reference) (docs/references.md; docs/pid.md).")
    a4, pid4 = pid_specs["rwp-pid-implemented"]
    z4 = linear_closed_loop(plant.linearize(), pid4, include_wheel_angle=False)
    rep.claim("Table 4 PID: largest |z| of the sampled linear closed loop", "003 section 5.1, Table 4",
              "stable (|z| < 1)", float(np.abs(z4).max()), np.abs(z4).max() < 1 - 1e-9, tolerance="|z| < 1",
              explanation="The pendulum pair is stable (z = 0.9741 +- 0.1334j) but z = 1 remains: with Ki_2 = 0 "
                          "and the integral on Theta, nothing regulates the wheel speed (docs/pid.md section 2).")

    progress("[reproduction] seed 003: pulse and offset tests on the nonlinear plant ...")
    sat = float(a4["controller"]["saturation"])
    r4 = pulse_test(plant, pid4.with_saturation(sat), saturation=sat, t_final=10.0, late_from=2.2)
    rep.scalar("Table 4 PID, 10 V 0.1 s pulse: first excursion [rad]", "003 section 5.1, Figures 8, 10",
               P_PID_EXCURSION, r4.first_peak, atol=0.5e-4, tolerance="printed 4 decimals",
               explanation=f"{1 - r4.first_peak / P_PID_EXCURSION:.0%} smaller, same sign. "
                           "The model was identified with Theil H between 0.09 and 0.21; "
                           "the seed fixes neither the pulse polarity nor the start state (-10 V gives +0.0064 rad; "
                           "a start at the friction-shifted rest -0.0057 rad) (docs/pid.md section 3).")
    rep.claim("Table 4 PID, pulse: max |Theta| from 2.2 s [rad]", "003 section 5.1", f"<= {P_PID_LATE:g}",
              r4.late_error, r4.late_error <= P_PID_LATE, tolerance="<= 0.0003 rad")
    rep.claim("Table 4 PID, pulse: settling time within 0.0003 rad [s]", "003 sections 4, 5.1 (t_c <= 5 s)",
              f"<= {P_TC:g}", r4.settling_time, r4.settling_time is not None and r4.settling_time <= P_TC,
              tolerance="<= 5 s")
    rep.claim("Table 4 PID, pulse: pendulum held for 10 s at +-12 V", "003 section 5.1, Figures 8, 10",
              "held", f"fell at {r4.t_end:.2f} s" if r4.fell else "held", not r4.fell, tolerance="no fall",
              otherwise=NOT_REPRODUCIBLE,
              explanation="The static friction bias of (12) (-0.02 N m at rest) must be balanced by the wheel, "
                          "which accelerates at about 3.4 rad/s^2 while nothing regulates its speed; the voltage "
                          "ramps by about 2 V/s, saturates at 12 V and the pendulum falls (docs/pid.md section 2). "
                          "The seed's figures show the first seconds only.")
    rep.claim("Table 4 PID, pulse: wheel speed where the run ends [rad/s]", "003 section 4 (C_2 regulates the "
              "wheel speed)", "regulated (-> 0)", r4.wheel_speed_end, abs(r4.wheel_speed_end) < 0.1,
              tolerance="|dTheta_r| < 0.1 rad/s", otherwise=NOT_REPRODUCIBLE,
              explanation="Kp_2 = 0.5 alone leaves a double z = 1: the wheel speed drifts (row above).")
    ctrl_place = StateFeedback(np.asarray(art["controller"]["gains"][0], float))
    rp = pulse_test(plant, ctrl_place, saturation=sat, t_final=10.0, late_from=1.8)
    diff_gains = ("The seed's figure is for its own placement gains, which are unstable on the model (rows above); "
                  "ours places the same dominant pair, so the comparison is of behaviour only. ")
    rep.scalar("placement, pulse: first excursion [rad]", "003 section 5.1, Figures 9, 10", P_AAP_EXCURSION,
               rp.first_peak, atol=0.5e-4, tolerance="printed 4 decimals",
               explanation=diff_gains + f"Ours: {'opposite' if rp.first_peak * P_AAP_EXCURSION < 0 else 'the same'} "
                                       "sign (the seed fixes no polarity), "
                                       f"{abs(rp.first_peak) / P_AAP_EXCURSION - 1:+.0%} in size.")
    rep.claim("placement, pulse: max |Theta| from 1.8 s [rad]", "003 section 5.1", f"<= {P_AAP_LATE:g}",
              rp.late_error, rp.late_error <= P_AAP_LATE, tolerance="<= 0.0003 rad",
              explanation=diff_gains + "Without integral action ours rests at the friction-shifted "
                                       "Theta* = -1.5 mrad (plant.rest_equilibrium()).")
    vmin = offset_voltage_bound(plant, P_OFFSET0)
    r4o = offset_test(plant, pid4.with_saturation(sat), theta0=P_OFFSET0, saturation=sat, t_final=10.0)
    rep.claim("Table 4 PID, start 0.086 rad away, +-12 V: error after 5 s [rad]", "003 section 5.1, Figures 11, 13",
              P_PID_OFFSET, f"fell at {r4o.t_end:.2f} s" if r4o.fell else r4o.late_error,
              (not r4o.fell) and r4o.late_error <= P_PID_OFFSET + 0.5e-4, tolerance="printed 4 decimals",
              otherwise=NOT_REPRODUCIBLE,
              explanation=f"No controller can bring this start back with less than {vmin:.1f} V: the wheel torque "
                          "J_eq dTheta_r' is bounded by the wheel speed the motor can reach (offset_voltage_bound); "
                          "at 12 V the stall torque barely equals the gravity torque at 0.086 rad. The seed states "
                          "no saturation level (docs/references.md; docs/pid.md section 3).")
    hi = 60.0
    r4h = offset_test(plant, pid4.with_saturation(hi), theta0=P_OFFSET0, saturation=hi, t_final=10.0)
    rph = offset_test(plant, ctrl_place, theta0=P_OFFSET0, saturation=hi, t_final=10.0)
    rep.scalar(f"Table 4 PID, start 0.086 rad, +-{hi:g} V: max |Theta| after 5 s [rad]", "003 section 5.1",
               P_PID_OFFSET, r4h.late_error, atol=0.5e-4, tolerance="printed 4 decimals",
               explanation="At a limit that lets the start be held at all (rows above), the integral on Theta "
                           "brings the angle closer than the rig did (no encoder quantization, dead zone or noise "
                           "in the model); the wheel speed still drifts (docs/pid.md section 3).")
    rep.scalar(f"placement, start 0.086 rad, +-{hi:g} V: max |Theta| after 5 s [rad]", "003 section 5.1",
               P_AAP_OFFSET, rph.late_error, atol=0.5e-4, tolerance="printed 4 decimals",
               explanation=diff_gains + "Ours rests at the friction-shifted -1.5 mrad.")
    theta_star = float(plant.rest_equilibrium()[0][0])
    rep.scalar("shift of the upright rest angle by the static friction (12) [rad]", "003 section 5.1 ('a "
               "difference of only 0.0009 rad', linear vs nonlinear)", P_LIN_NONLIN, abs(theta_star), atol=0.5e-4,
               tolerance="printed 4 decimals",
               explanation="Eq. (12) as printed gives f_p(0) = (alpha1 - alpha2)/2 = -0.02 N m at rest, which moves "
                           "the rest point to arcsin(f_p(0)/(m g l)) = -1.5 mrad; the seed's 0.0009 rad is a "
                           "difference read between plotted responses (docs/references.md; docs/models.md section 3).")

    thr = identified()["theil"]["thresholds"]
    rep.matrix("Theil's H thresholds (acceptable / reasonably acceptable)", "003 section 3.4, eq. (29)",
               P_THEIL_THRESHOLDS, [thr["acceptable_below"], thr["reasonably_acceptable_up_to"]], atol=0.0,
               tolerance="exact")
    t = np.linspace(0.0, 10.0, 1001)
    rho = np.sin(2.0 * t) * np.exp(-0.1 * t)
    rep.matrix("Theil's H for a perfect and the worst prediction", "003 section 3.4 ('H between 0 and 1')",
               [0.0, 1.0], [theil(rho, rho), theil(rho, -rho)], atol=1e-12, tolerance="|diff| <= 1e-12")
    for what, paper in P_THEIL_RIG.items():
        rep.missing(f"Theil's H of the {what}", "003 section 3.4, eq. (29)", paper, None,
                    explanation="Computed by the seed on its own rig's frequency-sweep records, which are not "
                                "available; synth ships no reaction-wheel records. synth.identification.theil "
                                "implements eq. (29) (rows above).")


# ---------------------------------------------------------------------------------------------
# output
# ---------------------------------------------------------------------------------------------
COLUMNS = ("seed", "quantity", "source", "paper", "synth", "relative_difference", "tolerance", "status",
           "explanation")


def build_rows(*, jobs: int, quick: bool) -> list[Row]:
    """Every row of the report, in the order of the tables (seed 002, 000, 003)."""
    import time

    rep = Report()
    for label, part in (("seed 002, switched H2", lambda: _seed002_ip02(rep, jobs=jobs, quick=quick)),
                        ("seed 002, identification", lambda: _seed002_identification(rep)),
                        ("seed 000", lambda: _seed000(rep, jobs=jobs)),
                        ("seed 003", lambda: _seed003(rep, jobs=jobs))):
        t0 = time.perf_counter()
        part()
        progress(f"[reproduction] {label}: {time.perf_counter() - t0:.1f} s")
    return rep.rows


def _md_cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def _rel_text(r: float | None) -> str:
    return "-" if r is None or not math.isfinite(r) else f"{r:+.2e}"


def render_markdown(rows: list[Row], *, quick: bool, seconds: float) -> str:
    import synth

    today = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# Reproduction report",
        "",
        (f"Generated by `python -m benchmarks{' --quick' if quick else ''}` on {today}, synth "
        f"{synth.__version__}, {machine()} ({seconds:.0f} s). Do not edit by hand."),
        "",
        ("Every quantitative claim of the three seed documents next to what `synth` computes from the shipped "
        "specs (`plants/*.toml`) and identification records (`plants/data/`), through the public pipeline. Paper "
        "values are constants of `benchmarks/reproduction.py`, each with its equation or table; synth values are "
        "computed at run time. Each row names its tolerance; where the paper prints a number the status is "
        "computed from the difference: **reproduced** within the tolerance, otherwise **differs, explained** or "
        "**not reproducible, explained**, with the explanation (see `docs/references.md` and the `docs/` pages). "
        "Relative difference: (synth - paper) / |paper| for a number, max |diff| / max |paper| for a matrix. "
        "Matrices are written row by row, rows separated by `;`. The gains of seed 002 are compared in its "
        "convention u = K x (synth's u = -K x, negated). The same rows are in `reproduction.csv` and "
        "`reproduction.json`."),
    ]
    if quick:
        lines += ["", "`--quick`: the Theorem 3 'as printed' grid uses step 0.5 instead of 0.1; every row is kept."]
    for seed, title in SEEDS.items():
        sub = [r for r in rows if r.seed == seed]
        if not sub:
            continue
        lines += ["", f"## {title}", "",
                  "| quantity | source | paper | synth | rel. diff. | tolerance | status | explanation |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in sub:
            lines.append("| " + " | ".join(_md_cell(x) for x in (
                r.quantity, r.source, render(r.paper), render(r.synth), _rel_text(r.relative_difference),
                r.tolerance, f"**{r.status}**", r.explanation or "")) + " |")
    lines += ["", "## Summary", "", "| status | rows |", "|---|---|"]
    for status, n in count_by_status(rows).items():
        lines.append(f"| {status} | {n} |")
    lines.append(f"| total | {len(rows)} |")
    return "\n".join(lines) + "\n"


def count_by_status(rows: list[Row]) -> dict[str, int]:
    counts = {s: 0 for s in STATUSES}
    for r in rows:
        counts[r.status] = counts.get(r.status, 0) + 1
    return counts


def write_csv(rows: list[Row], path: Path) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for r in rows:
            rel = "" if r.relative_difference is None else repr(float(r.relative_difference))
            w.writerow([r.seed, r.quantity, r.source, render(r.paper), render(r.synth), rel, r.tolerance,
                        r.status, r.explanation])


def run(out: Path, *, jobs: int, repeat: int, quick: bool) -> list[Path]:
    """Write ``reproduction.md``, ``reproduction.csv`` and ``reproduction.json`` under ``out``.

    ``repeat`` is unused (nothing here is timed); ``quick`` only coarsens the one extra grid.
    """
    import time

    t0 = time.perf_counter()
    rows = build_rows(jobs=jobs, quick=quick)
    seconds = time.perf_counter() - t0
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    md, csv_path, js = out / "reproduction.md", out / "reproduction.csv", out / "reproduction.json"
    md.write_text(render_markdown(rows, quick=quick, seconds=seconds))
    write_csv(rows, csv_path)
    js.write_text(json.dumps([r.as_dict() for r in rows], indent=1, allow_nan=False) + "\n")
    return [md, csv_path, js]
