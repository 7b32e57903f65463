"""Several plants on one channel, the switching rule as coordinator (seed 002 section 4), end to end:
the library (synth.synthesis.network_h2), the spec layer, the artifact, synth verify / plot.

The fast tier runs the library on small plants and the IP02 pair spec on a coarse grid (the shipped
spec, step 0.1, and the trio run in the slow tier, as test_shipped_specs does with every spec)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from conftest import IP02_A, IP02_B, PLANTS_DIR

from synth import tolerances
from synth.certificates.network import Lift, NetworkCertificate, cycle_rate
from synth.cli import main
from synth.controllers.network import NetworkCoordinator
from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.network import Member, network_model
from synth.problems.lmi_check import check_lm_h2_lmi
from synth.synthesis import schedules as sc
from synth.synthesis.network_h2 import margin_rate, network_h2, periodic_length
from synth.synthesis.search import SearchOptions

#: The guarantee may exceed the round robin by the margin (about 1e-6 relative; the check allows 1e-4).
MARGIN_SLACK = 1e-4


def scalar(a: float, b: float, x0: float, name: str, r: float = 0.1) -> Member:
    """``x' = a x + b u`` with ``z = [x; r u]``."""
    return Member(LinearModel([[a]], [[b]]), [[1.0], [0.0]], [[0.0], [r]], [x0], name=name)


@pytest.fixture(scope="module")
def scalar_pair():
    net = network_model([scalar(1.0, 1.0, 1.0, "a"), scalar(2.0, 1.5, -0.5, "b")], 0.2)
    return net, network_h2(net, step=0.25)


def test_pair_guarantee_is_certified_and_at_most_the_round_robin(scalar_pair):
    net, d = scalar_pair
    refs = d.references
    assert d.status == "optimal" and d.check.passed
    assert d.guaranteed <= refs.round_robin.cost * (1 + MARGIN_SLACK)
    # the design's own certificate, re-checked from scratch with its margin
    chk = check_lm_h2_lmi(np.stack(net.A), np.stack(net.B), list(net.factors), d.controller.gains,
                          d.controller.lyapunov, d.metzler, discrete=True, margin=d.margin)
    assert chk.passed and all(chk.lyapunov_positive)
    # the lift is along the overwritten input only: no cost at xi0 (nothing held at the start)
    assert d.lift.method == "projector" and d.lift.bound_increase == pytest.approx(0.0, abs=1e-15)
    assert d.guaranteed == pytest.approx(d.unlifted_guaranteed, rel=1e-12)
    # no mode stabilizes alone: the others' held inputs stay put
    assert all(r >= 1.0 for r in d.mode_radius) and all(c is None for c in d.per_mode)
    # the simulated coordinator stays under its guarantee; the dedicated channels under everything
    assert d.simulated.cost <= d.guaranteed * (1 + 1e-9)
    ded = refs.dedicated.total
    for c in (d.guaranteed, refs.round_robin.cost, refs.best_periodic.cost, refs.relaxed_dp.bound,
              refs.relaxed_dp_simulated.cost, d.simulated.cost):
        assert ded <= c * (1 + 1e-12)
    # the margin's rate is the round robin's, per step
    L = len(refs.round_robin.schedule)
    assert d.margin_rate == pytest.approx(1 - refs.round_robin.solution.monodromy_radius ** (2 / L))


def test_the_grid_best_is_the_round_robin_of_the_cyclic_permutation(scalar_pair):
    """At the cyclic permutation the coupled Riccati equations are the periodic ones (module docstring)."""
    _, d = scalar_pair
    assert d.grid.best_pq == (0.0, 0.0)
    assert d.unlifted_guaranteed == pytest.approx(d.references.round_robin.cost, rel=20 * d.margin / d.margin_rate)


def test_three_members_are_searched_by_default():
    net = network_model([scalar(1.0, 1.0, 1.0, "a"), scalar(0.5, 1.0, 0.5, "b"), scalar(2.0, 1.0, -1.0, "c")], 0.2)
    d = network_h2(net, periodic_budget=40)
    assert d.search is not None and d.grid is None and d.status == "optimal"
    assert all(e.status != "unresolved" for e in d.search.evaluations)
    assert d.guaranteed <= d.references.round_robin.cost * (1 + MARGIN_SLACK)
    assert d.references.best_periodic.cost <= d.references.round_robin.cost * (1 + 1e-12)
    # the best order's cyclic permutation is a candidate of every design: within 1e-6 of the round robin
    assert d.order_guaranteed <= d.references.round_robin.cost * (1 + 1e-6)
    assert d.guaranteed <= d.order_guaranteed * (1 + 1e-12) and d.chosen in ("search", "round robin order")
    assert d.references.max_length == 12  # 4 M: the count budget stops the enumeration before
    bp = d.references.best_periodic
    assert bp.stopped_by == "count budget" and len(bp.evaluated) - bp.seeded == d.references.budget


def test_a_search_that_settles_on_a_worse_order_gives_way_to_the_best_order():
    """A one-evaluation search lands where its first cover point is; the design still ends at the best
    cyclic order's permutation (the issue: 4 carts at T = 0.05 s, 0.664438 above the round robin 0.663172)."""
    net = network_model([scalar(1.0, 1.0, 1.0, "a"), scalar(2.0, 1.0, -1.0, "b"), scalar(0.5, 1.0, 0.5, "c"),
                         scalar(1.5, 0.5, 0.8, "d")], 0.2)
    d = network_h2(net, search=SearchOptions(budget=1), periodic_budget=20)
    rr = d.references.round_robin
    assert rr.method == "exhaustive" and len(rr.evaluated) == 6
    assert d.status == "optimal" and d.chosen == "round robin order"
    assert d.guaranteed == pytest.approx(d.order_guaranteed, rel=1e-12)
    assert rr.cost <= d.guaranteed <= rr.cost * (1 + 1e-6)
    from synth.synthesis.network_h2 import cyclic_metzler
    np.testing.assert_array_equal(d.metzler, cyclic_metzler(rr.schedule, 4))


