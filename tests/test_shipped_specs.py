"""Every shipped spec solves and verifies; verify catches a tampered artifact."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from conftest import PLANTS_DIR

from synth.cli import main

#: Design specs (identification specs are run by `synth identify`, see test_identification.py).
SPECS = sorted(p.name for p in PLANTS_DIR.glob("*.toml") if "identification" not in tomllib.loads(p.read_text()))


#: Specs that reproduce a seed's design which does not work (the finding is the point):
#: seed 003 Table 3 PID (an unstable pair z = 1.029 +- 0.025j) and Table 4 PID (the wheel
#: speed unregulated, z = 1; on the nonlinear plant the friction bias spins the wheel up until
#: the pendulum falls). solve writes the artifact with status "unstable" and exits 1.
UNSTABLE_BY_DESIGN = {"rwp-pid-designed.toml", "rwp-pid-implemented.toml"}
#: analysis.region_of_attraction.theta_u_deg measured on the nonlinear Furuta pendulum (from rest,
#: +-12 V, cut-off pi/4, dirty-derivative velocities, 1 degree grid). Seed 000 reports about 30 deg
#: for SIDA-PBC; with Tables 3.1-3.2, K(theta_u) of (5.28) changes sign at 9.17 deg, where (5.31) is
#: singular (docs/furuta-control.md).
ROA_DEG = {"furuta-sida-pbc.toml": 9.0, "furuta-lqr-appendix-c.toml": 39.0}
#: Largest certified sublevel set (theta_u extent, deg): H_d on the reduced dynamics, bounded by the
#: singularity of (5.31) at 9.17 deg; x'Px of the appendix-C gain on the derived linearization.
CERTIFIED_DEG = {"furuta-sida-pbc.toml": 8.9, "furuta-lqr-appendix-c.toml": 26.5}


#: The specs with a region-of-attraction sweep take 20-40 s each, the PID specs run the seed's
#: nonlinear pulse tests, the continuous grid runs a fast-hold simulation, the networks re-derive
#: their reference schedules and simulate every member (tests/test_network_specs.py runs the pair
#: on a coarse grid in the fast tier): slow tier.
_NETWORKS = {"ip02-pair-network.toml", "ip02-wheel-network.toml", "ip02-trio-network.toml"}
_SLOW = set(ROA_DEG) | {"rwp-pid-wheel-integral.toml", "rwp-pid-implemented.toml", "rwp-pid-designed.toml",
                        "ip02-continuous-h2.toml"} | _NETWORKS
_SWEPT = [pytest.param(n, marks=pytest.mark.slow) if n in _SLOW else n for n in SPECS]


@pytest.mark.parametrize("name", _SWEPT)
def test_shipped_spec_solves_and_verifies(name, tmp_path, capsys):
    out = tmp_path / "a.json"
    expected = 1 if name in UNSTABLE_BY_DESIGN else 0
    assert main(["solve", str(PLANTS_DIR / name), "--out", str(out), "--jobs", "1"]) == expected
    assert main(["verify", str(out)]) == expected, capsys.readouterr().out
    if expected:
        table = capsys.readouterr().out
        row = next(li for li in table.splitlines() if li.startswith("sampled linear closed loop"))
        assert "FAIL" in row
    art = json.loads(out.read_text())
    assert art["schema"] == "synth-artifact/1"
    if name in ROA_DEG:
        assert art["analysis"]["region_of_attraction"]["theta_u_deg"] == pytest.approx(ROA_DEG[name], abs=1.0)
        assert art["analysis"]["basin_slice"]["converged_fraction"] > 0
        cert = art["analysis"]["sublevel_certificate"]
        assert cert["theta_u_deg"] == pytest.approx(CERTIFIED_DEG[name], abs=0.5)
        # the certificate is inside what the sweep finds
        assert cert["theta_u_deg"] <= art["analysis"]["region_of_attraction"]["theta_u_deg"] + 1.0
    assert art["provenance"]["spec_sha256"] and art["provenance"]["solver"]


def test_furuta_appendix_c_artifact(tmp_path, capsys):
    """Seed 000 (C.11) through the command line: K = [-0.8485, -1.4512, 17.3252, 2.2973] (the spec's
    region-of-attraction sweep is left out here; the slow tier runs the whole spec)."""
    out = tmp_path / "f.json"
    text = (PLANTS_DIR / "furuta-lqr-appendix-c.toml").read_text()
    spec = tmp_path / "furuta-lqr-appendix-c.toml"
    spec.write_text(text[:text.index("[analysis]")])
    assert main(["solve", str(spec), "--out", str(out)]) == 0
    assert "17.3252" in capsys.readouterr().out
    art = json.loads(out.read_text())
    np.testing.assert_allclose(art["controller"]["gains"][0], [[-0.8485, -1.4512, 17.3252, 2.2973]], atol=0.6e-4)
    assert art["sampling_period"] is None and "discretization" not in art
    assert art["plant"]["linearization"] == "printed"
    np.testing.assert_allclose(art["model"]["A"][1], [0, -18.92, 33.92, -0.68])


def test_rwp_place_uses_the_plants_linearization(tmp_path):
    """plants/rwp-place.toml: the artifact's model is the reaction wheel's own linearization."""
    from synth.plants import ReactionWheel

    out = tmp_path / "r.json"
    assert main(["solve", str(PLANTS_DIR / "rwp-place.toml"), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    lin = ReactionWheel.from_params("table2").linearize()
    np.testing.assert_allclose(art["model"]["A"], lin.A, rtol=1e-12)
    ev = np.array([complex(*z) for z in art["certificates"]["closed_loop_eigenvalues"]])
    s = np.log(ev) / art["sampling_period"]
    assert np.min(np.abs(s - complex(-6.72, 12.9))) < 1e-6


def test_verify_fails_on_a_tampered_gain(tmp_path, capsys):
    """A gain that is no longer the Riccati-optimal one is caught (exit 1), with the row named."""
    out = tmp_path / "a.json"
    assert main(["solve", str(PLANTS_DIR / "double-integrator-lqr-sampled.toml"), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    art["controller"]["gains"][0][0][0] *= 1.01
    out.write_text(json.dumps(art))
    assert main(["verify", str(out)]) == 1
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if line.startswith("K = optimal gain of P"))
    assert "FAIL" in row


def test_verify_fails_on_a_tampered_discretization(tmp_path, capsys):
    out = tmp_path / "a.json"
    assert main(["solve", str(PLANTS_DIR / "double-integrator-lqr-sampled.toml"), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    art["discretization"]["Ad"][0][1] += 1e-6
    out.write_text(json.dumps(art))
    assert main(["verify", str(out)]) == 1
    assert "FAIL" in next(li for li in capsys.readouterr().out.splitlines()
                          if li.startswith("sampled model is the exact discretization"))
