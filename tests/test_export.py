"""synth export (issue 18 section 1): the C99 code of every state-feedback, switched and network law
of the shipped specs compiles with -Wall -Wextra -Werror -pedantic and, driven with the states of the
law's own closed loop (1000 samples), returns the simulator's inputs to 1e-12 relative and its modes
(while the state is above the floor where the argmin rule is rounding); the MATLAB file holds the law."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import PLANTS_DIR

from synth import tolerances
from synth.cli import main
from synth.export import c_source, float_deviation, reference_run

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc or clang) on this machine")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
#: Inputs of the compiled double law against the simulator's, relative to the largest input.
INPUT_RTOL = 1e-12

DRIVER = """#include <stdio.h>
#include "{p}.h"
int main(void) {{
    {p}_state s;
    {p}_real x[{P}_NX], u[{P}_NU];
    int k, i;
    {p}_init(&s);
    for (;;) {{
        for (i = 0; i < {P}_NX; ++i) {{
            double v;
            if (scanf("%lf", &v) != 1) return 0;
            x[i] = ({p}_real)v;
        }}
        k = {p}_step(&s, x, u);
        printf("%d", k);
        for (i = 0; i < {P}_NU; ++i) printf(" %.17g", (double)u[i]);
        printf("\\n");
    }}
}}
"""


def _spec(name: str, tmp_path: Path) -> Path:
    """A shipped spec, its sweeps left out and its grid coarsened (the law's form is what counts);
    ``NAME+hysteresis``: with the switching rule with memory."""
    name, _, rule = name.partition("+")
    text = (PLANTS_DIR / name).read_text()
    if rule:
        text = text.replace('method = "lm-h2"', 'method = "lm-h2"\nswitching = "hysteresis"\nhysteresis = 1.0')
    if "[analysis]" in text:
        text = text[:text.index("[analysis]")]
    text = text.replace("step = 0.1\n", "step = 0.5\n")
    path = tmp_path / name
    path.write_text(text + ("\n[simulation]\nrandom_initial_states = 0\n" if "[simulation]" not in text else ""))
    return path


def _compiled(art: dict, folder: Path, real: str = "double") -> Path:
    code = c_source(art, prefix="law", real=real)
    code.write(folder)
    (folder / "main.c").write_text(DRIVER.format(p="law", P="LAW"))
    exe = folder / "law"
    subprocess.run([CC, *FLAGS, "-o", str(exe), str(folder / "main.c"), str(folder / "law.c")], check=True,
                   capture_output=True, text=True)
    return exe


def _drive(exe: Path, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    text = "\n".join(" ".join(f"{v:.17g}" for v in x) for x in X) + "\n"
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True).stdout.split("\n")
    rows = [list(map(float, line.split())) for line in out if line.strip()]
    return np.array([int(r[0]) for r in rows]), np.array([r[1:] for r in rows])


LAWS = ["cartpole-lqr.toml", "furuta-lqr.toml", "reaction-wheel-lqr.toml", "furuta-lqr-appendix-c.toml",
        "double-integrator-lqr-sampled.toml", "rwp-place.toml", "ip02-networked-h2.toml", "ip02-continuous-h2.toml",
        "switched-double-integrator.toml", "switched-unstable-modes.toml", "ip02-networked-h2.toml+hysteresis",
        pytest.param("ip02-pair-network.toml", marks=pytest.mark.slow),
        pytest.param("ip02-wheel-network.toml", marks=pytest.mark.slow),
        pytest.param("ip02-trio-network.toml", marks=pytest.mark.slow)]


@needs_cc
@pytest.mark.parametrize("name", LAWS)
def test_the_compiled_law_is_the_simulated_law(name, tmp_path):
    out = tmp_path / "a.json"
    assert main(["solve", str(_spec(name, tmp_path)), "--out", str(out), "-q", "--jobs", "1"]) == 0
    art = json.loads(out.read_text())
    X, U, S = reference_run(art)
    assert len(X) >= 1000
    modes, inputs = _drive(_compiled(art, tmp_path), X)
    if U.size:  # a plant without input (the switching rule alone) returns a placeholder 0
        scale = max(float(np.abs(U).max()), 1e-300)
        assert np.abs(inputs - U.reshape(inputs.shape)).max() <= INPUT_RTOL * scale
    dev = np.linalg.norm(X - _x_eq(art), axis=1)
    above = dev > tolerances.MODE_FLOOR * dev[0]  # below it the argmin of the quadratic forms is rounding
    assert above.sum() >= 2 and np.array_equal(modes[above], S[above]), name  # a deadbeat loop: 2 samples


def _x_eq(art: dict) -> np.ndarray:
    from synth.checks.network import rebuild_artifact

    return np.asarray(rebuild_artifact(art).x_eq, float)


@needs_cc
def test_the_float_build_deviates_as_reported(tmp_path):
    out = tmp_path / "a.json"
    assert main(["solve", str(_spec("ip02-networked-h2.toml", tmp_path)), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    X, U, _ = reference_run(art)
    _, inputs = _drive(_compiled(art, tmp_path, real="float"), X)
    measured = np.abs(inputs - U.reshape(inputs.shape)).max() / np.abs(U).max()
    reported = float_deviation(art)["input"]
    assert 1e-9 < measured < 1e-5 and 1e-9 < reported < 1e-5  # single precision, not double, not broken


def test_export_command_writes_c_and_mat_and_refuses_other_laws(tmp_path, capsys):
    import scipy.io

    out = tmp_path / "a.json"
    assert main(["solve", str(_spec("ip02-networked-h2.toml", tmp_path)), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    mat = tmp_path / "law.mat"
    assert main(["export", str(out), "--c", str(tmp_path), "--mat", str(mat)]) == 0
    header = (tmp_path / "ip02_networked_h2.h").read_text()
    assert "SHA-256" in header and f"{art['costs']['guaranteed']!r}" in header
    m = scipy.io.loadmat(str(mat))
    np.testing.assert_array_equal(m["K"][:, :, 1], np.asarray(art["controller"]["gains"][1]))
    np.testing.assert_array_equal(m["P"][:, :, 0], np.asarray(art["controller"]["lyapunov"][0]))
    np.testing.assert_array_equal(m["Pi"], np.asarray(art["controller"]["metzler"]))
    # every constant of the C source reads back exactly (17 significant digits)
    src = (tmp_path / "ip02_networked_h2.c").read_text()
    K = src[src.index("K[") :].split("{", 1)[1].split("}", 1)[0]
    np.testing.assert_array_equal(np.array([float(v) for v in K.split(",")]),
                                  np.asarray(art["controller"]["gains"], float).ravel())
    capsys.readouterr()
    pid = tmp_path / "pid.json"
    assert main(["solve", str(PLANTS_DIR / "rwp-pid-wheel-integral.toml"), "--out", str(pid), "-q"]) in (0, 1)
    assert main(["export", str(pid), "--c", str(tmp_path)]) == 2
    assert "does not export" in capsys.readouterr().err


def test_the_generated_header_says_what_it_means_without_schema_hints(tmp_path):
    """Newcomer pass (issue 19): the header said "(null: continuous time)" and "null where the method has
    none"; it says the time base and the guarantee in words."""
    out = tmp_path / "c.json"
    assert main(["solve", str(PLANTS_DIR / "cartpole-lqr.toml"), "--out", str(out), "-q"]) == 0
    art = json.loads(out.read_text())
    head = c_source(art).header
    assert "continuous time (no sampling period)" in head and "null" not in head.split("*/")[0]
    assert f"guaranteed cost {art['costs']['guaranteed']!r}" in head
