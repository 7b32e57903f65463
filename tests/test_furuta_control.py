"""Seed 000 chapters 4-5 and appendix C: PFL, SIDA-PBC and the LQR on the nonlinear Furuta model.

Targets from docs/references.md (seed 000 section) and docs/furuta-control.md.
"""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from conftest import PLANTS_DIR

from synth.analysis.furuta_roa import (
    APPENDIX_C_K,
    appendix_c_lyapunov,
    hamiltonian_rate,
    hamiltonian_rate_hessian,
    lqr_certificate,
    sida_certificate,
    sweep_slice,
    sweep_theta_u,
)
from synth.controllers.furuta import (
    FilteredFurutaLaw,
    FurutaLaw,
    K_of_theta,
    PFLGains,
    SidaGains,
    collocated_voltage,
    controller_from_design,
    desired_inertia,
    filtered,
    hamiltonian_d,
    passive_output,
    pfl_controller,
    reduced_dynamics,
    sida_conditions,
    sida_outer,
    sida_pbc_controller,
    sign_change_angle,
    strong_inertial_coupling,
)
from synth.controllers.state_feedback import StateFeedback
from synth.errors import ArgumentError
from synth.parallel import Execution
from synth.plants.furuta import Furuta
from synth.simulate import simulate

#: The seed's reported region of attraction of SIDA-PBC, section 5.2.1.
THESIS_ROA_DEG = 30.0
#: K(theta_u) of (5.28) with Tables 3.1-3.2 and (5.42)-(5.45): K(0) and its zero.
K0 = -0.26052
THETA_K_DEG = 9.1688


@pytest.fixture(scope="module")
def plant() -> Furuta:
    return Furuta.from_params("quanser")


@pytest.fixture(scope="module")
def gains() -> SidaGains:
    return SidaGains()


def _random_states(n: int, seed: int, theta_u_max: float = 0.15) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (4, n)) * np.array([[1.0], [3.0], [theta_u_max], [2.0]])


# -- SIDA-PBC algebra (5.26)-(5.38) --------------------------------------------------------------
def test_hd_rate_is_minus_Kp_z2_on_reduced_dynamics(plant, gains):
    """(5.32) with dH_d/dt re-derived from (5.26) and (5.15) ((5.27) is garbled: K_I sits outside)."""
    X = _random_states(200, 1, theta_u_max=0.5)          # also beyond theta_K: the identity needs only K != 0
    z = passive_output(plant, gains, X)
    rate = hamiltonian_rate(plant, gains, X, model="reduced")
    np.testing.assert_allclose(rate, -gains.K_p * z**2, rtol=1e-9, atol=1e-9)
    # independently: central difference of H_d along the reduced flow
    F = reduced_dynamics(plant, X, sida_outer(plant, gains, X))
    h = 1e-7
    fd = (hamiltonian_d(plant, gains, X + h * F) - hamiltonian_d(plant, gains, X - h * F)) / (2 * h)
    np.testing.assert_allclose(fd, -gains.K_p * z**2, rtol=1e-4, atol=1e-5 * np.abs(F).max())


def test_hd_kinetic_part_is_Md(plant, gains):
    """H_d (5.26) = q'' M_d q' / 2 + V_d with M_d of (5.29)."""
    X = _random_states(20, 2)
    for x in X.T:
        Md = desired_inertia(plant, gains, x[2])
        dq = x[[1, 3]]
        x0 = x.copy()
        x0[[1, 3]] = 0.0
        assert hamiltonian_d(plant, gains, x) - hamiltonian_d(plant, gains, x0) == pytest.approx(
            0.5 * dq @ Md @ dq, rel=1e-10)


def test_det_Md_is_ke_ka_ku_muu_K_and_Md_positive_iff_K_negative(plant, gains):
    """(5.34): det M_d = k_e k_a k_u m_uu K(theta_u); with (5.33) and k_u < 0, M_d > 0 <=> K < 0."""
    g = gains
    for th in np.linspace(-math.pi / 2, math.pi / 2, 721):
        Md = desired_inertia(plant, g, th)
        K = float(K_of_theta(plant, g, th))
        assert np.linalg.det(Md) == pytest.approx(g.k_e * g.k_a * g.k_u * plant.pendulum_inertia * K,
                                                  rel=1e-9, abs=1e-12)
        if abs(K) > 1e-9:
            assert bool(np.all(np.linalg.eigvalsh(Md) > 0)) == (K < 0)


