"""The seeds' figures, regenerated from the shipped specs: ``figures/*.png`` and ``figures.md``.

Each figure is drawn from a spec solved through the public pipeline
(:func:`benchmarks.common.solved`, shared with the other parts of ``python -m
benchmarks``) or from ``synth identify`` (:func:`benchmarks.common.identified`), with the
plotting functions of :mod:`synth.plot`, :func:`synth.roa.plot_basins` and
:func:`synth.identification.run.plot_identification`.  Every PNG is titled with the seed
figure it regenerates; ``figures.md`` shows them with captions whose numbers are measured
in the same run (none is typed in), next to the seed's printed value where it has one.

``quick`` shortens the drift run of the reaction-wheel PID and thins the recorded points;
every file is still written.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import identified, machine, progress, solved, spec_path
from synth.plants import Furuta

#: The seed documents.
SEED_000 = "seed 000 (Furuta pendulum thesis)"
SEED_002 = "seed 002 (Quanser IP02 cart-pole report)"
SEED_003 = "seed 003 (reaction-wheel pendulum paper)"
#: The seed-003 disturbance test (section 5.1): 10 V on the motor for 0.1 s, at rest upright.
PULSE_V, PULSE_S = 10.0, 0.1
#: The seed-003 window of both tests [s] (its criterion: settled within 5 s).
PULSE_WINDOW = 5.0
#: The seed-003 initial-condition test (section 5.1) [rad].
OFFSET_RAD = 0.086
#: Voltage limit of the reaction-wheel runs (the seed states none; docs/pid.md).
RWP_SATURATION = 12.0
#: A limit high enough for the 0.086 rad start (it needs about 25 V, docs/pid.md).
RWP_HIGH_SATURATION = 60.0
DEG = 180.0 / math.pi


@dataclass(frozen=True)
class Figure:
    """One regenerated figure: its file, the seed figure, what it shows and what was measured."""

    name: str
    title: str
    seed: str
    spec: str
    shows: str
    measured: str
    values: dict[str, Any] = field(default_factory=dict)

    @property
    def file(self) -> str:
        return f"figures/{self.name}.png"

    def markdown(self) -> str:
        return "\n".join([
            f"## {self.title}", "",
            f"![{self.title}]({self.file})", "",
            f"*Regenerates:* {self.seed}. *From:* {self.spec}.", "",
            self.shows, "",
            f"*Measured in this run:* {self.measured}", "",
        ])


def _save_fig(fig, path: Path, title: str) -> Path:
    import matplotlib.pyplot as plt

    fig.suptitle(title, fontsize=10)
    if fig.get_layout_engine() is None:  # a figure laid out by its own engine keeps it
        fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _spec_ref(name: str) -> str:
    return f"`plants/{name}.toml`"


# -- seed 002 ----------------------------------------------------------------------------------
def fig_cost_grid(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 002 Figure 8: guaranteed H2 cost over the (p, q) grid with the best single-mode plane."""
    from synth.plot import plot_cost_grid

    art = solved("ip02-networked-h2", jobs).artifact
    title = f"seed 002 Figure 8 ({art['name']}): guaranteed H2 cost over the Lyapunov-Metzler grid"
    plot_cost_grid(dict(art, name=f"seed 002 Figure 8 ({art['name']})"), figdir / "ip02-cost-grid.png")
    grid = art["grid"]
    C = np.array([[np.nan if v is None else v for v in row] for row in grid["cost"]], float)
    single = min(c for c in art["costs"]["per_mode"] if c is not None)
    best = grid["best"]
    below = int(np.count_nonzero(np.isfinite(C) & (C < single)))
    g = art["costs"]["guaranteed"]
    return Figure(
        "ip02-cost-grid", title, f"{SEED_002}, Figure 8 (section 3.3)", _spec_ref("ip02-networked-h2"),
        "Left: the guaranteed cost of Theorem 3 at every Metzler matrix of the grid (step 0.1), with the "
        "contour where it equals the best single-mode H2 cost (the plane of the seed's 3-D plot) and the "
        "optimum starred; right: the same surface against the plane.",
        f"best guaranteed cost {g:.4f} at (p, q) = ({best['p']:g}, {best['q']:g}) (seed: 0.0619 at (0, 0)); "
        f"best single-mode H2 cost {single:.4f} (seed: 0.0802); {below} of {C.size} grid points lie below "
        "the plane.",
        {"guaranteed": g, "p": best["p"], "q": best["q"], "best_single": single, "below": below,
         "points": int(C.size)},
    )


