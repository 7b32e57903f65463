"""The artifact's ``controller`` entry and the controller objects, one codec per type, keyed by a tag.

Each controller type writes itself (``to_json``) and reads itself back (``from_json``, with what
the entry does not hold: the plant's size, the network's blocks, the sampled costs); the entry's
``type`` names the type:

* ``"state-feedback"``: :class:`~synth.controllers.state_feedback.StateFeedback` (lqr, place);
* ``"switched-state-feedback"``: :class:`~synth.controllers.state_feedback.SwitchedStateFeedback`
  (lm-h2);
* ``"budgeted-switched-feedback"``: :class:`~synth.controllers.state_feedback.BudgetedSwitchedFeedback`
  (lm-h2 with the hysteresis rule);
* ``"network-coordinator"``: :class:`~synth.controllers.network.NetworkCoordinator` (lm-h2 on a network);
* ``"pid"``: :class:`~synth.controllers.reaction_wheel_pid.ReactionWheelPID` (pid).

``"pfl"`` and ``"sida-pbc"`` are laws of the Furuta pendulum that their method rebuilds from the
plant and the gains.  An artifact written before the tag has none: :func:`controller_type`
infers it from the keys, in this one place (called by the artifact's migration,
:func:`synth.artifact.migrate`).  Each type carries the JSON Schema of its entry (``JSON_SCHEMA``),
from which the artifact schema's ``controller`` part is generated (:mod:`synth.methods.schema`).
A controller type of one's own joins with :func:`register`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from synth.controllers.network import ARGMIN_XI, NetworkCoordinator
from synth.controllers.reaction_wheel_pid import ReactionWheelPID
from synth.controllers.state_feedback import BudgetedSwitchedFeedback, StateFeedback, SwitchedStateFeedback
from synth.errors import ArgumentError

#: The controller types by their tag.
CODECS: dict[str, type] = {cls.TAG: cls for cls in (StateFeedback, SwitchedStateFeedback, BudgetedSwitchedFeedback,
                                                     NetworkCoordinator, ReactionWheelPID)}
#: The tags of the state-feedback laws, whose entry holds the gains (``controller.gains``).
GAIN_TYPES = (StateFeedback.TAG, SwitchedStateFeedback.TAG, BudgetedSwitchedFeedback.TAG, NetworkCoordinator.TAG)


def register(cls: type) -> type:
    """Add a controller type to :data:`CODECS` under its ``TAG`` (a controller of one's own, as
    ``docs/architecture.md`` shows); usable as a class decorator.

    The type writes its entry (``to_json()``, with ``"type": TAG``) and reads it back
    (``from_json(entry, **context)``, a classmethod).  It may carry the JSON Schema of its entry
    (``JSON_SCHEMA``, a dict, as the built-in types do): the schema generated from the registered
    types (:func:`synth.methods.schema.generate`) then checks an entry of its tag against it; without
    one, its entry is any object.

    Raises
    ------
    ArgumentError
        If the type has no string ``TAG``, the tag is taken, ``to_json`` / ``from_json`` is missing, or
        ``JSON_SCHEMA`` is not a dict (argument ``cls``).
    """
    tag = getattr(cls, "TAG", None)
    if not isinstance(tag, str) or not tag:
        raise ArgumentError(f"expected a controller type with a string TAG, found {tag!r:.60}", argument="cls")
    if tag in CODECS:
        raise ArgumentError(f"expected a new controller tag, found {tag!r} (taken: {', '.join(CODECS)})",
                            argument="cls")
    missing = [name for name in ("to_json", "from_json") if not callable(getattr(cls, name, None))]
    if missing:
        raise ArgumentError(f"expected a controller type with to_json and from_json, {cls.__name__} lacks "
                            f"{', '.join(missing)}", argument="cls")
    fragment = getattr(cls, "JSON_SCHEMA", None)
    if fragment is not None and not isinstance(fragment, dict):
        raise ArgumentError(f"expected a JSON Schema (a dict) as {cls.__name__}.JSON_SCHEMA, found "
                            f"{type(fragment).__name__}", argument="cls")
    CODECS[tag] = cls
    return cls


def controller_type(entry: Mapping[str, Any]) -> str | None:
    """The tag of a ``controller`` entry: its ``type``; in an artifact written before the tag, the type
    its keys imply (``rule``: the budgeted rule; ``switching`` on ``xi``: a network coordinator; other
    ``switching``: the argmin rule; ``gains`` alone: state feedback); ``None`` for an entry with
    neither (a law its method reads).

    Raises
    ------
    ArgumentError
        A ``type`` that is not a string (argument ``type``).
    """
    tag = entry.get("type")
    if tag is not None:
        if not isinstance(tag, str):
            raise ArgumentError(f"expected a string, found {tag!r:.60}", argument="type")
        return tag
    if "gains" not in entry:
        return None
    if "rule" in entry:
        return BudgetedSwitchedFeedback.TAG
    if "switching" in entry:
        return NetworkCoordinator.TAG if entry["switching"] == ARGMIN_XI else SwitchedStateFeedback.TAG
    return StateFeedback.TAG


def to_json(controller: Any) -> dict[str, Any]:
    """The ``controller`` entry of a controller (its ``to_json``), tagged.

    Raises
    ------
    ArgumentError
        A controller of no registered type (argument ``controller``).
    """
    if type(controller) not in CODECS.values():
        raise ArgumentError(f"expected one of the controllers {', '.join(c.__name__ for c in CODECS.values())}, "
                            f"found {type(controller).__name__}", argument="controller")
    return controller.to_json()


def from_json(entry: Mapping[str, Any], **context: Any) -> Any:
    """The controller of a ``controller`` entry, by its tag (:func:`controller_type`); ``context`` is
    what its type's ``from_json`` needs beyond the entry (``n``, ``m``; ``outputs``; ``states``, ...).

    Raises
    ------
    ArgumentError
        An unknown tag (argument ``type``), or the type's own errors, naming the key below the entry.
    """
    tag = controller_type(entry)
    if tag not in CODECS:
        raise ArgumentError(f"expected a controller type of {', '.join(CODECS)}, found {tag!r}", argument="type")
    return CODECS[tag].from_json(entry, **context)


__all__ = ["CODECS", "GAIN_TYPES", "controller_type", "from_json", "register", "to_json"]