def test_K_sign_change_angle_with_table_values(plant, gains):
    """K(0) = -0.2605 and K = 0 at |theta_u| = 9.17 deg (Tables 3.1-3.2, (5.42)-(5.45))."""
    assert float(K_of_theta(plant, gains, 0.0)) == pytest.approx(K0, abs=1e-5)
    assert math.degrees(sign_change_angle(plant, gains)) == pytest.approx(THETA_K_DEG, abs=1e-3)
    assert float(K_of_theta(plant, gains, math.radians(THETA_K_DEG))) == pytest.approx(0.0, abs=1e-4)
    # the model's m_au^2 / m_uu is 0.004275; the seed's design number 0.004 in (5.40) gives K(0) > 0
    assert plant.coupling**2 / plant.pendulum_inertia == pytest.approx(0.004275, abs=1e-6)
    assert gains.k_e + gains.k_a * gains.K_k + gains.k_u * gains.K_k * 0.004 == pytest.approx(0.4)


def test_conditions_and_their_ranges(plant, gains):
    """(5.33)-(5.38): which hold, and where (docs/furuta-control.md)."""
    res = sida_conditions(plant, gains)
    c = res.conditions
    assert c["(5.33)"].everywhere and c["(5.37)"].everywhere
    for key in ("(5.34)", "(5.38)"):
        lo, hi = c[key].interval_deg
        assert hi == pytest.approx(THETA_K_DEG, abs=0.05) and lo == pytest.approx(-THETA_K_DEG, abs=0.05)
    # (5.36) holds on the open interval (-90, 90) only: it fails at +-pi/2 themselves
    lo, hi = c["(5.36)"].interval_deg
    assert hi == pytest.approx(89.95) and lo == pytest.approx(-89.95)
    assert not c["(5.36)"].holds[0] and not c["(5.36)"].holds[-1]
    assert c["(5.35)"].interval_deg == (0.0, 0.0)
    assert res.sign_change_deg == pytest.approx(THETA_K_DEG, abs=1e-3)
    assert res.md_positive_deg == res.sign_change_deg
    json.dumps(res.as_dict())


# -- partial feedback linearization (chapter 4) ---------------------------------------------------
def test_collocated_pfl_arm_follows_the_pd_exactly(plant):
    """(4.9)-(4.10): theta_a'' = v on the nonlinear model, with v = -10 theta_a - 4 theta_a'."""
    law = pfl_controller(plant, collocated=True, velocity="exact")
    X = _random_states(50, 3, theta_u_max=3.0)
    for x in X.T:
        acc = plant.dynamics(x, law(x))[1]
        assert acc == pytest.approx(-10.0 * x[0] - 4.0 * x[1], rel=1e-10, abs=1e-10)
    v = np.linspace(-5, 5, X.shape[1])
    np.testing.assert_allclose(plant.dynamics(X, collocated_voltage(plant, X, v)[None, :])[1], v,
                               rtol=1e-10, atol=1e-10)


