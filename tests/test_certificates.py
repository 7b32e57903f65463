"""Certificates that write and re-check themselves (:mod:`synth.certificates`): the round trip
through the artifact's JSON, a fresh design passing its own rows, a tampered one failing the row
that names the tampering, on seeded random plants; and the unit stays numpy only."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from synth import tolerances
from synth.certificates import LyapunovMetzlerCertificate, RiccatiCertificate
from synth.certificates.lyapunov_metzler import closed_loop_key, design_margin_rate
from synth.certificates.riccati import single_mode_solutions
from synth.errors import ArgumentError
from synth.jsonfile import jsonable
from synth.linear import LinearModel, SwitchedModel
from synth.parallel import Execution
from synth.sampling import QuadraticCost, discretize, discretize_cost
from synth.synthesis.lm_h2 import lm_h2
from synth.synthesis.lqr import lqr

RICCATI_ROWS = ["Riccati residual", "P >= 0 (min eigenvalue)", "K = optimal gain of P"]


def _json(entry: dict) -> dict:
    """An entry as the artifact file holds it."""
    return json.loads(json.dumps(jsonable(entry)))


def _random_plant(seed: int, n: int = 3, m: int = 1) -> tuple[LinearModel, QuadraticCost]:
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    L = rng.standard_normal((n, n))
    cost = QuadraticCost.from_weights(L @ L.T + 0.1 * np.eye(n), np.eye(m) * (0.5 + rng.random()), n=n, m=m)
    return LinearModel(A, B), cost


def _lqr(seed: int, case: str):
    model, cost = _random_plant(seed)
    if case == "continuous":
        return lqr(model, cost, x0=np.ones(3)), model, cost
    dm, dc = discretize(model, 0.05), discretize_cost(model, cost, 0.05)
    beta = 0.9 if case == "discounted" else 1.0
    return lqr(dm, dc, x0=np.ones(3), continuous_model=model, continuous_cost=cost, discount=beta), dm, dc


def _reread(cert: RiccatiCertificate) -> RiccatiCertificate:
    return RiccatiCertificate.from_json(_json(cert.to_json()), P=cert.P, K=cert.K, discrete=cert.discrete,
                                        discount=cert.discount)


# -- the Riccati certificate ------------------------------------------------------------------------

@pytest.mark.parametrize("case", ["continuous", "sampled", "discounted"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_riccati_certificate_round_trips_and_rechecks_on_random_plants(seed, case):
    d, model, cost = _lqr(seed, case)
    cert = d.certificate
    assert cert.discrete is (case != "continuous") and cert.discount == (0.9 if case == "discounted" else 1.0)
    assert cert.residual == d.riccati_residual < tolerances.RICCATI_RESIDUAL
    back = _reread(cert)
    assert back == cert and back is not cert
    np.testing.assert_array_equal(back.closed_loop_eigenvalues, d.closed_loop_eigenvalues)
    rows = back.recheck(model, cost)
    stable = "closed loop stable: max |z|" if cert.discrete else "closed loop stable: max Re(s)"
    assert [c.name for c in rows] == RICCATI_ROWS + [stable, "stored closed-loop eigenvalues = recomputed"]
    # a discounted loop need only have spectral radius below 1 / sqrt(beta): the stability row is the status
    assert rows[3].passed is (d.status == "optimal")
    assert case == "discounted" or d.status == "optimal"
    assert all(c.passed for c in rows if c is not rows[3]), [c for c in rows if not c.passed]
    assert rows[0].value < tolerances.RICCATI_RESIDUAL and rows[2].value < 1e-8


def test_a_tampered_riccati_certificate_fails_the_row_it_touches():
    d, model, cost = _lqr(3, "sampled")
    cert = d.certificate
    failed = lambda c: [r.name for r in c.recheck(model, cost) if not r.passed]  # noqa: E731
    assert failed(cert) == []
    # P scaled: no longer the Riccati solution, and K no longer its optimal gain
    assert failed(dataclasses.replace(cert, P=1.01 * cert.P)) == ["Riccati residual", "K = optimal gain of P"]
    # a stored residual that is not the recomputed one
    assert failed(dataclasses.replace(cert, residual=1e-3)) == ["Riccati residual"]
    # stored eigenvalues that are not the closed loop's, and a missing one
    ev = cert.closed_loop_eigenvalues
    assert failed(dataclasses.replace(cert, closed_loop_eigenvalues=ev * 0.99)) == [
        "stored closed-loop eigenvalues = recomputed"]
    missing = dataclasses.replace(cert, closed_loop_eigenvalues=None).recheck(model, cost)[-1]
    assert missing.value == "missing" and not missing.passed
    # a gain that destabilizes the loop fails its optimality and the stability row
    bad = dataclasses.replace(cert, K=-cert.K)
    assert {"K = optimal gain of P", "closed loop stable: max |z|"} <= set(failed(bad))


def test_riccati_certificate_refuses_bad_content_naming_the_field():
    d, model, cost = _lqr(4, "continuous")
    entry = _json(d.certificate.to_json())
    kw = {"P": d.P, "K": d.controller.K, "discrete": False}
    for field, value in (("riccati_residual", "small"), ("closed_loop_eigenvalues", [[1.0]]),
                         ("closed_loop_eigenvalues", "none")):
        with pytest.raises(ArgumentError) as exc:
            RiccatiCertificate.from_json({**entry, field: value}, **kw)
        assert exc.value.argument == field
    with pytest.raises(ArgumentError) as exc:
        RiccatiCertificate.from_json(entry, **kw, discount=0.9)  # a discount needs discrete time
    assert exc.value.argument == "discount"
    with pytest.raises(ArgumentError) as exc:
        RiccatiCertificate.from_json(entry, P=d.P, K=d.controller.K, discrete=True).recheck(model, cost)
    assert exc.value.argument == "model"
    with pytest.raises(ArgumentError) as exc:
        RiccatiCertificate.from_json(entry, **{**kw, "K": np.ones((1, 2))})
    assert exc.value.argument == "K"


# -- the Lyapunov-Metzler certificate ---------------------------------------------------------------

A1 = np.array([[0.0, 1.0], [2.0, -1.0]])
A2 = np.array([[0.0, 1.0], [-1.0, 0.5]])
B1 = np.array([[0.0], [1.0]])
B2 = np.array([[1.0], [0.0]])
OUTS = [(np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])),
        (np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [0.5]]))]


def _switched(case: str):
    period = 0.1 if case == "sampled" else None
    d = lm_h2(SwitchedModel((A1, A2), (B1, B2)), OUTS, np.array([1.0, 0.0]), period=period,
              step=1.0 if case == "continuous" else 0.25, max=4.0 if case == "continuous" else None,
              execution=Execution(jobs=1))
    assert d.status == "optimal"
    return d


def _random_common(seed: int):
    """Two costs on one seeded random plant (two inputs): a switched design on a common (A, B)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((2, 2))
    B = rng.standard_normal((2, 2))
    outs = []
    for _ in range(2):
        E = np.vstack([rng.standard_normal((2, 2)), np.zeros((2, 2))])
        outs.append((E, np.vstack([np.zeros((2, 2)), (0.5 + rng.random()) * np.eye(2)])))
    d = lm_h2(LinearModel(A, B), outs, np.array([1.0, -0.5]), period=0.1, step=0.25, execution=Execution(jobs=1))
    assert d.status == "optimal"
    return d


