"""What a design method is to synth: one class that owns the method's spec section, its solve,
its artifact entries, its rebuild and verification rows, its runs and its summary lines.

:mod:`synth.spec`, :mod:`synth.pipeline`, :mod:`synth.artifact`, :mod:`synth.verify` and
:mod:`synth.cli` find a method in the registry (:mod:`synth.methods.registry`), by the spec's
``method`` and plant kind or by an artifact's ``method_tag``, and know no method by name.  Steps
that only some methods have are opt-in capabilities, found by type: :class:`RegionSweep` (the
region-of-attraction sweep of ``[analysis]``) and :class:`SwitchingPlots` (``synth plot``).
``docs/architecture.md`` shows how to add a method.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from synth.errors import SpecError

if TYPE_CHECKING:  # types only: the method modules are imported by the layers that use them
    from pathlib import Path

    from synth.checks.rebuild import Rebuilt
    from synth.checks.rows import Check
    from synth.linear import TimeBase
    from synth.plants.model import PlantModel
    from synth.simulate import Trajectory
    from synth.synthesis.result import Design


def plant_kind(plant_model: str) -> str:
    """The structure of a ``[plant] model``: ``"switched"``, ``"network"``, else ``"single"``."""
    return plant_model if plant_model in ("switched", "network") else "single"


@dataclass(frozen=True)
class SpecContext:
    """What a method's section parser may need to know of the rest of the spec.

    Attributes
    ----------
    time : synth.linear.TimeBase
        Continuous, sampled with ``[sampling] period`` (``time.period``), or a plant given in
        discrete time (``[plant] discrete = true``: ``time.is_given``).
    plant_model : str
        ``[plant] model`` (``"linear"``, ``"furuta"``, ...).
    cutoff : float or None
        ``[simulation] cutoff``: the safety cut-off ``|theta_u|`` [rad] of the runs.
    modes : int or None
        The number of ``[[plant.modes]]`` of a switched plant, of ``[[plant.members]]`` of a
        network (``None`` otherwise).
    """

    time: TimeBase
    plant_model: str
    cutoff: float | None = None
    modes: int | None = None

    @property
    def kind(self) -> str:
        """``"single"`` (one plant), ``"switched"`` or ``"network"`` (:func:`plant_kind`)."""
        return plant_kind(self.plant_model)


@dataclass
class Entries:
    """A method's parts of the artifact (``synth-artifact/1``, ``docs/artifact.md``).

    Attributes
    ----------
    controller : dict or None
        The ``controller`` entry (``None`` when infeasible).
    costs : dict
        The ``costs`` entry (``guaranteed`` at least).
    design : dict
        The method's inputs as used (``design`` entry, ``method`` added by the builder).
    certificates : dict
        Figures ``synth verify`` re-checks.
    outputs : list of dict or None
        ``discretization.outputs`` of a sampled design (``{"Ed", "Fd"}`` per cost).
    grid : dict or None
        The ``grid`` entry (a Metzler grid).
    search : dict or None
        The ``search`` entry (a Metzler search instead of a grid).
    extra : dict
        Method-specific figures (timings, counts), documented in ``docs/artifact.md``.
    network : dict or None
        The ``network`` entry of a design for several plants on one channel (its members,
        references, modes and simulated coordinator).
    discretization : dict or None
        More keys of the ``discretization`` entry (a network's per-mode ``modes``).
    """

    controller: dict[str, Any] | None
    costs: dict[str, Any]
    design: dict[str, Any]
    certificates: dict[str, Any] = field(default_factory=dict)
    outputs: list[dict[str, Any]] | None = None
    grid: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    search: dict[str, Any] | None = None
    network: dict[str, Any] | None = None
    discretization: dict[str, Any] | None = None


@dataclass(frozen=True, eq=False)
class Run:
    """A closed-loop run of an artifact's law, as ``synth simulate`` prints, saves and draws it.

    Attributes
    ----------
    trajectory : Trajectory
    line : str
        What the run did, one line (``simulated on the linear model for 4.2 s: converged, ...``).
    column : str
        The name of the trajectory's ``mode`` column in a CSV (``"mode"``; a network: ``"served"``).
    draw : callable
        ``draw(path, name, window)`` plots the run for the artifact called ``name``.
    """

    trajectory: Trajectory
    line: str
    column: str
    draw: Callable[[str | Path, str, str | None], Any]


class Method:
    """Base class of a design method.  Subclass it, set the class attributes, implement
    :meth:`parse`, :meth:`solve`, :meth:`entries` and :meth:`verify` (and :meth:`summary_lines`),
    and register an instance (:func:`synth.methods.register`).

    Class attributes
    ----------------
    name : str
        The ``[design] method`` value (the artifact's ``method``).
    variant : str or None
        Set when the method shares its name with another that designs for other plant kinds:
        the artifact's ``method_tag`` is then ``name/variant`` (:attr:`tag`).
    legacy_key : str or None
        A variant's top-level artifact key by which an artifact written before ``method_tag``
        existed is known as its own (:func:`synth.methods.registry.artifact_tag`).

    summary : str
        One line for ``synth --help`` and the docs.
    keys : frozenset of str
        The keys its ``[design]`` table accepts (``method`` included).
    sampling : {"either", "required", "forbidden"}
        Whether the design needs ``[sampling]`` (a discrete-time law), refuses it (a
        continuous-time law), or takes either.
    plants : tuple of str or None
        The plant models the method is for (``None``: any single plant).
    kinds : tuple of str
        The plant structures it designs for: ``"single"``, ``"switched"`` (``[[plant.modes]]``),
        ``"network"`` (``[[plant.members]]``).  The registry picks, among the methods of a name,
        the one for the spec's plant (:func:`synth.methods.registry.resolve`).
    state_note : str
        How messages describe the state vector of the law (after ``expected n values``).
    """

    name: ClassVar[str] = ""
    variant: ClassVar[str | None] = None
    legacy_key: ClassVar[str | None] = None
    summary: ClassVar[str] = ""
    keys: ClassVar[frozenset[str]] = frozenset({"method"})
    sampling: ClassVar[str] = "either"
    plants: ClassVar[tuple[str, ...] | None] = None
    kinds: ClassVar[tuple[str, ...]] = ("single",)
    sampling_hint: ClassVar[str] = ""
    state_note: ClassVar[str] = ""
    #: The artifact's result entries (``costs``, ``certificates``, ``grid``, ``analysis``,
    #: ``extra``, ``search``, or dotted keys below them) that :meth:`verify` re-derives and
    #: compares; ``synth verify`` lists every other stored number as not re-checked.
    rechecked: ClassVar[frozenset[str]] = frozenset()
    #: The method's part of the artifact schema, assembled into ``synth/schema/artifact.schema.json`` by
    #: :mod:`synth.methods.schema` (none of the three: the schema checks the common part only).
    #: ``schema_defs``: the ``$defs`` its fragments refer to, by name (``grid``, ``search``).
    schema_defs: ClassVar[dict[str, dict[str, Any]]] = {}
    #: ``schema_properties``: the keys its entries add to the common objects, by the object's path
    #: (``""`` the artifact's top level, ``"design"``, ``"costs"``, ``"certificates"``, ``"plant"``) and
    #: key; checked in every artifact (a key keeps its type whatever method wrote it), and a key several
    #: methods write is given the same schema by each (a shared constant, or its certificate's ``JSON_SCHEMA``).
    schema_properties: ClassVar[dict[str, dict[str, dict[str, Any]]]] = {}
    #: ``artifact_schema``: what only this method's artifacts must hold: the ``then`` of the block ``if
    #: method is <name>`` (a variant: ``if method_tag is <tag>``).
    artifact_schema: ClassVar[dict[str, Any] | None] = None

    @property
    def tag(self) -> str:
        """The key of the method in the registry and the artifact's ``method_tag``."""
        return self.name if self.variant is None else f"{self.name}/{self.variant}"

    def check_context(self, ctx: SpecContext) -> None:
        """Refuse a spec whose plant model or time base the method is not for (exit 2); the plant
        kind was matched when the registry resolved the method."""
        if self.plants is not None and ctx.plant_model not in self.plants:
            raise SpecError(f"method {self.name!r} is for the {' or '.join(self.plants)} plant"
                            f"{'s' if len(self.plants) > 1 else ''}, found plant model {ctx.plant_model!r}",
                            key="plant.model")
        if self.sampling == "required" and not ctx.time.discrete:
            raise SpecError(f"method {self.name!r} is a discrete-time law: it needs [sampling] period"
                            + (f" ({self.sampling_hint})" if self.sampling_hint else ""), key="sampling.period")
        if self.sampling == "forbidden" and ctx.time.discrete:
            raise SpecError(f"method {self.name!r} is a continuous-time law; remove [sampling]"
                            + (f" ({self.sampling_hint})" if self.sampling_hint else ""), key="sampling")

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> Any:
        """Validate the ``[design]`` table (keys already checked against :attr:`keys`) and
        return the method's section: a frozen dataclass with at least ``method`` and ``x0``.

        Raises :class:`~synth.errors.SpecError` naming the key.  Checks that need the
        plant's size happen in :meth:`solve`.
        """
        raise NotImplementedError

    def solve(self, section: Any, plant: PlantModel, *, period: float | None) -> Design:
        """Design: build the method's library call from ``section`` and the plant, map its
        argument errors to spec keys (:func:`synth.spec_fields.spec_keys`), return the result.

        It runs inside the :func:`synth.parallel.execution` block of
        :func:`synth.pipeline.solve_spec`: its grids, searches and sweeps take their workers,
        backend and progress from there, and the method passes none of them."""
        raise NotImplementedError

    @classmethod
    def made(cls, design: Design) -> bool:
        """A variant's test that ``design`` (made in Python, without a spec) is of its own type
        (:func:`synth.methods.registry.for_design`); the method without a variant takes the rest."""
        return False

    def entries(self, design: Design) -> Entries:
        """The artifact entries of ``design`` (JSON types or numpy arrays), the ``design`` entry
        included: read from the design alone, which records the inputs it was made from (a design
        made in Python has no spec section)."""
        raise NotImplementedError

    def rebuild(self, art: dict[str, Any]) -> Rebuilt:
        """An artifact of this method turned back into objects (:func:`synth.checks.rebuild.rebuild`:
        one plant, or a switched one, and the state feedback of ``controller.gains``)."""
        from synth.checks.rebuild import rebuild

        return rebuild(art)

    def verify(self, rb: Rebuilt) -> list[Check]:
        """Every check of an artifact of this method (read from ``rb.art``, never the spec); inside
        the :func:`synth.parallel.execution` block of :func:`synth.verify.verify_artifact`."""
        raise NotImplementedError

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        """Lines ``synth solve`` prints about the designed law (gains, Pi, costs)."""
        return []

    def run(self, rb: Rebuilt, *, x0, t_final: float | None, saturation: float | None, linear: bool) -> Run:
        """The closed loop of ``synth simulate`` from ``x0`` (absolute): the nonlinear plant where built in
        (unless ``linear``), a plant given in discrete time stepped as given, else the linear model;
        ``t_final`` ``None``: :func:`synth.checks.simulation.horizon`."""
        import numpy as np

        from synth.checks.simulation import horizon
        from synth.simulate import simulate, simulate_discrete

        t_final = t_final or horizon(rb)
        if rb.plant is not None and not linear:
            limits = {i: np.pi / 2 for i in type(rb.plant).ANGLE_STATES[:1]}
            tr = simulate(rb.plant.dynamics, rb.controller, x0, t_final=t_final, period=rb.time.step, x_eq=rb.x_eq,
                          u_eq=rb.u_eq, saturation=saturation, angle_limits=limits, converge_tol=1e-2)
            label = f"nonlinear {rb.art['plant']['model']}"
        elif rb.time.is_given:  # a plant given in discrete time is stepped as given
            tr = simulate_discrete(rb.model, rb.controller, x0 - rb.x_eq, steps=rb.time.steps(t_final),
                                   saturation=saturation)
            label = "discrete-time model"
        else:
            tr = simulate(rb.model, rb.controller, x0 - rb.x_eq, t_final=t_final, period=rb.time.step,
                          saturation=saturation)
            label = "linear model"
        return state_feedback_run(rb, tr, label)


def state_feedback_run(rb: Rebuilt, tr: Trajectory, label: str) -> Run:
    """The :class:`Run` of a state-feedback law on ``rb``'s plant: the deviation from the operating
    point, the largest input, the switches of a switched law; drawn by
    :func:`synth.plot.plot_trajectory`."""
    import numpy as np

    unit = ""
    if rb.plant is not None and len(type(rb.plant).INPUT_UNITS) == 1:
        unit = f" {type(rb.plant).INPUT_UNITS[0]}"
    line = (f"simulated on the {label} for {tr.t_end:.4g} s: {tr.status}, "
            f"final |x - x_eq| / |x0 - x_eq| = {tr.final_deviation:.3g}"
            + (f", max |u| = {np.abs(tr.u).max():.4g}{unit}" if tr.u.size else ", no input (switching only)")
            + (f", {tr.switches} switches" if rb.controller.n_modes > 1 else ""))

    def draw(path, name: str, window: str | None):
        from synth.plot import axis_labels, plot_trajectory

        states, inputs = axis_labels(rb.model, rb.plant)
        return plot_trajectory(tr, states, inputs, path, title=f"{name} ({rb.art['method']}, {label})", window=window)

    return Run(tr, line, "mode", draw)


class RegionSweep:
    """Opt-in capability of a method: the region-of-attraction sweep of ``[analysis]`` on the
    nonlinear Furuta pendulum (:func:`synth.pipeline.region_of_attraction`).  Mix it into the
    method's class and implement :meth:`sweep_controller`."""

    def sweep_controller(self, design: Design, *, filter_time: float | None) -> Any:
        """The controller a region-of-attraction sweep runs; ``filter_time`` overrides the
        velocity filter."""
        raise NotImplementedError

    def region_certificate(self, design: Design, plant: Any, *, saturation: float | None) -> Any:
        """The sublevel-set certificate of the design's Lyapunov function on the Furuta plant
        (:mod:`synth.analysis.furuta_roa`), or ``None`` when the method has none."""
        return None


class SwitchingPlots:
    """Opt-in capability of a method whose law switches: ``synth plot`` draws its Metzler grid
    (:func:`synth.plot.plot_cost_grid`) and its trajectories (:meth:`plot_trajectories`)."""

    def plot_trajectories(self, rb: Rebuilt, path: str | Path, *, t_final: float | None, nonlinear: bool,
                          window: str | None, name: str) -> list[str]:
        """Draw the trajectories of ``synth plot --trajectories`` into ``path``; the lines to print
        about them (``t_final`` ``None``: the method's default horizon)."""
        raise NotImplementedError


__all__ = ["Entries", "Method", "RegionSweep", "Run", "SpecContext", "SwitchingPlots", "plant_kind",
           "state_feedback_run"]
