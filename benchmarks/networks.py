"""Several plants on one channel: the three coordinators on every shipped network (``networks.md``).

For each ``plants/*-network.toml`` (solved once through the public pipeline,
:func:`benchmarks.common.solved`):

1. **The coordinators from x0**: the Lyapunov-Metzler coordinator (the design, one mode per
   member), the relaxed-DP coordinator (Zhang, Hu, Abate 2009, virtual modes) and the best
   periodic schedule (periodic Riccati, best start), each with its certified figure and its cost
   simulated on the sampled model (exact sums), against the round robin and the dedicated
   channels (a lower bound).
2. **From many initial states**: member states drawn at random (nothing held, ``|xi|`` as
   ``|xi0|``); each coordinator's simulated cost against the best periodic schedule *of that
   state* (every schedule of least period ``<= 2 M``, solved once, at its best phase), and against
   the one chosen for ``x0``.
3. **Time**: where a design's time goes (references, grid or search, certification), the
   whole-process ``synth solve`` and ``synth verify`` of each spec (subprocesses, one BLAS
   thread as the command line sets it; the trio also with two), and the trio's SDP cross-check
   that the design leaves out.

Run: ``python -m benchmarks --only networks`` (``--quick``: 20 random states instead of 200, no
two-thread runs, no SDP timing).
"""

from __future__ import annotations

import datetime
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import PLANTS, ROOT, machine, progress, solved
from benchmarks.performance import Column, Table, _json_default

#: The shipped networks, in the order of the tables.
NETWORKS = ("ip02-pair-network", "ip02-wheel-network", "ip02-trio-network")
#: Random initial states per network (quick: 20).
STATES = 200
#: Their seed.
SEED = 20261215


def _pct(a: float, b: float) -> float:
    """``100 (a / b - 1)``: how many percent ``a`` lies above ``b``."""
    return 100.0 * (a / b - 1.0)


def _names(design, schedule) -> str:
    if schedule is None:
        return "none"
    if len(schedule) > 2 * design.network.modes:
        # a long schedule (a seed): member numbers from 1
        return f"period {len(schedule)}: " + " ".join(str(i + 1) for i in schedule)
    return "(" + ", ".join(design.network.members[i].name for i in schedule) + ")"


