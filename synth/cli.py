"""The ``synth`` command line.  It parses, calls the public API, writes files and
maps outcomes to exit codes; everything it does is available from Python.  It is the only
module that knows flags.

Exit codes
----------
0  success (a design was found / every check holds)
1  the problem is infeasible (the artifact is still written) / a check fails
2  bad input: nothing is written; one line on stderr names the file, the key
   and what was expected
3  a numerical solver failed on a well-posed problem: nothing is written; one
   line on stderr says what failed
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

EXIT_OK, EXIT_FAIL, EXIT_INPUT, EXIT_SOLVER = 0, 1, 2, 3

#: Exit codes, per command (the top-level help shows them all).
_EXIT_SOLVE = """\
exit codes:
  0  a design was found and written
  1  the problem is infeasible or the design is unstable; the artifact is still written with its status
  2  bad input: malformed or invalid spec; nothing is written, one line on stderr
  3  a numerical solver failed on a well-posed problem; nothing is written, one line on stderr
  130, 143  interrupted (Ctrl-C) or terminated; nothing is written
"""
_EXIT_VERIFY = """\
exit codes:
  0  every check holds
  1  a check fails (its row says FAIL)
  2  the artifact is unreadable or invalid (one line on stderr naming the key)
"""
_EXIT_OTHER = """\
exit codes:
  0  done
  2  bad input (one line on stderr); nothing is written
"""

_EPILOG = """\
exit codes:
  0  success: a design was found (solve), every check holds (verify)
  1  the problem is infeasible, the artifact is still written with its status (solve);
     a check fails (verify)
  2  bad input: malformed or invalid spec/artifact; nothing is written, one line on stderr
  3  a numerical solver failed on a well-posed problem; nothing is written, one line on stderr

examples:
  synth solve plants/cartpole-lqr.toml --out cartpole.json
  synth verify cartpole.json
  synth simulate cartpole.json --plot cartpole.png
  synth solve plants/ip02-networked-h2.toml --out ip02.json --jobs 2
  synth plot ip02.json --grid grid.png --trajectories traj.png
  mkdir -p build && synth export ip02.json --c build/ --mat build/ip02.mat   # C99 code, MATLAB/Octave
  synth identify plants/ip02-identification.toml --out ip02-params.json
  synth models                      # built-in plants and their parameter sets

