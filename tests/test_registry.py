"""The registry of design methods (synth/methods/registry.py): the built-ins register themselves as
any method does, a name may have variants for other plant kinds, the spec's method and plant pick
one, and an artifact's ``method_tag`` (inferred for an artifact written without it) picks it back."""

from __future__ import annotations

import pytest

from synth import methods
from synth.errors import ArgumentError, ArtifactError, SpecError
from synth.methods.base import Method
from synth.parallel import Execution
from synth.spec import parse_spec

LINEAR = '[plant]\nmodel = "linear"\nA = [[0.0, 1.0], [2.0, 0.0]]\nB = [[0.0], [1.0]]\n'
SWITCHED = ('[plant]\nmodel = "switched"\n[[plant.modes]]\nA = [[1.0]]\nB = [[1.0]]\n[[plant.modes]]\nA = [[2.0]]\n'
            'B = [[1.0]]\n')


def test_the_builtins_are_registered_in_the_documented_order():
    assert methods.names() == ("lqr", "place", "lm-h2", "pid", "pfl", "sida-pbc")
    assert list(methods.METHODS) == ["lqr", "place", "lm-h2", "lm-h2/network", "pid", "pfl", "sida-pbc"]
    assert [m.tag for m in methods.named("lm-h2")] == ["lm-h2", "lm-h2/network"]


@pytest.mark.parametrize("kind, tag", [("single", "lm-h2"), ("switched", "lm-h2"), ("network", "lm-h2/network")])
def test_the_spec_s_plant_kind_picks_the_variant(kind, tag):
    assert methods.resolve("lm-h2", kind).tag == tag


def test_a_method_for_another_kind_is_refused_naming_the_ones_that_take_it():
    with pytest.raises(SpecError, match="designs for one plant, not for a switched plant.*use method = 'lm-h2'") as e:
        methods.resolve("lqr", "switched")
    assert e.value.key == "plant.model"
    with pytest.raises(SpecError, match="unknown method 'hinf'") as e:
        methods.resolve("hinf", "single")
    assert e.value.key == "design.method"


class _Given(Method):
    name = "given-k"
    summary = "a test method"
    keys = frozenset({"method"})

    def parse(self, table, ctx):
        return None


class _GivenSwitched(_Given):
    variant = "switched"
    kinds = ("switched",)
    legacy_key = "modes_of_k"


@pytest.fixture
def variants():
    one, two = methods.register(_Given()), methods.register(_GivenSwitched())
    try:
        yield one, two
    finally:
        methods.METHODS.pop(one.tag, None)
        methods.METHODS.pop(two.tag, None)


def test_a_method_of_one_s_own_takes_a_variant_as_the_builtins_do(variants):
    one, two = variants
    assert methods.resolve("given-k", "single") is one and methods.resolve("given-k", "switched") is two
    assert methods.names().count("given-k") == 1
    assert methods.for_artifact({"method": "given-k", "method_tag": "given-k/switched"}) is two
    # written before the tag: known by its variant's entry, else the method without a variant
    assert methods.artifact_tag({"method": "given-k", "modes_of_k": []}) == "given-k/switched"
    assert methods.artifact_tag({"method": "given-k"}) == "given-k"


def test_register_refuses_a_taken_tag_or_a_kind_two_variants_would_share(variants):
    with pytest.raises(ArgumentError, match="expected a new method name"):
        methods.register(_Given())

    class Clash(_Given):
        variant = "other"

    with pytest.raises(ArgumentError, match="already designs for single plants") as e:
        methods.register(Clash())
    assert e.value.argument == "method.kinds"


def test_an_untagged_artifact_is_migrated_once_by_its_entries():
    assert methods.artifact_tag({"method": "lm-h2", "network": {}}) == "lm-h2/network"
    assert methods.artifact_tag({"method": "lm-h2", "grid": {}}) == "lm-h2"
    assert methods.artifact_tag({"method": "pfl"}) == "pfl"
    with pytest.raises(ArtifactError, match="no verifier for method 'hinf'"):
        methods.artifact_tag({"method": "hinf"})
    with pytest.raises(ArtifactError, match="expected a tag of method 'lm-h2'") as e:
        methods.artifact_tag({"method": "lm-h2", "method_tag": "lqr"})
    assert e.value.key == "method_tag"


def test_the_spec_knows_its_method_and_the_pipeline_uses_it():
    spec = parse_spec(SWITCHED + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\nx0 = [1.0]\n'
                      '[[design.outputs]]\nE = [[1.0]]\nF = [[0.1]]\n[[design.outputs]]\nE = [[1.0]]\nF = [[0.1]]\n'
                      '[design.grid]\nstep = 0.5\n')
    assert spec.method is methods.get("lm-h2")


def test_the_furuta_steps_are_a_capability_found_by_type():
    """The region-of-attraction sweep is for methods that have it (RegionSweep), not a hook of every
    method: place on the Furuta pendulum with [analysis] is refused naming the key."""
    from synth.pipeline import solve_spec

    assert [m.name for m in methods.METHODS.values() if isinstance(m, methods.RegionSweep)] == \
        ["lqr", "pfl", "sida-pbc"]
    assert [m.tag for m in methods.METHODS.values() if isinstance(m, methods.SwitchingPlots)] == \
        ["lm-h2", "lm-h2/network"]
    spec = parse_spec('[plant]\nmodel = "furuta"\n[design]\nmethod = "place"\n'
                      'poles = [[-2.0, 0.0], [-3.0, 0.0], [-4.0, 0.0], [-5.0, 0.0]]\n[analysis]\nt_final = 1.0\n')
    with pytest.raises(SpecError, match="no region-of-attraction sweep for method 'place'") as e:
        solve_spec(spec, execution=Execution(jobs=1))
    assert e.value.key == "analysis"
    spec = parse_spec(LINEAR + '[design]\nmethod = "lqr"\nQ = [[1.0, 0.0], [0.0, 1.0]]\nR = [[1.0]]\n'
                      '[analysis]\nt_final = 1.0\n')
    with pytest.raises(SpecError, match="defined for the Furuta pendulum") as e:
        solve_spec(spec, execution=Execution(jobs=1))
    assert e.value.key == "analysis"
