"""The ``synth`` command line.  It parses, calls the public API, writes files and
maps outcomes to exit codes; everything it does is available from Python.

Exit codes
----------
0  success (a design was found / every check holds)
1  the problem is infeasible (the artifact is still written) / a check fails
2  bad input: nothing is written; one line on stderr names the file, the key
   and what was expected
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

EXIT_OK, EXIT_FAIL, EXIT_INPUT = 0, 1, 2

_EPILOG = """\
exit codes:
  0  success: a design was found (solve), every check holds (verify)
  1  the problem is infeasible, the artifact is still written with its status (solve);
     a check fails (verify)
  2  bad input: malformed or invalid spec/artifact; nothing is written, one line on stderr

examples:
  synth solve plants/furuta-lqr-appendix-c.toml --out furuta.json
  synth verify furuta.json
  synth simulate furuta.json --plot furuta.png
  synth solve plants/ip02-networked-h2.toml --out ip02.json --jobs 2
  synth plot ip02.json --grid grid.png --trajectories traj.png
  synth identify plants/ip02-identification.toml --out ip02-params.json
  synth models                      # built-in plants and their parameter sets

Spec keys are documented in docs/spec.md; the artifact format in docs/artifact.md.
"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's usage errors are bad input too: exit 2
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    from synth import __version__

    p = _Parser(
        prog="synth",
        description="Design controllers by convex optimization and prove them: LQR, pole placement and "
        "Lyapunov-Metzler switched H2 state feedback for continuous or sampled-data (networked) plants.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"synth {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    s = sub.add_parser("solve", help="build the plant, discretize, synthesize, write the artifact",
                       description="Read SPEC (TOML), design the controller it asks for and write the JSON "
                       "artifact. A summary goes to stdout, progress to stderr.",
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("spec", metavar="SPEC.toml", help="spec file (see docs/spec.md)")
    s.add_argument("--out", "-o", required=True, metavar="ARTIFACT.json", help="where to write the artifact")
    s.add_argument("--jobs", "-j", type=_jobs, default=None, metavar="N",
                   help="parallel workers for grids and sweeps (default: all cores)")
    s.add_argument("--quiet", "-q", action="store_true", help="no summary on stdout")

    v = sub.add_parser("verify", help="re-check certificates and re-simulate an artifact",
                       description="Re-check every certificate of ARTIFACT (Riccati residual, P > 0, "
                       "closed-loop eigenvalues, LMI margins, placed poles, exact discretization) and "
                       "simulate the closed loop on the linear and, for built-in plants, the nonlinear "
                       "model. Prints one row per check with its figure.",
                       epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    v.add_argument("artifact", metavar="ARTIFACT.json")
    v.add_argument("--jobs", "-j", type=_jobs, default=None, metavar="N")
    v.add_argument("--json", metavar="FILE",
                   help="also write the checks as JSON: one object per row with name, value, limit, passed, "
                   "detail and, where a row has them, data (its figures by name, e.g. simulated_cost, switches)")

    m = sub.add_parser("simulate", help="simulate an artifact's closed loop and plot it",
                       description="Simulate the closed loop of ARTIFACT from its x0 (or --x0) on the "
                       "nonlinear plant when it is built in, else on the linear model, and draw the state "
                       "and input trajectories.")
    m.add_argument("artifact", metavar="ARTIFACT.json")
    m.add_argument("--plot", metavar="FILE.png", help="draw states and input to this image")
    m.add_argument("--x0", type=_floats, metavar="X1,X2,...", help="initial state (absolute)")
    m.add_argument("--t-final", type=float, metavar="SECONDS", help="horizon")
    m.add_argument("--linear", action="store_true", help="simulate the linear model even for a built-in plant")
    m.add_argument("--saturation", type=float, metavar="U_MAX", help="clip the input to [-U_MAX, U_MAX]")
    m.add_argument("--csv", metavar="FILE.csv", help="write t, x, u, mode as CSV")

    g = sub.add_parser("plot", help="draw an lm-h2 artifact: cost over the Metzler grid, trajectories",
                       description="Pictures of a switched H2 design (seed 002 Figures 8 and 9): the "
                       "guaranteed cost over the (p, q) grid against the best single-mode H2 cost, and "
                       "the trajectories of the switched loop against each single-mode design with the "
                       "switching signal. For lqr/place artifacts use `synth simulate --plot`.")
    g.add_argument("artifact", metavar="ARTIFACT.json", nargs="+",
                   help="one lm-h2 artifact, or (with --basin) artifacts with a region-of-attraction analysis")
    g.add_argument("--basin", metavar="FILE.png",
                   help="regions of attraction of the artifacts side by side (1-D sweep, 2-D slices), "
                   "with the seed's 30 degrees")
    g.add_argument("--grid", metavar="FILE.png", help="heat map and surface of the guaranteed cost")
    g.add_argument("--trajectories", metavar="FILE.png", help="switched vs single-mode trajectories")
    g.add_argument("--nonlinear", action="store_true", help="simulate the nonlinear plant for the trajectories")
    g.add_argument("--t-final", type=float, metavar="SECONDS", help="horizon of the trajectories")

    from synth.identification import IDENTIFY_DESCRIPTION, add_identify_arguments

    i = sub.add_parser("identify", help="identify plant parameters from recorded experiments (CSV)",
                       description=IDENTIFY_DESCRIPTION, epilog=_EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_identify_arguments(i)

    sub.add_parser("models", help="list the built-in plants, their states and parameter sets")
    return p


def _jobs(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of workers, found {text!r}") from None
    if v == 0 or v < -1:
        raise argparse.ArgumentTypeError(f"expected N >= 1 (or -1 for all cores), found {v}")
    return v


def _floats(text: str) -> np.ndarray:
    try:
        return np.array([float(t) for t in text.replace(" ", "").split(",") if t], float)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, found {text!r}") from None


def _err(message: str) -> int:
    print(f"synth: error: {message}", file=sys.stderr)
    return EXIT_INPUT


def _matrix_str(M) -> str:
    """A matrix on one line, rows in brackets: [[1, 0.5], [0, 2]]."""
    M = np.atleast_2d(np.asarray(M, float))
    return "[" + ", ".join("[" + ", ".join(f"{v:.6g}" for v in row) + "]" for row in M) + "]"


def cmd_solve(args) -> int:
    from synth.artifact import build_artifact, write_artifact
    from synth.errors import SpecError
    from synth.pipeline import solve_spec
    from synth.spec import load_spec

    out = Path(args.out)
    try:
        spec = load_spec(args.spec)
        if not out.parent.is_dir() and str(out.parent):
            raise SpecError(f"folder {str(out.parent)!r} does not exist", key="--out")
        pm, design = solve_spec(spec, jobs=args.jobs)
        art = build_artifact(spec, pm, design)
        write_artifact(art, out)
    except SpecError as exc:
        msg = str(exc) if exc.source else f"{args.spec}: {exc}"
        return _err(msg)
    if not args.quiet:
        _print_summary(art, out)
    return EXIT_OK if design.status == "optimal" else EXIT_FAIL


def _print_law(law: dict) -> None:
    if law.get("type") == "pid":
        for loop in ("pendulum", "wheel"):
            g = law[loop]
            print(f"  {loop} loop: Kp = {g['Kp']:.6g}, Ki = {g['Ki']:.6g}, Kd = {g['Kd']:.6g}")
        print(f"  T_s = {law['period']:g} s, T_f = {law['filter_time']:g} s, k_b = {law['antiwindup']:g}, "
              f"saturation = {law['saturation']}")
    else:
        print(f"  {law.get('structure', law['type'])}")
        gains = {k: v for k, v in law.items() if k not in ("type", "structure", "cutoff", "filter_time")}
        print("  " + ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in gains.items()))
        print(f"  velocities: {'exact' if not law.get('filter_time') else 'dirty derivative s/(%g s + 1)' % law['filter_time']}"
              + (f", cut-off |theta_u| > {law['cutoff']:.4g} rad" if law.get("cutoff") else ""))


def _print_summary(art: dict, out: Path) -> None:
    per = art["sampling_period"]
    tb = "continuous time" if per is None else f"sampled, T = {per:g} s"
    print(f"{art['name']}: {art['method']} ({tb}), status {art['status']}")
    ctrl = art.get("controller")
    if ctrl and "gains" not in ctrl:
        _print_law(ctrl)
    elif ctrl:
        for i, K in enumerate(ctrl["gains"]):
            label = "K" if len(ctrl["gains"]) == 1 else f"K_{i + 1}"
            print(f"  {label} = {_matrix_str(K)}   (u = -K x)")
        if "metzler" in ctrl:
            print(f"  Pi = {_matrix_str(ctrl['metzler'])}")
    costs = art.get("costs") or {}
    if costs.get("guaranteed") is not None:
        print(f"  guaranteed cost = {costs['guaranteed']:.6g}")
    if costs.get("per_mode") and art["method"] == "lm-h2":
        print("  single-mode costs = " + ", ".join("none (no stabilizing solution)" if c is None else f"{c:.6g}"
                                                 for c in costs["per_mode"]))
    roa = (art.get("analysis") or {}).get("region_of_attraction")
    if roa:
        print(f"  region of attraction from rest: |theta_u(0)| <= {roa['theta_u_deg']:g} deg "
              f"(swept to {max(abs(v) for v in roa['grid_deg']):g} deg)")
        cert = (art.get("analysis") or {}).get("sublevel_certificate")
        if cert:
            print(f"  certified sublevel set ({cert['label']}): |theta_u| <= {cert['theta_u_deg']:.3g} deg "
                  f"({cert['n_samples']} samples; bounded by {cert['limiting']})")
    cert = art.get("certificates") or {}
    if "closed_loop_eigenvalues" in cert:
        ev = ", ".join(_c(z) for z in cert["closed_loop_eigenvalues"])
        print(f"  closed-loop eigenvalues: {ev}")
    print(f"  written to {out}")


def _c(z) -> str:
    re, im = z
    return f"{re:.4g}" if abs(im) < 1e-12 else f"{re:.4g}{im:+.4g}j"


def cmd_verify(args) -> int:
    from synth.artifact import load_artifact, write_json
    from synth.errors import SpecError
    from synth.verify import verify_artifact

    if args.json and str(Path(args.json).parent) and not Path(args.json).parent.is_dir():
        return _err(f"--json: folder {str(Path(args.json).parent)!r} does not exist")
    try:
        art = load_artifact(args.artifact)
        checks = verify_artifact(art, jobs=args.jobs)
    except SpecError as exc:
        msg = str(exc) if exc.source else f"{args.artifact}: {exc}"
        return _err(msg)
    print(format_checks(checks, title=f"{art.get('name', '?')} ({art.get('method')})"))
    if args.json:
        try:
            write_json([c.as_dict() for c in checks], args.json)
        except SpecError as exc:
            return _err(f"--json: {exc}")
    return EXIT_OK if all(c.passed for c in checks) else EXIT_FAIL


def format_checks(checks, *, title: str = "") -> str:
    """The verification table as text: check, figure, limit, result, detail."""
    rows = []
    for c in checks:
        v = c.value
        val = f"{v:.4g}" if isinstance(v, float) else str(v)
        rows.append((c.name, val, c.limit, "pass" if c.passed else "FAIL", c.detail))
    w = [max(len(r[i]) for r in rows + [("check", "value", "limit", "result", "")]) for i in range(4)]
    head = f"{'check':<{w[0]}}  {'value':>{w[1]}}  {'limit':<{w[2]}}  {'result':<{w[3]}}  detail"
    lines = [title, head, "-" * len(head)] if title else [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r[0]:<{w[0]}}  {r[1]:>{w[1]}}  {r[2]:<{w[2]}}  {r[3]:<{w[3]}}  {r[4]}")
    n_fail = sum(not c.passed for c in checks)
    lines.append(f"{len(checks) - n_fail} passed, {n_fail} failed")
    return "\n".join(lines)


def cmd_simulate(args) -> int:
    from synth.artifact import load_artifact
    from synth.errors import SpecError
    from synth.simulate import simulate
    from synth.verify.rebuild import rebuild
    from synth.verify.state_feedback import horizon

    try:
        art = load_artifact(args.artifact)
        rb = rebuild(art)
        if rb.controller is None:
            raise SpecError(f"the artifact has no controller (status {art['status']})", key="controller")
        x0 = rb.x0 if args.x0 is None else args.x0
        if x0.size != rb.model.n:
            raise SpecError(f"expected {rb.model.n} values but found {x0.size}", key="--x0")
        if args.t_final is not None and args.t_final <= 0:
            raise SpecError(f"expected a horizon > 0 seconds, found {args.t_final}", key="--t-final")
        if args.saturation is not None and args.saturation <= 0:
            raise SpecError(f"expected a limit > 0, found {args.saturation}", key="--saturation")
    except SpecError as exc:
        msg = str(exc) if exc.source else f"{args.artifact}: {exc}"
        return _err(msg)
    sim = art.get("simulation") or {}
    t_final = args.t_final or horizon(rb)
    sat = args.saturation if args.saturation is not None else sim.get("saturation")
    nonlinear = rb.plant is not None and not args.linear
    if nonlinear:
        limits = {i: np.pi / 2 for i in type(rb.plant).ANGLE_STATES[:1]}
        tr = simulate(rb.plant.dynamics, rb.controller, x0, t_final=t_final, period=rb.period, x_eq=rb.x_eq,
                      u_eq=rb.u_eq, saturation=sat, angle_limits=limits, converge_tol=1e-2)
        label = f"nonlinear {art['plant']['model']}"
    else:
        tr = simulate(rb.model, rb.controller, x0 - rb.x_eq, t_final=t_final, period=rb.period, saturation=sat)
        label = "linear model"
    print(f"{art['name']}: simulated on the {label} for {tr.t_end:g} s: {tr.status}, "
          f"final |x - x_eq| / |x0 - x_eq| = {tr.final_deviation:.3g}, max |u| = {np.abs(tr.u).max():.4g}"
          + (f", {tr.switches} switches" if rb.controller.n_modes > 1 else ""))
    if args.csv:
        names = list(rb.model.state_names) + list(rb.model.input_names)
        data = np.column_stack([tr.t, tr.x, tr.u, tr.mode])
        np.savetxt(args.csv, data, delimiter=",", header=",".join(["t", *names, "mode"]), comments="")
    if args.plot:
        from synth.plot import plot_trajectory

        plot_trajectory(tr, rb.model.state_names, rb.model.input_names, args.plot,
                        title=f"{art['name']} ({art['method']}, {label})")
        print(f"  plot written to {args.plot}")
    return EXIT_OK


def cmd_plot(args) -> int:
    from synth.artifact import load_artifact
    from synth.errors import SpecError
    from synth.verify.rebuild import rebuild

    try:
        if not (args.grid or args.trajectories or args.basin):
            raise SpecError("nothing to draw: give --grid, --trajectories or --basin FILE.png", key="plot")
        if args.basin:
            return _plot_basin(args)
        if len(args.artifact) != 1:
            raise SpecError("--grid and --trajectories draw one artifact", key="plot")
        args.artifact = args.artifact[0]
        art = load_artifact(args.artifact)
        if art.get("method") != "lm-h2":
            raise SpecError(f"expected an lm-h2 artifact, found method {art.get('method')!r} "
                            "(use synth simulate --plot)", key="method")
        if art.get("controller") is None:
            raise SpecError(f"the artifact has no controller (status {art['status']})", key="controller")
        rb = rebuild(art)
        if args.grid:
            from synth.plot import plot_cost_grid

            plot_cost_grid(art, args.grid)
            print(f"grid plot written to {args.grid}")
        if args.trajectories:
            from synth.analysis import switched_vs_single
            from synth.plot import plot_switched_vs_single

            t_final = args.t_final or (art.get("simulation") or {}).get("t_final") or 10.0
            hold = None if rb.period is not None else 1e-3
            trs = switched_vs_single(rb, t_final=t_final, nonlinear=args.nonlinear, period=hold)
            where = f"nonlinear {art['plant']['model']}" if args.nonlinear and rb.plant else "linear model"
            plot_switched_vs_single(trs, rb.model.state_names, args.trajectories,
                                    title=f"{art['name']}: switched vs single-mode H2 ({where})")
            for label, tr in trs.items():
                print(f"  {label}: cost {tr.cost:.6g}, {tr.status}")
            print(f"trajectory plot written to {args.trajectories}")
    except SpecError as exc:
        where = args.artifact if isinstance(args.artifact, str) else ", ".join(args.artifact)
        msg = str(exc) if exc.source else f"{where}: {exc}"
        return _err(msg)
    return EXIT_OK


def _plot_basin(args) -> int:
    from synth.artifact import load_artifact
    from synth.errors import SpecError
    from synth.roa import BasinSlice, RegionOfAttraction, plot_basins

    sweeps, slices = [], []
    for path in args.artifact:
        art = load_artifact(path)
        a = art.get("analysis") or {}
        if "region_of_attraction" not in a:
            raise SpecError("no region-of-attraction analysis (add an [analysis] table to its spec)",
                            source=path, key="analysis")
        roa = RegionOfAttraction.from_dict(a["region_of_attraction"])
        sweeps.append(roa)
        if "basin_slice" in a:
            slices.append(BasinSlice.from_dict(a["basin_slice"]))
        print(f"  {roa.label}: |theta_u(0)| <= {roa.theta_u_deg:g} deg from rest")
    plot_basins(sweeps, slices, path=args.basin, reference_deg=30.0)
    print(f"basin plot written to {args.basin} (dashed: the seed's 30 degrees)")
    return EXIT_OK


def cmd_models(args) -> int:
    from synth.plants import PLANTS

    for name, cls in PLANTS.items():
        doc = (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""
        print(f"{name}: {doc}")
        print(f"  states: {', '.join(cls.STATE_NAMES)}; input: {', '.join(cls.INPUT_NAMES)}")
        sets = ", ".join(f"{s}{' (default)' if s == cls.DEFAULT_SET else ''}" for s in cls.PARAM_SETS)
        print(f"  param_set: {sets}")
    print("linear: any plant x' = A x + B u given by A and B in the spec")
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``synth`` console script."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_INPUT
    from synth.identification import cmd_identify

    handler = {"solve": cmd_solve, "verify": cmd_verify, "simulate": cmd_simulate, "plot": cmd_plot,
               "identify": cmd_identify, "models": cmd_models}
    return handler[args.command](args)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
