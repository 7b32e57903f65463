"""Reaction-wheel inverted pendulum driven by a DC motor (seed 003, section 3).

Pendulum (11) about the upright position (the sign of the gravity term turned
as in (25)) and the motor-wheel set (24) with ``J_r`` replaced by ``J_eq``::

    J Theta'' + B_p Theta' + f_p(Theta') - m g l sin(Theta) = -J_eq Theta_r''
    J_eq Theta_r'' = (eta k_t / R_a) V_in - (B_eq + eta^2 k_t k_e / R_a) Theta_r'

with the smooth asymmetric Coulomb friction of eq. (12)::

    f_p(w) = alpha1 (1 + tanh(Omega w)) / 2 - alpha2 (1 + tanh(-Omega w)) / 2.

The printed state-space forms (26) and (28) have sign and factor errors and
are not used (``docs/models.md``); the seed's own linearization neglects
``f_p`` (sections 3 and 3.3), which :meth:`ReactionWheel.linearize` follows.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from synth.errors import ArgumentError
from synth.linear import LinearModel
from synth.plants.base import Plant, check_fields, scalar_input

#: Table 2 of seed 003.  Its ``B`` is the pendulum viscous friction (beta of
#: (4), B of (25)); its ``beta = 2.61`` is the Omega of eq. (12).
_TABLE2: dict[str, float] = {
    "m": 3.8453,
    "g": 9.81,
    "l": 0.3529,
    "B_p": 0.041367,
    "J": 0.60889,
    "J_eq": 0.0059,
    "B_eq": 0.0535,
    "k_t": 0.0897,
    "k_e": 0.0436,
    "R_a": 0.93,
    "eta": 1.0,
    "alpha1": 0.18,
    "alpha2": 0.22,
    "Omega": 2.61,
}

_POSITIVE = ("m", "g", "l", "J", "J_eq", "k_t", "R_a", "eta")
_NONNEGATIVE = ("B_p", "B_eq", "k_e", "alpha1", "alpha2", "Omega")


@dataclasses.dataclass(frozen=True)
class ReactionWheel(Plant):
    """Reaction-wheel pendulum with DC motor, seed 003 eqs. (9)-(12), (14)-(24).

    State ``x = [Theta, dTheta, Theta_r, dTheta_r]`` (pendulum angle from
    upright [rad], its rate, wheel angle [rad], its rate); input
    ``u = [V_in]``, motor voltage [V].

    Parameters
    ----------
    m : float
        Pendulum mass [kg]; Table 2 (3.8453).
    g : float
        Gravity [m / s^2]; Table 2 (9.81).
    l : float
        Pivot to centre of mass [m]; Table 2 (0.3529).
    B_p : float
        Pendulum viscous friction [N m s / rad]; Table 2's ``B`` (0.041367),
        the beta of eq. (4).
    J : float
        Pendulum inertia about the pivot [kg m^2]; Table 2 (0.60889).
    J_eq : float
        Wheel plus reflected rotor inertia, eq. (16) [kg m^2]; Table 2 (0.0059).
    B_eq : float
        Wheel-side viscous friction, eq. (17) [N m s / rad]; Table 2 (0.0535).
    k_t : float
        Motor torque constant [N m / A]; Table 2 (0.0897).
    k_e : float
        Back-EMF constant [V s / rad]; Table 2 (0.0436).
    R_a : float
        Armature resistance [ohm]; Table 2 (0.93).
    eta : float
        Gear ratio [-]; Table 2 (1, direct drive).
    alpha1, alpha2 : float
        Static friction levels of eq. (12) for positive and negative ``dTheta``
        [N m]; Table 2 (0.18, 0.22).
    Omega : float
        Steepness of the ``tanh`` in eq. (12) [s / rad]; Table 2's ``beta`` (2.61).

    Notes
    -----
    Because ``alpha1 != alpha2``, eq. (12) as printed gives
    ``f_p(0) = (alpha1 - alpha2) / 2 = -0.02`` N m at rest, so the design
    point ``x = 0`` of :meth:`equilibrium` is not an exact rest point of the
    nonlinear model; :meth:`rest_equilibrium` is (about -1.5 mrad).
    """

    NAME: ClassVar[str] = "reaction_wheel"
    STATE_NAMES: ClassVar[tuple[str, ...]] = ("Theta", "dTheta", "Theta_r", "dTheta_r")
    INPUT_NAMES: ClassVar[tuple[str, ...]] = ("V_in",)
    STATE_UNITS: ClassVar[tuple[str, ...]] = ("rad", "rad/s", "rad", "rad/s")
    INPUT_UNITS: ClassVar[tuple[str, ...]] = ("V",)
    PARAM_SETS: ClassVar[dict[str, dict[str, float]]] = {"table2": _TABLE2}
    DEFAULT_SET: ClassVar[str] = "table2"
    ANGLE_STATES: ClassVar[tuple[int, ...]] = (0,)

    m: float = _TABLE2["m"]
    g: float = _TABLE2["g"]
    l: float = _TABLE2["l"]  # noqa: E741 -- the pendulum length, named as in the paper and the parameter sets
    B_p: float = _TABLE2["B_p"]
    J: float = _TABLE2["J"]
    J_eq: float = _TABLE2["J_eq"]
    B_eq: float = _TABLE2["B_eq"]
    k_t: float = _TABLE2["k_t"]
    k_e: float = _TABLE2["k_e"]
    R_a: float = _TABLE2["R_a"]
    eta: float = _TABLE2["eta"]
    alpha1: float = _TABLE2["alpha1"]
    alpha2: float = _TABLE2["alpha2"]
    Omega: float = _TABLE2["Omega"]

    def __post_init__(self) -> None:
        check_fields(self, _POSITIVE, _NONNEGATIVE)

    # -- lumped constants ----------------------------------------------------------------
    @property
    def wheel_damping(self) -> float:
        """``B_eq + eta^2 k_t k_e / R_a`` [N m s / rad]: friction plus back-EMF, eq. (24)."""
        return self.B_eq + self.eta**2 * self.k_t * self.k_e / self.R_a

    @property
    def voltage_gain(self) -> float:
        """``eta k_t / R_a`` [N m / V]: wheel torque per volt at standstill, eq. (23)."""
        return self.eta * self.k_t / self.R_a

    # -- friction of eq. (12) ------------------------------------------------------------
    def static_friction(self, dtheta: np.ndarray | float) -> np.ndarray | float:
        """Smooth asymmetric Coulomb torque ``f_p(dTheta)`` of eq. (12) [N m]."""
        w = self.Omega * np.asarray(dtheta, dtype=float)
        return 0.5 * self.alpha1 * (1.0 + np.tanh(w)) - 0.5 * self.alpha2 * (1.0 + np.tanh(-w))

    def static_friction_slope(self, dtheta: np.ndarray | float) -> np.ndarray | float:
        """``d f_p / d dTheta = (alpha1 + alpha2) Omega sech^2(Omega dTheta) / 2`` [N m s / rad]."""
        w = self.Omega * np.asarray(dtheta, dtype=float)
        return 0.5 * (self.alpha1 + self.alpha2) * self.Omega / np.cosh(w) ** 2

    # -- model -------------------------------------------------------------------------
    def dynamics(self, x: np.ndarray, u: np.ndarray | float) -> np.ndarray:
        """Nonlinear vector field of (11) and (24), upright ``Theta = 0``.

        Parameters
        ----------
        x : ndarray, shape (4,) or (4, k)
            State ``[Theta, dTheta, Theta_r, dTheta_r]`` (columns for a vectorized call).
        u : float or ndarray, shape (1,) or (1, k)
            Motor voltage ``V_in`` [V].

        Returns
        -------
        ndarray, shape like ``x``
            ``[dTheta, ddTheta, dTheta_r, ddTheta_r]``.
        """
        x = np.asarray(x, dtype=float)
        v = scalar_input(u)
        th, dth, dthr = x[0], x[1], x[3]
        wheel_torque = self.voltage_gain * v - self.wheel_damping * dthr  # = J_eq Theta_r''
        ddthr = wheel_torque / self.J_eq
        ddth = (
            self.m * self.g * self.l * np.sin(th)
            - self.B_p * dth
            - self.static_friction(dth)
            - wheel_torque
        ) / self.J
        return np.stack(np.broadcast_arrays(dth, ddth, dthr, ddthr))

    def equilibrium(self) -> tuple[np.ndarray, np.ndarray]:
        """The design point of the seed: ``x = 0``, ``V_in = 0``.

        It is an equilibrium of the model without static friction (the one
        :meth:`linearize` returns); with eq. (12) the pendulum is left with the
        torque ``-f_p(0) = 0.02`` N m, see :meth:`rest_equilibrium`.
        """
        return np.zeros(4), np.zeros(1)

    def rest_equilibrium(self) -> tuple[np.ndarray, np.ndarray]:
        """The true upright rest point of the nonlinear model with friction (12).

        With ``V_in = 0`` and the wheel at rest, ``m g l sin(Theta) = f_p(0)``,
        so ``Theta = arcsin((alpha1 - alpha2) / (2 m g l))`` (-1.50 mrad with
        Table 2).

        Returns
        -------
        x : ndarray, shape (4,)
            ``[Theta*, 0, 0, 0]``.
        u : ndarray, shape (1,)
            ``[0]``.
        """
        ratio = float(self.static_friction(0.0)) / (self.m * self.g * self.l)
        if abs(ratio) > 1.0:
            raise ArgumentError(
                f"expected |alpha1 - alpha2| / 2 <= m g l, found {abs(ratio):.3g} m g l: "
                "no upright rest point",
                argument="params.alpha1",
            )
        return np.array([np.arcsin(ratio), 0.0, 0.0, 0.0]), np.zeros(1)

    def jacobians(
        self, x: np.ndarray, u: np.ndarray | float, *, friction: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Analytic ``(df/dx, df/du)`` of :meth:`dynamics` at ``(x, u)``.

        Parameters
        ----------
        x : ndarray, shape (4,)
        u : float or ndarray, shape (1,)
        friction : bool
            Include the slope of the static friction (12) (the exact Jacobian,
            the default); ``False`` drops it as the seed's linearization does.
        """
        x = np.asarray(x, dtype=float).reshape(4)
        th, dth = x[0], x[1]
        slope = float(self.static_friction_slope(dth)) if friction else 0.0
        A = np.zeros((4, 4))
        A[0, 1] = A[2, 3] = 1.0
        A[1, 0] = self.m * self.g * self.l * np.cos(th) / self.J
        A[1, 1] = -(self.B_p + slope) / self.J
        A[1, 3] = self.wheel_damping / self.J
        A[3, 3] = -self.wheel_damping / self.J_eq
        B = np.zeros((4, 1))
        B[1, 0] = -self.voltage_gain / self.J
        B[3, 0] = self.voltage_gain / self.J_eq
        return A, B

    def linearize(self) -> LinearModel:
        """Linear model at the origin without static friction, as the seed linearizes.

        Sections 3 and 3.3 of seed 003 neglect ``f_p`` of (12) before applying
        ``sin(Theta) ~ Theta``; this is the Jacobian of (11) and (24) with
        ``f_p = 0`` (open-loop poles about {4.64, -4.71, 0, -9.78}).  The exact
        Jacobian there, with the friction slope ``(alpha1 + alpha2) Omega / 2``,
        is ``jacobians(*equilibrium())``.
        """
        x, u = self.equilibrium()
        A, B = self.jacobians(x, u, friction=False)
        return LinearModel(A, B, None, self.STATE_NAMES, self.INPUT_NAMES)

    def printed_model(self) -> None:
        """``None``: the printed (26) and (28) are wrong (see :meth:`printed_formulas`)."""

    def printed_formulas(self) -> dict[str, LinearModel]:
        """Eqs. (26) and (28) of seed 003 evaluated as printed: known to be wrong.

        Kept only to document the seed's errors, never for design:

        * ``"(26)"``: the ``x_4`` row reads ``-(eta^2 k_t k_e - R_a B_eq) / (J_eq R_a)``,
          which makes the wheel pole positive (+8.36 with Table 2);
        * ``"(28)"``: the second entry of ``B`` reads ``-eta k_t``, lacking the
          factor ``1 / (J R_a)``.

        Returns
        -------
        dict of str to LinearModel
            Keys ``"(26)"`` and ``"(28)"``.
        """
        mgl_J = self.m * self.g * self.l / self.J
        ke_kt = self.eta**2 * self.k_t * self.k_e
        A26 = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [
                    mgl_J,
                    -self.B_p / self.J,
                    0.0,
                    (ke_kt + self.R_a * self.B_eq) / (self.J * self.R_a),
                ],
                [0.0, 0.0, 0.0, 1.0],
                [0.0, 0.0, 0.0, -(ke_kt - self.R_a * self.B_eq) / (self.J_eq * self.R_a)],
            ]
        )
        B26 = np.array(
            [
                [0.0],
                [-self.eta * self.k_t / (self.J * self.R_a)],
                [0.0],
                [self.eta * self.k_t / (self.J_eq * self.R_a)],
            ]
        )
        A28 = A26.copy()
        A28[3, 3] = -(ke_kt + self.R_a * self.B_eq) / (self.J_eq * self.R_a)
        B28 = B26.copy()
        B28[1, 0] = -self.eta * self.k_t
        return {
            "(26)": LinearModel(A26, B26, None, self.STATE_NAMES, self.INPUT_NAMES),
            "(28)": LinearModel(A28, B28, None, self.STATE_NAMES, self.INPUT_NAMES),
        }
