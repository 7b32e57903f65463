"""The layers of synth point down only (docs/architecture.md).

Every ``import`` of every module under ``synth/`` is read from its source (function-local
imports included; imports under ``if TYPE_CHECKING:`` are types only and not counted), each
module is reduced to its unit (a top-level module, or a subpackage), and the edges between
units must go down the layer table below and form no cycle.  Also: no module imports a
private name (``_x``) of another module, and the library below the spec layer never names a
spec key or raises SpecError.

Run as a script to print the layers and the edges::

    python tests/test_architecture.py
"""

from __future__ import annotations

import ast
import re
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "synth"

#: The layers, bottom first.  A unit may import units of its own layer or of lower ones.
LAYERS: list[tuple[str, ...]] = [
    ("errors", "tolerances"),
    ("linear", "parallel", "jsonfile"),
    ("sampling",),
    ("plants", "network"),
    ("controllers",),
    ("problems",),
    ("certificates",),
    ("simulate",),
    ("synthesis",),
    ("analysis",),
    ("checks",),
    ("plot", "schema"),
    ("spec_fields",),
    ("methods",),
    ("spec",),
    ("pipeline", "artifact", "verify", "export"),
    ("identification",),
    ("cli", "__main__"),
]
LEVEL = {unit: k for k, units in enumerate(LAYERS) for unit in units}
#: The library: layers below the spec layer speak Python (arguments), not spec keys.
LIBRARY = {unit for unit, k in LEVEL.items() if k < LEVEL["spec_fields"]}


def unit_of(module: str) -> str | None:
    """``synth.synthesis.grid`` -> ``synthesis``; ``synth.pipeline`` -> ``pipeline``; ``synth`` -> None."""
    parts = module.split(".")
    if parts[0] != "synth" or len(parts) == 1:
        return None
    return parts[1]


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _type_checking_lines(tree: ast.AST) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for sub in node.body:
                for n in ast.walk(sub):
                    if hasattr(n, "lineno"):
                        lines.add(n.lineno)
    return lines


