"""The two-loop discrete PID of seed 003 (eqs. (30)-(36)) and its comparison with pole placement.

Seed 003, sections 4-5: two PIDs at T_s = 0.01 s, trapezoidal integral (31)-(32), backward
difference (33) with the first-order filter (34) (corrected: y_f[k] = (1 - l) y_f[k-1] + l y_d[k],
l = T_s / (T_f + T_s), T_f = 0.05 s), anti-windup (35)-(36); Tables 3 (designed) and 4
(implemented) gains; the tests of section 5.1 (a 10 V, 0.1 s voltage pulse at rest, a start
0.086 rad away).  Findings checked here are the project's corrections of seed 003
(docs/references.md) and docs/pid.md.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from conftest import PLANTS_DIR

from benchmarks.pid_comparison import (
    PLACEMENT_POLES,
    TABLE3_PLACEMENT_K,
    comparison_table,
    placement_design,
    render_markdown,
)
from synth.analysis.reaction_wheel import (
    SETTLING_BAND,
    offset_test,
    offset_voltage_bound,
    pulse,
    pulse_test,
)
from synth.controllers.reaction_wheel_pid import (
    TABLE3_PENDULUM,
    TABLE3_WHEEL,
    TABLE4_PENDULUM,
    TABLE4_WHEEL,
    FilteredDifference,
    PIDGains,
    PIDLoop,
    ReactionWheelPID,
)
from synth.controllers.state_feedback import StateFeedback
from synth.errors import ArgumentError, SpecError
from synth.plants.reaction_wheel import ReactionWheel
from synth.sampling import discretize
from synth.simulate import simulate
from synth.spec import load_spec
from synth.synthesis.pid import closed_loop_matrix, linear_closed_loop

TS = 0.01


@pytest.fixture(scope="module")
def plant() -> ReactionWheel:
    return ReactionWheel.from_params("table2")


@pytest.fixture(scope="module")
def table3() -> ReactionWheelPID:
    return ReactionWheelPID.from_tables(TABLE3_PENDULUM, TABLE3_WHEEL)


@pytest.fixture(scope="module")
def table4() -> ReactionWheelPID:
    return ReactionWheelPID.from_tables(TABLE4_PENDULUM, TABLE4_WHEEL)


# -- difference equations (32)-(36) --------------------------------------------------------------
def test_loop_difference_equations_against_hand_computed_sequence():
    """(32) with trapezoid, backward difference (33) and filter (34), l = 0.01 / (0.04 + 0.01) = 0.2.

    Kp = 2, Ki = 10, Kd = 0.5, e = 1, 3, 2, 0 after e[-1] = 0; by hand:
    y_d = 100, 200, -100, -200;  y_f = 20, 56, 24.8, -20.16;  Ti = 0.05, 0.25, 0.5, 0.6;
    C = 2 e + 0.5 y_f + Ti = 12.05, 34.25, 16.9, -9.48.
    """
    loop = PIDLoop(PIDGains(2.0, 10.0, 0.5), TS, 0.04)
    loop.reset(0.0)
    got = [loop.step(e) for e in (1.0, 3.0, 2.0, 0.0)]
    assert got == pytest.approx([12.05, 34.25, 16.9, -9.48], rel=1e-12, abs=1e-12)
    assert loop.integral == pytest.approx(0.6)
    assert loop.derivative.value == pytest.approx(-20.16)


def test_filter_zero_time_constant_is_the_backward_difference():
    """T_f = 0 gives l = 1: (34) reduces to (33)."""
    f = FilteredDifference(TS, 0.0)
    f.reset(0.5)
    assert [f.step(u) for u in (0.5, 0.52, 0.51)] == pytest.approx([0.0, 2.0, -1.0])


def test_controller_sums_the_loops_and_estimates_wheel_speed_from_its_angle():
    """V = C1 + C2; e1 = measured Theta (state 0), e2 = (33)-(34) of the measured Theta_r (state 2).

    C1 = Theta (Kp1 = 1), C2 = 2 e2, l = 0.2; wheel angle 0, 0.01, 0.03 -> y_d = 0, 1, 2 ->
    e2 = 0, 0.2, 0.56.  The measured rates (states 1, 3) are ignored, as on the rig.
    """
    pid = ReactionWheelPID(PIDGains(1.0, 0.0, 0.0), PIDGains(2.0, 0.0, 0.0), period=TS, filter_time=0.04)
    c = pid.controller()
    c.reset(np.zeros(4))
    got = [c.step(np.array([th, 99.0, r, -99.0]))[0] for th, r in ((0.1, 0.0), (0.2, 0.01), (-0.1, 0.03))]
    assert got == pytest.approx([0.1, 0.2 + 0.4, -0.1 + 1.12])


def test_reset_gives_no_derivative_kick():
    """reset(dx0) sets e[-1] to the first measurement, so a start off upright gives V = Kp1 Theta0."""
    pid = ReactionWheelPID.from_tables((10.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    c = pid.controller()
    x0 = np.array([0.086, 0.0, 0.3, 0.0])
    c.reset(x0)
    assert c.step(x0)[0] == pytest.approx(0.86)


def test_antiwindup_bounds_the_integrator_under_saturation():
    """(35)-(36) with C_s = sat(V) - V: under a held error the integrator stops where
    Ki T_s e = -2 k_b T_s C_s, i.e. C_s = -Ki e / (2 k_b); without k_b it grows without bound."""
    e, Ki, sat = 0.1, 10.0, 1.0
    finals = {}
    for kb in (0.0, 50.0):
        pid = ReactionWheelPID.from_tables((1.0, Ki, 0.0), (0.0, 0.0, 0.0), antiwindup=kb, saturation=sat)
        c = pid.controller()
        c.reset(np.array([e, 0, 0, 0]))
        out = [c.step(np.array([e, 0, 0, 0]))[0] for _ in range(400)]
        assert max(abs(v) for v in out) <= sat
        finals[kb] = c.pendulum.integral
    assert finals[0.0] == pytest.approx(Ki * TS * e * 400, rel=1e-9)  # 4.0: no bound
    # equilibrium of (36): V = sat + Ki e / (2 k_b) = 1.01, Ti = V - Kp e = 0.91
    assert finals[50.0] == pytest.approx(1.0 + Ki * e / (2 * 50.0) - e, rel=1e-6)
    assert finals[50.0] < 0.25 * finals[0.0]


def test_antiwindup_inactive_without_integral_action():
    """By (31) Ti_i = 0 when Ki_i = 0: (36) leaves a PD loop without a state."""
    pid = ReactionWheelPID.from_tables((100.0, 0.0, 0.0), (0.0, 0.0, 0.0), antiwindup=10.0, saturation=1.0)
    c = pid.controller()
    c.reset(np.zeros(4))
    for _ in range(50):
        c.step(np.array([0.5, 0, 0, 0]))
    assert c.pendulum.integral == 0.0 and c.wheel.integral == 0.0


# -- the linear certificate ----------------------------------------------------------------------
def test_closed_loop_matrix_matches_a_linear_simulation(plant, table4):
    """M of closed_loop_matrix propagates the ZOH plant + controller exactly as the simulator does
    (continuous linear plant integrated by the ODE solver, controller stepped once per sample)."""
    lin = plant.linearize()
    M = closed_loop_matrix(lin, table4)
    x0 = np.array([0.02, -0.1, 0.3, 1.0])
    c = table4.controller()
    traj = simulate(lin, c, x0, t_final=1.0, period=TS, points_per_period=1)
    xi = np.concatenate([x0, [x0[0], 0.0, x0[2], 0.0, 0.0]])  # e1[-1], f1, r[-1], e2, Ti (reset state)
    states = [xi[:4]]
    for _ in range(100):
        xi = M @ xi
        states.append(xi[:4])
    np.testing.assert_allclose(traj.x[:101], np.array(states), rtol=1e-6, atol=1e-8)


def test_table3_pid_is_unstable(plant, table3):
    """Table 3 (designed) gains: the pair z = 1.0289 +- 0.0253j (s = 2.88 +- 2.46j) lies outside."""
    z = linear_closed_loop(plant.linearize(), table3)
    assert np.abs(z).max() > 1.02
    assert np.min(np.abs(z - complex(1.02888, 0.02528))) < 1e-4
    s = np.log(z[0]) / TS
    assert s.real == pytest.approx(2.88, abs=0.01) and abs(s.imag) == pytest.approx(2.46, abs=0.01)


def test_table4_pid_holds_the_pendulum_but_not_the_wheel_speed(plant, table4):
    """Table 4 (implemented): every eigenvalue inside the unit circle except a double z = 1 with a
    single eigenvector (a Jordan block): the wheel angle (structural: only its differences are
    measured) and the wheel speed, which no loop regulates (Ki2 = 0 and the integral on Theta
    holds any constant wheel speed, with Ti_1 supplying its voltage).  The pendulum pair is
    z = 0.9741 +- 0.1334j (s = -1.70 +- 13.61j)."""
    lin = plant.linearize()
    M = closed_loop_matrix(lin, table4)
    z = linear_closed_loop(lin, table4)
    at_one = np.abs(z - 1.0) < 1e-6
    assert at_one.sum() == 2
    assert np.abs(z[~at_one]).max() < 0.99
    N = M.shape[0]
    assert np.linalg.matrix_rank(M - np.eye(N), tol=1e-9) == N - 1      # one eigenvector only
    assert np.min(np.abs(z - complex(0.974061, 0.133406))) < 1e-5
    # without the structural wheel-angle mode, the wheel speed is still at z = 1
    zr = linear_closed_loop(lin, table4, include_wheel_angle=False)
    assert np.sum(np.abs(zr - 1.0) < 1e-6) == 1
    # a constant wheel speed w with Ti = w (B_eq' / gain - Kp2) and Theta = 0 is held forever
    w = 2.0
    xi = np.zeros(N)
    xi[3] = w                                              # dTheta_r
    xi[4 + 2], xi[4 + 3] = -w * TS, w                      # r[-1], e2[-1]
    xi[4 + 4] = w * (plant.wheel_damping / plant.voltage_gain - TABLE4_WHEEL[0])   # Ti
    nxt = M @ xi
    assert nxt[3] == pytest.approx(w, rel=1e-9) and abs(nxt[0]) < 1e-12


def test_stable_iff_trajectories_decay(plant, table3, table4):
    """Long linear simulations agree with the certificate: Table 3 grows at the rate of its outer
    pair; Table 4 keeps the wheel speed it was given; with an integral on the wheel speed
    (Ki2 = 0.5, our variant) every eigenvalue but the wheel angle's is inside and all decays."""
    lin = plant.linearize()
    x0 = np.array([0.01, 0.0, 0.0, 1.0])
    variant = ReactionWheelPID.from_tables(TABLE4_PENDULUM, (0.5, 0.5, 0.0))
    zv = linear_closed_loop(lin, variant, include_wheel_angle=False)
    assert np.abs(zv).max() < 0.999
    for pid, stable in ((table3, False), (table4, None), (variant, True)):
        M = closed_loop_matrix(lin, pid)
        xi = np.zeros(M.shape[0])
        xi[:4] = x0
        xi[4] = x0[0]
        xi[4 + (2 if pid.pendulum.Kd else 1)] = x0[2]     # r[-1]
        traj = [xi]
        for _ in range(6000):                       # 60 s
            xi = M @ xi
            traj.append(xi)
        X = np.array(traj)
        reg = np.abs(X[:, [0, 1, 3]])               # pendulum angle, rates (wheel angle excluded)
        if stable is False:
            assert reg[-1].max() > 1e6
        elif stable is True:
            assert reg[-1].max() < 1e-3 * reg.max()
        else:                                       # marginal: the wheel speed neither grows nor decays
            assert abs(X[-1, 3]) > 0.1 * abs(x0[3]) and abs(X[-1, 3]) < 10 * abs(x0[3])
            assert abs(X[-1, 0]) < 1e-6


