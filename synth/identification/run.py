"""``synth identify SPEC``: the identification spec, the whole procedure and its result.

The spec (TOML, strict: unknown keys are errors)::

    name = "ip02-identification"
    description = "..."                 # optional

    [identification]
    M_p = 0.209                         # measured pendulum mass [kg]
    l_p = 0.3302                        # pivot to centre of mass [m]
    g = 9.81                            # optional, default 9.81

    [identification.cart]
    voltage = 4.0                       # step amplitude nu_0 [V]
    added_mass = 0.25                   # M_k [kg]
    without_mass = "data/step.csv"      # paths relative to the spec's folder
    with_mass = "data/step-mass.csv"
    time_column = "t"                   # optional, default "t"
    voltage_column = "V_m"              # optional, default "V_m"
    position_column = "x_c"             # optional, default "x_c"
    derivative_window = 0.025           # optional [s]
    settle_window = 0.2                 # optional [s]
    settle_tolerance = 0.02             # optional [-]
    truncation_correction = true        # optional

    [identification.pendulum]
    records = ["data/decay-1.csv", "data/decay-2.csv"]
    time_column = "t"                   # optional, default "t"
    angle_column = "alpha"              # optional, default "alpha"
    extrema = 58                        # optional: use the first m extrema
    amplitude_correction = true         # optional

    [reference]                         # optional: values to compare with
    source = "seed 002, Table 4"
    A_eq = 1.2923                       # any of A_eq, B_eq, M_eq, B_p, J_p
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np

from synth import spec_fields as sf
from synth.errors import DataError, SpecError
from synth.identification.cart import analyse_step, cart_parameters, speed_from_position
from synth.identification.data import read_csv
from synth.identification.models import simulate_cart_step, simulate_pendulum_decay
from synth.identification.pendulum import free_decay, pendulum_parameters
from synth.identification.theil import theil, theil_verdict

SCHEMA = "synth-identification/1"
PARAMETERS = ("A_eq", "B_eq", "M_eq", "B_p", "J_p")
UNITS = {"A_eq": "N/V", "B_eq": "N s/m", "M_eq": "kg", "B_p": "N m s/rad", "J_p": "kg m^2"}

_TOP = {"name", "description", "identification", "reference"}
_IDENT = {"M_p", "l_p", "g", "cart", "pendulum"}
_CART = {"voltage", "added_mass", "without_mass", "with_mass", "time_column", "voltage_column",
         "position_column", "derivative_window", "settle_window", "settle_tolerance", "truncation_correction"}
_PEND = {"records", "time_column", "angle_column", "extrema", "amplitude_correction"}
_REF = {"source", *PARAMETERS}


@dataclasses.dataclass(frozen=True)
class CartSpec:
    """``[identification.cart]``."""

    voltage: float
    added_mass: float
    without_mass: Path
    with_mass: Path
    time_column: str = "t"
    voltage_column: str = "V_m"
    position_column: str = "x_c"
    derivative_window: float = 0.025
    settle_window: float = 0.2
    settle_tolerance: float = 0.02
    truncation_correction: bool = True


@dataclasses.dataclass(frozen=True)
class PendulumSpec:
    """``[identification.pendulum]``."""

    records: tuple[Path, ...]
    time_column: str = "t"
    angle_column: str = "alpha"
    extrema: int | None = None
    amplitude_correction: bool = True


@dataclasses.dataclass(frozen=True)
class IdentificationSpec:
    """A validated identification spec."""

    name: str
    M_p: float
    l_p: float
    g: float
    cart: CartSpec
    pendulum: PendulumSpec
    description: str = ""
    reference: dict[str, float] = dataclasses.field(default_factory=dict)
    reference_source: str = ""
    source: str = "<string>"
    sha256: str = ""

    @property
    def data_files(self) -> tuple[Path, ...]:
        """Every record the spec names (cart steps, then pendulum decays)."""
        return (self.cart.without_mass, self.cart.with_mass, *self.pendulum.records)


def _bool(value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise SpecError(f"expected true or false, found {type(value).__name__} {value!r:.40}", key=key)
    return value


def _path(value: Any, key: str, base: Path, root: Path) -> Path:
    """A data path of the spec: relative to the spec's folder ``base``, and inside ``root`` once
    symbolic links and ``..`` are resolved (a spec from elsewhere cannot make synth read, or echo,
    a file outside the folder the user pointed at)."""
    text = sf.string(value, key)
    if not text:
        raise SpecError("expected a file path, found an empty string", key=key)
    p = Path(text)
    p = p if p.is_absolute() else base / p
    real, top = Path(os.path.realpath(p)), Path(os.path.realpath(root))
    if real != top and top not in real.parents:
        raise SpecError(f"the data file {text!r} lies outside {str(root)!r}, the folder data are read from "
                        "(the spec's folder unless another one is given: synth identify --data-root DIR)",
                        key=key)
    return p


def _required(table: dict, key: str, where: str) -> Any:
    if key not in table:
        raise SpecError("missing required key", key=f"{where}.{key}" if where else key)
    return table[key]


def load_identification_spec(path: str | Path, *, data_root: str | Path | None = None) -> IdentificationSpec:
    """Read and validate an identification spec (see the module docstring for the keys).

    Parameters
    ----------
    path : str or Path
        The TOML file; data paths in it are relative to its folder.
    data_root : str or Path, optional
        The folder every data file must lie in (default: the spec's folder).

    Returns
    -------
    IdentificationSpec

    Raises
    ------
    SpecError
        Unreadable or malformed file, unknown or missing key, wrong type; the message
        starts with the file name and names the key.
    """
    path = Path(path)
    src = str(path)
    data = sf.read_spec_file(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError("the spec file is not UTF-8 text", source=src) from None
    raw = sf.toml(text, src)
    try:
        spec = _parse(raw, path.parent, Path(data_root) if data_root is not None else path.parent)
    except SpecError as exc:
        raise exc.located(src) from None
    return dataclasses.replace(spec, source=src, sha256=hashlib.sha256(data).hexdigest())


def _parse(raw: dict, base: Path, root: Path) -> IdentificationSpec:
    sf.check_keys(raw, _TOP, "")
    name = sf.string(_required(raw, "name", ""), "name")
    description = sf.string(raw.get("description", ""), "description")
    ident = sf.table(_required(raw, "identification", ""), "identification")
    sf.check_keys(ident, _IDENT, "identification")
    M_p = sf.number(_required(ident, "M_p", "identification"), "identification.M_p", positive=True)
    l_p = sf.number(_required(ident, "l_p", "identification"), "identification.l_p", positive=True)
    g = sf.number(ident.get("g", 9.81), "identification.g", positive=True)

    w = "identification.cart"
    c = sf.table(_required(ident, "cart", "identification"), w)
    sf.check_keys(c, _CART, w)
    cart = CartSpec(
        voltage=sf.number(_required(c, "voltage", w), f"{w}.voltage"),
        added_mass=sf.number(_required(c, "added_mass", w), f"{w}.added_mass", positive=True),
        without_mass=_path(_required(c, "without_mass", w), f"{w}.without_mass", base, root),
        with_mass=_path(_required(c, "with_mass", w), f"{w}.with_mass", base, root),
        time_column=sf.string(c.get("time_column", "t"), f"{w}.time_column"),
        voltage_column=sf.string(c.get("voltage_column", "V_m"), f"{w}.voltage_column"),
        position_column=sf.string(c.get("position_column", "x_c"), f"{w}.position_column"),
        derivative_window=sf.number(c.get("derivative_window", 0.025), f"{w}.derivative_window", positive=True),
        settle_window=sf.number(c.get("settle_window", 0.2), f"{w}.settle_window", positive=True),
        settle_tolerance=sf.number(c.get("settle_tolerance", 0.02), f"{w}.settle_tolerance", positive=True),
        truncation_correction=_bool(c.get("truncation_correction", True), f"{w}.truncation_correction"),
    )
    if cart.voltage == 0:
        raise SpecError("expected a nonzero step voltage, found 0", key=f"{w}.voltage")

    w = "identification.pendulum"
    p = sf.table(_required(ident, "pendulum", "identification"), w)
    sf.check_keys(p, _PEND, w)
    recs = _required(p, "records", w)
    if isinstance(recs, str):
        recs = [recs]
    if not isinstance(recs, list) or not recs:
        raise SpecError(f"expected a non-empty list of file paths, found {recs!r:.40}", key=f"{w}.records")
    extrema = p.get("extrema")
    if extrema is not None and (isinstance(extrema, bool) or not isinstance(extrema, int) or extrema < 3):
        raise SpecError(f"expected a whole number >= 3 of extrema, found {extrema!r:.40}", key=f"{w}.extrema")
    pend = PendulumSpec(
        records=tuple(_path(r, f"{w}.records[{i}]", base, root) for i, r in enumerate(recs)),
        time_column=sf.string(p.get("time_column", "t"), f"{w}.time_column"),
        angle_column=sf.string(p.get("angle_column", "alpha"), f"{w}.angle_column"),
        extrema=extrema,
        amplitude_correction=_bool(p.get("amplitude_correction", True), f"{w}.amplitude_correction"),
    )

    ref: dict[str, float] = {}
    ref_source = ""
    if "reference" in raw:
        r = sf.table(raw["reference"], "reference")
        sf.check_keys(r, _REF, "reference")
        ref_source = sf.string(r.get("source", ""), "reference.source")
        ref = {k: sf.number(r[k], f"reference.{k}", positive=True) for k in PARAMETERS if k in r}
    return IdentificationSpec(name=name, description=description, M_p=M_p, l_p=l_p, g=g, cart=cart,
                              pendulum=pend, reference=ref, reference_source=ref_source)


def _sha256(path: Path) -> str:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:  # pragma: no cover - read just before
        return ""


def _cart_record(spec: CartSpec, path: Path) -> dict[str, Any]:
    src = str(path)
    cols = read_csv(path, [spec.time_column, spec.voltage_column, spec.position_column])
    t, V, x = cols[spec.time_column], cols[spec.voltage_column], cols[spec.position_column]
    on = np.flatnonzero(np.abs(V) >= 0.5 * abs(spec.voltage))
    if on.size == 0:
        raise DataError(f"no voltage step of {spec.voltage:g} V found (largest |V| is "
                        f"{np.max(np.abs(V)):.3g} V)", source=src, key=spec.voltage_column)
    t_step = float(t[on[0]])
    applied = float(np.mean(V[on[0]:]))
    if abs(applied - spec.voltage) > 0.05 * abs(spec.voltage):
        raise DataError(f"expected a step of {spec.voltage:g} V (identification.cart.voltage), found a mean of "
                        f"{applied:.4g} V after t = {t_step:g} s", source=src, key=spec.voltage_column)
    v = speed_from_position(t, x, window=spec.derivative_window, source=src)
    step = analyse_step(t, v, spec.voltage, t_step=t_step, settle_window=spec.settle_window,
                        settle_tolerance=spec.settle_tolerance,
                        truncation_correction=spec.truncation_correction, source=src)
    return {"t": t, "v": v, "t_step": t_step, "step": step}


def run_identification(spec_path: str | Path, *, data_root: str | Path | None = None) -> dict[str, Any]:
    """Identify A_eq, B_eq, M_eq, B_p, J_p from the records a spec names (seed 002, section 2.5).

    Cart: :func:`~synth.identification.cart.analyse_step` on both steps, then eq. (37)
    (:func:`~synth.identification.cart.cart_parameters`).  Pendulum:
    :func:`~synth.identification.pendulum.free_decay` on each record; ``xi`` and
    ``omega_n`` are averaged over the records (the seed's Table 3 "average of the
    values obtained"), then eq. (39).  Each record is then compared with the
    identified model's simulation (speed for the cart steps, angle for the decays,
    nonlinear pendulum from the first extremum used) by Theil's coefficient (seed
    003 eq. (29)).

    Parameters
    ----------
    spec_path : str or Path
        The identification spec.
    data_root : str or Path, optional
        The folder the data files must lie in (:func:`load_identification_spec`).

    Returns
    -------
    dict
        JSON-ready: ``parameters`` (SI), ``units``, ``theil`` (per record and the
        worst, with verdicts), ``cart`` and ``pendulum`` (intermediate figures),
        ``reference`` (relative differences), ``provenance``.

    Raises
    ------
    SpecError
        A bad spec, attributed to it.
    DataError
        A data file that cannot be used (unreadable, malformed, a record that does not
        settle or has too few extrema), attributed to the file.
    """
    from synth.jsonfile import jsonable

    spec = load_identification_spec(spec_path, data_root=data_root)
    c = spec.cart
    rec0 = _cart_record(c, c.without_mass)
    rec1 = _cart_record(c, c.with_mass)
    s0, s1 = rec0["step"], rec1["step"]
    try:
        A_eq, B_eq, M_eq = cart_parameters((s0.tau, s0.kappa0), (s1.tau, s1.kappa0), c.added_mass)
    except DataError as exc:
        raise SpecError(exc.detail, source=spec.source, key=f"identification.cart.{exc.key}") from None

    theil_rows: list[dict[str, Any]] = []
    for label, rec, mass, path in (("cart step", rec0, 0.0, c.without_mass),
                                   ("cart step with M_k", rec1, c.added_mass, c.with_mass)):
        _, v_model = simulate_cart_step(rec["t"], A_eq=A_eq, B_eq=B_eq, M_eq=M_eq, voltage=c.voltage,
                                        t_step=rec["t_step"], added_mass=mass)
        H = theil(rec["v"], v_model)
        theil_rows.append({"experiment": label, "file": str(path), "signal": "cart speed [m/s]",
                           "H": H, "verdict": theil_verdict(H)})

    p = spec.pendulum
    decays = []
    for path in p.records:
        cols = read_csv(path, [p.time_column, p.angle_column])
        t, a = cols[p.time_column], cols[p.angle_column]
        fd = free_decay(t, a, max_extrema=p.extrema, amplitude_correction=p.amplitude_correction,
                        source=str(path))
        decays.append((path, t, a, fd))
    xi = float(np.mean([d[3].xi for d in decays]))
    omega_n = float(np.mean([d[3].omega_n for d in decays]))
    omega_d = float(np.mean([d[3].omega_d for d in decays]))
    J_p, B_p = pendulum_parameters(xi, omega_n, M_p=spec.M_p, l_p=spec.l_p, g=spec.g)
    if not J_p > 0:
        raise SpecError(f"eq. (39) gives J_p = {J_p:.3g} kg m^2 <= 0: omega_n = {omega_n:.4g} rad/s is too high "
                        f"for M_p = {spec.M_p:g} kg, l_p = {spec.l_p:g} m; check identification.l_p and the "
                        "angle records", source=spec.source, key="identification.pendulum")
    records = []
    for path, t, a, fd in decays:
        Jr, Br = pendulum_parameters(fd.xi, fd.omega_n, M_p=spec.M_p, l_p=spec.l_p, g=spec.g)
        t1 = float(fd.times[0])
        sel = t >= t1
        a_model = simulate_pendulum_decay(t[sel], M_p=spec.M_p, l_p=spec.l_p, J_p=J_p, B_p=B_p, g=spec.g,
                                          alpha0=float(fd.values[0]), t0=t1)
        H = theil(a[sel] - fd.offset, a_model)
        theil_rows.append({"experiment": "pendulum free decay", "file": str(path), "signal": "alpha [rad]",
                           "H": H, "verdict": theil_verdict(H)})
        records.append({"file": str(path), "alpha_first_extremum": float(fd.values[0]), "m": fd.m,
                        "omega_d": fd.omega_d, "omega_d_small_angle": fd.omega_d_small_angle,
                        "tan_phi": fd.tan_phi, "xi": fd.xi, "zero_offset": fd.offset, "omega_n": fd.omega_n,
                        "J_p": Jr, "B_p": Br,
                        "extrema_times": fd.times, "extrema_values": fd.values})

    params = {"A_eq": A_eq, "B_eq": B_eq, "M_eq": M_eq, "B_p": B_p, "J_p": J_p}
    worst = max(theil_rows, key=lambda r: r["H"])
    result: dict[str, Any] = {
        "schema": SCHEMA,
        "name": spec.name,
        "description": spec.description,
        "parameters": params,
        "units": dict(UNITS),
        "theil": {"records": theil_rows, "worst": {"H": worst["H"], "verdict": worst["verdict"]},
                  "thresholds": {"acceptable_below": 0.4, "reasonably_acceptable_up_to": 0.7},
                  "equation": "seed 003 eq. (29)"},
        "cart": {
            "voltage": c.voltage, "added_mass": c.added_mass,
            "tau": s0.tau, "tau_prime": s1.tau, "kappa0": s0.kappa0, "kappa0_prime": s1.kappa0,
            "kappa0_discrepancy": s1.kappa0 / s0.kappa0 - 1.0,
            "steady_speed": s0.steady_speed, "steady_speed_prime": s1.steady_speed,
            "settle_drift": [s0.drift, s1.drift], "truncation_correction": [s0.correction, s1.correction],
            "t_step": [rec0["t_step"], rec1["t_step"]],
            "files": [str(c.without_mass), str(c.with_mass)],
        },
        "pendulum": {"M_p": spec.M_p, "l_p": spec.l_p, "g": spec.g, "omega_d": omega_d, "xi": xi,
                     "omega_n": omega_n, "amplitude_correction": p.amplitude_correction, "records": records},
    }
    if spec.reference:
        result["reference"] = {
            "source": spec.reference_source,
            "values": dict(spec.reference),
            "relative_difference": {k: params[k] / v - 1.0 for k, v in spec.reference.items()},
        }
    import synth

    result["provenance"] = {
        "synth_version": synth.__version__,
        "spec_path": spec.source,
        "spec_sha256": spec.sha256,
        "data_sha256": {str(f): _sha256(f) for f in (c.without_mass, c.with_mass, *p.records)},
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    return jsonable(result)


def format_summary(result: dict[str, Any]) -> str:
    """The table ``synth identify`` prints: parameters, reference, difference, Theil's H."""
    ref = result.get("reference", {})
    lines = [f"{result['name']}: identified parameters (seed 002 section 2.5)",
             f"  {'param':6s} {'identified':>12s} {'reference':>12s} {'diff':>8s}  unit"]
    for k in PARAMETERS:
        v = result["parameters"][k]
        r = ref.get("values", {}).get(k)
        d = ref.get("relative_difference", {}).get(k)
        rs = f"{r:12.6g}" if r is not None else f"{'-':>12s}"
        ds = f"{100 * d:+7.2f}%" if d is not None else f"{'-':>8s}"
        lines.append(f"  {k:6s} {v:12.6g} {rs} {ds}  {result['units'][k]}")
    c, p = result["cart"], result["pendulum"]
    lines.append(f"  tau {c['tau']:.5g} s, tau' {c['tau_prime']:.5g} s, kappa0 {c['kappa0']:.5g}, "
                 f"kappa0' {c['kappa0_prime']:.5g} m/(V s) ({100 * c['kappa0_discrepancy']:+.2f} %)")
    lines.append(f"  omega_d {p['omega_d']:.5g} rad/s, xi {p['xi']:.5g}, omega_n {p['omega_n']:.5g} rad/s "
                 f"(mean of {len(p['records'])} decays, m = {', '.join(str(r['m']) for r in p['records'])})")
    lines.append("  Theil's inequality coefficient (seed 003 eq. (29)):")
    for row in result["theil"]["records"]:
        lines.append(f"    {row['experiment']:20s} H = {row['H']:.4f}  {row['verdict']}  ({Path(row['file']).name})")
    return "\n".join(lines)


