"""Checks of the three built-in nonlinear plants against their seeds.

Seeds: 002 (IP02 cart-pole, eqs. (10)-(20), (47), Tables 1 and 4), 000 (Furuta
pendulum, eqs. (3.30)-(3.62), (C.5)-(C.6), Tables 3.1-3.2), 003 (reaction
wheel, eqs. (9)-(28), Table 2).  ``docs/references.md`` records the
seeds' typos these tests take as given.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.plants import PLANTS, CartPole, Furuta, ReactionWheel, build_plant
from synth.plants.base import Plant
from synth.plants.cartpole import motor_equivalents

#: Analytic vs central-difference Jacobians (h = 1e-6: truncation ~1e-12, round-off ~1e-10).
JACOBIAN_RTOL = 1e-6
#: Eqs. (19)-(20) with Table 4 vs eq. (47) of seed 002 (docs/references.md: "about 1.3 %").
PRINTED_47_RTOL = 0.013
#: Absolute slack for the smallest entry of (47), A_44 = -0.0311 (derived -0.0321).
PRINTED_47_ATOL = 1.1e-3
#: Open-loop poles of the reaction wheel as stated in docs/references.md (two decimals).
RW_POLE_ATOL = 0.01

ALL_SETS = [(cls, name) for cls in (CartPole, Furuta, ReactionWheel) for name in cls.PARAM_SETS]


def _set_id(item: tuple[type[Plant], str]) -> str:
    return f"{item[0].NAME}-{item[1]}"


def _random_points(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded states: angles and positions in [-pi, pi], rates in [-5, 5], input in [-12, 12] V."""
    rng = np.random.default_rng(seed)
    pts = []
    for _ in range(n):
        x = np.concatenate([rng.uniform(-math.pi, math.pi, 2), rng.uniform(-5.0, 5.0, 2)])
        pts.append((x, rng.uniform(-12.0, 12.0, 1)))
    return pts


def _as_state(plant: Plant, pos: np.ndarray) -> np.ndarray:
    """Reorder ``[p1, p2, v1, v2]`` into the plant's state order."""
    if isinstance(plant, CartPole):
        return pos
    return pos[[0, 2, 1, 3]]


def _assert_jacobians(plant: Plant, x: np.ndarray, u: np.ndarray) -> None:
    A, B = plant.jacobians(x, u)
    An, Bn = plant.numerical_jacobians(x, u)
    scale = max(1.0, np.abs(An).max(), np.abs(Bn).max())
    np.testing.assert_allclose(A, An, rtol=JACOBIAN_RTOL, atol=JACOBIAN_RTOL * scale)
    np.testing.assert_allclose(B, Bn, rtol=JACOBIAN_RTOL, atol=JACOBIAN_RTOL * scale)


# -- shared properties of every plant ------------------------------------------------------


def test_registry_names() -> None:
    """The registry of ``synth.plants`` uses the spec names of docs/spec.md (the fixed part of the spec format)."""
    assert set(PLANTS) == {"cartpole", "furuta", "reaction_wheel"}
    assert isinstance(build_plant("furuta"), Furuta)


@pytest.mark.parametrize("item", ALL_SETS, ids=_set_id)
def test_jacobians_at_equilibrium(item: tuple[type[Plant], str]) -> None:
    """Analytic Jacobians equal central differences at the design point."""
    plant = item[0].from_params(item[1])
    _assert_jacobians(plant, *plant.equilibrium())


@pytest.mark.parametrize("item", ALL_SETS, ids=_set_id)
def test_jacobians_at_random_states(item: tuple[type[Plant], str]) -> None:
    """Analytic Jacobians equal central differences at seeded random states and inputs."""
    plant = item[0].from_params(item[1])
    for pos, u in _random_points(8, seed=20240611):
        _assert_jacobians(plant, _as_state(plant, pos), u)


def test_jacobians_reaction_wheel_rest_point() -> None:
    """Seed 003 eq. (12): the exact Jacobian at the rest point includes the friction slope."""
    plant = ReactionWheel()
    _assert_jacobians(plant, *plant.rest_equilibrium())


