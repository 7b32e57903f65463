"""Issue 16 sections 3, 4 and 6: counts a spec or an artifact holds are capped before they are used,
inputs that used to end in a traceback get one line and exit 2, and every file synth writes is
written safely (atomic for a regular file, through to a device or a FIFO, a symlink followed,
no setuid bit carried, a full device named)."""

from __future__ import annotations

import json
import os
import stat
import threading
from pathlib import Path

import pytest
from conftest import PLANTS_DIR

from synth.cli import main
from synth.jsonfile import write_text

LQR = (PLANTS_DIR / "double-integrator-lqr-sampled.toml").read_text()
SIDA = (PLANTS_DIR / "furuta-sida-pbc.toml").read_text()
TWELVE = ('name = "twelve"\n[plant]\nmodel = "network"\n' + "".join(
    f'[[plant.members]]\nname = "m{k + 1}"\nmodel = "linear"\nA = [[{0.1 + 0.05 * k}]]\nB = [[1.0]]\n'
    'E = [[1.0], [0.0]]\nF = [[0.0], [0.1]]\nx0 = [1.0]\n' for k in range(12))
    + '[sampling]\nperiod = 0.1\n[design]\nmethod = "lm-h2"\n[design.grid]\nstep = 0.5\n')


def _one_line(capsys, *fragments):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("synth: error: ") and "Traceback" not in err, err
    for f in fragments:
        assert f in err, err
    return err


@pytest.fixture(scope="module")
def artifact(tmp_path_factory):
    out = tmp_path_factory.mktemp("a") / "lqr.json"
    spec = out.with_suffix(".toml")
    spec.write_text(LQR)
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    return out


# -- spec and artifact limits ------------------------------------------------------------------

BIG_GRID = """name = "big-grid"
[plant]
model = "switched"
[[plant.modes]]
A = [[-1.0, 0.0], [0.0, 1.0]]
[[plant.modes]]
A = [[1.0, 0.0], [0.0, -3.0]]
[design]
method = "lm-h2"
x0 = [1.0, 1.0]
[[design.outputs]]
E = [[1.0, 0.0], [0.0, 1.0]]
[[design.outputs]]
E = [[1.0, 0.0], [0.0, 1.0]]
[design.grid]
step = 1e-3
max = 1e6
"""


@pytest.mark.parametrize("text, key, fragment", [
    ("a = " + "[" * 1000 + "]" * 1000 + "\n", None, "nested too deeply"),
    (LQR + "\n[simulation]\nseed = -1\n", "simulation.seed", ">= 0"),
    (LQR + "\n[simulation]\nrandom_initial_states = 1000000000\n", "simulation.random_initial_states",
     "<= 10000"),
    # 1e9 values per axis: counted, not listed (8.5 GB and no answer in 2 minutes before)
    (BIG_GRID, "design.grid.step", "1000000002000000001 points"),
    # region-of-attraction sweeps of 1e-6 steps (7 GB and 23 GB in a minute before)
    (SIDA.replace("theta_u_step_deg = 1.0", "theta_u_step_deg = 1e-6"), "analysis.theta_u_step_deg",
     "at most 2000 swept states"),
    (SIDA.replace("slice_dtheta_u_step = 0.5", "slice_dtheta_u_step = 1e-6"), "analysis.slice_dtheta_u_step",
     "at most 40000 states in the basin slice"),
    (SIDA.replace("theta_u_step_deg = 1.0\nt_final = 10.0", "theta_u_step_deg = 1.0\nt_final = 1e9"),
     "analysis.t_final", "at most 1000 s"),
    # twelve members on a step-0.5 grid: refused before the references (seconds to minutes) are computed
    (TWELVE, "design.grid.step", "more than 200000"),
])
def test_spec_limits_are_one_line_exit_2(tmp_path, capsys, text, key, fragment):
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out)]) == 2
    _one_line(capsys, fragment, *([key] if key else []))
    assert not out.exists()


def test_a_spec_that_is_not_a_regular_file_is_refused_without_reading_it(tmp_path, capsys):
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero on this platform")
    assert main(["solve", "/dev/zero", "--out", str(tmp_path / "a.json")]) == 2
    _one_line(capsys, "expected a regular file")


@pytest.mark.parametrize("key, value, fragment", [
    ("seed", -1, ">= 0"),
    ("random_initial_states", 10**9, "<= 10000"),
])
def test_artifact_limits_are_one_line_exit_2(artifact, tmp_path, capsys, key, value, fragment):
    art = json.loads(artifact.read_text())
    art["simulation"][key] = value
    path = tmp_path / "t.json"
    path.write_text(json.dumps(art))
    assert main(["verify", str(path)]) == 2
    _one_line(capsys, f"simulation.{key}", fragment)


