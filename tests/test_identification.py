"""Identification of the IP02 cart-pole, seed 002 section 2.5 (synth.identification)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import PLANTS_DIR

from synth.cli import main
from synth.errors import ArgumentError, DataError, SpecError
from synth.identification import (
    analyse_step,
    cart_parameters,
    free_decay,
    load_identification_spec,
    pendulum_parameters,
    read_csv,
    run_identification,
    simulate_cart_step,
    simulate_pendulum_decay,
    speed_from_position,
    step_response,
    theil,
    theil_verdict,
)

SPEC = PLANTS_DIR / "ip02-identification.toml"
DATA = PLANTS_DIR / "data"
TABLE4 = {"A_eq": 1.2923, "B_eq": 7.22, "M_eq": 1.2739, "B_p": 0.00084, "J_p": 0.0066}
PEND = {"M_p": 0.209, "l_p": 0.3302, "g": 9.81}
#: Tolerance on the shipped example against Table 4 (it achieves under 1 %).
TOL = 0.03


@pytest.fixture(scope="module")
def result() -> dict:
    return run_identification(SPEC)


# -- the seed's printed figures ---------------------------------------------------------------

def test_eq37_on_table2_reproduces_reference():
    """Eq. (37) on Table 2 (tau 0.1765/0.2111, kappa0 0.1791): 7.225, 1.275, 1.294 (docs/references.md)."""
    A_eq, B_eq, M_eq = cart_parameters((0.1765, 0.1791), (0.2111, 0.1748), 0.25)
    assert B_eq == pytest.approx(7.225, abs=5e-4)
    assert M_eq == pytest.approx(1.275, abs=5e-4)
    assert A_eq == pytest.approx(1.294, abs=5e-4)


def test_eq39_on_table3_reproduces_reference():
    """Eq. (39) on Table 3 (xi 0.0029, omega_n 4.7726): J_p 0.00694 (not the printed 0.0066), B_p 0.00082."""
    J_p, B_p = pendulum_parameters(0.0029, 4.7726, **PEND)
    assert J_p == pytest.approx(0.00694, abs=1e-5)  # 0.0069346 with g = 9.81
    assert J_p == pytest.approx(0.0069346, abs=5e-8)
    assert B_p == pytest.approx(0.00082, abs=5e-6)
    assert J_p / 0.0066 - 1 > 0.04  # the printed J_p is 5 % off


def test_eq39_inverts_the_model():
    J_tot = 0.209 * 0.3302**2 + 0.0066
    wn = math.sqrt(0.209 * 0.3302 * 9.81 / J_tot)
    xi = 0.00084 / (2 * wn * J_tot)
    J_p, B_p = pendulum_parameters(xi, wn, **PEND)
    assert J_p == pytest.approx(0.0066, rel=1e-12) and B_p == pytest.approx(0.00084, rel=1e-12)


# -- the shipped example recovers Table 4 -----------------------------------------------------

@pytest.mark.parametrize("name", sorted(TABLE4))
def test_shipped_example_recovers_table4(result, name):
    assert result["parameters"][name] == pytest.approx(TABLE4[name], rel=TOL)
    assert abs(result["reference"]["relative_difference"][name]) < TOL


def test_shipped_example_intermediate_figures(result):
    c, p = result["cart"], result["pendulum"]
    assert c["tau"] == pytest.approx(1.2739 / 7.22, rel=0.01)
    assert c["tau_prime"] == pytest.approx((1.2739 + 0.25) / 7.22, rel=0.01)
    assert c["kappa0"] == pytest.approx(1.2923 / 7.22, rel=0.01)
    assert abs(c["kappa0_discrepancy"]) < 0.01  # kappa0' = kappa0, the seed's check
    assert [r["m"] for r in p["records"]] == [58, 58]
    assert p["omega_n"] == pytest.approx(math.sqrt(0.209 * 0.3302 * 9.81 / (0.209 * 0.3302**2 + 0.0066)), rel=0.002)
    for row in result["theil"]["records"]:
        assert row["H"] < 0.05 and row["verdict"] == "acceptable"
    assert len(result["theil"]["records"]) == 4


def test_shipped_data_files_are_small():
    files = sorted(DATA.glob("ip02-*.csv"))
    assert len(files) == 4
    assert all(f.stat().st_size < 300_000 for f in files)


def test_uncorrected_procedures_are_biased(tmp_path):
    """Without the track and large-angle corrections the seed's plain reading is biased by a few %."""
    text = SPEC.read_text().replace("truncation_correction = true", "truncation_correction = false")
    text = text.replace("amplitude_correction = true", "amplitude_correction = false")
    text = text.replace('"data/', f'"{DATA.as_posix()}/')
    spec = tmp_path / "raw.toml"
    spec.write_text(text)
    rel = run_identification(spec, data_root=PLANTS_DIR)["reference"]["relative_difference"]  # records elsewhere
    assert 0.02 < rel["B_eq"] < 0.07
    assert 0.02 < rel["J_p"] < 0.07