def test_noncollocated_pfl_pendulum_follows_the_pd_and_coupling_check(plant):
    """(4.13)-(4.16): theta_u'' = w where cos theta_u != 0; strong inertial coupling fails at +-pi/2."""
    law = pfl_controller(plant, collocated=False, velocity="exact")
    X = _random_states(50, 4, theta_u_max=1.2)
    for x in X.T:
        assert plant.dynamics(x, law(x))[3] == pytest.approx(-10.0 * x[2] - 4.0 * x[3], rel=1e-8, abs=1e-8)
    assert not strong_inertial_coupling(plant, math.pi / 2)
    assert strong_inertial_coupling(plant, math.pi / 4)
    with pytest.raises(ArgumentError, match=r"\(4\.13\)") as e:
        pfl_controller(plant, collocated=False, theta_u_max=math.pi / 2)
    assert e.value.argument == "collocated"
    with pytest.raises(ArgumentError):
        pfl_controller(plant, collocated=False, theta_u_max=None)
    # from (4.22), theta_a'(0) = pi/12: the pendulum stays up, the arm drifts (internal dynamics (4.17))
    tr = simulate(plant.dynamics, pfl_controller(plant, collocated=False), np.array([0, math.pi / 12, 0, 0]),
                  t_final=5.0, saturation=12.0, angle_limits={2: math.pi / 4}, rtol=1e-8, atol=1e-10)
    assert tr.status != "fell" and np.abs(tr.x[:, 2]).max() < 1e-6
    assert tr.x[-1, 1] == pytest.approx(math.pi / 12, rel=1e-3)


def test_filtered_controller_is_dynamic_and_starts_tracking(plant, gains):
    c = sida_pbc_controller(plant, gains)
    assert isinstance(c, FilteredFurutaLaw) and c.n_states == 2 and c.filter_time == 0.05
    x = np.array([0.1, -0.3, 0.05, 0.7])
    xc = c.initial_state(x)
    np.testing.assert_allclose(c.estimate(xc, x), x)
    assert float(c.output(xc, x, 0.0)[0]) == pytest.approx(float(c.law(x)[0]))
    assert isinstance(sida_pbc_controller(plant, gains, velocity="exact"), FurutaLaw)
    assert isinstance(sida_pbc_controller(plant, gains, filter_time=0.0), FurutaLaw)


# -- closed loops on the nonlinear model ----------------------------------------------------------
@pytest.mark.parametrize("name", ["sida-pbc", "lqr-appendix-c"])
def test_stabilizes_small_angle_with_saturation_and_filter(plant, gains, name):
    """Both hold the pendulum from theta_u(0) = 3 deg, +-12 V, dirty-derivative velocities."""
    c = sida_pbc_controller(plant, gains) if name == "sida-pbc" else filtered(StateFeedback(APPENDIX_C_K))
    tr = simulate(plant.dynamics, c, np.array([0.0, 0.0, math.radians(3.0), 0.0]), t_final=10.0,
                  saturation=12.0, angle_limits={2: math.pi / 4}, rtol=1e-8, atol=1e-10)
    assert tr.status == "converged"
    assert np.abs(tr.x[-50:, 2]).max() < 1e-3 and np.abs(tr.u).max() <= 12.0


@pytest.fixture(scope="module")
def sweeps(plant, gains):
    sida = sweep_theta_u(plant, sida_pbc_controller(plant, gains), label="sida-pbc", theta_u_max_deg=12.0,
                         step_deg=1.0, execution=Execution(jobs=2))
    lqr = sweep_theta_u(plant, filtered(StateFeedback(APPENDIX_C_K)), label="lqr-appendix-c",
                        theta_u_max_deg=44.0, step_deg=2.0, execution=Execution(jobs=1))
    return sida, lqr


@pytest.mark.slow
def test_roa_sida_is_bounded_by_the_K_sign_change_not_30_deg(sweeps):
    """Measured 9 deg (1 deg grid) from rest: every start beyond theta_K = 9.17 deg falls."""
    sida, _ = sweeps
    assert sida.theta_u_deg == pytest.approx(9.0, abs=1.0)
    assert sida.theta_u_deg <= THETA_K_DEG < THETA_K_DEG + 1.0
    assert sida.islands == 0                      # monotone: nothing converges beyond the interval
    beyond = np.abs(sida.grid_deg) > THETA_K_DEG
    assert all(o == "fell" for o, b in zip(sida.outcomes, beyond) if b)
    # the seed's 30 deg lies far beyond the singularity of (5.31) at theta_K
    assert sida.theta_u_deg < THESIS_ROA_DEG and THETA_K_DEG < THESIS_ROA_DEG
    json.dumps(sida.as_dict())


