"""Quanser IP02 cart-pole driven by a DC motor (seed 002, section 2.2).

The cart equation (9) with the motor and gearbox lumped into ``M_eq``,
``B_eq`` and ``A_eq`` (eqs. (10)-(12)), coupled to the pendulum (13)-(14),
gives the nonlinear model (15)-(16)::

    (M_p + M_eq) x_c'' + B_eq x_c' - M_p l_p cos(theta) theta''
        + M_p l_p sin(theta) theta'^2 = A_eq V_m
    (M_p l_p^2 + J_p) theta'' + B_p theta' - M_p l_p cos(theta) x_c''
        - M_p l_p g sin(theta) = 0

with ``theta = 0`` upright (the pendulum's centre of mass sits at
``(x_c - l_p sin(theta), l_p cos(theta))``).  Its Jacobian at the origin is
eqs. (19)-(20).
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from synth.linear import LinearModel
from synth.plants.base import Plant, check_fields, scalar_input

#: Table 1 of seed 002 ("valores teoricos fornecidos pelo fabricante").
_MANUFACTURER: dict[str, float] = {
    "M_p": 0.209,
    "l_p": 0.3302,
    "B_p": 0.0024,
    "J_p": 0.00788,
    "A_eq": 1.0717,
    # Table 4's "Fornecido" column prints 1.0598 instead; Table 1 is used.
    "M_eq": 1.0731,
    "B_eq": 5.4,
    "g": 9.81,
}

#: Table 4 of seed 002, "Identificado" column (M_p and l_p are measured, Table 1).
_IDENTIFIED: dict[str, float] = {
    "M_p": 0.209,
    "l_p": 0.3302,
    "B_p": 0.00084,
    "J_p": 0.0066,
    "A_eq": 1.2923,
    "M_eq": 1.2739,
    "B_eq": 7.22,
    "g": 9.81,
}

#: Eq. (47) of seed 002, as printed (Table 4 values put into (19)-(20)).
PRINTED_A_47: tuple[tuple[float, ...], ...] = (
    (0.0, 0.0, 1.0, 0.0),
    (0.0, 0.0, 0.0, 1.0),
    (0.0, 1.2139, -5.4713, -0.0015),
    (0.0, 25.5963, -12.7038, -0.0311),
)
PRINTED_B_47: tuple[tuple[float], ...] = ((0.0,), (0.0,), (0.9794,), (2.2759,))

_POSITIVE = ("M_p", "l_p", "J_p", "M_eq", "g")
_NONNEGATIVE = ("B_p", "B_eq")


def motor_equivalents(
    *,
    M_c: float,
    J_m: float,
    k_g: float,
    eta_g: float,
    eta_m: float,
    k_t: float,
    k_m: float,
    r_pm: float,
    R_m: float,
    B_c: float,
) -> tuple[float, float, float]:
    """Equivalent mass, damping and voltage gain of cart, gearbox and motor.

    Implements eqs. (10)-(12) of seed 002 (armature inductance neglected, eq. (2))::

        M_eq = M_c + eta_g k_g^2 J_m / r_pm^2
        B_eq = B_c + eta_g eta_m k_g^2 k_t k_m / (r_pm^2 R_m)
        A_eq = eta_g eta_m k_g k_t / (r_pm R_m)

    Parameters
    ----------
    M_c : float
        Cart mass [kg].
    J_m : float
        Motor rotor inertia [kg m^2].
    k_g : float
        Gearbox ratio [-].
    eta_g, eta_m : float
        Gearbox and motor efficiencies [-].
    k_t : float
        Motor torque constant [N m / A].
    k_m : float
        Back-EMF constant [V s / rad].
    r_pm : float
        Motor pinion radius [m].
    R_m : float
        Armature resistance [ohm].
    B_c : float
        Cart viscous friction [N s / m].

    Returns
    -------
    M_eq : float
        Equivalent mass [kg], eq. (10).
    B_eq : float
        Equivalent viscous friction [N s / m], eq. (11).
    A_eq : float
        Force per volt [N / V], eq. (12).
    """
    M_eq = M_c + eta_g * k_g**2 * J_m / r_pm**2
    B_eq = B_c + eta_g * eta_m * k_g**2 * k_t * k_m / (r_pm**2 * R_m)
    A_eq = eta_g * eta_m * k_g * k_t / (r_pm * R_m)
    return float(M_eq), float(B_eq), float(A_eq)


@dataclasses.dataclass(frozen=True)
class CartPole(Plant):
    """Quanser IP02 cart-pole with DC motor, seed 002 eqs. (15)-(16).

    State ``x = [x_c, theta, dx_c, dtheta]`` (cart position [m], pendulum angle
    from upright [rad], and their rates); input ``u = [V_m]``, motor voltage [V].

    Parameters
    ----------
    M_p : float
        Pendulum mass [kg]; Table 1 (0.209).
    l_p : float
        Pivot to pendulum centre of mass [m]; Table 1 (0.3302).
    J_p : float
        Pendulum inertia about its centre of mass [kg m^2]; Table 1 (0.00788),
        Table 4 identified (0.0066).
    B_p : float
        Pendulum viscous friction [N m s / rad]; Table 1 (0.0024), Table 4 (0.00084).
    M_eq : float
        Equivalent cart mass, eq. (10) [kg]; Table 1 (1.0731), Table 4 (1.2739).
    B_eq : float
        Equivalent cart viscous friction incl. back-EMF, eq. (11) [N s / m];
        Table 1 (5.4), Table 4 (7.22).
    A_eq : float
        Force per volt, eq. (12) [N / V]; Table 1 (1.0717), Table 4 (1.2923).
    g : float
        Gravity [m / s^2] (9.81).

    Notes
    -----
    Parameter sets: ``"manufacturer"`` (Table 1) and ``"identified"``
    (Table 4, the default; ``M_p``, ``l_p`` from Table 1).  Table 4's
    "Fornecido" column gives ``M_eq = 1.0598`` where Table 1 gives 1.0731; the
    set follows Table 1.  Table 1's ``B_eq = 5.4`` appears to be the cart's own
    viscous coefficient without the back-EMF term of (11) (``docs/models.md``);
    it is kept as printed.  :func:`motor_equivalents` evaluates (10)-(12).
    """

    NAME: ClassVar[str] = "cartpole"
    STATE_NAMES: ClassVar[tuple[str, ...]] = ("x_c", "theta", "dx_c", "dtheta")
    INPUT_NAMES: ClassVar[tuple[str, ...]] = ("V_m",)
    STATE_UNITS: ClassVar[tuple[str, ...]] = ("m", "rad", "m/s", "rad/s")
    INPUT_UNITS: ClassVar[tuple[str, ...]] = ("V",)
    PARAM_SETS: ClassVar[dict[str, dict[str, float]]] = {
        "manufacturer": _MANUFACTURER,
        "identified": _IDENTIFIED,
    }
    DEFAULT_SET: ClassVar[str] = "identified"
    ANGLE_STATES: ClassVar[tuple[int, ...]] = (1,)

    M_p: float = _IDENTIFIED["M_p"]
    l_p: float = _IDENTIFIED["l_p"]
    J_p: float = _IDENTIFIED["J_p"]
    B_p: float = _IDENTIFIED["B_p"]
    M_eq: float = _IDENTIFIED["M_eq"]
    B_eq: float = _IDENTIFIED["B_eq"]
    A_eq: float = _IDENTIFIED["A_eq"]
    g: float = _IDENTIFIED["g"]

    def __post_init__(self) -> None:
        check_fields(self, _POSITIVE, _NONNEGATIVE)

    # -- model -------------------------------------------------------------------------
    def dynamics(self, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
        """Nonlinear vector field of eqs. (15)-(16).

        Parameters
        ----------
        x : ndarray, shape (4,) or (4, k)
            State ``[x_c, theta, dx_c, dtheta]`` (columns for a vectorized call).
        u : float or ndarray, shape (1,) or (1, k)
            Motor voltage ``V_m`` [V].

        Returns
        -------
        ndarray, shape like ``x``
            ``[dx_c, dtheta, ddx_c, ddtheta]``.
        """
        x = np.asarray(x, dtype=float)
        v = scalar_input(u)
        one = x.ndim == 1 and np.ndim(v) == 0  # one state, what an integrator asks many times:
        if one:                                # Python floats (numpy scalars cost 10x per operation)
            _, theta, dxc, dth = x.tolist()
            v = float(v)
            s, c = math.sin(theta), math.cos(theta)
        else:
            theta, dxc, dth = x[1], x[2], x[3]
            s, c = np.sin(theta), np.cos(theta)
        ml = self.M_p * self.l_p
        m11 = self.M_p + self.M_eq
        m12 = -ml * c
        m22 = self.J_p + self.M_p * self.l_p**2
        f1 = self.A_eq * v - self.B_eq * dxc - ml * s * dth**2
        f2 = -self.B_p * dth + ml * self.g * s
        det = m11 * m22 - m12**2
        ddx = (m22 * f1 - m12 * f2) / det
        ddth = (m11 * f2 - m12 * f1) / det
        if one:
            return np.array([dxc, dth, ddx, ddth])
        return np.stack(np.broadcast_arrays(dxc, dth, ddx, ddth))

    def equilibrium(self) -> tuple[np.ndarray, np.ndarray]:
        """The upright pendulum over a cart at rest at ``x_c = 0``, zero voltage."""
        return np.zeros(4), np.zeros(1)

    def jacobians(self, x: np.ndarray, u: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Analytic ``(df/dx, df/du)`` of :meth:`dynamics` at ``(x, u)``.

        With ``M(theta) q'' = F(x, u)``, ``d q''/dz = M^{-1} (dF/dz - dM/dz q'')``.
        At the origin this is eqs. (19)-(20).
        """
        x = np.asarray(x, dtype=float).reshape(4)
        theta, dth = x[1], x[3]
        s, c = np.sin(theta), np.cos(theta)
        ml = self.M_p * self.l_p
        M = np.array(
            [[self.M_p + self.M_eq, -ml * c], [-ml * c, self.J_p + self.M_p * self.l_p**2]]
        )
        qdd = self.dynamics(x, u)[2:]
        dM_dth = np.array([[0.0, ml * s], [ml * s, 0.0]])
        dF = np.zeros((2, 4))
        dF[:, 1] = [-ml * c * dth**2, ml * self.g * c]
        dF[:, 2] = [-self.B_eq, 0.0]
        dF[:, 3] = [-2.0 * ml * s * dth, -self.B_p]
        dF[:, 1] -= dM_dth @ qdd
        Minv = np.linalg.inv(M)
        A = np.zeros((4, 4))
        A[0, 2] = A[1, 3] = 1.0
        A[2:, :] = Minv @ dF
        B = np.zeros((4, 1))
        B[2:, 0] = Minv @ np.array([self.A_eq, 0.0])
        return A, B

    def printed_model(self) -> LinearModel:
        """Eq. (47) of seed 002 exactly as printed.

        The seed computed it from Table 4 with (19)-(20); it does not depend on
        this instance's parameters.  :meth:`linearize` with the ``"identified"``
        set reproduces it to about 1 % (``docs/models.md``).
        """
        return LinearModel(
            np.array(PRINTED_A_47), np.array(PRINTED_B_47), None, self.STATE_NAMES, self.INPUT_NAMES
        )