def _lm_reread(cert: LyapunovMetzlerCertificate) -> LyapunovMetzlerCertificate:
    return LyapunovMetzlerCertificate.from_json(_json(cert.to_json()), gains=cert.gains, lyapunov=cert.lyapunov,
                                                metzler=cert.metzler, discrete=cert.discrete)


def _margin(d) -> float:
    """The margin as verify re-derives it: from the single-mode designs of the design model's costs."""
    singles = single_mode_solutions(d.design_model, d.costs)
    return tolerances.LM_MARGIN * design_margin_rate(d.design_model, singles)


def _lm_rows(d, cert=None):
    cert = d.certificate if cert is None else cert
    return cert.recheck(d.design_model, d.factors, margin=_margin(d))


@pytest.mark.parametrize("make", [lambda: _switched("continuous"), lambda: _switched("sampled"),
                                  lambda: _random_common(5), lambda: _random_common(6)],
                         ids=["switched-continuous", "switched-sampled", "random-5", "random-6"])
def test_lyapunov_metzler_certificate_round_trips_and_rechecks(make):
    d = make()
    cert = d.certificate
    assert cert.discrete is d.time.discrete and cert.modes == 2
    back = _lm_reread(cert)
    assert back == cert
    assert back.to_json() == _json(cert.to_json())
    assert _margin(d) == pytest.approx(d.margin, rel=1e-12)   # verify re-derives the design's margin
    rows = _lm_rows(d, back)
    what = "spectral radius" if d.time.discrete else "spectral abscissa"
    assert [c.name.split(",")[0].split(" [")[0] for c in rows] == [
        "P_1 > 0", "P_2 > 0", "Lyapunov-Metzler inequality", "Lyapunov-Metzler inequality", "Metzler matrix class",
        f"mode 1 alone: closed-loop {what} as stored", f"mode 2 alone: closed-loop {what} as stored"]
    assert all(c.passed for c in rows), [c for c in rows if not c.passed]
    # the figures the design stored are those the check finds again
    chk = cert.check(d.design_model, d.factors, margin=d.margin)
    np.testing.assert_allclose(chk.lmi_margin, cert.lmi_margin, rtol=1e-9)
    assert chk.passed and cert.passed


