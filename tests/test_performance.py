"""The performance tables of ``python -m benchmarks`` (``benchmarks/performance.py``).

Structure and real properties only, never timings (the machine is shared; timings are for the
benchmark, not for tests).  Reference value: seed 002 section 3.3, the guaranteed cost 0.0619 of
the IP02 switched design (four digits printed), attained at every grid containing Pi = (0, 0).
"""

from __future__ import annotations

import json
import re

import pytest

from synth.synthesis.metzler import grid_size

#: The whole file reads one `python -m benchmarks --quick` run (about two minutes): slow tier.
pytestmark = pytest.mark.slow

#: Seed 002 section 3.3 prints the guaranteed cost with four digits.
SEED_COST = 0.0619
COST_DIGITS = 4
#: The N = 3 grid contains the N = 2 one (mode 3 never entered), up to the SDP accuracy.
MODES_TOL = 1e-6
TABLES = ("ip02_grid", "modes", "grid_step", "state_dimension", "per_sdp", "roa", "evaluators", "search",
          "unresolved", "margin", "cli")


@pytest.fixture(scope="module")
def perf(bench_out):
    md = (bench_out / "performance.md").read_text()
    doc = json.loads((bench_out / "performance.json").read_text())
    return md, doc


def test_files_and_header(bench_out, perf):
    md, doc = perf
    from benchmarks.common import machine

    assert (bench_out / "performance.md").is_file() and (bench_out / "performance.json").is_file()
    assert f"- machine: {machine()}" in md
    assert doc["machine"] == machine()
    assert "python -m benchmarks" in md and "--quick" in md and doc["quick"] is True
    assert doc["repeat"] == 1 and doc["jobs"] == 2
    assert tuple(doc["tables"]) == TABLES
    assert md.count("\n## ") == len(TABLES)


def test_every_row_names_its_repetitions(perf):
    md, doc = perf
    for key, tab in doc["tables"].items():
        assert tab["rows"], key
        for row in tab["rows"]:
            assert isinstance(row["runs"], int) and row["runs"] >= 1, (key, row)
        assert tab["columns"][-1]["key"] == "runs", key
    # Markdown: every table row ends with its runs cell, and every table names the machine.
    sections = md.split("\n## ")[1:]
    for sec in sections:
        assert "Measured on " in sec and "median of" in sec
        head, *rows = [ln for ln in sec.splitlines() if ln.startswith("|") and not ln.startswith("|---")]
        assert head.rstrip(" |").endswith("runs")
        for ln in rows:
            assert re.search(r"\| \d+ \|$", ln), ln


def test_ip02_best_cost_in_every_grid_row(perf):
    """Seed 002 section 3.3: guaranteed cost 0.0619, in every row of the IP02 grid and step tables."""
    _, doc = perf
    for key in ("ip02_grid", "grid_step"):
        for row in doc["tables"][key]["rows"]:
            assert row["best"] is not None, (key, row)
            assert round(row["best"], COST_DIGITS) == SEED_COST, (key, row)
    cases = [r["case"] for r in doc["tables"]["ip02_grid"]["rows"]]
    assert cases[0].startswith("naive")
    assert any("2 workers" in c for c in cases) and any("1 worker" in c for c in cases)
    assert any("printed" in c for c in cases)


def test_points_match_grid_size(perf):
    _, doc = perf
    for row in doc["tables"]["grid_step"]["rows"]:
        assert row["points"] == row["grid_size"] == grid_size(2, discrete=True, step=row["step"])
    for row in doc["tables"]["modes"]["rows"]:
        assert row["points"] == row["grid_size"] == grid_size(row["modes"], discrete=True, step=row["step"])
    for row in doc["tables"]["ip02_grid"]["rows"]:
        if row["case"].startswith("coupled Riccati"):  # the default route decides every IP02 point itself
            assert row["solves"] == 0
        else:
            assert row["solves"] == 2 * row["points"]  # every IP02 point is feasible, both modes solved


def test_three_modes_never_cost_more(perf):
    """A three-mode grid contains the two-mode one at the same step (mode 3 never entered)."""
    _, doc = perf
    rows = doc["tables"]["modes"]["rows"]
    steps = sorted({r["step"] for r in rows})
    assert steps
    for h in steps:
        by = {r["modes"]: r for r in rows if r["step"] == h}
        assert by[3]["best"] <= by[2]["best"] + MODES_TOL


def test_dimension_and_roa_tables(perf):
    _, doc = perf
    dim = doc["tables"]["state_dimension"]
    ns = [r["n"] for r in dim["rows"]]
    assert ns == sorted(ns) and ns[0] == 2 and len(ns) >= 3
    assert all(r["feasible"] >= 1 for r in dim["rows"])
    assert "k_clarabel_per_sdp" in dim["fit"]
    roa = doc["tables"]["roa"]["rows"]
    specs = {r["spec"] for r in roa}
    assert specs == {"furuta-lqr-appendix-c", "furuta-sida-pbc"}
    for name in specs:
        rs = [r for r in roa if r["spec"] == name]
        assert sorted(r["workers"] for r in rs) == [1, 2]
        # The sweep is deterministic: the same region with 1 and 2 workers.
        assert len({r["theta_u_deg"] for r in rs}) == 1 and len({r["simulations"] for r in rs}) == 1
        assert rs[0]["theta_u_deg"] > 0


def test_evaluator_search_unresolved_and_margin_tables(perf):
    """Tables 7-10 (benchmarks/search.py): Riccati certifies every point the SDPs certify and agrees
    with them to interior-point accuracy on the shipped specs (seed 002 section 3.3: 0.0619); the
    search never ends above the grid by more than its evaluations allow it to see; the closed-loop
    margin keeps every guarantee within verify's 1 + 1e-4 where the seed's rule fails on the
    aircraft pitch model (issue 10 section 6)."""
    _, doc = perf
    ev = doc["tables"]["evaluators"]["rows"]
    assert all(r["only_sdp"] == 0 for r in ev)
    ip02 = ev[0]
    assert round(ip02["ric_best"], COST_DIGITS) == SEED_COST and ip02["agree"] < 1e-4
    search = doc["tables"]["search"]["rows"]
    assert [r["plants"] for r in search] == [3] * 4
    assert all(r["evals_worst"] <= r["budget"] for r in search)
    unres = doc["tables"]["unresolved"]["rows"]
    assert all(r["ric_unres_max"] <= r["sdp_unres_max"] for r in unres)
    assert all(r["new_pass"] for r in doc["tables"]["margin"]["rows"])
    aircraft = doc["tables"]["margin"]["rows"][0]
    assert aircraft["case"].startswith("aircraft") and not aircraft["old_pass"]


def test_cli_table_times_the_shipped_spec_and_the_naive_process(perf):
    """Table 11 measures the commands it names, in one run (the figures themselves are timings)."""
    _, doc = perf
    tab = doc["tables"]["cli"]
    r = tab["cli_timing"]
    assert r["spec"] == "plants/ip02-networked-h2.toml"
    for key in ("help", "solve", "naive_process", "in_process_first_s", "in_process_warm_s", "in_process_import_s"):
        assert r["median_s"][key] > 0, key
    whats = [row["what"] for row in tab["rows"]]
    assert any("whole process" in w for w in whats) and any("naive" in w for w in whats)