def coordinators_table(results: dict[str, Any]) -> Table:
    rows, summary = [], []
    for name, s in results.items():
        d = s.design
        r = d.references
        bp, rr, dp = r.best_periodic, r.round_robin, r.relaxed_dp
        rows.append({
            "network": name, "members": d.network.modes, "lm": d.guaranteed, "lm_sim": d.simulated.cost,
            "dp": dp.bound, "dp_sim": r.relaxed_dp_simulated.cost, "bp": bp.cost, "bp_schedule": _names(d, bp.schedule),
            "rr": rr.cost, "dedicated": r.dedicated.total, "lm_vs_bp": _pct(d.guaranteed, bp.cost),
            "bp_period": len(bp.schedule),
            "bp_search": f"<= {bp.complete_length} all, {bp.seeded} seeds ({bp.stopped_by})",
            "ro": r.rollout.bound, "ro_sim": r.rollout_simulated.cost,
            "ro_sim_vs_bp": _pct(r.rollout_simulated.cost, bp.cost),
            "dp_vs_bp": _pct(dp.bound, bp.cost), "dp_sim_vs_bp": _pct(r.relaxed_dp_simulated.cost, bp.cost),
            "runs": 1})
        lm_word = ("ties" if abs(d.guaranteed / bp.cost - 1) < 1e-5 else
                   "does not beat" if d.guaranteed > bp.cost else "beats")
        dp_word = "beats" if dp.bound < bp.cost else "does not beat"
        summary.append(
            f"{name}: the Lyapunov-Metzler coordinator {lm_word} the best periodic schedule in guarantee "
            f"({_pct(d.guaranteed, bp.cost):+.3f} %; it is the round robin {_names(d, rr.schedule)} up to the margin, "
            f"{_pct(d.guaranteed, rr.cost):+.1e} %); the relaxed DP {dp_word} it ({_pct(dp.bound, bp.cost):+.3f} % "
            f"certified, {_pct(r.relaxed_dp_simulated.cost, bp.cost):+.3f} % simulated); the shared channel costs "
            f"{_pct(bp.cost, r.dedicated.total):+.1f} % over dedicated channels at best")
    cols = [Column("network", "network"), Column("members", "M"), Column("lm", "LM guarantee", "{:.6f}"),
            Column("lm_sim", "LM simulated", "{:.6f}"), Column("dp", "relaxed-DP bound", "{:.6f}"),
            Column("dp_sim", "relaxed-DP simulated", "{:.6f}"), Column("bp", "best periodic", "{:.6f}"),
            Column("bp_period", "its period"), Column("bp_search", "periods searched"),
            Column("ro", "rollout bound", "{:.6f}"), Column("ro_sim", "rollout simulated", "{:.6f}"),
            Column("rr", "round robin", "{:.6f}"),
            Column("dedicated", "dedicated (lower bound)", "{:.6f}"),
            Column("lm_vs_bp", "LM vs periodic [%]", "{:+.3f}"),
            Column("dp_vs_bp", "DP bound vs periodic [%]", "{:+.3f}"),
            Column("dp_sim_vs_bp", "DP simulated vs periodic [%]", "{:+.3f}"),
            Column("ro_sim_vs_bp", "rollout simulated vs periodic [%]", "{:+.3e}"), Column("runs", "runs")]
    return Table("coordinators", "1. The three coordinators from x0",
                 "Each shipped network from its members' x0 (nothing held), T = 0.1 s. *LM*: the Lyapunov-Metzler "
                 "coordinator the spec designs (guarantee min_i xi0' P_i xi0; simulated: its closed loop on the "
                 "sampled model, exact sums); *relaxed DP*: the coordinator of synth.synthesis.schedules.relaxed_dp "
                 "(certified bound, simulated cost); *best periodic*: the best schedule found (every schedule up to "
                 "the period the count budget completes, then the first slots of the relaxed-DP coordinator's sequence "
                 "repeated), best start (its cost is exact: optimal inputs on that schedule); *rollout*: the rollout "
                 "coordinator on it (Antunes and Heemels 2014; certified by the schedule's value function, so its "
                 "bound is at most the schedule's cost); percentages against the best periodic schedule "
                 "(negative: below it, better).", cols, rows, summary)


def _periodic_solutions(net, search):
    """The phase matrices of every stabilizing schedule the best-periodic search solved."""
    from synth.synthesis import schedules as sc

    out = []
    for w, c in search.evaluated:
        if np.isfinite(c):
            out.append(np.stack(sc.periodic_riccati(net.A, net.B, net.costs, w).P))
    return np.concatenate(out)