def imports(path: Path) -> list[tuple[str, list[str], int]]:
    """``(module imported, names imported from it, line)`` for every import of the file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    skip = _type_checking_lines(tree)
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rsplit(".", 1)[0]
    out = []
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((a.name, [], node.lineno))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            names = [a.name for a in node.names]
            if base == "synth":  # from synth import parallel: the submodules themselves
                for n in names:
                    sub = n if ((PKG / f"{n}.py").exists() or (PKG / n).is_dir()) else None
                    out.append((f"synth.{sub}" if sub else "synth", [], node.lineno))
            else:
                out.append((base, names, node.lineno))
    return out


def edges() -> dict[tuple[str, str], list[str]]:
    """Unit-to-unit edges with the places (``file:line``) that make them."""
    found: dict[tuple[str, str], list[str]] = defaultdict(list)
    for path in sorted(PKG.rglob("*.py")):
        src = unit_of(module_name(path))
        if src is None:
            continue
        for mod, _, line in imports(path):
            dst = unit_of(mod)
            if dst is not None and dst != src:
                found[(src, dst)].append(f"{path.relative_to(ROOT)}:{line}")
    return found


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one unit (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_unit_has_a_layer():
    units = {unit_of(module_name(p)) for p in PKG.rglob("*.py")} - {None}
    assert units <= set(LEVEL), f"units without a layer: {sorted(units - set(LEVEL))}"


def test_imports_point_down_and_form_no_cycle():
    found = edges()
    upward = {e: where for e, where in found.items() if LEVEL[e[0]] < LEVEL[e[1]]}
    assert not upward, "imports pointing up a layer:\n" + "\n".join(
        f"  {a} -> {b}: {', '.join(w)}" for (a, b), w in sorted(upward.items()))
    graph: dict[str, set[str]] = defaultdict(set)
    for a, b in found:
        graph[a].add(b)
    assert not cycles(graph), f"import cycles between units: {cycles(graph)}"


def test_no_cycle_between_modules():
    """Module level too (function-local imports counted): no two modules import each other."""
    graph: dict[str, set[str]] = defaultdict(set)
    for path in sorted(PKG.rglob("*.py")):
        me = module_name(path)
        for mod, names, _ in imports(path):
            if not mod.startswith("synth"):
                continue
            targets = [mod]
            for n in names:  # from synth.methods import lqr: the submodule when it is one
                sub = f"{mod}.{n}"
                if (ROOT / Path(*sub.split("."))).with_suffix(".py").exists():
                    targets.append(sub)
            for t in targets:
                if t != me and t != "synth":
                    graph[me].add(t)
    # a package's __init__ importing its own submodules is not a cycle with them
    for a in list(graph):
        graph[a] = {b for b in graph[a] if not (b.startswith(a + ".") and (PKG / Path(*a.split(".")[1:])).is_dir())}
    assert not cycles(graph), f"import cycles between modules: {cycles(graph)}"


def test_no_private_name_crosses_a_module():
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        for mod, names, line in imports(path):
            if mod.startswith("synth"):
                for n in names:
                    if n.startswith("_") and not n.startswith("__"):
                        bad.append(f"{path.relative_to(ROOT)}:{line} imports {mod}.{n}")
    assert not bad, "\n".join(bad)


#: The synthesis modules the verification layer (``synth/checks/``) still imports, by module, and why.
#: A certificate re-checks itself from :mod:`synth.certificates` (numpy only); what is left are the
#: network's references: the round robin, the periodic schedules, the relaxed DP bound and the
#: rollout (:mod:`synth.synthesis.schedules`, :func:`synth.synthesis.network_h2.network_references`,
#: the margin rate of the round robin), which verify re-derives and compares with the stored figures.
#: They are comparisons, not certificates: a bug there would show as a disagreement with the design's
#: own numbers, not as a certificate passing its own check.  Nothing else may creep in.
CHECKS_IMPORT_FROM_SYNTHESIS = {
    "synth.checks.network": {"synth.synthesis.network_h2", "synth.synthesis.schedules"},
}


def _imported_modules(mod: str, names: list[str]) -> list[str]:
    """``from synth.synthesis import schedules as sc`` imports the module ``synth.synthesis.schedules``."""
    base = PKG.joinpath(*mod.split(".")[1:])
    subs = [f"{mod}.{n}" for n in names if (base / f"{n}.py").exists() or (base / n).is_dir()]
    return subs or [mod]


def test_checks_import_from_synthesis_only_the_network_references():
    """``synth/checks/`` imports no synthesis module for certificates (they re-check themselves from
    :mod:`synth.certificates`); the network's re-derived references are the pinned exception."""
    found: dict[str, set[str]] = defaultdict(set)
    for path in sorted((PKG / "checks").rglob("*.py")):
        for mod, names, _ in imports(path):
            for target in _imported_modules(mod, names):
                if unit_of(target) == "synthesis":
                    found[module_name(path)].add(target)
    assert dict(found) == CHECKS_IMPORT_FROM_SYNTHESIS
    # and the certificates' own unit is below synthesis (the layer test), so it never imports it
    assert LEVEL["certificates"] < LEVEL["simulate"] < LEVEL["synthesis"] < LEVEL["checks"]


def test_the_library_speaks_python():
    """Below the spec layer: no SpecError, no spec key (``design.``, ``plant.``), no CLI flag."""
    pattern = re.compile(r"SpecError|key=\"(design|plant|sampling|simulation|analysis)\.|\"--[a-z]")
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        unit = unit_of(module_name(path))
        if unit not in LIBRARY or unit == "errors":
            continue
        for k, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            if pattern.search(code):
                bad.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not bad, "\n".join(bad)


if __name__ == "__main__":
    found = edges()
    print("layers, bottom first (a unit imports only its own layer and those below):")
    for k, units in enumerate(LAYERS):
        print(f"  {k:2d}  {', '.join(units)}")
    print("\nedges:")
    for (a, b), where in sorted(found.items(), key=lambda e: (LEVEL[e[0][0]], e[0])):
        print(f"  {a:15s} -> {b:15s} ({len(where)} imports)")
    graph: dict[str, set[str]] = defaultdict(set)
    for a, b in found:
        graph[a].add(b)
    up = [e for e in found if LEVEL[e[0]] < LEVEL[e[1]]]
    print(f"\n{len(found)} edges, {len(up)} upward, cycles: {cycles(graph) or 'none'}")
    sys.exit(1 if up or cycles(graph) else 0)


