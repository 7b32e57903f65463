"""The two-loop discrete PID of seed 003 as a design: its gains are given, so "synthesis" is
certifying the sampled linear closed loop (eqs. (30)-(36)) of the law in
:mod:`synth.controllers.reaction_wheel_pid`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.controllers.reaction_wheel_pid import ReactionWheelPID
from synth.errors import ArgumentError
from synth.linear import LinearModel, as_model
from synth.sampling import discretize
from synth.synthesis.result import OPTIMAL, UNSTABLE, Design
from synth.tolerances import STABILITY_MARGIN


@dataclass(frozen=True, eq=False, kw_only=True)
class PIDDesign(Design):
    """A certified reaction-wheel PID (:func:`pid`); ``controller`` is the
    :class:`~synth.controllers.reaction_wheel_pid.ReactionWheelPID` (a factory of fresh
    stateful controllers, as the simulator takes it).

    Attributes
    ----------
    pid : ReactionWheelPID
    closed_loop_eigenvalues : ndarray of complex
        Of the sampled linear closed loop, the structural ``z = 1`` of the unregulated
        wheel angle removed; largest ``|z|`` first.
    max_abs_eigenvalue : float
    """

    pid: ReactionWheelPID
    closed_loop_eigenvalues: np.ndarray
    max_abs_eigenvalue: float


def closed_loop_matrix(model: LinearModel, pid: ReactionWheelPID, *, angle_index: int = 0,
                       wheel_index: int = 2) -> np.ndarray:
    """The sampled linear closed loop ``xi[k+1] = M xi[k]`` (no saturation).

    The plant is discretized with zero-order hold at ``T_s``; the controller
    states are ``Theta[k-1]``, the pendulum derivative filter (when
    ``Kd_1 != 0``), the wheel angle ``Theta_r[k-1]``, the wheel-speed estimate
    ``e_2[k-1]``, the wheel derivative filter (when ``Kd_2 != 0``) and one
    integrator ``Ti_1 + Ti_2`` (when either ``Ki`` is nonzero: ``V`` depends on
    their sum only, so two integrator states would add a spurious
    uncontrollable eigenvalue at ``z = 1``).

    Parameters
    ----------
    model : LinearModel
        Continuous plant (e.g. ``ReactionWheel.linearize()``), or one already
        discretized with period ``T_s``.
    pid : ReactionWheelPID
    angle_index, wheel_index : int
        Plant states measured as ``e_1`` and differentiated into ``e_2``.

    Returns
    -------
    ndarray, shape (n + n_c, n + n_c)
        State order: plant, then the controller states above.
    """
    Ts = pid.period
    if model.is_discrete:
        if abs(model.period - Ts) > 1e-12 * Ts:
            raise ArgumentError(f"expected a model sampled at T_s = {Ts:g} s but found {model.period:g} s",
                                argument="model")
        d = model
    else:
        d = discretize(model, Ts)
    Ad, Bd = np.asarray(d.A, float), np.asarray(d.B, float)
    n = Ad.shape[0]
    if Bd.shape[1] != 1:
        raise ArgumentError(f"expected one input (the motor voltage) but found {Bd.shape[1]}", argument="model")
    fw = pid.filter_weight
    g1, g2 = pid.pendulum, pid.wheel
    names = ["e1_prev"] + (["f1"] if g1.Kd else []) + ["r_prev", "e2"] + (["f2"] if g2.Kd else []) \
        + (["I"] if (g1.Ki or g2.Ki) else [])
    idx = {s: n + i for i, s in enumerate(names)}
    N = n + len(names)
    # Each new value is a row over xi[k] = [x[k]; controller states at k-1] (y = C x[k]).
    th = np.zeros(N)
    th[angle_index] = 1.0
    r = np.zeros(N)
    r[wheel_index] = 1.0

    def state(s: str) -> np.ndarray:
        v = np.zeros(N)
        v[idx[s]] = 1.0
        return v

    new: dict[str, np.ndarray] = {"e1_prev": th}
    d1 = (th - state("e1_prev")) / Ts
    f1 = ((1 - fw) * state("f1") + fw * d1) if g1.Kd else np.zeros(N)
    if g1.Kd:
        new["f1"] = f1
    new["r_prev"] = r
    e2 = (1 - fw) * state("e2") + fw * (r - state("r_prev")) / Ts
    new["e2"] = e2
    f2 = ((1 - fw) * state("f2") + fw * (e2 - state("e2")) / Ts) if g2.Kd else np.zeros(N)
    if g2.Kd:
        new["f2"] = f2
    integ = np.zeros(N)
    if "I" in idx:
        integ = state("I") + g1.Ki * Ts / 2 * (th + state("e1_prev")) + g2.Ki * Ts / 2 * (e2 + state("e2"))
        new["I"] = integ
    v = g1.Kp * th + g1.Kd * f1 + g2.Kp * e2 + g2.Kd * f2 + integ      # V[k] as a row over xi[k]
    M = np.zeros((N, N))
    M[:n, :n] = Ad
    M[:n] += Bd[:, :1] @ v[None, :]
    for s in names:
        M[idx[s]] = new[s]
    return M


def linear_closed_loop(model: LinearModel, pid: ReactionWheelPID, *, include_wheel_angle: bool = True,
                       angle_index: int = 0, wheel_index: int = 2) -> np.ndarray:
    """Eigenvalues of the sampled linear closed loop (:func:`closed_loop_matrix`), largest ``|z|`` first.

    The stability certificate (no saturation): the loop is asymptotically
    stable iff every returned ``|z| < 1``.

    Parameters
    ----------
    model : LinearModel
        Continuous plant, discretized here with ZOH at ``T_s``.
    pid : ReactionWheelPID
    include_wheel_angle : bool
        The controller sees only differences of the wheel angle (33), so a
        common shift of ``Theta_r`` and ``Theta_r[k-1]`` changes nothing: the
        closed loop always has the eigenvalue ``z = 1`` with that eigenvector
        (the wheel angle is not regulated, by design: the seed regulates the
        wheel speed).  ``False`` removes it by deflation (the eigenvalues of
        the map on the quotient by that invariant line), leaving those that
        decide whether the pendulum angle, the rates and the controller states
        decay.

    Returns
    -------
    ndarray of complex
    """
    M = closed_loop_matrix(model, pid, angle_index=angle_index, wheel_index=wheel_index)
    if not include_wheel_angle:
        n = model.n
        v = np.zeros(M.shape[0])
        v[wheel_index] = 1.0
        v[n + (2 if pid.pendulum.Kd else 1)] = 1.0          # r_prev
        v /= np.linalg.norm(v)
        if np.linalg.norm(M @ v - v) > 1e-9:
            raise ArgumentError("a shift of the wheel angle is not an equilibrium of this plant: the two-loop "
                                "PID of seed 003 is for the reaction-wheel pendulum, state [Theta, dTheta, "
                                "Theta_r, dTheta_r] with a free wheel angle", argument="model")
        Q = np.linalg.svd(np.eye(M.shape[0]) - np.outer(v, v))[0][:, : M.shape[0] - 1]
        M = Q.T @ M @ Q
    z = np.linalg.eigvals(M).astype(complex)
    return z[np.argsort(-np.abs(z), kind="stable")]


def pid(model: LinearModel, gains: ReactionWheelPID, *, x0: np.ndarray | None = None) -> PIDDesign:
    """Certify a reaction-wheel PID.

    Parameters
    ----------
    model : LinearModel or control.StateSpace
        Continuous-time linearization, state ``[Theta, dTheta, Theta_r, dTheta_r]``, one input.
    gains : ReactionWheelPID
        The law (gains, ``T_s``, filter, anti-windup, saturation).
    x0 : ndarray, optional

    Returns
    -------
    PIDDesign
        ``status`` ``"optimal"`` when every eigenvalue of the sampled linear
        closed loop (plant, PID integrators, filters, delays; the structural
        ``z = 1`` of the unregulated wheel angle removed) has ``|z| < 1``,
        else ``"unstable"``.

    Raises
    ------
    ArgumentError
        If the model does not have the reaction-wheel structure (argument ``model``).
    """
    model = as_model(model)
    if model.n != 4 or model.m != 1:
        raise ArgumentError("the two-loop PID of seed 003 needs the reaction-wheel state "
                            f"[Theta, dTheta, Theta_r, dTheta_r] and one input, found n={model.n}, m={model.m}",
                            argument="model")
    # the controller sees only differences of the wheel angle, so z = 1 along a shift of it is
    # structural (the seed regulates the wheel speed, not its angle); stability is decided on the rest
    ev = np.asarray(linear_closed_loop(model, gains, include_wheel_angle=False), complex)
    zmax = float(np.max(np.abs(ev)))
    return PIDDesign(
        method="pid", status=OPTIMAL if zmax < 1.0 - STABILITY_MARGIN else UNSTABLE, model=model,
        design_model=discretize(model, gains.period), controller=gains, solver="given gains", x0=x0,
        pid=gains, closed_loop_eigenvalues=ev, max_abs_eigenvalue=zmax,
    )