SCALAR_TRIO = "".join(f"""
[[plant.members]]
name = "{name}"
model = "linear"
A = [[{a}]]
B = [[1.0]]
E = [[1.0], [0.0]]
F = [[0.0], [0.1]]
x0 = [{x0}]
""" for name, a, x0 in (("a", 1.0, 1.0), ("b", 0.5, 0.5), ("c", 2.0, -1.0)))


@pytest.mark.slow
def test_a_search_reports_the_evaluations_it_left_undecided(tmp_path, capsys):
    """Every evaluation of the three-scalar search is decided on any BLAS kernel (the permutation
    Metzler matrices made the certificate's plain power iteration cycle); one the design could not
    decide is named in the summary, counted in the artifact and in verify's row."""
    spec = tmp_path / "trio.toml"
    spec.write_text('name = "trio"\n[plant]\nmodel = "network"\n' + SCALAR_TRIO
                    + '[sampling]\nperiod = 0.2\n[design]\nmethod = "lm-h2"\n'
                    + "[simulation]\nrandom_initial_states = 2\n")
    out = tmp_path / "trio.json"
    assert main(["solve", str(spec), "--out", str(out), "--jobs", "1"]) == 0
    summary = capsys.readouterr().out
    art = json.loads(out.read_text())
    assert art["extra"]["unresolved_points"] == 0
    evs = art["search"]["evaluations"]
    n = len(evs)
    # the cover's infeasible points are refuted before any iteration by the per-member necessary condition
    # (a member left unserved too long: synth.problems.riccati_blocks), so only decided points are evaluated
    assert art["search"]["pruned"] and n >= 2
    assert f"search: {n} Metzler matrices evaluated" in summary and "unresolved" not in summary
    assert all(e["status"] != "unresolved" for e in evs)
    # An artifact holding an undecided evaluation says so (as the design's summary would).
    worst = max((e for e in evs if e["status"] == "feasible"), key=lambda e: e["cost"])
    worst.update(status="unresolved", cost=None, cost_by_mode=[None] * len(worst["cost_by_mode"]))
    out.write_text(json.dumps(art))
    assert main(["verify", str(out)]) == 0
    row = next(li for li in capsys.readouterr().out.splitlines() if "re-derived by coupled Riccati" in li)
    assert "1 stored as unresolved" in row
    from synth.methods.common import search_lines
    assert any(f"1 of {n} evaluations unresolved" in li for li in search_lines(art))


def test_periodic_length_is_four_members_capped():
    assert [periodic_length(m) for m in (2, 3, 4, 5, 20)] == [8, 12, 16, 20, 64]
    assert periodic_length(4, 3) == 3
    for bad in (0, 65, 30.0, True):
        with pytest.raises(ArgumentError) as e:
            periodic_length(2, bad)
        assert e.value.argument == "max_length"


def test_library_errors_name_the_argument(scalar_pair):
    net, _ = scalar_pair
    for kw, arg in (({}, "step"), ({"step": 0.5, "search": SearchOptions()}, "search"),
                    ({"step": 0.5, "evaluator": "newton"}, "evaluator")):
        with pytest.raises(ArgumentError) as e:
            network_h2(net, **kw)
        assert e.value.argument == arg
    with pytest.raises(ArgumentError) as e:
        network_h2("pair", step=0.5)
    assert e.value.argument == "network"


def test_members_round_trip_through_the_artifact_as_one_type(scalar_pair):
    """synth.network.Member from Python, written (plant.members, network.members) and rebuilt: the same
    type with the same E, F, absolute x0 and operating point; a moved operating point moves the absolute
    state, not xi0; a bad size is refused naming its artifact key."""
    import copy

    import synth
    from synth.checks.network import rebuild_network
    from synth.errors import ArtifactError

    net, d = scalar_pair
    art = synth.to_artifact(d)
    rb = rebuild_network(art)
    assert all(isinstance(mb, Member) and mb.plant is None for mb in rb.members)
    assert [mb.name for mb in rb.members] == ["a", "b"]
    for mine, back in zip(net.members, rb.members):
        for field in ("E", "F", "x0", "x_eq", "u_eq"):
            np.testing.assert_array_equal(getattr(back, field), getattr(mine, field))
    np.testing.assert_array_equal(rb.xi0, net.x0)
    moved = copy.deepcopy(art)
    moved["plant"]["members"][0]["operating_point"] = {"x": [0.5], "u": [-0.25]}
    moved["network"]["members"][0]["x0"] = [1.5]
    rb2 = rebuild_network(moved)
    np.testing.assert_array_equal(rb2.members[0].deviation, [1.0])
    np.testing.assert_array_equal(rb2.xi0, net.x0)
    np.testing.assert_array_equal(rb2.x0, [1.5, -0.5])
    np.testing.assert_array_equal(rb2.u_eq, [-0.25, 0.0])
    for where, key, value, named in (
            (("network", "members", 1), "E", [[1.0, 2.0], [0.0, 0.0]], "network.members[1].E"),
            (("network", "members", 0), "x0", [1.0, 2.0], "network.members[0].x0"),
            (("plant", "members", 0, "operating_point"), "x", [0.0, 1.0], "plant.members[0].operating_point.x"),
            (("plant", "members", 0), "operating_point", [0.0], "plant.members[0].operating_point")):
        bad = copy.deepcopy(art)
        entry = bad
        for k in where:
            entry = entry[k]
        entry[key] = value
        with pytest.raises(ArtifactError, match="expected") as e:
            rebuild_network(bad)
        assert e.value.key == named


def _rows(net, cert, d) -> list:
    """The certificate's rows as verify makes them: on the network's modes, the margin of the round robin's rate."""
    return cert.recheck(net.A, net.B, list(net.factors), margin_rate=margin_rate(d.references.round_robin))


