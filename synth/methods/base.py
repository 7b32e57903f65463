"""What a design method is to synth: one class that owns the method's spec section, its solve,
its artifact entries, its verification rows and its summary lines.

:mod:`synth.spec`, :mod:`synth.pipeline`, :mod:`synth.artifact`, :mod:`synth.verify` and
:mod:`synth.cli` dispatch through the registry (:mod:`synth.methods`) and know no method by
name.  ``docs/architecture.md`` shows how to add one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from synth.errors import SpecError

if TYPE_CHECKING:  # types only: the method modules are imported by the layers that use them
    from synth.checks.rebuild import Rebuilt
    from synth.checks.rows import Check
    from synth.plants.model import PlantModel
    from synth.synthesis.result import Design


@dataclass(frozen=True)
class SpecContext:
    """What a method's section parser may need to know of the rest of the spec.

    Attributes
    ----------
    period : float or None
        ``[sampling] period`` (``None``: continuous time).
    plant_model : str
        ``[plant] model`` (``"linear"``, ``"furuta"``, ...).
    discrete_plant : bool
        The plant is given in discrete time (``discrete = true``).
    cutoff : float or None
        ``[simulation] cutoff``: the safety cut-off ``|theta_u|`` [rad] of the runs.
    modes : int or None
        The number of ``[[plant.modes]]`` of a switched plant, of ``[[plant.members]]`` of a
        network (``None`` otherwise).
    """

    period: float | None
    plant_model: str
    discrete_plant: bool = False
    cutoff: float | None = None
    modes: int | None = None

    @property
    def kind(self) -> str:
        """``"single"`` (one plant), ``"switched"`` or ``"network"``."""
        return self.plant_model if self.plant_model in ("switched", "network") else "single"

    @property
    def sampled(self) -> bool:
        """The design runs on a discrete-time model (sampled, or given so)."""
        return self.period is not None or self.discrete_plant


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


class Method:
    """Base class of a design method.  Subclass it, set the class attributes, implement the
    five methods, and register an instance in :mod:`synth.methods`.

    Class attributes
    ----------------
    name : str
        The ``[design] method`` value.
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
        ``"network"`` (``[[plant.members]]``).
    """

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    keys: ClassVar[frozenset[str]] = frozenset({"method"})
    sampling: ClassVar[str] = "either"
    plants: ClassVar[tuple[str, ...] | None] = None
    kinds: ClassVar[tuple[str, ...]] = ("single",)
    sampling_hint: ClassVar[str] = ""
    #: The artifact's result entries (``costs``, ``certificates``, ``grid``, ``analysis``,
    #: ``extra``, ``search``, or dotted keys below them) that :meth:`verify` re-derives and
    #: compares; ``synth verify`` lists every other stored number as not re-checked.
    rechecked: ClassVar[frozenset[str]] = frozenset()

    def check_context(self, ctx: SpecContext) -> None:
        """Refuse a spec whose plant or time base the method is not for (exit 2)."""
        if ctx.kind not in self.kinds:
            what = {"switched": "a switched plant ([[plant.modes]])",
                    "network": "a network of plants on one channel ([[plant.members]])"}[ctx.kind]
            from synth.methods import METHODS

            able = [m.name for m in METHODS.values() if ctx.kind in m.kinds]
            hint = f"; use method = {' or '.join(repr(a) for a in able)}" if able else ""
            raise SpecError(f"method {self.name!r} designs for one plant, not for {what}{hint}", key="plant.model")
        if self.plants is not None and ctx.plant_model not in self.plants:
            raise SpecError(f"method {self.name!r} is for the {' or '.join(self.plants)} plant"
                            f"{'s' if len(self.plants) > 1 else ''}, found plant model {ctx.plant_model!r}",
                            key="plant.model")
        if self.sampling == "required" and not ctx.sampled:
            raise SpecError(f"method {self.name!r} is a discrete-time law: it needs [sampling] period"
                            + (f" ({self.sampling_hint})" if self.sampling_hint else ""), key="sampling.period")
        if self.sampling == "forbidden" and ctx.sampled:
            raise SpecError(f"method {self.name!r} is a continuous-time law; remove [sampling]"
                            + (f" ({self.sampling_hint})" if self.sampling_hint else ""), key="sampling")

    def parse(self, table: dict[str, Any], ctx: SpecContext) -> Any:
        """Validate the ``[design]`` table (keys already checked against :attr:`keys`) and
        return the method's section: a frozen dataclass with at least ``method`` and ``x0``.

        Raises :class:`~synth.errors.SpecError` naming the key.  Checks that need the
        plant's size happen in :meth:`solve`.
        """
        raise NotImplementedError

    def solve(self, section: Any, plant: PlantModel, *, period: float | None, jobs: int | None,
              progress: bool | None) -> Design:
        """Design: build the method's library call from ``section`` and the plant, map its
        argument errors to spec keys (:func:`synth.spec_fields.spec_keys`), return the result."""
        raise NotImplementedError

    def entries(self, design: Design) -> Entries:
        """The artifact entries of ``design`` (JSON types or numpy arrays), the ``design`` entry
        included: read from the design alone, which records the inputs it was made from (a design
        made in Python has no spec section)."""
        raise NotImplementedError

    def verify(self, rb: Rebuilt, *, jobs: int | None) -> list[Check]:
        """Every check of an artifact of this method (read from ``rb.art``, never the spec)."""
        raise NotImplementedError

    def summary_lines(self, art: dict[str, Any]) -> list[str]:
        """Lines ``synth solve`` prints about the designed law (gains, Pi, costs)."""
        return []

    def region_certificate(self, design: Design, plant: Any, *, saturation: float | None) -> Any:
        """The sublevel-set certificate of the design's Lyapunov function on a Furuta plant
        (:mod:`synth.analysis.furuta_roa`), or ``None`` when the method has none."""
        return None

    def sweep_controller(self, design: Design, *, filter_time: float | None) -> Any:
        """The controller a region-of-attraction sweep runs (``[analysis]``); ``filter_time``
        overrides the velocity filter.  Methods without one refuse."""
        raise SpecError(f"no region-of-attraction sweep for method {self.name!r}", key="analysis")


__all__ = ["Entries", "Method", "SpecContext"]