def fig_switched_vs_single(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 002 Figure 9: the switched loop against each single-mode H2 loop, with sigma."""
    from synth.checks.rebuild import rebuild
    from synth.checks.switched import switched_vs_single_of
    from synth.plot import axis_labels, plot_switched_vs_single

    art = solved("ip02-networked-h2", jobs).artifact
    rb = rebuild(art)
    t_final = float((art.get("simulation") or {}).get("t_final") or 30.0)
    trs = switched_vs_single_of(rb, t_final=t_final)
    title = "seed 002 Figure 9: switched vs single-mode H2 (sampled linear model, T = 0.1 s)"
    states, inputs = axis_labels(rb.model, rb.plant)
    plot_switched_vs_single(trs, states, figdir / "ip02-switched-vs-single.png", title=title, input_names=inputs)
    sw = trs["switched"]
    singles = {k: v.cost for k, v in trs.items() if k != "switched"}
    g = art["costs"]["guaranteed"]
    return Figure(
        "ip02-switched-vs-single", title, f"{SEED_002}, Figure 9 (section 3.3)", _spec_ref("ip02-networked-h2"),
        f"The four states and the input of the switched loop (solid) and of the H2-optimal design of each "
        f"mode alone (dashed) from x0 = 4 degrees of pendulum, over the report's {t_final:g} s, and the "
        "switching signal sigma of the rule argmin_i x'P_i x. Each cost is the one its design minimizes "
        "(z_sigma for the switched loop), integrated along the continuous plant.",
        f"switched cost {sw.cost:.4f} under the guarantee {g:.4f} (the report's 0.0394 is not reproduced by "
        "its printed design either, README); " + ", ".join(f"{k} {c:.4f}" for k, c in singles.items())
        + f" (seed: 0.1074, 0.0802); {sw.switches} switches in {t_final:g} s.",
        {"switched": sw.cost, "guaranteed": g, "singles": list(singles.values()), "switches": sw.switches},
    )


def fig_identification(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 002 Figures 5-6: the identification records against the identified model."""
    from synth.identification.run import plot_identification

    res = identified()
    title = "seed 002 Figures 5-6: cart step and pendulum free decay, data vs identified model"
    plot_identification(dict(res, name=title), spec_path("ip02-identification"), figdir / "ip02-identification.png")
    par = res["parameters"]
    ref = (res.get("reference") or {}).get("relative_difference") or {}
    worst = max(ref, key=lambda k: abs(ref[k])) if ref else None
    H = [r["H"] for r in res["theil"]["records"]]
    worst_txt = (f"largest difference from Table 4 {100 * abs(ref[worst]):.2f} % ({worst}); " if worst else "")
    return Figure(
        "ip02-identification", title, f"{SEED_002}, Figures 5 and 6 (section 2.5)", _spec_ref("ip02-identification"),
        "Top: the cart speed (differentiated encoder) after the 4 V step, without and with the added mass "
        "M_k, against the identified first-order model; bottom: the two locked-cart pendulum free decays "
        "against the identified linear pendulum, with the extrema the procedure uses. The records are "
        "simulated from Table 4 (quantized and noisy), so the fit is checked against known values.",
        f"A_eq {par['A_eq']:.4f}, B_eq {par['B_eq']:.4f}, M_eq {par['M_eq']:.4f}, B_p {par['B_p']:.3g}, "
        f"J_p {par['J_p']:.4g} (Table 4: 1.2923, 7.22, 1.2739, 0.00084, 0.0066); {worst_txt}"
        f"Theil's H from {min(H):.4f} to {max(H):.4f} (seed 003 eq. (29): below 0.4 is a good model).",
        {"parameters": par, "worst": worst, "H": H},
    )


# -- seed 000 ----------------------------------------------------------------------------------
def _furuta_law(art: dict[str, Any]):
    from synth.checks.rebuild import rebuild
    from synth.controllers.furuta import controller_from_design

    rb = rebuild(art)
    ctrl = controller_from_design(rb.plant, dict(art["design"]), cutoff=art["controller"].get("cutoff"))
    return rb, ctrl


def fig_region_of_attraction(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 000 section 5.2.1 (Figures 5.2-5.5): regions of attraction, SIDA-PBC vs appendix-C LQR."""
    from synth.analysis.furuta_roa import BasinSlice, RegionOfAttraction
    from synth.plot import plot_basins

    arts = [solved(n, jobs).artifact for n in ("furuta-sida-pbc", "furuta-lqr-appendix-c")]
    sweeps = [RegionOfAttraction.from_dict(a["analysis"]["region_of_attraction"]) for a in arts]
    slices = [BasinSlice.from_dict(a["analysis"]["basin_slice"]) for a in arts if "basin_slice" in a["analysis"]]
    certs = [a["analysis"].get("sublevel_certificate") or {} for a in arts]
    title = "seed 000 Figures 5.2-5.5 / section 5.2.1: region of attraction, SIDA-PBC vs appendix-C LQR"
    fig = plot_basins(sweeps, slices, reference_deg=30.0)
    _save_fig(fig, figdir / "furuta-region-of-attraction.png", title)
    s, lq = sweeps
    return Figure(
        "furuta-region-of-attraction", title,
        f"{SEED_000}, section 5.2.1 with Figures 5.2-5.5 (its region of 30 deg) and appendix C",
        f"{_spec_ref('furuta-sida-pbc')} and {_spec_ref('furuta-lqr-appendix-c')} (their `[analysis]` tables)",
        "Top: every start theta_u(0) from rest on the 1-degree grid (o converged upright, x fell past the "
        "rig's pi/4 cut-off or did not settle), +-12 V, velocities from the dirty derivative s/(0.05 s + 1); "
        "dashed: the thesis' 30 degrees. Bottom: slices over (theta_u(0), theta_u'(0)) with the arm at rest "
        "(green converges).",
        f"SIDA-PBC holds |theta_u(0)| <= {s.theta_u_deg:g} deg, the appendix-C LQR <= {lq.theta_u_deg:g} deg "
        f"(thesis: 30 deg for SIDA-PBC); certified sublevel sets reach {certs[0].get('theta_u_deg', 0):.1f} deg "
        f"(H_d, bounded where K(theta_u) = 0) and {certs[1].get('theta_u_deg', 0):.1f} deg (x'Px); "
        + ", ".join(f"{sl.label} slice {100 * sl.fraction:.0f} % converged" for sl in slices) + ".",
        {"sida_deg": s.theta_u_deg, "lqr_deg": lq.theta_u_deg,
         "sida_cert_deg": certs[0].get("theta_u_deg"), "lqr_cert_deg": certs[1].get("theta_u_deg")},
    )


def fig_sida_starts(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 000 Figures 5.2-5.5: SIDA-PBC from the thesis' starts, and from the edge of our region."""
    from synth.plot import Panel, plot_runs
    from synth.simulate import simulate

    art = solved("furuta-sida-pbc", jobs).artifact
    rb, ctrl = _furuta_law(art)
    roa = art["analysis"]["region_of_attraction"]["theta_u_deg"]
    sat = art["simulation"]["saturation"]
    starts = {f"{roa:g} deg (edge of our region)": math.radians(roa), "pi/12 = 15 deg (Fig. 5.2)": math.pi / 12,
              "pi/6 = 30 deg (Fig. 5.3)": math.pi / 6, "pi/5 = 36 deg (Fig. 5.5)": math.pi / 5}
    runs, falls = {}, {}
    for label, th in starts.items():
        tr = simulate(rb.plant.dynamics, ctrl, np.array([0.0, 0.0, th, 0.0]), t_final=10.0, saturation=sat,
                      angle_limits={2: math.pi / 2}, n_inputs=1, n_points=1000 if quick else 4000)
        runs[label] = tr
        falls[label] = tr.t_end if tr.status in ("fell", "diverged") else None
    title = "seed 000 Figures 5.2-5.5: SIDA-PBC from the thesis' initial pendulum angles"
    plot_runs(runs, [Panel("theta_u [deg]", ("x", 2), DEG, ylim=(-15, 95)), Panel("theta_a [deg]", ("x", 0), DEG),
                     Panel("v_a [V]", ("u", 0))], figdir / "furuta-sida-pbc-starts.png", title=title,
             xlim=(0.0, 3.0), held=False)
    fell = {k: v for k, v in falls.items() if v is not None}
    edge = next(iter(runs.values()))
    return Figure(
        "furuta-sida-pbc-starts", title, f"{SEED_000}, Figures 5.2-5.5 (section 5.2.1)", _spec_ref("furuta-sida-pbc"),
        "SIDA-PBC (5.31) with the gains (5.42)-(5.45) on the nonlinear pendulum from rest at the thesis' test "
        "angles pi/12 and pi/6 (which it reports as held) and pi/5 (reported to fail), and at the edge of the "
        "region found here; +-12 V, dirty-derivative velocities, runs stopped when |theta_u| passes 90 deg "
        "(pi/4 itself, Figure 5.4, is the rig's cut-off); first 3 s of 10.",
        f"from {roa:g} deg the loop is {edge.status} (|theta_u| = {abs(edge.x[-1, 2]) * DEG:.2g} deg at "
        f"{edge.t_end:g} s); "
        + ("; ".join(f"from {k.split(' (')[0]} it falls after {v:.2f} s" for k, v in fell.items()) or "none falls")
        + " (thesis: pi/12 and pi/6 held).",
        {"edge_status": edge.status, "falls": fell},
    )


def fig_pfl(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 000 Figure 4.4: collocated PFL with the PD K_p = 10, K_d = 4, pendulum free to swing."""
    from synth.plot import plot_trajectory
    from synth.simulate import simulate

    art = solved("furuta-pfl", jobs).artifact
    rb, ctrl = _furuta_law(art)
    sim = art["simulation"]
    t_final = float(sim.get("t_final") or 10.0)
    tr = simulate(rb.plant.dynamics, ctrl, rb.x0, t_final=t_final, x_eq=rb.x_eq, u_eq=rb.u_eq,
                  saturation=sim.get("saturation"), n_inputs=1, n_points=600 if quick else 1500)
    title = "seed 000 Figure 4.4: collocated partial feedback linearization, PD Kp = 10, Kd = 4"
    plot_trajectory(tr, Furuta.labels()[0], ["v_a [V]"], figdir / "furuta-pfl.png", title=title)
    ratio = abs(tr.x[-1, 0]) / abs(rb.x0[0])
    return Figure(
        "furuta-pfl", title, f"{SEED_000}, Figure 4.4 (section 4.3.1, initial state (4.21))", _spec_ref("furuta-pfl"),
        "The collocated law (4.7)-(4.12) on the nonlinear pendulum from theta_a(0) = -5 pi / 12 with the pendulum "
        "upright at rest: the arm follows theta_a'' = -10 theta_a - 4 theta_a' (poles -2 +- j sqrt 6) while the "
        "uncontrolled internal dynamics let the pendulum fall and swing, as in the thesis; +-12 V, exact "
        "velocities.",
        f"theta_a(t_f) / theta_a(0) = {ratio:.1e} after {tr.t_end:g} s; the pendulum swings through "
        f"|theta_u| up to {np.abs(tr.x[:, 2]).max() * DEG:.0f} deg; peak |v_a| {np.abs(tr.u).max():.2f} V.",
        {"ratio": ratio, "theta_u_max_deg": float(np.abs(tr.x[:, 2]).max() * DEG),
         "u_max": float(np.abs(tr.u).max())},
    )


def fig_lqr_appendix_c(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 000 Figures 5.18-5.22: the appendix-C LQR (C.11) on the nonlinear pendulum."""
    from synth.checks.rebuild import rebuild
    from synth.plot import plot_trajectory
    from synth.simulate import simulate

    art = solved("furuta-lqr-appendix-c", jobs).artifact
    rb = rebuild(art)
    sat = art["simulation"].get("saturation")
    tr = simulate(rb.plant.dynamics, rb.controller, rb.x0, t_final=10.0, x_eq=rb.x_eq, u_eq=rb.u_eq,
                  saturation=sat, angle_limits={2: math.pi / 2}, converge_tol=1e-2,
                  n_points=600 if quick else 1500)
    title = "seed 000 Figures 5.18-5.22: appendix-C LQR (C.11) on the nonlinear pendulum"
    plot_trajectory(tr, Furuta.labels()[0], ["v_a [V]"], figdir / "furuta-lqr-appendix-c.png", title=title)
    off = np.nonzero(np.abs(tr.x[:, 2]) >= 0.01 * abs(rb.x0[2]))[0]
    settle = float(tr.t[off[-1] + 1]) if off.size and off[-1] + 1 < tr.t.size else None
    K = np.ravel(art["controller"]["gains"][0])
    return Figure(
        "furuta-lqr-appendix-c", title, f"{SEED_000}, Figures 5.18-5.22 (appendix C, gain (C.11))",
        _spec_ref("furuta-lqr-appendix-c"),
        "The four states (Figures 5.18-5.21) and the voltage (Figure 5.22) of u = -Kx, K designed on the printed "
        "model (C.5)-(C.6), applied to the nonlinear pendulum (3.55)+(3.60) from 0.1 rad of pendulum at rest, "
        "+-12 V, exact velocities (the thesis' runs add disturbances not specified in the text).",
        f"K = [{', '.join(f'{k:.2f}' for k in K)}] (seed (C.11): [-0.85, -1.45, 17.33, 2.29]); {tr.status}; "
        + (f"|theta_u| within 1 % of its start from {settle:.2f} s; " if settle is not None else "")
        + f"peak |v_a| {np.abs(tr.u).max():.2f} V.",
        {"K": K.tolist(), "status": tr.status, "settle": settle, "u_max": float(np.abs(tr.u).max())},
    )


def fig_control_signals(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 000 Figure 5.17: control signals of SIDA-PBC and the LQR on the same test."""
    from synth.checks.rebuild import rebuild
    from synth.controllers.furuta import filtered
    from synth.plot import Panel, plot_runs
    from synth.simulate import simulate

    art_s = solved("furuta-sida-pbc", jobs).artifact
    rb, sida = _furuta_law(art_s)
    art_l = solved("furuta-lqr-appendix-c", jobs).artifact
    T = float(art_s["design"].get("filter_time") or 0.05)
    lqr = filtered(rebuild(art_l).controller, T)
    sat = art_s["simulation"]["saturation"]
    runs = {}
    for label, ctrl in (("SIDA-PBC", sida), ("appendix-C LQR", lqr)):
        runs[label] = simulate(rb.plant.dynamics, ctrl, rb.x0, t_final=10.0, saturation=sat, n_inputs=1,
                               angle_limits={2: math.pi / 4}, n_points=1500 if quick else 4000)
    title = "seed 000 Figure 5.17: control signals of SIDA-PBC and the appendix-C LQR, same start"
    plot_runs(runs, [Panel("v_a [V]", ("u", 0)), Panel("theta_u [deg]", ("x", 2), DEG),
                     Panel("theta_a [deg]", ("x", 0), DEG)], figdir / "furuta-control-signals.png", title=title,
              xlim=(0.0, 3.0), held=False)
    peaks = {k: float(np.abs(v.u).max()) for k, v in runs.items()}
    return Figure(
        "furuta-control-signals", title, f"{SEED_000}, Figure 5.17 (section 5.2.2)",
        f"{_spec_ref('furuta-sida-pbc')} and {_spec_ref('furuta-lqr-appendix-c')}",
        f"Both laws on the nonlinear pendulum from the same start, theta_u(0) = {math.degrees(rb.x0[2]):.2g} deg at "
        f"rest, with the rig's dirty-derivative velocities (T = {T:g} s) and +-12 V; first 3 s of 10.",
        "peak |v_a| " + ", ".join(f"{k} {v:.2f} V" for k, v in peaks.items())
        + " (thesis, Figure 5.16: SIDA-PBC within +-3 V on the rig); "
        + ", ".join(f"{k} {v.status}" for k, v in runs.items()) + ".",
        {"peaks": peaks, "status": {k: v.status for k, v in runs.items()}},
    )


# -- seed 003 ----------------------------------------------------------------------------------
def _rwp_pid(art: dict[str, Any]):
    from synth.checks.rebuild import rebuild
    from synth.controllers.reaction_wheel_pid import ReactionWheelPID

    rb = rebuild(art)
    law = art["controller"]
    return rb, ReactionWheelPID.from_dict(law, period=rb.time.step)


def _rwp_runs(rb, factory: Callable[[], Any], x0: np.ndarray, *, t_final: float, saturation: float | None,
              disturbance=None, linear: bool = True) -> dict[str, Any]:
    """The nonlinear plant (and the linear model) under a fresh controller from ``factory``."""
    from synth.simulate import simulate

    kw = {"t_final": t_final, "period": rb.time.step, "saturation": saturation, "disturbance": disturbance,
          "n_inputs": 1}
    runs = {"nonlinear model": simulate(rb.plant.dynamics, factory(), x0, angle_limits={0: math.pi / 2}, **kw)}
    if linear:
        runs["linear model"] = simulate(rb.model, factory(), x0, **kw)
    return runs


@functools.cache
def _pid_pulse_runs(jobs: int, t_final: float) -> tuple[Any, Any, dict[str, Any]]:
    """The Table 4 PID under the seed's pulse, nonlinear and linear, to ``t_final`` (shared by two figures)."""
    from synth.analysis.reaction_wheel import pulse

    rb, pid = _rwp_pid(solved("rwp-pid-implemented", jobs).artifact)
    runs = _rwp_runs(rb, pid.controller, np.zeros(4), t_final=t_final, saturation=pid.saturation,
                     disturbance=pulse(PULSE_V, PULSE_S))
    return rb, pid, runs


def _window(tr: Any, t_end: float) -> Any:
    """The trajectory up to ``t_end``."""
    keep = tr.t <= t_end + 1e-9
    return dataclasses.replace(tr, t=tr.t[keep], x=tr.x[keep], u=tr.u[keep], mode=tr.mode[keep],
                               t_end=min(tr.t_end, t_end))


def _pulse_metrics(tr: Any, late_from: float) -> dict[str, float]:
    """The seed-003 figures of a pulse run in its 5 s window, as :func:`synth.analysis.reaction_wheel.pulse_test`
    measures them: first excursion, ``max |Theta|`` from ``late_from``, peak ``|V|``."""
    from synth.analysis.reaction_wheel import first_extremum

    th = tr.x[:, 0]
    return {"first_peak": first_extremum(th), "late_error": float(np.abs(th[tr.t >= late_from]).max()),
            "max_voltage": float(np.abs(tr.u).max())}


def fig_rwp_pid_pulse(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 003 Figure 10 (PID): the 10 V, 0.1 s pulse with the Table 4 gains, linear and nonlinear."""
    from benchmarks.pid_comparison import SEED_FIGURES
    from synth.plot import Panel, plot_runs

    _, _, long = _pid_pulse_runs(jobs, _drift_horizon(quick))
    runs = {k: _window(v, PULSE_WINDOW) for k, v in long.items()}
    title = "seed 003 Figures 8 and 10 (PID): 10 V, 0.1 s pulse, Table 4 gains"
    plot_runs(runs, [Panel("Theta [rad]", ("x", 0), refs=((-0.0069, "seed: excursion -0.0069 rad"),
                                                          (3e-4, "seed: error 0.0003 rad from 2.2 s"))),
                     Panel("V [V]", ("u", 0))], figdir / "rwp-pid-pulse.png", title=title)
    nl, lin = (_pulse_metrics(runs[k], 2.2) for k in ("nonlinear model", "linear model"))
    return Figure(
        "rwp-pid-pulse", title, f"{SEED_003}, Figures 8 and 10 (section 5.1, Table 4 gains)",
        _spec_ref("rwp-pid-implemented"),
        "The two-loop PID (30)-(36) with the implemented gains of Table 4 at rest upright, 10 V added to the "
        "motor for 0.1 s, on the nonlinear model (Coulomb friction (12)) and on the linear model, sampled at "
        f"T_s = 0.01 s, +-12 V; the seed's {PULSE_WINDOW:g} s window.",
        f"first excursion {nl['first_peak']:.4f} rad on the nonlinear model, {lin['first_peak']:.4f} rad on the "
        f"linear one (seed: {SEED_FIGURES[('Table 4 PID', 'pulse')]}); max |Theta| from 2.2 s {nl['late_error']:.1e} "
        f"rad; peak |V| {nl['max_voltage']:.2f} V.",
        {"nonlinear": nl, "linear": lin},
    )


def _drift_horizon(quick: bool) -> float:
    return 10.0 if quick else 15.0


def fig_rwp_pid_drift(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 003 Table 4 PID: the unregulated wheel speed drifts until the voltage saturates."""
    from synth.plot import Panel, plot_runs

    _, pid, runs = _pid_pulse_runs(jobs, _drift_horizon(quick))
    nl = runs["nonlinear model"]
    title = "seed 003 Table 4 PID after the pulse: wheel-speed drift until the pendulum falls"
    plot_runs(runs, [Panel("Theta [rad]", ("x", 0), ylim=(-0.1, 0.1)), Panel("dTheta_r [rad/s]", ("x", 3)),
                     Panel("V [V]", ("u", 0), refs=((pid.saturation, f"saturation {pid.saturation:g} V"),))],
              figdir / "rwp-pid-drift.png", title=title)
    fell = nl.status in ("fell", "diverged")
    free = np.nonzero(np.abs(nl.u[:, 0]) < pid.saturation - 1e-9)[0]
    sat_on = float(nl.t[free[-1] + 1]) if fell and free.size and free[-1] + 1 < nl.t.size else None
    return Figure(
        "rwp-pid-drift", title, f"{SEED_003}, Table 4 gains (the pulse test of Figures 8 and 10, run on)",
        _spec_ref("rwp-pid-implemented"),
        "The run of the pulse test continued: the wheel-speed loop of Table 4 (Kp_2 = 0.5, Ki_2 = Kd_2 = 0) "
        "leaves the wheel speed unregulated (a second closed-loop eigenvalue at z = 1), and on the nonlinear "
        "model the friction bias of eq. (12) spins the wheel up until the voltage saturates and the pendulum "
        "falls; on the linear model the wheel speed only settles at a constant.",
        (f"the pendulum falls (|Theta| = pi/2) after {nl.t_end:.2f} s" if fell else f"{nl.status} at {nl.t_end:g} s")
        + (f", the voltage held at its {pid.saturation:g} V limit from {sat_on:.2f} s" if sat_on is not None else "")
        + f"; wheel speed {nl.x[-1, 3]:.1f} rad/s at the end (docs/pid.md: about 7.4 s at 12 V).",
        {"fell": fell, "t_end": nl.t_end, "wheel_speed_end": float(nl.x[-1, 3]),
         "saturated_at": None if sat_on is None else float(sat_on)},
    )


def fig_rwp_place_pulse(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 003 Figures 9-10 (pole placement): the pulse test, linear and nonlinear."""
    from benchmarks.pid_comparison import SEED_FIGURES
    from synth.analysis.reaction_wheel import pulse
    from synth.checks.rebuild import rebuild
    from synth.plot import Panel, plot_runs

    art = solved("rwp-place", jobs).artifact
    rb = rebuild(art)
    runs = _rwp_runs(rb, lambda: rb.controller, np.zeros(4), t_final=PULSE_WINDOW, saturation=RWP_SATURATION,
                     disturbance=pulse(PULSE_V, PULSE_S))
    res = _pulse_metrics(runs["nonlinear model"], 1.8)
    fell = runs["nonlinear model"].status in ("fell", "diverged")
    title = "seed 003 Figures 9 and 10 (pole placement): 10 V, 0.1 s pulse"
    plot_runs(runs, [Panel("Theta [rad]", ("x", 0), refs=((0.0035, "seed: excursion 0.0035 rad"),
                                                          (-3e-4, "seed: error -0.0003 rad from 1.8 s"))),
                     Panel("dTheta_r [rad/s]", ("x", 3)), Panel("V [V]", ("u", 0))],
              figdir / "rwp-place-pulse.png", title=title, legend_loc="lower right")
    poles = ", ".join(f"{a:g}{b:+g}j" if b else f"{a:g}" for a, b in art["design"]["poles"])
    return Figure(
        "rwp-place-pulse", title, f"{SEED_003}, Figures 9 and 10 (section 5.1, AAP = pole placement)",
        _spec_ref("rwp-place"),
        f"u = -Kx placing s = {poles} (the seed's dominant pair; its printed gains do not place it, "
        "docs/pid.md) on the sampled model, T_s = 0.01 s, +-12 V, under the same pulse, on the nonlinear and "
        "the linear model.",
        f"first excursion {res['first_peak']:.4f} rad (seed: {SEED_FIGURES[('placement', 'pulse')]}); "
        f"max |Theta| from 1.8 s {res['late_error']:.1e} rad (the rest angle is shifted by the friction bias of "
        f"eq. (12)); peak |V| {res['max_voltage']:.2f} V; {'fell' if fell else 'held'}.",
        dict(res, fell=fell),
    )


def fig_rwp_offset(figdir: Path, *, jobs: int, quick: bool) -> Figure:
    """Seed 003 Figure 13: the 0.086 rad start, PID (Table 4) and placement, at 12 V and 60 V."""
    from synth.analysis.reaction_wheel import offset_test, offset_voltage_bound
    from synth.checks.rebuild import rebuild
    from synth.plot import Panel, plot_runs
    from synth.simulate import simulate

    rb_pid, pid = _rwp_pid(solved("rwp-pid-implemented", jobs).artifact)
    rb_pl = rebuild(solved("rwp-place", jobs).artifact)
    x0 = np.array([OFFSET_RAD, 0.0, 0.0, 0.0])
    runs, results = {}, {}
    for sat in (RWP_SATURATION, RWP_HIGH_SATURATION):
        p = pid.with_saturation(sat)
        for name, factory, ctrl in (("PID Table 4", p.controller, p), ("placement", lambda: rb_pl.controller,
                                                                          rb_pl.controller)):
            label = f"{name}, +-{sat:g} V"
            runs[label] = simulate(rb_pid.plant.dynamics, factory(), x0, t_final=10.0, period=rb_pid.time.period,
                                   saturation=sat, n_inputs=1, angle_limits={0: math.pi / 2})
            results[label] = offset_test(rb_pid.plant, ctrl, theta0=OFFSET_RAD, saturation=sat)
    bound = offset_voltage_bound(rb_pid.plant, OFFSET_RAD)
    title = f"seed 003 Figure 13: start {OFFSET_RAD:g} rad from upright, PID and placement"
    plot_runs(runs, [Panel("Theta [rad]", ("x", 0), ylim=(-0.15, 0.25)), Panel("V [V]", ("u", 0))],
              figdir / "rwp-offset.png", title=title, xlim=(0.0, 6.0))
    parts = []
    for label, r in results.items():
        parts.append(f"{label}: fell at {r.t_end:.2f} s" if r.fell else
                     f"{label}: |Theta| after 5 s {r.late_error:.1e} rad")
    return Figure(
        "rwp-offset", title, f"{SEED_003}, Figures 11-13 (section 5.1, initial condition)",
        f"{_spec_ref('rwp-pid-implemented')} and {_spec_ref('rwp-place')}",
        f"Both controllers on the nonlinear model from Theta(0) = {OFFSET_RAD:g} rad at rest, with the 12 V limit "
        f"used elsewhere and with {RWP_HIGH_SATURATION:g} V (the seed states no limit); first 6 s of 10"
        + (". At 12 V both controllers saturate from the start, so their two curves coincide."
           if _coincide(runs, RWP_SATURATION) else "."),
        f"no controller can hold this start below {bound:.1f} V (stall torque bound, docs/pid.md); "
        + "; ".join(parts) + " (seed: 0.0016 rad PID, 0.0006 rad placement, after 5 s).",
        {"bound": bound, "results": {k: {"fell": r.fell, "late_error": r.late_error, "t_end": r.t_end}
                                     for k, r in results.items()}},
    )


def _coincide(runs: dict[str, Any], saturation: float) -> bool:
    a, b = (v for k, v in runs.items() if k.endswith(f"+-{saturation:g} V"))
    return a.t.shape == b.t.shape and bool(np.allclose(a.x, b.x, atol=1e-6))


#: The figures, in the order of the gallery.
FIGURES: tuple[Callable[..., Figure], ...] = (
    fig_cost_grid, fig_switched_vs_single, fig_identification,
    fig_region_of_attraction, fig_sida_starts, fig_pfl, fig_lqr_appendix_c, fig_control_signals,
    fig_rwp_pid_pulse, fig_rwp_pid_drift, fig_rwp_place_pulse, fig_rwp_offset,
)


def render(figures: list[Figure], *, quick: bool, seconds: float) -> str:
    """``figures.md``: the gallery page."""
    head = [
        "# Figures of the seeds, regenerated", "",
        ("Written by `python -m benchmarks` (part `figures`) from the shipped specs in `plants/` and the "
         "identification records in `plants/data/`; every number below is measured in the run that drew the "
         "figure. Seed 000 is the Furuta pendulum thesis, seed 002 the IP02 cart-pole report, seed 003 the "
         "reaction-wheel pendulum paper."), "",
        (f"Run: {'quick (shorter runs, fewer recorded points)' if quick else 'full'}, {seconds:.1f} s for the "
         f"figures beyond the shared solves, on {machine()}."), "",
        "| figure | regenerates |", "| --- | --- |",
    ]
    head += [f"| [{f.name}]({f.file}) | {f.seed.replace('|', chr(92) + '|')} |" for f in figures]
    return "\n".join(head + [""] + [f.markdown() for f in figures])


def run(out: Path, *, jobs: int, repeat: int, quick: bool) -> list[Path]:
    """Draw every figure into ``out/figures/`` and the gallery ``out/figures.md``; return the paths."""
    import matplotlib

    matplotlib.use("Agg")
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    figures, own = [], 0.0
    for make in FIGURES:
        name = make.__name__.removeprefix("fig_")
        t_solve = time.perf_counter()
        _warm(make, jobs)
        t0 = time.perf_counter()
        figures.append(make(figdir, jobs=jobs, quick=quick))
        dt = time.perf_counter() - t0
        own += dt
        progress(f"  figure {name}: {dt:.1f} s (+{t0 - t_solve:.1f} s shared solves)")
    page = out / "figures.md"
    page.write_text(render(figures, quick=quick, seconds=own))
    return [figdir / f"{f.name}.png" for f in figures] + [page]


#: The shipped specs each figure draws on (solved before its timer starts, cached for all parts).
_NEEDS: dict[str, tuple[str, ...]] = {
    "fig_cost_grid": ("ip02-networked-h2",), "fig_switched_vs_single": ("ip02-networked-h2",),
    "fig_region_of_attraction": ("furuta-sida-pbc", "furuta-lqr-appendix-c"),
    "fig_sida_starts": ("furuta-sida-pbc",), "fig_pfl": ("furuta-pfl",),
    "fig_lqr_appendix_c": ("furuta-lqr-appendix-c",),
    "fig_control_signals": ("furuta-sida-pbc", "furuta-lqr-appendix-c"),
    "fig_rwp_pid_pulse": ("rwp-pid-implemented",), "fig_rwp_pid_drift": ("rwp-pid-implemented",),
    "fig_rwp_place_pulse": ("rwp-place",), "fig_rwp_offset": ("rwp-pid-implemented", "rwp-place"),
}


def _warm(make: Callable[..., Figure], jobs: int) -> None:
    for name in _NEEDS.get(make.__name__, ()):
        solved(name, jobs)
    if make is fig_identification:
        identified()
