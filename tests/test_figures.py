"""The figures part of ``python -m benchmarks``: every PNG of the gallery exists, is a real picture,
names the seed figure it regenerates, and its caption's numbers agree with the design.

The gallery is read from one ``python -m benchmarks --quick`` run (the session fixture
``bench_out``); seed values are cited with their document and section.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from benchmarks.common import ROOT

#: The whole file reads one `python -m benchmarks --quick` run (about two minutes): slow tier.
pytestmark = pytest.mark.slow

#: Every caption number is printed to this many decimals (or significant digits) of the run.
CAPTION_DECIMALS = 4
#: Identified parameters against seed 002 Table 4 (simulated records, docs/references.md: "under 1 %").
TABLE4_MATCH = 0.01
#: Smallest sensible picture [pixels] and file [bytes]; a blank or clipped figure is smaller.
MIN_SHAPE = (300, 500)
MIN_BYTES = 20_000

#: Figures the gallery must hold (file stem -> seed figure named in its "Regenerates" line).
REQUIRED = {
    "ip02-cost-grid": "Figure 8",
    "ip02-switched-vs-single": "Figure 9",
    "ip02-identification": "Figures 5 and 6",
    "furuta-region-of-attraction": "Figures 5.2-5.5",
    "furuta-pfl": "Figure 4.4",
    "furuta-lqr-appendix-c": "Figures 5.18-5.22",
    "rwp-pid-pulse": "Figures 8 and 10",
    "rwp-pid-drift": "Table 4",
    "rwp-place-pulse": "Figures 9 and 10",
}


def _sections(out: Path) -> dict[str, str]:
    """figures.md split into its sections, keyed by the PNG stem each one shows."""
    text = (out / "figures.md").read_text()
    out_ = {}
    for sec in text.split("\n## ")[1:]:
        m = re.search(r"!\[[^\]]*\]\(figures/([\w.-]+)\.png\)", sec)
        assert m, f"section without an image: {sec[:80]!r}"
        assert m.group(1) not in out_, f"{m.group(1)} shown twice"
        out_[m.group(1)] = sec
    return out_


def _measured(section: str) -> str:
    m = re.search(r"\*Measured in this run:\* (.+)", section)
    assert m, f"no measured line in {section[:80]!r}"
    return m.group(1)


def _number(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in {text!r}"
    return float(m.group(1))


@pytest.fixture(scope="module")
def sections(bench_out) -> dict[str, str]:
    return _sections(bench_out)


def test_gallery_lists_every_png_written(bench_out, sections):
    on_disk = {p.stem for p in (bench_out / "figures").glob("*.png")}
    assert set(sections) == on_disk
    assert set(REQUIRED) <= set(sections)
    table = (bench_out / "figures.md").read_text().split("\n## ")[0]
    for name in sections:
        assert f"(figures/{name}.png)" in table, f"{name} missing from the index table"


def test_every_png_is_a_nonblank_picture(bench_out, sections):
    import matplotlib.image as mpimg

    for name in sections:
        path = bench_out / "figures" / f"{name}.png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert path.stat().st_size >= MIN_BYTES, f"{name}: {path.stat().st_size} bytes"
        img = mpimg.imread(path)
        assert img.shape[0] >= MIN_SHAPE[0] and img.shape[1] >= MIN_SHAPE[1], f"{name}: {img.shape}"
        rgb = img[..., :3]
        assert float(rgb.std()) > 0.02, f"{name} is nearly constant"
        inked = np.mean(rgb.min(axis=-1) < 0.9)      # pixels that are not (nearly) white
        assert 0.02 < inked < 0.9, f"{name}: {inked:.1%} of the pixels drawn"


def test_every_figure_names_the_seed_figure_it_regenerates(sections):
    for name, sec in sections.items():
        title = sec.splitlines()[0]
        assert re.match(r"seed 00[023] (Table|Figures?) ", title), title
        regen = re.search(r"\*Regenerates:\* (.+?)\. \*From:\* (.+)", sec)
        assert regen, name
        assert re.search(r"seed 00[023] .*(Figure|Table)", regen.group(1)), regen.group(1)
        for spec in re.findall(r"`(plants/[\w.-]+\.toml)`", regen.group(2)):
            assert (ROOT / spec).is_file(), spec
        if name in REQUIRED:
            assert REQUIRED[name] in regen.group(1), (name, regen.group(1))


def test_figure_8_caption_is_the_seed_optimum(sections):
    """Seed 002 section 3.3: guaranteed cost 0.0619 at (p, q) = (0, 0); best single mode 0.0802, eq. (79)."""
    m = _measured(sections["ip02-cost-grid"])
    assert _number(r"best guaranteed cost (\d\.\d+)", m) == pytest.approx(0.0619, abs=0.5 * 10**-CAPTION_DECIMALS)
    assert re.search(r"at \(p, q\) = \(0, 0\)", m), m
    assert _number(r"best single-mode H2 cost (\d\.\d+)", m) == pytest.approx(0.0802, abs=0.5e-4)
    below, points = (int(v) for v in re.search(r"(\d+) of (\d+) grid points", m).groups())
    assert points == 121 and 0 < below < points          # an 11 x 11 grid (step 0.1), seed 002 section 3.3


def test_figure_9_caption_costs(sections):
    """Seed 002 (78)-(79): single-mode costs 0.1074, 0.0802; the switched cost is under its guarantee."""
    m = _measured(sections["ip02-switched-vs-single"])
    sw = _number(r"switched cost (\d\.\d+)", m)
    g = _number(r"under the guarantee (\d\.\d+)", m)
    assert g == pytest.approx(0.0619, abs=0.5e-4)
    assert 0 < sw <= g
    assert _number(r"mode 1 (?:alone|own LQR) (\d\.\d+)", m) == pytest.approx(0.1074, abs=0.5e-4)
    assert _number(r"mode 2 (?:alone|own LQR) (\d\.\d+)", m) == pytest.approx(0.0802, abs=0.5e-4)
    assert _number(r"(\d+) switches", m) > 0             # the rule chatters (README)


def test_identification_caption_numbers(sections):
    """The printed parameters are ``synth identify``'s, and within 1 % of seed 002 Table 4."""
    from benchmarks.common import identified

    m = _measured(sections["ip02-identification"])
    par = identified()["parameters"]
    table4 = {"A_eq": 1.2923, "B_eq": 7.22, "M_eq": 1.2739, "B_p": 0.00084, "J_p": 0.0066}
    for k, fmt in (("A_eq", ".4f"), ("B_eq", ".4f"), ("M_eq", ".4f"), ("B_p", ".3g"), ("J_p", ".4g")):
        assert f"{k} {par[k]:{fmt}}" in m, (k, m)
        assert par[k] == pytest.approx(table4[k], rel=TABLE4_MATCH), k
    assert _number(r"to (\d\.\d+) \(seed 003", m) < 0.4          # Theil's H, seed 003 eq. (29)