Spec keys are documented in docs/spec.md; the artifact format in docs/artifact.md.
"""

_EXAMPLES = _EPILOG[_EPILOG.index("examples:"):]


_JOBS_HELP = ("parallel workers for grids and sweeps: N >= 1, or -1 for every core (default: automatic, "
              "every core when the work is large enough to pay for starting workers)")

_IDENTIFY_DESCRIPTION = (
    "Identify the IP02 cart-motor (A_eq, B_eq, M_eq) and pendulum (B_p, J_p) parameters from recorded "
    "step responses and free decays (seed 002 section 2.5), validate them by Theil's coefficient "
    "(seed 003 eq. (29)) and write the result as JSON. Exit 0 on success, 2 on bad input.")

#: Placeholder of a help text, replaced by the registered methods when that help is shown (so
#: that building the parser, and ``synth --help``, import no numerics).
_METHODS = "{methods}"


def _methods_help() -> str:
    from synth import methods

    return "\n".join(f"  {name:9s} {methods.named(name)[0].summary}" for name in methods.names())


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's usage errors are bad input too: exit 2
        self.print_usage(sys.stderr)
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message}\n")

    def format_help(self) -> str:
        if self.description and _METHODS in self.description:
            self.description = self.description.replace(_METHODS, _methods_help())
        return super().format_help()


def _parser() -> argparse.ArgumentParser:
    from synth import __version__

    p = _Parser(
        prog="synth",
        description="Design controllers by convex optimization and prove them: LQR, pole placement and "
        "Lyapunov-Metzler switched H2 state feedback for continuous or sampled-data (networked) plants, "
        "and the seeds' PID, PFL and SIDA-PBC laws.",
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"synth {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    s = sub.add_parser("solve", help="build the plant, discretize, synthesize, write the artifact",
                       description="Read SPEC (TOML), design the controller it asks for and write the JSON "
                       "artifact. A summary goes to stdout, progress to stderr.\n\nmethods ([design] method):\n"
                       + _METHODS,
                       epilog=_EXIT_SOLVE + "\n" + _EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    s.add_argument("spec", metavar="SPEC.toml", help="spec file (see docs/spec.md)")
    s.add_argument("--out", "-o", required=True, metavar="ARTIFACT.json", help="where to write the artifact")
    s.add_argument("--jobs", "-j", type=_jobs, default=None, metavar="N", help=_JOBS_HELP)
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the Metzler grid or search and the sweeps on an existing dask.distributed cluster, "
                   "given by its scheduler's address (e.g. tcp://10.0.0.5:8786; start one with `dask scheduler` "
                   "and `dask worker ADDRESS --nthreads 1`; needs pip install 'synth[distributed]'). --jobs is then "
                   "the number of tasks in flight (default: this machine's cores)")
    s.add_argument("--quiet", "-q", action="store_true", help="no summary on stdout")
    s.add_argument("--json", action="store_true",
                   help="the summary as one JSON object on stdout instead of text (schema synth-solve-summary/1: "
                   "name, method, status, exit_code, time, sampling_period, guaranteed_cost, references, gains, "
                   "metzler, switching, closed_loop_eigenvalues, lines, artifact; docs/artifact.md). Progress and "
                   "errors stay on stderr; nothing is printed on bad input (exit 2) or a solver failure (exit 3)")

    v = sub.add_parser("verify", help="re-check certificates and re-simulate an artifact",
                       description="Re-check every certificate of ARTIFACT (Riccati residual, P > 0, "
                       "closed-loop eigenvalues, LMI margins, placed poles, exact discretization) and "
                       "simulate the closed loop on the linear and, for built-in plants, the nonlinear "
                       "model. Prints one row per check with its figure. On a terminal a long row's detail is wrapped "
                       "to its width (COLUMNS, if set, says how wide); into a file or a pipe each row is one line.",
                       epilog=_EXIT_VERIFY + "\n" + _EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    v.add_argument("artifact", metavar="ARTIFACT.json")
    v.add_argument("--jobs", "-j", type=_jobs, default=None, metavar="N", help=_JOBS_HELP)
    v.add_argument("--json", metavar="FILE",
                   help="also write the checks as JSON: one object per row with name, value, limit, passed, "
                   "detail and, where a row has them, data (its figures by name, e.g. simulated_cost, switches)")

    m = sub.add_parser("simulate", help="simulate an artifact's closed loop and plot it",
                       description="Simulate the closed loop of ARTIFACT from its x0 (or --x0) on the "
                       "nonlinear plant when it is built in, else on the linear model, and draw the state "
                       "and input trajectories.",
                       epilog=_EXIT_OTHER + "\nexamples:\n  synth simulate cartpole.json --plot run.png --csv run.csv\n"
                       "  synth simulate cartpole.json --x0 0,0.2,0,0 --t-final 5 --linear\n",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    m.add_argument("artifact", metavar="ARTIFACT.json")
    m.add_argument("--plot", metavar="FILE.png",
                   help="draw states (with units) and input to this image; without --t-final its time axis ends "
                   "where the transient has settled (twice the 2 %% settling time, said under the axis)")
    m.add_argument("--x0", type=_floats, metavar="X1,X2,...", help="initial state (absolute)")
    m.add_argument("--t-final", type=float, metavar="SECONDS",
                   help="horizon (default: the artifact's [simulation] t_final, else from the slowest closed-loop "
                   "mode's decay)")
    m.add_argument("--linear", action="store_true", help="simulate the linear model even for a built-in plant")
    m.add_argument("--saturation", type=float, metavar="U_MAX", help="clip the input to [-U_MAX, U_MAX]")
    m.add_argument("--csv", metavar="FILE.csv",
                   help="write the run as CSV: a header row, then t, the states, the inputs (17 digits) and the "
                   "mode (a network: the member served), counted from 1 as plots and verify count")

    g = sub.add_parser("plot", help="draw an lm-h2 artifact (cost grid, trajectories) or, with --basin, any "
                       "artifact's regions of attraction",
                       description="Pictures of a switched H2 design (seed 002 Figures 8 and 9): the "
                       "guaranteed cost over the (p, q) grid against the best single-mode H2 cost, and "
                       "the trajectories of the switched loop against each single-mode design with the "
                       "switching signal; for a network of plants on one channel, each member's trajectory "
                       "and which member held the channel. With --basin: the regions of attraction of any "
                       "artifacts whose spec has an [analysis] table (e.g. the Furuta LQR and SIDA-PBC specs). "
                       "For the trajectories of lqr/place artifacts use `synth simulate --plot`.",
                       epilog="exit codes:\n  0  every picture asked for was drawn\n  2  bad input (nothing is drawn); "
                       "or one picture could not be drawn (e.g. --grid of a design with more than two modes):\n"
                       "     one line on stderr names it, the others are still drawn\n\n" + _EXAMPLES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    g.add_argument("artifact", metavar="ARTIFACT.json", nargs="+",
                   help="one lm-h2 artifact, or (with --basin) artifacts with a region-of-attraction analysis")
    g.add_argument("--basin", metavar="FILE.png",
                   help="regions of attraction of the artifacts side by side (1-D sweep, 2-D slices), "
                   "with the seed's 30 degrees")
    g.add_argument("--grid", metavar="FILE.png", help="heat map and surface of the guaranteed cost")
    g.add_argument("--trajectories", metavar="FILE.png",
                   help="switched vs single-mode trajectories (a network: each member and the schedule)")
    g.add_argument("--nonlinear", action="store_true", help="simulate the nonlinear plant for the trajectories")
    g.add_argument("--t-final", type=float, metavar="SECONDS",
                   help="horizon of the trajectories, drawn whole (default: the artifact's, drawn up to where the "
                   "transient has settled, said under the time axis)")

    i = sub.add_parser("identify", help="identify plant parameters from recorded experiments (CSV)",
                       description=_IDENTIFY_DESCRIPTION, epilog=_EXIT_OTHER + "\n" + _EXAMPLES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    i.add_argument("spec", metavar="SPEC.toml", help="identification spec (see docs/identification.md)")
    i.add_argument("--out", "-o", required=True, metavar="FILE.json", help="where to write the result")
    i.add_argument("--plot", metavar="FILE.png", help="also draw data against the identified model")
    i.add_argument("--data-root", metavar="DIR",
                   help="the folder the spec's data files must lie in (default: the spec's own folder; a data "
                   "path that resolves outside it is refused)")
    i.add_argument("--quiet", "-q", action="store_true", help="no summary on stdout")

    e = sub.add_parser("export", help="write an artifact's law as C99 code, a MATLAB/Octave .mat file or a "
                       "python-control script",
                       description="Write the certified law of ARTIFACT (state feedback, the switched law with its "
                       "argmin rule, or a network's coordinator with its held inputs) as a self-contained C99 header "
                       "and source (--c DIR: PREFIX.h and PREFIX.c, no allocation, constants to 17 digits) and/or a "
                       "MATLAB/Octave file (--mat FILE.mat: the model, the gains, P_i, the Metzler matrix, the rule) "
                       "and/or, for state feedback, a Python script that builds plant, gain and closed loop with "
                       "python-control (--python FILE.py). docs/hardware.md shows the C law in a main loop.",
                       epilog=_EXIT_OTHER + "\n" + _EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("artifact", metavar="ARTIFACT.json")
    e.add_argument("--c", metavar="DIR", help="folder to write PREFIX.h and PREFIX.c into")
    e.add_argument("--float", action="store_true",
                   help="C in float instead of double (for targets without double; the deviation it causes "
                   "on the artifact's own closed loop is printed)")
    e.add_argument("--prefix", metavar="NAME", help="prefix of every C name (default: from the artifact's name)")
    e.add_argument("--mat", metavar="FILE.mat", help="also write the law for MATLAB/Octave (scipy.io.savemat)")
    e.add_argument("--python", metavar="FILE.py",
                   help="state feedback (lqr, place) as a Python script for python-control: the plant and the gain "
                   "as control.ss systems and their closed loop (control.feedback), 17 digits; '-' prints it on stdout")

    mo = sub.add_parser("models", help="list the built-in plants; one plant's states and parameters with units",
                        description="List the built-in plants, or with MODEL its states and input with units and "
                        "every parameter of every parameter set with its unit and source (the seed's table).",
                        epilog="exit codes:\n  0  listed\n  2  an unknown model name (one line on stderr)\n\n"
                        "examples:\n  synth models\n  synth models cartpole\n  synth models linear\n",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    mo.add_argument("model", nargs="?", metavar="MODEL", help="one built-in plant, e.g. cartpole")
    return p


def _jobs(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of workers, found {text!r}") from None
    if v == 0 or v < -1:
        raise argparse.ArgumentTypeError(f"expected N >= 1 (or -1 for every core), found {v}")
    return v


def _floats(text: str):
    import numpy as np

    try:
        return np.array([float(t) for t in text.replace(" ", "").split(",") if t], float)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, found {text!r}") from None


def _err(message: str) -> int:
    print(f"synth: error: {message}", file=sys.stderr)
    return EXIT_INPUT


def _located(exc, where: str) -> str:
    """The error's message, attributed to ``where`` when it names no file of its own."""
    return str(exc) if getattr(exc, "source", None) else f"{where}: {exc}"


