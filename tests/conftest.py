"""Shared fixtures: seeded random plants and spec helpers."""

from __future__ import annotations

import os
from pathlib import Path

# One BLAS thread, as `synth` sets it on the command line (synth.cli._one_blas_thread): the tests
# call synth.cli.main in this process, after numpy is imported, so it is set here, before.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np
import pytest
from hypothesis import settings

# Property tests replay a fixed set of examples by default (and in CI), so that the README's test
# command gives the same verdict on every machine and every run; SYNTH_EXPLORE=1 draws new examples
# (a developer looking for trouble: a failing draw is printed with its seed, to be kept as an example).
settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("explore", deadline=None, print_blob=True)
settings.load_profile("explore" if os.environ.get("SYNTH_EXPLORE") and not os.environ.get("CI") else "ci")

ROOT = Path(__file__).resolve().parent.parent


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False,
                     help="also run the slow tier (docs commands, the benchmarks smoke run, nonlinear sweeps)")


#: Tests of more than about a second of their own on two cores (measured, `--durations`) whose
#: ground another fast-tier test covers at a smaller size: the slow tier runs them (CI runs both
#: tiers). The fast tier is what a newcomer runs first and must stay well under 90 s on a loaded
#: two-core machine.
SECOND_TIER = (
    "tests/test_coupled_riccati.py::test_property_minimal_certified_and_not_below_sdp",
    "tests/test_coupled_riccati.py::test_common_plant_is_feasible_at_every_pi_by_newton_alone",
    "tests/test_network_specs.py::test_stored_references_are_the_library_s",
    "tests/test_network_specs.py::test_a_search_that_settles_on_a_worse_order_gives_way_to_the_best_order",
    "tests/test_network_specs.py::test_three_members_are_searched_by_default",
    "tests/test_network_specs.py::test_tampered_artifact_fails_its_row_without_a_traceback[guarantee",
    "tests/test_network_specs.py::test_tampered_artifact_fails_its_row_without_a_traceback[rollout",
    "tests/test_network_specs.py::test_tampered_artifact_fails_its_row_without_a_traceback[round",
    "tests/test_lm_h2_pipeline.py::test_random_plant_guarantee_holds_in_simulation[6-",
    "tests/test_lm_h2_pipeline.py::test_aircraft_pitch_fresh_artifact_passes_its_verify",
    "tests/test_lm_h2_pipeline.py::test_plot_command_draws_grid_and_trajectories",
    "tests/test_lm_h2.py::test_random_plants_riccati_and_sdp_agree[4-",
    "tests/test_lm_h2.py::test_ip02_continuous_riccati_and_sdp_agree",
    "tests/test_schedules.py::test_trio_reference_costs",
    "tests/test_pid.py::test_table3_pid_falls_in_the_pulse_test",
    "tests/test_switching_rule.py::test_random_three_mode_designs_keep_their_guarantee[2]",
    "tests/test_parallel.py::test_solve_with_an_unreachable_scheduler_is_one_line_and_writes_nothing",
    "tests/test_architecture.py::test_no_cycle_between_modules",
    "tests/test_architecture.py::test_no_private_name_crosses_a_module",
)


def pytest_collection_modifyitems(config, items):
    """The default run is the fast tier: tests marked ``slow`` (and those of :data:`SECOND_TIER`)
    are deselected unless ``--slow`` (or a ``-m`` expression that names them) asks for them."""
    for it in items:
        if it.nodeid.startswith(SECOND_TIER):
            it.add_marker(pytest.mark.slow)
    if config.getoption("--slow") or "slow" in (config.getoption("-m") or ""):
        return
    slow = [it for it in items if it.get_closest_marker("slow")]
    if slow:
        config.hook.pytest_deselected(items=slow)
        items[:] = [it for it in items if not it.get_closest_marker("slow")]
        config._synth_slow_deselected = len(slow)


def pytest_sessionfinish(session):
    """Under pytest-xdist each worker collects: hand its count of deselected slow tests to the controller."""
    out = getattr(session.config, "workeroutput", None)
    if out is not None:
        out["synth_slow_deselected"] = getattr(session.config, "_synth_slow_deselected", 0)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """pytest-xdist controller: every worker collects the same tests, so any one's count is the count."""
    n = getattr(node, "workeroutput", {}).get("synth_slow_deselected", 0)
    node.config._synth_slow_deselected = max(getattr(node.config, "_synth_slow_deselected", 0), n)


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    n = getattr(config, "_synth_slow_deselected", 0)
    if n:
        terminalreporter.write_line(f"fast tier: {n} slow tests not run (run them with --slow)")
PLANTS_DIR = ROOT / "plants"

#: Seed 002 eq. (47): the identified IP02 linear model (state [x_c, theta, dx_c, dtheta], input V_m).
IP02_A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [0, 1.2139, -5.4713, -0.0015], [0, 25.5963, -12.7038, -0.0311]])
IP02_B = np.array([[0], [0], [0.9794], [2.2759]])
#: Outputs of seed 002 section 3.3, recovered by inverting Theorem 2 on (68)-(69) (docs/references.md).
IP02_E1 = np.array([[10.0, -6, 0, 0], [0, 0, 0, 0]])
IP02_F1 = np.array([[0.0], [0.1]])
IP02_E2 = np.array([[10.0, -6, 0, 0], [0, 0, 1, 0]])
IP02_F2 = np.array([[0.0], [0.0]])
IP02_X0 = np.array([0, 4 * np.pi / 180, 0, 0])


def random_plant(rng: np.random.Generator, n: int, m: int) -> tuple[np.ndarray, np.ndarray]:
    """A random (A, B), controllable with probability one, with eigenvalues of moderate size."""
    A = rng.standard_normal((n, n))
    A = A / max(1.0, np.abs(np.linalg.eigvals(A)).max()) * rng.uniform(0.5, 2.0)
    B = rng.standard_normal((n, m))
    return A, B


def matrix_toml(M) -> str:
    M = np.atleast_2d(np.asarray(M, float))
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in M) + "]"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture
def write_spec(tmp_path):
    """Write spec text to a file and return its path."""

    def _write(text: str, name: str = "spec.toml") -> Path:
        p = tmp_path / name
        p.write_text(text)
        return p

    return _write


@pytest.fixture(scope="session")
def bench_out(tmp_path_factory) -> Path:
    """The output directory of one ``python -m benchmarks --quick`` run (shared by the tests).

    Runs the documented command once per session, as a subprocess from the repository root,
    into a temporary directory; tests of the reproduction report, the performance tables and
    the figures read what it wrote.
    """
    import subprocess
    import sys

    out = tmp_path_factory.mktemp("bench")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-m", "benchmarks", "--quick", "--jobs", "2", "--out", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    (out / "run.log").write_text(proc.stdout + "\n--- stderr ---\n" + proc.stderr)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return out