def plot_identification(result: dict[str, Any], spec_path: str | Path, path: str | Path, *,
                        data_root: str | Path | None = None) -> Path:
    """Draw each record against the identified model's simulation (needs matplotlib)."""
    from synth.plot import pyplot, save_figure

    plt = pyplot()
    spec = load_identification_spec(spec_path, data_root=data_root)
    par = result["parameters"]
    c = spec.cart
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for ax, mass, f in ((axes[0, 0], 0.0, c.without_mass), (axes[0, 1], c.added_mass, c.with_mass)):
        rec = _cart_record(c, f)
        _, vm = simulate_cart_step(rec["t"], A_eq=par["A_eq"], B_eq=par["B_eq"], M_eq=par["M_eq"],
                                   voltage=c.voltage, t_step=rec["t_step"], added_mass=mass)
        ax.plot(rec["t"], rec["v"], lw=0.8, label="data (differentiated encoder)")
        ax.plot(rec["t"], vm, "k--", lw=1, label="identified model")
        ax.set(title=f"cart step, M_k = {mass:g} kg", xlabel="t [s]", ylabel="speed [m/s]")
        ax.legend(fontsize=8)
    p = spec.pendulum
    for ax, f, rec in zip((axes[1, 0], axes[1, 1]), p.records, result["pendulum"]["records"]):
        cols = read_csv(f, [p.time_column, p.angle_column])
        t, a = cols[p.time_column], cols[p.angle_column]
        t1 = rec["extrema_times"][0]
        sel = t >= t1
        am = simulate_pendulum_decay(t[sel], M_p=spec.M_p, l_p=spec.l_p, J_p=par["J_p"], B_p=par["B_p"],
                                     g=spec.g, alpha0=rec["extrema_values"][0], t0=t1)
        a = a - rec["zero_offset"]
        ax.plot(t, a, lw=0.6, label="data")
        ax.plot(t[sel], am, "k--", lw=0.6, label="identified model")
        ax.plot(rec["extrema_times"], rec["extrema_values"], "r.", ms=3, label=f"extrema (m = {rec['m']})")
        # theta as in every other figure (the record's column is seed 002's alpha); the legend below the
        # axes, where it hides no peak of the decay
        ax.set(title=f"pendulum decay ({Path(f).name})", xlabel="t [s]", ylabel="theta (pendulum angle) [rad]")
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3, frameon=False)
    fig.subplots_adjust(hspace=0.55)
    return save_figure(fig, path, title=result["name"])