def _user_errors() -> tuple[type[Exception], ...]:
    from synth.errors import ArtifactError, DataError, MissingDependencyError, SpecError

    return SpecError, ArtifactError, DataError, MissingDependencyError


def _flag(exc, flag: str) -> str:
    """A write error of the library (argument ``path``) as the flag that named the file."""
    return f"{flag}: {exc.detail}"


def _target(path: str | None, flag: str, *inputs: str) -> str | None:
    """``None`` if ``path`` can be written (checked before any work), else the error line."""
    from synth.errors import ArgumentError
    from synth.jsonfile import check_target

    if path is None:
        return None
    try:
        check_target(path, inputs=inputs)
    except ArgumentError as exc:
        return _flag(exc, flag)
    if flag in _FIGURE_FLAGS:
        return _figure_format(path, flag)
    return None


#: Flags that name a figure file (its suffix picks the format).
_FIGURE_FLAGS = ("--plot", "--grid", "--trajectories", "--basin")


def _figure_format(path: str, flag: str) -> str | None:
    """The error line when matplotlib cannot write the format ``path``'s suffix names."""
    suffix = Path(path).suffix.lstrip(".").lower()
    try:
        from matplotlib.backend_bases import FigureCanvasBase
    except ImportError:
        return None  # the plot itself says that matplotlib is missing
    formats = FigureCanvasBase.get_supported_filetypes()
    if suffix not in formats:
        found = f"{suffix!r}" if suffix else "no suffix"
        return (f"{flag}: expected a figure file ending in one of {', '.join('.' + f for f in sorted(formats))}, "
                f"found {found}")
    return None


