"""The reproduction report of ``python -m benchmarks`` (``benchmarks/reproduction.py``).

Reads what the session's one ``python -m benchmarks --quick`` run wrote (fixture ``bench_out``):
the three files agree, every row has a verdict from the allowed set and an explanation when it is
not reproduced, and the key claims of the seeds are reproduced within their printed digits.
Paper values are quoted from seed 002 ([002] of docs/references.md) and seed 000
([000] of docs/references.md), as checked in ``docs/references.md``.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

#: The whole file reads one `python -m benchmarks --quick` run (about two minutes): slow tier.
pytestmark = pytest.mark.slow

ALLOWED = {"reproduced", "differs, explained", "not reproducible, explained"}
#: A value printed with 4 decimals: half a unit of the last one.
PRINTED4 = 0.5e-4


@pytest.fixture(scope="module")
def report(bench_out):
    md = (bench_out / "reproduction.md").read_text()
    with (bench_out / "reproduction.csv").open(newline="") as fh:
        rows_csv = list(csv.DictReader(fh))
    rows_json = json.loads((bench_out / "reproduction.json").read_text())
    return md, rows_csv, rows_json


def row(rows, quantity_start: str, source_part: str = "") -> dict:
    hits = [r for r in rows if r["quantity"].startswith(quantity_start) and source_part in r["source"]]
    assert len(hits) == 1, (quantity_start, [r["quantity"] for r in hits])
    return hits[0]


def md_table_rows(md: str) -> list[str]:
    """Body rows of the per-seed tables (the summary table excluded)."""
    body = md.split("\n## Summary")[0]
    return [li for li in body.splitlines() if li.startswith("| ") and not li.startswith("| quantity |")]


def test_files_agree_and_statuses_are_allowed(report):
    md, rows_csv, rows_json = report
    assert len(rows_json) == len(rows_csv) == len(md_table_rows(md)) >= 80
    assert [r["quantity"] for r in rows_json] == [r["quantity"] for r in rows_csv]
    for r in rows_json:
        assert r["status"] in ALLOWED, r
        assert r["source"] and r["tolerance"]
        if r["status"] != "reproduced":
            assert r["explanation"].strip(), r
    for r in rows_csv:
        assert r["status"] in ALLOWED
    assert {r["seed"] for r in rows_json} == {"000", "002", "003"}
    # the summary counts the rows by status
    for status in ALLOWED:
        n = sum(r["status"] == status for r in rows_json)
        assert f"| {status} | {n} |" in md
    assert f"| total | {len(rows_json)} |" in md


def test_header_names_command_version_and_machine(report):
    md, _, _ = report
    head = md.split("\n## ")[0]
    assert "python -m benchmarks --quick" in head and "synth " in head and "cores" in head
    for title in ("## Seed 002", "## Seed 000", "## Seed 003", "## Summary"):
        assert title in md


def test_json_numbers_and_matrices(report):
    _, _, rows = report
    for r in rows:
        assert isinstance(r["paper_text"], str) and isinstance(r["synth_text"], str)
        assert r["relative_difference"] is None or isinstance(r["relative_difference"], float)
    g = row(rows, "switched guaranteed H2 cost")
    assert isinstance(g["paper"], float) and isinstance(g["synth"], float)
    ad = row(rows, "A_d, exact ZOH")
    assert np.asarray(ad["synth"]).shape == (4, 4) and ad["synth_text"].startswith("[1, ")


def test_ip02_switched_h2_reproduced(report):
    """Seed 002 section 3.3: guaranteed cost 0.0619 at (p, q) = (0, 0); single-mode costs 0.1074
    (mode 1) and 0.0802 (mode 2, the text swaps the labels); eq. (81) P_2 to 3 digits."""
    _, _, rows = report
    g = row(rows, "switched guaranteed H2 cost")
    assert g["status"] == "reproduced" and abs(g["synth"] - 0.0619) <= PRINTED4
    for q, paper in (("single-mode H2 cost x0'P x0, mode 1", 0.1074), ("single-mode H2 cost x0'P x0, mode 2", 0.0802)):
        r = row(rows, q)
        assert r["status"] == "reproduced" and abs(r["synth"] - paper) <= PRINTED4
        assert "swapped" in r["explanation"]
    pq = row(rows, "(p, q) of the best grid point")
    assert pq["status"] == "reproduced" and pq["synth"] == [0.0, 0.0]
    assert row(rows, "S_2^-1 = P_2")["status"] == "reproduced"
    assert row(rows, "K_1, single-mode H2 gain")["status"] == "reproduced"      # eq. (78), all digits
    for q in ("S_1^-1 = P_1", "K_1 of the switched design", "K_2 of the switched design"):
        assert row(rows, q)["status"] == "differs, explained"                 # (80), (82), (83): not unique


def test_ip02_exact_discretization_reproduced(report):
    """Seed 002 eq. (67), A_d to 4 decimals (leading 1 of the first row restored), and (68)-(69)."""
    _, _, rows = report
    AD_67 = [[1, 0.0052, 0.0770, 0.0002], [0, 1.1283, -0.0545, 0.1041],
             [0, 0.0979, 0.5767, 0.0051], [0, 2.5985, -1.0242, 1.1251]]
    ad = row(rows, "A_d, exact ZOH")
    assert ad["status"] == "reproduced"
    np.testing.assert_allclose(ad["synth"], AD_67, atol=PRINTED4)
    assert row(rows, "B_d, exact ZOH")["status"] == "reproduced"
    for q in ("[E_d1 F_d1]", "[E_d2 F_d2]"):
        assert row(rows, q)["status"] == "reproduced"
    assert row(rows, "A of eq. (47)")["status"] == "differs, explained"      # ~1.3 %, docs/references.md


def test_true_cost_is_not_reproducible(report):
    """Seed 002 section 3.3: 'true' cost 0.0394; synth simulates 0.0563 (sampled linear) and 0.0558
    (nonlinear), below the bound 0.0619, and the printed design (80)-(83) gives 0.0563 too."""
    _, _, rows = report
    lin = row(rows, "'true' simulated cost J_2(sigma), sampled linear")
    nl = row(rows, "'true' simulated cost J_2(sigma), nonlinear")
    pr = row(rows, "'true' simulated cost, printed design")
    for r in (lin, nl, pr):
        assert r["status"] == "not reproducible, explained" and r["paper"] == 0.0394
        assert r["synth"] < 0.0619
    assert lin["synth"] == pytest.approx(0.0563, abs=1e-4)
    assert nl["synth"] == pytest.approx(0.0558, abs=1e-4)
    assert pr["synth"] == pytest.approx(0.0563, abs=1e-4)


def test_identification_within_one_percent(report):
    """Seed 002 Table 4: A_eq 1.2923, B_eq 7.22, M_eq 1.2739, B_p 0.00084, J_p 0.0066, recovered
    from the shipped (simulated) records to under 1 % (docs/references.md)."""
    _, _, rows = report
    for key, paper in {"A_eq": 1.2923, "B_eq": 7.22, "M_eq": 1.2739, "B_p": 0.00084, "J_p": 0.0066}.items():
        r = row(rows, f"identified {key} ")
        assert r["status"] == "reproduced" and abs(r["synth"] / paper - 1) <= 0.01
    assert row(rows, "J_p from eq. (39)")["status"] == "differs, explained"  # 0.00693, 5 % off


def test_furuta_rows(report):
    """Seed 000 (C.11): K = [-0.8485, -1.4512, 17.3252, 2.2973] to 4 decimals (docs/references.md),
    printed as [-0.85, -1.45, 17.33, 2.29]; SIDA-PBC region 9 deg against the seed's 30 deg."""
    _, _, rows = report
    k = row(rows, "LQR gain on (C.5)-(C.6)")
    assert k["status"] == "reproduced"
    np.testing.assert_allclose(k["synth"], [[-0.8485, -1.4512, 17.3252, 2.2973]], atol=PRINTED4)
    roa = row(rows, "SIDA-PBC region of attraction")
    assert roa["paper"] == 30.0 and roa["synth"] == pytest.approx(9.0, abs=1.0)
    assert roa["status"] == "differs, explained" and "9.17" in roa["explanation"]
    inv = row(rows, "B_4 / (B_2 A_43 - B_4 A_23)")
    assert inv["paper"] == pytest.approx(0.0191, abs=1e-4) and inv["synth"] == pytest.approx(0.0220, abs=1e-4)
    assert row(rows, "K(0) of (5.38)")["synth"] < 0


def test_reaction_wheel_rows(report):
    """Seed 003: Table 3 PID unstable (|z| = 1.029); Table 3 placement gains do not place
    -6.72 +- 12.9j; Table 4 PID pulse test within 0.0003 rad from 2.2 s."""
    _, _, rows = report
    t3 = row(rows, "Table 3 PID: largest |z|")
    assert t3["status"] == "not reproducible, explained" and t3["synth"] == pytest.approx(1.029, abs=1e-3)
    assert row(rows, "closed-loop pair of Table 3's placement gains")["status"] == "not reproducible, explained"
    assert row(rows, "our placement on the exact ZOH model")["status"] == "reproduced"
    assert row(rows, "Table 4 PID, pulse: max |Theta| from 2.2 s")["status"] == "reproduced"
    exc = row(rows, "Table 4 PID, 10 V 0.1 s pulse: first excursion")
    assert exc["paper"] == -0.0069 and exc["synth"] == pytest.approx(-0.0069, rel=0.2)
    assert row(rows, "open-loop poles of the linear model")["status"] == "reproduced"
