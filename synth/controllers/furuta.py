"""Partial feedback linearization and SIDA-PBC for the Furuta pendulum (seed 000, chapters 4-5).

Plant: :class:`synth.plants.furuta.Furuta`, state ``x = [theta_a, dtheta_a, theta_u,
dtheta_u]`` (``theta_u = 0`` upright), input the armature voltage ``v_a``.  In the notation of
the seed (with ``a = m_2 r_2 l_1`` and ``J_u = m_uu = I_2zz + m_2 r_2^2``, a constant)::

    m_aa(theta_u) = B + m_2 r_2^2 sin^2 theta_u,   m_au(theta_u) = -a cos theta_u,
    V_u(theta_u) = m_2 r_2 g (1 + cos theta_u),    grad V_u = -m_2 r_2 g sin theta_u.

Laws implemented
----------------
* Collocated PFL, eqs. (4.7)-(4.12): the voltage (4.9), ``k_v v_a = mbar_aa v + cbar + gbar``
  (with the motor's back-EMF damping and the joint friction of the plant model), makes
  ``theta_a'' = v`` exactly on the nonlinear model; the outer law is the PD
  ``v = -K_p theta_a - K_d theta_a'`` of section 4.3 (``K_p = 10``, ``K_d = 4``).
* Non-collocated PFL, eqs. (4.13)-(4.18): ``v = (m_au)^{-1} (h_2 - m_uu w)`` makes
  ``theta_u'' = w`` with ``w = -K_p theta_u - K_d theta_u'``.  It needs the strong inertial
  coupling (4.13), ``rank m_au = 1``, i.e. ``cos theta_u != 0``: it fails at
  ``theta_u = +-pi/2`` (:func:`strong_inertial_coupling`).
* SIDA-PBC, eqs. (5.14)-(5.32): the collocated linearization (4.9) and the outer law (5.31)
  ``v = -K(theta_u)^{-1} [S + K_p (k_a y_a + k_u y_u)]`` with the passive outputs
  ``y_a = theta_a'``, ``y_u = -m_au theta_u'`` (5.25), the PI term
  ``K_I int (k_a y_a + k_u y_u) = K_I (k_a theta_a + k_u V_N)``, ``V_N = a sin theta_u``
  (5.17), and, re-derived from (5.26) and (5.15) because (5.27) is garbled (its ``K_I`` term
  sits outside the bracket)::

      dH_d/dt = z [K(theta_u) v + S],   z = k_a y_a + k_u y_u,
      S = k_u K_k (-(d m_au/dt) theta_u' + m_au m_uu^{-1} grad V_u) + K_I (k_a theta_a + k_u V_N),
      K(theta_u) = k_e + k_a K_k + k_u K_k a^2 cos^2(theta_u) / J_u            (5.28)

  so that ``dH_d/dt = -K_p z^2`` (5.32) on the reduced dynamics (5.15)
  ``theta_a'' = v, m_uu theta_u'' + grad V_u = -m_au v`` (the Furuta pendulum has
  ``c_uu = 0`` since ``m_uu`` is constant).  ``S`` uses that reduced model, as the seed does:
  the true pendulum equation also has the centrifugal term ``m_2 r_2^2 sin cos theta_a'^2`` and
  the friction ``-f_2 theta_u'`` (the seed notes after (5.32) that the Furuta model violates the
  assumptions of (5.15)).

Velocities are either exact (the controller is a plain callable ``u = c(dx)``) or estimated by
the dirty derivative ``s / (T s + 1)`` of (4.19) and appendix B (``T = 0.05`` s); then the
controller is a continuous dynamic controller of :func:`synth.simulate.simulate` with the two
filter states.

Conditions (5.33)-(5.38): ``det M_d = k_e k_a k_u m_uu K(theta_u)``, so with (5.33) and
(5.37) ``M_d > 0`` exactly where ``K < 0``.  With the Table values and the gains
(5.42)-(5.45), ``K(0) = -0.26`` and ``K`` changes sign at ``|theta_u| = 9.2`` degrees, where the
law (5.31) is singular (:func:`sida_conditions`, ``docs/furuta-control.md``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, Literal

import numpy as np

from synth.errors import ArgumentError
from synth.plants.furuta import Furuta

Velocity = Literal["filtered", "exact"]

#: Tiny floor of ``|K(theta_u)|`` and ``|m_au|`` (relative) used to keep the laws finite
#: exactly at their singularities; the saturation then clips the (huge) voltage.
_SINGULAR_FLOOR = 1e-9


# -- gains ---------------------------------------------------------------------------------
def _finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"expected a real number but found {value!r}", argument=name) from None
    if not math.isfinite(v):
        raise ArgumentError(f"expected a finite number but found {v}", argument=name)
    return v


@dataclasses.dataclass(frozen=True)
class PFLGains:
    """Outer PD of the partial feedback linearization, section 4.3 of seed 000.

    Parameters
    ----------
    Kp, Kd : float
        ``v = -Kp y - Kd y'`` on the linearized joint (``y = theta_a`` collocated,
        ``theta_u`` non-collocated); the seed uses ``Kp = 10``, ``Kd = 4`` (4.20),
        poles ``-2 +- j sqrt(6)``.  Both must be positive (Hurwitz double integrator).
    collocated : bool
        ``True``: linearize the arm, (4.7)-(4.12); ``False``: the pendulum, (4.13)-(4.18).
    """

    Kp: float = 10.0
    Kd: float = 4.0
    collocated: bool = True

    def __post_init__(self) -> None:
        for name in ("Kp", "Kd"):
            v = _finite(name, getattr(self, name))
            if v <= 0:
                raise ArgumentError(f"expected > 0 (the PD on the double integrator is Hurwitz only "
                                f"for Kp, Kd > 0) but found {v}", argument=name)
            object.__setattr__(self, name, v)
        if not isinstance(self.collocated, (bool, np.bool_)):
            raise ArgumentError(f"expected true or false but found {self.collocated!r}", argument="collocated")
        object.__setattr__(self, "collocated", bool(self.collocated))

    @classmethod
    def from_mapping(cls, design: Mapping[str, Any]) -> PFLGains:
        """Build from the ``[design]`` table of a spec (keys ``Kp``, ``Kd``, ``collocated``)."""
        kw = {k: design[k] for k in ("Kp", "Kd", "collocated") if k in design}
        return cls(**kw)


@dataclasses.dataclass(frozen=True)
class SidaGains:
    """Gains of SIDA-PBC, eqs. (5.26)-(5.31) of seed 000; defaults (5.42)-(5.45) and section 5.2.1.

    Parameters
    ----------
    k_e, k_a, k_u : float
        Weights of the storage functions and of the passive outputs in ``H_d`` (5.26).
    K_k : float
        Weight of ``||k_a y_a + k_u y_u||^2`` in ``H_d`` (``>= 0``).
    K_p, K_I : float
        Proportional (``> 0``) and integral (``>= 0``) gains of the PI on the passive output.

    Raises
    ------
    ArgumentError
        With argument ``<gain>`` naming the violated plant-independent condition:
        (5.37) ``k_e k_u < 0`` (argument ``k_u``, or ``k_e`` when ``k_e = 0``),
        (5.33) ``k_e k_a + k_a^2 K_k > 0`` (argument ``k_a``), ``K_k >= 0``, ``K_I >= 0``,
        ``K_p > 0`` (the assumption before (5.28) and after (5.31)).  The plant-dependent
        conditions (5.34), (5.38) at upright are checked by :func:`check_sida_gains`.
    """

    k_e: float = 1.0
    k_a: float = 3.0
    K_k: float = 3.0
    k_u: float = -800.0
    K_p: float = 10.0
    K_I: float = 10.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _finite(f.name, getattr(self, f.name)))
        if self.K_k < 0:
            raise ArgumentError(f"expected K_k >= 0 (assumption before (5.28)) but found {self.K_k}",
                            argument="K_k")
        if self.K_I < 0:
            raise ArgumentError(f"expected K_I >= 0 (assumption before (5.28)) but found {self.K_I}",
                            argument="K_I")
        if self.K_p <= 0:
            raise ArgumentError(f"expected K_p > 0 ((5.31)-(5.32)) but found {self.K_p}", argument="K_p")
        if self.k_e == 0:
            raise ArgumentError("condition (5.37) k_e k_u < 0 is violated: k_e = 0", argument="k_e")
        if self.k_e * self.k_u >= 0:
            raise ArgumentError(f"condition (5.37) k_e k_u < 0 is violated: k_e k_u = {self.k_e * self.k_u:g} "
                            f"(theta_u = 0 is then no isolated minimum of V_d (5.30), (5.36))",
                            argument="k_u")
        m11 = self.k_e * self.k_a + self.k_a**2 * self.K_k
        if m11 <= 0:
            raise ArgumentError(f"condition (5.33) k_e k_a + k_a^2 K_k > 0 is violated: it is {m11:g} "
                            f"(M_d (5.29) is not positive definite)", argument="k_a")

    @classmethod
    def from_mapping(cls, design: Mapping[str, Any]) -> SidaGains:
        """Build from the ``[design]`` table of a spec (keys ``k_e k_a K_k k_u K_p K_I``)."""
        kw = {f.name: design[f.name] for f in dataclasses.fields(cls) if f.name in design}
        return cls(**kw)


# -- SIDA-PBC ingredients (5.26)-(5.30) ------------------------------------------------------
def K_of_theta(plant: Furuta, gains: SidaGains, theta_u: np.ndarray | float) -> np.ndarray:
    """``K(theta_u) = k_e + k_a K_k + k_u K_k a^2 cos^2(theta_u) / J_u``, eq. (5.28)/(5.38)."""
    c = np.cos(np.asarray(theta_u, float))
    a, J = plant.coupling, plant.pendulum_inertia
    return gains.k_e + gains.k_a * gains.K_k + gains.k_u * gains.K_k * a**2 * c**2 / J


def desired_inertia(plant: Furuta, gains: SidaGains, theta_u: float) -> np.ndarray:
    """``M_d(theta_u)`` of eq. (5.29), shape (2, 2), in the velocities ``[theta_a', theta_u']``."""
    g = gains
    m_au = -plant.coupling * math.cos(theta_u)
    J = plant.pendulum_inertia
    off = -g.k_a * g.k_u * g.K_k * m_au
    return np.array([[g.k_e * g.k_a + g.k_a**2 * g.K_k, off],
                     [off, g.k_e * g.k_u * J + g.k_u**2 * g.K_k * m_au**2]])


def desired_potential(plant: Furuta, gains: SidaGains, theta_a: np.ndarray | float,
                      theta_u: np.ndarray | float) -> np.ndarray:
    """``V_d = k_e k_u V_u(theta_u) + K_I (k_a theta_a + k_u V_N(theta_u))^2 / 2``, eq. (5.30)."""
    ta, tu = np.asarray(theta_a, float), np.asarray(theta_u, float)
    w = gains.k_a * ta + gains.k_u * plant.coupling * np.sin(tu)
    Vu = plant.m_2 * plant.r_2 * plant.g * (1.0 + np.cos(tu))
    return gains.k_e * gains.k_u * Vu + 0.5 * gains.K_I * w**2


def hamiltonian_d(plant: Furuta, gains: SidaGains, x: np.ndarray, *, shifted: bool = True) -> np.ndarray:
    """Desired storage function ``H_d`` of eq. (5.26), ``= q'' M_d q' / 2 + V_d``.

    Parameters
    ----------
    x : ndarray, shape (4,) or (4, k)
        States ``[theta_a, theta_a', theta_u, theta_u']`` (columns for many).
    shifted : bool
        Subtract ``H_d(0)`` so that the value is 0 at the upright equilibrium.

    Returns
    -------
    ndarray, shape () or (k,)
    """
    x = np.asarray(x, float)
    ta, dta, tu, dtu = x[0], x[1], x[2], x[3]
    g = gains
    a, J = plant.coupling, plant.pendulum_inertia
    c = np.cos(tu)
    y_a, y_u = dta, a * c * dtu
    z = g.k_a * y_a + g.k_u * y_u
    H = (g.k_e * (g.k_a * 0.5 * dta**2 + g.k_u * 0.5 * J * dtu**2)
         + 0.5 * g.K_k * z**2 + desired_potential(plant, g, ta, tu))
    if shifted:
        H = H - float(desired_potential(plant, g, 0.0, 0.0))
    return H


def passive_output(plant: Furuta, gains: SidaGains, x: np.ndarray) -> np.ndarray:
    """``z = k_a y_a + k_u y_u`` with ``y_a = theta_a'``, ``y_u = -m_au theta_u'`` (5.25)."""
    x = np.asarray(x, float)
    return gains.k_a * x[1] + gains.k_u * plant.coupling * np.cos(x[2]) * x[3]


def sida_outer(plant: Furuta, gains: SidaGains, x: np.ndarray) -> np.ndarray:
    """The outer law (5.31) ``v = -K(theta_u)^{-1} [S + K_p z]`` (an arm acceleration, rad/s^2).

    Vectorized over columns of ``x``; ``K`` is floored at ``1e-9`` in magnitude exactly at
    its zeros.
    """
    x = np.asarray(x, float)
    ta, dta, tu, dtu = x[0], x[1], x[2], x[3]
    g = gains
    a, J = plant.coupling, plant.pendulum_inertia
    mrg = plant.m_2 * plant.r_2 * plant.g
    s, c = np.sin(tu), np.cos(tu)
    m_au = -a * c
    gradVu = -mrg * s
    z = g.k_a * dta + g.k_u * a * c * dtu
    w = g.k_a * ta + g.k_u * a * s
    S = g.k_u * g.K_k * (-a * s * dtu**2 + m_au * gradVu / J) + g.K_I * w
    K = K_of_theta(plant, g, tu)
    K = np.where(np.abs(K) < _SINGULAR_FLOOR, np.where(K < 0, -_SINGULAR_FLOOR, _SINGULAR_FLOOR), K)
    return -(S + g.K_p * z) / K


def reduced_dynamics(plant: Furuta, x: np.ndarray, v: np.ndarray | float) -> np.ndarray:
    """The reduced dynamics (5.15): ``theta_a'' = v``, ``m_uu theta_u'' + grad V_u = -m_au v``."""
    x = np.asarray(x, float)
    a, J = plant.coupling, plant.pendulum_inertia
    mrg = plant.m_2 * plant.r_2 * plant.g
    tu, dtu = x[2], x[3]
    ddu = (mrg * np.sin(tu) + a * np.cos(tu) * v) / J
    return np.stack(np.broadcast_arrays(x[1], v, dtu, ddu))


# -- collocated linearization (4.7)-(4.9) ---------------------------------------------------
def collocated_voltage(plant: Furuta, x: np.ndarray, v: np.ndarray | float) -> np.ndarray:
    """Voltage (4.9) that makes ``theta_a'' = v`` exactly on the nonlinear model (4.10).

    ``k_v v_a = mbar_aa v + cbar + gbar`` with ``mbar_aa = m_aa - m_au^2 / m_uu`` (4.8); the
    terms ``cbar`` and ``gbar`` include, besides the Coriolis and gravity terms of (4.8), the
    back-EMF damping ``k_d theta_a'`` of the motor and the joint friction of (3.62).
    """
    x = np.asarray(x, float)
    dta, tu, dtu = x[1], x[2], x[3]
    s, c = np.sin(tu), np.cos(tu)
    p = plant.m_2 * plant.r_2**2
    a, J = plant.coupling, plant.pendulum_inertia
    m_aa = plant.inertia_B + p * s**2
    m_au = -a * c
    h2 = -plant.f_2 * dtu + p * s * c * dta**2 + plant.m_2 * plant.r_2 * plant.g * s
    rhs = ((m_aa - m_au**2 / J) * v + m_au * h2 / J + (plant.back_emf_damping + plant.f_1) * dta
           + 2.0 * p * s * c * dta * dtu + a * s * dtu**2)
    return rhs / plant.motor_gain


def strong_inertial_coupling(plant: Furuta, theta_u: np.ndarray | float, *, tol: float = 1e-6) -> np.ndarray:
    """Whether the rank condition (4.13), ``rank m_au(theta_u) = 1``, holds (``|cos theta_u| > tol``).

    ``m_au = -m_2 r_2 l_1 cos theta_u`` vanishes at ``theta_u = +-pi/2``: there the pendulum
    cannot be accelerated through the arm and the non-collocated law (4.15) is singular.
    """
    return np.abs(np.cos(np.asarray(theta_u, float))) > tol


def noncollocated_arm_acceleration(plant: Furuta, x: np.ndarray, w: np.ndarray | float) -> np.ndarray:
    """``v`` of (4.15): the arm acceleration that makes ``theta_u'' = w``, ``v = (h_2 - m_uu w) / m_au``."""
    x = np.asarray(x, float)
    dta, tu, dtu = x[1], x[2], x[3]
    s, c = np.sin(tu), np.cos(tu)
    p = plant.m_2 * plant.r_2**2
    a, J = plant.coupling, plant.pendulum_inertia
    h2 = -plant.f_2 * dtu + p * s * c * dta**2 + plant.m_2 * plant.r_2 * plant.g * s
    m_au = -a * c
    floor = _SINGULAR_FLOOR * a
    m_au = np.where(np.abs(m_au) < floor, np.where(m_au < 0, -floor, floor), m_au)
    return (h2 - J * w) / m_au


# -- controller objects ----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class FurutaLaw:
    """A static law ``u = law(x)`` of the full (exact) state; a callable for the simulator.

    Attributes
    ----------
    plant : Furuta
    gains : PFLGains or SidaGains
    kind : str
        ``"pfl-collocated"``, ``"pfl-noncollocated"`` or ``"sida-pbc"``.
    """

    plant: Furuta
    gains: PFLGains | SidaGains
    kind: str

    def outer(self, x: np.ndarray) -> np.ndarray:
        """The outer acceleration ``v`` (arm acceleration, rad/s^2) at the states ``x``."""
        x = np.asarray(x, float)
        if self.kind == "sida-pbc":
            return sida_outer(self.plant, self.gains, x)
        g = self.gains
        if self.kind == "pfl-collocated":
            return -g.Kp * x[0] - g.Kd * x[1]
        w = -g.Kp * x[2] - g.Kd * x[3]
        return noncollocated_arm_acceleration(self.plant, x, w)

    def voltage(self, x: np.ndarray) -> np.ndarray:
        """``v_a`` [V] from (4.9) with the outer ``v``; vectorized over columns of ``x``."""
        return collocated_voltage(self.plant, x, self.outer(x))

    def __call__(self, dx: np.ndarray) -> np.ndarray:
        return np.atleast_1d(self.voltage(np.asarray(dx, float).reshape(4)))


@dataclasses.dataclass(frozen=True, eq=False)
class FilteredFurutaLaw:
    """A static law fed with dirty-derivative velocities ``s / (T s + 1)``, (4.19).

    A continuous dynamic controller of :func:`synth.simulate.simulate` with
    ``n_states = 2``: the filter states ``xi = [xi_a, xi_u]`` follow
    ``xi' = (theta - xi) / T`` and the velocity estimates are ``(theta - xi) / T``.
    The controller sees only the two angles.

    Attributes
    ----------
    law : callable
        ``u = law(x)`` of the full state ``[theta_a, theta_a', theta_u, theta_u']``: a
        :class:`FurutaLaw`, or e.g. :class:`synth.controllers.state_feedback.StateFeedback` (the appendix-C
        LQR as run on the rig).
    filter_time : float
        ``T`` [s] (0.05 in appendix B).
    """

    law: Callable[[np.ndarray], np.ndarray]
    filter_time: float = 0.05
    n_states: int = 2

    def initial_state(self, dy0: np.ndarray) -> np.ndarray:
        """Filter started in steady tracking: ``xi(0) = theta(0) - T theta'(0)``.

        Then the estimate starts at the true velocity (on the rig the filter has run since
        the pendulum was lifted), rather than with the kick ``theta(0) / T`` of a filter
        started at zero.
        """
        dy0 = np.asarray(dy0, float)
        T = self.filter_time
        return np.array([dy0[0] - T * dy0[1], dy0[2] - T * dy0[3]])

    def estimate(self, xc: np.ndarray, dy: np.ndarray) -> np.ndarray:
        """State seen by the law: the angles and their dirty-derivative velocities."""
        T = self.filter_time
        return np.array([dy[0], (dy[0] - xc[0]) / T, dy[2], (dy[2] - xc[1]) / T])

    def output(self, xc: np.ndarray, dy: np.ndarray, t: float) -> np.ndarray:
        return np.atleast_1d(np.asarray(self.law(self.estimate(xc, dy)), float)).ravel()

    def derivative(self, xc: np.ndarray, dy: np.ndarray, t: float) -> np.ndarray:
        T = self.filter_time
        return np.array([(dy[0] - xc[0]) / T, (dy[2] - xc[1]) / T])


def filtered(law: Callable[[np.ndarray], np.ndarray], filter_time: float = 0.05) -> FilteredFurutaLaw:
    """``law`` fed with dirty-derivative velocities (appendix B), e.g. ``filtered(StateFeedback(K))``."""
    T = _finite("filter_time", filter_time)
    if T <= 0:
        raise ArgumentError(f"expected filter_time > 0 but found {T}", argument="filter_time")
    return FilteredFurutaLaw(law, T)


def _wrap(law: FurutaLaw, velocity: Velocity, filter_time: float) -> FurutaLaw | FilteredFurutaLaw:
    if velocity == "exact":
        return law
    if velocity != "filtered":
        raise ArgumentError(f'expected "filtered" or "exact" but found {velocity!r}', argument="velocity")
    T = _finite("filter_time", filter_time)
    if T < 0:
        raise ArgumentError(f"expected filter_time >= 0 but found {T}", argument="filter_time")
    return law if T == 0 else FilteredFurutaLaw(law, T)


def pfl_controller(
    plant: Furuta,
    *,
    collocated: bool,
    Kp: float = 10.0,
    Kd: float = 4.0,
    filter_time: float = 0.05,
    velocity: Velocity = "filtered",
    theta_u_max: float | None = math.pi / 4,
) -> FurutaLaw | FilteredFurutaLaw:
    """Partial feedback linearization with an outer PD, seed 000 chapter 4.

    Parameters
    ----------
    plant : Furuta
    collocated : bool
        ``True``: (4.7)-(4.12), ``theta_a'' = v``, ``v = -Kp theta_a - Kd theta_a'`` (the
        pendulum's internal dynamics (4.11) are left alone: it falls).  ``False``:
        (4.13)-(4.18), ``theta_u'' = w``, ``w = -Kp theta_u - Kd theta_u'`` (the arm's
        internal dynamics (4.17) are left alone: it keeps drifting).
    Kp, Kd : float
        PD gains (10 and 4 in section 4.3).
    filter_time : float
        Dirty-derivative time constant ``T`` of ``s / (T s + 1)``; 0 means exact velocities.
    velocity : {"filtered", "exact"}
        ``"exact"`` returns a static callable of the full state.
    theta_u_max : float or None
        Range ``|theta_u| <= theta_u_max`` over which the non-collocated law must be defined
        (the run's safety cut-off, pi/4 on the rig); ``None`` means all angles.

    Raises
    ------
    ArgumentError
        ``collocated`` when the non-collocated law is asked for over a range that
        contains ``theta_u = +-pi/2``, where the strong inertial coupling (4.13) fails.
    """
    gains = PFLGains(Kp, Kd, collocated)
    if not gains.collocated:
        lim = math.pi if theta_u_max is None else float(theta_u_max)
        if lim >= math.pi / 2 or not bool(strong_inertial_coupling(plant, lim)):
            raise ArgumentError(
                f"the strong inertial coupling (4.13), rank m_au(theta_u) = 1 with "
                f"m_au = -m_2 r_2 l_1 cos theta_u, fails at theta_u = +-pi/2, inside the range "
                f"|theta_u| <= {lim:.4g} rad; the non-collocated law (4.15) is singular there "
                f"(use a cut-off below pi/2)", argument="collocated")
    kind = "pfl-collocated" if gains.collocated else "pfl-noncollocated"
    return _wrap(FurutaLaw(plant, gains, kind), velocity, filter_time)


def check_sida_gains(plant: Furuta, gains: SidaGains) -> None:
    """Raise :class:`ArgumentError` unless the plant-dependent conditions hold at upright.

    (5.34) ``det M_d(0) = k_e k_a k_u m_uu K(0) > 0`` and (5.38) ``K(0) != 0``; the argument is
    ``k_u`` (the gain the seed tunes for them, (5.40)-(5.41)).
    """
    K0 = float(K_of_theta(plant, gains, 0.0))
    det0 = gains.k_e * gains.k_a * gains.k_u * plant.pendulum_inertia * K0
    if K0 == 0.0:
        raise ArgumentError("condition (5.38) K(theta_u) != 0 is violated at theta_u = 0: the law (5.31) "
                        "is singular at upright", argument="k_u")
    if det0 <= 0:
        k_crit = -(gains.k_e + gains.k_a * gains.K_k) * plant.pendulum_inertia / (
            gains.K_k * plant.coupling**2) if gains.K_k > 0 else float("nan")
        raise ArgumentError(
            f"condition (5.34) det M_d = k_e k_a k_u m_uu K(theta_u) > 0 is violated at theta_u = 0: "
            f"K(0) = {K0:.4g}, det M_d(0) = {det0:.4g} (with this plant K(0) < 0 needs "
            f"k_u < {k_crit:.5g})", argument="k_u")


def sida_pbc_controller(
    plant: Furuta,
    gains: SidaGains | None = None,
    *,
    filter_time: float = 0.05,
    velocity: Velocity = "filtered",
) -> FurutaLaw | FilteredFurutaLaw:
    """SIDA-PBC of seed 000 chapter 5: collocated linearization (4.9) + outer law (5.31).

    Parameters
    ----------
    plant : Furuta
    gains : SidaGains, optional
        Defaults to (5.42)-(5.45) with ``K_p = K_I = 10``.
    filter_time : float
        Dirty-derivative time constant (0.05 s in appendix B); 0 means exact velocities.
    velocity : {"filtered", "exact"}
        ``"exact"``: a static callable ``u = c(dx)`` of the full state.

    Raises
    ------
    ArgumentError
        When the gains violate (5.33), (5.37) (see :class:`SidaGains`) or (5.34)/(5.38) at
        ``theta_u = 0`` (:func:`check_sida_gains`).
    """
    gains = SidaGains() if gains is None else gains
    check_sida_gains(plant, gains)
    return _wrap(FurutaLaw(plant, gains, "sida-pbc"), velocity, filter_time)


# -- conditions (5.33)-(5.38) over a grid ------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Condition:
    """One of (5.33)-(5.38) evaluated on a grid of ``theta_u``.

    Attributes
    ----------
    equation : str
        E.g. ``"(5.34)"``.
    statement : str
    holds : ndarray of bool
        On each grid point.
    interval_deg : tuple of float or None
        The largest interval around ``theta_u = 0`` (degrees, grid resolution) on which it
        holds, ``None`` if it fails at 0.
    """

    equation: str
    statement: str
    holds: np.ndarray
    interval_deg: tuple[float, float] | None

    @property
    def everywhere(self) -> bool:
        return bool(np.all(self.holds))


@dataclasses.dataclass(frozen=True)
class SidaConditions:
    """Result of :func:`sida_conditions`.

    Attributes
    ----------
    theta_u : ndarray
        Grid [rad].
    conditions : dict
        ``"(5.33)" ... "(5.38)"`` to :class:`Condition`.
    K : ndarray
        ``K(theta_u)`` on the grid, (5.28).
    sign_change_deg : float or None
        Smallest ``|theta_u|`` [deg] where ``K`` changes sign (analytic), the singularity of
        (5.31); ``None`` if it does not.
    md_positive_deg : float or None
        Largest ``|theta_u|`` [deg] below which ``M_d > 0`` (analytic; = ``sign_change_deg``
        when ``K(0) < 0``).
    """

    theta_u: np.ndarray
    conditions: dict[str, Condition]
    K: np.ndarray
    sign_change_deg: float | None
    md_positive_deg: float | None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no per-point arrays)."""
        return {
            "sign_change_deg": self.sign_change_deg,
            "md_positive_deg": self.md_positive_deg,
            "K_at_0": float(np.interp(0.0, self.theta_u, self.K)),
            "conditions": {
                k: {"statement": c.statement, "holds_everywhere": c.everywhere,
                    "interval_deg": None if c.interval_deg is None else list(c.interval_deg)}
                for k, c in self.conditions.items()
            },
        }


def sign_change_angle(plant: Furuta, gains: SidaGains) -> float | None:
    """Smallest ``theta_u`` in ``[0, pi/2]`` [rad] where ``K(theta_u)`` of (5.28) is zero, or ``None``.

    ``K = 0`` at ``cos^2 theta_u = -(k_e + k_a K_k) J_u / (k_u K_k a^2)``.
    """
    if gains.K_k == 0 or gains.k_u == 0:
        return None
    r = -(gains.k_e + gains.k_a * gains.K_k) * plant.pendulum_inertia / (gains.k_u * gains.K_k * plant.coupling**2)
    if not 0.0 <= r <= 1.0:
        return None
    return float(math.acos(math.sqrt(r)))


def _interval_around_zero(grid: np.ndarray, ok: np.ndarray) -> tuple[float, float] | None:
    i0 = int(np.argmin(np.abs(grid)))
    if not ok[i0]:
        return None
    lo = i0
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    hi = i0
    while hi < len(grid) - 1 and ok[hi + 1]:
        hi += 1
    return float(np.degrees(grid[lo])), float(np.degrees(grid[hi]))


def sida_conditions(plant: Furuta, gains: SidaGains, theta_u_grid: np.ndarray | None = None) -> SidaConditions:
    """Evaluate (5.33)-(5.38) of seed 000 on a grid of ``theta_u``.

    Parameters
    ----------
    plant : Furuta
    gains : SidaGains
    theta_u_grid : ndarray, optional
        [rad]; default 3601 points on ``[-pi/2, pi/2]`` (0.05 degree).

    Returns
    -------
    SidaConditions

    Notes
    -----
    * (5.33) ``k_e k_a + k_a^2 K_k > 0``: constant.
    * (5.34) ``det M_d = k_e k_a k_u m_uu K(theta_u) > 0``.
    * (5.35) ``dV_d/dtheta_u = 0``: evaluated on the valley ``k_a theta_a + k_u V_N = 0`` where
      the integral term is at its minimum, ``dV_d/dtheta_u = -k_e k_u m_2 r_2 g sin theta_u``:
      it holds only at ``theta_u = 0`` (and ``+-pi``), the equilibrium.
    * (5.36) ``d^2 V_d / dtheta_u^2 > 0`` on that valley: ``-k_e k_u m_2 r_2 g cos theta_u > 0``,
      i.e. ``|theta_u| < pi/2`` when (5.37) holds; it fails at ``+-pi/2`` themselves, so the
      seed's "(-pi/2, pi/2)" is the open interval at best.
    * (5.37) ``k_e k_u < 0``: constant.
    * (5.38) ``K(theta_u) != 0``: fails only at ``+-sign_change_deg``; the grid column records
      ``K`` having the sign it has at 0 (the side of the singularity the law starts on).
    """
    grid = np.linspace(-math.pi / 2, math.pi / 2, 3601) if theta_u_grid is None else np.asarray(theta_u_grid, float)
    g = gains
    K = K_of_theta(plant, g, grid)
    mrg = plant.m_2 * plant.r_2 * plant.g
    ones = np.ones_like(grid, bool)
    c533 = ones & (g.k_e * g.k_a + g.k_a**2 * g.K_k > 0)
    c534 = g.k_e * g.k_a * g.k_u * plant.pendulum_inertia * K > 0
    dV = -g.k_e * g.k_u * mrg * np.sin(grid)
    c535 = np.abs(dV) <= 1e-12 * max(1.0, abs(g.k_e * g.k_u * mrg))
    c536 = -g.k_e * g.k_u * mrg * np.cos(grid) > 1e-12 * abs(g.k_e * g.k_u * mrg)
    c537 = ones & (g.k_e * g.k_u < 0)
    K0 = float(K_of_theta(plant, g, 0.0))
    c538 = (np.sign(K) == np.sign(K0)) & (K != 0)
    table = {
        "(5.33)": ("det M_d11 = k_e k_a + k_a^2 K_k > 0", c533),
        "(5.34)": ("det M_d = k_e k_a k_u m_uu K(theta_u) > 0", c534),
        "(5.35)": ("dV_d/dtheta_u = 0 (on k_a theta_a + k_u V_N = 0)", c535),
        "(5.36)": ("d^2 V_d/dtheta_u^2 > 0 (on k_a theta_a + k_u V_N = 0)", c536),
        "(5.37)": ("k_e k_u < 0", c537),
        "(5.38)": ("K(theta_u) != 0 (with the sign of K(0))", c538),
    }
    conds = {k: Condition(k, st, ok, _interval_around_zero(grid, ok)) for k, (st, ok) in table.items()}
    th = sign_change_angle(plant, g)
    sc = None if th is None else math.degrees(th)
    if K0 < 0 and c533[0] and g.k_e * g.k_a * g.k_u < 0:
        md = sc if sc is not None else 90.0
    else:
        md = None
    return SidaConditions(grid, conds, K, sc, md)


def controller_from_design(plant: Furuta, design: Mapping[str, Any], *,
                           cutoff: float | None = math.pi / 4) -> FurutaLaw | FilteredFurutaLaw:
    """Build the controller of a ``[design]`` table with ``method = "pfl"`` or ``"sida-pbc"``.

    Keys: ``filter_time`` (default 0.05; 0 = exact velocities); for ``pfl``: ``collocated``,
    ``Kp``, ``Kd``; for ``sida-pbc``: ``k_e k_a K_k k_u K_p K_I`` (other keys such as ``x0``
    are ignored).  ``cutoff`` is the ``[simulation]`` cut-off [rad], the range over which the
    non-collocated law must be defined (``None``: all angles).
    """
    method = design.get("method")
    T = _finite("filter_time", design.get("filter_time", 0.05))
    velocity: Velocity = "exact" if T == 0 else "filtered"
    if method == "pfl":
        g = PFLGains.from_mapping(design)
        return pfl_controller(plant, collocated=g.collocated, Kp=g.Kp, Kd=g.Kd, filter_time=T,
                              velocity=velocity, theta_u_max=cutoff)
    if method == "sida-pbc":
        return sida_pbc_controller(plant, SidaGains.from_mapping(design), filter_time=T, velocity=velocity)
    raise ArgumentError(f'expected "pfl" or "sida-pbc" but found {method!r}', argument="method")


__all__ = [
    "Condition",
    "FilteredFurutaLaw",
    "FurutaLaw",
    "K_of_theta",
    "PFLGains",
    "SidaConditions",
    "SidaGains",
    "check_sida_gains",
    "collocated_voltage",
    "controller_from_design",
    "desired_inertia",
    "desired_potential",
    "filtered",
    "hamiltonian_d",
    "noncollocated_arm_acceleration",
    "passive_output",
    "pfl_controller",
    "reduced_dynamics",
    "sida_conditions",
    "sida_outer",
    "sida_pbc_controller",
    "sign_change_angle",
    "strong_inertial_coupling",
]