def cmd_solve(args) -> int:
    from synth.artifact import build_artifact, write_artifact
    from synth.errors import ArgumentError
    from synth.pipeline import solve_spec
    from synth.spec import load_spec

    out = Path(args.out)
    bad = _target(args.out, "--out", args.spec)
    if bad:
        return _err(bad)
    from synth import parallel
    from synth.errors import SolverError

    if args.scheduler is not None:
        try:
            parallel.check_scheduler(args.scheduler)
        except ArgumentError as exc:
            return _err(_flag(exc, "--scheduler"))
    ex = parallel.Execution(jobs=args.jobs, scheduler=args.scheduler,
                            progress=False if args.quiet and not args.json else None)
    try:
        spec = load_spec(args.spec)
        solved = solve_spec(spec, execution=ex)
        art = build_artifact(solved)
    except _user_errors() as exc:
        return _err(_located(exc, args.spec))
    except SolverError as exc:
        print(f"synth: error: {args.spec}: the solver failed: {exc}; nothing was written", file=sys.stderr)
        return EXIT_SOLVER
    try:
        write_artifact(art, out)
    except ArgumentError as exc:
        return _err(_flag(exc, "--out"))
    _WRITTEN.append(str(out))
    code = EXIT_OK if solved.design.status == "optimal" else EXIT_FAIL
    if args.json:
        import json

        from synth.artifact import summary

        print(json.dumps({**summary(art, out), "exit_code": code}, allow_nan=False))
    elif not args.quiet:
        _print_summary(art, out, solved.method)
    return code


def _print_summary(art: dict, out: Path, method) -> None:
    per = art["sampling_period"]
    if (art.get("model") or {}).get("discrete"):
        tb = "discrete-time plant"
    else:
        tb = "continuous time" if per is None else f"sampled, T = {per:g} s"
    print(f"{_name(art)}: {art['method']} ({tb}), status {art['status']}")
    if art.get("controller"):
        for line in method.summary_lines(art):
            print(f"  {line}")
    roa = (art.get("analysis") or {}).get("region_of_attraction")
    if roa:
        print(f"  region of attraction from rest: |theta_u(0)| <= {roa['theta_u_deg']:g} deg "
              f"(swept to {max(abs(v) for v in roa['grid_deg']):g} deg)")
        cert = (art.get("analysis") or {}).get("sublevel_certificate")
        if cert:
            print(f"  certified sublevel set ({cert['label']}): |theta_u| <= {cert['theta_u_deg']:.3g} deg "
                  f"({cert['n_samples']} samples; bounded by {cert['limiting']})")
    print(f"  written to {out}")


def cmd_verify(args) -> int:
    from synth.artifact import load_artifact
    from synth.errors import ArgumentError
    from synth.jsonfile import write_json
    from synth.parallel import Execution
    from synth.verify import verify_artifact

    bad = _target(args.json, "--json", args.artifact)
    if bad:
        return _err(bad)
    from synth.errors import SolverError

    try:
        art = load_artifact(args.artifact)
        checks = verify_artifact(art, execution=Execution(jobs=args.jobs))
    except _user_errors() as exc:
        return _err(_located(exc, args.artifact))
    except SolverError as exc:
        print(f"synth: error: {args.artifact}: the solver failed: {exc}", file=sys.stderr)
        return EXIT_SOLVER
    print(format_checks(checks, title=f"{_name(art) or '?'} ({art.get('method')})", width=_table_width()))
    if args.json:
        try:
            write_json([c.as_dict() for c in checks], args.json)
        except ArgumentError as exc:
            return _err(_flag(exc, "--json"))
    return EXIT_OK if all(c.passed for c in checks) else EXIT_FAIL


#: Limits of rows that report a figure or list what was not compared: they cannot fail.
_INFORMATIONAL = ("reported", "listed")


def _informational(c) -> bool:
    """A row that reports a figure or a list (its limit is "reported ..." / "listed ..."), not a check."""
    return bool(c.passed) and str(c.limit).split(" ", 1)[0] in _INFORMATIONAL


def _figure(v) -> str:
    """A row's value to 4 digits, or to 8 where 4 would round it onto a different number within
    0.1 % (a ratio of 1.0000014 must not print as 1 next to a limit of 1).  Residuals and other
    values below 1e-6 keep 4 digits: their last digits are rounding (2.25e-16, not 2.2502812e-16)."""
    if not isinstance(v, float):
        return str(v)
    short = f"{v:.4g}"
    try:
        back = float(short)
    except ValueError:
        return short
    mantissa = short.lower().split("e")[0].lstrip("-").replace(".", "").lstrip("0")
    if back != v and len(mantissa) < 4 and abs(v) >= 1e-6:  # rounded onto a number that looks exact (1, 0.5)
        return f"{v:.8g}"
    return short


#: Below this many columns for the detail a row's detail goes to an indented line of its own.
_MIN_DETAIL = 30


