"""Spec files: TOML in, a validated :class:`Spec` out.

Validation is strict: an unknown key is an error (with a suggestion when it
looks like a typo), so a misspelt weight never passes silently.  Checks that
need the plant's size (matrix shapes, pole counts) happen when the design is
built, with the same kind of message: the key, what was expected, what was
found.  See ``docs/spec.md`` for every key.
"""

from __future__ import annotations

import hashlib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from synth import methods
from synth import spec_fields as sf
from synth.errors import SpecError

BUILTIN_MODELS = ("cartpole", "furuta", "reaction_wheel")
MODELS = ("linear", *BUILTIN_MODELS)

# Allowed keys of each table.
_TOP_KEYS = {"name", "description", "plant", "sampling", "design", "simulation", "analysis"}
_PLANT_KEYS = {"model", "A", "B", "param_set", "params", "linearization", "state_names", "input_names"}
_SAMPLING_KEYS = {"period"}
_ANALYSIS_KEYS = {"theta_u_max_deg", "theta_u_step_deg", "t_final", "filter_time", "slice_theta_u_max_deg",
                  "slice_theta_u_step_deg", "slice_dtheta_u_max", "slice_dtheta_u_step"}
_SIM_KEYS = {"t_final", "x0", "saturation", "noise_std", "seed", "nonlinear", "random_initial_states", "cutoff"}


@dataclass(frozen=True)
class PlantSpec:
    """The ``[plant]`` table."""

    model: str
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    param_set: str | None = None
    params: dict[str, float] = field(default_factory=dict)
    linearization: str = "derived"
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()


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


def load_spec(path: str | Path) -> Spec:
    """Read and validate a spec file.

    Raises
    ------
    SpecError
        Unreadable file, malformed TOML, unknown or missing keys, values of
        the wrong type; the message starts with the file name.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"cannot read the spec file: {exc.strerror}", source=str(path)) from None
    return parse_spec(data, source=str(path))


def parse_spec(data: bytes | str, *, source: str = "<string>") -> Spec:
    """Validate spec text (TOML). See :func:`load_spec`."""
    raw_bytes = data.encode() if isinstance(data, str) else data
    try:
        text = raw_bytes.decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError("the spec file is not UTF-8 text", source=source) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"malformed TOML: {exc}", source=source) from None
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
    design = _parse_design(sf.table(raw["design"], "design"),
                           methods.SpecContext(period=period, plant_model=plant.model, cutoff=simulation.cutoff))
    analysis = None
    if "analysis" in raw:
        a = sf.table(raw["analysis"], "analysis")
        sf.check_keys(a, _ANALYSIS_KEYS, "analysis")
        analysis = {}
        for k, v in a.items():
            analysis[k] = sf.number(v, f"analysis.{k}", nonnegative=k == "filter_time", positive=k != "filter_time")
    return Spec(name=name, plant=plant, period=period, design=design, simulation=simulation,
                description=description, analysis=analysis)


def _parse_plant(t: dict) -> PlantSpec:
    sf.check_keys(t, _PLANT_KEYS, "plant")
    if "model" not in t:
        raise SpecError(f"missing key; expected one of: {', '.join(MODELS)}", key="plant.model")
    model = sf.string(t["model"], "plant.model", MODELS)
    names = {k: sf.names(t[k], f"plant.{k}") for k in ("state_names", "input_names") if k in t}
    if model == "linear":
        for bad in ("param_set", "params", "linearization"):
            if bad in t:
                raise SpecError("only built-in models take this key; a linear plant is given by A and B",
                                key=f"plant.{bad}")
        for req in ("A", "B"):
            if req not in t:
                raise SpecError("missing key: model = \"linear\" needs the matrices A and B", key=f"plant.{req}")
        A = sf.matrix(t["A"], "plant.A")
        B = sf.matrix(t["B"], "plant.B", shape=(A.shape[0], None) if A.shape[0] == A.shape[1] else None)
        return PlantSpec(model=model, A=A, B=B, **names)
    for bad in ("A", "B"):
        if bad in t:
            raise SpecError(f"a built-in model builds its own {bad}; use model = \"linear\" to give matrices",
                            key=f"plant.{bad}")
    param_set = sf.string(t["param_set"], "plant.param_set") if "param_set" in t else None
    params = {}
    if "params" in t:
        for k, v in sf.table(t["params"], "plant.params").items():
            params[k] = sf.number(v, f"plant.params.{k}")
    lin = sf.string(t.get("linearization", "derived"), "plant.linearization", ("derived", "printed"))
    return PlantSpec(model=model, param_set=param_set, params=params, linearization=lin, **names)


def _parse_design(t: dict, ctx: methods.SpecContext) -> Any:
    names = tuple(methods.METHODS)
    if "method" not in t:
        raise SpecError(f"missing key; expected one of: {', '.join(names)}", key="design.method")
    method = methods.get(sf.string(t["method"], "design.method", names))
    sf.check_keys(t, method.keys, "design")
    method.check_context(ctx)
    return method.parse(t, ctx)


def _parse_simulation(t: dict) -> SimulationSpec:
    sf.check_keys(t, _SIM_KEYS, "simulation")
    kw: dict[str, Any] = {}
    if "t_final" in t:
        kw["t_final"] = sf.number(t["t_final"], "simulation.t_final", positive=True)
    if "x0" in t:
        kw["x0"] = sf.vector(t["x0"], "simulation.x0")
    if "saturation" in t:
        kw["saturation"] = sf.number(t["saturation"], "simulation.saturation", positive=True)
    if "noise_std" in t:
        v = t["noise_std"]
        arr = sf.vector([v] if isinstance(v, (int, float)) else v, "simulation.noise_std")
        if np.any(arr < 0):
            raise SpecError("expected standard deviations >= 0", key="simulation.noise_std")
        kw["noise_std"] = arr
    if "seed" in t:
        kw["seed"] = sf.integer(t["seed"], "simulation.seed")
    if "nonlinear" in t:
        kw["nonlinear"] = sf.boolean(t["nonlinear"], "simulation.nonlinear")
    if "cutoff" in t:
        kw["cutoff"] = sf.number(t["cutoff"], "simulation.cutoff", positive=True)
    if "random_initial_states" in t:
        kw["random_initial_states"] = sf.integer(t["random_initial_states"], "simulation.random_initial_states",
                                                 minimum=0)
    return SimulationSpec(**kw)