# -- output files --------------------------------------------------------------------------------

def test_a_figure_format_matplotlib_cannot_write_is_refused_before_any_work(artifact, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert main(["simulate", str(artifact), "--plot", str(tmp_path / "p.xyz")]) == 2
    err = _one_line(capsys, "--plot: expected a figure file ending in one of", ".png", "'xyz'")
    assert capsys.readouterr().out == "" and "simulated" not in err


def test_a_trailing_separator_is_not_a_file_name(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text(LQR)
    assert main(["solve", str(spec), "--out", str(tmp_path / "out.json") + "/"]) == 2
    _one_line(capsys, "--out", "ends with a path separator")


def test_csv_counts_modes_from_one_and_a_full_device_is_named(artifact, tmp_path, capsys):
    csv = tmp_path / "t.csv"
    assert main(["simulate", str(artifact), "--csv", str(csv)]) == 0
    rows = csv.read_text().splitlines()
    assert rows[0].split(",")[-1] == "mode" and {r.split(",")[-1] for r in rows[1:]} == {"1"}
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full on this platform")
    capsys.readouterr()
    assert main(["simulate", str(artifact), "--csv", "/dev/full"]) == 2
    _one_line(capsys, "--csv", "No space left on device (ENOSPC)")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_a_symlink_is_followed_and_kept(tmp_path):
    real, link = tmp_path / "real.json", tmp_path / "link.json"
    real.write_text("old")
    link.symlink_to(real)
    write_text("new\n", link)
    assert link.is_symlink() and real.read_text() == "new\n"


def test_a_fifo_is_written_through_not_replaced(tmp_path):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no FIFOs on this platform")
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    write_text("through\n", fifo)
    reader.join(timeout=10)
    assert got == ["through\n"] and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_replaced_file_keeps_its_permissions_but_no_setuid_bit(tmp_path):
    path = tmp_path / "a.json"
    path.write_text("old")
    os.chmod(path, 0o4750)
    write_text("new\n", path)
    mode = stat.S_IMODE(os.stat(path).st_mode)
    assert mode == 0o750 and path.read_text() == "new\n"


# -- identification data: read only where the user pointed, never echoed unvetted ----------------

IDENT = (PLANTS_DIR / "ip02-identification.toml").read_text()


def test_identification_data_outside_the_spec_folder_is_refused(tmp_path, capsys):
    secret = tmp_path / "secret.csv"
    secret.write_text("root:x:0:0:TOKEN=hunter2\n1,2\n3,4\n")
    (tmp_path / "specs").mkdir()
    spec = tmp_path / "specs" / "id.toml"
    spec.write_text(IDENT.replace('"data/ip02-cart-step-4V.csv"', '"../secret.csv"'))
    out = tmp_path / "r.json"
    assert main(["identify", str(spec), "--out", str(out)]) == 2
    _one_line(capsys, "identification.cart.without_mass", "lies outside", "--data-root")
    # allowed by the user: read, but a header that is not column names is not echoed
    assert main(["identify", str(spec), "--out", str(out), "--data-root", str(tmp_path)]) == 2
    err = _one_line(capsys, "is not a row of column names")
    assert "hunter2" not in err and "root:x" not in err and not out.exists()


def test_identify_never_writes_over_its_own_records(tmp_path, capsys):
    data = tmp_path / "data"
    data.mkdir()
    for f in (PLANTS_DIR / "data").glob("*.csv"):
        (data / f.name).write_bytes(f.read_bytes())
    spec = tmp_path / "id.toml"
    spec.write_text(IDENT)
    record = data / "ip02-cart-step-4V.csv"
    before = record.read_bytes()
    assert main(["identify", str(spec), "--out", str(record)]) == 2
    _one_line(capsys, "--out", "is the input file")
    assert record.read_bytes() == before


def test_names_reach_the_terminal_escaped(tmp_path, capsys):
    """A name with an escape sequence, a carriage return and a newline prints as one inert line."""
    spec = tmp_path / "s.toml"
    body = "\n".join(li for li in LQR.splitlines() if not li.startswith("name ="))
    spec.write_text('name = "evil\\u001b[31mRED\\r\\nsynth: forged"\n' + body + "\n")
    out = tmp_path / "a.json"
    assert main(["solve", str(spec), "--out", str(out)]) == 0
    assert main(["verify", str(out)]) == 0
    text = capsys.readouterr().out
    assert "\x1b" not in text and "\r" not in text
    assert not any(line.startswith("synth: forged") for line in text.splitlines())
    assert "evil\\x1b[31mRED\\r\\nsynth: forged" in text


@pytest.mark.parametrize("text, fragment", [
    (LQR.replace("[sampling]\nperiod = 0.2\n", "") + "\n[simulation]\nt_final = 1e9\n", "at most 10000 s"),
    ("name = 'd'\n[plant]\nmodel = 'linear'\ndiscrete = true\nA = [[0.5]]\nB = [[1.0]]\n[design]\n"
     "method = 'lqr'\nQ = [[1.0]]\nR = [[1.0]]\n[simulation]\nt_final = 1e9\n", "at most 200000 steps"),
])
def test_a_horizon_verify_could_not_simulate_is_refused_by_solve(tmp_path, capsys, text, fragment):
    """Issue 16 section 7: t_final = 1e9 solved, then verify failed after 132 s."""
    spec = tmp_path / "s.toml"
    spec.write_text(text)
    assert main(["solve", str(spec), "--out", str(tmp_path / "a.json")]) == 2
    _one_line(capsys, "simulation.t_final", fragment)


def test_a_noisy_spec_verifies_the_noise_free_certificate_and_reports_the_noisy_loop(tmp_path, capsys):
    """Issue 16 section 7: noise_std = 0.01 on the shipped double integrator always failed verify (a
    noisy state does not converge to 0, and the noise-free guarantee does not bound a noisy cost)."""
    spec, out = tmp_path / "n.toml", tmp_path / "n.json"
    spec.write_text(LQR + "\n[simulation]\nnoise_std = 0.01\n")
    assert main(["solve", str(spec), "--out", str(out), "-q"]) == 0
    assert main(["verify", str(out)]) == 0
    table = capsys.readouterr().out
    row = next(li for li in table.splitlines() if li.startswith("linear plant with noise"))
    assert "pass" in row and "noise-free loop's" in row
    assert next(li for li in table.splitlines() if li.startswith("linear plant: simulated cost = x0'Px0"))


# -- claims verify compares (issue 16 section 5) --------------------------------------------------

def _row(capsys, start):
    return next(li for li in capsys.readouterr().out.splitlines() if li.startswith(start))


def test_an_edited_riccati_residual_fails_its_row(artifact, tmp_path, capsys):
    art = json.loads(artifact.read_text())
    art["certificates"]["riccati_residual"] = 5.0
    path = tmp_path / "t.json"
    path.write_text(json.dumps(art))
    assert main(["verify", str(path)]) == 1
    row = _row(capsys, "Riccati residual")
    assert "FAIL" in row and "stored 5" in row


def test_an_edited_passed_flag_fails_and_flags_are_listed(tmp_path, capsys):
    out = tmp_path / "ip02.json"
    assert main(["solve", str(PLANTS_DIR / "ip02-networked-h2.toml"), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    art["certificates"]["passed"] = False
    out.write_text(json.dumps(art))
    assert main(["verify", str(out)]) == 1
    text = capsys.readouterr().out
    assert "FAIL" in next(li for li in text.splitlines() if li.startswith("certificates.passed agrees"))
    listed = next(li for li in text.splitlines() if li.startswith("not re-checked"))
    assert "extra: " in listed and "backend" in listed  # a string claim is listed, not skipped


def test_an_initial_state_whose_costs_overflow_is_refused_naming_its_key(tmp_path, capsys):
    """Issue 16 section 4: x0 = [1e200] made an lm-h2 grid 'infeasible' (every cost overflowed) and a
    network member an internal error after 108 s."""
    spec = tmp_path / "s.toml"
    spec.write_text(LQR.replace("x0 = [1.0, 0.0]", "x0 = [1e200, 0.0]"))
    assert main(["solve", str(spec), "--out", str(tmp_path / "a.json")]) == 2
    _one_line(capsys, "design.x0", "at most 1e+100")
    text = (PLANTS_DIR / "ip02-pair-network.toml").read_text()
    i = text.index("\nx0 = ") + 1
    spec.write_text(text[:i] + "x0 = [1e200, 0.0, 0.0, 0.0]" + text[text.index("\n", i):])
    assert main(["solve", str(spec), "--out", str(tmp_path / "a.json")]) == 2
    _one_line(capsys, "plant.members[0].x0")


def test_a_progress_line_keeps_its_carriage_return_and_a_name_does_not():
    import io

    from synth.cli import _Escaping, _name

    out = io.StringIO()
    _Escaping(out).write("\rlm-h2 grid 50 %   ")
    assert out.getvalue() == "\rlm-h2 grid 50 %   "
    assert _name({"name": "\rsynth: forged\n"}) == "\\rsynth: forged\\n"


def test_a_grid_axis_is_counted_as_it_is_built():
    from synth.synthesis import metzler

    for step, top in ((0.1, 1.0), (0.3, 1.0), (0.25, 5.0), (0.7, 2.0), (0.05, 20.0), (1 / 3, 1.0), (0.4, 1.0)):
        assert metzler._axis_length(step, top) == len(metzler._axis(step, top)), (step, top)