# -- building blocks --------------------------------------------------------------------------

def test_step_response_on_exact_first_order():
    t = np.arange(0, 3.0, 1e-3)
    tau, k = 0.2, 0.18
    v = 4.0 * k * (1 - np.exp(-t / tau))
    got_tau, got_k = step_response(t, v, 4.0)
    assert got_tau == pytest.approx(tau, rel=1e-4) and got_k == pytest.approx(k, rel=1e-6)


def test_step_truncation_correction_removes_bias():
    t = np.arange(0, 1.2, 1e-3)
    tau = 0.211
    v = 0.716 * (1 - np.exp(-t / tau))
    a = analyse_step(t, v, 4.0)
    b = analyse_step(t, v, 4.0, truncation_correction=False)
    assert a.tau == pytest.approx(tau, rel=1e-4)
    assert b.tau < tau * 0.995 and b.correction == 0 and a.correction > 0


def test_speed_from_position_of_a_ramp():
    t = np.arange(0, 1, 1e-3)
    v = speed_from_position(t, 0.5 * t)
    np.testing.assert_allclose(v, 0.5, rtol=1e-9)


def test_free_decay_on_linear_model_exact():
    t = np.arange(0, 40, 1 / 250)
    a = simulate_pendulum_decay(t, J_p=0.0066, B_p=0.00084, alpha0=0.05, linear=True, **PEND)
    fd = free_decay(t, a, amplitude_correction=False)
    J_p, B_p = pendulum_parameters(fd.xi, fd.omega_n, **PEND)
    assert J_p == pytest.approx(0.0066, rel=2e-3) and B_p == pytest.approx(0.00084, rel=2e-3)
    assert np.all(np.sign(fd.values[1:]) == -np.sign(fd.values[:-1]))


def test_amplitude_correction_on_nonlinear_model():
    t = np.arange(0, 40, 1 / 250)
    a = simulate_pendulum_decay(t, J_p=0.0066, B_p=0.00084, alpha0=0.3912, **PEND)
    raw = pendulum_parameters(*_xw(free_decay(t, a, amplitude_correction=False)), **PEND)[0]
    fixed = pendulum_parameters(*_xw(free_decay(t, a)), **PEND)[0]
    assert raw / 0.0066 - 1 > 0.03
    assert fixed == pytest.approx(0.0066, rel=3e-3)


def _xw(fd):
    return fd.xi, fd.omega_n


def test_theil_identical_is_zero_and_matches_hand_computation():
    x = np.array([1.0, -2.0, 3.0])
    assert theil(x, x) == 0.0
    assert theil(np.zeros(4), np.zeros(4)) == 0.0
    rho, rho_hat = np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 4.0])
    # sqrt(1/3) / (sqrt(14/3) + sqrt(21/3))
    assert theil(rho, rho_hat) == pytest.approx(math.sqrt(1 / 3) / (math.sqrt(14 / 3) + math.sqrt(7)), rel=1e-14)
    assert theil(rho, -rho) == pytest.approx(1.0)


