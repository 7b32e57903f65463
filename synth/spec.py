"""Spec files: TOML in, a validated :class:`Spec` out.

Validation is strict: an unknown key is an error (with a suggestion when it
looks like a typo), so a misspelt weight never passes silently.  Checks that
need the plant's size (matrix shapes, pole counts) happen when the design is
built, with the same kind of message: the key, what was expected, what was
found.  See ``docs/spec.md`` for every key.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from synth import methods
from synth import spec_fields as sf
from synth.errors import SpecError
from synth.linear import TimeBase

if TYPE_CHECKING:  # types only
    from synth.plants import PlantModel

BUILTIN_MODELS = ("cartpole", "furuta", "reaction_wheel")
#: Largest ``[simulation] random_initial_states`` (each start is a closed-loop simulation in verify).
MAX_RANDOM_INITIAL_STATES = 10_000
#: Longest ``[simulation] t_final``: in steps of a plant given in discrete time, in seconds of a
#: continuous loop (verify simulates the whole horizon; beyond these it would take many minutes).
MAX_SAMPLES = 200_000
MAX_T_FINAL = 10_000.0
#: Largest ``[simulation] seed`` (numpy's seeds are non-negative; 2^63 - 1 keeps it an int64).
MAX_SEED = 2**63 - 1
#: ``[plant] model`` values: one plant, a switched plant, several plants on one channel.
MODELS = ("linear", *BUILTIN_MODELS, "switched", "network")

# Allowed keys of each table.
_TOP_KEYS = {"name", "description", "plant", "sampling", "design", "simulation", "analysis"}
_PLANT_KEYS = {"model", "A", "B", "param_set", "params", "linearization", "state_names", "input_names",
               "discrete", "modes", "members"}
_MODE_KEYS = {"A", "B"}
#: A network member: a plant's keys, its cost output and initial state, a label.
_MEMBER_KEYS = {"name", "model", "A", "B", "param_set", "params", "linearization", "state_names", "input_names",
                "E", "F", "x0"}
_SAMPLING_KEYS = {"period"}
_ANALYSIS_KEYS = {"theta_u_max_deg", "theta_u_step_deg", "t_final", "filter_time", "slice_theta_u_max_deg",
                  "slice_theta_u_step_deg", "slice_dtheta_u_max", "slice_dtheta_u_step"}
_SIM_KEYS = {"t_final", "x0", "saturation", "noise_std", "seed", "nonlinear", "random_initial_states", "cutoff"}


@dataclass(frozen=True)
class ModeSpec:
    """One ``[[plant.modes]]`` table of a switched plant (``B`` ``None``: no input)."""

    A: np.ndarray
    B: np.ndarray | None = None


@dataclass(frozen=True)
class PlantSpec:
    """The ``[plant]`` table (or one ``[[plant.members]]`` table of a network)."""

    model: str
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    param_set: str | None = None
    params: dict[str, float] = field(default_factory=dict)
    linearization: str = "derived"
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    #: ``A``, ``B`` (and the design's outputs) are a discrete-time model.
    discrete: bool = False
    #: ``model = "switched"``: the modes.
    modes: tuple[ModeSpec, ...] = ()
    #: ``model = "network"``: the plants sharing the channel.
    members: tuple[MemberSpec, ...] = ()


@dataclass(frozen=True)
class MemberSpec:
    """One ``[[plant.members]]`` table as written: a plant's *description* (a :class:`PlantSpec`,
    not a model), its cost output ``z = E x + F u`` (continuous time) and its initial state.

    It is not a second member type: the model is :class:`synth.network.Member`, built from this by
    :func:`plant_model` once the plant is (``E``, ``F``, ``x0`` are checked against its sizes
    there, once).  It stays apart because :func:`load_spec` reads and validates a spec without
    building any plant (that is :func:`synth.pipeline.build_model`'s step), and the artifact's
    ``plant.members`` entries echo the description (``param_set``, ``linearization``) that a
    model does not hold."""

    name: str
    plant: PlantSpec
    E: np.ndarray
    F: np.ndarray
    x0: np.ndarray


@dataclass(frozen=True)
class SimulationSpec:
    """The optional ``[simulation]`` table used by ``synth verify`` and ``synth simulate``."""

    t_final: float | None = None
    x0: np.ndarray | None = None
    saturation: float | None = None
    noise_std: np.ndarray | None = None
    seed: int = 0
    nonlinear: bool = True
    random_initial_states: int = 20
    cutoff: float | None = None


@dataclass(frozen=True)
class Spec:
    """A validated spec file."""

    name: str
    plant: PlantSpec
    period: float | None
    #: The method's section (:meth:`synth.methods.base.Method.parse`), with ``method`` and ``x0``.
    design: Any
    simulation: SimulationSpec
    description: str = ""
    #: The optional ``[analysis]`` table: a region-of-attraction sweep (built-in pendulums).
    analysis: dict[str, float] | None = None
    source: str = "<string>"
    sha256: str = ""
    raw: dict[str, Any] = field(default_factory=dict)

    @property
    def method(self) -> methods.Method:
        """The registered method that designs this spec: its ``[design] method`` for its plant's
        kind (:func:`synth.methods.resolve`)."""
        return methods.resolve(self.design.method, methods.plant_kind(self.plant.model))


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file (a regular file of at most
    :data:`synth.spec_fields.MAX_SPEC_BYTES`).

    Raises
    ------
    SpecError
        Unreadable file, not a regular file, too large, malformed TOML, unknown or missing
        keys, values of the wrong type; the message starts with the file name.
    """
    path = Path(path)
    return parse_spec(sf.read_spec_file(path), source=str(path))


def parse_spec(data: bytes | str, *, source: str = "<string>") -> Spec:
    """Validate spec text (TOML). See :func:`load_spec`."""
    raw_bytes = data.encode() if isinstance(data, str) else data
    try:
        text = raw_bytes.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError("the spec file is not UTF-8 text", source=source) from None
    raw = sf.toml(text, source)
    try:
        spec = _parse(raw)
    except SpecError as exc:
        raise exc.located(source) from None
    return Spec(
        name=spec.name,
        plant=spec.plant,
        period=spec.period,
        design=spec.design,
        simulation=spec.simulation,
        description=spec.description,
        analysis=spec.analysis,
        source=source,
        sha256=hashlib.sha256(raw_bytes).hexdigest(),
        raw=raw,
    )


def _parse(raw: dict) -> Spec:
    if "identification" in raw:
        raise SpecError("this is an identification spec: run `synth identify` on it, not `synth solve`",
                        key="identification")
    sf.check_keys(raw, _TOP_KEYS, "")
    for req in ("plant", "design"):
        if req not in raw:
            raise SpecError(f"missing the [{req}] table", key=req)
    name = raw.get("name", "unnamed")
    if not isinstance(name, str):
        raise SpecError("expected a string", key="name")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise SpecError("expected a string", key="description")
    plant = _parse_plant(sf.table(raw["plant"], "plant"))
    period = None
    if "sampling" in raw:
        samp = sf.table(raw["sampling"], "sampling")
        sf.check_keys(samp, _SAMPLING_KEYS, "sampling")
        if "period" not in samp:
            raise SpecError("missing key: the sampling period in seconds (omit [sampling] for a "
                            "continuous-time design)", key="sampling.period")
        period = sf.number(samp["period"], "sampling.period")
        if period <= 0:
            raise SpecError(f"expected a sampling period > 0 seconds, found {samp['period']}",
                            key="sampling.period")
    simulation = _parse_simulation(sf.table(raw.get("simulation", {}), "simulation"))
    if plant.discrete and period is not None:
        raise SpecError("a plant given in discrete time (discrete = true) is not sampled: remove [sampling]",
                        key="sampling")
    if plant.model == "network" and period is None:
        raise SpecError("a network shares its channel at sampling instants: [sampling] period is required",
                        key="sampling")
    _check_horizon(simulation.t_final, period, plant.discrete)
    if plant.model == "network" and simulation.x0 is not None:
        raise SpecError("a network's initial states are its members': give x0 in each [[plant.members]] table",
                        key="simulation.x0")
    time = (TimeBase.given() if plant.discrete else TimeBase.continuous() if period is None
            else TimeBase.sampled(period))
    ctx = methods.SpecContext(time=time, plant_model=plant.model,
                              cutoff=simulation.cutoff, modes=len(plant.modes) or len(plant.members) or None)
    design = _parse_design(sf.table(raw["design"], "design"), ctx)
    analysis = None
    if "analysis" in raw:
        a = sf.table(raw["analysis"], "analysis")
        sf.check_keys(a, _ANALYSIS_KEYS, "analysis")
        analysis = {}
        for k, v in a.items():
            analysis[k] = sf.number(v, f"analysis.{k}", nonnegative=k == "filter_time", positive=k != "filter_time")
        _check_sweep_sizes(analysis)
    return Spec(name=name, plant=plant, period=period, design=design, simulation=simulation,
                description=description, analysis=analysis)


#: Most initial states of the region-of-attraction sweep of theta_u(0) (``theta_u_max_deg / theta_u_step_deg``),
#: of its 2-D slice (``(2 theta / step + 1) (2 dtheta / step + 1)``), and the longest run [s]: each state is
#: one nonlinear simulation of ``t_final`` (the shipped Furuta specs: 45 states, 561 in the slice, 10 s).
MAX_SWEEP_STATES = 2000
MAX_SLICE_STATES = 40_000
MAX_SWEEP_SECONDS = 1000.0


def sweep_settings(a: dict[str, float]) -> dict[str, float]:
    """``[analysis]`` with its defaults filled in (the one place they are written): the 1-D sweep of
    theta_u(0) up to 44 deg in 1 deg steps, 10 s a run; the slice, when asked for, over the sweep's range
    in twice its step and over ``dtheta_u`` in tenths of its range."""
    out = {"theta_u_max_deg": 44.0, "theta_u_step_deg": 1.0, "t_final": 10.0, **a}
    if "slice_dtheta_u_max" in a:
        out.setdefault("slice_theta_u_max_deg", out["theta_u_max_deg"])
        out.setdefault("slice_theta_u_step_deg", 2 * out["theta_u_step_deg"])
        out.setdefault("slice_dtheta_u_step", out["slice_dtheta_u_max"] / 10)
    return out


def _check_sweep_sizes(a: dict[str, float]) -> None:
    """The sweep counts of ``[analysis]``, before anything is allocated (one line, the key and the limit)."""
    a = sweep_settings(a)
    th_max, th_step = a["theta_u_max_deg"], a["theta_u_step_deg"]
    if th_max / th_step > MAX_SWEEP_STATES:
        raise SpecError(f"expected at most {MAX_SWEEP_STATES} swept states (theta_u_max_deg / theta_u_step_deg) but "
                        f"found {th_max / th_step:.3g}", key="analysis.theta_u_step_deg")
    if a["t_final"] > MAX_SWEEP_SECONDS:
        raise SpecError(f"expected a run of at most {MAX_SWEEP_SECONDS:g} s per swept state but found "
                        f"{a['t_final']:g}", key="analysis.t_final")
    if "slice_dtheta_u_max" in a:
        sl_max, sl_step = a["slice_theta_u_max_deg"], a["slice_theta_u_step_deg"]
        om_max, om_step = a["slice_dtheta_u_max"], a["slice_dtheta_u_step"]
        count = (2 * sl_max / sl_step + 1) * (2 * om_max / om_step + 1)
        if count > MAX_SLICE_STATES:
            key = "analysis.slice_dtheta_u_step" if om_max / om_step > sl_max / sl_step else \
                "analysis.slice_theta_u_step_deg"
            raise SpecError(f"expected at most {MAX_SLICE_STATES} states in the basin slice but found {count:.3g}",
                            key=key)


def parse_plant(table: dict) -> PlantSpec:
    """Validate a ``[plant]`` table alone (as parsed TOML)."""
    return _parse_plant(sf.table(table, "plant"))


def parse_simulation(table: dict, *, period: float | None = None, discrete: bool = False) -> SimulationSpec:
    """Validate a ``[simulation]`` table alone, its horizon for a design of that time base
    (``period``; ``discrete``: a plant given in discrete time, ``t_final`` in steps)."""
    sim = _parse_simulation(sf.table(table, "simulation"))
    _check_horizon(sim.t_final, period, discrete)
    return sim


def _parse_plant(t: dict, where: str = "plant", keys: set[str] = _PLANT_KEYS) -> PlantSpec:
    sf.check_keys(t, keys, where)
    models = MODELS if where == "plant" else MODELS[:-2]
    if "model" not in t:
        raise SpecError(f"missing key; expected one of: {', '.join(models)}", key=f"{where}.model")
    if where != "plant" and t["model"] in ("switched", "network"):
        raise SpecError("a network member is one plant: \"linear\" or a built-in model", key=f"{where}.model")
    model = sf.string(t["model"], f"{where}.model", models)
    names = {k: sf.names(t[k], f"{where}.{k}") for k in ("state_names", "input_names") if k in t}
    discrete = sf.boolean(t["discrete"], f"{where}.discrete") if "discrete" in t else False
    if discrete and model not in ("linear", "switched"):
        raise SpecError(f"only a linear or switched plant is given in discrete time; model {model!r} is "
                        "continuous (sample it with [sampling])", key=f"{where}.discrete")
    structural = {"linear": (), "switched": ("modes",), "network": ("members",)}.get(model, ())
    for k in ("modes", "members"):
        if k in t and k not in structural:
            need = "switched" if k == "modes" else "network"
            raise SpecError(f"only model = \"{need}\" takes [[{where}.{k}]]", key=f"{where}.{k}")
    if model in ("switched", "network"):
        for bad in ("A", "B", "param_set", "params", "linearization"):
            if bad in t:
                inner = "[[plant.modes]]" if model == "switched" else "[[plant.members]]"
                raise SpecError(f"a {model} plant gives this key in each {inner} table", key=f"{where}.{bad}")
    if model == "switched":
        return PlantSpec(model=model, discrete=discrete, modes=_parse_modes(t), **names)
    if model == "network":
        if "discrete" in t:
            raise SpecError("a network samples its continuous-time members itself", key=f"{where}.discrete")
        for k in names:
            raise SpecError("a network's state and input names come from its members", key=f"{where}.{k}")
        return PlantSpec(model=model, members=_parse_members(t))
    if model == "linear":
        for bad in ("param_set", "params", "linearization"):
            if bad in t:
                raise SpecError("only built-in models take this key; a linear plant is given by A and B",
                                key=f"{where}.{bad}")
        for req in ("A", "B"):
            if req not in t:
                raise SpecError("missing key: model = \"linear\" needs the matrices A and B", key=f"{where}.{req}")
        A = sf.matrix(t["A"], f"{where}.A")
        B = sf.matrix(t["B"], f"{where}.B", shape=(A.shape[0], None) if A.shape[0] == A.shape[1] else None)
        return PlantSpec(model=model, A=A, B=B, discrete=discrete, **names)
    for bad in ("A", "B"):
        if bad in t:
            raise SpecError(f"a built-in model builds its own {bad}; use model = \"linear\" to give matrices",
                            key=f"{where}.{bad}")
    param_set = sf.string(t["param_set"], f"{where}.param_set") if "param_set" in t else None
    params = {}
    if "params" in t:
        for k, v in sf.table(t["params"], f"{where}.params").items():
            params[k] = sf.number(v, f"{where}.params.{k}")
    lin = sf.string(t.get("linearization", "derived"), f"{where}.linearization", ("derived", "printed"))
    return PlantSpec(model=model, param_set=param_set, params=params, linearization=lin, **names)


def plant_model(p: PlantSpec, where: str = "plant") -> PlantModel:
    """The :class:`~synth.plants.PlantModel` of a ``[plant]`` (or ``[[plant.members]]``) table: the
    plant (built-in) and its design model, continuous-time unless given in discrete time; a switched
    plant's modes; a network's members, side by side.  Errors name the key below ``where``."""
    import scipy.linalg

    from synth.linear import LinearModel, SwitchedModel
    from synth.network import Member
    from synth.plants import PlantModel, build_plant

    step = TimeBase.given().step if p.discrete else None
    names = {"state_names": f"{where}.state_names", "input_names": f"{where}.input_names"}
    if p.model == "network":
        members = []
        for i, ms in enumerate(p.members):
            at = f"{where}.members[{i}]"
            pm = plant_model(ms.plant, at)
            keys = {"E": f"{at}.E", "F": f"{at}.F", "x0": f"{at}.x0", "model": at}
            with sf.spec_keys(keys, default=at):
                members.append(Member(pm.model, ms.E, ms.F, ms.x0, name=ms.name, plant=pm.plant, x_eq=pm.x_eq,
                                      u_eq=pm.u_eq))
        blocks = [mm.model for mm in members]
        model = LinearModel(scipy.linalg.block_diag(*[b.A for b in blocks]),
                            scipy.linalg.block_diag(*[b.B for b in blocks]), None,
                            tuple(f"{mm.name}: {s}" for mm in members for s in mm.model.state_names),
                            tuple(f"{mm.name}: {s}" for mm in members for s in mm.model.input_names))
        return PlantModel(None, model, np.zeros(model.n), np.zeros(model.m), tuple(members))
    if p.model == "switched":
        with sf.spec_keys({**names, "A": f"{where}.modes", "B": f"{where}.modes"}, default=where):
            model = SwitchedModel(tuple(md.A for md in p.modes),
                                  None if p.modes[0].B is None else tuple(md.B for md in p.modes),
                                  step, p.state_names, p.input_names)
        return PlantModel(None, model, np.zeros(model.n), np.zeros(model.m))
    if p.model == "linear":
        A = p.A
        if A.shape[0] != A.shape[1]:
            raise SpecError(f"expected a square matrix but found shape {A.shape}", key=f"{where}.A")
        if p.B.shape[0] != A.shape[0]:
            raise SpecError(f"expected shape ({A.shape[0]}, m) but found {p.B.shape}", key=f"{where}.B")
        with sf.spec_keys({**names, "A": f"{where}.A", "B": f"{where}.B"}, default=where):
            model = LinearModel(A, p.B, step, p.state_names, p.input_names)
        return PlantModel(None, model, np.zeros(model.n), np.zeros(model.m))
    with sf.spec_keys({"model": f"{where}.model", "param_set": f"{where}.param_set", "params": f"{where}.params"},
                      default=where):
        plant = build_plant(p.model, p.param_set, p.params)
    if p.linearization == "printed":
        model = plant.printed_model()
        if model is None:
            raise SpecError(f"model {p.model!r} has no printed linear model in its seed; use "
                            "linearization = \"derived\"", key=f"{where}.linearization")
    else:
        model = plant.linearize()
    x_eq, u_eq = plant.equilibrium()
    if p.state_names or p.input_names:
        with sf.spec_keys(names, default=where):
            model = LinearModel(model.A, model.B, None, p.state_names or model.state_names,
                                p.input_names or model.input_names)
    return PlantModel(plant, model, np.asarray(x_eq, float), np.atleast_1d(np.asarray(u_eq, float)))


def _parse_modes(t: dict) -> tuple[ModeSpec, ...]:
    """``[[plant.modes]]``: at least two, square ``A`` of one size, ``B`` in every mode or in none."""
    modes = sf.tables(sf.required(t, "modes", "plant", 'model = "switched" needs one [[plant.modes]] table per '
                                  "mode, each with A (and B unless the rule alone switches)"), "plant.modes")
    if len(modes) < 2:
        raise SpecError(f"expected at least 2 modes but found {len(modes)}", key="plant.modes")
    out: list[ModeSpec] = []
    for i, mt in enumerate(modes):
        where = f"plant.modes[{i}]"
        sf.check_keys(mt, _MODE_KEYS, where)
        A = sf.matrix(sf.required(mt, "A", where, "each mode needs its state matrix A"), f"{where}.A")
        if A.shape[0] != A.shape[1]:
            raise SpecError(f"expected a square matrix but found shape {A.shape}", key=f"{where}.A")
        if out and A.shape != out[0].A.shape:
            raise SpecError(f"expected shape {out[0].A.shape} (as mode 1: every mode has the same state) but "
                            f"found {A.shape}", key=f"{where}.A")
        B = None
        if "B" in mt:
            B = sf.matrix(mt["B"], f"{where}.B", shape=(A.shape[0], None))
            if out and out[0].B is not None and B.shape != out[0].B.shape:
                raise SpecError(f"expected shape {out[0].B.shape} (as mode 1: every mode has the same inputs) "
                                f"but found {B.shape}", key=f"{where}.B")
        if out and (B is None) != (out[0].B is None):
            raise SpecError("expected B in every mode or in none (none: the switching rule alone controls "
                            f"the plant); mode 1 {'has' if out[0].B is not None else 'has no'} B",
                            key=f"{where}.B" if B is not None or out[0].B is None else where)
        out.append(ModeSpec(A, B))
    return tuple(out)


def _parse_members(t: dict) -> tuple[MemberSpec, ...]:
    """``[[plant.members]]``: at least two plants, each with ``E``, ``F`` and ``x0``."""
    tabs = sf.tables(sf.required(t, "members", "plant", 'model = "network" needs one [[plant.members]] table per '
                                 "plant on the channel"), "plant.members")
    if len(tabs) < 2:
        raise SpecError(f"expected at least 2 members sharing the channel but found {len(tabs)}",
                        key="plant.members")
    out = []
    for i, mt in enumerate(tabs):
        where = f"plant.members[{i}]"
        sub = {k: v for k, v in mt.items() if k not in ("name", "E", "F", "x0")}
        sf.check_keys(mt, _MEMBER_KEYS, where)
        plant = _parse_plant(sub, where, _MEMBER_KEYS)
        name = sf.string(mt.get("name", f"member {i + 1}"), f"{where}.name")
        why = "each member needs its cost output z = E x + F u (continuous time) and its initial state x0"
        E = sf.matrix(sf.required(mt, "E", where, why), f"{where}.E")
        F = sf.matrix(sf.required(mt, "F", where, why), f"{where}.F")
        if F.shape[0] != E.shape[0]:
            raise SpecError(f"expected {E.shape[0]} rows (as E) but found {F.shape[0]}", key=f"{where}.F")
        x0 = sf.initial_state(sf.required(mt, "x0", where, why), f"{where}.x0")
        out.append(MemberSpec(name, plant, E, F, x0))
    names = [m.name for m in out]
    for i, nm in enumerate(names):
        if nm in names[:i]:
            raise SpecError(f"member name {nm!r} is used twice", key=f"plant.members[{i}].name")
    return tuple(out)


def _parse_design(t: dict, ctx: methods.SpecContext) -> Any:
    names = methods.names()
    if "method" not in t:
        import difflib

        close = [k for k in t if difflib.get_close_matches(str(k), ["method"], n=1, cutoff=0.6)]
        hint = f" (found {close[0]!r}: did you mean 'method'?)" if close else ""
        raise SpecError(f"missing key; expected one of: {', '.join(names)}{hint}", key="design.method")
    method = methods.resolve(sf.string(t["method"], "design.method", names), ctx.kind)
    sf.check_keys(t, method.keys, "design")
    method.check_context(ctx)
    return method.parse(t, ctx)


def _check_horizon(t_final: float | None, period: float | None, discrete: bool) -> None:
    """A horizon synth verify can simulate: at most :data:`MAX_SAMPLES` steps of a plant given in
    discrete time, :data:`MAX_T_FINAL` seconds of a continuous loop.  (A sampled loop with more
    samples than that is not simulated by verify, which says so: its period decides, not t_final.)"""
    if t_final is None:
        return
    if discrete and t_final > MAX_SAMPLES:
        raise SpecError(f"expected a horizon of at most {MAX_SAMPLES} steps, found {t_final:.3g}",
                        key="simulation.t_final")
    if not discrete and period is None and t_final > MAX_T_FINAL:
        raise SpecError(f"expected a horizon of at most {MAX_T_FINAL:g} s, found {t_final:g} s",
                        key="simulation.t_final")


def _parse_simulation(t: dict) -> SimulationSpec:
    sf.check_keys(t, _SIM_KEYS, "simulation")
    kw: dict[str, Any] = {}
    if "t_final" in t:
        kw["t_final"] = sf.number(t["t_final"], "simulation.t_final", positive=True)
    if "x0" in t:
        kw["x0"] = sf.initial_state(t["x0"], "simulation.x0")
    if "saturation" in t:
        kw["saturation"] = sf.number(t["saturation"], "simulation.saturation", positive=True)
    if "noise_std" in t:
        v = t["noise_std"]
        arr = sf.vector([v] if isinstance(v, (int, float)) else v, "simulation.noise_std")
        if np.any(arr < 0):
            raise SpecError("expected standard deviations >= 0", key="simulation.noise_std")
        kw["noise_std"] = arr
    if "seed" in t:
        kw["seed"] = sf.integer(t["seed"], "simulation.seed", minimum=0, maximum=MAX_SEED)
    if "nonlinear" in t:
        kw["nonlinear"] = sf.boolean(t["nonlinear"], "simulation.nonlinear")
    if "cutoff" in t:
        kw["cutoff"] = sf.number(t["cutoff"], "simulation.cutoff", positive=True)
    if "random_initial_states" in t:
        kw["random_initial_states"] = sf.integer(t["random_initial_states"], "simulation.random_initial_states",
                                                 minimum=0, maximum=MAX_RANDOM_INITIAL_STATES)
    return SimulationSpec(**kw)