def format_checks(checks, *, title: str = "", width: int | None = None) -> str:
    """The verification table as text: check, figure, limit, result, detail.

    ``width`` (columns): when a row would be wider, its detail is wrapped in the columns left, or
    (fewer than 30 left) moved to indented lines of its own under the row, wrapped to ``width``;
    when not even the check, value, limit and result columns fit, each row is a short paragraph
    (result and check, then the value, limit and detail indented).
    ``None``: one line per row, whatever its length (a stable format for files and programs).
    """
    import textwrap

    rows = []
    for c in checks:
        result = "info" if _informational(c) else ("pass" if c.passed else "FAIL")
        rows.append((c.name, _figure(c.value), c.limit, result, c.detail))
    w = [max(len(r[i]) for r in rows + [("check", "value", "limit", "result", "")]) for i in range(4)]
    head = f"{'check':<{w[0]}}  {'value':>{w[1]}}  {'limit':<{w[2]}}  {'result':<{w[3]}}  detail"
    lead = len(head) - len("detail")
    rule = "-" * (len(head) if width is None else min(len(head), width))
    lines = [title, head, rule] if title else [head, rule]
    if width is not None and lead > width:  # not even the columns fit: each row as a short paragraph
        lines = [title] if title else []
        for r in rows:
            lines += textwrap.wrap(f"{r[3]:<4}  {r[0]}", width, subsequent_indent=" " * 6, break_on_hyphens=False)
            lines += textwrap.wrap(f"{r[1]} ({r[2]})" + (f"; {r[4]}" if r[4] else ""), width,
                                   initial_indent=" " * 6, subsequent_indent=" " * 6, break_on_hyphens=False)
        rows = []
    for r in rows:
        row = f"{r[0]:<{w[0]}}  {r[1]:>{w[1]}}  {r[2]:<{w[2]}}  {r[3]:<{w[3]}}  "
        if width is None or len(row) + len(r[4]) <= width or not r[4]:
            lines.append((row + r[4]).rstrip())
        elif width - lead >= _MIN_DETAIL:
            parts = textwrap.wrap(r[4], width - lead, break_on_hyphens=False) or [""]
            lines.append(row + parts[0])
            lines += [" " * lead + p for p in parts[1:]]
        else:
            lines.append(row.rstrip())
            lines += textwrap.wrap(r[4], width, initial_indent="    ", subsequent_indent="    ",
                                   break_on_hyphens=False)
    n_fail = sum(not c.passed for c in checks)
    n_info = sum(_informational(c) for c in checks)
    count = (f"{len(checks) - n_fail - n_info} passed, {n_fail} failed"
             + (f" ({n_info} more rows report figures or list what is not re-checked)" if n_info else ""))
    lines += [count] if width is None else textwrap.wrap(count, width, break_on_hyphens=False)
    return "\n".join(lines)


def _stdout_is_terminal() -> bool:
    tty = getattr(sys.stdout, "isatty", None)
    return bool(tty and tty())


def _table_width() -> int | None:
    """The terminal's width (``COLUMNS`` if set, else the terminal's own) when stdout is a terminal,
    else ``None``: into a file or a pipe one line a row, whatever ``COLUMNS`` says."""
    import shutil

    return max(40, shutil.get_terminal_size().columns) if _stdout_is_terminal() else None


def cmd_simulate(args) -> int:
    from synth import methods
    from synth.artifact import load_artifact
    from synth.errors import ArtifactError

    bad = (_target(args.plot, "--plot", args.artifact) or _target(args.csv, "--csv", args.artifact))
    if bad:
        return _err(bad)
    try:
        art = load_artifact(args.artifact)
        method = methods.for_artifact(art)
        rb = method.rebuild(art)
        if rb.controller is None:
            raise ArtifactError(f"the artifact has no state-feedback controller to simulate (status "
                                f"{art['status']}, method {art['method']})", key="controller")
        x0 = rb.x0 if args.x0 is None else args.x0
        if x0.size != rb.model.n:
            return _err(f"--x0: expected {rb.model.n} values{method.state_note} but found {x0.size}")
        if args.t_final is not None and args.t_final <= 0:
            return _err(f"--t-final: expected a horizon > 0 seconds, found {args.t_final}")
        if args.saturation is not None and args.saturation <= 0:
            return _err(f"--saturation: expected a limit > 0, found {args.saturation}")
    except _user_errors() as exc:
        return _err(_located(exc, args.artifact))
    import numpy as np

    sim = art.get("simulation") or {}
    sat = args.saturation if args.saturation is not None else sim.get("saturation")
    run = method.run(rb, x0=x0, t_final=args.t_final, saturation=sat, linear=args.linear)
    tr = run.trajectory
    print(f"{_name(art)}: {run.line}")
    if args.csv:
        names = list(rb.model.state_names) + list(rb.model.input_names)
        bad = _write_csv(args.csv, ["t", *names, run.column], np.column_stack([tr.t, tr.x, tr.u]), tr.mode)
        if bad:
            return _err(bad)
    if args.plot:
        try:
            run.draw(args.plot, _name(art), None if args.t_final else "settled")
        except _user_errors() as exc:
            return _err(f"--plot: {exc}")
        print(f"  plot written to {args.plot}")
    return EXIT_OK


def _write_csv(path: str, header: list[str], values, modes) -> str | None:
    """The simulation as CSV (numbers to 17 digits, the last column the mode counted from 1, as the
    plots and verify count); the error line, or ``None`` when written."""
    import io

    import numpy as np

    from synth.errors import ArgumentError
    from synth.jsonfile import write_text

    buf = io.StringIO()
    data = np.column_stack([values, np.asarray(modes, int) + 1])
    np.savetxt(buf, data, delimiter=",", header=",".join(header), comments="",
               fmt=["%.17g"] * (data.shape[1] - 1) + ["%d"])
    try:
        write_text(buf.getvalue(), path)
    except ArgumentError as exc:
        return _flag(exc, "--csv")
    return None