def test_a_tampered_lyapunov_metzler_certificate_fails_the_row_it_touches():
    d = _switched("continuous")
    cert = d.certificate
    failed = lambda c: [r.name for r in _lm_rows(d, c) if not r.passed]  # noqa: E731
    assert failed(cert) == []
    # P_1 halved: mode 1's inequality loses its margin (the cost term is no longer dominated)
    halved = dataclasses.replace(cert, lyapunov=(0.5 * cert.lyapunov[0], cert.lyapunov[1]))
    assert [n for n in failed(halved) if n.startswith("Lyapunov-Metzler")] != []
    # P_2 indefinite
    flipped = dataclasses.replace(cert, lyapunov=(cert.lyapunov[0], -cert.lyapunov[1]))
    assert "P_2 > 0" in failed(flipped)
    # Pi not Metzler: a negative off-diagonal entry (columns still sum to zero)
    Pi = cert.metzler.copy()
    Pi[1, 0], Pi[0, 0] = -abs(Pi[1, 0]) - 0.5, abs(Pi[1, 0]) + 0.5
    assert "Metzler matrix class" in failed(dataclasses.replace(cert, metzler=Pi))
    # a stored closed loop that is not the gain's, and a stored verdict that is not the figure's
    loops = cert.closed_loop
    assert failed(dataclasses.replace(cert, closed_loop=(loops[0] + 0.1, loops[1]))) == [
        next(r.name for r in _lm_rows(d) if r.name.startswith("mode 1 alone"))]
    alone = dataclasses.replace(cert, stable_alone=(not cert.stable_alone[0], cert.stable_alone[1]))
    assert [n.split(":")[0] for n in failed(alone)] == ["mode 1 alone"]
    # a certificate written before the closed-loop figures has no such rows
    old = dataclasses.replace(cert, closed_loop=None, stable_alone=None)
    assert [r.name for r in _lm_rows(d, old)][-1] == "Metzler matrix class"


def test_lyapunov_metzler_certificate_refuses_bad_content_naming_the_field():
    d = _switched("sampled")
    cert = d.certificate
    entry = _json(cert.to_json())
    kw = {"gains": cert.gains, "lyapunov": cert.lyapunov, "metzler": cert.metzler, "discrete": True}
    key = closed_loop_key(True)
    assert key == "closed_loop_spectral_radius" and key in entry
    for field, value in (("stable_alone", ["yes", "no"]), (key, "small"), ("lmi_margin", [1.0, "x"]),
                         ("objective_mode", 7), ("passed", "yes"), ("S", "none"), ("cross_check", 3)):
        with pytest.raises(ArgumentError) as exc:
            LyapunovMetzlerCertificate.from_json({**entry, field: value}, **kw)
        assert exc.value.argument == field, field
    with pytest.raises(ArgumentError) as exc:
        LyapunovMetzlerCertificate.from_json(entry, **{**kw, "metzler": np.eye(3)})
    assert exc.value.argument == "metzler"
    # a non-finite closed loop is written as null by the artifact and read back as a hole
    holes = LyapunovMetzlerCertificate.from_json({**entry, key: [None, entry[key][1]]}, **kw)
    assert holes.closed_loop[0] is None
    assert not holes.closed_loop_rows(d.design_model)[0].passed


def test_the_artifact_entry_is_the_certificates_json():
    """The method writes the design's certificate (the cross-check record in the spec's terms when not
    run), and verify reads the same certificate back from the artifact."""
    from synth import methods
    from synth.artifact import to_artifact
    from synth.checks.switched import certificate_of

    d = _switched("sampled")
    art = _json(to_artifact(d))
    entry = art["certificates"]
    assert {k: v for k, v in entry.items() if k != "cross_check"} == \
        {k: v for k, v in _json(d.certificate.to_json()).items() if k != "cross_check"}
    assert entry["cross_check"]["status"] == "not run"
    rb = methods.for_artifact(art).rebuild(art)
    back = certificate_of(rb)
    assert dataclasses.replace(back, cross_check=None) == d.certificate
    lq, _, _ = _lqr(0, "sampled")
    assert _json(to_artifact(lq))["certificates"] == _json(lq.certificate.to_json())


def test_certificates_import_neither_cvxpy_nor_synthesis():
    """The unit is numpy and scipy only, and below synthesis: importing it (and the verification rows
    through it) loads no cvxpy and no synth.synthesis module."""
    code = ("import sys, synth.certificates, synth.checks.rows; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'cvxpy' or m.startswith('synth.synthesis')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
