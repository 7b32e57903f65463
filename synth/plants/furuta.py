"""Quanser rotary (Furuta) pendulum driven by a DC motor (seed 000, chapter 3).

Euler-Lagrange model (3.55) with the motor (3.56)-(3.60), armature inductance
neglected::

    M(q) q'' + C(q, q') q' + F_v q' + G(q) = tau(v_a, q'),
    tau = [k_v v_a - k_d theta_a', 0],   k_v = K_m K_r / R_a,   k_d = K_m K_b K_r^2 / R_a,

with ``q = [theta_a, theta_u]`` (arm angle, pendulum angle from upright),
``M`` of (3.30), ``C`` of (3.53), ``G`` of (3.44) with the potential
``U = m_2 r_2 g (1 + cos theta_u)`` of (3.38), and ``F_v`` of (3.62).

Two readings of the seed are corrected here (see ``docs/models.md``): the
back-EMF damping ``k_d`` acts on the actuated joint only (eq. (3.61) also adds
it to ``c_21``), and ``F_v`` is kept (eq. (3.61) drops it).
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from synth.linear import LinearModel
from synth.plants.base import Plant, check_fields, scalar_input

#: Tables 3.1, 3.2 and eq. (3.62) of seed 000; the rotor inertia 1.9e-3 of
#: Table 3.2 is read as already reflected to the arm (docs/references.md).
_QUANSER: dict[str, float] = {
    "l_1": 0.216,
    "r_1": 0.108,
    "m_1": 0.257,
    "r_2": 0.169,
    "m_2": 0.127,
    "I_1zz": 7.6e-4,
    "I_2zz": 1.4e-3,
    "I_m_arm": 1.9e-3,
    "K_m": 0.00767,
    "K_b": 0.00767,
    "R_a": 2.6,
    "K_r": 70.0,
    "f_1": 5e-3,
    "f_2": 1e-3,
    "g": 9.81,
}

#: The literal reading of (3.31): ``K_r^2 I_m`` with ``I_m`` of Table 3.2 (9.31 kg m^2).
_TABLE_LITERAL: dict[str, float] = {**_QUANSER, "I_m_arm": 70.0**2 * 1.9e-3}

#: Eqs. (C.5)-(C.6) of seed 000, as printed.
PRINTED_A_C5: tuple[tuple[float, ...], ...] = (
    (0.0, 1.0, 0.0, 0.0),
    (0.0, -18.92, 33.92, -0.68),
    (0.0, 0.0, 0.0, 1.0),
    (0.0, -15.73, 71.78, -1.43),
)
PRINTED_B_C6: tuple[tuple[float], ...] = ((0.0,), (33.71,), (0.0,), (28.03,))

_POSITIVE = ("l_1", "m_1", "r_2", "m_2", "I_2zz", "K_m", "R_a", "K_r", "g")
_NONNEGATIVE = ("r_1", "I_1zz", "I_m_arm", "K_b", "f_1", "f_2")


@dataclasses.dataclass(frozen=True)
class Furuta(Plant):
    """Quanser rotary inverted (Furuta) pendulum with DC motor, seed 000 eqs. (3.30)-(3.62).

    State ``x = [theta_a, dtheta_a, theta_u, dtheta_u]`` (arm angle [rad], its
    rate, pendulum angle from upright [rad], its rate), as in appendix C;
    input ``u = [v_a]``, armature voltage [V].

    Parameters
    ----------
    l_1 : float
        Arm length, motor axis to pendulum pivot [m]; Table 3.1 (0.216).
    r_1 : float
        Motor axis to arm centre of mass [m]; Table 3.1 (0.108).
    m_1 : float
        Arm mass [kg]; Table 3.1 (0.257).
    r_2 : float
        Pivot to pendulum centre of mass [m]; Table 3.1 (0.169).
    m_2 : float
        Pendulum mass [kg]; Table 3.1 (0.127).
    I_1zz : float
        Arm inertia about its centre of mass [kg m^2]; Table 3.1 (7.6e-4).
    I_2zz : float
        Pendulum inertia about its centre of mass [kg m^2]; Table 3.1 (1.4e-3).
    I_m_arm : float
        Rotor inertia reflected to the arm, the ``K_r^2 I_m1zz`` of (3.31)
        [kg m^2]; 1.9e-3 (Table 3.2's value, which is already reflected) in
        ``"quanser"``, 70^2 * 1.9e-3 = 9.31 in ``"table-literal"``.
    K_m : float
        Motor torque constant [N m / A]; Table 3.2 (0.00767).
    K_b : float
        Back-EMF constant [V s / rad]; Table 3.2 (0.00767).
    R_a : float
        Armature resistance [ohm]; Table 3.2 (2.6).
    K_r : float
        Total gear reduction [-]; Table 3.2 (70).
    f_1, f_2 : float
        Viscous friction of arm and pendulum joints [N m s / rad]; eq. (3.62)
        (5e-3, 1e-3).
    g : float
        Gravity [m / s^2] (9.81).

    Notes
    -----
    Table 3.1's pendulum length ``l_2 = 0.337`` m and Table 3.2's armature
    inductance ``L_a = 0.18`` mH do not enter the model (``L_a`` is neglected
    after (3.60), as in the seed).  ``I_1zz`` and ``I_2zz`` enter as in
    (3.30): ``b_11 = B + m_2 r_2^2 sin^2 theta_u`` with
    ``B = I_1zz + m_1 r_1^2 + m_2 l_1^2 + I_2zz + I_m_arm``.

    The helpers of the mechanical form (:meth:`mass_matrix`, :meth:`coriolis`,
    :meth:`gravity`, :meth:`friction`, :meth:`motor_torque`, ...) take
    ``q = [theta_a, theta_u]`` and ``dq = [dtheta_a, dtheta_u]`` (length-2
    arrays), so that ``M q'' + C dq + F_v dq + G = motor_torque(v, dq)``.
    """

    NAME: ClassVar[str] = "furuta"
    STATE_NAMES: ClassVar[tuple[str, ...]] = ("theta_a", "dtheta_a", "theta_u", "dtheta_u")
    INPUT_NAMES: ClassVar[tuple[str, ...]] = ("v_a",)
    STATE_UNITS: ClassVar[tuple[str, ...]] = ("rad", "rad/s", "rad", "rad/s")
    INPUT_UNITS: ClassVar[tuple[str, ...]] = ("V",)
    PARAM_SETS: ClassVar[dict[str, dict[str, float]]] = {
        "quanser": _QUANSER,
        "table-literal": _TABLE_LITERAL,
    }
    DEFAULT_SET: ClassVar[str] = "quanser"
    ANGLE_STATES: ClassVar[tuple[int, ...]] = (2,)

    l_1: float = _QUANSER["l_1"]
    r_1: float = _QUANSER["r_1"]
    m_1: float = _QUANSER["m_1"]
    r_2: float = _QUANSER["r_2"]
    m_2: float = _QUANSER["m_2"]
    I_1zz: float = _QUANSER["I_1zz"]
    I_2zz: float = _QUANSER["I_2zz"]
    I_m_arm: float = _QUANSER["I_m_arm"]
    K_m: float = _QUANSER["K_m"]
    K_b: float = _QUANSER["K_b"]
    R_a: float = _QUANSER["R_a"]
    K_r: float = _QUANSER["K_r"]
    f_1: float = _QUANSER["f_1"]
    f_2: float = _QUANSER["f_2"]
    g: float = _QUANSER["g"]

    def __post_init__(self) -> None:
        check_fields(self, _POSITIVE, _NONNEGATIVE)

    # -- lumped constants ----------------------------------------------------------------
    @property
    def inertia_B(self) -> float:
        """The constant ``B`` of (3.31) [kg m^2]: ``b_11 = B + m_2 r_2^2 sin^2 theta_u``."""
        return (
            self.I_1zz + self.m_1 * self.r_1**2 + self.m_2 * self.l_1**2 + self.I_2zz + self.I_m_arm
        )

    @property
    def pendulum_inertia(self) -> float:
        """``m_uu = I_2zz + m_2 r_2^2`` [kg m^2], entry (2, 2) of (3.30)."""
        return self.I_2zz + self.m_2 * self.r_2**2

    @property
    def coupling(self) -> float:
        """``m_2 r_2 l_1`` [kg m^2]; ``m_au = -m_2 r_2 l_1 cos theta_u``."""
        return self.m_2 * self.r_2 * self.l_1

    @property
    def motor_gain(self) -> float:
        """``k_v = K_m K_r / R_a`` [N m / V], torque per volt at standstill, (3.61)."""
        return self.K_m * self.K_r / self.R_a

    @property
    def back_emf_damping(self) -> float:
        """``k_d = K_m K_b K_r^2 / R_a`` [N m s / rad], on the actuated joint only."""
        return self.K_m * self.K_b * self.K_r**2 / self.R_a

    # -- mechanical 2-DOF form (q = [theta_a, theta_u]) ---------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix ``M(q)`` of (3.30), shape (2, 2), symmetric positive definite."""
        s, c = np.sin(q[1]), np.cos(q[1])
        p = self.m_2 * self.r_2**2
        m_au = -self.coupling * c
        return np.array([[self.inertia_B + p * s**2, m_au], [m_au, self.pendulum_inertia]])

    def mass_matrix_dot(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Time derivative ``dM/dt = (dM/dtheta_u) dtheta_u`` along ``(q, dq)``."""
        s, c = np.sin(q[1]), np.cos(q[1])
        p = self.m_2 * self.r_2**2
        dM = np.array([[2.0 * p * s * c, self.coupling * s], [self.coupling * s, 0.0]])
        return dM * dq[1]

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Coriolis/centrifugal matrix ``C(q, dq)`` of (3.53) (Christoffel symbols, (3.48)).

        With this choice ``dM/dt - 2 C`` is skew-symmetric, (3.49).
        """
        s, c = np.sin(q[1]), np.cos(q[1])
        psc = self.m_2 * self.r_2**2 * s * c
        return np.array(
            [
                [psc * dq[1], psc * dq[0] + self.coupling * s * dq[1]],
                [-psc * dq[0], 0.0],
            ]
        )

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``G(q) = dU/dq = [0, -m_2 r_2 g sin theta_u]``, (3.44)."""
        return np.array([0.0, -self.m_2 * self.r_2 * self.g * np.sin(q[1])])

    def potential(self, q: np.ndarray) -> float:
        """``U = m_2 r_2 g (1 + cos theta_u)`` [J], (3.38) without its constant motor term."""
        return float(self.m_2 * self.r_2 * self.g * (1.0 + np.cos(q[1])))

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """Viscous joint torques ``F_v dq`` of (3.54), (3.62)."""
        return np.array([self.f_1 * dq[0], self.f_2 * dq[1]])

    def motor_torque(self, v: np.ndarray | float, dq: np.ndarray) -> np.ndarray:
        """Motor torques on the joints, ``[k_v v - k_d dtheta_a, 0]``; (3.56)-(3.60), no ``L_a``."""
        v = float(scalar_input(v))
        return np.array([self.motor_gain * v - self.back_emf_damping * dq[0], 0.0])

    def energy(self, x: np.ndarray) -> float:
        """Total mechanical energy ``H = dq' M dq / 2 + U`` [J] at the state ``x``."""
        x = np.asarray(x, dtype=float)
        q, dq = x[[0, 2]], x[[1, 3]]
        return float(0.5 * dq @ self.mass_matrix(q) @ dq + self.potential(q))

    # -- model -------------------------------------------------------------------------
    def dynamics(self, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
        """Nonlinear vector field ``x' = f(x, u)`` of (3.55) with the motor model.

        Parameters
        ----------
        x : ndarray, shape (4,) or (4, k)
            State ``[theta_a, dtheta_a, theta_u, dtheta_u]`` (columns for a vectorized call).
        u : float or ndarray, shape (1,) or (1, k)
            Armature voltage ``v_a`` [V].

        Returns
        -------
        ndarray, shape like ``x``
            ``[dtheta_a, ddtheta_a, dtheta_u, ddtheta_u]``.
        """
        x = np.asarray(x, dtype=float)
        v = scalar_input(u)
        dta, tu, dtu = x[1], x[2], x[3]
        s, c = np.sin(tu), np.cos(tu)
        p = self.m_2 * self.r_2**2
        a = self.coupling
        m11 = self.inertia_B + p * s**2
        m12 = -a * c
        m22 = self.pendulum_inertia
        # right-hand side tau - C dq - F_v dq - G, written out so that it vectorizes
        h1 = (
            self.motor_gain * v
            - (self.back_emf_damping + self.f_1) * dta
            - 2.0 * p * s * c * dta * dtu
            - a * s * dtu**2
        )
        h2 = -self.f_2 * dtu + p * s * c * dta**2 + self.m_2 * self.r_2 * self.g * s
        det = m11 * m22 - m12**2
        dda = (m22 * h1 - m12 * h2) / det
        ddu = (m11 * h2 - m12 * h1) / det
        return np.stack(np.broadcast_arrays(dta, dda, dtu, ddu))

    def equilibrium(self) -> tuple[np.ndarray, np.ndarray]:
        """Pendulum upright, arm at rest at ``theta_a = 0``, zero voltage."""
        return np.zeros(4), np.zeros(1)

    def jacobians(self, x: np.ndarray, u: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Analytic ``(df/dx, df/du)`` of :meth:`dynamics` at ``(x, u)``.

        With ``M(theta_u) q'' = h(x, u)``, ``d q''/dz = M^{-1} (dh/dz - (dM/dz) q'')``;
        only ``theta_u`` enters ``M``.
        """
        x = np.asarray(x, dtype=float).reshape(4)
        dta, tu, dtu = x[1], x[2], x[3]
        s, c = np.sin(tu), np.cos(tu)
        p = self.m_2 * self.r_2**2
        a = self.coupling
        mrg = self.m_2 * self.r_2 * self.g
        q = np.array([x[0], tu])
        M = self.mass_matrix(q)
        qdd = self.dynamics(x, u)[[1, 3]]
        c2 = c**2 - s**2
        dM_dtu = np.array([[2.0 * p * s * c, a * s], [a * s, 0.0]])
        dh = np.zeros((2, 4))  # columns: d/d theta_a, dtheta_a, theta_u, dtheta_u
        dh[:, 1] = [
            -(self.back_emf_damping + self.f_1) - 2.0 * p * s * c * dtu,
            2.0 * p * s * c * dta,
        ]
        dh[:, 2] = [-2.0 * p * c2 * dta * dtu - a * c * dtu**2, p * c2 * dta**2 + mrg * c]
        dh[:, 2] -= dM_dtu @ qdd
        dh[:, 3] = [-2.0 * p * s * c * dta - 2.0 * a * s * dtu, -self.f_2]
        Minv = np.linalg.inv(M)
        A = np.zeros((4, 4))
        A[0, 1] = A[2, 3] = 1.0
        A[[1, 3], :] = Minv @ dh
        B = np.zeros((4, 1))
        B[[1, 3], 0] = Minv @ np.array([self.motor_gain, 0.0])
        return A, B

    def printed_model(self) -> LinearModel:
        """Eqs. (C.5)-(C.6) of seed 000 exactly as printed.

        They follow from no reading of Tables 3.1-3.2 (``docs/models.md``
        quantifies the difference from :meth:`linearize`); they do not depend
        on this instance's parameters.
        """
        return LinearModel(
            np.array(PRINTED_A_C5), np.array(PRINTED_B_C6), None, self.STATE_NAMES, self.INPUT_NAMES
        )
