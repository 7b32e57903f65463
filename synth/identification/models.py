"""The two experiment models of seed 002, section 2.5 (used to simulate and to validate).

* The cart alone (pendulum removed), eq. (32)::

      M_eq x_c'' + B_eq x_c' = A_eq V_m

  i.e. the first-order speed model (33)-(34): ``tau v' + v = kappa_0 V_m`` with
  ``tau = M_eq / B_eq`` and ``kappa_0 = A_eq / B_eq``.  With an added mass ``M_k``
  the time constant becomes ``tau' = (M_eq + M_k) / B_eq``, eq. (36).
* The pendulum with the cart locked, hanging down (``alpha`` from the downward
  position), the nonlinear form of eq. (38) (eq. (29) with ``x_c'' = 0``)::

      (M_p l_p^2 + J_p) alpha'' + B_p alpha' + M_p l_p g sin(alpha) = 0

Both are integrated with :func:`scipy.integrate.solve_ivp` at tight tolerances.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from synth import tolerances


def simulate_cart_step(
    t: np.ndarray,
    *,
    A_eq: float,
    B_eq: float,
    M_eq: float,
    voltage: float,
    t_step: float = 0.0,
    added_mass: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Cart position and speed for a voltage step, eq. (32).

    Parameters
    ----------
    t : ndarray
        Increasing sample times [s].
    A_eq, B_eq, M_eq : float
        Force per volt [N/V], viscous friction [N s/m], equivalent mass [kg].
    voltage : float
        Step amplitude ``nu_0`` [V], applied from ``t_step`` on (0 V before).
    t_step : float
        Time of the step [s].
    added_mass : float
        Mass ``M_k`` fixed to the cart [kg], eq. (36).

    Returns
    -------
    x, v : ndarray
        Position [m] and speed [m/s] at ``t`` (at rest at 0 before the step).
    """
    t = np.asarray(t, float)
    mass = M_eq + added_mass
    x = np.zeros_like(t)
    v = np.zeros_like(t)
    after = t >= t_step
    if not after.any():
        return x, v

    def rhs(_s: float, y: np.ndarray) -> list[float]:
        return [y[1], (A_eq * voltage - B_eq * y[1]) / mass]

    ts = t[after]
    span = (float(t_step), float(max(ts[-1], t_step)))
    sol = solve_ivp(rhs, span, [0.0, 0.0], t_eval=ts, method="LSODA", rtol=tolerances.ODE_RTOL,
                    atol=tolerances.ODE_ATOL)
    x[after] = sol.y[0]
    v[after] = sol.y[1]
    return x, v


def simulate_pendulum_decay(
    t: np.ndarray,
    *,
    M_p: float,
    l_p: float,
    J_p: float,
    B_p: float,
    g: float,
    alpha0: float,
    t0: float = 0.0,
    dalpha0: float = 0.0,
    linear: bool = False,
) -> np.ndarray:
    """Free decay of the pendulum with the cart locked, eq. (38) (nonlinear by default).

    Parameters
    ----------
    t : ndarray
        Increasing sample times [s].
    M_p, l_p, J_p, B_p, g : float
        Pendulum mass [kg], pivot to centre of mass [m], inertia about the centre of
        mass [kg m^2], viscous friction [N m s/rad], gravity [m/s^2].
    alpha0, dalpha0 : float
        Angle [rad] from the downward position and rate [rad/s] at ``t0``.
    t0 : float
        Release time [s]; before it the angle is held at ``alpha0``.
    linear : bool
        Use ``sin(alpha) ~ alpha`` (eq. (38) exactly) instead of the nonlinear form.

    Returns
    -------
    alpha : ndarray
        Angle [rad] at ``t``.
    """
    t = np.asarray(t, float)
    inertia = M_p * l_p**2 + J_p
    alpha = np.full_like(t, float(alpha0))
    after = t >= t0
    if not after.any():
        return alpha
    restoring = (lambda a: a) if linear else np.sin

    def rhs(_s: float, y: np.ndarray) -> list[float]:
        return [y[1], -(B_p * y[1] + M_p * l_p * g * restoring(y[0])) / inertia]

    ts = t[after]
    span = (float(t0), float(max(ts[-1], t0)))
    sol = solve_ivp(rhs, span, [float(alpha0), float(dalpha0)], t_eval=ts, method="DOP853",
                    rtol=tolerances.ODE_RTOL, atol=tolerances.ODE_ATOL)
    alpha[after] = sol.y[0]
    return alpha
