"""The registry of design methods: each method module registers its method at import, and every
layer above finds a method here, by the spec's ``method`` and plant kind or by an artifact's tag.

A method is registered under its *tag* (:attr:`synth.methods.base.Method.tag`): its ``name`` (the
spec's and the artifact's ``method``), followed for a variant by ``/`` and the variant
(``lm-h2/network``: lm-h2 on several plants sharing one channel).  Two methods may share a name when
they design for different plant kinds (:attr:`~synth.methods.base.Method.kinds`); :func:`resolve`
picks the one for the spec's plant.  An artifact records the tag (``method_tag``); one written before
the tag existed has it inferred by :func:`artifact_tag`, the one migration of untagged artifacts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from synth.errors import ArgumentError, ArtifactError, SpecError

if TYPE_CHECKING:  # types only
    from synth.methods.base import Method

#: Every registered method by its tag, in the order they were registered.
METHODS: dict[str, Method] = {}

#: How a spec error names each plant kind (:attr:`synth.methods.base.SpecContext.kind`).
KIND_TEXT = {"single": "one plant", "switched": "a switched plant ([[plant.modes]])",
             "network": "a network of plants on one channel ([[plant.members]])"}


def register(method: Method) -> Method:
    """Add a method to the registry (``docs/architecture.md``, "How to add a method").

    Raises
    ------
    ArgumentError
        If the name is empty, the tag is taken, or a method of the same name already designs for
        one of its plant kinds (the spec could not tell them apart).
    """
    if not method.name or method.tag in METHODS:
        raise ArgumentError(f"expected a new method name, found {method.tag or method.name!r} (taken: "
                            f"{', '.join(METHODS)})", argument="method.name")
    for other in named(method.name):
        both = set(other.kinds) & set(method.kinds)
        if both:
            raise ArgumentError(f"method {method.name!r} already designs for {', '.join(sorted(both))} plants (as "
                                f"{other.tag!r}); give the new one other kinds", argument="method.kinds")
    METHODS[method.tag] = method
    return method


def names() -> tuple[str, ...]:
    """The registered method names (a name with variants once), in the order registered."""
    return tuple(dict.fromkeys(m.name for m in METHODS.values()))


def named(name: str) -> list[Method]:
    """The registered methods called ``name`` (its variants), in the order registered."""
    return [m for m in METHODS.values() if m.name == name]


def get(tag: str) -> Method:
    """The method registered under ``tag`` (a method's name, when it has no variant).

    Raises
    ------
    SpecError
        Naming ``design.method`` when there is none.
    """
    try:
        return METHODS[tag]
    except KeyError:
        raise SpecError(f"unknown method {tag!r}; expected one of: {', '.join(names())}",
                        key="design.method") from None


def resolve(name: str, kind: str) -> Method:
    """The method called ``name`` that designs for plants of ``kind`` (``"single"``, ``"switched"``,
    ``"network"``): the one place where a spec's method and plant select the implementation.

    Raises
    ------
    SpecError
        Naming ``design.method`` for an unknown name; ``plant.model`` when no method of that name
        designs for the plant (with the methods that do).
    """
    variants = named(name)
    if not variants:
        get(name)  # raises, naming the methods there are
    for m in variants:
        if kind in m.kinds:
            return m
    takes = [k for m in variants for k in m.kinds]
    able = list(dict.fromkeys(m.name for m in METHODS.values() if kind in m.kinds))
    hint = f"; use method = {' or '.join(repr(a) for a in able)}" if able else ""
    raise SpecError(f"method {name!r} designs for {' or '.join(KIND_TEXT.get(k, k) for k in takes)}, not for "
                    f"{KIND_TEXT.get(kind, kind)}{hint}", key="plant.model")


def for_design(design: Any) -> Method:
    """The registered method that made ``design`` (a design made in Python, without a spec): among
    the methods of its name, the variant whose :meth:`~synth.methods.base.Method.made` accepts it,
    else the one without a variant.

    Raises
    ------
    SpecError
        Naming ``design.method`` when no method has that name.
    """
    variants = named(design.method)
    if not variants:
        get(design.method)  # raises, naming the methods there are
    for m in variants:
        if m.variant is not None and m.made(design):
            return m
    return next((m for m in variants if m.variant is None), variants[0])


#: The artifact's top-level key that names the registered method which wrote it.
TAG_KEY = "method_tag"


def artifact_tag(art: dict[str, Any]) -> str:
    """The tag of the method that wrote ``art``: its ``method_tag``, or, for an artifact written before
    that key existed, the tag inferred once, here: the variant of its ``method`` whose
    :attr:`~synth.methods.base.Method.legacy_key` the artifact holds, else the method without one.

    Raises
    ------
    ArtifactError
        Naming ``method`` when no registered method has that name, ``method_tag`` when the tag is not
        one of that method's.
    """
    name = art.get("method")
    variants = named(name) if isinstance(name, str) else []
    if not variants:
        raise ArtifactError(f"no verifier for method {name!r}", key="method")
    if TAG_KEY in art:
        tag = art[TAG_KEY]
        if not any(m.tag == tag for m in variants):
            raise ArtifactError(f"expected a tag of method {name!r} ({', '.join(m.tag for m in variants)}), found "
                                f"{tag!r}", key=TAG_KEY)
        return tag
    for m in variants:
        if m.legacy_key is not None and m.legacy_key in art:
            return m.tag
    return next((m for m in variants if m.legacy_key is None), variants[0]).tag


def for_artifact(art: dict[str, Any]) -> Method:
    """The method that reads, rebuilds and verifies ``art`` (by its tag, :func:`artifact_tag`)."""
    return METHODS[artifact_tag(art)]


def rebuild_artifact(art: dict[str, Any]):
    """``art`` turned back into objects by the method that wrote it
    (:meth:`synth.methods.base.Method.rebuild`)."""
    return for_artifact(art).rebuild(art)


__all__ = ["KIND_TEXT", "METHODS", "TAG_KEY", "artifact_tag", "for_artifact", "get", "named", "names",
           "rebuild_artifact", "register", "resolve"]