@pytest.mark.slow
def test_roa_lqr_exceeds_30_deg_bounded_by_the_cutoff(sweeps):
    """Appendix-C LQR with filtered velocities: 38-40 deg from rest (2 deg grid), up to the pi/4 cut-off."""
    _, lqr = sweeps
    assert lqr.theta_u_deg == pytest.approx(38.0, abs=2.0)
    assert lqr.theta_u_deg > THESIS_ROA_DEG and lqr.islands == 0
    assert lqr.outcomes[-1] == "fell"


@pytest.mark.slow
def test_basin_slice_and_plot(plant, gains, sweeps, tmp_path):
    sl = sweep_slice(plant, sida_pbc_controller(plant, gains), label="sida-pbc",
                     theta_u_deg=[-12.0, -6.0, 0.0, 6.0, 12.0], dtheta_u=[-1.0, 0.0, 1.0], execution=Execution(jobs=2))
    assert sl.outcomes.shape == (3, 5)
    assert sl.converged[1, 1:4].all() and not sl.converged[:, [0, 4]].any()
    assert sl.theta_u_extent_deg(0.0) == 6.0
    json.dumps(sl.as_dict())
    from synth.plot import plot_basins

    fig = plot_basins(list(sweeps), [sl], path=tmp_path / "basins.png")
    assert (tmp_path / "basins.png").stat().st_size > 0
    import matplotlib.pyplot as plt

    plt.close(fig)


# -- certificates ---------------------------------------------------------------------------------
def test_sida_certificate_reaches_theta_K_on_reduced_dynamics_only(plant, gains):
    red = sida_certificate(plant, gains, model="reduced", n_directions=1500, n_radii=150)
    mrg = plant.m_2 * plant.r_2 * plant.g
    c_D = gains.k_e * gains.k_u * mrg * (math.cos(math.radians(THETA_K_DEG)) - 1)
    assert red.level == pytest.approx(c_D, rel=1e-3) and red.limiting.startswith("domain boundary")
    assert THETA_K_DEG - 1.0 < red.theta_u_deg <= THETA_K_DEG
    # on the full model the pendulum friction, weighted by k_e k_u < 0, makes dH_d/dt > 0 near 0
    full = sida_certificate(plant, gains, model="full", n_directions=1500, n_radii=150)
    assert full.level < 1e-6 and full.theta_u_deg < 0.1
    assert np.linalg.eigvalsh(hamiltonian_rate_hessian(plant, gains, model="full")).max() > 0.1


def test_lqr_certificate(plant):
    """P of the printed-model Riccati gives (C.11) but is no Lyapunov function of the derived model."""
    _, K = appendix_c_lyapunov(plant, on="printed")
    np.testing.assert_allclose(K, APPENDIX_C_K, atol=1e-4)
    printed = lqr_certificate(plant, on="printed", n_directions=1000, n_radii=200)
    assert not printed.details["lyapunov_of_linearization_negative"] and printed.theta_u_deg < 0.1
    derived = lqr_certificate(plant, on="derived", n_directions=1000, n_radii=200)
    assert derived.details["lyapunov_of_linearization_negative"]
    assert 25.0 < derived.theta_u_deg < 28.5          # 26.5 deg with 4000 directions (docs)
    json.dumps(derived.as_dict())


# -- specs and gains ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bad, key, eq",
    [
        ({"k_u": 800.0}, "k_u", "(5.37)"),
        ({"k_a": -0.2}, "k_a", "(5.33)"),
        ({"K_k": -1.0}, "K_k", "K_k >= 0"),
        ({"K_I": -1.0}, "K_I", "K_I >= 0"),
        ({"K_p": 0.0}, "K_p", "K_p > 0"),
        ({"k_e": 0.0}, "k_e", "(5.37)"),
    ],
)
def test_bad_sida_gains_name_the_inequality(bad, key, eq):
    with pytest.raises(ArgumentError) as e:
        SidaGains(**bad)
    assert e.value.argument == key and eq in str(e.value)