def test_the_network_certificate_round_trips_and_rechecks(scalar_pair):
    """The design holds its certificate (synth.certificates.network): the artifact's certificates entry is
    its JSON (the cross-check record in the spec's terms), verify reads the same certificate back, and a
    fresh design passes its own rows."""
    import synth
    from synth.checks.network import certificate_of, rebuild_network

    net, d = scalar_pair
    cert = d.certificate
    assert isinstance(cert, NetworkCertificate) and cert.modes == 2
    assert cert.lift == Lift("projector", d.lift.eps, d.lift.margin_before, 0.0, d.unlifted_guaranteed)
    np.testing.assert_array_equal(cert.metzler, d.metzler)
    for P, Q in zip(cert.lyapunov, d.controller.lyapunov):
        np.testing.assert_array_equal(P, Q)
    art = json.loads(json.dumps(synth.to_artifact(d)))
    entry = art["certificates"]
    assert list(entry) == ["lmi_min_eig", "lmi_margin", "lyapunov_min_eig", "passed", "objective_mode",
                           "objective_value", "margin", "margin_rate", "evaluator", "cross_check", "lift"]
    assert {k: v for k, v in entry.items() if k != "cross_check"} == \
        {k: v for k, v in json.loads(json.dumps(cert.to_json())).items() if k != "cross_check"}
    assert entry["cross_check"]["status"] == "not run" and entry["lift"]["method"] == "projector"
    back = certificate_of(rebuild_network(art))
    assert back.to_json() == entry
    assert NetworkCertificate(dataclasses.replace(back.switching, cross_check=None), back.lift) == cert
    # verify's margin is the design's, re-derived from the round robin
    assert tolerances.LM_MARGIN * margin_rate(d.references.round_robin) == pytest.approx(d.margin, rel=1e-12)
    rows = _rows(net, back, d)
    assert [c.name.split(",")[0] for c in rows] == ["P_1 > 0", "P_2 > 0", "Lyapunov-Metzler inequality",
                                                    "Lyapunov-Metzler inequality", "Metzler matrix class"]
    assert all(c.passed for c in rows), [c for c in rows if not c.passed]
    assert all("lifted along the overwritten input (projector, eps" in c.detail for c in rows[:2])
    # the figures the design stored are those the check finds again
    np.testing.assert_allclose([c.value for c in rows[2:4]], cert.switching.lmi_margin, rtol=1e-9)


def test_a_tampered_network_certificate_fails_the_row_it_touches(scalar_pair):
    net, d = scalar_pair
    cert = d.certificate
    sw = cert.switching

    def failed(switching):
        return [c.name for c in _rows(net, NetworkCertificate(switching, cert.lift), d) if not c.passed]

    assert failed(sw) == []
    # the lifted P_2 made indefinite along the overwritten held input of member 2 (the lift undone and more)
    V = net.overwritten(1)
    bad = sw.lyapunov[1] - 2.0 * cert.lift.eps * (V @ V.T) - 1e-3 * np.linalg.norm(sw.lyapunov[1], 2) * (V @ V.T)
    assert np.linalg.eigvalsh(bad).min() < 0
    assert "P_2 > 0" in failed(dataclasses.replace(sw, lyapunov=(sw.lyapunov[0], bad)))
    assert "P_1 > 0" not in failed(dataclasses.replace(sw, lyapunov=(sw.lyapunov[0], bad)))
    # a gain off by 5 %: mode 1's inequality loses its margin
    assert failed(dataclasses.replace(sw, gains=(1.05 * sw.gains[0], sw.gains[1]))) == [
        "Lyapunov-Metzler inequality, mode 1"]
    # Pi not column-stochastic
    Pi = sw.metzler.copy()
    Pi[0, 0] += 0.1
    assert "Metzler matrix class" in failed(dataclasses.replace(sw, metzler=Pi))


def test_the_network_certificate_refuses_bad_content_naming_the_field(scalar_pair):
    from synth.checks.network import certificate_of, rebuild_network

    _, d = scalar_pair
    cert = d.certificate
    entry = json.loads(json.dumps(cert.to_json()))
    kw = {"gains": cert.gains, "lyapunov": cert.lyapunov, "metzler": cert.metzler}
    assert NetworkCertificate.from_json(entry, **kw) == cert
    assert NetworkCertificate.from_json({**entry, "lift": None}, **kw).lift is None
    lift = entry["lift"]
    for field, value, named in (("lmi_margin", [1.0, "x"], "lmi_margin"), ("passed", "yes", "passed"),
                                ("objective_mode", 5, "objective_mode"), ("S", [[[1.0]]], "S"),
                                ("lift", "projector", "lift"), ("lift", {**lift, "method": "auto"}, "lift.method"),
                                ("lift", {**lift, "eps": "small"}, "lift.eps"),
                                ("lift", {k: v for k, v in lift.items() if k != "margin_before"}, "lift.margin_before"),
                                ("lift", {**lift, "bound_increase": [0.0]}, "lift.bound_increase")):
        with pytest.raises(ArgumentError) as exc:
            NetworkCertificate.from_json({**entry, field: value}, **kw)
        assert exc.value.argument == named, field
    with pytest.raises(ArgumentError) as exc:
        NetworkCertificate.from_json(entry, **{**kw, "metzler": np.eye(3)})
    assert exc.value.argument == "metzler"
    with pytest.raises(ArgumentError) as exc:
        NetworkCertificate(dataclasses.replace(cert.switching, discrete=False), cert.lift)
    assert exc.value.argument == "switching"
    # a non-finite optional figure is a hole, a non-finite eps is refused
    assert Lift("lyapunov", 3e-10, 1e-7, float("inf")).bound_increase is None
    with pytest.raises(ArgumentError) as exc:
        Lift("lyapunov", float("nan"), 1e-7)
    assert exc.value.argument == "eps"
    # through the artifact: the key is the artifact's
    import synth

    art = json.loads(json.dumps(synth.to_artifact(d)))
    art["certificates"]["lift"]["eps"] = "small"
    with pytest.raises(ArgumentError) as exc:
        certificate_of(rebuild_network(art))
    assert exc.value.argument == "certificates.lift.eps"


def test_the_cycle_rate_is_the_round_robin_s_margin_rate():
    assert cycle_rate(None, 2) == 1.0
    assert cycle_rate(0.5, 1) == pytest.approx(0.75)      # 1 - rho^(2 / L), per step of the cycle
    assert cycle_rate(0.5, 2) == pytest.approx(0.5)
    assert cycle_rate(0.25, 4) == pytest.approx(0.5)
    assert cycle_rate(1.0 - 1e-15, 2) == tolerances.LM_RATE_FLOOR
    assert cycle_rate(0.0, 3) == 1.0