def test_table3_printed_placement_gains_leave_the_model_unstable(plant):
    """Table 3's K = [-387.18, -80.93, 0, -1.513] (u = -K x, eq. (37)): A - B K has eigenvalues
    {0, 3.37 +- 7.65j, -4.67} (sampled: |z| = 1.035), not the stated -6.72 +- 12.9j."""
    lin = plant.linearize()
    K = np.array([TABLE3_PLACEMENT_K])
    s = np.linalg.eigvals(lin.A - lin.B @ K)
    assert s.real.max() == pytest.approx(3.37, abs=0.01)
    d = discretize(lin, TS)
    assert np.abs(np.linalg.eigvals(d.A - d.B @ K)).max() == pytest.approx(1.035, abs=1e-3)
    assert np.min(np.abs(s - complex(-6.72, 12.9))) > 5


def test_placement_design_places_the_poles(plant):
    K = placement_design(plant).K
    d = discretize(plant.linearize(), TS)
    s = np.log(np.linalg.eigvals(d.A - d.B @ K).astype(complex)) / TS
    for p in PLACEMENT_POLES:
        assert np.min(np.abs(s - p)) < 1e-6


# -- the seed's tests on the nonlinear model -----------------------------------------------------
@pytest.mark.slow
def test_table4_pulse_test_matches_the_seed_then_drifts(plant, table4):
    """10 V, 0.1 s pulse at upright, +-12 V.  Seed 003 section 5.1: excursion -0.0069 rad, error
    within 0.0003 rad from 2.2 s.  Model: first excursion -0.0060 rad (13 % smaller; tolerance 20 %
    for an identified model with Theil H 0.09-0.21 and a pulse polarity/start the seed does not
    fix), |Theta| < 0.0003 rad from 2.2 s.  Then the wheel speed drifts (friction bias of eq. (12)
    balanced by a steadily accelerating wheel) until the voltage saturates and it falls."""
    r = pulse_test(plant, table4.with_saturation(12.0), saturation=12.0, t_final=10.0)
    assert r.first_peak < 0 and abs(r.first_peak - (-0.0069)) <= 0.2 * 0.0069
    assert r.late_error < SETTLING_BAND
    assert r.settling_time is not None and r.settling_time < 2.2
    assert r.fell and 5.0 < r.t_end < 10.0
    assert r.max_voltage == pytest.approx(12.0)