def test_a_new_method_is_one_module(tmp_path):
    """The worked example of docs/architecture.md: one class and its registration, nothing else
    edited, and the method goes from a spec through the artifact to synth verify."""
    from synth import methods

    text = (ROOT / "docs" / "architecture.md").read_text()
    block = re.findall(r"```python\n(.*?)```", text.split("### How to add a method")[1], re.S)[0]
    namespace: dict = {}
    try:
        exec(compile(block, "docs/architecture.md", "exec"), namespace)
        method = block[:block.index("# It then works")].rstrip()
        counts = re.search(r"The method is (\d+) lines: its section and its class \((\d+) with", text)
        assert len(method[method.index("@dataclass"):method.index("methods.register")].rstrip().splitlines()) \
            == int(counts.group(1))
        assert len(method.splitlines()) == int(counts.group(2))
        assert namespace["art"]["status"] == "optimal" and namespace["art"]["method"] == "given-gain"
        assert namespace["checks"] and all(c.passed for c in namespace["checks"])
        from synth.artifact import load_artifact, write_artifact

        path = write_artifact(namespace["art"], tmp_path / "g.json")   # the schema accepts it
        assert load_artifact(path)["design"]["K"] == [[6.0, 4.0]]
    finally:
        methods.METHODS.pop("given-gain", None)


def test_a_method_with_a_rule_with_memory(tmp_path):
    """The second worked example of docs/architecture.md: a method whose controller is a dwell-time
    rule (a rule with memory), with its codec and the simulator's system object registered by the block
    alone; lm-h2's certificate passes, the dwell-time loop converges, keeps each mode at least ``dwell``
    samples and switches less than the argmin rule, and the page states the figures it prints."""
    from itertools import groupby

    import numpy as np

    from synth import methods
    from synth.artifact import load_artifact, write_artifact
    from synth.controllers import codec
    from synth.simulate import simulate_discrete
    from synth.simulate.controller import controller_system
    from synth.verify import verify_artifact

    text = (ROOT / "docs" / "architecture.md").read_text()
    block = re.findall(r"```python\n(.*?)```", text.split("### A method with a new controller structure")[1], re.S)[0]
    before, codecs = set(methods.METHODS), set(codec.CODECS)
    namespace: dict = {}
    try:
        exec(compile(block, "docs/architecture.md", "exec"), namespace)
        own = block[:block.index("# Solved from a spec")].rstrip()
        body = own[own.index("class DwellTimeFeedback"):own.index("controller_system.register(")].rstrip()
        counts = re.search(r"The example's code is (\d+) lines: its classes \((\d+) with the imports", text)
        assert (len(body.splitlines()), len(own.splitlines())) == (int(counts.group(1)), int(counts.group(2)))
        # the block's own registrations, and no other
        assert set(methods.METHODS) - before == {"lm-h2-dwell"}
        assert set(codec.CODECS) - codecs == {"dwell-time-feedback"}
        law_type = namespace["DwellTimeFeedback"]
        assert law_type in controller_system.registry
        art, checks, row = namespace["art"], namespace["checks"], namespace["row"]
        assert art["status"] == "optimal" and art["method_tag"] == "lm-h2-dwell"
        assert art["controller"]["type"] == law_type.TAG and art["design"]["dwell"] == 3
        assert checks and all(c.passed for c in checks)
        assert row.limit == "reported" and 0 < row.data["switches"] < row.data["argmin_switches"]
        assert (f"({row.data['argmin_switches']} switches in" in text and f"switches {row.data['switches']} times"
                in text and f"{row.value:.2f} times" in text)
        # the rule: each mode held at least `dwell` samples (the last run may be cut by the horizon);
        # dwell = 1 is the argmin rule
        rb = methods.for_artifact(art).rebuild(art)
        law = rb.controller
        runs = [len(list(g)) for _, g in groupby(simulate_discrete(rb.model, law, rb.x0, steps=35).mode)]
        assert len(runs) > 2 and min(runs[:-1]) >= law.dwell
        one = law_type(law.gains, law.argmin.lyapunov, dwell=1)
        assert np.array_equal(simulate_discrete(rb.model, one, rb.x0, steps=35).mode,
                              simulate_discrete(rb.model, law.argmin, rb.x0, steps=35).mode)
        # written (the schema accepts it) and read back by the method's own codec
        loaded = load_artifact(write_artifact(art, tmp_path / "dwell.json"))
        assert type(methods.for_artifact(loaded).rebuild(loaded).controller) is law_type
        assert [c.name for c in verify_artifact(loaded) if not c.passed] == []
    finally:
        # the simulator's entry stays (singledispatch cannot unregister): it is keyed by a class that
        # only this block's namespace holds, so no other object dispatches to it
        methods.METHODS.pop("lm-h2-dwell", None)
        codec.CODECS.pop("dwell-time-feedback", None)