def cmd_plot(args) -> int:
    from synth import methods
    from synth.artifact import load_artifact
    from synth.errors import ArtifactError

    if not (args.grid or args.trajectories or args.basin):
        return _err("nothing to draw: give --grid, --trajectories or --basin FILE.png")
    bad = (_target(args.grid, "--grid", *args.artifact) or _target(args.trajectories, "--trajectories", *args.artifact)
           or _target(args.basin, "--basin", *args.artifact))
    if bad:
        return _err(bad)
    if args.basin:
        try:
            return _plot_basin(args)
        except _user_errors() as exc:
            return _err(_located(exc, ", ".join(args.artifact)))
    if len(args.artifact) != 1:
        return _err("--grid and --trajectories draw one artifact")
    path = args.artifact[0]
    try:
        art = load_artifact(path)
        method = methods.for_artifact(art)
        if art.get("controller") is None:
            raise ArtifactError(f"the artifact has no controller (status {art['status']})", key="controller")
        if not isinstance(method, methods.SwitchingPlots):
            raise ArtifactError(f"expected a switched design (a controller with a switching rule), found method "
                                f"{art.get('method')!r} (use synth simulate --plot)", key="controller")
        rb = method.rebuild(art)
    except _user_errors() as exc:
        return _err(_located(exc, path))
    # each picture on its own: one that cannot be drawn (a grid of a 3-mode design) is one error
    # line, and the others are still drawn; the exit code is then 2
    failed = False
    if args.grid:
        try:
            from synth.plot import plot_cost_grid

            plot_cost_grid(art, args.grid)
            print(f"grid plot written to {args.grid}")
        except _user_errors() as exc:
            _err(f"--grid: {_located(exc, path)}; not drawn")
            failed = True
    if args.trajectories:
        try:
            _plot_trajectories(args, art, rb, method)
        except _user_errors() as exc:
            _err(f"--trajectories: {_located(exc, path)}; not drawn")
            failed = True
    return EXIT_INPUT if failed else EXIT_OK


def _plot_trajectories(args, art: dict, rb, method) -> None:
    """``synth plot --trajectories``: what the method draws (a network's members and schedule, a switched
    design against its single-mode designs)."""
    lines = method.plot_trajectories(rb, args.trajectories, t_final=args.t_final, nonlinear=args.nonlinear,
                                     window=None if args.t_final else "settled", name=_name(art))
    for line in lines:
        print(line)
    print(f"trajectory plot written to {args.trajectories}")


def _plot_basin(args) -> int:
    from synth.analysis.furuta_roa import BasinSlice, RegionOfAttraction
    from synth.artifact import load_artifact
    from synth.errors import ArtifactError
    from synth.plot import plot_basins

    sweeps, slices = [], []
    for path in args.artifact:
        art = load_artifact(path)
        a = art.get("analysis") or {}
        if "region_of_attraction" not in a:
            raise ArtifactError("no region-of-attraction analysis (add an [analysis] table to its spec)",
                                source=path, key="analysis")
        roa = RegionOfAttraction.from_dict(a["region_of_attraction"])
        sweeps.append(roa)
        if "basin_slice" in a:
            slices.append(BasinSlice.from_dict(a["basin_slice"]))
        print(f"  {roa.label}: |theta_u(0)| <= {roa.theta_u_deg:g} deg from rest")
    plot_basins(sweeps, slices, path=args.basin, reference_deg=30.0)
    print(f"basin plot written to {args.basin} (dashed: the seed's 30 degrees)")
    return EXIT_OK


def cmd_identify(args) -> int:
    from synth.errors import ArgumentError
    from synth.identification.run import (
        format_summary,
        load_identification_spec,
        plot_identification,
        run_identification,
    )
    from synth.jsonfile import write_json

    out = Path(args.out)
    try:
        records = [str(p) for p in load_identification_spec(args.spec, data_root=args.data_root).data_files]
    except _user_errors() as exc:
        return _err(_located(exc, args.spec))
    bad = (_target(args.out, "--out", args.spec, *records)
           or _target(args.plot, "--plot", args.spec, args.out, *records))
    if bad:
        return _err(bad)
    try:
        result = run_identification(args.spec, data_root=args.data_root)
        if args.plot:
            plot_identification(result, args.spec, args.plot, data_root=args.data_root)
        write_json(result, out)
    except ArgumentError as exc:
        return _err(_flag(exc, "--out"))
    except _user_errors() as exc:
        return _err(_located(exc, args.spec))
    if not args.quiet:
        print(format_summary(result))
        print(f"wrote {out}")
    return EXIT_OK