def test_table3_pid_falls_in_the_pulse_test(plant, table3):
    r = pulse_test(plant, table3.with_saturation(12.0), saturation=12.0, t_final=5.0)
    assert r.fell and r.t_end < 5.0


@pytest.mark.slow  # a nonlinear pulse experiment (3 s)
def test_placement_holds_the_pulse(plant):
    """Poles {-6.72 +- 12.9j, -10, -1} at +-12 V: held; first excursion -0.0040 rad (the seed's
    placement, with other gains, 0.0035 rad); it settles at the friction-shifted rest -1.5 mrad."""
    r = pulse_test(plant, placement_design(plant), saturation=12.0, t_final=5.0, late_from=1.8)
    assert not r.fell
    assert r.first_peak == pytest.approx(-0.0040, abs=0.0005)
    assert r.settling_time is not None and r.settling_time < 1.8
    rest = plant.rest_equilibrium()[0][0]
    assert r.final_error == pytest.approx(rest, abs=1e-4)


def test_offset_start_needs_more_than_12_volts(plant):
    """At +-12 V the 0.086 rad start falls for every controller (docs/references.md): returning needs
    int e^(-lambda t) tau dt = -J mu theta0 = 0.247 N m s, and the wheel torque gives at most
    J_eq w_max with w_max = (eta k_t / R_a) V / (B_eq + eta^2 k_t k_e / R_a) (eq. (24)), so
    V >= 25.0 V (20.2 V counting the Coulomb friction of (12) as help).  The placement design
    falls at 12 V and at 50 V, needs 51 V (peak 258 V unsaturated); at 60 V it holds, with
    error 0.0014 rad after 5 s (seed: 0.0006 rad)."""
    assert offset_voltage_bound(plant) == pytest.approx(25.0, abs=0.05)
    assert offset_voltage_bound(plant, friction=True) == pytest.approx(20.2, abs=0.05)
    assert offset_voltage_bound(plant, theta0=0.0) == 0.0
    K = placement_design(plant)
    r12 = offset_test(plant, K, saturation=12.0, t_final=3.0)
    assert r12.fell and r12.max_voltage == pytest.approx(12.0)
    held = offset_test(plant, K, saturation=60.0, t_final=6.0)
    assert not held.fell
    assert held.late_error < 0.002


