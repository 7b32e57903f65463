"""Nothing outside a method's own modules dispatches on a method, a plant kind or an artifact key
(docs/architecture.md, "A method is one module").

Every module under ``synth/`` is parsed (``ast``) and these are reported, outside the exempt places:

- **method name**: a comparison (``==``, ``!=``, ``in``, ``not in``) with a registered method's name as a
  string literal, alone or in a tuple, list or set (``law == "pfl"``, ``name in ("lqr", "place")``);
- **plant kind**: a comparison of an attribute ``kind`` or ``plant_model``, or with a structure's literal
  (``"single"``, ``"switched"``, ``"network"``); the truth of ``.members``, ``.network`` or ``.modes``
  (``if plant.members:``) and ``hasattr`` / ``getattr`` of them; and, from the checks layer up,
  ``isinstance`` against a type that tells the plant's structure (:data:`PLANT_TYPES`).  Below the
  checks layer (the library: the state-space types, sampling, the simulator, the synthesis functions)
  a function checking the type of the model it is given is its own business, not a dispatch;
- **artifact key**: ``"key" in art`` / ``not in`` where the right side reads the artifact (``art``,
  ``rb.art``, ``art.get(...)``, ``art[...]``).

Exempt: ``synth/methods/`` (each method's own modules, the registry with its one migration of untagged
artifacts, :func:`synth.methods.artifact_tag`) and ``synth/spec.py`` (the spec layer reads ``[plant]
model`` and hands the registry its plant kind).  Every other hit is in :data:`ALLOWED` with its reason,
or the test fails; an allowed site that is gone fails too, so the list only shrinks.

Run as a script to print every hit, allowed ones included::

    python tests/test_dispatch.py
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

from test_architecture import LEVEL, module_name, unit_of

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "synth"

#: Modules (paths from the repository root, or folders ending in ``/``) where dispatch belongs.
EXEMPT = ("synth/methods/", "synth/spec.py")

#: The names of the built-in methods (the registry adds any registered later).
METHOD_NAMES = {"lqr", "place", "lm-h2", "pid", "pfl", "sida-pbc"}
#: Types whose ``isinstance`` test tells what structure a plant has.
PLANT_TYPES = {"LinearModel", "SwitchedModel", "NetworkModel", "NetworkRebuilt", "Rebuilt", "Member",
               "PlantModel", "Furuta", "CartPole", "ReactionWheel"}
#: The literals of a plant's structure (``SpecContext.kind``).
KIND_LITERALS = {"single", "switched", "network"}
#: Attributes that name a plant's kind.
KIND_ATTRIBUTES = {"kind", "plant_model"}
#: Attributes whose presence or truth tells a plant's structure (``if plant.members:``, ``hasattr(rb, "members")``).
STRUCTURE_ATTRIBUTES = {"members", "network", "modes"}
#: Names that hold an artifact dict.
ARTIFACT_NAMES = {"art", "artifact"}

#: ``(file, rule, source text of the flagged expression)`` -> why it stays.  Keep it short: move the
#: branch into its method instead where it is one.
ALLOWED: dict[tuple[str, str, str], str] = {
    # the artifact and its rebuild write and read the model's own structure; they are generic over it
    ("synth/artifact.py", "plant kind", "isinstance(model, SwitchedModel)"):
        "the model entry of a switched model (its modes, mode 1 in A, B): how the model type is written, "
        "shared by lm-h2 on one plant and on a switched one",
    ("synth/artifact.py", "plant kind", "pm.members"):
        "the plant entry describes the spec's plant as it is: a network's members are written when it has them",
    ("synth/checks/rebuild.py", "artifact key", '"network" in art'):
        "a guard, not a dispatch: the one-plant rebuild refuses a network artifact (tagged or not) and names "
        "the rebuild that reads it",
    ("synth/checks/rebuild.py", "artifact key", '"outputs" in (art.get("discretization") or {"outputs": None})'):
        "reads an optional entry when present (a sampled design's cost factors)",
    # rows every state-feedback method shares: one model or a switched one (its modes), the type of the input
    ("synth/checks/simulation.py", "plant kind", "isinstance(rb.model, SwitchedModel)"):
        "the discretization row compares each mode of a switched model with its own discretization",
    ("synth/checks/simulation.py", "plant kind", "isinstance(dm, SwitchedModel)"):
        "the horizon takes each gain on its own mode's model",
    ("synth/checks/switched.py", "plant kind", "isinstance(rb.model, SwitchedModel)"):
        "a switched model's loop may be stable with every mode unstable: its horizon is found by running it",
    # the controllers layer
    ("synth/controllers/furuta.py", "method name", 'method == "pfl"'):
        "controller_from_design reads a seed-000 [design] table into its controller, a public helper "
        "(benchmarks/figures.py, docs/furuta-control.md); synth.methods.furuta does not use it",
    ("synth/controllers/furuta.py", "method name", 'method == "sida-pbc"'):
        "controller_from_design, as above",
    ("synth/controllers/furuta.py", "method name", 'self.kind == "sida-pbc"'):
        "FurutaLaw.kind is the controller's own variant (its outer law), whose name a method shares",
    ("synth/controllers/furuta.py", "plant kind", 'self.kind == "pfl-collocated"'):
        "FurutaLaw.kind, as above: a controller's field, not a plant's kind",
}


def _literals(node: ast.AST) -> set[str]:
    """The string literals of ``node``: itself, or the elements of a tuple, list or set."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return {node.value}
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return {e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)}
    return set()


