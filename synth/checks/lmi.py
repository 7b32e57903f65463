"""Verification rows of the a-posteriori Lyapunov-Metzler check
(:func:`synth.problems.lmi_check.check_lm_h2_lmi`)."""

from __future__ import annotations

from synth import tolerances
from synth.checks.rows import Check
from synth.problems.lmi_check import LMICheck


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