def cmd_export(args) -> int:
    from synth.artifact import load_artifact
    from synth.errors import ArgumentError, ArtifactError

    if not (args.c or args.mat or args.python):
        return _err("nothing to export: give --c DIR, --mat FILE.mat and/or --python FILE.py")
    if args.c is not None and not Path(args.c).is_dir():
        return _err(f"--c: {args.c!r} is not a folder")
    bad = _target(args.mat, "--mat", args.artifact) or (None if args.python in (None, "-") else
                                                         _target(args.python, "--python", args.artifact))
    if bad:
        return _err(bad)
    try:
        art = load_artifact(args.artifact)
        raw = Path(args.artifact).read_bytes()
        if args.python is not None:  # first: a law it cannot write is refused before any file is written
            from synth.export import python_source
            from synth.jsonfile import write_text

            try:
                script = python_source(art, artifact_bytes=raw)
            except ArtifactError as exc:
                return _err(f"--python: {_located(exc, args.artifact)}")
            if args.python == "-":
                sys.stdout.write(script)
            else:
                write_text(script, args.python)
                print(f"{_name(art)}: state feedback for python-control\n  wrote {args.python} "
                      f"(python {args.python} prints the closed-loop poles)")
        if args.c is not None:
            from synth.export import c_source

            code = c_source(art, prefix=args.prefix, real="float" if args.float else "double", artifact_bytes=raw)
            h, c = code.write(args.c)
            print(f"{_name(art)}: {code.kind}\n  wrote {h} and {c} ({'float' if args.float else 'double'})")
            if args.float:
                from synth.export import float_deviation

                dev = float_deviation(art)
                if dev is not None:
                    print(f"  float against double on the artifact's closed loop from x0: largest input deviation "
                          f"{dev['input']:.3g} (relative to the largest input), {dev['modes']} of {dev['steps']} "
                          "modes differ (counted while |x - x_eq| > 1e-9 |x0 - x_eq|)")
        if args.mat is not None:
            import io

            import scipy.io

            from synth.export import mat_dict
            from synth.jsonfile import write_bytes

            buf = io.BytesIO()
            scipy.io.savemat(buf, mat_dict(art))
            write_bytes(buf.getvalue(), args.mat)
            print(f"  wrote {args.mat} (load it with load('{args.mat}') in MATLAB or Octave)")
    except ArgumentError as exc:
        return _err(_flag(exc, "--prefix") if exc.argument == "prefix" else exc.detail)
    except _user_errors() as exc:
        return _err(_located(exc, args.artifact))
    return EXIT_OK


def _parameter_docs(cls) -> dict[str, str]:
    """``name -> description`` from the numpydoc Parameters section of a plant class."""
    import inspect

    doc = inspect.cleandoc(cls.__doc__ or "")
    if "Parameters\n----------" not in doc:
        return {}
    section = doc.split("Parameters\n----------", 1)[1]
    section = re.split(r"\n\S[^\n]*\n-{3,}", section)[0]  # up to the next section
    out: dict[str, str] = {}
    current = None
    for line in section.splitlines():
        m = re.match(r"^(\w+) : ", line)
        if m:
            current = m.group(1)
            out[current] = ""
        elif current and line.startswith(" "):
            out[current] = (out[current] + " " + line.strip()).strip()
    return out


def _model_detail(name: str, cls) -> None:
    """One built-in plant: its states and input with units, and every parameter of every set."""
    import inspect

    doc = inspect.cleandoc(cls.__doc__ or "")
    print(f"{name}: {doc.splitlines()[0] if doc else ''}")
    state = next((p.strip() for p in doc.split("\n\n") if p.strip().startswith("State")), "")
    if state:
        print("  " + " ".join(state.replace("``", "").split()))
    params = _parameter_docs(cls)
    sets = list(cls.PARAM_SETS)
    width = max((len(k) for k in params), default=6)
    print(f"  {'parameter':{width}s}  " + "  ".join(f"{s + (' *' if s == cls.DEFAULT_SET else ''):>14s}" for s in sets)
          + "  unit, meaning and source")
    for key in dict.fromkeys([*params, *(k for s in sets for k in cls.PARAM_SETS[s])]):
        values = "  ".join(f"{cls.PARAM_SETS[s].get(key, float('nan')):>14.6g}" for s in sets)
        print(f"  {key:{width}s}  {values}  {params.get(key, '')}")
    print("  (* the default parameter set; a spec picks one with param_set and overrides values with params)")