def test_coordinator_serves_one_member_and_the_others_hold(scalar_pair):
    net, d = scalar_pair
    c = d.controller
    c.reset(np.zeros(2))
    u1 = c.step(np.array([1.0, -0.5]))
    i = c.served[0]
    xi = np.array([1.0, -0.5, 0.0, 0.0])
    assert i == int(np.argmin([xi @ P @ xi for P in c.lyapunov]))
    np.testing.assert_allclose(u1[i], -(c.gains[i] @ xi))
    assert u1[1 - i] == 0.0  # nothing received yet: v(-1) = 0
    u2 = c.step(np.array([0.3, 0.2]))
    j = c.served[1]
    if j != i:
        assert u2[i] == u1[i]  # held
    sat = NetworkCoordinator(c.gains, c.lyapunov, net.states, net.inputs, saturation=0.01)
    sat.reset(np.zeros(2))
    assert np.abs(sat.step(np.array([1.0, -0.5]))).max() <= 0.01 and sat.saturated


# --- the spec, the artifact, synth verify ---------------------------------------------------------

def _pair_spec(tmp_path, step: float = 0.5, extra: str = "") -> str:
    text = (PLANTS_DIR / "ip02-pair-network.toml").read_text().replace("step = 0.1", f"step = {step}")
    path = tmp_path / "pair.toml"
    path.write_text(text + "\n[simulation]\nrandom_initial_states = 4\n" + extra)
    return str(path)