def test_test_results_for_a_controller_that_falls_at_once(plant):
    """Table 3's printed K falls in the pulse test: no settling time, nan late error."""
    r = pulse_test(plant, StateFeedback(np.array([TABLE3_PLACEMENT_K])), saturation=12.0, t_final=3.0)
    assert r.fell and r.settling_time is None and math.isnan(r.late_error)


def test_pulse_shape():
    d = pulse(10.0, 0.1, start=0.5)
    assert d(0.49)[0] == 0.0 and d(0.5)[0] == 10.0 and d(0.599)[0] == 10.0 and d(0.6)[0] == 0.0


def test_markdown_renderer():
    row = {"controller": "X", "test": "pulse", "saturation": 12.0, "peak_error": -0.006, "first_peak": -0.006,
           "settling_time": None, "final_error": 0.0, "late_error": float("nan"), "late_from": 2.2,
           "fell": True, "t_end": 7.39, "max_voltage": 12.0, "seed": "s"}
    md = render_markdown([row])
    assert md.count("\n") == 2 and "yes (7.39 s)" in md and "| - |" in md


# -- specs and validation --------------------------------------------------------------------------
@pytest.mark.parametrize("name, pend, wheel", [("rwp-pid-designed.toml", TABLE3_PENDULUM, TABLE3_WHEEL),
                                               ("rwp-pid-implemented.toml", TABLE4_PENDULUM, TABLE4_WHEEL)])