@pytest.mark.parametrize("H, verdict", [(0.0, "acceptable"), (0.208, "acceptable"), (0.3999, "acceptable"),
                                        (0.4, "reasonably acceptable"), (0.55, "reasonably acceptable"),
                                        (0.7, "reasonably acceptable"), (0.7001, "rejected"), (1.0, "rejected")])
def test_theil_verdict_thresholds(H, verdict):
    assert theil_verdict(H) == verdict


def test_theil_length_mismatch():
    with pytest.raises(ArgumentError, match="same nonzero length"):
        theil(np.ones(3), np.ones(4))


# -- bad input --------------------------------------------------------------------------------

def _write_csv(path: Path, header: str, rows) -> Path:
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def test_missing_column(tmp_path):
    f = _write_csv(tmp_path / "d.csv", "t,V_m", [(0, 0), (1, 1), (2, 2)])
    with pytest.raises(DataError, match=r"d\.csv.*missing column 'x_c'.*'t', 'V_m'"):
        read_csv(f, ["t", "V_m", "x_c"])


def test_non_monotonic_time(tmp_path):
    f = _write_csv(tmp_path / "d.csv", "t,alpha", [(0, 0), (0.1, 1), (0.1, 2), (0.3, 3)])
    with pytest.raises(DataError, match=r"d\.csv: t: time is not strictly increasing: line 4"):
        read_csv(f, ["t", "alpha"])


def test_non_numeric_and_non_finite(tmp_path):
    f = _write_csv(tmp_path / "d.csv", "t,alpha", [(0, 0), (0.1, "abc"), (0.2, 2)])
    with pytest.raises(DataError, match=r"alpha: line 3: expected a number, found 'abc'"):
        read_csv(f, ["t", "alpha"])
    f = _write_csv(tmp_path / "e.csv", "t,alpha", [(0, 0), (0.1, "nan"), (0.2, 2)])
    with pytest.raises(DataError, match="expected a finite number"):
        read_csv(f, ["t", "alpha"])


def test_too_few_peaks():
    t = np.arange(0, 1.5, 1 / 250)
    a = simulate_pendulum_decay(t, J_p=0.0066, B_p=0.00084, alpha0=0.25, t0=0.2, **PEND)
    with pytest.raises(DataError, match="too few oscillation peaks.*found [0-2] .*at least 3"):
        free_decay(t, a, source="short.csv")


def test_never_settles():
    t = np.arange(0, 1.2, 1e-3)
    v = 0.7 * (1 - np.exp(-t / 1.0))  # tau = 1 s: far from settled after 1.2 s
    with pytest.raises(DataError, match="never settles: the speed changes by .* across the last 0.2 s"):
        step_response(t, v, 4.0)
    with pytest.raises(DataError, match="never settles"):
        step_response(t, 0.5 * t, 4.0)  # a ramp


def test_cart_parameters_wrong_order():
    with pytest.raises(DataError, match="must be slower"):
        cart_parameters((0.21, 0.18), (0.17, 0.18), 0.25)


def _copy_example(tmp_path: Path) -> Path:
    shutil.copytree(DATA, tmp_path / "data")
    spec = tmp_path / "ip02.toml"
    spec.write_text(SPEC.read_text())
    return spec


def test_unknown_spec_key(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.read_text().replace("added_mass = 0.25", "added_mas = 0.25"))
    with pytest.raises(SpecError, match=r"s\.toml: identification\.cart\.added_mas: "
                                        r"unknown key \(did you mean 'added_mass'\?\)"):
        load_identification_spec(spec)


def test_missing_spec_key(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.read_text().replace("l_p = 0.3302", ""))
    with pytest.raises(SpecError, match=r"identification\.l_p: missing required key"):
        load_identification_spec(spec)


# -- the command-line entry point -------------------------------------------------------------