@pytest.fixture(scope="module")
def pair_artifact(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pair")
    out = tmp / "pair.json"
    assert main(["solve", _pair_spec(tmp), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    return out, json.loads(out.read_text())


def test_pair_spec_solves_verifies_and_keeps_its_promises(pair_artifact, capsys):
    out, art = pair_artifact
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    table = capsys.readouterr().out
    for row in ("augmented model re-derived from the members", "round robin re-derived",
                "nonlinear cartpole members under the coordinator: come to rest", "guarantee <= round robin"):
        assert row in table
    c = art["costs"]
    assert art["status"] == "optimal" and art["method"] == "lm-h2"
    assert c["guaranteed"] <= c["round_robin"] * (1 + MARGIN_SLACK)
    assert c["round_robin"] == pytest.approx(0.2553016, rel=1e-6)
    assert c["dedicated"] == pytest.approx(0.2014142, rel=1e-6)
    others = [c["guaranteed"], c["round_robin"], c["best_periodic"]["cost"], c["relaxed_dp"]["bound"],
              c["relaxed_dp"]["simulated"], art["network"]["simulated"]["cost"]]
    assert all(c["dedicated"] <= v for v in others)
    assert c["per_mode"] == [None, None]
    assert [m["stable_alone"] for m in art["network"]["modes"]] == ["no", "no"]
    assert art["network"]["members"][1]["states"] == [4, 8] and art["network"]["members"][1]["inputs"] == [9, 10]
    assert len(art["discretization"]["modes"]) == 2 and np.shape(art["controller"]["gains"]) == (2, 1, 10)
    assert [m["model"] for m in art["plant"]["members"]] == ["cartpole", "cartpole"]
    assert art["plant"]["members"][0]["linearization"] == "printed"
    assert np.shape(art["discretization"]["Ad"]) == (8, 8)  # the members side by side (own channels)


def test_a_network_artifact_written_before_its_tag_is_read_as_one(pair_artifact):
    """The network's lm-h2 is its own registered method: its artifact says so (``method_tag``), and one
    written before the tag is known by its ``network`` entry (the one migration, methods.artifact_tag)."""
    from synth.checks.network import NetworkRebuilt
    from synth.methods import for_artifact, rebuild_artifact

    _, art = pair_artifact
    assert art["method"] == "lm-h2" and art["method_tag"] == "lm-h2/network"
    old = {k: v for k, v in art.items() if k != "method_tag"}
    assert for_artifact(old) is for_artifact(art) and for_artifact(art).tag == "lm-h2/network"
    assert isinstance(rebuild_artifact(old), NetworkRebuilt)


def test_summary_prints_each_member_s_gain_block_and_comparable_costs(pair_artifact):
    """Issue 15 item 5: per-member gain blocks (own states, own held input), rounding zeros as 0,
    the guarantee and the references to 8 digits, a tie within the margin said to be one."""
    from synth.methods.network import summary_lines

    _, art = pair_artifact
    lines = summary_lines(art)
    gains = [li for li in lines if li.startswith("K_")]
    assert len(gains) == 2 and all("own states [" in li and "own held input [" in li for li in gains)
    assert all(li.endswith("other members' columns 0") for li in gains)
    assert all("e-1" not in li for li in gains)  # no 1e-17 of rounding printed
    c = art["costs"]
    line = next(li for li in lines if li.startswith("guaranteed cost = "))
    assert f"{c['guaranteed']:.8g}" in line and f"round robin {c['round_robin']:.8g}" in line
    if c["guaranteed"] > c["round_robin"]:
        assert any("up to the design margin" in li for li in lines)
    tampered = json.loads(json.dumps(art))
    tampered["costs"]["guaranteed"] = c["round_robin"] * 1.01
    assert any("above the round robin by 1 %" in li for li in summary_lines(tampered))


def test_the_pair_artifact_reports_its_searches_and_its_rollout(pair_artifact):
    _, art = pair_artifact
    c = art["costs"]
    bp, ro = c["best_periodic"], c["rollout"]
    # every period up to 4 M = 8 enumerated (109 schedules solved, within the budget of 300), then the
    # relaxed-DP sequence's prefixes: its first 47 slots repeated beat every enumerated schedule
    assert bp["stopped_by"] == "max_length" and bp["complete_length"] == bp["max_length"] == 8
    assert bp["solved"] <= bp["budget"] == art["design"]["periodic_budget"] and bp["seeded"] > 0
    assert bp["period"] == len(bp["schedule"]) > 8
    assert bp["cost"] == pytest.approx(0.2552479, rel=1e-6)
    assert bp["cost"] < 0.2552480  # the period-13 schedule (1,2,1,2,2,1,2,1,2,1,1,1,2) of the issue
    assert bp["cost"] < c["relaxed_dp"]["bound"] < c["round_robin"]
    # the rollout on it: certified at most the best periodic schedule, below it in simulation and from
    # every one of the 200 random starts (the base's cost from each)
    assert ro["base_schedule"] == bp["schedule"] and ro["bound"] <= bp["cost"] * (1 + 1e-12)
    assert ro["simulated"] <= ro["bound"] * (1 + 1e-9)
    rs = ro["random_starts"]
    assert rs["count"] == 200 and rs["worst_vs_base"] <= 1 + 1e-9 and rs["worst_vs_bound"] <= 1 + 1e-9
    assert rs["median_vs_base"] < 1 and rs["max_tail"] <= 1e-12
    net = art["network"]["round_robin"]
    assert net["search"] == "exhaustive" and net["orders_tried"] == 1 and net["stopped_by"] == "complete"
    assert c["relaxed_dp"]["stopped_by"] == "converged" and c["relaxed_dp"]["max_set"] == sc.MAX_QUADRATICS
    assert art["extra"]["chosen"] in ("grid", "round robin order")
    assert art["extra"]["order_guaranteed"] == pytest.approx(c["guaranteed"], rel=1e-9)


def test_stored_references_are_the_library_s(pair_artifact):
    """The artifact's references, recomputed here from the members' models through the library."""
    _, art = pair_artifact
    # the members are the IP02 of eq. (47) as printed (linearization = "printed")
    members = [Member(LinearModel(IP02_A, IP02_B), m["E"], m["F"], m["x0"]) for m in art["network"]["members"]]
    net = network_model(members, art["sampling_period"])
    rr = sc.best_round_robin(net.A, net.B, net.costs, net.x0)
    ded = sc.dedicated_channels(net.sampled, net.member_costs, [m.x0 for m in net.members])
    c = art["costs"]
    stored = c["best_periodic"]
    # the enumeration (every period up to its complete length), then the relaxed-DP sequence's prefixes
    enum = sc.best_periodic(net.A, net.B, net.costs, net.x0, max_length=stored["max_length"], budget=stored["budget"],
                            required=sc.required_members(net.sampled, net.member_costs))
    assert enum.complete_length == stored["complete_length"] and enum.stopped_by == stored["stopped_by"]
    dp = sc.relaxed_dp(net.A, net.B, net.costs, net.x0, guides=(enum.schedule,))
    run = sc.simulate_coordinator(net.A, net.B, net.costs, dp.certificate.lyapunov, dp.certificate.modes,
                                  dp.certificate.gains, net.x0, steps=c["relaxed_dp"]["steps"])
    seeds = [run.modes[:p] for p in range(2, 49)]
    bp = sc.best_periodic(net.A, net.B, net.costs, net.x0, max_length=stored["max_length"], budget=stored["budget"],
                          required=sc.required_members(net.sampled, net.member_costs), seeds=seeds)
    assert bp.cost <= enum.cost
    assert c["round_robin"] == pytest.approx(rr.cost, rel=1e-9)
    assert c["dedicated"] == pytest.approx(ded.total, rel=1e-9)
    assert c["best_periodic"]["cost"] == pytest.approx(bp.cost, rel=1e-9)
    assert c["best_periodic"]["schedule"] == list(bp.schedule)
    for i, md in enumerate(art["discretization"]["modes"]):
        np.testing.assert_allclose(md["A"], net.A[i], atol=1e-12)
        L = np.hstack([md["E"], md["F"]])
        np.testing.assert_allclose(L.T @ L, net.costs[i].W, atol=1e-12)


def _tampered(tmp_path, art, edit) -> str:
    art = json.loads(json.dumps(art))
    art["simulation"].update(random_initial_states=0, nonlinear=False)  # the tampered rows come first
    edit(art)
    path = tmp_path / "t.json"
    path.write_text(json.dumps(art))
    return str(path)


#: Every row a tampered value must fail; the fast tier keeps four (each case is a verify of the pair).
@pytest.mark.parametrize("what, edit, row", [
    ("gain", lambda a: a["controller"]["gains"][0][0].__setitem__(1, a["controller"]["gains"][0][0][1] * 1.05),
     "Lyapunov-Metzler inequality, mode 1"),
    ("round robin", lambda a: a["costs"].__setitem__("round_robin", a["costs"]["round_robin"] * 1.01),
     "round robin re-derived"),
    ("guarantee", lambda a: a["costs"].__setitem__("guaranteed", a["costs"]["guaranteed"] * 0.99),
     "guaranteed cost = min_i xi0' P_i xi0"),
    pytest.param("relaxed DP",
                 lambda a: a["costs"]["relaxed_dp"].__setitem__("bound", a["costs"]["relaxed_dp"]["bound"] * 0.9),
                 "relaxed-DP coordinator: certified bound re-derived", marks=pytest.mark.slow),
    pytest.param("mode", lambda a: a["discretization"]["modes"][1]["A"][0].__setitem__(0, 1.5),
                 "augmented model re-derived", marks=pytest.mark.slow),
    ("rollout", lambda a: a["costs"]["rollout"].__setitem__("bound", a["costs"]["rollout"]["bound"] * 0.999),
     "rollout coordinator: bound re-derived"),
    pytest.param("rollout base", lambda a: a["costs"]["rollout"].__setitem__("base_schedule", [0, 1, 1]),
     "rollout coordinator: bound re-derived", marks=pytest.mark.slow),
    pytest.param("rollout starts", lambda a: a["costs"]["rollout"]["random_starts"].__setitem__("worst_vs_base", 0.5),
     "rollout from 200 random starts", marks=pytest.mark.slow),
    pytest.param("periodic search", lambda a: a["costs"]["best_periodic"].__setitem__("complete_length", 30),
     "best periodic schedule re-derived", marks=pytest.mark.slow),
    pytest.param("periodic length", lambda a: a["design"].__setitem__("periodic_max_length", 30 ** 3),
     "design.periodic_max_length within the library's limit", marks=pytest.mark.slow),
    pytest.param("periodic budget", lambda a: a["design"].__setitem__("periodic_budget", 10 ** 9),
     "design.periodic_budget within verify's limit", marks=pytest.mark.slow),
])
def test_tampered_artifact_fails_its_row_without_a_traceback(pair_artifact, tmp_path, capsys, what, edit, row):
    _, art = pair_artifact
    assert main(["verify", _tampered(tmp_path, art, edit)]) == 1
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and captured.err == ""
    line = next(li for li in captured.out.splitlines() if li.startswith(row))
    assert "FAIL" in line, (what, line)


def test_a_period_no_member_resolves_is_refused_at_once(tmp_path, capsys):
    """Issue 16 section 7: a network sampled every 1e-9 s ran its references and its grid (187 s on the
    reporter's machine) and answered "infeasible"; as for one plant, the period is refused in one line
    before any work, naming the key and the shortest period the fastest member's loop resolves."""
    spec, out = tmp_path / "p.toml", tmp_path / "p.json"
    spec.write_text((PLANTS_DIR / "ip02-pair-network.toml").read_text().replace("period = 0.1", "period = 1e-9"))
    assert main(["solve", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sampling.period: the sampling period 1e-09 s is too short" in err[0]
    assert "use a period of at least" in err[0] and not out.exists()


def test_every_stored_reference_field_is_compared(pair_artifact, tmp_path, capsys):
    """Issue 16 section 5: fields that verify passed without comparing (each edit fails the row that
    re-derives its entry; one verify for all of them, each in a different row)."""
    _, art = pair_artifact

    def edit(a):
        c, n = a["costs"], a["network"]
        c["relaxed_dp"]["value"] *= 1.1
        c["best_periodic"]["max_length"] += 1
        c["per_mode"] = [1.0] * len(c["per_mode"])
        n["dedicated"]["per_member"][0] *= 1.5
        n["round_robin"]["monodromy_radius"] *= 1.1
        n["simulated"]["share"] = n["simulated"]["share"][::-1] if n["simulated"]["share"][0] != \
            n["simulated"]["share"][-1] else [0.9, 0.1]
        n["members"][0]["states"] = [0, 5]

    assert main(["verify", _tampered(tmp_path, art, edit)]) == 1
    out = capsys.readouterr().out.splitlines()
    for row, field in [("relaxed-DP coordinator: certified bound re-derived", "costs.relaxed_dp.value"),
                       ("best periodic schedule re-derived", "costs.best_periodic.max_length"),
                       ("single-mode costs re-derived", "costs.per_mode"),
                       ("dedicated channels re-derived", "network.dedicated.per_member"),
                       ("round robin re-derived", "network.round_robin.monodromy_radius"),
                       ("coordinator on the sampled model from xi0", "network.simulated.share"),
                       ("members' state and held-input slices", "network.members[0].states")]:
        line = next(li for li in out if li.startswith(row))
        assert "FAIL" in line and field in line, (row, line)


def test_plot_and_simulate_a_network_artifact(pair_artifact, tmp_path, capsys):
    """Also: a member's name is drawn as written ("$\\frac$" made matplotlib's mathtext parser raise,
    issue 16 section 4)."""
    _, art = pair_artifact
    art = json.loads(json.dumps(art))
    for where in (art["network"]["members"], art["plant"]["members"]):
        where[0]["name"] = "cart $\\frac$ 1"
    out = tmp_path / "p.json"
    out.write_text(json.dumps(art))
    png, csv = tmp_path / "t.png", tmp_path / "t.csv"
    assert main(["plot", str(out), "--trajectories", str(png)]) == 0
    assert png.stat().st_size > 10_000
    assert main(["simulate", str(out), "--linear", "--csv", str(csv)]) == 0
    text = capsys.readouterr().out
    # the share names the samples it counts (solve's summary and verify's rows count their own runs)
    assert "channel share over 95 samples of 0.1 s: cart $\\frac$ 1 50.5 %, cart 2 49.5 %" in text
    head = csv.read_text().splitlines()[0].split(",")
    assert head[0] == "t" and head[-1] == "served" and "cart 2: theta" in head


BAD_MEMBER = """
[[plant.members]]
name = "{name}"
model = "linear"
A = [[0.0, 1.0], [2.0, 0.0]]
B = {B}
E = [[1.0, 0.0], [0.0, 0.0]]
F = {F}
x0 = [0.1, 0.0]
"""
ONE = BAD_MEMBER.format(name="a", B="[[0.0], [1.0]]", F="[[0.0], [0.1]]")
TWO = BAD_MEMBER.format(name="b", B="[[0.0], [1.0]]", F="[[0.0], [0.1]]")
WIDE = BAD_MEMBER.format(name="b", B="[[0.0, 0.0], [1.0, 0.5]]", F="[[0.0, 0.0], [0.1, 0.1]]")
HEAD = "[plant]\nmodel = \"network\"\n"
TAIL = "[sampling]\nperiod = 0.1\n[design]\nmethod = \"lm-h2\"\n[design.grid]\nstep = 0.5\n"


@pytest.mark.parametrize("text, key, fragment", [
    (HEAD + ONE + WIDE + TAIL, "plant.members[1].model", "same number of inputs"),
    (HEAD + ONE + TWO.replace("x0 = [0.1, 0.0]\n", "") + TAIL, "plant.members[1].x0", "initial state x0"),
    (HEAD + ONE + TWO.replace("E = [[1.0, 0.0], [0.0, 0.0]]\n", "") + TAIL, "plant.members[1].E", "cost output"),
    (HEAD + ONE + TWO.replace("F = [[0.0], [0.1]]\n", "") + TAIL, "plant.members[1].F", "cost output"),
    (HEAD + ONE + TWO + TAIL.replace("[sampling]\nperiod = 0.1\n", ""), "sampling", "period is required"),
    (HEAD + ONE + TAIL, "plant.members", "at least 2 members"),
    (HEAD + ONE + TWO + TAIL.replace("[design.grid]", "x0 = [0.1, 0.0, 0.1, 0.0]\n[design.grid]"), "design.x0",
     "follows from the members"),
    (HEAD + ONE + TWO + TAIL.replace("[design.grid]", "[[design.outputs]]\nE = [[1.0]]\nF = [[1.0]]\n"
                                     "[design.grid]"), "design.outputs", "follow from the members"),
    (HEAD + ONE + TWO + TAIL.replace("step = 0.5", "step = 0.5\nmax = 1.0"), "design.grid.max", "spans [0, 1]"),
    (HEAD + ONE + TWO + TAIL.replace("[design.grid]\nstep = 0.5\n", ""), "design.grid", "two members"),
    (HEAD + ONE + TWO + TAIL + "[simulation]\nx0 = [0.1, 0.0, 0.1, 0.0]\n", "simulation.x0", "members'"),
    # weights whose F'F underflows: the member's input is not weighed (a LinAlgError in the references before)
    (HEAD + ONE + BAD_MEMBER.format(name="b", B="[[0.0], [1.0]]", F="[[0.0], [1e-300]]").replace(
        "E = [[1.0, 0.0], [0.0, 0.0]]", "E = [[1e-300, 0.0], [0.0, 0.0]]") + TAIL, "plant.members",
     "to weigh its input (R > 0)"),
])
def test_bad_network_specs_exit_2_on_one_line_writing_nothing(tmp_path, capsys, text, key, fragment):
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    out = tmp_path / "bad.json"
    assert main(["solve", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f": {key}: " in err[0], err
    assert fragment in err[0], err[0]
    assert not out.exists()


# --- the slow tier: the shipped specs themselves ---------------------------------------------------

@pytest.mark.slow
def test_shipped_pair_grid(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["solve", str(PLANTS_DIR / "ip02-pair-network.toml"), "--out", str(out), "-q"]) == 0
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    art = json.loads(out.read_text())
    c = art["costs"]
    assert art["grid"]["best"] == {"p": 0.0, "q": 0.0}
    # the best order's permutation, solved with a quarter of the margin (before: 0.2553019 with the whole one)
    assert c["guaranteed"] == pytest.approx(0.2553017, rel=1e-6)
    assert art["extra"]["chosen"] == "round robin order"
    assert c["relaxed_dp"]["bound"] == pytest.approx(0.255250, rel=1e-5)
    assert art["network"]["simulated"]["share"] == [0.5, 0.5]


@pytest.mark.slow
def test_shipped_trio_search(tmp_path, capsys):
    out = tmp_path / "t.json"
    assert main(["solve", str(PLANTS_DIR / "ip02-trio-network.toml"), "--out", str(out), "-q"]) == 0
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    art = json.loads(out.read_text())
    c = art["costs"]
    assert "search" in art and "grid" not in art
    assert c["guaranteed"] <= c["round_robin"] * (1 + MARGIN_SLACK)
    assert c["round_robin"] == pytest.approx(0.435883, rel=1e-5)
    # every schedule of period <= 6 (1, 3, 1, 3, 2, 2: 0.402370) and part of period 7 enumerated within the
    # budget, then the relaxed-DP sequence's first 45 slots repeated: 0.4012121, below the relaxed DP's bound
    assert c["best_periodic"]["cost"] == pytest.approx(0.4012121, rel=1e-6)
    assert c["best_periodic"]["period"] == 45 and c["best_periodic"]["complete_length"] == 6
    assert c["best_periodic"]["cost"] < 0.4012143  # the period-18 repetition of the issue
    assert c["rollout"]["bound"] <= c["best_periodic"]["cost"] * (1 + 1e-12)
    assert c["relaxed_dp"]["bound"] == pytest.approx(0.401218, rel=1e-5)
    assert c["dedicated"] == pytest.approx(0.228257, rel=1e-5)
    assert sum(art["network"]["simulated"]["served"]) == art["network"]["simulated"]["steps"]


@pytest.mark.slow
def test_shipped_mixed_network(tmp_path, capsys):
    out = tmp_path / "w.json"
    assert main(["solve", str(PLANTS_DIR / "ip02-wheel-network.toml"), "--out", str(out), "-q"]) == 0
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    table = capsys.readouterr().out
    assert "nonlinear cartpole, reaction_wheel members (saturation 12)" in table
    # the own-plant cost (1.8 against the guarantee 0.78 of the linear models) is a figure, not a pass
    row = next(li for li in table.splitlines() if "members: simulated cost against the guarantee" in li)
    assert " info " in row and " pass " not in row
    assert main(["plot", str(out), "--trajectories", str(tmp_path / "t.png")]) == 0
    said = capsys.readouterr().out
    assert "inputs saturated at 12" in said and "for the unsaturated linear members" in said
    art = json.loads(out.read_text())
    c = art["costs"]
    assert c["guaranteed"] <= c["round_robin"] * (1 + MARGIN_SLACK)
    assert c["relaxed_dp"]["bound"] < c["round_robin"]
    assert c["best_periodic"]["cost"] == pytest.approx(0.781736, rel=1e-5)
    assert c["rollout"]["bound"] <= c["best_periodic"]["cost"] * (1 + 1e-12)


@pytest.mark.slow
def test_the_network_comparison_page(bench_out):
    """docs/networks.md as `python -m benchmarks` writes it: the three coordinators on every shipped network."""
    md = (bench_out / "networks.md").read_text()
    doc = json.loads((bench_out / "networks.json").read_text())
    assert "--quick" in md and doc["quick"] is True
    rows = {r["network"]: r for r in doc["tables"]["coordinators"]["rows"]}
    assert set(rows) == {"ip02-pair-network", "ip02-wheel-network", "ip02-trio-network"}
    for r in rows.values():
        assert r["lm"] <= r["rr"] * (1 + MARGIN_SLACK)
        assert r["dedicated"] <= min(r["lm"], r["dp"], r["bp"], r["dp_sim"], r["lm_sim"])
    assert rows["ip02-trio-network"]["lm_vs_bp"] > 5  # the round robin, 8 % above (1, 3, 1, 3, 2, 2)
    # the rollout on the best periodic schedule found: certified at most it, simulated at most its bound
    assert all(r["ro"] <= r["bp"] * (1 + 1e-9) and r["ro_sim"] <= r["ro"] * (1 + 1e-9) for r in rows.values())
    assert all(r["dp_sim_vs_bp"] < 1e-3 for r in rows.values())
    times = doc["tables"]["time"]["rows"]
    assert all(r["exit"] == "0, 0" for r in times)


def _carts(M: int, T: float = 0.02):
    """``M`` IP02 carts (identified parameters, printed linearization) on one channel, as
    benchmarks/network_scaling.py builds them: angles 4, -2, 3, -3, 1, 2, -1, 5 degrees, carts 1 cm apart."""
    import math

    from synth.plants import build_plant

    lin = build_plant("cartpole", "identified").printed_model()
    angles = [4, -2, 3, -3, 1, 2, -1, 5]
    E = [[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]
    members = [Member(lin, E, [[0.0], [0.1]], [0.01 * k, math.radians(angles[k]), 0.0, 0.0], name=f"cart {k + 1}")
               for k in range(M)]
    return network_model(members, T)


@pytest.mark.slow
@pytest.mark.parametrize("M", [4, 8])
def test_references_of_many_carts(M):
    """4 and 8 carts at T = 0.02 s: the round robin exhaustive (4) or by local search (8), the best periodic
    schedule found below it, the rollout certified at most that schedule and below it from every random start;
    the relaxed DP stops at its work budget and says so; the best order's permutation within 1e-6 of the
    round robin (the design's floor)."""
    import dataclasses
    import time

    from synth.problems import lyapunov_metzler as lmp
    from synth.synthesis import grid as gridmod
    from synth.synthesis import network_h2 as nh

    net = _carts(M)
    t0 = time.perf_counter()
    r = nh.network_references(net)
    seconds = time.perf_counter() - t0
    rr, bp, ro = r.round_robin, r.best_periodic, r.rollout
    assert rr.method == ("exhaustive" if M <= sc.ROUND_ROBIN_EXACT else "local search")
    assert len(rr.evaluated) == (6 if M == 4 else sc.ROUND_ROBIN_BUDGET)
    natural = sc.periodic_riccati(net.A, net.B, net.costs, tuple(range(M)))
    nat = min(natural.cost_from(net.x0, ph) for ph in range(M))
    # 4 carts: the natural order is the best (started at cart 4); 8 carts: 11 % below it
    assert rr.cost <= nat * (1 + 1e-12) and (M == 4 or rr.cost < 0.9 * nat)
    assert bp.cost < rr.cost and len(bp.evaluated) - bp.seeded <= r.budget
    assert r.relaxed_dp.stopped_by == "work budget" and r.seed_source == "rollout"
    assert ro.bound <= bp.cost * (1 + 1e-12) and r.rollout_simulated.cost <= ro.bound * (1 + 1e-9)
    assert r.rollout_starts.count == 200 and r.rollout_starts.worst_vs_base <= 1 + 1e-9
    assert seconds < 60  # measured 5 s (4 carts) and 13 s (8 carts) on 2 shared cores
    if M == 4:
        assert rr.cost == pytest.approx(0.4059691, rel=1e-6) and bp.cost == pytest.approx(0.4059120, rel=1e-6)
        data = lmp.lm_data(list(net.A), list(net.B), list(net.factors), net.x0, discrete=True,
                           balance=nh.balance(net, rr), rate=nh.margin_rate(rr))
        part = dataclasses.replace(data, rate=nh.ORDER_MARGIN_SHARE * data.rate)
        ev = gridmod.evaluate_point(part, "compact", "riccati", nh.cyclic_metzler(rr.schedule, M))
        at = nh._certified(net, part, "compact", ev, cross=False, check_margin=data.margin)
        assert at is not None and rr.cost <= at["guaranteed"] <= rr.cost * (1 + 1e-6)
    else:
        assert rr.cost == pytest.approx(0.8713790, rel=1e-6) and bp.cost == pytest.approx(0.8571155, rel=1e-6)


def _cart_spec(M: int, T: float) -> str:
    """M IP02 carts on one channel as a spec (the members of plants/ip02-trio-network.toml, more of them)."""
    import math

    angles = [4, -2, 3, -3, 1, 2, -1, 5]
    parts = [f'name = "{M}-carts"\n\n[plant]\nmodel = "network"\n']
    for k in range(M):
        x0 = [0.01 * k, math.radians(angles[k]), 0.0, 0.0]
        parts.append(f'\n[[plant.members]]\nname = "cart {k + 1}"\nmodel = "cartpole"\nparam_set = "identified"\n'
                     'linearization = "printed"\nE = [[10.0, -6.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]\n'
                     f'F = [[0.0], [0.1]]\nx0 = {x0!r}\n')
    parts.append(f'\n[sampling]\nperiod = {T!r}\n\n[design]\nmethod = "lm-h2"\n')
    return "".join(parts)


@pytest.mark.slow
def test_eight_carts_on_one_channel_solve_and_verify(tmp_path, capsys):
    """The network issue's case: eight IP02 carts at T = 0.02 s (starts 4, -2, 3, -3, 1, 2, -1, 5 deg).
    The guarantee is within 1e-6 of the round robin, the rollout's bound at most the best periodic schedule
    found (1e-9), verify passes; the points are solved member by member, so no SDP is compiled (an
    unresolved point of this size is reported, not handed to the SDPs). Measured here: solve 7.8 s,
    verify 5.9 s (benchmarks/network_scaling.py; times are not asserted)."""
    spec, out = tmp_path / "carts.toml", tmp_path / "carts.json"
    spec.write_text(_cart_spec(8, 0.02))
    assert main(["solve", str(spec), "--out", str(out)]) == 0
    summary = capsys.readouterr().out
    art = json.loads(out.read_text())
    c = art["costs"]
    assert c["guaranteed"] <= c["round_robin"] * (1 + 1e-6)
    assert c["rollout"]["bound"] <= c["best_periodic"]["cost"] * (1 + 1e-9)
    assert c["best_periodic"]["cost"] < c["round_robin"]
    assert art["extra"]["solves"] == 0
    assert "search: " in summary and "best periodic search: period" in summary
    assert main(["verify", str(out)]) == 0, capsys.readouterr().out
    table = capsys.readouterr().out
    assert "samples of 0.02 s)" in table  # the channel share says what it counts
