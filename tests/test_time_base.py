"""synth.linear.TimeBase: the one time base (continuous, sampled with a period, or given in discrete time),
its validation naming the argument, and its round trip through a design, its artifact and the rebuild."""

from __future__ import annotations

import numpy as np
import pytest

import synth
from synth.artifact import build_artifact
from synth.errors import ArgumentError
from synth.linear import DISCRETE_STEP, LinearModel, TimeBase
from synth.methods import rebuild_artifact
from synth.parallel import Execution
from synth.pipeline import solve_spec
from synth.sampling import discretize
from synth.spec import parse_spec

A2, B2 = [[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]]


def test_the_three_time_bases_say_what_they_are():
    c, s, g = TimeBase.continuous(), TimeBase.sampled(0.2), TimeBase.given()
    assert (c.discrete, c.is_sampled, c.is_given, c.period, c.step, c.unit) == (False, False, False, None, None, "s")
    assert (s.discrete, s.is_sampled, s.is_given, s.period, s.step, s.unit) == (True, True, False, 0.2, 0.2, "s")
    # a plant given in discrete time has a step (one time unit) but no sampling period
    assert (g.discrete, g.is_sampled, g.is_given, g.period, g.step, g.unit) == (True, False, True, None, 1.0, "steps")
    assert g.step == DISCRETE_STEP and TimeBase.given(0.1).step == 0.1
    assert s.steps(1.0) == 5 and g.steps(40.0) == 40 and g.steps(0.2) == 1
    assert s.span(1.0) == "1 s" and g.span(40.0) == "40 steps" and c.span(2.5) == "2.5 s"
    assert str(c) == "continuous time" and str(s) == "sampled every 0.2 s" and str(g) == "given in discrete time"
    assert TimeBase.sampled(0.2) == s and s != TimeBase.sampled(0.1) and g != TimeBase.given(0.5)
    assert TimeBase() == c and isinstance(TimeBase.sampled(1).step, float)
    with pytest.raises(AttributeError):
        s.step = 0.3


@pytest.mark.parametrize("make, argument, fragment", [
    (lambda: TimeBase.sampled(0.0), "period", "sampling period > 0"),
    (lambda: TimeBase.sampled(-1.0), "period", "sampling period > 0"),
    (lambda: TimeBase.sampled(float("nan")), "period", "sampling period > 0"),
    (lambda: TimeBase.sampled(True), "period", "sampling period > 0"),
    (lambda: TimeBase.sampled("0.1"), "period", "sampling period > 0"),
    (lambda: TimeBase.sampled(None), "period", "sampling period > 0"),
    (lambda: TimeBase.given(0.0), "step", "a step > 0"),
    (lambda: TimeBase("continuous", 0.1), "step", "no step in continuous time"),
    (lambda: TimeBase("hybrid"), "form", "continuous, sampled, given"),
])
def test_a_bad_time_base_is_refused_naming_its_argument(make, argument, fragment):
    with pytest.raises(ArgumentError) as e:
        make()
    assert e.value.argument == argument and fragment in str(e.value)


def test_the_time_base_of_a_plant_and_its_design_model():
    m = LinearModel(A2, B2)
    assert TimeBase.of(m) == TimeBase.continuous() == TimeBase.of(m, m)
    assert TimeBase.of(m, discretize(m, 0.25)) == TimeBase.sampled(0.25)
    assert TimeBase.of(LinearModel(A2, B2, DISCRETE_STEP)) == TimeBase.given()
    # a model given in discrete time in Python keeps its own step; it was not sampled
    given = LinearModel(A2, B2, 0.1)
    assert TimeBase.of(given, given) == TimeBase.given(0.1) and TimeBase.of(given).period is None


SPEC = """[plant]
model = "linear"
A = [[0.0, 1.0], [0.0, 0.0]]
B = [[0.0], [1.0]]
{discrete}
{sampling}
[design]
method = "lqr"
Q = [[1.0, 0.0], [0.0, 0.1]]
R = [[0.5]]
x0 = [1.0, 0.0]
"""


@pytest.mark.parametrize("discrete, sampling, time", [
    ("", "", TimeBase.continuous()),
    ("", "[sampling]\nperiod = 0.2", TimeBase.sampled(0.2)),
    ("discrete = true", "", TimeBase.given()),
])
def test_the_time_base_round_trips_through_the_artifact(discrete, sampling, time):
    """The spec's context, the design, the artifact's sampling_period / model.discrete and the rebuild
    say the same time base; verify passes on it."""
    spec = parse_spec(SPEC.format(discrete=discrete, sampling=sampling))
    solved = solve_spec(spec, execution=Execution(jobs=1))
    assert solved.design.time == time
    art = build_artifact(solved)
    assert art["sampling_period"] == time.period and art["model"].get("discrete", False) is time.is_given
    assert ("discretization" in art) is time.discrete
    rb = rebuild_artifact(art)
    assert rb.time == time
    assert rb.design_model.period == time.step and rb.model.is_discrete is time.is_given
    rows = synth.verify_artifact(art, execution=Execution(jobs=1))
    assert rows and all(c.passed for c in rows), [c for c in rows if not c.passed]
    np.testing.assert_array_equal(rb.x0, [1.0, 0.0])