@pytest.mark.parametrize("cls", [CartPole, Furuta], ids=lambda c: c.NAME)
def test_equilibrium_is_equilibrium(cls: type[Plant]) -> None:
    """Upright at rest with zero input is an exact equilibrium (seed 002 (15)-(16), 000 (3.55))."""
    for name in cls.PARAM_SETS:
        plant = cls.from_params(name)
        x, u = plant.equilibrium()
        assert np.array_equal(plant.dynamics(x, u), np.zeros(4))


@pytest.mark.parametrize("item", ALL_SETS, ids=_set_id)
def test_linearize_is_labelled_continuous_model(item: tuple[type[Plant], str]) -> None:
    """``linearize()`` is a continuous-time LinearModel with the plant's state and input names."""
    cls, name = item
    lm = cls.from_params(name).linearize()
    assert isinstance(lm, LinearModel)
    assert lm.period is None and not lm.is_discrete
    assert lm.A.shape == (4, 4) and lm.B.shape == (4, 1)
    assert lm.state_names == cls.STATE_NAMES
    assert lm.input_names == cls.INPUT_NAMES
    assert len(cls.ANGLE_STATES) == 1


@pytest.mark.parametrize("item", ALL_SETS, ids=_set_id)
def test_dynamics_input_forms_and_vectorized(item: tuple[type[Plant], str]) -> None:
    """``dynamics`` takes a scalar or length-1 input, and (4, k) states (vectorized solve_ivp)."""
    plant = item[0].from_params(item[1])
    pts = _random_points(5, seed=7)
    X = np.column_stack([_as_state(plant, p) for p, _ in pts])
    U = np.column_stack([u for _, u in pts])
    batch = plant.dynamics(X, U)
    assert batch.shape == (4, 5)
    for k, (p, u) in enumerate(pts):
        x = _as_state(plant, p)
        one = plant.dynamics(x, u)
        assert one.shape == (4,)
        np.testing.assert_allclose(one, plant.dynamics(x, float(u[0])), rtol=0, atol=0)
        np.testing.assert_allclose(batch[:, k], one, rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("cls", [CartPole, Furuta, ReactionWheel], ids=lambda c: c.NAME)
def test_param_set_errors(cls: type[Plant]) -> None:
    """``from_params`` rejects an unknown set, an unknown key and non-finite values (SpecError)."""
    with pytest.raises(ArgumentError, match="unknown parameter set"):
        cls.from_params("no-such-set")
    with pytest.raises(ArgumentError, match="unknown parameter"):
        cls.from_params(None, {"no_such_param": 1.0})
    field = dataclasses.fields(cls)[0].name
    for bad in (float("nan"), float("inf"), True, "1.0"):
        with pytest.raises(ArgumentError):
            cls.from_params(None, {field: bad})
    with pytest.raises(ArgumentError, match=f"{field} > 0"):
        cls.from_params(None, {field: -1.0})
    plant = cls.from_params(None, {field: 1.5})
    assert getattr(plant, field) == 1.5
    assert plant.params()[field] == 1.5
    assert cls() == cls.from_params(cls.DEFAULT_SET)


# -- cart-pole, seed 002 ----------------------------------------------------------------


def _eq19_20(p: CartPole) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (19)-(20) of seed 002, written out independently of the plant code."""
    Jl = p.M_p * p.l_p**2 + p.J_p
    JT = p.M_eq * Jl + p.J_p * p.M_p
    A = (
        np.array(
            [
                [0, 0, JT, 0],
                [0, 0, 0, JT],
                [0, p.M_p**2 * p.l_p**2 * p.g, -p.B_eq * Jl, -p.B_p * p.M_p * p.l_p],
                [
                    0,
                    p.M_p * p.l_p * p.g * (p.M_eq + p.M_p),
                    -p.B_eq * p.M_p * p.l_p,
                    -p.B_p * (p.M_eq + p.M_p),
                ],
            ]
        )
        / JT
    )
    B = p.A_eq / JT * np.array([[0.0], [0.0], [Jl], [p.M_p * p.l_p]])
    return A, B


@pytest.mark.parametrize("name", list(CartPole.PARAM_SETS))
def test_cartpole_linearization_is_eq19_20(name: str) -> None:
    """Seed 002: the Jacobian of (15)-(16) at the origin is (19)-(20) (closed form, 1e-12)."""
    p = CartPole.from_params(name)
    A, B = _eq19_20(p)
    lm = p.linearize()
    np.testing.assert_allclose(lm.A, A, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(lm.B, B, rtol=1e-12, atol=1e-12)


def test_cartpole_eq47_within_printed_accuracy() -> None:
    """Seed 002 eq. (47) vs (19)-(20) on Table 4: agreement only to about 1.3 %.

    Measured: entries within 1.04 % except A_44 (-0.0321 vs -0.0311, 1.0e-3
    absolute); normwise 1.02 % (A) and 0.88 % (B).
    """
    p = CartPole.from_params("identified")
    lm, pm = p.linearize(), p.printed_model()
    np.testing.assert_array_equal(
        pm.A[2:], [[0, 1.2139, -5.4713, -0.0015], [0, 25.5963, -12.7038, -0.0311]]
    )
    np.testing.assert_array_equal(pm.B.ravel(), [0, 0, 0.9794, 2.2759])
    assert pm.state_names == CartPole.STATE_NAMES
    np.testing.assert_allclose(lm.A, pm.A, rtol=PRINTED_47_RTOL, atol=PRINTED_47_ATOL)
    np.testing.assert_allclose(lm.B, pm.B, rtol=PRINTED_47_RTOL, atol=PRINTED_47_ATOL)
    assert np.linalg.norm(lm.A - pm.A) <= PRINTED_47_RTOL * np.linalg.norm(pm.A)
    assert np.linalg.norm(lm.B - pm.B) <= PRINTED_47_RTOL * np.linalg.norm(pm.B)
    # ... but not to the 4 printed decimals: (47) is not (19)-(20) on Table 4 exactly
    assert np.abs(lm.A - pm.A).max() > 0.1


def test_motor_equivalents_hand_case() -> None:
    """Seed 002 eqs. (10)-(12) on round numbers, computed by hand.

    M_eq = 1 + 0.5*16*1e-6/1e-4 = 1.08; B_eq = 3 + 0.4*16*0.01*0.02/(1e-4*2) = 9.4;
    A_eq = 0.4*4*0.01/(0.01*2) = 0.8.
    """
    M_eq, B_eq, A_eq = motor_equivalents(
        M_c=1.0,
        J_m=1e-6,
        k_g=4.0,
        eta_g=0.5,
        eta_m=0.8,
        k_t=0.01,
        k_m=0.02,
        r_pm=0.01,
        R_m=2.0,
        B_c=3.0,
    )
    assert M_eq == pytest.approx(1.08, rel=1e-12)
    assert B_eq == pytest.approx(9.4, rel=1e-12)
    assert A_eq == pytest.approx(0.8, rel=1e-12)


def test_motor_equivalents_explain_table1() -> None:
    """Seed 002 Tables 1 and 4 "Fornecido" from (10), (12) with Quanser catalogue values.

    The motor data are not in the seed (Quanser IP02/SRV02 manuals: M_c = 0.94 kg
    with the extra weight, J_m = 3.9e-7 kg m^2, k_g = 3.71, r_pm = 6.35e-3 m,
    k_t = k_m = 7.68e-3, R_m = 2.6, eta_g = 0.9, eta_m = 0.69).  Eq. (10) gives
    Table 1's M_eq = 1.0731 with eta_g = 1 and Table 4's 1.0598 with eta_g = 0.9;
    eq. (12) gives Table 1's A_eq = 1.0717.
    """
    common = {
        "M_c": 0.94,
        "J_m": 3.9e-7,
        "k_g": 3.71,
        "k_t": 7.68e-3,
        "k_m": 7.68e-3,
        "r_pm": 6.35e-3,
        "R_m": 2.6,
        "B_c": 0.0,
    }
    M1, _, _ = motor_equivalents(eta_g=1.0, eta_m=0.69, **common)
    M09, _, A09 = motor_equivalents(eta_g=0.9, eta_m=0.69, **common)
    assert M1 == pytest.approx(CartPole.PARAM_SETS["manufacturer"]["M_eq"], abs=5e-5)
    assert M09 == pytest.approx(1.0598, abs=5e-5)
    assert A09 == pytest.approx(CartPole.PARAM_SETS["manufacturer"]["A_eq"], abs=5e-5)


def test_cartpole_param_sets() -> None:
    """Seed 002 Tables 1 and 4; the default set is the identified one."""
    assert CartPole.DEFAULT_SET == "identified"
    ident = CartPole.from_params()
    assert (ident.A_eq, ident.B_eq, ident.M_eq, ident.B_p, ident.J_p) == (
        1.2923,
        7.22,
        1.2739,
        0.00084,
        0.0066,
    )
    man = CartPole.from_params("manufacturer")
    assert (man.A_eq, man.B_eq, man.M_eq, man.B_p, man.J_p) == (
        1.0717,
        5.4,
        1.0731,
        0.0024,
        0.00788,
    )
    assert man.M_p == ident.M_p == 0.209 and man.l_p == ident.l_p == 0.3302


# -- Furuta, seed 000 -------------------------------------------------------------------


def test_furuta_param_sets_differ_only_in_rotor_inertia() -> None:
    """Seed 000 Table 3.2: "table-literal" takes K_r^2 I_m of (3.31) literally (70^2 * 1.9e-3)."""
    q, lit = Furuta.PARAM_SETS["quanser"], Furuta.PARAM_SETS["table-literal"]
    assert {k for k in q if q[k] != lit[k]} == {"I_m_arm"}
    assert q["I_m_arm"] == 1.9e-3
    assert lit["I_m_arm"] == pytest.approx(9.31, rel=1e-12)
    assert Furuta.DEFAULT_SET == "quanser"


def test_furuta_mass_matrix_spd() -> None:
    """Seed 000 (3.30): M(q) is symmetric positive definite over a grid of pendulum angles."""
    for name in Furuta.PARAM_SETS:
        plant = Furuta.from_params(name)
        for tu in np.linspace(-math.pi, math.pi, 73):
            M = plant.mass_matrix(np.array([0.3, tu]))
            assert np.array_equal(M, M.T)
            assert np.linalg.eigvalsh(M).min() > 0


def test_furuta_skew_symmetry() -> None:
    """Seed 000 (3.49): N = dM/dt - 2 C(q, dq) is skew-symmetric, and dM/dt matches differences."""
    plant = Furuta()
    for pos, _ in _random_points(20, seed=3):
        q, dq = pos[:2], pos[2:]
        N = plant.mass_matrix_dot(q, dq) - 2.0 * plant.coriolis(q, dq)
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-15)
        h = 1e-6
        Md = (plant.mass_matrix(q + h * dq) - plant.mass_matrix(q - h * dq)) / (2 * h)
        np.testing.assert_allclose(plant.mass_matrix_dot(q, dq), Md, rtol=1e-7, atol=1e-12)


def test_furuta_dynamics_is_euler_lagrange() -> None:
    """Seed 000 (3.55): dynamics solves M q'' + C q' + F_v q' + G = tau with the helper methods."""
    plant = Furuta()
    for pos, u in _random_points(10, seed=5):
        x = _as_state(plant, pos)
        q, dq = x[[0, 2]], x[[1, 3]]
        qdd = plant.dynamics(x, u)[[1, 3]]
        lhs = (
            plant.mass_matrix(q) @ qdd
            + plant.coriolis(q, dq) @ dq
            + plant.friction(dq)
            + plant.gravity(q)
        )
        np.testing.assert_allclose(lhs, plant.motor_torque(u, dq), rtol=1e-12, atol=1e-12)
        h = 1e-6
        grad_U = [
            (plant.potential(q + h * e) - plant.potential(q - h * e)) / (2 * h) for e in np.eye(2)
        ]
        np.testing.assert_allclose(plant.gravity(q), grad_U, atol=1e-8)


@pytest.mark.parametrize("name", list(Furuta.PARAM_SETS))
def test_furuta_energy_balance(name: str) -> None:
    """Seed 000: dH/dt = -dq' (F_v + diag(K_m K_b K_r^2 / R_a, 0)) dq + dtheta_a (K_m K_r / R_a) v.

    The back-EMF damping acts on the actuated joint only (docs/references.md on (3.61)).
    """
    plant = Furuta.from_params(name)
    D = np.diag([plant.f_1 + plant.back_emf_damping, plant.f_2])
    for pos, u in _random_points(20, seed=11):
        x = _as_state(plant, pos)
        q, dq = x[[0, 2]], x[[1, 3]]
        qdd = plant.dynamics(x, u)[[1, 3]]
        dH = (
            dq @ plant.mass_matrix(q) @ qdd
            + 0.5 * dq @ plant.mass_matrix_dot(q, dq) @ dq
            + plant.gravity(q) @ dq
        )
        expected = -dq @ D @ dq + dq[0] * plant.motor_gain * u[0]
        assert dH == pytest.approx(expected, rel=1e-10, abs=1e-12)
        # and the time derivative of energy() along the flow, by central differences
        f = plant.dynamics(x, u)
        h = 1e-6
        dH_num = (plant.energy(x + h * f) - plant.energy(x - h * f)) / (2 * h)
        assert dH_num == pytest.approx(expected, rel=1e-6, abs=1e-9)


def test_furuta_unforced_energy_decreases_in_solve_ivp() -> None:
    """Seed 000: with v_a = 0 the energy never grows (integrated with solve_ivp, vectorized)."""
    plant = Furuta()
    sol = solve_ivp(
        lambda t, x: plant.dynamics(x, 0.0),
        (0.0, 2.0),
        [0.0, 0.0, 0.3, 0.0],
        rtol=1e-9,
        atol=1e-11,
        vectorized=True,
        dense_output=False,
        t_eval=np.linspace(0, 2, 41),
    )
    assert sol.success
    H = np.array([plant.energy(x) for x in sol.y.T])
    assert np.all(np.diff(H) <= 1e-9)
    assert H[-1] < H[0]


def _invariant(lm: LinearModel) -> float:
    """B_4 / (B_2 A_43 - B_4 A_23), equal to l_1 / g in the structure of (3.55) (docs/references.md)."""
    A, B = lm.A, lm.B[:, 0]
    return B[3] / (B[1] * A[3, 2] - B[3] * A[1, 2])


def test_furuta_linear_invariant_derived_vs_printed() -> None:
    """Seed 000 (C.5)-(C.6): B_4/(B_2 A_43 - B_4 A_23) is l_1/g = 0.0220 s^2; printed: 0.0191."""
    rng = np.random.default_rng(17)
    for name in Furuta.PARAM_SETS:
        base = Furuta.from_params(name)
        assert _invariant(base.linearize()) == pytest.approx(base.l_1 / base.g, rel=1e-12)
        # whatever the other parameters
        for _ in range(5):
            scaled = {
                k: v * rng.uniform(0.5, 2.0)
                for k, v in base.params().items()
                if k not in ("l_1", "g")
            }
            p = Furuta.from_params(name, scaled)
            assert _invariant(p.linearize()) == pytest.approx(p.l_1 / p.g, rel=1e-10)
    assert Furuta().l_1 / Furuta().g == pytest.approx(0.0220, abs=1e-4)
    assert _invariant(Furuta().printed_model()) == pytest.approx(0.0191, abs=1e-4)


def test_furuta_printed_model_shares_damping_ratios() -> None:
    """Seed 000 (C.5)-(C.6): A_22/B_2 = A_42/B_4 = -(k_d + f_1)/k_v holds for printed and derived.

    This is what the printed model agrees on: back-EMF damping on the arm joint
    only, with f_1 = 5e-3 (both ratios within 0.05 % of the derived -0.5611).
    """
    plant = Furuta()
    ratio = -(plant.back_emf_damping + plant.f_1) / plant.motor_gain
    for lm, rtol in ((plant.linearize(), 1e-12), (plant.printed_model(), 5e-4)):
        A, B = lm.A, lm.B[:, 0]
        assert A[1, 1] / B[1] == pytest.approx(ratio, rel=rtol)
        assert A[3, 1] / B[3] == pytest.approx(ratio, rel=rtol)
    pm = plant.printed_model()
    np.testing.assert_array_equal(pm.A[1], [0, -18.92, 33.92, -0.68])
    np.testing.assert_array_equal(pm.A[3], [0, -15.73, 71.78, -1.43])
    np.testing.assert_array_equal(pm.B.ravel(), [0, 33.71, 0, 28.03])
    # the derived model differs by far more than rounding
    assert np.abs(plant.linearize().A - pm.A).max() > 5.0


def test_furuta_one_unstable_pole() -> None:
    """Seed 000 fig. C.1: the upright open loop has one unstable pole (derived and printed)."""
    for lm in (Furuta().linearize(), Furuta().printed_model()):
        poles = lm.poles()
        assert np.sum(poles.real > 1e-9) == 1
        assert np.min(np.abs(poles)) < 1e-9


# -- reaction wheel, seed 003 -------------------------------------------------------------


def test_reaction_wheel_open_loop_poles() -> None:
    """Seed 003, (9)-(10) with (14)-(24), f_p neglected: poles near {4.64, -4.71, 0, -9.78}."""
    poles = np.sort(ReactionWheel().linearize().poles().real)
    np.testing.assert_allclose(poles, [-9.78, -4.71, 0.0, 4.64], atol=RW_POLE_ATOL)
    assert np.all(np.abs(ReactionWheel().linearize().poles().imag) < 1e-12)


def test_reaction_wheel_linearize_neglects_static_friction() -> None:
    """Seed 003 sections 3, 3.3: the linear model drops f_p of (12); jacobians() keeps its slope."""
    plant = ReactionWheel()
    lm = plant.linearize()
    A_exact, B_exact = plant.jacobians(*plant.equilibrium())
    slope = (plant.alpha1 + plant.alpha2) * plant.Omega / 2
    assert slope == pytest.approx(0.522, rel=1e-12)
    np.testing.assert_allclose(lm.B, B_exact, rtol=0, atol=0)
    diff = A_exact - lm.A
    expected = np.zeros((4, 4))
    expected[1, 1] = -slope / plant.J
    np.testing.assert_allclose(diff, expected, rtol=1e-14, atol=1e-15)
    no_friction = ReactionWheel.from_params(None, {"alpha1": 0.0, "alpha2": 0.0})
    np.testing.assert_allclose(
        no_friction.jacobians(*no_friction.equilibrium())[0], lm.A, rtol=0, atol=0
    )


def test_reaction_wheel_rest_equilibrium() -> None:
    """Seed 003 eq. (12): f_p(0) = -0.02 N m shifts the upright rest point to about -1.5 mrad."""
    plant = ReactionWheel()
    assert plant.static_friction(0.0) == pytest.approx(-0.02, abs=1e-15)
    x, u = plant.rest_equilibrium()
    assert x[0] == pytest.approx(-1.502e-3, abs=1e-6)
    np.testing.assert_allclose(plant.dynamics(x, u), 0.0, atol=1e-15)
    # the design point leaves exactly -f_p(0)/J on the pendulum
    r = plant.dynamics(*plant.equilibrium())
    np.testing.assert_allclose(r, [0.0, 0.02 / plant.J, 0.0, 0.0], rtol=1e-12, atol=1e-15)
    sym = ReactionWheel.from_params(None, {"alpha1": 0.2, "alpha2": 0.2})
    assert np.array_equal(sym.dynamics(*sym.equilibrium()), np.zeros(4))


def test_reaction_wheel_friction_limits() -> None:
    """Seed 003 eq. (12): f_p tends to alpha1 for large positive speed and -alpha2 for negative."""
    plant = ReactionWheel()
    assert plant.static_friction(50.0) == pytest.approx(plant.alpha1, abs=1e-12)
    assert plant.static_friction(-50.0) == pytest.approx(-plant.alpha2, abs=1e-12)


def test_reaction_wheel_printed_formulas_errors() -> None:
    """Seed 003 (26) and (28) as printed: (26) has a +8.36 wheel pole, (28) lacks 1/(J R_a) in B_2.

    ``printed_model()`` is None so that no caller gets them silently.
    """
    plant = ReactionWheel()
    assert plant.printed_model() is None
    lm = plant.linearize()
    f = plant.printed_formulas()
    assert f["(26)"].A[3, 3] == pytest.approx(8.36, abs=0.01)
    np.testing.assert_allclose(f["(26)"].B, lm.B, rtol=1e-15)
    np.testing.assert_allclose(f["(26)"].A[:3], lm.A[:3], rtol=1e-15)
    np.testing.assert_allclose(f["(28)"].A, lm.A, rtol=1e-15)
    assert f["(28)"].B[1, 0] == -plant.k_t
    assert lm.B[1, 0] == pytest.approx(-plant.k_t / (plant.J * plant.R_a), rel=1e-14)
    assert lm.B[1, 0] == pytest.approx(-0.1584, abs=1e-4)