def test_gains_violating_534_at_upright(plant):
    """k_u = -700 > -833: K(0) > 0, det M_d(0) < 0: (5.34) fails at upright (as with the seed's 0.004)."""
    with pytest.raises(ArgumentError, match=r"\(5\.34\)") as e:
        sida_pbc_controller(plant, SidaGains(k_u=-700.0))
    assert e.value.argument == "k_u"
    with pytest.raises(ArgumentError) as e:
        PFLGains(Kp=0.0)
    assert e.value.argument == "Kp"


@pytest.mark.parametrize("name, cls", [("furuta-sida-pbc.toml", SidaGains), ("furuta-pfl.toml", PFLGains)])
def test_shipped_furuta_control_specs(plant, name, cls):
    spec = tomllib.loads((PLANTS_DIR / name).read_text())
    assert spec["plant"]["model"] == "furuta"
    c = controller_from_design(plant, spec["design"], cutoff=spec["simulation"].get("cutoff", np.pi / 4))
    if spec["design"]["filter_time"] > 0:
        assert isinstance(c, FilteredFurutaLaw) and c.filter_time == spec["design"]["filter_time"]
        c_law = c.law
    else:  # furuta-pfl.toml: exact velocities, as in the simulations of chapter 4
        c_law = c
    assert isinstance(c_law.gains, cls)
    tr = simulate(plant.dynamics, c, np.asarray(spec["design"]["x0"], float), t_final=5.0,
                  saturation=spec["simulation"]["saturation"], rtol=1e-8, atol=1e-10)
    if cls is SidaGains:
        assert tr.status == "converged"
    else:                                      # collocated PFL: the arm goes to 0 (Figure 4.4)
        assert abs(tr.x[-1, 0]) < 0.1 * abs(spec["design"]["x0"][0])


def test_sublevel_certificate_follows_the_designed_gain(plant):
    """Regression: the x'Px certificate was issued only when the designed gain equalled the seed's
    printed (C.11) gain.  Any continuous LQR gain on the Furuta pendulum gets its own: P from the
    Lyapunov equation of that gain and the design's weights on the derived linearization."""
    from synth.artifact import build_artifact
    from synth.pipeline import solve_spec
    from synth.spec import parse_spec

    text = (PLANTS_DIR / "furuta-lqr.toml").read_text().replace("R = [[5.0]]", "R = [[2.0]]")
    text += "\n[analysis]\ntheta_u_max_deg = 10.0\ntheta_u_step_deg = 10.0\nt_final = 3.0\n"
    solved = solve_spec(parse_spec(text), execution=Execution(jobs=1, progress=False))
    cert = build_artifact(solved)["analysis"]["sublevel_certificate"]
    K = solved.design.controller.K
    assert cert["details"]["K"] == pytest.approx(K.ravel().tolist(), rel=1e-12)
    assert not np.allclose(K, APPENDIX_C_K, atol=1e-2)   # another design than the seed's
    assert cert["details"]["lyapunov_of_linearization_negative"] and cert["theta_u_deg"] > 0


def test_an_edited_region_of_attraction_fails_verify(tmp_path, capsys):
    """Issue 16 section 5: a region edited beyond its sweep passed as "as stored, 0 runs"; its extent is
    now re-derived from the stored outcomes (and must be a point of the sweep)."""
    import json

    from synth.cli import main

    text = (PLANTS_DIR / "furuta-lqr.toml").read_text()
    text += "\n[analysis]\ntheta_u_max_deg = 10.0\ntheta_u_step_deg = 10.0\nt_final = 3.0\n"
    spec, out = tmp_path / "roa.toml", tmp_path / "roa.json"
    spec.write_text(text)
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    assert art["analysis"]["region_of_attraction"]["theta_u_deg"] == 10.0
    art["analysis"]["region_of_attraction"]["theta_u_deg"] = 80.0
    out.write_text(json.dumps(art))
    assert main(["verify", str(out)]) == 1
    lines = capsys.readouterr().out.splitlines()
    extent = next(li for li in lines if li.startswith("region of attraction: extent re-derived"))
    assert "FAIL" in extent and "theta_u_deg stored 80.0, re-derived 10" in extent
    assert "not a point of the sweep" in next(li for li in lines if li.startswith("region of attraction: its boundary"))