def test_shipped_specs_hold_the_tables(name, pend, wheel):
    raw = tomllib.loads((PLANTS_DIR / name).read_text())
    assert raw["design"]["method"] == "pid" and raw["plant"]["model"] == "reaction_wheel"
    spec = load_spec(PLANTS_DIR / name)
    assert spec.design.pendulum == pend and spec.design.wheel == wheel
    assert spec.period == 0.01 and spec.design.filter_time == 0.05 and spec.design.saturation == 12.0
    assert spec.design.antiwindup in (None, 0.0)


@pytest.mark.parametrize("kw, argument", [
    ({"period": 0.0}, "period"),
    ({"period": -0.01}, "period"),
    ({"period": float("nan")}, "period"),
    ({"filter_time": -0.05}, "filter_time"),
    ({"antiwindup": -1.0}, "antiwindup"),
    ({"saturation": 0.0}, "saturation"),
])
def test_bad_design_raises_argument_error(kw, argument):
    """The law names its Python argument; the spec layer maps it to the key (next test)."""
    with pytest.raises(ArgumentError) as err:
        ReactionWheelPID(PIDGains(1, 0, 0), PIDGains(0, 0, 0), **kw)
    assert err.value.argument == argument


_PID_SPEC = """
[plant]
model = "reaction_wheel"
[sampling]
period = 0.01
[design]
method = "pid"
{extra}
[design.pendulum]
{pendulum}
[design.wheel]
Kp = 0
Ki = 0
Kd = 0
"""


@pytest.mark.parametrize("extra, pendulum, key", [
    ("", "Kp = 1\nKi = 0\nKd = 'x'", "design.pendulum.Kd"),
    ("", "Kp = 1\nKi = inf\nKd = 0", "design.pendulum.Ki"),
    ("", "Kp = 1\nKi = 0", "design.pendulum.Kd"),
    ("filter_time = -0.05", "Kp = 1\nKi = 0\nKd = 0", "design.filter_time"),
    ("saturation = 0.0", "Kp = 1\nKi = 0\nKd = 0", "design.saturation"),
])
def test_bad_gains_raise_spec_error_naming_the_key(extra, pendulum, key):
    from synth.pipeline import solve_spec
    from synth.spec import parse_spec

    with pytest.raises(SpecError) as err:
        solve_spec(parse_spec(_PID_SPEC.format(extra=extra, pendulum=pendulum)))
    assert err.value.key == key
    with pytest.raises(ArgumentError) as err:
        PIDGains(1.0, float("inf"), 0.0)
    assert err.value.argument == "Ki"


@pytest.mark.slow
def test_comparison_table_rows(plant):
    """Four controllers x (pulse at 12 V, 0.086 rad start at 12 V and at 60 V); short horizon."""
    rows = comparison_table(plant, t_final=2.0)
    assert len(rows) == 12
    assert [r["controller"] for r in rows[::3]] == ["Table 3 PID", "Table 4 PID", "placement",
                                                    "Table 3 placement K"]
    by = {(r["controller"], r["test"], r["saturation"]): r for r in rows}
    assert not by[("placement", "pulse", 12.0)]["fell"]
    assert all(by[(c, "offset", 12.0)]["fell"] for c in ("Table 3 PID", "Table 4 PID", "placement",
                                                          "Table 3 placement K"))
    assert "-0.0069" in by[("Table 4 PID", "pulse", 12.0)]["seed"]
    assert render_markdown(rows).count("\n") == 13