def test_region_of_attraction_caption(sections):
    """Seed 000 section 5.2.1 claims 30 deg; the model gives 9 deg (K(theta_u) changes sign at 9.17 deg,
    docs/furuta-control.md); the appendix-C LQR 39 deg, its certified x'Px set 26.5 deg (README)."""
    m = _measured(sections["furuta-region-of-attraction"])
    assert _number(r"SIDA-PBC holds \|theta_u\(0\)\| <= (\d+) deg", m) == 9
    assert _number(r"appendix-C LQR <= (\d+) deg", m) == 39
    assert _number(r"reach (\d+\.\d) deg", m) == pytest.approx(8.9, abs=0.05)
    assert _number(r"and (\d+\.\d) deg \(x'Px\)", m) == pytest.approx(26.5, abs=0.05)


def test_sida_pbc_starts_caption(sections):
    """Inside the 9-degree region SIDA-PBC converges; from the thesis' pi/12 and pi/6 it falls."""
    m = _measured(sections["furuta-sida-pbc-starts"])
    assert re.search(r"from 9 deg the loop is converged", m), m
    for start in ("pi/12", "pi/6"):
        assert re.search(rf"from {re.escape(start)} = \d+ deg it falls after", m), (start, m)


def test_pfl_caption(sections):
    """Seed 000 section 4.3: the arm obeys the PD (poles -2 +- j sqrt 6): after 10 s it is ~e^-20 of its start."""
    m = _measured(sections["furuta-pfl"])
    assert _number(r"theta_a\(t_f\) / theta_a\(0\) = ([\d.e+-]+)", m) < 1e-6
    assert _number(r"up to (\d+) deg", m) > 90             # the free pendulum falls and swings (Figure 4.4)