def test_main_identify_writes_parameters(tmp_path, capsys):
    out = tmp_path / "id.json"
    assert main(["identify", str(SPEC), "--out", str(out)]) == 0
    art = json.loads(out.read_text())
    for k in ("A_eq", "B_eq", "M_eq", "B_p", "J_p"):
        assert art["parameters"][k] == pytest.approx(TABLE4[k], rel=TOL)
    assert art["theil"]["worst"]["verdict"] == "acceptable"
    assert "A_eq" in capsys.readouterr().out


@pytest.mark.slow  # draws the four identification panels (1.5 s)
def test_main_identify_plot(tmp_path):
    pytest.importorskip("matplotlib")
    out, png = tmp_path / "id.json", tmp_path / "id.png"
    assert main(["identify", str(SPEC), "--out", str(out), "--plot", str(png), "-q"]) == 0
    assert png.stat().st_size > 1000


@pytest.mark.parametrize("case", ["missing column", "non-monotonic time", "too few peaks", "never settles",
                                  "unknown key"])
def test_main_identify_bad_input_exit_2(tmp_path, capsys, case):
    spec = _copy_example(tmp_path)
    d = tmp_path / "data"
    if case == "missing column":
        f = d / "ip02-cart-step-4V.csv"
        f.write_text(f.read_text().replace("t,V_m,x_c", "t,V_m,x_cart"))
        expect = "missing column 'x_c'"
    elif case == "non-monotonic time":
        f = d / "ip02-pendulum-decay-0.3912.csv"
        lines = f.read_text().splitlines()
        lines[100], lines[101] = lines[101], lines[100]
        f.write_text("\n".join(lines) + "\n")
        expect = "time is not strictly increasing"
    elif case == "too few peaks":
        f = d / "ip02-pendulum-decay-0.2562.csv"
        f.write_text("\n".join(f.read_text().splitlines()[:400]) + "\n")  # 1.6 s
        expect = "too few oscillation peaks"
    elif case == "never settles":
        f = d / "ip02-cart-step-4V-mass.csv"
        f.write_text("\n".join(f.read_text().splitlines()[:504]) + "\n")  # 0.4 s after the step
        expect = "never settles"
    else:
        spec.write_text(spec.read_text().replace("[reference]", "[reference]\nJ_q = 1.0"))
        expect = "reference.J_q: unknown key"
    out = tmp_path / "id.json"
    assert main(["identify", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("synth: error: ") and expect in err
    assert not out.exists()


def test_generator_is_reproducible(tmp_path):
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "make_identification_data.py"
    spec = importlib.util.spec_from_file_location("make_identification_data", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for f in mod.generate(tmp_path):
        assert f.read_bytes() == (DATA / f.name).read_bytes()


def test_simulate_cart_step_matches_closed_form():
    t = np.linspace(0, 1, 101)
    x, v = simulate_cart_step(t, A_eq=1.2923, B_eq=7.22, M_eq=1.2739, voltage=4.0, t_step=0.1)
    tau, k = 1.2739 / 7.22, 1.2923 / 7.22
    s = np.clip(t - 0.1, 0, None)
    np.testing.assert_allclose(v, 4 * k * (1 - np.exp(-s / tau)), atol=1e-9)
    np.testing.assert_allclose(x, 4 * k * (s - tau * (1 - np.exp(-s / tau))), atol=1e-9)


def test_identify_command_flags(tmp_path, capsys):
    """synth identify: -q is silent; --out is required; a missing folder is exit 2 naming --out."""
    out = tmp_path / "id.json"
    assert main(["identify", str(SPEC), "--out", str(out), "-q"]) == 0 and out.exists()
    assert capsys.readouterr().out == ""
    with pytest.raises(SystemExit) as exc:  # argparse: --out is required
        main(["identify", str(SPEC)])
    assert exc.value.code == 2
    assert main(["identify", str(SPEC), "--out", str(tmp_path / "nope" / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "does not exist" in err