def random_table(results: dict[str, Any], *, states: int) -> Table:
    from synth.synthesis import schedules as sc

    rows, summary = [], []
    for name, s in results.items():
        d = s.design
        net, r = d.network, d.references
        Ps = _periodic_solutions(net, r.best_periodic)
        x0_best = np.stack(r.best_periodic.solution.P)
        rng = np.random.default_rng(SEED)
        cert = r.relaxed_dp.certificate
        ro = r.rollout
        coords = {"Lyapunov-Metzler": (d.controller.lyapunov, list(range(net.modes)), d.controller.gains),
                  "relaxed DP": (cert.lyapunov, cert.modes, cert.gains),
                  "rollout": (ro.lyapunov, ro.modes, ro.gains)}
        ratios = {k: ([], []) for k in coords}
        x0_sched = []
        scale = float(np.linalg.norm(net.x0))
        for _ in range(states):
            x = net.augment([rng.standard_normal(m.n) for m in net.members])
            x *= scale / np.linalg.norm(x)
            own = float(np.einsum("a,hab,b->h", x, Ps, x).min())
            fixed = float(np.einsum("a,hab,b->h", x, x0_best, x).min())
            x0_sched.append(fixed / own)
            for k, (P, modes, K) in coords.items():
                cost = sc.simulate_coordinator(net.A, net.B, net.costs, P, modes, K, x, steps=d.steps).cost
                ratios[k][0].append(cost / own)
                ratios[k][1].append(cost / fixed)
        for k, (own_r, fixed_r) in ratios.items():
            a, b = np.array(own_r), np.array(fixed_r)
            rows.append({"network": name, "coordinator": k, "states": states, "median": float(np.median(a)),
                         "best": float(a.min()), "worst": float(a.max()), "below": int(np.sum(a < 1 - 1e-9)),
                         "median_x0": float(np.median(b)), "below_x0": int(np.sum(b < 1 - 1e-9)), "runs": 1})
        xs = np.array(x0_sched)
        rows.append({"network": name, "coordinator": "the periodic schedule chosen for x0", "states": states,
                     "median": float(np.median(xs)), "best": float(xs.min()), "worst": float(xs.max()),
                     "below": 0, "median_x0": 1.0, "below_x0": 0, "runs": 1})
        lm = next(rw for rw in rows if rw["network"] == name and rw["coordinator"] == "Lyapunov-Metzler")
        dpr = next(rw for rw in rows if rw["network"] == name and rw["coordinator"] == "relaxed DP")
        summary.append(
            f"{name}: against each state's own best periodic schedule the Lyapunov-Metzler coordinator's median is "
            f"{lm['median']:.4f} (below it from {lm['below']} of {states} states), "
            f"the relaxed DP's {dpr['median']:.4f} "
            f"({dpr['below']} of {states}); {Ps.shape[0]} phase matrices of the {len(r.best_periodic.evaluated)} "
            "schedules the best-periodic search solved")
    cols = [Column("network", "network"), Column("coordinator", "coordinator"), Column("states", "states"),
            Column("median", "median", "{:.4f}"), Column("best", "best", "{:.4f}"), Column("worst", "worst", "{:.4f}"),
            Column("below", "states below 1"), Column("median_x0", "median vs x0's schedule", "{:.4f}"),
            Column("below_x0", "below x0's schedule"), Column("runs", "runs")]
    return Table("random_states", "2. From many initial states",
                 f"Member states drawn from a standard normal (seed {SEED}), nothing held, scaled to |xi0|; each "
                 "coordinator's cost simulated on the sampled model (exact sums) divided by the best periodic "
                 "schedule of that state (every stabilizing schedule the best-periodic search solved, best phase: "
                 "a periodic scheduler that knows the state) and by the schedule chosen for x0 at its best phase "
                 "(a fixed one). Below 1: the state-dependent coordinator beats the periodic one.", cols, rows, summary)


def _timed_command(args: list[str], env: dict[str, str]) -> tuple[float, int]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "synth", *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, check=False)
    return time.perf_counter() - t0, proc.returncode