def _reads_artifact(node: ast.AST) -> bool:
    """``art``, ``rb.art``, ``art.get(...)``, ``art["x"]``, ``(art.get("x") or {})``, ..."""
    if isinstance(node, ast.Name):
        return node.id in ARTIFACT_NAMES
    if isinstance(node, ast.Attribute):
        return node.attr in ARTIFACT_NAMES or _reads_artifact(node.value)
    if isinstance(node, ast.Subscript):
        return _reads_artifact(node.value)
    if isinstance(node, ast.Call):
        return isinstance(node.func, ast.Attribute) and node.func.attr == "get" and _reads_artifact(node.func.value)
    if isinstance(node, ast.BoolOp):
        return any(_reads_artifact(v) for v in node.values)
    return False


def _type_names(node: ast.AST) -> set[str]:
    if isinstance(node, ast.Name):
        return {node.id}
    if isinstance(node, ast.Attribute):
        return {node.attr}
    if isinstance(node, ast.Tuple):
        return set().union(*(_type_names(e) for e in node.elts))
    return set()


def _tests(tree: ast.AST) -> list[ast.AST]:
    """Expressions whose truth selects a branch: ``if``/``while``/``assert`` tests, conditional
    expressions, comprehension filters, operands of ``and``/``or``/``not``."""
    out: list[ast.AST] = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.If, ast.While, ast.IfExp, ast.Assert)):
            out.append(node.test)
        elif isinstance(node, ast.comprehension):
            out.extend(node.ifs)
        elif isinstance(node, ast.BoolOp):
            out.extend(node.values)
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            out.append(node.operand)
    return out


def hits(text: str, rel: str, methods: set[str] = METHOD_NAMES, *,
         types: bool = True) -> list[tuple[str, str, int, str]]:
    """``(rule, source text, line, file)`` of every dispatch site in the module source ``text``
    (``types``: with the ``isinstance`` tests of plant types)."""
    tree = ast.parse(text, filename=rel)
    found: list[tuple[str, str, int, str]] = []

    def add(rule: str, node: ast.AST) -> None:
        found.append((rule, ast.get_source_segment(text, node) or ast.dump(node), node.lineno, rel))

    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            lits = set().union(*(_literals(s) for s in sides))
            if (any(isinstance(op, (ast.In, ast.NotIn)) for op in node.ops) and isinstance(node.left, ast.Constant)
                    and isinstance(node.left.value, str) and any(_reads_artifact(c) for c in node.comparators)):
                add("artifact key", node)
            elif lits & methods:
                add("method name", node)
            elif lits & KIND_LITERALS or any(isinstance(s, ast.Attribute) and s.attr in KIND_ATTRIBUTES
                                             for s in sides):
                add("plant kind", node)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            if (node.func.id == "isinstance" and len(node.args) == 2 and types
                    and _type_names(node.args[1]) & PLANT_TYPES):
                add("plant kind", node)
            elif (node.func.id in ("hasattr", "getattr") and len(node.args) >= 2
                  and _literals(node.args[1]) & STRUCTURE_ATTRIBUTES):
                add("plant kind", node)
        elif isinstance(node, ast.match_case):
            if _literals(getattr(node.pattern, "value", ast.Constant(None))) & methods:
                add("method name", node.pattern)
    for test in _tests(tree):
        if isinstance(test, ast.Attribute) and test.attr in STRUCTURE_ATTRIBUTES:
            add("plant kind", test)
    return found


def every_hit(methods: set[str] = METHOD_NAMES) -> list[tuple[str, str, int, str]]:
    out = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        if any(rel == e or (e.endswith("/") and rel.startswith(e)) for e in EXEMPT):
            continue
        types = LEVEL.get(unit_of(module_name(path)) or "cli") >= LEVEL["checks"]
        out.extend(hits(path.read_text(), rel, methods, types=types))
    return out


def _registered() -> set[str]:
    from synth import methods

    return METHOD_NAMES | set(methods.METHODS)


def test_nothing_outside_the_methods_dispatches_on_a_method_kind_or_key():
    bad = [f"{f}:{line}: {rule}: {src}" for rule, src, line, f in every_hit(_registered())
           if (f, rule, src) not in ALLOWED]
    assert not bad, ("dispatch outside the methods (move it into the method, or allow it in "
                     "tests/test_dispatch.py with a reason):\n" + "\n".join(bad))


def test_the_allowlist_has_no_stale_entry():
    """Each allowed site still exists: a branch that moved into its method leaves the list."""
    seen = {(f, rule, src) for rule, src, _, f in every_hit(_registered())}
    stale = [k for k in ALLOWED if k not in seen]
    assert not stale, f"allowed sites no longer found: {stale}"


def test_the_scan_sees_each_rule():
    """The rules catch what they are for (a scan that finds nothing would pass too)."""
    src = '''
if method == "lm-h2" or name in ("pfl", "sida-pbc"): pass
if ctx.kind == "network" or isinstance(model, SwitchedModel) or plant.members: pass
if "network" in art or "x" not in (rb.art.get("controller") or {}) or hasattr(rb, "members"): pass
'''
    rules = sorted(rule for rule, *_ in hits(src, "probe.py"))
    assert rules == ["artifact key"] * 2 + ["method name"] * 2 + ["plant kind"] * 4, rules


if __name__ == "__main__":
    found = every_hit(_registered())
    for rule, src, line, f in found:
        mark = "allowed" if (f, rule, src) in ALLOWED else "FAIL   "
        print(f"{mark} {f}:{line}: {rule}: {src}")
    fails = sum((f, rule, src) not in ALLOWED for rule, src, _, f in found)
    print(f"\n{len(found)} sites, {len(found) - fails} allowed, {fails} not allowed")
    sys.exit(1 if fails else 0)
