"""From artifact to running controller: C99 code and a MATLAB/Octave file of a certified law.

One function per controller type writes the law of an artifact as C (:func:`c_source`):

* :class:`~synth.controllers.state_feedback.StateFeedback` (``lqr``, ``place``):
  ``u = u_eq - K (x - x_eq)``;
* :class:`~synth.controllers.state_feedback.SwitchedStateFeedback` (``lm-h2`` on one plant):
  ``sigma = argmin_i (x - x_eq)' P_i (x - x_eq)`` (ties to the lowest index, as the simulator),
  then ``u = u_eq - K_sigma (x - x_eq)``;
* :class:`~synth.controllers.network.NetworkCoordinator` (``lm-h2`` on a network): the
  coordinator of seed 002 section 4 with its memory, ``xi = [x - x_eq; v(k-1)]``, member
  ``sigma = argmin_i xi' P_i xi`` gets ``v_sigma = -K_sigma xi``, the others hold theirs.

Every law clips the inputs it returns to ``[-saturation, saturation]`` when the artifact's
``simulation.saturation`` is set, as :func:`synth.simulate.simulate` does (a network keeps the
clipped value as the held input, as :class:`~synth.controllers.network.NetworkCoordinator`).

The code is self-contained C99 (``<stddef.h>`` only, no allocation, no ``<math.h>`` needed), in
``double`` or, for targets without it, ``float`` (:func:`c_source` ``real="float"``); constants are
written with 17 significant digits, so a ``double`` build holds exactly the artifact's numbers.
The header names the artifact, its SHA-256 and the guarantee.  The seeds' PID and Furuta laws
(``pid``, ``pfl``, ``sida-pbc``) are not exported.

:func:`mat_dict` is the same law for ``scipy.io.savemat`` (MATLAB/Octave), with the model, and
:func:`python_source` a short Python script that builds a state-feedback law (``lqr``, ``place``)
and its closed loop with python-control (``control.ss``, ``control.feedback``).
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from synth import tolerances
from synth.controllers.network import NetworkCoordinator
from synth.controllers.state_feedback import BudgetedSwitchedFeedback, StateFeedback, SwitchedStateFeedback
from synth.errors import ArgumentError, ArtifactError
from synth.methods import rebuild_artifact

#: C types a law may be written in.
REALS = ("double", "float")


@dataclass(frozen=True)
class CExport:
    """The generated files: ``header`` (``<prefix>.h``) and ``source`` (``<prefix>.c``)."""

    prefix: str
    header: str
    source: str
    kind: str

    def write(self, folder: str | Path) -> tuple[Path, Path]:
        """Write both files into ``folder`` (atomically, :func:`synth.jsonfile.write_text`)."""
        from synth.jsonfile import write_text

        folder = Path(folder)
        return (write_text(self.header, folder / f"{self.prefix}.h"),
                write_text(self.source, folder / f"{self.prefix}.c"))


def prefix_of(name: str) -> str:
    """A C identifier from an artifact name (``ip02-networked-h2`` -> ``ip02_networked_h2``)."""
    p = re.sub(r"[^A-Za-z0-9_]", "_", name).strip("_").lower() or "synth"
    return p if not p[0].isdigit() else f"synth_{p}"


def _num(v: float) -> str:
    text = f"{float(v):.17g}"
    return text if any(c in text for c in ".eEn") else text + ".0"


def _array(name: str, values, real: str) -> str:
    flat = np.asarray(values, float).ravel()
    suffix = "f" if real == "float" else ""
    body = ", ".join(_num(v) + suffix for v in flat) if flat.size else "0"
    return f"static const {real} {name}[{max(flat.size, 1)}] = {{{body}}};\n"


def _law(art: dict[str, Any]):
    """The controller of ``art`` rebuilt (what the simulator runs), its operating point and saturation."""
    if art.get("controller") is None:
        raise ArtifactError(f"the artifact has no controller to export (status {art.get('status')})", key="controller")
    rb = rebuild_artifact(art)
    ctrl = rb.controller
    laws = (StateFeedback, SwitchedStateFeedback, BudgetedSwitchedFeedback, NetworkCoordinator)
    if ctrl is None or not isinstance(ctrl, laws):
        raise ArtifactError(f"method {art.get('method')!r} has a law synth does not export to C (state feedback, "
                            "switched and network laws are)", key="method")
    sat = (art.get("simulation") or {}).get("saturation")
    return rb, ctrl, np.asarray(rb.x_eq, float), np.asarray(rb.u_eq, float), sat


def _head(art: dict[str, Any], artifact_bytes: bytes | None, kind: str, real: str) -> str:
    digest = hashlib.sha256(artifact_bytes).hexdigest() if artifact_bytes is not None else "(not given)"
    g = (art.get("costs") or {}).get("guaranteed")
    name = re.sub(r"[^\x20-\x7e]", "?", str(art.get("name", ""))).replace("*/", "* /")
    T = art.get("sampling_period")
    period = "continuous time (no sampling period)" if T is None else f"sampling period {T} s"
    cost = ("no guaranteed cost (the method certifies none)" if g is None
            else f"guaranteed cost {g!r} (costs.guaranteed)")
    return ("/* Generated by synth export from the artifact \"" + name + "\"\n"
            f" * method {art.get('method')}, law: {kind}; {period}\n"
            f" * artifact SHA-256 {digest}\n"
            f" * {cost}\n"
            f" * arithmetic: {real}; do not edit: regenerate with synth export. */\n")


def c_source(art: dict[str, Any], *, prefix: str | None = None, real: str = "double",
             artifact_bytes: bytes | None = None) -> CExport:
    """The law of ``art`` as C99 (module docstring).

    The generated interface (``P`` the prefix)::

        #define P_NX ...      /* measured states (a network: the members' states side by side) */
        #define P_NU ...      /* inputs it returns (a network: every member's, side by side) */
        typedef struct { int mode; ... } P_state;
        void P_init(P_state *s);                           /* before the first sample */
        int  P_step(P_state *s, const P_real x[P_NX], P_real u[P_NU]);   /* returns the mode (from 0) */

    Parameters
    ----------
    art : dict
        A loaded artifact (:func:`synth.artifact.load_artifact`).
    prefix : str, optional
        Of every exported name (default: from the artifact's name).
    real : {"double", "float"}
    artifact_bytes : bytes, optional
        The artifact file as read, for the SHA-256 in the header.

    Raises
    ------
    ArgumentError
        A bad ``real`` or ``prefix``.
    ArtifactError
        No controller, or a law that is not exported.
    """
    if real not in REALS:
        raise ArgumentError(f"expected one of {', '.join(REALS)}, found {real!r}", argument="real")
    prefix = prefix_of(art.get("name", "synth")) if prefix is None else prefix
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", prefix):
        raise ArgumentError(f"expected a C identifier, found {prefix!r}", argument="prefix")
    _, ctrl, x_eq, u_eq, sat = _law(art)
    if isinstance(ctrl, NetworkCoordinator):
        kind, body, nx, nu, extra_state = _network(ctrl, x_eq, u_eq, sat, prefix, real)
    elif isinstance(ctrl, BudgetedSwitchedFeedback):
        kind, body, nx, nu, extra_state = _budgeted(ctrl, x_eq, u_eq, sat, prefix, real)
    elif isinstance(ctrl, SwitchedStateFeedback):
        kind, body, nx, nu, extra_state = _switched(ctrl, x_eq, u_eq, sat, prefix, real)
    else:
        kind, body, nx, nu, extra_state = _feedback(ctrl, x_eq, u_eq, sat, prefix, real)
    P = prefix.upper()
    head = _head(art, artifact_bytes, kind, real)
    header = (head + f"#ifndef {P}_H\n#define {P}_H\n\n"
              f"typedef {real} {prefix}_real;\n"
              f"#define {P}_NX {nx}\n#define {P}_NU {nu}\n\n"
              "typedef struct {\n"
              "    int mode;  /* the mode (member) of the last step, from 0; -1 before the first */\n"
              f"{extra_state}}} {prefix}_state;\n\n"
              f"/* Start a run (no input held yet). */\nvoid {prefix}_init({prefix}_state *s);\n"
              f"/* One sample: measured state x (absolute, the plant's units) in, inputs u (absolute) out;\n"
              f" * returns the mode (member) used, from 0. */\n"
              f"int {prefix}_step({prefix}_state *s, const {prefix}_real x[{P}_NX], {prefix}_real u[{P}_NU]);\n\n"
              f"#endif\n")
    source = head + f'#include <stddef.h>\n#include "{prefix}.h"\n\n' + body
    return CExport(prefix, header, source, kind)


def _clip(sat: float | None, real: str, target: str, n: str) -> str:
    if sat is None:
        return ""
    s = _num(sat) + ("f" if real == "float" else "")
    return (f"    for (i = 0; i < {n}; ++i) {{  /* simulation.saturation: |u| <= {s} */\n"
            f"        if ({target}[i] > {s}) {target}[i] = {s};\n"
            f"        else if ({target}[i] < -{s}) {target}[i] = -{s};\n    }}\n")


def _feedback(ctrl: StateFeedback, x_eq, u_eq, sat, prefix, real):
    K = np.asarray(ctrl.gains[0], float)
    m, n = K.shape
    body = (_array("K", K, real) + _array("X_EQ", x_eq, real) + _array("U_EQ", u_eq, real) + "\n"
            f"void {prefix}_init({prefix}_state *s) {{ s->mode = -1; }}\n\n"
            f"int {prefix}_step({prefix}_state *s, const {real} x[{n}], {real} u[{m}]) {{\n"
            f"    {real} dx[{n}];\n    size_t i, j;\n"
            f"    for (j = 0; j < {n}; ++j) dx[j] = x[j] - X_EQ[j];\n"
            f"    for (i = 0; i < {m}; ++i) {{\n        {real} acc = 0;\n"
            f"        for (j = 0; j < {n}; ++j) acc += K[i * {n} + j] * dx[j];\n"
            f"        u[i] = U_EQ[i] - acc;\n    }}\n" + _clip(sat, real, "u", str(m))
            + "    s->mode = 0;\n    return 0;\n}\n")
    return "state feedback u = u_eq - K (x - x_eq)", body, n, m, ""


def _quadratic_argmin(real: str, N: int, n: int, vec: str) -> str:
    """C lines: ``best`` = argmin_k vec' P_k vec over the stacked ``P`` (ties to the lowest k)."""
    return (f"    for (k = 0; k < {N}; ++k) {{\n        {real} v = 0;\n"
            f"        for (i = 0; i < {n}; ++i) {{\n            {real} row = 0;\n"
            f"            for (j = 0; j < {n}; ++j) row += P[(k * {n} + i) * {n} + j] * {vec}[j];\n"
            f"            v += {vec}[i] * row;\n        }}\n"
            f"        if (k == 0 || v < best_v) {{ best_v = v; best = (int)k; }}\n    }}\n")


def _switched(ctrl: SwitchedStateFeedback, x_eq, u_eq, sat, prefix, real):
    Ks = np.stack([np.asarray(K, float) for K in ctrl.gains])
    Ps = np.stack([np.asarray(P, float) for P in ctrl.lyapunov])
    N, m, n = Ks.shape
    gains = (_array("K", Ks, real) + _array("U_EQ", u_eq, real)) if m else ""  # switching only: no input
    body = (gains + _array("P", Ps, real) + _array("X_EQ", x_eq, real)
            + "\n"
            f"void {prefix}_init({prefix}_state *s) {{ s->mode = -1; }}\n\n"
            f"int {prefix}_step({prefix}_state *s, const {real} x[{n}], {real} u[{m if m else 1}]) {{\n"
            f"    {real} dx[{n}], best_v = 0;\n    size_t i, j, k;\n    int best = 0;\n"
            f"    for (j = 0; j < {n}; ++j) dx[j] = x[j] - X_EQ[j];\n"
            + _quadratic_argmin(real, N, n, "dx")
            + (f"    for (i = 0; i < {m}; ++i) {{\n        {real} acc = 0;\n"
               f"        for (j = 0; j < {n}; ++j) acc += K[((size_t)best * {m} + i) * {n} + j] * dx[j];\n"
               f"        u[i] = U_EQ[i] - acc;\n    }}\n"
               if m else "    u[0] = 0;  /* no input: the switching rule alone acts */\n")
            + _clip(sat, real, "u", str(m)) + "    s->mode = best;\n    return best;\n}\n")
    return "switched state feedback, sigma = argmin_i (x - x_eq)' P_i (x - x_eq)", body, n, max(m, 1), ""


def _budgeted(ctrl: BudgetedSwitchedFeedback, x_eq, u_eq, sat, prefix, real):
    Ks = np.stack([np.asarray(K, float) for K in ctrl.gains])
    Ps = np.stack([np.asarray(P, float) for P in ctrl.lyapunov])
    N, m, n = Ks.shape
    p = max(E.shape[0] for E, _ in ctrl.outputs)
    E = np.zeros((N, p, n))
    F = np.zeros((N, p, m))
    for i, (Ei, Fi) in enumerate(ctrl.outputs):  # padded with zero rows to a common height
        E[i, :Ei.shape[0]] = Ei
        if Fi.size:
            F[i, :Fi.shape[0]] = Fi
    r = "f" if real == "float" else ""
    eta = _num(1.0 + ctrl.hysteresis) + r
    body = (_array("K", Ks, real) + _array("P", Ps, real) + _array("E", E, real) + _array("F", F, real)
            + _array("X_EQ", x_eq, real) + _array("U_EQ", u_eq, real) + "\n"
            f"void {prefix}_init({prefix}_state *s) {{ s->mode = -1; s->budget = 0; }}\n\n"
            f"int {prefix}_step({prefix}_state *s, const {real} x[{n}], {real} u[{m}]) {{\n"
            f"    {real} dx[{n}], V[{N}], du[{m}], best_v = 0;\n    size_t i, j, k;\n    int best = 0, sigma;\n"
            f"    for (j = 0; j < {n}; ++j) dx[j] = x[j] - X_EQ[j];\n"
            f"    for (k = 0; k < {N}; ++k) {{\n        {real} v = 0;\n"
            f"        for (i = 0; i < {n}; ++i) {{\n            {real} row = 0;\n"
            f"            for (j = 0; j < {n}; ++j) row += P[(k * {n} + i) * {n} + j] * dx[j];\n"
            f"            v += dx[i] * row;\n        }}\n        V[k] = v;\n"
            f"        if (k == 0 || v < best_v) {{ best_v = v; best = (int)k; }}\n    }}\n"
            f"    if (s->mode < 0) s->budget = best_v;  /* b_0 = min_i x0' P_i x0, the guarantee */\n"
            f"    /* keep the mode while within (1 + eta) of the smallest and within the budget */\n"
            f"    sigma = (s->mode >= 0 && V[s->mode] <= {eta} * best_v && V[s->mode] <= s->budget) ? s->mode : best;\n"
            f"    for (i = 0; i < {m}; ++i) {{\n        {real} acc = 0;\n"
            f"        for (j = 0; j < {n}; ++j) acc += K[((size_t)sigma * {m} + i) * {n} + j] * dx[j];\n"
            f"        du[i] = -acc;\n        u[i] = U_EQ[i] + du[i];\n    }}\n"
            f"    for (i = 0; i < {p}; ++i) {{  /* the budget loses this sample's cost z'z */\n"
            f"        {real} z = 0;\n"
            f"        for (j = 0; j < {n}; ++j) z += E[((size_t)sigma * {p} + i) * {n} + j] * dx[j];\n"
            f"        for (j = 0; j < {m}; ++j) z += F[((size_t)sigma * {p} + i) * {m} + j] * du[j];\n"
            f"        s->budget -= z * z;\n    }}\n"
            + _clip(sat, real, "u", str(m)) + "    s->mode = sigma;\n    return sigma;\n}\n")
    extra = f"    {real} budget;  /* b_k: what the guarantee has left */\n"
    return (f"switched state feedback with hysteresis {ctrl.hysteresis:g} under the guarantee's budget", body, n, m,
            extra)


def _network(ctrl: NetworkCoordinator, x_eq, u_eq, sat, prefix, real):
    Ks = np.stack([np.asarray(K, float) for K in ctrl.gains])
    Ps = np.stack([np.asarray(P, float) for P in ctrl.lyapunov])
    N, q, nxi = Ks.shape
    nx, nh = ctrl.nx, N * q
    first = [a - nx for a, _ in ctrl.inputs]
    body = (_array("K", Ks, real) + _array("P", Ps, real) + _array("X_EQ", x_eq, real) + _array("U_EQ", u_eq, real)
            + "static const size_t HELD_AT[" + str(N) + "] = {" + ", ".join(str(a) for a in first) + "};\n\n"
            f"void {prefix}_init({prefix}_state *s) {{\n    size_t i;\n    s->mode = -1;\n"
            f"    for (i = 0; i < {nh}; ++i) s->held[i] = 0;  /* v(-1) = 0: nothing received yet */\n}}\n\n"
            f"int {prefix}_step({prefix}_state *s, const {real} x[{nx}], {real} u[{nh}]) {{\n"
            f"    {real} xi[{nxi}], best_v = 0;\n    size_t i, j, k;\n    int best = 0;\n"
            f"    for (j = 0; j < {nx}; ++j) xi[j] = x[j] - X_EQ[j];\n"
            f"    for (j = 0; j < {nh}; ++j) xi[{nx} + j] = s->held[j];\n"
            + _quadratic_argmin(real, N, nxi, "xi")
            + f"    for (i = 0; i < {q}; ++i) {{  /* the served member's fresh input w = -K_sigma xi */\n"
            f"        {real} acc = 0;\n"
            f"        for (j = 0; j < {nxi}; ++j) acc += K[((size_t)best * {q} + i) * {nxi} + j] * xi[j];\n"
            f"        s->held[HELD_AT[best] + i] = -acc;\n    }}\n"
            f"    for (i = 0; i < {nh}; ++i) u[i] = U_EQ[i] + s->held[i];\n"
            + ("" if sat is None else _clip(sat, real, "u", str(nh))
               + f"    for (i = 0; i < {nh}; ++i) s->held[i] = u[i] - U_EQ[i];  /* the clipped value is held */\n")
            + "    s->mode = best;\n    return best;\n}\n")
    extra = f"    {real} held[{nh}];  /* every member's held input deviation v(k - 1) */\n"
    return ("network coordinator: member sigma = argmin_i xi' P_i xi receives v = -K_sigma xi, the others hold",
            body, nx, nh, extra)


def mat_dict(art: dict[str, Any]) -> dict[str, Any]:
    """The law and its model as a dict for ``scipy.io.savemat`` (MATLAB/Octave names).

    Keys: ``A``, ``B`` (the model the design used), ``Ts`` (sampling period, 0 for continuous
    time), ``K`` (gains, ``m x n x N``), ``P`` (Lyapunov matrices, ``n x n x N``, where the law has
    them), ``Pi`` (Metzler matrix), ``x_eq``, ``u_eq``, ``saturation`` (empty when none),
    ``rule`` (the switching rule in words), ``guaranteed``, ``name``, ``method``.
    """
    _, ctrl, x_eq, u_eq, sat = _law(art)
    Ks = np.stack([np.asarray(K, float) for K in ctrl.gains])
    out: dict[str, Any] = {
        "name": str(art.get("name", "")), "method": str(art.get("method", "")),
        "A": np.asarray(art["model"]["A"], float), "B": np.asarray(art["model"]["B"], float),
        "Ts": float(art.get("sampling_period") or 0.0), "K": np.moveaxis(Ks, 0, -1),
        "x_eq": x_eq, "u_eq": u_eq, "saturation": np.zeros((0,)) if sat is None else float(sat),
        "guaranteed": float((art.get("costs") or {}).get("guaranteed") or np.nan),
    }
    lyap = getattr(ctrl, "lyapunov", None)
    if lyap is not None:
        out["P"] = np.moveaxis(np.stack([np.asarray(P, float) for P in lyap]), 0, -1)
        out["Pi"] = np.asarray(art["controller"]["metzler"], float)
        out["rule"] = str(art["controller"].get("switching", ""))
    if isinstance(ctrl, NetworkCoordinator):
        out["rule"] = str(art["controller"].get("law", ""))
        out["states"] = np.asarray(ctrl.states, float) + np.array([1, 0])  # MATLAB's 1-based first:last
        out["held_inputs"] = np.asarray(ctrl.inputs, float) + np.array([1, 0])
    return out


def _py(M) -> str:
    """A nested list literal with every number to 17 significant digits (``repr`` round-trips)."""
    M = np.asarray(M, float)
    if M.ndim == 1:
        return "[" + ", ".join(repr(float(v)) for v in M) + "]"
    return "[" + ",\n     ".join(_py(row) for row in M) + "]"


def python_source(art: dict[str, Any], *, artifact_bytes: bytes | None = None) -> str:
    """A Python script that builds the state-feedback law of ``art`` with python-control.

    The script defines ``plant`` (the model the design used: continuous, or the exact sampled
    model with ``dt = Ts``), ``controller`` (the static gain ``u - u_eq = -K (x - x_eq)`` as a
    ``control.ss`` with no states), ``closed_loop`` (``control.feedback`` of the two, the input
    added to ``u``, the output the state deviation) and prints the closed-loop poles. Numbers have
    17 significant digits, as in the artifact.

    Raises
    ------
    ArtifactError
        For a law that is not one static gain (switched, network, the seeds' PID and Furuta
        laws): python-control's LTI systems do not hold a switching rule (key ``controller``).
    """
    rb, ctrl, x_eq, u_eq, sat = _law(art)
    if not isinstance(ctrl, StateFeedback):
        raise ArtifactError("a switched or network law is not one linear system: only state feedback (lqr, place) "
                            "is written for python-control (the C and .mat exports hold every law)", key="controller")
    K = np.asarray(ctrl.gains[0], float)
    model = art["model"]
    n, m = K.shape[1], K.shape[0]
    states = [str(v) for v in model.get("state_names") or [f"x{i + 1}" for i in range(n)]]
    inputs = [str(v) for v in model.get("input_names") or [f"u{j + 1}" for j in range(m)]]
    discrete_plant = bool(model.get("discrete"))
    Ts = art.get("sampling_period")
    if discrete_plant:
        A, B, dt, what = model["A"], model["B"], (Ts if Ts else True), "the plant as given, in discrete time"
    elif Ts:
        d = art["discretization"]
        A, B, dt, what = d["Ad"], d["Bd"], Ts, f"the exact zero-order-hold discretization at Ts = {Ts!r} s"
    else:
        A, B, dt, what = model["A"], model["B"], 0, "the continuous-time model"
    digest = hashlib.sha256(artifact_bytes).hexdigest() if artifact_bytes is not None else "(not given)"
    name = re.sub(r"[^\x20-\x7e]", "?", str(art.get("name", "")))
    g = (art.get("costs") or {}).get("guaranteed")
    lines = [
        f'"""The {art.get("method")} law of the synth artifact {name!r}, built with python-control.',
        "",
        f"artifact SHA-256 {digest}; " + ("no guaranteed cost (the method certifies none)." if g is None
                                           else f"guaranteed cost {g!r}."),
        "Deviations from the operating point: x = x_abs - x_eq, u = u_abs - u_eq, u = -K x.",
        "Generated by synth export --python; regenerate rather than edit.",
        '"""',
        "import numpy as np",
        "import control",
        "",
        f"# {what} (deviations from the operating point)",
        f"A = np.array({_py(A)})",
        f"B = np.array({_py(np.asarray(B, float).reshape(n, m))})",
        f"K = np.array({_py(K)})  # u = u_eq - K (x - x_eq)",
        f"x_eq = np.array({_py(x_eq)})",
        f"u_eq = np.array({_py(u_eq)})",
        f"saturation = {None if sat is None else float(sat)!r}  # |u| limit of [simulation], None: none",
        f"dt = {dt!r}  # 0: continuous time; else the sampling period [s] (True: a discrete plant's own step)",
        f"states, inputs = {states!r}, {inputs!r}",
        "",
        "plant = control.ss(A, B, np.eye(len(states)), np.zeros((len(states), len(inputs))), dt,",
        "                   states=states, inputs=inputs, outputs=states, name='plant')",
        "# the law as a static gain (no states): input the state deviation, output -K x",
        "controller = control.ss(np.zeros((0, 0)), np.zeros((0, len(states))), np.zeros((len(inputs), 0)), -K, dt,",
        "                        inputs=states, outputs=inputs, name='controller')",
        "# u = r - K x: positive feedback of the plant's state through -K, r added to the input",
        "closed_loop = control.feedback(plant, controller, sign=1)",
        "",
        "",
        "def law(x_abs):",
        '    """The input for the measured (absolute) state, clipped to the saturation if any."""',
        "    u = u_eq - K @ (np.asarray(x_abs, float) - x_eq)",
        "    return u if saturation is None else np.clip(u, -saturation, saturation)",
        "",
        "",
        "if __name__ == '__main__':",
        "    print('closed-loop poles:', np.sort_complex(closed_loop.poles()))",
    ]
    return "\n".join(lines) + "\n"


#: Samples of the closed loop :func:`float_deviation` runs.
DEVIATION_STEPS = 1000


def reference_run(art: dict[str, Any], steps: int = DEVIATION_STEPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States, inputs and modes of the artifact's law on its own design model from ``x0`` (absolute
    states, as the exported ``step`` takes them): ``steps`` samples of the sampled or discrete model,
    or of a 10 ms hold of a continuous one.  What the tests drive the compiled code with."""
    from synth.sampling import discretize

    rb, ctrl, x_eq, u_eq, sat = _law(art)
    network = isinstance(ctrl, NetworkCoordinator)
    model = rb.design_model
    if network:
        A, B = np.asarray(model.A, float), np.asarray(model.B, float)
    elif not rb.time.discrete:
        d = discretize(rb.model, 0.01)
        A, B = d.A, d.B
    else:
        A, B = model.A, model.B
    switched = isinstance(A, (list, tuple))
    x = np.asarray(rb.x0, float).copy()
    memory = hasattr(ctrl, "reset") and hasattr(ctrl, "step")
    if memory:
        ctrl.reset(x - x_eq)
    X, U, S = [], [], []
    for _ in range(steps):
        dx = x - x_eq
        if network:
            v = ctrl.step(dx)
            u, mode = u_eq + v, ctrl.served[-1]
        elif memory:
            u = u_eq + ctrl.step(dx)
            mode = ctrl.last_mode
            if sat is not None:
                u = np.clip(u, -sat, sat)
        else:
            mode = ctrl.mode(dx) if hasattr(ctrl, "mode") else 0
            u = u_eq - np.asarray(ctrl.gains[mode], float) @ dx
            if sat is not None:
                u = np.clip(u, -sat, sat)
        X.append(x.copy())
        U.append(np.atleast_1d(u).copy())
        S.append(mode)
        Ai, Bi = (A[mode], B[mode]) if switched else (A, B)
        x = x_eq + Ai @ dx + (Bi @ (u - u_eq) if np.size(u) else 0.0)
    return np.array(X), np.array(U), np.array(S, int)


def float_deviation(art: dict[str, Any]) -> dict[str, Any] | None:
    """What single precision does to the law along :func:`reference_run`: the largest input
    deviation relative to the largest input, and the number of modes that differ (the law in
    numpy float32, as a float build computes it up to the order of its sums)."""
    _, ctrl, x_eq, u_eq, sat = _law(art)
    if isinstance(ctrl, BudgetedSwitchedFeedback):
        return None  # its budget is a running sum: measured on the compiled float code (tests/test_export.py)
    X, U, S = reference_run(art)
    f = np.float32
    Ks = [np.asarray(K, f) for K in ctrl.gains]
    Ps = [np.asarray(P, f) for P in getattr(ctrl, "lyapunov", None) or ()]
    network = isinstance(ctrl, NetworkCoordinator)
    held = np.zeros(len(u_eq), f)
    dev, modes, counted = 0.0, 0, 0
    floor = tolerances.MODE_FLOOR * float(np.linalg.norm(X[0] - x_eq))
    for x, u, s in zip(X, U, S):
        dx = (x.astype(f) - x_eq.astype(f))
        z = np.concatenate([dx, held]) if network else dx
        mode = int(np.argmin([z @ P @ z for P in Ps])) if Ps else 0
        if network:
            a = ctrl.inputs[mode][0] - ctrl.nx
            held[a:a + ctrl.q] = -(Ks[mode] @ z)
            uf = u_eq.astype(f) + held
        else:
            uf = u_eq.astype(f) - Ks[mode] @ dx
        if sat is not None:
            uf = np.clip(uf, -f(sat), f(sat))
            if network:
                held = uf - u_eq.astype(f)
        if np.linalg.norm(x - x_eq) > floor:  # below it the argmin is rounding (the rule chatters)
            counted += 1
            modes += mode != s
        dev = max(dev, float(np.abs(uf.astype(float) - u).max()) if np.size(u) else 0.0)
    scale = float(np.abs(U).max()) if U.size else 0.0
    return {"input": dev / scale if scale > 0 else dev, "modes": modes, "steps": counted}


__all__ = ["DEVIATION_STEPS", "REALS", "CExport", "c_source", "float_deviation", "mat_dict", "prefix_of",
           "python_source", "reference_run"]