def time_table(results: dict[str, Any], *, quick: bool) -> Table:
    rows, summary = [], []
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(var, None)
    with tempfile.TemporaryDirectory() as tmp:
        for name, s in results.items():
            d = s.design
            ext = d.grid if d.grid is not None else d.search
            threads = ("1",) if quick or name != "ip02-trio-network" else ("1", "2")
            for th in threads:
                e = dict(env) if th == "1" else dict(env, OPENBLAS_NUM_THREADS=th, OMP_NUM_THREADS=th)
                art = str(Path(tmp) / f"{name}.json")
                t_solve, rc1 = _timed_command(["solve", str(PLANTS / f"{name}.toml"), "--out", art, "--quiet"], e)
                t_verify, rc2 = _timed_command(["verify", art], e)
                rows.append({"network": name, "blas": th, "n": d.network.n, "library": s.seconds,
                             "references": d.references.seconds, "metzler": ext.wall_time,
                             "what": "grid" if d.grid is not None else "search",
                             "points": len(ext.grid) if d.grid is not None else len(ext.evaluations),
                             "solve": t_solve, "verify": t_verify, "exit": f"{rc1}, {rc2}", "runs": 1})
    for rw in rows:
        summary.append(f"{rw['network']} ({rw['blas']} BLAS thread{'s' if rw['blas'] != '1' else ''}): "
                       f"synth solve {rw['solve']:.1f} s + synth verify {rw['verify']:.1f} s = "
                       f"{rw['solve'] + rw['verify']:.1f} s whole-process (exit codes {rw['exit']})")
    extra: dict[str, Any] = {}
    if not quick:
        trio = results.get("ip02-trio-network")
        if trio is not None:
            extra["trio_sdp"] = _trio_sdp(trio.design)
            t = extra["trio_sdp"]
            summary.append(f"ip02-trio-network: the SDP cross-check the design leaves out (one objective mode at the "
                           f"chosen Pi, compact formulation, LMI blocks of order {t['lmi_order']}, {t['variables']} "
                           f"scalar variables) takes {t['seconds']:.1f} s in Clarabel (status {t['status']}), "
                           f"against {trio.design.search.wall_time:.2g} s for the whole Riccati search")
    cols = [Column("network", "network"), Column("blas", "BLAS threads"), Column("n", "dim xi"),
            Column("library", "design in-process [s]", "{:.2f}"), Column("references", "references [s]", "{:.2f}"),
            Column("what", "Metzler"), Column("points", "points"), Column("metzler", "grid/search [s]", "{:.2f}"),
            Column("solve", "synth solve [s]", "{:.1f}"), Column("verify", "synth verify [s]", "{:.1f}"),
            Column("exit", "exit codes"), Column("runs", "runs")]
    tab = Table("time", "3. Where the time goes",
                "The design in this process (benchmarks.common.solved: references, grid or search, certification) "
                "and the shipped spec through the command line in a fresh process each (`synth solve` then "
                "`synth verify`, import included; the command line runs one BLAS thread unless told otherwise).",
                cols, rows, summary)
    tab.extra = extra
    return tab