def test_lqr_caption_gain_is_c11(sections):
    """Seed 000 (C.11): K = [-0.85, -1.45, 17.33, 2.29] (computed [-0.8485, -1.4512, 17.3252, 2.2973])."""
    from synth.analysis.furuta_roa import APPENDIX_C_K

    m = _measured(sections["furuta-lqr-appendix-c"])
    K = [float(v) for v in re.search(r"K = \[([^\]]+)\]", m).group(1).split(",")]
    assert K == pytest.approx(np.round(APPENDIX_C_K.ravel(), 2).tolist(), abs=1e-9)
    assert "converged" in m


def test_pid_drift_caption(sections):
    """Table 4's PID leaves the wheel speed unregulated; the pendulum falls several seconds in (docs/pid.md)."""
    m = _measured(sections["rwp-pid-drift"])
    t_fall = _number(r"falls \(\|Theta\| = pi/2\) after (\d+\.\d+) s", m)
    assert 5.0 < t_fall < 10.0
    assert _number(r"limit from (\d+\.\d+) s", m) < t_fall


@pytest.mark.parametrize("name, spec, late_from", [("rwp-pid-pulse", "rwp-pid-implemented", 2.2),
                                                    ("rwp-place-pulse", "rwp-place", 1.8)])
def test_pulse_captions_agree_with_the_pulse_test(sections, name, spec, late_from):
    """The first excursion and late error printed equal :func:`synth.analysis.reaction_wheel.pulse_test` on the
    design (the seed-003 section 5.1 test, as ``synth verify`` runs it) to the printed digits."""
    from benchmarks.common import solved
    from synth.analysis.reaction_wheel import pulse_test
    from synth.checks.rebuild import rebuild
    from synth.controllers.reaction_wheel_pid import ReactionWheelPID

    art = solved(spec).artifact
    rb = rebuild(art)
    if art["method"] == "pid":
        ctrl = ReactionWheelPID.from_dict(art["controller"], period=rb.time.period)
    else:
        ctrl = rb.controller
    res = pulse_test(rb.plant, ctrl, saturation=12.0, late_from=late_from)
    m = _measured(sections[name])
    assert f"first excursion {res.first_peak:.{CAPTION_DECIMALS}f} rad" in m, (res.first_peak, m)
    assert f"max |Theta| from {late_from:g} s {res.late_error:.1e} rad" in m, (res.late_error, m)


def test_plot_runs_draws_overlaid_runs(tmp_path):
    """:func:`synth.plot.plot_runs` on two short closed loops writes a nonblank picture."""
    import matplotlib.image as mpimg

    from synth.controllers.state_feedback import StateFeedback
    from synth.linear import LinearModel
    from synth.plot import Panel, plot_runs
    from synth.simulate import simulate

    model = LinearModel(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]))
    runs = {f"K{k}": simulate(model, StateFeedback(np.array([[k, 2.0]])), np.array([1.0, 0.0]), t_final=5.0)
            for k in (1.0, 4.0)}
    path = plot_runs(runs, [Panel("x", ("x", 0), refs=((0.0, "target"),)), Panel("u", ("u", 0))],
                     tmp_path / "runs.png", title="two runs", xlim=(0.0, 4.0))
    img = mpimg.imread(path)
    assert img.shape[0] > 200 and float(img[..., :3].std()) > 0.02