def cmd_models(args) -> int:
    from synth.plants import PLANTS

    if args.model is not None:
        if args.model == "linear":
            print("linear: any plant x' = A x + B u (continuous time), or x(k+1) = A x(k) + B u(k) with "
                  "[plant] discrete = true; A (n x n) and B (n x m) given in the spec, no parameters; states "
                  "and inputs are x1..xn, u1..um unless state_names and input_names name them (docs/spec.md)")
            return EXIT_OK
        if args.model not in PLANTS:
            return _err(f"unknown model {args.model!r}; the built-in plants are {', '.join(PLANTS)} "
                        "(a plain linear plant is model = \"linear\" with A and B)")
        _model_detail(args.model, PLANTS[args.model])
        return EXIT_OK
    for name, cls in PLANTS.items():
        doc = (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""
        print(f"{name}: {doc}")
        states, inputs = cls.labels()
        print(f"  states: {', '.join(states)}; input: {', '.join(inputs)}")
        sets = ", ".join(f"{s}{' (default)' if s == cls.DEFAULT_SET else ''}" for s in cls.PARAM_SETS)
        print(f"  param_set: {sets}")
    print("linear: any plant x' = A x + B u given by A and B in the spec")
    return EXIT_OK


#: Exit codes of an interrupted run (the shell's convention: 128 + the signal's number).
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143


class _Terminated(BaseException):
    """SIGTERM, raised in the main thread so that workers are stopped and files cleaned up."""


def _on_sigterm(signum, frame):
    raise _Terminated()


#: BLAS thread variables set to 1 when the user has not set them (:func:`_one_blas_thread`).
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _one_blas_thread() -> None:
    """One BLAS thread, unless the environment says otherwise; only before numpy is imported.

    synth's linear algebra is many small dense problems (Riccati steps, coupled Newton systems of
    ``N n (n + 1) / 2`` unknowns, ODE right-hand sides), for which a multithreaded BLAS is several
    times slower than one thread, and more so on a shared machine (measured on 2 cores: ``synth
    solve`` / ``synth verify`` of plants/ip02-pair-network.toml 7.8 s / 9.6 s with OpenBLAS's
    threads, 2.2 s / 1.9 s with one). Parallel work runs in worker processes (``--jobs``), each
    with its own thread.
    """
    import os

    if "numpy" in sys.modules:  # too late: the BLAS has started its threads
        return
    for var in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(var, "1")


#: A ``PYTHONWARNINGS`` entry for the worker processes: after an interrupted parallel run loky's
#: resource tracker unlinks what the dead workers left and warns about it, on our stderr, after the
#: one line that says the run stopped.
TRACKER_WARNINGS = "ignore:resource_tracker:UserWarning"


def _quiet_resource_tracker() -> None:
    """Add :data:`TRACKER_WARNINGS` to ``PYTHONWARNINGS`` (inherited by the processes joblib starts)."""
    import os

    given = os.environ.get("PYTHONWARNINGS", "")
    if TRACKER_WARNINGS not in given.split(","):
        os.environ["PYTHONWARNINGS"] = f"{given},{TRACKER_WARNINGS}" if given else TRACKER_WARNINGS


# Control characters (all but tab and newline; carriage return included) and the bidirectional
# overrides: a spec or artifact name holding them could move the cursor, recolour or forge lines.
_UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")


class _Escaping:
    """A text stream that writes what it is given with :data:`_UNSAFE` characters escaped
    (``\x1b`` as the four characters ``\x1b``): every line synth prints comes from names and
    keys a file chose."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text: str) -> int:
        # a progress line redraws itself with one leading carriage return (synth.parallel.Progress):
        # that one is synth's own and passes; every other control character is escaped
        lead = "\r" if text.startswith("\r") else ""
        body = text[len(lead):]
        self._stream.write(lead + _UNSAFE.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), body))
        return len(text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _name(art: dict) -> str:
    """The artifact's name for one line of output: newlines (and every other control character,
    :class:`_Escaping`) escaped, so a name cannot start a line of its own."""
    name = str(art.get("name", "")).replace("\n", "\\n")
    return _UNSAFE.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), name)


#: The files this command has written whole (atomically), for the message of a late Ctrl-C.
_WRITTEN: list[str] = []


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``synth`` console script."""
    import signal
    import warnings

    from synth.errors import ArgumentError

    _one_blas_thread()
    _quiet_resource_tracker()
    _WRITTEN.clear()
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_INPUT
    handler = {"solve": cmd_solve, "verify": cmd_verify, "simulate": cmd_simulate, "plot": cmd_plot,
               "identify": cmd_identify, "models": cmd_models, "export": cmd_export}
    # numpy's and scipy's floating-point warnings are the library's business: every result is
    # checked, and a failure is reported in one line naming its cause
    warnings.filterwarnings("ignore", category=RuntimeWarning, module=r"(numpy|scipy)(\.|$)")
    warnings.filterwarnings("ignore", category=RuntimeWarning,
                            message=r".*(overflow|underflow|invalid value|divide by zero) encountered")
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if _main_thread() else None
    pipe = None
    if _main_thread() and hasattr(signal, "SIGPIPE"):
        # `synth solve ... | head`: a closed pipe ends the process quietly, as for any Unix tool
        # (the artifact is written before the summary), not with a BrokenPipeError traceback;
        # restored on return, for callers of main() in a process of their own
        pipe = signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    shown = warnings.showwarning
    warnings.showwarning = _show_warning
    streams = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Escaping(sys.stdout), _Escaping(sys.stderr)
    try:
        return handler[args.command](args)
    except KeyboardInterrupt:
        done = f"{', '.join(_WRITTEN)} was written whole" if _WRITTEN else "nothing was written"
        print(f"synth: interrupted; {done}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except _Terminated:
        print("synth: terminated; nothing was written", file=sys.stderr)
        return EXIT_TERMINATED
    except ArgumentError as exc:
        if exc.argument != "path":
            raise
        return _err(exc.detail)  # a figure or table that could not be written (a full device, ...)
    finally:
        sys.stdout, sys.stderr = streams
        warnings.showwarning = shown
        if pipe is not None:
            signal.signal(signal.SIGPIPE, pipe)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def run() -> None:
    """The ``synth`` console script: :func:`main`, then the interpreter's exit with its code.

    Once the command is done (its files written, its summary printed), the interpreter still joins
    the worker pools' threads; a Ctrl-C there used to print ``Exception ignored in: <module
    'threading'>`` and a traceback.  The default action of SIGINT is restored first, so such a
    Ctrl-C ends the process at once and quietly, as it ends any Unix tool (exit status 130 in a
    shell); the command's output is already complete.
    """
    import signal

    try:
        code = main()
    except KeyboardInterrupt:  # between the command's own handler and here: its work is done
        code = EXIT_INTERRUPTED
    finally:
        if _main_thread():
            signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.exit(code)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning as one line on stderr, ``synth: warning: ...`` (no source line)."""
    print(f"synth: warning: {message}", file=sys.stderr)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":  # pragma: no cover
    run()