def _trio_sdp(design) -> dict[str, Any]:
    """The SDP of the chosen point's objective mode, balanced as the design balances (timed once)."""
    from synth.problems import lyapunov_metzler as lmp
    from synth.synthesis import grid as gridmod
    from synth.synthesis import network_h2 as nh

    net, r = design.network, design.references
    data = lmp.lm_data(list(net.A), list(net.B), list(net.factors), net.x0, discrete=True,
                       balance=nh.balance(net, r.round_robin), rate=design.margin_rate)
    probs, _ = gridmod.compiled_problems(data, "compact")
    k = design.objective_mode
    t0 = time.perf_counter()
    sol = probs[k].solve(design.metzler, extract=True, **gridmod.GRID_SOLVER_OPTIONS)
    seconds = time.perf_counter() - t0
    p = sum(E.shape[0] for E, _ in net.factors) // net.modes
    return {"seconds": seconds, "status": sol.status, "cost": sol.cost, "lmi_order": net.n * (net.modes + 1) + p,
            "variables": net.modes * (net.n * (net.n + 1) // 2 + net.q * net.n)}


def _findings(tables: list[Table]) -> str:
    """The page's opening paragraph, computed from tables 1 and 2."""
    rows = tables[0].rows
    rnd = tables[1].rows
    ties = [r["network"] for r in rows if abs(r["lm_vs_bp"]) < 1e-3]
    above = [f"{r['network']} ({r['lm_vs_bp']:+.2f} %)" for r in rows if r["lm_vs_bp"] >= 1e-3]
    below = [r for r in rows if r["lm_vs_bp"] <= -1e-3]
    rr_gap = max(abs(100 * (r["lm"] / r["rr"] - 1)) for r in rows)
    dp = [r["dp_vs_bp"] for r in rows]
    dp_below = sum(v < 0 for v in dp)
    lm_rnd = {r["network"]: r for r in rnd if r["coordinator"] == "Lyapunov-Metzler"}
    dp_rnd = {r["network"]: r for r in rnd if r["coordinator"] == "relaxed DP"}
    text = (f"What the tables say (computed from them): the Lyapunov-Metzler guarantee is the best round robin on "
            f"every shipped network (within {rr_gap:.1e} %, the margin): with one mode per member the grid's and the "
            "search's best point is the cyclic permutation, and a schedule that serves a member twice per cycle is "
            "out of reach of Metzler matrices over the members. So it ")
    text += (f"ties the best periodic schedule where that schedule is a round robin ({', '.join(ties) or 'nowhere'})"
             + (f" and lies above it elsewhere: {', '.join(above)}" if above else "")
             + (f"; it beats it on {', '.join(r['network'] for r in below)}" if below else "; it beats it nowhere")
             + ". ")
    text += ("The relaxed-DP coordinator, whose virtual modes follow whole switching sequences, certifies a cost "
             f"below the best periodic schedule on {dp_below} of {len(rows)} networks "
             f"(by {min(-v for v in dp if v < 0):.2f} to {max(-v for v in dp if v < 0):.2f} %). " if dp_below else
             "The relaxed-DP coordinator does not certify a cost below the best periodic schedule. ")
    text += ("From random initial states, against each state's own best periodic schedule, the medians are "
             + "; ".join(f"{n}: Lyapunov-Metzler {lm_rnd[n]['median']:.4f}, relaxed DP {dp_rnd[n]['median']:.4f}"
                         for n in lm_rnd) + " (below 1: the state-dependent coordinator wins).")
    return text


def run(out: Path, *, jobs: int, repeat: int, quick: bool) -> list[Path]:
    """Measure the tables and write ``out/networks.md`` and ``out/networks.json``."""
    started = datetime.datetime.now().astimezone()
    t_all = time.perf_counter()
    mline = machine()
    results = {}
    t_solve = time.perf_counter()
    for name in NETWORKS:
        progress(f"[networks] solving {name} ...")
        results[name] = solved(name, 1)
    t_solve = time.perf_counter() - t_solve
    tables = []
    for label, fn in (("coordinators", lambda: coordinators_table(results)),
                      ("random states", lambda: random_table(results, states=20 if quick else STATES)),
                      ("time", lambda: time_table(results, quick=quick))):
        progress(f"[networks] {label} ...")
        t0 = time.perf_counter()
        tab = fn()
        # the first table reads the designs solved above: their time is its time
        tab.seconds = time.perf_counter() - t0 + (t_solve if not tables else 0.0)
        tables.append(tab)
    total = time.perf_counter() - t_all
    cmd = "python -m benchmarks --only networks" + (" --quick" if quick else "")
    head = [
        "# Several plants on one channel: the coordinators compared",
        "",
        (f"Generated by `{cmd}` (or `python -m benchmarks`, which also writes the other parts); do not edit by "
         "hand. The model, the design and the references are derived in [theory.md](theory.md#networks-of-plants-"
         "on-one-channel); the specs are described in [spec.md](spec.md#networks-of-plants-on-one-channel)."),
        "",
        f"- machine: {mline}",
        f"- date: {started.isoformat(timespec='seconds')}",
        f"- BLAS threads of this process: OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')} "
        "(`python -m benchmarks` and `synth` set 1 unless it is set)",
        f"- quick: {'yes: 20 random states, no two-thread runs, no SDP timing' if quick else 'no'}",
        f"- measured in {total:.0f} s",
        "",
        _findings(tables),
    ]
    mds = [t.markdown(mline) for t in tables]
    md = "\n".join(head) + "\n\n" + "\n\n".join(mds) + "\n"
    doc = {"generated_by": cmd, "machine": mline, "date": started.isoformat(timespec="seconds"), "quick": quick,
           "seconds": total, "tables": {t.key: t.as_dict() for t in tables}}
    out.mkdir(parents=True, exist_ok=True)
    md_path, json_path = out / "networks.md", out / "networks.json"
    md_path.write_text(md)
    json_path.write_text(json.dumps(doc, indent=2, default=_json_default) + "\n")
    return [md_path, json_path]


if __name__ == "__main__":
    from benchmarks.__main__ import main

    sys.exit(main(["--only", "networks", *sys.argv[1:]]))
